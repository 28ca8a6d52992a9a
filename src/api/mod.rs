//! HTTP API of `sunfarm serve` (axum). Routes are registered through
//! [`RouteTable`], which records every (method, path) as it builds the
//! router, so [`route_table`] is the router's own list (checked against
//! `openapi.yaml` by a test).
//!
//! Files: `jobs` (submit, list, get, patch, delete, cancel), `images`
//! (EXR/PNG/preview), `events` (SSE), `health` (health, readiness, metrics,
//! OpenAPI), `model` (the JSON job object), `error` (the one error type).
use crate::farm::{Farm, FarmConfig, FarmError};
use axum::extract::{DefaultBodyLimit, Request, State};
use axum::http::header::AUTHORIZATION;
use axum::middleware::{self, Next};
use axum::response::Response;
use axum::routing::{self, MethodRouter};
use axum::Router;
use std::future::Future;
use std::sync::Arc;
use std::time::Duration;
use subtle::ConstantTimeEq;
use tower_http::trace::TraceLayer;

mod dashboard;
mod error;
mod events;
mod health;
mod images;
mod jobs;
mod model;

pub use error::AppError;
pub use model::JobView;

/// HTTP settings of `sunfarm serve`.
#[derive(Clone, Debug)]
pub struct ApiConfig {
    /// With a token, `/v1/*` and `/metrics` need `Authorization: Bearer <token>`.
    pub token: Option<String>,
    /// Largest request body accepted (uploads).
    pub max_upload_bytes: u64,
}

impl Default for ApiConfig {
    fn default() -> Self {
        ApiConfig {
            token: None,
            max_upload_bytes: 256 << 20,
        }
    }
}

#[derive(Clone)]
pub struct AppState {
    pub farm: Farm,
    token: Option<Arc<str>>,
    max_upload_bytes: u64,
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
    use routing::{delete, get, patch, post};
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
    .add("GET", "/v1/jobs/{id}/events", true, get(events::stream))
    .add("GET", "/v1/jobs/{id}/image.exr", true, get(images::exr))
    .add("GET", "/v1/jobs/{id}/image.png", true, get(images::png))
    .add(
        "GET",
        "/v1/jobs/{id}/preview.png",
        true,
        get(images::preview),
    )
    .add("GET", "/metrics", true, get(health::metrics))
    .add("GET", "/healthz", false, get(health::healthz))
    .add("GET", "/readyz", false, get(health::readyz))
    .add("GET", "/openapi.yaml", false, get(health::openapi));
    let table = dashboard::routes(table);
    let routes = table.routes;
    let Some(state) = state else {
        return (Router::new(), routes);
    };
    let protected = table
        .protected
        .route_layer(middleware::from_fn_with_state(state.clone(), require_token));
    let max_body = usize::try_from(state.max_upload_bytes).unwrap_or(usize::MAX);
    let router = protected
        .merge(table.public)
        .fallback(|req: Request| async move { AppError::NoRoute(req.uri().path().to_string()) })
        .method_not_allowed_fallback(|| async { AppError::MethodNotAllowed })
        .layer(DefaultBodyLimit::max(max_body))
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
    let state = AppState {
        farm,
        token: config.token.clone().map(Arc::from),
        max_upload_bytes: config.max_upload_bytes,
    };
    build(Some(state)).0
}

/// Every route of [`router`], in registration order.
pub fn route_table() -> Vec<RouteInfo> {
    build(None).1
}

async fn require_token(
    State(state): State<AppState>,
    req: Request,
    next: Next,
) -> Result<Response, AppError> {
    if let Some(token) = &state.token {
        let given = req
            .headers()
            .get(AUTHORIZATION)
            .and_then(|v| v.to_str().ok())
            .and_then(|v| v.strip_prefix("Bearer "))
            .map(str::trim);
        let ok = given.is_some_and(|g| bool::from(g.as_bytes().ct_eq(token.as_bytes())));
        if !ok {
            return Err(AppError::Unauthorized);
        }
    }
    Ok(next.run(req).await)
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
        auth = api_config.token.is_some(),
        "sunfarm serve ready"
    );
    let stop = farm.shutdown_token();
    let app = router(farm.clone(), &api_config);
    let server = tokio::spawn(
        axum::serve(listener, app)
            .with_graceful_shutdown(stop.clone().cancelled_owned())
            .into_future(),
    );
    tokio::select! {
        _ = shutdown => {}
        _ = stop.cancelled() => {}
    }
    tracing::info!("shutting down");
    let http = async {
        match tokio::time::timeout(grace + Duration::from_secs(2), server).await {
            Ok(Ok(Err(e))) => tracing::error!(error = %e, "http server error"),
            Err(_) => tracing::warn!("open HTTP connections did not close in time"),
            _ => {}
        }
    };
    tokio::join!(farm.shutdown(), http);
    farm.close().await;
    Ok(())
}

use std::future::IntoFuture;
