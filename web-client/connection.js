// connection.js: the WebSocket to marion-server and the scheduling of render
// requests on it (docs/protocol.md). It says hello on every (re)connection,
// pairs each `frame` with the binary picture that must follow it, keeps at most
// one render in flight (setPipeline()'s depth on a long link) plus the
// newest pending one (a request superseded
// before it was sent is never sent), paces renders under the server's
// max_renders_per_second, retries a render the server was too busy for, and
// reconnects after a lost connection with exponential backoff capped at 5 s
// (an instance that stops closes with 1001: the proxy in front gives the
// next connection another). setUrl() moves it to a guided tour's URL.
// A guided tour's frames (a `frame` with `tour`, the presenter's render id)
// are passed on too, but they answer none of this connection's renders.
// The hello names the codecs the view decodes (setCodecs()); an H.264 frame
// is always passed on, even one too old to show, as its decoder needs every
// unit.

const MIN_BACKOFF_MS = 500;
const MAX_BACKOFF_MS = 5000;
const IN_FLIGHT_TIMEOUT_MS = 20000;  // an answer this late is given up on
const RETRYABLE = new Set(["not_ready", "overloaded", "rate_limited"]);

/**
 * @typedef {object} ConnectionHandlers  Every handler is optional; an
 * exception thrown by one is caught and reported with console.warn.
 * @property {(state: "connecting"|"open"|"closed", info: object) => void} [state]
 *     info: {code, reason, retryAt (ms since epoch, or null), idle (closed by the
 *     server for inactivity: no reconnection until wake()), wasOpen (the
 *     connection that closed had opened)}
 * @property {(welcome: object) => void} [welcome]
 * @property {(message: object) => void} [schema]
 * @property {(message: object) => void} [views]  the presets folder's lists changed
 * @property {(message: object) => void} [tour]   a guided tour's message (docs/protocol.md)
 * @property {(frame: object, jpeg: ArrayBuffer,
 *     timing: {latencyMs: number|null, headerMs: number|null, provisional: boolean,
 *     stale: boolean}) => void} [frame]
 *     latencyMs: request sent to picture in, null for a tour's frame (no
 *     render of ours asked for it); headerMs: request sent to the frame
 *     message in (the picture's bytes follow it: their transfer is the rest);
 *     provisional: a reprojected frame, which its exact frame replaces soon
 *     unless a newer render does; stale: an H.264 frame older than one
 *     shown, to decode but not to show
 * @property {(id: number, stamp: any) => void} [sent]  render `id` went out;
 *     stamp: what request() was given with it (the view's input time)
 * @property {(message: object) => void} [dropped]
 * @property {(message: object, request: object|null) => void} [error]
 *     request: the render the error answers, when it is one of ours
 */

// A frame the server shows this connection as a tour viewer.
function isTourFrame(frame) {
    return typeof frame.tour === "string";
}

export class Connection {
    /**
     * @param {string} url  ws:// or wss:// URL of the server's /ws
     * @param {ConnectionHandlers} handlers
     */
    constructor(url, handlers) {
        this.url = url;
        this._handlers = handlers || {};
        /** @type {WebSocket | null} */ this._ws = null;
        /** @type {"connecting"|"open"|"closed"} */ this.state = "closed";
        this._destroyed = false;
        this._attempt = 0;            // failed connections since the last welcome
        this._reconnectTimer = 0;
        this._retryAt = null;
        this._idleClosed = false;     // closed by the server for inactivity
        this._wasOpen = false;        // the last connection opened before it closed
        this._wsUrl = null;           // the URL the open or opening socket went to
        this._nextId = 1;
        this._pending = null;         // {body, options}
        this._flights = [];           // renders sent and not answered: {id, body, key, sentAt, timer}
        this._maxInFlight = 1;        // setPipeline()
        this._sentAt = new Map();     // id -> performance.now() at sending
        this._shownId = 0;            // the newest render whose frame was handed on
        this._expectBinary = null;    // the frame whose picture comes next
        this._headerAt = 0;           // performance.now() when it came
        this._lastSendAt = -Infinity;
        this._minIntervalMs = 0;
        this._paceTimer = 0;
        this._retryTimer = 0;
        this._retries = 0;
        this._codecs = null;          // the hello's codecs; null: none named (JPEG)
        this._onOnline = () => this.reconnectNow();
        if (typeof window !== "undefined") {
            window.addEventListener("online", this._onOnline);
        }
    }

