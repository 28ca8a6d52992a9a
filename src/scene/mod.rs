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
//!
//! Layout: [`lexer`] (Sunflow's tokenizer), `num` (Java number syntax),
//! `color` (colour spaces), [`paths`] (sandbox), `parser` (shared state, the
//! top-level loop, includes), one file per block family (`settings`, `camera`,
//! `shader`, `object`, `light`), `values` (colours, matrices, arrays), `sca`
//! (the `.sca` format), and [`desc`] (the description types).
use std::path::Path;

mod camera;
pub mod color;
pub mod desc;
mod desc_settings;
pub mod lexer;
mod light;
mod num;
mod object;
mod parser;
pub mod paths;
mod sca;
mod sca_params;
mod sca_plugins;
mod settings;
mod shader;
mod values;

pub use camera::look_at;
pub use desc::*;
pub use parser::{parse_file_with, parse_in_root, parse_source, ParseOptions, MAX_INCLUDE_DEPTH};

/// A fatal problem: the scene is not rendered. `file` is relative to the
/// scene root; `line` and `column` are 1-based (0 when not tied to a place).
/// Shown as `file:line:column: message`, or `file: message` at line 0.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize)]
pub struct SceneError {
    pub file: String,
    pub line: u32,
    pub column: u32,
    pub message: String,
}

impl std::fmt::Display for SceneError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let place = desc::Place {
            file: &self.file,
            line: self.line,
            column: self.column,
        };
        write!(f, "{place}: {}", self.message)
    }
}

impl std::error::Error for SceneError {}

/// Parse a scene file (`.sc` or `.sca`); its folder is the sandbox root and
/// every referenced file must exist.
pub fn parse_file(path: &Path) -> Result<Scene, SceneError> {
    parse_file_with(path, &ParseOptions::default())
}
