//! obvhs BVH builds (PLOC, reinsertion, CWBVH conversion, as obvhs's own
//! helpers chain them) that stay near n log n on any input.
//!
//! Why the helpers alone do not: PLOC pairs every node with the neighbour,
//! within a window in Morton order, whose union has the smallest area, and
//! merges two nodes only when each picked the other. Among equal costs
//! obvhs keeps the last candidate, so in a run of k identical boxes every
//! node picks one further on and only the pair at the end of the run
//! agrees: one merge per pass, k passes over all nodes. 120,000 copies of
//! one triangle took more than ten minutes. Non-finite boxes are worse:
//! their NaN costs can pair a node with itself.
//!
//! The fix keeps obvhs's builder and changes only what PLOC sees: every box
//! that occurs [`TIE_GROUP`] times or more, and every non-finite one, gets
//! a distinct stand-in (a point spread over the shared box by a Halton
//! sequence, so neighbours differ and pairs agree as for scattered input).
//! The tree is then refit to the real boxes before reinsertion and
//! conversion; a non-finite box keeps its finite stand-in, which its
//! primitive's own test (NaN) never hits. Inputs without such boxes get
//! exactly the tree obvhs's helpers build.
use obvhs::aabb::Aabb;
use obvhs::bvh2::{leaf_collapser::collapse, reinsertion::ReinsertionOptimizer, Bvh2};
use obvhs::cwbvh::{bvh2_to_cwbvh::bvh2_to_cwbvh, CwBvh};
use obvhs::ploc::PlocBuilder;
use obvhs::BvhBuildParams;
use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

/// Copies of one box from which stand-ins are used. Smaller runs cost a
/// few extra passes at most, and leaving them alone keeps common inputs
/// (the two triangles of an axis-aligned quad share a box) on obvhs's tree.
pub const TIE_GROUP: u32 = 8;

/// CWBVH over `boxes` (primitive `k` has `boxes[k]`), as
/// `obvhs::cwbvh::builder::build_cwbvh` builds it.
pub fn cwbvh(boxes: &[Aabb], params: BvhBuildParams) -> CwBvh {
    let mut bvh2 = ploc(boxes, &params);
    ReinsertionOptimizer::default().run(&mut bvh2, params.reinsertion_batch_ratio, None);
    bvh2_to_cwbvh(&bvh2, params.max_prims_per_leaf.clamp(1, 3), true, false)
}

/// BVH2 over `boxes`, as `obvhs::bvh2::builder::build_bvh2_from_tris`
/// builds it without pre-splits.
pub fn bvh2(boxes: &[Aabb], params: BvhBuildParams) -> Bvh2 {
    let mut bvh2 = ploc(boxes, &params);
    let mut opt = ReinsertionOptimizer::default();
    opt.run(&mut bvh2, params.reinsertion_batch_ratio, None);
    collapse(
        &mut bvh2,
        params.max_prims_per_leaf.clamp(1, 255),
        params.collapse_traversal_cost,
    );
    let ratio =
        params.reinsertion_batch_ratio * params.post_collapse_reinsertion_batch_ratio_multiplier;
    opt.run(&mut bvh2, ratio, None);
    bvh2
}

fn ploc(boxes: &[Aabb], params: &BvhBuildParams) -> Bvh2 {
    let stand_ins = stand_ins(boxes);
    let seen = stand_ins.as_deref().unwrap_or(boxes);
    let mut bvh = PlocBuilder::with_capacity(seen.len()).build(
        params.ploc_search_distance,
        seen,
        (0..seen.len() as u32).collect(),
        params.sort_precision,
        params.search_depth_threshold,
    );
    if stand_ins.is_some() {
        for i in 0..bvh.nodes.len() {
            let node = &bvh.nodes[i];
            if !node.is_leaf() {
                continue;
            }
            let (first, count) = (node.first_index as usize, node.prim_count as usize);
            let mut b = Aabb::empty();
            for &p in &bvh.primitive_indices[first..first + count] {
                let real = &boxes[p as usize];
                b = b.union(if finite(real) {
                    real
                } else {
                    &seen[p as usize]
                });
            }
            bvh.nodes[i].set_aabb(b);
        }
        bvh.refit_all();
    }
    bvh
}

