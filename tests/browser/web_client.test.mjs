// Marion's web client in a real browser (Debian's Chromium, headless, driven
// by playwright-core) against a real marion-server on loopback: the page
// shows a frame that is not blank, the controls are the server's schema,
// dragging and toggling a layer change the pixels, one-finger drag and
// two-finger pinch work under phone and tablet profiles, and a server that
// goes away is reported and reconnected to when it is back.
//
//   MARION_SERVER=build/release/server/marion-server node --test tests/browser/web_client.test.mjs
//
// Screenshots go to $MARION_BROWSER_ARTIFACTS (default /tmp/marion-browser);
// the server, pages, pixels and gestures are harness.mjs's.

import assert from "node:assert/strict";
import fs from "node:fs";
import path from "node:path";
import {after, before, describe, test} from "node:test";

import {chromium, devices} from "playwright-core";

import {CHROMIUM, FIRST_FRAME_MS, LAUNCH_ARGS, SCALE, Server, canvasBox, changed, contentBox,
    distance, gesture, luminanceSpread, openPage, pixels, screenshot, settle, sleep}
    from "./harness.mjs";
import {MAX_DEPTH} from "../../web-client/budget.js";

// --- the tests -------------------------------------------------------------

describe("the web client against marion-server", () => {
    let server;
    let browser;

    before(async () => {
        server = await new Server().start();
        browser = await chromium.launch({executablePath: CHROMIUM, headless: true, args: LAUNCH_ARGS});
    });

    after(async () => {
        await browser?.close();
        await server?.stop();
    });

    test("the page shows a frame that is not blank, and controls that are the schema", async () => {
        const started = Date.now();
        const {context, page, problems} = await openPage(browser, server.url,
            {viewport: {width: 1280, height: 720}});
        const firstFrameMs = Date.now() - started;
        await screenshot(page, "desktop");
        const image = await pixels(page);
        assert.ok(image.width >= 200, `canvas ${image.width}x${image.height}`);
        assert.ok(luminanceSpread(image) > 8, "the frame is blank");

        const schema = await (await fetch(`${server.url}/api/schema`)).json();
        const controls = await page.evaluate(() => Array.from(
            document.querySelectorAll("[data-parameter]"), (e) => e.dataset.parameter));
        assert.deepEqual([...new Set(controls)].sort(),
            schema.parameters.map((p) => p.name).sort());
        const layers = await page.evaluate(() => Array.from(
            document.querySelectorAll("[data-layer]"), (e) => e.dataset.layer));
        assert.deepEqual(layers.sort(), schema.parameters.filter((p) => p.name.endsWith(".visible"))
            .map((p) => p.name.split(".")[0]).sort());
        // Every control is labelled.
        const unlabelled = await page.evaluate(() => Array.from(
            document.querySelectorAll("[data-parameter]")).filter((e) => !e.labels?.length &&
                !e.getAttribute("aria-label")).map((e) => e.dataset.parameter));
        assert.deepEqual(unlabelled, []);
        assert.deepEqual(problems, []);
        console.log(`# first frame after ${firstFrameMs} ms`);
        await context.close();
    });

    test("dragging rotates the view and toggling a layer changes the pixels", async () => {
        const {context, page, problems} = await openPage(browser, server.url,
            {viewport: {width: 960, height: 600}});
        const box = await canvasBox(page);
        const before = await pixels(page);
        const cameraBefore = await page.evaluate(() => window.marion.camera);
        const x = box.x + box.width / 2;
        const y = box.y + box.height / 2;
        await page.mouse.move(x, y);
        await page.mouse.down();
        for (let s = 1; s <= 10; ++s) {
            await page.mouse.move(x + s * 18, y + s * 6);
            await sleep(16);
        }
        await page.mouse.up();
        await settle(page);
        const dragged = await pixels(page);
        await screenshot(page, "dragged");
        assert.ok(changed(before, dragged) > 0.02, "dragging did not change the image");
        const cameraAfter = await page.evaluate(() => window.marion.camera);
        assert.notDeepEqual(cameraAfter.eye, cameraBefore.eye);
        assert.ok(Math.abs(distance(cameraAfter) - distance(cameraBefore)) <
            1e-3 * distance(cameraBefore), "rotation changed the distance");

        await page.locator("[data-layer=membrane]").first().click();
        await settle(page);
        const hidden = await pixels(page);
        await screenshot(page, "membrane-hidden");
        assert.ok(changed(dragged, hidden) > 0.02, "hiding the membrane did not change the image");
        assert.deepEqual(problems, []);
        await context.close();
    });

    // The gestures on the phone; the tablet (the same touch code, four times
    // the pixels at every rest) for its layout: the screen's width, 44 px
    // targets, the controls in a drawer.
    for (const [profile, gestures] of [["iPhone 13", true], ["iPad Pro 11", false]]) {
        const what = gestures ? "one finger rotates, two fingers pinch to zoom"
            : "fits the screen, with 44 px targets and the controls in a drawer";
        test(`${profile}: ${what}`, async () => {
            // One device pixel per CSS pixel: the same page, layout and touch,
            // a fourth to a ninth of the pixels for llvmpipe to render at every
            // rest (the device pixels are the next test's).
            const {context, page, problems} = await openPage(browser, server.url,
                {...devices[profile], deviceScaleFactor: 1});
            await screenshot(page, `${profile.replaceAll(" ", "-")}`);
            // Nothing wider than the screen: no sideways scrolling or zooming out.
            const [scrollWidth, clientWidth] = await page.evaluate(() => [
                document.documentElement.scrollWidth, document.documentElement.clientWidth]);
            assert.ok(scrollWidth <= clientWidth, `the page is ${scrollWidth} px wide on ${clientWidth}`);
            if (gestures) {
                const box = await canvasBox(page);
                const cx = box.x + box.width / 2;
                const cy = box.y + box.height / 2;
                const before = await pixels(page);
                const camera0 = await page.evaluate(() => window.marion.camera);

                await gesture(page, [[cx - 40, cy]], [[cx + 60, cy + 30]]);
                await settle(page);
                const rotated = await pixels(page);
                const camera1 = await page.evaluate(() => window.marion.camera);
                assert.ok(changed(before, rotated) > 0.02, "a one-finger drag did not rotate");
                assert.notDeepEqual(camera1.eye, camera0.eye);

                // Fingers apart: closer to the cell.
                const spread = Math.min(box.width, box.height) / 6;
                await gesture(page, [[cx - spread / 2, cy], [cx + spread / 2, cy]],
                    [[cx - spread * 1.5, cy], [cx + spread * 1.5, cy]]);
                await settle(page);
                const zoomed = await pixels(page);
                await screenshot(page, `${profile.replaceAll(" ", "-")}-pinched`);
                const camera2 = await page.evaluate(() => window.marion.camera);
                assert.ok(distance(camera2) < 0.8 * distance(camera1),
                    `pinch did not zoom in: ${distance(camera1)} -> ${distance(camera2)}`);
                assert.ok(changed(rotated, zoomed) > 0.02, "the pinch did not change the image");
            }

            // Touch targets: every visible button and control is 44 px or more
            // each way (WCAG 2.5.5), here and in the drawer once it is open.
            const small = () => page.evaluate(() => Array.from(document.querySelectorAll(
                "button, input, select, summary, [role=switch]")).filter((e) => {
                const r = e.getBoundingClientRect();
                const box = e.closest("label")?.getBoundingClientRect() ?? r;
                return r.width > 0 && r.height > 0 && e.checkVisibility() &&
                    (Math.max(r.width, box.width) < 44 || Math.max(r.height, box.height) < 44);
            }).map((e) => e.outerHTML.slice(0, 80)));
            assert.deepEqual(await small(), []);
            // On a phone the controls sit in a drawer, closed at first.
            const toggle = page.locator("#toggle-panel");
            const narrow = await page.evaluate(() => window.matchMedia(
                "(max-width: 719.98px), (orientation: portrait) and (max-width: 1199.98px)").matches);
            assert.equal(narrow, true, "a phone and a portrait tablet fold the controls away");
            if (narrow) {
                assert.equal(await toggle.getAttribute("aria-expanded"), "false");
                assert.equal(await page.locator("[data-layer=nucleus]").isVisible(), false);
                await toggle.tap();
                assert.equal(await toggle.getAttribute("aria-expanded"), "true");
                await page.locator("[data-layer=nucleus]").waitFor({state: "visible"});
                assert.deepEqual(await small(), []);
                await screenshot(page, `${profile.replaceAll(" ", "-")}-drawer`);
                await page.locator("#close-panel").tap();
                assert.equal(await toggle.getAttribute("aria-expanded"), "false");
            }
            assert.deepEqual(problems, []);
            await context.close();
        });
    }

    test("a phone's frames have its device pixels, and its home view fills the screen",
        async () => {
            const profile = "iPhone 13";
            const {context, page, problems} = await openPage(browser, server.url,
                {...devices[profile]});
            await screenshot(page, "iPhone-13-device-pixels");
            const box = await canvasBox(page);
            const before = await pixels(page);
            // Sharp: at rest the frame has the screen's device pixels.
            const ratio = devices[profile].deviceScaleFactor;
            assert.equal(ratio, 3);
            assert.equal(box.width, devices[profile].viewport.width, "the view takes the width");
            assert.ok(Math.abs(before.width - box.width * ratio) <= 2 &&
                Math.abs(before.height - box.height * ratio) <= 2,
                `a ${before.width}x${before.height} frame on ${box.width}x${box.height} CSS px ` +
                `at ${ratio} device px each`);
            // The home view fills the tall screen: the cell, turned a quarter,
            // spans most of its long side, not a band across the middle.
            const cell = contentBox(before);
            assert.ok(cell, "the home view shows nothing");
            const tall = (cell.y1 - cell.y0) / before.height;
            const wide = (cell.x1 - cell.x0) / before.width;
            console.log(`# ${profile}: ${before.width}x${before.height}, the cell spans ` +
                `${(wide * 100).toFixed(0)} % of the width, ${(tall * 100).toFixed(0)} % of the height`);
            assert.ok(tall > 0.55 && wide > 0.5, `the cell spans ${wide} x ${tall} of the view`);
            assert.deepEqual(problems, []);
            await context.close();
        });

    test("a portrait tablet gives the view its whole width and asks for its device pixels",
        async () => {
            // The first render's size is enough: llvmpipe takes half a minute
            // to render 1668 x 2276 at the high preset.
            const context = await browser.newContext({...devices["iPad Pro 11"]});
            const page = await context.newPage();
            const first = new Promise((resolve) => page.on("websocket", (ws) => ws.on(
                "framesent", ({payload}) => {
                    const message = JSON.parse(payload);
                    if (message.type === "render") {
                        resolve(message);
                    }
                })));
            await page.goto(server.url);
            const render = await first;
            const box = await canvasBox(page);
            assert.equal(box.width, devices["iPad Pro 11"].viewport.width, "the view takes the width");
            assert.deepEqual([render.width, render.height],
                [Math.round(box.width * 2), Math.round(box.height * 2)]);
            // The home view turned a quarter: its up is across the welcome's.
            const welcomeUp = await page.evaluate(() => window.marion.welcome.camera.up);
            const dot = render.camera.up.reduce((sum, v, i) => sum + v * welcomeUp[i], 0);
            assert.ok(Math.abs(dot) < 1e-6, `up ${render.camera.up} against ${welcomeUp}`);
            await context.close();
        });

    test("while dragging: renders in flight within the pipeline, low, then one at high", async () => {
        const context = await browser.newContext({viewport: {width: 960, height: 600}});
        const page = await context.newPage();
        // Every render the page sends and every answer, in order, from the
        // page's own WebSocket.
        const log = [];
        page.on("websocket", (ws) => {
            ws.on("framesent", ({payload}) => {
                const message = JSON.parse(payload);
                if (message.type === "render") {
                    log.push({sent: message, at: Date.now()});
                }
            });
            ws.on("framereceived", ({payload}) => {
                if (typeof payload !== "string") {
                    return;
                }
                const message = JSON.parse(payload);
                if (["frame", "dropped", "error"].includes(message.type)) {
                    log.push({answer: message, at: Date.now()});
                }
            });
        });
        await page.goto(server.url);
        await page.waitForFunction(() => window.marion && window.marion.framesDrawn > 0, null,
            {timeout: FIRST_FRAME_MS});
        await settle(page);
        // The deepest pipeline the view allows during the drag (budget.js
        // probes one deeper now and then): polled far faster than frames.
        await page.evaluate(() => {
            window.deepestPipeline = window.marion.stats.pipeline;
            window.pipelinePoll = setInterval(() => {
                window.deepestPipeline = Math.max(window.deepestPipeline,
                    window.marion.stats.pipeline);
            }, 1);
        });
        const box = await canvasBox(page);
        const start = log.length;
        const x = box.x + box.width / 2;
        const y = box.y + box.height / 2;
        await page.mouse.move(x, y);
        await page.mouse.down();
        for (let s = 1; s <= 40; ++s) {
            await page.mouse.move(x + s * 6, y + s * 2); // faster than frames come back
            await sleep(8);
        }
        await page.mouse.up();
        await settle(page);
        const events = log.slice(start);
        const renders = events.filter((e) => e.sent).map((e) => e.sent);
        assert.ok(renders.length >= 2, `${renders.length} renders for a drag`);
        const deepest = await page.evaluate(() => {
            clearInterval(window.pipelinePoll);
            return window.deepestPipeline;
        });
        assert.ok(deepest >= 1 && deepest <= MAX_DEPTH, `pipeline ${deepest}`);
        // Never more unanswered renders than the pipeline, and every
        // render answered.
        let open = 0;
        let mostOpen = 0;
        for (const event of events) {
            open += event.sent ? 1 : -1;
            mostOpen = Math.max(mostOpen, open);
            assert.ok(open <= deepest && open >= 0,
                `${open} renders in flight, the pipeline ${deepest}`);
        }
        assert.equal(open, 0);
        assert.equal(events.filter((e) => e.answer && e.answer.type !== "frame").length, 0);
        // Fewer renders than pointer moves: the stale ones were never sent.
        assert.ok(renders.length < 40, `${renders.length} renders for 40 moves`);
        // Low while dragging, then one at full quality.
        assert.ok(renders.slice(0, -1).every((r) => r.preset === "low"),
            JSON.stringify(renders.map((r) => r.preset)));
        assert.notEqual(renders.at(-1).preset, "low");
        const dpr = await page.evaluate(() => window.devicePixelRatio);
        assert.equal(renders.at(-1).width, Math.round(box.width * dpr));
        console.log(`# drag: ${renders.length} renders for 40 moves, ` +
            `at most ${mostOpen} in flight, the pipeline at most ${deepest}`);
        await context.close();
    });

    test("the canvas is keyboard operable: arrows rotate, minus zooms out", async () => {
        const {context, page, problems} = await openPage(browser, server.url,
            {viewport: {width: 800, height: 500}});
        const camera0 = await page.evaluate(() => window.marion.camera);
        await page.evaluate(() => window.marion.canvas.focus());
        await page.keyboard.press("ArrowLeft");
        await page.keyboard.press("ArrowLeft");
        const camera1 = await page.evaluate(() => window.marion.camera);
        assert.notDeepEqual(camera1.eye, camera0.eye);
        assert.ok(Math.abs(distance(camera1) - distance(camera0)) < 1e-3 * distance(camera0));
        await page.keyboard.press("Minus");
        const camera2 = await page.evaluate(() => window.marion.camera);
        assert.ok(distance(camera2) > distance(camera1) * 1.01, "minus did not zoom out");
        await settle(page);
        assert.deepEqual(problems, []);
        await context.close();
    });

    test("a page of another origin is told why the server refuses its WebSocket", async () => {
        // A view on the page at localhost connecting to the server at
        // 127.0.0.1: two origins, and the server's default lets in only its
        // own. The browser hides the 403's reason; the view asks /api/origin.
        const context = await browser.newContext();
        const page = await context.newPage();
        const other = `http://localhost:${server.port}`;
        await page.goto(`${other}/`);
        await page.evaluate(async (port) => {
            const {MarionView} = await import("/marion.js");
            const element = document.createElement("div");
            element.id = "elsewhere";
            element.style.cssText = "position: fixed; inset: 0 auto auto 0; width: 480px; height: 270px";
            document.body.appendChild(element);
            window.elsewhere = new MarionView(element, {url: `ws://127.0.0.1:${port}/ws`, controls: false});
        }, server.port);
        const banner = "#elsewhere .marion-status-text";
        await page.waitForFunction((selector) => /refuses this page/.test(
            document.querySelector(selector)?.textContent), banner, {timeout: 20000 * SCALE});
        const text = await page.evaluate((selector) => document.querySelector(selector).textContent, banner);
        assert.match(text, new RegExp(`origin "${other}" may not open a WebSocket here`), text);
        assert.match(text, /--allowed-origins/, text);
        assert.equal(await page.evaluate(() => window.elsewhere.framesDrawn), 0);
        await screenshot(page, "origin-refused");
        await context.close();
    });

    test("a server that goes away is reported, and reconnected to when it is back", async () => {
        const {context, page} = await openPage(browser, server.url,
            {viewport: {width: 800, height: 500}});
        const port = server.port;
        await server.kill();
        await page.waitForFunction(() => window.marion.connectionState !== "open", null,
            {timeout: 20000});
        await page.waitForFunction(
            () => /lost/i.test(document.body.innerText), null, {timeout: 20000});
        await screenshot(page, "connection-lost");

        server = await new Server(port).start();
        const drawn = await page.evaluate(() => window.marion.framesDrawn);
        await page.waitForFunction((n) => window.marion.connectionState === "open" &&
            window.marion.framesDrawn > n, drawn, {timeout: 60000 * SCALE});
        await settle(page);
        await screenshot(page, "reconnected");
        assert.ok(!/lost/i.test(await page.evaluate(() => document.body.innerText)),
            "the lost-connection message stays after reconnecting");
        await context.close();
    });
});

