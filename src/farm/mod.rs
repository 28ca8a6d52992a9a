//! The render farm inside `sunfarm serve` and `sunfarm worker`: job
//! submission and files ([`jobs`]), the bucket scheduler ([`scheduler`]), the
//! rayon render workers and tiles ([`worker`], [`tiles`]), where files live
//! ([`storage`]), job events ([`events`]) and metrics.
//!
//! Work flows: submit → job row + bucket rows (queued) → the scheduler of
//! every process with render threads leases buckets (highest priority,
//! oldest job first) and renders them on a rayon pool of `threads` → each
//! finished tile is stored and recorded in the database in one step → the
//! last bucket triggers the assembly of `image.exr` and `image.png`, claimed
//! by exactly one process.
//!
//! One code path for both databases: with SQLite one `serve` process does
//! everything with files under `DATA/`; with PostgreSQL any number of API
//! replicas (`serve --threads 0`) and `worker` processes share the database,
//! which then also holds the files and carries the events.
use crate::store::{JobStatus, Store};
use serde::Serialize;
use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tokio::sync::{broadcast, mpsc, Notify, OnceCell, Semaphore};
use tokio_util::sync::CancellationToken;

pub mod content;
pub mod control;
mod dry_run;
mod events;
pub mod faults;
mod frame_assembly;
pub mod health;
pub mod jobs;
pub mod metrics;
mod recovery;
mod registry;
mod render_host;
pub mod render_process;
mod render_protocol;
mod scheduler;
mod sequence_check;
pub mod storage;
pub mod tags;
pub mod tiles;
mod worker;

pub use control::Retention;
pub use dry_run::DryRun;
pub use faults::{is_transient_io, FaultPoint, IoFaults};
pub use health::Health;
pub use jobs::{sanitize_asset_path, Submission, SubmitError};
pub use metrics::Metrics;
pub use storage::{frame_result_path, ResultImage, Storage};
pub use worker::{encode_png, film_from_tiles};

/// Submissions checked or waiting to be checked at once; more get 503.
const SUBMIT_QUEUE: usize = 64;

/// What kind of process runs the farm (recorded in the `workers` table).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ProcessKind {
    /// `sunfarm serve`: the HTTP API, rendering too unless `threads` is 0.
    Serve,
    /// `sunfarm worker`: rendering only.
    Worker,
}

impl ProcessKind {
    pub fn as_str(self) -> &'static str {
        match self {
            ProcessKind::Serve => "serve",
            ProcessKind::Worker => "worker",
        }
    }
}

/// Everything `sunfarm serve` and `sunfarm worker` are configured with,
/// besides HTTP settings.
#[derive(Clone, Debug)]
pub struct FarmConfig {
    /// Holds `sunfarm.db` and `jobs/` (with PostgreSQL: this process's
    /// cache of job files).
    pub data_dir: PathBuf,
    /// `sqlite://…` or `postgres://…`; `None`: SQLite at `DATA/sunfarm.db`.
    pub database_url: Option<String>,
    pub kind: ProcessKind,
    /// Render threads (the scheduler's buckets in flight); 0 = none, an
    /// API-only server. [`FarmConfig::new`] sets one per core.
    pub threads: usize,
    /// Name of this process in the `workers` table and its default lease
    /// owner id; default: the host name (with PostgreSQL, plus the process
    /// id, so processes on one host differ).
    pub name: Option<String>,
    /// Largest accepted image, in pixels.
    pub max_pixels: u64,
    /// Largest accepted samples per pixel (`4^aa_max × samples`).
    pub max_samples_per_pixel: u64,
    /// Most frames of one sequence job (`--max-frames`).
    pub max_frames: u64,
    /// Lease owner id of this process; default `KIND:NAME` (see `name`),
    /// stable across restarts of a single SQLite server or a container (its
    /// process id is 1), so a restarted process takes its own stale leases
    /// back at once.
    pub worker_id: Option<String>,
    /// How long a bucket lease lasts without renewal.
    pub lease: Duration,
    /// How long shutdown waits for in-flight buckets before releasing them.
    pub shutdown_grace: Duration,
    /// Renders of one bucket that may fail before the job fails (1 try + 3 retries).
    pub max_bucket_failures: i64,
    /// Time limit of one bucket's render (and of one scene build); past it
    /// the bucket fails (and counts toward the retries).
    pub max_bucket_time: Duration,
    /// The scene budget: scenes over it are refused at submit.
    pub budget: crate::render::budget::Limits,
    /// The `sunfarm` executable started as the render process; default:
    /// this process's own executable (tests point it at the built binary).
    pub render_exe: Option<PathBuf>,
    /// Submissions parsed at once (their own threads, never the render
    /// process); more wait, and past 64 checked or waiting the server
    /// answers 503.
    pub submit_threads: usize,
    /// Test hook, not reachable from the command line: make renders of some
    /// buckets panic, to exercise retries and job failure.
    pub inject_panics: Vec<PanicInjection>,
    /// Test hook: abort the render process (as a failed allocation does)
    /// when it gets these buckets.
    pub inject_aborts: Vec<PanicInjection>,
    /// Test hook, not reachable from the command line: injected I/O errors
    /// (disk full, too many open files) in tile commits, final images and
    /// the readiness probe.
    pub io_faults: Option<Arc<IoFaults>>,
    /// How often the data folder and database are probed for writability.
    pub health_probe_interval: Duration,
    /// What start-up does with job folders the database does not list.
    pub orphans: OrphanPolicy,
    /// How final `image.exr` files are written (compression, half floats).
    pub exr: crate::image_io::ExrOptions,
    /// `--retain-completed/failed/canceled`: finished jobs older than this
    /// are deleted with their files (by `serve` processes only).
    pub retention: Retention,
    /// This worker's tags (`--tags`): it claims jobs whose `requires` it has.
    pub tags: tags::Tags,
}

