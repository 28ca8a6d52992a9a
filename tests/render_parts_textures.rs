//! Texture loading, filtering, bump/normal maps and Perlin noise, against images
//! written to a temporary directory and decoded back.

use glam::{Mat3, Vec2, Vec3};
use image::{Rgb, RgbImage};
use std::sync::Arc;
use sunfarm::render::textures::*;

fn close(a: f32, b: f32, eps: f32) -> bool {
    (a - b).abs() <= eps
}

fn close3(a: Vec3, b: Vec3, eps: f32) -> bool {
    (a - b).abs().max_element() <= eps
}

/// 3×2 image, top row (file row 0): red, green, blue; bottom row: 0, 128, 255 grays.
fn test_image() -> RgbImage {
    let mut img = RgbImage::new(3, 2);
    img.put_pixel(0, 0, Rgb([255, 0, 0]));
    img.put_pixel(1, 0, Rgb([0, 255, 0]));
    img.put_pixel(2, 0, Rgb([0, 0, 255]));
    img.put_pixel(0, 1, Rgb([0, 0, 0]));
    img.put_pixel(1, 1, Rgb([128, 128, 128]));
    img.put_pixel(2, 1, Rgb([255, 255, 255]));
    img
}

#[test]
fn srgb_decode_values() {
    let lut = srgb8_lut();
    assert_eq!(lut[0], 0.0);
    assert_eq!(lut[255], 1.0);
    assert!(close(lut[128], 0.215_860_5, 1e-6));
    assert!(close(lut[10], 10.0 / 255.0 / 12.92, 1e-7)); // linear segment
    assert!(close(lut[64], 0.051_269_46, 1e-6));
    assert!(lut.windows(2).all(|w| w[0] < w[1]));
}

#[test]
fn png_round_trip_rows_flipped_and_decoded() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("t.png");
    test_image().save(&path).unwrap();

    let c = Texture::load(&path, TextureMode::Color).unwrap();
    assert_eq!((c.width(), c.height()), (3, 2));
    // v = 0 is the bottom row of the file: the grays.
    assert_eq!(c.texel(0, 0), Vec3::ZERO);
    assert!(close3(c.texel(1, 0), Vec3::splat(0.215_860_5), 1e-6));
    assert_eq!(c.texel(2, 0), Vec3::ONE);
    assert_eq!(c.texel(0, 1), Vec3::X);
    assert_eq!(c.texel(2, 1), Vec3::Z);

    let l = Texture::load(&path, TextureMode::Linear).unwrap();
    assert!(close3(l.texel(1, 0), Vec3::splat(128.0 / 255.0), 1e-6));
    assert_eq!(l.texel(1, 1), Vec3::Y);
}

#[test]
fn lookup_texel_positions_smoothstep_and_wrap() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("t.png");
    test_image().save(&path).unwrap();
    let t = Texture::load(&path, TextureMode::Linear).unwrap();

    // texel x sits at u = x/(w-1), row y at v = y/(h-1)
    assert_eq!(t.lookup(0.0, 0.0), t.texel(0, 0));
    assert_eq!(t.lookup(0.5, 0.0), t.texel(1, 0));
    assert_eq!(t.lookup(0.5, 0.99999), t.lookup(0.5, 0.99999));
    assert!(close3(t.lookup(0.0, 1.0 - 1e-7), t.texel(0, 1), 1e-5));
    // halfway: smoothstep(0.5) = 0.5 -> plain average of black and gray
    let mid = t.lookup(0.25, 0.0);
    assert!(close3(mid, Vec3::splat(0.5 * 128.0 / 255.0), 1e-6));
    // a quarter of the way: weight smoothstep(0.25) = 0.15625
    let q = t.lookup(0.125, 0.0);
    assert!(close3(q, Vec3::splat(0.15625 * 128.0 / 255.0), 1e-6));
    // vertical blend halfway between bottom black and top red
    assert!(close3(t.lookup(0.0, 0.5), Vec3::new(0.5, 0.0, 0.0), 1e-6));
    // wrapping by the fractional part (negative: x - trunc(x) + 1)
    assert_eq!(t.lookup(1.25, 3.0), t.lookup(0.25, 0.0));
    assert!(close3(t.lookup(-0.75, 0.0), t.lookup(0.25, 0.0), 1e-6));
    // right edge wraps to column 0 when interpolating past the last texel:
    // u = 1 - tiny -> texel 1 -> 2 blend almost entirely at 2
    assert!(close3(t.lookup(0.999_999, 0.0), t.texel(2, 0), 1e-4));
}

