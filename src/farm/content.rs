//! Content-addressed assets on the farm side: where a blob's bytes live and
//! how a submission's files become blobs.
//!
//! - File storage (SQLite, one process): `DATA/blobs/AB/ABCD…` holds each
//!   blob once; a job's scene folder holds hard links to it, so 240 frames
//!   or two jobs sharing a 50 MB include use its bytes once on disk and a
//!   job's folder stays a plain folder the parser and renderer read. A blob
//!   row exists only while its file does: both change under
//!   `FarmShared::blob_lock`, files first on the way in, rows first on the
//!   way out.
//! - Database storage (PostgreSQL): the bytes are `blob_parts` rows, stored
//!   in the transaction that records the first job (or the `PUT`) using them.
use super::{Farm, FarmError, Storage};
use crate::store::JobBlob;
use sha2::{Digest, Sha256};
use std::io::Read;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// Blobs put by clients and not used by any job are removed after this.
pub const UNUSED_BLOB_TTL: Duration = Duration::from_secs(3600);

/// Lowercase hex of a digest.
pub fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// SHA-256 (lowercase hex) and size of the file at `path`, read in 256 KiB
/// pieces.
pub fn hash_file(path: &Path) -> std::io::Result<(String, u64)> {
    let mut file = std::fs::File::open(path)?;
    let mut hasher = Sha256::new();
    let mut buf = vec![0u8; 256 * 1024];
    let mut size = 0u64;
    loop {
        let n = match file.read(&mut buf) {
            Ok(0) => break,
            Ok(n) => n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(e),
        };
        hasher.update(&buf[..n]);
        size += n as u64;
    }
    Ok((hex(&hasher.finalize()), size))
}

/// A hard link from `from` to `to`, or a copy where links fail (a file
/// system without them).
fn link_or_copy(from: &Path, to: &Path) -> std::io::Result<()> {
    match std::fs::hard_link(from, to) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Err(e),
        Err(_) => std::fs::copy(from, to).map(|_| ()),
    }
}

/// One file of a submission: its path in the scene folder and, for a file
/// sent as a reference, the blob it names (already in place).
pub(crate) struct SubmittedFile {
    pub rel: String,
    pub path: PathBuf,
    pub reference: Option<(String, u64)>,
}

impl Farm {
    /// Where blob `sha256`'s file lives with file storage.
    pub fn blob_path(&self, sha256: &str) -> PathBuf {
        let dir = &sha256[..2.min(sha256.len())];
        self.blob_root().join(dir).join(sha256)
    }

    fn blob_root(&self) -> PathBuf {
        self.shared.config.data_dir.join("blobs")
    }

    /// Where `PUT /v1/blobs` bodies are spooled before they are verified.
    pub fn blob_incoming_dir(&self) -> PathBuf {
        self.blob_root().join("incoming")
    }

    /// The stored size of blob `sha256`, if this server has it.
    pub async fn blob_size(&self, sha256: &str) -> Result<Option<i64>, FarmError> {
        Ok(self.store().blob(sha256).await?.map(|b| b.size))
    }

    /// Bytes of blobs put by clients that no job uses yet.
    pub async fn unused_blob_bytes(&self) -> Result<i64, FarmError> {
        Ok(self.store().unused_blob_bytes().await?)
    }

    /// Takes the verified upload at `temp` (under [`Farm::blob_incoming_dir`])
    /// as blob `sha256` of `size` bytes. An existing blob is kept and
    /// `temp` dropped. Also sweeps blobs put long ago that no job used.
    pub async fn adopt_blob(&self, sha256: &str, temp: &Path, size: u64) -> Result<(), FarmError> {
        self.sweep_unused_blobs().await?;
        let now = crate::store::now_ms();
        let size = i64::try_from(size).unwrap_or(i64::MAX);
        self.shared.metrics.blob_bytes_received.inc_by(size as u64);
        match self.storage() {
            Storage::Files => {
                let _held = self.shared.blob_lock.lock().await;
                let dest = self.blob_path(sha256);
                let temp = temp.to_path_buf();
                tokio::task::spawn_blocking(move || -> std::io::Result<()> {
                    if dest.is_file() {
                        return std::fs::remove_file(&temp);
                    }
                    if let Some(parent) = dest.parent() {
                        std::fs::create_dir_all(parent)?;
                    }
                    std::fs::rename(&temp, &dest)?;
                    std::fs::File::open(&dest)?.sync_all()
                })
                .await
                .map_err(|e| FarmError::Pool(e.to_string()))??;
                self.store().put_blob(sha256, size, None, now).await?;
            }
            Storage::Database => {
                let stored = self.store().put_blob(sha256, size, Some(temp), now).await;
                let _ = tokio::fs::remove_file(temp).await;
                stored?;
            }
        }
        Ok(())
    }

