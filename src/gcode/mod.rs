//! Planned strokes + machine and material settings → a GRBL 1.1 laser-mode program.
//!
//! [`JobSettings`] holds everything the writer and the time estimate need, read from a machine
//! profile and one of its materials ([`JobSettings::load`], [`JobSettings::from_profile`]). [`build_job`]
//! checks the pattern against the work area, plans it ([`crate::plan`]), writes the program
//! ([`writer`]) and estimates its time ([`crate::plan::estimate`]).

pub mod bounds;
pub mod grammar;
pub mod streamable;
pub mod writer;

use crate::error::{Error, Result};
use crate::pattern::Pattern;
use crate::plan::estimate::{estimate, Estimate, MachineLimits};
use crate::plan::{self, PlanOptions, PlanReport};
use glam::DVec3;
use std::time::Instant;

/// Name of the built-in machine profile.
pub const DEFAULT_PROFILE: &str = "grbl-1.1-co2-40w";
/// Name of the built-in material of [`DEFAULT_PROFILE`].
pub const DEFAULT_MATERIAL: &str = "acrylic-3mm-cast";

/// Power, speed and passes of one operation (engrave or cut).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct OperationSettings {
    /// Laser power in percent of the machine's maximum (`S = power_pct / 100 · s_max`).
    pub power_pct: f64,
    /// Feed while burning, mm/min.
    pub speed_mm_min: f64,
    /// How many times every stroke is drawn (≥ 1).
    pub passes: u32,
    /// Lower the head by this much (mm) before each pass after the first; `None` keeps Z.
    pub z_step_mm: Option<f64>,
    /// Air assist on during this operation.
    pub air_assist: bool,
}

/// Everything the G-code writer and the time estimate need from machine and material.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct JobSettings {
    /// Machine profile name (goes into the header).
    pub profile: String,
    /// Material name (goes into the header).
    pub material: String,
    /// `$30`: the S value of full power.
    pub s_max: f64,
    /// `M4` (dynamic power, recommended) or `M3` (constant power).
    pub power_command: String,
    /// `M8` (flood) or `M7` (mist) for air assist; `None` if the machine has none.
    pub air_command: Option<String>,
    /// Work area `[x, y]` in mm from the origin (0, 0).
    pub work_area_mm: [f64; 2],
    /// `$110`, `$111`: maximum rate per axis, mm/min.
    pub max_rate_mm_min: [f64; 2],
    /// `$120`, `$121`: acceleration per axis, mm/s².
    pub accel_mm_s2: [f64; 2],
    /// `$112`: Z maximum rate, mm/min (used by Z steps between passes).
    pub z_max_rate_mm_min: f64,
    /// `$122`: Z acceleration, mm/s².
    pub z_accel_mm_s2: f64,
    /// `$11`: junction deviation, mm.
    pub junction_deviation_mm: f64,
    /// Usable planner blocks (15 on GRBL 1.1 AVR).
    pub planner_blocks: usize,
    /// The engrave operation.
    pub engrave: OperationSettings,
    /// The cut operation.
    pub cut: OperationSettings,
}

impl Default for JobSettings {
    /// Machine `grbl-1.1-co2-40w` with material `acrylic-3mm-cast`.
    fn default() -> Self {
        Self {
            profile: DEFAULT_PROFILE.to_string(),
            material: DEFAULT_MATERIAL.to_string(),
            s_max: 1000.0,
            power_command: "M4".to_string(),
            air_command: Some("M8".to_string()),
            work_area_mm: [300.0, 200.0],
            max_rate_mm_min: [24000.0, 24000.0],
            accel_mm_s2: [3000.0, 3000.0],
            z_max_rate_mm_min: 500.0,
            z_accel_mm_s2: 10.0,
            junction_deviation_mm: 0.010,
            planner_blocks: 15,
            engrave: OperationSettings {
                power_pct: 15.0,
                speed_mm_min: 1800.0,
                passes: 1,
                z_step_mm: None,
                air_assist: false,
            },
            cut: OperationSettings {
                power_pct: 75.0,
                speed_mm_min: 300.0,
                passes: 1,
                z_step_mm: None,
                air_assist: true,
            },
        }
    }
}

