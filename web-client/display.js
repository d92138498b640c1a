// display.js: the canvas the frames are drawn on. It decodes each frame's
// JPEG (createImageBitmap, else an <img>) or H.264 unit (video.js: every
// unit, in order, shown or not) and draws it at its own size, so that the
// canvas's pixels are the server's; a frame older than the one on screen,
// or one the owner no longer wants once decoded, is not drawn. The canvas
// is transparent (the element's background shows) until the first frame,
// focusable, and described for screen readers.

import {VideoFrames} from "./video.js";

const HELP = "Drag to rotate, right-drag, shift-drag or two fingers to pan, " +
    "scroll or pinch to zoom, double-tap to reset. Keys: arrows rotate, " +
    "plus and minus zoom, 0 resets the view.";

/**
 * @typedef {object} DisplayCallbacks
 * @property {(frame: object) => boolean} wanted  whether a frame is for the
 *     screen (asked again once it is decoded)
 * @property {(frame: object) => void} onDrawn    a frame is on screen
 * @property {() => void} [needKeyframe]   the H.264 decoder lost its place
 * @property {() => void} [noVideo]   H.264 came but this page cannot decode it
 */

export class FrameDisplay {
    /**
     * @param {HTMLElement} parent  the canvas and its description are appended to it
     * @param {DisplayCallbacks} callbacks
     */
    constructor(parent, callbacks) {
        this._callbacks = callbacks;
        this._destroyed = false;
        this._lastDrawnId = -1;
        this._decoding = 0;
        /** The number of frames drawn. */
        this.framesDrawn = 0;
        /** The last frame message drawn, or null. */
        this.lastFrame = null;

        /** The canvas the frames are drawn on. */
        this.canvas = document.createElement("canvas");
        this.canvas.className = "marion-canvas";
        this.canvas.tabIndex = 0;
        this.canvas.style.touchAction = "none";
        // Transparent (showing the element's background) until the first frame.
        this.canvas.style.opacity = "0";
        this.canvas.setAttribute("role", "application");
        this.canvas.setAttribute("aria-roledescription", "3D view");
        this.canvas.setAttribute("aria-label", "Rendered view");
        this._help = document.createElement("p");
        this._help.className = "marion-sr-only";
        this._help.id = `marion-help-${Math.random().toString(36).slice(2, 10)}`;
        this._help.textContent = HELP;
        this.canvas.setAttribute("aria-describedby", this._help.id);
        this._context = this.canvas.getContext("2d", {alpha: false});
        parent.append(this.canvas, this._help);
        /** The H.264 decoder, made at the first H.264 frame. */
        this.video = null;
    }

    /** Whether a frame is being decoded. */
    get decoding() {
        return this._decoding > 0;
    }

    /** Takes the next frame whatever its id (a tour's ids, or the view's own again). */
    restart() {
        this._lastDrawnId = -1;
    }

    /**
     * Decodes and draws a frame, unless it is older than the one on screen or
     * not wanted (before or after decoding).
     * @param {object} frame  the `frame` message
     * @param {ArrayBuffer} jpeg
     */
    show(frame, jpeg) {
        if (frame.codec === "h264") {
            this._showVideo(frame, jpeg);
            return;
        }
        if (!this._callbacks.wanted(frame) || frame.id <= this._lastDrawnId) {
            return;
        }
        this._decoding += 1;
        decode(jpeg).then((image) => {
            this._decoding -= 1;
            if (this._destroyed || frame.id <= this._lastDrawnId ||
                !this._callbacks.wanted(frame)) {
                release(image);
                return;
            }
            this._draw(frame, image);
        }, (error) => {
            this._decoding -= 1;
            console.warn(`marion: frame ${frame.id} could not be decoded:`, error);
        });
    }

    // Every unit is decoded, in order; only a wanted picture newer than the
    // one on screen is drawn.
    _showVideo(frame, buffer) {
        if (!this.video) {
            this.video = new VideoFrames({
                output: (message, picture) => {
                    this._decoding -= 1;
                    if (this._destroyed || message.id <= this._lastDrawnId ||
                        !this._callbacks.wanted(message)) {
                        picture.close();
                        return;
                    }
                    this._draw(message, picture);
                },
                dropped: () => {
                    this._decoding -= 1;
                },
                needKeyframe: () => {
                    if (this._callbacks.needKeyframe) {
                        this._callbacks.needKeyframe();
                    }
                },
                unsupported: () => {
                    if (this._callbacks.noVideo) {
                        this._callbacks.noVideo();
                    }
                },
            });
        }
        this._decoding += 1;
        this.video.decode(frame, buffer);
    }

    /** Draws nothing more and removes the canvas and its description. */
    destroy() {
        this._destroyed = true;
        if (this.video) {
            this.video.close();
        }
        this.canvas.remove();
        this._help.remove();
    }

    _draw(frame, image) {
        try {
            // A decoded H.264 picture is coded at even sizes: the frame is its
            // top-left width x height.
            const video = frame.codec === "h264";
            const width = video ? frame.width : image.naturalWidth || image.width || frame.width;
            const height = video ? frame.height
                : image.naturalHeight || image.height || frame.height;
            if (this.canvas.width !== width || this.canvas.height !== height) {
                this.canvas.width = width;
                this.canvas.height = height;
            }
            this._context.drawImage(image, 0, 0, width, height, 0, 0, width, height);
        } catch (error) {
            console.warn(`marion: frame ${frame.id} could not be drawn:`, error);
            return;
        } finally {
            release(image);
        }
        this._lastDrawnId = frame.id;
        if (this.framesDrawn === 0) {
            this.canvas.style.opacity = "";
        }
        this.framesDrawn += 1;
        this.lastFrame = frame;
        this._callbacks.onDrawn(frame);
    }
}

async function decode(buffer) {
    const blob = new Blob([buffer], {type: "image/jpeg"});
    if (typeof createImageBitmap === "function") {
        return createImageBitmap(blob);
    }
    const url = URL.createObjectURL(blob);
    try {
        const image = new Image();
        image.src = url;
        if (typeof image.decode === "function") {
            await image.decode();
        } else {
            await new Promise((resolve, reject) => {
                image.onload = resolve;
                image.onerror = () => reject(new Error("the JPEG does not decode"));
            });
        }
        return image;
    } finally {
        URL.revokeObjectURL(url);
    }
}

function release(image) {
    if (image && typeof image.close === "function") {
        image.close();
    }
}
