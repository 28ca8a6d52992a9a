//! Scale-out with real processes on a fresh PostgreSQL database each: API
//! servers (`serve --threads 0`) and `sunfarm worker`s share the database;
//! workers SIGKILLed mid-render, a SIGKILLed server, two API replicas.
//!
//! Needs PostgreSQL (`.ci/run` starts it; `SUNFARM_TEST_POSTGRES_URL` names
//! another server than the local default).
use crate::common;

use common::*;
use serde_json::Value;
use sqlx::Row;
use std::collections::BTreeSet;
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::{mpsc, Arc, Mutex};
use std::time::{Duration, Instant};
use sunfarm::store::temp_db::TempDatabase;

/// Short leases, so a killed worker's buckets come back quickly.
const LEASE_SECONDS: &str = "2";

/// A running `sunfarm` process; killed when dropped.
struct Proc {
    child: Child,
    /// `http://addr` for servers.
    base: String,
    log: Arc<Mutex<Vec<String>>>,
}

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Proc {
    fn sigkill(&mut self) {
        self.child.kill().unwrap();
        self.child.wait().unwrap();
    }

    fn log(&self) -> String {
        self.log.lock().unwrap().join("\n")
    }
}

/// Starts `sunfarm ARGS` and waits for the log line containing `ready`.
fn spawn(args: &[&str], ready: &str) -> Proc {
    let mut cmd = Command::new(sunfarm_bin());
    cmd.args(args)
        .env("RUST_LOG", "info")
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    for var in [
        "SUNFARM_TOKEN",
        "SUNFARM_DATABASE_URL",
        "SUNFARM_THREADS",
        "SUNFARM_DATA",
        "SUNFARM_WORKER_NAME",
        "SUNFARM_LEASE_SECONDS",
    ] {
        cmd.env_remove(var);
    }
    let mut child = cmd.spawn().unwrap();
    let stderr = child.stderr.take().unwrap();
    let (tx, rx) = mpsc::channel::<String>();
    let log = Arc::new(Mutex::new(Vec::new()));
    // Owned at once, so a process that never gets ready is killed too.
    let mut proc = Proc {
        child,
        base: String::new(),
        log: log.clone(),
    };
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            log.lock().unwrap().push(line.clone());
            let _ = tx.send(line);
        }
    });
    let deadline = Instant::now() + Duration::from_secs(30);
    loop {
        let line = rx
            .recv_timeout(deadline.saturating_duration_since(Instant::now()))
            .unwrap_or_else(|_| {
                panic!(
                    "`sunfarm {}` never got ready:\n{}",
                    args.join(" "),
                    proc.log()
                )
            });
        if line.contains(ready) {
            if let Some(addr) = line
                .split("listen=")
                .nth(1)
                .and_then(|rest| rest.split_whitespace().next())
            {
                proc.base = format!("http://{addr}");
            }
            return proc;
        }
    }
}

fn spawn_server(db: &str, data: &Path) -> Proc {
    let data = data.to_str().unwrap();
    spawn(
        &[
            "serve",
            "--listen",
            "127.0.0.1:0",
            "--threads",
            "0",
            "--database-url",
            db,
            "--data",
            data,
            "--lease-seconds",
            LEASE_SECONDS,
        ],
        "sunfarm serve ready",
    )
}

fn spawn_worker(db: &str, name: &str) -> Proc {
    spawn(
        &[
            "worker",
            "--database-url",
            db,
            "--threads",
            "1",
            "--name",
            name,
            "--lease-seconds",
            LEASE_SECONDS,
        ],
        "sunfarm worker ready",
    )
}

/// A scene of `bucket`-pixel buckets, slower with `aa` supersampling.
fn scene(width: u32, height: u32, aa: (i32, i32), bucket: u32) -> String {
    tiny_scene_with(width, height, aa).replace("bucket 16 row", &format!("bucket {bucket} row"))
}

fn tiny_scene_with(width: u32, height: u32, aa: (i32, i32)) -> String {
    scene_with_floor(width, height, aa, "texture tex/checker.png")
}

fn upload(scene: &str) -> reqwest::multipart::Form {
    reqwest::multipart::Form::new()
        .part(
            "scene",
            reqwest::multipart::Part::text(scene.to_string()).file_name("floor.sc"),
        )
        .part(
            "asset",
            reqwest::multipart::Part::bytes(checker_png()).file_name("tex/checker.png"),
        )
}

