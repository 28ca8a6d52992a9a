//! Where job files, tiles and final images live. The scheduler, the API and
//! assembly call these functions; only here do the two kinds differ.
//!
//! - [`Storage::Files`] (SQLite, one process): everything under
//!   `DATA/jobs/ID/`, tiles as files committed inside the bucket's
//!   transaction.
//! - [`Storage::Database`] (PostgreSQL, many processes): the `job_files` and
//!   `tiles` tables of the shared database, so no shared volume is needed
//!   and a tile is stored in the same transaction that checks its lease.
//!   `DATA/jobs/ID/` is then a per-process cache: the scene is fetched there
//!   once per job (the parser reads files), final images are written there
//!   before they are stored.
use super::faults::FaultPoint;
use super::tiles;
use super::{Farm, FarmError, JobPaths};
use crate::image_io::ExrMetadata;
use crate::render::Film;
use crate::store::blobs::{EXR_CAMERA_FILE, RESULT_PREFIX, SCENE_PREFIX};
use crate::store::{
    BucketClaim, BucketDone, BucketRecord, CompleteOutcome, JobRecord, StoreResult,
};
use futures_util::stream::{BoxStream, StreamExt};
use std::path::{Path, PathBuf};

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Storage {
    /// Files under the data folder.
    Files,
    /// Tables of the (shared) database.
    Database,
}

/// A rendered tile, ready to be recorded with its bucket.
pub(crate) enum StagedTile {
    /// Written and fsynced under a temporary name (by the render process),
    /// renamed into place when the bucket is recorded.
    File { temp: PathBuf, path: PathBuf },
    /// Encoded, stored by the recording transaction.
    Bytes(Vec<u8>),
}

impl StagedTile {
    /// Drops a tile that is not recorded.
    pub(crate) fn discard(&self) {
        if let StagedTile::File { temp, .. } = self {
            let _ = std::fs::remove_file(temp);
        }
    }
}

/// The stored result images.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ResultImage {
    Exr,
    Png,
}

impl ResultImage {
    fn file_name(self) -> &'static str {
        match self {
            ResultImage::Exr => "image.exr",
            ResultImage::Png => "image.png",
        }
    }
}

/// A result image being read: its size and its bytes in chunks.
pub struct ResultStream {
    pub len: Option<u64>,
    pub chunks: BoxStream<'static, std::io::Result<Vec<u8>>>,
}

impl Farm {
    pub fn storage(&self) -> Storage {
        self.shared.storage
    }

    /// Records a rendered bucket and its tile while this process holds the lease.
    pub(crate) async fn record_tile(
        &self,
        claim: &BucketClaim,
        tile: &StagedTile,
        rays: i64,
        render_ms: i64,
    ) -> StoreResult<CompleteOutcome> {
        let mut done = BucketDone {
            job_id: &claim.job_id,
            idx: claim.idx,
            owner: &self.shared.worker_id,
            rays,
            render_ms,
            now: crate::store::now_ms(),
            tile: None,
        };
        let faults = self.shared.config.io_faults.as_deref();
        match tile {
            StagedTile::File { temp, path } => {
                self.store()
                    .complete_bucket(&done, || {
                        super::faults::check(faults, FaultPoint::TileCommit)?;
                        tiles::commit(temp, path)
                    })
                    .await
            }
            StagedTile::Bytes(bytes) => {
                super::faults::check(faults, FaultPoint::TileCommit)?;
                done.tile = Some(bytes);
                self.store().complete_bucket(&done, || Ok(())).await
            }
        }
    }

    /// A film of every finished tile of a job (the rest transparent black).
    pub async fn film_of(&self, job: &JobRecord, buckets: &[BucketRecord]) -> Result<Film, String> {
        self.film_from_storage(job, buckets)
            .await
            .map_err(|e| format!("reading tiles: {e}"))
    }

    /// [`Farm::film_of`] with the error kept (assembly tells transient
    /// faults from damaged tiles).
    pub(crate) async fn film_from_storage(
        &self,
        job: &JobRecord,
        buckets: &[BucketRecord],
    ) -> Result<Film, FarmError> {
        let (w, h) = (job.width as u32, job.height as u32);
        self.film_of_buckets(&job.id, w, h, buckets).await
    }

