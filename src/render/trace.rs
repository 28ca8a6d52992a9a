//! Ray tracing with Sunflow's light-server rules: camera rays, mirror /
//! refraction / glossy bounces with their depth limits (no caustic paths
//! after a diffuse bounce), shadow rays, and ray counters.
use super::control::Ticker;
use super::data::RenderData;
use super::geometry::{Hit, MarchScratch, RayBundle, ShadowClass};
use super::lights::ShadowBatch;
use super::math::{Ray, Rgb};
use super::state::{Bounce, LightSample, ShadingState};
use super::{BucketStats, Interrupted, RenderControl};
use glam::{Vec2, Vec3};

/// Per-thread scratch: the scene, the light-sample stack, counters, and
/// the stop check of the work it does.
pub struct Ctx<'a> {
    pub rd: &'a RenderData,
    /// Ticked by every loop whose length comes from the scene (samples,
    /// lights, bounces); once it says stop, they all break out and the
    /// caller must throw the result away ([`Ctx::result`]).
    tick: Ticker<'a>,
    pub samples: Vec<LightSample>,
    pub stats: BucketStats,
    /// The instance that blocked the last shadow ray (a cache hint).
    last_blocker: u32,
    /// An instance shadow rays need not test (a planar light's own surface
    /// while sampling it), or `Hit::NONE_INST`.
    pub skip_instance: u32,
    /// GI scratch: the bucket's own irradiance records, photon queries.
    pub gi: super::gi::GiScratch<'a>,
    /// Scene time of the current camera sample (moving instances); every
    /// ray spawned from it sees the scene at that time.
    pub time: f32,
    /// Buffers of the batched ray queries.
    march: MarchScratch,
    /// Kept between shading points so it is not rebuilt for each.
    shadow_batch: Option<Box<ShadowBatch>>,
    /// Whether area-light shadow rays may go through [`RayBundle`]s
    /// (opaque scene without moving or ray-marched instances).
    bundles: bool,
    bundle: RayBundle,
    /// Camera-ray bundles (static pinhole cameras only).
    primary: Option<Box<PrimaryBundle>>,
}

/// Camera rays are bundled per tile of about this many pixels square.
pub const PRIMARY_TILE: f32 = 8.0;

/// The camera-ray bundle of one raster tile (see [`Ctx::trace_eye`]).
struct PrimaryBundle {
    /// Depth beyond every bounded instance.
    far: f32,
    /// The raster rectangle (x0, y0, x1, y1) the bundle covers; `ok` when
    /// it was prepared.
    rect: [f32; 4],
    ok: bool,
    bundle: RayBundle,
}

/// What a camera sample saw, for the adaptive sampler.
#[derive(Clone, Copy, Debug)]
pub struct EyeSample {
    pub color: Rgb,
    pub alpha: f32,
    pub inst: u32,
    pub shader: u32,
    pub normal: Option<Vec3>,
}

pub const NO_ID: u32 = u32::MAX;

/// Rays per batched shadow query ([`Ctx::transmission_many`]).
pub const SHADOW_BATCH: usize = 16;

impl<'a> Ctx<'a> {
    pub fn new(rd: &'a RenderData) -> Ctx<'a> {
        Ctx::with_control(rd, RenderControl::never())
    }

    /// A context whose loops stop once `control` is canceled or past its
    /// deadline.
    pub fn with_control(rd: &'a RenderData, control: &'a RenderControl) -> Ctx<'a> {
        Ctx {
            rd,
            tick: Ticker::new(control),
            samples: Vec::with_capacity(256),
            stats: BucketStats::default(),
            last_blocker: Hit::NONE_INST,
            skip_instance: Hit::NONE_INST,
            gi: Default::default(),
            time: 0.0,
            march: MarchScratch::default(),
            shadow_batch: None,
            bundles: !rd.has_transparency && rd.world.bundles_rays(),
            bundle: RayBundle::default(),
            primary: Self::primary_bundle(rd),
        }
    }

    /// True once the work must stop: loops call it per iteration and break
    /// (cheap: a decrement, and a real check every few dozen calls).
    #[inline(always)]
    pub fn interrupted(&mut self) -> bool {
        self.tick.tick()
    }

