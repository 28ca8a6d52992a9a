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

    /// A shared never-stopping control, for work that borrows one.
    pub fn never() -> &'static RenderControl {
        static NEVER: RenderControl = RenderControl {
            stop: None,
            deadline: None,
        };
        &NEVER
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

/// Calls of [`Ticker::tick`] between two real checks. A tick is one
/// iteration of a sample, photon or light loop (at least a few hundred
/// nanoseconds of work when it traces a ray), so a check every 64 keeps the
/// clock reads of a deadline far below 1% of the work while a stop is seen
/// within microseconds.
pub const TICKS_PER_CHECK: u32 = 64;

/// A countdown over a [`RenderControl`] for hot loops: [`tick`](Self::tick)
/// is one decrement and compare, and every [`TICKS_PER_CHECK`] calls it
/// does a real [`RenderControl::check`]. Once that fails, every later tick
/// says stop, so nested loops unwind one after the other.
#[derive(Debug)]
pub struct Ticker<'a> {
    control: &'a RenderControl,
    left: u32,
    stopped: Option<Interrupted>,
}

impl<'a> Ticker<'a> {
    pub fn new(control: &'a RenderControl) -> Ticker<'a> {
        Ticker {
            control,
            left: TICKS_PER_CHECK,
            stopped: None,
        }
    }

    /// True when the work must stop (now or at an earlier tick).
    #[inline(always)]
    pub fn tick(&mut self) -> bool {
        if self.left > 0 {
            self.left -= 1;
            return false;
        }
        self.poll()
    }

    #[cold]
    #[inline(never)]
    fn poll(&mut self) -> bool {
        if self.stopped.is_some() {
            return true;
        }
        match self.control.check() {
            Ok(()) => {
                self.left = TICKS_PER_CHECK;
                false
            }
            Err(e) => {
                self.stopped = Some(e);
                true
            }
        }
    }

    /// [`tick`](Self::tick) as a `Result`, for loops that return on a stop.
    #[inline(always)]
    pub fn step(&mut self) -> Result<(), Interrupted> {
        if self.tick() {
            return Err(self.stopped.unwrap_or(Interrupted::Canceled));
        }
        Ok(())
    }

    /// A real check now (at a coarse boundary such as a camera tile).
    pub fn check_now(&mut self) -> Result<(), Interrupted> {
        self.left = 0;
        if self.poll() {
            Err(self.stopped.unwrap_or(Interrupted::Canceled))
        } else {
            Ok(())
        }
    }

    /// `Err` when some tick said stop: the work done since is partial.
    pub fn result(&self) -> Result<(), Interrupted> {
        match self.stopped {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }

    pub fn control(&self) -> &'a RenderControl {
        self.control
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

    #[test]
    fn ticker_checks_every_few_ticks_and_stays_stopped() {
        let c = RenderControl::new();
        let mut t = Ticker::new(&c);
        for _ in 0..10 * TICKS_PER_CHECK {
            assert!(!t.tick());
        }
        assert_eq!(t.result(), Ok(()));
        c.cancel();
        // Seen within one round of ticks, then on every tick.
        let n = (0..=TICKS_PER_CHECK).take_while(|_| !t.tick()).count();
        assert!(n <= TICKS_PER_CHECK as usize, "{n}");
        assert!(t.tick() && t.tick());
        assert_eq!(t.result(), Err(Interrupted::Canceled));
        assert_eq!(t.check_now(), Err(Interrupted::Canceled));
        let mut never = Ticker::new(RenderControl::never());
        assert!((0..1000).all(|_| !never.tick()));
        assert_eq!(never.check_now(), Ok(()));
        let late = c.with_deadline(Instant::now() - Duration::from_millis(1));
        let fresh = RenderControl::new().with_deadline(late_deadline());
        assert_eq!(Ticker::new(&fresh).check_now(), Err(Interrupted::TimedOut));
        assert_eq!(Ticker::new(&late).check_now(), Err(Interrupted::Canceled));
    }

    fn late_deadline() -> Instant {
        Instant::now() - Duration::from_millis(1)
    }
}