impl JobSettings {
    /// The settings of machine profile `profile` (a name or a `.toml` path; `None` = the default
    /// `grbl-1.1-co2-40w`) with its material `material` (`None` = `acrylic-3mm-cast`), looked up
    /// through [`crate::profile::Profile::load`] (`profile_dir` first, then `firmware-profiles/`,
    /// then the copies built into the binary). Errors (exit 2) name the profile or the material
    /// and list what is available.
    pub fn load(profile: Option<&str>, material: Option<&str>, profile_dir: Option<&std::path::Path>) -> Result<Self> {
        let loaded = crate::profile::Profile::load(profile.unwrap_or(DEFAULT_PROFILE), profile_dir)?;
        Self::from_profile(&loaded, material.unwrap_or(DEFAULT_MATERIAL))
    }

    /// Maps a machine profile and one of its materials onto the writer's and estimator's settings.
    pub fn from_profile(profile: &crate::profile::Profile, material: &str) -> Result<Self> {
        use crate::profile::{AirAssistCommand, PowerCommand};
        let m = profile.material(material)?;
        let op = |o: &crate::profile::Operation| OperationSettings {
            power_pct: o.power_pct,
            speed_mm_min: o.speed_mm_min,
            passes: o.passes,
            z_step_mm: o.z_step_mm,
            air_assist: o.air_assist,
        };
        let defaults = Self::default();
        Ok(Self {
            profile: profile.name.clone(),
            material: m.name.clone(),
            s_max: profile.s_max,
            power_command: match profile.power_command {
                PowerCommand::M4 => "M4",
                PowerCommand::M3 => "M3",
            }
            .to_string(),
            air_command: match profile.air_assist {
                AirAssistCommand::M8 => Some("M8".to_string()),
                AirAssistCommand::M7 => Some("M7".to_string()),
                AirAssistCommand::None => None,
            },
            work_area_mm: profile.work_area_mm,
            max_rate_mm_min: profile.max_rate_mm_min,
            accel_mm_s2: profile.accel_mm_s2,
            // Profiles carry no Z axis settings; GRBL's defaults ($112, $122) are what the
            // machines we ship profiles for run with.
            z_max_rate_mm_min: defaults.z_max_rate_mm_min,
            z_accel_mm_s2: defaults.z_accel_mm_s2,
            junction_deviation_mm: profile.junction_deviation_mm,
            planner_blocks: profile.planner_blocks as usize,
            engrave: op(&m.engrave),
            cut: op(&m.cut),
        })
    }

    /// The limits the time estimate uses.
    pub fn machine_limits(&self) -> MachineLimits {
        MachineLimits {
            max_rate_mm_min: [self.max_rate_mm_min[0], self.max_rate_mm_min[1], self.z_max_rate_mm_min],
            accel_mm_s2: [self.accel_mm_s2[0], self.accel_mm_s2[1], self.z_accel_mm_s2],
            junction_deviation_mm: self.junction_deviation_mm,
            planner_blocks: self.planner_blocks,
        }
    }

    /// Checks the values a program depends on; errors name the field.
    pub fn validate(&self) -> Result<()> {
        let bad = |field: &str, why: &str| Err(Error::input(format!("job settings: {field}: {why}")));
        if !(self.s_max.is_finite() && self.s_max > 0.0) {
            return bad("s_max", "must be > 0");
        }
        if self.power_command != "M3" && self.power_command != "M4" {
            return bad("power_command", "must be M3 or M4");
        }
        if let Some(a) = &self.air_command {
            if a != "M7" && a != "M8" {
                return bad("air_command", "must be M7 or M8");
            }
        }
        let positive = |v: &[f64]| v.iter().all(|x| x.is_finite() && *x > 0.0);
        if !positive(&self.work_area_mm) {
            return bad("work_area_mm", "must be > 0");
        }
        if !positive(&self.max_rate_mm_min) || !positive(&[self.z_max_rate_mm_min]) {
            return bad("max_rate_mm_min", "must be > 0");
        }
        if !positive(&self.accel_mm_s2) || !positive(&[self.z_accel_mm_s2]) {
            return bad("accel_mm_s2", "must be > 0");
        }
        if !(self.junction_deviation_mm.is_finite() && self.junction_deviation_mm >= 0.0) {
            return bad("junction_deviation_mm", "must be ≥ 0");
        }
        for (name, op) in [("engrave", &self.engrave), ("cut", &self.cut)] {
            if !(op.power_pct.is_finite() && (0.0..=100.0).contains(&op.power_pct)) {
                return bad(&format!("{name}.power_pct"), "must be within 0..100");
            }
            if !(op.speed_mm_min.is_finite() && op.speed_mm_min > 0.0) {
                return bad(&format!("{name}.speed_mm_min"), "must be > 0");
            }
            if op.passes == 0 {
                return bad(&format!("{name}.passes"), "must be ≥ 1");
            }
            if op.z_step_mm.is_some_and(|z| !(z.is_finite() && z >= 0.0)) {
                return bad(&format!("{name}.z_step_mm"), "must be ≥ 0");
            }
        }
        Ok(())
    }
}

