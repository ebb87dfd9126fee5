#include "server.h"

#include <unistd.h>

#include <boost/asio.hpp>
#include <boost/beast.hpp>
#include <chrono>
#include <cmath>
#include <deque>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>

#include "capture.h"
#include "engine/frame_queue_sink.h"
#include "frame_text.h"
#include "engine/session.h"
#include "engine/stream_pool.h"
#include "models/controls.h"
#include "request_policy.h"
#include "stream_protocol.h"

#ifndef SPEECHFACE_WEB_SOURCE_DIR
#define SPEECHFACE_WEB_SOURCE_DIR ""
#endif

namespace speechface::io {
namespace {

namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
namespace net = boost::asio;
using tcp = net::ip::tcp;
using Json = nlohmann::json;

constexpr auto kPumpPeriod = std::chrono::milliseconds(2);
constexpr size_t kStreamQueueBlocks = 128;   // per stream: ~2-4 s of audio blocks
constexpr size_t kStreamFrameQueue = 128;    // per stream: ~2 s of frames, pool -> network thread
constexpr double kBurstS = 1.0;              // audio allowed ahead of real time before throttling
constexpr int kSendBufferBytes = 64 * 1024;  // per WebSocket: about 1 s of frames in the kernel
// /metrics' capture-to-emit histogram buckets (bin edges of engine::LatencyHistogram).
constexpr double kLatencyBucketsS[] = {0.01, 0.02, 0.03, 0.04, 0.05, 0.06, 0.075, 0.1, 0.15, 0.2, 0.5, 1.0};

std::string mime_of(const std::string& name) {
  const auto dot = name.rfind('.');
  const std::string ext = dot == std::string::npos ? "" : name.substr(dot + 1);
  if (ext == "html") return "text/html; charset=utf-8";
  if (ext == "js") return "text/javascript; charset=utf-8";
  if (ext == "css") return "text/css; charset=utf-8";
  if (ext == "png") return "image/png";
  if (ext == "svg") return "image/svg+xml";
  if (ext == "json") return "application/json";
  return "application/octet-stream";
}

// The viewer's files: the installed share/speechface/web beside this binary, else the source tree's.
std::string find_web_dir(const std::string& configured) {
  namespace fs = std::filesystem;
  if (!configured.empty()) return configured;
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) {
    const fs::path installed = exe.parent_path().parent_path() / "share" / "speechface" / "web";
    if (fs::exists(installed / "index.html", ec)) return installed.string();
  }
  return SPEECHFACE_WEB_SOURCE_DIR;
}

std::string query_param(const std::string& target, const std::string& key) {
  const auto q = target.find('?');
  if (q == std::string::npos) return "";
  std::istringstream in(target.substr(q + 1));
  std::string kv;
  while (std::getline(in, kv, '&')) {
    const auto eq = kv.find('=');
    if (kv.substr(0, eq) == key) return eq == std::string::npos ? "" : kv.substr(eq + 1);
  }
  return "";
}

std::string_view sv(beast::string_view s) { return {s.data(), s.size()}; }

std::string path_of(const std::string& target) { return target.substr(0, target.find('?')); }

struct Metrics {
  std::atomic<uint64_t> streams_total{0}, frames_total{0}, frames_dropped{0}, audio_blocks_dropped{0};
  std::atomic<uint64_t> rejected[3] = {};  // host, origin, token
  engine::LatencyHistogram latency;
};

// One stderr line per refusal, but a flood of them cannot fill the log: at most kLogBurst lines in
// any kLogWindowS, then one line saying how many were not logged (network thread only).
class RefusalLog {
 public:
  static constexpr int kLogBurst = 10;
  static constexpr double kLogWindowS = 10.0;
  void refused(const std::string& line) {
    const double now = engine::steady_now_s();
    if (now - window_start_ > kLogWindowS) {
      if (suppressed_) std::cerr << "serve: " << suppressed_ << " more refusals not logged in " << kLogWindowS << " s\n";
      window_start_ = now;
      logged_ = suppressed_ = 0;
    }
    if (logged_ < kLogBurst) {
      ++logged_;
      std::cerr << "serve: refused " << line << "\n";
    } else {
      ++suppressed_;
    }
  }

 private:
  double window_start_ = -1e9;
  int logged_ = 0;
  uint64_t suppressed_ = 0;
};

}  // namespace

