//! Who may do what: the one middleware every protected route goes through.
//! It authenticates the bearer token against the users ([`Directory`]),
//! limits failed authentications per client address and submits per user,
//! applies the permission table ([`rule`]) and job ownership (a submitter's
//! view of another user's job is 404, so ids do not leak), and writes the
//! audit entry of every state-changing request. Handlers find the
//! [`Caller`] in the request's extensions.
//!
//! Routes under `/v1/jobs/{id}` are job routes whatever their name (reads
//! for GET, changes otherwise), so job routes added later (pause, requeue)
//! get ownership checks without touching this file; any other route not in
//! the table is admin-only.
use super::limiter::{retry_after_secs, KeyedLimiter};
use super::{AppError, AppState};
use crate::store::AuditEntry;
use crate::users::{Caller, Directory, Role};
use axum::extract::{MatchedPath, Request, State};
use axum::http::header::{AUTHORIZATION, LOCATION};
use axum::http::Method;
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use std::net::SocketAddr;
use std::sync::Arc;

/// The peer address of the connection (set by the accept loop).
#[derive(Clone, Copy, Debug)]
pub(crate) struct ClientAddr(pub SocketAddr);

/// What a route needs of the caller's role.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Need {
    /// Any signed-in user (`GET /v1/me`).
    SignedIn,
    /// Reading jobs: admin, viewer, and submitters (their own jobs).
    ReadJobs,
    /// Reading farm-wide figures (`/metrics`): admin and viewer.
    Observe,
    /// `POST /v1/jobs`: admin and submitter.
    Submit,
    /// Changing a job: admin, and submitters (their own jobs).
    ChangeJob,
    /// Everything else.
    Admin,
}

/// Job routes: a submitter's request for another user's job is 404.
const JOB_PREFIX: &str = "/v1/jobs/{id}";

/// The permission of `method` on the route `path` (its pattern as
/// registered). Unknown routes are admin-only, so a new route is safe
/// until someone decides otherwise here.
pub fn rule(method: &str, path: &str) -> Need {
    // HEAD is a GET without the body.
    let method = if method == "HEAD" { "GET" } else { method };
    let read = method == "GET";
    match (method, path) {
        ("GET", "/v1/me") => Need::SignedIn,
        ("POST", "/v1/jobs") | ("POST", "/v1/jobs/check") => Need::Submit,
        // Blobs are a submission's files: whoever submits sends them.
        ("GET", "/v1/blobs/{sha256}") | ("PUT", "/v1/blobs/{sha256}") => Need::Submit,
        ("GET", "/v1/jobs") => Need::ReadJobs,
        // Counts only, no job ids: the dashboard's header for every reader.
        ("GET", "/v1/farm") => Need::ReadJobs,
        // Every job's ids and progress, and the workers: readers of the
        // whole farm (a submitter sees only its own jobs).
        ("GET", "/v1/events") | ("GET", "/v1/workers") => Need::Observe,
        ("GET", "/metrics") => Need::Observe,
        _ if is_job_route(path) && read => Need::ReadJobs,
        _ if is_job_route(path) => Need::ChangeJob,
        _ => Need::Admin,
    }
}

fn is_job_route(path: &str) -> bool {
    path == JOB_PREFIX || path.starts_with("/v1/jobs/{id}/")
}

/// Whether `role` passes `need` (ownership is checked separately).
pub fn allows(role: Role, need: Need) -> bool {
    use Need::*;
    match role {
        Role::Admin => true,
        Role::Viewer => matches!(need, SignedIn | ReadJobs | Observe),
        Role::Submitter => matches!(need, SignedIn | ReadJobs | Submit | ChangeJob),
        Role::Worker => matches!(need, SignedIn),
    }
}

/// The access state of a server: users and limiters.
#[derive(Debug)]
pub(crate) struct Access {
    pub directory: Arc<Directory>,
    auth_failures: KeyedLimiter,
    submits: KeyedLimiter,
}

