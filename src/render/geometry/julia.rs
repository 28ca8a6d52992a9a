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
use glam::{BVec4A, Vec2, Vec3, Vec4};

const BOUNDING_RADIUS2: f32 = 3.0;
/// |z|² beyond which the orbit counts as escaped while marching.
const ESCAPE2: f32 = 10.0;
/// Step of the finite-difference gradient giving the normal.
const DELTA: f32 = 1e-4;
/// Iteration counts up to which |z'|² fits an f32: at most 40 (4 × the
/// escape radius) to the power of the count, below f32::MAX up to 23.
const F32_DERIVATIVE_ITERATIONS: u32 = 23;
/// Most distance-estimation steps of one ray. Sunflow marches until the
/// step falls under epsilon, which in f32 may never happen (an epsilon
/// below the precision of the point, a flat estimate); a ray that takes
/// this many steps ends as a hit where it is, so one ray's work is bounded
/// (with the budget's cap on iterations) and cancel is never far off.
/// Rays of Sunflow's examples take a few hundred at most.
pub(crate) const MAX_MARCH_STEPS: u32 = 20_000;

/// An object-space ray for [`Julia::intersect_many`].
#[derive(Clone, Copy, Debug)]
pub struct MarchRay {
    pub o: Vec3,
    pub d: Vec3,
    pub tmin: f32,
    pub tmax: f32,
}

/// The precision of the running |z'|².
trait Derivative: Copy + std::ops::Mul<Output = Self> + From<f32> {
    fn sqrt_f32(self) -> f32;
}

impl Derivative for f32 {
    #[inline(always)]
    fn sqrt_f32(self) -> f32 {
        self.sqrt()
    }
}

