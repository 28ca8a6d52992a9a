//! Job control rows: pause, resume, requeue, the bucket timeline, the
//! inputs of the ETA, and finding old finished jobs (retention, bulk delete).
use super::{JobRecord, JobStatus, Store, StoreError, StoreResult};
use sqlx::Row;

/// What `POST /v1/jobs/{id}/requeue` renders again.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Requeue {
    /// Only the buckets that are not done; finished ones are kept.
    Missing,
    /// Every bucket (`?all=true`).
    All,
}

/// One bucket of `GET /v1/jobs/{id}/buckets`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TimelineBucket {
    pub idx: i64,
    pub frame: Option<i64>,
    pub x: i64,
    pub y: i64,
    pub w: i64,
    pub h: i64,
    /// `queued`, `leased` or `done`, as stored.
    pub state: String,
    /// The lease owner that claimed it last (for a done bucket: the one
    /// that stored its tile).
    pub worker: Option<String>,
    pub started_at: Option<i64>,
    pub finished_at: Option<i64>,
    pub render_ms: i64,
    pub rays: i64,
    pub attempts: i64,
    pub renders: i64,
    pub failures: i64,
}

/// What the ETA of a rendering job is computed from (see `farm::eta`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct EtaInputs {
    /// Buckets not done yet.
    pub remaining: i64,
    /// Buckets done, and their summed render time (thread-milliseconds).
    pub done: i64,
    pub done_render_ms: i64,
    /// Buckets finished at or after the window start, their summed render
    /// time, and the earliest claim among them (when that work began).
    pub recent: i64,
    pub recent_render_ms: i64,
    pub recent_first_start: Option<i64>,
}

/// Most buckets one timeline request returns.
pub const TIMELINE_PAGE_MAX: i64 = 10_000;

impl Store {
    /// `queued`/`rendering` → `paused`. Returns the job after the call and
    /// whether this call changed it; `None`: no such job.
    pub async fn pause_job(&self, id: &str) -> StoreResult<Option<(JobRecord, bool)>> {
        let changed = sqlx::query(
            "UPDATE jobs SET status = 'paused'
             WHERE id = $1 AND status IN ('queued', 'rendering')",
        )
        .bind(id)
        .execute(self.pool())
        .await?
        .rows_affected()
            > 0;
        Ok(self.job(id).await?.map(|job| (job, changed)))
    }

    /// `paused` → `rendering` when a bucket of it is done (someone must
    /// assemble it even if none is left to claim), else `queued`.
    pub async fn resume_job(&self, id: &str, now: i64) -> StoreResult<Option<(JobRecord, bool)>> {
        let changed = sqlx::query(&format!(
            "UPDATE jobs SET {REOPENED_STATUS}
             WHERE id = $1 AND status = 'paused'"
        ))
        .bind(id)
        .bind(now)
        .execute(self.pool())
        .await?
        .rows_affected()
            > 0;
        Ok(self.job(id).await?.map(|job| (job, changed)))
    }

    /// A failed or canceled job renders again: the buckets `what` says go
    /// back to the queue with their failure counts reset, the job's error
    /// and finish time are cleared and its attempt count goes up. Render
    /// counts stay (they count renders, across attempts). In-flight leases
    /// of the old attempt are dropped, so their late results are discarded.
    pub async fn requeue_job(
        &self,
        id: &str,
        what: Requeue,
        now: i64,
    ) -> StoreResult<Option<(JobRecord, bool)>> {
        let mut tx = self.begin_write(self.pool()).await?;
        let row = sqlx::query("SELECT status FROM jobs WHERE id = $1")
            .bind(id)
            .fetch_optional(&mut *tx)
            .await?;
        let Some(row) = row else {
            return Ok(None);
        };
        let status: String = row.try_get("status")?;
        let status: JobStatus = status.parse().map_err(StoreError::Corrupt)?;
        if !matches!(status, JobStatus::Failed | JobStatus::Canceled) {
            tx.rollback().await?;
            return Ok(self.job(id).await?.map(|job| (job, false)));
        }
        let reopen = match what {
            Requeue::Missing => "state <> 'done'",
            Requeue::All => "1 = 1",
        };
        sqlx::query(&format!(
            "UPDATE buckets SET state = 'queued', owner = NULL, lease_expires = NULL,
                 failures = 0, last_error = NULL
             WHERE job_id = $1 AND {reopen}"
        ))
        .bind(id)
        .execute(&mut *tx)
        .await?;
        if what == Requeue::All {
            // Progress is the sum of the owners' counters: all of it is redone.
            sqlx::query("DELETE FROM job_progress WHERE job_id = $1")
                .bind(id)
                .execute(&mut *tx)
                .await?;
            sqlx::query(
                "UPDATE job_frames SET status = 'pending', assembler = NULL,
                     assemble_expires = NULL, finished_at = NULL WHERE job_id = $1",
            )
            .bind(id)
            .execute(&mut *tx)
            .await?;
        } else {
            sqlx::query(
                "UPDATE job_frames SET assembler = NULL, assemble_expires = NULL
                 WHERE job_id = $1 AND status <> 'done'",
            )
            .bind(id)
            .execute(&mut *tx)
            .await?;
        }
        sqlx::query(&format!(
            "UPDATE jobs SET {REOPENED_STATUS}, error = NULL, finished_at = NULL,
                 assembler = NULL, assemble_expires = NULL, attempts = attempts + 1
             WHERE id = $1"
        ))
        .bind(id)
        .bind(now)
        .execute(&mut *tx)
        .await?;
        tx.commit().await?;
        Ok(self.job(id).await?.map(|job| (job, true)))
    }

