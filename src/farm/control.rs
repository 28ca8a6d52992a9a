//! Job control: pause, resume, requeue, the ETA, retention and bulk delete.
//!
//! Pause stops new buckets of a job from starting: claims only take
//! buckets of `queued` and `rendering` jobs. Buckets already rendering
//! finish and are kept (their tiles are stored as usual), so no work is
//! lost and nothing is sent to the render process: its per-job tombstone
//! (set by cancel and forget) is never involved. Requeue reopens a job
//! whose slot was dropped when it ended; the render process only refuses
//! renders requested before the job ended (see `render_process`), so the
//! new attempt's buckets render.
use super::{Farm, FarmError, FarmEvent};
use crate::store::{now_ms, JobRecord, JobStatus, Requeue};
use std::collections::HashMap;
use std::sync::Mutex;
use std::time::Duration;

/// The throughput window of the ETA: buckets finished in the last minute.
pub const ETA_WINDOW: Duration = Duration::from_secs(60);

/// Job statuses whose old jobs `--retain-*` removes, with their limits.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Retention {
    pub completed: Option<Duration>,
    pub failed: Option<Duration>,
    pub canceled: Option<Duration>,
}

impl Retention {
    fn rules(&self) -> impl Iterator<Item = (JobStatus, Duration)> {
        [
            (JobStatus::Completed, self.completed),
            (JobStatus::Failed, self.failed),
            (JobStatus::Canceled, self.canceled),
        ]
        .into_iter()
        .filter_map(|(status, keep)| keep.map(|keep| (status, keep)))
    }

    pub fn is_empty(&self) -> bool {
        self.rules().next().is_none()
    }

    /// How often the sweep runs: a quarter of the shortest retention,
    /// between 250 ms and a minute (jobs outlive their retention by at
    /// most that).
    fn interval(&self) -> Duration {
        let shortest = self.rules().map(|(_, d)| d).min().unwrap_or(ETA_WINDOW);
        (shortest / 4).clamp(Duration::from_millis(250), Duration::from_secs(60))
    }
}

/// How long the pauses of a resumed job are remembered: well past the ETA
/// window and the buckets that may still count in it.
const PAUSE_MEMORY_MS: i64 = 10 * 60 * 1000;
/// Pauses remembered per job (the oldest are forgotten first).
const PAUSES_KEPT: usize = 16;

/// When jobs were paused, as this process learnt it from their status
/// events (its own and, with PostgreSQL, every other process's), so the
/// ETA's throughput leaves paused time out. A process started while a job
/// was paused does not know when that pause began: it counts, for at most
/// the ETA window.
#[derive(Default)]
pub(crate) struct PauseLog {
    jobs: Mutex<HashMap<String, Vec<Pause>>>,
}

/// (paused at, resumed at) in ms; a job's last pause may still be open.
type Pause = (i64, Option<i64>);

impl PauseLog {
    /// Notes a status change (or deletion) of a job at `now` (ms).
    pub(crate) fn note(&self, event: &FarmEvent, now: i64) {
        let (job_id, status) = match event {
            FarmEvent::Status { job_id, status } => (job_id, Some(*status)),
            FarmEvent::Deleted { job_id } => (job_id, None),
            _ => return,
        };
        let mut jobs = self.jobs.lock().unwrap();
        match status {
            Some(JobStatus::Paused) => {
                let spans = jobs.entry(job_id.clone()).or_default();
                if spans.last().is_none_or(|(_, end)| end.is_some()) {
                    spans.push((now, None));
                }
                if spans.len() > PAUSES_KEPT {
                    spans.remove(0);
                }
            }
            Some(status) if !status.is_terminal() => {
                if let Some((_, end @ None)) = jobs.get_mut(job_id).and_then(|s| s.last_mut()) {
                    *end = Some(now);
                }
            }
            _ => {
                jobs.remove(job_id);
            }
        }
        jobs.retain(|_, spans| {
            spans
                .iter()
                .any(|(_, end)| end.is_none_or(|end| now - end < PAUSE_MEMORY_MS))
        });
    }

    /// Milliseconds job `id` spent in ended pauses between `from` and `to`
    /// (the ETA is asked of rendering jobs: a pause still open there is
    /// one whose resume this process missed, and it is not left out).
    pub(crate) fn paused_within(&self, id: &str, from: i64, to: i64) -> i64 {
        let jobs = self.jobs.lock().unwrap();
        jobs.get(id).map_or(0, |spans| {
            spans
                .iter()
                .filter_map(|&(start, end)| Some((end?.min(to) - start.max(from)).max(0)))
                .sum()
        })
    }
}

/// Ids deleted per bulk-delete query, so memory stays bounded.
const DELETE_BATCH: i64 = 200;