/// Options of [`build_job`] that are not machine or material.
#[derive(Debug, Clone, PartialEq)]
pub struct GcodeOptions {
    /// Shown in the header as the source (a file name).
    pub source: String,
    /// Planner options (weld tolerance, budget, start point).
    pub plan: PlanOptions,
    /// `Some(h)`: the pattern is in its SVG frame (y down) on a plate `h` mm high and is mapped onto
    /// the bed with [`plan::to_machine_frame`]; `None`: it already is in machine coordinates.
    pub plate_height_mm: Option<f64>,
}

/// A finished job: the program and its report.
#[derive(Debug, Clone)]
pub struct Job {
    /// The G-code program, one line per entry, without line terminators.
    pub lines: Vec<String>,
    /// What was planned and written.
    pub report: GcodeReport,
}

impl Job {
    /// The program text with `\n` endings.
    pub fn text(&self) -> String {
        let mut s = String::with_capacity(self.lines.iter().map(|l| l.len() + 1).sum());
        for l in &self.lines {
            s.push_str(l);
            s.push('\n');
        }
        s
    }
}

/// Passes per operation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct Passes {
    /// Engrave passes.
    pub engrave: u32,
    /// Cut passes.
    pub cut: u32,
}

/// The report of `edgelit gcode` (the JSON keys of the issue plus the planner's details).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct GcodeReport {
    /// Input segments, engrave and cut.
    pub segments_in: usize,
    /// Laser-on runs in the program: engrave strokes × engrave passes + cut contours × cut passes.
    pub strokes: usize,
    /// The fewest laser-on runs possible: Σ max(1, k/2) per engrave component × passes + contours × passes.
    pub strokes_lower_bound: usize,
    /// Laser-off XY travel of the program, mm (from the start point, all passes).
    pub travel_mm: f64,
    /// Travel between engrave strokes with the nearest-neighbour order alone, mm.
    pub engrave_travel_nn_mm: f64,
    /// Travel between engrave strokes with the full planner, mm.
    pub engrave_travel_mm: f64,
    /// Engraved length of one pass, mm.
    pub engrave_mm: f64,
    /// Cut length of one pass, mm.
    pub cut_mm: f64,
    /// Passes per operation.
    pub passes: Passes,
    /// Lines in the program, header included.
    pub lines: usize,
    /// `[xmin, ymin, xmax, ymax]` of everything burned, machine mm.
    pub bounds_mm: [f64; 4],
    /// Estimated motion time, s (GRBL planner model).
    pub est_seconds: f64,
    /// Length ÷ speed, s (burn at the feed, travel at the rapid rate).
    pub naive_seconds: f64,
    /// Wall-clock seconds for planning, writing and estimating.
    pub seconds: f64,
    /// Machine profile.
    pub profile: String,
    /// Material.
    pub material: String,
    /// Planner details (welds, drops, components, odd nodes, order search).
    pub plan: PlanReport,
}

