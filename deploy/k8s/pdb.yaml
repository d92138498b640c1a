---
# Node drains and cluster upgrades take one pod at a time. maxUnavailable, not
# minAvailable: with a single replica, minAvailable 1 would block every drain.
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: marion-server
  labels:
    app.kubernetes.io/name: marion-server
spec:
  maxUnavailable: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: marion-server
