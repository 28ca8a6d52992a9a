//! Faults that are not a scene's: which I/O errors are worth waiting out,
//! the backoff that paces retries, and a test hook that injects them.
//!
//! A full disk, a shortage of file descriptors or a busy database says
//! nothing about the scene being rendered, so the farm never counts them
//! against a job: the bucket goes back to the queue, the scheduler waits
//! (250 ms doubling to 30 s) and the job continues once the fault is gone.
use std::io;
use std::sync::atomic::{AtomicI32, AtomicU32, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

pub use crate::store::is_transient_io;

/// Exponential backoff: `first`, doubling up to `max`; back to `first`
/// after a success.
#[derive(Clone, Debug)]
pub struct Backoff {
    first: Duration,
    max: Duration,
    failures: u32,
}

impl Backoff {
    pub fn new(first: Duration, max: Duration) -> Backoff {
        Backoff {
            first,
            max: max.max(first),
            failures: 0,
        }
    }

    /// The farm's pacing for transient faults.
    pub fn standard() -> Backoff {
        Backoff::new(Duration::from_millis(250), Duration::from_secs(30))
    }

    /// Records a failure; returns how long to wait before the next try.
    pub fn fail(&mut self) -> Duration {
        // 2^failures, capped before it can overflow.
        let factor = 1u32 << self.failures.min(20);
        self.failures = self.failures.saturating_add(1);
        self.first.saturating_mul(factor).min(self.max)
    }

    pub fn succeed(&mut self) {
        self.failures = 0;
    }

    /// Failures since the last success.
    pub fn failures(&self) -> u32 {
        self.failures
    }
}

/// Where [`IoFaults`] can strike.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FaultPoint {
    /// Moving a rendered tile into place (file storage) or storing it
    /// (database storage).
    TileCommit,
    /// Writing `image.exr`/`image.png`.
    FinalImage,
    /// The readiness probe's write under the data folder.
    Probe,
}

/// Test hook, not reachable from the command line: while switched on, the
/// farm's tile commits, final image writes and data folder probe fail with
/// the chosen OS error (`ENOSPC`, `EMFILE`, …), as a full disk or an fd
/// shortage would make them fail. Every injected failure is logged with
/// its time, so tests can see how retries are spaced.
#[derive(Debug, Default)]
pub struct IoFaults {
    errno: AtomicI32,
    /// Which [`FaultPoint`]s fail (bit per point).
    points: AtomicU32,
    hits: Mutex<Vec<(Instant, FaultPoint)>>,
}

impl FaultPoint {
    const ALL: [FaultPoint; 3] = [
        FaultPoint::TileCommit,
        FaultPoint::FinalImage,
        FaultPoint::Probe,
    ];

    fn bit(self) -> u32 {
        1 << self as u32
    }
}

impl IoFaults {
    pub fn new() -> Arc<IoFaults> {
        Arc::new(IoFaults::default())
    }

    /// Makes every fault point fail with OS error `errno` until [`IoFaults::clear`].
    pub fn fail_with(&self, errno: i32) {
        self.fail_at(errno, &FaultPoint::ALL);
    }

    /// Makes only `points` fail with `errno` (e.g. an fd shortage that the
    /// probe's single file slips through).
    pub fn fail_at(&self, errno: i32, points: &[FaultPoint]) {
        let mask = points.iter().fold(0, |m, p| m | p.bit());
        self.points.store(mask, Ordering::SeqCst);
        self.errno.store(errno, Ordering::SeqCst);
    }

    pub fn clear(&self) {
        self.errno.store(0, Ordering::SeqCst);
        self.points.store(0, Ordering::SeqCst);
    }

    /// The injected failures so far: when, and where.
    pub fn hits(&self) -> Vec<(Instant, FaultPoint)> {
        self.hits.lock().unwrap().clone()
    }

    /// Fails with the current error if the hook is on.
    pub fn check(&self, point: FaultPoint) -> io::Result<()> {
        let errno = self.errno.load(Ordering::SeqCst);
        if errno == 0 || self.points.load(Ordering::SeqCst) & point.bit() == 0 {
            return Ok(());
        }
        self.hits.lock().unwrap().push((Instant::now(), point));
        Err(io::Error::from_raw_os_error(errno))
    }
}

/// [`IoFaults::check`] on an optional hook.
pub(crate) fn check(faults: Option<&IoFaults>, point: FaultPoint) -> io::Result<()> {
    faults.map_or(Ok(()), |f| f.check(point))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn classifies_os_errors() {
        for code in [libc::ENOSPC, libc::EMFILE, libc::ENFILE, libc::EIO] {
            assert!(
                is_transient_io(&io::Error::from_raw_os_error(code)),
                "{code}"
            );
        }
        for code in [libc::ENOENT, libc::EACCES, libc::EISDIR, libc::EINVAL] {
            assert!(
                !is_transient_io(&io::Error::from_raw_os_error(code)),
                "{code}"
            );
        }
        assert!(!is_transient_io(&io::Error::other("bad tile")));
        assert!(is_transient_io(&io::Error::from(
            io::ErrorKind::StorageFull
        )));
    }

    #[test]
    fn backoff_doubles_caps_and_resets() {
        let mut b = Backoff::standard();
        let waits: Vec<u64> = (0..10).map(|_| b.fail().as_millis() as u64).collect();
        assert_eq!(
            waits,
            [250, 500, 1000, 2000, 4000, 8000, 16000, 30000, 30000, 30000]
        );
        for _ in 0..100 {
            assert_eq!(b.fail(), Duration::from_secs(30));
        }
        b.succeed();
        assert_eq!(b.fail(), Duration::from_millis(250));
    }

    #[test]
    fn injected_faults_switch_on_and_off() {
        let f = IoFaults::new();
        assert!(f.check(FaultPoint::Probe).is_ok());
        f.fail_with(libc::ENOSPC);
        let e = f.check(FaultPoint::TileCommit).unwrap_err();
        assert_eq!(e.raw_os_error(), Some(libc::ENOSPC));
        assert!(is_transient_io(&e));
        f.clear();
        assert!(f.check(FaultPoint::FinalImage).is_ok());
        assert_eq!(f.hits().len(), 1);
        assert_eq!(f.hits()[0].1, FaultPoint::TileCommit);
        f.fail_at(libc::EMFILE, &[FaultPoint::TileCommit]);
        assert!(f.check(FaultPoint::Probe).is_ok());
        let e = f.check(FaultPoint::TileCommit).unwrap_err();
        assert_eq!(e.raw_os_error(), Some(libc::EMFILE));
    }
}
