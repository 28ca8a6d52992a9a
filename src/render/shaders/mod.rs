//! Surface shaders, one enum variant per Sunflow shader plugin, plus the
//! emitters of primitive lights, each built from its description here
//! ([`Shader::from_desc`]). `RenderData::shade` (in `trace.rs`) is the single
//! dispatch point of shading, [`Shader::scatter_photon`] of photon tracing.
mod debug;
mod specular;

use super::math::Rgb;
use super::state::ShadingState;
use super::textures::Texture;
use super::trace::Ctx;
use super::RenderError;
use crate::scene::{AssetPath, ShaderKind};
use glam::Vec3;
use std::sync::Arc;

pub type Tex = Option<Arc<Texture>>;

pub enum Shader {
    Diffuse {
        color: Rgb,
        tex: Tex,
    },
    Phong {
        diffuse: Rgb,
        tex: Tex,
        specular: Rgb,
        power: f32,
        samples: u32,
    },
    AmbientOcclusion {
        bright: Rgb,
        tex: Tex,
        dark: Rgb,
        samples: u32,
        /// ∞ when unlimited (see [`World::occluded`](super::geometry::World::occluded)).
        max_dist: f32,
    },
    Mirror {
        color: Rgb,
    },
    Glass {
        eta: f32,
        color: Rgb,
        absorption_distance: f32,
        absorption_color: Rgb,
    },
    Shiny {
        diffuse: Rgb,
        tex: Tex,
        shiny: f32,
    },
    Ward {
        diffuse: Rgb,
        tex: Tex,
        specular: Rgb,
        ax: f32,
        ay: f32,
        samples: u32,
    },
    Constant {
        color: Rgb,
    },
    Uber {
        diffuse: Rgb,
        diffuse_tex: Tex,
        diffuse_blend: f32,
        specular: Rgb,
        specular_tex: Tex,
        specular_blend: f32,
        glossyness: f32,
        samples: u32,
    },
    Wireframe {
        line: Rgb,
        fill: Rgb,
        cos_width: f32,
    },
    /// Photon-map / GI views (`view-caustics`, `view-irradiance`,
    /// `view-global`), computed by the GI module.
    ViewCaustics,
    ViewIrradiance,
    ViewGlobal,
    ShowInstanceId,
    ShowNormals,
    ShowUvs,
    ShowPrimitiveId,
    QuickGray,
    Simple,
    /// The built-in shader of `hair` instances without a shader of their
    /// own (Sunflow's `Hair.getRadiance`).
    Hair,
    /// One-sided area-light emitter (mesh light, sphere light).
    Emitter {
        radiance: Rgb,
    },
    /// The cornell box walls (diffuse) and its emitting ceiling patch.
    CornellBox {
        light: u32,
    },
    /// `background { color }`, seen by camera rays only.
    Background {
        color: Rgb,
    },
    /// The sky of a sunsky or ibl light (lights index), seen wherever
    /// emitters are included.
    Sky {
        light: u32,
    },
}

