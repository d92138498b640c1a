// views.js: the "Views" section of the controls: a button for each view
// preset of the server's presets folder (welcome.view_presets, then every
// `views` message), and the story player: a story to choose, play / pause, a
// scrubber over 0..duration with the time, loop, and stop. Only the DOM: the
// view (marion.js) decides what choosing a preset or playing a story does.
// Hidden while the server lists no presets and no stories. Every control is
// a labelled native input or button; the preset buttons carry
// data-view="<name>", the player's controls data-story-* attributes.

let instances = 0;

// "side_view" → "Side view" (the data attributes keep the name itself).
function title(name) {
    const text = String(name).replace(/[_-]+/g, " ").trim() || String(name);
    return text.charAt(0).toUpperCase() + text.slice(1);
}

// Changes only what differs: the player is redrawn many times a second.
function setText(element, text) {
    if (element.textContent !== text) {
        element.textContent = text;
    }
}

function setAttribute(element, name, value) {
    if (element.getAttribute(name) !== value) {
        element.setAttribute(name, value);
    }
}

function seconds(t) {
    return `${(Math.round(t * 10) / 10).toFixed(1)}`;
}

/**
 * @typedef {object} ViewsCallbacks  exceptions are caught and reported with console.warn
 * @property {(name: string) => void} onView                a preset's button was pressed
 * @property {(story: string) => void} onPlay               play (or go on playing) this story
 * @property {() => void} onPause
 * @property {(story: string, t: number, final: boolean) => void} onSeek
 *     the scrubber moved (final: it was let go)
 * @property {(loop: boolean) => void} onLoop
 * @property {() => void} onStop                            leave the story, keeping the view
 */

export class ViewsPanel {
    /**
     * @param {HTMLElement} container  the section is appended to it
     * @param {ViewsCallbacks} callbacks
     */
    constructor(container, callbacks) {
        this._callbacks = callbacks;
        const prefix = `marion-views-${++instances}`;
        this._presets = [];
        this._stories = [];
        this._state = null;       // the StoryState shown, or null
        this._current = null;     // the preset adopted last
        this._disabled = false;
        this._scrubbing = false;

        this.root = document.createElement("section");
        this.root.className = "marion-views";
        this.root.hidden = true;
        const heading = document.createElement("h3");
        heading.className = "marion-section-title";
        heading.id = `${prefix}-title`;
        heading.textContent = "Views";
        this.root.setAttribute("aria-labelledby", heading.id);

        this._list = document.createElement("div");
        this._list.className = "marion-view-list";
        this._list.setAttribute("role", "group");
        this._list.setAttribute("aria-labelledby", heading.id);

        // The story player.
        this._player = document.createElement("div");
        this._player.className = "marion-story";
        this._player.hidden = true;
        const label = document.createElement("label");
        label.className = "marion-label";
        label.textContent = "Story";
        this._select = document.createElement("select");
        this._select.className = "marion-story-select";
        this._select.id = `${prefix}-story`;
        this._select.dataset.storySelect = "";
        label.htmlFor = this._select.id;
        this._select.addEventListener("change", () => this._selected());

        const bar = document.createElement("div");
        bar.className = "marion-story-bar";
        this._play = document.createElement("button");
        this._play.type = "button";
        this._play.className = "marion-story-play";
        this._play.dataset.storyPlay = "";
        this._play.addEventListener("click", () => {
            const name = this._select.value;
            if (this._state && this._state.playing) {
                this._call("onPause");
            } else if (name) {
                this._call("onPlay", name);
            }
        });
        this._time = document.createElement("input");
        this._time.type = "range";
        this._time.className = "marion-story-time";
        this._time.dataset.storyTime = "";
        this._time.min = "0";
        this._time.step = "any";
        this._time.setAttribute("aria-label", "Story time");
        this._time.addEventListener("input", () => {
            this._scrubbing = true;
            this._showClock(Number(this._time.value));
            this._call("onSeek", this._select.value, Number(this._time.value), false);
        });
        this._time.addEventListener("change", () => {
            this._scrubbing = false;
            this._call("onSeek", this._select.value, Number(this._time.value), true);
        });
        this._clock = document.createElement("span");
        this._clock.className = "marion-story-clock";
        this._clock.setAttribute("aria-hidden", "true");
        bar.append(this._play, this._time, this._clock);

        const options = document.createElement("div");
        options.className = "marion-story-options";
        const loop = document.createElement("label");
        loop.className = "marion-switch";
        this._loop = document.createElement("input");
        this._loop.type = "checkbox";
        this._loop.setAttribute("role", "switch");
        this._loop.dataset.storyLoop = "";
        this._loop.addEventListener("change", () => this._call("onLoop", this._loop.checked));
        const track = document.createElement("span");
        track.className = "marion-switch-track";
        track.setAttribute("aria-hidden", "true");
        const caption = document.createElement("span");
        caption.className = "marion-switch-label";
        caption.textContent = "Loop";
        loop.append(this._loop, track, caption);
        this._stop = document.createElement("button");
        this._stop.type = "button";
        this._stop.className = "marion-story-stop";
        this._stop.dataset.storyStop = "";
        this._stop.textContent = "Stop";
        this._stop.title = "Stop the story and go on from its current view";
        this._stop.addEventListener("click", () => this._call("onStop"));
        options.append(loop, this._stop);

        this._player.append(label, this._select, bar, options);
        this.root.append(heading, this._list, this._player);
        container.appendChild(this.root);
        this._render();
    }

