//! Triangle area lights (`meshlight`, and the cornell box ceiling): one-sided
//! emitters sampled per triangle by Arvo's spherical-triangle method, so each
//! sample is weighted by the triangle's solid angle.
use crate::render::math::{Ray, Rgb};
use crate::render::state::{LightSample, ShadingState};
use crate::render::trace::Ctx;
use glam::{IVec4, Vec3, Vec4};

pub struct TriangleLight {
    pub points: Vec<Vec3>,
    pub triangles: Vec<[u32; 3]>,
    /// Unit winding normals (v1−v0)×(v2−v0): the emitting side.
    normals: Vec<Vec3>,
    pub radiance: Rgb,
    /// Samples per triangle at diffuse depth 0.
    pub samples: u32,
    /// The light's own geometry instance when all its triangles lie in one
    /// plane: shadow rays toward it stop short of that plane, so they can
    /// skip testing it.
    pub skip_instance: u32,
    /// For a planar light: the convex outline of its points (in order),
    /// which bounds the shadow rays of all its triangles at once (see
    /// `RayBundle`), when it has at most `bundle::MAX_BASE` corners.
    outline: Option<Vec<Vec3>>,
}

impl TriangleLight {
    pub fn new(
        points: Vec<Vec3>,
        triangles: Vec<[u32; 3]>,
        radiance: Rgb,
        samples: u32,
    ) -> TriangleLight {
        let normals = triangles
            .iter()
            .map(|t| {
                let (a, b, c) = (
                    points[t[0] as usize],
                    points[t[1] as usize],
                    points[t[2] as usize],
                );
                (b - a).cross(c - a).normalize_or_zero()
            })
            .collect();
        let mut tl = TriangleLight {
            points,
            triangles,
            normals,
            radiance,
            samples,
            skip_instance: crate::render::geometry::Hit::NONE_INST,
            outline: None,
        };
        if tl.is_planar() {
            tl.outline = convex_outline(&tl.points, tl.normals[0])
                .filter(|o| o.len() <= crate::render::geometry::bundle::MAX_BASE);
        }
        tl
    }

    /// Whether every triangle lies in one plane (with the same facing).
    pub fn is_planar(&self) -> bool {
        let Some((&n0, t0)) = self.normals.first().zip(self.triangles.first()) else {
            return false;
        };
        let d0 = n0.dot(self.points[t0[0] as usize]);
        let eps = 1e-5 * (1.0 + d0.abs());
        self.normals.iter().all(|n| n.dot(n0) > 1.0 - 1e-6)
            && self.points.iter().all(|p| (n0.dot(*p) - d0).abs() <= eps)
    }