impl Shader {
    /// The render shader for a shader description; `load_texture` loads the
    /// texture a description names (through the build's texture cache).
    pub fn from_desc(
        kind: &ShaderKind,
        load_texture: impl Fn(&Option<AssetPath>) -> Result<Tex, RenderError>,
    ) -> Result<Shader, RenderError> {
        Ok(match kind {
            ShaderKind::Diffuse { diffuse, texture } => Shader::Diffuse {
                color: Rgb::from(*diffuse),
                tex: load_texture(texture)?,
            },
            ShaderKind::Phong {
                diffuse,
                texture,
                specular,
                power,
                samples,
            } => Shader::Phong {
                diffuse: Rgb::from(*diffuse),
                tex: load_texture(texture)?,
                specular: Rgb::from(*specular),
                power: *power,
                samples: *samples,
            },
            ShaderKind::AmbientOcclusion {
                bright,
                texture,
                dark,
                samples,
                max_dist,
            } => Shader::AmbientOcclusion {
                bright: Rgb::from(*bright),
                tex: load_texture(texture)?,
                dark: Rgb::from(*dark),
                samples: *samples,
                max_dist: if *max_dist <= 0.0 {
                    f32::INFINITY
                } else {
                    *max_dist
                },
            },
            ShaderKind::Mirror { color } => Shader::Mirror {
                color: Rgb::from(*color),
            },
            ShaderKind::Glass {
                eta,
                color,
                absorption_distance,
                absorption_color,
            } => Shader::Glass {
                eta: *eta,
                color: Rgb::from(*color),
                absorption_distance: *absorption_distance,
                absorption_color: Rgb::from(*absorption_color),
            },
            ShaderKind::Shiny {
                diffuse,
                texture,
                shiny,
            } => Shader::Shiny {
                diffuse: Rgb::from(*diffuse),
                tex: load_texture(texture)?,
                shiny: *shiny,
            },
            ShaderKind::Ward {
                diffuse,
                texture,
                specular,
                roughness_x,
                roughness_y,
                samples,
            } => Shader::Ward {
                diffuse: Rgb::from(*diffuse),
                tex: load_texture(texture)?,
                specular: Rgb::from(*specular),
                ax: *roughness_x,
                ay: *roughness_y,
                samples: *samples,
            },
            ShaderKind::Constant { color } => Shader::Constant {
                color: Rgb::from(*color),
            },
            ShaderKind::Uber {
                diffuse,
                diffuse_texture,
                diffuse_blend,
                specular,
                specular_texture,
                specular_blend,
                glossyness,
                samples,
            } => Shader::Uber {
                diffuse: Rgb::from(*diffuse),
                diffuse_tex: load_texture(diffuse_texture)?,
                diffuse_blend: *diffuse_blend,
                specular: Rgb::from(*specular),
                specular_tex: load_texture(specular_texture)?,
                specular_blend: *specular_blend,
                glossyness: *glossyness,
                samples: *samples,
            },
            ShaderKind::Wireframe { line, fill, width } => Shader::Wireframe {
                line: Rgb::from(*line),
                fill: Rgb::from(*fill),
                cos_width: width.cos(),
            },
            ShaderKind::ViewCaustics => Shader::ViewCaustics,
            ShaderKind::ViewIrradiance => Shader::ViewIrradiance,
            ShaderKind::ViewGlobal => Shader::ViewGlobal,
            ShaderKind::ShowInstanceId => Shader::ShowInstanceId,
            ShaderKind::ShowNormals => Shader::ShowNormals,
            ShaderKind::ShowUvs => Shader::ShowUvs,
            ShaderKind::ShowPrimitiveId => Shader::ShowPrimitiveId,
            ShaderKind::QuickGray => Shader::QuickGray,
            ShaderKind::Simple => Shader::Simple,
        })
    }
}

impl Shader {
    /// Whether the surface blocks shadow rays completely. In the reference
    /// Sunflow build, glass lets light through unless its absorption colour
    /// is white; every other shader is opaque. (It also treats textures with
    /// transparent texels as see-through; textures here carry no alpha.)
    pub fn is_opaque(&self) -> bool {
        match self {
            Shader::Glass {
                absorption_color, ..
            } => *absorption_color == Vec3::ONE,
            _ => true,
        }
    }

    /// Whether `radiance` begins with `faceforward` and the light samples
    /// (so they can be gathered ahead, see `lights::prepare_light_samples`).
    pub fn samples_lights_first(&self) -> bool {
        matches!(self, Shader::Diffuse { .. } | Shader::Phong { .. })
    }

    /// Shadow opacity of a see-through surface.
    pub fn opacity(&self) -> Rgb {
        match self {
            Shader::Glass {
                absorption_color, ..
            } => *absorption_color,
            _ => Vec3::ONE,
        }
    }

