// budget.js: how sharp the frames can be while the user interacts. The view
// renders at device pixels when the frame budget allows and scales down only
// as much as it must: from each interactive frame's own figures (queue_ms,
// render_ms, encode_ms, bytes) and its measured round trip it learns the
// link (a fixed round trip and a transfer rate: the picture's bytes come
// after its frame message, so the time between the two is their transfer)
// and how the server's time grows with pixels, and picks the largest step
// of a ladder of scales whose predicted round trip stays within the budget
// (default 50 ms; on a link whose own round trip is longer, 1.5 times that,
// so that pixels are judged by what they add). It steps down at once when over, up only when the next
// step would stay under 85 % of the budget and no sooner than a second after
// the last change: each change of size costs an H.264 stream an IDR.
//
// It also says how many renders to keep in flight (pipelineDepth()): at
// least the link's bandwidth-delay product in frames, and more while more
// pay: a pipeline one deeper is tried for a few frames and kept only if it
// brings 15 % more frames a second (a lossy link's TCP carries a lone frame
// slower than the link's rate, so the product alone underestimates it)
// without the picture lagging more than 10 % further behind the input (half
// a frame interval plus the median round trip): a render-bound server or a
// full link only queues the extra request, which the frames/s alone would
// reward. One that did not pay is tried again after a hold that doubles
// each time.

export const DEFAULT_BUDGET_MS = 50;
// The factor on each side of the device-pixel size, largest first.
export const LADDER = [1, 0.85, 0.71, 0.6, 0.5, 0.42, 0.35, 0.3, 0.25];
const SAMPLES = 8;
const UP_HEADROOM = 0.85;
const HOLD_MS = 1000;
// The most renders pipelineDepth() keeps in flight.
export const MAX_DEPTH = 6;
// A deeper pipeline is kept when it brings this many times the frames/s,
// and the input's lag grows by at most LAG_TOLERANCE times.
const PROBE_GAIN = 1.15;
const LAG_TOLERANCE = 1.1;
// Frames a depth is measured over (at least twice the depth).
const EPOCH_FRAMES = 8;
// A pause in the interaction longer than this restarts the measurement.
const EPOCH_GAP_MS = 500;
const PROBE_HOLD_MS = 4000;
const PROBE_HOLD_MAX_MS = 64000;

/**
 * @typedef {object} BudgetSample
 * @property {number} pixels    width x height of the frame
 * @property {number} serverMs  queue_ms + render_ms + encode_ms
 * @property {number} bytes
 * @property {number} roundTripMs  request sent to picture received
 * @property {number} [headerMs]  request sent to the frame message received
 */

export class FrameBudget {
    /** @param {{budgetMs?: number, maxDepth?: number}} [options] */
    constructor(options = {}) {
        this.budgetMs = options.budgetMs > 0 ? options.budgetMs : DEFAULT_BUDGET_MS;
        this.maxDepth = options.maxDepth >= 1 ? Math.floor(options.maxDepth) : MAX_DEPTH;
        /** The ladder step in force (LADDER[step] is the scale). */
        this.step = 0;
        this._samples = [];
        this._changedAt = -Infinity;
        this._depth = 1;
        this._epoch = null;       // {depth, frames, firstAt, lastAt, roundTrips}
        this._probe = null;       // {from, fps, lagMs}: the depth tried from, as measured
        this._probeAt = 0;        // no probe before this time
        this._probeHoldMs = PROBE_HOLD_MS;
    }

    /** The factor on each side of the device-pixel size for interactive frames. */
    get scale() {
        return LADDER[this.step];
    }

