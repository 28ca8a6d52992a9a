//! Roles × routes over real HTTP: one table ([`TABLE`]) gives, for every
//! route of the router, the status each kind of caller gets. A route added
//! to the router without a row here fails `every_route_has_a_row`. Also the
//! audit log of those requests.
use crate::common;

use common::users::{api_with_users, token_of, write_users};
use common::{tiny_scene, TestServer};
use reqwest::Method;
use serde_json::Value;
use std::collections::BTreeSet;

/// The callers of each column, in order.
#[derive(Clone, Copy, Debug)]
enum Who {
    Admin,
    /// alice, on alice's job.
    Owner,
    /// bob (another submitter), on alice's job.
    Other,
    Viewer,
    Worker,
    NoToken,
    WrongToken,
}

const COLUMNS: [Who; 7] = [
    Who::Admin,
    Who::Owner,
    Who::Other,
    Who::Viewer,
    Who::Worker,
    Who::NoToken,
    Who::WrongToken,
];

/// (method, route, [admin, owner, other, viewer, worker, no token, wrong
/// token]). The job is alice's, queued (the server renders nothing), a
/// single image: its image and frame routes answer 409 to those who may
/// see it. `{n}` is frame 1.
const TABLE: &[(&str, &str, [u16; 7])] = &[
    ("POST", "/v1/jobs", [201, 201, 201, 403, 403, 401, 401]),
    ("GET", "/v1/jobs", [200, 200, 200, 200, 403, 401, 401]),
    ("GET", "/v1/jobs/{id}", [200, 200, 404, 200, 403, 401, 401]),
    (
        "PATCH",
        "/v1/jobs/{id}",
        [200, 200, 404, 403, 403, 401, 401],
    ),
    (
        "DELETE",
        "/v1/jobs/{id}",
        [204, 204, 404, 403, 403, 401, 401],
    ),
    (
        "POST",
        "/v1/jobs/{id}/cancel",
        [200, 200, 404, 403, 403, 401, 401],
    ),
    (
        "GET",
        "/v1/jobs/{id}/events",
        [200, 200, 404, 200, 403, 401, 401],
    ),
    (
        "GET",
        "/v1/jobs/{id}/image.exr",
        [409, 409, 404, 409, 403, 401, 401],
    ),
    (
        "GET",
        "/v1/jobs/{id}/image.png",
        [409, 409, 404, 409, 403, 401, 401],
    ),
    (
        "GET",
        "/v1/jobs/{id}/frames",
        [409, 409, 404, 409, 403, 401, 401],
    ),
    (
        "GET",
        "/v1/jobs/{id}/images.tar",
        [409, 409, 404, 409, 403, 401, 401],
    ),
    (
        "GET",
        "/v1/jobs/{id}/frames/{n}",
        [409, 409, 404, 409, 403, 401, 401],
    ),
    (
        "GET",
        "/v1/jobs/{id}/frames/{n}/image.exr",
        [409, 409, 404, 409, 403, 401, 401],
    ),
    (
        "GET",
        "/v1/jobs/{id}/frames/{n}/image.png",
        [409, 409, 404, 409, 403, 401, 401],
    ),
    (
        "GET",
        "/v1/jobs/{id}/frames/{n}/preview.png",
        [409, 409, 404, 409, 403, 401, 401],
    ),
    (
        "GET",
        "/v1/jobs/{id}/preview.png",
        [200, 200, 404, 200, 403, 401, 401],
    ),
    // Job control (the job is queued: resume and requeue do not apply).
    (
        "POST",
        "/v1/jobs/{id}/pause",
        [200, 200, 404, 403, 403, 401, 401],
    ),
    (
        "POST",
        "/v1/jobs/{id}/resume",
        [409, 409, 404, 403, 403, 401, 401],
    ),
    (
        "POST",
        "/v1/jobs/{id}/requeue",
        [409, 409, 404, 403, 403, 401, 401],
    ),
    (
        "GET",
        "/v1/jobs/{id}/buckets",
        [200, 200, 404, 200, 403, 401, 401],
    ),
    (
        "POST",
        "/v1/jobs/check",
        [200, 200, 200, 403, 403, 401, 401],
    ),
    // Bulk delete without `status`: 400 for the admin, the only one allowed.
    ("DELETE", "/v1/jobs", [400, 403, 403, 403, 403, 401, 401]),
    // Blobs: `{sha256}` is not a SHA-256, so those allowed get 400.
    (
        "HEAD",
        "/v1/blobs/{sha256}",
        [400, 400, 400, 403, 403, 401, 401],
    ),
    (
        "PUT",
        "/v1/blobs/{sha256}",
        [400, 400, 400, 403, 403, 401, 401],
    ),
    // Workers: `{id}` is the job's id, so no such worker (404) for the admin.
    ("GET", "/v1/workers", [200, 403, 403, 200, 403, 401, 401]),
    (
        "DELETE",
        "/v1/workers/{id}",
        [404, 403, 403, 403, 403, 401, 401],
    ),
    (
        "POST",
        "/v1/workers/{id}/drain",
        [404, 403, 403, 403, 403, 401, 401],
    ),
    (
        "POST",
        "/v1/workers/{id}/undrain",
        [404, 403, 403, 403, 403, 401, 401],
    ),
    ("GET", "/v1/events", [200, 403, 403, 200, 403, 401, 401]),
    ("GET", "/v1/farm", [200, 200, 200, 200, 403, 401, 401]),
    ("GET", "/v1/me", [200, 200, 200, 200, 200, 401, 401]),
    ("GET", "/v1/audit", [200, 403, 403, 403, 403, 401, 401]),
    ("GET", "/metrics", [200, 403, 403, 200, 403, 401, 401]),
    ("GET", "/healthz", [200; 7]),
    ("GET", "/readyz", [200; 7]),
    ("GET", "/openapi.yaml", [200; 7]),
    ("GET", "/", [200; 7]),
    ("GET", "/dashboard/{file}", [200; 7]),
];

