//! Image textures, bump/normal maps and Perlin noise (Sunflow `core/Texture.java`,
//! `core/TextureCache.java`, `core/modifiers/*`).
//!
//! - Files load through the `image` crate (png, jpg, tga, bmp, hdr; exr as an
//!   extra), the format chosen by the lower-cased extension as Sunflow does. An
//!   unknown extension or an empty image gives a black texture with a warning; a
//!   missing or undecodable file is an error.
//! - [`TextureMode::Color`]: 8-bit (and 16-bit) colour images are sRGB-decoded to
//!   linear; [`TextureMode::Linear`] (bump and normal maps) keeps the stored values.
//!   Float formats (hdr, exr) are linear in both modes.
//! - Texel rows are flipped at load so `v = 0` is the bottom row of the file.
//! - [`Texture::lookup`] wraps `u, v` by their fractional part, places the texel at
//!   `u·(w−1)`, `v·(h−1)` and blends the 4 neighbours with smoothstep weights.

use glam::{Mat3, Vec2, Vec3};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, OnceLock};

/// How texel values are decoded.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum TextureMode {
    /// Colour textures: LDR values are sRGB-encoded and get decoded to linear.
    Color,
    /// Data textures (bump, normal maps): values are used as stored.
    Linear,
}

/// A texture that could not be loaded.
#[derive(Clone, Debug, thiserror::Error)]
pub enum TextureError {
    #[error("cannot read texture {path}: {message}")]
    Io { path: PathBuf, message: String },
    #[error("cannot decode texture {path}: {message}")]
    Decode { path: PathBuf, message: String },
}

/// A decoded RGB texture in linear values, rows stored bottom-up.
#[derive(Clone, Debug, PartialEq)]
pub struct Texture {
    width: usize,
    height: usize,
    /// `texels[y * width + x]`, y = 0 is the bottom row of the image file.
    texels: Vec<Vec3>,
}

/// Sunflow's luminance weights (`Color.getLuminance`).
#[inline]
pub fn luminance(c: Vec3) -> f32 {
    0.2989 * c.x + 0.5866 * c.y + 0.1145 * c.z
}

/// Exact sRGB decode of an encoded value in [0, 1].
#[inline]
pub fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// 8-bit sRGB decode table.
pub fn srgb8_lut() -> &'static [f32; 256] {
    static LUT: OnceLock<[f32; 256]> = OnceLock::new();
    LUT.get_or_init(|| std::array::from_fn(|i| srgb_to_linear(i as f32 / 255.0)))
}

/// Sunflow's `MathUtils.frac`: `x − trunc(x)`, plus 1 for negative `x` (so −1 → 1).
#[inline]
fn frac(x: f32) -> f32 {
    if x < 0.0 {
        x - x.trunc() + 1.0
    } else {
        x - x.trunc()
    }
}

impl Texture {
    /// A 1×1 black texture (what Sunflow substitutes for unusable images).
    pub fn black() -> Texture {
        Texture {
            width: 1,
            height: 1,
            texels: vec![Vec3::ZERO],
        }
    }

    /// Build from linear texels given bottom row first (`texels[y * width + x]`).
    pub fn from_texels(width: usize, height: usize, texels: Vec<Vec3>) -> Texture {
        assert!(width > 0 && height > 0 && texels.len() == width * height);
        Texture {
            width,
            height,
            texels,
        }
    }

