//! `/v1/jobs`: submit, list, get, change priority, cancel, delete.
use super::model::JobView;
use super::upload::{self, multipart_error, too_large, UploadTracker};
use super::{AppError, AppState};
use crate::farm::{sanitize_asset_path, Submission};
use crate::store::{JobStatus, ListFilter};
use crate::users::{Caller, Role};
use axum::extract::rejection::QueryRejection;
use axum::extract::{FromRequest, Multipart, Path, Query, Request, State};
use axum::http::{header, HeaderMap, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use futures_util::StreamExt;
use serde::Deserialize;
use tokio::io::AsyncWriteExt;

#[derive(Debug, Deserialize)]
pub struct SubmitQuery {
    name: Option<String>,
    priority: Option<String>,
    /// Tar bodies: the top-level scene's path in the archive.
    scene: Option<String>,
    /// A sequence (tar or multipart): see [`crate::sequence`].
    scene_pattern: Option<String>,
    frames: Option<String>,
    /// Tags a worker needs (`a,b`); see [`crate::farm::tags`].
    requires: Option<String>,
    /// A webhook for the final status; see [`super::webhooks`].
    notify_url: Option<String>,
}

const DEFAULT_PRIORITY: i64 = 50;

/// A priority from a query parameter or a multipart part: an integer, or a
/// number with no fractional part (`100.0`, as JSON encoders write floats).
fn parse_priority(raw: &str) -> Result<i64, AppError> {
    let raw = raw.trim();
    let p = raw.parse::<i64>().ok().or_else(|| {
        raw.parse::<f64>()
            .ok()
            .filter(|f| f.is_finite())
            .and_then(integral)
    });
    let p = p.ok_or_else(|| {
        let shown: String = raw.chars().take(32).collect();
        AppError::BadRequest(format!("priority {shown:?} is not an integer"))
    })?;
    check_priority(p)
}

/// `f` as an integer when it has no fractional part and fits.
fn integral(f: f64) -> Option<i64> {
    (f.fract() == 0.0 && f.abs() < 9.0e15).then_some(f as i64)
}

fn check_priority(p: i64) -> Result<i64, AppError> {
    if (0..=100).contains(&p) {
        Ok(p)
    } else {
        Err(AppError::Invalid(format!(
            "priority {p} is outside 0..=100"
        )))
    }
}

fn media_type(headers: &HeaderMap) -> Option<String> {
    headers
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .map(|v| {
            v.split(';')
                .next()
                .unwrap_or("")
                .trim()
                .to_ascii_lowercase()
        })
}

/// `POST /v1/jobs`: a raw `.sc` body, or multipart with `scene`, `asset`,
/// `name` and `priority` parts. Limits: see [`super::upload`]. A refused
/// upload leaves nothing behind (the [`Submission`] removes its folder).
pub async fn submit(
    State(state): State<AppState>,
    query: Result<Query<SubmitQuery>, QueryRejection>,
    req: Request,
) -> Response {
    answer_upload(submit_inner(state, query, req, Mode::Submit).await)
}

/// `POST /v1/jobs/check`: the same body and checks as [`submit`], answering
/// 200 with what the job would be ([`crate::farm::DryRun`]); nothing is
/// recorded and the upload is removed.
pub async fn check(
    State(state): State<AppState>,
    query: Result<Query<SubmitQuery>, QueryRejection>,
    req: Request,
) -> Response {
    answer_upload(submit_inner(state, query, req, Mode::Check).await)
}

/// What an upload is for.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Mode {
    Submit,
    Check,
}

fn answer_upload(result: Result<Response, AppError>) -> Response {
    match result {
        Ok(r) => r,
        Err(e) => {
            // A refused upload's body is mostly unread: say the connection
            // closes, so no client sends its next request on it.
            let mut r = e.into_response();
            r.headers_mut().insert(
                header::CONNECTION,
                header::HeaderValue::from_static("close"),
            );
            r
        }
    }
}

async fn submit_inner(
    state: AppState,
    query: Result<Query<SubmitQuery>, QueryRejection>,
    req: Request,
    mode: Mode,
) -> Result<Response, AppError> {
    let caller = req.extensions().get::<Caller>().cloned().ok_or_else(|| {
        AppError::internal_message("a submit reached its handler unauthenticated")
    })?;
    let declared = req
        .headers()
        .get(header::CONTENT_LENGTH)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.parse::<u64>().ok());
    let quota = super::quota::before_upload(&state, &caller, declared).await?;
    submit_upload(state, query, req, &caller, quota, mode)
        .await
        .map_err(|e| quota.explain(e, &caller))
}