#[test]
fn every_route_has_a_row() {
    let routes: BTreeSet<(String, String)> = sunfarm::api::route_table()
        .iter()
        .map(|r| (r.method.to_string(), r.path.to_string()))
        .collect();
    let rows: BTreeSet<(String, String)> = TABLE
        .iter()
        .map(|(m, p, _)| (m.to_string(), p.to_string()))
        .collect();
    assert_eq!(TABLE.len(), rows.len(), "a route has two rows");
    let missing: Vec<_> = routes.difference(&rows).collect();
    assert!(
        missing.is_empty(),
        "routes without a row in TABLE (decide who may use them): {missing:?}"
    );
    let stale: Vec<_> = rows.difference(&routes).collect();
    assert!(
        stale.is_empty(),
        "rows for routes that do not exist: {stale:?}"
    );
}

fn header_for(who: Who) -> Option<String> {
    let token = match who {
        Who::Admin => token_of("root"),
        Who::Owner => token_of("alice"),
        Who::Other => token_of("bob"),
        Who::Viewer => token_of("vic"),
        Who::Worker => token_of("wendy"),
        Who::NoToken => return None,
        Who::WrongToken => "not-a-token",
    };
    Some(format!("Bearer {token}"))
}

async fn start() -> (TestServer, tempfile::TempDir) {
    let users_dir = tempfile::tempdir().unwrap();
    let path = write_users(users_dir.path(), "");
    // Nothing renders: jobs stay queued, so every answer is deterministic.
    let server = TestServer::start_with(|f| f.threads = 0, api_with_users(&path)).await;
    (server, users_dir)
}

async fn submit_as(server: &TestServer, who: &str) -> String {
    let r = server
        .client
        .post(server.url("/v1/jobs"))
        .bearer_auth(token_of(who))
        .header("content-type", "text/plain")
        .body(tiny_scene())
        .send()
        .await
        .unwrap();
    let status = r.status();
    let body: Value = r.json().await.unwrap();
    assert_eq!(status, 201, "{body}");
    assert_eq!(body["owner"], who);
    body["id"].as_str().unwrap().to_string()
}