    /// Removes blobs put before [`UNUSED_BLOB_TTL`] that no job used, and
    /// spooled bodies as old (left by a crash).
    async fn sweep_unused_blobs(&self) -> Result<(), FarmError> {
        let ttl = UNUSED_BLOB_TTL.as_millis() as i64;
        let before = crate::store::now_ms() - ttl;
        let _held = match self.storage() {
            Storage::Files => Some(self.shared.blob_lock.lock().await),
            Storage::Database => None,
        };
        let removed = self.store().sweep_unused_blobs(before).await?;
        self.remove_blob_files(&removed).await;
        let incoming = self.blob_incoming_dir();
        let _ = tokio::task::spawn_blocking(move || {
            for entry in std::fs::read_dir(&incoming).into_iter().flatten().flatten() {
                let old = entry
                    .metadata()
                    .and_then(|m| m.modified())
                    .ok()
                    .and_then(|t| t.elapsed().ok())
                    .is_some_and(|age| age > UNUSED_BLOB_TTL);
                if old {
                    let _ = std::fs::remove_file(entry.path());
                }
            }
        })
        .await;
        Ok(())
    }

    /// File storage: deletes the files of removed blobs (their rows are gone).
    async fn remove_blob_files(&self, removed: &[String]) {
        if self.storage() != Storage::Files || removed.is_empty() {
            return;
        }
        let paths: Vec<PathBuf> = removed.iter().map(|s| self.blob_path(s)).collect();
        let _ = tokio::task::spawn_blocking(move || {
            for path in paths {
                if let Err(e) = std::fs::remove_file(&path) {
                    if e.kind() != std::io::ErrorKind::NotFound {
                        tracing::warn!(path = %path.display(), error = %e, "removing a blob");
                    }
                }
            }
        })
        .await;
        tracing::info!(blobs = removed.len(), "removed blobs no job uses");
    }

    /// Puts blob `sha256`'s bytes at `dest` (a file a submission names by
    /// reference). `Ok(None)`: this server has no such blob.
    pub(crate) async fn materialize_blob(
        &self,
        sha256: &str,
        dest: &Path,
    ) -> Result<Option<u64>, FarmError> {
        match self.storage() {
            Storage::Files => {
                let _held = self.shared.blob_lock.lock().await;
                let Some(blob) = self.store().blob(sha256).await? else {
                    return Ok(None);
                };
                let (from, to) = (self.blob_path(sha256), dest.to_path_buf());
                let linked = tokio::task::spawn_blocking(move || link_or_copy(&from, &to))
                    .await
                    .map_err(|e| FarmError::Pool(e.to_string()))?;
                match linked {
                    Ok(()) => Ok(Some(blob.size as u64)),
                    // The row without its file: treated as missing.
                    Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
                    Err(e) => Err(e.into()),
                }
            }
            Storage::Database => {
                let Some(blob) = self.store().blob(sha256).await? else {
                    return Ok(None);
                };
                if self.store().read_blob_to(sha256, dest).await? {
                    Ok(Some(blob.size as u64))
                } else {
                    Ok(None)
                }
            }
        }
    }

    /// Hashes the files of a submission sent whole (references are known)
    /// and counts their bytes as received.
    pub(crate) async fn blobs_of(
        &self,
        files: Vec<SubmittedFile>,
    ) -> Result<Vec<(SubmittedFile, String, u64)>, FarmError> {
        let hashed = tokio::task::spawn_blocking(move || {
            files
                .into_iter()
                .map(|f| {
                    let (sha, size) = match &f.reference {
                        Some((sha, size)) => (sha.clone(), *size),
                        None => hash_file(&f.path)?,
                    };
                    Ok((f, sha, size))
                })
                .collect::<std::io::Result<Vec<_>>>()
        })
        .await
        .map_err(|e| FarmError::Pool(e.to_string()))??;
        let sent: u64 = hashed
            .iter()
            .filter(|(f, _, _)| f.reference.is_none())
            .map(|(_, _, size)| *size)
            .sum();
        self.shared.metrics.blob_bytes_received.inc_by(sent);
        Ok(hashed)
    }

