// The web client's views, stories and guided tours in a real browser against
// a real marion-server with a presets folder (--presets, docs/stories.md):
// the Views section lists the server's presets and its story, and choosing
// a preset takes its camera and parameters over into the view; playing the
// story sends `story` + `t` renders one at a time and draws frames whose
// pixels change, ending on its last preset at full quality; one page
// presents a tour and two others join it (by the shared link and by the
// join field), draw the presenter's frames, send no renders of their own and
// cannot move the camera, and get it back when the tour ends; when the server
// stops (1001) and another takes its place, the presenter starts the same
// tour again and its viewer, back first, waits (retrying unknown_tour) and
// joins it again; a reload of the presenter's page presents its tour again
// with the key it kept (never in the link) while its viewer stays; on a phone, the new controls keep to 44 px and the page to
// the screen's width.
//
//   MARION_SERVER=build/release/server/marion-server node --test tests/browser/tours.test.mjs

import assert from "node:assert/strict";
import crypto from "node:crypto";
import fs from "node:fs";
import path from "node:path";
import {after, before, describe, test} from "node:test";

import {chromium, devices} from "playwright-core";

import {sha256Hex, tourIdOfKey} from "../../web-client/tour.js";
import {CHROMIUM, FIRST_FRAME_MS, LAUNCH_ARGS, SCALE, Server, canvasBox, changed, openPage,
    pixels, psnr, screenshot, settle, sleep} from "./harness.mjs";

// The server's own framing camera, and a view of the nucleus from the side
// with the membrane hidden on white (tests/server/test_views.py has the same).
const OVERVIEW = {name: "overview",
    camera: {eye: [0, -30, 12], target: [0, 0, 0], up: [0, 0, 1], fov_deg: 40},
    parameters: {}};
const NUCLEUS = {name: "nucleus",
    camera: {eye: [22, 0, 6], target: [0, 0, 0], up: [0, 0, 1], fov_deg: 30},
    parameters: {"membrane.visible": false, "effects.fog": 0.3, "effects.background": "#ffffff"}};
// 5 s: long enough for several frames even on a slow build.
const STORY = {name: "closer", steps: [
    {preset: "overview", hold: 0.5},
    {preset: "nucleus", transition: 4.0, easing: "linear", hold: 0.5}]};
const DURATION = 5.0;

/** Every render a page sends and every answer it gets, from its own WebSocket. */
function recordSocket(page) {
    const log = [];
    page.on("websocket", (ws) => {
        ws.on("framesent", ({payload}) => {
            if (typeof payload === "string") {
                log.push({sent: JSON.parse(payload), at: Date.now()});
            }
        });
        ws.on("framereceived", ({payload}) => {
            if (typeof payload === "string") {
                log.push({received: JSON.parse(payload), at: Date.now()});
            }
        });
    });
    return log;
}

const renders = (log) => log.filter((e) => e.sent && e.sent.type === "render").map((e) => e.sent);

/** Never two renders unanswered, every one answered, and by a frame. */
function assertOneInFlight(log) {
    let open = 0;
    for (const event of log) {
        if (event.sent && event.sent.type === "render") {
            open += 1;
        } else if (event.received && ["frame", "dropped", "error"].includes(event.received.type) &&
                   !("tour" in event.received)) {
            open -= 1;
            assert.equal(event.received.type, "frame", JSON.stringify(event.received));
        }
        assert.ok(open <= 1 && open >= 0, "more than one render in flight");
    }
    assert.equal(open, 0, "a render was not answered");
}

function near(a, b, tolerance = 1e-6) {
    return a.every((x, i) => Math.abs(x - b[i]) <= tolerance * Math.max(1, Math.abs(b[i])));
}

/** The visible buttons and controls smaller than 44 px either way (WCAG 2.5.5). */
function smallTargets(page) {
    return page.evaluate(() => Array.from(document.querySelectorAll(
        "button, input, select, summary, [role=switch]")).filter((e) => {
        const r = e.getBoundingClientRect();
        const box = e.closest("label")?.getBoundingClientRect() ?? r;
        return r.width > 0 && r.height > 0 && e.checkVisibility() &&
            (Math.max(r.width, box.width) < 44 || Math.max(r.height, box.height) < 44);
    }).map((e) => e.outerHTML.slice(0, 80)));
}