    pub fn sample(&self, st: &ShadingState, ctx: &mut Ctx) {
        if self.samples == 0 {
            return;
        }
        let prev_skip = std::mem::replace(&mut ctx.skip_instance, self.skip_instance);
        let n = st.n;
        let p = st.p;
        // The outline's bundle, once prepared (Some(whether it succeeded)).
        let mut whole: Option<bool> = None;
        for (ti, tri) in self.triangles.iter().enumerate() {
            // Per triangle: a mesh light of many triangles is as long a
            // loop as many samples.
            if ctx.interrupted() {
                break;
            }
            let ng = self.normals[ti];
            let v0 = self.points[tri[0] as usize];
            let mut p0 = v0 - p;
            let plane = p0.dot(ng);
            // Facing away from the shading point: the back side emits nothing.
            if p0.dot(ng) >= 0.0 {
                continue;
            }
            let mut p1 = self.points[tri[1] as usize] - p;
            let mut p2 = self.points[tri[2] as usize] - p;
            if p0.dot(n) <= 0.0 && p1.dot(n) <= 0.0 && p2.dot(n) <= 0.0 {
                continue;
            }
            p0 = p0.normalize();
            p1 = p1.normalize();
            p2 = p2.normalize();
            let dot = p2.dot(p0);
            let h = p2 - p0 * dot;
            let hlen = h.length();
            if hlen <= 1e-6 {
                continue;
            }
            let h = h / hlen;
            let Some(n0) = unit(p0.cross(p1)) else {
                continue;
            };
            let Some(n1) = unit(p1.cross(p2)) else {
                continue;
            };
            let Some(n2) = unit(p2.cross(p0)) else {
                continue;
            };
            let cos_a = (-n2.dot(n0)).clamp(-1.0, 1.0);
            let cos_b = (-n0.dot(n1)).clamp(-1.0, 1.0);
            let cos_g = (-n1.dot(n2)).clamp(-1.0, 1.0);
            let alpha = cos_a.acos();
            let beta = cos_b.acos();
            let gamma = cos_g.acos();
            let area = alpha + beta + gamma - std::f32::consts::PI;
            let cos_c = p0.dot(p1).clamp(-1.0, 1.0);
            let sin_a = alpha.sin();
            let product = sin_a * cos_c;
            let count = if st.diffuse_depth > 0 {
                1
            } else {
                self.samples
            };
            let c = self.radiance * (area / count as f32);
            // Four samples at a time in SIMD lanes: the per-sample math is
            // a long chain of divisions and square roots, so lanes overlap
            // their latency. Results per sample are those of the scalar form.
            let frame = SampleFrame {
                p0,
                p1,
                h,
                ng,
                n,
                ngs: st.ng,
                cos_a,
                sin_a,
                product,
                alpha,
                area,
                plane,
            };
            // Enough rays to pay for one bundle search: one for the whole
            // light when its outline bounds them all, else one per triangle.
            let bundled = match (&self.outline, whole) {
                (Some(_), Some(b)) => b,
                (Some(o), None) => {
                    let b = count * self.triangles.len() as u32 >= 4 && ctx.begin_bundle(p, o);
                    whole = Some(b);
                    b
                }
                (None, _) => {
                    count >= 4 && ctx.begin_bundle(p, &tri.map(|k| self.points[k as usize]))
                }
            };
            let mut j = 0;
            while j < count {
                if ctx.interrupted() {
                    break;
                }
                let lanes = (count - j).min(4);
                let mut rx = [0.0f32; 4];
                let mut ry = [0.0f32; 4];
                for k in 0..lanes as usize {
                    rx[k] = st.random(j + k as u32, 0, count) as f32;
                    ry[k] = st.random(j + k as u32, 1, count) as f32;
                }
                let (dirs, ts, ok) = frame.directions(Vec4::from(rx), Vec4::from(ry));
                for k in 0..lanes as usize {
                    if ok & (1 << k) == 0 {
                        continue;
                    }
                    let dir = dirs[k];
                    let mut ray = Ray::new(p, dir);
                    // Stop just short of the emitter so it cannot shadow itself.
                    ray.tmax = ts[k] * (1.0 - 1e-4);
                    let tr = if bundled {
                        ctx.bundle_transmission(&ray)
                    } else {
                        ctx.transmission(&ray)
                    };
                    if tr != Vec3::ZERO {
                        ctx.samples.push(LightSample {
                            dir,
                            diffuse: c * tr,
                            specular: c * tr,
                        });
                    }
                }
                j += lanes;
            }
        }
        ctx.skip_instance = prev_skip;
    }
}

/// Per shading point and triangle: what Arvo's sampling needs.
struct SampleFrame {
    p0: Vec3,
    p1: Vec3,
    h: Vec3,
    /// Light triangle normal, shading normal, geometric normal.
    ng: Vec3,
    n: Vec3,
    ngs: Vec3,
    cos_a: f32,
    sin_a: f32,
    product: f32,
    alpha: f32,
    area: f32,
    /// (v0 − p)·ng: the plane distance numerator.
    plane: f32,
}