    /// A real stop check now (per camera tile).
    pub fn check_now(&mut self) -> Result<(), Interrupted> {
        self.tick.check_now()
    }

    /// `Err` when the work was cut short: what was computed is partial.
    pub fn result(&self) -> Result<(), Interrupted> {
        self.tick.result()
    }

    fn primary_bundle(rd: &RenderData) -> Option<Box<PrimaryBundle>> {
        if !rd.world.bundles_rays() {
            return None;
        }
        let bounds = rd.world.bounds()?;
        let eye = glam::Vec3A::from(rd.camera.pinhole_eye()?);
        // Farther from the eye than any point of the bounds.
        let r = (bounds.center() - eye).length() + 0.5 * bounds.diagonal().length();
        // Camera directions have unit depth, so this depth lies beyond
        // every point of the bounds.
        Some(Box::new(PrimaryBundle {
            far: 2.0 * r + 1.0,
            rect: [f32::NAN; 4],
            ok: false,
            bundle: RayBundle::default(),
        }))
    }

    /// Prepare the shadow bundle for rays from `apex` to points of the
    /// world-space convex polygon `base` (see [`RayBundle`]); false when
    /// such rays must use [`Ctx::transmission`] instead.
    pub fn begin_bundle(&mut self, apex: Vec3, base: &[Vec3]) -> bool {
        self.bundles
            && self
                .rd
                .world
                .bundle_begin(apex, base, self.skip_instance, &mut self.bundle)
    }

    /// [`Ctx::transmission`] of a ray of the bundle prepared last by a
    /// successful [`Ctx::begin_bundle`]: the same answer.
    #[inline]
    pub fn bundle_transmission(&mut self, ray: &Ray) -> Rgb {
        self.stats.rays += 1;
        self.stats.shadow_rays += 1;
        if self.rd.world.bundle_occluded(ray, &self.bundle, self.time) {
            Vec3::ZERO
        } else {
            Vec3::ONE
        }
    }

    /// Bundle the camera rays through the raster rectangle (x0, y0, x1,
    /// y1) (camera raster coordinates, y up): [`Ctx::trace_eye`] then
    /// traces rays inside it through one bundle (see [`RayBundle`]).
    /// A no-op unless the camera and scene allow bundles.
    pub fn bundle_eye_rays(&mut self, rect: [f32; 4]) {
        let rd = self.rd;
        if let Some(p) = &mut self.primary {
            p.rect = rect;
            p.ok = rd
                .camera
                .pinhole_cone(
                    (rect[0], rect[1], rect[2], rect[3]),
                    rd.width,
                    rd.height,
                    p.far,
                )
                .is_some_and(|(eye, base)| {
                    rd.world.bundle_begin_primary(eye, &base, &mut p.bundle)
                });
        }
    }

    /// [`Ctx::trace`] of the camera ray through raster position (rx, ry):
    /// through the bundle of [`Ctx::bundle_eye_rays`] when it covers that
    /// position (the same hit), else on its own.
    pub fn trace_eye(&mut self, ray: &Ray, rx: f32, ry: f32) -> Hit {
        if let Some(p) = &self.primary {
            let [x0, y0, x1, y1] = p.rect;
            if p.ok && rx >= x0 && rx <= x1 && ry >= y0 && ry <= y1 {
                self.stats.rays += 1;
                return self.rd.world.bundle_trace(ray, &p.bundle, self.time);
            }
        }
        self.trace(ray)
    }

    #[inline]
    pub fn trace(&mut self, ray: &Ray) -> Hit {
        self.stats.rays += 1;
        self.rd.world.trace_at(ray, self.time)
    }

    /// Shadow test: true when something blocks the ray.
    #[inline]
    pub fn occluded(&mut self, ray: &Ray) -> bool {
        self.stats.rays += 1;
        self.stats.shadow_rays += 1;
        self.rd
            .world
            .occluded(ray, &mut self.last_blocker, self.skip_instance, self.time)
    }

    /// The shadow-ray batch for light sampling (see [`ShadowBatch`]); give
    /// it back with [`Ctx::put_shadow_batch`].
    pub fn take_shadow_batch(&mut self) -> Box<ShadowBatch> {
        self.shadow_batch
            .take()
            .unwrap_or_else(|| Box::new(ShadowBatch::new()))
    }

