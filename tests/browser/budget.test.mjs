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
// With `headers`, it also says when the frame message came (the picture's
// bytes follow it).
function frame(budget, {serverPerMp, rtt, mbit, bytesPerPixel = 0.05, headers = false}) {
    const pixels = Math.round(DEVICE * budget.scale * budget.scale);
    const serverMs = serverPerMp * pixels / 1e6;
    const bytes = Math.round(pixels * bytesPerPixel);
    const sample = {pixels, serverMs, bytes, roundTripMs: rtt + serverMs + bytes * 8 / (mbit * 1000)};
    if (headers) {
        sample.headerMs = rtt + serverMs;
    }
    return sample;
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

// Drives `budget` for `frames` frames of `bytes` through a pipe: a link of
// `rtt` ms and `mbit` Mbit/s behind a server taking `serverMs` a frame,
// with as many renders in flight as the budget says. Frames leave at the
// pace of the slower of the two, or of the round trip when too few are in
// flight; a lone frame's transfer takes `lonePenalty` times as long, less so
// the more follow it (TCP on a lossy link). Returns the depths chosen, one
// a frame.
function pipe(budget, {frames, rtt, mbit, serverMs, bytes, lonePenalty = 1}) {
    const depths = [];
    let now = 0;
    for (let i = 0; i < frames; ++i) {
        const depth = budget.pipelineDepth();
        const transferMs = bytes * 8 / (mbit * 1000) * (1 + (lonePenalty - 1) / depth);
        const alone = rtt + serverMs + transferMs;
        const interval = Math.max(alone / depth, serverMs, transferMs);
        const roundTripMs = Math.max(alone, depth * interval);
        now += interval;
        budget.observe({pixels: DEVICE, serverMs, bytes, roundTripMs,
            headerMs: roundTripMs - transferMs}, now);
        depths.push(budget.pipelineDepth());
    }
    return depths;
}

test("a long link keeps more renders in flight; a short one keeps one", () => {
    // A server-bound LAN: one more in flight brings too little to keep.
    const lan = new FrameBudget({budgetMs: 1e9});
    const lanDepths = pipe(lan, {frames: 400, rtt: 1, mbit: 500, serverMs: 20, bytes: 30000});
    assert.equal(lan.pipelineDepth(), 1);
    const deeper = lanDepths.filter((d) => d > 1).length;
    assert.ok(deeper < 0.1 * lanDepths.length, `${deeper} of ${lanDepths.length} frames deeper`);
    // A render-bound server behind a client that takes 8 ms a frame: a
    // second render in flight brings 27 % more frames, but only by waiting
    // at the server for the first, and the picture lags 57 -> 75 ms behind.
    const bound = new FrameBudget({budgetMs: 1e9});
    const boundDepths = pipe(bound, {frames: 400, rtt: 8, mbit: 1000, serverMs: 30, bytes: 30000});
    assert.equal(bound.pipelineDepth(), 1);
    const queued = boundDepths.filter((d) => d > 1).length;
    assert.ok(queued < 0.1 * boundDepths.length, `${queued} of ${boundDepths.length} frames deeper`);
    // Poor 4G with H.264-sized frames: 22 KB cross in 35 ms of an 80 ms
    // round trip, and a lone frame twice as slowly: three or four in flight.
    const poor4g = new FrameBudget({budgetMs: 1e9});
    const depths = pipe(poor4g, {frames: 400, rtt: 80, mbit: 5, serverMs: 5, bytes: 22000,
        lonePenalty: 2});
    const settled = depths.slice(200);
    assert.ok(settled.every((d) => d >= 3 && d <= 4), `depths ${[...new Set(settled)]}`);
    assert.equal(new FrameBudget().pipelineDepth(), 1, "nothing learnt: one");
});

test("a deeper pipeline that does not pay is undone and tried again later", () => {
    // One in flight already fills this link (its frame takes longer than
    // the round trip): each probe of two is undone, at longer and longer
    // intervals.
    const budget = new FrameBudget({budgetMs: 1e9});
    const depths = pipe(budget, {frames: 600, rtt: 20, mbit: 5, serverMs: 1, bytes: 100000});
    assert.equal(depths.at(-1) === 1 || depths.at(-1) === 2, true);
    let probes = 0;
    const starts = [];
    for (let i = 1; i < depths.length; ++i) {
        if (depths[i] > depths[i - 1]) {
            probes += 1;
            starts.push(i);
        }
    }
    assert.ok(probes >= 2, `${probes} probes`);
    for (let i = 2; i < starts.length; ++i) {
        assert.ok(starts[i] - starts[i - 1] >= starts[i - 1] - starts[i - 2],
            `probes at frames ${starts}`);
    }
});

test("the frame message's arrival tells a link's round trip from its transfer", () => {
    // Frames of one size over poor 4G (80 ms, 5 Mbit/s): from the round
    // trips alone the two cannot be told apart.
    const poor4g = {serverPerMp: 0, rtt: 80, mbit: 5, bytesPerPixel: 0.01};
    const told = new FrameBudget({budgetMs: 1e9});
    const guessed = new FrameBudget({budgetMs: 1e9});
    for (let i = 0; i < 8; ++i) {
        told.observe(frame(told, {...poor4g, headers: true}), i * 100);
        guessed.observe(frame(guessed, poor4g), i * 100);
    }
    const model = told.model();
    assert.ok(Math.abs(model.minRttMs - 80) < 1, `rtt ${model.minRttMs}`);
    assert.ok(Math.abs(model.msPerByte - 8 / 5000) < 1e-6, `ms a byte ${model.msPerByte}`);
    // 21 KB a frame cross in 34 ms: three fill the 80 ms round trip.
    assert.equal(told.pipelineDepth(), 3);
    assert.ok(Math.abs(guessed.model().minRttMs - 80) > 10, "a guess, not a measurement");
    // A link that brings message and picture at once costs no transfer.
    const lan = new FrameBudget();
    for (let i = 0; i < 8; ++i) {
        const sample = frame(lan, {serverPerMp: 5, rtt: 1, mbit: 500});
        lan.observe({...sample, headerMs: sample.roundTripMs}, i * 100);
    }
    assert.equal(lan.model().msPerByte, 0);
    assert.equal(lan.pipelineDepth(), 1);
});

test("the renders in flight stay within the cap", () => {
    const far = {serverPerMp: 0, rtt: 300, mbit: 50, bytesPerPixel: 0.005, headers: true};
    for (const maxDepth of [1, 2, 5]) {
        const budget = new FrameBudget({budgetMs: 1e9, maxDepth});
        for (let i = 0; i < 8; ++i) {
            budget.observe(frame(budget, far), i * 100);
        }
        assert.equal(budget.pipelineDepth(), maxDepth);
    }
});
