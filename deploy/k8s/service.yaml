apiVersion: v1
kind: Service
metadata:
  name: expressgesture
  labels:
    app.kubernetes.io/name: expressgesture
spec:
  type: ClusterIP
  selector:
    app.kubernetes.io/name: expressgesture
  ports:
    - name: http
      port: 80
      targetPort: http
      protocol: TCP
