//! Quaternion Julia set `z ← z² + c`, ray-marched with the distance
//! estimator `0.5·|z|·ln|z| / |z'|` inside a bounding sphere of radius √3,
//! as Sunflow's `julia` primitive does. The object-space point (x, y, z)
//! starts the iteration as the quaternion (x, y, z, 0).
//!
//! Sunflow's method is kept on purpose (f32, its escape radius, the
//! normal's iteration without escape test, the march stepping by the
//! estimate times the unnormalised object-space direction and stopping at
//! estimate/|d| < epsilon) because the fractal's surface is defined by that
//! procedure: a "better" march would find a visibly different surface. The
//! estimate itself is computed in an algebraically equal but cheaper form
//! (see [`Julia::estimate`]); renders agree with Sunflow's to ~80 dB.
use super::analytic::solve_quadratic;
use super::Surface;
use crate::render::math::{Onb, Xform};
use glam::{Vec2, Vec3, Vec4};

const BOUNDING_RADIUS2: f32 = 3.0;
/// |z|² beyond which the orbit counts as escaped while marching.
const ESCAPE2: f32 = 10.0;
/// Step of the finite-difference gradient giving the normal.
const DELTA: f32 = 1e-4;

#[derive(Clone, Debug)]
pub struct Julia {
    /// c as (w, x, y, z) in a `Vec4`'s (x, y, z, w) lanes.
    c: Vec4,
    iterations: u32,
    epsilon: f32,
}

/// Quaternion square: for q = (w, x, y, z), q² = (w² − |v|², 2w·v).
#[inline(always)]
fn square(q: Vec4) -> Vec4 {
    let w = q.x;
    Vec4::new(
        w * w - q.y * q.y - q.z * q.z - q.w * q.w,
        2.0 * w * q.y,
        2.0 * w * q.z,
        2.0 * w * q.w,
    )
}

#[inline(always)]
fn length4(q: Vec4) -> f32 {
    (q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w).sqrt()
}

impl Julia {
    pub fn new(q: [f32; 4], iterations: u32, epsilon: f32) -> Julia {
        Julia {
            c: Vec4::from_array(q),
            iterations,
            epsilon,
        }
    }

    pub fn bounds(&self) -> (Vec3, Vec3) {
        let r = BOUNDING_RADIUS2.sqrt();
        (Vec3::splat(-r), Vec3::splat(r))
    }

    /// Distance estimate at object-space point `p`.
    ///
    /// Only |z'| enters the estimate, and the quaternion norm is
    /// multiplicative, so z' ← 2·z·z' reduces to |z'|² ← 4·|z|²·|z'|²: a
    /// quarter of the work of carrying z' itself. It is kept in f64 so long
    /// iteration counts cannot overflow it.
    #[inline(always)]
    fn estimate(&self, p: Vec3) -> f32 {
        // Scalar lanes: the loop is one long dependency chain, and the
        // real part reuses |z|² (w² − |v|² = 2w² − |z|²) to shorten it.
        let [cw, cx, cy, cz] = self.c.to_array();
        let (mut w, mut x, mut y, mut z) = (p.x, p.y, p.z, 0.0f32);
        let mut dz2 = 1.0f64;
        let mut dotz = if self.iterations == 0 {
            0.0
        } else {
            w * w + x * x + y * y
        };
        for _ in 0..self.iterations {
            dz2 *= 4.0 * dotz as f64;
            let w2 = w + w;
            let nw = w2 * w + cw - dotz;
            x = w2 * x + cx;
            y = w2 * y + cy;
            z = w2 * z + cz;
            w = nw;
            dotz = (w * w + x * x) + (y * y + z * z);
            if dotz > ESCAPE2 {
                break;
            }
        }
        let nz = dotz.sqrt();
        0.5 * nz * nz.ln() / (dz2.sqrt() as f32)
    }

