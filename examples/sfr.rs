//! The `sunfarm` command line built as an example, so benchmark scripts can
//! run this checkout's renderer from a shared target directory without
//! racing other builds of the main binary.
fn main() -> std::process::ExitCode {
    sunfarm::cli::main()
}