fn finite(b: &Aabb) -> bool {
    b.min.is_finite() && b.max.is_finite()
}

/// The boxes PLOC should see, or `None` when they are the real ones.
fn stand_ins(boxes: &[Aabb]) -> Option<Vec<Aabb>> {
    let mut counts: HashMap<[u32; 6], u32, BuildHasherDefault<BoxHasher>> =
        HashMap::with_capacity_and_hasher(boxes.len(), Default::default());
    let mut any_odd = false;
    for b in boxes {
        if !finite(b) {
            any_odd = true;
            continue;
        }
        let c = counts.entry(key(b)).or_insert(0);
        *c += 1;
        any_odd |= *c == TIE_GROUP;
    }
    if !any_odd {
        return None;
    }
    // Non-finite boxes gather at the centre of the finite ones.
    let mut all = Aabb::empty();
    for b in boxes.iter().filter(|b| finite(b)) {
        all = all.union(b);
    }
    let home = if all.valid() {
        Aabb::new(all.center(), all.center())
    } else {
        Aabb::new(glam::Vec3A::ZERO, glam::Vec3A::ONE)
    };
    let mut next: HashMap<[u32; 6], u32, BuildHasherDefault<BoxHasher>> = Default::default();
    let mut odd = 0u32;
    Some(
        boxes
            .iter()
            .map(|b| {
                let (shared, m) = if !finite(b) {
                    odd += 1;
                    (&home, odd - 1)
                } else {
                    let k = key(b);
                    if counts[&k] < TIE_GROUP {
                        return *b;
                    }
                    let m = next.entry(k).or_insert(0);
                    *m += 1;
                    (b, *m - 1)
                };
                spread(shared, m)
            })
            .collect(),
    )
}

/// Point `m` of a Halton sequence over `b` (over a unit cube around it
/// where `b` is flat or a point, so stand-ins always differ).
fn spread(b: &Aabb, m: u32) -> Aabb {
    let size = b.diagonal().max_element();
    let ext = b
        .diagonal()
        .max(glam::Vec3A::splat(if size > 0.0 { size } else { 1.0 }));
    let lo = b.center() - ext * 0.5;
    let u = glam::Vec3A::new(radical(m, 2), radical(m, 3), radical(m, 5));
    let p = lo + ext * u;
    Aabb::new(p, p)
}

/// Radical inverse of `i + 1` in `base` (in (0, 1)).
fn radical(i: u32, base: u32) -> f32 {
    let (mut n, mut f, mut r) = (i as u64 + 1, 1.0f64, 0.0f64);
    while n > 0 {
        f /= base as f64;
        r += f * (n % base as u64) as f64;
        n /= base as u64;
    }
    r as f32
}

/// Bit patterns of a box, with −0 read as +0 (the same box either way).
fn key(b: &Aabb) -> [u32; 6] {
    let c = |x: f32| (x + 0.0).to_bits();
    [
        c(b.min.x),
        c(b.min.y),
        c(b.min.z),
        c(b.max.x),
        c(b.max.y),
        c(b.max.z),
    ]
}

/// A multiply-rotate hash for box keys: the default SipHash would cost a
/// noticeable share of a large mesh's build, and these keys need no
/// protection against chosen collisions beyond what a strong mix gives
/// (a collision only makes one bucket longer).
#[derive(Default)]
pub(super) struct BoxHasher(u64);

