// harness.mjs: what the browser tests share (web_client.test.mjs,
// tours.test.mjs): a real marion-server started on loopback and waited for
// (/readyz), pages opened in Chromium and waited for until their first frame
// is drawn and the view has settled, the canvas's pixels and how much two of
// them differ, screenshots, and CDP touch gestures.
//
//   MARION_SERVER           the marion-server binary (required)
//   MARION_CHROMIUM         default /usr/bin/chromium
//   MARION_BROWSER_ARTIFACTS  screenshots; default /tmp/marion-browser
//   MARION_TEST_TIME_SCALE  every wait times this (slow builds: ASan)

import assert from "node:assert/strict";
import {spawn} from "node:child_process";
import fs from "node:fs";
import path from "node:path";
import {fileURLToPath} from "node:url";

const HERE = path.dirname(fileURLToPath(import.meta.url));
export const WEB_ROOT = path.resolve(HERE, "..", "..", "web-client");
export const SERVER = process.env.MARION_SERVER;
export const CHROMIUM = process.env.MARION_CHROMIUM || "/usr/bin/chromium";
export const ARTIFACTS = process.env.MARION_BROWSER_ARTIFACTS || "/tmp/marion-browser";
// Slow builds (ASan) and slow machines scale every wait.
export const SCALE = Number(process.env.MARION_TEST_TIME_SCALE || "1");
export const FIRST_FRAME_MS = 60000 * SCALE;

if (!SERVER) {
    throw new Error("set MARION_SERVER to the marion-server binary");
}
fs.mkdirSync(ARTIFACTS, {recursive: true});

// --- the server ------------------------------------------------------------

export class Server {
    constructor(port = 0, extra = []) {
        this.port = port;
        this.extra = extra;
        this.output = [];
    }

    /** Starts marion-server and waits for /readyz 200; resolves to this. */
    async start() {
        this.process = spawn(SERVER, [
            "--host", "127.0.0.1", "--port", String(this.port), "--workers", "1",
            "--balancer", "least-queue", "--web-root", WEB_ROOT, "--log-level", "warn",
            "--max-render-rate", "1000", ...this.extra,
        ], {stdio: ["ignore", "pipe", "pipe"]});
        this.process.stderr.on("data", (chunk) => this.output.push(String(chunk)));
        const url = await new Promise((resolve, reject) => {
            let text = "";
            const timer = setTimeout(() => reject(new Error("no 'listening on' line")), 60000);
            this.process.stdout.on("data", (chunk) => {
                text += chunk;
                const match = /listening on (http:\/\/[^\s]+)/.exec(text);
                if (match) {
                    clearTimeout(timer);
                    resolve(match[1]);
                }
            });
            this.process.on("exit", (code) => reject(new Error(
                `marion-server exited with ${code}: ${this.output.join("")}`)));
        });
        this.url = url;
        this.port = Number(new URL(url).port);
        const deadline = Date.now() + 300000 * SCALE;
        while (Date.now() < deadline) {
            try {
                if ((await fetch(`${url}/readyz`)).status === 200) {
                    return this;
                }
            } catch {
                // not up yet
            }
            await sleep(200);
        }
        throw new Error(`marion-server not ready: ${this.output.join("")}`);
    }

    /** SIGKILL: the server vanishes as a crashed or unplugged one does. */
    async kill() {
        const exited = new Promise((resolve) => this.process.once("exit", resolve));
        this.process.kill("SIGKILL");
        await exited;
    }

    async stop() {
        if (this.process.exitCode !== null || this.process.signalCode !== null) {
            return;
        }
        const exited = new Promise((resolve) => this.process.once("exit", resolve));
        this.process.kill("SIGTERM");
        await exited;
    }
}

export function sleep(ms) {
    return new Promise((resolve) => setTimeout(resolve, ms));
}

// --- the page --------------------------------------------------------------

export const LAUNCH_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking",
    "--disable-component-update", "--disable-sync", "--no-first-run"];

/** A page at `url` once its first frame is drawn and it has settled, with
 *  its page and console errors collected in `problems`. `beforeGoto(page)`
 *  runs before it loads (to listen from its first connection on). */
export async function openPage(browser, url, options = {}, beforeGoto = null) {
    const context = await browser.newContext(options);
    const page = await context.newPage();
    await beforeGoto?.(page);
    const problems = [];
    page.on("pageerror", (error) => problems.push(`page error: ${error.message}`));
    page.on("console", (message) => {
        if (message.type() === "error") {
            problems.push(`console error: ${message.text()}`);
        }
    });
    await page.goto(url);
    await page.waitForFunction(() => window.marion && window.marion.framesDrawn > 0, null,
        {timeout: FIRST_FRAME_MS});
    await settle(page);
    return {context, page, problems};
}

/** Waits until no render is in flight or pending and no new frame has been
 *  drawn for 800 ms (the full-quality one after an interaction has arrived). */
export async function settle(page, quietMs = 800) {
    let last = -1;
    let since = Date.now();
    const deadline = Date.now() + 60000 * SCALE;
    while (Date.now() < deadline) {
        const [drawn, busy] = await page.evaluate(
            () => [window.marion.framesDrawn, window.marion.busy]);
        if (drawn !== last || busy) {
            last = drawn;
            since = Date.now();
        } else if (Date.now() - since > quietMs * SCALE) {
            return drawn;
        }
        await sleep(100);
    }
    throw new Error("the view never settled");
}