    /** Opens the connection (again); does nothing while one is open or opening. */
    connect() {
        if (this._destroyed || this._ws) {
            return;
        }
        clearTimeout(this._reconnectTimer);
        this._reconnectTimer = 0;
        this._retryAt = null;
        this._idleClosed = false;
        this._wasOpen = false;
        let ws;
        try {
            this._wsUrl = this.url;
            ws = new WebSocket(this.url);
        } catch (error) {
            console.warn(`marion: cannot open ${this.url}:`, error);
            this._closed({code: 1006, reason: String(error && error.message || error)});
            return;
        }
        ws.binaryType = "arraybuffer";
        this._ws = ws;
        this._setState("connecting", {});
        ws.onopen = () => this._guard(() => {
            if (ws !== this._ws) {
                return;
            }
            this._wasOpen = true;
            this._setState("open", {});
            ws.send(this._hello());
            this._pump();
        });
        ws.onmessage = (event) => this._guard(() => {
            if (ws === this._ws) {
                this._onMessage(event.data);
            }
        });
        ws.onclose = (event) => this._guard(() => {
            if (ws === this._ws) {
                this._closed({code: event.code, reason: event.reason});
            }
        });
        // An error is always followed by close, which does the work.
        ws.onerror = () => {};
    }

    /**
     * Takes another URL (a guided tour's /ws?tour=ID, or the plain one back):
     * with `now`, a socket open or opening at another URL is closed (1000)
     * and one opened at `url` at once, without a reconnection's wait nor a
     * "closed" state (a render in flight is asked again once open);
     * otherwise the next connection goes there.
     * @param {string} url
     * @param {{now?: boolean}} [options]
     * @returns {boolean} whether the connection is open at `url` now
     */
    setUrl(url, options = {}) {
        this.url = url;
        if (this._destroyed) {
            return false;
        }
        if (this._ws && this._wsUrl === url) {
            return this.state === "open";
        }
        if (!options.now) {
            return false;
        }
        const ws = this._ws;
        if (ws) {
            this._ws = null;
            ws.onopen = ws.onmessage = ws.onclose = ws.onerror = null;
            try {
                ws.close(1000, "moving to the tour's URL");
            } catch {
                // already closing
            }
            this._expectBinary = null;
            this._sentAt.clear();
            clearTimeout(this._paceTimer);
            clearTimeout(this._retryTimer);
            this._paceTimer = this._retryTimer = 0;
            const latest = this._flights.at(-1);
            if (latest) {
                if (!this._pending) {
                    this._pending = {body: latest.body, key: latest.key};
                }
                this._settleAll();
            }
        }
        this.connect();
        return false;
    }

    /**
     * The codecs the view decodes, in its order of preference (["h264",
     * "jpeg"]), said in every hello from now on; null: none named (JPEG).
     * An open connection says hello again with them (a new H.264 stream).
     * @param {string[]|null} codecs
     */
    setCodecs(codecs) {
        this._codecs = codecs ? [...codecs] : null;
        if (this.state === "open" && this._ws && this._ws.readyState === WebSocket.OPEN) {
            this._ws.send(this._hello());
        }
    }

    /** The hello's codecs, or null (none named: JPEG). */
    get codecs() {
        return this._codecs ? [...this._codecs] : null;
    }

    /** Reconnects at once when closed (a "Retry now" button, the network coming back). */
    reconnectNow() {
        if (!this._destroyed && !this._ws) {
            this._attempt = Math.max(0, this._attempt - 1);
            this.connect();
        }
    }

    /** Called on user input: brings back a connection the server closed as idle. */
    wake() {
        if (this._idleClosed) {
            this.reconnectNow();
        }
    }

