//! The documented upper bound of every count option (README, "Limits"): a value above it is a
//! usage error (exit 2, with `--json` the usual `{"error", "exit_code"}` object) before any work
//! starts, instead of a run that exhausts memory or time. Lower bounds stay with the options.

/// `--hausdorff-samples`: points sampled on each surface for the Hausdorff distance.
pub const HAUSDORFF_SAMPLES: u64 = 10_000_000;
/// `demo-scan --triangles`: the synthetic scan's size (10 M triangles is a 500 MB STL).
pub const DEMO_TRIANGLES: u64 = 10_000_000;
/// Face counts: `simplify --target-faces`, `run --faces`, `repair --min-component-faces`.
pub const FACES: u64 = 100_000_000;
/// Quad counts: `quad --target-quads`, `run --quads`, and U × V of `quad --grid`.
pub const QUADS: u64 = 1_000_000;
/// `--plan-budget-ms`: the stroke-order search budget (10 minutes).
pub const PLAN_BUDGET_MS: u64 = 600_000;

/// A clap value parser for a whole number from 0 to `MAX`, converted to `T`.
pub fn count<T: TryFrom<u64>, const MAX: u64>(text: &str) -> Result<T, String> {
    let v: u64 = text.trim().parse().map_err(|_| format!("{text:?} is not a whole number"))?;
    if v > MAX {
        return Err(format!("{v} is above the upper bound {MAX}"));
    }
    T::try_from(v).map_err(|_| format!("{v} does not fit"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_above_the_bound_are_refused() {
        assert_eq!(count::<usize, 10>("10"), Ok(10));
        assert!(count::<usize, 10>("11").unwrap_err().contains("upper bound 10"));
        assert!(count::<u32, 10>("-1").is_err());
        assert!(count::<u32, { u64::MAX }>("4294967296").unwrap_err().contains("does not fit"));
    }
}
