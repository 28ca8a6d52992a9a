//! Light sources. Each one adds shadow-tested [`LightSample`]s for a shading
//! point, with Sunflow's sampling rules (one sample per area-light triangle
//! after a diffuse bounce, one-sided mesh lights, hemisphere culling).
mod area;
mod cornell;
pub mod ibl;
pub mod sunsky;

pub use area::TriangleLight;
pub use cornell::CornellBox;

use super::data::RenderData;
use super::math::{Onb, Ray, Rgb};
use super::state::{LightSample, ShadingState};
use super::trace::{Ctx, SHADOW_BATCH};
use glam::Vec3;
use std::f32::consts::PI;

pub enum Light {
    /// Radiant intensity power/4π with inverse-square falloff.
    Point {
        pos: Vec3,
        power: Rgb,
    },
    /// A cylindrical beam: lights points whose projection onto the source
    /// plane lies within `radius` of `src`, downstream of it.
    Directional {
        src: Vec3,
        dir: Vec3,
        r2: f32,
        radiance: Rgb,
    },
    /// A visible emitting sphere sampled over its cone of directions.
    Sphere {
        center: Vec3,
        radius: f32,
        radiance: Rgb,
        samples: u32,
    },
    Triangles(TriangleLight),
    Cornell(CornellBox),
    /// Preetham sun (a delta direction) plus the importance-sampled sky.
    SunSky {
        sky: Box<sunsky::SunSky>,
        samples: u32,
    },
    /// Lat-long environment, importance sampled (adaptive or locked sets).
    Ibl {
        ibl: Box<ibl::Ibl>,
        samples: u32,
        low_samples: u32,
    },
}

impl Light {
    /// Adds this light's samples for `st` to `ctx.samples`. Lights that
    /// [`batch`](Light::batches) their shadow rays leave theirs in `batch`,
    /// to be flushed (in order) before any other light adds samples.
    pub fn sample(
        &self,
        rd: &RenderData,
        st: &ShadingState,
        ctx: &mut Ctx,
        batch: &mut ShadowBatch,
    ) {
        let _ = rd;
        if !self.batches() {
            batch.flush(ctx);
        }
        match self {
            Light::Point { pos, power } => {
                let d = *pos - st.p;
                if d.dot(st.n) > 0.0 && d.dot(st.ng) > 0.0 {
                    let ray = Ray::between(st.p, *pos);
                    let tr = ctx.transmission(&ray);
                    if tr != Vec3::ZERO {
                        let scale = 1.0 / (4.0 * PI * pos.distance_squared(st.p));
                        let c = *power * scale * tr;
                        ctx.samples.push(LightSample {
                            dir: ray.d,
                            diffuse: c,
                            specular: c,
                        });
                    }
                }
            }
            Light::Directional {
                src,
                dir,
                r2,
                radiance,
            } => {
                if dir.dot(st.ng) < 0.0 && dir.dot(st.n) < 0.0 {
                    let mut x = st.p - *src;
                    let t = x.dot(*dir);
                    if t >= 0.0 {
                        x -= *dir * t;
                        if x.dot(x) <= *r2 {
                            let target = *src + x;
                            let ray = Ray::between(st.p, target);
                            let tr = ctx.transmission(&ray);
                            if tr != Vec3::ZERO {
                                ctx.samples.push(LightSample {
                                    dir: ray.d,
                                    diffuse: *radiance * tr,
                                    specular: *radiance * tr,
                                });
                            }
                        }
                    }
                }
            }
            Light::Sphere {
                center,
                radius,
                radiance,
                samples,
            } => sphere_samples(*center, *radius, *radiance, *samples, st, ctx, batch),
            Light::Triangles(t) => t.sample(st, ctx),
            Light::Cornell(c) => c.sample(st, ctx),
            Light::SunSky { sky, samples } => {
                let sun = sky.sun_dir();
                let sun_c = sky.sun_radiance();
                if sun_c != Vec3::ZERO && sun.dot(st.ng) > 0.0 && sun.dot(st.n) > 0.0 {
                    push_infinite(st, ctx, sun, sun_c);
                }
                let n = if st.diffuse_depth > 0 { 1 } else { *samples };
                for i in 0..n {
                    if ctx.interrupted() {
                        break;
                    }
                    let u1 = st.random(i, 0, n) as f32;
                    let u2 = st.random(i, 1, n) as f32;
                    let (dir, local, pdf) = sky.sample_dir(u1, u2);
                    if pdf > 0.0 && dir.dot(st.ng) > 0.0 && dir.dot(st.n) > 0.0 {
                        // radiance only for unshadowed samples (it is the costly part)
                        push_infinite_with(st, ctx, dir, || {
                            sky.radiance_local(local) / (n as f32 * pdf)
                        });
                    }
                }
            }
            Light::Ibl {
                ibl,
                samples,
                low_samples,
            } => {
                if ibl.is_locked() {
                    let set = if st.diffuse_depth > 0 {
                        ibl.fixed_low_samples()
                    } else {
                        ibl.fixed_samples()
                    };
                    let inv = 1.0 / set.len().max(1) as f32;
                    for s in set {
                        if ctx.interrupted() {
                            break;
                        }
                        if s.dir.dot(st.ng) > 0.0 && s.dir.dot(st.n) > 0.0 {
                            push_infinite(st, ctx, s.dir, s.weight * inv);
                        }
                    }
                } else {
                    let n = if st.diffuse_depth > 0 {
                        *low_samples
                    } else {
                        *samples
                    };
                    for i in 0..n {
                        if ctx.interrupted() {
                            break;
                        }
                        let u1 = st.random(i, 0, n) as f32;
                        let u2 = st.random(i, 1, n) as f32;
                        let (dir, rad, pdf) = ibl.sample(u1, u2);
                        if pdf > 0.0 && dir.dot(st.ng) > 0.0 && dir.dot(st.n) > 0.0 {
                            push_infinite(st, ctx, dir, rad / (n as f32 * pdf));
                        }
                    }
                }
            }
        }
    }

