#include "sinks.h"

#include <lo/lo.h>

#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/udp.hpp>

#include <cerrno>
#include <cmath>
#include <cstring>
#include <stdexcept>

#include "files.h"
#include "frame_text.h"

namespace speechface::io {
using namespace engine;  // the frame type

namespace {

// stdout or an atomically written file.
class StreamSink : public FrameSink {
 public:
  StreamSink(bool json, const std::string& out_path) : json_(json), path_(out_path) {
    if (!path_.empty()) file_ = std::make_unique<AtomicFile>(path_);
  }
  void begin(const FrameLayout& layout) override {
    layout_ = layout;
    if (json_) return;
    std::string h = csv_header(layout.point_columns, layout.n_pcs);
    h.pop_back();  // the newline
    put(h + csv_controls_header(layout) + "\n");
  }
  bool write(const FaceFrame& f) override {
    if (json_) return put(json_frame(f, layout_) + "\n");
    std::string row = csv_row(f.pose_time_s, f.pcs, f.n_pcs, f.points, f.n_dims);
    if (layout_.controls) {
      row.pop_back();
      row += csv_controls(layout_, f.controls) + "\n";
    }
    return put(row);
  }
  bool finish() override {
    if (failed_) return false;
    if (file_) {
      try {
        file_->commit();
      } catch (const std::exception& e) {
        error_ = e.what();
        return false;
      }
      return true;
    }
    if (std::fflush(stdout) != 0) {
      error_ = std::string("stdout: ") + std::strerror(errno);
      return false;
    }
    return true;
  }
  std::string error() const override { return error_; }
  std::string description() const override {
    return std::string(json_ ? "jsonl" : "csv") + " to " + (path_.empty() ? "stdout" : path_);
  }

 private:
  bool put(const std::string& s) {
    if (failed_) return false;
    if (file_) {
      file_->stream() << s;
      if (!file_->stream()) fail(path_ + ": write failed");
    } else if (std::fwrite(s.data(), 1, s.size(), stdout) != s.size()) {
      fail(std::string("stdout: ") + std::strerror(errno));
    }
    return !failed_;
  }
  void fail(const std::string& e) {
    failed_ = true;
    error_ = e;
  }
  bool json_;
  std::string path_, error_;
  std::unique_ptr<AtomicFile> file_;
  FrameLayout layout_;
  bool failed_ = false;
};

void split_host_port(const std::string& rest, const std::string& spec, std::string* host, std::string* port) {
  const auto colon = rest.rfind(':');
  if (colon == std::string::npos || colon == 0 || colon + 1 == rest.size())
    throw std::invalid_argument("--sink " + spec + ": expected host:port");
  *host = rest.substr(0, colon);
  *port = rest.substr(colon + 1);
}

namespace asio = boost::asio;
using udp = asio::ip::udp;

// A datagram peer, resolved once (Asio: getaddrinfo, or Winsock's); an unresolvable host or a bad
// port is an error naming the spec.
udp::endpoint resolve_udp(const std::string& host, const std::string& port, const std::string& spec) {
  char* end = nullptr;
  const long p = std::strtol(port.c_str(), &end, 10);
  if (*end || p < 1 || p > 65535) throw std::invalid_argument("--sink " + spec + ": port must be 1-65535, got '" + port + "'");
  asio::io_context ioc;
  udp::resolver resolver(ioc);
  boost::system::error_code ec;
  const auto results = resolver.resolve(host, port, ec);
  if (ec || results.empty()) throw std::runtime_error("--sink " + spec + ": cannot resolve " + host);
  return results.begin()->endpoint();
}

class UdpJsonSink : public FrameSink {
 public:
  explicit UdpJsonSink(const std::string& spec) : spec_(spec) {
    std::string host, port;
    split_host_port(spec.substr(6), spec, &host, &port);
    const udp::endpoint peer = resolve_udp(host, port, spec);
    boost::system::error_code ec;
    socket_.open(peer.protocol(), ec);
    if (!ec) socket_.connect(peer, ec);
    if (!ec) socket_.non_blocking(true, ec);  // a full send buffer drops the datagram, never blocks
    if (ec) throw std::runtime_error("--sink " + spec + ": " + ec.message());
  }
  void begin(const FrameLayout& layout) override { layout_ = layout; }
  bool write(const FaceFrame& f) override {
    const std::string s = json_frame(f, layout_);
    // Unreachable peers (ICMP refused) are not fatal for a datagram feed: count and go on.
    boost::system::error_code ec;
    socket_.send(asio::buffer(s), 0, ec);
    if (ec) ++n_send_errors_;
    return true;
  }
  bool finish() override { return true; }
  std::string error() const override {
    return n_send_errors_ ? std::to_string(n_send_errors_) + " datagrams not delivered to " + spec_ : "";
  }
  std::string description() const override { return "udp json to " + spec_.substr(6); }

