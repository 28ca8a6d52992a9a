//! Job control over real HTTP on SQLite: pause/resume (also across a
//! restart and for sequences), requeue of canceled and failed jobs, the dry
//! run, the bucket timeline, the ETA, retention and bulk delete, and the new
//! metrics. (Remote workers: `tests/scale_out.rs`.)
mod common;

use common::*;
use reqwest::Method;
use serde_json::Value;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};
use sunfarm::api::ApiConfig;

/// The ETA test measures throughput: it runs alone (write), the other tests
/// of this file beside each other (read). This file is its own test binary
/// (not in `suite`), so no other file's tests run beside it either.
static QUIET: tokio::sync::RwLock<()> = tokio::sync::RwLock::const_new(());

async fn shared() -> tokio::sync::RwLockReadGuard<'static, ()> {
    QUIET.read().await
}

async fn post(server: &TestServer, path: &str) -> (u16, Value) {
    let r = server.req(Method::POST, path).send().await.unwrap();
    let status = r.status().as_u16();
    (status, r.json().await.unwrap())
}

async fn timeline(server: &TestServer, id: &str) -> Vec<Value> {
    let t = server.get_json(&format!("/v1/jobs/{id}/buckets")).await;
    assert_eq!(t["next_cursor"], Value::Null, "{t}");
    t["buckets"].as_array().unwrap().clone()
}

