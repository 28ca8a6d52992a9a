//! `image { sampler fast|ipr|multipass }` (grammar doc §7.6, §7.8): what each
//! traces, that their pictures agree with the bucket sampler's in
//! brightness, and that (like the bucket sampler) they do not depend on
//! how the image is cut into buckets, which the farm relies on.
use sunfarm::render::{build, BuildOptions, Film};

fn scene(sampler: &str, aa: &str, bucket: u32) -> String {
    format!(
        r#"
image {{
   resolution 48 36
   sampler {sampler}
   aa {aa}
   filter gaussian
}}
bucket {bucket} row
camera {{
   type pinhole
   eye 0 -6 3
   target 0 0 0.5
   up 0 0 1
   fov 50
   aspect 1.3333
}}
light {{
   type point
   color 1 1 1
   power 120
   p -2 -3 5
}}
shader {{
   name red
   type phong
   diff 0.8 0.2 0.2
   spec 0.5 0.5 0.5 20
   samples 0
}}
shader {{
   name grey
   type diffuse
   diff 0.6 0.6 0.6
}}
object {{
   shader grey
   type plane
   p 0 0 0
   n 0 0 1
}}
object {{
   shader red
   type sphere
   c 0 0 0.8
   r 0.8
}}
"#
    )
}

/// The rendered film and the number of camera rays traced.
fn render(text: &str) -> (Film, u64) {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("scene.sc");
    std::fs::write(&p, text).unwrap();
    let parsed = sunfarm::scene::parse_file(&p).unwrap();
    let built = build(&parsed, &BuildOptions::default()).unwrap();
    assert!(
        built.warnings().is_empty(),
        "unexpected warnings: {:?}",
        built.warnings()
    );
    let (film, stats) = built.render_all();
    (film, stats.eye_rays)
}

fn mean(f: &Film) -> f64 {
    let s: f64 = f
        .pixels()
        .iter()
        .map(|p| (p[0] + p[1] + p[2]) as f64 / 3.0)
        .sum();
    s / f.pixels().len() as f64
}

#[test]
fn fast_and_ipr_trace_one_ray_per_pixel_corner() {
    let (fast, rays) = render(&scene("fast", "0 2", 32));
    // aa and the filter are ignored: exactly one camera ray per pixel.
    assert_eq!(rays, 48 * 36);
    let (ipr, ipr_rays) = render(&scene("ipr", "0 0", 32));
    assert_eq!(ipr_rays, 48 * 36);
    assert_eq!(
        fast.pixels(),
        ipr.pixels(),
        "ipr's finished picture is fast's"
    );
    // The bucket sampler without AA samples pixel centres, half a pixel
    // away: not the same pixels, but the same picture overall.
    let (bucket, bucket_rays) =
        render(&scene("bucket", "0 0", 32).replace("filter gaussian", "filter box"));
    assert_eq!(bucket_rays, 48 * 36);
    assert_ne!(fast.pixels(), bucket.pixels());
    let (mf, mb) = (mean(&fast), mean(&bucket));
    // (Half a pixel of shift in a 48-pixel frame of a lit gradient moves the
    // mean by a few percent; measured 3.8%.)
    assert!((mf / mb - 1.0).abs() < 0.05, "fast {mf} vs bucket {mb}");
}

#[test]
fn multipass_traces_samples_rays_per_pixel_and_matches_bucket_brightness() {
    let text = scene("multipass", "0 0", 32).replace("   aa 0 0\n", "   aa 0 0\n   samples 8\n");
    let (mp, rays) = render(&text);
    assert_eq!(rays, 8 * 48 * 36);
    let (bucket, _) = render(&scene("bucket", "1 2", 32));
    let (a, b) = (mean(&mp), mean(&bucket));
    assert!((a / b - 1.0).abs() < 0.03, "multipass {a} vs bucket {b}");
}

#[test]
fn pictures_do_not_depend_on_bucket_size() {
    for (sampler, aa) in [("fast", "0 0"), ("ipr", "0 0"), ("multipass", "0 0")] {
        let (a, _) = render(&scene(sampler, aa, 16));
        let (b, _) = render(&scene(sampler, aa, 64));
        assert_eq!(a.pixels(), b.pixels(), "{sampler}");
    }
}
