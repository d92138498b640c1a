#!/usr/bin/python3
"""Debian's prometheus scrapes two marion-server instances on loopback with
the shipped configuration and records the shipped rules; the recorded series
are read back through Prometheus's HTTP API, and prometheus-adapter's rule is
run against them as the autoscaler's request would run it (ctest
deploy.prometheus, label deploy: the release tier only).

What is shipped and what the test changes:
- deploy/prometheus/marion.rules.yml is loaded as it is.
- deploy/prometheus/prometheus.yml's job `marion` scrapes both instances: only
  its targets are replaced.
- deploy/prometheus/kubernetes.yml's job `kubernetes-pods` scrapes them too,
  as two pods of deploy/k8s/deployment.yaml in namespace `marion`: its
  Kubernetes discovery (absent from Debian's build) is replaced by static
  targets with the meta labels it would give those pods (prometheus_config.py),
  so the shipped relabelling itself adds the namespace and pod labels, takes
  the port from the prometheus.io/port annotation (the container port is
  8080; the annotation is the instance's loopback port, the one value changed)
  and drops a pod without the scrape annotation.
- The scrape and evaluation intervals are 1 s instead of 15 s.

Instance a (two workers) is kept busy by four connections; instance b renders
a few frames, half of them repeats the frame cache answers, and one bad
request. The recorded series must carry the expected labels (no worker) and
values that fit what the servers' own /metrics counted. Then the adapter
rule: its seriesQuery finds one series per pod with the labels its resource
overrides name, and its metricsQuery, rendered for the HPA's pods, gives each
pod the recorded load.

    /usr/bin/python3 tests/deploy/test_prometheus.py --server build/release/server/marion-server
"""
import asyncio
import json
import os
import pathlib
import signal
import socket
import subprocess
import sys
import tempfile
import time
import unittest
import urllib.parse
import urllib.request

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "server"))

import yaml  # noqa: E402

import marion_server  # noqa: E402
import prometheus_config as shipped  # noqa: E402
from marion_server import Client, MarionServer, die_with_parent, scaled, verbose  # noqa: E402

PROMETHEUS = "/usr/bin/prometheus"
NAMESPACE = "marion"
PODS = ("marion-server-6b8f9c7d4-a1b2c", "marion-server-6b8f9c7d4-d3e4f")
OTHER_POD = "other-app-5d6c7b8a9-x9y8z"  # no prometheus.io/scrape annotation
LOAD_CONNECTIONS = 4
LOAD_SECONDS = 2.5
PROMETHEUS_TIMEOUT_S = 20.0
SERIES_TIMEOUT_S = 15.0


def free_port():
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def camera(k):
    """A camera a little higher for each k: distinct render states."""
    return {"eye": [0, -30, 12 + 0.05 * k], "target": [0, 0, 0], "up": [0, 0, 1], "fov_deg": 40}


