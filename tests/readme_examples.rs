//! The README's server examples run as written against a live server, so the
//! README cannot drift from the API.
//!
//! Every ```sh block of README.md that talks to the server (it names
//! `http://127.0.0.1:8080` or runs `sunfarm submit`) is taken apart into its
//! commands (lines joined at a trailing `\`, comments dropped), and each
//! command runs in `bash` against a real server on port 0: the address is
//! the only thing substituted. The commands run from a scratch folder where
//! `tests/` leads to the repository's, so the README's relative paths
//! resolve and nothing is written into the checkout; `sunfarm` is the binary
//! under test. `$ID` is a completed job; for a block that reads a
//! sequence's frames (`/frames`, `images.tar`), a completed sequence of
//! `tests/scenes/sequence`; for a block that cancels or deletes, a job still
//! waiting to render; `$NEXT_CURSOR` is a real cursor;
//! `$SUNFARM_TOKEN` is set (the server has no token, so it is ignored).
//! The blocks of `sunfarm check` commands run too (they are cheap).
//!
//! A command passes when it exits 0 and, for `curl`, every answer was 2xx
//! (a `.curlrc` makes curl write each status to stderr); `curl -C -` may
//! also get 416, the answer for a download that is already complete. A
//! block the test must not run is marked with `<!-- readme-test: skip -->`
//! on the line before its fence; no block is marked today. A job object
//! printed by a command is compared with the README's sample JSON after the
//! block (name, status, priority, size and bucket count).
use crate::common;

use common::*;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::time::Duration;

const SKIP_MARK: &str = "<!-- readme-test: skip -->";
const README_SERVER: &str = "127.0.0.1:8080";
const CURL_STATUS: &str = "readme-test: HTTP ";

/// A fenced block of README.md: its first line (1-based) and its text.
struct Block {
    line: usize,
    lang: String,
    text: String,
    skipped: bool,
}

fn blocks(readme: &str) -> Vec<Block> {
    let lines: Vec<&str> = readme.lines().collect();
    let mut out = Vec::new();
    let mut i = 0;
    while i < lines.len() {
        let Some(lang) = lines[i].trim_start().strip_prefix("```") else {
            i += 1;
            continue;
        };
        let skipped = lines[..i]
            .iter()
            .rev()
            .find(|l| !l.trim().is_empty())
            .is_some_and(|l| l.trim() == SKIP_MARK);
        let start = i + 1;
        let mut end = start;
        while end < lines.len() && lines[end].trim_start() != "```" {
            end += 1;
        }
        out.push(Block {
            line: i + 1,
            lang: lang.trim().to_string(),
            text: lines[start..end.min(lines.len())].join("\n"),
            skipped,
        });
        i = end + 1;
    }
    out
}

fn talks_to_the_server(b: &Block) -> bool {
    b.lang == "sh"
        && (b.text.contains(&format!("http://{README_SERVER}"))
            || b.text.contains("sunfarm submit"))
}

/// A block of `sunfarm check` commands only: cheap, so it runs too (its
/// scene paths must exist).
fn checks_scenes(b: &Block) -> bool {
    let c = commands(&b.text);
    b.lang == "sh" && !c.is_empty() && c.iter().all(|c| c.starts_with("sunfarm check "))
}

/// The commands of a shell block: continued lines joined, blank lines and
/// comment lines dropped.
fn commands(block: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut current = String::new();
    for line in block.lines() {
        if current.is_empty() && (line.trim().is_empty() || line.trim_start().starts_with('#')) {
            continue;
        }
        match line.trim_end().strip_suffix('\\') {
            Some(head) => {
                current.push_str(head);
                current.push(' ');
            }
            None => {
                current.push_str(line);
                out.push(std::mem::take(&mut current));
            }
        }
    }
    if !current.trim().is_empty() {
        out.push(current);
    }
    out
}

/// The scalar after `"key":` in a README sample (which is not quite JSON:
/// it elides with `...`).
fn sample_field(sample: &str, key: &str) -> Option<String> {
    let at = sample.find(&format!("\"{key}\":"))? + key.len() + 3;
    let rest = &sample[at..];
    let end = rest.find([',', '}', '\n']).unwrap_or(rest.len());
    Some(rest[..end].trim().trim_matches('"').to_string())
}

