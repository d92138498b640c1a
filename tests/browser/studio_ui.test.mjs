// The illustrator's studio (web-client/studio.js, ?studio) in a real browser
// against a real marion-server with a presets folder and an author token, on
// a desktop and on an iPad: the author gives the token, saves three views
// (each a camera and a parameter of its own), builds a story of them with
// the editor (steps added, one moved by dragging its handle with the mouse
// or a finger and one by its buttons, a transition made longer), scrubs the
// unsaved story to the middle of a transition and sees a picture between
// the two presets there, saves it; the server holds what was built, and a
// second browser context without the studio lists the story and plays it
// by name. On the desktop the story is exported: the server's render job
// finishes, the page offers the MP4, and ffprobe finds the story's frame
// count and duration in it.
//
//   MARION_SERVER=build/release/server/marion-server node --test tests/browser/studio_ui.test.mjs

import assert from "node:assert/strict";
import {execFileSync} from "node:child_process";
import fs from "node:fs";
import path from "node:path";
import {after, before, describe, test} from "node:test";

import {chromium, devices} from "playwright-core";

import {CHROMIUM, FIRST_FRAME_MS, LAUNCH_ARGS, SCALE, Server, changed, gesture, openPage,
    pixels, screenshot, settle, sleep} from "./harness.mjs";

const TOKEN = "studio-browser-test-token";

// Three views the author makes: the camera moved and one parameter each.
const VIEWS = [
    {suffix: "wide", camera: {eye: [0, -34, 10], target: [0, 0, 0], up: [0, 0, 1]},
        parameter: ["effects.fog", 0]},
    {suffix: "side", camera: {eye: [30, 0, 4], target: [0, 0, 0], up: [0, 0, 1]},
        parameter: ["membrane.visible", false]},
    {suffix: "top", camera: {eye: [0, -4, 30], target: [0, 0, 0], up: [0, 0, 1]},
        parameter: ["effects.background", "#ffffff"]},
];

const PROFILES = [
    {name: "desktop", options: {viewport: {width: 1280, height: 800}}, touch: false},
    // The tablet's layout and touch at one device pixel per CSS pixel: its
    // device pixels (1620 x 2160, four times the renders' cost) are
    // web_client.test.mjs's.
    {name: "ipad", options: {...devices["iPad (gen 7)"], deviceScaleFactor: 1}, touch: true},
];

/** The canvas scaled down to 240 pixels wide: a frame's million numbers and
 *  more are too many to compare at every look. */
function smallPixels(page) {
    return pixels(page, 240);
}

/** Every render a page sends, from its own WebSocket. */
function recordRenders(page) {
    const sent = [];
    page.on("websocket", (ws) => ws.on("framesent", ({payload}) => {
        if (typeof payload === "string") {
            const message = JSON.parse(payload);
            if (message.type === "render") {
                sent.push(message);
            }
        }
    }));
    return sent;
}

// A page whose renders are recorded from its first connection on.
async function openRecorded(browser, url, options) {
    let sent = null;
    const opened = await openPage(browser, url, options, (page) => {
        sent = recordRenders(page);
    });
    return {...opened, sent};
}

async function statusText(page) {
    return page.locator("[data-studio-status]").textContent();
}

async function waitForStatus(page, pattern) {
    await page.waitForFunction((source) => new RegExp(source).test(
        document.querySelector("[data-studio-status]").textContent), pattern.source,
    {timeout: 30000});
}

// Sets a range input as a finger or mouse letting go would: input, then change.
async function scrubTo(page, t) {
    await page.locator("[data-studio-time]").evaluate((input, value) => {
        input.value = String(value);
        input.dispatchEvent(new Event("input", {bubbles: true}));
        input.dispatchEvent(new Event("change", {bubbles: true}));
    }, t);
}

async function presetOrder(page) {
    return page.locator("[data-studio-step] [data-studio-step-preset]").evaluateAll(
        (selects) => selects.map((s) => s.value));
}

