// tour.js: this connection's part in a guided tour (docs/protocol.md, "Guided
// tours"). One connection presents: it picks a secret key, and the tour's id
// is the first 16 hex digits of the key's SHA-256; it names the id in its
// WebSocket URL (/ws?tour=ID, so that a proxy in front of several server
// instances sends it, and every viewer of the tour, to the same one), then
// `start` with the key presents the tour under that id (only the key does:
// viewers know the id alone); the server sends every
// frame the presenter gets to the viewers too. Others join by that id, over
// a connection to /ws?tour=ID as well, and, while they watch, must not
// render (the server answers `in_tour`). The session keeps the state, routes
// the connection to the tour's URL and sends start / join / leave when it is
// open, and comes back after a lost connection (an instance that stopped
// closes with 1001; the proxy picks another): a presenter starts the same
// tour again, a viewer joins again, retrying `unknown_tour` with backoff for
// up to REJOIN_FOR_MS until the presenter is back. The key is kept in the
// key store (the page's sessionStorage), never in a link, so that a reload
// of the presenter's page starts the tour again too (resume()); a server
// that keeps running keeps the tour waiting for it meanwhile (its viewers
// are told "waiting", then "resumed"). It keeps a watched or
// presented tour's connection from being closed as idle, and turns the
// server's answers into state changes. No DOM (tourpanel.js shows it).

/**
 * @typedef {"none"|"starting"|"presenting"|"joining"|"viewing"|"ended"} TourStateName
 *   none: in no tour; starting: `start` sent or to be sent (also while a
 *   presenter reconnects: `tour` is then its id); presenting: the server
 *   answered `started`; joining: `join` sent or to be sent (also while a
 *   viewer reconnects and waits for its presenter); viewing: the server
 *   answered `joined`; ended: the tour this connection took part in is over
 *   (`reason` says why)
 *
 * @typedef {object} TourState
 * @property {TourStateName} state
 * @property {"presenter"|"viewer"|null} role
 * @property {string|null} tour     the id (also of the tour that ended)
 * @property {number|null} viewers  how many watch (presenter: every change; viewer: at joining)
 * @property {string|null} reason   why the tour ended, in state "ended"
 */

/** A tour id as the server makes and takes them: 16 hex digits. */
export const TOUR_ID = /^[0-9a-f]{16}$/;

const MIN_KEEPALIVE_MS = 5000;
const MAX_KEEPALIVE_MS = 60000;
// After a lost connection, a viewer retries `unknown_tour` (and a presenter
// `tour_taken`: its old connection may not be closed yet) from RETRY_MIN_MS,
// doubling up to RETRY_MAX_MS, for REJOIN_FOR_MS from the first refusal.
export const REJOIN_FOR_MS = 60000;
const RETRY_MIN_MS = 250;
const RETRY_MAX_MS = 5000;
// Fresh ids a new tour tries when the server answers `tour_taken`.
const START_ATTEMPTS = 3;

/** A new tour key: 32 hex digits (128 bits) from the browser's random source. */
export function newTourKey() {
    const bytes = new Uint8Array(16);
    crypto.getRandomValues(bytes);
    return Array.from(bytes, (b) => b.toString(16).padStart(2, "0")).join("");
}

