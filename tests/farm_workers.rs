//! Workers registry, drain, tags, farm-wide events and the farm summary
//! over real HTTP against an in-process `sunfarm serve` on a real SQLite
//! file. The same with real `sunfarm worker` processes on PostgreSQL is in
//! tests/scale_out.rs.
use crate::common;

use common::*;
use serde_json::Value;
use std::time::{Duration, Instant};
use sunfarm::api::ApiConfig;
use sunfarm::farm::tags::Tags;

/// A server whose pool has tag `gpu`, one thread and a 3 s lease (so it
/// heartbeats every second).
async fn tagged_server() -> TestServer {
    TestServer::start_with(
        |f| {
            f.threads = 1;
            f.lease = Duration::from_secs(3);
            f.name = Some("pool".into());
            f.tags = Tags::parse("gpu").unwrap();
        },
        ApiConfig::default(),
    )
    .await
}

async fn workers(server: &TestServer) -> Vec<Value> {
    server.get_json("/v1/workers").await["workers"]
        .as_array()
        .unwrap()
        .clone()
}

async fn post(server: &TestServer, path: &str) -> (u16, Value) {
    let r = server
        .req(reqwest::Method::POST, path)
        .send()
        .await
        .unwrap();
    let status = r.status().as_u16();
    (status, r.json().await.unwrap())
}

