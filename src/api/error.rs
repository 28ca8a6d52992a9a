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
    /// 422: the scene is valid but over this server's limits.
    #[error("{0}")]
    OverLimits(String),
    /// 422: the scene is over the scene budget; names the block's position.
    #[error("{0}")]
    OverBudget(SceneError),
    /// 422: a well-formed value out of range.
    #[error("{0}")]
    Invalid(String),
    /// 503: shutting down or database unreachable.
    #[error("{0}")]
    Unavailable(String),
    /// 500
    #[error("{0}")]
    Internal(String),
}

impl AppError {
    pub fn status(&self) -> StatusCode {
        match self {
            AppError::BadScene(_) | AppError::BadRequest(_) => StatusCode::BAD_REQUEST,
            AppError::Unauthorized => StatusCode::UNAUTHORIZED,
            AppError::NotFound(_) | AppError::NoRoute(_) => StatusCode::NOT_FOUND,
            AppError::MethodNotAllowed => StatusCode::METHOD_NOT_ALLOWED,
            AppError::Conflict(_) => StatusCode::CONFLICT,
            AppError::PayloadTooLarge(_) => StatusCode::PAYLOAD_TOO_LARGE,
            AppError::UnsupportedMediaType(_) => StatusCode::UNSUPPORTED_MEDIA_TYPE,
            AppError::OverLimits(_) | AppError::OverBudget(_) | AppError::Invalid(_) => {
                StatusCode::UNPROCESSABLE_ENTITY
            }
            AppError::Unavailable(_) => StatusCode::SERVICE_UNAVAILABLE,
            AppError::Internal(_) => StatusCode::INTERNAL_SERVER_ERROR,
        }
    }

    /// Stable machine-readable code.
    pub fn code(&self) -> &'static str {
        match self {
            AppError::BadScene(_) => "bad_scene",
            AppError::BadRequest(_) => "bad_request",
            AppError::Unauthorized => "unauthorized",
            AppError::NotFound(_) => "not_found",
            AppError::NoRoute(_) => "no_route",
            AppError::MethodNotAllowed => "method_not_allowed",
            AppError::Conflict(_) => "conflict",
            AppError::PayloadTooLarge(_) => "payload_too_large",
            AppError::UnsupportedMediaType(_) => "unsupported_media_type",
            AppError::OverLimits(_) | AppError::OverBudget(_) => "over_limits",
            AppError::Invalid(_) => "invalid",
            AppError::Unavailable(_) => "unavailable",
            AppError::Internal(_) => "internal",
        }
    }

    pub fn job_not_found(id: &str) -> AppError {
        AppError::NotFound(format!("no job {id:?}"))
    }
}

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
            tracing::error!(code = self.code(), error = %self, "request failed");
        }
        let (file, line, column, message) = match &self {
            AppError::BadScene(e) | AppError::OverBudget(e) => (
                Some(e.file.as_str()),
                Some(e.line),
                Some(e.column),
                e.message.clone(),
            ),
            other => (None, None, None, other.to_string()),
        };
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
        if matches!(self, AppError::Unauthorized) {
            response
                .headers_mut()
                .insert(header::WWW_AUTHENTICATE, "Bearer".parse().unwrap());
        }
        response
    }
}

impl From<FarmError> for AppError {
    fn from(e: FarmError) -> Self {
        AppError::Internal(e.to_string())
    }
}

impl From<crate::store::StoreError> for AppError {
    fn from(e: crate::store::StoreError) -> Self {
        AppError::Internal(e.to_string())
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
            SubmitError::Busy(m) => AppError::Unavailable(m),
            SubmitError::ShuttingDown => AppError::Unavailable(e.to_string()),
            SubmitError::Internal(m) => AppError::Internal(m),
        }
    }
}
