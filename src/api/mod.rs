//! HTTP API of `sunfarm serve` (axum). Routes are registered through
//! [`RouteTable`], which records every (method, path) as it builds the
//! router, so [`route_table`] is the router's own list (checked against
//! `openapi.yaml` by a test).
//!
//! Files: `jobs` (submit, list, get, patch, delete, cancel), `upload`
//! (multipart limits), `images` (EXR/PNG downloads with ranges), `preview`
//! (the cached, downscaled preview), `events` (SSE), `health` (health,
//! readiness, metrics, OpenAPI), `model` (the JSON job object), `error` (the
//! one error type), `guard` (bearer token and Origin checks), `drain` (reading
//! the rest of a request's body so the client sees the answer), `server` (the
//! accept loop with its timeouts and connection cap), `blobs` (content-addressed
//! assets: `HEAD`/`PUT /v1/blobs/{sha256}`).
use crate::farm::{Farm, FarmConfig, FarmError};
use crate::users::Directory;
use axum::extract::{DefaultBodyLimit, Request};
use axum::middleware;
use axum::response::Response;
use axum::routing::{self, MethodRouter};
use axum::Router;
use std::future::Future;
use std::sync::Arc;
use std::time::Duration;
use tower_http::timeout::TimeoutBody;
use tower_http::trace::TraceLayer;

mod access;
mod audit;
mod blobs;
mod control;
mod dashboard;
mod drain;
mod error;
mod events;
mod farm_events;
mod farm_summary;
mod frames;
mod guard;
mod health;
mod images;
mod jobs;
mod limiter;
mod me;
mod model;
mod preview;
mod quota;
mod server;
mod tar_download;
mod tar_upload;
mod upload;
pub mod webhooks;
mod workers;

pub use access::{allows, rule, Need};
pub use error::AppError;
pub use health::probe_router;
pub use model::JobView;

/// HTTP settings of `sunfarm serve`.
#[derive(Clone, Debug)]
pub struct ApiConfig {
    /// With a token, `/v1/*` and `/metrics` need `Authorization: Bearer <token>`
    /// (the token is a single admin user).
    pub token: Option<String>,
    /// The users (`--users`, with `--token` added); when set, `token` is
    /// not looked at.
    pub users: Option<Arc<Directory>>,
    /// Submits per user (per client address on an open server) and minute,
    /// up to as many at once; 0 = no limit.
    pub submits_per_minute: u32,
    /// Failed authentications per client address and minute before that
    /// address gets 429; 0 = no limit.
    pub auth_failures_per_minute: u32,
    /// Largest request body accepted (uploads).
    pub max_upload_bytes: u64,
    /// Most parts in one multipart upload (scene, assets and text fields).
    pub max_upload_parts: usize,
    /// Most distinct folders the asset paths of one upload may create.
    pub max_upload_folders: usize,
    /// A connection must send a request's headers within this time after it
    /// opens or after its previous response (idle keep-alive connections
    /// close after it too).
    pub header_timeout: Duration,
    /// A request body that sends nothing for this long is aborted.
    pub body_idle_timeout: Duration,
    /// Most connections served at once; more wait in the listen backlog.
    pub max_connections: usize,
    /// Origins (`scheme://host[:port]`) besides the server's own that may
    /// send state-changing requests from a browser.
    pub allowed_origins: Vec<String>,
    /// Which `notify_url`s are accepted and how webhooks are signed.
    pub webhooks: webhooks::WebhookPolicy,
}

/// The defaults of [`ApiConfig::default`]; `serve`'s flags show and use
/// these same values.
pub mod defaults {
    pub const SUBMITS_PER_MINUTE: u32 = 120;
    pub const AUTH_FAILURES_PER_MINUTE: u32 = 10;
    pub const MAX_UPLOAD_MB: u64 = 256;
    pub const MAX_UPLOAD_PARTS: u64 = 4096;
    pub const MAX_UPLOAD_FOLDERS: u64 = 256;
    pub const HEADER_TIMEOUT_SECONDS: u64 = 10;
    pub const BODY_IDLE_TIMEOUT_SECONDS: u64 = 30;
    pub const MAX_CONNECTIONS: u64 = 512;
}

impl Default for ApiConfig {
    fn default() -> Self {
        ApiConfig {
            token: None,
            users: None,
            submits_per_minute: defaults::SUBMITS_PER_MINUTE,
            auth_failures_per_minute: defaults::AUTH_FAILURES_PER_MINUTE,
            max_upload_bytes: defaults::MAX_UPLOAD_MB << 20,
            max_upload_parts: defaults::MAX_UPLOAD_PARTS as usize,
            max_upload_folders: defaults::MAX_UPLOAD_FOLDERS as usize,
            header_timeout: Duration::from_secs(defaults::HEADER_TIMEOUT_SECONDS),
            body_idle_timeout: Duration::from_secs(defaults::BODY_IDLE_TIMEOUT_SECONDS),
            max_connections: defaults::MAX_CONNECTIONS as usize,
            allowed_origins: Vec::new(),
            webhooks: webhooks::WebhookPolicy::default(),
        }
    }
}

