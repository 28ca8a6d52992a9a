//! Analytic primitives in object space: unit sphere, cylinder, torus, box,
//! infinite plane. Each returns the hit distance (and fills uv/prim when
//! needed) and builds the shading frame the way Sunflow's primitives do.
use super::{Hit, Surface};
use crate::render::math::{Onb, Xform};
use glam::{Vec2, Vec3};
use std::f32::consts::PI;

/// The nearer of a quadratic's roots `(t0 <= t1)` inside the open ray
/// interval (tmin, tmax), or infinity when neither is. Compared in f64
/// against the f32 interval, then rounded, as Sunflow does.
pub fn nearest_root_in(roots: Option<(f64, f64)>, tmin: f32, tmax: f32) -> f32 {
    let Some((t0, t1)) = roots else {
        return f32::INFINITY;
    };
    let (lo, hi) = (tmin as f64, tmax as f64);
    if t0 >= hi || t1 <= lo {
        f32::INFINITY
    } else if t0 > lo {
        t0 as f32
    } else if t1 < hi {
        t1 as f32
    } else {
        f32::INFINITY
    }
}

/// Roots of a·t² + b·t + c in ascending order (numerically stable form).
#[inline]
pub fn solve_quadratic(a: f64, b: f64, c: f64) -> Option<(f64, f64)> {
    let disc = b * b - 4.0 * a * c;
    if disc < 0.0 || a == 0.0 {
        return None;
    }
    let s = disc.sqrt();
    let q = if b < 0.0 {
        -0.5 * (b - s)
    } else {
        -0.5 * (b + s)
    };
    let t0 = q / a;
    let t1 = if q != 0.0 { c / q } else { t0 };
    Some(if t0 < t1 { (t0, t1) } else { (t1, t0) })
}

#[inline]
fn sphere_t(o: Vec3, d: Vec3, tmin: f32, tmax: f32) -> f32 {
    // Cheap f32 rejection of clear misses before the f64 solve.
    let (a32, b32, c32) = (d.dot(d), d.dot(o), o.dot(o) - 1.0);
    if b32 * b32 - a32 * c32 < -1e-4 * (b32 * b32).max(a32 * c32.abs()) {
        return f32::INFINITY;
    }
    let a = d.dot(d) as f64;
    let b = 2.0 * d.dot(o) as f64;
    let c = o.dot(o) as f64 - 1.0;
    // Roots compared in f64 against the f32 interval, then rounded: the
    // same arithmetic as Sunflow, which matters where a shadow ray restarts
    // exactly at a sphere hit (see `Ctx::shadow_opacity`).
    nearest_root_in(solve_quadratic(a, b, c), tmin, tmax)
}

pub fn sphere_intersect(o: Vec3, d: Vec3, tmin: f32, tmax: f32) -> f32 {
    sphere_t(o, d, tmin, tmax)
}

/// Whether the unit sphere blocks the ray within (tmin, tmax): shadow rays
/// only need a yes/no, so f32 is enough here.
#[inline]
pub fn sphere_occludes(o: Vec3, d: Vec3, tmin: f32, tmax: f32) -> bool {
    half_b_root_in(d.dot(d), d.dot(o), o.dot(o) - 1.0, tmin, tmax)
}

/// Whether a root of `a t² + 2 b t + c` lies in the open interval
/// (tmin, tmax), in f32 (the sphere occlusion tests of shapes and of
/// world-space spheres).
#[inline(always)]
pub fn half_b_root_in(a: f32, b: f32, c: f32, tmin: f32, tmax: f32) -> bool {
    let disc = b * b - a * c;
    if disc < 0.0 {
        return false;
    }
    let s = disc.sqrt();
    let t0 = (-b - s) / a;
    let t1 = (-b + s) / a;
    (t0 > tmin && t0 < tmax) || (t1 > tmin && t1 < tmax)
}

/// Sunflow's sphere frame: normal from the object point, uv from spherical
/// angles, basis oriented along the ∂P/∂u direction.
pub fn sphere_surface(xf: &Xform, p_world: Vec3) -> Surface {
    sphere_frame(xf, xf.point_to_object(p_world).normalize())
}

