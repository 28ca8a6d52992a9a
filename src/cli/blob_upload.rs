//! `sunfarm submit` sends each file's bytes at most once per server: every
//! file is hashed here, the server is asked (`HEAD /v1/blobs/{sha256}`)
//! whether it has it, only missing ones are uploaded (`PUT`), and the job
//! names every file by reference (`scene_ref`/`asset_ref` parts). A second
//! submission of unchanged files sends no file content at all.
use super::submit::{Client, Failure, Job};
use reqwest::multipart::{Form, Part};
use std::path::PathBuf;

/// One file of a submission: the multipart part it replaces (`scene` or
/// `asset`), its path as the server sees it, and where it is here.
pub(super) struct UploadFile {
    pub part: &'static str,
    pub rel: String,
    pub path: PathBuf,
}

/// What a submission sent.
#[derive(Debug, Default, Clone, Copy)]
pub(super) struct Sent {
    /// File content bytes uploaded.
    pub bytes: u64,
    /// Files uploaded.
    pub files: usize,
    /// Files the server already had.
    pub skipped: usize,
}

impl std::fmt::Display for Sent {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "uploaded {} bytes in {} file{}, {} already on the server",
            self.bytes,
            self.files,
            if self.files == 1 { "" } else { "s" },
            self.skipped
        )
    }
}

/// Whether the server has blob `sha256`.
async fn server_has(client: &Client, sha256: &str) -> Result<bool, Failure> {
    let route = format!("/v1/blobs/{sha256}");
    let res = client
        .send_any(client.request(reqwest::Method::HEAD, &route))
        .await?;
    match res.status() {
        s if s.is_success() => Ok(true),
        reqwest::StatusCode::NOT_FOUND => Ok(false),
        s => Err(Failure::new(format!(
            "the server answered {s} to HEAD {route}"
        ))),
    }
}

/// Uploads the files the server lacks; returns each file's hash.
async fn upload_missing(
    client: &Client,
    files: &[UploadFile],
    sent: &mut Sent,
) -> Result<Vec<String>, Failure> {
    let mut hashes = Vec::with_capacity(files.len());
    for file in files {
        let path = file.path.clone();
        let (sha, _) = tokio::task::spawn_blocking(move || crate::farm::content::hash_file(&path))
            .await?
            .map_err(|e| Failure::new(format!("{}: {e}", file.path.display())))?;
        if server_has(client, &sha).await? {
            sent.skipped += 1;
        } else {
            let opened = tokio::fs::File::open(&file.path)
                .await
                .map_err(|e| Failure::new(format!("{}: {e}", file.path.display())))?;
            let len = opened.metadata().await?.len();
            let body = reqwest::Body::wrap_stream(tokio_util::io::ReaderStream::new(opened));
            client
                .send(
                    client
                        .request(reqwest::Method::PUT, &format!("/v1/blobs/{sha}"))
                        .header(reqwest::header::CONTENT_LENGTH, len)
                        .header(reqwest::header::CONTENT_TYPE, "application/octet-stream")
                        .body(body),
                )
                .await?;
            sent.bytes += len;
            sent.files += 1;
        }
        hashes.push(sha);
    }
    Ok(hashes)
}

/// Submits a job whose files are `files` and whose other parts `fields`
/// adds: uploads what the server lacks, then posts references. A blob
/// removed between the two (its last job deleted meanwhile) answers 409;
/// the upload is then done once more.
pub(super) async fn submit_by_reference(
    client: &Client,
    files: &[UploadFile],
    fields: impl Fn(Form) -> Form,
) -> Result<(Job, Sent), Failure> {
    let mut sent = Sent::default();
    let mut tries = 0;
    loop {
        tries += 1;
        let hashes = upload_missing(client, files, &mut sent).await?;
        let mut form = fields(Form::new());
        for (file, sha) in files.iter().zip(&hashes) {
            let part = Part::text(sha.clone()).file_name(file.rel.clone());
            let name = match file.part {
                "scene" => "scene_ref",
                _ => "asset_ref",
            };
            form = form.part(name, part);
        }
        let res = client
            .send(
                client
                    .request(reqwest::Method::POST, "/v1/jobs")
                    .multipart(form),
            )
            .await;
        match res {
            Ok(res) => return Ok((res.json().await?, sent)),
            Err(e) if tries < 2 && e.status() == Some(reqwest::StatusCode::CONFLICT) => {
                tracing::debug!("a blob went away before the submission; uploading again");
            }
            Err(e) => return Err(e),
        }
    }
}
