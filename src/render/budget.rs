//! The resource budget of a scene: memory and ray work estimated from the
//! parsed description alone, before anything is tessellated, decoded or
//! traced, so a farm can refuse a scene that would take it down.
//!
//! [`estimate`] walks the description once. Its cost is proportional to the
//! number of blocks (plus a streaming scan of `.obj` files and an image
//! header per texture), never to the counts it multiplies; every product is
//! saturating, so an absurd count gives `u64::MAX`, not a wrapped small
//! number. [`check`] compares the estimate with [`Limits`] and names the
//! block that contributes most to the exceeded resource.
//!
//! The per-item byte costs below were measured on this renderer's build
//! (RSS of `sunfarm render` on large tessellations, see the constants); the
//! ray model is Sunflow's shading loop: camera samples per pixel × shading
//! points per camera ray × rays per shading point.
use super::{BuildOptions, RenderError};
use crate::scene::{CausticMap, GiSettings, LightKind, Sampler, Scene, ShaderKind, SourcePos};
use serde::Serialize;

mod files;
mod scene_items;

/// Bytes per triangle of a built mesh at the build's peak: the
/// intersection rows (80 B), the indices (12 B), the BVH with its index
/// table and the builder's temporary copies. Measured: `teapot subdivs
/// 200` (2.56 M triangles, 1.29 M vertices) peaks 775 MB above a tiny
/// scene (`/usr/bin/time -v sunfarm render`), 286 B per triangle once the
/// vertices are taken off.
const TRI_BYTES: u64 = 300;
/// Bytes per mesh vertex: point, normal and uv.
const VERT_BYTES: u64 = 32;
/// A hair segment: its box and its share of the BVH.
const HAIR_SEGMENT_BYTES: u64 = 96;
/// A particle: centre and its share of the BVH.
const PARTICLE_BYTES: u64 = 80;
/// A stored photon (position, normal, direction, power, reflectance) with
/// its kd-tree slot; the emitters' per-chunk lists double it while building.
const PHOTON_BYTES: u64 = 2 * 72;
/// A virtual point light of `gi igi`.
const VPL_BYTES: u64 = 36;
/// One empty VPL set (a `Vec` header).
const VPL_SET_BYTES: u64 = 24;
/// An irradiance-cache record with its octree share.
const IRR_RECORD_BYTES: u64 = 96;
/// Film and output per pixel: the film (16 B), the rendered tiles before
/// they are put on it (16 B) and the encoder's copy (16 B).
const FILM_PIXEL_BYTES: u64 = 48;
/// One sub-pixel sample of a bucket's sampling grid.
const GRID_SAMPLE_BYTES: u64 = 64;
/// Instances, shaders, lights and the like: a flat allowance each.
const SMALL_BLOCK_BYTES: u64 = 1024;

/// What a scene may use. One place for the defaults: [`Limits::for_this_machine`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct Limits {
    pub max_memory_bytes: u64,
    /// Rays traced per pixel, worst case of adaptive sampling.
    pub max_rays_per_pixel: u64,
    /// Rays traced before the first bucket: photons, virtual lights and the
    /// irradiance-cache prepass.
    pub max_build_rays: u64,
    /// Texels of the largest texture (width × height from its header).
    pub max_texture_texels: u64,
}

/// The default rays-per-pixel limit: about ten times the heaviest of the
/// 96 scenes in the repository's tests and Sunflow's examples (93,600 for
/// threeflow.js `materials_all.sc`, worst case of adaptive sampling), far
/// below an endless `gi { type path samples 2000000000 }`.
pub const DEFAULT_MAX_RAYS_PER_PIXEL: u64 = 1_000_000;
/// The default build-rays limit: a few minutes of tracing on two cores;
/// Sunflow's photon examples emit about a million photons.
pub const DEFAULT_MAX_BUILD_RAYS: u64 = 1_000_000_000;
/// The default texture limit: an 8K × 8K image (200 MB when 8-bit). A
/// few-hundred-kilobyte PNG can declare far more; its header is enough to
/// refuse it.
pub const DEFAULT_MAX_TEXTURE_TEXELS: u64 = 8192 * 8192;