    /// Closest hit t of the object-space ray in (tmin, tmax), ∞ for none.
    pub fn intersect(&self, o: Vec3, d: Vec3, tmin: f32, tmax: f32) -> f32 {
        let qc = o.dot(o) - BOUNDING_RADIUS2;
        let mut t = tmin;
        if qc > 0.0 {
            // Outside the bounding sphere: start marching where the ray enters.
            let qa = d.dot(d);
            let qb = 2.0 * d.dot(o);
            match solve_quadratic(qa as f64, qb as f64, qc as f64) {
                Some((t0, t1)) if t0 < tmax as f64 && t1 > tmin as f64 => t = t0 as f32,
                _ => return f32::INFINITY,
            }
        }
        let mut p = o + d * t;
        let inv_len = 1.0 / d.length();
        loop {
            let dist = self.estimate(p);
            p += d * dist;
            t += dist;
            // A NaN estimate (zero derivative) would march forever in
            // Sunflow; here it ends the march as a hit.
            if dist * inv_len < self.epsilon || dist.is_nan() {
                break;
            }
            if p.dot(p) > BOUNDING_RADIUS2 {
                return f32::INFINITY;
            }
        }
        if t > tmin && t < tmax {
            t
        } else {
            f32::INFINITY
        }
    }

    /// Shading frame at world point `p_world`: the normal is the gradient
    /// of |z_n| by central differences. Sunflow then moves the shading
    /// point off the surface by 20·epsilon along it; see [`Self::lift`].
    pub fn surface(&self, xf: &Xform, p_world: Vec3) -> Surface {
        let p = xf.point_to_object(p_world);
        let mut g = [Vec4::ZERO; 6];
        for (k, q) in g.iter_mut().enumerate() {
            let mut s = p;
            s[k / 2] += if k % 2 == 0 { -DELTA } else { DELTA };
            *q = Vec4::new(s.x, s.y, s.z, 0.0);
        }
        for _ in 0..self.iterations {
            for q in g.iter_mut() {
                *q = square(*q) + self.c;
            }
        }
        let grad = Vec3::new(
            length4(g[1]) - length4(g[0]),
            length4(g[3]) - length4(g[2]),
            length4(g[5]) - length4(g[4]),
        );
        let n = xf.normal_to_world(grad).normalize();
        Surface {
            n,
            ng: n,
            uv: Vec2::ZERO,
            basis: Onb::from_w(n),
            slot: 0,
        }
    }

    /// How far Sunflow pushes the shading point along the normal.
    pub fn lift(&self) -> f32 {
        self.epsilon * 20.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn march_stops_on_the_set_and_misses_outside() {
        let j = Julia::new([-0.4, 0.2, 0.3, -0.2], 15, 1e-5);
        // A ray along the real axis through the origin hits the set (the
        // default c's orbit of 0 stays bounded); the hit point has a small
        // estimate and lies inside the bounding sphere.
        let (o, d) = (Vec3::new(-3.0, 0.0, 0.0), Vec3::X);
        let t = j.intersect(o, d, 0.0, f32::INFINITY);
        assert!(t.is_finite() && t > 3.0 - 3f32.sqrt() && t < 3.0, "t = {t}");
        assert!(j.estimate(o + d * t) < 1e-4);
        // The same ray scaled (as under an instance transform) hits at the
        // same point.
        let t2 = j.intersect(o, d * 0.5, 0.0, f32::INFINITY);
        assert!(((o + d * 0.5 * t2) - (o + d * t)).length() < 1e-3);
        // tmax before the hit: no hit.
        assert!(j.intersect(o, d, 0.0, t * 0.9).is_infinite());
        // A ray that passes the bounding sphere misses.
        assert!(j
            .intersect(Vec3::new(-3.0, 2.0, 0.0), Vec3::X, 0.0, f32::INFINITY)
            .is_infinite());
        // The normal at the hit faces back along the ray.
        let s = j.surface(&Xform::new(glam::Mat4::IDENTITY), o + d * t);
        assert!(s.n.dot(d) < 0.0, "n = {:?}", s.n);
    }
}