class Prometheus:
    """Debian's prometheus on a free loopback port, its TSDB in a temporary
    folder, with a configuration written there."""

    def __init__(self, config):
        self._tmp = tempfile.TemporaryDirectory(prefix="marion-prometheus-test-")
        folder = pathlib.Path(self._tmp.name)
        self.config_file = folder / "prometheus.yml"
        self.config_file.write_text(yaml.safe_dump(config, sort_keys=False))
        self.port = free_port()
        self.log = folder / "prometheus.log"
        self.args = [PROMETHEUS, f"--config.file={self.config_file}",
                     f"--storage.tsdb.path={folder / 'data'}",
                     f"--web.listen-address=127.0.0.1:{self.port}", "--log.level=warn"]
        self.process = None

    def start(self):
        with open(self.log, "w") as log:
            self.process = subprocess.Popen(self.args, stdin=subprocess.DEVNULL, stdout=log,
                                            stderr=subprocess.STDOUT, preexec_fn=die_with_parent)
        deadline = time.monotonic() + scaled(PROMETHEUS_TIMEOUT_S)
        while True:
            if self.process.poll() is not None:
                raise AssertionError(f"prometheus exited with {self.process.returncode}"
                                     + self.output())
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{self.port}/-/ready",
                                            timeout=2) as response:
                    if response.status == 200:
                        return self
            except OSError:
                pass
            if time.monotonic() > deadline:
                raise AssertionError("prometheus was not ready in time" + self.output())
            time.sleep(0.1)

    def output(self):
        text = self.log.read_text(errors="replace")[-4000:] if self.log.exists() else ""
        return f"\n--- prometheus ({' '.join(self.args)}) ---\n{text}--- end ---"

    def api(self, path, **params):
        """The `data` of a GET /api/v1/PATH answer; fails unless it succeeded."""
        query = urllib.parse.urlencode(params, doseq=True)
        url = f"http://127.0.0.1:{self.port}/api/v1/{path}?{query}"
        with urllib.request.urlopen(url, timeout=10) as response:
            answer = json.loads(response.read())
        if answer.get("status") != "success":
            raise AssertionError(f"GET {url}: {answer}")
        return answer["data"]

    def query(self, expr, at):
        """An instant vector as [(labels, value)], evaluated at time `at`."""
        data = self.api("query", query=expr, time=f"{at:.3f}")
        if data["resultType"] != "vector":
            raise AssertionError(f"{expr}: a {data['resultType']}, not a vector")
        return [(sample["metric"], float(sample["value"][1])) for sample in data["result"]]

    def stop(self):
        if self.process and self.process.poll() is None:
            self.process.send_signal(signal.SIGTERM)
            try:
                self.process.wait(timeout=scaled(10))
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        self._tmp.cleanup()


def loopback_config(instances):
    """The shipped jobs for the instances [MarionServer] (see the module's
    docstring)."""
    host = shipped.load(shipped.HOST_CONFIG)
    kubernetes = shipped.load(shipped.KUBERNETES_CONFIG)
    [host_job] = host["scrape_configs"]
    [pods_job] = kubernetes["scrape_configs"]
    host_job = dict(host_job)
    [static] = host_job["static_configs"]
    host_job["static_configs"] = [dict(static, targets=[f"127.0.0.1:{s.port}" for s in instances])]

    template = shipped.deployment_pod_template()
    labels = template["metadata"]["labels"]
    annotations = template["metadata"]["annotations"]
    container_port = template["spec"]["containers"][0]["ports"][0]["containerPort"]
    targets = [shipped.discovered_pod(NAMESPACE, pod, "127.0.0.1", labels,
                                      dict(annotations, **{"prometheus.io/port": str(s.port)}),
                                      container_port)
               for pod, s in zip(PODS, instances)]
    unannotated = {k: v for k, v in annotations.items() if not k.startswith("prometheus.io/")}
    targets.append(shipped.discovered_pod(NAMESPACE, OTHER_POD, "127.0.0.1", {"app": "other"},
                                          unannotated, instances[0].port))
    pods_job = shipped.without_discovery(pods_job, targets)
    rules = shipped.rule_files_of(shipped.HOST_CONFIG)
    return shipped.config_with(host, [host_job, pods_job], rules, interval="1s")


def counters(server):
    """The counters of one instance's /metrics this test compares with (a
    bucket of marion_render_seconds as ("le", bound))."""
    families, _ = server.metrics()
    buckets = {("le", marion_server.parse_value(labels["le"])): value
               for name, labels, value in families["marion_render_seconds"].samples
               if name == "marion_render_seconds_bucket"}
    return buckets | {
        "frames": families["marion_frames_total"].total(),
        "hits": families["marion_frame_cache_hits_total"].value(),
        "shared": families["marion_frame_cache_shared_total"].value(),
        "misses": families["marion_frame_cache_misses_total"].value(),
        "out_of_range": families["marion_errors_total"].value(code="out_of_range"),
    }


