//! The one error type of the HTTP API. Every failure, from any route or from
//! the router itself, answers
//! `{"error":{"code","message","file","line","column"}}` (the last three are
//! set for scene errors, null otherwise).
use crate::farm::{FarmError, SubmitError};
use crate::scene::SceneError;
use axum::http::{header, StatusCode};
use axum::response::{IntoResponse, Response};
use serde::Serialize;

#[derive(Debug, thiserror::Error)]
pub enum AppError {
    /// 400: the scene does not parse or build.
    #[error("{0}")]
    BadScene(SceneError),
    /// 400: malformed request.
    #[error("{0}")]
    BadRequest(String),
    /// 401: missing or wrong bearer token.
    #[error("missing or invalid bearer token")]
    Unauthorized,
    /// 403: a browser request from another site's page.
    #[error("{0}")]
    Forbidden(String),
    /// 404: no such job.
    #[error("{0}")]
    NotFound(String),
    /// 404: no such route.
    #[error("no route for {0}")]
    NoRoute(String),
    /// 405
    #[error("method not allowed")]
    MethodNotAllowed,
    /// 409: the job is not in a state that allows this.
    #[error("{0}")]
    Conflict(String),
    /// 413: upload larger than `--max-upload-mb`.
    #[error("{0}")]
    PayloadTooLarge(String),
    /// 415
    #[error("{0}")]
    UnsupportedMediaType(String),
    /// 416: a `Range` outside the file.
    #[error("range not satisfiable: the file has {0} bytes")]
    RangeNotSatisfiable(u64),
    /// 408: the request body stopped arriving.
    #[error("{0}")]
    RequestTimeout(String),
    /// 422: the scene is valid but over this server's limits.
    #[error("{0}")]
    OverLimits(String),
    /// 422: the scene is over the scene budget; names the block's position.
    #[error("{0}")]
    OverBudget(SceneError),
    /// 422: a well-formed value out of range.
    #[error("{0}")]
    Invalid(String),
    /// 429: over a rate limit or a quota that frees up with time; the
    /// answer carries `Retry-After`.
    #[error("{message}")]
    TooManyRequests {
        message: String,
        retry_after_secs: u64,
    },
    /// 503: shutting down or database unreachable.
    #[error("{0}")]
    Unavailable(String),
    /// 500: `message` says what failed; `source`, when there is one, is
    /// the error that caused it (logged with its chain, never sent).
    #[error("{message}")]
    Internal {
        message: String,
        #[source]
        source: Option<Box<dyn std::error::Error + Send + Sync>>,
    },
}

impl AppError {
    /// A 500 for `what` failing with `source` (kept for the log).
    pub fn internal(
        what: impl std::fmt::Display,
        source: impl std::error::Error + Send + Sync + 'static,
    ) -> AppError {
        AppError::Internal {
            message: format!("{what}: {source}"),
            source: Some(Box::new(source)),
        }
    }

    /// A 500 that is its own cause (a broken invariant).
    pub fn internal_message(message: impl Into<String>) -> AppError {
        AppError::Internal {
            message: message.into(),
            source: None,
        }
    }

    /// A 500 carrying `source` as it is.
    pub fn internal_from(source: impl std::error::Error + Send + Sync + 'static) -> AppError {
        AppError::Internal {
            message: source.to_string(),
            source: Some(Box::new(source)),
        }
    }

    /// This error and its causes, outermost first, joined by ": caused by: ".
    fn chain(&self) -> String {
        let mut text = self.to_string();
        let mut next = std::error::Error::source(self);
        while let Some(cause) = next {
            text.push_str(": caused by: ");
            text.push_str(&cause.to_string());
            next = cause.source();
        }
        text
    }

    pub fn status(&self) -> StatusCode {
        match self {
            AppError::BadScene(_) | AppError::BadRequest(_) => StatusCode::BAD_REQUEST,
            AppError::Unauthorized => StatusCode::UNAUTHORIZED,
            AppError::Forbidden(_) => StatusCode::FORBIDDEN,
            AppError::RangeNotSatisfiable(_) => StatusCode::RANGE_NOT_SATISFIABLE,
            AppError::RequestTimeout(_) => StatusCode::REQUEST_TIMEOUT,
            AppError::NotFound(_) | AppError::NoRoute(_) => StatusCode::NOT_FOUND,
            AppError::MethodNotAllowed => StatusCode::METHOD_NOT_ALLOWED,
            AppError::Conflict(_) => StatusCode::CONFLICT,
            AppError::PayloadTooLarge(_) => StatusCode::PAYLOAD_TOO_LARGE,
            AppError::UnsupportedMediaType(_) => StatusCode::UNSUPPORTED_MEDIA_TYPE,
            AppError::OverLimits(_) | AppError::OverBudget(_) | AppError::Invalid(_) => {
                StatusCode::UNPROCESSABLE_ENTITY
            }
            AppError::TooManyRequests { .. } => StatusCode::TOO_MANY_REQUESTS,
            AppError::Unavailable(_) => StatusCode::SERVICE_UNAVAILABLE,
            AppError::Internal { .. } => StatusCode::INTERNAL_SERVER_ERROR,
        }
    }

