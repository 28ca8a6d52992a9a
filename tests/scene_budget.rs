//! The scene resource budget (issue 13, defects 1, 2 and 5): every bomb is
//! refused from its description, quickly and by name; no real scene is;
//! the estimate tracks what the build makes; a bomb built directly is an
//! error, not an abort.
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};
use sunfarm::render::budget::{self, Limits, Resource};
use sunfarm::render::{build_default, textures};
use sunfarm::scene::{self, Scene};

/// The issue asks for "well under 1 s"; the bound is generous so a loaded
/// machine does not fail it (the report gives the measured times).
const QUICK: Duration = Duration::from_secs(1);

const HEAD: &str = "camera { type pinhole eye 0 0 -5 target 0 0 0 up 0 1 0 fov 45 aspect 1 }
light { type point color 1 1 1 power 10 p 0 5 -5 }
shader { name s type diffuse diff 1 1 1 }
";

fn write_scene(dir: &Path, body: &str) -> PathBuf {
    let p = dir.join("bomb.sc");
    std::fs::write(&p, format!("{HEAD}{body}")).unwrap();
    p
}

fn sunfarm() -> Command {
    Command::new(env!("CARGO_BIN_EXE_sunfarm"))
}

/// A PNG with a valid signature and IHDR declaring `w` × `h` RGB8 pixels,
/// and a few bytes of (invalid) image data: enough for any header reader.
fn png_header_only(w: u32, h: u32) -> Vec<u8> {
    fn chunk(out: &mut Vec<u8>, kind: &[u8; 4], data: &[u8]) {
        out.extend_from_slice(&(data.len() as u32).to_be_bytes());
        let start = out.len();
        out.extend_from_slice(kind);
        out.extend_from_slice(data);
        let crc = crc32(&out[start..]);
        out.extend_from_slice(&crc.to_be_bytes());
    }
    let mut ihdr = Vec::new();
    ihdr.extend_from_slice(&w.to_be_bytes());
    ihdr.extend_from_slice(&h.to_be_bytes());
    ihdr.extend_from_slice(&[8, 2, 0, 0, 0]); // 8-bit RGB, no interlace
    let mut out = b"\x89PNG\r\n\x1a\n".to_vec();
    chunk(&mut out, b"IHDR", &ihdr);
    chunk(&mut out, b"IDAT", &[0x78, 0x9c, 0x03, 0x00]);
    chunk(&mut out, b"IEND", &[]);
    out
}

fn crc32(b: &[u8]) -> u32 {
    let mut c = !0u32;
    for &x in b {
        c ^= u32::from(x);
        for _ in 0..8 {
            c = if c & 1 != 0 {
                0xedb8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
        }
    }
    !c
}

struct Bomb {
    name: &'static str,
    body: &'static str,
    block: &'static str,
    line: u32,
    resource: Resource,
}

const BOMBS: &[Bomb] = &[
    Bomb {
        name: "teapot subdivs 100000",
        body: "object {\n  shader s\n  type teapot\n  subdivs 100000\n}\n",
        block: "object",
        line: 4,
        resource: Resource::Memory,
    },
    Bomb {
        name: "igi sets 2000000000",
        body: "gi { type igi samples 64 sets 2000000000 b 0.00003 bias-samples 0 }\n",
        block: "gi",
        line: 4,
        resource: Resource::Memory,
    },
    Bomb {
        name: "photons caustics 2000000000",
        body: "photons { caustics 2000000000 kd 64 0.5 }\n",
        block: "photons",
        line: 4,
        resource: Resource::Memory,
    },
    Bomb {
        name: "path samples 2000000000",
        body: "gi { type path samples 2000000000 }\n",
        block: "gi",
        line: 4,
        resource: Resource::RaysPerPixel,
    },
    Bomb {
        name: "11500 x 11500 png",
        body: "shader { name t type diffuse texture big.png }\n",
        block: "shader",
        line: 4,
        resource: Resource::TextureTexels,
    },
];

fn bomb_dir() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("big.png"), png_header_only(11500, 11500)).unwrap();
    dir
}

#[test]
fn every_bomb_is_refused_quickly_by_block_and_line() {
    let dir = bomb_dir();
    let limits = Limits::for_this_machine();
    for b in BOMBS {
        let p = write_scene(dir.path(), b.body);
        let t0 = Instant::now();
        let s = scene::parse_file(&p).unwrap();
        let e = budget::check(&s, &limits).expect_err(b.name);
        let took = t0.elapsed();
        assert!(took < QUICK, "{}: {took:?}", b.name);
        assert_eq!(
            (e.file.as_str(), e.line, e.block.as_str(), e.resource),
            ("bomb.sc", b.line, b.block, b.resource),
            "{}: {e}",
            b.name
        );
        assert!(e.to_string().starts_with("bomb.sc:4:"), "{e}");
        eprintln!("{}: refused in {took:?}: {e}", b.name);
    }
}