/// [`sphere_surface`] from the unit object-space direction `local` of the
/// point from its sphere's centre (sphereflake spheres are not at the origin).
pub fn sphere_frame(xf: &Xform, local: Vec3) -> Surface {
    let mut phi = local.y.atan2(local.x);
    if phi < 0.0 {
        phi += 2.0 * PI;
    }
    let theta = local.z.clamp(-1.0, 1.0).acos();
    let uv = Vec2::new(phi / (2.0 * PI), theta / PI);
    let tangent = Vec3::new(-2.0 * PI * local.y, 2.0 * PI * local.x, 0.0);
    let n = xf.normal_to_world(local).normalize();
    let v = xf.vector_to_world(tangent);
    Surface {
        n,
        ng: n,
        uv,
        basis: Onb::from_wv(n, v),
        slot: 0,
    }
}

/// Cylinder x²+y² = 1, z ∈ [−1, 1], open ends.
pub fn cylinder_intersect(o: Vec3, d: Vec3, tmin: f32, tmax: f32) -> f32 {
    let a = (d.x * d.x + d.y * d.y) as f64;
    let b = 2.0 * (d.x * o.x + d.y * o.y) as f64;
    let c = (o.x * o.x + o.y * o.y) as f64 - 1.0;
    if let Some((t0, t1)) = solve_quadratic(a, b, c) {
        for t in [t0 as f32, t1 as f32] {
            if t > tmin && t < tmax {
                let z = o.z + t * d.z;
                if (-1.0..=1.0).contains(&z) {
                    return t;
                }
            }
        }
    }
    f32::INFINITY
}

pub fn cylinder_surface(xf: &Xform, p_world: Vec3) -> Surface {
    let p = xf.point_to_object(p_world);
    let nl = Vec3::new(p.x, p.y, 0.0);
    let n = xf.normal_to_world(nl).normalize();
    let mut phi = p.y.atan2(p.x);
    if phi < 0.0 {
        phi += 2.0 * PI;
    }
    let uv = Vec2::new(phi / (2.0 * PI), (p.z + 1.0) * 0.5);
    Surface {
        n,
        ng: n,
        uv,
        basis: Onb::from_w(n),
        slot: 0,
    }
}

/// Torus about Z in the XY plane: main radius `ro`, tube radius `ri`.
pub fn torus_intersect(o: Vec3, d: Vec3, tmin: f32, tmax: f32, ri: f32, ro: f32) -> f32 {
    let (ox, oy, oz) = (o.x as f64, o.y as f64, o.z as f64);
    let (dx, dy, dz) = (d.x as f64, d.y as f64, d.z as f64);
    let (ri2, ro2) = ((ri * ri) as f64, (ro * ro) as f64);
    let alpha = dx * dx + dy * dy + dz * dz;
    let beta = 2.0 * (ox * dx + oy * dy + oz * dz);
    let gamma = ox * ox + oy * oy + oz * oz - ri2 - ro2;
    let a = alpha * alpha;
    let b = 2.0 * alpha * beta;
    let c = beta * beta + 2.0 * alpha * gamma + 4.0 * ro2 * dz * dz;
    let dd = 2.0 * beta * gamma + 8.0 * ro2 * oz * dz;
    let e = gamma * gamma + 4.0 * ro2 * oz * oz - 4.0 * ro2 * ri2;
    let mut roots = [0.0f64; 4];
    let n = solve_quartic(a, b, c, dd, e, &mut roots);
    let mut best = f32::INFINITY;
    for &t in &roots[..n] {
        let t = t as f32;
        if t > tmin && t < tmax && t < best {
            best = t;
        }
    }
    best
}

pub fn torus_surface(xf: &Xform, p_world: Vec3, ri: f32, ro: f32) -> Surface {
    let p = xf.point_to_object(p_world);
    let deriv = p.dot(p) - ri * ri - ro * ro;
    let nl = Vec3::new(p.x * deriv, p.y * deriv, p.z * deriv + 2.0 * ro * ro * p.z);
    let phi = (p.z / ri).clamp(-1.0, 1.0).asin();
    let mut theta = p.y.atan2(p.x);
    if theta < 0.0 {
        theta += 2.0 * PI;
    }
    let uv = Vec2::new(theta / (2.0 * PI), (phi + PI / 2.0) / PI);
    let n = xf.normal_to_world(nl.normalize()).normalize();
    Surface {
        n,
        ng: n,
        uv,
        basis: Onb::from_w(n),
        slot: 0,
    }
}

