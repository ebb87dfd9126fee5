// speechface serve: the server (server.h): the listener, the loops (a network thread each), HTTP
// (files, /healthz, /metrics, who may connect), the upgrade to a WebSocket (ws_session.cpp), the drain.
#include "server.h"

#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

#include "io/capture.h"
#include "io/frame_text.h"
#include "io/platform.h"
#include "server_impl.h"
#include "ws_session.h"

#ifndef SPEECHFACE_WEB_SOURCE_DIR
#define SPEECHFACE_WEB_SOURCE_DIR ""
#endif

namespace speechface::io {
namespace {

std::string mime_of(const std::string& name) {
  const auto dot = name.rfind('.');
  const std::string ext = dot == std::string::npos ? "" : name.substr(dot + 1);
  if (ext == "html") return "text/html; charset=utf-8";
  if (ext == "js" || ext == "mjs") return "text/javascript; charset=utf-8";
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
  const fs::path exe = platform::executable_path();
  if (!exe.empty()) {
    const fs::path installed = exe.parent_path().parent_path() / "share" / "speechface" / "web";
    if (fs::exists(installed / "index.html", ec)) {
      const std::u8string u = installed.u8string();
      return std::string(u.begin(), u.end());
    }
  }
  return SPEECHFACE_WEB_SOURCE_DIR;
}

}  // namespace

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

namespace {
std::string_view sv(beast::string_view s) { return {s.data(), s.size()}; }

std::string path_of(const std::string& target) { return target.substr(0, target.find('?')); }

}  // namespace


namespace {

// One HTTP connection: static files, /healthz, /metrics, or the upgrade to a WebSocket.
class HttpSession : public std::enable_shared_from_this<HttpSession> {
 public:
  HttpSession(tcp::socket socket, Server::Impl& srv, Loop& loop) : stream_(std::move(socket)), srv_(srv), loop_(loop) {}
  ~HttpSession() {
    if (!upgraded_) loop_.n_sessions.fetch_sub(1, std::memory_order_relaxed);  // else the WebSocket's, until it closes
  }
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
      if (srv_.stopping || srv_.unready) return respond(http::status::service_unavailable, "text/plain", "draining: shutting down\n");
      if (path == "/stream") {
        if (srv_.streams_open.load() >= srv_.cfg.max_streams)
          return respond(http::status::service_unavailable, "text/plain",
                         "server full: " + std::to_string(srv_.cfg.max_streams) + " streams open\n");
        return to_websocket(false);
      }
      if (path == "/frames") {
        if (query_param(target, "source") != "mic" || !srv_.mic_sink)
          return respond(http::status::not_found, "text/plain", "/frames?source=mic needs `serve --mic`\n");
        return to_websocket(true);
      }
      return respond(http::status::not_found, "text/plain", "no WebSocket at " + path + "\n");
    }
    if (req_.method() != http::verb::get && req_.method() != http::verb::head)
      return respond(http::status::method_not_allowed, "text/plain", "GET only\n");
    if (path == "/healthz")  // unready while draining: a load balancer's check takes the replica out
      return srv_.unready || srv_.stopping ? respond(http::status::service_unavailable, "text/plain", "draining\n")
                                           : respond(http::status::ok, "text/plain", "ok\n");
    if (path == "/metrics") return respond(http::status::ok, "text/plain; version=0.0.4", srv_.metrics_text());
    const std::string name = path == "/" ? "index.html" : path.substr(1);
    const auto it = srv_.files.find(name);
    if (it == srv_.files.end()) return respond(http::status::not_found, "text/plain", "not found: " + path + "\n");
    respond(http::status::ok, mime_of(name), it->second);
  }

  void to_websocket(bool viewer) {
    auto s = make_ws_session(stream_.release_socket(), srv_, loop_, viewer);
    loop_.sessions.push_back(s);
    upgraded_ = true;
    s->start(std::move(req_));
  }

  void refuse(Refusal r, const std::string& path, std::string_view host, std::string_view origin) {
    srv_.metrics.rejected[static_cast<int>(r) - 1]++;
    beast::error_code ec;
    const auto peer = stream_.socket().remote_endpoint(ec);
    std::string body = srv_.policy->body(r, host, origin);
    std::string line = std::string(req_.method_string()) + " " + path.substr(0, 100) + " from " +
                       (ec ? std::string("?") : peer.address().to_string() + ":" + std::to_string(peer.port())) + ": " + body;
    line.pop_back();  // the body's newline
    {
      std::lock_guard<std::mutex> lock(srv_.refusal_mutex);
      srv_.refusal_log.refused(line);
    }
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
  Loop& loop_;
  bool upgraded_ = false;
  beast::flat_buffer buf_;
  http::request<http::string_body> req_;
};

}  // namespace

