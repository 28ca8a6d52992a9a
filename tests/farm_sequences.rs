//! Sequence jobs against real servers: the example sequence
//! (`tests/scenes/sequence/`, 12 frames sharing one include and one texture)
//! submitted as multipart renders every frame exactly like the library
//! renders that frame's file; missing and broken frames and bad frame sets
//! are refused naming them; a server killed with SIGKILL mid-sequence
//! resumes with every bucket rendered once.
use crate::common;

use common::*;
use serde_json::Value;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

fn example_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/scenes/sequence")
}

/// Every file under `root` as (relative path with '/', bytes), sorted.
fn files_under(root: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
            } else {
                let rel = path
                    .strip_prefix(root)
                    .unwrap()
                    .components()
                    .map(|c| c.as_os_str().to_string_lossy().into_owned())
                    .collect::<Vec<_>>()
                    .join("/");
                out.push((rel, std::fs::read(&path).unwrap()));
            }
        }
    }
    out.sort();
    out
}

fn sequence_form(
    files: &[(String, Vec<u8>)],
    pattern: &str,
    frames: &str,
) -> reqwest::multipart::Form {
    let mut form = reqwest::multipart::Form::new()
        .text("scene_pattern", pattern.to_string())
        .text("frames", frames.to_string());
    for (rel, bytes) in files {
        form = form.part(
            "asset",
            reqwest::multipart::Part::bytes(bytes.clone()).file_name(rel.clone()),
        );
    }
    form
}

