#   kubectl create secret generic sunfarm --from-literal=token='<token>'
#   sunfarm user add alice --role submitter --file users.toml   # prints alice's token
#   kubectl create secret generic sunfarm-users --from-file=users.toml
#   kubectl apply -f deploy/k8s/sunfarm.yaml
# The token is required: the server listens on the pod's address and
# refuses to do so without one. Prometheus scraping with that token:
# deploy/k8s/monitoring.yaml.
# One replica: SQLite in the volume has one writer. (Scaling out with
# PostgreSQL and remote workers: deploy/k8s/scale.yaml, docs/scaling.md.)
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: sunfarm-data
  labels:
    app.kubernetes.io/name: sunfarm
spec:
  accessModes:
    - ReadWriteOnce
  resources:
    requests:
      storage: 20Gi
---
apiVersion: apps/v1
kind: Deployment
metadata:
  name: sunfarm
  labels:
    app.kubernetes.io/name: sunfarm
spec:
  replicas: 1
  # The old pod must release the volume (and the database) before the new one starts.
  strategy:
    type: Recreate
  selector:
    matchLabels:
      app.kubernetes.io/name: sunfarm
  template:
    metadata:
      labels:
        app.kubernetes.io/name: sunfarm
    spec:
      # Longer than SUNFARM_SHUTDOWN_GRACE so SIGTERM can drain in-flight buckets.
      terminationGracePeriodSeconds: 30
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
      containers:
        - name: sunfarm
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
            - name: data
              mountPath: /data
            - name: users
              mountPath: /etc/sunfarm/users
              readOnly: true
            # Scratch space for SQLite temporary files (the root filesystem is read-only).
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
              cpu: "2"
              memory: 2Gi
            limits:
              memory: 8Gi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
      volumes:
        - name: data
          persistentVolumeClaim:
            claimName: sunfarm-data
        - name: users
          secret:
            secretName: sunfarm-users
        - name: tmp
          emptyDir: {}
---
apiVersion: v1
kind: Service
metadata:
  name: sunfarm
  labels:
    app.kubernetes.io/name: sunfarm
spec:
  type: ClusterIP
  selector:
    app.kubernetes.io/name: sunfarm
  ports:
    - name: http
      port: 80
      targetPort: http
