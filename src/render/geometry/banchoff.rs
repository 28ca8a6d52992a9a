//! `banchoff`: Sunflow's `BanchoffSurface`, the implicit quartic
//! x⁴+y⁴+z⁴ − (x²+y²+z²) + 3/8 = 0, bounded by the box ±1.5.
//!
//! The reference solves the quartic along the whole ray. Far from the
//! surface the coefficients then span many orders of magnitude and roots
//! lose digits, so here the ray is first clipped to the bounding box and
//! the polynomial is written about the entry point (where |o| ≤ ~2.6 and
//! the terms stay comparable); the roots are the same crossings.
use super::analytic::solve_quartic;
use super::Surface;
use crate::render::math::{Onb, Xform};
use glam::{Vec2, Vec3};

/// Half size of the bounding box.
pub const HALF: f32 = 1.5;

pub fn bounds() -> (Vec3, Vec3) {
    (Vec3::splat(-HALF), Vec3::splat(HALF))
}

/// f(p) = Σ pᵢ⁴ − Σ pᵢ² + 3/8 (negative between the sheets).
#[cfg(test)]
fn field(p: [f64; 3]) -> f64 {
    p.iter().map(|x| x * x * x * x - x * x).sum::<f64>() + 0.375
}

/// Nearest crossing in (tmin, tmax), or ∞.
pub fn intersect(o: Vec3, d: Vec3, tmin: f32, tmax: f32) -> f32 {
    // Slab clip against the box (f64: d may have tiny components).
    let (mut t0, mut t1) = (tmin as f64, tmax as f64);
    for a in 0..3 {
        let (oa, da) = (o[a] as f64, d[a] as f64);
        let lo = -(HALF as f64);
        let hi = HALF as f64;
        if da == 0.0 {
            if oa < lo || oa > hi {
                return f32::INFINITY;
            }
            continue;
        }
        let inv = 1.0 / da;
        let (mut n, mut f) = ((lo - oa) * inv, (hi - oa) * inv);
        if n > f {
            std::mem::swap(&mut n, &mut f);
        }
        t0 = t0.max(n);
        t1 = t1.min(f);
    }
    if t0.is_nan() || t1.is_nan() || t0 > t1 {
        return f32::INFINITY;
    }
    // Polynomial in s = t − t0 about the entry point q = o + t0·d.
    let q = [
        o.x as f64 + t0 * d.x as f64,
        o.y as f64 + t0 * d.y as f64,
        o.z as f64 + t0 * d.z as f64,
    ];
    let (mut a4, mut a3, mut a2, mut a1, mut a0) = (0.0, 0.0, 0.0, 0.0, 0.375);
    for k in 0..3 {
        let (p, v) = (q[k], d[k] as f64);
        let (p2, v2) = (p * p, v * v);
        // (p + s v)⁴ − (p + s v)²
        a4 += v2 * v2;
        a3 += 4.0 * p * v2 * v;
        a2 += 6.0 * p2 * v2 - v2;
        a1 += 4.0 * p2 * p * v - 2.0 * p * v;
        a0 += p2 * p2 - p2;
    }
    let mut roots = [0.0f64; 4];
    let n = solve_quartic(a4, a3, a2, a1, a0, &mut roots);
    let mut best = f32::INFINITY;
    for &s in &roots[..n] {
        let t = (t0 + s) as f32;
        if t > tmin && t < tmax && t < best {
            best = t;
        }
    }
    best
}

/// Sunflow's normal: the gradient direction (x(2x²−1), y(2y²−1), z(2z²−1));
/// no uv.
pub fn surface(xf: &Xform, p_world: Vec3) -> Surface {
    let p = xf.point_to_object(p_world);
    let g = p * (2.0 * p * p - Vec3::ONE);
    let n = xf.normal_to_world(g.normalize()).normalize();
    Surface {
        n,
        ng: n,
        uv: Vec2::ZERO,
        basis: Onb::from_w(n),
        slot: 0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hits_lie_on_the_surface_and_are_nearest() {
        // Rays from far away toward points of the box; every hit must be a
        // root of f, and f must not change sign before it.
        let mut hits = 0;
        for i in 0..200 {
            let a = i as f32 * 0.37;
            let o = Vec3::new(
                40.0 * a.cos(),
                17.0 * (a * 1.3).sin(),
                33.0 * (a * 0.7).cos(),
            );
            let target = Vec3::new((a * 2.1).sin(), (a * 1.7).cos(), (a * 0.3).sin()) * 0.9;
            let d = (target - o).normalize();
            let t = intersect(o, d, 0.0, f32::INFINITY);
            if !t.is_finite() {
                continue;
            }
            hits += 1;
            let at = |t: f64| {
                field([
                    o.x as f64 + t * d.x as f64,
                    o.y as f64 + t * d.y as f64,
                    o.z as f64 + t * d.z as f64,
                ])
            };
            assert!(at(t as f64).abs() < 1e-3, "f = {} at t = {t}", at(t as f64));
            // Outside the sheets f > 0; no crossing before t.
            let steps = 2000;
            for k in 0..steps {
                let s = t as f64 * k as f64 / steps as f64 * 0.999;
                assert!(at(s) > -1e-6, "missed an earlier crossing at {s} (hit {t})");
            }
        }
        assert!(hits > 100, "only {hits} hits");
    }

    #[test]
    fn diagonal_ray_hits_the_outer_sheet() {
        // Along the diagonal x=y=z=s: s⁴ − s² + 1/8 = 0, outer root
        // s² = (1 + √½)/2.
        let s = ((1.0 + 0.5f64.sqrt()) / 2.0).sqrt();
        let d = Vec3::splat(-1.0).normalize();
        let o = Vec3::splat(5.0);
        let t = intersect(o, d, 0.0, f32::INFINITY);
        let expect = (5.0 - s) * 3.0f64.sqrt();
        assert!(
            (t as f64 - expect).abs() < 1e-4,
            "t = {t}, expected {expect}"
        );
        // Stopping short of it, or starting past the box, misses.
        assert!(intersect(o, d, 0.0, (expect - 0.01) as f32).is_infinite());
        assert!(intersect(o, -d, 0.0, f32::INFINITY).is_infinite());
        // Normal along the diagonal, pointing out.
        let sf = surface(&Xform::new(glam::Mat4::IDENTITY), o + d * t);
        assert!((sf.n - Vec3::splat(1.0).normalize()).length() < 1e-4);
    }

    #[test]
    fn axis_ray_misses() {
        // On the axes x⁴ − x² + 3/8 > 0 everywhere: no surface there.
        let t = intersect(Vec3::new(0.0, 0.0, 10.0), -Vec3::Z, 0.0, f32::INFINITY);
        assert!(t.is_infinite());
    }
}
