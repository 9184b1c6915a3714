//! Job time the way GRBL 1.1 moves: acceleration-limited trapezoids, junction-deviation corner
//! speeds and a look-ahead of a few blocks.
//!
//! The model follows `grbl/planner.c` (1.1h) block by block:
//! - each straight move is a block with a unit vector; its acceleration and rapid rate are the
//!   largest the per-axis limits allow along it (`limit_value_by_axis_maximum`), its nominal speed
//!   the programmed feed clamped to that rapid rate (a `G0` runs at the rapid rate), at least 1 mm/min;
//! - the entry speed of a block is at most the junction speed from the junction deviation
//!   (`v² = a·δ·sin(θ/2) / (1 − sin(θ/2))`, a straight continuation is unlimited, a reversal stops)
//!   and at most the smaller of its and the previous block's nominal speed;
//! - the first block after the planner ran empty starts from rest; a sync (`M3/M4/M5` state change,
//!   `M8/M9`) empties the planner, so motion stops there; the job ends at rest;
//! - look-ahead: GRBL replans (reverse pass, then forward pass) every time a block enters its
//!   buffer, always planning the newest block to stop. With the stream keeping the buffer full,
//!   block *i* is committed while blocks *i … i+B−1* are in the buffer (B = `planner_blocks`, 15 on a
//!   stock build): its exit speed is the largest from which blocks *i+1 … i+B−1* can still stop,
//!   reached from its fixed entry speed;
//! - each block then runs a trapezoid (or triangle) from entry to exit speed.
//!
//! Zero-length moves make no block (GRBL drops blocks with no steps). The head is assumed to start
//! at rest at the given start position.

use glam::DVec3;

/// The machine limits the estimate needs (GRBL `$110-$112`, `$120-$122`, `$11`, planner size).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MachineLimits {
    /// Maximum rate per axis X, Y, Z in mm/min (`$110`, `$111`, `$112`).
    pub max_rate_mm_min: [f64; 3],
    /// Acceleration per axis X, Y, Z in mm/s² (`$120`, `$121`, `$122`).
    pub accel_mm_s2: [f64; 3],
    /// Junction deviation in mm (`$11`).
    pub junction_deviation_mm: f64,
    /// Usable planner blocks, the executing one included (15 on GRBL 1.1 AVR).
    pub planner_blocks: usize,
}

/// One step of a program as the planner sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Motion {
    /// A straight move to `to` (mm); `feed_mm_min: None` is a rapid (`G0`).
    Line {
        /// Target position in mm.
        to: DVec3,
        /// Programmed feed in mm/min, `None` for a rapid.
        feed_mm_min: Option<f64>,
    },
    /// The planner runs empty here (motion comes to rest): an `M3/M4/M5` change, `M8/M9`.
    Sync,
}

/// The estimated job time.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct Estimate {
    /// Motion time in seconds with acceleration, corners and look-ahead.
    pub seconds: f64,
    /// Length ÷ speed: every block at its nominal speed (feed clamped to the axis limits).
    pub naive_seconds: f64,
    /// Planner blocks (non-zero moves).
    pub blocks: usize,
}

/// One planner block in mm and mm/s.
#[derive(Debug, Clone, Copy)]
struct Block {
    length: f64,
    accel: f64,
    nominal: f64,
    max_entry_sq: f64,
}

/// Estimates the motion time of `motions` starting at rest at `start` (see the module doc).
pub fn estimate(motions: &[Motion], start: DVec3, limits: &MachineLimits) -> Estimate {
    let max_rate = limits.max_rate_mm_min.map(|v| v / 60.0);
    let accel = limits.accel_mm_s2;
    let mut result = Estimate::default();
    let mut run: Vec<Block> = Vec::new();
    let mut pos = start;
    let mut prev: Option<(DVec3, f64)> = None; // previous unit vector and nominal speed in this run
    let flush = |run: &mut Vec<Block>, result: &mut Estimate| {
        result.seconds += run_time(run, limits.planner_blocks.max(1));
        run.clear();
    };
    for m in motions {
        match *m {
            Motion::Sync => {
                flush(&mut run, &mut result);
                prev = None;
            }
            Motion::Line { to, feed_mm_min } => {
                let delta = to - pos;
                pos = to;
                let length = delta.length();
                if length < 1e-9 {
                    continue;
                }
                let unit = delta / length;
                let rapid = limit_by_axis(max_rate, unit);
                let nominal = feed_mm_min.map_or(rapid, |f| (f / 60.0).min(rapid)).max(1.0 / 60.0);
                let block_accel = limit_by_axis(accel, unit);
                let max_entry_sq = match prev {
                    None => 0.0,
                    Some((prev_unit, prev_nominal)) => {
                        let junction = junction_speed_sq(prev_unit, unit, accel, limits.junction_deviation_mm);
                        nominal.min(prev_nominal).powi(2).min(junction)
                    }
                };
                prev = Some((unit, nominal));
                run.push(Block { length, accel: block_accel, nominal, max_entry_sq });
                result.naive_seconds += length / nominal;
                result.blocks += 1;
            }
        }
    }
    flush(&mut run, &mut result);
    result
}

