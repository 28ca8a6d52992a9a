//! Global illumination, as Sunflow's light server and GI engines do it:
//! the indirect term added to every diffuse shading (`getIrradiance`), the
//! caustic photons added to the light samples, and the `view-*` shaders.
//!
//! Everything global — photon maps, virtual point lights, the irradiance
//! cache — is built once in [`build`]/[`finish`] and then only read, so
//! buckets render in parallel and a bucket rendered twice gives the same
//! pixels. The only per-bucket state is [`GiScratch`] in the bucket's
//! [`Ctx`].
mod ambocc;
mod emit;
mod fake;
mod grid_map;
mod igi;
mod irr_cache;
mod kd;
mod path;
mod photon_map;

use super::data::RenderData;
use super::geometry::Hit;
use super::math::{Ray, Rgb};
use super::shaders::Shader;
use super::state::ShadingState;
use super::trace::Ctx;
use super::{Interrupted, RenderControl};
use crate::scene::{self, CausticMap as CausticSetting, GiSettings, Scene};
use glam::Vec3;
use std::f32::consts::PI;

pub enum GiEngine {
    None,
    Path(path::PathGi),
    Fake(fake::FakeGi),
    AmbOcc(ambocc::AmbOccGi),
    Igi(igi::Igi),
    IrrCache(irr_cache::IrrCache),
}

/// The GI data of a built scene.
pub struct Gi {
    pub engine: GiEngine,
    pub caustics: Option<photon_map::CausticMap>,
}

impl Default for Gi {
    fn default() -> Gi {
        Gi {
            engine: GiEngine::None,
            caustics: None,
        }
    }
}

/// Per-bucket (per-thread) GI scratch kept in [`Ctx`].
#[derive(Default)]
pub struct GiScratch<'a> {
    /// Set while the irradiance-cache prepass shades: direct light and
    /// caustics are skipped at the first hit, whose colour is thrown away.
    pub prepass: bool,
    /// The cache being filled by the prepass (instead of the scene's).
    cache_base: Option<&'a irr_cache::Octree>,
    /// Irradiance records made by this bucket (or prepass point).
    overlay: Option<irr_cache::Octree>,
    nearest: kd::Nearest,
}

fn rgb(c: scene::Color) -> Rgb {
    Vec3::new(c.r, c.g, c.b)
}

/// Build photon maps, virtual lights and the GI engine. Photon-less lights
/// (sunsky, ibl) or a scene without lights give a warning and no photons,
/// never an error (Sunflow aborts the render there). Stops with
/// [`Interrupted`] once `control` says so.
pub fn build(
    rd: &RenderData,
    scene: &Scene,
    warnings: &mut Vec<String>,
    control: &RenderControl,
) -> Result<Gi, Interrupted> {
    let shader_override = scene
        .override_shader
        .as_ref()
        .filter(|o| o.photons)
        .map(|o| o.shader as u32);
    let ph = &scene.photons;
    let caustics = match ph.caustics {
        CausticSetting::None => None,
        CausticSetting::Kd => {
            let kind = emit::StoreKind::Caustic;
            match emit::trace(rd, kind, ph.emit, 0, shader_override, control) {
                Ok(hits) => Some(photon_map::CausticMap::new(
                    hits, ph.gather, ph.radius, ph.filter, control,
                )?),
                Err(emit::EmitError::Interrupted(e)) => return Err(e),
                Err(e) => {
                    warnings.push(format!("caustic photons: {e}; rendering without caustics"));
                    None
                }
            }
        }
    };
    let engine = match &scene.gi {
        GiSettings::None => GiEngine::None,
        GiSettings::Path { samples } => GiEngine::Path(path::PathGi { samples: *samples }),
        GiSettings::Fake { up, sky, ground } => {
            GiEngine::Fake(fake::FakeGi::new(*up, rgb(*sky), rgb(*ground)))
        }
        GiSettings::AmbOcc {
            bright,
            dark,
            samples,
            max_dist,
        } => GiEngine::AmbOcc(ambocc::AmbOccGi {
            bright: rgb(*bright),
            dark: rgb(*dark),
            samples: *samples,
            max_dist: if *max_dist <= 0.0 {
                f32::INFINITY
            } else {
                *max_dist
            },
        }),
        GiSettings::Igi {
            samples,
            sets,
            c,
            bias_samples,
        } => GiEngine::Igi(igi::Igi::build(
            rd,
            *samples,
            *sets,
            *c,
            *bias_samples,
            shader_override,
            warnings,
            control,
        )?),
        GiSettings::IrrCache {
            samples,
            tolerance,
            min_spacing,
            max_spacing,
            global,
        } => GiEngine::IrrCache(irr_cache::IrrCache::build(
            rd,
            *samples,
            *tolerance,
            *min_spacing,
            *max_spacing,
            global.as_ref(),
            shader_override,
            warnings,
            control,
        )?),
    };
    Ok(Gi { engine, caustics })
}

