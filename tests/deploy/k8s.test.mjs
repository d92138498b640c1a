// deploy/k8s without a cluster: every document is valid against the
// Kubernetes API schemas of kubernetes-models and names no field its type
// lacks, and the manifests fit each other, the image and the server: the pod
// asks for a GPU, its probes reach /readyz and /healthz on its port, the grace
// period outlasts the graceful stop, the Service, PodDisruptionBudget and
// autoscaler find the pods, the ingress keeps WebSockets open and sends a
// guided tour's connections to one pod (by a key the controller's
// http-snippet makes: the tour's id, else one per request), and the
// autoscaler's metric is one the adapter rule serves from a series recorded
// from a gauge the server exports.

import assert from "node:assert/strict";
import fs from "node:fs";
import path from "node:path";
import { test } from "node:test";
import { parse } from "yaml";

import { ConfigMap } from "kubernetes-models/v1/ConfigMap";
import { Deployment } from "kubernetes-models/apps/v1/Deployment";
import { HorizontalPodAutoscaler } from "kubernetes-models/autoscaling/v2/HorizontalPodAutoscaler";
import { Ingress } from "kubernetes-models/networking.k8s.io/v1/Ingress";
import { PodDisruptionBudget } from "kubernetes-models/policy/v1/PodDisruptionBudget";
import { Service } from "kubernetes-models/v1/Service";

import {
    K8S, ROOT, closePhaseSeconds, defaultDrainSeconds, k8sFiles, optionValue, parseDockerfile, read,
    readYamlDocuments, selects, stageEnv, unknownFields,
} from "./deployfiles.mjs";

// The kinds deploy/k8s may hold, with their model classes and modules.
const MODELS = {
    "apps/v1/Deployment": [Deployment, "kubernetes-models/apps/v1/Deployment"],
    "v1/Service": [Service, "kubernetes-models/v1/Service"],
    "v1/ConfigMap": [ConfigMap, "kubernetes-models/v1/ConfigMap"],
    "networking.k8s.io/v1/Ingress": [Ingress, "kubernetes-models/networking.k8s.io/v1/Ingress"],
    "autoscaling/v2/HorizontalPodAutoscaler":
        [HorizontalPodAutoscaler, "kubernetes-models/autoscaling/v2/HorizontalPodAutoscaler"],
    "policy/v1/PodDisruptionBudget": [PodDisruptionBudget, "kubernetes-models/policy/v1/PodDisruptionBudget"],
};
const KUSTOMIZATION = "kustomize.config.k8s.io/v1beta1/Kustomization";

const files = k8sFiles();
const documents = files.flatMap((file) =>
    readYamlDocuments(path.join(K8S, file)).map((object) => ({ file, object, type: `${object.apiVersion}/${object.kind}` })));
const only = (type) => {
    const found = documents.filter((d) => d.type === type);
    assert.equal(found.length, 1, `deploy/k8s holds ${found.length} ${type}, not one`);
    return found[0].object;
};

const deployment = only("apps/v1/Deployment");
const service = only("v1/Service");
const ingress = only("networking.k8s.io/v1/Ingress");
const hpa = only("autoscaling/v2/HorizontalPodAutoscaler");
const pdb = only("policy/v1/PodDisruptionBudget");
// Two ConfigMaps, each for another namespace: the adapter's rules and the
// ingress controller's tour routing.
const configMap = (key) => {
    const found = documents.filter((d) => d.type === "v1/ConfigMap" && d.object.data?.[key] !== undefined);
    assert.equal(found.length, 1, `deploy/k8s holds ${found.length} ConfigMaps with ${key}, not one`);
    return found[0].object;
};
const adapter = configMap("config.yaml");
const tourRouting = configMap("http-snippet");
const pod = deployment.spec.template;
const container = pod.spec.containers.find((c) => c.name === "marion-server");

