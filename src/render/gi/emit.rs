//! Photon emission and tracing, as Sunflow's light server does it: photon i
//! picks a light by `halton(0, i)` over the lights' luminance powers, takes
//! its position and direction from `halton(1..=3, i)`, carries power/N, and
//! is scattered by the shaders it hits (Russian roulette on the average
//! reflectance) until the trace depths stop it.
//!
//! Photons are traced in fixed chunks of indices on rayon and the chunks are
//! concatenated in index order, so every map built from them is the same on
//! every run and every machine.
use crate::render::control::Ticker;
use crate::render::data::RenderData;
use crate::render::geometry::Hit;
use crate::render::lights::Light;
use crate::render::math::{luminance, Onb, Ray, Rgb};
use crate::render::sampler::halton;
use crate::render::shaders::{Shader, Tex};
use crate::render::state::{Bounce, ShadingState};
use crate::render::{Interrupted, RenderControl};
use glam::{Vec2, Vec3};
use rayon::prelude::*;
use std::f64::consts::PI;

/// One photon stored at a surface.
#[derive(Clone, Copy, Debug)]
pub struct PhotonHit {
    pub p: Vec3,
    /// Surface normal turned toward the incoming photon.
    pub n: Vec3,
    /// Travel direction (unit).
    pub dir: Vec3,
    pub power: Rgb,
    /// Diffuse reflectance where it landed.
    pub diffuse: Rgb,
}

/// What a photon store keeps, which decides how photons travel.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StoreKind {
    /// Only hits after a specular bounce and before any diffuse one; photons
    /// end at the first diffuse surface.
    Caustic,
    /// Every diffuse hit, photons bounce diffusely too.
    Global,
    /// Virtual point lights for instant GI: every diffuse hit. Sunflow's
    /// light store keeps a reference to the photon's power, which later
    /// bounces keep scaling, so every light of one photon path ends up with
    /// the path's final power; [`trace`] reproduces that.
    Vpl,
}

/// Per-light data for photon emission.
enum Emitter {
    Point {
        pos: Vec3,
        power: Rgb,
    },
    Directional {
        src: Vec3,
        dir: Vec3,
        basis: Onb,
        r: f32,
        power: Rgb,
    },
    Sphere {
        center: Vec3,
        radius: f32,
        power: Rgb,
    },
    Triangles {
        tris: Vec<(Vec3, Vec3, Vec3, Vec3, f32)>,
        total_area: f32,
        radiance: Rgb,
    },
    Cornell {
        lx: (f32, f32),
        ly: (f32, f32),
        z: f32,
        power: Rgb,
    },
    /// Sun/sky and IBL carry no photon power.
    None,
}

impl Emitter {
    fn new(l: &Light) -> Emitter {
        match l {
            Light::Point { pos, power } => Emitter::Point {
                pos: *pos,
                power: *power,
            },
            Light::Directional {
                src,
                dir,
                r2,
                radiance,
            } => Emitter::Directional {
                src: *src,
                dir: *dir,
                basis: Onb::from_w(*dir),
                r: r2.sqrt(),
                power: *radiance * (std::f32::consts::PI * r2),
            },
            Light::Sphere {
                center,
                radius,
                radiance,
                ..
            } => Emitter::Sphere {
                center: *center,
                radius: *radius,
                power: *radiance * (4.0 * std::f32::consts::PI.powi(2) * radius * radius),
            },
            Light::Triangles(t) => {
                let tris: Vec<_> = t
                    .triangles
                    .iter()
                    .map(|tri| {
                        let (a, b, c) = (
                            t.points[tri[0] as usize],
                            t.points[tri[1] as usize],
                            t.points[tri[2] as usize],
                        );
                        let x = (b - a).cross(c - a);
                        (a, b, c, x.normalize_or_zero(), 0.5 * x.length())
                    })
                    .collect();
                Emitter::Triangles {
                    total_area: tris.iter().map(|t| t.4).sum(),
                    tris,
                    radiance: t.radiance,
                }
            }
            Light::Cornell(cb) => {
                let (lx, ly) = cb.light_rect();
                let area = (lx.1 - lx.0) * (ly.1 - ly.0);
                Emitter::Cornell {
                    lx,
                    ly,
                    z: cb.hi.z,
                    power: cb.radiance * (std::f32::consts::PI * area),
                }
            }
            Light::SunSky { .. } | Light::Ibl { .. } => Emitter::None,
        }
    }

