// studio.js: the studio mode's "Studio" section (docs/stories.md,
// "Authoring through the server"): the author token; the view presets, each
// shown, updated from the current view, renamed or deleted, and "Save this
// view" for a new one; and the story editor: an ordered list of steps
// (preset, transition seconds, easing, hold seconds) reordered by dragging
// a step's handle (mouse, pen or touch) or by its buttons, a timeline
// scrubbed and played through the server (the view renders the draft at t
// with the same engine as a saved story), saved and loaded through the
// server; and the export: the saved story rendered to an MP4 by the server
// (a render job), its progress shown, the file downloaded when it is done.
// The view (marion.js) renders; authoring.js talks to the server;
// storydraft.js holds the story. Every control is a labelled native input
// or button with a data-studio-* attribute for tests.

import {AuthoringClient, AuthoringError, KINDS} from "./authoring.js";
import {EASINGS, StoryDraft} from "./storydraft.js";

const TOKEN_ITEM = "marion.author.token"; // this tab only, never in a link
const CONFIRM_MS = 4000;
const JOB_POLL_MS = 500;

let instances = 0;

function element(tag, className, attributes = {}) {
    const node = document.createElement(tag);
    if (className) {
        node.className = className;
    }
    for (const [name, value] of Object.entries(attributes)) {
        if (name === "text") {
            node.textContent = value;
        } else {
            node.setAttribute(name, value);
        }
    }
    return node;
}

function button(text, data, label = null) {
    const b = element("button", "marion-studio-button", {type: "button", text});
    b.setAttribute(`data-studio-${data}`, "");
    if (label) {
        b.setAttribute("aria-label", label);
    }
    return b;
}

function labelled(text, control, id) {
    const label = element("label", "marion-label", {text});
    control.id = id;
    label.htmlFor = id;
    return label;
}

function seconds(t) {
    return (Math.round(t * 10) / 10).toFixed(1);
}

/**
 * @typedef {object} StudioOptions
 * @property {string} [base]  the server's HTTP origin, default this page's
 * @property {Storage} [storage]  where the token is kept, default sessionStorage
 */

export class StudioPanel {
    /**
     * @param {HTMLElement} container  the section is appended to it
     * @param {import("./marion.js").MarionView} view
     * @param {StudioOptions} [options]
     */
    constructor(container, view, options = {}) {
        this._view = view;
        this._storage = options.storage || sessionStorage;
        this._prefix = `marion-studio-${++instances}`;
        this._client = new AuthoringClient({base: options.base, token: () => this.token});
        this._draft = new StoryDraft();
        this._loadedStory = null; // the saved story the draft started from, or null
        this._t = 0;
        this._following = 0;      // requestAnimationFrame of the playing timeline

        this.root = element("section", "marion-studio");
        const heading = element("h3", "marion-section-title", {text: "Studio", id: `${this._prefix}-title`});
        this.root.setAttribute("aria-labelledby", heading.id);
        this._status = element("p", "marion-studio-status", {role: "status", "aria-live": "polite"});
        this._status.dataset.studioStatus = "";
        this._job = null;        // the render job followed: {id, state, ...}
        this._jobTimer = 0;
        this._videoUrl = null;   // the object URL of the last video downloaded
        this.root.append(heading, this._tokenForm(), this._status, this._presetsSection(),
            this._storySection(), this._exportSection());
        container.prepend(this.root);

        this._onViews = () => this._refresh();
        view.element.addEventListener("marion-views", this._onViews);
        this._onStory = (event) => this._storyChanged(event.detail);
        view.element.addEventListener("marion-story", this._onStory);
        this._refresh();
        if (this.token) {
            this._syncVersions();
        }
    }

    /** The author token given in this tab, or null. */
    get token() {
        return this._storage.getItem(TOKEN_ITEM);
    }

    /** The render job followed last ({id, state, progress, ...}), or null. */
    get job() {
        return this._job ? structuredClone(this._job) : null;
    }

    /** The story being edited (a StoryDraft). */
    get draft() {
        return this._draft;
    }