fn shown(v: &Value) -> String {
    match v {
        Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

/// The scratch folder the commands run in: `tests` leads to the
/// repository's, `bin/sunfarm` to the binary under test, and `.curlrc`
/// makes curl report every status on stderr.
fn scratch() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    let repo = Path::new(env!("CARGO_MANIFEST_DIR"));
    std::os::unix::fs::symlink(repo.join("tests"), dir.path().join("tests")).unwrap();
    std::fs::create_dir(dir.path().join("bin")).unwrap();
    std::os::unix::fs::symlink(sunfarm_bin(), dir.path().join("bin/sunfarm")).unwrap();
    std::fs::write(
        dir.path().join(".curlrc"),
        format!("write-out = \"%{{stderr}}{CURL_STATUS}%{{http_code}}\\n\"\nmax-time = 120\n"),
    )
    .unwrap();
    dir
}

struct Outcome {
    code: Option<i32>,
    stdout: String,
    stderr: String,
}

async fn run(command: &str, dir: &Path, env: &[(&str, String)]) -> Outcome {
    let path = format!(
        "{}:{}",
        dir.join("bin").display(),
        std::env::var("PATH").unwrap_or_default()
    );
    let mut c = tokio::process::Command::new("bash");
    c.args(["-o", "pipefail", "-c", command])
        .current_dir(dir)
        .env("PATH", path)
        .env("CURL_HOME", dir)
        .env_remove("SUNFARM_SERVER")
        .env_remove("SUNFARM_TOKEN")
        .kill_on_drop(true);
    for (k, v) in env {
        c.env(k, v);
    }
    let out = tokio::time::timeout(Duration::from_secs(180), c.output())
        .await
        .unwrap_or_else(|_| panic!("ran over 3 minutes: {command}"))
        .unwrap();
    Outcome {
        code: out.status.code(),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    }
}

/// Removes every job that is not finished, so the scenes the examples
/// submit do not keep the render threads from the next block's.
async fn drop_unfinished_jobs(server: &TestServer) {
    let page: Value = server
        .req(reqwest::Method::GET, "/v1/jobs?limit=100")
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    for job in page["jobs"].as_array().unwrap() {
        if matches!(job["status"].as_str(), Some("queued" | "rendering")) {
            let id = job["id"].as_str().unwrap();
            let r = server
                .req(reqwest::Method::DELETE, &format!("/v1/jobs/{id}"))
                .send()
                .await
                .unwrap();
            assert!(r.status().is_success(), "deleting {id}: {}", r.status());
        }
    }
}

/// Submits the example sequence (`tests/scenes/sequence`, frames 1-12) and
/// waits for it; returns its id.
async fn submit_sequence(server: &TestServer) -> String {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/scenes/sequence");
    let mut form = reqwest::multipart::Form::new()
        .text("scene_pattern", "shot.####.sc")
        .text("frames", "1-12");
    let mut stack = vec![root.clone()];
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
                continue;
            }
            let rel = path
                .strip_prefix(&root)
                .unwrap()
                .to_str()
                .unwrap()
                .to_string();
            let part =
                reqwest::multipart::Part::bytes(std::fs::read(&path).unwrap()).file_name(rel);
            form = form.part("asset", part);
        }
    }
    let r = server
        .req(reqwest::Method::POST, "/v1/jobs")
        .multipart(form)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), 201);
    let job: Value = r.json().await.unwrap();
    let id = shown(&job["id"]);
    server.wait_status(&id, "completed").await;
    id
}

