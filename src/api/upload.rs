//! Limits of one upload, checked while the multipart body streams in, so
//! that a small request cannot turn into many files, folders or a huge job
//! name: part count, asset path depth, distinct folders, text field sizes.
use super::{ApiConfig, AppError};
use axum::extract::multipart::{Field, MultipartError};
use axum::http::StatusCode;
use std::collections::HashSet;
use std::time::Duration;

/// Most components of an asset path (`a/b/c.png` has three).
pub(super) const MAX_PATH_DEPTH: usize = 16;
/// Longest job name, in characters.
pub(super) const MAX_NAME_CHARS: usize = 256;
/// Longest `priority` field, in bytes (an integer 0..=100 with spaces).
const MAX_PRIORITY_BYTES: usize = 32;

#[derive(Clone, Copy, Debug)]
pub(super) struct UploadLimits {
    pub max_upload_bytes: u64,
    pub max_parts: usize,
    pub max_folders: usize,
    pub body_idle_timeout: Duration,
}

impl UploadLimits {
    pub fn from_config(config: &ApiConfig) -> UploadLimits {
        UploadLimits {
            max_upload_bytes: config.max_upload_bytes,
            max_parts: config.max_upload_parts,
            max_folders: config.max_upload_folders,
            body_idle_timeout: config.body_idle_timeout,
        }
    }
}

/// Counts what one upload has asked for so far.
pub(super) struct UploadTracker {
    limits: UploadLimits,
    parts: usize,
    folders: HashSet<String>,
}

impl UploadTracker {
    pub fn new(limits: UploadLimits) -> UploadTracker {
        UploadTracker {
            limits,
            parts: 0,
            folders: HashSet::new(),
        }
    }

    /// One more multipart part (of any kind).
    pub fn part(&mut self) -> Result<(), AppError> {
        self.parts += 1;
        if self.parts > self.limits.max_parts {
            return Err(AppError::PayloadTooLarge(format!(
                "more than {} parts in one upload (--max-upload-parts)",
                self.limits.max_parts
            )));
        }
        Ok(())
    }

    /// A file at `rel` (sanitized): checks its depth and the folders it adds.
    pub fn file(&mut self, rel: &str) -> Result<(), AppError> {
        let depth = rel.split('/').count();
        if depth > MAX_PATH_DEPTH {
            return Err(AppError::BadRequest(format!(
                "asset path {rel:?} has {depth} components; at most {MAX_PATH_DEPTH} are allowed"
            )));
        }
        let mut end = 0;
        while let Some(slash) = rel[end..].find('/') {
            end += slash;
            if !self.folders.contains(&rel[..end]) {
                if self.folders.len() >= self.limits.max_folders {
                    return Err(AppError::PayloadTooLarge(format!(
                        "asset paths of this upload make more than {} folders (--max-upload-folders)",
                        self.limits.max_folders
                    )));
                }
                self.folders.insert(rel[..end].to_string());
            }
            end += 1;
        }
        Ok(())
    }
}

/// Reads a text part of at most `max_bytes`; a longer one is refused without
/// being buffered.
async fn read_text(
    field: &mut Field<'_>,
    what: &str,
    max_bytes: usize,
    limits: &UploadLimits,
) -> Result<String, AppError> {
    let mut bytes = Vec::new();
    while let Some(chunk) = field
        .chunk()
        .await
        .map_err(|e| multipart_error(e, limits))?
    {
        if bytes.len() + chunk.len() > max_bytes {
            return Err(AppError::Invalid(format!(
                "the {what:?} part is longer than {max_bytes} bytes"
            )));
        }
        bytes.extend_from_slice(&chunk);
    }
    String::from_utf8(bytes)
        .map_err(|_| AppError::BadRequest(format!("the {what:?} part is not UTF-8 text")))
}

/// The `name` part, checked by [`check_name`].
pub(super) async fn read_name(
    field: &mut Field<'_>,
    limits: &UploadLimits,
) -> Result<String, AppError> {
    // Four bytes is the longest UTF-8 encoding of one character.
    let text = read_text(field, "name", MAX_NAME_CHARS * 4, limits).await?;
    check_name(text)
}

pub(super) async fn read_priority(
    field: &mut Field<'_>,
    limits: &UploadLimits,
) -> Result<String, AppError> {
    read_text(field, "priority", MAX_PRIORITY_BYTES, limits).await
}

/// The `scene_pattern` part of a sequence (`shot.####.sc`).
pub(super) async fn read_scene_pattern(
    field: &mut Field<'_>,
    limits: &UploadLimits,
) -> Result<String, AppError> {
    read_text(field, "scene_pattern", 1024, limits).await
}

/// The body of an `asset_ref`/`scene_ref` part: a blob's SHA-256 in hex
/// (with room for surrounding white space).
pub(super) async fn read_blob_ref(
    field: &mut Field<'_>,
    limits: &UploadLimits,
) -> Result<String, AppError> {
    read_text(field, "asset_ref", 128, limits).await
}

