//! Triangle meshes: vertex data for shading plus an obvhs BVH over the
//! triangles for intersection (object space; instances transform the ray).
use super::bvh_build;
use super::Hit;
use crate::render::math::{Onb, Xform};
use crate::scene::{MeshAttr, TriangleMesh};
use glam::{Vec2, Vec3, Vec3A};
use obvhs::{aabb::Aabb, triangle::Triangle, BvhBuildParams};
use std::collections::HashSet;
use std::hash::BuildHasherDefault;

/// The per-mesh BVH. CWBVH (8-wide, SIMD node tests) is the default: on the
/// bench's 1M-triangle field (`SKIP_SUNFLOW=1 SCENES= THREADS=1 cargo bench
/// --bench render_vs_sunflow`, 2-core VM under load) it traced 1.69–1.76
/// Mrays per CPU-second against 1.37–1.48 for BVH2, and callgrind counts
/// ~4,500 instructions per primary ray, ~80% of them in obvhs's node tests
/// (triangle tests ~5%). Setting `SUNFARM_BLAS=bvh2` when building selects
/// BVH2 for such comparisons.
pub enum Blas {
    Cw(obvhs::cwbvh::CwBvh),
    Two(obvhs::bvh2::Bvh2),
}

impl Blas {
    fn build(tris: &[Triangle]) -> Blas {
        // medium_build: on a 1M-triangle field it builds as fast as
        // fast_build here and traces ~12% faster. slow_build (spatial
        // pre-splits, wider PLOC search) executes 6% fewer instructions per
        // primary ray (callgrind) but takes 2.5x as long to build (3.3 s vs
        // 1.3 s), which costs more than it saves at typical sample counts.
        let params = BvhBuildParams::medium_build();
        let mut boxes: Vec<Aabb> = tris.iter().map(Triangle::aabb).collect();
        if boxes.is_empty() {
            // Nothing can be hit (every face was left out): a placeholder
            // that is never traversed (meshes this small are tested
            // directly) and maps to no triangle.
            boxes.push(Aabb::new(Vec3A::ZERO, Vec3A::ZERO));
        }
        if std::env::var("SUNFARM_BLAS").is_ok_and(|v| v == "bvh2") {
            Blas::Two(bvh_build::bvh2(&boxes, params))
        } else {
            Blas::Cw(bvh_build::cwbvh(&boxes, params))
        }
    }

    fn primitive_indices(&self) -> &[u32] {
        match self {
            Blas::Cw(b) => &b.primitive_indices,
            Blas::Two(b) => &b.primitive_indices,
        }
    }

    #[inline(always)]
    fn closest<F: FnMut(&obvhs::ray::Ray, usize) -> f32>(&self, ray: obvhs::ray::Ray, f: F) {
        let mut h = obvhs::ray::RayHit::none();
        match self {
            Blas::Cw(b) => b.ray_traverse(ray, &mut h, f),
            Blas::Two(b) => b.ray_traverse(ray, &mut h, f),
        };
    }

    #[inline(always)]
    fn misses<F: FnMut(&obvhs::ray::Ray, usize) -> f32>(&self, ray: obvhs::ray::Ray, f: F) -> bool {
        match self {
            Blas::Cw(b) => b.ray_traverse_miss(ray, f),
            Blas::Two(b) => b.ray_traverse_miss(ray, f),
        }
    }
}

/// Meshes this small are tested triangle by triangle (cheaper than a traversal).
const SMALL_MESH: usize = 4;

/// One triangle in BVH order as the rows of the affine map that takes it to
/// the unit triangle (Baldwin–Weber): row 2 gives the plane distance so a
/// ray is rejected with one dot product and one division before any
/// barycentric work; rows 0 and 1 give the barycentrics of vertices 1 and 2.
#[derive(Clone, Copy, Debug)]
struct RtTri {
    rows: [[f32; 4]; 3],
    /// Index in the mesh's own triangle list.
    index: u32,
    /// A bounding sphere (centroid, radius): camera-ray bundles order
    /// candidates by its nearest depth without reading the vertices.
    sphere: [f32; 4],
}

