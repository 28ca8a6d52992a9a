//! Job rows: create, read, list, change priority, cancel, delete, finish.
use super::frames::ALL_FRAMES_DONE;
use super::{JobStatus, Store, StoreError, StoreResult};
use sqlx::any::AnyRow;
use sqlx::Row;

/// A job as stored.
#[derive(Clone, Debug, PartialEq)]
pub struct JobRecord {
    pub id: String,
    pub name: String,
    pub status: JobStatus,
    pub priority: i64,
    pub scene_file: String,
    pub width: i64,
    pub height: i64,
    pub buckets_total: i64,
    pub buckets_done: i64,
    /// JSON array of parser warnings.
    pub warnings: serde_json::Value,
    pub error: Option<String>,
    pub rays: i64,
    pub render_ms: i64,
    pub created_at: i64,
    pub started_at: Option<i64>,
    pub finished_at: Option<i64>,
    /// A sequence job's frames; `None` for a one-image job.
    pub frames: Option<super::FramesSummary>,
    /// 1, plus one per requeue.
    pub attempts: i64,
    /// Tags a worker needs to render it (stored form `,a,b,`; '' for none).
    pub requires: String,
    /// Where its final status is POSTed (a webhook).
    pub notify_url: Option<String>,
    /// The user who submitted it; `None` on an open server.
    pub owner: Option<String>,
}

/// One bucket rectangle of a new job, in the scene's bucket order.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct NewBucket {
    pub x: i64,
    pub y: i64,
    pub w: i64,
    pub h: i64,
}

#[derive(Clone, Debug)]
pub struct NewJob {
    pub id: String,
    pub name: String,
    pub priority: i64,
    pub scene_file: String,
    pub width: i64,
    pub height: i64,
    pub warnings: serde_json::Value,
    pub created_at: i64,
    pub buckets: Vec<NewBucket>,
    /// Files stored with the job in `job_files` (database storage): path
    /// there (`scene/…`) and the local file to read. Empty with file storage.
    pub files: Vec<(String, std::path::PathBuf)>,
    /// The files of its scene folder as content-addressed blobs.
    pub blobs: Vec<super::JobBlob>,
    /// A sequence: its frames, whose buckets `buckets` holds frame after frame.
    pub sequence: Option<super::NewSequence>,
    /// Tags a worker needs to claim its buckets (stored form, see
    /// [`crate::farm::tags`]).
    pub requires: String,
    /// The webhook for its final status (checked by the API).
    pub notify_url: Option<String>,
}

/// `GET /v1/jobs` query: newest first, optionally one status, keyset-paginated
/// on the (time-ordered) id.
#[derive(Clone, Debug, Default)]
pub struct ListFilter {
    pub status: Option<JobStatus>,
    /// Only jobs whose id sorts before this one (the previous page's last id).
    pub before: Option<String>,
    pub limit: i64,
    /// Only the jobs of this user.
    pub owner: Option<String>,
}

/// The columns of [`JobRecord`], for `SELECT … FROM jobs`. Progress is the sum
/// of the job's per-owner counters (see the scale-out migration).
pub(super) const JOB_COLUMNS: &str = "id, name, status, priority, scene_file, width, height, \
     buckets_total, warnings, error, created_at, started_at, finished_at, \
     frame_pattern, frame_spec, attempts, requires, notify_url, submitted_by, \
     (SELECT CAST(COUNT(*) AS BIGINT) FROM job_frames f WHERE f.job_id = jobs.id) \
        AS frames_count, \
     (SELECT CAST(COUNT(*) AS BIGINT) FROM job_frames f WHERE f.job_id = jobs.id \
        AND f.status = 'done') AS frames_done, \
     (SELECT CAST(COALESCE(SUM(p.buckets_done), 0) AS BIGINT) FROM job_progress p \
        WHERE p.job_id = jobs.id) AS buckets_done, \
     (SELECT CAST(COALESCE(SUM(p.rays), 0) AS BIGINT) FROM job_progress p \
        WHERE p.job_id = jobs.id) AS rays, \
     (SELECT CAST(COALESCE(SUM(p.render_ms), 0) AS BIGINT) FROM job_progress p \
        WHERE p.job_id = jobs.id) AS render_ms";

