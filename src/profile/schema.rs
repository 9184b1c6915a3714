//! The profile schema and its validation: reads a TOML document key by key (with source spans, so
//! every problem names its line), collects every problem instead of stopping at the first, and
//! builds the typed [`Profile`] when there are none.

use super::{fmt_num, AirAssistCommand, Firmware, Material, Operation, Origin, PowerCommand, Profile};
use std::collections::BTreeMap;
use toml_edit::{Item, Key, TableLike};

mod peripherals;

/// Keys of the machine (the top level of a profile), in the order the docs list them.
pub(crate) const MACHINE_KEYS: &[&str] = &[
    "name",
    "firmware",
    "baud",
    "rx_buffer",
    "planner_blocks",
    "laser_mode",
    "s_max",
    "s_min",
    "work_area_mm",
    "max_rate_mm_min",
    "accel_mm_s2",
    "junction_deviation_mm",
    "origin",
    "dtr_on_open",
    "power_command",
    "air_assist",
    "steps_per_mm",
    "materials",
];
/// Keys of a `[materials.NAME]` table.
pub(crate) const MATERIAL_KEYS: &[&str] = &["thickness_mm", "kerf_mm", "engrave", "cut"];
/// Keys of an `[engrave]` or `[cut]` table; the last two are optional.
pub(crate) const OPERATION_KEYS: &[&str] = &["power_pct", "speed_mm_min", "passes", "z_step_mm", "air_assist"];
/// The operation tables of a material.
pub(crate) const OPERATIONS: &[&str] = &["engrave", "cut"];

/// One thing wrong with a profile file: where (1-based line, dotted key) and what.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Problem {
    /// 1-based line in the file.
    pub line: usize,
    /// The dotted key, e.g. `materials.acrylic-3mm-cast.cut.power_pct`; empty for a syntax error.
    pub key: String,
    /// What is wrong.
    pub message: String,
}

impl Problem {
    /// `FILE:LINE: KEY: MESSAGE` (or `FILE:LINE: MESSAGE` without a key).
    pub fn display(&self, file: &str) -> String {
        if self.key.is_empty() {
            format!("{file}:{}: {}", self.line, self.message)
        } else {
            format!("{file}:{}: {}: {}", self.line, self.key, self.message)
        }
    }
}

/// Every problem in profile text, in line order; empty when the profile is valid. `file_stem`, when
/// given, must equal the `name` key. Show them with [`Problem::display`] and the file's name.
pub fn check_text(text: &str, file_stem: Option<&str>) -> Vec<Problem> {
    match parse_profile(text, file_stem) {
        Ok(_) => Vec::new(),
        Err(problems) => problems,
    }
}

/// Parses and validates; `Err` holds every problem (at least one).
pub(crate) fn parse_profile(text: &str, file_stem: Option<&str>) -> Result<Profile, Vec<Problem>> {
    let doc = match toml_edit::Document::parse(text) {
        Ok(doc) => doc,
        Err(e) => {
            let line = e.span().map(|s| line_of(text, s.start)).unwrap_or(1);
            let message = format!("TOML syntax error: {}", e.message().trim_end());
            return Err(vec![Problem { line, key: String::new(), message }]);
        }
    };
    let mut r = Reader { text, problems: Vec::new() };
    let profile = r.profile(doc.as_table(), file_stem);
    if r.problems.is_empty() {
        Ok(profile.expect("no problems means every field was read"))
    } else {
        r.problems.sort_by_key(|p| p.line);
        Err(r.problems)
    }
}

/// 1-based line of the top-level `key` in profile text, if the text parses and has it.
pub(crate) fn key_line(text: &str, key: &str) -> Option<usize> {
    let doc = toml_edit::Document::parse(text).ok()?;
    let (k, item) = doc.as_table().get_key_value(key)?;
    k.span().or_else(|| item.span()).map(|s| line_of(text, s.start))
}

/// 1-based line of a byte offset.
pub(crate) fn line_of(text: &str, offset: usize) -> usize {
    let end = offset.min(text.len());
    text.as_bytes()[..end].iter().filter(|&&b| b == b'\n').count() + 1
}

/// Allowed range of a number.
#[derive(Clone, Copy)]
struct Bounds {
    lo: f64,
    /// `lo` itself is not allowed.
    lo_open: bool,
    hi: Option<f64>,
}

