---
# ingress-nginx in front of the Service: WebSockets held open for an hour,
# and every connection of a guided tour sent to one pod.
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
    # A tour lives in its presenter's pod, and the web client names it in
    # the URL of every connection of the tour (/ws?tour=ID): a consistent
    # hash of the id sends them all to one pod. $marion_route is the id,
    # "studio" for the studio's requests (/api/views, /api/stories,
    # /api/render-jobs: one pod checks the edits' If-Match and renders the
    # jobs it is asked about), or for any other request its random
    # $request_id (which spreads them over the pods): the map in ingress-nginx-tour-routing.yaml, which must be in
    # the controller's ConfigMap. Hashing by $arg_tour alone would send
    # every request without a tour (an empty key) to one pod. No cookie
    # affinity: ingress-nginx uses it instead of the hash when both are set.
    nginx.ingress.kubernetes.io/upstream-hash-by: "$marion_route"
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
