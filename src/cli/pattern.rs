//! `edgelit pattern IN -o OUT.svg`: the plate pattern (engrave + cut) of a quad OBJ or a scan, and
//! its lit-lamp preview.

use super::mesh_args::MeshInputArgs;
use super::quad::parse_axis;
use super::Outcome;
use crate::error::{Error, Result};
use crate::mesh::quad::AxisChoice;
use crate::pattern::{load_svg_with, save_svg, SvgReadOptions};
use crate::preview::{save_lamp_png, LampOptions};
use crate::view::lines::{LineSet, LinesOptions, Style};
use crate::view::orient::parse_view;
use crate::view::outline::OutlineOptions;
use crate::view::project::{HiddenMode, HiddenOptions, Projection};
use crate::view::{pattern_from_file_fused, FuseMode, PatternOptions};
use std::path::PathBuf;
use std::time::Instant;

/// `--projection`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ProjectionArg {
    /// Orthographic (parallel) projection.
    Ortho,
    /// Perspective projection (see --fov).
    Persp,
}

/// `--hidden`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum HiddenArg {
    /// Remove the lines the surface hides.
    Remove,
    /// Keep every line (see-through wireframe).
    Keep,
}

/// The view, hidden-line, outline and plate options, shared by `pattern`, `gcode` and `run`.
#[derive(Debug, Clone, clap::Args)]
pub struct PatternArgs {
    /// View: auto (the subject's front), front, three-quarter-left, three-quarter-right, left, right,
    /// back, top, bottom (relative to the subject), or AZ,EL in degrees on the file's axes.
    #[arg(long, default_value = "auto", allow_hyphen_values = true)]
    pub view: String,
    /// Turn the picture counter-clockwise on the plate by this many degrees.
    #[arg(long, value_name = "DEG", default_value_t = 0.0, allow_hyphen_values = true)]
    pub roll: f64,
    /// Guide axis, vertical on the plate (and the quad stage's axis for a scan): auto, x, y, z, -y, or X,Y,Z.
    #[arg(long, value_name = "AXIS", default_value = "auto", allow_hyphen_values = true)]
    pub axis: String,
    /// Projection.
    #[arg(long, value_enum, default_value = "ortho")]
    pub projection: ProjectionArg,
    /// Field of view of the perspective projection (degrees).
    #[arg(long, value_name = "DEG", default_value_t = 30.0)]
    pub fov: f64,
    /// Remove or keep hidden lines.
    #[arg(long, value_enum, default_value = "remove")]
    pub hidden: HiddenArg,
    /// Engrave the outer silhouette just inside the cut (the default; kept for old scripts).
    #[arg(long, conflicts_with = "no_silhouette")]
    pub silhouette: bool,
    /// Do not engrave the outer silhouette.
    #[arg(long)]
    pub no_silhouette: bool,
    /// Accent lines: any of contours, creases, suggestive (comma-separated), or none.
    #[arg(long, value_name = "KINDS", default_value = "contours")]
    pub lines: String,
    /// Line style: slices (sections across the up axis, the default), grid (the paper's U/V quads),
    /// depth (lines of constant depth) or field (curvature-aligned quads, `quad --method field`).
    #[arg(long, value_name = "STYLE", default_value = "slices")]
    pub style: String,
    /// Line pitch of the slices and depth styles on the plate (mm); the grid's is set by --quads.
    #[arg(long, value_name = "MM", default_value_t = 3.0, allow_hyphen_values = true)]
    pub spacing: f64,
    /// Outward offset of the cut outline from the silhouette (mm; negative shrinks).
    #[arg(long, value_name = "MM", default_value_t = 4.0, allow_hyphen_values = true)]
    pub outline_offset: f64,
    /// The LED-base tab under the object, WxH in mm (0x0 for none).
    #[arg(long, value_name = "WxH", default_value = "60x8")]
    pub base_tab: String,
    /// Laser kerf (mm); the cut path runs half of it outside the outline.
    #[arg(long, value_name = "MM", default_value_t = 0.2)]
    pub kerf: f64,
    /// Width of the bridges that join separate pieces (mm).
    #[arg(long, value_name = "MM", default_value_t = 4.0)]
    pub bridge_width: f64,
    /// The plate, WxH in mm.
    #[arg(long, value_name = "WxH", default_value = "150x200")]
    pub plate: String,
    /// Keep everything this far inside the plate edge (mm).
    #[arg(long, value_name = "MM", default_value_t = 5.0)]
    pub margin: f64,
    /// Plate mm per model mm (default: as large as fits).
    #[arg(long)]
    pub scale: Option<f64>,
    /// Mirror in X (engrave on the back face).
    #[arg(long)]
    pub mirror: bool,
}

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
    pub pattern: PatternArgs,
    /// For an SVG input: largest distance (mm) between a curve and its flattened segments.
    #[arg(long, value_name = "MM", default_value_t = crate::svg_read::DEFAULT_TOLERANCE_MM)]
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

