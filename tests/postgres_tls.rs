//! PostgreSQL over TLS (rustls): the farm runs a job on a database reached
//! with `sslmode=require`, the store connects with `sslmode=verify-full`
//! and a root certificate, and verification really happens (no root
//! certificate: refused). The server is SUNFARM_TEST_POSTGRES_URL's (the
//! local one by default) and must have `ssl = on` (`.ci/run` turns it on);
//! the root certificate is SUNFARM_TEST_POSTGRES_ROOT_CERT, or else the
//! server's own `ssl_cert_file` when this machine can read it (a
//! self-signed certificate such as Debian's snakeoil one). Under `CI` a
//! server without TLS fails the test; elsewhere it is skipped loudly.
use crate::common;

use common::{sunfarm_bin, tiny_scene, TestServer};
use sqlx::postgres::PgConnection;
use sqlx::{Connection, Row};
use sunfarm::farm::{Farm, FarmConfig, ProcessKind};
use sunfarm::store::temp_db::{server_url, TempDatabase};
use sunfarm::store::Store;

fn skip_or_fail(why: &str) {
    if std::env::var_os("CI").is_some() {
        panic!("{why}: CI must run the PostgreSQL TLS tests");
    }
    use std::io::Write;
    // The real stderr: the test harness captures `eprintln!`.
    let _ = writeln!(std::io::stderr(), "\n!!! SKIPPED: {why}\n");
}

/// `SHOW setting` on the server.
async fn show(setting: &str) -> Option<String> {
    let mut conn = PgConnection::connect(&server_url()).await.ok()?;
    let row = sqlx::query(&format!("SHOW {setting}"))
        .fetch_one(&mut conn)
        .await
        .ok()?;
    row.try_get::<String, _>(0).ok()
}

/// The server with TLS on, or None (after skip_or_fail).
async fn tls_server() -> Option<()> {
    match show("ssl").await.as_deref() {
        Some("on") => Some(()),
        Some(other) => {
            skip_or_fail(&format!(
                "PostgreSQL at SUNFARM_TEST_POSTGRES_URL has ssl = {other}"
            ));
            None
        }
        None => {
            skip_or_fail("no PostgreSQL at SUNFARM_TEST_POSTGRES_URL");
            None
        }
    }
}

/// `url` with `params` added to its query (and its host replaced).
fn with_params(url: &str, host: Option<&str>, params: &[(&str, &str)]) -> String {
    let mut u = reqwest::Url::parse(url).unwrap();
    if let Some(h) = host {
        u.set_host(Some(h)).unwrap();
    }
    {
        let mut q = u.query_pairs_mut();
        for (k, v) in params {
            q.append_pair(k, v);
        }
    }
    u.to_string()
}

/// (TLS connections, all connections) the server has open for `app`.
async fn connections_of(app: &str) -> (i64, i64) {
    let mut conn = PgConnection::connect(&server_url()).await.unwrap();
    let row = sqlx::query(
        "SELECT COUNT(*) FILTER (WHERE s.ssl), COUNT(*)
           FROM pg_stat_activity a JOIN pg_stat_ssl s USING (pid)
          WHERE a.application_name = $1",
    )
    .bind(app)
    .fetch_one(&mut conn)
    .await
    .unwrap();
    (row.get(0), row.get(1))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_farm_renders_over_a_tls_connection_with_sslmode_require() {
    if tls_server().await.is_none() {
        return;
    }
    let db = TempDatabase::create().await.unwrap();
    let app = format!("sunfarm-tls-{}", std::process::id());
    let url = with_params(
        db.url(),
        None,
        &[("sslmode", "require"), ("application_name", &app)],
    );
    // An API-only server and a worker, both over TLS: the worker renders
    // and assembles a job whose upload it never saw.
    let server = TestServer::start_with(
        |farm| {
            farm.database_url = Some(url.clone());
            farm.threads = 0;
        },
        Default::default(),
    )
    .await;
    let worker_dir = tempfile::tempdir().unwrap();
    let mut config = FarmConfig::new(worker_dir.path());
    config.database_url = Some(url.clone());
    config.kind = ProcessKind::Worker;
    config.threads = 2;
    config.render_exe = Some(sunfarm_bin());
    let worker = Farm::start(config).await.expect("worker over TLS");
    let job = server.submit_ok(&tiny_scene(), "?name=tls").await;
    let id = job["id"].as_str().unwrap();
    server.wait_status(id, "completed").await;
    let (tls, all) = connections_of(&app).await;
    assert!(all > 0, "no connections named {app}");
    assert_eq!(tls, all, "{all} connections, {tls} over TLS");
    let (status, exr) = server.get_bytes(&format!("/v1/jobs/{id}/image.exr")).await;
    assert_eq!(status, 200);
    // The worker's EXR header has the camera stored with the job at submit.
    let meta = exr::meta::MetaData::read_from_buffered(std::io::Cursor::new(&exr), false)
        .expect("an EXR file");
    let attrs = &meta.headers[0].own_attributes;
    assert_eq!(
        attrs.owner.as_ref().map(|t| t.to_string()).as_deref(),
        Some("tls")
    );
    assert!(
        attrs.world_to_camera.is_some(),
        "no camera in the worker's EXR"
    );
    worker.shutdown().await;
    worker.close().await;
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn verify_full_checks_the_certificate_against_the_root_given() {
    if tls_server().await.is_none() {
        return;
    }
    let root = match std::env::var("SUNFARM_TEST_POSTGRES_ROOT_CERT") {
        Ok(path) => path,
        Err(_) => match show("ssl_cert_file").await {
            Some(path) if std::fs::metadata(&path).is_ok() => path,
            _ => {
                skip_or_fail(
                    "no root certificate for verify-full: set SUNFARM_TEST_POSTGRES_ROOT_CERT",
                );
                return;
            }
        },
    };
    let db = TempDatabase::create().await.unwrap();
    // The certificate names `localhost` (Debian's snakeoil one, or the one
    // `.ci/run` makes), so connect by that name.
    let app = format!("sunfarm-verify-{}", std::process::id());
    let url = with_params(
        db.url(),
        Some("localhost"),
        &[
            ("sslmode", "verify-full"),
            ("sslrootcert", &root),
            ("application_name", &app),
        ],
    );
    let store = Store::connect(&url)
        .await
        .unwrap_or_else(|e| panic!("verify-full with root {root}: {e}"));
    store.ping().await.unwrap();
    let (tls, all) = connections_of(&app).await;
    assert!(all > 0 && tls == all, "{all} connections, {tls} over TLS");
    store.close().await;

    // Without the root certificate (only the public web roots) the server's
    // certificate is refused: verification is not a formality.
    let unverified = with_params(db.url(), Some("localhost"), &[("sslmode", "verify-full")]);
    let Err(err) = Store::connect(&unverified).await else {
        panic!("verify-full without the server's root certificate connected");
    };
    let message = err.to_string();
    assert!(message.contains("certificate"), "{message}");
}
