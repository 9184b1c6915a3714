//! The job model: a program followed line by line for its modal state (units, distance mode,
//! spindle, S, feed, coolant, position), its bounds, its planner motions (for the estimate) and a
//! naive time per line (for progress). Pure; shared by the pre-flight travel check, the resume
//! plan and the progress display.

use crate::device::grbl::streamer::{words, JobLine};
use crate::plan::estimate::{MachineLimits, Motion};
use crate::profile::Profile;
use glam::DVec3;

/// Modal state of a program after some lines, as far as resuming needs it.
#[derive(Debug, Clone, PartialEq)]
pub struct ModalState {
    /// `G20` or `G21`.
    pub units: &'static str,
    /// True under `G91`.
    pub relative: bool,
    /// `G0`, `G1`, `G2`, `G3` or `G80`.
    pub motion: String,
    /// `M3`, `M4` or `M5`.
    pub spindle: &'static str,
    /// Last S.
    pub s: f64,
    /// Last F (None: never set).
    pub feed: Option<f64>,
    /// Mist (`M7`) and flood (`M8`) on.
    pub coolant: (bool, bool),
    /// Position in program coordinates (the program's units).
    pub position: [f64; 3],
}

impl Default for ModalState {
    fn default() -> Self {
        ModalState {
            units: "G21",
            relative: false,
            motion: "G0".into(),
            spindle: "M5",
            s: 0.0,
            feed: None,
            coolant: (false, false),
            position: [0.0; 3],
        }
    }
}

/// What one line did to the modal state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Step {
    /// The line moved the position.
    pub moved: bool,
    /// The line changes the spindle or coolant (a planner sync).
    pub sync: bool,
}

impl ModalState {
    /// Applies one compacted line. Errors name what the driver cannot follow (coordinate offsets
    /// that would make a resume position wrong).
    pub(crate) fn apply(&mut self, send: &str) -> std::result::Result<Step, String> {
        if send.starts_with('$') {
            return Ok(Step { moved: false, sync: false });
        }
        let ws = words(send);
        let mut target = self.position;
        let mut axis = false;
        let mut sync = false;
        let mut nonmodal_axes = false;
        for (l, v) in &ws {
            let num = || v.parse::<f64>().map_err(|_| format!("{l}{v}: not a number"));
            match (l, v.as_str()) {
                ('G', "20") => self.units = "G20",
                ('G', "21") => self.units = "G21",
                ('G', "90") => self.relative = false,
                ('G', "91") => self.relative = true,
                ('G', g @ ("0" | "1" | "2" | "3" | "80")) => self.motion = format!("G{g}"),
                ('G', g @ ("92" | "92.1" | "10" | "28" | "30" | "53" | "54" | "55" | "56" | "57" | "58" | "59")) => {
                    if !matches!(g, "54") {
                        return Err(format!(
                            "G{g} (coordinate offsets and homing moves are not followed by the journal)"
                        ));
                    }
                    nonmodal_axes = matches!(g, "28" | "30" | "92" | "10");
                }
                ('M', "3") => {
                    sync |= self.spindle != "M3";
                    self.spindle = "M3"
                }
                ('M', "4") => {
                    sync |= self.spindle != "M4";
                    self.spindle = "M4"
                }
                ('M', "5") | ('M', "2") | ('M', "30") => {
                    sync |= self.spindle != "M5";
                    self.spindle = "M5"
                }
                ('M', "7") => {
                    sync = true;
                    self.coolant.0 = true
                }
                ('M', "8") => {
                    sync = true;
                    self.coolant.1 = true
                }
                ('M', "9") => {
                    sync = true;
                    self.coolant = (false, false)
                }
                ('S', _) => self.s = num()?,
                ('F', _) => self.feed = Some(num()?),
                ('X' | 'Y' | 'Z', _) => {
                    let a = (*l as u8 - b'X') as usize;
                    let value = num()?;
                    target[a] = if self.relative { target[a] + value } else { value };
                    axis = true;
                }
                _ => {}
            }
        }
        if nonmodal_axes {
            return Ok(Step { moved: false, sync });
        }
        let moved = axis && self.motion != "G80";
        if moved {
            self.position = target;
        }
        Ok(Step { moved, sync })
    }

    /// Lines that bring a freshly reset controller to this state, laser off during the move.
    pub fn restore_lines(&self) -> Vec<String> {
        let f = |v: f64| format!("{v:.3}");
        let p = self.position;
        let mut out =
            vec!["M5S0".to_string(), format!("{}G90", self.units), format!("G0X{}Y{}Z{}", f(p[0]), f(p[1]), f(p[2]))];
        if self.relative {
            out.push("G91".into());
        }
        if self.coolant.0 {
            out.push("M7".into());
        }
        if self.coolant.1 {
            out.push("M8".into());
        }
        let s = f(self.s).trim_end_matches('0').trim_end_matches('.').to_string();
        let s = if s.is_empty() { "0".to_string() } else { s };
        if self.spindle == "M5" {
            out.push(format!("S{s}"));
        } else {
            out.push(format!("{}S{s}", self.spindle));
        }
        match (self.motion.as_str(), self.feed) {
            ("G1" | "G2" | "G3", Some(feed)) => out.push(format!("G1F{}", f(feed))),
            (_, Some(feed)) => out.push(format!("G0F{}", f(feed))),
            _ => {}
        }
        out
    }
}

