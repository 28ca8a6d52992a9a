//! `sunfarm submit 'shot.####.sc' --frames 1-240 [--wait] [-o 'out/shot.####.exr']`:
//! every frame file is parsed here first (a missing or broken frame stops
//! before anything is sent), the files the frames use are collected once
//! each (a shared include or texture is sent once, not per frame), and the
//! sequence goes up as one multipart job. With `--wait` or `-o` the job is
//! followed with one progress bar over all buckets, and each frame is
//! downloaded to the output pattern as soon as it is done.
use super::blob_upload::{submit_by_reference, UploadFile};
use super::submit::{
    download_from, is_final, print_warnings, progress_bar, result_kind, text_fields, Client,
    Failure, Job, SubmitArgs,
};
use crate::sequence::{parse_frames, FramePattern};
use reqwest::multipart::Form;
use serde::Deserialize;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// Most frames one submission sends (the server's default `--max-frames`).
const MAX_FRAMES: u64 = 10_000;

#[derive(Debug, Deserialize)]
struct FramePage {
    frames: Vec<FrameItem>,
    next_cursor: Option<i64>,
}

#[derive(Debug, Deserialize)]
struct FrameItem {
    frame: i64,
    status: String,
}

/// The pattern's folder (the upload root) and its file-name pattern.
fn split_pattern(scene: &Path) -> Result<(PathBuf, FramePattern), Failure> {
    let name = scene
        .file_name()
        .and_then(|n| n.to_str())
        .ok_or_else(|| Failure::new(format!("{}: not a frame pattern", scene.display())))?;
    let pattern = FramePattern::parse(name).map_err(|e| Failure::new(e.to_string()))?;
    let root = scene
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."))
        .to_path_buf();
    Ok((root, pattern))
}

/// The frame files and every file they use, each once: the name to send
/// (relative to `root`) and the local path.
fn files_of(
    root: &Path,
    pattern: &FramePattern,
    frames: &[i64],
) -> Result<BTreeMap<String, PathBuf>, Failure> {
    let mut files = BTreeMap::new();
    for &frame in frames {
        let file = pattern.file(frame);
        let path = root.join(&file);
        let scene = crate::scene::parse_file(&path)
            .map_err(|e| Failure::new(format!("frame {frame}: {e}")))?;
        files.insert(file, path);
        for asset in &scene.files {
            files
                .entry(asset.to_string())
                .or_insert_with(|| crate::scene::resolve_in(root, asset));
        }
    }
    Ok(files)
}

pub(super) async fn submit(args: SubmitArgs, spec: &str) -> Result<bool, Failure> {
    let (root, pattern) = split_pattern(&args.scene)?;
    let frames = parse_frames(spec, MAX_FRAMES).map_err(|e| Failure::new(e.to_string()))?;
    let output = match (&args.output, args.wait) {
        (Some(o), _) => Some(
            FramePattern::parse(&o.to_string_lossy())
                .map_err(|e| Failure::new(format!("-o: {e}")))?,
        ),
        (None, true) => Some(pattern.with_extension("exr")),
        (None, false) => None,
    };
    if let Some(o) = &output {
        result_kind(Path::new(&o.file(0)))?;
    }
    let files = files_of(&root, &pattern, &frames)?;
    let uploads: Vec<UploadFile> = files
        .iter()
        .map(|(rel, path)| UploadFile {
            part: "asset",
            rel: rel.clone(),
            path: path.clone(),
        })
        .collect();
    let client = Client::new(&args.server, args.token.clone())?;
    let fields = |form: Form| {
        let form = form
            .text("scene_pattern", pattern.to_string())
            .text("frames", spec.to_string());
        text_fields(&args, form)
    };
    let (job, sent): (Job, _) = submit_by_reference(&client, &uploads, fields).await?;
    println!("{}", job.id);
    eprintln!("{sent}");
    eprintln!(
        "submitted {} as job {} ({} frames, {} files)",
        job.name,
        job.id,
        frames.len(),
        files.len()
    );
    print_warnings(&job);
    let Some(output) = output else {
        return Ok(true);
    };
    let job = follow_and_download(&client, job, &output).await?;
    match job.status.as_str() {
        "completed" => {
            eprintln!("completed{}; wrote {} frames", job.wall(), frames.len());
            Ok(true)
        }
        "failed" => {
            let why = job.error.as_deref().unwrap_or("no reason given");
            eprintln!("job {} failed{}: {why}", job.id, job.wall());
            Ok(false)
        }
        other => {
            eprintln!("job {} ended {other}", job.id);
            Ok(false)
        }
    }
}

/// Frames that are done, in frame order.
async fn done_frames(client: &Client, id: &str) -> Result<Vec<i64>, Failure> {
    let mut done = Vec::new();
    let mut cursor = Some(0);
    while let Some(c) = cursor {
        let res = client
            .send(client.request(
                reqwest::Method::GET,
                &format!("/v1/jobs/{id}/frames?limit=1000&cursor={c}"),
            ))
            .await?;
        let page: FramePage = res.json().await?;
        done.extend(
            page.frames
                .iter()
                .filter(|f| f.status == "done")
                .map(|f| f.frame),
        );
        cursor = page.next_cursor;
    }
    Ok(done)
}

/// Polls the job, downloading each frame once it is done, until the job ends.
async fn follow_and_download(
    client: &Client,
    job: Job,
    output: &FramePattern,
) -> Result<Job, Failure> {
    let bar = progress_bar(&job);
    let kind = result_kind(Path::new(&output.file(0)))?;
    let mut fetched = BTreeSet::new();
    let mut last = job;
    loop {
        let ended = is_final(&last.status);
        for frame in done_frames(client, &last.id).await? {
            if fetched.insert(frame) {
                let path = PathBuf::from(output.file(frame));
                if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
                    tokio::fs::create_dir_all(dir).await?;
                }
                let route = format!("/v1/jobs/{}/frames/{frame}/{kind}", last.id);
                download_from(client, &route, &path).await?;
            }
        }
        if ended {
            break;
        }
        tokio::time::sleep(Duration::from_millis(300)).await;
        last = client.job(&last.id).await?;
        bar.set_length(last.buckets_total.max(1));
        bar.set_position(last.buckets_done);
        bar.set_message(format!("{} {}", last.status, fetched.len()));
    }
    bar.finish_with_message(last.status.clone());
    Ok(last)
}
