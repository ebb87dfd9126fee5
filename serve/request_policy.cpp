#include "request_policy.h"

#include <boost/asio/ip/address_v6.hpp>

#include <algorithm>
#include <cctype>
#include <stdexcept>

namespace speechface::io {
namespace {

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  return s;
}

std::string lower(std::string_view s) {
  std::string out(s);
  for (char& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

int default_port_of(const std::string& scheme) {
  if (scheme == "http" || scheme == "ws") return 80;
  if (scheme == "https" || scheme == "wss") return 443;
  return 0;
}

// "" -> fallback; digits only, 0-65535; -1 if malformed.
int parse_port(std::string_view s, int fallback) {
  if (s.empty()) return fallback;
  if (s.size() > 5) return -1;
  int v = 0;
  for (char c : s) {
    if (c < '0' || c > '9') return -1;
    v = v * 10 + (c - '0');
  }
  return v <= 65535 ? v : -1;
}

// A host name or IPv4 literal: letters, digits, '-', '_', '.'; lower case, one trailing dot dropped
// ("localhost." is the same name), an IPv4 literal in dotted-quad form.
std::optional<std::string> normal_name(std::string_view s) {
  if (s.empty() || s.size() > 253 + 1) return std::nullopt;
  for (char c : s)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_' || c == '.')) return std::nullopt;
  std::string name = lower(s);
  if (name.back() == '.') name.pop_back();
  if (name.empty() || name.back() == '.') return std::nullopt;
  return name;
}

std::optional<std::string> normal_ipv6(std::string_view s) {
  // The canonical text of an IPv6 literal (Asio: inet_pton/inet_ntop, or Winsock's); no scope ids.
  if (s.find('%') != std::string_view::npos) return std::nullopt;
  boost::system::error_code ec;
  const auto a = boost::asio::ip::make_address_v6(std::string(s), ec);
  if (ec) return std::nullopt;
  return a.to_string();
}

// "host[:port]" or "[v6][:port]".
std::optional<Endpoint> parse_authority(std::string_view s, int default_port) {
  Endpoint e;
  std::string_view port;
  if (!s.empty() && s.front() == '[') {
    const auto close = s.find(']');
    if (close == std::string_view::npos) return std::nullopt;
    const auto v6 = normal_ipv6(s.substr(1, close - 1));
    if (!v6) return std::nullopt;
    e.host = *v6;
    const std::string_view rest = s.substr(close + 1);
    if (!rest.empty()) {
      if (rest.front() != ':') return std::nullopt;
      port = rest.substr(1);
    }
  } else {
    const auto colon = s.find(':');
    if (colon != std::string_view::npos && s.find(':', colon + 1) != std::string_view::npos) return std::nullopt;
    const auto name = normal_name(s.substr(0, colon));
    if (!name) return std::nullopt;
    e.host = *name;
    if (colon != std::string_view::npos) port = s.substr(colon + 1);
  }
  e.port = parse_port(port, default_port);
  if (e.port < 0) return std::nullopt;
  return e;
}

std::string show(const Endpoint& e) {
  const std::string host = e.host.find(':') != std::string::npos ? "[" + e.host + "]" : e.host;
  std::string s = e.scheme.empty() ? host : e.scheme + "://" + host;
  if (e.port && e.port != default_port_of(e.scheme)) s += ":" + std::to_string(e.port);
  return s;
}

}  // namespace

std::optional<Endpoint> parse_origin(std::string_view text) {
  text = trim(text);
  const auto sep = text.find("://");
  if (sep == std::string_view::npos || sep == 0) return std::nullopt;  // "null" included
  const std::string scheme = lower(text.substr(0, sep));
  if (!std::isalpha(static_cast<unsigned char>(scheme[0]))) return std::nullopt;
  for (char c : scheme)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '+' || c == '-' || c == '.')) return std::nullopt;
  auto e = parse_authority(text.substr(sep + 3), default_port_of(scheme));
  if (!e) return std::nullopt;
  e->scheme = scheme;
  return e;
}

std::optional<Endpoint> parse_host(std::string_view text, int default_port) {
  return parse_authority(trim(text), default_port);
}

bool constant_time_equal(std::string_view a, std::string_view b) {
  // Every byte of the expected value is read whatever the guess, so the time says nothing of how
  // many leading bytes were right.
  unsigned diff = a.size() == b.size() ? 0u : 1u;
  for (size_t i = 0; i < a.size(); ++i) diff |= static_cast<unsigned char>(a[i]) ^ static_cast<unsigned char>(i < b.size() ? b[i] : 0);
  return diff == 0;
}

const char* refusal_name(Refusal r) {
  switch (r) {
    case Refusal::host: return "host";
    case Refusal::origin: return "origin";
    case Refusal::token: return "token";
    case Refusal::none: break;
  }
  return "none";
}

