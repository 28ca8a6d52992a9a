//! Scale-out benchmarks on PostgreSQL (a fresh database each; see
//! `SUNFARM_TEST_POSTGRES_URL`).
//!
//! 1. `claims`: buckets/s claimed and completed by simulated workers with an
//!    empty render: the full lease protocol of the scheduler (claim, complete
//!    with a stored 1×1 tile, bucket event over NOTIFY), no renderer (target
//!    ≥ 2,000/s with 100 workers).
//! 2. `overhead`: one frame rendered by the in-process path (`serve --threads
//!    1`, SQLite, tile files) and by the remote path (`serve --threads 0` plus
//!    `worker --threads 1` on PostgreSQL, tiles in the database): wall time
//!    and time per bucket beyond rendering (target < 5 %).
//! 3. `frame`: wall time of one large frame with 1 and 2 worker processes.
//!
//! Run: `cargo bench --bench scale` (env `BENCH_PARTS=claims,overhead,frame`,
//! `BENCH_WORKERS=100`, `BENCH_PROCESSES=10`, `BENCH_CONNECTIONS=1` (per
//! process), `BENCH_BUCKETS=20000`,
//! `BENCH_FRAME=1280x960`).
use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::sync::Arc;
use std::time::{Duration, Instant};
use sunfarm::store::temp_db::TempDatabase;
use sunfarm::store::{BucketDone, CompleteOutcome, NewBucket, NewJob, Store};

