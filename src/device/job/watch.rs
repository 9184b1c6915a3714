//! The position watch: every status report's position held against where the job can be, and
//! the line the machine has certainly finished learned from the same reports.
//!
//! The job's path comes from the real geometry ([`crate::gcode::bounds::job_path`]): arcs as
//! arcs (centre or radius form), `G91` relative moves, the work offsets `G92`, `G10 L2`/`L20`
//! and `G54`–`G59` followed, in machine coordinates from the [`MachineStart`] the pre-flight
//! read (the head's machine position, and the controller's offsets from `$#`/`$G` when the job
//! switches systems). So the watch stays on for every job the grammar accepts, and compares the
//! reports' `MPos` directly: an offset set mid-job changes `WCO` but not where the machine is.
//!
//! Two rules, checked on each report while streaming (pure; the supervisor calls it):
//! - **Bounds**: the machine position must lie inside the X/Y extent of every move of the job
//!   (arcs by their real extent) and the position the job started from, plus [`BOUNDS_MARGIN_MM`].
//! - **Burning**: when the report's `FS` speed is above zero, the position must lie within
//!   [`BURN_TOLERANCE_MM`] of the path of a burn move (a `G1`/`G2`/`G3` with the laser on) among
//!   the lines that can be running: from [`WINDOW_BEFORE`] lines before the oldest
//!   not-yet-completed line up to the last *sent* one (GRBL runs a line as soon as it has it,
//!   before its `ok` reaches the sender).
//!
//! **Completion** ([`PositionWatch::reached`]): the oldest line among those that can be running
//! (up to the last sent) whose path holds the reported position within [`REACH_TOLERANCE_MM`] is
//! the one running; every line before it has run to its end point. Taking the oldest match errs
//! towards "not yet done" where the path crosses itself. The supervisor still never counts a
//! line completed before it is acknowledged.
//!
//! A violation names the line last acknowledged and the position, and the first *suspect* line:
//! the oldest line that could have been running at the last report that passed, so that a
//! resume redoes everything the machine may have burned wrongly since.

use crate::device::grbl::streamer::JobLine;
use crate::gcode::bounds::{job_path, MachineStart, PathMove};
use crate::gcode::grammar::{parse_job, Policy};

/// How far outside the job's bounds the machine may be before the watch stops the job, mm.
/// Positions are exact to a step (0.01 mm or finer); the margin covers a job's own rounding.
pub const BOUNDS_MARGIN_MM: f64 = 1.0;
/// How far from every burn move a burning machine may be, mm.
pub const BURN_TOLERANCE_MM: f64 = 0.5;
/// How close to a line's path a report must be to show that line running, mm: a step (0.0125 mm
/// at 80 steps/mm), the report's 0.001 mm rounding and GRBL's arc chords (`$12` = 0.002 mm).
pub const REACH_TOLERANCE_MM: f64 = 0.05;
/// Lines before the oldest uncompleted one that are still searched for the burn move.
pub const WINDOW_BEFORE: usize = 8;

/// A position the job cannot explain.
#[derive(Debug, Clone, PartialEq)]
pub struct Violation {
    /// Index of the line last acknowledged.
    pub line_index: usize,
    /// Machine position, mm.
    pub position: [f64; 3],
    /// What is wrong.
    pub why: String,
    /// Index of the first line whose burn is suspect.
    pub suspect_from: usize,
}

