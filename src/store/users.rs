//! What users add to the store: job owners and the atomic quota check at
//! insert, per-user usage, the audit log, and the fair-share turns the
//! bucket claim orders by.
use super::{Store, StoreResult};
use sqlx::Row;

/// Statuses that count toward `max_active_jobs` (`paused` is listed for the
/// job-control routes; a status no job has costs nothing).
pub(super) const ACTIVE_STATUSES: &str = "('queued', 'rendering', 'paused')";

/// Who submits a job, and the active-jobs quota its insert must respect.
#[derive(Clone, Debug, Default)]
pub struct JobOwner {
    pub name: Option<String>,
    /// At most this many of the owner's jobs active, this one included;
    /// checked inside the insert's transaction.
    pub max_active_jobs: Option<u64>,
}

/// A user's current usage.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct UsageCounts {
    /// Jobs queued, rendering or paused.
    pub active_jobs: i64,
    /// All of the user's jobs, finished ones included.
    pub jobs: i64,
    /// Bytes of the user's jobs in the database (scene files, tiles,
    /// images with database storage); file storage adds its folders.
    pub database_bytes: i64,
}

/// One audit log entry.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize)]
pub struct AuditEntry {
    pub id: String,
    /// Milliseconds since the Unix epoch.
    #[serde(skip)]
    pub at: i64,
    pub actor: Option<String>,
    pub role: Option<String>,
    pub action: String,
    pub method: String,
    pub path: String,
    pub job_id: Option<String>,
    pub status: i64,
    pub client: Option<String>,
    pub detail: Option<String>,
}

/// `GET /v1/audit`: newest first, keyset-paginated on the id.
#[derive(Clone, Debug, Default)]
pub struct AuditFilter {
    pub actor: Option<String>,
    pub job_id: Option<String>,
    pub before: Option<String>,
    pub limit: i64,
}

impl Store {
    /// Takes the per-user submit lock inside `tx` and says whether one more
    /// active job fits `max`. The lock row is written first, so the second
    /// of two concurrent submits of one user waits for the first's commit
    /// and then counts its job (PostgreSQL; SQLite has a single writer).
    pub(super) async fn active_slot_free(
        tx: &mut sqlx::Transaction<'_, sqlx::Any>,
        name: &str,
        max: u64,
    ) -> StoreResult<bool> {
        sqlx::query(
            "INSERT INTO user_quota_locks (name, submits) VALUES ($1, 1)
             ON CONFLICT (name) DO UPDATE SET submits = user_quota_locks.submits + 1",
        )
        .bind(name)
        .execute(&mut **tx)
        .await?;
        let row = sqlx::query(&format!(
            "SELECT COUNT(*) AS n FROM jobs WHERE submitted_by = $1 AND status IN {ACTIVE_STATUSES}"
        ))
        .bind(name)
        .fetch_one(&mut **tx)
        .await?;
        let n: i64 = row.try_get("n")?;
        Ok((n as u64) < max)
    }

    /// The owner of a job: `None` if there is no such job, `Some(None)` for
    /// a job without owner.
    pub async fn job_owner(&self, id: &str) -> StoreResult<Option<Option<String>>> {
        let row = sqlx::query("SELECT submitted_by FROM jobs WHERE id = $1")
            .bind(id)
            .fetch_optional(self.pool())
            .await?;
        row.map(|r| r.try_get::<Option<String>, _>("submitted_by"))
            .transpose()
            .map_err(Into::into)
    }

    /// Usage counts of `name`'s jobs.
    pub async fn usage_of(&self, name: &str) -> StoreResult<UsageCounts> {
        let row = sqlx::query(&format!(
            "SELECT
                 (SELECT COUNT(*) FROM jobs WHERE submitted_by = $1
                     AND status IN {ACTIVE_STATUSES}) AS active,
                 (SELECT COUNT(*) FROM jobs WHERE submitted_by = $1) AS total,
                 (SELECT CAST(COALESCE(SUM(LENGTH(f.data)), 0) AS BIGINT) FROM job_files f
                     JOIN jobs j ON j.id = f.job_id WHERE j.submitted_by = $1) AS files,
                 (SELECT CAST(COALESCE(SUM(LENGTH(t.data)), 0) AS BIGINT) FROM tiles t
                     JOIN jobs j ON j.id = t.job_id WHERE j.submitted_by = $1) AS tiles"
        ))
        .bind(name)
        .fetch_one(self.pool())
        .await?;
        let files: i64 = row.try_get("files")?;
        let tiles: i64 = row.try_get("tiles")?;
        Ok(UsageCounts {
            active_jobs: row.try_get("active")?,
            jobs: row.try_get("total")?,
            database_bytes: files.saturating_add(tiles),
        })
    }