async fn submit_upload(
    state: AppState,
    query: Result<Query<SubmitQuery>, QueryRejection>,
    req: Request,
    caller: &Caller,
    quota: super::quota::SubmitQuota,
    mode: Mode,
) -> Result<Response, AppError> {
    let Query(query) = query.map_err(|e| AppError::BadRequest(e.body_text()))?;
    let mut limits = state.upload_limits;
    limits.max_upload_bytes = quota.upload_bytes(limits.max_upload_bytes);
    let limit = limits.max_upload_bytes;
    let declared = req
        .headers()
        .get(header::CONTENT_LENGTH)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.parse::<u64>().ok());
    if declared.is_some_and(|n| n > limit) {
        return Err(too_large(limit));
    }
    let mut name = query.name.map(upload::check_name).transpose()?;
    let mut priority = match &query.priority {
        Some(p) => Some(parse_priority(p)?),
        None => None,
    };
    let media = media_type(req.headers());
    let mut requires = query
        .requires
        .as_deref()
        .map(upload::check_requires)
        .transpose()?;
    let mut notify_url = query
        .notify_url
        .as_deref()
        .map(|u| state.webhooks.check(u))
        .transpose()?;
    let mut submission = Submission::begin(&state.farm)?;
    let (mut scene_pattern, mut frames) = (query.scene_pattern.clone(), query.frames.clone());
    let is_tar = matches!(
        media.as_deref(),
        Some("application/x-tar" | "application/tar" | "application/x-gtar")
            | Some("application/gzip" | "application/x-gzip")
    );
    if query.scene.is_some() && !is_tar {
        return Err(AppError::BadRequest(
            "the 'scene' query parameter names the scene inside a tar body (Content-Type: application/x-tar)"
                .into(),
        ));
    }
    match media.as_deref() {
        Some("multipart/form-data") => {
            let mut multipart = Multipart::from_request(req, &state)
                .await
                .map_err(|e| AppError::BadRequest(e.body_text()))?;
            let mut tracker = UploadTracker::new(limits);
            let next = |r| multipart_error(r, &limits);
            while let Some(mut field) = multipart.next_field().await.map_err(next)? {
                tracker.part()?;
                let part = field.name().unwrap_or("").to_string();
                match part.as_str() {
                    "name" => name = Some(upload::read_name(&mut field, &limits).await?),
                    "priority" => {
                        priority = Some(parse_priority(
                            &upload::read_priority(&mut field, &limits).await?,
                        )?)
                    }
                    "scene_pattern" => {
                        scene_pattern = Some(upload::read_scene_pattern(&mut field, &limits).await?)
                    }
                    "frames" => frames = Some(upload::read_frames(&mut field, &limits).await?),
                    "scene_ref" | "asset_ref" => {
                        let is_scene = part == "scene_ref";
                        let rel = part_path(field.file_name(), is_scene)?;
                        tracker.file(&rel)?;
                        let sha = upload::read_blob_ref(&mut field, &limits).await?;
                        submission.add_reference(&rel, sha.trim(), is_scene)?;
                    }
                    "requires" => {
                        requires = Some(upload::read_requires(&mut field, &limits).await?)
                    }
                    "notify_url" => {
                        let raw = upload::read_notify_url(&mut field, &limits).await?;
                        notify_url = Some(state.webhooks.check(&raw)?);
                    }
                    "scene" | "asset" => {
                        let is_scene = part == "scene";
                        let rel = part_path(field.file_name(), is_scene)?;
                        tracker.file(&rel)?;
                        let mut file = submission.create_file(&rel, is_scene).await?;
                        while let Some(chunk) = field.chunk().await.map_err(next)? {
                            file.write_all(&chunk).await.map_err(store_io)?;
                        }
                        // Buffered data reaches the file here; durability
                        // comes from one sync of the whole upload below.
                        file.flush().await.map_err(store_io)?;
                    }
                    other => {
                        let shown: String = other.chars().take(64).collect();
                        return Err(AppError::BadRequest(format!(
                            "unknown part {shown:?} (expected scene, asset, scene_ref, asset_ref, name, priority, scene_pattern, frames, requires, notify_url)"
                        )));
                    }
                }
            }
        }
        _ if is_tar => {
            let spool = submission.spool_path();
            let mut file = tokio::fs::File::create(&spool).await.map_err(store_io)?;
            let mut body = req.into_body().into_data_stream();
            let mut total = 0u64;
            while let Some(chunk) = body.next().await {
                let chunk = chunk.map_err(|e| upload::body_error(e, &limits))?;
                total = total.saturating_add(chunk.len() as u64);
                if total > limit {
                    return Err(too_large(limit));
                }
                file.write_all(&chunk).await.map_err(store_io)?;
            }
            file.flush().await.map_err(store_io)?;
            drop(file);
            let plan = super::tar_upload::TarPlan {
                scene: query.scene.clone(),
                limits,
            };
            submission = tokio::task::spawn_blocking(move || {
                super::tar_upload::unpack(submission, spool, plan)
            })
            .await
            .map_err(|e| AppError::internal("unpacking the upload", e))??;
        }
        None | Some("text/plain") | Some("application/octet-stream") => {
            let mut file = submission.create_file("scene.sc", true).await?;
            let mut body = req.into_body().into_data_stream();
            let mut total = 0u64;
            while let Some(chunk) = body.next().await {
                let chunk = chunk.map_err(|e| upload::body_error(e, &limits))?;
                total = total.saturating_add(chunk.len() as u64);
                if total > limit {
                    return Err(too_large(limit));
                }
                file.write_all(&chunk).await.map_err(store_io)?;
            }
            file.flush().await.map_err(store_io)?;
        }
        Some(other) => {
            let shown: String = other.chars().take(64).collect();
            return Err(AppError::UnsupportedMediaType(format!(
                "content type {shown:?}: send text/plain, application/octet-stream, multipart/form-data or application/x-tar"
            )));
        }
    }
    match (scene_pattern, frames) {
        (Some(pattern), Some(frames)) => submission.set_sequence(&pattern, &frames)?,
        (None, None) => {}
        _ => {
            return Err(AppError::BadRequest(
                "a sequence needs both 'scene_pattern' and 'frames'".into(),
            ))
        }
    }
    // Files sent by reference are put in place from the blob store.
    submission.resolve_references(limit).await?;
    if let Some(tags) = requires {
        submission.set_requires(tags);
    }
    if let Some(url) = notify_url {
        submission.set_notify_url(url);
    }
    let priority = quota.priority(priority, DEFAULT_PRIORITY, caller)?;
    submission.set_owner(
        crate::store::JobOwner {
            name: caller.name().map(str::to_string),
            max_active_jobs: caller.quotas.max_active_jobs,
        },
        caller.quotas.max_pixels_per_job,
    );
    if mode == Mode::Check {
        let summary = submission.check(name, priority).await?;
        return Ok((StatusCode::OK, Json(summary)).into_response());
    }
    // Every uploaded file on disk before the job can exist.
    submission.sync_files().await?;
    let job = submission.finish(name, priority).await?;
    let location = format!("/v1/jobs/{}", job.id);
    let mut view = JobView::new(&job, None, None);
    super::workers::warn_unmatched_tags(&state, std::slice::from_mut(&mut view), &[job]).await?;
    Ok((
        StatusCode::CREATED,
        [(header::LOCATION, location)],
        Json(view),
    )
        .into_response())
}

