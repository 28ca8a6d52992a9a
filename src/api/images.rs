//! Result images: `image.exr` (float RGBA), `image.png` (sRGB), and
//! `preview.png` (the finished buckets so far, the rest transparent).
use super::{AppError, AppState};
use crate::store::{JobRecord, JobStatus};
use axum::body::Body;
use axum::extract::{Path, State};
use axum::http::header;
use axum::response::{IntoResponse, Response};
use std::path::PathBuf;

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

async fn send_file(
    path: PathBuf,
    content_type: &'static str,
    download: String,
) -> Result<Response, AppError> {
    let file = tokio::fs::File::open(&path)
        .await
        .map_err(|e| AppError::Internal(format!("opening {}: {e}", path.display())))?;
    let len = file.metadata().await.map(|m| m.len()).ok();
    let body = Body::from_stream(tokio_util::io::ReaderStream::new(file));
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
    if let Some(len) = len {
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
    let path = state.farm.job_paths(&job.id).image_exr();
    send_file(path, "image/x-exr", format!("{}.exr", job.id)).await
}

/// `GET /v1/jobs/{id}/image.png` — 409 until completed.
pub async fn png(
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> Result<Response, AppError> {
    let job = completed_job(&state, &id).await?;
    let path = state.farm.job_paths(&job.id).image_png();
    send_file(path, "image/png", format!("{}.png", job.id)).await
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
        let path = state.farm.job_paths(&job.id).image_png();
        return send_file(path, "image/png", format!("{}-preview.png", job.id)).await;
    }
    let buckets = store.buckets_of(&id).await?;
    let paths = state.farm.job_paths(&job.id);
    let (w, h) = (job.width as u32, job.height as u32);
    // File reads and PNG encoding: off the async threads, not render work.
    let png = tokio::task::spawn_blocking(move || {
        let film = crate::farm::film_from_tiles(&paths, w, h, &buckets)
            .map_err(|e| format!("reading tiles: {e}"))?;
        crate::farm::encode_png(&film)
    })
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
