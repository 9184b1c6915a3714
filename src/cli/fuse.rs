//! `edgelit fuse IN -o OUT [--voxel MM] [--close-holes MM] [--json]`: one surface from a raw scan
//! (overlapping passes merged, floaters dropped, small holes closed); see [`edgelit::mesh::fuse`].

use super::mesh_args::MeshInputArgs;
use super::Outcome;
use edgelit::error::{Context, Result};
use edgelit::mesh::fuse::{fuse, FuseOptions, FuseReport};
use edgelit::mesh::load::{load_mesh, save_mesh};
use edgelit::plate_quality::PlateQuality;
use std::path::PathBuf;
use std::time::Instant;

/// Arguments of `edgelit fuse`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The scan (STL or OBJ).
    pub input: PathBuf,
    /// Where to write the fused surface: binary STL, or OBJ when the name ends in `.obj` (mm).
    #[arg(short = 'o', long = "output", value_name = "OUT")]
    pub output: PathBuf,
    /// Voxel edge in mm (default: a quarter of the wireframe's line spacing on a 150x200 mm plate
    /// of 2,500 quads, mapped back to the scan).
    #[arg(long, value_name = "MM", allow_hyphen_values = true)]
    pub voxel: Option<f64>,
    /// Close holes up to this many mm across (default: 5% of the bounding-box diagonal).
    #[arg(long, value_name = "MM", allow_hyphen_values = true)]
    pub close_holes: Option<f64>,
    #[command(flatten)]
    pub mesh: MeshInputArgs,
    /// Print the report as one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Runs `fuse`.
pub fn run(args: Args) -> Result<Outcome> {
    let start = Instant::now();
    let options = FuseOptions { voxel_mm: args.voxel, close_holes_mm: args.close_holes, ..FuseOptions::default() };
    // Sizes first: a bad --voxel is refused before the scan is read.
    options.validate()?;
    let loaded = load_mesh(&args.input, &args.mesh.load_options()?)?;
    let (fused, report) = fuse(&loaded.mesh, &options).context(args.input.display())?;
    save_mesh(&args.output, &fused)?;
    let mut json = serde_json::to_value(&report).expect("report serialises");
    json["input"] = args.input.display().to_string().into();
    json["output"] = args.output.display().to_string().into();
    json["units_assumed"] = loaded.units_assumed.name().into();
    json["total_seconds"] = start.elapsed().as_secs_f64().into();
    let human = format!("{} -> {}: {}", args.input.display(), args.output.display(), fuse_line(&report));
    Ok(Outcome::ok(json, human))
}

/// One line about a fusion: sizes, pieces, holes and the distance kept.
pub(crate) fn fuse_line(r: &FuseReport) -> String {
    format!(
        "fused {} faces ({} pieces, {} passes) at voxel {:.2} mm into {} faces in {} piece{}; {} holes closed, \
         {} floaters dropped; Hausdorff {} ({:.2} s, {} voxels)",
        r.faces_in,
        r.pieces_in,
        r.passes_detected,
        r.voxel_mm,
        r.faces_out,
        r.pieces_out,
        if r.pieces_out == 1 { "" } else { "s" },
        r.holes_closed,
        r.floaters_dropped,
        r.hausdorff_mm.map_or("not measured".to_string(), |h| format!("{h:.2} mm")),
        r.seconds,
        r.peak_voxels,
    )
}

/// The summary lines `run` and `pattern` add: the fusion (if it ran), the plate quality, and
/// one `warning:` line per threshold passed. Each line starts with a newline.
pub(crate) fn quality_lines(quality: &PlateQuality, fuse: Option<&FuseReport>) -> String {
    let mut out = String::new();
    if let Some(r) = fuse {
        out.push('\n');
        out.push_str(&fuse_line(r));
    }
    out.push('\n');
    out.push_str(&quality.summary());
    for w in &quality.warnings {
        out.push_str("\nwarning: ");
        out.push_str(w);
    }
    out
}
