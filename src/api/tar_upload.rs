//! `POST /v1/jobs` with a tar body (`application/x-tar`, optionally gzip):
//! a whole scene folder in one request. The body is spooled to the job's
//! folder (at most `--max-upload-mb`), then unpacked on a blocking thread
//! with the limits of a multipart upload: entries (`--max-upload-parts`),
//! path depth and folders, and the unpacked size (`--max-upload-mb` again,
//! so a small gzip cannot unpack to gigabytes). Only regular files and
//! folders are accepted: links, devices, absolute paths and `..` are refused.
//! An empty file whose pax header has a `SUNFARM.sha256` record is a
//! reference to that blob (see `PUT /v1/blobs/{sha256}`), not an empty file.
use super::upload::{too_large, UploadLimits, UploadTracker};
use super::AppError;
use crate::farm::{sanitize_asset_path, Submission};
use std::io::{Read, Write};

const BLOCK: usize = 512;
/// Longest name a GNU long-name or pax record may give.
const MAX_NAME_BYTES: u64 = 4096;
/// Largest pax extended header read.
const MAX_PAX_BYTES: u64 = 64 * 1024;

/// What to unpack into a submission.
pub(super) struct TarPlan {
    /// The top-level scene's path in the archive (a one-image job).
    pub scene: Option<String>,
    pub limits: UploadLimits,
}

/// Unpacks the spooled archive at `spool` into `submission`; returns it.
pub(super) fn unpack(
    mut submission: Submission,
    spool: std::path::PathBuf,
    plan: TarPlan,
) -> Result<Submission, AppError> {
    let file = std::fs::File::open(&spool).map_err(io_internal)?;
    let mut head = [0u8; 2];
    let mut probe = std::io::BufReader::new(file);
    let gz = {
        use std::io::BufRead;
        let buf = probe.fill_buf().map_err(io_internal)?;
        head[..buf.len().min(2)].copy_from_slice(&buf[..buf.len().min(2)]);
        head == [0x1f, 0x8b]
    };
    let reader: Box<dyn Read> = if gz {
        Box::new(flate2::read::MultiGzDecoder::new(probe))
    } else {
        Box::new(probe)
    };
    // The unpacked size is bounded too: a gzip bomb stops at the limit.
    let mut reader = reader.take(plan.limits.max_upload_bytes.saturating_add(1));
    let unpacked = unpack_entries(&mut submission, &mut reader, &plan);
    let _ = std::fs::remove_file(&spool);
    unpacked?;
    if let Some(scene) = &plan.scene {
        if !submission.has_scene() {
            let shown: String = scene.chars().take(256).collect();
            return Err(AppError::BadRequest(format!(
                "the archive has no file {shown:?} (the 'scene' query parameter)"
            )));
        }
    }
    Ok(submission)
}

fn io_internal(e: std::io::Error) -> AppError {
    AppError::internal("reading the upload", e)
}

fn bad(message: impl Into<String>) -> AppError {
    AppError::BadRequest(format!("tar: {}", message.into()))
}

/// Reads exactly one block; `Ok(false)` at a clean end of input.
fn read_block(r: &mut impl Read, block: &mut [u8; BLOCK]) -> Result<bool, AppError> {
    let mut got = 0;
    while got < BLOCK {
        match r.read(&mut block[got..]) {
            Ok(0) => break,
            Ok(n) => got += n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(bad(format!("unreadable archive: {e}"))),
        }
    }
    match got {
        0 => Ok(false),
        BLOCK => Ok(true),
        _ => Err(bad("the archive ends inside a block")),
    }
}

