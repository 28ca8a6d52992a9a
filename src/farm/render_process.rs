//! The render process (`sunfarm render-process`, started by `serve` and
//! `worker`, never by hand): it builds job scenes and renders buckets on its
//! own thread pool, so nothing a scene does to memory or the CPU can take
//! the farm process down. It reads [`Request`]s on stdin and answers with
//! [`Reply`]s on stdout; it exits when stdin closes (its parent is gone).
//!
//! Each job has one [`RenderControl`]: a cancel stops its build and every
//! render of it at their next check; each render adds its own deadline (the
//! bucket time limit).
use super::render_protocol::{Reply, Request};
use super::tiles;
use crate::render::{BuildOptions, BuiltScene, Interrupted, RenderControl, RenderError};
use std::collections::HashMap;
use std::io::{BufRead, Write};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;
use std::process::ExitCode;
use std::sync::{Arc, Mutex, OnceLock};
use std::time::{Duration, Instant};

/// What a render process is started with.
#[derive(Clone, Debug)]
pub struct ProcessOptions {
    pub threads: usize,
    /// Time limit of a scene build.
    pub build_limit: Duration,
    /// The farm's scene budget, checked again before building.
    pub limits: crate::render::budget::Limits,
}

type BuildResult = Result<Arc<BuiltScene>, BuildFailure>;

#[derive(Clone, Debug)]
enum BuildFailure {
    Canceled,
    Failed(String),
}

/// Built scenes kept per job: a one-image job's one, or the most recently
/// used frames of a sequence (the frame rendering now, the next one whose
/// buckets start while the last ones finish, and one more). Each build is
/// held to the scene budget, so a job holds at most this many budgets of
/// memory; an evicted frame is freed when its last render ends.
const FRAMES_KEPT: usize = 3;

type BuildSlot = Arc<OnceLock<BuildResult>>;

/// A job this process renders: its stop flag and its built scenes, least
/// recently used first (`None`: a one-image job's scene).
struct JobEntry {
    control: RenderControl,
    built: Mutex<std::collections::VecDeque<(Option<i64>, BuildSlot)>>,
}

impl JobEntry {
    /// The build slot of `frame`, marked most recently used; evicts the
    /// least recently used beyond [`FRAMES_KEPT`].
    fn slot(&self, frame: Option<i64>) -> BuildSlot {
        let mut built = self.built.lock().unwrap_or_else(|p| p.into_inner());
        let slot = match built.iter().position(|(f, _)| *f == frame) {
            Some(at) => built.remove(at).expect("found above").1,
            None => Arc::new(OnceLock::new()),
        };
        built.push_back((frame, slot.clone()));
        while built.len() > FRAMES_KEPT {
            built.pop_front();
        }
        slot
    }
}

struct Process {
    options: ProcessOptions,
    jobs: Mutex<HashMap<String, Arc<JobEntry>>>,
    /// Jobs canceled or ended here, with the sequence number of the request
    /// that ended them: renders of them requested before it (still queued)
    /// answer `Canceled` instead of building the scene again; renders
    /// requested after it are of a job that renders again (resumed,
    /// requeued) and go ahead. The newest 4096.
    ended: Mutex<(HashMap<String, u64>, std::collections::VecDeque<String>)>,
    out: Mutex<std::io::BufWriter<std::io::Stdout>>,
}

impl Process {
    fn send(&self, reply: &Reply) {
        let mut out = self.out.lock().unwrap_or_else(|p| p.into_inner());
        let line = serde_json::to_string(reply).expect("replies serialize");
        // A broken pipe means the parent is gone; the read loop ends too.
        let _ = writeln!(out, "{line}").and_then(|_| out.flush());
    }

    /// Stops the job's work and refuses its queued renders from now on.
    fn end(&self, job: &str, cancel: bool, seq: u64) {
        let entry = self
            .jobs
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .remove(job);
        if let (Some(entry), true) = (entry, cancel) {
            entry.control.cancel();
        }
        let mut ended = self.ended.lock().unwrap_or_else(|p| p.into_inner());
        if ended.0.insert(job.to_string(), seq).is_none() {
            ended.1.push_back(job.to_string());
            if ended.1.len() > 4096 {
                if let Some(old) = ended.1.pop_front() {
                    ended.0.remove(&old);
                }
            }
        }
    }

