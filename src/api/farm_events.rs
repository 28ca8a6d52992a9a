//! The event journal: `GET /v1/events` (farm-wide Server-Sent Events, each
//! with an `id:`, resumable with `Last-Event-ID`) and the replay and live
//! feed of the per-job streams (`GET /v1/jobs/{id}/events`, see `events`).
//!
//! A journal task per API process turns the farm's events (its own and,
//! with PostgreSQL, every other process's) into `job_created`,
//! `job_status`, `job_progress` (at most one a second per job; the last one
//! is sent after the second passes) and `job_deleted`, and polls the workers
//! registry every second for `worker_online`, `worker_offline` and
//! `worker_status`. The last [`CAPACITY`] events are kept, so a client that
//! reconnects with `Last-Event-ID` gets what it missed. When that is no
//! longer possible (the id is older than the journal, from another process
//! or an earlier run, or the stream fell behind) the client gets a `resync`
//! event instead and should reload what it shows.
//!
//! The same task keeps the events of single jobs (`status`, `bucket`,
//! `frame`, `deleted`; the last [`JOB_CAPACITY`] of all jobs together, apart
//! from the farm-wide ones so that bucket floods do not push those out).
//! Both kinds draw their ids from one sequence. Status and progress carry
//! the job's ETA, computed when a status or a `job_progress` goes out (so at
//! most about once a second per job); bucket events carry the latest one.
//!
//! Ids are integers that grow across restarts (the first is the start time
//! in milliseconds × 1000), so an id of an earlier run is never mistaken for
//! one of this run. Each API replica has its own journal: a client resumes
//! against the replica it was connected to (another one answers `resync`).
use super::model::JobView;
use super::workers::WorkerView;
use super::AppState;
use crate::farm::{Farm, FarmEvent};
use crate::store::{now_ms, JobRecord, WorkerStatus};
use axum::extract::State;
use axum::http::HeaderMap;
use axum::response::sse::{Event, KeepAlive, Sse};
use futures_util::Stream;
use std::collections::{HashMap, VecDeque};
use std::convert::Infallible;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tokio::sync::broadcast;
use tokio::sync::broadcast::error::RecvError;

/// Farm-wide events kept for replay.
pub const CAPACITY: usize = 2048;
/// Events of single jobs kept for replay, all jobs together.
pub const JOB_CAPACITY: usize = 16384;
/// Least time between two `job_progress` events of one job.
const PROGRESS_EVERY: Duration = Duration::from_secs(1);
/// How often the workers registry is compared with what was last seen.
const WORKER_POLL: Duration = Duration::from_secs(1);

/// One event of the farm-wide stream or of a job's stream.
#[derive(Debug)]
pub struct Entry {
    pub id: u64,
    pub event: &'static str,
    pub data: String,
    /// A job stream's event: its job; `None`: every job's stream (`resync`).
    pub job: Option<String>,
    /// The last event of its job's stream (a final status, `deleted`).
    pub ends: bool,
}

impl Entry {
    pub fn sse(&self) -> Event {
        Event::default()
            .id(self.id.to_string())
            .event(self.event)
            .data(&self.data)
    }
}

/// The last events of one kind, with the newest id that no longer fits.
struct Ring {
    entries: VecDeque<Arc<Entry>>,
    capacity: usize,
    /// Newest id dropped (0: none yet).
    dropped: u64,
}

impl Ring {
    fn new(capacity: usize) -> Ring {
        Ring {
            entries: VecDeque::with_capacity(capacity),
            capacity,
            dropped: 0,
        }
    }

    fn push(&mut self, entry: Arc<Entry>) {
        if self.entries.len() >= self.capacity {
            if let Some(old) = self.entries.pop_front() {
                self.dropped = old.id;
            }
        }
        self.entries.push_back(entry);
    }
}

struct Inner {
    farm: Ring,
    jobs: Ring,
    first_id: u64,
    next_id: u64,
}

/// The replay buffers and live feeds of farm-wide and per-job events.
pub struct Journal {
    inner: Mutex<Inner>,
    live: broadcast::Sender<Arc<Entry>>,
    job_live: broadcast::Sender<Arc<Entry>>,
}

/// What a `Last-Event-ID` can be resumed with.
pub enum Resume {
    /// The events after it (maybe none).
    Replay(Vec<Arc<Entry>>),
    /// It cannot: the client must reload; resume from the id given.
    Gap(u64),
}

