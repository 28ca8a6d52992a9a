//! The flags `serve` and `worker` share: how buckets are leased, timed
//! and stopped, the scene budget, the EXR output and the log format. Their
//! defaults are the farm's own ([`crate::farm::defaults`]). Also the
//! start and the end both commands share: the async runtime and the exit.
use super::serve::LogFormat;
use crate::farm::{defaults, FarmConfig};
use clap::Args;
use std::process::ExitCode;
use std::time::Duration;

#[derive(Args, Debug)]
pub struct RenderFlags {
    /// Seconds a bucket lease lasts without renewal; a killed process's
    /// buckets are rendered again by others after this.
    #[arg(long, env = "SUNFARM_LEASE_SECONDS", default_value_t = defaults::LEASE_SECONDS, value_parser = clap::value_parser!(u64).range(1..))]
    pub lease_seconds: u64,
    /// Seconds to let in-flight buckets finish on SIGTERM/SIGINT before
    /// releasing their leases.
    #[arg(long, env = "SUNFARM_SHUTDOWN_GRACE", default_value_t = defaults::SHUTDOWN_GRACE_SECONDS)]
    pub shutdown_grace: u64,
    /// Seconds one bucket may render (and one scene may build) before it
    /// fails; it counts toward the bucket's retries.
    #[arg(long, env = "SUNFARM_MAX_BUCKET_SECONDS", default_value_t = defaults::MAX_BUCKET_SECONDS, value_parser = clap::value_parser!(u64).range(1..))]
    pub max_bucket_seconds: u64,
    #[command(flatten)]
    pub budget: super::BudgetArgs,
    #[command(flatten)]
    pub exr: super::ExrArgs,
    /// Log format.
    #[arg(long, env = "SUNFARM_LOG_FORMAT", value_enum, default_value = "text")]
    pub log_format: LogFormat,
}

impl RenderFlags {
    /// Sets what these flags say on `config`.
    pub fn apply(&self, config: &mut FarmConfig) {
        config.lease = Duration::from_secs(self.lease_seconds);
        config.shutdown_grace = Duration::from_secs(self.shutdown_grace);
        config.max_bucket_time = Duration::from_secs(self.max_bucket_seconds);
        config.budget = self.budget.limits();
        config.exr = self.exr.options(false);
    }
}

/// The async runtime of `sunfarm COMMAND`; when it cannot start, the exit
/// code after saying why.
pub(super) fn runtime(
    command: &str,
    thread_name: &str,
    worker_threads: Option<usize>,
) -> Result<tokio::runtime::Runtime, ExitCode> {
    let mut builder = tokio::runtime::Builder::new_multi_thread();
    builder.enable_all().thread_name(thread_name);
    if let Some(n) = worker_threads {
        builder.worker_threads(n);
    }
    builder.build().map_err(|e| {
        eprintln!("sunfarm {command}: cannot start the async runtime: {e}");
        ExitCode::FAILURE
    })
}

/// How `sunfarm COMMAND` ends: success, or the error logged and printed.
pub(super) fn exit_code(command: &str, result: Result<(), String>) -> ExitCode {
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            tracing::error!(error = %e, "sunfarm {command} failed");
            eprintln!("sunfarm {command}: {e}");
            ExitCode::FAILURE
        }
    }
}
