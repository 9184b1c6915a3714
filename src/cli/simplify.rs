//! `edgelit simplify IN -o OUT (--edge-threshold MM | --target-faces N) [--method merge|qem]`:
//! repair with the defaults, simplify, check the result, measure the Hausdorff distance, write.

use super::mesh_args::MeshInputArgs;
use super::Outcome;
use edgelit::error::{Error, Result};
use edgelit::mesh::load::{load_mesh, save_mesh};
use edgelit::mesh::repair::{count_degenerate, repair, RepairOptions};
use edgelit::mesh::simplify::hausdorff::{hausdorff, HausdorffOptions};
use edgelit::mesh::simplify::{simplify, Goal, Method, SimplifyOptions};
use std::path::PathBuf;
use std::time::Instant;

/// The method flag's values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum MethodArg {
    /// The paper's edge-length vertex merging (shortest edges first).
    Merge,
    /// Garland–Heckbert quadric edge collapse (needs --target-faces).
    Qem,
}

/// Arguments of `edgelit simplify`.
#[derive(Debug, clap::Args)]
#[command(group(clap::ArgGroup::new("goal").required(true).args(["edge_threshold", "target_faces"])))]
pub struct Args {
    /// The mesh to simplify (STL or OBJ); it is repaired with the repair defaults first.
    pub input: PathBuf,
    /// Where to write the result: binary STL, or OBJ when the name ends in `.obj` (always mm).
    #[arg(short = 'o', long = "output", value_name = "OUT")]
    pub output: PathBuf,
    /// Merge the end points of every edge shorter than this many mm (merge only).
    #[arg(long, value_name = "MM", allow_negative_numbers = true)]
    pub edge_threshold: Option<f64>,
    /// Simplify to about this many faces (merge: ±5%, qem: ±1%).
    #[arg(long, value_name = "N", value_parser = super::limits::count::<usize, { super::limits::FACES }>)]
    pub target_faces: Option<usize>,
    /// The method.
    #[arg(long, value_enum, default_value = "merge")]
    pub method: MethodArg,
    /// Border vertices neither move nor disappear.
    #[arg(long)]
    pub keep_boundary: bool,
    /// Area-uniform sample points per mesh for the Hausdorff figure, on top of the vertices.
    #[arg(long, value_name = "N", default_value_t = 100_000,
          value_parser = super::limits::count::<usize, { super::limits::HAUSDORFF_SAMPLES }>)]
    pub hausdorff_samples: usize,
    #[command(flatten)]
    pub mesh: MeshInputArgs,
    /// Print the report as one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Runs `simplify`.
