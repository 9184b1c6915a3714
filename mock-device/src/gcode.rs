//! The G-code interpreter: GRBL 1.1h's `gc_execute_line` as a pure function of the parser state
//! and one filtered line. It checks the block in the firmware's order (so the same mistake gives the
//! same `error:N`), updates the modal state, and returns the [`Action`]s the machine must carry
//! out in order (queue a line, sync the planner, dwell, ...). It does no timing and no I/O.

// The checks below follow the firmware's per-axis loops, which index several arrays at once.
#![allow(clippy::needless_range_loop)]

use crate::settings::status::{BAD_NUMBER, NEGATIVE};

/// Status codes of the parser (`grbl/report.h`).
pub mod err {
    /// A word must be a letter and a value.
    pub const EXPECTED_COMMAND_LETTER: u8 = 1;
    /// Invalid jog command.
    pub const INVALID_JOG: u8 = 16;
    /// Unsupported or invalid command.
    pub const UNSUPPORTED: u8 = 20;
    /// Two commands of one modal group.
    pub const MODAL_GROUP: u8 = 21;
    /// Feed rate undefined.
    pub const UNDEFINED_FEED: u8 = 22;
    /// Integer value required (`G1.5`).
    pub const NOT_INTEGER: u8 = 23;
    /// Two axis commands in one block.
    pub const AXIS_CONFLICT: u8 = 24;
    /// Repeated word.
    pub const REPEATED: u8 = 25;
    /// No axis words.
    pub const NO_AXIS_WORDS: u8 = 26;
    /// Line number out of range.
    pub const LINE_NUMBER: u8 = 27;
    /// P or L missing.
    pub const VALUE_WORD_MISSING: u8 = 28;
    /// Unsupported coordinate system.
    pub const COORD_SYS: u8 = 29;
    /// G53 without G0/G1.
    pub const G53_MOTION: u8 = 30;
    /// Axis words under G80.
    pub const AXIS_WORDS_EXIST: u8 = 31;
    /// Arc without an in-plane axis word.
    pub const NO_AXIS_WORDS_IN_PLANE: u8 = 32;
    /// Invalid target (arc radius mismatch, zero-length radius arc or probe).
    pub const INVALID_TARGET: u8 = 33;
    /// Arc radius too small for the chord.
    pub const ARC_RADIUS: u8 = 34;
    /// Offset arc without in-plane offsets.
    pub const NO_OFFSETS_IN_PLANE: u8 = 35;
    /// Value words nobody uses.
    pub const UNUSED_WORDS: u8 = 36;
    /// G43.1 on another axis than Z.
    pub const G43_AXIS: u8 = 37;
    /// Tool number > 255.
    pub const MAX_VALUE: u8 = 38;
}

const MM_PER_INCH: f64 = 25.4;
const MAX_LINE_NUMBER: f64 = 10_000_000.0;
/// Index of G28 and G30 in [`ParserState::coords`] after G54..G59.
const G28_INDEX: usize = 6;
const G30_INDEX: usize = 7;

/// Motion modal group.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MotionMode {
    /// G0
    Seek,
    /// G1
    Linear,
    /// G2
    CwArc,
    /// G3
    CcwArc,
    /// G38.2 .. G38.5 (the number after the dot).
    Probe(u8),
    /// G80
    None,
}

impl MotionMode {
    /// G1, G2 or G3: the modes that may fire the laser.
    pub fn is_feed(self) -> bool {
        matches!(
            self,
            MotionMode::Linear | MotionMode::CwArc | MotionMode::CcwArc
        )
    }
}

/// Spindle (laser) modal state.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Spindle {
    /// M5
    Off,
    /// M3: constant power.
    Cw,
    /// M4: dynamic power (scaled by speed in laser mode).
    Ccw,
}

/// The modal state of the parser (`gc_modal_t`).
#[derive(Clone, Debug, PartialEq)]
pub struct Modal {
    /// G0/G1/G2/G3/G38.x/G80.
    pub motion: MotionMode,
    /// 0..5 for G54..G59.
    pub coord_select: usize,
    /// 0 = G17 (XY), 1 = G18 (ZX), 2 = G19 (YZ).
    pub plane: usize,
    /// G20.
    pub inches: bool,
    /// G91.
    pub incremental: bool,
    /// G93.
    pub inverse_time: bool,
    /// M3/M4/M5.
    pub spindle: Spindle,
    /// M8 flood on.
    pub flood: bool,
    /// G43.1 active.
    pub tool_length_dynamic: bool,
}

impl Default for Modal {
    fn default() -> Self {
        Modal {
            motion: MotionMode::Seek,
            coord_select: 0,
            plane: 0,
            inches: false,
            incremental: false,
            inverse_time: false,
            spindle: Spindle::Off,
            flood: false,
            tool_length_dynamic: false,
        }
    }
}

/// One planner line as `mc_line` receives it.
#[derive(Clone, Debug, PartialEq)]
pub struct PlanLine {
    /// Target in machine coordinates, mm.
    pub target: [f64; 3],
    /// G0 (and G28/G30 moves): at the rapid rate.
    pub rapid: bool,
    /// Feed in mm/min, or in 1/min under G93.
    pub feed: f64,
    /// G93 inverse-time feed.
    pub inverse_time: bool,
    /// Spindle state carried by the block.
    pub spindle: Spindle,
    /// Spindle/laser S carried by the block (0 for G0 in laser mode).
    pub s: f64,
    /// A `$J=` jog motion (no feed override, no soft-limit alarm).
    pub jog: bool,
}