RequestPolicy::RequestPolicy(const std::string& listen_host, int port, const std::vector<std::string>& allow_origins,
                             const std::vector<std::string>& allow_hosts, std::string token)
    : token_(std::move(token)) {
  std::vector<std::string> own_hosts = {"localhost", "127.0.0.1", "::1"};
  if (const auto v6 = normal_ipv6(listen_host)) own_hosts.push_back(*v6);
  else if (const auto name = normal_name(listen_host)) own_hosts.push_back(*name);
  for (const auto& h : own_hosts) {
    if (std::find(hosts_.begin(), hosts_.end(), Endpoint{"", h, port}) != hosts_.end()) continue;
    hosts_.push_back({"", h, port});
    origins_.push_back({"http", h, port});
  }
  for (const auto& o : allow_origins) {
    if (o == "*") {
      any_origin_ = true;
      continue;
    }
    std::string_view v = o;
    if (v.size() > 1 && v.back() == '/' && v.find("://") != std::string_view::npos && v.find('/', v.find("://") + 3) == v.size() - 1)
      v.remove_suffix(1);  // "https://app.example/" as copied from an address bar
    const auto e = parse_origin(v);
    if (!e) throw std::invalid_argument("--allow-origin '" + o + "': expected scheme://host[:port] (e.g. https://app.example) or '*'");
    origins_.push_back(*e);
  }
  for (const auto& h : allow_hosts) {
    if (h == "*") {
      any_host_ = true;
      continue;
    }
    const auto e = parse_host(h, 0);
    if (!e) throw std::invalid_argument("--allow-host '" + h + "': expected a host name or address, optionally with :port, or '*'");
    hosts_.push_back(*e);
  }
}

bool RequestPolicy::host_allowed(std::string_view host_header) const {
  if (any_host_ || trim(host_header).empty()) return true;
  const auto e = parse_host(host_header, 80);
  if (!e) return false;
  return std::any_of(hosts_.begin(), hosts_.end(), [&](const Endpoint& h) { return h.host == e->host && (h.port == 0 || h.port == e->port); });
}

bool RequestPolicy::origin_allowed(std::string_view origin_header) const {
  if (any_origin_ || trim(origin_header).empty()) return true;
  const auto e = parse_origin(origin_header);
  if (!e) return false;  // "null" (sandboxed frames, file: pages) and garbage
  return std::find(origins_.begin(), origins_.end(), *e) != origins_.end();
}

bool RequestPolicy::token_allowed(std::string_view authorization, std::string_view query_token) const {
  if (token_.empty()) return true;
  constexpr std::string_view kBearer = "Bearer ";
  if (authorization.substr(0, kBearer.size()) == kBearer && constant_time_equal(token_, authorization.substr(kBearer.size())))
    return true;
  return !query_token.empty() && constant_time_equal(token_, query_token);
}

Refusal RequestPolicy::check(std::string_view path, bool upgrade, std::string_view host, std::string_view origin,
                             std::string_view authorization, std::string_view query_token) const {
  if (path == "/healthz" && !upgrade) return Refusal::none;  // a health check tells nothing; an upgrade is no health check
  if (!host_allowed(host)) return Refusal::host;
  if (!token_allowed(authorization, query_token)) return Refusal::token;
  if (!upgrade || origin_allowed(origin)) return Refusal::none;
  // A page served under an allowed --allow-host name (the viewer at http://NAME:PORT) is this server's
  // own origin too; not when any Host is accepted, where a rebinding page's Origin equals its Host.
  if (!any_host_ && !trim(host).empty()) {
    const auto o = parse_origin(origin);
    const auto h = parse_host(host, 80);
    if (o && h && o->scheme == "http" && o->host == h->host && o->port == h->port) return Refusal::none;
  }
  return Refusal::origin;
}

int RequestPolicy::status(Refusal r) const {
  switch (r) {
    case Refusal::host: return 421;
    case Refusal::origin: return 403;
    case Refusal::token: return 401;
    case Refusal::none: break;
  }
  return 200;
}

std::string RequestPolicy::body(Refusal r, std::string_view host, std::string_view origin) const {
  auto clip = [](std::string_view s) {  // header text echoed back: printable and short
    std::string out;
    for (char c : s.substr(0, 100)) out += (c >= 0x20 && c < 0x7f) ? c : '?';
    return out;
  };
  switch (r) {
    case Refusal::host: {
      const auto h = parse_host(host, 80);
      return "host '" + clip(host) + "' is not this server's name; start serve with --allow-host " +
             (h ? show(Endpoint{"", h->host, 0}) : std::string("NAME")) + " to allow it\n";
    }
    case Refusal::origin:
      if (!parse_origin(origin))
        return "origin '" + clip(origin) + "' is not allowed (no --allow-origin can name it; --allow-origin '*' accepts any origin)\n";
      return "origin '" + clip(origin) + "' is not allowed; start serve with --allow-origin " + clip(origin) + " to allow it\n";
    case Refusal::token: return "token required (Authorization: Bearer TOKEN or ?token=TOKEN)\n";
    case Refusal::none: break;
  }
  return "";
}

std::vector<std::string> RequestPolicy::accepted_origins() const {
  if (any_origin_) return {"*"};
  std::vector<std::string> out;
  for (const auto& o : origins_) out.push_back(show(o));
  return out;
}

}  // namespace speechface::io
