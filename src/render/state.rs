//! The shading state at one ray hit, following Sunflow's `ShadingState`:
//! world-space point and frame, trace depths, QMC coordinates, and the light
//! samples gathered for it. Lighting helpers (`diffuse`, `specular_phong`,
//! `occlusion`) live here so every shader integrates lights the same way.
use super::data::{Depths, Modifier, RenderData};
use super::geometry::Hit;
use super::math::{Onb, Ray, Rgb};
use super::sampler as qmc;
use super::shaders::Shader;
use super::textures;
use super::trace::Ctx;
use glam::Mat3;
use glam::{Vec2, Vec3};
use std::f32::consts::PI;

/// One direct-lighting sample that passed its shadow test.
#[derive(Clone, Copy, Debug)]
pub struct LightSample {
    /// Unit direction toward the light.
    pub dir: Vec3,
    pub diffuse: Rgb,
    pub specular: Rgb,
}

/// The kinds of secondary ray that shaders and photons follow; each counts
/// against one of the scene's trace depths (`Depths`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Bounce {
    Diffuse,
    Reflection,
    Refraction,
    Glossy,
}

#[derive(Clone)]
pub struct ShadingState {
    pub p: Vec3,
    pub n: Vec3,
    pub ng: Vec3,
    pub uv: Vec2,
    pub basis: Onb,
    /// The ray that hit, with `tmax` = hit distance.
    pub ray: Ray,
    pub hit: Hit,
    /// Whether the primitive has a surface frame (the infinite ones do not).
    pub has_normal: bool,
    pub shader: Option<u32>,
    pub modifier: Option<u32>,
    pub diffuse_depth: u32,
    pub reflection_depth: u32,
    pub refraction_depth: u32,
    pub include_lights: bool,
    pub include_specular: bool,
    pub behind: bool,
    pub cos_nd: f32,
    bias: f32,
    /// QMC instance number and dimension.
    pub qi: u32,
    pub qd: u32,
    q0: f64,
    q1: f64,
    /// Range of this state's samples in `Ctx::samples`.
    pub samples: (usize, usize),
    /// Light samples gathered ahead (see `lights::prepare_light_samples`):
    /// `init_light_samples` takes these instead of sampling again.
    pub ready_samples: Option<(usize, usize)>,
    /// Raster position of the camera sample this state descends from.
    pub raster: Vec2,
    /// Scene time (motion blur), inherited by every bounce.
    pub time: f32,
}

impl ShadingState {
    /// A primary (camera) hit.
    pub fn primary(ray: Ray, hit: Hit, raster: Vec2, qi: u32, qd: u32) -> ShadingState {
        ShadingState::make(None, ray, hit, raster, qi, qd)
    }

    fn make(
        prev: Option<&ShadingState>,
        ray: Ray,
        hit: Hit,
        raster: Vec2,
        qi: u32,
        qd: u32,
    ) -> ShadingState {
        let (dd, rd, fd, qi, qd) = match prev {
            Some(p) => (
                p.diffuse_depth,
                p.reflection_depth,
                p.refraction_depth,
                qi.wrapping_add(p.qi),
                qd + p.qd,
            ),
            None => (0, 0, 0, qi, qd),
        };
        let mut r = ray;
        r.tmax = hit.t;
        ShadingState {
            p: Vec3::ZERO,
            n: Vec3::ZERO,
            ng: Vec3::ZERO,
            uv: Vec2::ZERO,
            basis: Onb::from_w(Vec3::Z),
            ray: r,
            hit,
            has_normal: false,
            shader: None,
            modifier: None,
            diffuse_depth: dd,
            reflection_depth: rd,
            refraction_depth: fd,
            include_lights: true,
            include_specular: true,
            behind: false,
            cos_nd: f32::NAN,
            bias: 0.001,
            qi,
            qd,
            q0: qmc::halton(qd as usize, qi),
            q1: qmc::halton(qd as usize + 1, qi),
            samples: (0, 0),
            ready_samples: None,
            raster,
            time: prev.map_or(0.0, |p| p.time),
        }
    }