/// Second build step, once `rd.gi` holds the maps: fill the irradiance
/// cache (it shades the scene, so it needs everything else in place).
pub fn finish(rd: &mut RenderData, control: &RenderControl) -> Result<(), Interrupted> {
    if rd.depths.diffuse == 0 {
        return Ok(());
    }
    if let GiEngine::IrrCache(ic) = &rd.gi.engine {
        let cache = ic.prepass(rd, control)?;
        if let GiEngine::IrrCache(ic) = &mut rd.gi.engine {
            ic.set_cache(cache);
        }
    }
    Ok(())
}

/// One line about what was built, for logs and tests.
pub fn summary(gi: &Gi) -> String {
    let mut s = match &gi.engine {
        GiEngine::None => "gi none".to_string(),
        GiEngine::Path(p) => format!("gi path ({} samples)", p.samples),
        GiEngine::Fake(_) => "gi fake".to_string(),
        GiEngine::AmbOcc(a) => format!("gi ambocc ({} samples)", a.samples),
        GiEngine::Igi(g) => format!("gi igi ({} virtual lights)", g.light_count()),
        GiEngine::IrrCache(c) => {
            let (records, global) = c.counts();
            match global {
                Some(n) => format!("gi irr-cache ({records} records, {n} global photons)"),
                None => format!("gi irr-cache ({records} records)"),
            }
        }
    };
    if let Some(c) = &gi.caustics {
        s += &format!(", {} caustic photons", c.len());
    }
    s
}

/// Indirect irradiance at a diffuse shading point (Sunflow's
/// `getIrradiance`): nothing once the path has used its diffuse bounces.
pub fn irradiance(st: &ShadingState, ctx: &mut Ctx, diff: Rgb) -> Rgb {
    let rd = ctx.rd;
    if st.diffuse_depth >= rd.depths.diffuse {
        return Vec3::ZERO;
    }
    match &rd.gi.engine {
        GiEngine::None => Vec3::ZERO,
        GiEngine::Path(p) => p.irradiance(st, ctx),
        GiEngine::Fake(f) => f.irradiance(st),
        GiEngine::AmbOcc(a) => a.irradiance(st, ctx),
        GiEngine::Igi(g) => g.irradiance(st, ctx, diff),
        GiEngine::IrrCache(c) => c.irradiance(st, ctx),
    }
}

/// Caustic photons near `st` as extra light samples (diffuse part only).
pub fn caustic_samples(st: &ShadingState, ctx: &mut Ctx) {
    if let Some(c) = &ctx.rd.gi.caustics {
        c.add_samples(st, ctx);
    }
}

/// `view-caustics`: the caustic photons' diffuse lighting with a white
/// reflectance.
pub fn view_caustics(st: &mut ShadingState, ctx: &mut Ctx) -> Rgb {
    if !st.has_normal {
        return Vec3::ZERO;
    }
    st.faceforward();
    let mark = ctx.samples.len();
    caustic_samples(st, ctx);
    let mut lr = Vec3::ZERO;
    for s in &ctx.samples[mark..] {
        lr += s.diffuse * s.dir.dot(st.n);
    }
    lr / PI
}

