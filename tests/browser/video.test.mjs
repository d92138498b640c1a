// H.264 in the browser (docs/protocol.md, "Codecs"): Debian's Chromium
// decodes the server's H.264 frames with WebCodecs' VideoDecoder (it answers
// isConfigSupported true for avc1.640028, so this is not optional here); the
// picture matches the JPEG page's of the same view; a drag keeps one chain
// (one keyframe) and a decoder that lost its place asks for a new one;
// ?codec=jpeg and a browser without WebCodecs get JPEG, and the stats say
// which and why.
//
//   MARION_SERVER=build/release/server/marion-server node --test tests/browser/video.test.mjs

import assert from "node:assert/strict";
import {after, before, describe, test} from "node:test";

import {chromium} from "playwright-core";

import {CHROMIUM, LAUNCH_ARGS, Server, canvasBox, luminanceSpread, openPage, pixels, psnr,
    screenshot, settle, sleep} from "./harness.mjs";

const VIEWPORT = {width: 800, height: 500};
// The H.264 and JPEG pages' resting frames, two lossy codings of one render
// at quality 90 (the high preset's): 36 to 38 dB here.
const FLOOR_DB = 32;

const stats = (page) => page.evaluate(() => ({
    ...window.marion.stats,
    last: window.marion.lastFrame,
    welcome: window.marion.welcome && window.marion.welcome.codec,
}));

async function drag(page, steps = 12) {
    const box = await canvasBox(page);
    const x = box.x + box.width / 2;
    const y = box.y + box.height / 2;
    await page.mouse.move(x, y);
    await page.mouse.down();
    for (let s = 1; s <= steps; ++s) {
        await page.mouse.move(x + s * 12, y + s * 3);
        await sleep(30);
    }
    await page.mouse.up();
}