/// SQL condition: every bucket of the job in `jobs` is done.
pub(super) const ALL_BUCKETS_DONE: &str = "NOT EXISTS (SELECT 1 FROM buckets d \
     WHERE d.job_id = jobs.id AND d.state <> 'done')";

fn job_from_row(row: &AnyRow) -> StoreResult<JobRecord> {
    let status: String = row.try_get("status")?;
    let warnings: String = row.try_get("warnings")?;
    Ok(JobRecord {
        id: row.try_get("id")?,
        name: row.try_get("name")?,
        status: status.parse().map_err(StoreError::Corrupt)?,
        priority: row.try_get("priority")?,
        scene_file: row.try_get("scene_file")?,
        width: row.try_get("width")?,
        height: row.try_get("height")?,
        buckets_total: row.try_get("buckets_total")?,
        buckets_done: row.try_get("buckets_done")?,
        warnings: serde_json::from_str(&warnings)
            .map_err(|e| StoreError::Corrupt(format!("warnings: {e}")))?,
        error: row.try_get("error")?,
        rays: row.try_get("rays")?,
        render_ms: row.try_get("render_ms")?,
        created_at: row.try_get("created_at")?,
        started_at: row.try_get("started_at")?,
        finished_at: row.try_get("finished_at")?,
        frames: match (
            row.try_get::<Option<String>, _>("frame_pattern")?,
            row.try_get::<Option<String>, _>("frame_spec")?,
        ) {
            (Some(pattern), Some(spec)) => Some(super::FramesSummary {
                pattern,
                spec,
                count: row.try_get("frames_count")?,
                done: row.try_get("frames_done")?,
            }),
            _ => None,
        },
        attempts: row.try_get("attempts")?,
        requires: row.try_get("requires")?,
        notify_url: row.try_get("notify_url")?,
        owner: row.try_get("submitted_by")?,
    })
}

/// Rows per multi-row INSERT: well under SQLite's bound-parameter limit.
const BUCKET_INSERT_CHUNK: usize = 200;

impl Store {
    /// Inserts a queued job and all its buckets in one transaction.
    pub async fn insert_job(&self, job: &NewJob) -> StoreResult<JobRecord> {
        let owner = super::JobOwner::default();
        self.insert_job_as(job, &owner)
            .await?
            .ok_or_else(|| StoreError::Corrupt("a job without owner has no quota".into()))
    }