/// `view-irradiance`: the GI engine's irradiance over π.
pub fn view_irradiance(st: &mut ShadingState, ctx: &mut Ctx) -> Rgb {
    if !st.has_normal {
        return Vec3::ZERO;
    }
    st.faceforward();
    irradiance(st, ctx, Vec3::ONE) / PI
}

/// `view-global`: what final-gather rays see here — the global photon
/// map's radiance, or (irr-cache without a map) the surface's own shader;
/// black for the other engines.
pub fn view_global(st: &mut ShadingState, ctx: &mut Ctx) -> Rgb {
    if !st.has_normal {
        return Vec3::ZERO;
    }
    st.faceforward();
    let rd = ctx.rd;
    match &rd.gi.engine {
        GiEngine::IrrCache(c) => {
            // A view-global surface shading itself would recurse forever.
            if st
                .shader
                .is_some_and(|s| matches!(rd.shaders[s as usize], Shader::ViewGlobal))
            {
                return Vec3::ZERO;
            }
            c.global_radiance(st, ctx)
        }
        _ => Vec3::ZERO,
    }
}

/// Cosine-weighted direction `i` of `n` around the shading normal, and its
/// cosine (Sunflow's hemisphere warp from `getRandom(i, 0|1, n)`).
fn cosine_dir(st: &ShadingState, i: u32, n: u32) -> (Vec3, f32) {
    let xi = st.random(i, 0, n) as f32;
    let xj = st.random(i, 1, n) as f32;
    let phi = (xi as f64 * 2.0 * std::f64::consts::PI) as f32;
    let sin_t = xj.sqrt();
    let cos_t = (1.0 - xj).sqrt();
    let w = Vec3::new(phi.cos() * sin_t, phi.sin() * sin_t, cos_t);
    (st.basis.to_world(w), cos_t)
}

/// Sunflow's `traceFinalGather`: a gather ray from `st` (none once the
/// diffuse depth is used up), its hit prepared for shading with lights and
/// specular terms off.
fn final_gather(st: &ShadingState, ctx: &mut Ctx, ray: Ray, i: u32) -> Option<ShadingState> {
    let rd = ctx.rd;
    if st.diffuse_depth >= rd.depths.diffuse {
        return None;
    }
    let hit: Hit = ctx.trace(&ray);
    if !hit.is_hit() {
        return None;
    }
    let mut g = st.final_gather(ray, hit, i);
    g.prepare(rd);
    Some(g)
}

/// Radiance of a gather hit from the surface's own shader. Sunflow's GI
/// engines call the hit's shader directly, so an `override` shader does not
/// apply here.
fn shade_own(g: &mut ShadingState, ctx: &mut Ctx) -> Rgb {
    let Some(s) = g.shader else {
        return Vec3::ZERO;
    };
    let mark = ctx.samples.len();
    let rd = ctx.rd;
    let c = rd.shade(s, g, ctx);
    ctx.samples.truncate(mark);
    if c.is_finite() {
        c
    } else {
        Vec3::ZERO
    }
}

/// Bounds of the scene's bounded instances (Sunflow's scene bounds: planes
/// and the sky have none).
fn scene_bounds(rd: &RenderData) -> (Vec3, Vec3) {
    let mut lo = Vec3::splat(f32::INFINITY);
    let mut hi = Vec3::splat(f32::NEG_INFINITY);
    for inst in &rd.world.instances {
        let Some((a, b)) = rd.world.shapes[inst.shape as usize].bounds() else {
            continue;
        };
        for k in 0..8 {
            let c = Vec3::new(
                if k & 1 == 0 { a.x } else { b.x },
                if k & 2 == 0 { a.y } else { b.y },
                if k & 4 == 0 { a.z } else { b.z },
            );
            let w = inst.xform.point_to_world(c);
            lo = lo.min(w);
            hi = hi.max(w);
        }
    }
    if lo.x > hi.x {
        return (Vec3::splat(-1.0), Vec3::splat(1.0));
    }
    (lo, hi)
}
