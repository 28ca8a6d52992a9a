//! Tabulated importance sampling: piecewise-constant distributions over
//! cells of [0, 1) and [0, 1)², with a guide table so that a sample needs no
//! binary search (the sunsky and ibl lights sample their maps with these).
use glam::Vec2;

/// Guide buckets per cell of a [`Distribution1D`].
const GUIDE_PER_CELL: usize = 4;

/// Piecewise-constant 1D distribution over `n` equal cells of [0, 1).
#[derive(Clone, Debug)]
pub struct Distribution1D {
    /// Cumulative probability, `cdf[0] = 0`, `cdf[n] = 1`.
    cdf: Vec<f32>,
    /// Sum of the weights it was built from (0 means it fell back to uniform).
    total: f64,
    /// Guide table: `guide[k]` is a cell at or before the answer for every
    /// `u` in `[k/m, (k+1)/m)` (`m = GUIDE_PER_CELL · n` buckets, so that
    /// peaky tables rarely need more than one step), so `sample` scans forward
    /// instead of a branchy binary search (same cell as the search).
    guide: Vec<u32>,
}

impl Distribution1D {
    /// Build from non-negative weights (negative or NaN count as 0). All-zero weights
    /// give a uniform distribution and `total() == 0`.
    pub fn new(weights: &[f32]) -> Distribution1D {
        assert!(!weights.is_empty(), "distribution needs at least one cell");
        assert!(weights.len() < i32::MAX as usize / GUIDE_PER_CELL);
        let n = weights.len();
        let mut cdf = Vec::with_capacity(n + 1);
        cdf.push(0.0f32);
        let mut sum = 0.0f64;
        let mut acc = Vec::with_capacity(n);
        for &w in weights {
            sum += if w > 0.0 { f64::from(w) } else { 0.0 };
            acc.push(sum);
        }
        if sum > 0.0 {
            cdf.extend(acc.iter().map(|&c| (c / sum) as f32));
        } else {
            cdf.extend((1..=n).map(|i| i as f32 / n as f32));
        }
        cdf[n] = 1.0;
        // A start no later than the first cell whose upper bound exceeds
        // any u of bucket k (the margin covers rounding of u·n).
        let m = GUIDE_PER_CELL * n;
        let guide = (0..m)
            .map(|k| {
                let lo = k as f32 / m as f32 - 1e-6;
                cdf[1..].partition_point(|&c| c <= lo).min(n - 1) as u32
            })
            .collect();
        Distribution1D {
            cdf,
            total: sum,
            guide,
        }
    }

    pub fn len(&self) -> usize {
        self.cdf.len() - 1
    }

    pub fn total(&self) -> f64 {
        self.total
    }

    /// Probability mass of cell `i`.
    #[inline]
    pub fn pmf(&self, i: usize) -> f32 {
        self.cdf[i + 1] - self.cdf[i]
    }

    /// Sample a cell with `u ∈ [0, 1)`: (cell index, position inside the cell in
    /// [0, 1), cell probability mass). Never returns a zero-mass cell.
    #[inline(always)]
    pub fn sample(&self, u: f32) -> (usize, f32, f32) {
        let cdf = &self.cdf[..];
        let n = cdf.len() - 1;
        // First cell whose upper cdf bound exceeds u (skips zero-mass cells).
        // Through i32 (exact for any table size used here): a float → usize
        // cast costs several instructions more, and this runs per sample.
        // Negative and NaN u give 0, as the usize cast did.
        let m = self.guide.len();
        let k = ((u * m as f32) as i32).clamp(0, m as i32 - 1) as usize;
        let mut i = self.guide[k] as usize;
        while i < n - 1 && cdf[i + 1] <= u {
            i += 1;
        }
        let (lo, hi) = (cdf[i], cdf[i + 1]);
        let p = hi - lo;
        let t = if p > 0.0 {
            ((u - lo) / p).clamp(0.0, 0.999_999_94)
        } else {
            0.5
        };
        (i, t, p)
    }
}

/// Piecewise-constant 2D distribution over an `nx × ny` grid: a marginal over the
/// outer index `x` and a conditional over `y` per column (as Sunflow's ibl/sunsky
/// histograms: columns = azimuth, rows = polar angle).
#[derive(Clone, Debug)]
pub struct Distribution2D {
    marginal: Distribution1D,
    conditional: Vec<Distribution1D>,
}

