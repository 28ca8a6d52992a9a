//! Deterministic quasi-Monte Carlo sampling, following the scheme of Sunflow's
//! bucket renderer (`core/renderer/BucketRenderer.java`, `core/QMC.java`,
//! `core/ShadingState.getRandom`).
//!
//! Every number is a pure function of integer indices (sub-pixel grid
//! coordinates, sample instance, dimension), never of thread or timing, so a
//! bucket rendered twice — on any worker — gives the same pixels.
//!
//! - [`halton`]`(d, i)`: dimension `d` of the Halton sequence. `d = 0` is the base-2
//!   van der Corput sequence; `d ≥ 1` uses the `d`-th prime base with Faure's digit
//!   permutations (scrambled Halton), which keeps the stratification of plain
//!   Halton but removes the correlation between high dimensions.
//! - [`subpixel_sample`]: the jitter offset and QMC instance of a sub-pixel sample.
//! - [`camera_sample`]: time and lens coordinates of the k-th of `aa.samples` rays.
//!
//! Shading points draw their own numbers in `state.rs` (Sunflow's
//! `ShadingState.getRandom`); the lens and shutter warps live with the cameras.

use std::sync::OnceLock;

/// Number of Halton dimensions with their own prime base; higher dimensions wrap.
pub const HALTON_DIMENSIONS: usize = 128;

/// Largest sigma order the bucket renderer uses (Sunflow's `QMC.MAX_SIGMA_ORDER`).
pub const MAX_SIGMA_ORDER: u32 = 15;

struct HaltonTables {
    primes: Vec<u32>,
    /// Faure permutation of the digits `0..base` for each prime base.
    perms: Vec<Vec<u16>>,
}

fn tables() -> &'static HaltonTables {
    static TABLES: OnceLock<HaltonTables> = OnceLock::new();
    TABLES.get_or_init(|| {
        let mut primes = Vec::with_capacity(HALTON_DIMENSIONS);
        let mut n = 2u32;
        while primes.len() < HALTON_DIMENSIONS {
            if (2..n)
                .take_while(|d| d * d <= n)
                .all(|d| !n.is_multiple_of(d))
            {
                primes.push(n);
            }
            n += 1;
        }
        let max = *primes.last().unwrap() as usize;
        // Faure's recursive construction: sigma_2 = (0 1); for even b, sigma_b is
        // 2·sigma_{b/2} followed by 2·sigma_{b/2}+1; for odd b, sigma_{b-1} with every
        // value >= (b-1)/2 incremented and (b-1)/2 inserted in the middle.
        let mut all: Vec<Vec<u16>> = vec![Vec::new(), vec![0], vec![0, 1]];
        for b in 3..=max {
            let next: Vec<u16> = if b % 2 == 0 {
                let half = &all[b / 2];
                half.iter()
                    .map(|&v| 2 * v)
                    .chain(half.iter().map(|&v| 2 * v + 1))
                    .collect()
            } else {
                let c = ((b - 1) / 2) as u16;
                let prev = &all[b - 1];
                let mut p: Vec<u16> = prev
                    .iter()
                    .map(|&v| if v >= c { v + 1 } else { v })
                    .collect();
                p.insert(c as usize, c);
                p
            };
            all.push(next);
        }
        let perms = primes.iter().map(|&p| all[p as usize].clone()).collect();
        HaltonTables { primes, perms }
    })
}

/// Base-2 radical inverse of `i` (bit reversal), in [0, 1).
#[inline]
pub fn radical_inverse_base2(i: u32) -> f64 {
    f64::from(i.reverse_bits()) * (1.0 / 4_294_967_296.0)
}

/// Dimension `d` of the (Faure-scrambled) Halton sequence at index `i`, in [0, 1).
/// `d` wraps modulo [`HALTON_DIMENSIONS`].
#[inline]
pub fn halton(d: usize, i: u32) -> f64 {
    if d == 0 {
        return radical_inverse_base2(i);
    }
    let t = tables();
    let d = d % HALTON_DIMENSIONS;
    let base = t.primes[d];
    let perm = &t.perms[d];
    let inv = 1.0 / f64::from(base);
    let mut n = i;
    let mut scale = inv;
    let mut v = 0.0;
    while n != 0 {
        v += f64::from(perm[(n % base) as usize]) * scale;
        n /= base;
        scale *= inv;
    }
    v
}

