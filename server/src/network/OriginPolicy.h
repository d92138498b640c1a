#pragma once
// Which pages may open a WebSocket (--allowed-origins; docs/operations.md,
// "Security"): by default the server's own origin only, else a list, or
// every origin with "*". A browser sends the page's origin with every
// WebSocket upgrade (RFC 6455 §4.1) and lets no page forge it, nor set the
// Host or X-Forwarded-* headers; the own origin is where the request was
// sent, from those headers. A client that sends no Origin is not a browser
// page and could send any it liked: it is let in.

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace marion::server {

// An origin (RFC 6454 §4): scheme, host and port, compared as a whole.
struct Origin {
    std::string scheme;     // "http" or "https", lower case
    std::string host;       // lower case; an IPv6 address keeps its brackets
    std::uint16_t port = 0; // the scheme's default when the text names none

    // The serialisation browsers send: scheme://host, and :port unless the default.
    [[nodiscard]] std::string toString() const;
    bool operator==(const Origin&) const = default;
};

// `text` as an origin: http or https, "://", a host, an optional port, and
// nothing after (no path, not even "/"); scheme and host in any case.
// nullopt for anything else ("null", another scheme, a bad port).
[[nodiscard]] std::optional<Origin> parseOrigin(std::string_view text);

// The headers of a request that say where it was sent; empty when absent.
struct RequestAddress {
    std::string_view host;           // Host
    std::string_view forwardedHost;  // X-Forwarded-Host (the first of a list)
    std::string_view forwardedProto; // X-Forwarded-Proto
    std::string_view forwardedPort;  // X-Forwarded-Port
};

// The origin the request was sent to, as a browser names it: X-Forwarded-Host
// (else Host) for host and port, X-Forwarded-Proto for the scheme (else
// http: the server itself speaks no TLS), X-Forwarded-Port when the host
// names no port (else the scheme's default). nullopt without a usable host.
[[nodiscard]] std::optional<Origin> requestOrigin(const RequestAddress& request);

class OriginPolicy {
public:
    enum class Kind { Self, List, Any };

    // From --allowed-origins: empty for the default (the own origin), else
    // origins, "self" (the own origin among them) or "*" alone. Throws
    // ConfigError naming an entry that is none of these.
    explicit OriginPolicy(const std::vector<std::string>& allowed);

    struct Verdict {
        bool allowed = false;
        std::string reason; // why not (for the 403 and /api/origin); empty when allowed
    };

    // Whether an upgrade with this Origin header (nullopt: none) may open.
    [[nodiscard]] Verdict check(std::optional<std::string_view> origin,
                                const RequestAddress& request) const;

    [[nodiscard]] Kind kind() const noexcept;

private:
    bool mAny = false;
    bool mSelf = false;
    std::vector<Origin> mOrigins;
};

// "self", "list" or "any".
[[nodiscard]] std::string_view toString(OriginPolicy::Kind kind) noexcept;

} // namespace marion::server
