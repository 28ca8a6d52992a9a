# Scale-out (docs/scaling.md): PostgreSQL holds the queue, the leases, the
# job files and the events; API servers and render workers are stateless.
#
#   kubectl create secret generic sunfarm-db \
#     --from-literal=password='<password>' \
#     --from-literal=url='postgres://sunfarm:<password>@sunfarm-postgres:5432/sunfarm'
#   kubectl create secret generic sunfarm --from-literal=token='<token>'
#   kubectl create secret generic sunfarm-users --from-file=users.toml
#   kubectl apply -f deploy/k8s/scale.yaml
#
# The API token is required (the servers listen on their pod addresses and
# refuse to without one). Prometheus scraping with it: deploy/k8s/monitoring.yaml.
#
# With a managed PostgreSQL (12 or newer), leave out the StatefulSet and its
# Service and put that server's URL into the secret, with TLS:
# `?sslmode=verify-full` checks its certificate against the image's CA
# certificates (`sslrootcert=/path/in/a/mounted/secret.pem` for a private CA).
#
# The worker autoscaler scales on the external metric sunfarm_queue_depth
# (buckets waiting), scraped from the servers' /metrics; it needs a metrics
# adapter such as prometheus-adapter (rule in docs/scaling.md).

# --- PostgreSQL -------------------------------------------------------------
apiVersion: v1
kind: Service
metadata:
  name: sunfarm-postgres
  labels:
    app.kubernetes.io/name: sunfarm-postgres
spec:
  # Headless: the StatefulSet's stable network identity.
  clusterIP: None
  selector:
    app.kubernetes.io/name: sunfarm-postgres
  ports:
    - name: postgres
      port: 5432
      targetPort: postgres
---
apiVersion: apps/v1
kind: StatefulSet
metadata:
  name: sunfarm-postgres
  labels:
    app.kubernetes.io/name: sunfarm-postgres
spec:
  serviceName: sunfarm-postgres
  replicas: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: sunfarm-postgres
  template:
    metadata:
      labels:
        app.kubernetes.io/name: sunfarm-postgres
    spec:
      terminationGracePeriodSeconds: 60
      securityContext:
        runAsNonRoot: true
        runAsUser: 999
        runAsGroup: 999
        fsGroup: 999
      containers:
        - name: postgres
          image: postgres:16
          args:
            # Each server and worker holds a few connections.
            - -c
            - max_connections=400
          ports:
            - name: postgres
              containerPort: 5432
          env:
            - name: POSTGRES_USER
              value: sunfarm
            - name: POSTGRES_DB
              value: sunfarm
            - name: POSTGRES_PASSWORD
              valueFrom:
                secretKeyRef:
                  name: sunfarm-db
                  key: password
            - name: PGDATA
              value: /var/lib/postgresql/data/pgdata
          volumeMounts:
            - name: data
              mountPath: /var/lib/postgresql/data
          readinessProbe:
            exec:
              command: ["pg_isready", "-U", "sunfarm", "-d", "sunfarm"]
            periodSeconds: 5
          livenessProbe:
            exec:
              command: ["pg_isready", "-U", "sunfarm", "-d", "sunfarm"]
            periodSeconds: 10
            failureThreshold: 6
          resources:
            requests:
              cpu: "2"
              memory: 4Gi
            limits:
              memory: 8Gi
  volumeClaimTemplates:
    - metadata:
        name: data
      spec:
        accessModes: ["ReadWriteOnce"]
        resources:
          requests:
            # Job files, tiles and final images live in the database.
            storage: 100Gi
---
# --- API servers (no rendering) ----------------------------------------------
apiVersion: apps/v1
kind: Deployment
metadata:
  name: sunfarm-server
  labels:
    app.kubernetes.io/name: sunfarm-server
spec:
  replicas: 2
  strategy:
    type: RollingUpdate
    rollingUpdate:
      maxUnavailable: 0
      maxSurge: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: sunfarm-server
  template:
    metadata:
      labels:
        app.kubernetes.io/name: sunfarm-server
    spec:
      terminationGracePeriodSeconds: 30
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
      containers:
        - name: server
          # Placeholder: push the image built from deploy/Dockerfile to your
          # registry and put its reference here, pinned to a version tag (or a
          # digest), never :latest.
          image: registry.example.com/sunfarm:0.1.0
          imagePullPolicy: IfNotPresent
          args: ["serve"]
          ports:
            - name: http
              containerPort: 8080
          env:
            - name: SUNFARM_LISTEN
              value: "0.0.0.0:8080"
            - name: SUNFARM_THREADS
              value: "0"
            - name: SUNFARM_DATABASE_URL
              valueFrom:
                secretKeyRef:
                  name: sunfarm-db
                  key: url
            # Only this pod's cache (uploads being checked, fetched scenes).
            - name: SUNFARM_DATA
              value: /data
            - name: SUNFARM_SHUTDOWN_GRACE
              value: "20"
            - name: SUNFARM_LOG_FORMAT
              value: json
            - name: SUNFARM_TOKEN
              valueFrom:
                secretKeyRef:
                  name: sunfarm
                  key: token
            # Users, roles and quotas (README "Users and permissions"), from
            # the sunfarm-users secret. Mounted as a folder, not with subPath,
            # so an updated secret reaches the pod and the server reloads it.
            - name: SUNFARM_USERS
              value: /etc/sunfarm/users/users.toml
          volumeMounts:
            - name: cache
              mountPath: /data
            - name: users
              mountPath: /etc/sunfarm/users
              readOnly: true
            - name: tmp
              mountPath: /tmp
          startupProbe:
            httpGet:
              path: /healthz
              port: http
            periodSeconds: 2
            failureThreshold: 30
          livenessProbe:
            httpGet:
              path: /healthz
              port: http
            periodSeconds: 10
            failureThreshold: 3
          readinessProbe:
            httpGet:
              path: /readyz
              port: http
            periodSeconds: 5
            failureThreshold: 2
          resources:
            requests:
              cpu: "1"
              memory: 1Gi
            limits:
              memory: 4Gi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
      volumes:
        - name: cache
          emptyDir:
            sizeLimit: 10Gi
        - name: tmp
          emptyDir: {}
        - name: users
          secret:
            secretName: sunfarm-users
