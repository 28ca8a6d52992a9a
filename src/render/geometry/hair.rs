//! `hair`: Sunflow's `Hair` primitive. Each strand is a polyline of
//! `segments` segments; a segment is hit where the ray meets the plane that
//! contains the segment and faces the ray (a ray-facing ribbon), within half
//! the width of the segment axis. Beyond the ends the ribbon is rounded
//! (a disc around the end point), except at the root of a strand.
//! Segments live in an obvhs BVH over their width-grown boxes.
use super::{Hit, Surface};
use crate::render::math::{Onb, Xform};
use glam::{Vec2, Vec3, Vec3A};
use obvhs::{aabb::Aabb, BvhBuildParams};

pub struct Hair {
    /// Strand points, `segments + 1` per strand.
    points: Vec<Vec3>,
    segments: u32,
    /// Constant width (Sunflow's `widths` with no interpolation).
    width: f32,
    /// BVH leaf order → segment id (strand · segments + line).
    order: Vec<u32>,
    bvh: Option<obvhs::cwbvh::CwBvh>,
    pub bounds: (Vec3, Vec3),
}

impl Hair {
    pub fn new(points: Vec<Vec3>, segments: u32, width: f32) -> Hair {
        let segments = segments.max(1);
        let per = segments as usize + 1;
        let strands = points.len() / per;
        let half = Vec3A::splat(0.5 * width);
        let mut boxes = Vec::with_capacity(strands * segments as usize);
        let mut b = Aabb::empty();
        for s in 0..strands {
            for l in 0..segments as usize {
                let (p0, p1) = (
                    Vec3A::from(points[s * per + l]),
                    Vec3A::from(points[s * per + l + 1]),
                );
                let bx = Aabb::new(p0.min(p1) - half, p0.max(p1) + half);
                b = b.union(&bx);
                boxes.push(bx);
            }
        }
        let bvh = (!boxes.is_empty())
            .then(|| super::bvh_build::cwbvh(&boxes, BvhBuildParams::medium_build()));
        let order = bvh
            .as_ref()
            .map(|b| b.primitive_indices.clone())
            .unwrap_or_default();
        let bounds = if boxes.is_empty() {
            (Vec3::ZERO, Vec3::ZERO)
        } else {
            (Vec3::from(b.min), Vec3::from(b.max))
        };
        Hair {
            points,
            segments,
            width,
            order,
            bvh,
            bounds,
        }
    }

    /// First point index and line (segment within its strand) of segment `id`.
    #[inline]
    fn locate(&self, id: u32) -> (usize, u32) {
        let (strand, line) = (id / self.segments, id % self.segments);
        ((strand * (self.segments + 1) + line) as usize, line)
    }

    /// Ray parameter and position along the segment (0..1) of a hit on
    /// segment `id`, as the reference computes them (f32).
    #[inline]
    fn segment_hit(&self, id: u32, o: Vec3, d: Vec3, tmin: f32, tmax: f32) -> Option<(f32, f32)> {
        let (v0, line) = self.locate(id);
        let (a, b) = (self.points[v0], self.points[v0 + 1]);
        let v = b - a;
        // Normal of the plane through the segment that faces the ray.
        let n = d.cross(v).cross(v);
        let t = n.dot(a - o) * (1.0 / n.dot(d));
        if !(t > tmin && t < tmax) {
            return None;
        }
        let p = o + d * t;
        let q = v.dot(p - a) / v.dot(v);
        let r2 = 0.25 * self.width * self.width;
        let (dist2, q) = if q <= 0.0 {
            // No rounded cap at the root of a strand.
            if line == 0 {
                return None;
            }
            ((a - p).length_squared(), 0.0)
        } else if q >= 1.0 {
            ((b - p).length_squared(), 1.0)
        } else {
            ((a + v * q - p).length_squared(), q)
        };
        (dist2 < r2).then_some((t, q))
    }

    /// Closest hit: `hit.prim` = segment id, `hit.v` = position along it.
    pub fn intersect(&self, o: Vec3A, d: Vec3A, tmin: f32, tmax: f32, hit: &mut Hit) -> f32 {
        let Some(bvh) = &self.bvh else {
            return f32::INFINITY;
        };
        let d = super::positive_zeros(d);
        let (o3, d3) = (Vec3::from(o), Vec3::from(d));
        let mut best = f32::INFINITY;
        let ray = obvhs::ray::Ray::new(o, d, tmin, tmax);
        bvh.ray_traverse(ray, &mut obvhs::ray::RayHit::none(), |r, k| {
            let id = self.order[k];
            match self.segment_hit(id, o3, d3, tmin, r.tmax) {
                Some((t, q)) if t < best => {
                    best = t;
                    hit.prim = id;
                    hit.u = 0.0;
                    hit.v = q;
                    t
                }
                _ => f32::INFINITY,
            }
        });
        best
    }

