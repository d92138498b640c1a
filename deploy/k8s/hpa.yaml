---
# More pods when the render workers queue up: marion_worker_load (renders
# queued or in flight per worker, from /metrics) averaged over a pod's workers
# and over a minute by a recording rule (deploy/prometheus/marion.rules.yml),
# through prometheus-adapter (prometheus-adapter-rules.yaml).
apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: marion-server
  labels:
    app.kubernetes.io/name: marion-server
spec:
  scaleTargetRef:
    apiVersion: apps/v1
    kind: Deployment
    name: marion-server
  minReplicas: 1
  # One GPU each: no more than the cluster has to spare.
  maxReplicas: 8
  metrics:
    - type: Pods
      pods:
        metric:
          name: marion_worker_load
        target:
          # One render in flight per worker is a busy worker; two mean every
          # frame also waits for another one. Lower for snappier scaling.
          type: AverageValue
          averageValue: "2"
  behavior:
    scaleUp:
      stabilizationWindowSeconds: 60
      policies:
        - type: Pods
          value: 2
          periodSeconds: 60
    # A pod that goes drains and closes its WebSockets (the clients
    # reconnect elsewhere): scale down slowly, one pod at a time.
    scaleDown:
      stabilizationWindowSeconds: 600
      policies:
        - type: Pods
          value: 1
          periodSeconds: 300
