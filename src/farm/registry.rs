//! This process's entry in the workers registry: the heartbeat with its
//! counters (buckets rendered, buckets and rays of the last minute), the
//! drain flag, and re-registering when the row was forgotten.
//!
//! The heartbeat runs with the scheduler's lease upkeep (every third of the
//! lease), so a worker silent for a whole lease shows offline while one that
//! is merely busy never does. The drain flag lives in the database (any API
//! replica may set it); the heartbeat reads it back, and a `WorkerDrain`
//! event makes the change take effect at once where the bus delivers it.
use super::{Farm, FarmError, FarmEvent};
use crate::store::{now_ms, WorkerRecord, WorkerReport};
use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// The window of the per-minute counters.
const MINUTE: Duration = Duration::from_secs(60);
/// Most bucket completions remembered for the window (memory bound for
/// tiny buckets at high rates; past it the oldest are summed into the total
/// only).
const MAX_RECENT: usize = 65_536;

#[derive(Default)]
struct Stats {
    buckets: u64,
    /// (when stored, rays) of the buckets of the last minute.
    recent: VecDeque<(Instant, u64)>,
}

/// This process's registry state.
pub(crate) struct Registry {
    /// Its name in the registry (to register again).
    pub name: String,
    /// Stored tags (`,a,b,`).
    pub tags: String,
    pub draining: AtomicBool,
    stats: Mutex<Stats>,
}

impl Registry {
    pub fn new(name: String, tags: String) -> Registry {
        Registry {
            name,
            tags,
            draining: AtomicBool::new(false),
            stats: Mutex::new(Stats::default()),
        }
    }

    /// A bucket of `rays` rays stored by this process.
    pub fn bucket_stored(&self, rays: u64) {
        let mut stats = self.stats.lock().unwrap();
        stats.buckets += 1;
        if stats.recent.len() >= MAX_RECENT {
            stats.recent.pop_front();
        }
        stats.recent.push_back((Instant::now(), rays));
    }

    fn report(&self) -> WorkerReport {
        let mut stats = self.stats.lock().unwrap();
        let now = Instant::now();
        while stats
            .recent
            .front()
            .is_some_and(|(t, _)| now.duration_since(*t) > MINUTE)
        {
            stats.recent.pop_front();
        }
        let rays: u64 = stats.recent.iter().map(|(_, r)| r).sum();
        WorkerReport {
            buckets_rendered: i64::try_from(stats.buckets).unwrap_or(i64::MAX),
            minute_buckets: stats.recent.len() as i64,
            minute_rays: i64::try_from(rays).unwrap_or(i64::MAX),
        }
    }
}

impl Farm {
    /// Whether this process takes no more buckets.
    pub fn is_draining(&self) -> bool {
        self.shared.registry.draining.load(Ordering::SeqCst)
    }

    /// Applies the drain flag to this process.
    pub(super) fn apply_drain(&self, draining: bool) {
        let was = self
            .shared
            .registry
            .draining
            .swap(draining, Ordering::SeqCst);
        if was != draining {
            if draining {
                tracing::info!("draining: no more buckets are taken");
            } else {
                tracing::info!("undrained: taking buckets again");
            }
            self.shared.wake.notify_one();
        }
    }

    /// Writes this process's heartbeat and counters; reads its drain flag.
    pub(super) async fn heartbeat(&self) {
        let shared = &self.shared;
        let report = shared.registry.report();
        let now = now_ms();
        match shared
            .store
            .worker_report(&shared.worker_id, now, report)
            .await
        {
            Ok(Some(draining)) => self.apply_drain(draining),
            Ok(None) => {
                // Forgotten while silent (`DELETE /v1/workers/{id}`): back again.
                tracing::info!("this worker's registry row was removed; registering again");
                if let Err(e) = self.register_self(now).await {
                    tracing::warn!(error = %e, "registering again failed");
                }
            }
            Err(e) => tracing::warn!(error = %e, "worker heartbeat failed"),
        }
    }

    /// Registers this process (start-up, or after its row was removed).
    pub(super) async fn register_self(&self, now: i64) -> Result<(), FarmError> {
        let shared = &self.shared;
        let store = &shared.store;
        let me = &shared.worker_id;
        store
            .register_worker(
                me,
                &shared.registry.name,
                shared.config.kind.as_str(),
                shared.threads as i64,
                now,
            )
            .await?;
        let lease_ms = i64::try_from(shared.config.lease.as_millis()).unwrap_or(i64::MAX);
        store
            .worker_started(me, &shared.registry.tags, lease_ms)
            .await?;
        self.apply_drain(false);
        Ok(())
    }

    /// `POST /v1/workers/{id}/drain` and `/undrain`: sets the flag in the
    /// database and tells the worker. `None`: no such worker.
    pub async fn set_worker_draining(
        &self,
        id: &str,
        draining: bool,
    ) -> Result<Option<WorkerRecord>, FarmError> {
        if !self.store().set_draining(id, draining).await? {
            return Ok(None);
        }
        if id == self.shared.worker_id {
            self.apply_drain(draining);
        }
        self.publish(FarmEvent::WorkerDrain {
            worker_id: id.to_string(),
            draining,
        });
        Ok(self.store().worker(id).await?)
    }
}
