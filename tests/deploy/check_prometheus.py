#!/usr/bin/python3
"""promtool over deploy/prometheus (ctest deploy.promtool, label unit): both
configurations are valid and load marion.rules.yml, the rules are valid, and
their unit tests (marion.rules.test.yml) pass. kubernetes.yml is checked with
its Kubernetes discovery replaced by static targets (prometheus_config.py:
Debian's promtool has no Kubernetes discovery); the rest of it, relabelling
included, is checked as shipped.

    /usr/bin/python3 tests/deploy/check_prometheus.py [--promtool PATH]
"""
import argparse
import subprocess
import sys
import tempfile

import yaml

import prometheus_config as shipped


def promtool(tool, *args):
    """Runs promtool; returns its output, or raises with it on failure."""
    result = subprocess.run([tool, *args], capture_output=True, text=True, timeout=60)
    output = result.stdout + result.stderr
    if result.returncode != 0:
        raise SystemExit(f"promtool {' '.join(args)} failed ({result.returncode}):\n{output}")
    return output


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--promtool", default="/usr/bin/promtool")
    tool = parser.parse_args().promtool

    for config in (shipped.HOST_CONFIG, shipped.KUBERNETES_CONFIG):
        files = shipped.rule_files_of(config)
        if files != [shipped.RULES]:
            raise SystemExit(f"{config}: rule_files {files}, expected [{shipped.RULES}]")

    print(promtool(tool, "check", "config", str(shipped.HOST_CONFIG)), end="")

    kubernetes = shipped.load(shipped.KUBERNETES_CONFIG)
    template = shipped.deployment_pod_template()
    port = template["spec"]["containers"][0]["ports"][0]["containerPort"]
    pod = shipped.discovered_pod("marion", "marion-server-0", "10.0.0.1",
                                 template["metadata"]["labels"],
                                 template["metadata"]["annotations"], port)
    jobs = [shipped.without_discovery(job, [pod]) for job in kubernetes["scrape_configs"]]
    with tempfile.NamedTemporaryFile("w", suffix=".yml", prefix="kubernetes-static-") as file:
        yaml.safe_dump(shipped.config_with(kubernetes, jobs, [shipped.RULES]), file)
        file.flush()
        print(f"{shipped.KUBERNETES_CONFIG}, discovery replaced by static targets:")
        print(promtool(tool, "check", "config", file.name), end="")

    print(promtool(tool, "check", "rules", str(shipped.RULES)), end="")
    # promtool test rules reads rule_files relative to the test file.
    print(promtool(tool, "test", "rules", str(shipped.RULES_TEST)), end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
