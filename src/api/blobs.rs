//! `HEAD /v1/blobs/{sha256}` and `PUT /v1/blobs/{sha256}`: clients ask
//! which files the server already has and upload the others once; a
//! submission then names them by reference (an `asset_ref` or `scene_ref`
//! multipart part, or a tar entry with a `SUNFARM.sha256` pax record).
//!
//! A `PUT` body is streamed to a spool file while it is hashed, at most
//! `--max-upload-mb`, and kept only when its SHA-256 is the one in the path.
//! Blobs no job uses yet may total at most [`UNUSED_FACTOR`] uploads; they
//! are removed after [`crate::farm::content::UNUSED_BLOB_TTL`].
use super::upload::{body_error, too_large};
use super::{AppError, AppState};
use crate::store::is_sha256;
use axum::extract::{Path, Request, State};
use axum::http::{header, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use futures_util::StreamExt;
use sha2::{Digest, Sha256};
use tokio::io::AsyncWriteExt;

/// Blobs put ahead of a submission and not used by a job may total this
/// many times `--max-upload-mb`.
pub(super) const UNUSED_FACTOR: u64 = 4;

#[derive(serde::Serialize)]
struct BlobView {
    sha256: String,
    size: i64,
}

fn check_name(sha256: &str) -> Result<(), AppError> {
    if is_sha256(sha256) {
        Ok(())
    } else {
        let shown: String = sha256.chars().take(80).collect();
        Err(AppError::BadRequest(format!(
            "{shown:?} is not a SHA-256: 64 lowercase hex digits"
        )))
    }
}

/// `HEAD /v1/blobs/{sha256}`: 200 with the size in `Content-Length` when the
/// server has the blob, else 404.
pub async fn head(
    State(state): State<AppState>,
    Path(sha256): Path<String>,
) -> Result<Response, AppError> {
    check_name(&sha256)?;
    match state.farm.blob_size(&sha256).await? {
        Some(size) => {
            Ok((StatusCode::OK, [(header::CONTENT_LENGTH, size.to_string())]).into_response())
        }
        None => Err(AppError::NotFound(format!("no blob {sha256}"))),
    }
}

/// Removes a spool file unless it was taken.
struct Spool(Option<std::path::PathBuf>);

impl Drop for Spool {
    fn drop(&mut self) {
        if let Some(path) = self.0.take() {
            let _ = std::fs::remove_file(path);
        }
    }
}

/// `PUT /v1/blobs/{sha256}`: stores the body as that blob after checking
/// its hash (400 on a mismatch). 201 when stored, 200 when the server had
/// it already (the body is then not read).
pub async fn put(
    State(state): State<AppState>,
    Path(sha256): Path<String>,
    req: Request,
) -> Result<Response, AppError> {
    check_name(&sha256)?;
    let limits = state.upload_limits;
    let limit = limits.max_upload_bytes;
    let declared = req
        .headers()
        .get(header::CONTENT_LENGTH)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.parse::<u64>().ok());
    if declared.is_some_and(|n| n > limit) {
        return Err(too_large(limit));
    }
    let farm = &state.farm;
    if let Some(size) = farm.blob_size(&sha256).await? {
        return Ok((StatusCode::OK, Json(BlobView { sha256, size })).into_response());
    }
    let cap = limit.saturating_mul(UNUSED_FACTOR);
    let unused = farm.unused_blob_bytes().await?.max(0) as u64;
    if unused.saturating_add(declared.unwrap_or(0)) > cap {
        return Err(AppError::PayloadTooLarge(format!(
            "blobs waiting for a job already take {} MiB of the {} MiB allowed; submit the job that uses them first",
            unused >> 20,
            cap >> 20
        )));
    }
    let dir = farm.blob_incoming_dir();
    tokio::fs::create_dir_all(&dir).await.map_err(store_io)?;
    let path = dir.join(uuid::Uuid::now_v7().simple().to_string());
    let mut spool = Spool(Some(path.clone()));
    let mut file = tokio::fs::File::create(&path).await.map_err(store_io)?;
    let mut hasher = Sha256::new();
    let mut total = 0u64;
    let mut body = req.into_body().into_data_stream();
    while let Some(chunk) = body.next().await {
        let chunk = chunk.map_err(|e| body_error(e, &limits))?;
        total = total.saturating_add(chunk.len() as u64);
        if total > limit {
            return Err(too_large(limit));
        }
        hasher.update(&chunk);
        file.write_all(&chunk).await.map_err(store_io)?;
    }
    file.flush().await.map_err(store_io)?;
    drop(file);
    let got = crate::farm::content::hex(&hasher.finalize());
    if got != sha256 {
        return Err(AppError::BadRequest(format!(
            "the body's SHA-256 is {got}, not {sha256}"
        )));
    }
    if unused.saturating_add(total) > cap {
        return Err(AppError::PayloadTooLarge(format!(
            "blobs waiting for a job would take more than the {} MiB allowed",
            cap >> 20
        )));
    }
    farm.adopt_blob(&sha256, &path, total).await?;
    spool.0 = None;
    let size = i64::try_from(total).unwrap_or(i64::MAX);
    Ok((StatusCode::CREATED, Json(BlobView { sha256, size })).into_response())
}

fn store_io(e: std::io::Error) -> AppError {
    AppError::internal("storing the blob", e)
}
