//! Sunflow's bucket renderer (`BucketRenderer`): a sub-pixel sample grid per bucket with a
//! filter border, adaptive refinement by contrast, bilinear fill of the
//! samples it skips, then reconstruction filtering into pixels.
pub mod order;
mod reconstruct;
mod simple;

use super::data::{AaPlan, RenderData};
use super::math::{has_contrast, Rgb};
use super::sampler;
use super::trace::{Ctx, EyeSample, NO_ID, PRIMARY_TILE};
use super::{BucketRect, Interrupted, RenderControl, Tile};
use glam::Vec3;

#[derive(Clone, Copy)]
struct GridSample {
    rx: f32,
    ry: f32,
    qi: u32,
    c: Rgb,
    alpha: f32,
    inst: u32,
    shader: u32,
    n: Vec3,
    sampled: bool,
    processed: bool,
}

impl GridSample {
    /// Sunflow's `ImageSample.isDifferent`: another object or shader, colour
    /// or alpha contrast, or normals more than ~25° apart. Samples without a
    /// normal (misses, the background, averages of several rays) keep
    /// Sunflow's initial (1, 1, 1), so among themselves only contrast counts.
    fn differs(&self, o: &GridSample, thresh: f32) -> bool {
        self.inst != o.inst
            || self.shader != o.shader
            || has_contrast(self.c, o.c, thresh)
            || (self.alpha - o.alpha).abs() / (self.alpha + o.alpha) > thresh
            || self.n.dot(o.n) < 0.9
    }
}

struct Grid<'a, 'b> {
    s: Vec<GridSample>,
    w: usize,
    plan: &'a AaPlan,
    ctx: &'a mut Ctx<'b>,
}

impl Grid<'_, '_> {
    fn compute(&mut self, idx: usize) {
        let g = self.s[idx];
        let n = self.plan.samples;
        if n > 1 {
            let mut c = Vec3::ZERO;
            let mut a = 0.0;
            for k in 0..n {
                if self.ctx.interrupted() {
                    break;
                }
                let cs = sampler::camera_sample(g.qi, k, n);
                let e = self
                    .ctx
                    .eye(g.rx, g.ry, (cs.lens_u, cs.lens_v), cs.time, cs.instance);
                c += e.color;
                a += e.alpha;
            }
            let inv = 1.0 / n as f32;
            let s = &mut self.s[idx];
            s.c = c * inv;
            s.alpha = a * inv;
            s.inst = NO_ID;
            s.shader = NO_ID;
        } else {
            let cs = sampler::camera_sample(g.qi, 0, 1);
            let e: EyeSample = self
                .ctx
                .eye(g.rx, g.ry, (cs.lens_u, cs.lens_v), cs.time, g.qi);
            let s = &mut self.s[idx];
            s.c = e.color;
            s.alpha = e.alpha;
            s.inst = e.inst;
            s.shader = e.shader;
            if let Some(n) = e.normal {
                s.n = n;
            }
        }
        let s = &mut self.s[idx];
        s.sampled = true;
        s.processed = true;
    }

    fn refine(&mut self, x: usize, y: usize, step: usize, thresh: f32) {
        let w = self.w;
        let i00 = x + y * w;
        let i10 = i00 + step;
        let i01 = i00 + step * w;
        let i11 = i01 + step;
        for i in [i00, i01, i10, i11] {
            if !self.s[i].sampled {
                self.compute(i);
            }
        }
        if step > self.plan.min_step as usize {
            let (s00, s01, s10, s11) = (self.s[i00], self.s[i01], self.s[i10], self.s[i11]);
            if s00.differs(&s01, thresh)
                || s00.differs(&s10, thresh)
                || s00.differs(&s11, thresh)
                || s01.differs(&s11, thresh)
                || s10.differs(&s11, thresh)
                || s01.differs(&s10, thresh)
            {
                let h = step / 2;
                let t = thresh * 2.0;
                self.refine(x, y, h, t);
                self.refine(x + h, y, h, t);
                self.refine(x, y + h, h, t);
                self.refine(x + h, y + h, h, t);
                return;
            }
        }
        // Fill the block's untouched samples bilinearly from its corners.
        let (s00, s01, s10, s11) = (self.s[i00], self.s[i01], self.s[i10], self.s[i11]);
        let ds = 1.0 / step as f32;
        for i in 0..=step {
            for j in 0..=step {
                let k = x + i + (y + j) * w;
                if !self.s[k].processed {
                    let dx = i as f32 * ds;
                    let dy = j as f32 * ds;
                    let k00 = (1.0 - dx) * (1.0 - dy);
                    let k01 = (1.0 - dx) * dy;
                    let k10 = dx * (1.0 - dy);
                    let k11 = dx * dy;
                    let s = &mut self.s[k];
                    s.c = s00.c * k00 + s01.c * k01 + s10.c * k10 + s11.c * k11;
                    s.alpha = s00.alpha * k00 + s01.alpha * k01 + s10.alpha * k10 + s11.alpha * k11;
                    s.processed = true;
                }
            }
        }
    }
}

