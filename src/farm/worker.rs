//! CPU work of the farm process: assembling images on its small pool (so
//! tokio threads never encode), and what a bucket task reports. Scenes are
//! built and rendered in the render process ([`super::render_process`]).
use super::faults::{FaultPoint, IoFaults};
use super::storage::StagedTile;
use super::{tiles, Farm, JobPaths};
use crate::image_io::{ExrMetadata, ExrOptions};
use crate::render::{Film, Tile};
use crate::store::BucketRecord;
use std::panic::{catch_unwind, AssertUnwindSafe};
use tokio::sync::oneshot;

impl Farm {
    /// Runs `work` on the farm process's small assembly pool and awaits its result.
    pub(crate) async fn on_assembly_pool<T: Send + 'static>(
        &self,
        work: impl FnOnce() -> T + Send + 'static,
    ) -> Result<T, String> {
        let (tx, rx) = oneshot::channel();
        self.shared.pool.spawn(move || {
            let result = catch_unwind(AssertUnwindSafe(work)).map_err(|p| panic_message(&*p));
            let _ = tx.send(result);
        });
        rx.await.map_err(|_| "assembly pool stopped".to_string())?
    }
}

/// What a bucket task reports.
pub(crate) enum RenderOutcome {
    /// The tile is ready to be recorded.
    Rendered {
        tile: StagedTile,
        rays: u64,
        millis: u64,
    },
    /// Counts toward the bucket's retries: the render panicked, the render
    /// process crashed, or the bucket ran past its time limit.
    Failed(String),
    /// Not the scene's fault (disk full, too many open files, database busy
    /// or full): the bucket goes back to the queue after a backoff and the
    /// failure is never counted against the job.
    Transient(String),
    /// Not rendered: the job was canceled or deleted meanwhile.
    Skipped,
}

/// A film made of every finished tile of a job; unfinished buckets stay
/// transparent black.
pub fn film_from_tiles(
    paths: &JobPaths,
    width: u32,
    height: u32,
    buckets: &[BucketRecord],
) -> std::io::Result<Film> {
    let mut film = Film::new(width, height);
    for b in buckets.iter().filter(|b| b.is_done()) {
        let tile: Tile = tiles::read(&paths.tile(b.idx))?;
        film.put(&tile);
    }
    Ok(film)
}

/// A final image that could not be written; `source` keeps the OS error,
/// so a full disk is told apart from a broken film.
#[derive(Debug, thiserror::Error)]
#[error("writing {file}: {source}")]
pub struct WriteImageError {
    pub file: &'static str,
    #[source]
    pub source: std::io::Error,
}

/// Writes the final `image.exr` and `image.png`, each under a temporary
/// name, fsynced, then renamed into place; the folder is fsynced after the
/// renames so the images survive a power cut once the job is completed.
pub(crate) fn write_final_images(
    paths: &JobPaths,
    film: &Film,
    exr: (&ExrOptions, &ExrMetadata),
    faults: Option<&IoFaults>,
) -> Result<(), WriteImageError> {
    for (file, final_path) in [
        ("image.exr", paths.image_exr()),
        ("image.png", paths.image_png()),
    ] {
        let ext = if file.ends_with("exr") { "exr" } else { "png" };
        let temp = paths.dir.join(format!("image.part.{ext}"));
        let written = super::faults::check(faults, FaultPoint::FinalImage)
            .and_then(|()| {
                crate::image_io::write_with(film, &temp, exr.0, exr.1).map_err(image_io_to_io)
            })
            .and_then(|()| std::fs::File::open(&temp)?.sync_all())
            .and_then(|()| std::fs::rename(&temp, &final_path));
        if let Err(source) = written {
            let _ = std::fs::remove_file(&temp);
            return Err(WriteImageError { file, source });
        }
    }
    std::fs::File::open(&paths.dir)
        .and_then(|d| d.sync_all())
        .map_err(|source| WriteImageError {
            file: "the job folder",
            source,
        })
}

/// The I/O error inside an image writer's error (so it can be classified),
/// anything else (an encoder's complaint) as an opaque one.
fn image_io_to_io(e: crate::image_io::ImageIoError) -> std::io::Error {
    use crate::image_io::ImageIoError;
    match e {
        ImageIoError::Image(image::ImageError::IoError(io)) => io,
        ImageIoError::Exr(exr::error::Error::Io(io)) => io,
        other => std::io::Error::other(other),
    }
}

/// Encodes a film as PNG bytes the way `image.png` is written.
pub fn encode_png(film: &Film) -> Result<Vec<u8>, String> {
    use image::ImageEncoder;
    let rgba: Vec<u8> = film
        .pixels()
        .iter()
        .flat_map(|p| crate::image_io::png_pixel(*p))
        .collect();
    let mut out = Vec::new();
    image::codecs::png::PngEncoder::new(&mut out)
        .write_image(
            &rgba,
            film.width(),
            film.height(),
            image::ExtendedColorType::Rgba8,
        )
        .map_err(|e| e.to_string())?;
    Ok(out)
}

pub(crate) fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    format!("render panicked: {}", panic_text(payload))
}

/// The message a panic was raised with.
pub(crate) fn panic_text(payload: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        s.to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "(no message)".to_string()
    }
}
