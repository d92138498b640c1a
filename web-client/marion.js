// marion.js: MarionView, the embeddable view of a marion-server. It ties the
// modules together: the connection (connection.js) brings the welcome, the
// schema and the frames; the camera (arcball.js) moved by the gestures
// (input.js) and the generated controls (controls.js) make each render
// request, at the size the viewport (viewport.js) gives and the quality
// quality.js picks: "low" while the user drags, pinches or scrolls, and
// about 300 ms after the last input once more at full quality; frames are
// drawn on the canvas (display.js); the overlay (overlay.js) and the banner
// (status.js) show how it goes. The server's view presets and stories
// (viewlibrary.js, shown by views.js, played by playback.js) and guided
// tours (tour.js, tourpanel.js) come on top: a preset is taken over into the
// view's own state, a story is played by asking for its frames by name and
// time, and a tour either sends this view's frames to others or shows
// another's frames instead of its own.
//
//     import {MarionView} from "/marion.js";
//     const view = new MarionView(element, {url: "wss://example.org/ws"});
//     await view.ready;

import {ArcBall} from "./arcball.js";
import {FrameBudget} from "./budget.js";
import {Connection} from "./connection.js";
import {ParameterControls} from "./controls.js";
import {FrameDisplay} from "./display.js";
import {CameraInput} from "./input.js";
import {originRefusal} from "./origin.js";
import {InputLatency} from "./latency.js";
import {FrameStats, StatsOverlay} from "./overlay.js";
import {StoryPlayback} from "./playback.js";
import {QualitySchedule, qualityPreset} from "./quality.js";
import {StatusBanner} from "./status.js";
import {StudioPanel} from "./studio.js";
import {TOUR_ID, TourSession} from "./tour.js";
import {TourPanel} from "./tourpanel.js";
import {ViewLibrary} from "./viewlibrary.js";
import {Viewport} from "./viewport.js";
import {probeH264} from "./video.js";
import {ViewsPanel} from "./views.js";

const SETTLE_MS = 300;
const TOUR_NOTICE_MS = 8000;
// Where the key of the tour this page presents is kept (for this tab only),
// so that a reload presents it again; never in a link.
const TOUR_KEY_ITEM = "marion.tour.key";
const tourKeys = {
    load: () => sessionStorage.getItem(TOUR_KEY_ITEM),
    save: (key) => key === null ? sessionStorage.removeItem(TOUR_KEY_ITEM)
        : sessionStorage.setItem(TOUR_KEY_ITEM, key),
};

function defaultUrl() {
    const secure = location.protocol === "https:";
    return `${secure ? "wss" : "ws"}://${location.host}/ws`;
}

// The WebSocket of a tour's connections, /ws?tour=<id>: a proxy in front of
// several server instances sends them all to the one that holds the tour
// (docs/operations.md, "Ingress and sessions").
function tourUrl(base, id) {
    if (id === null) {
        return base;
    }
    const url = new URL(base, location.href);
    url.searchParams.set("tour", id);
    return url.href;
}

// This page with ?tour=<id> (its other query parameters kept, no fragment).
function defaultTourLink(id) {
    const url = new URL(location.href);
    url.hash = "";
    url.searchParams.set("tour", id);
    return url.href;
}

// The collapsible "Settings" panel inside the view, for a page that gives
// the controls no place of their own.
function settingsPanel(element) {
    const panel = document.createElement("details");
    panel.className = "marion-panel";
    const summary = document.createElement("summary");
    summary.textContent = "Settings";
    panel.appendChild(summary);
    element.appendChild(panel);
    return panel;
}

/**
 * @typedef {object} MarionViewOptions
 * @property {string} [url]  the server's WebSocket, default ws(s)://location.host/ws
 * @property {HTMLElement|false} [controls]  where the generated controls go;
 *     default: a collapsible panel inside the view; false: none
 * @property {boolean} [stats=true]  show the statistics overlay
 * @property {boolean} [fitAspect=true]  on reset, move the welcome camera back
 *     so that a frame narrower than 16:9 shows as much as the 16:9 frame it was made for
 * @property {number} [settleMs=300]  full-quality render this long after the last input
 * @property {number} [maxPixelRatio=Infinity]  render at most this many device
 *     pixels per CSS pixel (to spare the server on very dense screens)
 * @property {string|null} [backgroundParameter="effects.background"]  a colour
 *     parameter the element's background follows (seen while resizing), or null
 * @property {(id: string) => string} [tourLink]  the link a tour's viewers open;
 *     default: this page with ?tour=<id>
 * @property {boolean} [studio=false]  the studio mode: a "Studio" section to
 *     save view presets and edit stories on the server (studio.js), above the others
 * @property {number} [budgetMs=50]  the round trip an interactive frame may
 *     take: frames are as sharp as that allows (budget.js), device pixels
 *     when it can, and at rest always
 * @property {"auto"|"h264"|"jpeg"} [codec="auto"]  how frames come: H.264
 *     where this browser's WebCodecs decodes it (auto; h264: wherever it has
 *     a VideoDecoder, whatever isConfigSupported says), else JPEG
 */

