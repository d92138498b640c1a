// Readers shared by the deploy tests: the Dockerfile's instructions, the
// YAML files, the server's defaults read from its source, and a strict field
// check of Kubernetes objects against kubernetes-models' type declarations.

import { execFileSync } from "node:child_process";
import fs from "node:fs";
import { createRequire } from "node:module";
import path from "node:path";
import { fileURLToPath } from "node:url";
import { parseAllDocuments } from "yaml";

export const ROOT = path.resolve(path.dirname(fileURLToPath(import.meta.url)), "../..");
export const DEPLOY = path.join(ROOT, "deploy");
export const K8S = path.join(DEPLOY, "k8s");

export function read(relative) {
    return fs.readFileSync(path.join(ROOT, relative), "utf8");
}

// Every document of a YAML file, as plain objects; a parse error or warning
// throws with the file's name.
export function readYamlDocuments(file) {
    const documents = parseAllDocuments(fs.readFileSync(file, "utf8"), { prettyErrors: true });
    const list = Array.isArray(documents) ? documents : [documents];
    return list.map((document) => {
        const problems = [...document.errors, ...document.warnings];
        if (problems.length > 0) {
            throw new Error(`${path.relative(ROOT, file)}: ${problems.map(String).join("\n")}`);
        }
        return document.toJS();
    }).filter((object) => object !== null && object !== undefined);
}

export function k8sFiles() {
    return fs.readdirSync(K8S).filter((name) => /\.ya?ml$/.test(name)).sort();
}

