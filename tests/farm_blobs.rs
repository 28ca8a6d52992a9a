//! Content-addressed assets against a real server (SQLite, file storage):
//! the files of jobs are stored once by SHA-256 and shared between jobs,
//! `HEAD`/`PUT /v1/blobs/{sha256}` (hash checked, size bounded), submissions
//! naming files by reference (multipart and tar), blobs removed with their
//! last job (also while a submission races the deletion), and `sunfarm
//! submit` sending only the files the server lacks. Also: each frame's EXR
//! carries its own camera.
use crate::common;

use common::*;
use serde_json::Value;
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};
use std::time::Duration;
use sunfarm::api::ApiConfig;

fn example_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/scenes/sequence")
}

/// The files frames 1-2 of the example use: (path, bytes).
fn two_frames() -> Vec<(String, Vec<u8>)> {
    [
        "shot.0001.sc",
        "shot.0002.sc",
        "orbit.inc.sc",
        "textures/brick.jpg",
    ]
    .iter()
    .map(|rel| {
        (
            rel.to_string(),
            std::fs::read(example_dir().join(rel)).unwrap(),
        )
    })
    .collect()
}

fn sha(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// A sequence form of frames 1-2; each file whole or, where `by_ref`
/// says so, as an `asset_ref` naming its hash.
fn form(files: &[(String, Vec<u8>)], by_ref: impl Fn(&str) -> bool) -> reqwest::multipart::Form {
    let mut form = reqwest::multipart::Form::new()
        .text("scene_pattern", "shot.####.sc")
        .text("frames", "1-2");
    for (rel, bytes) in files {
        form = if by_ref(rel) {
            form.part(
                "asset_ref",
                reqwest::multipart::Part::text(sha(bytes)).file_name(rel.clone()),
            )
        } else {
            form.part(
                "asset",
                reqwest::multipart::Part::bytes(bytes.clone()).file_name(rel.clone()),
            )
        };
    }
    form
}

async fn post(server: &TestServer, form: reqwest::multipart::Form) -> (u16, Value) {
    let r = server
        .req(reqwest::Method::POST, "/v1/jobs")
        .multipart(form)
        .send()
        .await
        .unwrap();
    (r.status().as_u16(), r.json().await.unwrap_or_default())
}

async fn head(server: &TestServer, sha: &str) -> u16 {
    server
        .req(reqwest::Method::HEAD, &format!("/v1/blobs/{sha}"))
        .send()
        .await
        .unwrap()
        .status()
        .as_u16()
}

async fn put(server: &TestServer, sha: &str, body: Vec<u8>) -> (u16, Value) {
    let r = server
        .req(reqwest::Method::PUT, &format!("/v1/blobs/{sha}"))
        .body(body)
        .send()
        .await
        .unwrap();
    (r.status().as_u16(), r.json().await.unwrap_or_default())
}

async fn delete(server: &TestServer, id: &str) {
    let r = server
        .req(reqwest::Method::DELETE, &format!("/v1/jobs/{id}"))
        .send()
        .await
        .unwrap();
    let status = r.status();
    assert_eq!(
        status,
        204,
        "DELETE {id}: {}",
        r.text().await.unwrap_or_default()
    );
}

/// Regular files under `DATA/blobs/` (spooled uploads aside).
fn stored_blobs(data: &Path) -> Vec<PathBuf> {
    let root = data.join("blobs");
    let mut out = Vec::new();
    for dir in std::fs::read_dir(&root).into_iter().flatten().flatten() {
        if dir.file_name() == "incoming" {
            continue;
        }
        for f in std::fs::read_dir(dir.path())
            .into_iter()
            .flatten()
            .flatten()
        {
            out.push(f.path());
        }
    }
    out.sort();
    out
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn two_jobs_share_their_files_and_deleting_both_removes_the_blobs() {
    let server = TestServer::start().await;
    let files = two_frames();
    let (s1, one) = post(&server, form(&files, |_| false)).await;
    assert_eq!(s1, 201, "{one}");
    let (s2, two) = post(&server, form(&files, |_| false)).await;
    assert_eq!(s2, 201, "{two}");
    let received = server.metric("sunfarm_blob_bytes_received_total").await;
    let total: usize = files.iter().map(|(_, b)| b.len()).sum();
    assert_eq!(received, (2 * total) as f64, "both uploads sent every byte");

    // Stored once each: one blob file per distinct file, linked into both jobs.
    let blobs = stored_blobs(&server.data_dir());
    assert_eq!(blobs.len(), files.len(), "{blobs:?}");
    #[cfg(unix)]
    for blob in &blobs {
        use std::os::unix::fs::MetadataExt;
        let links = std::fs::metadata(blob).unwrap().nlink();
        assert_eq!(links, 3, "{} is not shared by both jobs", blob.display());
    }
    for (_, bytes) in &files {
        assert_eq!(head(&server, &sha(bytes)).await, 200);
    }
    let (one, two) = (one["id"].as_str().unwrap(), two["id"].as_str().unwrap());
    server.wait_status(two, "completed").await;

    delete(&server, one).await;
    for (rel, bytes) in &files {
        assert_eq!(
            head(&server, &sha(bytes)).await,
            200,
            "{rel} went with one job"
        );
    }
    // The remaining job still reads its files (they are its own links).
    let (status, _) = server
        .get_bytes(&format!("/v1/jobs/{two}/frames/2/image.exr"))
        .await;
    assert_eq!(status, 200);
    delete(&server, two).await;
    for (rel, bytes) in &files {
        assert_eq!(
            head(&server, &sha(bytes)).await,
            404,
            "{rel} outlived its jobs"
        );
    }
    assert!(stored_blobs(&server.data_dir()).is_empty());
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn put_checks_the_hash_and_size_and_references_replace_files() {
    let server = TestServer::start_with(
        |_| {},
        ApiConfig {
            max_upload_bytes: 1 << 20,
            ..ApiConfig::default()
        },
    )
    .await;
    let files = two_frames();
    let (_, texture) = files.iter().find(|(r, _)| r.ends_with(".jpg")).unwrap();
    let tex_sha = sha(texture);

    // Names and hashes are checked; nothing is kept from a bad upload.
    assert_eq!(head(&server, "not-a-hash").await, 400);
    assert_eq!(
        put(&server, &tex_sha.to_uppercase(), texture.clone())
            .await
            .0,
        400
    );
    let (status, body) = put(&server, &tex_sha, b"other bytes".to_vec()).await;
    assert_eq!(status, 400, "{body}");
    assert!(body["error"]["message"]
        .as_str()
        .unwrap()
        .contains("SHA-256"));
    assert_eq!(head(&server, &tex_sha).await, 404);
    let big = vec![7u8; (1 << 20) + 1];
    assert_eq!(put(&server, &sha(&big), big).await.0, 413);

    // A reference to a blob the server lacks is a 409 naming it.
    let is_texture = |rel: &str| rel.ends_with(".jpg");
    let (status, body) = post(&server, form(&files, is_texture)).await;
    assert_eq!(status, 409, "{body}");
    assert!(body["error"]["message"]
        .as_str()
        .unwrap()
        .contains(&tex_sha));
    let (status, body) = post(
        &server,
        reqwest::multipart::Form::new().part(
            "scene_ref",
            reqwest::multipart::Part::text("zz").file_name("a.sc"),
        ),
    )
    .await;
    assert_eq!(status, 400, "{body}");

    let (status, body) = put(&server, &tex_sha, texture.clone()).await;
    assert_eq!(status, 201, "{body}");
    assert_eq!(body["size"], texture.len());
    assert_eq!(
        put(&server, &tex_sha, Vec::new()).await.0,
        200,
        "already there"
    );
    assert_eq!(head(&server, &tex_sha).await, 200);

    let before = server.metric("sunfarm_blob_bytes_received_total").await;
    let (status, by_ref) = post(&server, form(&files, is_texture)).await;
    assert_eq!(status, 201, "{by_ref}");
    let after = server.metric("sunfarm_blob_bytes_received_total").await;
    let others: usize = files
        .iter()
        .filter(|(r, _)| !is_texture(r))
        .map(|(_, b)| b.len())
        .sum();
    assert_eq!(
        after - before,
        others as f64,
        "the texture was not sent again"
    );

    // The same in a tar body: the texture as an empty entry naming its blob.
    let tar = tar_with_reference(&files, "textures/brick.jpg", &tex_sha);
    let r = server
        .req(
            reqwest::Method::POST,
            "/v1/jobs?scene_pattern=shot.%23%23%23%23.sc&frames=1-2",
        )
        .header("content-type", "application/x-tar")
        .body(tar)
        .send()
        .await
        .unwrap();
    let status = r.status().as_u16();
    let by_tar: Value = r.json().await.unwrap();
    assert_eq!(status, 201, "{by_tar}");

    // Both render exactly what the whole files render.
    let (whole_status, whole) = post(&server, form(&files, |_| false)).await;
    assert_eq!(whole_status, 201, "{whole}");
    let mut images = Vec::new();
    for job in [&by_ref, &by_tar, &whole] {
        let id = job["id"].as_str().unwrap();
        server.wait_status(id, "completed").await;
        let (status, exr) = server
            .get_bytes(&format!("/v1/jobs/{id}/frames/2/image.exr"))
            .await;
        assert_eq!(status, 200);
        images.push(decode_exr(&exr).2);
    }
    assert!(images[0] == images[2] && images[1] == images[2]);

    // Each frame's EXR header carries that frame's own camera: its eye maps
    // to the camera's origin.
    let id = whole["id"].as_str().unwrap();
    let dir = tempfile::tempdir().unwrap();
    for n in 1..=2 {
        let (_, exr) = server
            .get_bytes(&format!("/v1/jobs/{id}/frames/{n}/image.exr"))
            .await;
        let path = dir.path().join(format!("{n}.exr"));
        std::fs::write(&path, &exr).unwrap();
        let meta = exr::meta::MetaData::read_from_file(&path, false).unwrap();
        let m = meta.headers[0]
            .own_attributes
            .world_to_camera
            .unwrap_or_else(|| panic!("frame {n} has no camera"));
        let text = String::from_utf8(files[n - 1].1.clone()).unwrap();
        let eye: Vec<f32> = text
            .lines()
            .find_map(|l| l.trim().strip_prefix("eye "))
            .unwrap()
            .split_whitespace()
            .map(|v| v.parse().unwrap())
            .collect();
        let at = (0..3)
            .map(|col| (0..3).map(|row| eye[row] * m[row * 4 + col]).sum::<f32>() + m[12 + col])
            .collect::<Vec<_>>();
        assert!(
            at.iter().all(|v| v.abs() < 1e-3),
            "frame {n}: eye at {at:?}"
        );
    }
    server.stop().await;
}

/// A ustar header block for `name` of `size` bytes and `kind`.
fn tar_header(name: &str, size: usize, kind: u8) -> [u8; 512] {
    let mut h = [0u8; 512];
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
    let sum: u32 = h.iter().map(|b| *b as u32).sum();
    h[148..156].copy_from_slice(format!("{sum:06o}\0 ").as_bytes());
    h
}

fn push_entry(out: &mut Vec<u8>, name: &str, data: &[u8], kind: u8) {
    out.extend_from_slice(&tar_header(name, data.len(), kind));
    out.extend_from_slice(data);
    out.resize(out.len().div_ceil(512) * 512, 0);
}

/// A tar of `files` in which `reference` is an empty entry whose pax header
/// names blob `sha`.
fn tar_with_reference(files: &[(String, Vec<u8>)], reference: &str, sha: &str) -> Vec<u8> {
    let mut out = Vec::new();
    for (rel, bytes) in files {
        if rel == reference {
            let body = format!("SUNFARM.sha256={sha}\n");
            // The record's length counts its own digits: "88 " + body.
            let record = format!("{} {body}", body.len() + 3);
            push_entry(&mut out, "PaxHeader", record.as_bytes(), b'x');
            push_entry(&mut out, rel, &[], b'0');
        } else {
            push_entry(&mut out, rel, bytes, b'0');
        }
    }
    out.extend_from_slice(&[0u8; 1024]);
    out
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_reference_racing_the_deletion_of_its_last_job_never_loses_the_blob() {
    let server = TestServer::start().await;
    let files = two_frames();
    for round in 0..4 {
        let (status, first) = post(&server, form(&files, |_| false)).await;
        assert_eq!(status, 201, "{first}");
        let id = first["id"].as_str().unwrap().to_string();
        // The only job holding the files is deleted while another names them.
        let (second, ()) = tokio::join!(post(&server, form(&files, |_| true)), async {
            tokio::time::sleep(Duration::from_millis(round * 3)).await;
            delete(&server, &id).await;
        });
        match second {
            (201, job) => {
                let id = job["id"].as_str().unwrap();
                for (rel, bytes) in &files {
                    assert_eq!(head(&server, &sha(bytes)).await, 200, "{rel} lost");
                }
                server.wait_status(id, "completed").await;
                delete(&server, id).await;
            }
            (409, body) => assert!(body["error"]["message"]
                .as_str()
                .unwrap()
                .contains("PUT /v1/blobs/")),
            (status, body) => panic!("round {round}: {status} {body}"),
        }
        for (rel, bytes) in &files {
            assert_eq!(
                head(&server, &sha(bytes)).await,
                404,
                "{rel} outlived its jobs"
            );
        }
        assert!(stored_blobs(&server.data_dir()).is_empty());
    }
    server.stop().await;
}

async fn cli_submit(server: &TestServer, dir: &Path) -> String {
    let out = tokio::process::Command::new(sunfarm_bin())
        .args(["submit", "shot.####.sc", "--frames", "1-12"])
        .env("SUNFARM_SERVER", &server.base)
        .current_dir(dir)
        .output()
        .await
        .expect("running sunfarm submit");
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "{stderr}");
    stderr
}

/// `uploaded N bytes in K files, M already on the server` → (N, K, M).
fn sent(stderr: &str) -> (u64, u64, u64) {
    let line = stderr
        .lines()
        .find(|l| l.starts_with("uploaded "))
        .unwrap_or_else(|| panic!("no upload summary in {stderr}"));
    let n: Vec<u64> = line
        .split(|c: char| !c.is_ascii_digit())
        .filter_map(|w| w.parse().ok())
        .collect();
    (n[0], n[1], n[2])
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_second_cli_submission_sends_no_unchanged_file() {
    let server = TestServer::start().await;
    let shot = tempfile::tempdir().unwrap();
    for entry in walk(&example_dir()) {
        let rel = entry.strip_prefix(example_dir()).unwrap();
        let dest = shot.path().join(rel);
        std::fs::create_dir_all(dest.parent().unwrap()).unwrap();
        std::fs::copy(&entry, &dest).unwrap();
    }
    let first = cli_submit(&server, shot.path()).await;
    let (bytes, files, skipped) = sent(&first);
    assert_eq!((files, skipped), (14, 0), "{first}");
    let received = server.metric("sunfarm_blob_bytes_received_total").await;
    assert_eq!(received, bytes as f64);

    let second = cli_submit(&server, shot.path()).await;
    assert_eq!(sent(&second), (0, 0, 14), "{second}");
    let again = server.metric("sunfarm_blob_bytes_received_total").await;
    assert_eq!(again, received, "the server received file bytes again");

    // One frame changed: only that file goes up.
    let frame = shot.path().join("shot.0007.sc");
    let mut text = std::fs::read_to_string(&frame).unwrap();
    text.push_str("\n% changed\n");
    std::fs::write(&frame, &text).unwrap();
    let third = cli_submit(&server, shot.path()).await;
    assert_eq!(sent(&third), (text.len() as u64, 1, 13), "{third}");
    eprintln!("first: {first}\nsecond: {second}\nthird: {third}");
    server.stop().await;
}

fn walk(root: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(&dir).unwrap().flatten() {
            let path = entry.path();
            if path.is_dir() {
                stack.push(path);
            } else {
                out.push(path);
            }
        }
    }
    out
}
