//! `sunfarm submit`: upload a scene with every file it references to a
//! `sunfarm serve`, print the job id, and with `--wait` follow the job's
//! event stream with a progress bar and download the result.
//!
//! The scene is parsed here first, with the same parser the server uses, so
//! the upload holds exactly the files the scene names (includes, textures,
//! meshes), each under its path relative to the scene, as `curl -F` would
//! send them.
use super::blob_upload::{submit_by_reference, UploadFile};
use clap::Args;
use eventsource_stream::Eventsource;
use futures_util::StreamExt;
use indicatif::{ProgressBar, ProgressStyle};
use reqwest::multipart::Form;
use serde::Deserialize;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;
use tokio::io::AsyncWriteExt;

#[derive(Args, Debug)]
pub struct SubmitArgs {
    /// Scene file (.sc or .sca); the files it references are sent with it.
    pub scene: PathBuf,
    /// Base URL of the `sunfarm serve` to submit to; `host:port` without a
    /// scheme means `http://host:port`.
    #[arg(long, env = "SUNFARM_SERVER", default_value = "http://127.0.0.1:8080")]
    pub server: String,
    /// Bearer token, when the server runs with `--token`.
    #[arg(long, env = "SUNFARM_TOKEN", hide_env_values = true)]
    pub token: Option<String>,
    /// Job name (default: the scene's file name).
    #[arg(long)]
    pub name: Option<String>,
    /// Priority 0–100; higher renders first.
    #[arg(long, value_parser = clap::value_parser!(u8).range(0..=100))]
    pub priority: Option<u8>,
    /// Follow the job with a progress bar until it ends, then download the
    /// image (exit status 1 if it failed or was canceled).
    #[arg(long)]
    pub wait: bool,
    /// Where to save the result: `.exr` (float RGBA) or `.png` (sRGB).
    /// Implies `--wait`. Default with `--wait`: SCENE_NAME.exr here.
    /// With `--frames`, a pattern (`out/shot.####.exr`): each frame is
    /// downloaded as soon as it is done.
    #[arg(short = 'o', long)]
    pub output: Option<PathBuf>,
    /// Submit a sequence: SCENE is then a frame pattern (`shot.####.sc`,
    /// `f_%04d.sc`) and this the frames (`1-240`, `1-240x2`, `1,5,10-20`).
    /// Every frame is parsed here and the files they use are sent once.
    #[arg(long)]
    pub frames: Option<String>,
}

/// The fields of the server's job object this client reads.
#[derive(Debug, Deserialize)]
pub(super) struct Job {
    pub(super) id: String,
    pub(super) name: String,
    pub(super) status: String,
    pub(super) buckets_done: u64,
    pub(super) buckets_total: u64,
    pub(super) error: Option<String>,
    #[serde(default)]
    warnings: serde_json::Value,
    stats: Option<Stats>,
    /// The server's estimate while rendering (older servers send none).
    #[serde(default)]
    pub(super) eta_seconds: Option<f64>,
}

impl Job {
    /// Wall time as ` in 1.2 s`, or nothing.
    pub(super) fn wall(&self) -> String {
        self.stats
            .as_ref()
            .and_then(|s| s.wall_seconds)
            .map(|s| format!(" in {s:.1} s"))
            .unwrap_or_default()
    }
}

#[derive(Debug, Deserialize)]
struct Stats {
    wall_seconds: Option<f64>,
}

#[derive(Debug, Deserialize)]
struct BucketEvent {
    buckets_done: u64,
    buckets_total: u64,
    /// The job's latest ETA (servers before it was sent: absent).
    #[serde(default)]
    eta_seconds: Option<f64>,
}

pub(super) fn is_final(status: &str) -> bool {
    matches!(status, "completed" | "failed" | "canceled")
}

/// A failure, already worded for the user; `status` when the server
/// answered with an error status.
pub(super) struct Failure(pub(super) String, Option<reqwest::StatusCode>);

impl<E: std::fmt::Display> From<E> for Failure {
    fn from(e: E) -> Self {
        Failure(e.to_string(), None)
    }
}

impl Failure {
    pub(super) fn new(message: String) -> Failure {
        Failure(message, None)
    }

    /// The server's answer status, when it answered with an error.
    pub(super) fn status(&self) -> Option<reqwest::StatusCode> {
        self.1
    }

    /// Worth retrying: no answer, or the server unavailable for now.
    fn is_transient(&self) -> bool {
        self.1.is_none_or(|s| s.is_server_error())
    }
}

/// Which result route serves the file `output` names.
pub(super) fn result_kind(output: &Path) -> Result<&'static str, Failure> {
    match output
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .as_deref()
    {
        Some("exr") => Ok("image.exr"),
        Some("png") => Ok("image.png"),
        _ => Err(Failure::new(format!(
            "{}: the output must end in .exr or .png",
            output.display()
        ))),
    }
}