fn env_or<T: std::str::FromStr>(name: &str, default: T) -> T {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

// ---------------------------------------------------------------- claims ---

/// `workers` simulated workers in `processes` simulated processes (each its
/// own [`Store`] with `connections` connections, like a `sunfarm worker`
/// with that many threads), rendering nothing: each claims a bucket,
/// completes it with a 1×1 tile and hands its bucket event to its process's
/// notifier, which batches events into `NOTIFY`s as the farm's does.
async fn claim_throughput(workers: usize, processes: usize, connections: u32, buckets: usize) {
    let db = TempDatabase::create().await.expect("PostgreSQL");
    let setup = Store::connect_with(db.url(), 2).await.unwrap();
    let job = NewJob {
        id: "bench".into(),
        name: "claims".into(),
        priority: 50,
        scene_file: "scene.sc".into(),
        width: 1000,
        height: (buckets as i64 + 999) / 1000,
        warnings: serde_json::json!([]),
        created_at: 0,
        buckets: (0..buckets as i64)
            .map(|i| NewBucket {
                x: i % 1000,
                y: i / 1000,
                w: 1,
                h: 1,
            })
            .collect(),
        files: Vec::new(),
        blobs: Vec::new(),
        sequence: None,
        requires: String::new(),
        notify_url: None,
    };
    setup.insert_job(&job).await.unwrap();
    setup.mark_rendering("bench", 0).await.unwrap();
    let tile = Arc::new(
        sunfarm::farm::tiles::encode(&sunfarm::render::Tile {
            rect: sunfarm::render::BucketRect {
                x0: 0,
                y0: 0,
                width: 1,
                height: 1,
            },
            pixels: vec![[0.0; 4]],
            stats: Default::default(),
        })
        .unwrap(),
    );
    let mut stores = Vec::new();
    for _ in 0..processes {
        stores.push(Store::connect_with(db.url(), connections).await.unwrap());
    }
    // BENCH_EVENTS=0 leaves the bucket events out (to see their share).
    let send_events = env_or("BENCH_EVENTS", 1) == 1;
    let start = Instant::now();
    let mut tasks = Vec::new();
    let mut notifiers = Vec::new();
    for (p, store) in stores.iter().enumerate() {
        let (outbox, mut events) = tokio::sync::mpsc::unbounded_channel::<String>();
        let notify_store = store.clone();
        notifiers.push(tokio::spawn(async move {
            let mut sent = 0u64;
            while let Some(first) = events.recv().await {
                let mut batch = vec![first];
                while batch.len() < 20 {
                    match events.try_recv() {
                        Ok(e) => batch.push(e),
                        Err(_) => break,
                    }
                }
                let payload = format!("{{\"origin\":\"sim\",\"events\":[{}]}}", batch.join(","));
                notify_store.notify(&payload).await.unwrap();
                sent += 1;
            }
            sent
        }));
        for w in (p..workers).step_by(processes) {
            let (store, tile, outbox) = (store.clone(), tile.clone(), outbox.clone());
            tasks.push(tokio::spawn(async move {
                let owner = format!("worker:sim-{w}");
                let mut n = 0u64;
                let now = sunfarm::store::now_ms();
                let mut spent = [Duration::ZERO; 2];
                loop {
                    let t = Instant::now();
                    let Some(c) = store.claim_bucket(&owner, now, 30_000).await.unwrap() else {
                        break;
                    };
                    spent[0] += t.elapsed();
                    let t = Instant::now();
                    let done = BucketDone {
                        job_id: &c.job_id,
                        idx: c.idx,
                        owner: &owner,
                        rays: 1,
                        render_ms: 0,
                        now,
                        tile: Some(&tile),
                    };
                    let out = store.complete_bucket(&done, || Ok(())).await.unwrap();
                    spent[1] += t.elapsed();
                    let CompleteOutcome::Recorded { done, total, .. } = out else {
                        panic!("lease lost")
                    };
                    let event = serde_json::json!({"type": "bucket", "job_id": c.job_id,
                        "index": c.idx, "x": c.x, "y": c.y, "w": c.w, "h": c.h,
                        "buckets_done": done, "buckets_total": total,
                        "progress": done as f64 / total as f64});
                    if send_events {
                        let _ = outbox.send(event.to_string());
                    }
                    n += 1;
                }
                (n, spent)
            }));
        }
    }
    let mut total = 0;
    let mut spent = [Duration::ZERO; 2];
    for t in tasks {
        let (n, s) = t.await.unwrap();
        total += n;
        for (a, b) in spent.iter_mut().zip(s) {
            *a += b;
        }
    }
    let wall = start.elapsed();
    let backend_cpu = backend_cpu_seconds(db.url());
    let mut notifies = 0;
    for n in notifiers {
        notifies += n.await.unwrap();
    }
    assert_eq!(total as usize, buckets);
    let job = setup.job("bench").await.unwrap().unwrap();
    assert_eq!(job.buckets_done as usize, buckets);
    let per = |d: Duration| d.as_secs_f64() * 1000.0 / buckets as f64;
    println!(
        "claims: {workers} workers in {processes} processes x {connections} connections: \
         {buckets} buckets claimed+completed in {:.2} s = {:.0} buckets/s \
         (mean claim {:.2} ms, complete {:.2} ms; {notifies} NOTIFYs); \
         PostgreSQL backends used {backend_cpu:.2} CPU-s = {:.0} us per bucket",
        wall.as_secs_f64(),
        buckets as f64 / wall.as_secs_f64(),
        per(spent[0]),
        per(spent[1]),
        backend_cpu * 1e6 / buckets as f64,
    );
    for store in stores {
        store.close().await;
    }
    setup.close().await;
}

/// CPU seconds used so far by the PostgreSQL backends connected to the
/// database of `url` (Linux /proc; their process titles name the database).
fn backend_cpu_seconds(url: &str) -> f64 {
    let name = url
        .rsplit('/')
        .next()
        .unwrap_or("")
        .split('?')
        .next()
        .unwrap_or("");
    let ticks = unsafe { libc::sysconf(libc::_SC_CLK_TCK) } as f64;
    let mut total = 0.0;
    for entry in std::fs::read_dir("/proc").into_iter().flatten().flatten() {
        let dir = entry.path();
        let Ok(cmd) = std::fs::read(dir.join("cmdline")) else {
            continue;
        };
        let cmd = String::from_utf8_lossy(&cmd);
        if !cmd.starts_with("postgres: ") || !cmd.contains(name) {
            continue;
        }
        let Ok(stat) = std::fs::read_to_string(dir.join("stat")) else {
            continue;
        };
        // Fields after the parenthesised command: utime and stime are 14 and 15.
        let after = stat.rsplit(')').next().unwrap_or("");
        let fields: Vec<&str> = after.split_whitespace().collect();
        if fields.len() > 13 {
            let (u, s): (f64, f64) = (
                fields[11].parse().unwrap_or(0.0),
                fields[12].parse().unwrap_or(0.0),
            );
            total += (u + s) / ticks;
        }
    }
    total
}

// ------------------------------------------------------------- processes ---

struct Proc {
    child: Child,
    base: String,
}

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn spawn(args: &[String], ready: &str) -> Proc {
    let bin = std::env::var_os("SUNFARM_TEST_BIN")
        .unwrap_or_else(|| env!("CARGO_BIN_EXE_sunfarm").into());
    let mut child = Command::new(bin)
        .args(args)
        .env("RUST_LOG", "info")
        .env_remove("SUNFARM_DATABASE_URL")
        .env_remove("SUNFARM_THREADS")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(child.stderr.take().unwrap()).lines();
    let line = loop {
        let line = lines.next().expect("process exited").unwrap();
        if line.contains(ready) {
            break line;
        }
    };
    std::thread::spawn(move || for _ in lines.by_ref() {});
    let base = line
        .split("listen=")
        .nth(1)
        .and_then(|r| r.split_whitespace().next())
        .map(|a| format!("http://{a}"))
        .unwrap_or_default();
    Proc { child, base }
}

fn args(list: &[&str]) -> Vec<String> {
    list.iter().map(|s| s.to_string()).collect()
}

fn server(data: &std::path::Path, threads: usize, db: Option<&str>) -> Proc {
    let mut a = args(&["serve", "--listen", "127.0.0.1:0", "--data"]);
    a.push(data.display().to_string());
    a.extend(args(&["--threads", &threads.to_string()]));
    if let Some(db) = db {
        a.extend(args(&["--database-url", db]));
    }
    spawn(&a, "sunfarm serve ready")
}

fn worker(db: &str, threads: usize, name: &str) -> Proc {
    spawn(
        &args(&[
            "worker",
            "--database-url",
            db,
            "--threads",
            &threads.to_string(),
            "--name",
            name,
        ]),
        "sunfarm worker ready",
    )
}

fn scene(width: u32, height: u32, aa: (i32, i32), bucket: u32) -> String {
    format!(
        "image {{\n resolution {width} {height}\n aa {} {}\n}}\nbucket {bucket} hilbert\n\
         camera {{\n type pinhole\n eye 0 1 -6\n target 0 0 0\n up 0 1 0\n fov 45\n aspect {}\n}}\n\
         light {{\n type point\n color 1 1 1\n power 200\n p 2 4 -4\n}}\n\
         shader {{\n name red\n type phong\n diff 0.8 0.2 0.2\n spec 0.5 0.5 0.5 30\n samples 4\n}}\n\
         shader {{\n name floor\n type diffuse\n diff 0.5 0.5 0.5\n}}\n\
         object {{\n shader floor\n type plane\n p 0 -1 0\n p 1 -1 0\n p 0 -1 1\n}}\n\
         object {{\n shader red\n type sphere\n c 0 0 0\n r 1\n}}\n",
        aa.0,
        aa.1,
        width as f32 / height as f32
    )
}

/// Submits, waits for completion; returns (client wall s, job wall s,
/// summed render s, buckets).
async fn render_job(base: &str, scene: &str) -> (f64, f64, f64, i64) {
    let client = reqwest::Client::new();
    let start = Instant::now();
    let r = client
        .post(format!("{base}/v1/jobs"))
        .header("content-type", "text/plain")
        .body(scene.to_string())
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 201);
    let job: serde_json::Value = r.json().await.unwrap();
    let id = job["id"].as_str().unwrap().to_string();
    loop {
        let job: serde_json::Value = client
            .get(format!("{base}/v1/jobs/{id}"))
            .send()
            .await
            .unwrap()
            .json()
            .await
            .unwrap();
        match job["status"].as_str().unwrap() {
            "completed" => {
                let stats = &job["stats"];
                return (
                    start.elapsed().as_secs_f64(),
                    stats["wall_seconds"].as_f64().unwrap(),
                    stats["render_seconds"].as_f64().unwrap(),
                    job["buckets_total"].as_i64().unwrap(),
                );
            }
            "failed" | "canceled" => panic!("{job}"),
            _ => tokio::time::sleep(Duration::from_millis(10)).await,
        }
    }
}

