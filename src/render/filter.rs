//! Pixel reconstruction filters, as Sunflow's `core/filter/*` defines them.
//!
//! Every filter is separable, `f(x)·f(y)`, with `x`, `y` in pixels from the pixel
//! centre. [`Filter::size`] is the full support width in pixels (Sunflow's
//! `getSize()`); the bucket renderer keeps samples with `|dx| ≤ size/2` and
//! `|dy| ≤ size/2` (inclusive), so [`Filter::eval`] returns the kernel value on
//! that closed window and 0 outside it. The kernels are *not* normalised: the
//! renderer divides by the sum of weights, and some (Gaussian at its edge,
//! Catmull-Rom at 0) deliberately keep Sunflow's raw values.

use std::f32::consts::PI;

pub use crate::scene::Filter;

/// The kernels of the scene's filters (the sizes are on the description).
impl Filter {
    /// Weight of a sample at offset (`x`, `y`) pixels from the pixel centre.
    #[inline]
    pub fn eval(self, x: f32, y: f32) -> f32 {
        self.eval_1d(x) * self.eval_1d(y)
    }

    /// The 1D kernel; 0 outside the closed window `|x| ≤ size/2`.
    #[inline]
    pub fn eval_1d(self, x: f32) -> f32 {
        let x = x.abs();
        if x > 0.5 * self.size() {
            return 0.0;
        }
        match self {
            Filter::Box => 1.0,
            Filter::Triangle => 1.0 - x,
            Filter::Gaussian => (-x * x).exp() - (-9.0f32).exp(),
            Filter::Mitchell => mitchell(x),
            Filter::CatmullRom => catmull_rom(x),
            Filter::Lanczos => lanczos(0.5 * x),
            Filter::BlackmanHarris => blackman_harris(0.5 * x),
            Filter::Sinc => sinc(x),
            Filter::Bspline => bspline(x),
        }
    }
}

/// Mitchell–Netravali cubic, B = C = 1/3, for `x ≥ 0`.
fn mitchell(x: f32) -> f32 {
    const B: f32 = 1.0 / 3.0;
    const C: f32 = 1.0 / 3.0;
    let x2 = x * x;
    let x3 = x2 * x;
    let v = if x > 1.0 {
        (-B - 6.0 * C) * x3
            + (6.0 * B + 30.0 * C) * x2
            + (-12.0 * B - 48.0 * C) * x
            + (8.0 * B + 24.0 * C)
    } else {
        (12.0 - 9.0 * B - 6.0 * C) * x3 + (-18.0 + 12.0 * B + 6.0 * C) * x2 + (6.0 - 2.0 * B)
    };
    v / 6.0
}

/// Catmull-Rom cubic scaled by 2 (Sunflow does not divide by 2), for `x ≥ 0`.
fn catmull_rom(x: f32) -> f32 {
    let x2 = x * x;
    let x3 = x2 * x;
    if x >= 2.0 {
        0.0
    } else if x < 1.0 {
        3.0 * x3 - 5.0 * x2 + 2.0
    } else {
        -x3 + 5.0 * x2 - 8.0 * x + 4.0
    }
}

/// `sin(πx)/(πx)` with the removable singularity filled in.
fn sinc(x: f32) -> f32 {
    if x < 1e-5 {
        return 1.0;
    }
    let px = PI * x;
    px.sin() / px
}

/// Lanczos-3 style kernel on `t ∈ [0, 1]`: `sinc(3t)·sinc(t)`.
fn lanczos(t: f32) -> f32 {
    if t < 1e-5 {
        return 1.0;
    }
    if t > 1.0 {
        return 0.0;
    }
    let pt = PI * t;
    ((3.0 * pt).sin() / (3.0 * pt)) * (pt.sin() / pt)
}

/// 4-term Blackman-Harris window on `t ∈ [−1, 1]`.
fn blackman_harris(t: f32) -> f32 {
    if !(-1.0..=1.0).contains(&t) {
        return 0.0;
    }
    let s = f64::from((t + 1.0) * 0.5);
    let tau = 2.0 * std::f64::consts::PI;
    (0.35875 - 0.48829 * (tau * s).cos() + 0.14128 * (2.0 * tau * s).cos()
        - 0.01168 * (3.0 * tau * s).cos()) as f32
}

