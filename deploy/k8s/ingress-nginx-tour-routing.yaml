---
# The routing key of ingress.yaml's upstream-hash-by, for the ingress-nginx
# controller's own ConfigMap (the one its --configmap names; Helm chart:
# values controller.config.http-snippet). An http-snippet is set by the
# cluster's operator, not by an Ingress, so it works with snippet
# annotations disabled (their default). It goes to the controller's
# namespace, so kustomization.yaml leaves it out: merge the key into an
# existing http-snippet, or
#   kubectl -n ingress-nginx patch configmap ingress-nginx-controller \
#     --type merge --patch-file deploy/k8s/ingress-nginx-tour-routing.yaml
# Without it $marion_route is empty and every request goes to one pod.
apiVersion: v1
kind: ConfigMap
metadata:
  name: ingress-nginx-controller
  namespace: ingress-nginx
data:
  http-snippet: |
    # Marion: the studio's requests (authoring and render jobs) by one
    # shared key, a guided tour's connections (/ws?tour=ID) by the tour's
    # id, anything else by a key of its own (deploy/k8s/ingress.yaml).
    map $uri $marion_route {
        ~^/api/(views|stories|render-jobs)(/|$) studio;
        default                                 $marion_tour_route;
    }
    map $arg_tour $marion_tour_route {
        default $arg_tour;
        ''      $request_id;
    }