    /// Load an image file, decoding as `mode` says.
    pub fn load(path: &Path, mode: TextureMode) -> Result<Texture, TextureError> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(|e| e.to_ascii_lowercase())
            .unwrap_or_default();
        let format = match ext.as_str() {
            "png" => image::ImageFormat::Png,
            "jpg" | "jpeg" => image::ImageFormat::Jpeg,
            "tga" => image::ImageFormat::Tga,
            "bmp" => image::ImageFormat::Bmp,
            "hdr" => image::ImageFormat::Hdr,
            "exr" => image::ImageFormat::OpenExr,
            _ => {
                tracing::warn!(path = %path.display(), "unsupported texture format, using black");
                return Ok(Texture::black());
            }
        };
        let file = std::fs::File::open(path).map_err(|e| TextureError::Io {
            path: path.to_owned(),
            message: e.to_string(),
        })?;
        let reader = image::ImageReader::with_format(std::io::BufReader::new(file), format);
        let img = reader.decode().map_err(|e| TextureError::Decode {
            path: path.to_owned(),
            message: e.to_string(),
        })?;
        let mut tex = Texture::from_image(&img, mode);
        if format == image::ImageFormat::Hdr {
            tex.rgbe_half_step();
        }
        Ok(tex)
    }

    /// The `image` crate decodes an RGBE mantissa m as `m·2^(e−136)`; Sunflow (like
    /// Radiance) uses the centre of the quantisation step, `(m + 0.5)·2^(e−136)`.
    /// Measured on a spherical-camera view of `sky_tiny.hdr`, the plain decode came
    /// out 0.13% darker than Sunflow. The step is recovered from the largest
    /// channel, whose mantissa an RGBE encoder keeps in 128..=255.
    fn rgbe_half_step(&mut self) {
        for c in &mut self.texels {
            let m = c.max_element();
            if m > 0.0 && m.is_finite() {
                // 2^(floor(log2 m) − 7), built from m's exponent bits.
                let step = f32::from_bits(m.to_bits() & 0x7f80_0000) / 128.0;
                *c += Vec3::splat(0.5 * step);
            }
        }
    }

    /// Convert a decoded image (top row first) to a texture.
    pub fn from_image(img: &image::DynamicImage, mode: TextureMode) -> Texture {
        use image::DynamicImage as D;
        let (w, h) = (img.width() as usize, img.height() as usize);
        if w == 0 || h == 0 {
            tracing::warn!("empty texture image, using black");
            return Texture::black();
        }
        let mut texels = vec![Vec3::ZERO; w * h];
        let decode8 = mode == TextureMode::Color;
        match img {
            D::ImageLuma8(_) | D::ImageLumaA8(_) | D::ImageRgb8(_) | D::ImageRgba8(_) => {
                let rgb = img.to_rgb8();
                let lut = srgb8_lut();
                for (x, y, p) in rgb.enumerate_pixels() {
                    let c = if decode8 {
                        Vec3::new(lut[p[0] as usize], lut[p[1] as usize], lut[p[2] as usize])
                    } else {
                        Vec3::new(p[0] as f32, p[1] as f32, p[2] as f32) / 255.0
                    };
                    texels[(h - 1 - y as usize) * w + x as usize] = c;
                }
            }
            D::ImageRgb32F(_) | D::ImageRgba32F(_) => {
                let rgb = img.to_rgb32f();
                for (x, y, p) in rgb.enumerate_pixels() {
                    texels[(h - 1 - y as usize) * w + x as usize] = Vec3::new(p[0], p[1], p[2]);
                }
            }
            _ => {
                // 16-bit integer images: decode with the exact curve instead of the 8-bit LUT.
                let rgb = img.to_rgb32f();
                for (x, y, p) in rgb.enumerate_pixels() {
                    let c = Vec3::new(p[0], p[1], p[2]);
                    texels[(h - 1 - y as usize) * w + x as usize] = if decode8 {
                        Vec3::new(
                            srgb_to_linear(c.x),
                            srgb_to_linear(c.y),
                            srgb_to_linear(c.z),
                        )
                    } else {
                        c
                    };
                }
            }
        }
        Texture {
            width: w,
            height: h,
            texels,
        }
    }

    pub fn width(&self) -> usize {
        self.width
    }

    pub fn height(&self) -> usize {
        self.height
    }

    /// Texel (x, y), y counted from the bottom row.
    #[inline]
    pub fn texel(&self, x: usize, y: usize) -> Vec3 {
        self.texels[y * self.width + x]
    }

    /// Filtered colour at (u, v): wrap, then smoothstep-weighted bilinear blend of
    /// the 4 texels around `(u·(w−1), v·(h−1))`, wrapping at the right/top edge.
    #[inline]
    pub fn lookup(&self, u: f32, v: f32) -> Vec3 {
        let dx = frac(u) * (self.width - 1) as f32;
        let dy = frac(v) * (self.height - 1) as f32;
        let ix0 = (dx as usize).min(self.width - 1);
        let iy0 = (dy as usize).min(self.height - 1);
        let ix1 = (ix0 + 1) % self.width;
        let iy1 = (iy0 + 1) % self.height;
        let s = smoothstep(dx - ix0 as f32);
        let t = smoothstep(dy - iy0 as f32);
        self.texel(ix0, iy0) * ((1.0 - s) * (1.0 - t))
            + self.texel(ix0, iy1) * ((1.0 - s) * t)
            + self.texel(ix1, iy0) * (s * (1.0 - t))
            + self.texel(ix1, iy1) * (s * t)
    }

    /// Luminance of the filtered colour at (u, v).
    #[inline]
    pub fn luminance(&self, u: f32, v: f32) -> f32 {
        luminance(self.lookup(u, v))
    }
}