/**
 * The view: a canvas showing the server's frames, moved by an ArcBall
 * camera, with controls generated from the server's parameter schema.
 *
 * Events dispatched on the element (CustomEvent):
 * "marion-welcome" (detail: the welcome message), "marion-schema" (detail:
 * {type: "schema", scene, schema}, also for the welcome's schema),
 * "marion-frame" (detail: the frame message, once drawn),
 * "marion-connection" (detail: "connecting" | "open" | "closed"),
 * "marion-error" (detail: the server's error message),
 * "marion-views" (detail: {view_presets, stories}, from the welcome and every
 * `views` message), "marion-story" (detail: the story state, or null when the
 * view leaves the story), "marion-tour" (detail: the tour state and the
 * `action` that changed it).
 */
export class MarionView {
    /**
     * @param {HTMLElement} element  the view fills it; give it a size
     * @param {MarionViewOptions} [options]
     */
    constructor(element, options = {}) {
        if (!(element instanceof HTMLElement)) {
            throw new TypeError("MarionView needs an element");
        }
        this.element = element;
        this._options = {
            url: options.url || defaultUrl(),
            fitAspect: options.fitAspect !== false,
            settleMs: Number.isFinite(options.settleMs) ? options.settleMs : SETTLE_MS,
            maxPixelRatio: options.maxPixelRatio > 0 ? options.maxPixelRatio : Infinity,
            backgroundParameter: options.backgroundParameter === undefined
                ? "effects.background" : options.backgroundParameter,
            tourLink: typeof options.tourLink === "function" ? options.tourLink : defaultTourLink,
            codec: ["auto", "h264", "jpeg"].includes(options.codec) ? options.codec : "auto",
        };
        this._keyframeWanted = false; // the H.264 decoder lost its place
        this._budget = new FrameBudget({budgetMs: options.budgetMs});
        this._latency = new InputLatency();
        this._codecNote = "";         // why not H.264, when not
        this._destroyed = false;
        this._schemaFloorId = 0;  // renders below this id were sent before the schema in force
        this._library = new ViewLibrary();
        this._currentView = null; // the preset taken over last, until the user moves on
        this._watching = false;   // a tour's viewer: the presenter's frames, no renders of ours

        /** The last welcome message, or null. */
        this.welcome = null;
        /** The parameter schema in force ({parameters}), or null. */
        this.schema = null;
        /** The render scene in force ({name, build, timeline}), or null. */
        this.scene = null;
        /** @type {"connecting"|"open"|"closed"} */
        this.connectionState = "closed";

        let resolveReady;
        let rejectReady;
        /** Resolves with the first frame message drawn. */
        this.ready = new Promise((resolve, reject) => {
            resolveReady = resolve;
            rejectReady = reject;
        });
        this.ready.catch(() => {});
        this._resolveReady = resolveReady;
        this._rejectReady = rejectReady;

        element.classList.add("marion-view");

        this._display = new FrameDisplay(element, {
            wanted: (frame) => this._wanted(frame),
            onDrawn: (frame) => this._onDrawn(frame),
            needKeyframe: () => this._needKeyframe(),
            noVideo: () => this._noVideo(),
        });
        this._stats = new FrameStats();
        this._overlay = new StatsOverlay(element, this._stats, {visible: options.stats !== false});
        this._status = new StatusBanner(element, {onRetry: () => this._connection.reconnectNow()});

        // The controls: the caller's container, a panel of our own, or none.
        // Views and the tour first, then the parameters. Without a place for
        // controls they live in a detached element, so that the code is one.
        this._settingsPanel = null;
        let controlsHost = null;
        if (options.controls instanceof HTMLElement) {
            controlsHost = options.controls;
        } else if (options.controls !== false) {
            this._settingsPanel = settingsPanel(element);
            controlsHost = this._settingsPanel;
        }
        const host = controlsHost || document.createElement("div");
        this._views = new ViewsPanel(host, {
            onView: (name) => this.showView(name),
            onPlay: (name) => this._playFromPanel(name),
            onPause: () => this.pauseStory(),
            onSeek: (name, t, final) => this._scrub(name, t, final),
            onLoop: (loop) => this._playback.setLoop(loop),
            onStop: () => this.stopStory(),
        });
        this._tourPanel = new TourPanel(host, element, {
            onPresent: () => this.startTour().catch(() => {}),
            onJoin: (id) => this.joinTour(id).catch(() => {}),
            onLeave: () => this.leaveTour(),
            link: (id) => this._options.tourLink(id),
        });
        // Prepended: above the views and the tour.
        this._studio = options.studio && controlsHost ? new StudioPanel(controlsHost, this) : null;
        this._controls = controlsHost ? new ParameterControls(controlsHost, {
            onChange: (name, value, final) => this._controlChanged(name, value, final),
            onRestore: () => this._controlsRestored(),
        }) : new ParameterControls(document.createElement("div"), {
            onChange: () => {}, onRestore: () => {},
        });

        this._arcball = new ArcBall();
        this._input = new CameraInput(this.canvas, this._arcball, {
            onChange: () => {
                this._latency.input();
                this._setCurrentView(null);
                this._interacted();
            },
            onReset: () => this.resetView(),
            onActivity: () => this._connection.wake(),
            onBegin: () => this._takeOver(),
        });

        this._quality = new QualitySchedule({
            settleMs: this._options.settleMs,
            render: (interactive, force) => this._request(interactive, force),
        });
        this._playback = new StoryPlayback({
            canRequest: () => this.connectionState === "open" && !this._connection.busy &&
                !this._watching,
            request: () => this._request(true),
            requestFinal: () => this._quality.final(),
            interacted: () => this._interacted(),
            progress: (state) => this._views.showStory(state),
            changed: (state) => {
                this._views.showStory(state);
                this._dispatch("marion-story", state);
            },
        });

        this._tour = new TourSession({
            send: (message) => this._connection.send(message),
            route: (tour, now) => this._connection.setUrl(tourUrl(this._options.url, tour), {now}),
            keys: tourKeys,
            onChange: (state, action) => this._onTourChange(state, action),
        });

        this._viewport = new Viewport(this.canvas, {
            maxPixelRatio: this._options.maxPixelRatio,
            onResize: () => this._resized(),
        });

        this._onVisibility = () => this._guard(() => {
            if (document.visibilityState === "visible" && this._connection.state === "closed") {
                this._connection.reconnectNow();
            }
        });
        document.addEventListener("visibilitychange", this._onVisibility);

        this._connection = new Connection(this._options.url, {
            state: (state, info) => this._onState(state, info),
            welcome: (message) => this._onWelcome(message),
            schema: (message) => this._onSchema(message),
            views: (message) => this._onViews(message),
            tour: (message) => this._tour.onMessage(message),
            frame: (frame, jpeg, timing) => this._onFrame(frame, jpeg, timing),
            sent: (id, stamp) => this._latency.sent(id, stamp),
            dropped: () => {
                this._stats.dropped += 1;
            },
            error: (message) => this._onError(message),
        });
        // This page presented a tour before it was reloaded: again.
        this._tour.resume();
        // Connect once the caller has had the chance to add its listeners,
        // and once it is known whether this browser decodes H.264.
        this.connectionState = "connecting";
        this._status.connection("connecting");
        this._chooseCodecs().then(() => {
            if (!this._destroyed) {
                this._connection.connect();
            }
        });
    }