    /// Whether the trace depths allow one more bounce of `kind` from here.
    pub fn may_bounce(&self, kind: Bounce, depths: &Depths) -> bool {
        match kind {
            Bounce::Diffuse => self.diffuse_depth < depths.diffuse,
            Bounce::Reflection | Bounce::Glossy => self.reflection_depth < depths.reflection,
            Bounce::Refraction => self.refraction_depth < depths.refraction,
        }
    }

    /// The state of a bounce of `kind` along `ray` to `hit`.
    pub fn bounce(&self, kind: Bounce, ray: Ray, hit: Hit, i: u32) -> ShadingState {
        match kind {
            Bounce::Diffuse => self.diffuse_bounce(ray, hit, i),
            Bounce::Reflection => self.reflection_bounce(ray, hit, i),
            Bounce::Refraction => self.refraction_bounce(ray, hit, i),
            Bounce::Glossy => self.glossy_bounce(ray, hit, i),
        }
    }

    pub fn reflection_bounce(&self, ray: Ray, hit: Hit, i: u32) -> ShadingState {
        let mut s = ShadingState::make(Some(self), ray, hit, self.raster, i, 2);
        s.reflection_depth += 1;
        s
    }
    pub fn refraction_bounce(&self, ray: Ray, hit: Hit, i: u32) -> ShadingState {
        let mut s = ShadingState::make(Some(self), ray, hit, self.raster, i, 2);
        s.refraction_depth += 1;
        s
    }
    /// Glossy bounces do not see emitters (the glossy lobe's light samples
    /// already cover them). They do keep specular terms: Sunflow 0.07.3
    /// drops those too, but 0.07.2 — the reference renderer our goldens come
    /// from — keeps them, and its images show glossy highlights in glossy
    /// reflections, so we follow 0.07.2.
    pub fn glossy_bounce(&self, ray: Ray, hit: Hit, i: u32) -> ShadingState {
        let mut s = ShadingState::make(Some(self), ray, hit, self.raster, i, 2);
        s.include_lights = false;
        s.include_specular = true;
        s.reflection_depth += 1;
        s
    }

    // gi hooks: the bounce states of photon tracing and final gathering.
    /// A photon's diffuse bounce.
    pub fn diffuse_bounce(&self, ray: Ray, hit: Hit, i: u32) -> ShadingState {
        let mut s = ShadingState::make(Some(self), ray, hit, self.raster, i, 2);
        s.diffuse_depth += 1;
        s
    }
    /// A final-gather hit: one diffuse bounce deeper, emitters and specular
    /// terms off (direct light reaches it through light samples).
    pub fn final_gather(&self, ray: Ray, hit: Hit, i: u32) -> ShadingState {
        let mut s = self.diffuse_bounce(ray, hit, i);
        s.include_lights = false;
        s.include_specular = false;
        s
    }

    pub fn depth(&self) -> u32 {
        self.diffuse_depth + self.reflection_depth + self.refraction_depth
    }

    /// Point, frame, shader and modifier from the hit primitive, then the
    /// shading-normal correction and the modifier (Sunflow's
    /// `Instance.prepareShadingState`).
    pub fn prepare(&mut self, rd: &RenderData) {
        let inst = &rd.world.instances[self.hit.inst as usize];
        if self.hit.t.is_infinite() {
            // Background / sky: no frame; shader only where visible.
            self.has_normal = false;
            self.shader = rd.infinite_shader(self);
            return;
        }
        self.p = self.ray.at(self.hit.t);
        let s = rd.world.surface(&self.hit, self.p, self.ray.d, self.time);
        self.p = rd.world.shading_point(&self.hit, self.p, &s);
        self.n = s.n;
        self.ng = s.ng;
        self.uv = s.uv;
        self.basis = s.basis;
        self.has_normal = true;
        self.shader = inst.shader(s.slot);
        self.modifier = inst.modifier(s.slot);
        if self.n.dot(self.ng) < 0.0 {
            self.n = -self.n;
            self.basis.flip_w();
        }
        if let Some(m) = self.modifier {
            rd.apply_modifier(m, self);
        }
    }

