//! Parse speed on a generated scene with a 1,000,000-triangle generic-mesh
//! (~60 MB: points, triangles, vertex normals and uvs, Blender-style 6-decimal
//! numbers). Target: ≥ 150 MB/s on one core.
use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use std::fmt::Write;
use std::time::Duration;
use sunfarm::scene::{parse_source, ParseOptions};

/// A grid of (n+1)² points and 2n² triangles, written like an exporter would.
pub fn big_mesh_scene(n: usize) -> String {
    let np = (n + 1) * (n + 1);
    let mut s = String::with_capacity(64 << 20);
    s.push_str("image {\n  resolution 640 480\n  aa 0 1\n}\n\n");
    s.push_str("camera {\n  type pinhole\n  eye 0 -5 5\n  target 0 0 0\n  up 0 0 1\n  fov 45\n  aspect 1.333\n}\n\n");
    s.push_str("shader {\n  name grey\n  type diffuse\n  diff 0.7 0.7 0.7\n}\n\n");
    s.push_str("object {\n  shader grey\n  type generic-mesh\n  name terrain\n");
    writeln!(s, "  points {np}").unwrap();
    for j in 0..=n {
        for i in 0..=n {
            let (x, y) = (
                i as f64 / n as f64 * 2.0 - 1.0,
                j as f64 / n as f64 * 2.0 - 1.0,
            );
            let z = 0.1 * (x * 7.0).sin() * (y * 5.0).cos();
            writeln!(s, "    {x:.6} {y:.6} {z:.6}").unwrap();
        }
    }
    writeln!(s, "  triangles {}", 2 * n * n).unwrap();
    for j in 0..n {
        for i in 0..n {
            let a = j * (n + 1) + i;
            let (b, c, d) = (a + 1, a + n + 1, a + n + 2);
            writeln!(s, "    {a} {b} {d}\n    {a} {d} {c}").unwrap();
        }
    }
    s.push_str("  normals vertex\n");
    for k in 0..np {
        let t = k as f64 * 1e-3;
        writeln!(
            s,
            "    {:.6} {:.6} {:.6}",
            0.1 * t.sin(),
            0.1 * t.cos(),
            0.99
        )
        .unwrap();
    }
    s.push_str("  uvs vertex\n");
    for j in 0..=n {
        for i in 0..=n {
            writeln!(
                s,
                "    {:.6} {:.6}",
                i as f64 / n as f64,
                j as f64 / n as f64
            )
            .unwrap();
        }
    }
    s.push_str("}\n");
    s
}

/// CPU time consumed by the calling thread (`CLOCK_THREAD_CPUTIME_ID`).
fn thread_cpu_time() -> Duration {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime only writes the timespec we pass.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    assert_eq!(rc, 0, "clock_gettime(CLOCK_THREAD_CPUTIME_ID) failed");
    Duration::new(ts.tv_sec as u64, ts.tv_nsec as u32)
}

fn parse_big_mesh(c: &mut Criterion) {
    // 707² × 2 = 999,698 triangles; 708 × 708 points.
    let src = big_mesh_scene(707);
    let root = std::env::temp_dir();
    let opts = ParseOptions::default();
    let scene = parse_source(&root, "bench.sc", src.as_bytes(), &opts).expect("bench scene parses");
    assert_eq!(scene.triangle_count(), 2 * 707 * 707);
    let mb = src.len() as f64 / 1e6;
    let mut g = c.benchmark_group("parse");
    g.throughput(Throughput::Bytes(src.len() as u64));
    g.sample_size(10);
    g.bench_function(
        format!("generic-mesh 1M triangles ({mb:.1} MB), wall time"),
        |b| {
            b.iter(|| {
                parse_source(
                    &root,
                    "bench.sc",
                    std::hint::black_box(src.as_bytes()),
                    &opts,
                )
                .unwrap()
            })
        },
    );
    // On a shared machine wall time includes waiting for a core; the CPU time
    // of the parsing thread is the "one core" figure.
    g.bench_function(
        format!("generic-mesh 1M triangles ({mb:.1} MB), thread CPU time"),
        |b| {
            b.iter_custom(|iters| {
                let start = thread_cpu_time();
                for _ in 0..iters {
                    std::hint::black_box(
                        parse_source(&root, "bench.sc", src.as_bytes(), &opts).unwrap(),
                    );
                }
                thread_cpu_time() - start
            })
        },
    );
    g.finish();
}

criterion_group!(benches, parse_big_mesh);
criterion_main!(benches);
