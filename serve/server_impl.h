// speechface serve, internal: what the server (server.cpp) and its WebSocket sessions (ws_session.cpp)
// share: the constants, the counters, the server's state.
#pragma once

#include <atomic>
#include <utility>
#include <boost/asio.hpp>
#include <boost/beast.hpp>
#include <chrono>
#include <iostream>
#include <map>
#include <mutex>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <boost/asio/thread_pool.hpp>
#include <vector>

#include "engine/frame_queue_sink.h"
#include "engine/session.h"
#include "engine/stream.h"
#include "models/controls.h"
#include "request_policy.h"
#include "server.h"

namespace speechface::io {

namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
namespace net = boost::asio;
using tcp = net::ip::tcp;
using Json = nlohmann::json;

constexpr auto kPumpPeriod = std::chrono::milliseconds(2);    // loops[0] with --mic: its frames out
constexpr auto kSweepPeriod = std::chrono::milliseconds(20);  // every loop: closed sessions out, the drain
constexpr size_t kStreamFrameQueue = 128;    // the mic: ~2 s of frames, its session thread -> loops[0]
constexpr double kBurstS = 1.0;              // audio allowed ahead of real time before throttling
constexpr int kSendBufferBytes = 64 * 1024;  // per WebSocket: about 1 s of frames in the kernel
// /metrics' capture-to-emit histogram buckets (bin edges of engine::SharedLatencyHistogram).
constexpr double kLatencyBucketsS[] = {0.01, 0.02, 0.03, 0.04, 0.05, 0.06, 0.075, 0.1, 0.15, 0.2, 0.5, 1.0};

std::string query_param(const std::string& target, const std::string& key);  // "" when absent

struct Metrics {
  std::atomic<uint64_t> streams_total{0}, frames_total{0}, frames_dropped{0}, audio_blocks_dropped{0};
  std::atomic<uint64_t> rejected[3] = {};  // host, origin, token
  engine::SharedLatencyHistogram latency;
};

// One stderr line per refusal, but a flood of them cannot fill the log: at most kLogBurst lines in
// any kLogWindowS, then one line saying how many were not logged (under Impl::refusal_mutex).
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

class WsSession;

// One network thread: its own io_context (no strands: one thread runs it), the sessions accepted onto
// it, and the weigher scratch its streams share (it stays in that core's cache from stream to stream).
// Each session drives its own engine::Stream right where its audio arrives, so a frame leaves in the
// handler that received the audio that completed it: no queue, no hand-off, no other thread.
struct Loop {
  net::io_context ioc{1};
  net::steady_timer pump_timer{ioc};
  std::vector<std::shared_ptr<WsSession>> sessions;  // this loop's thread only
  std::atomic<size_t> n_sessions{0};                 // read by the acceptor to balance the loops
  models::WeighterScratch scratch;
  std::thread thread;
};

struct Server::Impl {
  const models::Model& model;
  ServeConfig cfg;
  models::ControlCalibration calibration;
  // A hello's "low_latency" runs engine::resolve_preset's model: the twin's calibration (if it has one).
  models::ControlCalibration twin_calibration;
  std::string web_dir;
  std::map<std::string, std::string> files;  // name -> content (loaded at start)
  std::vector<std::unique_ptr<Loop>> loops;  // cfg.threads; loops[0] also runs the acceptor and the control tick
  tcp::acceptor acceptor;
  // Streams are built here, off the network threads (allocation and the budget's timed frames), and
  // handed back to their session's loop.
  net::thread_pool builder{1};
  double built_compute_s[2] = {-1, -1};  // the builder's: the first stream's timed frame, per model (default, low-latency)
  Metrics metrics;
  std::atomic<size_t> streams_open{0};
  std::atomic<bool> stopping{false};
  std::atomic<bool> unready{false};   // SIGTERM's first unready_s: /healthz and new streams 503
  std::string replica_id;             // random at start: a hello's stream_id is replica_id-N
  std::atomic<uint64_t> streams_started{0};
  // --mic: the server's own microphone through a LiveSession on its own thread
  std::unique_ptr<engine::FrameQueueSink> mic_sink;
  std::unique_ptr<engine::LiveSession> mic_session;
  std::thread mic_thread;
  std::atomic<int> mic_stop{0};
  std::string mic_error;

  std::unique_ptr<RequestPolicy> policy;  // made once the port is bound
  std::mutex refusal_mutex;               // the loops share the refusal log (never on a frame's path)
  RefusalLog refusal_log;

  Impl(const models::Model& m, const ServeConfig& c);
  void accept();
  void pump(Loop& loop);            // every loop, every pump period: closed sessions out
  void broadcast_mic();             // loops[0]: the mic's frames to the viewers on every loop
  size_t least_loaded() const;      // the loop a new connection goes to
  // Reserves one of --max-streams (false: full); release_stream() gives it back.
  bool reserve_stream();
  void release_stream() { streams_open.fetch_sub(1, std::memory_order_relaxed); }
  std::string metrics_text() const;
};

}  // namespace speechface::io
