//! `gi { type ambocc bright C dark C samples N [maxdist D] }`: ambient
//! occlusion used as the indirect term of diffuse shading.
use super::cosine_dir;
use crate::render::math::{Ray, Rgb};
use crate::render::state::ShadingState;
use crate::render::trace::Ctx;
use glam::Vec3;
use std::f32::consts::PI;

pub struct AmbOccGi {
    pub bright: Rgb,
    pub dark: Rgb,
    pub samples: u32,
    /// ∞ when unlimited.
    pub max_dist: f32,
}

impl AmbOccGi {
    /// Σ blend(bright, dark, occlusion) · π/N over cosine rays. An unlimited
    /// ray (`maxdist` 0) counts as blocked under a background, sunsky or ibl,
    /// exactly as the `amb-occ` shader does (Sunflow's infinite-sky quirk,
    /// implemented in `World::occluded`): such scenes come out `dark`.
    pub fn irradiance(&self, st: &ShadingState, ctx: &mut Ctx) -> Rgb {
        if self.samples == 0 {
            return Vec3::ZERO;
        }
        let mut sum = Vec3::ZERO;
        for i in 0..self.samples {
            if ctx.interrupted() {
                break;
            }
            let (w, _) = cosine_dir(st, i, self.samples);
            let mut r = Ray::new(st.p, w);
            r.tmax = self.max_dist;
            let tr = ctx.transmission(&r);
            sum += self.bright * tr + self.dark * (Vec3::ONE - tr);
        }
        sum * (PI / self.samples as f32)
    }
}