/// The path of a `scene`/`asset` part (or its `_ref` form) from its
/// filename: a scene sits at the sandbox root whatever the client's path.
fn part_path(file_name: Option<&str>, is_scene: bool) -> Result<String, AppError> {
    match (file_name, is_scene) {
        (Some(f), true) => sanitize_asset_path(f.rsplit(['/', '\\']).next().unwrap_or(f)),
        (None, true) => Ok("scene.sc".to_string()),
        (Some(f), false) => sanitize_asset_path(f),
        (None, false) => {
            Err("an 'asset' part needs a filename: its path relative to the scene".into())
        }
    }
    .map_err(AppError::BadRequest)
}

fn store_io(e: std::io::Error) -> AppError {
    AppError::internal("storing upload", e)
}

#[derive(Debug, Deserialize)]
pub struct ListQuery {
    status: Option<String>,
    /// Only this user's jobs.
    owner: Option<String>,
    limit: Option<i64>,
    cursor: Option<String>,
}

#[derive(serde::Serialize)]
pub struct JobPage {
    jobs: Vec<JobView>,
    /// Pass as `cursor` to get the next (older) page; null on the last page.
    next_cursor: Option<String>,
}

/// `GET /v1/jobs?status=&limit=&cursor=`: newest first.
pub async fn list(
    State(state): State<AppState>,
    axum::Extension(caller): axum::Extension<Caller>,
    query: Result<Query<ListQuery>, QueryRejection>,
) -> Result<Json<JobPage>, AppError> {
    let Query(query) = query.map_err(|e| AppError::BadRequest(e.body_text()))?;
    let mut owner = query.owner.filter(|o| !o.is_empty());
    if let Some(o) = &owner {
        crate::users::check_name(o).map_err(|e| AppError::BadRequest(e.to_string()))?;
    }
    // A submitter sees its own jobs only: any other owner lists nothing.
    if caller.role == Role::Submitter {
        let me = caller.name().unwrap_or_default().to_string();
        if owner.as_ref().is_some_and(|o| *o != me) {
            return Ok(Json(JobPage {
                jobs: Vec::new(),
                next_cursor: None,
            }));
        }
        owner = Some(me);
    }
    let status = query
        .status
        .as_deref()
        .map(str::parse::<JobStatus>)
        .transpose()
        .map_err(AppError::BadRequest)?;
    let limit = query.limit.unwrap_or(50);
    if !(1..=500).contains(&limit) {
        return Err(AppError::Invalid(format!(
            "limit {limit} is outside 1..=500"
        )));
    }
    // `cursor=` (empty) is the first page, as if no cursor were given.
    let cursor = query.cursor.filter(|c| !c.is_empty());
    if let Some(c) = &cursor {
        if uuid::Uuid::parse_str(c).is_err() {
            let shown: String = c.chars().take(64).collect();
            return Err(AppError::BadRequest(format!("invalid cursor {shown:?}")));
        }
    }
    let mut jobs = state
        .farm
        .store()
        .list_jobs(&ListFilter {
            status,
            before: cursor,
            limit: limit + 1,
            owner,
        })
        .await?;
    let more = jobs.len() as i64 > limit;
    jobs.truncate(limit as usize);
    let next_cursor = if more {
        jobs.last().map(|j| j.id.clone())
    } else {
        None
    };
    let mut views = Vec::with_capacity(jobs.len());
    for job in &jobs {
        let mut view = JobView::new(job, None, None);
        view.eta_seconds = state.farm.eta_seconds(job).await?;
        views.push(view);
    }
    super::workers::warn_unmatched_tags(&state, &mut views, &jobs).await?;
    Ok(Json(JobPage {
        jobs: views,
        next_cursor,
    }))
}

