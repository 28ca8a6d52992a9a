//! The dispatcher: keeps `threads` buckets (plus a few queued, see
//! [`in_flight_target`]) in flight in the render process,
//! leasing them from the store in priority order, and records each result.
//!
//! One tokio task owns the in-flight count. A claimed bucket goes through
//! three steps: find the job's local scene (once per job), have the render
//! process build (once per job) and render it, writing and fsyncing the
//! tile, then commit the tile and the database row together. Jobs with fewer buckets left than
//! threads leave room for the next job's buckets, so several render at once.
//!
//! Transient faults (a full disk, no free descriptors, a busy or full
//! database) while claiming, storing or assembling never count against a
//! job: the bucket goes back to the queue and claims pause with an
//! exponential [`Backoff`]; then a single bucket probes whether storing
//! works again before all threads are filled. Only render errors count
//! toward a bucket's retries.
use super::faults::Backoff;
use super::health::Concern;
use super::render_host::{HostOutcome, RenderOrder};
use super::storage::{StagedTile, Storage};
use super::worker::{self, RenderOutcome};
use super::{Farm, FarmError, FarmEvent};
use crate::store::{now_ms, BucketClaim, CompleteOutcome, FailOutcome, JobStatus};
use std::collections::HashSet;
use std::sync::atomic::Ordering;
use tokio::sync::mpsc;
use tokio::time::Instant;

/// Buckets to hold for `threads` render threads: a quarter more than
/// threads, so while the dispatcher records one result and claims the next
/// bucket (database round trips) the threads render queued buckets instead
/// of waiting.
pub(super) fn in_flight_target(threads: usize) -> usize {
    threads + threads.div_ceil(4)
}

/// A finished in-flight bucket, reported back to the dispatcher.
struct Finished {
    claim: BucketClaim,
    outcome: RenderOutcome,
}

/// What recording a finished bucket showed about the farm's storage.
enum Stored {
    /// A tile was stored: storage works.
    Ok,
    /// Storing or recording failed with a fault that is not the scene's.
    Fault(String),
    /// Neither (a render failure, a lost lease, a skipped bucket).
    Nothing,
}

/// The dispatcher's pacing after transient faults.
struct Pacing {
    backoff: Backoff,
    /// No claims before this.
    paused_until: Option<Instant>,
    /// [`super::Health::recoveries`] last seen: when the probe sees storage
    /// writable again, the pause ends early.
    recoveries_seen: u64,
}

impl Pacing {
    /// Whether claims may go on now; ends a pause that is over.
    fn may_claim(&mut self, farm: &Farm) -> bool {
        let health = farm.health();
        let recoveries = health.recoveries();
        if recoveries != self.recoveries_seen {
            self.recoveries_seen = recoveries;
            self.paused_until = None;
        }
        if self.paused_until.is_some_and(|t| Instant::now() >= t) {
            self.paused_until = None;
        }
        self.paused_until.is_none() && !health.storage_down()
    }

    /// A transient fault: pause claims. Faults reported while already
    /// paused (other in-flight buckets meeting the same full disk) do not
    /// lengthen the pause.
    fn fault(&mut self, farm: &Farm, what: &str) {
        farm.health().fault(Concern::Work, what.to_string());
        if self.paused_until.is_some_and(|t| t > Instant::now()) {
            return;
        }
        let wait = self.backoff.fail();
        tracing::warn!(
            error = %what,
            retry_in_ms = wait.as_millis() as u64,
            faults_in_a_row = self.backoff.failures(),
            "transient fault; claims paused"
        );
        self.paused_until = Some(Instant::now() + wait);
    }

    /// Storing works (again).
    fn success(&mut self, farm: &Farm) {
        if self.backoff.failures() > 0 {
            tracing::info!("storing buckets works again; claims resume");
        }
        self.backoff.succeed();
        farm.health().clear(Concern::Work);
    }
}