    // --- public API ---------------------------------------------------------

    /** The canvas the frames are drawn on. */
    get canvas() {
        return this._display.canvas;
    }

    /** The number of frames drawn. */
    get framesDrawn() {
        return this._display.framesDrawn;
    }

    /** The last frame message drawn, or null. */
    get lastFrame() {
        return this._display.lastFrame;
    }

    /** @returns {import("./arcball.js").Camera} the camera of the next render */
    get camera() {
        return this._arcball.camera;
    }

    /**
     * Moves the camera and renders at full quality.
     * @param {import("./arcball.js").Camera} camera  eye and target required; up
     *     defaults to [0, 0, 1], fov_deg to the current one
     * @returns {boolean} false when the camera is unusable (eye on target)
     */
    setCamera(camera) {
        this._takeOver();
        this._setCurrentView(null);
        const fov = this._arcball.camera.fov_deg;
        const ok = this._arcball.setCamera(
            camera && camera.fov_deg === undefined ? {...camera, fov_deg: fov} : camera);
        if (ok) {
            this._quality.final();
        }
        return ok;
    }

    /** Back to the welcome's camera (fitted to the view's aspect), at full quality. */
    resetView() {
        this._takeOver();
        this._setCurrentView(null);
        this._resetCamera();
        this._quality.final();
    }

    /**
     * Sets a parameter as a control would and renders at full quality.
     * @param {string} name   "<group>.<property>", as in the schema
     * @param {boolean|number|string|number[]} value  colours as "#rrggbb" or [r, g, b] in 0..1
     * @returns {any} the value as renders send it
     * @throws {RangeError} for an unknown name or a value outside the schema's range
     */
    setParameter(name, value) {
        const normalized = this._controls.set(name, value);
        this._takeOver({[name]: normalized});
        this._setCurrentView(null);
        this._applyBackground();
        this._quality.final();
        return normalized;
    }

