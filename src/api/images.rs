//! Result images: `image.exr` (float RGBA) and `image.png` (sRGB), with
//! single `Range` requests (206, or 416 outside the file) for both storages,
//! and HEAD answered from the size alone. `preview.png` is in
//! [`super::preview`].
use super::{AppError, AppState};
use crate::farm::{ResultImage, Storage};
use crate::store::blobs::{PART_BYTES, RESULT_PREFIX};
use crate::store::{JobRecord, JobStatus, Store};
use axum::body::Body;
use axum::extract::{Path, State};
use axum::http::{header, HeaderMap, Method, StatusCode};
use axum::response::{IntoResponse, Response};
use futures_util::StreamExt;
use tokio::io::{AsyncReadExt, AsyncSeekExt};

pub(super) async fn completed_job(state: &AppState, id: &str) -> Result<JobRecord, AppError> {
    let job = state
        .farm
        .store()
        .job(id)
        .await?
        .ok_or_else(|| AppError::job_not_found(id))?;
    if job.frames.is_some() {
        return Err(AppError::Conflict(format!(
            "job {id} is a sequence: its images are per frame, at /v1/jobs/{id}/frames/{{n}}/image.exr \
             (list them at /v1/jobs/{id}/frames)"
        )));
    }
    if job.status != JobStatus::Completed {
        return Err(AppError::Conflict(format!(
            "job is {}; the image exists once it is completed (see preview.png meanwhile)",
            job.status
        )));
    }
    Ok(job)
}

/// What a `Range` header asks of a file of `len` bytes.
#[derive(Debug, PartialEq, Eq)]
pub(super) enum Wanted {
    /// No range, or one this server ignores (several ranges, other units,
    /// bad syntax: RFC 9110 lets a server answer those with the whole file).
    Whole,
    /// Bytes `start..=end`.
    Part { start: u64, end: u64 },
    /// A valid range that lies outside the file.
    Unsatisfiable,
}

pub(super) fn wanted_range(headers: &HeaderMap, len: u64) -> Wanted {
    let Some(spec) = headers
        .get(header::RANGE)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.trim().strip_prefix("bytes="))
    else {
        return Wanted::Whole;
    };
    if spec.contains(',') {
        return Wanted::Whole;
    }
    let Some((first, last)) = spec.trim().split_once('-') else {
        return Wanted::Whole;
    };
    let number = |s: &str| -> Option<u64> {
        let s = s.trim();
        (!s.is_empty() && s.bytes().all(|b| b.is_ascii_digit()))
            .then(|| s.parse().ok())
            .flatten()
    };
    match (first.trim().is_empty(), last.trim().is_empty()) {
        // `bytes=-N`: the last N bytes.
        (true, false) => match number(last) {
            Some(0) => Wanted::Unsatisfiable,
            Some(_) if len == 0 => Wanted::Unsatisfiable,
            Some(n) => Wanted::Part {
                start: len.saturating_sub(n),
                end: len - 1,
            },
            None => Wanted::Whole,
        },
        // `bytes=A-` and `bytes=A-B`.
        (false, open_end) => {
            let Some(start) = number(first) else {
                return Wanted::Whole;
            };
            let end = if open_end {
                u64::MAX
            } else {
                match number(last) {
                    Some(end) if end >= start => end,
                    _ => return Wanted::Whole,
                }
            };
            if start >= len {
                Wanted::Unsatisfiable
            } else {
                Wanted::Part {
                    start,
                    end: end.min(len - 1),
                }
            }
        }
        (true, true) => Wanted::Whole,
    }
}

/// A stored result image: its size and where its bytes are.
pub(super) enum Stored {
    File(tokio::fs::File),
    Parts {
        store: Store,
        id: String,
        path: String,
    },
}

pub(super) async fn open_stored(
    state: &AppState,
    id: &str,
    frame: Option<i64>,
    image: ResultImage,
) -> Result<(Stored, u64), AppError> {
    let name = file_name(image);
    match state.farm.storage() {
        Storage::Files => {
            let paths = state.farm.job_paths(id);
            let dir = match frame {
                Some(n) => paths.frame(n).dir,
                None => paths.dir,
            };
            let path = dir.join(name);
            let file = tokio::fs::File::open(&path)
                .await
                .map_err(|e| AppError::internal(format!("opening the job's {name}"), e))?;
            let len = file
                .metadata()
                .await
                .map_err(|e| AppError::internal(format!("reading the job's {name}"), e))?
                .len();
            Ok((Stored::File(file), len))
        }
        Storage::Database => {
            let store = state.farm.store().clone();
            let path = match frame {
                Some(n) => crate::farm::frame_result_path(n, name),
                None => format!("{RESULT_PREFIX}{name}"),
            };
            let len = store
                .job_files(id, &path)
                .await?
                .iter()
                .find(|(p, _)| *p == path)
                .map(|(_, size)| u64::try_from(*size).unwrap_or(0))
                .ok_or_else(|| {
                    AppError::internal_message(format!("the job's {name} is not stored"))
                })?;
            let id = id.to_string();
            Ok((Stored::Parts { store, id, path }, len))
        }
    }
}

fn file_name(image: ResultImage) -> &'static str {
    match image {
        ResultImage::Exr => "image.exr",
        ResultImage::Png => "image.png",
    }
}

/// The bytes `start..start + count` of a stored image as a body.
pub(super) async fn body_of(stored: Stored, start: u64, count: u64) -> Result<Body, AppError> {
    match stored {
        Stored::File(mut file) => {
            file.seek(std::io::SeekFrom::Start(start))
                .await
                .map_err(|e| AppError::internal("reading the image", e))?;
            Ok(Body::from_stream(tokio_util::io::ReaderStream::new(
                file.take(count),
            )))
        }
        Stored::Parts { store, id, path } => {
            // Parts are PART_BYTES long except the last: skip to the part
            // holding `start`, then trim the first and last parts.
            let part_len = PART_BYTES as u64;
            let first = (start / part_len) as i64;
            let skip = (start % part_len) as usize;
            let state = (store, id, path, first, skip, count);
            let parts = futures_util::stream::unfold(
                state,
                |(store, id, path, part, skip, left)| async move {
                    if left == 0 {
                        return None;
                    }
                    let bytes = match store.job_file_part(&id, &path, part).await {
                        Ok(b) => b,
                        Err(e) => {
                            return Some((
                                Err(std::io::Error::other(e)),
                                (store, id, path, part, 0, 0),
                            ))
                        }
                    };
                    let from = skip.min(bytes.len());
                    let take =
                        (bytes.len() - from).min(usize::try_from(left).unwrap_or(usize::MAX));
                    if take == 0 {
                        return None;
                    }
                    let chunk = bytes[from..from + take].to_vec();
                    let left = left - take as u64;
                    Some((Ok(chunk), (store, id, path, part + 1, 0, left)))
                },
            );
            Ok(Body::from_stream(parts.boxed()))
        }
    }
}

/// Sends a stored image: whole (200), one range (206) or 416; HEAD gets
/// the headers only.
pub(super) async fn send_stored(
    state: &AppState,
    job: &JobRecord,
    frame: Option<i64>,
    image: ResultImage,
    method: &Method,
    headers: &HeaderMap,
    download: String,
) -> Result<Response, AppError> {
    let (stored, len) = open_stored(state, &job.id, frame, image).await?;
    let content_type = match image {
        ResultImage::Exr => "image/x-exr",
        ResultImage::Png => "image/png",
    };
    let (status, start, count) = match wanted_range(headers, len) {
        Wanted::Whole => (StatusCode::OK, 0, len),
        Wanted::Part { start, end } => (StatusCode::PARTIAL_CONTENT, start, end - start + 1),
        Wanted::Unsatisfiable => return Err(AppError::RangeNotSatisfiable(len)),
    };
    let body = if method == Method::HEAD {
        Body::empty()
    } else {
        body_of(stored, start, count).await?
    };
    let mut response = (
        status,
        [
            (header::CONTENT_TYPE, content_type.to_string()),
            (
                header::CONTENT_DISPOSITION,
                format!("inline; filename=\"{download}\""),
            ),
            (header::ACCEPT_RANGES, "bytes".to_string()),
        ],
        body,
    )
        .into_response();
    let h = response.headers_mut();
    h.insert(header::CONTENT_LENGTH, count.into());
    if status == StatusCode::PARTIAL_CONTENT {
        let range = format!("bytes {start}-{}/{len}", start + count - 1);
        if let Ok(v) = range.parse() {
            h.insert(header::CONTENT_RANGE, v);
        }
    }
    Ok(response)
}

/// `GET /v1/jobs/{id}/image.exr` — 409 until completed.
pub async fn exr(
    State(state): State<AppState>,
    Path(id): Path<String>,
    method: Method,
    headers: HeaderMap,
) -> Result<Response, AppError> {
    let job = completed_job(&state, &id).await?;
    let name = format!("{}.exr", job.id);
    send_stored(
        &state,
        &job,
        None,
        ResultImage::Exr,
        &method,
        &headers,
        name,
    )
    .await
}

/// `GET /v1/jobs/{id}/image.png` — 409 until completed.
pub async fn png(
    State(state): State<AppState>,
    Path(id): Path<String>,
    method: Method,
    headers: HeaderMap,
) -> Result<Response, AppError> {
    let job = completed_job(&state, &id).await?;
    let name = format!("{}.png", job.id);
    send_stored(
        &state,
        &job,
        None,
        ResultImage::Png,
        &method,
        &headers,
        name,
    )
    .await
}

#[cfg(test)]
mod tests {
    use super::*;

    fn range(v: &str, len: u64) -> Wanted {
        let mut h = HeaderMap::new();
        h.insert(header::RANGE, v.parse().unwrap());
        wanted_range(&h, len)
    }

    #[test]
    fn single_byte_ranges() {
        assert_eq!(range("bytes=0-9", 100), Wanted::Part { start: 0, end: 9 });
        assert_eq!(range("bytes=90-", 100), Wanted::Part { start: 90, end: 99 });
        assert_eq!(
            range("bytes=90-500", 100),
            Wanted::Part { start: 90, end: 99 }
        );
        assert_eq!(range("bytes=-10", 100), Wanted::Part { start: 90, end: 99 });
        assert_eq!(
            range("bytes=-1000", 100),
            Wanted::Part { start: 0, end: 99 }
        );
        assert_eq!(range("bytes=100-", 100), Wanted::Unsatisfiable);
        assert_eq!(range("bytes=-0", 100), Wanted::Unsatisfiable);
        assert_eq!(range("bytes=0-", 0), Wanted::Unsatisfiable);
        assert_eq!(range("bytes=5-1", 100), Wanted::Whole);
        assert_eq!(range("bytes=0-1,5-6", 100), Wanted::Whole);
        assert_eq!(range("items=0-1", 100), Wanted::Whole);
        assert_eq!(range("bytes=a-b", 100), Wanted::Whole);
        assert_eq!(range("bytes=+1-2", 100), Wanted::Whole);
        assert_eq!(range("bytes=99999999999999999999999-", 100), Wanted::Whole);
    }
}