/// GRBL's `limit_value_by_axis_maximum`: the largest value along `unit` within each axis' limit.
fn limit_by_axis(max: [f64; 3], unit: DVec3) -> f64 {
    let mut limit = f64::INFINITY;
    for (m, u) in max.iter().zip(unit.to_array()) {
        if u != 0.0 {
            limit = limit.min((m / u).abs());
        }
    }
    limit
}

/// The junction speed² (mm²/s²) between two unit vectors (grbl/planner.c, `plan_buffer_line`).
pub fn junction_speed_sq(prev_unit: DVec3, unit: DVec3, accel: [f64; 3], deviation_mm: f64) -> f64 {
    let cos_theta = -prev_unit.dot(unit);
    if cos_theta > 0.999999 {
        0.0 // a reversal: MINIMUM_JUNCTION_SPEED is 0
    } else if cos_theta < -0.999999 {
        f64::INFINITY // straight on: only the nominal speeds limit it
    } else {
        let junction_unit = (unit - prev_unit).normalize();
        let junction_accel = limit_by_axis(accel, junction_unit);
        let sin_theta_d2 = (0.5 * (1.0 - cos_theta)).sqrt();
        (junction_accel * deviation_mm * sin_theta_d2 / (1.0 - sin_theta_d2)).max(0.0)
    }
}

/// Time of one run of blocks that starts and ends at rest, with a look-ahead of `window` blocks.
fn run_time(run: &[Block], window: usize) -> f64 {
    let mut total = 0.0;
    let mut entry_sq = 0.0;
    for i in 0..run.len() {
        // Reverse pass over the blocks after i that share the buffer with it; the newest stops.
        let last = (i + window - 1).min(run.len() - 1);
        let mut exit_sq = 0.0;
        for j in (i + 1..=last).rev() {
            let b = &run[j];
            exit_sq = b.max_entry_sq.min(exit_sq + 2.0 * b.accel * b.length);
        }
        let b = &run[i];
        // Forward: what block i can reach from its committed entry speed.
        let exit_sq = exit_sq.min(entry_sq + 2.0 * b.accel * b.length);
        total += trapezoid_time(b.length, b.accel, b.nominal, entry_sq.sqrt(), exit_sq.sqrt());
        entry_sq = exit_sq;
    }
    total
}

