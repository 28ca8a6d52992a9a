//! `gi { type path samples N }`: Monte Carlo path tracing of the diffuse
//! interreflection. `samples` cosine-distributed gather rays at the first
//! diffuse bounce and one ray at every deeper one, each shaded by the hit
//! surface's own shader (which recurses until `trace-depths diff`).
use super::{cosine_dir, final_gather, shade_own};
use crate::render::math::{Ray, Rgb};
use crate::render::state::ShadingState;
use crate::render::trace::Ctx;
use glam::Vec3;
use std::f32::consts::PI;

pub struct PathGi {
    pub samples: u32,
}

impl PathGi {
    pub fn irradiance(&self, st: &ShadingState, ctx: &mut Ctx) -> Rgb {
        if self.samples == 0 {
            return Vec3::ZERO;
        }
        let n = if st.diffuse_depth == 0 {
            self.samples
        } else {
            1
        };
        let mut irr = Vec3::ZERO;
        for i in 0..n {
            let (w, _) = cosine_dir(st, i, n);
            if let Some(mut g) = final_gather(st, ctx, Ray::new(st.p, w), i) {
                irr += shade_own(&mut g, ctx);
            }
        }
        irr * (PI / n as f32)
    }
}
