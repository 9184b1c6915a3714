//! GRBL `$N` settings: the K40-class start-up set, `$N=value` validation as the firmware does it
//! (`settings_store_global_setting`), `$$` listing, and loading a settings file.

use crate::report::format_float;
use std::collections::BTreeMap;

/// How a setting is stored and printed (`report_util_uint8_setting` vs `report_util_float_setting`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    /// Stored as a `uint8_t` (truncated, modulo 256), printed without decimals.
    Int,
    /// Stored as a float, printed with this many decimals.
    Float(usize),
}

/// Every setting of a stock GRBL 1.1h build, in `$$` order, with its GRBL default value.
const TABLE: &[(u16, Kind, f64)] = &[
    (0, Kind::Int, 10.0),
    (1, Kind::Int, 25.0),
    (2, Kind::Int, 0.0),
    (3, Kind::Int, 0.0),
    (4, Kind::Int, 0.0),
    (5, Kind::Int, 0.0),
    (6, Kind::Int, 0.0),
    (10, Kind::Int, 1.0),
    (11, Kind::Float(3), 0.010),
    (12, Kind::Float(3), 0.002),
    (13, Kind::Int, 0.0),
    (20, Kind::Int, 0.0),
    (21, Kind::Int, 0.0),
    (22, Kind::Int, 0.0),
    (23, Kind::Int, 0.0),
    (24, Kind::Float(3), 25.0),
    (25, Kind::Float(3), 500.0),
    (26, Kind::Int, 250.0),
    (27, Kind::Float(3), 1.0),
    (30, Kind::Float(0), 1000.0),
    (31, Kind::Float(0), 0.0),
    (32, Kind::Int, 0.0),
    (100, Kind::Float(3), 250.0),
    (101, Kind::Float(3), 250.0),
    (102, Kind::Float(3), 250.0),
    (110, Kind::Float(3), 500.0),
    (111, Kind::Float(3), 500.0),
    (112, Kind::Float(3), 500.0),
    (120, Kind::Float(3), 10.0),
    (121, Kind::Float(3), 10.0),
    (122, Kind::Float(3), 10.0),
    (130, Kind::Float(3), 200.0),
    (131, Kind::Float(3), 200.0),
    (132, Kind::Float(3), 200.0),
];

/// The values that make the mock a K40-class CO2 laser (profile `grbl-1.1-co2-40w`); everything
/// else keeps GRBL's default.
const K40: &[(u16, f64)] = &[
    (32, 1.0),
    (30, 1000.0),
    (31, 0.0),
    (130, 300.0),
    (131, 200.0),
    (110, 24000.0),
    (111, 24000.0),
    (120, 3000.0),
    (121, 3000.0),
    (11, 0.010),
];

/// GRBL status codes used by settings (`grbl/report.h`).
pub mod status {
    /// Bad number format.
    pub const BAD_NUMBER: u8 = 2;
    /// `$` statement not recognised / unknown setting.
    pub const INVALID_STATEMENT: u8 = 3;
    /// Negative value.
    pub const NEGATIVE: u8 = 4;
    /// Step pulse under 3 µs.
    pub const STEP_PULSE_MIN: u8 = 6;
    /// Soft limits need homing.
    pub const SOFT_LIMIT_ERROR: u8 = 10;
}

/// The machine settings (`$0`..`$132`), in GRBL's units: mm, mm/min, mm/s², steps/mm.
#[derive(Clone, Debug, PartialEq)]
pub struct Settings {
    values: BTreeMap<u16, f64>,
}

impl Default for Settings {
    /// The K40-class CO2 set the mock boots with.
    fn default() -> Self {
        Self::k40()
    }
}

impl Settings {
    /// Stock GRBL 1.1h defaults (`defaults.h`, DEFAULTS_GENERIC).
    pub fn grbl_defaults() -> Self {
        Settings {
            values: TABLE.iter().map(|&(n, _, v)| (n, v)).collect(),
        }
    }