    /**
     * @param {string} name
     * @returns {any} the value in force (the user's, else the default), or undefined
     */
    getParameter(name) {
        return this._controls.valueOf(name);
    }

    /** The parameters the user set, by name (the `params` of every render). */
    get parameters() {
        return this._controls.values;
    }

    /** Forgets every parameter the user set and renders with the defaults. */
    resetParameters() {
        this._takeOver();
        this._setCurrentView(null);
        this._controls.restoreDefaults();
        this._parameterChanged(true);
    }

    /**
     * Renders now at full quality, even when nothing changed.
     */
    render() {
        this._quality.final(true);
    }

    // --- views, stories, tours ----------------------------------------------

    /**
     * The server's view presets ({name, camera, parameters}, colours as
     * [r, g, b] in 0..1), from the welcome and every `views` message; a copy.
     */
    get views() {
        return structuredClone(this._library.views);
    }

    /** The server's stories ({name, duration, steps}); a copy. */
    get stories() {
        return structuredClone(this._library.stories);
    }

    /** The studio's section (studio.js), or null outside the studio mode. */
    get studio() {
        return this._studio;
    }

    /** The view preset the view shows as it was chosen, or null once the user moved on. */
    get currentView() {
        return this._currentView;
    }

    /**
     * Shows a view preset: its camera and parameters become the view's own
     * (the other parameters back to their defaults), so that the user goes
     * on from there, and it renders at full quality.
     *
     * Why not a render with `view`: every render of this view carries its
     * camera and parameters so that each is self-contained (the camera would
     * win over the preset's); the ArcBall and the controls would no longer
     * say what is on screen, so the next drag would jump back; and the
     * controls would not show the preset's values to go on from. Taken over,
     * the frame is the one a `view` render gives (the server's own tests
     * check that view == its camera and parameters), and every later render
     * stays self-contained. The preset's camera is used as it is, not fitted
     * to the view's aspect, as a story's frames at that preset are.
     * @param {string} name  a name of `views`
     * @throws {RangeError} for a name the server does not list
     */
    showView(name) {
        const preset = this._library.viewNamed(name);
        this._playback.leave();
        this._adopt(preset);
        this._quality.final();
    }

    /**
     * The story shown: {story, t, duration, playing, loop}, or null when the
     * view shows its own camera and parameters.
     * @returns {import("./story.js").StoryState|null}
     */
    get storyState() {
        return this._playback.state;
    }

    /**
     * Plays a story: renders name it and the time (`story`, `t`), the server
     * evaluates it; a frame is asked for each time the one before has been
     * answered, so that playback never queues frames (the `low` preset while
     * it moves, `high` where it stops). Moving the camera or a control during
     * a story takes the view over from the story's preset in force then.
     * @param {string} name  a name of `stories`
     * @param {{from?: number, loop?: boolean}} [options]  from: seconds
     *     (default 0); loop: start again at the end (default: as before, at first false)
     * @throws {RangeError} for a name the server does not list
     * @throws {Error} while the view watches a tour
     */
    playStory(name, options = {}) {
        const story = this._library.storyNamed(name);
        if (this._watching) {
            throw new Error("the view shows a guided tour: leave it to play a story");
        }
        this._setCurrentView(null);
        this._quality.cancel();
        this._playback.play(story, options);
    }

    /**
     * Plays or scrubs a story that is not saved (the studio's draft,
     * StoryDraft.info()): renders carry its steps whole and the server
     * evaluates them over its view presets as it would the saved story.
     * Calling it again with the draft's new version keeps the time.
     * @param {import("./story.js").StoryInfo & {draft: true}} draft
     * @param {{t?: number, final?: boolean, play?: boolean, loop?: boolean}} [options]
     *     play: play from t (default 0); else show the frame at t, fast
     *     unless final
     * @throws {Error} while the view watches a tour
     */
    showDraft(draft, options = {}) {
        if (this._watching) {
            throw new Error("the view shows a guided tour: leave it to edit a story");
        }
        if (!draft || !draft.draft || !(draft.steps || []).length) {
            throw new TypeError("showDraft needs a draft with steps (StoryDraft.info())");
        }
        this._setCurrentView(null);
        this._quality.cancel();
        if (options.play) {
            this._playback.play(draft, {from: options.t || 0, loop: options.loop});
        } else {
            this._playback.scrub(draft, Number(options.t) || 0, options.final !== false);
        }
    }

    /** Pauses the story on the frame shown, and renders it at full quality. */
    pauseStory() {
        this._playback.pause();
    }

    /**
     * Moves the story to t seconds (clamped to it); playing goes on from there.
     * @param {number} t
     * @returns {boolean} false when no story is shown
     */
    seekStory(t) {
        if (this._watching) {
            return false;
        }
        return this._playback.seek(Number(t));
    }

