//! The audit log: one structured log line (target `sunfarm::audit`) and one
//! database row per state-changing request, and `GET /v1/audit` (admins).
use super::model::rfc3339;
use super::{AppError, AppState};
use crate::store::{AuditEntry, AuditFilter, Store};
use axum::extract::rejection::QueryRejection;
use axum::extract::{Query, State};
use axum::Json;
use serde::{Deserialize, Serialize};

/// Logs `entry` and stores it. A failed write is logged, not returned: the
/// request it describes has already happened.
pub(crate) async fn record(store: &Store, entry: &AuditEntry) {
    tracing::info!(
        target: "sunfarm::audit",
        actor = entry.actor.as_deref().unwrap_or("-"),
        role = entry.role.as_deref().unwrap_or("-"),
        action = %entry.action,
        method = %entry.method,
        path = %entry.path,
        job = entry.job_id.as_deref().unwrap_or("-"),
        status = entry.status,
        client = entry.client.as_deref().unwrap_or("-"),
        detail = entry.detail.as_deref().unwrap_or(""),
        "audit"
    );
    if let Err(e) = store.insert_audit(entry).await {
        tracing::error!(error = %e, action = %entry.action, "storing an audit entry failed");
    }
}

#[derive(Debug, Deserialize)]
pub struct AuditQuery {
    actor: Option<String>,
    job: Option<String>,
    limit: Option<i64>,
    cursor: Option<String>,
}

#[derive(Serialize)]
pub struct AuditView {
    #[serde(flatten)]
    entry: AuditEntry,
    at: String,
}

#[derive(Serialize)]
pub struct AuditPage {
    entries: Vec<AuditView>,
    /// Pass as `cursor` for the next (older) page; null on the last page.
    next_cursor: Option<String>,
}

/// `GET /v1/audit?actor=&job=&limit=&cursor=`: newest first.
pub async fn list(
    State(state): State<AppState>,
    query: Result<Query<AuditQuery>, QueryRejection>,
) -> Result<Json<AuditPage>, AppError> {
    let Query(query) = query.map_err(|e| AppError::BadRequest(e.body_text()))?;
    let limit = query.limit.unwrap_or(100);
    if !(1..=1000).contains(&limit) {
        return Err(AppError::Invalid(format!(
            "limit {limit} is outside 1..=1000"
        )));
    }
    let cursor = query.cursor.filter(|c| !c.is_empty());
    if let Some(c) = &cursor {
        if uuid::Uuid::parse_str(c).is_err() {
            let shown: String = c.chars().take(64).collect();
            return Err(AppError::BadRequest(format!("invalid cursor {shown:?}")));
        }
    }
    let mut entries = state
        .farm
        .store()
        .list_audit(&AuditFilter {
            actor: query.actor.filter(|a| !a.is_empty()),
            job_id: query.job.filter(|j| !j.is_empty()),
            before: cursor,
            limit: limit + 1,
        })
        .await?;
    let more = entries.len() as i64 > limit;
    entries.truncate(limit as usize);
    let next_cursor = more.then(|| entries.last().map(|e| e.id.clone())).flatten();
    Ok(Json(AuditPage {
        entries: entries
            .into_iter()
            .map(|entry| AuditView {
                at: rfc3339(entry.at),
                entry,
            })
            .collect(),
        next_cursor,
    }))
}
