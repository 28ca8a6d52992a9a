//! The farm process's side of its render process ([`super::render_process`]):
//! starts it, sends it buckets to render, routes its replies back to the
//! waiting bucket tasks, and copes with its death.
//!
//! Why a separate process: a failed allocation aborts a Rust process and
//! cannot be caught, and a render that loops cannot be stopped from outside
//! its thread. With rendering in a child, the HTTP server and the scheduler
//! survive anything a scene does: when the child dies, every bucket it held
//! gets an answer, and the next bucket starts a fresh child.
//!
//! Who is blamed for a crash: when the child was building scenes, the
//! buckets of those jobs (building is where a scene allocates); when it held
//! one bucket, that bucket. Blamed buckets count toward the job's retries.
//! When it held several, nobody can tell which one did it: they all go back
//! to the queue uncounted, as suspects, and each suspect is rendered again
//! alone (no other bucket in flight), so that a crash then is its own. A
//! child that does not stop a bucket within a grace period after its time
//! limit is killed; that bucket is blamed alone.
use super::render_protocol::{Reply, Request};
use std::collections::{HashMap, HashSet};
use std::path::PathBuf;
use std::process::Stdio;
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tokio::io::{AsyncBufReadExt, AsyncWriteExt, BufReader};
use tokio::sync::{mpsc, oneshot};
use tokio::time::Instant;

/// How long past its time limit a bucket may run before its render process
/// is killed (the cooperative stop should take well under a second).
const KILL_GRACE: Duration = Duration::from_secs(10);

/// What the render process made of a bucket.
#[derive(Debug)]
pub(crate) enum HostOutcome {
    /// The tile file is written.
    Done { rays: u64, millis: u64 },
    /// Counts toward the bucket's retries.
    Failed(String),
    /// The scene cannot be built: fail the job.
    BuildFailed(String),
    /// An I/O fault (disk full, no descriptors): retry later, uncounted.
    Io(String),
    /// Stopped by a cancel, or lost with a process that crashed because of
    /// another job: back to the queue, uncounted.
    Canceled,
}

/// One bucket to render.
pub(crate) struct RenderOrder {
    pub job: String,
    pub scene: PathBuf,
    pub buckets_total: u64,
    pub bucket: u64,
    /// A sequence's bucket: its frame and its index in that frame's scene
    /// (`bucket` stays the job-wide index that names it here).
    pub frame: Option<(i64, u64)>,
    pub tile: PathBuf,
    pub limit: Duration,
    pub inject_panic: bool,
    pub inject_abort: bool,
    /// The job's cancel flag, checked where the request is sent: a cancel
    /// flags it before its `Cancel` goes out on the same channel, so a
    /// render sent after a cancel is refused here, and one sent before it
    /// is refused by the render process (see `render_process`).
    pub canceled: Arc<std::sync::atomic::AtomicBool>,
}

/// The buckets a process holds; `closed` once it died and they were answered.
#[derive(Default)]
struct Book {
    closed: bool,
    map: HashMap<u64, Pending>,
}

struct Pending {
    job: String,
    bucket: u64,
    limit: Duration,
    /// Rendered alone (a suspect of an earlier crash).
    solo: bool,
    /// When the watchdog kills the process for this bucket.
    kill_at: Instant,
    reply: oneshot::Sender<HostOutcome>,
}

/// A running render process.
struct Child {
    requests: mpsc::UnboundedSender<Request>,
    pending: Arc<Mutex<Book>>,
    pid: Option<u32>,
    alive: Arc<std::sync::atomic::AtomicBool>,
}

/// Settings of the render processes.
#[derive(Clone, Debug)]
pub(crate) struct HostConfig {
    pub exe: PathBuf,
    pub threads: usize,
    pub build_limit: Duration,
    pub max_memory_bytes: u64,
    pub max_rays_per_pixel: u64,
    pub max_build_rays: u64,
}

pub(crate) struct RenderHost {
    config: HostConfig,
    child: Mutex<Option<Child>>,
    next_id: std::sync::atomic::AtomicU64,
    /// Crashes since the last bucket that rendered; spaces out restarts.
    crashes_in_a_row: Arc<std::sync::atomic::AtomicU32>,
    /// Set by [`RenderHost::stop`]: buckets lost with the process are not blamed.
    stopped: Arc<std::sync::atomic::AtomicBool>,
    /// Buckets in flight at a crash that could not be pinned on one of them.
    suspects: Arc<Mutex<HashSet<(String, u64)>>>,
    /// Held shared by every render, exclusively by a suspect's.
    solo: tokio::sync::RwLock<()>,
    /// The renderer's warnings of builds that ended, until the farm takes
    /// them for the job ([`RenderHost::take_build_warnings`]).
    build_warnings: Arc<Mutex<HashMap<String, Vec<String>>>>,
}

