//! `sunfarm check SCENE [--json]`: parse and validate a scene, and compare
//! its resource estimate with the limits a farm would apply. With `--frames`,
//! SCENE is a frame pattern (`shot.####.sc`) and every frame is checked
//! (all of them, so one run names every broken frame).
use crate::render::budget::{self, human_bytes, human_count, BudgetError, Estimate, Limits};
use crate::scene::{self, GeometryKind, Lens, Scene};
use clap::Args;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Args, Debug)]
pub struct CheckArgs {
    /// The scene file (.sc or .sca); its folder is the sandbox root. With
    /// `--frames`, a frame pattern (`shot.####.sc`, `f_%04d.sc`).
    pub scene: PathBuf,
    /// Check a sequence: the frames (`1-240`, `1-240x2`, `1,5,10-20`) of the
    /// pattern SCENE, as `sunfarm submit --frames` would send them. With
    /// `--json`, prints a JSON array with one document per frame.
    #[arg(long)]
    pub frames: Option<String>,
    /// Print the whole parsed description as JSON instead of a summary.
    #[arg(long)]
    pub json: bool,
    /// Treat missing texture, mesh and particle files as warnings.
    #[arg(long)]
    pub allow_missing_files: bool,
    #[command(flatten)]
    pub budget: super::BudgetArgs,
}

/// Most frames one `sunfarm check --frames` checks (the farm's default).
const MAX_FRAMES: u64 = 10_000;

pub fn run(args: CheckArgs) -> ExitCode {
    let Some(spec) = &args.frames else {
        let (ok, doc) = check_one(&args, &args.scene, false);
        if let Some(doc) = doc {
            if !print_json(&doc) {
                return ExitCode::from(1);
            }
        }
        return if ok {
            ExitCode::SUCCESS
        } else {
            ExitCode::from(1)
        };
    };
    let pattern = match crate::sequence::FramePattern::parse(&args.scene.to_string_lossy()) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("sunfarm check: {e}");
            return ExitCode::from(2);
        }
    };
    let frames = match crate::sequence::parse_frames(spec, MAX_FRAMES) {
        Ok(f) => f,
        Err(e) => {
            eprintln!("sunfarm check: {e}");
            return ExitCode::from(2);
        }
    };
    let mut failed = Vec::new();
    let mut docs = Vec::new();
    for &frame in &frames {
        let file = PathBuf::from(pattern.file(frame));
        if !args.json {
            println!("frame {frame}: {}", file.display());
        }
        let (ok, doc) = check_one(&args, &file, true);
        if !ok {
            eprintln!("sunfarm check: frame {frame} ({}) failed", file.display());
            failed.push(frame.to_string());
        }
        if let Some(mut doc) = doc {
            if let Some(o) = doc.as_object_mut() {
                o.insert("frame".into(), frame.into());
                o.insert("ok".into(), ok.into());
            }
            docs.push(doc);
        }
    }
    if args.json && !print_json(&serde_json::Value::Array(docs)) {
        return ExitCode::from(1);
    }
    if failed.is_empty() {
        eprintln!("all {} frames passed", frames.len());
        ExitCode::SUCCESS
    } else {
        eprintln!(
            "{} of {} frames failed: {}",
            failed.len(),
            frames.len(),
            failed.join(", ")
        );
        ExitCode::from(1)
    }
}

fn print_json(doc: &serde_json::Value) -> bool {
    match serde_json::to_string_pretty(doc) {
        Ok(s) => {
            println!("{s}");
            true
        }
        Err(e) => {
            eprintln!("cannot serialise the scene: {e}");
            false
        }
    }
}

