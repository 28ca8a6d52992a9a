//! Bucket leases: claim, renew, complete, fail, release, reclaim.
use super::{Backend, JobStatus, Store, StoreError, StoreResult};
use sqlx::Row;

/// Adds one stored bucket to its owner's progress row (followed by `VALUES`
/// or a `SELECT`, then [`PROGRESS_CONFLICT`]).
const PROGRESS_UPSERT: &str =
    "INSERT INTO job_progress (job_id, owner, buckets_done, rays, render_ms)";
const PROGRESS_CONFLICT: &str = "ON CONFLICT (job_id, owner) DO UPDATE SET
     buckets_done = job_progress.buckets_done + 1,
     rays = job_progress.rays + excluded.rays,
     render_ms = job_progress.render_ms + excluded.render_ms";

/// A bucket leased to a worker.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct BucketClaim {
    pub job_id: String,
    pub idx: i64,
    pub x: i64,
    pub y: i64,
    pub w: i64,
    pub h: i64,
    /// Times this bucket has been claimed, this claim included.
    pub attempts: i64,
    /// The frame of a sequence's bucket; `None` for a one-image job.
    pub frame: Option<i64>,
}

/// A bucket as stored (for stats, previews and assembly).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct BucketRecord {
    pub idx: i64,
    pub x: i64,
    pub y: i64,
    pub w: i64,
    pub h: i64,
    pub state: String,
    pub attempts: i64,
    pub failures: i64,
    pub renders: i64,
    pub rays: i64,
    pub render_ms: i64,
}

impl BucketRecord {
    pub fn is_done(&self) -> bool {
        self.state == "done"
    }
}

/// Aggregate render counts of one job's buckets.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct BucketSummary {
    pub renders_min: i64,
    pub renders_max: i64,
    pub renders_total: i64,
    pub failures: i64,
}

/// A rendered bucket, as its lease owner reports it.
#[derive(Clone, Copy, Debug)]
pub struct BucketDone<'a> {
    pub job_id: &'a str,
    pub idx: i64,
    pub owner: &'a str,
    pub rays: i64,
    pub render_ms: i64,
    pub now: i64,
    /// The encoded tile, stored in the `tiles` table (database storage);
    /// `None` with file storage.
    pub tile: Option<&'a [u8]>,
}

#[derive(Clone, Debug, PartialEq, Eq)]
pub enum CompleteOutcome {
    /// Recorded; the job now has `done` of `total` buckets.
    Recorded {
        done: i64,
        total: i64,
        status: JobStatus,
    },
    /// The lease was no longer ours (expired and reclaimed, or the job was
    /// deleted): the result was dropped.
    LeaseLost,
}

#[derive(Clone, Debug, PartialEq, Eq)]
pub enum FailOutcome {
    /// Back in the queue for another try.
    Retry {
        failures: i64,
    },
    /// Out of tries: the job is now failed (by this call: of several
    /// buckets running out of tries at once, only one gets this).
    JobFailed {
        message: String,
    },
    /// Out of tries, but the job had already ended (failed by another
    /// bucket, or canceled): nothing changed.
    JobEnded,
    LeaseLost,
}

impl Store {
    /// Leases the next bucket: highest-priority job first; among equal
    /// priorities the user served longest ago (fair share, see
    /// `users::FAIR_SHARE_ORDER`), then the oldest job; then the job's bucket
    /// order. One atomic statement, so concurrent claimers never
    /// get the same bucket.
    pub async fn claim_bucket(
        &self,
        owner: &str,
        now: i64,
        lease_ms: i64,
    ) -> StoreResult<Option<BucketClaim>> {
        self.claim_bucket_tagged(owner, "", now, lease_ms).await
    }