impl SampleFrame {
    /// Directions for four (rx, ry) pairs, their distances to the light's
    /// plane, and a bit mask of the lanes that face the light correctly.
    #[inline(always)]
    fn directions(&self, rx: Vec4, ry: Vec4) -> ([Vec3; 4], [f32; 4], u32) {
        let s = |v: f32| Vec4::splat(v);
        let phi = rx * s(self.area) - s(self.alpha) + s(std::f32::consts::PI);
        let (sin_phi, cos_phi) = sin_cos4(phi);
        let u = cos_phi + s(self.cos_a);
        let v = sin_phi - s(self.product);
        let q = (-v + s(self.cos_a) * (cos_phi * -v + sin_phi * u))
            / (s(self.sin_a) * (sin_phi * -v - cos_phi * u));
        let sq = (Vec4::ONE - q * q).max(Vec4::ZERO).sqrt();
        let (p0, p1, h) = (self.p0, self.p1, self.h);
        let ncx = s(p0.x) * q + s(h.x) * sq;
        let ncy = s(p0.y) * q + s(h.y) * sq;
        let ncz = s(p0.z) * q + s(h.z) * sq;
        let d = s(p1.x) * ncx + s(p1.y) * ncy + s(p1.z) * ncz;
        let z = Vec4::ONE - ry * (Vec4::ONE - d);
        let sz = (Vec4::ONE - z * z).max(Vec4::ZERO).sqrt();
        let (ndx, ndy, ndz) = (ncx - s(p1.x) * d, ncy - s(p1.y) * d, ncz - s(p1.z) * d);
        let len = (ndx * ndx + ndy * ndy + ndz * ndz).sqrt();
        let inv = Vec4::select(len.cmpgt(Vec4::ZERO), Vec4::ONE / len, Vec4::ZERO);
        let k = sz * inv;
        let dx = s(p1.x) * z + ndx * k;
        let dy = s(p1.y) * z + ndy * k;
        let dz = s(p1.z) * z + ndz * k;
        let dot = |a: Vec3| s(a.x) * dx + s(a.y) * dy + s(a.z) * dz;
        let dn = dot(self.ng);
        let t = s(self.plane) / dn;
        let ok = dot(self.n).cmpgt(Vec4::ZERO)
            & dot(self.ngs).cmpgt(Vec4::ZERO)
            & dn.cmplt(Vec4::ZERO)
            & t.cmpgt(Vec4::ZERO)
            & t.cmplt(s(f32::INFINITY));
        let (dx, dy, dz) = (dx.to_array(), dy.to_array(), dz.to_array());
        let dirs = [0, 1, 2, 3].map(|i| Vec3::new(dx[i], dy[i], dz[i]));
        (dirs, t.to_array(), ok.bitmask())
    }
}

/// sin and cos of four f32 angles ≥ 0 (within 1e-6 for x < 7, the range the
/// area-light sampler uses): a quadrant reduction by π/2 (split constant) and
/// Taylor-derived polynomials on [−π/4, π/4]. Inlined in the area-light
/// loops, where the library call was a measurable share of the time.
#[inline(always)]
fn sin_cos4(x: Vec4) -> (Vec4, Vec4) {
    // The high part of a two-term split of π/2, not FRAC_PI_2 itself.
    #[allow(clippy::approx_constant)]
    const PIO2_HI: f32 = 1.570_796_3;
    const PIO2_LO: f32 = -4.371_139e-8;
    let q = (x * std::f32::consts::FRAC_2_PI + Vec4::splat(0.5)).as_ivec4();
    let qf = q.as_vec4();
    let r = (x - qf * PIO2_HI) - qf * PIO2_LO;
    let r2 = r * r;
    let sp = r + r
        * r2
        * (Vec4::splat(-1.666_666_6e-1)
            + r2 * (Vec4::splat(8.333_331e-3)
                + r2 * (Vec4::splat(-1.984_059e-4) + r2 * 2.718_311e-6)));
    let cp = Vec4::ONE
        + r2 * (Vec4::splat(-0.5)
            + r2 * (Vec4::splat(4.166_664_6e-2)
                + r2 * (Vec4::splat(-1.388_731_6e-3) + r2 * 2.443_315_7e-5)));
    let odd = (q & IVec4::ONE).as_vec4().cmpgt(Vec4::splat(0.5));
    let (s0, c0) = (Vec4::select(odd, cp, sp), Vec4::select(odd, -sp, cp));
    // Quadrants 2 and 3 negate both; quadrant 1's cosine is already −sin.
    let neg = (q & IVec4::splat(2)).as_vec4().cmpgt(Vec4::ONE);
    (Vec4::select(neg, -s0, s0), Vec4::select(neg, -c0, c0))
}

