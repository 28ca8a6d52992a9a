fn main() -> std::process::ExitCode {
    sunfarm::cli::main()
}
