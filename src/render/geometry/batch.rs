//! Batched ray queries: many rays traced or shadow-tested at once, so that
//! rays reaching a ray-marched shape (julia) are marched side by side in
//! SIMD lanes (see [`julia::Julia::intersect_many`]). Everything else is
//! traced ray by ray as [`World::trace_at`] and [`World::occluded`] do, and
//! the answers equal theirs.
use super::{julia, positive_zeros, Hit, Shape, World};
use crate::render::math::Ray;
use glam::Vec3A;

/// Reusable buffers of [`World::trace_many`] and [`World::occluded_many`].
#[derive(Default)]
pub struct MarchScratch {
    /// (ray index, instance) pairs left to march.
    pending: Vec<(u32, u32)>,
    rays: Vec<julia::MarchRay>,
    ts: Vec<f32>,
}

impl World {
    /// Closest hits of several rays: `hits[k]` is `trace_at(&rays[k], time)`.
    /// Rays reaching a ray-marched shape are marched together (see
    /// [`julia::Julia::intersect_many`]) after everything else is traced.
    pub fn trace_many(
        &self,
        rays: &[Ray],
        time: f32,
        hits: &mut [Hit],
        scratch: &mut MarchScratch,
    ) {
        debug_assert_eq!(rays.len(), hits.len());
        if !self.any_marched {
            for (r, h) in rays.iter().zip(hits.iter_mut()) {
                *h = self.trace_at(r, time);
            }
            return;
        }
        scratch.pending.clear();
        for (k, (r, h)) in rays.iter().zip(hits.iter_mut()).enumerate() {
            *h = self.closest(r, time, |i| {
                let defer = self.marched[i as usize];
                if defer {
                    scratch.pending.push((k as u32, i));
                }
                defer
            });
        }
        // Every pending ray is marched up to its nearest other hit; the
        // march does not depend on tmax, so the nearest of all is the same.
        self.march_pending(rays, time, scratch, |k| hits[k].t.min(rays[k].tmax));
        for (n, &(k, i)) in scratch.pending.iter().enumerate() {
            let (h, t) = (&mut hits[k as usize], scratch.ts[n]);
            if t < h.t.min(rays[k as usize].tmax) {
                *h = Hit {
                    t,
                    inst: i,
                    ..Hit::none()
                };
            }
        }
        for (r, h) in rays.iter().zip(hits.iter_mut()) {
            *h = self.or_infinite(r, *h);
        }
    }

    /// Marches `scratch.pending` (ray index, instance) pairs, each up to
    /// `tmax(ray index)`: afterwards `scratch.ts[n]` is the hit t of pair n
    /// (the pairs are reordered, grouped by shape).
    fn march_pending(
        &self,
        rays: &[Ray],
        time: f32,
        scratch: &mut MarchScratch,
        tmax: impl Fn(usize) -> f32,
    ) {
        let MarchScratch {
            pending,
            rays: marches,
            ts,
        } = scratch;
        let shape_of = |&(_, i): &(u32, u32)| self.instances[i as usize].shape;
        pending.sort_unstable_by_key(shape_of);
        ts.clear();
        ts.resize(pending.len(), f32::INFINITY);
        let mut start = 0;
        for run in pending.chunk_by(|a, b| shape_of(a) == shape_of(b)) {
            marches.clear();
            marches.extend(run.iter().map(|&(k, i)| {
                let (r, inst) = (&rays[k as usize], &self.instances[i as usize]);
                let d = positive_zeros(Vec3A::from(r.d));
                let (lo, ld) = Self::local(inst, Vec3A::from(r.o), d, time);
                julia::MarchRay {
                    o: lo.into(),
                    d: positive_zeros(ld).into(),
                    tmin: r.tmin,
                    tmax: tmax(k as usize),
                }
            }));
            let Shape::Julia(j) = &self.shapes[shape_of(&run[0]) as usize] else {
                unreachable!("only julia shapes are marched");
            };
            j.intersect_many(marches, &mut ts[start..start + run.len()]);
            start += run.len();
        }
    }

