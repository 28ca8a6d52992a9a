//! `sunfarm worker`: a render-only process of a PostgreSQL farm. It runs the
//! same farm as `sunfarm serve` (the same scheduler, leases and storage),
//! without HTTP.
use super::serve::{init_logging, shutdown_signal};
use crate::farm::{Farm, FarmConfig, ProcessKind};
use clap::Args;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

#[derive(Args, Debug)]
pub struct WorkerArgs {
    /// The farm's database: postgres://… (the one the servers use).
    #[arg(long, env = "SUNFARM_DATABASE_URL", hide_env_values = true)]
    pub database_url: String,
    /// Render threads [default: one per core].
    #[arg(long, env = "SUNFARM_THREADS", value_parser = clap::value_parser!(u64).range(1..))]
    pub threads: Option<u64>,
    /// Worker name (unique per farm; its lease owner id is `worker:NAME`)
    /// [default: HOSTNAME-PID].
    #[arg(long, env = "SUNFARM_WORKER_NAME")]
    pub name: Option<String>,
    /// Tags of this worker (`gpu,linux`): it renders only jobs whose
    /// `requires` tags it all has (jobs without `requires` too). At most 16
    /// tags of letters, digits, `-`, `_` and `.`, 32 bytes each.
    #[arg(long, env = "SUNFARM_WORKER_TAGS", value_parser = super::parse_tags)]
    pub tags: Option<crate::farm::tags::Tags>,
    /// Cache folder for job scenes [default: a fresh folder in the temporary
    /// directory, removed on exit].
    #[arg(long, env = "SUNFARM_DATA")]
    pub data: Option<PathBuf>,
    #[command(flatten)]
    pub render: super::farm_flags::RenderFlags,
    /// Serve `GET /healthz` (the process is up) and `GET /readyz` (database
    /// reachable, cache writable, not shutting down) on this address, for
    /// container and Kubernetes probes [default: no HTTP at all].
    #[arg(long, env = "SUNFARM_HEALTH_LISTEN")]
    pub health_listen: Option<std::net::SocketAddr>,
}

pub fn run(args: WorkerArgs) -> ExitCode {
    init_logging(args.render.log_format);
    if !crate::store::is_postgres_url(&args.database_url) {
        eprintln!(
            "sunfarm worker: --database-url must be postgres://… (with SQLite, `sunfarm serve` renders itself)"
        );
        return ExitCode::from(2);
    }
    let temp_cache = args.data.is_none();
    let data = args.data.unwrap_or_else(|| {
        std::env::temp_dir().join(format!("sunfarm-worker-{}", std::process::id()))
    });
    let mut config = FarmConfig::new(&data);
    config.database_url = Some(args.database_url);
    config.kind = ProcessKind::Worker;
    config.name = args.name.filter(|n| !n.is_empty());
    config.tags = args.tags.unwrap_or_default();
    if let Some(threads) = args.threads {
        config.threads = threads as usize;
    }
    args.render.apply(&mut config);
    let runtime = match super::farm_flags::runtime("worker", "sunfarm-worker", Some(2)) {
        Ok(rt) => rt,
        Err(code) => return code,
    };
    let health_listen = args.health_listen;
    let result = runtime.block_on(async move {
        // Bound before the farm starts, so a taken port fails at once.
        let probes = match health_listen {
            Some(addr) => Some(
                tokio::net::TcpListener::bind(addr)
                    .await
                    .map_err(|e| format!("cannot listen on {addr} (--health-listen): {e}"))?,
            ),
            None => None,
        };
        let farm = Farm::start(config).await.map_err(|e| e.to_string())?;
        let stop = farm.shutdown_token();
        if let Some(listener) = probes {
            let addr = listener.local_addr().map_err(|e| e.to_string())?;
            tracing::info!(%addr, "worker probes: GET /healthz, /readyz");
            let app = crate::api::probe_router(farm.clone());
            // Answers through the drain (/readyz then says "shutting down")
            // and ends with the runtime.
            tokio::spawn(async move {
                if let Err(e) = axum::serve(listener, app).await {
                    tracing::error!(error = %e, "worker probe server failed");
                }
            });
        }
        tracing::info!(
            id = %farm.worker_id(),
            threads = farm.threads(),
            "sunfarm worker ready"
        );
        tokio::select! {
            _ = shutdown_signal() => {}
            _ = stop.cancelled() => {}
        }
        tracing::info!("shutting down");
        farm.shutdown().await;
        farm.close().await;
        Ok::<(), String>(())
    });
    runtime.shutdown_timeout(Duration::from_secs(1));
    if temp_cache {
        let _ = std::fs::remove_dir_all(&data);
    }
    super::farm_flags::exit_code("worker", result)
}
