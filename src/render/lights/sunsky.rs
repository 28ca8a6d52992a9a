//! Preetham–Shirley–Smits daylight ("A Practical Analytic Model for Daylight",
//! SIGGRAPH 1999) as Sunflow's `sunsky` light uses it.
//!
//! Frame: `w = up`, `u = east × up`, `v = w × u` (Sunflow's `makeFromWV(up, east)`);
//! the sky depends only on the zenith angle θ and the angle γ to the sun.
//!
//! Sky: zenith luminance `Yz = ((4.0453 T − 4.9710) tan χ − 0.2155 T + 2.4192)` kcd/m²
//! with `χ = (4/9 − T/120)(π − 2θs)`, zenith chromaticity from the paper's cubic
//! fits, Perez distribution `F(θ, γ) / F(0, θs)` for Y, x and y. The sky colour is
//! `xyY → XYZ → linear sRGB` with `Y` in cd/m² scaled by **1e-4** (Sunflow's
//! constant: 1 unit of radiance per 10 000 cd/m²). Sunflow goes through the CIE
//! daylight basis spectrum for the chromaticity; converting xy directly is the same
//! colour up to the rounding of the CIE M1/M2 fits.
//!
//! Sun: the extraterrestrial solar spectrum (380–750 nm) attenuated by Rayleigh,
//! aerosol (Ångström α = 1.3, β = 0.04608 T − 0.04586), ozone (l = 0.35 cm), mixed
//! gases and water vapour (w = 2 cm) along the relative optical mass
//! `m = 1/(cos θs + 0.15 (93.885° − θs)^−1.253)`, integrated against the CIE 1931
//! observer on a 5 nm grid, scaled by **1e-4**, converted to linear sRGB. The sun is a
//! delta direction (not visible to camera rays, as in Sunflow) and is black below
//! the horizon.
//!
//! Ground: below the horizon (local z < 0) the sky returns `ground.color` (default
//! black), or with `ground.extendsky` the sky with z clamped to 0.001.
//!
//! Sampling: a piecewise-constant table over the whole sphere (128 azimuth × 64
//! polar cells, uniform in cos θ inside a cell so the pdf is constant per cell),
//! weighted by luminance × solid angle.

use crate::render::distribution::Distribution2D;
use glam::{Mat3, Vec3};
use std::f64::consts::PI;

/// Extraterrestrial solar spectral radiance, 380–750 nm in 10 nm steps (Preetham Table 2).
const SOLAR: [f64; 38] = [
    165.5, 162.3, 211.2, 258.8, 258.2, 242.3, 267.6, 296.6, 305.4, 300.6, 306.6, 288.3, 287.1,
    278.2, 271.0, 272.3, 263.6, 255.0, 250.6, 253.1, 253.5, 251.3, 246.3, 241.7, 236.8, 232.1,
    228.2, 223.4, 219.7, 215.3, 211.0, 207.3, 202.4, 198.7, 194.3, 190.7, 186.3, 182.6,
];

/// Ozone absorption coefficient k_o (1/cm) at the given wavelengths (nm).
const OZONE_NM: [f64; 64] = [
    300.0, 305.0, 310.0, 315.0, 320.0, 325.0, 330.0, 335.0, 340.0, 345.0, 350.0, 355.0, 445.0,
    450.0, 455.0, 460.0, 465.0, 470.0, 475.0, 480.0, 485.0, 490.0, 495.0, 500.0, 505.0, 510.0,
    515.0, 520.0, 525.0, 530.0, 535.0, 540.0, 545.0, 550.0, 555.0, 560.0, 565.0, 570.0, 575.0,
    580.0, 585.0, 590.0, 595.0, 600.0, 605.0, 610.0, 620.0, 630.0, 640.0, 650.0, 660.0, 670.0,
    680.0, 690.0, 700.0, 710.0, 720.0, 730.0, 740.0, 750.0, 760.0, 770.0, 780.0, 790.0,
];
const OZONE_K: [f64; 64] = [
    10.0, 4.8, 2.7, 1.35, 0.8, 0.38, 0.16, 0.075, 0.04, 0.019, 0.007, 0.0, 0.003, 0.003, 0.004,
    0.006, 0.008, 0.009, 0.012, 0.014, 0.017, 0.021, 0.025, 0.03, 0.035, 0.04, 0.045, 0.048, 0.057,
    0.063, 0.07, 0.075, 0.08, 0.085, 0.095, 0.103, 0.11, 0.12, 0.122, 0.12, 0.118, 0.115, 0.12,
    0.125, 0.13, 0.12, 0.105, 0.09, 0.079, 0.067, 0.057, 0.048, 0.036, 0.028, 0.023, 0.018, 0.014,
    0.011, 0.01, 0.009, 0.007, 0.004, 0.0, 0.0,
];

