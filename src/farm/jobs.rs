//! Submitting jobs: the upload is written straight into the job's folder
//! (`DATA/jobs/ID/scene/`, the scene's sandbox root), then parsed and
//! checked against the limits and the scene budget on the submit pool (never
//! behind renders); only a scene that passes becomes a job row with its
//! buckets. Building happens in the render process, at the first bucket.
use super::{Farm, JobPaths};
use crate::render::RenderError;
use crate::scene::{SceneError, SourcePos};
use crate::store::{now_ms, JobRecord, JobStatus, NewBucket, NewJob};
use std::collections::{HashMap, HashSet};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

#[derive(Debug, thiserror::Error)]
pub enum SubmitError {
    #[error("{0}")]
    BadScene(SceneError),
    #[error("{0}")]
    BadRequest(String),
    #[error("{0}")]
    OverLimits(String),
    /// Over the scene budget: names the block and its position.
    #[error("{0}")]
    OverBudget(crate::render::budget::BudgetError),
    #[error("the server is shutting down")]
    ShuttingDown,
    /// Too many submissions are being checked at once.
    #[error("{0}")]
    Busy(String),
    /// The client hung up before its submission was checked.
    #[error("the client hung up before the scene was checked")]
    Abandoned,
    #[error("{0}")]
    Internal(String),
    /// A file sent as a reference names a blob this server does not have
    /// (409: put it first, then submit again).
    #[error("blob {0} is not on this server: PUT /v1/blobs/{0} first, then submit again")]
    UnknownBlob(String),
    /// A frame of a sequence is missing or does not parse (400).
    #[error("frame {frame}: {source}")]
    BadFrame {
        frame: i64,
        #[source]
        source: SceneError,
    },
    /// A frame of a sequence is over the scene budget (422).
    #[error("frame {frame}: {source}")]
    FrameOverBudget {
        frame: i64,
        #[source]
        source: crate::render::budget::BudgetError,
    },
    #[error(transparent)]
    BadPattern(#[from] crate::sequence::FramePatternError),
    /// A malformed frame set (400).
    #[error(transparent)]
    BadFrameSpec(crate::sequence::FrameSpecError),
    /// More frames than `--max-frames` (422).
    #[error(transparent)]
    TooManyFrames(crate::sequence::FrameSpecError),
    /// The submitter already has `max_active_jobs` jobs queued, rendering
    /// or paused (429: one finishing makes room).
    #[error("quota max_active_jobs: {user} already has {max} active jobs (queued, rendering or paused); wait for one to finish or cancel one")]
    ActiveJobsQuota { user: String, max: u64 },
    /// An image larger than the submitter's `max_pixels_per_job` (422).
    #[error("quota max_pixels_per_job: the image is {width}x{height} = {pixels} pixels; {user} may submit at most {max}")]
    PixelsQuota {
        user: String,
        width: i64,
        height: i64,
        pixels: u64,
        max: u64,
    },
}

impl From<std::io::Error> for SubmitError {
    fn from(e: std::io::Error) -> Self {
        SubmitError::Internal(format!("storing upload: {e}"))
    }
}

/// Checks a client-supplied relative path (an asset part's filename) and
/// returns it normalised with `/` separators. Absolute paths, `..`, empty or
/// odd components are refused, so nothing is written outside the sandbox.
pub fn sanitize_asset_path(raw: &str) -> Result<String, String> {
    let bad = |why: &str| Err(format!("invalid asset path {raw:?}: {why}"));
    if raw.is_empty() || raw.len() > 1024 {
        return bad("empty or too long");
    }
    if raw.contains('\\') || raw.contains(':') {
        return bad("use '/' separators, no drive letters");
    }
    if raw.starts_with('/') {
        return bad("must be relative to the scene");
    }
    let mut parts = Vec::new();
    for part in raw.split('/') {
        match part {
            "" | "." => continue,
            ".." => return bad("'..' is not allowed"),
            p if p.len() > 255 || p.chars().any(|c| c.is_control()) => return bad("bad file name"),
            p => parts.push(p),
        }
    }
    if parts.is_empty() {
        return bad("no file name");
    }
    Ok(parts.join("/"))
}

/// A job being uploaded. Its folder is removed unless [`Submission::finish`]
/// succeeds.
pub struct Submission {
    farm: Farm,
    id: String,
    paths: JobPaths,
    scene_file: Option<String>,
    written: HashSet<String>,
    /// Every folder the written files need, with the first file under it
    /// (to name both paths of a file/folder clash).
    folders: HashMap<String, String>,
    /// Set for a sequence job (`scene_pattern` and `frames`).
    sequence: Option<super::sequence_check::SequenceRequest>,
    /// Files sent as blob references, by path: the blob, and its size once
    /// it is in place ([`Submission::resolve_references`]).
    references: HashMap<String, (String, Option<u64>)>,
    /// Tags a worker needs to render the job.
    requires: super::tags::Tags,
    /// The webhook for the job's final status (checked by the API).
    notify_url: Option<String>,
    /// Who submits it, and the quotas checked when the job is recorded.
    owner: crate::store::JobOwner,
    max_pixels: Option<u64>,
    done: bool,
}

impl Submission {
    pub fn begin(farm: &Farm) -> Result<Submission, SubmitError> {
        if farm.is_shutting_down() {
            return Err(SubmitError::ShuttingDown);
        }
        let id = uuid::Uuid::now_v7().to_string();
        let paths = farm.job_paths(&id);
        std::fs::create_dir_all(paths.scene_dir())?;
        std::fs::create_dir_all(paths.tiles_dir())?;
        Ok(Submission {
            farm: farm.clone(),
            id,
            paths,
            scene_file: None,
            written: HashSet::new(),
            folders: HashMap::new(),
            sequence: None,
            references: HashMap::new(),
            requires: super::tags::Tags::default(),
            notify_url: None,
            owner: crate::store::JobOwner::default(),
            max_pixels: None,
            done: false,
        })
    }

