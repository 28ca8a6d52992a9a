//! deploy/postgres-worker-role.sql on a real PostgreSQL: a `sunfarm worker`
//! connected as that role renders a job to completion, and the role cannot
//! do what workers never need (submit, re-prioritise, delete, read the audit
//! log).
use crate::common;

use common::{sunfarm_bin, tiny_scene};
use serde_json::Value;
use sqlx::{Connection, Executor, PgConnection};
use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};
use sunfarm::store::temp_db::TempDatabase;

struct Proc(Child);

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Starts `sunfarm ARGS`; waits for the line with `ready`; returns it.
fn spawn(args: &[&str], ready: &str) -> (Proc, String) {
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
        "SUNFARM_USERS",
    ] {
        cmd.env_remove(var);
    }
    let mut child = cmd.spawn().unwrap();
    let stderr = child.stderr.take().unwrap();
    // Owned (killed on drop) before waiting, so a process that never gets
    // ready does not outlive the failed test.
    let child = Proc(child);
    let (tx, rx) = std::sync::mpsc::channel::<String>();
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            let _ = tx.send(line);
        }
    });
    let deadline = Instant::now() + Duration::from_secs(30);
    let mut seen = Vec::new();
    loop {
        let line = rx
            .recv_timeout(deadline.saturating_duration_since(Instant::now()))
            .unwrap_or_else(|_| {
                panic!(
                    "`sunfarm {}` never got ready:\n{}",
                    args.join(" "),
                    seen.join("\n")
                )
            });
        seen.push(line.clone());
        if line.contains(ready) {
            return (child, line);
        }
    }
}

/// `url` with `user:password@` as its credentials.
fn as_user(url: &str, user: &str, password: &str) -> String {
    let (scheme, rest) = url.split_once("://").unwrap();
    let host = rest.split_once('@').map_or(rest, |(_, h)| h);
    format!("{scheme}://{user}:{password}@{host}")
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_worker_with_the_worker_role_renders_and_can_do_nothing_else() {
    let db = TempDatabase::create()
        .await
        .expect("PostgreSQL at SUNFARM_TEST_POSTGRES_URL (.ci/run starts it)");
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("server");
    // The server (database owner) creates the schema.
    let (_server, ready) = spawn(
        &[
            "serve",
            "--listen",
            "127.0.0.1:0",
            "--threads",
            "0",
            "--database-url",
            db.url(),
            "--data",
            data.to_str().unwrap(),
        ],
        "sunfarm serve ready",
    );
    let addr = ready
        .split("listen=")
        .nth(1)
        .unwrap()
        .split_whitespace()
        .next()
        .unwrap();
    let base = format!("http://{addr}");

    // The role, under a name of this test's own (roles are per cluster).
    let role = format!("sunfarm_worker_{}", std::process::id());
    let sql = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/deploy/postgres-worker-role.sql"
    ))
    .unwrap()
    .replace("sunfarm_worker", &role);
    let mut owner = PgConnection::connect(db.url()).await.unwrap();
    let _ = owner
        .execute(format!("DROP ROLE IF EXISTS {role}").as_str())
        .await;
    sqlx::raw_sql(&sql).execute(&mut owner).await.unwrap();
    owner
        .execute(format!("ALTER ROLE {role} PASSWORD 'worker-pw'").as_str())
        .await
        .unwrap();
    let worker_url = as_user(db.url(), &role, "worker-pw");

    let client = reqwest::Client::new();
    let job: Value = client
        .post(format!("{base}/v1/jobs"))
        .header("content-type", "text/plain")
        .body(tiny_scene())
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    let id = job["id"].as_str().unwrap().to_string();
    let (worker, _) = spawn(
        &[
            "worker",
            "--database-url",
            &worker_url,
            "--threads",
            "1",
            "--name",
            "restricted",
        ],
        "sunfarm worker ready",
    );
    let deadline = Instant::now() + Duration::from_secs(180);
    loop {
        let j: Value = client
            .get(format!("{base}/v1/jobs/{id}"))
            .send()
            .await
            .unwrap()
            .json()
            .await
            .unwrap();
        match j["status"].as_str().unwrap() {
            "completed" => break,
            "failed" | "canceled" => panic!("the job ended {j}"),
            _ => {}
        }
        assert!(
            Instant::now() < deadline,
            "the restricted worker never finished: {j}"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    drop(worker);

    let mut w = PgConnection::connect(&worker_url).await.unwrap();
    for refused in [
        format!("UPDATE jobs SET priority = 100 WHERE id = '{id}'"),
        format!("UPDATE jobs SET submitted_by = 'me' WHERE id = '{id}'"),
        format!("DELETE FROM jobs WHERE id = '{id}'"),
        "INSERT INTO jobs (id, name, status, priority, scene_file, width, height, buckets_total, created_at) \
         VALUES ('x', 'x', 'queued', 1, 'x', 1, 1, 0, 0)"
            .to_string(),
        "SELECT * FROM audit_log".to_string(),
        "INSERT INTO user_quota_locks (name) VALUES ('x')".to_string(),
        "CREATE TABLE mine (x BIGINT)".to_string(),
    ] {
        let e = w.execute(refused.as_str()).await.expect_err(&refused);
        let code = e.as_database_error().and_then(|d| d.code()).unwrap_or_default().to_string();
        assert_eq!(code, "42501", "{refused}: {e}");
    }
    w.close().await.unwrap();
    drop(_server);
    let _ = owner
        .execute(format!("DROP OWNED BY {role}").as_str())
        .await;
    owner.close().await.unwrap();
    drop(db);
    // The role outlives the database; drop it on the server's default database.
    let mut admin = PgConnection::connect(&sunfarm::store::temp_db::server_url())
        .await
        .unwrap();
    let _ = admin
        .execute(format!("DROP ROLE IF EXISTS {role}").as_str())
        .await;
}
