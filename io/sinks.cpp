#include "sinks.h"

#include <arpa/inet.h>
#include <lo/lo.h>
#include <netdb.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstring>
#include <stdexcept>

#include "files.h"

namespace speechface::io {

std::string format_number(double v, const char* fmt) {
  if (!std::isfinite(v)) return "nan";
  char buf[64];
  std::snprintf(buf, sizeof buf, fmt, v);
  return buf;
}

std::string csv_header(const std::vector<std::string>& cols, int n_pcs) {
  std::string s = "time_s";
  for (int k = 0; k < n_pcs; ++k) s += ",pc" + std::to_string(k + 1);
  for (const auto& c : cols) s += "," + c;
  return s + "\n";
}

std::string csv_row(double time_s, const double* pcs, int n_pcs, const double* points, int n_dims) {
  std::string s = format_number(time_s, "%.6f");
  for (int k = 0; k < n_pcs; ++k) s += "," + format_number(pcs[k]);
  for (int d = 0; d < n_dims; ++d) s += "," + format_number(points[d], "%.4f");
  return s + "\n";
}

namespace {

std::string json_frame(const FaceFrame& f, const std::vector<std::string>& cols) {
  std::string s = "{\"frame\":" + std::to_string(f.index) + ",\"pose_time_s\":" + format_number(f.pose_time_s, "%.6f") +
                  ",\"capture_time_s\":" + format_number(f.capture_time_s, "%.6f") +
                  ",\"pose_capture_time_s\":" + format_number(f.pose_capture_time_s, "%.6f") +
                  ",\"emit_time_s\":" + format_number(f.emit_time_s, "%.6f") + ",\"speech\":" + (f.speech ? "true" : "false") +
                  ",\"energy_db\":" + format_number(f.energy_db, "%.2f");
  s += ",\"aperture_mm\":" + (std::isfinite(f.aperture_mm) ? format_number(f.aperture_mm, "%.4f") : std::string("null"));
  s += ",\"pcs\":[";
  for (int k = 0; k < f.n_pcs; ++k) s += (k ? "," : "") + format_number(f.pcs[k]);
  s += "],\"points\":{";
  for (int d = 0; d < f.n_dims; ++d) s += (d ? ",\"" : "\"") + cols[d] + "\":" + format_number(f.points[d], "%.4f");
  return s + "}}";
}

// stdout or an atomically written file.
class StreamSink : public FrameSink {
 public:
  StreamSink(bool json, const std::string& out_path) : json_(json), path_(out_path) {
    if (!path_.empty()) file_ = std::make_unique<AtomicFile>(path_);
  }
  void begin(const std::vector<std::string>& cols, int n_pcs) override {
    cols_ = cols;
    if (!json_) put(csv_header(cols, n_pcs));
  }
  bool write(const FaceFrame& f) override {
    if (json_) return put(json_frame(f, cols_) + "\n");
    return put(csv_row(f.pose_time_s, f.pcs, f.n_pcs, f.points, f.n_dims));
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
  std::vector<std::string> cols_;
  bool failed_ = false;
};

void split_host_port(const std::string& rest, const std::string& spec, std::string* host, std::string* port) {
  const auto colon = rest.rfind(':');
  if (colon == std::string::npos || colon == 0 || colon + 1 == rest.size())
    throw std::invalid_argument("--sink " + spec + ": expected host:port");
  *host = rest.substr(0, colon);
  *port = rest.substr(colon + 1);
}

class UdpJsonSink : public FrameSink {
 public:
  explicit UdpJsonSink(const std::string& spec) : spec_(spec) {
    std::string host, port;
    split_host_port(spec.substr(6), spec, &host, &port);
    addrinfo hints{};
    hints.ai_family = AF_UNSPEC;
    hints.ai_socktype = SOCK_DGRAM;
    addrinfo* res = nullptr;
    if (getaddrinfo(host.c_str(), port.c_str(), &hints, &res) != 0 || !res)
      throw std::runtime_error("--sink " + spec + ": cannot resolve " + host);
    fd_ = socket(res->ai_family, res->ai_socktype, res->ai_protocol);
    if (fd_ < 0 || connect(fd_, res->ai_addr, res->ai_addrlen) != 0) {
      freeaddrinfo(res);
      throw std::runtime_error("--sink " + spec + ": " + std::strerror(errno));
    }
    freeaddrinfo(res);
  }
  ~UdpJsonSink() override {
    if (fd_ >= 0) ::close(fd_);
  }
  void begin(const std::vector<std::string>& cols, int) override { cols_ = cols; }
  bool write(const FaceFrame& f) override {
    const std::string s = json_frame(f, cols_);
    // Unreachable peers (ICMP refused) are not fatal for a datagram feed: count and go on.
    if (send(fd_, s.data(), s.size(), MSG_DONTWAIT) < 0) ++n_send_errors_;
    return true;
  }
  bool finish() override { return true; }
  std::string error() const override {
    return n_send_errors_ ? std::to_string(n_send_errors_) + " datagrams not delivered to " + spec_ : "";
  }
  std::string description() const override { return "udp json to " + spec_.substr(6); }