impl RenderHost {
    pub(crate) fn new(config: HostConfig) -> RenderHost {
        RenderHost {
            config,
            child: Mutex::new(None),
            next_id: Default::default(),
            crashes_in_a_row: Default::default(),
            stopped: Default::default(),
            suspects: Default::default(),
            solo: tokio::sync::RwLock::new(()),
            build_warnings: Default::default(),
        }
    }

    /// The warnings of the job's last build, once: the build's reply comes
    /// before the reply of the render that started it.
    pub(crate) fn take_build_warnings(&self, job: &str) -> Option<Vec<String>> {
        self.build_warnings.lock().unwrap().remove(job)
    }

    /// Renders one bucket in the render process (starting one if needed).
    pub(crate) async fn render(&self, order: RenderOrder) -> HostOutcome {
        use std::sync::atomic::Ordering;
        if self.stopped.load(Ordering::SeqCst) {
            return HostOutcome::Canceled;
        }
        let id = self.next_id.fetch_add(1, Ordering::Relaxed);
        let (tx, rx) = oneshot::channel();
        let dead = !is_alive(&self.child.lock().unwrap());
        if dead {
            let crashes = self.crashes_in_a_row.load(Ordering::SeqCst);
            if crashes > 0 {
                // 100 ms, 200 ms, … up to 10 s between restarts of a crashing process.
                let ms = 100u64.saturating_mul(1 << crashes.min(7)).min(10_000);
                tokio::time::sleep(Duration::from_millis(ms)).await;
            }
        }
        let key = (order.job.clone(), order.bucket);
        let solo = self.suspects.lock().unwrap().contains(&key);
        // A suspect renders with nothing else in flight; the others wait.
        let (_shared, _alone) = if solo {
            (None, Some(self.solo.write().await))
        } else {
            (Some(self.solo.read().await), None)
        };
        if let Err(outcome) = self.dispatch(id, order, solo, tx) {
            return outcome;
        }
        rx.await.unwrap_or(HostOutcome::Canceled)
    }

    /// Hands a bucket to the running process, starting one if there is none.
    fn dispatch(
        &self,
        id: u64,
        order: RenderOrder,
        solo: bool,
        tx: oneshot::Sender<HostOutcome>,
    ) -> Result<(), HostOutcome> {
        use std::sync::atomic::Ordering;
        let mut guard = self.child.lock().unwrap();
        if !is_alive(&guard) {
            *guard = None;
            match self.spawn() {
                Ok(child) => *guard = Some(child),
                Err(e) => {
                    self.crashes_in_a_row.fetch_add(1, Ordering::SeqCst);
                    return Err(HostOutcome::Io(format!(
                        "cannot start the render process: {e}"
                    )));
                }
            }
        }
        if order.canceled.load(Ordering::SeqCst) {
            return Err(HostOutcome::Canceled);
        }
        let child = guard.as_ref().expect("started above");
        let pending = Pending {
            job: order.job.clone(),
            bucket: order.bucket,
            limit: order.limit,
            solo,
            kill_at: Instant::now() + order.limit + KILL_GRACE,
            reply: tx,
        };
        {
            let mut book = child.pending.lock().unwrap();
            if book.closed {
                // Died since the check: the next bucket starts a new one.
                let _ = pending.reply.send(HostOutcome::Canceled);
                return Ok(());
            }
            book.map.insert(id, pending);
        }
        let request = Request::Render {
            id,
            job: order.job,
            scene: order.scene,
            buckets_total: order.buckets_total,
            bucket: order.bucket,
            frame: order.frame.map(|(f, _)| f),
            frame_bucket: order.frame.map(|(_, b)| b),
            tile: order.tile,
            limit_ms: order.limit.as_millis().min(u64::MAX as u128) as u64,
            inject_panic: order.inject_panic,
            inject_abort: order.inject_abort,
        };
        // If the writer is gone the process is dying: the reader answers.
        let _ = child.requests.send(request);
        Ok(())
    }

    /// Stops the job's work in the render process within a check interval.
    pub(crate) fn cancel(&self, job: &str) {
        self.send(Request::Cancel {
            job: job.to_string(),
        });
    }