Server::Impl::Impl(const models::Model& m, const ServeConfig& c)
    : model(m), cfg(c), loops([&] {
        std::vector<std::unique_ptr<Loop>> v;
        for (int i = 0; i < std::max(1, c.threads); ++i) v.push_back(std::make_unique<Loop>());
        return v;
      }()),
      acceptor(loops[0]->ioc) {}

size_t Server::Impl::least_loaded() const {
  size_t best = 0;
  for (size_t i = 1; i < loops.size(); ++i)
    if (loops[i]->n_sessions.load(std::memory_order_relaxed) < loops[best]->n_sessions.load(std::memory_order_relaxed)) best = i;
  return best;
}

bool Server::Impl::reserve_stream() {
  if (streams_open.fetch_add(1, std::memory_order_relaxed) < cfg.max_streams) return true;
  release_stream();
  return false;
}

void Server::Impl::accept() {
  // Each connection goes to the loop with the fewest, and lives there: its HTTP, its WebSocket, its stream.
  Loop& loop = *loops[least_loaded()];
  loop.n_sessions.fetch_add(1, std::memory_order_relaxed);
  acceptor.async_accept(loop.ioc, [this, &loop](beast::error_code ec, tcp::socket socket) {
    if (ec) {
      loop.n_sessions.fetch_sub(1, std::memory_order_relaxed);
      if (ec != net::error::operation_aborted && acceptor.is_open()) accept();
      return;
    }
    net::post(loop.ioc, [this, &loop, socket = std::move(socket)]() mutable {
      std::make_shared<HttpSession>(std::move(socket), *this, loop)->start();
    });
    if (!stopping) accept();
  });
}

void Server::Impl::pump(Loop& loop) {
  auto& ss = loop.sessions;
  const auto before = ss.size();
  ss.erase(std::remove_if(ss.begin(), ss.end(), [](const auto& s) { return s->closed(); }), ss.end());
  loop.n_sessions.fetch_sub(before - ss.size(), std::memory_order_relaxed);
}

void Server::Impl::broadcast_mic() {
  auto frames = std::make_shared<std::vector<std::string>>();
  engine::FaceFrame f;
  while (mic_sink->pop(f)) frames->push_back(json_frame(f, mic_sink->layout()));
  if (frames->empty()) return;
  for (auto& l : loops)
    net::post(l->ioc, [frames, &loop = *l] {
      for (auto& s : loop.sessions)
        if (s->viewer())
          for (const auto& m : *frames) s->broadcast(m);
    });
}

