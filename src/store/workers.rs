//! The workers registry: every render process's row (registered at start,
//! see [`Store::register_worker`]), its heartbeat report, drain flag and
//! tags, and what the farm summary reads from it. In the database, so every
//! API replica lists the same workers.
use super::{Store, StoreResult};
use sqlx::any::AnyRow;
use sqlx::Row;

/// How a worker is doing, derived from its row and its leases.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum WorkerStatus {
    /// Heartbeating, holding no lease.
    Idle,
    /// Holding at least one bucket lease.
    Rendering,
    /// Told to take no more buckets (it may still finish some).
    Draining,
    /// Stopped, or no heartbeat for its lease time.
    Offline,
}

impl WorkerStatus {
    pub const ALL: [WorkerStatus; 4] = [
        WorkerStatus::Idle,
        WorkerStatus::Rendering,
        WorkerStatus::Draining,
        WorkerStatus::Offline,
    ];

    pub fn as_str(self) -> &'static str {
        match self {
            WorkerStatus::Idle => "idle",
            WorkerStatus::Rendering => "rendering",
            WorkerStatus::Draining => "draining",
            WorkerStatus::Offline => "offline",
        }
    }
}

/// A bucket a worker holds the lease of.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct LeasedBucket {
    pub job_id: String,
    pub frame: Option<i64>,
    pub idx: i64,
}

/// A worker as stored, with the buckets it holds.
#[derive(Clone, Debug, PartialEq)]
pub struct WorkerRecord {
    pub id: String,
    pub name: String,
    pub kind: String,
    pub threads: i64,
    /// Tags in the stored form (`,a,b,`; '' for none).
    pub tags: String,
    pub lease_ms: i64,
    pub started_at: i64,
    pub last_seen: i64,
    pub stopped_at: Option<i64>,
    pub buckets_rendered: i64,
    /// Buckets and rays of the minute before its last heartbeat.
    pub minute_buckets: i64,
    pub minute_rays: i64,
    pub draining: bool,
    pub current: Vec<LeasedBucket>,
}

impl WorkerRecord {
    /// Offline when stopped or silent for longer than its lease.
    pub fn is_offline(&self, now: i64) -> bool {
        self.stopped_at.is_some() || now - self.last_seen > self.lease_ms
    }

    pub fn status(&self, now: i64) -> WorkerStatus {
        if self.is_offline(now) {
            WorkerStatus::Offline
        } else if self.draining {
            WorkerStatus::Draining
        } else if self.current.is_empty() {
            WorkerStatus::Idle
        } else {
            WorkerStatus::Rendering
        }
    }

    /// Seconds the last-minute counts cover: a minute, or less for a worker
    /// started within it.
    pub fn minute_span_seconds(&self) -> f64 {
        ((self.last_seen - self.started_at).clamp(1_000, 60_000)) as f64 / 1000.0
    }
}

/// What a worker's heartbeat reports.
#[derive(Clone, Copy, Debug, Default)]
pub struct WorkerReport {
    pub buckets_rendered: i64,
    pub minute_buckets: i64,
    pub minute_rays: i64,
}

/// Most leased buckets read for the list (a bound for huge farms).
const MAX_LISTED_LEASES: i64 = 20_000;

const WORKER_COLUMNS: &str = "id, name, kind, threads, tags, lease_ms, started_at, last_seen, \
     stopped_at, buckets_rendered, minute_buckets, minute_rays, draining";

fn worker_from_row(row: &AnyRow) -> StoreResult<WorkerRecord> {
    Ok(WorkerRecord {
        id: row.try_get("id")?,
        name: row.try_get("name")?,
        kind: row.try_get("kind")?,
        threads: row.try_get("threads")?,
        tags: row.try_get("tags")?,
        lease_ms: row.try_get("lease_ms")?,
        started_at: row.try_get("started_at")?,
        last_seen: row.try_get("last_seen")?,
        stopped_at: row.try_get("stopped_at")?,
        buckets_rendered: row.try_get("buckets_rendered")?,
        minute_buckets: row.try_get("minute_buckets")?,
        minute_rays: row.try_get("minute_rays")?,
        draining: row.try_get::<i64, _>("draining")? != 0,
        current: Vec::new(),
    })
}

/// Why a worker could not be forgotten.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ForgetOutcome {
    Forgotten,
    NotFound,
    /// It is not offline.
    Live,
}