    destroy() {
        clearTimeout(this._jobTimer);
        if (this._videoUrl) {
            URL.revokeObjectURL(this._videoUrl);
        }
        this._view.element.removeEventListener("marion-views", this._onViews);
        this._view.element.removeEventListener("marion-story", this._onStory);
        cancelAnimationFrame(this._following);
        this.root.remove();
    }

    // --- the token ----------------------------------------------------------

    _tokenForm() {
        const form = element("form", "marion-studio-token");
        this._tokenInput = element("input", "marion-studio-input",
            {type: "password", autocomplete: "off", spellcheck: "false"});
        this._tokenInput.dataset.studioToken = "";
        const use = element("button", "marion-studio-button", {type: "submit", text: "Use token"});
        use.dataset.studioUseToken = "";
        form.append(labelled("Author token", this._tokenInput, `${this._prefix}-token`),
            this._tokenInput, use);
        form.addEventListener("submit", (event) => {
            event.preventDefault();
            const token = this._tokenInput.value.trim();
            if (token) {
                this._storage.setItem(TOKEN_ITEM, token);
            } else {
                this._storage.removeItem(TOKEN_ITEM);
            }
            this._tokenInput.value = "";
            this._client.forget();
            this._syncVersions();
        });
        return form;
    }

    // The versions of every file, so that the first save of each names one.
    async _syncVersions() {
        try {
            await this._client.list(KINDS.view);
            await this._client.list(KINDS.story);
            this._say("Signed in: saves go to the server's presets folder.");
        } catch (error) {
            this._fail(error);
        }
    }

    // --- view presets -------------------------------------------------------

    _presetsSection() {
        const section = element("div", "marion-studio-presets");
        section.append(element("h4", "marion-studio-subtitle", {text: "View presets"}));
        const row = element("form", "marion-studio-row");
        this._newName = element("input", "marion-studio-input", {type: "text", maxlength: "100",
            placeholder: "name"});
        this._newName.dataset.studioPresetName = "";
        const save = element("button", "marion-studio-button", {type: "submit",
            text: "Save this view"});
        save.dataset.studioSaveView = "";
        row.append(labelled("New preset", this._newName, `${this._prefix}-preset`),
            this._newName, save);
        row.addEventListener("submit", (event) => {
            event.preventDefault();
            this._saveView(this._newName.value.trim());
        });
        this._presetList = element("ul", "marion-studio-list");
        section.append(row, this._presetList);
        return section;
    }

    _currentBody() {
        return {camera: this._view.camera, parameters: this._view.parameters};
    }

    async _saveView(name) {
        if (!name) {
            this._say("Give the preset a name.", "warn");
            return;
        }
        await this._act(async () => {
            await this._client.save(KINDS.view, name, this._currentBody(), {create: true});
            this._newName.value = "";
            this._say(`Saved the view as "${name}".`);
        });
    }

    _presetRow(preset) {
        const row = element("li", "marion-studio-item");
        row.dataset.studioPreset = preset.name;
        const name = element("span", "marion-studio-item-name", {text: preset.name});
        const show = button("Show", "show", `Show ${preset.name}`);
        show.addEventListener("click", () => this._view.showView(preset.name));
        const update = button("Update", "update", `Update ${preset.name} from the current view`);
        update.addEventListener("click", () => this._act(async () => {
            await this._client.save(KINDS.view, preset.name, this._currentBody());
            this._say(`Updated "${preset.name}" from the current view.`);
        }));
        const rename = button("Rename", "rename", `Rename ${preset.name}`);
        rename.addEventListener("click", () => this._startRename(row, preset.name));
        const remove = button("Delete", "delete", `Delete ${preset.name}`);
        this._confirming(remove, "Delete?", () => this._act(async () => {
            await this._client.remove(KINDS.view, preset.name);
            this._say(`Deleted "${preset.name}".`);
        }));
        row.append(name, show, update, rename, remove);
        return row;
    }

