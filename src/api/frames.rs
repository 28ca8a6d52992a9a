//! `/v1/jobs/{id}/frames…`: the frames of a sequence job, each with its
//! progress and, once assembled, its images. A one-image job has no frames
//! (409 pointing to its `image.*` routes).
use super::images::send_stored;
use super::model::rfc3339;
use super::{AppError, AppState};
use crate::farm::ResultImage;
use crate::store::{FrameRecord, JobRecord};
use axum::extract::rejection::QueryRejection;
use axum::extract::{Path, Query, State};
use axum::http::{HeaderMap, Method};
use axum::response::Response;
use axum::Json;
use serde::{Deserialize, Serialize};

/// One frame as the API shows it.
#[derive(Clone, Debug, Serialize)]
pub struct FrameView {
    pub frame: i64,
    /// The frame's scene file (inside the upload).
    pub scene_file: String,
    /// `queued` (no bucket done yet), `rendering`, or `done` (images ready).
    pub status: &'static str,
    pub width: i64,
    pub height: i64,
    pub buckets_done: i64,
    pub buckets_total: i64,
    pub progress: f64,
    pub finished_at: Option<String>,
    pub links: FrameLinks,
}

#[derive(Clone, Debug, Serialize)]
pub struct FrameLinks {
    #[serde(rename = "self")]
    pub this: String,
    pub image_exr: String,
    pub image_png: String,
    pub preview_png: String,
}

impl FrameView {
    fn new(job_id: &str, f: &FrameRecord) -> FrameView {
        let base = format!("/v1/jobs/{job_id}/frames/{}", f.frame);
        let status = if f.done {
            "done"
        } else if f.buckets_done > 0 {
            "rendering"
        } else {
            "queued"
        };
        FrameView {
            frame: f.frame,
            scene_file: f.scene_file.clone(),
            status,
            width: f.width,
            height: f.height,
            buckets_done: f.buckets_done,
            buckets_total: f.buckets,
            progress: if f.done {
                1.0
            } else {
                f.buckets_done as f64 / f.buckets.max(1) as f64
            },
            finished_at: f.finished_at.map(rfc3339),
            links: FrameLinks {
                image_exr: format!("{base}/image.exr"),
                image_png: format!("{base}/image.png"),
                preview_png: format!("{base}/preview.png"),
                this: base,
            },
        }
    }
}

#[derive(Debug, Deserialize)]
pub struct FramesQuery {
    limit: Option<i64>,
    /// Position (0-based, in frame order) of the first frame of the page.
    cursor: Option<i64>,
}

#[derive(Serialize)]
pub struct FramePage {
    frames: Vec<FrameView>,
    /// Pass as `cursor` for the next page; null on the last page.
    next_cursor: Option<i64>,
}

async fn sequence_job(state: &AppState, id: &str) -> Result<JobRecord, AppError> {
    let job = state
        .farm
        .store()
        .job(id)
        .await?
        .ok_or_else(|| AppError::job_not_found(id))?;
    if job.frames.is_none() {
        return Err(AppError::Conflict(format!(
            "job {id} is one image, not a sequence: see /v1/jobs/{id}/image.exr"
        )));
    }
    Ok(job)
}

/// A frame number from the path: digits only (at most nine).
fn frame_number(raw: &str) -> Result<i64, AppError> {
    if raw.is_empty() || raw.len() > 9 || !raw.bytes().all(|b| b.is_ascii_digit()) {
        let shown: String = raw.chars().take(32).collect();
        return Err(AppError::BadRequest(format!(
            "frame {shown:?} is not a frame number"
        )));
    }
    raw.parse()
        .map_err(|_| AppError::BadRequest(format!("frame {raw:?} is not a frame number")))
}

async fn one_frame(
    state: &AppState,
    id: &str,
    raw: &str,
) -> Result<(JobRecord, FrameRecord), AppError> {
    let job = sequence_job(state, id).await?;
    let n = frame_number(raw)?;
    let frame = state
        .farm
        .store()
        .frame(id, n)
        .await?
        .ok_or_else(|| AppError::NotFound(format!("job {id} has no frame {n}")))?;
    Ok((job, frame))
}