#[test]
fn readme_blocks_are_found_and_split() {
    let b = blocks("x\n<!-- readme-test: skip -->\n```sh\ncurl a \\\n  b\n# c\n\ncurl d\n```\n```json\n{}\n```\n");
    assert_eq!(b.len(), 2);
    assert!(b[0].skipped && b[0].lang == "sh" && b[0].line == 3);
    assert!(!b[1].skipped && b[1].lang == "json");
    assert_eq!(commands(&b[0].text), ["curl a    b", "curl d"]);
    let sample = "{\"id\":\"x\",\"name\":\"bump demo\",\n \"width\":800,\"links\":{...}}";
    assert_eq!(sample_field(sample, "name").as_deref(), Some("bump demo"));
    assert_eq!(sample_field(sample, "width").as_deref(), Some("800"));
    assert_eq!(sample_field(sample, "height"), None);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn readme_server_examples_run_as_written() {
    let readme_path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("README.md");
    let readme = std::fs::read_to_string(&readme_path).unwrap();
    let all = blocks(&readme);
    let server_blocks: Vec<&Block> = all.iter().filter(|b| talks_to_the_server(b)).collect();
    let skipped = server_blocks.iter().filter(|b| b.skipped).count();
    assert!(
        server_blocks.len() >= 9,
        "only {} server blocks in README.md",
        server_blocks.len()
    );
    let check_blocks: Vec<&Block> = all.iter().filter(|b| checks_scenes(b)).collect();
    assert!(
        !check_blocks.is_empty(),
        "no `sunfarm check` block in README.md"
    );
    assert!(
        skipped <= 2,
        "{skipped} server blocks skipped: keep the list small"
    );

    let server = TestServer::start().await;
    let addr = server.base.trim_start_matches("http://").to_string();
    // Two finished jobs: `$ID`, and a second page for `$NEXT_CURSOR`.
    let first = server.submit_ok(&tiny_scene(), "?name=first").await;
    let done = server.submit_ok(&tiny_scene(), "?name=done").await;
    for job in [&first, &done] {
        server
            .wait_status(job["id"].as_str().unwrap(), "completed")
            .await;
    }
    let done_id = done["id"].as_str().unwrap().to_string();
    let sequence_id = submit_sequence(&server).await;
    let page: Value = server
        .req(reqwest::Method::GET, "/v1/jobs?limit=1")
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    let cursor = shown(&page["next_cursor"]);
    assert!(!cursor.is_empty() && cursor != "null", "{page}");

    let dir = scratch();
    let mut ran = 0;
    let mut samples_checked = 0;
    for block in check_blocks.iter().chain(&server_blocks) {
        if block.skipped {
            continue;
        }
        let id = if block.text.contains("/cancel") || block.text.contains("-X DELETE") {
            // Still waiting: 640x480 at 16 samples per pixel takes a while.
            let job = server
                .submit_ok(&slow_scene(640, 480), "?name=waiting&priority=0")
                .await;
            shown(&job["id"])
        } else if block.text.contains("/frames") || block.text.contains("images.tar") {
            sequence_id.clone()
        } else {
            done_id.clone()
        };
        let env = [
            ("ID", id),
            ("NEXT_CURSOR", cursor.clone()),
            ("SUNFARM_TOKEN", "readme-test-token".to_string()),
            ("SUNFARM_SERVER", server.base.clone()),
        ];
        // The README's sample answer right after this block, if any.
        let sample = all
            .iter()
            .skip_while(|b| b.line <= block.line)
            .take_while(|b| b.lang != "sh")
            .find(|b| b.lang == "json");
        for command in commands(&block.text) {
            let command = command.replace(README_SERVER, &addr);
            let what = format!("README.md:{}: {command}", block.line);
            let out = run(&command, dir.path(), &env).await;
            let report = format!(
                "{what}\nexit {:?}\nstdout:\n{}\nstderr:\n{}",
                out.code, out.stdout, out.stderr
            );
            eprintln!("ran {what}");
            assert_eq!(out.code, Some(0), "{report}");
            if command.trim_start().starts_with("curl ") {
                let codes: Vec<u16> = out
                    .stderr
                    .lines()
                    .filter_map(|l| l.strip_prefix(CURL_STATUS)?.trim().parse().ok())
                    .collect();
                assert!(!codes.is_empty(), "no answer: {report}");
                let resume = command.contains(" -C - ");
                for c in codes {
                    assert!(
                        (200..300).contains(&c) || (resume && c == 416),
                        "HTTP {c}: {report}"
                    );
                }
            }
            if let (Some(sample), Ok(job)) = (sample, serde_json::from_str::<Value>(&out.stdout)) {
                if job.get("buckets_total").is_some() {
                    for key in [
                        "name",
                        "status",
                        "priority",
                        "width",
                        "height",
                        "buckets_total",
                    ] {
                        if let Some(want) = sample_field(&sample.text, key) {
                            assert_eq!(
                                shown(&job[key]),
                                want,
                                "README.md:{}: the sample's {key} differs from the answer: {report}",
                                sample.line
                            );
                        }
                    }
                    samples_checked += 1;
                }
            }
            ran += 1;
        }
        drop_unfinished_jobs(&server).await;
    }
    assert!(ran >= 20, "only {ran} commands ran");
    assert!(samples_checked >= 1, "no sample answer was compared");
    // What the download examples wrote is what the server serves.
    let (_, exr) = server
        .get_bytes(&format!("/v1/jobs/{done_id}/image.exr"))
        .await;
    assert_eq!(std::fs::read(dir.path().join("image.exr")).unwrap(), exr);
    assert!(dir.path().join("out.exr").is_file() && dir.path().join("out.png").is_file());
    server.stop().await;
}
