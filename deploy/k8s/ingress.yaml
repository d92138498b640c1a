---
# ingress-nginx in front of the Service: WebSockets held open for an hour and
# a browser kept on one pod.
apiVersion: networking.k8s.io/v1
kind: Ingress
metadata:
  name: marion-server
  labels:
    app.kubernetes.io/name: marion-server
  annotations:
    # nginx closes a proxied connection after 60 s without data by default;
    # a viewer that looks at a still picture sends nothing. The server's own
    # --idle-timeout decides when an idle client is closed.
    nginx.ingress.kubernetes.io/proxy-read-timeout: "3600"
    nginx.ingress.kubernetes.io/proxy-send-timeout: "3600"
    # A browser's page, its /api calls and its reconnects go to the pod that
    # holds its frame cache and its tour. balanced moves cookies to new pods
    # when the autoscaler adds some.
    nginx.ingress.kubernetes.io/affinity: cookie
    nginx.ingress.kubernetes.io/affinity-mode: balanced
    nginx.ingress.kubernetes.io/session-cookie-name: marion-route
    nginx.ingress.kubernetes.io/session-cookie-max-age: "3600"
    nginx.ingress.kubernetes.io/session-cookie-samesite: Lax
    # Frames go out as they are made, not buffered.
    nginx.ingress.kubernetes.io/proxy-buffering: "off"
spec:
  ingressClassName: nginx
  tls:
    - hosts:
        - marion.example.org
      secretName: marion-tls
  rules:
    - host: marion.example.org
      http:
        paths:
          - path: /
            pathType: Prefix
            backend:
              service:
                name: marion-server
                port:
                  name: http
