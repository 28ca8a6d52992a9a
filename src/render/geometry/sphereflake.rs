//! Sunflow's `sphereflake`: a sphere of radius r carrying nine spheres of
//! radius r/3 at distance 4r/3 (six in a ring just below its equator, three
//! above), each of which carries nine more, `level` times. Every sphere
//! points its own ring axis away from its parent.
//!
//! A sphere of level L together with all its descendants lies inside a
//! sphere of radius r·(1 + (3^(L+1) − 3)/3^(L+1)) (a geometric series), so
//! the hierarchy is its own bounding-sphere tree: a ray that misses a bound
//! skips the whole subtree. Children are visited nearest bound first, so
//! a hit found early culls most of the rest.
use super::Surface;
use crate::render::math::{Onb, Xform};
use glam::Vec3;

pub const MAX_LEVEL: usize = 20;

#[derive(Clone, Debug)]
pub struct Sphereflake {
    level: u32,
    axis: Vec3,
    radius: f32,
    /// Bound radius / sphere radius − 1 per level.
    bound_offset: [f32; MAX_LEVEL + 1],
    /// Child directions in the parent's frame: x along the parent's axis,
    /// (y, z) across it.
    pattern: [Vec3; 9],
}

/// The closest hit so far while descending.
struct Best {
    tmax: f32,
    centre: Vec3,
    hit: bool,
}

impl Sphereflake {
    pub fn new(level: u32, axis: Vec3, radius: f32) -> Sphereflake {
        let mut bound_offset = [0.0; MAX_LEVEL + 1];
        let mut r = 3.0f64;
        for b in bound_offset.iter_mut() {
            *b = ((r - 3.0) / r) as f32;
            r *= 3.0;
        }
        let mut pattern = [Vec3::ZERO; 9];
        // Lower ring: six at 60° steps; upper ring: three at 120° steps,
        // starting half a lower step back from a full turn.
        let (dl, du) = (
            2.0 * std::f64::consts::PI / 6.0,
            2.0 * std::f64::consts::PI / 3.0,
        );
        let mut a = 0.0f64;
        for p in pattern.iter_mut().take(6) {
            *p = Vec3::new(-0.3, a.sin() as f32, a.cos() as f32);
            a += dl;
        }
        a -= dl / 2.0;
        for p in pattern.iter_mut().skip(6) {
            *p = Vec3::new(0.7, a.sin() as f32, a.cos() as f32);
            a += du;
        }
        for p in pattern.iter_mut() {
            *p *= 1.0 / p.length();
        }
        let axis = if axis.length_squared() > 0.0 {
            axis.normalize()
        } else {
            Vec3::Z
        };
        Sphereflake {
            level: level.min(MAX_LEVEL as u32),
            axis,
            radius: radius.abs(),
            bound_offset,
            pattern,
        }
    }

    pub fn bounds(&self) -> (Vec3, Vec3) {
        let r = self.radius * (1.0 + self.bound_offset[self.level as usize]);
        (Vec3::splat(-r), Vec3::splat(r))
    }

    /// Closest hit t in (tmin, tmax), ∞ for none; the hit sphere's
    /// object-space centre goes to `centre` (the shading normal needs it).
    pub fn intersect(&self, o: Vec3, d: Vec3, tmin: f32, tmax: f32, centre: &mut Vec3) -> f32 {
        let mut best = Best {
            tmax,
            centre: Vec3::ZERO,
            hit: false,
        };
        let ray = FlakeRay::new(o, d, tmin);
        if !self.root_bound(&ray, tmax) {
            return f32::INFINITY;
        }
        self.descend(
            &ray,
            &mut best,
            false,
            self.level,
            Vec3::ZERO,
            self.axis,
            self.radius,
        );
        if best.hit {
            *centre = best.centre;
            best.tmax
        } else {
            f32::INFINITY
        }
    }

    /// Whether any sphere meets the ray within (tmin, tmax).
    pub fn occluded(&self, o: Vec3, d: Vec3, tmin: f32, tmax: f32) -> bool {
        let mut best = Best {
            tmax,
            centre: Vec3::ZERO,
            hit: false,
        };
        let ray = FlakeRay::new(o, d, tmin);
        if !self.root_bound(&ray, tmax) {
            return false;
        }
        self.descend(
            &ray,
            &mut best,
            true,
            self.level,
            Vec3::ZERO,
            self.axis,
            self.radius,
        );
        best.hit
    }