/// Where [`Journal::push`] puts an event of a job's stream.
struct ForJob<'a> {
    /// `None`: every job's stream.
    job: Option<&'a str>,
    event: &'static str,
    ends: bool,
}

/// The `Last-Event-ID` header as an id (absent or not a number: `None`).
pub fn last_event_id(headers: &HeaderMap) -> Option<u64> {
    headers
        .get("last-event-id")
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.trim().parse::<u64>().ok())
}

impl Journal {
    /// A journal fed by `farm`'s events (when called inside a runtime).
    pub fn start(farm: &Farm) -> Arc<Journal> {
        let (live, _) = broadcast::channel(CAPACITY);
        let (job_live, _) = broadcast::channel(JOB_CAPACITY);
        let first_id = u64::try_from(now_ms()).unwrap_or(0).saturating_mul(1000);
        let journal = Arc::new(Journal {
            inner: Mutex::new(Inner {
                farm: Ring::new(CAPACITY),
                jobs: Ring::new(JOB_CAPACITY),
                first_id,
                next_id: first_id,
            }),
            live,
            job_live,
        });
        if tokio::runtime::Handle::try_current().is_ok() {
            tokio::spawn(run(journal.clone(), farm.clone()));
        }
        journal
    }

    /// One event under one id: `farm` names it in the farm-wide stream,
    /// `job` places it in a job's stream (a status goes to both).
    fn push(&self, farm: Option<&'static str>, job: Option<ForJob>, data: serde_json::Value) {
        let data = data.to_string();
        let mut inner = self.inner.lock().unwrap();
        let id = inner.next_id;
        inner.next_id += 1;
        // Sent under the lock, so the live feeds have the buffers' order.
        if let Some(event) = farm {
            let entry = Arc::new(Entry {
                id,
                event,
                data: data.clone(),
                job: None,
                ends: false,
            });
            inner.farm.push(entry.clone());
            let _ = self.live.send(entry);
        }
        if let Some(for_job) = job {
            let entry = Arc::new(Entry {
                id,
                event: for_job.event,
                data,
                job: for_job.job.map(str::to_string),
                ends: for_job.ends,
            });
            inner.jobs.push(entry.clone());
            let _ = self.job_live.send(entry);
        }
    }

    /// The id of the latest event (one before the first while none).
    pub fn latest(&self) -> u64 {
        self.inner.lock().unwrap().next_id - 1
    }

    /// The live feed of the job streams' events (of every job).
    pub fn subscribe_jobs(&self) -> broadcast::Receiver<Arc<Entry>> {
        self.job_live.subscribe()
    }

    /// The farm-wide events after `last`.
    fn resume(&self, last: u64) -> Resume {
        let inner = self.inner.lock().unwrap();
        match Journal::resumable(&inner, &inner.farm, last) {
            Some(gap) => Resume::Gap(gap),
            None => Resume::Replay(
                inner
                    .farm
                    .entries
                    .iter()
                    .filter(|e| e.id > last)
                    .cloned()
                    .collect(),
            ),
        }
    }

    /// The events of job `job`'s stream after `last`; a gap also when one
    /// of them is a `resync` (this journal missed farm events).
    pub fn resume_job(&self, job: &str, last: u64) -> Resume {
        let inner = self.inner.lock().unwrap();
        if let Some(gap) = Journal::resumable(&inner, &inner.jobs, last) {
            return Resume::Gap(gap);
        }
        let mut replay = Vec::new();
        for e in inner.jobs.entries.iter().filter(|e| e.id > last) {
            match e.job.as_deref() {
                None => return Resume::Gap(inner.next_id - 1),
                Some(j) if j == job => replay.push(e.clone()),
                Some(_) => {}
            }
        }
        Resume::Replay(replay)
    }

    /// `None` when `ring` holds every event after `last`; else the latest id.
    fn resumable(inner: &Inner, ring: &Ring, last: u64) -> Option<u64> {
        let latest = inner.next_id - 1;
        (last > latest || last + 1 < inner.first_id || last < ring.dropped).then_some(latest)
    }
}

/// Per job: when its last `job_progress` went out (`None`: none yet), the
/// newest held back, and its latest ETA.
#[derive(Default)]
struct Progress {
    at: Option<Instant>,
    pending: Option<serde_json::Value>,
    eta: Option<f64>,
}