    /// The job's owner, with its `max_active_jobs` (checked atomically with
    /// the insert) and `max_pixels_per_job` (each image; each frame of a
    /// sequence).
    pub fn set_owner(&mut self, owner: crate::store::JobOwner, max_pixels: Option<u64>) {
        self.owner = owner;
        self.max_pixels = max_pixels;
    }

    fn check_pixels(&self, job: &NewJob) -> Result<(), SubmitError> {
        let Some(max) = self.max_pixels else {
            return Ok(());
        };
        let sizes: Vec<(i64, i64)> = match &job.sequence {
            Some(q) => q.frames.iter().map(|f| (f.width, f.height)).collect(),
            None => vec![(job.width, job.height)],
        };
        for (width, height) in sizes {
            let pixels = width.max(0) as u64 * height.max(0) as u64;
            if pixels > max {
                return Err(SubmitError::PixelsQuota {
                    user: self.owner.name.clone().unwrap_or_default(),
                    width,
                    height,
                    pixels,
                    max,
                });
            }
        }
        Ok(())
    }

    pub fn id(&self) -> &str {
        &self.id
    }

    /// Whether the top-level scene file was uploaded.
    pub fn has_scene(&self) -> bool {
        self.scene_file.is_some()
    }

    /// Makes this submission a sequence: `pattern` names each frame's scene
    /// file, `spec` the frames. Refuses a bad pattern or frame set (400) and
    /// more frames than `--max-frames` (422).
    pub fn set_sequence(&mut self, pattern: &str, spec: &str) -> Result<(), SubmitError> {
        let max = self.farm.config().max_frames;
        self.sequence = Some(super::sequence_check::SequenceRequest::parse(
            pattern, spec, max,
        )?);
        Ok(())
    }

    /// Only workers with all of `tags` may render the job.
    pub fn set_requires(&mut self, tags: super::tags::Tags) {
        self.requires = tags;
    }

    /// POST the job object to `url` when the job ends (already checked
    /// against the server's webhook policy).
    pub fn set_notify_url(&mut self, url: String) {
        self.notify_url = Some(url);
    }

