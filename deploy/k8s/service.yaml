---
# One address for the pods; the ingress (ingress.yaml) sends a guided tour's
# connections to one pod, the Service itself balances per connection.
apiVersion: v1
kind: Service
metadata:
  name: marion-server
  labels:
    app.kubernetes.io/name: marion-server
spec:
  type: ClusterIP
  selector:
    app.kubernetes.io/name: marion-server
  ports:
    - name: http
      port: 80
      targetPort: http
      protocol: TCP
