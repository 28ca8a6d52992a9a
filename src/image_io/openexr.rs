//! OpenEXR output for compositing tools, written with the `exr` crate:
//! one part, scanlines in increasing Y order (what Nuke, OpenImageIO and
//! friends read fastest for whole frames; tiles only pay off for huge
//! textures read piecewise, so none are written), channels R, G, B, A of
//! the linear, premultiplied film, ZIP (16-line blocks) by default, 32-bit
//! float or half.
//!
//! Header: `software` (sunfarm and its version), `owner` (the job's or
//! scene's name), `comments` (the scene file), `capDate` and `utcOffset`
//! (when the image was finished, UTC), `renderTime` (seconds, a float
//! attribute many renderers write), `chromaticities` (Rec. 709 / sRGB
//! primaries, D65: Sunflow's linear RGB), and for pinhole and thin-lens
//! cameras `worldToCamera` and `screenWindowWidth`/`screenWindowCenter`.
use crate::render::Film;
use crate::scene::{CameraDesc, Lens};
use exr::meta::attribute::Chromaticities;
use exr::prelude::{
    AttributeValue, Blocks, Encoding, Image, ImageAttributes, IntegerBounds, Layer,
    LayerAttributes, LineOrder, SpecificChannels, Text, Vec2, WritableImage,
};
use glam::{Mat4, Vec3};
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::time::SystemTime;

/// Pixel compression of written EXR files (`--exr-compression`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum ExrCompression {
    /// No compression: largest files, fastest to write.
    None,
    /// Run-length: lossless, fast, weak on rendered noise.
    Rle,
    /// ZIP per scanline: lossless.
    Zips,
    /// ZIP per 16 scanlines: lossless, the usual choice for renders.
    #[default]
    Zip,
    /// Wavelet + Huffman: lossless, often smallest for noisy renders.
    Piz,
    /// Lossy for 32-bit float (rounded to 24 bits), lossless for half.
    Pxr24,
    /// Lossy 4×4 blocks; compresses half channels only (float stays raw).
    B44,
    /// B44 with flat areas packed smaller; half channels only.
    B44a,
}

impl ExrCompression {
    fn to_exr(self) -> exr::prelude::Compression {
        use exr::prelude::Compression as C;
        match self {
            ExrCompression::None => C::Uncompressed,
            ExrCompression::Rle => C::RLE,
            ExrCompression::Zips => C::ZIP1,
            ExrCompression::Zip => C::ZIP16,
            ExrCompression::Piz => C::PIZ,
            ExrCompression::Pxr24 => C::PXR24,
            ExrCompression::B44 => C::B44,
            ExrCompression::B44a => C::B44A,
        }
    }
}

/// How EXR files are written (`--exr-compression`, `--exr-half`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ExrOptions {
    pub compression: ExrCompression,
    /// 16-bit half floats instead of 32-bit floats (half the size; about
    /// three significant digits, values above 65504 become infinite).
    pub half: bool,
    /// Compress blocks on all cores (`sunfarm render`); the farm compresses
    /// on its assembly thread so renders keep the cores.
    pub parallel: bool,
}

/// The camera as the EXR header describes it, taken from the scene at
/// submission (stored with the job) or before a `sunfarm render`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ExrCamera {
    /// `worldToCamera`, in the file's order: OpenEXR (Imath) matrices
    /// multiply row vectors, and its camera space looks down +z with +x
    /// right and +y up, where Sunflow's looks down −z.
    pub world_to_camera: [f32; 16],
    /// `screenWindowWidth` and `screenWindowCenter`: the image plane at
    /// distance 1 (perspective lenses only).
    pub screen_window: Option<(f32, [f32; 2])>,
}

impl ExrCamera {
    /// From a scene camera at its shutter-open position.
    pub fn from_desc(desc: &CameraDesc) -> ExrCamera {
        let sunflow_w2c = desc.transform.first().inverse();
        // Sunflow camera space (−z forward) to OpenEXR's (+z forward).
        let flip = Mat4::from_scale(Vec3::new(1.0, 1.0, -1.0));
        let w2c = flip * sunflow_w2c;
        // Imath's rows are glam's columns (row vectors vs column vectors).
        let world_to_camera = w2c.to_cols_array();
        let screen_window = match desc.lens {
            Lens::Pinhole { fov, shift, .. } | Lens::Thinlens { fov, shift, .. } => {
                Some((2.0 * (fov.to_radians() * 0.5).tan(), [shift.x, shift.y]))
            }
            Lens::Fisheye | Lens::Spherical => None,
        };
        ExrCamera {
            world_to_camera,
            screen_window,
        }
    }
}