#[test]
fn the_teapot_message_says_what_and_how_much() {
    let dir = bomb_dir();
    let s = scene::parse_file(&write_scene(dir.path(), BOMBS[0].body)).unwrap();
    let mut limits = Limits::for_this_machine();
    limits.max_memory_bytes = 4_000_000_000;
    let e = budget::check(&s, &limits).unwrap_err();
    // 32 patches × 2·10¹⁰ triangles at about 200 bytes, plus vertices.
    assert!(
        e.message.starts_with("teapot subdivs 100000: about ")
            && e.message.ends_with(" TB of triangles, limit 4.0 GB"),
        "{}",
        e.message
    );
}

#[test]
fn building_a_bomb_directly_is_an_error_not_an_abort() {
    let dir = bomb_dir();
    // The ones whose build would allocate more than any machine has (the
    // process used to abort). A bomb of rays alone (path samples 2e9) builds:
    // its render is bounded by the RenderControl's cancel and deadline.
    for b in BOMBS.iter().take(4).filter(|b| !b.name.starts_with("path")) {
        let s = scene::parse_file(&write_scene(dir.path(), b.body)).unwrap();
        let t0 = Instant::now();
        let r = build_default(&s);
        assert!(r.is_err(), "{} built", b.name);
        assert!(t0.elapsed() < QUICK, "{}: {:?}", b.name, t0.elapsed());
    }
}

#[test]
fn an_oversized_texture_is_refused_from_its_header() {
    let dir = bomb_dir();
    let p = dir.path().join("big.png");
    let h = textures::header(&p).unwrap();
    assert_eq!(
        (h.width, h.height, h.stored_bytes()),
        (11500, 11500, 3 * 11500 * 11500)
    );
    let t0 = Instant::now();
    let e =
        textures::Texture::load_limited(&p, textures::TextureMode::Color, 256 << 20).unwrap_err();
    assert!(t0.elapsed() < QUICK);
    assert!(
        matches!(e, textures::TextureError::TooLarge { width: 11500, .. }),
        "{e}"
    );
    // Through the cache that a build uses, too.
    let cache = textures::TextureCache::with_limit(256 << 20);
    assert!(cache.get(&p, textures::TextureMode::Color).is_err());
}

#[test]
fn a_huge_obj_is_counted_without_loading_it() {
    let dir = tempfile::tempdir().unwrap();
    // A 400 × 400 grid of distinct cells (coincident faces would test the
    // BVH builder instead): half of them quads, half two triangles.
    let n = 400;
    let mut obj = String::new();
    for y in 0..=n {
        for x in 0..=n {
            obj.push_str(&format!("v {x} {y} 0\n"));
        }
    }
    let at = |x: usize, y: usize| y * (n + 1) + x + 1;
    for y in 0..n {
        for x in 0..n {
            let (a, b, c, d) = (at(x, y), at(x + 1, y), at(x, y + 1), at(x + 1, y + 1));
            if (x + y) % 2 == 0 {
                obj.push_str(&format!("f {a} {b} {d} {c}\n"));
            } else {
                obj.push_str(&format!("f {a} {b} {d}\nf {a} {d} {c}\n"));
            }
        }
    }
    std::fs::write(dir.path().join("m.obj"), obj).unwrap();
    let body = "object { shader s type file-mesh name m filename m.obj }\n";
    let s = scene::parse_file(&write_scene(dir.path(), body)).unwrap();
    let est = budget::estimate(&s);
    assert_eq!(est.triangles, 320_000);
    let built = build_default(&s).unwrap();
    assert_eq!(built.triangle_count(), 320_000);
    let mut limits = Limits::for_this_machine();
    limits.max_memory_bytes = 32 << 20;
    let e = budget::check(&s, &limits).unwrap_err();
    assert_eq!((e.block.as_str(), e.line), ("object", 4), "{e}");
    assert!(
        e.message.starts_with("file-mesh m.obj (320000 triangles)"),
        "{e}"
    );
}