/// The path of each of `lines` (the streamed lines, in order) run from `start`: `None` for a
/// line that does not move. `Err` names the line whose geometry cannot be followed (an arc with
/// no centre).
pub fn watch_path(lines: &[JobLine], start: &MachineStart) -> Result<Vec<Option<PathMove>>, String> {
    let text: Vec<&str> = lines.iter().map(|l| l.send.as_str()).collect();
    let all = Policy { allow_system_commands: true, allow_settings_reset: true, allow_startup_blocks: true };
    let program = parse_job(text.join("\n").as_bytes(), &all).map_err(|r| {
        let first = r.first().map(|r| (r.line, r.reason.clone()));
        match first {
            Some((i, why)) => format!("line {}: {why}", lines.get(i.saturating_sub(1)).map_or(0, |l| l.number)),
            None => "the job does not parse".to_string(),
        }
    })?;
    let moves = job_path(&program, start)
        .map_err(|e| format!("line {}: {}", lines.get(e.line.saturating_sub(1)).map_or(0, |l| l.number), e.reason))?;
    let mut out = vec![None; lines.len()];
    for m in moves {
        if let Some(slot) = out.get_mut(m.line.saturating_sub(1)) {
            *slot = Some(m);
        }
    }
    Ok(out)
}

/// The watch over one streamed job.
#[derive(Debug, Clone)]
pub struct PositionWatch {
    bounds: [f64; 4],
    geometry: Vec<Option<PathMove>>,
    /// The oldest possibly-running line at the last report that passed.
    trusted_from: usize,
}

impl PositionWatch {
    /// A watch for lines with `geometry` (one entry per streamed line, machine coordinates, see
    /// [`watch_path`]) started from `start` (X, Y).
    pub fn new(start: Option<[f64; 2]>, geometry: Vec<Option<PathMove>>) -> PositionWatch {
        let mut b = [f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY];
        let mut grow = |e: [f64; 4]| b = [b[0].min(e[0]), b[1].min(e[1]), b[2].max(e[2]), b[3].max(e[3])];
        for m in geometry.iter().flatten() {
            grow(m.extent);
        }
        if let Some(p) = start {
            grow([p[0], p[1], p[0], p[1]]);
        }
        PositionWatch { bounds: b, geometry, trusted_from: 0 }
    }

    /// The job's X/Y bounds the watch holds positions against (before the margin), if any move.
    pub fn bounds(&self) -> Option<[f64; 4]> {
        self.bounds[0].is_finite().then_some(self.bounds)
    }

    /// Checks one report: `position` (machine coordinates, mm), `speed` (the `FS` spindle value),
    /// `completed` (index of the last line known completed), `acked` (lines acknowledged) and
    /// `sent` (lines sent: GRBL may be running any of them).
    pub fn check(
        &mut self,
        position: [f64; 3],
        speed: Option<f64>,
        completed: Option<usize>,
        acked: usize,
        sent: usize,
    ) -> Option<Violation> {
        let first_running = completed.map_or(0, |c| c + 1);
        let last = acked.saturating_sub(1);
        let last_sent = sent.max(acked).saturating_sub(1);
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
        if speed.is_some_and(|s| s > 0.0) && sent.max(acked) > 0 && !self.geometry.is_empty() {
            let end = last_sent.min(self.geometry.len() - 1);
            let from = first_running.saturating_sub(WINDOW_BEFORE).min(end);
            let window = &self.geometry[from..=end];
            let near = window.iter().flatten().any(|g| g.burns && g.shape.distance([x, y]) <= BURN_TOLERANCE_MM);
            if !near {
                return Some(violation(
                    format!(
                        "burning (S{}) {BURN_TOLERANCE_MM} mm or more away from every burn move of lines {}..{}",
                        speed.unwrap_or(0.0),
                        from + 1,
                        end + 1
                    ),
                    self.trusted_from,
                ));
            }
        }
        self.trusted_from = first_running;
        None
    }