pub fn run(args: Args) -> Result<Outcome> {
    let method = match args.method {
        MethodArg::Merge => Method::Merge,
        MethodArg::Qem => Method::Qem,
    };
    let goal = match (args.edge_threshold, args.target_faces) {
        (Some(t), None) => Goal::EdgeThreshold(t),
        (None, Some(n)) => Goal::TargetFaces(n),
        _ => return Err(Error::input("give exactly one of --edge-threshold and --target-faces")),
    };
    let options = SimplifyOptions { keep_boundary: args.keep_boundary, ..SimplifyOptions::new(method, goal) };
    options.validate()?;
    let load_options = args.mesh.load_options()?;

    let start = Instant::now();
    let loaded = load_mesh(&args.input, &load_options)?;
    edgelit::mesh::load::require_triangles(&args.input, &loaded)?;
    let load_seconds = start.elapsed().as_secs_f64();
    let t = Instant::now();
    let mut repaired = loaded.mesh.clone();
    // repair() recomputes the normals at the end: the loaded ones need not be carried through it.
    repaired.normals.clear();
    let repair_report = repair(&mut repaired, &RepairOptions::default());
    let repair_seconds = t.elapsed().as_secs_f64();
    let (out, report) = simplify(&repaired, &options)?;
    drop(repaired);
    let t = Instant::now();
    let distance =
        hausdorff(&loaded.mesh, &out, &HausdorffOptions { samples: args.hausdorff_samples, ..Default::default() });
    let hausdorff_seconds = t.elapsed().as_secs_f64();
    let degenerate_out = count_degenerate(&out, &RepairOptions::default().degenerate).total();
    let t = Instant::now();
    save_mesh(&args.output, &out)?;
    let save_seconds = t.elapsed().as_secs_f64();
    let seconds = start.elapsed().as_secs_f64();

    let faces_in = loaded.mesh.faces.len();
    let vertices_in = loaded.mesh.points.len();
    let json = serde_json::json!({
        "method": method.name(),
        "faces_in": faces_in,
        "faces_out": report.faces_out,
        "vertices_in": vertices_in,
        "vertices_out": report.vertices_out,
        "threshold_mm": report.threshold_mm,
        "hausdorff_mm": distance.hausdorff_mm,
        "refused_collapses": report.refused_collapses,
        "seconds": seconds,
        "faces_repaired": repair_report.faces_out,
        "vertices_repaired": repair_report.vertices_out,
        "target_faces": args.target_faces,
        "goal_met": report.goal_met,
        "no_op": report.no_op,
        "collapses": report.collapses,
        "block_rounds": report.block_rounds,
        "refused_by": report.refused_by,
        "components_in": report.components_in,
        "components_out": report.components_out,
        "nonmanifold_edges_out": report.nonmanifold_edges_out,
        "degenerate_out": degenerate_out,
        "hausdorff_in_to_out_mm": distance.a_to_b_mm,
        "hausdorff_out_to_in_mm": distance.b_to_a_mm,
        "units_assumed": loaded.units_assumed.name(),
        "timings": {
            "load_seconds": load_seconds,
            "repair_seconds": repair_seconds,
            "simplify_seconds": report.seconds,
            "hausdorff_seconds": hausdorff_seconds,
            "save_seconds": save_seconds,
        },
    });
    let mut human = format!(
        "{}: {} faces, {} vertices (units {})\n\
         repaired first with the repair defaults (min angle 2°, min edge 0.01 mm): {} faces, {} vertices\n",
        args.input.display(),
        faces_in,
        vertices_in,
        loaded.units_assumed.name(),
        repair_report.faces_out,
        repair_report.vertices_out,
    );
    if report.no_op {
        human += &format!(
            "target {} faces is not below the repaired mesh's {} faces: nothing to simplify, wrote the repaired mesh\n",
            args.target_faces.unwrap_or(0),
            report.faces_in
        );
    } else {
        let threshold = report.threshold_mm.map(|t| format!(", edge threshold {t:.4} mm")).unwrap_or_default();
        human += &format!(
            "{}{}: {} -> {} faces, {} -> {} vertices, {} collapses, {} refused (link {}, non-manifold {}, duplicate {}, flip {}, degenerate {}, border {})\n",
            method.name(),
            threshold,
            report.faces_in,
            report.faces_out,
            report.vertices_in,
            report.vertices_out,
            report.collapses,
            report.refused_collapses,
            report.refused_by.link,
            report.refused_by.nonmanifold,
            report.refused_by.duplicate,
            report.refused_by.flip,
            report.refused_by.degenerate,
            report.refused_by.boundary,
        );
        if !report.goal_met {
            human += &format!(
                "warning: the guards refused every remaining collapse before reaching {} faces\n",
                args.target_faces.unwrap_or(0)
            );
        }
    }
    human += &format!(
        "result: {} degenerate, {} non-manifold edges, {} -> {} components; Hausdorff distance {:.4} mm\n\
         wrote {} ({:.2} s: load {:.2}, repair {:.2}, simplify {:.2}, Hausdorff {:.2}, save {:.2})",
        degenerate_out,
        report.nonmanifold_edges_out,
        report.components_in,
        report.components_out,
        distance.hausdorff_mm,
        args.output.display(),
        seconds,
        load_seconds,
        repair_seconds,
        report.seconds,
        hausdorff_seconds,
        save_seconds,
    );
    Ok(Outcome::ok(json, human))
}