#[test]
fn cli_check_and_render_apply_the_budget() {
    let dir = bomb_dir();
    let p = write_scene(dir.path(), BOMBS[0].body);
    let out = sunfarm().arg("check").arg(&p).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("bomb.sc:4:1: teapot subdivs 100000"), "{err}");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("memory:      about ") && text.contains("rays/pixel:"),
        "{text}"
    );

    let out = sunfarm()
        .args(["render", "--strict", "-q", "-o"])
        .arg(dir.path().join("o.png"))
        .arg(&p)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("teapot subdivs 100000"));

    // A small scene passes; a tiny memory limit turns it into a warning
    // for render and a refusal under --strict.
    let ok = write_scene(
        dir.path(),
        "image { resolution 32 32 }\nobject { shader s type teapot }\n",
    );
    let out = sunfarm()
        .arg("check")
        .arg("--json")
        .arg(&ok)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["budget"]["estimate"]["triangles"], 4096);
    assert!(v["budget"]["error"].is_null());
    let render = |strict: bool| {
        let mut c = sunfarm();
        c.args(["render", "-q", "--max-scene-memory-mb", "1", "-o"])
            .arg(dir.path().join("o.png"))
            .arg(&ok);
        if strict {
            c.arg("--strict");
        }
        c.output().unwrap()
    };
    let warned = render(false);
    assert!(warned.status.success());
    assert!(String::from_utf8_lossy(&warned.stderr).contains("warning: over the scene budget"));
    assert_eq!(render(true).status.code(), Some(1));
}

/// Every `.sc`/`.sca` under `dir`, recursively.
fn scenes_under(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(rd) = std::fs::read_dir(dir) else {
        return;
    };
    for e in rd.flatten() {
        let p = e.path();
        if p.is_dir() {
            scenes_under(&p, out);
        } else if matches!(p.extension().and_then(|e| e.to_str()), Some("sc" | "sca")) {
            out.push(p);
        }
    }
}

#[test]
fn no_real_scene_is_refused() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files = Vec::new();
    // Includes the Sunflow examples in tests/scenes/sunflow/.
    scenes_under(&root.join("tests"), &mut files);
    let limits = Limits::for_this_machine();
    let (mut checked, mut worst_rays) = (0, (0u64, String::new()));
    for f in &files {
        // Scenes that are meant not to parse are the grammar tests' business.
        let Ok(s) = scene::parse_file(f) else {
            continue;
        };
        let t0 = Instant::now();
        let r = budget::check(&s, &limits);
        assert!(t0.elapsed() < QUICK, "{}: {:?}", f.display(), t0.elapsed());
        let e = r.unwrap_or_else(|e| panic!("{} refused: {e}", f.display()));
        if e.rays_per_pixel > worst_rays.0 {
            worst_rays = (e.rays_per_pixel, f.display().to_string());
        }
        checked += 1;
    }
    eprintln!("{checked} scenes pass; most rays per pixel: {worst_rays:?}");
    assert!(checked > 40, "only {checked} scenes found");
}

fn example(name: &str) -> Scene {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    scene::parse_file(&root.join("tests/scenes/sunflow").join(name)).unwrap()
}

#[test]
fn estimated_triangles_match_the_build() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let scenes = [
        example("gumbo_and_teapot.sc"),
        scene::parse_file(&root.join("tests/golden/scenes/bezier_meshes.sc")).unwrap(),
        scene::parse_file(&root.join("tests/golden/scenes/mesh_files_particles.sc")).unwrap(),
    ];
    for s in &scenes {
        let est = budget::estimate(s);
        let built = build_default(s).unwrap();
        let real = built.triangle_count();
        eprintln!(
            "{}: estimated {} triangles, built {real}",
            s.file, est.triangles
        );
        assert!(real > 0, "{}", s.file);
        // Within a factor of two (tessellations are exact).
        assert!(
            est.triangles <= 2 * real && real <= 2 * est.triangles,
            "{}: {} vs {real}",
            s.file,
            est.triangles
        );
    }
}

#[test]
fn eight_bit_textures_keep_three_bytes_per_texel() {
    let dir = tempfile::tempdir().unwrap();
    let (w, h) = (64u32, 32u32);
    let img =
        image::RgbImage::from_fn(w, h, |x, y| image::Rgb([(x * 4) as u8, (y * 8) as u8, 200]));
    let p = dir.path().join("t.png");
    img.save(&p).unwrap();
    for mode in [textures::TextureMode::Color, textures::TextureMode::Linear] {
        let t = textures::Texture::load(&p, mode).unwrap();
        // Was 12 bytes per texel (f32 RGB) before.
        assert_eq!(t.memory_bytes(), 3 * (w * h) as usize);
        // Same values as a float copy: the table entry of each byte,
        // bottom row first.
        let want = |v: u8| match mode {
            textures::TextureMode::Color => textures::srgb8_lut()[v as usize],
            textures::TextureMode::Linear => v as f32 / 255.0,
        };
        let c = t.texel(5, 0);
        assert_eq!(c.to_array(), [want(20), want(248), want(200)]);
    }
    // Float images stay float.
    let hdr = image::Rgb32FImage::from_pixel(4, 2, image::Rgb([0.5, 2.0, 8.0]));
    let hp = dir.path().join("t.exr");
    image::DynamicImage::ImageRgb32F(hdr).save(&hp).unwrap();
    let t = textures::Texture::load(&hp, textures::TextureMode::Color).unwrap();
    assert_eq!(t.memory_bytes(), 12 * 8);
}
