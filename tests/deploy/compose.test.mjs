// deploy/docker-compose.yml without Docker: it builds deploy/Dockerfile from
// the repository root, reserves NVIDIA GPUs with the graphics capability,
// waits longer than the graceful stop before SIGKILL, keeps the cache on a
// volume and takes the operator token from the environment.

import assert from "node:assert/strict";
import fs from "node:fs";
import path from "node:path";
import { test } from "node:test";

import {
    DEPLOY, ROOT, closePhaseSeconds, composeSeconds, defaultDrainSeconds, optionValue, parseDockerfile, read,
    readYamlDocuments, stageEnv,
} from "./deployfiles.mjs";

const [compose, ...rest] = readYamlDocuments(path.join(DEPLOY, "docker-compose.yml"));
const names = Object.keys(compose.services ?? {});
const service = compose.services?.["marion-server"];
const dockerfile = parseDockerfile(read("deploy/Dockerfile"));
const runtime = dockerfile.filter((i) => i.keyword === "FROM").length - 1;

test("one document with the marion-server service", () => {
    assert.equal(rest.length, 0);
    assert.deepEqual(names, ["marion-server"]);
});

test("it builds deploy/Dockerfile with the repository root as the context", () => {
    const context = path.resolve(DEPLOY, service.build.context);
    assert.equal(context, ROOT);
    assert.ok(fs.existsSync(path.join(context, service.build.dockerfile)), service.build.dockerfile);
    assert.equal(path.join(context, service.build.dockerfile), path.join(DEPLOY, "Dockerfile"));
});

test("it reserves NVIDIA GPUs with the graphics capability", () => {
    const devices = service.deploy?.resources?.reservations?.devices ?? [];
    const nvidia = devices.find((d) => d.driver === "nvidia");
    assert.ok(nvidia, "no nvidia device reservation");
    assert.ok(nvidia.count === "all" || Number(nvidia.count) >= 1 || (nvidia.device_ids ?? []).length > 0);
    // gpu selects the driver; graphics makes the toolkit inject the EGL driver
    // (the default capabilities are compute and utility).
    for (const capability of ["gpu", "graphics", "utility"]) {
        assert.ok(nvidia.capabilities.includes(capability), `capabilities lack ${capability}`);
    }
});

test("stop_grace_period outlasts the drain and the closing of the WebSockets", () => {
    const command = service.command ?? [];
    assert.ok(Array.isArray(command), "command in list form, appended to the ENTRYPOINT");
    const drain = Number(optionValue(command, "--drain-timeout") ?? defaultDrainSeconds());
    const grace = composeSeconds(service.stop_grace_period ?? "10s");
    assert.ok(grace > drain + closePhaseSeconds(),
              `stop_grace_period ${grace} s <= ${drain} s drain + ${closePhaseSeconds()} s closing`);
    assert.equal(service.stop_signal ?? "SIGTERM", "SIGTERM");
});

test("port, health check, cache volume and the operator token", () => {
    assert.ok(service.ports.some((p) => String(p).endsWith(":8080")), "the image's port 8080 is not published");
    // The image's own check, which follows the port the server listens on.
    const [imageCheck] = dockerfile.filter((i) => i.stage === runtime && i.keyword === "HEALTHCHECK");
    assert.deepEqual(service.healthcheck.test, ["CMD", ...imageCheck.json]);
    const cache = stageEnv(dockerfile, runtime).MARION_CACHE_DIR;
    const mounts = service.volumes.map((v) => String(v).split(":"));
    const named = mounts.find(([, target]) => target === cache);
    assert.ok(named, `nothing is mounted on the image's cache ${cache}`);
    assert.ok(named[0] in (compose.volumes ?? {}), `${named[0]} is not a named volume`);
    // Passed through from the shell, never written in the file.
    const environment = service.environment;
    const token = Array.isArray(environment)
        ? environment.find((e) => e.split("=")[0] === "MARION_OPERATOR_TOKEN")
        : `MARION_OPERATOR_TOKEN=${environment.MARION_OPERATOR_TOKEN ?? ""}`;
    assert.ok(token, "MARION_OPERATOR_TOKEN is not passed");
    assert.ok(token === "MARION_OPERATOR_TOKEN" || /^MARION_OPERATOR_TOKEN=\$\{MARION_OPERATOR_TOKEN[^}]*\}$/.test(token),
              `the token is not taken from the environment: ${token}`);
});