/// The most iterations of a `julia` object's distance estimate: its cost
/// per ray step (Sunflow's default is 15, its example uses 8; beyond a few
/// dozen f32 has no precision left to show). Fixed, like the texture size.
pub const MAX_JULIA_ITERATIONS: u32 = 1000;

const GIB: u64 = 1 << 30;

impl Limits {
    /// Half the machine's memory, at least 512 MiB and at most 8 GiB, and
    /// the default ray limits.
    pub fn for_this_machine() -> Limits {
        let half = total_memory_bytes().map_or(4 * GIB, |m| m / 2);
        Limits {
            max_memory_bytes: half.clamp(GIB / 2, 8 * GIB),
            max_rays_per_pixel: DEFAULT_MAX_RAYS_PER_PIXEL,
            max_build_rays: DEFAULT_MAX_BUILD_RAYS,
            max_texture_texels: DEFAULT_MAX_TEXTURE_TEXELS,
        }
    }

    /// What no build may exceed, whatever the caller's limits: more memory
    /// than the machine has (an allocation that would abort the process),
    /// or ray counts that would run for days.
    pub fn impossible() -> Limits {
        Limits {
            max_memory_bytes: total_memory_bytes().unwrap_or(64 * GIB),
            // Time is bounded by the caller's RenderControl (cancel and
            // deadline), not here: only what cannot fit is refused.
            max_rays_per_pixel: u64::MAX,
            max_build_rays: u64::MAX,
            // Textures are bounded by the memory above.
            max_texture_texels: u64::MAX,
        }
    }
}

/// Physical memory from `/proc/meminfo` (Linux); `None` elsewhere.
fn total_memory_bytes() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemTotal:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    kb.checked_mul(1024)
}

/// One contributor to the estimate.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct EstimateItem {
    /// The kind of block: `object`, `light`, `shader`, `modifier`, `gi`,
    /// `photons`, `image`.
    pub block: String,
    pub pos: SourcePos,
    /// What it is, with the numbers that drive the cost, e.g.
    /// `teapot subdivs 100000`.
    pub what: String,
    /// What the memory is for (`triangles`, `texture`, `photons`, ...).
    pub resource: String,
    pub memory_bytes: u64,
    pub rays_per_pixel: u64,
    pub build_rays: u64,
    pub triangles: u64,
    /// Texels, for textures.
    pub texels: u64,
}

/// The estimate for a whole scene.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct Estimate {
    /// Peak memory of building and rendering it.
    pub memory_bytes: u64,
    /// Rays per pixel, worst case of adaptive anti-aliasing.
    pub rays_per_pixel: u64,
    /// Rays traced while building (photons, virtual lights, prepass).
    pub build_rays: u64,
    /// Texels of the largest texture.
    pub largest_texture_texels: u64,
    /// Triangles after tessellation, each geometry once (what
    /// `BuiltScene::triangle_count` will report).
    pub triangles: u64,
    /// The biggest contributors, largest first (at most [`MAX_ITEMS`]).
    pub items: Vec<EstimateItem>,
}

/// How many contributors an [`Estimate`] keeps.
pub const MAX_ITEMS: usize = 8;

/// Which limit a scene exceeds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Resource {
    Memory,
    RaysPerPixel,
    BuildRays,
    TextureTexels,
    /// Iterations of a fractal's distance estimate ([`MAX_JULIA_ITERATIONS`]).
    FractalIterations,
}

/// A scene over its budget. `file`, `line`, `column` locate the block that
/// contributes most (line 0 when it is not tied to a block); `message`
/// names the block and the numbers, e.g. `teapot subdivs 100000: about 202
/// TB of triangles, limit 8.6 GB`.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct BudgetError {
    pub file: String,
    pub line: u32,
    pub column: u32,
    pub block: String,
    pub message: String,
    pub resource: Resource,
    pub estimate: u64,
    pub limit: u64,
}

