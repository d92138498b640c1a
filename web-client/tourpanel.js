// tourpanel.js: the guided tour's controls and badge. In the controls, a
// "Guided tour" section: "Present" and a field to join by id or link; while
// presenting, the tour's id, how many watch, the link to share (with a Copy
// button) and "End tour"; while watching, "Leave tour". Over the view, a
// small badge while in a tour ("Presenting · 3 viewers", "Watching a tour")
// with the same End / Leave button, so that a phone with its drawer closed
// can leave too. Only the DOM: the tour itself is tour.js's, driven by the
// view (marion.js).

import {TOUR_ID, tourIdFrom} from "./tour.js";

let instances = 0;

const COPIED_MS = 1500;

function viewersText(n) {
    if (!Number.isSafeInteger(n)) {
        return "";
    }
    return n === 1 ? "1 viewer" : `${n} viewers`;
}

function button(className, text, data) {
    const b = document.createElement("button");
    b.type = "button";
    b.className = className;
    b.textContent = text;
    b.dataset[data] = "";
    return b;
}

/**
 * @typedef {object} TourCallbacks  exceptions are caught and reported with console.warn
 * @property {() => void} onPresent
 * @property {(id: string) => void} onJoin
 * @property {() => void} onLeave       stop watching, or end the tour presented
 * @property {(id: string) => string} link  the link viewers open to join
 */

export class TourPanel {
    /**
     * @param {HTMLElement} container  the section is appended to it
     * @param {HTMLElement} view       the badge goes over it
     * @param {TourCallbacks} callbacks
     */
    constructor(container, view, callbacks) {
        this._callbacks = callbacks;
        const prefix = `marion-tour-${++instances}`;
        this._copiedTimer = 0;

        this.root = document.createElement("section");
        this.root.className = "marion-tour";
        const heading = document.createElement("h3");
        heading.className = "marion-section-title";
        heading.id = `${prefix}-title`;
        heading.textContent = "Guided tour";
        this.root.setAttribute("aria-labelledby", heading.id);
        this._status = document.createElement("p");
        this._status.className = "marion-tour-status";
        this._status.dataset.tourStatus = "";
        this._status.setAttribute("aria-live", "polite");

        // Not in a tour: present, or join one.
        this._idle = document.createElement("div");
        this._idle.className = "marion-tour-idle";
        this._present = button("marion-tour-button", "Present", "tourPresent");
        this._present.title = "Let others watch this view: they get every frame you see";
        this._present.addEventListener("click", () => this._call("onPresent"));
        this._form = document.createElement("form");
        this._form.className = "marion-tour-join";
        const joinLabel = document.createElement("label");
        joinLabel.className = "marion-label";
        joinLabel.textContent = "Join a tour";
        this._input = document.createElement("input");
        this._input.type = "text";
        this._input.id = `${prefix}-join`;
        this._input.className = "marion-tour-input";
        this._input.dataset.tourInput = "";
        this._input.placeholder = "tour id or link";
        this._input.autocomplete = "off";
        this._input.spellcheck = false;
        this._input.setAttribute("autocapitalize", "off");
        this._input.setAttribute("enterkeyhint", "go");
        joinLabel.htmlFor = this._input.id;
        this._hint = document.createElement("p");
        this._hint.className = "marion-help";
        this._hint.id = `${prefix}-hint`;
        this._hint.hidden = true;
        this._input.setAttribute("aria-describedby", this._hint.id);
        this._join = document.createElement("button");
        this._join.type = "submit";
        this._join.className = "marion-tour-button";
        this._join.textContent = "Join";
        this._join.dataset.tourJoin = "";
        const joinRow = document.createElement("div");
        joinRow.className = "marion-tour-row";
        joinRow.append(this._input, this._join);
        this._form.append(joinLabel, joinRow, this._hint);
        this._form.addEventListener("submit", (event) => {
            event.preventDefault();
            const id = tourIdFrom(this._input.value);
            if (!id || !TOUR_ID.test(id)) {
                this._hint.textContent = "A tour id is 16 characters, 0-9 and a-f, " +
                    "or paste the link the presenter shared.";
                this._hint.hidden = false;
                return;
            }
            this._hint.hidden = true;
            this._call("onJoin", id);
        });
        this._idle.append(this._present, this._form);

        // Presenting: the id, the viewers, the link.
        this._presenting = document.createElement("div");
        this._presenting.className = "marion-tour-presenting";
        const linkLabel = document.createElement("label");
        linkLabel.className = "marion-label";
        linkLabel.textContent = "Link for viewers";
        this._link = document.createElement("input");
        this._link.type = "text";
        this._link.readOnly = true;
        this._link.id = `${prefix}-link`;
        this._link.className = "marion-tour-input";
        this._link.dataset.tourLink = "";
        this._link.addEventListener("focus", () => this._link.select());
        linkLabel.htmlFor = this._link.id;
        this._copy = button("marion-tour-button", "Copy", "tourCopy");
        this._copy.setAttribute("aria-label", "Copy the link");
        this._copy.addEventListener("click", () => this._copyLink());
        const linkRow = document.createElement("div");
        linkRow.className = "marion-tour-row";
        linkRow.append(this._link, this._copy);
        this._end = button("marion-tour-button", "End tour", "tourEnd");
        this._end.addEventListener("click", () => this._call("onLeave"));
        this._presenting.append(linkLabel, linkRow, this._end);

        // Watching.
        this._viewing = document.createElement("div");
        this._viewing.className = "marion-tour-viewing";
        this._leave = button("marion-tour-button", "Leave tour", "tourLeave");
        this._leave.addEventListener("click", () => this._call("onLeave"));
        this._viewing.append(this._leave);

        this.root.append(heading, this._status, this._idle, this._presenting, this._viewing);
        container.appendChild(this.root);

        // The badge over the view.
        this.badge = document.createElement("div");
        this.badge.className = "marion-tour-badge";
        this.badge.dataset.tourBadge = "";
        this.badge.hidden = true;
        this._badgeText = document.createElement("span");
        this._badgeText.className = "marion-tour-badge-text";
        this._badgeButton = button("marion-tour-badge-button", "Leave", "tourBadgeLeave");
        this._badgeButton.addEventListener("click", () => this._call("onLeave"));
        this.badge.append(this._badgeText, this._badgeButton);
        view.appendChild(this.badge);

        this.show({state: "none", role: null, tour: null, viewers: null, reason: null});
    }

