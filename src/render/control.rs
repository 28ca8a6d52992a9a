//! Cooperative stop for long render work: a flag shared by everything done
//! for one job (cancel, delete, pause, shutdown) plus an optional deadline
//! for one piece of work (the per-bucket time limit). Loops that can run
//! long (the tile loop of a bucket, sample loops, photon emission, the
//! irradiance-cache prepass, IGI sets, BVH and tessellation steps) call
//! [`RenderControl::check`] every so often and return early with
//! [`Interrupted`]; the caller throws the partial result away.
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

/// Why render work stopped before it was done.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum Interrupted {
    /// The job was canceled, deleted or paused, or the process is stopping.
    #[error("canceled")]
    Canceled,
    /// The work ran past its deadline.
    #[error("time limit exceeded")]
    TimedOut,
}

/// A stop flag (shared by clones) and an optional deadline (per clone).
/// The default never stops.
#[derive(Clone, Debug, Default)]
pub struct RenderControl {
    stop: Option<Arc<AtomicBool>>,
    deadline: Option<Instant>,
}

impl RenderControl {
    /// A control that stops when [`cancel`](Self::cancel) is called on it or a clone.
    pub fn new() -> RenderControl {
        RenderControl {
            stop: Some(Arc::new(AtomicBool::new(false))),
            deadline: None,
        }
    }

    /// A never-stopping control (what `BuiltScene::render_bucket` uses).
    pub fn none() -> RenderControl {
        RenderControl::default()
    }

    /// The same stop flag, with a deadline.
    pub fn with_deadline(&self, deadline: Instant) -> RenderControl {
        RenderControl {
            stop: self.stop.clone(),
            deadline: Some(deadline),
        }
    }

    /// Stops every holder of this flag at its next check.
    pub fn cancel(&self) {
        if let Some(stop) = &self.stop {
            stop.store(true, Ordering::Relaxed);
        }
    }

    pub fn is_canceled(&self) -> bool {
        self.stop
            .as_ref()
            .is_some_and(|s| s.load(Ordering::Relaxed))
    }

    /// `Err` once the flag is set or the deadline has passed. Cheap (one
    /// atomic load and, with a deadline, one clock read): call it every few
    /// thousand rays, not per ray.
    #[inline]
    pub fn check(&self) -> Result<(), Interrupted> {
        if self.is_canceled() {
            return Err(Interrupted::Canceled);
        }
        match self.deadline {
            Some(d) if Instant::now() >= d => Err(Interrupted::TimedOut),
            _ => Ok(()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn stop_is_shared_deadline_is_not() {
        let c = RenderControl::new();
        let late = c.with_deadline(Instant::now() + Duration::from_secs(3600));
        let past = c.with_deadline(Instant::now() - Duration::from_millis(1));
        assert_eq!(c.check(), Ok(()));
        assert_eq!(late.check(), Ok(()));
        assert_eq!(past.check(), Err(Interrupted::TimedOut));
        late.cancel();
        assert_eq!(c.check(), Err(Interrupted::Canceled));
        assert_eq!(RenderControl::none().check(), Ok(()));
        RenderControl::none().cancel();
    }
}
