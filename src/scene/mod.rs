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
