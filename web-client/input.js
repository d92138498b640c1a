// input.js: the gestures. Turns Pointer Events, the wheel and the keyboard on
// the view's canvas into ArcBall operations: one pointer (mouse, pen or a
// finger) rotates, the right button, the middle button or shift pans, the
// wheel and a two-finger pinch zoom while two fingers also pan, a double tap
// or double click resets; arrow keys rotate, + and - zoom, 0 resets. It tells
// its owner after each change whether the user is still in the middle of a
// gesture, so that the owner can pick the render quality, and before a
// gesture begins, so that the owner can take the camera over first (from a
// story). Disabled (a tour's viewer), it leaves the camera alone.

const TAP_MAX_MS = 300;          // a press this short and still is a tap
const TAP_SLOP_PX = 10;
const DOUBLE_TAP_MS = 350;       // two taps this close in time and place
const DOUBLE_TAP_SLOP_PX = 30;
const KEY_ANGLE = (5 * Math.PI) / 180;
const KEY_ZOOM = 1.15;
const CAMERA_KEYS = new Set(["ArrowLeft", "ArrowRight", "ArrowUp", "ArrowDown",
    "+", "=", "-", "_", "0"]);

/**
 * @typedef {object} InputCallbacks
 * @property {() => void} onChange   the camera changed (during a gesture)
 * @property {() => void} onReset    the user asked for the home view
 * @property {() => void} [onActivity] any input, even one that changed nothing
 * @property {() => void} [onBegin]  a gesture, wheel turn or camera key is about to
 *     move the camera (called before the camera is read)
 */

export class CameraInput {
    /**
     * @param {HTMLCanvasElement} canvas
     * @param {import("./arcball.js").ArcBall} arcball
     * @param {InputCallbacks} callbacks
     */
    constructor(canvas, arcball, callbacks) {
        this._canvas = canvas;
        this._arcball = arcball;
        this._callbacks = callbacks;
        /** @type {Map<number, {x: number, y: number, downX: number, downY: number, downAt: number, type: string}>} */
        this._pointers = new Map();
        this._mode = null; // "rotate" | "pan" | "pinch" | null
        this._pinch = null;
        this._lastTap = null;
        this._hadMulti = false; // this gesture had two fingers: its end is no tap
        this._listeners = [];
        this._enabled = true;

        const on = (type, handler, options) => {
            const guarded = (event) => {
                try {
                    handler.call(this, event);
                } catch (error) {
                    console.warn("marion: input handler failed:", error);
                }
            };
            canvas.addEventListener(type, guarded, options);
            this._listeners.push([type, guarded, options]);
        };
        on("pointerdown", this._onPointerDown);
        on("pointermove", this._onPointerMove);
        on("pointerup", this._onPointerUp);
        on("pointercancel", this._onPointerCancel);
        on("lostpointercapture", this._onPointerCancel);
        on("wheel", this._onWheel, {passive: false});
        on("keydown", this._onKeyDown);
        on("contextmenu", (event) => event.preventDefault());
        // No autoscroll from the middle button, which pans.
        on("mousedown", (event) => {
            if (event.button === 1) {
                event.preventDefault();
            }
        });
        // Safari's own pinch-zoom gestures on the canvas.
        on("gesturestart", (event) => event.preventDefault());
    }

    /** Whether gestures move the camera; false drops a gesture under way. */
    get enabled() {
        return this._enabled;
    }

    set enabled(value) {
        this._enabled = Boolean(value);
        if (!this._enabled) {
            for (const id of this._pointers.keys()) {
                try {
                    this._canvas.releasePointerCapture(id);
                } catch {
                    // the pointer is gone already
                }
            }
            this._pointers.clear();
            this._mode = null;
            this._pinch = null;
            this._lastTap = null;
            this._hadMulti = false;
            this._arcball.endRotate();
        }
    }

    /** True while a pointer is down on the canvas. */
    get active() {
        return this._pointers.size > 0;
    }

    /** Removes every listener. */
    destroy() {
        for (const [type, handler, options] of this._listeners) {
            this._canvas.removeEventListener(type, handler, options);
        }
        this._listeners = [];
        this._pointers.clear();
    }

    _local(event) {
        const rect = this._canvas.getBoundingClientRect();
        return {x: event.clientX - rect.left, y: event.clientY - rect.top,
            width: rect.width, height: rect.height};
    }

    _activity() {
        if (this._callbacks.onActivity) {
            this._callbacks.onActivity();
        }
    }

    _begin() {
        if (this._callbacks.onBegin) {
            this._callbacks.onBegin();
        }
    }

    _onPointerDown(event) {
        if (!this._enabled) {
            return;
        }
        if (this._pointers.size >= 2) {
            return; // a third finger changes nothing
        }
        event.preventDefault();
        if (this._pointers.size === 0) {
            this._begin();
        }
        if (document.activeElement !== this._canvas) {
            // Keys work after a click; no focus ring for a pointer, though.
            this._canvas.focus({preventScroll: true, focusVisible: false});
        }
        try {
            this._canvas.setPointerCapture(event.pointerId);
        } catch {
            // an already released pointer: harmless
        }
        const p = this._local(event);
        this._pointers.set(event.pointerId, {x: p.x, y: p.y, downX: p.x, downY: p.y,
            downAt: event.timeStamp, type: event.pointerType});
        if (this._pointers.size >= 2) {
            this._hadMulti = true;
        }
        this._activity();
        this._startGesture(event);
    }

