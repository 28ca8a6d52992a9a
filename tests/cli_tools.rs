//! The commands containers rely on: `sunfarm healthcheck URL` (exit status
//! and timeout), `serve` refusing a non-loopback listen without a token
//! unless `--allow-open`, and `worker --health-listen` probes; `sunfarm
//! check` of a sequence's frame pattern.
use crate::conformance;

use conformance::{run_with_limit, skip_notice, sunfarm_bin, ServeProcess};
use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn healthcheck(args: &[&str]) -> (Option<i32>, String, Duration) {
    let mut command = Command::new(sunfarm_bin());
    command.arg("healthcheck").args(args);
    let t0 = Instant::now();
    let (status, _out, err) = run_with_limit(command, Duration::from_secs(30));
    (status.and_then(|s| s.code()), err, t0.elapsed())
}

#[test]
fn healthcheck_exits_zero_only_for_a_2xx_answer_in_time() {
    let server = ServeProcess::start(&[]);
    let (code, err, _) = healthcheck(&[&server.url("/healthz")]);
    assert_eq!(code, Some(0), "{err}");
    // No scheme: http:// is assumed.
    let bare = server.url("/readyz").replacen("http://", "", 1);
    assert_eq!(healthcheck(&[&bare]).0, Some(0));
    // 401 without the token is not healthy.
    let (code, err, _) = healthcheck(&[&server.url("/metrics")]);
    assert_eq!(code, Some(1));
    assert!(err.contains("401"), "{err}");

    // Nothing listening: refused at once.
    let free = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let closed = format!("http://{}/healthz", free.local_addr().unwrap());
    drop(free);
    let (code, err, took) = healthcheck(&[&closed]);
    assert_eq!(code, Some(1));
    assert!(err.contains("refused"), "{err}");
    assert!(took < Duration::from_secs(5), "{took:?}");

    // A server that accepts and never answers: the timeout ends it.
    let silent = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let url = format!("http://{}/healthz", silent.local_addr().unwrap());
    let held = std::thread::spawn(move || {
        silent.accept().map(|(conn, _)| {
            std::thread::sleep(Duration::from_secs(4));
            drop(conn);
        })
    });
    let (code, err, took) = healthcheck(&["--timeout", "1", &url]);
    assert_eq!(code, Some(1));
    assert!(err.contains("timed out"), "{err}");
    assert!(took < Duration::from_secs(3), "{took:?}");
    let _ = held.join();
}

/// Starts `sunfarm serve` with `args` (and a fresh data folder); returns its
/// exit code if it exits within a few seconds, or None if it is serving.
fn serve_outcome(args: &[&str], env_token: Option<&str>) -> (Option<i32>, String) {
    let data = tempfile::tempdir().unwrap();
    let mut command = Command::new(sunfarm_bin());
    command
        .arg("serve")
        .arg("--data")
        .arg(data.path())
        .args(args)
        .env_remove("SUNFARM_TOKEN")
        .env_remove("SUNFARM_ALLOW_OPEN")
        .env_remove("SUNFARM_LISTEN")
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    if let Some(t) = env_token {
        command.env("SUNFARM_TOKEN", t);
    }
    let mut child = command.spawn().unwrap();
    let stderr = child.stderr.take().unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let mut all = String::new();
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            if line.contains("sunfarm serve ready") {
                let _ = tx.send(None);
            }
            all.push_str(&line);
            all.push('\n');
        }
        let _ = tx.send(Some(all));
    });
    match rx.recv_timeout(Duration::from_secs(20)).unwrap() {
        None => {
            let _ = child.kill();
            let _ = child.wait();
            (None, String::new())
        }
        Some(text) => (child.wait().unwrap().code(), text),
    }
}