/// What start-up recovery does with job folders under `DATA/jobs/` that the
/// database does not list (file storage; with PostgreSQL the folders are a
/// cache and are always cleared).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum OrphanPolicy {
    /// Move them to `DATA/orphans/`; refuse to start when the database
    /// looks replaced (it lists no job while folders hold rendered output).
    #[default]
    Keep,
    /// `--adopt-orphans`: move them to `DATA/orphans/` and start, even when
    /// the database looks replaced.
    Adopt,
    /// `--discard-orphans`: delete them.
    Discard,
}

/// Panics the render of bucket `bucket` of every job named `job_name`, for
/// its first `times` attempts.
#[derive(Clone, Debug)]
pub struct PanicInjection {
    pub job_name: String,
    pub bucket: usize,
    pub times: i64,
}

/// The defaults of [`FarmConfig::new`]; the command-line flags of `serve`
/// and `worker` show and use these same values.
pub mod defaults {
    /// Seconds a bucket lease lasts without renewal.
    pub const LEASE_SECONDS: u64 = 30;
    /// Seconds shutdown waits for in-flight buckets.
    pub const SHUTDOWN_GRACE_SECONDS: u64 = 20;
    /// Seconds one bucket may render (and one scene may build).
    pub const MAX_BUCKET_SECONDS: u64 = 3600;
    /// Largest accepted image, in pixels (8192 × 8192).
    pub const MAX_PIXELS: u64 = 67_108_864;
    /// Largest accepted samples per pixel.
    pub const MAX_SAMPLES_PER_PIXEL: u64 = 65_536;
    /// Most frames of one sequence job.
    pub const MAX_FRAMES: u64 = 10_000;
}

impl FarmConfig {
    pub fn new(data_dir: impl Into<PathBuf>) -> FarmConfig {
        FarmConfig {
            data_dir: data_dir.into(),
            database_url: None,
            kind: ProcessKind::Serve,
            threads: std::thread::available_parallelism().map_or(1, |n| n.get()),
            name: None,
            max_pixels: defaults::MAX_PIXELS,
            max_samples_per_pixel: defaults::MAX_SAMPLES_PER_PIXEL,
            max_frames: defaults::MAX_FRAMES,
            worker_id: None,
            lease: Duration::from_secs(defaults::LEASE_SECONDS),
            shutdown_grace: Duration::from_secs(defaults::SHUTDOWN_GRACE_SECONDS),
            max_bucket_failures: 4,
            max_bucket_time: Duration::from_secs(defaults::MAX_BUCKET_SECONDS),
            budget: crate::render::budget::Limits::for_this_machine(),
            render_exe: None,
            submit_threads: 2,
            inject_panics: Vec::new(),
            inject_aborts: Vec::new(),
            io_faults: None,
            health_probe_interval: Duration::from_secs(5),
            orphans: OrphanPolicy::Keep,
            exr: crate::image_io::ExrOptions::default(),
            retention: Retention::default(),
            tags: tags::Tags::default(),
        }
    }
}

