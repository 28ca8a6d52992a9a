//! `GET /v1/jobs/{id}/preview.png`: the finished buckets so far, the rest
//! transparent, in any state of the job.
//!
//! The image is made straight from the stored tiles, never from a full-size
//! film: by default downscaled (box filter, whole factor) to at most
//! [`PREVIEW_MAX_SIDE`] pixels on the long side, accumulated in a buffer of
//! that size; with `?full=true` at full size, encoded band by band (one row
//! of buckets in memory). A job with nothing rendered costs one small
//! transparent image. Each job's latest downscaled preview is cached under
//! its `buckets_done`, so it is made at most once per newly finished bucket,
//! and concurrent requests wait for the same computation; at most
//! [`CONCURRENT_RENDERS`] previews are made at once. HEAD does none of this.
use super::{AppError, AppState};
use crate::farm::{tiles, Farm, JobPaths, ResultImage, Storage};
use crate::render::Tile;
use crate::store::{BucketRecord, JobRecord, JobStatus};
use axum::body::{Body, Bytes};
use axum::extract::rejection::QueryRejection;
use axum::extract::{Path, Query, State};
use axum::http::{header, HeaderMap, Method};
use axum::response::{IntoResponse, Response};
use serde::Deserialize;
use std::collections::HashMap;
use std::io::Write;
use std::sync::{Arc, Mutex};
use tokio::sync::{OnceCell, Semaphore};

/// Longest side of a default (downscaled) preview.
pub(super) const PREVIEW_MAX_SIDE: u32 = 1024;
/// Jobs whose latest preview is kept.
const CACHED_JOBS: usize = 64;
/// Previews made at the same time (each up to 16 MiB of sums, or one band).
const CONCURRENT_RENDERS: usize = 2;