    _startRename(row, from) {
        const form = element("form", "marion-studio-rename");
        const input = element("input", "marion-studio-input", {type: "text", maxlength: "100",
            value: from, "aria-label": `New name for ${from}`});
        input.dataset.studioRenameTo = "";
        const ok = element("button", "marion-studio-button", {type: "submit", text: "Rename"});
        ok.dataset.studioRenameOk = "";
        const cancel = button("Cancel", "rename-cancel");
        form.append(input, ok, cancel);
        row.replaceChildren(form);
        input.select();
        cancel.addEventListener("click", () => this._refresh());
        form.addEventListener("submit", (event) => {
            event.preventDefault();
            const to = input.value.trim();
            if (to && to !== from) {
                this._rename(from, to);
            } else {
                this._refresh();
            }
        });
    }

    // A new preset of the new name, every saved story naming the old one
    // moved to it (each at the version read), then the old one deleted.
    async _rename(from, to) {
        await this._act(async () => {
            const body = await this._client.get(KINDS.view, from);
            await this._client.save(KINDS.view, to, {camera: body.camera,
                parameters: body.parameters || {}}, {create: true});
            for (const story of this._view.stories) {
                if (story.steps.some((step) => step.preset === from)) {
                    const saved = await this._client.get(KINDS.story, story.name);
                    const steps = saved.steps.map((step) =>
                        step.preset === from ? {...step, preset: to} : step);
                    await this._client.save(KINDS.story, story.name, {...saved, steps});
                }
            }
            await this._client.remove(KINDS.view, from);
            this._draft.renamePreset(from, to);
            this._say(`Renamed "${from}" to "${to}".`);
        });
    }

    // --- the story editor ---------------------------------------------------

    _storySection() {
        const section = element("div", "marion-studio-stories");
        section.append(element("h4", "marion-studio-subtitle", {text: "Story"}));

        const pick = element("div", "marion-studio-row");
        this._storySelect = element("select", "marion-studio-select");
        this._storySelect.dataset.studioStorySelect = "";
        this._storySelect.addEventListener("change", () => this._openStory(this._storySelect.value));
        pick.append(labelled("Edit", this._storySelect, `${this._prefix}-story`), this._storySelect);

        const naming = element("div", "marion-studio-row");
        this._storyName = element("input", "marion-studio-input", {type: "text", maxlength: "100",
            placeholder: "story name"});
        this._storyName.dataset.studioStoryName = "";
        this._storyName.addEventListener("input", () => {
            this._draft.name = this._storyName.value.trim();
        });
        naming.append(labelled("Name", this._storyName, `${this._prefix}-story-name`),
            this._storyName);

        this._steps = element("ol", "marion-studio-steps");
        this._steps.setAttribute("aria-label", "Steps");

        const adding = element("div", "marion-studio-row");
        this._addPreset = element("select", "marion-studio-select");
        this._addPreset.dataset.studioAddPreset = "";
        const add = button("Add step", "add-step");
        add.addEventListener("click", () => {
            if (this._addPreset.value) {
                this._edit(() => this._draft.add(this._addPreset.value));
            }
        });
        adding.append(labelled("Preset", this._addPreset, `${this._prefix}-add`),
            this._addPreset, add);

        const timeline = element("div", "marion-studio-timeline");
        this._play = button("Play", "play");
        this._play.addEventListener("click", () => this._togglePlay());
        this._time = element("input", "marion-studio-time", {type: "range", min: "0", step: "any",
            value: "0", "aria-label": "Story time"});
        this._time.dataset.studioTime = "";
        this._time.addEventListener("input", () => this._scrub(Number(this._time.value), false));
        this._time.addEventListener("change", () => this._scrub(Number(this._time.value), true));
        this._clock = element("span", "marion-studio-clock");
        this._clock.dataset.studioClock = "";
        timeline.append(this._play, this._time, this._clock);

        const actions = element("div", "marion-studio-row");
        const save = button("Save story", "save-story");
        save.addEventListener("click", () => this._saveStory());
        // Back to the story as the server holds it now: after a conflict, the
        // version another author saved meanwhile. Unsaved edits are lost, so
        // a second press confirms.
        this._revertStory = button("Revert", "revert-story", "Revert to the saved story");
        this._confirming(this._revertStory, "Discard?", () => this._openStory(this._loadedStory));
        this._deleteStory = button("Delete story", "delete-story");
        this._confirming(this._deleteStory, "Delete?", () => this._removeStory());
        actions.append(save, this._revertStory, this._deleteStory);

        section.append(pick, naming, this._steps, adding, timeline, actions);
        return section;
    }

