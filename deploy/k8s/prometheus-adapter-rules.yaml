---
# The prometheus-adapter rule that serves a recorded series of Prometheus as
# marion_worker_load, a per-pod custom metric (custom.metrics.k8s.io) for
# hpa.yaml; Prometheus must load deploy/prometheus/marion.rules.yml (or
# monitoring/prometheusrule.yaml with the Operator). Either point the adapter's
# --config at this ConfigMap's config.yaml, or copy the rule into the rules
# of the adapter's own configuration (Helm chart: values rules.custom). It is
# applied in the adapter's namespace, so kustomization.yaml leaves it out.
apiVersion: v1
kind: ConfigMap
metadata:
  name: marion-prometheus-adapter-rules
  namespace: monitoring
  labels:
    app.kubernetes.io/name: marion-server
    app.kubernetes.io/component: metrics
data:
  config.yaml: |
    rules:
      # The recording rule instance:marion_worker_load:avg1m
      # (deploy/prometheus/marion.rules.yml): the server's gauge (renders
      # queued or in flight, label worker) averaged over the pod's workers and
      # over a minute, one series per pod. namespace and pod are the labels
      # the scrape adds (deploy/prometheus/kubernetes.yml, or the Operator's
      # PodMonitor in deploy/k8s/monitoring/).
      - seriesQuery: 'instance:marion_worker_load:avg1m{namespace!="",pod!=""}'
        resources:
          overrides:
            namespace: {resource: "namespace"}
            pod: {resource: "pod"}
        name:
          matches: "^instance:marion_worker_load:avg1m$"
          as: "marion_worker_load"
        # max, not sum: a pod scraped by two jobs counts once.
        metricsQuery: 'max(<<.Series>>{<<.LabelMatchers>>}) by (<<.GroupBy>>)'