impl Access {
    pub fn new(
        directory: Arc<Directory>,
        submits_per_minute: u32,
        auth_failures_per_minute: u32,
    ) -> Access {
        Access {
            directory,
            auth_failures: KeyedLimiter::per_minute(auth_failures_per_minute),
            submits: KeyedLimiter::per_minute(submits_per_minute),
        }
    }
}

fn client_of(req: &Request) -> Option<SocketAddr> {
    req.extensions().get::<ClientAddr>().map(|c| c.0)
}

/// The caller of `req`, or why not.
fn authenticate(access: &Access, req: &Request) -> Result<Caller, AppError> {
    if access.directory.is_open() {
        return Ok(Caller::anonymous());
    }
    let given = req
        .headers()
        .get(AUTHORIZATION)
        .and_then(|v| v.to_str().ok())
        .and_then(super::guard::bearer_token);
    let Some(token) = given else {
        return Err(AppError::Unauthorized);
    };
    let client = client_of(req);
    let ip = client.map(|c| c.ip().to_string()).unwrap_or_default();
    // A client over its failed-attempt budget is refused before its token
    // is looked at: otherwise guessing would go on at full speed.
    if let Err(wait) = access.auth_failures.check(&ip) {
        return Err(AppError::TooManyRequests {
            message: "too many failed authentications from this address; try again later".into(),
            retry_after_secs: retry_after_secs(wait),
        });
    }
    match access.directory.current().authenticate(token) {
        Some(caller) => Ok(caller),
        None => {
            let _ = access.auth_failures.take(&ip);
            // The token itself is never logged.
            tracing::warn!(client = %ip, path = %req.uri().path(), "authentication failed");
            Err(AppError::Unauthorized)
        }
    }
}

/// The `{id}` of a job route's request path.
fn job_id_of(path: &str) -> Option<&str> {
    let rest = path.strip_prefix("/v1/jobs/")?;
    let id = rest.split('/').next()?;
    (!id.is_empty()).then_some(id)
}

/// The middleware of every protected route.
pub(super) async fn authorize(
    State(state): State<AppState>,
    mut req: Request,
    next: Next,
) -> Result<Response, AppError> {
    let access = &state.access;
    let caller = authenticate(access, &req)?;
    let method = req.method().clone();
    let pattern = req
        .extensions()
        .get::<MatchedPath>()
        .map(|m| m.as_str().to_string())
        .unwrap_or_default();
    let need = rule(method.as_str(), &pattern);
    let changes = !matches!(method, Method::GET | Method::HEAD | Method::OPTIONS);
    let job_id = is_job_route(&pattern)
        .then(|| job_id_of(req.uri().path()).map(str::to_string))
        .flatten();
    let client = client_of(&req);
    let decided = decide(&state, &caller, need, job_id.as_deref()).await;
    let response = match decided {
        Err(e) => e.into_response(),
        Ok(()) => {
            if need == Need::Submit {
                let key = caller
                    .name()
                    .map(str::to_string)
                    .or_else(|| client.map(|c| c.ip().to_string()))
                    .unwrap_or_default();
                if let Err(wait) = access.submits.take(&key) {
                    let e = AppError::TooManyRequests {
                        message: "rate limit: too many submits; try again later".into(),
                        retry_after_secs: retry_after_secs(wait),
                    };
                    return Ok(finish(
                        &state,
                        &caller,
                        &method,
                        &pattern,
                        job_id,
                        client,
                        e.into_response(),
                        changes,
                    )
                    .await);
                }
            }
            req.extensions_mut().insert(caller.clone());
            next.run(req).await
        }
    };
    Ok(finish(
        &state, &caller, &method, &pattern, job_id, client, response, changes,
    )
    .await)
}

/// Role and ownership checks.
async fn decide(
    state: &AppState,
    caller: &Caller,
    need: Need,
    job_id: Option<&str>,
) -> Result<(), AppError> {
    if !allows(caller.role, need) {
        return Err(AppError::Forbidden(format!(
            "the {} role may not do this",
            caller.role.as_str()
        )));
    }
    if caller.role == Role::Submitter {
        if let Some(id) = job_id {
            let owner = state.farm.store().job_owner(id).await?;
            // Someone else's job answers exactly like a missing one.
            if owner.flatten().as_deref() != caller.name() {
                return Err(AppError::job_not_found(id));
            }
        }
    }
    Ok(())
}

/// Writes the audit entry of a state-changing request, then hands back
/// its response.
#[allow(clippy::too_many_arguments)]
async fn finish(
    state: &AppState,
    caller: &Caller,
    method: &Method,
    pattern: &str,
    job_id: Option<String>,
    client: Option<SocketAddr>,
    response: Response,
    changes: bool,
) -> Response {
    if !changes {
        return response;
    }
    let job_id = job_id.or_else(|| {
        // A submit names its new job in `Location`.
        let location = response.headers().get(LOCATION)?.to_str().ok()?;
        job_id_of(location).map(str::to_string)
    });
    let entry = AuditEntry {
        id: uuid::Uuid::now_v7().to_string(),
        at: crate::store::now_ms(),
        actor: caller.name().map(str::to_string),
        role: Some(caller.role.as_str().to_string()),
        action: action_name(method.as_str(), pattern),
        method: method.as_str().to_string(),
        path: pattern.to_string(),
        job_id,
        status: i64::from(response.status().as_u16()),
        client: client.map(|c| c.ip().to_string()),
        detail: None,
    };
    super::audit::record(state.farm.store(), &entry).await;
    response
}

/// The audit log's name for a request: `submit`, `priority`, `delete`, or
/// the route's last literal segment (`cancel`, `pause`, `drain`, ...).
pub(super) fn action_name(method: &str, pattern: &str) -> String {
    match (method, pattern) {
        ("POST", "/v1/jobs") => "submit".into(),
        ("PATCH", JOB_PREFIX) => "priority".into(),
        ("DELETE", JOB_PREFIX) => "delete".into(),
        _ => pattern
            .rsplit('/')
            .find(|s| !s.is_empty() && !s.starts_with('{'))
            .map(str::to_string)
            .unwrap_or_else(|| method.to_ascii_lowercase()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unknown_routes_are_admin_only_and_job_routes_are_owned() {
        assert_eq!(rule("POST", "/v1/workers/{id}/drain"), Need::Admin);
        assert_eq!(rule("DELETE", "/v1/workers/{id}"), Need::Admin);
        assert_eq!(rule("GET", "/v1/workers"), Need::Observe);
        assert_eq!(rule("GET", "/v1/events"), Need::Observe);
        assert_eq!(rule("GET", "/v1/farm"), Need::ReadJobs);
        assert_eq!(rule("POST", "/v1/jobs/check"), Need::Submit);
        assert_eq!(rule("HEAD", "/v1/blobs/{sha256}"), Need::Submit);
        assert_eq!(rule("DELETE", "/v1/jobs"), Need::Admin);
        assert_eq!(rule("GET", "/v1/unknown"), Need::Admin);
        assert_eq!(rule("POST", "/v1/jobs/{id}/pause"), Need::ChangeJob);
        assert_eq!(rule("GET", "/v1/jobs/{id}/timeline"), Need::ReadJobs);
        assert_eq!(rule("GET", "/v1/jobsx"), Need::Admin);
        assert!(!allows(Role::Viewer, Need::ChangeJob));
        assert!(!allows(Role::Submitter, Need::Admin));
        assert!(!allows(Role::Worker, Need::ReadJobs));
        assert_eq!(action_name("POST", "/v1/jobs/{id}/cancel"), "cancel");
        assert_eq!(action_name("POST", "/v1/workers/{id}/drain"), "drain");
        assert_eq!(job_id_of("/v1/jobs/abc/cancel"), Some("abc"));
        assert_eq!(job_id_of("/v1/jobs/"), None);
    }
}