    /// Creates the file for an uploaded part at `rel` (already sanitized)
    /// under the scene folder. `is_scene` marks the top-level scene file.
    /// A path that is already a file, or a folder of an earlier file, or
    /// that needs an earlier file as its folder, is a bad request naming
    /// both paths. Not synced: [`Submission::sync_files`] makes the whole
    /// upload durable at once.
    pub async fn create_file(
        &mut self,
        rel: &str,
        is_scene: bool,
    ) -> Result<tokio::fs::File, SubmitError> {
        let path = self.claim_path(rel, is_scene)?;
        if let Some(parent) = path.parent() {
            tokio::fs::create_dir_all(parent).await?;
        }
        Ok(tokio::fs::File::create(path).await?)
    }

    /// [`Submission::create_file`] for blocking code (unpacking a tar body).
    pub fn create_file_blocking(
        &mut self,
        rel: &str,
        is_scene: bool,
    ) -> Result<std::fs::File, SubmitError> {
        let path = self.claim_path(rel, is_scene)?;
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent)?;
        }
        Ok(std::fs::File::create(path)?)
    }

    /// Records the file at `rel` (already sanitized) as a reference to blob
    /// `sha256` (checked by the caller); its bytes are put in place by
    /// [`Submission::resolve_references`].
    pub fn add_reference(
        &mut self,
        rel: &str,
        sha256: &str,
        is_scene: bool,
    ) -> Result<(), SubmitError> {
        if !crate::store::is_sha256(sha256) {
            let shown: String = sha256.chars().take(80).collect();
            return Err(SubmitError::BadRequest(format!(
                "blob reference {shown:?} for {rel:?} is not a SHA-256 (64 lowercase hex digits)"
            )));
        }
        self.claim_path(rel, is_scene)?;
        self.references
            .insert(rel.to_string(), (sha256.to_string(), None));
        Ok(())
    }

    /// Puts the bytes of every referenced blob in the scene folder. The
    /// referenced blobs may total at most `max_bytes` (a reference is small,
    /// what it names need not be). An unknown blob is
    /// [`SubmitError::UnknownBlob`].
    pub async fn resolve_references(&mut self, max_bytes: u64) -> Result<(), SubmitError> {
        let mut total = 0u64;
        let mut pending: Vec<(String, String)> = self
            .references
            .iter()
            .filter(|(_, (_, size))| size.is_none())
            .map(|(rel, (sha, _))| (rel.clone(), sha.clone()))
            .collect();
        pending.sort();
        for (_, sha) in &pending {
            let size = self
                .farm
                .blob_size(sha)
                .await
                .map_err(|e| SubmitError::Internal(e.to_string()))?
                .ok_or_else(|| SubmitError::UnknownBlob(sha.clone()))?;
            total = total.saturating_add(size.max(0) as u64);
            if total > max_bytes {
                return Err(SubmitError::OverLimits(format!(
                    "the referenced blobs total more than the upload limit of {} MiB",
                    max_bytes >> 20
                )));
            }
        }
        for (rel, sha) in pending {
            let dest = self.paths.scene_dir().join(&rel);
            if let Some(parent) = dest.parent() {
                tokio::fs::create_dir_all(parent).await?;
            }
            let size = self
                .farm
                .materialize_blob(&sha, &dest)
                .await
                .map_err(|e| SubmitError::Internal(e.to_string()))?
                .ok_or_else(|| SubmitError::UnknownBlob(sha.clone()))?;
            self.references.insert(rel, (sha, Some(size)));
        }
        Ok(())
    }

    /// Where an uploaded body may be kept while it is unpacked (beside the
    /// scene folder, removed with the submission's folder).
    pub fn spool_path(&self) -> PathBuf {
        self.paths.dir.join("upload.part")
    }

    /// Records the file at `rel` and returns its path; refuses the clashes
    /// described at [`Submission::create_file`].
    fn claim_path(&mut self, rel: &str, is_scene: bool) -> Result<PathBuf, SubmitError> {
        if self.written.contains(rel) {
            return Err(SubmitError::BadRequest(format!(
                "file {rel:?} uploaded twice"
            )));
        }
        if let Some(under) = self.folders.get(rel) {
            return Err(SubmitError::BadRequest(format!(
                "file {rel:?} clashes with {under:?}: {rel:?} is already a folder"
            )));
        }
        let mut end = 0;
        while let Some(slash) = rel[end..].find('/') {
            end += slash;
            let folder = &rel[..end];
            if self.written.contains(folder) {
                return Err(SubmitError::BadRequest(format!(
                    "file {rel:?} clashes with {folder:?}: {folder:?} is already a file"
                )));
            }
            end += 1;
        }
        if is_scene && self.scene_file.is_some() {
            return Err(SubmitError::BadRequest("more than one scene part".into()));
        }
        let mut end = 0;
        while let Some(slash) = rel[end..].find('/') {
            end += slash;
            self.folders
                .entry(rel[..end].to_string())
                .or_insert_with(|| rel.to_string());
            end += 1;
        }
        self.written.insert(rel.to_string());
        if is_scene {
            self.scene_file = Some(rel.to_string());
        }
        Ok(self.paths.scene_dir().join(rel))
    }

    /// Makes every uploaded file and folder durable in one step, before the
    /// job is recorded: one `syncfs` of the data folder's file system on
    /// Linux instead of an fsync per part (4,000 fsyncs took seconds);
    /// elsewhere each file and folder is synced in one pass.
    pub async fn sync_files(&self) -> Result<(), SubmitError> {
        let root = self.paths.scene_dir();
        let written: Vec<String> = self.written.iter().cloned().collect();
        let folders: Vec<String> = self.folders.keys().cloned().collect();
        tokio::task::spawn_blocking(move || sync_tree(&root, &written, &folders))
            .await
            .map_err(|e| SubmitError::Internal(format!("syncing the upload: {e}")))??;
        Ok(())
    }

    /// Parses, validates and builds the uploaded scene, then records the job.
    pub async fn finish(
        self,
        name: Option<String>,
        priority: i64,
    ) -> Result<JobRecord, SubmitError> {
        let (new_job, _) = self.prepare(name, priority).await?;
        self.record(new_job).await
    }

    /// `POST /v1/jobs/check`: everything [`Submission::finish`] checks,
    /// recording nothing; the upload's folder goes with the submission.
    pub async fn check(
        self,
        name: Option<String>,
        priority: i64,
    ) -> Result<super::DryRun, SubmitError> {
        let (job, estimate) = self.prepare(name, priority).await?;
        Ok(super::DryRun::new(job, estimate))
    }

    /// The job row a submission would make, and its resource estimate.
    async fn prepare(
        &self,
        name: Option<String>,
        priority: i64,
    ) -> Result<(NewJob, crate::render::budget::Estimate), SubmitError> {
        if self.sequence.is_some() {
            return self.prepare_sequence(name, priority).await;
        }
        let scene_file = self
            .scene_file
            .clone()
            .ok_or_else(|| SubmitError::BadRequest("no scene: send a 'scene' part".into()))?;
        let farm = self.farm.clone();
        let config = farm.config().clone();
        let scene_path = self.paths.scene_dir().join(&scene_file);
        let checked = farm
            .on_submit_pool(move |wanted| check_scene(&scene_path, &config, wanted))
            .await?;
        let name = name
            .filter(|n| !n.trim().is_empty())
            .unwrap_or_else(|| scene_file.clone());
        if let Some(camera) = &checked.camera {
            let json = serde_json::to_vec(camera)
                .map_err(|e| SubmitError::Internal(format!("encoding the camera: {e}")))?;
            // Not synced: losing it in a crash only leaves the camera out
            // of the EXR header.
            tokio::fs::write(self.paths.exr_camera(), json).await?;
        }
        let buckets = checked
            .buckets
            .iter()
            .map(|b| NewBucket {
                x: b.x0 as i64,
                y: b.y0 as i64,
                w: b.width as i64,
                h: b.height as i64,
            })
            .collect();
        let new_job = NewJob {
            id: self.id.clone(),
            name,
            priority,
            scene_file,
            width: checked.width as i64,
            height: checked.height as i64,
            warnings: checked.warnings,
            created_at: now_ms(),
            buckets,
            files: farm.files_to_store(&self.id)?,
            blobs: Vec::new(),
            sequence: None,
            requires: self.requires.stored(),
            notify_url: self.notify_url.clone(),
        };
        Ok((new_job, checked.estimate))
    }

    /// [`Submission::prepare`] of a sequence: every frame checked.
    async fn prepare_sequence(
        &self,
        name: Option<String>,
        priority: i64,
    ) -> Result<(NewJob, crate::render::budget::Estimate), SubmitError> {
        let request = self.sequence.clone().expect("a sequence");
        if self.scene_file.is_some() {
            return Err(SubmitError::BadRequest(
                "a sequence has no 'scene' part: send every frame as an 'asset' part".into(),
            ));
        }
        let farm = self.farm.clone();
        let config = farm.config().clone();
        let scene_dir = self.paths.scene_dir();
        let uploaded = self.written.clone();
        let checked = farm
            .on_submit_pool(move |wanted| {
                super::sequence_check::check_sequence(
                    &scene_dir, &request, &uploaded, &config, wanted,
                )
            })
            .await?;
        let name = name
            .filter(|n| !n.trim().is_empty())
            .unwrap_or_else(|| checked.sequence.pattern.clone());
        let new_job = NewJob {
            id: self.id.clone(),
            name,
            priority,
            scene_file: checked.first_file,
            width: checked.width as i64,
            height: checked.height as i64,
            warnings: checked.warnings,
            created_at: now_ms(),
            buckets: checked.buckets,
            files: farm.files_to_store(&self.id)?,
            blobs: Vec::new(),
            sequence: Some(checked.sequence),
            requires: self.requires.stored(),
            notify_url: self.notify_url.clone(),
        };
        Ok((new_job, checked.estimate))
    }

    async fn record(mut self, new_job: NewJob) -> Result<JobRecord, SubmitError> {
        self.check_pixels(&new_job)?;
        let farm = self.farm.clone();
        let root = self.paths.scene_dir();
        let mut files: Vec<super::content::SubmittedFile> = self
            .written
            .iter()
            .map(|rel| super::content::SubmittedFile {
                rel: rel.clone(),
                path: root.join(rel),
                reference: self
                    .references
                    .get(rel)
                    .and_then(|(sha, size)| size.map(|s| (sha.clone(), s))),
            })
            .collect();
        files.sort_by(|a, b| a.rel.cmp(&b.rel));
        let internal = |e: super::FarmError| SubmitError::Internal(e.to_string());
        let files = farm.blobs_of(files).await.map_err(internal)?;
        let job = farm
            .insert_job_with_blobs(new_job, files, &self.owner)
            .await
            .map_err(internal)?
            .ok_or_else(|| SubmitError::ActiveJobsQuota {
                user: self.owner.name.clone().unwrap_or_default(),
                max: self.owner.max_active_jobs.unwrap_or(0),
            })?;
        self.done = true;
        farm.publish(super::FarmEvent::Created {
            job_id: job.id.clone(),
        });
        farm.job_changed(&job.id, None, JobStatus::Queued);
        farm.shared.wake.notify_one();
        Ok(job)
    }
}

