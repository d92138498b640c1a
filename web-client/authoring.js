// authoring.js: the studio's HTTP client of the presets folder
// (docs/protocol.md, "HTTP endpoints"; docs/stories.md, "Authoring through
// the server"). Every request carries the author token; every file's version
// (its ETag) is kept from the last read or write, and a write or deletion
// sends it back with If-Match, so that when another illustrator saved in
// between the server refuses with 412 and nothing is lost. No DOM.

/** The kinds of file, by the path segment of their endpoint. */
export const KINDS = Object.freeze({view: "views", story: "stories"});

/** A refusal of the server: its status, `error` code and message. */
export class AuthoringError extends Error {
    constructor(status, code, message, etag = null, kind = null) {
        super(message);
        this.name = "AuthoringError";
        this.status = status;
        this.code = code;
        /** "views" or "stories": what was asked for. */
        this.kind = kind;
        /** The file's current version, when the server named it (412). */
        this.etag = etag;
    }

    /** Someone else saved since this version was read: read it again. */
    get conflict() {
        return this.status === 412;
    }
}

/**
 * @typedef {object} AuthoringOptions
 * @property {string} [base]  the server's HTTP origin and path prefix, default this page's origin
 * @property {() => string|null} token  the author token, or null when none was given
 * @property {typeof fetch} [fetch]
 */

export class AuthoringClient {
    /** @param {AuthoringOptions} options */
    constructor(options) {
        this._base = options.base || location.origin;
        this._token = options.token;
        this._fetch = options.fetch || ((...args) => fetch(...args));
        /** @type {Map<string, string>} the last version seen of each file, by "kind/name" */
        this._versions = new Map();
    }

    /** The version last seen of a preset or story, or null. */
    version(kind, name) {
        return this._versions.get(`${kind}/${name}`) || null;
    }

    /** Forgets the versions seen (a new token, another server). */
    forget() {
        this._versions.clear();
    }

    /**
     * The presets or stories the folder holds: [{name, file, etag}].
     * @param {"views"|"stories"} kind
     */
    async list(kind) {
        const body = await this._call("GET", `/api/${kind}`);
        const items = body[kind === KINDS.view ? "view_presets" : "stories"] || [];
        for (const item of items) {
            if (item.etag) {
                this._versions.set(`${kind}/${item.name}`, item.etag);
            }
        }
        return items;
    }

    /** The preset or story as the server holds it now (its version kept). */
    async get(kind, name) {
        return this._call("GET", this._path(kind, name), {name});
    }

    /**
     * Saves a preset or story: a new one (nothing of that name may exist),
     * or a new version of the one last read or written here. On 412 the
     * error's `etag` is the server's version; read it again and apply the
     * change to that.
     * @param {"views"|"stories"} kind
     * @param {string} name
     * @param {object} body  {camera, parameters} or {steps}
     * @param {{create?: boolean, overwrite?: boolean}} [options]  create: it
     *     must be new; overwrite: whatever version is there (If-Match: *)
     */
    async save(kind, name, body, options = {}) {
        const headers = {"Content-Type": "application/json"};
        const known = this.version(kind, name);
        if (options.overwrite) {
            headers["If-Match"] = "*";
        } else if (options.create || !known) {
            headers["If-None-Match"] = "*";
        } else {
            headers["If-Match"] = known;
        }
        return this._call("PUT", this._path(kind, name), {name, headers,
            body: JSON.stringify({...body, name})});
    }

    /** Deletes a preset or story at the version last seen here. */
    async remove(kind, name) {
        const known = this.version(kind, name);
        await this._call("DELETE", this._path(kind, name),
            {name, headers: {"If-Match": known || "*"}});
        this._versions.delete(`${kind}/${name}`);
    }

    /**
     * Asks the server to render a saved story to an MP4 (a render job).
     * @param {{story: string, width: number, height: number, fps: number}} request
     * @returns {Promise<object>} the job: {id, state, progress, frames, ...}
     */
    async startRenderJob(request) {
        return this._call("POST", "/api/render-jobs", {headers: {"Content-Type": "application/json"},
            body: JSON.stringify(request)});
    }

    /** The render job's state now. */
    async renderJob(id) {
        return this._call("GET", `/api/render-jobs/${encodeURIComponent(id)}`);
    }

    /** Cancels a queued or running job; deletes a finished one. */
    async cancelRenderJob(id) {
        return this._call("DELETE", `/api/render-jobs/${encodeURIComponent(id)}`);
    }

    /** The finished job's MP4, as a Blob (the download needs the token, not a plain link). */
    async renderJobVideo(id) {
        const response = await this._fetch(
            new URL(`/api/render-jobs/${encodeURIComponent(id)}/video`, this._base).href,
            {headers: {Authorization: `Bearer ${this._token()}`}, cache: "no-store"});
        if (!response.ok) {
            let parsed = null;
            try {
                parsed = await response.json();
            } catch {
                parsed = null;
            }
            throw new AuthoringError(response.status, parsed?.error || "http",
                parsed?.message || `the video: HTTP ${response.status}`, null, "render-jobs");
        }
        return response.blob();
    }

    _path(kind, name) {
        return `/api/${kind}/${encodeURIComponent(name)}`;
    }

    async _call(method, path, {name = null, headers = {}, body = undefined} = {}) {
        const token = this._token();
        if (!token) {
            throw new AuthoringError(0, "no_token", "enter the author token first");
        }
        let response;
        try {
            response = await this._fetch(new URL(path, this._base).href, {
                method, body, cache: "no-store",
                headers: {...headers, Authorization: `Bearer ${token}`},
            });
        } catch (error) {
            throw new AuthoringError(0, "network", `the server did not answer: ${error.message}`,
                null, path.split("/")[2]);
        }
        const kind = path.split("/")[2];
        const etag = response.headers.get("ETag");
        if (etag && name !== null && response.ok) {
            this._versions.set(`${kind}/${name}`, etag);
        }
        if (response.status === 204) {
            return null;
        }
        let parsed = null;
        try {
            parsed = await response.json();
        } catch {
            parsed = null;
        }
        if (!response.ok) {
            throw new AuthoringError(response.status, parsed?.error || "http",
                parsed?.message || `${method} ${path}: HTTP ${response.status}`,
                parsed?.etag || null, kind);
        }
        return parsed;
    }
}
