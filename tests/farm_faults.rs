//! Transient faults never fail a job: a full disk or an fd shortage in the
//! middle of a render (injected through `FarmConfig::io_faults`) makes
//! `/readyz` answer 503 and the job wait, then it completes with every
//! bucket stored once and the same image as an uninterrupted render. Render
//! panics still fail the job, once. Start-up recovery never deletes job
//! folders the database does not know.
use crate::common;

use common::*;
use reqwest::Method;
use serde_json::Value;
use std::sync::Arc;
use std::time::{Duration, Instant};
use sunfarm::api::ApiConfig;
use sunfarm::farm::{
    Farm, FarmConfig, FarmError, FarmEvent, FaultPoint, IoFaults, OrphanPolicy, PanicInjection,
};

fn s(v: &Value) -> &str {
    v.as_str().unwrap()
}

async fn start_with_faults(faults: &Arc<IoFaults>) -> TestServer {
    let faults = faults.clone();
    TestServer::start_with(
        move |c| {
            c.io_faults = Some(faults);
            c.health_probe_interval = Duration::from_millis(100);
        },
        ApiConfig::default(),
    )
    .await
}

async fn readyz(server: &TestServer) -> (u16, String) {
    let r = server
        .client
        .get(server.url("/readyz"))
        .send()
        .await
        .unwrap();
    (r.status().as_u16(), r.text().await.unwrap())
}