/// What the machine must do for one parsed line, in order.
#[derive(Clone, Debug, PartialEq)]
pub enum Action {
    /// Queue a linear motion (arcs arrive as many of these).
    Line(PlanLine),
    /// Wait for the planner to empty, then set the spindle (`spindle_sync`).
    SpindleSync(Spindle, f64),
    /// Wait for the planner to empty, then set coolant (`coolant_sync`).
    CoolantSync(bool),
    /// Wait for the planner to empty (EEPROM write or work-offset change).
    Sync,
    /// The work coordinate offset changed (`system_flag_wco_change`: sync, show `WCO:` next).
    WcoChanged,
    /// Wait for the planner to empty, then wait this many seconds (G4).
    Dwell(f64),
    /// Probe cycle (G38.x): `true` when failing to touch is an alarm (G38.2/G38.4).
    Probe(bool),
    /// M0: sync, then feed hold.
    Pause,
    /// M2/M30: sync, spindle and coolant off, overrides restored, `[MSG:Pgm End]`.
    ProgramEnd,
}

/// Everything the parser needs from outside.
#[derive(Clone, Copy, Debug)]
pub struct Context {
    /// `$32`.
    pub laser_mode: bool,
    /// `$12`, mm.
    pub arc_tolerance: f64,
}

/// The parser state (`parser_state_t`) plus the persistent coordinate data it reads and writes.
#[derive(Clone, Debug, PartialEq)]
pub struct ParserState {
    /// Modal groups.
    pub modal: Modal,
    /// Where the parser believes the tool is, machine mm.
    pub position: [f64; 3],
    /// Active work coordinate system offset, mm.
    pub coord_system: [f64; 3],
    /// G92 offset, mm.
    pub coord_offset: [f64; 3],
    /// G43.1 offset on Z, mm.
    pub tool_length_offset: f64,
    /// Persistent G54..G59, G28, G30 ("EEPROM"), machine mm.
    pub coords: [[f64; 3]; 8],
    /// Modal F, mm/min.
    pub feed_rate: f64,
    /// Modal S.
    pub spindle_speed: f64,
    /// T.
    pub tool: u8,
}

impl Default for ParserState {
    fn default() -> Self {
        ParserState {
            modal: Modal::default(),
            position: [0.0; 3],
            coord_system: [0.0; 3],
            coord_offset: [0.0; 3],
            tool_length_offset: 0.0,
            coords: [[0.0; 3]; 8],
            feed_rate: 0.0,
            spindle_speed: 0.0,
            tool: 0,
        }
    }
}

/// `read_float` (`grbl/nuts_bolts.c`): optional sign, digits, one `.`; at most 8 significant
/// digits (extra ones are dropped); no exponent. Advances `i` past the number.
pub fn read_float(line: &[u8], i: &mut usize) -> Option<f64> {
    let mut p = *i;
    let mut negative = false;
    match line.get(p) {
        Some(b'-') => {
            negative = true;
            p += 1;
        }
        Some(b'+') => p += 1,
        _ => {}
    }
    let mut intval: u64 = 0;
    let mut exp: i32 = 0;
    let mut ndigit = 0;
    let mut decimal = false;
    while let Some(&c) = line.get(p) {
        if c.is_ascii_digit() {
            ndigit += 1;
            if ndigit <= 8 {
                if decimal {
                    exp -= 1;
                }
                intval = intval * 10 + (c - b'0') as u64;
            } else if !decimal {
                exp += 1;
            }
        } else if c == b'.' && !decimal {
            decimal = true;
        } else {
            break;
        }
        p += 1;
    }
    if ndigit == 0 {
        return None;
    }
    let v = intval as f64 * 10f64.powi(exp);
    *i = p;
    Some(if negative { -v } else { v })
}

// Word bits.
const W_F: u16 = 1 << 0;
const W_I: u16 = 1 << 1;
const W_J: u16 = 1 << 2;
const W_K: u16 = 1 << 3;
const W_L: u16 = 1 << 4;
const W_N: u16 = 1 << 5;
const W_P: u16 = 1 << 6;
const W_R: u16 = 1 << 7;
const W_S: u16 = 1 << 8;
const W_T: u16 = 1 << 9;
const W_X: u16 = 1 << 10;
const W_Y: u16 = 1 << 11;
const W_Z: u16 = 1 << 12;

// Modal group bits.
const G_NON_MODAL: u16 = 1 << 0;
const G_MOTION: u16 = 1 << 1;
const G_PLANE: u16 = 1 << 2;
const G_DISTANCE: u16 = 1 << 3;
const G_ARC_DISTANCE: u16 = 1 << 4;
const G_FEED_MODE: u16 = 1 << 5;
const G_UNITS: u16 = 1 << 6;
const G_CUTTER: u16 = 1 << 7;
const G_TLO: u16 = 1 << 8;
const G_COORD: u16 = 1 << 9;
const G_CONTROL: u16 = 1 << 10;
const M_FLOW: u16 = 1 << 11;
const M_SPINDLE: u16 = 1 << 12;
const M_COOLANT: u16 = 1 << 13;

// Non-modal commands, numbered as in the firmware (G28.1 = 38, G30.1 = 40, G92.1 = 102).
const NM_NONE: u16 = 0;
const NM_DWELL: u16 = 4;
const NM_SET_COORD: u16 = 10;
const NM_HOME_0: u16 = 28;
const NM_HOME_1: u16 = 30;
const NM_SET_HOME_0: u16 = 38;
const NM_SET_HOME_1: u16 = 40;
const NM_ABSOLUTE: u16 = 53;
const NM_SET_OFFSET: u16 = 92;
const NM_RESET_OFFSET: u16 = 102;

