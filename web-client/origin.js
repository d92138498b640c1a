// origin.js: why the server refuses this page's WebSocket. A browser tells a
// page nothing about a refused upgrade (not even the 403's reason), so after
// a connection that never opened the view asks the server's GET /api/origin,
// which any page may read (docs/protocol.md, "HTTP endpoints").

/**
 * The server's reason for refusing pages of this page's origin, or null when
 * it lets them in or cannot be asked.
 * @param {string} wsUrl  the URL of the server's /ws
 * @returns {Promise<string|null>}
 */
export async function originRefusal(wsUrl) {
    try {
        // ws(s)://, http(s):// or relative to the page, as the WebSocket takes it.
        const base = new URL(wsUrl, location.href);
        if (base.protocol === "ws:" || base.protocol === "wss:") {
            base.protocol = base.protocol === "wss:" ? "https:" : "http:";
        }
        // Beside /ws, also under a proxy's path prefix (/marion/ws).
        const url = new URL("api/origin", base);
        url.searchParams.set("origin", location.origin);
        const response = await fetch(url, {cache: "no-store", credentials: "omit"});
        if (!response.ok) {
            return null;
        }
        const answer = await response.json();
        return answer.allowed === false && typeof answer.reason === "string" ? answer.reason : null;
    } catch {
        return null; // unreachable: the banner says so already
    }
}
