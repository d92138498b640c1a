---
# The prometheus-adapter rule that makes marion_worker_load a per-pod custom
# metric (custom.metrics.k8s.io) for hpa.yaml. Either point the adapter's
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
      # One series per worker (label worker="i"), scraped from every pod.
      - seriesQuery: 'marion_worker_load{namespace!="",pod!=""}'
        resources:
          overrides:
            namespace: {resource: "namespace"}
            pod: {resource: "pod"}
        name:
          matches: "^marion_worker_load$"
          as: "marion_worker_load"
        # The mean over the pod's workers, smoothed over a minute: the
        # gauge is an instant's queue length.
        metricsQuery: 'avg(avg_over_time(<<.Series>>{<<.LabelMatchers>>}[1m])) by (<<.GroupBy>>)'