/// Waits until no bucket of the job is leased (in-flight renders of a
/// paused or canceled job have finished or been given back).
async fn wait_nothing_rendering(server: &TestServer, id: &str) {
    let deadline = Instant::now() + Duration::from_secs(60);
    loop {
        let buckets = timeline(server, id).await;
        if buckets.iter().all(|b| b["status"] != "rendering") {
            return;
        }
        assert!(Instant::now() < deadline, "buckets still rendering");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}

fn id_of(job: &Value) -> String {
    job["id"].as_str().unwrap().to_string()
}

fn done_of(job: &Value) -> i64 {
    job["buckets_done"].as_i64().unwrap()
}

/// Renders of every bucket, from `?buckets=true`.
async fn renders(server: &TestServer, id: &str) -> Vec<i64> {
    let job = server
        .get_json(&format!("/v1/jobs/{id}?buckets=true"))
        .await;
    job["stats"]["bucket_renders"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_i64().unwrap())
        .collect()
}

/// The farm's EXR of a completed job equals the library's render of `scene`.
async fn assert_image_is_a_clean_render(server: &TestServer, id: &str, scene: &str) {
    let folder = write_scene_folder(&[("scene.sc", scene.as_bytes())]);
    let want = reference_render(&folder.path().join("scene.sc"));
    let (status, exr) = server.get_bytes(&format!("/v1/jobs/{id}/image.exr")).await;
    assert_eq!(status, 200);
    assert_eq!(decode_exr(&exr), want, "image differs from a clean render");
}

/// Holds a paused job for 3 s and checks nothing moved.
async fn assert_held(server: &TestServer, id: &str) -> i64 {
    wait_nothing_rendering(server, id).await;
    let before = server.job(id).await;
    assert_eq!(before["status"], "paused", "{before}");
    tokio::time::sleep(Duration::from_secs(3)).await;
    let after = server.job(id).await;
    assert_eq!(after["status"], "paused", "{after}");
    assert_eq!(done_of(&after), done_of(&before), "a paused job rendered");
    assert!(timeline(server, id)
        .await
        .iter()
        .all(|b| b["status"] != "rendering"));
    done_of(&after)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn pause_holds_across_a_restart_and_resume_completes() {
    let _shared = shared().await;
    let server = TestServer::start().await;
    let scene = slow_scene(256, 192);
    let job = server.submit_ok(&scene, "?name=pausable").await;
    let id = id_of(&job);
    let total = job["buckets_total"].as_i64().unwrap();
    server
        .wait_job(&id, Duration::from_secs(120), |j| done_of(j) >= 2)
        .await;
    let (status, paused) = post(&server, &format!("/v1/jobs/{id}/pause")).await;
    assert_eq!(status, 200, "{paused}");
    assert_eq!(paused["status"], "paused");
    // Pausing again answers the job unchanged; resume of a job that is not
    // paused, requeue of a paused job, are conflicts.
    assert_eq!(post(&server, &format!("/v1/jobs/{id}/pause")).await.0, 200);
    assert_eq!(
        post(&server, &format!("/v1/jobs/{id}/requeue")).await.0,
        409
    );
    let held = assert_held(&server, &id).await;
    assert!(held < total, "the job finished before it could be paused");
    // Listed as paused; still paused after a restart.
    let list = server.get_json("/v1/jobs?status=paused").await;
    assert_eq!(list["jobs"][0]["id"], id.as_str());
    let data = server.data_dir();
    let dir = server.stop().await;
    let server = TestServer::start_with(move |c| c.data_dir = data, ApiConfig::default()).await;
    let after_restart = assert_held(&server, &id).await;
    assert_eq!(after_restart, held);

    let (status, resumed) = post(&server, &format!("/v1/jobs/{id}/resume")).await;
    assert_eq!(status, 200, "{resumed}");
    assert_eq!(resumed["status"], "rendering");
    assert_eq!(post(&server, &format!("/v1/jobs/{id}/resume")).await.0, 409);
    let done = server.wait_status(&id, "completed").await;
    assert_each_bucket_rendered_once(&done);
    assert_image_is_a_clean_render(&server, &id, &scene).await;
    for action in ["pause", "resume"] {
        assert_eq!(
            post(&server, &format!("/v1/jobs/{id}/{action}")).await.0,
            409,
            "{action} of a completed job"
        );
    }
    let missing = "00000000-0000-7000-8000-000000000000";
    for action in ["pause", "resume", "requeue"] {
        let (status, _) = post(&server, &format!("/v1/jobs/{missing}/{action}")).await;
        assert_eq!(status, 404, "{action}");
    }
    drop(dir);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_paused_sequence_holds_and_resumes_to_every_frame() {
    let _shared = shared().await;
    let server = TestServer::start().await;
    let frame = slow_scene(128, 96);
    let mut form = reqwest::multipart::Form::new()
        .text("scene_pattern", "f.####.sc")
        .text("frames", "1-3");
    for n in 1..=3 {
        form = form.part(
            "asset",
            reqwest::multipart::Part::text(frame.clone()).file_name(format!("f.{n:04}.sc")),
        );
    }
    let r = server
        .req(Method::POST, "/v1/jobs")
        .multipart(form)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 201);
    let job: Value = r.json().await.unwrap();
    let id = id_of(&job);
    server
        .wait_job(&id, Duration::from_secs(120), |j| done_of(j) >= 1)
        .await;
    assert_eq!(post(&server, &format!("/v1/jobs/{id}/pause")).await.0, 200);
    let held = assert_held(&server, &id).await;
    assert!(held < job["buckets_total"].as_i64().unwrap());
    // The timeline names every bucket's frame.
    let buckets = timeline(&server, &id).await;
    assert!(buckets.iter().all(|b| b["frame"].is_i64()));
    let frame2 = server
        .get_json(&format!("/v1/jobs/{id}/buckets?frame=2"))
        .await;
    assert!(frame2["buckets"]
        .as_array()
        .unwrap()
        .iter()
        .all(|b| b["frame"] == 2));
    assert_eq!(post(&server, &format!("/v1/jobs/{id}/resume")).await.0, 200);
    let done = server.wait_status(&id, "completed").await;
    assert_each_bucket_rendered_once(&done);
    assert_eq!(done["frames"]["done"], 3, "{done}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn requeue_of_a_canceled_job_renders_only_the_missing_buckets() {
    let _shared = shared().await;
    let server = TestServer::start().await;
    let scene = slow_scene(256, 192);
    let job = server.submit_ok(&scene, "?name=requeue").await;
    let id = id_of(&job);
    let total = job["buckets_total"].as_i64().unwrap();
    server
        .wait_job(&id, Duration::from_secs(120), |j| done_of(j) >= total / 2)
        .await;
    let (status, _) = post(&server, &format!("/v1/jobs/{id}/cancel")).await;
    assert_eq!(status, 200);
    wait_nothing_rendering(&server, &id).await;
    let kept = renders(&server, &id).await;
    let kept_count = kept.iter().filter(|&&n| n == 1).count() as i64;
    assert!(kept.iter().all(|&n| n <= 1), "{kept:?}");
    assert!(kept_count >= total / 2 && kept_count < total, "{kept:?}");

    let (status, requeued) = post(&server, &format!("/v1/jobs/{id}/requeue")).await;
    assert_eq!(status, 200, "{requeued}");
    assert_eq!(requeued["id"], id.as_str());
    assert_eq!(requeued["attempts"], 2);
    assert_eq!(requeued["status"], "rendering");
    assert_eq!(requeued["error"], Value::Null);
    assert_eq!(requeued["finished_at"], Value::Null);
    assert_eq!(done_of(&requeued), kept_count, "kept buckets stay done");
    let done = server.wait_status(&id, "completed").await;
    // Every bucket rendered exactly once over both attempts: kept ones
    // were not rendered again.
    assert_each_bucket_rendered_once(&done);
    assert_image_is_a_clean_render(&server, &id, &scene).await;
    assert_eq!(
        post(&server, &format!("/v1/jobs/{id}/requeue")).await.0,
        409
    );

    // `all=true` renders everything again, also kept buckets.
    let job = server.submit_ok(&scene, "?name=requeue-all").await;
    let id = id_of(&job);
    server
        .wait_job(&id, Duration::from_secs(120), |j| done_of(j) >= 2)
        .await;
    post(&server, &format!("/v1/jobs/{id}/cancel")).await;
    wait_nothing_rendering(&server, &id).await;
    let before: i64 = renders(&server, &id).await.iter().sum();
    let (status, requeued) = post(&server, &format!("/v1/jobs/{id}/requeue?all=true")).await;
    assert_eq!(status, 200, "{requeued}");
    assert_eq!(done_of(&requeued), 0);
    let done = server.wait_status(&id, "completed").await;
    assert_eq!(done["buckets_done"], total);
    let after: i64 = renders(&server, &id).await.iter().sum();
    assert_eq!(after, before + total, "every bucket rendered again");
    assert_image_is_a_clean_render(&server, &id, &scene).await;
    let (status, _) = post(&server, &format!("/v1/jobs/{id}/requeue?all=maybe")).await;
    assert_eq!(status, 400);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn requeue_of_a_failed_job_resets_its_failures() {
    let _shared = shared().await;
    // Bucket 3 panics on its first 4 claims: the job fails. Requeued, its
    // 5th claim renders.
    let server = TestServer::start_with(
        |c| {
            c.inject_panics = vec![sunfarm::farm::PanicInjection {
                job_name: "flaky".into(),
                bucket: 3,
                times: 4,
            }]
        },
        ApiConfig::default(),
    )
    .await;
    let scene = tiny_scene();
    let job = server.submit_ok(&scene, "?name=flaky").await;
    let id = id_of(&job);
    let failed = server.wait_status(&id, "failed").await;
    assert!(
        failed["error"].as_str().unwrap().contains("bucket 3"),
        "{failed}"
    );
    let bucket3 = |buckets: &[Value]| buckets[3].clone();
    assert_eq!(bucket3(&timeline(&server, &id).await)["failures"], 4);
    let (status, requeued) = post(&server, &format!("/v1/jobs/{id}/requeue")).await;
    assert_eq!(status, 200, "{requeued}");
    let done = server.wait_status(&id, "completed").await;
    assert_eq!(done["attempts"], 2);
    assert_eq!(done["error"], Value::Null);
    let b = bucket3(&timeline(&server, &id).await);
    assert_eq!(b["failures"], 0, "{b}");
    assert_eq!(b["renders"], 1, "{b}");
    assert_eq!(b["attempts"], 5, "{b}");
    assert_image_is_a_clean_render(&server, &id, &scene).await;
}

/// Job folders under the data folder.
fn job_folders(server: &TestServer) -> Vec<String> {
    std::fs::read_dir(server.data_dir().join("jobs"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn check_answers_the_summary_and_creates_nothing() {
    let _shared = shared().await;
    let api = ApiConfig {
        max_upload_bytes: 64 << 10,
        ..ApiConfig::default()
    };
    let server = TestServer::start_with(|_| {}, api).await;
    let check = |body: reqwest::RequestBuilder| async move {
        let r = body.send().await.unwrap();
        let status = r.status().as_u16();
        (status, r.json::<Value>().await.unwrap())
    };
    let raw = |text: String| {
        server
            .req(Method::POST, "/v1/jobs/check?name=dry&priority=7")
            .header("content-type", "text/plain")
            .body(text)
    };
    let (status, summary) = check(raw(tiny_scene())).await;
    assert_eq!(status, 200, "{summary}");
    assert_eq!(summary["name"], "dry");
    assert_eq!(summary["priority"], 7);
    assert_eq!(
        (summary["width"].as_i64(), summary["height"].as_i64()),
        (Some(64), Some(48))
    );
    assert_eq!(summary["buckets_total"], 12);
    assert!(
        summary["estimate"]["memory_bytes"].as_u64().unwrap() > 0,
        "{summary}"
    );
    assert!(summary["estimate"]["rays_per_pixel"].as_u64().unwrap() >= 1);
    assert!(summary["warnings"].is_array());
    assert!(summary.get("frames").is_none());
    // A warning shows as it would on the job.
    let warned = tiny_scene().replace("shader red", "shader nosuchshader");
    let (status, summary) = check(raw(warned)).await;
    assert_eq!(status, 200, "{summary}");
    assert!(
        !summary["warnings"].as_array().unwrap().is_empty(),
        "{summary}"
    );

    // The same errors as a submission.
    let (status, e) = check(raw("image { resolution 10".into())).await;
    assert_eq!(status, 400, "{e}");
    assert_eq!(e["error"]["code"], "bad_scene");
    let huge = tiny_scene().replace("resolution 64 48", "resolution 10000 10000");
    assert_eq!(check(raw(huge)).await.0, 422);
    assert_eq!(check(raw("#".repeat(100 << 10))).await.0, 413);
    let textured =
        server
            .req(Method::POST, "/v1/jobs/check")
            .multipart(reqwest::multipart::Form::new().part(
                "scene",
                reqwest::multipart::Part::text(textured_scene()).file_name("t.sc"),
            ));
    let (status, e) = check(textured).await;
    assert_eq!(status, 400, "a missing texture: {e}");

    // Sequences, as multipart.
    let mut form = reqwest::multipart::Form::new()
        .text("scene_pattern", "f.##.sc")
        .text("frames", "1-4x3");
    for n in [1, 4] {
        form = form.part(
            "asset",
            reqwest::multipart::Part::text(tiny_scene()).file_name(format!("f.{n:02}.sc")),
        );
    }
    let (status, summary) = check(server.req(Method::POST, "/v1/jobs/check").multipart(form)).await;
    assert_eq!(status, 200, "{summary}");
    assert_eq!(summary["frames"]["count"], 2);
    assert_eq!(summary["frames"]["first"], 1);
    assert_eq!(summary["frames"]["last"], 4);
    assert_eq!(summary["buckets_total"], 24);

    // Nothing was created: no job, no upload folder.
    let list = server.get_json("/v1/jobs").await;
    assert_eq!(list["jobs"].as_array().unwrap().len(), 0, "{list}");
    assert_eq!(job_folders(&server), Vec::<String>::new());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_timeline_tells_each_buckets_story() {
    let _shared = shared().await;
    let server = TestServer::start().await;
    let job = server.submit_ok(&tiny_scene(), "").await;
    let id = id_of(&job);
    let done = server.wait_status(&id, "completed").await;
    let buckets = timeline(&server, &id).await;
    assert_eq!(
        buckets.len() as i64,
        done["buckets_total"].as_i64().unwrap()
    );
    let (mut ms, mut rays) = (0, 0);
    for (i, b) in buckets.iter().enumerate() {
        assert_eq!(b["index"], i as i64);
        assert_eq!(b["status"], "done");
        let worker = b["worker"].as_str().unwrap();
        assert!(worker.starts_with("serve:"), "{b}");
        assert_eq!(b["attempts"], 1);
        assert_eq!(b["renders"], 1);
        let start = humantime::parse_rfc3339(b["started_at"].as_str().unwrap()).unwrap();
        let end = humantime::parse_rfc3339(b["finished_at"].as_str().unwrap()).unwrap();
        assert!(end >= start, "{b}");
        assert!(b["w"].as_i64().unwrap() > 0 && b["h"].as_i64().unwrap() > 0);
        ms += b["render_ms"].as_i64().unwrap();
        rays += b["rays"].as_i64().unwrap();
    }
    assert_eq!(rays, done["stats"]["rays"].as_i64().unwrap());
    let render_ms = (done["stats"]["render_seconds"].as_f64().unwrap() * 1000.0).round() as i64;
    assert_eq!(ms, render_ms);
    // Pages.
    let page = server
        .get_json(&format!("/v1/jobs/{id}/buckets?limit=5"))
        .await;
    assert_eq!(page["buckets"].as_array().unwrap().len(), 5);
    assert_eq!(page["next_cursor"], 4);
    let next = server
        .get_json(&format!("/v1/jobs/{id}/buckets?limit=5&cursor=4"))
        .await;
    assert_eq!(next["buckets"][0]["index"], 5);
    for bad in ["limit=0", "limit=10001", "cursor=-2"] {
        let r = server
            .req(Method::GET, &format!("/v1/jobs/{id}/buckets?{bad}"))
            .send()
            .await
            .unwrap();
        assert_eq!(r.status(), 422, "{bad}");
    }
    let r = server
        .req(Method::GET, &format!("/v1/jobs/{id}/buckets?limit=x"))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 400);
}

fn now_secs() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap()
        .as_secs_f64()
}

/// A scene where every bucket costs the same: the camera looks straight
/// down at a plane that fills the frame, fixed supersampling.
fn uniform_scene() -> String {
    scene_with_floor(384, 384, (3, 3), "diff 0.5 0.5 0.5")
        .replace("eye 0 1 -6", "eye 0 4 0")
        .replace("up 0 1 0", "up 0 0 1")
        .replace("target 0 0 0", "target 0 -1 0")
        .replace("c 0 0 0\n  r 1", "c 0 -50 0\n  r 0.01")
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_eta_converges_by_half_the_buckets() {
    let _alone = QUIET.write().await;
    let server = TestServer::start().await;
    let job = server.submit_ok(&uniform_scene(), "?name=eta").await;
    let id = id_of(&job);
    let total = job["buckets_total"].as_i64().unwrap();
    assert_eq!(job["eta_seconds"], Value::Null);
    // ETAs seen between 40 % and 60 % of the buckets, with when.
    let mut samples: Vec<(f64, f64)> = Vec::new();
    let deadline = Instant::now() + Duration::from_secs(300);
    loop {
        let j = server.job(&id).await;
        let done = done_of(&j);
        if j["status"] == "completed" {
            break;
        }
        if (done * 10 >= total * 4) && (done * 10 <= total * 6) {
            if let Some(eta) = j["eta_seconds"].as_f64() {
                samples.push((now_secs(), eta));
            }
        }
        assert!(Instant::now() < deadline, "timed out: {j}");
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    let done = server.job(&id).await;
    assert_eq!(done["eta_seconds"], Value::Null);
    // When the last bucket was done, by the server's clock (this machine's).
    let last = timeline(&server, &id)
        .await
        .iter()
        .map(|b| humantime::parse_rfc3339(b["finished_at"].as_str().unwrap()).unwrap())
        .max()
        .unwrap();
    let last = last.duration_since(UNIX_EPOCH).unwrap().as_secs_f64();
    assert!(samples.len() >= 3, "too few ETA samples: {samples:?}");
    let mut signed: Vec<f64> = samples
        .iter()
        .map(|(at, eta)| (eta - (last - at).max(0.05)) / (last - at).max(0.05))
        .collect();
    signed.sort_by(|a, b| a.partial_cmp(b).unwrap());
    println!("ETA signed relative errors (+: too long): {signed:.2?}");
    let mut errors: Vec<f64> = samples
        .iter()
        .map(|(at, eta)| {
            let actual = (last - at).max(0.05);
            (eta - actual).abs() / actual
        })
        .collect();
    errors.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let median = errors[errors.len() / 2];
    println!(
        "ETA relative error around half: median {median:.3}, samples {}, render {:.1} s",
        errors.len(),
        done["stats"]["wall_seconds"].as_f64().unwrap()
    );
    assert!(
        median < 0.3,
        "ETA error {median:.2} at half: {samples:?}, last {last}"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_eta_after_a_resume_leaves_the_pause_out() {
    let _alone = QUIET.write().await;
    let server = TestServer::start().await;
    let submitted = Instant::now();
    let job = server.submit_ok(&uniform_scene(), "?name=eta-pause").await;
    let id = id_of(&job);
    let total = job["buckets_total"].as_i64().unwrap();
    let mut events = SseReader::open(&server, &format!("/v1/jobs/{id}/events"), None).await;
    let before = server
        .wait_job(&id, Duration::from_secs(300), |j| {
            done_of(j) * 8 >= total && j["eta_seconds"].is_number()
        })
        .await;
    let eta_before = before["eta_seconds"].as_f64().unwrap();
    assert_eq!(post(&server, &format!("/v1/jobs/{id}/pause")).await.0, 200);
    // Paused for three times as long as it rendered (at least 3 s, at most
    // 30 s, inside the ETA's one-minute window): counted as rendering time,
    // the pause would make the ETA at least three times as long.
    let rendered = submitted.elapsed();
    let hold = (rendered * 3).clamp(Duration::from_secs(3), Duration::from_secs(30));
    tokio::time::sleep(hold).await;
    wait_nothing_rendering(&server, &id).await;
    let (status, resumed) = post(&server, &format!("/v1/jobs/{id}/resume")).await;
    assert_eq!(status, 200, "{resumed}");
    assert_eq!(resumed["status"], "rendering", "{resumed}");
    let eta_after = resumed["eta_seconds"]
        .as_f64()
        .unwrap_or_else(|| panic!("no ETA right after the resume: {resumed}"));
    println!(
        "ETA before the pause {eta_before:.2} s, after {eta_after:.2} s \
         (rendered {rendered:?}, paused {hold:?})"
    );
    assert!(
        eta_after < 3.0 * eta_before,
        "the pause inflated the ETA: {eta_before:.2} s before, {eta_after:.2} s after"
    );
    // The job stream's status after the resume carries the same estimate.
    events
        .until(|(_, e, d)| e == "status" && d["status"] == "paused")
        .await;
    let seen = events
        .until(|(_, e, d)| e == "status" && d["status"] == "rendering")
        .await;
    let (_, _, status_event) = seen.last().unwrap();
    let streamed = status_event["eta_seconds"]
        .as_f64()
        .unwrap_or_else(|| panic!("status event without an ETA: {status_event}"));
    assert!(streamed < 3.0 * eta_before, "{streamed} vs {eta_before}");
    drop(events);
    server.wait_status(&id, "completed").await;
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn retention_and_bulk_delete_remove_jobs_and_files() {
    let _shared = shared().await;
    let server = TestServer::start_with(
        |c| c.retention.completed = Some(Duration::from_secs(1)),
        ApiConfig::default(),
    )
    .await;
    let job = server.submit_ok(&tiny_scene(), "?name=short-lived").await;
    let id = id_of(&job);
    server.wait_status(&id, "completed").await;
    assert!(job_folders(&server).contains(&id));
    let deadline = Instant::now() + Duration::from_secs(30);
    loop {
        let r = server
            .req(Method::GET, &format!("/v1/jobs/{id}"))
            .send()
            .await
            .unwrap();
        // The row goes first, then the folder.
        if r.status() == 404 && !job_folders(&server).contains(&id) {
            break;
        }
        assert!(
            Instant::now() < deadline,
            "retention never removed the job and its files"
        );
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    drop(server);

    // Bulk: only the status and age asked for.
    let server = TestServer::start().await;
    let mut canceled = Vec::new();
    for _ in 0..3 {
        let job = server.submit_ok(&slow_scene(640, 480), "?priority=0").await;
        post(&server, &format!("/v1/jobs/{}/cancel", id_of(&job))).await;
        canceled.push(id_of(&job));
    }
    let kept = server.submit_ok(&tiny_scene(), "").await;
    server.wait_status(&id_of(&kept), "completed").await;
    let delete = |query: &str| {
        let r = server.req(Method::DELETE, &format!("/v1/jobs?{query}"));
        async move {
            let r = r.send().await.unwrap();
            let status = r.status().as_u16();
            (status, r.json::<Value>().await.unwrap())
        }
    };
    let (status, n) = delete("status=canceled&finished_before=2000-01-01T00:00:00Z").await;
    assert_eq!((status, n["deleted"].as_u64()), (200, Some(0)));
    let (status, n) = delete("status=canceled&finished_before=2099-01-01T00:00:00%2B02:00").await;
    assert_eq!((status, n["deleted"].as_u64()), (200, Some(3)), "{n}");
    for id in &canceled {
        assert!(!job_folders(&server).contains(id));
    }
    assert_eq!(server.job(&id_of(&kept)).await["status"], "completed");
    assert!(job_folders(&server).contains(&id_of(&kept)));
    assert_eq!(delete("status=rendering").await.0, 422);
    assert_eq!(delete("status=nope").await.0, 400);
    assert_eq!(delete("").await.0, 400);
    assert_eq!(delete("status=completed&finished_before=soon").await.0, 400);
    let (status, n) = delete("status=completed").await;
    assert_eq!((status, n["deleted"].as_u64()), (200, Some(1)));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn metrics_count_paused_jobs_and_time_buckets_and_queue_waits() {
    let _shared = shared().await;
    let server = TestServer::start().await;
    let job = server.submit_ok(&tiny_scene(), "").await;
    server.wait_status(&id_of(&job), "completed").await;
    let paused = server.submit_ok(&slow_scene(640, 480), "?priority=0").await;
    post(&server, &format!("/v1/jobs/{}/pause", id_of(&paused))).await;
    let text = server
        .req(Method::GET, "/metrics")
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    let sample = |name: &str| -> f64 {
        text.lines()
            .find(|l| l.starts_with(name))
            .and_then(|l| l.rsplit(' ').next())
            .and_then(|v| v.parse().ok())
            .unwrap_or_else(|| panic!("no {name} in {text}"))
    };
    assert_eq!(sample("sunfarm_jobs{status=\"paused\"}"), 1.0);
    assert_eq!(sample("sunfarm_jobs{status=\"completed\"}"), 1.0);
    assert!(sample("sunfarm_bucket_render_seconds_count") >= 12.0);
    assert!(sample("sunfarm_queue_wait_seconds_count") >= 1.0);
    assert!(text.contains("# TYPE sunfarm_bucket_render_seconds histogram"));
    assert!(text.contains("sunfarm_queue_wait_seconds_bucket{le=\"+Inf\"}"));
}