impl std::fmt::Display for BudgetError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let place = crate::scene::desc::Place {
            file: &self.file,
            line: self.line,
            column: self.column,
        };
        write!(f, "{place}: {}", self.message)
    }
}

impl std::error::Error for BudgetError {}

/// Estimate the resources of `scene` at its own resolution.
pub fn estimate(scene: &Scene) -> Estimate {
    estimate_with(scene, &BuildOptions::default())
}

/// [`estimate`] with the caller's build options (a resolution override).
pub fn estimate_with(scene: &Scene, opts: &BuildOptions) -> Estimate {
    Estimator::new(scene, opts).run()
}

/// Estimate and compare with `limits`.
pub fn check(scene: &Scene, limits: &Limits) -> Result<Estimate, BudgetError> {
    check_with(scene, &BuildOptions::default(), limits)
}

/// [`check`] with the caller's build options.
pub fn check_with(
    scene: &Scene,
    opts: &BuildOptions,
    limits: &Limits,
) -> Result<Estimate, BudgetError> {
    julia_iterations(scene)?;
    let mut est = Estimator::new(scene, opts);
    let e = est.run_all();
    let over = [
        (Resource::Memory, e.memory_bytes, limits.max_memory_bytes),
        (
            Resource::RaysPerPixel,
            e.rays_per_pixel,
            limits.max_rays_per_pixel,
        ),
        (Resource::BuildRays, e.build_rays, limits.max_build_rays),
        (
            Resource::TextureTexels,
            e.largest_texture_texels,
            limits.max_texture_texels,
        ),
    ]
    .into_iter()
    .find(|&(_, v, l)| v > l);
    match over {
        None => Ok(est.finish(e)),
        Some((r, v, l)) => Err(est.error(scene, r, v, l)),
    }
}

/// Every ray step into a `julia` object runs its iterations: refuse counts
/// that would make one ray take seconds.
fn julia_iterations(scene: &Scene) -> Result<(), BudgetError> {
    use crate::scene::GeometryKind;
    for g in &scene.geometries {
        if let GeometryKind::Julia { iterations, .. } = g.kind {
            if iterations > MAX_JULIA_ITERATIONS {
                return Err(BudgetError {
                    file: g.pos.file.clone(),
                    line: g.pos.line,
                    column: g.pos.column,
                    block: "object".into(),
                    message: format!(
                        "julia {:?} iterations {iterations}: at most {MAX_JULIA_ITERATIONS} \
                         (Sunflow's default is 15)",
                        g.name
                    ),
                    resource: Resource::FractalIterations,
                    estimate: iterations.into(),
                    limit: MAX_JULIA_ITERATIONS.into(),
                });
            }
        }
    }
    Ok(())
}

/// The check every build makes, whatever its caller checked: a scene the
/// machine cannot hold (or would trace for days) is refused before any
/// allocation, instead of aborting the process.
pub(crate) fn guard(scene: &Scene, opts: &BuildOptions) -> Result<(), RenderError> {
    check_with(scene, opts, &Limits::impossible())
        .map(drop)
        .map_err(RenderError::Budget)
}

/// An empty `Vec` with room for `n` items, or an error naming `what` when
/// the allocator refuses (instead of the abort of `Vec::with_capacity`).
pub(crate) fn try_vec<T>(n: usize, what: &str) -> Result<Vec<T>, RenderError> {
    let mut v = Vec::new();
    v.try_reserve_exact(n).map_err(|_| {
        RenderError::Invalid(format!(
            "{what}: cannot allocate {} items",
            human_count(n as u64)
        ))
    })?;
    Ok(v)
}

/// `a · b · …` as a `usize`, or an error naming `what` on overflow.
pub(crate) fn checked_count(factors: &[u64], what: &str) -> Result<usize, RenderError> {
    factors
        .iter()
        .try_fold(1u64, |a, &b| a.checked_mul(b))
        .and_then(|n| usize::try_from(n).ok())
        .ok_or_else(|| RenderError::Invalid(format!("{what}: the count overflows")))
}