    // The story as the server holds it now (its version too), else as the
    // last `views` message listed it; none: a new story.
    async _openStory(name) {
        cancelAnimationFrame(this._following);
        let story = name ? this._view.stories.find((s) => s.name === name) : null;
        if (story && this.token) {
            try {
                story = {...(await this._client.get(KINDS.story, name)), name};
            } catch (error) {
                this._fail(error);
            }
        }
        this._draft = story ? StoryDraft.fromStory(story) : new StoryDraft();
        this._loadedStory = story ? story.name : null;
        this._storyName.value = this._draft.name;
        this._t = 0;
        if (this._view.storyState) {
            this._view.stopStory();
        }
        this._drawSteps();
    }

    // A change of the draft: the list and timeline drawn again, the frame at
    // the time shown rendered from the new version.
    _edit(change) {
        try {
            change();
        } catch (error) {
            this._say(error.message, "warn");
        }
        this._drawSteps();
        if (this._draft.length && this._view.storyState) {
            this._scrub(Math.min(this._t, this._draft.duration), true);
        }
    }

    _drawSteps() {
        const presets = this._view.views.map((p) => p.name);
        const rows = this._draft.steps.map((step, i) => this._stepRow(step, i, presets));
        this._steps.replaceChildren(...rows);
        this._time.max = String(this._draft.duration);
        this._time.value = String(Math.min(this._t, this._draft.duration));
        this._time.disabled = this._draft.length === 0;
        this._play.disabled = this._draft.length === 0;
        this._showClock();
        this._deleteStory.disabled = this._loadedStory === null;
        this._revertStory.disabled = this._loadedStory === null;
    }

    _stepRow(step, i, presets) {
        const row = element("li", "marion-studio-step");
        row.dataset.studioStep = String(i);
        const handle = element("button", "marion-studio-handle", {type: "button", text: "⠿",
            "aria-label": `Drag step ${i + 1} to reorder`});
        handle.dataset.studioHandle = "";
        this._draggable(handle, row, i);

        const preset = element("select", "marion-studio-select", {"aria-label": `Step ${i + 1} preset`});
        preset.dataset.studioStepPreset = "";
        for (const name of new Set([...presets, step.preset])) {
            preset.append(new Option(name, name, false, name === step.preset));
        }
        preset.addEventListener("change", () => this._edit(() => this._draft.set(i, "preset", preset.value)));

        const number = (field, label) => {
            const input = element("input", "marion-studio-number", {type: "number", min: "0",
                step: "0.1", value: String(step[field]), "aria-label": `Step ${i + 1} ${label}`});
            input.setAttribute(`data-studio-step-${field}`, "");
            input.disabled = field === "transition" && i === 0; // the first step has none
            input.addEventListener("change", () => this._edit(() => this._draft.set(i, field, input.value)));
            return input;
        };
        const easing = element("select", "marion-studio-select", {"aria-label": `Step ${i + 1} easing`});
        easing.dataset.studioStepEasing = "";
        for (const name of EASINGS) {
            easing.append(new Option(name, name, false, name === step.easing));
        }
        easing.disabled = i === 0;
        easing.addEventListener("change", () => this._edit(() => this._draft.set(i, "easing", easing.value)));

        const up = button("↑", "step-up", `Move step ${i + 1} up`);
        up.disabled = i === 0;
        up.addEventListener("click", () => this._edit(() => this._draft.move(i, i - 1)));
        const down = button("↓", "step-down", `Move step ${i + 1} down`);
        down.disabled = i === this._draft.length - 1;
        down.addEventListener("click", () => this._edit(() => this._draft.move(i, i + 1)));
        const remove = button("✕", "step-remove", `Remove step ${i + 1}`);
        remove.addEventListener("click", () => this._edit(() => this._draft.remove(i)));

        // The first line: what the step shows; below, its timing and buttons.
        const timing = element("div", "marion-studio-step-timing");
        const unit = (text) => element("span", "marion-studio-unit", {text});
        const buttons = element("span", "marion-studio-step-buttons");
        buttons.append(up, down, remove);
        timing.append(unit("in"), number("transition", "transition seconds"), unit("s"), easing,
            unit("then hold"), number("hold", "hold seconds"), unit("s"), buttons);
        row.append(handle, preset, timing);
        return row;
    }

