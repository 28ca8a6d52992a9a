//! The HTTP API against a real server (port 0, fresh data folder): job
//! lifecycle with uploads, results, SSE, every error status, auth, and the
//! router ↔ openapi.yaml check.
use crate::common;

use common::*;
use reqwest::Method;
use serde_json::Value;
use std::collections::BTreeSet;
use std::time::Duration;
use sunfarm::api::ApiConfig;

fn multipart_scene(scene: &str) -> reqwest::multipart::Form {
    reqwest::multipart::Form::new()
        .part(
            "scene",
            reqwest::multipart::Part::text(scene.to_string()).file_name("floor.sc"),
        )
        .part(
            "asset",
            reqwest::multipart::Part::bytes(checker_png()).file_name("tex/checker.png"),
        )
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn multipart_lifecycle_with_texture_matches_library_render() {
    let server = TestServer::start().await;
    let form = multipart_scene(&textured_scene())
        .text("name", "textured floor")
        .text("priority", "70");
    let r = server
        .req(Method::POST, "/v1/jobs")
        .multipart(form)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 201);
    let location = r.headers()["location"].to_str().unwrap().to_string();
    let job: Value = r.json().await.unwrap();
    let id = job["id"].as_str().unwrap().to_string();
    assert_eq!(location, format!("/v1/jobs/{id}"));
    assert_eq!(job["name"], "textured floor");
    assert_eq!(job["priority"], 70);
    assert_eq!(
        (job["width"].as_i64(), job["height"].as_i64()),
        (Some(64), Some(48))
    );
    assert!(job["buckets_total"].as_i64().unwrap() > 1);
    assert!(matches!(
        job["status"].as_str(),
        Some("queued" | "rendering")
    ));

    let done = server.wait_status(&id, "completed").await;
    assert_eq!(done["progress"], 1.0);
    assert_eq!(done["buckets_done"], done["buckets_total"]);
    assert!(done["stats"]["rays"].as_i64().unwrap() > 0);
    assert!(done["started_at"].is_string() && done["finished_at"].is_string());
    assert_each_bucket_rendered_once(&done);
    assert!(done["stats"].get("bucket_renders").is_none());
    let detailed: Value = server
        .req(Method::GET, &format!("/v1/jobs/{id}?buckets=true"))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    let renders = detailed["stats"]["bucket_renders"].as_array().unwrap();
    assert_eq!(
        renders.len() as i64,
        done["buckets_total"].as_i64().unwrap()
    );
    assert!(renders.iter().all(|n| n == 1));

    // The EXR equals the library render of the same files.
    let (status, exr) = server.get_bytes(&format!("/v1/jobs/{id}/image.exr")).await;
    assert_eq!(status, 200);
    let folder = write_scene_folder(&[
        ("floor.sc", textured_scene().as_bytes()),
        ("tex/checker.png", &checker_png()),
    ]);
    let (w, h, reference) = reference_render(&folder.path().join("floor.sc"));
    let (ew, eh, pixels) = decode_exr(&exr);
    assert_eq!((ew, eh), (w, h));
    assert_eq!(
        pixels, reference,
        "server EXR differs from the library render"
    );
    // The texture was really used: the floor is not uniform.
    let distinct: BTreeSet<[u32; 3]> = pixels
        .iter()
        .map(|p| [p[0].to_bits(), p[1].to_bits(), p[2].to_bits()])
        .collect();
    assert!(distinct.len() > 10);

    let (status, png) = server.get_bytes(&format!("/v1/jobs/{id}/image.png")).await;
    assert_eq!(status, 200);
    let png = image::load_from_memory(&png).unwrap();
    assert_eq!((png.width(), png.height()), (64, 48));
    let (status, preview) = server
        .get_bytes(&format!("/v1/jobs/{id}/preview.png"))
        .await;
    assert_eq!(status, 200);
    assert!(image::load_from_memory(&preview).is_ok());

    // Listed, filterable by status.
    let list: Value = server.get_json("/v1/jobs?status=completed").await;
    assert_eq!(list["jobs"][0]["id"], id.as_str());
    let none: Value = server.get_json("/v1/jobs?status=failed").await;
    assert_eq!(none["jobs"].as_array().unwrap().len(), 0);
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn exr_matches_the_sunfarm_render_command() {
    let server = TestServer::start().await;
    let job = server.submit_ok(&tiny_scene(), "?name=tiny").await;
    let id = job["id"].as_str().unwrap();
    server.wait_status(id, "completed").await;
    let (_, exr) = server.get_bytes(&format!("/v1/jobs/{id}/image.exr")).await;

    let folder = write_scene_folder(&[("tiny.sc", tiny_scene().as_bytes())]);
    let out = folder.path().join("cli.exr");
    let status = std::process::Command::new(sunfarm_bin())
        .arg("render")
        .arg(folder.path().join("tiny.sc"))
        .arg("-o")
        .arg(&out)
        .status()
        .unwrap();
    assert!(status.success(), "sunfarm render failed");
    let cli = decode_exr(&std::fs::read(&out).unwrap());
    assert_eq!(decode_exr(&exr), cli);
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sse_streams_buckets_and_ends_with_the_job() {
    let server = TestServer::start_with(|c| c.threads = 1, ApiConfig::default()).await;
    let job = server.submit_ok(&slow_scene(96, 64), "").await;
    let id = job["id"].as_str().unwrap().to_string();
    let total = job["buckets_total"].as_i64().unwrap();
    let r = server
        .req(Method::GET, &format!("/v1/jobs/{id}/events"))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200);
    assert!(r.headers()["content-type"]
        .to_str()
        .unwrap()
        .starts_with("text/event-stream"));
    let events = read_sse(r, Duration::from_secs(120)).await;
    assert_eq!(events[0].event, "status");
    let last = events.last().unwrap();
    assert_eq!(last.event, "status");
    assert_eq!(last.data["status"], "completed");
    let buckets: Vec<&SseEvent> = events.iter().filter(|e| e.event == "bucket").collect();
    let done_before = events[0].data["buckets_done"].as_i64().unwrap();
    // A bucket finishing while the stream opens may be both in the first
    // status and in an event; none is missing.
    let n = buckets.len() as i64;
    assert!(
        n >= total - done_before && n <= total,
        "{n} bucket events, {done_before} done before, {total} in all"
    );
    let mut seen = BTreeSet::new();
    for b in &buckets {
        assert!(b.data["w"].as_i64().unwrap() > 0 && b.data["h"].as_i64().unwrap() > 0);
        assert!(seen.insert(b.data["index"].as_i64().unwrap()));
    }
    let progress: Vec<f64> = buckets
        .iter()
        .map(|b| b.data["progress"].as_f64().unwrap())
        .collect();
    assert!(progress.windows(2).all(|w| w[0] < w[1]));
    assert_eq!(*progress.last().unwrap(), 1.0);

    // A finished job's stream is one status event.
    let r = server
        .req(Method::GET, &format!("/v1/jobs/{id}/events"))
        .send()
        .await
        .unwrap();
    let events = read_sse(r, Duration::from_secs(10)).await;
    assert_eq!(events.len(), 1);
    assert_eq!(events[0].data["status"], "completed");
    server.stop().await;
}

async fn error_of(r: reqwest::Response) -> (u16, Value) {
    let status = r.status().as_u16();
    let body: Value = r.json().await.unwrap();
    let e = &body["error"];
    for key in ["code", "message", "file", "line", "column"] {
        assert!(e.get(key).is_some(), "error body lacks {key}: {body}");
    }
    (status, e.clone())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_error_status_has_the_error_shape() {
    let server = TestServer::start_with(
        |c| {
            c.max_pixels = 100_000;
            c.max_samples_per_pixel = 64;
        },
        ApiConfig {
            max_upload_bytes: 64 * 1024,
            ..ApiConfig::default()
        },
    )
    .await;

    // 400: a scene that does not parse, with its position.
    let (status, e) = error_of(server.submit_raw("image {\n  resolution 64\n}\n", "").await).await;
    assert_eq!((status, e["code"].as_str()), (400, Some("bad_scene")));
    assert_eq!(e["file"], "scene.sc");
    assert!(e["line"].as_u64().unwrap() >= 2, "{e}");
    assert!(e["column"].as_u64().unwrap() >= 1, "{e}");

    // 400: a texture that was not uploaded.
    let (status, e) = error_of(server.submit_raw(&textured_scene(), "").await).await;
    assert_eq!((status, e["code"].as_str()), (400, Some("bad_scene")));
    assert!(
        e["message"].as_str().unwrap().contains("tex/checker.png"),
        "{e}"
    );
    assert!(e["line"].as_u64().unwrap() > 0, "{e}");

    // 400: an asset path escaping the sandbox.
    let form = reqwest::multipart::Form::new()
        .part(
            "scene",
            reqwest::multipart::Part::text(tiny_scene()).file_name("a.sc"),
        )
        .part(
            "asset",
            reqwest::multipart::Part::bytes(vec![1, 2]).file_name("../../evil.png"),
        );
    let r = server
        .req(Method::POST, "/v1/jobs")
        .multipart(form)
        .send()
        .await
        .unwrap();
    let (status, e) = error_of(r).await;
    assert_eq!(
        (status, e["code"].as_str()),
        (400, Some("bad_request")),
        "{e}"
    );
    assert!(!server.data_dir().join("evil.png").exists());

    // 400: multipart without a scene; bad priority text.
    let form = reqwest::multipart::Form::new().text("name", "x");
    let r = server
        .req(Method::POST, "/v1/jobs")
        .multipart(form)
        .send()
        .await
        .unwrap();
    assert_eq!(error_of(r).await.0, 400);
    assert_eq!(
        error_of(server.submit_raw(&tiny_scene(), "?priority=high").await)
            .await
            .0,
        400
    );

    // 413: body over the upload limit (declared and streamed).
    let big = format!("{}\n{}", tiny_scene(), "% padding\n".repeat(10_000));
    let (status, e) = error_of(server.submit_raw(&big, "").await).await;
    assert_eq!(
        (status, e["code"].as_str()),
        (413, Some("payload_too_large"))
    );
    let form = reqwest::multipart::Form::new()
        .part(
            "scene",
            reqwest::multipart::Part::text(tiny_scene()).file_name("a.sc"),
        )
        .part(
            "asset",
            reqwest::multipart::Part::bytes(vec![7u8; 200_000]).file_name("big.bin"),
        );
    let r = server
        .req(Method::POST, "/v1/jobs")
        .multipart(form)
        .send()
        .await
        .unwrap();
    assert_eq!(error_of(r).await.0, 413);

    // 415
    let r = server
        .req(Method::POST, "/v1/jobs")
        .header("content-type", "application/json")
        .body("{}")
        .send()
        .await
        .unwrap();
    assert_eq!(error_of(r).await.0, 415);

    // 422: over the pixel limit, over the sample limit, priority out of range.
    let huge = scene_with_floor(400, 300, (0, 0), "diff 0.5 0.5 0.5");
    let (status, e) = error_of(server.submit_raw(&huge, "").await).await;
    assert_eq!((status, e["code"].as_str()), (422, Some("over_limits")));
    let dense = scene_with_floor(64, 48, (0, 4), "diff 0.5 0.5 0.5");
    let (status, e) = error_of(server.submit_raw(&dense, "").await).await;
    assert_eq!((status, e["code"].as_str()), (422, Some("over_limits")));
    assert_eq!(
        error_of(server.submit_raw(&tiny_scene(), "?priority=101").await)
            .await
            .0,
        422
    );
    assert_eq!(
        error_of(server.submit_raw(&tiny_scene(), "?priority=-1").await)
            .await
            .0,
        422
    );

    // Nothing above created a job or left a folder behind.
    let list: Value = server.get_json("/v1/jobs").await;
    assert_eq!(list["jobs"].as_array().unwrap().len(), 0);
    assert_eq!(
        std::fs::read_dir(server.data_dir().join("jobs"))
            .unwrap()
            .count(),
        0
    );

    // 404: unknown job, unknown route; 405: wrong method.
    for path in [
        "/v1/jobs/nope",
        "/v1/jobs/nope/image.exr",
        "/v1/jobs/nope/events",
    ] {
        let (status, e) = error_of(server.req(Method::GET, path).send().await.unwrap()).await;
        assert_eq!(
            (status, e["code"].as_str()),
            (404, Some("not_found")),
            "{path}"
        );
    }
    let (status, e) = error_of(server.req(Method::GET, "/v2/nothing").send().await.unwrap()).await;
    assert_eq!((status, e["code"].as_str()), (404, Some("no_route")));
    let (status, _) = error_of(server.req(Method::PUT, "/v1/jobs").send().await.unwrap()).await;
    assert_eq!(status, 405);

    // 409: image of an unfinished job; priority of a finished job; cancel of a
    // completed job. 400/422 on bad PATCH bodies.
    let job = server.submit_ok(&tiny_scene(), "").await;
    let id = job["id"].as_str().unwrap().to_string();
    let r = server
        .req(Method::PATCH, &format!("/v1/jobs/{id}"))
        .body("{not json")
        .send()
        .await
        .unwrap();
    assert_eq!(error_of(r).await.0, 400);
    let r = server
        .req(Method::PATCH, &format!("/v1/jobs/{id}"))
        .json(&serde_json::json!({"priority": 500}))
        .send()
        .await
        .unwrap();
    assert_eq!(error_of(r).await.0, 422);
    let r = server
        .req(Method::PATCH, &format!("/v1/jobs/{id}"))
        .json(&serde_json::json!({"colour": 5}))
        .send()
        .await
        .unwrap();
    assert_eq!(error_of(r).await.0, 400);
    server.wait_status(&id, "completed").await;
    let canceled = server.submit_ok(&slow_scene(200, 150), "").await;
    let cid = canceled["id"].as_str().unwrap();
    server
        .req(Method::POST, &format!("/v1/jobs/{cid}/cancel"))
        .send()
        .await
        .unwrap();
    let (status, e) = error_of(
        server
            .req(Method::GET, &format!("/v1/jobs/{cid}/image.png"))
            .send()
            .await
            .unwrap(),
    )
    .await;
    assert_eq!((status, e["code"].as_str()), (409, Some("conflict")));
    let r = server
        .req(Method::PATCH, &format!("/v1/jobs/{id}"))
        .json(&serde_json::json!({"priority": 5}))
        .send()
        .await
        .unwrap();
    assert_eq!(error_of(r).await.0, 409);
    let r = server
        .req(Method::POST, &format!("/v1/jobs/{id}/cancel"))
        .send()
        .await
        .unwrap();
    assert_eq!(error_of(r).await.0, 409);
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bearer_token_guards_v1_and_metrics_only() {
    let server = TestServer::start_with(
        |_| {},
        ApiConfig {
            token: Some("s3cret".into()),
            ..ApiConfig::default()
        },
    )
    .await;
    let anon = reqwest::Client::new();
    for (method, path) in [
        (Method::GET, "/v1/jobs"),
        (Method::POST, "/v1/jobs"),
        (Method::GET, "/v1/jobs/x"),
        (Method::DELETE, "/v1/jobs/x"),
        (Method::GET, "/metrics"),
    ] {
        let r = anon
            .request(method.clone(), server.url(path))
            .send()
            .await
            .unwrap();
        assert_eq!(r.headers()["www-authenticate"], "Bearer");
        let (status, e) = error_of(r).await;
        assert_eq!(
            (status, e["code"].as_str()),
            (401, Some("unauthorized")),
            "{method} {path}"
        );
        let r = anon
            .request(method.clone(), server.url(path))
            .bearer_auth("wrong")
            .send()
            .await
            .unwrap();
        assert_eq!(r.status(), 401);
    }
    for path in ["/healthz", "/readyz", "/openapi.yaml"] {
        assert_eq!(
            anon.get(server.url(path)).send().await.unwrap().status(),
            200,
            "{path}"
        );
    }
    // With the token everything works.
    let job = server.submit_ok(&tiny_scene(), "").await;
    let id = job["id"].as_str().unwrap();
    server.wait_status(id, "completed").await;
    let metrics = server.req(Method::GET, "/metrics").send().await.unwrap();
    assert_eq!(metrics.status(), 200);
    let text = metrics.text().await.unwrap();
    for needle in [
        "sunfarm_jobs{status=\"completed\"} 1",
        "sunfarm_queue_depth 0",
        "sunfarm_buckets_rendered_total",
        "sunfarm_rays_total",
        "sunfarm_render_seconds_total",
    ] {
        assert!(text.contains(needle), "metrics lack {needle}:\n{text}");
    }
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn list_paginates_newest_first_with_a_cursor() {
    let server = TestServer::start().await;
    let mut ids = Vec::new();
    for i in 0..5 {
        let job = server
            .submit_ok(&tiny_scene(), &format!("?name=j{i}"))
            .await;
        ids.push(job["id"].as_str().unwrap().to_string());
    }
    ids.reverse();
    let mut seen = Vec::new();
    let mut cursor: Option<String> = None;
    loop {
        let path = match &cursor {
            Some(c) => format!("/v1/jobs?limit=2&cursor={c}"),
            None => "/v1/jobs?limit=2".to_string(),
        };
        let page: Value = server.get_json(&path).await;
        let jobs = page["jobs"].as_array().unwrap();
        assert!(jobs.len() <= 2);
        seen.extend(jobs.iter().map(|j| j["id"].as_str().unwrap().to_string()));
        match page["next_cursor"].as_str() {
            Some(c) => cursor = Some(c.to_string()),
            None => break,
        }
    }
    assert_eq!(seen, ids);
    let r = server
        .req(Method::GET, "/v1/jobs?cursor=garbage")
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 400);
    let r = server
        .req(Method::GET, "/v1/jobs?status=sleeping")
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 400);
    server.stop().await;
}

/// (METHOD, path) of every operation in openapi.yaml.
fn openapi_operations() -> BTreeSet<(String, String)> {
    let text =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/openapi.yaml")).unwrap();
    let docs = yaml_rust2::YamlLoader::load_from_str(&text).unwrap();
    let paths = docs[0]["paths"].as_hash().expect("paths");
    let mut ops = BTreeSet::new();
    for (path, item) in paths {
        for (method, _) in item.as_hash().unwrap() {
            let method = method.as_str().unwrap();
            if ["get", "post", "put", "patch", "delete", "head", "options"].contains(&method) {
                ops.insert((method.to_uppercase(), path.as_str().unwrap().to_string()));
            }
        }
    }
    ops
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_route_is_in_openapi_and_the_reverse() {
    let routes: BTreeSet<(String, String)> = sunfarm::api::route_table()
        .iter()
        .map(|r| (r.method.to_string(), r.path.to_string()))
        .collect();
    let documented = openapi_operations();
    let undocumented: Vec<_> = routes.difference(&documented).collect();
    let unrouted: Vec<_> = documented.difference(&routes).collect();
    assert!(
        undocumented.is_empty(),
        "routes missing from openapi.yaml: {undocumented:?}"
    );
    assert!(
        unrouted.is_empty(),
        "openapi.yaml operations without a route: {unrouted:?}"
    );

    // And the live router really serves each of them (no router 404/405).
    let server = TestServer::start().await;
    for (method, path) in &documented {
        let path = path.replace("{id}", "00000000-0000-0000-0000-000000000000");
        let method = Method::from_bytes(method.as_bytes()).unwrap();
        let r = server
            .req(method.clone(), &path)
            .body("{}")
            .send()
            .await
            .unwrap();
        assert_ne!(r.status(), 405, "{method} {path}");
        if r.status() == 404 {
            let (_, e) = error_of(r).await;
            assert_eq!(e["code"], "not_found", "{method} {path} is not routed");
        }
    }
    // The served document is the committed one.
    let served = server
        .client
        .get(server.url("/openapi.yaml"))
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    let committed =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/openapi.yaml")).unwrap();
    assert_eq!(served, committed);
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn health_and_readiness() {
    let server = TestServer::start().await;
    let h: Value = server
        .client
        .get(server.url("/healthz"))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert_eq!(h["status"], "ok");
    let r: Value = server
        .client
        .get(server.url("/readyz"))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert_eq!(r["status"], "ready");
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn parser_warnings_are_part_of_the_job() {
    let server = TestServer::start().await;
    let scene = tiny_scene().replace(
        "  shader red\n  type sphere",
        "  shader nosuch\n  type sphere",
    );
    assert_ne!(scene, tiny_scene());
    let job = server.submit_ok(&scene, "").await;
    let warnings = job["warnings"].as_array().unwrap();
    let w = warnings
        .iter()
        .find(|w| w["message"].as_str().unwrap().contains("nosuch"))
        .unwrap_or_else(|| panic!("no warning about the undeclared shader: {job}"));
    assert_eq!(w["file"], "scene.sc");
    assert!(w["line"].as_u64().unwrap() > 0);
    let id = job["id"].as_str().unwrap();
    let done = server.wait_status(id, "completed").await;
    assert_eq!(done["warnings"], job["warnings"]);
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn renderer_warnings_join_the_job_once_built() {
    let server = TestServer::start().await;
    // A sun and sky emit no photons: the build warns and renders without
    // caustics. Only the render process, which builds, can know it.
    let scene = r#"
image { resolution 32 24 aa 0 0 }
photons { caustics 20000 kd 50 0.5 }
camera { type pinhole eye 0 -8 3 target 0 0 1 up 0 0 1 fov 45 aspect 1.333 }
light { type sunsky up 0 0 1 east 0 1 0 sundir 1 -1 1 turbidity 4 samples 4 }
shader { name g type diffuse diff 0.7 0.7 0.7 }
shader { name gl type glass eta 1.5 color 1 1 1 }
object { shader g type plane p 0 0 0 n 0 0 1 }
object { shader gl type sphere c 0 0 1 r 1 }
"#;
    let job = server.submit_ok(scene, "").await;
    let id = job["id"].as_str().unwrap();
    let done = server.wait_status(id, "completed").await;
    let warnings = done["warnings"].as_array().unwrap();
    let caustic: Vec<_> = warnings
        .iter()
        .filter(|w| w["message"].as_str().unwrap().contains("caustic photons"))
        .collect();
    assert_eq!(caustic.len(), 1, "one build warning, recorded once: {done}");
    assert_eq!(caustic[0]["file"], "scene.sc");
    assert!(
        caustic[0].get("line").is_none(),
        "no made-up position: {done}"
    );
    let text = done.to_string();
    assert!(
        !text.contains("/tmp") && !text.contains("data/jobs"),
        "no server paths: {text}"
    );
    server.stop().await;
}