 private:
  std::string spec_;
  int fd_ = -1;
  std::vector<std::string> cols_;
  uint64_t n_send_errors_ = 0;
};

// OSC: /speechface/frame ,hdddTfd b... -> index, pose time, capture time, emit time, speech,
// aperture, then the PCs as floats (/speechface/pcs) and points (/speechface/points).
class OscSink : public FrameSink {
 public:
  explicit OscSink(const std::string& spec) : spec_(spec) {
    std::string host, port;
    split_host_port(spec.substr(6), spec, &host, &port);
    addr_ = lo_address_new(host.c_str(), port.c_str());
    if (!addr_) throw std::runtime_error("--sink " + spec + ": cannot make an OSC address");
  }
  ~OscSink() override {
    if (addr_) lo_address_free(addr_);
  }
  void begin(const std::vector<std::string>&, int) override {}
  bool write(const FaceFrame& f) override {
    lo_message m = lo_message_new();
    lo_message_add_int64(m, f.index);
    lo_message_add_double(m, f.pose_time_s);
    lo_message_add_double(m, f.capture_time_s);
    lo_message_add_double(m, f.emit_time_s);
    lo_message_add_int32(m, f.speech ? 1 : 0);
    lo_message_add_float(m, static_cast<float>(f.aperture_mm));
    for (int k = 0; k < f.n_pcs; ++k) lo_message_add_float(m, static_cast<float>(f.pcs[k]));
    for (int d = 0; d < f.n_dims; ++d) lo_message_add_float(m, static_cast<float>(f.points[d]));
    if (lo_send_message(addr_, "/speechface/frame", m) < 0) ++n_send_errors_;
    lo_message_free(m);
    return true;
  }
  bool finish() override { return true; }
  std::string error() const override {
    return n_send_errors_ ? std::to_string(n_send_errors_) + " OSC messages not delivered to " + spec_ : "";
  }
  std::string description() const override { return "osc to " + spec_.substr(6); }

 private:
  std::string spec_;
  lo_address addr_ = nullptr;
  uint64_t n_send_errors_ = 0;
};

}  // namespace

std::unique_ptr<FrameSink> make_sink(const std::string& spec, const std::string& out_path) {
  if (spec == "csv") return std::make_unique<StreamSink>(false, out_path);
  if (spec == "jsonl") return std::make_unique<StreamSink>(true, out_path);
  if (spec.rfind("udp://", 0) == 0) return std::make_unique<UdpJsonSink>(spec);
  if (spec.rfind("osc://", 0) == 0) return std::make_unique<OscSink>(spec);
  throw std::invalid_argument("--sink must be csv, jsonl, udp://host:port or osc://host:port, got '" + spec + "'");
}

}  // namespace speechface::io