async fn post_form(
    client: &reqwest::Client,
    base: &str,
    form: reqwest::multipart::Form,
) -> (u16, Value) {
    let r = client
        .post(format!("{base}/v1/jobs"))
        .multipart(form)
        .send()
        .await
        .unwrap();
    let status = r.status().as_u16();
    (status, r.json().await.unwrap())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn multipart_sequence_renders_every_frame_like_the_library() {
    let server = TestServer::start().await;
    let files = files_under(&example_dir());
    let (status, job) = post_form(
        &server.client,
        &server.base,
        sequence_form(&files, "shot.####.sc", "1-12"),
    )
    .await;
    assert_eq!(status, 201, "{job}");
    assert_eq!(job["frames"]["pattern"], "shot.####.sc", "{job}");
    assert_eq!(job["frames"]["spec"], "1-12");
    assert_eq!(job["frames"]["count"], 12);
    let id = job["id"].as_str().unwrap().to_string();
    assert!(job["links"]["frames"]
        .as_str()
        .unwrap()
        .ends_with("/frames"));

    server.wait_status(&id, "completed").await;
    let done = server.job(&id).await;
    assert_eq!(done["frames"]["done"], 12, "{done}");
    assert_eq!(done["progress"], 1.0);
    assert_each_bucket_rendered_once(&done);

    // The frame list, in frame order, in pages.
    let page = server
        .get_json(&format!("/v1/jobs/{id}/frames?limit=5"))
        .await;
    let frames = page["frames"].as_array().unwrap();
    assert_eq!(frames.len(), 5);
    assert_eq!(page["next_cursor"], 5);
    let mut listed = Vec::new();
    let mut cursor = Some(0);
    while let Some(c) = cursor {
        let page = server
            .get_json(&format!("/v1/jobs/{id}/frames?limit=5&cursor={c}"))
            .await;
        for f in page["frames"].as_array().unwrap() {
            assert_eq!(f["status"], "done", "{f}");
            assert_eq!(f["buckets_done"], f["buckets_total"]);
            listed.push(f["frame"].as_i64().unwrap());
        }
        cursor = page["next_cursor"].as_i64();
    }
    assert_eq!(listed, (1..=12).collect::<Vec<_>>());

    // Each frame's EXR is the library's render of that frame's file.
    let mut distinct_frames = std::collections::BTreeSet::new();
    for n in 1..=12 {
        let r = server
            .req(
                reqwest::Method::GET,
                &format!("/v1/jobs/{id}/frames/{n}/image.exr"),
            )
            .send()
            .await
            .unwrap();
        assert_eq!(r.status(), 200);
        let disposition = r.headers()["content-disposition"]
            .to_str()
            .unwrap()
            .to_string();
        assert!(
            disposition.contains(&format!("shot.{n:04}.exr")),
            "{disposition}"
        );
        let exr = r.bytes().await.unwrap();
        let (w, h, pixels) = decode_exr(&exr);
        let reference = reference_render(&example_dir().join(format!("shot.{n:04}.sc")));
        assert_eq!((w, h), (reference.0, reference.1));
        assert!(
            pixels == reference.2,
            "frame {n} differs from the library render"
        );
        distinct_frames.insert(pixels.iter().map(|p| p[0].to_bits() as u64).sum::<u64>());
        let (status, png) = server
            .get_bytes(&format!("/v1/jobs/{id}/frames/{n}/image.png"))
            .await;
        assert_eq!(status, 200);
        assert!(png.starts_with(b"\x89PNG"));
        let f = server.get_json(&format!("/v1/jobs/{id}/frames/{n}")).await;
        assert_eq!(f["frame"], n);
        assert_eq!(f["scene_file"], format!("shot.{n:04}.sc"));
    }
    // The camera moves: the frames are not all the same image.
    assert!(distinct_frames.len() > 6, "{distinct_frames:?}");

    // images.tar: every frame, in order, named by the pattern, each entry
    // the frame's EXR.
    let r = server
        .req(reqwest::Method::GET, &format!("/v1/jobs/{id}/images.tar"))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200);
    assert_eq!(r.headers()["content-type"], "application/x-tar");
    assert_eq!(r.headers()["x-frames-included"], "12");
    let archive = r.bytes().await.unwrap();
    let entries = read_tar(&archive);
    let names: Vec<&str> = entries.iter().map(|(n, _)| n.as_str()).collect();
    let expected: Vec<String> = (1..=12).map(|n| format!("shot.{n:04}.exr")).collect();
    assert_eq!(names, expected);
    let (_, exr7) = server
        .get_bytes(&format!("/v1/jobs/{id}/frames/7/image.exr"))
        .await;
    assert!(entries[6].1 == exr7, "entry 7 is not frame 7's EXR");
    let (status, png_tar) = server
        .get_bytes(&format!("/v1/jobs/{id}/images.tar?format=png"))
        .await;
    assert_eq!(status, 200);
    let png_names: Vec<String> = read_tar(&png_tar).into_iter().map(|(n, _)| n).collect();
    assert_eq!(png_names[0], "shot.0001.png");
    assert_eq!(
        server
            .get_bytes(&format!("/v1/jobs/{id}/images.tar?format=gif"))
            .await
            .0,
        400
    );

    // One-image routes point to the frames; unknown frames are 404/400.
    for path in ["image.exr", "image.png", "preview.png"] {
        let r = server
            .req(reqwest::Method::GET, &format!("/v1/jobs/{id}/{path}"))
            .send()
            .await
            .unwrap();
        assert_eq!(r.status(), 409, "{path}");
        let body: Value = r.json().await.unwrap();
        assert!(
            body["error"]["message"]
                .as_str()
                .unwrap()
                .contains("frames"),
            "{body}"
        );
    }
    assert_eq!(
        server
            .get_bytes(&format!("/v1/jobs/{id}/frames/13"))
            .await
            .0,
        404
    );
    assert_eq!(
        server
            .get_bytes(&format!("/v1/jobs/{id}/frames/x1"))
            .await
            .0,
        400
    );
    assert_eq!(
        server
            .get_bytes(&format!("/v1/jobs/{id}/frames/99999999999999"))
            .await
            .0,
        400
    );

    // A one-image job has no frames.
    let still = server.submit_ok(&tiny_scene(), "").await;
    let sid = still["id"].as_str().unwrap();
    assert!(still.get("frames").is_none(), "{still}");
    assert_eq!(
        server.get_bytes(&format!("/v1/jobs/{sid}/frames")).await.0,
        409
    );
    assert_eq!(
        server
            .get_bytes(&format!("/v1/jobs/{sid}/images.tar"))
            .await
            .0,
        409
    );

    // Deleting the sequence removes its frames' files.
    let r = server
        .req(reqwest::Method::DELETE, &format!("/v1/jobs/{id}"))
        .send()
        .await
        .unwrap();
    assert!(r.status().is_success());
    assert!(!server.data_dir().join("jobs").join(&id).exists());
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn missing_and_broken_frames_are_refused_naming_them() {
    let server = TestServer::start_with(|f| f.max_frames = 20, Default::default()).await;
    let all = files_under(&example_dir());

    let without_5: Vec<_> = all
        .iter()
        .filter(|(p, _)| p != "shot.0005.sc")
        .cloned()
        .collect();
    let (status, body) = post_form(
        &server.client,
        &server.base,
        sequence_form(&without_5, "shot.####.sc", "1-12"),
    )
    .await;
    assert_eq!(status, 400, "{body}");
    let message = body["error"]["message"].as_str().unwrap();
    assert!(message.contains("frame 5"), "{body}");
    assert_eq!(body["error"]["file"], "shot.0005.sc", "{body}");

    let broken: Vec<_> = all
        .iter()
        .map(|(p, b)| {
            if p == "shot.0007.sc" {
                (
                    p.clone(),
                    b"image {\n   resolution 64 48\n}\ncamera {\n   type nosuch\n}\n".to_vec(),
                )
            } else {
                (p.clone(), b.clone())
            }
        })
        .collect();
    let (status, body) = post_form(
        &server.client,
        &server.base,
        sequence_form(&broken, "shot.####.sc", "1-12"),
    )
    .await;
    assert_eq!(status, 400, "{body}");
    assert!(
        body["error"]["message"]
            .as_str()
            .unwrap()
            .contains("frame 7"),
        "{body}"
    );
    assert_eq!(body["error"]["file"], "shot.0007.sc", "{body}");
    assert!(body["error"]["line"].as_u64().unwrap() >= 4, "{body}");

    // A broken shared include names the include, for the first frame.
    let bad_include: Vec<_> = all
        .iter()
        .map(|(p, b)| {
            if p == "orbit.inc.sc" {
                (p.clone(), b"object {\n".to_vec())
            } else {
                (p.clone(), b.clone())
            }
        })
        .collect();
    let (status, body) = post_form(
        &server.client,
        &server.base,
        sequence_form(&bad_include, "shot.####.sc", "1-12"),
    )
    .await;
    assert_eq!(status, 400, "{body}");
    assert!(
        body["error"]["message"]
            .as_str()
            .unwrap()
            .contains("frame 1"),
        "{body}"
    );
    assert_eq!(body["error"]["file"], "orbit.inc.sc", "{body}");

    // Bad frame sets and patterns: 400; too many frames: 422, at once.
    for (pattern, frames, want) in [
        ("shot.####.sc", "1-", 400),
        ("shot.####.sc", "12-1", 400),
        ("shot.####.sc", "1-12x0", 400),
        ("shot.####.sc", "", 400),
        ("shot.sc", "1-12", 400),
        ("shot.#.#.sc", "1-12", 400),
        ("../shot.####.sc", "1-12", 400),
        ("/abs/shot.####.sc", "1-12", 400),
        ("shot.####.sc", "1-21", 422),
        ("shot.####.sc", "0-999999999", 422),
        ("shot.####.sc", "1-999999999x1,1-999999999", 422),
    ] {
        let started = Instant::now();
        let (status, body) = post_form(
            &server.client,
            &server.base,
            sequence_form(&all, pattern, frames),
        )
        .await;
        assert_eq!(status, want, "{pattern} {frames}: {body}");
        assert!(
            started.elapsed() < Duration::from_secs(5),
            "{pattern} {frames} was slow"
        );
    }
    // A frame set over 4 KiB is refused before it is parsed.
    let long = vec!["1"; 5000].join(",");
    let (status, _) = post_form(
        &server.client,
        &server.base,
        sequence_form(&all, "shot.####.sc", &long),
    )
    .await;
    assert_eq!(status, 422);
    // A pattern without frames (or the reverse) is a bad request.
    let form = reqwest::multipart::Form::new().text("scene_pattern", "shot.####.sc");
    assert_eq!(post_form(&server.client, &server.base, form).await.0, 400);

    // Nothing was created by any refusal.
    let list = server.get_json("/v1/jobs").await;
    assert_eq!(list["jobs"].as_array().unwrap().len(), 0, "{list}");
    server.stop().await;
}

struct Binary {
    child: Child,
    base: String,
}

impl Drop for Binary {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn spawn_server(data: &Path, threads: usize) -> Binary {
    let threads = threads.to_string();
    let data = data.to_str().unwrap();
    spawn(
        &[
            "serve",
            "--listen",
            "127.0.0.1:0",
            "--threads",
            &threads,
            "--data",
            data,
        ],
        "sunfarm serve ready",
    )
}

/// Starts `sunfarm ARGS` and waits for its log line containing `ready`
/// (with `listen=ADDR` for a server).
fn spawn(args: &[&str], ready: &str) -> Binary {
    let mut cmd = Command::new(sunfarm_bin());
    cmd.args(args)
        .env("RUST_LOG", "info")
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    for var in [
        "SUNFARM_TOKEN",
        "SUNFARM_DATABASE_URL",
        "SUNFARM_THREADS",
        "SUNFARM_DATA",
        "SUNFARM_WORKER_NAME",
        "SUNFARM_LEASE_SECONDS",
    ] {
        cmd.env_remove(var);
    }
    let mut child = cmd.spawn().unwrap();
    let stderr = child.stderr.take().unwrap();
    let (tx, rx) = mpsc::channel::<String>();
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            let _ = tx.send(line);
        }
    });
    let mut proc = Binary {
        child,
        base: String::new(),
    };
    let deadline = Instant::now() + Duration::from_secs(30);
    loop {
        let line = rx
            .recv_timeout(deadline.saturating_duration_since(Instant::now()))
            .unwrap_or_else(|_| panic!("`sunfarm {}` never got ready", args.join(" ")));
        if line.contains(ready) {
            if let Some(addr) = line
                .split("listen=")
                .nth(1)
                .and_then(|rest| rest.split_whitespace().next())
            {
                proc.base = format!("http://{addr}");
            }
            return proc;
        }
    }
}