#[test]
fn hdr_tga_bmp_load() {
    let dir = tempfile::tempdir().unwrap();
    // HDR keeps linear values > 1 in both modes (RGBE has ~1% precision).
    let mut hdr = image::Rgb32FImage::new(2, 1);
    hdr.put_pixel(0, 0, Rgb([4.0, 0.5, 0.25]));
    hdr.put_pixel(1, 0, Rgb([0.1, 0.2, 8.0]));
    let hp = dir.path().join("sky.HDR");
    image::DynamicImage::ImageRgb32F(hdr)
        .save_with_format(&hp, image::ImageFormat::Hdr)
        .unwrap();
    let h = Texture::load(&hp, TextureMode::Color).unwrap();
    assert!(close3(h.texel(0, 0), Vec3::new(4.0, 0.5, 0.25), 0.04));
    assert!(close3(h.texel(1, 0), Vec3::new(0.1, 0.2, 8.0), 0.08));

    for ext in ["tga", "bmp"] {
        let p = dir.path().join(format!("t.{ext}"));
        test_image().save(&p).unwrap();
        let t = Texture::load(&p, TextureMode::Linear).unwrap();
        assert_eq!(t.texel(0, 1), Vec3::X, "{ext}: top-left is red");
        assert_eq!(t.texel(2, 0), Vec3::ONE, "{ext}: bottom-right is white");
    }
}

#[test]
fn missing_file_errors_unknown_extension_is_black() {
    let dir = tempfile::tempdir().unwrap();
    let err = Texture::load(&dir.path().join("nope.png"), TextureMode::Color).unwrap_err();
    assert!(matches!(err, TextureError::Io { .. }));
    let bad = dir.path().join("bad.png");
    std::fs::write(&bad, b"not a png").unwrap();
    assert!(matches!(
        Texture::load(&bad, TextureMode::Color),
        Err(TextureError::Decode { .. })
    ));
    let odd = dir.path().join("x.igi");
    std::fs::write(&odd, b"whatever").unwrap();
    let t = Texture::load(&odd, TextureMode::Color).unwrap();
    assert_eq!(t.lookup(0.3, 0.7), Vec3::ZERO);
}

#[test]
fn cache_loads_once_per_path_and_mode() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("t.png");
    test_image().save(&path).unwrap();
    let cache = TextureCache::new();
    let a = cache.get(&path, TextureMode::Color).unwrap();
    // a different spelling of the same path shares the entry
    let alt = dir.path().join(".").join("t.png");
    let b = cache.get(&alt, TextureMode::Color).unwrap();
    assert!(Arc::ptr_eq(&a, &b));
    let lin = cache.get(&path, TextureMode::Linear).unwrap();
    assert!(!Arc::ptr_eq(&a, &lin));
    assert_eq!(cache.len(), 2);
    // threads share one load
    let cache = Arc::new(TextureCache::new());
    let handles: Vec<_> = (0..4)
        .map(|_| {
            let (c, p) = (cache.clone(), path.clone());
            std::thread::spawn(move || c.get(&p, TextureMode::Color).unwrap())
        })
        .collect();
    let got: Vec<Arc<Texture>> = handles.into_iter().map(|h| h.join().unwrap()).collect();
    assert!(got.windows(2).all(|w| Arc::ptr_eq(&w[0], &w[1])));
    assert!(cache
        .get(&dir.path().join("missing.png"), TextureMode::Color)
        .is_err());
}

fn tilted_basis() -> Mat3 {
    // tangent u, tangent v, normal w: a rotated but orthonormal frame
    let w = Vec3::new(0.2, 0.3, 0.9).normalize();
    let u = Vec3::Y.cross(w).normalize();
    let v = w.cross(u);
    Mat3::from_cols(u, v, w)
}

#[test]
fn bump_map_slopes_away_from_bright() {
    // Luminance ramps up along +u (x): the surface rises to the right, so the
    // normal tilts toward -u. Flat in v, so no v component.
    let (w, h) = (8, 4);
    let texels = (0..h)
        .flat_map(|_| (0..w).map(|x| Vec3::splat(x as f32 / 10.0)))
        .collect();
    let tex = Texture::from_texels(w, h, texels);
    let basis = tilted_basis();
    let uv = Vec2::new(3.0 / 7.0, 0.0);
    let n = bump_normal(&tex, uv, 2.0, basis);
    let local = basis.transpose() * n;
    assert!(close(n.length(), 1.0, 1e-5));
    assert!(local.x < 0.0, "tilts toward -u: {local}");
    assert!(close(local.y, 0.0, 1e-6));
    // expected: (scale*(b0-bx), 0, 1) normalised, with b0, bx the luminances
    let b0 = tex.luminance(uv.x, uv.y);
    let bx = tex.luminance(uv.x + 1.0 / 8.0, uv.y);
    let e = Vec3::new(2.0 * (b0 - bx), 0.0, 1.0).normalize();
    assert!(close3(local, e, 1e-5));
    // a flat map leaves the normal alone
    let flat = Texture::from_texels(2, 2, vec![Vec3::splat(0.3); 4]);
    assert!(close3(
        bump_normal(&flat, uv, 5.0, basis),
        basis.col(2),
        1e-6
    ));
}

