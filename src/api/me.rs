//! `GET /v1/me`: the caller's user, role, quotas and current usage; and the
//! usage figures the submit quotas are checked against.
use super::{AppError, AppState};
use crate::users::{Caller, Quotas, Role};
use axum::extract::State;
use axum::{Extension, Json};
use serde::Serialize;
use std::path::Path;

/// A user's usage against the quotas.
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct Usage {
    /// Jobs queued, rendering or paused (against `max_active_jobs`).
    pub active_jobs: i64,
    /// All of the user's jobs.
    pub jobs: i64,
    /// Disk used by the user's jobs, in MiB, rounded up (against
    /// `max_disk_mb`): their folders (scenes, tiles, images) and their rows
    /// in the database (database storage).
    pub disk_mb: u64,
}

#[derive(Serialize)]
pub struct Me {
    /// Null on an open server (no users, no token).
    user: Option<String>,
    role: Role,
    quotas: Quotas,
    /// Null on an open server.
    usage: Option<Usage>,
}

/// Most folder levels walked when adding up a job folder (uploads are
/// bounded far below this).
const MAX_DEPTH: usize = 32;

fn folder_bytes(dir: &Path, depth: usize) -> u64 {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return 0;
    };
    let mut total = 0u64;
    for entry in entries.flatten() {
        // Not following links: a link's target is not the user's disk.
        let Ok(meta) = entry.path().symlink_metadata() else {
            continue;
        };
        if meta.is_dir() && depth < MAX_DEPTH {
            total = total.saturating_add(folder_bytes(&entry.path(), depth + 1));
        } else if meta.is_file() {
            total = total.saturating_add(meta.len());
        }
    }
    total
}

/// The usage of `name`'s jobs: job folders, database rows that belong to a
/// job, and the blobs its scene files are (each job counts every blob it
/// uses, also one shared with other jobs).
pub(super) async fn usage_of(state: &AppState, name: &str) -> Result<Usage, AppError> {
    let store = state.farm.store();
    let counts = store.usage_of(name).await?;
    let ids = store.job_ids_of(name).await?;
    // With database storage a job's scene files are blobs in the database
    // (a blob two jobs share counts for both); with file storage they are
    // hard links in the job folders the walk below counts.
    let mut blob_bytes = 0u64;
    if state.farm.storage() == crate::farm::Storage::Database {
        for id in &ids {
            blob_bytes = blob_bytes.saturating_add(store.job_blob_bytes(id).await?.max(0) as u64);
        }
    }
    let dirs: Vec<_> = ids.iter().map(|id| state.farm.job_paths(id).dir).collect();
    let files = tokio::task::spawn_blocking(move || {
        dirs.iter()
            .fold(0u64, |sum, d| sum.saturating_add(folder_bytes(d, 0)))
    })
    .await
    .map_err(|e| AppError::internal("adding up job folders", e))?;
    let bytes = files
        .saturating_add(counts.database_bytes.max(0) as u64)
        .saturating_add(blob_bytes);
    Ok(Usage {
        active_jobs: counts.active_jobs,
        jobs: counts.jobs,
        disk_mb: bytes.div_ceil(1 << 20),
    })
}

pub async fn me(
    State(state): State<AppState>,
    Extension(caller): Extension<Caller>,
) -> Result<Json<Me>, AppError> {
    let usage = match caller.name() {
        Some(name) => Some(usage_of(&state, name).await?),
        None => None,
    };
    Ok(Json(Me {
        user: caller.name().map(str::to_string),
        role: caller.role,
        quotas: caller.quotas,
        usage,
    }))
}