    /**
     * Leaves the story where it is: the view goes on from the story's
     * preset in force at that time (its camera and parameters become the
     * view's own) and renders.
     */
    stopStory() {
        if (!this._playback.active) {
            return;
        }
        this._leaveStory();
        this._quality.final();
    }

    /**
     * This connection's part in a guided tour: {state ("none", "starting",
     * "presenting", "joining", "viewing" or "ended"), role ("presenter",
     * "viewer" or null), tour (the id), viewers, reason (why it ended)}.
     * @returns {import("./tour.js").TourState}
     */
    get tourState() {
        return this._tour.state;
    }

    /** The link a viewer opens to join the tour `id` (the `tourLink` option). */
    tourLink(id) {
        return this._options.tourLink(id);
    }

    /**
     * Presents this view as a guided tour: every frame it gets is sent to the
     * tour's viewers too.
     * @returns {Promise<string>} the tour's id (16 hex digits), once the server answered
     */
    startTour() {
        return this._tour.start();
    }

    /**
     * Watches the tour of that id: its presenter's frames are drawn here;
     * camera input and controls are disabled and this view sends no renders
     * of its own until the tour ends or leaveTour(). Before the connection
     * is open it joins once it is; after a lost connection it joins again.
     * @param {string} id
     * @returns {Promise<{tour: string, viewers: number|null}>} once the server answered
     */
    joinTour(id) {
        const tour = typeof id === "string" ? id.trim().toLowerCase() : "";
        if (!TOUR_ID.test(tour)) {
            const text = `"${String(id ?? "").slice(0, 40)}" is not a tour id ` +
                "(16 characters, 0-9 and a-f)";
            this._status.notice(text, "warn", TOUR_NOTICE_MS);
            return Promise.reject(new TypeError(text));
        }
        if (!this._tour.presenting) {
            this._leaveStory();
        }
        return this._tour.join(tour);
    }

    /** Stops watching the tour, or ends the tour presented; at once. */
    leaveTour() {
        this._tour.leave();
    }

    /**
     * Frame statistics (overlay.js's Stats), and the frame budget's `scale`
     * of interactive frames and `budgetMs`.
     * @returns {import("./overlay.js").Stats}
     */
    get stats() {
        return {...this._stats.snapshot(), scale: this._budget.scale,
            budgetMs: this._budget.budgetMs, pipeline: this._connection.pipeline};
    }

    /**
     * True while the view waits for a frame it asked for: a render in flight,
     * pending or to be retried, the full-quality one after an input still to
     * come, or a frame being decoded. A test waits for it to turn false.
     */
    get busy() {
        return !this._destroyed && this.connectionState === "open" &&
            (this._quality.settling || this._connection.busy || this._display.decoding ||
             this._playback.playing);
    }

    /**
     * Input to picture: each camera input's time to the first frame drawn
     * that reflects it (latency.js); `summary()` and `samples`, `clear()`.
     * @returns {InputLatency}
     */
    get inputLatency() {
        return this._latency;
    }

    /** Whether the statistics overlay shows. */
    get statsVisible() {
        return this._overlay.visible;
    }

    set statsVisible(value) {
        this._overlay.visible = Boolean(value);
    }

    /** The status banner's text ("" when hidden). */
    get statusText() {
        return this._status.text;
    }

    /**
     * Closes the connection, stops every timer and observer and removes what
     * the view added to the element. The view cannot be used afterwards.
     */
    destroy() {
        if (this._destroyed) {
            return;
        }
        this._destroyed = true;
        this._quality.cancel();
        this._playback.destroy();
        this._tour.destroy();
        this._connection.destroy();
        this._input.destroy();
        this._viewport.destroy();
        document.removeEventListener("visibilitychange", this._onVisibility);
        this._overlay.destroy();
        this._status.destroy();
        this._controls.destroy();
        this._views.destroy();
        this._tourPanel.destroy();
        if (this._studio) {
            this._studio.destroy();
        }
        this._display.destroy();
        if (this._settingsPanel) {
            this._settingsPanel.remove();
        }
        this.element.classList.remove("marion-view");
        this.element.style.removeProperty("--marion-background");
        delete this.element.dataset.tourRole;
        this.connectionState = "closed";
        this._rejectReady(new Error("the view was destroyed"));
    }

    // --- server messages ----------------------------------------------------

    _guard(fn) {
        try {
            fn();
        } catch (error) {
            console.warn("marion:", error);
        }
    }

    _dispatch(type, detail) {
        if (this._destroyed) {
            return;
        }
        try {
            this.element.dispatchEvent(new CustomEvent(type, {detail}));
        } catch (error) {
            console.warn(`marion: dispatching ${type} failed:`, error);
        }
    }

