---
# Prometheus inside Kubernetes without the Prometheus Operator
# (docs/operations.md, "Metrics"): the usual kubernetes-pods job, which
# scrapes every pod annotated prometheus.io/scrape: "true" on its
# prometheus.io/port and prometheus.io/path (deploy/k8s/deployment.yaml sets
# them), and labels its series with namespace and pod: the labels
# deploy/k8s/prometheus-adapter-rules.yaml maps to Kubernetes resources. A
# Prometheus that has such a job already (the prometheus-community Helm
# chart's) needs only rule_files. With the Operator, use
# deploy/k8s/monitoring/ instead.
global:
  scrape_interval: 15s
  evaluation_interval: 15s

rule_files:
  - marion.rules.yml

scrape_configs:
  - job_name: kubernetes-pods
    kubernetes_sd_configs:
      - role: pod
    relabel_configs:
      - source_labels: [__meta_kubernetes_pod_annotation_prometheus_io_scrape]
        regex: "true"
        action: keep
      - source_labels: [__meta_kubernetes_pod_annotation_prometheus_io_path]
        regex: (.+)
        target_label: __metrics_path__
      # The pod's address with the annotation's port.
      - source_labels: [__address__, __meta_kubernetes_pod_annotation_prometheus_io_port]
        regex: ([^:]+)(?::\d+)?;(\d+)
        replacement: $1:$2
        target_label: __address__
      - source_labels: [__meta_kubernetes_namespace]
        target_label: namespace
      - source_labels: [__meta_kubernetes_pod_name]
        target_label: pod
