fn main() -> std::process::ExitCode {
    wespr::cli::main()
}
