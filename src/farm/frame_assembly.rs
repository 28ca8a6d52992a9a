//! Per-frame assembly of sequence jobs: as soon as a frame's last bucket is
//! stored, one process (claimed like a lease, in `job_frames`) writes the
//! frame's `image.exr` and `image.png` into `DATA/jobs/ID/frames/N/` (and
//! stores them with database storage) and marks the frame done. When the
//! last frame is done, the job completes through the ordinary job assembly,
//! which for a sequence writes nothing more.
use super::faults::Backoff;
use super::health::Concern;
use super::{worker, Farm, FarmError, FarmEvent};
use crate::store::{now_ms, JobStatus};

impl Farm {
    /// After bucket `idx` of `frame` was stored: assembles the frame once
    /// none of its buckets is left. Best effort: a failed look-up is made
    /// good by [`Farm::resume_frame_assemblies`].
    pub(super) async fn frame_bucket_done(&self, id: &str, frame: i64, idx: i64) {
        let layout = self.slot(id).scene.get().cloned();
        let range = match layout.as_ref().and_then(|l| l.frame_of(idx)) {
            Some(f) => (f.first_idx, f.first_idx + f.buckets),
            None => match self.store().frame(id, frame).await {
                Ok(Some(f)) => (f.first_idx, f.first_idx + f.buckets),
                _ => return,
            },
        };
        match self
            .store()
            .open_buckets_between(id, range.0, range.1)
            .await
        {
            Ok(0) => self.spawn_frame_assembly(id.to_string(), frame),
            Ok(_) => {}
            Err(e) => {
                tracing::warn!(job = %id, frame, error = %e, "checking a frame's buckets failed")
            }
        }
    }

    /// Assembles frames whose buckets are all done but whose images are
    /// missing (a crash between a frame's last bucket and its images).
    pub(super) async fn resume_frame_assemblies(&self) {
        match self
            .store()
            .frames_awaiting_assembly(&self.shared.worker_id, now_ms())
            .await
        {
            Ok(frames) => frames
                .into_iter()
                .for_each(|(id, frame)| self.spawn_frame_assembly(id, frame)),
            Err(e) => tracing::error!(error = %e, "looking for frames to assemble failed"),
        }
    }

    fn spawn_frame_assembly(&self, id: String, frame: i64) {
        let key = format!("{id}#{frame}");
        if !self.shared.assembling.lock().unwrap().insert(key.clone()) {
            return;
        }
        let farm = self.clone();
        tokio::spawn(async move {
            let mut backoff = Backoff::standard();
            let shutdown = farm.shared.shutdown.clone();
            loop {
                match farm.assemble_frame(&id, frame).await {
                    Ok(()) => break,
                    Err(e) => {
                        let wait = backoff.fail();
                        tracing::warn!(job = %id, frame, error = %e, retry_in_ms = wait.as_millis() as u64, "assembling a frame met a transient fault; will retry");
                        farm.health().fault(
                            Concern::Work,
                            format!("assembling frame {frame} of job {id}: {e}"),
                        );
                        tokio::select! {
                            _ = tokio::time::sleep(wait) => {}
                            _ = shutdown.cancelled() => break,
                        }
                    }
                }
            }
            farm.shared.assembling.lock().unwrap().remove(&key);
        });
    }

    /// Writes one frame's images and marks it done. `Err`: a transient
    /// fault (retried); a damaged tile fails the job.
    async fn assemble_frame(&self, id: &str, frame: i64) -> Result<(), FarmError> {
        let store = self.store();
        let me = self.shared.worker_id.clone();
        let now = now_ms();
        let lease_ms = self.shared.config.lease.as_millis() as i64;
        match store
            .claim_frame_assembly(id, frame, &me, now, now + lease_ms)
            .await
        {
            Ok(true) => {}
            Ok(false) => return Ok(()),
            Err(e) if e.is_transient() => return Err(e.into()),
            Err(e) => {
                tracing::error!(job = %id, frame, error = %e, "claiming a frame's assembly failed");
                return Ok(());
            }
        }
        let written: Result<bool, FarmError> = async {
            let Some(record) = store.frame(id, frame).await? else {
                return Ok(false);
            };
            let buckets = store.buckets_of_frame(id, &record).await?;
            let (w, h) = (record.width as u32, record.height as u32);
            let film = self.film_of_buckets(id, w, h, &buckets).await?;
            let paths = self.job_paths(id).frame(frame);
            std::fs::create_dir_all(&paths.dir)?;
            let faults = self.shared.config.io_faults.clone();
            // The job's header fields, naming the frame's own scene file and
            // camera (kept per frame at submission).
            let Some(job) = store.job(id).await? else {
                return Ok(false);
            };
            let mut meta = self.exr_metadata(&job).await;
            meta.scene = Some(record.scene_file.clone());
            meta.camera = record.camera.as_deref().and_then(|json| {
                serde_json::from_str(json)
                    .map_err(|e| {
                        tracing::warn!(job = %id, frame, error = %e, "unreadable frame camera; left out of the header");
                    })
                    .ok()
            });
            let exr = self.shared.config.exr;
            self.on_assembly_pool(move || {
                worker::write_final_images(&paths, &film, (&exr, &meta), faults.as_deref())
            })
            .await
            .map_err(FarmError::Pool)??;
            Ok(true)
        }
        .await;
        match written {
            Ok(false) => Ok(()),
            Ok(true) => match self.store_frame(id, frame, &me).await {
                Ok(true) => {
                    self.health().clear(Concern::Work);
                    if let Ok(Some(job)) = store.job(id).await {
                        if let Some(frames) = &job.frames {
                            self.publish(FarmEvent::Frame {
                                job_id: id.to_string(),
                                frame,
                                frames_done: frames.done,
                                frames_total: frames.count,
                            });
                            if frames.done == frames.count {
                                self.spawn_assembly(id.to_string());
                            }
                        }
                    }
                    Ok(())
                }
                Ok(false) => Ok(()),
                Err(e) if e.is_transient() => Err(e.into()),
                Err(e) => {
                    tracing::error!(job = %id, frame, error = %e, "completing a frame failed");
                    Ok(())
                }
            },
            Err(e) if e.is_transient() => Err(e),
            Err(e) => {
                let message = format!("assembling frame {frame} failed: {e}");
                if let Ok(true) = store.fail_job(id, &message, now_ms()).await {
                    tracing::error!(job = %id, error = %message, "job failed");
                    self.job_changed(id, Some(JobStatus::Rendering), JobStatus::Failed);
                }
                Ok(())
            }
        }
    }
}
