//! `edgelit inspect MESH`: size, topology and degenerate triangles of a mesh file.

use super::mesh_args::{DegenerateArgs, MeshInputArgs};
use super::Outcome;
use edgelit::error::Result;
use edgelit::mesh::inspect::inspect_file;
use std::path::PathBuf;

/// Arguments of `edgelit inspect`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The mesh file: binary or ASCII STL, or OBJ.
    pub mesh: PathBuf,
    #[command(flatten)]
    pub input: MeshInputArgs,
    #[command(flatten)]
    pub degenerate: DegenerateArgs,
    /// Print the report as one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Runs `inspect`.
pub fn run(args: Args) -> Result<Outcome> {
    let report = inspect_file(&args.mesh, &args.input.load_options()?, &args.degenerate.options()?)?;
    let d = &report.degenerate;
    let human = format!(
        "{}: {} ({} triangles, {} vertices after weld, units {})\n\
         size {:.3} x {:.3} x {:.3} mm, area {:.1} mm²\n\
         boundary edges {}, non-manifold edges {}, components {}, duplicate faces {}, unreferenced vertices {}\n\
         degenerate: {} coincident, {} collinear, {} short edge, {} small angle; {} non-finite dropped",
        args.mesh.display(),
        report.format,
        report.triangles,
        report.vertices,
        report.units_assumed,
        report.bbox_mm[0],
        report.bbox_mm[1],
        report.bbox_mm[2],
        report.surface_area_mm2,
        report.boundary_edges,
        report.nonmanifold_edges,
        report.components,
        report.duplicate_faces,
        report.unreferenced_vertices,
        d.coincident,
        d.collinear,
        d.short_edge,
        d.small_angle,
        report.nonfinite_dropped,
    );
    Ok(Outcome::ok(serde_json::to_value(&report).expect("report serialises"), human))
}
