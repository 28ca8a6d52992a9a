//! Small math pieces shared by the core: colours as `Vec3`, Sunflow's
//! orthonormal basis construction, affine transforms kept as both directions.
use glam::{Mat4, Vec3};

/// Linear RGB.
pub type Rgb = Vec3;

/// An orthonormal basis (u, v, w); `w` is the normal. Built exactly as
/// Sunflow's `OrthoNormalBasis` so anisotropic shaders and bump maps orient
/// the same way.
#[derive(Clone, Copy, Debug)]
pub struct Onb {
    pub u: Vec3,
    pub v: Vec3,
    pub w: Vec3,
}

impl Onb {
    pub fn from_w(w: Vec3) -> Onb {
        Onb::from_unit_w(w.normalize())
    }
    /// [`Onb::from_w`] for an already unit `w`, skipping its normalisation.
    pub fn from_unit_w(w: Vec3) -> Onb {
        let v = if w.x.abs() < w.y.abs() && w.x.abs() < w.z.abs() {
            Vec3::new(0.0, w.z, -w.y)
        } else if w.y.abs() < w.z.abs() {
            Vec3::new(w.z, 0.0, -w.x)
        } else {
            Vec3::new(w.y, -w.x, 0.0)
        };
        let v = v.normalize();
        let u = v.cross(w);
        Onb { u, v, w }
    }
    /// `w` from the normal, `u` = normalize(v × w), `v` = w × u.
    pub fn from_wv(w: Vec3, v: Vec3) -> Onb {
        let w = w.normalize();
        let u = v.cross(w).normalize();
        let v = w.cross(u);
        Onb { u, v, w }
    }
    #[inline]
    pub fn to_world(self, a: Vec3) -> Vec3 {
        self.u * a.x + self.v * a.y + self.w * a.z
    }
    #[inline]
    pub fn to_local(self, a: Vec3) -> Vec3 {
        Vec3::new(a.dot(self.u), a.dot(self.v), a.dot(self.w))
    }
    pub fn flip_w(&mut self) {
        self.w = -self.w;
    }
}

/// An affine object-to-world transform with its inverse, cached.
#[derive(Clone, Copy, Debug)]
pub struct Xform {
    pub o2w: Mat4,
    pub w2o: Mat4,
    /// Transpose of `w2o`'s 3×3 block: maps object normals to world.
    pub normal: glam::Mat3,
    pub identity: bool,
}

impl Xform {
    pub fn new(o2w: Mat4) -> Xform {
        let w2o = o2w.inverse();
        Xform {
            o2w,
            w2o,
            normal: glam::Mat3::from_mat4(w2o).transpose(),
            identity: o2w == Mat4::IDENTITY,
        }
    }
    /// From both directions (a motion blend, where `w2o` is the blend of
    /// the inverted steps rather than the inverse of the blend).
    pub fn from_pair(o2w: Mat4, w2o: Mat4) -> Xform {
        Xform {
            o2w,
            w2o,
            normal: glam::Mat3::from_mat4(w2o).transpose(),
            identity: false,
        }
    }
    #[inline]
    pub fn point_to_world(&self, p: Vec3) -> Vec3 {
        if self.identity {
            p
        } else {
            self.o2w.transform_point3(p)
        }
    }
    #[inline]
    pub fn point_to_object(&self, p: Vec3) -> Vec3 {
        if self.identity {
            p
        } else {
            self.w2o.transform_point3(p)
        }
    }
    #[inline]
    pub fn vector_to_world(&self, v: Vec3) -> Vec3 {
        if self.identity {
            v
        } else {
            self.o2w.transform_vector3(v)
        }
    }
    /// World-space normal to object space (not normalised).
    #[inline]
    pub fn normal_to_object(&self, n: Vec3) -> Vec3 {
        if self.identity {
            n
        } else {
            glam::Mat3::from_mat4(self.o2w).transpose() * n
        }
    }
    /// Object-space normal to world (not normalised).
    #[inline]
    pub fn normal_to_world(&self, n: Vec3) -> Vec3 {
        if self.identity {
            n
        } else {
            self.normal * n
        }
    }
}

/// A ray with a `[tmin, tmax]` interval. The direction need not be unit
/// length in object space (distances then stay comparable with world space).
#[derive(Clone, Copy, Debug)]
pub struct Ray {
    pub o: Vec3,
    pub d: Vec3,
    pub tmin: f32,
    pub tmax: f32,
}

impl Ray {
    /// Unbounded ray: hits infinite primitives (background, sky).
    pub fn new(o: Vec3, d: Vec3) -> Ray {
        Ray {
            o,
            d,
            tmin: 0.0,
            tmax: f32::INFINITY,
        }
    }
    /// Ray from `a` to `b` with unit direction, ending at `b`.
    pub fn between(a: Vec3, b: Vec3) -> Ray {
        let d = b - a;
        let len = d.length();
        Ray {
            o: a,
            d: d / len,
            tmin: 0.0,
            tmax: len,
        }
    }
    #[inline]
    pub fn at(&self, t: f32) -> Vec3 {
        self.o + self.d * t
    }
}

/// Sunflow's `Color.hasContrast` per channel: |a−b|/(a+b) > thresh.
#[inline]
pub fn has_contrast(a: Rgb, b: Rgb, thresh: f32) -> bool {
    let c = |x: f32, y: f32| ((x - y).abs() / (x + y)) > thresh;
    c(a.x, b.x) || c(a.y, b.y) || c(a.z, b.z)
}

#[inline]
pub fn luminance(c: Rgb) -> f32 {
    0.2989 * c.x + 0.5866 * c.y + 0.1145 * c.z
}