    /// Turn the frame toward the viewer and push the point off the surface
    /// (Sunflow's `faceforward` with its 0.001 bias).
    pub fn faceforward(&mut self) {
        if self.ray.d.dot(self.ng) >= 0.0 {
            self.ng = -self.ng;
            self.n = -self.n;
            self.basis.flip_w();
            self.behind = true;
        }
        self.cos_nd = (-self.ray.d.dot(self.n)).max(0.0);
        let a = self.ng.abs();
        let c = if a.x > a.y && a.x > a.z {
            self.p.x
        } else if a.y > a.z {
            self.p.y
        } else {
            self.p.z
        };
        self.bias = self.bias.max(25.0 * ulp(c.abs()));
        self.p += self.ng * self.bias;
    }

    /// Reflection direction about the (faceforwarded) shading normal.
    pub fn reflect_dir(&self) -> Vec3 {
        self.n * (2.0 * self.cos_nd) + self.ray.d
    }

    /// QMC number for sample `j` of `n` in dimension `i` (Sunflow's
    /// `getRandom(j, i, n)`: rotated stratified / Halton points).
    pub fn random(&self, j: u32, i: u32, n: u32) -> f64 {
        match i {
            0 => frac(self.q0 + j as f64 / n as f64),
            1 => frac(self.q1 + qmc::halton(0, j)),
            _ => frac(
                qmc::halton((self.qd + i) as usize, self.qi)
                    + qmc::halton((self.qd + i - 1) as usize, j),
            ),
        }
    }

    /// Gather light samples (with shadow tests) for this point, then the
    /// caustic photons around it (Sunflow's `initLightSamples` +
    /// `initCausticSamples`, which every lit shader calls together).
    pub fn init_light_samples(&mut self, ctx: &mut Ctx) {
        if let Some(ready) = self.ready_samples.take() {
            self.samples = ready;
            return;
        }
        let start = ctx.samples.len();
        let rd = ctx.rd;
        // gi hook: the irradiance-cache prepass only needs the GI lookups.
        if !(ctx.gi.prepass && self.diffuse_depth == 0) {
            let mut batch = ctx.take_shadow_batch();
            for light in &rd.lights {
                light.sample(rd, self, ctx, &mut batch);
            }
            batch.flush(ctx);
            ctx.put_shadow_batch(batch);
            super::gi::caustic_samples(self, ctx);
        }
        self.samples = (start, ctx.samples.len());
    }

    /// Lambert: (Σ (l·n) L_diffuse + indirect irradiance) × diffuse/π.
    pub fn diffuse(&self, ctx: &mut Ctx, diff: Rgb) -> Rgb {
        if diff == Vec3::ZERO {
            return Vec3::ZERO;
        }
        let mut lr = Vec3::ZERO;
        for s in &ctx.samples[self.samples.0..self.samples.1] {
            lr += s.diffuse * s.dir.dot(self.n);
        }
        // gi hook: the GI engine's irradiance (Sunflow's `getIrradiance`).
        lr += super::gi::irradiance(self, ctx, diff);
        lr * diff * (1.0 / PI)
    }

    /// Phong lobe: direct samples plus `rays` glossy rays at depth 0 (1
    /// deeper), normalised by (power+2)/2π.
    pub fn specular_phong(&self, ctx: &mut Ctx, spec: Rgb, power: f32, rays: u32) -> Rgb {
        let mut lr = Vec3::ZERO;
        if !self.include_specular || spec == Vec3::ZERO {
            return lr;
        }
        let refl = self.reflect_dir();
        for s in &ctx.samples[self.samples.0..self.samples.1] {
            let cos_nl = s.dir.dot(self.n);
            let cos_lr = s.dir.dot(refl);
            if cos_lr > 0.0 {
                lr += s.specular * (cos_nl * cos_lr.powf(power));
            }
        }
        if rays > 0 {
            let n = if self.depth() == 0 { rays } else { 1 };
            let onb = Onb::from_w(refl);
            let mul = (2.0 * PI / (power + 1.0)) / n as f32;
            for i in 0..n {
                if ctx.interrupted() {
                    break;
                }
                let r1 = self.random(i, 0, n);
                let r2 = self.random(i, 1, n);
                let u = 2.0 * std::f64::consts::PI * r1;
                let s = r2.powf(1.0 / (power as f64 + 1.0)) as f32;
                let s1 = (1.0 - s * s).max(0.0).sqrt();
                let w = Vec3::new(u.cos() as f32 * s1, u.sin() as f32 * s1, s);
                let w = onb.to_world(w);
                let wn = w.dot(self.n);
                if wn > 0.0 {
                    lr += ctx.trace_glossy(self, Ray::new(self.p, w), i) * (wn * mul);
                }
            }
        }
        lr * spec * ((power + 2.0) / (2.0 * PI))
    }