test("every document is a known kind and valid against its API schema", () => {
    assert.ok(files.length >= 7, `deploy/k8s: ${files.join(", ")}`);
    for (const { file, object, type } of documents) {
        if (type === KUSTOMIZATION) {
            continue;
        }
        assert.ok(MODELS[type], `${file}: ${type} is not a kind these tests know`);
        const [Model] = MODELS[type];
        assert.doesNotThrow(() => new Model(object).validate(), `${file}: ${type} ${object.metadata?.name}`);
    }
});

test("no document names a field its type does not have (kubectl --validate=strict)", () => {
    for (const { file, object, type } of documents) {
        if (MODELS[type]) {
            assert.deepEqual(unknownFields(MODELS[type][1], object), [], `${file}: unknown fields`);
        }
    }
});

test("the checks catch a broken object (the validators run)", () => {
    const broken = structuredClone(deployment);
    broken.spec.template.spec.containers[0].ports[0].containerPort = "eighty";
    assert.throws(() => new Deployment(broken).validate(), /containerPort/);
    const misspelt = structuredClone(deployment);
    misspelt.spec.template.spec.containers[0].readinesProbe = misspelt.spec.template.spec.containers[0].readinessProbe;
    assert.deepEqual(unknownFields("kubernetes-models/apps/v1/Deployment", misspelt),
                     ["Deployment.spec.template.spec.containers[0].readinesProbe"]);
});

test("kustomization.yaml lists every manifest of the namespace, and only those", () => {
    const kustomization = only(KUSTOMIZATION);
    const listed = [...kustomization.resources].sort();
    for (const name of listed) {
        assert.ok(fs.existsSync(path.join(K8S, name)), `kustomization.yaml: ${name} does not exist`);
    }
    // The adapter rule and the controller's snippet live in those programs'
    // namespaces, applied on their own.
    const elsewhere = [adapter, tourRouting].map((object) => {
        assert.ok(object.metadata.namespace, `ConfigMap ${object.metadata.name} names no namespace`);
        return documents.find((d) => d.object === object).file;
    });
    const expected = files.filter((f) => f !== "kustomization.yaml" && !elsewhere.includes(f));
    assert.deepEqual(listed, expected);
    assert.ok(kustomization.images.some((image) => container.image.startsWith(image.name + ":")),
              "kustomization.yaml's images do not name the Deployment's image");
});

test("the pod asks for one NVIDIA GPU and the graphics driver capability", () => {
    assert.equal(String(container.resources.limits["nvidia.com/gpu"]), "1");
    // Extended resources: a request must equal the limit.
    assert.equal(String(container.resources.requests?.["nvidia.com/gpu"] ?? "1"), "1");
    const env = Object.fromEntries(container.env.map((e) => [e.name, e.value ?? e.valueFrom]));
    assert.ok(env.NVIDIA_DRIVER_CAPABILITIES.split(",").includes("graphics"),
              "without graphics the container toolkit injects no EGL driver");
    // Set by the device plugin to the GPU it hands out; setting it here
    // would override that.
    assert.equal(env.NVIDIA_VISIBLE_DEVICES, undefined);
});

