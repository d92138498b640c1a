// deploy/Dockerfile without a Docker engine: dockerfilelint finds nothing,
// and the image has what docs/operations.md says it has: the build stage
// installs every build package of deploy/install-deps.sh and copies every
// source folder the build reads; the runtime stage has a package for every
// shared library the built programs and plugins link, the NVIDIA EGL vendor
// file, a non-root user, the cache volume, the health check and the
// entrypoint; deploy/healthcheck.sh, run here, follows the port the server
// wrote to MARION_PORT_FILE.

import assert from "node:assert/strict";
import { spawn } from "node:child_process";
import fs from "node:fs";
import http from "node:http";
import { createRequire } from "node:module";
import os from "node:os";
import path from "node:path";
import { test } from "node:test";

import {
    DEPLOY, ROOT, aptPackages, canMapLibraries, neededSonames, optionValue, packagesOf,
    parseDockerfile, read, resolvedLibraries, stageEnv,
} from "./deployfiles.mjs";

const require = createRequire(import.meta.url);
const dockerfilelint = require("dockerfilelint");

const text = read("deploy/Dockerfile");
const instructions = parseDockerfile(text);
const stages = instructions.filter((i) => i.keyword === "FROM");
const runtime = stages.length - 1;
const inRuntime = (keyword) => instructions.filter((i) => i.stage === runtime && i.keyword === keyword);
// Where the runtime stage puts deploy/healthcheck.sh.
const HEALTHCHECK_TARGET = inRuntime("COPY").map((i) => i.args.split(" "))
    .find((words) => words.length === 2 && words[0] === "deploy/healthcheck.sh")?.[1];

test("dockerfilelint finds nothing in deploy/Dockerfile", () => {
    const items = dockerfilelint.run(DEPLOY, text);
    assert.deepEqual(items.map((item) => `line ${item.line}: ${item.title} (${item.rule}): ${item.description}`), []);
});

test("dockerfilelint does find the mistakes of a bad Dockerfile (the linter runs its rules)", () => {
    const bad = "from debian\nRUN sudo apt-get update && apt-get install curl\nEXPOSE 80:8080\n";
    const rules = new Set(dockerfilelint.run(DEPLOY, bad).map((item) => item.rule));
    for (const rule of ["uppercase_commands", "missing_tag", "sudo_usage", "apt-get_missing_param", "expose_host_port"]) {
        assert.ok(rules.has(rule), `dockerfilelint did not report ${rule}: ${[...rules].join(", ")}`);
    }
});

test("two stages: a debian:12 build stage and a debian:12-slim runtime", () => {
    assert.equal(stages.length, 2, "FROM lines");
    assert.match(stages[0].args, /^debian:12 AS build$/i);
    assert.equal(stages[1].args, "debian:12-slim");
    const copied = inRuntime("COPY").filter((i) => i.args.startsWith("--from="));
    assert.ok(copied.some((i) => /^--from=build \/opt\/marion \/opt\/marion$/.test(i.args)),
              "the runtime stage takes the install prefix from the build stage");
});

