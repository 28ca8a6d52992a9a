//! Ray tracing core: a [`Scene`](crate::scene) description is built into render
//! objects (BVHs, lights, shaders), then rendered bucket by bucket.
//!
//! Contract used by `farm` and `cli` (keep these stable):
//! - `pub fn build(scene: &Scene, opts: &BuildOptions) -> Result<BuiltScene, RenderError>`
//!   (`BuildOptions` carries an optional resolution override).
//! - `BuiltScene::width()`, `height()`, `buckets() -> &[BucketRect]` in the scene's
//!   bucket order, and `render_bucket(&self, index: usize) -> Tile`: pure and
//!   deterministic (same scene + index → same pixels), no global state, `Sync`.
//! - `Tile { rect: BucketRect, pixels: Vec<[f32; 4]>, stats: BucketStats { rays, .. } }`:
//!   linear RGBA, colour premultiplied by alpha as Sunflow's film stores it.
//! - `Film` assembles tiles into a full image that `image_io` writes as EXR/PNG/HDR.

pub mod filter;
pub mod sampler;
pub mod textures;