describe("the studio against marion-server --presets with an author token", () => {
    let server;
    let browser;
    let folder;

    before(async () => {
        folder = fs.mkdtempSync(path.join(fs.realpathSync("/tmp"), "marion-studio-presets-"));
        process.env.MARION_AUTHOR_TOKEN = TOKEN;
        server = await new Server(0, ["--presets", folder, "--watch-presets", "0"]).start();
        delete process.env.MARION_AUTHOR_TOKEN;
        browser = await chromium.launch({executablePath: CHROMIUM, headless: true, args: LAUNCH_ARGS});
    });

    after(async () => {
        await browser?.close();
        await server?.stop();
        if (folder) {
            fs.rmSync(folder, {recursive: true, force: true});
        }
    });

    for (const profile of PROFILES) {
        test(`${profile.name}: three views, a story of them scrubbed unsaved, saved, ` +
             "and played elsewhere", async () => {
            const names = VIEWS.map((v) => `${profile.name}-${v.suffix}`);
            const story = `${profile.name} tour`;
            const {context, page, problems, sent} = await openRecorded(browser,
                `${server.url}/?studio`, profile.options);
            if (profile.touch) {
                // The side panel is a drawer on a narrow screen: open it.
                const drawer = page.locator("#toggle-panel");
                if (await drawer.isVisible()) {
                    await drawer.click();
                }
            }

            // The token, then three views saved from the view as the author set it.
            await page.locator("[data-studio-token]").fill(TOKEN);
            await page.locator("[data-studio-use-token]").click();
            await waitForStatus(page, /Signed in/);
            const images = [];
            for (const [i, view] of VIEWS.entries()) {
                await page.evaluate(([camera, [name, value]]) => {
                    window.marion.setCamera(camera);
                    window.marion.setParameter(name, value);
                }, [view.camera, view.parameter]);
                await settle(page);
                images.push(await smallPixels(page));
                await page.locator("[data-studio-preset-name]").fill(names[i]);
                await page.locator("[data-studio-save-view]").click();
                await page.locator(`[data-studio-preset="${names[i]}"]`).waitFor({timeout: 30000});
                await page.evaluate(() => window.marion.resetParameters());
            }
            assert.ok(changed(images[0], images[1]) > 0.05, "the first two views look alike");
            assert.match(await statusText(page), /Saved the view/);

            // The story: three steps, the last moved first by dragging, then
            // back down by its button, and the second transition longer.
            for (const name of names) {
                await page.locator("[data-studio-add-preset]").selectOption(name);
                await page.locator("[data-studio-add-step]").click();
            }
            assert.deepEqual(await presetOrder(page), names);
            const handles = page.locator("[data-studio-handle]");
            const from = await handles.nth(2).boundingBox();
            const to = await handles.nth(0).boundingBox();
            const start = [from.x + from.width / 2, from.y + from.height / 2];
            const end = [to.x + to.width / 2, to.y + to.height / 4];
            if (profile.touch) {
                await gesture(page, [start], [end], 10);
            } else {
                await page.mouse.move(...start);
                await page.mouse.down();
                for (let s = 1; s <= 10; ++s) {
                    await page.mouse.move(start[0] + (end[0] - start[0]) * s / 10,
                        start[1] + (end[1] - start[1]) * s / 10);
                    await sleep(16);
                }
                await page.mouse.up();
            }
            assert.deepEqual(await presetOrder(page), [names[2], names[0], names[1]]);
            await page.locator("[data-studio-step='0'] [data-studio-step-down]").click();
            await page.locator("[data-studio-step='1'] [data-studio-step-down]").click();
            assert.deepEqual(await presetOrder(page), names);
            const transition = page.locator("[data-studio-step='1'] [data-studio-step-transition]");
            await transition.fill("4");
            await transition.dispatchEvent("change");
            await page.locator("[data-studio-step='1'] [data-studio-step-easing]").selectOption("linear");
            const draft = await page.evaluate(() => window.marion.studio.draft.toJSON());
            assert.deepEqual(draft.steps.map((s) => [s.preset, s.transition, s.easing, s.hold]), [
                [names[0], 2, "ease-in-out", 1], [names[1], 4, "linear", 1],
                [names[2], 2, "ease-in-out", 1]]);

            // Scrubbed unsaved to the middle of the 4 s transition (t = 1 + 2):
            // the server renders the draft, and the picture is neither end's.
            await scrubTo(page, 3);
            await settle(page);
            const middle = await smallPixels(page);
            const last = sent.at(-1);
            assert.equal(typeof last.story, "object", JSON.stringify(last));
            assert.equal(last.story.steps.length, 3);
            assert.equal(last.t, 3);
            assert.ok(changed(middle, images[0]) > 0.02, "the middle looks like the first view");
            assert.ok(changed(middle, images[1]) > 0.02, "the middle looks like the second view");
            await screenshot(page, `studio-${profile.name}-middle`);
            // At the start of the transition: the first view's picture.
            await scrubTo(page, 1);
            await settle(page);
            assert.ok(changed(await smallPixels(page), images[0]) < 0.02,
                "t = 1 is not the first view");

            // Saved: the server holds exactly the draft.
            await page.locator("[data-studio-story-name]").fill(story);
            await page.locator("[data-studio-save-story]").click();
            await waitForStatus(page, /Saved the story/);
            const saved = await (await fetch(`${server.url}/api/stories/${encodeURIComponent(story)}`,
                {headers: {Authorization: `Bearer ${TOKEN}`}})).json();
            assert.equal(saved.name, story);
            assert.deepEqual(saved.steps, draft.steps);
            assert.match(await page.locator("[data-studio-clock]").textContent(), /\/ 9\.0 s$/);
            // Played by name now, from the server's copy: the draft's picture at
            // t = 3, each shown the same way (paused there, at full quality).
            await scrubTo(page, 3);
            await settle(page);
            const drafted = await smallPixels(page);
            await page.evaluate((name) => {
                window.marion.playStory(name, {from: 3});
                window.marion.pauseStory();
                window.marion.seekStory(3);
            }, story);
            await settle(page);
            assert.equal(sent.at(-1).story, story);
            assert.equal(sent.at(-1).t, 3);
            const named = await smallPixels(page);
            if (changed(named, drafted) >= 0.02) {
                await screenshot(page, `studio-${profile.name}-named`);
            }
            assert.ok(changed(named, drafted) < 0.02,
                `the saved story at t = 3 is not the draft's picture there ` +
                `(${changed(named, drafted).toFixed(3)} of the pixels differ)`);
            // Exported: a render job of the saved story, 10 fps at 320 x 180
            // (tapped on the tablet).
            await page.locator("[data-studio-export-width]").fill("320");
            await page.locator("[data-studio-export-height]").fill("180");
            await page.locator("[data-studio-export-fps]").fill("10");
            const exportButton = page.locator("[data-studio-export]");
            await (profile.touch ? exportButton.tap() : exportButton.click());
            await page.locator("[data-studio-download]").waitFor({timeout: 300000 * SCALE});
            const job = await page.evaluate(() => window.marion.studio.job);
            assert.equal(job.state, "done");
            assert.equal(job.frames, 91); // floor(9 s x 10) + 1, as marion-render --story
            const video = Buffer.from(await (await fetch(
                `${server.url}/api/render-jobs/${job.id}/video`,
                {headers: {Authorization: `Bearer ${TOKEN}`}})).arrayBuffer());
            assert.equal(String(video.length),
                await page.locator("[data-studio-download]").getAttribute("data-bytes"));
            const file = path.join(folder, "export.mp4.probe");
            fs.writeFileSync(file, video);
            const probe = JSON.parse(execFileSync("ffprobe", ["-v", "error", "-count_frames",
                "-select_streams", "v:0", "-show_entries",
                "stream=width,height,nb_read_frames:format=duration", "-of", "json", file],
            {encoding: "utf8"}));
            fs.rmSync(file);
            assert.equal(Number(probe.streams[0].nb_read_frames), 91);
            assert.deepEqual([probe.streams[0].width, probe.streams[0].height], [320, 180]);
            assert.ok(Math.abs(Number(probe.format.duration) - 9.1) < 0.06,
                `duration ${probe.format.duration}`);
            assert.deepEqual(problems, []);

            // Elsewhere, with no studio: the story is listed and plays by name.
            const other = await openRecorded(browser, server.url, profile.options);
            const otherSent = other.sent;
            const listed = await other.page.evaluate(() => window.marion.stories);
            const entry = listed.find((s) => s.name === story);
            assert.ok(entry, `the story is not listed: ${JSON.stringify(listed)}`);
            assert.equal(entry.duration, 9);
            const still = await smallPixels(other.page);
            // A portrait tablet folds the controls away too: open them.
            const otherDrawer = other.page.locator("#toggle-panel");
            if (await otherDrawer.isVisible()) {
                await otherDrawer.click();
            }
            await other.page.locator("[data-story-select]").selectOption(story);
            await other.page.locator("[data-story-play]").click();
            await other.page.waitForFunction((n) => window.marion.framesDrawn > n + 2,
                await other.page.evaluate(() => window.marion.framesDrawn), {timeout: FIRST_FRAME_MS});
            await other.page.evaluate(() => window.marion.seekStory(3));
            await other.page.evaluate(() => window.marion.pauseStory());
            await settle(other.page);
            assert.ok(otherSent.some((r) => r.story === story), "no render named the story");
            assert.ok(changed(await smallPixels(other.page), still) > 0.02, "playing changed nothing");
            assert.deepEqual(other.problems, []);
            await other.context.close();
            await context.close();
        });
    }

    test("two authors editing one story: the later save gets 412, nothing is lost, " +
         "and Revert loads the other's version to redo the change on", async () => {
        const headers = {Authorization: `Bearer ${TOKEN}`, "Content-Type": "application/json"};
        const api = (kind, name) => `${server.url}/api/${kind}/${encodeURIComponent(name)}`;
        for (const [i, view] of VIEWS.slice(0, 2).entries()) {
            const response = await fetch(api("views", `shared-${i}`), {method: "PUT", headers,
                body: JSON.stringify({name: `shared-${i}`, camera: view.camera, parameters: {}})});
            assert.equal(response.status, 201, await response.text());
        }
        const story = "shared story";
        const created = await fetch(api("stories", story), {method: "PUT", headers,
            body: JSON.stringify({name: story, steps: [{preset: "shared-0", hold: 1},
                {preset: "shared-1", transition: 2, hold: 1}]})});
        assert.equal(created.status, 201, await created.text());

        const desktop = PROFILES[0].options;
        const authors = [];
        for (let i = 0; i < 2; ++i) {
            const author = await openPage(browser, `${server.url}/?studio`, desktop);
            const page = author.page;
            await page.locator("[data-studio-token]").fill(TOKEN);
            await page.locator("[data-studio-use-token]").click();
            await waitForStatus(page, /Signed in/);
            await page.locator("[data-studio-story-select]").selectOption(story);
            await page.locator("[data-studio-step='1']").waitFor();
            authors.push(author);
        }
        const setField = async (page, step, field, value) => {
            const input = page.locator(`[data-studio-step='${step}'] [data-studio-step-${field}]`);
            await input.fill(String(value));
            await input.dispatchEvent("change");
        };
        const stored = async () => (await (await fetch(api("stories", story), {headers})).json()).steps;

        // Both read version 1; the first saves a longer transition.
        const [first, second] = authors.map((a) => a.page);
        await setField(first, 1, "transition", 3);
        await first.locator("[data-studio-save-story]").click();
        await waitForStatus(first, /Saved the story/);
        // The second saves a longer hold over the version it read: refused,
        // the first's change stays on the server and the second's in its editor.
        await setField(second, 1, "hold", 5);
        await second.locator("[data-studio-save-story]").click();
        await waitForStatus(second, /Revert/);
        assert.equal(await second.locator("[data-studio-status]").getAttribute("data-level"),
            "error");
        assert.deepEqual((await stored())[1], {preset: "shared-1", transition: 3,
            easing: "ease-in-out", hold: 1});
        assert.equal(await second.locator("[data-studio-step='1'] [data-studio-step-hold]")
            .inputValue(), "5");
        // Revert (pressed twice: it discards the unsaved edit) loads the
        // first's version; the change redone on it saves, and both are kept.
        const revert = second.locator("[data-studio-revert-story]");
        await revert.click();
        assert.equal(await revert.textContent(), "Discard?");
        await revert.click();
        await second.waitForFunction(() => document.querySelector(
            "[data-studio-step='1'] [data-studio-step-transition]")?.value === "3");
        await setField(second, 1, "hold", 5);
        await second.locator("[data-studio-save-story]").click();
        await waitForStatus(second, /Saved the story/);
        assert.deepEqual((await stored())[1], {preset: "shared-1", transition: 3,
            easing: "ease-in-out", hold: 5});
        for (const author of authors) {
            // Chromium logs the refused save's response itself; nothing else.
            assert.deepEqual(author.problems.filter((p) => !/status of 412/.test(p)), []);
            await author.context.close();
        }
    });
});
