//! Rendering runs in a child render process, so the server survives
//! whatever a scene does: a render process that aborts (as a failed
//! allocation does) costs only its buckets, which are retried and, after the
//! retries, fail the job with a clear message; a cancel stops a running
//! bucket at once; the bucket time limit fails a bucket that never ends; and
//! submissions are checked off the render threads, so a small scene is
//! accepted at once while heavy work renders.
mod common;

use common::{tiny_scene, TestServer};
use std::time::{Duration, Instant};
use sunfarm::api::ApiConfig;
use sunfarm::farm::PanicInjection;

/// The tests of this file that keep render processes busy run one at a
/// time: the CPU measure counts every render process of this test binary.
static BUSY_RENDERS: tokio::sync::Mutex<()> = tokio::sync::Mutex::const_new(());

/// A scene whose every bucket renders for minutes: path GI with many samples.
fn heavy_scene(samples: u32) -> String {
    tiny_scene().replace(
        "bucket 16 row",
        &format!("bucket 16 row\ngi {{\n  type path\n  samples {samples}\n}}"),
    )
}

/// CPU seconds used so far by this process's render-process children.
fn render_process_cpu_seconds() -> Option<f64> {
    let me = std::process::id();
    let tick = 100.0; // USER_HZ on Linux
    let mut total = None;
    for entry in std::fs::read_dir("/proc").ok()?.flatten() {
        let Ok(pid) = entry.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let Ok(stat) = std::fs::read_to_string(format!("/proc/{pid}/stat")) else {
            continue;
        };
        // Fields after the parenthesised command name.
        let Some(rest) = stat.rsplit_once(')').map(|(_, r)| r) else {
            continue;
        };
        let f: Vec<&str> = rest.split_whitespace().collect();
        let ppid: u32 = f.get(1).and_then(|v| v.parse().ok()).unwrap_or(0);
        let cmdline = std::fs::read(format!("/proc/{pid}/cmdline")).unwrap_or_default();
        if ppid != me || !String::from_utf8_lossy(&cmdline).contains("render-process") {
            continue;
        }
        let utime: f64 = f.get(11).and_then(|v| v.parse().ok()).unwrap_or(0.0);
        let stime: f64 = f.get(12).and_then(|v| v.parse().ok()).unwrap_or(0.0);
        *total.get_or_insert(0.0) += (utime + stime) / tick;
    }
    total
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_render_process_that_aborts_fails_only_its_job_after_the_retries() {
    let _one_at_a_time = BUSY_RENDERS.lock().await;
    let server = TestServer::start_with(
        |f| {
            f.inject_aborts = vec![PanicInjection {
                job_name: "crashy".into(),
                bucket: 3,
                times: 99,
            }]
        },
        ApiConfig::default(),
    )
    .await;
    let job = server.submit_ok(&tiny_scene(), "?name=crashy").await;
    let id = job["id"].as_str().unwrap();
    let failed = server
        .wait_job(id, Duration::from_secs(120), |j| {
            j["status"] != "queued" && j["status"] != "rendering"
        })
        .await;
    assert_eq!(failed["status"], "failed", "{failed}");
    let error = failed["error"].as_str().unwrap();
    assert!(
        error.contains("render process crashed") && error.contains("bucket 3"),
        "{error}"
    );
    assert_eq!(server.healthz().await, 200);
    // The farm renders on: a new process takes the next job.
    let ok = server.submit_ok(&tiny_scene(), "?name=fine").await;
    let done = server
        .wait_status(ok["id"].as_str().unwrap(), "completed")
        .await;
    common::assert_each_bucket_rendered_once(&done);
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn cancel_stops_running_buckets_and_the_cpu_goes_idle() {
    let _one_at_a_time = BUSY_RENDERS.lock().await;
    let server = TestServer::start_with(
        |f| {
            f.budget.max_rays_per_pixel = u64::MAX;
            f.budget.max_build_rays = u64::MAX;
        },
        ApiConfig::default(),
    )
    .await;
    let job = server
        .submit_ok(&heavy_scene(1_000_000), "?name=endless")
        .await;
    let id = job["id"].as_str().unwrap().to_string();
    server.wait_status(&id, "rendering").await;
    // Let the render threads get deep into their buckets: a CPU-second of
    // rendering (however long a loaded machine takes to give it).
    let busy0 = loop {
        if let Some(s) = render_process_cpu_seconds() {
            break s;
        }
        tokio::time::sleep(Duration::from_millis(10)).await;
    };
    let deadline = Instant::now() + Duration::from_secs(30);
    while render_process_cpu_seconds().unwrap() - busy0 < 1.0 {
        assert!(
            Instant::now() < deadline,
            "the render process never got busy"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    let r = server
        .req(reqwest::Method::POST, &format!("/v1/jobs/{id}/cancel"))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200);
    let canceled_at = Instant::now();
    // Within a second of the cancel the render threads are idle.
    tokio::time::sleep(Duration::from_millis(1000)).await;
    let idle0 = render_process_cpu_seconds().unwrap_or(0.0);
    tokio::time::sleep(Duration::from_millis(1000)).await;
    let idle = render_process_cpu_seconds().unwrap_or(0.0) - idle0;
    assert!(
        idle < 0.1,
        "render process still used {idle} CPU-s in the second after {:?} past the cancel",
        canceled_at.elapsed() - Duration::from_millis(1000)
    );
    assert_eq!(server.healthz().await, 200);
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_bucket_past_its_time_limit_fails_the_job_with_a_clear_error() {
    let _one_at_a_time = BUSY_RENDERS.lock().await;
    let server = TestServer::start_with(
        |f| {
            f.max_bucket_time = Duration::from_secs(1);
            f.budget.max_rays_per_pixel = u64::MAX;
            f.budget.max_build_rays = u64::MAX;
        },
        ApiConfig::default(),
    )
    .await;
    let job = server
        .submit_ok(&heavy_scene(1_000_000), "?name=slow")
        .await;
    let id = job["id"].as_str().unwrap();
    let failed = server
        .wait_job(id, Duration::from_secs(120), |j| {
            j["status"] != "queued" && j["status"] != "rendering"
        })
        .await;
    assert_eq!(failed["status"], "failed", "{failed}");
    let error = failed["error"].as_str().unwrap();
    assert!(error.contains("time limit of 1 s"), "{error}");
    assert_eq!(server.healthz().await, 200);
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_small_scene_is_accepted_at_once_while_heavy_work_renders() {
    let _one_at_a_time = BUSY_RENDERS.lock().await;
    let server = TestServer::start_with(
        |f| {
            f.budget.max_rays_per_pixel = u64::MAX;
            f.budget.max_build_rays = u64::MAX;
        },
        ApiConfig::default(),
    )
    .await;
    let heavy = server
        .submit_ok(&heavy_scene(1_000_000), "?name=heavy")
        .await;
    let heavy_id = heavy["id"].as_str().unwrap().to_string();
    server.wait_status(&heavy_id, "rendering").await;
    tokio::time::sleep(Duration::from_millis(500)).await;
    let mut worst = Duration::ZERO;
    for _ in 0..5 {
        let t = Instant::now();
        server.submit_ok(&tiny_scene(), "?name=small").await;
        worst = worst.max(t.elapsed());
    }
    eprintln!("slowest small submit while rendering: {worst:?}");
    // The target is < 1 s; the bound leaves room for a loaded CI machine.
    assert!(worst < Duration::from_secs(3), "{worst:?}");
    assert_eq!(server.healthz().await, 200);
    let r = server
        .req(reqwest::Method::DELETE, &format!("/v1/jobs/{heavy_id}"))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 204);
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn scene_bombs_get_422_naming_the_block_at_once() {
    let server = TestServer::start().await;
    let head = "camera { type pinhole eye 0 0 -5 target 0 0 0 up 0 1 0 fov 45 aspect 1 }\n\
                light { type point color 1 1 1 power 10 p 0 5 -5 }\n\
                shader { name s type diffuse diff 1 1 1 }\n";
    for (bomb, words) in [
        ("object { shader s type teapot subdivs 100000 }", "teapot subdivs 100000"),
        ("gi { type igi samples 64 sets 2000000000 b 0.00003 bias-samples 0 }", "sets 2000000000"),
        ("photons { caustics 2000000000 kd 64 0.5 }\nobject { shader s type sphere c 0 0 0 r 1 }", "caustics 2000000000"),
        ("gi { type path samples 2000000000 }\nobject { shader s type sphere c 0 0 0 r 1 }", "path samples 2000000000"),
        ("object { shader s type julia iterations 2000000000 }", "iterations 2000000000"),
    ] {
        let t = Instant::now();
        let r = server.submit_raw(&format!("{head}{bomb}\n"), "").await;
        let took = t.elapsed();
        assert_eq!(r.status(), 422, "{bomb}");
        let e: serde_json::Value = r.json().await.unwrap();
        let e = &e["error"];
        assert_eq!(e["line"], 4, "{e}");
        assert_eq!(e["file"], "scene.sc", "{e}");
        assert!(e["message"].as_str().unwrap().contains(words), "{e}");
        assert!(took < Duration::from_secs(5), "{bomb}: {took:?}");
        eprintln!("{words}: 422 in {took:?}");
        assert_eq!(server.healthz().await, 200);
    }
    let jobs: serde_json::Value = server.get_json("/v1/jobs").await;
    assert_eq!(jobs["jobs"].as_array().unwrap().len(), 0, "{jobs}");
    server.stop().await;
}