/// Fractional part of a non-negative-ish sum of sample coordinates (Sunflow `QMC.mod1`).
#[inline]
pub fn mod1(x: f64) -> f64 {
    x - x.floor()
}

/// Reverse the low `order` bits of `i` (Sunflow's `QMC.sigma`), a permutation of `0..2^order`.
#[inline]
pub fn sigma(i: u32, order: u32) -> u32 {
    debug_assert!(order > 0 && order < 32);
    (i & ((1u32 << order) - 1)).reverse_bits() >> (32 - order)
}

/// The sigma order the bucket renderer uses for `aa.max` (13 + max(aa.max, 0), at most 15).
pub fn sigma_order(aa_max: i32) -> u32 {
    (aa_max.max(0) as u32 + 13).min(MAX_SIGMA_ORDER)
}

/// Position offset inside its sub-pixel and the QMC instance of one grid sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SubpixelSample {
    /// Offset in [0, 1) sub-pixels along x (0.5 without jitter).
    pub dx: f32,
    /// Offset in [0, 1) sub-pixels along y (0.5 without jitter).
    pub dy: f32,
    /// QMC instance index of the sample, unique per grid cell modulo 2^order.
    pub instance: u32,
}

/// The sample of sub-pixel grid cell (`sx`, `sy`) (absolute sub-pixel coordinates, may
/// be negative in the filter border): `instance = (sx mod 2^o) << o + sigma(sy mod 2^o)`
/// and, with jitter, `dx = halton(0, sy mod 2^o)`, `dy = halton(0, sx mod 2^o)`, as
/// Sunflow's bucket renderer does. The raster position is then
/// `((sx + dx)/subPixelSize, H − (sy + dy)/subPixelSize)`.
#[inline]
pub fn subpixel_sample(sx: i32, sy: i32, order: u32, jitter: bool) -> SubpixelSample {
    let mask = (1u32 << order) - 1;
    let j = (sx as u32) & mask;
    let k = (sy as u32) & mask;
    let instance = (j << order).wrapping_add(sigma(k, order));
    let (dx, dy) = if jitter {
        (
            radical_inverse_base2(k) as f32,
            radical_inverse_base2(j) as f32,
        )
    } else {
        (0.5, 0.5)
    };
    SubpixelSample { dx, dy, instance }
}

/// Time, lens coordinates and shading instance of one camera ray.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraSample {
    /// Shutter coordinate in [0, 1) (warp with [`shutter_time`]).
    pub time: f64,
    pub lens_u: f64,
    pub lens_v: f64,
    /// QMC instance for the shading that follows (`instance + k`).
    pub instance: u32,
}

