//! The JSON job object of the API.
use crate::store::{BucketRecord, BucketSummary, JobRecord, JobStatus};
use serde::Serialize;
use std::time::{Duration, UNIX_EPOCH};

#[derive(Clone, Debug, Serialize)]
pub struct JobView {
    pub id: String,
    pub name: String,
    /// The user who submitted it; null on an open server.
    pub owner: Option<String>,
    pub status: JobStatus,
    pub priority: i64,
    pub width: i64,
    pub height: i64,
    pub buckets_done: i64,
    pub buckets_total: i64,
    /// `buckets_done / buckets_total`, 1 when completed.
    pub progress: f64,
    pub created_at: String,
    pub started_at: Option<String>,
    pub finished_at: Option<String>,
    pub error: Option<String>,
    /// Parser warnings (`{file, line, column, message}`) and, once a render
    /// process built the scene, the renderer's (`{file, message}`).
    pub warnings: serde_json::Value,
    pub stats: JobStats,
    pub links: JobLinks,
    /// A sequence job's frames; absent for a one-image job.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub frames: Option<FramesView>,
    /// 1, plus one per requeue.
    pub attempts: i64,
    /// Estimated seconds until the last bucket is done, while rendering
    /// (see `farm::control::estimate_eta`); null otherwise or before a
    /// bucket finished.
    pub eta_seconds: Option<f64>,
    /// Tags a worker needs to render the job (empty: any worker).
    pub requires: Vec<String>,
    /// Where the job object is POSTed when the job ends (a webhook).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub notify_url: Option<String>,
}

/// `frames` on a sequence job: its pattern and frame set as submitted, how
/// many frames it has and how many are done (their images downloadable).
#[derive(Clone, Debug, Serialize)]
pub struct FramesView {
    pub pattern: String,
    pub spec: String,
    pub count: i64,
    pub done: i64,
}

#[derive(Clone, Debug, Serialize)]
pub struct JobStats {
    /// Rays traced over all stored buckets.
    pub rays: i64,
    /// Thread-seconds spent rendering stored buckets.
    pub render_seconds: f64,
    /// From start to finish (or to now while rendering).
    pub wall_seconds: Option<f64>,
    /// Fewest / most times any bucket's tile was rendered and stored, and the
    /// total: min = max = 1 for a finished job whose buckets were each
    /// rendered once, also across crashes. Only in `GET /v1/jobs/{id}`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bucket_renders_min: Option<i64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bucket_renders_max: Option<i64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bucket_renders_total: Option<i64>,
    /// Renders that failed (panicked or errored) and were retried.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bucket_failures: Option<i64>,
    /// The render count of every bucket, in bucket order: only with
    /// `GET /v1/jobs/{id}?buckets=true`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bucket_renders: Option<Vec<i64>>,
}

#[derive(Clone, Debug, Serialize)]
pub struct JobLinks {
    #[serde(rename = "self")]
    pub this: String,
    pub events: String,
    pub image_exr: String,
    pub image_png: String,
    pub preview_png: String,
    /// A sequence's frame list (`GET /v1/jobs/{id}/frames`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub frames: Option<String>,
}

pub fn rfc3339(ms: i64) -> String {
    let t = UNIX_EPOCH + Duration::from_millis(ms.max(0) as u64);
    humantime::format_rfc3339_millis(t).to_string()
}

impl JobView {
    /// `summary` and `buckets` add the per-bucket statistics.
    pub fn new(
        job: &JobRecord,
        summary: Option<BucketSummary>,
        buckets: Option<&[BucketRecord]>,
    ) -> JobView {
        let progress = if job.status == JobStatus::Completed {
            1.0
        } else {
            job.buckets_done as f64 / job.buckets_total.max(1) as f64
        };
        let wall_seconds = job.started_at.map(|start| {
            let end = job.finished_at.unwrap_or_else(crate::store::now_ms);
            (end - start).max(0) as f64 / 1000.0
        });
        let base = format!("/v1/jobs/{}", job.id);
        JobView {
            id: job.id.clone(),
            name: job.name.clone(),
            owner: job.owner.clone(),
            status: job.status,
            priority: job.priority,
            width: job.width,
            height: job.height,
            buckets_done: job.buckets_done,
            buckets_total: job.buckets_total,
            progress,
            created_at: rfc3339(job.created_at),
            started_at: job.started_at.map(rfc3339),
            finished_at: job.finished_at.map(rfc3339),
            error: job.error.clone(),
            warnings: job.warnings.clone(),
            stats: JobStats {
                rays: job.rays,
                render_seconds: job.render_ms as f64 / 1000.0,
                wall_seconds,
                bucket_renders_min: summary.map(|s| s.renders_min),
                bucket_renders_max: summary.map(|s| s.renders_max),
                bucket_renders_total: summary.map(|s| s.renders_total),
                bucket_failures: summary.map(|s| s.failures),
                bucket_renders: buckets.map(|b| b.iter().map(|b| b.renders).collect()),
            },
            links: JobLinks {
                events: format!("{base}/events"),
                image_exr: format!("{base}/image.exr"),
                image_png: format!("{base}/image.png"),
                preview_png: format!("{base}/preview.png"),
                frames: job.frames.as_ref().map(|_| format!("{base}/frames")),
                this: base,
            },
            notify_url: job.notify_url.clone(),
            requires: crate::farm::tags::Tags::from_stored(&job.requires)
                .as_slice()
                .to_vec(),
            frames: job.frames.as_ref().map(|f| FramesView {
                pattern: f.pattern.clone(),
                spec: f.spec.clone(),
                count: f.count,
                done: f.done,
            }),
            attempts: job.attempts,
            eta_seconds: None,
        }
    }
}