// FIPS 180-4 §4.2.2: the first 32 bits of the fractional parts of the cube
// roots of the first 64 primes.
const SHA256_K = new Uint32Array([
    0x428a2f98, 0x71374491, 0xb5c0fbcf, 0xe9b5dba5, 0x3956c25b, 0x59f111f1, 0x923f82a4, 0xab1c5ed5,
    0xd807aa98, 0x12835b01, 0x243185be, 0x550c7dc3, 0x72be5d74, 0x80deb1fe, 0x9bdc06a7, 0xc19bf174,
    0xe49b69c1, 0xefbe4786, 0x0fc19dc6, 0x240ca1cc, 0x2de92c6f, 0x4a7484aa, 0x5cb0a9dc, 0x76f988da,
    0x983e5152, 0xa831c66d, 0xb00327c8, 0xbf597fc7, 0xc6e00bf3, 0xd5a79147, 0x06ca6351, 0x14292967,
    0x27b70a85, 0x2e1b2138, 0x4d2c6dfc, 0x53380d13, 0x650a7354, 0x766a0abb, 0x81c2c92e, 0x92722c85,
    0xa2bfe8a1, 0xa81a664b, 0xc24b8b70, 0xc76c51a3, 0xd192e819, 0xd6990624, 0xf40e3585, 0x106aa070,
    0x19a4c116, 0x1e376c08, 0x2748774c, 0x34b0bcb5, 0x391c0cb3, 0x4ed8aa4a, 0x5b9cca4f, 0x682e6ff3,
    0x748f82ee, 0x78a5636f, 0x84c87814, 0x8cc70208, 0x90befffa, 0xa4506ceb, 0xbef9a3f7, 0xc67178f2]);

/**
 * The SHA-256 of a string's UTF-8 bytes as 64 hex digits. Written out
 * because crypto.subtle exists only on https (and localhost) pages.
 * @param {string} text
 * @returns {string}
 */
export function sha256Hex(text) {
    const data = new TextEncoder().encode(text);
    // The bytes, a 1 bit, zeros and the length in bits: whole 64-byte blocks.
    const length = Math.ceil((data.length + 9) / 64) * 64;
    const bytes = new Uint8Array(length);
    bytes.set(data);
    bytes[data.length] = 0x80;
    const view = new DataView(bytes.buffer);
    view.setUint32(length - 8, Math.floor(data.length / 0x20000000));
    view.setUint32(length - 4, (data.length * 8) >>> 0);
    const h = new Uint32Array([0x6a09e667, 0xbb67ae85, 0x3c6ef372, 0xa54ff53a,
        0x510e527f, 0x9b05688c, 0x1f83d9ab, 0x5be0cd19]);
    const w = new Uint32Array(64);
    const rotr = (x, n) => (x >>> n) | (x << (32 - n));
    for (let at = 0; at < length; at += 64) {
        for (let i = 0; i < 16; ++i) {
            w[i] = view.getUint32(at + 4 * i);
        }
        for (let i = 16; i < 64; ++i) {
            const s0 = rotr(w[i - 15], 7) ^ rotr(w[i - 15], 18) ^ (w[i - 15] >>> 3);
            const s1 = rotr(w[i - 2], 17) ^ rotr(w[i - 2], 19) ^ (w[i - 2] >>> 10);
            w[i] = w[i - 16] + s0 + w[i - 7] + s1;
        }
        let [a, b, c, d, e, f, g, k] = h;
        for (let i = 0; i < 64; ++i) {
            const t1 = k + (rotr(e, 6) ^ rotr(e, 11) ^ rotr(e, 25)) + ((e & f) ^ (~e & g)) +
                SHA256_K[i] + w[i];
            const t2 = (rotr(a, 2) ^ rotr(a, 13) ^ rotr(a, 22)) + ((a & b) ^ (a & c) ^ (b & c));
            k = g; g = f; f = e; e = (d + t1) >>> 0;
            d = c; c = b; b = a; a = (t1 + t2) >>> 0;
        }
        h[0] += a; h[1] += b; h[2] += c; h[3] += d; h[4] += e; h[5] += f; h[6] += g; h[7] += k;
    }
    return Array.from(h, (x) => x.toString(16).padStart(8, "0")).join("");
}

/** The id of the tour a key presents: the first 16 hex digits of its SHA-256. */
export function tourIdOfKey(key) {
    return sha256Hex(key).slice(0, 16);
}

/**
 * The tour id in what a person typed or pasted: the id itself, or a link
 * with ?tour=<id>. Null when there is none.
 * @param {string} text
 * @returns {string|null}
 */
export function tourIdFrom(text) {
    const value = String(text || "").trim();
    if (!value) {
        return null;
    }
    if (/[?&]tour=/.test(value)) {
        try {
            const id = new URL(value, "http://localhost/").searchParams.get("tour");
            return id ? id.trim().toLowerCase() : null;
        } catch {
            return null;
        }
    }
    return value.toLowerCase();
}

