//! API latency benchmark against the real `sunfarm serve` binary.
//!
//! 1. Idle: requests/s of `GET /v1/jobs/{id}` with 16 concurrent clients.
//! 2. Loaded: p50/p99/max latency of `GET /v1/jobs/{id}` (one client, one
//!    request every 2 ms) while two jobs render on all threads (target p99 < 20 ms).
//!
//! Run: `cargo bench --bench api_latency` (env BENCH_SECONDS, default 5).
use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn scene(width: u32, height: u32, aa: i32) -> String {
    format!(
        "image {{\n resolution {width} {height}\n aa {aa} {aa}\n}}\nbucket 32 hilbert\n\
         camera {{\n type pinhole\n eye 0 1 -6\n target 0 0 0\n up 0 1 0\n fov 45\n aspect {}\n}}\n\
         light {{\n type point\n color 1 1 1\n power 200\n p 2 4 -4\n}}\n\
         shader {{\n name red\n type phong\n diff 0.8 0.2 0.2\n spec 0.5 0.5 0.5 30\n samples 4\n}}\n\
         shader {{\n name floor\n type diffuse\n diff 0.5 0.5 0.5\n}}\n\
         object {{\n shader floor\n type plane\n p 0 -1 0\n p 1 -1 0\n p 0 -1 1\n}}\n\
         object {{\n shader red\n type sphere\n c 0 0 0\n r 1\n}}\n",
        width as f32 / height as f32
    )
}

fn percentile(sorted: &[Duration], p: f64) -> Duration {
    let i = ((sorted.len() as f64 - 1.0) * p).round() as usize;
    sorted[i]
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1000.0
}

async fn submit(client: &reqwest::Client, base: &str, body: String, name: &str) -> String {
    let r = client
        .post(format!("{base}/v1/jobs?name={name}"))
        .header("content-type", "text/plain")
        .body(body)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 201, "{}", r.text().await.unwrap());
    let job: serde_json::Value = r.json().await.unwrap();
    job["id"].as_str().unwrap().to_string()
}

async fn status(client: &reqwest::Client, base: &str, id: &str) -> serde_json::Value {
    client
        .get(format!("{base}/v1/jobs/{id}"))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap()
}

fn main() {
    let seconds: u64 = std::env::var("BENCH_SECONDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(5);
    let data = tempfile::tempdir().unwrap();
    // SUNFARM_TEST_BIN overrides the binary (checkouts sharing a target folder).
    let bin = std::env::var_os("SUNFARM_TEST_BIN")
        .unwrap_or_else(|| env!("CARGO_BIN_EXE_sunfarm").into());
    let mut child = Command::new(bin)
        .args(["serve", "--listen", "127.0.0.1:0", "--data"])
        .arg(data.path())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(child.stderr.take().unwrap()).lines();
    let base = loop {
        let line = lines.next().expect("server exited").unwrap();
        if let Some(rest) = line.split("listen=").nth(1) {
            break format!("http://{}", rest.split_whitespace().next().unwrap());
        }
    };
    // Keep draining the log so the server never blocks on it.
    std::thread::spawn(move || for _ in lines.by_ref() {});
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());

    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    rt.block_on(async {
        let client = reqwest::Client::new();
        // --- idle throughput ---
        let id = submit(&client, &base, scene(64, 48, 0), "idle").await;
        while status(&client, &base, &id).await["status"] != "completed" {
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
        let deadline = Instant::now() + Duration::from_secs(seconds);
        let mut tasks = Vec::new();
        for _ in 0..16 {
            let (client, base, id) = (client.clone(), base.clone(), id.clone());
            tasks.push(tokio::spawn(async move {
                let mut n = 0u64;
                while Instant::now() < deadline {
                    let r = client.get(format!("{base}/v1/jobs/{id}")).send().await.unwrap();
                    assert_eq!(r.status(), 200);
                    r.bytes().await.unwrap();
                    n += 1;
                }
                n
            }));
        }
        let start = Instant::now();
        let mut total = 0;
        for t in tasks {
            total += t.await.unwrap();
        }
        let rps = total as f64 / start.elapsed().as_secs_f64();
        println!("idle: GET /v1/jobs/{{id}}: {rps:.0} requests/s (16 clients, {seconds} s, {cores} cores)");

        // --- latency while two jobs render on every thread ---
        let a = submit(&client, &base, scene(960, 720, 2), "load-a").await;
        let b = submit(&client, &base, scene(960, 720, 2), "load-b").await;
        loop {
            let (ja, jb) = (status(&client, &base, &a).await, status(&client, &base, &b).await);
            if ja["status"] == "rendering" || jb["status"] == "rendering" {
                break;
            }
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
        let mut samples = Vec::new();
        let deadline = Instant::now() + Duration::from_secs(seconds);
        let mut still_rendering = true;
        while Instant::now() < deadline {
            let t0 = Instant::now();
            let r = client.get(format!("{base}/v1/jobs/{a}")).send().await.unwrap();
            let job: serde_json::Value = r.json().await.unwrap();
            samples.push(t0.elapsed());
            still_rendering &= job["status"] == "rendering" || job["status"] == "queued";
            tokio::time::sleep(Duration::from_millis(2)).await;
        }
        let metrics = client.get(format!("{base}/metrics")).send().await.unwrap().text().await.unwrap();
        let in_flight = metrics
            .lines()
            .find(|l| l.starts_with("sunfarm_buckets_leased"))
            .unwrap_or("?")
            .to_string();
        samples.sort();
        println!(
            "rendering: GET /v1/jobs/{{id}} latency p50 {:.2} ms, p99 {:.2} ms, max {:.2} ms \
             ({} requests; jobs still rendering: {still_rendering}; {in_flight})",
            ms(percentile(&samples, 0.5)),
            ms(percentile(&samples, 0.99)),
            ms(*samples.last().unwrap()),
            samples.len()
        );
        for id in [&a, &b] {
            client.post(format!("{base}/v1/jobs/{id}/cancel")).send().await.unwrap();
        }
    });
    unsafe {
        libc::kill(child.id() as i32, libc::SIGTERM);
    }
    let _ = child.wait();
}