    /// Stable machine-readable code.
    pub fn code(&self) -> &'static str {
        match self {
            AppError::BadScene(_) => "bad_scene",
            AppError::BadRequest(_) => "bad_request",
            AppError::Unauthorized => "unauthorized",
            AppError::Forbidden(_) => "forbidden",
            AppError::RangeNotSatisfiable(_) => "range_not_satisfiable",
            AppError::RequestTimeout(_) => "request_timeout",
            AppError::NotFound(_) => "not_found",
            AppError::NoRoute(_) => "no_route",
            AppError::MethodNotAllowed => "method_not_allowed",
            AppError::Conflict(_) => "conflict",
            AppError::PayloadTooLarge(_) => "payload_too_large",
            AppError::UnsupportedMediaType(_) => "unsupported_media_type",
            AppError::OverLimits(_) | AppError::OverBudget(_) => "over_limits",
            AppError::Invalid(_) => "invalid",
            AppError::TooManyRequests { .. } => "too_many_requests",
            AppError::Unavailable(_) => "unavailable",
            AppError::Internal { .. } => "internal",
        }
    }

    pub fn job_not_found(id: &str) -> AppError {
        AppError::NotFound(format!("no job {id:?}"))
    }
}

/// `Retry-After` of a submit over `max_active_jobs`: about how often a
/// client may ask again without load (no estimate of when a job finishes).
pub(crate) const ACTIVE_QUOTA_RETRY_SECS: u64 = 30;

#[derive(Serialize)]
struct ErrorBody<'a> {
    error: ErrorFields<'a>,
}

#[derive(Serialize)]
struct ErrorFields<'a> {
    code: &'a str,
    message: String,
    file: Option<&'a str>,
    line: Option<u32>,
    column: Option<u32>,
}

impl IntoResponse for AppError {
    fn into_response(self) -> Response {
        let status = self.status();
        if status.is_server_error() {
            tracing::error!(code = self.code(), error = %self.chain(), "request failed");
        }
        let (file, line, column, message) = match &self {
            // Line 0 is "no position" (an empty scene, a missing asset):
            // null, never `0:0`.
            AppError::BadScene(e) | AppError::OverBudget(e) => (
                Some(scrub_job_paths(&e.file)),
                (e.line > 0).then_some(e.line),
                (e.line > 0).then_some(e.column),
                scrub_job_paths(&e.message),
            ),
            AppError::Internal { .. } | AppError::Unavailable(_) => {
                (None, None, None, scrub_all_paths(&self.to_string()))
            }
            other => (None, None, None, scrub_job_paths(&other.to_string())),
        };
        let file = file.as_deref();
        let body = ErrorBody {
            error: ErrorFields {
                code: self.code(),
                message,
                file,
                line,
                column,
            },
        };
        let mut response = (status, axum::Json(body)).into_response();
        match self {
            AppError::Unauthorized => {
                response
                    .headers_mut()
                    .insert(header::WWW_AUTHENTICATE, "Bearer".parse().unwrap());
            }
            AppError::TooManyRequests {
                retry_after_secs, ..
            } => {
                response
                    .headers_mut()
                    .insert(header::RETRY_AFTER, retry_after_secs.max(1).into());
            }
            AppError::RangeNotSatisfiable(len) => {
                if let Ok(v) = format!("bytes */{len}").parse() {
                    response.headers_mut().insert(header::CONTENT_RANGE, v);
                }
            }
            _ => {}
        }
        response
    }
}

impl From<FarmError> for AppError {
    fn from(e: FarmError) -> Self {
        AppError::internal_from(e)
    }
}

impl From<crate::store::StoreError> for AppError {
    fn from(e: crate::store::StoreError) -> Self {
        AppError::internal_from(e)
    }
}