    /// GRBL defaults with the K40-class values on top (`$32=1 $30=1000 $31=0 $130=300 $131=200
    /// $110=$111=24000 $120=$121=3000 $11=0.010`).
    pub fn k40() -> Self {
        let mut s = Self::grbl_defaults();
        for &(n, v) in K40 {
            s.values.insert(n, v);
        }
        s
    }

    /// The raw stored value of setting `n`, if the setting exists.
    pub fn get(&self, n: u16) -> Option<f64> {
        self.values.get(&n).copied()
    }

    fn v(&self, n: u16) -> f64 {
        self.get(n).unwrap_or(0.0)
    }

    /// Stores `$param=value` with the firmware's checks; returns the GRBL error code on refusal.
    pub fn store(&mut self, param: f64, value: f64) -> Result<(), u8> {
        if value < 0.0 {
            return Err(status::NEGATIVE);
        }
        if !(0.0..=255.0).contains(&param) {
            return Err(status::INVALID_STATEMENT);
        }
        let n = param.trunc() as u16;
        let kind = TABLE
            .iter()
            .find(|(k, _, _)| *k == n)
            .map(|&(_, kind, _)| kind)
            .ok_or(status::INVALID_STATEMENT)?;
        let stored = match kind {
            Kind::Int => (value.trunc().min(u64::MAX as f64) as u64 & 0xFF) as f64,
            Kind::Float(_) => value,
        };
        match n {
            0 if stored < 3.0 => return Err(status::STEP_PULSE_MIN),
            20 if stored != 0.0 && !self.homing_enabled() => return Err(status::SOFT_LIMIT_ERROR),
            22 if stored == 0.0 => {
                // $22=0 also forces soft limits off (settings.c).
                self.values.insert(20, 0.0);
            }
            _ => {}
        }
        self.values.insert(n, stored);
        Ok(())
    }

    /// Sets a setting without cross-checks (for loading a `$$` dump, where `$20` precedes `$22`).
    /// Fails for unknown numbers and negative values.
    pub fn set_raw(&mut self, n: u16, value: f64) -> Result<(), String> {
        if !TABLE.iter().any(|(k, _, _)| *k == n) {
            return Err(format!("unknown setting ${n}"));
        }
        if !(value >= 0.0 && value.is_finite()) {
            return Err(format!("${n}={value}: value must be a non-negative number"));
        }
        self.values.insert(n, value);
        Ok(())
    }

    /// Parses a settings file: `$N=value` lines (a `$$` dump works: `ok` lines, blank lines and
    /// `;`/`#` comments are skipped). Starts from `self`. Errors name the line.
    pub fn load_str(&mut self, text: &str) -> Result<(), String> {
        for (i, raw) in text.lines().enumerate() {
            let line = raw.split([';', '#']).next().unwrap_or("").trim();
            if line.is_empty() || line.eq_ignore_ascii_case("ok") {
                continue;
            }
            let err = |why: String| format!("line {}: {why}: {raw:?}", i + 1);
            let body = line
                .strip_prefix('$')
                .ok_or_else(|| err("expected $N=value".into()))?;
            let (n, v) = body
                .split_once('=')
                .ok_or_else(|| err("expected $N=value".into()))?;
            let n: u16 = n
                .trim()
                .parse()
                .map_err(|_| err("bad setting number".into()))?;
            let v: f64 = v.trim().parse().map_err(|_| err("bad value".into()))?;
            self.set_raw(n, v).map_err(err)?;
        }
        Ok(())
    }

    /// The `$$` report: one `$N=value\r\n` line per setting, as `report_grbl_settings` prints it.
    pub fn report(&self) -> String {
        let mut out = String::new();
        for &(n, kind, _) in TABLE {
            let v = self.v(n);
            let text = match kind {
                Kind::Int => format!("{}", v as u64),
                Kind::Float(d) => format_float(v, d),
            };
            out.push_str(&format!("${n}={text}\r\n"));
        }
        out
    }