    /// A `w`×`h` film of the finished ones of `buckets` (a whole job, or one
    /// frame of a sequence).
    pub(crate) async fn film_of_buckets(
        &self,
        id: &str,
        w: u32,
        h: u32,
        buckets: &[BucketRecord],
    ) -> Result<Film, FarmError> {
        let pool_gone = |e: tokio::task::JoinError| FarmError::Pool(e.to_string());
        match self.storage() {
            Storage::Files => {
                let paths = self.job_paths(id);
                let buckets = buckets.to_vec();
                let film = tokio::task::spawn_blocking(move || {
                    super::film_from_tiles(&paths, w, h, &buckets)
                })
                .await
                .map_err(pool_gone)??;
                Ok(film)
            }
            Storage::Database => {
                let from = buckets.iter().map(|b| b.idx).min().unwrap_or(0);
                let to = buckets.iter().map(|b| b.idx + 1).max().unwrap_or(0);
                let stored = self.store().tiles_between(id, from, to).await?;
                let done: std::collections::HashSet<i64> = buckets
                    .iter()
                    .filter(|b| b.is_done())
                    .map(|b| b.idx)
                    .collect();
                tokio::task::spawn_blocking(move || {
                    let mut film = Film::new(w, h);
                    for (idx, bytes) in stored.iter().filter(|(i, _)| done.contains(i)) {
                        let tile = tiles::decode(bytes).map_err(|e| {
                            std::io::Error::new(
                                std::io::ErrorKind::InvalidData,
                                format!("tile {idx} of the job: {e}"),
                            )
                        })?;
                        film.put(&tile);
                    }
                    Ok(film)
                })
                .await
                .map_err(pool_gone)?
            }
        }
    }

    /// Marks a job completed after its images were written to its folder,
    /// storing them first with database storage. False: this process no
    /// longer holds the assembly claim.
    /// A sequence's images are stored frame by frame ([`Farm::store_frame`]).
    pub(crate) async fn store_results(
        &self,
        id: &str,
        owner: &str,
        sequence: bool,
    ) -> StoreResult<bool> {
        let now = crate::store::now_ms();
        match self.storage() {
            Storage::Files => self.store().complete_job(id, owner, now).await,
            Storage::Database if sequence => self.store().complete_job(id, owner, now).await,
            Storage::Database => {
                let paths = self.job_paths(id);
                let (exr, png) = (paths.image_exr(), paths.image_png());
                let files = [
                    (format!("{RESULT_PREFIX}image.exr"), exr.as_path()),
                    (format!("{RESULT_PREFIX}image.png"), png.as_path()),
                ];
                self.store()
                    .complete_job_with_files(id, owner, now, &files)
                    .await
            }
        }
    }

    /// Marks an assembled frame done after its images were written to its
    /// folder, storing them first with database storage. False: this
    /// process no longer holds the frame's assembly claim.
    pub(crate) async fn store_frame(&self, id: &str, frame: i64, owner: &str) -> StoreResult<bool> {
        let now = crate::store::now_ms();
        let paths = self.job_paths(id).frame(frame);
        let (exr, png) = (paths.image_exr(), paths.image_png());
        let stored;
        let files: &[(String, &Path)] = match self.storage() {
            Storage::Files => &[],
            Storage::Database => {
                stored = [
                    (frame_result_path(frame, "image.exr"), exr.as_path()),
                    (frame_result_path(frame, "image.png"), png.as_path()),
                ];
                &stored
            }
        };
        self.store()
            .complete_frame(id, frame, owner, now, files)
            .await
    }

    /// Opens a completed job's result image.
    pub async fn open_result(
        &self,
        id: &str,
        image: ResultImage,
    ) -> Result<ResultStream, FarmError> {
        match self.storage() {
            Storage::Files => {
                let path = self.job_paths(id).dir.join(image.file_name());
                let file = tokio::fs::File::open(&path).await.map_err(|e| {
                    std::io::Error::new(e.kind(), format!("opening {}: {e}", path.display()))
                })?;
                let len = file.metadata().await.map(|m| m.len()).ok();
                let chunks = tokio_util::io::ReaderStream::new(file)
                    .map(|r| r.map(|b| b.to_vec()))
                    .boxed();
                Ok(ResultStream { len, chunks })
            }
            Storage::Database => {
                let store = self.store().clone();
                let path = format!("{RESULT_PREFIX}{}", image.file_name());
                let files = store.job_files(id, &path).await?;
                let len = files
                    .iter()
                    .find(|(p, _)| *p == path)
                    .map(|(_, size)| *size as u64);
                let parts = store.job_file_parts(id, &path).await?;
                let id = id.to_string();
                // One part (at most 4 MiB) in memory at a time.
                let chunks = futures_util::stream::iter(0..parts)
                    .then(move |part| {
                        let (store, id, path) = (store.clone(), id.clone(), path.clone());
                        async move {
                            store
                                .job_file_part(&id, &path, part)
                                .await
                                .map_err(std::io::Error::other)
                        }
                    })
                    .boxed();
                Ok(ResultStream { len, chunks })
            }
        }
    }

    /// The local path of a job's scene file, fetching the scene and its
    /// assets from the database first if this process has no copy.
    pub(crate) async fn local_scene(&self, id: &str, scene_file: &str) -> Result<PathBuf, String> {
        let paths = self.job_paths(id);
        let scene_dir = paths.scene_dir();
        if self.storage() == Storage::Files || scene_dir.is_dir() {
            return Ok(scene_dir.join(scene_file));
        }
        self.fetch_scene(id, &paths)
            .await
            .map_err(|e| format!("fetching the scene: {e}"))?;
        Ok(scene_dir.join(scene_file))
    }

