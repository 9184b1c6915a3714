//! `edgelit gcode IN -o OUT.gcode`: plan a plate pattern and write the GRBL laser job.

use super::Outcome;
use edgelit::error::Result;
use edgelit::gcode::{build_job, GcodeOptions, JobSettings};
use edgelit::output::write_atomic;
use edgelit::pattern::{load_svg_with, SvgReadOptions};
use edgelit::plan::PlanOptions;
use std::io::Write;
use std::path::PathBuf;

/// Arguments of `edgelit gcode`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The pattern: an SVG with groups id="engrave" / id="cut" (or blue / red strokes), or a quad
    /// OBJ / scan STL (the pattern stage then runs first with its defaults).
    pub input: PathBuf,
    /// The G-code file to write.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Machine profile: a built-in name or a profile file.
    #[arg(long, value_name = "NAME|PATH")]
    pub profile: Option<String>,
    /// Material of the profile (power, speed, passes, air assist).
    #[arg(long, value_name = "NAME")]
    pub material: Option<String>,
    /// Look for profiles in this folder first.
    #[arg(long, value_name = "DIR")]
    pub profile_dir: Option<PathBuf>,
    /// Time budget of the stroke-order improvement in ms (deterministic for a given input; 0 = nearest neighbour only).
    #[arg(long, value_name = "MS", default_value_t = edgelit::plan::DEFAULT_BUDGET_MS,
          value_parser = super::limits::count::<u64, { super::limits::PLAN_BUDGET_MS }>)]
    pub plan_budget_ms: u64,
    /// Largest distance (mm on the plate) between a curve of an SVG input and the straight
    /// segments it is flattened into.
    #[arg(long, value_name = "MM", default_value_t = edgelit::svg_read::DEFAULT_TOLERANCE_MM)]
    pub tolerance: f64,
    /// Print the report as one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Runs `gcode`.
pub fn run(args: Args) -> Result<Outcome> {
    let settings = JobSettings::load(args.profile.as_deref(), args.material.as_deref(), args.profile_dir.as_deref())?;
    let ext = args.input.extension().map(|e| e.to_string_lossy().to_ascii_lowercase()).unwrap_or_default();
    let (pattern, plate_height) = if ext == "obj" || ext == "stl" {
        // A quad OBJ or a scan: run the pattern stage with its defaults first.
        let options = edgelit::view::PatternOptions::default();
        let load = edgelit::mesh::load::LoadOptions::default();
        let (pattern, _) = edgelit::pipeline::pattern_from_file(&args.input, &load, &options)?;
        (pattern, Some(options.plate_mm[1]))
    } else {
        let svg = load_svg_with(&args.input, &SvgReadOptions { tolerance_mm: args.tolerance })?;
        let plate_height = svg.size_mm.map(|s| s[1]).or_else(|| svg.pattern.bounds().map(|b| b[3]));
        (svg.pattern, plate_height)
    };
    let options = GcodeOptions {
        source: args.input.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default(),
        plan: PlanOptions { budget_ms: args.plan_budget_ms, ..PlanOptions::default() },
        plate_height_mm: plate_height,
    };
    let job = build_job(&pattern, &settings, &options).map_err(|e| e.context(args.input.display()))?;
    let text = job.text();
    write_atomic(&args.output, |w| w.write_all(text.as_bytes()))?;
    let r = &job.report;
    let human = format!(
        "{} -> {}: {} segments in, {} strokes (lower bound {}), {} lines\n\
         engrave {:.1} mm, cut {:.1} mm, travel {:.1} mm (engrave travel {:.1} mm, nearest neighbour alone {:.1} mm)\n\
         estimate {:.1} s (length/feed {:.1} s); planned in {:.3} s",
        args.input.display(),
        args.output.display(),
        r.segments_in,
        r.strokes,
        r.strokes_lower_bound,
        r.lines,
        r.engrave_mm,
        r.cut_mm,
        r.travel_mm,
        r.engrave_travel_mm,
        r.engrave_travel_nn_mm,
        r.est_seconds,
        r.naive_seconds,
        r.seconds,
    );
    Ok(Outcome::ok(serde_json::to_value(r).expect("report serialises"), human))
}
