---
# promtool test rules deploy/prometheus/marion.rules.test.yml: the recording
# rules of marion.rules.yml on synthetic series, scraped every 15 s. Each
# counter grows by a whole number per scrape, so that a rate over the 1m
# window (five samples, 0 s to 60 s) needs no extrapolation; the histograms
# grow by multiples of 15, so that their rates are whole numbers and the
# quantiles come out as written (promtool 2.42 compares floats exactly).
rule_files:
  - marion.rules.yml
evaluation_interval: 15s
tests:
  - interval: 15s
    input_series:
      # Instance a has two workers, b one.
      - series: 'marion_worker_load{job="marion",instance="a:8080",worker="0"}'
        values: "0 4 4 4 4"
      - series: 'marion_worker_load{job="marion",instance="a:8080",worker="1"}'
        values: "0 0 0 0 0"
      - series: 'marion_worker_load{job="marion",instance="b:8080",worker="0"}'
        values: "1 1 1 1 1"
      - series: 'marion_frames_total{job="marion",instance="a:8080",worker="0"}'
        values: "0+15x4"
      - series: 'marion_frames_total{job="marion",instance="a:8080",worker="1"}'
        values: "0+45x4"
      - series: 'marion_frames_total{job="marion",instance="b:8080",worker="0"}'
        values: "0+30x4"
      # a: 20 renders a second, 10 of them within 20 ms and all within 50 ms;
      # b: 30 a second, all within 10 ms.
      - series: 'marion_render_seconds_bucket{job="marion",instance="a:8080",le="0.01"}'
        values: "0+0x4"
      - series: 'marion_render_seconds_bucket{job="marion",instance="a:8080",le="0.02"}'
        values: "0+150x4"
      - series: 'marion_render_seconds_bucket{job="marion",instance="a:8080",le="0.05"}'
        values: "0+300x4"
      - series: 'marion_render_seconds_bucket{job="marion",instance="a:8080",le="+Inf"}'
        values: "0+300x4"
      - series: 'marion_render_seconds_bucket{job="marion",instance="b:8080",le="0.01"}'
        values: "0+450x4"
      - series: 'marion_render_seconds_bucket{job="marion",instance="b:8080",le="0.02"}'
        values: "0+450x4"
      - series: 'marion_render_seconds_bucket{job="marion",instance="b:8080",le="0.05"}'
        values: "0+450x4"
      - series: 'marion_render_seconds_bucket{job="marion",instance="b:8080",le="+Inf"}'
        values: "0+450x4"
      # Every wait for a worker within 1 ms on a, within 2 ms on b.
      - series: 'marion_queue_seconds_bucket{job="marion",instance="a:8080",le="0.001"}'
        values: "0+300x4"
      - series: 'marion_queue_seconds_bucket{job="marion",instance="a:8080",le="0.002"}'
        values: "0+300x4"
      - series: 'marion_queue_seconds_bucket{job="marion",instance="a:8080",le="+Inf"}'
        values: "0+300x4"
      - series: 'marion_queue_seconds_bucket{job="marion",instance="b:8080",le="0.001"}'
        values: "0+0x4"
      - series: 'marion_queue_seconds_bucket{job="marion",instance="b:8080",le="0.002"}'
        values: "0+450x4"
      - series: 'marion_queue_seconds_bucket{job="marion",instance="b:8080",le="+Inf"}'
        values: "0+450x4"
      # a: 15 hits, 15 shared and 45 misses a scrape; b: nothing looked up
      # (the cache is off).
      - series: 'marion_frame_cache_hits_total{job="marion",instance="a:8080"}'
        values: "0+15x4"
      - series: 'marion_frame_cache_shared_total{job="marion",instance="a:8080"}'
        values: "0+15x4"
      - series: 'marion_frame_cache_misses_total{job="marion",instance="a:8080"}'
        values: "0+45x4"
      - series: 'marion_frame_cache_hits_total{job="marion",instance="b:8080"}'
        values: "0+0x4"
      - series: 'marion_frame_cache_shared_total{job="marion",instance="b:8080"}'
        values: "0+0x4"
      - series: 'marion_frame_cache_misses_total{job="marion",instance="b:8080"}'
        values: "0+0x4"
      - series: 'marion_errors_total{job="marion",instance="a:8080",code="rate_limited"}'
        values: "0+15x4"
      - series: 'marion_errors_total{job="marion",instance="b:8080",code="rate_limited"}'
        values: "0+45x4"
      - series: 'marion_errors_total{job="marion",instance="a:8080",code="out_of_range"}'
        values: "0+0x4"
      - series: 'marion_errors_total{job="marion",instance="b:8080",code="out_of_range"}'
        values: "0+0x4"
    alert_rule_test: []
    promql_expr_test:
      # (3.2 + 0) / 2 on a: worker 0's mean over five samples is 16/5.
      - expr: instance:marion_worker_load:avg1m
        eval_time: 1m
        exp_samples:
          - labels: 'instance:marion_worker_load:avg1m{job="marion",instance="a:8080"}'
            value: 1.6
          - labels: 'instance:marion_worker_load:avg1m{job="marion",instance="b:8080"}'
            value: 1
      - expr: instance:marion_frames:rate1m
        eval_time: 1m
        exp_samples:
          - labels: 'instance:marion_frames:rate1m{job="marion",instance="a:8080"}'
            value: 4
          - labels: 'instance:marion_frames:rate1m{job="marion",instance="b:8080"}'
            value: 2
      - expr: job:marion_frames:rate1m
        eval_time: 1m
        exp_samples:
          - labels: 'job:marion_frames:rate1m{job="marion"}'
            value: 6
      # a: rank 0.95 * 20 in the bucket (0.02, 0.05] holding 10 of 20; b:
      # rank 28.5 of 30 in the first bucket, (0, 0.01].
      - expr: instance:marion_render_seconds:p95_rate1m
        eval_time: 1m
        exp_samples:
          - labels: 'instance:marion_render_seconds:p95_rate1m{job="marion",instance="a:8080"}'
            value: 0.047
          - labels: 'instance:marion_render_seconds:p95_rate1m{job="marion",instance="b:8080"}'
            value: 0.0095
      # Both together: 50 a scrape, rank 47.5 in (0.02, 0.05], which holds
      # 10 above the 40 below it.
      - expr: job:marion_render_seconds:p95_rate1m
        eval_time: 1m
        exp_samples:
          - labels: 'job:marion_render_seconds:p95_rate1m{job="marion"}'
            value: 0.0425
      # 20 of 50 within 1 ms; rank 47.5 in (0.001, 0.002], which holds 30.
      - expr: job:marion_queue_seconds:p95_rate1m
        eval_time: 1m
        exp_samples:
          - labels: 'job:marion_queue_seconds:p95_rate1m{job="marion"}'
            value: 0.0019166666666666668
      # (15 + 15) / (15 + 15 + 45) on a...
      - expr: instance:marion_frame_cache_hits:ratio_rate1m{instance="a:8080"}
        eval_time: 1m
        exp_samples:
          - labels: 'instance:marion_frame_cache_hits:ratio_rate1m{job="marion",instance="a:8080"}'
            value: 0.4
      # ...and 0 / 0, NaN, on b (only NaN differs from itself; promtool
      # cannot compare a NaN).
      - expr: >-
          count(instance:marion_frame_cache_hits:ratio_rate1m{instance="b:8080"}
                != instance:marion_frame_cache_hits:ratio_rate1m{instance="b:8080"})
        eval_time: 1m
        exp_samples:
          - labels: '{}'
            value: 1
      - expr: job_code:marion_errors:rate1m
        eval_time: 1m
        exp_samples:
          - labels: 'job_code:marion_errors:rate1m{job="marion",code="rate_limited"}'
            value: 4
          - labels: 'job_code:marion_errors:rate1m{job="marion",code="out_of_range"}'
            value: 0
