//! `GET /v1/jobs/{id}/images.tar`: every finished frame of a sequence as
//! one uncompressed tar stream (`?format=exr`, the default, or `png`),
//! entries named by the job's pattern (`shot.0001.exr`) in frame order. Each
//! image is streamed from storage as it is read; the archive is never built
//! in memory or on disk. Frames not done yet are left out (the
//! `X-Frames-Included` header says how many are in).
use super::frames::frame_file_name;
use super::images::{body_of, open_stored};
use super::{AppError, AppState};
use crate::farm::ResultImage;
use axum::body::{Body, Bytes};
use axum::extract::rejection::QueryRejection;
use axum::extract::{Path, Query, State};
use axum::http::header;
use axum::response::{IntoResponse, Response};
use futures_util::StreamExt;
use serde::Deserialize;

const BLOCK: usize = 512;
/// Frames looked up per database round trip while streaming.
const PAGE: i64 = 256;

#[derive(Debug, Deserialize)]
pub struct TarQuery {
    format: Option<String>,
}

/// A ustar header for a regular file `name` (at most 100 bytes) of `size`.
pub(super) fn header(name: &str, size: u64, mtime_s: u64) -> [u8; BLOCK] {
    let mut h = [0u8; BLOCK];
    let put = |h: &mut [u8; BLOCK], at: usize, bytes: &[u8]| {
        h[at..at + bytes.len()].copy_from_slice(bytes);
    };
    put(&mut h, 0, name.as_bytes());
    put(&mut h, 100, b"0000644\0");
    put(&mut h, 108, b"0000000\0");
    put(&mut h, 116, b"0000000\0");
    put(&mut h, 124, format!("{size:011o}\0").as_bytes());
    put(
        &mut h,
        136,
        format!("{:011o}\0", mtime_s.min(0o77777777777)).as_bytes(),
    );
    h[156] = b'0';
    put(&mut h, 257, b"ustar\0");
    put(&mut h, 263, b"00");
    // The checksum is computed with its own field as spaces.
    put(&mut h, 148, b"        ");
    let sum: u64 = h.iter().map(|b| *b as u64).sum();
    put(&mut h, 148, format!("{sum:06o}\0 ").as_bytes());
    h
}

/// Zero bytes that pad an entry of `size` to a whole block.
fn padding(size: u64) -> usize {
    ((BLOCK as u64 - size % BLOCK as u64) % BLOCK as u64) as usize
}

/// `GET /v1/jobs/{id}/images.tar?format=exr|png`.
pub async fn images_tar(
    State(state): State<AppState>,
    Path(id): Path<String>,
    query: Result<Query<TarQuery>, QueryRejection>,
) -> Result<Response, AppError> {
    let Query(query) = query.map_err(|e| AppError::BadRequest(e.body_text()))?;
    let (image, ext) = match query.format.as_deref() {
        None | Some("exr") => (ResultImage::Exr, "exr"),
        Some("png") => (ResultImage::Png, "png"),
        Some(other) => {
            let shown: String = other.chars().take(32).collect();
            return Err(AppError::BadRequest(format!(
                "format {shown:?}: use exr or png"
            )));
        }
    };
    let job = state
        .farm
        .store()
        .job(&id)
        .await?
        .ok_or_else(|| AppError::job_not_found(&id))?;
    let Some(frames) = job.frames.clone() else {
        return Err(AppError::Conflict(format!(
            "job {id} is one image, not a sequence: see /v1/jobs/{id}/image.{ext}"
        )));
    };
    let included = frames.done;
    let store = state.farm.store().clone();
    let download = format!("{}-{ext}.tar", job.id);
    let stream = async_stream::stream! {
        let mut from = 0i64;
        let mut emitted = 0i64;
        'pages: loop {
            let page = match store.frame_page(&job.id, from, PAGE).await {
                Ok(page) => page,
                Err(e) => {
                    yield Err(std::io::Error::other(e));
                    return;
                }
            };
            if page.is_empty() {
                break;
            }
            from += page.len() as i64;
            for frame in page.iter().filter(|f| f.done) {
                // Exactly the frames counted in the header, even if more
                // finish while this streams.
                if emitted >= included {
                    break 'pages;
                }
                emitted += 1;
                let (stored, len) = match open_stored(&state, &job.id, Some(frame.frame), image).await {
                    Ok(opened) => opened,
                    Err(e) => {
                        yield Err(std::io::Error::other(e.to_string()));
                        return;
                    }
                };
                let mut name = frame_file_name(&job, frame.frame, ext);
                if name.len() > 100 {
                    name = format!("{:09}.{ext}", frame.frame);
                }
                let mtime = frame.finished_at.unwrap_or(0).max(0) as u64 / 1000;
                yield Ok(Bytes::copy_from_slice(&header(&name, len, mtime)));
                let body = match body_of(stored, 0, len).await {
                    Ok(body) => body,
                    Err(e) => {
                        yield Err(std::io::Error::other(e.to_string()));
                        return;
                    }
                };
                let mut data = body.into_data_stream();
                let mut sent = 0u64;
                while let Some(chunk) = data.next().await {
                    match chunk {
                        Ok(chunk) => {
                            sent += chunk.len() as u64;
                            yield Ok(chunk);
                        }
                        Err(e) => {
                            yield Err(std::io::Error::other(e));
                            return;
                        }
                    }
                }
                if sent != len {
                    // A truncated entry would shift every later one: end broken.
                    yield Err(std::io::Error::other("a frame image changed while it was sent"));
                    return;
                }
                yield Ok(Bytes::from(vec![0u8; padding(len)]));
            }
        }
        // End of archive: two zero blocks.
        yield Ok(Bytes::from(vec![0u8; 2 * BLOCK]));
    };
    Ok((
        [
            (header::CONTENT_TYPE, "application/x-tar".to_string()),
            (
                header::CONTENT_DISPOSITION,
                format!("attachment; filename=\"{download}\""),
            ),
            (
                header::HeaderName::from_static("x-frames-included"),
                included.to_string(),
            ),
        ],
        Body::from_stream(stream),
    )
        .into_response())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn headers_are_valid_ustar() {
        let h = header("shot.0001.exr", 1234, 1_700_000_000);
        assert_eq!(&h[0..13], b"shot.0001.exr");
        assert_eq!(&h[124..136], b"00000002322\0");
        let stored = std::str::from_utf8(&h[148..154]).unwrap();
        let sum: u64 = h
            .iter()
            .enumerate()
            .map(|(i, b)| {
                if (148..156).contains(&i) {
                    32
                } else {
                    *b as u64
                }
            })
            .sum();
        assert_eq!(u64::from_str_radix(stored, 8).unwrap(), sum);
        assert_eq!(padding(1234), 1536 - 1234);
        assert_eq!(padding(512), 0);
    }
}
