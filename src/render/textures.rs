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
use image::ImageDecoder;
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
    /// Refused from the header, before decoding.
    #[error("texture {path} is {width} x {height}: decoding it needs about {}, limit {}",
        crate::render::budget::human_bytes(*.bytes), crate::render::budget::human_bytes(*.limit))]
    TooLarge {
        path: PathBuf,
        width: u32,
        height: u32,
        bytes: u64,
        limit: u64,
    },
}

/// Texel storage. 8-bit images keep their bytes (3 per texel) and decode
/// through a 256-entry table on lookup, which gives exactly the values a
/// float copy would hold; 16-bit and float images keep linear f32.
#[derive(Clone, Debug, PartialEq)]
enum Texels {
    /// RGB bytes, `data[3 * (y * width + x)..]`, and the decode table.
    Rgb8 {
        data: Vec<u8>,
        lut: &'static [f32; 256],
    },
    /// Linear RGB, `data[3 * (y * width + x)..]`.
    Float(Vec<f32>),
}

/// A decoded RGB texture in linear values, rows stored bottom-up.
#[derive(Clone, Debug, PartialEq)]
pub struct Texture {
    width: usize,
    height: usize,
    /// y = 0 is the bottom row of the image file.
    texels: Texels,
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

/// 8-bit values as stored (`v / 255`), for bump and normal maps.
fn linear8_lut() -> &'static [f32; 256] {
    static LUT: OnceLock<[f32; 256]> = OnceLock::new();
    LUT.get_or_init(|| std::array::from_fn(|i| i as f32 / 255.0))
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

/// The image format a texture file is read as: by its lower-cased
/// extension, as Sunflow does; `None` for formats it does not read.
fn format_of(path: &Path) -> Option<image::ImageFormat> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase())
        .unwrap_or_default();
    Some(match ext.as_str() {
        "png" => image::ImageFormat::Png,
        "jpg" | "jpeg" => image::ImageFormat::Jpeg,
        "tga" => image::ImageFormat::Tga,
        "bmp" => image::ImageFormat::Bmp,
        "hdr" => image::ImageFormat::Hdr,
        "exr" => image::ImageFormat::OpenExr,
        _ => return None,
    })
}

/// What a texture file's header says, read without decoding the pixels.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TextureHeader {
    pub width: u32,
    pub height: u32,
    /// Bytes per pixel of the decoder's output.
    pub decoded_bytes_per_pixel: u64,
    /// 8 bits per channel (stored compactly).
    pub eight_bit: bool,
}

impl TextureHeader {
    pub fn texels(&self) -> u64 {
        u64::from(self.width) * u64::from(self.height)
    }
    /// Memory the loaded texture keeps: 3 bytes per texel for 8-bit images,
    /// 12 (linear f32 RGB) for the others.
    pub fn stored_bytes(&self) -> u64 {
        let per = if self.eight_bit { 3 } else { 12 };
        self.texels().saturating_mul(per)
    }
    /// The decoder's output buffer (freed once the texture is stored).
    pub fn decoder_bytes(&self) -> u64 {
        self.texels().saturating_mul(self.decoded_bytes_per_pixel)
    }
    /// Peak while loading: the decoder's buffer and the stored copy.
    pub fn decode_bytes(&self) -> u64 {
        self.decoder_bytes().saturating_add(self.stored_bytes())
    }
}

/// The header of the texture at `path`; `None` when its format is not one
/// textures read, or the file cannot be opened or its header parsed.
pub fn header(path: &Path) -> Option<TextureHeader> {
    let format = format_of(path)?;
    let file = std::fs::File::open(path).ok()?;
    let mut reader = image::ImageReader::with_format(std::io::BufReader::new(file), format);
    // Only the header is read: no limit needed to learn the size.
    reader.no_limits();
    header_of(&reader.into_decoder().ok()?)
}

fn header_of(d: &impl ImageDecoder) -> Option<TextureHeader> {
    let (width, height) = d.dimensions();
    let c = d.color_type();
    let eight_bit = matches!(
        c,
        image::ColorType::L8
            | image::ColorType::La8
            | image::ColorType::Rgb8
            | image::ColorType::Rgba8
    );
    Some(TextureHeader {
        width,
        height,
        decoded_bytes_per_pixel: u64::from(c.bytes_per_pixel()),
        eight_bit,
    })
}

/// The default decode limit of [`Texture::load`] and [`TextureCache::new`]:
/// what the machine can hold at all (the scene budget checks the real one).
fn default_limit() -> u64 {
    crate::render::budget::Limits::impossible().max_memory_bytes
}

impl Texture {
    /// A 1×1 black texture (what Sunflow substitutes for unusable images).
    pub fn black() -> Texture {
        Texture {
            width: 1,
            height: 1,
            texels: Texels::Float(vec![0.0; 3]),
        }
    }

    /// Build from linear texels given bottom row first (`texels[y * width + x]`).
    pub fn from_texels(width: usize, height: usize, texels: Vec<Vec3>) -> Texture {
        assert!(width > 0 && height > 0 && texels.len() == width * height);
        Texture {
            width,
            height,
            texels: Texels::Float(texels.iter().flat_map(|c| c.to_array()).collect()),
        }
    }

    /// Load an image file, decoding as `mode` says.
    pub fn load(path: &Path, mode: TextureMode) -> Result<Texture, TextureError> {
        Texture::load_limited(path, mode, default_limit())
    }

    /// [`load`](Self::load) that refuses, from the header and before any
    /// pixel is decoded, an image whose decoding needs more than `max_bytes`.
    pub fn load_limited(
        path: &Path,
        mode: TextureMode,
        max_bytes: u64,
    ) -> Result<Texture, TextureError> {
        let Some(format) = format_of(path) else {
            tracing::warn!(path = %path.display(), "unsupported texture format, using black");
            return Ok(Texture::black());
        };
        let file = std::fs::File::open(path).map_err(|e| TextureError::Io {
            path: path.to_owned(),
            message: e.to_string(),
        })?;
        let decode_err = |e: image::ImageError| TextureError::Decode {
            path: path.to_owned(),
            message: e.to_string(),
        };
        let mut reader = image::ImageReader::with_format(std::io::BufReader::new(file), format);
        reader.no_limits();
        let mut decoder = reader.into_decoder().map_err(decode_err)?;
        let Some(h) = header_of(&decoder) else {
            return Ok(Texture::black());
        };
        if h.decode_bytes() > max_bytes {
            return Err(TextureError::TooLarge {
                path: path.to_owned(),
                width: h.width,
                height: h.height,
                bytes: h.decode_bytes(),
                limit: max_bytes,
            });
        }
        // Second guard: the decoder itself may not allocate beyond it.
        let mut limits = image::Limits::default();
        limits.max_image_width = Some(h.width);
        limits.max_image_height = Some(h.height);
        limits.max_alloc = Some(max_bytes);
        decoder.set_limits(limits).map_err(decode_err)?;
        let img = image::DynamicImage::from_decoder(decoder).map_err(decode_err)?;
        let mut tex = Texture::from_owned(img, mode);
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
        let Texels::Float(data) = &mut self.texels else {
            return;
        };
        for c in data.chunks_exact_mut(3) {
            let m = c[0].max(c[1]).max(c[2]);
            if m > 0.0 && m.is_finite() {
                // 2^(floor(log2 m) − 7), built from m's exponent bits.
                let step = f32::from_bits(m.to_bits() & 0x7f80_0000) / 128.0;
                for v in c.iter_mut() {
                    *v += 0.5 * step;
                }
            }
        }
    }

    /// Convert a decoded image (top row first) to a texture.
    pub fn from_image(img: &image::DynamicImage, mode: TextureMode) -> Texture {
        Texture::from_owned(img.clone(), mode)
    }