class WsSession;

struct Server::Impl {
  const models::Model& model;
  ServeConfig cfg;
  models::ControlCalibration calibration;
  std::string web_dir;
  std::map<std::string, std::string> files;  // name -> content (loaded at start)
  net::io_context ioc{1};
  tcp::acceptor acceptor{ioc};
  net::steady_timer pump_timer{ioc};
  std::unique_ptr<engine::StreamPool> pool;
  Metrics metrics;
  std::vector<std::shared_ptr<WsSession>> sessions;  // network thread only
  bool stopping = false;
  // --mic: the server's own microphone through a LiveSession on its own thread
  std::unique_ptr<engine::FrameQueueSink> mic_sink;
  std::unique_ptr<engine::LiveSession> mic_session;
  std::thread mic_thread;
  std::atomic<int> mic_stop{0};
  std::string mic_error;

  std::unique_ptr<RequestPolicy> policy;  // made once the port is bound
  RefusalLog refusal_log;

  Impl(const models::Model& m, const ServeConfig& c) : model(m), cfg(c) {}
  void accept();
  void pump();
  std::string metrics_text() const;
};

// One WebSocket: a client's /stream (its own engine::Stream on the pool) or a /frames viewer of the mic.
class WsSession : public std::enable_shared_from_this<WsSession> {
 public:
  WsSession(tcp::socket socket, Server::Impl& srv, bool viewer) : ws_(std::move(socket)), srv_(srv), viewer_(viewer) {
    // A real-time feed: stale frames are useless, so the kernel holds at most ~1 s of them (no send
    // buffer autotuning to megabytes); past that the send queue drops and counts.
    beast::error_code ignored;
    beast::get_lowest_layer(ws_).socket().set_option(net::socket_base::send_buffer_size(kSendBufferBytes), ignored);
  }

  void start(http::request<http::string_body> req) {
    ws_.set_option(websocket::stream_base::timeout::suggested(beast::role_type::server));
    ws_.read_message_max(srv_.cfg.max_message_bytes + 65536);  // backstop; our own limit names the size
    ws_.async_accept(req, [self = shared_from_this()](beast::error_code ec) { self->on_accept(ec); });
  }

  // Network thread, every pump period: frames to the client, stream end, close.
  void pump() {
    if (closed_) return;
    if (sink_) {
      engine::FaceFrame f;
      while (sink_->pop(f)) send_frame(f);
    }
    if (slot_ >= 0 && srv_.pool->closed(slot_)) {  // the stream finished (end, disconnect, shutdown)
      engine::FaceFrame f;
      while (sink_->pop(f)) send_frame(f);
      const auto st = stream_->stats();
      srv_.metrics.frames_dropped += sink_->dropped();
      srv_.metrics.audio_blocks_dropped += st.audio_blocks_dropped;
      srv_.pool->release(slot_);
      slot_ = -1;
      if (!gone_) {
        Json end = {{"end", {{"frames", frames_sent_}, {"frames_dropped", sink_->dropped() + send_dropped_},
                             {"audio_blocks_dropped", st.audio_blocks_dropped + throttled_blocks_}}}};
        queue_text(end.dump());
        close_after_writes(close_code_, close_reason_);
      }
    }
    if (gone_ && slot_ < 0 && !writing_) closed_ = true;
  }

  void broadcast(const std::string& text) { queue_frame_text(text); }  // viewers of the mic
  bool closed() const { return closed_; }
  bool viewer() const { return viewer_; }
  // Live counts for /metrics (finished streams are in the server's counters).
  void add_live_counts(uint64_t* frames_dropped, uint64_t* blocks_dropped) const {
    if (slot_ < 0 || !stream_) return;
    *frames_dropped += sink_->dropped();
    *blocks_dropped += stream_->stats().audio_blocks_dropped;
  }
  // SIGTERM: end the input, send what remains, close 1001.
  void shut_down() {
    if (closed_) return;
    close_code_ = websocket::close_code::going_away;
    close_reason_ = "server shutting down";
    if (slot_ >= 0) srv_.pool->close(slot_);
    else if (!gone_) fail(websocket::close_code::going_away, "server shutting down");
  }