/// Uniformly mixed gases absorption k_g (only the 760 nm oxygen band).
const GAS_NM: [f64; 4] = [759.0, 760.0, 770.0, 771.0];
const GAS_K: [f64; 4] = [0.0, 3.0, 0.21, 0.0];

/// Water vapour absorption k_wa.
const WATER_NM: [f64; 13] = [
    689.0, 690.0, 700.0, 710.0, 720.0, 730.0, 740.0, 750.0, 760.0, 770.0, 780.0, 790.0, 800.0,
];
const WATER_K: [f64; 13] = [
    0.0, 0.016, 0.024, 0.0125, 1.0, 0.87, 0.061, 0.001, 1e-5, 1e-5, 6e-4, 0.0175, 0.036,
];

/// Sunflow's radiance scale for both sun (spectral integral) and sky (cd/m²).
pub const RADIANCE_SCALE: f64 = 1e-4;

/// Azimuth cells of the sampling table.
pub const TABLE_PHI: usize = 128;
/// Polar cells of the sampling table (over the whole sphere, 0..π).
pub const TABLE_THETA: usize = 64;

/// What the sky shows below the horizon.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Ground {
    /// A constant colour (Sunflow's default is black).
    Color(Vec3),
    /// The horizon sky colour (local z clamped to 0.001).
    ExtendSky,
}

/// A built sun-and-sky light.
#[derive(Clone, Debug)]
pub struct SunSky {
    /// Columns u, v, w (w = up): local → world.
    basis: Mat3,
    sun_world: Vec3,
    sun_local: Vec3,
    sun_radiance: Vec3,
    ground: Ground,
    perez_y: [f64; 5],
    perez_x: [f64; 5],
    perez_yy: [f64; 5],
    /// zenith / F(0, θs) per channel (x, y chromaticity, luminance): the
    /// direction-independent part of the Perez formula, computed once.
    perez_scale: [f64; 3],
    table: Distribution2D,
    /// cos θ at the TABLE_THETA + 1 row boundaries.
    row_cos: Vec<f32>,
}

/// Linear interpolation in a table of (x, y) knots, clamped to the end values.
fn interp(xs: &[f64], ys: &[f64], x: f64) -> f64 {
    if x <= xs[0] {
        return ys[0];
    }
    let last = xs.len() - 1;
    if x >= xs[last] {
        return ys[last];
    }
    let i = xs.partition_point(|&k| k <= x) - 1;
    let t = (x - xs[i]) / (xs[i + 1] - xs[i]);
    ys[i] + t * (ys[i + 1] - ys[i])
}

/// CIE 1931 2° colour matching functions, multi-lobe Gaussian fit of Wyman, Sloan
/// and Shirley (JCGT 2013); within about 1% of the tabulated observer.
pub fn cie_xyz(lambda: f64) -> [f64; 3] {
    fn g(l: f64, mu: f64, s1: f64, s2: f64) -> f64 {
        let t = (l - mu) / if l < mu { s1 } else { s2 };
        (-0.5 * t * t).exp()
    }
    [
        1.056 * g(lambda, 599.8, 37.9, 31.0) + 0.362 * g(lambda, 442.0, 16.0, 26.7)
            - 0.065 * g(lambda, 501.1, 20.4, 26.2),
        0.821 * g(lambda, 568.8, 46.9, 40.5) + 0.286 * g(lambda, 530.9, 16.3, 31.1),
        1.217 * g(lambda, 437.0, 11.8, 36.0) + 0.681 * g(lambda, 459.0, 26.0, 13.8),
    ]
}

/// XYZ → linear sRGB (Rec. 709 primaries, D65 white 0.3127/0.3290), derived from
/// the chromaticities the same way Sunflow's `RGBSpace` does.
pub fn xyz_to_srgb_matrix() -> Mat3 {
    let xyz = |x: f64, y: f64| [x / y, 1.0, (1.0 - x - y) / y];
    let (r, g, b, w) = (
        xyz(0.64, 0.33),
        xyz(0.30, 0.60),
        xyz(0.15, 0.06),
        xyz(0.3127, 0.3290),
    );
    let prim = glam::DMat3::from_cols(r.into(), g.into(), b.into());
    let s = prim.inverse() * glam::DVec3::from(w);
    let rgb_to_xyz =
        glam::DMat3::from_cols(prim.x_axis * s.x, prim.y_axis * s.y, prim.z_axis * s.z);
    rgb_to_xyz.inverse().as_mat3()
}

/// Sunflow's `Color.constrainRGB`: shift all channels up so none is negative.
fn constrain_rgb(c: Vec3) -> Vec3 {
    let m = c.min_element();
    if m < 0.0 {
        c - Vec3::splat(m)
    } else {
        c
    }
}

