// arcball.js: the camera. An orbit camera around a target whose orientation
// is one unit quaternion, turned by Shoemake's ArcBall (K. Shoemake, "ARCBALL:
// a user interface for specifying three-dimensional orientation using a
// mouse", Graphics Interface 1992): both pointer positions are mapped onto a
// unit sphere over the view and the rotation is the quaternion from one point
// to the other. There are no Euler angles, so nothing jumps at the poles, and
// the quaternion is renormalised after every composition, so it cannot drift.
// No DOM here: the gestures live in input.js.

/** @typedef {[number, number, number]} Vec3 */
/** @typedef {[number, number, number, number]} Quat  x, y, z, w */
/**
 * A camera as the protocol's `render` carries it (µm, degrees).
 * @typedef {{eye: Vec3, target: Vec3, up: Vec3, fov_deg: number}} Camera
 */

const EPSILON = 1e-9;

const sub = (a, b) => [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
const add = (a, b) => [a[0] + b[0], a[1] + b[1], a[2] + b[2]];
const scale = (a, s) => [a[0] * s, a[1] * s, a[2] * s];
const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
const cross = (a, b) => [
    a[1] * b[2] - a[2] * b[1],
    a[2] * b[0] - a[0] * b[2],
    a[0] * b[1] - a[1] * b[0],
];
const length = (a) => Math.hypot(a[0], a[1], a[2]);

function normalize(a) {
    const l = length(a);
    return l > EPSILON ? scale(a, 1 / l) : [0, 0, 0];
}

/** Quaternion product a·b (apply b, then a). */
export function quatMultiply(a, b) {
    const [ax, ay, az, aw] = a;
    const [bx, by, bz, bw] = b;
    return [
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ];
}

/** The conjugate (the inverse of a unit quaternion). */
export function quatConjugate(q) {
    return [-q[0], -q[1], -q[2], q[3]];
}

/** The quaternion scaled to unit length; the identity for a degenerate one. */
export function quatNormalize(q) {
    const l = Math.hypot(q[0], q[1], q[2], q[3]);
    if (!(l > EPSILON) || !Number.isFinite(l)) {
        return [0, 0, 0, 1];
    }
    return [q[0] / l, q[1] / l, q[2] / l, q[3] / l];
}

/** The unit quaternion turning by `angle` radians about `axis`. */
export function quatFromAxisAngle(axis, angle) {
    const n = normalize(axis);
    const s = Math.sin(angle / 2);
    return quatNormalize([n[0] * s, n[1] * s, n[2] * s, Math.cos(angle / 2)]);
}

/** The vector v turned by the unit quaternion q. */
export function quatRotate(q, v) {
    const u = [q[0], q[1], q[2]];
    const w = q[3];
    // v + 2w (u × v) + 2 u × (u × v)
    const t = scale(cross(u, v), 2);
    return add(add(v, scale(t, w)), cross(u, t));
}

/** The unit quaternion of the rotation whose matrix has the columns x, y, z. */
function quatFromBasis(x, y, z) {
    const [m00, m10, m20] = x;
    const [m01, m11, m21] = y;
    const [m02, m12, m22] = z;
    const trace = m00 + m11 + m22;
    let q;
    if (trace > 0) {
        const s = Math.sqrt(trace + 1) * 2;
        q = [(m21 - m12) / s, (m02 - m20) / s, (m10 - m01) / s, 0.25 * s];
    } else if (m00 > m11 && m00 > m22) {
        const s = Math.sqrt(1 + m00 - m11 - m22) * 2;
        q = [0.25 * s, (m01 + m10) / s, (m02 + m20) / s, (m21 - m12) / s];
    } else if (m11 > m22) {
        const s = Math.sqrt(1 + m11 - m00 - m22) * 2;
        q = [(m01 + m10) / s, 0.25 * s, (m12 + m21) / s, (m02 - m20) / s];
    } else {
        const s = Math.sqrt(1 + m22 - m00 - m11) * 2;
        q = [(m02 + m20) / s, (m12 + m21) / s, 0.25 * s, (m10 - m01) / s];
    }
    return quatNormalize(q);
}

/**
 * Shoemake's mapping of a point of the view to the unit sphere: x and y in
 * units of the ball's radius from its centre (y up), z towards the viewer;
 * points outside the ball go to its rim.
 * @returns {Vec3}
 */
export function pointOnSphere(x, y) {
    const r2 = x * x + y * y;
    if (r2 > 1) {
        const r = Math.sqrt(r2);
        return [x / r, y / r, 0];
    }
    return [x, y, Math.sqrt(1 - r2)];
}

/**
 * The ArcBall rotation taking sphere point a to sphere point b: the
 * quaternion [a × b, a · b], which turns about a × b by twice the angle
 * between them (Shoemake), so a drag across the ball turns a full half turn.
 */
export function arcballQuat(a, b) {
    const c = cross(a, b);
    return quatNormalize([c[0], c[1], c[2], dot(a, b)]);
}

function isVec3(v) {
    return Array.isArray(v) && v.length === 3 && v.every(Number.isFinite);
}

/**
 * An orbit camera: a target, a distance and the orientation of the camera's
 * frame (x right, y up, z towards the viewer: the camera looks down −z).
 */
export class ArcBall {
    constructor() {
        /** @type {Vec3} */ this._target = [0, 0, 0];
        this._distance = 1;
        /** @type {Quat} */ this._orientation = [0, 0, 0, 1];
        this._fov = 40;
        /** @type {Camera | null} */ this._home = null;
        this._homeDistance = 1;
        this._homeUpUsable = false;
        this._drag = null;
        // While the camera sits where reset() put it, `camera` returns the
        // home camera itself (its own up vector, no rounding).
        this._atHome = false;
        this._homeScale = 1;
        this._homeUp = null; // the home camera's up as reset() turned it
        /** Increases at every change, for callers that compare. */
        this.version = 0;
    }

    /**
     * Sets the camera that reset() returns to (the welcome's framing camera).
     * @param {Camera} camera
     */
    setHome(camera) {
        const home = ArcBall.sanitize(camera);
        if (!home) {
            return false;
        }
        this._home = home;
        this._homeDistance = length(sub(home.eye, home.target));
        const view = scale(sub(home.target, home.eye), 1 / this._homeDistance);
        this._homeUpUsable = length(cross(normalize(home.up), view)) > 1e-6;
        return true;
    }

    /** @returns {Camera | null} the home camera, or null before setHome(). */
    get home() {
        return this._home ? ArcBall.copy(this._home) : null;
    }

    /**
     * Back to the home camera. `distanceScale` moves the eye away from the
     * target along the home view direction (to fit a narrower frame);
     * `turn` turns it a quarter about the view direction (the image's old
     * horizontal is its vertical: a portrait frame's long side).
     * @param {number} [distanceScale=1]
     * @param {boolean} [turn=false]
     */
    reset(distanceScale = 1, turn = false) {
        if (!this._home) {
            return;
        }
        this._homeUp = this._home.up.slice();
        if (turn) {
            const back = normalize(sub(this._home.eye, this._home.target));
            const turned = cross(this._home.up, back); // the home image's right
            if (length(turned) > 1e-6) {
                this._homeUp = normalize(turned);
            }
        }
        this.setCamera({...this._home, up: this._homeUp});
        const wanted = Number.isFinite(distanceScale) && distanceScale > 0 ? distanceScale : 1;
        this._distance = this._clampDistance(this._distance * wanted);
        this._homeScale = this._distance / this._homeDistance;
        this._changed();
        this._atHome = true;
    }

    /** True while the camera is where reset() put it. */
    get atHome() {
        return this._atHome;
    }

    /**
     * Takes over a camera: target, distance and orientation from eye, target
     * and up (up is made orthogonal to the view direction).
     * @param {Camera} camera
     * @returns {boolean} false when the camera is unusable (eye on target)
     */
    setCamera(camera) {
        const c = ArcBall.sanitize(camera);
        if (!c) {
            return false;
        }
        const toEye = sub(c.eye, c.target);
        const distance = length(toEye);
        const back = scale(toEye, 1 / distance); // camera +z
        let up = sub(c.up, scale(back, dot(c.up, back)));
        if (length(up) < 1e-6) {
            // up parallel to the view direction: any perpendicular will do
            up = Math.abs(back[2]) < 0.9 ? [0, 0, 1] : [0, 1, 0];
            up = sub(up, scale(back, dot(up, back)));
        }
        up = normalize(up);
        const right = normalize(cross(up, back));
        up = cross(back, right);
        this._target = c.target.slice();
        this._distance = distance;
        this._orientation = quatFromBasis(right, up, back);
        this._fov = c.fov_deg;
        this._drag = null;
        this._changed();
        return true;
    }

    /** @returns {Camera} the camera as the protocol sends it. */
    get camera() {
        if (this._atHome && this._home && this._homeUpUsable) {
            const h = this._home;
            const eye = add(h.target, scale(sub(h.eye, h.target), this._homeScale));
            return {eye: this._homeScale === 1 ? h.eye.slice() : eye, target: h.target.slice(),
                up: (this._homeUp || h.up).slice(), fov_deg: h.fov_deg};
        }
        const q = this._orientation;
        const eye = add(this._target, quatRotate(q, [0, 0, this._distance]));
        const up = normalize(quatRotate(q, [0, 1, 0]));
        return {eye, target: this._target.slice(), up, fov_deg: this._fov};
    }

    /** The current orientation quaternion (camera frame to world), a copy. */
    get orientation() {
        return this._orientation.slice();
    }

    /** Distance from the eye to the target (µm). */
    get distance() {
        return this._distance;
    }

    /**
     * Starts an ArcBall rotation at view point (x, y), in CSS pixels from the
     * top left of a view of width × height.
     */
    beginRotate(x, y, width, height) {
        this._drag = {
            start: this._toSphere(x, y, width, height),
            orientation: this._orientation.slice(),
        };
    }

    /**
     * Continues the rotation begun by beginRotate() to (x, y). The result
     * depends only on the start and the current point, never on the path.
     */
    rotateTo(x, y, width, height) {
        if (!this._drag) {
            this.beginRotate(x, y, width, height);
            return;
        }
        const to = this._toSphere(x, y, width, height);
        const spin = arcballQuat(this._drag.start, to);
        // The scene turns by `spin` in view space, so the camera turns the
        // other way in its own frame.
        this._orientation = quatNormalize(
            quatMultiply(this._drag.orientation, quatConjugate(spin)));
        this._changed();
    }

    /** Ends a rotation. */
    endRotate() {
        this._drag = null;
    }

    /**
     * Turns the scene by `angle` radians about an axis of the view (x right,
     * y up, z towards the viewer): [0, 1, 0] with a positive angle turns it
     * as a drag to the right does, [-1, 0, 0] as a drag upwards does.
     * @param {Vec3} viewAxis
     * @param {number} angle
     */
    rotateView(viewAxis, angle) {
        const spin = quatFromAxisAngle(viewAxis, angle);
        this._orientation = quatNormalize(quatMultiply(this._orientation, quatConjugate(spin)));
        this._drag = null;
        this._changed();
    }

    /**
     * Moves the eye towards (factor < 1) or away from (factor > 1) the
     * target, clamped to 1/50 .. 20 times the home distance.
     */
    zoom(factor) {
        if (!Number.isFinite(factor) || factor <= 0) {
            return;
        }
        const distance = this._clampDistance(this._distance * factor);
        if (distance !== this._distance) {
            this._distance = distance;
            this._changed();
        }
    }

    /**
     * Moves target and eye in the view plane so that the scene follows a
     * pointer that moved by (dx, dy) CSS pixels in a view `height` pixels high.
     */
    pan(dx, dy, height) {
        if (!(height > 0) || !Number.isFinite(dx) || !Number.isFinite(dy)) {
            return;
        }
        const worldPerPixel =
            (2 * this._distance * Math.tan((this._fov * Math.PI) / 360)) / height;
        const right = quatRotate(this._orientation, [1, 0, 0]);
        const up = quatRotate(this._orientation, [0, 1, 0]);
        let target = add(this._target,
            add(scale(right, -dx * worldPerPixel), scale(up, dy * worldPerPixel)));
        // Keep the target within reach of the scene.
        if (this._home) {
            const limit = 20 * this._homeDistance;
            const offset = sub(target, this._home.target);
            const l = length(offset);
            if (l > limit) {
                target = add(this._home.target, scale(offset, limit / l));
            }
        }
        this._target = target;
        this._changed();
    }

    _clampDistance(distance) {
        const base = this._homeDistance > EPSILON ? this._homeDistance : this._distance;
        const min = Math.max(base / 50, 1e-4);
        const max = Math.max(base * 20, min);
        return Math.min(max, Math.max(min, distance));
    }

    _toSphere(x, y, width, height) {
        const radius = Math.max(1, Math.min(width, height) / 2);
        return pointOnSphere((x - width / 2) / radius, (height / 2 - y) / radius);
    }

    _changed() {
        this.version += 1;
        this._atHome = false;
    }

    /**
     * A validated copy of a camera, or null: eye and target must be finite
     * vectors apart, up defaults to +z, fov_deg to 40 (clamped to (1, 179)).
     * @returns {Camera | null}
     */
    static sanitize(camera) {
        if (!camera || !isVec3(camera.eye) || !isVec3(camera.target)) {
            return null;
        }
        if (length(sub(camera.eye, camera.target)) <= EPSILON) {
            return null;
        }
        const up = isVec3(camera.up) && length(camera.up) > EPSILON ? camera.up : [0, 0, 1];
        let fov = Number.isFinite(camera.fov_deg) ? camera.fov_deg : 40;
        fov = Math.min(178, Math.max(2, fov));
        return {eye: camera.eye.slice(), target: camera.target.slice(), up: up.slice(),
            fov_deg: fov};
    }

    /** A deep copy of a camera. */
    static copy(camera) {
        return {eye: camera.eye.slice(), target: camera.target.slice(), up: camera.up.slice(),
            fov_deg: camera.fov_deg};
    }
}