 private:
  void on_accept(beast::error_code ec) {
    if (ec) {
      gone_ = true;
      return;
    }
    accepted_ = true;  // writes may start now (none may overlap the handshake's own)
    if (viewer_) {
      Json hello = {{"hello", {{"source", "mic"}, {"model", srv_.cfg.model_name}, {"points", srv_.model.point_columns}}}};
      queue_text(hello.dump());
    }
    write_next();  // anything queued during the handshake (a shutdown's close)
    read();
  }

  void read() {
    ws_.async_read_some(buf_, 65536, [self = shared_from_this()](beast::error_code ec, size_t n) { self->on_read(ec, n); });
  }

  void on_read(beast::error_code ec, size_t) {
    if (ec) {  // disconnect (mid-stream or after our close): the stream finishes on its own
      gone_ = true;
      if (slot_ >= 0) srv_.pool->close(slot_);
      return;
    }
    if (closing_) return;
    if (buf_.size() > srv_.cfg.max_message_bytes) {
      return fail(websocket::close_code::too_big,
                  "message over " + std::to_string(srv_.cfg.max_message_bytes) + " bytes");
    }
    if (!ws_.is_message_done()) return read();
    const bool text = ws_.got_text();
    const auto data = buf_.cdata();
    const auto* bytes = static_cast<const uint8_t*>(data.data());
    const size_t n = data.size();
    // Close codes: 1008 a bad hello, 1003 text where audio was expected, 1007 audio that is not
    // whole frames, 1011 an internal failure.
    auto code = websocket::close_code::policy_error;
    try {
      if (viewer_) {
        // viewers only listen; anything they send is ignored
      } else if (!hello_done_) {
        if (!text) throw std::invalid_argument("hello: the first message must be a JSON text message");
        on_hello(std::string(reinterpret_cast<const char*>(bytes), n));
      } else if (text) {
        code = websocket::close_code::unknown_data;
        parse_end(std::string(reinterpret_cast<const char*>(bytes), n));
        if (slot_ >= 0) srv_.pool->close(slot_);  // end of audio: the last frames, then {"end"} and close 1000
        ended_ = true;
      } else if (ended_) {
        code = websocket::close_code::unknown_data;
        throw std::invalid_argument("audio after {\"end\": true}");
      } else {
        code = websocket::close_code::bad_payload;
        on_audio(bytes, n);
      }
    } catch (const std::invalid_argument& e) {
      buf_.consume(buf_.size());
      return fail(code, e.what());
    } catch (const std::exception& e) {
      buf_.consume(buf_.size());
      return fail(websocket::close_code::internal_error, e.what());
    }
    buf_.consume(buf_.size());
    read();
  }

  void on_hello(const std::string& text) {
    hello_ = parse_hello(text);
    if (srv_.stopping) throw std::runtime_error("server shutting down");
    engine::StreamConfig sc = srv_.cfg.stream;
    sc.audio_queue_blocks = kStreamQueueBlocks;
    sc.calibration = &srv_.calibration;
    sc.controls.enabled = hello_.controls != "none";
    stream_ = std::make_unique<engine::Stream>(srv_.model, sc, hello_.sample_rate_hz);
    sink_ = std::make_unique<engine::FrameQueueSink>(kStreamFrameQueue, &srv_.metrics.latency);
    sink_->begin(stream_->layout());
    layout_ = stream_->layout();
    if (hello_.controls == "vrm0" || hello_.controls == "vrm1") layout_.blendshapes.clear();
    if (hello_.controls == "vrm0") layout_.name_set = "vrm0";
    slot_ = srv_.pool->add(stream_.get(), sink_.get());
    if (slot_ < 0) {
      stream_.reset();
      sink_.reset();
      return fail(websocket::close_code::try_again_later,
                  "server full: " + std::to_string(srv_.cfg.max_streams) + " streams open (--max-streams)");
    }
    hello_done_ = true;
    srv_.metrics.streams_total++;
    start_s_ = engine::steady_now_s();
    const double budget_ms = 1000.0 * stream_->latency_budget().total_s();
    Json bs = Json::array(), vis = Json::array();
    for (int c : layout_.blendshapes) bs.push_back(layout_.name(c));
    for (int c : layout_.visemes) vis.push_back(layout_.name(c, layout_.name_set));
    Json hello = {{"hello",
                   {{"server", "speechface"},
                    {"model", srv_.cfg.model_name},
                    {"sample_rate", hello_.sample_rate_hz},
                    {"analysis_rate_hz", srv_.model.analysis.sample_rate_hz},
                    {"frame_rate_hz", srv_.model.analysis.frame_rate_hz},
                    {"latency_budget_ms", std::round(budget_ms * 10) / 10},
                    {"smoother_delay_frames", stream_->delay_frames()},
                    {"points", srv_.model.point_columns},
                    {"n_pcs", srv_.model.pca.n_components},
                    {"controls", hello_.controls},
                    {"blendshapes", layout_.controls ? bs : Json::array()},
                    {"visemes", layout_.controls ? vis : Json::array()},
                    {"measures", models::describe_support(srv_.calibration)}}}};
    queue_text(hello.dump());
  }