export class TourSession {
    /**
     * @param {{send: (message: object) => boolean,
     *          route?: (tour: string|null, now: boolean) => boolean,
     *          keys?: {load: () => string|null, save: (key: string|null) => void},
     *          onChange: (state: TourState, action: string) => void}} callbacks
     *     send: false while the connection is not open (sent again at connected());
     *     route: the connection's URL for that tour (/ws?tour=ID; null: /ws), at
     *     once (now: reopened there when it is open elsewhere) or for the next
     *     connection; whether it is open there already (default: always);
     *     keys: where the key of the tour presented is kept for resume()
     *     (default: nowhere);
     *     onChange: after every change, with the server's action or a local one
     *     ("start", "join", "leave", "disconnected", "waiting", "refused");
     *     "waiting" also when the server says the presenter's connection was
     *     lost, "resumed" when it is back
     */
    constructor(callbacks) {
        this._send = callbacks.send;
        this._route = callbacks.route || (() => true);
        this._keys = callbacks.keys || {load: () => null, save: () => {}};
        this._key = null;           // the key of the tour presented or being started
        this._onChange = callbacks.onChange;
        /** @type {TourStateName} */ this._state = "none";
        this._tour = null;
        this._viewers = null;
        this._reason = null;
        this._wasViewing = false;   // joining again after a lost connection
        this._restarting = false;   // starting again after a lost connection
        this._startAttempts = 0;    // ids tried for a new tour
        this._sentHere = false;     // start / join sent on this connection
        this._waitingSince = null;  // the first refusal while coming back (Date.now())
        this._retryDelay = RETRY_MIN_MS;
        this._retryTimer = 0;
        this._waiters = [];         // [{kind: "start"|"join", resolve, reject}]
        this._keepaliveMs = MAX_KEEPALIVE_MS;
        this._keepalive = 0;
        this._destroyed = false;
    }

    /** @returns {TourState} */
    get state() {
        const role = this._state === "starting" || this._state === "presenting" ? "presenter"
            : this._state === "joining" || this._state === "viewing" ? "viewer" : null;
        // A new tour's id is the server's to confirm (`started`); a tour
        // started again keeps the id its viewers know.
        const tour = this._state === "starting" && !this._restarting ? null : this._tour;
        return {state: this._state, role, tour, viewers: this._viewers,
            reason: this._state === "ended" ? this._reason : null};
    }

    /** True while coming back after a lost connection waits for the server to take the tour again. */
    get waiting() {
        return this._waitingSince !== null;
    }

    /** True while this connection watches a tour or is joining one: no renders of its own. */
    get watching() {
        return this._state === "joining" || this._state === "viewing";
    }

    /** True while this connection presents a tour or is starting one. */
    get presenting() {
        return this._state === "starting" || this._state === "presenting";
    }

    /**
     * Keeps a tour's connection from being closed as idle: a viewer sends
     * nothing else. From the welcome's limits.idle_timeout_s.
     * @param {number} idleTimeoutS
     */
    setIdleTimeout(idleTimeoutS) {
        const third = idleTimeoutS > 0 ? idleTimeoutS * 1000 / 3 : MAX_KEEPALIVE_MS;
        this._keepaliveMs = Math.min(MAX_KEEPALIVE_MS, Math.max(MIN_KEEPALIVE_MS, third));
        this._scheduleKeepalive();
    }

    /**
     * Presents a tour.
     * @returns {Promise<string>} the tour's id, once the server answered
     */
    start() {
        if (this._state === "presenting") {
            return Promise.resolve(this._tour);
        }
        if (this.watching) {
            return Promise.reject(new Error("leave the tour you are watching before presenting one"));
        }
        const promise = this._wait("start");
        if (this._state !== "starting") {
            this._restarting = false;
            this._startAttempts = 1;
            this._resetRetry();
            this._newKey();
            this._set("starting", tourIdOfKey(this._key), null);
            this._sendStart();
            this._changed("start");
        }
        return promise;
    }

