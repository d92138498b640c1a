// The frame budget (web-client/budget.js) and input-to-picture latency
// (web-client/latency.js) in node alone: frames as sharp as the budget
// allows, down at once, up one step at a time after a hold, a long link
// judged by what pixels add; every input timed by the first frame that
// reflects it.
//
//   node --test tests/browser/budget.test.mjs

import assert from "node:assert/strict";
import {test} from "node:test";

import {FrameBudget, LADDER} from "../../web-client/budget.js";
import {InputLatency} from "../../web-client/latency.js";

const DEVICE = 1170 * 1824; // an iPhone 13's device pixels

// A frame at the budget's scale on a server taking `serverPerMp` ms per
// megapixel, over a link of `rtt` ms and `mbit` Mbit/s, `bytesPerPixel` of
// picture: what the view would measure.
function frame(budget, {serverPerMp, rtt, mbit, bytesPerPixel = 0.05}) {
    const pixels = Math.round(DEVICE * budget.scale * budget.scale);
    const serverMs = serverPerMp * pixels / 1e6;
    const bytes = Math.round(pixels * bytesPerPixel);
    return {pixels, serverMs, bytes, roundTripMs: rtt + serverMs + bytes * 8 / (mbit * 1000)};
}

test("a fast server on a fast link keeps device pixels", () => {
    const budget = new FrameBudget();
    for (let i = 0; i < 20; ++i) {
        budget.observe(frame(budget, {serverPerMp: 5, rtt: 2, mbit: 500}), i * 100);
    }
    assert.equal(budget.scale, 1);
});

test("a slow server scales down at once to what fits, and back up a step at a time", () => {
    const budget = new FrameBudget({budgetMs: 50});
    let t = 0;
    for (let i = 0; i < 6; ++i) {
        budget.observe(frame(budget, {serverPerMp: 60, rtt: 2, mbit: 500}), t += 30);
    }
    assert.ok(budget.scale < 1, `scale ${budget.scale}`);
    assert.ok(budget.predict(budget.scale) <= 50, `${budget.predict(budget.scale)} ms`);
    // The server gets faster: up one step at a time, never within a second
    // of the last change (each change of size costs an H.264 stream an IDR).
    const changes = [];
    for (let i = 0; i < 200 && budget.scale < 1; ++i) {
        const before = budget.step;
        budget.observe(frame(budget, {serverPerMp: 8, rtt: 2, mbit: 500}), t += 30);
        if (budget.step !== before) {
            assert.equal(budget.step, before - 1, "one step up at a time");
            changes.push(t);
        }
    }
    assert.equal(budget.scale, 1);
    for (let i = 1; i < changes.length; ++i) {
        assert.ok(changes[i] - changes[i - 1] >= 1000, "at most a step a second");
    }
});

test("a long link is judged by what the pixels add, not refused them all", () => {
    const budget = new FrameBudget({budgetMs: 50});
    for (let i = 0; i < 20; ++i) {
        budget.observe(frame(budget, {serverPerMp: 5, rtt: 150, mbit: 1.5, bytesPerPixel: 0.01}),
            i * 300);
    }
    assert.ok(budget.scale > LADDER.at(-1), `scale ${budget.scale}`);
    assert.ok(budget.scale < 1, "1.5 Mbit/s cannot carry device pixels in time");
    const model = budget.model();
    assert.ok(Math.abs(model.rttMs - 150) < 40, `rtt ${model.rttMs}`);
});

test("frames without figures teach nothing", () => {
    const budget = new FrameBudget();
    for (const bad of [{pixels: 0, serverMs: 1, bytes: 1, roundTripMs: 5},
        {pixels: 10, serverMs: NaN, bytes: 1, roundTripMs: 5},
        {pixels: 10, serverMs: 1, bytes: 0, roundTripMs: 5},
        {pixels: 10, serverMs: 1, bytes: 1, roundTripMs: Infinity}]) {
        assert.equal(budget.observe(bad), false);
    }
    assert.equal(budget.model(), null);
    assert.equal(budget.predict(1), 0);
});

test("every input is timed by the first frame drawn that reflects it", () => {
    const latency = new InputLatency();
    latency.input(0);
    latency.input(10);
    latency.sent(1, latency.stamp()); // reflects the inputs at 0 and 10
    latency.input(20);
    latency.sent(2, latency.stamp());
    latency.drawn(1, 40);
    assert.deepEqual(latency.samples, [40, 30]);
    latency.drawn(1, 50); // drawn again (its exact frame after a warp): counted once
    latency.drawn(2, 60);
    assert.deepEqual(latency.samples, [40, 30, 40]);
    latency.drawn(99, 70); // not one of ours
    assert.equal(latency.samples.length, 3);
    assert.deepEqual(latency.summary(), {count: 3, medianMs: 40, p95Ms: 40});
    latency.clear();
    assert.equal(latency.summary().medianMs, null);
});

test("a long link keeps more renders in flight; a short one keeps one", () => {
    const lan = new FrameBudget();
    const far = new FrameBudget();
    for (let i = 0; i < 10; ++i) {
        lan.observe(frame(lan, {serverPerMp: 5, rtt: 1, mbit: 500}), i * 100);
        far.observe(frame(far, {serverPerMp: 5, rtt: 150, mbit: 20}), i * 100);
    }
    assert.equal(lan.pipelineDepth(), 1);
    assert.ok(far.pipelineDepth() >= 2, `depth ${far.pipelineDepth()}`);
    assert.ok(far.pipelineDepth() <= 3);
    assert.equal(new FrameBudget().pipelineDepth(), 1, "nothing learnt: one");
});
