// speechface io: `speechface serve`, the avatar-feed server (HTTP + WebSocket, Boost.Beast). --threads
// loops, an io_context and a thread each; a connection lives on one loop, and its stream's analysis
// runs there, in the handler that received the audio (docs/SERVE.md, "Inside").
//
//   GET /            the browser viewer (web/, installed in share/speechface/web)
//   GET /healthz     "ok" (never needs the token)
//   GET /metrics     Prometheus text
//   WS  /stream      hello (JSON) -> binary audio ... -> {"end": true}; back: {"hello": {...}}, one JSON
//                    frame per 60 Hz pose (the `live --sink jsonl` object; or with "frames": "binary",
//                    binary messages of one or more frames: frame_binary.h), {"end": {...}}; errors as
//                    {"error": "..."} then a close code (docs/PROTOCOL.md)
//   WS  /frames?source=mic   (serve --mic) the server's own microphone pipeline, to any number of viewers
//
// Who may connect: docs/PROTOCOL.md ("Who may connect") and io/request_policy.h: a foreign Host gets
// 421, a foreign Origin on an upgrade 403, a missing token 401; each counted in
// speechface_rejected_total{reason} and logged (at most kLogBurst lines a kLogWindowS).
//
// Bad input never disturbs other streams: each connection has its own pipeline and queues; a slow
// client loses frames (counted), never blocks its loop.
#pragma once

#include <atomic>
#include <memory>
#include <string>
#include <vector>

#include "engine/stream.h"
#include "models/model.h"

namespace speechface::io {

struct ServeConfig {
  std::string host = "127.0.0.1";  // loopback unless told otherwise
  int port = 8080;                 // 0: any free port (see Server::port())
  int threads = 2;                 // loops: network and analysis threads (one io_context each)
  size_t max_streams = 256;
  std::string web_dir;             // "" = the installed share/speechface/web, else the source tree's web/
  // Who may connect (io/request_policy.h): besides the server's own origin and names, these; "*" opts out.
  std::vector<std::string> allow_origins;  // WebSocket upgrades' Origin, exact scheme://host:port
  std::vector<std::string> allow_hosts;    // Host header names (name or name:port)
  std::string token;               // "" = none; else "Authorization: Bearer T" or ?token=T (not /healthz)
  size_t max_message_bytes = 1 << 20;
  double max_speed = 4.0;          // audio faster than this x real time (after a 1 s burst) is dropped, counted
  size_t send_queue_frames = 120;  // frames waiting for a slow client; beyond: dropped, counted
  engine::StreamConfig stream;     // analysis settings for every stream
  std::string model_name = "built-in";
  bool mic = false;                // also run the server's microphone pipeline for /frames?source=mic
  std::string mic_backend = "portaudio", mic_device;
  double drain_s = 2.0;            // SIGTERM: how long streams get to finish and close
  // SIGTERM behind a load balancer: first this long unready (/healthz and new streams 503, open
  // streams go on) so the balancer's health check stops sending calls, then the drain.
  double unready_s = 0;
};

class Server {
 public:
  Server(const models::Model& model, const ServeConfig& config);  // binds; throws naming host:port
  ~Server();
  int port() const;
  // Serves until *stop_flag is non-zero, then (after unready_s unready) drains: streams' input ends,
  // their last frames are sent, each closes with 1001, within drain_s.
  void run(const std::atomic<int>* stop_flag);
  std::string web_dir() const;
  std::vector<std::string> accepted_origins() const;  // for the start-up line

  struct Impl;  // (public name, private definition: server.cpp's sessions use it)

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace speechface::io
