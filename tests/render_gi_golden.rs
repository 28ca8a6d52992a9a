//! GI fidelity: our renders of the scenes in `tests/golden/gi_list.txt`
//! (every GI engine, both global photon maps, caustics from each kind of
//! light, cornell_box_jensen.sc) against Sunflow's, made by
//! `tests/golden/make_gi.sh` the same way as `render_golden.rs`'s goldens:
//! Sunflow's 8-bit PNG, decoded to linear, 4× box-downscaled. We render at
//! the same size, put the image through the same PNG quantisation and
//! downscale, and require a PSNR of the sRGB encodings of at least 30 dB
//! (GI is noisier than direct light, and our sample patterns differ).
use std::path::{Path, PathBuf};
use sunfarm::image_io;
use sunfarm::render::{build, BuildOptions};

const MIN_PSNR: f64 = 30.0;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn check(name: &str, scene: &str, w: u32, h: u32) {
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
    eprintln!("gi golden {name}: PSNR {psnr:.2} dB");
    if let Ok(dir) = std::env::var("SUNFARM_GOLDEN_OUT") {
        let _ = image_io::write(&film, &Path::new(&dir).join(format!("{name}.png")));
    }
    assert!(
        psnr >= MIN_PSNR,
        "{name}: PSNR {psnr:.2} dB < {MIN_PSNR} dB against Sunflow"
    );
}

/// `NAME SCENE WxH` per line; `#` starts a comment.
fn entries() -> Vec<(String, String, u32, u32)> {
    let text = std::fs::read_to_string(repo().join("tests/golden/gi_list.txt")).unwrap();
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

#[test]
fn gi_goldens_match_sunflow() {
    let only = std::env::var("SUNFARM_GOLDEN").ok();
    let mut failures = Vec::new();
    for (name, scene, w, h) in entries() {
        if only.as_deref().is_some_and(|o| o != name) {
            continue;
        }
        if let Err(e) = std::panic::catch_unwind(|| check(&name, &scene, w, h)) {
            let msg = e
                .downcast_ref::<String>()
                .cloned()
                .unwrap_or_else(|| "panic".into());
            failures.push(msg);
        }
    }
    assert!(
        failures.is_empty(),
        "gi golden failures:\n{}",
        failures.join("\n")
    );
}