    /**
     * How many renders may be in flight at once (1: the next goes when the
     * last is answered). On a long link more than one keeps the link busy
     * while the first frame travels (budget.js's pipelineDepth()); the
     * server keeps one waiting per connection and answers the one it
     * replaces "dropped".
     * @param {number} depth  1..8
     */
    setPipeline(depth) {
        this._maxInFlight = Math.max(1, Math.min(8, Math.floor(depth) || 1));
        this._pump();
    }

    /** The renders that may be in flight at once (setPipeline()). */
    get pipeline() {
        return this._maxInFlight;
    }

    /**
     * Paces renders at most `perSecond` a second (limits.max_renders_per_second).
     * @param {number} perSecond
     */
    setRateLimit(perSecond) {
        this._minIntervalMs = perSecond > 0 ? 1000 / perSecond * 1.05 : 0;
    }

    /**
     * Asks for a render: `body` is a render message without `type` and `id`.
     * It replaces a pending one not sent yet; it is sent when nothing is in
     * flight. A body equal to the pending one, or, with nothing pending, to
     * the one in flight, is skipped unless `force`. `stamp` comes back with
     * the "sent" handler when it goes.
     * @param {object} body
     * @param {{force?: boolean, stamp?: any}} [options]
     * @returns {boolean} whether it was queued
     */
    request(body, options = {}) {
        if (this._destroyed) {
            return false;
        }
        const key = JSON.stringify(body);
        if (!options.force) {
            const latest = this._flights.at(-1);
            const same = this._pending ? this._pending.key : latest && latest.key;
            if (same === key) {
                return false;
            }
        }
        clearTimeout(this._retryTimer);
        this._retryTimer = 0;
        this._pending = {body, key, stamp: options.stamp};
        if (this._idleClosed) {
            this.reconnectNow();
        }
        this._pump();
        return true;
    }

    /**
     * Forgets the render waiting to be sent or retried (the one in flight is
     * still answered): a tour viewer must not send any.
     */
    cancelPending() {
        this._pending = null;
        clearTimeout(this._retryTimer);
        clearTimeout(this._paceTimer);
        this._retryTimer = this._paceTimer = 0;
    }

    /**
     * Sends a message other than a render (a tour's start, join or leave).
     * @param {object} message
     * @returns {boolean} false while the connection is not open: the caller
     *     sends it again once it is (its `welcome`)
     */
    send(message) {
        if (this._destroyed || this.state !== "open" || !this._ws ||
            this._ws.readyState !== WebSocket.OPEN) {
            return false;
        }
        return this._send(message);
    }

    /** The id the next render sent will carry. */
    get nextId() {
        return this._nextId;
    }

    /** True while a render waits for its answer, or one waits to be sent or retried. */
    get busy() {
        return this._flights.length > 0 || this._pending !== null || this._retryTimer !== 0;
    }

    /** Closes for good: no reconnection, every timer stopped. */
    destroy() {
        if (this._destroyed) {
            return;
        }
        this._destroyed = true;
        this._stopTimers();
        this._pending = null;
        this._settleAll();
        if (typeof window !== "undefined") {
            window.removeEventListener("online", this._onOnline);
        }
        const ws = this._ws;
        this._ws = null;
        if (ws) {
            ws.onopen = ws.onmessage = ws.onclose = ws.onerror = null;
            try {
                ws.close(1000, "client closed");
            } catch {
                // already closing
            }
        }
        this.state = "closed";
    }

    // --- internals ----------------------------------------------------------

    _guard(fn) {
        try {
            fn();
        } catch (error) {
            console.warn("marion: connection handler failed:", error);
        }
    }

    _emit(name, ...args) {
        const handler = this._handlers[name];
        if (handler) {
            this._guard(() => handler(...args));
        }
    }

    _setState(state, info) {
        this.state = state;
        this._emit("state", state,
            {code: null, reason: "", retryAt: null, idle: false, wasOpen: false, ...info});
    }