    /// Whether the job ended after the render request `seq` was read.
    fn has_ended(&self, job: &str, seq: u64) -> bool {
        self.ended
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .0
            .get(job)
            .is_some_and(|&ended_at| seq < ended_at)
    }

    fn entry(&self, job: &str) -> Arc<JobEntry> {
        let mut jobs = self.jobs.lock().unwrap_or_else(|p| p.into_inner());
        jobs.entry(job.to_string())
            .or_insert_with(|| {
                Arc::new(JobEntry {
                    control: RenderControl::new(),
                    built: Mutex::new(std::collections::VecDeque::new()),
                })
            })
            .clone()
    }

    fn built(
        &self,
        job: &str,
        entry: &JobEntry,
        frame: Option<i64>,
        scene: &Path,
        buckets_total: u64,
    ) -> BuildResult {
        entry
            .slot(frame)
            .get_or_init(|| {
                self.send(&Reply::Building {
                    job: job.to_string(),
                });
                let deadline = Instant::now() + self.options.build_limit;
                let control = entry.control.with_deadline(deadline);
                let result = catch_unwind(AssertUnwindSafe(|| {
                    build_scene(scene, buckets_total, &self.options, &control)
                }))
                .unwrap_or_else(|p| {
                    Err(BuildFailure::Failed(format!(
                        "building the scene panicked: {}",
                        super::worker::panic_text(&*p)
                    )))
                });
                let warnings = match &result {
                    Ok(built) => built
                        .warnings()
                        .iter()
                        .map(|w| scene_relative(scene, w))
                        .collect(),
                    Err(_) => Vec::new(),
                };
                self.send(&Reply::Built {
                    job: job.to_string(),
                    warnings,
                });
                result
            })
            .clone()
    }

    fn render(&self, request: RenderJob) -> Reply {
        let RenderJob {
            id,
            job,
            scene,
            buckets_total,
            bucket,
            frame,
            frame_bucket,
            tile,
            limit,
            inject_panic,
            seq,
        } = request;
        if self.has_ended(&job, seq) {
            return Reply::Canceled { id };
        }
        let entry = self.entry(&job);
        let built = match self.built(&job, &entry, frame, &scene, buckets_total) {
            Ok(built) => built,
            Err(BuildFailure::Canceled) => return Reply::Canceled { id },
            Err(BuildFailure::Failed(message)) => return Reply::BuildFailed { id, message },
        };
        // The bucket's index in its scene (a sequence's frame), which must
        // be one of the scene's buckets.
        let local = frame_bucket.unwrap_or(bucket);
        if local as usize >= built.buckets().len() {
            return Reply::Failed {
                id,
                message: format!(
                    "bucket {bucket} is not in the scene's {} buckets",
                    built.buckets().len()
                ),
            };
        }
        let start = Instant::now();
        let control = entry.control.with_deadline(start + limit);
        let rendered = catch_unwind(AssertUnwindSafe(|| {
            if inject_panic {
                panic!("injected render failure (test hook)");
            }
            built.render_bucket_with(local as usize, &control)
        }));
        let millis = start.elapsed().as_millis() as u64;
        let tile_data = match rendered {
            Ok(Ok(t)) => t,
            Ok(Err(Interrupted::Canceled)) => return Reply::Canceled { id },
            Ok(Err(Interrupted::TimedOut)) => {
                return Reply::Failed {
                    id,
                    message: format!(
                        "bucket {bucket} ran past the time limit of {} s",
                        limit.as_secs()
                    ),
                }
            }
            Err(p) => {
                return Reply::Failed {
                    id,
                    message: super::worker::panic_message(&*p),
                }
            }
        };
        let expect = built.buckets()[local as usize];
        if tile_data.rect != expect {
            return Reply::Failed {
                id,
                message: format!(
                    "renderer returned rect {:?} for bucket {bucket} {:?}",
                    tile_data.rect, expect
                ),
            };
        }
        if let Err(e) = tiles::write(&tile, &tile_data) {
            let _ = std::fs::remove_file(&tile);
            return Reply::Io {
                id,
                message: format!("storing tile {bucket}: {e}"),
            };
        }
        Reply::Done {
            id,
            rays: tile_data.stats.rays,
            millis,
        }
    }
}

