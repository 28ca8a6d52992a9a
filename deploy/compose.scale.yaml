# Scale-out on one Docker host: PostgreSQL, one API server and three render
# workers sharing it (docs/scaling.md). The single-node setup is compose.yaml.
#
#   docker compose -f deploy/compose.scale.yaml up --build
#   curl http://127.0.0.1:8080/healthz
#
# More workers: docker compose -f deploy/compose.scale.yaml up --scale worker=8
# Set SUNFARM_DB_PASSWORD (and SUNFARM_TOKEN) in the shell or an .env file.
# As in compose.yaml, the API is published on the host's loopback interface
# only (SUNFARM_PUBLISH changes that; set SUNFARM_TOKEN first).
x-database-url: &database-url postgres://sunfarm:${SUNFARM_DB_PASSWORD:-sunfarm}@postgres:5432/sunfarm

services:
  postgres:
    image: postgres:16
    environment:
      POSTGRES_USER: sunfarm
      POSTGRES_PASSWORD: ${SUNFARM_DB_PASSWORD:-sunfarm}
      POSTGRES_DB: sunfarm
    volumes:
      - postgres-data:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD", "pg_isready", "-U", "sunfarm", "-d", "sunfarm"]
      interval: 2s
      timeout: 5s
      retries: 30
    restart: unless-stopped

  # API only (--threads 0): submissions, status, SSE, results. Run more of
  # these behind a load balancer for availability; all share the database.
  server:
    build: &build
      context: ..
      dockerfile: deploy/Dockerfile
    image: sunfarm:latest
    command: ["serve"]
    ports:
      - "${SUNFARM_PUBLISH:-127.0.0.1:8080}:8080"
    environment:
      SUNFARM_LISTEN: 0.0.0.0:8080
      SUNFARM_DATABASE_URL: *database-url
      SUNFARM_THREADS: "0"
      # With PostgreSQL the data folder is only this container's cache.
      SUNFARM_DATA: /data
      SUNFARM_LOG_FORMAT: json
      SUNFARM_TOKEN: ${SUNFARM_TOKEN:-}
      # Only the host's loopback port reaches it (see the top of this file).
      SUNFARM_ALLOW_OPEN: "true"
    depends_on:
      postgres:
        condition: service_healthy
    healthcheck:
      test: ["CMD", "/usr/local/bin/sunfarm", "healthcheck", "http://127.0.0.1:8080/readyz"]
      interval: 10s
      timeout: 5s
      start_period: 20s
      retries: 3
    stop_signal: SIGTERM
    stop_grace_period: 30s
    restart: unless-stopped

  # Render-only processes: claim buckets, render them on every core.
  worker:
    build: *build
    image: sunfarm:latest
    command: ["worker"]
    environment:
      SUNFARM_DATABASE_URL: *database-url
      SUNFARM_DATA: /data
      SUNFARM_LEASE_SECONDS: "30"
      SUNFARM_SHUTDOWN_GRACE: "20"
      SUNFARM_LOG_FORMAT: json
      # Probes for the health check below, inside the container only.
      SUNFARM_HEALTH_LISTEN: 127.0.0.1:9090
    deploy:
      replicas: 3
    healthcheck:
      test: ["CMD", "/usr/local/bin/sunfarm", "healthcheck", "http://127.0.0.1:9090/readyz"]
      interval: 10s
      timeout: 5s
      start_period: 20s
      retries: 3
    depends_on:
      postgres:
        condition: service_healthy
      # Workers start once the API server is ready (/readyz).
      server:
        condition: service_healthy
    # Longer than SUNFARM_SHUTDOWN_GRACE so in-flight buckets can finish.
    stop_signal: SIGTERM
    stop_grace_period: 30s
    restart: unless-stopped

volumes:
  postgres-data:
