//! `GET /v1/jobs/{id}/events`: Server-Sent Events for one job, each with an
//! `id:`, resumable with `Last-Event-ID`.
//!
//! The stream opens with a `status` event (the job object as it is now),
//! then sends a `bucket` event per stored bucket, a `frame` event per
//! assembled frame and a `status` event per state change, and ends after
//! the job reaches a final state (or is deleted, with a `deleted` event).
//! Works with `curl -N`. The events come from the journal (see
//! `farm_events`), which also keeps the last ones: a client reconnecting
//! with `Last-Event-ID` gets the events of this job it missed, or, when the
//! journal no longer has them all, a `resync` event with the job object as
//! it is now (reload what was drawn from bucket events). A periodic look at
//! the job ends the stream even if its final event was lost; that last
//! `status` (or `deleted`) comes without an id.
use super::farm_events::{job_data, last_event_id, Entry, Resume};
use super::{AppError, AppState};
use axum::extract::{Path, State};
use axum::http::HeaderMap;
use axum::response::sse::{Event, KeepAlive, Sse};
use futures_util::Stream;
use std::convert::Infallible;
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::broadcast::error::RecvError;

/// How often an open stream checks whether its job ended unnoticed.
const RESYNC_EVERY: Duration = Duration::from_secs(2);

fn deleted(id: &str) -> Event {
    Event::default()
        .event("deleted")
        .data(serde_json::json!({ "id": id }).to_string())
}

pub async fn stream(
    State(state): State<AppState>,
    Path(id): Path<String>,
    headers: HeaderMap,
) -> Result<Sse<impl Stream<Item = Result<Event, Infallible>>>, AppError> {
    let farm = state.farm.clone();
    let journal = state.journal.clone();
    // Subscribed before the replay and the job are read: nothing falls in
    // between.
    let mut rx = journal.subscribe_jobs();
    let last = last_event_id(&headers);
    let start = match last {
        Some(last) => journal.resume_job(&id, last),
        None => Resume::Gap(journal.latest()),
    };
    let job = farm
        .store()
        .job(&id)
        .await?
        .ok_or_else(|| AppError::job_not_found(&id))?;
    let shutdown = farm.shutdown_token();
    let events = async_stream::stream! {
        // The id of the last event sent: later ones only.
        let mut sent = match start {
            Resume::Replay(entries) => {
                let mut sent = last.unwrap_or(0);
                for entry in entries {
                    sent = entry.id;
                    yield Ok(entry.sse());
                    if entry.ends {
                        return;
                    }
                }
                sent
            }
            Resume::Gap(latest) => {
                // A new client's first status, or a resumed one's resync.
                let name = if last.is_none() { "status" } else { "resync" };
                let data = job_data(&farm, &job).await.to_string();
                yield Ok(Event::default().id(latest.to_string()).event(name).data(data));
                if job.status.is_terminal() {
                    return;
                }
                latest
            }
        };
        let mut resync_timer = tokio::time::interval(RESYNC_EVERY);
        resync_timer.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        resync_timer.tick().await;
        loop {
            // What to send: the journal's entries of this job after `sent`,
            // or `None` when they are lost (send the job as it is now).
            let entries: Option<Vec<Arc<Entry>>> = tokio::select! {
                r = rx.recv() => match r {
                    Ok(entry) if entry.id <= sent => continue,
                    Ok(entry) => match entry.job.as_deref() {
                        Some(job) if job != id => continue,
                        Some(_) => Some(vec![entry]),
                        None => {
                            sent = entry.id;
                            None
                        }
                    },
                    // Too slow a reader: what the journal still keeps.
                    Err(RecvError::Lagged(_)) => match journal.resume_job(&id, sent) {
                        Resume::Replay(entries) => Some(entries),
                        Resume::Gap(latest) => {
                            sent = latest;
                            None
                        }
                    },
                    Err(RecvError::Closed) => break,
                },
                _ = resync_timer.tick() => {
                    match farm.store().job(&id).await {
                        Ok(Some(job)) if job.status.is_terminal() => {
                            // Its final status may be on its way: send what
                            // the journal has, and the job if that is not it.
                            if let Resume::Replay(entries) = journal.resume_job(&id, sent) {
                                for entry in entries {
                                    yield Ok(entry.sse());
                                    if entry.ends {
                                        return;
                                    }
                                }
                            }
                            let data = job_data(&farm, &job).await.to_string();
                            yield Ok(Event::default().event("status").data(data));
                            break;
                        }
                        Ok(None) => {
                            yield Ok(deleted(&id));
                            break;
                        }
                        _ => continue,
                    }
                }
                _ = shutdown.cancelled() => break,
            };
            match entries {
                Some(entries) => {
                    for entry in entries {
                        if entry.id <= sent {
                            continue;
                        }
                        sent = entry.id;
                        yield Ok(entry.sse());
                        if entry.ends {
                            return;
                        }
                    }
                }
                None => match farm.store().job(&id).await {
                    Ok(Some(job)) => {
                        let data = job_data(&farm, &job).await.to_string();
                        yield Ok(Event::default().id(sent.to_string()).event("resync").data(data));
                        if job.status.is_terminal() {
                            break;
                        }
                    }
                    Ok(None) => {
                        yield Ok(deleted(&id));
                        break;
                    }
                    Err(e) => {
                        tracing::error!(job = %id, error = %e, "SSE: reading job failed");
                        break;
                    }
                },
            }
        }
    };
    Ok(Sse::new(events).keep_alive(KeepAlive::default()))
}