/// Something that happened to a job, for SSE clients.
#[derive(Clone, Debug, Serialize, serde::Deserialize)]
#[serde(tag = "type", rename_all = "lowercase")]
pub enum FarmEvent {
    /// A bucket's tile is stored.
    Bucket {
        job_id: String,
        index: i64,
        x: i64,
        y: i64,
        w: i64,
        h: i64,
        buckets_done: i64,
        buckets_total: i64,
        progress: f64,
        /// The bucket's frame (sequences only).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        frame: Option<i64>,
    },
    /// A frame of a sequence is assembled: its images can be downloaded.
    Frame {
        job_id: String,
        frame: i64,
        frames_done: i64,
        frames_total: i64,
    },
    /// The job moved to `status`.
    Status { job_id: String, status: JobStatus },
    /// The job and its files are gone.
    Deleted { job_id: String },
    /// A job was submitted (followed by its `queued` status).
    Created { job_id: String },
    /// A worker was told to drain or undrain (`worker_id` acts on it).
    WorkerDrain { worker_id: String, draining: bool },
}

impl FarmEvent {
    pub fn job_id(&self) -> &str {
        match self {
            FarmEvent::Bucket { job_id, .. }
            | FarmEvent::Frame { job_id, .. }
            | FarmEvent::Status { job_id, .. }
            | FarmEvent::Deleted { job_id }
            | FarmEvent::Created { job_id } => job_id,
            // Not about a job: matches no job's stream.
            FarmEvent::WorkerDrain { .. } => "",
        }
    }
}

/// Where a job's files live.
#[derive(Clone, Debug)]
pub struct JobPaths {
    pub dir: PathBuf,
}

impl JobPaths {
    /// Uploaded scene and assets (the scene's sandbox root).
    pub fn scene_dir(&self) -> PathBuf {
        self.dir.join("scene")
    }
    pub fn tiles_dir(&self) -> PathBuf {
        self.dir.join("tiles")
    }
    pub fn tile(&self, idx: i64) -> PathBuf {
        self.tiles_dir().join(format!("{idx:06}.tile"))
    }
    pub fn image_exr(&self) -> PathBuf {
        self.dir.join("image.exr")
    }
    pub fn image_png(&self) -> PathBuf {
        self.dir.join("image.png")
    }
    /// The scene camera for the EXR header, written at submission.
    pub fn exr_camera(&self) -> PathBuf {
        self.dir.join("exr-camera.json")
    }
    /// The folder of one frame of a sequence: its `image.exr` and `image.png`.
    pub fn frame(&self, frame: i64) -> JobPaths {
        JobPaths {
            dir: self.dir.join("frames").join(format!("{frame:09}")),
        }
    }
}

/// How a job's buckets map to scenes, looked up once per job.
pub(crate) struct JobLayout {
    /// A one-image job's scene file; a sequence's scene folder.
    pub scene: PathBuf,
    pub buckets_total: i64,
    /// A sequence's frames in frame order; empty for a one-image job.
    pub frames: Vec<crate::store::FrameRecord>,
}

impl JobLayout {
    /// The frame holding bucket `idx` of a sequence.
    pub fn frame_of(&self, idx: i64) -> Option<&crate::store::FrameRecord> {
        let at = self
            .frames
            .partition_point(|f| f.first_idx + f.buckets <= idx);
        self.frames.get(at).filter(|f| f.holds(idx))
    }
}

/// What the farm keeps in memory for a job while it renders.
pub(crate) struct JobSlot {
    /// The job's local scene path, bucket count and frames, looked up once.
    pub scene: OnceCell<Arc<JobLayout>>,
    /// Set by cancel/delete: renders not yet started are skipped.
    pub canceled: Arc<AtomicBool>,
    /// `queued → rendering` already recorded by this process.
    pub started: AtomicBool,
}

impl JobSlot {
    fn new() -> JobSlot {
        JobSlot {
            scene: OnceCell::new(),
            canceled: Arc::new(AtomicBool::new(false)),
            started: AtomicBool::new(false),
        }
    }
}