/// Polls `GET /v1/workers` until `want(workers)`.
async fn wait_workers(
    server: &TestServer,
    what: &str,
    want: impl Fn(&[Value]) -> bool,
) -> Vec<Value> {
    let deadline = Instant::now() + Duration::from_secs(60);
    loop {
        let list = workers(server).await;
        if want(list.as_slice()) {
            return list;
        }
        assert!(Instant::now() < deadline, "never {what}: {list:?}");
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_pool_registers_renders_drains_and_undrains() {
    let server = tagged_server().await;
    let list = workers(&server).await;
    assert_eq!(list.len(), 1, "{list:?}");
    let me = &list[0];
    assert_eq!(me["id"], "serve:pool");
    assert_eq!(me["name"], "pool");
    assert_eq!(me["kind"], "serve");
    assert_eq!(me["threads"], 1);
    assert_eq!(me["tags"], serde_json::json!(["gpu"]));
    assert_eq!(me["status"], "idle");
    assert_eq!(me["current_buckets"], serde_json::json!([]));
    let id = me["id"].as_str().unwrap().to_string();

    // While a slow job renders, the pool shows the bucket it holds.
    let job = server.submit_ok(&slow_scene(256, 192), "").await;
    let job_id = job["id"].as_str().unwrap().to_string();
    let seen = wait_workers(&server, "rendering", |l| {
        l[0]["status"] == "rendering"
            && l[0]["current_buckets"]
                .as_array()
                .unwrap()
                .iter()
                .any(|b| b["job_id"] == job_id.as_str() && b["frame"].is_null())
    })
    .await;
    assert!(seen[0]["current_buckets"][0]["bucket"].is_i64(), "{seen:?}");
    let done = server.wait_status(&job_id, "completed").await;
    let total = done["buckets_total"].as_i64().unwrap();
    // The counters arrive with the next heartbeat.
    let list = wait_workers(&server, "counted the buckets", |l| {
        l[0]["buckets_rendered"].as_i64() == Some(total)
    })
    .await;
    assert!(
        list[0]["rays_per_second"].as_f64().unwrap() > 0.0,
        "{list:?}"
    );
    assert!(
        list[0]["buckets_per_second"].as_f64().unwrap() > 0.0,
        "{list:?}"
    );
    assert_eq!(list[0]["status"], "idle");

    // Drained: it takes nothing; a new job waits.
    let (status, w) = post(&server, &format!("/v1/workers/{id}/drain")).await;
    assert_eq!(status, 200, "{w}");
    assert_eq!(
        (w["status"].as_str(), w["draining"].as_bool()),
        (Some("draining"), Some(true))
    );
    let waiting = server.submit_ok(&tiny_scene(), "").await;
    let waiting_id = waiting["id"].as_str().unwrap();
    tokio::time::sleep(Duration::from_millis(1500)).await;
    let held = server.job(waiting_id).await;
    assert_eq!(
        (held["status"].as_str(), held["buckets_done"].as_i64()),
        (Some("queued"), Some(0)),
        "{held}"
    );
    // A live worker cannot be forgotten.
    let r = server
        .req(reqwest::Method::DELETE, &format!("/v1/workers/{id}"))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 409);
    // Undrained: it renders again.
    let (status, w) = post(&server, &format!("/v1/workers/{id}/undrain")).await;
    assert_eq!(status, 200, "{w}");
    assert_eq!(w["draining"], false);
    server.wait_status(waiting_id, "completed").await;
    let (status, _) = post(&server, "/v1/workers/worker:nobody/drain").await;
    assert_eq!(status, 404);

    // Worker gauges by status.
    let metrics = server
        .req(reqwest::Method::GET, "/metrics")
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    assert!(
        metrics
            .lines()
            .any(|l| l == "sunfarm_workers{status=\"idle\"} 1"),
        "{metrics}"
    );
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn offline_workers_show_offline_and_can_be_forgotten() {
    let server = tagged_server().await;
    // A worker of an earlier run that stopped heartbeating a minute ago,
    // as its row is left in the database.
    let db = sqlx::SqlitePool::connect(&format!(
        "sqlite://{}",
        server.data_dir().join("sunfarm.db").display()
    ))
    .await
    .unwrap();
    let long_ago = sunfarm::store::now_ms() - 60_000;
    sqlx::query(
        "INSERT INTO workers (id, name, kind, threads, started_at, last_seen, lease_ms)
         VALUES ('worker:gone', 'gone', 'worker', 4, $1, $1, 30000)",
    )
    .bind(long_ago)
    .execute(&db)
    .await
    .unwrap();
    let list = workers(&server).await;
    let gone = list.iter().find(|w| w["id"] == "worker:gone").unwrap();
    assert_eq!(gone["status"], "offline", "{gone}");
    assert_eq!(gone["rays_per_second"], 0.0);
    // Neither drained nor undrained: it is not there to hear it.
    assert_eq!(post(&server, "/v1/workers/worker:gone/drain").await.0, 409);
    let farm = server.get_json("/v1/farm").await;
    assert_eq!(farm["workers"]["offline"], 1, "{farm}");
    assert_eq!(farm["workers"]["idle"], 1, "{farm}");
    let forget = |id: &'static str| {
        server
            .req(reqwest::Method::DELETE, &format!("/v1/workers/{id}"))
            .send()
    };
    assert_eq!(forget("worker:gone").await.unwrap().status(), 204);
    assert_eq!(forget("worker:gone").await.unwrap().status(), 404);
    assert_eq!(workers(&server).await.len(), 1);
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_job_renders_only_on_a_worker_with_its_tags() {
    let server = tagged_server().await;
    // The pool has `gpu`: a job requiring `linux` waits, and says why.
    let waiting = server.submit_ok(&tiny_scene(), "?requires=linux,gpu").await;
    assert_eq!(waiting["requires"], serde_json::json!(["gpu", "linux"]));
    let message = "waiting for a worker with tags gpu, linux";
    let has_warning = |job: &Value| {
        job["warnings"]
            .as_array()
            .unwrap()
            .iter()
            .any(|w| w["message"] == message)
    };
    assert!(has_warning(&waiting), "{waiting}");
    let id = waiting["id"].as_str().unwrap().to_string();
    // Requiring what the pool has (multipart field): it renders.
    let form = reqwest::multipart::Form::new()
        .part(
            "scene",
            reqwest::multipart::Part::text(tiny_scene()).file_name("scene.sc"),
        )
        .text("requires", "gpu");
    let r = server
        .req(reqwest::Method::POST, "/v1/jobs")
        .multipart(form)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 201);
    let ok: Value = r.json().await.unwrap();
    assert_eq!(ok["requires"], serde_json::json!(["gpu"]));
    assert!(
        !has_warning(&ok)
            && ok["warnings"]
                .as_array()
                .unwrap()
                .iter()
                .all(|w| !w["message"].as_str().unwrap().starts_with("waiting for")),
        "{ok}"
    );
    server
        .wait_status(ok["id"].as_str().unwrap(), "completed")
        .await;
    let still = server.job(&id).await;
    assert_eq!(still["status"], "queued", "{still}");
    assert_eq!(still["buckets_done"], 0);
    assert!(has_warning(&still), "{still}");
    let listed = server.get_json("/v1/jobs").await;
    let in_list = listed["jobs"]
        .as_array()
        .unwrap()
        .iter()
        .find(|j| j["id"] == id.as_str())
        .unwrap();
    assert!(has_warning(in_list), "{in_list}");
    // No untagged job waits for tags.
    let plain = server.submit_ok(&tiny_scene(), "").await;
    assert_eq!(plain["requires"], serde_json::json!([]));

    // Malformed and oversized tag lists are refused, and leave no job.
    for (query, status) in [
        ("?requires=a%20b", 400),
        ("?requires=gp%25u", 400),
        ("?requires=a,%2Cb%3Bc", 400),
    ] {
        let r = server.submit_raw(&tiny_scene(), query).await;
        assert_eq!(r.status(), status, "{query}");
    }
    let long = format!("?requires={}", "x".repeat(33));
    assert_eq!(server.submit_raw(&tiny_scene(), &long).await.status(), 422);
    let many: Vec<String> = (0..17).map(|i| format!("t{i}")).collect();
    let r = server
        .submit_raw(&tiny_scene(), &format!("?requires={}", many.join(",")))
        .await;
    assert_eq!(r.status(), 422);
    let huge = format!("?requires={}", ",".repeat(5_000));
    let r = server.submit_raw(&tiny_scene(), &huge).await;
    assert!(r.status().is_client_error(), "{}", r.status());
    let form = reqwest::multipart::Form::new()
        .text("requires", "x".repeat(10_000))
        .part(
            "scene",
            reqwest::multipart::Part::text(tiny_scene()).file_name("scene.sc"),
        );
    let r = server
        .req(reqwest::Method::POST, "/v1/jobs")
        .multipart(form)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 422);
    let all = server.get_json("/v1/jobs").await;
    assert_eq!(all["jobs"].as_array().unwrap().len(), 3, "{all}");
    server.stop().await;
}