    _stopTimers() {
        clearTimeout(this._reconnectTimer);
        clearTimeout(this._paceTimer);
        clearTimeout(this._retryTimer);
        this._reconnectTimer = this._paceTimer = this._retryTimer = 0;
    }

    _closed({code, reason}) {
        this._ws = null;
        this._expectBinary = null;
        this._settleAll();
        this._pending = null;
        this._sentAt.clear();
        clearTimeout(this._paceTimer);
        clearTimeout(this._retryTimer);
        this._paceTimer = this._retryTimer = 0;
        if (this._destroyed) {
            return;
        }
        // 1000 is the server closing an idle connection: come back when the
        // user does something rather than keeping an unused one open.
        if (code === 1000) {
            this._idleClosed = true;
            this._setState("closed", {code, reason, idle: true});
            return;
        }
        const delay = Math.min(MAX_BACKOFF_MS, MIN_BACKOFF_MS * 2 ** this._attempt);
        this._attempt = Math.min(this._attempt + 1, 16);
        this._retryAt = Date.now() + delay;
        this._reconnectTimer = setTimeout(() => {
            this._reconnectTimer = 0;
            this.connect();
        }, delay);
        this._setState("closed", {code, reason, retryAt: this._retryAt, wasOpen: this._wasOpen});
    }

    _hello() {
        return JSON.stringify(this._codecs ? {type: "hello", codecs: this._codecs}
            : {type: "hello"});
    }

    _send(message) {
        try {
            this._ws.send(JSON.stringify(message));
            return true;
        } catch (error) {
            console.warn("marion: sending failed:", error);
            return false;
        }
    }

    // Sends the pending render when nothing is in flight, the socket is open
    // and the pacing interval has passed.
    _pump() {
        if (this._destroyed || !this._pending || this._flights.length >= this._maxInFlight ||
            this.state !== "open" ||
            !this._ws || this._ws.readyState !== WebSocket.OPEN) {
            return;
        }
        const wait = this._lastSendAt + this._minIntervalMs - performance.now();
        if (wait > 0) {
            if (!this._paceTimer) {
                this._paceTimer = setTimeout(() => {
                    this._paceTimer = 0;
                    this._guard(() => this._pump());
                }, Math.ceil(wait));
            }
            return;
        }
        const {body, key, stamp} = this._pending;
        this._pending = null;
        const id = this._nextId;
        this._nextId += 1;
        if (!this._send({type: "render", id, ...body})) {
            return;
        }
        this._emit("sent", id, stamp);
        const sentAt = performance.now();
        this._lastSendAt = sentAt;
        this._sentAt.set(id, sentAt);
        if (this._sentAt.size > 64) {
            this._sentAt.delete(this._sentAt.keys().next().value);
        }
        const timer = setTimeout(() => this._guard(() => {
            if (this._settle(id)) {
                console.warn(`marion: no answer to render ${id} in ${IN_FLIGHT_TIMEOUT_MS} ms`);
                this._pump();
            }
        }), IN_FLIGHT_TIMEOUT_MS);
        this._flights.push({id, body, key, sentAt, timer});
    }

    // Render `id` is answered (or given up on): whether it was in flight.
    _settle(id) {
        const index = this._flights.findIndex((f) => f.id === id);
        if (index < 0) {
            return false;
        }
        clearTimeout(this._flights[index].timer);
        this._flights.splice(index, 1);
        return true;
    }

    _settleAll() {
        for (const flight of this._flights) {
            clearTimeout(flight.timer);
        }
        this._flights = [];
    }

    // The answer to render `id` arrived: the next one may go.
    _answered(id) {
        this._settle(id);
        this._pump();
    }

