//! Reloading the users file: on SIGHUP, and when the file changes (its
//! modification time, size or inode, polled: no file-watching dependency,
//! and it also sees a Kubernetes Secret's symlink swap). A file that does
//! not load leaves the users as they were and is reported; requests in
//! flight keep the identity they authenticated with.
use super::{Directory, UserSet, UsersError};
use std::path::Path;
use std::sync::Arc;
use std::time::{Duration, SystemTime};
use tokio_util::sync::CancellationToken;

/// How often the file's metadata is looked at.
const POLL: Duration = Duration::from_secs(1);

/// What identifies one version of the file on disk.
#[derive(Clone, Debug, PartialEq, Eq)]
struct Stamp {
    modified: Option<SystemTime>,
    len: u64,
    inode: u64,
}

fn stamp(path: &Path) -> Option<Stamp> {
    // `metadata` follows links: a Secret volume swaps a link to a new folder.
    let meta = std::fs::metadata(path).ok()?;
    #[cfg(unix)]
    let inode = std::os::unix::fs::MetadataExt::ino(&meta);
    #[cfg(not(unix))]
    let inode = 0;
    Some(Stamp {
        modified: meta.modified().ok(),
        len: meta.len(),
        inode,
    })
}

/// Why a reload ran (for the log line and the audit entry).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Trigger {
    Signal,
    Changed,
}

impl Trigger {
    pub fn as_str(self) -> &'static str {
        match self {
            Trigger::Signal => "sighup",
            Trigger::Changed => "file changed",
        }
    }
}

/// Watches `dir`'s file until `stop`; `report` hears every reload's result.
/// Does nothing without a users file.
pub fn watch(
    dir: Arc<Directory>,
    stop: CancellationToken,
    report: impl Fn(Trigger, &Result<Arc<UserSet>, UsersError>) + Send + 'static,
) {
    let Some(path) = dir.path().map(Path::to_path_buf) else {
        return;
    };
    tokio::spawn(async move {
        #[cfg(unix)]
        let mut hup = match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::hangup()) {
            Ok(s) => Some(s),
            Err(e) => {
                tracing::warn!(error = %e, "no SIGHUP handler; the users file reloads only when it changes");
                None
            }
        };
        let mut last = stamp(&path);
        let mut tick = tokio::time::interval(POLL);
        tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        loop {
            #[cfg(unix)]
            let signal = async {
                match hup.as_mut() {
                    Some(s) => {
                        s.recv().await;
                    }
                    None => std::future::pending::<()>().await,
                }
            };
            #[cfg(not(unix))]
            let signal = std::future::pending::<()>();
            let trigger = tokio::select! {
                _ = stop.cancelled() => return,
                _ = signal => {
                    // The file as of this reload; no second one for it.
                    last = stamp(&path);
                    Trigger::Signal
                }
                _ = tick.tick() => {
                    let now = stamp(&path);
                    if now == last {
                        continue;
                    }
                    last = now;
                    Trigger::Changed
                }
            };
            let result = dir.reload();
            match &result {
                Ok(set) => tracing::info!(
                    trigger = trigger.as_str(),
                    users = set.len(),
                    "users file reloaded"
                ),
                Err(e) => tracing::error!(
                    trigger = trigger.as_str(),
                    error = %e,
                    "users file not reloaded; the previous users stay"
                ),
            }
            report(trigger, &result);
        }
    });
}