fn completed(id: &str) -> impl Fn(&Sse) -> bool + '_ {
    move |(_, event, data): &Sse| {
        event == "job_status" && data["id"] == id && data["status"] == "completed"
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn farm_events_resume_with_last_event_id() {
    let server = tagged_server().await;
    let mut first = SseReader::open(&server, "/v1/events", None).await;
    let (ready_id, event, _) = first.next().await;
    assert_eq!(event, "ready");
    let a = server.submit_ok(&tiny_scene(), "").await;
    let a_id = a["id"].as_str().unwrap().to_string();
    let seen = first.until(completed(&a_id)).await;
    let names: Vec<&str> = seen
        .iter()
        .map(|(_, e, _)| e.as_str())
        .filter(|e| e.starts_with("job_"))
        .collect();
    assert_eq!(names.first(), Some(&"job_created"), "{names:?}");
    assert!(names.contains(&"job_progress"), "{names:?}");
    // Progress carries the job's ETA (null or a number of seconds).
    assert!(seen
        .iter()
        .filter(|(_, e, _)| e == "job_progress")
        .all(|(_, _, d)| d["eta_seconds"].is_null() || d["eta_seconds"].as_f64().unwrap() >= 0.0));
    // The pool went rendering and back to idle, seen by the registry poll.
    let ids: Vec<u64> = seen.iter().map(|(id, _, _)| id.parse().unwrap()).collect();
    assert!(ids.windows(2).all(|w| w[0] < w[1]), "{ids:?}");
    assert!(ids[0] > ready_id.parse::<u64>().unwrap());
    let last_seen = seen.last().unwrap().0.clone();
    drop(first);

    // Disconnected while job b is created, rendered and completed.
    let b = server.submit_ok(&tiny_scene(), "").await;
    let b_id = b["id"].as_str().unwrap().to_string();
    server.wait_status(&b_id, "completed").await;
    // The journal gets the final status shortly after the job row.
    let mut probe = SseReader::open(&server, "/v1/events", Some(&last_seen)).await;
    let missed = probe.until(completed(&b_id)).await;
    let created: Vec<&Sse> = missed
        .iter()
        .filter(|(_, e, d)| e == "job_created" && d["id"] == b_id.as_str())
        .collect();
    assert_eq!(created.len(), 1, "{missed:?}");
    assert!(
        missed.iter().all(|(_, _, d)| d["id"] != a_id.as_str()),
        "replayed events from before Last-Event-ID: {missed:?}"
    );
    let replayed_last = missed.last().unwrap().0.clone();
    drop(probe);

    // Resuming from the latest id replays nothing; the next live event follows.
    let mut again = SseReader::open(&server, "/v1/events", Some(&replayed_last)).await;
    let c = server.submit_ok(&tiny_scene(), "").await;
    let (_, event, data) = again.next().await;
    assert_eq!((event.as_str(), &data["id"]), ("job_created", &c["id"]));
    drop(again);

    // An id this journal cannot resume (another run's, or from the future): resync.
    for bogus in ["1", "99999999999999999", "x"] {
        let mut r = SseReader::open(&server, "/v1/events", Some(bogus)).await;
        let (_, event, _) = r.next().await;
        let want = if bogus == "x" { "ready" } else { "resync" };
        assert_eq!(event, want, "Last-Event-ID {bogus}");
    }
    server.stop().await;
}

/// The ids of a stream's events are numbers, strictly increasing.
fn assert_ids_increase(events: &[Sse]) {
    let ids: Vec<u64> = events
        .iter()
        .map(|(id, e, _)| id.parse().unwrap_or_else(|_| panic!("{e} without an id")))
        .collect();
    assert!(ids.windows(2).all(|w| w[0] < w[1]), "{ids:?}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn job_events_resume_with_last_event_id() {
    let server = TestServer::start_with(|c| c.threads = 1, ApiConfig::default()).await;
    let job = server.submit_ok(&slow_scene(160, 128), "").await;
    let id = job["id"].as_str().unwrap().to_string();
    let total = job["buckets_total"].as_i64().unwrap();
    let path = format!("/v1/jobs/{id}/events");

    // Connect and read a few buckets.
    let mut first = SseReader::open(&server, &path, None).await;
    let opening = first.next().await;
    assert_eq!(opening.1, "status", "{opening:?}");
    let done_at_open = opening.2["buckets_done"].as_i64().unwrap();
    let bucket = |(_, e, _): &Sse| e == "bucket";
    let mut before = vec![opening];
    for _ in 0..3 {
        before.extend(first.until(bucket).await);
    }
    drop(first);
    let last_seen = before.last().unwrap().clone();
    let seen_done = last_seen.2["buckets_done"].as_i64().unwrap();
    assert!(
        seen_done < total,
        "the job ended before the test could disconnect"
    );

    // Disconnected while more buckets are done.
    server
        .wait_job(&id, Duration::from_secs(120), |j| {
            j["buckets_done"].as_i64().unwrap() >= (seen_done + 3).min(total)
        })
        .await;
    let mut resumed = SseReader::open(&server, &path, Some(&last_seen.0)).await;
    let after = resumed.rest().await;
    let (_, event, data) = after.last().expect("no event after resuming");
    assert_eq!(
        (event.as_str(), data["status"].as_str()),
        ("status", Some("completed")),
        "{after:?}"
    );
    assert!(
        after.iter().all(|(_, e, _)| e != "resync"),
        "the journal should still hold what was missed: {after:?}"
    );

    // Nothing missed, nothing repeated: strictly growing ids across both
    // connections, each bucket once, every bucket not done at the opening.
    let all: Vec<Sse> = before.iter().chain(after.iter()).cloned().collect();
    assert_ids_increase(&all);
    let buckets: Vec<i64> = all
        .iter()
        .filter(|(_, e, _)| e == "bucket")
        .map(|(_, _, d)| d["index"].as_i64().unwrap())
        .collect();
    let unique: std::collections::BTreeSet<i64> = buckets.iter().copied().collect();
    assert_eq!(
        unique.len(),
        buckets.len(),
        "a bucket event repeated: {buckets:?}"
    );
    let n = buckets.len() as i64;
    // A bucket finishing while the stream opens may be in both the first
    // status and an event.
    assert!(
        n >= total - done_at_open && n <= total,
        "{n} bucket events, {done_at_open} done at the opening, {total} in all"
    );
    let done: Vec<i64> = all
        .iter()
        .filter(|(_, e, _)| e == "bucket")
        .map(|(_, _, d)| d["buckets_done"].as_i64().unwrap())
        .collect();
    assert!(done.windows(2).all(|w| w[0] < w[1]), "{done:?}");
    // Bucket events carry the job's latest ETA (a number once one is known).
    assert!(
        all.iter()
            .filter(|(_, e, _)| e == "bucket")
            .any(|(_, _, d)| d["eta_seconds"].as_f64().is_some_and(|s| s >= 0.0)),
        "{all:?}"
    );
    assert_eq!(data["eta_seconds"], Value::Null);

    // Resuming after the final status: the stream ends; an id this journal
    // cannot resume from gets a `resync` with the job as it is now.
    let final_id = after.last().unwrap().0.clone();
    let mut ended = SseReader::open(&server, &path, Some(&final_id)).await;
    let rest = ended.rest().await;
    assert!(
        rest.iter()
            .all(|(_, e, d)| e == "status" && d["status"] == "completed"),
        "{rest:?}"
    );
    for bogus in ["1", "99999999999999999"] {
        let mut r = SseReader::open(&server, &path, Some(bogus)).await;
        let events = r.rest().await;
        assert_eq!(events.len(), 1, "Last-Event-ID {bogus}: {events:?}");
        let (resync_id, event, data) = &events[0];
        assert_eq!(event, "resync", "Last-Event-ID {bogus}");
        assert_eq!(data["status"], "completed");
        assert!(resync_id.parse::<u64>().unwrap() >= final_id.parse::<u64>().unwrap());
    }
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_farm_summary_counts_jobs_workers_and_disk() {
    let server = tagged_server().await;
    let empty = server.get_json("/v1/farm").await;
    assert_eq!(empty["queue_depth"], 0);
    assert_eq!(empty["jobs"]["queued"], 0);
    assert_eq!(empty["workers"]["idle"], 1, "{empty}");
    let job = server.submit_ok(&tiny_scene(), "").await;
    let waiting = server.submit_ok(&tiny_scene(), "?requires=mac").await;
    server
        .wait_status(job["id"].as_str().unwrap(), "completed")
        .await;
    // The disk figure is kept for 10 s: this is the first look at it since.
    tokio::time::sleep(Duration::from_secs(10)).await;
    let farm = server.get_json("/v1/farm").await;
    assert_eq!(farm["jobs"]["completed"], 1, "{farm}");
    assert_eq!(farm["jobs"]["queued"], 1, "{farm}");
    assert_eq!(farm["queue_depth"], waiting["buckets_total"], "{farm}");
    let on_disk = dir_bytes(&server.data_dir().join("jobs"));
    assert_eq!(farm["disk"]["jobs_bytes"].as_u64(), Some(on_disk), "{farm}");
    assert_eq!(farm["disk"]["complete"], true);
    assert!(farm["buckets_per_second"].as_f64().unwrap() >= 0.0);
    server.stop().await;
}

fn dir_bytes(dir: &std::path::Path) -> u64 {
    std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .map(|e| {
            let t = e.file_type().unwrap();
            if t.is_dir() {
                dir_bytes(&e.path())
            } else {
                e.metadata().unwrap().len()
            }
        })
        .sum()
}
