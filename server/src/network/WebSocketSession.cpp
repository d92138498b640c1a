#include "WebSocketSessionImpl.h"

#include <algorithm>

namespace marion::server {

std::variant<std::string, ProtocolError> tourFromTarget(std::string_view target) {
    const auto bad = [](std::string message) {
        return ProtocolError{std::nullopt, ErrorCode::OutOfRange, std::move(message)};
    };
    const std::size_t question = target.find('?');
    if (question == std::string_view::npos) {
        return std::string();
    }
    std::string_view query = target.substr(question + 1);
    query = query.substr(0, query.find('#'));
    std::optional<std::string_view> found;
    while (!query.empty()) {
        const std::size_t amp = query.find('&');
        const std::string_view pair = query.substr(0, amp);
        query = amp == std::string_view::npos ? std::string_view() : query.substr(amp + 1);
        const std::size_t equals = pair.find('=');
        const std::string_view name = pair.substr(0, equals);
        const bool isTour =
            name.size() == 4 && std::equal(name.begin(), name.end(), "tour",
                                           [](char a, char b) { return (a | 0x20) == b; });
        if (!isTour) {
            continue;
        }
        if (found) {
            return bad("the URL names its tour twice (?tour=...&tour=...); name it once");
        }
        found = equals == std::string_view::npos ? std::string_view() : pair.substr(equals + 1);
    }
    if (!found) {
        return std::string();
    }
    if (!isTourId(*found)) {
        return bad("the URL's tour \"" + std::string(found->substr(0, 64)) +
                   "\" is not a tour id: 16 hex digits, 0-9 and a-f (/ws?tour=5f0c1e9a77d2b3c4)");
    }
    return std::string(*found);
}

// The only transport the server runs sessions over.
template class BasicWebSocketSession<boost::beast::tcp_stream>;

} // namespace marion::server
