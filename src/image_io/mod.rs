//! Image files: the renderer's linear, premultiplied RGBA film to `.exr`
//! (float or half RGBA, premultiplied as OpenEXR expects, compressed and
//! with header attributes: [`openexr`]), `.png` (8-bit sRGB,
//! un-premultiplied exactly as Sunflow's PNG writer does) and `.hdr` (Radiance
//! RGBE of the premultiplied colour, as Sunflow's HDR writer stores it).
use crate::render::Film;
use image::{DynamicImage, ImageBuffer, ImageFormat, Rgb, Rgba};
use std::path::Path;

pub mod openexr;
pub use openexr::{ExrCamera, ExrCompression, ExrMetadata, ExrOptions};

#[derive(Debug, thiserror::Error)]
pub enum ImageIoError {
    #[error("unsupported image extension {0:?} (use .exr, .png or .hdr)")]
    Extension(String),
    #[error("{0}")]
    Image(#[from] image::ImageError),
    #[error("writing OpenEXR: {0}")]
    Exr(#[from] exr::error::Error),
}

impl ImageIoError {
    /// The operating system's error inside, if that is what failed (a full
    /// disk, a missing folder), so callers can tell it from a broken image.
    pub fn io_error(&self) -> Option<&std::io::Error> {
        match self {
            ImageIoError::Image(image::ImageError::IoError(e)) => Some(e),
            ImageIoError::Exr(exr::error::Error::Io(e)) => Some(e),
            _ => None,
        }
    }
}

/// The output formats, picked from a file name's extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OutputFormat {
    Exr,
    Png,
    Hdr,
}

impl OutputFormat {
    pub fn from_path(path: &Path) -> Result<OutputFormat, ImageIoError> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .unwrap_or("")
            .to_ascii_lowercase();
        match ext.as_str() {
            "exr" => Ok(OutputFormat::Exr),
            "png" => Ok(OutputFormat::Png),
            "hdr" => Ok(OutputFormat::Hdr),
            _ => Err(ImageIoError::Extension(ext)),
        }
    }
}

/// sRGB transfer function as Sunflow's `RGBSpace.SRGB` applies it: gamma 2.4,
/// linear below 0.00304, clamped to [0, 1] (NaN encodes to 0).
pub fn srgb_encode(v: f32) -> f32 {
    if v.is_nan() || v <= 0.0 {
        0.0
    } else if v >= 1.0 {
        1.0
    } else if v <= 0.003_040_2 {
        v * 12.92
    } else {
        1.055 * v.powf(1.0 / 2.4) - 0.055
    }
}

/// Inverse of [`srgb_encode`] (used for LDR colour textures and tests).
pub fn srgb_decode(v: f32) -> f32 {
    if v <= 0.0 {
        0.0
    } else if v >= 1.0 {
        1.0
    } else if v <= 0.039_28 {
        v / 12.92
    } else {
        ((v + 0.055) / 1.055).powf(2.4)
    }
}

/// One film pixel as Sunflow's PNG writer encodes it: colour ÷ alpha, sRGB,
/// ×255 rounded and clamped; alpha = round(255·a). Alpha 0 gives black.
pub fn png_pixel(p: [f32; 4]) -> [u8; 4] {
    let a = p[3];
    let q = |v: f32| -> u8 { (srgb_encode(v / a) * 255.0 + 0.5).clamp(0.0, 255.0) as u8 };
    let alpha = (a * 255.0 + 0.5).clamp(0.0, 255.0) as u8;
    [q(p[0]), q(p[1]), q(p[2]), alpha]
}

/// Write the film; the extension picks the format. EXR: the default
/// options (ZIP, 32-bit float) and no metadata beyond `software`.
pub fn write(film: &Film, path: &Path) -> Result<(), ImageIoError> {
    write_with(film, path, &ExrOptions::default(), &ExrMetadata::default())
}

/// Write the film; the extension picks the format, `exr` and `meta` apply
/// to `.exr` files.
pub fn write_with(
    film: &Film,
    path: &Path,
    exr: &ExrOptions,
    meta: &ExrMetadata,
) -> Result<(), ImageIoError> {
    let (w, h) = (film.width(), film.height());
    match OutputFormat::from_path(path)? {
        OutputFormat::Exr => openexr::write(film, path, exr, meta)?,
        OutputFormat::Png => {
            let data: Vec<u8> = film.pixels().iter().flat_map(|p| png_pixel(*p)).collect();
            let img: ImageBuffer<Rgba<u8>, Vec<u8>> =
                ImageBuffer::from_raw(w, h, data).expect("film size");
            img.save_with_format(path, ImageFormat::Png)?;
        }
        OutputFormat::Hdr => {
            let data: Vec<f32> = film
                .pixels()
                .iter()
                .flat_map(|p| [p[0].max(0.0), p[1].max(0.0), p[2].max(0.0)])
                .collect();
            let img: ImageBuffer<Rgb<f32>, Vec<f32>> =
                ImageBuffer::from_raw(w, h, data).expect("film size");
            DynamicImage::ImageRgb32F(img).save_with_format(path, ImageFormat::Hdr)?;
        }
    }
    Ok(())
}