// -------------------------------------------------------------- overhead ---

async fn overhead() {
    // 48 buckets of 64x64 pixels at 16 samples: tens of milliseconds each.
    let text = scene(512, 384, (2, 2), 64);
    let rounds = env_or("BENCH_ROUNDS", 3usize);
    let mut local = Vec::new();
    let mut remote = Vec::new();
    for round in 0..rounds {
        // Alternate, so drifting machine load hits both paths alike.
        {
            let data = tempfile::tempdir().unwrap();
            let s = server(data.path(), 1, None);
            local.push(render_job(&s.base, &text).await);
        }
        {
            let db = TempDatabase::create().await.expect("PostgreSQL");
            let data = tempfile::tempdir().unwrap();
            let s = server(data.path(), 0, Some(db.url()));
            let _w = worker(db.url(), 1, &format!("bench-{round}"));
            remote.push(render_job(&s.base, &text).await);
        }
    }
    let report = |name: &str, runs: &[(f64, f64, f64, i64)]| -> (f64, f64) {
        let mut walls: Vec<f64> = runs.iter().map(|r| r.1).collect();
        walls.sort_by(f64::total_cmp);
        let median = walls[walls.len() / 2];
        let buckets = runs[0].3 as f64;
        let beyond: Vec<f64> = runs
            .iter()
            .map(|r| (r.1 - r.2) / buckets * 1000.0)
            .collect();
        let mut sorted = beyond.clone();
        sorted.sort_by(f64::total_cmp);
        let per_bucket = sorted[sorted.len() / 2];
        println!(
            "overhead: {name}: job wall {:?} s (median {median:.3}), render {:?} s, beyond rendering {per_bucket:.2} ms/bucket ({} buckets)",
            runs.iter().map(|r| (r.1 * 1000.0).round() / 1000.0).collect::<Vec<_>>(),
            runs.iter().map(|r| (r.2 * 1000.0).round() / 1000.0).collect::<Vec<_>>(),
            buckets
        );
        (median, per_bucket)
    };
    let (l_wall, l_pb) = report("in-process (serve --threads 1, SQLite)", &local);
    let (r_wall, r_pb) = report("remote (worker --threads 1, PostgreSQL)", &remote);
    let render_per_bucket =
        local.iter().map(|r| r.2).sum::<f64>() / local.len() as f64 / local[0].3 as f64 * 1000.0;
    println!(
        "overhead: remote vs in-process: wall {:+.1} %; extra {:.2} ms per bucket = {:+.1} % of the {render_per_bucket:.1} ms a bucket renders",
        (r_wall - l_wall) / l_wall * 100.0,
        r_pb - l_pb,
        (r_pb - l_pb) / render_per_bucket * 100.0
    );
}

