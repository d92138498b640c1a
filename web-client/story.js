// story.js: the story player's clock (docs/stories.md). A story is the
// server's to evaluate: a render names it and a time t, and the server
// interpolates every parameter and the camera. The client only keeps the
// time: playing, paused or being scrubbed, from 0 to the story's duration,
// looping or stopping at the end. It also knows which of the story's presets
// is in force at t, so that a view taken over mid-story can go on from it.
// No DOM: playback.js asks for the frames, the panel (views.js) shows the
// controls.

const EASINGS = new Set(["linear", "ease-in", "ease-out", "ease-in-out", "step"]);

/**
 * @typedef {object} StoryStep
 * @property {string} preset
 * @property {number} transition  seconds from the step before (ignored on the first)
 * @property {string} easing      linear | ease-in | ease-out | ease-in-out | step
 * @property {number} hold        seconds the preset is held after the transition
 *
 * @typedef {object} StoryInfo  a story of the welcome's `stories`
 * @property {string} name
 * @property {number} duration
 * @property {StoryStep[]} steps
 *
 * @typedef {object} StoryState
 * @property {string} story    its name
 * @property {number} t        seconds into it
 * @property {number} duration
 * @property {boolean} playing
 * @property {boolean} loop
 */

/** The eased fraction of u in [0, 1], as pipeline/scene/src/Story.cpp computes it. */
export function ease(easing, u) {
    const x = Math.min(1, Math.max(0, Number.isFinite(u) ? u : 0));
    switch (easing) {
    case "linear": return x;
    case "ease-in": return x * x * x;
    case "ease-out": return 1 - (1 - x) ** 3;
    case "step": return x < 1 ? 0 : 1;
    default: return x * x * x * (x * (x * 6 - 15) + 10); // ease-in-out: smootherstep
    }
}

/** Whether a story of a welcome or `views` message is usable here. */
export function isValidStory(story) {
    return Boolean(story) && typeof story.name === "string" && story.name !== "" &&
        Number.isFinite(story.duration) && story.duration >= 0 &&
        Array.isArray(story.steps) && story.steps.length > 0 &&
        story.steps.every((s) => s && typeof s.preset === "string");
}

/**
 * The name of the preset the story shows, or is closest to, at t: the step
 * held, or during a transition the preset on the nearer side of its eased
 * half-way point (a zero-length transition is a cut: the later step wins).
 * @param {StoryInfo} story
 * @param {number} t
 * @returns {string|null}
 */
export function presetAt(story, t) {
    if (!isValidStory(story)) {
        return null;
    }
    const time = Math.min(story.duration, Math.max(0, Number.isFinite(t) ? t : 0));
    let start = 0;
    let step = 0;
    const starts = story.steps.map((s, i) => {
        const here = start;
        start += (i === 0 ? 0 : positive(s.transition)) + positive(s.hold);
        return here;
    });
    for (let i = 0; i < starts.length; ++i) {
        if (starts[i] <= time) {
            step = i;
        }
    }
    const current = story.steps[step];
    const transition = step === 0 ? 0 : positive(current.transition);
    const into = time - starts[step];
    if (step === 0 || into >= transition) {
        return current.preset;
    }
    const easing = EASINGS.has(current.easing) ? current.easing : "ease-in-out";
    return ease(easing, into / transition) < 0.5 ? story.steps[step - 1].preset : current.preset;
}

function positive(value) {
    return Number.isFinite(value) && value > 0 ? value : 0;
}

/**
 * The clock of the story being shown. While playing, `now()` runs with the
 * wall clock from where play() or the last seek() put it; the view asks for
 * a frame at `now()` each time the one before has been answered, so playback
 * goes as fast as frames come and never queues them.
 */
export class StoryPlayer {
    constructor() {
        /** @type {StoryInfo|null} */ this.story = null;
        this._t = 0;
        this._playing = false;
        this._loop = false;
        this._startedAt = 0;  // performance.now() when t was _t while playing
    }

    /** Whether a story is being shown (playing or paused on a frame). */
    get active() {
        return this.story !== null;
    }

    get playing() {
        return this._playing;
    }

    get loop() {
        return this._loop;
    }

    set loop(value) {
        this._loop = Boolean(value);
    }

    get duration() {
        return this.story ? this.story.duration : 0;
    }

    /** @returns {StoryState|null} */
    get state() {
        if (!this.story) {
            return null;
        }
        return {story: this.story.name, t: this.now(), duration: this.story.duration,
            playing: this._playing, loop: this._loop};
    }

    /**
     * Shows a story from `from` seconds, playing or not.
     * @param {StoryInfo} story
     * @param {{from?: number, playing?: boolean, loop?: boolean}} [options]
     */
    open(story, options = {}) {
        this.story = story;
        if (options.loop !== undefined) {
            this._loop = Boolean(options.loop);
        }
        this._t = this._clamp(options.from);
        this._playing = false;
        if (options.playing) {
            this.play();
        }
    }

    /** Plays on from the time shown; from the start when it is at the end. */
    play() {
        if (!this.story) {
            return;
        }
        if (this._t >= this.story.duration) {
            this._t = 0;
        }
        this._playing = true;
        this._startedAt = performance.now();
    }

    /** Stops the clock where it is. */
    pause() {
        this._t = this.now();
        this._playing = false;
    }

    /** Moves the clock to t (clamped to the story); playing goes on from there. */
    seek(t) {
        this._t = this._clamp(t);
        this._startedAt = performance.now();
    }

    /** Replaces the story (a `views` message), keeping the time where it still fits. */
    update(story) {
        const t = this.now();
        this.story = story;
        this._t = this._clamp(t);
        this._startedAt = performance.now();
    }

    /** Shows no story any more. */
    close() {
        this.story = null;
        this._playing = false;
        this._t = 0;
    }

    /**
     * The time to show now: while playing, the wall clock since play() or
     * seek(), wrapped round when looping, else held at the end.
     */
    now(at = performance.now()) {
        if (!this.story) {
            return 0;
        }
        if (!this._playing) {
            return this._t;
        }
        const duration = this.story.duration;
        const t = this._t + Math.max(0, at - this._startedAt) / 1000;
        if (t < duration) {
            return t;
        }
        return this._loop && duration > 0 ? t % duration : duration;
    }

    /** True when playing without looping has reached the end (the last frame is due). */
    get atEnd() {
        return Boolean(this.story) && this._playing && !this._loop &&
            this.now() >= this.story.duration;
    }

    /** The preset in force at the time shown (see presetAt). */
    presetNow() {
        return this.story ? presetAt(this.story, this.now()) : null;
    }

    _clamp(t) {
        const duration = this.story ? this.story.duration : 0;
        return Math.min(duration, Math.max(0, Number.isFinite(t) ? t : 0));
    }
}
