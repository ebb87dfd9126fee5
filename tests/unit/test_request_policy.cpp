// serve's Origin / Host / token rules (serve/request_policy.h), worked by hand from RFC 6454 (origins:
// scheme, host, port; default ports) and RFC 9110 (Host: host[:port], IPv6 in brackets).
#include <gtest/gtest.h>

#include "serve/request_policy.h"

using speechface::io::constant_time_equal;
using speechface::io::Endpoint;
using speechface::io::parse_host;
using speechface::io::parse_origin;
using speechface::io::Refusal;
using speechface::io::RequestPolicy;

TEST(RequestPolicy, ParsesOriginsAsBrowsersSendThem) {
  EXPECT_EQ(parse_origin("http://127.0.0.1:8080"), (Endpoint{"http", "127.0.0.1", 8080}));
  EXPECT_EQ(parse_origin("HTTP://LocalHost:8080"), (Endpoint{"http", "localhost", 8080}));
  EXPECT_EQ(parse_origin("https://app.example"), (Endpoint{"https", "app.example", 443}));
  EXPECT_EQ(parse_origin("http://app.example"), (Endpoint{"http", "app.example", 80}));
  EXPECT_EQ(parse_origin("http://app.example."), (Endpoint{"http", "app.example", 80}));  // the same name
  EXPECT_EQ(parse_origin("http://[::1]:8080"), (Endpoint{"http", "::1", 8080}));
  EXPECT_EQ(parse_origin("http://[0:0:0:0:0:0:0:1]:8080"), (Endpoint{"http", "::1", 8080}));  // canonical v6
  EXPECT_EQ(parse_origin(" http://a.example:1 "), (Endpoint{"http", "a.example", 1}));
  for (const char* bad : {"null", "", "evil.example", "http://", "http://a.example:99999", "http://a.example:8x",
                          "http://user@a.example", "http://a.example/path", "http://[::1", "http://[zz]:80", "http://a:b:c",
                          "://a.example", "1http://a.example", "http://a..", "http://a example"})
    EXPECT_FALSE(parse_origin(bad)) << bad;
}

TEST(RequestPolicy, ParsesHostHeaders) {
  EXPECT_EQ(parse_host("localhost:8080", 80), (Endpoint{"", "localhost", 8080}));
  EXPECT_EQ(parse_host("LOCALHOST.:8080", 80), (Endpoint{"", "localhost", 8080}));
  EXPECT_EQ(parse_host("localhost", 80), (Endpoint{"", "localhost", 80}));
  EXPECT_EQ(parse_host("localhost:", 80), (Endpoint{"", "localhost", 80}));
  EXPECT_EQ(parse_host("[::1]:9", 80), (Endpoint{"", "::1", 9}));
  EXPECT_EQ(parse_host("[::1]", 80), (Endpoint{"", "::1", 80}));
  EXPECT_EQ(parse_host("feeds.example", 0), (Endpoint{"", "feeds.example", 0}));  // --allow-host: any port
  for (const char* bad : {"::1", "::1:80", "[::1]x", "a/b", "a@b:80", "host:port", ".", "a:-1"}) EXPECT_FALSE(parse_host(bad, 80)) << bad;
}

TEST(RequestPolicy, DefaultAcceptsOwnOriginsOnlyAndNoOrigin) {
  const RequestPolicy p("127.0.0.1", 8080, {}, {}, "");
  EXPECT_TRUE(p.origin_allowed(""));  // a native client
  for (const char* ok : {"http://127.0.0.1:8080", "http://localhost:8080", "http://[::1]:8080", "http://LOCALHOST:8080",
                         "http://localhost.:8080"})
    EXPECT_TRUE(p.origin_allowed(ok)) << ok;
  for (const char* no : {"http://evil.example", "null", "http://127.0.0.1:8081", "http://127.0.0.1", "https://127.0.0.1:8080",
                         "http://localhost", "http://127.0.0.2:8080", "garbage"})
    EXPECT_FALSE(p.origin_allowed(no)) << no;
  EXPECT_EQ(p.accepted_origins(), (std::vector<std::string>{"http://localhost:8080", "http://127.0.0.1:8080", "http://[::1]:8080"}));
}

TEST(RequestPolicy, DefaultPortsMatchTheirScheme) {
  const RequestPolicy p80("localhost", 80, {"https://app.example"}, {}, "");
  EXPECT_TRUE(p80.origin_allowed("http://localhost"));
  EXPECT_TRUE(p80.origin_allowed("http://localhost:80"));
  EXPECT_TRUE(p80.origin_allowed("https://app.example:443"));
  EXPECT_FALSE(p80.origin_allowed("https://app.example:8443"));
  EXPECT_FALSE(p80.origin_allowed("http://app.example"));  // another scheme
  EXPECT_TRUE(p80.host_allowed("localhost"));
  EXPECT_FALSE(p80.host_allowed("localhost:8080"));
}

TEST(RequestPolicy, SeveralAllowOriginsAndTheWildcard) {
  const RequestPolicy p("127.0.0.1", 8080, {"https://a.example", "http://b.example:3000/", "HTTPS://C.Example"}, {}, "");
  EXPECT_TRUE(p.origin_allowed("https://a.example"));
  EXPECT_TRUE(p.origin_allowed("http://b.example:3000"));
  EXPECT_TRUE(p.origin_allowed("https://c.example"));
  EXPECT_FALSE(p.origin_allowed("http://b.example"));
  EXPECT_FALSE(p.origin_allowed("https://d.example"));
  EXPECT_FALSE(p.origin_allowed("null"));
  const RequestPolicy any("127.0.0.1", 8080, {"*"}, {}, "");
  EXPECT_TRUE(any.any_origin());
  EXPECT_TRUE(any.origin_allowed("http://evil.example"));
  EXPECT_TRUE(any.origin_allowed("null"));
  EXPECT_EQ(any.accepted_origins(), std::vector<std::string>{"*"});
  EXPECT_THROW(RequestPolicy("127.0.0.1", 8080, {"app.example"}, {}, ""), std::invalid_argument);
  EXPECT_THROW(RequestPolicy("127.0.0.1", 8080, {"null"}, {}, ""), std::invalid_argument);
  EXPECT_THROW(RequestPolicy("127.0.0.1", 8080, {}, {"a/b"}, ""), std::invalid_argument);
}