    /**
     * Presents again the tour whose key the key store holds (this page
     * presented it before a reload), as after a lost connection: at the
     * next connection. False when it holds none, or this connection is in
     * a tour already.
     * @returns {boolean}
     */
    resume() {
        let key = null;
        try {
            key = this._keys.load();
        } catch {
            key = null;
        }
        if (typeof key !== "string" || !/^[0-9a-f]{32}$/.test(key) || this._state !== "none") {
            return false;
        }
        this._key = key;
        this._restarting = true;
        this._set("starting", tourIdOfKey(key), null);
        this._sentHere = false;
        this._route(this._tour, false);
        this._changed("disconnected");
        return true;
    }

    /**
     * Watches the tour of that id; its frames come without asking.
     * @param {string} id
     * @returns {Promise<{tour: string, viewers: number|null}>} once the server answered
     */
    join(id) {
        const tour = typeof id === "string" ? id.trim() : "";
        if (!TOUR_ID.test(tour)) {
            return Promise.reject(new TypeError("a tour id is 16 characters, 0-9 and a-f"));
        }
        if (this.presenting) {
            return Promise.reject(new Error("end the tour you present before joining one"));
        }
        if (this._state === "viewing" && this._tour === tour) {
            return Promise.resolve({tour, viewers: this._viewers});
        }
        if (this._state === "joining" && this._tour === tour) {
            return this._wait("join");
        }
        // Waiters for another tour will not be answered.
        this._settle("join", null, new Error("joining another tour instead"));
        if (this._state === "viewing" && this._sentHere) {
            this._send({type: "tour", action: "leave"});
        }
        const promise = this._wait("join");
        this._set("joining", tour, null);
        this._wasViewing = false;
        this._resetRetry();
        this._sendJoin();
        this._changed("join");
        return promise;
    }

    /**
     * Stops watching, or ends the tour presented. Takes effect at once: the
     * server handles messages in order, so a render sent after this one is
     * this connection's own again.
     */
    leave() {
        const was = this._state;
        if (was === "none") {
            return;
        }
        if (was !== "ended" && this._sentHere) {
            this._send({type: "tour", action: "leave"});
        }
        this._settle(null, null, new Error("the tour was left"));
        this._set("none", null, null);
        this._wasViewing = false;
        this._restarting = false;
        this._sentHere = false;
        this._resetRetry();
        this._route(null, false);
        this._changed("leave");
    }

    /** The connection is open and said welcome: sends what the state needs. */
    connected() {
        if (this._sentHere) {
            return;
        }
        if (this._state === "starting") {
            this._sendStart();
        } else if (this._state === "joining") {
            this._sendJoin();
        }
    }

    /**
     * The connection closed (the server stopping closes with 1001): both
     * sides come back once it is open again, at the tour's URL: a presenter
     * starts its tour again under the same id (its viewers were told it
     * ended, or lost their connection too), a viewer joins again.
     */
    disconnected() {
        this._sentHere = false;
        clearTimeout(this._retryTimer);
        this._retryTimer = 0;
        if (this._state === "presenting") {
            this._restarting = true;
            this._set("starting", this._tour, this._viewers);
            this._changed("disconnected");
        } else if (this._state === "viewing") {
            this._wasViewing = true;
            this._set("joining", this._tour, this._viewers);
            this._changed("disconnected");
        }
    }