  void on_audio(const uint8_t* bytes, size_t n) {
    const size_t frames = decode_audio(hello_, bytes, n, scratch_);
    if (!frames) return;
    // Faster than max_speed x real time (after a burst allowance): dropped and counted, not queued.
    const double elapsed = engine::steady_now_s() - start_s_;
    const double allowed = hello_.sample_rate_hz * (srv_.cfg.max_speed * elapsed + kBurstS);
    if (static_cast<double>(samples_in_ + frames) > allowed) {
      const uint64_t blocks = (frames + engine::kMaxBlockFrames - 1) / engine::kMaxBlockFrames;
      throttled_blocks_ += blocks;
      srv_.metrics.audio_blocks_dropped += blocks;
      return;
    }
    samples_in_ += frames;
    stream_->input().push(scratch_.data(), static_cast<uint32_t>(frames), hello_.channels, engine::steady_now_s());
  }

  void send_frame(const engine::FaceFrame& f) { queue_frame_text(json_frame(f, layout_)); }

  void queue_frame_text(std::string text) {
    // A viewer joins when its handshake completes: the mic's frames before that are not its own, and
    // writing one while async_accept still writes the handshake response would corrupt the stream
    // (found by the device test under ASan timing: the client saw "incorrect masking").
    if (gone_ || closing_ || !accepted_) return;
    if (outq_.size() >= srv_.cfg.send_queue_frames) {  // a slow reader: drop, count, never wait
      ++send_dropped_;
      srv_.metrics.frames_dropped++;
      return;
    }
    srv_.metrics.frames_total++;
    ++frames_sent_;
    queue_text(std::move(text));
  }

  void queue_text(std::string text) {
    if (gone_) return;
    outq_.push_back(std::move(text));
    write_next();
  }

  void write_next() {
    if (writing_ || gone_ || !accepted_) return;
    if (outq_.empty()) {
      if (closing_ && !close_sent_) {
        close_sent_ = true;
        writing_ = true;
        ws_.async_close(websocket::close_reason(close_code_, close_reason_), [self = shared_from_this()](beast::error_code) {
          self->writing_ = false;
          self->gone_ = true;
          if (self->slot_ >= 0) self->srv_.pool->close(self->slot_);
        });
      }
      return;
    }
    writing_ = true;
    ws_.text(true);
    ws_.async_write(net::buffer(outq_.front()), [self = shared_from_this()](beast::error_code ec, size_t) {
      self->writing_ = false;
      self->outq_.pop_front();
      if (ec) {
        self->gone_ = true;
        if (self->slot_ >= 0) self->srv_.pool->close(self->slot_);
        return;
      }
      self->write_next();
    });
  }

  void close_after_writes(websocket::close_code code, const std::string& reason) {
    if (closing_) return;
    closing_ = true;
    close_code_ = code;
    close_reason_ = reason.substr(0, 120);  // a close reason must fit in a control frame
    write_next();
  }

  void fail(websocket::close_code code, const std::string& why) {
    if (closing_ || gone_) return;
    if (slot_ >= 0) srv_.pool->close(slot_);
    queue_text(Json{{"error", why}}.dump());
    close_after_writes(code, why);
  }