 private:
  std::string spec_;
  asio::io_context ioc_;
  udp::socket socket_{ioc_};
  FrameLayout layout_;
  uint64_t n_send_errors_ = 0;
};

// A liblo address for a resolved datagram peer; sends counted when they fail.
class LoPeer {
 public:
  LoPeer(const std::string& host, const std::string& port, const std::string& spec) {
    // The numeric host: liblo then never resolves again on the sink thread.
    const std::string numeric = resolve_udp(host, port, spec).address().to_string();
    addr_ = lo_address_new(numeric.c_str(), port.c_str());
    if (!addr_) throw std::runtime_error("--sink " + spec + ": cannot make an OSC address");
  }
  ~LoPeer() { lo_address_free(addr_); }
  LoPeer(const LoPeer&) = delete;
  LoPeer& operator=(const LoPeer&) = delete;
  lo_address get() const { return addr_; }

 private:
  lo_address addr_ = nullptr;
};

// OSC: one bundle per frame: /speechface/frame ,hdddifff... (index, pose time, capture time, emit
// time, speech, aperture, then the PCs and points as floats) and, with controls,
// /speechface/controls ,sfsf... (name, value per blendshape then viseme).
class OscSink : public FrameSink {
 public:
  explicit OscSink(const std::string& spec) : spec_(spec) {
    std::string host, port;
    split_host_port(spec.substr(6), spec, &host, &port);
    peer_ = std::make_unique<LoPeer>(host, port, spec);
  }
  void begin(const FrameLayout& layout) override { layout_ = layout; }
  bool write(const FaceFrame& f) override {
    lo_bundle b = lo_bundle_new(LO_TT_IMMEDIATE);
    lo_message m = lo_message_new();
    lo_message_add_int64(m, f.index);
    lo_message_add_double(m, f.pose_time_s);
    lo_message_add_double(m, f.capture_time_s);
    lo_message_add_double(m, f.emit_time_s);
    lo_message_add_int32(m, f.speech ? 1 : 0);
    lo_message_add_float(m, static_cast<float>(f.aperture_mm));
    for (int k = 0; k < f.n_pcs; ++k) lo_message_add_float(m, static_cast<float>(f.pcs[k]));
    for (int d = 0; d < f.n_dims; ++d) lo_message_add_float(m, static_cast<float>(f.points[d]));
    lo_bundle_add_message(b, "/speechface/frame", m);
    if (layout_.controls && f.has_controls) {
      lo_message c = lo_message_new();
      for (const auto* ids : {&layout_.blendshapes, &layout_.visemes})
        for (int id : *ids) {
          lo_message_add_string(c, layout_.name(id).c_str());
          lo_message_add_float(c, f.controls[id]);
        }
      lo_bundle_add_message(b, "/speechface/controls", c);
    }
    if (lo_send_bundle(peer_->get(), b) < 0) ++n_send_errors_;
    lo_bundle_free_recursive(b);
    return true;
  }
  bool finish() override { return true; }
  std::string error() const override {
    return n_send_errors_ ? std::to_string(n_send_errors_) + " OSC bundles not delivered to " + spec_ : "";
  }
  std::string description() const override { return "osc to " + spec_.substr(6); }

