//! `sunfarm submit 'shot.####.sc' --frames 1-240 [--wait] [-o 'out/shot.####.exr']`:
//! every frame file is parsed here first (a missing or broken frame stops
//! before anything is sent), the files the frames use are collected once
//! each (a shared include or texture is sent once, not per frame), and the
//! sequence goes up as one multipart job. With `--wait` or `-o` the job is
//! followed over its event stream with one progress bar over all buckets,
//! and each frame is downloaded to the output pattern as soon as its `frame`
//! event arrives.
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

/// Downloads frame `frame` to the output pattern, once.
async fn fetch_frame(
    client: &Client,
    id: &str,
    frame: i64,
    output: &FramePattern,
    kind: &str,
    fetched: &mut BTreeSet<i64>,
) -> Result<(), Failure> {
    if !fetched.insert(frame) {
        return Ok(());
    }
    let path = PathBuf::from(output.file(frame));
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        tokio::fs::create_dir_all(dir).await?;
    }
    let route = format!("/v1/jobs/{id}/frames/{frame}/{kind}");
    download_from(client, &route, &path).await?;
    Ok(())
}

#[derive(Debug, Deserialize)]
struct FrameEvent {
    frame: i64,
}

#[derive(Debug, Deserialize)]
struct BucketEvent {
    buckets_done: u64,
    buckets_total: u64,
}

/// Follows the job's event stream, downloading each frame as its `frame`
/// event arrives; when the stream ends (job over, server restarting) the
/// frame list says what is still missing. Ends with the job.
async fn follow_and_download(
    client: &Client,
    job: Job,
    output: &FramePattern,
) -> Result<Job, Failure> {
    use eventsource_stream::Eventsource;
    use futures_util::StreamExt;
    let bar = progress_bar(&job);
    let kind = result_kind(Path::new(&output.file(0)))?;
    let id = job.id.clone();
    let mut fetched = BTreeSet::new();
    let last = loop {
        let stream = client
            .send(
                client
                    .request(reqwest::Method::GET, &format!("/v1/jobs/{id}/events"))
                    .header(reqwest::header::ACCEPT, "text/event-stream"),
            )
            .await;
        if let Ok(res) = stream {
            // Frames done before the stream opened, then each as it finishes.
            for frame in done_frames(client, &id).await? {
                fetch_frame(client, &id, frame, output, kind, &mut fetched).await?;
            }
            let mut events = res.bytes_stream().eventsource();
            while let Some(Ok(event)) = events.next().await {
                match event.event.as_str() {
                    "frame" => {
                        if let Ok(f) = serde_json::from_str::<FrameEvent>(&event.data) {
                            fetch_frame(client, &id, f.frame, output, kind, &mut fetched).await?;
                            bar.set_message(format!("{} frames", fetched.len()));
                        }
                    }
                    "bucket" => {
                        if let Ok(b) = serde_json::from_str::<BucketEvent>(&event.data) {
                            bar.set_length(b.buckets_total.max(1));
                            bar.set_position(b.buckets_done);
                        }
                    }
                    "deleted" => {
                        bar.abandon_with_message("deleted");
                        return Err(Failure::new(format!("job {id} was deleted")));
                    }
                    _ => {}
                }
            }
        }
        // The stream ended: catch up from the frame list and the job.
        let job = client.job(&id).await?;
        for frame in done_frames(client, &id).await? {
            fetch_frame(client, &id, frame, output, kind, &mut fetched).await?;
        }
        bar.set_length(job.buckets_total.max(1));
        bar.set_position(job.buckets_done);
        if is_final(&job.status) {
            break job;
        }
        tokio::time::sleep(Duration::from_secs(1)).await;
    };
    bar.finish_with_message(last.status.clone());
    Ok(last)
}