pub(crate) struct FarmShared {
    pub config: FarmConfig,
    pub threads: usize,
    pub worker_id: String,
    pub store: Store,
    pub storage: Storage,
    /// Events for other processes (PostgreSQL), sent by [`events::run_notifier`].
    pub outbox: Option<mpsc::UnboundedSender<FarmEvent>>,
    /// Image assembly off the async threads (renders run in the render process).
    pub pool: rayon::ThreadPool,
    /// Parsing and checking submissions, never behind renders.
    pub submit_pool: rayon::ThreadPool,
    /// Submissions waiting for or on `submit_pool`.
    pub submit_gate: Arc<Semaphore>,
    /// The render process; `None` in an API-only server.
    pub host: Option<render_host::RenderHost>,
    pub events: broadcast::Sender<FarmEvent>,
    pub metrics: Metrics,
    pub slots: Mutex<HashMap<String, Arc<JobSlot>>>,
    pub assembling: Mutex<HashSet<String>>,
    /// Poked when new work may be claimable (submit, priority change, retry).
    pub wake: Notify,
    /// Cancelled when shutdown starts: no more claims; SSE streams end.
    pub shutdown: CancellationToken,
    pub dispatcher_done: Mutex<Option<tokio::task::JoinHandle<()>>>,
    /// Degraded state, shared by the scheduler's backoff and `/readyz`.
    pub health: Health,
    /// File storage: held while blob files and their rows change together
    /// (one process owns a SQLite data folder), see [`content`].
    pub blob_lock: tokio::sync::Mutex<()>,
    /// This process's workers-registry state (drain flag, counters).
    pub registry: registry::Registry,
    /// When jobs were paused (the ETA leaves that time out).
    pub pauses: control::PauseLog,
}

/// Handle to the running farm; cheap to clone.
#[derive(Clone)]
pub struct Farm {
    pub(crate) shared: Arc<FarmShared>,
}