    /// Luminance of the emitted power (the light's share of photons).
    fn power(&self) -> f32 {
        match self {
            Emitter::Point { power, .. }
            | Emitter::Directional { power, .. }
            | Emitter::Sphere { power, .. }
            | Emitter::Cornell { power, .. } => luminance(*power),
            Emitter::Triangles {
                total_area,
                radiance,
                ..
            } => luminance(*radiance * (std::f32::consts::PI * total_area)),
            Emitter::None => 0.0,
        }
    }

    /// Origin, direction and power of a photon from four uniform numbers.
    fn photon(&self, x1: f64, y1: f64, x2: f64, y2: f64) -> Option<(Vec3, Vec3, Rgb)> {
        let cosine = |basis: &Onb, u: f64, v: f64| {
            let phi = 2.0 * PI * u;
            let s = v.sqrt();
            basis.to_world(Vec3::new(
                (phi.cos() * s) as f32,
                (phi.sin() * s) as f32,
                (1.0 - v).sqrt() as f32,
            ))
        };
        Some(match self {
            Emitter::Point { pos, power } => {
                // Sunflow's point light scales x and y by √(y(1−y)) rather
                // than 2√(y(1−y)), so after normalisation its photons favour
                // the poles; kept so photon maps match the reference.
                let phi = 2.0 * PI * x1;
                let s = (y1 * (1.0 - y1)).sqrt();
                let d = Vec3::new(
                    (phi.cos() * s) as f32,
                    (phi.sin() * s) as f32,
                    (1.0 - 2.0 * y1) as f32,
                );
                (*pos, d.normalize(), *power)
            }
            Emitter::Directional {
                src,
                dir,
                basis,
                r,
                power,
            } => {
                let phi = 2.0 * PI * x1;
                let s = (1.0 - y1).sqrt();
                let off = basis.to_world(Vec3::new(
                    *r * (phi.cos() * s) as f32,
                    *r * (phi.sin() * s) as f32,
                    0.0,
                ));
                (*src + off, *dir, *power)
            }
            Emitter::Sphere {
                center,
                radius,
                power,
            } => {
                let z = (1.0 - 2.0 * x2) as f32;
                let rr = (1.0 - z * z).max(0.0).sqrt();
                let phi = (2.0 * PI * y2) as f32;
                let n = Vec3::new(rr * phi.cos(), rr * phi.sin(), z);
                // Start a hair outside the sphere so the photon cannot hit
                // the light's own surface at t ≈ 0.
                let p = *center + n * (*radius * (1.0 + 1e-4));
                (p, cosine(&Onb::from_w(n), x1, y1), *power)
            }
            Emitter::Triangles {
                tris,
                total_area,
                radiance,
            } => {
                let mut a = x1 * *total_area as f64;
                let mut k = tris.len() - 1;
                for (i, t) in tris.iter().enumerate() {
                    if a < t.4 as f64 {
                        k = i;
                        break;
                    }
                    a -= t.4 as f64;
                }
                let (v0, v1, v2, ng, area) = tris[k];
                if area <= 0.0 {
                    return None;
                }
                let u1 = (a / area as f64).clamp(0.0, 1.0);
                let s = (1.0 - x2).sqrt();
                let u = (y2 * s) as f32;
                let v = (1.0 - s) as f32;
                let w = 1.0 - u - v;
                let p = v0 * w + v1 * u + v2 * v + ng * 0.001;
                (
                    p,
                    cosine(&Onb::from_w(ng), u1, y1),
                    *radiance * (std::f32::consts::PI * area),
                )
            }
            Emitter::Cornell { lx, ly, z, power } => {
                let p = Vec3::new(
                    (lx.0 as f64 * (1.0 - x2) + lx.1 as f64 * x2) as f32,
                    (ly.0 as f64 * (1.0 - y2) + ly.1 as f64 * y2) as f32,
                    *z - 0.001,
                );
                let phi = 2.0 * PI * x1;
                let s = y1.sqrt();
                let d = Vec3::new(
                    (phi.cos() * s) as f32,
                    (phi.sin() * s) as f32,
                    -(1.0 - y1).sqrt() as f32,
                );
                (p, d, *power)
            }
            Emitter::None => return None,
        })
    }
}