    _onState(state, info) {
        this.connectionState = state;
        this._status.connection(state, info);
        this._checkOrigin(state, info);
        if (state === "closed") {
            this._tour.disconnected();
        }
        this._dispatch("marion-connection", state);
    }

    _onWelcome(welcome) {
        if (welcome.protocol !== 1) {
            console.warn(`marion: the server speaks protocol ${welcome.protocol}; this client 1`);
        }
        this.welcome = welcome;
        this._stats.decoder = welcome.codec === "h264" ? "h264 (WebCodecs)"
            : `jpeg${this._codecNote ? ` (${this._codecNote})`
                : welcome.warnings ? ` (${welcome.warnings.join("; ")})` : ""}`;
        // A new hello is a new H.264 stream: its first frame is an IDR.
        this._keyframeWanted = false;
        this._connection.setRateLimit(Number(welcome.limits && welcome.limits.max_renders_per_second));
        const first = this._arcball.home === null;
        const wasHome = this._arcball.atHome;
        if (!this._arcball.setHome(welcome.camera)) {
            console.warn("marion: the welcome's camera is unusable");
        }
        if (first || wasHome) {
            this._resetCamera();
        }
        this._takeSchema(welcome.schema, welcome.scene, welcome.layers);
        this._takeViews(welcome.view_presets, welcome.stories);
        this._tour.setIdleTimeout(Number(welcome.limits && welcome.limits.idle_timeout_s));
        this._dispatch("marion-welcome", welcome);
        // A tour to start or join (again, after a reconnection) goes first:
        // a viewer's render would be refused.
        this._tour.connected();
        this._quality.final(true);
    }

    _onViews(message) {
        this._takeViews(message.view_presets, message.stories);
        if (this._playback.active) {
            this._quality.final(true); // the story may have changed under the frame shown
        }
    }

    // The presets folder's lists; a story shown that is gone is left (its
    // presets may be gone too: back to the view's own state).
    _takeViews(presets, stories) {
        this._library.update(presets, stories);
        if (this._playback.active && !this._playback.showingDraft) {
            const story = this._library.story(this._playback.storyName);
            if (story) {
                this._playback.update(story);
            } else {
                this._playback.leave();
            }
        }
        if (this._currentView && !this._library.view(this._currentView)) {
            this._setCurrentView(null);
        }
        this._views.setLists(this._library.views, this._library.stories);
        this._views.current = this._currentView;
        this._views.showStory(this._playback.state);
        this._dispatch("marion-views", {view_presets: this.views, stories: this.stories});
    }

    _onSchema(message) {
        // After a data update the layers may have changed too (their
        // switches follow); a scene reload sends the same list again.
        this._takeSchema(message.schema, message.scene, message.layers || null);
        this._quality.final(true);
    }

    _takeSchema(schema, scene, layers) {
        this.schema = schema || null;
        this.scene = scene || null;
        this._controls.setSchema(schema, layers);
        this._schemaFloorId = this._connection.nextId;
        this._applyBackground();
        this._dispatch("marion-schema", {type: "schema", scene: this.scene, schema: this.schema});
    }

    _onError(message) {
        this._stats.errors += 1;
        const tour = this._tour.onError(message);
        this._dispatch("marion-error", message);
        // A render sent before the client saw the new schema may be refused
        // for a parameter the new scene no longer has (docs/protocol.md): it
        // is already superseded, so it is not worth a banner. Neither is a
        // render that crossed the joining of a tour, nor a rejoin refused
        // because the tour ended meanwhile (the view says so itself).
        const stale = Number.isSafeInteger(message.id) && message.id < this._schemaFloorId &&
            (message.code === "unknown_parameter" || message.code === "out_of_range");
        const crossed = message.code === "in_tour" && Number.isSafeInteger(message.id) &&
            this._watching;
        const quiet = tour && (this._tour.state.state === "ended" || this._tour.waiting);
        if (!stale && !crossed && !quiet) {
            this._status.error(message);
        }
    }

