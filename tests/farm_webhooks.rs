//! Webhooks against a local receiver over real HTTP: one per final status,
//! signed, retried after a refusal; and the `notify_url` checks.
use crate::common;

use common::*;
use serde_json::Value;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use sunfarm::api::webhooks::{signature, WebhookPolicy};
use sunfarm::api::ApiConfig;

const SECRET: &str = "hook-secret";

/// One request the receiver got.
#[derive(Clone, Debug)]
struct Got {
    event: String,
    delivery: String,
    signature: String,
    body: Vec<u8>,
    /// What the receiver answered.
    answered: u16,
}

/// A webhook receiver on port 0 that refuses the first `refuse` requests
/// with 500.
struct Receiver {
    url: String,
    got: Arc<Mutex<Vec<Got>>>,
}

async fn receiver(refuse: usize) -> Receiver {
    use axum::http::HeaderMap;
    let got: Arc<Mutex<Vec<Got>>> = Arc::default();
    let seen = got.clone();
    let app = axum::Router::new().route(
        "/hook",
        axum::routing::post(move |headers: HeaderMap, body: axum::body::Bytes| {
            let seen = seen.clone();
            async move {
                let mut list = seen.lock().unwrap();
                let answered = if list.len() < refuse { 500 } else { 200 };
                let header = |k: &str| {
                    headers
                        .get(k)
                        .and_then(|v| v.to_str().ok())
                        .unwrap_or("")
                        .to_string()
                };
                list.push(Got {
                    event: header("x-sunfarm-event"),
                    delivery: header("x-sunfarm-delivery"),
                    signature: header("x-sunfarm-signature"),
                    body: body.to_vec(),
                    answered,
                });
                axum::http::StatusCode::from_u16(answered).unwrap()
            }
        }),
    );
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let url = format!("http://{}/hook", listener.local_addr().unwrap());
    tokio::spawn(async move { axum::serve(listener, app).await.unwrap() });
    Receiver { url, got }
}

impl Receiver {
    fn accepted(&self) -> Vec<Got> {
        self.got
            .lock()
            .unwrap()
            .iter()
            .filter(|g| g.answered == 200)
            .cloned()
            .collect()
    }

    /// Waits until `n` webhooks were accepted.
    async fn wait_accepted(&self, n: usize) -> Vec<Got> {
        let deadline = Instant::now() + Duration::from_secs(60);
        loop {
            let got = self.accepted();
            if got.len() >= n {
                return got;
            }
            assert!(Instant::now() < deadline, "only {got:?}");
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    }
}

async fn hooked_server() -> TestServer {
    TestServer::start_with(
        |f| f.threads = 1,
        ApiConfig {
            webhooks: WebhookPolicy {
                allow_hosts: vec!["127.0.0.1".into()],
                secret: Some(SECRET.into()),
            },
            ..ApiConfig::default()
        },
    )
    .await
}

fn query_for(url: &str) -> String {
    let encoded: String = url
        .bytes()
        .map(|b| {
            if b.is_ascii_alphanumeric() {
                (b as char).to_string()
            } else {
                format!("%{b:02X}")
            }
        })
        .collect();
    format!("?notify_url={encoded}")
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_webhook_arrives_once_per_final_status_signed() {
    // The first try is refused: the webhook comes again.
    let hook = receiver(1).await;
    let server = hooked_server().await;
    let job = server.submit_ok(&tiny_scene(), &query_for(&hook.url)).await;
    let id = job["id"].as_str().unwrap().to_string();
    assert_eq!(job["notify_url"], hook.url.as_str());
    server.wait_status(&id, "completed").await;
    let got = hook.wait_accepted(1).await;
    let g = &got[0];
    assert_eq!(g.event, "job.completed");
    assert_eq!(g.delivery, format!("{id}:completed"));
    assert_eq!(
        g.signature,
        format!("sha256={}", signature(SECRET, &g.body))
    );
    let body: Value = serde_json::from_slice(&g.body).unwrap();
    assert_eq!(
        (body["id"].as_str(), body["status"].as_str()),
        (Some(id.as_str()), Some("completed"))
    );
    assert_eq!(
        hook.got.lock().unwrap()[0].answered,
        500,
        "the refusal came first"
    );

    // A canceled job (multipart field): one webhook for `canceled`.
    let form = reqwest::multipart::Form::new()
        .part(
            "scene",
            reqwest::multipart::Part::text(slow_scene(256, 192)).file_name("slow.sc"),
        )
        .text("notify_url", hook.url.clone());
    let r = server
        .req(reqwest::Method::POST, "/v1/jobs")
        .multipart(form)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 201);
    let slow: Value = r.json().await.unwrap();
    let slow_id = slow["id"].as_str().unwrap().to_string();
    let r = server
        .req(reqwest::Method::POST, &format!("/v1/jobs/{slow_id}/cancel"))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200);
    let got = hook.wait_accepted(2).await;
    assert_eq!(got[1].event, "job.canceled");
    assert_eq!(
        got[1].signature,
        format!("sha256={}", signature(SECRET, &got[1].body))
    );
    // A job without notify_url sends nothing.
    let plain = server.submit_ok(&tiny_scene(), "").await;
    server
        .wait_status(plain["id"].as_str().unwrap(), "completed")
        .await;
    // Past several sweeps (every 5 s), still exactly one each.
    tokio::time::sleep(Duration::from_secs(11)).await;
    let got = hook.accepted();
    let deliveries: Vec<&str> = got.iter().map(|g| g.delivery.as_str()).collect();
    assert_eq!(
        deliveries,
        [format!("{id}:completed"), format!("{slow_id}:canceled")],
        "{got:?}"
    );
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn notify_urls_are_checked_against_the_policy() {
    let server = hooked_server().await;
    for (url, status) in [
        ("ftp://127.0.0.1/x", 400),
        ("file:///etc/passwd", 400),
        ("not a url", 400),
        ("http://user:pw@127.0.0.1/x", 400),
        ("http://169.254.169.254/latest/meta-data", 422),
        ("http://localhost/x", 422),
    ] {
        let r = server.submit_raw(&tiny_scene(), &query_for(url)).await;
        assert_eq!(r.status(), status, "{url}");
    }
    let long = format!("http://127.0.0.1/{}", "a".repeat(3000));
    assert_eq!(
        server
            .submit_raw(&tiny_scene(), &query_for(&long))
            .await
            .status(),
        422
    );
    assert!(server.get_json("/v1/jobs").await["jobs"]
        .as_array()
        .unwrap()
        .is_empty());
    server.stop().await;

    // Without --webhook-allow-hosts no notify_url is taken.
    let closed = TestServer::start().await;
    let r = closed
        .submit_raw(&tiny_scene(), &query_for("http://127.0.0.1/hook"))
        .await;
    assert_eq!(r.status(), 422);
    closed.stop().await;
}
