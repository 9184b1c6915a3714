//! The technician's calibration grid on the page: built with `edgelit calibrate`'s library
//! calls and rules ([`GridOptions::around`], [`build_grid`], [`calibration_program`], the same
//! `--power`/`--speed`/`--cell` checks and messages), written to `DATA/calibration/ID/`
//! (`grid.gcode`, `grid.svg`), streamed as an ordinary job through [`super::jobs`] (so the
//! runner's pre-flight, interlocks and one-job-per-machine rule apply), and, once a run on
//! `mock` has ended, its per-cell table from the mock's burn log ([`grid_run`]).

use crate::calibrate::cut_model::{CutModel, DEFAULT_LASER_WATTS};
use crate::calibrate::{build_grid, calibration_program, grid_run, parse_range, CalibrationGrid, CalibrationMode};
use crate::calibrate::{GridOptions, GridRun};
use crate::error::{Error, Result};
use crate::gcode::JobSettings;
use crate::output::write_atomic;
use crate::profile::Profile;
use serde_json::{json, Map, Value};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

/// One built grid, and the job that streams it (if any).
pub struct Calibration {
    /// Its id (also its folder name).
    pub id: String,
    /// `DATA/calibration/ID`.
    pub dir: PathBuf,
    /// The grid.
    pub grid: CalibrationGrid,
    /// The profile it was built for.
    pub profile: Profile,
    /// The profile's material whose passes and air assist apply.
    pub material: String,
    /// The program text.
    pub text: String,
    /// Program lines.
    pub lines: usize,
    /// The planner's estimate (s).
    pub est_seconds: f64,
    /// The simulated engraver's laser at full S (its material model only), W.
    pub laser_watts: f64,
    job: Mutex<Option<u64>>,
    table: Mutex<Option<Value>>,
}

/// The grids of this server.
pub struct Calibrations {
    root: PathBuf,
    list: Mutex<Vec<Arc<Calibration>>>,
}

/// The keys `POST /api/calibration` takes (`edgelit calibrate`'s flags, `-` as `_`).
pub const KEYS: &[&str] = &["profile", "material", "mode", "power", "speed", "cell", "port", "laser_watts"];

/// A text value of `body`, or `None`; a number is taken as its text.
fn text(body: &Map<String, Value>, key: &str) -> Result<Option<String>> {
    match body.get(key) {
        None | Some(Value::Null) => Ok(None),
        Some(Value::String(s)) if s.trim().is_empty() => Ok(None),
        Some(Value::String(s)) => Ok(Some(s.trim().to_string())),
        Some(Value::Number(n)) => Ok(Some(n.to_string())),
        Some(_) => Err(Error::input(format!("calibration: \"{key}\": expected a string or a number"))),
    }
}

/// A number value of `body` (a string holding a number is fine), or `None`.
fn number(body: &Map<String, Value>, key: &str) -> Result<Option<f64>> {
    let Some(t) = text(body, key)? else { return Ok(None) };
    let flag = key.replace('_', "-");
    t.parse::<f64>().map(Some).map_err(|_| Error::input(format!("--{flag} {t:?}: expected a number")))
}

impl Calibrations {
    /// Grids go under `root` (`DATA/calibration`).
    pub fn new(root: PathBuf) -> Calibrations {
        Calibrations { root, list: Mutex::new(Vec::new()) }
    }

