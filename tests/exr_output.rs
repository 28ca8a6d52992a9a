//! EXR files as compositing tools read them: compression, sample type and
//! header attributes read back with the `exr` crate and with OpenImageIO's
//! `oiiotool --info -v` (installed by `.ci/run`; under `CI` a missing
//! oiiotool fails, elsewhere that part is skipped loudly), for `sunfarm
//! render` and for the farm's final `image.exr`.
use crate::conformance;

use conformance::{require_tool, sunfarm_bin, tiny_scene, ServeProcess};
use exr::meta::attribute::{AttributeValue, SampleType, Text};
use exr::meta::header::Header;
use exr::prelude::Compression;
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

fn header_of(path: &Path) -> Header {
    let meta = exr::meta::MetaData::read_from_file(path, false).expect("EXR header");
    assert_eq!(meta.headers.len(), 1, "one part");
    meta.headers.into_iter().next().unwrap()
}

fn text(t: &Option<Text>) -> String {
    t.as_ref().map(|t| t.to_string()).unwrap_or_default()
}

/// Channels (sorted, as stored) and their sample types.
fn channels(h: &Header) -> Vec<(String, SampleType)> {
    h.channels
        .list
        .iter()
        .map(|c| (c.name.to_string(), c.sample_type))
        .collect()
}

/// `p` (a row vector, OpenEXR's convention) through a file-order matrix.
fn transform(m: &[f32; 16], p: [f32; 3]) -> [f32; 3] {
    let v = [p[0], p[1], p[2], 1.0];
    let mut out = [0.0f32; 4];
    for (col, o) in out.iter_mut().enumerate() {
        *o = (0..4).map(|row| v[row] * m[row * 4 + col]).sum();
    }
    [out[0] / out[3], out[1] / out[3], out[2] / out[3]]
}

fn close(a: [f32; 3], b: [f32; 3]) -> bool {
    a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-4)
}

/// The attributes every sunfarm EXR carries, for the tiny scene's camera
/// (eye 0 0 -5 looking at the origin, fov 45).
fn assert_sunfarm_header(h: &Header, owner: &str, scene: &str) {
    let attrs = &h.own_attributes;
    assert_eq!(
        text(&attrs.software_name),
        format!("sunfarm {}", env!("CARGO_PKG_VERSION"))
    );
    assert_eq!(text(&attrs.owner), owner);
    assert!(
        text(&attrs.comments).contains(scene),
        "{:?}",
        attrs.comments
    );
    // capDate is `YYYY:MM:DD hh:mm:ss`.
    let date = text(&attrs.capture_date);
    let shape: String = date
        .chars()
        .map(|c| if c.is_ascii_digit() { '9' } else { c })
        .collect();
    assert_eq!(shape, "9999:99:99 99:99:99", "capDate {date:?}");
    assert_eq!(attrs.utc_offset, Some(0.0));
    match attrs.other.get(&Text::from("renderTime")) {
        Some(AttributeValue::F32(s)) => assert!(*s >= 0.0 && *s < 600.0, "renderTime {s}"),
        other => panic!("renderTime is {other:?}"),
    }
    // Camera: the eye maps to the origin, the target 5 units ahead (+z).
    let m = attrs.world_to_camera.expect("worldToCamera");
    assert!(close(transform(&m, [0.0, 0.0, -5.0]), [0.0, 0.0, 0.0]));
    assert!(close(transform(&m, [0.0, 0.0, 0.0]), [0.0, 0.0, 5.0]));
    // Up stays up.
    assert!(close(transform(&m, [0.0, 1.0, -5.0]), [0.0, 1.0, 0.0]));
    let width = 2.0 * (45f32.to_radians() / 2.0).tan();
    assert!((attrs.screen_window_width - width).abs() < 1e-5);
    assert!(h.shared_attributes.chromaticities.is_some());
    assert!(!h.blocks.has_tiles(), "scanline files");
}

/// The image's pixels as (R, G, B, A) floats, top row first.
fn pixels(path: &Path) -> (usize, usize, Vec<[f32; 4]>) {
    use exr::prelude::{read_first_rgba_layer_from_file, Vec2};
    let image = read_first_rgba_layer_from_file(
        path,
        |size: Vec2<usize>, _| (size.0, vec![[0f32; 4]; size.0 * size.1]),
        |(w, px): &mut (usize, Vec<[f32; 4]>),
         pos: Vec2<usize>,
         (r, g, b, a): (f32, f32, f32, f32)| {
            px[pos.1 * *w + pos.0] = [r, g, b, a];
        },
    )
    .unwrap();
    let size = image.layer_data.size;
    (size.0, size.1, image.layer_data.channel_data.pixels.1)
}

fn oiio_info(oiiotool: &Path, file: &Path) -> String {
    let out = Command::new(oiiotool)
        .args(["--info", "-v"])
        .arg(file)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success(),
        "oiiotool failed: {text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    text
}

fn render(dir: &Path, out: &str, flags: &[&str]) -> std::path::PathBuf {
    let scene = dir.join("tiny.sc");
    std::fs::write(&scene, tiny_scene()).unwrap();
    let output = dir.join(out);
    let status = Command::new(sunfarm_bin())
        .arg("render")
        .arg(&scene)
        .arg("-o")
        .arg(&output)
        .arg("--quiet")
        .args(flags)
        .status()
        .unwrap();
    assert!(status.success());
    output
}

