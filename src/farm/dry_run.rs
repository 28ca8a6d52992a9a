//! What `POST /v1/jobs/check` answers: the job a submission would make.
use crate::render::budget::Estimate;
use crate::store::NewJob;
use serde::Serialize;

/// The parsed summary of a submission that passed every check.
#[derive(Clone, Debug, Serialize)]
pub struct DryRun {
    /// The name and priority the job would get.
    pub name: String,
    pub priority: i64,
    /// The scene file (a sequence's first frame's).
    pub scene_file: String,
    pub width: i64,
    pub height: i64,
    pub buckets_total: i64,
    /// A sequence's frames; absent for a one-image job.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub frames: Option<DryRunFrames>,
    /// Parser warnings, as the job object would carry them.
    pub warnings: serde_json::Value,
    /// The scene budget's resource estimate (a sequence: of the frame that
    /// needs the most memory).
    pub estimate: Estimate,
}

#[derive(Clone, Debug, Serialize)]
pub struct DryRunFrames {
    pub pattern: String,
    pub spec: String,
    pub count: i64,
    /// The first and last frame numbers.
    pub first: i64,
    pub last: i64,
}

impl DryRun {
    pub(super) fn new(job: NewJob, estimate: Estimate) -> DryRun {
        DryRun {
            frames: job.sequence.as_ref().map(|q| DryRunFrames {
                pattern: q.pattern.clone(),
                spec: q.spec.clone(),
                count: q.frames.len() as i64,
                first: q.frames.first().map_or(0, |f| f.frame),
                last: q.frames.last().map_or(0, |f| f.frame),
            }),
            name: job.name,
            priority: job.priority,
            scene_file: job.scene_file,
            width: job.width,
            height: job.height,
            buckets_total: job.buckets.len() as i64,
            warnings: job.warnings,
            estimate,
        }
    }
}
