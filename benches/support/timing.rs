//! Timing shared by the benchmarks (included with `#[path = "support/timing.rs"] mod timing;`).

use std::time::Instant;

/// Median wall time of `runs` calls of `f`, in seconds, and the last result.
pub fn median<T>(runs: usize, mut f: impl FnMut() -> T) -> (f64, T) {
    let mut times = Vec::with_capacity(runs);
    let mut last = None;
    for _ in 0..runs {
        let t = Instant::now();
        last = Some(f());
        times.push(t.elapsed().as_secs_f64());
    }
    times.sort_by(f64::total_cmp);
    (times[runs / 2], last.expect("at least one run"))
}
