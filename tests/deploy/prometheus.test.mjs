// deploy/prometheus and deploy/k8s/monitoring without a Prometheus or a
// cluster: the Prometheus Operator's PodMonitor and PrometheusRule validate
// against their CRD models and name no field their types lack, the PodMonitor
// scrapes the Deployment's pods where their annotations say, the
// PrometheusRule is marion.rules.yml, the rules read only metrics the server
// exports, and the plain Kubernetes job keeps the annotated pods and adds
// the labels the adapter rule maps. (promtool checks the Prometheus files
// themselves: deploy.promtool; Prometheus runs them: deploy.prometheus.)

import assert from "node:assert/strict";
import fs from "node:fs";
import path from "node:path";
import { test } from "node:test";
import { parse } from "yaml";

import { PodMonitor } from "@kubernetes-models/prometheus-operator/monitoring.coreos.com/v1/PodMonitor";
import { PrometheusRule } from "@kubernetes-models/prometheus-operator/monitoring.coreos.com/v1/PrometheusRule";

import { unknownCrdFields } from "./crdfields.mjs";
import { DEPLOY, K8S, read, readYamlDocuments, selects } from "./deployfiles.mjs";

const MONITORING = path.join(K8S, "monitoring");
const OPERATOR = "@kubernetes-models/prometheus-operator/monitoring.coreos.com/v1";
const MODELS = {
    "monitoring.coreos.com/v1/PodMonitor": [PodMonitor, `${OPERATOR}/PodMonitor`],
    "monitoring.coreos.com/v1/PrometheusRule": [PrometheusRule, `${OPERATOR}/PrometheusRule`],
};
const KUSTOMIZATION = "kustomize.config.k8s.io/v1beta1/Kustomization";

const files = fs.readdirSync(MONITORING).filter((name) => /\.ya?ml$/.test(name)).sort();
const documents = files.flatMap((file) => readYamlDocuments(path.join(MONITORING, file))
    .map((object) => ({ file, object, type: `${object.apiVersion}/${object.kind}` })));
const only = (type) => {
    const found = documents.filter((d) => d.type === type);
    assert.equal(found.length, 1, `deploy/k8s/monitoring holds ${found.length} ${type}, not one`);
    return found[0].object;
};
const podMonitor = only("monitoring.coreos.com/v1/PodMonitor");
const prometheusRule = only("monitoring.coreos.com/v1/PrometheusRule");

const deployment = readYamlDocuments(path.join(K8S, "deployment.yaml")).find((o) => o.kind === "Deployment");
const pod = deployment.spec.template;
const container = pod.spec.containers.find((c) => c.name === "marion-server");

const rulesFile = parse(read("deploy/prometheus/marion.rules.yml"));
const recordingRules = rulesFile.groups.flatMap((group) => group.rules);

