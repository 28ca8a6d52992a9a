//! Database storage of job files and tiles (the `job_files` and `tiles`
//! tables): what file storage keeps under `DATA/jobs/ID/`, shared by every
//! process when the database is PostgreSQL. Files are stored in parts of at
//! most [`PART_BYTES`], so no value nears PostgreSQL's 1 GiB limit and reads
//! can stream.
use super::{Store, StoreError, StoreResult};
use sqlx::Row;
use std::path::Path;
use tokio::io::AsyncReadExt;

/// Largest part of a stored file.
pub const PART_BYTES: usize = 4 << 20;

/// Prefix of a job's uploaded scene and assets in `job_files.path`.
pub const SCENE_PREFIX: &str = "scene/";
/// Prefix of a job's final images in `job_files.path`.
pub const RESULT_PREFIX: &str = "result/";
/// The camera of a job's scene as the EXR header describes it (JSON, made
/// at submission), in `job_files.path`.
pub const EXR_CAMERA_FILE: &str = "meta/exr-camera.json";

/// Writes the file at `source` in parts of at most [`PART_BYTES`] with
/// `insert`, whose placeholders are `keys` first, then the part number and
/// its bytes (inside the caller's transaction). An empty file still gets its
/// (empty) part 0, so it exists.
pub(super) async fn write_parts(
    conn: &mut sqlx::AnyConnection,
    insert: &str,
    keys: &[&str],
    source: &Path,
) -> StoreResult<()> {
    let mut file = tokio::fs::File::open(source).await?;
    let mut part = 0i64;
    loop {
        let mut buf = Vec::with_capacity(PART_BYTES);
        (&mut file)
            .take(PART_BYTES as u64)
            .read_to_end(&mut buf)
            .await?;
        if buf.is_empty() && part > 0 {
            break;
        }
        let mut query = sqlx::query(insert);
        for key in keys {
            query = query.bind(*key);
        }
        query.bind(part).bind(&buf).execute(&mut *conn).await?;
        if buf.len() < PART_BYTES {
            break;
        }
        part += 1;
    }
    Ok(())
}

/// Writes the file at `source` as `path` of job `job_id` (inside the
/// caller's transaction).
pub(super) async fn put_file(
    conn: &mut sqlx::AnyConnection,
    job_id: &str,
    path: &str,
    source: &Path,
) -> StoreResult<()> {
    write_parts(
        conn,
        "INSERT INTO job_files (job_id, path, part, data) VALUES ($1, $2, $3, $4)",
        &[job_id, path],
        source,
    )
    .await
}

/// [`put_file`] for each of `files`, replacing any earlier version.
pub(super) async fn replace_files(
    conn: &mut sqlx::AnyConnection,
    job_id: &str,
    files: &[(String, &Path)],
) -> StoreResult<()> {
    for (path, source) in files {
        sqlx::query("DELETE FROM job_files WHERE job_id = $1 AND path = $2")
            .bind(job_id)
            .bind(path.as_str())
            .execute(&mut *conn)
            .await?;
        put_file(conn, job_id, path, source).await?;
    }
    Ok(())
}

impl Store {
    /// Stores files of a job (`(path in job_files, local file)`), replacing
    /// any earlier version, in one transaction.
    pub async fn put_job_files(&self, job_id: &str, files: &[(String, &Path)]) -> StoreResult<()> {
        let mut tx = self.begin_write(self.pool()).await?;
        replace_files(&mut tx, job_id, files).await?;
        tx.commit().await?;
        Ok(())
    }

    /// Paths of a job's stored files starting with `prefix`, sorted, with
    /// their sizes in bytes.
    pub async fn job_files(&self, job_id: &str, prefix: &str) -> StoreResult<Vec<(String, i64)>> {
        let rows = sqlx::query(
            "SELECT path, CAST(SUM(LENGTH(data)) AS BIGINT) AS size FROM job_files
             WHERE job_id = $1 AND SUBSTR(path, 1, CAST($2 AS INTEGER)) = $3
             GROUP BY path ORDER BY path",
        )
        .bind(job_id)
        .bind(prefix.len() as i64)
        .bind(prefix)
        .fetch_all(self.pool())
        .await?;
        rows.iter()
            .map(|r| Ok((r.try_get("path")?, r.try_get("size")?)))
            .collect()
    }

    /// Number of parts of a stored file (0: no such file).
    pub async fn job_file_parts(&self, job_id: &str, path: &str) -> StoreResult<i64> {
        let row =
            sqlx::query("SELECT COUNT(*) AS n FROM job_files WHERE job_id = $1 AND path = $2")
                .bind(job_id)
                .bind(path)
                .fetch_one(self.pool())
                .await?;
        Ok(row.try_get("n")?)
    }

    /// One part of a stored file.
    pub async fn job_file_part(&self, job_id: &str, path: &str, part: i64) -> StoreResult<Vec<u8>> {
        let row =
            sqlx::query("SELECT data FROM job_files WHERE job_id = $1 AND path = $2 AND part = $3")
                .bind(job_id)
                .bind(path)
                .bind(part)
                .fetch_optional(self.pool())
                .await?;
        let row = row.ok_or_else(|| {
            StoreError::Corrupt(format!("job {job_id}: part {part} of {path} is missing"))
        })?;
        Ok(row.try_get("data")?)
    }

    /// Copies a stored file to `dest` (created or truncated).
    pub async fn read_job_file_to(&self, job_id: &str, path: &str, dest: &Path) -> StoreResult<()> {
        use tokio::io::AsyncWriteExt;
        let parts = self.job_file_parts(job_id, path).await?;
        let mut out = tokio::fs::File::create(dest).await?;
        for part in 0..parts {
            out.write_all(&self.job_file_part(job_id, path, part).await?)
                .await?;
        }
        out.flush().await?;
        Ok(())
    }

    /// The stored tiles of a job, `(bucket index, encoded tile)`.
    pub async fn tiles_of(&self, job_id: &str) -> StoreResult<Vec<(i64, Vec<u8>)>> {
        let rows = sqlx::query("SELECT idx, data FROM tiles WHERE job_id = $1 ORDER BY idx")
            .bind(job_id)
            .fetch_all(self.pool())
            .await?;
        rows.iter()
            .map(|r| Ok((r.try_get("idx")?, r.try_get("data")?)))
            .collect()
    }

    /// Stores the final images and marks the job completed, in one
    /// transaction, only while `owner` holds the assembly claim. False: the
    /// claim was lost (nothing is stored).
    pub async fn complete_job_with_files(
        &self,
        id: &str,
        owner: &str,
        now: i64,
        files: &[(String, &Path)],
    ) -> StoreResult<bool> {
        let mut tx = self.begin_write(self.pool()).await?;
        let mine = sqlx::query(
            "UPDATE jobs SET status = 'completed', finished_at = $3, assembler = NULL,
                 assemble_expires = NULL
             WHERE id = $1 AND status = 'rendering' AND assembler = $2",
        )
        .bind(id)
        .bind(owner)
        .bind(now)
        .execute(&mut *tx)
        .await?
        .rows_affected()
            > 0;
        if !mine {
            tx.rollback().await?;
            return Ok(false);
        }
        replace_files(&mut tx, id, files).await?;
        tx.commit().await?;
        Ok(true)
    }
}