    /// [`World::occluded`] of several rays: `blocked[k]` for `rays[k]`.
    /// Rays that only a ray-marched shape may block are marched together
    /// (see [`julia::Julia::intersect_many`]).
    pub fn occluded_many(
        &self,
        rays: &[Ray],
        hint: &mut u32,
        skip: u32,
        time: f32,
        blocked: &mut [bool],
        scratch: &mut MarchScratch,
    ) {
        debug_assert_eq!(rays.len(), blocked.len());
        if !self.any_marched {
            for (r, b) in rays.iter().zip(blocked.iter_mut()) {
                *b = self.occluded(r, hint, skip, time);
            }
            return;
        }
        scratch.pending.clear();
        for (k, (r, b)) in rays.iter().zip(blocked.iter_mut()).enumerate() {
            let mark = scratch.pending.len();
            *b = self.first_blocker(
                r,
                hint,
                skip,
                time,
                |_, blocks| blocks,
                |i| {
                    let defer = self.marched[i as usize] && i != skip;
                    if defer {
                        scratch.pending.push((k as u32, i));
                    }
                    defer
                },
            );
            if *b {
                // Blocked already: nothing left to march for this ray.
                scratch.pending.truncate(mark);
            }
        }
        self.march_pending(rays, time, scratch, |k| rays[k].tmax);
        for (n, &(k, i)) in scratch.pending.iter().enumerate() {
            if scratch.ts[n] < rays[k as usize].tmax && !blocked[k as usize] {
                blocked[k as usize] = true;
                *hint = i;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::geometry::analytic::PlaneShape;
    use crate::render::geometry::Instance;
    use crate::render::math::Xform;
    use glam::{Mat4, Vec3};

    fn instance(shape: u32, m: Mat4) -> Instance {
        Instance {
            shape,
            xform: Xform::new(m),
            shaders: vec![None],
            modifiers: Vec::new(),
            motion: None,
        }
    }

    #[test]
    fn batched_queries_answer_as_single_ones() {
        // Two julia instances (one scaled and turned), a sphere in front of
        // part of them and a floor plane.
        let shapes = vec![
            Shape::Julia(julia::Julia::new([-0.125, -0.256, 0.847, 0.0895], 8, 1e-3)),
            Shape::Sphere,
            Shape::Plane(PlaneShape {
                center: Vec3::new(0.0, -2.0, 0.0),
                normal: Vec3::Y,
                uv_axes: None,
            }),
        ];
        let instances = vec![
            instance(0, Mat4::IDENTITY),
            instance(
                0,
                Mat4::from_translation(Vec3::new(0.0, 0.0, 4.0))
                    * Mat4::from_rotation_y(0.7)
                    * Mat4::from_scale(Vec3::splat(1.5)),
            ),
            instance(
                1,
                Mat4::from_translation(Vec3::new(-2.5, 0.5, 1.0))
                    * Mat4::from_scale(Vec3::splat(0.6)),
            ),
            instance(2, Mat4::IDENTITY),
        ];
        let world = World::new(shapes, instances);
        let mut rays = Vec::new();
        for k in 0..40 {
            let a = k as f32 * 0.157;
            let o = Vec3::new(-6.0, 1.5 * a.sin(), 2.0 + 3.0 * a.cos());
            let mut r = Ray::new(
                o,
                (Vec3::new(0.0, -0.3, 2.0 + 2.6 * a.sin()) - o).normalize(),
            );
            if k % 4 == 1 {
                r.tmax = 5.5; // ends short of some hits
            }
            rays.push(r);
        }
        let mut scratch = MarchScratch::default();
        let mut hits = vec![Hit::none(); rays.len()];
        world.trace_many(&rays, 0.0, &mut hits, &mut scratch);
        let mut blocked = vec![false; rays.len()];
        let mut hint = Hit::NONE_INST;
        world.occluded_many(
            &rays,
            &mut hint,
            Hit::NONE_INST,
            0.0,
            &mut blocked,
            &mut scratch,
        );
        let mut seen = [0; 4];
        for (k, r) in rays.iter().enumerate() {
            let single = world.trace_at(r, 0.0);
            assert_eq!(
                (hits[k].inst, hits[k].t.to_bits()),
                (single.inst, single.t.to_bits()),
                "ray {k}"
            );
            let mut h = Hit::NONE_INST;
            assert_eq!(
                blocked[k],
                world.occluded(r, &mut h, Hit::NONE_INST, 0.0),
                "ray {k}"
            );
            assert_eq!(blocked[k], single.is_hit());
            if single.is_hit() {
                seen[single.inst as usize] += 1;
            }
        }
        // The fan meets both fractals, the sphere and the floor.
        assert!(seen.iter().all(|&n| n > 0), "hits per instance {seen:?}");
    }
}
