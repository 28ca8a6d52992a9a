//! Image-based infinite light (Sunflow's `ibl`): a lat-long environment map around
//! the scene, importance sampled.
//!
//! Mapping (Sunflow's `ImageBasedLight`): a direction with local coordinates (x, y, z) reads the texture
//! at `u = 0.5 − atan2(z, x)/(2π)`, `v = acos(y)/π`, with the texture's convention
//! (v = 0 is the bottom row of the file, smoothstep bilinear filtering). The local
//! frame, measured against Sunflow renders (spherical camera, synthetic maps in
//! png and hdr, two center/up pairs): x = `center`, y = −`up` (made orthogonal to
//! center), z = `up × center`. So `center` reads the middle of the image and `up`
//! its top row, and the azimuth runs left to right as seen from inside.
//!
//! Sampling, matching Sunflow's renders (a locked 48-sample set now gives the
//! same plane brightness to 5 digits): one cell per texel of the (u, v) square, weighted
//! by the luminance of the filtered map at the cell centre times sin(πv) there,
//! plus a small floor so every direction with light has a non-zero pdf. Inside a
//! cell u and v are uniform, so the solid-angle pdf is the cell's density over
//! the Jacobian 2π² sin(πv). Columns (azimuth) are the marginal, rows the
//! conditional. With `lock true` the image is fixed by these exact directions:
//! an earlier scheme (5-point filtered weights, cos-uniform inside a cell) was
//! just as unbiased but its 48-sample set left `light_ibl_locked` 2.7% darker
//! than Sunflow's render of it.
//!
//! `lock true`: [`Ibl::lock`] precomputes `samples` (and `lowsamples`) fixed
//! directions from a Hammersley set (`i/n`, `halton(0, i)`) as Sunflow does, each with
//! the weight `radiance / pdf`; a shading point averages `weight · f · cos` over them.

use crate::render::control::Ticker;
use crate::render::distribution::Distribution2D;
use crate::render::sampler::radical_inverse_base2;
use crate::render::textures::{luminance, Texture};
use crate::render::{Interrupted, RenderControl};
use glam::{Mat3, Vec3};
use std::f32::consts::PI;
use std::sync::Arc;

/// A precomputed light direction of a locked ibl and its Monte Carlo weight.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FixedSample {
    /// Unit world direction toward the environment.
    pub dir: Vec3,
    /// `radiance(dir) / pdf(dir)`: the estimator term before the `1/n` average.
    pub weight: Vec3,
}

/// A built image-based light.
#[derive(Clone, Debug)]
pub struct Ibl {
    texture: Arc<Texture>,
    /// Columns u, v, w: local → world.
    basis: Mat3,
    table: Distribution2D,
    samples: Vec<FixedSample>,
    low_samples: Vec<FixedSample>,
}

impl Ibl {
    /// Build the light for a lat-long `texture` with world `center` and `up`.
    pub fn new(texture: Arc<Texture>, center: Vec3, up: Vec3) -> Ibl {
        let w = center.normalize();
        let u = up.cross(w).normalize();
        let v = w.cross(u);
        // Local axes as Sunflow's renders show them: x = center, y = −up (made
        // orthogonal), z = up × center. Then `center` reads the image centre and `up`
        // the top row of the file (v = 1, since textures are stored bottom-up).
        let basis = Mat3::from_cols(w, -v, u);
        let (nx, ny) = (texture.width(), texture.height());
        let mut weights = vec![0.0f32; nx * ny];
        let mut sum = 0.0f64;
        for x in 0..nx {
            for y in 0..ny {
                let (u, v) = ((x as f32 + 0.5) / nx as f32, (y as f32 + 0.5) / ny as f32);
                let wgt = luminance(texture.lookup(u, v)).max(0.0) * (PI * v).sin();
                weights[x * ny + y] = wgt;
                sum += f64::from(wgt);
            }
        }
        // Floor: 0.1% of the mean weight, scaled by the row's solid angle, so a
        // dark cell next to a bright texel (the filter blends across cells)
        // keeps a pdf. It moves the cdf by at most 0.1%, so the locked sets
        // stay Sunflow's directions.
        let floor = (1e-3 * sum / (nx * ny) as f64) as f32;
        for x in 0..nx {
            for y in 0..ny {
                let v = (y as f32 + 0.5) / ny as f32;
                weights[x * ny + y] += floor * (PI * v).sin();
            }
        }
        let table = Distribution2D::new(&weights, nx, ny);
        Ibl {
            texture,
            basis,
            table,
            samples: Vec::new(),
            low_samples: Vec::new(),
        }
    }

