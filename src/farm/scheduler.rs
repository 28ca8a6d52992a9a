//! The dispatcher: keeps `threads` buckets (plus a few queued, see
//! [`in_flight_target`]) in flight on the render pool,
//! leasing them from the store in priority order, and records each result.
//!
//! One tokio task owns the in-flight count. A claimed bucket goes through
//! three steps: get the job's built scene (cached per job; built on the pool
//! once), render on the pool (tile written and fsynced there), then commit
//! the tile and the database row together. Jobs with fewer buckets left than
//! threads leave room for the next job's buckets, so several render at once.
use super::render_host::{HostOutcome, RenderOrder};
use super::storage::{StagedTile, Storage};
use super::worker::{self, RenderOutcome};
use super::{Farm, FarmEvent};
use crate::store::{now_ms, BucketClaim, CompleteOutcome, FailOutcome, JobStatus};
use std::collections::HashSet;
use std::sync::atomic::Ordering;
use std::time::Duration;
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
    farm.resume_assemblies().await;

    loop {
        if stopping_at.is_none() {
            while in_flight < target {
                match shared
                    .store
                    .claim_bucket(&shared.worker_id, now_ms(), lease_ms)
                    .await
                {
                    Ok(Some(claim)) => {
                        in_flight += 1;
                        leased.insert((claim.job_id.clone(), claim.idx));
                        shared.metrics.in_flight.set(in_flight as i64);
                        tokio::spawn(start_bucket(farm.clone(), claim, tx.clone()));
                    }
                    Ok(None) => break,
                    Err(e) => {
                        tracing::error!(error = %e, "claiming a bucket failed");
                        tokio::time::sleep(Duration::from_millis(500)).await;
                        break;
                    }
                }
            }
        } else if in_flight == 0 {
            break;
        }
        let grace_end = stopping_at.unwrap_or_else(Instant::now);
        tokio::select! {
            Some(done) = rx.recv() => {
                in_flight -= 1;
                leased.remove(&(done.claim.job_id.clone(), done.claim.idx));
                shared.metrics.in_flight.set(in_flight as i64);
                farm.record(done).await;
            }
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

async fn prepare_and_render(farm: &Farm, claim: &BucketClaim) -> RenderOutcome {
    let id = claim.job_id.clone();
    let slot = farm.slot(&id);
    if !slot.started.swap(true, Ordering::SeqCst) {
        match farm.store().mark_rendering(&id, now_ms()).await {
            Ok(true) => farm.job_changed(&id, Some(JobStatus::Queued), JobStatus::Rendering),
            Ok(false) => {}
            Err(e) => return RenderOutcome::Transient(format!("database: {e}")),
        }
    }
    let Some(host) = &farm.shared.host else {
        return RenderOutcome::Skipped;
    };
    // A failed lookup is not kept: the next bucket tries again.
    let scene = slot
        .scene
        .get_or_try_init(|| async {
            let job = match farm.store().job(&id).await {
                Ok(Some(job)) => job,
                // Deleted meanwhile: nothing to render.
                Ok(None) => return Err(None),
                Err(e) => return Err(Some(format!("database: {e}"))),
            };
            let scene = farm.local_scene(&id, &job.scene_file).await.map_err(Some)?;
            Ok((scene, job.buckets_total))
        })
        .await
        .cloned();
    let (scene, buckets_total) = match scene {
        Ok(found) => found,
        Err(Some(message)) => return RenderOutcome::Transient(message),
        Err(None) => return RenderOutcome::Skipped,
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
            tile: temp.clone(),
            limit: config.max_bucket_time,
            inject_panic,
            inject_abort,
        })
        .await;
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
    async fn record(&self, done: Finished) {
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
                        });
                        if done == total && status == JobStatus::Rendering {
                            self.spawn_assembly(id.to_string());
                        }
                    }
                    Ok(CompleteOutcome::LeaseLost) => {
                        tile.discard();
                        tracing::warn!(job = %id, bucket = claim.idx, "lease lost; result dropped");
                    }
                    Err(e) => {
                        tile.discard();
                        tracing::error!(job = %id, bucket = claim.idx, error = %e, "recording bucket failed");
                        let _ = shared.store.release_bucket(id, claim.idx, me).await;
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
                    }
                    Ok(FailOutcome::JobFailed { message }) => {
                        tracing::error!(job = %id, error = %message, "job failed");
                        self.job_changed(id, Some(JobStatus::Rendering), JobStatus::Failed);
                    }
                    Ok(FailOutcome::LeaseLost) => {}
                    Err(e) => tracing::error!(job = %id, error = %e, "recording failure failed"),
                }
            }
            RenderOutcome::Transient(message) => {
                tracing::warn!(job = %id, bucket = claim.idx, error = %message, "bucket interrupted by a transient fault; back to the queue");
                let _ = shared.store.release_bucket(id, claim.idx, me).await;
            }
            RenderOutcome::Skipped => {
                let _ = shared.store.release_bucket(id, claim.idx, me).await;
            }
        }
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
        let _ = shared.store.worker_heartbeat(&shared.worker_id, now).await;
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
    async fn resume_assemblies(&self) {
        match self
            .store()
            .jobs_awaiting_assembly(&self.shared.worker_id, now_ms())
            .await
        {
            Ok(ids) => ids.into_iter().for_each(|id| self.spawn_assembly(id)),
            Err(e) => tracing::error!(error = %e, "looking for jobs to assemble failed"),
        }
    }

    fn spawn_assembly(&self, id: String) {
        if !self.shared.assembling.lock().unwrap().insert(id.clone()) {
            return;
        }
        let farm = self.clone();
        tokio::spawn(async move {
            farm.assemble(&id).await;
            farm.shared.assembling.lock().unwrap().remove(&id);
        });
    }

    /// Builds `image.exr`/`image.png` from the tiles and completes the job.
    async fn assemble(&self, id: &str) {
        let store = self.store();
        let me = self.shared.worker_id.clone();
        let now = now_ms();
        let lease_ms = self.shared.config.lease.as_millis() as i64;
        match store.claim_assembly(id, &me, now, now + lease_ms).await {
            Ok(true) => {}
            Ok(false) => return,
            Err(e) => {
                tracing::error!(job = %id, error = %e, "claiming assembly failed");
                return;
            }
        }
        let result: Result<(), String> = async {
            let job = store
                .job(id)
                .await
                .map_err(|e| e.to_string())?
                .ok_or("job deleted")?;
            let buckets = store.buckets_of(id).await.map_err(|e| e.to_string())?;
            let film = self.film_of(&job, &buckets).await?;
            let paths = self.job_paths(id);
            std::fs::create_dir_all(&paths.dir).map_err(|e| e.to_string())?;
            self.on_render_pool(move || worker::write_final_images(&paths, &film))
                .await?
        }
        .await;
        match result {
            Ok(()) => match self.store_results(id, &me).await {
                Ok(true) => self.job_changed(id, Some(JobStatus::Rendering), JobStatus::Completed),
                Ok(false) => {}
                Err(e) => tracing::error!(job = %id, error = %e, "completing job failed"),
            },
            Err(message) => {
                let message = format!("assembling the image failed: {message}");
                if let Ok(true) = store.fail_job(id, &message, now_ms()).await {
                    tracing::error!(job = %id, error = %message, "job failed");
                    self.job_changed(id, Some(JobStatus::Rendering), JobStatus::Failed);
                }
            }
        }
    }
}
