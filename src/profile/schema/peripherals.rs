//! Validation of the optional `[peripherals]` section (types in [`crate::profile::peripherals`]):
//! every problem names the line and the dotted key, like the rest of the schema.

use super::{within, Bounds, Reader, TableAt};
use crate::profile::fmt_num;
use crate::profile::peripherals::{
    PeripheralLink, PeripheralsConfig, Point, PointKind, DEFAULT_RETRIES, DEFAULT_TIMEOUT_MS,
};
use std::collections::BTreeMap;

/// The section's key at the top level of a profile. It is accepted there but left out of the
/// machine keys listed in "unknown key" messages (and of `profile set`'s machine keys: it is a table).
pub(crate) const SECTION: &str = "peripherals";
/// Keys of the `[peripherals]` table; all but `link`, `unit` and `points` are optional.
pub(crate) const PERIPHERALS_KEYS: &[&str] = &["link", "unit", "exhaust_after_s", "timeout_ms", "retries", "points"];
/// Keys of one point; `scale`, `min`, `max` only for registers, `required` only for discrete inputs.
pub(crate) const POINT_KEYS: &[&str] = &["kind", "address", "scale", "min", "max", "required"];

const EXHAUST_AFTER: Bounds = within(0.0, 3600.0);
const TIMEOUT_MS: Bounds = within(10.0, 60_000.0);
const RETRIES: Bounds = within(0.0, 10.0);
const ADDRESS: Bounds = within(0.0, 65535.0);
const ANY: Bounds = Bounds { lo: f64::MIN, lo_open: false, hi: Some(f64::MAX) };