    pub fn put_shadow_batch(&mut self, batch: Box<ShadowBatch>) {
        self.shadow_batch = Some(batch);
    }

    /// [`Ctx::trace`] of several rays at once (faster against ray-marched
    /// shapes; the same hits).
    pub fn trace_many(&mut self, rays: &[Ray], hits: &mut [Hit]) {
        self.stats.rays += rays.len() as u64;
        self.rd
            .world
            .trace_many(rays, self.time, hits, &mut self.march);
    }

    /// [`Ctx::transmission`] of several rays at once: `tr[k]` for `rays[k]`.
    pub fn transmission_many(&mut self, rays: &[Ray], tr: &mut [Rgb]) {
        if self.rd.has_transparency {
            for (r, t) in rays.iter().zip(tr.iter_mut()) {
                *t = self.transmission(r);
            }
            return;
        }
        let n = rays.len();
        self.stats.rays += n as u64;
        self.stats.shadow_rays += n as u64;
        let mut blocked = [false; SHADOW_BATCH];
        for (rays, tr) in rays.chunks(SHADOW_BATCH).zip(tr.chunks_mut(SHADOW_BATCH)) {
            let blocked = &mut blocked[..rays.len()];
            self.rd.world.occluded_many(
                rays,
                &mut self.last_blocker,
                self.skip_instance,
                self.time,
                blocked,
                &mut self.march,
            );
            for (t, &b) in tr.iter_mut().zip(blocked.iter()) {
                *t = if b { Vec3::ZERO } else { Vec3::ONE };
            }
        }
    }

    /// Fraction of light passing along a shadow ray: 1 when nothing blocks
    /// it, 0 behind an opaque surface, and in between through see-through
    /// surfaces.
    #[inline]
    pub fn transmission(&mut self, ray: &Ray) -> Rgb {
        if !self.rd.has_transparency {
            return if self.occluded(ray) {
                Vec3::ZERO
            } else {
                Vec3::ONE
            };
        }
        // Any opaque blocker makes the whole ray opaque (the reference's
        // blend chain ends at it with opacity 1), so only rays blocked by
        // see-through surfaces alone need the chain.
        self.stats.rays += 1;
        self.stats.shadow_rays += 1;
        let w = &self.rd.world;
        let (hint, skip, time) = (&mut self.last_blocker, self.skip_instance, self.time);
        match w.shadow_class(ray, hint, skip, time) {
            ShadowClass::Opaque => Vec3::ZERO,
            ShadowClass::Clear => Vec3::ONE,
            ShadowClass::SeeThrough => Vec3::ONE - self.shadow_opacity(*ray, 0),
        }
    }

    /// Opacity along a shadow ray with see-through surfaces, as the
    /// reference Sunflow build (0.07.2 svn396) computes it: at a hit whose
    /// shader lets light through, blend its opacity with the opacity of the
    /// rest of the ray (restarted at the hit distance, up to 4 surfaces; the
    /// fifth counts as opaque). Restarting at the hit distance can find the
    /// same sphere surface again when the distance rounds down in `f32`, so
    /// shadows of glass spheres are speckled exactly as in the reference.
    /// Called only for rays with no opaque blocker, so each step searches
    /// the see-through instances alone.
    fn shadow_opacity(&mut self, ray: Ray, depth: u32) -> Rgb {
        self.stats.rays += 1;
        self.stats.shadow_rays += 1;
        let rd = self.rd;
        let max_t = ray.tmax;
        let hit = rd.world.trace_see_through(&ray, self.time);
        if !hit.is_hit() {
            return Vec3::ZERO;
        }
        let inst = &rd.world.instances[hit.inst as usize];
        let first = inst.shader(0);
        if first.is_none_or(|s| rd.shaders[s as usize].is_opaque()) || depth >= 4 {
            return Vec3::ONE;
        }
        // Only the hit surface's shader matters here (its face slot).
        let slot = rd.world.shader_slot(&hit);
        let Some(sh) = rd.override_shader.or(inst.shader(slot)) else {
            return Vec3::ONE;
        };
        let shader = &rd.shaders[sh as usize];
        if shader.is_opaque() {
            return Vec3::ONE;
        }
        let op = shader.opacity();
        if op == Vec3::ONE {
            return op;
        }
        let mut next = Ray::new(ray.o, ray.d.normalize());
        next.tmin = hit.t;
        next.tmax = max_t;
        // (`next` keeps the origin and tmax, so it equals `ray` when these do.)
        if next.d == ray.d && next.tmin == ray.tmin {
            // The restart is this very ray again (the hit distance rounded
            // down to its own tmin): every deeper step finds the same
            // surface until the depth limit, so fold those steps without
            // tracing them.
            let mut rest = Vec3::ONE;
            for _ in depth + 1..4 {
                rest = op + (Vec3::ONE - op) * rest;
            }
            return op + (Vec3::ONE - op) * rest;
        }
        op + (Vec3::ONE - op) * self.shadow_opacity(next, depth + 1)
    }