/// Parses `WxH` (e.g. `150x200`) for the option `name`; both ≥ 0.
pub fn parse_size(name: &str, text: &str) -> Result<[f64; 2]> {
    let bad = || Error::input(format!("--{name} {text:?}: expected WxH in mm, e.g. 150x200"));
    let (w, h) = text.trim().split_once(['x', 'X']).ok_or_else(bad)?;
    let (w, h): (f64, f64) = (w.trim().parse().map_err(|_| bad())?, h.trim().parse().map_err(|_| bad())?);
    if !(w.is_finite() && h.is_finite()) || w < 0.0 || h < 0.0 {
        return Err(bad());
    }
    Ok([w, h])
}

/// The library options from the command line.
pub fn options(args: &PatternArgs) -> Result<PatternOptions> {
    let up = match parse_axis(&args.axis)? {
        AxisChoice::Auto => None,
        AxisChoice::Given(a) => Some(a),
    };
    // Checked whatever the projection, so a bad value never waits for `--projection persp`.
    if !(args.fov.is_finite() && args.fov > 0.0 && args.fov < 180.0) {
        return Err(Error::input(format!("--fov must be between 0 and 180 degrees (exclusive), got {}", args.fov)));
    }
    let plate = parse_size("plate", &args.plate)?;
    if plate[0] <= 0.0 || plate[1] <= 0.0 {
        return Err(Error::input(format!("--plate {}: width and height must be > 0 mm", args.plate)));
    }
    Ok(PatternOptions {
        view: parse_view(&args.view)?,
        roll_deg: args.roll,
        up,
        projection: match args.projection {
            ProjectionArg::Ortho => Projection::Orthographic,
            ProjectionArg::Persp => Projection::Perspective { fov_deg: args.fov },
        },
        hidden: HiddenOptions {
            mode: match args.hidden {
                HiddenArg::Remove => HiddenMode::Remove,
                HiddenArg::Keep => HiddenMode::Keep,
            },
            ..HiddenOptions::default()
        },
        silhouette: !args.no_silhouette,
        lines: LinesOptions {
            style: Style::parse(&args.style)?,
            lines: LineSet::parse(&args.lines)?,
            spacing_mm: args.spacing,
            ..LinesOptions::default()
        },
        outline: OutlineOptions {
            offset_mm: args.outline_offset,
            base_tab_mm: parse_size("base-tab", &args.base_tab)?,
            kerf_mm: args.kerf,
            bridge_width_mm: args.bridge_width,
            ..OutlineOptions::default()
        },
        plate_mm: plate,
        margin_mm: args.margin,
        scale: args.scale,
        mirror: args.mirror,
        ..PatternOptions::default()
    })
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
    let options = options(&args.pattern)?;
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
    let quality = crate::plate_quality::plate_quality(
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn size_syntax() {
        assert_eq!(parse_size("plate", "150x200").unwrap(), [150.0, 200.0]);
        assert_eq!(parse_size("base-tab", " 60X8.5 ").unwrap(), [60.0, 8.5]);
        assert!(parse_size("plate", "150").unwrap_err().message.contains("WxH"));
        assert!(parse_size("plate", "-1x5").is_err());
    }
}
