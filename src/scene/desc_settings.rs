//! Render settings of the scene description (`image`, `bucket`, `gi`,
//! `photons`, `trace-depths`, `override`), re-exported by [`super::desc`].
use super::desc::{Color, SourcePos};
use glam::Vec3;
use serde::Serialize;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Sampler {
    Bucket,
    Ipr,
    Fast,
    Multipass,
}

/// One of Sunflow's nine image filters (`core/filter/*`); the kernels are in
/// `render::filter`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Filter {
    /// Size 1, constant 1.
    Box,
    /// Size 2, `1 − |x|`.
    Triangle,
    /// Size 3, `e^(−x²) − e^(−9)` (Sunflow subtracts `e^(−size²)`, so the kernel is
    /// still about 0.105 at the window edge ±1.5).
    Gaussian,
    /// Size 4, Mitchell–Netravali with B = C = 1/3.
    Mitchell,
    /// Size 4, Catmull-Rom cubic, unnormalised (value 2 at 0).
    CatmullRom,
    /// Size 4, `sinc(3t)·sinc(t)` with `t = x/2`.
    Lanczos,
    /// Size 4, 4-term Blackman-Harris window stretched over [−2, 2].
    BlackmanHarris,
    /// Size 4, `sin(πx)/(πx)` truncated at ±2 (no window).
    Sinc,
    /// Size 4, uniform cubic B-spline (0.07.3).
    Bspline,
}

impl Filter {
    /// All filters, in Sunflow's registry order.
    pub const ALL: [Filter; 9] = [
        Filter::Box,
        Filter::Triangle,
        Filter::Gaussian,
        Filter::Mitchell,
        Filter::CatmullRom,
        Filter::Lanczos,
        Filter::BlackmanHarris,
        Filter::Sinc,
        Filter::Bspline,
    ];

    /// Full support width in pixels (Sunflow's filter sizes).
    pub fn size(self) -> f32 {
        match self {
            Filter::Box => 1.0,
            Filter::Triangle => 2.0,
            Filter::Gaussian => 3.0,
            _ => 4.0,
        }
    }
}

/// `image { ... }` plus the deprecated top-level `filter`. Values are the
/// effective ones: Sunflow's clamps are applied.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ImageSettings {
    /// 640 × 480 by default, each clamped to 1..=16384.
    pub width: u32,
    pub height: u32,
    pub sampler: Sampler,
    /// `aa min max`: min clamped to −4..=5, max to min..=5.
    pub aa_min: i32,
    pub aa_max: i32,
    /// Rays per sample: 1..=256; default 1 for `bucket`, 16 for `multipass`.
    pub samples: u32,
    /// Default 0.1, clamped to 0..=1.
    pub contrast: f32,
    pub filter: Filter,
    pub jitter: bool,
    /// Multipass shading cache.
    pub cache: bool,
}

impl Default for ImageSettings {
    fn default() -> Self {
        ImageSettings {
            width: 640,
            height: 480,
            sampler: Sampler::Bucket,
            aa_min: 0,
            aa_max: 0,
            samples: 1,
            contrast: 0.1,
            filter: Filter::Box,
            jitter: false,
            cache: false,
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum BucketOrder {
    Hilbert,
    Spiral,
    Column,
    Row,
    Diagonal,
    Random,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BucketSettings {
    /// Default 32, clamped to 16..=512.
    pub size: u32,
    pub order: BucketOrder,
    /// `"reverse <order>"` (also `inverse`/`invert`).
    pub reverse: bool,
}

impl Default for BucketSettings {
    fn default() -> Self {
        BucketSettings {
            size: 32,
            order: BucketOrder::Hilbert,
            reverse: false,
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum PhotonMapKind {
    Grid,
    Kd,
}

/// A global photon map (`gi { type irr-cache ... global ... }`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct GlobalPhotonMap {
    /// Default 100000.
    pub emit: u32,
    pub map: PhotonMapKind,
    /// Default 50.
    pub gather: u32,
    /// Default 0.5.
    pub radius: f32,
}

/// The global-illumination engine (`gi { type ... }`; the last block wins).
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub enum GiSettings {
    #[default]
    None,
    IrrCache {
        /// Default 256.
        samples: u32,
        /// Default 0.05.
        tolerance: f32,
        /// Defaults 0.05 and 5.0, both floored at 0.001.
        min_spacing: f32,
        max_spacing: f32,
        /// Without it, secondary bounces are path traced (final gather).
        global: Option<GlobalPhotonMap>,
    },
    Path {
        /// Default 16.
        samples: u32,
    },
    Fake {
        /// Default (0, 1, 0).
        up: Vec3,
        /// Default white, ground black. Not yet multiplied by π.
        sky: Color,
        ground: Color,
    },
    Igi {
        /// Default 64.
        samples: u32,
        /// Default 1, at least 1.
        sets: u32,
        /// Bias clamp `c` (alias `b`), default 0.00003.
        c: f32,
        /// Default 0.
        bias_samples: u32,
    },
    AmbOcc {
        bright: Color,
        dark: Color,
        /// Default 32.
        samples: u32,
        /// 0 (the default) means unlimited.
        max_dist: f32,
    },
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum CausticMap {
    /// No caustics (`none` or an unknown map name).
    None,
    Kd,
}

/// Caustic photon map (`photons { caustics ... }`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PhotonSettings {
    pub caustics: CausticMap,
    /// Photons emitted for the whole scene, default 10000.
    pub emit: u32,
    /// Default 50.
    pub gather: u32,
    /// Default 0.5.
    pub radius: f32,
    /// Cone filter constant, 1.1 (not settable from `.sc`).
    pub filter: f32,
}

impl Default for PhotonSettings {
    fn default() -> Self {
        PhotonSettings {
            caustics: CausticMap::None,
            emit: 10000,
            gather: 50,
            radius: 0.5,
            filter: 1.1,
        }
    }
}

/// `trace-depths { diff refl refr }` (negative values clamp to 0).
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct TraceDepths {
    /// Default 1.
    pub diffuse: u32,
    /// Default 4.
    pub reflection: u32,
    /// Default 4.
    pub refraction: u32,
}

impl Default for TraceDepths {
    fn default() -> Self {
        TraceDepths {
            diffuse: 1,
            reflection: 4,
            refraction: 4,
        }
    }
}

/// `override <shader> <photons>`: every hit is shaded with this shader.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct OverrideShader {
    /// Index into [`Scene::shaders`].
    pub shader: usize,
    /// Photon scattering uses it too.
    pub photons: bool,
}

/// Where the settings blocks that the resource budget names start (the last
/// `image`, `gi`, `photons`, `trace-depths` and `bucket` of a `.sc` scene);
/// `None` when the scene has none (or is `.sca`).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct SettingsPos {
    pub image: Option<SourcePos>,
    pub gi: Option<SourcePos>,
    pub photons: Option<SourcePos>,
    pub trace_depths: Option<SourcePos>,
    pub bucket: Option<SourcePos>,
}
