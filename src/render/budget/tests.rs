use super::*;
use crate::scene::{parse_source, ParseOptions};
use std::path::Path;

const CAMERA: &str = "camera { type pinhole eye 0 0 -5 target 0 0 0 up 0 1 0 fov 45 aspect 1 }\n\
    light { type point color 1 1 1 power 10 p 0 5 0 }\n\
    shader { name s type diffuse diff 1 1 1 }\n";

fn parse(body: &str) -> Scene {
    let src = format!("{CAMERA}{body}");
    parse_source(
        Path::new("."),
        "t.sc",
        src.as_bytes(),
        &ParseOptions::default(),
    )
    .unwrap()
}

fn limits() -> Limits {
    Limits {
        max_memory_bytes: 4 << 30,
        max_rays_per_pixel: DEFAULT_MAX_RAYS_PER_PIXEL,
        max_build_rays: DEFAULT_MAX_BUILD_RAYS,
        max_texture_texels: DEFAULT_MAX_TEXTURE_TEXELS,
    }
}

#[test]
fn teapot_triangles_follow_subdivs() {
    let e = estimate(&parse("object { shader s type teapot subdivs 8 }"));
    // 32 patches × 2 · 8² triangles, as the build makes them.
    assert_eq!(e.triangles, 4096);
    let big = estimate(&parse("object { shader s type teapot subdivs 100000 }"));
    assert_eq!(big.triangles, 32 * 2 * 100_000 * 100_000);
    assert!(big.memory_bytes > 500_000_000_000, "{}", big.memory_bytes);
}

#[test]
fn teapot_bomb_names_the_block_and_line() {
    let s = parse("\n\nobject { shader s type teapot subdivs 100000 }");
    let e = check(&s, &limits()).unwrap_err();
    assert_eq!(
        (e.file.as_str(), e.line, e.block.as_str()),
        ("t.sc", 6, "object")
    );
    assert_eq!(e.resource, Resource::Memory);
    assert!(
        e.message.starts_with("teapot subdivs 100000: about ")
            && e.message.contains(" TB of triangles, limit 4.3 GB"),
        "{}",
        e.message
    );
}

#[test]
fn gi_and_photon_bombs_name_their_block() {
    let s = parse("gi { type igi samples 64 sets 2000000000 b 0.00003 bias-samples 0 }");
    let e = check(&s, &limits()).unwrap_err();
    assert_eq!((e.block.as_str(), e.line), ("gi", 4), "{e}");
    assert!(
        e.message.starts_with("gi igi samples 64 sets 2000000000"),
        "{e}"
    );

    let s = parse("photons { caustics 2000000000 kd 64 0.5 }");
    let e = check(&s, &limits()).unwrap_err();
    assert_eq!(
        (e.block.as_str(), e.resource),
        ("photons", Resource::Memory),
        "{e}"
    );
    let mut more_memory = limits();
    more_memory.max_memory_bytes = u64::MAX;
    let e = check(&s, &more_memory).unwrap_err();
    assert_eq!(
        (e.block.as_str(), e.resource),
        ("photons", Resource::BuildRays),
        "{e}"
    );

    let s = parse("gi { type path samples 2000000000 }");
    let e = check(&s, &limits()).unwrap_err();
    assert_eq!(
        (e.block.as_str(), e.resource),
        ("gi", Resource::RaysPerPixel),
        "{e}"
    );
    assert!(e.message.contains("rays per pixel"), "{e}");
}

#[test]
fn film_and_aa_count() {
    let s = parse("image { resolution 16384 16384 aa 0 0 }");
    let e = check(&s, &limits()).unwrap_err();
    assert_eq!(
        (e.block.as_str(), e.resource),
        ("image", Resource::Memory),
        "{e}"
    );
    // aa 5 5 with 512-pixel buckets: a 16k × 16k sample grid per bucket.
    let s = parse("image { resolution 640 480 aa 5 5 }\nbucket 512 row");
    let e = check(&s, &limits()).unwrap_err();
    assert_eq!(e.block, "bucket", "{e}");
    // A plain scene passes and counts one camera ray plus one shadow ray.
    let s = parse("object { shader s type sphere c 0 0 0 r 1 }");
    let est = check(&s, &limits()).unwrap();
    assert_eq!(est.rays_per_pixel, 2);
    assert!(est.memory_bytes < 100 << 20, "{}", est.memory_bytes);
}

#[test]
fn saturates_instead_of_wrapping() {
    let s =
        parse("image { aa 5 5 samples 256 }\nobject { shader s type teapot subdivs 2147483647 }");
    let e = estimate(&s);
    assert_eq!(e.memory_bytes, u64::MAX);
    assert_eq!(e.triangles, u64::MAX);
}

#[test]
fn human_units() {
    assert_eq!(human_bytes(541_541_917_056), "542 GB");
    assert_eq!(human_bytes(4 << 30), "4.3 GB");
    assert_eq!(human_bytes(512), "512 B");
    assert_eq!(human_count(2_000_000_000), "2.0 billion");
    assert_eq!(human_count(1234), "1234");
}

#[test]
fn checked_helpers_refuse_what_cannot_exist() {
    assert!(checked_count(&[u64::MAX, 2], "x").is_err());
    assert_eq!(checked_count(&[3, 4], "x").unwrap(), 12);
    assert!(try_vec::<[f32; 4]>(usize::MAX / 8, "x").is_err());
}
