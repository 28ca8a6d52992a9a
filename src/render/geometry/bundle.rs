//! Ray bundles: rays that share an origin and stay inside one pyramid —
//! the shadow rays from a shading point to an area light (the pyramid of
//! the point and the light's convex outline, or one of its triangles), or
//! the camera rays of one image tile (the pyramid of the eye and the tile's
//! corners). One traversal of each BVH with that pyramid (obvhs's
//! `traverse!` with a pyramid node test) finds the few mesh triangles any
//! of those rays could hit; each ray then tests only those, eight at a
//! time, instead of traversing every BVH it crosses.
//!
//! The answers are those of [`World::occluded`] and [`World::trace_at`]:
//! the candidates are found conservatively, each is tested with the
//! one-ray triangle test's operations, and the instances that are not
//! meshes are tested whole.
use super::{Hit, Shape, World};
use crate::render::math::Ray;
use glam::{Mat4, UVec2, Vec3, Vec3A};
use obvhs::aabb::Aabb;
use obvhs::cwbvh::{node::CwBvhNode, CwBvh};
use wide::f32x8;

/// A mesh instance's candidates are dropped for a per-ray traversal when
/// the pyramid reaches more triangles than this (a blocker lies across
/// it, and traversing with early exit is then cheaper than testing them).
const MAX_CANDIDATES: usize = 24;

/// The same for camera-ray bundles, which test every candidate.
const MAX_PRIMARY_CANDIDATES: usize = 512;

/// Camera-ray bundles with more instances to test whole are not used.
const MAX_PRIMARY_WHOLE: usize = 4;

/// Most polygon corners a [`Pyramid`] takes.
pub const MAX_BASE: usize = 7;

/// The convex hull of an apex and a convex planar polygon (a light triangle,
/// or the outline of a planar light), as its bounding box and its planes
/// (inside: `n·x ≤ d + slack`).
#[derive(Clone, Copy, Debug)]
pub struct Pyramid {
    lo: Vec3A,
    hi: Vec3A,
    n: [Vec3A; MAX_BASE + 1],
    d: [f32; MAX_BASE + 1],
    planes: usize,
    /// The apex, then the polygon corners (for per-triangle plane tests).
    corners: [Vec3A; MAX_BASE + 1],
    ncorners: usize,
    /// Absolute tolerance of every test (round-off of the ray ends).
    slack: f32,
}

impl Pyramid {
    /// The hull of `apex` and `base` (3 to [`MAX_BASE`] corners of a convex
    /// planar polygon, in order), or `None` when it is too flat to cull with
    /// (the apex in or near the polygon's plane).
    pub fn new(apex: Vec3, base: &[Vec3]) -> Option<Pyramid> {
        let nb = base.len();
        if !(3..=MAX_BASE).contains(&nb) {
            return None;
        }
        let mut c = [Vec3A::ZERO; MAX_BASE + 1];
        c[0] = apex.into();
        for (k, p) in base.iter().enumerate() {
            c[k + 1] = (*p).into();
        }
        let cs = &c[..=nb];
        let (mut lo, mut hi) = (c[0], c[0]);
        for p in cs {
            lo = lo.min(*p);
            hi = hi.max(*p);
        }
        let size = (hi - lo).max_element();
        if !(size > 0.0 && size.is_finite()) {
            return None;
        }
        let centre = cs[1..].iter().copied().sum::<Vec3A>() / nb as f32;
        // Base plane from the polygon's area vector (robust for any convex
        // polygon), facing away from the apex.
        let mut area = Vec3A::ZERO;
        for k in 0..nb {
            area += (cs[1 + k] - centre).cross(cs[1 + (k + 1) % nb] - centre);
        }
        let len = area.length();
        // Written so that a NaN length is refused too.
        #[allow(clippy::neg_cmp_op_on_partial_ord)]
        if !(len > 0.0) {
            return None;
        }
        let mut nbase = area / len;
        let height = nbase.dot(c[0] - centre);
        if height.abs() <= 1e-3 * size {
            return None;
        }
        if height > 0.0 {
            nbase = -nbase;
        }
        // Light ends are computed through a direction and a distance, so
        // they may sit a few ulps outside the hull.
        let slack = 1e-4 * size;
        let mut t = Pyramid {
            lo: lo - Vec3A::splat(slack),
            hi: hi + Vec3A::splat(slack),
            n: [Vec3A::ZERO; MAX_BASE + 1],
            d: [0.0; MAX_BASE + 1],
            planes: 1,
            corners: c,
            ncorners: nb + 1,
            slack,
        };
        t.n[0] = nbase;
        t.d[0] = nbase.dot(centre);
        for k in 0..nb {
            let (a, b) = (cs[1 + k], cs[1 + (k + 1) % nb]);
            let n = (a - c[0]).cross(b - c[0]);
            let len = n.length();
            // Written so that a NaN length is skipped too.
            #[allow(clippy::neg_cmp_op_on_partial_ord)]
            if !(len > 0.0) {
                continue;
            }
            let mut n = n / len;
            if n.dot(centre - c[0]) > 0.0 {
                n = -n;
            }
            t.n[t.planes] = n;
            t.d[t.planes] = n.dot(c[0]);
            t.planes += 1;
        }
        Some(t)
    }