#[test]
fn serve_refuses_an_open_non_loopback_listen_without_a_token() {
    let (code, err) = serve_outcome(&["--listen", "0.0.0.0:0"], None);
    assert_eq!(code, Some(2), "{err}");
    for needle in ["0.0.0.0:0", "--token", "--allow-open", "127.0.0.1"] {
        assert!(err.contains(needle), "no {needle:?} in {err}");
    }
    let (code, err) = serve_outcome(&["--listen", "[::]:0"], None);
    assert_eq!(code, Some(2), "{err}");

    // A token (flag or environment), --allow-open, or a loopback address: it serves.
    for (args, token) in [
        (&["--listen", "0.0.0.0:0", "--token", "s3cret"][..], None),
        (&["--listen", "0.0.0.0:0"][..], Some("s3cret")),
        (&["--listen", "0.0.0.0:0", "--allow-open"][..], None),
        (&["--listen", "127.0.0.1:0"][..], None),
    ] {
        let (code, err) = serve_outcome(args, token);
        assert_eq!(code, None, "{args:?} (token {token:?}) exited: {err}");
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn worker_answers_probes_on_its_health_address() {
    let db = match sunfarm::store::temp_db::TempDatabase::create().await {
        Ok(db) => db,
        Err(e) => {
            let why = format!("no PostgreSQL for the worker ({e})");
            if std::env::var_os("CI").is_some() {
                panic!("{why}: CI must run this test");
            }
            skip_notice(&why);
            return;
        }
    };
    let mut child = Command::new(sunfarm_bin())
        .args(["worker", "--threads", "1", "--log-format", "json"])
        .args(["--database-url", db.url(), "--health-listen", "127.0.0.1:0"])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let stderr = child.stderr.take().unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            let v: serde_json::Value = serde_json::from_str(&line).unwrap_or_default();
            if let Some(addr) = v["addr"].as_str() {
                let _ = tx.send(addr.to_string());
            }
        }
    });
    let addr = rx
        .recv_timeout(Duration::from_secs(30))
        .expect("the worker did not log its probe address");
    let client = reqwest::Client::new();
    let deadline = Instant::now() + Duration::from_secs(20);
    loop {
        let ready = client.get(format!("http://{addr}/readyz")).send().await;
        if ready.as_ref().is_ok_and(|r| r.status() == 200) {
            break;
        }
        assert!(Instant::now() < deadline, "worker never ready: {ready:?}");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    let health = client
        .get(format!("http://{addr}/healthz"))
        .send()
        .await
        .unwrap();
    assert_eq!(health.status(), 200);
    let body: serde_json::Value = health.json().await.unwrap();
    assert_eq!(body["status"], "ok");
    // Nothing else is served there.
    let other = client
        .get(format!("http://{addr}/v1/jobs"))
        .send()
        .await
        .unwrap();
    assert_eq!(other.status(), 404);
    // What the compose file's health check runs.
    let url = format!("http://{addr}/readyz");
    let (code, err, _) = tokio::task::spawn_blocking(move || healthcheck(&[&url]))
        .await
        .unwrap();
    assert_eq!(code, Some(0), "{err}");
    let _ = child.kill();
    let _ = child.wait();
}

#[test]
fn check_takes_a_frame_pattern_and_names_every_broken_frame() {
    let example = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/scenes/sequence");
    let out = Command::new(sunfarm_bin())
        .arg("check")
        .arg(example.join("shot.####.sc"))
        .args(["--frames", "1-12x2"])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(stdout.matches("frame ").count(), 6, "{stdout}");
    assert!(stdout.contains("shot.0011.sc"), "{stdout}");

    // A copy with frame 3 missing and frame 5 broken: both are named.
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir(dir.path().join("textures")).unwrap();
    for f in [
        "orbit.inc.sc",
        "textures/brick.jpg",
        "shot.0001.sc",
        "shot.0002.sc",
        "shot.0004.sc",
    ] {
        std::fs::copy(example.join(f), dir.path().join(f)).unwrap();
    }
    std::fs::write(
        dir.path().join("shot.0005.sc"),
        "image {\n  resolution 64 abc\n}\n",
    )
    .unwrap();
    let out = Command::new(sunfarm_bin())
        .arg("check")
        .arg(dir.path().join("shot.%04d.sc"))
        .args(["--frames", "1-5", "--json"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("2 of 5 frames failed: 3, 5"), "{stderr}");
    assert!(stderr.contains("shot.0005.sc:2:"), "{stderr}");
    let docs: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let oks: Vec<(i64, bool)> = docs
        .as_array()
        .unwrap()
        .iter()
        .map(|d| (d["frame"].as_i64().unwrap(), d["ok"].as_bool().unwrap()))
        .collect();
    assert_eq!(
        oks,
        [(1, true), (2, true), (3, false), (4, true), (5, false)]
    );
}
