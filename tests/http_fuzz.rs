//! Random requests against the real server (port 0): every route of
//! `route_table()` with real and made-up ids, random methods, query strings,
//! headers (content types, lying lengths, auth variants, origins), raw and
//! multipart bodies with odd part names, paths and sizes. Asserts no 5xx,
//! no crash, `/healthz` answering throughout, and no job folder left by a
//! refused upload.
//!
//! Seeded and bounded: `SUNFARM_FUZZ_SEED` picks the seed (printed on
//! failure, with the request), `SUNFARM_FUZZ_SECONDS` the time budget
//! (default 25 s, at most 60), `SUNFARM_FUZZ_REQUESTS` the request count.
use crate::common;

use common::*;
use std::fmt::Write as _;
use std::time::{Duration, Instant};
use sunfarm::api::{route_table, ApiConfig};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;

const TOKEN: &str = "fuzz-token";

/// SplitMix64: small, seeded, the same sequence everywhere.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
    fn chance(&mut self, percent: usize) -> bool {
        self.below(100) < percent
    }
    fn pick<'a, T>(&mut self, items: &'a [T]) -> &'a T {
        &items[self.below(items.len())]
    }
    fn bytes(&mut self, n: usize) -> Vec<u8> {
        (0..n).map(|_| self.next() as u8).collect()
    }
    fn size(&mut self) -> usize {
        match self.below(10) {
            0 => 0,
            1..=5 => self.below(64),
            6..=8 => self.below(4096),
            _ => self.below(300_000),
        }
    }
}

fn ident(rng: &mut Rng, ids: &[String]) -> String {
    match rng.below(9) {
        0..=3 if !ids.is_empty() => rng.pick(ids).clone(),
        4 => "01a28514-8c91-770d-9330-b81537a05356".into(),
        5 => "x".repeat(rng.below(3000)),
        6 => "%2e%2e%2f%2e%2e".into(),
        7 => "..".into(),
        _ => format!("{:x}", rng.next()),
    }
}

fn query(rng: &mut Rng, ids: &[String]) -> String {
    let keys = [
        "name", "priority", "status", "limit", "cursor", "buckets", "full", "zzz",
    ];
    let mut q = String::new();
    for i in 0..rng.below(4) {
        let key = rng.pick(&keys);
        let value = match rng.below(10) {
            0 => "".to_string(),
            1 => "-1".into(),
            2 => "true".into(),
            3 => "queued".into(),
            4 => "99999999999999999999999".into(),
            5 => "%FF%00".into(),
            6 => "n".repeat(rng.below(2000)),
            7 => ident(rng, ids),
            8 => "50".into(),
            _ => format!("{}", rng.below(600)),
        };
        let _ = write!(q, "{}{key}={value}", if i == 0 { "?" } else { "&" });
    }
    q
}

fn path_of(rng: &mut Rng, template: &str, ids: &[String]) -> String {
    // Drawn in this order whatever the template uses, so a seed replays.
    let id = ident(rng, ids);
    let file = *rng.pick(&["app.js", "frames.js", "app.css", "x", "..%2f"]);
    // The empty file's SHA-256 (a body may match it), and malformed names.
    let sha256 = *rng.pick(&[
        "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855",
        "E3B0",
        "..%2f",
    ]);
    template
        .replace("{id}", &id)
        .replace("{file}", file)
        .replace("{sha256}", sha256)
}

fn asset_name(rng: &mut Rng) -> String {
    match rng.below(16) {
        0 => "..".into(),
        1 => "../escape.png".into(),
        2 => "/etc/passwd".into(),
        3 => "a/../../b".into(),
        4 => vec!["d"; rng.below(40)].join("/"),
        5 => "".into(),
        6 => "n".repeat(rng.below(3000)),
        7 => "tex".into(),
        8 => "tex/t.png".into(),
        9 => "C:\\x".into(),
        10 => "a\u{1}b".into(),
        11 => "é/ü/ñ.png".into(),
        12 => format!("d{}/e/f/g/h", rng.below(500)),
        13 => "./a//b".into(),
        14 => "scene.sc".into(),
        _ => format!("f{}.bin", rng.below(50)),
    }
}

fn scene_bytes(rng: &mut Rng) -> Vec<u8> {
    let base = match rng.below(3) {
        0 => tiny_scene(),
        1 => scene_with_floor(64, 48, (0, 0), "texture tex/t.png"),
        _ => scene_with_floor(
            8 + rng.below(64) as u32,
            8 + rng.below(64) as u32,
            (0, 1),
            "diff 1 0 0",
        ),
    };
    let mut bytes = base.into_bytes();
    match rng.below(4) {
        0 => {
            // Cut short.
            let n = rng.below(bytes.len() + 1);
            bytes.truncate(n);
        }
        1 => {
            // A few bytes changed.
            for _ in 0..rng.below(8) {
                let i = rng.below(bytes.len());
                bytes[i] = rng.next() as u8;
            }
        }
        _ => {}
    }
    bytes
}

