//! Command line: `sunfarm serve | render | check | worker | submit | healthcheck | user`. Each
//! subcommand declares its flags (clap derive, so `--help` documents all of them) and runs in its
//! own file; the flag groups several subcommands share (`BudgetArgs`, `ExrArgs`) are declared here.
use clap::{Parser, Subcommand};
use std::process::ExitCode;

mod blob_upload;
mod check;
mod farm_flags;
mod healthcheck;
mod render;
mod render_process;
mod serve;
mod submit;
mod submit_sequence;
mod user;
mod worker;

pub use check::CheckArgs;
pub use healthcheck::HealthcheckArgs;
pub use render::RenderArgs;
pub use render_process::RenderProcessArgs;
pub use serve::ServeArgs;
pub use submit::SubmitArgs;
pub use user::UserArgs;
pub use worker::WorkerArgs;

#[derive(Parser, Debug)]
#[command(
    name = "sunfarm",
    version,
    about = "A render farm for Sunflow .sc scenes"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Run the HTTP job service.
    Serve(Box<ServeArgs>),
    /// Render one scene to an image file (.exr, .png or .hdr).
    Render(RenderArgs),
    /// Parse and validate a scene; print a summary or `file:line:col: message`.
    Check(CheckArgs),
    /// Render buckets of a shared PostgreSQL farm (no HTTP).
    Worker(WorkerArgs),
    /// Upload a scene and the files it references to a server; print the job
    /// id; with --wait, follow it and download the image.
    Submit(SubmitArgs),
    /// Probe a URL (default http://127.0.0.1:8080/healthz): exit 0 when it
    /// answers 2xx within the timeout, 1 otherwise (container health checks).
    Healthcheck(HealthcheckArgs),
    /// Manage the users file of `serve --users` (`user add NAME --role R`).
    User(UserArgs),
    /// Internal: the render process that `serve` and `worker` start.
    #[command(hide = true)]
    RenderProcess(RenderProcessArgs),
}

/// The scene budget's limits, the same in `serve`, `worker`, `check` and
/// `render`: scenes over them are refused before anything is built.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct BudgetArgs {
    /// Largest estimated memory of one scene (geometry, BVHs, textures,
    /// photon maps, caches, film), in MiB [default: sized for this machine].
    #[arg(long, env = "SUNFARM_MAX_SCENE_MEMORY_MB")]
    pub max_scene_memory_mb: Option<u64>,
    /// Largest estimated rays per pixel (AA, samples, GI, depths).
    #[arg(long, env = "SUNFARM_MAX_RAYS_PER_PIXEL")]
    pub max_rays_per_pixel: Option<u64>,
    /// Largest estimated rays traced while building (photons, IGI paths,
    /// irradiance-cache prepass).
    #[arg(long, env = "SUNFARM_MAX_BUILD_RAYS")]
    pub max_build_rays: Option<u64>,
}

impl BudgetArgs {
    /// The limits, with this machine's defaults where a flag is not given.
    pub fn limits(&self) -> crate::render::budget::Limits {
        let mut limits = crate::render::budget::Limits::for_this_machine();
        if let Some(mb) = self.max_scene_memory_mb {
            limits.max_memory_bytes = mb.saturating_mul(1 << 20);
        }
        if let Some(n) = self.max_rays_per_pixel {
            limits.max_rays_per_pixel = n;
        }
        if let Some(n) = self.max_build_rays {
            limits.max_build_rays = n;
        }
        limits
    }
}

/// How EXR images are written (`render`, and `serve`/`worker` for the
/// final `image.exr` of each job).
#[derive(clap::Args, Debug, Clone)]
pub struct ExrArgs {
    /// Compression of EXR images: none, rle, zips, zip (16 lines per
    /// block), piz, pxr24 (lossy for float), b44/b44a (lossy, half only).
    #[arg(
        long,
        env = "SUNFARM_EXR_COMPRESSION",
        value_enum,
        default_value = "zip"
    )]
    pub exr_compression: crate::image_io::ExrCompression,
    /// Write EXR images as 16-bit half floats instead of 32-bit floats.
    #[arg(long, env = "SUNFARM_EXR_HALF")]
    pub exr_half: bool,
}

impl ExrArgs {
    pub fn options(&self, parallel: bool) -> crate::image_io::ExrOptions {
        crate::image_io::ExrOptions {
            compression: self.exr_compression,
            half: self.exr_half,
            parallel,
        }
    }
}

/// `--tags a,b` of `serve` and `worker` (see [`crate::farm::tags`]).
pub(crate) fn parse_tags(
    raw: &str,
) -> Result<crate::farm::tags::Tags, crate::farm::tags::TagError> {
    crate::farm::tags::Tags::parse(raw)
}

pub fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Serve(args) => serve::run(*args),
        Command::Render(args) => render::run(args),
        Command::Check(args) => check::run(args),
        Command::Worker(args) => worker::run(args),
        Command::Submit(args) => submit::run(args),
        Command::Healthcheck(args) => healthcheck::run(args),
        Command::User(args) => user::run(args),
        Command::RenderProcess(args) => render_process::run(args),
    }
}
