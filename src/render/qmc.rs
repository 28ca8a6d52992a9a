//! Low-discrepancy numbers for the bucket renderer and shading (stand-in until
//! the scrambled QMC tables in `sampler` are wired in): radical inverses in
//! prime bases, and a bit-reversal permutation for per-sample instance numbers.

const PRIMES: [u32; 32] = [
    2, 3, 5, 7, 11, 13, 17, 19, 23, 29, 31, 37, 41, 43, 47, 53, 59, 61, 67, 71, 73, 79, 83, 89,
    97, 101, 103, 107, 109, 113, 127, 131,
];

/// The `i`-th point of the Halton sequence in dimension `d` (base = d-th prime).
#[inline]
pub fn halton(d: u32, i: u32) -> f64 {
    if d == 0 {
        return i.reverse_bits() as f64 / 4_294_967_296.0;
    }
    let base = PRIMES[(d as usize) % PRIMES.len()];
    let inv = 1.0 / base as f64;
    let mut f = inv;
    let mut r = 0.0;
    let mut n = i;
    while n > 0 {
        r += (n % base) as f64 * f;
        n /= base;
        f *= inv;
    }
    r
}

/// Fractional part in [0, 1).
#[inline]
pub fn mod1(x: f64) -> f64 {
    x - x.floor()
}

/// A permutation of `0..2^order`: bit reversal of the low `order` bits.
#[inline]
pub fn sigma(i: u32, order: u32) -> u32 {
    if order == 0 {
        0
    } else {
        i.reverse_bits() >> (32 - order)
    }
}