    /// Builds the grid that `body` asks for on `profile` (already loaded from the page's
    /// folder), writes its program and SVG, and keeps it. Bad values get `edgelit calibrate`'s
    /// messages (input errors).
    pub fn build(&self, profile: Profile, body: &Map<String, Value>) -> Result<Arc<Calibration>> {
        if let Some(k) = body.keys().find(|k| !KEYS.contains(&k.as_str())) {
            return Err(Error::input(format!("calibration: unknown key {k:?} (expected one of {})", KEYS.join(", "))));
        }
        let material = text(body, "material")?.unwrap_or_else(|| crate::profile::DEFAULT_MATERIAL.to_string());
        let mode = match text(body, "mode")?.as_deref() {
            None | Some("engrave") => CalibrationMode::Engrave,
            Some("cut") => CalibrationMode::Cut,
            Some(other) => return Err(Error::input(format!("--mode {other:?}: expected engrave or cut"))),
        };
        let laser_watts = number(body, "laser_watts")?.unwrap_or(DEFAULT_LASER_WATTS);
        if !(laser_watts.is_finite() && laser_watts > 0.0) {
            return Err(Error::input(format!("--laser-watts must be above 0, got {laser_watts}")));
        }
        let mut opts = GridOptions::around(&profile, &material, mode)?;
        if let Some(p) = text(body, "power")? {
            opts.power_pct = parse_range(&p).map_err(|e| e.context("--power"))?;
        }
        if let Some(s) = text(body, "speed")? {
            opts.speed_mm_min = parse_range(&s).map_err(|e| e.context("--speed"))?;
        }
        if let Some(c) = number(body, "cell")? {
            if !c.is_finite() || c <= 0.0 {
                return Err(Error::input(format!("--cell must be a size above 0 mm, got {c}")));
            }
            opts.cell_mm = c;
        }
        let grid = build_grid(&profile, &material, &opts)?;
        let settings = JobSettings::from_profile(&profile, &material)?;
        let source = format!("calibration grid ({mode:?}) for {} / {material}", profile.name);
        let (lines, estimate) = calibration_program(&grid, &settings, &source)?;
        let text: String = lines.iter().map(|l| format!("{l}\n")).collect();

        let stamp = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap_or_default();
        let mut n = 0;
        let (id, dir) = loop {
            let id = format!("{:x}{n}", stamp.as_millis());
            let dir = self.root.join(&id);
            match std::fs::create_dir_all(&self.root).and_then(|_| std::fs::create_dir(&dir)) {
                Ok(()) => break (id, dir),
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => n += 1,
                Err(e) => return Err(Error::other(format!("{}: cannot create: {e}", dir.display()))),
            }
        };
        write_atomic(&dir.join("grid.gcode"), |w| w.write_all(text.as_bytes()))?;
        grid.write_svg(&dir.join("grid.svg"))?;
        let c = Arc::new(Calibration {
            id,
            dir,
            grid,
            profile,
            material,
            lines: lines.len(),
            text,
            est_seconds: estimate.seconds,
            laser_watts,
            job: Mutex::new(None),
            table: Mutex::new(None),
        });
        self.list.lock().expect("calibration lock").push(c.clone());
        Ok(c)
    }

    /// The grid `id`.
    pub fn get(&self, id: &str) -> Option<Arc<Calibration>> {
        self.list.lock().expect("calibration lock").iter().find(|c| c.id == id).cloned()
    }
}

impl Calibration {
    /// The program file.
    pub fn gcode_path(&self) -> PathBuf {
        self.dir.join("grid.gcode")
    }

    /// The grid's SVG (mm, the work area).
    pub fn svg_path(&self) -> PathBuf {
        self.dir.join("grid.svg")
    }

    /// Where the mock's burn log goes.
    pub fn burn_log(&self) -> PathBuf {
        self.dir.join("burns.jsonl")
    }

    /// The journal of its job.
    pub fn journal(&self) -> PathBuf {
        self.dir.join("journal.json")
    }

    /// Records the job streaming this grid.
    pub fn set_job(&self, job: u64) {
        *self.job.lock().expect("calibration lock") = Some(job);
        *self.table.lock().expect("calibration lock") = None;
    }

    /// The job streaming this grid, if one was started.
    pub fn job(&self) -> Option<u64> {
        *self.job.lock().expect("calibration lock")
    }

