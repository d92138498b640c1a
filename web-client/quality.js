// quality.js: the quality the view's renders ask for. While the user drags,
// pinches, scrolls or moves a slider (or the view is resized) the renders ask
// for the welcome's "low" preset; settleMs after the last such input one
// more asks for "high", each only where the welcome lists it. A render asked
// for at full quality meanwhile makes the one still to come unneeded.

/**
 * The quality preset a render names: "low" while interacting, "high" at
 * full quality, or none where the welcome does not list that preset.
 * @param {object|null} welcome
 * @param {boolean} interactive
 * @returns {"low"|"high"|null}
 */
export function qualityPreset(welcome, interactive) {
    const presets = welcome && Array.isArray(welcome.presets) ? welcome.presets : [];
    const name = interactive ? "low" : "high";
    return presets.some((p) => p && p.name === name) ? name : null;
}

export class QualitySchedule {
    /**
     * @param {{settleMs: number, render: (interactive: boolean, force: boolean) => void}} options
     *     render: ask for a render now, fast (interactive) or at full quality
     *     (force: even when nothing changed)
     */
    constructor(options) {
        this._settleMs = options.settleMs;
        this._render = options.render;
        this._timer = 0;
    }

    /** Whether a full-quality render is still to come after an input. */
    get settling() {
        return this._timer !== 0;
    }

    /** An input is under way: a fast render now, a full-quality one once it has settled. */
    interacted() {
        this._render(true, false);
        clearTimeout(this._timer);
        this._timer = setTimeout(() => {
            this._timer = 0;
            try {
                this._render(false, false);
            } catch (error) {
                console.warn("marion:", error);
            }
        }, this._settleMs);
    }

    /** A render at full quality now; `force`: even when nothing changed. */
    final(force = false) {
        this.cancel();
        this._render(false, force);
    }

    /** Forgets the full-quality render still to come. */
    cancel() {
        clearTimeout(this._timer);
        this._timer = 0;
    }
}