    // Drag and drop by the handle with Pointer Events (mouse, pen, touch
    // alike): the step follows the pointer over the list and lands where
    // it is let go.
    _draggable(handle, row, index) {
        handle.addEventListener("pointerdown", (event) => {
            if (event.button !== 0) {
                return;
            }
            event.preventDefault();
            handle.setPointerCapture(event.pointerId);
            row.classList.add("marion-studio-dragging");
            let target = index;
            const move = (e) => {
                target = this._indexAt(e.clientY, index);
                for (const other of this._steps.children) {
                    other.classList.toggle("marion-studio-drop",
                        Number(other.dataset.studioStep) === target && target !== index);
                }
            };
            const end = (e) => {
                handle.removeEventListener("pointermove", move);
                handle.removeEventListener("pointerup", end);
                handle.removeEventListener("pointercancel", end);
                row.classList.remove("marion-studio-dragging");
                if (e.type === "pointerup" && target !== index) {
                    this._edit(() => this._draft.move(index, target));
                } else {
                    this._drawSteps();
                }
            };
            handle.addEventListener("pointermove", move);
            handle.addEventListener("pointerup", end);
            handle.addEventListener("pointercancel", end);
        });
    }

    // The step whose row holds y (the first or last beyond the list's ends).
    _indexAt(y, fallback) {
        const rows = [...this._steps.children];
        if (!rows.length) {
            return fallback;
        }
        for (let i = 0; i < rows.length; ++i) {
            const box = rows[i].getBoundingClientRect();
            if (y < box.bottom) {
                return i;
            }
        }
        return rows.length - 1;
    }

    _scrub(t, final) {
        if (!this._draft.length) {
            return;
        }
        this._t = Math.min(this._draft.duration, Math.max(0, t));
        this._showClock();
        try {
            this._view.showDraft(this._draft.info(), {t: this._t, final});
        } catch (error) {
            this._say(error.message, "warn");
        }
    }

    _togglePlay() {
        const state = this._view.storyState;
        if (state && state.playing) {
            this._view.pauseStory();
            return;
        }
        const from = this._t >= this._draft.duration ? 0 : this._t;
        try {
            this._view.showDraft(this._draft.info(), {play: true, t: from});
        } catch (error) {
            this._say(error.message, "warn");
        }
    }

    // The view's story state changed (play, pause, left): the timeline
    // follows a playing draft frame by frame.
    _storyChanged(state) {
        cancelAnimationFrame(this._following);
        const playing = Boolean(state && state.playing);
        this._play.textContent = playing ? "Pause" : "Play";
        this._play.setAttribute("aria-pressed", String(playing));
        if (!playing) {
            if (state) {
                this._t = state.t;
                this._time.value = String(state.t);
                this._showClock();
            }
            return;
        }
        const follow = () => {
            const now = this._view.storyState;
            if (!now || !now.playing) {
                return;
            }
            this._t = now.t;
            this._time.value = String(now.t);
            this._showClock();
            this._following = requestAnimationFrame(follow);
        };
        this._following = requestAnimationFrame(follow);
    }