    /// `lock true`: precompute `samples` and `low_samples` fixed directions
    /// (stops once `control` says so: the counts come from the scene).
    pub fn lock(
        mut self,
        samples: usize,
        low_samples: usize,
        control: &RenderControl,
    ) -> Result<Ibl, Interrupted> {
        self.samples = self.fixed_set(samples, control)?;
        self.low_samples = self.fixed_set(low_samples, control)?;
        Ok(self)
    }

    fn fixed_set(
        &self,
        n: usize,
        control: &RenderControl,
    ) -> Result<Vec<FixedSample>, Interrupted> {
        let mut tick = Ticker::new(control);
        let mut set = Vec::new();
        for i in 0..n {
            tick.step()?;
            let u1 = i as f32 / n as f32;
            let u2 = radical_inverse_base2(i as u32) as f32;
            let (dir, radiance, pdf) = self.sample(u1, u2);
            if pdf > 0.0 {
                set.push(FixedSample {
                    dir,
                    weight: radiance / pdf,
                });
            }
        }
        Ok(set)
    }

    /// Whether the light was locked ([`Ibl::lock`]).
    pub fn is_locked(&self) -> bool {
        !self.samples.is_empty() || !self.low_samples.is_empty()
    }

    /// The fixed high-density set (empty when not locked).
    pub fn fixed_samples(&self) -> &[FixedSample] {
        &self.samples
    }

    /// The fixed low-density set used after a diffuse bounce (empty when not locked).
    pub fn fixed_low_samples(&self) -> &[FixedSample] {
        &self.low_samples
    }

    /// Texture coordinates of a world direction.
    #[inline]
    pub fn uv(&self, dir: Vec3) -> (f32, f32) {
        let l = self.basis.transpose() * dir;
        let l = l / l.length();
        let u = 0.5 - l.z.atan2(l.x) / (2.0 * PI);
        let v = l.y.clamp(-1.0, 1.0).acos() / PI;
        (u, v)
    }

    /// Environment radiance along world direction `dir` (camera rays that escape).
    #[inline]
    pub fn radiance(&self, dir: Vec3) -> Vec3 {
        let (u, v) = self.uv(dir);
        self.texture.lookup(u, v)
    }

    /// World direction of texture coordinates (u, v) (inverse of [`Ibl::uv`]).
    #[inline]
    pub fn direction(&self, u: f32, v: f32) -> Vec3 {
        self.direction_cos(u, (PI * v).cos())
    }

    #[inline]
    fn direction_cos(&self, u: f32, cos_phi: f32) -> Vec3 {
        let sin_phi = (1.0 - cos_phi * cos_phi).max(0.0).sqrt();
        let a = 2.0 * PI * u;
        let local = Vec3::new(-sin_phi * a.cos(), cos_phi, sin_phi * a.sin());
        self.basis * local
    }

    /// Importance-sample a direction: (world direction, radiance, solid-angle pdf).
    #[inline]
    pub fn sample(&self, u1: f32, u2: f32) -> (Vec3, Vec3, f32) {
        let (_, _, uv, _) = self.table.sample(u1, u2);
        let dir = self.direction(uv.x, uv.y);
        // The pdf is looked up from the direction (not the sampled cell) so that it
        // equals `pdf(dir)` exactly, also for directions on a cell boundary.
        (dir, self.radiance(dir), self.pdf(dir))
    }