  websocket::stream<beast::tcp_stream> ws_;
  Server::Impl& srv_;
  bool viewer_;
  beast::flat_buffer buf_;
  StreamHello hello_;
  bool accepted_ = false;  // the WebSocket handshake completed
  bool hello_done_ = false, ended_ = false, closing_ = false, close_sent_ = false, writing_ = false, gone_ = false,
       closed_ = false;
  websocket::close_code close_code_ = websocket::close_code::normal;
  std::string close_reason_ = "end of stream";
  std::unique_ptr<engine::Stream> stream_;  // its analysis on the pool (slot_), its frames into sink_
  std::unique_ptr<engine::FrameQueueSink> sink_;
  engine::FrameLayout layout_;
  int slot_ = -1;
  std::deque<std::string> outq_;
  std::vector<float> scratch_;
  double start_s_ = 0;
  uint64_t samples_in_ = 0, throttled_blocks_ = 0, send_dropped_ = 0, frames_sent_ = 0;
};

namespace {

// One HTTP connection: static files, /healthz, /metrics, or the upgrade to a WebSocket.
class HttpSession : public std::enable_shared_from_this<HttpSession> {
 public:
  HttpSession(tcp::socket socket, Server::Impl& srv) : stream_(std::move(socket)), srv_(srv) {}
  void start() { read(); }

 private:
  void read() {
    req_ = {};
    stream_.expires_after(std::chrono::seconds(30));
    http::async_read(stream_, buf_, req_, [self = shared_from_this()](beast::error_code ec, size_t) { self->on_read(ec); });
  }

  void on_read(beast::error_code ec) {
    if (ec) return;  // closed, timed out or malformed: the connection ends
    const std::string target(req_.target());
    const std::string path = path_of(target);
    const bool upgrade = websocket::is_upgrade(req_);
    const auto host = sv(req_[http::field::host]), origin = sv(req_[http::field::origin]);
    const Refusal refusal = srv_.policy->check(path, upgrade, host, origin, sv(req_[http::field::authorization]), query_param(target, "token"));
    if (refusal != Refusal::none) return refuse(refusal, path, host, origin);
    if (upgrade) {
      if (srv_.stopping) return respond(http::status::service_unavailable, "text/plain", "shutting down\n");
      if (path == "/stream") {
        if (srv_.pool->open_streams() >= srv_.cfg.max_streams)
          return respond(http::status::service_unavailable, "text/plain",
                         "server full: " + std::to_string(srv_.cfg.max_streams) + " streams open\n");
        auto s = std::make_shared<WsSession>(stream_.release_socket(), srv_, false);
        srv_.sessions.push_back(s);
        s->start(std::move(req_));
        return;
      }
      if (path == "/frames") {
        if (query_param(target, "source") != "mic" || !srv_.mic_sink)
          return respond(http::status::not_found, "text/plain", "/frames?source=mic needs `serve --mic`\n");
        auto s = std::make_shared<WsSession>(stream_.release_socket(), srv_, true);
        srv_.sessions.push_back(s);
        s->start(std::move(req_));
        return;
      }
      return respond(http::status::not_found, "text/plain", "no WebSocket at " + path + "\n");
    }
    if (req_.method() != http::verb::get && req_.method() != http::verb::head)
      return respond(http::status::method_not_allowed, "text/plain", "GET only\n");
    if (path == "/healthz") return respond(http::status::ok, "text/plain", "ok\n");
    if (path == "/metrics") return respond(http::status::ok, "text/plain; version=0.0.4", srv_.metrics_text());
    const std::string name = path == "/" ? "index.html" : path.substr(1);
    const auto it = srv_.files.find(name);
    if (it == srv_.files.end()) return respond(http::status::not_found, "text/plain", "not found: " + path + "\n");
    respond(http::status::ok, mime_of(name), it->second);
  }

  void refuse(Refusal r, const std::string& path, std::string_view host, std::string_view origin) {
    srv_.metrics.rejected[static_cast<int>(r) - 1]++;
    beast::error_code ec;
    const auto peer = stream_.socket().remote_endpoint(ec);
    std::string body = srv_.policy->body(r, host, origin);
    std::string line = std::string(req_.method_string()) + " " + path.substr(0, 100) + " from " +
                       (ec ? std::string("?") : peer.address().to_string() + ":" + std::to_string(peer.port())) + ": " + body;
    line.pop_back();  // the body's newline
    srv_.refusal_log.refused(line);
    respond(static_cast<http::status>(srv_.policy->status(r)), "text/plain", std::move(body));
  }