impl Reader<'_> {
    /// [`Reader::unknown_keys`] for a table that may also hold `extra`.
    pub(super) fn unknown_keys_except(&mut self, t: &TableAt<'_>, known: &[&str], extra: &str) {
        let before = self.problems.len();
        self.unknown_keys(t, known);
        let extra_key = t.full_key(extra);
        let mut i = before;
        while i < self.problems.len() {
            if self.problems[i].key == extra_key {
                self.problems.remove(i);
            } else {
                i += 1;
            }
        }
    }

    /// The `[peripherals]` section; `Ok(None)` when the profile has none, `Err(())` when it has
    /// problems (already recorded).
    pub(super) fn peripherals(&mut self, t: &TableAt<'_>) -> Result<Option<PeripheralsConfig>, ()> {
        let Some((item, line)) = self.entry(t, SECTION, true) else { return Ok(None) };
        let p = self.as_table(item, line, t.full_key(SECTION)).ok_or(())?;
        self.unknown_keys(&p, PERIPHERALS_KEYS);
        let link = self.string(&p, "link").and_then(|(text, line)| match PeripheralLink::parse(&text) {
            Ok(link) => Some((link, line)),
            Err(msg) => {
                self.problem(line, p.full_key("link"), msg);
                None
            }
        });
        let unit = self.entry(&p, "unit", false).and_then(|(item, line)| {
            let key = p.full_key("unit");
            let Some(i) = item.as_integer() else {
                self.wrong_type(line, key, "an integer", item);
                return None;
            };
            // RTU unicast ids are 1..247 (0 is broadcast); TCP gateways also use 0 and 255.
            let tcp = matches!(link, Some((PeripheralLink::Tcp { .. }, _)));
            let (lo, hi) = if tcp { (0, 255) } else { (1, 247) };
            if i < lo || i > hi {
                let over = if tcp { "a TCP link" } else { "an RTU link" };
                self.problem(line, key, format!("{i} is out of range (expected from {lo} to {hi} on {over})"));
                return None;
            }
            Some(i as u8)
        });
        let exhaust_after_s = self.optional_number(&p, "exhaust_after_s", EXHAUST_AFTER);
        let timeout_ms = self.optional_integer(&p, "timeout_ms", TIMEOUT_MS);
        let retries = self.optional_integer(&p, "retries", RETRIES);
        let points = self.points(&p);
        Ok(Some(PeripheralsConfig {
            link: link.ok_or(())?.0,
            unit: unit.ok_or(())?,
            exhaust_after_s: exhaust_after_s?.unwrap_or(0.0),
            timeout_ms: timeout_ms?.unwrap_or(DEFAULT_TIMEOUT_MS),
            retries: retries?.unwrap_or(DEFAULT_RETRIES),
            points: points.ok_or(())?,
        }))
    }

    fn optional_integer(&mut self, t: &TableAt<'_>, key: &str, bounds: Bounds) -> Result<Option<u32>, ()> {
        if t.table.get(key).is_none() {
            return Ok(None);
        }
        self.integer(t, key, bounds).map(Some).ok_or(())
    }

    fn points(&mut self, p: &TableAt<'_>) -> Option<BTreeMap<String, Point>> {
        let all = self.table(p, "points")?;
        if all.table.is_empty() {
            let msg = "no points (at least one NAME = { kind = ..., address = ... } is needed)".to_string();
            self.problem(all.line, all.path.clone(), msg);
            return None;
        }
        let mut out = BTreeMap::new();
        let mut ok = true;
        // (kind, address) -> (name) of the points read so far, to catch two names for one point.
        let mut taken: BTreeMap<(PointKind, u16), String> = BTreeMap::new();
        for (name, _) in all.table.iter() {
            let (key, item) = all.table.get_key_value(name).expect("iterated key exists");
            let line = self.line_of_entry(key, item, all.line);
            let path = all.full_key(name);
            if name.is_empty() || !name.chars().all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_') {
                let msg = "a point name may only contain letters, digits, '-' and '_'".to_string();
                self.problem(line, path.clone(), msg);
                ok = false;
            }
            match self.as_table(item, line, path.clone()).and_then(|pt| self.point(&pt)) {
                Some(point) => {
                    if let Some(other) = taken.get(&(point.kind, point.address)) {
                        let msg = format!("{} {} is also the point \"{other}\"", point.kind, point.address);
                        self.problem(line, format!("{path}.address"), msg);
                        ok = false;
                    } else {
                        taken.insert((point.kind, point.address), name.to_string());
                    }
                    out.insert(name.to_string(), point);
                }
                None => ok = false,
            }
        }
        ok.then_some(out)
    }

    fn point(&mut self, pt: &TableAt<'_>) -> Option<Point> {
        self.unknown_keys(pt, POINT_KEYS);
        let kind = self.choice(
            pt,
            "kind",
            &[
                ("coil", PointKind::Coil),
                ("discrete_input", PointKind::DiscreteInput),
                ("input_register", PointKind::InputRegister),
                ("holding_register", PointKind::HoldingRegister),
            ],
        );
        let address = self.integer(pt, "address", ADDRESS).map(|a| a as u16);
        let mut ok = true;
        let mut only_for = |r: &mut Self, key: &str, allowed: bool, which: &str| -> bool {
            match r.entry(pt, key, true) {
                Some((_, line)) if !allowed => {
                    let kind_name = kind.map_or("?", PointKind::name);
                    r.problem(
                        line,
                        pt.full_key(key),
                        format!("only {which} points take {key} (this one is a {kind_name})"),
                    );
                    ok = false;
                    false
                }
                Some(_) => true,
                None => false,
            }
        };
        let register = kind.is_some_and(|k| !k.is_bit());
        let registers = "input_register and holding_register";
        let has_scale = only_for(self, "scale", register || kind.is_none(), registers);
        let has_min = only_for(self, "min", register || kind.is_none(), registers);
        let has_max = only_for(self, "max", register || kind.is_none(), registers);
        let has_required =
            only_for(self, "required", kind.is_none_or(|k| k == PointKind::DiscreteInput), "discrete_input");
        let scale = if has_scale { self.optional_number(pt, "scale", ANY).ok()? } else { None };
        if let Some(s) = scale {
            if s == 0.0 {
                let line = self.entry(pt, "scale", true).map_or(pt.line, |(_, l)| l);
                self.problem(line, pt.full_key("scale"), "0 is not a scale (every reading would be 0)".into());
                ok = false;
            }
        }
        let min = if has_min { self.optional_number(pt, "min", ANY).ok()? } else { None };
        let max = if has_max { self.optional_number(pt, "max", ANY).ok()? } else { None };
        if let (Some(lo), Some(hi)) = (min, max) {
            if lo >= hi {
                let line = self.entry(pt, "min", true).map_or(pt.line, |(_, l)| l);
                self.problem(line, pt.full_key("min"), format!("{} must be below max {}", fmt_num(lo), fmt_num(hi)));
                ok = false;
            }
        }
        let required = match (has_required, self.entry(pt, "required", true)) {
            (true, Some((item, line))) => Some(self.boolean_value(item, line, pt.full_key("required"))?),
            _ => None,
        };
        if !ok {
            return None;
        }
        Some(Point { kind: kind?, address: address?, scale, min, max, required })
    }
}