pub(super) async fn run(farm: Farm) {
    let shared = farm.shared.clone();
    let target = in_flight_target(shared.threads);
    let lease_ms = shared.config.lease.as_millis() as i64;
    let (tx, mut rx) = mpsc::unbounded_channel::<Finished>();
    let mut in_flight = 0usize;
    // The buckets being rendered: the leases to renew.
    let mut leased: HashSet<(String, i64)> = HashSet::new();
    let mut stopping_at: Option<Instant> = None;
    // Lease upkeep well within the lease time.
    let mut upkeep = tokio::time::interval(shared.config.lease / 3);
    upkeep.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    let mut pacing = Pacing {
        backoff: Backoff::standard(),
        paused_until: None,
        recoveries_seen: shared.health.recoveries(),
    };
    farm.resume_assemblies().await;

    loop {
        let draining = shared.registry.draining.load(Ordering::SeqCst);
        if draining
            && in_flight == 0
            && stopping_at.is_none()
            && shared.config.kind == super::ProcessKind::Worker
        {
            // Drained: a remote worker exits once its buckets are stored.
            tracing::info!("drained: every bucket in flight is stored; stopping");
            shared.shutdown.cancel();
        }
        if stopping_at.is_none() {
            if !draining && pacing.may_claim(&farm) {
                // After a fault, one bucket at a time until one is stored.
                let limit = if pacing.backoff.failures() > 0 {
                    1
                } else {
                    target
                };
                while in_flight < limit {
                    match shared
                        .store
                        .claim_bucket_tagged(
                            &shared.worker_id,
                            &shared.registry.tags,
                            now_ms(),
                            lease_ms,
                        )
                        .await
                    {
                        Ok(Some(claim)) => {
                            in_flight += 1;
                            leased.insert((claim.job_id.clone(), claim.idx));
                            shared.metrics.leased.set(in_flight as i64);
                            tokio::spawn(start_bucket(farm.clone(), claim, tx.clone()));
                        }
                        Ok(None) => {
                            // Nothing left to try storing with: the fault is
                            // no longer ours to wait out.
                            if in_flight == 0 {
                                pacing.success(&farm);
                            }
                            break;
                        }
                        Err(e) => {
                            pacing.fault(&farm, &format!("claiming a bucket: {e}"));
                            break;
                        }
                    }
                }
            }
        } else if in_flight == 0 {
            break;
        }
        let grace_end = stopping_at.unwrap_or_else(Instant::now);
        let pause_end = pacing.paused_until.unwrap_or_else(Instant::now);
        tokio::select! {
            Some(done) = rx.recv() => {
                in_flight -= 1;
                leased.remove(&(done.claim.job_id.clone(), done.claim.idx));
                shared.metrics.leased.set(in_flight as i64);
                match farm.record(done).await {
                    Stored::Ok => pacing.success(&farm),
                    Stored::Fault(what) => pacing.fault(&farm, &what),
                    Stored::Nothing => {}
                }
            }
            _ = tokio::time::sleep_until(pause_end), if pacing.paused_until.is_some() && stopping_at.is_none() => {}
            _ = shared.wake.notified(), if stopping_at.is_none() => {}
            _ = upkeep.tick() => farm.upkeep(&leased).await,
            _ = shared.shutdown.cancelled(), if stopping_at.is_none() => {
                tracing::info!(in_flight, "shutdown: no more claims; waiting for in-flight buckets");
                stopping_at = Some(Instant::now() + shared.config.shutdown_grace);
            }
            _ = tokio::time::sleep_until(grace_end), if stopping_at.is_some() => {
                tracing::warn!(in_flight, "shutdown grace period over; releasing leases");
                break;
            }
        }
    }
    // Whatever is still rendering is abandoned: its leases go back to the queue.
    match shared.store.release_leases_of(&shared.worker_id).await {
        Ok(n) if n > 0 => tracing::info!(released = n, "released bucket leases"),
        Ok(_) => {}
        Err(e) => tracing::error!(error = %e, "releasing leases failed"),
    }
}

/// Gets the built scene for a claimed bucket and renders it on the pool.
/// Always reports exactly one [`Finished`].
async fn start_bucket(farm: Farm, claim: BucketClaim, tx: mpsc::UnboundedSender<Finished>) {
    let outcome = prepare_and_render(&farm, &claim).await;
    let _ = tx.send(Finished { claim, outcome });
}