    /// Whether [`Light::sample`] queues its shadow rays in the batch.
    fn batches(&self) -> bool {
        matches!(self, Light::Sphere { .. })
    }
}

/// A sample toward an infinitely distant source: the shadow ray stops at
/// `f32::MAX` so that the sky itself (hit only by unbounded rays) does not
/// shadow it, as in Sunflow.
fn push_infinite(st: &ShadingState, ctx: &mut Ctx, dir: Vec3, c: Rgb) {
    push_infinite_with(st, ctx, dir, || c);
}

/// [`push_infinite`] with the colour computed only when the ray is not blocked.
#[inline]
fn push_infinite_with(st: &ShadingState, ctx: &mut Ctx, dir: Vec3, c: impl FnOnce() -> Rgb) {
    let mut ray = Ray::new(st.p, dir);
    ray.tmax = f32::MAX;
    let tr = ctx.transmission(&ray);
    if tr != Vec3::ZERO {
        let c = c();
        ctx.samples.push(LightSample {
            dir,
            diffuse: c * tr,
            specular: c * tr,
        });
    }
}

fn sphere_samples(
    center: Vec3,
    radius: f32,
    radiance: Rgb,
    samples: u32,
    st: &ShadingState,
    ctx: &mut Ctx,
    batch: &mut ShadowBatch,
) {
    if samples == 0 {
        return;
    }
    let r2 = radius * radius;
    let wc = center - st.p;
    let l2 = wc.length_squared();
    if l2 <= r2 {
        return;
    }
    let top = wc + st.n * radius;
    if st.n.dot(top) <= 0.0 {
        return;
    }
    let cos_max = (1.0 - r2 / l2).max(0.0).sqrt();
    let basis = Onb::from_w(wc);
    let n = if st.diffuse_depth > 0 { 1 } else { samples };
    let scale = 2.0 * PI * (1.0 - cos_max);
    let c = radiance * (scale / n as f32);
    for i in 0..n {
        if ctx.interrupted() {
            break;
        }
        let rx = st.random(i, 0, n);
        let ry = st.random(i, 1, n);
        let cos_t = (1.0 - rx) * cos_max as f64 + rx;
        let sin_t = (1.0 - cos_t * cos_t).max(0.0).sqrt();
        let phi = ry * 2.0 * std::f64::consts::PI;
        let dir = basis.to_world(Vec3::new(
            (phi.cos() * sin_t) as f32,
            (phi.sin() * sin_t) as f32,
            cos_t as f32,
        ));
        if dir.dot(st.n) <= 0.0 {
            continue;
        }
        let oc = st.p - center;
        let qa = dir.dot(dir) as f64;
        let qb = 2.0 * dir.dot(oc) as f64;
        let qc = oc.dot(oc) as f64 - r2 as f64;
        let Some((t0, _)) = super::geometry::analytic::solve_quadratic(qa, qb, qc) else {
            continue;
        };
        let mut ray = Ray::new(st.p, dir);
        ray.tmax = t0 as f32 - 1e-3;
        batch.push(ctx, ray, c);
    }
}

/// Light samples whose shadow rays are tested together
/// ([`Ctx::transmission_many`]); they reach `ctx.samples` in push order.
/// Each sample belongs to the `owner` current at its push (a shading state
/// of [`prepare_light_samples`]); [`ShadowBatch::range`] gives where an
/// owner's samples landed.
pub struct ShadowBatch {
    rays: [Ray; SHADOW_BATCH],
    colors: [Rgb; SHADOW_BATCH],
    owners: [u8; SHADOW_BATCH],
    len: usize,
    pub owner: u8,
    ranges: [(usize, usize); SHADOW_BATCH],
}

