//! The real `sunfarm` binary: SIGKILL mid-render and restart on the same
//! data folder (the job completes, no finished bucket is rendered again, the
//! image equals an uninterrupted render); SIGTERM exits 0 cleanly.
use crate::common;

use common::*;
use serde_json::Value;
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

struct Binary {
    child: Child,
    base: String,
    log: std::sync::Arc<std::sync::Mutex<Vec<String>>>,
}

impl Drop for Binary {
    // A failing test must not leave a server running.
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn spawn_server(data: &Path, threads: usize) -> Binary {
    let mut child = Command::new(sunfarm_bin())
        .args(["serve", "--listen", "127.0.0.1:0", "--threads"])
        .arg(threads.to_string())
        .arg("--data")
        .arg(data)
        .env("RUST_LOG", "info")
        .env_remove("SUNFARM_TOKEN")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let stderr = child.stderr.take().unwrap();
    let (tx, rx) = mpsc::channel::<String>();
    let log = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
    let log_w = log.clone();
    // Keeps draining stderr so the server never blocks on a full pipe.
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            log_w.lock().unwrap().push(line.clone());
            let _ = tx.send(line);
        }
    });
    // Owned (killed on drop) before waiting, so a server that never gets
    // ready does not outlive the failed test.
    let mut server = Binary {
        child,
        base: String::new(),
        log,
    };
    let deadline = Instant::now() + Duration::from_secs(30);
    loop {
        let line = rx
            .recv_timeout(deadline.saturating_duration_since(Instant::now()))
            .expect("server did not report its address");
        if let Some(rest) = line.split("listen=").nth(1) {
            let addr = rest.split_whitespace().next().unwrap();
            server.base = format!("http://{addr}");
            return server;
        }
    }
}

async fn get_job(client: &reqwest::Client, base: &str, id: &str) -> Value {
    client
        .get(format!("{base}/v1/jobs/{id}"))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap()
}

async fn wait_until(
    client: &reqwest::Client,
    base: &str,
    id: &str,
    timeout: Duration,
    pred: impl Fn(&Value) -> bool,
) -> Value {
    let deadline = Instant::now() + timeout;
    loop {
        let job = get_job(client, base, id).await;
        if pred(&job) {
            return job;
        }
        assert!(Instant::now() < deadline, "timed out: {job}");
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
}

async fn submit(client: &reqwest::Client, base: &str, scene: &str) -> Value {
    let r = client
        .post(format!("{base}/v1/jobs"))
        .header("content-type", "text/plain")
        .body(scene.to_string())
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 201);
    r.json().await.unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sigkill_mid_render_then_restart_finishes_without_redoing_buckets() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    let client = reqwest::Client::new();
    let scene = slow_scene(320, 224);

    let mut first = spawn_server(&data, 1);
    let job = submit(&client, &first.base, &scene).await;
    let id = job["id"].as_str().unwrap().to_string();
    let total = job["buckets_total"].as_i64().unwrap();
    assert!(total >= 20);
    let before = wait_until(&client, &first.base, &id, Duration::from_secs(60), |j| {
        j["buckets_done"].as_i64().unwrap() >= 3
    })
    .await;
    first.child.kill().unwrap(); // SIGKILL
    first.child.wait().unwrap();
    let done_before = before["buckets_done"].as_i64().unwrap();
    assert!(
        done_before < total,
        "job finished before the kill; make the scene slower"
    );

    let mut second = spawn_server(&data, 2);
    let after = wait_until(&client, &second.base, &id, Duration::from_secs(120), |j| {
        j["status"] == "completed"
    })
    .await;
    assert_each_bucket_rendered_once(&after);
    let detailed = get_job(&client, &second.base, &format!("{id}?buckets=true")).await;
    let renders: Vec<i64> = detailed["stats"]["bucket_renders"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| n.as_i64().unwrap())
        .collect();
    assert_eq!(renders.len() as i64, total);
    assert!(
        renders.iter().all(|&n| n == 1),
        "a bucket was stored twice or never: {renders:?}"
    );
    let exr = client
        .get(format!("{}/v1/jobs/{id}/image.exr", second.base))
        .send()
        .await
        .unwrap()
        .bytes()
        .await
        .unwrap();
    let folder = write_scene_folder(&[("slow.sc", scene.as_bytes())]);
    assert_eq!(
        decode_exr(&exr),
        reference_render(&folder.path().join("slow.sc")),
        "resumed image differs from an uninterrupted render"
    );
    second.child.kill().unwrap();
    second.child.wait().unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sigterm_drains_and_exits_zero_then_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    let client = reqwest::Client::new();
    let scene = slow_scene(320, 224);
    let mut first = spawn_server(&data, 2);
    let job = submit(&client, &first.base, &scene).await;
    let id = job["id"].as_str().unwrap().to_string();
    wait_until(&client, &first.base, &id, Duration::from_secs(60), |j| {
        j["buckets_done"].as_i64().unwrap() >= 2
    })
    .await;
    // An open SSE stream must not keep the server alive.
    let events = client
        .get(format!("{}/v1/jobs/{id}/events", first.base))
        .send()
        .await
        .unwrap();
    assert_eq!(events.status(), 200);
    unsafe {
        libc::kill(first.child.id() as i32, libc::SIGTERM);
    }
    let started = Instant::now();
    let status = loop {
        if let Some(status) = first.child.try_wait().unwrap() {
            break status;
        }
        assert!(
            started.elapsed() < Duration::from_secs(30),
            "no exit after SIGTERM"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    assert_eq!(
        status.code(),
        Some(0),
        "{}",
        first.log.lock().unwrap().join("\n")
    );
    let log = first.log.lock().unwrap().join("\n");
    assert!(log.contains("database closed"), "{log}");

    let mut second = spawn_server(&data, 2);
    let after = wait_until(&client, &second.base, &id, Duration::from_secs(120), |j| {
        j["status"] == "completed"
    })
    .await;
    assert_each_bucket_rendered_once(&after);
    second.child.kill().unwrap();
    second.child.wait().unwrap();
}
