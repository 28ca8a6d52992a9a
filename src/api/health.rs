//! Probes, metrics and the API description.
use super::{AppError, AppState};
use crate::farm::metrics::Exposition;
use crate::farm::Farm;
use axum::extract::Request;
use axum::extract::State;
use axum::http::{header, HeaderMap};
use axum::response::IntoResponse;
use axum::routing::get;
use axum::Json;
use axum::Router;

/// The OpenAPI document, as committed at the repository root.
pub const OPENAPI_YAML: &str = include_str!("../../openapi.yaml");

/// `GET /healthz`: the process is up (liveness; no auth, no database).
pub async fn healthz() -> Json<serde_json::Value> {
    Json(serde_json::json!({ "status": "ok" }))
}

/// `GET /readyz`: the database answers, the data folder and database can be
/// written (the farm is not degraded by a full disk, an fd shortage or a
/// full or locked database) and the server is not shutting down. 503 with
/// the reason otherwise.
pub async fn readyz(State(state): State<AppState>) -> Result<Json<serde_json::Value>, AppError> {
    readiness(&state.farm).await
}

async fn readiness(farm: &Farm) -> Result<Json<serde_json::Value>, AppError> {
    if farm.is_shutting_down() {
        return Err(AppError::Unavailable("shutting down".into()));
    }
    if let Some(why) = farm.degraded() {
        return Err(AppError::Unavailable(format!("degraded: {why}")));
    }
    farm.store()
        .ping()
        .await
        .map_err(|e| AppError::Unavailable(format!("database unreachable: {e}")))?;
    Ok(Json(serde_json::json!({ "status": "ready" })))
}

/// The probes of a process without the API (`sunfarm worker
/// --health-listen`): `GET /healthz` and `GET /readyz`, as `serve` answers
/// them, and nothing else (no token: they tell nothing about jobs).
pub fn probe_router(farm: Farm) -> Router {
    Router::new()
        .route("/healthz", get(healthz))
        .route(
            "/readyz",
            get(|State(farm): State<Farm>| async move { readiness(&farm).await }),
        )
        .fallback(|req: Request| async move { AppError::NoRoute(req.uri().path().to_string()) })
        .with_state(farm)
}

/// `GET /metrics`: the classic Prometheus text format, or OpenMetrics when
/// the `Accept` header asks for it (see [`Exposition::negotiate`]).
pub async fn metrics(
    State(state): State<AppState>,
    headers: HeaderMap,
) -> Result<impl IntoResponse, AppError> {
    let accept = headers.get(header::ACCEPT).and_then(|v| v.to_str().ok());
    let format = Exposition::negotiate(accept);
    let text = state
        .farm
        .metrics()
        .render(state.farm.store(), format)
        .await?;
    Ok((
        [
            (header::CONTENT_TYPE, format.content_type()),
            (header::VARY, "Accept"),
        ],
        text,
    ))
}

/// `GET /openapi.yaml`.
pub async fn openapi() -> impl IntoResponse {
    (
        [(header::CONTENT_TYPE, "application/yaml; charset=utf-8")],
        OPENAPI_YAML,
    )
}
