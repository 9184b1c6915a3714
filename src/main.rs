//! The `edgelit` binary: everything happens in the library's `cli` module.

fn main() -> std::process::ExitCode {
    std::process::ExitCode::from(edgelit::cli::main())
}
