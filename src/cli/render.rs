use clap::Args;
use std::process::ExitCode;

#[derive(Args, Debug)]
pub struct RenderArgs {}

pub fn run(_args: RenderArgs) -> ExitCode {
    eprintln!("sunfarm render: not built yet");
    ExitCode::from(2)
}
