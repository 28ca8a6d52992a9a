//! GI contract: photon maps, virtual lights and the irradiance cache are
//! built once per job and deterministically (same image whatever the thread
//! count or bucket order, a bucket rendered twice is identical), photon-less
//! lights only warn, the photon tracing follows Sunflow's counts, and the GI
//! goldens really depend on GI.
use std::path::PathBuf;
use sunfarm::image_io;
use sunfarm::render::{build, BuildOptions, BuiltScene, Film};
use sunfarm::scene::{GiSettings, Scene};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn scene(rel: &str) -> Scene {
    sunfarm::scene::parse_file(&repo().join(rel)).expect("parse")
}

fn built(s: &Scene, w: u32, h: u32) -> BuiltScene {
    build(
        s,
        &BuildOptions {
            resolution: Some((w, h)),
        },
    )
    .expect("build")
}

fn render_in_order(b: &BuiltScene, order: impl Iterator<Item = usize>) -> Film {
    let mut film = Film::new(b.width(), b.height());
    for k in order {
        film.put(&b.render_bucket(k));
    }
    film
}

fn in_pool<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(f)
}

/// Scenes exercising every global structure: the irradiance cache and its
/// grid photon map, caustics, virtual point lights.
const GLOBAL_SCENES: &[&str] = &[
    "tests/golden/scenes/gi/gi_irrcache_grid.sc",
    "tests/golden/scenes/gi/gi_irrcache_kd.sc",
    "tests/golden/scenes/gi/caustics_mesh_dir.sc",
    "tests/golden/scenes/gi/gi_igi_bias.sc",
];

#[test]
fn gi_builds_are_deterministic_across_thread_counts() {
    for rel in GLOBAL_SCENES {
        let s = scene(rel);
        let one = in_pool(1, || {
            let b = built(&s, 64, 48);
            (b.gi_summary(), b.render_all().0)
        });
        let two = in_pool(2, || {
            let b = built(&s, 64, 48);
            (b.gi_summary(), b.render_all().0)
        });
        assert_eq!(
            one.0, two.0,
            "{rel}: GI build differs with the thread count"
        );
        assert_eq!(
            one.1.pixels(),
            two.1.pixels(),
            "{rel}: image differs with the thread count"
        );
    }
}

#[test]
fn gi_buckets_are_pure_and_order_independent() {
    for rel in GLOBAL_SCENES {
        let mut s = scene(rel);
        s.bucket.size = 16;
        let b = built(&s, 64, 48);
        let n = b.buckets().len();
        assert!(n > 4);
        let forward = render_in_order(&b, 0..n);
        let backward = render_in_order(&b, (0..n).rev());
        assert_eq!(forward.pixels(), backward.pixels(), "{rel}");
        let again = b.render_bucket(n / 2);
        assert_eq!(again.pixels, b.render_bucket(n / 2).pixels, "{rel}");
    }
}

#[test]
fn photon_less_lights_warn_and_render() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("sky.sc");
    std::fs::write(
        &path,
        r#"
image { resolution 32 24 aa 0 0 }
photons { caustics 20000 kd 50 0.5 }
gi { type irr-cache samples 16 tolerance 0.3 spacing 0.5 5 global 20000 grid 50 1 }
camera { type pinhole eye 0 -8 3 target 0 0 1 up 0 0 1 fov 45 aspect 1.333 }
light { type sunsky up 0 0 1 east 0 1 0 sundir 1 -1 1 turbidity 4 samples 4 }
shader { name g type diffuse diff 0.7 0.7 0.7 }
shader { name gl type glass eta 1.5 color 1 1 1 }
object { shader g type plane p 0 0 0 n 0 0 1 }
object { shader gl type sphere c 0 0 1 r 1 }
"#,
    )
    .unwrap();
    let mut s = sunfarm::scene::parse_file(&path).unwrap();
    let b = built(&s, 32, 24);
    let w = b.warnings().join("\n");
    assert!(w.contains("caustic photons"), "warnings: {w}");
    assert!(w.contains("global photon map"), "warnings: {w}");
    let (film, _) = b.render_all();
    assert!(film.pixels().iter().any(|p| p[0] > 0.01), "image is black");
    // Instant GI from a sun and sky: no virtual lights, a warning, a picture.
    s.gi = GiSettings::Igi {
        samples: 16,
        sets: 1,
        c: 0.00003,
        bias_samples: 0,
    };
    let b = built(&s, 32, 24);
    assert!(b.warnings().join("\n").contains("igi"));
    assert!(b.render_all().0.pixels().iter().any(|p| p[0] > 0.01));
}

fn number_before(s: &str, word: &str) -> u64 {
    let i = s.find(word).unwrap_or_else(|| panic!("{word:?} in {s:?}"));
    s[..i]
        .split(|c: char| !c.is_ascii_digit())
        .rfind(|t| !t.is_empty())
        .unwrap()
        .parse()
        .unwrap()
}

#[test]
fn photon_tracing_follows_sunflow() {
    // Sunflow 0.07.2's log for cornell_box_jensen.sc: "Stored 89 virtual
    // point lights" and "Photons stored: 73118" (caustics).
    let s = scene("tests/scenes/sunflow/cornell_box_jensen.sc");
    let b = built(&s, 40, 30);
    let summary = b.gi_summary();
    let vpls = number_before(&summary, "virtual lights");
    let caustics = number_before(&summary, "caustic photons");
    assert!((87..=91).contains(&vpls), "{summary}");
    assert!(caustics.abs_diff(73118) < 730, "{summary}");
}

#[test]
fn gi_goldens_depend_on_gi() {
    for (name, rel) in [
        ("gi_igi", "tests/golden/scenes/gi/gi_igi.sc"),
        ("gi_irrcache", "tests/golden/scenes/gi/gi_irrcache.sc"),
        ("gi_path", "tests/golden/scenes/gi/gi_path.sc"),
    ] {
        let mut s = scene(rel);
        s.gi = GiSettings::None;
        let (film, _) = built(&s, 128, 96).render_all();
        let ours = image_io::downscale_box(&image_io::png_roundtrip(&film), 4);
        let golden = image_io::read(&repo().join(format!("tests/golden/{name}.exr"))).unwrap();
        let psnr = image_io::srgb_psnr(&ours, &golden);
        assert!(psnr < 30.0, "{name} without GI still at {psnr:.1} dB");
    }
}

#[test]
fn diff_depth_zero_turns_gi_off() {
    let mut s = scene("tests/golden/scenes/gi/gi_path.sc");
    s.trace_depths.diffuse = 0;
    let with_engine = built(&s, 32, 24).render_all().0;
    s.gi = GiSettings::None;
    let without = built(&s, 32, 24).render_all().0;
    assert_eq!(with_engine.pixels(), without.pixels());
}