#[derive(Clone)]
pub struct AppState {
    pub farm: Farm,
    access: Arc<access::Access>,
    max_upload_bytes: u64,
    upload_limits: upload::UploadLimits,
    allowed_origins: Arc<[String]>,
    previews: Arc<preview::PreviewCache>,
    /// Farm-wide events for `GET /v1/events` (replay buffer and live feed).
    journal: Arc<farm_events::Journal>,
    /// The last measured disk use of `GET /v1/farm`.
    disk_usage: Arc<farm_summary::DiskCache>,
    /// Checks `notify_url`s at submit.
    webhooks: Arc<webhooks::WebhookPolicy>,
}

/// One registered route.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RouteInfo {
    pub method: &'static str,
    pub path: &'static str,
    /// Whether the bearer token (when configured) is required.
    pub auth: bool,
}

/// Builds the router while recording its routes.
struct RouteTable {
    protected: Router<AppState>,
    public: Router<AppState>,
    routes: Vec<RouteInfo>,
}

impl RouteTable {
    fn add(
        mut self,
        method: &'static str,
        path: &'static str,
        auth: bool,
        handler: MethodRouter<AppState>,
    ) -> Self {
        self.routes.push(RouteInfo { method, path, auth });
        if auth {
            self.protected = self.protected.route(path, handler);
        } else {
            self.public = self.public.route(path, handler);
        }
        self
    }
}

fn build(state: Option<AppState>) -> (Router, Vec<RouteInfo>) {
    use routing::{delete, get, head, patch, post, put};
    let table = RouteTable {
        protected: Router::new(),
        public: Router::new(),
        routes: Vec::new(),
    }
    .add("POST", "/v1/jobs", true, post(jobs::submit))
    .add("GET", "/v1/jobs", true, get(jobs::list))
    .add("GET", "/v1/jobs/{id}", true, get(jobs::get_one))
    .add("PATCH", "/v1/jobs/{id}", true, patch(jobs::update))
    .add("DELETE", "/v1/jobs/{id}", true, delete(jobs::remove))
    .add("POST", "/v1/jobs/{id}/cancel", true, post(jobs::cancel))
    .add("POST", "/v1/jobs/check", true, post(jobs::check))
    .add("DELETE", "/v1/jobs", true, delete(control::delete_bulk))
    .add("POST", "/v1/jobs/{id}/pause", true, post(control::pause))
    .add("POST", "/v1/jobs/{id}/resume", true, post(control::resume))
    .add(
        "POST",
        "/v1/jobs/{id}/requeue",
        true,
        post(control::requeue),
    )
    .add("GET", "/v1/jobs/{id}/buckets", true, get(control::buckets))
    .add("GET", "/v1/jobs/{id}/events", true, get(events::stream))
    .add("GET", "/v1/jobs/{id}/image.exr", true, get(images::exr))
    .add("GET", "/v1/jobs/{id}/image.png", true, get(images::png))
    .add("GET", "/v1/jobs/{id}/frames", true, get(frames::list))
    .add(
        "GET",
        "/v1/jobs/{id}/images.tar",
        true,
        get(tar_download::images_tar),
    )
    .add(
        "GET",
        "/v1/jobs/{id}/frames/{n}",
        true,
        get(frames::get_one),
    )
    .add(
        "GET",
        "/v1/jobs/{id}/frames/{n}/image.exr",
        true,
        get(frames::exr),
    )
    .add(
        "GET",
        "/v1/jobs/{id}/frames/{n}/image.png",
        true,
        get(frames::png),
    )
    .add(
        "GET",
        "/v1/jobs/{id}/frames/{n}/preview.png",
        true,
        get(frames::preview),
    )
    .add(
        "GET",
        "/v1/jobs/{id}/preview.png",
        true,
        get(preview::preview),
    )
    .add("HEAD", "/v1/blobs/{sha256}", true, head(blobs::head))
    .add("PUT", "/v1/blobs/{sha256}", true, put(blobs::put))
    .add("GET", "/v1/workers", true, get(workers::list))
    .add("DELETE", "/v1/workers/{id}", true, delete(workers::forget))
    .add("POST", "/v1/workers/{id}/drain", true, post(workers::drain))
    .add(
        "POST",
        "/v1/workers/{id}/undrain",
        true,
        post(workers::undrain),
    )
    .add("GET", "/v1/events", true, get(farm_events::stream))
    .add("GET", "/v1/farm", true, get(farm_summary::summary))
    .add("GET", "/v1/me", true, get(me::me))
    .add("GET", "/v1/audit", true, get(audit::list))
    .add("GET", "/metrics", true, get(health::metrics))
    .add("GET", "/healthz", false, get(health::healthz))
    .add("GET", "/readyz", false, get(health::readyz))
    .add("GET", "/openapi.yaml", false, get(health::openapi));
    let table = dashboard::routes(table);
    let routes = table.routes;
    let Some(state) = state else {
        return (Router::new(), routes);
    };
    let protected = table.protected.route_layer(middleware::from_fn_with_state(
        state.clone(),
        access::authorize,
    ));
    let max_body = usize::try_from(state.max_upload_bytes).unwrap_or(usize::MAX);
    let body_idle = state.upload_limits.body_idle_timeout;
    let drain_limit = drain::drain_bytes(state.max_upload_bytes);
    let router = protected
        .merge(table.public)
        .fallback(|req: Request| async move { AppError::NoRoute(req.uri().path().to_string()) })
        .method_not_allowed_fallback(|| async { AppError::MethodNotAllowed })
        .layer(DefaultBodyLimit::max(max_body))
        .layer(middleware::from_fn_with_state(
            state.clone(),
            guard::check_origin,
        ))
        .layer(middleware::from_fn(move |req: Request, next| {
            drain::drain_rest(drain_limit, req, next)
        }))
        .layer(tower::util::MapRequestLayer::new(move |req: Request| {
            // A body that sends nothing for `body_idle` fails its reader.
            req.map(|body| axum::body::Body::new(TimeoutBody::new(body_idle, body)))
        }))
        .layer(
            TraceLayer::new_for_http()
                .make_span_with(|req: &Request| {
                    tracing::info_span!("http", method = %req.method(), path = %req.uri().path())
                })
                .on_request(())
                .on_response(
                    |res: &Response, latency: Duration, _span: &tracing::Span| {
                        tracing::info!(
                            status = res.status().as_u16(),
                            latency_ms = latency.as_secs_f64() * 1000.0,
                            "request"
                        );
                    },
                )
                .on_failure(()),
        )
        .with_state(state);
    (router, routes)
}