    /// Frees the job's built scene in the render process.
    pub(crate) fn forget(&self, job: &str) {
        self.suspects.lock().unwrap().retain(|(j, _)| j != job);
        self.send(Request::Forget {
            job: job.to_string(),
        });
    }

    fn send(&self, request: Request) {
        if let Some(child) = self.child.lock().unwrap().as_ref() {
            let _ = child.requests.send(request);
        }
    }

    /// Ends the render process (its stdin closes; it exits at once).
    pub(crate) fn stop(&self) {
        self.stopped
            .store(true, std::sync::atomic::Ordering::SeqCst);
        let child = self.child.lock().unwrap().take();
        if let Some(child) = child {
            if let Some(pid) = child
                .pid
                .filter(|_| child.alive.load(std::sync::atomic::Ordering::SeqCst))
            {
                kill(pid);
            }
        }
    }

    fn spawn(&self) -> std::io::Result<Child> {
        let c = &self.config;
        let mut cmd = tokio::process::Command::new(&c.exe);
        cmd.arg("render-process")
            .arg("--threads")
            .arg(c.threads.max(1).to_string())
            .arg("--build-seconds")
            .arg(c.build_limit.as_secs().max(1).to_string())
            .arg("--max-scene-memory-mb")
            .arg((c.max_memory_bytes >> 20).max(1).to_string())
            .arg("--max-rays-per-pixel")
            .arg(c.max_rays_per_pixel.to_string())
            .arg("--max-build-rays")
            .arg(c.max_build_rays.to_string())
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .kill_on_drop(true);
        let mut process = cmd.spawn()?;
        let pid = process.id();
        let stdin = process.stdin.take().expect("piped");
        let stdout = process.stdout.take().expect("piped");
        tracing::info!(pid, threads = c.threads, "render process started");
        let (requests, mut queue) = mpsc::unbounded_channel::<Request>();
        let pending: Arc<Mutex<Book>> = Default::default();
        let building: Arc<Mutex<HashSet<String>>> = Default::default();
        let killed_for: Arc<Mutex<Option<u64>>> = Default::default();
        let alive = Arc::new(std::sync::atomic::AtomicBool::new(true));
        // Writer: one request per line.
        tokio::spawn(async move {
            let mut stdin = stdin;
            while let Some(request) = queue.recv().await {
                let mut line = serde_json::to_vec(&request).expect("requests serialize");
                line.push(b'\n');
                if stdin.write_all(&line).await.is_err() || stdin.flush().await.is_err() {
                    break;
                }
            }
        });
        // Watchdog: kills a process that does not stop a bucket in time.
        {
            let (pending, killed_for, alive) = (pending.clone(), killed_for.clone(), alive.clone());
            tokio::spawn(async move {
                let mut tick = tokio::time::interval(Duration::from_millis(500));
                while alive.load(std::sync::atomic::Ordering::SeqCst) {
                    tick.tick().await;
                    let now = Instant::now();
                    let overdue = pending
                        .lock()
                        .unwrap()
                        .map
                        .iter()
                        .find(|(_, p)| p.kill_at <= now)
                        .map(|(id, p)| (*id, p.job.clone(), p.bucket));
                    if let Some((id, job, bucket)) = overdue {
                        tracing::error!(%job, bucket, "bucket did not stop at its time limit; killing the render process");
                        *killed_for.lock().unwrap() = Some(id);
                        if let Some(pid) = pid {
                            kill(pid);
                        }
                        break;
                    }
                }
            });
        }
        // Reader: routes replies; answers everything left when the process ends.
        {
            let (pending, building, killed_for, alive) = (
                pending.clone(),
                building.clone(),
                killed_for.clone(),
                alive.clone(),
            );
            let crashes = self.crashes_in_a_row.clone();
            let build_warnings = self.build_warnings.clone();
            let stopped = self.stopped.clone();
            let suspects = self.suspects.clone();
            tokio::spawn(async move {
                let mut lines = BufReader::new(stdout).lines();
                while let Ok(Some(line)) = lines.next_line().await {
                    let reply: Reply = match serde_json::from_str(&line) {
                        Ok(r) => r,
                        Err(e) => {
                            tracing::error!(error = %e, %line, "unreadable reply from the render process");
                            continue;
                        }
                    };
                    let (id, outcome) = match reply {
                        Reply::Building { job } => {
                            building.lock().unwrap().insert(job);
                            continue;
                        }
                        Reply::Built { job, warnings } => {
                            building.lock().unwrap().remove(&job);
                            if !warnings.is_empty() {
                                build_warnings.lock().unwrap().insert(job, warnings);
                            }
                            continue;
                        }
                        Reply::Done { id, rays, millis } => {
                            crashes.store(0, std::sync::atomic::Ordering::SeqCst);
                            (id, HostOutcome::Done { rays, millis })
                        }
                        Reply::Failed { id, message } => (id, HostOutcome::Failed(message)),
                        Reply::BuildFailed { id, message } => {
                            (id, HostOutcome::BuildFailed(message))
                        }
                        Reply::Io { id, message } => (id, HostOutcome::Io(message)),
                        Reply::Canceled { id } => (id, HostOutcome::Canceled),
                    };
                    let answered = pending.lock().unwrap().map.remove(&id);
                    if let Some(p) = answered {
                        if p.solo {
                            // It ran alone and did not crash: not the culprit.
                            suspects.lock().unwrap().remove(&(p.job.clone(), p.bucket));
                        }
                        let _ = p.reply.send(outcome);
                    }
                }
                alive.store(false, std::sync::atomic::Ordering::SeqCst);
                let status = process.wait().await;
                let status = match &status {
                    Ok(s) => describe_exit(s),
                    Err(e) => format!("status unknown: {e}"),
                };
                let left: Vec<(u64, Pending)> = {
                    let mut book = pending.lock().unwrap();
                    book.closed = true;
                    book.map.drain().collect()
                };
                if stopped.load(std::sync::atomic::Ordering::SeqCst) {
                    tracing::info!(%status, "render process stopped");
                    for (_, p) in left {
                        let _ = p.reply.send(HostOutcome::Canceled);
                    }
                    return;
                }
                if left.is_empty() {
                    tracing::info!(%status, "render process ended");
                    return;
                }
                crashes.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
                let killed = *killed_for.lock().unwrap();
                let building = building.lock().unwrap().clone();
                tracing::error!(%status, in_flight = left.len(), "render process died");
                let several = left.len() > 1;
                for (id, p) in left {
                    let outcome = if let Some(k) = killed {
                        if k == id {
                            HostOutcome::Failed(format!(
                                "bucket {} did not stop at its time limit of {} s; the render process was killed",
                                p.bucket,
                                p.limit.as_secs()
                            ))
                        } else {
                            HostOutcome::Canceled
                        }
                    } else if building.contains(&p.job) {
                        HostOutcome::Failed(format!(
                            "render process crashed building the scene for bucket {} ({status}; out of memory?)",
                            p.bucket
                        ))
                    } else if !building.is_empty() {
                        HostOutcome::Canceled
                    } else if several && !p.solo {
                        suspects.lock().unwrap().insert((p.job.clone(), p.bucket));
                        HostOutcome::Canceled
                    } else {
                        HostOutcome::Failed(format!(
                            "render process crashed rendering bucket {} ({status}; out of memory?)",
                            p.bucket
                        ))
                    };
                    let _ = p.reply.send(outcome);
                }
            });
        }
        Ok(Child {
            requests,
            pending,
            pid,
            alive,
        })
    }
}

