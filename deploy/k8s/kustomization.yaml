---
# kubectl apply -k deploy/k8s (in the namespace of your choice: -n or
# namespace: below). prometheus-adapter-rules.yaml goes to the adapter's
# namespace and is applied on its own.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
resources:
  - deployment.yaml
  - service.yaml
  - ingress.yaml
  - hpa.yaml
  - pdb.yaml
images:
  - name: registry.example.org/marion-server
    newTag: 0.1.0