---
apiVersion: v1
kind: Service
metadata:
  name: sunfarm
  labels:
    app.kubernetes.io/name: sunfarm-server
spec:
  type: ClusterIP
  selector:
    app.kubernetes.io/name: sunfarm-server
  ports:
    - name: http
      port: 80
      targetPort: http
---
# --- render workers ----------------------------------------------------------
apiVersion: apps/v1
kind: Deployment
metadata:
  name: sunfarm-worker
  labels:
    app.kubernetes.io/name: sunfarm-worker
spec:
  # The autoscaler below owns the replica count.
  replicas: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: sunfarm-worker
  template:
    metadata:
      labels:
        app.kubernetes.io/name: sunfarm-worker
    spec:
      # Longer than SUNFARM_SHUTDOWN_GRACE: on scale-down the worker stops
      # claiming, finishes its buckets (or releases their leases) and exits.
      terminationGracePeriodSeconds: 40
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
      containers:
        - name: worker
          # Placeholder: push the image built from deploy/Dockerfile to your
          # registry and put its reference here, pinned to a version tag (or a
          # digest), never :latest.
          image: registry.example.com/sunfarm:0.1.0
          imagePullPolicy: IfNotPresent
          args: ["worker"]
          env:
            - name: SUNFARM_DATABASE_URL
              valueFrom:
                secretKeyRef:
                  name: sunfarm-db
                  key: url
            # The pod name: unique in the farm, and the same after a
            # container restart, so the new process takes its leases back.
            - name: SUNFARM_WORKER_NAME
              valueFrom:
                fieldRef:
                  fieldPath: metadata.name
            # One render thread per requested core.
            - name: SUNFARM_THREADS
              value: "4"
            - name: SUNFARM_LEASE_SECONDS
              value: "30"
            - name: SUNFARM_SHUTDOWN_GRACE
              value: "20"
            # This pod's cache of job scenes.
            - name: SUNFARM_DATA
              value: /data
            - name: SUNFARM_LOG_FORMAT
              value: json
            # /healthz and /readyz for the probes below (nothing else is
            # served there).
            - name: SUNFARM_HEALTH_LISTEN
              value: "0.0.0.0:9090"
          ports:
            - name: health
              containerPort: 9090
          startupProbe:
            httpGet:
              path: /healthz
              port: health
            periodSeconds: 2
            failureThreshold: 30
          livenessProbe:
            httpGet:
              path: /healthz
              port: health
            periodSeconds: 10
            failureThreshold: 3
          # Not ready while the database is unreachable or the cache is not
          # writable (the worker then claims nothing).
          readinessProbe:
            httpGet:
              path: /readyz
              port: health
            periodSeconds: 10
            failureThreshold: 3
          volumeMounts:
            - name: cache
              mountPath: /data
            - name: tmp
              mountPath: /tmp
          resources:
            requests:
              cpu: "4"
              memory: 4Gi
            limits:
              memory: 16Gi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
      volumes:
        - name: cache
          emptyDir:
            sizeLimit: 20Gi
        - name: tmp
          emptyDir: {}
---
apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: sunfarm-worker
  labels:
    app.kubernetes.io/name: sunfarm-worker
spec:
  scaleTargetRef:
    apiVersion: apps/v1
    kind: Deployment
    name: sunfarm-worker
  minReplicas: 1
  maxReplicas: 50
  metrics:
    # Buckets waiting in the whole farm (the same value on every server
    # replica: it is read from the database), from the metrics adapter.
    - type: External
      external:
        metric:
          name: sunfarm_queue_depth
        target:
          # About 32 waiting buckets per worker pod.
          type: AverageValue
          averageValue: "32"
  behavior:
    scaleUp:
      stabilizationWindowSeconds: 0
      policies:
        - type: Percent
          value: 100
          periodSeconds: 30
    scaleDown:
      # A frame's tail empties the queue before its last buckets finish.
      stabilizationWindowSeconds: 300
      policies:
        - type: Pods
          value: 4
          periodSeconds: 60