#[inline]
fn smoothstep(t: f32) -> f32 {
    t * t * (3.0 - 2.0 * t)
}

/// Bump-mapped shading normal (Sunflow 0.07.3 `Texture.getBump`): luminance `b0` at
/// (u, v), `bx` one texel right, `by` one texel up; the new normal is
/// `normalize(basis · (scale·(b0 − bx), scale·(b0 − by), 1))`, so black is the
/// lowest point. `basis` columns are (u-tangent, v-tangent, normal).
#[inline]
pub fn bump_normal(tex: &Texture, uv: Vec2, scale: f32, basis: Mat3) -> Vec3 {
    let du = 1.0 / tex.width() as f32;
    let dv = 1.0 / tex.height() as f32;
    let b0 = tex.luminance(uv.x, uv.y);
    let bx = tex.luminance(uv.x + du, uv.y);
    let by = tex.luminance(uv.x, uv.y + dv);
    (basis * Vec3::new(scale * (b0 - bx), scale * (b0 - by), 1.0)).normalize()
}

/// Normal-mapped shading normal: texel RGB → `(2r−1, 2g−1, 2b−1)` in the tangent
/// basis (columns u-tangent, v-tangent, normal), normalised.
#[inline]
pub fn normal_map_normal(tex: &Texture, uv: Vec2, basis: Mat3) -> Vec3 {
    let c = tex.lookup(uv.x, uv.y);
    (basis * (2.0 * c - Vec3::ONE)).normalize()
}

type CacheCell = Arc<OnceLock<Result<Arc<Texture>, TextureError>>>;

/// Thread-safe texture cache keyed by resolved path and mode: each file is decoded
/// once per cache (one cache per scene build). Sunflow keys by path alone, so a file
/// used both as a colour texture and as a bump map would get whichever decoding came
/// first; keying by mode as well avoids that.
#[derive(Default)]
pub struct TextureCache {
    entries: Mutex<HashMap<(PathBuf, TextureMode), CacheCell>>,
}

impl TextureCache {
    pub fn new() -> TextureCache {
        TextureCache::default()
    }

    /// The texture at `path` (canonicalised when possible), loading it on first use.
    /// Concurrent callers for the same file wait for a single load.
    pub fn get(&self, path: &Path, mode: TextureMode) -> Result<Arc<Texture>, TextureError> {
        let key = std::fs::canonicalize(path).unwrap_or_else(|_| path.to_owned());
        let cell = {
            let mut map = self.entries.lock().unwrap_or_else(|e| e.into_inner());
            map.entry((key.clone(), mode)).or_default().clone()
        };
        cell.get_or_init(|| Texture::load(&key, mode).map(Arc::new))
            .clone()
    }