describe("H.264 through WebCodecs", () => {
    let server;
    let browser;

    before(async () => {
        // No frame cache: a JPEG page's frame would answer the H.264 page's
        // render of the same view (as it should; test_h264.py checks that).
        server = await new Server(0, ["--frame-cache-mb", "0"]).start();
        browser = await chromium.launch({executablePath: CHROMIUM, headless: true, args: LAUNCH_ARGS});
    });

    after(async () => {
        await browser?.close();
        await server?.stop();
    });

    test("Chromium decodes H.264, and its picture is the JPEG page's", async () => {
        const supported = await (async () => {
            const {context, page} = await openPage(browser, `${server.url}/?codec=jpeg`,
                {viewport: VIEWPORT});
            const result = await page.evaluate(async () => {
                const probe = await VideoDecoder.isConfigSupported({codec: "avc1.640028"});
                return probe.supported;
            });
            await context.close();
            return result;
        })();
        assert.equal(supported, true, "headless Chromium here decodes avc1.640028");

        const video = await openPage(browser, server.url, {viewport: VIEWPORT});
        const still = await openPage(browser, `${server.url}/?codec=jpeg`, {viewport: VIEWPORT});
        const v = await stats(video.page);
        const j = await stats(still.page);
        assert.equal(v.welcome, "h264");
        assert.equal(v.decoder, "h264 (WebCodecs)");
        assert.equal(v.last.codec, "h264", JSON.stringify(v.last));
        assert.equal(j.welcome, "jpeg");
        assert.match(j.decoder, /^jpeg \(the page asked for JPEG\)$/);
        assert.equal(j.last.codec, "jpeg");
        // The same resting view: the same render, two codecs.
        assert.equal(v.last.width, j.last.width);
        assert.equal(v.last.height, j.last.height);
        const a = await pixels(video.page);
        const b = await pixels(still.page);
        assert.ok(luminanceSpread(a) > 8, "the H.264 frame is blank");
        const db = psnr(a, b);
        console.log(`# H.264 against JPEG in the canvas: ${db.toFixed(1)} dB at ` +
            `${a.width}x${a.height}; bytes ${v.bytesReceived} against ${j.bytesReceived}`);
        assert.ok(db > FLOOR_DB, `${db.toFixed(1)} dB`);
        await screenshot(video.page, "h264-rest");
        assert.deepEqual(video.problems, []);
        assert.deepEqual(still.problems, []);
        await video.context.close();
        await still.context.close();
    });

    test("a drag is one chain; a decoder that lost its place asks for a keyframe", async () => {
        // A budget no frame misses: one size throughout.
        const {context, page, problems} = await openPage(browser, `${server.url}/?budget=100000`,
            {viewport: VIEWPORT});
        const first = await stats(page);
        assert.equal(first.keyframes, 1, "one IDR to start");
        await drag(page);
        await settle(page);
        const dragged = await stats(page);
        assert.ok(dragged.framesDrawn > first.framesDrawn + 2,
            `${dragged.framesDrawn} frames drawn after ${first.framesDrawn}`);
        assert.equal(dragged.keyframes, 1, "the drag added no keyframe");
        assert.equal(dragged.last.codec, "h264");
        const before = await pixels(page);

        // The decoder loses its place (as after a decoding error): a frame
        // predicted from nothing it has. It asks for an IDR and shows on.
        await page.evaluate(() => {
            const display = window.marion._display;
            display.video.close();
            display.show({id: Number.MAX_SAFE_INTEGER - 1, codec: "h264", keyframe: false,
                width: 8, height: 8, bytes: 8}, new ArrayBuffer(8));
        });
        await settle(page);
        const healed = await stats(page);
        assert.equal(healed.keyframes, 2, "one more IDR after the decoder was lost");
        assert.ok(healed.framesDrawn > dragged.framesDrawn);
        const after = await pixels(page);
        assert.ok(luminanceSpread(after) > 8);
        assert.ok(psnr(before, after) > 30, "the same view again");
        assert.deepEqual(problems, []);
        await context.close();
    });

    test("over budget the drag's frames shrink, and the resting one is a full-size JPEG",
        async () => {
            // llvmpipe renders none of these frames in 20 ms.
            const {context, page, problems} = await openPage(browser, `${server.url}/?budget=20`,
                {viewport: VIEWPORT});
            const rest = await stats(page);
            const full = [rest.last.width, rest.last.height];
            const sizes = [];
            await page.evaluate(() => {
                window.__sizes = [];
                window.marion.element.addEventListener("marion-frame", (event) => {
                    window.__sizes.push([event.detail.width, event.detail.height,
                        event.detail.codec, event.detail.quality]);
                });
            });
            await drag(page, 30);
            await settle(page);
            sizes.push(...await page.evaluate(() => window.__sizes));
            const after = await stats(page);
            assert.ok(after.scale < 1, `scale ${after.scale}`);
            const dragged = sizes.filter(([, , , quality]) => quality === "low");
            assert.ok(dragged.some(([w, h]) => w * h < 0.8 * full[0] * full[1]),
                `the drag's frames: ${JSON.stringify(dragged)}`);
            assert.ok(dragged.every(([w, h]) => w % 2 === 0 && h % 2 === 0), "even sizes");
            // At rest: device pixels again, as one JPEG (the stream stays at
            // the drag's size), at high quality.
            assert.deepEqual([after.last.width, after.last.height], full);
            assert.equal(after.last.codec, "jpeg");
            assert.equal(after.last.quality, "high");
            // Each size the drag took began with an IDR, and nothing else did
            // (the stream began at the full size, where the drag starts).
            const distinct = new Set(dragged.filter(([w, h]) => w !== full[0] || h !== full[1])
                .map(([w, h]) => `${w}x${h}`)).size;
            assert.equal(after.keyframes - rest.keyframes, distinct);
            assert.deepEqual(problems, []);
            await context.close();
        });

    test("without WebCodecs the page asks for JPEG and says why", async () => {
        const {context, page, problems} = await openPage(browser, server.url,
            {viewport: VIEWPORT}, (p) => p.addInitScript(() => {
                delete window.VideoDecoder;
            }));
        const s = await stats(page);
        assert.equal(s.welcome, "jpeg");
        assert.equal(s.last.codec, "jpeg");
        assert.match(s.decoder, /no WebCodecs/);
        const text = await page.evaluate(() =>
            document.querySelector(".marion-overlay").textContent);
        assert.match(text, /jpeg/);
        assert.deepEqual(problems, []);
        await context.close();
    });
});
