// controls.js: the controls generated from the server's parameter schema
// (welcome.schema, then every unasked `schema` message). First a row of
// layer visibility switches (the "<layer>.visible" bools), then one
// collapsible <details> per group with sliders and a numeric field for
// numbers and integers, colour pickers for colours and switches for the
// other bools. It keeps the values the user set ("params" of every render)
// and checks them against the schema, also when a new schema replaces the
// old one. Every control has a <label>, is a native keyboard-operable input
// and carries data-parameter="<name>" (the layer switches data-layer too).
// They can be disabled all at once (while the view shows a guided tour).

let instances = 0;

/** @typedef {{name: string, type: "bool"|"number"|"integer"|"colour", min?: number, max?: number, default: any, group: string, description: string}} ParameterSpec */

const HEX = /^#[0-9a-fA-F]{6}$/;

function toHex(rgb) {
    return "#" + rgb.map((c) => Math.round(Math.min(1, Math.max(0, c)) * 255)
        .toString(16).padStart(2, "0")).join("");
}

/**
 * The value as a render sends it, or undefined when it does not fit the
 * spec: booleans, numbers in [min, max] (integral for integers), colours as
 * lowercase "#rrggbb" (from "#RRGGBB" or [r, g, b] in 0..1).
 * @param {ParameterSpec} spec
 */
export function normalizeValue(spec, value) {
    switch (spec.type) {
    case "bool":
        return typeof value === "boolean" ? value : undefined;
    case "number":
    case "integer": {
        if (typeof value !== "number" || !Number.isFinite(value)) {
            return undefined;
        }
        if (spec.type === "integer" && !Number.isInteger(value)) {
            return undefined;
        }
        if ((Number.isFinite(spec.min) && value < spec.min) ||
            (Number.isFinite(spec.max) && value > spec.max)) {
            return undefined;
        }
        return value;
    }
    case "colour":
        if (typeof value === "string" && HEX.test(value)) {
            return value.toLowerCase();
        }
        if (Array.isArray(value) && value.length === 3 &&
            value.every((c) => typeof c === "number" && c >= 0 && c <= 1)) {
            return toHex(value);
        }
        return undefined;
    default:
        return undefined;
    }
}

// The schema's default as a control shows it.
function defaultOf(spec) {
    const value = normalizeValue(spec, spec.default);
    if (value !== undefined) {
        return value;
    }
    switch (spec.type) {
    case "bool": return false;
    case "colour": return "#000000";
    default: return Number.isFinite(spec.min) ? spec.min : 0;
    }
}

function isValidSpec(p) {
    if (!p || typeof p.name !== "string" || !p.name.includes(".")) {
        return false;
    }
    if (p.type === "number" || p.type === "integer") {
        return Number.isFinite(p.min) && Number.isFinite(p.max) && p.min <= p.max;
    }
    return p.type === "bool" || p.type === "colour";
}

function property(name) {
    return name.slice(name.indexOf(".") + 1);
}

/** "ao_radius_um" → "ao radius (µm)". */
export function humanize(text) {
    let t = String(text);
    let unit = "";
    const m = /_(um|px|deg|ms|s)$/.exec(t);
    if (m) {
        unit = {um: " (µm)", px: " (px)", deg: " (°)", ms: " (ms)", s: " (s)"}[m[1]];
        t = t.slice(0, -m[0].length);
    }
    return t.replace(/[_-]+/g, " ").trim() + unit;
}

function capitalize(text) {
    const t = humanize(text);
    return t.charAt(0).toUpperCase() + t.slice(1);
}

// A step of 1, 2 or 5 times a power of ten near range / 200.
function niceStep(range) {
    if (!(range > 0)) {
        return 1;
    }
    const raw = range / 200;
    const power = 10 ** Math.floor(Math.log10(raw));
    const unit = raw / power;
    return (unit < 1.5 ? 1 : unit < 3.5 ? 2 : unit < 7.5 ? 5 : 10) * power;
}

function decimalsFor(step) {
    return Math.max(0, Math.min(6, Math.ceil(-Math.log10(step)) + 1));
}

function formatNumber(spec, value, step) {
    if (spec.type === "integer") {
        return String(value);
    }
    const fixed = value.toFixed(decimalsFor(step));
    return String(Number(fixed)); // no trailing zeros
}

function isLayerToggle(spec) {
    return spec.type === "bool" && property(spec.name) === "visible" &&
        spec.name.slice(0, spec.name.indexOf(".")) === spec.group;
}

