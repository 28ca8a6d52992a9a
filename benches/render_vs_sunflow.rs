//! `cargo bench --bench render_vs_sunflow` — speed against the reference.
//!
//! 1. For each scene (default: the shader examples Phong001, Glass001,
//!    Ward001, AO001, AO002, then bump_demo, gumbo_and_teapot,
//!    cornell_box_jensen, sphereflake (thinlens), threeflow's geometry_cubes
//!    and `tests/scenes/bench/ibl_gumbo.sc` (an IBL light with 200 samples
//!    over dense meshes), at their full resolution), render it
//!    with the reference Sunflow (`SUNFLOW_REF`, default
//!    `../shared/tools/sunflow-ref/sunflow-ref`) and with sunfarm using the same
//!    thread count, and print both wall times (whole process for Sunflow,
//!    parse + build + render for sunfarm; also Sunflow's own render phase
//!    against our render phase), their ratio and the PSNR between the two
//!    pictures (sRGB, 4× downscale, as the golden tests measure), and
//!    sunfarm's parse and build times (large instanced scenes such as
//!    `third_party/threeflow.js/examples/renders/geometry_cubes.sc`). The
//!    worst ratio is printed last, with the load average.
//! 2. Primary-ray throughput (closest hit, no shading) on a procedural
//!    1M-triangle mesh, one thread and all threads (tile by tile through
//!    camera-ray bundles, as the bucket renderer traces), with BVH build time
//!    and peak resident memory.
//!
//! The scenes are the repository's copies in `tests/scenes/sunflow/`.
//!
//! Environment: `THREADS` (default: all cores), `SCENES` (comma-separated
//! paths relative to the repo root), `SUNFLOW_REF` (the reference
//! renderer's launcher), `SCALE` (resolution divisor, default
//! 1), `SKIP_SUNFLOW=1` (sunfarm only), `SKIP_MESH=1`.
use glam::{Mat4, Vec2, Vec3};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;
use sunfarm::image_io;
use sunfarm::render::{build, BuildOptions};
use sunfarm::scene::{self, *};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// CPU seconds of this thread (immune to other processes on a busy box).
fn thread_cpu() -> f64 {
    cpu_clock(libc::CLOCK_THREAD_CPUTIME_ID)
}

/// CPU seconds of the whole process (all threads).
fn process_cpu() -> f64 {
    cpu_clock(libc::CLOCK_PROCESS_CPUTIME_ID)
}

fn cpu_clock(id: libc::clockid_t) -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime only writes the timespec we pass.
    unsafe { libc::clock_gettime(id, &mut ts) };
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}

/// CPU seconds (user + system) used so far by waited-for child processes.
fn children_cpu() -> f64 {
    // SAFETY: getrusage only writes the struct we pass.
    let mut ru: libc::rusage = unsafe { std::mem::zeroed() };
    unsafe { libc::getrusage(libc::RUSAGE_CHILDREN, &mut ru) };
    let tv = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    tv(ru.ru_utime) + tv(ru.ru_stime)
}

fn peak_rss_mib() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1)?.parse::<f64>().ok())
        })
        .map_or(f64::NAN, |kb| kb / 1024.0)
}

struct SceneResult {
    name: String,
    res: (u32, u32),
    sunflow_wall: Option<f64>,
    sunflow_render: Option<f64>,
    sunflow_cpu: Option<f64>,
    ours_cpu: f64,
    ours_wall: f64,
    ours_render: f64,
    /// Parse and build (BVHs, tessellation, lights) phases of `ours_wall`.
    ours_parse: f64,
    ours_build: f64,
    psnr: Option<f64>,
}