/// A multipart body (boundary, bytes) with random parts.
fn multipart(rng: &mut Rng) -> (String, Vec<u8>) {
    let boundary = format!("b{:x}", rng.next());
    let mut body = Vec::new();
    for _ in 0..rng.below(12) {
        let name = *rng.pick(&["scene", "asset", "asset", "name", "priority", "other", ""]);
        body.extend_from_slice(
            format!("--{boundary}\r\nContent-Disposition: form-data; name=\"{name}\"").as_bytes(),
        );
        if rng.chance(80) && (name == "scene" || name == "asset" || rng.chance(20)) {
            body.extend_from_slice(format!("; filename=\"{}\"", asset_name(rng)).as_bytes());
        }
        body.extend_from_slice(b"\r\n\r\n");
        let content = match name {
            "scene" => scene_bytes(rng),
            "name" => "n".repeat(rng.below(600)).into_bytes(),
            "priority" => rng
                .pick(&["5", "-3", "abc", "100", "101", ""])
                .as_bytes()
                .to_vec(),
            _ => {
                let n = rng.size();
                rng.bytes(n)
            }
        };
        body.extend_from_slice(&content);
        body.extend_from_slice(b"\r\n");
    }
    if rng.chance(90) {
        body.extend_from_slice(format!("--{boundary}--\r\n").as_bytes());
    }
    (boundary, body)
}

struct Generated {
    method: String,
    path: String,
    headers: Vec<(String, String)>,
    body: Vec<u8>,
    /// Sent over a raw socket with a Content-Length that may lie.
    lie: Option<i64>,
}

fn generate(rng: &mut Rng, routes: &[sunfarm::api::RouteInfo], ids: &[String]) -> Generated {
    let route = rng.pick(routes);
    let method = if rng.chance(75) {
        route.method.to_string()
    } else {
        rng.pick(&[
            "GET", "POST", "PUT", "PATCH", "DELETE", "HEAD", "OPTIONS", "FOO",
        ])
        .to_string()
    };
    let path = format!("{}{}", path_of(rng, route.path, ids), query(rng, ids));
    let mut headers = Vec::new();
    match rng.below(7) {
        0 => {}
        1 => headers.push(("authorization".into(), format!("bearer {TOKEN}"))),
        2 => headers.push(("authorization".into(), "Bearer wrong".into())),
        3 => headers.push(("authorization".into(), "Basic Zm9vOmJhcg==".into())),
        4 => headers.push(("authorization".into(), "Bearer".into())),
        _ => headers.push(("authorization".into(), format!("Bearer {TOKEN}"))),
    }
    if rng.chance(20) {
        let origin = *rng.pick(&[
            "http://evil.example",
            "null",
            "https://allowed.example",
            "http://127.0.0.1:1",
            "garbage",
        ]);
        headers.push(("origin".into(), origin.into()));
    }
    let mut body = Vec::new();
    if rng.chance(50) || method == "POST" {
        match rng.below(5) {
            0 | 1 => {
                let (boundary, b) = multipart(rng);
                let ct = if rng.chance(90) {
                    format!("multipart/form-data; boundary={boundary}")
                } else {
                    "multipart/form-data".into()
                };
                headers.push(("content-type".into(), ct));
                body = b;
            }
            2 => {
                headers.push(("content-type".into(), "text/plain".into()));
                body = scene_bytes(rng);
            }
            3 => {
                let ct = *rng.pick(&[
                    "application/json",
                    "application/octet-stream",
                    "image/png",
                    "text/plain; charset=utf-8",
                    ";;;",
                ]);
                headers.push(("content-type".into(), ct.into()));
                body = if rng.chance(50) {
                    br#"{"priority": 7}"#.to_vec()
                } else {
                    let n = rng.size();
                    rng.bytes(n)
                };
            }
            _ => {
                let n = rng.size();
                body = rng.bytes(n);
            }
        }
    }
    let lie = if rng.chance(6) {
        let real = body.len() as i64;
        let over = real + 1 + rng.below(100) as i64;
        Some(*rng.pick(&[0, real / 2, over, 10 << 30]))
    } else {
        None
    };
    Generated {
        method,
        path,
        headers,
        body,
        lie,
    }
}

fn describe(g: &Generated) -> String {
    let body = String::from_utf8_lossy(&g.body[..g.body.len().min(300)]).into_owned();
    let path: String = g.path.chars().take(300).collect();
    format!(
        "{} {path} headers {:?} lie {:?} body ({} bytes) {:?}",
        g.method,
        g.headers,
        g.lie,
        g.body.len(),
        body
    )
}