// The metric families server/src/service/Metrics.cpp writes, with their types.
function exportedMetrics() {
    const source = read("server/src/service/Metrics.cpp");
    const families = new Map();
    for (const match of source.matchAll(/header\(out, "(marion_\w+)", "(\w+)"/g)) {
        families.set(match[1], match[2]);
    }
    for (const match of source.matchAll(/\.write\(out, "(marion_\w+)"/g)) {
        families.set(match[1], "histogram");
    }
    assert.ok(families.size > 10, "Metrics.cpp: the metric names were not found (its writer changed?)");
    return families;
}

test("the Operator's manifests are known kinds, valid against their CRD models, with no unknown field", () => {
    for (const { file, object, type } of documents) {
        if (type === KUSTOMIZATION) {
            continue;
        }
        assert.ok(MODELS[type], `${file}: ${type} is not a kind these tests know`);
        const [Model, module] = MODELS[type];
        assert.doesNotThrow(() => new Model(object).validate(), `${file}: ${type}`);
        assert.deepEqual(unknownCrdFields(module, object), [], `${file}: unknown fields`);
    }
});

test("the CRD checks catch a broken object (the validators run)", () => {
    const broken = structuredClone(podMonitor);
    broken.spec.podMetricsEndpoints = "http";
    assert.throws(() => new PodMonitor(broken).validate(), /podMetricsEndpoints/);
    const misspelt = structuredClone(podMonitor);
    misspelt.spec.podMetricsEndpoints[0].intervall = misspelt.spec.podMetricsEndpoints[0].interval;
    misspelt.metadata.lables = {};
    assert.deepEqual(unknownCrdFields(MODELS["monitoring.coreos.com/v1/PodMonitor"][1], misspelt),
                     ["PodMonitor.metadata.lables", "PodMonitor.spec.podMetricsEndpoints[0].intervall"]);
    const rule = structuredClone(prometheusRule);
    rule.spec.groups[0].rules[0].recrod = "x";
    assert.deepEqual(unknownCrdFields(MODELS["monitoring.coreos.com/v1/PrometheusRule"][1], rule),
                     ["PrometheusRule.spec.groups[0].rules[0].recrod"]);
});

test("monitoring/kustomization.yaml lists every manifest of the folder", () => {
    const kustomization = only(KUSTOMIZATION);
    assert.deepEqual([...kustomization.resources].sort(), files.filter((f) => f !== "kustomization.yaml"));
    // The namespace is the one marion-server is applied to (kubectl -n).
    for (const { object } of documents) {
        assert.equal(object.metadata?.namespace, undefined);
    }
});

test("the PodMonitor scrapes the Deployment's pods on the port and path their annotations name", () => {
    assert.ok(selects(podMonitor.spec.selector, pod.metadata.labels), "the PodMonitor's selector");
    const [endpoint, ...others] = podMonitor.spec.podMetricsEndpoints;
    assert.equal(others.length, 0);
    const port = container.ports.find((p) => p.name === endpoint.port);
    assert.ok(port, `the PodMonitor's port ${endpoint.port} is not a named container port`);
    const annotations = pod.metadata.annotations;
    assert.equal(String(port.containerPort), annotations["prometheus.io/port"]);
    assert.equal(endpoint.path ?? "/metrics", annotations["prometheus.io/path"]);
});

test("the PrometheusRule is deploy/prometheus/marion.rules.yml", () => {
    assert.deepEqual(prometheusRule.spec.groups, rulesFile.groups,
                     "deploy/k8s/monitoring/prometheusrule.yaml and deploy/prometheus/marion.rules.yml differ");
});

test("the recording rules read only metrics the server exports, and are named level:metric:operations", () => {
    const families = exportedMetrics();
    const records = new Set(recordingRules.map((r) => r.record));
    assert.equal(records.size, recordingRules.length, "a series is recorded twice");
    for (const rule of recordingRules) {
        assert.match(rule.record, /^[a-z_]+:marion_[a-z_]+:[a-z0-9_]+$/, `${rule.record}: not level:metric:operations`);
        const read = [...rule.expr.matchAll(/\b(marion_\w+?)(_bucket)?\[/g)];
        const recordedRead = [...rule.expr.matchAll(/\b(\w+:marion_\w+:\w+)\b/g)].map((m) => m[1]);
        assert.ok(read.length + recordedRead.length > 0, `${rule.record} reads no series`);
        for (const [, name, bucket] of read) {
            assert.ok(families.has(name), `${rule.record} reads ${name}, which Metrics.cpp does not export`);
            if (bucket) {
                assert.equal(families.get(name), "histogram", `${rule.record}: ${name} is no histogram`);
            } else if (/\brate\($/.test(rule.expr.slice(0, rule.expr.indexOf(name)))) {
                assert.equal(families.get(name), "counter", `${rule.record}: rate() of ${name}, not a counter`);
            }
        }
        for (const name of recordedRead) {
            assert.ok(records.has(name), `${rule.record} reads ${name}, which no rule records`);
        }
        // The metric part names what it was recorded from (the _total of a
        // counter dropped, as the naming convention has it).
        const metric = rule.record.split(":")[1];
        assert.ok(families.has(metric) || families.has(`${metric}_total`), `${rule.record}: ${metric} is not a metric`);
    }
});

test("kubernetes.yml scrapes the pods by the Deployment's annotations and labels namespace and pod", () => {
    const config = parse(fs.readFileSync(path.join(DEPLOY, "prometheus/kubernetes.yml"), "utf8"));
    assert.deepEqual(config.rule_files, ["marion.rules.yml"]);
    const [job, ...others] = config.scrape_configs;
    assert.equal(others.length, 0);
    assert.deepEqual(job.kubernetes_sd_configs, [{ role: "pod" }]);
    // Kubernetes service discovery's meta label of a pod annotation.
    const meta = (annotation) => `__meta_kubernetes_pod_annotation_${annotation.replace(/[^a-zA-Z0-9_]/g, "_")}`;
    const annotations = pod.metadata.annotations;
    const keep = job.relabel_configs.find((r) => r.action === "keep");
    assert.deepEqual(keep.source_labels, [meta("prometheus.io/scrape")]);
    assert.ok(new RegExp(`^(?:${keep.regex})$`).test(annotations["prometheus.io/scrape"]));
    const targets = new Map(job.relabel_configs.filter((r) => r.target_label).map((r) => [r.target_label, r]));
    assert.deepEqual(targets.get("__metrics_path__").source_labels, [meta("prometheus.io/path")]);
    assert.ok(targets.get("__address__").source_labels.includes(meta("prometheus.io/port")));
    // The labels prometheus-adapter-rules.yaml maps to Kubernetes resources.
    assert.deepEqual(targets.get("namespace").source_labels, ["__meta_kubernetes_namespace"]);
    assert.deepEqual(targets.get("pod").source_labels, ["__meta_kubernetes_pod_name"]);
});
