//! CPU work of the farm process: assembling images on its small pool (so
//! tokio threads never encode), and what a bucket task reports. Scenes are
//! built and rendered in the render process ([`super::render_process`]).
use super::storage::StagedTile;
use super::{tiles, Farm, JobPaths};
use crate::render::{Film, Tile};
use crate::store::BucketRecord;
use std::panic::{catch_unwind, AssertUnwindSafe};
use tokio::sync::oneshot;

impl Farm {
    /// Runs `work` on the render pool and awaits its result.
    pub(crate) async fn on_render_pool<T: Send + 'static>(
        &self,
        work: impl FnOnce() -> T + Send + 'static,
    ) -> Result<T, String> {
        let (tx, rx) = oneshot::channel();
        self.shared.pool.spawn(move || {
            let result = catch_unwind(AssertUnwindSafe(work)).map_err(|p| panic_message(&*p));
            let _ = tx.send(result);
        });
        rx.await.map_err(|_| "render pool stopped".to_string())?
    }
}

/// What a render-pool bucket task reports.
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

/// Writes the final `image.exr` and `image.png` (each via a temporary name).
pub(crate) fn write_final_images(paths: &JobPaths, film: &Film) -> Result<(), String> {
    for final_path in [paths.image_exr(), paths.image_png()] {
        let ext = final_path
            .extension()
            .unwrap()
            .to_string_lossy()
            .into_owned();
        let temp = paths.dir.join(format!("image.part.{ext}"));
        crate::image_io::write(film, &temp).map_err(|e| format!("writing {ext}: {e}"))?;
        std::fs::File::open(&temp)
            .and_then(|f| f.sync_all())
            .and_then(|_| std::fs::rename(&temp, &final_path))
            .map_err(|e| format!("storing {ext}: {e}"))?;
    }
    Ok(())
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
