// The web client's connection (web-client/connection.js) without a browser,
// against a fake WebSocket: a reprojected frame answers its render (the next
// may go) and its exact frame, which follows under the same id, is shown
// too; but an exact frame older than one already shown is not, so the view
// never steps back while the user drags. An H.264 frame that old is still
// passed on, marked stale: its successors are predicted from it. The hello
// names the codecs the view decodes.
//
//   node --test tests/browser/connection.test.mjs

import assert from "node:assert/strict";
import {test} from "node:test";

class FakeSocket {
    static OPEN = 1;
    static last = null;
    constructor(url) {
        this.url = url;
        this.readyState = 0;
        this.sent = [];
        FakeSocket.last = this;
    }
    send(text) {
        this.sent.push(JSON.parse(text));
    }
    close() {}
    open() {
        this.readyState = FakeSocket.OPEN;
        this.onopen();
    }
    // A frame message and its JPEG (any bytes: the connection only counts them).
    frame(id, cache, codec = "jpeg") {
        this.onmessage({data: JSON.stringify({type: "frame", id, width: 4, height: 4, worker: 0,
            device: "fake", queue_ms: 0, render_ms: 1, encode_ms: 1, bytes: 3, cache, codec,
            keyframe: codec === "jpeg"})});
        this.onmessage({data: new ArrayBuffer(3)});
    }
    renders() {
        return this.sent.filter((m) => m.type === "render");
    }
}
globalThis.WebSocket = FakeSocket;

const {Connection} = await import("../../web-client/connection.js");

test("a reprojected frame lets the next render go; an older exact frame is not shown", () => {
    const shown = [];
    const connection = new Connection("ws://fake/ws", {
        frame: (frame, jpeg, timing) => shown.push([frame.id, frame.cache, timing.provisional]),
    });
    connection.connect();
    const ws = FakeSocket.last;
    ws.open();
    connection.request({width: 4, height: 4, camera: {eye: [0, -30, 12], target: [0, 0, 0]}});
    assert.equal(ws.renders().length, 1);
    // The warp answers render 1: the next view goes at once.
    ws.frame(1, "reprojected");
    connection.request({width: 4, height: 4, camera: {eye: [1, -30, 12], target: [0, 0, 0]}});
    assert.equal(ws.renders().length, 2, "the next render waits for no exact frame");
    // Render 2 is warped too; then render 1's exact frame comes (it was being
    // rendered when 2 came): older than what is shown, so not shown.
    ws.frame(2, "reprojected");
    ws.frame(1, "miss");
    // Render 2's exact frame replaces its warp.
    ws.frame(2, "miss");
    assert.deepEqual(shown, [[1, "reprojected", true], [2, "reprojected", true],
        [2, "miss", false]]);
    connection.destroy();
});

test("an H.264 frame older than one shown is passed on, stale, to be decoded", () => {
    const shown = [];
    const connection = new Connection("ws://fake/ws", {
        frame: (frame, picture, timing) => shown.push([frame.id, frame.codec, timing.stale]),
    });
    connection.setCodecs(["h264", "jpeg"]);
    connection.connect();
    const ws = FakeSocket.last;
    ws.open();
    assert.deepEqual(ws.sent[0], {type: "hello", codecs: ["h264", "jpeg"]});
    connection.request({width: 4, height: 4, camera: {eye: [0, -30, 12], target: [0, 0, 0]}});
    ws.frame(1, "reprojected"); // warps are JPEG
    connection.request({width: 4, height: 4, camera: {eye: [1, -30, 12], target: [0, 0, 0]}});
    ws.frame(2, "reprojected");
    ws.frame(1, "miss", "h264"); // older than what is shown: decoded, not shown
    ws.frame(2, "miss", "h264");
    assert.deepEqual(shown, [[1, "jpeg", false], [2, "jpeg", false], [1, "h264", true],
        [2, "h264", false]]);
    // New codecs on an open connection: a new hello (a new H.264 stream).
    connection.setCodecs(null);
    assert.deepEqual(ws.sent.at(-1), {type: "hello"});
    connection.destroy();
});

test("with a pipeline of two, a second render goes before the first is answered", () => {
    const connection = new Connection("ws://fake/ws", {});
    connection.connect();
    const ws = FakeSocket.last;
    ws.open();
    connection.setPipeline(2);
    const view = (x) => ({width: 4, height: 4, camera: {eye: [x, -30, 12], target: [0, 0, 0]}});
    connection.request(view(0));
    connection.request(view(1));
    assert.equal(ws.renders().length, 2, "two in flight");
    connection.request(view(2));
    assert.equal(ws.renders().length, 2, "the third waits");
    ws.frame(1, "miss");
    assert.equal(ws.renders().length, 3, "an answer lets it go");
    assert.equal(connection.busy, true);
    ws.frame(2, "miss");
    ws.frame(3, "miss");
    assert.equal(connection.busy, false);
    connection.setPipeline(99);
    assert.equal(connection.pipeline, 8);
    connection.destroy();
});
