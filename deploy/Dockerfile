# syntax=docker/dockerfile:1
# sunfarm service image. Build from the repository root:
#   docker build -f deploy/Dockerfile -t sunfarm .

# --- build stage: compile the release binary --------------------------------
FROM rust:1-bookworm AS build
WORKDIR /src
# Target CPU (x86-64-v3, see .cargo/config.toml). For older hosts:
#   docker build --build-arg RUSTFLAGS="-C target-cpu=x86-64" ...
COPY .cargo ./.cargo
ARG RUSTFLAGS
# Dependency layer: with only the manifest and empty stand-ins for the
# package's own targets, fetch and compile every dependency. Docker reuses
# this layer until Cargo.toml or Cargo.lock change, so a source edit
# recompiles sunfarm alone.
COPY Cargo.toml Cargo.lock ./
RUN mkdir -p src benches tests \
 && echo 'fn main() {}' > src/main.rs \
 && touch src/lib.rs \
 && for bench in api_latency parse render_vs_sunflow scale; do echo 'fn main() {}' > "benches/$bench.rs"; done \
 && for test in farm_isolation job_control suite; do touch "tests/$test.rs"; done \
 && cargo fetch --locked \
 && cargo build --release --locked --bin sunfarm \
 && rm -rf src benches tests
COPY src ./src
COPY migrations ./migrations
COPY openapi.yaml ./
COPY benches ./benches
COPY tests ./tests
# The copied sources may be older than the stand-ins' build: make cargo see them.
RUN touch src/lib.rs src/main.rs \
 && cargo build --release --locked --bin sunfarm \
 && cp target/release/sunfarm /usr/local/bin/sunfarm

# --- runtime stage: a small image running as an unprivileged user -----------
FROM debian:bookworm-slim
# CA certificates: TLS to a managed PostgreSQL (sslmode=verify-full) and
# `sunfarm submit` to an https:// server.
RUN apt-get update \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends ca-certificates \
 && rm -rf /var/lib/apt/lists/*
RUN groupadd --system --gid 10001 sunfarm \
 && useradd --system --uid 10001 --gid sunfarm --home-dir /data --shell /usr/sbin/nologin sunfarm \
 && mkdir -p /data && chown sunfarm:sunfarm /data
COPY --from=build /usr/local/bin/sunfarm /usr/local/bin/sunfarm
USER 10001:10001
# Listening on every interface of the container needs a token
# (SUNFARM_TOKEN), or SUNFARM_ALLOW_OPEN=true when only a loopback port of
# the host is published (deploy/compose.yaml does that).
ENV SUNFARM_LISTEN=0.0.0.0:8080 \
    SUNFARM_DATA=/data \
    SUNFARM_LOG_FORMAT=json
# Jobs, tiles, images and the SQLite database live here.
VOLUME ["/data"]
EXPOSE 8080
# `sunfarm healthcheck` probes http://127.0.0.1:8080/healthz (no curl in the
# image). A worker container sets SUNFARM_HEALTHCHECK_URL to its
# --health-listen address, or overrides this check.
HEALTHCHECK --interval=15s --timeout=5s --start-period=20s --retries=3 \
  CMD ["/usr/local/bin/sunfarm", "healthcheck"]
# The server drains in-flight buckets on SIGTERM and exits 0.
STOPSIGNAL SIGTERM
ENTRYPOINT ["/usr/local/bin/sunfarm"]
CMD ["serve"]