/// Uniform cubic B-spline basis centred at 0, for `x ≥ 0`.
fn bspline(x: f32) -> f32 {
    if x <= 1.0 {
        let t = 1.0 - x;
        (-3.0 * t * t * t + 3.0 * t * t + 3.0 * t + 1.0) / 6.0
    } else {
        let t = 2.0 - x;
        t * t * t / 6.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f32, b: f32) -> bool {
        (a - b).abs() < 1e-5
    }

    #[test]
    fn sizes() {
        let sizes: Vec<f32> = Filter::ALL.iter().map(|f| f.size()).collect();
        assert_eq!(sizes, vec![1.0, 2.0, 3.0, 4.0, 4.0, 4.0, 4.0, 4.0, 4.0]);
    }

    #[test]
    fn hand_computed_values() {
        // box
        assert_eq!(Filter::Box.eval(0.3, -0.5), 1.0);
        assert_eq!(Filter::Box.eval(0.51, 0.0), 0.0);
        // triangle: (1-0.25)(1-0.5)
        assert!(close(Filter::Triangle.eval(0.25, -0.5), 0.375));
        // gaussian: e^-1 - e^-9 at x=1; edge value at 1.5 kept (Sunflow quirk)
        assert!(close(
            Filter::Gaussian.eval_1d(1.0),
            0.367_879_4 - 0.000_123_4
        ));
        assert!(close(
            Filter::Gaussian.eval_1d(1.5),
            0.105_399_2 - 0.000_123_4
        ));
        assert_eq!(Filter::Gaussian.eval_1d(1.51), 0.0);
        // mitchell B=C=1/3: f(0)=(6-2/3)/6=8/9, f(1)=1/18, f(2)=0, f(0.5)=0.5347222
        assert!(close(Filter::Mitchell.eval_1d(0.0), 8.0 / 9.0));
        assert!(close(Filter::Mitchell.eval_1d(1.0), 1.0 / 18.0));
        assert!(close(Filter::Mitchell.eval_1d(2.0), 0.0));
        // (7*0.125 - 12*0.25 + 16/3)/6 = (0.875 - 3 + 5.33333)/6
        assert!(close(
            Filter::Mitchell.eval_1d(0.5),
            (0.875 - 3.0 + 16.0 / 3.0) / 6.0
        ));
        // x=1.5: (-7/3*3.375 + 12*2.25 - 20*1.5 + 32/3)/6 = -0.0347222
        assert!(close(Filter::Mitchell.eval_1d(-1.5), -0.208_333_3 / 6.0));
        // catmull-rom (x2): 2 at 0, 0 at 1, 3*.125-5*.25+2 = 1.125 at .5, -0.125 at 1.5
        assert!(close(Filter::CatmullRom.eval_1d(0.0), 2.0));
        assert!(close(Filter::CatmullRom.eval_1d(1.0), 0.0));
        assert!(close(Filter::CatmullRom.eval_1d(0.5), 1.125));
        assert!(close(Filter::CatmullRom.eval_1d(1.5), -0.125));
        // lanczos at x=1 -> t=0.5: sin(1.5pi)/(1.5pi) * sin(.5pi)/(.5pi) = (-1/(1.5pi))*(2/pi)
        let l = (-1.0 / (1.5 * PI)) * (2.0 / PI);
        assert!(close(Filter::Lanczos.eval_1d(1.0), l));
        assert!(close(Filter::Lanczos.eval_1d(0.0), 1.0));
        assert!(close(Filter::Lanczos.eval_1d(2.0), 0.0));
        // blackman-harris: peak 1.0 at 0, 0.00006 at the ends, 0.21747 at x=±1
        assert!(close(Filter::BlackmanHarris.eval_1d(0.0), 1.0));
        assert!(close(Filter::BlackmanHarris.eval_1d(2.0), 0.00006));
        assert!(close(
            Filter::BlackmanHarris.eval_1d(1.0),
            0.35875 - 0.14128
        ));
        // sinc: 2/pi at 0.5, 0 at 1, -2/(3pi) at 1.5
        assert!(close(Filter::Sinc.eval_1d(0.5), 2.0 / PI));
        assert!(close(Filter::Sinc.eval_1d(1.0), 0.0));
        assert!(close(Filter::Sinc.eval_1d(1.5), -2.0 / (3.0 * PI)));
        assert_eq!(Filter::Sinc.eval_1d(2.01), 0.0);
        // bspline: 2/3 at 0, 1/6 at 1, 23/48 at .5, 1/48 at 1.5
        assert!(close(Filter::Bspline.eval_1d(0.0), 2.0 / 3.0));
        assert!(close(Filter::Bspline.eval_1d(1.0), 1.0 / 6.0));
        assert!(close(Filter::Bspline.eval_1d(0.5), 23.0 / 48.0));
        assert!(close(Filter::Bspline.eval_1d(1.5), 1.0 / 48.0));
    }

    #[test]
    fn separable_symmetric_and_zero_outside() {
        for f in Filter::ALL {
            let h = 0.5 * f.size();
            for i in 0..=20 {
                let x = -h + f.size() * i as f32 / 20.0;
                assert!(close(f.eval_1d(x), f.eval_1d(-x)), "{f:?} symmetric at {x}");
                assert!(close(f.eval(x, 0.3), f.eval_1d(x) * f.eval_1d(0.3)));
            }
            assert_eq!(f.eval(h + 0.01, 0.0), 0.0, "{f:?}");
            assert_eq!(f.eval(0.0, -h - 0.01), 0.0, "{f:?}");
            assert!(f.eval(0.0, 0.0) > 0.0);
        }
    }

    #[test]
    fn bspline_partition_of_unity() {
        // Integer-shifted cubic B-splines sum to 1: a property of the uniform basis.
        for i in 0..10 {
            let x = i as f32 / 10.0;
            let s: f32 = (-2..=2)
                .map(|k| Filter::Bspline.eval_1d(x + k as f32))
                .sum();
            assert!(close(s, 1.0), "sum {s} at {x}");
        }
    }
}