fn bench_scene(
    rel: &str,
    threads: usize,
    scale: u32,
    skip_sunflow: bool,
    tmp: &Path,
) -> SceneResult {
    let path = repo().join(rel);
    let name = Path::new(rel)
        .file_stem()
        .unwrap()
        .to_string_lossy()
        .to_string();
    let parsed = scene::parse_file(&path).expect("scene parses");
    let res = (
        (parsed.image.width / scale).max(1),
        (parsed.image.height / scale).max(1),
    );
    let (mut sunflow_wall, mut sunflow_render, mut sunflow_cpu, mut psnr) =
        (None, None, None, None);
    let ref_png = tmp.join(format!("{name}_sunflow.png"));
    if !skip_sunflow {
        let tool = std::env::var_os("SUNFLOW_REF")
            .map(PathBuf::from)
            .unwrap_or_else(|| repo().join("../shared/tools/sunflow-ref/sunflow-ref"));
        let (t0, c0) = (Instant::now(), children_cpu());
        let out = Command::new(&tool)
            .arg(&path)
            .arg(&ref_png)
            .arg(threads.to_string())
            .arg(format!("{}x{}", res.0, res.1))
            .output()
            .expect("run sunflow-ref");
        let wall = t0.elapsed().as_secs_f64();
        if out.status.success() {
            sunflow_wall = Some(wall);
            sunflow_cpu = Some(children_cpu() - c0);
            sunflow_render = String::from_utf8_lossy(&out.stdout)
                .lines()
                .find_map(|l| l.strip_prefix("render_seconds ")?.trim().parse().ok());
        } else {
            eprintln!(
                "sunflow-ref failed on {rel}: {}",
                String::from_utf8_lossy(&out.stderr)
            );
        }
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    let (t0, c0) = (Instant::now(), process_cpu());
    let parsed = scene::parse_file(&path).unwrap();
    let ours_parse = t0.elapsed().as_secs_f64();
    let built = build(
        &parsed,
        &BuildOptions {
            resolution: Some(res),
        },
    )
    .unwrap();
    let t1 = Instant::now();
    let ours_build = (t1 - t0).as_secs_f64() - ours_parse;
    let (film, _) = pool.install(|| built.render_all());
    let ours_render = t1.elapsed().as_secs_f64();
    let ours_wall = t0.elapsed().as_secs_f64();
    let ours_cpu = process_cpu() - c0;
    if sunflow_wall.is_some() {
        if let Ok(r) = image_io::read(&ref_png) {
            let a = image_io::downscale_box(&r, 4);
            let b = image_io::downscale_box(&image_io::png_roundtrip(&film), 4);
            psnr = Some(image_io::srgb_psnr(&a, &b));
        }
    }
    SceneResult {
        name,
        res,
        sunflow_wall,
        sunflow_render,
        sunflow_cpu,
        ours_cpu,
        ours_wall,
        ours_render,
        ours_parse,
        ours_build,
        psnr,
    }
}

/// A wavy height field of `n × n` quads (2n² triangles) seen from above.
fn mesh_scene(n: u32) -> Scene {
    let mut s = Scene::new(std::env::temp_dir(), "mesh.sc".into());
    s.image.width = 1024;
    s.image.height = 768;
    let mut points = Vec::with_capacity(((n + 1) * (n + 1)) as usize);
    for j in 0..=n {
        for i in 0..=n {
            let (u, v) = (i as f32 / n as f32, j as f32 / n as f32);
            let h = 0.05 * ((u * 40.0).sin() * (v * 37.0).cos()) + 0.02 * ((u + v) * 90.0).sin();
            points.push(Vec3::new(u * 2.0 - 1.0, v * 2.0 - 1.0, h));
        }
    }
    let mut triangles = Vec::with_capacity((2 * n * n) as usize);
    for j in 0..n {
        for i in 0..n {
            let a = j * (n + 1) + i;
            triangles.push([a, a + 1, a + n + 2]);
            triangles.push([a, a + n + 2, a + n + 1]);
        }
    }
    s.geometries.push(GeometryDesc {
        name: "field".into(),
        pos: SourcePos::default(),
        accel: None,
        kind: GeometryKind::Mesh(TriangleMesh {
            points,
            triangles,
            normals: MeshAttr::None,
            uvs: MeshAttr::<Vec2>::None,
            face_shaders: None,
        }),
    });
    s.instances.push(InstanceDesc {
        name: "field.instance".into(),
        pos: SourcePos::default(),
        geometry: 0,
        transform: Transform::Static(Mat4::IDENTITY),
        shaders: vec![None],
        modifiers: vec![],
    });
    let eye = Vec3::new(0.1, -0.9, 0.9);
    // Sunflow's look-at frame: camera-to-world columns (u, v, w, eye).
    let w = eye.normalize();
    let u = Vec3::Z.cross(w).normalize();
    let v = w.cross(u);
    let view = Mat4::from_cols(u.extend(0.0), v.extend(0.0), w.extend(0.0), eye.extend(1.0));
    s.camera = Some(CameraDesc {
        pos: SourcePos::default(),
        lens: Lens::Pinhole {
            fov: 55.0,
            aspect: 4.0 / 3.0,
            shift: Vec2::ZERO,
        },
        shutter: (0.0, 0.0),
        transform: Transform::Static(view),
    });
    s
}

fn main() {
    // `cargo bench` passes `--bench`; ignore arguments.
    let threads: usize = std::env::var("THREADS")
        .ok()
        .and_then(|t| t.parse().ok())
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let scale: u32 = std::env::var("SCALE")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1);
    let skip_sunflow = std::env::var("SKIP_SUNFLOW").is_ok();
    let scenes: Vec<String> = std::env::var("SCENES")
        .map(|s| {
            s.split(',')
                .filter(|s| !s.is_empty())
                .map(str::to_string)
                .collect()
        })
        .unwrap_or_else(|_| {
            let ex = "tests/scenes/sunflow";
            ["Phong001", "Glass001", "Ward001", "AO001", "AO002"]
                .iter()
                .map(|n| format!("{ex}/shader_examples/{n}.sc"))
                .chain([
                    format!("{ex}/bump_demo.sc"),
                    format!("{ex}/gumbo_and_teapot.sc"),
                    format!("{ex}/cornell_box_jensen.sc"),
                    // thinlens depth of field over a large instanced shape
                    format!("{ex}/sphereflake.sc"),
                    format!("{ex}/third_party/threeflow.js/examples/renders/geometry_cubes.sc"),
                    // an image-based light with 200 samples over dense meshes
                    "tests/scenes/bench/ibl_gumbo.sc".to_string(),
                ])
                .collect()
        });
    let tmp = tempfile::tempdir().unwrap();
    println!("threads {threads}, resolution divisor {scale}");
    println!(
        "{:<12} {:>9} {:>10} {:>10} {:>10} {:>10} {:>7} {:>7} {:>9} {:>9} {:>7} {:>8}",
        "scene",
        "size",
        "sunflow s",
        "sf render",
        "sunfarm s",
        "sfm render",
        "ratio",
        "render",
        "sf cpu s",
        "sfm cpu s",
        "cpu",
        "PSNR dB"
    );
    // The slowest scene relative to Sunflow (whole-process wall ratio).
    let mut worst: Option<(String, f64)> = None;
    for rel in &scenes {
        let r = bench_scene(rel, threads, scale, skip_sunflow, tmp.path());
        if let Some(ratio) = r.sunflow_wall.map(|s| s / r.ours_wall) {
            if worst.as_ref().is_none_or(|(_, w)| ratio < *w) {
                worst = Some((r.name.clone(), ratio));
            }
        }
        let fmt = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.2}"));
        println!(
            "{:<12} {:>9} {:>10} {:>10} {:>10.2} {:>10.2} {:>7} {:>7} {:>9} {:>9.2} {:>7} {:>8}",
            r.name,
            format!("{}x{}", r.res.0, r.res.1),
            fmt(r.sunflow_wall),
            fmt(r.sunflow_render),
            r.ours_wall,
            r.ours_render,
            fmt(r.sunflow_wall.map(|s| s / r.ours_wall)),
            fmt(r.sunflow_render.map(|s| s / r.ours_render)),
            fmt(r.sunflow_cpu),
            r.ours_cpu,
            fmt(r.sunflow_cpu.map(|s| s / r.ours_cpu)),
            fmt(r.psnr),
        );
        println!(
            "{:<12} sunfarm parse {:.3} s, build {:.3} s",
            "", r.ours_parse, r.ours_build
        );
    }
    if let Some((name, ratio)) = &worst {
        println!(
            "worst ratio: {ratio:.2}x ({name}), load average {}",
            load_average()
        );
    }
    if std::env::var("SKIP_MESH").is_ok() {
        return;
    }
    let n = 708; // 2·708² = 1,002,528 triangles
    let desc = mesh_scene(n);
    let t0 = Instant::now();
    let built = build(&desc, &BuildOptions::default()).unwrap();
    let build_s = t0.elapsed().as_secs_f64();
    let h = built.height();
    let (t0, c0) = (Instant::now(), thread_cpu());
    let (rays, hits) = built.trace_camera_rays(0, h);
    let (one, one_cpu) = (t0.elapsed().as_secs_f64(), thread_cpu() - c0);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    let (t0, c0) = (Instant::now(), process_cpu());
    let (rays_n, _) = pool.install(|| {
        use rayon::prelude::*;
        // Bands of 8 rows: the tiles of the camera-ray bundles.
        (0..h.div_ceil(8))
            .into_par_iter()
            .map(|b| built.trace_camera_rays(8 * b, 8 * b + 8))
            .reduce(|| (0, 0), |a, b| (a.0 + b.0, a.1 + b.1))
    });
    let (all, all_cpu) = (t0.elapsed().as_secs_f64(), process_cpu() - c0);
    println!(
        "1M-triangle mesh ({} tris, {}): build {:.2} s, {} primary rays ({:.0}% hit)",
        built.triangle_count(),
        std::env::var("SUNFARM_BLAS").unwrap_or_else(|_| "cwbvh".into()),
        build_s,
        rays,
        100.0 * hits as f64 / rays as f64,
    );
    println!(
        "  1 thread: {:.2} Mrays/s wall, {:.2} Mrays per CPU-second",
        rays as f64 / one / 1e6,
        rays as f64 / one_cpu / 1e6
    );
    println!(
        "  {threads} threads: {:.2} Mrays/s wall, {:.2} Mrays per CPU-second; peak RSS {:.0} MiB",
        rays_n as f64 / all / 1e6,
        rays_n as f64 / all_cpu / 1e6,
        peak_rss_mib()
    );
}

/// The 1-minute load average (Linux), for the printed figures.
fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .ok()
        .and_then(|l| l.split_whitespace().next().map(str::to_string))
        .unwrap_or_else(|| "unknown".into())
}
