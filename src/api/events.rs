//! `GET /v1/jobs/{id}/events`: Server-Sent Events for one job.
//!
//! The stream opens with a `status` event (the job object as it is now), then
//! sends a `bucket` event per stored bucket and a `status` event per state
//! change, and ends after the job reaches a final state (or is deleted, with a
//! `deleted` event). Works with `curl -N`. Events of other processes arrive
//! through the farm's event bus; a periodic look at the job ends the stream
//! even if its final event was lost (e.g. while the bus reconnected).
use super::model::JobView;
use super::{AppError, AppState};
use crate::farm::FarmEvent;
use axum::extract::{Path, State};
use axum::response::sse::{Event, KeepAlive, Sse};
use futures_util::Stream;
use std::convert::Infallible;
use std::time::Duration;
use tokio::sync::broadcast::error::RecvError;

/// How often an open stream checks whether its job ended unnoticed.
const RESYNC_EVERY: Duration = Duration::from_secs(2);

fn status_event(view: &JobView) -> Event {
    Event::default()
        .event("status")
        .json_data(view)
        .expect("job view serializes")
}

pub async fn stream(
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> Result<Sse<impl Stream<Item = Result<Event, Infallible>>>, AppError> {
    let farm = state.farm.clone();
    // Subscribe before reading the job, so no change falls in between.
    let mut rx = farm.subscribe();
    let job = farm
        .store()
        .job(&id)
        .await?
        .ok_or_else(|| AppError::job_not_found(&id))?;
    let shutdown = farm.shutdown_token();
    let events = async_stream::stream! {
        yield Ok(status_event(&JobView::new(&job, None, None)));
        if job.status.is_terminal() {
            return;
        }
        let mut resync_timer = tokio::time::interval(RESYNC_EVERY);
        resync_timer.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        resync_timer.tick().await;
        loop {
            let received = tokio::select! {
                r = rx.recv() => r,
                _ = resync_timer.tick() => {
                    match farm.store().job(&id).await {
                        Ok(Some(job)) if job.status.is_terminal() => {
                            yield Ok(status_event(&JobView::new(&job, None, None)));
                            break;
                        }
                        Ok(None) => {
                            yield Ok(Event::default().event("deleted").data(serde_json::json!({ "id": id }).to_string()));
                            break;
                        }
                        _ => continue,
                    }
                }
                _ = shutdown.cancelled() => break,
            };
            let resync = match received {
                Ok(event) if event.job_id() != id => continue,
                Ok(FarmEvent::Bucket { index, x, y, w, h, buckets_done, buckets_total, progress, frame, .. }) => {
                    let mut data = serde_json::json!({
                        "index": index, "x": x, "y": y, "w": w, "h": h,
                        "buckets_done": buckets_done, "buckets_total": buckets_total,
                        "progress": progress,
                    });
                    if let Some(frame) = frame {
                        data["frame"] = frame.into();
                    }
                    yield Ok(Event::default().event("bucket").data(data.to_string()));
                    continue;
                }
                Ok(FarmEvent::Frame { frame, frames_done, frames_total, .. }) => {
                    let data = serde_json::json!({
                        "frame": frame, "frames_done": frames_done, "frames_total": frames_total,
                    });
                    yield Ok(Event::default().event("frame").data(data.to_string()));
                    continue;
                }
                Ok(FarmEvent::Created { .. } | FarmEvent::WorkerDrain { .. }) => continue,
                Ok(FarmEvent::Deleted { .. }) => {
                    yield Ok(Event::default().event("deleted").data(serde_json::json!({ "id": id }).to_string()));
                    break;
                }
                // Events arrive in order: a final status comes after the job's
                // last bucket event, so end on the event's status.
                Ok(FarmEvent::Status { status, .. }) => Some(status.is_terminal()),
                // Missed events: send the current state instead.
                Err(RecvError::Lagged(_)) => None,
                Err(RecvError::Closed) => break,
            };
            {
                match farm.store().job(&id).await {
                    Ok(Some(job)) => {
                        yield Ok(status_event(&JobView::new(&job, None, None)));
                        if resync.unwrap_or(job.status.is_terminal()) {
                            break;
                        }
                    }
                    Ok(None) => {
                        yield Ok(Event::default().event("deleted").data(serde_json::json!({ "id": id }).to_string()));
                        break;
                    }
                    Err(e) => {
                        tracing::error!(job = %id, error = %e, "SSE: reading job failed");
                        break;
                    }
                }
            }
        }
    };
    Ok(Sse::new(events).keep_alive(KeepAlive::default()))
}