/// Adds the renderer's warnings of a job's build to the job (about the
/// scene as a whole, so they name the scene file and no line). Best effort:
/// a failed write loses warnings, never the bucket.
async fn record_build_warnings(farm: &Farm, id: &str, warnings: Vec<String>) {
    let scene_file = match farm.store().job(id).await {
        Ok(Some(job)) => job.scene_file,
        _ => return,
    };
    let list: Vec<serde_json::Value> = warnings
        .into_iter()
        .map(|message| serde_json::json!({ "file": scene_file, "message": message }))
        .collect();
    if let Err(e) = farm.store().add_warnings(id, &list).await {
        tracing::warn!(job = %id, error = %e, "could not record the build's warnings");
    }
}

async fn prepare_and_render(farm: &Farm, claim: &BucketClaim) -> RenderOutcome {
    let id = claim.job_id.clone();
    let slot = farm.slot(&id);
    if !slot.started.swap(true, Ordering::SeqCst) {
        match farm.store().mark_rendering(&id, now_ms()).await {
            Ok(true) => {
                farm.job_changed(&id, Some(JobStatus::Queued), JobStatus::Rendering);
                farm.observe_queue_wait(&id).await;
            }
            Ok(false) => {}
            Err(e) => return RenderOutcome::Transient(format!("database: {e}")),
        }
    }
    let Some(host) = &farm.shared.host else {
        return RenderOutcome::Skipped;
    };
    // A failed lookup is not kept: the next bucket tries again.
    let layout = slot
        .scene
        .get_or_try_init(|| async {
            let job = match farm.store().job(&id).await {
                Ok(Some(job)) => job,
                // Deleted meanwhile: nothing to render.
                Ok(None) => return Err(None),
                Err(e) => return Err(Some(format!("database: {e}"))),
            };
            let scene = farm.local_scene(&id, &job.scene_file).await.map_err(Some)?;
            if job.frames.is_none() {
                return Ok(std::sync::Arc::new(super::JobLayout {
                    scene,
                    buckets_total: job.buckets_total,
                    frames: Vec::new(),
                }));
            }
            let frames = match farm.store().frames_of(&id).await {
                Ok(frames) => frames,
                Err(e) => return Err(Some(format!("database: {e}"))),
            };
            Ok(std::sync::Arc::new(super::JobLayout {
                scene: farm.job_paths(&id).scene_dir(),
                buckets_total: job.buckets_total,
                frames,
            }))
        })
        .await
        .cloned();
    let layout = match layout {
        Ok(found) => found,
        Err(Some(message)) => return RenderOutcome::Transient(message),
        Err(None) => return RenderOutcome::Skipped,
    };
    // A sequence's bucket renders bucket `idx - first_idx` of its frame's scene.
    let (scene, buckets_total, frame_bucket) = match claim.frame {
        None => (layout.scene.clone(), layout.buckets_total, None),
        Some(n) => match layout.frame_of(claim.idx).filter(|f| f.frame == n) {
            Some(f) => (
                layout.scene.join(&f.scene_file),
                f.buckets,
                Some((n, (claim.idx - f.first_idx) as u64)),
            ),
            None => {
                return RenderOutcome::Failed(format!(
                    "bucket {} is not in frame {n} of the job",
                    claim.idx
                ))
            }
        },
    };
    let hooked = |hooks: &[super::PanicInjection]| {
        hooks
            .iter()
            .any(|h| h.bucket as i64 == claim.idx && claim.attempts <= h.times)
    };
    let config = farm.config();
    let (mut inject_panic, mut inject_abort) =
        (hooked(&config.inject_panics), hooked(&config.inject_aborts));
    if inject_panic || inject_abort {
        // Looked up only when a test hook matches the bucket.
        let name = match farm.store().job(&id).await {
            Ok(Some(job)) => job.name,
            _ => String::new(),
        };
        let named = |hooks: &[super::PanicInjection]| {
            hooks.iter().any(|h| {
                h.job_name == name && h.bucket as i64 == claim.idx && claim.attempts <= h.times
            })
        };
        inject_panic = named(&config.inject_panics);
        inject_abort = named(&config.inject_aborts);
    }
    if slot.canceled.load(Ordering::SeqCst) {
        return RenderOutcome::Skipped;
    }
    let paths = farm.job_paths(&id);
    let final_path = paths.tile(claim.idx);
    let temp = super::tiles::temp_path(&final_path);
    if farm.storage() == Storage::Database {
        // The local cache folder; with files storage the job's folder is
        // never re-created here (a deleted job stays deleted).
        if let Err(e) = tokio::fs::create_dir_all(paths.tiles_dir()).await {
            return RenderOutcome::Transient(format!("tile folder: {e}"));
        }
    }
    let outcome = host
        .render(RenderOrder {
            job: id.clone(),
            scene,
            buckets_total: buckets_total as u64,
            bucket: claim.idx as u64,
            frame: frame_bucket,
            tile: temp.clone(),
            limit: config.max_bucket_time,
            inject_panic,
            inject_abort,
            canceled: slot.canceled.clone(),
        })
        .await;
    if let Some(warnings) = host.take_build_warnings(&id) {
        record_build_warnings(farm, &id, warnings).await;
    }
    match outcome {
        HostOutcome::Done { rays, millis } => {
            let tile = match farm.storage() {
                Storage::Files => StagedTile::File {
                    temp,
                    path: final_path,
                },
                Storage::Database => {
                    let bytes = tokio::fs::read(&temp).await;
                    let _ = tokio::fs::remove_file(&temp).await;
                    match bytes {
                        Ok(bytes) => StagedTile::Bytes(bytes),
                        Err(e) => {
                            return RenderOutcome::Transient(format!("reading the tile: {e}"))
                        }
                    }
                }
            };
            RenderOutcome::Rendered { tile, rays, millis }
        }
        HostOutcome::Failed(message) => RenderOutcome::Failed(message),
        HostOutcome::Io(message) => RenderOutcome::Transient(message),
        HostOutcome::Canceled => RenderOutcome::Skipped,
        HostOutcome::BuildFailed(message) => {
            // Building is deterministic: retrying cannot help.
            if let Ok(true) = farm.store().fail_job(&id, &message, now_ms()).await {
                tracing::error!(job = %id, error = %message, "scene build failed");
                farm.job_changed(&id, Some(JobStatus::Rendering), JobStatus::Failed);
            }
            RenderOutcome::Skipped
        }
    }
}