 private:
  std::string spec_;
  std::unique_ptr<LoPeer> peer_;
  FrameLayout layout_;
  uint64_t n_send_errors_ = 0;
};

// VMC protocol (sh-akira/VirtualMotionCaptureProtocol): per frame one bundle of
// /VMC/Ext/Blend/Val ,sf (name, value) for every control of the chosen name set, then
// /VMC/Ext/Blend/Apply (no arguments). Sent through liblo at the frame rate.
class VmcSink : public FrameSink {
 public:
  VmcSink(const std::string& spec, const std::string& names) : spec_(spec), set_(names) {
    if (set_ != "vrm0" && set_ != "vrm1" && set_ != "arkit")
      throw std::invalid_argument("--vmc-names must be vrm0, vrm1 or arkit, got '" + set_ + "'");
    std::string rest = spec.substr(6), host, port;
    // (append, not ":" + std::to_string(): GCC 12 warns of a false -Wrestrict overlap in that operator+)
    if (rest.find(':') == std::string::npos) rest.append(":").append(std::to_string(kVmcDefaultPort));
    split_host_port(rest, spec, &host, &port);
    peer_ = std::make_unique<LoPeer>(host, port, spec);
    target_ = host + ":" + port;
  }
  void begin(const FrameLayout& layout) override {
    if (!layout.controls) throw std::invalid_argument("--sink " + spec_ + ": the VMC sink sends controls; drop --no-controls");
    ids_ = set_ == "arkit" ? layout.blendshapes : layout.visemes;
    names_.clear();
    for (int id : ids_) names_.push_back(layout.name(id, set_));
  }
  bool write(const FaceFrame& f) override {
    if (!f.has_controls) return true;
    lo_bundle b = lo_bundle_new(LO_TT_IMMEDIATE);
    for (size_t i = 0; i < ids_.size(); ++i) {
      lo_message m = lo_message_new();
      lo_message_add_string(m, names_[i].c_str());
      lo_message_add_float(m, f.controls[ids_[i]]);
      lo_bundle_add_message(b, "/VMC/Ext/Blend/Val", m);
    }
    lo_bundle_add_message(b, "/VMC/Ext/Blend/Apply", lo_message_new());
    if (lo_send_bundle(peer_->get(), b) < 0) ++n_send_errors_;
    lo_bundle_free_recursive(b);
    return true;
  }
  bool finish() override { return true; }
  std::string error() const override {
    return n_send_errors_ ? std::to_string(n_send_errors_) + " VMC bundles not delivered to " + target_ : "";
  }
  std::string description() const override { return "vmc (" + set_ + " names) to " + target_; }

 private:
  std::string spec_, set_, target_;
  std::unique_ptr<LoPeer> peer_;
  std::vector<int> ids_;
  std::vector<std::string> names_;
  uint64_t n_send_errors_ = 0;
};

}  // namespace

std::unique_ptr<FrameSink> make_sink(const std::string& spec, const std::string& out_path, const SinkOptions& options) {
  if (spec == "csv") return std::make_unique<StreamSink>(false, out_path);
  if (spec == "jsonl") return std::make_unique<StreamSink>(true, out_path);
  if (spec.rfind("udp://", 0) == 0) return std::make_unique<UdpJsonSink>(spec);
  if (spec.rfind("osc://", 0) == 0) return std::make_unique<OscSink>(spec);
  if (spec.rfind("vmc://", 0) == 0) return std::make_unique<VmcSink>(spec, options.vmc_names);
  throw std::invalid_argument("--sink must be csv, jsonl, udp://host:port, osc://host:port or vmc://host[:port], got '" + spec + "'");
}

}  // namespace speechface::io
