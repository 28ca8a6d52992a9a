//! `sunfarm render SCENE -o OUT [--threads N] [--resolution WxH] [--quiet]`,
//! and for a sequence `sunfarm render 'shot.####.sc' --frames 1-24 -o
//! 'out/shot.####.exr'` (one frame after the other, the same pattern rules
//! as the farm's).
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use super::check::report_budget;
use super::BudgetArgs;
use crate::image_io;
use crate::render::{budget, build, BuildOptions};
use crate::scene;

#[derive(Args, Debug)]
pub struct RenderArgs {
    /// Scene file (.sc or .sca); with `--frames`, a frame pattern
    /// (`shot.####.sc`, `f_%04d.sc`).
    pub scene: PathBuf,
    /// Output image; the extension picks the format: .exr, .png or .hdr.
    /// With `--frames`, a pattern too (`out/shot.####.exr`).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Render a sequence: the frames (`1-24`, `1-24x2`, `1,5,10-20`) of the
    /// scene pattern, each to the output pattern.
    #[arg(long)]
    pub frames: Option<String>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Override the scene's resolution, e.g. 320x240. The camera is not
    /// changed: a size of another aspect ratio than the scene's stretches
    /// the picture (a warning says so).
    #[arg(long, value_parser = parse_resolution)]
    pub resolution: Option<(u32, u32)>,
    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,
    /// Refuse (exit 1) a scene over the resource limits instead of warning.
    #[arg(long)]
    pub strict: bool,
    #[command(flatten)]
    pub budget: BudgetArgs,
    #[command(flatten)]
    pub exr: super::ExrArgs,
}

fn parse_resolution(s: &str) -> Result<(u32, u32), String> {
    let (w, h) = s
        .split_once(['x', 'X'])
        .ok_or_else(|| format!("expected WxH, got {s:?}"))?;
    let w: u32 = w
        .trim()
        .parse()
        .map_err(|_| format!("bad width in {s:?}"))?;
    let h: u32 = h
        .trim()
        .parse()
        .map_err(|_| format!("bad height in {s:?}"))?;
    if w == 0 || h == 0 || w > 16384 || h > 16384 {
        return Err(format!("resolution {s:?} out of range 1..16384"));
    }
    Ok((w, h))
}

/// The warning for a `--resolution` whose aspect ratio differs from the
/// scene's by more than rounding to whole pixels can explain (the camera keeps
/// its aspect, so the picture is stretched); `None` when it keeps the aspect.
pub(crate) fn stretch_warning(scene: (u32, u32), wanted: (u32, u32)) -> Option<String> {
    let (sw, sh) = (scene.0.max(1) as f64, scene.1.max(1) as f64);
    let (w, h) = (wanted.0.max(1) as f64, wanted.1.max(1) as f64);
    // The width that keeps the scene's aspect at this height; half a pixel
    // either way (plus 0.5 %) is rounding.
    let kept = h * sw / sh;
    if (w - kept).abs() <= 0.5 + 0.005 * kept {
        return None;
    }
    let fit_w = ((h * sw / sh).round() as u32).max(1);
    let fit_h = ((w * sh / sw).round() as u32).max(1);
    Some(format!(
        "--resolution {}x{} has aspect ratio {:.3}, the scene's {}x{} has {:.3}: the picture is stretched \
         (the camera is unchanged); {}x{} or {}x{} keep the aspect",
        wanted.0,
        wanted.1,
        w / h,
        scene.0,
        scene.1,
        sw / sh,
        wanted.0,
        fit_h,
        fit_w,
        wanted.1
    ))
}

/// Most frames one `sunfarm render --frames` renders (the farm's default).
const MAX_FRAMES: u64 = 10_000;

pub fn run(args: RenderArgs) -> ExitCode {
    let Some(spec) = &args.frames else {
        return match render_one(&args, &args.scene, &args.output) {
            Ok(()) => ExitCode::SUCCESS,
            Err(code) => ExitCode::from(code),
        };
    };
    let patterns = (
        crate::sequence::FramePattern::parse(&args.scene.to_string_lossy()),
        crate::sequence::FramePattern::parse(&args.output.to_string_lossy()),
    );
    let (scenes, outputs) = match patterns {
        (Ok(s), Ok(o)) => (s, o),
        (Err(e), _) | (_, Err(e)) => {
            eprintln!("sunfarm render: {e}");
            return ExitCode::from(2);
        }
    };
    let frames = match crate::sequence::parse_frames(spec, MAX_FRAMES) {
        Ok(f) => f,
        Err(e) => {
            eprintln!("sunfarm render: {e}");
            return ExitCode::from(2);
        }
    };
    for frame in frames {
        let (scene, output) = (
            PathBuf::from(scenes.file(frame)),
            PathBuf::from(outputs.file(frame)),
        );
        if !args.quiet {
            eprintln!("frame {frame}: {} -> {}", scene.display(), output.display());
        }
        if let Err(code) = render_one(&args, &scene, &output) {
            eprintln!("sunfarm render: frame {frame} failed");
            return ExitCode::from(code);
        }
    }
    ExitCode::SUCCESS
}