/** The canvas's pixels as {width, height, data: Uint8Array} (RGBA), scaled
 *  to `width` pixels across when given. They cross from the page as base64:
 *  as a JSON array of numbers a phone's 1170 x 1824 frame took 21 s of CPU
 *  to copy out, as base64 0.5 s. */
export async function pixels(page, width = 0) {
    const {w, h, base64} = await page.evaluate((width) => {
        const canvas = window.marion.canvas;
        const copy = document.createElement("canvas");
        copy.width = width || canvas.width;
        copy.height = width ? Math.max(1, Math.round(width * canvas.height / canvas.width))
            : canvas.height;
        const context = copy.getContext("2d");
        context.drawImage(canvas, 0, 0, copy.width, copy.height);
        const bytes = context.getImageData(0, 0, copy.width, copy.height).data;
        let binary = "";
        for (let i = 0; i < bytes.length; i += 0x8000) {
            binary += String.fromCharCode.apply(null, bytes.subarray(i, i + 0x8000));
        }
        return {w: copy.width, h: copy.height, base64: btoa(binary)};
    }, width);
    return {width: w, height: h, data: new Uint8Array(Buffer.from(base64, "base64"))};
}

/** The fraction of pixels whose colour differs by more than 12 in a channel. */
/** PSNR in dB of two same-sized RGBA images, over their RGB. */
export function psnr(a, b) {
    assert.equal(a.width, b.width);
    assert.equal(a.height, b.height);
    let sum = 0;
    let count = 0;
    for (let i = 0; i < a.data.length; i += 4) {
        for (let c = 0; c < 3; ++c) {
            const d = a.data[i + c] - b.data[i + c];
            sum += d * d;
            count += 1;
        }
    }
    return 10 * Math.log10(255 * 255 / Math.max(sum / count, 1e-12));
}

export function changed(a, b) {
    assert.equal(a.width, b.width);
    assert.equal(a.height, b.height);
    let count = 0;
    for (let i = 0; i < a.data.length; i += 4) {
        if (Math.abs(a.data[i] - b.data[i]) > 12 || Math.abs(a.data[i + 1] - b.data[i + 1]) > 12 ||
            Math.abs(a.data[i + 2] - b.data[i + 2]) > 12) {
            ++count;
        }
    }
    return count / (a.data.length / 4);
}

/** The box of the pixels that differ from the top-left one (the background)
 *  by more than `tolerance` in a channel: {x0, y0, x1, y1} (exclusive), or
 *  null when none does. */
export function contentBox(image, tolerance = 24) {
    const [r, g, b] = image.data.slice(0, 3);
    let x0 = Infinity;
    let y0 = Infinity;
    let x1 = -1;
    let y1 = -1;
    for (let y = 0; y < image.height; ++y) {
        for (let x = 0; x < image.width; ++x) {
            const i = (y * image.width + x) * 4;
            if (Math.abs(image.data[i] - r) > tolerance || Math.abs(image.data[i + 1] - g) > tolerance ||
                Math.abs(image.data[i + 2] - b) > tolerance) {
                x0 = Math.min(x0, x);
                y0 = Math.min(y0, y);
                x1 = Math.max(x1, x + 1);
                y1 = Math.max(y1, y + 1);
            }
        }
    }
    return x1 < 0 ? null : {x0, y0, x1, y1};
}

export function luminanceSpread(image) {
    let sum = 0;
    let squares = 0;
    const n = image.data.length / 4;
    for (let i = 0; i < image.data.length; i += 4) {
        const y = 0.2126 * image.data[i] + 0.7152 * image.data[i + 1] + 0.0722 * image.data[i + 2];
        sum += y;
        squares += y * y;
    }
    const mean = sum / n;
    return Math.sqrt(Math.max(0, squares / n - mean * mean));
}

export async function canvasBox(page) {
    const box = await page.evaluate(() => {
        const r = window.marion.canvas.getBoundingClientRect();
        return {x: r.x, y: r.y, width: r.width, height: r.height};
    });
    assert.ok(box.width > 50 && box.height > 50, `canvas is ${box.width}x${box.height}`);
    return box;
}

export function distance(camera) {
    const d = camera.eye.map((e, i) => e - camera.target[i]);
    return Math.hypot(...d);
}

export async function screenshot(page, name) {
    await page.screenshot({path: path.join(ARTIFACTS, `${name}.png`)});
}

// CDP touches (Input.dispatchTouchEvent): one finger or two, moved in steps,
// on one DevTools session (the touch state lives in it).
export async function gesture(page, from, to, steps = 12) {
    const session = await page.context().newCDPSession(page);
    const send = (type, points) => session.send("Input.dispatchTouchEvent", {
        type,
        touchPoints: points.map(([x, y], id) => ({x, y, id, radiusX: 4, radiusY: 4, force: 1})),
    });
    await send("touchStart", from);
    for (let s = 1; s <= steps; ++s) {
        const t = s / steps;
        await send("touchMove", from.map(([x, y], i) => [x + (to[i][0] - x) * t,
            y + (to[i][1] - y) * t]));
        await sleep(16);
    }
    await send("touchEnd", []);
    await session.detach();
}
