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
//!   `pixels` is row-major within the rect, row 0 at the top.
//! - `Film` assembles tiles into a full image that `image_io` writes as EXR/PNG/HDR.
//!
//! Example (what `sunfarm render` does):
//! ```no_run
//! # use sunfarm::render::{build, BuildOptions, Film};
//! # let scene: sunfarm::scene::Scene = unimplemented!();
//! let built = build(&scene, &BuildOptions::default()).unwrap();
//! let mut film = Film::new(built.width(), built.height());
//! for k in 0..built.buckets().len() {
//!     film.put(&built.render_bucket(k));
//! }
//! ```
//!
//! Reading order, bottom up: `math`, `sampler`, `filter` and `textures` know
//! nothing of scenes; `geometry` (shapes, instances, BVHs), `camera` and
//! `tile`/`film` sit on them; `data` is the built scene a bucket reads, and
//! `build` makes it from the description (only `mod.rs` imports `build`).
//! `bucket` drives one bucket's samples through `trace`.
//!
//! The one import circle left is Sunflow's shading recursion, which is
//! its design, not an accident: `trace` finds a hit and calls the shader
//! (`shaders`), which asks `lights` for samples and `gi` for indirect light,
//! and all three trace further rays through `trace` again, each step
//! carrying the hit point's `state`. Those five modules (`trace`, `state`,
//! `shaders`, `lights`, `gi`), with `data` that holds the lights and
//! shaders and that they all read, import each other; nothing outside them
//! is in a circle.

mod bucket;
pub mod budget;
mod build;
mod camera;
pub mod control;
mod data;
mod distribution;
mod film;
pub(crate) mod filter;
mod geometry;
mod gi;
mod lights;
mod math;
pub(crate) mod sampler;
mod shaders;
mod state;
pub mod textures;
mod tile;
mod trace;

pub use build::{bucket_layout, build, build_with};
pub use control::{Interrupted, RenderControl};
pub use film::Film;
pub use tile::{BucketRect, BucketStats, Tile};

use crate::scene::Scene;
use std::time::Duration;

/// Options that a caller may impose on top of the scene file.
#[derive(Clone, Debug, Default)]
pub struct BuildOptions {
    /// Replaces the scene's `image { resolution }`. The camera is unchanged,
    /// as in Sunflow, so another aspect ratio stretches the picture
    /// (`sunfarm render --resolution` warns about that).
    pub resolution: Option<(u32, u32)>,
}