pub(super) struct Client {
    http: reqwest::Client,
    base: String,
    token: Option<String>,
}

/// The server's base URL from `--server`: `http://` is assumed when no
/// scheme is given (`127.0.0.1:8080`), only `http` and `https` are
/// accepted, and a trailing `/` is dropped.
pub(crate) fn server_base(server: &str) -> Result<String, String> {
    let server = server.trim();
    let with_scheme = if server.contains("://") {
        server.to_string()
    } else {
        format!("http://{server}")
    };
    let url = reqwest::Url::parse(&with_scheme)
        .map_err(|e| format!("--server {server:?} is not a server address: {e}"))?;
    if !matches!(url.scheme(), "http" | "https") {
        return Err(format!(
            "--server {server:?}: only http:// and https:// servers are supported"
        ));
    }
    if url.host_str().is_none_or(str::is_empty) {
        return Err(format!("--server {server:?} names no host"));
    }
    Ok(with_scheme.trim_end_matches('/').to_string())
}

impl Client {
    pub(super) fn new(server: &str, token: Option<String>) -> Result<Client, Failure> {
        let base = server_base(server).map_err(Failure::new)?;
        let http = reqwest::Client::builder()
            .connect_timeout(Duration::from_secs(10))
            .user_agent(concat!("sunfarm-submit/", env!("CARGO_PKG_VERSION")))
            .build()?;
        Ok(Client {
            http,
            base,
            token: token.filter(|t| !t.is_empty()),
        })
    }

    pub(super) fn request(&self, method: reqwest::Method, path: &str) -> reqwest::RequestBuilder {
        let r = self.http.request(method, format!("{}{path}", self.base));
        match &self.token {
            Some(t) => r.bearer_auth(t),
            None => r,
        }
    }

    /// Sends; any answer (whatever its status) is `Ok`.
    pub(super) async fn send_any(
        &self,
        req: reqwest::RequestBuilder,
    ) -> Result<reqwest::Response, Failure> {
        req.send()
            .await
            .map_err(|e| Failure::new(format!("cannot reach {}: {}", self.base, error_chain(&e))))
    }

    /// Sends, and turns any non-2xx answer into the server's error message.
    pub(super) async fn send(
        &self,
        req: reqwest::RequestBuilder,
    ) -> Result<reqwest::Response, Failure> {
        let res = self.send_any(req).await?;
        if res.status().is_success() {
            return Ok(res);
        }
        let status = res.status();
        let body: serde_json::Value = res.json().await.unwrap_or_default();
        let e = &body["error"];
        let message = e["message"].as_str().unwrap_or("(no message)");
        let text = match (e["file"].as_str(), e["line"].as_u64(), e["column"].as_u64()) {
            (Some(file), Some(line), Some(col)) => {
                let place = crate::scene::Place {
                    file,
                    line: u32::try_from(line).unwrap_or(u32::MAX),
                    column: u32::try_from(col).unwrap_or(u32::MAX),
                };
                format!("{place}: {message}")
            }
            (Some(file), None, _) => format!("{file}: {message}"),
            _ => format!("the server answered {status}: {message}"),
        };
        Err(Failure(text, Some(status)))
    }

    pub(super) async fn job(&self, id: &str) -> Result<Job, Failure> {
        let res = self
            .send(self.request(reqwest::Method::GET, &format!("/v1/jobs/{id}")))
            .await?;
        Ok(res.json().await?)
    }
}

/// `error: cause: cause` (reqwest hides the interesting part in sources).
fn error_chain(e: &dyn std::error::Error) -> String {
    let mut text = e.to_string();
    let mut source = e.source();
    while let Some(s) = source {
        text.push_str(": ");
        text.push_str(&s.to_string());
        source = s.source();
    }
    text
}

/// The scene and the files it references, each under its path relative to
/// the scene.
fn upload_files(args: &SubmitArgs) -> Result<Vec<UploadFile>, Failure> {
    let scene = crate::scene::parse_file(&args.scene).map_err(|e| Failure::new(e.to_string()))?;
    let root = args.scene.parent().unwrap_or(Path::new("."));
    let scene_name = args
        .scene
        .file_name()
        .and_then(|n| n.to_str())
        .unwrap_or("scene.sc");
    let mut files = vec![UploadFile {
        part: "scene",
        rel: scene_name.to_string(),
        path: args.scene.clone(),
    }];
    for asset in &scene.files {
        files.push(UploadFile {
            part: "asset",
            rel: asset.to_string(),
            path: crate::scene::resolve_in(root, asset),
        });
    }
    Ok(files)
}