#[derive(Debug, Deserialize)]
pub struct GetQuery {
    /// Add every bucket's render count.
    #[serde(default)]
    buckets: bool,
}

/// `GET /v1/jobs/{id}[?buckets=true]`, with bucket render statistics.
pub async fn get_one(
    State(state): State<AppState>,
    Path(id): Path<String>,
    query: Result<Query<GetQuery>, QueryRejection>,
) -> Result<Json<JobView>, AppError> {
    let Query(query) = query.map_err(|e| AppError::BadRequest(e.body_text()))?;
    let store = state.farm.store();
    let job = store
        .job(&id)
        .await?
        .ok_or_else(|| AppError::job_not_found(&id))?;
    let summary = store.bucket_summary(&id).await?;
    let buckets = if query.buckets {
        Some(store.buckets_of(&id).await?)
    } else {
        None
    };
    let mut view = JobView::new(&job, Some(summary), buckets.as_deref());
    view.eta_seconds = state.farm.eta_seconds(&job).await?;
    super::workers::warn_unmatched_tags(&state, std::slice::from_mut(&mut view), &[job]).await?;
    Ok(Json(view))
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JobPatch {
    /// A JSON number: `100` and `100.0` are the same priority.
    priority: Option<serde_json::Number>,
}

/// `PATCH /v1/jobs/{id}` with `{"priority": N}`.
pub async fn update(
    State(state): State<AppState>,
    Path(id): Path<String>,
    axum::Extension(caller): axum::Extension<Caller>,
    body: axum::body::Bytes,
) -> Result<Json<JobView>, AppError> {
    let patch: JobPatch = serde_json::from_slice(&body)
        .map_err(|e| AppError::BadRequest(format!("invalid JSON body: {e}")))?;
    let priority = patch
        .priority
        .ok_or_else(|| AppError::BadRequest("nothing to change: send {\"priority\": N}".into()))?;
    let priority = priority
        .as_i64()
        .or_else(|| priority.as_f64().and_then(integral))
        .ok_or_else(|| AppError::Invalid(format!("priority {priority} is not an integer")))?;
    let priority = check_priority(priority)?;
    super::quota::SubmitQuota::default().priority(Some(priority), DEFAULT_PRIORITY, &caller)?;
    let job = state
        .farm
        .set_priority(&id, priority)
        .await?
        .ok_or_else(|| AppError::job_not_found(&id))?;
    if job.status.is_terminal() {
        return Err(AppError::Conflict(format!(
            "job is {}; its priority can no longer change",
            job.status
        )));
    }
    Ok(Json(JobView::new(&job, None, None)))
}

/// `POST /v1/jobs/{id}/cancel`.
pub async fn cancel(
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> Result<Json<JobView>, AppError> {
    let (job, changed) = state
        .farm
        .cancel(&id)
        .await?
        .ok_or_else(|| AppError::job_not_found(&id))?;
    if !changed && job.status != JobStatus::Canceled {
        return Err(AppError::Conflict(format!("job is already {}", job.status)));
    }
    Ok(Json(JobView::new(&job, None, None)))
}

/// `DELETE /v1/jobs/{id}`: cancels it if needed and removes its files.
pub async fn remove(
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> Result<StatusCode, AppError> {
    if state.farm.delete(&id).await? {
        Ok(StatusCode::NO_CONTENT)
    } else {
        Err(AppError::job_not_found(&id))
    }
}
