# Scale on CPU: a pod's CPU is its throughput (requests are CPU-bound and stateless). 70 % of the
# request keeps each pod below the ~80 % of its sustainable rate at which docs/deploy.md
# measured p99.
apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: expressgesture
  labels:
    app.kubernetes.io/name: expressgesture
spec:
  scaleTargetRef:
    apiVersion: apps/v1
    kind: Deployment
    name: expressgesture
  minReplicas: 2
  maxReplicas: 20
  metrics:
    - type: Resource
      resource:
        name: cpu
        target:
          type: Utilization
          averageUtilization: 70
  behavior:
    scaleDown:
      stabilizationWindowSeconds: 300
