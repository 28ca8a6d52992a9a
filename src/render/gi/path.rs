//! `gi { type path samples N }`: Monte Carlo path tracing of the diffuse
//! interreflection. `samples` cosine-distributed gather rays at the first
//! diffuse bounce and one ray at every deeper one, each shaded by the hit
//! surface's own shader (which recurses until `trace-depths diff`).
use super::{cosine_dir, shade_own};
use crate::render::geometry::Hit;
use crate::render::lights::prepare_light_samples;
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
        if st.diffuse_depth >= ctx.rd.depths.diffuse {
            // No gather rays left at this depth (Sunflow's traceFinalGather).
            return Vec3::ZERO;
        }
        let mut irr = Vec3::ZERO;
        // The gather rays of a chunk are traced together (faster against
        // ray-marched shapes), then their hits shaded in order.
        const CHUNK: u32 = 16;
        let mut rays = [Ray::new(st.p, Vec3::Z); CHUNK as usize];
        let mut hits = [Hit::none(); CHUNK as usize];
        for first in (0..n).step_by(CHUNK as usize) {
            if ctx.interrupted() {
                break;
            }
            let len = CHUNK.min(n - first) as usize;
            for (k, ray) in rays[..len].iter_mut().enumerate() {
                *ray = Ray::new(st.p, cosine_dir(st, first + k as u32, n).0);
            }
            ctx.trace_many(&rays[..len], &mut hits[..len]);
            let mut gathered: [Option<ShadingState>; CHUNK as usize] = Default::default();
            for (k, (ray, hit)) in rays[..len].iter().zip(&hits[..len]).enumerate() {
                if hit.is_hit() {
                    let mut g = st.final_gather(*ray, *hit, first + k as u32);
                    g.prepare(ctx.rd);
                    gathered[k] = Some(g);
                }
            }
            // Their shadow rays too are tested together.
            let mark = ctx.samples.len();
            prepare_light_samples(&mut gathered[..len], ctx);
            for g in gathered[..len].iter_mut().flatten() {
                irr += shade_own(g, ctx);
            }
            ctx.samples.truncate(mark);
        }
        irr * (PI / n as f32)
    }
}
