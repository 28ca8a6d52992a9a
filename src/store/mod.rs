//! Durable state of the farm: jobs, their buckets and bucket leases, in one SQL
//! schema (`migrations/`). All queries go through sqlx's `Any` driver with
//! portable SQL (`$n` parameters, BIGINT/TEXT columns, `RETURNING`,
//! `ON CONFLICT`), so SQLite (embedded default) and PostgreSQL (scale-out)
//! share one code path; the few statements that must differ per backend ask
//! [`Backend`].
//!
//! Lease protocol (the same for the embedded scheduler and remote `sunfarm
//! worker`s): a worker claims the next bucket with one atomic `UPDATE`, which
//! sets `owner` and `lease_expires`; it renews the leases of the buckets it is
//! rendering; it completes a bucket only while it still owns it. Expired
//! leases are returned to the queue by anyone.
//!
//! With PostgreSQL the database is also the shared storage ([`blobs`]: scene
//! files, tiles, final images) and the event bus between processes
//! ([`Listener`], `NOTIFY`).
use serde::Serialize;
use sqlx::any::{AnyConnectOptions, AnyPoolOptions};
use sqlx::AnyPool;
use std::path::Path;
use std::str::FromStr;
use std::time::Duration;

pub mod blobs;
mod buckets;
pub mod content;
mod control;
mod frames;
mod jobs;
mod notify;
pub mod temp_db;
mod transient;
mod users;
mod webhooks;
mod workers;

pub use buckets::{
    BucketClaim, BucketDone, BucketRecord, BucketSummary, CompleteOutcome, FailOutcome,
};
pub use content::{is_sha256, BlobRecord, JobBlob};
pub use control::{EtaInputs, Requeue, TimelineBucket, TIMELINE_PAGE_MAX};
pub use frames::{FrameRecord, FramesSummary, NewFrame, NewSequence};
pub use jobs::{JobRecord, ListFilter, NewBucket, NewJob};
pub use notify::Listener;
pub use transient::is_transient_io;
pub use users::{AuditEntry, AuditFilter, JobOwner, UsageCounts};
pub use workers::{ForgetOutcome, LeasedBucket, WorkerRecord, WorkerReport, WorkerStatus};

#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    #[error("database: {0}")]
    Db(#[from] sqlx::Error),
    #[error("database migration: {0}")]
    Migrate(#[from] sqlx::migrate::MigrateError),
    #[error("{0}")]
    Io(#[from] std::io::Error),
    #[error("corrupt row: {0}")]
    Corrupt(String),
}

pub type StoreResult<T> = Result<T, StoreError>;

/// Which SQL engine is behind the pool.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Backend {
    Sqlite,
    Postgres,
}

/// Lifecycle of a job. Terminal states never change again.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum JobStatus {
    Queued,
    Rendering,
    /// Held by `POST /v1/jobs/{id}/pause`: no bucket of it starts until resumed.
    Paused,
    Completed,
    Failed,
    Canceled,
}

impl JobStatus {
    pub const ALL: [JobStatus; 6] = [
        JobStatus::Queued,
        JobStatus::Rendering,
        JobStatus::Paused,
        JobStatus::Completed,
        JobStatus::Failed,
        JobStatus::Canceled,
    ];

    pub fn as_str(self) -> &'static str {
        match self {
            JobStatus::Queued => "queued",
            JobStatus::Rendering => "rendering",
            JobStatus::Paused => "paused",
            JobStatus::Completed => "completed",
            JobStatus::Failed => "failed",
            JobStatus::Canceled => "canceled",
        }
    }

    pub fn is_terminal(self) -> bool {
        matches!(
            self,
            JobStatus::Completed | JobStatus::Failed | JobStatus::Canceled
        )
    }
}

impl FromStr for JobStatus {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        JobStatus::ALL
            .into_iter()
            .find(|st| st.as_str() == s)
            .ok_or_else(|| format!("unknown job status '{s}'"))
    }
}

impl std::fmt::Display for JobStatus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Milliseconds since the Unix epoch: the unit of every time column.
pub fn now_ms() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_millis() as i64)
        .unwrap_or(0)
}

static MIGRATOR: sqlx::migrate::Migrator = sqlx::migrate!("./migrations");

/// Handle to the database; cheap to clone.
#[derive(Clone, Debug)]
pub struct Store {
    pool: AnyPool,
    /// For the lease protocol's statements (see [`Store::lease_pool`]).
    lease_pool: AnyPool,
    backend: Backend,
    /// PostgreSQL only: connections for LISTEN/NOTIFY (see [`notify`]).
    notify_pool: Option<sqlx::PgPool>,
}