std::string Server::Impl::metrics_text() const {
  const uint64_t dropped = metrics.frames_dropped.load(), blocks = metrics.audio_blocks_dropped.load();
  std::ostringstream o;
  auto metric = [&](const char* name, const char* type, const char* help, double v) {
    o << "# HELP " << name << " " << help << "\n# TYPE " << name << " " << type << "\n" << name << " " << v << "\n";
  };
  metric("speechface_streams_open", "gauge", "WebSocket audio streams open now.", static_cast<double>(streams_open.load()));
  o << "# HELP speechface_replica_info This process: its replica id starts every stream_id it hands out.\n"
       "# TYPE speechface_replica_info gauge\n"
       "speechface_replica_info{replica_id=\"" << replica_id << "\"} 1\n";
  metric("speechface_draining", "gauge", "1 from SIGTERM on: /healthz answers 503 and new streams are refused.", unready || stopping ? 1 : 0);
  metric("speechface_streams_total", "counter", "WebSocket audio streams accepted.", static_cast<double>(metrics.streams_total.load()));
  metric("speechface_frames_total", "counter", "Face frames sent to clients.", static_cast<double>(metrics.frames_total.load()));
  metric("speechface_frames_dropped_total", "counter", "Frames dropped (a slow client).", static_cast<double>(dropped));
  metric("speechface_audio_blocks_dropped_total", "counter", "Audio blocks dropped (queue full or faster than real time).",
         static_cast<double>(blocks));
  o << "# HELP speechface_rejected_total Requests refused: a foreign Host, a foreign Origin, no token.\n"
       "# TYPE speechface_rejected_total counter\n";
  for (Refusal r : {Refusal::host, Refusal::origin, Refusal::token})
    o << "speechface_rejected_total{reason=\"" << refusal_name(r) << "\"} " << metrics.rejected[static_cast<int>(r) - 1].load() << "\n";
  const auto& h = metrics.latency;
  o << "# HELP speechface_capture_to_emit_seconds Arrival of a pose's audio to its frame leaving the engine.\n"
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
  if (model.low_latency_twin) d.twin_calibration = models::calibrate_controls(*model.low_latency_twin);
  d.web_dir = find_web_dir(config.web_dir);
  {
    std::random_device rd;
    char id[9];
    std::snprintf(id, sizeof id, "%08x", static_cast<unsigned>(rd()));
    d.replica_id = id;
  }
  namespace fs = std::filesystem;
  std::error_code ec;
  if (!d.web_dir.empty() && fs::is_directory(platform::native_path(d.web_dir), ec))
    // Subfolders too (vendor/: three.js, from scripts/web-deps.sh), but not npm's node_modules/.
    for (auto it = fs::recursive_directory_iterator(platform::native_path(d.web_dir), ec); !ec && it != fs::recursive_directory_iterator(); it.increment(ec)) {
      const std::string leaf = it->path().filename().string();
      if (it->is_directory() && (leaf == "node_modules" || leaf.front() == '.')) {
        it.disable_recursion_pending();
        continue;
      }
      if (!it->is_regular_file()) continue;
      std::ifstream in(it->path(), std::ios::binary);
      std::stringstream ss;
      ss << in.rdbuf();
      d.files[fs::relative(it->path(), platform::native_path(d.web_dir)).generic_string()] = ss.str();
    }
  if (!d.files.count("index.html"))
    throw std::runtime_error("serve: the viewer's files are not at '" + d.web_dir + "' (index.html missing; see --web-dir)");
  for (auto& l : d.loops) {  // the scratch every stream of the loop shares, fitted to both models
    l->scratch.fit(d.model.codebook, config.stream.weighter);
    if (d.model.low_latency_twin) l->scratch.fit(d.model.low_latency_twin->codebook, config.stream.weighter);
  }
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
  // Every loop's tick: its closed sessions out, and in the drain its sessions' end, then its stop.
  // loops[0]'s also watches the stop flag and, with --mic, hands the mic's frames out (every 2 ms).
  std::atomic<double> drain_deadline{0};
  double unready_until = 0;
  std::vector<std::function<void(beast::error_code)>> ticks(d.loops.size());
  for (size_t i = 0; i < d.loops.size(); ++i) {
    Loop& loop = *d.loops[i];
    const auto period = i == 0 && d.mic_sink ? kPumpPeriod : kSweepPeriod;
    ticks[i] = [&, i, period](beast::error_code) {
      if (i == 0) {
        if (d.mic_sink) d.broadcast_mic();
        const double now_s = engine::steady_now_s();
        if (!d.unready && !d.stopping && stop_flag && stop_flag->load()) {
          d.unready = true;  // first unready (health 503, open streams go on), then the drain
          unready_until = now_s + d.cfg.unready_s;
        }
        if (d.unready && !d.stopping && now_s >= unready_until) {  // drain: no new connections, streams end
          drain_deadline = now_s + d.cfg.drain_s;
          d.stopping = true;
          beast::error_code ignored;
          d.acceptor.close(ignored);
          for (auto& l : d.loops)
            net::post(l->ioc, [&loop = *l] {
              for (auto& s : loop.sessions) s->shut_down();
            });
        }
      }
      d.pump(loop);
      if (d.stopping && (loop.sessions.empty() || engine::steady_now_s() > drain_deadline.load())) {
        loop.ioc.stop();
        return;
      }
      loop.pump_timer.expires_after(period);
      loop.pump_timer.async_wait(ticks[i]);
    };
    loop.pump_timer.expires_after(period);
    loop.pump_timer.async_wait(ticks[i]);
  }
  for (size_t i = 1; i < d.loops.size(); ++i) d.loops[i]->thread = std::thread([&loop = *d.loops[i]] { loop.ioc.run(); });
  d.loops[0]->ioc.run();
  for (size_t i = 1; i < d.loops.size(); ++i) d.loops[i]->thread.join();
  // Past the drain's deadline: what is still open goes without its close.
  for (auto& l : d.loops) l->sessions.clear();
  if (d.mic_thread.joinable()) {
    d.mic_stop = 1;
    d.mic_thread.join();
  }
  d.builder.join();
}

}  // namespace speechface::io
