//! sunfarm checked by the tools farm operators already run, against a real
//! `sunfarm serve` process: `promtool check metrics` on `/metrics`, and a
//! bounded schemathesis run of `openapi.yaml`. CI installs both (`.ci/run`);
//! under `CI` a missing tool fails the test, elsewhere it is skipped loudly.
use crate::conformance;

use conformance::{repo, require_tool, run_with_limit, tiny_scene, ServeProcess};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Submits the tiny scene and waits until it is completed, so the counters
/// and the per-status job gauge have something to show.
async fn render_one_job(server: &ServeProcess, client: &reqwest::Client) {
    let r = client
        .post(server.url("/v1/jobs?name=metrics"))
        .header("authorization", server.auth())
        .header("content-type", "text/plain")
        .body(tiny_scene())
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 201);
    let job: serde_json::Value = r.json().await.unwrap();
    let url = server.url(&format!("/v1/jobs/{}", job["id"].as_str().unwrap()));
    let deadline = Instant::now() + Duration::from_secs(60);
    loop {
        let job: serde_json::Value = client
            .get(&url)
            .header("authorization", server.auth())
            .send()
            .await
            .unwrap()
            .json()
            .await
            .unwrap();
        if job["status"] == "completed" {
            return;
        }
        assert!(Instant::now() < deadline, "job did not complete: {job}");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}

