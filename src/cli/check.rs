//! `sunfarm check SCENE [--json]`: parse and validate a scene.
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
    if args.json {
        match serde_json::to_string_pretty(&parsed) {
            Ok(s) => println!("{s}"),
            Err(e) => {
                eprintln!("cannot serialise the scene: {e}");
                return ExitCode::from(1);
            }
        }
    } else {
        print!("{}", summary(&parsed));
    }
    ExitCode::SUCCESS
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
