// speechface serve, internal: one WebSocket connection, a client's /stream (its own engine::Stream on
// the server's pool) or a /frames viewer of the server's microphone. Network thread only.
#pragma once

#include "server_impl.h"

namespace speechface::io {

class WsSession {
 public:
  virtual ~WsSession() = default;
  virtual void start(boost::beast::http::request<boost::beast::http::string_body> req) = 0;  // the upgrade request
  // Every pump period: frames to the client, the stream's end, the close.
  virtual void pump() = 0;
  virtual void broadcast(const std::string& text) = 0;  // viewers of the mic
  virtual bool closed() const = 0;
  virtual bool viewer() const = 0;
  // Live counts for /metrics (finished streams are in the server's counters).
  virtual void add_live_counts(uint64_t* frames_dropped, uint64_t* blocks_dropped) const = 0;
  virtual void shut_down() = 0;  // SIGTERM: end the input, send what remains, close 1001
};

std::shared_ptr<WsSession> make_ws_session(boost::asio::ip::tcp::socket socket, Server::Impl& server, bool viewer);

}  // namespace speechface::io
