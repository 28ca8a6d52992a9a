//! Content-addressed assets (the `blobs`, `job_blobs` and `blob_parts`
//! tables): every file of a job's scene folder is a blob named by its
//! SHA-256, stored once however many jobs use it, and counted in `refs`.
//!
//! Reference counts change only inside transactions that also add or remove
//! the `job_blobs` rows, with the blobs updated in sha order (two jobs
//! sharing blobs never lock them in opposite orders). A submission that races
//! the deletion of a blob's last job either finds the row (and keeps it
//! alive) or finds it gone and stores the bytes again from its own copy, so a
//! job row never names missing bytes.
use super::{Store, StoreError, StoreResult};
use sqlx::Row;
use std::path::{Path, PathBuf};

/// One file of a new job's scene folder, as a blob.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct JobBlob {
    /// Path relative to the job's scene folder.
    pub path: String,
    /// Lowercase hex SHA-256 of the bytes.
    pub sha256: String,
    pub size: i64,
    /// Database storage: the local file whose bytes are stored when the
    /// database lacks the blob. `None` with file storage (the farm keeps the
    /// bytes under `DATA/blobs/`).
    pub source: Option<PathBuf>,
}

/// A stored blob.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct BlobRecord {
    pub sha256: String,
    pub size: i64,
    pub refs: i64,
}

/// Whether `s` is a SHA-256 as blobs are named: 64 lowercase hex digits.
pub fn is_sha256(s: &str) -> bool {
    s.len() == 64 && s.bytes().all(|b| matches!(b, b'0'..=b'9' | b'a'..=b'f'))
}

/// Stores the bytes of `source` as blob `sha256` in parts, unless the
/// database already has them. Runs inside the caller's transaction, after
/// the blob's row was written in it (that row lock keeps a deleter out).
async fn put_parts(conn: &mut sqlx::AnyConnection, sha256: &str, source: &Path) -> StoreResult<()> {
    let row = sqlx::query("SELECT COUNT(*) AS n FROM blob_parts WHERE sha256 = $1")
        .bind(sha256)
        .fetch_one(&mut *conn)
        .await?;
    if row.try_get::<i64, _>("n")? > 0 {
        return Ok(());
    }
    super::blobs::write_parts(
        conn,
        "INSERT INTO blob_parts (sha256, part, data) VALUES ($1, $2, $3)",
        &[sha256],
        source,
    )
    .await
}

/// Records the blobs of a new job inside its inserting transaction: one
/// `job_blobs` row per file, each blob's `refs` raised by its files (the
/// row created if missing, its bytes stored from `source` if missing).
pub(super) async fn add_job_blobs(
    conn: &mut sqlx::AnyConnection,
    job_id: &str,
    blobs: &[JobBlob],
    now: i64,
) -> StoreResult<()> {
    let mut sorted: Vec<&JobBlob> = blobs.iter().collect();
    sorted.sort_by(|a, b| a.sha256.cmp(&b.sha256).then(a.path.cmp(&b.path)));
    for blob in sorted {
        if !is_sha256(&blob.sha256) {
            return Err(StoreError::Corrupt(format!(
                "blob name {:?} is not a SHA-256",
                blob.sha256
            )));
        }
        sqlx::query(
            "INSERT INTO blobs (sha256, size, refs, created_at, touched_at)
             VALUES ($1, $2, 1, $3, $3)
             ON CONFLICT (sha256) DO UPDATE SET refs = blobs.refs + 1, touched_at = $3",
        )
        .bind(&blob.sha256)
        .bind(blob.size)
        .bind(now)
        .execute(&mut *conn)
        .await?;
        if let Some(source) = &blob.source {
            put_parts(conn, &blob.sha256, source).await?;
        }
        sqlx::query("INSERT INTO job_blobs (job_id, path, sha256) VALUES ($1, $2, $3)")
            .bind(job_id)
            .bind(&blob.path)
            .bind(&blob.sha256)
            .execute(&mut *conn)
            .await?;
    }
    Ok(())
}

/// Inside a job's deleting transaction: drops its `job_blobs` rows, lowers
/// the counts, and removes the blobs no job uses any more (rows and parts).
/// Returns the removed blobs' names (file storage deletes their files).
pub(super) async fn drop_job_blobs(
    conn: &mut sqlx::AnyConnection,
    job_id: &str,
) -> StoreResult<Vec<String>> {
    // A write first: with SQLite a transaction that reads before it writes
    // fails (SQLITE_BUSY_SNAPSHOT) when another connection wrote meanwhile.
    let rows = sqlx::query("DELETE FROM job_blobs WHERE job_id = $1 RETURNING sha256")
        .bind(job_id)
        .fetch_all(&mut *conn)
        .await?;
    let mut counts = std::collections::BTreeMap::<String, i64>::new();
    for row in &rows {
        *counts.entry(row.try_get("sha256")?).or_default() += 1;
    }
    let mut removed = Vec::new();
    // In sha order, as jobs add them.
    for (sha, n) in counts {
        sqlx::query("UPDATE blobs SET refs = refs - $2 WHERE sha256 = $1")
            .bind(&sha)
            .bind(n)
            .execute(&mut *conn)
            .await?;
        let gone = sqlx::query("DELETE FROM blobs WHERE sha256 = $1 AND refs <= 0")
            .bind(&sha)
            .execute(&mut *conn)
            .await?
            .rows_affected()
            > 0;
        if gone {
            sqlx::query("DELETE FROM blob_parts WHERE sha256 = $1")
                .bind(&sha)
                .execute(&mut *conn)
                .await?;
            removed.push(sha);
        }
    }
    Ok(removed)
}

