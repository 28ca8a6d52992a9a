//! `GET /v1/events`: farm-wide Server-Sent Events, each with an `id:`, and
//! resumption with `Last-Event-ID`.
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
//! Ids are integers that grow across restarts (the first is the start time
//! in milliseconds × 1000), so an id of an earlier run is never mistaken for
//! one of this run. Each API replica has its own journal: a client resumes
//! against the replica it was connected to (another one answers `resync`).
use super::model::JobView;
use super::workers::WorkerView;
use super::AppState;
use crate::farm::{Farm, FarmEvent};
use crate::store::{now_ms, WorkerStatus};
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

/// Events kept for replay.
pub const CAPACITY: usize = 2048;
/// Least time between two `job_progress` events of one job.
const PROGRESS_EVERY: Duration = Duration::from_secs(1);
/// How often the workers registry is compared with what was last seen.
const WORKER_POLL: Duration = Duration::from_secs(1);

/// One farm-wide event.
#[derive(Debug)]
pub struct Entry {
    pub id: u64,
    pub event: &'static str,
    pub data: String,
}

impl Entry {
    fn sse(&self) -> Event {
        Event::default()
            .id(self.id.to_string())
            .event(self.event)
            .data(&self.data)
    }
}

struct Inner {
    buffer: VecDeque<Arc<Entry>>,
    next_id: u64,
}

/// The replay buffer and live feed of farm-wide events.
pub struct Journal {
    inner: Mutex<Inner>,
    live: broadcast::Sender<Arc<Entry>>,
}

/// What a `Last-Event-ID` can be resumed with.
enum Resume {
    /// The events after it (maybe none).
    Replay(Vec<Arc<Entry>>),
    /// It cannot: the client must reload; resume from the id given.
    Gap(u64),
}

impl Journal {
    /// A journal fed by `farm`'s events (when called inside a runtime).
    pub fn start(farm: &Farm) -> Arc<Journal> {
        let (live, _) = broadcast::channel(CAPACITY);
        let journal = Arc::new(Journal {
            inner: Mutex::new(Inner {
                buffer: VecDeque::with_capacity(CAPACITY),
                next_id: u64::try_from(now_ms()).unwrap_or(0).saturating_mul(1000),
            }),
            live,
        });
        if tokio::runtime::Handle::try_current().is_ok() {
            tokio::spawn(run(journal.clone(), farm.clone()));
        }
        journal
    }

    fn push(&self, event: &'static str, data: serde_json::Value) {
        let mut inner = self.inner.lock().unwrap();
        let entry = Arc::new(Entry {
            id: inner.next_id,
            event,
            data: data.to_string(),
        });
        inner.next_id += 1;
        if inner.buffer.len() >= CAPACITY {
            inner.buffer.pop_front();
        }
        inner.buffer.push_back(entry.clone());
        // Sent under the lock, so the live feed has the buffer's order.
        let _ = self.live.send(entry);
    }

    /// The id of the latest event (one before the first while none).
    fn latest(inner: &Inner) -> u64 {
        inner.next_id - 1
    }

    fn resume(&self, last: u64) -> Resume {
        let inner = self.inner.lock().unwrap();
        let latest = Journal::latest(&inner);
        let oldest = inner.buffer.front().map_or(inner.next_id, |e| e.id);
        if last > latest || last + 1 < oldest {
            return Resume::Gap(latest);
        }
        Resume::Replay(
            inner
                .buffer
                .iter()
                .filter(|e| e.id > last)
                .cloned()
                .collect(),
        )
    }
}

/// Feeds the journal until shutdown.
async fn run(journal: Arc<Journal>, farm: Farm) {
    let mut rx = farm.subscribe();
    let shutdown = farm.shutdown_token();
    // Per job: when its last progress went out, and the newest held back.
    let mut progress: HashMap<String, (Instant, Option<serde_json::Value>)> = HashMap::new();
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
                Err(RecvError::Lagged(_)) => journal.push("resync", serde_json::json!({})),
                Err(RecvError::Closed) => break,
            },
            _ = tick.tick() => {
                flush_progress(&journal, &mut progress);
                poll_workers(&journal, &farm, &mut workers).await;
            }
            _ = shutdown.cancelled() => break,
        }
    }
}

async fn job_view(farm: &Farm, id: &str) -> Option<serde_json::Value> {
    let job = farm.store().job(id).await.ok()??;
    serde_json::to_value(JobView::new(&job, None, None)).ok()
}

async fn on_event(
    journal: &Journal,
    farm: &Farm,
    progress: &mut HashMap<String, (Instant, Option<serde_json::Value>)>,
    event: FarmEvent,
) {
    match event {
        FarmEvent::Created { job_id } => {
            if let Some(view) = job_view(farm, &job_id).await {
                journal.push("job_created", view);
            }
        }
        FarmEvent::Status { job_id, status } => {
            if status.is_terminal() {
                // The status carries the final progress.
                progress.remove(&job_id);
            }
            if let Some(view) = job_view(farm, &job_id).await {
                journal.push("job_status", view);
            }
        }
        FarmEvent::Bucket {
            job_id,
            buckets_done,
            buckets_total,
            progress: fraction,
            ..
        } => {
            let data = serde_json::json!({
                "id": job_id,
                "buckets_done": buckets_done,
                "buckets_total": buckets_total,
                "progress": fraction,
            });
            let due = progress
                .get(&job_id)
                .is_none_or(|(at, _)| at.elapsed() >= PROGRESS_EVERY);
            if due {
                journal.push("job_progress", data);
                progress.insert(job_id, (Instant::now(), None));
            } else if let Some(entry) = progress.get_mut(&job_id) {
                entry.1 = Some(data);
            }
        }
        FarmEvent::Deleted { job_id } => {
            progress.remove(&job_id);
            journal.push("job_deleted", serde_json::json!({ "id": job_id }));
        }
        FarmEvent::Frame { .. } | FarmEvent::WorkerDrain { .. } => {}
    }
}

/// Sends the held-back progress of jobs whose second has passed.
fn flush_progress(
    journal: &Journal,
    progress: &mut HashMap<String, (Instant, Option<serde_json::Value>)>,
) {
    for (at, pending) in progress.values_mut() {
        if at.elapsed() >= PROGRESS_EVERY {
            if let Some(data) = pending.take() {
                journal.push("job_progress", data);
                *at = Instant::now();
            }
        }
    }
    // Jobs quiet for a while are forgotten (a bound on the map).
    progress.retain(|_, (at, pending)| pending.is_some() || at.elapsed() < 60 * PROGRESS_EVERY);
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
            journal.push(event, data);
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
    let last = headers
        .get("last-event-id")
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.trim().parse::<u64>().ok());
    let start = match last {
        Some(last) => journal.resume(last),
        // A new client: nothing to replay, and a `ready` event with the
        // latest id to resume from.
        None => Resume::Gap(Journal::latest(&journal.inner.lock().unwrap())),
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
                    let latest = Journal::latest(&journal.inner.lock().unwrap());
                    sent = latest;
                    yield Ok(Event::default().id(latest.to_string()).event("resync").data("{}"));
                }
                Err(RecvError::Closed) => break,
            }
        }
    };
    Sse::new(events).keep_alive(KeepAlive::default())
}