    /// The hull under an affine map (world to object space).
    fn transformed(&self, m: &Mat4) -> Option<Pyramid> {
        let mut base = [Vec3::ZERO; MAX_BASE];
        let nb = self.ncorners - 1;
        for (b, &c) in base.iter_mut().zip(&self.corners[1..=nb]) {
            *b = m.transform_point3a(c).into();
        }
        Pyramid::new(m.transform_point3a(self.corners[0]).into(), &base[..nb])
    }

    /// Whether the box may meet the hull (false only when it cannot).
    #[inline(always)]
    fn overlaps(&self, lo: Vec3A, hi: Vec3A) -> bool {
        if lo.cmpgt(self.hi).any() || hi.cmplt(self.lo).any() {
            return false;
        }
        for k in 0..self.planes {
            let n = self.n[k];
            // The box corner deepest inside this plane.
            let nearest = Vec3A::select(n.cmpgt(Vec3A::ZERO), lo, hi);
            if n.dot(nearest) > self.d[k] + self.slack {
                return false;
            }
        }
        true
    }

    /// [`Pyramid::overlaps`] of eight boxes (x, y, z lanes of their
    /// corners): bit k set when box k may meet the hull.
    #[inline(always)]
    fn overlaps8(&self, lo: &[f32x8; 3], hi: &[f32x8; 3]) -> u32 {
        let s = f32x8::splat;
        let mut ok = lo[0].simd_le(s(self.hi.x))
            & lo[1].simd_le(s(self.hi.y))
            & lo[2].simd_le(s(self.hi.z))
            & hi[0].simd_ge(s(self.lo.x))
            & hi[1].simd_ge(s(self.lo.y))
            & hi[2].simd_ge(s(self.lo.z));
        for k in 0..self.planes {
            let n = self.n[k];
            let near = |a: usize| if n[a] > 0.0 { lo[a] } else { hi[a] };
            let depth = near(0) * s(n.x) + near(1) * s(n.y) + near(2) * s(n.z);
            ok &= depth.simd_le(s(self.d[k] + self.slack));
        }
        ok.to_bitmask()
    }

    /// Whether a plane `r·x + w = 0` (not normalised) passes through the
    /// hull, i.e. the corners are not all strictly on one side.
    #[inline(always)]
    fn crosses_plane(&self, r: Vec3A, w: f32) -> bool {
        let tol = self.slack * r.length();
        let (mut min, mut max) = (f32::INFINITY, f32::NEG_INFINITY);
        for p in &self.corners[..self.ncorners] {
            let s = r.dot(*p) + w;
            min = min.min(s);
            max = max.max(s);
        }
        min <= tol && max >= -tol
    }

