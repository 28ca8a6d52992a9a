//! Start-up recovery after a clean stop or a crash: leases of an earlier
//! run go back to the queue, and job folders the database does not list are
//! set aside, never deleted unasked.
//!
//! With file storage the job folders hold the only copy of uploads, tiles
//! and images, so a folder without a job row is moved to `DATA/orphans/`
//! (a crash during submit or delete leaves one; so does a database file
//! restored from an older copy). A database that lists no job at all while
//! folders hold rendered output looks replaced: the farm refuses to start
//! until the operator says what to do (`--adopt-orphans` or
//! `--discard-orphans`). With PostgreSQL the folders are only this
//! process's cache of the shared database and are cleared as before.
use super::{remove_dir_if_exists, Farm, FarmError, OrphanPolicy, Storage};
use std::collections::HashSet;
use std::fs::File;
use std::io;
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum RecoveryError {
    #[error(
        "the database lists no jobs, but {} holds {count} job folder(s) with rendered \
         output (e.g. {example}): the database looks replaced or restored from an older copy. \
         Refusing to start so that nothing is lost. Start with --adopt-orphans to move the \
         folders to {} and continue, or with --discard-orphans to delete them",
        .jobs_dir.display(),
        .orphans_dir.display()
    )]
    DatabaseReplaced {
        jobs_dir: PathBuf,
        orphans_dir: PathBuf,
        count: usize,
        example: String,
    },
    #[error("moving orphan job folder {} to {}: {source}", .from.display(), .to.display())]
    Move {
        from: PathBuf,
        to: PathBuf,
        source: io::Error,
    },
    #[error("{}: {source}", .path.display())]
    Io { path: PathBuf, source: io::Error },
}

fn at(path: &Path) -> impl FnOnce(io::Error) -> RecoveryError + '_ {
    move |source| RecoveryError::Io {
        path: path.to_path_buf(),
        source,
    }
}

impl Farm {
    /// Startup recovery after a clean stop or a crash.
    pub(super) async fn recover(&self, name: &str) -> Result<(), FarmError> {
        let store = self.store();
        let now = crate::store::now_ms();
        let me = &self.shared.worker_id;
        debug_assert_eq!(name, self.shared.registry.name);
        self.register_self(now).await?;
        let mine = store.release_leases_of(me).await?;
        let expired = store.reclaim_expired_leases(now).await?;
        if mine + expired > 0 {
            tracing::info!(
                own = mine,
                expired,
                "returned bucket leases of an earlier run to the queue"
            );
        }
        let known: HashSet<String> = store.job_ids().await?.into_iter().collect();
        let data_dir = &self.shared.config.data_dir;
        let jobs_dir = data_dir.join("jobs");
        let folders = job_folders(&jobs_dir)?;
        match self.storage() {
            Storage::Files => {
                let unknown: Vec<(String, PathBuf)> = folders
                    .into_iter()
                    .filter(|(id, _)| !known.contains(id))
                    .collect();
                settle_orphans(
                    data_dir,
                    self.shared.config.orphans,
                    known.is_empty(),
                    unknown,
                )?;
            }
            Storage::Database => {
                // Each process's own cache: files of unknown or ended jobs go.
                for (id, path) in folders {
                    let active = known.contains(&id)
                        && store
                            .job(&id)
                            .await?
                            .is_some_and(|j| !j.status.is_terminal());
                    if !active {
                        tracing::info!(folder = %id, "removing cached job folder without an active job");
                        remove_dir_if_exists(&path)?;
                    }
                }
            }
        }
        Ok(())
    }
}

/// The folders under `jobs_dir`, by name.
fn job_folders(jobs_dir: &Path) -> Result<Vec<(String, PathBuf)>, RecoveryError> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir(jobs_dir).map_err(at(jobs_dir))? {
        let entry = entry.map_err(at(jobs_dir))?;
        let name = entry.file_name().to_string_lossy().into_owned();
        out.push((name, entry.path()));
    }
    out.sort();
    Ok(out)
}

/// Whether a job folder holds rendered work (a tile or a final image), as
/// opposed to only an upload that a crash cut short.
fn has_output(dir: &Path) -> bool {
    if dir.join("image.exr").exists() || dir.join("image.png").exists() {
        return true;
    }
    std::fs::read_dir(dir.join("tiles")).is_ok_and(|entries| {
        entries
            .filter_map(Result::ok)
            .any(|e| e.file_name().to_string_lossy().ends_with(".tile"))
    })
}