export class ParameterControls {
    /**
     * @param {HTMLElement} container  where the controls go (its own content is kept)
     * @param {{onChange: (name: string, value: any, final: boolean) => void,
     *          onRestore?: () => void}} callbacks
     *     onChange: a control moved; `final` is false while the user is still
     *     dragging a slider or a colour.
     */
    constructor(container, callbacks) {
        this._container = container;
        this._callbacks = callbacks;
        this._prefix = `marion-${++instances}`;
        this._ids = 0;
        /** @type {ParameterSpec[]} */ this._specs = [];
        /** @type {Map<string, ParameterSpec>} */ this._byName = new Map();
        /** @type {Map<string, {type: string|null, value: any}>} */ this._values = new Map();
        /** @type {Map<string, (value: any) => void>} */ this._setters = new Map();
        this._layers = [];
        this._disabled = false;
        this.root = document.createElement("div");
        this.root.className = "marion-controls";
        container.appendChild(this.root);
        this._placeholder();
    }

    /** Whether every control is disabled (shown, but not operable). */
    get disabled() {
        return this._disabled;
    }

    set disabled(value) {
        this._disabled = Boolean(value);
        this._applyDisabled();
    }

    /** The parameter specs of the schema in force. */
    get specs() {
        return this._specs.slice();
    }

    /** The values the user set, by name: the `params` of every render. */
    get values() {
        const out = {};
        for (const [name, entry] of this._values) {
            if (!this._specs.length || this._byName.has(name)) {
                out[name] = entry.value;
            }
        }
        return out;
    }

    /** The value in force for a parameter (the user's or the default), or undefined. */
    valueOf(name) {
        const entry = this._values.get(name);
        if (entry) {
            return entry.value;
        }
        const spec = this._byName.get(name);
        return spec ? defaultOf(spec) : undefined;
    }

    /**
     * Regenerates every control for a schema. Values the user set are kept
     * where the parameter still exists with the same type and the value
     * still fits; the others are forgotten.
     * @param {{parameters: ParameterSpec[]}} schema
     * @param {Array<{name: string}>|null} [layers]  the welcome's layers (order of the switches)
     */
    setSchema(schema, layers = null) {
        const parameters = schema && Array.isArray(schema.parameters) ? schema.parameters : [];
        this._specs = parameters.filter(isValidSpec);
        if (this._specs.length !== parameters.length) {
            console.warn(`marion: ${parameters.length - this._specs.length} unusable ` +
                "parameter(s) in the schema were left out");
        }
        this._byName = new Map(this._specs.map((s) => [s.name, s]));
        if (Array.isArray(layers)) {
            this._layers = layers.map((l) => l && l.name).filter((n) => typeof n === "string");
        }
        for (const [name, entry] of [...this._values]) {
            const spec = this._byName.get(name);
            const value = spec && (entry.type === null || entry.type === spec.type)
                ? normalizeValue(spec, entry.value) : undefined;
            if (value === undefined) {
                this._values.delete(name);
            } else {
                this._values.set(name, {type: spec.type, value});
            }
        }
        this._build();
    }

    /**
     * Sets a parameter as if the user had: validates it, updates its control.
     * Before any schema arrived the value is kept and checked when one does.
     * @returns {any} the value as renders will send it
     * @throws {RangeError} for an unknown parameter or a value that does not fit
     */
    set(name, value) {
        if (!this._specs.length) {
            this._values.set(name, {type: null, value});
            return value;
        }
        const spec = this._byName.get(name);
        if (!spec) {
            throw new RangeError(`unknown parameter ${JSON.stringify(name)}`);
        }
        const normalized = normalizeValue(spec, value);
        if (normalized === undefined) {
            const range = spec.type === "number" || spec.type === "integer"
                ? ` in [${spec.min}, ${spec.max}]` : "";
            throw new RangeError(`${name} must be a ${spec.type}${range}, ` +
                `not ${JSON.stringify(value)}`);
        }
        this._values.set(name, {type: spec.type, value: normalized});
        const setter = this._setters.get(name);
        if (setter) {
            setter(normalized);
        }
        return normalized;
    }

    /** Forgets every value the user set; the controls show the defaults. */
    restoreDefaults() {
        this._values.clear();
        for (const [name, setter] of this._setters) {
            setter(this.valueOf(name));
        }
    }