    /// [`Store::claim_bucket`] by a worker with `tags` (stored form, see
    /// [`crate::farm::tags`]): only jobs whose required tags it all has.
    pub async fn claim_bucket_tagged(
        &self,
        owner: &str,
        tags: &str,
        now: i64,
        lease_ms: i64,
    ) -> StoreResult<Option<BucketClaim>> {
        // Removing each of the worker's tags (`,t,` → `,`) from the job's
        // `,a,b,` leaves `,` exactly when it has them all.
        let tags = crate::farm::tags::Tags::from_stored(tags);
        let mut requires = String::from("j.requires");
        for i in 0..tags.as_slice().len() {
            requires = format!("REPLACE({requires}, ${}, ',')", i + 4);
        }
        // Row locks make concurrent PostgreSQL claimers skip each other's picks;
        // SQLite serialises writers anyway.
        let lock = match self.backend() {
            Backend::Postgres => " FOR UPDATE SKIP LOCKED",
            Backend::Sqlite => "",
        };
        let sql = format!(
            "UPDATE buckets SET state = 'leased', owner = $1, lease_expires = $2,
                 attempts = attempts + 1, worker = $1, started_at = $3
             WHERE (job_id, idx) IN (
                 SELECT b.job_id, b.idx FROM buckets b
                 WHERE b.state <> 'done' AND b.state = 'queued' AND b.job_id = (
                     SELECT j.id FROM jobs j
                     WHERE j.status IN ('queued', 'rendering')
                       AND (j.requires = '' OR {requires} = ',')
                       AND EXISTS (SELECT 1 FROM buckets q
                                   WHERE q.job_id = j.id AND q.state <> 'done'
                                     AND q.state = 'queued')
                     ORDER BY j.priority DESC, {fair}, j.created_at, j.id
                     LIMIT 1)
                 ORDER BY b.idx
                 LIMIT 1{lock})
             RETURNING job_id, idx, x, y, w, h, attempts, frame",
            fair = super::users::FAIR_SHARE_ORDER
        );
        let mut query = sqlx::query(&sql).bind(owner).bind(now + lease_ms).bind(now);
        for tag in tags.as_slice() {
            query = query.bind(format!(",{tag},"));
        }
        let row = query.fetch_optional(self.lease_pool()).await?;
        let Some(row) = row else { return Ok(None) };
        let job_id: String = row.try_get("job_id")?;
        // Fair share bookkeeping; the claim stands even if this fails.
        if let Err(e) = self.take_turn(&job_id).await {
            tracing::warn!(error = %e, job = %job_id, "recording the fair-share turn failed");
        }
        Ok(Some(BucketClaim {
            job_id,
            idx: row.try_get("idx")?,
            x: row.try_get("x")?,
            y: row.try_get("y")?,
            w: row.try_get("w")?,
            h: row.try_get("h")?,
            attempts: row.try_get("attempts")?,
            frame: row.try_get("frame")?,
        }))
    }

    /// Extends the leases `owner` holds on `buckets` (job id, index): the
    /// buckets it is rendering now. Only those, so a lease the owner forgot
    /// (a completion whose commit failed) still expires. Returns how many.
    pub async fn renew_leases(
        &self,
        owner: &str,
        expires: i64,
        buckets: &[(String, i64)],
    ) -> StoreResult<u64> {
        let mut renewed = 0;
        // Bounded statements: well under any bound-parameter limit.
        for chunk in buckets.chunks(200) {
            let mut sql = String::from(
                "UPDATE buckets SET lease_expires = $2 WHERE owner = $1 AND state = 'leased' AND (",
            );
            for i in 0..chunk.len() {
                if i > 0 {
                    sql.push_str(" OR ");
                }
                sql.push_str(&format!(
                    "(job_id = ${} AND idx = ${})",
                    3 + 2 * i,
                    4 + 2 * i
                ));
            }
            sql.push(')');
            let mut query = sqlx::query(&sql).bind(owner).bind(expires);
            for (job_id, idx) in chunk {
                query = query.bind(job_id.as_str()).bind(*idx);
            }
            renewed += query.execute(self.lease_pool()).await?.rows_affected();
        }
        Ok(renewed)
    }

