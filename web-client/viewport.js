// viewport.js: the size the view's renders ask for. A ResizeObserver on the
// canvas gives its size in CSS pixels and, where the browser has it
// (devicePixelContentBoxSize), in device pixels exactly; elsewhere the CSS
// size times devicePixelRatio, whose changes (zoom, a window moved to
// another screen) are watched too, as they come with no resize there
// (Safari). A render asks for that size, at most maxPixelRatio device pixels
// per CSS pixel and within the server's limits, the aspect kept. The
// welcome's camera frames a 16:9 image; in a narrower view it moves back so
// that the cell still fits (framingScale).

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

    /** How far the welcome's camera moves back so that its 16:9 framing fits this aspect. */
    framingScale() {
        const aspect = this.aspect;
        return aspect < FRAMING_ASPECT ? FRAMING_ASPECT / aspect : 1;
    }

    /**
     * The size a render asks for: the canvas's in device pixels, within the
     * server's limits (both sides shrunk alike), at least 16 each way.
     * @param {{max_width?: number, max_height?: number}} [limits]  the welcome's
     * @returns {{width: number, height: number}|null} null while the canvas has no size (hidden)
     */
    requestSize(limits = {}) {
        let width;
        let height;
        const dpr = window.devicePixelRatio || 1;
        const cap = this._maxPixelRatio;
        if (this._pixelSize && dpr <= cap) {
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
        // Shrink both sides alike so that the aspect stays.
        const s = Math.min(1, maxWidth / width, maxHeight / height);
        width = Math.min(maxWidth, Math.max(MIN_SIZE, Math.round(width * s)));
        height = Math.min(maxHeight, Math.max(MIN_SIZE, Math.round(height * s)));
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