/// Spectral radiance of the sun at zenith angle `theta` through a turbidity-`t`
/// atmosphere, on the 5 nm grid 380..=750 nm (zero outside, as Sunflow's curve).
fn attenuated_sun(theta: f64, t: f64, lambda: f64) -> f64 {
    let beta = 0.046_083_658_220_50 * t - 0.045_860_259_285_22;
    let alpha = 1.3;
    let ozone_l = 0.35;
    let water_w = 2.0;
    // Relative optical mass (Kasten's formula with θ in radians: 93.885° = 1.6386).
    let m = 1.0 / (theta.cos() + 0.000_940 * (1.6386 - theta).powf(-1.253));
    let lum = lambda / 1000.0;
    let tau_r = (-m * 0.008_735 * lum.powf(-4.08)).exp();
    let tau_a = (-m * beta * lum.powf(-alpha)).exp();
    let tau_o = (-m * interp(&OZONE_NM, &OZONE_K, lambda) * ozone_l).exp();
    let kg = interp(&GAS_NM, &GAS_K, lambda);
    let tau_g = (-1.41 * kg * m / (1.0 + 118.93 * kg * m).powf(0.45)).exp();
    let kwa = interp(&WATER_NM, &WATER_K, lambda);
    let tau_wa = (-0.2385 * kwa * water_w * m / (1.0 + 20.07 * kwa * water_w * m).powf(0.45)).exp();
    let solar = {
        let x = (lambda - 380.0) / 10.0;
        if !(0.0..=37.0).contains(&x) {
            0.0
        } else {
            let i = (x as usize).min(36);
            let f = x - i as f64;
            SOLAR[i] * (1.0 - f) + SOLAR[i + 1] * f
        }
    };
    solar * tau_r * tau_a * tau_o * tau_g * tau_wa
}

/// Linear sRGB colour of the sun at zenith angle `theta` (radians) and turbidity `t`.
pub fn sun_color(theta: f64, t: f64) -> Vec3 {
    let mut xyz = [0.0f64; 3];
    let mut lambda = 380.0;
    while lambda <= 750.0 + 1e-9 {
        let s = attenuated_sun(theta, t, lambda);
        let c = cie_xyz(lambda);
        for k in 0..3 {
            xyz[k] += s * c[k] * 5.0;
        }
        lambda += 5.0;
    }
    let xyz = Vec3::new(xyz[0] as f32, xyz[1] as f32, xyz[2] as f32) * RADIANCE_SCALE as f32;
    constrain_rgb(xyz_to_srgb_matrix() * xyz)
}

/// The direction-dependent factor of the Perez function from cos θ, γ and cos γ
/// (the per-sample form: no trigonometry besides what the caller has).
#[inline]
fn perez_num(lam: &[f64; 5], cos_theta: f64, gamma: f64, cos_gamma: f64) -> f64 {
    (1.0 + lam[0] * (lam[1] / cos_theta).exp())
        * (1.0 + lam[2] * (lam[3] * gamma).exp() + lam[4] * cos_gamma * cos_gamma)
}

/// The Perez function at the zenith (θ = 0, γ = θs), which normalises it.
fn perez_den(lam: &[f64; 5], sun_theta: f64) -> f64 {
    (1.0 + lam[0] * lam[1].exp())
        * (1.0 + lam[2] * (lam[3] * sun_theta).exp() + lam[4] * sun_theta.cos().powi(2))
}

/// Zenith luminance in cd/m² and chromaticity (x, y) for the sun at zenith
/// angle `th` and turbidity `t` (Preetham et al.).
fn zenith(th: f64, t: f64) -> (f64, f64, f64) {
    let (th2, th3, t2) = (th * th, th.powi(3), t * t);
    let chi = (4.0 / 9.0 - t / 120.0) * (PI - 2.0 * th);
    // kcd/m² → cd/m²
    let zenith_y = ((4.0453 * t - 4.9710) * chi.tan() - 0.2155 * t + 2.4192) * 1000.0;
    let zenith_x = (0.00165 * th3 - 0.00374 * th2 + 0.00208 * th) * t2
        + (-0.02902 * th3 + 0.06377 * th2 - 0.03202 * th + 0.00394) * t
        + (0.11693 * th3 - 0.21196 * th2 + 0.06052 * th + 0.25885);
    let zenith_yy = (0.00275 * th3 - 0.00610 * th2 + 0.00316 * th) * t2
        + (-0.04212 * th3 + 0.08970 * th2 - 0.04153 * th + 0.00515) * t
        + (0.15346 * th3 - 0.26756 * th2 + 0.06669 * th + 0.26688);
    (zenith_y, zenith_x, zenith_yy)
}

