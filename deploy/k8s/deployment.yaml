# The service, sized per pod from the load test (docs/deploy.md): 2 cores = 2 workers of one
# engine thread each, a queue of 8. Memory is bounded by (workers + queue) bodies of at most
# 64 MiB plus ~40 MB resident, so the limit covers the worst case; the request is the steady state.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: expressgesture
  labels:
    app.kubernetes.io/name: expressgesture
spec:
  replicas: 2
  revisionHistoryLimit: 5
  selector:
    matchLabels:
      app.kubernetes.io/name: expressgesture
  strategy:
    type: RollingUpdate
    rollingUpdate:
      # Never below the current capacity during a rollout: a new pod is ready before an old
      # one starts draining.
      maxSurge: 1
      maxUnavailable: 0
  template:
    metadata:
      labels:
        app.kubernetes.io/name: expressgesture
    spec:
      # Longer than the 60 s request deadline plus the preStop pause, so in-flight requests
      # finish before the kubelet sends SIGKILL.
      terminationGracePeriodSeconds: 75
      automountServiceAccountToken: false
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      containers:
        - name: expressgesture
          image: expressgesture:0.1.0
          imagePullPolicy: IfNotPresent
          args: ["serve"]
          ports:
            - name: http
              containerPort: 8080
              protocol: TCP
          env:
            - name: EXPRESSGESTURE_ADDR
              value: "0.0.0.0:8080"
            # Explicit rather than detected: workers × engine threads = the CPU limit.
            - name: EXPRESSGESTURE_WORKERS
              value: "2"
            - name: EXPRESSGESTURE_ENGINE_THREADS
              value: "1"
            - name: EXPRESSGESTURE_QUEUE
              value: "8"
            - name: EXPRESSGESTURE_DEADLINE_S
              value: "60"
            - name: RUST_LOG
              value: "info"
          resources:
            requests:
              cpu: "2"
              memory: 256Mi
            limits:
              cpu: "2"
              memory: 768Mi
          readinessProbe:
            httpGet:
              path: /readyz
              port: http
            periodSeconds: 2
            failureThreshold: 1
          livenessProbe:
            httpGet:
              path: /healthz
              port: http
            initialDelaySeconds: 5
            periodSeconds: 10
            failureThreshold: 3
          startupProbe:
            httpGet:
              path: /healthz
              port: http
            periodSeconds: 1
            failureThreshold: 30
          lifecycle:
            # The endpoint is removed from the Service asynchronously; keep taking requests for
            # a few seconds before SIGTERM starts the drain, so none arrives at a closed door.
            preStop:
              sleep:
                seconds: 5
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
