//! The users file of a real `sunfarm serve --users` process: SIGHUP and
//! editing the file add and remove users without disturbing a request in
//! flight; failed logins are logged with the client address and never the
//! token; `sunfarm user add` writes a working user.
use crate::common;

use common::sunfarm_bin;
use common::users::{entry, token_of, write_users};
use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

struct Server {
    child: Child,
    base: String,
    log: mpsc::Receiver<String>,
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Server {
    /// Waits for a log line containing `text`; returns it.
    fn wait_log(&self, text: &str) -> String {
        let deadline = Instant::now() + Duration::from_secs(30);
        loop {
            let line = self
                .log
                .recv_timeout(deadline.saturating_duration_since(Instant::now()))
                .unwrap_or_else(|_| panic!("no log line with {text:?}"));
            if line.contains(text) {
                return line;
            }
        }
    }

    fn hangup(&self) {
        // SAFETY: kill(2) on the pid of the child this test started.
        let rc = unsafe { libc::kill(self.child.id() as libc::pid_t, libc::SIGHUP) };
        assert_eq!(rc, 0);
    }
}

fn spawn_serve(users: &std::path::Path, data: &std::path::Path) -> Server {
    let mut cmd = Command::new(sunfarm_bin());
    cmd.args([
        "serve",
        "--listen",
        "127.0.0.1:0",
        "--threads",
        "0",
        "--users",
    ])
    .arg(users)
    .arg("--data")
    .arg(data)
    .args(["--auth-failures-per-minute", "100"])
    .env("RUST_LOG", "info")
    .stdout(Stdio::null())
    .stderr(Stdio::piped());
    for var in [
        "SUNFARM_TOKEN",
        "SUNFARM_DATABASE_URL",
        "SUNFARM_THREADS",
        "SUNFARM_DATA",
        "SUNFARM_USERS",
    ] {
        cmd.env_remove(var);
    }
    let mut child = cmd.spawn().unwrap();
    let stderr = child.stderr.take().unwrap();
    let (tx, log) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            let _ = tx.send(line);
        }
    });
    let mut server = Server {
        child,
        base: String::new(),
        log,
    };
    let ready = server.wait_log("sunfarm serve ready");
    let addr = ready
        .split("listen=")
        .nth(1)
        .and_then(|rest| rest.split_whitespace().next())
        .unwrap()
        .to_string();
    server.base = format!("http://{addr}");
    server
}