/// Why no photons were traced.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum EmitError {
    NoLights,
    NoPower,
    /// Canceled or out of time: not a property of the scene, so callers
    /// pass it on instead of rendering without photons.
    Interrupted(Interrupted),
}

impl std::fmt::Display for EmitError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            EmitError::NoLights => write!(f, "the scene has no lights"),
            EmitError::NoPower => write!(
                f,
                "no light can emit photons (sunsky and ibl carry no photon power)"
            ),
            EmitError::Interrupted(e) => write!(f, "{e}"),
        }
    }
}

struct Tracer<'a> {
    rd: &'a RenderData,
    kind: StoreKind,
    /// The override shader when `override NAME true` applies it to photons.
    shader_override: Option<u32>,
}

const CHUNK: u32 = 2048;

/// The hits of one chunk of photons and its stop check (ticked per photon
/// and per bounce: depths come from the scene).
struct Sink<'a> {
    hits: Vec<PhotonHit>,
    tick: Ticker<'a>,
}

/// Emit `count` photons (QMC indices `seed..seed+count`) and return the hits
/// the store `kind` keeps, in photon order.
pub fn trace(
    rd: &RenderData,
    kind: StoreKind,
    count: u32,
    seed: u32,
    shader_override: Option<u32>,
    control: &RenderControl,
) -> Result<Vec<PhotonHit>, EmitError> {
    if rd.lights.is_empty() {
        return Err(EmitError::NoLights);
    }
    let emitters: Vec<Emitter> = rd.lights.iter().map(Emitter::new).collect();
    let mut cdf = Vec::with_capacity(emitters.len());
    let mut acc = 0.0f32;
    for e in &emitters {
        acc += e.power();
        cdf.push(acc);
    }
    if count == 0 || acc <= 0.0 {
        return Err(EmitError::NoPower);
    }
    let tracer = Tracer {
        rd,
        kind,
        shader_override,
    };
    let scale = 1.0 / count as f32;
    let chunks: Result<Vec<Vec<PhotonHit>>, Interrupted> = (0..count.div_ceil(CHUNK))
        .into_par_iter()
        .with_max_len(1)
        .map(|c| {
            let mut out = Sink {
                hits: Vec::new(),
                tick: Ticker::new(control),
            };
            out.tick.check_now()?;
            for i in c * CHUNK..((c + 1) * CHUNK).min(count) {
                if out.tick.tick() {
                    break;
                }
                let q = i.wrapping_add(seed);
                let rand = halton(0, q) * acc as f64;
                let Some(j) = cdf.iter().position(|&c| rand < c as f64) else {
                    continue;
                };
                let prev = if j == 0 { 0.0 } else { cdf[j - 1] as f64 };
                // Sunflow computes (rand − cdf[j]) / range here, which is the
                // value below minus one: the same angles for every light,
                // but for a mesh light after the first it would emit every
                // photon from its first triangle. We use the proper value.
                let x1 = (rand - prev) / (cdf[j] as f64 - prev);
                let Some((p, d, power)) =
                    emitters[j].photon(x1, halton(1, q), halton(2, q), halton(3, q))
                else {
                    continue;
                };
                let mut power = power * scale;
                let ray = Ray::new(p, d);
                let hit = rd.world.trace(&ray);
                if hit.is_hit() {
                    let start = out.hits.len();
                    let mut st = ShadingState::primary(ray, hit, Vec2::ZERO, q, 4);
                    tracer.shade(&mut st, &mut power, &mut out);
                    if kind == StoreKind::Vpl {
                        for h in &mut out.hits[start..] {
                            h.power = power;
                        }
                    }
                }
            }
            // A chunk cut short is partial: the whole trace fails.
            out.tick.result()?;
            Ok(out.hits)
        })
        .collect();
    let chunks = chunks.map_err(EmitError::Interrupted)?;
    Ok(chunks.into_iter().flatten().collect())
}

