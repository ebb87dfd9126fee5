// speechface serve, internal: one WebSocket connection, a client's /stream (its own engine::Stream,
// driven where its audio arrives) or a /frames viewer of the server's microphone. Runs on its loop's
// thread only.
#pragma once

#include "server_impl.h"

namespace speechface::io {

class WsSession {
 public:
  virtual ~WsSession() = default;
  virtual void start(boost::beast::http::request<boost::beast::http::string_body> req) = 0;  // the upgrade request
  virtual void broadcast(const std::string& text) = 0;  // viewers of the mic
  virtual bool closed() = 0;  // nothing of it is left in flight: the loop may let it go
  virtual bool viewer() const = 0;
  virtual void shut_down() = 0;  // the drain: end the input, send what remains, close 1001
};

std::shared_ptr<WsSession> make_ws_session(boost::asio::ip::tcp::socket socket, Server::Impl& server, Loop& loop, bool viewer);

}  // namespace speechface::io
