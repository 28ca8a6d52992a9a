//! The render contract the farm relies on: buckets tile the image exactly
//! once in the scene's order, `render_bucket` is deterministic and
//! order-independent, tiles assemble into a film, and images round-trip
//! through real EXR/PNG/HDR files; plus the `sunfarm render` command.
use std::path::Path;
use std::process::Command;
use sunfarm::image_io;
use sunfarm::render::{build, BuildOptions, Film};

const SCENE: &str = r#"
image {
   resolution 67 41
   aa 0 1
   filter gaussian
}
bucket 16 spiral
camera {
   type pinhole
   eye 0 -6 3
   target 0 0 0.5
   up 0 0 1
   fov 50
   aspect 1.634
}
light {
   type point
   color 1 1 1
   power 120
   p -2 -3 5
}
light {
   type meshlight
   name "panel"
   emit 1 1 1
   radiance 6
   samples 2
   points 4
      1 -1 3
      1 0 3
      2 0 3
      2 -1 3
   triangles 2
      0 2 1
      0 3 2
}
shader {
   name red
   type phong
   diff 0.8 0.2 0.2
   spec 0.5 0.5 0.5 20
   samples 2
}
shader {
   name grey
   type diffuse
   diff 0.6 0.6 0.6
}
object {
   shader grey
   type plane
   p 0 0 0
   n 0 0 1
}
object {
   shader red
   type sphere
   c 0 0 0.8
   r 0.8
}
"#;

fn scene_in(dir: &Path, text: &str) -> std::path::PathBuf {
    let p = dir.join("scene.sc");
    std::fs::write(&p, text).unwrap();
    p
}

fn render(text: &str, opts: &BuildOptions) -> Film {
    let dir = tempfile::tempdir().unwrap();
    let scene = sunfarm::scene::parse_file(&scene_in(dir.path(), text)).unwrap();
    build(&scene, opts).unwrap().render_all().0
}

#[test]
fn buckets_tile_the_image_once_in_scene_order() {
    let dir = tempfile::tempdir().unwrap();
    let scene = sunfarm::scene::parse_file(&scene_in(dir.path(), SCENE)).unwrap();
    let built = build(&scene, &BuildOptions::default()).unwrap();
    assert_eq!((built.width(), built.height()), (67, 41));
    let b = built.buckets();
    // 16-pixel buckets: 5 x 3 grid, partial ones at the right and bottom.
    assert_eq!(b.len(), 15);
    let mut cover = vec![0u8; 67 * 41];
    for r in b {
        assert!(r.width >= 1 && r.width <= 16 && r.height >= 1 && r.height <= 16);
        for y in r.y0..r.y0 + r.height {
            for x in r.x0..r.x0 + r.width {
                cover[(y * 67 + x) as usize] += 1;
            }
        }
    }
    assert!(cover.iter().all(|&c| c == 1));
    // Spiral order starts at the centre bucket.
    assert_eq!((b[0].x0, b[0].y0), (32, 16));
}

#[test]
fn render_bucket_is_deterministic_and_order_independent() {
    let dir = tempfile::tempdir().unwrap();
    let scene = sunfarm::scene::parse_file(&scene_in(dir.path(), SCENE)).unwrap();
    let built = build(&scene, &BuildOptions::default()).unwrap();
    let n = built.buckets().len();
    let forward: Vec<_> = (0..n).map(|k| built.render_bucket(k)).collect();
    let backward: Vec<_> = (0..n).rev().map(|k| built.render_bucket(k)).collect();
    for (a, b) in forward.iter().zip(backward.iter().rev()) {
        assert_eq!(a.rect, b.rect);
        assert_eq!(
            a.pixels, b.pixels,
            "bucket {:?} differs between runs",
            a.rect
        );
        assert_eq!(a.stats, b.stats);
        assert_eq!(a.pixels.len(), a.rect.pixel_count());
        assert!(a.stats.rays >= a.stats.eye_rays && a.stats.eye_rays > 0);
    }
    // Parallel rendering gives the same film as serial.
    let (par, stats) = built.render_all();
    let mut ser = Film::new(built.width(), built.height());
    for t in &forward {
        ser.put(t);
    }
    assert_eq!(par.pixels(), ser.pixels());
    assert_eq!(
        stats.rays,
        forward.iter().map(|t| t.stats.rays).sum::<u64>()
    );
    // The picture is not empty: the red sphere is lit.
    let centre = par.pixel(33, 20);
    assert!(centre[0] > centre[2] && centre[3] == 1.0, "{centre:?}");
}

