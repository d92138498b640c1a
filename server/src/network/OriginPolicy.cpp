#include "OriginPolicy.h"

#include <marion/core/Error.h>

#include <algorithm>
#include <cctype>

namespace marion::server {

namespace {

std::uint16_t defaultPort(std::string_view scheme) {
    return scheme == "https" ? 443 : 80;
}

std::string lower(std::string_view text) {
    std::string out(text);
    std::transform(out.begin(), out.end(), out.begin(),
                   [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    return out;
}

std::optional<std::uint16_t> parsePort(std::string_view text) {
    if (text.empty() || text.size() > 5) {
        return std::nullopt;
    }
    unsigned value = 0;
    for (const char c : text) {
        if (c < '0' || c > '9') {
            return std::nullopt;
        }
        value = value * 10 + static_cast<unsigned>(c - '0');
    }
    if (value > 65535) {
        return std::nullopt;
    }
    return static_cast<std::uint16_t>(value);
}

// A registered name or IPv4 address (letters, digits, '-', '.', '_'), or an
// IPv6 address in brackets; nothing that could end the authority early.
bool validHost(std::string_view host) {
    if (host.empty()) {
        return false;
    }
    if (host.front() == '[') {
        return host.size() > 2 && host.back() == ']' &&
               std::all_of(host.begin() + 1, host.end() - 1, [](unsigned char c) {
                   return std::isxdigit(c) != 0 || c == ':' || c == '.';
               });
    }
    return std::all_of(host.begin(), host.end(), [](unsigned char c) {
        return std::isalnum(c) != 0 || c == '-' || c == '.' || c == '_';
    });
}

// "host[:port]" or "[v6]:port": the host, and the port text (empty: none).
std::optional<std::pair<std::string_view, std::string_view>>
splitAuthority(std::string_view authority) {
    std::string_view host = authority;
    std::string_view port;
    const std::size_t colon = authority.rfind(':');
    const std::size_t bracket = authority.rfind(']');
    if (colon != std::string_view::npos && (bracket == std::string_view::npos || colon > bracket)) {
        host = authority.substr(0, colon);
        port = authority.substr(colon + 1);
        if (port.empty()) {
            return std::nullopt;
        }
    }
    if (!validHost(host)) {
        return std::nullopt;
    }
    return std::pair{host, port};
}

// The first element of a list header ("a, b" from proxies that append), trimmed.
std::string_view firstOf(std::string_view value) {
    value = value.substr(0, value.find(','));
    const auto space = [](char c) {
        return c == ' ' || c == '\t';
    };
    while (!value.empty() && space(value.front())) {
        value.remove_prefix(1);
    }
    while (!value.empty() && space(value.back())) {
        value.remove_suffix(1);
    }
    return value;
}

std::string inQuotes(std::string_view text) {
    return "\"" + std::string(text) + "\"";
}

} // namespace

std::string Origin::toString() const {
    std::string text = scheme + "://" + host;
    if (port != defaultPort(scheme)) {
        text += ":" + std::to_string(port);
    }
    return text;
}

std::optional<Origin> parseOrigin(std::string_view text) {
    const std::size_t separator = text.find("://");
    if (separator == std::string_view::npos) {
        return std::nullopt;
    }
    Origin origin;
    origin.scheme = lower(text.substr(0, separator));
    if (origin.scheme != "http" && origin.scheme != "https") {
        return std::nullopt;
    }
    const auto authority = splitAuthority(text.substr(separator + 3));
    if (!authority) {
        return std::nullopt;
    }
    origin.host = lower(authority->first);
    if (authority->second.empty()) {
        origin.port = defaultPort(origin.scheme);
    } else if (const auto port = parsePort(authority->second)) {
        origin.port = *port;
    } else {
        return std::nullopt;
    }
    return origin;
}

std::optional<Origin> requestOrigin(const RequestAddress& request) {
    const std::string_view forwardedHost = firstOf(request.forwardedHost);
    const auto authority =
        splitAuthority(forwardedHost.empty() ? firstOf(request.host) : forwardedHost);
    if (!authority) {
        return std::nullopt;
    }
    Origin origin;
    const std::string proto = lower(firstOf(request.forwardedProto));
    origin.scheme = proto == "https" ? "https" : "http";
    origin.host = lower(authority->first);
    if (!authority->second.empty()) {
        const auto port = parsePort(authority->second);
        if (!port) {
            return std::nullopt;
        }
        origin.port = *port;
    } else if (const auto port = parsePort(firstOf(request.forwardedPort))) {
        origin.port = *port;
    } else {
        origin.port = defaultPort(origin.scheme);
    }
    return origin;
}

OriginPolicy::OriginPolicy(const std::vector<std::string>& allowed) {
    mSelf = allowed.empty();
    for (const std::string& entry : allowed) {
        if (entry == "*") {
            if (allowed.size() != 1) {
                throw ConfigError("--allowed-origins: * lets every origin in and stands alone, "
                                  "not in a list");
            }
            mAny = true;
        } else if (entry == "self") {
            mSelf = true;
        } else if (const auto origin = parseOrigin(entry)) {
            mOrigins.push_back(*origin);
        } else {
            throw ConfigError("--allowed-origins entries are origins such as "
                              "https://cells.example.org (http or https, a host, an optional "
                              "port, no path), self or *, not " +
                              inQuotes(entry));
        }
    }
}

OriginPolicy::Kind OriginPolicy::kind() const noexcept {
    if (mAny) {
        return Kind::Any;
    }
    return mOrigins.empty() ? Kind::Self : Kind::List;
}

OriginPolicy::Verdict OriginPolicy::check(std::optional<std::string_view> origin,
                                          const RequestAddress& request) const {
    if (mAny || !origin) {
        return {true, {}};
    }
    const std::optional<Origin> page = parseOrigin(*origin);
    if (page && std::find(mOrigins.begin(), mOrigins.end(), *page) != mOrigins.end()) {
        return {true, {}};
    }
    const std::optional<Origin> own = mSelf ? requestOrigin(request) : std::nullopt;
    if (page && own && *page == *own) {
        return {true, {}};
    }
    std::string reason = "origin " + inQuotes(*origin) + " may not open a WebSocket here: ";
    if (!mSelf) {
        reason += "it is not in --allowed-origins";
    } else if (!own) {
        reason += "the request names no usable host (Host or X-Forwarded-Host), so the "
                  "server's own origin is unknown";
    } else {
        reason += "the server's own origin is " + inQuotes(own->toString()) + " (from " +
                  (firstOf(request.forwardedHost).empty() ? "Host" : "X-Forwarded-Host") +
                  (firstOf(request.forwardedProto).empty() ? "" : " and X-Forwarded-Proto") + ")" +
                  (mOrigins.empty() ? "" : " and it is not in --allowed-origins either");
    }
    if (kind() == Kind::Self) {
        reason += "; pages of other origins need --allowed-origins";
    }
    return {false, reason};
}

std::string_view toString(OriginPolicy::Kind kind) noexcept {
    switch (kind) {
    case OriginPolicy::Kind::Self:
        return "self";
    case OriginPolicy::Kind::List:
        return "list";
    case OriginPolicy::Kind::Any:
        return "any";
    }
    return "self";
}

} // namespace marion::server
