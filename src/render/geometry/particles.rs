//! `particles`: many spheres of one radius (Sunflow's `ParticleSurface`),
//! in an obvhs BVH over their boxes. Shading normal = (p − centre)/r, no uv.
use super::{Hit, Surface};
use crate::render::math::{Onb, Xform};
use glam::{Vec2, Vec3, Vec3A};
use obvhs::{aabb::Aabb, BvhBuildParams};

pub struct Particles {
    /// Centres in BVH leaf order.
    centers: Vec<Vec3A>,
    radius: f32,
    bvh: obvhs::cwbvh::CwBvh,
    pub bounds: (Vec3, Vec3),
}

impl Particles {
    pub fn new(points: &[Vec3], radius: f32) -> Particles {
        let r = Vec3A::splat(radius.abs());
        let boxes: Vec<Aabb> = points
            .iter()
            .map(|p| Aabb::new(Vec3A::from(*p) - r, Vec3A::from(*p) + r))
            .collect();
        let bvh = super::bvh_build::cwbvh(&boxes, BvhBuildParams::medium_build());
        let centers = bvh
            .primitive_indices
            .iter()
            .map(|&i| Vec3A::from(points[i as usize]))
            .collect();
        let mut lo = Vec3::splat(f32::INFINITY);
        let mut hi = Vec3::splat(f32::NEG_INFINITY);
        for p in points {
            lo = lo.min(*p - Vec3::from(r));
            hi = hi.max(*p + Vec3::from(r));
        }
        Particles {
            centers,
            radius,
            bvh,
            bounds: (lo, hi),
        }
    }

    #[inline]
    fn sphere_t(&self, c: Vec3A, o: Vec3A, d: Vec3A, tmin: f32, tmax: f32) -> f32 {
        let oc = o - c;
        let a = d.dot(d) as f64;
        let b = 2.0 * d.dot(oc) as f64;
        let cc = oc.dot(oc) as f64 - (self.radius * self.radius) as f64;
        super::analytic::nearest_root_in(super::analytic::solve_quadratic(a, b, cc), tmin, tmax)
    }

    /// Closest hit; `hit.prim` is the particle (in BVH order).
    pub fn intersect(&self, o: Vec3A, d: Vec3A, tmin: f32, tmax: f32, hit: &mut Hit) -> f32 {
        if self.centers.is_empty() {
            return f32::INFINITY;
        }
        let mut best = f32::INFINITY;
        let mut which = 0u32;
        let ray = obvhs::ray::Ray::new(o, d, tmin, tmax);
        self.bvh
            .ray_traverse(ray, &mut obvhs::ray::RayHit::none(), |r, id| {
                let t = self.sphere_t(self.centers[id], o, d, tmin, r.tmax);
                if t < best {
                    best = t;
                    which = id as u32;
                }
                t
            });
        if best < f32::INFINITY {
            hit.prim = which;
        }
        best
    }

    pub fn occluded(&self, o: Vec3A, d: Vec3A, tmin: f32, tmax: f32) -> bool {
        if self.centers.is_empty() {
            return false;
        }
        let ray = obvhs::ray::Ray::new(o, d, tmin, tmax);
        !self.bvh.ray_traverse_miss(ray, |_, id| {
            self.sphere_t(self.centers[id], o, d, tmin, tmax)
        })
    }

    pub fn surface(&self, xf: &Xform, hit: &Hit, p_world: Vec3) -> Surface {
        let c = Vec3::from(self.centers[hit.prim as usize]);
        let local = (xf.point_to_object(p_world) - c) / self.radius;
        let n = xf.normal_to_world(local).normalize();
        Surface {
            n,
            ng: n,
            uv: Vec2::ZERO,
            basis: Onb::from_w(n),
            slot: 0,
        }
    }
}
