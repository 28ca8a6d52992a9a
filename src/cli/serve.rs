//! `sunfarm serve`: flags (each also an environment variable), logging,
//! signals. The service itself is [`crate::api::serve`].
use crate::api::defaults as api_defaults;
use crate::api::ApiConfig;
use crate::farm::{defaults, FarmConfig, OrphanPolicy};
use clap::{Args, ValueEnum};
use std::net::SocketAddr;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum LogFormat {
    /// Human-readable lines.
    Text,
    /// One JSON object per line (for containers and log collectors).
    Json,
}

#[derive(Args, Debug)]
pub struct ServeArgs {
    /// Address to listen on.
    #[arg(long, env = "SUNFARM_LISTEN", default_value = "127.0.0.1:8080")]
    pub listen: SocketAddr,
    /// Data folder: sunfarm.db (SQLite, WAL) and jobs/<id>/ (scenes, tiles,
    /// images). With PostgreSQL only this process's cache: give each process its own.
    #[arg(long, env = "SUNFARM_DATA", default_value = "./sunfarm-data")]
    pub data: PathBuf,
    /// Database: sqlite://PATH (default: DATA/sunfarm.db) or postgres://… (scale-out:
    /// any number of servers and `sunfarm worker`s share it).
    #[arg(long, env = "SUNFARM_DATABASE_URL", hide_env_values = true)]
    pub database_url: Option<String>,
    /// Render threads [default: one per core]; 0 = API only (workers render).
    #[arg(long, env = "SUNFARM_THREADS")]
    pub threads: Option<usize>,
    /// Hosts a job's `notify_url` may name (`hooks.example.com,10.0.0.5`;
    /// `*` for any host): the server calls them from inside your network, so
    /// list only what it should reach. Without it webhooks are refused.
    #[arg(long, env = "SUNFARM_WEBHOOK_ALLOW_HOSTS", value_delimiter = ',')]
    pub webhook_allow_hosts: Vec<String>,
    /// Sign webhooks: `X-Sunfarm-Signature: sha256=HEX`, the HMAC-SHA256 of
    /// the body under this secret.
    #[arg(long, env = "SUNFARM_WEBHOOK_SECRET", hide_env_values = true)]
    pub webhook_secret: Option<String>,
    /// Tags of this server's render pool (`gpu,linux`), as `sunfarm worker
    /// --tags`: it renders only jobs whose `requires` tags it all has.
    #[arg(long, env = "SUNFARM_TAGS", value_parser = super::parse_tags)]
    pub tags: Option<crate::farm::tags::Tags>,
    /// Require `Authorization: Bearer <TOKEN>` on /v1/* and /metrics.
    #[arg(long, env = "SUNFARM_TOKEN", hide_env_values = true)]
    pub token: Option<String>,
    /// Users file (TOML: users, roles, token hashes, quotas; see `sunfarm user
    /// add`). Reloaded on SIGHUP and when it changes. With --token as well,
    /// that token is one more admin user.
    #[arg(long, env = "SUNFARM_USERS")]
    pub users: Option<PathBuf>,
    /// Submits per user and minute (up to that many at once); more get 429
    /// with Retry-After. 0 = no limit.
    #[arg(long, env = "SUNFARM_SUBMITS_PER_MINUTE", default_value_t = api_defaults::SUBMITS_PER_MINUTE)]
    pub submits_per_minute: u32,
    /// Failed authentications per client address and minute; past that the
    /// address gets 429 with Retry-After. 0 = no limit.
    #[arg(long, env = "SUNFARM_AUTH_FAILURES_PER_MINUTE", default_value_t = api_defaults::AUTH_FAILURES_PER_MINUTE)]
    pub auth_failures_per_minute: u32,
    /// Listen on a non-loopback address without a token (anyone who can
    /// reach it may submit and delete jobs). Without it, such a `--listen`
    /// with no `--token` is refused.
    #[arg(long, env = "SUNFARM_ALLOW_OPEN")]
    pub allow_open: bool,
    /// Largest upload (scene plus assets), in MiB.
    #[arg(long, env = "SUNFARM_MAX_UPLOAD_MB", default_value_t = api_defaults::MAX_UPLOAD_MB)]
    pub max_upload_mb: u64,
    /// Largest image accepted, in pixels (width × height).
    #[arg(long, env = "SUNFARM_MAX_PIXELS", default_value_t = defaults::MAX_PIXELS)]
    pub max_pixels: u64,
    /// Largest samples per pixel accepted (4^aa_max × samples).
    #[arg(long, env = "SUNFARM_MAX_SAMPLES", default_value_t = defaults::MAX_SAMPLES_PER_PIXEL)]
    pub max_samples: u64,
    /// Most frames of one sequence job; a larger frame set is refused (422).
    #[arg(long, env = "SUNFARM_MAX_FRAMES", default_value_t = defaults::MAX_FRAMES)]
    pub max_frames: u64,
    #[command(flatten)]
    pub render: super::farm_flags::RenderFlags,
    // --- start-up recovery of job folders the database does not list ---
    /// Start even though the database lists no jobs while DATA/jobs/ holds
    /// rendered job folders (a replaced or restored database): move those
    /// folders to DATA/orphans/.
    #[arg(
        long,
        env = "SUNFARM_ADOPT_ORPHANS",
        conflicts_with = "discard_orphans"
    )]
    pub adopt_orphans: bool,
    /// Delete job folders the database does not list, instead of moving them
    /// to DATA/orphans/ (and start even if the database looks replaced).
    #[arg(long, env = "SUNFARM_DISCARD_ORPHANS")]
    pub discard_orphans: bool,
    #[command(flatten)]
    pub http: HttpLimitArgs,
    #[command(flatten)]
    pub retention: RetentionArgs,
}