/// Renders `scene_path` to `output` with the options of `args`.
fn render_one(
    args: &RenderArgs,
    scene_path: &std::path::Path,
    output: &std::path::Path,
) -> Result<(), u8> {
    if let Err(e) = image_io::OutputFormat::from_path(output) {
        eprintln!("sunfarm render: {e}");
        return Err(2);
    }
    if let Some(parent) = output.parent().filter(|p| !p.as_os_str().is_empty()) {
        if args.frames.is_some() {
            if let Err(e) = std::fs::create_dir_all(parent) {
                eprintln!("sunfarm render: cannot create {}: {e}", parent.display());
                return Err(1);
            }
        }
    }
    let scene = match scene::parse_file(scene_path) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("{e}");
            return Err(1);
        }
    };
    for w in &scene.warnings {
        eprintln!("{w}");
    }
    if let Some(e) = scene.not_a_scene() {
        eprintln!("sunfarm render: {e}");
        return Err(1);
    }
    if let Some(w) = args
        .resolution
        .and_then(|r| stretch_warning((scene.image.width, scene.image.height), r))
    {
        eprintln!("warning: {w}");
    }
    let scene_name = scene_path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let opts = BuildOptions {
        resolution: args.resolution,
    };
    if let Err(e) = budget::check_with(&scene, &opts, &args.budget.limits()) {
        report_budget(&e, args.strict);
        if args.strict {
            return Err(1);
        }
    }
    let built = match build(&scene, &opts) {
        Ok(b) => b,
        Err(e) => {
            eprintln!("sunfarm render: {e}");
            return Err(1);
        }
    };
    for w in built.warnings() {
        eprintln!("warning: {w}");
    }
    let pool = match rayon::ThreadPoolBuilder::new()
        .num_threads(args.threads.unwrap_or(0))
        .build()
    {
        Ok(p) => p,
        Err(e) => {
            eprintln!("sunfarm render: cannot start threads: {e}");
            return Err(1);
        }
    };
    let n = built.buckets().len();
    let bar = if args.quiet {
        ProgressBar::hidden()
    } else {
        let b = ProgressBar::new(n as u64);
        b.set_style(
            ProgressStyle::with_template(
                "{spinner} [{elapsed_precise}] {bar:40} {pos}/{len} buckets ({eta})",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        b
    };
    let t0 = Instant::now();
    let (film, stats) = pool.install(|| built.render_all_with(|| bar.inc(1)));
    let secs = t0.elapsed().as_secs_f64();
    bar.finish_and_clear();
    let meta = image_io::ExrMetadata {
        owner: Some(scene_name.clone()),
        scene: Some(scene_name),
        render_seconds: Some(built.build_time.as_secs_f64() + secs),
        finished: Some(std::time::SystemTime::now()),
        camera: scene.camera.as_ref().map(image_io::ExrCamera::from_desc),
    };
    if let Err(e) = image_io::write_with(&film, output, &args.exr.options(true), &meta) {
        eprintln!("sunfarm render: cannot write {}: {e}", output.display());
        return Err(1);
    }
    println!(
        "rays {} (eye {}, shadow {}) in {:.3} s render ({:.3} s build): {:.2} Mrays/s",
        stats.rays,
        stats.eye_rays,
        stats.shadow_rays,
        secs,
        built.build_time.as_secs_f64(),
        stats.rays as f64 / secs.max(1e-9) / 1e6
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::stretch_warning;

    #[test]
    fn same_aspect_is_quiet() {
        assert_eq!(stretch_warning((640, 480), (320, 240)), None);
        assert_eq!(stretch_warning((800, 450), (160, 90)), None);
        assert_eq!(stretch_warning((1920, 1080), (427, 240)), None); // 426.67 rounded
        assert_eq!(stretch_warning((600, 600), (600, 600)), None);
    }

    #[test]
    fn other_aspect_warns_with_sizes_that_fit() {
        let w = stretch_warning((600, 600), (300, 100)).unwrap();
        assert!(w.contains("stretched"), "{w}");
        assert!(w.contains("300x300 or 100x100 keep the aspect"), "{w}");
        assert!(stretch_warning((640, 480), (640, 640)).is_some());
    }
}