async fn wait_for(
    client: &reqwest::Client,
    base: &str,
    id: &str,
    pred: impl Fn(&Value) -> bool,
) -> Value {
    let deadline = Instant::now() + Duration::from_secs(180);
    loop {
        let job: Value = client
            .get(format!("{base}/v1/jobs/{id}"))
            .send()
            .await
            .unwrap()
            .json()
            .await
            .unwrap();
        if pred(&job) {
            return job;
        }
        assert!(Instant::now() < deadline, "timed out: {job}");
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sigkill_mid_sequence_then_restart_renders_every_bucket_once() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    let client = reqwest::Client::new();
    // Twelve slow frames (supersampled), so the kill lands mid-sequence.
    let files: Vec<(String, Vec<u8>)> = (1..=12)
        .map(|n| {
            let scene = format!("% frame {n}\n{}", slow_scene(160, 112));
            (format!("frames/f_{n:03}.sc"), scene.into_bytes())
        })
        .collect();

    let mut first = spawn_server(&data, 1);
    let (status, job) = post_form(
        &client,
        &first.base,
        sequence_form(&files, "frames/f_%03d.sc", "1-12"),
    )
    .await;
    assert_eq!(status, 201, "{job}");
    let id = job["id"].as_str().unwrap().to_string();
    let total = job["buckets_total"].as_i64().unwrap();
    let before = wait_for(&client, &first.base, &id, |j| {
        j["frames"]["done"].as_i64().unwrap() >= 2
    })
    .await;
    // SIGKILL: no shutdown, no lease release.
    first.child.kill().unwrap();
    first.child.wait().unwrap();
    assert_ne!(
        before["status"], "completed",
        "finished before the kill; make frames slower"
    );

    let second = spawn_server(&data, 1);
    let done = wait_for(&client, &second.base, &id, |j| j["status"] == "completed").await;
    assert_eq!(done["frames"]["done"], 12, "{done}");
    assert_eq!(done["buckets_total"], total);
    let full: Value = client
        .get(format!("{}/v1/jobs/{id}", second.base))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert_each_bucket_rendered_once(&full);
    // Every frame's image is there, frames assembled before the kill included.
    for n in 1..=12 {
        let r = client
            .get(format!("{}/v1/jobs/{id}/frames/{n}/image.exr", second.base))
            .send()
            .await
            .unwrap();
        assert_eq!(r.status(), 200, "frame {n}");
        let disposition = r.headers()["content-disposition"]
            .to_str()
            .unwrap()
            .to_string();
        assert!(
            disposition.contains(&format!("f_{n:03}.exr")),
            "{disposition}"
        );
        let (w, h, _) = decode_exr(&r.bytes().await.unwrap());
        assert_eq!((w, h), (160, 112));
    }
}

/// PostgreSQL scale-out: an API server that renders nothing and two remote
/// workers render the example sequence's frames in parallel; every frame is
/// stored in the database and equals the library's render.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn remote_workers_render_a_sequence_through_postgres() {
    let db = sunfarm::store::temp_db::TempDatabase::create()
        .await
        .expect("PostgreSQL for the scale-out tests (.ci/run starts it)");
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("server");
    let server = spawn(
        &[
            "serve",
            "--listen",
            "127.0.0.1:0",
            "--threads",
            "0",
            "--database-url",
            db.url(),
            "--data",
            data.to_str().unwrap(),
        ],
        "sunfarm serve ready",
    );
    let _workers: Vec<Binary> = ["w1", "w2"]
        .iter()
        .map(|n| {
            spawn(
                &[
                    "worker",
                    "--database-url",
                    db.url(),
                    "--threads",
                    "1",
                    "--name",
                    n,
                ],
                "sunfarm worker ready",
            )
        })
        .collect();
    let client = reqwest::Client::new();
    let files = files_under(&example_dir());
    let (status, job) = post_form(
        &client,
        &server.base,
        sequence_form(&files, "shot.####.sc", "1-12x1"),
    )
    .await;
    assert_eq!(status, 201, "{job}");
    let id = job["id"].as_str().unwrap().to_string();
    let done = wait_for(&client, &server.base, &id, |j| {
        assert_ne!(j["status"], "failed", "{j}");
        j["status"] == "completed"
    })
    .await;
    assert_eq!(done["frames"]["done"], 12, "{done}");
    assert_each_bucket_rendered_once(&done);
    for n in [1, 6, 12] {
        let r = client
            .get(format!("{}/v1/jobs/{id}/frames/{n}/image.exr", server.base))
            .send()
            .await
            .unwrap();
        assert_eq!(r.status(), 200);
        let pixels = decode_exr(&r.bytes().await.unwrap());
        let reference = reference_render(&example_dir().join(format!("shot.{n:04}.sc")));
        assert!(
            pixels == reference,
            "frame {n} differs from the library render"
        );
    }
    let pool = sqlx::PgPool::connect(db.url()).await.unwrap();
    let owners: Vec<(String,)> =
        sqlx::query_as("SELECT DISTINCT owner FROM job_progress WHERE job_id = $1")
            .bind(&id)
            .fetch_all(&pool)
            .await
            .unwrap();
    assert!(owners.len() >= 2, "only {owners:?} rendered");
}

