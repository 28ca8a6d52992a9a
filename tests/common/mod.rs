//! Shared helpers for the service tests: a real `sunfarm serve` (in process,
//! port 0, fresh data folder) or the real binary, tiny scenes, a reference
//! render through the library, SSE parsing.
#![allow(dead_code)]

pub mod users;

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use sunfarm::api::ApiConfig;
use sunfarm::farm::FarmConfig;

/// The `sunfarm` binary under test. `SUNFARM_TEST_BIN` overrides the one
/// cargo built (useful when several checkouts share one target folder).
pub fn sunfarm_bin() -> PathBuf {
    std::env::var_os("SUNFARM_TEST_BIN")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_BIN_EXE_sunfarm")))
}

/// A tiny scene: a red sphere over a plane, one point light, 64x48, aa 0 0,
/// 16-pixel buckets (12 of them). `floor` is the floor shader's body.
pub fn scene_with_floor(width: u32, height: u32, aa: (i32, i32), floor: &str) -> String {
    format!(
        r#"
image {{
  resolution {width} {height}
  aa {} {}
}}
bucket 16 row
camera {{
  type pinhole
  eye 0 1 -6
  target 0 0 0
  up 0 1 0
  fov 45
  aspect {aspect}
}}
light {{
  type point
  color 1 1 1
  power 200
  p 2 4 -4
}}
shader {{
  name red
  type diffuse
  diff 0.8 0.2 0.2
}}
shader {{
  name floor
  type diffuse
  {floor}
}}
object {{
  shader floor
  type plane
  p 0 -1 0
  p 1 -1 0
  p 0 -1 1
}}
object {{
  shader red
  type sphere
  c 0 0 0
  r 1
}}
"#,
        aa.0,
        aa.1,
        aspect = width as f32 / height as f32
    )
}

pub fn tiny_scene() -> String {
    scene_with_floor(64, 48, (0, 0), "diff 0.5 0.5 0.5")
}

/// A scene with a texture `tex/checker.png` on the floor.
pub fn textured_scene() -> String {
    scene_with_floor(64, 48, (0, 0), "texture tex/checker.png")
}

/// Slower: more pixels and adaptive supersampling (for cancel, priority and
/// crash tests, which need a job to be mid-render for a while).
pub fn slow_scene(width: u32, height: u32) -> String {
    scene_with_floor(width, height, (2, 2), "diff 0.5 0.5 0.5")
}

/// An 8x8 black/white checker PNG.
pub fn checker_png() -> Vec<u8> {
    let img = image::RgbaImage::from_fn(8, 8, |x, y| {
        if (x + y) % 2 == 0 {
            image::Rgba([255, 255, 255, 255])
        } else {
            image::Rgba([20, 40, 200, 255])
        }
    });
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageFormat::Png).unwrap();
    out.into_inner()
}

/// A server running in this process.
pub struct TestServer {
    pub base: String,
    pub client: reqwest::Client,
    pub dir: tempfile::TempDir,
    pub token: Option<String>,
    stop: Option<tokio::sync::oneshot::Sender<()>>,
    handle: Option<tokio::task::JoinHandle<()>>,
}

impl TestServer {
    pub async fn start() -> TestServer {
        TestServer::start_with(|_| {}, ApiConfig::default()).await
    }

    pub async fn start_with(configure: impl FnOnce(&mut FarmConfig), api: ApiConfig) -> TestServer {
        let dir = tempfile::tempdir().unwrap();
        let mut farm = FarmConfig::new(dir.path().join("data"));
        // Renders run in a child `sunfarm render-process`: this test binary is not it.
        farm.render_exe = Some(sunfarm_bin());
        farm.threads = 2;
        farm.shutdown_grace = Duration::from_secs(5);
        configure(&mut farm);
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
        let base = format!("http://{}", listener.local_addr().unwrap());
        let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
        let token = api.token.clone();
        let handle = tokio::spawn(async move {
            sunfarm::api::serve(listener, farm, api, async {
                let _ = stopped.await;
            })
            .await
            .expect("server failed");
        });
        let server = TestServer {
            base,
            client: reqwest::Client::new(),
            dir,
            token,
            stop: Some(stop),
            handle: Some(handle),
        };
        server.wait_ready().await;
        server
    }