impl ShadowBatch {
    pub fn new() -> ShadowBatch {
        ShadowBatch {
            rays: [Ray::new(Vec3::ZERO, Vec3::Z); SHADOW_BATCH],
            colors: [Vec3::ZERO; SHADOW_BATCH],
            owners: [0; SHADOW_BATCH],
            len: 0,
            owner: 0,
            ranges: [(usize::MAX, usize::MAX); SHADOW_BATCH],
        }
    }

    /// Empty, with no owner's samples placed yet.
    fn reset(&mut self) {
        self.len = 0;
        self.owner = 0;
        self.ranges = [(usize::MAX, usize::MAX); SHADOW_BATCH];
    }

    /// A sample of colour `c` along `ray` (unit direction toward the light).
    #[inline]
    fn push(&mut self, ctx: &mut Ctx, ray: Ray, c: Rgb) {
        if self.len == SHADOW_BATCH {
            self.flush(ctx);
        }
        self.rays[self.len] = ray;
        self.colors[self.len] = c;
        self.owners[self.len] = self.owner;
        self.len += 1;
    }

    pub fn flush(&mut self, ctx: &mut Ctx) {
        let n = std::mem::take(&mut self.len);
        if n == 0 {
            return;
        }
        let mut tr = [Vec3::ZERO; SHADOW_BATCH];
        ctx.transmission_many(&self.rays[..n], &mut tr[..n]);
        for k in 0..n {
            if tr[k] != Vec3::ZERO {
                let (c, tr) = (self.colors[k], tr[k]);
                let at = ctx.samples.len();
                let range = &mut self.ranges[self.owners[k] as usize];
                if range.0 == usize::MAX {
                    range.0 = at;
                }
                range.1 = at + 1;
                ctx.samples.push(LightSample {
                    dir: self.rays[k].d,
                    diffuse: c * tr,
                    specular: c * tr,
                });
            }
        }
    }

    /// Where the samples of `owner` are in `ctx.samples`, once flushed.
    fn range(&self, owner: usize) -> (usize, usize) {
        match self.ranges[owner] {
            (usize::MAX, _) => (0, 0),
            r => r,
        }
    }
}

/// Gathers the light samples of several shading states (up to
/// [`SHADOW_BATCH`]) together, so that their shadow rays are tested in
/// batches; each state then finds them ready in `init_light_samples`. Done
/// only where that gives exactly the samples the shader would gather
/// itself: every light batches its shadow rays, there are no caustic
/// photons, and the state's shader starts with faceforward + light samples.
pub fn prepare_light_samples(states: &mut [Option<ShadingState>], ctx: &mut Ctx) {
    let rd = ctx.rd;
    if rd.gi.caustics.is_some() || !rd.lights.iter().all(Light::batches) {
        return;
    }
    debug_assert!(states.len() <= SHADOW_BATCH);
    let mut batch = ctx.take_shadow_batch();
    batch.reset();
    let mut prepared = 0u32;
    for (k, slot) in states.iter().enumerate() {
        if ctx.interrupted() {
            break;
        }
        let Some(st) = slot else {
            continue;
        };
        let lights_first = st
            .shader
            .is_some_and(|s| rd.shaders[s as usize].samples_lights_first());
        if !lights_first || (ctx.gi.prepass && st.diffuse_depth == 0) {
            continue;
        }
        // The shader's own faceforward moves the point: sample from a copy
        // in the state the shader will be in.
        let mut probe = st.clone();
        probe.faceforward();
        batch.owner = k as u8;
        for light in &rd.lights {
            light.sample(rd, &probe, ctx, &mut batch);
        }
        prepared |= 1 << k;
    }
    batch.flush(ctx);
    for (k, slot) in states.iter_mut().enumerate() {
        if let Some(st) = slot {
            if prepared >> k & 1 != 0 {
                st.ready_samples = Some(batch.range(k));
            }
        }
    }
    ctx.put_shadow_batch(batch);
}

/// Radiance of the lights that are seen as well as sampled.
impl RenderData {
    pub fn sky_radiance(&self, light: u32, dir: Vec3) -> Rgb {
        match &self.lights[light as usize] {
            Light::SunSky { sky, .. } => sky.sky_radiance(dir),
            Light::Ibl { ibl, .. } => ibl.radiance(dir),
            _ => Vec3::ZERO,
        }
    }

    pub fn cornell_radiance(&self, light: u32, st: &mut ShadingState, ctx: &mut Ctx) -> Rgb {
        match &self.lights[light as usize] {
            Light::Cornell(cb) => cb.radiance(st, ctx),
            _ => Vec3::ZERO,
        }
    }
}