impl Drop for Submission {
    fn drop(&mut self) {
        if !self.done {
            let _ = std::fs::remove_dir_all(&self.paths.dir);
        }
    }
}

#[cfg(target_os = "linux")]
fn sync_tree(
    root: &std::path::Path,
    _files: &[String],
    _folders: &[String],
) -> std::io::Result<()> {
    use std::os::fd::AsRawFd;
    let dir = std::fs::File::open(root)?;
    // SAFETY: syncfs only reads the descriptor, which `dir` keeps open.
    if unsafe { libc::syncfs(dir.as_raw_fd()) } != 0 {
        return Err(std::io::Error::last_os_error());
    }
    Ok(())
}

#[cfg(not(target_os = "linux"))]
fn sync_tree(root: &std::path::Path, files: &[String], folders: &[String]) -> std::io::Result<()> {
    for rel in files {
        std::fs::File::open(root.join(rel))?.sync_all()?;
    }
    for rel in folders.iter().map(String::as_str).chain([""]) {
        std::fs::File::open(root.join(rel))?.sync_all()?;
    }
    Ok(())
}

/// Whether the client of a submission still waits for its answer.
#[derive(Clone)]
pub(crate) struct Wanted(Arc<AtomicBool>);

impl Wanted {
    fn still(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }

    /// `Err(Abandoned)` once the client hung up.
    pub(super) fn check(&self) -> Result<(), SubmitError> {
        if self.still() {
            Ok(())
        } else {
            Err(SubmitError::Abandoned)
        }
    }
}

/// Dropped with the request's future: armed until the answer came.
struct AbandonOnDrop {
    wanted: Wanted,
    armed: bool,
}

impl Drop for AbandonOnDrop {
    fn drop(&mut self) {
        if self.armed {
            self.wanted.0.store(false, Ordering::Relaxed);
        }
    }
}

/// What a submission's check found: the job's size, buckets and warnings.
pub(super) struct CheckedScene {
    pub warnings: serde_json::Value,
    /// The camera for the final EXR's header (none without a camera).
    pub camera: Option<crate::image_io::ExrCamera>,
    pub width: u32,
    pub height: u32,
    pub buckets: Vec<crate::render::BucketRect>,
    /// The scene budget's resource estimate.
    pub estimate: crate::render::budget::Estimate,
}

/// Parses the scene and applies the limits and the scene budget, without
/// building anything. Runs on the submit pool.
pub(super) fn check_scene(
    scene_path: &std::path::Path,
    config: &super::FarmConfig,
    wanted: &Wanted,
) -> Result<CheckedScene, SubmitError> {
    let scene = crate::scene::parse_file(scene_path).map_err(SubmitError::BadScene)?;
    if let Some(e) = scene.not_a_scene() {
        return Err(SubmitError::BadScene(e));
    }
    wanted.check()?;
    let img = &scene.image;
    let pixels = img.width as u64 * img.height as u64;
    if pixels > config.max_pixels {
        return Err(SubmitError::OverLimits(format!(
            "image is {}x{} = {pixels} pixels; this server renders at most {}",
            img.width, img.height, config.max_pixels
        )));
    }
    // Adaptive sampling takes up to 4^aa_max samples per pixel, each tracing
    // `samples` secondary rays.
    let spp = 4u64
        .checked_pow(img.aa_max.max(0) as u32)
        .and_then(|a| a.checked_mul(img.samples.max(1) as u64))
        .unwrap_or(u64::MAX);
    if spp > config.max_samples_per_pixel {
        return Err(SubmitError::OverLimits(format!(
            "aa {} {} with samples {} is up to {spp} samples per pixel; this server allows {}",
            img.aa_min, img.aa_max, img.samples, config.max_samples_per_pixel
        )));
    }
    for file in &scene.files {
        if !scene.resolve(file).is_file() {
            // At the line that names the file (the parser records it).
            let at = scene.named_at(file).cloned().unwrap_or_else(|| SourcePos {
                file: file.to_string(),
                ..SourcePos::default()
            });
            return Err(SubmitError::BadScene(SceneError {
                file: at.file,
                line: at.line,
                column: at.column,
                message: format!(
                    "the scene uses {file} but it was not uploaded (send it as an 'asset' part named {file:?})"
                ),
            }));
        }
    }
    wanted.check()?;
    let estimate =
        crate::render::budget::check(&scene, &config.budget).map_err(SubmitError::OverBudget)?;
    wanted.check()?;
    let (width, height, buckets) =
        crate::render::bucket_layout(&scene, &crate::render::BuildOptions::default())
            .map_err(|e| SubmitError::BadScene(render_error(&scene.file, e)))?;
    let warnings =
        serde_json::to_value(&scene.warnings).map_err(|e| SubmitError::Internal(e.to_string()))?;
    Ok(CheckedScene {
        warnings,
        camera: scene
            .camera
            .as_ref()
            .map(crate::image_io::ExrCamera::from_desc),
        width,
        height,
        buckets,
        estimate,
    })
}

