//! `sunfarm submit` (the real binary) against a real server on port 0: the
//! files a scene references are found by the parser and sent, `--wait`
//! follows the job to the end and downloads the result, and failures exit 1
//! with a message that names the place.
use crate::common;

use common::*;
use std::path::Path;
use std::process::Output;
use sunfarm::api::ApiConfig;

const TOKEN: &str = "cli-test-token";

/// The main file: settings, camera, light and objects; its shaders come from
/// an include, whose floor shader names a texture.
const MAIN_SC: &str = r#"
image {
  resolution 64 48
  aa 0 0
}
bucket 16 row
camera {
  type pinhole
  eye 0 1 -6
  target 0 0 0
  up 0 1 0
  fov 45
  aspect 1.333333
}
light {
  type point
  color 1 1 1
  power 200
  p 2 4 -4
}
include "parts/shaders.sc"
object {
  shader floor
  type plane
  p 0 -1 0
  p 1 -1 0
  p 0 -1 1
}
object {
  shader red
  type sphere
  c 0 0 0
  r 1
}
"#;

const SHADERS_SC: &str = r#"
shader {
  name red
  type diffuse
  diff 0.8 0.2 0.2
}
shader {
  name floor
  type diffuse
  texture "tex/checker.png"
}
"#;

fn scene_folder() -> tempfile::TempDir {
    write_scene_folder(&[
        ("main.sc", MAIN_SC.as_bytes()),
        ("parts/shaders.sc", SHADERS_SC.as_bytes()),
        ("tex/checker.png", &checker_png()),
        // Not referenced: must stay at home.
        ("notes/unused.png", &checker_png()),
    ])
}

async fn submit(args: &[&str], server: &str, token: &str, cwd: &Path) -> Output {
    tokio::process::Command::new(sunfarm_bin())
        .arg("submit")
        .args(args)
        .env("SUNFARM_SERVER", server)
        .env("SUNFARM_TOKEN", token)
        .current_dir(cwd)
        .output()
        .await
        .expect("running sunfarm submit")
}

