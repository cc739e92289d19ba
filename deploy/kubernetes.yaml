# deploy/kubernetes.yaml -- phongd on Kubernetes: a Deployment of stateless
# replicas, a Service in front of them, and (optional) an ingress-nginx
# Ingress carrying the same limits and retries as deploy/nginx.conf.
#
#   docker build -t phongd:latest .          # the image from the Dockerfile
#   kubectl apply -f deploy/kubernetes.yaml
#   kubectl port-forward svc/phongd 8080:80
#   curl -s -H 'Content-Type: application/json' --data-binary @examples/sphere.json \
#        http://127.0.0.1:8080/v1/render -o sphere.png
#
# Kept in step with deploy/nginx.conf by tests/scale/k8s.sh: the same body
# limit (8M = nginx's client_max_body_size 8m), the same probe paths the
# nginx config passes through (/healthz, /readyz), the same port.
#
# Shutdown: Kubernetes first runs preStop (a 5 s sleep, so that the endpoint
# controller, every kube-proxy and the ingress drop the pod while it still
# serves), then sends SIGTERM. phongd then drains: /readyz answers 503, every
# response says Connection: close, connections already queued are still
# taken, it stops accepting and waits for the requests in flight -- at most
# --drain-timeout (30 s, the default) -- and exits 0. So
# terminationGracePeriodSeconds = 5 (preStop) + 30 (drain) + 10 (slack) = 45;
# a render that needs longer than the drain is cut (its work stops, its
# connection closes unanswered), and the ingress retries
# it on another replica (proxy-next-upstream, as in nginx.conf).
#
# Probes: /healthz and /readyz are answered on phongd's I/O thread, never
# behind a render (api/CHOICES.md 51; tests/RELIABILITY.md has their p99
# under full load), so a 1 s timeout is a wide margin and a replica busy
# rendering is never restarted for it.
#
# Memory (api/CHOICES.md 52): the limit covers base + connections x (max-url
# + 32 KiB) + --max-body-memory + --threads x one request's working set +
# the answers made and not yet sent + --cache-bytes. The flags below keep
# each term small: 2 compute threads, 32 MiB of bodies at once, 128 MiB of
# answers waiting for their clients, a 16 MiB response cache, and 250000
# points per intensities request (which bounds that answer); slow readers are
# closed at --min-rate. tests/reliability/hostile.sh (k8smem) runs these flags
# under finding 5's load and holds the peak under half the limit.
#
# A PodDisruptionBudget keeps two of the three replicas up through a node
# drain (kubectl drain evicts one pod at a time and waits for it).
---
apiVersion: apps/v1
kind: Deployment
metadata:
  name: phongd
  labels:
    app.kubernetes.io/name: phongd
    app.kubernetes.io/component: renderer
spec:
  replicas: 3
  revisionHistoryLimit: 5
  selector:
    matchLabels:
      app.kubernetes.io/name: phongd
  strategy:
    type: RollingUpdate
    rollingUpdate:
      maxSurge: 1
      maxUnavailable: 0
  template:
    metadata:
      labels:
        app.kubernetes.io/name: phongd
        app.kubernetes.io/component: renderer
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/path: /metrics
        prometheus.io/port: "8080"
    spec:
      terminationGracePeriodSeconds: 45
      automountServiceAccountToken: false
      securityContext:
        runAsNonRoot: true
        runAsUser: 65534
        runAsGroup: 65534
      containers:
        - name: phongd
          image: phongd:latest
          imagePullPolicy: IfNotPresent
          command: ["/usr/local/bin/phongd"]   # the Dockerfile's ENTRYPOINT
          args:
            - --bind
            - 0.0.0.0
            - --port
            - "8080"
            - --threads
            - "2"
            - --max-body
            - 8M
            - --max-inflight
            - "8"
            - --max-body-memory
            - 32M
            - --max-points
            - "250000"
            - --cache-bytes
            - 16M
            - --max-answer-memory
            - 128M
            - --header-timeout
            - "10"
            - --min-rate
            - 1K
          ports:
            - name: http
              containerPort: 8080
              protocol: TCP
          livenessProbe:
            httpGet:
              path: /healthz
              port: http
            periodSeconds: 10
            timeoutSeconds: 1
            failureThreshold: 3
          readinessProbe:
            httpGet:
              path: /readyz
              port: http
            periodSeconds: 2
            timeoutSeconds: 1
            failureThreshold: 1
            successThreshold: 1
          lifecycle:
            preStop:
              exec:
                command: ["sleep", "5"]
          resources:
            requests:
              cpu: "1"
              memory: 256Mi
            limits:
              cpu: "2"
              memory: 2Gi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
---
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: phongd
  labels:
    app.kubernetes.io/name: phongd
spec:
  minAvailable: 2
  selector:
    matchLabels:
      app.kubernetes.io/name: phongd
---
apiVersion: v1
kind: Service
metadata:
  name: phongd
  labels:
    app.kubernetes.io/name: phongd
spec:
  type: ClusterIP
  selector:
    app.kubernetes.io/name: phongd
  ports:
    - name: http
      port: 80
      targetPort: http
      protocol: TCP
---
# For clusters running ingress-nginx: the annotations are deploy/nginx.conf's
# client_max_body_size, proxy_next_upstream (POST included) and timeouts.
# Like nginx.conf's keepalive_timeout 25s, the controller's ConfigMap should
# keep idle upstream connections below phongd's 30 s idle --timeout
# (upstream-keepalive-timeout: "25"); a connection phongd closed first is
# otherwise retried on another replica (proxy-next-upstream error).
apiVersion: networking.k8s.io/v1
kind: Ingress
metadata:
  name: phongd
  labels:
    app.kubernetes.io/name: phongd
  annotations:
    nginx.ingress.kubernetes.io/proxy-body-size: 8m
    nginx.ingress.kubernetes.io/proxy-next-upstream: "error timeout http_502 http_503 non_idempotent"
    nginx.ingress.kubernetes.io/proxy-next-upstream-tries: "3"
    nginx.ingress.kubernetes.io/proxy-connect-timeout: "2"
    nginx.ingress.kubernetes.io/proxy-read-timeout: "120"
spec:
  ingressClassName: nginx
  rules:
    - http:
        paths:
          - path: /
            pathType: Prefix
            backend:
              service:
                name: phongd
                port:
                  name: http