impl Farm {
    /// Records one finished bucket.
    async fn record(&self, done: Finished) -> Stored {
        let Finished { claim, outcome } = done;
        let shared = &self.shared;
        let me = shared.worker_id.as_str();
        let id = claim.job_id.as_str();
        match outcome {
            RenderOutcome::Rendered { tile, rays, millis } => {
                let result = self
                    .record_tile(&claim, &tile, rays as i64, millis as i64)
                    .await;
                match result {
                    Ok(CompleteOutcome::Recorded {
                        done,
                        total,
                        status,
                    }) => {
                        shared.metrics.bucket_rendered(rays, millis);
                        shared.registry.bucket_stored(rays);
                        self.publish(FarmEvent::Bucket {
                            job_id: id.to_string(),
                            index: claim.idx,
                            x: claim.x,
                            y: claim.y,
                            w: claim.w,
                            h: claim.h,
                            buckets_done: done,
                            buckets_total: total,
                            progress: done as f64 / total.max(1) as f64,
                            frame: claim.frame,
                        });
                        if let Some(frame) = claim.frame {
                            self.frame_bucket_done(id, frame, claim.idx).await;
                        }
                        if done == total && status == JobStatus::Rendering {
                            self.spawn_assembly(id.to_string());
                        }
                        Stored::Ok
                    }
                    Ok(CompleteOutcome::LeaseLost) => {
                        tile.discard();
                        tracing::warn!(job = %id, bucket = claim.idx, "lease lost; result dropped");
                        Stored::Nothing
                    }
                    Err(e) => {
                        // Whatever went wrong storing it, it was not the
                        // render: the bucket is queued again, unpenalised.
                        tile.discard();
                        tracing::warn!(job = %id, bucket = claim.idx, error = %e, transient = e.is_transient(), "storing bucket failed; back to the queue");
                        self.release_after_fault(&claim).await;
                        Stored::Fault(format!("storing bucket {} of job {id}: {e}", claim.idx))
                    }
                }
            }
            RenderOutcome::Failed(message) => {
                shared.metrics.bucket_failures.inc();
                let max = shared.config.max_bucket_failures;
                match shared
                    .store
                    .fail_bucket(id, claim.idx, me, &message, max, now_ms())
                    .await
                {
                    Ok(FailOutcome::Retry { failures }) => {
                        tracing::warn!(job = %id, bucket = claim.idx, failures, error = %message, "bucket failed; will retry");
                        Stored::Nothing
                    }
                    Ok(FailOutcome::JobFailed { message }) => {
                        tracing::error!(job = %id, error = %message, "job failed");
                        self.job_changed(id, Some(JobStatus::Rendering), JobStatus::Failed);
                        Stored::Nothing
                    }
                    Ok(FailOutcome::JobEnded | FailOutcome::LeaseLost) => Stored::Nothing,
                    Err(e) => {
                        // Not recorded: the lease runs out and the bucket is
                        // tried again; the failure goes uncounted.
                        tracing::warn!(job = %id, bucket = claim.idx, error = %e, "recording a bucket failure failed");
                        Stored::Fault(format!("recording a failure of job {id}: {e}"))
                    }
                }
            }
            RenderOutcome::Transient(message) => {
                if self.job_ended_here(id) {
                    // Its folder went with a cancel or delete: not a fault.
                    let _ = shared.store.release_bucket(id, claim.idx, me).await;
                    return Stored::Nothing;
                }
                tracing::warn!(job = %id, bucket = claim.idx, error = %message, "bucket interrupted by a transient fault; back to the queue");
                self.release_after_fault(&claim).await;
                Stored::Fault(format!("bucket {} of job {id}: {message}", claim.idx))
            }
            RenderOutcome::Skipped => {
                let _ = shared.store.release_bucket(id, claim.idx, me).await;
                Stored::Nothing
            }
        }
    }

