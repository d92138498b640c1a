// The studio's model without a browser: the story draft (web-client/
// storydraft.js) keeps its steps checked, reorders them, times them as the
// server does and knows when it is unsaved; the authoring client
// (web-client/authoring.js) sends the version it read with every write and
// turns the server's refusals into errors that say which.
//
//   node --test tests/browser/studio.test.mjs

import assert from "node:assert/strict";
import {test} from "node:test";

import {AuthoringClient, AuthoringError, KINDS} from "../../web-client/authoring.js";
import {StoryDraft} from "../../web-client/storydraft.js";

test("a draft times its steps as the server does", () => {
    const draft = new StoryDraft("tour", [{preset: "a", transition: 5, hold: 1},
        {preset: "b", transition: 2, easing: "linear", hold: 1.5}]);
    // The first step's transition is not part of the story.
    assert.equal(draft.duration, 4.5);
    assert.equal(draft.startOf(1), 1);
    assert.deepEqual(draft.progressAt(2), {step: 1, u: 0.5});
    assert.equal(draft.progressAt(0.5), null);
    assert.deepEqual(draft.info(), {name: "tour", duration: 4.5, steps: draft.steps,
        draft: true, revision: 0});
    assert.deepEqual(draft.toJSON().steps[1], {preset: "b", transition: 2, easing: "linear",
        hold: 1.5});
});

test("steps are checked, reordered and renamed; the draft knows it is unsaved", () => {
    const draft = new StoryDraft("s", [{preset: "a"}]);
    assert.equal(draft.dirty, false);
    draft.add("b");
    draft.add("c", {hold: 3});
    assert.equal(draft.dirty, true);
    assert.deepEqual(draft.steps.map((s) => s.preset), ["a", "b", "c"]);
    draft.move(2, 0);
    assert.deepEqual(draft.steps.map((s) => s.preset), ["c", "a", "b"]);
    draft.move(0, 99); // clamped to the end
    assert.deepEqual(draft.steps.map((s) => s.preset), ["a", "b", "c"]);
    draft.set(1, "easing", "step");
    draft.set(1, "hold", "2.5"); // from an input's text
    assert.equal(draft.steps[1].hold, 2.5);
    assert.throws(() => draft.set(1, "hold", -1), RangeError);
    assert.throws(() => draft.set(1, "hold", "NaN"), RangeError);
    assert.throws(() => draft.set(1, "easing", "bouncy"), RangeError);
    assert.throws(() => draft.set(7, "hold", 1), RangeError);
    assert.throws(() => draft.add(""), TypeError);
    const before = draft.revision;
    draft.renamePreset("b", "bee");
    assert.ok(draft.uses("bee") && !draft.uses("b"));
    assert.ok(draft.revision > before);
    draft.markSaved();
    assert.equal(draft.dirty, false);
    draft.remove(0);
    assert.equal(draft.length, 2);
    assert.equal(draft.dirty, true);
});

// A server of one file, enough to see what the client sends.
function fakeServer() {
    const files = new Map();
    const sent = [];
    let version = 0;
    const fetch = async (url, init) => {
        const path = new URL(url).pathname;
        const headers = init.headers;
        sent.push({method: init.method, path, headers});
        const reply = (status, body, etag = null) => ({
            ok: status >= 200 && status < 300, status,
            headers: {get: (name) => (name === "ETag" ? etag : null)},
            json: async () => body,
        });
        if (headers.Authorization !== "Bearer secret") {
            return reply(403, {error: "wrong_token", message: "the author token is wrong"});
        }
        const file = files.get(path);
        if (init.method === "GET") {
            return file ? reply(200, JSON.parse(file.body), file.etag)
                : reply(404, {error: "not_found", message: "no such story"});
        }
        if (init.method === "PUT") {
            if (headers["If-None-Match"] === "*" && file) {
                return reply(412, {error: "precondition_failed", message: "already exists",
                    etag: file.etag});
            }
            if (headers["If-Match"] && headers["If-Match"] !== "*" &&
                (!file || headers["If-Match"] !== file.etag)) {
                return reply(412, {error: "precondition_failed", message: "changed since",
                    etag: file && file.etag});
            }
            const etag = `"v${++version}"`;
            files.set(path, {body: init.body, etag});
            return reply(file ? 200 : 201, {etag}, etag);
        }
        return reply(405, {error: "method_not_allowed", message: "no"});
    };
    return {fetch, sent, files};
}

test("writes send the version read, and a conflict is a 412 error naming the version", async () => {
    const server = fakeServer();
    const alice = new AuthoringClient({base: "http://studio.test", token: () => "secret",
        fetch: server.fetch});
    const bob = new AuthoringClient({base: "http://studio.test", token: () => "secret",
        fetch: server.fetch});
    await alice.save(KINDS.story, "tour", {steps: [{preset: "a"}]});
    assert.equal(server.sent[0].headers["If-None-Match"], "*");
    assert.equal(server.sent[0].path, "/api/stories/tour");
    assert.equal(JSON.parse(server.files.get("/api/stories/tour").body).name, "tour");
    // Both read version 1; Alice saves first, Bob's save is refused.
    await bob.get(KINDS.story, "tour");
    await alice.save(KINDS.story, "tour", {steps: [{preset: "b"}]});
    assert.equal(server.sent.at(-1).headers["If-Match"], '"v1"');
    await assert.rejects(bob.save(KINDS.story, "tour", {steps: [{preset: "c"}]}),
        (error) => error instanceof AuthoringError && error.conflict &&
            error.etag === '"v2"' && error.kind === "stories");
    assert.equal(JSON.parse(server.files.get("/api/stories/tour").body).steps[0].preset, "b");
    // Names are percent-encoded whole: no way out of the collection.
    await alice.save(KINDS.view, "../x/y", {camera: {}}, {create: true});
    assert.equal(server.sent.at(-1).path, "/api/views/..%2Fx%2Fy");
});

test("without a token nothing is sent; a wrong one is the server's reason", async () => {
    const server = fakeServer();
    const none = new AuthoringClient({base: "http://studio.test", token: () => null,
        fetch: server.fetch});
    await assert.rejects(none.list(KINDS.view), (error) => error.code === "no_token");
    assert.equal(server.sent.length, 0);
    const wrong = new AuthoringClient({base: "http://studio.test", token: () => "guess",
        fetch: server.fetch});
    await assert.rejects(wrong.get(KINDS.view, "a"),
        (error) => error.status === 403 && /wrong/.test(error.message));
});