    /// What the grid is (as `edgelit calibrate --json` before streaming).
    pub fn summary(&self) -> Value {
        json!({
            "id": self.id,
            "profile": self.profile.name,
            "material": self.material,
            "mode": self.grid.mode,
            "cells": self.grid.cells.len(),
            "power_pct": self.grid.power_pct,
            "speed_mm_min": self.grid.speed_mm_min,
            "bounds_mm": self.grid.bounds_mm,
            "est_seconds": self.est_seconds,
            "lines": self.lines,
            "output": self.gcode_path().display().to_string(),
            "job": self.job(),
        })
    }

    /// The per-cell table of a run on the mock that has ended, from its burn log (computed once
    /// per job): `{"cells": [CellRun...], "label_burned_mm", "label_moves", "model"}`, the
    /// same figures as `edgelit calibrate --port mock --json`'s `run`.
    pub fn table(&self) -> Result<Value> {
        if let Some(t) = self.table.lock().expect("calibration lock").as_ref() {
            return Ok(t.clone());
        }
        let burns = read_burn_log(&self.burn_log())?;
        let thickness = self.profile.material(&self.material)?.thickness_mm;
        let model = CutModel::for_machine(&self.profile, thickness, self.laser_watts);
        let run: GridRun = grid_run(&self.grid, &burns, &model);
        let table = json!({
            "cells": run.cells,
            "label_burned_mm": run.label_burned_mm,
            "label_moves": run.label_moves,
            "power_pct": self.grid.power_pct,
            "speed_mm_min": self.grid.speed_mm_min,
            "model": {
                "laser_watts": model.laser_watts,
                "s_max": model.s_max,
                "thickness_mm": model.thickness_mm,
                "cut_through_j_per_mm": model.cut_through_j_per_mm(),
            },
        });
        *self.table.lock().expect("calibration lock") = Some(table.clone());
        Ok(table)
    }
}

/// The mock's burn log (JSON lines); a line that does not parse is an error naming the file and
/// line.
fn read_burn_log(path: &Path) -> Result<Vec<mock_device::BurnRecord>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::other(format!("{}: {e}", path.display())))?;
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| {
            serde_json::from_str(l).map_err(|e| Error::other(format!("{}: line {}: {e}", path.display(), i + 1)))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn body(v: Value) -> Map<String, Value> {
        v.as_object().unwrap().clone()
    }

    #[test]
    fn a_grid_is_built_with_calibrates_rules_and_messages() {
        let dir = tempfile::tempdir().unwrap();
        let store = Calibrations::new(dir.path().join("calibration"));
        let profile = Profile::load(crate::profile::DEFAULT_PROFILE, None).unwrap();
        let c = store.build(profile.clone(), &body(json!({"power": "20:100:3", "speed": "600:1800:2"}))).unwrap();
        assert_eq!(c.grid.power_pct, vec![20.0, 60.0, 100.0]);
        assert_eq!(c.grid.speed_mm_min, vec![600.0, 1800.0]);
        assert_eq!(c.summary()["cells"], 6);
        assert!(std::fs::read_to_string(c.gcode_path()).unwrap().lines().count() == c.lines);
        assert!(std::fs::read_to_string(c.svg_path()).unwrap().contains("<svg"));
        assert!(store.get(&c.id).is_some());

        let e = store.build(profile.clone(), &body(json!({"power": "20:100"}))).err().unwrap();
        let cli = parse_range("20:100").unwrap_err().context("--power");
        assert_eq!(e.message, cli.message);
        assert_eq!(e.exit_code(), 2);
        let e = store.build(profile.clone(), &body(json!({"mode": "etch"}))).err().unwrap();
        assert!(e.message.contains("expected engrave or cut"), "{e}");
        let e = store.build(profile.clone(), &body(json!({"cell": -2}))).err().unwrap();
        assert!(e.message.contains("--cell must be a size above 0 mm"), "{e}");
        let e = store.build(profile, &body(json!({"colour": "red"}))).err().unwrap();
        assert!(e.message.contains("unknown key \"colour\""), "{e}");
    }
}