/// Moves, deletes or refuses to touch the job folders without a job row.
/// Blocking file I/O, run once at start-up.
fn settle_orphans(
    data_dir: &Path,
    policy: OrphanPolicy,
    database_empty: bool,
    unknown: Vec<(String, PathBuf)>,
) -> Result<(), RecoveryError> {
    let orphans_dir = data_dir.join("orphans");
    if policy == OrphanPolicy::Keep && database_empty {
        let rendered: Vec<&(String, PathBuf)> =
            unknown.iter().filter(|(_, p)| has_output(p)).collect();
        if let Some((example, _)) = rendered.first() {
            return Err(RecoveryError::DatabaseReplaced {
                jobs_dir: data_dir.join("jobs"),
                orphans_dir,
                count: rendered.len(),
                example: example.clone(),
            });
        }
    }
    if unknown.is_empty() {
        return Ok(());
    }
    if policy == OrphanPolicy::Discard {
        for (id, path) in &unknown {
            tracing::warn!(folder = %id, "deleting job folder the database does not list (--discard-orphans)");
            remove_dir_if_exists(path).map_err(at(path))?;
        }
        return Ok(());
    }
    std::fs::create_dir_all(&orphans_dir).map_err(at(&orphans_dir))?;
    for (id, path) in &unknown {
        let to = free_name(&orphans_dir, id);
        std::fs::rename(path, &to).map_err(|source| RecoveryError::Move {
            from: path.clone(),
            to: to.clone(),
            source,
        })?;
        tracing::warn!(
            folder = %id,
            moved_to = %to.display(),
            "job folder the database does not list moved aside"
        );
    }
    // The moves survive a power cut only once both folders are synced.
    for dir in [orphans_dir, data_dir.join("jobs")] {
        File::open(&dir)
            .and_then(|d| d.sync_all())
            .map_err(at(&dir))?;
    }
    Ok(())
}

/// `dir/name`, or `dir/name.N` for the first N that does not exist yet
/// (a folder orphaned twice keeps both copies).
fn free_name(dir: &Path, name: &str) -> PathBuf {
    let first = dir.join(name);
    if !first.exists() {
        return first;
    }
    (1u64..)
        .map(|n| dir.join(format!("{name}.{n}")))
        .find(|p| !p.exists())
        .expect("some suffix is free")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn folder(root: &Path, id: &str, tile: bool) -> (String, PathBuf) {
        let dir = root.join("jobs").join(id);
        std::fs::create_dir_all(dir.join("tiles")).unwrap();
        std::fs::create_dir_all(dir.join("scene")).unwrap();
        std::fs::write(dir.join("scene/a.sc"), "image {}").unwrap();
        if tile {
            std::fs::write(dir.join("tiles/000000.tile"), "x").unwrap();
        }
        (id.to_string(), dir)
    }

    #[test]
    fn empty_database_with_rendered_folders_refuses_unless_told() {
        let data = tempfile::tempdir().unwrap();
        let d = data.path();
        let unknown = vec![folder(d, "a", true), folder(d, "b", false)];
        let err = settle_orphans(d, OrphanPolicy::Keep, true, unknown.clone()).unwrap_err();
        let msg = err.to_string();
        assert!(
            msg.contains("1 job folder(s)") && msg.contains("e.g. a"),
            "{msg}"
        );
        assert!(msg.contains("--adopt-orphans") && msg.contains("--discard-orphans"));
        assert!(d.join("jobs/a/tiles/000000.tile").exists());
        assert!(d.join("jobs/b").exists());

        settle_orphans(d, OrphanPolicy::Adopt, true, unknown).unwrap();
        assert!(d.join("orphans/a/tiles/000000.tile").exists());
        assert!(d.join("orphans/b/scene/a.sc").exists());
        assert_eq!(std::fs::read_dir(d.join("jobs")).unwrap().count(), 0);

        // Orphaned again under the same name: both copies are kept.
        let again = vec![folder(d, "a", true)];
        settle_orphans(d, OrphanPolicy::Adopt, true, again).unwrap();
        assert!(d.join("orphans/a.1/tiles/000000.tile").exists());

        let doomed = vec![folder(d, "c", true)];
        settle_orphans(d, OrphanPolicy::Discard, true, doomed).unwrap();
        assert!(!d.join("jobs/c").exists());
        assert!(!d.join("orphans/c").exists());
    }

    #[test]
    fn unknown_folders_beside_known_jobs_are_moved_not_deleted() {
        let data = tempfile::tempdir().unwrap();
        let d = data.path();
        folder(d, "known", true);
        let unknown = vec![folder(d, "stray", true)];
        settle_orphans(d, OrphanPolicy::Keep, false, unknown).unwrap();
        assert!(d.join("jobs/known/tiles/000000.tile").exists());
        assert!(d.join("orphans/stray/tiles/000000.tile").exists());
        assert!(!d.join("jobs/stray").exists());
        // An empty database with only a cut-short upload starts fine.
        let upload = vec![folder(d, "upload", false)];
        settle_orphans(d, OrphanPolicy::Keep, true, upload).unwrap();
        assert!(d.join("orphans/upload/scene/a.sc").exists());
    }
}