impl Progress {
    fn due(&self) -> bool {
        self.at.is_none_or(|at| at.elapsed() >= PROGRESS_EVERY)
    }
}

/// Feeds the journal until shutdown.
async fn run(journal: Arc<Journal>, farm: Farm) {
    let mut rx = farm.subscribe();
    let shutdown = farm.shutdown_token();
    let mut progress: HashMap<String, Progress> = HashMap::new();
    let mut workers: HashMap<String, WorkerStatus> = HashMap::new();
    // The registry as it is at start is the baseline, not news.
    if let Ok(list) = farm.store().list_workers().await {
        let now = now_ms();
        workers = list.iter().map(|w| (w.id.clone(), w.status(now))).collect();
    }
    let mut tick = tokio::time::interval(WORKER_POLL);
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    loop {
        tokio::select! {
            received = rx.recv() => match received {
                Ok(event) => on_event(&journal, &farm, &mut progress, event).await,
                // Events were lost: every stream, farm-wide and per job, reloads.
                Err(RecvError::Lagged(_)) => journal.push(
                    Some("resync"),
                    Some(ForJob { job: None, event: "resync", ends: false }),
                    serde_json::json!({}),
                ),
                Err(RecvError::Closed) => break,
            },
            _ = tick.tick() => {
                flush_progress(&journal, &farm, &mut progress).await;
                poll_workers(&journal, &farm, &mut workers).await;
            }
            _ = shutdown.cancelled() => break,
        }
    }
}

/// The job object with its ETA, as the streams send it.
pub async fn job_data(farm: &Farm, job: &JobRecord) -> serde_json::Value {
    let mut view = JobView::new(job, None, None);
    view.eta_seconds = farm.eta_seconds(job).await.unwrap_or_else(|e| {
        tracing::warn!(job = %job.id, error = %e, "ETA for an event failed");
        None
    });
    serde_json::to_value(view).expect("job view serializes")
}

async fn eta_of(farm: &Farm, id: &str) -> Option<f64> {
    let job = farm.store().job(id).await.ok()??;
    farm.eta_seconds(&job).await.ok()?
}

async fn on_event(
    journal: &Journal,
    farm: &Farm,
    progress: &mut HashMap<String, Progress>,
    event: FarmEvent,
) {
    match event {
        FarmEvent::Created { job_id } => {
            if let Ok(Some(job)) = farm.store().job(&job_id).await {
                journal.push(Some("job_created"), None, job_data(farm, &job).await);
            }
        }
        FarmEvent::Status { job_id, status } => {
            let Ok(Some(job)) = farm.store().job(&job_id).await else {
                return;
            };
            let data = job_data(farm, &job).await;
            if status.is_terminal() {
                // The status carries the final progress.
                progress.remove(&job_id);
            } else if let Some(p) = progress.get_mut(&job_id) {
                p.eta = data["eta_seconds"].as_f64();
            }
            // Events arrive in order: a final status comes after the job's
            // last bucket event, so its stream ends on the event's status.
            let for_job = ForJob {
                job: Some(&job_id),
                event: "status",
                ends: status.is_terminal(),
            };
            journal.push(Some("job_status"), Some(for_job), data);
        }
        FarmEvent::Bucket {
            job_id,
            index,
            x,
            y,
            w,
            h,
            buckets_done,
            buckets_total,
            progress: fraction,
            frame,
        } => {
            let p = progress.entry(job_id.clone()).or_default();
            let due = p.due();
            if due {
                p.eta = eta_of(farm, &job_id).await;
            }
            let mut bucket = serde_json::json!({
                "index": index, "x": x, "y": y, "w": w, "h": h,
                "buckets_done": buckets_done, "buckets_total": buckets_total,
                "progress": fraction, "eta_seconds": p.eta,
            });
            if let Some(frame) = frame {
                bucket["frame"] = frame.into();
            }
            let for_job = ForJob {
                job: Some(&job_id),
                event: "bucket",
                ends: false,
            };
            journal.push(None, Some(for_job), bucket);
            let data = serde_json::json!({
                "id": job_id,
                "buckets_done": buckets_done,
                "buckets_total": buckets_total,
                "progress": fraction,
                "eta_seconds": p.eta,
            });
            if due {
                journal.push(Some("job_progress"), None, data);
                p.at = Some(Instant::now());
                p.pending = None;
            } else {
                p.pending = Some(data);
            }
        }
        FarmEvent::Frame {
            job_id,
            frame,
            frames_done,
            frames_total,
        } => {
            let data = serde_json::json!({
                "frame": frame, "frames_done": frames_done, "frames_total": frames_total,
            });
            let for_job = ForJob {
                job: Some(&job_id),
                event: "frame",
                ends: false,
            };
            journal.push(None, Some(for_job), data);
        }
        FarmEvent::Deleted { job_id } => {
            progress.remove(&job_id);
            let for_job = ForJob {
                job: Some(&job_id),
                event: "deleted",
                ends: true,
            };
            journal.push(
                Some("job_deleted"),
                Some(for_job),
                serde_json::json!({ "id": job_id }),
            );
        }
        FarmEvent::WorkerDrain { .. } => {}
    }
}

