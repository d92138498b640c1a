// status.js: the status banner over the view. Shows the connection state
// ("Connecting…", "Connected", "Connection to the server lost — reconnecting
// in N s" with a live countdown and a "Retry now" button, "Cannot reach the
// server — retrying in N s" before any connection opened) and the server's
// error messages for a few seconds each, with their code, other notices
// (a guided tour that ended), and why the server refuses this page's
// origin. It is a polite live region, so screen readers hear it too.

const CONNECTED_MS = 1500;
const ERROR_MS = 5000;

export class StatusBanner {
    /**
     * @param {HTMLElement} parent
     * @param {{onRetry: () => void}} callbacks
     */
    constructor(parent, callbacks) {
        this.element = document.createElement("div");
        this.element.className = "marion-status";
        this.element.setAttribute("role", "status");
        this.element.setAttribute("aria-live", "polite");
        this._text = document.createElement("span");
        this._text.className = "marion-status-text";
        this._retry = document.createElement("button");
        this._retry.type = "button";
        this._retry.className = "marion-status-retry";
        this._retry.textContent = "Retry now";
        this._retry.hidden = true;
        this._retry.addEventListener("click", () => {
            try {
                callbacks.onRetry();
            } catch (error) {
                console.warn("marion: retry failed:", error);
            }
        });
        this.element.append(this._text, this._retry);
        this.element.hidden = true;
        parent.appendChild(this.element);
        this._hideTimer = 0;
        this._countdown = 0;
        this._connection = null; // the persistent connection message
        this._errorUntil = 0;
        this._refusal = null;    // the server's reason for refusing this page
    }

    /** The text shown now ("" when hidden). */
    get text() {
        return this.element.hidden ? "" : this._text.textContent;
    }

    /**
     * Shows the connection state.
     * @param {"connecting"|"open"|"closed"} state
     * @param {{retryAt?: number|null, idle?: boolean, wasOpen?: boolean}} [info]
     */
    connection(state, info = {}) {
        clearInterval(this._countdown);
        this._countdown = 0;
        if (state === "closed") {
            this._errorUntil = 0; // losing the connection matters more than an error
        }
        if (state === "connecting") {
            this._connection = {text: "Connecting…", kind: "info", retry: false};
        } else if (state === "open") {
            this._connection = null;
            this._show("Connected", "ok", false, CONNECTED_MS);
            return;
        } else if (info.idle) {
            this._connection = {text: "Disconnected after a while without input — " +
                "touch the view or press Retry to reconnect", kind: "warn", retry: true};
        } else if (info.retryAt) {
            const update = () => {
                const seconds = Math.max(0, Math.ceil((info.retryAt - Date.now()) / 1000));
                const what = info.wasOpen
                    ? "Connection to the server lost — reconnecting"
                    : this._refusal ? `The server refuses this page: ${this._refusal} — retrying`
                    : "Cannot reach the server — retrying";
                this._connection = {kind: "error", retry: true,
                    text: seconds > 0 ? `${what} in ${seconds} s` : `${what}…`};
                if (Date.now() >= this._errorUntil) {
                    this._showConnection();
                }
            };
            update();
            this._countdown = setInterval(update, 250);
            return;
        } else {
            this._connection = {text: "Disconnected", kind: "error", retry: true};
        }
        if (Date.now() >= this._errorUntil) {
            this._showConnection();
        }
    }

    /**
     * Shows a server error for a few seconds; the connection message, if
     * any, comes back after it.
     * @param {{code: string, message: string}} error
     */
    error(error) {
        const code = typeof error.code === "string" ? error.code : "error";
        const message = typeof error.message === "string" ? error.message : "";
        this._errorUntil = Date.now() + ERROR_MS;
        this._show(`Server error (${code}): ${message}`, "error", false, ERROR_MS);
    }

    /**
     * Shows a message of the view's own for a while (a tour that ended), as
     * an error is shown: the connection message, if any, comes back after it.
     * @param {string} text
     * @param {"info"|"ok"|"warn"|"error"} [kind="info"]
     * @param {number} [ms=5000]
     */
    notice(text, kind = "info", ms = ERROR_MS) {
        this._errorUntil = Date.now() + ms;
        this._show(String(text), kind, false, ms);
    }

    /**
     * The server's reason for refusing WebSockets from this page's origin
     * (null: none known), shown instead of "Cannot reach the server" until a
     * connection opens.
     * @param {string|null} reason
     */
    refusal(reason) {
        this._refusal = reason || null;
    }

    /** Stops every timer and removes the banner. */
    destroy() {
        clearTimeout(this._hideTimer);
        clearInterval(this._countdown);
        this._hideTimer = this._countdown = 0;
        this.element.remove();
    }

    _showConnection() {
        const c = this._connection;
        if (c) {
            this._show(c.text, c.kind, c.retry, 0);
        }
    }

    _show(text, kind, retry, hideAfterMs) {
        clearTimeout(this._hideTimer);
        this._hideTimer = 0;
        if (this._text.textContent !== text) {
            this._text.textContent = text;
        }
        this.element.dataset.kind = kind;
        this._retry.hidden = !retry;
        this.element.hidden = false;
        if (hideAfterMs > 0) {
            this._hideTimer = setTimeout(() => {
                this._hideTimer = 0;
                this._errorUntil = 0;
                if (this._connection) {
                    this._showConnection();
                } else {
                    this.element.hidden = true;
                }
            }, hideAfterMs);
        }
    }
}