#[test]
fn bucket_order_does_not_change_pixels_and_size_barely() {
    let a = render(SCENE, &BuildOptions::default());
    for order in [
        "row",
        "column",
        "diagonal",
        "hilbert",
        "random",
        "\"reverse spiral\"",
    ] {
        let text = SCENE.replace("bucket 16 spiral", &format!("bucket 16 {order}"));
        let b = render(&text, &BuildOptions::default());
        assert_eq!(a.pixels(), b.pixels(), "order {order}");
    }
    // Another bucket size moves the adaptive-refinement blocks (they are
    // aligned per bucket, as in Sunflow): nearly the same picture.
    let c = render(
        &SCENE.replace("bucket 16", "bucket 32"),
        &BuildOptions::default(),
    );
    assert!(image_io::srgb_psnr(&a, &c) > 40.0);
}

#[test]
fn resolution_override() {
    let f = render(
        SCENE,
        &BuildOptions {
            resolution: Some((20, 12)),
        },
    );
    assert_eq!((f.width(), f.height()), (20, 12));
}

#[test]
fn images_round_trip_through_files() {
    let film = render(SCENE, &BuildOptions::default());
    let dir = tempfile::tempdir().unwrap();
    // EXR keeps 32-bit float premultiplied RGBA exactly.
    let exr = dir.path().join("out.exr");
    image_io::write(&film, &exr).unwrap();
    let back = image_io::read(&exr).unwrap();
    assert_eq!(back.pixels(), film.pixels());
    // PNG: 8-bit sRGB of the un-premultiplied colour, alpha kept.
    let png = dir.path().join("out.png");
    image_io::write(&film, &png).unwrap();
    let img = image::open(&png).unwrap().to_rgba8();
    assert_eq!(img.dimensions(), (67, 41));
    for (i, p) in img.pixels().enumerate() {
        assert_eq!(p.0, image_io::png_pixel(film.pixels()[i]));
    }
    // HDR: RGBE of the premultiplied colour, within RGBE precision (8
    // mantissa bits against the largest channel).
    let hdr = dir.path().join("out.hdr");
    image_io::write(&film, &hdr).unwrap();
    let back = image_io::read(&hdr).unwrap();
    for (p, q) in film.pixels().iter().zip(back.pixels()) {
        let m = p[0].max(p[1]).max(p[2]);
        for c in 0..3 {
            assert!((p[c] - q[c]).abs() <= m * 0.01 + 1e-6, "{p:?} {q:?}");
        }
    }
    assert!(image_io::write(&film, &dir.path().join("out.bmp")).is_err());
}

#[test]
fn png_pixel_unpremultiplies_like_sunflow() {
    assert_eq!(image_io::png_pixel([0.0, 0.0, 0.0, 0.0]), [0, 0, 0, 0]);
    assert_eq!(
        image_io::png_pixel([0.5, 0.5, 0.5, 0.5]),
        [255, 255, 255, 128]
    );
    assert_eq!(image_io::png_pixel([2.0, 0.0, 0.0, 1.0]), [255, 0, 0, 255]);
    // Linear 0.5 encodes to sRGB 0.7354, 188 of 255; premultiplied 0.25
    // at alpha 0.5 is the same colour.
    assert_eq!(
        image_io::png_pixel([0.5, 0.5, 0.5, 1.0]),
        [188, 188, 188, 255]
    );
    assert_eq!(
        image_io::png_pixel([0.25, 0.25, 0.25, 0.5]),
        [188, 188, 188, 128]
    );
}