#[derive(Debug, thiserror::Error)]
enum PreviewError {
    #[error("encoding the preview: {0}")]
    Encode(#[from] png::EncodingError),
    #[error("encoding the preview: {0}")]
    Io(#[from] std::io::Error),
}

pub(super) struct PreviewCache {
    /// Job id → its latest preview (downscaled ones only: full-size
    /// previews are shared while in flight, then dropped).
    entries: Mutex<HashMap<(String, bool), Arc<Entry>>>,
    renders: Semaphore,
}

struct Entry {
    /// `buckets_done` of the job when the preview was asked for.
    version: i64,
    png: OnceCell<Bytes>,
}

impl Default for PreviewCache {
    fn default() -> Self {
        PreviewCache {
            entries: Mutex::new(HashMap::new()),
            renders: Semaphore::new(CONCURRENT_RENDERS),
        }
    }
}

impl PreviewCache {
    fn entry(&self, job: &JobRecord, full: bool) -> Arc<Entry> {
        let key = (job.id.clone(), full);
        let mut entries = self.entries.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(e) = entries.get(&key) {
            if e.version == job.buckets_done {
                return e.clone();
            }
        }
        if entries.len() >= CACHED_JOBS && !entries.contains_key(&key) {
            // Forget the preview of some other job (any: they are cheap to remake).
            if let Some(victim) = entries.keys().next().cloned() {
                entries.remove(&victim);
            }
        }
        let entry = Arc::new(Entry {
            version: job.buckets_done,
            png: OnceCell::new(),
        });
        entries.insert(key, entry.clone());
        entry
    }

    async fn get(&self, farm: &Farm, job: &JobRecord, full: bool) -> Result<Bytes, AppError> {
        let entry = self.entry(job, full);
        let png = entry
            .png
            .get_or_try_init(|| async {
                let _permit = self
                    .renders
                    .acquire()
                    .await
                    .map_err(AppError::internal_from)?;
                make(farm, job, full).await
            })
            .await?
            .clone();
        if full {
            let mut entries = self.entries.lock().unwrap_or_else(|e| e.into_inner());
            let key = (job.id.clone(), true);
            if entries.get(&key).is_some_and(|e| Arc::ptr_eq(e, &entry)) {
                entries.remove(&key);
            }
        }
        Ok(png)
    }
}

#[derive(Debug, Deserialize)]
pub struct PreviewQuery {
    /// Full size instead of at most 1024 pixels on the long side.
    #[serde(default)]
    full: bool,
}

/// The whole factor that brings the long side to at most [`PREVIEW_MAX_SIDE`].
pub(super) fn scale_for(width: u32, height: u32) -> u32 {
    width.max(height).div_ceil(PREVIEW_MAX_SIDE).max(1)
}

/// `GET|HEAD /v1/jobs/{id}/preview.png[?full=true]`.
pub async fn preview(
    State(state): State<AppState>,
    Path(id): Path<String>,
    query: Result<Query<PreviewQuery>, QueryRejection>,
    method: Method,
    headers: HeaderMap,
) -> Result<Response, AppError> {
    let Query(query) = query.map_err(|e| AppError::BadRequest(e.body_text()))?;
    let job = state
        .farm
        .store()
        .job(&id)
        .await?
        .ok_or_else(|| AppError::job_not_found(&id))?;
    if job.frames.is_some() {
        return Err(AppError::Conflict(format!(
            "job {id} is a sequence: see each frame's preview at /v1/jobs/{id}/frames/{{n}}/preview.png"
        )));
    }
    let (w, h) = job_size(&job)?;
    let scale = if query.full { 1 } else { scale_for(w, h) };
    if job.status == JobStatus::Completed && scale == 1 {
        // The stored PNG is exactly this preview.
        let name = format!("{}-preview.png", job.id);
        return super::images::send_stored(
            &state,
            &job,
            None,
            ResultImage::Png,
            &method,
            &headers,
            name,
        )
        .await;
    }
    let size = format!("{}x{}", w.div_ceil(scale), h.div_ceil(scale));
    let head = [
        (header::CONTENT_TYPE, "image/png".to_string()),
        (header::CACHE_CONTROL, "no-store".to_string()),
        (header::HeaderName::from_static("x-preview-size"), size),
    ];
    if method == Method::HEAD {
        // An empty stream of unknown length: no Content-Length: 0 is implied.
        let nothing = futures_util::stream::empty::<Result<Bytes, std::io::Error>>();
        return Ok((head, Body::from_stream(nothing)).into_response());
    }
    let png = state.previews.get(&state.farm, &job, query.full).await?;
    Ok((head, png).into_response())
}

fn job_size(job: &JobRecord) -> Result<(u32, u32), AppError> {
    match (u32::try_from(job.width), u32::try_from(job.height)) {
        (Ok(w), Ok(h)) if w > 0 && h > 0 => Ok((w, h)),
        _ => Err(AppError::internal_message(format!(
            "job has an invalid size {}x{}",
            job.width, job.height
        ))),
    }
}

/// Where the finished tiles are read from.
enum TileSource {
    Files(JobPaths),
    Stored(HashMap<i64, Vec<u8>>),
}

impl TileSource {
    /// A finished bucket's tile; `None` (and a log line) if it cannot be
    /// read, so one damaged tile leaves a hole instead of failing previews.
    fn tile(&self, idx: i64) -> Option<Tile> {
        let read = match self {
            TileSource::Files(paths) => tiles::read(&paths.tile(idx)).map_err(|e| e.to_string()),
            TileSource::Stored(map) => match map.get(&idx) {
                Some(bytes) => tiles::decode(bytes).map_err(str::to_string),
                None => return None,
            },
        };
        match read {
            Ok(t) if t.pixels.len() == t.rect.width as usize * t.rect.height as usize => Some(t),
            Ok(_) => None,
            Err(e) => {
                tracing::warn!(bucket = idx, error = %e, "preview: skipping an unreadable tile");
                None
            }
        }
    }
}

async fn make(farm: &Farm, job: &JobRecord, full: bool) -> Result<Bytes, AppError> {
    let (w, h) = job_size(job)?;
    let done: Vec<BucketRecord> = if job.buckets_done > 0 {
        let mut b = farm.store().buckets_of(&job.id).await?;
        b.retain(BucketRecord::is_done);
        b
    } else {
        Vec::new()
    };
    let source = match farm.storage() {
        Storage::Files => TileSource::Files(farm.job_paths(&job.id)),
        Storage::Database if done.is_empty() => TileSource::Stored(HashMap::new()),
        Storage::Database => {
            TileSource::Stored(farm.store().tiles_of(&job.id).await?.into_iter().collect())
        }
    };
    let scale = if full { 1 } else { scale_for(w, h) };
    let png = tokio::task::spawn_blocking(move || encode(&source, w, h, scale, &done))
        .await
        .map_err(|e| AppError::internal("making the preview", e))?
        .map_err(AppError::internal_from)?;
    Ok(Bytes::from(png))
}

/// PNG of the finished tiles, `scale`× smaller on each side.
fn encode(
    source: &TileSource,
    w: u32,
    h: u32,
    scale: u32,
    done: &[BucketRecord],
) -> Result<Vec<u8>, PreviewError> {
    let (pw, ph) = (w.div_ceil(scale), h.div_ceil(scale));
    let mut out = Vec::new();
    {
        let mut encoder = png::Encoder::new(&mut out, pw, ph);
        encoder.set_color(png::ColorType::Rgba);
        encoder.set_depth(png::BitDepth::Eight);
        encoder.set_compression(png::Compression::Fast);
        let mut writer = encoder.write_header()?;
        let mut stream = writer.stream_writer()?;
        if scale == 1 {
            full_size_rows(source, w, h, done, &mut stream)?;
        } else {
            downscaled_rows(source, w, h, scale, done, &mut stream)?;
        }
        stream.finish()?;
        writer.finish()?;
    }
    Ok(out)
}

/// Full size, one band of rows (as tall as the tallest bucket) at a time.
fn full_size_rows(
    source: &TileSource,
    w: u32,
    h: u32,
    done: &[BucketRecord],
    out: &mut impl Write,
) -> std::io::Result<()> {
    let band_h = done
        .iter()
        .map(|b| u32::try_from(b.h).unwrap_or(1))
        .max()
        .unwrap_or(64)
        .clamp(1, 1024);
    let row_bytes = w as usize * 4;
    let mut band = vec![0u8; row_bytes * band_h.min(h) as usize];
    let mut y0 = 0u32;
    while y0 < h {
        let rows = band_h.min(h - y0);
        let band = &mut band[..row_bytes * rows as usize];
        band.fill(0);
        let (top, bottom) = (i64::from(y0), i64::from(y0 + rows));
        for b in done.iter().filter(|b| b.y < bottom && b.y + b.h > top) {
            let Some(tile) = source.tile(b.idx) else {
                continue;
            };
            let r = tile.rect;
            for ty in 0..r.height {
                let y = r.y0.saturating_add(ty);
                if y < y0 || y >= y0 + rows {
                    continue;
                }
                let row = &mut band[(y - y0) as usize * row_bytes..][..row_bytes];
                for tx in 0..r.width {
                    let x = r.x0.saturating_add(tx);
                    if x >= w {
                        break;
                    }
                    let p = tile.pixels[(ty * r.width + tx) as usize];
                    row[x as usize * 4..][..4].copy_from_slice(&crate::image_io::png_pixel(p));
                }
            }
        }
        out.write_all(band)?;
        y0 += rows;
    }
    Ok(())
}

/// Box-filtered by `scale`: premultiplied colours summed per output pixel,
/// divided by the block's area (unrendered pixels count as transparent).
fn downscaled_rows(
    source: &TileSource,
    w: u32,
    h: u32,
    scale: u32,
    done: &[BucketRecord],
    out: &mut impl Write,
) -> std::io::Result<()> {
    let (pw, ph) = (w.div_ceil(scale), h.div_ceil(scale));
    let mut sums = vec![[0f32; 4]; pw as usize * ph as usize];
    for b in done {
        let Some(tile) = source.tile(b.idx) else {
            continue;
        };
        let r = tile.rect;
        for ty in 0..r.height {
            let y = r.y0.saturating_add(ty);
            if y >= h {
                break;
            }
            let row = (y / scale) as usize * pw as usize;
            for tx in 0..r.width {
                let x = r.x0.saturating_add(tx);
                if x >= w {
                    break;
                }
                let p = tile.pixels[(ty * r.width + tx) as usize];
                let s = &mut sums[row + (x / scale) as usize];
                for c in 0..4 {
                    s[c] += p[c];
                }
            }
        }
    }
    let mut line = vec![0u8; pw as usize * 4];
    for py in 0..ph {
        let bh = scale.min(h - py * scale);
        for px in 0..pw {
            let bw = scale.min(w - px * scale);
            let area = (bw * bh) as f32;
            let s = sums[(py * pw + px) as usize];
            let p = [s[0] / area, s[1] / area, s[2] / area, s[3] / area];
            line[px as usize * 4..][..4].copy_from_slice(&crate::image_io::png_pixel(p));
        }
        out.write_all(&line)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn previews_fit_the_long_side() {
        assert_eq!(scale_for(64, 48), 1);
        assert_eq!(scale_for(1024, 1024), 1);
        assert_eq!(scale_for(1025, 10), 2);
        assert_eq!(scale_for(8192, 8192), 8);
        let s = scale_for(3000, 7);
        assert!(3000u32.div_ceil(s) <= PREVIEW_MAX_SIDE);
    }

    #[test]
    fn nothing_rendered_is_transparent_and_small() {
        let source = TileSource::Stored(HashMap::new());
        let png = encode(&source, 8192, 8192, scale_for(8192, 8192), &[]).unwrap();
        let img = image::load_from_memory(&png).unwrap().to_rgba8();
        assert_eq!(img.dimensions(), (1024, 1024));
        assert!(img.pixels().all(|p| p.0 == [0, 0, 0, 0]));
    }
}