impl Store {
    /// A stored blob, if any.
    pub async fn blob(&self, sha256: &str) -> StoreResult<Option<BlobRecord>> {
        let row = sqlx::query("SELECT sha256, size, refs FROM blobs WHERE sha256 = $1")
            .bind(sha256)
            .fetch_optional(self.pool())
            .await?;
        row.map(|r| {
            Ok(BlobRecord {
                sha256: r.try_get("sha256")?,
                size: r.try_get("size")?,
                refs: r.try_get("refs")?,
            })
        })
        .transpose()
    }

    /// Records a blob put by a client (not yet used by a job, or used
    /// already: then only its `touched_at` moves), storing its bytes from
    /// `source` with database storage.
    pub async fn put_blob(
        &self,
        sha256: &str,
        size: i64,
        source: Option<&Path>,
        now: i64,
    ) -> StoreResult<()> {
        let mut tx = self.begin_write(self.pool()).await?;
        sqlx::query(
            "INSERT INTO blobs (sha256, size, refs, created_at, touched_at)
             VALUES ($1, $2, 0, $3, $3)
             ON CONFLICT (sha256) DO UPDATE SET touched_at = $3",
        )
        .bind(sha256)
        .bind(size)
        .bind(now)
        .execute(&mut *tx)
        .await?;
        if let Some(source) = source {
            put_parts(&mut tx, sha256, source).await?;
        }
        tx.commit().await?;
        Ok(())
    }

    /// Removes blobs no job uses that were last put before `before` (ms),
    /// rows and parts; returns their names.
    pub async fn sweep_unused_blobs(&self, before: i64) -> StoreResult<Vec<String>> {
        let mut tx = self.begin_write(self.pool()).await?;
        let rows =
            sqlx::query("DELETE FROM blobs WHERE refs = 0 AND touched_at < $1 RETURNING sha256")
                .bind(before)
                .fetch_all(&mut *tx)
                .await?;
        let mut removed = Vec::with_capacity(rows.len());
        for row in &rows {
            let sha: String = row.try_get("sha256")?;
            sqlx::query("DELETE FROM blob_parts WHERE sha256 = $1")
                .bind(&sha)
                .execute(&mut *tx)
                .await?;
            removed.push(sha);
        }
        tx.commit().await?;
        Ok(removed)
    }

    /// Bytes of every stored blob, each counted once however many jobs use it.
    pub async fn blob_bytes_total(&self) -> StoreResult<i64> {
        let row = sqlx::query("SELECT CAST(COALESCE(SUM(size), 0) AS BIGINT) AS n FROM blobs")
            .fetch_one(self.pool())
            .await?;
        Ok(row.try_get("n")?)
    }

    /// Bytes of the blobs no job uses (put by clients ahead of a submission).
    pub async fn unused_blob_bytes(&self) -> StoreResult<i64> {
        let row = sqlx::query(
            "SELECT CAST(COALESCE(SUM(size), 0) AS BIGINT) AS n FROM blobs WHERE refs = 0",
        )
        .fetch_one(self.pool())
        .await?;
        Ok(row.try_get("n")?)
    }

    /// The files of a job's scene folder as blobs: `(path, sha256, size)`,
    /// sorted by path.
    pub async fn job_blob_files(&self, job_id: &str) -> StoreResult<Vec<(String, String, i64)>> {
        let rows = sqlx::query(
            "SELECT j.path, j.sha256, b.size FROM job_blobs j
             JOIN blobs b ON b.sha256 = j.sha256 WHERE j.job_id = $1 ORDER BY j.path",
        )
        .bind(job_id)
        .fetch_all(self.pool())
        .await?;
        rows.iter()
            .map(|r| Ok((r.try_get("path")?, r.try_get("sha256")?, r.try_get("size")?)))
            .collect()
    }

    /// Bytes of the distinct blobs a job uses (for disk quotas; a blob
    /// shared with other jobs counts for each of them).
    pub async fn job_blob_bytes(&self, job_id: &str) -> StoreResult<i64> {
        let row = sqlx::query(
            "SELECT CAST(COALESCE(SUM(b.size), 0) AS BIGINT) AS n FROM blobs b
             WHERE b.sha256 IN (SELECT sha256 FROM job_blobs WHERE job_id = $1)",
        )
        .bind(job_id)
        .fetch_one(self.pool())
        .await?;
        Ok(row.try_get("n")?)
    }

    /// Copies blob `sha256`'s stored parts (database storage) to `dest`.
    /// False: the database has no bytes for it.
    pub async fn read_blob_to(&self, sha256: &str, dest: &Path) -> StoreResult<bool> {
        use tokio::io::AsyncWriteExt;
        let row = sqlx::query("SELECT COUNT(*) AS n FROM blob_parts WHERE sha256 = $1")
            .bind(sha256)
            .fetch_one(self.pool())
            .await?;
        let parts: i64 = row.try_get("n")?;
        if parts == 0 {
            return Ok(false);
        }
        let mut out = tokio::fs::File::create(dest).await?;
        for part in 0..parts {
            let row = sqlx::query("SELECT data FROM blob_parts WHERE sha256 = $1 AND part = $2")
                .bind(sha256)
                .bind(part)
                .fetch_optional(self.pool())
                .await?
                .ok_or_else(|| {
                    StoreError::Corrupt(format!("blob {sha256}: part {part} is missing"))
                })?;
            let data: Vec<u8> = row.try_get("data")?;
            out.write_all(&data).await?;
        }
        out.flush().await?;
        Ok(true)
    }
}
