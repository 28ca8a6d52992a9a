//! `gi { type igi samples N sets S c C bias-samples B }`: instant global
//! illumination. `sets` independent sets of virtual point lights are made
//! by tracing N photons each (set k uses QMC indices k·N..); every diffuse
//! photon hit becomes a light. A shading point picks one set by its QMC
//! number and sums the lights it sees, with the geometry term clamped at
//! b = π·c / max(reflectance) to avoid the bright spots near lights; with
//! `bias-samples`, gather rays put back the energy the clamp removed.
use super::emit::{self, StoreKind};
use super::{cosine_dir, final_gather, shade_own};
use crate::render::data::RenderData;
use crate::render::math::{Ray, Rgb};
use crate::render::state::ShadingState;
use crate::render::trace::Ctx;
use crate::render::{Interrupted, RenderControl};
use glam::Vec3;
use std::f32::consts::PI;

struct Vpl {
    p: Vec3,
    n: Vec3,
    power: Rgb,
}

pub struct Igi {
    sets: Vec<Vec<Vpl>>,
    c: f32,
    bias_samples: u32,
}

impl Igi {
    #[allow(clippy::too_many_arguments)]
    pub fn build(
        rd: &RenderData,
        samples: u32,
        sets: u32,
        c: f32,
        bias_samples: u32,
        shader_override: Option<u32>,
        warnings: &mut Vec<String>,
        control: &RenderControl,
    ) -> Result<Igi, Interrupted> {
        let sets = sets.max(1);
        // Grown as sets are made: a huge `sets` must not become one
        // up-front allocation (the build's budget guard bounds the total).
        let mut out = Vec::with_capacity((sets as usize).min(1024));
        for k in 0..sets {
            // Per set: with few samples a set is quick but sets are many.
            control.check()?;
            let vpls = if samples == 0 {
                Vec::new()
            } else {
                match emit::trace(
                    rd,
                    StoreKind::Vpl,
                    samples,
                    k.wrapping_mul(samples),
                    shader_override,
                    control,
                ) {
                    Ok(hits) => hits
                        .into_iter()
                        .map(|h| Vpl {
                            p: h.p,
                            n: h.n,
                            power: h.power,
                        })
                        .collect(),
                    Err(emit::EmitError::Interrupted(e)) => return Err(e),
                    Err(e) => {
                        if k == 0 {
                            warnings.push(format!(
                                "igi: {e}; no virtual lights (Sunflow would stop here)"
                            ));
                        }
                        Vec::new()
                    }
                }
            };
            out.push(vpls);
        }
        Ok(Igi {
            sets: out,
            c,
            bias_samples,
        })
    }

    pub fn light_count(&self) -> usize {
        self.sets.iter().map(Vec::len).sum()
    }

    pub fn irradiance(&self, st: &ShadingState, ctx: &mut Ctx, diff: Rgb) -> Rgb {
        let b = PI * self.c / diff.max_element();
        let mut irr = Vec3::ZERO;
        let set = ((st.random(0, 1, 1) * self.sets.len() as f64) as usize).min(self.sets.len() - 1);
        for vpl in &self.sets[set] {
            if ctx.interrupted() {
                break;
            }
            let d = vpl.p - st.p;
            let len = d.length();
            if len <= 0.0 {
                continue;
            }
            let dir = d / len;
            let cos_l = -dir.dot(vpl.n);
            let cos_n = dir.dot(st.n);
            if cos_l > 0.0 && cos_n > 0.0 {
                let ray = Ray::between(st.p, vpl.p);
                let tr = ctx.transmission(&ray);
                if tr != Vec3::ZERO {
                    let g = cos_n * cos_l / (len * len);
                    // Sunflow's 0.25 stands in for the VPL surface's ρ/π.
                    irr += vpl.power * tr * (0.25 * g.min(b));
                }
            }
        }
        // Bias compensation: gather what the clamp cut off, only where the
        // geometry term could exceed b (r² < cos θ / b).
        let nb = if st.diffuse_depth == 0 || self.bias_samples == 0 {
            self.bias_samples
        } else {
            1
        };
        if nb == 0 {
            return irr;
        }
        let scale = PI / nb as f32;
        for i in 0..nb {
            if ctx.interrupted() {
                break;
            }
            let (w, cos_t) = cosine_dir(st, i, nb);
            let mut r = Ray::new(st.p, w);
            r.tmax = (cos_t / b).sqrt();
            let Some(mut g) = final_gather(st, ctx, r, i) else {
                continue;
            };
            if g.shader.is_none() || !g.has_normal {
                continue;
            }
            let dist = g.ray.tmax;
            let cos_hit = -w.dot(g.n);
            if cos_hit <= 0.0 {
                continue;
            }
            let gt = cos_t * cos_hit / (dist * dist);
            if gt > b {
                irr += shade_own(&mut g, ctx) * (scale * (gt - b) / gt);
            }
        }
        irr
    }
}