    /// Gives a bucket's lease back after a fault. If the database cannot
    /// take even that, the lease simply expires and the bucket is reclaimed.
    async fn release_after_fault(&self, claim: &BucketClaim) {
        let store = &self.shared.store;
        if let Err(e) = store
            .release_bucket(&claim.job_id, claim.idx, &self.shared.worker_id)
            .await
        {
            tracing::warn!(job = %claim.job_id, bucket = claim.idx, error = %e, "releasing the lease failed; it will expire");
        }
    }

    /// Whether this process saw the job canceled or deleted.
    fn job_ended_here(&self, id: &str) -> bool {
        let slots = self.shared.slots.lock().unwrap();
        slots
            .get(id)
            .is_none_or(|slot| slot.canceled.load(Ordering::SeqCst))
    }

    /// Renewal of the leases of the buckets in flight, reclaiming leases of
    /// dead workers, heartbeat.
    async fn upkeep(&self, leased: &HashSet<(String, i64)>) {
        let shared = &self.shared;
        let now = now_ms();
        let lease_ms = shared.config.lease.as_millis() as i64;
        let leased: Vec<(String, i64)> = leased.iter().cloned().collect();
        if let Err(e) = shared
            .store
            .renew_leases(&shared.worker_id, now + lease_ms, &leased)
            .await
        {
            tracing::error!(error = %e, "renewing leases failed");
        }
        match shared.store.reclaim_expired_leases(now).await {
            Ok(n) if n > 0 => {
                tracing::info!(reclaimed = n, "expired bucket leases returned to the queue");
                shared.wake.notify_one();
            }
            Ok(_) => {}
            Err(e) => tracing::error!(error = %e, "reclaiming leases failed"),
        }
        // The heartbeat with counters and the drain flag (the storage
        // probe writes a plain one too, see `health`).
        self.heartbeat().await;
        self.resume_assemblies().await;
        // Forget in-memory state of jobs that ended by a path that raced with
        // a bucket start.
        let ids: Vec<String> = shared.slots.lock().unwrap().keys().cloned().collect();
        for id in ids {
            if let Ok(job) = shared.store.job(&id).await {
                if job.is_none_or(|j| j.status.is_terminal()) {
                    self.drop_slot(&id);
                }
            }
        }
    }