/// Where one line moves, in mm of the program's coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineGeom {
    /// Start point (X, Y).
    pub from: [f64; 2],
    /// End point (X, Y).
    pub to: [f64; 2],
    /// A feed move with the laser on (`G1`/`G2`/`G3` under `M3`/`M4` with S > 0).
    pub burns: bool,
    /// An arc (`G2`/`G3`): the straight segment is only its chord.
    pub arc: bool,
}

/// A program followed line by line: bounds, planner motions, naive time per line.
#[derive(Debug, Clone)]
pub(crate) struct JobModel {
    /// X/Y bounds of every move, mm: [x0, y0, x1, y1] (the start position included).
    pub bounds: Option<[f64; 4]>,
    /// The planner motions (for the estimate).
    pub motions: Vec<Motion>,
    /// Cumulative length/feed seconds after each line (for progress).
    pub cumulative: Vec<f64>,
    /// Per line: where it moves (None: it does not move).
    pub geometry: Vec<Option<LineGeom>>,
    /// The modal state after the last line.
    pub final_state: ModalState,
    /// The first line the model cannot follow (coordinate offsets): bounds and resume are unsure.
    pub unfollowed: Option<String>,
}

/// Follows `lines` from `start`: bounds, motions, per-line geometry and time.
pub(crate) fn follow(lines: &[JobLine], start: &ModalState, limits: &MachineLimits) -> JobModel {
    let mut st = start.clone();
    let mut bounds: Option<[f64; 4]> = None;
    let mut motions = Vec::new();
    let mut cumulative = Vec::with_capacity(lines.len());
    let mut geometry = Vec::with_capacity(lines.len());
    let mut total = 0.0;
    let mut unfollowed = None;
    let mm = |st: &ModalState, v: f64| if st.units == "G20" { v * 25.4 } else { v };
    for l in lines {
        let before = st.position;
        let step = match st.apply(&l.send) {
            Ok(step) => step,
            Err(e) => {
                unfollowed.get_or_insert(format!("line {}: {e}", l.number));
                Step { moved: false, sync: false }
            }
        };
        if step.sync {
            motions.push(Motion::Sync);
        }
        if step.moved {
            let p = st.position;
            for q in [before, p] {
                let (x, y) = (mm(&st, q[0]), mm(&st, q[1]));
                bounds = Some(match bounds {
                    None => [x, y, x, y],
                    Some(b) => [b[0].min(x), b[1].min(y), b[2].max(x), b[3].max(y)],
                });
            }
            let to = DVec3::new(mm(&st, p[0]), mm(&st, p[1]), mm(&st, p[2]));
            let rapid = st.motion == "G0";
            let feed = if rapid { None } else { st.feed.map(|f| mm(&st, f)) };
            motions.push(Motion::Line { to, feed_mm_min: feed });
            let d = DVec3::from_array(p.map(|v| mm(&st, v))) - DVec3::from_array(before.map(|v| mm(&st, v)));
            let speed = feed.unwrap_or(limits.max_rate_mm_min[0]).max(1.0) / 60.0;
            total += d.length() / speed;
            geometry.push(Some(LineGeom {
                from: [mm(&st, before[0]), mm(&st, before[1])],
                to: [mm(&st, p[0]), mm(&st, p[1])],
                burns: !rapid && st.spindle != "M5" && st.s > 0.0,
                arc: matches!(st.motion.as_str(), "G2" | "G3"),
            }));
        } else {
            geometry.push(None);
        }
        cumulative.push(total);
    }
    JobModel { bounds, motions, cumulative, geometry, final_state: st, unfollowed }
}

/// The planner model's limits for `profile` (Z from the G-code writer's defaults).
pub(crate) fn machine_limits(profile: &Profile) -> MachineLimits {
    let z = crate::gcode::JobSettings::default();
    MachineLimits {
        max_rate_mm_min: [profile.max_rate_mm_min[0], profile.max_rate_mm_min[1], z.z_max_rate_mm_min],
        accel_mm_s2: [profile.accel_mm_s2[0], profile.accel_mm_s2[1], z.z_accel_mm_s2],
        junction_deviation_mm: profile.junction_deviation_mm,
        planner_blocks: profile.planner_blocks as usize,
    }
}