    /**
     * Takes over several values at once, as set() does each (a view
     * preset's); the others are forgotten first when `replace`.
     * @param {Object<string, any>} values
     * @param {{replace?: boolean}} [options]
     * @returns {string[]} the names left out (unknown, or a value that does not fit)
     */
    assign(values, options = {}) {
        if (options.replace) {
            this._values.clear();
        }
        const skipped = [];
        for (const [name, value] of Object.entries(values || {})) {
            try {
                this.set(name, value);
            } catch {
                skipped.push(name);
            }
        }
        if (options.replace) {
            for (const [name, setter] of this._setters) {
                if (!this._values.has(name)) {
                    setter(this.valueOf(name));
                }
            }
        }
        return skipped;
    }

    /** Removes the controls. */
    destroy() {
        this.root.remove();
        this._setters.clear();
    }

    // --- DOM ----------------------------------------------------------------

    _id() {
        return `${this._prefix}-${++this._ids}`;
    }

    _placeholder() {
        const p = document.createElement("p");
        p.className = "marion-controls-empty";
        p.textContent = "The controls appear once the server has answered.";
        this.root.replaceChildren(p);
    }

    _changed(name, spec, value, final) {
        const normalized = normalizeValue(spec, value);
        if (normalized === undefined) {
            return;
        }
        this._values.set(name, {type: spec.type, value: normalized});
        try {
            this._callbacks.onChange(name, normalized, final);
        } catch (error) {
            console.warn("marion: parameter change handler failed:", error);
        }
    }

    _build() {
        const open = new Set([...this.root.querySelectorAll("details[open]")]
            .map((d) => d.dataset.group));
        const focused = document.activeElement && this.root.contains(document.activeElement)
            ? document.activeElement.dataset.parameter : null;
        this._setters.clear();
        if (!this._specs.length) {
            this._placeholder();
            return;
        }
        const parts = [];

        // Layer switches, in the welcome's layer order, then any others.
        const toggles = this._specs.filter(isLayerToggle);
        const rank = (spec) => {
            const i = this._layers.indexOf(spec.group);
            return i < 0 ? this._layers.length : i;
        };
        toggles.sort((a, b) => rank(a) - rank(b));
        if (toggles.length) {
            const fieldset = document.createElement("fieldset");
            fieldset.className = "marion-layers";
            const legend = document.createElement("legend");
            legend.textContent = "Layers";
            const list = document.createElement("div");
            list.className = "marion-layer-list";
            for (const spec of toggles) {
                list.appendChild(this._switch(spec, capitalize(spec.group), spec.group));
            }
            fieldset.append(legend, list);
            parts.push(fieldset);
        }

        // One collapsible group per group, in schema order.
        const groups = new Map();
        for (const spec of this._specs) {
            if (isLayerToggle(spec)) {
                continue;
            }
            if (!groups.has(spec.group)) {
                groups.set(spec.group, []);
            }
            groups.get(spec.group).push(spec);
        }
        for (const [group, specs] of groups) {
            const details = document.createElement("details");
            details.className = "marion-group";
            details.dataset.group = group;
            details.open = open.has(group);
            const summary = document.createElement("summary");
            summary.textContent = capitalize(group);
            const body = document.createElement("div");
            body.className = "marion-group-body";
            for (const spec of specs) {
                body.appendChild(this._control(spec));
            }
            details.append(summary, body);
            parts.push(details);
        }

        const restore = document.createElement("button");
        restore.type = "button";
        restore.className = "marion-restore";
        restore.textContent = "Restore defaults";
        restore.addEventListener("click", () => {
            this.restoreDefaults();
            try {
                if (this._callbacks.onRestore) {
                    this._callbacks.onRestore();
                }
            } catch (error) {
                console.warn("marion: restore handler failed:", error);
            }
        });
        parts.push(restore);
        this.root.replaceChildren(...parts);
        this._applyDisabled();

        if (focused) {
            const again = this.root.querySelector(`[data-parameter="${CSS.escape(focused)}"]`);
            if (again) {
                again.focus({preventScroll: true});
            }
        }
    }

    _applyDisabled() {
        for (const element of this.root.querySelectorAll("input, button, select")) {
            element.disabled = this._disabled;
        }
    }

    _control(spec) {
        switch (spec.type) {
        case "bool": return this._row(spec, this._switch(spec, humanize(property(spec.name))));
        case "colour": return this._colour(spec);
        default: return this._range(spec);
        }
    }

    // A row: the control, then the description (referenced by aria-describedby).
    _row(spec, ...children) {
        const row = document.createElement("div");
        row.className = `marion-row marion-row-${spec.type}`;
        row.append(...children);
        if (spec.description) {
            const help = document.createElement("p");
            help.className = "marion-help";
            help.id = this._id();
            help.textContent = spec.description;
            row.appendChild(help);
            const input = row.querySelector("[data-parameter]");
            if (input) {
                input.setAttribute("aria-describedby", help.id);
            }
        }
        return row;
    }