/// Estimated seconds until a rendering job's buckets are all done.
///
/// Method: the mean render cost of the job's done buckets (thread-ms per
/// bucket) times the buckets left is the work left; the live throughput
/// is the render time of the buckets that finished in the last
/// [`ETA_WINDOW`], divided by the wall time since the earliest of them was
/// claimed less `paused_ms`, the time the job spent paused since then (how
/// fast the farm turns work into finished buckets right now, with however
/// many threads and workers it has). Work left / throughput is the ETA.
/// `None` until a bucket finished inside the window.
pub fn estimate_eta(inputs: &crate::store::EtaInputs, now: i64, paused_ms: i64) -> Option<f64> {
    if inputs.remaining == 0 {
        return Some(0.0);
    }
    let first = inputs.recent_first_start?;
    if inputs.done == 0 || inputs.recent == 0 {
        return None;
    }
    let span_ms = (now - first - paused_ms.max(0)).max(1) as f64;
    // Buckets of no measurable cost (under a millisecond each) still count.
    let mean_cost = (inputs.done_render_ms as f64 / inputs.done as f64).max(1.0);
    let recent_work = (inputs.recent_render_ms as f64).max(inputs.recent as f64);
    let throughput = recent_work / span_ms;
    let left_ms = inputs.remaining as f64 * mean_cost / throughput;
    Some((left_ms / 1000.0).max(0.0))
}

impl Farm {
    /// `POST /v1/jobs/{id}/pause`. `Ok(None)`: no such job; else the job
    /// after the call and whether this call paused it.
    pub async fn pause(&self, id: &str) -> Result<Option<(JobRecord, bool)>, FarmError> {
        let Some(before) = self.store().job(id).await? else {
            return Ok(None);
        };
        let result = self.store().pause_job(id).await?;
        if let Some((_, true)) = &result {
            self.job_changed(id, Some(before.status), JobStatus::Paused);
        }
        Ok(result)
    }

    /// `POST /v1/jobs/{id}/resume`: a paused job renders again.
    pub async fn resume(&self, id: &str) -> Result<Option<(JobRecord, bool)>, FarmError> {
        let result = self.store().resume_job(id, now_ms()).await?;
        if let Some((job, true)) = &result {
            self.job_changed(id, Some(JobStatus::Paused), job.status);
            self.reopened(job);
        }
        Ok(result)
    }

    /// `POST /v1/jobs/{id}/requeue[?all=true]` on a failed or canceled job.
    pub async fn requeue(
        &self,
        id: &str,
        what: Requeue,
    ) -> Result<Option<(JobRecord, bool)>, FarmError> {
        let Some(before) = self.store().job(id).await? else {
            return Ok(None);
        };
        let result = self.store().requeue_job(id, what, now_ms()).await?;
        if let Some((job, true)) = &result {
            tracing::info!(job = %id, attempt = job.attempts, all = what == Requeue::All, "job requeued");
            // What this process held of the ended attempt goes (it was
            // dropped when the job ended, unless that raced with a bucket).
            self.drop_slot(id);
            self.job_changed(id, Some(before.status), job.status);
            self.reopened(job);
        }
        Ok(result)
    }

    /// A job renders again (resumed, requeued): claims may take it, and a
    /// job with nothing left to render is assembled.
    fn reopened(&self, job: &JobRecord) {
        self.restart_marking(&job.id, job.status);
        self.shared.wake.notify_one();
        if job.buckets_done >= job.buckets_total {
            let farm = self.clone();
            tokio::spawn(async move { farm.resume_assemblies().await });
        }
    }

    /// A job back in `queued` is marked rendering again by its next
    /// claim, here and (through its status event) in every other process.
    pub(super) fn restart_marking(&self, id: &str, status: JobStatus) {
        if status != JobStatus::Queued {
            return;
        }
        let slot = self.shared.slots.lock().unwrap().get(id).cloned();
        if let Some(slot) = slot {
            slot.started
                .store(false, std::sync::atomic::Ordering::SeqCst);
        }
    }

    /// Records a job's wait in the queue (its first attempt's; a requeued
    /// job waited for the operator, not the farm).
    pub(super) async fn observe_queue_wait(&self, id: &str) {
        if let Ok(Some(job)) = self.store().job(id).await {
            if let (Some(start), 1) = (job.started_at, job.attempts) {
                self.metrics().queue_waited(start - job.created_at);
            }
        }
    }

    /// The ETA of `job` (see [`estimate_eta`]); `None` unless rendering.
    pub async fn eta_seconds(&self, job: &JobRecord) -> Result<Option<f64>, FarmError> {
        if job.status != JobStatus::Rendering {
            return Ok(None);
        }
        let now = now_ms();
        let window = ETA_WINDOW.as_millis() as i64;
        let inputs = self.store().eta_inputs(&job.id, now - window).await?;
        let paused = inputs.recent_first_start.map_or(0, |first| {
            self.shared.pauses.paused_within(&job.id, first, now)
        });
        Ok(estimate_eta(&inputs, now, paused))
    }

