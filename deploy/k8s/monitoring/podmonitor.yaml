---
# The Prometheus Operator scrapes every marion-server pod's /metrics on its
# http port and labels the series with namespace and pod, which
# prometheus-adapter-rules.yaml maps to Kubernetes resources. (The Operator
# ignores the pods' prometheus.io annotations, which serve Prometheus without
# it: deploy/prometheus/kubernetes.yml.) kube-prometheus-stack picks up only
# PodMonitors labelled release: <its release> unless its value
# prometheus.prometheusSpec.podMonitorSelectorNilUsesHelmValues is false.
apiVersion: monitoring.coreos.com/v1
kind: PodMonitor
metadata:
  name: marion-server
  labels:
    app.kubernetes.io/name: marion-server
    app.kubernetes.io/component: metrics
spec:
  selector:
    matchLabels:
      app.kubernetes.io/name: marion-server
  podMetricsEndpoints:
    - port: http
      path: /metrics
      interval: 15s
