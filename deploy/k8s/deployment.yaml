---
# marion-server on Kubernetes: one GPU per pod through the NVIDIA device
# plugin (or the GPU operator), one render worker per GPU (docs/operations.md).
apiVersion: apps/v1
kind: Deployment
metadata:
  name: marion-server
  labels:
    app.kubernetes.io/name: marion-server
    app.kubernetes.io/component: renderer
spec:
  # The HorizontalPodAutoscaler (hpa.yaml) owns the replica count.
  replicas: 1
  revisionHistoryLimit: 5
  selector:
    matchLabels:
      app.kubernetes.io/name: marion-server
  strategy:
    type: RollingUpdate
    rollingUpdate:
      # A new pod is ready (data processed, cost table timed) before an old
      # one drains. Needs one spare GPU; without one, use maxSurge 0 and
      # maxUnavailable 1.
      maxSurge: 1
      maxUnavailable: 0
  template:
    metadata:
      labels:
        app.kubernetes.io/name: marion-server
        app.kubernetes.io/component: renderer
      annotations:
        # For Prometheus' usual kubernetes-pods scrape job; the metrics it
        # keeps get the namespace and pod labels prometheus-adapter-rules.yaml
        # relies on.
        prometheus.io/scrape: "true"
        prometheus.io/port: "8080"
        prometheus.io/path: /metrics
    spec:
      # Longer than the preStop pause (5 s) + --drain-timeout (30 s) + the up
      # to 6 s in which the WebSockets are closed with 1001: the kubelet's
      # SIGKILL must not cut a drain short.
      terminationGracePeriodSeconds: 60
      automountServiceAccountToken: false
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      # GPU nodes are usually tainted so that only pods asking for a GPU land
      # there. Clusters whose default container runtime is not NVIDIA's also
      # need runtimeClassName: nvidia here.
      tolerations:
        - key: nvidia.com/gpu
          operator: Exists
          effect: NoSchedule
      topologySpreadConstraints:
        - maxSkew: 1
          topologyKey: kubernetes.io/hostname
          whenUnsatisfiable: ScheduleAnyway
          labelSelector:
            matchLabels:
              app.kubernetes.io/name: marion-server
      containers:
        - name: marion-server
          # Built with docker build -f deploy/Dockerfile . and pushed; the
          # image's ENTRYPOINT is marion-server, on 0.0.0.0:8080
          # (MARION_HOST, MARION_PORT).
          image: registry.example.org/marion-server:0.1.0
          imagePullPolicy: IfNotPresent
          args:
            - --drain-timeout
            - "30"
            # The ingress host (ingress.yaml): browsers elsewhere cannot open
            # a WebSocket.
            - --allowed-origins
            - https://marion.example.org
            # The operator token, from the Secret mounted below (never logged).
            - --operator-token-file
            - /etc/marion/operator/token
            # An image does not change under a running pod: no file watchers.
            - --watch-scenes
            - "0"
            - --watch-shaders
            - "0"
            # A cell of your own: the manifest and its data on a volume.
            # - --manifest
            # - /data/cell.json
          env:
            # The device plugin sets NVIDIA_VISIBLE_DEVICES to the GPU it
            # gave the pod; graphics makes the toolkit inject the EGL driver.
            - name: NVIDIA_DRIVER_CAPABILITIES
              value: graphics,utility
            - name: MARION_LOG_LEVEL
              value: info
          ports:
            - name: http
              containerPort: 8080
              protocol: TCP
          resources:
            requests:
              nvidia.com/gpu: 1
              cpu: "2"
              memory: 4Gi
            limits:
              nvidia.com/gpu: 1
              memory: 8Gi
          # Until the first /readyz 200 (data processed, every worker warm, the
          # cost table timed or read back) the other probes wait; a pod that
          # is not ready within 15 minutes is restarted. Raise failureThreshold
          # for large cells, and for llvmpipe.
          startupProbe:
            httpGet:
              path: /readyz
              port: http
            periodSeconds: 10
            timeoutSeconds: 3
            failureThreshold: 90
          # Ready: takes new connections. 503 while loading and while draining
          # (POST /api/drain), so the Service stops sending new clients.
          readinessProbe:
            httpGet:
              path: /readyz
              port: http
            periodSeconds: 5
            timeoutSeconds: 3
            failureThreshold: 2
          # Alive: the HTTP side answers. Never fails for load or draining,
          # only when the process stops answering.
          livenessProbe:
            httpGet:
              path: /healthz
              port: http
            periodSeconds: 10
            timeoutSeconds: 3
            failureThreshold: 3
          lifecycle:
            # The server closes its port at SIGTERM; these 5 s let the
            # endpoint removal reach the Service and the ingress first, so no
            # new client is sent to a closed port. It counts towards
            # terminationGracePeriodSeconds.
            preStop:
              exec:
                command: ["/bin/sleep", "5"]
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
          # A cell of your own: mount its manifest and data read-only (for
          # example a volume "data" at /data) and pass --manifest above.
          volumeMounts:
            - name: cache
              mountPath: /var/cache/marion
            # The scene plugins' private copies are loaded from the
            # temporary folder.
            - name: tmp
              mountPath: /tmp
            - name: operator-token
              mountPath: /etc/marion/operator
              readOnly: true
      volumes:
        # Processed data and cost tables; an emptyDir survives container
        # restarts within the pod. A PersistentVolumeClaim per pod keeps them
        # across pods as well.
        - name: cache
          emptyDir:
            sizeLimit: 10Gi
        - name: tmp
          emptyDir:
            sizeLimit: 1Gi
        # kubectl create secret generic marion-operator
        #   --from-literal=token="$(openssl rand -hex 32)"
        # The pods wait for it (a file, not a variable: nothing that lists
        # the environment shows it). Read at start: restart after rotating.
        - name: operator-token
          secret:
            secretName: marion-operator
            items:
              - key: token
                path: token
            # 0440: readable by the pod's group (fsGroup 10001), not others.
            defaultMode: 288
