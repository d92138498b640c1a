// storydraft.js: the story the studio's editor holds (docs/stories.md): an
// ordered list of steps, each a preset with the transition into it, its
// easing and how long it is held, edited in place, reordered, and played or
// scrubbed unsaved (renders carry it whole as `story`, the server evaluates
// it with the engine of saved stories). It knows whether it differs from the
// version last saved. No DOM: studio.js shows it.

import {ease} from "./story.js";

export const EASINGS = Object.freeze(["ease-in-out", "linear", "ease-in", "ease-out", "step"]);

const DEFAULT_STEP = Object.freeze({transition: 2, easing: "ease-in-out", hold: 1});

function seconds(value, what) {
    const number = Number(value);
    if (!Number.isFinite(number) || number < 0) {
        throw new RangeError(`${what} must be a number of seconds >= 0, not ${value}`);
    }
    return number;
}

function normalized(step) {
    if (!step || typeof step.preset !== "string" || step.preset === "") {
        throw new TypeError("a step names a preset");
    }
    const easing = step.easing === undefined ? DEFAULT_STEP.easing : step.easing;
    if (!EASINGS.includes(easing)) {
        throw new RangeError(`easing must be one of ${EASINGS.join(", ")}, not ${easing}`);
    }
    return {
        preset: step.preset,
        transition: seconds(step.transition ?? 0, "transition"),
        easing,
        hold: seconds(step.hold ?? 0, "hold"),
    };
}

export class StoryDraft {
    /**
     * @param {string} name  the story's name ("" until it is given one)
     * @param {object[]} [steps]  [{preset, transition, easing, hold}]
     */
    constructor(name = "", steps = []) {
        this.name = name;
        this._steps = steps.map(normalized);
        this._saved = this._key();
        this._revision = 0;
    }

    /** A draft of a story of the welcome's or `views` message's `stories`. */
    static fromStory(story) {
        return new StoryDraft(story.name, story.steps);
    }

    /** The steps, copied. */
    get steps() {
        return this._steps.map((step) => ({...step}));
    }

    get length() {
        return this._steps.length;
    }

    /** Seconds: every hold, and every transition but the first step's. */
    get duration() {
        return this._steps.reduce((sum, step, i) => sum + (i === 0 ? 0 : step.transition) +
            step.hold, 0);
    }

    /** Seconds at which step i's transition starts (its hold, for the first). */
    startOf(i) {
        let t = 0;
        for (let k = 0; k < i; ++k) {
            t += (k === 0 ? 0 : this._steps[k].transition) + this._steps[k].hold;
        }
        return t;
    }

    /** Bumped by every change: a player showing the draft takes the new version. */
    get revision() {
        return this._revision;
    }

    /** Whether it differs from the version last saved (or loaded). */
    get dirty() {
        return this._key() !== this._saved;
    }

    /** The draft is what the server holds now. */
    markSaved() {
        this._saved = this._key();
    }

    /** Appends a step at `preset` (the defaults: 2 s ease-in-out, held 1 s). */
    add(preset, fields = {}) {
        this._steps.push(normalized({...DEFAULT_STEP, ...fields, preset}));
        this._changed();
    }

    remove(i) {
        this._check(i);
        this._steps.splice(i, 1);
        this._changed();
    }

    /** Moves step `from` to index `to` (the others keep their order). */
    move(from, to) {
        this._check(from);
        const target = Math.min(this._steps.length - 1, Math.max(0, to));
        if (target === from) {
            return;
        }
        const [step] = this._steps.splice(from, 1);
        this._steps.splice(target, 0, step);
        this._changed();
    }

    /** Sets one field of step i ("preset", "transition", "easing" or "hold"), checked. */
    set(i, field, value) {
        this._check(i);
        if (!["preset", "transition", "easing", "hold"].includes(field)) {
            throw new RangeError(`a step has no field ${field}`);
        }
        this._steps[i] = normalized({...this._steps[i], [field]: value});
        this._changed();
    }

    /** Whether a step names the preset. */
    uses(preset) {
        return this._steps.some((step) => step.preset === preset);
    }

    /** Every step at `from` moves to `to` (a preset renamed). */
    renamePreset(from, to) {
        let changed = false;
        for (const step of this._steps) {
            if (step.preset === from) {
                step.preset = to;
                changed = true;
            }
        }
        if (changed) {
            this._changed();
        }
    }

    /** The eased progress of the transition in force at t, for a timeline's marks. */
    progressAt(t) {
        for (let i = 1; i < this._steps.length; ++i) {
            const start = this.startOf(i);
            const step = this._steps[i];
            if (t >= start && t < start + step.transition) {
                return {step: i, u: ease(step.easing, (t - start) / step.transition)};
            }
        }
        return null;
    }

    /** The story's file body: {steps}; saving adds the name. */
    toJSON() {
        return {steps: this.steps};
    }

    /**
     * What the player plays: the story as `stories` lists it, marked as a
     * draft so that renders carry its steps rather than its name.
     * @returns {import("./story.js").StoryInfo & {draft: true, revision: number}}
     */
    info() {
        return {name: this.name || "draft", duration: this.duration, steps: this.steps,
            draft: true, revision: this._revision};
    }

    _check(i) {
        if (!Number.isInteger(i) || i < 0 || i >= this._steps.length) {
            throw new RangeError(`no step ${i} (the story has ${this._steps.length})`);
        }
    }

    _key() {
        return JSON.stringify(this._steps);
    }

    _changed() {
        this._revision += 1;
    }
}