  void respond(http::status status, const std::string& type, std::string body) {
    auto res = std::make_shared<http::response<http::string_body>>(status, req_.version());
    res->set(http::field::server, "speechface");
    res->set(http::field::content_type, type);
    res->set(http::field::cache_control, "no-store");
    res->keep_alive(req_.keep_alive());
    res->body() = std::move(body);
    res->prepare_payload();
    http::async_write(stream_, *res, [self = shared_from_this(), res](beast::error_code ec, size_t) {
      if (!ec && res->keep_alive()) self->read();
      else {
        beast::error_code ignored;
        self->stream_.socket().shutdown(tcp::socket::shutdown_send, ignored);
      }
    });
  }

  beast::tcp_stream stream_;
  Server::Impl& srv_;
  beast::flat_buffer buf_;
  http::request<http::string_body> req_;
};

}  // namespace

void Server::Impl::accept() {
  acceptor.async_accept(net::make_strand(ioc), [this](beast::error_code ec, tcp::socket socket) {
    if (ec) {
      if (ec != net::error::operation_aborted && acceptor.is_open()) accept();
      return;
    }
    std::make_shared<HttpSession>(std::move(socket), *this)->start();
    if (!stopping) accept();
  });
}

void Server::Impl::pump() {
  std::vector<std::string> mic_frames;
  if (mic_sink) {
    engine::FaceFrame f;
    while (mic_sink->pop(f)) mic_frames.push_back(json_frame(f, mic_sink->layout()));
  }
  for (auto& s : sessions) {
    if (s->viewer())
      for (const auto& m : mic_frames) s->broadcast(m);
    s->pump();
  }
  sessions.erase(std::remove_if(sessions.begin(), sessions.end(), [](const auto& s) { return s->closed(); }), sessions.end());
}

std::string Server::Impl::metrics_text() const {
  uint64_t dropped = metrics.frames_dropped.load(), blocks = metrics.audio_blocks_dropped.load();
  for (const auto& s : sessions) s->add_live_counts(&dropped, &blocks);
  std::ostringstream o;
  auto metric = [&](const char* name, const char* type, const char* help, double v) {
    o << "# HELP " << name << " " << help << "\n# TYPE " << name << " " << type << "\n" << name << " " << v << "\n";
  };
  metric("speechface_streams_open", "gauge", "WebSocket audio streams open now.", static_cast<double>(pool->open_streams()));
  metric("speechface_streams_total", "counter", "WebSocket audio streams accepted.", static_cast<double>(metrics.streams_total.load()));
  metric("speechface_frames_total", "counter", "Face frames sent to clients.", static_cast<double>(metrics.frames_total.load()));
  metric("speechface_frames_dropped_total", "counter", "Frames dropped (slow client or sink queue full).", static_cast<double>(dropped));
  metric("speechface_audio_blocks_dropped_total", "counter", "Audio blocks dropped (queue full or faster than real time).",
         static_cast<double>(blocks));
  o << "# HELP speechface_rejected_total Requests refused: a foreign Host, a foreign Origin, no token.\n"
       "# TYPE speechface_rejected_total counter\n";
  for (Refusal r : {Refusal::host, Refusal::origin, Refusal::token})
    o << "speechface_rejected_total{reason=\"" << refusal_name(r) << "\"} " << metrics.rejected[static_cast<int>(r) - 1].load() << "\n";
  const auto& h = metrics.latency;
  o << "# HELP speechface_capture_to_emit_seconds Arrival of a pose's audio to its frame leaving the pool.\n"
       "# TYPE speechface_capture_to_emit_seconds histogram\n";
  for (double le_s : kLatencyBucketsS)
    o << "speechface_capture_to_emit_seconds_bucket{le=\"" << le_s << "\"} " << h.count_at_most(1000.0 * le_s) << "\n";
  o << "speechface_capture_to_emit_seconds_bucket{le=\"+Inf\"} " << h.count() << "\n";
  o << "speechface_capture_to_emit_seconds_sum " << h.sum_ms() / 1000.0 << "\n";
  o << "speechface_capture_to_emit_seconds_count " << h.count() << "\n";
  return o.str();
}