    /// Records a rendered bucket while its owner still holds the lease: the
    /// bucket row, the owner's progress counters and (with database storage,
    /// `done.tile`) the tile, atomically. `persist` is file storage's step: it
    /// runs inside the transaction before commit (it moves the tile file into
    /// place), so a crash between the two leaves the bucket leased and it is
    /// rendered again rather than lost; with `done.tile` it is not called.
    pub async fn complete_bucket(
        &self,
        done: &BucketDone<'_>,
        persist: impl FnOnce() -> std::io::Result<()>,
    ) -> StoreResult<CompleteOutcome> {
        match (self.backend(), done.tile) {
            (Backend::Postgres, Some(tile)) => {
                match self.complete_in_one_statement(done, tile).await? {
                    None => return Ok(CompleteOutcome::LeaseLost),
                    // Far from the end, the statement's own view of the job's
                    // progress is good enough (it misses only completions
                    // committing at the same moment), and saves a round trip.
                    Some(seen @ CompleteOutcome::Recorded { done, total, .. })
                        if total - done > (total / 8).max(64) =>
                    {
                        return Ok(seen)
                    }
                    Some(_) => {}
                }
            }
            _ => {
                if !self.complete_in_transaction(done, persist).await? {
                    return Ok(CompleteOutcome::LeaseLost);
                }
            }
        }
        // Read after commit, so of two owners finishing a job's last buckets
        // at once, the later one sees the job complete.
        let row = sqlx::query(
            "SELECT buckets_total, status,
                 (SELECT CAST(COALESCE(SUM(p.buckets_done), 0) AS BIGINT) FROM job_progress p
                  WHERE p.job_id = jobs.id) AS buckets_done
             FROM jobs WHERE id = $1",
        )
        .bind(done.job_id)
        .fetch_optional(self.lease_pool())
        .await?;
        let Some(row) = row else {
            // Deleted right after the commit.
            return Ok(CompleteOutcome::LeaseLost);
        };
        let status: String = row.try_get("status")?;
        Ok(CompleteOutcome::Recorded {
            done: row.try_get("buckets_done")?,
            total: row.try_get("buckets_total")?,
            status: status.parse().map_err(StoreError::Corrupt)?,
        })
    }

    /// The portable completion: a transaction of three statements.
    async fn complete_in_transaction(
        &self,
        done: &BucketDone<'_>,
        persist: impl FnOnce() -> std::io::Result<()>,
    ) -> StoreResult<bool> {
        let mut tx = self.begin_write(self.lease_pool()).await?;
        let mine = sqlx::query(
            "UPDATE buckets SET state = 'done', owner = NULL, lease_expires = NULL,
                 renders = renders + 1, rays = $4, render_ms = $5, finished_at = $6
             WHERE job_id = $1 AND idx = $2 AND owner = $3 AND state = 'leased'",
        )
        .bind(done.job_id)
        .bind(done.idx)
        .bind(done.owner)
        .bind(done.rays)
        .bind(done.render_ms)
        .bind(done.now)
        .execute(&mut *tx)
        .await?
        .rows_affected()
            > 0;
        if !mine {
            tx.rollback().await?;
            return Ok(false);
        }
        if let Some(tile) = done.tile {
            sqlx::query(
                "INSERT INTO tiles (job_id, idx, data) VALUES ($1, $2, $3)
                 ON CONFLICT (job_id, idx) DO UPDATE SET data = excluded.data",
            )
            .bind(done.job_id)
            .bind(done.idx)
            .bind(tile)
            .execute(&mut *tx)
            .await?;
        }
        sqlx::query(&format!(
            "{PROGRESS_UPSERT} VALUES ($1, $2, 1, $3, $4) {PROGRESS_CONFLICT}"
        ))
        .bind(done.job_id)
        .bind(done.owner)
        .bind(done.rays)
        .bind(done.render_ms)
        .execute(&mut *tx)
        .await?;
        if let Err(e) = persist() {
            // The file step's error is the one to report; a failed rollback
            // only costs the connection (see `Store::pool_options`).
            if let Err(rollback) = tx.rollback().await {
                tracing::warn!(error = %rollback, "rolling back a bucket completion failed");
            }
            return Err(e.into());
        }
        tx.commit().await?;
        Ok(true)
    }