    /// Ids of `name`'s jobs (for adding up their folders).
    pub async fn job_ids_of(&self, name: &str) -> StoreResult<Vec<String>> {
        let rows = sqlx::query("SELECT id FROM jobs WHERE submitted_by = $1")
            .bind(name)
            .fetch_all(self.pool())
            .await?;
        rows.iter()
            .map(|r| r.try_get::<String, _>("id").map_err(Into::into))
            .collect()
    }

    pub async fn insert_audit(&self, e: &AuditEntry) -> StoreResult<()> {
        sqlx::query(
            "INSERT INTO audit_log (id, at, actor, role, action, method, path, job_id, status,
                 client, detail)
             VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11)",
        )
        .bind(&e.id)
        .bind(e.at)
        .bind(e.actor.as_deref())
        .bind(e.role.as_deref())
        .bind(&e.action)
        .bind(&e.method)
        .bind(&e.path)
        .bind(e.job_id.as_deref())
        .bind(e.status)
        .bind(e.client.as_deref())
        .bind(e.detail.as_deref())
        .execute(self.pool())
        .await?;
        Ok(())
    }

    /// One page of audit entries, newest first (up to `filter.limit`).
    pub async fn list_audit(&self, filter: &AuditFilter) -> StoreResult<Vec<AuditEntry>> {
        let mut sql = String::from(
            "SELECT id, at, actor, role, action, method, path, job_id, status, client, detail
             FROM audit_log WHERE 1 = 1",
        );
        let mut n = 0;
        for (present, column) in [
            (filter.actor.is_some(), "actor ="),
            (filter.job_id.is_some(), "job_id ="),
            (filter.before.is_some(), "id <"),
        ] {
            if present {
                n += 1;
                sql.push_str(&format!(" AND {column} ${n}"));
            }
        }
        sql.push_str(&format!(" ORDER BY id DESC LIMIT ${}", n + 1));
        let mut query = sqlx::query(&sql);
        for value in [&filter.actor, &filter.job_id, &filter.before]
            .into_iter()
            .flatten()
        {
            query = query.bind(value.as_str());
        }
        let rows = query.bind(filter.limit).fetch_all(self.pool()).await?;
        rows.iter()
            .map(|r| {
                Ok(AuditEntry {
                    id: r.try_get("id")?,
                    at: r.try_get("at")?,
                    actor: r.try_get("actor")?,
                    role: r.try_get("role")?,
                    action: r.try_get("action")?,
                    method: r.try_get("method")?,
                    path: r.try_get("path")?,
                    job_id: r.try_get("job_id")?,
                    status: r.try_get("status")?,
                    client: r.try_get("client")?,
                    detail: r.try_get("detail")?,
                })
            })
            .collect()
    }

    /// Fair share: gives the owner of `job_id` the newest turn, after one of
    /// its buckets was claimed. A separate statement from the claim: two
    /// claims racing may serve one user twice in a row, which only makes
    /// the round-robin approximate for a moment.
    pub(crate) async fn take_turn(&self, job_id: &str) -> StoreResult<()> {
        sqlx::query(
            "INSERT INTO owner_turns (owner, last_turn)
             SELECT COALESCE(j.submitted_by, ''),
                    (SELECT COALESCE(MAX(t.last_turn), 0) + 1 FROM owner_turns t)
             FROM jobs j WHERE j.id = $1
             ON CONFLICT (owner) DO UPDATE SET last_turn = excluded.last_turn",
        )
        .bind(job_id)
        .execute(self.lease_pool())
        .await?;
        Ok(())
    }
}

/// The claim's order among jobs of equal priority (fair share): the owner
/// served longest ago first; owners never served yet (turn 0) by their
/// number of active jobs, fewest first, so a user's single job goes ahead
/// of another user's batch; then a user's own jobs oldest first. `j` is the
/// jobs row of the claim query.
pub(super) const FAIR_SHARE_ORDER: &str = "COALESCE((SELECT t.last_turn FROM owner_turns t \
       WHERE t.owner = COALESCE(j.submitted_by, '')), 0), \
     CASE WHEN EXISTS (SELECT 1 FROM owner_turns t WHERE t.owner = COALESCE(j.submitted_by, '')) \
       THEN 0 ELSE (SELECT COUNT(*) FROM jobs o WHERE o.submitted_by = j.submitted_by \
         AND o.status IN ('queued', 'rendering', 'paused')) END";