impl SunSky {
    /// Build the model. `up`, `east` and `sun_dir` are world vectors (need not be unit).
    pub fn new(up: Vec3, east: Vec3, sun_dir: Vec3, turbidity: f32, ground: Ground) -> SunSky {
        let w = up.normalize();
        let u = east.cross(w).normalize();
        let v = w.cross(u);
        let basis = Mat3::from_cols(u, v, w);
        let sun_world = sun_dir.normalize();
        let sun_local = (basis.transpose() * sun_world).normalize();
        let sun_theta = f64::from(sun_local.z.clamp(-1.0, 1.0)).acos();
        let t = f64::from(turbidity);
        let sun_radiance = if sun_local.z > 0.0 {
            sun_color(sun_theta, t)
        } else {
            Vec3::ZERO
        };

        let (zenith_y, zenith_x, zenith_yy) = zenith(sun_theta, t);
        let perez_y = [
            0.17872 * t - 1.46303,
            -0.35540 * t + 0.42749,
            -0.02266 * t + 5.32505,
            0.12064 * t - 2.57705,
            -0.06696 * t + 0.37027,
        ];
        let perez_x = [
            -0.01925 * t - 0.25922,
            -0.06651 * t + 0.00081,
            -0.00041 * t + 0.21247,
            -0.06409 * t - 0.89887,
            -0.00325 * t + 0.04517,
        ];
        let perez_yy = [
            -0.01669 * t - 0.26078,
            -0.09495 * t + 0.00921,
            -0.00792 * t + 0.21023,
            -0.04405 * t - 1.65369,
            -0.01092 * t + 0.05291,
        ];
        let row_cos: Vec<f32> = (0..=TABLE_THETA)
            .map(|i| (PI * i as f64 / TABLE_THETA as f64).cos() as f32)
            .collect();
        let mut sky = SunSky {
            basis,
            sun_world,
            sun_local,
            sun_radiance,
            ground,
            perez_y,
            perez_x,
            perez_yy,
            perez_scale: [
                zenith_x / perez_den(&perez_x, sun_theta),
                zenith_yy / perez_den(&perez_yy, sun_theta),
                zenith_y / perez_den(&perez_y, sun_theta),
            ],
            table: Distribution2D::new(&[1.0], 1, 1),
            row_cos,
        };
        sky.table = sky.build_table();
        sky
    }

    fn build_table(&self) -> Distribution2D {
        let (nx, ny) = (TABLE_PHI, TABLE_THETA);
        let mut weights = vec![0.0f32; nx * ny];
        for x in 0..nx {
            for y in 0..ny {
                // 2×2 sub-samples per cell so the circumsolar peak is not missed.
                let mut lum = 0.0;
                for (a, b) in [(0.25, 0.25), (0.75, 0.25), (0.25, 0.75), (0.75, 0.75)] {
                    let d = self.cell_direction(x, y, a, b);
                    lum += crate::render::textures::luminance(self.sky_radiance_local(d));
                }
                weights[x * ny + y] = 0.25 * lum * self.cell_solid_angle(y);
            }
        }
        Distribution2D::new(&weights, nx, ny)
    }

    /// Local direction inside cell (x, y) at fractional position (a, b), b uniform in cos θ.
    fn cell_direction(&self, x: usize, y: usize, a: f32, b: f32) -> Vec3 {
        let phi = 2.0 * std::f32::consts::PI * (x as f32 + a) / TABLE_PHI as f32;
        let (c0, c1) = (self.row_cos[y], self.row_cos[y + 1]);
        let cos_t = (c0 - b * (c0 - c1)).clamp(-1.0, 1.0);
        let sin_t = (1.0 - cos_t * cos_t).max(0.0).sqrt();
        Vec3::new(sin_t * phi.cos(), sin_t * phi.sin(), cos_t)
    }

    fn cell_solid_angle(&self, y: usize) -> f32 {
        2.0 * std::f32::consts::PI / TABLE_PHI as f32 * (self.row_cos[y] - self.row_cos[y + 1])
    }

    /// Unit world direction toward the sun.
    pub fn sun_dir(&self) -> Vec3 {
        self.sun_world
    }

    /// The sun's contribution as a delta light: irradiance-like RGB on a surface facing
    /// it (multiply by cos θ); black when the sun is below the horizon.
    pub fn sun_radiance(&self) -> Vec3 {
        self.sun_radiance
    }

    /// Sky radiance seen along world direction `dir` (camera rays that escape, sky samples).
    #[inline]
    pub fn sky_radiance(&self, dir: Vec3) -> Vec3 {
        self.sky_radiance_local((self.basis.transpose() * dir).normalize())
    }

    fn sky_radiance_local(&self, dir: Vec3) -> Vec3 {
        let mut d = dir;
        if d.z < 0.0 {
            match self.ground {
                Ground::Color(c) => return c,
                Ground::ExtendSky => {}
            }
        }
        if d.z < 0.001 {
            d.z = 0.001;
            d = d.normalize();
        }
        // Per sample only cos θ, γ and cos γ are needed; the rest of the
        // Perez formula is the precomputed `perez_scale`.
        let cos_t = f64::from(d.z.clamp(-1.0, 1.0));
        let cos_g = f64::from(d.dot(self.sun_local).clamp(-1.0, 1.0));
        let gamma = cos_g.acos();
        let [sx, syy, sy] = self.perez_scale;
        let x = perez_num(&self.perez_x, cos_t, gamma, cos_g) * sx;
        let y = perez_num(&self.perez_yy, cos_t, gamma, cos_g) * syy;
        let lum = perez_num(&self.perez_y, cos_t, gamma, cos_g) * sy * RADIANCE_SCALE;
        if y <= 0.0 || !lum.is_finite() {
            return Vec3::ZERO;
        }
        let xyz = Vec3::new(
            (x / y * lum) as f32,
            lum as f32,
            ((1.0 - x - y) / y * lum) as f32,
        );
        constrain_rgb(XYZ_TO_SRGB * xyz)
    }

    /// [`SunSky::sample`] without the radiance: (world direction, local
    /// direction for [`SunSky::radiance_local`], solid-angle pdf). The
    /// radiance costs an acos and four exps, so the light evaluates it only
    /// for samples that survive the hemisphere and shadow tests.
    #[inline]
    pub fn sample_dir(&self, u1: f32, u2: f32) -> (Vec3, Vec3, f32) {
        let (x, y, uv, mass) = self.table.sample(u1, u2);
        let b = uv.y * TABLE_THETA as f32 - y as f32;
        let a = uv.x * TABLE_PHI as f32 - x as f32;
        let local = self.cell_direction(x, y, a.clamp(0.0, 1.0), b.clamp(0.0, 1.0));
        let dir = self.basis * local;
        // The pdf of the sampled cell itself (`pdf(dir)` re-derives the
        // cell from the direction, which costs an atan2 and an acos per
        // sample and differs only on cell edges).
        (dir, local, mass / self.cell_solid_angle(y))
    }

    /// Sky radiance of a local direction from [`SunSky::sample_dir`].
    #[inline]
    pub fn radiance_local(&self, local: Vec3) -> Vec3 {
        self.sky_radiance_local(local)
    }
}

/// What the tests check the sampling table against: the full sample and its
/// pdf recomputed from a direction, plus the model's intermediate values.
#[cfg(test)]
impl SunSky {
    /// Sun zenith angle in radians.
    pub fn sun_theta(&self) -> f32 {
        self.sun_local.z.clamp(-1.0, 1.0).acos()
    }

    /// Zenith luminance in cd/m² and chromaticity (x, y) at `turbidity`.
    pub fn zenith(&self, turbidity: f32) -> (f32, f32, f32) {
        let (y, x, yy) = zenith(f64::from(self.sun_theta()), f64::from(turbidity));
        (y as f32, x as f32, yy as f32)
    }

    /// Local (u, v, w = up) coordinates of a world direction.
    pub fn to_local(&self, dir: Vec3) -> Vec3 {
        self.basis.transpose() * dir
    }

    /// Importance-sample a sky direction: (world direction, sky radiance, solid-angle pdf).
    /// The pdf is 0 only where the sky (or ground) is black.
    #[inline]
    pub fn sample(&self, u1: f32, u2: f32) -> (Vec3, Vec3, f32) {
        let (dir, local, pdf) = self.sample_dir(u1, u2);
        (dir, self.sky_radiance_local(local), pdf)
    }

    /// Solid-angle pdf of [`SunSky::sample`] producing world direction `dir`.
    #[inline]
    pub fn pdf(&self, dir: Vec3) -> f32 {
        let l = (self.basis.transpose() * dir).normalize();
        let phi = l.y.atan2(l.x).rem_euclid(2.0 * std::f32::consts::PI);
        let x =
            ((phi / (2.0 * std::f32::consts::PI) * TABLE_PHI as f32) as usize).min(TABLE_PHI - 1);
        let theta = l.z.clamp(-1.0, 1.0).acos();
        let y = ((theta / std::f32::consts::PI * TABLE_THETA as f32) as usize).min(TABLE_THETA - 1);
        self.table.pmf(x, y) / self.cell_solid_angle(y)
    }
}

/// Linear sRGB from XYZ (constant form of [`xyz_to_srgb_matrix`], checked in tests).
const XYZ_TO_SRGB: Mat3 = Mat3::from_cols_array(&[
    3.240_97,
    -0.969_243_6,
    0.055_630_08,
    -1.537_383_2,
    1.875_967_5,
    -0.203_976_96,
    -0.498_610_76,
    0.041_555_06,
    1.056_971_5,
]);

#[cfg(test)]
mod tests {
    use super::*;
    use std::f32::consts::PI as PI32;

    // Preetham sun/sky model: physical sanity, ground options, sampling consistency,
    // and values measured from Sunflow renders.
    //
    // Reference numbers: Sunflow (the `sunflow-ref` tool) rendering a sunsky-only scene
    // through a spherical camera at 128×64 with `aa 0 0` and writing `.hdr`; the RGBE
    // values were corrected for Sunflow's encoder (mantissa ×255 instead of ×256,
    // truncated) before reading. Sun colours: a white diffuse plane with normal = up,
    // sunsky `samples 0` (sun only), so pixel = sun·cos θs / π.
    fn lum709(c: Vec3) -> f32 {
        0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z
    }

    fn rel_close(a: Vec3, b: Vec3, tol: f32) -> bool {
        ((a - b).abs() / b.abs().max(Vec3::splat(1e-3))).max_element() <= tol
    }

    fn sky(sun: Vec3, t: f32) -> SunSky {
        SunSky::new(Vec3::Z, Vec3::Y, sun, t, Ground::Color(Vec3::ZERO))
    }

    fn elevation_dir(deg: f32) -> Vec3 {
        let e = deg.to_radians();
        Vec3::new(e.cos(), 0.0, e.sin())
    }

    #[test]
    fn zenith_luminance_and_chromaticity_plausible() {
        // Hand-computed from the paper's formula: T = 2, θs = 45° → 4.4696 kcd/m²;
        // T = 10 → 22.869 kcd/m².
        let s = sky(elevation_dir(45.0), 2.0);
        assert!(
            (s.zenith(2.0).0 - 4469.64).abs() < 1.0,
            "{:?}",
            s.zenith(2.0)
        );
        assert!((sky(elevation_dir(45.0), 10.0).zenith(10.0).0 - 22868.7).abs() < 3.0);
        for t in [2.0, 4.0, 6.0, 8.0, 10.0] {
            for elev in [10.0, 30.0, 60.0, 85.0] {
                let s = sky(elevation_dir(elev), t);
                let (y, cx, cy) = s.zenith(t);
                assert!((500.0..80_000.0).contains(&y), "T {t} elev {elev}: Y {y}");
                assert!(
                    (0.2..0.45).contains(&cx) && (0.2..0.45).contains(&cy),
                    "xy {cx} {cy}"
                );
                // the zenith radiance is the zenith luminance × 1e-4 (Perez is 1 there)
                let z = s.sky_radiance(Vec3::Z);
                assert!(z.min_element() >= 0.0);
                assert!(
                    (lum709(z) - y * 1e-4).abs() < 2e-3 * y * 1e-4 + 1e-4,
                    "T {t} elev {elev}"
                );
            }
            // hazier sky is brighter at the zenith for a high sun
            assert!(
                sky(elevation_dir(60.0), t + 1.0).zenith(t + 1.0).0
                    > sky(elevation_dir(60.0), t).zenith(t).0
            );
        }
    }

    #[test]
    fn sky_brighter_near_the_sun() {
        for t in [2.0, 6.0, 10.0] {
            let sun = Vec3::new(1.0, 0.0, 0.4).normalize();
            let s = sky(sun, t);
            let near = s.sky_radiance(Vec3::new(1.0, 0.05, 0.45).normalize());
            let far = s.sky_radiance(Vec3::new(-1.0, 0.0, 0.45).normalize());
            let side = s.sky_radiance(Vec3::new(0.0, 1.0, 0.45).normalize());
            assert!(lum709(near) > 3.0 * lum709(far), "T {t}: {near} vs {far}");
            assert!(lum709(near) > lum709(side));
            // clear skies are blue overhead
            if t <= 2.0 {
                let z = s.sky_radiance(Vec3::Z);
                assert!(z.z > z.x, "blue zenith {z}");
            }
        }
    }

    #[test]
    fn sun_redder_when_low_and_black_below_horizon() {
        for t in [2.0, 4.0, 8.0] {
            let high = sky(elevation_dir(60.0), t).sun_radiance();
            let low = sky(elevation_dir(8.0), t).sun_radiance();
            assert!(high.min_element() > 0.0);
            assert!(low.x / low.z > high.x / high.z, "T {t}: {low} vs {high}");
            assert!(lum709(low) < lum709(high));
        }
        assert!(
            sky(elevation_dir(40.0), 2.0).sun_radiance().x
                > sky(elevation_dir(40.0), 8.0).sun_radiance().x
        );
        assert_eq!(sky(elevation_dir(-5.0), 4.0).sun_radiance(), Vec3::ZERO);
    }

    #[test]
    fn matches_sunflow_sky_pixels() {
        // sphereflake.sc's light: up 0 0 1, east 0 1 0, sundir -1 1 0.2, turbidity 2
        let a = SunSky::new(
            Vec3::Z,
            Vec3::Y,
            Vec3::new(-1.0, 1.0, 0.2),
            2.0,
            Ground::Color(Vec3::ZERO),
        );
        let cases = [
            (
                Vec3::new(-0.68435, 0.71880, 0.12241),
                Vec3::new(7.8261, 6.5350, 2.6298),
            ),
            (
                Vec3::new(0.88651, 0.44623, 0.12241),
                Vec3::new(1.0983, 1.1771, 1.0748),
            ),
            (
                Vec3::new(0.21680, 0.48910, 0.84485),
                Vec3::new(0.2411, 0.3317, 0.5009),
            ),
            (
                Vec3::new(-0.02453, 0.00060, 0.99970),
                Vec3::new(0.1676, 0.2441, 0.3853),
            ),
        ];
        for (d, r) in cases {
            // reference values above include the RGBE correction
            assert!(
                rel_close(a.sky_radiance(d), r, 0.012),
                "{d}: {} vs {r}",
                a.sky_radiance(d)
            );
        }
        // gumbo_and_teapot.sc's light: up 0 1 0, east 0 0 1, sundir 1 1 1, turbidity 4
        let b = SunSky::new(Vec3::Y, Vec3::Z, Vec3::ONE, 4.0, Ground::Color(Vec3::ZERO));
        let cases = [
            (
                Vec3::new(0.56376, 0.57581, 0.59213),
                Vec3::new(3.2047, 3.2834, 3.6299),
            ),
            (
                Vec3::new(-0.66844, 0.57581, -0.47077),
                Vec3::new(0.3583, 0.6181, 1.0197),
            ),
        ];
        for (d, r) in cases {
            assert!(
                rel_close(b.sky_radiance(d), r, 0.012),
                "{d}: {} vs {r}",
                b.sky_radiance(d)
            );
        }
    }

    #[test]
    fn matches_sunflow_sun_colour() {
        // (sundir, turbidity, Sunflow's sun colour derived from a sun-only diffuse plane)
        let cases = [
            (
                Vec3::new(-1.0, 1.0, 0.2),
                2.0,
                Vec3::new(0.8881, 0.5361, 0.2172),
            ),
            (
                Vec3::new(1.0, 1.0, 1.0),
                4.0,
                Vec3::new(1.6377, 1.2643, 0.9229),
            ),
            (
                Vec3::new(0.3, -1.0, 0.7),
                10.0,
                Vec3::new(0.6595, 0.4107, 0.2088),
            ),
        ];
        for (d, t, r) in cases {
            let s = sky(d, t);
            assert!(
                rel_close(s.sun_radiance(), r, 0.015),
                "{d} T {t}: {} vs {r}",
                s.sun_radiance()
            );
        }
    }

    #[test]
    fn ground_options() {
        let sun = Vec3::new(-1.0, 1.0, 0.2);
        let g = Vec3::new(0.2, 0.3, 0.4);
        let s = SunSky::new(Vec3::Z, Vec3::Y, sun, 2.0, Ground::Color(g));
        assert_eq!(s.sky_radiance(Vec3::new(0.3, 0.2, -0.5)), g);
        assert_eq!(sky(sun, 2.0).sky_radiance(-Vec3::Z), Vec3::ZERO);
        let e = SunSky::new(Vec3::Z, Vec3::Y, sun, 2.0, Ground::ExtendSky);
        // below the horizon: the sky with z clamped to 0.001, i.e. the horizon colour
        let below = Vec3::new(0.6, 0.8, -0.7);
        let horizon = Vec3::new(0.6, 0.8, 0.001);
        let v = e.sky_radiance(below);
        assert!(rel_close(v, e.sky_radiance(horizon), 1e-4), "{v}");
        assert!(v.min_element() > 0.0);
        // the upper sky is the same in all modes
        let up = Vec3::new(0.2, -0.4, 0.7);
        assert_eq!(e.sky_radiance(up), s.sky_radiance(up));
    }

    #[test]
    fn frame_follows_up_and_sun() {
        // The same configuration with a y-up frame gives the same sky for the mapped direction.
        let zsky = SunSky::new(
            Vec3::Z,
            Vec3::Y,
            Vec3::new(1.0, 0.0, 1.0),
            5.0,
            Ground::Color(Vec3::ZERO),
        );
        let ysky = SunSky::new(
            Vec3::Y,
            Vec3::Z,
            Vec3::new(1.0, 1.0, 0.0),
            5.0,
            Ground::Color(Vec3::ZERO),
        );
        for d in [
            Vec3::new(0.3, 0.1, 0.9),
            Vec3::new(-0.5, 0.7, 0.2),
            Vec3::new(0.9, -0.1, 0.3),
        ] {
            let d = d.normalize();
            let dy = Vec3::new(d.x, d.z, d.y); // swap y/z (a reflection keeps angles)
            assert!(rel_close(zsky.sky_radiance(d), ysky.sky_radiance(dy), 1e-4));
        }
        assert!((ysky.sun_dir() - Vec3::new(1.0, 1.0, 0.0).normalize()).length() < 1e-6);
        assert!((ysky.sun_theta() - PI32 / 4.0).abs() < 1e-5);
    }

    /// Midpoint-rule integral over the sphere in (cos θ, φ) about +z.
    fn integrate_sphere(n_t: usize, n_p: usize, mut f: impl FnMut(Vec3) -> f32) -> f64 {
        let mut sum = 0.0f64;
        for i in 0..n_t {
            let c = -1.0 + 2.0 * (i as f32 + 0.5) / n_t as f32;
            let s = (1.0 - c * c).sqrt();
            for j in 0..n_p {
                let p = 2.0 * PI32 * (j as f32 + 0.5) / n_p as f32;
                sum += f64::from(f(Vec3::new(s * p.cos(), s * p.sin(), c)));
            }
        }
        sum * 4.0 * std::f64::consts::PI / (n_t * n_p) as f64
    }

    #[test]
    fn sampling_pdf_integrates_to_one_and_matches() {
        for (ground, up) in [
            (Ground::Color(Vec3::ZERO), Vec3::Z),
            (Ground::Color(Vec3::splat(0.1)), Vec3::Y),
            (Ground::ExtendSky, Vec3::Z),
        ] {
            let east = if up == Vec3::Z { Vec3::Y } else { Vec3::Z };
            let s = SunSky::new(up, east, Vec3::new(0.4, 0.7, 0.5), 3.0, ground);
            let total = integrate_sphere(512, 1024, |d| s.pdf(d));
            assert!((total - 1.0).abs() < 5e-3, "{ground:?}: ∫pdf = {total}");
            let mut est = Vec3::ZERO;
            let n = 8192;
            for i in 0..n {
                let (u1, u2) = (
                    crate::render::sampler::halton(0, i) as f32,
                    crate::render::sampler::halton(1, i) as f32,
                );
                let (d, l, pdf) = s.sample(u1, u2);
                assert!((d.length() - 1.0).abs() < 1e-4);
                assert!(pdf > 0.0);
                assert!(
                    (s.pdf(d) - pdf).abs() <= 1e-3 * pdf,
                    "pdf mismatch {} vs {pdf}",
                    s.pdf(d)
                );
                assert!(rel_close(l, s.sky_radiance(d), 1e-4));
                if let Ground::Color(g) = ground {
                    if s.to_local(d).z < 0.0 {
                        assert_eq!(l, g);
                    }
                }
                est += l / pdf;
            }
            // importance-sampled ∫L dω vs the midpoint rule
            let est = est / n as f32;
            let mut exact = Vec3::ZERO;
            for k in 0..3 {
                exact[k] = integrate_sphere(256, 512, |d| s.sky_radiance(d)[k]) as f32;
            }
            assert!(rel_close(est, exact, 0.01), "{ground:?}: {est} vs {exact}");
        }
        // black ground: nothing is ever sampled below the horizon
        let s = sky(Vec3::new(0.4, 0.7, 0.5), 3.0);
        assert_eq!(s.pdf(-Vec3::Z), 0.0);
    }

    #[test]
    fn constant_matrix_matches_derivation() {
        let m = xyz_to_srgb_matrix();
        for (a, b) in m.to_cols_array().iter().zip(XYZ_TO_SRGB.to_cols_array()) {
            assert!((a - b).abs() < 1e-5, "{a} vs {b}");
        }
        // D65 white (Y = 1) maps to RGB (1, 1, 1)
        let w = XYZ_TO_SRGB * Vec3::new(0.3127 / 0.3290, 1.0, (1.0 - 0.3127 - 0.3290) / 0.3290);
        assert!((w - Vec3::ONE).abs().max_element() < 1e-4, "{w}");
    }

    #[test]
    fn cmf_fit_integrals_and_peaks() {
        // Each CIE 1931 function integrates to about 106.86 nm; ȳ peaks at 1 near 555 nm.
        let mut s = [0.0f64; 3];
        let mut l = 360.0;
        while l <= 830.0 {
            let c = cie_xyz(l);
            for k in 0..3 {
                s[k] += c[k];
            }
            l += 1.0;
        }
        for v in s {
            assert!((v - 106.86).abs() < 0.6, "{s:?}");
        }
        assert!((cie_xyz(555.0)[1] - 1.0).abs() < 0.02);
    }

    #[test]
    fn interp_clamps_and_interpolates() {
        assert_eq!(interp(&WATER_NM, &WATER_K, 600.0), 0.0);
        assert!((interp(&WATER_NM, &WATER_K, 715.0) - 0.50625).abs() < 1e-12);
        assert_eq!(interp(&OZONE_NM, &OZONE_K, 900.0), 0.0);
        assert!((interp(&OZONE_NM, &OZONE_K, 447.5) - 0.003).abs() < 1e-12);
    }
}