    /// [`Store::insert_job`] for `owner`; `Ok(None)` (and nothing written)
    /// when the owner already has `max_active_jobs` active jobs.
    pub async fn insert_job_as(
        &self,
        job: &NewJob,
        owner: &super::JobOwner,
    ) -> StoreResult<Option<JobRecord>> {
        let mut tx = self.begin_write(self.pool()).await?;
        if let (Some(name), Some(max)) = (&owner.name, owner.max_active_jobs) {
            if !Store::active_slot_free(&mut tx, name, max).await? {
                return Ok(None);
            }
        }
        let warnings = job.warnings.to_string();
        sqlx::query(
            "INSERT INTO jobs (id, name, status, priority, scene_file, width, height,
                 buckets_total, warnings, created_at, frame_pattern, frame_spec, requires,
                 notify_url, submitted_by)
             VALUES ($1, $2, 'queued', $3, $4, $5, $6, $7, $8, $9, $10, $11, $12, $13, $14)",
        )
        .bind(&job.id)
        .bind(&job.name)
        .bind(job.priority)
        .bind(&job.scene_file)
        .bind(job.width)
        .bind(job.height)
        .bind(job.buckets.len() as i64)
        .bind(&warnings)
        .bind(job.created_at)
        .bind(job.sequence.as_ref().map(|q| q.pattern.clone()))
        .bind(job.sequence.as_ref().map(|q| q.spec.clone()))
        .bind(&job.requires)
        .bind(&job.notify_url)
        .bind(owner.name.as_deref())
        .execute(&mut *tx)
        .await?;
        let frames = job
            .sequence
            .as_ref()
            .map(|q| super::frames::bucket_frames(&q.frames));
        if let Some(q) = &job.sequence {
            if frames.as_ref().map(Vec::len) != Some(job.buckets.len()) {
                return Err(StoreError::Corrupt(
                    "a sequence's frames do not add up to its buckets".into(),
                ));
            }
            super::frames::insert_frames(&mut tx, &job.id, &q.frames).await?;
        }
        for (chunk_no, chunk) in job.buckets.chunks(BUCKET_INSERT_CHUNK).enumerate() {
            let sql = format!(
                "INSERT INTO buckets (job_id, idx, x, y, w, h, frame, state) VALUES {}",
                super::values_list(chunk.len(), 7, ", 'queued'")
            );
            let mut query = sqlx::query(&sql);
            for (i, b) in chunk.iter().enumerate() {
                let idx = (chunk_no * BUCKET_INSERT_CHUNK + i) as i64;
                query = query
                    .bind(&job.id)
                    .bind(idx)
                    .bind(b.x)
                    .bind(b.y)
                    .bind(b.w)
                    .bind(b.h)
                    .bind(frames.as_ref().map(|f| f[idx as usize]));
            }
            query.execute(&mut *tx).await?;
        }
        for (path, source) in &job.files {
            super::blobs::put_file(&mut tx, &job.id, path, source).await?;
        }
        super::content::add_job_blobs(&mut tx, &job.id, &job.blobs, job.created_at).await?;
        tx.commit().await?;
        self.job(&job.id)
            .await?
            .ok_or_else(|| StoreError::Corrupt("inserted job vanished".into()))
            .map(Some)
    }

    pub async fn job(&self, id: &str) -> StoreResult<Option<JobRecord>> {
        let sql = format!("SELECT {JOB_COLUMNS} FROM jobs WHERE id = $1");
        let row = sqlx::query(&sql)
            .bind(id)
            .fetch_optional(self.pool())
            .await?;
        row.as_ref().map(job_from_row).transpose()
    }

    /// One page of jobs, newest first. Returns up to `filter.limit` rows.
    pub async fn list_jobs(&self, filter: &ListFilter) -> StoreResult<Vec<JobRecord>> {
        let mut sql = format!("SELECT {JOB_COLUMNS} FROM jobs WHERE 1 = 1");
        let mut n = 0;
        if filter.status.is_some() {
            n += 1;
            sql.push_str(&format!(" AND status = ${n}"));
        }
        if filter.before.is_some() {
            n += 1;
            sql.push_str(&format!(" AND id < ${n}"));
        }
        if filter.owner.is_some() {
            n += 1;
            sql.push_str(&format!(" AND submitted_by = ${n}"));
        }
        sql.push_str(&format!(" ORDER BY id DESC LIMIT ${}", n + 1));
        let mut query = sqlx::query(&sql);
        if let Some(status) = filter.status {
            query = query.bind(status.as_str());
        }
        if let Some(before) = &filter.before {
            query = query.bind(before.as_str());
        }
        if let Some(owner) = &filter.owner {
            query = query.bind(owner.as_str());
        }
        let rows = query.bind(filter.limit).fetch_all(self.pool()).await?;
        rows.iter().map(job_from_row).collect()
    }

    /// Sets the priority of a queued, rendering or paused job. `Ok(None)`: no such job;
    /// a finished job is returned unchanged (the caller reports the conflict).
    pub async fn set_priority(&self, id: &str, priority: i64) -> StoreResult<Option<JobRecord>> {
        sqlx::query(
            "UPDATE jobs SET priority = $2 WHERE id = $1
                 AND status IN ('queued', 'rendering', 'paused')",
        )
        .bind(id)
        .bind(priority)
        .execute(self.pool())
        .await?;
        self.job(id).await
    }

    /// Moves a queued/rendering/paused job to `canceled`. Returns the job after the
    /// call and whether this call changed it.
    pub async fn cancel_job(&self, id: &str, now: i64) -> StoreResult<Option<(JobRecord, bool)>> {
        let changed = sqlx::query(
            "UPDATE jobs SET status = 'canceled', finished_at = $2
             WHERE id = $1 AND status IN ('queued', 'rendering', 'paused')",
        )
        .bind(id)
        .bind(now)
        .execute(self.pool())
        .await?
        .rows_affected()
            > 0;
        Ok(self.job(id).await?.map(|job| (job, changed)))
    }

    /// Removes a job and (by cascade) its buckets. Returns whether it existed.
    pub async fn delete_job(&self, id: &str) -> StoreResult<bool> {
        Ok(self.delete_job_and_blobs(id).await?.0)
    }

    /// [`Store::delete_job`], also removing the blobs only this job used:
    /// returns whether the job existed and the removed blobs' names.
    pub async fn delete_job_and_blobs(&self, id: &str) -> StoreResult<(bool, Vec<String>)> {
        let mut tx = self.begin_write(self.pool()).await?;
        let removed = super::content::drop_job_blobs(&mut tx, id).await?;
        // Explicit, so it does not depend on the backend enforcing the cascade.
        for table in [
            "tiles",
            "job_files",
            "job_progress",
            "job_frames",
            "buckets",
        ] {
            sqlx::query(&format!("DELETE FROM {table} WHERE job_id = $1"))
                .bind(id)
                .execute(&mut *tx)
                .await?;
        }
        let gone = sqlx::query("DELETE FROM jobs WHERE id = $1")
            .bind(id)
            .execute(&mut *tx)
            .await?
            .rows_affected()
            > 0;
        tx.commit().await?;
        Ok((gone, removed))
    }

    /// All job ids, for cleaning up job folders whose row is gone.
    pub async fn job_ids(&self) -> StoreResult<Vec<String>> {
        let rows = sqlx::query("SELECT id FROM jobs")
            .fetch_all(self.pool())
            .await?;
        rows.iter()
            .map(|r| r.try_get::<String, _>("id").map_err(Into::into))
            .collect()
    }

    /// Appends the warnings in `more` that the job does not carry yet (each
    /// render process that builds the scene reports the same ones). False
    /// when the job is gone.
    pub async fn add_warnings(&self, id: &str, more: &[serde_json::Value]) -> StoreResult<bool> {
        let mut tx = self.begin_write(self.pool()).await?;
        let row = sqlx::query("SELECT warnings FROM jobs WHERE id = $1")
            .bind(id)
            .fetch_optional(&mut *tx)
            .await?;
        let Some(row) = row else {
            return Ok(false);
        };
        let text: String = row.try_get("warnings")?;
        let mut list: Vec<serde_json::Value> = serde_json::from_str(&text)
            .map_err(|e| StoreError::Corrupt(format!("warnings: {e}")))?;
        let before = list.len();
        for w in more {
            if !list.contains(w) {
                list.push(w.clone());
            }
        }
        if list.len() > before {
            let text = serde_json::Value::Array(list).to_string();
            sqlx::query("UPDATE jobs SET warnings = $2 WHERE id = $1")
                .bind(id)
                .bind(text)
                .execute(&mut *tx)
                .await?;
        }
        tx.commit().await?;
        Ok(true)
    }

    /// First claim of a queued job: `queued` → `rendering`. True if it changed.
    pub async fn mark_rendering(&self, id: &str, now: i64) -> StoreResult<bool> {
        Ok(sqlx::query(
            "UPDATE jobs SET status = 'rendering', started_at = COALESCE(started_at, $2)
             WHERE id = $1 AND status = 'queued'",
        )
        .bind(id)
        .bind(now)
        .execute(self.lease_pool())
        .await?
        .rows_affected()
            > 0)
    }

    /// Fails an unfinished job with `message`. True if it changed.
    pub async fn fail_job(&self, id: &str, message: &str, now: i64) -> StoreResult<bool> {
        Ok(sqlx::query(
            "UPDATE jobs SET status = 'failed', error = $2, finished_at = $3, assembler = NULL
             WHERE id = $1 AND status IN ('queued', 'rendering')",
        )
        .bind(id)
        .bind(message)
        .bind(now)
        .execute(self.pool())
        .await?
        .rows_affected()
            > 0)
    }

    /// Claims the right to assemble the final image of a job whose buckets are
    /// all done: exactly one process wins until `expires`.
    pub async fn claim_assembly(
        &self,
        id: &str,
        owner: &str,
        now: i64,
        expires: i64,
    ) -> StoreResult<bool> {
        Ok(sqlx::query(&format!(
            "UPDATE jobs SET assembler = $2, assemble_expires = $3
                 WHERE id = $1 AND status = 'rendering' AND {ALL_BUCKETS_DONE}
                   AND {ALL_FRAMES_DONE}
                   AND (assembler IS NULL OR assembler = $2 OR assemble_expires < $4)"
        ))
        .bind(id)
        .bind(owner)
        .bind(expires)
        .bind(now)
        .execute(self.pool())
        .await?
        .rows_affected()
            > 0)
    }

    /// Marks an assembled job completed (only by the process holding the claim).
    pub async fn complete_job(&self, id: &str, owner: &str, now: i64) -> StoreResult<bool> {
        Ok(sqlx::query(
            "UPDATE jobs SET status = 'completed', finished_at = $3, assembler = NULL,
                 assemble_expires = NULL
             WHERE id = $1 AND status = 'rendering' AND assembler = $2",
        )
        .bind(id)
        .bind(owner)
        .bind(now)
        .execute(self.pool())
        .await?
        .rows_affected()
            > 0)
    }

    /// Jobs whose buckets are all done but whose image nobody is assembling
    /// (e.g. the process crashed while assembling).
    pub async fn jobs_awaiting_assembly(&self, owner: &str, now: i64) -> StoreResult<Vec<String>> {
        let rows = sqlx::query(&format!(
            "SELECT id FROM jobs WHERE status = 'rendering' AND {ALL_BUCKETS_DONE}
                   AND {ALL_FRAMES_DONE}
                   AND (assembler IS NULL OR assembler = $1 OR assemble_expires < $2)
                 ORDER BY priority DESC, created_at, id"
        ))
        .bind(owner)
        .bind(now)
        .fetch_all(self.pool())
        .await?;
        rows.iter()
            .map(|r| r.try_get::<String, _>("id").map_err(Into::into))
            .collect()
    }

    /// Number of jobs in each status (every status present, zero if none).
    pub async fn count_jobs_by_status(&self) -> StoreResult<Vec<(JobStatus, i64)>> {
        let rows = sqlx::query("SELECT status, COUNT(*) AS n FROM jobs GROUP BY status")
            .fetch_all(self.pool())
            .await?;
        let mut counts: Vec<(JobStatus, i64)> = JobStatus::ALL.iter().map(|&s| (s, 0)).collect();
        for row in rows {
            let status: String = row.try_get("status")?;
            let n: i64 = row.try_get("n")?;
            let status: JobStatus = status.parse().map_err(StoreError::Corrupt)?;
            if let Some(slot) = counts.iter_mut().find(|(s, _)| *s == status) {
                slot.1 = n;
            }
        }
        Ok(counts)
    }
}
