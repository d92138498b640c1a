// One person dragging on a phone or tablet, measured: headless Chromium with
// the device's profile opens the viewer, waits for the resting frame, then
// drags one finger in a slow circle (a touch move every 16 ms, through CDP as
// a touchscreen sends them), --warm-up seconds unmeasured and then
// --seconds measured, and reports, as one JSON line:
// input to picture (every touch move's time to the first frame drawn that
// reflects it: web-client/latency.js), frames drawn per second, bytes per
// second and per frame, the frames' round trips, their size and codec.
// bench/link/links.py runs it through shaped links.
//
//   node bench/link/drag.mjs --url http://10.77.0.1:8080 --device "iPhone 13" \
//       [--codec auto|jpeg|h264] [--seconds 10] [--warm-up 3] [--budget-ms 50]

import {createRequire} from "node:module";
import path from "node:path";
import {fileURLToPath} from "node:url";

const HERE = path.dirname(fileURLToPath(import.meta.url));
// playwright-core as the browser tests install it (tests/browser: npm ci).
const require = createRequire(path.join(HERE, "../../tests/browser/package.json"));
const {chromium, devices} = require("playwright-core");

function options() {
    const args = process.argv.slice(2);
    const result = {url: null, device: "iPhone 13", codec: "auto", seconds: 10, warmUp: 3,
        budgetMs: null,
        chromium: process.env.MARION_CHROMIUM || "/usr/bin/chromium"};
    for (let i = 0; i < args.length; i += 2) {
        const [name, value] = [args[i], args[i + 1]];
        if (value === undefined) {
            throw new Error(`${name} needs a value`);
        }
        if (name === "--url") {
            result.url = value;
        } else if (name === "--device") {
            result.device = value;
        } else if (name === "--codec") {
            result.codec = value;
        } else if (name === "--seconds") {
            result.seconds = Number(value);
        } else if (name === "--warm-up") {
            result.warmUp = Number(value);
        } else if (name === "--budget-ms") {
            result.budgetMs = Number(value);
        } else {
            throw new Error(`unknown option ${name}`);
        }
    }
    if (!result.url || !devices[result.device] || !(result.seconds > 0)) {
        throw new Error("usage: drag.mjs --url URL [--device NAME] [--codec auto|jpeg|h264] " +
            "[--seconds S] [--warm-up S] [--budget-ms MS]");
    }
    return result;
}

const sleep = (ms) => new Promise((resolve) => setTimeout(resolve, ms));

async function settle(page, quietMs = 1000) {
    let last = -1;
    let since = Date.now();
    const deadline = Date.now() + 120000;
    while (Date.now() < deadline) {
        const [drawn, busy] = await page.evaluate(() => [window.marion.framesDrawn, window.marion.busy]);
        if (drawn !== last || busy) {
            last = drawn;
            since = Date.now();
        } else if (Date.now() - since > quietMs) {
            return;
        }
        await sleep(100);
    }
    throw new Error("the view never settled");
}

async function main() {
    const o = options();
    // WebCodecs needs a secure context: a phone reaches the server over
    // HTTPS; here the link's plain http://10.77.0.1 is declared one.
    const origin = new URL(o.url).origin;
    const browser = await chromium.launch({executablePath: o.chromium, headless: true,
        args: ["--no-sandbox", "--disable-gpu", "--disable-background-networking",
            `--unsafely-treat-insecure-origin-as-secure=${origin}`]});
    try {
        const context = await browser.newContext({...devices[o.device]});
        const page = await context.newPage();
        const query = new URLSearchParams({codec: o.codec});
        if (o.budgetMs) {
            query.set("budget", String(o.budgetMs));
        }
        await page.goto(`${o.url}/?${query}`);
        await page.waitForFunction(() => window.marion && window.marion.framesDrawn > 0, null,
            {timeout: 120000});
        await settle(page);
        const box = await page.locator("canvas.marion-canvas").boundingBox();
        const cx = box.x + box.width / 2;
        const cy = box.y + box.height / 2;
        const radius = Math.min(box.width, box.height) / 5;
        const session = await context.newCDPSession(page);
        const touch = (type, points) => session.send("Input.dispatchTouchEvent", {type,
            touchPoints: points.map(([x, y]) => ({x, y, id: 0, radiusX: 4, radiusY: 4, force: 1}))});
        // A frame log from the page: sizes, bytes, round trips.
        await page.evaluate(() => {
            window.__frames = [];
            window.marion.element.addEventListener("marion-frame", (event) => {
                const f = event.detail;
                window.__frames.push({at: performance.now(), width: f.width, height: f.height,
                    bytes: f.bytes, codec: f.codec, keyframe: f.keyframe, quality: f.quality,
                    server: f.queue_ms + f.render_ms + f.encode_ms, cache: f.cache});
            });
        });
        await touch("touchStart", [[cx + radius, cy]]);
        const start = Date.now();
        let moves = 0;
        let before = null;
        // --warm-up seconds first, unmeasured: the frame budget learns the
        // link and the server, as it has for someone who has been dragging.
        while (Date.now() - start < (o.warmUp + o.seconds) * 1000) {
            if (!before && Date.now() - start >= o.warmUp * 1000) {
                before = await page.evaluate(() => {
                    window.marion.inputLatency.clear();
                    return {...window.marion.stats, t: performance.now()};
                });
                moves = 0;
            }
            const a = (Date.now() - start) / 1000 * Math.PI; // half a turn a second
            await touch("touchMove", [[cx + radius * Math.cos(a), cy + radius * Math.sin(a)]]);
            moves += 1;
            await sleep(16);
        }
        const after = await page.evaluate(() => {
            const video = window.marion._display.video;
            return {...window.marion.stats, t: performance.now(),
                latency: window.marion.inputLatency.summary(), frames: window.__frames,
                video: video && {decoded: video.decoded, errors: video.errors, queued: video.queued}};
        });
        await touch("touchEnd", []);
        const seconds = (after.t - before.t) / 1000;
        const dragFrames = after.frames.filter((f) => f.at >= before.t);
        const sizes = {};
        for (const f of dragFrames) {
            const key = `${f.width}x${f.height}`;
            sizes[key] = (sizes[key] || 0) + 1;
        }
        const bytes = after.bytesReceived - before.bytesReceived;
        const received = after.framesReceived - before.framesReceived;
        console.log(JSON.stringify({
            device: o.device, codec: dragFrames.at(-1)?.codec ?? null,
            decoder: after.decoder, seconds: Number(seconds.toFixed(2)), moves,
            input_median_ms: after.latency.medianMs && Number(after.latency.medianMs.toFixed(1)),
            input_p95_ms: after.latency.p95Ms && Number(after.latency.p95Ms.toFixed(1)),
            inputs_timed: after.latency.count,
            fps: Number(((after.framesDrawn - before.framesDrawn) / seconds).toFixed(1)),
            kbytes_per_s: Number((bytes / seconds / 1000).toFixed(1)),
            bytes_per_frame: received ? Math.round(bytes / received) : null,
            keyframes: after.keyframes - before.keyframes,
            round_trip_ms: after.latencyMs && Number(after.latencyMs.toFixed(1)),
            server_ms: dragFrames.length
                ? Number((dragFrames.reduce((s, f) => s + f.server, 0) / dragFrames.length).toFixed(1))
                : null,
            scale: after.scale, pipeline: after.pipeline, sizes, video: after.video,
        }));
        await context.close();
    } finally {
        await browser.close();
    }
}

main().catch((error) => {
    console.error(`drag.mjs: ${error.message}`);
    process.exit(1);
});
