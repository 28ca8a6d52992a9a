//! Geometry: shapes in object space, instances placing them in the world, and
//! the top-level acceleration structure. Every hittable thing — meshes,
//! analytic primitives, and the infinite background/sky — answers through the
//! same [`Hit`] record and [`Surface`] frame.
pub mod analytic;
pub mod bezier;
pub mod mesh;

use crate::render::math::{Onb, Ray, Xform};
use analytic::PlaneShape;
use glam::{Mat4, Vec2, Vec3, Vec3A};
use mesh::Mesh;
use obvhs::{aabb::Aabb, BvhBuildParams};
use std::time::Duration;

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
        }
    }

    /// Closest hit of an object-space ray; returns t (∞ for a miss) and
    /// fills `hit.prim/u/v`.
    #[inline]
    fn intersect(&self, oa: Vec3A, da: Vec3A, tmin: f32, tmax: f32, hit: &mut Hit) -> f32 {
        let (o, d) = (Vec3::from(oa), Vec3::from(da));
        match self {
            Shape::Mesh(m) => m.intersect(oa, da, tmin, tmax, hit),
            Shape::Sphere => analytic::sphere_intersect(o, d, tmin, tmax),
            Shape::Cylinder => analytic::cylinder_intersect(o, d, tmin, tmax),
            Shape::Torus { ri, ro } => analytic::torus_intersect(o, d, tmin, tmax, *ri, *ro),
            Shape::Box { lo, hi } => analytic::box_intersect(o, d, tmin, tmax, *lo, *hi, hit),
            Shape::Plane(p) => p.intersect(o, d, tmin, tmax),
            Shape::Cornell { lo, hi } => {
                match crate::render::lights::CornellBox::intersect(*lo, *hi, o, d, tmin, tmax) {
                    Some((t, side)) => {
                        hit.prim = side;
                        t
                    }
                    None => f32::INFINITY,
                }
            }
            Shape::Infinite => f32::INFINITY,
        }
    }

    #[inline]
    fn occluded(&self, o: Vec3A, d: Vec3A, tmin: f32, tmax: f32) -> bool {
        match self {
            Shape::Mesh(m) => m.occluded(o, d, tmin, tmax),
            _ => {
                let mut h = Hit::none();
                self.intersect(o, d, tmin, tmax, &mut h) < tmax
            }
        }
    }
}

/// A shape placed in the world with its shader and modifier slots.
pub struct Instance {
    pub shape: u32,
    pub xform: Xform,
    /// Built shader indices per slot (`None` = no shader: black, still opaque).
    pub shaders: Vec<Option<u32>>,
    pub modifiers: Vec<Option<u32>>,
    /// Primitive lights (mesh/sphere lights, cornell box) shade themselves.
    pub light: Option<u32>,
}

impl Instance {
    pub fn shader(&self, slot: usize) -> Option<u32> {
        self.shaders.get(slot).copied().flatten()
    }
    pub fn modifier(&self, slot: usize) -> Option<u32> {
        self.modifiers.get(slot).copied().flatten()
    }
}

/// All shapes and instances with the top-level BVH over bounded instances.
pub struct World {
    pub shapes: Vec<Shape>,
    pub instances: Vec<Instance>,
    tlas: Option<obvhs::cwbvh::CwBvh>,
    /// TLAS leaf order → instance index.
    tlas_inst: Vec<u32>,
    /// Unbounded finite instances (planes), tested by every ray.
    unbounded: Vec<u32>,
    /// The infinite instance (background or sky) hit by escaping rays.
    pub infinite: Option<u32>,
    /// With only a few bounded instances a linear scan with box tests beats
    /// a top-level traversal; then these replace `tlas`.
    few: Vec<u32>,
    few_bounds: Vec<Aabb>,
}

/// Ray/box slab test over [tmin, tmax].
#[inline(always)]
fn slab(b: &Aabb, o: Vec3A, inv: Vec3A, tmin: f32, tmax: f32) -> bool {
    let t0 = (b.min - o) * inv;
    let t1 = (b.max - o) * inv;
    let near = t0.min(t1).max_element().max(tmin);
    let far = t0.max(t1).min_element().min(tmax);
    near <= far
}