    fn root_bound(&self, ray: &FlakeRay, tmax: f32) -> bool {
        let br = self.radius * (1.0 + self.bound_offset[self.level as usize]);
        let b = -ray.d.dot(ray.o);
        ray.bound(b, ray.o.dot(ray.o), br, tmax).is_some()
    }

    /// Tests the sphere (c, r) of `level` and its subtree, assuming its bound
    /// was already hit. Returns true to stop (any-hit mode found one).
    #[allow(clippy::too_many_arguments)]
    fn descend(
        &self,
        ray: &FlakeRay,
        best: &mut Best,
        any: bool,
        level: u32,
        c: Vec3,
        dir: Vec3,
        r: f32,
    ) -> bool {
        let vc = c - ray.o;
        let b = ray.d.dot(vc);
        let vcd = vc.dot(vc);
        if let Some(t) = ray.sphere(b, vcd, r, best.tmax) {
            best.tmax = t;
            best.centre = c;
            best.hit = true;
            if any {
                return true;
            }
        }
        if level == 0 {
            return false;
        }
        // Children: centre, direction and entry t of each bound that the
        // ray meets before the current closest hit.
        // Child directions are unit by construction.
        let basis = Onb::from_unit_w(dir);
        let nr = r * (1.0 / 3.0);
        let scale = r + nr;
        let br = nr * (1.0 + self.bound_offset[level as usize - 1]);
        let mut kids = [(0.0f32, Vec3::ZERO, Vec3::ZERO); 9];
        let mut n = 0;
        for p in &self.pattern {
            // The ring coordinates map to (−v, u) of Sunflow's basis around
            // the axis (found by matching its renders).
            let nd = basis.w * p.x - basis.v * p.y + basis.u * p.z;
            let nc = c + nd * scale;
            let vc = nc - ray.o;
            let b = ray.d.dot(vc);
            if let Some(t1) = ray.bound(b, vc.dot(vc), br, best.tmax) {
                // Insertion sort by entry t: nearest subtree first.
                let mut k = n;
                while k > 0 && kids[k - 1].0 > t1 {
                    kids[k] = kids[k - 1];
                    k -= 1;
                }
                kids[k] = (t1, nc, nd);
                n += 1;
            }
        }
        for &(t1, nc, nd) in &kids[..n] {
            if t1 >= best.tmax {
                break;
            }
            if self.descend(ray, best, any, level - 1, nc, nd, nr) {
                return true;
            }
        }
        false
    }

    /// Shading frame at world point `p_world` on the sphere centred at
    /// object-space `centre`; uv and tangent as for the unit sphere.
    pub fn surface(xf: &Xform, p_world: Vec3, centre: Vec3) -> Surface {
        super::analytic::sphere_frame(xf, (xf.point_to_object(p_world) - centre).normalize())
    }
}

/// The object-space ray with 1/|d|² cached for the sphere tests, which are
/// written relative to the sphere centre: with vc = c − o and b = d·vc the
/// roots are (b ± √(b² − |d|²(|vc|² − r²))) / |d|².
struct FlakeRay {
    o: Vec3,
    d: Vec3,
    qa: f32,
    qa_inv: f32,
    tmin: f32,
}

impl FlakeRay {
    fn new(o: Vec3, d: Vec3, tmin: f32) -> FlakeRay {
        let qa = d.dot(d);
        FlakeRay {
            o,
            d,
            qa,
            qa_inv: 1.0 / qa,
            tmin,
        }
    }

    /// The two roots of a sphere (b = d·vc, vcd = |vc|²), if the ray
    /// crosses it and the crossing overlaps (tmin, tmax).
    #[inline(always)]
    fn roots(&self, b: f32, vcd: f32, r: f32, tmax: f32) -> Option<(f32, f32)> {
        let disc = b * b - self.qa * (vcd - r * r);
        if disc <= 0.0 {
            return None;
        }
        let s = disc.sqrt();
        let t1 = (b - s) * self.qa_inv;
        let t2 = (b + s) * self.qa_inv;
        if t1 >= tmax || t2 <= self.tmin {
            None
        } else {
            Some((t1, t2))
        }
    }

