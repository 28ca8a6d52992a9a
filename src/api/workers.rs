//! `/v1/workers`: the render processes of the farm (the in-process pool of
//! each `serve` with threads, every `sunfarm worker`), from the registry in
//! the database, so every API replica lists the same ones. Drain, undrain,
//! forget an offline one. Also the tag warning on job objects.
use super::model::{rfc3339, JobView};
use super::{AppError, AppState};
use crate::farm::tags::Tags;
use crate::store::{now_ms, ForgetOutcome, JobRecord, WorkerRecord, WorkerStatus};
use axum::extract::{Path, State};
use axum::http::StatusCode;
use axum::Json;
use serde::Serialize;

/// A bucket a worker holds the lease of.
#[derive(Clone, Debug, Serialize)]
pub struct CurrentBucket {
    pub job_id: String,
    /// The bucket's frame (sequences only; null otherwise).
    pub frame: Option<i64>,
    pub bucket: i64,
}

/// The JSON worker object.
#[derive(Clone, Debug, Serialize)]
pub struct WorkerView {
    pub id: String,
    pub name: String,
    /// `serve` (a server's in-process pool) or `worker`.
    pub kind: String,
    pub threads: i64,
    pub tags: Vec<String>,
    pub status: WorkerStatus,
    pub draining: bool,
    pub started_at: String,
    pub last_seen: String,
    pub stopped_at: Option<String>,
    /// Buckets it holds the lease of (rendering, or leased ahead).
    pub current_buckets: Vec<CurrentBucket>,
    /// Buckets it stored since it started.
    pub buckets_rendered: i64,
    /// Over the minute before its last heartbeat (0 when offline).
    pub buckets_per_second: f64,
    pub rays_per_second: f64,
}

impl WorkerView {
    pub fn new(w: &WorkerRecord, now: i64) -> WorkerView {
        let status = w.status(now);
        let span = w.minute_span_seconds();
        let rate = |n: i64| {
            if status == WorkerStatus::Offline {
                0.0
            } else {
                n as f64 / span
            }
        };
        WorkerView {
            id: w.id.clone(),
            name: w.name.clone(),
            kind: w.kind.clone(),
            threads: w.threads,
            tags: Tags::from_stored(&w.tags).as_slice().to_vec(),
            status,
            draining: w.draining,
            started_at: rfc3339(w.started_at),
            last_seen: rfc3339(w.last_seen),
            stopped_at: w.stopped_at.map(rfc3339),
            current_buckets: w
                .current
                .iter()
                .map(|b| CurrentBucket {
                    job_id: b.job_id.clone(),
                    frame: b.frame,
                    bucket: b.idx,
                })
                .collect(),
            buckets_rendered: w.buckets_rendered,
            buckets_per_second: rate(w.minute_buckets),
            rays_per_second: rate(w.minute_rays),
        }
    }
}

#[derive(Serialize)]
pub struct WorkerList {
    workers: Vec<WorkerView>,
}

fn worker_not_found(id: &str) -> AppError {
    let shown: String = id.chars().take(128).collect();
    AppError::NotFound(format!("no worker {shown:?}"))
}

/// `GET /v1/workers`: every render process, by name.
pub async fn list(State(state): State<AppState>) -> Result<Json<WorkerList>, AppError> {
    let now = now_ms();
    let workers = state.farm.store().list_workers().await?;
    Ok(Json(WorkerList {
        workers: workers.iter().map(|w| WorkerView::new(w, now)).collect(),
    }))
}

async fn set_draining(
    state: &AppState,
    id: &str,
    draining: bool,
) -> Result<Json<WorkerView>, AppError> {
    let now = now_ms();
    let worker = state
        .farm
        .store()
        .worker(id)
        .await?
        .ok_or_else(|| worker_not_found(id))?;
    if worker.is_offline(now) {
        return Err(AppError::Conflict(format!(
            "worker {:?} is offline",
            worker.name
        )));
    }
    let worker = state
        .farm
        .set_worker_draining(id, draining)
        .await?
        .ok_or_else(|| worker_not_found(id))?;
    Ok(Json(WorkerView::new(&worker, now_ms())))
}

/// `POST /v1/workers/{id}/drain`: it finishes the buckets it holds and takes
/// no more; a `sunfarm worker` then exits, a server's pool stays idle.
pub async fn drain(
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> Result<Json<WorkerView>, AppError> {
    set_draining(&state, &id, true).await
}

/// `POST /v1/workers/{id}/undrain`: it takes buckets again.
pub async fn undrain(
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> Result<Json<WorkerView>, AppError> {
    set_draining(&state, &id, false).await
}

/// `DELETE /v1/workers/{id}`: forgets an offline worker (409 while live).
pub async fn forget(
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> Result<StatusCode, AppError> {
    match state.farm.store().forget_worker(&id, now_ms()).await? {
        ForgetOutcome::Forgotten => Ok(StatusCode::NO_CONTENT),
        ForgetOutcome::NotFound => Err(worker_not_found(&id)),
        ForgetOutcome::Live => Err(AppError::Conflict(
            "the worker is not offline; drain it and wait until it stops".into(),
        )),
    }
}

/// Adds a warning to each unfinished job of `jobs` (viewed as `views`, in
/// the same order) whose required tags no live, undrained worker has. Reads
/// the registry only when some job requires tags.
pub(super) async fn warn_unmatched_tags(
    state: &AppState,
    views: &mut [JobView],
    jobs: &[JobRecord],
) -> Result<(), AppError> {
    let waiting = |j: &JobRecord| !j.requires.is_empty() && !j.status.is_terminal();
    if !jobs.iter().any(waiting) {
        return Ok(());
    }
    let now = now_ms();
    let live: Vec<Tags> = state
        .farm
        .store()
        .list_workers()
        .await?
        .iter()
        .filter(|w| !w.is_offline(now) && !w.draining)
        .map(|w| Tags::from_stored(&w.tags))
        .collect();
    for (view, job) in views.iter_mut().zip(jobs) {
        if !waiting(job) {
            continue;
        }
        let required = Tags::from_stored(&job.requires);
        if live.iter().any(|t| t.covers(&required)) {
            continue;
        }
        let message = format!(
            "waiting for a worker with tags {}",
            required.as_slice().join(", ")
        );
        if let serde_json::Value::Array(list) = &mut view.warnings {
            list.push(serde_json::json!({ "file": job.scene_file, "message": message }));
        }
    }
    Ok(())
}
