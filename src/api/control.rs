//! Job control routes: pause, resume, requeue, the bucket timeline and
//! bulk delete. Each goes through the farm's job lookup as cancel does
//! (`Ok(None)` → 404, a job in the wrong state → 409).
use super::model::{rfc3339, JobView};
use super::{AppError, AppState};
use crate::store::{JobRecord, JobStatus, Requeue, TimelineBucket, TIMELINE_PAGE_MAX};
use axum::extract::rejection::QueryRejection;
use axum::extract::{Path, Query, State};
use axum::Json;
use serde::{Deserialize, Serialize};

/// The job object of a control route's answer, with its ETA.
async fn view(state: &AppState, job: &JobRecord) -> Result<Json<JobView>, AppError> {
    let mut view = JobView::new(job, None, None);
    view.eta_seconds = state.farm.eta_seconds(job).await?;
    Ok(Json(view))
}

/// `POST /v1/jobs/{id}/pause`: no new bucket starts; rendering ones finish
/// and are kept. Pausing a paused job answers it unchanged.
pub async fn pause(
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> Result<Json<JobView>, AppError> {
    let (job, changed) = state
        .farm
        .pause(&id)
        .await?
        .ok_or_else(|| AppError::job_not_found(&id))?;
    if !changed && job.status != JobStatus::Paused {
        return Err(AppError::Conflict(format!(
            "job is {}; only queued or rendering jobs can be paused",
            job.status
        )));
    }
    view(&state, &job).await
}

/// `POST /v1/jobs/{id}/resume`.
pub async fn resume(
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> Result<Json<JobView>, AppError> {
    let (job, changed) = state
        .farm
        .resume(&id)
        .await?
        .ok_or_else(|| AppError::job_not_found(&id))?;
    if !changed {
        return Err(AppError::Conflict(format!(
            "job is {}; only paused jobs can be resumed",
            job.status
        )));
    }
    view(&state, &job).await
}

#[derive(Debug, Deserialize)]
pub struct RequeueQuery {
    /// Render every bucket again, not only those that are not done.
    #[serde(default)]
    all: bool,
}

/// `POST /v1/jobs/{id}/requeue[?all=true]` on a failed or canceled job.
pub async fn requeue(
    State(state): State<AppState>,
    Path(id): Path<String>,
    query: Result<Query<RequeueQuery>, QueryRejection>,
) -> Result<Json<JobView>, AppError> {
    let Query(query) = query.map_err(|e| AppError::BadRequest(e.body_text()))?;
    let what = if query.all {
        Requeue::All
    } else {
        Requeue::Missing
    };
    let (job, changed) = state
        .farm
        .requeue(&id, what)
        .await?
        .ok_or_else(|| AppError::job_not_found(&id))?;
    if !changed {
        return Err(AppError::Conflict(format!(
            "job is {}; only failed or canceled jobs can be requeued",
            job.status
        )));
    }
    view(&state, &job).await
}

#[derive(Debug, Deserialize)]
pub struct TimelineQuery {
    /// Only the buckets of this frame (sequences).
    frame: Option<i64>,
    /// Buckets after this index (the previous page's `next_cursor`).
    cursor: Option<i64>,
    limit: Option<i64>,
}

#[derive(Serialize)]
pub struct TimelineView {
    job_id: String,
    buckets_total: i64,
    buckets: Vec<TimelineEntry>,
    /// Pass as `cursor` for the next page; null on the last page.
    next_cursor: Option<i64>,
}

#[derive(Serialize)]
pub struct TimelineEntry {
    index: i64,
    #[serde(skip_serializing_if = "Option::is_none")]
    frame: Option<i64>,
    x: i64,
    y: i64,
    w: i64,
    h: i64,
    /// `queued`, `rendering` (leased) or `done`.
    status: &'static str,
    worker: Option<String>,
    started_at: Option<String>,
    finished_at: Option<String>,
    render_ms: i64,
    rays: i64,
    attempts: i64,
    renders: i64,
    failures: i64,
}

impl From<TimelineBucket> for TimelineEntry {
    fn from(b: TimelineBucket) -> Self {
        let done = b.state == "done";
        TimelineEntry {
            index: b.idx,
            frame: b.frame,
            x: b.x,
            y: b.y,
            w: b.w,
            h: b.h,
            status: match b.state.as_str() {
                "done" => "done",
                "leased" => "rendering",
                _ => "queued",
            },
            worker: b.worker,
            started_at: b.started_at.map(rfc3339),
            // A requeued bucket keeps its old finish time in the row.
            finished_at: b.finished_at.filter(|_| done).map(rfc3339),
            render_ms: b.render_ms,
            rays: b.rays,
            attempts: b.attempts,
            renders: b.renders,
            failures: b.failures,
        }
    }
}

/// `GET /v1/jobs/{id}/buckets[?frame=&cursor=&limit=]`: the bucket
/// timeline, in bucket order, at most 10,000 per page.
pub async fn buckets(
    State(state): State<AppState>,
    Path(id): Path<String>,
    query: Result<Query<TimelineQuery>, QueryRejection>,
) -> Result<Json<TimelineView>, AppError> {
    let Query(query) = query.map_err(|e| AppError::BadRequest(e.body_text()))?;
    let limit = query.limit.unwrap_or(TIMELINE_PAGE_MAX);
    if !(1..=TIMELINE_PAGE_MAX).contains(&limit) {
        return Err(AppError::Invalid(format!(
            "limit {limit} is outside 1..={TIMELINE_PAGE_MAX}"
        )));
    }
    let after = query.cursor.unwrap_or(-1);
    if after < -1 {
        return Err(AppError::Invalid(format!("cursor {after} is below -1")));
    }
    let job = state
        .farm
        .store()
        .job(&id)
        .await?
        .ok_or_else(|| AppError::job_not_found(&id))?;
    let rows = state
        .farm
        .store()
        .bucket_timeline(&id, query.frame, after, limit + 1)
        .await?;
    let more = rows.len() as i64 > limit;
    let mut buckets: Vec<TimelineEntry> = rows.into_iter().map(TimelineEntry::from).collect();
    buckets.truncate(limit as usize);
    let next_cursor = if more {
        buckets.last().map(|b| b.index)
    } else {
        None
    };
    Ok(Json(TimelineView {
        job_id: job.id,
        buckets_total: job.buckets_total,
        buckets,
        next_cursor,
    }))
}

#[derive(Debug, Deserialize)]
pub struct BulkDeleteQuery {
    status: Option<String>,
    finished_before: Option<String>,
}

#[derive(Serialize)]
pub struct BulkDeleted {
    deleted: u64,
}

/// `DELETE /v1/jobs?status=completed|failed|canceled[&finished_before=RFC3339]`:
/// deletes those jobs and their files; answers how many.
pub async fn delete_bulk(
    State(state): State<AppState>,
    query: Result<Query<BulkDeleteQuery>, QueryRejection>,
) -> Result<Json<BulkDeleted>, AppError> {
    let Query(query) = query.map_err(|e| AppError::BadRequest(e.body_text()))?;
    let status = query
        .status
        .as_deref()
        .ok_or_else(|| {
            AppError::BadRequest(
                "say which jobs: status=completed, failed or canceled (and finished_before)".into(),
            )
        })?
        .parse::<JobStatus>()
        .map_err(AppError::BadRequest)?;
    if !status.is_terminal() {
        return Err(AppError::Invalid(format!(
            "status {status}: only completed, failed or canceled jobs can be deleted in bulk"
        )));
    }
    let before = match query.finished_before.as_deref() {
        None => crate::store::now_ms().saturating_add(1),
        Some(raw) => parse_time_ms(raw).ok_or_else(|| {
            let shown: String = raw.chars().take(64).collect();
            AppError::BadRequest(format!(
                "finished_before {shown:?} is not an RFC 3339 time (e.g. 2026-01-31T00:00:00Z)"
            ))
        })?,
    };
    let deleted = state.farm.delete_finished(status, before).await?;
    Ok(Json(BulkDeleted { deleted }))
}

/// An RFC 3339 time in milliseconds since the epoch: `Z` or a `±HH:MM`
/// offset (a `+` that a query string turned into a space counts as `+`).
fn parse_time_ms(raw: &str) -> Option<i64> {
    let raw = raw.trim_matches(|c: char| c == '\t' || c == '\n' || c == '\r');
    let to_ms = |t: std::time::SystemTime| {
        t.duration_since(std::time::UNIX_EPOCH)
            .ok()
            .map(|d| d.as_millis().min(i64::MAX as u128) as i64)
    };
    if raw.len() > 6 && raw.is_char_boundary(raw.len() - 6) {
        let (head, tail) = raw.split_at(raw.len() - 6);
        let b = tail.as_bytes();
        if matches!(b[0], b'+' | b'-' | b' ') && b[3] == b':' {
            let hours: i64 = tail.get(1..3)?.parse().ok()?;
            let minutes: i64 = tail.get(4..6)?.parse().ok()?;
            if hours > 23 || minutes > 59 {
                return None;
            }
            let offset = (hours * 60 + minutes) * 60_000;
            let local = to_ms(humantime::parse_rfc3339(&format!("{}Z", head.trim_end())).ok()?)?;
            return Some(if b[0] == b'-' {
                local + offset
            } else {
                local - offset
            });
        }
    }
    to_ms(humantime::parse_rfc3339(raw.trim()).ok()?)
}

#[cfg(test)]
mod tests {
    use super::parse_time_ms;

    #[test]
    fn rfc3339_times_with_zones() {
        assert_eq!(parse_time_ms("1970-01-01T00:00:01Z"), Some(1000));
        assert_eq!(parse_time_ms("1970-01-01T01:00:01+01:00"), Some(1000));
        assert_eq!(parse_time_ms("1970-01-01T01:00:01 01:00"), Some(1000));
        assert_eq!(parse_time_ms("1970-01-01T00:00:00.5Z"), Some(500));
        assert_eq!(parse_time_ms("1970-01-01T00:00:00-00:30"), Some(1_800_000));
        for bad in [
            "",
            "yesterday",
            "1970-01-01T00:00:00+24:00",
            "99999-01-01T00:00:00Z",
            "1970-01-01T00:00:00+0é:00",
        ] {
            assert_eq!(parse_time_ms(bad), None, "{bad:?}");
        }
    }
}
