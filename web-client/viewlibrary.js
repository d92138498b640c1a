// viewlibrary.js: the server's presets folder as the client last heard of
// it (docs/stories.md): its view presets ({name, camera, parameters}) and
// stories ({name, duration, steps}), from the welcome and every `views`
// message. Entries this client cannot use (no name, an unusable camera,
// parameters that are no object, a story without steps) are left out.

import {ArcBall} from "./arcball.js";
import {isValidStory} from "./story.js";

/**
 * @typedef {object} ViewPreset
 * @property {string} name
 * @property {import("./arcball.js").Camera} camera
 * @property {Object<string, any>} parameters  colours as [r, g, b] in 0..1
 */

function isValidPreset(preset) {
    return Boolean(preset) && typeof preset.name === "string" && preset.name !== "" &&
        Boolean(ArcBall.sanitize(preset.camera)) && Boolean(preset.parameters) &&
        typeof preset.parameters === "object" && !Array.isArray(preset.parameters);
}

function named(list, name, what) {
    const item = list.find((entry) => entry.name === name);
    if (!item) {
        throw new RangeError(`no ${what} ${JSON.stringify(name)} (known: ` +
            `${list.map((entry) => entry.name).join(", ") || "none"})`);
    }
    return item;
}

export class ViewLibrary {
    constructor() {
        /** @type {ViewPreset[]} */
        this.views = [];
        /** @type {import("./story.js").StoryInfo[]} */
        this.stories = [];
    }

    /** Takes the lists of a welcome or `views` message (either may be missing). */
    update(presets, stories) {
        this.views = (Array.isArray(presets) ? presets : []).filter(isValidPreset);
        this.stories = (Array.isArray(stories) ? stories : []).filter(isValidStory);
    }

    /** @returns {ViewPreset|undefined} */
    view(name) {
        return this.views.find((preset) => preset.name === name);
    }

    /** @returns {import("./story.js").StoryInfo|undefined} */
    story(name) {
        return this.stories.find((story) => story.name === name);
    }

    /**
     * @returns {ViewPreset}
     * @throws {RangeError} for a name the server does not list
     */
    viewNamed(name) {
        return named(this.views, name, "view preset");
    }

    /**
     * @returns {import("./story.js").StoryInfo}
     * @throws {RangeError} for a name the server does not list
     */
    storyNamed(name) {
        return named(this.stories, name, "story");
    }
}