fn request(
    server: &TestServer,
    method: &str,
    route: &str,
    job: &str,
    who: Who,
) -> reqwest::RequestBuilder {
    let path = route
        .replace("{id}", job)
        .replace("{n}", "1")
        .replace("{file}", "app.js");
    let method = Method::from_bytes(method.as_bytes()).unwrap();
    let mut r = server.client.request(method.clone(), server.url(&path));
    if let Some(h) = header_for(who) {
        r = r.header("authorization", h);
    }
    match (method.as_str(), route) {
        ("POST", "/v1/jobs") | ("POST", "/v1/jobs/check") => {
            r.header("content-type", "text/plain").body(tiny_scene())
        }
        ("PATCH", _) => r
            .header("content-type", "application/json")
            .body(r#"{"priority": 70}"#),
        _ => r,
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_role_on_every_route() {
    let (server, _users) = start().await;
    let shared = submit_as(&server, "alice").await;
    let mut failures = Vec::new();
    for (method, route, expected) in TABLE {
        let changes = *method != "GET";
        for (who, want) in COLUMNS.iter().zip(expected) {
            // A change gets a fresh job of alice's, so each caller finds it
            // as the table assumes (queued, not yet deleted).
            let job = if changes {
                submit_as(&server, "alice").await
            } else {
                shared.clone()
            };
            let r = request(&server, method, route, &job, *who)
                .send()
                .await
                .unwrap();
            let got = r.status().as_u16();
            if got != *want {
                // Bounded: an event stream never ends by itself.
                let body = tokio::time::timeout(std::time::Duration::from_secs(2), r.text())
                    .await
                    .ok()
                    .and_then(Result::ok)
                    .unwrap_or_default();
                failures.push(format!(
                    "{method} {route} as {who:?}: {got}, expected {want}: {body}"
                ));
                continue;
            }
            drop(r);
            // A refused change changed nothing.
            if changes && *want >= 400 && route.starts_with("/v1/jobs/") {
                let job = server
                    .client
                    .get(server.url(&format!("/v1/jobs/{job}")))
                    .bearer_auth(token_of("root"))
                    .send()
                    .await
                    .unwrap();
                assert_eq!(job.status(), 200);
                let job: Value = job.json().await.unwrap();
                assert_eq!(job["status"], "queued", "{method} {route} as {who:?}");
                assert_eq!(job["priority"], 50, "{method} {route} as {who:?}");
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    server.stop().await;
}

async fn get(server: &TestServer, who: &str, path: &str) -> (u16, Value) {
    let r = server
        .client
        .get(server.url(path))
        .bearer_auth(token_of(who))
        .send()
        .await
        .unwrap();
    let status = r.status().as_u16();
    (status, r.json().await.unwrap_or(Value::Null))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn lists_show_submitters_their_own_jobs_and_filter_by_owner() {
    let (server, _users) = start().await;
    let a = submit_as(&server, "alice").await;
    let b = submit_as(&server, "bob").await;
    let ids = |v: &Value| -> Vec<String> {
        v["jobs"]
            .as_array()
            .unwrap()
            .iter()
            .map(|j| j["id"].as_str().unwrap().to_string())
            .collect()
    };
    let (_, all) = get(&server, "vic", "/v1/jobs").await;
    assert_eq!(ids(&all), vec![b.clone(), a.clone()]);
    let (_, only_bob) = get(&server, "root", "/v1/jobs?owner=bob").await;
    assert_eq!(ids(&only_bob), vec![b.clone()]);
    let (_, alice_sees) = get(&server, "alice", "/v1/jobs").await;
    assert_eq!(ids(&alice_sees), vec![a.clone()]);
    let (_, alice_asks_bob) = get(&server, "alice", "/v1/jobs?owner=bob").await;
    assert!(ids(&alice_asks_bob).is_empty());
    let (status, _) = get(&server, "root", "/v1/jobs?owner=no%20such").await;
    assert_eq!(status, 400);
    let (status, me) = get(&server, "alice", "/v1/me").await;
    assert_eq!(status, 200);
    assert_eq!(me["user"], "alice");
    assert_eq!(me["role"], "submitter");
    assert_eq!(me["usage"]["active_jobs"], 1);
    assert!(me["usage"]["disk_mb"].as_u64().unwrap() >= 1, "{me}");
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_change_is_audited_with_who_what_and_result() {
    let (server, _users) = start().await;
    let job = submit_as(&server, "alice").await;
    let send = |method: Method, path: String, who: &'static str, body: Option<&'static str>| {
        let mut r = server
            .client
            .request(method, server.url(&path))
            .bearer_auth(token_of(who));
        if let Some(b) = body {
            r = r.header("content-type", "application/json").body(b);
        }
        r.send()
    };
    let s = |r: reqwest::Response| r.status().as_u16();
    let patch = Some(r#"{"priority": 80}"#);
    assert_eq!(
        s(
            send(Method::PATCH, format!("/v1/jobs/{job}"), "alice", patch)
                .await
                .unwrap()
        ),
        200
    );
    assert_eq!(
        s(
            send(Method::POST, format!("/v1/jobs/{job}/cancel"), "vic", None)
                .await
                .unwrap()
        ),
        403
    );
    assert_eq!(
        s(
            send(Method::POST, format!("/v1/jobs/{job}/cancel"), "bob", None)
                .await
                .unwrap()
        ),
        404
    );
    assert_eq!(
        s(send(
            Method::POST,
            format!("/v1/jobs/{job}/cancel"),
            "alice",
            None
        )
        .await
        .unwrap()),
        200
    );
    assert_eq!(
        s(
            send(Method::DELETE, format!("/v1/jobs/{job}"), "root", None)
                .await
                .unwrap()
        ),
        204
    );
    // Reads are not audited.
    let _ = get(&server, "vic", "/v1/jobs").await;

    let (status, page) = get(&server, "root", "/v1/audit").await;
    assert_eq!(status, 200);
    let entries = page["entries"].as_array().unwrap();
    let seen: Vec<(String, String, u64)> = entries
        .iter()
        .rev()
        .map(|e| {
            assert_eq!(e["job_id"], job.as_str(), "{e}");
            assert!(e["at"].as_str().unwrap().ends_with('Z'), "{e}");
            assert_eq!(e["client"], "127.0.0.1", "{e}");
            (
                e["actor"].as_str().unwrap().to_string(),
                e["action"].as_str().unwrap().to_string(),
                e["status"].as_u64().unwrap(),
            )
        })
        .collect();
    let want: Vec<(String, String, u64)> = [
        ("alice", "submit", 201),
        ("alice", "priority", 200),
        ("vic", "cancel", 403),
        ("bob", "cancel", 404),
        ("alice", "cancel", 200),
        ("root", "delete", 204),
    ]
    .iter()
    .map(|(a, b, c)| (a.to_string(), b.to_string(), *c))
    .collect();
    assert_eq!(seen, want);

    // Paged, newest first, and filtered.
    let (_, first) = get(&server, "root", "/v1/audit?limit=4").await;
    assert_eq!(first["entries"].as_array().unwrap().len(), 4);
    let cursor = first["next_cursor"].as_str().unwrap().to_string();
    let (_, second) = get(
        &server,
        "root",
        &format!("/v1/audit?limit=4&cursor={cursor}"),
    )
    .await;
    let rest = second["entries"].as_array().unwrap();
    assert_eq!(rest.len(), 2);
    assert_eq!(rest[1]["action"], "submit");
    assert!(second["next_cursor"].is_null());
    let (_, bobs) = get(&server, "root", "/v1/audit?actor=bob").await;
    assert_eq!(bobs["entries"].as_array().unwrap().len(), 1);
    let (status, _) = get(&server, "root", "/v1/audit?limit=0").await;
    assert_eq!(status, 422);
    let (status, _) = get(&server, "root", "/v1/audit?cursor=nope").await;
    assert_eq!(status, 400);
    server.stop().await;
}