    _showClock() {
        const text = `${seconds(this._t)} / ${seconds(this._draft.duration)} s` +
            (this._draft.dirty ? " · unsaved" : "");
        if (this._clock.textContent !== text) {
            this._clock.textContent = text;
        }
    }

    async _saveStory() {
        const name = this._storyName.value.trim();
        if (!name) {
            this._say("Give the story a name.", "warn");
            return;
        }
        if (!this._draft.length) {
            this._say("A story needs at least one step.", "warn");
            return;
        }
        await this._act(async () => {
            const renamed = this._loadedStory !== null && this._loadedStory !== name;
            await this._client.save(KINDS.story, name, this._draft.toJSON(),
                {create: this._loadedStory !== name});
            if (renamed) {
                await this._client.remove(KINDS.story, this._loadedStory);
            }
            this._draft.name = name;
            this._draft.markSaved();
            this._loadedStory = name;
            this._say(`Saved the story "${name}" (${seconds(this._draft.duration)} s).`);
        });
        this._storySelect.value = this._loadedStory || "";
        this._drawSteps();
    }

    async _removeStory() {
        const name = this._loadedStory;
        if (name === null) {
            return;
        }
        await this._act(async () => {
            await this._client.remove(KINDS.story, name);
            this._loadedStory = null;
            this._say(`Deleted the story "${name}"; the draft is still here, unsaved.`);
        });
        this._drawSteps();
    }

    // --- export: a render job ---------------------------------------------

    _exportSection() {
        const section = element("div", "marion-studio-export");
        section.append(element("h4", "marion-studio-subtitle", {text: "Export video"}));
        const row = element("div", "marion-studio-row");
        const number = (data, value, label, min, max) => {
            const input = element("input", "marion-studio-number", {type: "number", min: String(min),
                max: String(max), step: "1", value: String(value), "aria-label": label});
            input.setAttribute(`data-studio-export-${data}`, "");
            return input;
        };
        this._exportWidth = number("width", 1280, "Video width in pixels", 16, 4096);
        this._exportHeight = number("height", 720, "Video height in pixels", 16, 4096);
        this._exportFps = number("fps", 30, "Frames per second", 1, 120);
        const times = element("span", "marion-studio-unit", {text: "×"});
        const at = element("span", "marion-studio-unit", {text: "px at"});
        const fps = element("span", "marion-studio-unit", {text: "fps"});
        row.append(this._exportWidth, times, this._exportHeight, at, this._exportFps, fps);

        const actions = element("div", "marion-studio-row");
        this._exportButton = button("Render video", "export");
        this._exportButton.addEventListener("click", () => this._startExport());
        this._exportCancel = button("Cancel", "export-cancel");
        this._exportCancel.hidden = true;
        this._exportCancel.addEventListener("click", () => this._cancelExport());
        this._exportProgress = element("progress", "marion-studio-progress",
            {max: "1", value: "0", "aria-label": "Render progress"});
        this._exportProgress.dataset.studioExportProgress = "";
        this._exportProgress.hidden = true;
        this._exportLink = element("a", "marion-studio-download", {text: "Download MP4"});
        this._exportLink.dataset.studioDownload = "";
        this._exportLink.hidden = true;
        actions.append(this._exportButton, this._exportCancel, this._exportProgress,
            this._exportLink);
        section.append(row, actions);
        return section;
    }

    async _startExport() {
        const story = this._loadedStory;
        if (story === null || this._draft.dirty) {
            this._say("Save the story first: the server renders the saved version.", "warn");
            return;
        }
        const request = {story, width: Math.round(Number(this._exportWidth.value)),
            height: Math.round(Number(this._exportHeight.value)),
            fps: Number(this._exportFps.value)};
        await this._act(async () => {
            this._job = await this._client.startRenderJob(request);
            this._exportLink.hidden = true;
            this._say(`Rendering "${story}": ${this._job.frames} frames at ` +
                `${request.width}×${request.height}, ${request.fps} fps.`);
            this._showJob();
            this._pollJob();
        });
    }