/// The `k`-th of `n` camera rays (`aa.samples`) for a sub-pixel sample with QMC
/// `instance`: ray 0 uses `halton(1..=3, i)` directly, ray k > 0 rotates them by
/// `k/n`, `halton(0, k)`, `halton(1, k)` (Cranley-Patterson), as Sunflow does.
#[inline]
pub fn camera_sample(instance: u32, k: u32, n: u32) -> CameraSample {
    let q0 = halton(1, instance);
    let q1 = halton(2, instance);
    let q2 = halton(3, instance);
    if k == 0 {
        return CameraSample {
            time: q0,
            lens_u: q1,
            lens_v: q2,
            instance,
        };
    }
    CameraSample {
        time: mod1(q0 + f64::from(k) / f64::from(n.max(1))),
        lens_u: mod1(q1 + halton(0, k)),
        lens_v: mod1(q2 + halton(1, k)),
        instance: instance.wrapping_add(k),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn faure_permutations_are_permutations() {
        let t = tables();
        assert_eq!(&t.primes[..6], &[2, 3, 5, 7, 11, 13]);
        assert_eq!(t.primes[127], 719);
        assert_eq!(t.perms[2], vec![0, 3, 2, 1, 4]); // Faure sigma_5
        assert_eq!(t.perms[3], vec![0, 2, 5, 3, 1, 4, 6]); // Faure sigma_7
        for (p, perm) in t.primes.iter().zip(&t.perms) {
            let mut s = perm.clone();
            s.sort_unstable();
            assert!(
                s.iter().enumerate().all(|(i, &v)| i == v as usize),
                "base {p}"
            );
            assert_eq!(perm[0], 0, "zero digit fixed so trailing zeros stay zero");
        }
    }

    #[test]
    fn halton_values() {
        assert_eq!(halton(0, 0), 0.0);
        assert_eq!(halton(0, 1), 0.5);
        assert_eq!(halton(0, 2), 0.25);
        assert_eq!(halton(0, 3), 0.75);
        assert_eq!(halton(0, 5), 0.625);
        // base 3, identity permutation: 1 -> 1/3, 5 = 12_3 -> 2/3 + 1/9
        assert!((halton(1, 1) - 1.0 / 3.0).abs() < 1e-12);
        assert!((halton(1, 5) - (2.0 / 3.0 + 1.0 / 9.0)).abs() < 1e-12);
        // base 5 with sigma_5 = 0 3 2 1 4: 1 -> 3/5, 6 = 11_5 -> 3/5 + 3/25
        assert!((halton(2, 1) - 0.6).abs() < 1e-12);
        assert!((halton(2, 6) - (0.6 + 0.12)).abs() < 1e-12);
        for d in 0..HALTON_DIMENSIONS {
            for i in [0u32, 1, 7, 1000, 123_456, u32::MAX] {
                let h = halton(d, i);
                assert!((0.0..1.0).contains(&h), "d {d} i {i} -> {h}");
            }
        }
        assert_eq!(halton(HALTON_DIMENSIONS + 5, 77), halton(5, 77));
    }

    #[test]
    fn halton_2d_is_stratified() {
        // First 2^a 3^b points of dims (0, 1) put exactly one point in each
        // 2^-a x 3^-b cell; Faure digit scrambling preserves this. Same for (1, 2)
        // with bases 3 and 5.
        for &(d0, d1, b0, b1, k0, k1) in &[(0, 1, 2u32, 3u32, 3u32, 2u32), (1, 2, 3, 5, 2, 2)] {
            let (n0, n1) = (b0.pow(k0), b1.pow(k1));
            let mut seen = vec![0; (n0 * n1) as usize];
            for i in 0..n0 * n1 {
                let x = (halton(d0, i) * f64::from(n0) + 1e-9) as u32;
                let y = (halton(d1, i) * f64::from(n1) + 1e-9) as u32;
                seen[(x * n1 + y) as usize] += 1;
            }
            assert!(seen.iter().all(|&c| c == 1), "dims {d0},{d1}");
        }
    }

    #[test]
    fn sigma_is_bit_reversal_permutation() {
        assert_eq!(sigma(1, 4), 8);
        assert_eq!(sigma(0b0011, 4), 0b1100);
        assert_eq!(sigma(5, 13), 5 << 10);
        let order = 10;
        let mut seen = vec![false; 1 << order];
        for i in 0..(1u32 << order) {
            let s = sigma(i, order);
            assert!(!seen[s as usize]);
            seen[s as usize] = true;
            assert_eq!(sigma(s, order), i);
        }
        assert_eq!(sigma_order(-2), 13);
        assert_eq!(sigma_order(2), 15);
        assert_eq!(sigma_order(5), 15);
    }

    #[test]
    fn subpixel_samples_deterministic_and_distinct() {
        let order = sigma_order(2);
        let a = subpixel_sample(-3, 17, order, true);
        assert_eq!(a, subpixel_sample(-3, 17, order, true));
        let plain = subpixel_sample(-3, 17, order, false);
        assert_eq!((plain.dx, plain.dy), (0.5, 0.5));
        assert_eq!(plain.instance, a.instance);
        // distinct instances over a 64x64 block of sub-pixels
        let mut ids = std::collections::HashSet::new();
        for sy in -8..56 {
            for sx in -8..56 {
                let s = subpixel_sample(sx, sy, order, true);
                assert!((0.0..1.0).contains(&s.dx) && (0.0..1.0).contains(&s.dy));
                assert!(ids.insert(s.instance));
            }
        }
    }

    #[test]
    fn camera_samples_rotate() {
        let c0 = camera_sample(1234, 0, 4);
        assert_eq!(c0.instance, 1234);
        assert_eq!(c0.time, halton(1, 1234));
        let times: Vec<f64> = (0..4).map(|k| camera_sample(1234, k, 4).time).collect();
        // times are c0.time + k/4 mod 1: one per quarter of the shutter
        let mut quarters: Vec<u32> = times.iter().map(|t| (t * 4.0) as u32).collect();
        quarters.sort_unstable();
        assert_eq!(quarters, vec![0, 1, 2, 3]);
        assert_eq!(camera_sample(1234, 3, 4), camera_sample(1234, 3, 4));
    }
}