/// Automatic removal of old finished jobs with their files.
#[derive(Args, Debug)]
pub struct RetentionArgs {
    /// Delete completed jobs (and their files) this long after they
    /// finished, e.g. 7d, 12h, 30m. Default: keep them.
    #[arg(long, env = "SUNFARM_RETAIN_COMPLETED", value_parser = parse_retention)]
    pub retain_completed: Option<Duration>,
    /// The same for failed jobs.
    #[arg(long, env = "SUNFARM_RETAIN_FAILED", value_parser = parse_retention)]
    pub retain_failed: Option<Duration>,
    /// The same for canceled jobs.
    #[arg(long, env = "SUNFARM_RETAIN_CANCELED", value_parser = parse_retention)]
    pub retain_canceled: Option<Duration>,
}

/// A retention period: a humantime duration of at least one second and at
/// most 100 years.
fn parse_retention(raw: &str) -> Result<Duration, String> {
    let d = humantime::parse_duration(raw.trim()).map_err(|e| e.to_string())?;
    if d < Duration::from_secs(1) || d > Duration::from_secs(100 * 365 * 86_400) {
        return Err("a retention is between 1s and 100 years".into());
    }
    Ok(d)
}

/// HTTP hardening: timeouts, connection cap, upload shape, origins.
#[derive(Args, Debug)]
pub struct HttpLimitArgs {
    /// Seconds a connection has to send a request's headers (also how long
    /// an idle keep-alive connection stays open).
    #[arg(long, env = "SUNFARM_HEADER_TIMEOUT_SECONDS", default_value_t = api_defaults::HEADER_TIMEOUT_SECONDS, value_parser = clap::value_parser!(u64).range(1..=3600))]
    pub header_timeout_seconds: u64,
    /// Seconds a request body may send nothing before it is aborted (408).
    #[arg(long, env = "SUNFARM_BODY_IDLE_TIMEOUT_SECONDS", default_value_t = api_defaults::BODY_IDLE_TIMEOUT_SECONDS, value_parser = clap::value_parser!(u64).range(1..=3600))]
    pub body_idle_timeout_seconds: u64,
    /// Most connections served at once; more wait until one closes.
    #[arg(long, env = "SUNFARM_MAX_CONNECTIONS", default_value_t = api_defaults::MAX_CONNECTIONS, value_parser = clap::value_parser!(u64).range(1..=1_000_000))]
    pub max_connections: u64,
    /// Most multipart parts in one upload.
    #[arg(long, env = "SUNFARM_MAX_UPLOAD_PARTS", default_value_t = api_defaults::MAX_UPLOAD_PARTS, value_parser = clap::value_parser!(u64).range(1..=1_000_000))]
    pub max_upload_parts: u64,
    /// Most folders the asset paths of one upload may create.
    #[arg(long, env = "SUNFARM_MAX_UPLOAD_FOLDERS", default_value_t = api_defaults::MAX_UPLOAD_FOLDERS, value_parser = clap::value_parser!(u64).range(0..=1_000_000))]
    pub max_upload_folders: u64,
    /// Origins (`scheme://host[:port]`, comma-separated) besides the
    /// server's own whose browser pages may submit, change or delete jobs.
    #[arg(long, env = "SUNFARM_ALLOWED_ORIGINS", value_delimiter = ',')]
    pub allowed_origins: Vec<String>,
}

pub(super) fn init_logging(format: LogFormat) {
    use tracing_subscriber::EnvFilter;
    let filter = EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| EnvFilter::new("info,sqlx=warn,tower_http=warn"));
    use std::io::IsTerminal;
    let builder = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_ansi(std::io::stderr().is_terminal())
        .with_writer(std::io::stderr);
    match format {
        LogFormat::Text => builder.init(),
        LogFormat::Json => builder.json().flatten_event(true).init(),
    }
}

/// Resolves on SIGTERM (what Kubernetes and Docker send) or SIGINT (Ctrl-C).
pub(super) async fn shutdown_signal() {
    use tokio::signal::unix::{signal, SignalKind};
    let mut term = signal(SignalKind::terminate()).expect("SIGTERM handler");
    let mut int = signal(SignalKind::interrupt()).expect("SIGINT handler");
    tokio::select! {
        _ = term.recv() => tracing::info!("SIGTERM received"),
        _ = int.recv() => tracing::info!("SIGINT received"),
    }
}