test("the operator token is the file --operator-token-file names, from the Secret's key token", () => {
    const env = new Map(container.env.map((e) => [e.name, e]));
    // Not the variable as well: the server refuses both.
    assert.equal(env.get("MARION_OPERATOR_TOKEN"), undefined);
    const file = optionValue(container.args ?? [], "--operator-token-file");
    assert.ok(file?.startsWith("/"), `--operator-token-file ${file}`);
    // A folder mount (a subPath mount would not see a rotated Secret).
    const mount = container.volumeMounts.find((m) => !m.subPath && file.startsWith(m.mountPath.replace(/\/?$/, "/")));
    assert.ok(mount, `no volume is mounted above ${file}`);
    assert.equal(mount.readOnly, true, "the token's mount is writable");
    const volume = pod.spec.volumes.find((v) => v.name === mount.name);
    assert.equal(volume?.secret?.secretName, "marion-operator", `${mount.name} is not the Secret marion-operator`);
    assert.notEqual(volume.secret.optional, true, "without the Secret the server would not start");
    // Without items every key is a file of its name.
    const name = file.slice(mount.mountPath.replace(/\/?$/, "/").length);
    const key = volume.secret.items ? volume.secret.items.find((item) => item.path === name)?.key : name;
    assert.equal(key, "token", `${file} is not the Secret's key token`);
    const mode = volume.secret.items?.find((item) => item.path === name)?.mode ?? volume.secret.defaultMode ?? 0o644;
    assert.equal(mode & 0o007, 0, `mode ${mode.toString(8)}: others may read the token`);
    // The files are root's; the server reads them through the pod's fsGroup.
    assert.ok((mode & 0o040) !== 0 && pod.spec.securityContext.fsGroup !== undefined,
              `mode ${mode.toString(8)}: the pod's user cannot read the token`);
    // The Secret the docs tell the operator to create.
    assert.match(read("docs/operations.md"), /create secret generic marion-operator --from-literal=token=/);
});

test("the probes: startup and readiness on /readyz, liveness on /healthz, on the container's port", () => {
    const ports = new Set(container.ports.flatMap((p) => [p.name, p.containerPort]));
    assert.ok(ports.has(8080), "the container port is the image's 8080");
    for (const [probe, route] of [["startupProbe", "/readyz"], ["readinessProbe", "/readyz"], ["livenessProbe", "/healthz"]]) {
        const get = container[probe]?.httpGet;
        assert.ok(get, `${probe} is not an httpGet`);
        assert.equal(get.path, route, probe);
        assert.ok(ports.has(get.port), `${probe} port ${get.port} is not a container port`);
    }
    // The data load and the cost table take time: the startup probe allows
    // minutes before liveness takes over.
    const startup = container.startupProbe;
    assert.ok(startup.periodSeconds * startup.failureThreshold >= 300,
              "the startup probe gives up in under 5 minutes");
    const live = container.livenessProbe;
    assert.ok((live.periodSeconds ?? 10) * (live.failureThreshold ?? 3) >= 20,
              "liveness gives up within 20 s: a long frame could restart the pod");
});

test("the grace period outlasts preStop, the drain and the closing of the WebSockets", () => {
    const drain = Number(optionValue(container.args ?? [], "--drain-timeout") ?? defaultDrainSeconds());
    assert.ok(Number.isFinite(drain) && drain > 0, `--drain-timeout ${drain}`);
    const preStop = container.lifecycle?.preStop;
    let pause = 0;
    if (preStop) {
        const command = preStop.exec?.command ?? [];
        assert.match(command[0] ?? "", /(^|\/)sleep$/, "preStop is a pause, not an action on the server");
        pause = Number(command[1]);
        assert.ok(fs.existsSync(command[0]) || command[0] === "/bin/sleep", `${command[0]} not in the image`);
    }
    const budget = pause + drain + closePhaseSeconds();
    assert.ok(pod.spec.terminationGracePeriodSeconds > budget,
              `terminationGracePeriodSeconds ${pod.spec.terminationGracePeriodSeconds} <= ${pause} s preStop + ` +
              `${drain} s drain + ${closePhaseSeconds()} s closing`);
});

