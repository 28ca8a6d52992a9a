//! HTTP hardening against a real server (port 0): slow or stalled clients,
//! upload limits, cheap previews, ranges, auth details, the Origin check and
//! error messages without server paths (issue 13, items 5, 7, 8 and 10).
use crate::common;

use common::*;
use reqwest::Method;
use serde_json::Value;
use std::time::{Duration, Instant};
use sunfarm::api::ApiConfig;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;

fn short_timeouts() -> ApiConfig {
    ApiConfig {
        header_timeout: Duration::from_secs(1),
        body_idle_timeout: Duration::from_secs(1),
        ..ApiConfig::default()
    }
}

fn addr(server: &TestServer) -> String {
    server.base.trim_start_matches("http://").to_string()
}

/// Job folders under the data folder.
fn job_folders(server: &TestServer) -> usize {
    std::fs::read_dir(server.data_dir().join("jobs"))
        .map(|d| d.count())
        .unwrap_or(0)
}

/// Waits until the server closes `stream` (EOF or reset); the time it took.
async fn closed_within(stream: &mut TcpStream, limit: Duration) -> Option<Duration> {
    let start = Instant::now();
    let mut buf = [0u8; 4096];
    loop {
        match tokio::time::timeout_at((start + limit).into(), stream.read(&mut buf)).await {
            Err(_) => return None,
            Ok(Ok(0)) | Ok(Err(_)) => return Some(start.elapsed()),
            // A 408 answer before the close is fine.
            Ok(Ok(_)) => continue,
        }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn slowloris_and_idle_connections_are_closed_within_the_header_timeout() {
    let server = TestServer::start_with(|_| {}, short_timeouts()).await;
    let mut socks = Vec::new();
    for i in 0..150 {
        let mut s = TcpStream::connect(addr(&server)).await.unwrap();
        if i % 3 != 0 {
            // A partial request head, never finished.
            s.write_all(b"GET /healthz HTTP/1.1\r\nHost: x\r\nX-Slow: ")
                .await
                .unwrap();
        }
        socks.push(s);
    }
    assert_eq!(server.healthz().await, 200, "server answers meanwhile");
    for s in &mut socks {
        let took = closed_within(s, Duration::from_secs(15)).await;
        assert!(
            took.is_some(),
            "a slow connection was still open after 15 s"
        );
    }
    // A keep-alive connection left idle after a response closes too.
    let mut s = TcpStream::connect(addr(&server)).await.unwrap();
    s.write_all(b"GET /healthz HTTP/1.1\r\nHost: x\r\n\r\n")
        .await
        .unwrap();
    let mut buf = [0u8; 1024];
    let n = s.read(&mut buf).await.unwrap();
    assert!(String::from_utf8_lossy(&buf[..n]).starts_with("HTTP/1.1 200"));
    assert!(closed_within(&mut s, Duration::from_secs(15))
        .await
        .is_some());
    assert_eq!(server.healthz().await, 200);
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn connections_over_the_cap_wait_instead_of_failing() {
    let api = ApiConfig {
        max_connections: 4,
        header_timeout: Duration::from_secs(2),
        ..ApiConfig::default()
    };
    let server = TestServer::start_with(|_| {}, api).await;
    let mut idle = Vec::new();
    for _ in 0..4 {
        idle.push(TcpStream::connect(addr(&server)).await.unwrap());
    }
    tokio::time::sleep(Duration::from_millis(200)).await;
    // All four permits are held by silent sockets: a new client is served
    // once the header timeout frees one, not refused.
    let client = reqwest::Client::builder()
        .pool_max_idle_per_host(0)
        .build()
        .unwrap();
    let start = Instant::now();
    let r = client.get(server.url("/healthz")).send().await.unwrap();
    assert_eq!(r.status(), 200);
    let waited = start.elapsed();
    assert!(
        waited >= Duration::from_millis(500),
        "served at once ({waited:?}): no cap"
    );
    drop(idle);
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_stalled_body_is_aborted_and_its_job_folder_removed() {
    let server = TestServer::start_with(|_| {}, short_timeouts()).await;
    for (content_type, start) in [
        ("text/plain", "image { resolution 64 48 }\n".to_string()),
        (
            "multipart/form-data; boundary=XyZ",
            "--XyZ\r\nContent-Disposition: form-data; name=\"scene\"; filename=\"a.sc\"\r\n\r\nimage {".to_string(),
        ),
    ] {
        let mut s = TcpStream::connect(addr(&server)).await.unwrap();
        let head = format!(
            "POST /v1/jobs HTTP/1.1\r\nHost: x\r\nContent-Type: {content_type}\r\nContent-Length: 100000\r\n\r\n{start}"
        );
        s.write_all(head.as_bytes()).await.unwrap();
        // The folder exists while the upload is under way...
        let deadline = Instant::now() + Duration::from_secs(5);
        while job_folders(&server) == 0 && Instant::now() < deadline {
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
        assert_eq!(job_folders(&server), 1, "upload started ({content_type})");
        // ...and is gone once the stalled body is given up.
        let mut answer = Vec::new();
        let read = tokio::time::timeout(Duration::from_secs(15), s.read_to_end(&mut answer)).await;
        assert!(read.is_ok(), "stalled body still open after 15 s ({content_type})");
        let answer = String::from_utf8_lossy(&answer);
        assert!(answer.starts_with("HTTP/1.1 408"), "{content_type}: {answer}");
        assert_eq!(job_folders(&server), 0, "job folder left behind ({content_type})");
    }
    server.stop().await;
}

fn form(parts: &[(&str, &str, &[u8])]) -> reqwest::multipart::Form {
    let mut form = reqwest::multipart::Form::new();
    for (name, file, data) in parts {
        let part = reqwest::multipart::Part::bytes(data.to_vec()).file_name(file.to_string());
        form = form.part(name.to_string(), part);
    }
    form
}

async fn post_form(server: &TestServer, form: reqwest::multipart::Form) -> (u16, Value) {
    let r = server
        .req(Method::POST, "/v1/jobs")
        .multipart(form)
        .send()
        .await
        .unwrap();
    let status = r.status().as_u16();
    (status, r.json().await.unwrap_or(Value::Null))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn upload_part_count_depth_folder_and_clash_limits() {
    let api = ApiConfig {
        max_upload_parts: 20,
        max_upload_folders: 8,
        ..ApiConfig::default()
    };
    let server = TestServer::start_with(|f| f.threads = 0, api).await;
    let scene = tiny_scene();
    let scene = scene.as_bytes();

    // Part count.
    let mut parts: Vec<(&str, String, &[u8])> = vec![("scene", "a.sc".into(), scene)];
    for i in 0..20 {
        parts.push(("asset", format!("f{i}.bin"), b"x"));
    }
    let refs: Vec<(&str, &str, &[u8])> =
        parts.iter().map(|(a, b, c)| (*a, b.as_str(), *c)).collect();
    let (status, body) = post_form(&server, form(&refs)).await;
    assert_eq!(status, 413, "{body}");
    assert!(
        body["error"]["message"].as_str().unwrap().contains("parts"),
        "{body}"
    );

    // Folders: 4,000-part deep trees are refused after a few folders.
    let mut parts: Vec<(&str, String, &[u8])> = vec![("scene", "a.sc".into(), scene)];
    for i in 0..10 {
        parts.push(("asset", format!("d{i}/e/f/g/h"), b"x"));
    }
    let refs: Vec<(&str, &str, &[u8])> =
        parts.iter().map(|(a, b, c)| (*a, b.as_str(), *c)).collect();
    let (status, body) = post_form(&server, form(&refs)).await;
    assert_eq!(status, 413, "{body}");
    assert!(
        body["error"]["message"]
            .as_str()
            .unwrap()
            .contains("folders"),
        "{body}"
    );

    // Depth.
    let deep = vec!["d"; 17].join("/");
    let (status, body) = post_form(
        &server,
        form(&[("scene", "a.sc", scene), ("asset", &deep, b"x")]),
    )
    .await;
    assert_eq!(status, 400, "{body}");
    assert!(
        body["error"]["message"]
            .as_str()
            .unwrap()
            .contains("components"),
        "{body}"
    );
    let ok = ["d"; 3].join("/");
    let (status, body) = post_form(
        &server,
        form(&[("scene", "a.sc", scene), ("asset", &ok, b"x")]),
    )
    .await;
    assert_eq!(status, 201, "{body}");

    // File/folder clashes, both orders: 400 naming both paths.
    for (first, second) in [("tex", "tex/t.png"), ("tex/t.png", "tex")] {
        let (status, body) = post_form(
            &server,
            form(&[
                ("scene", "a.sc", scene),
                ("asset", first, b"x"),
                ("asset", second, b"y"),
            ]),
        )
        .await;
        assert_eq!(status, 400, "{first} then {second}: {body}");
        let message = body["error"]["message"].as_str().unwrap();
        assert!(
            message.contains("\"tex\"") && message.contains("\"tex/t.png\""),
            "{message}"
        );
    }
    // The scene's own name as a folder.
    let (status, _) = post_form(
        &server,
        form(&[("scene", "a.sc", scene), ("asset", "a.sc/x", b"x")]),
    )
    .await;
    assert_eq!(status, 400);
    // Only the accepted job left a folder.
    assert_eq!(job_folders(&server), 1);
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn huge_or_odd_text_fields_are_refused() {
    let server = TestServer::start_with(|f| f.threads = 0, ApiConfig::default()).await;
    let big = "n".repeat(20 << 20);
    let form = reqwest::multipart::Form::new().text("name", big).part(
        "scene",
        reqwest::multipart::Part::text(tiny_scene()).file_name("a.sc"),
    );
    let start = Instant::now();
    // The server answers 422 as soon as the name is too long, and reads the
    // rest of the body first, so the client sees the answer, not a reset.
    let r = server
        .req(Method::POST, "/v1/jobs")
        .multipart(form)
        .send()
        .await
        .expect("the 422 arrives while the client is still sending");
    assert_eq!(r.status(), 422);
    let body: Value = r.json().await.unwrap();
    assert!(body.to_string().len() < 1000, "the name is not echoed back");
    assert!(start.elapsed() < Duration::from_secs(20));
    assert_eq!(server.healthz().await, 200);
    // 257 characters via the query, and a control character.
    let r = server
        .submit_raw(&tiny_scene(), &format!("?name={}", "x".repeat(257)))
        .await;
    assert_eq!(r.status(), 422);
    let r = server.submit_raw(&tiny_scene(), "?name=a%0Ab").await;
    assert_eq!(r.status(), 422);
    let form = reqwest::multipart::Form::new()
        .text("priority", "1".repeat(100))
        .part(
            "scene",
            reqwest::multipart::Part::text(tiny_scene()).file_name("a.sc"),
        );
    assert_eq!(post_form(&server, form).await.0, 422);
    // 256 characters are fine.
    let job = server
        .submit_ok(&tiny_scene(), &format!("?name={}", "é".repeat(256)))
        .await;
    assert_eq!(job["name"].as_str().unwrap().chars().count(), 256);
    let list: Value = server.get_json("/v1/jobs").await;
    assert_eq!(list["jobs"].as_array().unwrap().len(), 1);
    assert_eq!(job_folders(&server), 1);
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn preview_of_a_large_queued_job_is_small_and_head_does_no_work() {
    // No render threads: the 8192x8192 job stays queued.
    let server = TestServer::start_with(|f| f.threads = 0, ApiConfig::default()).await;
    let job = server
        .submit_ok(
            &scene_with_floor(8192, 8192, (0, 0), "diff 0.5 0.5 0.5"),
            "",
        )
        .await;
    let id = job["id"].as_str().unwrap();
    let path = format!("/v1/jobs/{id}/preview.png");
    let start = Instant::now();
    let mut requests = Vec::new();
    for _ in 0..8 {
        let r = server.req(Method::GET, &path);
        requests.push(tokio::spawn(async move {
            r.send().await.unwrap().bytes().await.unwrap()
        }));
    }
    for r in requests {
        let png = image::load_from_memory(&r.await.unwrap()).unwrap();
        assert_eq!((png.width(), png.height()), (1024, 1024));
    }
    // The old code took about 30 s for these eight (a full film each).
    assert!(
        start.elapsed() < Duration::from_secs(10),
        "{:?}",
        start.elapsed()
    );

    let start = Instant::now();
    let r = server
        .req(Method::HEAD, &format!("{path}?full=true"))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200);
    assert_eq!(r.headers()["content-type"], "image/png");
    assert_eq!(r.headers()["x-preview-size"], "8192x8192");
    assert!(r.headers().get("content-length").is_none_or(|l| l == "0"));
    assert!(start.elapsed() < Duration::from_secs(2));
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn image_downloads_honour_single_ranges() {
    let server = TestServer::start().await;
    let job = server.submit_ok(&tiny_scene(), "").await;
    let id = job["id"].as_str().unwrap();
    server.wait_status(id, "completed").await;
    for file in ["image.exr", "image.png"] {
        let path = format!("/v1/jobs/{id}/{file}");
        let (status, whole) = server.get_bytes(&path).await;
        assert_eq!(status, 200);
        let len = whole.len();
        let get = |range: String| {
            let r = server.req(Method::GET, &path).header("range", range);
            async move { r.send().await.unwrap() }
        };
        let r = get("bytes=0-9".into()).await;
        assert_eq!(r.status(), 206);
        assert_eq!(
            r.headers()["content-range"],
            format!("bytes 0-9/{len}").as_str()
        );
        assert_eq!(&r.bytes().await.unwrap()[..], &whole[..10]);
        let r = get("bytes=-7".into()).await;
        assert_eq!(r.status(), 206);
        assert_eq!(&r.bytes().await.unwrap()[..], &whole[len - 7..]);
        let r = get(format!("bytes={}-", len - 3)).await;
        assert_eq!(&r.bytes().await.unwrap()[..], &whole[len - 3..]);
        let r = get(format!("bytes={len}-")).await;
        assert_eq!(r.status(), 416);
        assert_eq!(
            r.headers()["content-range"],
            format!("bytes */{len}").as_str()
        );
        // Several ranges: the whole file.
        let r = get("bytes=0-1,4-5".into()).await;
        assert_eq!(r.status(), 200);
        let r = server.req(Method::HEAD, &path).send().await.unwrap();
        assert_eq!(r.status(), 200);
        assert_eq!(r.headers()["content-length"], len.to_string().as_str());
        assert_eq!(r.headers()["accept-ranges"], "bytes");
    }
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bearer_scheme_is_case_insensitive() {
    let api = ApiConfig {
        token: Some("s3cret".into()),
        ..ApiConfig::default()
    };
    let server = TestServer::start_with(|_| {}, api).await;
    for (header, want) in [
        ("Bearer s3cret", 200),
        ("bearer s3cret", 200),
        ("BEARER  s3cret", 200),
        ("bearer wrong", 401),
        ("Basic s3cret", 401),
        ("bearers3cret", 401),
    ] {
        let r = server
            .client
            .get(server.url("/v1/jobs"))
            .header("authorization", header)
            .send()
            .await
            .unwrap();
        assert_eq!(r.status().as_u16(), want, "{header:?}");
    }
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn cross_origin_writes_are_refused() {
    let api = ApiConfig {
        allowed_origins: vec!["https://farm.example".into()],
        ..ApiConfig::default()
    };
    let server = TestServer::start_with(|f| f.threads = 0, api).await;
    let submit = |origin: Option<String>| {
        let mut r = server
            .client
            .post(server.url("/v1/jobs"))
            .header("content-type", "text/plain")
            .body(tiny_scene());
        if let Some(o) = origin {
            r = r.header("origin", o);
        }
        async move { r.send().await.unwrap().status().as_u16() }
    };
    assert_eq!(submit(Some("http://evil.example".into())).await, 403);
    assert_eq!(submit(Some("null".into())).await, 403);
    assert_eq!(job_folders(&server), 0);
    assert_eq!(submit(Some(server.base.clone())).await, 201, "same origin");
    assert_eq!(
        submit(Some("https://farm.example".into())).await,
        201,
        "allowed"
    );
    assert_eq!(submit(None).await, 201, "no Origin (curl)");
    let list: Value = server
        .req(Method::GET, "/v1/jobs")
        .header("origin", "http://evil.example")
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    let id = list["jobs"][0]["id"].as_str().unwrap().to_string();
    let r = server
        .client
        .delete(server.url(&format!("/v1/jobs/{id}")))
        .header("origin", "http://evil.example")
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 403);
    let r = server
        .client
        .patch(server.url(&format!("/v1/jobs/{id}")))
        .header("origin", "http://localhost:1")
        .body("{\"priority\": 3}")
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 403);
    assert_eq!(server.job(&id).await["priority"], 50);
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn error_messages_name_no_server_paths() {
    let server = TestServer::start().await;
    let data = server.data_dir();
    let data = data.to_str().unwrap();
    // The texture does not decode: the scene is accepted (it parses) and
    // its job fails when the render process builds it.
    let scene = scene_with_floor(64, 48, (0, 0), "texture tex/t.png");
    let (status, body) = post_form(
        &server,
        form(&[
            ("scene", "a.sc", scene.as_bytes()),
            ("asset", "tex/t.png", b"not a png"),
        ]),
    )
    .await;
    assert_eq!(status, 201, "{body}");
    let id = body["id"].as_str().unwrap();
    let failed = server
        .wait_job(id, Duration::from_secs(60), |j| j["status"] == "failed")
        .await;
    let text = failed["error"].as_str().unwrap().to_string();
    assert!(!text.contains(data) && !text.contains("/jobs/"), "{text}");
    assert!(text.contains("tex/t.png"), "{text}");

    // A completed job whose image vanished from disk: a server error, still
    // without the path.
    let server2 = TestServer::start().await;
    let job = server2.submit_ok(&tiny_scene(), "").await;
    let id = job["id"].as_str().unwrap();
    server2.wait_status(id, "completed").await;
    std::fs::remove_file(server2.data_dir().join("jobs").join(id).join("image.exr")).unwrap();
    let r = server2
        .req(Method::GET, &format!("/v1/jobs/{id}/image.exr"))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 500);
    let text = r.text().await.unwrap();
    assert!(
        !text.contains(server2.data_dir().to_str().unwrap()),
        "{text}"
    );
    assert!(text.contains("image.exr"), "{text}");
    server2.stop().await;
    server.stop().await;
}

/// A scene whose check takes a while: an inline mesh of `n` × `n` quads.
fn big_mesh_scene(n: usize) -> String {
    let mut s = tiny_scene();
    s.push_str(&format!(
        "object {{\n  shader red\n  type generic-mesh\n  name big\n  points {}\n",
        (n + 1) * (n + 1)
    ));
    for y in 0..=n {
        for x in 0..=n {
            s.push_str(&format!(
                "    {} {} 3\n",
                x as f32 / n as f32,
                y as f32 / n as f32
            ));
        }
    }
    s.push_str(&format!("  triangles {}\n", 2 * n * n));
    for y in 0..n {
        for x in 0..n {
            let a = y * (n + 1) + x;
            let (b, c, d) = (a + 1, a + n + 1, a + n + 2);
            s.push_str(&format!("    {a} {b} {c}\n    {b} {d} {c}\n"));
        }
    }
    s.push_str("  normals none\n  uvs none\n}\n");
    s
}

/// Waits (up to 20 s) until the metric reads `value`.
async fn wait_metric(server: &TestServer, name: &str, value: f64) {
    let deadline = Instant::now() + Duration::from_secs(20);
    loop {
        let now = server.metric(name).await;
        if now == value {
            return;
        }
        assert!(Instant::now() < deadline, "{name} is {now}, not {value}");
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_client_that_hangs_up_stops_its_submission_check() {
    // One submit thread, busy with a heavy scene; a second submission
    // waits behind it and its client hangs up. Its check never runs and no
    // job or folder is left.
    let server = TestServer::start_with(
        |f| {
            f.threads = 0;
            f.submit_threads = 1;
        },
        ApiConfig::default(),
    )
    .await;
    // About 55 MB: its parse takes most of a second.
    let heavy = big_mesh_scene(1000);
    let started = Instant::now();
    let first = {
        let req = server
            .req(Method::POST, "/v1/jobs")
            .header("Content-Type", "text/plain")
            .body(heavy);
        tokio::spawn(async move { req.send().await.unwrap().status().as_u16() })
    };
    // Once it is being checked, a second submission queues behind it.
    wait_metric(&server, "sunfarm_submissions_checking", 1.0).await;
    let scene = tiny_scene();
    let mut s = TcpStream::connect(addr(&server)).await.unwrap();
    let head = format!(
        "POST /v1/jobs HTTP/1.1\r\nHost: x\r\nContent-Type: text/plain\r\nContent-Length: {}\r\n\r\n",
        scene.len()
    );
    s.write_all(head.as_bytes()).await.unwrap();
    s.write_all(scene.as_bytes()).await.unwrap();
    wait_metric(&server, "sunfarm_submissions_checking", 2.0).await;
    drop(s);
    assert_eq!(first.await.unwrap(), 201);
    let heavy_took = started.elapsed();
    wait_metric(&server, "sunfarm_submissions_abandoned_total", 1.0).await;
    wait_metric(&server, "sunfarm_submissions_checking", 0.0).await;
    eprintln!("heavy check took {heavy_took:?}");
    let jobs: Value = server.get_json("/v1/jobs").await;
    assert_eq!(jobs["jobs"].as_array().unwrap().len(), 1, "{jobs}");
    assert_eq!(
        job_folders(&server),
        1,
        "the abandoned upload's folder is gone"
    );
    server.stop().await;
}
