//! Quotas at submit (the concurrent-submit race on SQLite and PostgreSQL,
//! size quotas), rate limits, and fair share between users, over real HTTP.
use crate::common;

use common::users::{api_with_users, entry, token_of, write_users};
use common::{scene_with_floor, tiny_scene, TestServer};
use serde_json::Value;
use std::time::Duration;
use sunfarm::api::ApiConfig;

async fn submit(server: &TestServer, token: &str, scene: &str, query: &str) -> reqwest::Response {
    server
        .client
        .post(server.url(&format!("/v1/jobs{query}")))
        .bearer_auth(token)
        .header("content-type", "text/plain")
        .body(scene.to_string())
        .send()
        .await
        .unwrap()
}

/// 20 submits of carol at once against `max_active_jobs = 3`: exactly 3 get
/// in, the rest get 429 naming the quota, with Retry-After.
async fn race(database_url: Option<String>) {
    let users = tempfile::tempdir().unwrap();
    let path = write_users(
        users.path(),
        &entry("carol", "submitter", "tok-carol", "max_active_jobs = 3"),
    );
    let server = TestServer::start_with(
        move |f| {
            f.threads = 0;
            f.database_url = database_url;
        },
        api_with_users(&path),
    )
    .await;
    let scene = tiny_scene();
    let answers =
        futures_util::future::join_all((0..20).map(|_| submit(&server, "tok-carol", &scene, "")))
            .await;
    let mut created = 0;
    for r in answers {
        match r.status().as_u16() {
            201 => created += 1,
            429 => {
                assert!(r.headers().contains_key("retry-after"));
                let body: Value = r.json().await.unwrap();
                let message = body["error"]["message"].as_str().unwrap();
                assert!(message.contains("max_active_jobs"), "{message}");
            }
            other => panic!("unexpected {other}: {}", r.text().await.unwrap()),
        }
    }
    assert_eq!(created, 3);
    let me: Value = server
        .client
        .get(server.url("/v1/me"))
        .bearer_auth("tok-carol")
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert_eq!(me["usage"]["active_jobs"], 3, "{me}");
    assert_eq!(me["quotas"]["max_active_jobs"], 3, "{me}");
    // A canceled job frees its slot.
    let list: Value = server
        .client
        .get(server.url("/v1/jobs"))
        .bearer_auth("tok-carol")
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    let id = list["jobs"][0]["id"].as_str().unwrap().to_string();
    let r = server
        .client
        .post(server.url(&format!("/v1/jobs/{id}/cancel")))
        .bearer_auth("tok-carol")
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200);
    assert_eq!(submit(&server, "tok-carol", &scene, "").await.status(), 201);
    assert_eq!(submit(&server, "tok-carol", &scene, "").await.status(), 429);
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn concurrent_submits_fill_exactly_the_active_quota_sqlite() {
    race(None).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn concurrent_submits_fill_exactly_the_active_quota_postgres() {
    let db = sunfarm::store::temp_db::TempDatabase::create()
        .await
        .expect("PostgreSQL at SUNFARM_TEST_POSTGRES_URL (.ci/run starts it)");
    race(Some(db.url().to_string())).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn size_quotas_name_themselves() {
    let users = tempfile::tempdir().unwrap();
    let path = write_users(
        users.path(),
        &entry(
            "dora",
            "submitter",
            "tok-dora",
            "max_pixels_per_job = 1000\nmax_upload_mb = 1\nmax_priority = 40\nmax_disk_mb = 1",
        ),
    );
    let server = TestServer::start_with(|f| f.threads = 0, api_with_users(&path)).await;
    let message = |v: &Value| v["error"]["message"].as_str().unwrap_or("").to_string();

    // 64x48 = 3072 pixels > 1000.
    let r = submit(&server, "tok-dora", &tiny_scene(), "").await;
    assert_eq!(r.status(), 422);
    assert!(message(&r.json().await.unwrap()).contains("max_pixels_per_job"));

    let small = scene_with_floor(16, 16, (0, 0), "diff 0.5 0.5 0.5");
    let r = submit(&server, "tok-dora", &small, "?priority=90").await;
    assert_eq!(r.status(), 422);
    assert!(message(&r.json().await.unwrap()).contains("max_priority"));

    // 2 MiB declared > max_upload_mb = 1.
    let big = format!("{small}\n/*{}*/\n", "x".repeat(2 << 20));
    let r = submit(&server, "tok-dora", &big, "").await;
    assert_eq!(r.status(), 413);
    assert!(message(&r.json().await.unwrap()).contains("max_upload_mb"));

    // Within every quota: the default priority is lowered to max_priority.
    let r = submit(&server, "tok-dora", &small, "").await;
    assert_eq!(r.status(), 201);
    let job: Value = r.json().await.unwrap();
    assert_eq!(job["priority"], 40);
    assert_eq!(job["owner"], "dora");
    // Raising it past the quota later is refused too.
    let r = server
        .client
        .patch(server.url(&format!("/v1/jobs/{}", job["id"].as_str().unwrap())))
        .bearer_auth("tok-dora")
        .header("content-type", "application/json")
        .body(r#"{"priority": 41}"#)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 422);

    // Her job folder now takes disk: grow it past max_disk_mb = 1.
    let folder = server
        .data_dir()
        .join("jobs")
        .join(job["id"].as_str().unwrap());
    std::fs::write(folder.join("padding.bin"), vec![0u8; 1 << 20]).unwrap();
    let r = submit(&server, "tok-dora", &small, "").await;
    assert_eq!(r.status(), 413);
    assert!(message(&r.json().await.unwrap()).contains("max_disk_mb"));
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn submits_and_failed_logins_are_rate_limited() {
    let users = tempfile::tempdir().unwrap();
    let path = write_users(users.path(), "");
    let api = ApiConfig {
        submits_per_minute: 2,
        auth_failures_per_minute: 3,
        ..api_with_users(&path)
    };
    let server = TestServer::start_with(|f| f.threads = 0, api).await;
    let scene = tiny_scene();
    let alice = token_of("alice");
    assert_eq!(submit(&server, alice, &scene, "").await.status(), 201);
    assert_eq!(submit(&server, alice, &scene, "").await.status(), 201);
    let r = submit(&server, alice, &scene, "").await;
    assert_eq!(r.status(), 429);
    let wait: u64 = r.headers()["retry-after"]
        .to_str()
        .unwrap()
        .parse()
        .unwrap();
    assert!((1..=60).contains(&wait), "{wait}");
    // Per user: bob still may.
    assert_eq!(
        submit(&server, token_of("bob"), &scene, "").await.status(),
        201
    );

    let me = |token: &'static str| {
        server
            .client
            .get(server.url("/v1/me"))
            .bearer_auth(token)
            .send()
    };
    for _ in 0..3 {
        assert_eq!(me("guess").await.unwrap().status(), 401);
    }
    let r = me("guess").await.unwrap();
    assert_eq!(r.status(), 429);
    assert!(r.headers().contains_key("retry-after"));
    // The address is blocked for a while, whatever token it sends: guessing
    // cannot go on, not even by trying a right token now and then.
    assert_eq!(me(token_of("vic")).await.unwrap().status(), 429);
    // Without a token nothing is tried: 401 as always.
    let r = server
        .client
        .get(server.url("/v1/me"))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 401);
    server.stop().await;
}

/// Fair share: alice queues 10 jobs, then bob one, all of equal priority and
/// size; buckets go round-robin between the users, so bob's job is done
/// with about as many of alice's buckets done as it has (first come, first
/// served would finish it last, after all 120 of hers).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn one_users_single_job_is_not_starved_by_anothers_batch() {
    let users = tempfile::tempdir().unwrap();
    let path = write_users(users.path(), "");
    let server = TestServer::start_with(|f| f.threads = 1, api_with_users(&path)).await;
    // A slower job of root's holds the only render thread while the queue
    // is built, so no job of alice's starts before bob's is queued.
    let blocker: Value = submit(
        &server,
        token_of("root"),
        &common::slow_scene(512, 384),
        "?priority=90",
    )
    .await
    .json()
    .await
    .unwrap();
    let blocker = blocker["id"].as_str().unwrap().to_string();
    let scene = tiny_scene();
    let mut alice = Vec::new();
    for _ in 0..10 {
        let job: Value = submit(&server, token_of("alice"), &scene, "")
            .await
            .json()
            .await
            .unwrap();
        alice.push(job["id"].as_str().unwrap().to_string());
    }
    let bob: Value = submit(&server, token_of("bob"), &scene, "")
        .await
        .json()
        .await
        .unwrap();
    let bob = bob["id"].as_str().unwrap().to_string();
    let r = server
        .client
        .post(server.url(&format!("/v1/jobs/{blocker}/cancel")))
        .bearer_auth(token_of("root"))
        .send()
        .await
        .unwrap();
    assert_eq!(
        r.status(),
        200,
        "the blocker must still be running when the queue is built"
    );
    // GET `path` as root.
    let get = |path: String| {
        let server = &server;
        async move {
            server
                .client
                .get(server.url(&path))
                .bearer_auth(token_of("root"))
                .send()
                .await
                .unwrap()
                .json::<Value>()
                .await
                .unwrap()
        }
    };
    let deadline = std::time::Instant::now() + Duration::from_secs(300);
    while get(format!("/v1/jobs/{bob}")).await["status"] != "completed" {
        assert!(
            std::time::Instant::now() < deadline,
            "bob's job never finished"
        );
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    // Round robin gives bob every other bucket: by the time his last
    // bucket was done, alice had about as many done as he has (first come,
    // first served would have done all 10 of her jobs first). Counted from
    // the buckets' own finish times, not the jobs': the final image of a
    // job is written after its last bucket, and which of two jobs ending
    // one bucket apart writes it first is a matter of milliseconds.
    let finished = |id: String| {
        let get = &get;
        async move {
            let t = get(format!("/v1/jobs/{id}/buckets")).await;
            t["buckets"]
                .as_array()
                .unwrap()
                .iter()
                .filter_map(|b| b["finished_at"].as_str())
                .map(|at| humantime::parse_rfc3339(at).unwrap())
                .collect::<Vec<_>>()
        }
    };
    let bobs = finished(bob.clone()).await;
    let bob_last = *bobs.iter().max().unwrap();
    let mut alice_before = 0;
    for id in &alice {
        alice_before += finished(id.clone())
            .await
            .iter()
            .filter(|&&at| at < bob_last)
            .count();
    }
    assert!(
        alice_before <= bobs.len() + 2,
        "bob was starved: {alice_before} of alice's buckets were done before his last of {}",
        bobs.len()
    );
    server.stop().await;
}
