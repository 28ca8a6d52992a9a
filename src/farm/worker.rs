//! CPU work on the rayon render pool: building scenes, rendering buckets,
//! assembling images. Each entry point hands its closure to the pool and
//! awaits the answer, so tokio threads never render.
use super::storage::{StagedTile, Storage};
use super::{tiles, Farm, JobPaths};
use crate::render::{BuiltScene, Film, Tile};
use crate::store::BucketRecord;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::Arc;
use std::time::Instant;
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

    /// Parses and builds a stored job's scene (after a restart, in another
    /// process, or when the build from submission was not kept).
    pub(crate) async fn build_stored_job(
        &self,
        path: std::path::PathBuf,
        buckets_total: i64,
    ) -> Result<Arc<BuiltScene>, String> {
        let built = self
            .on_render_pool(move || -> Result<BuiltScene, String> {
                let scene = crate::scene::parse_file(&path).map_err(|e| e.to_string())?;
                crate::render::build(&scene, &crate::render::BuildOptions::default())
                    .map_err(|e| e.to_string())
            })
            .await??;
        if built.buckets().len() as i64 != buckets_total {
            return Err(format!(
                "scene now has {} buckets, the job was created with {buckets_total}",
                built.buckets().len()
            ));
        }
        Ok(Arc::new(built))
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

/// Renders bucket `idx` and stages its tile (written next to `final_path`,
/// or encoded). Runs on the render pool. A panic in the renderer becomes `Failed`.
pub(crate) fn render_bucket(
    built: &BuiltScene,
    idx: usize,
    storage: Storage,
    final_path: std::path::PathBuf,
    inject_panic: bool,
) -> RenderOutcome {
    let start = Instant::now();
    let rendered = catch_unwind(AssertUnwindSafe(|| {
        if inject_panic {
            panic!("injected render failure (test hook)");
        }
        built.render_bucket(idx)
    }));
    let millis = start.elapsed().as_millis() as u64;
    let tile = match rendered {
        Ok(tile) => tile,
        Err(p) => return RenderOutcome::Failed(panic_message(&*p)),
    };
    let expect = built.buckets()[idx];
    if tile.rect != expect {
        return RenderOutcome::Failed(format!(
            "renderer returned rect {:?} for bucket {idx} {:?}",
            tile.rect, expect
        ));
    }
    match StagedTile::stage(storage, final_path, &tile) {
        Ok(staged) => RenderOutcome::Rendered {
            tile: staged,
            rays: tile.stats.rays,
            millis,
        },
        Err(e) => RenderOutcome::Failed(format!("storing tile: {e}")),
    }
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
    if let Some(s) = payload.downcast_ref::<&str>() {
        format!("render panicked: {s}")
    } else if let Some(s) = payload.downcast_ref::<String>() {
        format!("render panicked: {s}")
    } else {
        "render panicked".to_string()
    }
}
