//! The world: every shape and instance, with the top-level BVH over the
//! bounded instances (or a box scan when there are few), and the ray
//! queries (closest hit, occlusion, shadow classes) over them.
use super::*;

/// All shapes and instances with the top-level BVH over bounded instances.
pub struct World {
    pub shapes: Vec<Shape>,
    pub instances: Vec<Instance>,
    pub(super) tlas: Option<obvhs::cwbvh::CwBvh>,
    /// TLAS leaf order → instance index.
    pub(super) tlas_inst: Vec<u32>,
    /// Unbounded finite instances (planes), tested by every ray.
    pub(super) unbounded: Vec<u32>,
    /// The infinite instance (background or sky) hit by escaping rays.
    pub infinite: Option<u32>,
    /// With only a few bounded instances a linear scan with box tests beats
    /// a top-level traversal; then these replace `tlas`.
    pub(super) few: Vec<u32>,
    pub(super) few_boxes: Vec<Box4>,
    /// World bounds of `few`, one by one (ray bundles test them).
    pub(super) few_bounds: Vec<Aabb>,
    /// Per instance: world centre and squared radius when it is a sphere
    /// under a similarity transform (shadow rays then skip the transform).
    pub(super) world_spheres: Vec<Option<(Vec3A, f32)>>,
    /// Per instance: lets shadow rays through (glass); see `set_see_through`.
    pub(super) see_through: Vec<bool>,
    /// Per instance: a ray-marched shape (julia), which the batched queries
    /// march several rays at a time.
    pub(super) marched: Vec<bool>,
    pub(super) any_marched: bool,
    /// No instance moves.
    pub(super) all_static: bool,
}

/// Whether a world-space sphere blocks the ray within (tmin, tmax).
#[inline(always)]
fn sphere_blocks(c: Vec3A, r2: f32, o: Vec3A, d: Vec3A, tmin: f32, tmax: f32) -> bool {
    let oc = o - c;
    analytic::half_b_root_in(d.dot(d), d.dot(oc), oc.dot(oc) - r2, tmin, tmax)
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
    analytic::nearest_root_in(
        analytic::solve_quadratic(a32 as f64, 2.0 * b32 as f64, c32 as f64),
        tmin,
        tmax,
    )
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
pub(super) struct Box4 {
    pub(super) lo: [Vec4; 3],
    pub(super) hi: [Vec4; 3],
    pub(super) lanes: u32,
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
    pub(super) fn local(inst: &Instance, o: Vec3A, d: Vec3A, time: f32) -> (Vec3A, Vec3A) {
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
    pub(super) fn hit_instance(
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
    pub(super) fn blocks(
        &self,
        i: u32,
        o: Vec3A,
        d: Vec3A,
        tmin: f32,
        tmax: f32,
        time: f32,
    ) -> bool {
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
    pub(super) fn closest(&self, ray: &Ray, time: f32, mut defer: impl FnMut(u32) -> bool) -> Hit {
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
    pub(super) fn or_infinite(&self, ray: &Ray, hit: Hit) -> Hit {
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
    pub(super) fn first_blocker(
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
                let n = cornell::interior_normal(hit.prim);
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
    use crate::render::math::Xform;
    use crate::scene::Transform;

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