/// The `frames` part of a sequence (`1-240x2`).
pub(super) async fn read_frames(
    field: &mut Field<'_>,
    limits: &UploadLimits,
) -> Result<String, AppError> {
    read_text(field, "frames", crate::sequence::MAX_SPEC_BYTES, limits).await
}

/// The `requires` part: the tags a worker needs to render the job.
pub(super) async fn read_requires(
    field: &mut Field<'_>,
    limits: &UploadLimits,
) -> Result<crate::farm::tags::Tags, AppError> {
    use crate::farm::tags::{MAX_TAGS, MAX_TAG_LEN};
    let text = read_text(field, "requires", MAX_TAGS * (MAX_TAG_LEN + 2), limits).await?;
    check_requires(&text)
}

/// The `notify_url` part (checked by [`super::webhooks::WebhookPolicy`]).
pub(super) async fn read_notify_url(
    field: &mut Field<'_>,
    limits: &UploadLimits,
) -> Result<String, AppError> {
    read_text(field, "notify_url", super::webhooks::MAX_URL_BYTES, limits).await
}

/// Required tags (`a,b`): at most 16 of at most 32 bytes each (422), of
/// letters, digits, `-`, `_` and `.` (400).
pub(super) fn check_requires(raw: &str) -> Result<crate::farm::tags::Tags, AppError> {
    use crate::farm::tags::{TagError, Tags};
    Tags::parse(raw).map_err(|e| match e {
        TagError::BadChar(_) => AppError::BadRequest(format!("requires: {e}")),
        TagError::TooMany(_) | TagError::TooLong(_) => AppError::Invalid(format!("requires: {e}")),
    })
}

/// A job name: at most [`MAX_NAME_CHARS`] characters, no control characters
/// (it is shown in listings, logs and the dashboard).
pub(super) fn check_name(name: String) -> Result<String, AppError> {
    let chars = name.chars().count();
    if chars > MAX_NAME_CHARS {
        return Err(AppError::Invalid(format!(
            "name has {chars} characters; at most {MAX_NAME_CHARS} are allowed"
        )));
    }
    if name.chars().any(char::is_control) {
        return Err(AppError::Invalid("name contains control characters".into()));
    }
    Ok(name)
}

/// A failed read of the request body: 408 when it stopped arriving, 413
/// over the size limit, 400 otherwise.
pub(super) fn multipart_error(e: MultipartError, limits: &UploadLimits) -> AppError {
    if e.status() == StatusCode::PAYLOAD_TOO_LARGE {
        too_large(limits.max_upload_bytes)
    } else if is_idle_timeout(&e) {
        idle_timeout(limits)
    } else {
        AppError::BadRequest(format!("multipart: {}", e.body_text()))
    }
}

pub(super) fn body_error(e: axum::Error, limits: &UploadLimits) -> AppError {
    if is_idle_timeout(&e) {
        idle_timeout(limits)
    } else {
        AppError::BadRequest(format!("reading body: {e}"))
    }
}

pub(super) fn too_large(limit: u64) -> AppError {
    AppError::PayloadTooLarge(format!("upload exceeds the limit of {} MiB", limit >> 20))
}

fn idle_timeout(limits: &UploadLimits) -> AppError {
    AppError::RequestTimeout(format!(
        "the request body sent nothing for {} s (--body-idle-timeout-seconds)",
        limits.body_idle_timeout.as_secs_f64()
    ))
}

fn is_idle_timeout(e: &(dyn std::error::Error + 'static)) -> bool {
    let mut next = Some(e);
    while let Some(e) = next {
        if e.is::<tower_http::timeout::TimeoutError>() {
            return true;
        }
        next = e.source();
    }
    false
}

#[cfg(test)]
mod tests {
    use super::*;

    fn limits() -> UploadLimits {
        UploadLimits {
            max_upload_bytes: 1 << 20,
            max_parts: 3,
            max_folders: 2,
            body_idle_timeout: Duration::from_secs(1),
        }
    }

    #[test]
    fn parts_folders_and_depth_are_capped() {
        let mut t = UploadTracker::new(limits());
        for _ in 0..3 {
            t.part().unwrap();
        }
        assert!(t.part().is_err());
        let mut t = UploadTracker::new(limits());
        t.file("a/b/c.png").unwrap();
        t.file("a/b/d.png").unwrap();
        t.file("top.png").unwrap();
        assert!(t.file("x/y.png").is_err(), "a third folder");
        let deep = vec!["d"; MAX_PATH_DEPTH + 1].join("/");
        assert!(UploadTracker::new(limits()).file(&deep).is_err());
    }

    #[test]
    fn names_are_short_plain_text() {
        assert!(check_name("é".repeat(MAX_NAME_CHARS)).is_ok());
        assert!(check_name("x".repeat(MAX_NAME_CHARS + 1)).is_err());
        assert!(check_name("a\nb".into()).is_err());
    }
}
