//! Firmware, machine and material profiles: one TOML file per machine in `firmware-profiles/`.
//!
//! A profile describes one laser machine (its firmware, serial link and limits, the `$N` settings it
//! should report) and the materials it has been calibrated for, each with an engrave and a cut
//! operation. The file format, with every key required unless marked optional:
//!
//! ```toml
//! name = "grbl-1.1-co2-40w"          # must equal the file name without .toml
//! firmware = "grbl-1.1"              # grbl-1.1 | grblhal | fluidnc
//! baud = 115200
//! rx_buffer = 128                    # controller serial RX buffer, bytes (character counting)
//! planner_blocks = 15
//! laser_mode = true                  # $32
//! s_max = 1000                       # $30: spindle value at 100 % power
//! s_min = 0                          # $31
//! work_area_mm = [300, 200]          # $130, $131
//! max_rate_mm_min = [24000, 24000]   # $110, $111
//! accel_mm_s2 = [3000, 3000]         # $120, $121
//! junction_deviation_mm = 0.010      # $11
//! origin = "front-left"              # front-left | rear-left | front-right | rear-right
//! dtr_on_open = false                # opening the port may reset the board
//! power_command = "M4"               # M4 (dynamic power) | M3
//! air_assist = "M8"                  # M8 | M7 | none
//! steps_per_mm = [250, 250, 250]     # optional: $100, $101, $102 (for the step-rate check)
//!
//! [materials.acrylic-3mm-cast]
//! thickness_mm = 3
//! kerf_mm = 0.2
//! [materials.acrylic-3mm-cast.engrave]
//! power_pct = 15
//! speed_mm_min = 1800
//! passes = 1
//! # z_step_mm = 0.5                 # optional: lower Z by this much after each pass
//! # air_assist = false              # optional, default false
//! [materials.acrylic-3mm-cast.cut]
//! power_pct = 75
//! speed_mm_min = 300
//! passes = 1
//! air_assist = true
//! ```
//!
//! [`Profile::load`] finds a profile by name or path; [`check_text`] lists every problem in a file
//! (unknown keys, missing keys, wrong types, values out of range, speeds above the machine's max
//! rate), each naming the file, the line and the dotted key; [`edit::set_values`] edits a file in
//! place keeping its comments and layout.
//!
//! A machine with Modbus peripherals (air assist, exhaust, chiller, interlocks) adds the optional
//! `[peripherals]` section, described in [`peripherals`].

pub mod edit;
pub mod peripherals;
mod schema;
pub mod sources;
pub mod step_rate;

pub use schema::{check_text, Problem};

/// 1-based line of the top-level `key` in profile text, if present (for messages).
pub fn schema_key_line(text: &str, key: &str) -> Option<usize> {
    schema::key_line(text, key)
}
pub use sources::{list_profiles, ListedProfile, ProfileSource, ResolvedProfile};

use crate::error::{Error, Result};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;

/// The profile used when none is named: the lamp's usual machine.
pub const DEFAULT_PROFILE: &str = "grbl-1.1-co2-40w";
/// The material used when none is named: the lamp's usual plate.
pub const DEFAULT_MATERIAL: &str = "acrylic-3mm-cast";

/// The controller firmware a machine runs; decides protocol details (buffer, `$I`, settings).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Firmware {
    /// GRBL 1.1 (usually on an 8-bit AVR: 128-byte RX buffer, 15 planner blocks).
    #[serde(rename = "grbl-1.1")]
    Grbl11,
    /// grblHAL (32-bit boards: typically a 1024-byte RX buffer).
    #[serde(rename = "grblhal")]
    GrblHal,
    /// FluidNC (ESP32).
    #[serde(rename = "fluidnc")]
    FluidNc,
}

/// Where the machine's (0, 0) is, seen from the operator's position in front of the machine.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Origin {
    /// Front-left corner (most diode frames, the K40 after conversion).
    FrontLeft,
    /// Rear-left corner (many stock CO2 machines).
    RearLeft,
    /// Front-right corner.
    FrontRight,
    /// Rear-right corner.
    RearRight,
}

/// How the laser is switched on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum PowerCommand {
    /// `M4`: dynamic power (GRBL laser mode scales power with the actual speed; the default).
    M4,
    /// `M3`: constant power.
    M3,
}

/// The M-code that switches the machine's air assist on, if it has one.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum AirAssistCommand {
    /// `M8` (flood coolant output).
    M8,
    /// `M7` (mist coolant output).
    M7,
    /// The machine has no switchable air assist.
    #[serde(rename = "none")]
    None,
}

/// One operation (engrave or cut) of a material: how hard, how fast, how often.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Operation {
    /// Laser power in percent of `s_max`, more than 0 and at most 100.
    pub power_pct: f64,
    /// Feed while burning, mm/min, more than 0 and at most the machine's slower axis max rate.
    pub speed_mm_min: f64,
    /// How many times each line is burnt, 1 to 100.
    pub passes: u32,
    /// Optional Z lowering after each pass, mm.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub z_step_mm: Option<f64>,
    /// Whether the machine's air assist is on during this operation (default false).
    pub air_assist: bool,
}

/// A material the machine has been calibrated for.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Material {
    /// The material's name: the `NAME` of `[materials.NAME]`. Not a key of its own in the file.
    #[serde(skip)]
    pub name: String,
    /// Sheet thickness, mm.
    pub thickness_mm: f64,
    /// Width of the cut line, mm (the outline is offset by half of it).
    pub kerf_mm: f64,
    /// Settings for engraved (scored) lines.
    pub engrave: Operation,
    /// Settings for cut lines.
    pub cut: Operation,
}