    /**
     * Learns from an interactive frame's answer; may change the scale.
     * @param {BudgetSample} sample
     * @param {number} [now]
     * @returns {boolean} whether the scale changed
     */
    observe(sample, now = performance.now()) {
        if (!(sample.pixels > 0) || !Number.isFinite(sample.roundTripMs) ||
            !Number.isFinite(sample.serverMs) || !(sample.bytes > 0)) {
            return false;
        }
        this._samples.push({...sample, scale: this.scale});
        if (this._samples.length > SAMPLES) {
            this._samples.shift();
        }
        if (this._samples.length < 3) {
            return false;
        }
        this._steerDepth(sample.roundTripMs, now);
        const budget = Math.max(this.budgetMs, 1.5 * this.model().rttMs);
        const current = this.predict(this.scale);
        let step = this.step;
        if (current > budget) {
            // Down at once, as far as it takes.
            while (step < LADDER.length - 1 && this.predict(LADDER[step]) > budget) {
                step += 1;
            }
        } else if (step > 0 && now - this._changedAt >= HOLD_MS &&
                   this.predict(LADDER[step - 1]) <= UP_HEADROOM * budget) {
            step -= 1;
        }
        if (step === this.step) {
            return false;
        }
        this.step = step;
        this._changedAt = now;
        // Frames of another size fill the link otherwise: measure anew.
        this._depth = this.bandwidthDelayDepth();
        this._epoch = null;
        this._probe = null;
        return true;
    }

    /**
     * The round trip predicted at `scale` (ms): the link's fixed round trip,
     * the server's time and the transfer, both in proportion to the pixels.
     * @param {number} scale
     * @returns {number}
     */
    predict(scale) {
        const model = this.model();
        if (!model) {
            return 0;
        }
        const pixels = model.devicePixels * scale * scale;
        return model.rttMs + pixels * (model.serverMsPerPixel + model.bytesPerPixel * model.msPerByte);
    }

    /**
     * What the budget has learnt, or null before three frames:
     * {rttMs, minRttMs, msPerByte, serverMsPerPixel, bytesPerPixel, devicePixels}.
     */
    model() {
        const n = this._samples.length;
        if (n < 3) {
            return null;
        }
        // The network's share, net = round trip - server time = rtt + bytes x
        // msPerByte. The rate is the frames' bytes over the time they took
        // after their frame messages, where each says so (that also counts
        // the stalls of a lossy link); otherwise it is fitted by least
        // squares over the frames (their bytes differ: keyframes, detail),
        // and a slope the frames cannot tell (all of one size) is taken as
        // half the fastest frame's network time.
        let sumB = 0;
        let sumN = 0;
        for (const s of this._samples) {
            sumB += s.bytes;
            sumN += Math.max(0, s.roundTripMs - s.serverMs);
        }
        const meanB = sumB / n;
        const meanN = sumN / n;
        const msPerByte = transferMsPerByte(this._samples) ??
            fittedMsPerByte(this._samples, meanB, meanN);
        const rttMs = Math.max(0, meanN - msPerByte * meanB);
        // The link's own round trip, without the queues frames waited in:
        // the least network time left once a frame's transfer is taken off.
        let minRttMs = Infinity;
        for (const s of this._samples) {
            minRttMs = Math.min(minRttMs,
                Math.max(0, s.roundTripMs - s.serverMs - s.bytes * msPerByte));
        }
        // Per pixel, from the latest frames (the scene may have changed).
        const recent = this._samples.slice(-4);
        let serverMsPerPixel = 0;
        let bytesPerPixel = 0;
        for (const s of recent) {
            serverMsPerPixel += s.serverMs / s.pixels / recent.length;
            bytesPerPixel += s.bytes / s.pixels / recent.length;
        }
        const last = this._samples[n - 1];
        const devicePixels = last.pixels / (last.scale * last.scale);
        return {rttMs, minRttMs, msPerByte, serverMsPerPixel, bytesPerPixel, devicePixels};
    }

    /**
     * How many renders to keep in flight (at most maxDepth): the
     * bandwidth-delay product, or more where a deeper pipeline was tried and
     * brought more frames a second.
     * @returns {number}
     */
    pipelineDepth() {
        return Math.max(this._depth, this.bandwidthDelayDepth());
    }