/// The scene and its texture in a folder, as uploaded.
fn scene_folder(scene: &str) -> tempfile::TempDir {
    let png = checker_png();
    write_scene_folder(&[("floor.sc", scene.as_bytes()), ("tex/checker.png", &png)])
}

async fn submit(client: &reqwest::Client, base: &str, scene: &str) -> Value {
    let r = client
        .post(format!("{base}/v1/jobs"))
        .multipart(upload(scene))
        .send()
        .await
        .unwrap();
    let status = r.status();
    let body: Value = r.json().await.unwrap();
    assert_eq!(status, 201, "{body}");
    body
}

async fn get_job(client: &reqwest::Client, base: &str, id: &str) -> Value {
    let r = client
        .get(format!("{base}/v1/jobs/{id}"))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200);
    r.json().await.unwrap()
}

async fn wait_completed(client: &reqwest::Client, base: &str, id: &str) -> Value {
    let deadline = Instant::now() + Duration::from_secs(180);
    loop {
        let job = get_job(client, base, id).await;
        match job["status"].as_str().unwrap() {
            "completed" => return job,
            "failed" | "canceled" => panic!("job ended: {job}"),
            _ => {}
        }
        assert!(Instant::now() < deadline, "timed out: {job}");
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

async fn exr_of(client: &reqwest::Client, base: &str, id: &str) -> (u32, u32, Vec<[f32; 4]>) {
    let r = client
        .get(format!("{base}/v1/jobs/{id}/image.exr"))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200);
    let whole = r.bytes().await.unwrap();
    // Ranges of an image kept in the database: slices of the whole.
    let n = whole.len() as u64;
    for (range, start, end) in [
        ("bytes=10-99".to_string(), 10, 99),
        ("bytes=-16".to_string(), n - 16, n - 1),
        (format!("bytes={}-", n - 5), n - 5, n - 1),
    ] {
        let part = client
            .get(format!("{base}/v1/jobs/{id}/image.exr"))
            .header("Range", &range)
            .send()
            .await
            .unwrap();
        assert_eq!(part.status(), 206, "{range}");
        let want = format!("bytes {start}-{end}/{n}");
        assert_eq!(part.headers()["content-range"], want.as_str());
        let bytes = part.bytes().await.unwrap();
        assert_eq!(&bytes[..], &whole[start as usize..=end as usize], "{range}");
    }
    let outside = client
        .get(format!("{base}/v1/jobs/{id}/image.exr"))
        .header("Range", format!("bytes={n}-"))
        .send()
        .await
        .unwrap();
    assert_eq!(outside.status(), 416);
    decode_exr(&whole)
}

/// Per bucket: (index, attempts, renders).
async fn bucket_rows(db: &sqlx::PgPool, id: &str) -> Vec<(i64, i64, i64)> {
    sqlx::query("SELECT idx, attempts, renders FROM buckets WHERE job_id = $1 ORDER BY idx")
        .bind(id)
        .fetch_all(db)
        .await
        .unwrap()
        .iter()
        .map(|r| (r.get("idx"), r.get("attempts"), r.get("renders")))
        .collect()
}

async fn leased_by(db: &sqlx::PgPool, id: &str, owner: &str) -> Vec<i64> {
    sqlx::query("SELECT idx FROM buckets WHERE job_id = $1 AND owner = $2 AND state = 'leased'")
        .bind(id)
        .bind(owner)
        .fetch_all(db)
        .await
        .unwrap()
        .iter()
        .map(|r| r.get("idx"))
        .collect()
}

/// Lease owners that stored at least one bucket of the job.
async fn owners_with_progress(db: &sqlx::PgPool, id: &str) -> BTreeSet<String> {
    sqlx::query("SELECT owner FROM job_progress WHERE job_id = $1 AND buckets_done > 0")
        .bind(id)
        .fetch_all(db)
        .await
        .unwrap()
        .iter()
        .map(|r| r.get("owner"))
        .collect()
}

async fn database() -> (TempDatabase, sqlx::PgPool) {
    let db = TempDatabase::create()
        .await
        .expect("PostgreSQL for the scale-out tests (.ci/run starts it)");
    let pool = sqlx::PgPool::connect(db.url()).await.unwrap();
    (db, pool)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn three_workers_render_a_job_like_sunfarm_render() {
    let (db, pool) = database().await;
    let dir = tempfile::tempdir().unwrap();
    let server = spawn_server(db.url(), &dir.path().join("server"));
    let _workers: Vec<Proc> = ["w1", "w2", "w3"]
        .iter()
        .map(|n| spawn_worker(db.url(), n))
        .collect();
    let client = reqwest::Client::new();
    let text = scene(96, 64, (0, 1), 16);
    let job = submit(&client, &server.base, &text).await;
    let id = job["id"].as_str().unwrap().to_string();
    let done = wait_completed(&client, &server.base, &id).await;
    assert_each_bucket_rendered_once(&done);

    // Identical to `sunfarm render` of the same upload.
    let folder = scene_folder(&text);
    let out = folder.path().join("out.exr");
    let status = Command::new(sunfarm_bin())
        .args(["render", "--quiet", "-o"])
        .arg(&out)
        .arg(folder.path().join("floor.sc"))
        .status()
        .unwrap();
    assert!(status.success());
    let farm = exr_of(&client, &server.base, &id).await;
    assert_eq!(farm, decode_exr(&std::fs::read(&out).unwrap()));

    // The frame was split across processes; the API server rendered nothing.
    let owners = owners_with_progress(&pool, &id).await;
    assert!(owners.len() >= 2, "only {owners:?} rendered");
    assert!(
        owners.iter().all(|o| o.starts_with("worker:w")),
        "{owners:?}"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_killed_workers_buckets_are_rendered_again_after_its_lease_expires() {
    let (db, pool) = database().await;
    let dir = tempfile::tempdir().unwrap();
    let server = spawn_server(db.url(), &dir.path().join("server"));
    let mut victim = spawn_worker(db.url(), "victim");
    let client = reqwest::Client::new();
    // Few, slow buckets: the victim is mid-bucket when it dies.
    let text = scene(128, 96, (1, 2), 32);
    let job = submit(&client, &server.base, &text).await;
    let id = job["id"].as_str().unwrap().to_string();
    let deadline = Instant::now() + Duration::from_secs(60);
    while leased_by(&pool, &id, "worker:victim").await.is_empty() {
        assert!(
            Instant::now() < deadline,
            "the victim never claimed a bucket"
        );
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
    victim.sigkill();
    // Its leases outlive it until they expire.
    let stranded = leased_by(&pool, &id, "worker:victim").await;
    assert!(!stranded.is_empty(), "the victim finished its bucket first");
    let _others: Vec<Proc> = ["w1", "w2"]
        .iter()
        .map(|n| spawn_worker(db.url(), n))
        .collect();

    let done = wait_completed(&client, &server.base, &id).await;
    assert_each_bucket_rendered_once(&done);
    let rows = bucket_rows(&pool, &id).await;
    for idx in &stranded {
        let (_, attempts, renders) = rows[*idx as usize];
        assert!(
            attempts >= 2,
            "bucket {idx} was not claimed again: {rows:?}"
        );
        assert_eq!(renders, 1, "bucket {idx}");
    }
    assert!(rows.iter().all(|&(_, _, renders)| renders == 1), "{rows:?}");
    let folder = scene_folder(&text);
    assert_eq!(
        exr_of(&client, &server.base, &id).await,
        reference_render(&folder.path().join("floor.sc")),
        "the final image differs from an uninterrupted render"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn workers_finish_while_the_server_is_dead_and_a_new_server_reports_it() {
    let (db, pool) = database().await;
    let dir = tempfile::tempdir().unwrap();
    let mut server = spawn_server(db.url(), &dir.path().join("first"));
    let client = reqwest::Client::new();
    let text = scene(128, 96, (0, 1), 16);
    let job = submit(&client, &server.base, &text).await;
    let id = job["id"].as_str().unwrap().to_string();
    server.sigkill();
    // Workers started after the server died find the job in the database.
    let _workers: Vec<Proc> = ["w1", "w2"]
        .iter()
        .map(|n| spawn_worker(db.url(), n))
        .collect();
    let deadline = Instant::now() + Duration::from_secs(180);
    loop {
        let row = sqlx::query("SELECT status FROM jobs WHERE id = $1")
            .bind(&id)
            .fetch_one(&pool)
            .await
            .unwrap();
        let status: String = row.get("status");
        if status == "completed" {
            break;
        }
        assert!(Instant::now() < deadline, "job is still {status}");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    let restarted = spawn_server(db.url(), &dir.path().join("second"));
    let done = get_job(&client, &restarted.base, &id).await;
    assert_eq!(done["status"], "completed", "{done}");
    assert_each_bucket_rendered_once(&done);
    let folder = scene_folder(&text);
    assert_eq!(
        exr_of(&client, &restarted.base, &id).await,
        reference_render(&folder.path().join("floor.sc"))
    );
    let r = client
        .get(format!("{}/v1/jobs/{id}/preview.png", restarted.base))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn two_api_replicas_serve_the_job_and_its_events() {
    let (db, _pool) = database().await;
    let dir = tempfile::tempdir().unwrap();
    let a = spawn_server(db.url(), &dir.path().join("a"));
    let b = spawn_server(db.url(), &dir.path().join("b"));
    let client = reqwest::Client::new();
    let text = scene(96, 64, (0, 0), 16);
    let job = submit(&client, &a.base, &text).await;
    let id = job["id"].as_str().unwrap().to_string();
    let total = job["buckets_total"].as_i64().unwrap();
    // No worker yet: the job waits, and both replicas know it.
    let seen_by_b = get_job(&client, &b.base, &id).await;
    assert_eq!(seen_by_b["status"], "queued");
    // The farm-wide queue depth the worker autoscaler scales on, from either replica.
    let metrics = client
        .get(format!("{}/metrics", b.base))
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    assert!(
        metrics
            .lines()
            .any(|l| l == format!("sunfarm_queue_depth {total}")),
        "{metrics}"
    );
    let mut streams = Vec::new();
    for base in [&a.base, &b.base] {
        let r = client
            .get(format!("{base}/v1/jobs/{id}/events"))
            .send()
            .await
            .unwrap();
        assert_eq!(r.status(), 200);
        streams.push(tokio::spawn(read_sse(r, Duration::from_secs(120))));
    }
    // Let both streams subscribe before anything renders.
    tokio::time::sleep(Duration::from_millis(300)).await;
    let _worker = spawn_worker(db.url(), "w1");
    for (stream, name) in streams.into_iter().zip(["a", "b"]) {
        let events = stream.await.unwrap();
        let buckets: BTreeSet<i64> = events
            .iter()
            .filter(|e| e.event == "bucket")
            .map(|e| e.data["index"].as_i64().unwrap())
            .collect();
        assert_eq!(
            buckets,
            (0..total).collect::<BTreeSet<i64>>(),
            "replica {name}: {events:?}"
        );
        let last = events.last().unwrap();
        assert_eq!(
            (last.event.as_str(), last.data["status"].as_str()),
            ("status", Some("completed")),
            "replica {name}"
        );
        let statuses: Vec<&str> = events
            .iter()
            .filter(|e| e.event == "status")
            .filter_map(|e| e.data["status"].as_str())
            .collect();
        assert!(
            statuses.contains(&"rendering"),
            "replica {name}: {statuses:?}"
        );
    }
    assert_eq!(
        exr_of(&client, &a.base, &id).await,
        exr_of(&client, &b.base, &id).await
    );
    let listed: Value = client
        .get(format!("{}/v1/jobs", b.base))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert_eq!(listed["jobs"][0]["id"], id.as_str());
    let (a_log, b_log) = (a.log(), b.log());
    assert!(
        !a_log.contains("ERROR") && !b_log.contains("ERROR"),
        "{a_log}\n{b_log}"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn cancel_on_one_replica_stops_the_workers() {
    let (db, pool) = database().await;
    let dir = tempfile::tempdir().unwrap();
    let a = spawn_server(db.url(), &dir.path().join("a"));
    let b = spawn_server(db.url(), &dir.path().join("b"));
    let _worker = spawn_worker(db.url(), "w1");
    let client = reqwest::Client::new();
    let text = scene(128, 96, (1, 2), 16);
    let job = submit(&client, &a.base, &text).await;
    let id = job["id"].as_str().unwrap().to_string();
    let deadline = Instant::now() + Duration::from_secs(60);
    while get_job(&client, &a.base, &id).await["buckets_done"]
        .as_i64()
        .unwrap()
        < 1
    {
        assert!(Instant::now() < deadline);
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    let r = client
        .post(format!("{}/v1/jobs/{id}/cancel", b.base))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200);
    let at_cancel = get_job(&client, &a.base, &id).await["buckets_done"]
        .as_i64()
        .unwrap();
    // Within about one bucket the worker holds no lease of the job and
    // renders no more of it (the one in flight, and one claimed while the
    // cancel committed, may still finish).
    let deadline = Instant::now() + Duration::from_secs(10);
    let mut quiet_since: Option<Instant> = None;
    let mut last = at_cancel;
    loop {
        let done = get_job(&client, &a.base, &id).await["buckets_done"]
            .as_i64()
            .unwrap();
        let idle = leased_by(&pool, &id, "worker:w1").await.is_empty() && done == last;
        last = done;
        match (idle, quiet_since) {
            (true, Some(t)) if t.elapsed() > Duration::from_millis(700) => break,
            (true, None) => quiet_since = Some(Instant::now()),
            (false, _) => quiet_since = None,
            _ => {}
        }
        assert!(Instant::now() < deadline, "the worker kept rendering");
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    let job = get_job(&client, &a.base, &id).await;
    assert_eq!(job["status"], "canceled");
    let done = job["buckets_done"].as_i64().unwrap();
    assert!(
        done <= at_cancel + 2,
        "{done} buckets done, {at_cancel} at cancel"
    );
    assert!(done < job["buckets_total"].as_i64().unwrap());
}
/// Per frame of a sequence: the multipart form of `files` (no `scene` part).
fn sequence_upload(files: &[(String, Vec<u8>)], frames: &str) -> reqwest::multipart::Form {
    let mut form = reqwest::multipart::Form::new()
        .text("scene_pattern", "f_%03d.sc")
        .text("frames", frames.to_string());
    for (rel, bytes) in files {
        form = form.part(
            "asset",
            reqwest::multipart::Part::bytes(bytes.clone()).file_name(rel.clone()),
        );
    }
    form
}

async fn count(db: &sqlx::PgPool, sql: &str) -> i64 {
    sqlx::query(sql).fetch_one(db).await.unwrap().get(0)
}

/// A remote worker SIGKILLed in the middle of a sequence's frame: its
/// buckets come back when its leases expire, other workers finish, every
/// bucket is rendered once and every frame equals the library's render.
/// Then the same files as a second job share the stored blobs, and deleting
/// both jobs removes them from the database.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_worker_killed_mid_frame_of_a_sequence_resumes_and_blobs_go_with_both_jobs() {
    let (db, pool) = database().await;
    let dir = tempfile::tempdir().unwrap();
    let server = spawn_server(db.url(), &dir.path().join("server"));
    let mut victim = spawn_worker(db.url(), "victim");
    let client = reqwest::Client::new();
    let mut files: Vec<(String, Vec<u8>)> = (1..=3)
        .map(|n| {
            let scene = format!("% frame {n}\n{}", tiny_scene_with(128, 96, (1, 2)));
            let scene = scene.replace("bucket 16 row", "bucket 32 row");
            (format!("f_{n:03}.sc"), scene.into_bytes())
        })
        .collect();
    files.push(("tex/checker.png".into(), checker_png()));
    let r = client
        .post(format!("{}/v1/jobs", server.base))
        .multipart(sequence_upload(&files, "1-3"))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 201);
    let id = r.json::<Value>().await.unwrap()["id"]
        .as_str()
        .unwrap()
        .to_string();
    // Mid-frame: the victim holds a bucket of a frame with buckets done.
    let mid_frame = format!(
        "SELECT COUNT(*) FROM buckets b WHERE b.job_id = '{id}' AND b.owner = 'worker:victim' \
         AND b.state = 'leased' AND EXISTS (SELECT 1 FROM buckets d WHERE d.job_id = b.job_id \
         AND d.frame = b.frame AND d.state = 'done')"
    );
    let deadline = Instant::now() + Duration::from_secs(120);
    while count(&pool, &mid_frame).await == 0 {
        assert!(Instant::now() < deadline, "the victim never got mid-frame");
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
    victim.sigkill();
    let stranded = leased_by(&pool, &id, "worker:victim").await;
    assert!(!stranded.is_empty(), "the victim finished its bucket first");
    let _others: Vec<Proc> = ["w1", "w2"]
        .iter()
        .map(|n| spawn_worker(db.url(), n))
        .collect();
    let done = wait_completed(&client, &server.base, &id).await;
    assert_eq!(done["frames"]["done"], 3, "{done}");
    assert_each_bucket_rendered_once(&done);
    let rows = bucket_rows(&pool, &id).await;
    for idx in &stranded {
        let (_, attempts, renders) = rows[*idx as usize];
        assert!(
            attempts >= 2,
            "bucket {idx} was not claimed again: {rows:?}"
        );
        assert_eq!(renders, 1, "bucket {idx}");
    }
    assert!(rows.iter().all(|&(_, _, renders)| renders == 1), "{rows:?}");
    let refs: Vec<(&str, &[u8])> = files.iter().map(|(p, b)| (p.as_str(), &b[..])).collect();
    let folder = write_scene_folder(&refs);
    for n in 1..=3 {
        let r = client
            .get(format!("{}/v1/jobs/{id}/frames/{n}/image.exr", server.base))
            .send()
            .await
            .unwrap();
        assert_eq!(r.status(), 200, "frame {n}");
        let pixels = decode_exr(&r.bytes().await.unwrap());
        let reference = reference_render(&folder.path().join(format!("f_{n:03}.sc")));
        assert!(pixels == reference, "frame {n} differs from the library");
    }

    // The same files again: stored once, counted twice; gone with both jobs.
    let r = client
        .post(format!("{}/v1/jobs", server.base))
        .multipart(sequence_upload(&files, "1-3"))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 201);
    let again = r.json::<Value>().await.unwrap()["id"]
        .as_str()
        .unwrap()
        .to_string();
    assert_eq!(
        count(&pool, "SELECT COUNT(*) FROM blobs WHERE refs = 2").await,
        4
    );
    assert!(count(&pool, "SELECT COUNT(*) FROM blob_parts").await >= 4);
    for job in [&id, &again] {
        let r = client
            .delete(format!("{}/v1/jobs/{job}", server.base))
            .send()
            .await
            .unwrap();
        assert_eq!(r.status(), 204);
    }
    assert_eq!(count(&pool, "SELECT COUNT(*) FROM blobs").await, 0);
    assert_eq!(count(&pool, "SELECT COUNT(*) FROM blob_parts").await, 0);
    assert_eq!(count(&pool, "SELECT COUNT(*) FROM job_blobs").await, 0);
}
/// Job control with two real workers: pause holds every worker, resume
/// goes on, and a canceled job requeued renders only its missing buckets
/// (the workers dropped the job when it was canceled and take it up
/// again); the bucket timeline names the worker that stored each bucket.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn workers_pause_resume_and_requeue_and_the_timeline_names_them() {
    let (db, pool) = database().await;
    let dir = tempfile::tempdir().unwrap();
    let server = spawn_server(db.url(), &dir.path().join("server"));
    let _workers: Vec<Proc> = ["w1", "w2"]
        .iter()
        .map(|n| spawn_worker(db.url(), n))
        .collect();
    let client = reqwest::Client::new();
    let base = server.base.clone();
    let text = scene(192, 128, (1, 2), 16);
    let job = submit(&client, &base, &text).await;
    let id = job["id"].as_str().unwrap().to_string();
    let total = job["buckets_total"].as_i64().unwrap();
    let post = |action: &str| {
        let url = format!("{base}/v1/jobs/{id}/{action}");
        let client = client.clone();
        async move {
            let r = client.post(url).send().await.unwrap();
            let status = r.status().as_u16();
            (status, r.json::<Value>().await.unwrap())
        }
    };
    let done_now = || async {
        get_job(&client, &base, &id).await["buckets_done"]
            .as_i64()
            .unwrap()
    };
    let leased = || async {
        sqlx::query("SELECT COUNT(*) AS n FROM buckets WHERE job_id = $1 AND state = 'leased'")
            .bind(&id)
            .fetch_one(&pool)
            .await
            .unwrap()
            .get::<i64, _>("n")
    };
    let wait_until = |what: &'static str, deadline: Duration| {
        let until = Instant::now() + deadline;
        move || assert!(Instant::now() < until, "timed out waiting for {what}")
    };
    let check = wait_until("a quarter of the buckets", Duration::from_secs(120));
    while done_now().await < total / 4 {
        check();
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    let (status, paused) = post("pause").await;
    assert_eq!((status, paused["status"].as_str()), (200, Some("paused")));
    let check = wait_until("in-flight buckets after pause", Duration::from_secs(30));
    while leased().await > 0 {
        check();
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    let held = done_now().await;
    tokio::time::sleep(Duration::from_secs(3)).await;
    assert_eq!(done_now().await, held, "a worker rendered a paused job");
    assert_eq!(leased().await, 0);
    assert!(held < total);

    assert_eq!(post("resume").await.0, 200);
    let check = wait_until("half the buckets", Duration::from_secs(120));
    while done_now().await < total / 2 {
        check();
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    assert_eq!(post("cancel").await.0, 200);
    let check = wait_until("in-flight buckets after cancel", Duration::from_secs(30));
    while leased().await > 0 {
        check();
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    // Give the workers time to drop the canceled job (its event).
    tokio::time::sleep(Duration::from_millis(500)).await;
    let kept = done_now().await;
    assert!(kept < total);
    let (status, requeued) = post("requeue").await;
    assert_eq!(status, 200, "{requeued}");
    assert_eq!(requeued["attempts"], 2);
    let done = wait_completed(&client, &base, &id).await;
    assert_each_bucket_rendered_once(&done);

    let folder = scene_folder(&text);
    let out = folder.path().join("out.exr");
    let status = Command::new(sunfarm_bin())
        .args(["render", "--quiet", "-o"])
        .arg(&out)
        .arg(folder.path().join("floor.sc"))
        .status()
        .unwrap();
    assert!(status.success());
    let farm = exr_of(&client, &base, &id).await;
    assert_eq!(farm, decode_exr(&std::fs::read(&out).unwrap()));

    // The timeline's workers are the lease owners that stored the buckets.
    let timeline: Value = client
        .get(format!("{base}/v1/jobs/{id}/buckets"))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    let mut by_worker = std::collections::BTreeMap::<String, i64>::new();
    for b in timeline["buckets"].as_array().unwrap() {
        assert_eq!(b["status"], "done", "{b}");
        *by_worker
            .entry(b["worker"].as_str().unwrap().to_string())
            .or_default() += 1;
    }
    let stored: std::collections::BTreeMap<String, i64> =
        sqlx::query("SELECT owner, buckets_done FROM job_progress WHERE job_id = $1")
            .bind(&id)
            .fetch_all(&pool)
            .await
            .unwrap()
            .iter()
            .map(|r| (r.get("owner"), r.get("buckets_done")))
            .filter(|(_, n): &(String, i64)| *n > 0)
            .collect();
    assert_eq!(by_worker, stored);
    assert_eq!(
        by_worker.keys().cloned().collect::<Vec<_>>(),
        vec!["worker:w1".to_string(), "worker:w2".to_string()],
        "both workers rendered"
    );
}
/// A `sunfarm worker` with more arguments (`--tags`, …).
fn spawn_worker_with(db: &str, name: &str, more: &[&str]) -> Proc {
    let mut args = vec![
        "worker",
        "--database-url",
        db,
        "--threads",
        "1",
        "--name",
        name,
        "--lease-seconds",
        LEASE_SECONDS,
    ];
    args.extend_from_slice(more);
    spawn(&args, "sunfarm worker ready")
}

async fn workers_of(client: &reqwest::Client, base: &str) -> Vec<Value> {
    let r = client
        .get(format!("{base}/v1/workers"))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200);
    let body: Value = r.json().await.unwrap();
    body["workers"].as_array().unwrap().clone()
}

/// Waits up to `limit` for the process to exit; its exit status.
fn wait_exit(proc: &mut Proc, limit: Duration) -> std::process::ExitStatus {
    let deadline = Instant::now() + limit;
    loop {
        if let Some(status) = proc.child.try_wait().unwrap() {
            return status;
        }
        assert!(
            Instant::now() < deadline,
            "the process did not exit:\n{}",
            proc.log()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_drained_worker_exits_after_storing_its_buckets() {
    let (db, pool) = database().await;
    let dir = tempfile::tempdir().unwrap();
    let server = spawn_server(db.url(), &dir.path().join("server"));
    let mut leaving = spawn_worker(db.url(), "leaving");
    let _staying = spawn_worker(db.url(), "staying");
    let client = reqwest::Client::new();
    // Few, slow buckets: the drained worker is mid-bucket when told.
    let text = scene(128, 96, (1, 2), 32);
    let job = submit(&client, &server.base, &text).await;
    let id = job["id"].as_str().unwrap().to_string();
    let deadline = Instant::now() + Duration::from_secs(60);
    while leased_by(&pool, &id, "worker:leaving").await.is_empty() {
        assert!(Instant::now() < deadline, "it never claimed a bucket");
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
    let r = client
        .post(format!("{}/v1/workers/worker:leaving/drain", server.base))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200);
    let w: Value = r.json().await.unwrap();
    assert_eq!(w["status"], "draining", "{w}");
    let status = wait_exit(&mut leaving, Duration::from_secs(120));
    assert!(status.success(), "{status}:\n{}", leaving.log());
    let log = leaving.log();
    assert!(log.contains("drained"), "{log}");
    // It stored what it held: no lease was given back for others to redo.
    assert!(!log.contains("released bucket leases"), "{log}");
    assert!(leased_by(&pool, &id, "worker:leaving").await.is_empty());
    assert!(owners_with_progress(&pool, &id)
        .await
        .contains("worker:leaving"));

    // The job still completes, on the other worker, every bucket once.
    let done = wait_completed(&client, &server.base, &id).await;
    assert_each_bucket_rendered_once(&done);
    let rows = bucket_rows(&pool, &id).await;
    assert!(
        rows.iter()
            .all(|&(_, attempts, renders)| attempts == 1 && renders == 1),
        "{rows:?}"
    );
    let folder = scene_folder(&text);
    assert_eq!(
        exr_of(&client, &server.base, &id).await,
        reference_render(&folder.path().join("floor.sc"))
    );

    // The registry shows it offline; an offline worker can be forgotten, a
    // live one not.
    let list = workers_of(&client, &server.base).await;
    let find = |name: &str| list.iter().find(|w| w["name"] == name).cloned().unwrap();
    assert_eq!(find("leaving")["status"], "offline", "{list:?}");
    assert_ne!(find("staying")["status"], "offline", "{list:?}");
    assert_eq!(find("staying")["kind"], "worker");
    // The API-only server renders nothing and is not a worker.
    assert_eq!(list.len(), 2, "{list:?}");
    let forget = |who: &str| {
        client
            .delete(format!("{}/v1/workers/worker:{who}", server.base))
            .send()
    };
    assert_eq!(forget("staying").await.unwrap().status(), 409);
    assert_eq!(forget("leaving").await.unwrap().status(), 204);
    assert_eq!(workers_of(&client, &server.base).await.len(), 1);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_tagged_job_is_rendered_only_by_the_tagged_worker() {
    let (db, pool) = database().await;
    let dir = tempfile::tempdir().unwrap();
    let server = spawn_server(db.url(), &dir.path().join("server"));
    let _plain = spawn_worker(db.url(), "plain");
    let _gpu = spawn_worker_with(db.url(), "gpu", &["--tags", "gpu,linux"]);
    let client = reqwest::Client::new();
    let text = scene(96, 64, (0, 1), 16);
    let form = upload(&text).text("requires", "gpu");
    let r = client
        .post(format!("{}/v1/jobs", server.base))
        .multipart(form)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 201);
    let job: Value = r.json().await.unwrap();
    let id = job["id"].as_str().unwrap().to_string();
    // A job no worker can take waits, and says why.
    let form = upload(&text).text("requires", "gpu,mac");
    let r = client
        .post(format!("{}/v1/jobs", server.base))
        .multipart(form)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 201);
    let stuck: Value = r.json().await.unwrap();
    let stuck_id = stuck["id"].as_str().unwrap().to_string();

    let done = wait_completed(&client, &server.base, &id).await;
    assert_each_bucket_rendered_once(&done);
    let owners = owners_with_progress(&pool, &id).await;
    assert_eq!(
        owners,
        BTreeSet::from(["worker:gpu".to_string()]),
        "rendered by {owners:?}"
    );
    let stuck = get_job(&client, &server.base, &stuck_id).await;
    assert_eq!(stuck["status"], "queued", "{stuck}");
    assert_eq!(stuck["buckets_done"], 0);
    assert!(
        stuck["warnings"]
            .as_array()
            .unwrap()
            .iter()
            .any(|w| w["message"] == "waiting for a worker with tags gpu, mac"),
        "{stuck}"
    );
    let list = workers_of(&client, &server.base).await;
    let gpu = list.iter().find(|w| w["name"] == "gpu").unwrap();
    assert_eq!(gpu["tags"], serde_json::json!(["gpu", "linux"]));
    // Both workers sat idle on the stuck job: nothing claimed it.
    assert!(bucket_rows(&pool, &stuck_id)
        .await
        .iter()
        .all(|&(_, attempts, _)| attempts == 0));
}