fn render_error(scene_file: &str, e: RenderError) -> SceneError {
    match e {
        // At the line that names the file.
        RenderError::Asset {
            path,
            named_at: Some(p),
            message,
        } => SceneError {
            file: p.file,
            line: p.line,
            column: p.column,
            message: format!("cannot load {path}: {message}"),
        },
        RenderError::Asset { ref path, .. } => SceneError {
            file: path.clone(),
            line: 0,
            column: 0,
            message: e.to_string(),
        },
        _ => SceneError {
            file: scene_file.to_string(),
            line: 0,
            column: 0,
            message: e.to_string(),
        },
    }
}

/// Where a job's uploaded scene lives (for tools and tests).
pub fn scene_path(farm: &Farm, job: &JobRecord) -> PathBuf {
    farm.job_paths(&job.id).scene_dir().join(&job.scene_file)
}

impl Farm {
    /// Runs a submission check on the submit pool. At most 64 are checked
    /// or wait; more get [`SubmitError::Busy`] (503).
    pub(crate) async fn on_submit_pool<T: Send + 'static>(
        &self,
        work: impl FnOnce(&Wanted) -> Result<T, SubmitError> + Send + 'static,
    ) -> Result<T, SubmitError> {
        // The permit goes with the work: a client that hangs up does not
        // free its place before the check really ends.
        let permit = self
            .shared
            .submit_gate
            .clone()
            .try_acquire_owned()
            .map_err(|_| {
                SubmitError::Busy(
                    "too many submissions are being checked; try again shortly".into(),
                )
            })?;
        let checking = self.shared.metrics.submissions_checking.clone();
        checking.inc();
        let (tx, rx) = tokio::sync::oneshot::channel();
        // hyper drops the request's future when its client hangs up; this
        // guard then tells the check, which stops at its next step.
        let wanted = Wanted(Arc::new(AtomicBool::new(true)));
        let mut on_drop = AbandonOnDrop {
            wanted: wanted.clone(),
            armed: true,
        };
        let farm = self.clone();
        self.shared.submit_pool.spawn(move || {
            let _permit = permit;
            let result = if wanted.still() {
                std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| work(&wanted)))
                    .map_err(|p| super::worker::panic_text(&*p))
            } else {
                Ok(Err(SubmitError::Abandoned))
            };
            checking.dec();
            if matches!(result, Ok(Err(SubmitError::Abandoned))) {
                farm.shared.metrics.submissions_abandoned.inc();
                tracing::info!("a submission's client hung up; its check stopped");
            }
            let _ = tx.send(result);
        });
        let answer = rx.await;
        on_drop.armed = false;
        match answer {
            Ok(Ok(value)) => value,
            Ok(Err(panic)) => Err(SubmitError::Internal(format!(
                "checking the scene panicked: {panic}"
            ))),
            Err(_) => Err(SubmitError::Internal("submit pool stopped".into())),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::sanitize_asset_path;

    #[test]
    fn asset_paths_stay_in_the_sandbox() {
        assert_eq!(sanitize_asset_path("tex/wood.png").unwrap(), "tex/wood.png");
        assert_eq!(sanitize_asset_path("./a//b.png").unwrap(), "a/b.png");
        for bad in [
            "",
            "/etc/passwd",
            "../x.png",
            "a/../../x",
            "C:\\x.png",
            "a\\b",
            "c:x",
            ".",
            "a/\u{0}b",
        ] {
            assert!(sanitize_asset_path(bad).is_err(), "{bad:?} accepted");
        }
    }
}