/// The entries of a tar archive as (name, data), checking each header.
fn read_tar(archive: &[u8]) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    let mut at = 0;
    loop {
        let h = &archive[at..at + 512];
        if h.iter().all(|b| *b == 0) {
            assert!(archive[at + 512..at + 1024].iter().all(|b| *b == 0));
            return out;
        }
        let end = h[..100].iter().position(|b| *b == 0).unwrap_or(100);
        let name = String::from_utf8(h[..end].to_vec()).unwrap();
        let size_text = std::str::from_utf8(&h[124..135]).unwrap();
        let size = usize::from_str_radix(size_text, 8).unwrap();
        let sum: u64 = h
            .iter()
            .enumerate()
            .map(|(i, b)| {
                if (148..156).contains(&i) {
                    32
                } else {
                    *b as u64
                }
            })
            .sum();
        let stored = std::str::from_utf8(&h[148..154]).unwrap();
        assert_eq!(
            u64::from_str_radix(stored, 8).unwrap(),
            sum,
            "checksum of {name}"
        );
        assert_eq!(h[156], b'0');
        let data = archive[at + 512..at + 512 + size].to_vec();
        out.push((name, data));
        at += 512 + size.div_ceil(512) * 512;
    }
}

/// A tar entry header (ustar) with `kind` and `size`.
fn tar_header(name: &str, size: usize, kind: u8) -> Vec<u8> {
    let mut h = vec![0u8; 512];
    h[..name.len()].copy_from_slice(name.as_bytes());
    h[100..108].copy_from_slice(b"0000644\0");
    h[108..116].copy_from_slice(b"0000000\0");
    h[116..124].copy_from_slice(b"0000000\0");
    h[124..136].copy_from_slice(format!("{size:011o}\0").as_bytes());
    h[136..148].copy_from_slice(b"00000000000\0");
    h[156] = kind;
    h[257..263].copy_from_slice(b"ustar\0");
    h[263..265].copy_from_slice(b"00");
    h[148..156].copy_from_slice(b"        ");
    let sum: u64 = h.iter().map(|b| *b as u64).sum();
    h[148..156].copy_from_slice(format!("{sum:06o}\0 ").as_bytes());
    h
}