impl From<SubmitError> for AppError {
    fn from(e: SubmitError) -> Self {
        match e {
            SubmitError::BadScene(e) => AppError::BadScene(e),
            SubmitError::BadRequest(m) => AppError::BadRequest(m),
            SubmitError::OverLimits(m) => AppError::OverLimits(m),
            SubmitError::OverBudget(b) => AppError::OverBudget(SceneError {
                file: b.file,
                line: b.line,
                column: b.column,
                message: b.message,
            }),
            SubmitError::BadFrame { frame, source } => AppError::BadScene(SceneError {
                message: format!("frame {frame}: {}", source.message),
                ..source
            }),
            SubmitError::FrameOverBudget { frame, source } => AppError::OverBudget(SceneError {
                file: source.file,
                line: source.line,
                column: source.column,
                message: format!("frame {frame}: {}", source.message),
            }),
            SubmitError::BadPattern(_) | SubmitError::BadFrameSpec(_) => {
                AppError::BadRequest(e.to_string())
            }
            SubmitError::TooManyFrames(_) => AppError::OverLimits(e.to_string()),
            SubmitError::UnknownBlob(_) => AppError::Conflict(e.to_string()),
            // Waiting helps: a job finishing frees the slot.
            SubmitError::ActiveJobsQuota { .. } => AppError::TooManyRequests {
                message: e.to_string(),
                retry_after_secs: ACTIVE_QUOTA_RETRY_SECS,
            },
            SubmitError::PixelsQuota { .. } => AppError::OverLimits(e.to_string()),
            SubmitError::Busy(m) => AppError::Unavailable(m),
            // Nobody reads this answer; a 400 keeps it out of the 5xx counts.
            SubmitError::Abandoned => AppError::BadRequest(e.to_string()),
            SubmitError::ShuttingDown => AppError::Unavailable(e.to_string()),
            SubmitError::Internal(m) => AppError::internal_message(m),
        }
    }
}

/// Characters that end a path inside a message.
fn ends_path(c: char) -> bool {
    c.is_whitespace()
        || matches!(
            c,
            '"' | '\'' | '`' | '(' | ')' | ',' | ';' | '=' | '<' | '>'
        )
}

/// Rewrites every path into a job folder (`…/jobs/<uuid>/scene/tex/t.png`)
/// to what the client knows: the path inside its upload (`tex/t.png`), or
/// the file's name inside the job folder (`image.exr`).
pub(crate) fn scrub_job_paths(message: &str) -> String {
    let mut out = String::with_capacity(message.len());
    let mut rest = message;
    while let Some(at) = rest.find("/jobs/") {
        let after = &rest[at + "/jobs/".len()..];
        let is_uuid = after.len() >= 36
            && after.as_bytes()[..36]
                .iter()
                .all(|b| b.is_ascii_hexdigit() || *b == b'-');
        if !is_uuid {
            out.push_str(&rest[..at + 1]);
            rest = &rest[at + 1..];
            continue;
        }
        // Back to where the path starts.
        let start = rest[..at]
            .char_indices()
            .rev()
            .find(|&(_, c)| ends_path(c))
            .map_or(0, |(i, c)| i + c.len_utf8());
        out.push_str(&rest[..start]);
        let tail = &after[36..];
        rest = match tail.strip_prefix('/') {
            Some(inner) => inner.strip_prefix("scene/").unwrap_or(inner),
            None => {
                out.push_str("the job's folder");
                tail
            }
        };
    }
    out.push_str(rest);
    out
}

/// [`scrub_job_paths`], then any other absolute path (the data folder, the
/// database file) replaced by a placeholder: server errors name no paths.
pub(crate) fn scrub_all_paths(message: &str) -> String {
    let message = scrub_job_paths(message);
    let mut out = String::with_capacity(message.len());
    let mut chars = message.char_indices().peekable();
    let mut prev_ends = true;
    while let Some((i, c)) = chars.next() {
        if c == '/' && prev_ends {
            let end = message[i..]
                .char_indices()
                .find(|&(_, c)| ends_path(c) || c == ':')
                .map_or(message.len(), |(j, _)| i + j);
            let token = &message[i..end];
            if token.len() > 1 && token[1..].contains('/') {
                out.push_str("<server path>");
                while chars.peek().is_some_and(|&(j, _)| j < end) {
                    chars.next();
                }
                prev_ends = false;
                continue;
            }
        }
        out.push(c);
        prev_ends = ends_path(c);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn job_paths_become_scene_relative() {
        let id = "01a28514-8c91-770d-9330-b81537a05356";
        assert_eq!(
            scrub_job_paths(&format!(
                "cannot load /srv/d/jobs/{id}/scene/tex/t.png: bad"
            )),
            "cannot load tex/t.png: bad"
        );
        assert_eq!(
            scrub_job_paths(&format!("opening \"/d/jobs/{id}/image.exr\": gone")),
            "opening \"image.exr\": gone"
        );
        assert_eq!(
            scrub_job_paths("/v1/jobs/abc not found"),
            "/v1/jobs/abc not found"
        );
        assert_eq!(
            scrub_all_paths("database /var/lib/sunfarm/sunfarm.db: locked"),
            "database <server path>: locked"
        );
        assert_eq!(scrub_all_paths("a/b and / alone"), "a/b and / alone");
    }
}