/// Whether a database URL selects PostgreSQL (else SQLite).
pub fn is_postgres_url(url: &str) -> bool {
    url.starts_with("postgres:") || url.starts_with("postgresql:")
}

impl Store {
    /// Opens (creating if needed) the SQLite database at `path` in WAL mode
    /// and applies pending migrations.
    pub async fn open_sqlite(path: &Path) -> StoreResult<Store> {
        let url = format!("sqlite://{}?mode=rwc", path.display());
        Store::connect(&url).await
    }

    /// Connects to `sqlite://…` or `postgres://…` and applies migrations.
    pub async fn connect(url: &str) -> StoreResult<Store> {
        Store::connect_with(url, 8).await
    }

    /// [`Store::connect`] with a pool of at most `max_connections`.
    pub async fn connect_with(url: &str, max_connections: u32) -> StoreResult<Store> {
        sqlx::any::install_default_drivers();
        let backend = if is_postgres_url(url) {
            Backend::Postgres
        } else {
            Backend::Sqlite
        };
        let options = AnyConnectOptions::from_str(url)?;
        let pool = Store::pool_options(backend, max_connections)
            .connect_with(options.clone())
            .await?;
        if backend == Backend::Sqlite {
            // Persistent in the file: set once, every later connection inherits it.
            sqlx::query("PRAGMA journal_mode = WAL")
                .execute(&pool)
                .await?;
        }
        Store::migrate(&pool).await?;
        let lease_pool = match backend {
            Backend::Sqlite => pool.clone(),
            Backend::Postgres => {
                Store::pool_options(backend, max_connections)
                    .after_connect(|conn, _meta| {
                        Box::pin(async move {
                            sqlx::query("SET synchronous_commit = off")
                                .execute(&mut *conn)
                                .await?;
                            Ok(())
                        })
                    })
                    .connect_with(options)
                    .await?
            }
        };
        let notify_pool = match backend {
            Backend::Postgres => Some(notify::connect_pool(url)?),
            Backend::Sqlite => None,
        };
        Ok(Store {
            pool,
            lease_pool,
            backend,
            notify_pool,
        })
    }

    /// Applies pending migrations. A role that may not change the schema
    /// (the worker role of deploy/postgres-worker-role.sql) gets "permission
    /// denied" even when there is nothing to apply; it may go on if every
    /// migration is applied already (the servers migrate).
    async fn migrate(pool: &AnyPool) -> StoreResult<()> {
        let err = match MIGRATOR.run(pool).await {
            Ok(()) => return Ok(()),
            Err(e) => e,
        };
        let denied = match &err {
            sqlx::migrate::MigrateError::Execute(sqlx::Error::Database(d))
            | sqlx::migrate::MigrateError::ExecuteMigration(sqlx::Error::Database(d), _) => {
                d.code().as_deref() == Some("42501")
            }
            _ => false,
        };
        if !denied {
            return Err(err.into());
        }
        let applied: Vec<i64> =
            sqlx::query_scalar("SELECT version FROM _sqlx_migrations WHERE success")
                .fetch_all(pool)
                .await?;
        if MIGRATOR.iter().all(|m| applied.contains(&m.version)) {
            tracing::info!("no schema privileges; every migration is applied already");
            Ok(())
        } else {
            Err(err.into())
        }
    }

    fn pool_options(backend: Backend, max_connections: u32) -> AnyPoolOptions {
        AnyPoolOptions::new()
            .max_connections(max_connections.max(1))
            .min_connections(1)
            .acquire_timeout(Duration::from_secs(30))
            .after_connect(move |conn, _meta| {
                Box::pin(async move {
                    if backend == Backend::Sqlite {
                        // Durable commits without a full fsync of the main file per
                        // transaction: WAL + NORMAL survives process crashes (kill -9).
                        sqlx::query("PRAGMA synchronous = NORMAL")
                            .execute(&mut *conn)
                            .await?;
                        sqlx::query("PRAGMA busy_timeout = 10000")
                            .execute(&mut *conn)
                            .await?;
                        sqlx::query("PRAGMA foreign_keys = ON")
                            .execute(&mut *conn)
                            .await?;
                    }
                    Ok(())
                })
            })
            .after_release(move |conn, _meta| {
                Box::pin(async move {
                    use sqlx::Connection;
                    // When SQLite ends a transaction by itself (it may on
                    // SQLITE_FULL or an I/O error), the ROLLBACK sqlx sends
                    // after the failed statement or COMMIT fails too, and
                    // sqlx still counts the connection as inside a
                    // transaction. Reused, its next transaction would be a
                    // SAVEPOINT whose rollback leaves a real transaction
                    // open: the connection would hold the write lock for
                    // good and every other writer get "database is locked".
                    // Such a connection is closed instead (which also rolls
                    // back anything SQLite still has open on it).
                    if backend != Backend::Sqlite || !conn.is_in_transaction() {
                        return Ok(true);
                    }
                    // A rollback queued by a dropped transaction runs first.
                    conn.ping().await?;
                    if conn.is_in_transaction() {
                        tracing::warn!(
                            "closing a database connection left inside a transaction \
                             (its COMMIT or ROLLBACK failed)"
                        );
                        return Ok(false);
                    }
                    Ok(true)
                })
            })
    }

