//! The messages between a farm process and its render process: one JSON
//! object per line, requests on the child's stdin, replies on its stdout.
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// Parent → render process.
#[derive(Debug, Serialize, Deserialize)]
#[serde(tag = "op", rename_all = "snake_case")]
pub enum Request {
    /// Render bucket `bucket` of the job's scene and write its tile to
    /// `tile` (fsynced), building the scene first if this process has not.
    Render {
        id: u64,
        job: String,
        scene: PathBuf,
        buckets_total: u64,
        bucket: u64,
        /// A sequence's bucket: the frame whose scene `scene` is (built and
        /// cached per frame), and the bucket's index in it; `bucket` is then
        /// the job-wide index, used in messages.
        #[serde(default)]
        frame: Option<i64>,
        #[serde(default)]
        frame_bucket: Option<u64>,
        tile: PathBuf,
        /// The bucket's time limit.
        limit_ms: u64,
        /// Test hook: panic instead of rendering.
        #[serde(default)]
        inject_panic: bool,
        /// Test hook: abort the whole process (as a failed allocation does).
        #[serde(default)]
        inject_abort: bool,
    },
    /// Stop the job's renders and builds at their next check; forget it.
    Cancel { job: String },
    /// Free the job's built scene (it ended); renders in flight finish.
    Forget { job: String },
}

/// Render process → parent.
#[derive(Debug, Serialize, Deserialize)]
#[serde(tag = "op", rename_all = "snake_case")]
pub enum Reply {
    /// The tile is written.
    Done { id: u64, rays: u64, millis: u64 },
    /// The render failed (panic, time limit): counts toward the retries.
    Failed { id: u64, message: String },
    /// The scene cannot be built (or broke its budget): retrying cannot help.
    BuildFailed { id: u64, message: String },
    /// Writing the tile failed (disk full, no file descriptors): not the
    /// scene's fault.
    Io { id: u64, message: String },
    /// Stopped by a cancel.
    Canceled { id: u64 },
    /// The process started building a job's scene (crash attribution).
    Building { job: String },
    /// The build of a job's scene ended; `warnings` are the renderer's
    /// (features it skipped or replaced), with scene-relative paths.
    Built {
        job: String,
        #[serde(default)]
        warnings: Vec<String>,
    },
}
