//! Probes, metrics and the API description.
use super::{AppError, AppState};
use axum::extract::State;
use axum::http::header;
use axum::response::IntoResponse;
use axum::Json;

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
    if state.farm.is_shutting_down() {
        return Err(AppError::Unavailable("shutting down".into()));
    }
    if let Some(why) = state.farm.degraded() {
        return Err(AppError::Unavailable(format!("degraded: {why}")));
    }
    state
        .farm
        .store()
        .ping()
        .await
        .map_err(|e| AppError::Unavailable(format!("database unreachable: {e}")))?;
    Ok(Json(serde_json::json!({ "status": "ready" })))
}

/// `GET /metrics`: Prometheus (OpenMetrics) text.
pub async fn metrics(State(state): State<AppState>) -> Result<impl IntoResponse, AppError> {
    let text = state.farm.metrics().render(state.farm.store()).await?;
    Ok((
        [(
            header::CONTENT_TYPE,
            "application/openmetrics-text; version=1.0.0; charset=utf-8",
        )],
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