    /**
     * Shows a tour state.
     * @param {import("./tour.js").TourState} state
     */
    show(state) {
        const {tour} = state;
        const idle = state.state === "none" || state.state === "ended";
        // A presenter coming back after a lost connection keeps its tour's
        // id (the link stays valid) and its End button.
        const restarting = state.state === "starting" && tour !== null;
        this._idle.hidden = !idle;
        this._presenting.hidden = state.state !== "presenting" && !restarting;
        this._viewing.hidden = state.role !== "viewer";
        this._present.disabled = state.state === "starting";
        this.root.dataset.tourState = state.state;

        let text = "";
        let badge = "";
        let action = "Leave";
        switch (state.state) {
        case "starting":
            if (restarting) {
                text = `Presenting tour ${tour} again once the connection is back…`;
                badge = "Presenting · reconnecting…";
                action = "End";
            } else {
                text = "Starting a tour…";
                this._idle.hidden = false;
            }
            break;
        case "presenting":
            text = `Presenting tour ${tour} · ${viewersText(state.viewers ?? 0)}`;
            badge = `Presenting · ${viewersText(state.viewers ?? 0)}`;
            action = "End";
            if (this._link.value !== this._linkFor(tour)) {
                this._link.value = this._linkFor(tour);
            }
            break;
        case "joining":
            text = `Joining tour ${tour}…`;
            badge = "Joining a tour…";
            break;
        case "viewing":
            text = `Watching tour ${tour}` +
                (Number.isSafeInteger(state.viewers) ? ` · ${viewersText(state.viewers)}` : "") +
                ". The presenter moves the view; leave the tour to take it back.";
            badge = "Watching a tour";
            break;
        case "ended":
            text = `The tour ${tour || ""} has ended${state.reason ? `: ${state.reason}` : ""}.`;
            break;
        default:
            text = "Present this view to others, or join a tour someone presents.";
            break;
        }
        this._status.textContent = text;
        this._status.dataset.tourId = tour || "";
        this.badge.hidden = badge === "";
        this._badgeText.textContent = badge;
        this._badgeButton.textContent = action;
        this._badgeButton.setAttribute("aria-label",
            action === "End" ? "End the tour" : "Leave the tour");
    }

    destroy() {
        clearTimeout(this._copiedTimer);
        this.root.remove();
        this.badge.remove();
    }

    // --- internals ----------------------------------------------------------

    _call(name, ...args) {
        try {
            this._callbacks[name](...args);
        } catch (error) {
            console.warn(`marion: tour ${name} failed:`, error);
        }
    }

    _linkFor(id) {
        try {
            return this._callbacks.link(id);
        } catch (error) {
            console.warn("marion: the tour link failed:", error);
            return id;
        }
    }

    async _copyLink() {
        const text = this._link.value;
        let copied = false;
        try {
            if (navigator.clipboard && window.isSecureContext) {
                await navigator.clipboard.writeText(text);
                copied = true;
            }
        } catch {
            // refused: select it for the user to copy
        }
        if (!copied) {
            this._link.focus();
            this._link.select();
            try {
                copied = document.execCommand("copy");
            } catch {
                copied = false;
            }
        }
        this._copy.textContent = copied ? "Copied" : "Select and copy";
        clearTimeout(this._copiedTimer);
        this._copiedTimer = setTimeout(() => {
            this._copy.textContent = "Copy";
        }, COPIED_MS);
    }
}
