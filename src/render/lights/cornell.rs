//! The built-in Cornell box (0.07.3 `light { type cornellbox }`): a Z-up box
//! open at y-min whose diffuse walls are coloured and whose ceiling emits
//! downward over its middle third in x and y.
use crate::render::math::{Ray, Rgb};
use crate::render::state::{LightSample, ShadingState};
use crate::render::trace::Ctx;
use glam::Vec3;

pub struct CornellBox {
    pub lo: Vec3,
    pub hi: Vec3,
    /// left (x-min), right (x-max), back (y-max), bottom (z-min), top (z-max).
    pub left: Rgb,
    pub right: Rgb,
    pub back: Rgb,
    pub bottom: Rgb,
    pub top: Rgb,
    pub radiance: Rgb,
    pub samples: u32,
    lx: (f32, f32),
    ly: (f32, f32),
    area: f32,
}

impl CornellBox {
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        c0: Vec3,
        c1: Vec3,
        left: Rgb,
        right: Rgb,
        top: Rgb,
        bottom: Rgb,
        back: Rgb,
        radiance: Rgb,
        samples: u32,
    ) -> CornellBox {
        let (lo, hi) = (c0.min(c1), c0.max(c1));
        let lx = ((2.0 * lo.x + hi.x) / 3.0, (lo.x + 2.0 * hi.x) / 3.0);
        let ly = ((2.0 * lo.y + hi.y) / 3.0, (lo.y + 2.0 * hi.y) / 3.0);
        CornellBox {
            lo,
            hi,
            left,
            right,
            back,
            bottom,
            top,
            radiance,
            samples,
            lx,
            ly,
            area: (lx.1 - lx.0) * (ly.1 - ly.0),
        }
    }

    /// The emitting part of the ceiling: (x range, y range).
    pub fn light_rect(&self) -> ((f32, f32), (f32, f32)) {
        (self.lx, self.ly)
    }

    pub fn radiance(&self, st: &mut ShadingState, ctx: &mut Ctx) -> Rgb {
        let kd = match st.hit.prim {
            0 => self.left,
            1 => self.right,
            3 => self.back,
            4 => self.bottom,
            _ => {
                let p = st.ray.at(st.hit.t);
                if p.x >= self.lx.0
                    && p.x < self.lx.1
                    && p.y >= self.ly.0
                    && p.y < self.ly.1
                    && st.ray.d.z > 0.0
                {
                    return if st.include_lights {
                        self.radiance
                    } else {
                        Vec3::ZERO
                    };
                }
                self.top
            }
        };
        st.faceforward();
        st.init_light_samples(ctx);
        st.diffuse(ctx, kd)
    }

    pub fn sample(&self, st: &ShadingState, ctx: &mut Ctx) {
        let p = st.p;
        let inside = p.cmpge(self.lo).all() && p.cmple(self.hi).all();
        if !inside || p.z >= self.hi.z {
            return;
        }
        let n = if st.diffuse_depth > 0 {
            1
        } else {
            self.samples
        };
        let a = self.area / n as f32;
        for i in 0..n {
            if ctx.interrupted() {
                break;
            }
            let rx = st.random(i, 0, n) as f32;
            let ry = st.random(i, 1, n) as f32;
            let q = Vec3::new(
                self.lx.0 * (1.0 - rx) + self.lx.1 * rx,
                self.ly.0 * (1.0 - ry) + self.ly.1 * ry,
                self.hi.z - 0.001,
            );
            let ray = Ray::between(p, q);
            if ray.d.dot(st.n) <= 0.0 {
                return;
            }
            let cos_ny = ray.d.z;
            if cos_ny > 0.0 {
                let g = cos_ny / (ray.tmax * ray.tmax);
                let c = self.radiance * (g * a);
                let tr = ctx.transmission(&ray);
                if tr != Vec3::ZERO {
                    ctx.samples.push(LightSample {
                        dir: ray.d,
                        diffuse: c * tr,
                        specular: c * tr,
                    });
                }
            }
        }
    }
}