fn tex_or(tex: &Tex, c: Rgb, st: &ShadingState) -> Rgb {
    match tex {
        Some(t) => t.lookup(st.uv.x, st.uv.y),
        None => c,
    }
}

fn avg(c: Rgb) -> f32 {
    (c.x + c.y + c.z) / 3.0
}

impl Tracer<'_> {
    fn shade(&self, st: &mut ShadingState, power: &mut Rgb, out: &mut Sink) {
        st.prepare(self.rd);
        let shader = match self.shader_override {
            Some(s) => Some(s),
            None => st.shader,
        };
        if let Some(s) = shader {
            self.scatter(&self.rd.shaders[s as usize], st, power, out);
        }
    }

    fn store(&self, st: &ShadingState, power: Rgb, diffuse: Rgb, out: &mut Sink) {
        if self.kind == StoreKind::Caustic
            && !(st.diffuse_depth == 0 && (st.reflection_depth > 0 || st.refraction_depth > 0))
        {
            return;
        }
        out.hits.push(PhotonHit {
            p: st.p,
            n: st.n,
            dir: st.ray.d,
            power,
            diffuse,
        });
    }

    /// Sunflow's diffuse photon step: store, then continue with probability
    /// avg(kd) along a cosine direction (whose azimuth reuses the roulette
    /// number), power scaled by kd/avg.
    fn diffuse(
        &self,
        kd: Rgb,
        basis: &Onb,
        st: &ShadingState,
        power: &mut Rgb,
        out: &mut Sink,
    ) -> bool {
        self.store(st, *power, kd, out);
        let a = avg(kd);
        let rnd = st.random(0, 0, 1);
        if rnd < a as f64 {
            *power *= kd / a;
            let u = 2.0 * PI * rnd / a as f64;
            let v = st.random(0, 1, 1);
            let s = v.sqrt();
            let w = basis.to_world(Vec3::new(
                (u.cos() * s) as f32,
                (u.sin() * s) as f32,
                (1.0 - v).sqrt() as f32,
            ));
            self.trace_bounce(st, Ray::new(st.p, w), Bounce::Diffuse, power, out);
            return true;
        }
        false
    }

    fn scatter(&self, shader: &Shader, st: &mut ShadingState, power: &mut Rgb, out: &mut Sink) {
        match shader {
            Shader::Diffuse { color, tex } => {
                let kd = tex_or(tex, *color, st);
                st.faceforward();
                self.diffuse(kd, &st.basis.clone(), st, power, out);
            }
            Shader::QuickGray => {
                if !st.has_normal {
                    return;
                }
                st.faceforward();
                self.diffuse(Vec3::splat(0.5), &st.basis.clone(), st, power, out);
            }
            Shader::CornellBox { light } => {
                let Light::Cornell(cb) = &self.rd.lights[*light as usize] else {
                    return;
                };
                let kd = match st.hit.prim {
                    0 => cb.left,
                    1 => cb.right,
                    3 => cb.back,
                    4 => cb.bottom,
                    _ => {
                        let (lx, ly) = cb.light_rect();
                        let p = st.p;
                        if p.x >= lx.0
                            && p.x < lx.1
                            && p.y >= ly.0
                            && p.y < ly.1
                            && st.ray.d.z > 0.0
                        {
                            return;
                        }
                        cb.top
                    }
                };
                st.faceforward();
                self.diffuse(kd, &Onb::from_w(st.n), st, power, out);
            }
            Shader::Phong {
                diffuse,
                tex,
                specular,
                power: exp,
                ..
            } => {
                st.faceforward();
                let kd = tex_or(tex, *diffuse, st);
                let basis = st.basis;
                if self.diffuse(kd, &basis, st, power, out) {
                    return;
                }
                let (ad, as_) = (avg(kd) as f64, avg(*specular) as f64);
                let rnd = st.random(0, 0, 1);
                if rnd >= ad && rnd < ad + as_ {
                    // The reference scatters the glossy lobe around the
                    // normal, not the mirror direction.
                    *power *= *specular / as_ as f32;
                    let u = 2.0 * PI * (rnd - ad) / as_;
                    let w = lobe(&basis, u, st.random(0, 1, 1), *exp);
                    self.trace_bounce(st, Ray::new(st.p, w), Bounce::Reflection, power, out);
                }
            }
            Shader::Shiny {
                diffuse,
                tex,
                shiny,
            } => {
                st.faceforward();
                let kd = tex_or(tex, *diffuse, st);
                let basis = st.basis;
                if self.diffuse(kd, &basis, st, power, out) {
                    return;
                }
                let d = avg(kd) as f64;
                let rnd = st.random(0, 0, 1);
                if rnd >= d && rnd < d + d * *shiny as f64 {
                    // Scaled by kd/avg(kd) as in the reference.
                    *power *= kd / d as f32;
                    let r = Ray::new(st.p, mirror_dir(st));
                    self.trace_bounce(st, r, Bounce::Reflection, power, out);
                }
            }
            Shader::Ward {
                diffuse,
                tex,
                specular,
                ax,
                ay,
                ..
            } => {
                st.faceforward();
                let kd = tex_or(tex, *diffuse, st);
                let basis = st.basis;
                if self.diffuse(kd, &basis, st, power, out) {
                    return;
                }
                let (ad, as_) = (avg(kd) as f64, avg(*specular) as f64);
                let rnd = st.random(0, 0, 1);
                if rnd >= ad && rnd < ad + as_ {
                    *power *= *specular / as_ as f32;
                    let w = ward_dir(st, &basis, rnd / as_, st.random(0, 1, 1), *ax, *ay);
                    self.trace_bounce(st, Ray::new(st.p, w), Bounce::Reflection, power, out);
                }
            }
            Shader::Uber {
                diffuse,
                diffuse_tex,
                diffuse_blend,
                specular,
                specular_tex,
                specular_blend,
                glossyness,
                ..
            } => {
                st.faceforward();
                let kd = blend(diffuse_tex, *diffuse, *diffuse_blend, st);
                let ks = blend(specular_tex, *specular, *specular_blend, st);
                let basis = st.basis;
                if self.diffuse(kd, &basis, st, power, out) {
                    return;
                }
                let (ad, as_) = (avg(kd) as f64, avg(ks) as f64);
                let rnd = st.random(0, 0, 1);
                if rnd >= ad && rnd < ad + as_ {
                    if *glossyness == 0.0 {
                        *power *= kd / ad as f32;
                        let r = Ray::new(st.p, mirror_dir(st));
                        self.trace_bounce(st, r, Bounce::Reflection, power, out);
                    } else {
                        *power *= *specular / as_ as f32;
                        let u = 2.0 * PI * (rnd - as_) / as_;
                        let w = lobe(&basis, u, st.random(0, 1, 1), 1.0 / glossyness);
                        self.trace_bounce(st, Ray::new(st.p, w), Bounce::Reflection, power, out);
                    }
                }
            }
            Shader::Mirror { color } => {
                let a = avg(*color);
                if st.random(0, 0, 1) >= a as f64 {
                    return;
                }
                st.faceforward();
                *power *= *color / a;
                let r = Ray::new(st.p, st.reflect_dir());
                self.trace_bounce(st, r, Bounce::Reflection, power, out);
            }
            Shader::Glass {
                eta,
                color,
                absorption_distance,
                absorption_color,
            } => self.glass(
                *eta,
                *color,
                *absorption_distance,
                *absorption_color,
                st,
                power,
                out,
            ),
            // Emitters, the sky, constant, occlusion and debug shaders
            // absorb photons.
            _ => {}
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn glass(
        &self,
        eta: f32,
        color: Rgb,
        abs_dist: f32,
        abs_color: Rgb,
        st: &mut ShadingState,
        power: &mut Rgb,
        out: &mut Sink,
    ) {
        let f0 = ((1.0 - eta) / (1.0 + eta)).powi(2);
        let refl = color * f0;
        let refr = color * (1.0 - f0);
        let (ar, at) = (avg(refl) as f64, avg(refr) as f64);
        let rnd = st.random(0, 0, 1);
        if rnd < ar {
            st.faceforward();
            // No internal reflection.
            if st.behind {
                return;
            }
            *power *= refl / ar as f32;
            let r = Ray::new(st.p, st.reflect_dir());
            self.trace_bounce(st, r, Bounce::Reflection, power, out);
        } else if rnd < ar + at {
            st.faceforward();
            let cos = st.cos_nd;
            let neta = if st.behind { eta } else { 1.0 / eta };
            *power *= refr / at as f32;
            if st.behind && abs_dist > 0.0 {
                *power *= ((Vec3::ONE - abs_color) * (-st.ray.tmax / abs_dist)).exp();
            }
            let arg = 1.0 - neta * neta * (1.0 - cos * cos);
            if arg < 0.0 {
                let r = Ray::new(st.p, st.reflect_dir());
                self.trace_bounce(st, r, Bounce::Reflection, power, out);
            } else {
                let nk = neta * cos - arg.sqrt();
                let d = st.ray.d * neta + st.n * nk;
                let r = Ray::new(st.refraction_origin(), d);
                self.trace_bounce(st, r, Bounce::Refraction, power, out);
            }
        }
    }

    fn hit(&self, ray: &Ray) -> Option<Hit> {
        let h = self.rd.world.trace(ray);
        h.is_hit().then_some(h)
    }

    /// A photon's bounce of `kind`, stored and scattered further where it
    /// lands, while the trace depth of its kind allows (caustic photons take
    /// no diffuse bounce).
    fn trace_bounce(
        &self,
        st: &ShadingState,
        ray: Ray,
        kind: Bounce,
        power: &mut Rgb,
        out: &mut Sink,
    ) {
        if (kind == Bounce::Diffuse && self.kind == StoreKind::Caustic)
            || !st.may_bounce(kind, &self.rd.depths)
            || out.tick.tick()
        {
            return;
        }
        if let Some(h) = self.hit(&ray) {
            let mut s = st.bounce(kind, ray, h, 0);
            self.shade(&mut s, power, out);
        }
    }
}

/// Mirror direction about the faceforwarded normal (cos from the ray).
fn mirror_dir(st: &ShadingState) -> Vec3 {
    let cos = -st.n.dot(st.ray.d);
    st.n * (2.0 * cos) + st.ray.d
}

/// A Phong-lobe direction of exponent `exp` around `basis.w`.
fn lobe(basis: &Onb, u: f64, v: f64, exp: f32) -> Vec3 {
    let s = v.powf(1.0 / (exp as f64 + 1.0)) as f32;
    let s1 = (1.0 - s * s).max(0.0).sqrt();
    basis.to_world(Vec3::new(u.cos() as f32 * s1, u.sin() as f32 * s1, s))
}

/// Reflection about a half vector drawn from the anisotropic Ward lobe.
fn ward_dir(st: &ShadingState, basis: &Onb, r1: f64, r2: f64, ax: f32, ay: f32) -> Vec3 {
    let ratio = (ay / ax) as f64;
    let quarter = |v: f64| (ratio * (std::f64::consts::FRAC_PI_2 * v).tan()).atan();
    let phi = if r1 < 0.25 {
        quarter(4.0 * r1)
    } else if r1 < 0.5 {
        PI - quarter(1.0 - 4.0 * (0.5 - r1))
    } else if r1 < 0.75 {
        quarter(4.0 * (r1 - 0.5)) + PI
    } else {
        2.0 * PI - quarter(1.0 - 4.0 * (1.0 - r1))
    } as f32;
    let (sp, cp) = phi.sin_cos();
    let denom = (cp * cp / (ax * ax) + sp * sp / (ay * ay)) as f64;
    let theta = (-(1.0 - r2).ln() / denom).sqrt().atan() as f32;
    let (st_, ct) = theta.sin_cos();
    let h = basis.to_world(Vec3::new(st_ * cp, st_ * sp, ct));
    let inc = -st.ray.d;
    h * (2.0 * h.dot(inc)) - inc
}

fn blend(tex: &Tex, c: Rgb, b: f32, st: &ShadingState) -> Rgb {
    match tex {
        Some(t) => c.lerp(t.lookup(st.uv.x, st.uv.y), b),
        None => c,
    }
}