struct RenderJob {
    id: u64,
    job: String,
    scene: std::path::PathBuf,
    buckets_total: u64,
    bucket: u64,
    frame: Option<i64>,
    frame_bucket: Option<u64>,
    tile: std::path::PathBuf,
    limit: Duration,
    inject_panic: bool,
    /// The request's sequence number (see `Process::ended`).
    seq: u64,
}

/// Parses, checks against the budget and builds a job's scene.
/// Messages reach users: paths relative to the scene, never the server's.
fn scene_relative(scene_path: &Path, message: &str) -> String {
    match scene_path.parent() {
        Some(dir) => message.replace(&format!("{}/", dir.display()), ""),
        None => message.to_string(),
    }
}

fn build_scene(
    scene_path: &Path,
    buckets_total: u64,
    options: &ProcessOptions,
    control: &RenderControl,
) -> BuildResult {
    let fail = |m: String| Err(BuildFailure::Failed(scene_relative(scene_path, &m)));
    let scene = match crate::scene::parse_file(scene_path) {
        Ok(s) => s,
        Err(e) => return fail(e.to_string()),
    };
    if let Err(e) = crate::render::budget::check(&scene, &options.limits) {
        return fail(e.to_string());
    }
    let built = match crate::render::build_with(&scene, &BuildOptions::default(), control) {
        Ok(b) => b,
        Err(RenderError::Interrupted(Interrupted::Canceled)) => return Err(BuildFailure::Canceled),
        Err(RenderError::Interrupted(Interrupted::TimedOut)) => {
            return fail(format!(
                "building the scene ran past the time limit of {} s",
                options.build_limit.as_secs()
            ))
        }
        Err(e) => return fail(e.to_string()),
    };
    if built.buckets().len() as u64 != buckets_total {
        return fail(format!(
            "scene now has {} buckets, the job was created with {buckets_total}",
            built.buckets().len()
        ));
    }
    Ok(Arc::new(built))
}

/// Runs the render process until stdin closes.
pub fn run(options: ProcessOptions) -> ExitCode {
    die_with_parent();
    let pool = match rayon::ThreadPoolBuilder::new()
        .num_threads(options.threads.max(1))
        .thread_name(|i| format!("sunfarm-render-{i}"))
        .start_handler(|_| super::lower_thread_priority())
        .build()
    {
        Ok(p) => p,
        Err(e) => {
            eprintln!("sunfarm render-process: cannot start render threads: {e}");
            return ExitCode::FAILURE;
        }
    };
    let process = Arc::new(Process {
        options,
        jobs: Mutex::new(HashMap::new()),
        ended: Mutex::default(),
        out: Mutex::new(std::io::BufWriter::new(std::io::stdout())),
    });
    let stdin = std::io::stdin();
    let mut seq = 0u64;
    for line in stdin.lock().lines() {
        let Ok(line) = line else { break };
        seq += 1;
        if line.trim().is_empty() {
            continue;
        }
        let request: Request = match serde_json::from_str(&line) {
            Ok(r) => r,
            Err(e) => {
                eprintln!("sunfarm render-process: bad request ({e}): {line}");
                continue;
            }
        };
        match request {
            Request::Render {
                id,
                job,
                scene,
                buckets_total,
                bucket,
                frame,
                frame_bucket,
                tile,
                limit_ms,
                inject_panic,
                inject_abort,
            } => {
                if inject_abort {
                    // What a failed allocation does: no unwinding, no reply.
                    std::process::abort();
                }
                let p = process.clone();
                let work = RenderJob {
                    id,
                    job,
                    scene,
                    buckets_total,
                    bucket,
                    frame,
                    frame_bucket,
                    tile,
                    limit: Duration::from_millis(limit_ms),
                    inject_panic,
                    seq,
                };
                pool.spawn(move || {
                    let reply = p.render(work);
                    p.send(&reply);
                });
            }
            Request::Cancel { job } => process.end(&job, true, seq),
            Request::Forget { job } => process.end(&job, false, seq),
        }
    }
    // The parent is gone: in-flight work is abandoned (its leases expire).
    ExitCode::SUCCESS
}

/// Asks the kernel to kill this process when its parent dies, so a killed
/// farm process never leaves a render process spinning.
fn die_with_parent() {
    // SAFETY: prctl with PR_SET_PDEATHSIG takes a signal number and no pointers.
    unsafe {
        libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL);
    }
}
