//! The farm's degraded state: what currently keeps it from storing work
//! (the data folder or the database cannot be written, or buckets and
//! images keep failing to be stored), shared by the scheduler's backoff and
//! `/readyz`. A periodic probe writes a small file under `DATA/` and the
//! worker heartbeat row, so a fault is noticed (and its end too) even when
//! nothing renders.
use super::faults::{self, FaultPoint, IoFaults};
use super::Farm;
use std::io::Write;
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;
use std::time::Instant;

/// One thing that can be wrong.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Concern {
    /// The probe could not create, write, fsync and remove a file under `DATA/`.
    DataFolder,
    /// The probe's write to the database (the worker heartbeat) failed.
    Database,
    /// Storing a bucket, claiming one or writing a final image failed with
    /// a transient fault; cleared by the next success.
    Work,
}

impl Concern {
    const ALL: [Concern; 3] = [Concern::DataFolder, Concern::Database, Concern::Work];

    fn index(self) -> usize {
        self as usize
    }

    fn label(self) -> &'static str {
        match self {
            Concern::DataFolder => "data folder",
            Concern::Database => "database",
            Concern::Work => "storing work",
        }
    }
}

#[derive(Default)]
struct State {
    reasons: [Option<String>; 3],
    since: Option<Instant>,
}

/// The degraded state. One log line when it starts, one when it ends.
#[derive(Default)]
pub struct Health {
    state: Mutex<State>,
    /// Bumped each time the probe sees the data folder or database writable
    /// again: the scheduler then retries at once instead of sleeping out
    /// its backoff.
    recoveries: AtomicU64,
}

impl Health {
    /// Records that `concern` is failing, with why.
    pub fn fault(&self, concern: Concern, reason: String) {
        let mut state = self.state.lock().unwrap();
        if state.since.is_none() {
            state.since = Some(Instant::now());
            tracing::warn!(
                concern = concern.label(),
                reason = %reason,
                "farm degraded: not ready, storing work paused until the fault clears"
            );
        }
        state.reasons[concern.index()] = Some(reason);
    }

    /// Records that `concern` works again.
    pub fn clear(&self, concern: Concern) {
        let mut state = self.state.lock().unwrap();
        if state.reasons[concern.index()].take().is_none() {
            return;
        }
        if concern != Concern::Work {
            self.recoveries.fetch_add(1, Ordering::SeqCst);
        }
        if state.reasons.iter().all(Option::is_none) {
            let lasted = state
                .since
                .take()
                .map_or(0, |t| t.elapsed().as_millis() as u64);
            tracing::info!(lasted_ms = lasted, "farm healthy again");
        }
    }

    /// Why the farm is degraded (`None`: it is not).
    pub fn degraded(&self) -> Option<String> {
        let state = self.state.lock().unwrap();
        let parts: Vec<String> = Concern::ALL
            .iter()
            .filter_map(|c| {
                state.reasons[c.index()]
                    .as_ref()
                    .map(|r| format!("{}: {r}", c.label()))
            })
            .collect();
        (!parts.is_empty()).then(|| parts.join("; "))
    }

    /// Whether the probe currently finds the data folder or database unwritable.
    pub fn storage_down(&self) -> bool {
        let state = self.state.lock().unwrap();
        state.reasons[Concern::DataFolder.index()].is_some()
            || state.reasons[Concern::Database.index()].is_some()
    }

    pub fn recoveries(&self) -> u64 {
        self.recoveries.load(Ordering::SeqCst)
    }
}

/// Creates, writes, fsyncs and removes a small file in `dir`.
fn write_probe(dir: &Path, faults: Option<&IoFaults>) -> std::io::Result<()> {
    faults::check(faults, FaultPoint::Probe)?;
    let path = dir.join(format!(".write-probe-{}", std::process::id()));
    let written = std::fs::File::create(&path).and_then(|mut f| {
        f.write_all(b"sunfarm write probe\n")?;
        f.sync_all()
    });
    let removed = std::fs::remove_file(&path);
    written.and(removed)
}

impl Farm {
    /// The farm's degraded state.
    pub fn health(&self) -> &Health {
        &self.shared.health
    }

    /// Why the farm cannot take work now (`None`: it can).
    pub fn degraded(&self) -> Option<String> {
        self.shared.health.degraded()
    }

    /// One probe of the data folder and the database.
    pub(crate) async fn probe_storage(&self) {
        let health = &self.shared.health;
        let before = health.recoveries();
        let dir = self.shared.config.data_dir.clone();
        let faults = self.shared.config.io_faults.clone();
        let data = tokio::task::spawn_blocking(move || write_probe(&dir, faults.as_deref())).await;
        match data {
            Ok(Ok(())) => health.clear(Concern::DataFolder),
            Ok(Err(e)) => health.fault(Concern::DataFolder, format!("cannot write: {e}")),
            Err(e) => health.fault(Concern::DataFolder, format!("probe did not run: {e}")),
        }
        let beat = self
            .store()
            .worker_heartbeat(&self.shared.worker_id, crate::store::now_ms())
            .await;
        match beat {
            Ok(()) => health.clear(Concern::Database),
            Err(e) => health.fault(Concern::Database, format!("cannot write: {e}")),
        }
        if health.recoveries() != before {
            self.shared.wake.notify_one();
        }
    }

    /// Probes every `health_probe_interval` until shutdown (the first probe
    /// runs at start-up).
    pub(crate) async fn run_probe(self) {
        let every = self.shared.config.health_probe_interval;
        let shutdown = self.shared.shutdown.clone();
        loop {
            tokio::select! {
                _ = tokio::time::sleep(every) => {}
                _ = shutdown.cancelled() => break,
            }
            self.probe_storage().await;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn degraded_until_every_concern_clears() {
        let h = Health::default();
        assert_eq!(h.degraded(), None);
        h.fault(Concern::DataFolder, "No space left on device".into());
        h.fault(Concern::Work, "storing tile".into());
        assert!(h.storage_down());
        let why = h.degraded().unwrap();
        assert!(why.contains("data folder: No space"), "{why}");
        assert!(why.contains("storing work"), "{why}");
        h.clear(Concern::DataFolder);
        assert_eq!(h.recoveries(), 1);
        assert!(!h.storage_down());
        assert!(h.degraded().is_some());
        h.clear(Concern::Work);
        h.clear(Concern::Work);
        assert_eq!(h.degraded(), None);
        assert_eq!(h.recoveries(), 1);
    }

    #[test]
    fn probe_fails_while_faults_are_injected() {
        let dir = tempfile::tempdir().unwrap();
        let faults = IoFaults::new();
        write_probe(dir.path(), Some(&faults)).unwrap();
        faults.fail_with(libc::ENOSPC);
        assert!(write_probe(dir.path(), Some(&faults)).is_err());
        faults.clear();
        write_probe(dir.path(), Some(&faults)).unwrap();
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
        assert!(write_probe(&dir.path().join("gone"), None).is_err());
    }
}
