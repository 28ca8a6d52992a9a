//! Reconstruction: the bucket's sub-pixel samples filtered into pixels.
//!
//! Quirk kept from Sunflow (`BucketRenderer`'s filter loop): a pixel's window starts `fs` sub-pixels
//! before its first sub-pixel and has 2·fs+1 taps, so with supersampling it
//! is asymmetric (it misses the last sub−1 samples right and below). We
//! match it for pixel-level agreement with Sunflow.
use super::GridSample;
use crate::render::data::AaPlan;
use glam::{Vec3, Vec4};

/// Where a bucket's pixels lie in its sample grid.
pub(super) struct Layout {
    /// Bucket origin and size in pixels.
    pub x0: i32,
    pub y0: i32,
    pub bw: i32,
    pub bh: i32,
    /// Image height (the raster's y axis points up).
    pub hf: f32,
    /// Samples per grid row.
    pub w: usize,
}

/// Filtered RGBA of every pixel of the bucket, row by row.
pub(super) fn pixels(samples: &[GridSample], plan: &AaPlan, l: &Layout) -> Vec<[f32; 4]> {
    if plan.jitter {
        per_tap(samples, plan, l)
    } else {
        separable(samples, plan, l)
    }
}

/// Centre of pixel column `x` / row `y` of the bucket in raster coordinates.
fn centre_x(l: &Layout, x: i32) -> f32 {
    (l.x0 + x) as f32 + 0.5
}
fn centre_y(l: &Layout, y: i32) -> f32 {
    l.hf - (l.y0 + y) as f32 - 0.5
}

/// The kernel at one offset, 0 outside the closed window (as Sunflow skips
/// such samples).
fn weight(plan: &AaPlan, d: f32) -> f32 {
    if d.abs() > plan.fhs {
        0.0
    } else {
        plan.filter.eval_1d(d)
    }
}

/// Jittered samples: each has its own offset, so every tap evaluates the
/// filter at that sample's position.
fn per_tap(samples: &[GridSample], plan: &AaPlan, l: &Layout) -> Vec<[f32; 4]> {
    let (sub, fs, w) = (plan.sub_pixel_size, plan.fs, l.w);
    let mut pixels = Vec::with_capacity((l.bw * l.bh) as usize);
    for y in 0..l.bh {
        let cy = centre_y(l, y);
        for x in 0..l.bw {
            let cx = centre_x(l, x);
            let mut c = Vec3::ZERO;
            let mut a = 0.0;
            let mut wsum = 0.0;
            for j in 0..=(2 * fs) {
                let row = (y * sub + j) as usize * w;
                for i in 0..=(2 * fs) {
                    let smp = &samples[row + (x * sub + i) as usize];
                    let dx = smp.rx - cx;
                    if dx.abs() > plan.fhs {
                        continue;
                    }
                    let dy = smp.ry - cy;
                    if dy.abs() > plan.fhs {
                        continue;
                    }
                    let f = plan.filter.eval(dx, dy);
                    c += smp.c * f;
                    a += smp.alpha * f;
                    wsum += f;
                }
            }
            if wsum != 0.0 {
                let inv = 1.0 / wsum;
                c *= inv;
                a *= inv;
            }
            pixels.push([c.x, c.y, c.z, a]);
        }
    }
    pixels
}