    /// Solid-angle pdf of [`Ibl::sample`] producing world direction `dir`: the
    /// cell's probability spread uniformly over its (u, v) area, divided by
    /// the lat-long Jacobian dω = 2π² sin(πv) du dv.
    #[inline]
    pub fn pdf(&self, dir: Vec3) -> f32 {
        let (u, v) = self.uv(dir);
        let (nx, ny) = (self.table.nx(), self.table.ny());
        let x = ((u.rem_euclid(1.0) * nx as f32) as usize).min(nx - 1);
        let y = ((v * ny as f32) as usize).min(ny - 1);
        let jacobian = 2.0 * PI * PI * (PI * v).sin().max(1e-7);
        self.table.pmf(x, y) * (nx * ny) as f32 / jacobian
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::sampler::halton;

    /// A 16×8 map: dim gradient, one very bright texel, one black row.
    fn test_map() -> Arc<Texture> {
        let (w, h) = (16, 8);
        let mut t = Vec::with_capacity(w * h);
        for y in 0..h {
            for x in 0..w {
                let c = if (x, y) == (5, 6) {
                    Vec3::new(40.0, 30.0, 20.0)
                } else if y == 2 {
                    Vec3::ZERO
                } else {
                    Vec3::new(0.1 + 0.05 * x as f32, 0.2, 0.1 + 0.1 * y as f32)
                };
                t.push(c);
            }
        }
        Arc::new(Texture::from_texels(w, h, t))
    }

    fn integrate_sphere(n_t: usize, n_p: usize, mut f: impl FnMut(Vec3) -> f32) -> f64 {
        let mut sum = 0.0f64;
        for i in 0..n_t {
            let c = -1.0 + 2.0 * (i as f32 + 0.5) / n_t as f32;
            let s = (1.0 - c * c).sqrt();
            for j in 0..n_p {
                let p = 2.0 * PI * (j as f32 + 0.5) / n_p as f32;
                sum += f64::from(f(Vec3::new(s * p.cos(), s * p.sin(), c)));
            }
        }
        sum * 4.0 * std::f64::consts::PI / (n_t * n_p) as f64
    }

    #[test]
    fn mapping_follows_sunflow_formula() {
        let ibl = Ibl::new(test_map(), Vec3::new(0.0, -1.0, 0.0), Vec3::Z);
        // center -> middle of the image, up -> top row (v = 1), down -> bottom row
        let (u, v) = ibl.uv(Vec3::new(0.0, -1.0, 0.0));
        assert!((u - 0.5).abs() < 1e-6 && (v - 0.5).abs() < 1e-6, "{u} {v}");
        assert!((ibl.uv(Vec3::Z).1 - 1.0).abs() < 1e-6);
        assert!(ibl.uv(-Vec3::Z).1.abs() < 1e-6);
        // local z = up × center = +x world: u = 0.5 - atan2(1, 0)/2π = 0.25
        let (u, v) = ibl.uv(Vec3::X);
        assert!((u - 0.25).abs() < 1e-6 && (v - 0.5).abs() < 1e-6, "{u} {v}");
        for &(u, v) in &[(0.1, 0.3), (0.6, 0.9), (0.95, 0.05), (0.3, 0.5)] {
            let d = ibl.direction(u, v);
            assert!((d.length() - 1.0).abs() < 1e-5);
            let (u2, v2) = ibl.uv(d);
            assert!(
                (u2.rem_euclid(1.0) - u).abs() < 1e-4 && (v2 - v).abs() < 1e-4,
                "{u} {v}"
            );
            assert_eq!(ibl.radiance(d), ibl.texture.lookup(u2, v2));
        }
    }

    #[test]
    #[allow(clippy::approx_constant)] // measured values, not constants
    fn matches_sunflow_pixels() {
        // Sunflow rendering `ibl image uv.png center 1 0 0.3 up 0 1 0` through a
        // spherical camera (128x64, .hdr, values corrected for its RGBE encoder).
        // uv.png is 64x32, file pixel (x, row) = (255x/63, 255row/31, 200) in sRGB.
        let (w, h) = (64usize, 32usize);
        let lut = crate::render::textures::srgb8_lut();
        let mut t = Vec::with_capacity(w * h);
        for y in 0..h {
            let row = h - 1 - y; // texels are stored bottom row first
            for x in 0..w {
                let r = 255 * x / 63;
                let g = 255 * row / 31;
                t.push(Vec3::new(lut[r], lut[g], lut[200]));
            }
        }
        let ibl = Ibl::new(
            Arc::new(Texture::from_texels(w, h, t)),
            Vec3::new(1.0, 0.0, 0.3),
            Vec3::Y,
        );
        let cases = [
            ((-0.30232, 0.08366, 0.94953), (0.5235, 0.1941, 0.5784)),
            ((0.15461, 0.27293, 0.94953), (0.4176, 0.1431, 0.5784)),
            ((0.22718, -0.21630, 0.94953), (0.4020, 0.2882, 0.5784)),
            ((-0.91513, 0.25325, 0.31368), (0.7863, 0.1431, 0.5784)),
            ((0.68769, -0.65474, 0.31368), (0.2333, 0.4843, 0.5784)),
            ((0.40299, 0.71137, -0.57581), (0.0686, 0.0490, 0.5784)),
        ];
        for (d, r) in cases {
            let got = ibl.radiance(Vec3::from(d).normalize());
            assert!(
                (got - Vec3::from(r)).abs().max_element() < 0.008,
                "{d:?}: {got} vs {r:?}"
            );
        }
    }

    #[test]
    fn pdf_integrates_to_one_and_matches_samples() {
        for (center, up) in [(Vec3::Z, Vec3::Y), (Vec3::new(0.3, -1.0, 0.2), Vec3::Z)] {
            let ibl = Ibl::new(test_map(), center, up);
            // The pdf grows like 1/sin θ toward the poles (uniform v inside a
            // cell), which the uniform-in-cos quadrature resolves to ~0.5%.
            let total = integrate_sphere(512, 1024, |d| ibl.pdf(d));
            assert!((total - 1.0).abs() < 1e-2, "∫pdf = {total}");
            let n = 16384;
            let mut est = Vec3::ZERO;
            for i in 0..n {
                let (d, l, pdf) = ibl.sample(halton(0, i) as f32, halton(1, i) as f32);
                assert!((d.length() - 1.0).abs() < 1e-4);
                assert!(pdf > 0.0);
                assert!(
                    (ibl.pdf(d) - pdf).abs() <= 2e-3 * pdf,
                    "{} vs {pdf}",
                    ibl.pdf(d)
                );
                assert!((l - ibl.radiance(d)).abs().max_element() < 1e-5);
                est += l / pdf;
            }
            est /= n as f32;
            let mut exact = Vec3::ZERO;
            for k in 0..3 {
                exact[k] = integrate_sphere(512, 1024, |d| ibl.radiance(d)[k]) as f32;
            }
            let err = ((est - exact).abs() / exact).max_element();
            assert!(err < 0.01, "{est} vs {exact}");
        }
    }

    #[test]
    fn bright_texel_gets_sampled_most() {
        let ibl = Ibl::new(test_map(), Vec3::Z, Vec3::Y);
        // texel (5, 6) sits at u = 5/15, v = 6/7 in lookup coordinates
        let hot = ibl.direction(5.0 / 15.0, 6.0 / 7.0);
        let cold = ibl.direction(12.0 / 15.0, 3.0 / 7.0);
        assert!(ibl.pdf(hot) > 20.0 * ibl.pdf(cold));
        // the black row still has a (floor) pdf where filtering leaks light into it
        let dark = ibl.direction(0.4, 2.0 / 7.0 + 0.01);
        assert!(ibl.pdf(dark) > 0.0);
    }

    #[test]
    fn locked_sets_are_fixed_and_unbiased() {
        let never = RenderControl::never();
        let ibl = Ibl::new(test_map(), Vec3::Z, Vec3::Y)
            .lock(4096, 16, never)
            .unwrap();
        assert!(ibl.is_locked());
        assert_eq!(ibl.fixed_samples().len(), 4096);
        assert_eq!(ibl.fixed_low_samples().len(), 16);
        let again = Ibl::new(test_map(), Vec3::Z, Vec3::Y)
            .lock(4096, 16, never)
            .unwrap();
        assert_eq!(ibl.fixed_samples(), again.fixed_samples());
        // irradiance on an upward-facing surface: fixed-set estimate vs numeric
        let n = Vec3::Y;
        let est: Vec3 = ibl
            .fixed_samples()
            .iter()
            .map(|s| s.weight * s.dir.dot(n).max(0.0))
            .sum::<Vec3>()
            / 4096.0;
        let mut exact = Vec3::ZERO;
        for k in 0..3 {
            exact[k] =
                integrate_sphere(256, 512, |d| ibl.radiance(d)[k] * d.dot(n).max(0.0)) as f32;
        }
        let err = ((est - exact).abs() / exact).max_element();
        assert!(err < 0.02, "{est} vs {exact}");
        assert!(!Ibl::new(test_map(), Vec3::Z, Vec3::Y).is_locked());
    }
}
