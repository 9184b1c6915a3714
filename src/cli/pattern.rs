//! `edgelit pattern IN -o OUT.svg`: the plate pattern (engrave + cut) of a quad OBJ or a scan, and
//! its lit-lamp preview.

use super::mesh_args::MeshInputArgs;
use super::Outcome;
use edgelit::error::{Error, Result};
use edgelit::pattern::{load_svg_with, save_svg, SvgReadOptions};
use edgelit::pipeline::flags::PatternFlags;
use edgelit::pipeline::{pattern_from_file_fused, FuseMode};
use edgelit::preview::{save_lamp_png, LampOptions};
use std::path::PathBuf;
use std::time::Instant;

/// Arguments of `edgelit pattern`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// A quad OBJ (from `edgelit quad`), a scan (STL, or an OBJ of triangles: repair and quad
    /// run first), or a pattern SVG (re-written and previewed as it is).
    pub input: PathBuf,
    /// The pattern SVG to write.
    #[arg(short, long, value_name = "OUT.svg")]
    pub output: PathBuf,
    #[command(flatten)]
    pub pattern: PatternFlags,
    /// For an SVG input: largest distance (mm) between a curve and its flattened segments.
    #[arg(long, value_name = "MM", default_value_t = edgelit::svg_read::DEFAULT_TOLERANCE_MM)]
    pub tolerance: f64,
    /// Also write the lit-lamp preview PNG here.
    #[arg(long, value_name = "PREVIEW.png")]
    pub png: Option<PathBuf>,
    #[command(flatten)]
    pub mesh: MeshInputArgs,
    /// Fuse a scan's overlapping passes, holes and floaters into one surface first: auto (when
    /// the scan needs it), on, off.
    #[arg(long, value_enum, default_value = "auto")]
    pub fuse: FuseMode,
    /// Print the report as one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Runs `pattern`.
pub fn run(args: Args) -> Result<Outcome> {
    let start = Instant::now();
    if !args.output.extension().is_some_and(|e| e.eq_ignore_ascii_case("svg")) {
        return Err(Error::input(format!(
            "{}: pattern writes SVG; give an output name ending in .svg",
            args.output.display()
        )));
    }
    let options = args.pattern.options()?;
    let load = args.mesh.load_options()?;
    let is_svg = args.input.extension().is_some_and(|e| e.eq_ignore_ascii_case("svg"));
    if is_svg {
        // A pattern edited by hand: written back unchanged (normalised) and previewed.
        let svg = load_svg_with(&args.input, &SvgReadOptions { tolerance_mm: args.tolerance })?;
        let plate = svg.size_mm.unwrap_or(options.plate_mm);
        save_svg(&args.output, &svg.pattern, plate)?;
        if let Some(png) = &args.png {
            save_lamp_png(png, &svg.pattern, plate, None, &LampOptions::default())?;
        }
        let p = &svg.pattern;
        let engrave_mm: f64 = p.engrave.iter().map(|l| l.length()).sum();
        let cut_mm: f64 = p.cut.iter().map(|l| l.length()).sum();
        let json = serde_json::json!({
            "input_kind": "svg",
            "view": serde_json::Value::Null,
            "quads_in": 0,
            "engrave_segments": p.engrave.iter().map(|l| l.segments().count()).sum::<usize>(),
            "engrave_mm": engrave_mm,
            "hidden_removed_mm": 0.0,
            "cut_contours": p.cut.len(),
            "cut_mm": cut_mm,
            "plate_mm": plate,
            "scale": serde_json::Value::Null,
            "bounds_mm": p.bounds(),
            "dropped_pieces": 0,
            "seconds": start.elapsed().as_secs_f64(),
        });
        let human = format!(
            "{} -> {}: pattern SVG re-written: engrave {engrave_mm:.1} mm, cut {cut_mm:.1} mm on a {}x{} mm plate",
            args.input.display(),
            args.output.display(),
            plate[0],
            plate[1]
        );
        return Ok(Outcome::ok(json, human));
    }
    let (pattern, report, fuse) = pattern_from_file_fused(&args.input, &load, &options, args.fuse)?;
    let quality = edgelit::plate_quality::plate_quality(
        &pattern,
        report.tab_mm,
        options.outline.offset_mm,
        options.outline.kerf_mm,
    );
    save_svg(&args.output, &pattern, options.plate_mm)?;
    if let Some(png) = &args.png {
        save_lamp_png(png, &pattern, options.plate_mm, report.tab_mm, &LampOptions::default())?;
    }
    let seconds = start.elapsed().as_secs_f64();
    let mut json = serde_json::to_value(&report).expect("report serialises");
    json["seconds"] = seconds.into();
    json["stage_seconds"] = report.seconds.into();
    json["plate_quality"] = serde_json::to_value(&quality).expect("report serialises");
    json["fuse"] = serde_json::to_value(&fuse).expect("report serialises");
    let r = &report;
    let mut human = format!(
        "{} -> {}: view az {:.0} el {:.0} roll {:.0} ({}), {} quads, {} edges\n\
         engrave {} segments, {:.1} mm ({:.1} mm hidden removed); cut {} contour, {:.1} mm; \
         scale {:.4} on a {}x{} mm plate, bounds [{:.1}, {:.1}, {:.1}, {:.1}]; {} piece(s) dropped, {} bridge(s) ({:.2} s)",
        args.input.display(),
        args.output.display(),
        r.view[0],
        r.view[1],
        r.view[2],
        r.projection,
        r.quads_in,
        r.edges,
        r.engrave_segments,
        r.engrave_mm,
        r.hidden_removed_mm,
        r.cut_contours,
        r.cut_mm,
        r.scale,
        r.plate_mm[0],
        r.plate_mm[1],
        r.bounds_mm[0],
        r.bounds_mm[1],
        r.bounds_mm[2],
        r.bounds_mm[3],
        r.dropped_pieces,
        r.bridges,
        seconds,
    );
    human.push_str(&super::fuse::quality_lines(&quality, fuse.as_ref()));
    Ok(Outcome::ok(json, human))
}