    /**
     * A `tour` message from the server.
     * @param {{action: string, tour: string|null, viewers?: number, reason?: string}} message
     */
    onMessage(message) {
        const viewers = Number.isSafeInteger(message.viewers) ? message.viewers : null;
        const ours = typeof message.tour === "string" && message.tour === this._tour;
        switch (message.action) {
        case "started":
            // Also the answer to a keepalive: nothing changes then.
            if (this._state === "starting" && typeof message.tour === "string") {
                this._set("presenting", message.tour, viewers ?? this._viewers ?? 0);
                this._restarting = false;
                this._resetRetry();
                this._settle("start", message.tour, null);
                this._changed("started");
            }
            break;
        case "joined":
            if (ours && this._state === "joining") {
                this._set("viewing", this._tour, viewers);
                this._wasViewing = false;
                this._resetRetry();
                this._settle("join", {tour: this._tour, viewers: this._viewers}, null);
                this._changed("joined");
            }
            break;
        case "viewers":
            if (ours && this._state === "presenting" && viewers !== null) {
                this._viewers = viewers;
                this._scheduleKeepalive();
                this._changed("viewers");
            }
            break;
        case "waiting":
            // The presenter's connection was lost; the server waits for it.
            if (ours && this.watching) {
                this._changed("waiting");
            }
            break;
        case "resumed":
            if (ours && this.watching) {
                this._changed("resumed");
            }
            break;
        case "ended":
            // To a viewer when the presenter left; to a presenter that left
            // (already "none" here, as leave() is at once), or whose tour
            // another connection took over with the key.
            if (ours && (this.watching || this.presenting)) {
                this._settle(null, null, new Error("the tour ended"));
                this._set("ended", this._tour, null,
                    typeof message.reason === "string" ? message.reason : "the tour ended");
                this._wasViewing = false;
                this._resetRetry();
                this._route(null, false);
                this._changed("ended");
            }
            break;
        default:
            // "left" answers a leave() that took effect already.
            break;
        }
    }

    /**
     * An `error` message: the answer to a start or join when it is
     * `unknown_tour`, `tour_taken` or `in_tour` with no render id.
     * @returns {boolean} whether it was about the tour
     */
    onError(message) {
        if (message.id !== null && message.id !== undefined) {
            return false;
        }
        const text = typeof message.message === "string" ? message.message : message.code;
        if (message.code === "unknown_tour" && this._state === "joining") {
            // Back from a lost connection before the presenter: ask again.
            if (this._wasViewing && this._retry(() => this._sendJoin())) {
                return true;
            }
            const rejoin = this._wasViewing;
            this._settle("join", null, new Error(text));
            // A tour that did not come back: ended; a wrong or stale id: just
            // not in a tour (the banner says why).
            if (rejoin) {
                this._set("ended", this._tour, null,
                    "the presenter did not come back after the connection was lost");
            } else {
                this._set("none", null, null);
            }
            this._refused();
            return true;
        }
        if (message.code === "tour_taken" && this._state === "starting") {
            if (this._restarting) {
                // Our own earlier connection may still hold it on the server.
                if (this._retry(() => this._sendStart())) {
                    return true;
                }
                this._settle("start", null, new Error(text));
                this._set("ended", this._tour, null, "the tour could not be presented again: " + text);
            } else if (this._startAttempts < START_ATTEMPTS) {
                this._startAttempts += 1;
                this._newKey();
                this._tour = tourIdOfKey(this._key);
                this._sentHere = false;
                this._sendStart();
                return true;
            } else {
                this._settle("start", null, new Error(text));
                this._set("none", null, null);
            }
            this._refused();
            return true;
        }
        if (message.code === "bad_key" && this._state === "starting") {
            // Not this tour's key: nothing to retry.
            this._settle("start", null, new Error(text));
            this._set(this._restarting ? "ended" : "none", this._restarting ? this._tour : null,
                null, "the tour could not be presented again: " + text);
            this._refused();
            return true;
        }
        if (message.code === "in_tour" && (this._state === "starting" || this._state === "joining")) {
            this._settle(null, null, new Error(text));
            this._set("none", null, null);
            this._refused();
            return true;
        }
        return false;
    }

    /** Stops the keepalive; rejects what waits. */
    destroy() {
        this._destroyed = true;
        clearInterval(this._keepalive);
        clearTimeout(this._retryTimer);
        this._keepalive = this._retryTimer = 0;
        this._settle(null, null, new Error("the view was destroyed"));
    }

    // --- internals ----------------------------------------------------------