/// A validated machine profile with its materials. Field names are the TOML keys; serialising it
/// (to TOML with [`Profile::to_toml_string`] or to JSON) gives the file's own keys back.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Profile {
    /// The profile's name; equals the file name without `.toml`.
    pub name: String,
    /// The controller firmware.
    pub firmware: Firmware,
    /// Serial baud rate.
    pub baud: u32,
    /// The controller's serial receive buffer in bytes (character-counting window).
    pub rx_buffer: u32,
    /// The controller's planner queue length in blocks.
    pub planner_blocks: u32,
    /// Whether the controller is expected in laser mode (`$32=1`).
    pub laser_mode: bool,
    /// `$30`: the S value for 100 % power.
    pub s_max: f64,
    /// `$31`: the S value for 0 % power.
    pub s_min: f64,
    /// `$130`, `$131`: travel in X and Y, mm.
    pub work_area_mm: [f64; 2],
    /// `$110`, `$111`: maximum rate of X and Y, mm/min.
    pub max_rate_mm_min: [f64; 2],
    /// `$120`, `$121`: acceleration of X and Y, mm/s².
    pub accel_mm_s2: [f64; 2],
    /// `$11`: junction deviation, mm.
    pub junction_deviation_mm: f64,
    /// Where the machine's (0, 0) is.
    pub origin: Origin,
    /// Whether opening the serial port may reset the board (DTR wired to reset).
    pub dtr_on_open: bool,
    /// The laser-on command.
    pub power_command: PowerCommand,
    /// The air-assist-on command.
    pub air_assist: AirAssistCommand,
    /// `$100`, `$101`, `$102`: steps per mm of X, Y and Z (optional; `profile check` uses them to
    /// compare the step rate the max rates ask for with what the controller can pulse).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub steps_per_mm: Option<[f64; 3]>,
    /// The calibrated materials, by name.
    pub materials: BTreeMap<String, Material>,
    /// The Modbus peripherals (air assist, exhaust, chiller, interlocks), when the machine has
    /// any: the optional `[peripherals]` section (see [`peripherals`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub peripherals: Option<peripherals::PeripheralsConfig>,
}

impl Profile {
    /// Loads and validates a profile by name (looked up in `profile_dir`, then the built-in
    /// `firmware-profiles/` folder, then the copies embedded in the binary; see
    /// [`sources::resolve`]) or by path (anything ending in `.toml` or containing a `/`).
    ///
    /// Errors (exit 2): no such profile (the message lists the available names), an unreadable
    /// file, or every problem [`check_text`] finds, one per line, each naming file, line and key.
    pub fn load(name_or_path: &str, profile_dir: Option<&Path>) -> Result<Profile> {
        let resolved = sources::resolve(name_or_path, profile_dir)?;
        resolved.parse()
    }

    /// Parses and validates profile text. `label` names the file in messages; `file_stem`, when
    /// given, must equal the `name` key.
    pub fn parse(text: &str, label: &str, file_stem: Option<&str>) -> Result<Profile> {
        schema::parse_profile(text, file_stem).map_err(|problems| problems_error(label, &problems))
    }

    /// The material called `name`. Error (exit 2) names the profile and lists the available ones.
    pub fn material(&self, name: &str) -> Result<&Material> {
        self.materials.get(name).ok_or_else(|| {
            Error::input(format!(
                "profile {}: no material named \"{name}\" (available: {})",
                self.name,
                self.material_names().join(", ")
            ))
        })
    }

    /// The material names, sorted.
    pub fn material_names(&self) -> Vec<&str> {
        self.materials.keys().map(String::as_str).collect()
    }

    /// The fastest feed any line may use whatever its direction: the slower axis's max rate, mm/min.
    pub fn max_feed_mm_min(&self) -> f64 {
        self.max_rate_mm_min[0].min(self.max_rate_mm_min[1])
    }

    /// The S value for a power in percent: `s_min + (s_max - s_min) * pct / 100`.
    pub fn s_value(&self, power_pct: f64) -> f64 {
        self.s_min + (self.s_max - self.s_min) * power_pct / 100.0
    }

    /// The `$N` settings the controller should report in `$$` for this profile, sorted by `N`:
    /// `$11` junction deviation, `$30`/`$31` spindle range, `$32` laser mode (1 or 0),
    /// `$110`/`$111` max rates, `$120`/`$121` accelerations, `$130`/`$131` travel.
    pub fn expected_settings(&self) -> Vec<(u32, f64)> {
        vec![
            (11, self.junction_deviation_mm),
            (30, self.s_max),
            (31, self.s_min),
            (32, if self.laser_mode { 1.0 } else { 0.0 }),
            (110, self.max_rate_mm_min[0]),
            (111, self.max_rate_mm_min[1]),
            (120, self.accel_mm_s2[0]),
            (121, self.accel_mm_s2[1]),
            (130, self.work_area_mm[0]),
            (131, self.work_area_mm[1]),
        ]
    }

    /// The profile as TOML text (no comments): parsing it again gives an equal profile.
    pub fn to_toml_string(&self) -> String {
        toml::to_string(self).expect("a profile always serialises to TOML")
    }
}

/// One error listing every problem, one per line: `FILE:LINE: KEY: MESSAGE`.
pub(crate) fn problems_error(label: &str, problems: &[Problem]) -> Error {
    let lines: Vec<String> = problems.iter().map(|p| p.display(label)).collect();
    Error::input(lines.join("\n"))
}

/// Formats a number the way a person writes it in TOML: `1000`, `0.2`, `0.01`.
pub fn fmt_num(v: f64) -> String {
    if v.is_finite() && v.fract() == 0.0 && v.abs() < 1e15 {
        format!("{}", v as i64)
    } else {
        format!("{v}")
    }
}

#[cfg(test)]
mod tests;
