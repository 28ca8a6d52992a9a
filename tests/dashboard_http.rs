//! The dashboard's routes over HTTP (no browser): served without a token,
//! with the right types and a same-origin Content-Security-Policy, and
//! self-contained (nothing loaded from another host).
use crate::common;

use common::*;
use sunfarm::api::ApiConfig;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn dashboard_files_are_public_typed_and_self_contained() {
    let server = TestServer::start_with(
        |_| {},
        ApiConfig {
            token: Some("secret".into()),
            ..ApiConfig::default()
        },
    )
    .await;
    let anon = reqwest::Client::new();
    let mut bodies = Vec::new();
    for (path, kind) in [
        ("/", "text/html"),
        ("/dashboard/app.js", "text/javascript"),
        ("/dashboard/app.css", "text/css"),
        ("/dashboard/control.js", "text/javascript"),
    ] {
        let r = anon.get(server.url(path)).send().await.unwrap();
        assert_eq!(r.status(), 200, "{path}");
        let headers = r.headers().clone();
        assert!(
            headers["content-type"].to_str().unwrap().starts_with(kind),
            "{path}: {:?}",
            headers["content-type"]
        );
        let csp = headers["content-security-policy"].to_str().unwrap();
        assert!(csp.contains("default-src 'none'"), "{csp}");
        assert!(csp.contains("script-src 'self'"), "{csp}");
        assert_eq!(headers["x-content-type-options"], "nosniff");
        bodies.push(r.text().await.unwrap());
    }
    // The page loads exactly its two files, and names no other host.
    let html = &bodies[0];
    assert!(html.contains(r#"src="/dashboard/app.js""#));
    assert!(html.contains(r#"href="/dashboard/app.css""#));
    for body in &bodies {
        assert!(!body.contains("http://") && !body.contains("https://"));
        assert!(
            !body.contains("innerHTML"),
            "untrusted text goes in as textContent"
        );
    }
    // Every form control has a label.
    for id in [
        "token",
        "scene-input",
        "asset-input",
        "folder-input",
        "job-name-input",
        "priority-input",
        "status-filter",
        "job-priority",
    ] {
        assert!(
            html.contains(&format!(r#"for="{id}""#)),
            "no label for #{id}"
        );
    }
    // Unknown files: the API's JSON 404; the data routes still need the token.
    let r = anon
        .get(server.url("/dashboard/nope.js"))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 404);
    let e: serde_json::Value = r.json().await.unwrap();
    assert_eq!(e["error"]["code"], "not_found");
    let r = anon.get(server.url("/v1/jobs")).send().await.unwrap();
    assert_eq!(r.status(), 401);
    server.stop().await;
}
