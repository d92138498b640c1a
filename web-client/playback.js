// playback.js: a story played through the view's renders (docs/stories.md).
// The clock is story.js's StoryPlayer; this paces the frames: while the
// story plays, a frame at the clock's time is asked for each time the one
// before has been answered (at most one render in flight, none pending, the
// rate limit kept), at the low preset; at the end it pauses (or, with loop,
// starts again) and asks for the last frame at full quality. The scrubber
// follows the same rule and renders at full quality when let go, playing on
// where the story played before. The view (marion.js) sends the renders.

import {StoryPlayer} from "./story.js";

const TICK_MS = 40; // a playing story looks for a free moment this often

/**
 * @typedef {object} PlaybackCallbacks  exceptions thrown from the clock's
 *     tick are caught and reported with console.warn
 * @property {() => boolean} canRequest   nothing in flight, pending or being retried
 * @property {() => void} request         ask for the frame at the clock's time, fast
 * @property {() => void} requestFinal    ask for it at full quality
 * @property {() => void} interacted      a fast frame now, the full one once settled (scrubbing)
 * @property {(state: import("./story.js").StoryState|null) => void} progress
 *     the clock moved on
 * @property {(state: import("./story.js").StoryState|null) => void} changed
 *     a story started, paused, was moved or left (null)
 */

export class StoryPlayback {
    /** @param {PlaybackCallbacks} callbacks */
    constructor(callbacks) {
        this._callbacks = callbacks;
        this._player = new StoryPlayer();
        this._timer = 0;
        this._resumeAfterScrub = false;
        this._destroyed = false;
    }

    /** Whether a story is shown (playing or paused on a frame). */
    get active() {
        return this._player.active;
    }

    get playing() {
        return this._player.playing;
    }

    /** The name of the story shown, or null. */
    get storyName() {
        return this._player.active ? this._player.story.name : null;
    }

    /** @returns {import("./story.js").StoryState|null} */
    get state() {
        return this._player.state;
    }

    /** Whether a story starts again at its end; kept for the next story played too. */
    setLoop(loop) {
        this._player.loop = loop;
        this._changed();
    }

    /**
     * What a render of the frame at the clock's time names: {story, t}; a
     * draft (the studio's, unsaved) goes whole, {steps}, for the server to
     * evaluate as it would the saved story.
     */
    renderFields() {
        // Milliseconds are plenty, and never past the end after rounding.
        const t = Math.round(this._player.now() * 1000) / 1000;
        const story = this._player.story;
        return {story: story.draft ? {steps: story.steps} : story.name,
            t: Math.min(this._player.duration, Math.max(0, t))};
    }

    /** Whether the story shown is a draft (StoryDraft.info()). */
    get showingDraft() {
        return this._player.active && Boolean(this._player.story.draft);
    }

    /**
     * Plays a story from `from` seconds.
     * @param {import("./story.js").StoryInfo} story
     * @param {{from?: number, loop?: boolean}} [options]  loop: as before when left out
     */
    play(story, options = {}) {
        this._player.open(story, {from: options.from, loop: options.loop, playing: true});
        this._startClock();
        this._changed();
        this.tick();
    }

    /** Plays on from where the story shown is paused. */
    resume() {
        if (this._player.playing) {
            return;
        }
        this._player.play();
        this._startClock();
        this._changed();
        this.tick();
    }

    /** Pauses on the frame shown and asks for it at full quality. */
    pause() {
        if (!this._player.playing) {
            return;
        }
        this._player.pause();
        this._stopClock();
        this._changed();
        this._callbacks.requestFinal();
    }

    /**
     * Moves the clock to t seconds (clamped); playing goes on from there, a
     * paused story asks for that frame at full quality.
     * @returns {boolean} false when no story is shown
     */
    seek(t) {
        if (!this._player.active) {
            return false;
        }
        this._player.seek(t);
        this._changed();
        if (!this._player.playing) {
            this._callbacks.requestFinal();
        }
        return true;
    }

    /**
     * The scrubber moved to t in `story` (opened, paused, when another story
     * or none is shown): frames follow it fast, paused; once let go (final)
     * one at full quality, or playing on where the story played before.
     * @param {import("./story.js").StoryInfo} story
     * @param {number} t
     * @param {boolean} final
     */
    scrub(story, t, final) {
        if (story.draft && this.showingDraft) {
            this._player.update(story); // the draft as edited now
        } else if (this.storyName !== story.name || Boolean(story.draft) !== this.showingDraft) {
            this._player.open(story, {from: t});
        }
        if (this._player.playing && !final) {
            this._resumeAfterScrub = true;
            this._player.pause();
            this._stopClock();
        }
        this._player.seek(t);
        if (!final) {
            this._callbacks.interacted();
            this._callbacks.progress(this._player.state);
            return;
        }
        if (this._resumeAfterScrub) {
            this._resumeAfterScrub = false;
            this._player.play();
            this._startClock();
            this.tick();
        } else {
            this._callbacks.requestFinal();
        }
        this._changed();
    }

    /** Replaces the story shown by its new version (a `views` message), keeping the time. */
    update(story) {
        this._player.update(story);
    }

    /**
     * Leaves the story shown, if any, with no render. `adopt`, when given, is
     * called first with the story's preset in force (the frame on screen at
     * a hold, the nearer end during a transition; see presetAt), so that the
     * view can go on from it.
     * @param {((preset: string) => void)|null} [adopt]
     */
    leave(adopt = null) {
        if (!this._player.active) {
            return;
        }
        const preset = adopt ? this._player.presetNow() : null;
        this._player.close();
        this._stopClock();
        this._resumeAfterScrub = false;
        if (preset) {
            adopt(preset);
        }
        this._changed();
    }

    /**
     * While playing: when a frame may be asked for, the one at the clock's
     * time; at the end (not looping) the last one at full quality, and pause.
     * Called on the clock's tick and on every frame that comes in.
     */
    tick() {
        if (!this._player.playing || this._destroyed) {
            this._stopClock();
            return;
        }
        this._callbacks.progress(this._player.state);
        if (!this._callbacks.canRequest()) {
            return;
        }
        if (this._player.atEnd) {
            this._player.pause();
            this._stopClock();
            this._callbacks.requestFinal();
            this._changed();
            return;
        }
        this._callbacks.request();
    }

    /** Stops the clock for good. */
    destroy() {
        this._destroyed = true;
        this._stopClock();
    }

    _changed() {
        this._callbacks.changed(this._player.state);
    }

    _startClock() {
        if (!this._timer) {
            this._timer = setInterval(() => {
                try {
                    this.tick();
                } catch (error) {
                    console.warn("marion:", error);
                }
            }, TICK_MS);
        }
    }

    _stopClock() {
        clearInterval(this._timer);
        this._timer = 0;
    }
}