/// Real roots of a quartic (Ferrari via the resolvent cubic, each root
/// polished by Newton steps). Returns how many of `out` were written.
pub fn solve_quartic(a: f64, b: f64, c: f64, d: f64, e: f64, out: &mut [f64; 4]) -> usize {
    if a.abs() < 1e-300 {
        return 0;
    }
    // Depressed quartic y⁴ + p y² + q y + r with t = y − B/4.
    let (b, c, d, e) = (b / a, c / a, d / a, e / a);
    let b2 = b * b;
    let p = c - 3.0 * b2 / 8.0;
    let q = d - b * c / 2.0 + b2 * b / 8.0;
    let r = e - b * d / 4.0 + b2 * c / 16.0 - 3.0 * b2 * b2 / 256.0;
    let shift = -b / 4.0;
    let mut n = 0;
    let mut push = |y: f64, n: &mut usize| {
        if *n < 4 {
            out[*n] = y + shift;
            *n += 1;
        }
    };
    if q.abs() < 1e-12 * (1.0 + p.abs() + r.abs()) {
        // Biquadratic: z² + p z + r = 0 with z = y².
        let disc = p * p - 4.0 * r;
        if disc >= 0.0 {
            let s = disc.sqrt();
            for z in [(-p - s) / 2.0, (-p + s) / 2.0] {
                if z >= 0.0 {
                    let y = z.sqrt();
                    push(y, &mut n);
                    push(-y, &mut n);
                }
            }
        }
    } else {
        // Resolvent cubic m³ + p m² + (p²/4 − r) m − q²/8 = 0 has a positive root.
        let m = largest_cubic_root(p, p * p / 4.0 - r, -q * q / 8.0);
        if m > 0.0 {
            let s = (2.0 * m).sqrt();
            let base = -(p / 2.0 + m);
            let k = q / (2.0 * s);
            // y² ∓ s y + (p/2 + m ± q/(2s)) = 0
            for (sign, off) in [(1.0, -k), (-1.0, k)] {
                let disc = s * s / 4.0 + base + off;
                if disc >= 0.0 {
                    let sq = disc.sqrt();
                    push(sign * s / 2.0 + sq, &mut n);
                    push(sign * s / 2.0 - sq, &mut n);
                }
            }
        }
    }
    // Newton polish on the original polynomial.
    for t in out.iter_mut().take(n) {
        for _ in 0..3 {
            let f = (((*t + b) * *t + c) * *t + d) * *t + e;
            let df = ((4.0 * *t + 3.0 * b) * *t + 2.0 * c) * *t + d;
            if df.abs() > 1e-300 {
                *t -= f / df;
            }
        }
    }
    n
}

/// Largest real root of m³ + a m² + b m + c.
fn largest_cubic_root(a: f64, b: f64, c: f64) -> f64 {
    let q = (a * a - 3.0 * b) / 9.0;
    let r = (2.0 * a * a * a - 9.0 * a * b + 27.0 * c) / 54.0;
    let q3 = q * q * q;
    let mut root = if r * r < q3 {
        let theta = (r / q3.sqrt()).clamp(-1.0, 1.0).acos();
        let sq = -2.0 * q.sqrt();
        let roots = [
            sq * (theta / 3.0).cos() - a / 3.0,
            sq * ((theta + 2.0 * std::f64::consts::PI) / 3.0).cos() - a / 3.0,
            sq * ((theta - 2.0 * std::f64::consts::PI) / 3.0).cos() - a / 3.0,
        ];
        roots[0].max(roots[1]).max(roots[2])
    } else {
        let aa = -r.signum() * (r.abs() + (r * r - q3).sqrt()).cbrt();
        let bb = if aa != 0.0 { q / aa } else { 0.0 };
        aa + bb - a / 3.0
    };
    for _ in 0..2 {
        let f = ((root + a) * root + b) * root + c;
        let df = (3.0 * root + 2.0 * a) * root + b;
        if df.abs() > 1e-300 {
            root -= f / df;
        }
    }
    root
}