/// Human size: `540 GB`, `4.3 GB`, `12 MB` (powers of 1000, as disks say).
pub fn human_bytes(b: u64) -> String {
    human(b as f64, &["B", "kB", "MB", "GB", "TB", "PB", "EB"], 1000.0)
}

/// Human count: `2.0 billion`, `350 million`, `12000`.
pub fn human_count(n: u64) -> String {
    if n < 100_000 {
        return n.to_string();
    }
    human(
        n as f64,
        &[
            "",
            "thousand",
            "million",
            "billion",
            "trillion",
            "quadrillion",
            "quintillion",
        ],
        1000.0,
    )
    .replace("  ", " ")
}

fn human(mut v: f64, units: &[&str], step: f64) -> String {
    let mut u = 0;
    while v >= step && u + 1 < units.len() {
        v /= step;
        u += 1;
    }
    let unit = units[u];
    if v < 10.0 && u > 0 {
        format!("{v:.1} {unit}")
    } else {
        format!("{v:.0} {unit}")
    }
    .trim_end()
    .to_string()
}

// ---------------------------------------------------------------------------

fn mul(a: u64, b: u64) -> u64 {
    a.saturating_mul(b)
}

fn add(a: u64, b: u64) -> u64 {
    a.saturating_add(b)
}

fn pow4(e: i32) -> u64 {
    if e <= 0 {
        1
    } else {
        4u64.saturating_pow(e as u32)
    }
}

struct Estimator<'a> {
    scene: &'a Scene,
    width: u64,
    height: u64,
    /// Camera samples per pixel (worst case of adaptive anti-aliasing).
    camera: u64,
    /// Shading points per camera ray along mirror/glass chains.
    chain: u64,
    /// Shadow rays per shading point (all lights).
    light_samples: u64,
    /// Rays per shading point in all.
    per_point: u64,
    items: Vec<EstimateItem>,
    /// Transient decode memory of the largest texture (textures are
    /// decoded one at a time).
    texture_peak: u64,
}

