---
# deploy/prometheus/marion.rules.yml for the Prometheus Operator: the same
# groups, word for word (tests/deploy checks it), with its comments there.
# kube-prometheus-stack picks up only PrometheusRules labelled
# release: <its release> unless its value
# prometheus.prometheusSpec.ruleSelectorNilUsesHelmValues is false.
apiVersion: monitoring.coreos.com/v1
kind: PrometheusRule
metadata:
  name: marion-server
  labels:
    app.kubernetes.io/name: marion-server
    app.kubernetes.io/component: metrics
spec:
  groups:
    - name: marion
      rules:
        - record: instance:marion_worker_load:avg1m
          expr: avg without (worker) (avg_over_time(marion_worker_load[1m]))
        - record: instance:marion_frames:rate1m
          expr: sum without (worker) (rate(marion_frames_total[1m]))
        - record: job:marion_frames:rate1m
          expr: sum by (job, namespace) (instance:marion_frames:rate1m)
        - record: instance:marion_render_seconds:p95_rate1m
          expr: histogram_quantile(0.95, rate(marion_render_seconds_bucket[1m]))
        - record: job:marion_render_seconds:p95_rate1m
          expr: histogram_quantile(0.95, sum by (job, namespace, le) (rate(marion_render_seconds_bucket[1m])))
        - record: job:marion_queue_seconds:p95_rate1m
          expr: histogram_quantile(0.95, sum by (job, namespace, le) (rate(marion_queue_seconds_bucket[1m])))
        - record: instance:marion_frame_cache_hits:ratio_rate1m
          expr: >-
            (rate(marion_frame_cache_hits_total[1m]) + rate(marion_frame_cache_shared_total[1m]))
            /
            (rate(marion_frame_cache_hits_total[1m]) + rate(marion_frame_cache_shared_total[1m])
             + rate(marion_frame_cache_misses_total[1m]))
        - record: job_code:marion_errors:rate1m
          expr: sum by (job, namespace, code) (rate(marion_errors_total[1m]))