/// Read an image back as linear float RGBA (EXR/HDR as stored; PNG/JPEG
/// sRGB-decoded, alpha kept). Used by tests and golden comparisons.
pub fn read(path: &Path) -> Result<Film, ImageIoError> {
    let img = image::open(path)?;
    let (w, h) = (img.width(), img.height());
    let pixels: Vec<[f32; 4]> = match &img {
        DynamicImage::ImageRgb32F(_) | DynamicImage::ImageRgba32F(_) => {
            img.to_rgba32f().pixels().map(|p| p.0).collect()
        }
        _ => img
            .to_rgba8()
            .pixels()
            .map(|p| {
                let a = p[3] as f32 / 255.0;
                let c = |v: u8| srgb_decode(v as f32 / 255.0) * a;
                [c(p[0]), c(p[1]), c(p[2]), a]
            })
            .collect(),
    };
    Ok(Film::from_pixels(w, h, pixels))
}

/// Write a film as an sRGB PNG without alpha handling (debug views, diffs).
pub fn write_srgb_opaque(film: &Film, path: &Path) -> Result<(), ImageIoError> {
    let data: Vec<u8> = film
        .pixels()
        .iter()
        .flat_map(|p| {
            let q = |v: f32| (srgb_encode(v) * 255.0 + 0.5) as u8;
            [q(p[0]), q(p[1]), q(p[2])]
        })
        .collect();
    let img: ImageBuffer<Rgb<u8>, Vec<u8>> =
        ImageBuffer::from_raw(film.width(), film.height(), data).expect("film size");
    img.save_with_format(path, ImageFormat::Png)?;
    Ok(())
}

/// The film as it comes back from an 8-bit PNG written by [`write`]:
/// un-premultiplied, sRGB-encoded, quantised, clamped, then decoded and
/// premultiplied again. Golden comparisons put both sides through this.
pub fn png_roundtrip(film: &Film) -> Film {
    let px = film
        .pixels()
        .iter()
        .map(|p| {
            let q = png_pixel(*p);
            let a = q[3] as f32 / 255.0;
            let c = |v: u8| srgb_decode(v as f32 / 255.0) * a;
            [c(q[0]), c(q[1]), c(q[2]), a]
        })
        .collect();
    Film::from_pixels(film.width(), film.height(), px)
}

/// Box-downscale by an integer factor (partial blocks at the edges are
/// averaged over the pixels they have).
pub fn downscale_box(film: &Film, k: u32) -> Film {
    let k = k.max(1);
    let (w, h) = (film.width().div_ceil(k), film.height().div_ceil(k));
    let mut out = Vec::with_capacity((w * h) as usize);
    for y in 0..h {
        for x in 0..w {
            let mut s = [0.0f64; 4];
            let mut n = 0.0;
            for yy in y * k..((y + 1) * k).min(film.height()) {
                for xx in x * k..((x + 1) * k).min(film.width()) {
                    let p = film.pixel(xx, yy);
                    for c in 0..4 {
                        s[c] += p[c] as f64;
                    }
                    n += 1.0;
                }
            }
            out.push(s.map(|v| (v / n) as f32));
        }
    }
    Film::from_pixels(w, h, out)
}

/// PSNR in dB between the sRGB encodings (clamped to [0, 1]) of the RGB
/// channels of two same-sized images. Identical images give +∞.
pub fn srgb_psnr(a: &Film, b: &Film) -> f64 {
    assert_eq!(
        (a.width(), a.height()),
        (b.width(), b.height()),
        "image sizes differ"
    );
    let mut se = 0.0f64;
    for (p, q) in a.pixels().iter().zip(b.pixels()) {
        for c in 0..3 {
            let d = (srgb_encode(p[c]) - srgb_encode(q[c])) as f64;
            se += d * d;
        }
    }
    let mse = se / (a.pixels().len() as f64 * 3.0);
    if mse == 0.0 {
        f64::INFINITY
    } else {
        10.0 * (1.0 / mse).log10()
    }
}