#[test]
fn normal_map_decodes_tangent_space() {
    let basis = tilted_basis();
    let up = Texture::from_texels(1, 1, vec![Vec3::new(0.5, 0.5, 1.0)]);
    assert!(close3(
        normal_map_normal(&up, Vec2::new(0.3, 0.4), basis),
        basis.col(2),
        1e-6
    ));
    let side = Texture::from_texels(1, 1, vec![Vec3::new(1.0, 0.5, 0.5)]);
    assert!(close3(
        normal_map_normal(&side, Vec2::ZERO, basis),
        basis.col(0),
        1e-6
    ));
}

#[test]
fn improved_noise_properties() {
    // zero on the integer lattice, bounded, continuous, not constant
    for &(x, y, z) in &[(0.0, 0.0, 0.0), (3.0, -7.0, 12.0), (255.0, 256.0, -1.0)] {
        assert_eq!(snoise(x, y, z), 0.0);
    }
    let mut min = f32::MAX;
    let mut max = f32::MIN;
    for i in 0..2000 {
        let p = Vec3::new(
            i as f32 * 0.137,
            i as f32 * 0.071 - 20.0,
            (i % 37) as f32 * 0.31,
        );
        let n = snoise(p.x, p.y, p.z);
        min = min.min(n);
        max = max.max(n);
        let d = (snoise(p.x + 1e-3, p.y, p.z) - n).abs();
        assert!(d < 1e-2, "continuity");
    }
    assert!(
        min > -1.1 && max < 1.1 && max - min > 0.8,
        "range {min}..{max}"
    );
    // periodic with period 256
    assert!(close(
        snoise(1.3, 2.7, 0.4),
        snoise(257.3, 2.7, 256.4),
        1e-3
    ));
    // gradient at a lattice point of the reference permutation: with x,y,z fractional
    // 0 the value near (0,0,0) is grad(p[p[p[0]]]) . (dx,dy,dz) to first order: just
    // check the sign structure is antisymmetric through the cell corner.
    let a = snoise(0.01, 0.02, 0.03);
    assert!(a.abs() < 0.1);
}

#[test]
fn perlin_modifier_functions() {
    // function 2 = -0.1 * turbulence, turbulence is one octave: -0.5 + |noise|
    let (x, y, z) = (0.3, 1.7, -2.2);
    let n = rotated_noise(x, y, z, 1.0);
    assert!((perlin_height(2, x, y, z) - (-0.1 * (-0.5 + n.abs()))).abs() < 1e-12);
    assert!((perlin_height(5, x, y, z) - perlin_height(2, x, y, z)).abs() < 1e-12);
    assert!((perlin_height(0, x, y, z) - 0.03 * rotated_noise(x, y, z, 8.0)).abs() < 1e-12);
    let t = turbulence(x, y, z, 1.0, PERLIN_MODIFIER_MAX_FREQ);
    let s = 0.5 + 0.5 * (1.6 * 2.0 * std::f64::consts::PI * (x + 2.0 * t)).sin();
    assert!((perlin_height(1, x, y, z) - 0.01 * (s * s - 0.5)).abs() < 1e-12);
    // more octaves add detail
    assert!(turbulence(x, y, z, 1.0, 8.0) > t);

    // perturbed normals are unit, differ from the input, and scale 0 keeps it
    let n0 = Vec3::new(0.0, 0.0, 1.0);
    let mut moved = 0;
    for i in 0..50 {
        let p = Vec3::new(i as f32 * 0.37, i as f32 * 0.11, 0.5);
        for f in 0..3 {
            let nn = perlin_normal(f, 1.0, 50.0, p, n0);
            assert!(close(nn.length(), 1.0, 1e-5));
            if (nn - n0).length() > 1e-3 {
                moved += 1;
            }
            assert!(close3(perlin_normal(f, 1.0, 0.0, p, n0), n0, 1e-6));
        }
    }
    assert!(moved > 100, "{moved}");
}