    /**
     * One, plus as many frames as the slower of the server and the link
     * turns out while a frame crosses the link's own round trip (its
     * bandwidth-delay product in frames), at most maxDepth.
     * @returns {number}
     */
    bandwidthDelayDepth() {
        const model = this.model();
        if (!model) {
            return 1;
        }
        const pixels = model.devicePixels * this.scale * this.scale;
        const serverMs = pixels * model.serverMsPerPixel;
        const transferMs = pixels * model.bytesPerPixel * model.msPerByte;
        const slowest = Math.max(serverMs, transferMs, 1);
        return Math.max(1, Math.min(this.maxDepth, 1 + Math.floor(model.minRttMs / slowest)));
    }

    // Measures frames/s and the input's lag at the depth in force over an
    // epoch of frames; at its end keeps or undoes a probe, or starts one a
    // step deeper.
    _steerDepth(roundTripMs, now) {
        const depth = this.pipelineDepth();
        const epoch = this._epoch;
        if (!epoch || epoch.depth !== depth || now - epoch.lastAt > EPOCH_GAP_MS) {
            // A new depth, or the user paused: frames/s from here.
            this._epoch = {depth, frames: 1, firstAt: now, lastAt: now, roundTrips: [roundTripMs]};
            return;
        }
        epoch.frames += 1;
        epoch.lastAt = now;
        epoch.roundTrips.push(roundTripMs);
        if (epoch.frames < Math.max(EPOCH_FRAMES, 2 * depth)) {
            return;
        }
        const intervalMs = Math.max(now - epoch.firstAt, 1) / (epoch.frames - 1);
        const fps = 1000 / intervalMs;
        // An input waits half an interval on average for its render, then
        // a round trip for its picture.
        const lagMs = intervalMs / 2 + median(epoch.roundTrips);
        this._epoch = null;
        const probe = this._probe;
        this._probe = null;
        if (probe) {
            if (fps < PROBE_GAIN * probe.fps || lagMs > LAG_TOLERANCE * probe.lagMs) {
                this._depth = probe.from;
                this._probeAt = now + this._probeHoldMs;
                this._probeHoldMs = Math.min(2 * this._probeHoldMs, PROBE_HOLD_MAX_MS);
                return;
            }
            this._probeHoldMs = PROBE_HOLD_MS;
        }
        if (depth < this.maxDepth && now >= this._probeAt) {
            this._probe = {from: depth, fps, lagMs};
            this._depth = depth + 1;
        }
    }
}

// The link's ms a byte fitted to the frames' network times (mean bytes
// meanB, mean network time meanN) by least squares; one size and one kind
// of frame cannot tell the slope: then the fastest frame's network time is
// split evenly between latency and transfer.
function fittedMsPerByte(samples, meanB, meanN) {
    let sxx = 0;
    let sxy = 0;
    let fastest = Infinity;
    for (const s of samples) {
        const net = Math.max(0, s.roundTripMs - s.serverMs);
        sxx += (s.bytes - meanB) ** 2;
        sxy += (s.bytes - meanB) * (net - meanN);
        fastest = Math.min(fastest, net);
    }
    const slope = sxx > 0.05 * meanB * meanB ? sxy / sxx : 0;
    return slope > 0 ? slope : 0.5 * fastest / meanB;
}

// The link's ms a byte from the pictures' transfers after their frame
// messages (0 on a link that brings both at once), or null where a frame
// does not say when its message came.
function transferMsPerByte(samples) {
    let bytes = 0;
    let ms = 0;
    for (const s of samples) {
        if (!(s.headerMs >= 0) || !(s.headerMs <= s.roundTripMs)) {
            return null;
        }
        bytes += s.bytes;
        ms += s.roundTripMs - s.headerMs;
    }
    return ms / bytes;
}

function median(values) {
    const sorted = [...values].sort((a, b) => a - b);
    const mid = sorted.length >> 1;
    return sorted.length % 2 ? sorted[mid] : (sorted[mid - 1] + sorted[mid]) / 2;
}