    /// The closest root of a sphere inside (tmin, tmax).
    #[inline(always)]
    fn sphere(&self, b: f32, vcd: f32, r: f32, tmax: f32) -> Option<f32> {
        let (t1, t2) = self.roots(b, vcd, r, tmax)?;
        if t1 > self.tmin {
            Some(t1)
        } else if t2 < tmax {
            Some(t2)
        } else {
            None
        }
    }

    /// Where the ray enters a bound (clamped to tmin), if it overlaps
    /// (tmin, tmax).
    #[inline(always)]
    fn bound(&self, b: f32, vcd: f32, r: f32, tmax: f32) -> Option<f32> {
        let (t1, _) = self.roots(b, vcd, r, tmax)?;
        Some(t1.max(self.tmin))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every sphere of a flake, by brute force, for checking the pruned
    /// descent against.
    fn all_spheres(
        f: &Sphereflake,
        out: &mut Vec<(Vec3, f32)>,
        level: u32,
        c: Vec3,
        dir: Vec3,
        r: f32,
    ) {
        out.push((c, r));
        if level == 0 {
            return;
        }
        let basis = Onb::from_w(dir);
        for p in &f.pattern {
            let nd = basis.w * p.x - basis.v * p.y + basis.u * p.z;
            let nr = r * (1.0 / 3.0);
            all_spheres(f, out, level - 1, c + nd * (r + nr), nd, nr);
        }
    }

    #[test]
    fn pruned_descent_matches_brute_force() {
        let f = Sphereflake::new(3, Vec3::new(0.3, -0.5, 1.0), 1.5);
        let mut spheres = Vec::new();
        all_spheres(&f, &mut spheres, 3, Vec3::ZERO, f.axis, f.radius);
        assert_eq!(spheres.len(), 1 + 9 + 81 + 729);
        let (lo, hi) = f.bounds();
        for (c, r) in &spheres {
            assert!((*c - *r).cmpge(lo).all() && (*c + *r).cmple(hi).all());
        }
        let mut hits = 0;
        for i in 0..2000u32 {
            // Rays from a sphere of radius 5 towards jittered points near the flake.
            let a = i as f32 * 2.399_963;
            let z = 1.0 - 2.0 * (i as f32 + 0.5) / 2000.0;
            let o = Vec3::new(
                a.cos() * (1.0 - z * z).sqrt(),
                a.sin() * (1.0 - z * z).sqrt(),
                z,
            ) * 5.0;
            let target = Vec3::new((a * 3.1).sin(), (a * 1.7).cos(), (a * 2.3).sin()) * 1.8;
            let d = (target - o) * 0.7;
            let mut best = f32::INFINITY;
            for (c, r) in &spheres {
                let oc = o - *c;
                let (qa, qb, qc) = (d.dot(d), 2.0 * d.dot(oc), oc.dot(oc) - r * r);
                let disc = qb * qb - 4.0 * qa * qc;
                if disc > 0.0 {
                    let t = (-qb - disc.sqrt()) / (2.0 * qa);
                    if t > 0.0 {
                        best = best.min(t);
                    }
                }
            }
            let mut centre = Vec3::ZERO;
            let t = f.intersect(o, d, 0.0, f32::INFINITY, &mut centre);
            assert_eq!(t.is_finite(), best.is_finite(), "ray {i}");
            assert_eq!(f.occluded(o, d, 0.0, f32::INFINITY), best.is_finite());
            if best.is_finite() {
                hits += 1;
                assert!((t - best).abs() < 1e-4 * best, "ray {i}: {t} vs {best}");
                let &(c, r) = spheres
                    .iter()
                    .min_by(|a, b| a.0.distance(centre).total_cmp(&b.0.distance(centre)))
                    .unwrap();
                assert!(c.distance(centre) < 1e-5, "ray {i}: centre {centre}");
                assert!(((o + d * t - centre).length() - r).abs() < 1e-4);
                assert!(!f.occluded(o, d, 0.0, t * 0.999) || t * 0.999 > best);
            }
        }
        assert!(hits > 200, "only {hits} hits");
    }
}