    /// `$10`: status report mask (bit 0 = MPos, bit 1 = Bf field).
    pub fn status_mask(&self) -> u8 {
        self.v(10) as u8
    }
    /// `$11`: junction deviation, mm.
    pub fn junction_deviation(&self) -> f64 {
        self.v(11)
    }
    /// `$12`: arc tolerance, mm.
    pub fn arc_tolerance(&self) -> f64 {
        self.v(12)
    }
    /// `$20`: soft limits on.
    pub fn soft_limits(&self) -> bool {
        self.v(20) != 0.0
    }
    /// `$22`: homing cycle enabled.
    pub fn homing_enabled(&self) -> bool {
        self.v(22) != 0.0
    }
    /// `$27`: homing pull-off, mm.
    pub fn homing_pulloff(&self) -> f64 {
        self.v(27)
    }
    /// `$30`: S value for full laser power.
    pub fn rpm_max(&self) -> f64 {
        self.v(30)
    }
    /// `$31`: S value for minimum laser power.
    pub fn rpm_min(&self) -> f64 {
        self.v(31)
    }
    /// `$32`: laser mode.
    pub fn laser_mode(&self) -> bool {
        self.v(32) != 0.0
    }
    /// `$100+axis`: steps per mm (kept at least 1e-3 so positions stay finite).
    pub fn steps_per_mm(&self, axis: usize) -> f64 {
        self.v(100 + axis as u16).max(1e-3)
    }
    /// `$110+axis`: maximum rate, mm/min (kept at least 1 mm/min, GRBL's MINIMUM_FEED_RATE).
    pub fn max_rate(&self, axis: usize) -> f64 {
        self.v(110 + axis as u16).max(1.0)
    }
    /// `$120+axis`: acceleration, mm/s² (kept at least 1e-3 so the planner stays finite).
    pub fn acceleration(&self, axis: usize) -> f64 {
        self.v(120 + axis as u16).max(1e-3)
    }
    /// `$130+axis`: maximum travel, mm.
    pub fn max_travel(&self, axis: usize) -> f64 {
        self.v(130 + axis as u16)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn k40_settings_report_matches_the_profile() {
        let r = Settings::k40().report();
        for line in [
            "$0=10\r\n",
            "$10=1\r\n",
            "$11=0.010\r\n",
            "$12=0.002\r\n",
            "$30=1000\r\n",
            "$31=0\r\n",
            "$32=1\r\n",
            "$110=24000.000\r\n",
            "$112=500.000\r\n",
            "$120=3000.000\r\n",
            "$122=10.000\r\n",
            "$130=300.000\r\n",
            "$131=200.000\r\n",
            "$132=200.000\r\n",
        ] {
            assert!(r.contains(line), "{line:?} missing from {r}");
        }
        assert_eq!(r.lines().count(), 34);
    }

    #[test]
    fn store_applies_the_firmware_checks() {
        let mut s = Settings::k40();
        assert_eq!(s.store(20.0, 1.0), Err(status::SOFT_LIMIT_ERROR));
        assert_eq!(s.store(0.0, 2.0), Err(status::STEP_PULSE_MIN));
        assert_eq!(s.store(110.0, -1.0), Err(status::NEGATIVE));
        assert_eq!(s.store(7.0, 1.0), Err(status::INVALID_STATEMENT));
        assert_eq!(s.store(22.0, 1.0), Ok(()));
        assert_eq!(s.store(20.0, 1.0), Ok(()));
        assert!(s.soft_limits());
        assert_eq!(s.store(22.0, 0.0), Ok(()));
        assert!(!s.soft_limits(), "$22=0 forces soft limits off");
        assert_eq!(s.store(10.0, 258.0), Ok(()));
        assert_eq!(s.status_mask(), 2, "uint8 settings wrap as in the firmware");
    }

    #[test]
    fn load_reads_a_dollar_dollar_dump() {
        let mut s = Settings::grbl_defaults();
        s.load_str("$32=1\r\n$20=0 ; soft\n\nok\n$120=1500.000\n")
            .unwrap();
        assert!(s.laser_mode());
        assert_eq!(s.acceleration(0), 1500.0);
        let e = s.load_str("$999=1\n").unwrap_err();
        assert!(e.contains("line 1"), "{e}");
        assert!(s.load_str("G0 X1\n").is_err());
    }
}
