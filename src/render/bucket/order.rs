//! The six bucket orders (plus `reverse`). They change only the order in which
//! buckets are handed out, never the pixels.
use crate::scene::BucketOrder;

/// Bucket grid coordinates `(bx, by)` of an `nbw × nbh` grid in `order`.
/// Every cell appears exactly once.
pub fn bucket_sequence(order: BucketOrder, reverse: bool, nbw: u32, nbh: u32) -> Vec<(u32, u32)> {
    let mut seq = match order {
        BucketOrder::Row => row(nbw, nbh),
        BucketOrder::Column => column(nbw, nbh),
        BucketOrder::Diagonal => diagonal(nbw, nbh),
        BucketOrder::Spiral => spiral(nbw, nbh),
        BucketOrder::Hilbert => hilbert(nbw, nbh),
        BucketOrder::Random => random(nbw, nbh),
    };
    if reverse {
        seq.reverse();
    }
    seq
}

/// Serpentine rows, top to bottom: even rows left→right, odd rows right→left.
fn row(nbw: u32, nbh: u32) -> Vec<(u32, u32)> {
    let mut v = Vec::with_capacity((nbw * nbh) as usize);
    for by in 0..nbh {
        for i in 0..nbw {
            let bx = if by % 2 == 0 { i } else { nbw - 1 - i };
            v.push((bx, by));
        }
    }
    v
}

/// Serpentine columns, left to right; odd columns bottom→top.
fn column(nbw: u32, nbh: u32) -> Vec<(u32, u32)> {
    let mut v = Vec::with_capacity((nbw * nbh) as usize);
    for bx in 0..nbw {
        for i in 0..nbh {
            let by = if bx % 2 == 0 { i } else { nbh - 1 - i };
            v.push((bx, by));
        }
    }
    v
}

/// Anti-diagonals from the top-left: (0,0), (1,0), (0,1), (2,0), (1,1), ...
fn diagonal(nbw: u32, nbh: u32) -> Vec<(u32, u32)> {
    let mut v = Vec::with_capacity((nbw * nbh) as usize);
    for d in 0..(nbw + nbh).saturating_sub(1) {
        for by in 0..=d {
            let bx = d - by;
            if bx < nbw && by < nbh {
                v.push((bx, by));
            }
        }
    }
    v
}

/// Outward square spiral from the centre, skipping cells outside the grid.
fn spiral(nbw: u32, nbh: u32) -> Vec<(u32, u32)> {
    let n = (nbw * nbh) as usize;
    let mut v = Vec::with_capacity(n);
    let (cx, cy) = (((nbw as i64) - 1) / 2, ((nbh as i64) - 1) / 2);
    let (mut x, mut y) = (cx, cy);
    let push = |v: &mut Vec<(u32, u32)>, x: i64, y: i64| {
        if x >= 0 && y >= 0 && x < nbw as i64 && y < nbh as i64 {
            v.push((x as u32, y as u32));
        }
    };
    push(&mut v, x, y);
    let mut leg = 1i64;
    let dirs = [(1i64, 0i64), (0, 1), (-1, 0), (0, -1)];
    let mut d = 0;
    while v.len() < n {
        for _ in 0..2 {
            let (dx, dy) = dirs[d % 4];
            for _ in 0..leg {
                x += dx;
                y += dy;
                push(&mut v, x, y);
            }
            d += 1;
        }
        leg += 1;
    }
    v
}