impl RtTri {
    fn new(v0: Vec3, v1: Vec3, v2: Vec3, index: u32) -> RtTri {
        let (e1, e2) = (v1 - v0, v2 - v0);
        let n = e1.cross(e2);
        let a = n.abs();
        // Complete (e1, e2) with the unit axis of the largest normal
        // component; that 3x3 matrix has determinant n[k].
        let k = if a.x >= a.y && a.x >= a.z {
            0
        } else if a.y >= a.z {
            1
        } else {
            2
        };
        let mut ek = Vec3::ZERO;
        ek[k] = 1.0;
        let nk = n[k];
        let (r0, r1, r2) = if nk != 0.0 {
            (e2.cross(ek) / nk, ek.cross(e1) / nk, n / nk)
        } else {
            // Degenerate (zero-area) triangle: never hit.
            (Vec3::ZERO, Vec3::ZERO, Vec3::ZERO)
        };
        let row = |r: Vec3| [r.x, r.y, r.z, -r.dot(v0)];
        let c = (v0 + v1 + v2) / 3.0;
        let r = c.distance(v0).max(c.distance(v1)).max(c.distance(v2));
        RtTri {
            rows: [row(r0), row(r1), row(r2)],
            index,
            sphere: [c.x, c.y, c.z, r],
        }
    }
}

/// The triangles that can be hit, for the BVH, with each one's index in
/// the mesh. Left out: faces with a non-finite vertex, faces with a zero
/// (or overflowing) normal, which [`RtTri`] never hits, and every exact
/// copy of a face after its first (the same three points in the same
/// winding from any starting vertex), which could only tie with it. Such
/// faces cost nothing to render but can make the build slow (see
/// `bvh_build`) and, copied many times, every ray through them.
fn hittable_triangles(points: &[Vec3], triangles: &[[u32; 3]]) -> (Vec<Triangle>, Vec<u32>) {
    let mut seen: HashSet<[u32; 9], BuildHasherDefault<bvh_build::BoxHasher>> =
        HashSet::with_capacity_and_hasher(triangles.len(), Default::default());
    let mut list = Vec::with_capacity(triangles.len());
    let mut index = Vec::with_capacity(triangles.len());
    for (i, t) in triangles.iter().enumerate() {
        let v = t.map(|k| points[k as usize]);
        if !v.iter().all(|p| p.is_finite()) {
            continue;
        }
        let n = (v[1] - v[0]).cross(v[2] - v[0]);
        if n == Vec3::ZERO || !n.is_finite() {
            continue;
        }
        let bits = v.map(|p| (p + Vec3::ZERO).to_array().map(f32::to_bits));
        let first = (0..3).min_by_key(|&k| bits[k]).unwrap_or(0);
        let mut key = [0u32; 9];
        for j in 0..3 {
            key[3 * j..3 * j + 3].copy_from_slice(&bits[(first + j) % 3]);
        }
        if !seen.insert(key) {
            continue;
        }
        list.push(Triangle {
            v0: v[0].into(),
            v1: v[1].into(),
            v2: v[2].into(),
        });
        index.push(i as u32);
    }
    (list, index)
}

/// Ray/triangle test returning (t, u, v), u weighting vertex 1 and v vertex 2.
#[inline(always)]
fn intersect_tri(tri: &RtTri, o: Vec3A, d: Vec3A, tmin: f32, tmax: f32) -> Option<(f32, f32, f32)> {
    let [r0, r1, r2] = &tri.rows;
    let to = r2[0] * o.x + r2[1] * o.y + r2[2] * o.z + r2[3];
    let td = r2[0] * d.x + r2[1] * d.y + r2[2] * d.z;
    let t = -to / td;
    if !(t > tmin && t < tmax) {
        return None;
    }
    let p = o + d * t;
    let u = r0[0] * p.x + r0[1] * p.y + r0[2] * p.z + r0[3];
    if !(0.0..=1.0).contains(&u) {
        return None;
    }
    let v = r1[0] * p.x + r1[1] * p.y + r1[2] * p.z + r1[3];
    if v < 0.0 || u + v > 1.0 {
        return None;
    }
    Some((t, u, v))
}

