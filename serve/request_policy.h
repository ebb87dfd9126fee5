// speechface io: who may use `serve` (the rules of docs/PROTOCOL.md "Who may connect").
//
// Browsers send the page's own Origin on every WebSocket upgrade and apply no same-origin policy to
// it, and a page on a name that rebinds to 127.0.0.1 reaches loopback servers as its own origin. So,
// as Jupyter and webpack-dev-server do:
//   - Host: a request's Host must name this server (the listen address, localhost, 127.0.0.1 or
//     [::1], with its port) or a name given with --allow-host (DNS rebinding);
//   - Origin: a WebSocket upgrade with an Origin must come from this server's own origin or one given
//     with --allow-origin (cross-site WebSocket hijacking); no Origin at all is a native client;
//   - the token (--token) is compared in constant time.
// Pure functions on header text: no sockets, so the unit tests and the fuzz target call them directly.
#pragma once

#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace speechface::io {

// An origin or a host, normalised: scheme and host lower case, a trailing dot dropped, IP literals in
// their canonical text (IPv6 without brackets), the port explicit (80 for http/ws, 443 for https/wss).
struct Endpoint {
  std::string scheme;  // "" for a Host header
  std::string host;
  int port = 0;
  bool operator==(const Endpoint&) const = default;
};

// "scheme://host[:port]" as browsers send it in Origin; nullopt for "null" and anything else.
std::optional<Endpoint> parse_origin(std::string_view text);
// "host[:port]" (a Host header or --allow-host); a missing port is default_port (0: "any port").
std::optional<Endpoint> parse_host(std::string_view text, int default_port);

bool constant_time_equal(std::string_view a, std::string_view b);

enum class Refusal { none, host, origin, token };
const char* refusal_name(Refusal r);  // "host", "origin", "token" (the /metrics label)

class RequestPolicy {
 public:
  // listen_host as given to --listen (brackets removed), port the bound one. Throws
  // std::invalid_argument naming the flag and value for a malformed --allow-origin / --allow-host.
  RequestPolicy(const std::string& listen_host, int port, const std::vector<std::string>& allow_origins,
                const std::vector<std::string>& allow_hosts, std::string token);

  bool host_allowed(std::string_view host_header) const;      // "" (HTTP/1.0, no Host): allowed
  bool origin_allowed(std::string_view origin_header) const;  // "" (no Origin): allowed
  // The token from "Authorization: Bearer T" or ?token=T; always true without --token.
  bool token_allowed(std::string_view authorization, std::string_view query_token) const;

  // The first rule a request breaks. GET /healthz is exempt from all three (it tells nothing; an
  // upgrade to it is not); the origin is checked on WebSocket upgrades only (a cross-origin fetch
  // cannot read our answers).
  Refusal check(std::string_view path, bool upgrade, std::string_view host, std::string_view origin,
                std::string_view authorization, std::string_view query_token) const;
  // The HTTP answer to a refusal: 421, 403 or 401, and a one-line body naming the flag that allows it.
  int status(Refusal r) const;
  std::string body(Refusal r, std::string_view host, std::string_view origin) const;

  bool any_origin() const { return any_origin_; }
  bool any_host() const { return any_host_; }
  std::vector<std::string> accepted_origins() const;  // for the start-up line ("*" when opted out)

 private:
  std::vector<Endpoint> origins_;  // exact scheme, host and port
  std::vector<Endpoint> hosts_;    // port 0 = any port
  bool any_origin_ = false, any_host_ = false;
  std::string token_;
};

}  // namespace speechface::io