    /// The traversal order hint for obvhs: from the apex into the hull.
    fn direction(&self) -> Vec3A {
        let c = &self.corners[..self.ncorners];
        let d = c[1..].iter().copied().sum::<Vec3A>() / (c.len() - 1) as f32 - c[0];
        // obvhs's traversal misses every node for −0.0 components.
        d + Vec3A::ZERO
    }
}

/// Primitive slots (into `bvh.primitive_indices`) of the leaves whose boxes
/// may meet `t`, passed to `visit` until it returns false.
fn leaves_in(bvh: &CwBvh, t: &Pyramid, mut visit: impl FnMut(usize) -> bool) {
    if bvh.nodes.is_empty() {
        return;
    }
    let mut state = bvh.new_traversal(t.direction());
    let mut node: &CwBvhNode;
    // The macro's primitive block runs in an inner loop: leave the whole
    // traversal through the label.
    'search: {
        obvhs::traverse!(bvh, node, state, node_mask(node, state.oct_inv4, t), {
            if !visit(state.primitive_id as usize) {
                break 'search;
            }
        });
    }
}

/// obvhs's child hit mask (as `CwBvhNode::intersect_ray` builds it) for
/// the children whose boxes may meet `t`: the eight children's boxes are
/// decoded and tested in eight lanes.
#[inline(always)]
fn node_mask(node: &CwBvhNode, oct_inv4: u32, t: &Pyramid) -> u32 {
    let e = node.compute_extent();
    let p = Vec3A::from(node.p);
    // World bounds of the eight children, as `CwBvhNode::child_aabb`.
    let axis = |q: &[u8; 8], e: f32, p: f32| {
        f32x8::new(q.map(f32::from)) * f32x8::splat(e) + f32x8::splat(p)
    };
    let lo = [
        axis(&node.child_min_x, e.x, p.x),
        axis(&node.child_min_y, e.y, p.y),
        axis(&node.child_min_z, e.z, p.z),
    ];
    let hi = [
        axis(&node.child_max_x, e.x, p.x),
        axis(&node.child_max_y, e.y, p.y),
        axis(&node.child_max_z, e.z, p.z),
    ];
    let mut hits = t.overlaps8(&lo, &hi);
    if hits == 0 {
        return 0;
    }
    let (child_bits8, bit_index8) = node.get_child_and_index_bits(oct_inv4);
    let mut mask = 0;
    while hits != 0 {
        let child = hits.trailing_zeros() as usize;
        hits &= hits - 1;
        let bits = obvhs::cwbvh::node::extract_byte64(child_bits8, child);
        let index = obvhs::cwbvh::node::extract_byte64(bit_index8, child);
        mask |= bits << index;
    }
    mask
}

/// Triangles per candidate group.
const LANES: usize = 8;

/// Eight candidate triangles in SIMD lanes (AVX on x86-64-v3, two SSE
/// halves elsewhere): rows as `mesh::RtTri` keeps them (row r, component c
/// in `rows[r][c]`); unused lanes are all zero, which no ray hits
/// (t = 0/0).
#[derive(Clone, Copy)]
struct TriGroup {
    rows: [[f32x8; 4]; 3],
    /// Each lane's index in the mesh's own triangle list.
    prim: [u32; LANES],
    /// In camera-ray bundles: the least depth of the group along the hull's
    /// axis (object space; groups ascend in it), a lower bound of the hit
    /// distance times the ray direction's length. −∞ otherwise.
    depth: f32,
}

