// Which pages may open a WebSocket: origins parsed and compared as scheme,
// host and port; the own origin from Host or a proxy's X-Forwarded-* headers.
#include "OriginPolicy.h"

#include <marion/core/Error.h>

#include <gtest/gtest.h>

#include <string>
#include <vector>

namespace marion::server {
namespace {

TEST(OriginPolicyTest, OriginsParseWithTheDefaultPortAndInAnyCase) {
    const auto origin = parseOrigin("HTTPS://Cells.Example.ORG");
    ASSERT_TRUE(origin);
    EXPECT_EQ(origin->scheme, "https");
    EXPECT_EQ(origin->host, "cells.example.org");
    EXPECT_EQ(origin->port, 443);
    EXPECT_EQ(origin->toString(), "https://cells.example.org");
    EXPECT_EQ(parseOrigin("https://cells.example.org:443"), origin);
    EXPECT_EQ(parseOrigin("http://cells.example.org")->port, 80);
    EXPECT_EQ(parseOrigin("http://127.0.0.1:8080")->toString(), "http://127.0.0.1:8080");
    const auto v6 = parseOrigin("http://[::1]:9000");
    ASSERT_TRUE(v6);
    EXPECT_EQ(v6->host, "[::1]");
    EXPECT_EQ(v6->port, 9000);
    EXPECT_EQ(parseOrigin("http://[FE80::1]")->toString(), "http://[fe80::1]");
}

TEST(OriginPolicyTest, WhatIsNotAnOriginIsRefused) {
    for (const char* text :
         {"null", "", "cells.example.org", "ftp://cells.example.org", "file://", "http://",
          "https://cells.example.org/", "https://cells.example.org/path",
          "http://a.example:", "http://a.example:65536", "http://a.example:8o",
          "http://user@a.example", "http://a.example?x", "http://[::1", "http://::1",
          "http://a b.example", "chrome-extension://abcdef"}) {
        EXPECT_FALSE(parseOrigin(text)) << text;
    }
}

TEST(OriginPolicyTest, TheOwnOriginIsTheHostHeaderOverPlainHttp) {
    EXPECT_EQ(requestOrigin({.host = "127.0.0.1:8080"})->toString(), "http://127.0.0.1:8080");
    EXPECT_EQ(requestOrigin({.host = "Cells.Example.org"})->toString(), "http://cells.example.org");
    EXPECT_EQ(requestOrigin({.host = "[::1]:8080"})->toString(), "http://[::1]:8080");
    EXPECT_FALSE(requestOrigin({}));
    EXPECT_FALSE(requestOrigin({.host = "a.example:x"}));
    EXPECT_FALSE(requestOrigin({.host = "::1"}));
}

TEST(OriginPolicyTest, AProxysForwardedHeadersNameTheOriginTheBrowserUsed) {
    // nginx with proxy_set_header Host $host (no port) and X-Forwarded-Proto:
    // TLS on the default port.
    EXPECT_EQ(requestOrigin({.host = "cells.example.org", .forwardedProto = "https"})->toString(),
              "https://cells.example.org");
    // ...and X-Forwarded-Host $http_host on another port.
    EXPECT_EQ(requestOrigin({.host = "127.0.0.1",
                             .forwardedHost = "Cells.example.org:8443",
                             .forwardedProto = "HTTPS"})
                  ->toString(),
              "https://cells.example.org:8443");
    // An ingress: X-Forwarded-Port when the host names none.
    EXPECT_EQ(requestOrigin({.host = "marion-server.marion.svc",
                             .forwardedHost = "cells.example.org",
                             .forwardedProto = "https",
                             .forwardedPort = "443"})
                  ->toString(),
              "https://cells.example.org");
    EXPECT_EQ(requestOrigin({.host = "cells.example.org", .forwardedPort = "8080"})->toString(),
              "http://cells.example.org:8080");
    // Chained proxies append: the first is the one the browser reached.
    EXPECT_EQ(requestOrigin({.host = "internal",
                             .forwardedHost = "cells.example.org, internal:8080",
                             .forwardedProto = "https, http"})
                  ->toString(),
              "https://cells.example.org");
}

TEST(OriginPolicyTest, TheDefaultLetsInTheOwnOriginAndClientsWithoutOne) {
    const OriginPolicy policy({});
    EXPECT_EQ(policy.kind(), OriginPolicy::Kind::Self);
    const RequestAddress direct{.host = "127.0.0.1:8080"};
    EXPECT_TRUE(policy.check("http://127.0.0.1:8080", direct).allowed);
    EXPECT_TRUE(policy.check(std::nullopt, direct).allowed); // not a browser
    const RequestAddress proxied{.host = "cells.example.org", .forwardedProto = "https"};
    EXPECT_TRUE(policy.check("https://cells.example.org", proxied).allowed);
    EXPECT_TRUE(policy.check("https://CELLS.example.org:443", proxied).allowed);
    const RequestAddress v6{.host = "[::1]:8080"};
    EXPECT_TRUE(policy.check("http://[::1]:8080", v6).allowed);
}

TEST(OriginPolicyTest, TheDefaultRefusesOtherOriginsSayingWhatTheOwnOneIs) {
    const OriginPolicy policy({});
    const RequestAddress direct{.host = "127.0.0.1:8080"};
    for (const char* other :
         {"http://evil.example", "http://127.0.0.1:8081", "https://127.0.0.1:8080",
          "http://localhost:8080", "null", "http://127.0.0.1:8080.evil.example"}) {
        const OriginPolicy::Verdict verdict = policy.check(other, direct);
        EXPECT_FALSE(verdict.allowed) << other;
        EXPECT_NE(verdict.reason.find(std::string("\"") + other + "\""), std::string::npos)
            << verdict.reason;
        EXPECT_NE(verdict.reason.find("\"http://127.0.0.1:8080\" (from Host)"), std::string::npos)
            << verdict.reason;
        EXPECT_NE(verdict.reason.find("--allowed-origins"), std::string::npos) << verdict.reason;
    }
    // A TLS proxy that does not say so: the reason shows the scheme it got.
    const auto verdict = policy.check("https://cells.example.org", {.host = "cells.example.org"});
    EXPECT_FALSE(verdict.allowed);
    EXPECT_NE(verdict.reason.find("\"http://cells.example.org\""), std::string::npos)
        << verdict.reason;
    const auto noHost = policy.check("http://cells.example.org", {});
    EXPECT_FALSE(noHost.allowed);
    EXPECT_NE(noHost.reason.find("no usable host"), std::string::npos) << noHost.reason;
}

TEST(OriginPolicyTest, AListIsExactlyWhatIsAllowedUnlessItNamesSelf) {
    const OriginPolicy list({"https://cells.example.org", "http://localhost:3000"});
    EXPECT_EQ(list.kind(), OriginPolicy::Kind::List);
    const RequestAddress direct{.host = "127.0.0.1:8080"};
    EXPECT_TRUE(list.check("https://cells.example.org", direct).allowed);
    EXPECT_TRUE(list.check("HTTPS://cells.example.org:443", direct).allowed);
    EXPECT_TRUE(list.check("http://localhost:3000", direct).allowed);
    EXPECT_TRUE(list.check(std::nullopt, direct).allowed);
    for (const char* other : {"http://cells.example.org", "https://cells.example.org:8443",
                              "https://cells.example.org.evil.example", "http://localhost:3001",
                              "http://127.0.0.1:8080"}) {
        const auto verdict = list.check(other, direct);
        EXPECT_FALSE(verdict.allowed) << other;
        EXPECT_NE(verdict.reason.find("not in --allowed-origins"), std::string::npos)
            << verdict.reason;
    }
    const OriginPolicy withSelf({"self", "https://portal.example.org"});
    EXPECT_EQ(withSelf.kind(), OriginPolicy::Kind::List);
    EXPECT_TRUE(withSelf.check("http://127.0.0.1:8080", direct).allowed);
    EXPECT_TRUE(withSelf.check("https://portal.example.org", direct).allowed);
    EXPECT_FALSE(withSelf.check("https://other.example.org", direct).allowed);
    EXPECT_EQ(OriginPolicy({"self"}).kind(), OriginPolicy::Kind::Self);
}

TEST(OriginPolicyTest, StarLetsEveryOriginIn) {
    const OriginPolicy any({"*"});
    EXPECT_EQ(any.kind(), OriginPolicy::Kind::Any);
    for (const char* origin : {"http://evil.example", "null", "https://cells.example.org"}) {
        EXPECT_TRUE(any.check(origin, {.host = "127.0.0.1:8080"}).allowed) << origin;
    }
    EXPECT_TRUE(any.check("http://evil.example", {}).allowed);
}

TEST(OriginPolicyTest, BadEntriesAreRefusedNamingThem) {
    const std::vector<std::vector<std::string>> bad = {{"cells.example.org"},
                                                       {"https://cells.example.org/"},
                                                       {"null"},
                                                       {"https://a.example", "ftp://b.example"},
                                                       {"*", "https://a.example"}};
    for (const auto& entries : bad) {
        try {
            const OriginPolicy policy(entries);
            ADD_FAILURE() << entries.back() << " was accepted";
        } catch (const ConfigError& error) {
            EXPECT_NE(std::string(error.what()).find("--allowed-origins"), std::string::npos)
                << error.what();
        }
    }
    try {
        const OriginPolicy policy({"https://cells.example.org/"});
    } catch (const ConfigError& error) {
        EXPECT_NE(std::string(error.what()).find("\"https://cells.example.org/\""),
                  std::string::npos)
            << error.what();
    }
}

} // namespace
} // namespace marion::server
