---
# For the Prometheus Operator (kube-prometheus-stack), in marion-server's
# namespace: kubectl -n marion apply -k deploy/k8s/monitoring. Apart from
# deploy/k8s because a cluster without the Operator has no such kinds.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
resources:
  - podmonitor.yaml
  - prometheusrule.yaml