    /// Deletes every job in the terminal `status` that finished before
    /// `before` (ms), with its files. Returns how many.
    pub async fn delete_finished(&self, status: JobStatus, before: i64) -> Result<u64, FarmError> {
        let mut deleted = 0;
        loop {
            let ids = self
                .store()
                .jobs_finished_before(status, before, DELETE_BATCH)
                .await?;
            if ids.is_empty() {
                return Ok(deleted);
            }
            for id in ids {
                if self.delete(&id).await? {
                    deleted += 1;
                }
            }
        }
    }

    /// The `--retain-*` sweep, until shutdown.
    pub(super) async fn run_retention(self) {
        let retention = self.shared.config.retention;
        if retention.is_empty() {
            return;
        }
        let mut tick = tokio::time::interval(retention.interval());
        tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        let shutdown = self.shutdown_token();
        loop {
            tokio::select! {
                _ = tick.tick() => {}
                _ = shutdown.cancelled() => return,
            }
            for (status, keep) in retention.rules() {
                let before = now_ms() - keep.as_millis().min(i64::MAX as u128) as i64;
                match self.delete_finished(status, before).await {
                    Ok(0) => {}
                    Ok(n) => tracing::info!(%status, deleted = n, "retention removed old jobs"),
                    Err(e) => tracing::warn!(%status, error = %e, "retention sweep failed"),
                }
            }
        }
    }
}

/// Reactions to other processes' events that job control needs.
pub(super) fn on_remote_status(farm: &Farm, event: &FarmEvent) {
    farm.shared.pauses.note(event, now_ms());
    if let FarmEvent::Status { job_id, status } = event {
        farm.restart_marking(job_id, *status);
    }
}

#[cfg(test)]
mod tests {
    use super::{estimate_eta, PauseLog};
    use crate::farm::FarmEvent;
    use crate::store::{EtaInputs, JobStatus};

    #[test]
    fn eta_is_work_left_over_live_throughput() {
        // 10 buckets of 100 thread-ms done, 4 of them in the last 200 ms
        // of wall time: 2 thread-ms per ms; 10 left = 1000 thread-ms = 0.5 s.
        let inputs = EtaInputs {
            remaining: 10,
            done: 10,
            done_render_ms: 1000,
            recent: 4,
            recent_render_ms: 400,
            recent_first_start: Some(800),
        };
        let eta = estimate_eta(&inputs, 1000, 0).unwrap();
        assert!((eta - 0.5).abs() < 1e-9, "{eta}");
        // Paused for 100 of those 200 ms: twice the throughput, half the ETA.
        let eta = estimate_eta(&inputs, 1000, 100).unwrap();
        assert!((eta - 0.25).abs() < 1e-9, "{eta}");
        assert_eq!(
            estimate_eta(
                &EtaInputs {
                    remaining: 0,
                    ..inputs
                },
                1000,
                0
            ),
            Some(0.0)
        );
        assert_eq!(
            estimate_eta(
                &EtaInputs {
                    recent: 0,
                    recent_first_start: None,
                    ..inputs
                },
                1000,
                0
            ),
            None
        );
    }

    fn status(id: &str, status: JobStatus) -> FarmEvent {
        FarmEvent::Status {
            job_id: id.into(),
            status,
        }
    }

    #[test]
    fn the_pause_log_counts_paused_time_inside_a_span() {
        let log = PauseLog::default();
        log.note(&status("a", JobStatus::Rendering), 0);
        log.note(&status("a", JobStatus::Paused), 100);
        log.note(&status("a", JobStatus::Paused), 150);
        log.note(&status("a", JobStatus::Rendering), 300);
        log.note(&status("a", JobStatus::Paused), 500);
        // 100..300; the pause from 500 on has not ended.
        assert_eq!(log.paused_within("a", 0, 600), 200);
        assert_eq!(log.paused_within("a", 200, 550), 100);
        assert_eq!(log.paused_within("a", 310, 490), 0);
        assert_eq!(log.paused_within("b", 0, 600), 0);
        log.note(&status("a", JobStatus::Queued), 700);
        assert_eq!(log.paused_within("a", 0, 10_000), 400);
        // A final status or a deletion forgets the job.
        log.note(&status("a", JobStatus::Completed), 800);
        assert_eq!(log.paused_within("a", 0, 10_000), 0);
        log.note(&status("c", JobStatus::Paused), 0);
        log.note(&FarmEvent::Deleted { job_id: "c".into() }, 10);
        assert_eq!(log.paused_within("c", 0, 10_000), 0);
    }
}