/// The convex hull of coplanar `points` (plane normal `n`), counter-
/// clockwise about `n`, without collinear corners; `None` if they span no
/// area.
fn convex_outline(points: &[Vec3], n: Vec3) -> Option<Vec<Vec3>> {
    let (u, v) = n.any_orthonormal_pair();
    let mut pts: Vec<(f32, f32, Vec3)> = points.iter().map(|&p| (p.dot(u), p.dot(v), p)).collect();
    pts.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    let cross = |o: &(f32, f32, Vec3), a: &(f32, f32, Vec3), b: &(f32, f32, Vec3)| {
        (a.0 - o.0) * (b.1 - o.1) - (a.1 - o.1) * (b.0 - o.0)
    };
    // Andrew's monotone chain: the lower hull left to right, then the
    // upper hull right to left; each drops its last point (the next starts
    // there).
    let mut hull: Vec<(f32, f32, Vec3)> = Vec::new();
    for _ in 0..2 {
        let start = hull.len();
        for p in &pts {
            while hull.len() >= start + 2
                && cross(&hull[hull.len() - 2], &hull[hull.len() - 1], p) <= 0.0
            {
                hull.pop();
            }
            hull.push(*p);
        }
        hull.pop();
        pts.reverse();
    }
    (hull.len() >= 3).then(|| hull.into_iter().map(|h| h.2).collect())
}

fn unit(v: Vec3) -> Option<Vec3> {
    let l = v.length();
    (l > 1e-6).then(|| v / l)
}

#[cfg(test)]
mod outline_tests {
    use glam::Vec3;

    #[test]
    fn outline_of_a_quad_with_inner_and_edge_points() {
        let pts = [
            Vec3::new(0.0, 0.0, 2.0),
            Vec3::new(1.0, 0.0, 2.0),
            Vec3::new(0.5, 0.0, 2.0), // on an edge
            Vec3::new(1.0, 1.0, 2.0),
            Vec3::new(0.3, 0.4, 2.0), // inside
            Vec3::new(0.0, 1.0, 2.0),
        ];
        let o = super::convex_outline(&pts, Vec3::Z).unwrap();
        assert_eq!(o.len(), 4);
        for c in [pts[0], pts[1], pts[3], pts[5]] {
            assert!(o.contains(&c));
        }
        // Consecutive corners turn the same way about the normal.
        for k in 0..4 {
            let (a, b, c) = (o[k], o[(k + 1) % 4], o[(k + 2) % 4]);
            assert!((b - a).cross(c - b).z.abs() > 0.5);
        }
        assert!(super::convex_outline(&pts[..3], Vec3::Z).is_none());
    }
}

#[cfg(test)]
mod sin_cos_tests {
    use glam::Vec4;

    #[test]
    fn sin_cos4_matches_std() {
        let mut worst = 0.0f32;
        let mut x = 0.0f32;
        while x < 7.0 {
            let v = Vec4::new(x, x + 0.000_3, x + 0.000_7, x + 0.001);
            let (s, c) = super::sin_cos4(v);
            for k in 0..4 {
                let (es, ec) = v[k].sin_cos();
                worst = worst.max((s[k] - es).abs()).max((c[k] - ec).abs());
            }
            x += 0.001_37;
        }
        assert!(worst < 1e-6, "max error {worst}");
    }
}
