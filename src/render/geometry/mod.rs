//! Geometry: shapes in object space, instances placing them in the world, and
//! the top-level acceleration structure. Every hittable thing — meshes,
//! analytic primitives, and the infinite background/sky — answers through the
//! same [`Hit`] record and [`Surface`] frame.
pub mod analytic;
pub mod banchoff;
mod batch;
pub mod bezier;
pub mod bundle;
mod bvh_build;
mod cornell;
pub mod filemesh;
pub mod hair;
mod instance;
pub mod julia;
pub mod mesh;
pub mod particles;
pub mod sphereflake;
mod world;

pub use batch::MarchScratch;
pub use bundle::RayBundle;
pub use instance::{Instance, Motion};
pub use world::{ShadowClass, World};

use crate::render::math::{Onb, Ray};
use analytic::PlaneShape;
use glam::{Mat4, Vec2, Vec3, Vec3A, Vec4};
use mesh::Mesh;
use obvhs::{aabb::Aabb, BvhBuildParams};

/// Index of the instance a ray hit; [`Hit::NONE`] for a miss.
#[derive(Clone, Copy, Debug)]
pub struct Hit {
    pub t: f32,
    pub inst: u32,
    pub prim: u32,
    pub u: f32,
    pub v: f32,
}

impl Hit {
    pub const NONE_INST: u32 = u32::MAX;
    pub fn none() -> Hit {
        Hit {
            t: f32::INFINITY,
            inst: Hit::NONE_INST,
            prim: 0,
            u: 0.0,
            v: 0.0,
        }
    }
    #[inline]
    pub fn is_hit(&self) -> bool {
        self.inst != Hit::NONE_INST
    }
}

/// The shading frame a primitive reports at a hit (world space).
#[derive(Clone, Copy, Debug)]
pub struct Surface {
    pub n: Vec3,
    pub ng: Vec3,
    pub uv: Vec2,
    pub basis: Onb,
    /// Index into the instance's shader and modifier lists.
    pub slot: usize,
}

pub enum Shape {
    Mesh(Mesh),
    Sphere,
    Cylinder,
    Torus {
        ri: f32,
        ro: f32,
    },
    Box {
        lo: Vec3,
        hi: Vec3,
    },
    Plane(PlaneShape),
    Particles(particles::Particles),
    Banchoff,
    Hair(hair::Hair),
    Julia(julia::Julia),
    /// Hits keep the hit sphere's object-space centre in (u, v, prim as f32
    /// bits): the normal needs it and there is no other room in [`Hit`].
    Sphereflake(sphereflake::Sphereflake),
    /// Interior of the cornell box light.
    Cornell {
        lo: Vec3,
        hi: Vec3,
    },
    /// Background, sun/sky, IBL: hit by any ray with unbounded `tmax` that
    /// hits nothing else.
    Infinite,
}

impl Shape {
    /// Object-space bounds; `None` for unbounded shapes.
    pub fn bounds(&self) -> Option<(Vec3, Vec3)> {
        match self {
            Shape::Mesh(m) => Some(m.bounds),
            Shape::Sphere => Some((Vec3::splat(-1.0), Vec3::splat(1.0))),
            Shape::Cylinder => Some((Vec3::splat(-1.0), Vec3::splat(1.0))),
            Shape::Torus { ri, ro } => {
                let r = ri + ro;
                Some((Vec3::new(-r, -r, -ri), Vec3::new(r, r, *ri)))
            }
            Shape::Box { lo, hi } => Some((*lo, *hi)),
            Shape::Plane(_) | Shape::Infinite => None,
            Shape::Cornell { lo, hi } => Some((*lo, *hi)),
            Shape::Particles(p) => Some(p.bounds),
            Shape::Banchoff => Some(banchoff::bounds()),
            Shape::Hair(h) => Some(h.bounds),
            Shape::Julia(j) => Some(j.bounds()),
            Shape::Sphereflake(f) => Some(f.bounds()),
        }
    }

    /// Closest hit of an object-space ray; returns t (∞ for a miss) and
    /// fills `hit.prim/u/v`.
    #[inline]
    fn intersect(&self, oa: Vec3A, da: Vec3A, tmin: f32, tmax: f32, hit: &mut Hit) -> f32 {
        let da = positive_zeros(da);
        let (o, d) = (Vec3::from(oa), Vec3::from(da));
        match self {
            Shape::Mesh(m) => m.intersect(oa, da, tmin, tmax, hit),
            Shape::Sphere => analytic::sphere_intersect(o, d, tmin, tmax),
            Shape::Cylinder => analytic::cylinder_intersect(o, d, tmin, tmax),
            Shape::Torus { ri, ro } => analytic::torus_intersect(o, d, tmin, tmax, *ri, *ro),
            Shape::Box { lo, hi } => analytic::box_intersect(o, d, tmin, tmax, *lo, *hi, hit),
            Shape::Plane(p) => p.intersect(o, d, tmin, tmax),
            Shape::Particles(p) => p.intersect(oa, da, tmin, tmax, hit),
            Shape::Banchoff => banchoff::intersect(o, d, tmin, tmax),
            Shape::Hair(h) => h.intersect(oa, da, tmin, tmax, hit),
            Shape::Julia(j) => j.intersect(o, d, tmin, tmax),
            Shape::Sphereflake(f) => {
                let mut c = Vec3::ZERO;
                let t = f.intersect(o, d, tmin, tmax, &mut c);
                if t < tmax {
                    (hit.u, hit.v, hit.prim) = (c.x, c.y, c.z.to_bits());
                }
                t
            }
            Shape::Cornell { lo, hi } => match cornell::interior_hit(*lo, *hi, o, d, tmin, tmax) {
                Some((t, side)) => {
                    hit.prim = side;
                    t
                }
                None => f32::INFINITY,
            },
            Shape::Infinite => f32::INFINITY,
        }
    }

    #[inline]
    fn occluded(&self, o: Vec3A, d: Vec3A, tmin: f32, tmax: f32) -> bool {
        let d = positive_zeros(d);
        match self {
            Shape::Mesh(m) => m.occluded(o, d, tmin, tmax),
            Shape::Sphere => analytic::sphere_occludes(o.into(), d.into(), tmin, tmax),
            // direct: the generic path below builds a `Hit` for every shadow ray
            Shape::Plane(p) => p.intersect(o.into(), d.into(), tmin, tmax) < tmax,
            Shape::Particles(p) => p.occluded(o, d, tmin, tmax),
            Shape::Hair(h) => h.occluded(o, d, tmin, tmax),
            Shape::Sphereflake(f) => f.occluded(o.into(), d.into(), tmin, tmax),
            _ => {
                let mut h = Hit::none();
                self.intersect(o, d, tmin, tmax, &mut h) < tmax
            }
        }
    }
}

/// `d` with −0.0 components turned into +0.0: obvhs's CWBVH traversal
/// misses every node for a ray whose direction has a −0.0 component (e.g.
/// exactly −Z), so every ray is normalised this way before it reaches one.
#[inline(always)]
pub(crate) fn positive_zeros(d: Vec3A) -> Vec3A {
    d + Vec3A::ZERO
}