Server::Server(const models::Model& model, const ServeConfig& config) : impl_(std::make_unique<Impl>(model, config)) {
  auto& d = *impl_;
  d.calibration = models::calibrate_controls(model);
  d.web_dir = find_web_dir(config.web_dir);
  namespace fs = std::filesystem;
  std::error_code ec;
  if (!d.web_dir.empty() && fs::is_directory(d.web_dir, ec))
    for (const auto& e : fs::directory_iterator(d.web_dir, ec)) {
      if (!e.is_regular_file()) continue;
      std::ifstream in(e.path(), std::ios::binary);
      std::stringstream ss;
      ss << in.rdbuf();
      d.files[e.path().filename().string()] = ss.str();
    }
  if (!d.files.count("index.html"))
    throw std::runtime_error("serve: the viewer's files are not at '" + d.web_dir + "' (index.html missing; see --web-dir)");
  d.pool = std::make_unique<engine::StreamPool>(config.threads, config.max_streams, &d.model, config.stream.weighter);
  beast::error_code bec;
  const auto addr = net::ip::make_address(config.host, bec);
  if (bec) throw std::runtime_error("serve: --listen " + config.host + ": not an IP address");
  const tcp::endpoint ep{addr, static_cast<unsigned short>(config.port)};
  d.acceptor.open(ep.protocol(), bec);
  if (!bec) d.acceptor.set_option(net::socket_base::reuse_address(true), bec);
  if (!bec) d.acceptor.bind(ep, bec);
  if (!bec) d.acceptor.listen(net::socket_base::max_listen_connections, bec);
  if (bec) throw std::runtime_error("serve: cannot listen on " + config.host + ":" + std::to_string(config.port) + ": " + bec.message());
  d.policy = std::make_unique<RequestPolicy>(config.host, d.acceptor.local_endpoint().port(), config.allow_origins, config.allow_hosts,
                                             config.token);
  if (config.mic) {
    engine::SessionConfig sc;
    sc.stream = config.stream;
    sc.device = true;
    d.mic_sink = std::make_unique<engine::FrameQueueSink>(kStreamFrameQueue, &d.metrics.latency);
    CaptureConfig cc;
    cc.backend = parse_backend(config.mic_backend);
    cc.device = config.mic_device;
    d.mic_session = std::make_unique<engine::LiveSession>(
        model, sc, [&](engine::BlockQueue& q) { return open_capture(cc, q); }, *d.mic_sink);
  }
}

Server::~Server() {
  if (impl_->mic_thread.joinable()) {
    impl_->mic_stop = 1;
    impl_->mic_thread.join();
  }
}

int Server::port() const { return impl_->acceptor.local_endpoint().port(); }
std::string Server::web_dir() const { return impl_->web_dir; }
std::vector<std::string> Server::accepted_origins() const { return impl_->policy->accepted_origins(); }

void Server::run(const std::atomic<int>* stop_flag) {
  auto& d = *impl_;
  if (d.mic_session)
    d.mic_thread = std::thread([&d] {
      const auto out = d.mic_session->run(&d.mic_stop);
      d.mic_error = out.error;
    });
  d.accept();
  double drain_deadline = 0;
  std::function<void(beast::error_code)> tick = [&](beast::error_code) {
    d.pump();
    if (!d.stopping && stop_flag && stop_flag->load()) {  // drain: no new connections, streams end
      d.stopping = true;
      beast::error_code ignored;
      d.acceptor.close(ignored);
      for (auto& s : d.sessions) s->shut_down();
      drain_deadline = engine::steady_now_s() + d.cfg.drain_s;
    }
    if (d.stopping && (d.sessions.empty() || engine::steady_now_s() > drain_deadline)) {
      d.ioc.stop();
      return;
    }
    d.pump_timer.expires_after(kPumpPeriod);
    d.pump_timer.async_wait(tick);
  };
  d.pump_timer.expires_after(kPumpPeriod);
  d.pump_timer.async_wait(tick);
  d.ioc.run();
  // Streams still open after the drain deadline: end them and wait for the pool to let go.
  for (auto& s : d.sessions) s->shut_down();
  const double hard = engine::steady_now_s() + 2.0;
  while (!d.sessions.empty() && engine::steady_now_s() < hard) {
    d.ioc.restart();
    d.ioc.poll();
    d.pump();
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  d.sessions.clear();
  if (d.mic_thread.joinable()) {
    d.mic_stop = 1;
    d.mic_thread.join();
  }
  d.pool->stop();
}

}  // namespace speechface::io
