// Strict fields for custom resources (kubectl --validate=strict): the models
// that @kubernetes-models generates from CRDs accept unknown properties, as
// the API server's default does, and declare their types inline (nested
// object literals), which deployfiles.mjs's walk over named declarations does
// not read. This parses the model's inline TypeScript declaration into a tree
// and lists every key of an object that the tree does not declare.

import fs from "node:fs";
import { createRequire } from "node:module";

import { unknownFields } from "./deployfiles.mjs";

const require = createRequire(import.meta.url);

// A type node: {props: Map(name -> node)} for an object literal, {free: true}
// for an index signature ({[key: string]: T}) or anything else this does not
// follow (unions with objects), {array: node}, {named: "IObjectMeta"}, or
// {scalar: true}.
function parseType(text, start) {
    let i = start;
    const skip = () => {
        while (/\s/.test(text[i])) {
            ++i;
        }
    };
    skip();
    if (text.startsWith("Array<", i)) {
        const inner = parseType(text, i + "Array<".length);
        i = inner.end;
        skip();
        if (text[i] !== ">") {
            throw new Error(`crdfields: '>' expected at ${i}: ${text.slice(i, i + 40)}`);
        }
        return { node: { array: inner.node }, end: i + 1 };
    }
    if (text[i] === "{") {
        ++i;
        const props = new Map();
        let free = false;
        for (;;) {
            skip();
            if (text[i] === "}") {
                ++i;
                break;
            }
            let name;
            if (text[i] === "[") {
                free = true;
                i = text.indexOf("]:", i) + 2;
            } else {
                const match = /^"([^"]+)"\??:|^(\w+)\??:/.exec(text.slice(i, i + 200));
                if (!match) {
                    throw new Error(`crdfields: a property expected at ${i}: ${text.slice(i, i + 40)}`);
                }
                name = match[1] ?? match[2];
                i += match[0].length;
            }
            const value = parseType(text, i);
            i = value.end;
            skip();
            if (text[i] !== ";") {
                throw new Error(`crdfields: ';' expected at ${i}: ${text.slice(i, i + 40)}`);
            }
            ++i;
            if (name !== undefined) {
                props.set(name, value.node);
            }
        }
        // A union after an object literal ({...} | string): not followed.
        const rest = /^\s*\|/.exec(text.slice(i));
        if (rest) {
            const tail = parseScalar(text, i);
            return { node: { free: true }, end: tail.end };
        }
        return { node: free && props.size === 0 ? { free: true } : { props, free }, end: i };
    }
    return parseScalar(text, i);
}

// A scalar, a literal union or a named type, up to the ';' or '>' that ends
// it (at depth 0).
function parseScalar(text, start) {
    let depth = 0;
    let i = start;
    while (i < text.length) {
        const c = text[i];
        if (c === '"') {
            i = text.indexOf('"', i + 1) + 1;
            continue;
        }
        if (c === "{" || c === "<") {
            ++depth;
        } else if (c === "}" || (c === ">" && depth > 0)) {
            --depth;
        } else if (depth === 0 && (c === ";" || c === ">")) {
            break;
        }
        ++i;
    }
    const type = text.slice(start, i).trim();
    if (/^\w+$/.test(type) && /^I[A-Z]/.test(type)) {
        return { node: { named: type }, end: i };
    }
    return { node: /[{]/.test(type) ? { free: true } : { scalar: true }, end: i };
}

function modelTree(modelModule) {
    const file = require.resolve(modelModule).replace(/\.js$/, ".d.ts");
    const text = fs.readFileSync(file, "utf8");
    const imports = new Map();
    for (const match of text.matchAll(/import \{ (\w+) \} from "([^"]+)";/g)) {
        imports.set(match[1], match[2]);
    }
    const start = /^export interface \w+ (?=\{)/m.exec(text);
    if (!start) {
        throw new Error(`${file}: no exported interface (@kubernetes-models changed its declarations?)`);
    }
    return { tree: parseType(text, start.index + start[0].length).node, imports };
}

function walk(node, value, where, imports, found) {
    if (value === null || typeof value !== "object") {
        return;
    }
    if (node.array) {
        if (Array.isArray(value)) {
            value.forEach((item, index) => walk(node.array, item, `${where}[${index}]`, imports, found));
        }
        return;
    }
    if (node.named) {
        const module = imports.get(node.named);
        if (module) {
            found.push(...unknownFields(module, value).map((p) => where + p.slice(p.indexOf("."))));
        }
        return;
    }
    if (!node.props || Array.isArray(value)) {
        return;
    }
    for (const [key, child] of Object.entries(value)) {
        const type = node.props.get(key);
        if (type === undefined) {
            if (!node.free) {
                found.push(`${where}.${key}`);
            }
            continue;
        }
        walk(type, child, `${where}.${key}`, imports, found);
    }
}

// The keys of a custom resource `object` that its model module (such as
// "@kubernetes-models/prometheus-operator/monitoring.coreos.com/v1/PodMonitor")
// does not declare, as paths.
export function unknownCrdFields(modelModule, object) {
    const { tree, imports } = modelTree(modelModule);
    const found = [];
    walk(tree, object, object.kind ?? "object", imports, found);
    return found;
}
