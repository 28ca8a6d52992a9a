//! Command line: `sunfarm serve | render | check | submit`. Each subcommand's flags are
//! declared here (so `--help` documents all of them) and handled in its own file.
use clap::{Parser, Subcommand};
use std::process::ExitCode;

mod check;
mod render;
mod serve;
mod submit;
mod worker;

pub use check::CheckArgs;
pub use render::RenderArgs;
pub use serve::ServeArgs;
pub use submit::SubmitArgs;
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
    Serve(ServeArgs),
    /// Render one scene to an image file (.exr, .png or .hdr).
    Render(RenderArgs),
    /// Parse and validate a scene; print a summary or `file:line:col: message`.
    Check(CheckArgs),
    /// Render buckets of a shared PostgreSQL farm (no HTTP).
    Worker(WorkerArgs),
    /// Upload a scene and the files it references to a server; print the job
    /// id; with --wait, follow it and download the image.
    Submit(SubmitArgs),
}

pub fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Serve(args) => serve::run(args),
        Command::Render(args) => render::run(args),
        Command::Check(args) => check::run(args),
        Command::Worker(args) => worker::run(args),
        Command::Submit(args) => submit::run(args),
    }
}