impl Hasher for BoxHasher {
    fn finish(&self) -> u64 {
        let mut h = self.0;
        h ^= h >> 33;
        h = h.wrapping_mul(0xff51_afd7_ed55_8ccd);
        h ^= h >> 33;
        h
    }
    fn write(&mut self, bytes: &[u8]) {
        for c in bytes.chunks(4) {
            let mut w = [0u8; 4];
            w[..c.len()].copy_from_slice(c);
            self.write_u32(u32::from_le_bytes(w));
        }
    }
    fn write_u32(&mut self, x: u32) {
        self.0 = (self.0.rotate_left(26) ^ x as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3A;
    use obvhs::ray::{Ray, RayHit};
    use obvhs::triangle::Triangle;

    fn rng(state: &mut u64) -> f32 {
        *state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (*state >> 40) as f32 / (1u64 << 24) as f32
    }

    /// Faces sharing one box (distinct and copied), scattered faces and
    /// NaN faces: the stand-in build finds every nearest hit brute force does.
    #[test]
    fn stand_in_builds_find_the_hits_brute_force_finds() {
        let mut s = 7u64;
        let mut tris = Vec::new();
        for i in 0..3000 {
            let t = i as f32 / 3000.0;
            let third = if i % 3 == 0 {
                Vec3A::new(0.5, 0.5, 0.5)
            } else {
                Vec3A::new(t, 1.0 - t, 0.25 + 0.5 * t)
            };
            tris.push(Triangle {
                v0: Vec3A::ZERO,
                v1: Vec3A::ONE,
                v2: third,
            });
        }
        for _ in 0..2000 {
            let p = Vec3A::new(rng(&mut s), rng(&mut s), rng(&mut s)) * 4.0 - 1.5;
            let e = |s: &mut u64| Vec3A::new(rng(s), rng(s), rng(s)) * 0.3;
            tris.push(Triangle {
                v0: p,
                v1: p + e(&mut s),
                v2: p + e(&mut s),
            });
        }
        for _ in 0..50 {
            tris.push(Triangle {
                v0: Vec3A::splat(f32::NAN),
                v1: Vec3A::ONE,
                v2: Vec3A::ZERO,
            });
        }
        let boxes: Vec<Aabb> = tris.iter().map(Triangle::aabb).collect();
        assert!(stand_ins(&boxes).is_some());
        let bvh = cwbvh(&boxes, BvhBuildParams::medium_build());
        let mut hits = 0;
        for _ in 0..3000 {
            let o = Vec3A::new(rng(&mut s), rng(&mut s), rng(&mut s)) * 6.0 - 2.5;
            let target = Vec3A::new(rng(&mut s), rng(&mut s), rng(&mut s)) * 2.0 - 0.5;
            let ray = Ray::new(o, (target - o).normalize(), 0.0, f32::INFINITY);
            let brute = tris
                .iter()
                .map(|t| t.intersect(&ray))
                .fold(f32::INFINITY, f32::min);
            let mut hit = RayHit::none();
            bvh.ray_traverse(ray, &mut hit, |r, id| {
                tris[bvh.primitive_indices[id] as usize].intersect(r)
            });
            assert_eq!(hit.t.min(f32::INFINITY), brute);
            hits += brute.is_finite() as u32;
        }
        assert!(hits > 500, "{hits}");
    }

    #[test]
    fn ordinary_boxes_are_built_as_obvhs_builds_them() {
        let mut s = 3u64;
        let boxes: Vec<Aabb> = (0..5000)
            .map(|_| {
                let p = Vec3A::new(rng(&mut s), rng(&mut s), rng(&mut s));
                Aabb::new(p, p + 0.01)
            })
            .collect();
        assert!(stand_ins(&boxes).is_none());
        let ours = cwbvh(&boxes, BvhBuildParams::medium_build());
        let theirs = obvhs::cwbvh::builder::build_cwbvh(
            &boxes,
            BvhBuildParams::medium_build(),
            &mut std::time::Duration::default(),
        );
        assert_eq!(ours.primitive_indices, theirs.primitive_indices);
        assert_eq!(ours.nodes.len(), theirs.nodes.len());
    }
}
