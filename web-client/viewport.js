// viewport.js: the size the view's renders ask for. A ResizeObserver on the
// canvas gives its size in CSS pixels and, where the browser has it
// (devicePixelContentBoxSize), in device pixels exactly; elsewhere the CSS
// size times devicePixelRatio, whose changes (zoom, a window moved to
// another screen) are watched too, as they come with no resize there
// (Safari). A render asks for that size, at most maxPixelRatio device pixels
// per CSS pixel, scaled by the frame budget's factor while the user
// interacts (budget.js), within the server's limits (max_width, max_height,
// max_pixels), the aspect kept. The welcome's camera frames a 16:9 image; in
// a narrower view it moves back so that the cell still fits, and in a
// portrait one it turns a quarter about the view axis first, so that the
// image's long side holds the cell's (framing).

const MIN_SIZE = 16;
const DEFAULT_MAX_SIZE = 4096;    // where the welcome gives no limits
const FRAMING_ASPECT = 16 / 9;    // the welcome camera frames a 16:9 image

export class Viewport {
    /**
     * @param {HTMLCanvasElement} canvas  the element observed
     * @param {{maxPixelRatio: number, onResize: () => void}} options
     *     onResize: the size or the pixel ratio changed (exceptions are
     *     caught and reported with console.warn)
     */
    constructor(canvas, options) {
        this._maxPixelRatio = options.maxPixelRatio;
        this._onResize = options.onResize;
        this._cssSize = {width: 0, height: 0};
        this._pixelSize = null; // from devicePixelContentBoxSize where the browser has it
        this._pixelRatioWatch = null;
        this._observer = new ResizeObserver((entries) => guard(() => {
            this._observed(entries[entries.length - 1]);
        }));
        try {
            this._observer.observe(canvas, {box: "device-pixel-content-box"});
        } catch {
            this._observer.observe(canvas);
        }
        this._watchPixelRatio();
    }

    /** Width over height in CSS pixels; 16:9 while the canvas has no size. */
    get aspect() {
        const {width, height} = this._cssSize;
        return width > 0 && height > 0 ? width / height : FRAMING_ASPECT;
    }

    /**
     * How the welcome's 16:9 framing fits this aspect: how far its camera
     * moves back, and whether it turns a quarter about the view axis. What
     * fit 16:9 fits a portrait view turned, at a distance of max(16/9,
     * 1/aspect), against 16/9 / aspect unturned (2.8 times the distance on a
     * 390x608 phone, 1.8 turned).
     * @returns {{scale: number, turn: boolean}}
     */
    framing() {
        const aspect = this.aspect;
        if (aspect < 1) {
            return {scale: Math.max(FRAMING_ASPECT, 1 / aspect), turn: true};
        }
        return {scale: aspect < FRAMING_ASPECT ? FRAMING_ASPECT / aspect : 1, turn: false};
    }

    /**
     * The size a render asks for: the canvas's in device pixels times
     * `scale`, within the server's limits (both sides shrunk alike), at
     * least 16 each way; scaled sizes are even (H.264 codes 2x2 blocks).
     * @param {{max_width?: number, max_height?: number, max_pixels?: number}} [limits]
     *     the welcome's
     * @param {number} [scale=1]  the frame budget's factor on each side
     * @returns {{width: number, height: number}|null} null while the canvas has no size (hidden)
     */
    requestSize(limits = {}, scale = 1) {
        let width;
        let height;
        const dpr = window.devicePixelRatio || 1;
        const cap = this._maxPixelRatio;
        // devicePixelContentBoxSize is exact where it agrees with the CSS
        // size times the ratio (to the pixel snapping); where it does not
        // (Chromium's device emulation reports CSS pixels there) the product
        // is the better measure.
        const exact = this._pixelSize &&
            Math.abs(this._pixelSize.width - this._cssSize.width * dpr) <= 1.5 &&
            Math.abs(this._pixelSize.height - this._cssSize.height * dpr) <= 1.5;
        if (exact && dpr <= cap) {
            ({width, height} = this._pixelSize);
        } else {
            const ratio = Math.min(dpr, cap);
            width = Math.round(this._cssSize.width * ratio);
            height = Math.round(this._cssSize.height * ratio);
        }
        if (!(width > 0 && height > 0)) {
            return null;
        }
        const maxWidth = Number.isFinite(limits.max_width) ? limits.max_width : DEFAULT_MAX_SIZE;
        const maxHeight = Number.isFinite(limits.max_height) ? limits.max_height : DEFAULT_MAX_SIZE;
        const maxPixels = Number.isFinite(limits.max_pixels) ? limits.max_pixels : Infinity;
        // Shrink both sides alike so that the aspect stays.
        const s = Math.min(1, maxWidth / width, maxHeight / height,
            Math.sqrt(maxPixels / (width * height))) * (scale > 0 ? Math.min(scale, 1) : 1);
        const round = s < 1 ? (v) => 2 * Math.floor(v / 2) : Math.round;
        width = Math.min(maxWidth, Math.max(MIN_SIZE, round(width * s)));
        height = Math.min(maxHeight, Math.max(MIN_SIZE, round(height * s)));
        return {width, height};
    }

    /** Stops observing. */
    destroy() {
        this._observer.disconnect();
        this._unwatchPixelRatio();
    }

    _observed(entry) {
        if (!entry) {
            return;
        }
        const box = entry.contentBoxSize && entry.contentBoxSize[0];
        this._cssSize = box
            ? {width: box.inlineSize, height: box.blockSize}
            : {width: entry.contentRect.width, height: entry.contentRect.height};
        const device = entry.devicePixelContentBoxSize && entry.devicePixelContentBoxSize[0];
        this._pixelSize = device ? {width: device.inlineSize, height: device.blockSize} : null;
        this._onResize();
    }

    _watchPixelRatio() {
        this._unwatchPixelRatio();
        if (typeof window.matchMedia !== "function") {
            return;
        }
        const query = window.matchMedia(`(resolution: ${window.devicePixelRatio || 1}dppx)`);
        const listener = () => guard(() => {
            this._watchPixelRatio();
            if (!this._pixelSize) {
                this._onResize();
            }
        });
        query.addEventListener("change", listener, {once: true});
        this._pixelRatioWatch = {query, listener};
    }

    _unwatchPixelRatio() {
        if (this._pixelRatioWatch) {
            this._pixelRatioWatch.query.removeEventListener("change",
                this._pixelRatioWatch.listener);
            this._pixelRatioWatch = null;
        }
    }
}

function guard(fn) {
    try {
        fn();
    } catch (error) {
        console.warn("marion:", error);
    }
}