#[derive(Clone, Copy, PartialEq, Eq)]
enum AxisCommand {
    None,
    NonModal,
    MotionMode,
    ToolLength,
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum Flow {
    Running,
    Paused,
    Completed,
}

impl ParserState {
    /// The state after a reset (`gc_init`): modal defaults, G92 and tool offset cleared, the
    /// persistent coordinate data kept, the position set to `machine_position`.
    pub fn reset(&mut self, machine_position: [f64; 3]) {
        let coords = self.coords;
        *self = ParserState {
            coords,
            coord_system: coords[0],
            position: machine_position,
            ..ParserState::default()
        };
    }

    /// The work coordinate offset the status report shows: WCS + G92 (+ TLO on Z).
    pub fn wco(&self) -> [f64; 3] {
        let mut w = [0.0; 3];
        for (i, v) in w.iter_mut().enumerate() {
            *v = self.coord_system[i] + self.coord_offset[i];
        }
        w[2] += self.tool_length_offset;
        w
    }

    /// The `$G` report line.
    pub fn report_modes(&self) -> String {
        let m = &self.modal;
        let motion = match m.motion {
            MotionMode::Seek => "G0".to_string(),
            MotionMode::Linear => "G1".to_string(),
            MotionMode::CwArc => "G2".to_string(),
            MotionMode::CcwArc => "G3".to_string(),
            MotionMode::Probe(n) => format!("G38.{n}"),
            MotionMode::None => "G80".to_string(),
        };
        let spindle = match m.spindle {
            Spindle::Cw => "M3",
            Spindle::Ccw => "M4",
            Spindle::Off => "M5",
        };
        format!(
            "[GC:{motion} G{} G{} G{} G{} G{} {spindle} {} T{} F{} S{}]\r\n",
            54 + m.coord_select,
            17 + m.plane,
            if m.inches { 20 } else { 21 },
            if m.incremental { 91 } else { 90 },
            if m.inverse_time { 93 } else { 94 },
            if m.flood { "M8" } else { "M9" },
            self.tool,
            crate::report::format_float(self.feed_rate, 0),
            crate::report::format_float(self.spindle_speed, 0),
        )
    }

    /// Parses and executes one filtered line (`$J=...` lines are jogs). On success the parser
    /// state is updated and the actions are returned; on failure nothing changes and the GRBL
    /// status code is returned.
    pub fn execute(&mut self, line: &str, ctx: &Context) -> Result<Vec<Action>, u8> {
        let mut next = self.clone();
        let actions = next.execute_inner(line.as_bytes(), ctx)?;
        *self = next;
        Ok(actions)
    }