impl TriGroup {
    /// The lanes the ray hits within (tmin, tmax) as a bit mask, with t, u
    /// and v per lane, computed with the operations of
    /// `mesh::intersect_tri` in each lane (so the same answers).
    #[inline(always)]
    fn hits(&self, o: Vec3A, d: Vec3A, tmin: f32, tmax: f32) -> Option<(u32, f32x8, f32x8, f32x8)> {
        let [r0, r1, r2] = &self.rows;
        let s = f32x8::splat;
        let (ox, oy, oz) = (s(o.x), s(o.y), s(o.z));
        let (dx, dy, dz) = (s(d.x), s(d.y), s(d.z));
        let to = r2[0] * ox + r2[1] * oy + r2[2] * oz + r2[3];
        let td = r2[0] * dx + r2[1] * dy + r2[2] * dz;
        let t = -to / td;
        let ok = t.simd_gt(s(tmin)) & t.simd_lt(s(tmax));
        if !ok.any() {
            return None;
        }
        let (px, py, pz) = (ox + dx * t, oy + dy * t, oz + dz * t);
        let u = r0[0] * px + r0[1] * py + r0[2] * pz + r0[3];
        let v = r1[0] * px + r1[1] * py + r1[2] * pz + r1[3];
        let ok = ok & u.simd_ge(s(0.0)) & u.simd_le(s(1.0));
        let out = v.simd_lt(s(0.0)) | (u + v).simd_gt(s(1.0));
        let m = ok.to_bitmask() & !out.to_bitmask();
        (m != 0).then_some((m, t, u, v))
    }

    /// The nearest of the group's hits closer than `tmax`: (lane, t, u, v).
    #[inline(always)]
    fn closest(&self, o: Vec3A, d: Vec3A, tmin: f32, tmax: f32) -> Option<(usize, f32, f32, f32)> {
        let (mut m, t, u, v) = self.hits(o, d, tmin, tmax)?;
        let (t, u, v) = (t.to_array(), u.to_array(), v.to_array());
        let mut best = None;
        let mut bt = tmax;
        while m != 0 {
            let k = m.trailing_zeros() as usize;
            m &= m - 1;
            if t[k] < bt {
                bt = t[k];
                best = Some((k, t[k], u[k], v[k]));
            }
        }
        best
    }

    /// Whether the ray hits one of the group.
    #[inline(always)]
    fn blocks(&self, o: Vec3A, d: Vec3A, tmin: f32, tmax: f32) -> bool {
        self.hits(o, d, tmin, tmax).is_some()
    }
}

/// What the rays of one bundle still test: per mesh instance its candidate
/// triangles, and the instances they test whole.
#[derive(Default)]
pub struct RayBundle {
    /// (instance, end of its run in `groups`).
    meshes: Vec<(u32, u32)>,
    /// Candidate triangles, `LANES` per group.
    groups: Vec<TriGroup>,
    /// Scratch: one mesh's candidates (indices in its BVH order), then
    /// with their depths in the order they are packed.
    tris: Vec<u32>,
    order: Vec<(f32, u32)>,
    /// Prepared for nearest hits (camera rays), not for shadow tests.
    nearest: bool,
    /// Instances tested whole, ray by ray.
    whole: Vec<u32>,
}

impl World {
    /// Whether bundles give the answers of [`World::occluded`] and
    /// [`World::trace_at`] here: not with moving instances or ray-marched
    /// shapes, which the candidate search does not handle.
    pub fn bundles_rays(&self) -> bool {
        !self.any_marched && self.all_static
    }

    /// Prepare `b` for the shadow rays from `apex` to points of the convex
    /// polygon `base` (world space, see [`Pyramid::new`]), none of which
    /// `skip` blocks. Returns false when the
    /// hull is too flat to cull with; then test the rays with
    /// [`World::occluded`].
    pub fn bundle_begin(&self, apex: Vec3, base: &[Vec3], skip: u32, b: &mut RayBundle) -> bool {
        b.nearest = false;
        self.bundle_prepare(apex, base, skip, MAX_CANDIDATES, b)
    }