/// Sends over a raw socket (lying Content-Length); the status, if any came.
async fn send_raw(addr: &str, g: &Generated, length: i64) -> Option<u16> {
    let mut s = TcpStream::connect(addr).await.ok()?;
    let mut head = format!(
        "{} {} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n",
        g.method, g.path
    );
    for (k, v) in &g.headers {
        let _ = write!(head, "{k}: {v}\r\n");
    }
    let _ = write!(head, "Content-Length: {length}\r\n\r\n");
    let _ = s.write_all(head.as_bytes()).await;
    let _ = s.write_all(&g.body).await;
    let mut answer = Vec::new();
    let _ = tokio::time::timeout(Duration::from_secs(5), s.read_to_end(&mut answer)).await;
    let text = String::from_utf8_lossy(&answer[..answer.len().min(64)]).into_owned();
    text.strip_prefix("HTTP/1.1 ")
        .and_then(|t| t.get(..3))
        .and_then(|c| c.parse().ok())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn random_requests_never_get_a_server_error() {
    let seed: u64 = std::env::var("SUNFARM_FUZZ_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(0x005E_ED13);
    let budget = std::env::var("SUNFARM_FUZZ_SECONDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(25u64)
        .min(60);
    let max_requests: usize = std::env::var("SUNFARM_FUZZ_REQUESTS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(usize::MAX);
    let api = ApiConfig {
        token: Some(TOKEN.into()),
        max_upload_bytes: 1 << 20,
        max_upload_parts: 64,
        max_upload_folders: 32,
        header_timeout: Duration::from_secs(2),
        body_idle_timeout: Duration::from_secs(1),
        allowed_origins: vec!["https://allowed.example".into()],
        // Wrong tokens are part of the fuzz: the limits (tests/users_quotas.rs)
        // would turn the periodic valid submit into a 429.
        submits_per_minute: 0,
        auth_failures_per_minute: 0,
        ..ApiConfig::default()
    };
    let server = TestServer::start_with(
        |f| {
            f.threads = 1;
            f.max_pixels = 128 * 128;
            f.max_samples_per_pixel = 16;
        },
        api,
    )
    .await;
    let addr = server.base.trim_start_matches("http://").to_string();
    // A fresh connection per request: the server closes a connection whose
    // request body it did not read, and a pooled client may race that close
    // with its next request (a client-side failure, not the server's).
    let client = reqwest::Client::builder()
        .timeout(Duration::from_secs(20))
        .pool_max_idle_per_host(0)
        .build()
        .unwrap();
    let routes = route_table();
    let mut rng = Rng(seed);
    let mut ids: Vec<String> = Vec::new();
    let start = Instant::now();
    let deadline = start + Duration::from_secs(budget);
    let mut sent = 0usize;
    let mut statuses = std::collections::BTreeMap::<u16, usize>::new();
    while Instant::now() < deadline && sent < max_requests {
        if sent.is_multiple_of(40) {
            // Real ids to aim at: a valid job now and then.
            let r = client
                .post(server.url("/v1/jobs"))
                .bearer_auth(TOKEN)
                .header("content-type", "text/plain")
                .body(tiny_scene())
                .send()
                .await
                .unwrap();
            assert_eq!(r.status(), 201, "seed {seed}: valid submit refused");
            let job: serde_json::Value = r.json().await.unwrap();
            ids.push(job["id"].as_str().unwrap().to_string());
            let r = client.get(server.url("/healthz")).send().await;
            assert!(
                r.is_ok_and(|r| r.status() == 200),
                "seed {seed}: /healthz failed after {sent} requests"
            );
        }
        let g = generate(&mut rng, &routes, &ids);
        let status = match g.lie {
            Some(length) => send_raw(&addr, &g, length).await,
            None => {
                let method = reqwest::Method::from_bytes(g.method.as_bytes()).unwrap();
                let mut r = client
                    .request(method, server.url(&g.path))
                    .body(g.body.clone());
                for (k, v) in &g.headers {
                    r = r.header(k, v);
                }
                // Refusals read the rest of the body first, so every
                // request gets its answer, however early it is refused.
                match r.send().await {
                    Ok(r) => Some(r.status().as_u16()),
                    Err(e) => panic!(
                        "seed {seed}, request {sent}: no answer ({e}): {}",
                        describe(&g)
                    ),
                }
            }
        };
        if let Some(s) = status {
            *statuses.entry(s).or_default() += 1;
            assert!(
                s < 500,
                "seed {seed}, request {sent}: {s} for {}",
                describe(&g)
            );
        }
        sent += 1;
    }
    let elapsed = start.elapsed();
    assert!(sent > 100, "only {sent} requests in {elapsed:?}");
    // Every job folder belongs to a job the server knows: refused uploads
    // left nothing behind.
    let jobs = server.data_dir().join("jobs");
    for entry in std::fs::read_dir(&jobs).unwrap() {
        let id = entry.unwrap().file_name().to_string_lossy().into_owned();
        let r = client
            .get(server.url(&format!("/v1/jobs/{id}")))
            .bearer_auth(TOKEN)
            .send()
            .await
            .unwrap();
        assert_eq!(
            r.status(),
            200,
            "seed {seed}: folder {id} belongs to no job"
        );
    }
    let r = client.get(server.url("/healthz")).send().await.unwrap();
    assert_eq!(r.status(), 200);
    eprintln!(
        "http fuzz: seed {seed}, {sent} requests in {:.1} s, statuses {statuses:?}",
        elapsed.as_secs_f64()
    );
    server.stop().await;
}
