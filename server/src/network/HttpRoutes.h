#pragma once
// The plain HTTP side of the server: health, readiness, metrics, the JSON
// API, operator actions and the web client's static files.

#include "ServerState.h"

#include <boost/beast/http.hpp>

#include <optional>
#include <string_view>
#include <variant>

namespace marion::server {

using HttpRequest = boost::beast::http::request<boost::beast::http::string_body>;
using HttpResponse = boost::beast::http::response<boost::beast::http::string_body>;
// A response whose body is a file, read from disk as it is sent.
using FileResponse = boost::beast::http::response<boost::beast::http::file_body>;
// What a request gets: a body in memory, or a file (a render job's video).
using HttpAnswer = std::variant<HttpResponse, FileResponse>;

// Beast's string_view (Boost's in 1.74) as the standard one.
[[nodiscard]] inline std::string_view toStd(boost::beast::string_view text) noexcept {
    return {text.data(), text.size()};
}

// The answer to `request` (never throws: failures become 500 with a reason).
[[nodiscard]] HttpAnswer handleHttp(ServerState& state, const HttpRequest& request);

// The headers of `request` that say where it was sent (views into it).
[[nodiscard]] RequestAddress requestAddress(const HttpRequest& request);

// The request's Origin header; nullopt when it has none.
[[nodiscard]] std::optional<std::string_view> originOf(const HttpRequest& request);

// A small text response, e.g. for refusals before routing.
[[nodiscard]] HttpResponse textResponse(const HttpRequest& request,
                                        boost::beast::http::status status, std::string body);

} // namespace marion::server