/// Unjittered samples sit at fixed sub-pixel centres: a sample's x offset
/// from a pixel centre depends only on its column and its y offset only on
/// its row, and the kernel is separable, so the same weighted sum is taken
/// as a horizontal pass over the sample rows and then a vertical pass (about
/// 2·(2·fs+1) multiply-adds per pixel instead of (2·fs+1)² filter
/// evaluations: with `aa 0 2` and a 4-pixel filter, 26 against 169). The
/// weights are those of [`per_tap`]; only the summation order differs.
fn separable(samples: &[GridSample], plan: &AaPlan, l: &Layout) -> Vec<[f32; 4]> {
    let (sub, fs, w) = (plan.sub_pixel_size as usize, plan.fs as usize, l.w);
    let taps = 2 * fs + 1;
    let (bw, bh) = (l.bw as usize, l.bh as usize);
    // fx[x·taps + i]: weight of column x·sub + i for pixel column x (the
    // same in every row); fy likewise for rows.
    let fx: Vec<f32> = (0..bw)
        .flat_map(|x| {
            let cx = centre_x(l, x as i32);
            (0..taps).map(move |i| weight(plan, samples[x * sub + i].rx - cx))
        })
        .collect();
    let fy: Vec<f32> = (0..bh)
        .flat_map(|y| {
            let cy = centre_y(l, y as i32);
            (0..taps).map(move |j| weight(plan, samples[(y * sub + j) * w].ry - cy))
        })
        .collect();
    // Horizontal pass over every sample row a pixel row reads.
    let rows = (bh - 1) * sub + taps;
    let mut h = vec![Vec4::ZERO; rows * bw];
    for r in 0..rows {
        let line = &samples[r * w..(r + 1) * w];
        for x in 0..bw {
            let mut acc = Vec4::ZERO;
            for (i, &f) in fx[x * taps..(x + 1) * taps].iter().enumerate() {
                // Skipped, not weighted by 0: an infinite sample outside
                // the window must not turn the pixel into NaN.
                if f != 0.0 {
                    let s = &line[x * sub + i];
                    acc += s.c.extend(s.alpha) * f;
                }
            }
            h[r * bw + x] = acc;
        }
    }
    let sum = |f: &[f32]| f.iter().sum::<f32>();
    let mut pixels = Vec::with_capacity(bw * bh);
    for y in 0..bh {
        let wy = &fy[y * taps..(y + 1) * taps];
        let sy = sum(wy);
        for x in 0..bw {
            let mut acc = Vec4::ZERO;
            for (j, &f) in wy.iter().enumerate() {
                if f != 0.0 {
                    acc += h[(y * sub + j) * bw + x] * f;
                }
            }
            let wsum = sum(&fx[x * taps..(x + 1) * taps]) * sy;
            if wsum != 0.0 {
                acc *= 1.0 / wsum;
            }
            pixels.push(acc.to_array());
        }
    }
    pixels
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::filter::Filter;
    use crate::render::trace::NO_ID;

    /// A grid of unjittered samples with pseudo-random colours.
    fn grid(plan: &AaPlan, l: &Layout) -> Vec<GridSample> {
        let sub = plan.sub_pixel_size;
        let rows = (l.bh * sub + 2 * plan.fs + 1) as usize;
        let (sx0, sy0) = (l.x0 * sub - plan.fs, l.y0 * sub - plan.fs);
        let inv = 1.0 / sub as f32;
        let mut seed = 12345u32;
        let mut rnd = move || {
            seed = seed.wrapping_mul(1664525).wrapping_add(1013904223);
            (seed >> 8) as f32 / (1 << 24) as f32
        };
        (0..rows * l.w)
            .map(|k| {
                let (x, y) = ((k % l.w) as i32, (k / l.w) as i32);
                GridSample {
                    rx: ((sx0 + x) as f32 + 0.5) * inv,
                    ry: l.hf - ((sy0 + y) as f32 + 0.5) * inv,
                    qi: 0,
                    c: Vec3::new(rnd(), rnd(), 4.0 * rnd()),
                    alpha: rnd(),
                    inst: NO_ID,
                    shader: NO_ID,
                    n: Vec3::ONE,
                    sampled: true,
                    processed: true,
                }
            })
            .collect()
    }

    #[test]
    fn separable_pass_equals_per_tap_sum() {
        for filter in Filter::ALL {
            for (aa_min, aa_max) in [(0, 0), (0, 2), (-1, 1), (1, 3)] {
                let plan = AaPlan::new(aa_min, aa_max, 1, 0.1, false, filter);
                let sub = plan.sub_pixel_size;
                let l = Layout {
                    x0: 40,
                    y0: 24,
                    bw: 7,
                    bh: 5,
                    hf: 120.0,
                    w: (7 * sub + 2 * plan.fs + 1) as usize,
                };
                let s = grid(&plan, &l);
                let (a, b) = (per_tap(&s, &plan, &l), separable(&s, &plan, &l));
                assert_eq!(a.len(), 35);
                for (p, q) in a.iter().zip(&b) {
                    for k in 0..4 {
                        let tol = 1e-5 * (1.0 + p[k].abs());
                        assert!(
                            (p[k] - q[k]).abs() <= tol,
                            "{filter:?} aa {aa_min} {aa_max}: {p:?} vs {q:?}"
                        );
                    }
                }
            }
        }
    }
}
