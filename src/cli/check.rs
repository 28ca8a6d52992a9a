//! `sunfarm check SCENE [--json]`: parse and validate a scene, and compare
//! its resource estimate with the limits a farm would apply.
use crate::render::budget::{self, human_bytes, human_count, BudgetError, Estimate, Limits};
use crate::scene::{self, GeometryKind, Lens, Scene};
use clap::Args;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Args, Debug)]
pub struct CheckArgs {
    /// The scene file (.sc or .sca); its folder is the sandbox root.
    pub scene: PathBuf,
    /// Print the whole parsed description as JSON instead of a summary.
    #[arg(long)]
    pub json: bool,
    /// Treat missing texture, mesh and particle files as warnings.
    #[arg(long)]
    pub allow_missing_files: bool,
    #[command(flatten)]
    pub budget: super::BudgetArgs,
}

pub fn run(args: CheckArgs) -> ExitCode {
    let opts = scene::ParseOptions {
        require_files: !args.allow_missing_files,
    };
    let parsed = match scene::parse_file_with(&args.scene, &opts) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("{e}");
            return ExitCode::from(1);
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
    if args.json {
        let doc = serde_json::to_value(&parsed).and_then(|mut v| {
            let b = serde_json::json!({
                "estimate": &est,
                "limits": &limits,
                "error": checked.as_ref().err(),
            });
            if let Some(o) = v.as_object_mut() {
                o.insert("budget".into(), b);
            }
            serde_json::to_string_pretty(&v)
        });
        match doc {
            Ok(s) => println!("{s}"),
            Err(e) => {
                eprintln!("cannot serialise the scene: {e}");
                return ExitCode::from(1);
            }
        }
    } else {
        print!("{}", summary(&parsed));
        print!("{}", budget_summary(&est, &limits));
    }
    match checked {
        Ok(_) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{e}");
            ExitCode::from(1)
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