/// Plans and writes a job for `pattern` (see the module doc).
///
/// Errors (all input errors, exit 2): invalid settings (naming the field), an empty pattern, and a
/// pattern outside the work area (naming each overflow in mm).
pub fn build_job(pattern: &Pattern, settings: &JobSettings, options: &GcodeOptions) -> Result<Job> {
    let t0 = Instant::now();
    settings.validate()?;
    let machine = match options.plate_height_mm {
        Some(h) => plan::to_machine_frame(pattern, h),
        None => pattern.clone(),
    };
    if machine.is_empty() {
        return Err(Error::input("empty pattern: no engrave or cut segment to draw"));
    }
    check_work_area(&machine, settings)?;
    let planned = plan::plan(&machine, &options.plan);
    let bounds = match planned.bounds() {
        Some(b) => b,
        None => return Err(Error::input("empty pattern: every segment was shorter than the weld tolerance")),
    };
    let origin = DVec3::new(options.plan.origin.x, options.plan.origin.y, 0.0);
    let body = writer::write_body(&planned, settings, origin);
    let est: Estimate = estimate(&body.motions, origin, &settings.machine_limits());
    let header = writer::Header {
        source: &options.source,
        profile: &settings.profile,
        material: &settings.material,
        bounds,
        estimate: est,
        strokes: body.strokes,
        travel_mm: body.travel_mm,
        settings,
    };
    let mut lines = writer::header_lines(&header);
    lines.extend(body.lines);
    let passes = Passes { engrave: settings.engrave.passes, cut: settings.cut.passes };
    let lower_bound = planned.report.strokes.lower_bound * passes.engrave as usize
        + planned.report.cut_contours * passes.cut as usize;
    let report = GcodeReport {
        segments_in: planned.report.segments_in,
        strokes: body.strokes,
        strokes_lower_bound: lower_bound,
        travel_mm: body.travel_mm,
        engrave_travel_nn_mm: planned.report.order.travel_nn_mm,
        engrave_travel_mm: planned.report.order.travel_mm,
        engrave_mm: planned.report.engrave_mm,
        cut_mm: planned.report.cut_mm,
        passes,
        lines: lines.len(),
        bounds_mm: bounds,
        est_seconds: est.seconds,
        naive_seconds: est.naive_seconds,
        seconds: t0.elapsed().as_secs_f64(),
        profile: settings.profile.clone(),
        material: settings.material.clone(),
        plan: planned.report,
    };
    Ok(Job { lines, report })
}