/// Seconds to cover `length` mm from speed `v0` to `v1` (mm/s), accelerating and decelerating at
/// `accel` (mm/s²), cruising at most at `nominal`. Expects `v0, v1` reachable (as planned).
pub fn trapezoid_time(length: f64, accel: f64, nominal: f64, v0: f64, v1: f64) -> f64 {
    let v0 = v0.min(nominal);
    let v1 = v1.min(nominal);
    let accel_dist = (nominal * nominal - v0 * v0) / (2.0 * accel);
    let decel_dist = (nominal * nominal - v1 * v1) / (2.0 * accel);
    if accel_dist + decel_dist <= length {
        (nominal - v0) / accel + (nominal - v1) / accel + (length - accel_dist - decel_dist) / nominal
    } else {
        // Triangle: the peak speed where the acceleration and deceleration ramps meet.
        let peak = ((2.0 * accel * length + v0 * v0 + v1 * v1) / 2.0).sqrt().max(v0.max(v1));
        (peak - v0) / accel + (peak - v1) / accel
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn limits(accel: f64, rate_mm_min: f64, deviation: f64, blocks: usize) -> MachineLimits {
        MachineLimits {
            max_rate_mm_min: [rate_mm_min; 3],
            accel_mm_s2: [accel; 3],
            junction_deviation_mm: deviation,
            planner_blocks: blocks,
        }
    }

    fn line(x: f64, y: f64, feed: f64) -> Motion {
        Motion::Line { to: DVec3::new(x, y, 0.0), feed_mm_min: Some(feed) }
    }

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-9 * b.abs().max(1.0)
    }

    #[test]
    fn single_move_is_a_trapezoid() {
        // 100 mm at 100 mm/s, 1000 mm/s²: ramps of 0.1 s and 5 mm each, 90 mm cruise (0.9 s).
        let e = estimate(&[line(100.0, 0.0, 6000.0)], DVec3::ZERO, &limits(1000.0, 24000.0, 0.01, 15));
        assert!(close(e.seconds, 1.1), "{}", e.seconds);
        assert!(close(e.naive_seconds, 1.0));
    }

    #[test]
    fn short_move_is_a_triangle() {
        // 2 mm never reaches 100 mm/s: peak sqrt(a·L) = sqrt(2000), time 2·peak/a.
        let e = estimate(&[line(2.0, 0.0, 6000.0)], DVec3::ZERO, &limits(1000.0, 24000.0, 0.01, 15));
        assert!(close(e.seconds, 2.0 * 2000f64.sqrt() / 1000.0), "{}", e.seconds);
    }

    #[test]
    fn collinear_moves_run_through_without_slowing() {
        let l = limits(1000.0, 24000.0, 0.01, 15);
        let e = estimate(&[line(50.0, 0.0, 6000.0), line(100.0, 0.0, 6000.0)], DVec3::ZERO, &l);
        assert!(close(e.seconds, 1.1), "{}", e.seconds);
    }

    #[test]
    fn right_angle_corner_slows_to_the_junction_deviation_speed() {
        let (a, v, dev) = (1000.0, 100.0, 0.01);
        let e =
            estimate(&[line(50.0, 0.0, 6000.0), line(50.0, 50.0, 6000.0)], DVec3::ZERO, &limits(a, 24000.0, dev, 15));
        // 90°: sin(θ/2) = √½, the junction direction (−1, 1)/√2 allows a·√2.
        let s = 0.5f64.sqrt();
        let vj = (a * 2f64.sqrt() * dev * s / (1.0 - s)).sqrt();
        let ramp_t = v / a;
        let ramp_d = v * v / (2.0 * a);
        let corner_t = (v - vj) / a;
        let corner_d = (v * v - vj * vj) / (2.0 * a);
        let one_leg = ramp_t + corner_t + (50.0 - ramp_d - corner_d) / v;
        assert!(close(e.seconds, 2.0 * one_leg), "{} vs {}", e.seconds, 2.0 * one_leg);
        assert!(vj > 5.8 && vj < 5.9, "{vj}");
    }

    #[test]
    fn reversal_stops_and_sync_stops() {
        let l = limits(1000.0, 24000.0, 0.01, 15);
        let back = estimate(&[line(50.0, 0.0, 6000.0), line(0.0, 0.0, 6000.0)], DVec3::ZERO, &l);
        let single = estimate(&[line(50.0, 0.0, 6000.0)], DVec3::ZERO, &l).seconds;
        assert!(close(back.seconds, 2.0 * single));
        let synced = estimate(&[line(50.0, 0.0, 6000.0), Motion::Sync, line(100.0, 0.0, 6000.0)], DVec3::ZERO, &l);
        assert!(close(synced.seconds, 2.0 * single));
    }

    #[test]
    fn feed_above_the_axis_maximum_is_clamped_and_diagonals_use_both_axes() {
        let l = limits(1000.0, 6000.0, 0.01, 15);
        let fast = estimate(&[line(100.0, 0.0, 60000.0)], DVec3::ZERO, &l);
        assert!(close(fast.seconds, 1.1));
        // A 45° move may go √2 faster and accelerate √2 harder than either axis alone.
        let l = limits(1000.0, 24000.0, 0.01, 15);
        let d = 100.0 / 2f64.sqrt();
        let diag = estimate(&[Motion::Line { to: DVec3::new(d, d, 0.0), feed_mm_min: None }], DVec3::ZERO, &l);
        let (v, a) = (400.0 * 2f64.sqrt(), 1000.0 * 2f64.sqrt());
        let expect = trapezoid_like(100.0, a, v);
        assert!(close(diag.seconds, expect), "{} vs {expect}", diag.seconds);
    }

    /// Rest-to-rest time by the textbook formula (independent of `trapezoid_time`).
    fn trapezoid_like(l: f64, a: f64, v: f64) -> f64 {
        if v * v / a <= l {
            v / a + l / v
        } else {
            2.0 * (l / a).sqrt()
        }
    }

    #[test]
    fn short_look_ahead_is_slower_than_unlimited() {
        // 40 collinear 1 mm moves at 200 mm/s: with the whole job in view this is one 40 mm move;
        // with 15 blocks the head must always be able to stop within 14 mm.
        let moves: Vec<Motion> = (1..=40).map(|i| line(i as f64, 0.0, 12000.0)).collect();
        let all = estimate(&moves, DVec3::ZERO, &limits(1000.0, 24000.0, 0.01, 1000));
        assert!(close(all.seconds, trapezoid_like(40.0, 1000.0, 200.0)), "{}", all.seconds);
        let grbl = estimate(&moves, DVec3::ZERO, &limits(1000.0, 24000.0, 0.01, 15));
        assert!(grbl.seconds > all.seconds * 1.01, "{} vs {}", grbl.seconds, all.seconds);
        // One block of look-ahead: every move starts and ends at rest.
        let none = estimate(&moves, DVec3::ZERO, &limits(1000.0, 24000.0, 0.01, 1));
        assert!(close(none.seconds, 40.0 * trapezoid_like(1.0, 1000.0, 200.0)));
    }
}