    pub fn radiance(&self, st: &mut ShadingState, ctx: &mut Ctx) -> Rgb {
        match self {
            Shader::Diffuse { color, tex } => {
                let d = tex_or(tex, *color, st);
                st.faceforward();
                st.init_light_samples(ctx);
                st.diffuse(ctx, d)
            }
            Shader::Phong {
                diffuse,
                tex,
                specular,
                power,
                samples,
            } => {
                let d = tex_or(tex, *diffuse, st);
                st.faceforward();
                st.init_light_samples(ctx);
                st.diffuse(ctx, d) + st.specular_phong(ctx, *specular, *power, *samples)
            }
            Shader::AmbientOcclusion {
                bright,
                tex,
                dark,
                samples,
                max_dist,
            } => {
                let b = tex_or(tex, *bright, st);
                st.occlusion(ctx, *samples, *max_dist, b, *dark)
            }
            Shader::Mirror { color } => specular::mirror(*color, st, ctx),
            Shader::Glass {
                eta,
                color,
                absorption_distance,
                absorption_color,
            } => specular::glass(
                *eta,
                *color,
                *absorption_distance,
                *absorption_color,
                st,
                ctx,
            ),
            Shader::Shiny {
                diffuse,
                tex,
                shiny,
            } => {
                let d = tex_or(tex, *diffuse, st);
                specular::shiny(d, *shiny, st, ctx)
            }
            Shader::Ward {
                diffuse,
                tex,
                specular,
                ax,
                ay,
                samples,
            } => {
                let d = tex_or(tex, *diffuse, st);
                specular::ward(d, *specular, *ax, *ay, *samples, st, ctx)
            }
            Shader::Constant { color } => *color,
            Shader::Hair => hair(st, ctx),
            Shader::Uber {
                diffuse,
                diffuse_tex,
                diffuse_blend,
                specular,
                specular_tex,
                specular_blend,
                glossyness,
                samples,
            } => {
                let d = blend_tex(diffuse_tex, *diffuse, *diffuse_blend, st);
                let s = blend_tex(specular_tex, *specular, *specular_blend, st);
                specular::uber(d, s, *glossyness, *samples, st, ctx)
            }
            Shader::Wireframe {
                line,
                fill,
                cos_width,
            } => debug::wireframe(*line, *fill, *cos_width, st, ctx),
            Shader::ViewCaustics => super::gi::view_caustics(st, ctx),
            Shader::ViewIrradiance => super::gi::view_irradiance(st, ctx),
            Shader::ViewGlobal => super::gi::view_global(st, ctx),
            Shader::ShowInstanceId => debug::instance_id(st),
            Shader::ShowNormals => debug::normals(st),
            Shader::ShowUvs => debug::uvs(st),
            Shader::ShowPrimitiveId => debug::primitive_id(st),
            Shader::QuickGray => {
                if !st.has_normal {
                    // Applied (as an override) to the background or sky: show
                    // that surface's own shader instead, as Sunflow does.
                    return match st.shader {
                        Some(s) if !std::ptr::eq(&ctx.rd.shaders[s as usize], self) => {
                            ctx.rd.shade(s, st, ctx)
                        }
                        _ => Vec3::ZERO,
                    };
                }
                st.faceforward();
                st.init_light_samples(ctx);
                st.diffuse(ctx, Vec3::splat(0.5))
            }
            Shader::Simple => {
                if !st.has_normal {
                    return Vec3::ZERO;
                }
                Vec3::splat(st.ray.d.dot(st.n).abs())
            }
            Shader::Emitter { radiance } => {
                if !st.include_lights {
                    return Vec3::ZERO;
                }
                st.faceforward();
                if st.behind {
                    Vec3::ZERO
                } else {
                    *radiance
                }
            }
            Shader::CornellBox { light } => ctx.rd.cornell_radiance(*light, st, ctx),
            Shader::Background { color } => *color,
            Shader::Sky { light } => ctx.rd.sky_radiance(*light, st.ray.d),
        }
    }
}

#[inline]
fn tex_or(tex: &Tex, color: Rgb, st: &ShadingState) -> Rgb {
    match tex {
        Some(t) => t.lookup(st.uv.x, st.uv.y),
        None => color,
    }
}

#[inline]
fn blend_tex(tex: &Tex, color: Rgb, blend: f32, st: &ShadingState) -> Rgb {
    match tex {
        Some(t) => color.lerp(t.lookup(st.uv.x, st.uv.y), blend),
        None => color,
    }
}

/// Kajiya-Kay style hair: diffuse ∝ sin(tangent, light), specular ∝
/// sin(tangent, half vector)¹⁰, both unnormalised as in the reference, then
/// faded toward what lies behind by the position along the segment (the
/// reference blends with a straight-through ray by the hit's v).
fn hair(st: &mut ShadingState, ctx: &mut Ctx) -> Rgb {
    st.init_light_samples(ctx);
    let v = -st.ray.d;
    let t = st.basis.v;
    let (mut diff, mut spec) = (Vec3::ZERO, Vec3::ZERO);
    for ls in &ctx.samples[st.samples.0..st.samples.1] {
        let tl = t.dot(ls.dir);
        diff += ls.diffuse * (1.0 - tl * tl).max(0.0).sqrt();
        let h = (v + ls.dir).normalize();
        let th = t.dot(h);
        spec += ls.specular * (1.0 - th * th).max(0.0).sqrt().powi(10);
    }
    let c = diff + spec;
    let q = st.hit.v;
    let behind = super::math::Ray::new(st.refraction_origin(), st.ray.d.normalize());
    let through = ctx.trace_refraction(st, behind, 0);
    c * (1.0 - q) + through * q
}