class PrometheusScrapeTest(unittest.IsolatedAsyncioTestCase):
    @classmethod
    def setUpClass(cls):
        cache = ["--frame-cache-mb", "16", "--max-render-rate", "1000"]
        cls.a = MarionServer(cache, workers=2)
        cls.b = MarionServer(cache, workers=1)
        cls.prometheus = None
        # One after the other, from this thread: a server dies with the
        # thread that started it (marion_server.die_with_parent).
        try:
            cls.a.start()
            cls.b.start()
        except AssertionError:
            cls.tearDownClass()
            raise
        cls.prometheus = Prometheus(loopback_config([cls.a, cls.b])).start()

    @classmethod
    def tearDownClass(cls):
        if cls.prometheus:
            cls.prometheus.stop()
        for server in (cls.a, cls.b):
            if server.process:
                server.stop()

    def instance(self, server):
        return f"127.0.0.1:{server.port}"

    async def wait_for(self, check, timeout, what):
        """Runs check() until it returns a true value; fails naming what."""
        deadline = time.monotonic() + scaled(timeout)
        while True:
            result = check()
            if result:
                return result
            if time.monotonic() > deadline:
                self.fail(f"timed out after {scaled(timeout):.0f} s waiting for {what}"
                          + self.prometheus.output())
            await asyncio.sleep(0.2)

    async def keep_busy(self, server, seconds):
        """LOAD_CONNECTIONS clients rendering distinct states back to back."""
        async def one(index):
            client = await Client.connect(server.ws_url)
            k = 0
            deadline = time.monotonic() + seconds
            try:
                while time.monotonic() < deadline:
                    k += 1
                    await client.frame(1000 * index + k, 320, 180,
                                       camera=camera(1000 * index + k))
            finally:
                await client.close()
            return k
        return sum(await asyncio.gather(*(one(i) for i in range(LOAD_CONNECTIONS))))

    async def few_frames(self, server):
        """Two states, each twice (a miss, then a hit), and one bad render."""
        client = await Client.connect(server.ws_url)
        try:
            for k in (1, 2, 1, 2):
                await client.frame(k, 160, 90, camera=camera(k))
            message, _ = await client.render(5, 0, 90)
            self.assertEqual(message.get("code"), "out_of_range", message)
        finally:
            await client.close()

    async def test_recorded_series_and_the_adapter_rule(self):
        started = time.monotonic()
        prometheus = self.prometheus
        expected_up = {("marion", self.instance(s)) for s in (self.a, self.b)}
        expected_up |= {("kubernetes-pods", self.instance(s)) for s in (self.a, self.b)}

        def all_up():
            up = prometheus.query("up", time.time())
            seen = {(m["job"], m["instance"]) for m, v in up if v == 1}
            return seen == expected_up and len(up) == len(expected_up)
        await self.wait_for(all_up, PROMETHEUS_TIMEOUT_S,
                            f"up == 1 for exactly {sorted(expected_up)}")
        # The relabelling: the pods' labels, the annotation's port, and the
        # pod without the scrape annotation left out.
        pods = {m["pod"]: m for m, _ in prometheus.query('up{job="kubernetes-pods"}', time.time())}
        self.assertEqual(set(pods), set(PODS))
        for pod, server in zip(PODS, (self.a, self.b)):
            self.assertEqual(pods[pod].get("namespace"), NAMESPACE, pods[pod])
            self.assertEqual(pods[pod]["instance"], self.instance(server))

        before = {s: counters(s) for s in (self.a, self.b)}
        busy, _ = await asyncio.gather(self.keep_busy(self.a, LOAD_SECONDS),
                                       self.few_frames(self.b))
        after = {s: counters(s) for s in (self.a, self.b)}
        delta = {s: {k: after[s][k] - before[s][k] for k in after[s]} for s in after}
        counted = {name: {k: v for k, v in delta[s].items() if isinstance(k, str)}
                   for name, s in (("a", self.a), ("b", self.b))}
        verbose(f"a rendered {busy} frames over {LOAD_CONNECTIONS} connections; counted {counted}")
        self.assertEqual(delta[self.b]["frames"], 2, "b's repeats were rendered again")

        jobs = ("marion", "kubernetes-pods")

        def series(expr, at):
            """{(job, instance): (labels, value)} of one recorded series."""
            found = {}
            for labels, value in prometheus.query(expr, at):
                key = (labels.get("job"), labels.get("instance"))
                self.assertNotIn(key, found, f"{expr}: two series for {key}")
                found[key] = (labels, value)
            return found

        # Frames per second: once the last frames are scraped, the rate times
        # the window is at least what each instance rendered (rate() only
        # extrapolates outwards) and not far above it.
        def frames_recorded():
            at = time.time()
            rates = series("instance:marion_frames:rate1m", at)
            for job in jobs:
                for server in (self.a, self.b):
                    rate = rates.get((job, self.instance(server)), (None, 0))[1]
                    if rate * 60 < delta[server]["frames"] - 1e-9:
                        return None
            return at, rates
        at, rates = await self.wait_for(frames_recorded, SERIES_TIMEOUT_S,
                                  "instance:marion_frames:rate1m to count the frames rendered")
        verbose(f"frames/s at {at:.1f}: {[(k, v[1]) for k, v in rates.items()]}")
        for job in jobs:
            for server, pod in zip((self.a, self.b), PODS):
                labels, rate = rates[(job, self.instance(server))]
                expected = {"__name__": "instance:marion_frames:rate1m", "job": job,
                            "instance": self.instance(server)}
                if job == "kubernetes-pods":
                    expected |= {"namespace": NAMESPACE, "pod": pod}
                self.assertEqual(labels, expected)
                self.assertLessEqual(rate * 60, 2 * delta[server]["frames"])
            # The job's sum over its instances.
            [(labels, total)] = prometheus.query(f'job:marion_frames:rate1m{{job="{job}"}}', at)
            self.assertAlmostEqual(total, sum(rates[(job, self.instance(s))][1]
                                              for s in (self.a, self.b)), places=9)
        self.assertEqual(len(rates), 4, rates)

        # The autoscaler's load: a was busy, b nearly idle (a scrape may catch
        # one of its few renders). A client waits for each frame before it
        # asks for the next: at most one render per connection over a's two
        # workers.
        loads = series("instance:marion_worker_load:avg1m", at)
        verbose(f"worker load: {[(k, v[1]) for k, v in loads.items()]}")
        self.assertEqual(len(loads), 4, loads)
        for job in jobs:
            a_load = loads[(job, self.instance(self.a))][1]
            b_load = loads[(job, self.instance(self.b))][1]
            self.assertNotIn("worker", loads[(job, self.instance(self.a))][0])
            self.assertGreater(a_load, 0)
            self.assertLessEqual(a_load, LOAD_CONNECTIONS / 2)
            self.assertGreaterEqual(b_load, 0)
            self.assertLess(b_load, a_load)

        # p95 of the GL time, per instance: in the bucket of the instance's
        # own histogram that holds its 95th percentile (allowing the ranks
        # from the 90th to the 99th: rate() extrapolates each bucket's
        # series on its own, which can shift the estimate a little).
        p95 = series("instance:marion_render_seconds:p95_rate1m", at)
        self.assertEqual(len(p95), 4, p95)
        for server in (self.a, self.b):
            buckets = sorted((key[1], count) for key, count in delta[server].items()
                             if isinstance(key, tuple))
            total = buckets[-1][1]

            def bound(q, upper):
                index = next(i for i, (_, count) in enumerate(buckets) if count >= q * total)
                return buckets[index][0] if upper else (buckets[index - 1][0] if index else 0)
            low, high = bound(0.90, False), bound(0.99, True)
            for job in jobs:
                value = p95[(job, self.instance(server))][1]
                verbose(f"render p95 {job} {self.instance(server)}: {value} s "
                        f"(its histogram: within ({low}, {high}])")
                self.assertTrue(low <= value <= high, f"p95 {value} s outside ({low}, {high}]: "
                                                      f"{buckets}")
        for name in ("job:marion_render_seconds:p95_rate1m", "job:marion_queue_seconds:p95_rate1m"):
            found = prometheus.query(name, at)
            self.assertEqual(sorted(m["job"] for m, _ in found), sorted(jobs), found)
            for labels, value in found:
                self.assertTrue(0 <= value <= 30, f"{name}{labels} = {value}")

        # The cache's share: what each instance's own counters say. Every
        # counter starts at the same scrape, so rate()'s extrapolation cancels
        # out unless one started above zero (0.05 allows for that).
        ratios = series("instance:marion_frame_cache_hits:ratio_rate1m", at)
        for server in (self.a, self.b):
            d = delta[server]
            expected = (d["hits"] + d["shared"]) / (d["hits"] + d["shared"] + d["misses"])
            for job in jobs:
                value = ratios[(job, self.instance(server))][1]
                verbose(f"cache hit ratio {job} {self.instance(server)}: {value} "
                        f"(counters: {expected})")
                self.assertLessEqual(abs(value - expected), 0.05)
        self.assertAlmostEqual(ratios[("marion", self.instance(self.b))][1], 0.5, delta=0.05)

        errors = prometheus.query('job_code:marion_errors:rate1m{code="out_of_range"}', at)
        self.assertEqual(sorted(m["job"] for m, v in errors if v > 0), sorted(jobs), errors)

        # prometheus-adapter: the HPA's Pods metric comes from a rule whose
        # seriesQuery finds one series per pod, each with the labels the
        # rule maps to Kubernetes resources...
        metric, target = shipped.hpa_pods_metric()
        rule = shipped.adapter_rule(metric)
        found = prometheus.api("series", **{"match[]": rule["seriesQuery"],
                                            "start": f"{started - 60:.3f}", "end": f"{at:.3f}"})
        self.assertEqual(sorted(s.get("pod") for s in found), sorted(PODS), found)
        names = {s["__name__"] for s in found}
        self.assertEqual(len(names), 1, names)
        [name] = names
        self.assertRegex(name, rule["name"]["matches"])
        for labels in found:
            for label, resource in rule["resources"]["overrides"].items():
                self.assertIn(label, labels, f"{rule['seriesQuery']}: {labels} lacks {label}, "
                                             f"which the adapter maps to {resource}")
            self.assertNotIn("worker", labels)
        # ...and whose metricsQuery, for the pods the HPA's Deployment
        # selects, gives each pod its recorded load.
        query = shipped.render_metrics_query(rule["metricsQuery"], name, NAMESPACE, PODS)
        per_pod = {m.get("pod"): (m, v) for m, v in prometheus.query(query, at)}
        self.assertEqual(set(per_pod), set(PODS), f"{query}: {per_pod}")
        for pod, server in zip(PODS, (self.a, self.b)):
            labels, value = per_pod[pod]
            self.assertEqual(labels, {"pod": pod}, query)
            self.assertEqual(value, loads[("kubernetes-pods", self.instance(server))][1], query)
        average = sum(v for _, v in per_pod.values()) / len(per_pod)
        verbose(f"{query}: {per_pod}; the HPA's average {average:.3f} against its target "
                f"{target.get('averageValue')}")
        verbose(f"the test took {time.monotonic() - started:.1f} s after the servers were ready")


if __name__ == "__main__":
    if "--prometheus" in sys.argv:
        index = sys.argv.index("--prometheus")
        PROMETHEUS = sys.argv[index + 1]
        del sys.argv[index:index + 2]
    if not os.access(PROMETHEUS, os.X_OK):
        print(f"{PROMETHEUS} is missing (deploy/install-deps.sh installs Debian's prometheus)",
              file=sys.stderr)
        sys.exit(1)
    marion_server.main()
