# syntax=docker/dockerfile:1
# sunfarm service image. Build from the repository root:
#   docker build -f deploy/Dockerfile -t sunfarm .

# --- build stage: compile the release binary --------------------------------
FROM rust:1-bookworm AS build
WORKDIR /src
# Dependencies first, so source edits do not refetch the crate index.
COPY Cargo.toml Cargo.lock ./
# Target CPU (x86-64-v3, see .cargo/config.toml). For older hosts:
#   docker build --build-arg RUSTFLAGS="-C target-cpu=x86-64" ...
COPY .cargo ./.cargo
ARG RUSTFLAGS
COPY src ./src
COPY migrations ./migrations
COPY openapi.yaml ./
COPY benches ./benches
COPY tests ./tests
RUN --mount=type=cache,target=/usr/local/cargo/registry \
    --mount=type=cache,target=/src/target \
    cargo build --release --locked --bin sunfarm \
 && cp target/release/sunfarm /usr/local/bin/sunfarm

# --- runtime stage: a small image running as an unprivileged user -----------
FROM debian:bookworm-slim
RUN groupadd --system --gid 10001 sunfarm \
 && useradd --system --uid 10001 --gid sunfarm --home-dir /data --shell /usr/sbin/nologin sunfarm \
 && mkdir -p /data && chown sunfarm:sunfarm /data
COPY --from=build /usr/local/bin/sunfarm /usr/local/bin/sunfarm
USER 10001:10001
ENV SUNFARM_LISTEN=0.0.0.0:8080 \
    SUNFARM_DATA=/data \
    SUNFARM_LOG_FORMAT=json
# Jobs, tiles, images and the SQLite database live here.
VOLUME ["/data"]
EXPOSE 8080
# The server drains in-flight buckets on SIGTERM and exits 0.
STOPSIGNAL SIGTERM
ENTRYPOINT ["/usr/local/bin/sunfarm"]
CMD ["serve"]
