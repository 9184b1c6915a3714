//! The `edgelit` binary: its command line ([`cli`]) over the library's pipeline entry points.

mod cli;

fn main() -> std::process::ExitCode {
    edgelit::alloc::keep_freed_memory();
    std::process::ExitCode::from(cli::main())
}