/// `GET /v1/jobs/{id}/frames?limit=&cursor=`: frames in frame order.
pub async fn list(
    State(state): State<AppState>,
    Path(id): Path<String>,
    query: Result<Query<FramesQuery>, QueryRejection>,
) -> Result<Json<FramePage>, AppError> {
    let Query(query) = query.map_err(|e| AppError::BadRequest(e.body_text()))?;
    let limit = query.limit.unwrap_or(100);
    if !(1..=1000).contains(&limit) {
        return Err(AppError::Invalid(format!(
            "limit {limit} is outside 1..=1000"
        )));
    }
    let from = query.cursor.unwrap_or(0);
    if from < 0 {
        return Err(AppError::Invalid(format!("cursor {from} is negative")));
    }
    sequence_job(&state, &id).await?;
    let mut frames = state.farm.store().frame_page(&id, from, limit + 1).await?;
    let more = frames.len() as i64 > limit;
    frames.truncate(limit as usize);
    let next_cursor = more.then(|| from + limit);
    Ok(Json(FramePage {
        frames: frames.iter().map(|f| FrameView::new(&id, f)).collect(),
        next_cursor,
    }))
}

/// `GET /v1/jobs/{id}/frames/{n}`.
pub async fn get_one(
    State(state): State<AppState>,
    Path((id, n)): Path<(String, String)>,
) -> Result<Json<FrameView>, AppError> {
    let (_, frame) = one_frame(&state, &id, &n).await?;
    Ok(Json(FrameView::new(&id, &frame)))
}

async fn send_frame_image(
    state: &AppState,
    id: &str,
    n: &str,
    image: ResultImage,
    method: &Method,
    headers: &HeaderMap,
    download: impl FnOnce(&JobRecord, &FrameRecord) -> String,
) -> Result<Response, AppError> {
    let (job, frame) = one_frame(state, id, n).await?;
    if !frame.done {
        return Err(AppError::Conflict(format!(
            "frame {} of job {id} is not done yet ({} of {} buckets); its image exists once it is",
            frame.frame, frame.buckets_done, frame.buckets
        )));
    }
    let name = download(&job, &frame);
    send_stored(state, &job, Some(frame.frame), image, method, headers, name).await
}

/// The download name of a frame: the pattern's numbering, the image's
/// extension, no folders (`shot.0007.exr`).
pub(super) fn frame_file_name(job: &JobRecord, frame: i64, ext: &str) -> String {
    let named = job
        .frames
        .as_ref()
        .and_then(|f| crate::sequence::FramePattern::parse(&f.pattern).ok())
        .map(|p| p.base_name().with_extension(ext).file(frame));
    named.unwrap_or_else(|| format!("{frame:09}.{ext}"))
}

/// `GET /v1/jobs/{id}/frames/{n}/image.exr` — 409 until the frame is done.
pub async fn exr(
    State(state): State<AppState>,
    Path((id, n)): Path<(String, String)>,
    method: Method,
    headers: HeaderMap,
) -> Result<Response, AppError> {
    send_frame_image(
        &state,
        &id,
        &n,
        ResultImage::Exr,
        &method,
        &headers,
        |j, f| frame_file_name(j, f.frame, "exr"),
    )
    .await
}

/// `GET /v1/jobs/{id}/frames/{n}/image.png` — 409 until the frame is done.
pub async fn png(
    State(state): State<AppState>,
    Path((id, n)): Path<(String, String)>,
    method: Method,
    headers: HeaderMap,
) -> Result<Response, AppError> {
    send_frame_image(
        &state,
        &id,
        &n,
        ResultImage::Png,
        &method,
        &headers,
        |j, f| frame_file_name(j, f.frame, "png"),
    )
    .await
}

/// `GET /v1/jobs/{id}/frames/{n}/preview.png` — the frame's PNG once it is
/// done; 409 before.
pub async fn preview(
    State(state): State<AppState>,
    Path((id, n)): Path<(String, String)>,
    method: Method,
    headers: HeaderMap,
) -> Result<Response, AppError> {
    send_frame_image(
        &state,
        &id,
        &n,
        ResultImage::Png,
        &method,
        &headers,
        |j, f| frame_file_name(j, f.frame, "png").replace(".png", "-preview.png"),
    )
    .await
}
