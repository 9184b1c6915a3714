//! `edgelit calibrate`: the power × speed test grid as a G-code program (and optionally an SVG).

use super::Outcome;
use crate::calibrate::{build_grid, calibration_program, parse_range, CalibrationMode, GridOptions};
use crate::error::{Error, Result};
use crate::gcode::JobSettings;
use crate::output::write_atomic;
use crate::profile::Profile;
use std::io::Write;
use std::path::PathBuf;

/// Arguments of `edgelit calibrate`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Machine profile: a name or a `.toml` path.
    #[arg(long, value_name = "NAME|PATH", default_value = crate::profile::DEFAULT_PROFILE)]
    pub profile: String,
    /// Material of the profile whose passes and air assist apply (and whose values centre the grid).
    #[arg(long, value_name = "NAME", default_value = crate::profile::DEFAULT_MATERIAL)]
    pub material: String,
    /// Look for profiles in this folder first.
    #[arg(long, value_name = "DIR")]
    pub profile_dir: Option<PathBuf>,
    /// Power values, percent: FROM:TO:STEPS (inclusive; `20:100:5` is 20, 40, 60, 80, 100).
    #[arg(long, value_name = "FROM:TO:STEPS")]
    pub power: Option<String>,
    /// Speed values, mm/min: FROM:TO:STEPS.
    #[arg(long, value_name = "FROM:TO:STEPS")]
    pub speed: Option<String>,
    /// Cell size, mm.
    #[arg(long, value_name = "MM")]
    pub cell: Option<f64>,
    /// Filled squares of hatch lines (engrave) or short cut lines (cut).
    #[arg(long, value_enum, default_value_t = CalibrationMode::Engrave)]
    pub mode: CalibrationMode,
    /// The G-code file to write.
    #[arg(short = 'o', long = "output", value_name = "OUT")]
    pub output: PathBuf,
    /// Also write the grid as an SVG (mm).
    #[arg(long, value_name = "SVG")]
    pub svg: Option<PathBuf>,
    /// Print the report as one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Runs `calibrate`.
pub fn run(args: Args) -> Result<Outcome> {
    let profile = Profile::load(&args.profile, args.profile_dir.as_deref())?;
    let mut opts = GridOptions::around(&profile, &args.material, args.mode)?;
    if let Some(p) = &args.power {
        opts.power_pct = parse_range(p).map_err(|e| e.context("--power"))?;
    }
    if let Some(s) = &args.speed {
        opts.speed_mm_min = parse_range(s).map_err(|e| e.context("--speed"))?;
    }
    if let Some(c) = args.cell {
        if !c.is_finite() || c <= 0.0 {
            return Err(Error::input(format!("--cell must be a size above 0 mm, got {c}")));
        }
        opts.cell_mm = c;
    }
    let grid = build_grid(&profile, &args.material, &opts)?;
    let settings = JobSettings::from_profile(&profile, &args.material)?;
    let source = format!("calibration grid ({:?}) for {} / {}", args.mode, profile.name, args.material);
    let (lines, estimate) = calibration_program(&grid, &settings, &source)?;
    write_atomic(&args.output, |w| {
        for l in &lines {
            w.write_all(l.as_bytes())?;
            w.write_all(b"\n")?;
        }
        Ok(())
    })?;
    if let Some(svg) = &args.svg {
        grid.write_svg(svg)?;
    }
    let json = serde_json::json!({
        "cells": grid.cells.len(),
        "power_pct": grid.power_pct,
        "speed_mm_min": grid.speed_mm_min,
        "bounds_mm": grid.bounds_mm,
        "est_seconds": estimate.seconds,
        "lines": lines.len(),
        "output": args.output.display().to_string(),
    });
    let human = format!(
        "{}: {} cells ({} powers × {} speeds) for {} / {}, {} lines, about {:.0} s; bounds {:.1},{:.1} to {:.1},{:.1} mm",
        args.output.display(),
        grid.cells.len(),
        grid.power_pct.len(),
        grid.speed_mm_min.len(),
        profile.name,
        args.material,
        lines.len(),
        estimate.seconds,
        grid.bounds_mm[0],
        grid.bounds_mm[1],
        grid.bounds_mm[2],
        grid.bounds_mm[3],
    );
    Ok(Outcome::ok(json, human))
}