    /// Radiance along a camera ray through raster (rx, ry).
    pub fn eye(&mut self, rx: f32, ry: f32, lens: (f64, f64), time: f64, qi: u32) -> EyeSample {
        let rd = self.rd;
        let miss = EyeSample {
            color: Vec3::ZERO,
            alpha: 0.0,
            inst: NO_ID,
            shader: NO_ID,
            normal: None,
        };
        if self.interrupted() {
            return miss;
        }
        self.stats.eye_rays += 1;
        let t = rd.camera.time(time as f32);
        self.time = t;
        let Some(ray) = rd
            .camera
            .ray(rx, ry, rd.width, rd.height, lens.0, lens.1, t)
        else {
            return miss;
        };
        let hit = self.trace_eye(&ray, rx, ry);
        if !hit.is_hit() {
            return miss;
        }
        let mut st = ShadingState::primary(ray, hit, Vec2::new(rx, ry), qi, 4);
        st.time = t;
        st.prepare(rd);
        let color = self.shade(&mut st);
        EyeSample {
            color,
            alpha: 1.0,
            inst: hit.inst,
            shader: rd.effective_shader(&st).unwrap_or(NO_ID),
            normal: st.has_normal.then_some(st.n),
        }
    }

    /// Run the hit's shader (or the override); no shader gives black.
    pub fn shade(&mut self, st: &mut ShadingState) -> Rgb {
        let mark = self.samples.len();
        let c = match self.rd.effective_shader(st) {
            Some(s) => self.rd.shade(s, st, self),
            None => Vec3::ZERO,
        };
        self.samples.truncate(mark);
        if c.is_finite() {
            c
        } else {
            Vec3::ZERO
        }
    }

    /// A secondary ray from `prev`, shaded where it lands: black when the
    /// trace depth of its kind is used up, and for any specular bounce below
    /// a diffuse one (Sunflow's shaders trace none there).
    pub fn trace_bounce(&mut self, prev: &ShadingState, ray: Ray, i: u32, kind: Bounce) -> Rgb {
        if self.interrupted() {
            return Vec3::ZERO;
        }
        if !prev.may_bounce(kind, &self.rd.depths) || prev.diffuse_depth > 0 {
            return Vec3::ZERO;
        }
        let hit = self.trace(&ray);
        if !hit.is_hit() {
            return Vec3::ZERO;
        }
        let mut st = prev.bounce(kind, ray, hit, i);
        st.prepare(self.rd);
        self.shade(&mut st)
    }

    pub fn trace_reflection(&mut self, prev: &ShadingState, ray: Ray, i: u32) -> Rgb {
        self.trace_bounce(prev, ray, i, Bounce::Reflection)
    }

    pub fn trace_refraction(&mut self, prev: &ShadingState, ray: Ray, i: u32) -> Rgb {
        self.trace_bounce(prev, ray, i, Bounce::Refraction)
    }

    pub fn trace_glossy(&mut self, prev: &ShadingState, ray: Ray, i: u32) -> Rgb {
        self.trace_bounce(prev, ray, i, Bounce::Glossy)
    }
}

/// Shader dispatch: the step of the shading recursion that leaves `trace`.
impl RenderData {
    #[inline]
    pub fn effective_shader(&self, st: &ShadingState) -> Option<u32> {
        self.override_shader.or(st.shader)
    }

    #[inline]
    pub fn shade(&self, s: u32, st: &mut ShadingState, ctx: &mut Ctx) -> Rgb {
        self.shaders[s as usize].radiance(st, ctx)
    }
}