    // Chooses the gesture for the pointers now down, starting from where
    // they are, so that adding or lifting a finger never jumps.
    _startGesture(event) {
        this._arcball.endRotate();
        this._pinch = null;
        const points = [...this._pointers.values()];
        if (points.length >= 2) {
            this._mode = "pinch";
            this._pinch = this._pinchState(points[0], points[1]);
            return;
        }
        if (points.length === 1) {
            const panning = event && (event.button === 2 || event.button === 1 || event.shiftKey);
            this._mode = panning ? "pan" : "rotate";
            if (this._mode === "rotate") {
                const rect = this._canvas.getBoundingClientRect();
                this._arcball.beginRotate(points[0].x, points[0].y, rect.width, rect.height);
            }
            return;
        }
        this._mode = null;
    }

    _pinchState(a, b) {
        return {distance: Math.max(1, Math.hypot(a.x - b.x, a.y - b.y)),
            midX: (a.x + b.x) / 2, midY: (a.y + b.y) / 2};
    }

    _onPointerMove(event) {
        const pointer = this._pointers.get(event.pointerId);
        if (!pointer) {
            return;
        }
        event.preventDefault();
        const p = this._local(event);
        const dx = p.x - pointer.x;
        const dy = p.y - pointer.y;
        pointer.x = p.x;
        pointer.y = p.y;
        if (dx === 0 && dy === 0) {
            return;
        }
        if (this._mode === "rotate") {
            this._arcball.rotateTo(p.x, p.y, p.width, p.height);
        } else if (this._mode === "pan") {
            this._arcball.pan(dx, dy, p.height);
        } else if (this._mode === "pinch") {
            const [a, b] = [...this._pointers.values()];
            const now = this._pinchState(a, b);
            this._arcball.zoom(this._pinch.distance / now.distance);
            this._arcball.pan(now.midX - this._pinch.midX, now.midY - this._pinch.midY, p.height);
            this._pinch = now;
        } else {
            return;
        }
        this._callbacks.onChange();
    }

    _onPointerUp(event) {
        const pointer = this._pointers.get(event.pointerId);
        if (!pointer) {
            return;
        }
        const single = this._pointers.size === 1 && !this._hadMulti;
        this._release(event);
        if (this._pointers.size === 0) {
            this._hadMulti = false;
        }
        if (single && this._isTap(pointer, event)) {
            const tap = {x: pointer.x, y: pointer.y, at: event.timeStamp};
            const last = this._lastTap;
            if (last && tap.at - last.at <= DOUBLE_TAP_MS &&
                Math.hypot(tap.x - last.x, tap.y - last.y) <= DOUBLE_TAP_SLOP_PX) {
                this._lastTap = null;
                this._callbacks.onReset();
                return;
            }
            this._lastTap = tap;
        } else {
            this._lastTap = null;
        }
    }

    _onPointerCancel(event) {
        if (this._pointers.has(event.pointerId)) {
            this._release(event);
            this._lastTap = null;
            if (this._pointers.size === 0) {
                this._hadMulti = false;
            }
        }
    }

    _release(event) {
        this._pointers.delete(event.pointerId);
        try {
            if (this._canvas.hasPointerCapture(event.pointerId)) {
                this._canvas.releasePointerCapture(event.pointerId);
            }
        } catch {
            // the pointer is gone already
        }
        // Two fingers down to one: go on rotating from where that one is.
        this._startGesture(null);
        this._activity();
    }

    _isTap(pointer, event) {
        return event.timeStamp - pointer.downAt <= TAP_MAX_MS &&
            Math.hypot(pointer.x - pointer.downX, pointer.y - pointer.downY) <= TAP_SLOP_PX;
    }

    _onWheel(event) {
        event.preventDefault();
        if (!this._enabled) {
            return;
        }
        let delta = event.deltaY;
        if (event.deltaMode === 1) {
            delta *= 16; // lines
        } else if (event.deltaMode === 2) {
            delta *= this._canvas.clientHeight || 600; // pages
        }
        if (!Number.isFinite(delta) || delta === 0) {
            return;
        }
        // A trackpad pinch arrives as a wheel event with ctrlKey and small
        // deltas; a mouse notch is about 100.
        const rate = event.ctrlKey ? 0.01 : 0.0015;
        const clamped = Math.max(-500, Math.min(500, delta));
        this._begin();
        this._arcball.zoom(Math.exp(clamped * rate));
        this._activity();
        this._callbacks.onChange();
    }

    _onKeyDown(event) {
        if (!this._enabled || event.altKey || event.ctrlKey || event.metaKey) {
            return;
        }
        if (CAMERA_KEYS.has(event.key)) {
            this._begin();
        }
        const angle = event.shiftKey ? KEY_ANGLE * 3 : KEY_ANGLE;
        switch (event.key) {
        case "ArrowLeft":
            this._arcball.rotateView([0, 1, 0], -angle);
            break;
        case "ArrowRight":
            this._arcball.rotateView([0, 1, 0], angle);
            break;
        case "ArrowUp":
            this._arcball.rotateView([-1, 0, 0], angle);
            break;
        case "ArrowDown":
            this._arcball.rotateView([-1, 0, 0], -angle);
            break;
        case "+":
        case "=":
            this._arcball.zoom(1 / KEY_ZOOM);
            break;
        case "-":
        case "_":
            this._arcball.zoom(KEY_ZOOM);
            break;
        case "0":
            event.preventDefault();
            this._activity();
            this._callbacks.onReset();
            return;
        default:
            return;
        }
        event.preventDefault();
        this._activity();
        this._callbacks.onChange();
    }
}