    /// Assembles jobs whose buckets are all done but whose image is missing
    /// (a crash between the last bucket and the final image).
    pub(super) async fn resume_assemblies(&self) {
        self.resume_frame_assemblies().await;
        match self
            .store()
            .jobs_awaiting_assembly(&self.shared.worker_id, now_ms())
            .await
        {
            Ok(ids) => ids.into_iter().for_each(|id| self.spawn_assembly(id)),
            Err(e) => tracing::error!(error = %e, "looking for jobs to assemble failed"),
        }
    }

    pub(super) fn spawn_assembly(&self, id: String) {
        if !self.shared.assembling.lock().unwrap().insert(id.clone()) {
            return;
        }
        let farm = self.clone();
        tokio::spawn(async move {
            let mut backoff = Backoff::standard();
            let shutdown = farm.shared.shutdown.clone();
            loop {
                match farm.assemble(&id).await {
                    Ok(()) => break,
                    Err(e) => {
                        // The tiles are safe; only the image is missing.
                        let wait = backoff.fail();
                        tracing::warn!(job = %id, error = %e, retry_in_ms = wait.as_millis() as u64, "assembling the image met a transient fault; will retry");
                        farm.health()
                            .fault(Concern::Work, format!("assembling job {id}: {e}"));
                        tokio::select! {
                            _ = tokio::time::sleep(wait) => {}
                            // A later start resumes it (`resume_assemblies`).
                            _ = shutdown.cancelled() => break,
                        }
                    }
                }
            }
            farm.shared.assembling.lock().unwrap().remove(&id);
        });
    }

    /// Builds `image.exr`/`image.png` from the tiles and completes the job.
    /// `Err`: a transient fault; the caller retries later. Anything else
    /// that goes wrong fails the job (a missing or damaged tile).
    async fn assemble(&self, id: &str) -> Result<(), FarmError> {
        let store = self.store();
        let me = self.shared.worker_id.clone();
        let now = now_ms();
        let lease_ms = self.shared.config.lease.as_millis() as i64;
        let claimed = store.claim_assembly(id, &me, now, now + lease_ms).await;
        match claimed {
            Ok(true) => {}
            Ok(false) => return Ok(()),
            Err(e) if e.is_transient() => return Err(e.into()),
            Err(e) => {
                tracing::error!(job = %id, error = %e, "claiming assembly failed");
                return Ok(());
            }
        }
        let mut is_sequence = false;
        let written: Result<(), FarmError> = async {
            let Some(job) = store.job(id).await? else {
                return Ok(());
            };
            if job.frames.is_some() {
                // Every frame's images are written already.
                is_sequence = true;
                return Ok(());
            }
            let buckets = store.buckets_of(id).await?;
            let film = self.film_from_storage(&job, &buckets).await?;
            let paths = self.job_paths(id);
            std::fs::create_dir_all(&paths.dir)?;
            let faults = self.shared.config.io_faults.clone();
            let meta = self.exr_metadata(&job).await;
            let exr = self.shared.config.exr;
            self.on_assembly_pool(move || {
                worker::write_final_images(&paths, &film, (&exr, &meta), faults.as_deref())
            })
            .await
            .map_err(FarmError::Pool)??;
            Ok(())
        }
        .await;
        match written {
            Ok(()) => match self.store_results(id, &me, is_sequence).await {
                Ok(true) => {
                    self.health().clear(Concern::Work);
                    self.job_changed(id, Some(JobStatus::Rendering), JobStatus::Completed);
                    Ok(())
                }
                Ok(false) => Ok(()),
                Err(e) if e.is_transient() => Err(e.into()),
                Err(e) => {
                    tracing::error!(job = %id, error = %e, "completing job failed");
                    Ok(())
                }
            },
            Err(e) if e.is_transient() => Err(e),
            Err(e) => {
                let message = format!("assembling the image failed: {e}");
                if let Ok(true) = store.fail_job(id, &message, now_ms()).await {
                    tracing::error!(job = %id, error = %message, "job failed");
                    self.job_changed(id, Some(JobStatus::Rendering), JobStatus::Failed);
                }
                Ok(())
            }
        }
    }
}