/// Up to this many bounded instances skip the top-level BVH.
const FEW_INSTANCES: usize = 16;

fn world_bounds(lo: Vec3, hi: Vec3, m: &Mat4) -> Aabb {
    let mut b = Aabb::empty();
    for i in 0..8 {
        let c = Vec3::new(
            if i & 1 == 0 { lo.x } else { hi.x },
            if i & 2 == 0 { lo.y } else { hi.y },
            if i & 4 == 0 { lo.z } else { hi.z },
        );
        b.extend(Vec3A::from(m.transform_point3(c)));
    }
    b
}

impl World {
    pub fn new(shapes: Vec<Shape>, instances: Vec<Instance>) -> World {
        let mut aabbs = Vec::new();
        let mut ids = Vec::new();
        let mut unbounded = Vec::new();
        let mut infinite = None;
        for (i, inst) in instances.iter().enumerate() {
            let shape = &shapes[inst.shape as usize];
            match shape {
                Shape::Infinite => {
                    if infinite.is_none() {
                        infinite = Some(i as u32);
                    }
                }
                _ => match shape.bounds() {
                    Some((lo, hi)) => {
                        aabbs.push(world_bounds(lo, hi, &inst.xform.o2w));
                        ids.push(i as u32);
                    }
                    None => unbounded.push(i as u32),
                },
            }
        }
        let (mut few, mut few_bounds) = (Vec::new(), Vec::new());
        let (tlas, tlas_inst) = if aabbs.len() <= FEW_INSTANCES {
            few = ids;
            few_bounds = aabbs;
            (None, Vec::new())
        } else {
            let bvh = obvhs::cwbvh::builder::build_cwbvh(
                &aabbs,
                BvhBuildParams::medium_build(),
                &mut Duration::default(),
            );
            let order = bvh
                .primitive_indices
                .iter()
                .map(|&k| ids[k as usize])
                .collect();
            (Some(bvh), order)
        };
        World {
            shapes,
            instances,
            tlas,
            tlas_inst,
            unbounded,
            infinite,
            few,
            few_bounds,
        }
    }

    /// Object-space origin and direction of a world ray for an instance.
    #[inline(always)]
    fn local(inst: &Instance, o: Vec3A, d: Vec3A) -> (Vec3A, Vec3A) {
        if inst.xform.identity {
            (o, d)
        } else {
            (
                inst.xform.w2o.transform_point3a(o),
                inst.xform.w2o.transform_vector3a(d),
            )
        }
    }

    #[inline(always)]
    fn hit_instance(
        &self,
        i: u32,
        o: Vec3A,
        d: Vec3A,
        tmin: f32,
        tmax: f32,
        best: &mut Hit,
    ) -> f32 {
        let inst = &self.instances[i as usize];
        let (lo, ld) = Self::local(inst, o, d);
        let mut h = Hit::none();
        let t = self.shapes[inst.shape as usize].intersect(lo, ld, tmin, tmax, &mut h);
        if t < tmax {
            *best = Hit { t, inst: i, ..h };
        }
        t
    }

    #[inline(always)]
    fn blocks(&self, i: u32, o: Vec3A, d: Vec3A, tmin: f32, tmax: f32) -> bool {
        let inst = &self.instances[i as usize];
        let (lo, ld) = Self::local(inst, o, d);
        self.shapes[inst.shape as usize].occluded(lo, ld, tmin, tmax)
    }

