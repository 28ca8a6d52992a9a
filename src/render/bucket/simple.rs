//! The non-bucket samplers of `image { sampler … }` (Sunflow's `SimpleRenderer` and `ProgressiveRenderer`), rendered
//! per bucket so the farm can split them like the bucket sampler:
//!
//! - `fast` and `ipr`: one camera ray per pixel at the integer raster
//!   position (x, H − 1 − y), i.e. the pixel corner, no anti-aliasing and no
//!   reconstruction filter. `ipr` only differs in showing coarse blocks
//!   first while it refines; its finished picture is this one.
//! - `multipass`: `aa.samples` rays per pixel at positions within ±2 px of
//!   the pixel centre whose offsets follow the cubic B-spline (stochastic
//!   filtering), averaged with equal weights; no reconstruction filter.
//!
//! Every pixel depends only on its own coordinates, so a bucket's pixels are
//! the same whichever bucket or worker renders them.
use super::super::sampler::{self, halton, mod1};
use super::super::trace::Ctx;
use super::super::{BucketRect, Interrupted, Tile};
use glam::Vec3;

/// QMC instance of pixel (x, y): its cell in a 2^13 sigma-scrambled grid,
/// as the bucket sampler numbers sub-pixels without supersampling.
fn pixel_instance(x: i32, y: i32) -> u32 {
    sampler::subpixel_sample(x, y, sampler::sigma_order(0), false).instance
}

/// `fast` / `ipr`: one ray per pixel at its corner.
pub fn render_corner(mut ctx: Ctx, rect: BucketRect) -> Result<Tile, Interrupted> {
    let rd = ctx.rd;
    let mut pixels = Vec::with_capacity(rect.pixel_count());
    let h = rd.height as i32;
    for y in rect.y0 as i32..(rect.y0 + rect.height) as i32 {
        ctx.check_now()?;
        for x in rect.x0 as i32..(rect.x0 + rect.width) as i32 {
            let qi = pixel_instance(x, y);
            let cs = sampler::camera_sample(qi, 0, 1);
            let e = ctx.eye(
                x as f32,
                (h - 1 - y) as f32,
                (cs.lens_u, cs.lens_v),
                cs.time,
                qi,
            );
            pixels.push([e.color.x, e.color.y, e.color.z, e.alpha]);
        }
    }
    ctx.result()?;
    Ok(Tile {
        rect,
        pixels,
        stats: ctx.stats,
    })
}

/// Inverse CDF of the cubic B-spline on [−2, 2]: maps a uniform `u` in
/// [0, 1) to an offset distributed like the B-spline filter.
pub fn bspline_warp(u: f64) -> f64 {
    if u < 0.5 {
        return -bspline_warp(1.0 - u);
    }
    // F(t) = 1 − (2 − t)⁴/24 on [1, 2].
    if u >= 23.0 / 24.0 {
        return 2.0 - (24.0 * (1.0 - u)).max(0.0).powf(0.25);
    }
    // F(t) = 1/2 + (4t − 2t³ + 3t⁴/4)/6 on [0, 1], increasing: bisect.
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    for _ in 0..40 {
        let t = 0.5 * (lo + hi);
        let f = 0.5 + (4.0 * t - 2.0 * t * t * t + 0.75 * t * t * t * t) / 6.0;
        if f < u {
            lo = t;
        } else {
            hi = t;
        }
    }
    0.5 * (lo + hi)
}

/// `multipass`: `aa.samples` B-spline-distributed rays per pixel.
pub fn render_multipass(mut ctx: Ctx, rect: BucketRect) -> Result<Tile, Interrupted> {
    let rd = ctx.rd;
    let n = rd.aa.samples.max(1);
    let inv = 1.0 / n as f32;
    let hf = rd.height as f32;
    let mut pixels = Vec::with_capacity(rect.pixel_count());
    for y in rect.y0 as i32..(rect.y0 + rect.height) as i32 {
        ctx.check_now()?;
        for x in rect.x0 as i32..(rect.x0 + rect.width) as i32 {
            let qi = pixel_instance(x, y);
            // A per-pixel rotation of one shared 2-D Halton set keeps the
            // set stratified and decorrelates neighbouring pixels.
            let (ox, oy) = (halton(4, qi), halton(5, qi));
            let mut c = Vec3::ZERO;
            let mut a = 0.0;
            for k in 0..n {
                if ctx.interrupted() {
                    break;
                }
                let dx = bspline_warp(mod1(halton(0, k) + ox)) as f32;
                let dy = bspline_warp(mod1(halton(1, k) + oy)) as f32;
                let cs = sampler::camera_sample(qi, k, n);
                let e = ctx.eye(
                    x as f32 + 0.5 + dx,
                    hf - (y as f32 + 0.5) - dy,
                    (cs.lens_u, cs.lens_v),
                    cs.time,
                    cs.instance,
                );
                c += e.color;
                a += e.alpha;
            }
            c *= inv;
            pixels.push([c.x, c.y, c.z, a * inv]);
        }
    }
    ctx.result()?;
    Ok(Tile {
        rect,
        pixels,
        stats: ctx.stats,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bspline_warp_inverts_the_cdf() {
        // Mean 0, variance of the cubic B-spline (sum of four uniform
        // [−½, ½] variables) = 4/12, support [−2, 2].
        let n = 20000;
        let (mut m, mut v) = (0.0, 0.0);
        for i in 0..n {
            let t = bspline_warp((i as f64 + 0.5) / n as f64);
            assert!((-2.0..=2.0).contains(&t));
            m += t;
            v += t * t;
        }
        m /= n as f64;
        v /= n as f64;
        assert!(m.abs() < 1e-9, "{m}");
        assert!((v - 1.0 / 3.0).abs() < 1e-4, "{v}");
        assert!(bspline_warp(0.5).abs() < 1e-9);
        assert!((bspline_warp(1.0 - 1.0 / 24.0) - 1.0).abs() < 1e-6);
    }
}
