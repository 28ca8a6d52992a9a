//! Scheduling through the real server: cancel, delete, priority order, many
//! concurrent jobs, retries of failing buckets.
use crate::common;

use common::*;
use reqwest::Method;
use serde_json::Value;
use std::time::Duration;
use sunfarm::api::ApiConfig;
use sunfarm::farm::PanicInjection;

fn s(v: &Value) -> &str {
    v.as_str().unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn cancel_stops_within_one_bucket() {
    let server = TestServer::start_with(|c| c.threads = 1, ApiConfig::default()).await;
    let job = server.submit_ok(&slow_scene(240, 160), "").await;
    let id = s(&job["id"]).to_string();
    let total = job["buckets_total"].as_i64().unwrap();
    server
        .wait_job(&id, Duration::from_secs(60), |j| {
            j["buckets_done"].as_i64().unwrap() >= 1
        })
        .await;
    let r = server
        .req(Method::POST, &format!("/v1/jobs/{id}/cancel"))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200);
    let canceled: Value = r.json().await.unwrap();
    assert_eq!(canceled["status"], "canceled");
    let at_cancel = canceled["buckets_done"].as_i64().unwrap();
    tokio::time::sleep(Duration::from_millis(500)).await;
    let after = server.job(&id).await;
    assert_eq!(after["status"], "canceled");
    // With one render thread the dispatcher holds two buckets: the one
    // rendering, and one already rendered whose result it is recording (or
    // one queued, which the cancel skips). At most those two still land.
    let done = after["buckets_done"].as_i64().unwrap();
    assert!(
        done <= at_cancel + 2,
        "{done} buckets done, {at_cancel} at cancel"
    );
    // And nothing lands after that.
    tokio::time::sleep(Duration::from_millis(700)).await;
    let later = server.job(&id).await;
    assert_eq!(later["buckets_done"].as_i64().unwrap(), done);
    assert!(done < total);
    assert_eq!(
        server
            .get_bytes(&format!("/v1/jobs/{id}/image.exr"))
            .await
            .0,
        409
    );
    // The preview still shows what was rendered.
    assert_eq!(
        server
            .get_bytes(&format!("/v1/jobs/{id}/preview.png"))
            .await
            .0,
        200
    );
    // Canceling again is harmless.
    let r = server
        .req(Method::POST, &format!("/v1/jobs/{id}/cancel"))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200);
    // The server renders the next job.
    let next = server.submit_ok(&tiny_scene(), "").await;
    server.wait_status(s(&next["id"]), "completed").await;
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn delete_removes_jobs_and_files_even_while_rendering() {
    let server = TestServer::start_with(|c| c.threads = 1, ApiConfig::default()).await;
    let finished = server.submit_ok(&tiny_scene(), "").await;
    let fid = s(&finished["id"]).to_string();
    server.wait_status(&fid, "completed").await;
    let folder = server.data_dir().join("jobs").join(&fid);
    assert!(folder.join("image.exr").is_file());
    let r = server
        .req(Method::DELETE, &format!("/v1/jobs/{fid}"))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 204);
    assert!(!folder.exists());
    assert_eq!(
        server
            .req(Method::GET, &format!("/v1/jobs/{fid}"))
            .send()
            .await
            .unwrap()
            .status(),
        404
    );
    assert_eq!(
        server
            .req(Method::DELETE, &format!("/v1/jobs/{fid}"))
            .send()
            .await
            .unwrap()
            .status(),
        404
    );

    let rendering = server.submit_ok(&slow_scene(240, 160), "").await;
    let rid = s(&rendering["id"]).to_string();
    server
        .wait_job(&rid, Duration::from_secs(60), |j| {
            j["buckets_done"].as_i64().unwrap() >= 1
        })
        .await;
    let events = server
        .req(Method::GET, &format!("/v1/jobs/{rid}/events"))
        .send()
        .await
        .unwrap();
    let r = server
        .req(Method::DELETE, &format!("/v1/jobs/{rid}"))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 204);
    let events = read_sse(events, Duration::from_secs(20)).await;
    let last = events.last().unwrap();
    assert!(
        last.event == "deleted" || last.data["status"] == "canceled",
        "{last:?}"
    );
    tokio::time::sleep(Duration::from_millis(500)).await;
    assert!(!server.data_dir().join("jobs").join(&rid).exists());
    // Still serving.
    let next = server.submit_ok(&tiny_scene(), "").await;
    server.wait_status(s(&next["id"]), "completed").await;
    assert_eq!(
        std::fs::read_dir(server.data_dir().join("jobs"))
            .unwrap()
            .count(),
        1
    );
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn higher_priority_renders_first_and_preempts_at_bucket_granularity() {
    let server = TestServer::start_with(|c| c.threads = 1, ApiConfig::default()).await;
    let blocker = server
        .submit_ok(&slow_scene(240, 160), "?name=blocker&priority=50")
        .await;
    let bid = s(&blocker["id"]).to_string();
    server
        .wait_job(&bid, Duration::from_secs(60), |j| {
            j["buckets_done"].as_i64().unwrap() >= 1
        })
        .await;
    let low = server
        .submit_ok(&tiny_scene(), "?name=low&priority=10")
        .await;
    let high = server
        .submit_ok(&tiny_scene(), "?name=high&priority=90")
        .await;
    // Raised after submission: must overtake the blocker too.
    let raised = server
        .submit_ok(&tiny_scene(), "?name=raised&priority=5")
        .await;
    let r = server
        .req(Method::PATCH, &format!("/v1/jobs/{}", s(&raised["id"])))
        .json(&serde_json::json!({"priority": 80}))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200);
    assert_eq!(r.json::<Value>().await.unwrap()["priority"], 80);

    let low = server.wait_status(s(&low["id"]), "completed").await;
    let high = server.job(s(&high["id"])).await;
    let raised = server.job(s(&raised["id"])).await;
    // The blocker's last bucket may be done while its image is still being
    // assembled (off the render threads): wait for it.
    let blocker = server.wait_status(&bid, "completed").await;
    for j in [&high, &raised, &blocker] {
        assert_eq!(j["status"], "completed", "{j}");
    }
    let t = |j: &Value, k: &str| j[k].as_str().unwrap().to_string();
    // high (90) before raised (80) before the rest of the blocker (50) before low (10).
    assert!(t(&high, "started_at") <= t(&raised, "started_at"));
    assert!(t(&high, "finished_at") < t(&blocker, "finished_at"));
    assert!(t(&raised, "finished_at") < t(&blocker, "finished_at"));
    assert!(t(&low, "started_at") >= t(&high, "finished_at"));
    assert!(t(&low, "started_at") >= t(&raised, "finished_at"));
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn twenty_concurrent_jobs_all_complete_identically() {
    let server = std::sync::Arc::new(TestServer::start().await);
    let mut tasks = Vec::new();
    for i in 0..20 {
        let server = server.clone();
        tasks.push(tokio::spawn(async move {
            server
                .submit_ok(&tiny_scene(), &format!("?name=c{i}"))
                .await
        }));
    }
    let mut ids = Vec::new();
    for t in tasks {
        ids.push(s(&t.await.unwrap()["id"]).to_string());
    }
    let folder = write_scene_folder(&[("tiny.sc", tiny_scene().as_bytes())]);
    let reference = reference_render(&folder.path().join("tiny.sc"));
    for id in &ids {
        let job = server.wait_status(id, "completed").await;
        assert_each_bucket_rendered_once(&job);
        let (status, exr) = server.get_bytes(&format!("/v1/jobs/{id}/image.exr")).await;
        assert_eq!(status, 200);
        assert_eq!(decode_exr(&exr), reference, "job {id}");
    }
    let list: Value = server.get_json("/v1/jobs?status=completed&limit=100").await;
    assert_eq!(list["jobs"].as_array().unwrap().len(), 20);
    std::sync::Arc::try_unwrap(server)
        .ok()
        .unwrap()
        .stop()
        .await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn failing_buckets_are_retried_then_fail_the_job() {
    let server = TestServer::start_with(
        |c| {
            c.inject_panics = vec![
                PanicInjection {
                    job_name: "flaky".into(),
                    bucket: 1,
                    times: 2,
                },
                PanicInjection {
                    job_name: "doomed".into(),
                    bucket: 0,
                    times: i64::MAX,
                },
            ]
        },
        ApiConfig::default(),
    )
    .await;
    // Two failures, then it renders: the job completes with the right image.
    let flaky = server.submit_ok(&tiny_scene(), "?name=flaky").await;
    let flaky = server.wait_status(s(&flaky["id"]), "completed").await;
    assert_eq!(flaky["stats"]["bucket_failures"], 2);
    assert_each_bucket_rendered_once(&flaky);
    let (_, exr) = server
        .get_bytes(&format!("/v1/jobs/{}/image.exr", s(&flaky["id"])))
        .await;
    let folder = write_scene_folder(&[("tiny.sc", tiny_scene().as_bytes())]);
    assert_eq!(
        decode_exr(&exr),
        reference_render(&folder.path().join("tiny.sc"))
    );

    // Always failing: 1 try + 3 retries, then the job fails with the message.
    let doomed = server.submit_ok(&tiny_scene(), "?name=doomed").await;
    let doomed = server.wait_status(s(&doomed["id"]), "failed").await;
    let error = s(&doomed["error"]);
    assert!(error.contains("bucket 0 failed 4 times"), "{error}");
    assert!(error.contains("injected render failure"), "{error}");
    assert_eq!(
        server
            .get_bytes(&format!("/v1/jobs/{}/image.exr", s(&doomed["id"])))
            .await
            .0,
        409
    );

    // The server keeps serving.
    let fine = server.submit_ok(&tiny_scene(), "?name=fine").await;
    server.wait_status(s(&fine["id"]), "completed").await;
    let metrics = server
        .req(Method::GET, "/metrics")
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    assert!(
        metrics.contains("sunfarm_bucket_failures_total 6"),
        "{metrics}"
    );
    assert!(
        metrics.contains("sunfarm_jobs{status=\"failed\"} 1"),
        "{metrics}"
    );
    server.stop().await;
}