    /// Closest hit along `ray` (world space). Escaping unbounded rays hit the
    /// infinite instance, if any, at t = ∞.
    pub fn trace(&self, ray: &Ray) -> Hit {
        let mut hit = Hit::none();
        let (o, d) = (Vec3A::from(ray.o), Vec3A::from(ray.d));
        let tmin = ray.tmin;
        let mut tmax = ray.tmax;
        for &i in &self.unbounded {
            let t = self.hit_instance(i, o, d, tmin, tmax, &mut hit);
            tmax = tmax.min(t);
        }
        if let Some(tlas) = &self.tlas {
            let r = obvhs::ray::Ray::new(o, d, tmin, tmax);
            tlas.ray_traverse(r, &mut obvhs::ray::RayHit::none(), |tr, id| {
                let t = self.hit_instance(self.tlas_inst[id], o, d, tmin, tr.tmax, &mut hit);
                if t < tr.tmax {
                    t
                } else {
                    f32::INFINITY
                }
            });
        } else if !self.few.is_empty() {
            let inv = d.recip();
            for (k, &i) in self.few.iter().enumerate() {
                if slab(&self.few_bounds[k], o, inv, tmin, tmax) {
                    let t = self.hit_instance(i, o, d, tmin, tmax, &mut hit);
                    tmax = tmax.min(t);
                }
            }
        }
        if !hit.is_hit() && ray.tmax == f32::INFINITY {
            if let Some(i) = self.infinite {
                hit = Hit {
                    t: f32::INFINITY,
                    inst: i,
                    prim: 0,
                    u: 0.0,
                    v: 0.0,
                };
            }
        }
        hit
    }

    /// Whether anything blocks `ray` within its interval. An unbounded ray
    /// (tmax = ∞) is always blocked when an infinite instance exists, as in
    /// Sunflow (this is what makes unlimited ambient occlusion go dark under
    /// a sky or background; see `shaders`).
    pub fn occluded(&self, ray: &Ray) -> bool {
        if ray.tmax == f32::INFINITY && self.infinite.is_some() {
            return true;
        }
        let (o, d) = (Vec3A::from(ray.o), Vec3A::from(ray.d));
        let (tmin, tmax) = (ray.tmin, ray.tmax);
        for &i in &self.unbounded {
            if self.blocks(i, o, d, tmin, tmax) {
                return true;
            }
        }
        if let Some(tlas) = &self.tlas {
            let r = obvhs::ray::Ray::new(o, d, tmin, tmax);
            !tlas.ray_traverse_miss(r, |_, id| {
                if self.blocks(self.tlas_inst[id], o, d, tmin, tmax) {
                    tmin
                } else {
                    f32::INFINITY
                }
            })
        } else {
            let inv = d.recip();
            self.few.iter().enumerate().any(|(k, &i)| {
                slab(&self.few_bounds[k], o, inv, tmin, tmax) && self.blocks(i, o, d, tmin, tmax)
            })
        }
    }

    /// The shading frame at a (finite) hit.
    pub fn surface(&self, hit: &Hit, p: Vec3) -> Surface {
        let inst = &self.instances[hit.inst as usize];
        let xf = &inst.xform;
        match &self.shapes[inst.shape as usize] {
            Shape::Mesh(m) => m.surface(xf, hit),
            Shape::Sphere => analytic::sphere_surface(xf, p),
            Shape::Cylinder => analytic::cylinder_surface(xf, p),
            Shape::Torus { ri, ro } => analytic::torus_surface(xf, p, *ri, *ro),
            Shape::Box { .. } => analytic::box_surface(xf, hit.prim),
            Shape::Plane(pl) => pl.surface(xf, p),
            Shape::Cornell { .. } => {
                let n = crate::render::lights::CornellBox::normal(hit.prim);
                Surface {
                    n,
                    ng: n,
                    uv: Vec2::ZERO,
                    basis: Onb::from_w(n),
                    slot: 0,
                }
            }
            Shape::Infinite => Surface {
                n: Vec3::ZERO,
                ng: Vec3::ZERO,
                uv: Vec2::ZERO,
                basis: Onb::from_w(Vec3::Z),
                slot: 0,
            },
        }
    }

    /// World-space corners of a hit mesh triangle (for the wireframe shader).
    pub fn triangle_world_points(&self, hit: &Hit) -> Option<[Vec3; 3]> {
        let inst = &self.instances[hit.inst as usize];
        match &self.shapes[inst.shape as usize] {
            Shape::Mesh(m) => Some(
                m.triangle_points(hit.prim)
                    .map(|p| inst.xform.point_to_world(p)),
            ),
            _ => None,
        }
    }

    pub fn triangle_count(&self) -> u64 {
        self.shapes
            .iter()
            .map(|s| match s {
                Shape::Mesh(m) => m.triangle_count() as u64,
                _ => 0,
            })
            .sum()
    }
}
