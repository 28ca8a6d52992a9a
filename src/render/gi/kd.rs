//! A left-balanced kd-tree stored in heap order (node h has children 2h and
//! 2h+1), the layout Jensen describes and Sunflow's photon maps use: the
//! split axis is the longest side of the node's cell and the split photon is
//! chosen so the left subtree is complete. Keeping that layout matters beyond
//! speed: the global kd map keeps only the first quarter of the heap (the
//! upper levels, a spatially even subset) for its radiance lookups.
use crate::render::{Interrupted, RenderControl};
use glam::Vec3;

pub trait Located {
    fn pos(&self) -> Vec3;
}

pub struct KdTree<T> {
    /// Heap node h (1-based) is `nodes[h - 1]`.
    nodes: Vec<T>,
    axes: Vec<u8>,
}

/// Scratch for a k-nearest query: `(distance², node)` pairs, a max-heap once
/// `max` are found. Reused across queries so lookups do not allocate.
///
/// Like Sunflow's `NearestPhotons`, the radius stays the initial one until
/// the first photon arrives after the list is full, and that photon always
/// replaces the farthest one, even when it is farther itself (Jensen's
/// original shrinks the radius when the heap is built). Kept so photon
/// estimates match the reference; it moves at most one photon.
#[derive(Default)]
pub struct Nearest {
    pub found: Vec<(f32, u32)>,
    max: usize,
    heap: bool,
    /// Current search radius²: the initial radius until `max` photons are
    /// found, then the farthest of them (Sunflow's `dist2[0]`).
    pub d2max: f32,
    p: Vec3,
}

impl Nearest {
    fn reset(&mut self, p: Vec3, max: usize, r2: f32) {
        self.found.clear();
        self.max = max;
        self.heap = false;
        self.d2max = r2;
        self.p = p;
    }

    fn add(&mut self, d2: f32, node: u32) {
        if d2 >= self.d2max {
            return;
        }
        if self.found.len() < self.max {
            self.found.push((d2, node));
            return;
        }
        if !self.heap {
            let n = self.found.len();
            for i in (0..n / 2).rev() {
                sift_down(&mut self.found, i);
            }
            self.heap = true;
        }
        self.found[0] = (d2, node);
        sift_down(&mut self.found, 0);
        self.d2max = self.found[0].0;
    }
}

fn sift_down(h: &mut [(f32, u32)], mut i: usize) {
    let n = h.len();
    loop {
        let l = 2 * i + 1;
        if l >= n {
            return;
        }
        let c = if l + 1 < n && h[l + 1].0 > h[l].0 {
            l + 1
        } else {
            l
        };
        if h[c].0 <= h[i].0 {
            return;
        }
        h.swap(i, c);
        i = c;
    }
}

impl<T> KdTree<T> {
    /// The same tree shape holding new items, one per node in node order.
    pub fn map_nodes<U>(self, items: Vec<U>) -> KdTree<U> {
        assert_eq!(items.len(), self.nodes.len());
        KdTree {
            nodes: items,
            axes: self.axes,
        }
    }
}

impl<T: Located> KdTree<T> {
    /// Balance `items` into a tree; stops (with nothing built) once
    /// `control` says so.
    pub fn build(items: Vec<T>, control: &RenderControl) -> Result<KdTree<T>, Interrupted> {
        let n = items.len();
        if n == 0 {
            return Ok(KdTree {
                nodes: Vec::new(),
                axes: Vec::new(),
            });
        }
        let mut lo = Vec3::splat(f32::INFINITY);
        let mut hi = Vec3::splat(f32::NEG_INFINITY);
        for it in &items {
            lo = lo.min(it.pos());
            hi = hi.max(it.pos());
        }
        let pos: Vec<Vec3> = items.iter().map(|i| i.pos()).collect();
        let mut idx: Vec<u32> = (0..n as u32).collect();
        let mut slot = vec![u32::MAX; n];
        let mut axes = vec![0u8; n];
        let mut out = Balanced {
            slot: &mut slot,
            axes: &mut axes,
            control,
        };
        balance(&pos, &mut idx, 1, lo, hi, &mut out)?;
        // Move the items into heap order.
        let mut items: Vec<Option<T>> = items.into_iter().map(Some).collect();
        let nodes = slot
            .iter()
            .map(|&k| items[k as usize].take().expect("each item placed once"))
            .collect();
        Ok(KdTree { nodes, axes })
    }

    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    pub fn node(&self, i: u32) -> &T {
        &self.nodes[i as usize]
    }

    /// Keep only heap nodes 1..=m (the upper levels: still a valid tree).
    pub fn truncate(&mut self, m: usize) {
        self.nodes.truncate(m);
        self.axes.truncate(m);
    }

    /// The up to `k` nearest items within radius² `r2` of `p` into `np`.
    pub fn locate(&self, p: Vec3, k: usize, r2: f32, np: &mut Nearest) {
        np.reset(p, k, r2);
        if !self.nodes.is_empty() {
            self.locate_from(1, np);
        }
    }

    fn locate_from(&self, h: usize, np: &mut Nearest) {
        let n = self.nodes.len();
        let q = self.nodes[h - 1].pos();
        if 2 * h <= n {
            let axis = self.axes[h - 1] as usize;
            let d = np.p[axis] - q[axis];
            let (near, far) = if d > 0.0 {
                (2 * h + 1, 2 * h)
            } else {
                (2 * h, 2 * h + 1)
            };
            if near <= n {
                self.locate_from(near, np);
            }
            if d * d < np.d2max && far <= n {
                self.locate_from(far, np);
            }
        }
        np.add(q.distance_squared(np.p), h as u32 - 1);
    }