/// Sends the held-back progress of jobs whose second has passed, with a
/// fresh ETA.
async fn flush_progress(journal: &Journal, farm: &Farm, progress: &mut HashMap<String, Progress>) {
    for (id, p) in progress.iter_mut() {
        if p.pending.is_none() || !p.due() {
            continue;
        }
        p.eta = eta_of(farm, id).await;
        if let Some(mut data) = p.pending.take() {
            data["eta_seconds"] = p.eta.into();
            journal.push(Some("job_progress"), None, data);
        }
        p.at = Some(Instant::now());
    }
    // Jobs quiet for a while are forgotten (a bound on the map).
    progress.retain(|_, p| {
        p.pending.is_some() || p.at.is_none_or(|at| at.elapsed() < 60 * PROGRESS_EVERY)
    });
}

async fn poll_workers(journal: &Journal, farm: &Farm, seen: &mut HashMap<String, WorkerStatus>) {
    let Ok(list) = farm.store().list_workers().await else {
        return;
    };
    let now = now_ms();
    let mut current = HashMap::with_capacity(list.len());
    for w in &list {
        let status = w.status(now);
        current.insert(w.id.clone(), status);
        let before = seen.get(&w.id).copied();
        let event = match (before, status) {
            (None | Some(WorkerStatus::Offline), s) if s != WorkerStatus::Offline => {
                "worker_online"
            }
            (Some(b), WorkerStatus::Offline) if b != WorkerStatus::Offline => "worker_offline",
            (Some(b), s) if b != s => "worker_status",
            _ => continue,
        };
        if let Ok(data) = serde_json::to_value(WorkerView::new(w, now)) {
            journal.push(Some(event), None, data);
        }
    }
    *seen = current;
}

/// `GET /v1/events`.
pub async fn stream(
    State(state): State<AppState>,
    headers: HeaderMap,
) -> Sse<impl Stream<Item = Result<Event, Infallible>>> {
    let journal = state.journal.clone();
    // Subscribed before the replay is read: nothing falls in between.
    let mut rx = journal.live.subscribe();
    let last = last_event_id(&headers);
    let start = match last {
        Some(last) => journal.resume(last),
        // A new client: nothing to replay, and a `ready` event with the
        // latest id to resume from.
        None => Resume::Gap(journal.latest()),
    };
    let fresh = last.is_none();
    let shutdown = state.farm.shutdown_token();
    let events = async_stream::stream! {
        let mut sent = match start {
            Resume::Replay(entries) => {
                let mut sent = last.unwrap_or(0);
                for entry in entries {
                    sent = entry.id;
                    yield Ok(entry.sse());
                }
                sent
            }
            Resume::Gap(latest) => {
                let name = if fresh { "ready" } else { "resync" };
                yield Ok(Event::default().id(latest.to_string()).event(name).data("{}"));
                latest
            }
        };
        loop {
            let received = tokio::select! {
                r = rx.recv() => r,
                _ = shutdown.cancelled() => break,
            };
            match received {
                Ok(entry) if entry.id <= sent => continue,
                Ok(entry) => {
                    sent = entry.id;
                    yield Ok(entry.sse());
                }
                Err(RecvError::Lagged(_)) => {
                    // Too slow a reader: it reloads, then follows from here.
                    let latest = journal.latest();
                    sent = latest;
                    yield Ok(Event::default().id(latest.to_string()).event("resync").data("{}"));
                }
                Err(RecvError::Closed) => break,
            }
        }
    };
    Sse::new(events).keep_alive(KeepAlive::default())
}