    /// [`World::bundle_begin`] with at most `limit` candidates per mesh.
    fn bundle_prepare(
        &self,
        apex: Vec3,
        base: &[Vec3],
        skip: u32,
        limit: usize,
        b: &mut RayBundle,
    ) -> bool {
        let Some(t) = Pyramid::new(apex, base) else {
            return false;
        };
        b.meshes.clear();
        b.groups.clear();
        b.whole.clear();
        b.whole
            .extend(self.unbounded.iter().copied().filter(|&i| i != skip));
        let take = |i: u32, b: &mut RayBundle| {
            if i != skip {
                self.bundle_instance(i, &t, limit, b);
            }
        };
        if let Some(tlas) = &self.tlas {
            leaves_in(tlas, &t, |slot| {
                take(self.tlas_inst[slot], b);
                true
            });
        } else {
            for (k, &i) in self.few.iter().enumerate() {
                let bx = &self.few_bounds[k];
                if t.overlaps(bx.min, bx.max) {
                    take(i, b);
                }
            }
        }
        true
    }

    /// Add instance `i`, whose bounds meet the hull, to the bundle.
    fn bundle_instance(&self, i: u32, t: &Pyramid, limit: usize, b: &mut RayBundle) {
        let inst = &self.instances[i as usize];
        let Shape::Mesh(m) = &self.shapes[inst.shape as usize] else {
            b.whole.push(i);
            return;
        };
        let local;
        let t = if inst.xform.identity {
            t
        } else {
            match t.transformed(&inst.xform.w2o) {
                Some(l) => {
                    local = l;
                    &local
                }
                None => {
                    b.whole.push(i);
                    return;
                }
            }
        };
        b.tris.clear();
        // A camera pyramid reaches past the whole scene, so nearly every
        // triangle plane crosses it: the plane filter only pays for the
        // short pyramids of shadow rays.
        if !m.candidates(t, !b.nearest, limit, &mut b.tris) {
            b.whole.push(i);
            return;
        }
        if b.tris.is_empty() {
            return;
        }
        // Camera rays want the nearest hit: order the candidates by their
        // nearest depth along the hull's axis, so a ray can stop at the
        // first group that lies wholly beyond its hit.
        b.order.clear();
        if b.nearest {
            let axis = t.direction().normalize();
            let apex = t.corners[0];
            b.order.extend(b.tris.iter().map(|&k| {
                // The nearest depth of the triangle's bounding sphere: a
                // lower bound of its vertices' depths, so still one of
                // every hit on it.
                let (c, r) = m.tri_sphere(k as usize);
                ((c - apex).dot(axis) - r, k)
            }));
            b.order.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
        } else {
            b.order
                .extend(b.tris.iter().map(|&k| (f32::NEG_INFINITY, k)));
        }
        for chunk in b.order.chunks(LANES) {
            let mut rows = [[[0.0f32; LANES]; 4]; 3];
            let mut prim = [0; LANES];
            for (lane, &(_, k)) in chunk.iter().enumerate() {
                prim[lane] = m.tri_index(k as usize);
                for (r, row) in m.tri_rows(k as usize).iter().enumerate() {
                    for c in 0..4 {
                        rows[r][c][lane] = row[c];
                    }
                }
            }
            b.groups.push(TriGroup {
                rows: rows.map(|r| r.map(f32x8::new)),
                prim,
                depth: chunk[0].0,
            });
        }
        b.meshes.push((i, b.groups.len() as u32));
    }

    /// Prepare `b` for camera rays from `apex` through the convex polygon
    /// `base`, which lies beyond every bounded instance (see
    /// [`World::bundle_trace`]). False when the hull is too flat.
    pub fn bundle_begin_primary(&self, apex: Vec3, base: &[Vec3], b: &mut RayBundle) -> bool {
        b.nearest = true;
        // Instances tested whole are tested by every ray of the bundle,
        // not only those crossing their bounds: keep that list short.
        self.bundle_prepare(apex, base, Hit::NONE_INST, MAX_PRIMARY_CANDIDATES, b)
            && b.whole.len() <= MAX_PRIMARY_WHOLE
    }