/// The text fields of a submission (name, priority).
pub(super) fn text_fields(args: &SubmitArgs, mut form: Form) -> Form {
    if let Some(name) = &args.name {
        form = form.text("name", name.clone());
    }
    if let Some(p) = args.priority {
        form = form.text("priority", p.to_string());
    }
    form
}

pub(super) fn print_warnings(job: &Job) {
    for w in job.warnings.as_array().into_iter().flatten() {
        let message = w["message"].as_str().unwrap_or("");
        match (w["file"].as_str(), w["line"].as_u64(), w["column"].as_u64()) {
            (Some(f), Some(l), Some(c)) => eprintln!("{f}:{l}:{c}: warning: {message}"),
            (Some(f), None, None) => eprintln!("{f}: warning: {message}"),
            _ => eprintln!("warning: {message}"),
        }
    }
}

pub(super) fn progress_bar(job: &Job) -> ProgressBar {
    let bar = ProgressBar::new(job.buckets_total.max(1));
    bar.set_style(
        ProgressStyle::with_template(
            "{spinner} {msg:>9} [{bar:40}] {pos}/{len} buckets, {elapsed} {prefix}",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    bar.set_position(job.buckets_done);
    bar.set_message(job.status.clone());
    bar.set_prefix(eta_text(job.eta_seconds));
    bar.enable_steady_tick(Duration::from_millis(200));
    bar
}

/// The server's ETA (measured bucket cost and live throughput, see the
/// README) as the progress bar shows it.
pub(super) fn eta_text(eta: Option<f64>) -> String {
    match eta {
        Some(s) if s.is_finite() => {
            let s = s.round().clamp(0.0, 1e9) as u64;
            let shown = humantime::format_duration(Duration::from_secs(s));
            format!("(eta {shown})")
        }
        _ => String::new(),
    }
}

/// Consecutive failed reconnections (a second apart) before giving up.
const MAX_FAILURES: u32 = 60;

/// Follows the job's events until it ends; reconnects if the stream drops
/// while the job still runs (a server restart, say), resuming after the
/// last event seen.
async fn follow(client: &Client, job: Job) -> Result<Job, Failure> {
    let bar = progress_bar(&job);
    let id = job.id.clone();
    let mut last = job;
    let mut failures = 0u32;
    let mut last_event: Option<String> = None;
    while !is_final(&last.status) {
        let mut request = client
            .request(reqwest::Method::GET, &format!("/v1/jobs/{id}/events"))
            .header(reqwest::header::ACCEPT, "text/event-stream");
        if let Some(event_id) = &last_event {
            request = request.header("Last-Event-ID", event_id);
        }
        let res = client.send(request).await;
        match res {
            Ok(res) => {
                let mut stream = res.bytes_stream().eventsource();
                while let Some(event) = stream.next().await {
                    let Ok(event) = event else { break };
                    if !event.id.is_empty() {
                        last_event = Some(event.id.clone());
                    }
                    match event.event.as_str() {
                        "bucket" => {
                            if let Ok(b) = serde_json::from_str::<BucketEvent>(&event.data) {
                                bar.set_length(b.buckets_total.max(1));
                                bar.set_position(b.buckets_done);
                                bar.set_prefix(eta_text(b.eta_seconds));
                            }
                        }
                        // A resync (events lost) carries the job as it is now.
                        "status" | "resync" => {
                            if let Ok(job) = serde_json::from_str::<Job>(&event.data) {
                                bar.set_length(job.buckets_total.max(1));
                                bar.set_position(job.buckets_done);
                                bar.set_message(job.status.clone());
                                bar.set_prefix(eta_text(job.eta_seconds));
                                last = job;
                            }
                        }
                        "deleted" => {
                            bar.abandon_with_message("deleted");
                            return Err(Failure::new(format!("job {id} was deleted")));
                        }
                        _ => {}
                    }
                }
                failures = 0;
            }
            Err(e) => {
                failures += 1;
                if !e.is_transient() || failures >= MAX_FAILURES {
                    bar.abandon();
                    return Err(e);
                }
            }
        }
        // The stream ended: the job's own state says whether it is over.
        match client.job(&id).await {
            Ok(job) => last = job,
            Err(e) if !e.is_transient() || failures >= MAX_FAILURES => {
                bar.abandon();
                return Err(e);
            }
            Err(_) => failures += 1,
        }
        if !is_final(&last.status) {
            tokio::time::sleep(Duration::from_secs(1)).await;
        }
    }
    bar.set_position(last.buckets_done);
    bar.finish_with_message(last.status.clone());
    Ok(last)
}

/// Streams the result into `output` (through a temporary file beside it).
async fn download(client: &Client, id: &str, output: &Path) -> Result<u64, Failure> {
    let kind = result_kind(output)?;
    download_from(client, &format!("/v1/jobs/{id}/{kind}"), output).await
}

/// Streams the file at `route` into `output` (through a temporary file).
pub(super) async fn download_from(
    client: &Client,
    route: &str,
    output: &Path,
) -> Result<u64, Failure> {
    let res = client
        .send(client.request(reqwest::Method::GET, route))
        .await?;
    let mut tmp_name = output.as_os_str().to_owned();
    tmp_name.push(".part");
    let tmp = PathBuf::from(tmp_name);
    let mut file = tokio::fs::File::create(&tmp)
        .await
        .map_err(|e| Failure::new(format!("{}: {e}", tmp.display())))?;
    let mut body = res.bytes_stream();
    let mut written = 0u64;
    while let Some(chunk) = body.next().await {
        let chunk = chunk?;
        file.write_all(&chunk).await?;
        written += chunk.len() as u64;
    }
    file.sync_all().await?;
    drop(file);
    tokio::fs::rename(&tmp, output)
        .await
        .map_err(|e| Failure::new(format!("{}: {e}", output.display())))?;
    Ok(written)
}

async fn submit(args: SubmitArgs) -> Result<bool, Failure> {
    if let Some(frames) = args.frames.clone() {
        return super::submit_sequence::submit(args, &frames).await;
    }
    let output = match (&args.output, args.wait) {
        (Some(o), _) => Some(o.clone()),
        (None, true) => {
            let stem = args.scene.file_stem().unwrap_or_default();
            Some(PathBuf::from(stem).with_extension("exr"))
        }
        (None, false) => None,
    };
    if let Some(o) = &output {
        result_kind(o)?;
    }
    let client = Client::new(&args.server, args.token.clone())?;
    let files = upload_files(&args)?;
    let assets = files.len() - 1;
    let (job, sent) = submit_by_reference(&client, &files, |f| text_fields(&args, f)).await?;
    println!("{}", job.id);
    eprintln!("{sent}");
    eprintln!(
        "submitted {} as job {} ({} file{} besides the scene)",
        job.name,
        job.id,
        assets,
        if assets == 1 { "" } else { "s" }
    );
    print_warnings(&job);
    let Some(output) = output else {
        return Ok(true);
    };
    let job = follow(&client, job).await?;
    let wall = job.wall();
    match job.status.as_str() {
        "completed" => {
            let bytes = download(&client, &job.id, &output).await?;
            eprintln!(
                "completed{wall}; wrote {} ({bytes} bytes)",
                output.display()
            );
            Ok(true)
        }
        "failed" => {
            let why = job.error.as_deref().unwrap_or("no reason given");
            eprintln!("job {} failed{wall}: {why}", job.id);
            Ok(false)
        }
        other => {
            eprintln!("job {} ended {other}", job.id);
            Ok(false)
        }
    }
}

pub fn run(args: SubmitArgs) -> ExitCode {
    let runtime = match tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
    {
        Ok(rt) => rt,
        Err(e) => {
            eprintln!("sunfarm submit: cannot start the async runtime: {e}");
            return ExitCode::FAILURE;
        }
    };
    match runtime.block_on(submit(args)) {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::FAILURE,
        Err(Failure(message, _)) => {
            eprintln!("sunfarm submit: {message}");
            ExitCode::FAILURE
        }
    }
}

#[cfg(test)]
mod tests {
    use super::server_base;

    #[test]
    fn server_without_scheme_is_http() {
        assert_eq!(
            server_base("127.0.0.1:8080").unwrap(),
            "http://127.0.0.1:8080"
        );
        assert_eq!(
            server_base("farm.local:9000/").unwrap(),
            "http://farm.local:9000"
        );
        assert_eq!(server_base(" localhost ").unwrap(), "http://localhost");
        assert_eq!(server_base("[::1]:8080").unwrap(), "http://[::1]:8080");
    }

    #[test]
    fn server_with_scheme_is_kept() {
        assert_eq!(
            server_base("http://127.0.0.1:8080/").unwrap(),
            "http://127.0.0.1:8080"
        );
        assert_eq!(
            server_base("https://farm.example").unwrap(),
            "https://farm.example"
        );
        assert_eq!(
            server_base("HTTPS://farm.example").unwrap(),
            "HTTPS://farm.example"
        );
    }

    #[test]
    fn bad_servers_are_refused() {
        assert!(server_base("ftp://farm.example")
            .unwrap_err()
            .contains("only http"));
        assert!(server_base("http://").is_err());
        assert!(server_base("127.0.0.1:notaport").is_err());
    }
}