    pub fn backend(&self) -> Backend {
        self.backend
    }

    pub(crate) fn pool(&self) -> &AnyPool {
        &self.pool
    }

    /// The pool for claiming, renewing, completing and releasing buckets.
    /// On PostgreSQL its sessions commit without waiting for the WAL flush
    /// (`synchronous_commit = off`): a database crash may forget the last
    /// fraction of a second of these, which the lease protocol already
    /// handles (a forgotten claim or completion looks like an expired
    /// lease: the bucket renders again). Job rows, cancels and completed
    /// jobs stay synchronous, and their flush also makes every earlier
    /// bucket commit durable (the WAL is one sequence).
    pub(crate) fn lease_pool(&self) -> &AnyPool {
        &self.lease_pool
    }

    /// A transaction that writes. On SQLite it takes the write lock at its
    /// start (`BEGIN IMMEDIATE`): a deferred transaction that reads first
    /// and writes later fails at once with "database is locked" when another
    /// connection committed in between (its snapshot is stale, and the busy
    /// timeout does not apply to that case), while an immediate one waits
    /// for the lock under the busy timeout.
    pub(crate) async fn begin_write(
        &self,
        pool: &AnyPool,
    ) -> StoreResult<sqlx::Transaction<'static, sqlx::Any>> {
        Ok(match self.backend {
            Backend::Sqlite => pool.begin_with("BEGIN IMMEDIATE").await?,
            Backend::Postgres => pool.begin().await?,
        })
    }

    /// Readiness probe: one round trip to the database.
    pub async fn ping(&self) -> StoreResult<()> {
        sqlx::query("SELECT 1").execute(&self.pool).await?;
        Ok(())
    }

    /// Waits for open connections to finish and closes them (checkpoints the WAL).
    pub async fn close(&self) {
        if let Some(pool) = &self.notify_pool {
            pool.close().await;
        }
        self.lease_pool.close().await;
        self.pool.close().await;
    }

    /// Registers (or re-registers after a restart) a render process.
    pub async fn register_worker(
        &self,
        id: &str,
        name: &str,
        kind: &str,
        threads: i64,
        now: i64,
    ) -> StoreResult<()> {
        sqlx::query(
            "INSERT INTO workers (id, name, kind, threads, started_at, last_seen, stopped_at)
             VALUES ($1, $2, $3, $4, $5, $5, NULL)
             ON CONFLICT (id) DO UPDATE SET name = $2, kind = $3, threads = $4,
                 started_at = $5, last_seen = $5, stopped_at = NULL",
        )
        .bind(id)
        .bind(name)
        .bind(kind)
        .bind(threads)
        .bind(now)
        .execute(&self.pool)
        .await?;
        Ok(())
    }

    pub async fn worker_heartbeat(&self, id: &str, now: i64) -> StoreResult<()> {
        sqlx::query("UPDATE workers SET last_seen = $2 WHERE id = $1")
            .bind(id)
            .bind(now)
            .execute(&self.lease_pool)
            .await?;
        Ok(())
    }

    pub async fn worker_stopped(&self, id: &str, now: i64) -> StoreResult<()> {
        sqlx::query("UPDATE workers SET last_seen = $2, stopped_at = $2 WHERE id = $1")
            .bind(id)
            .bind(now)
            .execute(&self.pool)
            .await?;
        Ok(())
    }
}

#[cfg(test)]
mod tests;

/// The `VALUES` rows of a multi-row INSERT: `rows` tuples of `cols`
/// numbered placeholders (`($1, $2),($3, $4)`), each followed by `tail`
/// (constant columns, e.g. `, 'queued'`).
pub(super) fn values_list(rows: usize, cols: usize, tail: &str) -> String {
    let mut sql = String::with_capacity(rows * cols * 5);
    for row in 0..rows {
        if row > 0 {
            sql.push(',');
        }
        sql.push('(');
        for col in 0..cols {
            if col > 0 {
                sql.push_str(", ");
            }
            sql.push_str(&format!("${}", row * cols + col + 1));
        }
        sql.push_str(tail);
        sql.push(')');
    }
    sql
}