    async fn wait_ready(&self) {
        let deadline = Instant::now() + Duration::from_secs(20);
        loop {
            if let Ok(r) = self.client.get(self.url("/readyz")).send().await {
                if r.status() == 200 {
                    return;
                }
            }
            assert!(Instant::now() < deadline, "server never became ready");
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    }

    pub fn url(&self, path: &str) -> String {
        format!("{}{}", self.base, path)
    }

    pub fn data_dir(&self) -> PathBuf {
        self.dir.path().join("data")
    }

    /// A request with the server's token, if any.
    pub fn req(&self, method: reqwest::Method, path: &str) -> reqwest::RequestBuilder {
        let r = self.client.request(method, self.url(path));
        match &self.token {
            Some(t) => r.bearer_auth(t),
            None => r,
        }
    }

    pub async fn submit_raw(&self, scene: &str, query: &str) -> reqwest::Response {
        self.req(reqwest::Method::POST, &format!("/v1/jobs{query}"))
            .header("content-type", "text/plain")
            .body(scene.to_string())
            .send()
            .await
            .unwrap()
    }

    /// Submits and expects 201; returns the job object.
    pub async fn submit_ok(&self, scene: &str, query: &str) -> Value {
        let r = self.submit_raw(scene, query).await;
        let status = r.status();
        let body: Value = r.json().await.unwrap();
        assert_eq!(status, 201, "submit failed: {body}");
        body
    }

    pub async fn job(&self, id: &str) -> Value {
        let r = self
            .req(reqwest::Method::GET, &format!("/v1/jobs/{id}"))
            .send()
            .await
            .unwrap();
        assert_eq!(r.status(), 200);
        r.json().await.unwrap()
    }

    /// Polls the job until `done(job)` or the timeout.
    pub async fn wait_job(
        &self,
        id: &str,
        timeout: Duration,
        done: impl Fn(&Value) -> bool,
    ) -> Value {
        let deadline = Instant::now() + timeout;
        loop {
            let job = self.job(id).await;
            if done(&job) {
                return job;
            }
            assert!(Instant::now() < deadline, "timed out waiting; job is {job}");
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
    }

    pub async fn wait_status(&self, id: &str, status: &str) -> Value {
        self.wait_job(id, Duration::from_secs(120), |j| {
            let s = j["status"].as_str().unwrap();
            assert!(
                s == status || !matches!(s, "completed" | "failed" | "canceled"),
                "job ended {s}, expected {status}: {j}"
            );
            s == status
        })
        .await
    }

    /// GET `path` (with the token) and its JSON body; panics unless 200.
    pub async fn get_json(&self, path: &str) -> Value {
        let r = self.req(reqwest::Method::GET, path).send().await.unwrap();
        let status = r.status();
        let body: Value = r.json().await.unwrap();
        assert_eq!(status, 200, "GET {path}: {body}");
        body
    }

    /// The status of `/healthz`, which must answer within 10 s.
    pub async fn healthz(&self) -> u16 {
        let r = tokio::time::timeout(
            Duration::from_secs(10),
            self.client.get(self.url("/healthz")).send(),
        )
        .await
        .expect("/healthz did not answer within 10 s")
        .expect("/healthz did not answer");
        r.status().as_u16()
    }

    /// The value of an unlabelled sample of `/metrics`.
    pub async fn metric(&self, name: &str) -> f64 {
        let r = self
            .req(reqwest::Method::GET, "/metrics")
            .send()
            .await
            .unwrap();
        let text = r.text().await.unwrap();
        text.lines()
            .find(|l| {
                l.strip_prefix(name)
                    .is_some_and(|rest| rest.starts_with(' '))
            })
            .and_then(|l| l.split_whitespace().nth(1))
            .and_then(|v| v.parse().ok())
            .unwrap_or_else(|| panic!("no {name} in {text}"))
    }

    pub async fn get_bytes(&self, path: &str) -> (u16, Vec<u8>) {
        let r = self.req(reqwest::Method::GET, path).send().await.unwrap();
        let status = r.status().as_u16();
        (status, r.bytes().await.unwrap().to_vec())
    }

    /// Graceful stop (what SIGTERM does).
    pub async fn stop(mut self) -> tempfile::TempDir {
        if let Some(stop) = self.stop.take() {
            let _ = stop.send(());
        }
        if let Some(handle) = self.handle.take() {
            tokio::time::timeout(Duration::from_secs(30), handle)
                .await
                .expect("server did not stop")
                .unwrap();
        }
        std::mem::replace(&mut self.dir, tempfile::tempdir().unwrap())
    }
}

/// Every bucket of a finished job was rendered and stored exactly once.
pub fn assert_each_bucket_rendered_once(job: &Value) {
    let stats = &job["stats"];
    assert_eq!(stats["bucket_renders_min"], 1, "{job}");
    assert_eq!(stats["bucket_renders_max"], 1, "{job}");
    assert_eq!(stats["bucket_renders_total"], job["buckets_total"], "{job}");
}

/// Decodes an EXR as float RGBA.
pub fn decode_exr(bytes: &[u8]) -> (u32, u32, Vec<[f32; 4]>) {
    let img = image::load_from_memory_with_format(bytes, image::ImageFormat::OpenExr).unwrap();
    let rgba = img.to_rgba32f();
    (
        rgba.width(),
        rgba.height(),
        rgba.pixels().map(|p| p.0).collect(),
    )
}

/// Renders a scene file with the library, the way `sunfarm render` does.
pub fn reference_render(scene: &Path) -> (u32, u32, Vec<[f32; 4]>) {
    let parsed = sunfarm::scene::parse_file(scene).unwrap();
    let built = sunfarm::render::build(&parsed, &sunfarm::render::BuildOptions::default()).unwrap();
    let mut film = sunfarm::render::Film::new(built.width(), built.height());
    for k in 0..built.buckets().len() {
        film.put(&built.render_bucket(k));
    }
    (film.width(), film.height(), film.pixels().to_vec())
}

/// Writes `files` (relative path → bytes) into a fresh folder; returns it.
pub fn write_scene_folder(files: &[(&str, &[u8])]) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    for (rel, bytes) in files {
        let path = dir.path().join(rel);
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(path, bytes).unwrap();
    }
    dir
}

/// One Server-Sent Event.
#[derive(Debug, Clone)]
pub struct SseEvent {
    pub event: String,
    pub data: Value,
}

/// Reads an SSE response to its end.
pub async fn read_sse(response: reqwest::Response, timeout: Duration) -> Vec<SseEvent> {
    use futures_util::StreamExt;
    let mut stream = response.bytes_stream();
    let mut buf = String::new();
    let mut events = Vec::new();
    let read = async {
        while let Some(chunk) = stream.next().await {
            buf.push_str(&String::from_utf8_lossy(&chunk.unwrap()));
            while let Some(end) = buf.find("\n\n") {
                let block: String = buf[..end].to_string();
                buf.drain(..end + 2);
                let mut event = String::from("message");
                let mut data = String::new();
                for line in block.lines() {
                    if let Some(v) = line.strip_prefix("event:") {
                        event = v.trim().to_string();
                    } else if let Some(v) = line.strip_prefix("data:") {
                        data.push_str(v.trim_start());
                    }
                }
                if !data.is_empty() {
                    events.push(SseEvent {
                        event,
                        data: serde_json::from_str(&data).unwrap(),
                    });
                }
            }
        }
    };
    tokio::time::timeout(timeout, read)
        .await
        .expect("SSE stream did not end");
    events
}

/// Reads an SSE stream event by event, with the events' ids.
pub struct SseReader {
    response: reqwest::Response,
    buf: String,
}

/// (id, event, data); the id is empty when the event had none.
pub type Sse = (String, String, Value);

impl SseReader {
    /// Opens the stream at `path` (resuming after `last_id`).
    pub async fn open(server: &TestServer, path: &str, last_id: Option<&str>) -> SseReader {
        let mut r = server.req(reqwest::Method::GET, path);
        if let Some(id) = last_id {
            r = r.header("Last-Event-ID", id);
        }
        let response = r.send().await.unwrap();
        assert_eq!(response.status(), 200);
        SseReader {
            response,
            buf: String::new(),
        }
    }

