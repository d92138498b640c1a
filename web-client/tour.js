// tour.js: this connection's part in a guided tour (docs/protocol.md, "Guided
// tours"). One connection presents: the server answers `start` with the
// tour's id and sends every frame the presenter gets to the viewers too.
// Others join by that id and, while they watch, must not render (the server
// answers `in_tour`). The session keeps the state, sends start / join / leave
// when the connection is open (again after a reconnection: a viewer rejoins,
// a presenter's tour ended with its connection), keeps a watched or
// presented tour's connection from being closed as idle, and turns the
// server's answers into state changes. No DOM (tourpanel.js shows it).

/**
 * @typedef {"none"|"starting"|"presenting"|"joining"|"viewing"|"ended"} TourStateName
 *   none: in no tour; starting: `start` sent or to be sent; presenting: the
 *   server answered `started`; joining: `join` sent or to be sent (also while
 *   a viewer reconnects); viewing: the server answered `joined`; ended: the
 *   tour this connection took part in is over (`reason` says why)
 *
 * @typedef {object} TourState
 * @property {TourStateName} state
 * @property {"presenter"|"viewer"|null} role
 * @property {string|null} tour     the id (also of the tour that ended)
 * @property {number|null} viewers  how many watch (presenter: every change; viewer: at joining)
 * @property {string|null} reason   why the tour ended, in state "ended"
 */

/** A tour id as the server makes them: 16 hex digits. */
export const TOUR_ID = /^[0-9a-f]{16}$/;

const MIN_KEEPALIVE_MS = 5000;
const MAX_KEEPALIVE_MS = 60000;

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
     *          onChange: (state: TourState, action: string) => void}} callbacks
     *     send: false while the connection is not open (sent again at connected());
     *     onChange: after every change, with the server's action or a local one
     *     ("start", "join", "leave", "disconnected", "refused")
     */
    constructor(callbacks) {
        this._send = callbacks.send;
        this._onChange = callbacks.onChange;
        /** @type {TourStateName} */ this._state = "none";
        this._tour = null;
        this._viewers = null;
        this._reason = null;
        this._wasViewing = false;   // joining again after a lost connection
        this._sentHere = false;     // start / join sent on this connection
        this._waiters = [];         // [{kind: "start"|"join", resolve, reject}]
        this._keepaliveMs = MAX_KEEPALIVE_MS;
        this._keepalive = 0;
        this._destroyed = false;
    }

    /** @returns {TourState} */
    get state() {
        const role = this._state === "starting" || this._state === "presenting" ? "presenter"
            : this._state === "joining" || this._state === "viewing" ? "viewer" : null;
        return {state: this._state, role, tour: this._tour, viewers: this._viewers,
            reason: this._state === "ended" ? this._reason : null};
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
            this._set("starting", null, null);
            this._sentHere = this._send({type: "tour", action: "start"});
            this._changed("start");
        }
        return promise;
    }

    /**
     * Watches the tour of that id; its frames come without asking.
     * @param {string} id
     * @returns {Promise<{tour: string, viewers: number|null}>} once the server answered
     */
    join(id) {
        const tour = typeof id === "string" ? id.trim() : "";
        if (!tour) {
            return Promise.reject(new TypeError("a tour id is needed"));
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
        this._sentHere = this._send({type: "tour", action: "join", tour});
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
        this._sentHere = false;
        this._changed("leave");
    }

    /** The connection is open and said welcome: sends what the state needs. */
    connected() {
        if (this._sentHere) {
            return;
        }
        if (this._state === "starting") {
            this._sentHere = this._send({type: "tour", action: "start"});
        } else if (this._state === "joining") {
            this._sentHere = this._send({type: "tour", action: "join", tour: this._tour});
        }
    }

    /**
     * The connection closed: a presented tour ended with it (the server ends
     * it for its viewers); a viewer joins again once it is back.
     */
    disconnected() {
        this._sentHere = false;
        if (this.presenting) {
            const tour = this._tour;
            this._settle("start", null, new Error("the connection to the server was lost"));
            if (tour) {
                this._set("ended", tour, null, "the connection to the server was lost");
            } else {
                this._set("none", null, null);
            }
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
                this._set("presenting", message.tour, viewers ?? 0);
                this._settle("start", message.tour, null);
                this._changed("started");
            }
            break;
        case "joined":
            if (ours && this._state === "joining") {
                this._set("viewing", this._tour, viewers);
                this._wasViewing = false;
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
        case "ended":
            // To a viewer when the presenter left; to a presenter that left
            // (already "none" here, as leave() is at once).
            if (ours && (this.watching || this.presenting)) {
                this._settle(null, null, new Error("the tour ended"));
                this._set("ended", this._tour, null,
                    typeof message.reason === "string" ? message.reason : "the tour ended");
                this._wasViewing = false;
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
     * `unknown_tour` or `in_tour` with no render id.
     * @returns {boolean} whether it was about the tour
     */
    onError(message) {
        if (message.id !== null && message.id !== undefined) {
            return false;
        }
        if (message.code === "unknown_tour" && this._state === "joining") {
            const text = typeof message.message === "string" ? message.message : "no such tour";
            const rejoin = this._wasViewing;
            this._settle("join", null, new Error(text));
            // Back from a lost connection to a tour that ended meanwhile: ended;
            // a wrong or stale id: just not in a tour (the banner says why).
            if (rejoin) {
                this._set("ended", this._tour, null, "the tour ended while the connection was down");
            } else {
                this._set("none", null, null);
            }
            this._wasViewing = false;
            this._sentHere = false;
            this._changed("refused");
            return true;
        }
        if (message.code === "in_tour" && (this._state === "starting" || this._state === "joining")) {
            const text = typeof message.message === "string" ? message.message : "in another tour";
            this._settle(null, null, new Error(text));
            this._set("none", null, null);
            this._sentHere = false;
            this._changed("refused");
            return true;
        }
        return false;
    }

    /** Stops the keepalive; rejects what waits. */
    destroy() {
        this._destroyed = true;
        clearInterval(this._keepalive);
        this._keepalive = 0;
        this._settle(null, null, new Error("the view was destroyed"));
    }

    // --- internals ----------------------------------------------------------

    _set(state, tour, viewers, reason = null) {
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