    /// The same as [`Store::complete_in_transaction`] with a tile, as one
    /// PostgreSQL statement (data-modifying CTEs; SQLite has none): one round
    /// trip instead of five, which is what bounds claims per second. `None`:
    /// the lease was lost; else the job's progress as the statement saw it.
    async fn complete_in_one_statement(
        &self,
        done: &BucketDone<'_>,
        tile: &[u8],
    ) -> StoreResult<Option<CompleteOutcome>> {
        let row = sqlx::query(&format!(
            "WITH done AS (
                 UPDATE buckets SET state = 'done', owner = NULL, lease_expires = NULL,
                     renders = renders + 1, rays = $4, render_ms = $5, finished_at = $6
                 WHERE job_id = $1 AND idx = $2 AND owner = $3 AND state = 'leased'
                 RETURNING job_id, idx),
             tile AS (
                 INSERT INTO tiles (job_id, idx, data) SELECT job_id, idx, $7 FROM done
                 ON CONFLICT (job_id, idx) DO UPDATE SET data = excluded.data),
             progress AS (
                 {PROGRESS_UPSERT} SELECT job_id, $3, 1, $4, $5 FROM done {PROGRESS_CONFLICT})
             SELECT (SELECT COUNT(*) FROM done) AS n, j.buckets_total, j.status,
                 (SELECT CAST(COALESCE(SUM(p.buckets_done), 0) AS BIGINT) FROM job_progress p
                  WHERE p.job_id = j.id) AS done_before
             FROM jobs j WHERE j.id = $1"
        ))
        .bind(done.job_id)
        .bind(done.idx)
        .bind(done.owner)
        .bind(done.rays)
        .bind(done.render_ms)
        .bind(done.now)
        .bind(tile)
        .fetch_optional(self.lease_pool())
        .await?;
        let Some(row) = row else { return Ok(None) };
        if row.try_get::<i64, _>("n")? == 0 {
            return Ok(None);
        }
        let status: String = row.try_get("status")?;
        Ok(Some(CompleteOutcome::Recorded {
            done: row.try_get::<i64, _>("done_before")? + 1,
            total: row.try_get("buckets_total")?,
            status: status.parse().map_err(StoreError::Corrupt)?,
        }))
    }

    /// Records a failed render. After `max_failures` failures of one bucket
    /// the job fails with `message`; before that the bucket is queued again.
    pub async fn fail_bucket(
        &self,
        job_id: &str,
        idx: i64,
        owner: &str,
        message: &str,
        max_failures: i64,
        now: i64,
    ) -> StoreResult<FailOutcome> {
        let mut tx = self.begin_write(self.lease_pool()).await?;
        let row = sqlx::query(
            "UPDATE buckets SET state = 'queued', owner = NULL, lease_expires = NULL,
                 failures = failures + 1, last_error = $4
             WHERE job_id = $1 AND idx = $2 AND owner = $3 AND state = 'leased'
             RETURNING failures",
        )
        .bind(job_id)
        .bind(idx)
        .bind(owner)
        .bind(message)
        .fetch_optional(&mut *tx)
        .await?;
        let Some(row) = row else {
            tx.rollback().await?;
            return Ok(FailOutcome::LeaseLost);
        };
        let failures: i64 = row.try_get("failures")?;
        let outcome = if failures >= max_failures {
            let message = format!("bucket {idx} failed {failures} times: {message}");
            let changed = sqlx::query(
                "UPDATE jobs SET status = 'failed', error = $2, finished_at = $3
                 WHERE id = $1 AND status IN ('queued', 'rendering')",
            )
            .bind(job_id)
            .bind(&message)
            .bind(now)
            .execute(&mut *tx)
            .await?
            .rows_affected()
                > 0;
            // Only the call that changed the job reports it failed: one state
            // change, one event, one log line.
            if changed {
                FailOutcome::JobFailed { message }
            } else {
                FailOutcome::JobEnded
            }
        } else {
            FailOutcome::Retry { failures }
        };
        tx.commit().await?;
        Ok(outcome)
    }

    /// Gives one lease back without counting a failure (e.g. job canceled).
    pub async fn release_bucket(&self, job_id: &str, idx: i64, owner: &str) -> StoreResult<bool> {
        Ok(sqlx::query(
            "UPDATE buckets SET state = 'queued', owner = NULL, lease_expires = NULL
             WHERE job_id = $1 AND idx = $2 AND owner = $3 AND state = 'leased'",
        )
        .bind(job_id)
        .bind(idx)
        .bind(owner)
        .execute(self.lease_pool())
        .await?
        .rows_affected()
            > 0)
    }

    /// Gives back every lease `owner` holds (shutdown, or restart of the same
    /// worker after a crash). Returns how many.
    pub async fn release_leases_of(&self, owner: &str) -> StoreResult<u64> {
        Ok(sqlx::query(
            "UPDATE buckets SET state = 'queued', owner = NULL, lease_expires = NULL
             WHERE owner = $1 AND state = 'leased'",
        )
        .bind(owner)
        .execute(self.lease_pool())
        .await?
        .rows_affected())
    }

    /// Returns expired leases (of any owner) to the queue. Returns how many.
    pub async fn reclaim_expired_leases(&self, now: i64) -> StoreResult<u64> {
        Ok(sqlx::query(
            "UPDATE buckets SET state = 'queued', owner = NULL, lease_expires = NULL
             WHERE state = 'leased' AND lease_expires < $1",
        )
        .bind(now)
        .execute(self.lease_pool())
        .await?
        .rows_affected())
    }

    /// All buckets of a job in bucket order.
    pub async fn buckets_of(&self, job_id: &str) -> StoreResult<Vec<BucketRecord>> {
        self.buckets_where(job_id, None).await
    }

    /// The buckets of a job, or those of indexes `from..to` (one frame of a
    /// sequence), in bucket order.
    pub(super) async fn buckets_where(
        &self,
        job_id: &str,
        range: Option<(i64, i64)>,
    ) -> StoreResult<Vec<BucketRecord>> {
        let columns = "SELECT idx, x, y, w, h, state, attempts, failures, renders, rays, render_ms
             FROM buckets WHERE job_id = $1";
        let rows = match range {
            None => {
                sqlx::query(&format!("{columns} ORDER BY idx"))
                    .bind(job_id)
                    .fetch_all(self.pool())
                    .await?
            }
            Some((from, to)) => {
                sqlx::query(&format!(
                    "{columns} AND idx >= $2 AND idx < $3 ORDER BY idx"
                ))
                .bind(job_id)
                .bind(from)
                .bind(to)
                .fetch_all(self.pool())
                .await?
            }
        };
        rows.iter()
            .map(|row| {
                Ok(BucketRecord {
                    idx: row.try_get("idx")?,
                    x: row.try_get("x")?,
                    y: row.try_get("y")?,
                    w: row.try_get("w")?,
                    h: row.try_get("h")?,
                    state: row.try_get("state")?,
                    attempts: row.try_get("attempts")?,
                    failures: row.try_get("failures")?,
                    renders: row.try_get("renders")?,
                    rays: row.try_get("rays")?,
                    render_ms: row.try_get("render_ms")?,
                })
            })
            .collect()
    }

    /// Render counts of a job's buckets in one row: (fewest renders of any
    /// bucket, most renders, total renders, total failures).
    pub async fn bucket_summary(&self, job_id: &str) -> StoreResult<BucketSummary> {
        let row = sqlx::query(
            "SELECT COALESCE(MIN(renders), 0) AS lo, COALESCE(MAX(renders), 0) AS hi,
                 CAST(COALESCE(SUM(renders), 0) AS BIGINT) AS total,
                 CAST(COALESCE(SUM(failures), 0) AS BIGINT) AS failures
             FROM buckets WHERE job_id = $1",
        )
        .bind(job_id)
        .fetch_one(self.pool())
        .await?;
        Ok(BucketSummary {
            renders_min: row.try_get("lo")?,
            renders_max: row.try_get("hi")?,
            renders_total: row.try_get("total")?,
            failures: row.try_get("failures")?,
        })
    }

    /// Buckets waiting to be claimed in jobs that can still render.
    pub async fn queue_depth(&self) -> StoreResult<i64> {
        let row = sqlx::query(
            "SELECT COUNT(*) AS n FROM buckets b JOIN jobs j ON j.id = b.job_id
             WHERE b.state <> 'done' AND b.state = 'queued'
               AND j.status IN ('queued', 'rendering')",
        )
        .fetch_one(self.pool())
        .await?;
        Ok(row.try_get("n")?)
    }
}