impl Derivative for f64 {
    #[inline(always)]
    fn sqrt_f32(self) -> f32 {
        self.sqrt() as f32
    }
}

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
    /// quarter of the work of carrying z' itself. It grows at most 40× per
    /// iteration (|z|² ≤ the escape radius before each step), so up to
    /// [`F32_DERIVATIVE_ITERATIONS`] it is kept in f32 (as the batched
    /// march does, which gives both the same bits), beyond in f64.
    #[inline(always)]
    fn estimate(&self, p: Vec3) -> f32 {
        if self.iterations <= F32_DERIVATIVE_ITERATIONS {
            self.estimate_in::<f32>(p)
        } else {
            self.estimate_in::<f64>(p)
        }
    }

    #[inline(always)]
    fn estimate_in<D: Derivative>(&self, p: Vec3) -> f32 {
        // Scalar lanes: the loop is one long dependency chain, and the
        // real part reuses |z|² (w² − |v|² = 2w² − |z|²) to shorten it.
        let [cw, cx, cy, cz] = self.c.to_array();
        let (mut w, mut x, mut y, mut z) = (p.x, p.y, p.z, 0.0f32);
        let mut dz2 = D::from(1.0);
        let mut dotz = if self.iterations == 0 {
            0.0
        } else {
            w * w + x * x + y * y
        };
        for _ in 0..self.iterations {
            dz2 = dz2 * D::from(4.0 * dotz);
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
        0.5 * nz * nz.ln() / dz2.sqrt_f32()
    }

    /// [`Self::estimate_in`] for `4·G` points at once (f32 derivative),
    /// lane by lane the same operations in the same order, so the same
    /// bits. The `G` groups of four are independent chains the processor
    /// overlaps.
    #[inline(always)]
    fn estimate_lanes<const G: usize>(&self, p: &[[Vec4; 3]; G]) -> [Vec4; G] {
        let [cw, cx, cy, cz] = self.c.to_array();
        let (cw, cx, cy, cz) = (
            Vec4::splat(cw),
            Vec4::splat(cx),
            Vec4::splat(cy),
            Vec4::splat(cz),
        );
        let mut q = [[Vec4::ZERO; 4]; G];
        let mut dz2 = [Vec4::ONE; G];
        let mut dotz = [Vec4::ZERO; G];
        let mut alive = [BVec4A::splat(true); G];
        for g in 0..G {
            let [w, x, y] = p[g];
            q[g] = [w, x, y, Vec4::ZERO];
            if self.iterations > 0 {
                dotz[g] = w * w + x * x + y * y;
            }
        }
        let escape = Vec4::splat(ESCAPE2);
        for _ in 0..self.iterations {
            let mut any = false;
            for g in 0..G {
                let [w, x, y, z] = q[g];
                let ndz2 = dz2[g] * (Vec4::splat(4.0) * dotz[g]);
                let w2 = w + w;
                let nw = w2 * w + cw - dotz[g];
                let nx = w2 * x + cx;
                let ny = w2 * y + cy;
                let nz = w2 * z + cz;
                let ndotz = (nw * nw + nx * nx) + (ny * ny + nz * nz);
                let a = alive[g];
                // Only |z|² and |z'|² of an escaped lane are used: its z may
                // run on (to ∞ or NaN, harmless) without a select.
                q[g] = [nw, nx, ny, nz];
                dz2[g] = Vec4::select(a, ndz2, dz2[g]);
                dotz[g] = Vec4::select(a, ndotz, dotz[g]);
                // As the scalar `break` on dotz > ESCAPE2 (a NaN goes on).
                alive[g] = a & !ndotz.cmpgt(escape);
                any |= alive[g].any();
            }
            if !any {
                break;
            }
        }
        let mut dist = [Vec4::ZERO; G];
        for g in 0..G {
            let nz = dotz[g].sqrt();
            let ln = Vec4::new(nz.x.ln(), nz.y.ln(), nz.z.ln(), nz.w.ln());
            dist[g] = Vec4::splat(0.5) * nz * ln / dz2[g].sqrt();
        }
        dist
    }

    /// Where the march of an object-space ray starts: its origin inside the
    /// bounding sphere, else where it enters it; `None` when it misses the
    /// sphere within (tmin, tmax).
    #[inline(always)]
    fn march_start(&self, o: Vec3, d: Vec3, tmin: f32, tmax: f32) -> Option<f32> {
        let qc = o.dot(o) - BOUNDING_RADIUS2;
        if qc <= 0.0 {
            return Some(tmin);
        }
        let qa = d.dot(d);
        let qb = 2.0 * d.dot(o);
        match solve_quadratic(qa as f64, qb as f64, qc as f64) {
            Some((t0, t1)) if t0 < tmax as f64 && t1 > tmin as f64 => Some(t0 as f32),
            _ => None,
        }
    }

    /// Closest hit t of the object-space ray in (tmin, tmax), ∞ for none.
    pub fn intersect(&self, o: Vec3, d: Vec3, tmin: f32, tmax: f32) -> f32 {
        let Some(mut t) = self.march_start(o, d, tmin, tmax) else {
            return f32::INFINITY;
        };
        let mut p = o + d * t;
        let inv_len = 1.0 / d.length();
        for step in 1.. {
            let dist = self.estimate(p);
            p += d * dist;
            t += dist;
            // A NaN estimate (zero derivative) would march forever in
            // Sunflow; here it ends the march as a hit, as does the cap.
            if dist * inv_len < self.epsilon || dist.is_nan() || step >= MAX_MARCH_STEPS {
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

    /// [`Self::intersect`] of many rays: `out[k]` for `rays[k]`, the same
    /// values. One ray's march is a single long chain of dependent
    /// operations, so the processor idles on latency; eight rays marched
    /// side by side in SIMD lanes, each lane refilled with the next ray as
    /// soon as its march ends, go about as fast as one.
    pub fn intersect_many(&self, rays: &[MarchRay], out: &mut [f32]) {
        debug_assert_eq!(rays.len(), out.len());
        if self.iterations > F32_DERIVATIVE_ITERATIONS || rays.len() == 1 {
            for (r, t) in rays.iter().zip(out.iter_mut()) {
                *t = self.intersect(r.o, r.d, r.tmin, r.tmax);
            }
        } else if rays.len() <= 4 {
            self.march_lanes::<1>(rays, out);
        } else {
            self.march_lanes::<2>(rays, out);
        }
    }

    /// The streaming march of [`Self::intersect_many`] on `4·G` lanes.
    fn march_lanes<const G: usize>(&self, rays: &[MarchRay], out: &mut [f32]) {
        const FREE: usize = usize::MAX;
        let mut lane_ray = [[FREE; 4]; G];
        let mut steps = [[0u32; 4]; G];
        // Free lanes keep marching harmless finite values.
        let mut p = [[Vec4::ONE; 3]; G];
        let mut d = [[Vec4::ZERO; 3]; G];
        let (mut t, mut inv_len) = ([Vec4::ZERO; G], [Vec4::ZERO; G]);
        let (eps, r2) = (Vec4::splat(self.epsilon), Vec4::splat(BOUNDING_RADIUS2));
        let mut next = 0;
        loop {
            let mut busy = false;
            for g in 0..G {
                for k in 0..4 {
                    while lane_ray[g][k] == FREE && next < rays.len() {
                        let r = &rays[next];
                        match self.march_start(r.o, r.d, r.tmin, r.tmax) {
                            None => out[next] = f32::INFINITY,
                            Some(t0) => {
                                let start = r.o + r.d * t0;
                                for c in 0..3 {
                                    p[g][c][k] = start[c];
                                    d[g][c][k] = r.d[c];
                                }
                                t[g][k] = t0;
                                inv_len[g][k] = 1.0 / r.d.length();
                                lane_ray[g][k] = next;
                                steps[g][k] = 0;
                            }
                        }
                        next += 1;
                    }
                    busy |= lane_ray[g][k] != FREE;
                }
            }
            if !busy {
                return;
            }
            let dist = self.estimate_lanes::<G>(&p);
            for g in 0..G {
                let [px, py, pz] = &mut p[g];
                let [dx, dy, dz] = d[g];
                let step = dist[g];
                *px += dx * step;
                *py += dy * step;
                *pz += dz * step;
                t[g] += step;
                let ended = ((step * inv_len[g]).cmplt(eps) | step.cmpne(step)).bitmask();
                let left = (*px * *px + *py * *py + *pz * *pz).cmpgt(r2).bitmask();
                for (k, lane) in lane_ray[g].iter_mut().enumerate() {
                    let i = *lane;
                    if i == FREE {
                        continue;
                    }
                    steps[g][k] += 1;
                    if ended >> k & 1 != 0 || steps[g][k] >= MAX_MARCH_STEPS {
                        let (tk, r) = (t[g][k], &rays[i]);
                        out[i] = if tk > r.tmin && tk < r.tmax {
                            tk
                        } else {
                            f32::INFINITY
                        };
                        *lane = FREE;
                    } else if left >> k & 1 != 0 {
                        out[i] = f32::INFINITY;
                        *lane = FREE;
                    }
                }
            }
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

    #[test]
    fn a_march_that_cannot_converge_ends_at_the_step_cap() {
        // Epsilon 0: no step is ever small enough, so only the cap ends a
        // ray that reaches the set (Sunflow would march forever).
        let j = Julia::new([-0.4, 0.2, 0.3, -0.2], 15, 0.0);
        let (o, d) = (Vec3::new(-3.0, 0.0, 0.0), Vec3::X);
        let t = j.intersect(o, d, 0.0, f32::INFINITY);
        assert!(t.is_finite() && t < 3.0, "t = {t}");
        let rays = vec![
            MarchRay {
                o,
                d,
                tmin: 0.0,
                tmax: f32::INFINITY,
            };
            6
        ];
        let mut out = vec![0.0; rays.len()];
        j.intersect_many(&rays, &mut out);
        assert!(
            out.iter().all(|&u| u.to_bits() == t.to_bits()),
            "{out:?} vs {t}"
        );
    }

    #[test]
    fn batched_march_gives_the_bits_of_single_marches() {
        for iterations in [0, 1, 8, 15, 30] {
            let j = Julia::new([-0.125, -0.256, 0.847, 0.0895], iterations, 1e-3);
            // A fan of rays from outside and from points inside the
            // bounding sphere: hits, misses, rays ending before the set,
            // and rays that never reach the sphere.
            let mut rays = Vec::new();
            for k in 0..61 {
                let a = k as f32 * 0.11;
                let o = if k % 3 == 0 {
                    Vec3::new(0.3 * a.cos(), 0.2, 0.3 * a.sin())
                } else {
                    Vec3::new(-4.0, 1.2 * a.sin(), 1.2 * a.cos())
                };
                let d = Vec3::new(1.0 + 0.2 * a.sin(), -0.1 * a.cos(), 0.02 * a) * 0.7;
                let tmax = if k % 5 == 0 { 3.0 } else { f32::INFINITY };
                rays.push(MarchRay {
                    o,
                    d,
                    tmin: 0.01,
                    tmax,
                });
            }
            let mut out = vec![0.0; rays.len()];
            j.intersect_many(&rays, &mut out);
            let mut hits = 0;
            for (r, &t) in rays.iter().zip(&out) {
                let single = j.intersect(r.o, r.d, r.tmin, r.tmax);
                assert_eq!(
                    t.to_bits(),
                    single.to_bits(),
                    "{iterations} iterations: {r:?}"
                );
                hits += t.is_finite() as u32;
            }
            // (No iterations: a NaN estimate everywhere, so no hits at all.)
            if iterations > 0 {
                assert!(
                    hits > 3 && hits < rays.len() as u32,
                    "{iterations}: {hits} hits"
                );
            }
        }
    }
}
