//! `sunfarm user add NAME --role R`: a new user in the users file, with a
//! new random token printed once (only its SHA-256 is written).
use crate::users::{add_user, Quotas, Role};
use clap::{Args, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Args, Debug)]
pub struct UserArgs {
    #[command(subcommand)]
    pub command: UserCommand,
}

#[derive(Subcommand, Debug)]
pub enum UserCommand {
    /// Add a user to the users file and print its new token (shown once).
    Add(UserAddArgs),
}

#[derive(Args, Debug)]
pub struct UserAddArgs {
    /// User name (1 to 64 of A-Z a-z 0-9 . _ - @); jobs' `owner`.
    pub name: String,
    /// Role: admin, submitter, viewer or worker.
    #[arg(long)]
    pub role: String,
    /// The users file (created if missing; a running server reloads it).
    #[arg(long, env = "SUNFARM_USERS", default_value = "users.toml")]
    pub file: PathBuf,
    /// Quota: jobs queued, rendering or paused at once.
    #[arg(long)]
    pub max_active_jobs: Option<u64>,
    /// Quota: pixels of one image (each frame of a sequence).
    #[arg(long)]
    pub max_pixels_per_job: Option<u64>,
    /// Quota: largest upload, in MiB.
    #[arg(long)]
    pub max_upload_mb: Option<u64>,
    /// Quota: disk used by all of the user's jobs, in MiB.
    #[arg(long)]
    pub max_disk_mb: Option<u64>,
    /// Quota: highest job priority (0..=100).
    #[arg(long, value_parser = clap::value_parser!(i64).range(0..=100))]
    pub max_priority: Option<i64>,
}

pub fn run(args: UserArgs) -> ExitCode {
    match args.command {
        UserCommand::Add(a) => add(a),
    }
}

fn add(a: UserAddArgs) -> ExitCode {
    let role: Role = match a.role.parse() {
        Ok(r) => r,
        Err(e) => {
            eprintln!("sunfarm user add: {e}");
            return ExitCode::from(2);
        }
    };
    let quotas = Quotas {
        max_active_jobs: a.max_active_jobs,
        max_pixels_per_job: a.max_pixels_per_job,
        max_upload_mb: a.max_upload_mb,
        max_disk_mb: a.max_disk_mb,
        max_priority: a.max_priority,
    };
    match add_user(&a.file, &a.name, role, &quotas) {
        Ok(token) => {
            // The token on stdout alone (scripts capture it); the rest on stderr.
            println!("{token}");
            eprintln!(
                "added {} ({}) to {}; the token above is shown only this once",
                a.name,
                role.as_str(),
                a.file.display()
            );
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("sunfarm user add: {e}");
            ExitCode::FAILURE
        }
    }
}
