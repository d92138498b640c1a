"""The shipped Prometheus files of deploy/prometheus, and the loopback
stand-in for Kubernetes service discovery that check_prometheus.py and
test_prometheus.py share.

Debian's prometheus and promtool are built without Kubernetes service
discovery (`kubernetes_sd_configs` is an unknown field to them), so the
kubernetes-pods job of deploy/prometheus/kubernetes.yml runs here with its
discovery replaced by static targets that carry the meta labels Kubernetes
discovery (role: pod) gives a pod: its namespace, name, labels and
annotations, taken from deploy/k8s/deployment.yaml's pod template, and its
address, the pod's IP with the container port. Everything else of the job,
its relabelling above all, is the shipped one."""
import copy
import pathlib
import re

import yaml

ROOT = pathlib.Path(__file__).resolve().parents[2]
PROMETHEUS_DIR = ROOT / "deploy" / "prometheus"
HOST_CONFIG = PROMETHEUS_DIR / "prometheus.yml"
KUBERNETES_CONFIG = PROMETHEUS_DIR / "kubernetes.yml"
RULES = PROMETHEUS_DIR / "marion.rules.yml"
RULES_TEST = PROMETHEUS_DIR / "marion.rules.test.yml"
DEPLOYMENT = ROOT / "deploy" / "k8s" / "deployment.yaml"
ADAPTER_RULES = ROOT / "deploy" / "k8s" / "prometheus-adapter-rules.yaml"
HPA = ROOT / "deploy" / "k8s" / "hpa.yaml"


def load(path):
    with open(path, encoding="utf-8") as file:
        return yaml.safe_load(file)


def deployment_pod_template():
    """The pod template of deploy/k8s/deployment.yaml."""
    for document in yaml.safe_load_all(DEPLOYMENT.read_text(encoding="utf-8")):
        if document and document.get("kind") == "Deployment":
            return document["spec"]["template"]
    raise AssertionError(f"{DEPLOYMENT}: no Deployment")


def meta_name(name):
    """A Kubernetes label or annotation name as Prometheus's discovery spells
    it in a meta label: every character outside [a-zA-Z0-9_] becomes _."""
    return re.sub(r"[^a-zA-Z0-9_]", "_", name)


def discovered_pod(namespace, name, ip, labels, annotations, container_port):
    """The target Kubernetes discovery (role: pod) makes of one container port
    of a pod: (address, meta labels)."""
    meta = {
        "__meta_kubernetes_namespace": namespace,
        "__meta_kubernetes_pod_name": name,
        "__meta_kubernetes_pod_ip": ip,
        "__meta_kubernetes_pod_phase": "Running",
        "__meta_kubernetes_pod_ready": "true",
        "__meta_kubernetes_pod_container_name": "marion-server",
        "__meta_kubernetes_pod_container_port_number": str(container_port),
    }
    for key, value in labels.items():
        meta[f"__meta_kubernetes_pod_label_{meta_name(key)}"] = str(value)
        meta[f"__meta_kubernetes_pod_labelpresent_{meta_name(key)}"] = "true"
    for key, value in annotations.items():
        meta[f"__meta_kubernetes_pod_annotation_{meta_name(key)}"] = str(value)
        meta[f"__meta_kubernetes_pod_annotationpresent_{meta_name(key)}"] = "true"
    return f"{ip}:{container_port}", meta


def without_discovery(job, targets):
    """A copy of a scrape job whose kubernetes_sd_configs is replaced by
    static targets [(address, meta labels)]; its relabelling is kept."""
    job = copy.deepcopy(job)
    if job.pop("kubernetes_sd_configs", None) is None:
        raise AssertionError(f"job {job.get('job_name')}: no kubernetes_sd_configs to stand in for")
    job["static_configs"] = [{"targets": [address], "labels": labels}
                             for address, labels in targets]
    return job


def config_with(config, jobs, rule_files, interval=None):
    """The shipped configuration `config` with its scrape jobs replaced by
    `jobs` and its rule files by absolute paths; with `interval`, the scrape
    and evaluation intervals too."""
    config = copy.deepcopy(config)
    config["scrape_configs"] = jobs
    config["rule_files"] = [str(path) for path in rule_files]
    if interval:
        config.setdefault("global", {})
        config["global"]["scrape_interval"] = interval
        config["global"]["evaluation_interval"] = interval
    return config


def rule_files_of(path):
    """The rule files a shipped configuration names, resolved as Prometheus
    does: relative to the configuration's folder."""
    return [(path.parent / name).resolve() for name in load(path).get("rule_files", [])]


def adapter_rule(metric):
    """The prometheus-adapter rule that serves `metric`, from the ConfigMap's
    config.yaml."""
    config = yaml.safe_load(load(ADAPTER_RULES)["data"]["config.yaml"])
    for rule in config["rules"]:
        if rule.get("name", {}).get("as") == metric:
            return rule
    raise AssertionError(f"{ADAPTER_RULES}: no rule serves {metric}")


def hpa_pods_metric():
    """The name of the HorizontalPodAutoscaler's one Pods metric."""
    metrics = [m for m in load(HPA)["spec"]["metrics"] if m["type"] == "Pods"]
    if len(metrics) != 1:
        raise AssertionError(f"{HPA}: {len(metrics)} Pods metrics, not one")
    return metrics[0]["pods"]["metric"]["name"], metrics[0]["pods"]["target"]


def render_metrics_query(template, series, namespace, pods, group_by="pod"):
    """The PromQL prometheus-adapter makes of a rule's metricsQuery for the
    custom-metrics request of an HPA's Pods metric: the pods its selector
    matches, in one namespace, grouped by pod. <<.LabelMatchers>> names the
    namespace and the pods through the labels of the rule's resource
    overrides (here namespace and pod)."""
    matchers = f'namespace="{namespace}",pod=~"{"|".join(pods)}"'
    query = (template.replace("<<.Series>>", series).replace("<<.LabelMatchers>>", matchers)
             .replace("<<.GroupBy>>", group_by))
    if "<<" in query:
        raise AssertionError(f"metricsQuery {template!r}: a template field this test does not "
                             f"render is left in {query!r}")
    return query
