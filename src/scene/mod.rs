//! Scene language: bytes of `.sc`/`.sca` files → a typed, validated [`Scene`]
//! description. Nothing downstream ever sees raw tokens.
//!
//! Contract used by `render`, `farm`, `api` and `cli` (keep these stable):
//! - `pub fn parse_file(path: &Path) -> Result<Scene, SceneError>` — the scene's
//!   folder is the sandbox root for includes, textures and meshes.
//! - `pub struct SceneError { file: String, line: u32, column: u32, message: String }`
//!   with `Display` as `file:line:col: message`.
//! - `Scene` derives `Serialize`; `scene.image` (resolution, aa, samples, contrast,
//!   filter, jitter, ...), `scene.bucket` (size, order), `scene.warnings`, and the
//!   list of files the scene referenced (for uploads and `submit`).
use std::path::Path;

pub mod desc;

pub use desc::*;

/// A fatal problem: the scene is not rendered. `file` is relative to the
/// scene root; `line` and `column` are 1-based (0 when not tied to a place).
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error, serde::Serialize)]
#[error("{file}:{line}:{column}: {message}")]
pub struct SceneError {
    pub file: String,
    pub line: u32,
    pub column: u32,
    pub message: String,
}

/// Parse a scene file (`.sc` or `.sca`); its folder is the sandbox root.
pub fn parse_file(path: &Path) -> Result<Scene, SceneError> {
    // Parser lands in the next commits; the description types are final.
    Err(SceneError {
        file: path.display().to_string(),
        line: 0,
        column: 0,
        message: "scene parser not built yet".into(),
    })
}
