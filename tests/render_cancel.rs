//! Cancellation inside the render core: every loop whose length comes from
//! the scene (samples, photons, prepass points, virtual-light sets, light
//! and shader samples, the non-bucket samplers) stops soon after the
//! `RenderControl` is canceled or its deadline passes, and the work returns
//! `Interrupted` instead of a partial result. Each case would run for
//! minutes (most for days) uncanceled; it is stopped after about 200 ms and
//! must return within 1 s of the stop (a generous bound: measured times are
//! in the printed lines, typically a few milliseconds).
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread;
use std::time::{Duration, Instant};
use sunfarm::render::{
    build, build_with, BuildOptions, BuiltScene, Interrupted, RenderControl, RenderError,
};
use sunfarm::scene::{parse_source, ParseOptions, Scene};

const RUN_BEFORE_STOP: Duration = Duration::from_millis(200);
const STOP_BOUND: Duration = Duration::from_secs(1);

fn gi_scenes() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/golden/scenes/gi")
}

fn parse(root: &Path, text: &str) -> Scene {
    parse_source(root, "cancel.sc", text.as_bytes(), &ParseOptions::default()).expect("parse")
}

/// The cornell box of the GI goldens with two spheres, at 64x48 in one
/// bucket, with `image` settings after the resolution and `extra` blocks.
fn cornell_with(image: &str, extra: &str) -> Scene {
    let text = format!(
        "image {{\n resolution 64 48\n {image}\n}}\nbucket 64 row\n\
         trace-depths {{\n diff 2\n refl 2\n refr 2\n}}\n{extra}\ninclude cornell.inc.sc\n\
         object {{\n shader grey\n type sphere\n c -25 20 20\n r 20\n}}\n\
         object {{\n shader gold\n type sphere\n c 28 -5 18\n r 18\n}}\n"
    );
    parse(&gi_scenes(), &text)
}

fn cornell(extra: &str) -> Scene {
    cornell_with("aa 0 0\n filter box", extra)
}

/// Runs `work` on a thread, stops `control` after [`RUN_BEFORE_STOP`]
/// (by `stop`: cancel or nothing, for a deadline) and returns what the
/// work returned and how long after the stop it did. Work that does not
/// stop within [`STOP_BOUND`] fails the test (its thread is left behind).
fn run_then_stop<T: Send + 'static>(
    what: &str,
    control: &RenderControl,
    stop: impl FnOnce(&RenderControl),
    work: impl FnOnce(&RenderControl) -> T + Send + 'static,
) -> (T, Duration) {
    let done = Arc::new(AtomicBool::new(false));
    let (c, d) = (control.clone(), done.clone());
    let h = thread::spawn(move || {
        let r = work(&c);
        d.store(true, Ordering::SeqCst);
        r
    });
    thread::sleep(RUN_BEFORE_STOP);
    assert!(
        !done.load(Ordering::SeqCst),
        "{what}: finished before the stop; the case is too small to test anything"
    );
    let t0 = Instant::now();
    stop(control);
    while !done.load(Ordering::SeqCst) {
        assert!(
            t0.elapsed() < STOP_BOUND,
            "{what}: still running {STOP_BOUND:?} after the stop"
        );
        thread::sleep(Duration::from_micros(100));
    }
    let after = t0.elapsed();
    let r = h.join().expect("work panicked");
    eprintln!("{what}: returned {after:?} after the stop");
    (r, after)
}

fn cancel_bucket(what: &str, built: BuiltScene) {
    let c = RenderControl::new();
    let built = Arc::new(built);
    let (r, _) = run_then_stop(what, &c, RenderControl::cancel, move |c| {
        built.render_bucket_with(0, c).map(|t| t.pixels.len())
    });
    assert_eq!(r, Err(Interrupted::Canceled), "{what}");
}

fn cancel_build(what: &str, scene: Scene) {
    let c = RenderControl::new();
    let (r, _) = run_then_stop(what, &c, RenderControl::cancel, move |c| {
        build_with(&scene, &BuildOptions::default(), c).map(|b| b.width())
    });
    match r {
        Err(RenderError::Interrupted(Interrupted::Canceled)) => {}
        other => panic!("{what}: expected a canceled build, got {other:?}"),
    }
}

#[test]
fn a_bucket_of_path_gi_with_a_huge_sample_count_stops_when_canceled() {
    let s = cornell("gi {\n type path\n samples 2000000000\n}");
    let built = build(&s, &BuildOptions::default()).expect("build");
    cancel_bucket("path gi samples 2e9", built);
}

#[test]
fn a_bucket_stops_at_its_deadline() {
    let s = cornell("gi {\n type path\n samples 2000000000\n}");
    let built = build(&s, &BuildOptions::default()).expect("build");
    let c = RenderControl::new();
    // The deadline is what stops it: the stop step does nothing.
    let deadline = Instant::now() + RUN_BEFORE_STOP + Duration::from_millis(50);
    let timed = c.with_deadline(deadline);
    let built = Arc::new(built);
    let (r, _) = run_then_stop(
        "path gi samples 2e9, deadline",
        &c,
        |_| {},
        move |_| built.render_bucket_with(0, &timed).map(|t| t.pixels.len()),
    );
    assert_eq!(r, Err(Interrupted::TimedOut));
    let late = deadline.elapsed();
    assert!(late < STOP_BOUND, "stopped {late:?} after the deadline");
}