    /**
     * The lists in force (welcome, `views`).
     * @param {Array<{name: string}>} presets
     * @param {import("./story.js").StoryInfo[]} stories
     */
    setLists(presets, stories) {
        this._presets = presets.slice();
        this._stories = stories.slice();
        const focused = document.activeElement && this._list.contains(document.activeElement)
            ? document.activeElement.dataset.view : null;
        const buttons = this._presets.map((preset) => {
            const button = document.createElement("button");
            button.type = "button";
            button.className = "marion-view-button";
            button.dataset.view = preset.name;
            button.textContent = title(preset.name);
            button.addEventListener("click", () => this._call("onView", preset.name));
            return button;
        });
        this._list.replaceChildren(...buttons);
        this._list.hidden = buttons.length === 0;

        const selected = this._state ? this._state.story : this._select.value;
        this._select.replaceChildren(...this._stories.map((story) => {
            const option = document.createElement("option");
            option.value = story.name;
            option.textContent = `${title(story.name)} (${seconds(story.duration)} s)`;
            return option;
        }));
        if (this._stories.some((s) => s.name === selected)) {
            this._select.value = selected;
        }
        this._player.hidden = this._stories.length === 0;
        this.root.hidden = buttons.length === 0 && this._stories.length === 0;
        this._render();
        if (focused) {
            const again = this._list.querySelector(`[data-view="${CSS.escape(focused)}"]`);
            if (again) {
                again.focus({preventScroll: true});
            }
        }
    }

    /** The preset the view shows as it was chosen (aria-pressed), or null. */
    set current(name) {
        this._current = name || null;
        for (const button of this._list.children) {
            button.setAttribute("aria-pressed", String(button.dataset.view === this._current));
        }
    }

    /**
     * The story being shown, or null.
     * @param {import("./story.js").StoryState|null} state
     */
    showStory(state) {
        this._state = state;
        if (state && this._select.value !== state.story &&
            this._stories.some((s) => s.name === state.story)) {
            this._select.value = state.story;
        }
        this._render();
    }

    /** Disables every control (while the view shows a guided tour). */
    set disabled(value) {
        this._disabled = Boolean(value);
        this._render();
    }

    get disabled() {
        return this._disabled;
    }

    destroy() {
        this.root.remove();
    }

    // --- internals ----------------------------------------------------------

    _call(name, ...args) {
        try {
            this._callbacks[name](...args);
        } catch (error) {
            console.warn(`marion: views ${name} failed:`, error);
        }
    }

    _selected() {
        // Another story chosen while one is shown: show the new one from its
        // start, playing if the other one played.
        if (this._state && this._state.story !== this._select.value) {
            if (this._state.playing) {
                this._call("onPlay", this._select.value);
            } else {
                this._call("onSeek", this._select.value, 0, true);
            }
        }
        this._render();
    }

    _selectedStory() {
        return this._stories.find((s) => s.name === this._select.value) || null;
    }

    _render() {
        const story = this._selectedStory();
        const shown = this._state && story && this._state.story === story.name ? this._state : null;
        const duration = story ? story.duration : 0;
        const playing = Boolean(shown && shown.playing);
        setText(this._play, playing ? "❚❚ Pause" : "▶ Play");
        setAttribute(this._play, "aria-label", playing ? "Pause the story" : "Play the story");
        setAttribute(this._time, "max", String(duration));
        if (!this._scrubbing) {
            this._time.value = String(shown ? shown.t : 0);
            this._showClock(shown ? shown.t : 0);
        }
        if (this._state) {
            this._loop.checked = this._state.loop;
        }
        for (const control of [this._select, this._play, this._loop]) {
            control.disabled = this._disabled || !story;
        }
        this._time.disabled = this._disabled || !story || duration <= 0;
        this._stop.disabled = this._disabled || !this._state;
        for (const button of this._list.children) {
            button.disabled = this._disabled;
        }
    }

    _showClock(t) {
        const story = this._selectedStory();
        const duration = story ? story.duration : 0;
        setText(this._clock, `${seconds(t)} / ${seconds(duration)} s`);
        setAttribute(this._time, "aria-valuetext", `${seconds(t)} of ${seconds(duration)} seconds`);
    }
}
