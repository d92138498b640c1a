// overlay.js: the frame statistics and their small corner overlay. FrameStats
// counts what arrives (frames per second and kB/s over the last second, the
// median latency from sending a render to receiving its picture over the
// last ten, the worker and device of the last frame, its codec, and whether
// the server's frame cache answered it); StatsOverlay shows them.

const WINDOW_MS = 1000;
const LATENCY_SAMPLES = 10;

function median(values) {
    if (values.length === 0) {
        return null;
    }
    const sorted = [...values].sort((a, b) => a - b);
    const middle = sorted.length >> 1;
    return sorted.length % 2 ? sorted[middle] : (sorted[middle - 1] + sorted[middle]) / 2;
}

/**
 * A snapshot of the statistics.
 * @typedef {object} Stats
 * @property {number} fps            frames drawn in the last second
 * @property {number|null} latencyMs median send-to-picture time of the last 10 frames
 * @property {number} kBps           kilobytes (1000 B) of pictures received in the last second
 * @property {number|null} worker    the last frame's worker
 * @property {string|null} device    the last frame's device
 * @property {number|null} renderMs  the last frame's render_ms
 * @property {string|null} cache     the last frame's `cache`: "miss", "hit" or
 *     "shared" (null when the server's frame cache is off)
 * @property {number} cacheHits      frames received that the cache answered ("hit" or "shared")
 * @property {string|null} codec     the last frame's codec, "jpeg" or "h264"
 * @property {string} decoder        how frames are decoded and, for JPEG, why
 *     not H.264 ("h264 (WebCodecs)", "jpeg (this browser has no WebCodecs ...)")
 * @property {number} keyframes      H.264 keyframes received
 * @property {number} tourFrames     frames received as a tour's viewer
 * @property {number} framesReceived frames received since the view started
 * @property {number} framesDrawn    frames drawn since the view started
 * @property {number} bytesReceived  picture bytes received since the view started
 * @property {number} dropped        `dropped` answers received
 * @property {number} errors         `error` messages received
 */

export class FrameStats {
    constructor() {
        this._received = []; // [time, bytes]
        this._drawn = [];    // times
        this._latencies = [];
        this.worker = null;
        this.device = null;
        this.renderMs = null;
        this.cache = null;
        this.cacheHits = 0;
        this.codec = null;
        this.decoder = "";
        this.keyframes = 0;
        this.tourFrames = 0;
        this.framesReceived = 0;
        this.framesDrawn = 0;
        this.bytesReceived = 0;
        this.dropped = 0;
        this.errors = 0;
    }

    /** Counts a frame and its picture as received. */
    frameReceived(frame, bytes, latencyMs, now = performance.now()) {
        this.framesReceived += 1;
        this.bytesReceived += bytes;
        this._received.push([now, bytes]);
        if (Number.isFinite(latencyMs)) {
            this._latencies.push(latencyMs);
            if (this._latencies.length > LATENCY_SAMPLES) {
                this._latencies.shift();
            }
        }
        this.worker = Number.isFinite(frame.worker) ? frame.worker : null;
        this.device = typeof frame.device === "string" ? frame.device : null;
        this.renderMs = Number.isFinite(frame.render_ms) ? frame.render_ms : null;
        this.cache = typeof frame.cache === "string" ? frame.cache : null;
        if (this.cache === "hit" || this.cache === "shared") {
            this.cacheHits += 1;
        }
        this.codec = typeof frame.codec === "string" ? frame.codec : "jpeg";
        if (this.codec === "h264" && frame.keyframe === true) {
            this.keyframes += 1;
        }
        if (typeof frame.tour === "string") {
            this.tourFrames += 1;
        }
        this._trim(now);
    }

    /** Counts a frame as drawn. */
    frameDrawn(now = performance.now()) {
        this.framesDrawn += 1;
        this._drawn.push(now);
        this._trim(now);
    }

    _trim(now) {
        const since = now - WINDOW_MS;
        while (this._received.length && this._received[0][0] < since) {
            this._received.shift();
        }
        while (this._drawn.length && this._drawn[0] < since) {
            this._drawn.shift();
        }
    }

    /** @returns {Stats} */
    snapshot(now = performance.now()) {
        this._trim(now);
        let bytes = 0;
        for (const [, b] of this._received) {
            bytes += b;
        }
        return {
            fps: this._drawn.length,
            latencyMs: median(this._latencies),
            kBps: bytes / 1000,
            worker: this.worker,
            device: this.device,
            renderMs: this.renderMs,
            cache: this.cache,
            cacheHits: this.cacheHits,
            codec: this.codec,
            decoder: this.decoder,
            keyframes: this.keyframes,
            tourFrames: this.tourFrames,
            framesReceived: this.framesReceived,
            framesDrawn: this.framesDrawn,
            bytesReceived: this.bytesReceived,
            dropped: this.dropped,
            errors: this.errors,
        };
    }
}

/** The overlay: a few lines of text in a corner of the view, refreshed twice a second. */
export class StatsOverlay {
    /**
     * @param {HTMLElement} parent
     * @param {FrameStats} stats
     * @param {{visible?: boolean}} [options]
     */
    constructor(parent, stats, options = {}) {
        this._stats = stats;
        this.element = document.createElement("div");
        this.element.className = "marion-overlay";
        this._line1 = document.createElement("div");
        this._line2 = document.createElement("div");
        this.element.append(this._line1, this._line2);
        parent.appendChild(this.element);
        this._timer = 0;
        this.visible = options.visible !== false;
    }

    /** Whether the overlay shows. */
    get visible() {
        return !this.element.hidden;
    }

    set visible(value) {
        this.element.hidden = !value;
        clearInterval(this._timer);
        this._timer = 0;
        if (value) {
            this.refresh();
            this._timer = setInterval(() => this.refresh(), 500);
        }
    }

    /** Redraws the numbers now. */
    refresh() {
        try {
            const s = this._stats.snapshot();
            const latency = s.latencyMs === null ? "–" : `${Math.round(s.latencyMs)} ms`;
            // The cache on the short line: the device's name can fill a phone's width.
            this._line1.textContent =
                `${s.fps} fps · ${latency} · ${s.kBps.toFixed(s.kBps < 100 ? 1 : 0)} kB/s` +
                (s.codec ? ` · ${s.codec}` : "") + (s.cache ? ` · cache ${s.cache}` : "");
            this._line2.textContent = s.device === null
                ? "waiting for frames"
                : `worker ${s.worker} · ${s.device}`;
        } catch (error) {
            console.warn("marion: overlay refresh failed:", error);
        }
    }

    /** Stops the refresh and removes the overlay. */
    destroy() {
        clearInterval(this._timer);
        this._timer = 0;
        this.element.remove();
    }
}
