//! Checking a sequence submission: the pattern and frame set are parsed
//! (bounded, see [`crate::sequence`]), then every frame's scene file is
//! parsed and held to the same limits and budget as a one-image job. The
//! first frame that is missing or broken refuses the job, naming the frame.
use super::jobs::{check_scene, SubmitError, Wanted};
use super::FarmConfig;
use crate::scene::SceneError;
use crate::sequence::{parse_frames, FramePattern, FrameSpecError};
use crate::store::{NewBucket, NewFrame, NewSequence};
use std::collections::HashSet;
use std::path::Path;

/// Most buckets of one sequence job, all frames together.
const MAX_SEQUENCE_BUCKETS: usize = 4_000_000;

/// Most parser warnings kept for a whole sequence.
const MAX_SEQUENCE_WARNINGS: usize = 1000;

/// A parsed `scene_pattern` and `frames`.
#[derive(Clone, Debug)]
pub struct SequenceRequest {
    pub pattern: FramePattern,
    pub spec: String,
    pub frames: Vec<i64>,
}

impl SequenceRequest {
    /// Parses the pattern and frame set of a submission. Every frame's file
    /// must be a clean relative path (checked here, before any upload is read
    /// against it).
    pub fn parse(pattern: &str, spec: &str, max_frames: u64) -> Result<Self, SubmitError> {
        let pattern = FramePattern::parse(pattern.trim()).map_err(SubmitError::BadPattern)?;
        let frames = parse_frames(spec, max_frames).map_err(|e| match e {
            FrameSpecError::TooMany { .. } => SubmitError::TooManyFrames(e),
            other => SubmitError::BadFrameSpec(other),
        })?;
        for &frame in frames.iter().take(1).chain(frames.last()) {
            let file = pattern.file(frame);
            super::sanitize_asset_path(&file).map_err(SubmitError::BadRequest)?;
        }
        Ok(SequenceRequest {
            pattern,
            spec: spec.trim().to_string(),
            frames,
        })
    }
}

/// Everything the job row needs of a checked sequence.
pub(super) struct CheckedSequence {
    pub first_file: String,
    pub width: u32,
    pub height: u32,
    pub warnings: serde_json::Value,
    pub buckets: Vec<NewBucket>,
    pub sequence: NewSequence,
    /// The estimate of the frame that needs the most memory.
    pub estimate: crate::render::budget::Estimate,
}

fn frame_error(frame: i64, file: &str, e: SubmitError) -> SubmitError {
    match e {
        SubmitError::BadScene(source) => SubmitError::BadFrame { frame, source },
        SubmitError::OverBudget(b) => SubmitError::FrameOverBudget { frame, source: b },
        SubmitError::OverLimits(m) => {
            SubmitError::OverLimits(format!("frame {frame} ({file}): {m}"))
        }
        other => other,
    }
}

/// Parses and checks every frame. Runs on the submit pool.
pub(super) fn check_sequence(
    scene_dir: &Path,
    request: &SequenceRequest,
    uploaded: &HashSet<String>,
    config: &FarmConfig,
    wanted: &Wanted,
) -> Result<CheckedSequence, SubmitError> {
    let mut frames = Vec::with_capacity(request.frames.len());
    let mut buckets = Vec::new();
    let mut warnings: Vec<serde_json::Value> = Vec::new();
    let mut size = None;
    let mut estimate: Option<crate::render::budget::Estimate> = None;
    for &frame in &request.frames {
        wanted.check()?;
        let raw = request.pattern.file(frame);
        let file = super::sanitize_asset_path(&raw).map_err(SubmitError::BadRequest)?;
        if !uploaded.contains(&file) {
            return Err(SubmitError::BadFrame {
                frame,
                source: SceneError {
                    file: file.clone(),
                    line: 0,
                    column: 0,
                    message: format!(
                        "{file} was not uploaded (send it as an 'asset' part named {file:?})"
                    ),
                },
            });
        }
        let checked = check_scene(&scene_dir.join(&file), config, wanted)
            .map_err(|e| frame_error(frame, &file, e))?;
        size.get_or_insert((checked.width, checked.height));
        let camera = match &checked.camera {
            Some(c) => Some(
                serde_json::to_string(c)
                    .map_err(|e| SubmitError::Internal(format!("encoding the camera: {e}")))?,
            ),
            None => None,
        };
        if estimate
            .as_ref()
            .is_none_or(|e| checked.estimate.memory_bytes > e.memory_bytes)
        {
            estimate = Some(checked.estimate.clone());
        }
        if let serde_json::Value::Array(list) = checked.warnings {
            for w in list {
                if warnings.len() < MAX_SEQUENCE_WARNINGS && !warnings.contains(&w) {
                    warnings.push(w);
                }
            }
        }
        frames.push(NewFrame {
            frame,
            scene_file: file,
            width: checked.width as i64,
            height: checked.height as i64,
            buckets: checked.buckets.len() as i64,
            camera,
        });
        buckets.extend(checked.buckets.iter().map(|b| NewBucket {
            x: b.x0 as i64,
            y: b.y0 as i64,
            w: b.width as i64,
            h: b.height as i64,
        }));
        if buckets.len() > MAX_SEQUENCE_BUCKETS {
            return Err(SubmitError::OverLimits(format!(
                "the sequence has more than {MAX_SEQUENCE_BUCKETS} buckets by frame {frame}; \
                 send fewer frames or larger buckets"
            )));
        }
    }
    let (width, height) = size.ok_or(SubmitError::BadFrameSpec(FrameSpecError::Empty))?;
    let estimate = estimate.ok_or(SubmitError::BadFrameSpec(FrameSpecError::Empty))?;
    Ok(CheckedSequence {
        first_file: frames[0].scene_file.clone(),
        width,
        height,
        warnings: serde_json::Value::Array(warnings),
        buckets,
        sequence: NewSequence {
            pattern: request.pattern.to_string(),
            spec: request.spec.clone(),
            frames,
        },
        estimate,
    })
}