/// A tar archive of `files` (regular files, `./` prefixed like `tar -C dir .`).
fn tar_of(files: &[(String, Vec<u8>)]) -> Vec<u8> {
    let mut out = Vec::new();
    out.extend(tar_header("./", 0, b'5'));
    for (name, data) in files {
        out.extend(tar_header(&format!("./{name}"), data.len(), b'0'));
        out.extend(data);
        out.resize(out.len().div_ceil(512) * 512, 0);
    }
    out.extend(vec![0u8; 1024]);
    out
}

async fn post_tar(server: &TestServer, query: &str, body: Vec<u8>) -> (u16, Value) {
    let r = server
        .req(reqwest::Method::POST, &format!("/v1/jobs{query}"))
        .header("content-type", "application/x-tar")
        .body(body)
        .send()
        .await
        .unwrap();
    let status = r.status().as_u16();
    (status, r.json().await.unwrap())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn tar_bodies_submit_sequences_and_single_scenes() {
    let api = sunfarm::api::ApiConfig {
        max_upload_bytes: 1 << 20,
        ..Default::default()
    };
    let server = TestServer::start_with(|_| {}, api).await;
    let files = files_under(&example_dir());

    // The whole folder as a sequence.
    let (status, job) = post_tar(
        &server,
        "?scene_pattern=shot.%23%23%23%23.sc&frames=1-12",
        tar_of(&files),
    )
    .await;
    assert_eq!(status, 201, "{job}");
    assert_eq!(job["frames"]["count"], 12);
    let id = job["id"].as_str().unwrap().to_string();
    server.wait_status(&id, "completed").await;
    let (status, exr) = server
        .get_bytes(&format!("/v1/jobs/{id}/frames/3/image.exr"))
        .await;
    assert_eq!(status, 200);
    assert!(decode_exr(&exr) == reference_render(&example_dir().join("shot.0003.sc")));
    let (_, archive) = server.get_bytes(&format!("/v1/jobs/{id}/images.tar")).await;
    let names: Vec<String> = read_tar(&archive).into_iter().map(|(n, _)| n).collect();
    assert_eq!(names.len(), 12);
    assert_eq!(names[11], "shot.0012.exr");

    // Gzip-compressed, every other frame.
    let mut gz = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
    std::io::Write::write_all(&mut gz, &tar_of(&files)).unwrap();
    let (status, job) = post_tar(
        &server,
        "?scene_pattern=shot.%2504d.sc&frames=1-12x2",
        gz.finish().unwrap(),
    )
    .await;
    assert_eq!(status, 201, "{job}");
    assert_eq!(job["frames"]["count"], 6);
    let gid = job["id"].as_str().unwrap().to_string();
    server.wait_status(&gid, "completed").await;
    let page = server.get_json(&format!("/v1/jobs/{gid}/frames")).await;
    let listed: Vec<i64> = page["frames"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["frame"].as_i64().unwrap())
        .collect();
    assert_eq!(listed, vec![1, 3, 5, 7, 9, 11]);

    // One scene out of the folder: a one-image job.
    let (status, job) = post_tar(&server, "?scene=shot.0005.sc", tar_of(&files)).await;
    assert_eq!(status, 201, "{job}");
    assert!(job.get("frames").is_none());
    let sid = job["id"].as_str().unwrap().to_string();
    server.wait_status(&sid, "completed").await;
    let (_, exr) = server.get_bytes(&format!("/v1/jobs/{sid}/image.exr")).await;
    assert!(decode_exr(&exr) == reference_render(&example_dir().join("shot.0005.sc")));

    // Hostile archives: 400 (413 over the size limit), nothing created.
    let jobs_before = server.get_json("/v1/jobs").await["jobs"]
        .as_array()
        .unwrap()
        .len();
    let scene = files
        .iter()
        .find(|(n, _)| n == "shot.0001.sc")
        .unwrap()
        .1
        .clone();
    let with = |extra: Vec<u8>| {
        let mut t = tar_header("shot.0001.sc", scene.len(), b'0');
        t.extend(&scene);
        t.resize(1024, 0);
        t.extend(extra);
        t.extend(vec![0u8; 1024]);
        t
    };
    let link = tar_header("evil.sc", 0, b'2');
    let mut abs = tar_header("/etc/passwd", 1, b'0');
    abs.extend(vec![b'x'; 512]);
    let mut dotdot = tar_header("a/../../x.png", 1, b'0');
    dotdot.extend(vec![b'x'; 512]);
    let mut deep = tar_header(&vec!["d"; 20].join("/"), 1, b'0');
    deep.extend(vec![b'x'; 512]);
    let huge = tar_header("big.bin", 5 << 20, b'0');
    let mut truncated = tar_header("cut.bin", 4096, b'0');
    truncated.extend(vec![b'x'; 100]);
    for (what, body, want) in [
        ("symlink", with(link), 400),
        ("absolute path", with(abs), 400),
        ("dot-dot", with(dotdot), 400),
        ("too deep", with(deep), 400),
        ("entry over the size limit", with(huge), 413),
        ("garbage", vec![7u8; 4096], 400),
    ] {
        let (status, body) = post_tar(&server, "?scene=shot.0001.sc", body).await;
        assert_eq!(status, want, "{what}: {body}");
    }
    let mut cut = tar_header("shot.0001.sc", scene.len(), b'0');
    cut.extend(&scene);
    cut.resize(1024, 0);
    cut.extend(truncated);
    assert_eq!(
        post_tar(&server, "?scene=shot.0001.sc", cut).await.0,
        400,
        "truncated"
    );
    // A gzip bomb: 64 MiB of zeros in a few kB stops at the upload limit.
    let mut bomb = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::best());
    let mut bomb_tar = tar_header("zeros.bin", 64 << 20, b'0');
    bomb_tar.resize(512 + (1 << 20), 0);
    std::io::Write::write_all(&mut bomb, &bomb_tar).unwrap();
    for _ in 0..63 {
        std::io::Write::write_all(&mut bomb, &vec![0u8; 1 << 20]).unwrap();
    }
    let bomb = bomb.finish().unwrap();
    assert!(bomb.len() < 1 << 20);
    assert_eq!(
        post_tar(&server, "?scene=shot.0001.sc", bomb).await.0,
        413,
        "gzip bomb"
    );
    // The scene must be in the archive; `scene` is only for tar bodies.
    assert_eq!(
        post_tar(&server, "?scene=nosuch.sc", tar_of(&files))
            .await
            .0,
        400
    );
    let r = server.submit_raw(&tiny_scene(), "?scene=x.sc").await;
    assert_eq!(r.status(), 400);
    let jobs_after = server.get_json("/v1/jobs").await["jobs"]
        .as_array()
        .unwrap()
        .len();
    assert_eq!(jobs_before, jobs_after);
    server.stop().await;
}