#[test]
fn cli_render_writes_image_and_reports_speed() {
    let dir = tempfile::tempdir().unwrap();
    let scene = scene_in(dir.path(), SCENE);
    let out = dir.path().join("out.exr");
    let res = Command::new(env!("CARGO_BIN_EXE_sunfarm"))
        .args(["render"])
        .arg(&scene)
        .arg("-o")
        .arg(&out)
        .args(["--threads", "2", "--resolution", "34x20", "--quiet"])
        .output()
        .unwrap();
    assert!(
        res.status.success(),
        "{}",
        String::from_utf8_lossy(&res.stderr)
    );
    let stdout = String::from_utf8_lossy(&res.stdout);
    assert!(
        stdout.contains("Mrays/s") && stdout.contains("rays"),
        "{stdout}"
    );
    let img = image_io::read(&out).unwrap();
    assert_eq!((img.width(), img.height()), (34, 20));
    // A bad extension is refused before rendering.
    let res = Command::new(env!("CARGO_BIN_EXE_sunfarm"))
        .args(["render"])
        .arg(&scene)
        .args(["-o", "x.tiff"])
        .output()
        .unwrap();
    assert!(!res.status.success());
}

#[test]
fn cli_render_warns_when_the_resolution_stretches() {
    let dir = tempfile::tempdir().unwrap();
    let scene = scene_in(dir.path(), SCENE);
    let out = dir.path().join("out.png");
    let run = |res: &str| {
        let r = Command::new(env!("CARGO_BIN_EXE_sunfarm"))
            .arg("render")
            .arg(&scene)
            .arg("-o")
            .arg(&out)
            .args(["--threads", "2", "--quiet", "--resolution", res])
            .output()
            .unwrap();
        assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
        let img = image_io::read(&out).unwrap();
        (
            String::from_utf8_lossy(&r.stderr).into_owned(),
            (img.width(), img.height()),
        )
    };
    // 67x41 is 1.634:1; 34x21 keeps that within a pixel.
    let (stderr, size) = run("34x21");
    assert_eq!(size, (34, 21));
    assert!(!stderr.contains("stretched"), "{stderr}");
    // A square override of the 67x41 scene renders as asked, with a warning
    // that names the sizes that keep the aspect.
    let (stderr, size) = run("60x60");
    assert_eq!(size, (60, 60));
    assert!(
        stderr.contains("warning: --resolution 60x60 has aspect ratio 1.000, the scene's 67x41 has 1.634: the picture is stretched")
            && stderr.contains("60x37 or 98x60 keep the aspect"),
        "{stderr}"
    );
}

#[test]
fn cli_render_refuses_what_is_not_a_scene() {
    let dir = tempfile::tempdir().unwrap();
    let run = |name: &str, bytes: &[u8]| {
        let scene = dir.path().join(name);
        std::fs::write(&scene, bytes).unwrap();
        let r = Command::new(env!("CARGO_BIN_EXE_sunfarm"))
            .arg("render")
            .arg(&scene)
            .arg("-o")
            .arg(dir.path().join("out.png"))
            .args(["--threads", "1", "--quiet"])
            .output()
            .unwrap();
        (
            r.status.code(),
            String::from_utf8_lossy(&r.stderr).into_owned(),
        )
    };
    // Binary noise: refused, not rendered as a black default image.
    let noise: Vec<u8> = (0..2048u32)
        .map(|i| (i.wrapping_mul(2_654_435_761) >> 13) as u8)
        .collect();
    let (code, stderr) = run("noise.sc", &noise);
    assert_eq!(code, Some(1), "{stderr}");
    assert!(
        stderr.contains("does not look like a Sunflow scene"),
        "{stderr}"
    );
    // A negative size names its line and column.
    let (code, stderr) = run("neg.sc", b"image {\n  resolution -64 48\n}\n");
    assert_eq!(code, Some(1), "{stderr}");
    assert!(
        stderr.contains("neg.sc:2:14: the image width must be positive, found -64"),
        "{stderr}"
    );
    assert!(!dir.path().join("out.png").exists());
}
