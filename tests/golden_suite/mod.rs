//! The golden-image check shared by `render_golden.rs` and
//! `render_gi_golden.rs`: each `NAME SCENE WxH` line of a list under
//! `tests/golden/` is rendered at WxH, put through the PNG quantisation and
//! the 4× box downscale its golden went through, and compared with
//! `tests/golden/NAME.exr` by the PSNR of the sRGB encodings.
//!
//! `SUNFARM_GOLDEN=NAME` checks one entry; `SUNFARM_GOLDEN_OUT=DIR` writes
//! our full-size renders there as `NAME.png` for inspection.
use std::path::{Path, PathBuf};
use sunfarm::image_io;
use sunfarm::render::{build, BuildOptions};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Checks every entry of `tests/golden/{list}` against `min_psnr` dB and
/// fails with all the entries that fell short.
pub fn check_list(list: &str, min_psnr: f64) {
    let only = std::env::var("SUNFARM_GOLDEN").ok();
    let mut failures = Vec::new();
    for (name, scene, w, h) in entries(list) {
        if only.as_deref().is_some_and(|o| o != name) {
            continue;
        }
        if let Err(e) = std::panic::catch_unwind(|| check(&name, &scene, w, h, min_psnr)) {
            let msg = e
                .downcast_ref::<String>()
                .cloned()
                .unwrap_or_else(|| "panic".into());
            failures.push(msg);
        }
    }
    assert!(
        failures.is_empty(),
        "golden failures ({list}):\n{}",
        failures.join("\n")
    );
}

fn check(name: &str, scene: &str, w: u32, h: u32, min_psnr: f64) {
    let scene_path = repo().join(scene);
    let parsed = sunfarm::scene::parse_file(&scene_path)
        .unwrap_or_else(|e| panic!("{name}: cannot parse {}: {e}", scene_path.display()));
    let built = build(
        &parsed,
        &BuildOptions {
            resolution: Some((w, h)),
        },
    )
    .unwrap_or_else(|e| panic!("{name}: build failed: {e}"));
    let (film, _) = built.render_all();
    let ours = image_io::downscale_box(&image_io::png_roundtrip(&film), 4);
    let golden_path = repo().join("tests/golden").join(format!("{name}.exr"));
    let golden = image_io::read(&golden_path)
        .unwrap_or_else(|e| panic!("{name}: cannot read {}: {e}", golden_path.display()));
    let psnr = image_io::srgb_psnr(&ours, &golden);
    eprintln!(
        "golden {name}: PSNR {psnr:.2} dB, mean luminance ours/Sunflow {:.4}",
        mean_luminance(&ours) / mean_luminance(&golden)
    );
    if let Ok(dir) = std::env::var("SUNFARM_GOLDEN_OUT") {
        let _ = image_io::write(&film, &Path::new(&dir).join(format!("{name}.png")));
    }
    assert!(
        psnr >= min_psnr,
        "{name}: PSNR {psnr:.2} dB < {min_psnr} dB against Sunflow"
    );
}

/// Mean linear luminance (Rec. 709 weights) of a film's colour; a brightness
/// bias shows up here long before it costs PSNR.
fn mean_luminance(f: &sunfarm::render::Film) -> f64 {
    let sum: f64 = f
        .pixels()
        .iter()
        .map(|p| 0.2126 * p[0] as f64 + 0.7152 * p[1] as f64 + 0.0722 * p[2] as f64)
        .sum();
    sum / f.pixels().len().max(1) as f64
}

/// `NAME SCENE WxH` per line (SCENE relative to the repo root); `#` starts
/// a comment.
fn entries(list: &str) -> Vec<(String, String, u32, u32)> {
    let text = std::fs::read_to_string(repo().join("tests/golden").join(list)).unwrap();
    text.lines()
        .map(|l| l.split('#').next().unwrap().trim())
        .filter(|l| !l.is_empty())
        .map(|l| {
            let f: Vec<&str> = l.split_whitespace().collect();
            let (w, h) = f[2].split_once('x').unwrap();
            (
                f[0].to_string(),
                f[1].to_string(),
                w.parse().unwrap(),
                h.parse().unwrap(),
            )
        })
        .collect()
}