impl Distribution2D {
    /// `weights[x * ny + y]`, `nx` columns of `ny` cells.
    pub fn new(weights: &[f32], nx: usize, ny: usize) -> Distribution2D {
        assert_eq!(weights.len(), nx * ny);
        let conditional: Vec<Distribution1D> =
            weights.chunks_exact(ny).map(Distribution1D::new).collect();
        let col: Vec<f32> = conditional.iter().map(|c| c.total() as f32).collect();
        Distribution2D {
            marginal: Distribution1D::new(&col),
            conditional,
        }
    }

    pub fn nx(&self) -> usize {
        self.marginal.len()
    }

    pub fn ny(&self) -> usize {
        self.conditional[0].len()
    }

    /// Sample a cell: (x, y, continuous coordinates in [0,1)², probability mass of the cell).
    #[inline]
    pub fn sample(&self, u1: f32, u2: f32) -> (usize, usize, Vec2, f32) {
        let (x, tx, px) = self.marginal.sample(u1);
        let (y, ty, py) = self.conditional[x].sample(u2);
        let uv = Vec2::new(
            (x as f32 + tx) / self.nx() as f32,
            (y as f32 + ty) / self.ny() as f32,
        );
        (x, y, uv, px * py)
    }

    /// Probability mass of cell (x, y).
    #[inline]
    pub fn pmf(&self, x: usize, y: usize) -> f32 {
        self.marginal.pmf(x) * self.conditional[x].pmf(y)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::sampler::halton;

    #[test]
    fn guided_sampling_picks_the_binary_search_cell() {
        // Peaky weights with zero cells, so buckets and cells do not align.
        let w: Vec<f32> = (0..97)
            .map(|i| {
                if i % 7 == 3 {
                    0.0
                } else {
                    ((i * 37 % 11) as f32).powi(3)
                }
            })
            .collect();
        let d = Distribution1D::new(&w);
        let n = d.len();
        for j in 0..20_000 {
            let u = (j as f32 + 0.37) / 20_000.0;
            let expect = d.cdf[1..].partition_point(|&c| c <= u).min(n - 1);
            assert_eq!(d.sample(u).0, expect, "u = {u}");
        }
        // every guide-bucket edge and the floats just below it
        let edges = (0..GUIDE_PER_CELL * n).flat_map(|k| {
            let e = k as f32 / (GUIDE_PER_CELL * n) as f32;
            [e, f32::from_bits(e.to_bits().saturating_sub(1))]
        });
        for u in [0.0f32, 0.999_999_94, 1.0 / 97.0, 50.0 / 97.0]
            .into_iter()
            .chain(edges)
        {
            let expect = d.cdf[1..].partition_point(|&c| c <= u).min(n - 1);
            assert_eq!(d.sample(u).0, expect, "u = {u}");
        }
    }

    #[test]
    fn distributions_sample_in_proportion() {
        let d = Distribution1D::new(&[1.0, 0.0, 3.0, 0.0]);
        assert_eq!(d.pmf(0), 0.25);
        assert_eq!(d.pmf(1), 0.0);
        assert_eq!(d.sample(0.0).0, 0);
        assert_eq!(d.sample(0.2499).0, 0);
        assert_eq!(d.sample(0.25).0, 2, "zero-mass cells are skipped");
        let (i, t, p) = d.sample(0.625);
        assert_eq!((i, p), (2, 0.75));
        assert!((t - 0.5).abs() < 1e-6);
        assert_eq!(d.sample(0.99999).0, 2);
        let z = Distribution1D::new(&[0.0, 0.0]);
        assert_eq!(z.total(), 0.0);
        assert_eq!(z.pmf(1), 0.5);

        let w = [1.0, 2.0, 0.0, 0.0, 3.0, 4.0]; // 3 columns of 2
        let d2 = Distribution2D::new(&w, 3, 2);
        let mut hist = [0u32; 6];
        let n = 6000;
        for i in 0..n {
            let (x, y, uv, p) = d2.sample(halton(0, i) as f32, halton(1, i) as f32);
            assert!((p - d2.pmf(x, y)).abs() < 1e-6);
            assert_eq!((uv.x * 3.0) as usize, x);
            assert_eq!((uv.y * 2.0) as usize, y);
            hist[x * 2 + y] += 1;
        }
        for (k, &c) in hist.iter().enumerate() {
            let expect = w[k] / 10.0 * n as f32;
            assert!(
                (c as f32 - expect).abs() < 0.01 * n as f32,
                "cell {k}: {c} vs {expect}"
            );
        }
    }
}