    /// Ambient occlusion: blend(bright, dark, occluded) over cosine rays.
    pub fn occlusion(
        &mut self,
        ctx: &mut Ctx,
        samples: u32,
        max_dist: f32,
        bright: Rgb,
        dark: Rgb,
    ) -> Rgb {
        if !self.has_normal {
            return bright;
        }
        self.faceforward();
        let mut result = Vec3::ZERO;
        for i in 0..samples {
            if ctx.interrupted() {
                break;
            }
            let xi = self.random(i, 0, samples) as f32;
            let xj = self.random(i, 1, samples) as f32;
            let phi = 2.0 * PI * xi;
            let sin_t = xj.sqrt();
            let cos_t = (1.0 - xj).sqrt();
            let w = self
                .basis
                .to_world(Vec3::new(phi.cos() * sin_t, phi.sin() * sin_t, cos_t));
            let mut r = Ray::new(self.p, w);
            r.tmax = max_dist;
            let tr = ctx.transmission(&r);
            result += bright * tr + dark * (Vec3::ONE - tr);
        }
        result / samples.max(1) as f32
    }

    /// Origin for a refraction ray: the biased point moved through the surface.
    pub fn refraction_origin(&self) -> Vec3 {
        self.p - self.ng * (2.0 * self.bias)
    }
}

/// Fractional part of a non-negative number (a cast instead of `floor`,
/// which is a library call without SSE4.1).
#[inline(always)]
fn frac(x: f64) -> f64 {
    x - (x as u64) as f64
}

/// Java's `Math.ulp(float)`.
fn ulp(x: f32) -> f32 {
    if !x.is_finite() {
        return f32::INFINITY;
    }
    let b = x.abs().to_bits();
    if b >= 0x7f7f_ffff {
        return f32::from_bits(b) - f32::from_bits(b - 1);
    }
    f32::from_bits(b + 1) - f32::from_bits(b)
}

/// What a hit point sees before its shader runs: which shader answers a
/// ray that hit the background, and the normal a modifier gives it.
impl RenderData {
    /// The background is seen by camera rays only; a sky wherever emitters
    /// are included (not by glossy or final-gather rays, whose light samples
    /// already account for it).
    pub fn infinite_shader(&self, st: &ShadingState) -> Option<u32> {
        let inst = &self.world.instances[st.hit.inst as usize];
        let s = inst.shader(0)?;
        match self.shaders[s as usize] {
            Shader::Background { .. } => (st.depth() == 0).then_some(s),
            Shader::Sky { .. } => st.include_lights.then_some(s),
            _ => Some(s),
        }
    }

    /// Replace the shading normal (and rebuild the basis around it).
    pub fn apply_modifier(&self, m: u32, st: &mut ShadingState) {
        let b = Mat3::from_cols(st.basis.u, st.basis.v, st.basis.w);
        let n = match &self.modifiers[m as usize] {
            Modifier::Bump { tex, scale } => textures::bump_normal(tex, st.uv, *scale, b),
            Modifier::NormalMap { tex } => textures::normal_map_normal(tex, st.uv, b),
            Modifier::Perlin {
                function,
                size,
                scale,
            } => {
                let xf = &*self.world.instances[st.hit.inst as usize].xform_at(st.time);
                let p = xf.point_to_object(st.p);
                let n_obj = xf.normal_to_object(st.n);
                let n = textures::perlin_normal(*function, *size, *scale, p, n_obj);
                xf.normal_to_world(n).normalize()
            }
        };
        if n.is_finite() {
            st.n = n;
            st.basis = Onb::from_w(n);
        }
    }
}