    /// World bounds of the bounded instances (`None` if there are none).
    pub fn bounds(&self) -> Option<Aabb> {
        let mut b = Aabb::empty();
        if let Some(tlas) = &self.tlas {
            b = tlas.nodes.first()?.aabb();
        } else {
            for f in &self.few_bounds {
                b = b.union(f);
            }
        }
        (b.min.cmple(b.max).all()).then_some(b)
    }

    /// [`World::trace_at`] of a ray that starts at the apex of the hull `b`
    /// was prepared for and stays inside it up to the far side of the
    /// bounded instances: the nearest of its candidate triangles and of the
    /// instances tested whole.
    pub fn bundle_trace(&self, ray: &Ray, b: &RayBundle, time: f32) -> Hit {
        let (o, d) = (
            Vec3A::from(ray.o),
            super::positive_zeros(Vec3A::from(ray.d)),
        );
        let tmin = ray.tmin;
        let mut tmax = ray.tmax;
        let mut hit = Hit::none();
        for &i in &b.whole {
            let t = self.hit_instance(i, o, d, (tmin, tmax), time, &mut hit);
            tmax = tmax.min(t);
        }
        let mut start = 0;
        for &(i, end) in &b.meshes {
            let inst = &self.instances[i as usize];
            let (lo, ld) = Self::local(inst, o, d, time);
            // A little over |ld|, so that rounding of the depths cannot
            // stop the loop before a group that still holds a closer hit.
            let scale = ld.length() * (1.0 + 1e-5);
            for g in &b.groups[start..end as usize] {
                if g.depth >= tmax * scale {
                    break;
                }
                if let Some((k, t, u, v)) = g.closest(lo, ld, tmin, tmax) {
                    tmax = t;
                    hit = Hit {
                        t,
                        inst: i,
                        prim: g.prim[k],
                        u,
                        v,
                    };
                }
            }
            start = end as usize;
        }
        self.or_infinite(ray, hit)
    }

    /// Whether anything blocks `ray`, one of the rays `b` was prepared for.
    pub fn bundle_occluded(&self, ray: &Ray, b: &RayBundle, time: f32) -> bool {
        let (o, d) = (
            Vec3A::from(ray.o),
            super::positive_zeros(Vec3A::from(ray.d)),
        );
        let (tmin, tmax) = (ray.tmin, ray.tmax);
        let mut start = 0;
        for &(i, end) in &b.meshes {
            let inst = &self.instances[i as usize];
            let (lo, ld) = Self::local(inst, o, d, time);
            if b.groups[start..end as usize]
                .iter()
                .any(|g| g.blocks(lo, ld, tmin, tmax))
            {
                return true;
            }
            start = end as usize;
        }
        b.whole
            .iter()
            .any(|&i| self.blocks(i, o, d, tmin, tmax, time))
    }
}