/// Hilbert curve index → (x, y) for a curve of `order` levels (the
/// "Hacker's Delight" bit-parallel method, rewritten).
fn hilbert_xy(s: u32, order: u32) -> (u32, u32) {
    let mut s = s | (0x5555_5555u32.wrapping_shl(2 * order) & if order >= 16 { 0 } else { !0 });
    let sr = (s >> 1) & 0x5555_5555;
    let mut cs = ((s & 0x5555_5555).wrapping_add(sr)) ^ 0x5555_5555;
    cs ^= cs >> 2;
    cs ^= cs >> 4;
    cs ^= cs >> 8;
    cs ^= cs >> 16;
    let swap = cs & 0x5555_5555;
    let comp = (cs >> 1) & 0x5555_5555;
    let mut t = (s & swap) ^ comp;
    s = s ^ sr ^ t ^ (t << 1);
    if order < 16 {
        s &= (1u32 << (2 * order)) - 1;
    }
    t = (s ^ (s >> 1)) & 0x2222_2222;
    s = s ^ t ^ (t << 1);
    t = (s ^ (s >> 2)) & 0x0C0C_0C0C;
    s = s ^ t ^ (t << 2);
    t = (s ^ (s >> 4)) & 0x00F0_00F0;
    s = s ^ t ^ (t << 4);
    t = (s ^ (s >> 8)) & 0x0000_FF00;
    s = s ^ t ^ (t << 8);
    (s >> 16, s & 0xFFFF)
}

/// Hilbert curve of order ceil(log2(max(nbw, nbh))), cells outside skipped.
fn hilbert(nbw: u32, nbh: u32) -> Vec<(u32, u32)> {
    let mut order = 0;
    while ((1u32 << order) < nbw || (1u32 << order) < nbh) && order < 15 {
        order += 1;
    }
    let total = 1u64 << (2 * order);
    let mut v = Vec::with_capacity((nbw * nbh) as usize);
    for s in 0..total {
        let (x, y) = hilbert_xy(s as u32, order);
        if x < nbw && y < nbh {
            v.push((x, y));
        }
    }
    v
}

/// Serpentine rows shuffled by 2·n swaps from a fixed xorshift seed (as
/// Sunflow does, so the order is deterministic).
fn random(nbw: u32, nbh: u32) -> Vec<(u32, u32)> {
    let mut v = row(nbw, nbh);
    let n = v.len() as i64;
    if n == 0 {
        return v;
    }
    let mut seed: i64 = 2_463_534_242;
    let next = |y: i64| -> i64 {
        let y = y ^ (y << 13);
        let y = y ^ ((y as u64) >> 17) as i64;
        y ^ (y << 5)
    };
    for _ in 0..2 * n {
        seed = next(seed);
        let a = (seed as i32 as i64).rem_euclid(n) as usize;
        seed = next(seed);
        let b = (seed as i32 as i64).rem_euclid(n) as usize;
        v.swap(a, b);
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_order_is_a_permutation() {
        for order in [
            BucketOrder::Hilbert,
            BucketOrder::Spiral,
            BucketOrder::Column,
            BucketOrder::Row,
            BucketOrder::Diagonal,
            BucketOrder::Random,
        ] {
            for (w, h) in [(1, 1), (5, 3), (3, 7), (20, 15), (16, 16)] {
                let mut s = bucket_sequence(order, false, w, h);
                assert_eq!(s.len(), (w * h) as usize, "{order:?} {w}x{h}");
                s.sort();
                s.dedup();
                assert_eq!(s.len(), (w * h) as usize, "{order:?} {w}x{h} duplicates");
            }
        }
    }

    #[test]
    fn known_prefixes() {
        assert_eq!(
            bucket_sequence(BucketOrder::Diagonal, false, 3, 3)[..4],
            [(0, 0), (1, 0), (0, 1), (2, 0)]
        );
        assert_eq!(
            bucket_sequence(BucketOrder::Row, false, 2, 2),
            vec![(0, 0), (1, 0), (1, 1), (0, 1)]
        );
        let h = bucket_sequence(BucketOrder::Hilbert, false, 2, 2);
        assert_eq!(h[0], (0, 0));
        // Consecutive Hilbert cells are neighbours on a full 2^k grid.
        let h = bucket_sequence(BucketOrder::Hilbert, false, 8, 8);
        for p in h.windows(2) {
            let d = p[0].0.abs_diff(p[1].0) + p[0].1.abs_diff(p[1].1);
            assert_eq!(d, 1);
        }
        let r = bucket_sequence(BucketOrder::Row, true, 2, 1);
        assert_eq!(r, vec![(1, 0), (0, 0)]);
    }
}