    /// Number of distinct (path, mode) entries requested so far.
    pub fn len(&self) -> usize {
        self.entries.lock().unwrap_or_else(|e| e.into_inner()).len()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

// ---------------------------------------------------------------------------
// Perlin noise (Ken Perlin's "improved noise", 2002) and the perlin modifier.

/// Perlin's reference permutation of 0..=255.
const PERM: [u8; 256] = [
    151, 160, 137, 91, 90, 15, 131, 13, 201, 95, 96, 53, 194, 233, 7, 225, 140, 36, 103, 30, 69,
    142, 8, 99, 37, 240, 21, 10, 23, 190, 6, 148, 247, 120, 234, 75, 0, 26, 197, 62, 94, 252, 219,
    203, 117, 35, 11, 32, 57, 177, 33, 88, 237, 149, 56, 87, 174, 20, 125, 136, 171, 168, 68, 175,
    74, 165, 71, 134, 139, 48, 27, 166, 77, 146, 158, 231, 83, 111, 229, 122, 60, 211, 133, 230,
    220, 105, 92, 41, 55, 46, 245, 40, 244, 102, 143, 54, 65, 25, 63, 161, 1, 216, 80, 73, 209, 76,
    132, 187, 208, 89, 18, 169, 200, 196, 135, 130, 116, 188, 159, 86, 164, 100, 109, 198, 173,
    186, 3, 64, 52, 217, 226, 250, 124, 123, 5, 202, 38, 147, 118, 126, 255, 82, 85, 212, 207, 206,
    59, 227, 47, 16, 58, 17, 182, 189, 28, 42, 223, 183, 170, 213, 119, 248, 152, 2, 44, 154, 163,
    70, 221, 153, 101, 155, 167, 43, 172, 9, 129, 22, 39, 253, 19, 98, 108, 110, 79, 113, 224, 232,
    178, 185, 112, 104, 218, 246, 97, 228, 251, 34, 242, 193, 238, 210, 144, 12, 191, 179, 162,
    241, 81, 51, 145, 235, 249, 14, 239, 107, 49, 192, 214, 31, 181, 199, 106, 157, 184, 84, 204,
    176, 115, 121, 50, 45, 127, 4, 150, 254, 138, 236, 205, 93, 222, 114, 67, 29, 24, 72, 243, 141,
    128, 195, 78, 66, 215, 61, 156, 180,
];

#[inline]
fn hash(i: usize) -> usize {
    PERM[i & 255] as usize
}

#[inline]
fn fade(t: f32) -> f32 {
    t * t * t * (t * (t * 6.0 - 15.0) + 10.0)
}

#[inline]
fn lerp(t: f32, a: f32, b: f32) -> f32 {
    a + t * (b - a)
}

/// Dot product of (x, y, z) with one of the 12 cube-edge gradients picked by `h`.
#[inline]
fn grad(h: usize, x: f32, y: f32, z: f32) -> f32 {
    let h = h & 15;
    let a = if h < 8 { x } else { y };
    let b = if h < 4 {
        y
    } else if h == 12 || h == 14 {
        x
    } else {
        z
    };
    (if h & 1 == 0 { a } else { -a }) + (if h & 2 == 0 { b } else { -b })
}

/// Signed 3D gradient noise in about [−1, 1], 0 at integer lattice points.
pub fn snoise(x: f32, y: f32, z: f32) -> f32 {
    let (fx, fy, fz) = (x.floor(), y.floor(), z.floor());
    let (xi, yi, zi) = (
        (fx as i32 & 255) as usize,
        (fy as i32 & 255) as usize,
        (fz as i32 & 255) as usize,
    );
    let (x, y, z) = (x - fx, y - fy, z - fz);
    let (u, v, w) = (fade(x), fade(y), fade(z));
    let a = hash(xi) + yi;
    let aa = hash(a) + zi;
    let ab = hash(a + 1) + zi;
    let b = hash(xi + 1) + yi;
    let ba = hash(b) + zi;
    let bb = hash(b + 1) + zi;
    lerp(
        w,
        lerp(
            v,
            lerp(u, grad(hash(aa), x, y, z), grad(hash(ba), x - 1.0, y, z)),
            lerp(
                u,
                grad(hash(ab), x, y - 1.0, z),
                grad(hash(bb), x - 1.0, y - 1.0, z),
            ),
        ),
        lerp(
            v,
            lerp(
                u,
                grad(hash(aa + 1), x, y, z - 1.0),
                grad(hash(ba + 1), x - 1.0, y, z - 1.0),
            ),
            lerp(
                u,
                grad(hash(ab + 1), x, y - 1.0, z - 1.0),
                grad(hash(bb + 1), x - 1.0, y - 1.0, z - 1.0),
            ),
        ),
    )
}

/// Noise at frequency `freq` of a point rotated off the lattice axes (the rotation and
/// the +100 offset follow Perlin's bumpy-surface demo that Sunflow's modifier uses).
pub fn rotated_noise(x: f64, y: f64, z: f64, freq: f64) -> f64 {
    let x1 = 0.707 * x - 0.707 * z;
    let z1 = 0.707 * x + 0.707 * z;
    let y1 = 0.707 * x1 + 0.707 * y;
    let x1 = 0.707 * x1 - 0.707 * y;
    f64::from(snoise(
        (freq * x1 + 100.0) as f32,
        (freq * y1) as f32,
        (freq * z1) as f32,
    ))
}

/// `−0.5 + Σ |noise(p, f)| / f` over octaves `f = freq, 2·freq, …` while `f ≤ max_freq`.
pub fn turbulence(x: f64, y: f64, z: f64, freq: f64, max_freq: f64) -> f64 {
    let mut t = -0.5;
    let mut f = freq;
    while f <= max_freq {
        t += (rotated_noise(x, y, z, f) / f).abs();
        f *= 2.0;
    }
    t
}

/// Octave bound of Sunflow's perlin modifier (`300/256`), so its turbulence is one octave.
pub const PERLIN_MODIFIER_MAX_FREQ: f64 = 300.0 / 256.0;

fn stripes(x: f64, f: f64) -> f64 {
    let t = 0.5 + 0.5 * (f * 2.0 * std::f64::consts::PI * x).sin();
    t * t - 0.5
}

/// The perlin modifier's height function at a (size-scaled) object-space point:
/// 0 → `0.03·noise(p, 8)`, 1 → `0.01·stripes(x + 2·turbulence, 1.6)`,
/// anything else → `−0.1·turbulence`.
pub fn perlin_height(function: i32, x: f64, y: f64, z: f64) -> f64 {
    match function {
        0 => 0.03 * rotated_noise(x, y, z, 8.0),
        1 => {
            0.01 * stripes(
                x + 2.0 * turbulence(x, y, z, 1.0, PERLIN_MODIFIER_MAX_FREQ),
                1.6,
            )
        }
        _ => -0.1 * turbulence(x, y, z, 1.0, PERLIN_MODIFIER_MAX_FREQ),
    }
}

/// The perlin modifier's perturbed normal in object space: the height gradient by
/// forward differences (step 1e-4) at `p_obj·size`, times `scale`, is subtracted from
/// the object-space normal `n_obj`, which is then normalised. The caller transforms
/// it back to world space and rebuilds the shading basis.
pub fn perlin_normal(function: i32, size: f32, scale: f32, p_obj: Vec3, n_obj: Vec3) -> Vec3 {
    const STEP: f64 = 1e-4;
    let p = (p_obj * size).as_dvec3();
    let f0 = perlin_height(function, p.x, p.y, p.z);
    let fx = perlin_height(function, p.x + STEP, p.y, p.z);
    let fy = perlin_height(function, p.x, p.y + STEP, p.z);
    let fz = perlin_height(function, p.x, p.y, p.z + STEP);
    let s = f64::from(scale) / STEP;
    let n = n_obj.as_dvec3() - s * glam::DVec3::new(fx - f0, fy - f0, fz - f0);
    n.as_vec3().normalize()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn permutation_is_a_permutation() {
        let mut seen = [false; 256];
        for &p in PERM.iter() {
            assert!(!seen[p as usize]);
            seen[p as usize] = true;
        }
    }

    #[test]
    #[allow(clippy::approx_constant)]
    fn improved_noise_reference_value() {
        // The value Perlin's reference implementation gives at (3.14, 42, 7).
        assert!((snoise(3.14, 42.0, 7.0) - 0.136_919_96).abs() < 1e-5);
    }
}