async fn me_status(client: &reqwest::Client, base: &str, token: &str) -> u16 {
    client
        .get(format!("{base}/v1/me"))
        .bearer_auth(token)
        .send()
        .await
        .unwrap()
        .status()
        .as_u16()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sighup_and_file_changes_reload_users_without_dropping_requests() {
    let dir = tempfile::tempdir().unwrap();
    let users = write_users(dir.path(), "");
    let server = spawn_serve(&users, &dir.path().join("data"));
    let client = reqwest::Client::new();
    let base = server.base.clone();
    assert_eq!(me_status(&client, &base, token_of("alice")).await, 200);
    assert_eq!(me_status(&client, &base, "tok-newbie").await, 401);

    // A submit of alice's is under way (half its body sent) ...
    let (tx, rx) = tokio::sync::mpsc::channel::<Result<Vec<u8>, std::io::Error>>(4);
    let body = reqwest::Body::wrap_stream(tokio_stream_from(rx));
    let scene = common::tiny_scene().into_bytes();
    let (first, second) = scene.split_at(scene.len() / 2);
    tx.send(Ok(first.to_vec())).await.unwrap();
    let pending = tokio::spawn(
        client
            .post(format!("{base}/v1/jobs"))
            .bearer_auth(token_of("alice"))
            .header("content-type", "text/plain")
            .header("content-length", scene.len().to_string())
            .body(body)
            .send(),
    );
    tokio::time::sleep(Duration::from_millis(200)).await;

    // ... when the file loses alice and gains newbie, and SIGHUP arrives.
    let mut text = String::new();
    for name in ["root", "bob", "vic", "wendy"] {
        let role = common::users::USERS.iter().find(|u| u.0 == name).unwrap().1;
        text.push_str(&entry(name, role, token_of(name), ""));
    }
    text.push_str(&entry("newbie", "viewer", "tok-newbie", ""));
    let tmp = dir.path().join("users.toml.new");
    std::fs::write(&tmp, text).unwrap();
    std::fs::rename(&tmp, &users).unwrap();
    server.hangup();
    // The poll may see the new file first; the signal reloads it anyway.
    while !server.wait_log("users file reloaded").contains("sighup") {}
    assert_eq!(me_status(&client, &base, "tok-newbie").await, 200);
    assert_eq!(me_status(&client, &base, token_of("alice")).await, 401);

    // The request that began as alice finishes as alice.
    tx.send(Ok(second.to_vec())).await.unwrap();
    drop(tx);
    let r = pending.await.unwrap().unwrap();
    assert_eq!(r.status(), 201);
    let job: serde_json::Value = r.json().await.unwrap();
    assert_eq!(job["owner"], "alice");

    // A broken file keeps the users as they were.
    std::fs::write(&users, "[[user]]\nname = \"x\"\nrole = \"nobody\"\n").unwrap();
    server.hangup();
    server.wait_log("users file not reloaded");
    assert_eq!(me_status(&client, &base, "tok-newbie").await, 200);

    // Edited without a signal: picked up by itself (within seconds).
    write_users(dir.path(), "");
    let deadline = Instant::now() + Duration::from_secs(30);
    while me_status(&client, &base, token_of("alice")).await != 200 {
        assert!(
            Instant::now() < deadline,
            "the edited file was never reloaded"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    assert_eq!(me_status(&client, &base, "tok-newbie").await, 401);

    // Failed logins: logged with the address, never with the token.
    assert_eq!(me_status(&client, &base, "secret-guess-123").await, 401);
    let line = server.wait_log("authentication failed");
    assert!(line.contains("127.0.0.1"), "{line}");
    assert!(!line.contains("secret-guess-123"), "{line}");

    // The reloads are in the audit log.
    let audit: serde_json::Value = client
        .get(format!("{base}/v1/audit?limit=1000"))
        .bearer_auth(token_of("root"))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    let reloads: Vec<&serde_json::Value> = audit["entries"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|e| e["action"] == "users.reload")
        .collect();
    assert!(reloads.len() >= 3, "{audit}");
    assert!(reloads.iter().any(|e| e["status"] == 500), "{audit}");
}

/// A `Stream` over a channel (what `Body::wrap_stream` wants).
fn tokio_stream_from(
    mut rx: tokio::sync::mpsc::Receiver<Result<Vec<u8>, std::io::Error>>,
) -> impl futures_util::Stream<Item = Result<Vec<u8>, std::io::Error>> {
    async_stream::stream! {
        while let Some(item) = rx.recv().await {
            yield item;
        }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn user_add_prints_a_token_that_works() {
    let dir = tempfile::tempdir().unwrap();
    let users = dir.path().join("users.toml");
    let out = Command::new(sunfarm_bin())
        .args([
            "user",
            "add",
            "erin",
            "--role",
            "submitter",
            "--max-active-jobs",
            "2",
            "--file",
        ])
        .arg(&users)
        .env_remove("SUNFARM_USERS")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let token = String::from_utf8(out.stdout).unwrap().trim().to_string();
    assert!(token.len() > 40);
    let text = std::fs::read_to_string(&users).unwrap();
    assert!(!text.contains(&token));
    let again = Command::new(sunfarm_bin())
        .args(["user", "add", "erin", "--role", "viewer", "--file"])
        .arg(&users)
        .output()
        .unwrap();
    assert!(!again.status.success());
    let bad_role = Command::new(sunfarm_bin())
        .args(["user", "add", "fred", "--role", "root", "--file"])
        .arg(&users)
        .output()
        .unwrap();
    assert!(!bad_role.status.success());

    let server = spawn_serve(&users, &dir.path().join("data"));
    let client = reqwest::Client::new();
    let me: serde_json::Value = client
        .get(format!("{}/v1/me", server.base))
        .bearer_auth(&token)
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert_eq!(me["user"], "erin");
    assert_eq!(me["role"], "submitter");
    assert_eq!(me["quotas"]["max_active_jobs"], 2);
}