    /// The next event; `None` when the stream ended.
    pub async fn try_next(&mut self) -> Option<Sse> {
        let read = async {
            loop {
                if let Some(end) = self.buf.find("\n\n") {
                    let block: String = self.buf[..end].to_string();
                    self.buf.drain(..end + 2);
                    let (mut id, mut event, mut data) =
                        (String::new(), String::new(), String::new());
                    for line in block.lines() {
                        if let Some(v) = line.strip_prefix("id:") {
                            id = v.trim().to_string();
                        } else if let Some(v) = line.strip_prefix("event:") {
                            event = v.trim().to_string();
                        } else if let Some(v) = line.strip_prefix("data:") {
                            data.push_str(v.trim_start());
                        }
                    }
                    if !event.is_empty() {
                        return Some((id, event, serde_json::from_str(&data).unwrap()));
                    }
                    continue;
                }
                let chunk = self.response.chunk().await.unwrap()?;
                self.buf.push_str(&String::from_utf8_lossy(&chunk));
            }
        };
        tokio::time::timeout(Duration::from_secs(60), read)
            .await
            .expect("no event within 60 s")
    }

    /// The next event of a stream that must go on.
    pub async fn next(&mut self) -> Sse {
        self.try_next().await.expect("stream ended")
    }

    /// Reads until an event satisfies `want`; returns everything read.
    pub async fn until(&mut self, want: impl Fn(&Sse) -> bool) -> Vec<Sse> {
        let mut seen = Vec::new();
        loop {
            let e = self.next().await;
            let stop = want(&e);
            seen.push(e);
            if stop {
                return seen;
            }
        }
    }

    /// Reads the stream to its end.
    pub async fn rest(&mut self) -> Vec<Sse> {
        let mut seen = Vec::new();
        while let Some(e) = self.try_next().await {
            seen.push(e);
        }
        seen
    }
}