    /// [`from_image`](Self::from_image) that reuses the decoder's buffer
    /// where it already has the stored layout (RGB8, RGB32F).
    fn from_owned(img: image::DynamicImage, mode: TextureMode) -> Texture {
        use image::DynamicImage as D;
        let (w, h) = (img.width() as usize, img.height() as usize);
        if w == 0 || h == 0 {
            tracing::warn!("empty texture image, using black");
            return Texture::black();
        }
        let texels = match img {
            D::ImageLuma8(_) | D::ImageLumaA8(_) | D::ImageRgb8(_) | D::ImageRgba8(_) => {
                let mut data = img.into_rgb8().into_raw();
                flip_rows(&mut data, 3 * w);
                let lut = match mode {
                    TextureMode::Color => srgb8_lut(),
                    TextureMode::Linear => linear8_lut(),
                };
                Texels::Rgb8 { data, lut }
            }
            D::ImageRgb32F(_) | D::ImageRgba32F(_) => {
                let mut data = img.into_rgb32f().into_raw();
                flip_rows(&mut data, 3 * w);
                Texels::Float(data)
            }
            _ => {
                // 16-bit integer images: decode with the exact curve instead of the 8-bit LUT.
                let mut data = img.into_rgb32f().into_raw();
                if mode == TextureMode::Color {
                    for v in &mut data {
                        *v = srgb_to_linear(*v);
                    }
                }
                flip_rows(&mut data, 3 * w);
                Texels::Float(data)
            }
        };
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

    /// Bytes the texels take (3 per texel for 8-bit images, 12 otherwise).
    pub fn memory_bytes(&self) -> usize {
        match &self.texels {
            Texels::Rgb8 { data, .. } => data.len(),
            Texels::Float(d) => d.len() * 4,
        }
    }

    /// Texel (x, y), y counted from the bottom row.
    #[inline]
    pub fn texel(&self, x: usize, y: usize) -> Vec3 {
        let i = 3 * (y * self.width + x);
        match &self.texels {
            Texels::Rgb8 { data, lut } => {
                let p = &data[i..i + 3];
                Vec3::new(lut[p[0] as usize], lut[p[1] as usize], lut[p[2] as usize])
            }
            Texels::Float(d) => Vec3::new(d[i], d[i + 1], d[i + 2]),
        }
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

/// Reverse the order of the rows (`row` values each) in place: files store
/// the top row first, textures the bottom row.
fn flip_rows<T>(data: &mut [T], row: usize) {
    let rows = data.len() / row;
    for y in 0..rows / 2 {
        let (top, bottom) = data.split_at_mut((rows - 1 - y) * row);
        top[y * row..(y + 1) * row].swap_with_slice(&mut bottom[..row]);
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
pub struct TextureCache {
    entries: Mutex<HashMap<(PathBuf, TextureMode), CacheCell>>,
    /// Decode limit per texture ([`Texture::load_limited`]).
    max_bytes: u64,
}

impl Default for TextureCache {
    fn default() -> TextureCache {
        TextureCache::with_limit(default_limit())
    }
}

impl TextureCache {
    pub fn new() -> TextureCache {
        TextureCache::default()
    }

    /// A cache that refuses any texture whose decoding needs more than
    /// `max_bytes` (checked from the header).
    pub fn with_limit(max_bytes: u64) -> TextureCache {
        TextureCache {
            entries: Mutex::default(),
            max_bytes,
        }
    }

    /// The texture at `path` (canonicalised when possible), loading it on first use.
    /// Concurrent callers for the same file wait for a single load.
    pub fn get(&self, path: &Path, mode: TextureMode) -> Result<Arc<Texture>, TextureError> {
        let key = std::fs::canonicalize(path).unwrap_or_else(|_| path.to_owned());
        let cell = {
            let mut map = self.entries.lock().unwrap_or_else(|e| e.into_inner());
            map.entry((key.clone(), mode)).or_default().clone()
        };
        cell.get_or_init(|| Texture::load_limited(&key, mode, self.max_bytes).map(Arc::new))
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