pub struct Mesh {
    pub points: Vec<Vec3>,
    pub triangles: Vec<[u32; 3]>,
    pub normals: MeshAttr<Vec3>,
    pub uvs: MeshAttr<Vec2>,
    pub face_shaders: Option<Vec<u8>>,
    bvh: Blas,
    tris: Vec<RtTri>,
    pub bounds: (Vec3, Vec3),
}

impl Mesh {
    pub fn new(m: &TriangleMesh) -> Mesh {
        Mesh::from_parts(
            m.points.clone(),
            m.triangles.clone(),
            m.normals.clone(),
            m.uvs.clone(),
            m.face_shaders.clone(),
        )
    }

    pub fn from_parts(
        points: Vec<Vec3>,
        triangles: Vec<[u32; 3]>,
        normals: MeshAttr<Vec3>,
        uvs: MeshAttr<Vec2>,
        face_shaders: Option<Vec<u8>>,
    ) -> Mesh {
        let (tri_list, index) = hittable_triangles(&points, &triangles);
        let mut lo = Vec3::splat(f32::INFINITY);
        let mut hi = Vec3::splat(f32::NEG_INFINITY);
        for p in points.iter().filter(|p| p.is_finite()) {
            lo = lo.min(*p);
            hi = hi.max(*p);
        }
        let bvh = Blas::build(&tri_list);
        let tris = bvh
            .primitive_indices()
            .iter()
            .filter(|&&i| (i as usize) < tri_list.len())
            .map(|&i| {
                let t = &tri_list[i as usize];
                RtTri::new(t.v0.into(), t.v1.into(), t.v2.into(), index[i as usize])
            })
            .collect();
        drop(tri_list);
        Mesh {
            points,
            triangles,
            normals,
            uvs,
            face_shaders,
            bvh,
            tris,
            bounds: (lo, hi),
        }
    }

    pub fn triangle_count(&self) -> usize {
        self.triangles.len()
    }

    /// Closest hit in object space; updates `hit` and returns the new t.
    #[inline]
    pub fn intersect(&self, o: Vec3A, d: Vec3A, tmin: f32, tmax: f32, hit: &mut Hit) -> f32 {
        let mut best = f32::INFINITY;
        let mut rec = (0u32, 0f32, 0f32);
        let tris = &self.tris;
        if tris.len() <= SMALL_MESH {
            let mut tmax = tmax;
            for tri in tris {
                if let Some((t, u, v)) = intersect_tri(tri, o, d, tmin, tmax) {
                    tmax = t;
                    best = t;
                    rec = (tri.index, u, v);
                }
            }
        } else {
            let ray = obvhs::ray::Ray::new(o, d, tmin, tmax);
            self.bvh.closest(ray, |r, id| {
                let tri = &tris[id];
                match intersect_tri(tri, o, d, tmin, r.tmax) {
                    Some((t, u, v)) => {
                        best = t;
                        rec = (tri.index, u, v);
                        t
                    }
                    None => f32::INFINITY,
                }
            });
        }
        if best < f32::INFINITY {
            hit.prim = rec.0;
            hit.u = rec.1;
            hit.v = rec.2;
        }
        best
    }

    /// Any hit in object space.
    #[inline]
    pub fn occluded(&self, o: Vec3A, d: Vec3A, tmin: f32, tmax: f32) -> bool {
        let tris = &self.tris;
        if tris.len() <= SMALL_MESH {
            return tris
                .iter()
                .any(|t| intersect_tri(t, o, d, tmin, tmax).is_some());
        }
        let ray = obvhs::ray::Ray::new(o, d, tmin, tmax);
        !self.bvh.misses(ray, |_, id| {
            match intersect_tri(&tris[id], o, d, tmin, tmax) {
                Some((t, _, _)) => t,
                None => f32::INFINITY,
            }
        })
    }