    pub fn occluded(&self, o: Vec3A, d: Vec3A, tmin: f32, tmax: f32) -> bool {
        let Some(bvh) = &self.bvh else {
            return false;
        };
        let d = super::positive_zeros(d);
        let (o3, d3) = (Vec3::from(o), Vec3::from(d));
        let ray = obvhs::ray::Ray::new(o, d, tmin, tmax);
        !bvh.ray_traverse_miss(ray, |_, k| {
            match self.segment_hit(self.order[k], o3, d3, tmin, tmax) {
                Some((t, _)) => t,
                None => f32::INFINITY,
            }
        })
    }

    /// Object-space tangent at `q` along segment `id`: the segment direction,
    /// blended with the neighbouring segment's over the half next to it
    /// (except on a strand's first and last segment), as in the reference.
    fn tangent(&self, id: u32, q: f32) -> Vec3 {
        let (v0, line) = self.locate(id);
        let p = &self.points;
        let cur = (p[v0 + 1] - p[v0]).normalize();
        if line == 0 || line == self.segments - 1 {
            return cur;
        }
        if q <= 0.5 {
            let prev = (p[v0] - p[v0 - 1]).normalize();
            let t = q + 0.5;
            prev * (1.0 - t) + cur * t
        } else {
            let next = (p[v0 + 2] - p[v0 + 1]).normalize();
            let t = 1.0 - (q - 0.5);
            next * (1.0 - t) + cur * t
        }
    }

    /// Frame at a hit: `v` along the strand, `w` (the normal) toward the
    /// viewer, perpendicular to the strand. uv = (0, position along the
    /// strand).
    pub fn surface(&self, xf: &Xform, hit: &Hit, ray_d: Vec3) -> Surface {
        let tan = xf.vector_to_world(self.tangent(hit.prim, hit.v));
        let b = Onb::from_wv(tan, -ray_d);
        // Sunflow builds the basis around the tangent and swaps v and w.
        let basis = Onb {
            u: b.u,
            v: b.w,
            w: b.v,
        };
        let n = basis.w;
        let line = hit.prim % self.segments;
        Surface {
            n,
            ng: n,
            uv: Vec2::new(0.0, (line as f32 + hit.v) / self.segments as f32),
            basis,
            slot: 0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn strand() -> Hair {
        // One strand of two segments along +x, then bending to +y.
        Hair::new(
            vec![
                Vec3::new(0.0, 0.0, 0.0),
                Vec3::new(1.0, 0.0, 0.0),
                Vec3::new(1.0, 1.0, 0.0),
            ],
            2,
            0.2,
        )
    }

    #[test]
    fn ribbon_faces_the_ray() {
        let h = strand();
        let mut hit = Hit::none();
        // Straight down onto the first segment, 0.05 off its axis.
        let o = Vec3A::new(0.25, 0.05, 5.0);
        let t = h.intersect(o, -Vec3A::Z, 0.0, f32::INFINITY, &mut hit);
        assert!((t - 5.0).abs() < 1e-5, "t = {t}");
        assert_eq!(hit.prim, 0);
        assert!((hit.v - 0.25).abs() < 1e-5);
        // 0.15 off the axis: outside the half width 0.1.
        let o = Vec3A::new(0.25, 0.15, 5.0);
        let t = h.intersect(o, -Vec3A::Z, 0.0, f32::INFINITY, &mut Hit::none());
        assert!(t.is_infinite());
        // Seen along z from the side (ray along y): the ribbon turns to face it.
        let o = Vec3A::new(0.5, -3.0, 0.05);
        let t = h.intersect(o, Vec3A::Y, 0.0, f32::INFINITY, &mut hit);
        assert!((t - 3.0).abs() < 1e-5, "t = {t}");
        assert!(h.occluded(o, Vec3A::Y, 0.0, 10.0));
        assert!(!h.occluded(o, Vec3A::Y, 0.0, 2.0));
    }

    #[test]
    fn rounded_tip_but_flat_root() {
        let h = strand();
        // Beyond the root (x < 0): no cap.
        let t = h.intersect(
            Vec3A::new(-0.05, 0.0, 5.0),
            -Vec3A::Z,
            0.0,
            9.0,
            &mut Hit::none(),
        );
        assert!(t.is_infinite());
        // Beyond the tip (y > 1): a disc of radius 0.1.
        let mut hit = Hit::none();
        let t = h.intersect(Vec3A::new(1.0, 1.05, 5.0), -Vec3A::Z, 0.0, 9.0, &mut hit);
        assert!((t - 5.0).abs() < 1e-5);
        assert_eq!((hit.prim, hit.v), (1, 1.0));
    }

    #[test]
    fn frame_follows_the_strand_and_faces_the_viewer() {
        let h = strand();
        let xf = Xform::new(glam::Mat4::IDENTITY);
        let d = -Vec3::Z;
        let s = h.surface(
            &xf,
            &Hit {
                t: 5.0,
                inst: 0,
                prim: 0,
                u: 0.0,
                v: 0.5,
            },
            d,
        );
        assert!((s.basis.v - Vec3::X).length() < 1e-5);
        assert!((s.n - Vec3::Z).length() < 1e-5);
        assert!((s.uv.y - 0.25).abs() < 1e-6);
    }
}