// ----------------------------------------------------------------- frame ---

async fn frame() {
    let (w, h) = std::env::var("BENCH_FRAME")
        .ok()
        .and_then(|s| {
            let (a, b) = s.split_once('x')?;
            Some((a.parse().ok()?, b.parse().ok()?))
        })
        .unwrap_or((1280u32, 960u32));
    let text = scene(w, h, (2, 2), 64);
    // Reference: the library render on the same threads, no farm.
    let folder = tempfile::tempdir().unwrap();
    let scene_path = folder.path().join("frame.sc");
    std::fs::write(&scene_path, &text).unwrap();
    for threads in [1, 2] {
        let bin = std::env::var_os("SUNFARM_TEST_BIN")
            .unwrap_or_else(|| env!("CARGO_BIN_EXE_sunfarm").into());
        let start = Instant::now();
        let status = Command::new(bin)
            .args(["render", "--quiet", "--threads", &threads.to_string(), "-o"])
            .arg(folder.path().join("frame.exr"))
            .arg(&scene_path)
            .status()
            .unwrap();
        assert!(status.success());
        println!(
            "frame {w}x{h}: sunfarm render --threads {threads}: {:.2} s",
            start.elapsed().as_secs_f64()
        );
    }
    for (processes, threads) in [(1usize, 1usize), (2, 1), (1, 2)] {
        let db = TempDatabase::create().await.expect("PostgreSQL");
        let data = tempfile::tempdir().unwrap();
        let s = server(data.path(), 0, Some(db.url()));
        let _workers: Vec<Proc> = (0..processes)
            .map(|i| worker(db.url(), threads, &format!("frame-{i}")))
            .collect();
        let (client_wall, wall, render, buckets) = render_job(&s.base, &text).await;
        println!(
            "frame {w}x{h} ({buckets} buckets): {processes} worker process(es) x {threads} thread(s): \
             {client_wall:.2} s submit to completed, job wall {wall:.2} s, {render:.2} thread-s rendering"
        );
    }
}

fn main() {
    let parts = std::env::var("BENCH_PARTS").unwrap_or_else(|_| "claims,overhead,frame".into());
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    rt.block_on(async {
        for part in parts.split(',') {
            match part.trim() {
                "claims" => {
                    claim_throughput(
                        env_or("BENCH_WORKERS", 100),
                        env_or("BENCH_PROCESSES", 10),
                        env_or("BENCH_CONNECTIONS", 1),
                        env_or("BENCH_BUCKETS", 20_000),
                    )
                    .await
                }
                "overhead" => overhead().await,
                "frame" => frame().await,
                "" => {}
                other => panic!("unknown part {other:?}"),
            }
        }
    });
}