impl super::mesh::Mesh {
    /// Append to `out` the triangles (BVH order) that may meet `t` (with
    /// `planes`, only those whose plane crosses it), unless there are more
    /// than `limit`: then return false.
    pub(super) fn candidates(
        &self,
        t: &Pyramid,
        planes: bool,
        limit: usize,
        out: &mut Vec<u32>,
    ) -> bool {
        let start = out.len();
        let keep = |k: usize, out: &mut Vec<u32>| {
            let [_, _, r2] = &self.tri_rows(k);
            if !planes || t.crosses_plane(Vec3A::new(r2[0], r2[1], r2[2]), r2[3]) {
                out.push(k as u32);
            }
            out.len() - start <= limit
        };
        match self.cwbvh() {
            Some(bvh) => {
                let mut complete = true;
                leaves_in(bvh, t, |k| {
                    complete = keep(k, out);
                    complete
                });
                complete
            }
            // Small meshes (no BVH use) and BVH2 builds: every triangle.
            None => {
                let b = Aabb::new(self.bounds.0.into(), self.bounds.1.into());
                !t.overlaps(b.min, b.max) || (0..self.tri_len()).all(|k| keep(k, out))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::geometry::{mesh::Mesh, Hit, Instance};
    use crate::render::math::Xform;
    use crate::scene::{MeshAttr, TriangleMesh};

    /// A bumpy grid of `n × n` quads over [0,1]² at height z.
    fn grid(n: u32, z: f32) -> TriangleMesh {
        let mut points = Vec::new();
        for j in 0..=n {
            for i in 0..=n {
                let (u, v) = (i as f32 / n as f32, j as f32 / n as f32);
                points.push(Vec3::new(
                    u,
                    v,
                    z + 0.05 * (9.0 * u).sin() * (7.0 * v).cos(),
                ));
            }
        }
        let mut triangles = Vec::new();
        for j in 0..n {
            for i in 0..n {
                let a = j * (n + 1) + i;
                triangles.push([a, a + 1, a + n + 2]);
                triangles.push([a, a + n + 2, a + n + 1]);
            }
        }
        TriangleMesh {
            points,
            triangles,
            normals: MeshAttr::None,
            uvs: MeshAttr::None,
            face_shaders: None,
        }
    }

    fn world(instances: usize) -> World {
        let mut shapes = vec![Shape::Mesh(Mesh::new(&grid(12, 0.0))), Shape::Sphere];
        shapes.push(Shape::Mesh(Mesh::new(&grid(2, 0.0))));
        let mut insts = Vec::new();
        for k in 0..instances {
            let f = k as f32;
            let m = Mat4::from_translation(Vec3::new(
                0.3 * (f * 1.7).sin(),
                0.3 * (f * 2.3).cos(),
                0.4 + 0.15 * f,
            )) * Mat4::from_rotation_z(0.4 * f)
                * Mat4::from_scale(Vec3::splat(0.3 + 0.05 * (k % 3) as f32));
            insts.push(Instance::test_instance((k % 3) as u32, Xform::new(m)));
        }
        World::new(shapes, insts)
    }

    /// Every ray from points below the stack to a light polygon above it
    /// (a triangle, and a quad as a planar light's outline) gets the answer
    /// of `occluded`, with few instances (box scan) and many (top-level
    /// BVH), and many rays are blocked and many are not.
    #[test]
    fn bundle_answers_equal_occluded() {
        let tri = vec![
            Vec3::new(-0.4, -0.3, 3.0),
            Vec3::new(0.9, -0.2, 3.2),
            Vec3::new(0.2, 1.0, 3.1),
        ];
        let quad = vec![
            Vec3::new(-0.5, -0.4, 3.0),
            Vec3::new(0.8, -0.5, 3.0),
            Vec3::new(1.0, 0.9, 3.0),
            Vec3::new(-0.3, 1.1, 3.0),
        ];
        for base in [tri, quad] {
            for n in [5, 40] {
                check_bundles(&world(n), &base, n);
            }
        }
    }

    fn check_bundles(w: &World, base: &[Vec3], n: usize) {
        let mut b = RayBundle::default();
        let (mut blocked, mut total) = (0, 0);
        let nb = base.len();
        for a in 0..60 {
            let apex = Vec3::new(-0.6 + 0.03 * a as f32, 0.4 - 0.017 * a as f32, 0.1);
            assert!(w.bundle_begin(apex, base, Hit::NONE_INST, &mut b));
            for s in 0..80 {
                // Inside the polygon (a fan triangle of it), then on its
                // edges (the rays along the hull's faces, where culling
                // errors would show).
                let q = if s < 40 {
                    let (u, v) = ((s as f32 * 0.618).fract(), (s as f32 * 0.382 + 0.1).fract());
                    let (u, v) = if u + v > 1.0 {
                        (1.0 - u, 1.0 - v)
                    } else {
                        (u, v)
                    };
                    let k = 1 + s % (nb - 2);
                    base[0] + (base[k] - base[0]) * u + (base[k + 1] - base[0]) * v
                } else {
                    let (e, f) = (s % nb, (s as f32 * 0.618).fract());
                    base[e].lerp(base[(e + 1) % nb], f)
                };
                let mut ray = Ray::between(apex, q);
                ray.tmax *= 1.0 - 1e-4;
                let expect = w.occluded(&ray, &mut Hit::NONE_INST.clone(), Hit::NONE_INST, 0.0);
                assert_eq!(
                    w.bundle_occluded(&ray, &b, 0.0),
                    expect,
                    "{n} instances, {nb}-gon, apex {a}, sample {s}"
                );
                blocked += expect as u32;
                total += 1;
            }
        }
        assert!(
            blocked > total / 10 && blocked < total * 9 / 10,
            "{blocked} of {total} blocked"
        );
    }

    /// Camera-ray bundles give `trace_at`'s hits: the same distance and
    /// instance for every ray (and triangle, but at a shared edge either
    /// neighbour may be reported), few and many instances.
    #[test]
    fn primary_bundle_hits_equal_trace() {
        for n in [5, 40] {
            let w = world(n);
            let bounds = w.bounds().unwrap();
            assert!(bounds.max.z > 0.4 && bounds.min.z < 0.5);
            let mut b = RayBundle::default();
            let (mut hits, mut other_prim, mut total) = (0, 0, 0);
            for tile in 0..16 {
                let apex = Vec3::new(0.2, 0.1, 9.0);
                // A 4×4 grid of tiles of an 8×8 square 29 below the apex.
                let (cx, cy) = ((tile % 4) as f32 * 2.0 - 4.0, (tile / 4) as f32 * 2.0 - 4.0);
                let base = [(0.0, 0.0), (2.0, 0.0), (2.0, 2.0), (0.0, 2.0)]
                    .map(|(x, y)| Vec3::new(apex.x + cx + x, apex.y + cy + y, -20.0));
                // As `bundle_begin_primary`, without its limit on instances
                // tested whole (spheres here), so those are covered too.
                b.nearest = true;
                assert!(w.bundle_prepare(
                    apex,
                    &base,
                    Hit::NONE_INST,
                    MAX_PRIMARY_CANDIDATES,
                    &mut b
                ));
                for s in 0..400 {
                    let (u, v) = (
                        (s as f32 * 0.618_034).fract(),
                        (s as f32 * 0.754_878 + 0.3).fract(),
                    );
                    let q = base[0] + (base[1] - base[0]) * u + (base[3] - base[0]) * v;
                    let ray = Ray::new(apex, (q - apex).normalize());
                    let (got, want) = (w.bundle_trace(&ray, &b, 0.0), w.trace_at(&ray, 0.0));
                    assert_eq!(
                        (got.t, got.inst),
                        (want.t, want.inst),
                        "{n} instances, tile {tile}, ray {s}"
                    );
                    hits += want.is_hit() as u32;
                    other_prim += (got.prim != want.prim) as u32;
                    total += 1;
                }
            }
            assert!(
                hits > total / 10 && hits < total * 9 / 10,
                "{hits} of {total} hit"
            );
            assert!(other_prim * 100 <= total, "{other_prim} other triangles");
        }
    }

    #[test]
    fn flat_hull_is_refused_and_boxes_outside_are_culled() {
        let tri = [Vec3::ZERO, Vec3::X, Vec3::Y];
        assert!(Pyramid::new(Vec3::new(0.2, 0.2, 0.0), &tri).is_none());
        let t = Pyramid::new(Vec3::new(0.2, 0.2, 1.0), &tri).unwrap();
        assert!(t.overlaps(Vec3A::splat(0.1), Vec3A::splat(0.3)));
        // Inside the bounding box of the hull but beyond its slanted face.
        assert!(!t.overlaps(Vec3A::new(0.8, 0.8, 0.8), Vec3A::new(0.95, 0.95, 0.95)));
        assert!(!t.overlaps(Vec3A::new(2.0, 0.0, 0.0), Vec3A::new(3.0, 1.0, 1.0)));
    }
}