#[test]
fn shader_light_and_gi_sample_loops_stop_when_canceled() {
    let cases = [
        (
            "ambocc gi samples 2e9",
            "gi {\n type ambocc\n bright 1 1 1\n dark 0 0 0\n samples 2000000000\n}",
        ),
        (
            "phong glossy samples 2e9",
            "shader {\n name glossy\n type phong\n diff 0.5 0.5 0.5\n spec 0.5 0.5 0.5 30\n samples 2000000000\n}\n\
             override glossy false",
        ),
        (
            "amb-occ shader samples 2e9",
            "shader {\n name ao\n type amb-occ\n bright 1 1 1\n dark 0 0 0\n samples 2000000000\n dist 0\n}\n\
             override ao false",
        ),
        (
            "ward samples 2e9",
            "shader {\n name w\n type ward\n diff 0.5 0.5 0.5\n spec 0.5 0.5 0.5\n rough 0.1 0.2\n samples 2000000000\n}\n\
             override w false",
        ),
        (
            "spherical light samples 2e9",
            "light {\n type spherical\n color 1 1 1\n radiance 10\n center 0 -30 80\n radius 5\n samples 2000000000\n}",
        ),
        (
            "mesh light samples 2e9",
            "light {\n type meshlight\n name lamp\n emit 1 1 1\n radiance 10\n samples 2000000000\n\
             points 3\n -10 -10 90\n 10 -10 90\n 0 10 90\n triangles 1\n 0 1 2\n}",
        ),
    ];
    for (what, extra) in cases {
        let s = cornell(extra);
        let built = build(&s, &BuildOptions::default()).expect(what);
        cancel_bucket(what, built);
    }
}

#[test]
fn fast_ipr_and_multipass_buckets_stop_when_canceled() {
    for sampler in ["fast", "ipr", "multipass"] {
        let s = cornell_with(
            &format!("sampler {sampler}\n aa 0 0\n samples 2000000000\n filter box"),
            "gi {\n type path\n samples 2000000000\n}",
        );
        let built = build(&s, &BuildOptions::default()).expect(sampler);
        cancel_bucket(&format!("{sampler} sampler, path gi samples 2e9"), built);
    }
}

#[test]
fn a_build_with_many_caustic_photons_stops_when_canceled() {
    let text = std::fs::read_to_string(gi_scenes().join("caustics_mesh_dir.sc")).unwrap();
    let text = text.replace("caustics 300000 kd", "caustics 20000000 kd");
    assert!(text.contains("20000000 kd"));
    cancel_build("caustics 2e7", parse(&gi_scenes(), &text));
}

#[test]
fn an_irradiance_cache_prepass_stops_when_canceled() {
    let s = cornell("gi {\n type irr-cache\n samples 100000000\n tolerance 0.2\n spacing 1 20\n}");
    cancel_build("irr-cache prepass, samples 1e8", s);
}

#[test]
fn a_global_photon_map_stops_when_canceled() {
    for map in ["kd", "grid"] {
        let s = cornell(&format!(
            "gi {{\n type irr-cache\n samples 16\n tolerance 0.2\n spacing 1 20\n\
             global 20000000 {map} 100 0.5\n}}"
        ));
        cancel_build(&format!("irr-cache global {map} photons 2e7"), s);
    }
}

#[test]
fn igi_virtual_light_sets_stop_when_canceled() {
    // Many small sets, then one huge set.
    // (Counts stay under the build's memory guard: what cannot fit is
    // refused before any loop starts.)
    for (samples, sets) in [(20_000, 10_000), (200_000_000, 1)] {
        let s = cornell(&format!(
            "gi {{\n type igi\n samples {samples}\n sets {sets}\n c 0.00003\n bias-samples 0\n}}"
        ));
        cancel_build(&format!("igi samples {samples} sets {sets}"), s);
    }
}

#[test]
fn an_igi_bucket_with_many_virtual_lights_stops_when_canceled() {
    // About 5e5 lights in the one set: every shading point loops over all.
    let s = cornell("gi {\n type igi\n samples 500000\n sets 1\n c 0.00003\n bias-samples 0\n}");
    let built = build(&s, &BuildOptions::default()).expect("build");
    cancel_bucket("igi bucket, 5e5 virtual lights", built);
}

#[test]
fn an_uncanceled_control_gives_the_same_tile_as_render_bucket() {
    let s = cornell("gi {\n type path\n samples 4\n}");
    let built = build(&s, &BuildOptions::default()).expect("build");
    let c = RenderControl::new().with_deadline(Instant::now() + Duration::from_secs(3600));
    let a = built.render_bucket_with(0, &c).expect("not stopped");
    let b = built.render_bucket(0);
    assert_eq!(a.pixels, b.pixels);
    assert_eq!(a.stats, b.stats);
}