/// Where an image came from, for the EXR header.
#[derive(Clone, Debug, Default)]
pub struct ExrMetadata {
    /// `owner`: the job's name (or the scene's file name).
    pub owner: Option<String>,
    /// The scene file, named in `comments`.
    pub scene: Option<String>,
    /// `renderTime`, in seconds.
    pub render_seconds: Option<f64>,
    /// `capDate`: when the image was finished.
    pub finished: Option<SystemTime>,
    pub camera: Option<ExrCamera>,
}

/// EXR text attribute: UTF-8 bytes (what OpenImageIO reads), without NULs.
fn text(s: &str) -> Text {
    let bytes: Vec<u8> = s.bytes().filter(|&b| b != 0).collect();
    Text::from_slice_unchecked(&bytes)
}

/// `YYYY:MM:DD hh:mm:ss`, the `capDate` format, in UTC.
pub fn cap_date(t: SystemTime) -> String {
    // RFC 3339 `2024-05-06T07:08:09Z` → `2024:05:06 07:08:09`.
    let rfc = humantime::format_rfc3339_seconds(t).to_string();
    let (date, time) = rfc.split_once('T').unwrap_or((&rfc, ""));
    format!("{} {}", date.replace('-', ":"), time.trim_end_matches('Z'))
}

fn layer_attributes(meta: &ExrMetadata) -> LayerAttributes {
    let mut attrs = LayerAttributes {
        software_name: Some(text(&format!("sunfarm {}", env!("CARGO_PKG_VERSION")))),
        owner: meta.owner.as_deref().map(text),
        comments: meta
            .scene
            .as_deref()
            .map(|s| text(&format!("Sunflow scene {s}, rendered by sunfarm"))),
        ..LayerAttributes::default()
    };
    if let Some(t) = meta.finished {
        attrs.capture_date = Some(text(&cap_date(t)));
        attrs.utc_offset = Some(0.0);
    }
    if let Some(seconds) = meta.render_seconds {
        attrs
            .other
            .insert(text("renderTime"), AttributeValue::F32(seconds as f32));
    }
    if let Some(camera) = &meta.camera {
        attrs.world_to_camera = Some(camera.world_to_camera);
        if let Some((width, [cx, cy])) = camera.screen_window {
            attrs.screen_window_width = width;
            attrs.screen_window_center = Vec2(cx, cy);
        }
    }
    attrs
}

/// Rec. 709 primaries with a D65 white point.
fn rec709() -> Chromaticities {
    Chromaticities {
        red: Vec2(0.64, 0.33),
        green: Vec2(0.30, 0.60),
        blue: Vec2(0.15, 0.06),
        white: Vec2(0.3127, 0.3290),
    }
}

/// Writes the film as a scanline OpenEXR file.
pub fn write(
    film: &Film,
    path: &Path,
    options: &ExrOptions,
    meta: &ExrMetadata,
) -> Result<(), exr::error::Error> {
    let (w, h) = (film.width() as usize, film.height() as usize);
    let pixels = film.pixels();
    let encoding = Encoding {
        compression: options.compression.to_exr(),
        blocks: Blocks::ScanLines,
        line_order: LineOrder::Increasing,
    };
    let attrs = layer_attributes(meta);
    let mut shared = ImageAttributes::new(IntegerBounds::from_dimensions((w, h)));
    shared.chromaticities = Some(rec709());
    let at = |v: Vec2<usize>| pixels[v.1 * w + v.0];
    // One body for both sample types.
    macro_rules! write_with {
        ($convert:expr) => {{
            let channels = SpecificChannels::rgba(|v: Vec2<usize>| {
                let p = at(v);
                (
                    $convert(p[0]),
                    $convert(p[1]),
                    $convert(p[2]),
                    $convert(p[3]),
                )
            });
            let image = Image::new(shared, Layer::new((w, h), attrs, encoding, channels));
            let writer = image.write();
            if options.parallel {
                writer.to_file(path)
            } else {
                writer.non_parallel().to_file(path)
            }
        }};
    }
    if options.half {
        write_with!(exr::prelude::f16::from_f32)
    } else {
        write_with!(|v: f32| v)
    }
}
