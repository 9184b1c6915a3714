//! The `edgelit` binary: everything happens in the library's `cli` module.

fn main() -> std::process::ExitCode {
    edgelit::alloc::keep_freed_memory();
    std::process::ExitCode::from(edgelit::cli::main())
}