async fn scrape(
    server: &ServeProcess,
    client: &reqwest::Client,
    accept: Option<&str>,
) -> (String, String) {
    let mut req = client
        .get(server.url("/metrics"))
        .header("authorization", server.auth());
    if let Some(a) = accept {
        req = req.header("accept", a);
    }
    let r = req.send().await.unwrap();
    assert_eq!(r.status(), 200);
    let content_type = r.headers()["content-type"].to_str().unwrap().to_string();
    (content_type, r.text().await.unwrap())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn promtool_accepts_the_metrics_and_openmetrics_is_negotiated() {
    let Some(promtool) = require_tool(
        "promtool",
        "SUNFARM_PROMTOOL",
        "Debian package `prometheus`",
    ) else {
        return;
    };
    let server = ServeProcess::start(&[]);
    let client = reqwest::Client::new();
    render_one_job(&server, &client).await;

    // What promtool and Prometheus's classic scrape ask for, and no Accept at all.
    for accept in [Some("text/plain;version=0.0.4"), None] {
        let (content_type, text) = scrape(&server, &client, accept).await;
        assert!(
            content_type.starts_with("text/plain; version=0.0.4"),
            "{accept:?}: {content_type}"
        );
        // Counters carry HELP and TYPE under their sample's name.
        for family in ["sunfarm_buckets_rendered_total", "sunfarm_rays_total"] {
            assert!(text.contains(&format!("# HELP {family} ")), "{text}");
            assert!(text.contains(&format!("# TYPE {family} counter")), "{text}");
        }
        assert!(
            text.contains("sunfarm_jobs{status=\"completed\"} 1"),
            "{text}"
        );
        assert!(!text.contains("# EOF"), "{text}");
        // Leased buckets say in their HELP that they include those leased ahead.
        let help = text
            .lines()
            .find(|l| l.starts_with("# HELP sunfarm_buckets_leased "))
            .expect("no sunfarm_buckets_leased");
        assert!(help.contains("leased ahead"), "{help}");
        assert!(text.contains("\nsunfarm_render_threads 2\n"), "{text}");

        let mut check = Command::new(&promtool)
            .args(["check", "metrics"])
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        use std::io::Write;
        check
            .stdin
            .take()
            .unwrap()
            .write_all(text.as_bytes())
            .unwrap();
        let out = check.wait_with_output().unwrap();
        let said = format!(
            "{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(
            out.status.success() && said.trim().is_empty(),
            "promtool check metrics ({accept:?}) said {}: {said}\n{text}",
            out.status
        );
    }

    // Prometheus's own Accept header prefers OpenMetrics.
    let (content_type, text) = scrape(
        &server,
        &client,
        Some("application/openmetrics-text;version=1.0.0,application/openmetrics-text;version=0.0.1;q=0.75,text/plain;version=0.0.4;q=0.5,*/*;q=0.1"),
    )
    .await;
    assert!(
        content_type.starts_with("application/openmetrics-text; version=1.0.0"),
        "{content_type}"
    );
    assert!(text.ends_with("# EOF\n"), "{text}");
    assert!(text.contains("# TYPE sunfarm_rays counter"), "{text}");
}

#[test]
fn schemathesis_finds_no_failure_in_a_bounded_run() {
    let Some(schemathesis) = require_tool(
        "schemathesis",
        "SUNFARM_SCHEMATHESIS",
        "pip install schemathesis",
    ) else {
        return;
    };
    // Schemathesis sends wrong tokens on purpose: without these limits its
    // address would soon get only 429s and the run would test nothing else.
    let server = ServeProcess::start(&[
        "--auth-failures-per-minute",
        "0",
        "--submits-per-minute",
        "0",
    ]);
    // A fixed seed keeps CI reproducible; set one to explore further.
    let seed = std::env::var("SUNFARM_SCHEMATHESIS_SEED").unwrap_or_else(|_| "17".into());
    let examples = std::env::var("SUNFARM_SCHEMATHESIS_EXAMPLES").unwrap_or_else(|_| "50".into());
    // Hypothesis keeps its example database in the working folder.
    let work = tempfile::tempdir().unwrap();
    let mut command = Command::new(schemathesis);
    command
        .current_dir(work.path())
        .arg("--config-file")
        .arg(repo().join("tests/conformance/schemathesis.toml"))
        .arg("run")
        .arg(server.url("/openapi.yaml"))
        .args(["--header", &format!("Authorization: {}", server.auth())])
        .args(["--max-examples", &examples, "--seed", &seed])
        .args(["--request-timeout", "10", "--no-color"]);
    let started = Instant::now();
    let (status, stdout, stderr) = run_with_limit(command, Duration::from_secs(180));
    let took = started.elapsed();
    let status = status.unwrap_or_else(|| {
        panic!("schemathesis ran past 180 s; output so far:\n{stdout}\n{stderr}")
    });
    eprintln!("schemathesis (seed {seed}, {examples} examples) took {took:.1?}");
    assert!(
        status.success(),
        "schemathesis found failures ({status}):\n{stdout}\n{stderr}"
    );
    // It did test the API (and was not, say, refused the schema).
    assert!(stdout.contains("passed"), "{stdout}");
}

/// What schemathesis found before, checked directly (so no seed can miss it).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_findings_of_earlier_schemathesis_runs_stay_fixed() {
    // Nothing renders (no render threads, SQLite): jobs stay queued, so
    // their priority can always change.
    let server = ServeProcess::start(&["--threads", "0"]);
    let client = reqwest::Client::new();
    let send = |method: reqwest::Method, path: &str| {
        client
            .request(method, server.url(path))
            .header("authorization", server.auth())
    };
    // The document names no host: clients use the server that served it.
    let spec = client
        .get(server.url("/openapi.yaml"))
        .send()
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    let servers: Vec<&str> = spec
        .lines()
        .skip_while(|l| *l != "servers:")
        .skip(1)
        .take_while(|l| l.starts_with(' '))
        .filter_map(|l| l.trim().strip_prefix("- url: "))
        .collect();
    assert_eq!(servers, ["/"]);

    // An empty body is an empty scene: a 400 that says so, with no position.
    for body in ["", " \n\t\n", "% only a comment\n"] {
        let r = send(reqwest::Method::POST, "/v1/jobs")
            .header("content-type", "text/plain")
            .body(body)
            .send()
            .await
            .unwrap();
        assert_eq!(r.status(), 400, "{body:?}");
        let e: serde_json::Value = r.json().await.unwrap();
        let e = &e["error"];
        assert_eq!(e["code"], "bad_scene", "{e}");
        assert!(
            e["message"].as_str().unwrap().contains("empty scene"),
            "{e}"
        );
        assert!(e["line"].is_null() && e["column"].is_null(), "{e}");
    }

    // An empty cursor is the first page.
    let r = send(reqwest::Method::GET, "/v1/jobs?cursor=")
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200);

    // A float with no fractional part is an integer priority, in JSON and in the query.
    let r = send(reqwest::Method::POST, "/v1/jobs?priority=100.0&name=float")
        .header("content-type", "text/plain")
        .body(tiny_scene())
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 201);
    let job: serde_json::Value = r.json().await.unwrap();
    assert_eq!(job["priority"], 100);
    let id = job["id"].as_str().unwrap().to_string();
    for (body, status) in [
        (r#"{"priority": 7.0}"#, 200u16),
        (r#"{"priority": 7.5}"#, 422),
    ] {
        let r = send(reqwest::Method::PATCH, &format!("/v1/jobs/{id}"))
            .header("content-type", "application/json")
            .body(body)
            .send()
            .await
            .unwrap();
        let code = r.status().as_u16();
        let text = r.text().await.unwrap();
        assert_eq!(code, status, "{body}: {text}");
        if code == 200 {
            let job: serde_json::Value = serde_json::from_str(&text).unwrap();
            assert_eq!(job["priority"], 7, "{text}");
        }
    }

    // Booleans that are not booleans: the 400 the document lists.
    for path in [
        format!("/v1/jobs/{id}?buckets=null"),
        format!("/v1/jobs/{id}/preview.png?full=maybe"),
    ] {
        let r = send(reqwest::Method::GET, &path).send().await.unwrap();
        assert_eq!(r.status(), 400, "{path}");
    }
    let get_job = spec
        .split("\n  /v1/jobs/{id}:\n")
        .nth(1)
        .and_then(|s| s.split("\n    patch:").next())
        .unwrap();
    assert!(
        get_job.contains("\"400\":"),
        "GET /v1/jobs/{{id}} documents no 400"
    );
}
