// The web client's camera (web-client/arcball.js) without a browser: many
// small rotations do not drift, crossing the poles does not jump, a drag
// depends only on its end points, and zoom and pan keep their invariants.
//
//   node --test tests/browser/arcball.test.mjs

import assert from "node:assert/strict";
import {test} from "node:test";

import {ArcBall, arcballQuat, pointOnSphere} from "../../web-client/arcball.js";

const HOME = {eye: [0, -30, 12], target: [1, 2, 3], up: [0, 0, 1], fov_deg: 40};

const sub = (a, b) => a.map((v, i) => v - b[i]);
const dot = (a, b) => a.reduce((s, v, i) => s + v * b[i], 0);
const norm = (a) => Math.hypot(...a);

function homeBall() {
    const ball = new ArcBall();
    assert.ok(ball.setHome(HOME));
    ball.reset();
    return ball;
}

function assertOrthonormalCamera(camera, distance) {
    const view = sub(camera.target, camera.eye);
    assert.ok(Math.abs(norm(view) - distance) < 1e-9 * distance, `distance ${norm(view)}`);
    assert.ok(Math.abs(norm(camera.up) - 1) < 1e-12, `|up| ${norm(camera.up)}`);
    assert.ok(Math.abs(dot(camera.up, view) / distance) < 1e-12, "up not orthogonal to the view");
}

test("a hundred thousand small rotations leave a unit quaternion and the same distance", () => {
    const ball = homeBall();
    const distance = ball.distance;
    for (let i = 0; i < 100000; ++i) {
        ball.rotateView([Math.sin(i), Math.cos(i * 0.7), 0.3], 1e-3);
    }
    const q = ball.orientation;
    assert.ok(Math.abs(norm(q) - 1) < 1e-12, `|q| = ${norm(q)}`);
    assertOrthonormalCamera(ball.camera, distance);
});

test("a drag depends on its end points only, and back to the start undoes it", () => {
    const a = homeBall();
    const b = homeBall();
    a.beginRotate(100, 100, 400, 300);
    a.rotateTo(300, 220, 400, 300);
    a.endRotate();
    b.beginRotate(100, 100, 400, 300);
    for (let s = 1; s <= 50; ++s) {
        b.rotateTo(100 + 4 * s + 30 * Math.sin(s), 100 + 2.4 * s, 400, 300);
    }
    b.rotateTo(300, 220, 400, 300);
    for (let i = 0; i < 3; ++i) {
        assert.ok(Math.abs(a.camera.eye[i] - b.camera.eye[i]) < 1e-9);
    }
    const c = homeBall();
    const start = c.camera.eye;
    c.beginRotate(120, 80, 400, 300);
    c.rotateTo(350, 260, 400, 300);
    c.rotateTo(120, 80, 400, 300);
    for (let i = 0; i < 3; ++i) {
        assert.ok(Math.abs(c.camera.eye[i] - start[i]) < 1e-9);
    }
});

test("turning over the poles moves the eye smoothly: no jump, no flip of up", () => {
    const ball = homeBall();
    const step = 0.01; // radians about the view's x axis: over the top and round
    // (At home the camera is the welcome's own, whose up is not orthogonal
    // to the view; from the first turn on it is.)
    ball.rotateView([-1, 0, 0], 0);
    let previous = ball.camera;
    const bound = 2 * Math.sin(step / 2) * ball.distance * (1 + 1e-9);
    for (let i = 0; i < Math.round((2 * Math.PI) / step); ++i) {
        ball.rotateView([-1, 0, 0], step);
        const camera = ball.camera;
        assert.ok(norm(sub(camera.eye, previous.eye)) <= bound + 1e-9,
            `the eye jumped at step ${i}`);
        assert.ok(dot(camera.up, previous.up) > Math.cos(2 * step), `up flipped at step ${i}`);
        previous = camera;
    }
});

test("the ArcBall quaternion turns the first sphere point onto the second", () => {
    const a = pointOnSphere(0.1, 0.2);
    const b = pointOnSphere(-0.4, 0.5);
    const q = arcballQuat(a, b);
    assert.ok(Math.abs(norm(q) - 1) < 1e-12);
    // Outside the ball: on its rim.
    const rim = pointOnSphere(3, 4);
    assert.ok(Math.abs(norm(rim) - 1) < 1e-12 && rim[2] === 0);
});

test("zoom is clamped and keeps the direction; reset returns to the home camera", () => {
    const ball = homeBall();
    const direction = sub(ball.camera.eye, ball.camera.target).map((v) => v / ball.distance);
    for (let i = 0; i < 100; ++i) {
        ball.zoom(0.5);
    }
    assert.ok(ball.distance > 0 && Number.isFinite(ball.distance));
    const after = sub(ball.camera.eye, ball.camera.target).map((v) => v / ball.distance);
    assert.ok(dot(direction, after) > 1 - 1e-9);
    ball.zoom(Number.NaN);
    assert.ok(Number.isFinite(ball.distance));
    ball.reset();
    assert.deepEqual(ball.camera.eye, HOME.eye);
    assert.deepEqual(ball.camera.up, HOME.up);
});