test("the pod runs as the image's non-root user, with the folders it writes mounted", () => {
    const dockerfile = parseDockerfile(read("deploy/Dockerfile"));
    const runtime = dockerfile.filter((i) => i.keyword === "FROM").length - 1;
    const [uid] = dockerfile.find((i) => i.stage === runtime && i.keyword === "USER").args.split(":");
    const security = pod.spec.securityContext;
    assert.equal(security.runAsNonRoot, true);
    assert.equal(String(security.runAsUser), uid, "runAsUser is not the image's USER");
    const own = container.securityContext;
    assert.equal(own.allowPrivilegeEscalation, false);
    assert.ok(own.capabilities.drop.includes("ALL"));
    const mounts = new Map(container.volumeMounts.map((m) => [m.mountPath, m.name]));
    const cache = stageEnv(dockerfile, runtime).MARION_CACHE_DIR;
    assert.ok(mounts.has(cache), `the cache ${cache} is not mounted`);
    if (own.readOnlyRootFilesystem) {
        // Scene plugins are loaded from private copies in the temporary
        // folder (RenderServer.cpp: temp_directory_path() / marion-scenes-PID).
        assert.match(read("server/src/network/RenderServer.cpp"), /temp_directory_path\(\) \/ \("marion-scenes-"/);
        assert.ok(mounts.has("/tmp"), "a read-only root needs a writable /tmp");
    }
    const volumes = new Set(pod.spec.volumes.map((v) => v.name));
    for (const name of mounts.values()) {
        assert.ok(volumes.has(name), `volumeMount ${name} has no volume`);
    }
});

test("Prometheus scrapes /metrics on the container's port", () => {
    const annotations = pod.metadata.annotations;
    assert.equal(annotations["prometheus.io/scrape"], "true");
    assert.equal(annotations["prometheus.io/path"], "/metrics");
    assert.ok(container.ports.some((p) => String(p.containerPort) === annotations["prometheus.io/port"]));
});

test("the Service, the PodDisruptionBudget and the Deployment select the pods", () => {
    const labels = pod.metadata.labels;
    assert.ok(selects(deployment.spec.selector, labels), "the Deployment's selector");
    assert.ok(selects(service.spec.selector, labels), "the Service's selector");
    assert.ok(selects(pdb.spec.selector, labels), "the PodDisruptionBudget's selector");
    const target = service.spec.ports[0].targetPort;
    assert.ok(container.ports.some((p) => p.name === target || p.containerPort === target),
              `the Service's targetPort ${target} is not a container port`);
    // A budget that allows no eviction blocks every node drain.
    if (pdb.spec.minAvailable !== undefined) {
        assert.ok(Number(pdb.spec.minAvailable) < hpa.spec.minReplicas, "minAvailable >= minReplicas");
    } else {
        assert.ok(Number(pdb.spec.maxUnavailable) >= 1);
    }
});

test("the ingress holds WebSockets open and sends a tour's connections, and the studio's, to one pod", () => {
    const annotations = ingress.metadata.annotations;
    for (const name of ["proxy-read-timeout", "proxy-send-timeout"]) {
        const seconds = Number(annotations[`nginx.ingress.kubernetes.io/${name}`]);
        assert.ok(seconds >= 3600, `${name} ${seconds}: nginx closes quiet WebSockets after it`);
    }
    // ingress-nginx picks cookie affinity over upstream-hash-by when both are set.
    assert.equal(annotations["nginx.ingress.kubernetes.io/affinity"], undefined);
    assert.equal(annotations["nginx.ingress.kubernetes.io/upstream-hash-by-subset"], undefined);
    // The hash key: one variable, which the controller's http-snippet maps
    // from the path (the studio's requests share one key) and otherwise
    // from the URL's tour, falling back to the request's own random id (an
    // empty key would send every request without a tour to one pod).
    // tests/server/test_nginx.py runs the snippet in nginx.
    const key = /^\$(\w+)$/.exec(annotations["nginx.ingress.kubernetes.io/upstream-hash-by"] ?? "");
    assert.ok(key, "upstream-hash-by is not one variable");
    const snippet = tourRouting.data["http-snippet"];
    const mapOf = (source, target) => {
        const map = new RegExp(`map\\s+\\$${source}\\s+\\$${target}\\s*\\{([^}]*)\\}`).exec(snippet);
        assert.ok(map, `the controller's http-snippet maps no $${source} to $${target}`);
        return Object.fromEntries(map[1].split(";").map((e) => e.trim().split(/\s+/))
            .filter((e) => e.length === 2));
    };
    const byPath = mapOf("uri", key[1]);
    assert.equal(byPath["~^/api/(views|stories|render-jobs)(/|$)"], "studio");
    const tourKey = /^\$(\w+)$/.exec(byPath.default ?? "");
    assert.ok(tourKey, `$${key[1]}'s default is not one variable`);
    assert.deepEqual(mapOf("arg_tour", tourKey[1]), { default: "$arg_tour", "''": "$request_id" });
    assert.equal(tourRouting.metadata.namespace, "ingress-nginx");
    assert.equal(ingress.spec.ingressClassName, "nginx");
    const backends = ingress.spec.rules.flatMap((rule) => rule.http.paths.map((p) => p.backend.service));
    assert.ok(backends.length > 0);
    for (const backend of backends) {
        assert.equal(backend.name, service.metadata.name);
        assert.ok(service.spec.ports.some((p) => p.name === backend.port.name || p.port === backend.port.number),
                  `the ingress's port ${JSON.stringify(backend.port)} is not a Service port`);
    }
    // The WebSocket origin check lets the ingress's own pages in.
    const origins = (optionValue(container.args ?? [], "--allowed-origins") ?? "").split(",").filter(Boolean);
    if (origins.length > 0) {
        for (const rule of ingress.spec.rules) {
            assert.ok(origins.includes(`https://${rule.host}`), `--allowed-origins lacks https://${rule.host}`);
        }
    }
});

test("the autoscaler scales the Deployment on the adapter's per-pod marion_worker_load", () => {
    assert.deepEqual(hpa.spec.scaleTargetRef,
                     { apiVersion: "apps/v1", kind: "Deployment", name: deployment.metadata.name });
    assert.ok(hpa.spec.minReplicas >= 1 && hpa.spec.minReplicas <= hpa.spec.maxReplicas);
    const metrics = hpa.spec.metrics.filter((m) => m.type === "Pods");
    assert.equal(metrics.length, 1);
    const { metric, target } = metrics[0].pods;
    assert.equal(target.type, "AverageValue");
    // The adapter serves a series of Prometheus as that per-pod metric...
    const rules = parse(adapter.data["config.yaml"]).rules;
    const rule = rules.find((r) => r.name?.as === metric.name);
    assert.ok(rule, `no adapter rule exposes ${metric.name}`);
    const series = /^([\w:]+)\{/.exec(rule.seriesQuery)?.[1];
    assert.match(series ?? "", new RegExp(rule.name.matches), "the rule's name.matches misses its own series");
    assert.deepEqual(rule.resources.overrides, { namespace: { resource: "namespace" }, pod: { resource: "pod" } });
    assert.match(rule.metricsQuery, /<<\.Series>>\{<<\.LabelMatchers>>\}/);
    assert.match(rule.metricsQuery, /by \(<<\.GroupBy>>\)/);
    // ...recorded by deploy/prometheus/marion.rules.yml, keeping the labels
    // the overrides map (an aggregation "without" the worker, not "by")...
    const recorded = parse(read("deploy/prometheus/marion.rules.yml")).groups
        .flatMap((group) => group.rules).find((r) => r.record === series);
    assert.ok(recorded, `deploy/prometheus/marion.rules.yml records no ${series}`);
    assert.match(recorded.expr, /^\w+ without \(worker\) /);
    // ...from a gauge the server exports.
    const gauge = /\b(marion_\w+)\[/.exec(recorded.expr)?.[1];
    const metricsSource = read("server/src/service/Metrics.cpp");
    assert.ok(metricsSource.includes(`header(out, "${gauge}", "gauge"`),
              `server/src/service/Metrics.cpp exports no gauge ${gauge}`);
});

test("the manifests point at files that exist", () => {
    assert.ok(fs.existsSync(path.join(ROOT, "deploy/Dockerfile")));
    assert.equal(container.command, undefined, "command would replace the image's ENTRYPOINT");
});