impl Store {
    /// After [`Store::register_worker`]: the start-up details of this run
    /// (tags, lease) with the counters and the drain flag reset.
    pub async fn worker_started(&self, id: &str, tags: &str, lease_ms: i64) -> StoreResult<()> {
        sqlx::query(
            "UPDATE workers SET tags = $2, lease_ms = $3, draining = 0, buckets_rendered = 0,
                 minute_buckets = 0, minute_rays = 0
             WHERE id = $1",
        )
        .bind(id)
        .bind(tags)
        .bind(lease_ms)
        .execute(self.pool())
        .await?;
        Ok(())
    }

    /// The heartbeat with counters. Returns the worker's drain flag, `None`
    /// when its row is gone (forgotten while it was silent: register again).
    pub async fn worker_report(
        &self,
        id: &str,
        now: i64,
        report: WorkerReport,
    ) -> StoreResult<Option<bool>> {
        let row = sqlx::query(
            "UPDATE workers SET last_seen = $2, buckets_rendered = $3, minute_buckets = $4,
                 minute_rays = $5
             WHERE id = $1 RETURNING draining",
        )
        .bind(id)
        .bind(now)
        .bind(report.buckets_rendered)
        .bind(report.minute_buckets)
        .bind(report.minute_rays)
        .fetch_optional(self.lease_pool())
        .await?;
        match row {
            None => Ok(None),
            Some(r) => Ok(Some(r.try_get::<i64, _>("draining")? != 0)),
        }
    }

    /// Every render process (API-only servers, with no threads, are not
    /// workers), by name, with the buckets each holds.
    pub async fn list_workers(&self) -> StoreResult<Vec<WorkerRecord>> {
        let rows = sqlx::query(&format!(
            "SELECT {WORKER_COLUMNS} FROM workers WHERE threads > 0 ORDER BY name, id"
        ))
        .fetch_all(self.pool())
        .await?;
        let mut workers: Vec<WorkerRecord> =
            rows.iter().map(worker_from_row).collect::<Result<_, _>>()?;
        let leases = sqlx::query(
            "SELECT owner, job_id, idx, frame FROM buckets WHERE state = 'leased'
             ORDER BY owner, job_id, idx LIMIT $1",
        )
        .bind(MAX_LISTED_LEASES)
        .fetch_all(self.pool())
        .await?;
        for row in &leases {
            let owner: Option<String> = row.try_get("owner")?;
            let Some(w) = workers
                .iter_mut()
                .find(|w| Some(w.id.as_str()) == owner.as_deref())
            else {
                continue;
            };
            w.current.push(LeasedBucket {
                job_id: row.try_get("job_id")?,
                idx: row.try_get("idx")?,
                frame: row.try_get("frame")?,
            });
        }
        Ok(workers)
    }

    /// One worker (render processes only).
    pub async fn worker(&self, id: &str) -> StoreResult<Option<WorkerRecord>> {
        Ok(self.list_workers().await?.into_iter().find(|w| w.id == id))
    }

    /// Sets or clears a worker's drain flag. False: no such worker.
    pub async fn set_draining(&self, id: &str, draining: bool) -> StoreResult<bool> {
        Ok(
            sqlx::query("UPDATE workers SET draining = $2 WHERE id = $1 AND threads > 0")
                .bind(id)
                .bind(i64::from(draining))
                .execute(self.pool())
                .await?
                .rows_affected()
                > 0,
        )
    }

    /// Removes an offline worker's row (one condition in the statement, so
    /// a worker that came back meanwhile stays).
    pub async fn forget_worker(&self, id: &str, now: i64) -> StoreResult<ForgetOutcome> {
        let gone = sqlx::query(
            "DELETE FROM workers WHERE id = $1 AND threads > 0
                 AND (stopped_at IS NOT NULL OR last_seen < $2 - lease_ms)",
        )
        .bind(id)
        .bind(now)
        .execute(self.pool())
        .await?
        .rows_affected()
            > 0;
        if gone {
            return Ok(ForgetOutcome::Forgotten);
        }
        let exists = sqlx::query("SELECT 1 AS one FROM workers WHERE id = $1 AND threads > 0")
            .bind(id)
            .fetch_optional(self.pool())
            .await?
            .is_some();
        Ok(if exists {
            ForgetOutcome::Live
        } else {
            ForgetOutcome::NotFound
        })
    }

    /// Bytes of job files kept in the database (scenes, tiles, images);
    /// 0 with file storage, whose files are on disk.
    pub async fn job_bytes_in_database(&self) -> StoreResult<i64> {
        let row = sqlx::query(
            "SELECT CAST(COALESCE((SELECT SUM(LENGTH(data)) FROM job_files), 0)
                      + COALESCE((SELECT SUM(LENGTH(data)) FROM tiles), 0) AS BIGINT) AS n",
        )
        .fetch_one(self.pool())
        .await?;
        Ok(row.try_get("n")?)
    }
}