fn describe(out: &Output) -> String {
    format!(
        "status {}\nstdout:\n{}\nstderr:\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn submit_wait_sends_the_include_and_texture_and_downloads_the_exr() {
    let server = TestServer::start_with(
        |_| {},
        ApiConfig {
            token: Some(TOKEN.into()),
            ..ApiConfig::default()
        },
    )
    .await;
    let dir = scene_folder();
    let out = submit(
        &[
            "main.sc",
            "--wait",
            "-o",
            "result.exr",
            "--name",
            "from the cli",
            "--priority",
            "60",
        ],
        &server.base,
        TOKEN,
        dir.path(),
    )
    .await;
    assert!(out.status.success(), "{}", describe(&out));
    let id = String::from_utf8(out.stdout.clone())
        .unwrap()
        .trim()
        .to_string();
    assert!(
        uuid_like(&id),
        "stdout should be the job id: {}",
        describe(&out)
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("2 files besides the scene"), "{stderr}");
    assert!(stderr.contains("wrote result.exr"), "{stderr}");

    let job = server.job(&id).await;
    assert_eq!(job["status"], "completed");
    assert_eq!(job["name"], "from the cli");
    assert_eq!(job["priority"], 60);
    // Exactly the referenced files arrived, under their scene-relative paths.
    let uploaded = server.data_dir().join("jobs").join(&id).join("scene");
    assert_eq!(
        std::fs::read_to_string(uploaded.join("parts/shaders.sc")).unwrap(),
        SHADERS_SC
    );
    assert_eq!(
        std::fs::read(uploaded.join("tex/checker.png")).unwrap(),
        checker_png()
    );
    assert!(uploaded.join("main.sc").is_file());
    assert!(!uploaded.join("notes").exists());

    // The downloaded EXR is the server's image, equal to a local render.
    let bytes = std::fs::read(dir.path().join("result.exr")).unwrap();
    let (_, served) = server.get_bytes(&format!("/v1/jobs/{id}/image.exr")).await;
    assert_eq!(bytes, served);
    let (w, h, pixels) = decode_exr(&bytes);
    assert_eq!((w, h), (64, 48));
    let (_, _, reference) = reference_render(&dir.path().join("main.sc"));
    assert_eq!(pixels, reference);
    assert!(!dir.path().join("result.exr.part").exists());
    server.stop().await;
}

fn uuid_like(s: &str) -> bool {
    s.len() == 36 && s.chars().all(|c| c.is_ascii_hexdigit() || c == '-')
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn submit_png_output_and_failures() {
    let server = TestServer::start_with(
        |_| {},
        ApiConfig {
            token: Some(TOKEN.into()),
            ..ApiConfig::default()
        },
    )
    .await;
    let dir = scene_folder();

    // `-o x.png` implies --wait and downloads the sRGB PNG.
    let out = submit(
        &["main.sc", "-o", "result.png"],
        &server.base,
        TOKEN,
        dir.path(),
    )
    .await;
    assert!(out.status.success(), "{}", describe(&out));
    let png = image::open(dir.path().join("result.png")).unwrap();
    assert_eq!((png.width(), png.height()), (64, 48));

    // Without --wait: the id, at once.
    let out = submit(&["main.sc"], &server.base, TOKEN, dir.path()).await;
    assert!(out.status.success(), "{}", describe(&out));
    let id = String::from_utf8(out.stdout).unwrap().trim().to_string();
    assert!(uuid_like(&id));
    server.wait_status(&id, "completed").await;

    // `--server host:port` without a scheme means http://.
    let bare = server.base.trim_start_matches("http://").to_string();
    assert!(!bare.contains("://"), "{bare}");
    let out = submit(&["main.sc"], &bare, TOKEN, dir.path()).await;
    assert!(out.status.success(), "{}", describe(&out));
    let id = String::from_utf8(out.stdout).unwrap().trim().to_string();
    assert!(uuid_like(&id));
    assert_eq!(
        server.wait_status(&id, "completed").await["status"],
        "completed"
    );
    // A scheme it does not speak is refused before anything is sent.
    let out = submit(&["main.sc"], &format!("ftp://{bare}"), TOKEN, dir.path()).await;
    assert_eq!(out.status.code(), Some(1), "{}", describe(&out));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("only http:// and https:// servers"),
        "{stderr}"
    );

    // An empty scene says so, without a `:0:0` position.
    std::fs::write(dir.path().join("empty.sc"), "% nothing here yet\n").unwrap();
    let out = submit(&["empty.sc"], &server.base, TOKEN, dir.path()).await;
    assert_eq!(out.status.code(), Some(1), "{}", describe(&out));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("empty.sc: empty scene") && !stderr.contains(":0"),
        "{stderr}"
    );

    // A wrong token: the server's 401, exit 1.
    let out = submit(&["main.sc"], &server.base, "wrong", dir.path()).await;
    assert_eq!(out.status.code(), Some(1), "{}", describe(&out));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("401"), "{stderr}");

    // An output format the server does not serve is refused before uploading.
    let out = submit(
        &["main.sc", "-o", "x.tiff"],
        &server.base,
        TOKEN,
        dir.path(),
    )
    .await;
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains(".exr or .png"));

    // No server there.
    let out = submit(&["main.sc"], "http://127.0.0.1:9", TOKEN, dir.path()).await;
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("cannot reach"));
    // A broken include is reported with its file and line, and nothing is sent.
    std::fs::write(
        dir.path().join("parts/shaders.sc"),
        "shader {\n  name red\n  type diffuse\n  diff 0.8 oops 0.2\n}\n",
    )
    .unwrap();
    let before = server
        .req(reqwest::Method::GET, "/v1/jobs")
        .send()
        .await
        .unwrap();
    let before: serde_json::Value = before.json().await.unwrap();
    let out = submit(&["main.sc", "--wait"], &server.base, TOKEN, dir.path()).await;
    assert_eq!(out.status.code(), Some(1), "{}", describe(&out));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("parts/shaders.sc:4:12: "), "{stderr}");
    let after = server
        .req(reqwest::Method::GET, "/v1/jobs")
        .send()
        .await
        .unwrap();
    let after: serde_json::Value = after.json().await.unwrap();
    assert_eq!(
        before["jobs"].as_array().unwrap().len(),
        after["jobs"].as_array().unwrap().len()
    );

    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn submit_wait_follows_a_running_job_and_exits_1_when_it_is_canceled() {
    let server = TestServer::start().await;
    // 256 samples per pixel at 640x480: it renders for many seconds.
    let dir = write_scene_folder(&[(
        "slow.sc",
        scene_with_floor(640, 480, (4, 4), "diff 0.5 0.5 0.5").as_bytes(),
    )]);
    let child = tokio::process::Command::new(sunfarm_bin())
        .args(["submit", "slow.sc", "--wait", "--server", &server.base])
        .env_remove("SUNFARM_TOKEN")
        .current_dir(dir.path())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .kill_on_drop(true)
        .spawn()
        .unwrap();
    // The job appears, renders a few buckets, and is canceled from outside.
    let id = loop {
        let r = server
            .req(reqwest::Method::GET, "/v1/jobs")
            .send()
            .await
            .unwrap();
        let page: serde_json::Value = r.json().await.unwrap();
        if let Some(job) = page["jobs"].as_array().unwrap().first() {
            break job["id"].as_str().unwrap().to_string();
        }
        tokio::time::sleep(std::time::Duration::from_millis(20)).await;
    };
    server
        .wait_job(&id, std::time::Duration::from_secs(60), |j| {
            j["buckets_done"].as_i64().unwrap() >= 3
        })
        .await;
    let r = server
        .req(reqwest::Method::POST, &format!("/v1/jobs/{id}/cancel"))
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 200);
    let out = tokio::time::timeout(std::time::Duration::from_secs(30), child.wait_with_output())
        .await
        .expect("submit --wait did not end after the cancel")
        .unwrap();
    assert_eq!(out.status.code(), Some(1), "{}", describe(&out));
    assert_eq!(String::from_utf8_lossy(&out.stdout).trim(), id);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains(&format!("job {id} ended canceled")),
        "{stderr}"
    );
    assert!(!dir.path().join("slow.exr").exists());
    server.stop().await;
}