// The Dockerfile as instructions: {keyword, args, json (the exec form's
// array, or null), line, stage}. Continuation lines are joined, comments and
// parser directives dropped, stages counted from 0 at each FROM.
export function parseDockerfile(text) {
    const instructions = [];
    let pending = "";
    let startLine = 0;
    let stage = -1;
    text.split(/\r?\n/).forEach((raw, index) => {
        const line = raw.trim();
        if (pending === "" && (line === "" || line.startsWith("#"))) {
            return;
        }
        if (pending !== "" && line.startsWith("#")) {
            return; // a comment inside a continued instruction
        }
        if (pending === "") {
            startLine = index + 1;
        }
        if (line.endsWith("\\")) {
            pending += line.slice(0, -1) + " ";
            return;
        }
        const whole = (pending + line).trim();
        pending = "";
        const match = /^(\S+)\s*(.*)$/.exec(whole);
        const keyword = match[1].toUpperCase();
        const args = match[2].replace(/\s+/g, " ").trim();
        if (keyword === "FROM") {
            stage += 1;
        }
        let json = null;
        if (args.startsWith("[")) {
            json = JSON.parse(args);
        } else if (keyword === "HEALTHCHECK" && /\bCMD \[/.test(args)) {
            json = JSON.parse(args.slice(args.indexOf("CMD [") + 4));
        }
        instructions.push({ keyword, args, json, line: startLine, stage });
    });
    return instructions;
}

// The packages one stage installs with apt-get install (options dropped).
export function aptPackages(instructions, stage) {
    const packages = new Set();
    for (const instruction of instructions) {
        if (instruction.stage !== stage || instruction.keyword !== "RUN") {
            continue;
        }
        for (const command of instruction.args.split(/&&|;/)) {
            const words = command.trim().split(/\s+/);
            const install = words.indexOf("install");
            if (words[0] !== "apt-get" || install < 0) {
                continue;
            }
            for (const word of words.slice(install + 1)) {
                if (!word.startsWith("-")) {
                    packages.add(word);
                }
            }
        }
    }
    return packages;
}

// ENV of a stage as a map (the KEY=VALUE form).
export function stageEnv(instructions, stage) {
    const env = {};
    for (const instruction of instructions) {
        if (instruction.stage === stage && instruction.keyword === "ENV") {
            for (const match of instruction.args.matchAll(/([A-Za-z_][A-Za-z0-9_]*)=("[^"]*"|\S*)/g)) {
                env[match[1]] = match[2].replace(/^"|"$/g, "");
            }
        }
    }
    return env;
}

// The seconds of a value of a --drain-timeout style option in an argument
// list ("--opt", "30" or "--opt=30"), or undefined.
export function optionValue(args, name) {
    for (let i = 0; i < args.length; ++i) {
        const arg = String(args[i]);
        if (arg === name) {
            return args[i + 1] === undefined ? undefined : String(args[i + 1]);
        }
        if (arg.startsWith(name + "=")) {
            return arg.slice(name.length + 1);
        }
    }
    return undefined;
}

// The server's default --drain-timeout (ServerConfig::drainTimeout).
export function defaultDrainSeconds() {
    const header = read("server/include/marion/server/RenderServer.h");
    const match = /std::chrono::seconds\s+drainTimeout\{(\d+)\}/.exec(header);
    if (!match) {
        throw new Error("ServerConfig::drainTimeout not found in server/include/marion/server/RenderServer.h");
    }
    return Number(match[1]);
}

// How long the graceful stop's second phase (closing the WebSockets with
// 1001) may take after the drain, from ShutdownSequence.
export function closePhaseSeconds() {
    const source = read("server/src/network/ShutdownSequence.cpp");
    const match = /CLOSE_TIMEOUT\s*=\s*std::chrono::seconds\((\d+)\)/.exec(source);
    if (!match) {
        throw new Error("the close phase's deadline (CLOSE_TIMEOUT = std::chrono::seconds(N)) " +
                        "is not in server/src/network/ShutdownSequence.cpp: update tests/deploy/deployfiles.mjs " +
                        "and check the grace periods of deploy/ still cover the graceful stop");
    }
    return Number(match[1]);
}

// A compose duration ("45s", "1m30s", "2m", "500ms") in seconds.
export function composeSeconds(text) {
    const units = { h: 3600, m: 60, s: 1, ms: 0.001, us: 1e-6 };
    const value = String(text);
    let total = 0;
    let consumed = "";
    for (const match of value.matchAll(/(\d+(?:\.\d+)?)(ms|us|h|m|s)/g)) {
        total += Number(match[1]) * units[match[2]];
        consumed += match[0];
    }
    if (consumed !== value) {
        throw new Error(`not a compose duration: ${value}`);
    }
    return total;
}

// Whether a label selector ({matchLabels}) selects a set of labels.
export function selects(selector, labels) {
    const wanted = selector.matchLabels ?? selector;
    return Object.keys(wanted).length > 0 &&
           Object.entries(wanted).every(([key, value]) => labels?.[key] === value);
}

// --- Strict fields: the schemas of kubernetes-models allow properties they do
// not name (a misspelt "readinesProbe" validates), as the API server's
// default does. This walks an object along the TypeScript declarations
// shipped with each model and lists every key the type does not declare,
// like kubectl's --validate=strict.

const require = createRequire(import.meta.url);
const declarations = new Map();

function declarationOf(file) {
    if (declarations.has(file)) {
        return declarations.get(file);
    }
    const text = fs.readFileSync(file, "utf8");
    const imports = new Map();
    for (const match of text.matchAll(/import \{ (\w+) \} from "([^"]+)";/g)) {
        imports.set(match[1], match[2]);
    }
    let properties = null;
    const start = /^export interface \w+(?: extends [\w, ]+)? \{$/m.exec(text);
    if (!start && !/^export declare type \w+ = [\w |"]+;$/m.test(text)) {
        throw new Error(`${file}: neither an interface nor a scalar type (kubernetes-models changed its declarations?)`);
    }
    if (start) {
        properties = new Map();
        const body = text.slice(start.index + start[0].length, text.indexOf("\n}", start.index));
        for (const match of body.matchAll(/^ {4}"([^"]+)"\??: (.*)$/gm)) {
            properties.set(match[1], match[2].replace(/;$/, ""));
        }
    }
    const declaration = { file, imports, properties };
    declarations.set(file, declaration);
    return declaration;
}

function resolveImport(fromFile, specifier) {
    const base = specifier.startsWith(".")
        ? path.resolve(path.dirname(fromFile), specifier)
        : path.join(path.dirname(require.resolve(specifier.split("/").slice(0, 2).join("/") + "/package.json")),
                    specifier.split("/").slice(2).join("/"));
    return base + ".d.ts";
}

function unknownIn(declaration, value, where, found) {
    if (declaration.properties === null || value === null || typeof value !== "object" || Array.isArray(value)) {
        return;
    }
    for (const [key, child] of Object.entries(value)) {
        const type = declaration.properties.get(key);
        if (type === undefined) {
            found.push(`${where}.${key}`);
            continue;
        }
        const element = /^Array<(\w+)>$/.exec(type);
        const named = element ? element[1] : /^(\w+)$/.exec(type)?.[1];
        if (!named || !declaration.imports.has(named)) {
            continue; // a scalar, a literal union or a map with free keys
        }
        const next = declarationOf(resolveImport(declaration.file, declaration.imports.get(named)));
        if (element && Array.isArray(child)) {
            child.forEach((item, index) => unknownIn(next, item, `${where}.${key}[${index}]`, found));
        } else {
            unknownIn(next, child, `${where}.${key}`, found);
        }
    }
}

// The keys of `object` that the model module (such as
// "kubernetes-models/apps/v1/Deployment") does not declare, as paths.
export function unknownFields(modelModule, object) {
    const file = require.resolve(modelModule).replace(/\.js$/, ".d.ts");
    const found = [];
    unknownIn(declarationOf(file), object, object.kind ?? "object", found);
    return found;
}

// --- Shared libraries: the packages that provide what an ELF file links
// directly (its NEEDED entries), through ldd and dpkg. Null when a tool is
// missing.

function tool(name) {
    try {
        execFileSync("sh", ["-c", `command -v ${name}`], { stdio: "ignore" });
        return true;
    } catch {
        return false;
    }
}

export function canMapLibraries() {
    return ["readelf", "ldd", "dpkg"].every(tool);
}

export function neededSonames(file) {
    const out = execFileSync("readelf", ["-d", file], { encoding: "utf8" });
    return [...out.matchAll(/\(NEEDED\)\s+Shared library: \[([^\]]+)\]/g)].map((match) => match[1]);
}

export function resolvedLibraries(file) {
    const out = execFileSync("ldd", [file], { encoding: "utf8" });
    const map = new Map();
    for (const match of out.matchAll(/^\s*(\S+) => (\S+)/gm)) {
        map.set(match[1], match[2]);
    }
    // The dynamic loader is listed by its path alone.
    for (const match of out.matchAll(/^\s*(\/\S+) \(0x/gm)) {
        map.set(path.basename(match[1]), match[1]);
    }
    return map;
}

// The Debian package of each library path, in one dpkg -S run (it reads the
// whole file database each time). Paths no package owns are left out.
export function packagesOf(libraryPaths) {
    const spellings = new Map(); // a spelling dpkg may know -> the path asked for
    for (const libraryPath of libraryPaths) {
        const names = new Set([libraryPath]);
        try {
            names.add(fs.realpathSync(libraryPath));
        } catch {
            // a dangling path: dpkg may still know it
        }
        for (const name of [...names]) {
            // merged /usr: dpkg records one of /lib/... and /usr/lib/...
            names.add(name.startsWith("/usr/") ? name.slice(4) : "/usr" + name);
        }
        for (const name of names) {
            spellings.set(name, libraryPath);
        }
    }
    let out = "";
    try {
        out = execFileSync("dpkg", ["-S", ...spellings.keys()], { encoding: "utf8", stdio: ["ignore", "pipe", "ignore"] });
    } catch (error) {
        out = error.stdout ?? ""; // exit 1: some spelling is unknown, as expected
    }
    const result = new Map();
    for (const line of out.split("\n")) {
        const match = /^([^:,\s]+)(?::[\w-]+)?(?:, [^:]+)*: (\S+)$/.exec(line);
        if (match && spellings.has(match[2])) {
            result.set(spellings.get(match[2]), match[1]);
        }
    }
    return result;
}