/// The executable to start as the render process: this one when it is the
/// `sunfarm` binary; from a program that links the library (a test, a
/// benchmark) the `sunfarm` binary cargo built beside it (`target/*/sunfarm`
/// for `target/*/deps/NAME`).
pub(crate) fn default_exe() -> std::io::Result<PathBuf> {
    let exe = std::env::current_exe()?;
    if exe.file_stem().is_some_and(|n| n == "sunfarm") {
        return Ok(exe);
    }
    let sibling = exe
        .parent()
        .and_then(|deps| deps.parent())
        .map(|dir| dir.join("sunfarm"));
    match sibling {
        Some(path) if path.is_file() => Ok(path),
        _ => Err(std::io::Error::new(
            std::io::ErrorKind::NotFound,
            format!(
                "{} is not the sunfarm binary and none was found beside it; set FarmConfig::render_exe",
                exe.display()
            ),
        )),
    }
}

fn is_alive(child: &Option<Child>) -> bool {
    child
        .as_ref()
        .is_some_and(|c| c.alive.load(std::sync::atomic::Ordering::SeqCst))
}

fn kill(pid: u32) {
    // SAFETY: kill(2) with a pid of our own child and a signal number.
    unsafe {
        libc::kill(pid as libc::pid_t, libc::SIGKILL);
    }
}

fn describe_exit(status: &std::process::ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    match (status.code(), status.signal()) {
        (Some(code), _) => format!("exit status {code}"),
        (None, Some(sig)) => format!("killed by signal {sig}"),
        _ => status.to_string(),
    }
}