#[derive(Debug, thiserror::Error)]
pub enum FarmError {
    #[error(transparent)]
    Store(#[from] crate::store::StoreError),
    #[error("{0}")]
    Io(#[from] std::io::Error),
    #[error("render pool: {0}")]
    Pool(String),
    #[error(transparent)]
    Recovery(#[from] recovery::RecoveryError),
    #[error(transparent)]
    Image(#[from] worker::WriteImageError),
}

impl FarmError {
    /// Whether this is a fault worth waiting out (see [`is_transient_io`]
    /// and [`crate::store::StoreError::is_transient`]).
    pub fn is_transient(&self) -> bool {
        match self {
            FarmError::Store(e) => e.is_transient(),
            FarmError::Io(e) => is_transient_io(e),
            FarmError::Image(e) => is_transient_io(&e.source),
            FarmError::Pool(_) | FarmError::Recovery(_) => false,
        }
    }
}

impl Farm {
    /// Opens the database (`config.database_url`, else SQLite under
    /// `config.data_dir`), recovers from any earlier crash (stale leases,
    /// half-assembled images, orphan folders) and starts the scheduler.
    pub async fn start(config: FarmConfig) -> Result<Farm, FarmError> {
        std::fs::create_dir_all(config.data_dir.join("jobs"))?;
        let store = match &config.database_url {
            Some(url) => Store::connect(url).await?,
            None => Store::open_sqlite(&config.data_dir.join("sunfarm.db")).await?,
        };
        let storage = match store.backend() {
            crate::store::Backend::Sqlite => Storage::Files,
            crate::store::Backend::Postgres => Storage::Database,
        };
        let threads = config.threads;
        // Images are assembled off the async threads, at a lower priority.
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads.clamp(1, 2))
            .thread_name(|i| format!("sunfarm-assemble-{i}"))
            .start_handler(|_| lower_thread_priority())
            .build()
            .map_err(|e| FarmError::Pool(e.to_string()))?;
        let submit_threads = config.submit_threads.max(1);
        let submit_pool = rayon::ThreadPoolBuilder::new()
            .num_threads(submit_threads)
            .thread_name(|i| format!("sunfarm-submit-{i}"))
            .build()
            .map_err(|e| FarmError::Pool(e.to_string()))?;
        let host = if threads > 0 {
            let exe = match &config.render_exe {
                Some(exe) => exe.clone(),
                None => render_host::default_exe()?,
            };
            Some(render_host::RenderHost::new(render_host::HostConfig {
                exe,
                threads,
                build_limit: config.max_bucket_time,
                max_memory_bytes: config.budget.max_memory_bytes,
                max_rays_per_pixel: config.budget.max_rays_per_pixel,
                max_build_rays: config.budget.max_build_rays,
            }))
        } else {
            None
        };
        let name = config.name.clone().unwrap_or_else(|| match storage {
            Storage::Files => hostname(),
            Storage::Database => format!("{}-{}", hostname(), std::process::id()),
        });
        let worker_id = config
            .worker_id
            .clone()
            .unwrap_or_else(|| format!("{}:{name}", config.kind.as_str()));
        let (events, _) = broadcast::channel(4096);
        let (outbox, outbox_rx) = match storage {
            Storage::Database => {
                let (tx, rx) = mpsc::unbounded_channel();
                (Some(tx), Some(rx))
            }
            Storage::Files => (None, None),
        };
        let shared = Arc::new(FarmShared {
            threads,
            worker_id,
            store,
            storage,
            outbox,
            pool,
            submit_pool,
            submit_gate: Arc::new(Semaphore::new(SUBMIT_QUEUE)),
            host,
            events,
            metrics: Metrics::new(),
            slots: Mutex::new(HashMap::new()),
            assembling: Mutex::new(HashSet::new()),
            wake: Notify::new(),
            shutdown: CancellationToken::new(),
            dispatcher_done: Mutex::new(None),
            health: Health::default(),
            blob_lock: tokio::sync::Mutex::new(()),
            registry: registry::Registry::new(name.clone(), config.tags.stored()),
            pauses: control::PauseLog::default(),
            config,
        });
        let farm = Farm { shared };
        farm.shared.metrics.set_render_threads(threads);
        farm.recover(&name).await?;
        if let Some(rx) = outbox_rx {
            tokio::spawn(events::run_notifier(farm.clone(), rx));
            tokio::spawn(events::run_listener(farm.clone()));
        }
        // The first probe runs before the scheduler: /readyz is right from the start.
        farm.probe_storage().await;
        tokio::spawn(farm.clone().run_probe());
        if farm.shared.config.kind == ProcessKind::Serve {
            tokio::spawn(farm.clone().run_retention());
        }
        let handle = tokio::spawn(scheduler::run(farm.clone()));
        *farm.shared.dispatcher_done.lock().unwrap() = Some(handle);
        Ok(farm)
    }

    pub fn store(&self) -> &Store {
        &self.shared.store
    }

    pub fn config(&self) -> &FarmConfig {
        &self.shared.config
    }

    pub fn threads(&self) -> usize {
        self.shared.threads
    }

    /// This process's lease owner id.
    pub fn worker_id(&self) -> &str {
        &self.shared.worker_id
    }

    pub fn metrics(&self) -> &Metrics {
        &self.shared.metrics
    }

    pub fn job_paths(&self, id: &str) -> JobPaths {
        JobPaths {
            dir: self.shared.config.data_dir.join("jobs").join(id),
        }
    }

    pub fn subscribe(&self) -> broadcast::Receiver<FarmEvent> {
        self.shared.events.subscribe()
    }

    /// Fires when shutdown starts.
    pub fn shutdown_token(&self) -> CancellationToken {
        self.shared.shutdown.clone()
    }

    pub fn is_shutting_down(&self) -> bool {
        self.shared.shutdown.is_cancelled()
    }

    pub(crate) fn slot(&self, id: &str) -> Arc<JobSlot> {
        let mut slots = self.shared.slots.lock().unwrap();
        slots
            .entry(id.to_string())
            .or_insert_with(|| Arc::new(JobSlot::new()))
            .clone()
    }

    /// Forgets a job's in-memory state (its built scene is freed once the
    /// last in-flight bucket drops it) and, with database storage, this
    /// process's copy of its files.
    pub(crate) fn drop_slot(&self, id: &str) {
        let slot = self.shared.slots.lock().unwrap().remove(id);
        if let Some(slot) = slot {
            slot.canceled.store(true, Ordering::SeqCst);
            if let Some(host) = &self.shared.host {
                host.forget(id);
            }
        }
        self.forget_local_files(id);
    }

    /// Logs one line per job state change and tells SSE clients.
    pub(crate) fn job_changed(&self, id: &str, from: Option<JobStatus>, to: JobStatus) {
        match from {
            Some(from) => tracing::info!(job = %id, %from, %to, "job state changed"),
            None => tracing::info!(job = %id, %to, "job state changed"),
        }
        self.publish(FarmEvent::Status {
            job_id: id.to_string(),
            status: to,
        });
        if to.is_terminal() {
            self.drop_slot(id);
        }
    }

    /// Cancels a queued or rendering job: no further bucket of it starts.
    /// `Ok(None)`: no such job. Otherwise the job after the call and whether
    /// it was this call that canceled it.
    pub async fn cancel(
        &self,
        id: &str,
    ) -> Result<Option<(crate::store::JobRecord, bool)>, FarmError> {
        let before = self.store().job(id).await?;
        let Some(before) = before else {
            return Ok(None);
        };
        // Flag the in-memory slot first, so no queued render of this job starts
        // while the database update is on its way.
        let slot = self.shared.slots.lock().unwrap().get(id).cloned();
        if let Some(slot) = &slot {
            slot.canceled.store(true, Ordering::SeqCst);
        }
        // Buckets of it rendering now stop at their next check.
        if let Some(host) = &self.shared.host {
            host.cancel(id);
        }
        let result = match self.store().cancel_job(id, crate::store::now_ms()).await {
            Ok(result) => result,
            Err(e) => {
                // Not canceled after all: its buckets must render again.
                if let Some(slot) = &slot {
                    slot.canceled.store(false, Ordering::SeqCst);
                }
                return Err(e.into());
            }
        };
        if let Some((_, true)) = &result {
            self.job_changed(id, Some(before.status), JobStatus::Canceled);
        }
        Ok(result)
    }

    /// Cancels (if needed) and removes a job and its files. False: no such job.
    pub async fn delete(&self, id: &str) -> Result<bool, FarmError> {
        if self.cancel(id).await?.is_none() {
            return Ok(false);
        }
        self.drop_slot(id);
        let existed = self.delete_job_rows(id).await?;
        let dir = self.job_paths(id).dir;
        // A bucket still rendering may write its tile while the folder goes:
        // try again briefly (its result is dropped, the row being gone).
        let mut tries = 0;
        loop {
            let d = dir.clone();
            let result = tokio::task::spawn_blocking(move || remove_dir_if_exists(&d))
                .await
                .map_err(|e| FarmError::Pool(e.to_string()))?;
            match result {
                Ok(()) => break,
                Err(_) if tries < 5 => {
                    tries += 1;
                    tokio::time::sleep(std::time::Duration::from_millis(50)).await;
                }
                Err(e) => return Err(e.into()),
            }
        }
        tracing::info!(job = %id, "job deleted");
        self.publish(FarmEvent::Deleted {
            job_id: id.to_string(),
        });
        Ok(existed)
    }

    /// Changes a job's priority; the scheduler uses it from the next claim.
    pub async fn set_priority(
        &self,
        id: &str,
        priority: i64,
    ) -> Result<Option<crate::store::JobRecord>, FarmError> {
        let job = self.store().set_priority(id, priority).await?;
        self.shared.wake.notify_one();
        Ok(job)
    }

    /// Graceful stop of rendering: no more claims, in-flight buckets finish
    /// within the grace period (or their leases are released).
    pub async fn shutdown(&self) {
        self.shared.shutdown.cancel();
        let handle = self.shared.dispatcher_done.lock().unwrap().take();
        if let Some(handle) = handle {
            let _ = handle.await;
        }
        if let Some(host) = &self.shared.host {
            host.stop();
        }
        let _ = self
            .store()
            .worker_stopped(&self.shared.worker_id, crate::store::now_ms())
            .await;
        tracing::info!("scheduler stopped");
    }

    /// Closes the database (after [`Farm::shutdown`] and the HTTP drain).
    pub async fn close(&self) {
        self.store().close().await;
        tracing::info!("database closed");
    }
}

pub(crate) fn remove_dir_if_exists(dir: &Path) -> std::io::Result<()> {
    match std::fs::remove_dir_all(dir) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(e),
        _ => Ok(()),
    }
}

/// Render threads run at a lower CPU priority (nice +10) than the HTTP
/// threads, so the API answers promptly while every core renders. Lowering
/// one's own priority needs no privilege; failure just leaves it unchanged.
pub(crate) fn lower_thread_priority() {
    // SAFETY: plain syscalls on the calling thread's own id.
    unsafe {
        let tid = libc::syscall(libc::SYS_gettid) as libc::id_t;
        libc::setpriority(libc::PRIO_PROCESS, tid, 10);
    }
}

/// This machine's host name (the default lease owner id).
pub fn hostname() -> String {
    let mut buf = [0u8; 256];
    // SAFETY: the buffer is valid for its length; gethostname NUL-terminates
    // within it on success.
    let rc = unsafe { libc::gethostname(buf.as_mut_ptr().cast(), buf.len()) };
    if rc != 0 {
        return "localhost".to_string();
    }
    let end = buf.iter().position(|&b| b == 0).unwrap_or(buf.len());
    String::from_utf8_lossy(&buf[..end]).into_owned()
}