    /// The line running at a report at `position` (machine coordinates): the oldest line from
    /// index `from` to `last` (inclusive; the last line sent) whose path holds it within
    /// [`REACH_TOLERANCE_MM`].
    /// Every line before it has run to its end. `None`: no line there (nothing learned).
    pub fn reached(&self, position: [f64; 3], from: usize, last: usize) -> Option<usize> {
        let end = last.min(self.geometry.len().checked_sub(1)?);
        (from..=end).find(|&i| {
            self.geometry[i].is_some_and(|g| g.shape.distance([position[0], position[1]]) <= REACH_TOLERANCE_MM)
        })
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
    use crate::device::grbl::streamer::prepare_lines;
    use crate::gcode::bounds::PathShape;

    fn seg(from: [f64; 2], to: [f64; 2], burns: bool) -> Option<PathMove> {
        let extent = [from[0].min(to[0]), from[1].min(to[1]), from[0].max(to[0]), from[1].max(to[1])];
        Some(PathMove { line: 0, shape: PathShape::Segment { from, to }, burns, extent })
    }

    #[test]
    fn the_path_follows_offsets_and_arcs_line_by_line() {
        // G92 makes machine (10,10) X0 Y0; the arc turns around machine (0,10) to (0,20).
        let lines = prepare_lines("G21 G90\nG0 X10 Y10\nG92 X0 Y0\nM4 S0\nG3 X-10 Y10 I-10 J0 S100 F600\n").unwrap();
        let path = watch_path(&lines, &MachineStart::at([0.0; 3])).unwrap();
        assert_eq!(path.len(), 5);
        assert!(path[0].is_none() && path[2].is_none() && path[3].is_none(), "{path:?}");
        assert!(!path[1].unwrap().burns);
        let arc = path[4].unwrap();
        assert!(arc.burns);
        assert!(arc.shape.distance([7.0711, 17.0711]) < 1e-3, "{arc:?}");
        assert!((arc.shape.distance([5.0, 15.0]) - 2.9289).abs() < 1e-3, "the chord's middle is off the arc");
        assert!((arc.shape.distance([10.0, 0.0]) - 10.0).abs() < 1e-9, "beyond the sweep: the nearest end");
        let mut w = PositionWatch::new(Some([0.0, 0.0]), path);
        assert_eq!(w.bounds(), Some([0.0, 0.0, 10.0, 20.0]));
        assert_eq!(w.check([7.0711, 17.0711, 0.0], Some(100.0), Some(3), 5, 5), None);
        assert!(w.check([5.0, 15.0, 0.0], Some(100.0), Some(3), 5, 5).is_some());
        assert_eq!(
            w.check([7.0711, 17.0711, 0.0], Some(100.0), Some(3), 4, 5),
            None,
            "on the arc sent but not yet acknowledged: GRBL may be running it"
        );
        assert!(w.check([7.0711, 17.0711, 0.0], Some(100.0), Some(3), 4, 4).is_some(), "the arc not sent yet");
        assert_eq!(w.reached([3.0, 3.0, 0.0], 0, 4), Some(1), "on the G0 of line 2");
        assert_eq!(w.reached([7.0711, 17.0711, 0.0], 0, 4), Some(4));
        assert_eq!(w.reached([5.0, 15.0, 0.0], 0, 4), None);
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
        let mut w = PositionWatch::new(Some([0.0, 0.0]), geometry);
        assert_eq!(w.check([15.0, 10.2, 0.0], Some(150.0), None, 3, 3), None, "on line 1, within 0.5 mm");
        assert_eq!(w.check([5.0, 5.0, 0.0], Some(0.0), Some(0), 3, 3), None, "a rapid with the laser off");
        let v = w.check([14.0, 16.0, 0.0], Some(150.0), Some(0), 3, 3).unwrap();
        assert!(v.why.contains("burning"), "{}", v.why);
        assert_eq!((v.line_index, v.suspect_from), (2, 1), "suspect since the last good report's oldest running line");
        let v = w.check([20.9, 21.1, 0.0], Some(0.0), Some(1), 3, 3).unwrap();
        assert!(v.why.contains("outside the job's bounds"), "{}", v.why);
        assert_eq!(w.check([20.9, 20.9, 0.0], Some(0.0), Some(1), 3, 3), None, "inside the 1 mm margin");
    }
}