const fn above(lo: f64, hi: f64) -> Bounds {
    Bounds { lo, lo_open: true, hi: Some(hi) }
}
const fn within(lo: f64, hi: f64) -> Bounds {
    Bounds { lo, lo_open: false, hi: Some(hi) }
}

impl Bounds {
    fn contains(&self, v: f64) -> bool {
        let lo_ok = if self.lo_open { v > self.lo } else { v >= self.lo };
        lo_ok && self.hi.is_none_or(|hi| v <= hi)
    }

    fn describe(&self) -> String {
        match (self.lo_open, self.hi) {
            (true, Some(hi)) => format!("more than {} and at most {}", fmt_num(self.lo), fmt_num(hi)),
            (false, Some(hi)) => format!("from {} to {}", fmt_num(self.lo), fmt_num(hi)),
            (true, None) => format!("more than {}", fmt_num(self.lo)),
            (false, None) => format!("at least {}", fmt_num(self.lo)),
        }
    }
}

const BAUD: Bounds = within(300.0, 4_000_000.0);
/// A G-code line (under 80 characters with its newline) must fit the buffer.
const RX_BUFFER: Bounds = within(80.0, 1_048_576.0);
const PLANNER_BLOCKS: Bounds = within(1.0, 1024.0);
const S_MAX: Bounds = above(0.0, 1_000_000.0);
const S_MIN: Bounds = within(0.0, 1_000_000.0);
const WORK_AREA: Bounds = above(0.0, 10_000.0);
const MAX_RATE: Bounds = above(0.0, 1_000_000.0);
const ACCEL: Bounds = above(0.0, 1_000_000.0);
const JUNCTION_DEVIATION: Bounds = within(0.0, 1.0);
const THICKNESS: Bounds = above(0.0, 100.0);
const KERF: Bounds = within(0.0, 5.0);
const POWER: Bounds = above(0.0, 100.0);
const SPEED: Bounds = Bounds { lo: 0.0, lo_open: true, hi: None };
const PASSES: Bounds = within(1.0, 100.0);
const Z_STEP: Bounds = above(0.0, 100.0);
const STEPS_PER_MM: Bounds = above(0.0, 100_000.0);

/// A table being read: its dotted path (empty at the top level) and the line of its header.
struct TableAt<'a> {
    table: &'a dyn TableLike,
    path: String,
    line: usize,
}

impl TableAt<'_> {
    fn full_key(&self, key: &str) -> String {
        if self.path.is_empty() {
            key.to_string()
        } else {
            format!("{}.{key}", self.path)
        }
    }
}

struct Reader<'t> {
    text: &'t str,
    problems: Vec<Problem>,
}