/// Why a scene cannot be rendered.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error("scene has no camera")]
    NoCamera,
    #[error("{0}")]
    Unsupported(String),
    /// A referenced file that cannot be read or decoded; `named_at` is
    /// the scene line that names it.
    #[error("{}", asset_message(.path, .named_at.as_ref(), .message))]
    Asset {
        path: String,
        named_at: Option<crate::scene::SourcePos>,
        message: String,
    },
    #[error("invalid scene: {0}")]
    Invalid(String),
    /// Over the resource budget ([`budget`]): more memory or rays than
    /// the limits allow.
    #[error("{0}")]
    Budget(#[from] budget::BudgetError),
    /// The build was canceled or ran out of time ([`RenderControl`]).
    #[error("build stopped: {0}")]
    Interrupted(#[from] Interrupted),
}

/// `scene.sc:12:5: cannot load tex/a.png: ...`, or without the place when
/// no line names the file.
fn asset_message(path: &str, named_at: Option<&crate::scene::SourcePos>, message: &str) -> String {
    match named_at {
        Some(p) => {
            let place = crate::scene::Place {
                file: &p.file,
                line: p.line,
                column: p.column,
            };
            format!("{place}: cannot load {path}: {message}")
        }
        None => format!("cannot load {path}: {message}"),
    }
}

/// A scene ready to render: geometry with acceleration structures, lights,
/// shaders, camera, sampler settings and the bucket sequence.
pub struct BuiltScene {
    pub(crate) data: data::RenderData,
    buckets: Vec<BucketRect>,
    /// Time spent building (tessellation, texture loading, BVHs).
    pub build_time: Duration,
}

impl BuiltScene {
    pub fn width(&self) -> u32 {
        self.data.width
    }
    pub fn height(&self) -> u32 {
        self.data.height
    }
    /// Buckets in the scene's `bucket` order.
    pub fn buckets(&self) -> &[BucketRect] {
        &self.buckets
    }
    /// Render bucket `index` of [`buckets`](Self::buckets). Pure and
    /// deterministic; safe to call from many threads at once.
    pub fn render_bucket(&self, index: usize) -> Tile {
        self.render_bucket_with(index, &RenderControl::none())
            .expect("a never-stopping control does not interrupt")
    }
    /// [`render_bucket`](Self::render_bucket) that gives up (within one
    /// tile of work) once `control` is canceled or past its deadline.
    pub fn render_bucket_with(
        &self,
        index: usize,
        control: &RenderControl,
    ) -> Result<Tile, Interrupted> {
        bucket::render_bucket(&self.data, self.buckets[index], control)
    }
    /// Render every bucket with rayon on the current thread pool.
    pub fn render_all(&self) -> (Film, BucketStats) {
        self.render_all_with(|| {})
    }
    /// [`render_all`](Self::render_all), calling `bucket_done` after each
    /// bucket (from the thread that rendered it): progress bars.
    pub fn render_all_with(&self, bucket_done: impl Fn() + Sync) -> (Film, BucketStats) {
        use rayon::prelude::*;
        let tiles: Vec<Tile> = (0..self.buckets.len())
            .into_par_iter()
            // One bucket per job: bucket costs vary a lot (sky against
            // glossy spheres), and a thread that runs out of work can
            // only steal whole jobs.
            .with_max_len(1)
            .map(|k| {
                let tile = self.render_bucket(k);
                bucket_done();
                tile
            })
            .collect();
        let mut film = Film::new(self.width(), self.height());
        let mut stats = BucketStats::default();
        for t in &tiles {
            film.put(t);
            stats += t.stats;
        }
        (film, stats)
    }
    /// Things in the scene this build does not render (or renders
    /// differently), one line each; callers should show them.
    pub fn warnings(&self) -> &[String] {
        &self.data.warnings
    }
    /// Trace one camera ray through each pixel centre of rows `y0..y1`,
    /// closest hit only (no shading): the primary-ray throughput measure of
    /// the benchmarks. Returns (rays, hits).
    pub fn trace_camera_rays(&self, y0: u32, y1: u32) -> (u64, u64) {
        let d = &self.data;
        let mut ctx = trace::Ctx::new(d);
        let (mut rays, mut hits) = (0u64, 0u64);
        // Tile by tile, as the bucket renderer goes (camera-ray bundles).
        let tile = trace::PRIMARY_TILE as u32;
        let y1 = y1.min(d.height);
        let hf = d.height as f32;
        for ty in (y0..y1).step_by(tile as usize) {
            for tx in (0..d.width).step_by(tile as usize) {
                let (tx1, ty1) = ((tx + tile).min(d.width), (ty + tile).min(y1));
                ctx.bundle_eye_rays([tx as f32, hf - ty1 as f32, tx1 as f32, hf - ty as f32]);
                for y in ty..ty1 {
                    let ry = d.height as f32 - (y as f32 + 0.5);
                    for x in tx..tx1 {
                        let rx = x as f32 + 0.5;
                        if let Some(r) = d.camera.ray(rx, ry, d.width, d.height, 0.5, 0.5, 0.0) {
                            rays += 1;
                            hits += ctx.trace_eye(&r, rx, ry).is_hit() as u64;
                        }
                    }
                }
            }
        }
        (rays, hits)
    }
    /// Number of triangles in the acceleration structures (each geometry once).
    pub fn triangle_count(&self) -> u64 {
        self.data.triangle_count()
    }
    /// What the GI build made (engine, virtual lights, cache records,
    /// photons), one line.
    pub fn gi_summary(&self) -> String {
        gi::summary(&self.data.gi)
    }
}

/// Parse-free entry for tests and tools: build with defaults.
pub fn build_default(scene: &Scene) -> Result<BuiltScene, RenderError> {
    build(scene, &BuildOptions::default())
}