TEST(RequestPolicy, HostAgainstDnsRebinding) {
  const RequestPolicy p("127.0.0.1", 8080, {}, {"feeds.example", "tv.lan:9000"}, "");
  for (const char* ok : {"127.0.0.1:8080", "localhost:8080", "LocalHost:8080", "localhost.:8080", "[::1]:8080", "feeds.example:1234",
                         "feeds.example", "tv.lan:9000", ""})
    EXPECT_TRUE(p.host_allowed(ok)) << ok;
  for (const char* no : {"evil.example:8080", "127.0.0.1:8081", "127.0.0.1", "tv.lan:8080", "[::2]:8080", "localhost:8080:1", "::1"})
    EXPECT_FALSE(p.host_allowed(no)) << no;
  const RequestPolicy v6("::", 8080, {}, {}, "");  // the listen address as given
  EXPECT_TRUE(v6.host_allowed("[::]:8080"));
  EXPECT_TRUE(v6.origin_allowed("http://[::]:8080"));
  const RequestPolicy any("0.0.0.0", 8080, {}, {"*"}, "");
  EXPECT_TRUE(any.host_allowed("evil.example"));
}

TEST(RequestPolicy, CheckOrderAndExemptions) {
  const RequestPolicy p("127.0.0.1", 8080, {}, {"feeds.example"}, "s3cret");
  EXPECT_EQ(p.check("/healthz", false, "evil.example", "", "", ""), Refusal::none);  // tells nothing
  EXPECT_EQ(p.check("/healthz", true, "localhost:8080", "null", "", "s3cret"), Refusal::origin);  // an upgrade is no health check
  EXPECT_EQ(p.check("/healthz", true, "evil.example", "", "", ""), Refusal::host);
  EXPECT_EQ(p.check("/metrics", false, "evil.example:8080", "", "Bearer s3cret", ""), Refusal::host);
  EXPECT_EQ(p.check("/metrics", false, "localhost:8080", "", "", ""), Refusal::token);
  EXPECT_EQ(p.check("/metrics", false, "localhost:8080", "", "Bearer s3cre", ""), Refusal::token);
  EXPECT_EQ(p.check("/metrics", false, "localhost:8080", "", "Bearer s3cret", ""), Refusal::none);
  EXPECT_EQ(p.check("/metrics", false, "localhost:8080", "", "", "s3cret"), Refusal::none);
  EXPECT_EQ(p.check("/stream", true, "localhost:8080", "http://evil.example", "", "s3cret"), Refusal::origin);
  EXPECT_EQ(p.check("/stream", true, "localhost:8080", "null", "", "s3cret"), Refusal::origin);
  EXPECT_EQ(p.check("/", false, "localhost:8080", "http://evil.example", "", "s3cret"), Refusal::none);  // plain GET: no origin rule
  // the viewer served under an --allow-host name is its own origin
  EXPECT_EQ(p.check("/stream", true, "feeds.example:8080", "http://feeds.example:8080", "", "s3cret"), Refusal::none);
  EXPECT_EQ(p.check("/stream", true, "feeds.example:8080", "http://feeds.example:9999", "", "s3cret"), Refusal::origin);
  // ... but not when any Host is answered: a rebinding page's Origin equals its Host
  const RequestPolicy any_host("127.0.0.1", 8080, {}, {"*"}, "");
  EXPECT_EQ(any_host.check("/stream", true, "evil.example:8080", "http://evil.example:8080", "", ""), Refusal::origin);
  EXPECT_EQ(p.status(Refusal::host), 421);
  EXPECT_EQ(p.status(Refusal::origin), 403);
  EXPECT_EQ(p.status(Refusal::token), 401);
  EXPECT_NE(p.body(Refusal::origin, "", "http://evil.example").find("--allow-origin http://evil.example"), std::string::npos);
  EXPECT_NE(p.body(Refusal::origin, "", "null").find("--allow-origin '*'"), std::string::npos);
  EXPECT_NE(p.body(Refusal::host, "evil.example:8080", "").find("--allow-host evil.example "), std::string::npos);
  EXPECT_NE(p.body(Refusal::host, "[::2]:8080", "").find("--allow-host [::2] "), std::string::npos);
  EXPECT_EQ(p.body(Refusal::origin, "", "http://a\r\nX: y").find('\r'), std::string::npos);  // echoed headers cleaned
}

TEST(RequestPolicy, ConstantTimeEqual) {
  EXPECT_TRUE(constant_time_equal("s3cret", "s3cret"));
  EXPECT_FALSE(constant_time_equal("s3cret", "s3cre"));
  EXPECT_FALSE(constant_time_equal("s3cret", "s3cret!"));
  EXPECT_FALSE(constant_time_equal("s3cret", "S3cret"));
  EXPECT_FALSE(constant_time_equal("s3cret", ""));
  EXPECT_TRUE(constant_time_equal("", ""));
  EXPECT_FALSE(constant_time_equal(std::string("a\0b", 3), std::string("a\0c", 3)));
}
