# Single node (SQLite): docker compose -f deploy/compose.yaml up --build
# Scale-out (PostgreSQL, API server + three workers): deploy/compose.scale.yaml
# Then: curl http://127.0.0.1:8080/healthz
#
# The port is published on the host's loopback interface only, so without
# a token only this machine can reach the farm; inside the container the
# server listens on every interface, which SUNFARM_ALLOW_OPEN permits. To
# publish it further, set SUNFARM_TOKEN (in the shell or an .env file) and
# SUNFARM_PUBLISH (e.g. 0.0.0.0:8080).
services:
  sunfarm:
    build:
      context: ..
      dockerfile: deploy/Dockerfile
    image: sunfarm:latest
    ports:
      - "${SUNFARM_PUBLISH:-127.0.0.1:8080}:8080"
    environment:
      SUNFARM_LISTEN: 0.0.0.0:8080
      SUNFARM_DATA: /data
      SUNFARM_LOG_FORMAT: json
      # Set SUNFARM_TOKEN in the shell (or an .env file) to require a bearer token.
      SUNFARM_TOKEN: ${SUNFARM_TOKEN:-}
      # Only the host's loopback port reaches it (see above).
      SUNFARM_ALLOW_OPEN: "true"
    volumes:
      - sunfarm-data:/data
    healthcheck:
      # Ready: the database answers and the data folder can be written.
      test: ["CMD", "/usr/local/bin/sunfarm", "healthcheck", "http://127.0.0.1:8080/readyz"]
      interval: 15s
      timeout: 5s
      start_period: 20s
      retries: 3
    # Longer than SUNFARM_SHUTDOWN_GRACE (20 s) so in-flight buckets can finish.
    stop_signal: SIGTERM
    stop_grace_period: 30s
    restart: unless-stopped

volumes:
  sunfarm-data:
