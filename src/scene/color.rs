//! Colour spaces of the grammar, converted to linear RGB (Rec.709, D65).
//!
//! Spectral colours (`blackbody`, `spectrum`) are integrated against the CIE
//! 1931 2° colour-matching functions sampled at 5 nm from 360 to 830 nm, as
//! Sunflow does (sum × 5 nm, not normalised). The matching functions are
//! computed from the multi-lobe piecewise-Gaussian fit of Wyman, Sloan and
//! Shirley, "Simple Analytic Approximations to the CIE XYZ Color Matching
//! Functions" (JCGT 2(2), 2013, equation 2), which follows the tabulated CIE
//! 1931 data to within about 1% of its peak values; we compute instead of
//! embedding the 95-row table.
use super::desc::Color;

/// ITU-R BT.709 / sRGB primaries and the white point Sunflow uses.
const PRIMARIES: [(f64, f64); 3] = [(0.64, 0.33), (0.30, 0.60), (0.15, 0.06)];
const WHITE: (f64, f64) = (0.3127, 0.3290);

/// sRGB transfer function as Sunflow builds it (`RGBSpace.SRGB`: gamma 2.4,
/// break point 0.00304; slope and offset derived for a C¹ join).
struct Transfer {
    gamma: f64,
    breakpoint: f64,
    slope: f64,
    offset: f64,
}

fn srgb_transfer() -> Transfer {
    let gamma = 2.4f64;
    let bp = 0.00304f64;
    let slope = 1.0 / (gamma * bp.powf(1.0 - 1.0 / gamma) - gamma * bp + bp);
    let offset = slope * bp * (gamma - 1.0);
    Transfer {
        gamma,
        breakpoint: bp,
        slope,
        offset,
    }
}

/// Decode one sRGB-encoded value to linear, clamped to [0, 1] like Sunflow.
pub fn srgb_decode(v: f32) -> f32 {
    let t = srgb_transfer();
    let v = v as f64;
    if v <= 0.0 {
        0.0
    } else if v >= 1.0 {
        1.0
    } else if v <= t.breakpoint * t.slope {
        (v / t.slope) as f32
    } else {
        ((v + t.offset) / (1.0 + t.offset)).powf(t.gamma) as f32
    }
}

/// The XYZ → linear RGB matrix derived from the primaries and white point.
fn xyz_to_rgb_matrix() -> [[f64; 3]; 3] {
    // Columns of the RGB → XYZ matrix are the primaries' XYZ scaled so that
    // RGB (1,1,1) maps to the white point with Y = 1.
    let xyz = |(x, y): (f64, f64)| [x / y, 1.0, (1.0 - x - y) / y];
    let p = PRIMARIES.map(xyz);
    let w = xyz(WHITE);
    let m = [
        [p[0][0], p[1][0], p[2][0]],
        [p[0][1], p[1][1], p[2][1]],
        [p[0][2], p[1][2], p[2][2]],
    ];
    let mi = invert3(m);
    let s = [
        mi[0][0] * w[0] + mi[0][1] * w[1] + mi[0][2] * w[2],
        mi[1][0] * w[0] + mi[1][1] * w[1] + mi[1][2] * w[2],
        mi[2][0] * w[0] + mi[2][1] * w[1] + mi[2][2] * w[2],
    ];
    let mut rgb_to_xyz = m;
    for row in rgb_to_xyz.iter_mut() {
        for (c, v) in row.iter_mut().enumerate() {
            *v *= s[c];
        }
    }
    invert3(rgb_to_xyz)
}

fn invert3(m: [[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
        - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
        + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
    let d = 1.0 / det;
    [
        [
            (m[1][1] * m[2][2] - m[1][2] * m[2][1]) * d,
            (m[0][2] * m[2][1] - m[0][1] * m[2][2]) * d,
            (m[0][1] * m[1][2] - m[0][2] * m[1][1]) * d,
        ],
        [
            (m[1][2] * m[2][0] - m[1][0] * m[2][2]) * d,
            (m[0][0] * m[2][2] - m[0][2] * m[2][0]) * d,
            (m[0][2] * m[1][0] - m[0][0] * m[1][2]) * d,
        ],
        [
            (m[1][0] * m[2][1] - m[1][1] * m[2][0]) * d,
            (m[0][1] * m[2][0] - m[0][0] * m[2][1]) * d,
            (m[0][0] * m[1][1] - m[0][1] * m[1][0]) * d,
        ],
    ]
}

pub fn xyz_to_rgb(x: f64, y: f64, z: f64) -> Color {
    let m = xyz_to_rgb_matrix();
    Color::new(
        (m[0][0] * x + m[0][1] * y + m[0][2] * z) as f32,
        (m[1][0] * x + m[1][1] * y + m[1][2] * z) as f32,
        (m[2][0] * x + m[2][1] * y + m[2][2] * z) as f32,
    )
}

/// Piecewise Gaussian lobe of the Wyman–Sloan–Shirley fit.
fn lobe(l: f64, mu: f64, s_lo: f64, s_hi: f64) -> f64 {
    let t = (l - mu) / if l < mu { s_lo } else { s_hi };
    (-0.5 * t * t).exp()
}

/// CIE 1931 2° colour-matching functions at wavelength `l` (nm).
pub fn cie_xyz_bar(l: f64) -> [f64; 3] {
    let x = 1.056 * lobe(l, 599.8, 37.9, 31.0) + 0.362 * lobe(l, 442.0, 16.0, 26.7)
        - 0.065 * lobe(l, 501.1, 20.4, 26.2);
    let y = 0.821 * lobe(l, 568.8, 46.9, 40.5) + 0.286 * lobe(l, 530.9, 16.3, 31.1);
    let z = 1.217 * lobe(l, 437.0, 11.8, 36.0) + 0.681 * lobe(l, 459.0, 26.0, 13.8);
    [x, y, z]
}

/// Integrate a spectral curve (nm → value) to XYZ the way Sunflow does.
fn spectrum_to_xyz(curve: impl Fn(f64) -> f64) -> [f64; 3] {
    let mut xyz = [0.0f64; 3];
    for i in 0..=94 {
        let l = 360.0 + 5.0 * i as f64;
        let s = curve(l);
        let b = cie_xyz_bar(l);
        for k in 0..3 {
            xyz[k] += s * b[k];
        }
    }
    xyz.map(|v| v * 5.0)
}

/// Planck's law as Sunflow's `BlackbodySpectrum` writes it (λ in metres).
/// Not normalised: the result is very bright (Y ≈ 1e12..1e16).
pub fn blackbody(kelvin: f32) -> Color {
    let t = kelvin as f64;
    let xyz = spectrum_to_xyz(|nm| {
        let wl = nm * 1e-9;
        let c1 = 3.74183e-16;
        let c2 = 1.4388e-2;
        c1 * wl.powi(-5) / ((c2 / (wl * t)).exp() - 1.0)
    });
    xyz_to_rgb(xyz[0], xyz[1], xyz[2])
}

/// A regularly sampled spectrum from `lmin` to `lmax` nm, linearly
/// interpolated and zero outside. Needs at least 2 samples and lmin < lmax.
pub fn regular_spectrum(lmin: f32, lmax: f32, samples: &[f32]) -> Color {
    let (lo, hi) = (lmin as f64, lmax as f64);
    let n = samples.len();
    let delta = (hi - lo) / (n - 1) as f64;
    let xyz = spectrum_to_xyz(|l| {
        if l < lo || l > hi {
            return 0.0;
        }
        let x = (l - lo) / delta;
        let b0 = (x.floor() as usize).min(n - 1);
        let b1 = (b0 + 1).min(n - 1);
        let dx = x - b0 as f64;
        (1.0 - dx) * samples[b0] as f64 + dx * samples[b1] as f64
    });
    xyz_to_rgb(xyz[0], xyz[1], xyz[2])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn srgb_curve() {
        assert_eq!(srgb_decode(1.9), 1.0);
        assert_eq!(srgb_decode(-1.0), 0.0);
        assert!((srgb_decode(0.5) - 0.2140).abs() < 1e-3);
        assert!((srgb_decode(0.02) - 0.02 / 12.92).abs() < 1e-4);
    }

    #[test]
    fn white_maps_to_white() {
        let (x, y) = WHITE;
        let c = xyz_to_rgb(x / y, 1.0, (1.0 - x - y) / y);
        for v in [c.r, c.g, c.b] {
            assert!((v - 1.0).abs() < 1e-5);
        }
    }

    #[test]
    fn matching_functions_follow_cie_table() {
        // Peaks of the tabulated CIE 1931 2° functions.
        assert!((cie_xyz_bar(555.0)[1] - 1.0).abs() < 0.02);
        assert!((cie_xyz_bar(600.0)[0] - 1.0622).abs() < 0.03);
        assert!((cie_xyz_bar(445.0)[2] - 1.7826).abs() < 0.05);
    }

    #[test]
    fn blackbody_magnitudes_match_sunflow() {
        // Luminance figures recomputed from Sunflow's formula (Sunflow's `Color` / `ColorFactory`).
        let y = |k: f32| {
            let c = blackbody(k);
            0.2126 * c.r as f64 + 0.7152 * c.g as f64 + 0.0722 * c.b as f64
        };
        assert!((y(2000.0) / 2.1e12 - 1.0).abs() < 0.05, "{}", y(2000.0));
        assert!((y(5000.0) / 4.2e15 - 1.0).abs() < 0.05, "{}", y(5000.0));
        assert!((y(6500.0) / 1.4e16 - 1.0).abs() < 0.05, "{}", y(6500.0));
        let warm = blackbody(2000.0);
        assert!(warm.r > warm.g && warm.g > warm.b);
    }
}