/// An octal number field (NUL/space terminated); base-256 sizes are refused.
fn octal(field: &[u8]) -> Result<u64, AppError> {
    if field.first().is_some_and(|b| b & 0x80 != 0) {
        return Err(bad("base-256 numbers (files over 8 GiB) are not accepted"));
    }
    let text: Vec<u8> = field
        .iter()
        .copied()
        .skip_while(|b| *b == b' ')
        .take_while(|b| *b != 0 && *b != b' ')
        .collect();
    if text.is_empty() {
        return Ok(0);
    }
    let text = std::str::from_utf8(&text).map_err(|_| bad("a header number is not text"))?;
    u64::from_str_radix(text, 8).map_err(|_| bad(format!("bad header number {text:?}")))
}

fn text_field(field: &[u8]) -> Result<String, AppError> {
    let end = field.iter().position(|b| *b == 0).unwrap_or(field.len());
    String::from_utf8(field[..end].to_vec()).map_err(|_| bad("an entry name is not UTF-8"))
}

/// Reads `size` bytes of entry data (then its padding) into memory; only
/// for small metadata entries (long names, pax headers).
fn read_small(r: &mut impl Read, size: u64, max: u64) -> Result<Vec<u8>, AppError> {
    if size > max {
        return Err(bad(format!(
            "a metadata entry of {size} bytes (at most {max})"
        )));
    }
    let mut data = vec![0u8; size as usize];
    r.read_exact(&mut data)
        .map_err(|_| bad("the archive ends inside an entry"))?;
    skip_padding(r, size)?;
    Ok(data)
}

fn skip_padding(r: &mut impl Read, size: u64) -> Result<(), AppError> {
    let pad = (BLOCK as u64 - size % BLOCK as u64) % BLOCK as u64;
    let copied = std::io::copy(&mut r.take(pad), &mut std::io::sink())
        .map_err(|e| bad(format!("unreadable archive: {e}")))?;
    if copied != pad {
        return Err(bad("the archive ends inside an entry"));
    }
    Ok(())
}

/// The pax record naming the blob an (empty) entry stands for.
const PAX_BLOB: &[u8] = b"SUNFARM.sha256=";

/// The `path` and `SUNFARM.sha256` records of a pax extended header.
fn pax_records(data: &[u8]) -> Result<(Option<String>, Option<String>), AppError> {
    let mut rest = data;
    let mut path = None;
    let mut blob = None;
    while !rest.is_empty() {
        let space = rest
            .iter()
            .position(|b| *b == b' ')
            .ok_or_else(|| bad("malformed pax header"))?;
        let len: usize = std::str::from_utf8(&rest[..space])
            .ok()
            .and_then(|t| t.parse().ok())
            .filter(|&n: &usize| n > space + 1 && n <= rest.len())
            .ok_or_else(|| bad("malformed pax header"))?;
        let record = &rest[space + 1..len];
        let record = record.strip_suffix(b"\n").unwrap_or(record);
        if let Some(value) = record.strip_prefix(b"path=") {
            path = Some(
                String::from_utf8(value.to_vec()).map_err(|_| bad("a pax path is not UTF-8"))?,
            );
        }
        if let Some(value) = record.strip_prefix(PAX_BLOB) {
            blob = Some(String::from_utf8_lossy(value).into_owned());
        }
        rest = &rest[len..];
    }
    Ok((path, blob))
}