/// The router serving `farm`.
pub fn router(farm: Farm, config: &ApiConfig) -> Router {
    let directory = config
        .users
        .clone()
        .unwrap_or_else(|| Arc::new(Directory::from_token(config.token.clone())));
    let state = AppState {
        access: Arc::new(access::Access::new(
            directory,
            config.submits_per_minute,
            config.auth_failures_per_minute,
        )),
        max_upload_bytes: config.max_upload_bytes,
        upload_limits: upload::UploadLimits::from_config(config),
        allowed_origins: config.allowed_origins.clone().into(),
        previews: Arc::new(preview::PreviewCache::default()),
        journal: farm_events::Journal::start(&farm),
        disk_usage: Arc::new(farm_summary::DiskCache::default()),
        webhooks: Arc::new(config.webhooks.clone()),
        farm,
    };
    webhooks::start(&state.farm, &config.webhooks);
    build(Some(state)).0
}

/// Every route of [`router`], in registration order.
pub fn route_table() -> Vec<RouteInfo> {
    build(None).1
}

/// Starts the farm and serves HTTP on `listener` until `shutdown` resolves
/// (or the farm is shut down), then stops gracefully: new claims stop, SSE
/// streams end, in-flight requests and buckets finish within the grace
/// period, the database is closed.
pub async fn serve(
    listener: tokio::net::TcpListener,
    farm_config: FarmConfig,
    api_config: ApiConfig,
    shutdown: impl Future<Output = ()> + Send + 'static,
) -> Result<(), FarmError> {
    let grace = farm_config.shutdown_grace;
    let farm = Farm::start(farm_config).await?;
    if farm.threads() == 0 && farm.storage() == crate::farm::Storage::Files {
        tracing::warn!("--threads 0 with SQLite: nothing will render (workers need PostgreSQL)");
    }
    tracing::info!(
        listen = %listener.local_addr()?,
        threads = farm.threads(),
        id = %farm.worker_id(),
        auth = api_config.token.is_some() || api_config.users.is_some(),
        "sunfarm serve ready"
    );
    let stop = farm.shutdown_token();
    if let Some(directory) = &api_config.users {
        let store = farm.store().clone();
        crate::users::watch(directory.clone(), stop.clone(), move |trigger, result| {
            let entry = crate::store::AuditEntry {
                id: uuid::Uuid::now_v7().to_string(),
                at: crate::store::now_ms(),
                actor: None,
                role: None,
                action: "users.reload".into(),
                method: "SIGNAL".into(),
                path: trigger.as_str().into(),
                job_id: None,
                status: if result.is_ok() { 200 } else { 500 },
                client: None,
                detail: Some(match result {
                    Ok(set) => format!("{} users", set.len()),
                    Err(e) => e.to_string(),
                }),
            };
            let store = store.clone();
            tokio::spawn(async move { audit::record(&store, &entry).await });
        });
    }
    let app = router(farm.clone(), &api_config);
    server::ensure_fd_headroom(api_config.max_connections);
    let limits = server::ConnLimits {
        header_timeout: api_config.header_timeout,
        max_connections: api_config.max_connections,
    };
    let server = tokio::spawn(server::run(listener, app, limits, stop.clone()));
    tokio::select! {
        _ = shutdown => {}
        _ = stop.cancelled() => {}
    }
    tracing::info!("shutting down");
    let http = async {
        match tokio::time::timeout(grace + Duration::from_secs(2), server).await {
            Ok(Err(e)) => tracing::error!(error = %e, "http server task failed"),
            Err(_) => tracing::warn!("open HTTP connections did not close in time"),
            _ => {}
        }
    };
    tokio::join!(farm.shutdown(), http);
    farm.close().await;
    Ok(())
}
