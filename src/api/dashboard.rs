//! The browser dashboard: `GET /` (one HTML page) and `GET /dashboard/{file}`
//! (its script and style sheet). Plain files embedded in the binary, no build
//! step and nothing fetched from elsewhere; the page talks to the `/v1` API
//! with `fetch`, so the bearer token travels in the `Authorization` header
//! (also for the event stream and the images) and never in a URL.
//!
//! The page itself is public: it holds no data and asks for the token.
use super::{AppError, RouteTable};
use axum::extract::Path;
use axum::http::header;
use axum::response::{IntoResponse, Response};
use axum::routing::get;

const INDEX_HTML: &str = include_str!("dashboard/index.html");
const APP_JS: &str = include_str!("dashboard/app.js");
const FRAMES_JS: &str = include_str!("dashboard/frames.js");
const APP_CSS: &str = include_str!("dashboard/app.css");
const CONTROL_JS: &str = include_str!("dashboard/control.js");

/// Same-origin only: the page loads its own script, style sheet and API
/// responses (images as `blob:` URLs) and nothing else. That also keeps a
/// job name or error message from ever running as script.
const CONTENT_SECURITY_POLICY: &str = "default-src 'none'; script-src 'self'; \
     style-src 'self'; img-src 'self' blob: data:; connect-src 'self'; \
     form-action 'none'; base-uri 'none'; frame-ancestors 'none'";

/// Adds the dashboard's routes (no token needed: the files are public).
pub(super) fn routes(table: RouteTable) -> RouteTable {
    table
        .add("GET", "/", false, get(index))
        .add("GET", "/dashboard/{file}", false, get(asset))
}

fn embedded(content_type: &'static str, body: &'static str) -> Response {
    (
        [
            (header::CONTENT_TYPE, content_type),
            // Small files: always revalidate so an upgraded server is seen at once.
            (header::CACHE_CONTROL, "no-cache"),
            (header::X_CONTENT_TYPE_OPTIONS, "nosniff"),
            (header::CONTENT_SECURITY_POLICY, CONTENT_SECURITY_POLICY),
            (header::REFERRER_POLICY, "no-referrer"),
        ],
        body,
    )
        .into_response()
}

async fn index() -> Response {
    embedded("text/html; charset=utf-8", INDEX_HTML)
}

async fn asset(Path(file): Path<String>) -> Result<Response, AppError> {
    match file.as_str() {
        "app.js" => Ok(embedded("text/javascript; charset=utf-8", APP_JS)),
        "frames.js" => Ok(embedded("text/javascript; charset=utf-8", FRAMES_JS)),
        "app.css" => Ok(embedded("text/css; charset=utf-8", APP_CSS)),
        "control.js" => Ok(embedded("text/javascript; charset=utf-8", CONTROL_JS)),
        _ => Err(AppError::NotFound(format!("no dashboard file {file:?}"))),
    }
}