/// Checks one scene file: whether it passed and, with `--json`, its
/// document (for a frame that does not parse, `{"file", "error"}`).
fn check_one(
    args: &CheckArgs,
    path: &std::path::Path,
    frame: bool,
) -> (bool, Option<serde_json::Value>) {
    let opts = scene::ParseOptions {
        require_files: !args.allow_missing_files,
    };
    let parsed = match scene::parse_file_with(path, &opts) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("{e}");
            let doc = (args.json && frame).then(|| serde_json::json!({ "file": path.display().to_string(), "error": e.to_string() }));
            return (false, doc);
        }
    };
    for w in &parsed.warnings {
        eprintln!("{w}");
    }
    let limits = args.budget.limits();
    let checked = budget::check(&parsed, &limits);
    let est = match &checked {
        Ok(e) => e.clone(),
        Err(_) => budget::estimate(&parsed),
    };
    let mut doc = None;
    if args.json {
        match serde_json::to_value(&parsed) {
            Ok(mut v) => {
                let b = serde_json::json!({
                    "estimate": &est,
                    "limits": &limits,
                    "error": checked.as_ref().err(),
                });
                if let Some(o) = v.as_object_mut() {
                    o.insert("budget".into(), b);
                }
                doc = Some(v);
            }
            Err(e) => {
                eprintln!("cannot serialise the scene: {e}");
                return (false, None);
            }
        }
    } else {
        print!("{}", summary(&parsed));
        print!("{}", budget_summary(&est, &limits));
    }
    match checked {
        Ok(_) => (true, doc),
        Err(e) => {
            eprintln!("{e}");
            (false, doc)
        }
    }
}

/// The estimate lines of the summary: totals against the limits, then the
/// biggest contributors.
pub fn budget_summary(e: &Estimate, l: &Limits) -> String {
    let mut out = String::new();
    out.push_str(&format!(
        "memory:      about {} (limit {})\n",
        human_bytes(e.memory_bytes),
        human_bytes(l.max_memory_bytes)
    ));
    out.push_str(&format!(
        "rays/pixel:  about {} (limit {})\n",
        human_count(e.rays_per_pixel),
        human_count(l.max_rays_per_pixel)
    ));
    out.push_str(&format!(
        "build rays:  about {} (limit {})\n",
        human_count(e.build_rays),
        human_count(l.max_build_rays)
    ));
    out.push_str(&format!("tessellated: {} triangles\n", e.triangles));
    for i in e.items.iter().filter(|i| i.memory_bytes > 0).take(3) {
        out.push_str(&format!(
            "  {}:{}: {}: {}\n",
            i.pos.file,
            i.pos.line,
            i.what,
            human_bytes(i.memory_bytes)
        ));
    }
    out
}

/// Print `e` as `sunfarm render` does: a warning, or with `strict` an error.
pub fn report_budget(e: &BudgetError, strict: bool) {
    if strict {
        eprintln!("{e}");
    } else {
        eprintln!("warning: over the scene budget: {e}");
    }
}

/// The short human summary printed by `sunfarm check`.
pub fn summary(s: &Scene) -> String {
    let camera = match &s.camera {
        None => "none".to_string(),
        Some(c) => {
            let eye = c.transform.first().w_axis;
            let lens = match &c.lens {
                Lens::Pinhole { fov, .. } => format!("pinhole, fov {fov}°"),
                Lens::Thinlens {
                    fov,
                    lens_radius,
                    focus_distance,
                    ..
                } => {
                    format!(
                        "thinlens, fov {fov}°, lens radius {lens_radius}, focus {focus_distance}"
                    )
                }
                Lens::Spherical => "spherical".to_string(),
                Lens::Fisheye => "fisheye".to_string(),
            };
            let motion = if c.transform.is_motion() {
                ", motion blur"
            } else {
                ""
            };
            format!("{lens}, eye ({}, {}, {}){motion}", eye.x, eye.y, eye.z)
        }
    };
    let procedural = s
        .geometries
        .iter()
        .filter(|g| !matches!(g.kind, GeometryKind::Mesh(_)))
        .count();
    let mut out = String::new();
    out.push_str(&format!("scene:       {}\n", s.file));
    out.push_str(&format!(
        "resolution:  {} x {}\n",
        s.image.width, s.image.height
    ));
    out.push_str(&format!("camera:      {camera}\n"));
    out.push_str(&format!("lights:      {}\n", s.lights.len()));
    out.push_str(&format!("shaders:     {}\n", s.shaders.len()));
    out.push_str(&format!("modifiers:   {}\n", s.modifiers.len()));
    out.push_str(&format!(
        "objects:     {} ({} meshes, {} other)\n",
        s.geometries.len(),
        s.geometries.len() - procedural,
        procedural
    ));
    out.push_str(&format!("instances:   {}\n", s.instances.len()));
    out.push_str(&format!("triangles:   {}\n", s.triangle_count()));
    out.push_str(&format!("files:       {}\n", s.files.len()));
    out.push_str(&format!("warnings:    {}\n", s.warnings.len()));
    out
}
