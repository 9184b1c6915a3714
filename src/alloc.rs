//! Allocator settings of the `edgelit` process.

/// Makes glibc's allocator serve every block from its heaps instead of fresh memory maps, and
/// keep what is freed for the next block. A scan run allocates and frees several hundred
/// megabytes stage after stage; with glibc's defaults each large block is a new map whose pages
/// are faulted in and zeroed again. Measured on the 1.95 M-triangle Buddha, `edgelit run` to
/// `job.gcode` took 1.51–1.56 s with the defaults and 1.42–1.45 s with this, for a peak resident
/// size of 473 MiB instead of 384 MiB (the freed memory is reused, not returned: the process is
/// short-lived).
///
/// The `edgelit` binary calls it first thing in `main`; the benchmarks call it too, so they
/// measure the code as the binary runs it. A no-op off glibc.
pub fn keep_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only changes allocator parameters (glibc takes its own lock for that), and
    // a refused setting (return value 0) leaves glibc's default in place.
    unsafe {
        libc::mallopt(libc::M_MMAP_MAX, 0);
        libc::mallopt(libc::M_TRIM_THRESHOLD, i32::MAX);
    }
}