    /// Downloads a job's scene folder into a temporary folder beside its
    /// place, then renames it into place (so a half-fetched scene is never used).
    async fn fetch_scene(&self, id: &str, paths: &JobPaths) -> Result<(), FarmError> {
        let store = self.store();
        // Jobs submitted before blobs keep their scene in `job_files`.
        let files = store.job_files(id, SCENE_PREFIX).await?;
        let blobs = store.job_blob_files(id).await?;
        tokio::fs::create_dir_all(&paths.dir).await?;
        let temp = paths
            .dir
            .join(format!("scene.part-{}", uuid::Uuid::now_v7().simple()));
        let fetched: Result<(), FarmError> = async {
            for (path, _) in &files {
                let rel = path.strip_prefix(SCENE_PREFIX).unwrap_or(path);
                // Stored paths were sanitised at upload; check again anyway.
                let rel = super::sanitize_asset_path(rel)
                    .map_err(|e| FarmError::Pool(format!("stored file: {e}")))?;
                let dest = temp.join(&rel);
                if let Some(parent) = dest.parent() {
                    tokio::fs::create_dir_all(parent).await?;
                }
                store.read_job_file_to(id, path, &dest).await?;
            }
            for (path, sha, _) in &blobs {
                let rel = super::sanitize_asset_path(path)
                    .map_err(|e| FarmError::Pool(format!("stored file: {e}")))?;
                let dest = temp.join(&rel);
                if let Some(parent) = dest.parent() {
                    tokio::fs::create_dir_all(parent).await?;
                }
                if !store.read_blob_to(sha, &dest).await? {
                    return Err(FarmError::Pool(format!("blob {sha} of {path} is missing")));
                }
            }
            Ok(())
        }
        .await;
        if let Err(e) = fetched {
            let _ = tokio::fs::remove_dir_all(&temp).await;
            return Err(e);
        }
        tracing::info!(job = %id, files = files.len() + blobs.len(), "fetched the job's scene");
        if tokio::fs::rename(&temp, paths.scene_dir()).await.is_err() {
            // Another task of this process fetched it first.
            let _ = tokio::fs::remove_dir_all(&temp).await;
        }
        Ok(())
    }

    /// Files to store with a new job in `job_files` (database storage): the
    /// camera for the EXR header. Its scene files are blobs
    /// ([`super::content`]).
    pub(crate) fn files_to_store(&self, id: &str) -> std::io::Result<Vec<(String, PathBuf)>> {
        if self.storage() == Storage::Files {
            return Ok(Vec::new());
        }
        let mut out = Vec::new();
        let camera = self.job_paths(id).exr_camera();
        if camera.is_file() {
            out.push((EXR_CAMERA_FILE.to_string(), camera));
        }
        Ok(out)
    }

    /// The header of a job's final EXR: its name, scene, camera (from the
    /// job folder, or the database when this process has no copy; left out
    /// when neither has it, as for jobs submitted before it was stored),
    /// the time it rendered (first bucket to now) and now.
    pub(crate) async fn exr_metadata(&self, job: &JobRecord) -> ExrMetadata {
        let local = self.job_paths(&job.id).exr_camera();
        let bytes = match tokio::fs::read(&local).await {
            Ok(b) => Some(b),
            Err(_) if self.storage() == Storage::Database => self.stored_exr_camera(&job.id).await,
            Err(_) => None,
        };
        let camera = bytes.and_then(|b| match serde_json::from_slice(&b) {
            Ok(c) => Some(c),
            Err(e) => {
                tracing::warn!(job = %job.id, error = %e, "unreadable EXR camera; left out of the header");
                None
            }
        });
        let now = crate::store::now_ms();
        let render_seconds = match job.started_at {
            Some(start) => (now - start).max(0) as f64 / 1000.0,
            None => job.render_ms as f64 / 1000.0,
        };
        ExrMetadata {
            owner: Some(job.name.clone()),
            scene: Some(job.scene_file.clone()),
            render_seconds: Some(render_seconds),
            finished: Some(std::time::SystemTime::now()),
            camera,
        }
    }

    async fn stored_exr_camera(&self, id: &str) -> Option<Vec<u8>> {
        let store = self.store();
        match store.job_file_parts(id, EXR_CAMERA_FILE).await {
            Ok(0) => None,
            Ok(_) => store.job_file_part(id, EXR_CAMERA_FILE, 0).await.ok(),
            Err(e) => {
                tracing::warn!(job = %id, error = %e, "reading the EXR camera failed; left out of the header");
                None
            }
        }
    }

    /// With database storage, forgets this process's copy of a job's files.
    pub(crate) fn forget_local_files(&self, id: &str) {
        if self.storage() == Storage::Database {
            let _ = std::fs::remove_dir_all(self.job_paths(id).dir);
        }
    }
}

/// Where a frame's result image is stored in `job_files`.
pub fn frame_result_path(frame: i64, name: &str) -> String {
    format!("{RESULT_PREFIX}frames/{frame:09}/{name}")
}