    fn execute_inner(&mut self, line: &[u8], ctx: &Context) -> Result<Vec<Action>, u8> {
        let jog = line.starts_with(b"$J=");
        let mut modal = self.modal.clone();
        let mut i = 0;
        if jog {
            i = 3;
            modal.motion = MotionMode::Linear;
            modal.inverse_time = false;
        }
        let mut non_modal = NM_NONE;
        let mut axis_command = AxisCommand::None;
        let mut command_words: u16 = 0;
        let mut value_words: u16 = 0;
        let mut axis_words: u8 = 0;
        let mut ijk_words: u8 = 0;
        let mut flow = Flow::Running;
        let (mut f, mut l, mut n, mut p, mut r, mut s) = (0.0, 0u8, 0.0, 0.0, 0.0, 0.0);
        let mut t = 0u8;
        let mut ijk = [0.0f64; 3];
        let mut xyz = [0.0f64; 3];

        // STEP 2: import the words.
        while i < line.len() {
            let letter = line[i];
            if !letter.is_ascii_uppercase() {
                return Err(err::EXPECTED_COMMAND_LETTER);
            }
            i += 1;
            let value = read_float(line, &mut i).ok_or(BAD_NUMBER)?;
            // The firmware keeps the integer part in a uint8_t and the fraction * 100 in a uint16_t.
            let int_value = (value.trunc() as i64).rem_euclid(256);
            let mut mantissa = (100.0 * (value - int_value as f64)).round() as i64;
            match letter {
                b'G' => {
                    let group;
                    match int_value {
                        4 | 10 | 28 | 30 | 53 | 92 => {
                            if matches!(int_value, 10 | 28 | 30 | 92) && mantissa == 0 {
                                if axis_command != AxisCommand::None {
                                    return Err(err::AXIS_CONFLICT);
                                }
                                axis_command = AxisCommand::NonModal;
                            }
                            group = G_NON_MODAL;
                            non_modal = int_value as u16;
                            if matches!(int_value, 28 | 30 | 92) {
                                if !(mantissa == 0 || mantissa == 10) {
                                    return Err(err::UNSUPPORTED);
                                }
                                non_modal += mantissa as u16;
                                mantissa = 0;
                            }
                        }
                        0 | 1 | 2 | 3 | 38 | 80 => {
                            if int_value != 80 {
                                if axis_command != AxisCommand::None {
                                    return Err(err::AXIS_CONFLICT);
                                }
                                axis_command = AxisCommand::MotionMode;
                            }
                            group = G_MOTION;
                            modal.motion = match int_value {
                                0 => MotionMode::Seek,
                                1 => MotionMode::Linear,
                                2 => MotionMode::CwArc,
                                3 => MotionMode::CcwArc,
                                80 => MotionMode::None,
                                _ => {
                                    if !matches!(mantissa, 20 | 30 | 40 | 50) {
                                        return Err(err::UNSUPPORTED);
                                    }
                                    let sub = (mantissa / 10) as u8;
                                    mantissa = 0;
                                    MotionMode::Probe(sub)
                                }
                            };
                        }
                        17..=19 => {
                            group = G_PLANE;
                            modal.plane = (int_value - 17) as usize;
                        }
                        90 | 91 => {
                            if mantissa == 0 {
                                group = G_DISTANCE;
                                modal.incremental = int_value == 91;
                            } else {
                                group = G_ARC_DISTANCE;
                                if mantissa != 10 || int_value == 90 {
                                    return Err(err::UNSUPPORTED);
                                }
                                mantissa = 0;
                            }
                        }
                        93 | 94 => {
                            group = G_FEED_MODE;
                            modal.inverse_time = int_value == 93;
                        }
                        20 | 21 => {
                            group = G_UNITS;
                            modal.inches = int_value == 20;
                        }
                        40 => group = G_CUTTER,
                        43 | 49 => {
                            group = G_TLO;
                            if axis_command != AxisCommand::None {
                                return Err(err::AXIS_CONFLICT);
                            }
                            axis_command = AxisCommand::ToolLength;
                            if int_value == 49 {
                                modal.tool_length_dynamic = false;
                            } else if mantissa == 10 {
                                modal.tool_length_dynamic = true;
                            } else {
                                return Err(err::UNSUPPORTED);
                            }
                            mantissa = 0;
                        }
                        54..=59 => {
                            group = G_COORD;
                            modal.coord_select = (int_value - 54) as usize;
                        }
                        61 => {
                            group = G_CONTROL;
                            if mantissa != 0 {
                                return Err(err::UNSUPPORTED);
                            }
                        }
                        _ => return Err(err::UNSUPPORTED),
                    }
                    if mantissa != 0 {
                        return Err(err::NOT_INTEGER);
                    }
                    if command_words & group != 0 {
                        return Err(err::MODAL_GROUP);
                    }
                    command_words |= group;
                }
                b'M' => {
                    if mantissa != 0 {
                        return Err(err::NOT_INTEGER);
                    }
                    let group = match int_value {
                        0 | 1 | 2 | 30 => {
                            match int_value {
                                0 => flow = Flow::Paused,
                                1 => {}
                                _ => flow = Flow::Completed,
                            }
                            M_FLOW
                        }
                        3..=5 => {
                            modal.spindle = match int_value {
                                3 => Spindle::Cw,
                                4 => Spindle::Ccw,
                                _ => Spindle::Off,
                            };
                            M_SPINDLE
                        }
                        8 | 9 => {
                            modal.flood = int_value == 8;
                            M_COOLANT
                        }
                        _ => return Err(err::UNSUPPORTED),
                    };
                    if command_words & group != 0 {
                        return Err(err::MODAL_GROUP);
                    }
                    command_words |= group;
                }
                _ => {
                    let bit = match letter {
                        b'F' => {
                            f = value;
                            W_F
                        }
                        b'I' | b'J' | b'K' => {
                            let a = (letter - b'I') as usize;
                            ijk[a] = value;
                            ijk_words |= 1 << a;
                            [W_I, W_J, W_K][a]
                        }
                        b'L' => {
                            l = int_value as u8;
                            W_L
                        }
                        b'N' => {
                            n = value.trunc();
                            W_N
                        }
                        b'P' => {
                            p = value;
                            W_P
                        }
                        b'R' => {
                            r = value;
                            W_R
                        }
                        b'S' => {
                            s = value;
                            W_S
                        }
                        b'T' => {
                            if value > 255.0 {
                                return Err(err::MAX_VALUE);
                            }
                            t = int_value as u8;
                            W_T
                        }
                        b'X' | b'Y' | b'Z' => {
                            let a = (letter - b'X') as usize;
                            xyz[a] = value;
                            axis_words |= 1 << a;
                            [W_X, W_Y, W_Z][a]
                        }
                        _ => return Err(err::UNSUPPORTED),
                    };
                    if value_words & bit != 0 {
                        return Err(err::REPEATED);
                    }
                    if bit & (W_F | W_N | W_P | W_T | W_S) != 0 && value < 0.0 {
                        return Err(NEGATIVE);
                    }
                    value_words |= bit;
                }
            }
        }

        // STEP 3: error checks, in the firmware's order.
        if axis_words != 0 && axis_command == AxisCommand::None {
            axis_command = AxisCommand::MotionMode;
        }
        if value_words & W_N != 0 && n > MAX_LINE_NUMBER {
            return Err(err::LINE_NUMBER);
        }
        // [2/3] Feed rate mode and feed rate.
        if jog {
            if value_words & W_F == 0 {
                return Err(err::UNDEFINED_FEED);
            }
            if modal.inches {
                f *= MM_PER_INCH;
            }
        } else if modal.inverse_time {
            if axis_command == AxisCommand::MotionMode && value_words & W_F == 0 {
                // The firmware's test `(motion != NONE) || (motion != SEEK)` is always true.
                return Err(err::UNDEFINED_FEED);
            }
        } else if !self.modal.inverse_time {
            if value_words & W_F != 0 {
                if modal.inches {
                    f *= MM_PER_INCH;
                }
            } else {
                f = self.feed_rate;
            }
        }
        // [4] Spindle speed.
        if value_words & W_S == 0 {
            s = self.spindle_speed;
        }
        // [10] Dwell.
        if non_modal == NM_DWELL {
            if value_words & W_P == 0 {
                return Err(err::VALUE_WORD_MISSING);
            }
            value_words &= !W_P;
        }
        // [11] Plane.
        let (axis_0, axis_1, axis_linear) = match modal.plane {
            0 => (0, 1, 2),
            1 => (2, 0, 1),
            _ => (1, 2, 0),
        };
        // [12] Units.
        if modal.inches {
            for (a, v) in xyz.iter_mut().enumerate() {
                if axis_words & (1 << a) != 0 {
                    *v *= MM_PER_INCH;
                }
            }
        }
        // [14] Tool length offset.
        if axis_command == AxisCommand::ToolLength
            && modal.tool_length_dynamic
            && axis_words != 1 << 2
        {
            return Err(err::G43_AXIS);
        }
        // [15] Coordinate system selection.
        let mut block_coord_system = self.coord_system;
        if command_words & G_COORD != 0 && self.modal.coord_select != modal.coord_select {
            block_coord_system = self.coords[modal.coord_select];
        }
        // [19] Non-modal actions that use axis words.
        let mut coord_select = 0usize;
        match non_modal {
            NM_SET_COORD => {
                if axis_words == 0 {
                    return Err(err::NO_AXIS_WORDS);
                }
                if value_words & (W_P | W_L) == 0 {
                    return Err(err::VALUE_WORD_MISSING);
                }
                let pv = p.trunc();
                if pv > 6.0 {
                    return Err(err::COORD_SYS);
                }
                if l != 20 {
                    if l == 2 {
                        if value_words & W_R != 0 {
                            return Err(err::UNSUPPORTED);
                        }
                    } else {
                        return Err(err::UNSUPPORTED);
                    }
                }
                value_words &= !(W_L | W_P);
                coord_select = if pv > 0.0 {
                    pv as usize - 1
                } else {
                    modal.coord_select
                };
                ijk = self.coords[coord_select];
                for a in 0..3 {
                    if axis_words & (1 << a) != 0 {
                        if l == 20 {
                            ijk[a] = self.position[a] - self.coord_offset[a] - xyz[a];
                            if a == 2 {
                                ijk[a] -= self.tool_length_offset;
                            }
                        } else {
                            ijk[a] = xyz[a];
                        }
                    }
                }
            }
            NM_SET_OFFSET => {
                if axis_words == 0 {
                    return Err(err::NO_AXIS_WORDS);
                }
                for a in 0..3 {
                    if axis_words & (1 << a) != 0 {
                        xyz[a] = self.position[a] - block_coord_system[a] - xyz[a];
                        if a == 2 {
                            xyz[a] -= self.tool_length_offset;
                        }
                    } else {
                        xyz[a] = self.coord_offset[a];
                    }
                }
            }
            _ => {
                if axis_command != AxisCommand::ToolLength && axis_words != 0 {
                    for a in 0..3 {
                        if axis_words & (1 << a) == 0 {
                            xyz[a] = self.position[a];
                        } else if non_modal != NM_ABSOLUTE {
                            if !modal.incremental {
                                xyz[a] += block_coord_system[a] + self.coord_offset[a];
                                if a == 2 {
                                    xyz[a] += self.tool_length_offset;
                                }
                            } else {
                                xyz[a] += self.position[a];
                            }
                        }
                    }
                }
                match non_modal {
                    NM_HOME_0 | NM_HOME_1 => {
                        ijk = self.coords[if non_modal == NM_HOME_0 {
                            G28_INDEX
                        } else {
                            G30_INDEX
                        }];
                        if axis_words != 0 {
                            for a in 0..3 {
                                if axis_words & (1 << a) == 0 {
                                    ijk[a] = self.position[a];
                                }
                            }
                        } else {
                            axis_command = AxisCommand::None;
                        }
                    }
                    NM_ABSOLUTE
                        if !matches!(modal.motion, MotionMode::Seek | MotionMode::Linear) =>
                    {
                        return Err(err::G53_MOTION);
                    }
                    _ => {}
                }
            }
        }
        // [20] Motion modes.
        let mut arc_clockwise = false;
        if modal.motion == MotionMode::None {
            if axis_words != 0 {
                return Err(err::AXIS_WORDS_EXIST);
            }
        } else if axis_command == AxisCommand::MotionMode {
            if modal.motion == MotionMode::Seek {
                if axis_words == 0 {
                    axis_command = AxisCommand::None;
                }
            } else {
                if f == 0.0 {
                    return Err(err::UNDEFINED_FEED);
                }
                match modal.motion {
                    MotionMode::Linear if axis_words == 0 => axis_command = AxisCommand::None,
                    MotionMode::CwArc | MotionMode::CcwArc => {
                        arc_clockwise = modal.motion == MotionMode::CwArc;
                        if axis_words == 0 {
                            return Err(err::NO_AXIS_WORDS);
                        }
                        if axis_words & ((1 << axis_0) | (1 << axis_1)) == 0 {
                            return Err(err::NO_AXIS_WORDS_IN_PLANE);
                        }
                        let mut x = xyz[axis_0] - self.position[axis_0];
                        let mut y = xyz[axis_1] - self.position[axis_1];
                        if value_words & W_R != 0 {
                            value_words &= !W_R;
                            if self.position == xyz {
                                return Err(err::INVALID_TARGET);
                            }
                            if modal.inches {
                                r *= MM_PER_INCH;
                            }
                            let mut h_x2_div_d = 4.0 * r * r - x * x - y * y;
                            if h_x2_div_d < 0.0 {
                                return Err(err::ARC_RADIUS);
                            }
                            h_x2_div_d = -h_x2_div_d.sqrt() / x.hypot(y);
                            if modal.motion == MotionMode::CcwArc {
                                h_x2_div_d = -h_x2_div_d;
                            }
                            if r < 0.0 {
                                h_x2_div_d = -h_x2_div_d;
                                r = -r;
                            }
                            ijk[axis_0] = 0.5 * (x - y * h_x2_div_d);
                            ijk[axis_1] = 0.5 * (y + x * h_x2_div_d);
                        } else {
                            if ijk_words & ((1 << axis_0) | (1 << axis_1)) == 0 {
                                return Err(err::NO_OFFSETS_IN_PLANE);
                            }
                            value_words &= !(W_I | W_J | W_K);
                            if modal.inches {
                                for (a, v) in ijk.iter_mut().enumerate() {
                                    if ijk_words & (1 << a) != 0 {
                                        *v *= MM_PER_INCH;
                                    }
                                }
                            }
                            x -= ijk[axis_0];
                            y -= ijk[axis_1];
                            let target_r = x.hypot(y);
                            r = ijk[axis_0].hypot(ijk[axis_1]);
                            let delta_r = (target_r - r).abs();
                            if delta_r > 0.005 && (delta_r > 0.5 || delta_r > 0.001 * r) {
                                return Err(err::INVALID_TARGET);
                            }
                        }
                    }
                    MotionMode::Probe(_) => {
                        if axis_words == 0 {
                            return Err(err::NO_AXIS_WORDS);
                        }
                        if self.position == xyz {
                            return Err(err::INVALID_TARGET);
                        }
                    }
                    _ => {}
                }
            }
        }
        // [0] Unused words.
        if jog {
            value_words &= !(W_N | W_F);
        } else {
            value_words &= !(W_N | W_F | W_S | W_T);
        }
        if axis_command != AxisCommand::None {
            value_words &= !(W_X | W_Y | W_Z);
        }
        if value_words != 0 {
            return Err(err::UNUSED_WORDS);
        }

        // STEP 4: execute.
        let mut actions = Vec::new();
        if jog {
            if command_words & !(G_DISTANCE | G_UNITS | G_NON_MODAL) != 0 {
                return Err(err::INVALID_JOG);
            }
            if !(non_modal == NM_ABSOLUTE || non_modal == NM_NONE) {
                return Err(err::INVALID_JOG);
            }
            // Jogging inherits the laser only when the parser is already in G1/G2/G3 with it on.
            let burning = self.modal.motion.is_feed() || !ctx.laser_mode;
            actions.push(Action::Line(PlanLine {
                target: xyz,
                rapid: false,
                feed: f,
                inverse_time: false,
                spindle: self.modal.spindle,
                s: if burning { self.spindle_speed } else { 0.0 },
                jog: true,
            }));
            // Only the parser position changes (the machine checks travel before queueing).
            self.position = xyz;
            return Ok(actions);
        }

        let mut laser_disable = false;
        let mut laser_is_motion = false;
        let mut sync_laser_state = false;
        if ctx.laser_mode {
            laser_disable = !modal.motion.is_feed();
            if axis_words != 0 && axis_command == AxisCommand::MotionMode {
                laser_is_motion = true;
            } else if self.modal.spindle == Spindle::Cw {
                if self.modal.motion.is_feed() {
                    sync_laser_state = laser_disable;
                } else {
                    sync_laser_state = !laser_disable;
                }
            }
        }
        // [2/3] Feed.
        self.modal.inverse_time = modal.inverse_time;
        self.feed_rate = f;
        // [4] Spindle speed.
        if self.spindle_speed != s || sync_laser_state {
            // laser_mode.md: M4 syncs only on a spindle state change; M3 (and any spindle
            // without laser mode) also syncs on an S change without motion.
            let dynamic_laser = ctx.laser_mode && self.modal.spindle == Spindle::Ccw;
            if self.modal.spindle != Spindle::Off && !laser_is_motion && !dynamic_laser {
                let speed = if laser_disable { 0.0 } else { s };
                actions.push(Action::SpindleSync(self.modal.spindle, speed));
            }
            self.spindle_speed = s;
        }
        let pl_s = if laser_disable {
            0.0
        } else {
            self.spindle_speed
        };
        // [5] Tool.
        self.tool = t;
        // [7] Spindle control.
        if self.modal.spindle != modal.spindle {
            actions.push(Action::SpindleSync(modal.spindle, pl_s));
            self.modal.spindle = modal.spindle;
        }
        // [8] Coolant.
        if self.modal.flood != modal.flood {
            actions.push(Action::CoolantSync(modal.flood));
            self.modal.flood = modal.flood;
        }
        // [10] Dwell.
        if non_modal == NM_DWELL {
            actions.push(Action::Dwell(p));
        }
        self.modal.plane = modal.plane;
        self.modal.inches = modal.inches;
        // [14] Tool length offset.
        if axis_command == AxisCommand::ToolLength {
            self.modal.tool_length_dynamic = modal.tool_length_dynamic;
            let z = if modal.tool_length_dynamic {
                xyz[2]
            } else {
                0.0
            };
            if self.tool_length_offset != z {
                self.tool_length_offset = z;
                actions.push(Action::WcoChanged);
            }
        }
        // [15] Coordinate system.
        if self.modal.coord_select != modal.coord_select {
            self.modal.coord_select = modal.coord_select;
            self.coord_system = block_coord_system;
            actions.push(Action::WcoChanged);
        }
        self.modal.incremental = modal.incremental;
        // [19] Predefined positions, G10, offsets.
        let motion_line = |target: [f64; 3], rapid: bool, state: &ParserState| PlanLine {
            target,
            rapid,
            feed: state.feed_rate,
            inverse_time: state.modal.inverse_time,
            spindle: state.modal.spindle,
            s: pl_s,
            jog: false,
        };
        match non_modal {
            NM_SET_COORD => {
                self.coords[coord_select] = ijk;
                actions.push(Action::Sync);
                if self.modal.coord_select == coord_select {
                    self.coord_system = ijk;
                    actions.push(Action::WcoChanged);
                }
            }
            NM_HOME_0 | NM_HOME_1 => {
                if axis_command != AxisCommand::None {
                    actions.push(Action::Line(motion_line(xyz, true, self)));
                }
                actions.push(Action::Line(motion_line(ijk, true, self)));
                self.position = ijk;
            }
            NM_SET_HOME_0 => {
                self.coords[G28_INDEX] = self.position;
                actions.push(Action::Sync);
            }
            NM_SET_HOME_1 => {
                self.coords[G30_INDEX] = self.position;
                actions.push(Action::Sync);
            }
            NM_SET_OFFSET => {
                self.coord_offset = xyz;
                actions.push(Action::WcoChanged);
            }
            NM_RESET_OFFSET => {
                self.coord_offset = [0.0; 3];
                actions.push(Action::WcoChanged);
            }
            _ => {}
        }
        // [20] Motion.
        self.modal.motion = modal.motion;
        if modal.motion != MotionMode::None && axis_command == AxisCommand::MotionMode {
            match modal.motion {
                MotionMode::Linear => actions.push(Action::Line(motion_line(xyz, false, self))),
                MotionMode::Seek => actions.push(Action::Line(motion_line(xyz, true, self))),
                MotionMode::CwArc | MotionMode::CcwArc => {
                    let base = motion_line(xyz, false, self);
                    let arc = Arc {
                        start: self.position,
                        target: xyz,
                        offset: ijk,
                        radius: r,
                        axes: (axis_0, axis_1, axis_linear),
                        clockwise: arc_clockwise,
                        tolerance: ctx.arc_tolerance,
                    };
                    let points = arc.segments();
                    let mut seg = base.clone();
                    if base.inverse_time {
                        // G93: the whole arc takes 1/F minutes, so every chord runs at
                        // arc length * F mm/min.
                        let mut length = 0.0;
                        let mut prev = self.position;
                        for &p in &points {
                            length += dist(prev, p);
                            prev = p;
                        }
                        seg.inverse_time = false;
                        seg.feed = base.feed * length;
                    }
                    for target in points {
                        seg.target = target;
                        actions.push(Action::Line(seg.clone()));
                    }
                }
                MotionMode::Probe(sub) => {
                    actions.push(Action::Probe(sub == 2 || sub == 4));
                }
                MotionMode::None => {}
            }
            if !matches!(modal.motion, MotionMode::Probe(_)) {
                self.position = xyz;
            }
        }
        // [21] Program flow.
        match flow {
            Flow::Running => {}
            Flow::Paused => actions.push(Action::Pause),
            Flow::Completed => {
                self.modal.motion = MotionMode::Linear;
                self.modal.plane = 0;
                self.modal.incremental = false;
                self.modal.inverse_time = false;
                self.modal.coord_select = 0;
                self.modal.spindle = Spindle::Off;
                self.modal.flood = false;
                self.coord_system = self.coords[0];
                actions.push(Action::ProgramEnd);
                actions.push(Action::WcoChanged);
            }
        }
        Ok(actions)
    }
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// An arc as `mc_arc` cuts it into chords.
struct Arc {
    start: [f64; 3],
    target: [f64; 3],
    offset: [f64; 3],
    radius: f64,
    axes: (usize, usize, usize),
    clockwise: bool,
    tolerance: f64,
}

impl Arc {
    /// End points of the chords, the last one exactly the target. The count follows `mc_arc`:
    /// `floor(|angle * r / 2| / sqrt(tol * (2r - tol)))` chords of equal angle.
    fn segments(&self) -> Vec<[f64; 3]> {
        let (a0, a1, al) = self.axes;
        let center0 = self.start[a0] + self.offset[a0];
        let center1 = self.start[a1] + self.offset[a1];
        let r0 = -self.offset[a0];
        let r1 = -self.offset[a1];
        let rt0 = self.target[a0] - center0;
        let rt1 = self.target[a1] - center1;
        let mut angular = (r0 * rt1 - r1 * rt0).atan2(r0 * rt0 + r1 * rt1);
        const EPS: f64 = 5e-7;
        if self.clockwise {
            if angular >= -EPS {
                angular -= 2.0 * std::f64::consts::PI;
            }
        } else if angular <= EPS {
            angular += 2.0 * std::f64::consts::PI;
        }
        let tol = self.tolerance.max(1e-6);
        let denom = (tol * (2.0 * self.radius - tol)).max(1e-12).sqrt();
        // Cap the count so a nonsense arc cannot exhaust memory (the firmware's is a uint16_t).
        let segments = ((0.5 * angular * self.radius).abs() / denom)
            .floor()
            .min(65_535.0) as usize;
        let mut out = Vec::with_capacity(segments + 1);
        if segments > 0 {
            let theta = angular / segments as f64;
            let linear = (self.target[al] - self.start[al]) / segments as f64;
            let mut pos = self.start;
            for k in 1..segments {
                let (sin, cos) = (k as f64 * theta).sin_cos();
                let p0 = -self.offset[a0] * cos + self.offset[a1] * sin;
                let p1 = -self.offset[a0] * sin - self.offset[a1] * cos;
                pos[a0] = center0 + p0;
                pos[a1] = center1 + p1;
                pos[al] += linear;
                out.push(pos);
            }
        }
        out.push(self.target);
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const CTX: Context = Context {
        laser_mode: true,
        arc_tolerance: 0.002,
    };

    fn run(lines: &[&str]) -> (ParserState, Vec<Result<Vec<Action>, u8>>) {
        let mut p = ParserState::default();
        // The protocol loop hands the parser lines without spaces.
        let r = lines
            .iter()
            .map(|l| p.execute(&l.replace(' ', ""), &CTX))
            .collect();
        (p, r)
    }

    fn code(line: &str) -> u8 {
        run(&[line]).1[0].clone().err().unwrap_or(0)
    }

    #[test]
    fn real_error_numbers_for_real_mistakes() {
        assert_eq!(code("%"), 1);
        assert_eq!(code("BOGUS"), 2);
        assert_eq!(code("X"), 2);
        assert_eq!(code("G5"), 20);
        assert_eq!(code("G41"), 20);
        assert_eq!(code("M7"), 20);
        assert_eq!(code("X0.001E3"), 20);
        assert_eq!(code("G0G1X1"), 24);
        assert_eq!(code("G0X1X2"), 25);
        assert_eq!(code("G4"), 28);
        assert_eq!(code("G4P-1"), 4);
        assert_eq!(code("G2X1F100"), 35);
        assert_eq!(code("G2X1"), 22);
        assert_eq!(code("G1X1"), 22);
        assert_eq!(code("G17G18"), 21);
        assert_eq!(code("M3M5"), 21);
        assert_eq!(code("G1.5X1"), 23);
        assert_eq!(code("G2X10R2F100"), 34);
        assert_eq!(code("G2X0R5F100"), 33);
        assert_eq!(code("G80X1"), 31);
        assert_eq!(code("G53G2X1Y1R5F100"), 30);
        assert_eq!(code("G10L2P7X0"), 29);
        assert_eq!(code("G10L3P1X0"), 20);
        assert_eq!(code("G92"), 26);
        assert_eq!(code("G0X1I5"), 36);
        assert_eq!(code("T300"), 38);
        assert_eq!(code("N10000001G0"), 27);
        assert_eq!(code("G4P0"), 0);
    }

    #[test]
    fn g0_in_laser_mode_carries_no_power_and_keeps_modal_s() {
        let (p, r) = run(&["M4 S500", "G0 X10 F1000", "G1 X20"]);
        assert_eq!(r[0], Ok(vec![Action::SpindleSync(Spindle::Ccw, 0.0)]));
        let Ok(a) = &r[1] else { panic!() };
        assert!(matches!(&a[0], Action::Line(l) if l.rapid && l.s == 0.0));
        let Ok(a) = &r[2] else { panic!() };
        assert!(matches!(&a[0], Action::Line(l) if !l.rapid && l.s == 500.0 && l.feed == 1000.0));
        assert_eq!(p.position, [20.0, 0.0, 0.0]);
    }

    #[test]
    fn s_change_on_a_motion_line_does_not_sync_in_laser_mode() {
        let (_, r) = run(&["G1 F600 M4 S100", "X1 S200", "S300"]);
        let Ok(a) = &r[1] else { panic!() };
        assert_eq!(a.len(), 1, "{a:?}");
        // M4 with an S change and no motion: no sync either ($32=1 only syncs M3).
        let Ok(a) = &r[2] else { panic!() };
        assert!(a.is_empty(), "{a:?}");
    }

    #[test]
    fn offsets_and_inches() {
        let (p, r) = run(&["G10 L2 P1 X5", "G20 G0 X1", "G92 X0", "G91 G21 X1"]);
        assert!(r.iter().all(|x| x.is_ok()), "{r:?}");
        // G54 X=5; G20 X1 goes to 25.4 + 5; G92 X0 makes that work zero; G91 X1 adds 1 mm.
        assert!((p.position[0] - 31.4).abs() < 1e-9, "{:?}", p.position);
        assert!((p.coord_offset[0] - 25.4).abs() < 1e-9);
        assert!((p.wco()[0] - 30.4).abs() < 1e-9);
    }

    #[test]
    fn arcs_are_cut_into_chords_that_end_on_target() {
        let (_, r) = run(&["G2 X10 Y0 I5 J0 F600"]);
        let Ok(a) = &r[0] else { panic!() };
        let n = a.len();
        // Half circle of r=5: floor(pi*5/2 / sqrt(0.002*(10-0.002))) = 55 chords.
        assert_eq!(n, 55);
        assert!(matches!(&a[n - 1], Action::Line(l) if l.target == [10.0, 0.0, 0.0]));
        // Clockwise from (0,0) around (5,0) goes through positive Y.
        assert!(matches!(&a[n / 2], Action::Line(l) if l.target[1] > 4.9));
    }

    #[test]
    fn jog_rules() {
        assert_eq!(code("$J=X10"), 22);
        assert_eq!(code("$J=G0X10F100"), 16);
        assert_eq!(code("$J=M3X10F100"), 16);
        assert_eq!(code("$J=G4P1X10F100"), 16);
        assert_eq!(code("$J=G91G20X1F100"), 0);
        let (p, r) = run(&["$J=G91X10F100"]);
        assert!(
            matches!(&r[0].as_ref().unwrap()[0], Action::Line(l) if l.jog && l.target[0] == 10.0)
        );
        assert!(!p.modal.incremental, "jog modifiers apply to the jog only");
    }

    #[test]
    fn read_float_like_the_firmware() {
        let f = |s: &str| read_float(s.as_bytes(), &mut 0);
        assert_eq!(f("1.5"), Some(1.5));
        assert_eq!(f("-.5"), Some(-0.5));
        assert_eq!(f("+3"), Some(3.0));
        assert_eq!(f("."), None);
        assert_eq!(f("-"), None);
        assert_eq!(f("123456789"), Some(123456780.0));
    }
}