    /// The CWBVH when rays traverse one (not for tiny meshes or BVH2 builds).
    pub(super) fn cwbvh(&self) -> Option<&obvhs::cwbvh::CwBvh> {
        match &self.bvh {
            Blas::Cw(b) if self.tris.len() > SMALL_MESH => Some(b),
            _ => None,
        }
    }

    /// Number of triangles in BVH order (those that can be hit).
    pub(super) fn tri_len(&self) -> usize {
        self.tris.len()
    }

    /// The mesh's own index of triangle `k` (BVH order).
    pub(super) fn tri_index(&self, k: usize) -> u32 {
        self.tris[k].index
    }

    /// Bounding sphere of triangle `k` (BVH order): centre and radius.
    pub(super) fn tri_sphere(&self, k: usize) -> (Vec3A, f32) {
        let [x, y, z, r] = self.tris[k].sphere;
        (Vec3A::new(x, y, z), r)
    }

    /// Rows of triangle `k` (BVH order); row 2 is its plane.
    pub(super) fn tri_rows(&self, k: usize) -> [[f32; 4]; 3] {
        self.tris[k].rows
    }

    /// The face's index into the instance's shader and modifier lists.
    pub fn face_slot(&self, prim: u32) -> usize {
        self.face_shaders
            .as_ref()
            .map_or(0, |fs| fs[prim as usize] as usize)
    }

    pub fn triangle_points(&self, prim: u32) -> [Vec3; 3] {
        let t = self.triangles[prim as usize];
        [
            self.points[t[0] as usize],
            self.points[t[1] as usize],
            self.points[t[2] as usize],
        ]
    }

    /// Sunflow's `TriangleMesh.prepareShadingState`: world-space geometric
    /// and shading normals, uv, tangent basis and the face's shader slot.
    pub fn surface(&self, xf: &Xform, hit: &Hit) -> super::Surface {
        let prim = hit.prim as usize;
        let (u, v) = (hit.u, hit.v);
        let w = 1.0 - u - v;
        let [i0, i1, i2] = self.triangles[prim];
        let (p0, p1, p2) = (
            self.points[i0 as usize],
            self.points[i1 as usize],
            self.points[i2 as usize],
        );
        let ng = xf.normal_to_world((p1 - p0).cross(p2 - p0)).normalize();
        let n = match &self.normals {
            MeshAttr::None => ng,
            MeshAttr::Vertex(ns) => {
                let nn = ns[i0 as usize] * w + ns[i1 as usize] * u + ns[i2 as usize] * v;
                xf.normal_to_world(nn).normalize()
            }
            MeshAttr::FaceVarying(ns) => {
                let nn = ns[3 * prim] * w + ns[3 * prim + 1] * u + ns[3 * prim + 2] * v;
                xf.normal_to_world(nn).normalize()
            }
        };
        let corner_uvs = match &self.uvs {
            MeshAttr::None => None,
            MeshAttr::Vertex(t) => Some([t[i0 as usize], t[i1 as usize], t[i2 as usize]]),
            MeshAttr::FaceVarying(t) => Some([t[3 * prim], t[3 * prim + 1], t[3 * prim + 2]]),
        };
        let (uv, basis) = match corner_uvs {
            None => (Vec2::ZERO, Onb::from_w(n)),
            Some([t0, t1, t2]) => {
                let uv = t0 * w + t1 * u + t2 * v;
                let du1 = t0.x - t2.x;
                let du2 = t1.x - t2.x;
                let dv1 = t0.y - t2.y;
                let dv2 = t1.y - t2.y;
                let det = du1 * dv2 - dv1 * du2;
                if det == 0.0 {
                    (uv, Onb::from_w(n))
                } else {
                    let (dp1, dp2) = (p0 - p2, p1 - p2);
                    let dpdv = (dp1 * -du2 + dp2 * du1) / det;
                    let dpdv = xf.vector_to_world(dpdv).normalize();
                    (uv, Onb::from_wv(n, dpdv))
                }
            }
        };
        let slot = match &self.face_shaders {
            Some(fs) => fs[prim] as usize,
            None => 0,
        };
        super::Surface {
            n,
            ng,
            uv,
            basis,
            slot,
        }
    }
}