    _switch(spec, text, layer = null) {
        const label = document.createElement("label");
        label.className = "marion-switch";
        const input = document.createElement("input");
        input.type = "checkbox";
        input.setAttribute("role", "switch");
        input.id = this._id();
        input.dataset.parameter = spec.name;
        if (layer !== null) {
            input.dataset.layer = layer;
        }
        const show = (value) => {
            input.checked = value === true;
        };
        show(this.valueOf(spec.name));
        input.addEventListener("change", () => this._changed(spec.name, spec, input.checked, true));
        const track = document.createElement("span");
        track.className = "marion-switch-track";
        track.setAttribute("aria-hidden", "true");
        const caption = document.createElement("span");
        caption.className = "marion-switch-label";
        caption.textContent = text;
        label.append(input, track, caption);
        this._setters.set(spec.name, show);
        return label;
    }

    _colour(spec) {
        const label = document.createElement("label");
        label.className = "marion-label";
        const input = document.createElement("input");
        input.type = "color";
        input.id = this._id();
        input.dataset.parameter = spec.name;
        label.htmlFor = input.id;
        label.textContent = humanize(property(spec.name));
        const code = document.createElement("span");
        code.className = "marion-colour-code";
        code.setAttribute("aria-hidden", "true");
        const show = (value) => {
            input.value = value;
            code.textContent = value;
        };
        show(this.valueOf(spec.name));
        input.addEventListener("input", () => {
            code.textContent = input.value;
            this._changed(spec.name, spec, input.value, false);
        });
        input.addEventListener("change", () => this._changed(spec.name, spec, input.value, true));
        this._setters.set(spec.name, show);
        const line = document.createElement("div");
        line.className = "marion-colour";
        line.append(input, code);
        return this._row(spec, label, line);
    }

    _range(spec) {
        const integer = spec.type === "integer";
        const span = spec.max - spec.min;
        const step = integer ? Math.max(1, Math.round(niceStep(span))) : niceStep(span);
        const label = document.createElement("label");
        label.className = "marion-label";
        const slider = document.createElement("input");
        slider.type = "range";
        slider.id = this._id();
        slider.dataset.parameter = spec.name;
        slider.min = String(spec.min);
        slider.max = String(spec.max);
        // A step that divides the range reaches both ends.
        slider.step = integer ? String(step) : String(span > 0 ? span / Math.round(span / step) : 1);
        label.htmlFor = slider.id;
        label.textContent = humanize(property(spec.name));
        const field = document.createElement("input");
        field.type = "number";
        field.className = "marion-readout";
        field.id = this._id();
        field.dataset.readout = spec.name;
        field.min = String(spec.min);
        field.max = String(spec.max);
        field.step = integer ? "1" : "any";
        field.inputMode = integer ? "numeric" : "decimal";
        field.setAttribute("aria-label", `${label.textContent}, exact value`);

        const clean = (raw) => {
            let v = Number(raw);
            if (!Number.isFinite(v)) {
                return undefined;
            }
            v = integer ? Math.round(v) : Number(v.toFixed(decimalsFor(step) + 2));
            return Math.min(spec.max, Math.max(spec.min, v));
        };
        const show = (value) => {
            slider.value = String(value);
            field.value = formatNumber(spec, value, step);
            slider.setAttribute("aria-valuetext", field.value);
        };
        show(this.valueOf(spec.name));
        // The slider's own value, rounded to what the readout shows.
        const fromSlider = () => {
            const raw = Number(slider.value);
            const v = integer ? Math.round(raw)
                : Math.min(spec.max, Math.max(spec.min, Number(raw.toFixed(decimalsFor(step)))));
            field.value = formatNumber(spec, v, step);
            slider.setAttribute("aria-valuetext", field.value);
            return v;
        };
        slider.addEventListener("input", () => this._changed(spec.name, spec, fromSlider(), false));
        slider.addEventListener("change", () => this._changed(spec.name, spec, fromSlider(), true));
        field.addEventListener("change", () => {
            const v = clean(field.value);
            if (v === undefined) {
                show(this.valueOf(spec.name));
                return;
            }
            show(v);
            this._changed(spec.name, spec, v, true);
        });
        this._setters.set(spec.name, show);
        const line = document.createElement("div");
        line.className = "marion-range";
        line.append(slider, field);
        return this._row(spec, label, line);
    }
}