impl Reader<'_> {
    fn problem(&mut self, line: usize, key: String, message: String) {
        self.problems.push(Problem { line, key, message });
    }

    fn line_of_entry(&self, key: &Key, item: &Item, fallback: usize) -> usize {
        key.span().or_else(|| item.span()).map(|s| line_of(self.text, s.start)).unwrap_or(fallback)
    }

    /// Reports keys of `t` that are not in `known`.
    fn unknown_keys(&mut self, t: &TableAt<'_>, known: &[&str]) {
        for (k, _) in t.table.iter() {
            if !known.contains(&k) {
                let (key, item) = t.table.get_key_value(k).expect("iterated key exists");
                let line = self.line_of_entry(key, item, t.line);
                self.problem(line, t.full_key(k), format!("unknown key (expected one of: {})", known.join(", ")));
            }
        }
    }

    /// The item at `key` with its line; reports a missing key unless `optional`.
    fn entry<'a>(&mut self, t: &TableAt<'a>, key: &str, optional: bool) -> Option<(&'a Item, usize)> {
        match t.table.get_key_value(key) {
            Some((k, item)) => Some((item, self.line_of_entry(k, item, t.line))),
            None => {
                if !optional {
                    self.problem(t.line, t.full_key(key), "missing key".to_string());
                }
                None
            }
        }
    }

    fn wrong_type(&mut self, line: usize, key: String, expected: &str, item: &Item) {
        self.problem(line, key, format!("expected {expected}, found {}", item.type_name()));
    }

    fn number_value(&mut self, item: &Item, line: usize, key: &str, bounds: Bounds) -> Option<f64> {
        let v = match (item.as_integer(), item.as_float()) {
            (Some(i), _) => i as f64,
            (None, Some(f)) => f,
            _ => {
                self.wrong_type(line, key.to_string(), "a number", item);
                return None;
            }
        };
        if !v.is_finite() {
            self.problem(line, key.to_string(), format!("{v} is not a finite number"));
            return None;
        }
        if !bounds.contains(v) {
            let msg = format!("{} is out of range (expected {})", fmt_num(v), bounds.describe());
            self.problem(line, key.to_string(), msg);
            return None;
        }
        Some(v)
    }

    fn number(&mut self, t: &TableAt<'_>, key: &str, bounds: Bounds) -> Option<f64> {
        let (item, line) = self.entry(t, key, false)?;
        self.number_value(item, line, &t.full_key(key), bounds)
    }

    fn optional_number(&mut self, t: &TableAt<'_>, key: &str, bounds: Bounds) -> Result<Option<f64>, ()> {
        match self.entry(t, key, true) {
            None => Ok(None),
            Some((item, line)) => self.number_value(item, line, &t.full_key(key), bounds).map(Some).ok_or(()),
        }
    }

    fn integer(&mut self, t: &TableAt<'_>, key: &str, bounds: Bounds) -> Option<u32> {
        let (item, line) = self.entry(t, key, false)?;
        let Some(i) = item.as_integer() else {
            self.wrong_type(line, t.full_key(key), "an integer", item);
            return None;
        };
        if !bounds.contains(i as f64) {
            let msg = format!("{i} is out of range (expected {})", bounds.describe());
            self.problem(line, t.full_key(key), msg);
            return None;
        }
        Some(i as u32)
    }

    fn boolean_value(&mut self, item: &Item, line: usize, key: String) -> Option<bool> {
        match item.as_bool() {
            Some(b) => Some(b),
            None => {
                self.wrong_type(line, key, "true or false", item);
                None
            }
        }
    }

    fn boolean(&mut self, t: &TableAt<'_>, key: &str) -> Option<bool> {
        let (item, line) = self.entry(t, key, false)?;
        self.boolean_value(item, line, t.full_key(key))
    }

    fn string(&mut self, t: &TableAt<'_>, key: &str) -> Option<(String, usize)> {
        let (item, line) = self.entry(t, key, false)?;
        match item.as_str() {
            Some(s) => Some((s.to_string(), line)),
            None => {
                self.wrong_type(line, t.full_key(key), "a string", item);
                None
            }
        }
    }

    /// A string that must be one of `choices` (TOML spelling, value).
    fn choice<T: Copy>(&mut self, t: &TableAt<'_>, key: &str, choices: &[(&str, T)]) -> Option<T> {
        let (s, line) = self.string(t, key)?;
        match choices.iter().find(|(name, _)| *name == s) {
            Some(&(_, v)) => Some(v),
            None => {
                let names: Vec<String> = choices.iter().map(|(n, _)| format!("\"{n}\"")).collect();
                self.problem(line, t.full_key(key), format!("\"{s}\" is not one of {}", names.join(", ")));
                None
            }
        }
    }

    /// An `[x, y]` pair of numbers, each within `bounds`.
    fn pair(&mut self, t: &TableAt<'_>, key: &str, bounds: Bounds) -> Option<[f64; 2]> {
        let (item, line) = self.entry(t, key, false)?;
        let full = t.full_key(key);
        let Some(array) = item.as_array() else {
            self.wrong_type(line, full, "an array [x, y]", item);
            return None;
        };
        if array.len() != 2 {
            self.problem(line, full, format!("expected 2 values [x, y], found {}", array.len()));
            return None;
        }
        let mut out = [0.0; 2];
        let mut ok = true;
        for (i, (axis, value)) in ["x", "y"].iter().zip(array.iter()).enumerate() {
            let as_item = Item::Value(value.clone());
            match self.number_value(&as_item, line, &format!("{full}[{i}] ({axis})"), bounds) {
                Some(v) => out[i] = v,
                None => ok = false,
            }
        }
        ok.then_some(out)
    }

    /// An optional `[x, y, z]` triple of numbers, each within `bounds`; `Err` when present but wrong.
    fn optional_triple(&mut self, t: &TableAt<'_>, key: &str, bounds: Bounds) -> Result<Option<[f64; 3]>, ()> {
        let Some((item, line)) = self.entry(t, key, true) else { return Ok(None) };
        let full = t.full_key(key);
        let Some(array) = item.as_array() else {
            self.wrong_type(line, full, "an array [x, y, z]", item);
            return Err(());
        };
        if array.len() != 3 {
            self.problem(line, full, format!("expected 3 values [x, y, z], found {}", array.len()));
            return Err(());
        }
        let mut out = [0.0; 3];
        let mut ok = true;
        for (i, (axis, value)) in ["x", "y", "z"].iter().zip(array.iter()).enumerate() {
            let as_item = Item::Value(value.clone());
            match self.number_value(&as_item, line, &format!("{full}[{i}] ({axis})"), bounds) {
                Some(v) => out[i] = v,
                None => ok = false,
            }
        }
        if ok {
            Ok(Some(out))
        } else {
            Err(())
        }
    }

    /// A sub-table (standard, inline or dotted) at `key`.
    fn table<'a>(&mut self, t: &TableAt<'a>, key: &str) -> Option<TableAt<'a>> {
        let (item, line) = self.entry(t, key, false)?;
        self.as_table(item, line, t.full_key(key))
    }

    fn as_table<'a>(&mut self, item: &'a Item, line: usize, path: String) -> Option<TableAt<'a>> {
        match item.as_table_like() {
            Some(table) => Some(TableAt { table, path, line }),
            None => {
                self.wrong_type(line, path, "a table", item);
                None
            }
        }
    }

    fn profile(&mut self, root: &toml_edit::Table, file_stem: Option<&str>) -> Option<Profile> {
        let t = TableAt { table: root, path: String::new(), line: 1 };
        self.unknown_keys_except(&t, MACHINE_KEYS, peripherals::SECTION);
        let name = self.string(&t, "name");
        if let (Some((name, line)), Some(stem)) = (&name, file_stem) {
            if name != stem {
                let msg = format!("\"{name}\" does not match the file name \"{stem}.toml\"");
                self.problem(*line, "name".into(), msg);
            }
        }
        let firmware = self.choice(
            &t,
            "firmware",
            &[("grbl-1.1", Firmware::Grbl11), ("grblhal", Firmware::GrblHal), ("fluidnc", Firmware::FluidNc)],
        );
        let baud = self.integer(&t, "baud", BAUD);
        let rx_buffer = self.integer(&t, "rx_buffer", RX_BUFFER);
        let planner_blocks = self.integer(&t, "planner_blocks", PLANNER_BLOCKS);
        let laser_mode = self.boolean(&t, "laser_mode");
        let s_max = self.number(&t, "s_max", S_MAX);
        let s_min = self.number(&t, "s_min", S_MIN);
        if let (Some(lo), Some(hi)) = (s_min, s_max) {
            if lo >= hi {
                let line = self.entry(&t, "s_min", true).map_or(1, |(_, l)| l);
                let msg = format!("{} must be below s_max {}", fmt_num(lo), fmt_num(hi));
                self.problem(line, "s_min".into(), msg);
            }
        }
        let work_area_mm = self.pair(&t, "work_area_mm", WORK_AREA);
        let max_rate_mm_min = self.pair(&t, "max_rate_mm_min", MAX_RATE);
        let accel_mm_s2 = self.pair(&t, "accel_mm_s2", ACCEL);
        let junction_deviation_mm = self.number(&t, "junction_deviation_mm", JUNCTION_DEVIATION);
        let origin = self.choice(
            &t,
            "origin",
            &[
                ("front-left", Origin::FrontLeft),
                ("rear-left", Origin::RearLeft),
                ("front-right", Origin::FrontRight),
                ("rear-right", Origin::RearRight),
            ],
        );
        let dtr_on_open = self.boolean(&t, "dtr_on_open");
        let power_command = self.choice(&t, "power_command", &[("M4", PowerCommand::M4), ("M3", PowerCommand::M3)]);
        let air_assist = self.choice(
            &t,
            "air_assist",
            &[("M8", AirAssistCommand::M8), ("M7", AirAssistCommand::M7), ("none", AirAssistCommand::None)],
        );
        let machine = MachineLimits {
            max_feed: max_rate_mm_min.map(|r| r[0].min(r[1])),
            has_air_assist: air_assist.map(|a| a != AirAssistCommand::None),
        };
        let steps_per_mm = self.optional_triple(&t, "steps_per_mm", STEPS_PER_MM);
        let materials = self.materials(&t, &machine);
        let peripherals = self.peripherals(&t);
        Some(Profile {
            name: name?.0,
            firmware: firmware?,
            baud: baud?,
            rx_buffer: rx_buffer?,
            planner_blocks: planner_blocks?,
            laser_mode: laser_mode?,
            s_max: s_max?,
            s_min: s_min?,
            work_area_mm: work_area_mm?,
            max_rate_mm_min: max_rate_mm_min?,
            accel_mm_s2: accel_mm_s2?,
            junction_deviation_mm: junction_deviation_mm?,
            origin: origin?,
            dtr_on_open: dtr_on_open?,
            power_command: power_command?,
            air_assist: air_assist?,
            steps_per_mm: steps_per_mm.ok()?,
            materials: materials?,
            peripherals: peripherals.ok()?,
        })
    }

    fn materials(&mut self, t: &TableAt<'_>, machine: &MachineLimits) -> Option<BTreeMap<String, Material>> {
        let all = self.table(t, "materials")?;
        if all.table.is_empty() {
            let msg = "no materials (at least one [materials.NAME] table is needed)".to_string();
            self.problem(all.line, all.path.clone(), msg);
            return None;
        }
        let mut out = BTreeMap::new();
        let mut ok = true;
        for (name, _) in all.table.iter() {
            let (key, item) = all.table.get_key_value(name).expect("iterated key exists");
            let line = self.line_of_entry(key, item, all.line);
            let path = all.full_key(name);
            if name.is_empty() || !name.chars().all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_') {
                let msg = "a material name may only contain letters, digits, '-' and '_'".to_string();
                self.problem(line, path.clone(), msg);
                ok = false;
            }
            match self.as_table(item, line, path).and_then(|m| self.material(&m, name, machine)) {
                Some(material) => {
                    out.insert(name.to_string(), material);
                }
                None => ok = false,
            }
        }
        ok.then_some(out)
    }

    fn material(&mut self, m: &TableAt<'_>, name: &str, machine: &MachineLimits) -> Option<Material> {
        self.unknown_keys(m, MATERIAL_KEYS);
        let thickness_mm = self.number(m, "thickness_mm", THICKNESS);
        let kerf_mm = self.number(m, "kerf_mm", KERF);
        let engrave = self.table(m, "engrave").and_then(|op| self.operation(&op, machine));
        let cut = self.table(m, "cut").and_then(|op| self.operation(&op, machine));
        Some(Material {
            name: name.to_string(),
            thickness_mm: thickness_mm?,
            kerf_mm: kerf_mm?,
            engrave: engrave?,
            cut: cut?,
        })
    }

    fn operation(&mut self, op: &TableAt<'_>, machine: &MachineLimits) -> Option<Operation> {
        self.unknown_keys(op, OPERATION_KEYS);
        let power_pct = self.number(op, "power_pct", POWER);
        let mut speed_mm_min = self.number(op, "speed_mm_min", SPEED);
        if let (Some(speed), Some(max)) = (speed_mm_min, machine.max_feed) {
            if speed > max {
                let line = self.entry(op, "speed_mm_min", true).map_or(op.line, |(_, l)| l);
                let msg = format!(
                    "{} mm/min is above the machine's max rate {} mm/min (the slower axis of max_rate_mm_min)",
                    fmt_num(speed),
                    fmt_num(max)
                );
                self.problem(line, op.full_key("speed_mm_min"), msg);
                speed_mm_min = None;
            }
        }
        let passes = self.integer(op, "passes", PASSES);
        let z_step_mm = self.optional_number(op, "z_step_mm", Z_STEP);
        let air_assist = match self.entry(op, "air_assist", true) {
            None => Some(false),
            Some((item, line)) => self.boolean_value(item, line, op.full_key("air_assist")),
        };
        if let (Some(true), Some(false)) = (air_assist, machine.has_air_assist) {
            let line = self.entry(op, "air_assist", true).map_or(op.line, |(_, l)| l);
            let msg = "true, but the machine has no air assist (air_assist = \"none\" at the top)".to_string();
            self.problem(line, op.full_key("air_assist"), msg);
        }
        Some(Operation {
            power_pct: power_pct?,
            speed_mm_min: speed_mm_min?,
            passes: passes?,
            z_step_mm: z_step_mm.ok()?,
            air_assist: air_assist?,
        })
    }
}

/// What the material checks need to know about the machine (None where the machine key was bad).
struct MachineLimits {
    max_feed: Option<f64>,
    has_air_assist: Option<bool>,
}
