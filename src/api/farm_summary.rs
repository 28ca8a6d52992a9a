//! `GET /v1/farm`: the farm at a glance, for the dashboard header and for
//! people with curl: queue depth, jobs and workers by status, throughput of
//! the last minute (summed over the live workers' heartbeat counters) and
//! the disk the jobs use.
use super::{AppError, AppState};
use crate::farm::Storage;
use crate::store::{now_ms, WorkerStatus};
use axum::extract::State;
use axum::Json;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// How long a measured disk use is reused: walking a large `DATA/jobs`
/// costs far more than a request should.
const DISK_CACHE_FOR: Duration = Duration::from_secs(10);
/// Most directory entries one walk visits (a bound on its time); past it
/// the figure is a lower bound and says so.
const MAX_WALK_ENTRIES: u64 = 1_000_000;

#[derive(Default)]
pub struct DiskCache {
    last: Mutex<Option<(Instant, DiskUse)>>,
}

#[derive(Clone, Copy, Debug, Serialize)]
pub struct DiskUse {
    /// Bytes of job files: scenes, tiles and images (on disk with SQLite,
    /// in the database with PostgreSQL).
    pub jobs_bytes: i64,
    /// Bytes of the stored blobs (each uploaded file once, however many
    /// jobs share it). With file storage a job's files are hard links to
    /// its blobs, so `jobs_bytes` counts those bytes again per job.
    pub blobs_bytes: i64,
    /// False when the walk stopped at its entry bound (a lower bound).
    pub complete: bool,
}

#[derive(Serialize)]
pub struct FarmSummary {
    /// Buckets waiting to be rendered in queued or rendering jobs.
    queue_depth: i64,
    jobs: BTreeMap<&'static str, i64>,
    workers: BTreeMap<&'static str, i64>,
    /// Over the last minute, summed over live workers.
    buckets_per_second: f64,
    rays_per_second: f64,
    disk: DiskUse,
}

/// `GET /v1/farm`.
pub async fn summary(State(state): State<AppState>) -> Result<Json<FarmSummary>, AppError> {
    let store = state.farm.store();
    let now = now_ms();
    let jobs = store
        .count_jobs_by_status()
        .await?
        .into_iter()
        .map(|(s, n)| (s.as_str(), n))
        .collect();
    let mut workers: BTreeMap<&'static str, i64> =
        WorkerStatus::ALL.iter().map(|s| (s.as_str(), 0)).collect();
    let (mut buckets_per_second, mut rays_per_second) = (0.0, 0.0);
    for w in store.list_workers().await? {
        let status = w.status(now);
        *workers.entry(status.as_str()).or_default() += 1;
        if status != WorkerStatus::Offline {
            buckets_per_second += w.minute_buckets as f64 / w.minute_span_seconds();
            rays_per_second += w.minute_rays as f64 / w.minute_span_seconds();
        }
    }
    let disk = disk_use(&state).await?;
    Ok(Json(FarmSummary {
        queue_depth: store.queue_depth().await?,
        jobs,
        workers,
        buckets_per_second,
        rays_per_second,
        disk,
    }))
}

async fn disk_use(state: &AppState) -> Result<DiskUse, AppError> {
    if let Some((at, usage)) = *state.disk_usage.last.lock().unwrap() {
        if at.elapsed() < DISK_CACHE_FOR {
            return Ok(usage);
        }
    }
    let usage = match state.farm.storage() {
        Storage::Database => DiskUse {
            jobs_bytes: state.farm.store().job_bytes_in_database().await?,
            blobs_bytes: 0,
            complete: true,
        },
        Storage::Files => {
            let dir = state.farm.config().data_dir.join("jobs");
            tokio::task::spawn_blocking(move || walk(&dir))
                .await
                .map_err(|e| AppError::internal("measuring disk use", e))?
        }
    };
    let mut usage = usage;
    usage.blobs_bytes = state.farm.store().blob_bytes_total().await?;
    *state.disk_usage.last.lock().unwrap() = Some((Instant::now(), usage));
    Ok(usage)
}

/// Sums the sizes of the files under `root` (links are not followed).
fn walk(root: &Path) -> DiskUse {
    let mut bytes = 0u64;
    let mut entries = 0u64;
    let mut stack: Vec<PathBuf> = vec![root.to_path_buf()];
    while let Some(dir) = stack.pop() {
        let Ok(read) = std::fs::read_dir(&dir) else {
            continue;
        };
        for entry in read.flatten() {
            entries += 1;
            if entries > MAX_WALK_ENTRIES {
                return DiskUse {
                    jobs_bytes: i64::try_from(bytes).unwrap_or(i64::MAX),
                    blobs_bytes: 0,
                    complete: false,
                };
            }
            let Ok(kind) = entry.file_type() else {
                continue;
            };
            if kind.is_dir() {
                stack.push(entry.path());
            } else if kind.is_file() {
                bytes += entry.metadata().map_or(0, |m| m.len());
            }
        }
    }
    DiskUse {
        jobs_bytes: i64::try_from(bytes).unwrap_or(i64::MAX),
        blobs_bytes: 0,
        complete: true,
    }
}
