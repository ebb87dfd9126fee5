// serve's request path before any stream starts: raw bytes through Beast's HTTP parser (as the
// server reads them), then the Host / Origin / token rules (serve/request_policy.h). Whatever the
// headers, the parsers return normalised endpoints, the rules never accept a Host or Origin they
// cannot parse (unless opted out), /healthz is never refused, and a refusal's body is one printable
// line.
#include <boost/beast/http.hpp>
#include <cctype>
#include <string>

#include "fuzz_common.h"
#include "serve/request_policy.h"

namespace http = boost::beast::http;
using speechface::io::Refusal;

namespace {
std::string_view sv(boost::beast::string_view s) { return {s.data(), s.size()}; }

void check_endpoint(const std::optional<speechface::io::Endpoint>& e) {
  if (!e) return;
  FUZZ_CHECK(!e->host.empty() && e->port >= 0 && e->port <= 65535);
  for (char c : e->host) FUZZ_CHECK(!std::isupper(static_cast<unsigned char>(c)));
  FUZZ_CHECK(e->host.back() != '.');
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const speechface::io::RequestPolicy policy("127.0.0.1", 8080, {"https://app.example"}, {"feeds.example"}, "s3cret");
  http::request_parser<http::string_body> parser;
  parser.header_limit(16 * 1024);
  parser.body_limit(64 * 1024);
  boost::beast::error_code ec;
  parser.put(boost::asio::buffer(data, size), ec);
  if (ec || !parser.is_header_done()) return 0;
  const auto& req = parser.get();
  const auto host = sv(req[http::field::host]), origin = sv(req[http::field::origin]);
  check_endpoint(speechface::io::parse_host(host, 80));
  check_endpoint(speechface::io::parse_origin(origin));
  const std::string target(req.target());
  const std::string path = target.substr(0, target.find('?'));
  for (bool upgrade : {false, true}) {
    const Refusal r = policy.check(path, upgrade, host, origin, sv(req[http::field::authorization]), "");
    const bool health = path == "/healthz" && !upgrade;  // exempt from every rule
    if (health) FUZZ_CHECK(r == Refusal::none);
    if (r == Refusal::none && !health && !host.empty()) FUZZ_CHECK(speechface::io::parse_host(host, 80).has_value());
    if (r == Refusal::none && upgrade && !origin.empty() && !policy.any_origin()) {
      // an Origin accepted is one the parser reads (the own-origin-by-Host rule parses it too)
      FUZZ_CHECK(speechface::io::parse_origin(origin).has_value());
    }
    if (r == Refusal::none) continue;
    const std::string body = policy.body(r, host, origin);
    FUZZ_CHECK(!body.empty() && body.back() == '\n');
    for (size_t i = 0; i + 1 < body.size(); ++i) FUZZ_CHECK(body[i] >= 0x20 && body[i] < 0x7f);
    FUZZ_CHECK(policy.status(r) == 421 || policy.status(r) == 403 || policy.status(r) == 401);
  }
  return 0;
}
