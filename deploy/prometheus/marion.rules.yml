---
# Recording rules for marion-server's /metrics (docs/protocol.md, "Metrics";
# docs/operations.md, "Metrics"), loaded by prometheus.yml and kubernetes.yml
# and, for the Prometheus Operator, copied into
# deploy/k8s/monitoring/prometheusrule.yaml (tests/deploy checks the two are
# the same). Named level:metric:operations: an instance: rule keeps every
# label but worker (job and instance, and in Kubernetes namespace and pod), a
# job: rule keeps job and namespace. Windows are 1m: four scrapes at 15 s.
# A ratio or quantile is NaN over a minute without the renders it divides.
groups:
  - name: marion
    rules:
      # The autoscaler's signal: renders queued or in flight per worker, the
      # mean over the instance's workers, averaged over a minute because the
      # gauge is one instant's queue. prometheus-adapter serves it per pod as
      # the custom metric marion_worker_load (deploy/k8s/hpa.yaml).
      - record: instance:marion_worker_load:avg1m
        expr: avg without (worker) (avg_over_time(marion_worker_load[1m]))

      # Frames rendered and sent per second.
      - record: instance:marion_frames:rate1m
        expr: sum without (worker) (rate(marion_frames_total[1m]))
      - record: job:marion_frames:rate1m
        expr: sum by (job, namespace) (instance:marion_frames:rate1m)

      # The 95th percentile of a frame's GL time (read-back included): per
      # instance, where a slow device shows, and over the job.
      - record: instance:marion_render_seconds:p95_rate1m
        expr: histogram_quantile(0.95, rate(marion_render_seconds_bucket[1m]))
      - record: job:marion_render_seconds:p95_rate1m
        expr: histogram_quantile(0.95, sum by (job, namespace, le) (rate(marion_render_seconds_bucket[1m])))
      # ...and of the wait for a worker: it grows before the load target is
      # reached when frames are slow.
      - record: job:marion_queue_seconds:p95_rate1m
        expr: histogram_quantile(0.95, sum by (job, namespace, le) (rate(marion_queue_seconds_bucket[1m])))

      # The share of renders the frame cache answered without rendering
      # (hits, and renders shared with the same state's render in flight).
      - record: instance:marion_frame_cache_hits:ratio_rate1m
        expr: >-
          (rate(marion_frame_cache_hits_total[1m]) + rate(marion_frame_cache_shared_total[1m]))
          /
          (rate(marion_frame_cache_hits_total[1m]) + rate(marion_frame_cache_shared_total[1m])
           + rate(marion_frame_cache_misses_total[1m]))

      # Error answers per second, by code (docs/protocol.md, "Errors").
      - record: job_code:marion_errors:rate1m
        expr: sum by (job, namespace, code) (rate(marion_errors_total[1m]))