async fn wait_readyz(server: &TestServer, status: u16, within: Duration) -> String {
    let deadline = Instant::now() + within;
    loop {
        let (got, body) = readyz(server).await;
        if got == status {
            return body;
        }
        assert!(
            Instant::now() < deadline,
            "/readyz stayed {got} ({body}), expected {status}"
        );
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

/// Holds a fault for `hold` while checking the job never ends and storing
/// stops; returns the job as it was when the fault started.
async fn hold_fault(server: &TestServer, id: &str, hold: Duration) -> Value {
    let at_start = server.job(id).await;
    let end = Instant::now() + hold;
    while Instant::now() < end {
        let job = server.job(id).await;
        let status = s(&job["status"]);
        assert_eq!(status, "rendering", "job changed during the fault: {job}");
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    at_start
}

/// Per-bucket render counts (`?buckets=true`).
async fn bucket_renders(server: &TestServer, id: &str) -> Vec<i64> {
    let job: Value = server
        .req(Method::GET, &format!("/v1/jobs/{id}?buckets=true"))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    job["stats"]["bucket_renders"]
        .as_array()
        .unwrap_or_else(|| panic!("no bucket_renders: {job}"))
        .iter()
        .map(|v| v.as_i64().unwrap())
        .collect()
}

/// Completed, nothing counted as a failure, each bucket stored once, the
/// same image as a render through the library.
async fn assert_completed_like_uninterrupted(server: &TestServer, id: &str, scene: &str) {
    let job = server.wait_status(id, "completed").await;
    assert_eq!(job["stats"]["bucket_failures"], 0, "{job}");
    assert_each_bucket_rendered_once(&job);
    let (status, exr) = server.get_bytes(&format!("/v1/jobs/{id}/image.exr")).await;
    assert_eq!(status, 200);
    let folder = write_scene_folder(&[("scene.sc", scene.as_bytes())]);
    assert!(
        decode_exr(&exr) == reference_render(&folder.path().join("scene.sc")),
        "image differs from an uninterrupted render"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn eight_seconds_of_full_disk_mid_render_then_the_job_completes() {
    let faults = IoFaults::new();
    let server = start_with_faults(&faults).await;
    let scene = slow_scene(320, 224);
    let job = server.submit_ok(&scene, "?name=full-disk").await;
    let id = s(&job["id"]).to_string();
    let total = job["buckets_total"].as_i64().unwrap();
    server
        .wait_job(&id, Duration::from_secs(120), |j| {
            j["buckets_done"].as_i64().unwrap() >= 8
        })
        .await;

    faults.fail_with(libc::ENOSPC);
    let why = wait_readyz(&server, 503, Duration::from_secs(3)).await;
    assert!(why.contains("No space left on device"), "{why}");
    let before = hold_fault(&server, &id, Duration::from_secs(8)).await;
    let done_before = before["buckets_done"].as_i64().unwrap();
    assert!(done_before < total, "finished before the fault: {before}");
    let renders_before = bucket_renders(&server, &id).await;
    assert!(faults
        .hits()
        .iter()
        .any(|(_, p)| *p == FaultPoint::TileCommit));
    faults.clear();
    wait_readyz(&server, 200, Duration::from_secs(5)).await;

    assert_completed_like_uninterrupted(&server, &id, &scene).await;
    // Every bucket stored before the fault was kept, not rendered again.
    let renders_after = bucket_renders(&server, &id).await;
    let kept = renders_before.iter().filter(|&&r| r == 1).count() as i64;
    assert!(kept >= done_before, "{renders_before:?}");
    for (k, (b, a)) in renders_before.iter().zip(&renders_after).enumerate() {
        if *b == 1 {
            assert_eq!(*a, 1, "bucket {k} rendered again: {renders_after:?}");
        }
    }
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn too_many_open_files_backs_off_then_the_job_completes() {
    let faults = IoFaults::new();
    let server = start_with_faults(&faults).await;
    let scene = slow_scene(320, 224);
    let job = server.submit_ok(&scene, "?name=no-fds").await;
    let id = s(&job["id"]).to_string();
    server
        .wait_job(&id, Duration::from_secs(120), |j| {
            j["buckets_done"].as_i64().unwrap() >= 8
        })
        .await;

    // Only storing fails: the probe's one file still opens, so the farm
    // keeps trying, and the backoff must pace it.
    let t0 = Instant::now();
    faults.fail_at(
        libc::EMFILE,
        &[FaultPoint::TileCommit, FaultPoint::FinalImage],
    );
    let why = wait_readyz(&server, 503, Duration::from_secs(3)).await;
    assert!(why.contains("Too many open files"), "{why}");
    hold_fault(&server, &id, Duration::from_secs(6)).await;
    faults.clear();
    let hits: Vec<Duration> = faults
        .hits()
        .iter()
        .map(|(t, _)| t.saturating_duration_since(t0))
        .collect();
    // Old behaviour: a retry per bucket render, hundreds in 6 s.
    assert!(
        (3..=14).contains(&hits.len()),
        "{} attempts in 6 s: {hits:?}",
        hits.len()
    );
    // No burst beyond the buckets already in flight (2 threads + 1 queued).
    for (i, t) in hits.iter().enumerate() {
        let burst = hits[i..]
            .iter()
            .take_while(|u| **u < *t + Duration::from_millis(200))
            .count();
        assert!(burst <= 4, "{burst} attempts within 200 ms: {hits:?}");
    }
    let widest = hits
        .windows(2)
        .map(|w| w[1] - w[0])
        .max()
        .unwrap_or_default();
    assert!(
        widest >= Duration::from_secs(1),
        "no growing backoff: {hits:?}"
    );

    wait_readyz(&server, 200, Duration::from_secs(35)).await;
    assert_completed_like_uninterrupted(&server, &id, &scene).await;
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_full_disk_while_assembling_waits_instead_of_failing() {
    let faults = IoFaults::new();
    let server = start_with_faults(&faults).await;
    faults.fail_at(libc::ENOSPC, &[FaultPoint::FinalImage]);
    let scene = tiny_scene();
    let job = server.submit_ok(&scene, "?name=assemble").await;
    let id = s(&job["id"]).to_string();
    server
        .wait_job(&id, Duration::from_secs(60), |j| {
            j["buckets_done"] == j["buckets_total"]
        })
        .await;
    wait_readyz(&server, 503, Duration::from_secs(3)).await;
    hold_fault(&server, &id, Duration::from_secs(2)).await;
    assert!(faults.hits().len() >= 2, "assembly not retried");
    faults.clear();
    assert_completed_like_uninterrupted(&server, &id, &scene).await;
    wait_readyz(&server, 200, Duration::from_secs(5)).await;
    server.stop().await;
}

/// A server whose farm the test holds (to watch its events).
async fn serve_farm(config: FarmConfig) -> (Farm, String, tokio::task::JoinHandle<()>) {
    let farm = Farm::start(config).await.unwrap();
    let app = sunfarm::api::router(farm.clone(), &ApiConfig::default());
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let base = format!("http://{}", listener.local_addr().unwrap());
    let handle = tokio::spawn(async move {
        axum::serve(listener, app).await.unwrap();
    });
    (farm, base, handle)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn render_panics_fail_the_job_once_after_three_retries() {
    let dir = tempfile::tempdir().unwrap();
    let mut config = FarmConfig::new(dir.path().join("data"));
    config.threads = 2;
    // Two buckets that always panic: both run out of tries at about the
    // same time, yet the job fails once.
    config.inject_panics = (0..2)
        .map(|bucket| PanicInjection {
            job_name: "doomed".into(),
            bucket,
            times: i64::MAX,
        })
        .collect();
    let (farm, base, http) = serve_farm(config).await;
    let mut events = farm.subscribe();
    let client = reqwest::Client::new();
    let job: Value = client
        .post(format!("{base}/v1/jobs?name=doomed"))
        .header("content-type", "text/plain")
        .body(tiny_scene())
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    let id = s(&job["id"]).to_string();
    let deadline = Instant::now() + Duration::from_secs(60);
    loop {
        let job: Value = client
            .get(format!("{base}/v1/jobs/{id}"))
            .send()
            .await
            .unwrap()
            .json()
            .await
            .unwrap();
        if job["status"] == "failed" {
            let error = s(&job["error"]);
            assert!(error.contains("failed 4 times"), "{error}");
            assert!(error.contains("injected render failure"), "{error}");
            break;
        }
        assert!(Instant::now() < deadline, "{job}");
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    // Let the other bucket's last failure arrive too.
    tokio::time::sleep(Duration::from_millis(500)).await;
    let mut failed_events = 0;
    while let Ok(event) = events.try_recv() {
        if let FarmEvent::Status { job_id, status } = event {
            if job_id == id && status == sunfarm::store::JobStatus::Failed {
                failed_events += 1;
            }
        }
    }
    assert_eq!(failed_events, 1);
    let buckets = farm.store().buckets_of(&id).await.unwrap();
    assert!(buckets.iter().any(|b| b.failures == 4), "{buckets:?}");
    assert!(buckets.iter().all(|b| b.failures <= 4), "{buckets:?}");
    http.abort();
    farm.shutdown().await;
    farm.close().await;
}

/// A data folder with one completed job, the server stopped.
async fn data_with_a_rendered_job() -> (tempfile::TempDir, String) {
    let server = TestServer::start().await;
    let job = server.submit_ok(&tiny_scene(), "").await;
    let id = s(&job["id"]).to_string();
    server.wait_status(&id, "completed").await;
    (server.stop().await, id)
}

fn config_on(data: &std::path::Path, orphans: OrphanPolicy) -> FarmConfig {
    let mut config = FarmConfig::new(data);
    config.threads = 1;
    config.orphans = orphans;
    config
}

fn replace_database(data: &std::path::Path) {
    for name in ["sunfarm.db", "sunfarm.db-wal", "sunfarm.db-shm"] {
        let _ = std::fs::remove_file(data.join(name));
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_replaced_database_refuses_to_start_unless_told_what_to_do() {
    let (dir, id) = data_with_a_rendered_job().await;
    let data = dir.path().join("data");
    let job_dir = data.join("jobs").join(&id);
    assert!(job_dir.join("image.exr").exists());
    replace_database(&data);

    let refused = Farm::start(config_on(&data, OrphanPolicy::Keep)).await;
    let Err(err @ FarmError::Recovery(_)) = refused else {
        panic!("started on a replaced database");
    };
    let msg = err.to_string();
    assert!(msg.contains(&id), "{msg}");
    assert!(
        msg.contains("--adopt-orphans") && msg.contains("--discard-orphans"),
        "{msg}"
    );
    assert!(job_dir.join("image.exr").exists(), "refusing deleted files");

    // Adopt (on the fresh database the refused start left): moved aside,
    // the farm starts.
    let farm = Farm::start(config_on(&data, OrphanPolicy::Adopt))
        .await
        .unwrap();
    assert!(!job_dir.exists());
    assert!(data.join("orphans").join(&id).join("image.exr").exists());
    farm.shutdown().await;
    farm.close().await;

    // Discard: deleted.
    let (dir2, id2) = data_with_a_rendered_job().await;
    let data2 = dir2.path().join("data");
    replace_database(&data2);
    let farm = Farm::start(config_on(&data2, OrphanPolicy::Discard))
        .await
        .unwrap();
    assert!(!data2.join("jobs").join(&id2).exists());
    assert!(!data2.join("orphans").join(&id2).exists());
    farm.shutdown().await;
    farm.close().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_unknown_job_folder_beside_known_jobs_is_moved_not_deleted() {
    let (dir, id) = data_with_a_rendered_job().await;
    let data = dir.path().join("data");
    let stray = data
        .join("jobs")
        .join("0190aaaa-0000-7000-8000-000000000000");
    std::fs::create_dir_all(stray.join("tiles")).unwrap();
    std::fs::write(stray.join("tiles/000000.tile"), b"precious").unwrap();

    let farm = Farm::start(config_on(&data, OrphanPolicy::Keep))
        .await
        .unwrap();
    assert!(data.join("jobs").join(&id).join("image.exr").exists());
    assert!(!stray.exists());
    let moved = data.join("orphans/0190aaaa-0000-7000-8000-000000000000/tiles/000000.tile");
    assert_eq!(std::fs::read(moved).unwrap(), b"precious");
    farm.shutdown().await;
    farm.close().await;
}