/// `sunfarm submit PATTERN --frames` uploads the sequence and downloads each
/// frame by the output pattern; `sunfarm render PATTERN --frames` renders
/// the same frames locally; both equal the library's render of each frame.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn cli_submit_and_render_take_frame_patterns() {
    let server = TestServer::start().await;
    let out = tempfile::tempdir().unwrap();
    let pattern = example_dir().join("shot.####.sc");
    let submitted = tokio::process::Command::new(sunfarm_bin())
        .arg("submit")
        .arg(&pattern)
        .args(["--frames", "1-12", "--server", &server.base, "-o"])
        .arg(out.path().join("farm/shot.####.exr"))
        .env_remove("SUNFARM_TOKEN")
        .output()
        .await
        .unwrap();
    let log = String::from_utf8_lossy(&submitted.stderr).to_string();
    assert!(submitted.status.success(), "{log}");
    assert!(log.contains("12 frames"), "{log}");
    let rendered = tokio::process::Command::new(sunfarm_bin())
        .arg("render")
        .arg(&pattern)
        .args(["--frames", "1-12", "--quiet", "-o"])
        .arg(out.path().join("local/f_%02d.exr"))
        .output()
        .await
        .unwrap();
    assert!(
        rendered.status.success(),
        "{}",
        String::from_utf8_lossy(&rendered.stderr)
    );
    for n in 1..=12 {
        let farm =
            decode_exr(&std::fs::read(out.path().join(format!("farm/shot.{n:04}.exr"))).unwrap());
        let local =
            decode_exr(&std::fs::read(out.path().join(format!("local/f_{n:02}.exr"))).unwrap());
        assert!(
            farm == local,
            "frame {n}: the farm differs from sunfarm render"
        );
        let reference = reference_render(&example_dir().join(format!("shot.{n:04}.sc")));
        assert!(
            farm == reference,
            "frame {n} differs from the library render"
        );
    }
    // A missing frame stops the CLI before anything is sent.
    let missing = tokio::process::Command::new(sunfarm_bin())
        .arg("submit")
        .arg(&pattern)
        .args(["--frames", "11-13", "--server", &server.base])
        .env_remove("SUNFARM_TOKEN")
        .output()
        .await
        .unwrap();
    assert!(!missing.status.success());
    assert!(String::from_utf8_lossy(&missing.stderr).contains("frame 13"));
    let list = server.get_json("/v1/jobs").await;
    assert_eq!(list["jobs"].as_array().unwrap().len(), 1, "{list}");
    server.stop().await;
}