/// Why `serve` will not listen where it was asked to: a non-loopback
/// address with neither a token nor `--allow-open`.
/// A users file (`--users`) guards it as a token does.
pub fn open_listen_refusal(
    listen: SocketAddr,
    token: Option<&str>,
    users: bool,
    allow_open: bool,
) -> Option<String> {
    let has_token = users || token.is_some_and(|t| !t.is_empty());
    if has_token || allow_open || listen.ip().is_loopback() {
        return None;
    }
    Some(format!(
        "refusing to listen on {listen} without a token: anyone who can reach it could submit, \
         cancel and delete jobs. Set --token (SUNFARM_TOKEN) or --users (SUNFARM_USERS), listen on a loopback address \
         (--listen 127.0.0.1:{port}), or pass --allow-open (SUNFARM_ALLOW_OPEN=true) when \
         something else guards the address",
        port = listen.port()
    ))
}

fn sunfarm_retention(args: &RetentionArgs) -> crate::farm::Retention {
    crate::farm::Retention {
        completed: args.retain_completed,
        failed: args.retain_failed,
        canceled: args.retain_canceled,
    }
}

pub fn run(args: ServeArgs) -> ExitCode {
    let users_path = args.users.clone().filter(|p| !p.as_os_str().is_empty());
    if let Some(why) = open_listen_refusal(
        args.listen,
        args.token.as_deref(),
        users_path.is_some(),
        args.allow_open,
    ) {
        eprintln!("sunfarm serve: {why}");
        return ExitCode::from(2);
    }
    let users = match users_path {
        Some(path) => match crate::users::Directory::new(Some(path), args.token.clone()) {
            Ok(dir) => Some(std::sync::Arc::new(dir)),
            Err(e) => {
                eprintln!("sunfarm serve: {e}");
                return ExitCode::from(2);
            }
        },
        None => None,
    };
    init_logging(args.render.log_format);
    if users.is_none()
        && args.token.as_deref().is_none_or(str::is_empty)
        && !args.listen.ip().is_loopback()
    {
        tracing::warn!(
            listen = %args.listen,
            "OPEN SERVER: no --users and no --token; anyone who can reach this address may submit, cancel and delete jobs"
        );
    }
    let mut farm = FarmConfig::new(&args.data);
    farm.database_url = args.database_url.filter(|u| !u.is_empty());
    if let Some(threads) = args.threads {
        farm.threads = threads;
    }
    farm.tags = args.tags.clone().unwrap_or_default();
    farm.max_pixels = args.max_pixels;
    farm.max_samples_per_pixel = args.max_samples;
    farm.max_frames = args.max_frames;
    args.render.apply(&mut farm);
    farm.orphans = match (args.adopt_orphans, args.discard_orphans) {
        (true, _) => OrphanPolicy::Adopt,
        (_, true) => OrphanPolicy::Discard,
        _ => OrphanPolicy::Keep,
    };
    farm.retention = sunfarm_retention(&args.retention);
    let http = &args.http;
    let count = |n: u64| usize::try_from(n).unwrap_or(usize::MAX);
    let api = ApiConfig {
        token: args.token.filter(|t| !t.is_empty()),
        users,
        submits_per_minute: args.submits_per_minute,
        auth_failures_per_minute: args.auth_failures_per_minute,
        max_upload_bytes: args.max_upload_mb.saturating_mul(1 << 20),
        max_upload_parts: count(http.max_upload_parts),
        max_upload_folders: count(http.max_upload_folders),
        header_timeout: Duration::from_secs(http.header_timeout_seconds),
        body_idle_timeout: Duration::from_secs(http.body_idle_timeout_seconds),
        max_connections: count(http.max_connections),
        allowed_origins: http
            .allowed_origins
            .iter()
            .map(|o| o.trim().to_string())
            .filter(|o| !o.is_empty())
            .collect(),
        webhooks: crate::api::webhooks::WebhookPolicy {
            allow_hosts: args
                .webhook_allow_hosts
                .iter()
                .map(|h| h.trim().to_string())
                .filter(|h| !h.is_empty())
                .collect(),
            secret: args.webhook_secret.clone().filter(|s| !s.is_empty()),
        },
    };
    let runtime = match super::farm_flags::runtime("serve", "sunfarm-http", None) {
        Ok(rt) => rt,
        Err(code) => return code,
    };
    let result = runtime.block_on(async move {
        let listener = tokio::net::TcpListener::bind(args.listen)
            .await
            .map_err(|e| format!("cannot listen on {}: {e}", args.listen))?;
        crate::api::serve(listener, farm, api, shutdown_signal())
            .await
            .map_err(|e| e.to_string())
    });
    // Render threads still busy after the grace period are abandoned: their
    // leases were released and the database is closed.
    runtime.shutdown_timeout(Duration::from_secs(1));
    super::farm_flags::exit_code("serve", result)
}