    _pollJob() {
        clearTimeout(this._jobTimer);
        this._jobTimer = setTimeout(async () => {
            if (!this._job) {
                return;
            }
            try {
                this._job = await this._client.renderJob(this._job.id);
            } catch (error) {
                this._fail(error);
                this._job = null;
                this._showJob();
                return;
            }
            this._showJob();
            if (this._job.state === "done") {
                await this._download();
            } else if (this._job.state === "failed") {
                this._say(`The video was not made: ${this._job.error}.`, "error");
            } else {
                this._pollJob();
            }
        }, JOB_POLL_MS);
    }

    async _download() {
        const job = this._job;
        await this._act(async () => {
            const blob = await this._client.renderJobVideo(job.id);
            if (this._videoUrl) {
                URL.revokeObjectURL(this._videoUrl);
            }
            this._videoUrl = URL.createObjectURL(blob);
            this._exportLink.href = this._videoUrl;
            this._exportLink.download = `${job.story}.mp4`;
            this._exportLink.dataset.bytes = String(blob.size);
            this._exportLink.hidden = false;
            this._say(`The video of "${job.story}" is ready (${(blob.size / 1e6).toFixed(1)} MB, ` +
                `${job.frames} frames).` + (job.note ? ` Note: ${job.note}.` : ""));
        });
    }

    async _cancelExport() {
        if (!this._job) {
            return;
        }
        await this._act(async () => {
            this._job = await this._client.cancelRenderJob(this._job.id);
            this._say("Cancelled the video.");
        });
    }

    _showJob() {
        const job = this._job;
        const active = Boolean(job) && (job.state === "queued" || job.state === "running");
        this._exportButton.disabled = active;
        this._exportCancel.hidden = !active;
        this._exportProgress.hidden = !job;
        this._exportProgress.value = job ? job.progress : 0;
        this.root.dataset.studioJob = job ? job.state : "";
    }

    // --- shared -------------------------------------------------------------

    // The lists as the server holds them now (the welcome, every `views`).
    _refresh() {
        const presets = this._view.views;
        this._presetList.replaceChildren(...presets.map((p) => this._presetRow(p)));
        const names = presets.map((p) => p.name);
        const chosen = this._addPreset.value;
        this._addPreset.replaceChildren(...names.map((n) => new Option(n, n, false, n === chosen)));
        const stories = this._view.stories;
        const current = this._loadedStory || "";
        this._storySelect.replaceChildren(new Option("New story", ""),
            ...stories.map((s) => new Option(s.name, s.name, false, s.name === current)));
        this._storySelect.value = current;
        this._drawSteps();
    }

    // A button that acts on a second press within CONFIRM_MS.
    _confirming(b, question, action) {
        const text = b.textContent;
        let armed = 0;
        b.addEventListener("click", () => {
            if (armed) {
                clearTimeout(armed);
                armed = 0;
                b.textContent = text;
                action();
                return;
            }
            b.textContent = question;
            armed = setTimeout(() => {
                armed = 0;
                b.textContent = text;
            }, CONFIRM_MS);
        });
    }

    async _act(work) {
        try {
            await work();
        } catch (error) {
            this._fail(error);
        }
    }

    _fail(error) {
        if (!(error instanceof AuthoringError)) {
            console.warn("marion studio:", error);
            this._say(String(error.message || error), "error");
            return;
        }
        if (error.conflict && error.kind === KINDS.story) {
            this._say(`${error.message}. Press Revert to load the version saved meanwhile, ` +
                "then redo your change there.", "error");
            return;
        }
        if (error.conflict) {
            // A preset is one camera and its parameters: knowing it changed,
            // the author may replace it on purpose with a second press.
            this._client.list(KINDS.view).catch(() => {});
            this._say(`${error.message}. Press Update again to replace that version with ` +
                "the current view.", "error");
            return;
        }
        this._say(error.message, "error");
    }

    _say(text, level = "info") {
        this._status.textContent = text;
        this._status.dataset.level = level;
    }
}