impl<'a> Estimator<'a> {
    fn new(scene: &'a Scene, opts: &BuildOptions) -> Estimator<'a> {
        let (w, h) = opts
            .resolution
            .unwrap_or((scene.image.width, scene.image.height));
        let img = &scene.image;
        let camera = match img.sampler {
            Sampler::Bucket | Sampler::Multipass => {
                mul(pow4(img.aa_max), u64::from(img.samples.max(1)))
            }
            Sampler::Fast | Sampler::Ipr => 1,
        };
        Estimator {
            scene,
            width: u64::from(w),
            height: u64::from(h),
            camera,
            chain: 1,
            light_samples: 0,
            per_point: 1,
            items: Vec::new(),
            texture_peak: 0,
        }
    }

    fn run(mut self) -> Estimate {
        let e = self.run_all();
        self.finish(e)
    }

    fn settings_pos(&self, p: &Option<SourcePos>) -> SourcePos {
        p.clone().unwrap_or_else(|| SourcePos {
            file: self.scene.file.clone(),
            line: 0,
            column: 0,
        })
    }

    /// Rays per pixel of `per_point` rays at every shading point.
    fn per_pixel(&self, per_point: u64) -> u64 {
        mul(mul(self.camera, self.chain), per_point)
    }

    #[allow(clippy::too_many_arguments)]
    fn item(
        &mut self,
        block: &str,
        pos: &SourcePos,
        what: String,
        resource: &str,
        memory_bytes: u64,
        rays_per_pixel: u64,
        build_rays: u64,
        triangles: u64,
    ) {
        self.items.push(EstimateItem {
            block: block.into(),
            pos: pos.clone(),
            what,
            resource: resource.into(),
            memory_bytes,
            rays_per_pixel,
            build_rays,
            triangles,
            texels: 0,
        });
    }

    /// Totals over every item; `self.items` keeps them all until `finish`.
    fn run_all(&mut self) -> Estimate {
        self.light_samples = self.light_sample_count();
        self.chain = self.chain_length();
        self.geometry();
        self.textures();
        self.lights();
        let shader_rays = self.shaders();
        let gi_rays = self.gi_and_photons();
        self.per_point = add(add(add(1, self.light_samples), shader_rays), gi_rays);
        self.image();
        let mut e = Estimate {
            memory_bytes: self.texture_peak,
            rays_per_pixel: self.per_pixel(self.per_point),
            build_rays: 0,
            largest_texture_texels: 0,
            triangles: 0,
            items: Vec::new(),
        };
        for it in &self.items {
            e.memory_bytes = add(e.memory_bytes, it.memory_bytes);
            e.build_rays = add(e.build_rays, it.build_rays);
            e.triangles = add(e.triangles, it.triangles);
            e.largest_texture_texels = e.largest_texture_texels.max(it.texels);
        }
        e
    }

    fn finish(&mut self, mut e: Estimate) -> Estimate {
        let mut items = std::mem::take(&mut self.items);
        items.sort_by_key(|i| std::cmp::Reverse((i.memory_bytes, i.build_rays, i.rays_per_pixel)));
        items.truncate(MAX_ITEMS);
        e.items = items;
        e
    }

    /// The error for resource `r`, naming its biggest contributor.
    fn error(&mut self, scene: &Scene, r: Resource, total: u64, limit: u64) -> BudgetError {
        let key = |i: &EstimateItem| match r {
            Resource::Memory => i.memory_bytes,
            Resource::RaysPerPixel => i.rays_per_pixel,
            Resource::BuildRays => i.build_rays,
            Resource::TextureTexels => i.texels,
            Resource::FractalIterations => 0,
        };
        let fmt = |v: u64| match r {
            Resource::Memory => human_bytes(v),
            _ => human_count(v),
        };
        let top = self.items.iter().max_by_key(|i| key(i)).cloned();
        let (pos, block, message) = match top {
            Some(i) if key(&i) > 0 => {
                let noun = match r {
                    Resource::Memory => format!("of {}", i.resource),
                    Resource::RaysPerPixel => "rays per pixel".into(),
                    Resource::BuildRays => "rays before rendering starts".into(),
                    Resource::TextureTexels => "texels".into(),
                    Resource::FractalIterations => "iterations".into(),
                };
                let whole = if key(&i) >= total / 2 {
                    String::new()
                } else {
                    format!(" (the scene in all: about {})", fmt(total))
                };
                let msg = format!(
                    "{}: about {} {noun}{whole}, limit {}",
                    i.what,
                    fmt(key(&i)),
                    fmt(limit)
                );
                (i.pos, i.block, msg)
            }
            _ => (
                SourcePos {
                    file: scene.file.clone(),
                    line: 0,
                    column: 0,
                },
                "scene".to_string(),
                format!("the scene needs about {}, limit {}", fmt(total), fmt(limit)),
            ),
        };
        BudgetError {
            file: pos.file,
            line: pos.line,
            column: pos.column,
            block,
            message,
            resource: r,
            estimate: total,
            limit,
        }
    }

    fn light_sample_count(&self) -> u64 {
        self.scene
            .lights
            .iter()
            .fold(0, |a, l| add(a, light_samples(&l.kind)))
    }

    fn lights(&mut self) {
        for l in &self.scene.lights {
            let n = light_samples(&l.kind);
            let tris = match &l.kind {
                LightKind::Mesh { triangles, .. } => triangles.len() as u64,
                _ => 0,
            };
            let mem = add(mul(tris, TRI_BYTES + 64), SMALL_BLOCK_BYTES);
            let what = format!("light \"{}\" ({} shadow rays per shading point)", l.name, n);
            let rpp = self.per_pixel(n);
            self.item("light", &l.pos, what, "light triangles", mem, rpp, 0, tris);
        }
    }

    /// Shading points per camera ray: mirrors and glass continue the path
    /// up to the reflection/refraction depths.
    fn chain_length(&self) -> u64 {
        let (mut reflect, mut refract) = (false, false);
        for s in &self.scene.shaders {
            match s.kind {
                ShaderKind::Mirror { .. } | ShaderKind::Shiny { .. } | ShaderKind::Uber { .. } => {
                    reflect = true
                }
                ShaderKind::Glass { .. } => {
                    reflect = true;
                    refract = true;
                }
                _ => {}
            }
        }
        let d = &self.scene.trace_depths;
        let mut n = 1u64;
        if reflect {
            n = add(n, u64::from(d.reflection));
        }
        if refract {
            n = add(n, u64::from(d.refraction));
        }
        n
    }

    /// The worst shader's extra rays per shading point (glossy samples,
    /// each shaded with the lights; ambient-occlusion samples).
    fn shaders(&mut self) -> u64 {
        let lit = add(self.light_samples, 1);
        let mut worst: Option<(u64, usize, String)> = None;
        for (k, s) in self.scene.shaders.iter().enumerate() {
            let (rays, what) = match &s.kind {
                ShaderKind::Phong { samples, .. } => (mul(u64::from(*samples), lit), "phong"),
                ShaderKind::Ward { samples, .. } => (mul(u64::from(*samples), lit), "ward"),
                ShaderKind::Uber { samples, .. } => (mul(u64::from(*samples), lit), "uber"),
                ShaderKind::AmbientOcclusion { samples, .. } => (u64::from(*samples), "amb-occ"),
                _ => continue,
            };
            if worst.as_ref().is_none_or(|w| rays > w.0) {
                let samples = match &s.kind {
                    ShaderKind::Phong { samples, .. }
                    | ShaderKind::Ward { samples, .. }
                    | ShaderKind::Uber { samples, .. }
                    | ShaderKind::AmbientOcclusion { samples, .. } => *samples,
                    _ => 0,
                };
                worst = Some((
                    rays,
                    k,
                    format!("shader \"{}\" ({what} samples {samples})", s.name),
                ));
            }
        }
        let Some((rays, k, what)) = worst else {
            return 0;
        };
        let pos = self.scene.shaders[k].pos.clone();
        let rpp = self.per_pixel(rays);
        self.item("shader", &pos, what, "shader", 0, rpp, 0, 0);
        rays
    }

    /// GI engine and caustic photons: memory, build rays, and the GI rays
    /// per shading point (returned).
    fn gi_and_photons(&mut self) -> u64 {
        let scene = self.scene;
        let pixels = mul(self.width, self.height);
        let diffuse = u64::from(scene.trace_depths.diffuse);
        let bounce = add(diffuse, 1);
        let lit = add(self.light_samples, 1);
        let (what, mem, rays, build) = match &scene.gi {
            GiSettings::None | GiSettings::Fake { .. } => (String::new(), 0, 0, 0),
            GiSettings::Path { samples } => {
                let s = u64::from(*samples);
                let rays = mul(mul(s, diffuse.max(1)), lit);
                (format!("gi path samples {s}"), 0, rays, 0)
            }
            GiSettings::AmbOcc { samples, .. } => {
                let s = u64::from(*samples);
                (format!("gi ambocc samples {s}"), 0, s, 0)
            }
            GiSettings::Igi {
                samples,
                sets,
                bias_samples,
                ..
            } => {
                let (s, k) = (u64::from(*samples), u64::from((*sets).max(1)));
                // Every diffuse photon hit becomes a light; a shading point
                // tests the lights of one set and gathers `bias-samples`.
                let vpls = mul(s, bounce);
                let mem = add(mul(k, VPL_SET_BYTES), mul(mul(k, vpls), VPL_BYTES));
                let rays = add(vpls, mul(u64::from(*bias_samples), lit));
                (
                    format!("gi igi samples {s} sets {k}"),
                    mem,
                    rays,
                    mul(k, vpls),
                )
            }
            GiSettings::IrrCache {
                samples, global, ..
            } => {
                let s = u64::from(*samples);
                // About one record per 16 pixels; each gathers `samples`
                // rays in the prepass, which visits every pixel.
                let records = pixels / 16 + 1;
                let mut mem = mul(records, IRR_RECORD_BYTES);
                let mut build = add(pixels, mul(mul(records, s), lit));
                let mut what = format!("gi irr-cache samples {s}");
                if let Some(g) = global {
                    let e = u64::from(g.emit);
                    mem = add(mem, mul(mul(e, bounce), PHOTON_BYTES));
                    build = add(build, mul(e, bounce));
                    what = format!("{what} global {e}");
                }
                // Between records, lookups; now and then a new record.
                (what, mem, add(s / 16, lit), build)
            }
        };
        if !what.is_empty() {
            let pos = self.settings_pos(&scene.settings_pos.gi);
            let rpp = self.per_pixel(rays);
            self.item(
                "gi",
                &pos,
                what,
                "global illumination data",
                mem,
                rpp,
                build,
                0,
            );
        }
        if scene.photons.caustics == CausticMap::Kd {
            let e = u64::from(scene.photons.emit);
            let pos = self.settings_pos(&scene.settings_pos.photons);
            let what = format!("photons caustics {e}");
            let build = mul(e, add(self.chain, 1));
            self.item(
                "photons",
                &pos,
                what,
                "photons",
                mul(e, PHOTON_BYTES),
                0,
                build,
                0,
            );
        }
        rays
    }

    /// The film and the per-thread bucket sampling grids.
    fn image(&mut self) {
        let scene = self.scene;
        let img = &scene.image;
        let pixels = mul(self.width, self.height);
        let pos = self.settings_pos(&scene.settings_pos.image);
        let what = format!(
            "image {}x{} aa {} {} samples {}",
            self.width, self.height, img.aa_min, img.aa_max, img.samples
        );
        let rpp = self.per_pixel(1);
        self.item(
            "image",
            &pos,
            what,
            "film",
            mul(pixels, FILM_PIXEL_BYTES),
            rpp,
            0,
            0,
        );
        if img.sampler == Sampler::Bucket {
            let size = u64::from(scene.bucket.size.clamp(16, 512));
            let sub = pow4(img.aa_max).isqrt();
            let fs = ((sub as f32) * (img.filter.size() * 0.5 - 0.5))
                .ceil()
                .max(0.0) as u64;
            let side = add(mul(size, sub), 2 * fs);
            let buckets = self
                .width
                .div_ceil(size)
                .saturating_mul(self.height.div_ceil(size));
            let threads = std::thread::available_parallelism().map_or(1, |n| n.get() as u64);
            let grids = mul(mul(side, side), GRID_SAMPLE_BYTES);
            let mem = mul(grids, threads.min(buckets).max(1));
            let pos = self.settings_pos(&scene.settings_pos.bucket);
            let what = format!(
                "bucket {size} with aa {} ({side}x{side} samples per bucket)",
                img.aa_max
            );
            self.item("bucket", &pos, what, "bucket sampling grids", mem, 0, 0, 0);
        }
    }
}

/// Shadow rays per shading point of one light.
fn light_samples(l: &LightKind) -> u64 {
    match l {
        LightKind::Point { .. } | LightKind::Directional { .. } => 1,
        LightKind::Spherical { samples, .. }
        | LightKind::Ibl { samples, .. }
        | LightKind::CornellBox { samples, .. } => u64::from(*samples),
        LightKind::Sunsky { samples, .. } => add(u64::from(*samples), 1),
        // `samples` is per triangle.
        LightKind::Mesh {
            samples, triangles, ..
        } => mul(u64::from(*samples), triangles.len() as u64),
    }
}

#[cfg(test)]
mod tests;
