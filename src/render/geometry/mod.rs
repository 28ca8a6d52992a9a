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
pub mod filemesh;
pub mod hair;
pub mod julia;
pub mod mesh;
pub mod particles;
pub mod sphereflake;

pub use batch::MarchScratch;
pub use bundle::RayBundle;

use crate::render::math::{Onb, Ray, Xform};
use crate::scene::Transform;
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

/// A shape placed in the world with its shader and modifier slots.
pub struct Instance {
    pub shape: u32,
    pub xform: Xform,
    /// Built shader indices per slot (`None` = no shader: black, still opaque).
    pub shaders: Vec<Option<u32>>,
    pub modifiers: Vec<Option<u32>>,
    /// Motion-blurred placement; `xform` then holds step 0.
    pub motion: Option<Box<Motion>>,
}

/// A moving instance's transform steps. Like the reference, rays go to
/// object space through the element-wise blend of the *inverted* steps and
/// shading comes back through the blend of the steps themselves.
pub struct Motion {
    pub o2w: Transform,
    pub w2o: Transform,
}

impl Motion {
    /// `None` unless `t` really moves (more than one step, t0 < t1).
    pub fn new(t: &Transform) -> Option<Motion> {
        match t {
            Transform::Motion { times, steps } if steps.len() > 1 && times.0 < times.1 => {
                Some(Motion {
                    o2w: t.clone(),
                    w2o: Transform::Motion {
                        times: *times,
                        steps: steps.iter().map(|m| m.inverse()).collect(),
                    },
                })
            }
            _ => None,
        }
    }

    pub fn steps(&self) -> &[Mat4] {
        match &self.o2w {
            Transform::Motion { steps, .. } => steps,
            Transform::Static(m) => std::slice::from_ref(m),
        }
    }

    #[inline]
    pub fn xform_at(&self, time: f32) -> Xform {
        Xform::from_pair(self.o2w.at(time), self.w2o.at(time))
    }
}

impl Instance {
    /// A static instance of `shape` without shaders (for tests).
    #[cfg(test)]
    pub fn test_instance(shape: u32, xform: Xform) -> Instance {
        Instance {
            shape,
            xform,
            shaders: vec![None],
            modifiers: Vec::new(),
            motion: None,
        }
    }

    pub fn shader(&self, slot: usize) -> Option<u32> {
        self.shaders.get(slot).copied().flatten()
    }
    pub fn modifier(&self, slot: usize) -> Option<u32> {
        self.modifiers.get(slot).copied().flatten()
    }
    /// The placement at scene time `time`.
    #[inline]
    pub fn xform_at(&self, time: f32) -> std::borrow::Cow<'_, Xform> {
        match &self.motion {
            None => std::borrow::Cow::Borrowed(&self.xform),
            Some(m) => std::borrow::Cow::Owned(m.xform_at(time)),
        }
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
    few_boxes: Vec<Box4>,
    /// World bounds of `few`, one by one (ray bundles test them).
    few_bounds: Vec<Aabb>,
    /// Per instance: world centre and squared radius when it is a sphere
    /// under a similarity transform (shadow rays then skip the transform).
    world_spheres: Vec<Option<(Vec3A, f32)>>,
    /// Per instance: lets shadow rays through (glass); see `set_see_through`.
    see_through: Vec<bool>,
    /// Per instance: a ray-marched shape (julia), which the batched queries
    /// march several rays at a time.
    marched: Vec<bool>,
    any_marched: bool,
    /// No instance moves.
    all_static: bool,
}

/// Whether a world-space sphere blocks the ray within (tmin, tmax).
#[inline(always)]
fn sphere_blocks(c: Vec3A, r2: f32, o: Vec3A, d: Vec3A, tmin: f32, tmax: f32) -> bool {
    let oc = o - c;
    let a = d.dot(d);
    let b = d.dot(oc);
    let disc = b * b - a * (oc.dot(oc) - r2);
    if disc < 0.0 {
        return false;
    }
    let s = disc.sqrt();
    let t0 = (-b - s) / a;
    let t1 = (-b + s) / a;
    (t0 > tmin && t0 < tmax) || (t1 > tmin && t1 < tmax)
}

