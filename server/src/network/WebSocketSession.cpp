#include "WebSocketSessionImpl.h"

namespace marion::server {

// The only transport the server runs sessions over.
template class BasicWebSocketSession<boost::beast::tcp_stream>;

} // namespace marion::server