/// Axis-aligned box; `prim` records the face (0..6: −x, +x, −y, +y, −z, +z).
pub fn box_intersect(
    o: Vec3,
    d: Vec3,
    tmin: f32,
    tmax: f32,
    lo: Vec3,
    hi: Vec3,
    hit: &mut Hit,
) -> f32 {
    let inv = d.recip();
    let t0 = (lo - o) * inv;
    let t1 = (hi - o) * inv;
    let tn = t0.min(t1);
    let tf = t0.max(t1);
    let near = tn.max_element();
    let far = tf.min_element();
    if near > far {
        return f32::INFINITY;
    }
    let (t, pick_near) = if near > tmin {
        (near, true)
    } else {
        (far, false)
    };
    if t <= tmin || t >= tmax {
        return f32::INFINITY;
    }
    let v = if pick_near { tn } else { tf };
    let axis = if v.x == t {
        0
    } else if v.y == t {
        1
    } else {
        2
    };
    let p = o + d * t;
    let mid = (lo + hi) * 0.5;
    let positive = p[axis] > mid[axis];
    hit.prim = (axis * 2 + positive as usize) as u32;
    t
}

pub fn box_surface(xf: &Xform, prim: u32) -> Surface {
    let axis = (prim / 2) as usize;
    let mut nl = Vec3::ZERO;
    nl[axis] = if prim % 2 == 1 { 1.0 } else { -1.0 };
    let n = xf.normal_to_world(nl).normalize();
    Surface {
        n,
        ng: n,
        uv: Vec2::ZERO,
        basis: Onb::from_w(n),
        slot: 0,
    }
}

/// An infinite plane; optional uv axes for the 3-point form.
#[derive(Clone, Copy, Debug)]
pub struct PlaneShape {
    pub center: Vec3,
    pub normal: Vec3,
    /// `bu·(p−c)` = u and `bv·(p−c)` = v (3-point form only).
    pub uv_axes: Option<(Vec3, Vec3)>,
}

impl PlaneShape {
    pub fn intersect(&self, o: Vec3, d: Vec3, tmin: f32, tmax: f32) -> f32 {
        let dn = self.normal.dot(d);
        if dn == 0.0 {
            return f32::INFINITY;
        }
        let t = (self.center - o).dot(self.normal) / dn;
        if t > tmin && t < tmax {
            t
        } else {
            f32::INFINITY
        }
    }
    pub fn surface(&self, xf: &Xform, p_world: Vec3) -> Surface {
        let n = xf.normal_to_world(self.normal).normalize();
        match self.uv_axes {
            None => Surface {
                n,
                ng: n,
                uv: Vec2::ZERO,
                basis: Onb::from_w(n),
                slot: 0,
            },
            Some((bu, bv)) => {
                let p = xf.point_to_object(p_world) - self.center;
                let uv = Vec2::new(bu.dot(p), bv.dot(p));
                let v = xf.vector_to_world(bv);
                Surface {
                    n,
                    ng: n,
                    uv,
                    basis: Onb::from_wv(n, v),
                    slot: 0,
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quartic_roots() {
        // (t-1)(t-2)(t-3)(t-4) = t⁴ -10t³ +35t² -50t +24
        let mut r = [0.0; 4];
        let n = solve_quartic(1.0, -10.0, 35.0, -50.0, 24.0, &mut r);
        let mut v: Vec<f64> = r[..n].to_vec();
        v.sort_by(|a, b| a.partial_cmp(b).unwrap());
        assert_eq!(n, 4);
        for (a, b) in v.iter().zip([1.0, 2.0, 3.0, 4.0]) {
            assert!((a - b).abs() < 1e-9, "{v:?}");
        }
    }

    #[test]
    fn torus_hits_tube() {
        // Ray along -z above the tube centre (x = 1) hits at z = ri.
        let t = torus_intersect(
            Vec3::new(1.0, 0.0, 5.0),
            Vec3::new(0.0, 0.0, -1.0),
            0.0,
            f32::INFINITY,
            0.25,
            1.0,
        );
        assert!((t - 4.75).abs() < 1e-4, "{t}");
        let miss = torus_intersect(
            Vec3::new(0.0, 0.0, 5.0),
            Vec3::new(0.0, 0.0, -1.0),
            0.0,
            f32::INFINITY,
            0.25,
            1.0,
        );
        assert!(miss.is_infinite());
    }

    #[test]
    fn sphere_from_inside_and_outside() {
        let t = sphere_intersect(
            Vec3::new(0.0, 0.0, 3.0),
            Vec3::new(0.0, 0.0, -1.0),
            0.0,
            1e30,
        );
        assert!((t - 2.0).abs() < 1e-6);
        let t = sphere_intersect(Vec3::ZERO, Vec3::new(0.0, 0.0, -1.0), 0.0, 1e30);
        assert!((t - 1.0).abs() < 1e-6);
    }
}