/// Closest root of a world-space sphere in (tmin, tmax), solved in f64 and
/// compared against the f32 interval like the object-space version.
#[inline(always)]
fn sphere_world_t(c: Vec3A, r2: f32, o: Vec3A, d: Vec3A, tmin: f32, tmax: f32) -> f32 {
    let oc = o - c;
    let (a32, b32, c32) = (d.dot(d), d.dot(oc), oc.dot(oc) - r2);
    if b32 * b32 - a32 * c32 < -1e-4 * (b32 * b32).max(a32 * c32.abs()) {
        return f32::INFINITY;
    }
    match analytic::solve_quadratic(a32 as f64, 2.0 * b32 as f64, c32 as f64) {
        Some((t0, t1)) => {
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
        None => f32::INFINITY,
    }
}

/// Centre and squared radius of a unit sphere under `m`, if `m` keeps it a
/// sphere (uniform scale times rotation, plus translation).
fn similarity_sphere(m: &Mat4) -> Option<(Vec3A, f32)> {
    let (x, y, z) = (
        m.x_axis.truncate(),
        m.y_axis.truncate(),
        m.z_axis.truncate(),
    );
    let (lx, ly, lz) = (x.length_squared(), y.length_squared(), z.length_squared());
    let tol = 1e-6 * lx.max(ly).max(lz);
    let ortho = x.dot(y).abs() <= tol && y.dot(z).abs() <= tol && x.dot(z).abs() <= tol;
    if ortho && (lx - ly).abs() <= tol && (lx - lz).abs() <= tol && m.row(3) == glam::Vec4::W {
        Some((Vec3A::from(m.w_axis.truncate()), lx))
    } else {
        None
    }
}

/// Four instance bounding boxes in SIMD lanes; `lanes` masks the used ones.
#[derive(Clone, Copy, Debug)]
struct Box4 {
    lo: [Vec4; 3],
    hi: [Vec4; 3],
    lanes: u32,
}

impl Box4 {
    fn pack(boxes: &[Aabb]) -> Vec<Box4> {
        boxes
            .chunks(4)
            .map(|c| {
                let mut lo = [Vec4::splat(f32::INFINITY); 3];
                let mut hi = [Vec4::splat(f32::NEG_INFINITY); 3];
                for (k, b) in c.iter().enumerate() {
                    for a in 0..3 {
                        lo[a][k] = b.min[a];
                        hi[a][k] = b.max[a];
                    }
                }
                Box4 {
                    lo,
                    hi,
                    lanes: (1u32 << c.len()) - 1,
                }
            })
            .collect()
    }

    /// Bit k set when the ray's [tmin, tmax] overlaps box k.
    #[inline(always)]
    fn hits(&self, o: &[Vec4; 3], inv: &[Vec4; 3], tmin: f32, tmax: f32) -> u32 {
        let mut near = Vec4::splat(tmin);
        let mut far = Vec4::splat(tmax);
        for a in 0..3 {
            let t0 = (self.lo[a] - o[a]) * inv[a];
            let t1 = (self.hi[a] - o[a]) * inv[a];
            near = near.max(t0.min(t1));
            far = far.min(t0.max(t1));
        }
        near.cmple(far).bitmask() & self.lanes
    }
}

#[inline(always)]
fn splat3(v: Vec3A) -> [Vec4; 3] {
    [Vec4::splat(v.x), Vec4::splat(v.y), Vec4::splat(v.z)]
}

/// The answer of [`World::shadow_class`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ShadowClass {
    Clear,
    SeeThrough,
    Opaque,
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
                        // A blend of steps keeps every point inside the
                        // hull of its step positions.
                        let mut b = world_bounds(lo, hi, &inst.xform.o2w);
                        if let Some(m) = &inst.motion {
                            for s in m.steps() {
                                b = b.union(&world_bounds(lo, hi, s));
                            }
                        }
                        aabbs.push(b);
                        ids.push(i as u32);
                    }
                    None => unbounded.push(i as u32),
                },
            }
        }
        let n_inst = instances.len();
        let world_spheres = instances
            .iter()
            .map(|inst| match shapes[inst.shape as usize] {
                Shape::Sphere if inst.motion.is_none() => similarity_sphere(&inst.xform.o2w),
                _ => None,
            })
            .collect();
        let (mut few, mut few_boxes, mut few_bounds) = (Vec::new(), Vec::new(), Vec::new());
        let (tlas, tlas_inst) = if aabbs.len() <= FEW_INSTANCES {
            few = ids;
            few_boxes = Box4::pack(&aabbs);
            few_bounds = aabbs;
            (None, Vec::new())
        } else {
            let bvh = bvh_build::cwbvh(&aabbs, BvhBuildParams::medium_build());
            let order = bvh
                .primitive_indices
                .iter()
                .map(|&k| ids[k as usize])
                .collect();
            (Some(bvh), order)
        };
        let marched: Vec<bool> = instances
            .iter()
            .map(|inst| matches!(shapes[inst.shape as usize], Shape::Julia(_)))
            .collect();
        World {
            all_static: instances.iter().all(|i| i.motion.is_none()),
            any_marched: marched.iter().any(|&m| m),
            marched,
            shapes,
            instances,
            tlas,
            tlas_inst,
            unbounded,
            infinite,
            few,
            few_boxes,
            few_bounds,
            world_spheres,
            see_through: vec![false; n_inst],
        }
    }

    /// Object-space origin and direction of a world ray for an instance.
    #[inline(always)]
    fn local(inst: &Instance, o: Vec3A, d: Vec3A, time: f32) -> (Vec3A, Vec3A) {
        if let Some(m) = &inst.motion {
            let w2o = m.w2o.at(time);
            return (w2o.transform_point3a(o), w2o.transform_vector3a(d));
        }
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
        (tmin, tmax): (f32, f32),
        time: f32,
        best: &mut Hit,
    ) -> f32 {
        if let Some((c, r2)) = self.world_spheres[i as usize] {
            let t = sphere_world_t(c, r2, o, d, tmin, tmax);
            if t < tmax {
                *best = Hit {
                    t,
                    inst: i,
                    prim: 0,
                    u: 0.0,
                    v: 0.0,
                };
            }
            return t;
        }
        let inst = &self.instances[i as usize];
        let (lo, ld) = Self::local(inst, o, d, time);
        let mut h = Hit::none();
        let t = self.shapes[inst.shape as usize].intersect(lo, ld, tmin, tmax, &mut h);
        if t < tmax {
            *best = Hit { t, inst: i, ..h };
        }
        t
    }

    #[inline(always)]
    fn blocks(&self, i: u32, o: Vec3A, d: Vec3A, tmin: f32, tmax: f32, time: f32) -> bool {
        if let Some((c, r2)) = self.world_spheres[i as usize] {
            return sphere_blocks(c, r2, o, d, tmin, tmax);
        }
        let inst = &self.instances[i as usize];
        let (lo, ld) = Self::local(inst, o, d, time);
        self.shapes[inst.shape as usize].occluded(lo, ld, tmin, tmax)
    }

    /// Closest hit along `ray` (world space). Escaping unbounded rays hit the
    /// infinite instance, if any, at t = ∞.
    pub fn trace(&self, ray: &Ray) -> Hit {
        self.trace_at(ray, 0.0)
    }

    /// [`World::trace`] at scene time `time` (moving instances).
    pub fn trace_at(&self, ray: &Ray, time: f32) -> Hit {
        let hit = self.closest(ray, time, |_| false);
        self.or_infinite(ray, hit)
    }

    /// The closest hit of `ray` among instances that `defer` declines
    /// (it sees every instance the ray may hit), without the infinite one.
    #[inline(always)]
    fn closest(&self, ray: &Ray, time: f32, mut defer: impl FnMut(u32) -> bool) -> Hit {
        let mut hit = Hit::none();
        let (o, d) = (Vec3A::from(ray.o), positive_zeros(Vec3A::from(ray.d)));
        let tmin = ray.tmin;
        let mut tmax = ray.tmax;
        let mut test = |i: u32, tmax: f32, hit: &mut Hit| {
            if defer(i) {
                f32::INFINITY
            } else {
                self.hit_instance(i, o, d, (tmin, tmax), time, hit)
            }
        };
        for &i in &self.unbounded {
            let t = test(i, tmax, &mut hit);
            tmax = tmax.min(t);
        }
        if let Some(tlas) = &self.tlas {
            let r = obvhs::ray::Ray::new(o, d, tmin, tmax);
            tlas.ray_traverse(r, &mut obvhs::ray::RayHit::none(), |tr, id| {
                let t = test(self.tlas_inst[id], tr.tmax, &mut hit);
                if t < tr.tmax {
                    t
                } else {
                    f32::INFINITY
                }
            });
        } else if let [i] = self.few[..] {
            // A lone bounded instance (typically one big mesh): its own
            // BVH culls the ray, so the world-box test would be pure overhead.
            test(i, tmax, &mut hit);
        } else if !self.few.is_empty() {
            let (o4, inv4) = (splat3(o), splat3(d.recip()));
            for (g, b) in self.few_boxes.iter().enumerate() {
                let mut m = b.hits(&o4, &inv4, tmin, tmax);
                while m != 0 {
                    let k = m.trailing_zeros() as usize;
                    m &= m - 1;
                    let t = test(self.few[4 * g + k], tmax, &mut hit);
                    tmax = tmax.min(t);
                }
            }
        }
        hit
    }

    /// An unbounded ray that hit nothing hits the infinite instance, if any.
    #[inline(always)]
    fn or_infinite(&self, ray: &Ray, hit: Hit) -> Hit {
        match self.infinite {
            Some(i) if !hit.is_hit() && ray.tmax == f32::INFINITY => Hit {
                t: f32::INFINITY,
                inst: i,
                prim: 0,
                u: 0.0,
                v: 0.0,
            },
            _ => hit,
        }
    }

    /// What blocks `ray`: an opaque instance (the search stops at the first
    /// found), only see-through ones, or nothing. One traversal answers what
    /// separate tests for opaque and for see-through blockers would, which
    /// halves the cost of unblocked shadow rays in scenes with glass.
    /// `hint`, `skip` and `time` as for [`World::occluded`]; the hint follows
    /// opaque blockers only.
    pub fn shadow_class(&self, ray: &Ray, hint: &mut u32, skip: u32, time: f32) -> ShadowClass {
        let mut see_through = false;
        let opaque = self.first_blocker(
            ray,
            hint,
            skip,
            time,
            |i, blocks| {
                if blocks && self.see_through[i as usize] {
                    see_through = true;
                    false
                } else {
                    blocks
                }
            },
            |_| false,
        );
        if opaque {
            ShadowClass::Opaque
        } else if see_through {
            ShadowClass::SeeThrough
        } else {
            ShadowClass::Clear
        }
    }

    /// Whether anything blocks `ray` within its interval. An unbounded ray
    /// (tmax = ∞) is always blocked when an infinite instance exists, as in
    /// Sunflow (this is what makes unlimited ambient occlusion go dark under
    /// a sky or background; see `shaders`).
    ///
    /// `hint` is the instance that blocked the previous shadow ray of this
    /// thread (or `Hit::NONE_INST`); it is tested first, since consecutive
    /// light samples of one shading point are usually blocked by the same
    /// object, and updated with the blocker found.
    ///
    /// `skip` names an instance known not to block this ray (or
    /// `Hit::NONE_INST`).
    ///
    /// `time` is the scene time (moving instances).
    pub fn occluded(&self, ray: &Ray, hint: &mut u32, skip: u32, time: f32) -> bool {
        self.first_blocker(ray, hint, skip, time, |_, blocks| blocks, |_| false)
    }

    /// The shadow-ray search shared by [`World::occluded`] and
    /// [`World::shadow_class`]: offers `stops` each instance the ray may
    /// touch — the hint first, then the unbounded instances, then those whose
    /// bounds it crosses (except `skip`) — with whether that instance blocks
    /// the ray, until `stops` returns true. Returns
    /// whether it did (always true for an unbounded ray when an infinite
    /// instance exists) and makes that instance the new hint. A hint that did
    /// not stop the search is not offered again: it would answer the same.
    #[inline(always)]
    fn first_blocker(
        &self,
        ray: &Ray,
        hint: &mut u32,
        skip: u32,
        time: f32,
        mut stops: impl FnMut(u32, bool) -> bool,
        mut defer: impl FnMut(u32) -> bool,
    ) -> bool {
        if ray.tmax == f32::INFINITY && self.infinite.is_some() {
            return true;
        }
        let (o, d) = (Vec3A::from(ray.o), positive_zeros(Vec3A::from(ray.d)));
        let (tmin, tmax) = (ray.tmin, ray.tmax);
        let mut offer = |i: u32| !defer(i) && stops(i, self.blocks(i, o, d, tmin, tmax, time));
        let tried = *hint;
        if tried != Hit::NONE_INST && offer(tried) {
            return true;
        }
        let mut found = Hit::NONE_INST;
        if let Some(&i) = self.unbounded.iter().find(|&&i| i != tried && offer(i)) {
            found = i;
        } else if let Some(tlas) = &self.tlas {
            let r = obvhs::ray::Ray::new(o, d, tmin, tmax);
            tlas.ray_traverse_miss(r, |_, id| {
                let i = self.tlas_inst[id];
                if i != skip && i != tried && offer(i) {
                    found = i;
                    tmin
                } else {
                    f32::INFINITY
                }
            });
        } else {
            let (o4, inv4) = (splat3(o), splat3(d.recip()));
            'groups: for (g, b) in self.few_boxes.iter().enumerate() {
                let mut m = b.hits(&o4, &inv4, tmin, tmax);
                while m != 0 {
                    let k = m.trailing_zeros() as usize;
                    m &= m - 1;
                    let i = self.few[4 * g + k];
                    if i != skip && i != tried && offer(i) {
                        found = i;
                        break 'groups;
                    }
                }
            }
        }
        if found == Hit::NONE_INST {
            return false;
        }
        *hint = found;
        true
    }

    /// The shader/modifier slot of a hit without building its frame.
    pub fn shader_slot(&self, hit: &Hit) -> usize {
        let inst = &self.instances[hit.inst as usize];
        match &self.shapes[inst.shape as usize] {
            Shape::Mesh(m) => m.face_slot(hit.prim),
            _ => 0,
        }
    }

    /// The closest hit along `ray` among the see-through instances only.
    /// For the opacity chain of a shadow ray that [`World::shadow_class`]
    /// found blocked by see-through instances alone: nothing opaque lies on
    /// it, so only those can be hit.
    pub fn trace_see_through(&self, ray: &Ray, time: f32) -> Hit {
        self.closest(ray, time, |i| !self.see_through[i as usize])
    }

    /// Mark the instances whose surfaces let shadow rays through.
    pub fn set_see_through(&mut self, flags: Vec<bool>) {
        assert_eq!(flags.len(), self.instances.len());
        self.see_through = flags;
    }

    /// The shading frame at a (finite) hit of a ray with direction `d` at
    /// scene time `time`.
    pub fn surface(&self, hit: &Hit, p: Vec3, d: Vec3, time: f32) -> Surface {
        let inst = &self.instances[hit.inst as usize];
        let xf = &*inst.xform_at(time);
        match &self.shapes[inst.shape as usize] {
            Shape::Mesh(m) => m.surface(xf, hit),
            Shape::Sphere => analytic::sphere_surface(xf, p),
            Shape::Cylinder => analytic::cylinder_surface(xf, p),
            Shape::Torus { ri, ro } => analytic::torus_surface(xf, p, *ri, *ro),
            Shape::Box { .. } => analytic::box_surface(xf, hit.prim),
            Shape::Plane(pl) => pl.surface(xf, p),
            Shape::Particles(pa) => pa.surface(xf, hit, p),
            Shape::Banchoff => banchoff::surface(xf, p),
            Shape::Hair(h) => h.surface(xf, hit, d),
            Shape::Julia(j) => j.surface(xf, p),
            Shape::Sphereflake(_) => sphereflake::Sphereflake::surface(
                xf,
                p,
                Vec3::new(hit.u, hit.v, f32::from_bits(hit.prim)),
            ),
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

    /// The shading point of a finite hit at `p` with frame `s`: the hit
    /// point itself, except on a Julia set, which Sunflow lifts off its
    /// (approximate) surface along the normal before shading.
    pub fn shading_point(&self, hit: &Hit, p: Vec3, s: &Surface) -> Vec3 {
        let inst = &self.instances[hit.inst as usize];
        match &self.shapes[inst.shape as usize] {
            Shape::Julia(j) => p + s.n * j.lift(),
            _ => p,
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A unit sphere moving from x = 0 at t = 0 to x = 4 at t = 1.
    fn moving_sphere() -> World {
        let t = Transform::Motion {
            times: (0.0, 1.0),
            steps: vec![
                Mat4::IDENTITY,
                Mat4::from_translation(Vec3::new(4.0, 0.0, 0.0)),
            ],
        };
        let inst = Instance {
            shape: 0,
            xform: Xform::new(t.first()),
            shaders: vec![None],
            modifiers: Vec::new(),
            motion: Motion::new(&t).map(Box::new),
        };
        World::new(vec![Shape::Sphere], vec![inst])
    }

    #[test]
    fn moving_instance_is_hit_where_it_is_at_the_ray_time() {
        let w = moving_sphere();
        // A ray down onto x = 4 misses at t = 0, hits at t = 1 (the world
        // bounds cover both steps) and at t = 0.5 misses again (x = 2).
        let r = Ray::new(Vec3::new(4.0, 0.0, 5.0), -Vec3::Z);
        assert!(!w.trace_at(&r, 0.0).is_hit());
        let h = w.trace_at(&r, 1.0);
        assert!(h.is_hit() && (h.t - 4.0).abs() < 1e-5, "t = {}", h.t);
        assert!(!w.trace_at(&r, 0.5).is_hit());
        let r2 = Ray::new(Vec3::new(2.0, 0.0, 5.0), -Vec3::Z);
        assert!(w.trace_at(&r2, 0.5).is_hit());
        let mut hint = Hit::NONE_INST;
        let mut s = Ray::between(Vec3::new(4.0, 0.0, 5.0), Vec3::new(4.0, 0.0, -5.0));
        s.tmin = 0.0;
        assert!(w.occluded(&s, &mut hint, Hit::NONE_INST, 1.0));
        let mut hint = Hit::NONE_INST;
        assert!(!w.occluded(&s, &mut hint, Hit::NONE_INST, 0.0));
        // Shading at t = 1 uses the t = 1 placement: normal up at the top.
        let p = r.at(h.t);
        let sf = w.surface(&h, p, r.d, 1.0);
        assert!((sf.n - Vec3::Z).length() < 1e-5);
    }

    #[test]
    fn one_step_or_empty_interval_does_not_move() {
        let steps = vec![Mat4::IDENTITY, Mat4::from_translation(Vec3::X)];
        assert!(Motion::new(&Transform::Motion {
            times: (1.0, 1.0),
            steps: steps.clone()
        })
        .is_none());
        assert!(Motion::new(&Transform::Motion {
            times: (0.0, 1.0),
            steps: steps[..1].to_vec()
        })
        .is_none());
        let m = Motion::new(&Transform::Motion {
            times: (0.0, 1.0),
            steps,
        })
        .unwrap();
        let x = m.xform_at(0.25);
        assert!((x.o2w.w_axis.x - 0.25).abs() < 1e-6);
        assert!((x.w2o.w_axis.x + 0.25).abs() < 1e-6);
    }
}
