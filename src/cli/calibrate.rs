//! `edgelit calibrate`: the power × speed test grid as a G-code program (and optionally an SVG);
//! with `--port`, the grid is then streamed with the job runner. On `--port mock` (the embedded
//! simulated engraver) every cell's energy per mm and whether the mock's material model cut through
//! are reported, and the burned plate is drawn into `burn.png` next to the program.

use super::Outcome;
use edgelit::calibrate::cut_model::{write_burn_png, CutModel, DEFAULT_LASER_WATTS};
use edgelit::calibrate::{
    build_grid, calibration_program, grid_run, parse_range, CalibrationMode, GridOptions, GridRun,
};
use edgelit::device::job::{default_journal_path, JobOutcome, ProgressStyle, RunOptions};
use edgelit::device::link::LinkSpec;
use edgelit::error::{Error, Result};
use edgelit::gcode::JobSettings;
use edgelit::output::write_atomic;
use edgelit::profile::Profile;
use std::fmt::Write as _;
use std::io::Write;
use std::path::PathBuf;

/// Arguments of `edgelit calibrate`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Machine profile: a name or a `.toml` path.
    #[arg(long, value_name = "NAME|PATH", default_value = edgelit::profile::DEFAULT_PROFILE)]
    pub profile: String,
    /// Material of the profile whose passes and air assist apply (and whose values centre the grid).
    #[arg(long, value_name = "NAME", default_value = edgelit::profile::DEFAULT_MATERIAL)]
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
    /// After writing the files, stream the grid to this controller: a serial device path,
    /// tcp://HOST:PORT, or mock (the in-process simulated engraver: per-cell energy and cut-through).
    #[arg(long, value_name = "PATH|tcp://HOST:PORT|mock")]
    pub port: Option<String>,
    /// Stream to a real port without asking (without a terminal and without --yes, only the files are written).
    #[arg(long)]
    pub yes: bool,
    /// The simulated engraver's laser power at full S, watts (its material model only).
    #[arg(long, value_name = "W", default_value_t = DEFAULT_LASER_WATTS)]
    pub laser_watts: f64,
    /// Print the report as one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Runs `calibrate`.
pub fn run(args: Args) -> Result<Outcome> {
    let profile = Profile::load(&args.profile, args.profile_dir.as_deref())?;
    let spec = args.port.as_deref().map(LinkSpec::parse).transpose()?;
    if !(args.laser_watts.is_finite() && args.laser_watts > 0.0) {
        return Err(Error::input(format!("--laser-watts must be above 0, got {}", args.laser_watts)));
    }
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
    let mut json = serde_json::json!({
        "cells": grid.cells.len(),
        "power_pct": grid.power_pct,
        "speed_mm_min": grid.speed_mm_min,
        "bounds_mm": grid.bounds_mm,
        "est_seconds": estimate.seconds,
        "lines": lines.len(),
        "output": args.output.display().to_string(),
    });
    let mut human = format!(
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
    let (Some(spec), Some(port)) = (spec, args.port.as_deref()) else {
        return Ok(Outcome::ok(json, human));
    };

    // The same rule as `run`: a real laser fires only after a yes (the mock burns nothing).
    if spec != LinkSpec::Mock {
        if let Some(why) = super::run::refusal_to_stream(args.yes, &human, port)? {
            let _ = write!(
                human,
                "\nnot streamed: {why}; the grid is ready (edgelit send {} --port {port})",
                args.output.display()
            );
            json["streamed"] = false.into();
            return Ok(Outcome::ok(json, human));
        }
    }
    let text: String = lines.iter().map(|l| format!("{l}\n")).collect();
    super::send::check_before_open(&args.output.display().to_string(), &text, &profile)?;
    let journal = default_journal_path(&args.output);
    let job_options = RunOptions {
        journal: Some(journal),
        job_label: args.output.display().to_string(),
        progress: ProgressStyle::auto(),
        welcome_timeout: edgelit::device::job::welcome_timeout(&profile),
        ..RunOptions::default()
    };
    let report = super::send::run_with_operator_controls(&text, &profile, &spec, job_options)
        .map_err(|e| e.context(args.output.display()))?;
    let completed = report.outcome == JobOutcome::Completed;
    let mut run_json = serde_json::to_value(&report).expect("report serialises");
    let _ = write!(
        human,
        "\nstreamed to {port}: {} ({}/{} lines, {:.1} s){}",
        if completed { "completed" } else { "NOT completed" },
        report.lines_acked,
        report.lines_total,
        report.seconds,
        report.reason.as_ref().map(|r| format!("\nreason: {r}")).unwrap_or_default()
    );
    if let Some(mock) = &report.mock {
        let material = profile.material(&args.material)?;
        let model = CutModel::for_machine(&profile, material.thickness_mm, args.laser_watts);
        let result = grid_run(&grid, &mock.burns, &model);
        let burn_png = args.output.with_file_name("burn.png");
        write_burn_png(&burn_png, &mock.burns, &profile, &model)?;
        run_json["cells"] = serde_json::to_value(&result.cells).expect("cells serialise");
        run_json["label_burned_mm"] = result.label_burned_mm.into();
        run_json["label_moves"] = result.label_moves.into();
        run_json["motion_seconds"] = mock.summary.motion_seconds.into();
        run_json["mock"] = serde_json::to_value(&mock.summary).expect("summary serialises");
        run_json["model"] = serde_json::json!({
            "laser_watts": model.laser_watts,
            "s_max": model.s_max,
            "thickness_mm": model.thickness_mm,
            "mark_j_per_mm": model.mark_j_per_mm,
            "cut_j_per_mm_per_mm": model.cut_j_per_mm_per_mm,
            "cut_through_j_per_mm": model.cut_through_j_per_mm(),
        });
        run_json["burn_png"] = burn_png.display().to_string().into();
        human.push('\n');
        human.push_str(&cell_table(&grid.power_pct, &grid.speed_mm_min, &result, &model));
        let _ = write!(human, "\nsimulated plate: {}", burn_png.display());
    }
    json["streamed"] = true.into();
    json["run"] = run_json;
    Ok(Outcome { json, human, exit_code: if completed { 0 } else { 3 } })
}

/// The power × speed table of a mock run: energy per mm in each cell, `*` where it cut through.
fn cell_table(power: &[f64], speed: &[f64], run: &GridRun, model: &CutModel) -> String {
    let mut t = format!(
        "energy per mm (J/mm) on the simulated engraver, * = cut through ({} W laser, {} mm plate: {:.2} J/mm cuts)\n",
        edgelit::profile::fmt_num(model.laser_watts),
        edgelit::profile::fmt_num(model.thickness_mm),
        model.cut_through_j_per_mm()
    );
    let _ = write!(t, "{:>14}", "mm/min \\ %");
    for p in power {
        let _ = write!(t, " {:>9}", edgelit::calibrate::label_number(*p));
    }
    for (r, s) in speed.iter().enumerate() {
        let _ = write!(t, "\n{:>14}", edgelit::calibrate::label_number(*s));
        for c in 0..power.len() {
            let cell = &run.cells[r * power.len() + c];
            let mark = if cell.cut_through { "*" } else { " " };
            let _ = write!(t, " {:>8.2}{mark}", cell.energy_j_per_mm);
        }
    }
    let _ = write!(t, "\nlabels: {:.0} mm in {} moves (not counted in any cell)", run.label_burned_mm, run.label_moves);
    t
}
