//! Triangle area lights (`meshlight`, and the cornell box ceiling): one-sided
//! emitters sampled per triangle by Arvo's spherical-triangle method, so each
//! sample is weighted by the triangle's solid angle.
use crate::render::math::{Ray, Rgb};
use crate::render::state::{LightSample, ShadingState};
use crate::render::trace::Ctx;
use glam::Vec3;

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
        TriangleLight {
            points,
            triangles,
            normals,
            radiance,
            samples,
            skip_instance: crate::render::geometry::Hit::NONE_INST,
        }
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
        for (ti, tri) in self.triangles.iter().enumerate() {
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
            for j in 0..count {
                let rx = st.random(j, 0, count);
                let ry = st.random(j, 1, count);
                let phi = rx as f32 * area - alpha + std::f32::consts::PI;
                let (sin_phi, cos_phi) = crate::render::math::sin_cos(phi);
                let u = cos_phi + cos_a;
                let v = sin_phi - product;
                let q = (-v + cos_a * (cos_phi * -v + sin_phi * u))
                    / (sin_a * (sin_phi * -v - cos_phi * u));
                let sq = (1.0 - q * q).max(0.0).sqrt();
                let nc = p0 * q + h * sq;
                let d = p1.dot(nc);
                let z = 1.0 - ry as f32 * (1.0 - d);
                let sz = (1.0 - z * z).max(0.0).sqrt();
                let nd = (nc - p1 * d).normalize_or_zero();
                let dir = p1 * z + nd * sz;
                let dn = dir.dot(ng);
                if dir.dot(n) > 0.0 && dir.dot(st.ng) > 0.0 && dn < 0.0 {
                    // The direction lies inside the triangle's spherical
                    // image, so only the distance to its plane is needed.
                    let t = plane / dn;
                    if !(t > 0.0 && t.is_finite()) {
                        continue;
                    }
                    let mut ray = Ray::new(p, dir);
                    // Stop just short of the emitter so it cannot shadow itself.
                    ray.tmax = t * (1.0 - 1e-4);
                    let tr = ctx.transmission(&ray);
                    if tr != Vec3::ZERO {
                        ctx.samples.push(LightSample {
                            dir,
                            diffuse: c * tr,
                            specular: c * tr,
                        });
                    }
                }
            }
        }
        ctx.skip_instance = prev_skip;
    }

    /// Total emitted power estimate (radiance × area × π), for photon splits.
    pub fn area(&self) -> f32 {
        self.triangles
            .iter()
            .map(|t| {
                let (a, b, c) = (
                    self.points[t[0] as usize],
                    self.points[t[1] as usize],
                    self.points[t[2] as usize],
                );
                0.5 * (b - a).cross(c - a).length()
            })
            .sum()
    }
}

fn unit(v: Vec3) -> Option<Vec3> {
    let l = v.length();
    (l > 1e-6).then(|| v / l)
}
