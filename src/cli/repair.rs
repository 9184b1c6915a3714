//! `edgelit repair IN -o OUT`: the paper's degenerate-triangle repair plus scan clean-up.

use super::mesh_args::{DegenerateArgs, MeshInputArgs};
use super::Outcome;
use edgelit::error::Result;
use edgelit::mesh::load::{load_mesh, save_mesh};
use edgelit::mesh::repair::{repair, RepairOptions};
use std::path::PathBuf;
use std::time::Instant;

/// Arguments of `edgelit repair`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The mesh to repair (STL or OBJ).
    pub input: PathBuf,
    /// Where to write the result: binary STL, or OBJ when the name ends in `.obj` (always mm).
    #[arg(short = 'o', long = "output", value_name = "OUT")]
    pub output: PathBuf,
    #[command(flatten)]
    pub mesh: MeshInputArgs,
    #[command(flatten)]
    pub degenerate: DegenerateArgs,
    /// Delete edge-connected pieces with fewer faces than this (scanner floaters); 0 keeps all.
    #[arg(long, value_name = "N", default_value_t = 0,
          value_parser = super::limits::count::<usize, { super::limits::FACES }>)]
    pub min_component_faces: usize,
    /// Print the report as one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Runs `repair`.
pub fn run(args: Args) -> Result<Outcome> {
    let options =
        RepairOptions { degenerate: args.degenerate.options()?, min_component_faces: args.min_component_faces };
    let load_options = args.mesh.load_options()?;
    let start = Instant::now();
    let mut loaded = load_mesh(&args.input, &load_options)?;
    edgelit::mesh::load::require_triangles(&args.input, &loaded)?;
    let report = repair(&mut loaded.mesh, &options);
    save_mesh(&args.output, &loaded.mesh)?;
    let seconds = start.elapsed().as_secs_f64();
    let mut json = serde_json::to_value(report).expect("report serialises");
    json["seconds"] = seconds.into();
    json["units_assumed"] = loaded.units_assumed.name().into();
    let d = &report.deleted;
    let human = format!(
        "{} -> {}: {} -> {} faces, {} -> {} vertices in {} passes ({:.2} s)\n\
         deleted: {} coincident, {} collinear, {} small angle, {} short edge, {} duplicate, {} floater; {} vertices merged",
        args.input.display(),
        args.output.display(),
        report.faces_in,
        report.faces_out,
        report.vertices_in,
        report.vertices_out,
        report.passes,
        seconds,
        d.coincident,
        d.collinear,
        d.small_angle,
        d.short_edge,
        d.duplicate,
        d.floater,
        report.merged_vertices,
    );
    Ok(Outcome::ok(json, human))
}