#[test]
fn render_writes_zip_float_exr_with_header_attributes_and_the_rendered_pixels() {
    let dir = tempfile::tempdir().unwrap();
    let file = render(dir.path(), "zip.exr", &[]);
    let h = header_of(&file);
    assert_eq!(h.compression, Compression::ZIP16);
    assert_eq!(
        channels(&h),
        ["A", "B", "G", "R"].map(|c| (c.to_string(), SampleType::F32))
    );
    assert_sunfarm_header(&h, "tiny.sc", "tiny.sc");

    // The pixels are the library's render, exactly (ZIP is lossless).
    let parsed = sunfarm::scene::parse_file(&dir.path().join("tiny.sc")).unwrap();
    let built = sunfarm::render::build(&parsed, &sunfarm::render::BuildOptions::default()).unwrap();
    let mut film = sunfarm::render::Film::new(built.width(), built.height());
    for k in 0..built.buckets().len() {
        film.put(&built.render_bucket(k));
    }
    let (w, h_px, px) = pixels(&file);
    assert_eq!((w as u32, h_px as u32), (film.width(), film.height()));
    assert_eq!(px, film.pixels());
    assert!(px.iter().any(|p| p[0] > 0.05), "a lit sphere");

    // Uncompressed gives the same pixels in a larger file.
    let raw = render(dir.path(), "none.exr", &["--exr-compression", "none"]);
    assert_eq!(header_of(&raw).compression, Compression::Uncompressed);
    assert_eq!(pixels(&raw).2, px);
    let size = |p: &Path| std::fs::metadata(p).unwrap().len();
    assert!(
        size(&file) < size(&raw),
        "{} vs {}",
        size(&file),
        size(&raw)
    );
}

#[test]
fn render_writes_half_float_piz_on_request() {
    let dir = tempfile::tempdir().unwrap();
    let full = render(dir.path(), "full.exr", &[]);
    let half = render(
        dir.path(),
        "half.exr",
        &["--exr-half", "--exr-compression", "piz"],
    );
    let h = header_of(&half);
    assert_eq!(h.compression, Compression::PIZ);
    assert!(channels(&h).iter().all(|(_, t)| *t == SampleType::F16));
    assert_sunfarm_header(&h, "tiny.sc", "tiny.sc");
    // Half precision: about three significant digits.
    for (a, b) in pixels(&full).2.iter().zip(pixels(&half).2) {
        for c in 0..4 {
            assert!(
                (a[c] - b[c]).abs() <= a[c].abs() / 1000.0 + 1e-4,
                "{a:?} vs {b:?}"
            );
        }
    }
    // An unknown compression is refused before anything renders.
    let out = Command::new(sunfarm_bin())
        .args(["render", "x.sc", "-o", "x.exr", "--exr-compression", "lzw"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("piz"));
}

#[test]
fn oiiotool_reads_the_header_of_render_output() {
    let Some(oiiotool) = require_tool(
        "oiiotool",
        "SUNFARM_OIIOTOOL",
        "Debian package `openimageio-tools`",
    ) else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    for (name, flags, kind, compression) in [
        ("zip.exr", &[][..], "float", "zip"),
        (
            "half.exr",
            &["--exr-half", "--exr-compression", "piz"][..],
            "half",
            "piz",
        ),
    ] {
        let file = render(dir.path(), name, flags);
        let info = oiio_info(&oiiotool, &file);
        for needle in [
            format!("32 x   24, 4 channel, {kind} openexr"),
            "channel list: R, G, B, A".to_string(),
            format!("compression: \"{compression}\""),
            format!("software: \"sunfarm {}\"", env!("CARGO_PKG_VERSION")),
            // owner and comments, under OpenImageIO's names.
            "Copyright: \"tiny.sc\"".to_string(),
            "ImageDescription: \"Sunflow scene tiny.sc".to_string(),
            "DateTime: \"".to_string(),
            "renderTime: ".to_string(),
            "worldToCamera: ".to_string(),
            "screenWindowWidth: 0.828427".to_string(),
        ] {
            assert!(info.contains(&needle), "{name}: no {needle:?} in\n{info}");
        }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_farm_writes_its_exr_with_the_job_name_camera_and_serve_flags() {
    let server = ServeProcess::start(&["--exr-compression", "piz", "--exr-half"]);
    let client = reqwest::Client::new();
    let r = client
        .post(server.url("/v1/jobs?name=shot-042"))
        .header("authorization", server.auth())
        .header("content-type", "text/plain")
        .body(tiny_scene())
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 201);
    let job: serde_json::Value = r.json().await.unwrap();
    let id = job["id"].as_str().unwrap().to_string();
    let deadline = Instant::now() + Duration::from_secs(60);
    loop {
        let job: serde_json::Value = client
            .get(server.url(&format!("/v1/jobs/{id}")))
            .header("authorization", server.auth())
            .send()
            .await
            .unwrap()
            .json()
            .await
            .unwrap();
        if job["status"] == "completed" {
            break;
        }
        assert!(Instant::now() < deadline, "{job}");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    let bytes = client
        .get(server.url(&format!("/v1/jobs/{id}/image.exr")))
        .header("authorization", server.auth())
        .send()
        .await
        .unwrap()
        .bytes()
        .await
        .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("farm.exr");
    std::fs::write(&file, &bytes).unwrap();
    let h = header_of(&file);
    assert_eq!(h.compression, Compression::PIZ);
    assert!(channels(&h).iter().all(|(_, t)| *t == SampleType::F16));
    // Raw-body uploads are named scene.sc on the server.
    assert_sunfarm_header(&h, "shot-042", "scene.sc");
    if let Some(oiiotool) = require_tool(
        "oiiotool",
        "SUNFARM_OIIOTOOL",
        "Debian package `openimageio-tools`",
    ) {
        let info = oiio_info(&oiiotool, &file);
        assert!(info.contains("Copyright: \"shot-042\""), "{info}");
        assert!(info.contains("compression: \"piz\""), "{info}");
    }
}