    _onMessage(data) {
        if (typeof data !== "string") {
            this._onBinary(data);
            return;
        }
        if (this._expectBinary) {
            const frame = this._expectBinary;
            console.warn(`marion: frame ${frame.id} came without its picture`);
            this._expectBinary = null;
            if (!isTourFrame(frame)) {
                this._answered(frame.id);
            }
        }
        let message;
        try {
            message = JSON.parse(data);
        } catch {
            console.warn("marion: the server sent text that is not JSON");
            return;
        }
        if (!message || typeof message !== "object" || Array.isArray(message)) {
            return;
        }
        switch (message.type) {
        case "welcome":
            this._attempt = 0;
            if (message.limits) {
                this.setRateLimit(Number(message.limits.max_renders_per_second));
            }
            this._emit("welcome", message);
            break;
        case "schema":
            this._emit("schema", message);
            break;
        case "views":
            this._emit("views", message);
            break;
        case "tour":
            this._emit("tour", message);
            break;
        case "frame":
            if (!Number.isSafeInteger(message.id) || !Number.isSafeInteger(message.bytes) ||
                message.bytes < 1) {
                console.warn("marion: a frame message without a valid id or bytes");
                return;
            }
            this._expectBinary = message;
            this._headerAt = performance.now();
            break;
        case "dropped":
            this._emit("dropped", message);
            this._answered(message.id);
            break;
        case "error":
            this._onError(message);
            break;
        default:
            // A later protocol version's message: not ours to understand.
            break;
        }
    }

    _onBinary(data) {
        const frame = this._expectBinary;
        this._expectBinary = null;
        if (!frame) {
            console.warn("marion: a binary message that follows no frame was ignored");
            return;
        }
        const buffer = data instanceof ArrayBuffer ? data : null;
        const tour = isTourFrame(frame);
        if (!buffer || buffer.byteLength !== frame.bytes) {
            console.warn(`marion: frame ${frame.id} announced ${frame.bytes} bytes, ` +
                `got ${buffer ? buffer.byteLength : "no buffer"}`);
            if (!tour) {
                this._answered(frame.id);
            }
            return;
        }
        if (tour) {
            // The presenter's frame: its id is the presenter's render, which
            // may well equal one of ours; it settles nothing here.
            this._emit("frame", frame, buffer, {latencyMs: null, headerMs: null,
                provisional: false, stale: false});
            return;
        }
        // A reprojected frame is provisional (a cached frame warped to this
        // view): it answers the render, so the next may go, and the exact
        // frame of the same id follows unless a newer render replaced it.
        // A frame older than one already shown (the exact frame of a render
        // whose successor was warped first) would step the view back.
        if (frame.id < this._shownId) {
            this._sentAt.delete(frame.id);
            if (frame.codec === "h264") {
                this._emit("frame", frame, buffer, {latencyMs: null, headerMs: null,
                    provisional: false, stale: true});
            }
            return;
        }
        this._shownId = frame.id;
        const provisional = frame.cache === "reprojected";
        const sentAt = this._sentAt.get(frame.id);
        if (!provisional) {
            this._sentAt.delete(frame.id);
        }
        const latencyMs = sentAt === undefined ? null : performance.now() - sentAt;
        const headerMs = sentAt === undefined ? null : this._headerAt - sentAt;
        this._retries = 0;
        this._answered(frame.id);
        this._emit("frame", frame, buffer, {latencyMs, headerMs, provisional, stale: false});
    }

    _onError(message) {
        const id = Number.isSafeInteger(message.id) ? message.id : null;
        const flight = id === null ? undefined : this._flights.find((f) => f.id === id);
        const ours = flight !== undefined;
        const request = ours ? flight.body : null;
        if (id !== null) {
            this._sentAt.delete(id);
        }
        this._emit("error", message, request);
        if (!ours) {
            return;
        }
        this._settle(id);
        // The server could not take the render now: ask again a little later
        // unless the user has asked for something newer meanwhile.
        if (RETRYABLE.has(message.code) && !this._pending) {
            const delay = Math.min(MAX_BACKOFF_MS, 250 * 2 ** this._retries);
            this._retries = Math.min(this._retries + 1, 16);
            const key = JSON.stringify(request);
            clearTimeout(this._retryTimer);
            this._retryTimer = setTimeout(() => {
                this._retryTimer = 0;
                if (!this._pending) {
                    this._pending = {body: request, key};
                    this._guard(() => this._pump());
                }
            }, delay);
            return;
        }
        this._pump();
    }
}
