// latency.js: input to picture, as a person holding the phone sees it. Each
// camera input (a pointer or touch move, a wheel step, a key) is stamped
// with its time; each render carries the stamp of the newest input it
// reflects; when a frame is drawn, every input it reflects that no earlier
// frame did has its latency: drawn minus input time. bench/link/ reads the
// samples through MarionView.inputLatency.

const KEEP = 2000;    // samples kept, newest
const PENDING = 512;  // inputs waiting for a frame, at most
const IDS = 256;      // render stamps kept

function percentile(sorted, p) {
    if (sorted.length === 0) {
        return null;
    }
    const index = Math.min(sorted.length - 1, Math.max(0, Math.ceil(p * sorted.length) - 1));
    return sorted[index];
}

export class InputLatency {
    constructor() {
        this._pending = [];        // input times no frame has shown yet
        this._stamps = new Map();  // render id -> the newest input time it reflects
        this._lastInput = null;
        /** Latencies in ms, oldest first. */
        this.samples = [];
    }

    /** A camera input now. */
    input(now = performance.now()) {
        this._lastInput = now;
        this._pending.push(now);
        if (this._pending.length > PENDING) {
            this._pending.shift();
        }
    }

    /** The stamp a render asked for now carries: the newest input, or null. */
    stamp() {
        return this._lastInput;
    }

    /** Render `id` went out reflecting the inputs up to `stamp`. */
    sent(id, stamp) {
        if (stamp === null || stamp === undefined) {
            return;
        }
        this._stamps.set(id, stamp);
        if (this._stamps.size > IDS) {
            this._stamps.delete(this._stamps.keys().next().value);
        }
    }

    /** Render `id`'s frame is on screen. */
    drawn(id, now = performance.now()) {
        const stamp = this._stamps.get(id);
        if (stamp === undefined) {
            return;
        }
        this._stamps.delete(id);
        while (this._pending.length && this._pending[0] <= stamp) {
            this.samples.push(now - this._pending.shift());
        }
        if (this.samples.length > KEEP) {
            this.samples.splice(0, this.samples.length - KEEP);
        }
    }

    /** Forgets the samples (a measurement starts). */
    clear() {
        this.samples = [];
        this._pending = [];
    }

    /** {count, medianMs, p95Ms} of the samples kept. */
    summary() {
        const sorted = [...this.samples].sort((a, b) => a - b);
        return {count: sorted.length, medianMs: percentile(sorted, 0.5),
            p95Ms: percentile(sorted, 0.95)};
    }
}
