//! The position watch: every status report's position held against where the job can be.
//!
//! Two rules, checked on each report while streaming (pure; the supervisor calls it):
//! - **Bounds**: the work position (MPos − WCO) must lie inside the job's X/Y bounds (every
//!   move's end points and the position the job started from) plus [`BOUNDS_MARGIN_MM`].
//! - **Burning**: when the report's `FS` speed is above zero, the position must lie within
//!   [`BURN_TOLERANCE_MM`] of a burn move (a `G1` with the laser on) among the lines that can be
//!   running: from [`WINDOW_BEFORE`] lines before the oldest not-yet-completed line up to the
//!   last acknowledged one. Arcs are judged by their chord only, so a window holding an arc is
//!   not judged (the real arc geometry belongs to `src/gcode/bounds.rs`, \[safety\]).
//!
//! A violation names the line last acknowledged and the position, and the first *suspect* line:
//! the oldest line that could have been running at the last report that passed, so that a
//! resume redoes everything the machine may have burned wrongly since.

use super::model::LineGeom;

/// How far outside the job's bounds the machine may be before the watch stops the job, mm.
/// Positions are exact to a step (0.01 mm or finer); the margin covers a job's own rounding.
pub const BOUNDS_MARGIN_MM: f64 = 1.0;
/// How far from every burn move a burning machine may be, mm.
pub const BURN_TOLERANCE_MM: f64 = 0.5;
/// Lines before the oldest uncompleted one that are still searched for the burn move (the
/// completion window is an estimate of the firmware's buffers).
pub const WINDOW_BEFORE: usize = 8;

/// A position the job cannot explain.
#[derive(Debug, Clone, PartialEq)]
pub struct Violation {
    /// Index of the line last acknowledged.
    pub line_index: usize,
    /// Work position, mm.
    pub position: [f64; 3],
    /// What is wrong.
    pub why: String,
    /// Index of the first line whose burn is suspect.
    pub suspect_from: usize,
}

/// The watch over one streamed job.
#[derive(Debug, Clone)]
pub struct PositionWatch {
    bounds: [f64; 4],
    geometry: Vec<Option<LineGeom>>,
    /// The oldest possibly-running line at the last report that passed.
    trusted_from: usize,
}

impl PositionWatch {
    /// A watch for lines with `geometry` (one entry per streamed line), job bounds `bounds`
    /// ([x0, y0, x1, y1] mm) and the work position the machine started from.
    pub fn new(bounds: Option<[f64; 4]>, start: Option<[f64; 2]>, geometry: Vec<Option<LineGeom>>) -> PositionWatch {
        let mut b = bounds.unwrap_or([f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY]);
        if let Some(p) = start {
            b = [b[0].min(p[0]), b[1].min(p[1]), b[2].max(p[0]), b[3].max(p[1])];
        }
        PositionWatch { bounds: b, geometry, trusted_from: 0 }
    }

    /// Checks one report: `position` (work coordinates, mm), `speed` (the `FS` spindle value),
    /// `completed` (index of the last line known completed) and `acked` (lines acknowledged).
    pub fn check(
        &mut self,
        position: [f64; 3],
        speed: Option<f64>,
        completed: Option<usize>,
        acked: usize,
    ) -> Option<Violation> {
        let first_running = completed.map_or(0, |c| c + 1);
        let last = acked.saturating_sub(1);
        let b = self.bounds;
        let (x, y) = (position[0], position[1]);
        let m = BOUNDS_MARGIN_MM;
        let violation = |why: String, suspect_from: usize| Violation { line_index: last, position, why, suspect_from };
        if b[0].is_finite() && (x < b[0] - m || x > b[2] + m || y < b[1] - m || y > b[3] + m) {
            return Some(violation(
                format!(
                    "outside the job's bounds X{:.3}..{:.3} Y{:.3}..{:.3} (plus the {m} mm margin)",
                    b[0], b[2], b[1], b[3]
                ),
                self.trusted_from,
            ));
        }
        if speed.is_some_and(|s| s > 0.0) && acked > 0 {
            let from = first_running.saturating_sub(WINDOW_BEFORE).min(last);
            let window = &self.geometry[from..=last.min(self.geometry.len().saturating_sub(1))];
            let arcs = window.iter().flatten().any(|g| g.arc);
            let near = window
                .iter()
                .flatten()
                .any(|g| g.burns && distance_to_segment([x, y], g.from, g.to) <= BURN_TOLERANCE_MM);
            if !arcs && !near {
                return Some(violation(
                    format!(
                        "burning (S{}) {BURN_TOLERANCE_MM} mm or more away from every burn move of lines {}..{}",
                        speed.unwrap_or(0.0),
                        from + 1,
                        last + 1
                    ),
                    self.trusted_from,
                ));
            }
        }
        self.trusted_from = first_running;
        None
    }
}

/// Distance from `p` to the segment `a`–`b`.
pub(crate) fn distance_to_segment(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 { (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2).clamp(0.0, 1.0) } else { 0.0 };
    let (cx, cy) = (a[0] + t * dx, a[1] + t * dy);
    ((p[0] - cx).powi(2) + (p[1] - cy).powi(2)).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn seg(from: [f64; 2], to: [f64; 2], burns: bool) -> Option<LineGeom> {
        Some(LineGeom { from, to, burns, arc: false })
    }

    #[test]
    fn distance_to_a_segment_is_the_perpendicular_or_the_nearest_end() {
        assert_eq!(distance_to_segment([5.0, 3.0], [0.0, 0.0], [10.0, 0.0]), 3.0);
        assert_eq!(distance_to_segment([13.0, 4.0], [0.0, 0.0], [10.0, 0.0]), 5.0);
        assert_eq!(distance_to_segment([1.0, 1.0], [1.0, 1.0], [1.0, 1.0]), 0.0);
    }

    #[test]
    fn outside_the_bounds_and_burning_off_the_job_are_violations() {
        // Line 0: G0 to (10,10); line 1: burn to (20,10); line 2: burn to (20,20).
        let geometry = vec![
            seg([0.0, 0.0], [10.0, 10.0], false),
            seg([10.0, 10.0], [20.0, 10.0], true),
            seg([20.0, 10.0], [20.0, 20.0], true),
        ];
        let mut w = PositionWatch::new(Some([0.0, 0.0, 20.0, 20.0]), Some([0.0, 0.0]), geometry);
        assert_eq!(w.check([15.0, 10.2, 0.0], Some(150.0), None, 3), None, "on line 1, within 0.5 mm");
        assert_eq!(w.check([5.0, 5.0, 0.0], Some(0.0), Some(0), 3), None, "a rapid with the laser off");
        let v = w.check([14.0, 16.0, 0.0], Some(150.0), Some(0), 3).unwrap();
        assert!(v.why.contains("burning"), "{}", v.why);
        assert_eq!((v.line_index, v.suspect_from), (2, 1), "suspect since the last good report's oldest running line");
        let v = w.check([20.9, 21.1, 0.0], Some(0.0), Some(1), 3).unwrap();
        assert!(v.why.contains("outside the job's bounds"), "{}", v.why);
        assert_eq!(w.check([20.9, 20.9, 0.0], Some(0.0), Some(1), 3), None, "inside the 1 mm margin");
    }
}