    /// The nearest item within radius² `r2` of `p` that passes `accept`.
    pub fn nearest_where(&self, p: Vec3, r2: f32, accept: impl Fn(&T) -> bool) -> Option<&T> {
        let mut best = (r2, None);
        if !self.nodes.is_empty() {
            self.nearest_from(1, p, &accept, &mut best);
        }
        best.1.map(|i| &self.nodes[i])
    }

    fn nearest_from(
        &self,
        h: usize,
        p: Vec3,
        accept: &impl Fn(&T) -> bool,
        best: &mut (f32, Option<usize>),
    ) {
        let n = self.nodes.len();
        let node = &self.nodes[h - 1];
        let q = node.pos();
        if 2 * h <= n {
            let axis = self.axes[h - 1] as usize;
            let d = p[axis] - q[axis];
            let (near, far) = if d > 0.0 {
                (2 * h + 1, 2 * h)
            } else {
                (2 * h, 2 * h + 1)
            };
            if near <= n {
                self.nearest_from(near, p, accept, best);
            }
            if d * d < best.0 && far <= n {
                self.nearest_from(far, p, accept, best);
            }
        }
        let d2 = q.distance_squared(p);
        if d2 < best.0 && accept(node) {
            *best = (d2, Some(h - 1));
        }
    }
}

/// Place the median of `seg` at heap node `h` and recurse into both halves.
/// The median index follows Jensen's left-balanced rule; the axis is the
/// longest extent of the cell (the bounds narrowed by the splits above).
struct Balanced<'a> {
    slot: &'a mut [u32],
    axes: &'a mut [u8],
    control: &'a RenderControl,
}

/// Segments at least this long check for a stop before they are split
/// (about 2n/8192 checks in all, each a small fraction of the split's work).
const CHECK_SEGMENT: usize = 8192;

fn balance(
    pos: &[Vec3],
    seg: &mut [u32],
    h: usize,
    lo: Vec3,
    hi: Vec3,
    out: &mut Balanced,
) -> Result<(), Interrupted> {
    let c = seg.len();
    if c >= CHECK_SEGMENT {
        out.control.check()?;
    }
    let mut m = 1;
    while 4 * m <= c {
        m += m;
    }
    let median = if 3 * m <= c { 2 * m - 1 } else { c - m };
    let ext = hi - lo;
    let axis = if ext.x > ext.y && ext.x > ext.z {
        0
    } else if ext.y > ext.z {
        1
    } else {
        2
    };
    seg.select_nth_unstable_by(median, |a, b| {
        pos[*a as usize][axis].total_cmp(&pos[*b as usize][axis])
    });
    let split = pos[seg[median] as usize][axis];
    out.slot[h - 1] = seg[median];
    out.axes[h - 1] = axis as u8;
    let (left, rest) = seg.split_at_mut(median);
    let right = &mut rest[1..];
    if !left.is_empty() {
        let mut hi2 = hi;
        hi2[axis] = split;
        balance(pos, left, 2 * h, lo, hi2, out)?;
    }
    if !right.is_empty() {
        let mut lo2 = lo;
        lo2[axis] = split;
        balance(pos, right, 2 * h + 1, lo2, hi, out)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    struct P(Vec3);
    impl Located for P {
        fn pos(&self) -> Vec3 {
            self.0
        }
    }

    fn cloud(n: u32) -> Vec<Vec3> {
        (0..n)
            .map(|i| {
                let h = |d: usize| crate::render::sampler::halton(d, i) as f32;
                Vec3::new(h(0) * 4.0, h(1), h(2) * 2.0)
            })
            .collect()
    }

    #[test]
    fn knn_matches_brute_force() {
        for n in [1u32, 2, 3, 7, 100, 1000] {
            let pts = cloud(n);
            let items = pts.iter().map(|&p| P(p)).collect();
            let tree = KdTree::build(items, RenderControl::never()).unwrap();
            assert_eq!(tree.len(), n as usize);
            let mut np = Nearest::default();
            for q in cloud(50).iter().map(|p| *p * 1.1 - Vec3::splat(0.1)) {
                for (k, r2) in [(1, 10.0), (8, 0.05), (30, 0.5)] {
                    tree.locate(q, k, r2, &mut np);
                    let mut got: Vec<f32> = np.found.iter().map(|f| f.0).collect();
                    got.sort_by(f32::total_cmp);
                    let mut want: Vec<f32> = pts
                        .iter()
                        .map(|p| p.distance_squared(q))
                        .filter(|&d| d < r2)
                        .collect();
                    want.sort_by(f32::total_cmp);
                    if want.len() <= k {
                        assert_eq!(got, want, "n={n} k={k}");
                        assert_eq!(np.d2max, r2);
                        continue;
                    }
                    // Full: k photons within the radius, at most one of
                    // the true k nearest evicted (Sunflow's first heap
                    // replacement, see `Nearest`), radius = the farthest.
                    assert_eq!(got.len(), k, "n={n} k={k}");
                    assert!(got.iter().all(|d| *d < r2));
                    let kept = want[..k].iter().filter(|d| got.contains(d)).count();
                    assert!(kept + 1 >= k, "n={n} k={k}: {kept} of the {k} nearest");
                    assert_eq!(np.d2max, *got.last().unwrap());
                }
                let near = tree.nearest_where(q, 1.0, |p| p.0.x > 1.0).map(|p| p.0);
                let want = pts
                    .iter()
                    .filter(|p| p.x > 1.0 && p.distance_squared(q) < 1.0)
                    .min_by(|a, b| a.distance_squared(q).total_cmp(&b.distance_squared(q)))
                    .copied();
                assert_eq!(near, want);
            }
        }
    }
}