    /// Records a new job whose scene folder holds `files`: with file storage
    /// each file is made the blob's hard link (or the blob's first copy),
    /// all under the blob lock together with the job's insertion. `None`
    /// (nothing recorded, no blob left behind) when `owner`'s active-jobs
    /// quota is full.
    pub(crate) async fn insert_job_with_blobs(
        &self,
        mut job: crate::store::NewJob,
        files: Vec<(SubmittedFile, String, u64)>,
        owner: &crate::store::JobOwner,
    ) -> Result<Option<crate::store::JobRecord>, FarmError> {
        job.blobs = files
            .iter()
            .map(|(f, sha, size)| JobBlob {
                path: f.rel.clone(),
                sha256: sha.clone(),
                size: i64::try_from(*size).unwrap_or(i64::MAX),
                source: (self.storage() == Storage::Database).then(|| f.path.clone()),
            })
            .collect();
        if self.storage() == Storage::Database {
            return Ok(self.store().insert_job_as(&job, owner).await?);
        }
        let _held = self.shared.blob_lock.lock().await;
        let placed: Vec<(PathBuf, PathBuf, bool)> = files
            .iter()
            .map(|(f, sha, _)| (f.path.clone(), self.blob_path(sha), f.reference.is_some()))
            .collect();
        let created = tokio::task::spawn_blocking(move || -> std::io::Result<Vec<PathBuf>> {
            let mut created = Vec::new();
            for (file, blob, _reference) in placed {
                if blob.is_file() {
                    // Already stored: the job's copy becomes a link to it
                    // (a reference is one already).
                    if !same_file(&file, &blob) {
                        let temp = file.with_file_name(format!(
                            ".sunfarm-link-{}",
                            uuid::Uuid::now_v7().simple()
                        ));
                        link_or_copy(&blob, &temp)?;
                        std::fs::rename(&temp, &file)?;
                    }
                } else {
                    // The first copy (or a reference whose blob was removed
                    // meanwhile: its link in the job folder still has the bytes).
                    if let Some(parent) = blob.parent() {
                        std::fs::create_dir_all(parent)?;
                    }
                    link_or_copy(&file, &blob)?;
                    created.push(blob);
                }
            }
            Ok(created)
        })
        .await
        .map_err(|e| FarmError::Pool(e.to_string()))??;
        let inserted = self.store().insert_job_as(&job, owner).await?;
        if inserted.is_none() {
            // Refused by the quota: the blobs first stored for it have no row.
            for blob in created {
                let _ = std::fs::remove_file(blob);
            }
        }
        Ok(inserted)
    }

    /// Deletes a job's rows, and the blobs only it used (rows, then files).
    pub(crate) async fn delete_job_rows(&self, id: &str) -> Result<bool, FarmError> {
        let _held = match self.storage() {
            Storage::Files => Some(self.shared.blob_lock.lock().await),
            Storage::Database => None,
        };
        let (existed, removed) = self.store().delete_job_and_blobs(id).await?;
        self.remove_blob_files(&removed).await;
        Ok(existed)
    }
}

#[cfg(unix)]
fn same_file(a: &Path, b: &Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    match (std::fs::metadata(a), std::fs::metadata(b)) {
        (Ok(a), Ok(b)) => a.dev() == b.dev() && a.ino() == b.ino(),
        _ => false,
    }
}

#[cfg(not(unix))]
fn same_file(_a: &Path, _b: &Path) -> bool {
    false
}

#[cfg(test)]
mod tests {
    #[test]
    fn hashes_are_lowercase_hex_sha256() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("abc");
        std::fs::write(&path, b"abc").unwrap();
        let (sha, size) = super::hash_file(&path).unwrap();
        assert_eq!(
            sha,
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
        assert_eq!(size, 3);
        assert!(crate::store::is_sha256(&sha));
    }
}
