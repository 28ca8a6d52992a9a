# Prometheus scraping of the sunfarm API servers with the API token (the
# `sunfarm` secret of deploy/k8s/sunfarm.yaml and scale.yaml), for a cluster
# running the Prometheus Operator:
#   kubectl apply -f deploy/k8s/monitoring.yaml
#
# Without the operator, a scrape job of your Prometheus does the same with
# the token file mounted from that secret:
#   - job_name: sunfarm
#     authorization:
#       credentials_file: /etc/prometheus/secrets/sunfarm/token
#     kubernetes_sd_configs: [{role: endpoints}]
#     relabel_configs:
#       - source_labels: [__meta_kubernetes_service_name]
#         regex: sunfarm
#         action: keep
#
# /metrics answers the classic Prometheus text format, or OpenMetrics when
# the scraper asks for it (Prometheus does).
apiVersion: monitoring.coreos.com/v1
kind: ServiceMonitor
metadata:
  name: sunfarm
  labels:
    app.kubernetes.io/name: sunfarm
spec:
  # The `sunfarm` Service of either manifest (single node or scale-out).
  selector:
    matchExpressions:
      - key: app.kubernetes.io/name
        operator: In
        values: [sunfarm, sunfarm-server]
  endpoints:
    - port: http
      path: /metrics
      interval: 30s
      authorization:
        type: Bearer
        credentials:
          name: sunfarm
          key: token