    _onTourChange(state, action) {
        const watching = this._tour.watching;
        const was = this._watching;
        this._watching = watching;
        if (watching) {
            // The presenter's frames from now on, with the presenter's ids.
            if (!was || action === "join") {
                this._display.restart();
            }
            this._leaveStory();
            this._quality.cancel();
            this._connection.cancelPending();
            this.element.dataset.tourRole = "viewer";
        } else if (state.role === "presenter") {
            this.element.dataset.tourRole = "presenter";
        } else {
            delete this.element.dataset.tourRole;
        }
        this._input.enabled = !watching;
        this._controls.disabled = watching;
        this._views.disabled = watching;
        this._tourPanel.show(state);
        if (state.state === "ended") {
            this._status.notice(`The guided tour has ended${state.reason ? `: ${state.reason}` : ""}`,
                "warn", TOUR_NOTICE_MS);
        } else if (action === "waiting") {
            this._status.notice(state.role === "viewer"
                ? "Waiting for the presenter to come back…"
                : "Waiting for the server to take the tour again…", "info", TOUR_NOTICE_MS);
        } else if (action === "resumed") {
            this._status.notice("The presenter is back", "info", TOUR_NOTICE_MS);
        }
        if (was && !watching) {
            // This view's own frames again: ids of its own.
            this._display.restart();
            this._quality.final(true);
        } else if (action === "started") {
            // A frame for the tour at once: late viewers are sent the last one.
            this._quality.final(true);
        }
        this._dispatch("marion-tour", {...state, action});
    }

    // Whether a frame is for the screen: the tour's while watching one, else
    // this view's own (a tour frame after leaving, or an own frame that
    // crossed the joining, is not).
    _wanted(frame) {
        if (this._watching) {
            return typeof frame.tour === "string" && frame.tour === this._tour.state.tour;
        }
        return typeof frame.tour !== "string";
    }

    // The hello's codecs: H.264 first where WebCodecs decodes it.
    async _chooseCodecs() {
        const wanted = this._options.codec;
        const probe = wanted === "jpeg" ? {supported: false, reason: "the page asked for JPEG"}
            : await probeH264();
        if (probe.supported || (wanted === "h264" && typeof VideoDecoder === "function")) {
            this._connection.setCodecs(["h264", "jpeg"]);
        }
        this._codecNote = probe.supported ? "" : probe.reason;
        this._stats.decoder = probe.supported ? "h264 (WebCodecs)" : `jpeg (${probe.reason})`;
    }

    // H.264 came to a page without a decoder: JPEG from now on (a new hello).
    _noVideo() {
        if (this._connection.codecs === null || this._destroyed) {
            return;
        }
        this._codecNote = "no VideoDecoder here (WebCodecs needs a secure context)";
        this._connection.setCodecs(null);
        this._quality.final(true);
    }

    _needKeyframe() {
        if (this._keyframeWanted || this._destroyed) {
            return;
        }
        this._keyframeWanted = true;
        if (this._watching) {
            // A viewer renders nothing: it joins its tour again, which sends
            // the last picture and makes the tour's next frame an IDR.
            this._tour.refresh();
            return;
        }
        // The view as it is, again: its frame opens a new H.264 chain.
        this._quality.final(true);
    }

    _onFrame(frame, jpeg, timing) {
        if (this._watching && frame.codec === "h264" && frame.keyframe) {
            this._keyframeWanted = false;
        }
        if (timing.stale) {
            // Too old to show, but its successors are predicted from it.
            this._display.show(frame, jpeg);
            return;
        }
        this._stats.frameReceived(frame, jpeg.byteLength, timing.latencyMs);
        // An interactive frame rendered for this view teaches the budget.
        if (frame.quality === "low" && typeof frame.tour !== "string" &&
            (frame.cache === undefined || frame.cache === "miss") &&
            Number.isFinite(timing.latencyMs)) {
            this._budget.observe({
                pixels: frame.width * frame.height,
                serverMs: frame.queue_ms + frame.render_ms + frame.encode_ms,
                bytes: frame.bytes,
                roundTripMs: timing.latencyMs,
                headerMs: timing.headerMs,
            });
            this._connection.setPipeline(this._budget.pipelineDepth());
        }
        // A playing story asks for its next frame as soon as this one is in.
        this._playback.tick();
        this._display.show(frame, jpeg);
    }

    _onDrawn(frame) {
        this._stats.frameDrawn();
        if (typeof frame.tour !== "string") {
            this._latency.drawn(frame.id);
        }
        this._resolveReady(frame);
        this._dispatch("marion-frame", frame);
    }

    // --- render requests ----------------------------------------------------

    // A camera gesture (or a resize) is under way: a fast frame now, the
    // full one when it has settled; a story playing asks for its frames
    // itself, the last one at full quality.
    _interacted() {
        if (this._playback.playing) {
            this._request(true);
        } else {
            this._quality.interacted();
        }
    }

    _parameterChanged(final) {
        this._applyBackground();
        if (final) {
            this._quality.final();
        } else {
            this._interacted();
        }
    }

