//! Result images: `image.exr` (float RGBA), `image.png` (sRGB), and
//! `preview.png` (the finished buckets so far, the rest transparent).
use super::{AppError, AppState};
use crate::farm::ResultImage;
use crate::store::{JobRecord, JobStatus};
use axum::body::Body;
use axum::extract::{Path, State};
use axum::http::header;
use axum::response::{IntoResponse, Response};

async fn completed_job(state: &AppState, id: &str) -> Result<JobRecord, AppError> {
    let job = state
        .farm
        .store()
        .job(id)
        .await?
        .ok_or_else(|| AppError::job_not_found(id))?;
    if job.status != JobStatus::Completed {
        return Err(AppError::Conflict(format!(
            "job is {}; the image exists once it is completed (see preview.png meanwhile)",
            job.status
        )));
    }
    Ok(job)
}

async fn send_result(
    state: &AppState,
    job: &JobRecord,
    image: ResultImage,
    content_type: &'static str,
    download: String,
) -> Result<Response, AppError> {
    let result = state
        .farm
        .open_result(&job.id, image)
        .await
        .map_err(|e| AppError::Internal(e.to_string()))?;
    let body = Body::from_stream(result.chunks);
    let mut response = (
        [
            (header::CONTENT_TYPE, content_type.to_string()),
            (
                header::CONTENT_DISPOSITION,
                format!("inline; filename=\"{download}\""),
            ),
        ],
        body,
    )
        .into_response();
    if let Some(len) = result.len {
        response
            .headers_mut()
            .insert(header::CONTENT_LENGTH, len.into());
    }
    Ok(response)
}

/// `GET /v1/jobs/{id}/image.exr` — 409 until completed.
pub async fn exr(
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> Result<Response, AppError> {
    let job = completed_job(&state, &id).await?;
    let name = format!("{}.exr", job.id);
    send_result(&state, &job, ResultImage::Exr, "image/x-exr", name).await
}

/// `GET /v1/jobs/{id}/image.png` — 409 until completed.
pub async fn png(
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> Result<Response, AppError> {
    let job = completed_job(&state, &id).await?;
    let name = format!("{}.png", job.id);
    send_result(&state, &job, ResultImage::Png, "image/png", name).await
}

/// `GET /v1/jobs/{id}/preview.png` — the image so far, in any state.
pub async fn preview(
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> Result<Response, AppError> {
    let store = state.farm.store();
    let job = store
        .job(&id)
        .await?
        .ok_or_else(|| AppError::job_not_found(&id))?;
    if job.status == JobStatus::Completed {
        let name = format!("{}-preview.png", job.id);
        return send_result(&state, &job, ResultImage::Png, "image/png", name).await;
    }
    let buckets = store.buckets_of(&id).await?;
    let film = state
        .farm
        .film_of(&job, &buckets)
        .await
        .map_err(AppError::Internal)?;
    // PNG encoding: off the async threads, not render work.
    let png = tokio::task::spawn_blocking(move || crate::farm::encode_png(&film))
        .await
        .map_err(|e| AppError::Internal(e.to_string()))?
        .map_err(AppError::Internal)?;
    Ok((
        [
            (header::CONTENT_TYPE, "image/png"),
            (header::CACHE_CONTROL, "no-store"),
        ],
        png,
    )
        .into_response())
}