/// Errors unless every point of the pattern lies inside `[0, w] × [0, h]`; the message names each
/// overflow in mm.
pub fn check_work_area(pattern: &Pattern, settings: &JobSettings) -> Result<()> {
    let Some([x0, y0, x1, y1]) = pattern.bounds() else { return Ok(()) };
    let [w, h] = settings.work_area_mm;
    let slack = 1e-6;
    let mut over = Vec::new();
    if x0 < -slack {
        over.push(format!("{:.3} mm left of x = 0", -x0));
    }
    if y0 < -slack {
        over.push(format!("{:.3} mm below y = 0", -y0));
    }
    if x1 > w + slack {
        over.push(format!("{:.3} mm right of x = {w:.3}", x1 - w));
    }
    if y1 > h + slack {
        over.push(format!("{:.3} mm above y = {h:.3}", y1 - h));
    }
    if over.is_empty() {
        return Ok(());
    }
    Err(Error::input(format!(
        "pattern outside the work area of {} ({w:.3} x {h:.3} mm): it spans x {x0:.3}..{x1:.3}, y {y0:.3}..{y1:.3} mm, {}",
        settings.profile,
        over.join(", ")
    )))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pattern::Polyline;
    use glam::DVec2;

    fn square(c: [f64; 2], half: f64) -> Polyline {
        Polyline::closed(vec![
            DVec2::new(c[0] - half, c[1] - half),
            DVec2::new(c[0] + half, c[1] - half),
            DVec2::new(c[0] + half, c[1] + half),
            DVec2::new(c[0] - half, c[1] + half),
        ])
    }

    fn options() -> GcodeOptions {
        GcodeOptions { source: "test".into(), plan: PlanOptions::default(), plate_height_mm: None }
    }

    #[test]
    fn multi_pass_cut_repeats_each_contour_with_z_steps_and_restores_z() {
        let mut settings = JobSettings::default();
        settings.cut.passes = 3;
        settings.cut.z_step_mm = Some(0.5);
        let open_cut = Polyline::open(vec![DVec2::new(150.0, 10.0), DVec2::new(190.0, 10.0)]);
        let pattern = Pattern { engrave: vec![], cut: vec![square([50.0, 50.0], 20.0), open_cut] };
        let job = build_job(&pattern, &settings, &options()).unwrap();
        assert_eq!(job.report.strokes, 6);
        assert_eq!(job.report.strokes_lower_bound, 6);
        let text = job.text();
        // Per contour: two steps down by 0.5, then back up by 1.0.
        assert_eq!(text.matches("G0 Z-0.500\n").count(), 4, "{text}");
        assert_eq!(text.matches("G0 Z1.000\n").count(), 2);
        assert_eq!(text.lines().filter(|l| *l == "G91").count(), text.lines().filter(|l| *l == "G90").count());
        // The open cut goes back and forth: no travel between its passes.
        let i = text.find("X190.000 Y10.000").unwrap();
        assert!(text[i..].contains("G1 X150.000 Y10.000"));
        // M8 once (cut only), M9 after the laser is off.
        assert_eq!(text.matches("M8\n").count(), 1);
        assert!(text.ends_with("M5 S0\nM9\n"));
    }

    #[test]
    fn engrave_passes_repeat_the_engraving_and_count_in_the_bound() {
        let mut settings = JobSettings::default();
        settings.engrave.passes = 2;
        let pattern = Pattern {
            engrave: vec![Polyline::open(vec![DVec2::new(10.0, 10.0), DVec2::new(20.0, 10.0)])],
            cut: vec![square([50.0, 50.0], 20.0)],
        };
        let job = build_job(&pattern, &settings, &options()).unwrap();
        assert_eq!((job.report.strokes, job.report.strokes_lower_bound), (3, 3));
    }

    #[test]
    fn m3_and_no_air_follow_the_settings() {
        let settings = JobSettings { power_command: "M3".into(), air_command: None, ..JobSettings::default() };
        let pattern = Pattern { engrave: vec![], cut: vec![square([50.0, 50.0], 20.0)] };
        let text = build_job(&pattern, &settings, &options()).unwrap().text();
        assert!(text.contains("\nM3 S0\n") && !text.contains("M8") && !text.contains("M9"));
    }

    #[test]
    fn invalid_settings_name_the_field() {
        let mut settings = JobSettings::default();
        settings.cut.passes = 0;
        let pattern = Pattern { engrave: vec![], cut: vec![square([50.0, 50.0], 20.0)] };
        let e = build_job(&pattern, &settings, &options()).unwrap_err();
        assert!(e.message.contains("cut.passes"), "{}", e.message);
    }
}

#[cfg(test)]
mod profile_tests {
    use super::*;
    use crate::profile::Profile;

    #[test]
    fn default_settings_are_the_default_profile() {
        let loaded = JobSettings::load(None, None, None).unwrap();
        assert_eq!(loaded, JobSettings::default());
    }

    #[test]
    fn default_profile_matches_the_simulated_engraver() {
        let profile = Profile::load(crate::profile::DEFAULT_PROFILE, None).unwrap();
        let mock = mock_device::Settings::default();
        for (n, value) in profile.expected_settings() {
            assert_eq!(mock.get(n as u16), Some(value), "${n}");
        }
        assert_eq!(profile.rx_buffer, 128);
        assert_eq!(profile.planner_blocks, 15);
    }

    #[test]
    fn other_profiles_map_their_own_values() {
        let s = JobSettings::load(Some("grbl-1.1-diode"), Some("plywood-3mm"), None).unwrap();
        assert_eq!(s.work_area_mm, [400.0, 400.0]);
        assert_eq!(s.air_command, None);
        let p = Profile::load("grbl-1.1-diode", None).unwrap();
        let m = p.material("plywood-3mm").unwrap();
        assert_eq!(s.cut.speed_mm_min, m.cut.speed_mm_min);
        assert_eq!(s.engrave.power_pct, m.engrave.power_pct);
        let err = JobSettings::load(Some("grbl-1.1-diode"), Some("acrylic-3mm-cast"), None).unwrap_err();
        assert!(err.message.contains("no material named \"acrylic-3mm-cast\""), "{}", err.message);
        assert!(err.message.contains("plywood-3mm"), "lists the available ones: {}", err.message);
    }
}