/// Render one bucket: pure function of the scene and the rectangle.
pub fn render_bucket(
    rd: &RenderData,
    rect: BucketRect,
    control: &RenderControl,
) -> Result<Tile, Interrupted> {
    use crate::scene::Sampler;
    let mut ctx = Ctx::with_control(rd, control);
    ctx.check_now()?;
    match rd.aa.sampler {
        Sampler::Bucket => {}
        Sampler::Fast | Sampler::Ipr => return simple::render_corner(ctx, rect),
        Sampler::Multipass => return simple::render_multipass(ctx, rect),
    }
    let plan = &rd.aa;
    let sub = plan.sub_pixel_size;
    let fs = plan.fs;
    let (x0, y0) = (rect.x0 as i32, rect.y0 as i32);
    let (bw, bh) = (rect.width as i32, rect.height as i32);
    let sx0 = x0 * sub - fs;
    let sy0 = y0 * sub - fs;
    let ms = plan.max_step;
    let mut sbw = bw * sub + fs * 2;
    let mut sbh = bh * sub + fs * 2;
    sbw = (sbw + ms - 1) / ms * ms;
    sbh = (sbh + ms - 1) / ms * ms;
    if ms > 1 {
        sbw += 1;
        sbh += 1;
    }
    let inv_sub = 1.0 / sub as f32;
    let hf = rd.height as f32;
    let mut s = Vec::with_capacity((sbw * sbh) as usize);
    for y in 0..sbh {
        for x in 0..sbw {
            let (sx, sy) = (sx0 + x, sy0 + y);
            let sp = sampler::subpixel_sample(sx, sy, plan.sigma_order, plan.jitter);
            s.push(GridSample {
                rx: (sx as f32 + sp.dx) * inv_sub,
                ry: hf - (sy as f32 + sp.dy) * inv_sub,
                qi: sp.instance,
                c: Vec3::ZERO,
                alpha: 0.0,
                inst: NO_ID,
                shader: NO_ID,
                n: Vec3::ONE,
                sampled: false,
                processed: false,
            });
        }
    }
    let mut grid = Grid {
        s,
        w: sbw as usize,
        plan,
        ctx: &mut ctx,
    };
    // Blocks go tile by tile (about PRIMARY_TILE pixels square) so that
    // consecutive camera rays share their tile's bundle. Every block's
    // result depends only on its own corners, so the order does not change
    // the image.
    let msu = ms as usize;
    let tile = msu * ((PRIMARY_TILE as usize * sub as usize) / msu).max(1);
    let (gw, gh) = (sbw as usize, sbh as usize);
    for ty in (0..gh).step_by(tile) {
        for tx in (0..gw).step_by(tile) {
            grid.ctx.check_now()?;
            // The tile's samples (corners included, jitter up to one
            // sub-pixel) lie in this raster rectangle.
            let (tx1, ty1) = ((tx + tile + 1) as i32, (ty + tile + 1) as i32);
            grid.ctx.bundle_eye_rays([
                (sx0 + tx as i32) as f32 * inv_sub,
                hf - (sy0 + ty1) as f32 * inv_sub,
                (sx0 + tx1) as f32 * inv_sub,
                hf - (sy0 + ty as i32) as f32 * inv_sub,
            ]);
            let mut x = tx;
            while x < tx + tile && x + 1 < gw {
                let mut y = ty;
                while y < ty + tile && y + 1 < gh {
                    grid.refine(x, y, msu, plan.thresh);
                    y += msu;
                }
                x += msu;
            }
        }
    }
    let layout = reconstruct::Layout {
        x0,
        y0,
        bw,
        bh,
        hf,
        w: grid.w,
    };
    // Samples shaded after a stop are partial: never a tile.
    grid.ctx.result()?;
    let pixels = reconstruct::pixels(&grid.s, plan, &layout);
    Ok(Tile {
        rect,
        pixels,
        stats: ctx.stats,
    })
}
