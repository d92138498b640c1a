---
# Prometheus for marion-server on a host or with compose (docs/operations.md,
# "Metrics"): scrapes GET /metrics every 15 s and records marion.rules.yml
# (a path relative to this file).
#   prometheus --config.file=deploy/prometheus/prometheus.yml
# Debian's prometheus service reads /etc/prometheus/prometheus.yml: copy this
# job and the rule file there.
global:
  scrape_interval: 15s
  evaluation_interval: 15s

rule_files:
  - marion.rules.yml

scrape_configs:
  - job_name: marion
    metrics_path: /metrics
    static_configs:
      # One target per marion-server, its --host:--port (MARION_HOST,
      # MARION_PORT); each becomes an instance label.
      - targets:
          - 127.0.0.1:8080