    /// The buckets of a job in bucket order, from index `after + 1`, at
    /// most `limit` (≤ [`TIMELINE_PAGE_MAX`]); only those of `frame` if set.
    pub async fn bucket_timeline(
        &self,
        job_id: &str,
        frame: Option<i64>,
        after: i64,
        limit: i64,
    ) -> StoreResult<Vec<TimelineBucket>> {
        let limit = limit.clamp(1, TIMELINE_PAGE_MAX);
        let frame_filter = if frame.is_some() {
            " AND frame = $4"
        } else {
            ""
        };
        let sql = format!(
            "SELECT idx, frame, x, y, w, h, state, worker, started_at, finished_at, render_ms,
                 rays, attempts, renders, failures
             FROM buckets WHERE job_id = $1 AND idx > $2{frame_filter}
             ORDER BY idx LIMIT $3"
        );
        let mut query = sqlx::query(&sql).bind(job_id).bind(after).bind(limit);
        if let Some(f) = frame {
            query = query.bind(f);
        }
        let rows = query.fetch_all(self.pool()).await?;
        rows.iter()
            .map(|row| {
                Ok(TimelineBucket {
                    idx: row.try_get("idx")?,
                    frame: row.try_get("frame")?,
                    x: row.try_get("x")?,
                    y: row.try_get("y")?,
                    w: row.try_get("w")?,
                    h: row.try_get("h")?,
                    state: row.try_get("state")?,
                    worker: row.try_get("worker")?,
                    started_at: row.try_get("started_at")?,
                    finished_at: row.try_get("finished_at")?,
                    render_ms: row.try_get("render_ms")?,
                    rays: row.try_get("rays")?,
                    attempts: row.try_get("attempts")?,
                    renders: row.try_get("renders")?,
                    failures: row.try_get("failures")?,
                })
            })
            .collect()
    }

    /// The counts the ETA of a job needs, with the throughput window
    /// starting at `window_start` (ms).
    pub async fn eta_inputs(&self, job_id: &str, window_start: i64) -> StoreResult<EtaInputs> {
        let row = sqlx::query(
            "SELECT
                 CAST(COALESCE(SUM(CASE WHEN state <> 'done' THEN 1 ELSE 0 END), 0) AS BIGINT)
                     AS remaining,
                 CAST(COALESCE(SUM(CASE WHEN state = 'done' THEN 1 ELSE 0 END), 0) AS BIGINT)
                     AS done,
                 CAST(COALESCE(SUM(CASE WHEN state = 'done' THEN render_ms ELSE 0 END), 0)
                     AS BIGINT) AS done_ms,
                 CAST(COALESCE(SUM(CASE WHEN state = 'done' AND finished_at >= $2
                     THEN 1 ELSE 0 END), 0) AS BIGINT) AS recent,
                 CAST(COALESCE(SUM(CASE WHEN state = 'done' AND finished_at >= $2
                     THEN render_ms ELSE 0 END), 0) AS BIGINT) AS recent_ms,
                 MIN(CASE WHEN state = 'done' AND finished_at >= $2 THEN started_at END)
                     AS first_start
             FROM buckets WHERE job_id = $1",
        )
        .bind(job_id)
        .bind(window_start)
        .fetch_one(self.pool())
        .await?;
        Ok(EtaInputs {
            remaining: row.try_get("remaining")?,
            done: row.try_get("done")?,
            done_render_ms: row.try_get("done_ms")?,
            recent: row.try_get("recent")?,
            recent_render_ms: row.try_get("recent_ms")?,
            recent_first_start: row.try_get("first_start")?,
        })
    }

    /// Ids of jobs in `status` that finished before `before` (ms), oldest
    /// first, at most `limit`.
    pub async fn jobs_finished_before(
        &self,
        status: JobStatus,
        before: i64,
        limit: i64,
    ) -> StoreResult<Vec<String>> {
        let rows = sqlx::query(
            "SELECT id FROM jobs WHERE status = $1 AND finished_at IS NOT NULL
                 AND finished_at < $2 ORDER BY finished_at, id LIMIT $3",
        )
        .bind(status.as_str())
        .bind(before)
        .bind(limit)
        .fetch_all(self.pool())
        .await?;
        rows.iter()
            .map(|r| r.try_get::<String, _>("id").map_err(Into::into))
            .collect()
    }
}

/// `SET` clause of a job that renders again (`$2`: now): `rendering` when a
/// bucket of it is done, so the job is assembled even when nothing is left
/// to claim; else `queued` (the first claim marks it rendering).
const REOPENED_STATUS: &str = "status = CASE WHEN EXISTS (SELECT 1 FROM buckets d
         WHERE d.job_id = jobs.id AND d.state = 'done') THEN 'rendering' ELSE 'queued' END,
     started_at = CASE WHEN EXISTS (SELECT 1 FROM buckets d
         WHERE d.job_id = jobs.id AND d.state = 'done') THEN COALESCE(started_at, $2)
         ELSE started_at END";
