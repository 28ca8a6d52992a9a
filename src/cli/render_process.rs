//! `sunfarm render-process` (hidden): the child that `serve` and `worker`
//! start to build scenes and render buckets; see [`crate::farm::render_process`].
use clap::Args;
use std::process::ExitCode;
use std::time::Duration;

#[derive(Args, Debug)]
pub struct RenderProcessArgs {
    /// Render threads.
    #[arg(long, default_value_t = 1)]
    pub threads: usize,
    /// Time limit of one scene build, in seconds.
    #[arg(long, default_value_t = 3600)]
    pub build_seconds: u64,
    #[command(flatten)]
    pub budget: super::BudgetArgs,
}

pub fn run(args: RenderProcessArgs) -> ExitCode {
    crate::farm::render_process::run(crate::farm::render_process::ProcessOptions {
        threads: args.threads,
        build_limit: Duration::from_secs(args.build_seconds.max(1)),
        limits: args.budget.limits(),
    })
}
