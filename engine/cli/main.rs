//! The `bumble` command-line tool: see `bumble --help`.

fn main() -> std::process::ExitCode {
    bumble::cli::main()
}