fn unpack_entries(
    submission: &mut Submission,
    r: &mut impl Read,
    plan: &TarPlan,
) -> Result<(), AppError> {
    let limits = &plan.limits;
    let mut tracker = UploadTracker::new(*limits);
    let mut block = [0u8; BLOCK];
    let mut next_name: Option<String> = None;
    let mut next_blob: Option<String> = None;
    let mut unpacked: u64 = 0;
    loop {
        if !read_block(r, &mut block)? {
            return Err(bad("the archive ends without its end-of-archive blocks"));
        }
        if block.iter().all(|b| *b == 0) {
            // End of archive (a second zero block may follow; trailing
            // padding is ignored).
            return Ok(());
        }
        let computed: u64 = block
            .iter()
            .enumerate()
            .map(|(i, b)| {
                if (148..156).contains(&i) {
                    b' ' as u64
                } else {
                    *b as u64
                }
            })
            .sum();
        if octal(&block[148..156])? != computed {
            return Err(bad("a header's checksum is wrong (not a tar archive?)"));
        }
        // Every header counts, metadata included, so a long chain of pax
        // headers is bounded like parts.
        tracker.part()?;
        let size = octal(&block[124..136])?;
        let kind = block[156];
        let ustar = &block[257..263] == b"ustar\0" || &block[257..263] == b"ustar ";
        let mut name = text_field(&block[0..100])?;
        if ustar && &block[257..263] == b"ustar\0" {
            let prefix = text_field(&block[345..500])?;
            if !prefix.is_empty() {
                name = format!("{prefix}/{name}");
            }
        }
        match kind {
            b'L' => {
                let data = read_small(r, size, MAX_NAME_BYTES)?;
                next_name = Some(text_field(&data)?);
                continue;
            }
            b'x' => {
                let data = read_small(r, size, MAX_PAX_BYTES)?;
                let (path, blob) = pax_records(&data)?;
                if let Some(path) = path {
                    next_name = Some(path);
                }
                next_blob = blob;
                continue;
            }
            // Global pax headers carry no file.
            b'g' => {
                read_small(r, size, MAX_PAX_BYTES)?;
                continue;
            }
            _ => {}
        }
        let name = next_name.take().unwrap_or(name);
        let blob = next_blob.take();
        let shown: String = name.chars().take(128).collect();
        match kind {
            b'0' | 0 | b'7' => {}
            b'5' => {
                // Folders come with their files.
                skip_padding(r, 0)?;
                continue;
            }
            b'1' | b'2' => {
                return Err(bad(format!(
                    "{shown:?} is a link; only files and folders are accepted"
                )))
            }
            other => {
                return Err(bad(format!(
                "{shown:?} is not a regular file (type {:?}); only files and folders are accepted",
                other as char
            )))
            }
        }
        if name.starts_with('/') {
            return Err(bad(format!("{shown:?} is an absolute path")));
        }
        let rel = sanitize_asset_path(&name).map_err(bad)?;
        tracker.file(&rel)?;
        unpacked = unpacked.saturating_add(size);
        if unpacked > limits.max_upload_bytes {
            return Err(too_large(limits.max_upload_bytes));
        }
        let is_scene = plan
            .scene
            .as_deref()
            .is_some_and(|s| sanitize_asset_path(s).is_ok_and(|s| s == rel));
        if let Some(sha) = blob {
            if size != 0 {
                return Err(bad(format!(
                    "{shown:?} names a blob (SUNFARM.sha256) and has data; a reference is empty"
                )));
            }
            submission.add_reference(&rel, &sha, is_scene)?;
            continue;
        }
        let mut file = submission.create_file_blocking(&rel, is_scene)?;
        let copied = std::io::copy(&mut r.take(size), &mut file)
            .map_err(|e| bad(format!("unreadable archive: {e}")))?;
        if copied != size {
            return Err(bad(format!("the archive ends inside {shown:?}")));
        }
        file.flush().map_err(io_internal)?;
        skip_padding(r, size)?;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_numbers_and_pax_paths() {
        assert_eq!(octal(b"0000644\0").unwrap(), 0o644);
        assert_eq!(octal(b"   17 \0").unwrap(), 0o17);
        assert_eq!(octal(b"\0\0\0").unwrap(), 0);
        assert!(octal(b"9\0").is_err());
        assert!(octal(&[0x80, 0, 0, 1]).is_err());
        let record = b"28 path=a/very/long/name.sc\n";
        assert_eq!(
            pax_records(record).unwrap().0.as_deref(),
            Some("a/very/long/name.sc")
        );
        let blob = b"27 SUNFARM.sha256=abcdef01\n";
        assert_eq!(pax_records(blob).unwrap().1.as_deref(), Some("abcdef01"));
        assert!(pax_records(b"999 path=x\n").is_err());
        assert!(pax_records(b"x").is_err());
    }
}