const tourState = (page) => page.evaluate(() => window.marion.tourState);

test("the web client's SHA-256 is node's, over one, two and many blocks", () => {
    for (const text of ["", "abc", "k".repeat(55), "k".repeat(56), "é".repeat(40), "x".repeat(1000)]) {
        assert.equal(sha256Hex(text), crypto.createHash("sha256").update(text).digest("hex"));
    }
    assert.equal(tourIdOfKey("abc"), "ba7816bf8f01cfea");
});

describe("views, stories and tours against marion-server --presets", () => {
    let server;
    let browser;
    let folder;

    before(async () => {
        folder = fs.mkdtempSync(path.join(fs.realpathSync("/tmp"), "marion-browser-presets-"));
        for (const item of [OVERVIEW, NUCLEUS, STORY]) {
            fs.writeFileSync(path.join(folder, `${item.name}.json`), JSON.stringify(item));
        }
        server = await new Server(0, ["--presets", folder]).start();
        browser = await chromium.launch({executablePath: CHROMIUM, headless: true, args: LAUNCH_ARGS});
    });

    after(async () => {
        await browser?.close();
        await server?.stop();
        if (folder) {
            fs.rmSync(folder, {recursive: true, force: true});
        }
    });

    test("the Views section lists the presets, and a preset becomes the view's own", async () => {
        const {context, page, problems} = await openPage(browser, server.url,
            {viewport: {width: 1280, height: 720}});
        const views = await page.evaluate(() => window.marion.views);
        assert.deepEqual(views.map((v) => v.name).sort(), ["nucleus", "overview"]);
        const stories = await page.evaluate(() => window.marion.stories);
        assert.deepEqual(stories.map((s) => s.name), ["closer"]);
        assert.ok(Math.abs(stories[0].duration - DURATION) < 1e-6, `duration ${stories[0].duration}`);
        // Shown: a button per preset, the story in the player.
        const buttons = page.locator("[data-view]");
        assert.deepEqual((await buttons.evaluateAll((bs) => bs.map((b) => b.dataset.view))).sort(),
            ["nucleus", "overview"]);
        assert.ok(await page.locator("[data-view=nucleus]").isVisible());
        assert.deepEqual(await page.locator("[data-story-select] option").evaluateAll(
            (os) => os.map((o) => o.value)), ["closer"]);
        assert.ok(await page.locator("[data-story-play]").isVisible());

        const before = await pixels(page);
        await page.locator("[data-view=nucleus]").click();
        await settle(page);
        await screenshot(page, "view-preset-nucleus");
        const camera = await page.evaluate(() => window.marion.camera);
        assert.ok(near(camera.eye, NUCLEUS.camera.eye, 1e-5), JSON.stringify(camera));
        assert.ok(near(camera.target, NUCLEUS.camera.target, 1e-5));
        assert.ok(Math.abs(camera.fov_deg - 30) < 1e-6);
        // Its parameters are the view's, and its controls show them.
        assert.equal(await page.evaluate(() => window.marion.getParameter("membrane.visible")), false);
        assert.equal(await page.evaluate(() => window.marion.getParameter("effects.background")),
            "#ffffff");
        assert.equal(await page.locator("[data-parameter='effects.background']").inputValue(),
            "#ffffff");
        assert.equal(await page.locator("[data-layer=membrane]").isChecked(), false);
        assert.equal(await page.locator("[data-view=nucleus]").getAttribute("aria-pressed"), "true");
        const nucleus = await pixels(page);
        assert.ok(changed(before, nucleus) > 0.05, "the preset did not change the image");
        const corner = (nucleus.data[0] + nucleus.data[1] + nucleus.data[2]) / 3;
        assert.ok(corner > 200, `the preset's white background is not there (${corner})`);
        // The frame is the one a render naming the view gets: every render
        // still carries its own camera and parameters.
        const last = await page.evaluate(() => window.marion.lastFrame);
        assert.equal(last.tour, undefined);

        // And the user goes on from it: a drag moves the preset's camera.
        const box = await canvasBox(page);
        const x = box.x + box.width / 2;
        const y = box.y + box.height / 2;
        await page.mouse.move(x, y);
        await page.mouse.down();
        for (let s = 1; s <= 8; ++s) {
            await page.mouse.move(x + s * 15, y);
            await sleep(16);
        }
        await page.mouse.up();
        await settle(page);
        const moved = await page.evaluate(() => window.marion.camera);
        assert.ok(!near(moved.eye, NUCLEUS.camera.eye, 1e-3), "the drag did not move the camera");
        assert.ok(Math.abs(Math.hypot(...moved.eye) - Math.hypot(...NUCLEUS.camera.eye)) < 1e-3,
            "the drag did not orbit around the preset's target");
        assert.equal(await page.evaluate(() => window.marion.getParameter("membrane.visible")), false);
        assert.equal(await page.evaluate(() => window.marion.currentView), null);
        assert.equal(await page.locator("[data-view=nucleus]").getAttribute("aria-pressed"), "false");
        assert.deepEqual(problems, []);
        await context.close();
    });

    test("a story plays frame by frame, one render in flight, and ends on its last preset", async () => {
        // Wide enough for the side panel (no drawer), small for quick frames.
        const context = await browser.newContext({viewport: {width: 800, height: 450}});
        const page = await context.newPage();
        const log = recordSocket(page);
        const problems = [];
        page.on("pageerror", (error) => problems.push(`page error: ${error.message}`));
        await page.goto(server.url);
        await page.waitForFunction(() => window.marion && window.marion.framesDrawn > 0, null,
            {timeout: FIRST_FRAME_MS});
        await settle(page);
        // A small fingerprint of every frame drawn from now on.
        await page.evaluate(() => {
            window.__prints = [];
            const small = document.createElement("canvas");
            small.width = 32;
            small.height = 20;
            const context = small.getContext("2d", {willReadFrequently: true});
            window.marion.element.addEventListener("marion-frame", () => {
                context.drawImage(window.marion.canvas, 0, 0, small.width, small.height);
                const data = context.getImageData(0, 0, small.width, small.height).data;
                let print = "";
                for (let i = 0; i < data.length; i += 4) {
                    print += (data[i] >> 4).toString(16) + (data[i + 1] >> 4).toString(16);
                }
                window.__prints.push(print);
            });
        });
        const start = log.length;
        const drawnBefore = await page.evaluate(() => window.marion.framesDrawn);
        await page.locator("[data-story-play]").click();
        await page.waitForFunction(() => window.marion.storyState?.playing === true, null,
            {timeout: 5000 * SCALE});
        assert.match(await page.locator("[data-story-play]").textContent(), /pause/i);
        // To the end: it stops there by itself (no loop).
        await page.waitForFunction(() => window.marion.storyState &&
            !window.marion.storyState.playing, null, {timeout: (DURATION * 1000 + 30000) * SCALE});
        await settle(page);
        await screenshot(page, "story-end");
        const state = await page.evaluate(() => window.marion.storyState);
        assert.equal(state.story, "closer");
        assert.ok(Math.abs(state.t - DURATION) < 1e-6, `stopped at ${state.t}`);

        const events = log.slice(start);
        assertOneInFlight(events);
        const sent = renders(events);
        assert.ok(sent.length >= 3, `${sent.length} renders for the story`);
        for (const render of sent) {
            assert.equal(render.story, "closer");
            assert.equal(render.camera, undefined, "a story render carries a camera");
            assert.equal(render.params, undefined, "a story render carries parameters");
            assert.ok(render.t >= 0 && render.t <= DURATION, `t ${render.t}`);
        }
        for (let i = 1; i < sent.length; ++i) {
            assert.ok(sent[i].t >= sent[i - 1].t, `t went back: ${sent.map((r) => r.t)}`);
        }
        assert.ok(sent[0].t < 1, `the first frame is at ${sent[0].t}`);
        assert.equal(sent.at(-1).t, DURATION);
        assert.notEqual(sent.at(-1).preset, "low", "the last frame is not at full quality");
        // Frames came, and they moved.
        const drawn = await page.evaluate(() => window.marion.framesDrawn);
        assert.ok(drawn - drawnBefore >= 3, `${drawn - drawnBefore} frames drawn`);
        const prints = await page.evaluate(() => window.__prints);
        assert.ok(new Set(prints).size >= 3,
            `${new Set(prints).size} different images in ${prints.length} frames`);
        console.log(`# story: ${sent.length} renders, ${prints.length} frames in ${DURATION} s`);
        const end = await pixels(page);
        const corner = (end.data[0] + end.data[1] + end.data[2]) / 3;
        assert.ok(corner > 200, `the story does not end on the nucleus preset (${corner})`);

        // Scrubbing back: the start again.
        await page.evaluate(() => window.marion.seekStory(0));
        await settle(page);
        const first = await pixels(page);
        assert.ok(changed(first, end) > 0.05, "the story's start and end look alike");

        // Stop at the end: the view goes on from the story's last preset.
        await page.evaluate(() => window.marion.seekStory(5));
        await settle(page);
        await page.locator("[data-story-stop]").click();
        await settle(page);
        assert.equal(await page.evaluate(() => window.marion.storyState), null);
        const camera = await page.evaluate(() => window.marion.camera);
        assert.ok(near(camera.eye, NUCLEUS.camera.eye, 1e-5), JSON.stringify(camera));
        assert.equal(await page.evaluate(() => window.marion.getParameter("membrane.visible")), false);
        const stopped = await pixels(page);
        assert.ok(changed(end, stopped) < 0.01, "taking the view over changed the image");
        const last = renders(log).at(-1);
        assert.equal(last.story, undefined);
        assert.ok(last.camera && last.params, "after the story the renders are the view's own");
        assert.deepEqual(problems, []);
        await context.close();
    });

    test("a presenter's frames reach the viewers that joined; they get the view back at its end",
        async () => {
            const presenter = await openPage(browser, server.url, {viewport: {width: 800, height: 500}});
            await presenter.page.locator("[data-tour-present]").click();
            await presenter.page.waitForFunction(
                () => window.marion.tourState.state === "presenting", null, {timeout: 10000 * SCALE});
            const {tour} = await tourState(presenter.page);
            assert.match(tour, /^[0-9a-f]{16}$/);
            const link = await presenter.page.locator("[data-tour-link]").inputValue();
            assert.equal(new URL(link).searchParams.get("tour"), tour);
            assert.equal(new URL(link).origin, new URL(server.url).origin);
            assert.ok(await presenter.page.locator("[data-tour-badge]").isVisible());
            await settle(presenter.page);

            // One viewer opens the link.
            const viewerContext = await browser.newContext({viewport: {width: 800, height: 500}});
            const viewer = await viewerContext.newPage();
            const viewerLog = recordSocket(viewer);
            const viewerProblems = [];
            viewer.on("pageerror", (error) => viewerProblems.push(`page error: ${error.message}`));
            await viewer.goto(link);
            await viewer.waitForFunction(() => window.marion.tourState.state === "viewing" &&
                window.marion.framesDrawn > 0, null, {timeout: FIRST_FRAME_MS});
            assert.equal((await viewer.evaluate(() => window.marion.lastFrame)).tour, tour);

            // Another joins by the field, after a wrong id; it takes JPEG
            // (?codec=jpeg), the first H.264 (this Chromium decodes it).
            const second = await openPage(browser, new URL("?codec=jpeg", server.url).href,
                {viewport: {width: 800, height: 500}});
            await second.page.locator("[data-tour-input]").fill("0123456789abcdef");
            await second.page.locator("[data-tour-join]").click();
            await second.page.waitForFunction(() => /unknown_tour/.test(window.marion.statusText),
                null, {timeout: 10000 * SCALE});
            assert.equal((await tourState(second.page)).state, "none");
            await second.page.locator("[data-tour-input]").fill(link);
            await second.page.locator("[data-tour-join]").click();
            await second.page.waitForFunction(() => window.marion.tourState.state === "viewing",
                null, {timeout: 10000 * SCALE});
            await presenter.page.waitForFunction(() => window.marion.tourState.viewers === 2, null,
                {timeout: 10000 * SCALE});
            assert.match(await presenter.page.locator("[data-tour-status]").textContent(), /2 viewers/);

            // Watching: the controls are off, the camera does not move, no renders go.
            const joinedAt = viewerLog.length;
            assert.ok(await viewer.evaluate(() => Array.from(
                document.querySelectorAll("[data-parameter], [data-view], [data-story-play]"))
                .every((e) => e.disabled)), "a control stays enabled while watching");
            assert.ok(await viewer.locator("#reset-view").isDisabled());
            assert.ok(await viewer.locator("[data-tour-badge]").isVisible());
            const viewerCamera = await viewer.evaluate(() => window.marion.camera);
            const vbox = await canvasBox(viewer);
            await viewer.mouse.move(vbox.x + vbox.width / 2, vbox.y + vbox.height / 2);
            await viewer.mouse.down();
            await viewer.mouse.move(vbox.x + vbox.width / 2 + 120, vbox.y + vbox.height / 2, {steps: 6});
            await viewer.mouse.up();
            await viewer.evaluate(() => window.marion.canvas.focus());
            await viewer.keyboard.press("ArrowLeft");
            assert.deepEqual(await viewer.evaluate(() => window.marion.camera), viewerCamera);

            // The presenter moves: both viewers draw the presenter's frame.
            const drawn = await viewer.evaluate(() => window.marion.framesDrawn);
            const box = await canvasBox(presenter.page);
            const x = box.x + box.width / 2;
            const y = box.y + box.height / 2;
            await presenter.page.mouse.move(x, y);
            await presenter.page.mouse.down();
            for (let s = 1; s <= 10; ++s) {
                await presenter.page.mouse.move(x + s * 16, y + s * 5);
                await sleep(16);
            }
            await presenter.page.mouse.up();
            await settle(presenter.page);
            await viewer.waitForFunction((n) => window.marion.framesDrawn > n, drawn,
                {timeout: 30000 * SCALE});
            await settle(viewer);
            await settle(second.page);
            await screenshot(presenter.page, "tour-presenter");
            await screenshot(viewer, "tour-viewer");
            const shown = await pixels(presenter.page);
            for (const [page, codec] of [[viewer, "h264"], [second.page, "jpeg"]]) {
                const seen = await pixels(page);
                const frame = await page.evaluate(() => window.marion.lastFrame);
                assert.equal(frame.tour, tour);
                assert.equal(frame.codec, codec);
                if (codec === "jpeg") {
                    assert.ok(changed(shown, seen) < 0.01, "a viewer does not show the presenter's JPEG");
                } else {
                    // The tour's stream: the presenter's frame coded again
                    // (video.test.mjs's floor for two codings of one render).
                    const db = psnr(shown, seen);
                    assert.ok(db >= 32, `the H.264 viewer's picture is ${db.toFixed(1)} dB from the presenter's`);
                }
            }
            // The H.264 viewer's decoder loses its place (a frame predicted
            // from nothing it has): it asks its tour for a keyframe, a join
            // with "keyframe", and shows on from the tour's next IDR.
            const keyframes = await viewer.evaluate(() => window.marion.stats.keyframes);
            await viewer.evaluate(() => {
                const display = window.marion._display;
                display.video.close();
                display.show({id: Number.MAX_SAFE_INTEGER - 1, codec: "h264", keyframe: false,
                    width: 8, height: 8, bytes: 8}, new ArrayBuffer(8));
            });
            await presenter.page.evaluate(() => window.marion.canvas.focus());
            await presenter.page.keyboard.press("ArrowRight");
            await viewer.waitForFunction((n) => window.marion.stats.keyframes > n, keyframes,
                {timeout: 30000 * SCALE});
            assert.ok(viewerLog.some(({sent}) => sent && sent.type === "tour" &&
                sent.action === "join" && sent.keyframe === true), "no join asked for a keyframe");
            assert.equal(renders(viewerLog.slice(joinedAt)).length, 0, "a viewer sent a render");

            // The presenter ends it: the viewers are told and get their view back.
            await presenter.page.locator("[data-tour-end]").click();
            for (const page of [viewer, second.page]) {
                await page.waitForFunction(() => window.marion.tourState.state === "ended", null,
                    {timeout: 10000 * SCALE});
                assert.match(await page.evaluate(() => window.marion.statusText), /ended/i);
                assert.ok(await page.evaluate(() => Array.from(
                    document.querySelectorAll("[data-parameter], [data-view]"))
                    .every((e) => !e.disabled)), "a control stays disabled after the tour");
            }
            assert.equal(await viewer.evaluate(() => new URL(location.href).searchParams.has("tour")),
                false, "the ended tour stays in the page's address");
            assert.equal((await tourState(presenter.page)).state, "none");
            assert.equal(await presenter.page.locator("[data-tour-badge]").isVisible(), false);
            await settle(viewer);
            const ownDrawn = await viewer.evaluate(() => window.marion.framesDrawn);
            await viewer.mouse.move(vbox.x + vbox.width / 2, vbox.y + vbox.height / 2);
            await viewer.mouse.down();
            await viewer.mouse.move(vbox.x + vbox.width / 2 + 120, vbox.y + vbox.height / 2, {steps: 6});
            await viewer.mouse.up();
            await settle(viewer);
            assert.notDeepEqual(await viewer.evaluate(() => window.marion.camera), viewerCamera);
            assert.ok(await viewer.evaluate(() => window.marion.framesDrawn) > ownDrawn);
            assert.equal((await viewer.evaluate(() => window.marion.lastFrame)).tour, undefined);
            assert.ok(renders(viewerLog.slice(joinedAt)).length > 0, "the viewer renders no more");

            assert.deepEqual(presenter.problems, []);
            assert.deepEqual(viewerProblems, []);
            assert.deepEqual(second.problems, []);
            await presenter.context.close();
            await viewerContext.close();
            await second.context.close();
        });

    test("after a server stop (1001) the presenter starts its tour again and its viewer rejoins",
        async () => {
            // A server of this test's own, stopped and started again on its port.
            let own = await new Server(0, ["--presets", folder]).start();
            const port = own.port;
            const viewport = {viewport: {width: 800, height: 500}};
            try {
                // The presenter's WebSockets go through a route that can hold
                // its reconnection back (each attempt closed at once), so that
                // the viewer is back first, as happens when it is faster.
                const presenterContext = await browser.newContext(viewport);
                const presenter = await presenterContext.newPage();
                const presenterUrls = [];
                let hold = false;
                await presenter.routeWebSocket(/\/ws/, (ws) => {
                    presenterUrls.push(ws.url());
                    if (hold) {
                        ws.close({code: 4000, reason: "held back by the test"});
                    } else {
                        ws.connectToServer();
                    }
                });
                const presenterProblems = [];
                presenter.on("pageerror", (error) => presenterProblems.push(error.message));
                await presenter.goto(own.url);
                await presenter.waitForFunction(() => window.marion.framesDrawn > 0, null,
                    {timeout: FIRST_FRAME_MS});
                await presenter.locator("[data-tour-present]").click();
                await presenter.waitForFunction(
                    () => window.marion.tourState.state === "presenting", null, {timeout: 10000 * SCALE});
                const {tour} = await tourState(presenter);
                // The tour's id was the client's, in the URL of its connection.
                assert.equal(new URL(presenterUrls.at(-1)).searchParams.get("tour"), tour);
                const link = await presenter.locator("[data-tour-link]").inputValue();

                const viewerContext = await browser.newContext(viewport);
                const viewer = await viewerContext.newPage();
                const viewerLog = recordSocket(viewer);
                const viewerUrls = [];
                viewer.on("websocket", (ws) => viewerUrls.push(ws.url()));
                await viewer.goto(link);
                await viewer.waitForFunction(() => window.marion.tourState.state === "viewing" &&
                    window.marion.framesDrawn > 0, null, {timeout: FIRST_FRAME_MS});
                assert.deepEqual(viewerUrls.map((u) => new URL(u).searchParams.get("tour")), [tour],
                    "the viewer's page connects once, straight to the tour's URL");

                // The server stops: both are closed with 1001 and wait to reconnect.
                hold = true;
                const closedAt = viewerLog.length;
                await own.stop();
                await viewer.waitForFunction(() => window.marion.tourState.state === "joining", null,
                    {timeout: 10000 * SCALE});
                await presenter.waitForFunction((id) => window.marion.tourState.state === "starting" &&
                    window.marion.tourState.tour === id, tour, {timeout: 10000 * SCALE});
                assert.ok(await presenter.locator("[data-tour-link]").isVisible(),
                    "the link is hidden while the presenter reconnects");

                // Another server on the port: the viewer is back first and waits.
                own = await new Server(port, ["--presets", folder]).start();
                const refused = () => viewerLog.slice(closedAt).some((e) => e.received &&
                    e.received.type === "error" && e.received.code === "unknown_tour");
                for (const deadline = Date.now() + 30000 * SCALE; !refused();) {
                    assert.ok(Date.now() < deadline, "the viewer did not come back before the presenter");
                    await sleep(100);
                }
                assert.equal((await tourState(viewer)).state, "joining");
                assert.match(await viewer.evaluate(() => window.marion.statusText),
                    /waiting for the presenter/i);

                // The presenter is let through: the same tour again, the viewer in it.
                hold = false;
                await presenter.waitForFunction((id) => window.marion.tourState.state === "presenting" &&
                    window.marion.tourState.tour === id, tour, {timeout: 30000 * SCALE});
                await viewer.waitForFunction(() => window.marion.tourState.state === "viewing", null,
                    {timeout: 30000 * SCALE});
                const joins = viewerLog.slice(closedAt).filter((e) => e.sent && e.sent.type === "tour");
                assert.ok(joins.length >= 2 && joins.every((e) => e.sent.action === "join" &&
                    e.sent.tour === tour), JSON.stringify(joins));
                await presenter.waitForFunction(() => window.marion.tourState.viewers === 1, null,
                    {timeout: 10000 * SCALE});

                // Its frames reach the viewer again.
                const drawn = await viewer.evaluate(() => window.marion.framesDrawn);
                const box = await canvasBox(presenter);
                await presenter.mouse.move(box.x + box.width / 2, box.y + box.height / 2);
                await presenter.mouse.down();
                await presenter.mouse.move(box.x + box.width / 2 + 100, box.y + box.height / 2,
                    {steps: 5});
                await presenter.mouse.up();
                await viewer.waitForFunction((n) => window.marion.framesDrawn > n, drawn,
                    {timeout: 30000 * SCALE});
                assert.equal((await viewer.evaluate(() => window.marion.lastFrame)).tour, tour);
                assert.equal(renders(viewerLog.slice(closedAt)).length, 0, "a viewer sent a render");
                assert.deepEqual(presenterProblems, []);
                await presenterContext.close();
                await viewerContext.close();
            } finally {
                await own.stop();
            }
        });

    test("a reload of the presenter's page presents its tour again; its viewer stays", async () => {
        const viewport = {viewport: {width: 800, height: 500}};
        const presenter = await openPage(browser, server.url, viewport);
        const presenterLog = recordSocket(presenter.page);
        await presenter.page.locator("[data-tour-present]").click();
        await presenter.page.waitForFunction(
            () => window.marion.tourState.state === "presenting", null, {timeout: 10000 * SCALE});
        const {tour} = await tourState(presenter.page);
        const start = presenterLog.find((e) => e.sent && e.sent.type === "tour").sent;
        assert.equal(tourIdOfKey(start.key), tour, "the id is not the key's");
        const link = await presenter.page.locator("[data-tour-link]").inputValue();
        assert.ok(!link.includes(start.key), "the key is in the link");

        const viewerContext = await browser.newContext(viewport);
        const viewer = await viewerContext.newPage();
        const viewerLog = recordSocket(viewer);
        await viewer.goto(link);
        await viewer.waitForFunction(() => window.marion.tourState.state === "viewing" &&
            window.marion.framesDrawn > 0, null, {timeout: FIRST_FRAME_MS});
        const joinedAt = viewerLog.length;

        await presenter.page.reload();
        await presenter.page.waitForFunction((id) => window.marion.tourState.state === "presenting" &&
            window.marion.tourState.tour === id, tour, {timeout: 30000 * SCALE});
        const actions = () => viewerLog.slice(joinedAt).filter((e) => e.received &&
            e.received.type === "tour").map((e) => e.received.action);
        // The old page's connection closes (1001) as it unloads: the tour
        // waits, then resumes (had it not closed yet, the key takes over).
        if (actions().length > 0) {
            await viewer.waitForFunction(() => /presenter is back/i.test(window.marion.statusText),
                null, {timeout: 10000 * SCALE});
        }
        assert.ok(["", "waiting,resumed"].includes(actions().join()), actions().join());
        assert.equal((await tourState(viewer)).state, "viewing");
        assert.equal(viewerLog.slice(joinedAt).filter((e) => e.sent && e.sent.type === "tour" &&
            e.sent.action !== "join").length, 0, "the viewer left or started");
        const drawn = await viewer.evaluate(() => window.marion.framesDrawn);
        const box = await canvasBox(presenter.page);
        await presenter.page.mouse.move(box.x + box.width / 2, box.y + box.height / 2);
        await presenter.page.mouse.down();
        await presenter.page.mouse.move(box.x + box.width / 2 + 80, box.y + box.height / 2, {steps: 4});
        await presenter.page.mouse.up();
        await viewer.waitForFunction((n) => window.marion.framesDrawn > n, drawn,
            {timeout: 30000 * SCALE});

        // Ended: the key goes, and a reload presents nothing.
        await presenter.page.locator("[data-tour-end]").click();
        assert.equal(await presenter.page.evaluate(() => sessionStorage.length), 0);
        await viewer.waitForFunction(() => window.marion.tourState.state === "ended", null,
            {timeout: 10000 * SCALE});
        assert.deepEqual(presenter.problems, []);
        await presenter.context.close();
        await viewerContext.close();
    });

    test("iPhone 13: views, story player and tour keep to 44 px and the screen", async () => {
        const {context, page, problems} = await openPage(browser, server.url,
            {...devices["iPhone 13"]});
        const fits = async () => {
            const [scrollWidth, clientWidth] = await page.evaluate(() => [
                document.documentElement.scrollWidth, document.documentElement.clientWidth]);
            assert.ok(scrollWidth <= clientWidth,
                `the page is ${scrollWidth} px wide on ${clientWidth}`);
        };
        await fits();
        await page.locator("#toggle-panel").tap();
        await page.locator("[data-view=nucleus]").waitFor({state: "visible"});
        assert.ok(await page.locator("[data-story-time]").isVisible());
        assert.deepEqual(await smallTargets(page), []);
        await fits();
        await screenshot(page, "iPhone-13-views");

        await page.locator("[data-tour-present]").tap();
        await page.waitForFunction(() => window.marion.tourState.state === "presenting", null,
            {timeout: 10000 * SCALE});
        await page.locator("[data-tour-link]").waitFor({state: "visible"});
        assert.deepEqual(await smallTargets(page), []);
        await fits();
        await screenshot(page, "iPhone-13-presenting");
        await page.locator("[data-tour-end]").tap();
        await page.waitForFunction(() => window.marion.tourState.state === "none", null,
            {timeout: 10000 * SCALE});
        await page.locator("#close-panel").tap();
        // The badge left with the tour; the view's own overlay buttons fit too.
        assert.equal(await page.locator("[data-tour-badge]").isVisible(), false);
        assert.deepEqual(await smallTargets(page), []);
        assert.deepEqual(problems, []);
        await context.close();
    });
});