    // start / join over a connection at the tour's URL: now when it is open
    // there, else at connected() once it is (reopened there if need be).
    _sendStart() {
        this._sentHere = this._route(this._tour, true) &&
            this._send({type: "tour", action: "start", key: this._key});
    }

    /**
     * A viewer asks for the tour's picture afresh (its H.264 decoder lost its
     * place): the server sends the last frame again and makes one of the
     * tour's next frames a keyframe. Nothing while not viewing.
     */
    refresh() {
        if (this._state === "viewing" && this._sentHere) {
            this._send({type: "tour", action: "join", tour: this._tour, keyframe: true});
        }
    }

    _sendJoin() {
        this._sentHere = this._route(this._tour, true) &&
            this._send({type: "tour", action: "join", tour: this._tour});
    }

    // Sends again (`resend`) after the backoff, while the window since the
    // first refusal lasts; false once it is over.
    _retry(resend) {
        const now = Date.now();
        const first = this._waitingSince === null;
        if (first) {
            this._waitingSince = now;
        } else if (now - this._waitingSince > REJOIN_FOR_MS) {
            this._resetRetry();
            return false;
        }
        const delay = this._retryDelay;
        this._retryDelay = Math.min(RETRY_MAX_MS, delay * 2);
        this._sentHere = false;
        clearTimeout(this._retryTimer);
        const state = this._state;
        this._retryTimer = setTimeout(() => {
            this._retryTimer = 0;
            if (this._state === state && !this._sentHere && !this._destroyed) {
                resend();
            }
        }, delay);
        if (first) {
            this._changed("waiting");
        }
        return true;
    }

    _resetRetry() {
        clearTimeout(this._retryTimer);
        this._retryTimer = 0;
        this._waitingSince = null;
        this._retryDelay = RETRY_MIN_MS;
    }

    // A start or join the server refused for good: back to the page's own URL.
    _refused() {
        this._wasViewing = false;
        this._restarting = false;
        this._sentHere = false;
        this._resetRetry();
        this._route(null, false);
        this._changed("refused");
    }

    // A new key for a new tour, kept for a reload.
    _newKey() {
        this._key = newTourKey();
        this._saveKey(this._key);
    }

    _saveKey(key) {
        try {
            this._keys.save(key);
        } catch (error) {
            console.warn("marion: the tour's key could not be kept:", error);
        }
    }

    _set(state, tour, viewers, reason = null) {
        if (this._key !== null && state !== "starting" && state !== "presenting") {
            // Not presenting any more: the key is of no use.
            this._key = null;
            this._saveKey(null);
        }
        this._state = state;
        this._tour = tour;
        this._viewers = viewers;
        this._reason = reason;
        this._scheduleKeepalive();
    }

    _changed(action) {
        try {
            this._onChange(this.state, action);
        } catch (error) {
            console.warn("marion: tour change handler failed:", error);
        }
    }

    _wait(kind) {
        return new Promise((resolve, reject) => {
            this._waiters.push({kind, resolve, reject});
        });
    }

    // Resolves (error null) or rejects the waiters of `kind` (null: all).
    _settle(kind, value, error) {
        const keep = [];
        for (const waiter of this._waiters) {
            if (kind !== null && waiter.kind !== kind) {
                keep.push(waiter);
            } else if (error) {
                waiter.reject(error);
            } else {
                waiter.resolve(value);
            }
        }
        this._waiters = keep;
    }

    // A viewer sends nothing, and a presenter with viewers may sit still for
    // a long while: the same join or start again (the server answers it
    // without changing anything) is traffic enough for the idle timeout.
    _scheduleKeepalive() {
        clearInterval(this._keepalive);
        this._keepalive = 0;
        const needed = this._state === "viewing" ||
            (this._state === "presenting" && this._viewers > 0);
        if (!needed || this._destroyed) {
            return;
        }
        this._keepalive = setInterval(() => {
            if (this._state === "viewing") {
                this._send({type: "tour", action: "join", tour: this._tour});
            } else if (this._state === "presenting") {
                this._send({type: "tour", action: "start"});
            }
        }, this._keepaliveMs);
    }
}