    // Every render is self-contained: the camera and the parameters set, or
    // a story's name and time (the story decides both: the user's parameters
    // would hide what it animates). A tour's viewer sends none.
    _request(interactive, force = false) {
        if (this._destroyed || !this.welcome || this._arcball.home === null || this._watching) {
            return;
        }
        const scale = interactive ? this._budget.scale : 1;
        const size = this._viewport.requestSize(this.welcome.limits || {}, scale);
        if (!size) {
            return;
        }
        const body = {width: size.width, height: size.height};
        // At rest the frame has device pixels; where the interactive ones are
        // smaller it comes as one JPEG, which leaves the H.264 stream at their
        // size (the next drag goes on predicting, no IDR either way).
        if (!interactive && this._budget.scale < 1 && this.welcome.codec === "h264") {
            body.codec = "jpeg";
        }
        const preset = qualityPreset(this.welcome, interactive);
        if (preset) {
            body.preset = preset;
        }
        if (this._playback.active) {
            Object.assign(body, this._playback.renderFields());
        } else {
            body.camera = this._arcball.camera;
            body.params = this._controls.values;
        }
        if (this._keyframeWanted && this.welcome.codec === "h264") {
            body.keyframe = true;
            this._keyframeWanted = false;
        }
        this._connection.request(body, {force, stamp: this._latency.stamp()});
    }

    // --- the user's state, views and stories --------------------------------

    // A control moved (the controls hold the value already).
    _controlChanged(name, value, final) {
        this._takeOver({[name]: value});
        this._setCurrentView(null);
        this._parameterChanged(final);
    }

    // "Restore defaults" (the controls are at their defaults already).
    _controlsRestored() {
        if (this._playback.active) {
            this._leaveStory();
            this._controls.restoreDefaults();
        }
        this._setCurrentView(null);
        this._parameterChanged(true);
    }

    // The user takes the camera or a parameter: a story shown gives the
    // view back, going on from its preset in force (with `keep`, the values
    // just set, on top of it). Called before the change is made.
    _takeOver(keep = null) {
        if (!this._playback.active) {
            return;
        }
        this._leaveStory();
        if (keep) {
            this._controls.assign(keep);
        }
    }

    // Leaves the story shown, if any, with no render, going on from its
    // preset in force (the frame on screen at a hold, the nearer end during
    // a transition; the story's state between two presets is the server's
    // to compute).
    _leaveStory() {
        this._playback.leave((name) => {
            const preset = this._library.view(name);
            if (preset) {
                this._adopt(preset);
            }
        });
    }

    // The preset's camera and parameters become the view's own.
    _adopt(preset) {
        const skipped = this._controls.assign(preset.parameters, {replace: true});
        if (skipped.length) {
            console.warn(`marion: view preset ${preset.name} sets parameters this schema ` +
                `does not take: ${skipped.join(", ")}`);
        }
        this._applyBackground();
        if (!this._arcball.setCamera(preset.camera)) {
            console.warn(`marion: view preset ${preset.name} has an unusable camera`);
        }
        this._setCurrentView(preset.name);
    }

    _setCurrentView(name) {
        if (this._currentView !== name) {
            this._currentView = name;
            this._views.current = name;
        }
    }

    // The panel's Play: on from where a paused story is, else from the start.
    _playFromPanel(name) {
        if (this._playback.storyName === name) {
            this._playback.resume();
        } else {
            this.playStory(name);
        }
    }

    // The scrubber: the story follows it at the low preset; let go, at full
    // quality, or playing on when it played before.
    _scrub(name, t, final) {
        const story = this._library.story(name);
        if (this._watching || !story) {
            return;
        }
        if (this._playback.storyName !== name) {
            this._setCurrentView(null);
        }
        this._playback.scrub(story, t, final);
    }

    // The element's background (around and before the frames) follows the
    // background parameter.
    _applyBackground() {
        const name = this._options.backgroundParameter;
        if (!name) {
            return;
        }
        const value = this._controls.valueOf(name);
        if (typeof value === "string" && /^#[0-9a-f]{6}$/i.test(value)) {
            this.element.style.setProperty("--marion-background", value);
        } else {
            this.element.style.removeProperty("--marion-background");
        }
    }

    // After a connection that never opened: ask the server whether it
    // refuses this page's origin, and say so in the banner.
    _checkOrigin(state, info) {
        if (state === "open") {
            this._status.refusal(null);
        }
        if (state !== "closed" || info.wasOpen || this._askingOrigin) {
            return;
        }
        this._askingOrigin = true;
        originRefusal(this._options.url).then((reason) => {
            this._askingOrigin = false;
            if (!this._destroyed && this.connectionState !== "open") {
                this._status.refusal(reason);
            }
        });
    }

    // --- the canvas's size --------------------------------------------------

    _resetCamera() {
        const framing = this._options.fitAspect ? this._viewport.framing()
            : {scale: 1, turn: false};
        this._arcball.reset(framing.scale, framing.turn);
    }

    _resized() {
        // While nobody has moved the camera, keep the home view fitted to the
        // new aspect (a phone turned from portrait to landscape).
        if (this._arcball.atHome) {
            this._resetCamera();
        }
        if (this.welcome) {
            this._interacted();
        }
    }
}