// The render scene hot-reloaded under an open page: the server pushes the new
// schema, the controls follow it, and the frames are the new code's.
const SCENES = process.env.MARION_SCENE_DIR;
const PLUGINS = process.env.MARION_TEST_PLUGIN_DIR;

describe("the web client across a render-scene reload", {
    skip: !SCENES || !PLUGINS ? "set MARION_SCENE_DIR and MARION_TEST_PLUGIN_DIR" : false,
}, () => {
    const scenes = SCENES;
    const plugins = PLUGINS;
    let server;
    let browser;
    let folder;

    before(async () => {
        folder = fs.mkdtempSync(path.join(fs.realpathSync("/tmp"), "marion-browser-scene-"));
        fs.copyFileSync(path.join(scenes, "marion-cell-render.so"), path.join(folder, "render.so"));
        server = await new Server(0, ["--render-scene", path.join(folder, "render.so"),
            "--watch-scenes", "0.1"]).start();
        browser = await chromium.launch({executablePath: CHROMIUM, headless: true, args: LAUNCH_ARGS});
    });

    after(async () => {
        await browser?.close();
        await server?.stop();
        fs.rmSync(folder, {recursive: true, force: true});
    });

    test("the controls and the frames follow the new build", async () => {
        const {context, page, problems} = await openPage(browser, server.url,
            {viewport: {width: 800, height: 500}});
        const background = () => page.evaluate(
            () => document.querySelector("[data-parameter='effects.background']").value);
        assert.equal((await background()).toLowerCase(), "#1b1e26");
        const corner = async () => {
            const image = await pixels(page);
            return (image.data[0] + image.data[1] + image.data[2]) / 3;
        };
        assert.ok(await corner() < 80);

        fs.copyFileSync(path.join(plugins, "marion-cell-render-variant.so"),
            path.join(folder, "render.so"));
        await page.waitForFunction(() => document.querySelector(
            "[data-parameter='effects.background']").value.toLowerCase() !== "#1b1e26", null,
            {timeout: 60000 * SCALE});
        assert.equal((await background()).toLowerCase(), "#dbd6c7"); // (0.86, 0.84, 0.78)
        // The next frames come from the new build on the same connection.
        const drawn = await page.evaluate(() => window.marion.framesDrawn);
        await page.evaluate(() => window.marion.render());
        await page.waitForFunction((n) => window.marion.framesDrawn > n, drawn,
            {timeout: 60000 * SCALE});
        await settle(page);
        await screenshot(page, "scene-reloaded");
        assert.ok(await corner() > 180, "the frames are not the new build's");
        assert.equal(await page.evaluate(() => window.marion.connectionState), "open");
        assert.deepEqual(problems, []);
        await context.close();
    });
});