test("the build stage installs every build package of deploy/install-deps.sh", () => {
    const script = read("deploy/install-deps.sh");
    const list = /packages=\(([\s\S]*?)\n\)/.exec(script)[1]
        .split("\n").map((line) => line.replace(/#.*/, "")).join(" ").split(/\s+/).filter(Boolean);
    // The tests and benchmarks are not built in the image.
    const testOnly = new Set(["libgtest-dev", "libgmock-dev", "libbenchmark-dev",
                              "libjpeg62-turbo-dev", "libtinyobjloader-dev"]);
    const needed = list.filter((name) => name.endsWith("-dev") && !testOnly.has(name));
    needed.push("cmake", "ninja-build", "pkg-config", "g++");
    assert.ok(needed.length > 10, `install-deps.sh's packages not read: ${list.join(" ")}`);
    const build = aptPackages(instructions, 0);
    assert.deepEqual(needed.filter((name) => !build.has(name)), [], "missing from the build stage");
    // And the build configures with tests and benchmarks off, which is why
    // their packages may be left out.
    const configure = instructions.find((i) => i.stage === 0 && i.keyword === "RUN" && i.args.includes("cmake --preset release"));
    assert.ok(configure, "the build stage runs cmake --preset release");
    assert.match(configure.args, /-DMARION_BUILD_TESTS=OFF/);
    assert.match(configure.args, /-DMARION_BUILD_BENCH=OFF/);
    assert.match(configure.args, /cmake --build --preset release/);
    assert.match(configure.args, /cmake --install build\/release --prefix \/opt\/marion/);
});

test("the build stage copies every folder the release build reads", () => {
    const top = read("CMakeLists.txt");
    const subdirectories = [...top.matchAll(/^\s*add_subdirectory\((\w[\w-]*)\)/gm)].map((m) => m[1]);
    // Switched off by -DMARION_BUILD_TESTS=OFF -DMARION_BUILD_BENCH=OFF.
    const off = new Set(["tests", "bench"]);
    const needed = subdirectories.filter((name) => !off.has(name));
    needed.push("cmake"); // CMAKE_MODULE_PATH
    for (const match of top.matchAll(/install\(DIRECTORY (\w+)\//g)) {
        needed.push(match[1]);
    }
    const copied = new Set();
    for (const copy of instructions.filter((i) => i.stage === 0 && i.keyword === "COPY")) {
        for (const source of copy.args.split(" ").slice(0, -1)) {
            copied.add(source.replace(/\/$/, ""));
        }
    }
    assert.ok(copied.has("CMakeLists.txt") && copied.has("CMakePresets.json"));
    assert.deepEqual(needed.filter((name) => !copied.has(name)), [], "not copied into the build stage");
    for (const name of copied) {
        assert.ok(fs.existsSync(path.join(ROOT, name)), `COPY ${name}: no such file in the repository`);
    }
});

test("the runtime stage: NVIDIA EGL vendor file, driver capabilities, software fallback", () => {
    const packages = aptPackages(instructions, runtime);
    for (const name of ["libegl1", "libopengl0", "libegl-mesa0", "libgl1-mesa-dri"]) {
        assert.ok(packages.has(name), `${name} is not installed in the runtime stage`);
    }
    const vendor = instructions.find((i) => i.stage === runtime && i.keyword === "RUN" &&
                                            i.args.includes("/usr/share/glvnd/egl_vendor.d/10_nvidia.json"));
    assert.ok(vendor, "10_nvidia.json is not written");
    const json = /'(\{.*\})'/.exec(vendor.args);
    assert.ok(json, "the vendor file's JSON is not a single-quoted printf argument");
    assert.deepEqual(JSON.parse(json[1]), { file_format_version: "1.0.0", ICD: { library_path: "libEGL_nvidia.so.0" } });
    const env = stageEnv(instructions, runtime);
    assert.deepEqual(env.NVIDIA_DRIVER_CAPABILITIES.split(",").sort(), ["graphics", "utility"]);
    assert.equal(env.NVIDIA_VISIBLE_DEVICES, "all");
});

test("the runtime stage runs as a non-root user with the cache as a volume", () => {
    const users = inRuntime("USER");
    assert.equal(users.length, 1);
    const [uid, gid] = users[0].args.split(":");
    // Numeric, so Kubernetes' runAsNonRoot can check it without a passwd file.
    assert.match(uid, /^\d+$/);
    assert.notEqual(Number(uid), 0);
    assert.match(gid ?? "", /^\d+$/);
    const env = stageEnv(instructions, runtime);
    assert.ok(env.MARION_CACHE_DIR, "MARION_CACHE_DIR is not set");
    const volumes = inRuntime("VOLUME").flatMap((i) => i.json ?? i.args.split(" "));
    assert.ok(volumes.includes(env.MARION_CACHE_DIR), `the cache ${env.MARION_CACHE_DIR} is not a volume`);
    const setup = inRuntime("RUN").map((i) => i.args).join(" && ");
    assert.match(setup, new RegExp(`useradd [^&]*--uid ${uid}\\b`), "no user with the USER's uid is made");
    assert.match(setup, new RegExp(`chown [^&]*${env.MARION_CACHE_DIR.replace(/\//g, "\\/")}`),
                 "the cache folder is not given to the user");
    // The installed programs find their shaders and plugins where the image
    // says they are (cmake --install's layout).
    assert.equal(env.MARION_SHADER_DIR, "/opt/marion/share/marion/shaders");
    assert.equal(env.MARION_SCENE_DIR, "/opt/marion/lib/marion/scenes");
    assert.match(read("CMakeLists.txt"), /install\(DIRECTORY shaders\/ DESTINATION \$\{CMAKE_INSTALL_DATADIR\}\/marion\/shaders\)/);
    assert.match(read("scenes/CMakeLists.txt"), /LIBRARY DESTINATION lib\/marion\/scenes/);
    // libmarion-core and libmarion-pipeline are found through the programs' RUNPATH.
    assert.match(read("CMakeLists.txt"), /set\(CMAKE_INSTALL_RPATH "\$ORIGIN\/\.\.\/\$\{CMAKE_INSTALL_LIBDIR\}"\)/,
                 "the installed programs have no RUNPATH to their lib/");
});

test("port, health check, stop signal and entrypoint", () => {
    const env = stageEnv(instructions, runtime);
    assert.deepEqual(inRuntime("EXPOSE").map((i) => i.args), ["8080"]);
    // The health check is deploy/healthcheck.sh, which follows the port
    // (its behaviour is tested below) and needs curl.
    const [health] = inRuntime("HEALTHCHECK");
    assert.ok(health?.json, "HEALTHCHECK ... CMD [exec form]");
    assert.deepEqual(health.json, [HEALTHCHECK_TARGET], "the HEALTHCHECK runs deploy/healthcheck.sh");
    assert.ok(aptPackages(instructions, runtime).has("curl"), "the health check's curl is not installed");
    assert.deepEqual(inRuntime("STOPSIGNAL").map((i) => i.args), ["SIGTERM"]);
    const [entry] = inRuntime("ENTRYPOINT");
    assert.ok(entry?.json, "ENTRYPOINT in exec form (so marion-server is PID 1 and gets SIGTERM)");
    assert.match(entry.json[0], /(^|\/)marion-server$/);
    // Host and port come from the environment, so that every option can be
    // appended after the image name (giving --host twice is refused).
    assert.equal(entry.json.length, 1, "options in the ENTRYPOINT could not be given again");
    assert.equal(env.MARION_HOST, "0.0.0.0");
    assert.equal(env.MARION_PORT, "8080");
    assert.match(read("server/src/main.cpp"), /getenv\("MARION_HOST"\)/);
    assert.match(read("server/src/main.cpp"), /getenv\("MARION_PORT"\)/);
    // The web client is installed beside the programs, where the server
    // looks for it, and copied into the build stage for that.
    assert.match(read("server/CMakeLists.txt"), /web-client\/ DESTINATION \$\{CMAKE_INSTALL_DATADIR\}\/marion\/web-client/);
    assert.match(read("server/src/main.cpp"), /"share\/marion\/web-client"/);
    const copies = instructions.filter((i) => i.stage === 0 && i.keyword === "COPY").map((i) => i.args);
    assert.ok(copies.includes("web-client/ web-client/"), "web-client/ is not in the build stage");
});

// Where the binaries are: MARION_DEPLOY_BINARIES (':'-separated, set by
// tests/deploy/CMakeLists.txt), else the release build tree when there is one.
function builtBinaries() {
    if (process.env.MARION_DEPLOY_BINARIES) {
        return process.env.MARION_DEPLOY_BINARIES.split(":").filter(Boolean);
    }
    const release = path.join(ROOT, "build/release");
    const files = ["server/marion-server", "tools/marion-render", "tools/marion-data",
                   "pipeline/libmarion-core.so.0", "pipeline/libmarion-pipeline.so.0"]
        .map((name) => path.join(release, name));
    const scenes = path.join(release, "scenes");
    if (fs.existsSync(scenes)) {
        files.push(...fs.readdirSync(scenes).filter((n) => n.endsWith(".so")).map((n) => path.join(scenes, n)));
    }
    return files.filter((file) => fs.existsSync(file));
}

test("the runtime stage has a package for every library the built programs link", (t) => {
    const binaries = builtBinaries();
    if (binaries.length === 0) {
        t.skip("no built binaries (build the release preset, or set MARION_DEPLOY_BINARIES)");
        return;
    }
    if (!canMapLibraries()) {
        t.skip("readelf, ldd or dpkg missing");
        return;
    }
    // In debian:12-slim already: apt links the C++ runtime, dpkg pre-depends
    // on the compression libraries (which a build without --as-needed, such
    // as the clang presets, links through libpng and libtiff).
    const base = new Set(["libc6", "libstdc++6", "libgcc-s1", "zlib1g", "liblzma5", "libzstd1", "libbz2-1.0"]);
    // Installed for what is loaded at run time rather than linked.
    const loaded = new Map([
        ["libegl-mesa0", "Mesa's EGL vendor library, loaded by glvnd"],
        ["libgl1-mesa-dri", "Mesa's drivers: llvmpipe without a GPU"],
        ["libglvnd0", "glvnd's dispatch (libEGL and libOpenGL link it)"],
        ["curl", "the HEALTHCHECK"],
        ["ffmpeg", "spawned by the render jobs to encode MP4"],
    ]);
    const installed = aptPackages(instructions, runtime);
    const links = []; // [binary, soname, path]
    const problems = [];
    for (const binary of binaries) {
        const resolved = resolvedLibraries(binary);
        for (const soname of neededSonames(binary)) {
            if (/^libmarion-/.test(soname)) {
                continue; // built here, in /opt/marion/lib in the image
            }
            const where = resolved.get(soname);
            if (!where || where === "not") {
                problems.push(`${path.basename(binary)}: ${soname} not found by ldd`);
            } else {
                links.push([path.basename(binary), soname, where]);
            }
        }
    }
    const owners = packagesOf(new Set(links.map(([, , where]) => where)));
    const needed = new Map();
    for (const [binary, soname, where] of links) {
        const name = owners.get(where);
        if (!name) {
            problems.push(`${binary}: ${soname} (${where}) belongs to no package`);
            continue;
        }
        needed.set(name, [...(needed.get(name) ?? []), `${binary}: ${soname}`]);
    }
    assert.deepEqual(problems, []);
    const missing = [...needed.keys()].filter((name) => !base.has(name) && !installed.has(name))
        .map((name) => `${name} (${needed.get(name).join(", ")})`);
    assert.deepEqual(missing, [], "packages the runtime stage does not install");
    const unexplained = [...installed].filter((name) => !needed.has(name) && !loaded.has(name));
    assert.deepEqual(unexplained, [], "runtime packages nothing links (add the reason to `loaded` or drop them)");
});

test("the health check follows the port: the image sets MARION_PORT_FILE, the server writes it", () => {
    assert.ok(HEALTHCHECK_TARGET, "the runtime stage does not COPY deploy/healthcheck.sh");
    assert.ok(HEALTHCHECK_TARGET.startsWith("/opt/marion/bin/"), HEALTHCHECK_TARGET);
    assert.ok(fs.statSync(path.join(DEPLOY, "healthcheck.sh")).mode & 0o111,
              "deploy/healthcheck.sh is not executable (COPY keeps the mode)");
    const file = stageEnv(instructions, runtime).MARION_PORT_FILE;
    assert.ok(file, "MARION_PORT_FILE is not set in the runtime stage");
    // /tmp: writable by uid 10001 in the image, and an emptyDir under the
    // Deployment's read-only root filesystem.
    assert.equal(path.posix.dirname(file), "/tmp");
    const deployment = read("deploy/k8s/deployment.yaml");
    assert.match(deployment, /readOnlyRootFilesystem: true/);
    assert.match(deployment, /mountPath: \/tmp\n/, "deploy/k8s mounts nothing writable on /tmp");
    const main = read("server/src/main.cpp");
    assert.match(main, /getenv\("MARION_PORT_FILE"\)/);
    assert.match(main, /\("port-file", po::value\(&portFile\)/);
    assert.match(read("deploy/healthcheck.sh"), /MARION_PORT_FILE/);
});

// deploy/healthcheck.sh run here against a stand-in for marion-server, with
// the port file the way the server leaves it: exit 0 only when /healthz
// answers 200 on the port the file names.
const haveCurl = ["/usr/bin/curl", "/bin/curl"].some((file) => fs.existsSync(file));

function runHealthcheck(env) {
    return new Promise((resolve) => {
        const child = spawn("/bin/sh", [path.join(DEPLOY, "healthcheck.sh")],
                            { env: { PATH: process.env.PATH, ...env }, stdio: ["ignore", "ignore", "pipe"] });
        let stderr = "";
        child.stderr.on("data", (chunk) => { stderr += chunk; });
        child.on("close", (code) => resolve({ code, stderr }));
    });
}

function listen(status) {
    return new Promise((resolve) => {
        const server = http.createServer((request, response) => {
            response.writeHead(request.url === "/healthz" ? status : 404).end("ok\n");
        });
        server.listen(0, "127.0.0.1", () => resolve(server));
    });
}

test("deploy/healthcheck.sh checks /healthz on the port in MARION_PORT_FILE", { skip: !haveCurl && "no curl" }, async () => {
    const folder = fs.mkdtempSync(path.join(os.tmpdir(), "marion-healthcheck-"));
    const healthy = await listen(200);
    const failing = await listen(503);
    const closed = await listen(200);
    const closedPort = closed.address().port;
    await new Promise((resolve) => closed.close(resolve));
    try {
        const file = path.join(folder, "port");
        const check = async (content, expectOk, why) => {
            if (content === null) {
                fs.rmSync(file, { force: true });
            } else {
                fs.writeFileSync(file, content);
            }
            const { code, stderr } = await runHealthcheck({ MARION_PORT_FILE: file });
            assert.equal(code === 0, expectOk, `${why}: exit ${code}, ${stderr}`);
            return stderr;
        };
        await check(`${healthy.address().port}\n`, true, "the port of a server answering 200");
        await check(`${failing.address().port}\n`, false, "a server answering 503");
        await check(`${closedPort}\n`, false, "a port nobody listens on");
        assert.match(await check("", false, "an empty file (before the bind)"), /not listening/);
        assert.match(await check(null, false, "no file"), /missing/);
        assert.match(await check("80 80\n", false, "not a number"), /not a port number/);
        const unset = await runHealthcheck({});
        assert.notEqual(unset.code, 0);
        assert.match(unset.stderr, /MARION_PORT_FILE is not set/);
    } finally {
        healthy.close();
        failing.close();
        fs.rmSync(folder, { recursive: true, force: true });
    }
});
