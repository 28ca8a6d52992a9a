# Single node (SQLite): docker compose -f deploy/compose.yaml up --build
# Scale-out (PostgreSQL, API server + three workers): deploy/compose.scale.yaml
# Then: curl http://127.0.0.1:8080/healthz
services:
  sunfarm:
    build:
      context: ..
      dockerfile: deploy/Dockerfile
    image: sunfarm:latest
    ports:
      - "8080:8080"
    environment:
      SUNFARM_LISTEN: 0.0.0.0:8080
      SUNFARM_DATA: /data
      SUNFARM_LOG_FORMAT: json
      # Set SUNFARM_TOKEN in the shell (or an .env file) to require a bearer token.
      SUNFARM_TOKEN: ${SUNFARM_TOKEN:-}
    volumes:
      - sunfarm-data:/data
    # Longer than SUNFARM_SHUTDOWN_GRACE (20 s) so in-flight buckets can finish.
    stop_signal: SIGTERM
    stop_grace_period: 30s
    restart: unless-stopped

volumes:
  sunfarm-data:
