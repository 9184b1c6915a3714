//! `edgelit demo-scan -o scan.stl`: writes the built-in synthetic bust scan (see `mesh::demo`).

use super::Outcome;
use edgelit::error::{Error, Result};
use edgelit::mesh::demo::{demo_scan, DemoOptions};
use edgelit::mesh::stl::write_binary_stl;
use edgelit::output::write_atomic;
use std::path::PathBuf;

/// Arguments of `edgelit demo-scan`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Where to write the scan (binary STL, mm).
    #[arg(short = 'o', long = "output", value_name = "OUT")]
    pub output: PathBuf,
    /// Approximate number of triangles (2,000 to 20,000,000).
    #[arg(long, value_name = "N", default_value_t = 200_000,
          value_parser = super::limits::count::<usize, { super::limits::DEMO_TRIANGLES }>)]
    pub triangles: usize,
    /// Seed of the noise and defect placement (same seed, same file).
    #[arg(long, value_name = "S", default_value_t = 1)]
    pub seed: u64,
    /// Print the report as one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Runs `demo-scan`.
pub fn run(args: Args) -> Result<Outcome> {
    if !(2_000..=20_000_000).contains(&args.triangles) {
        return Err(Error::input(format!("--triangles must be between 2000 and 20000000, got {}", args.triangles)));
    }
    let (mesh, defects) = demo_scan(&DemoOptions { triangles: args.triangles, seed: args.seed });
    let soup = mesh.to_soup();
    write_atomic(&args.output, |w| write_binary_stl(w, &soup))?;
    let json = serde_json::json!({
        "output": args.output.display().to_string(),
        "triangles": mesh.faces.len(),
        "seed": args.seed,
        "planted": defects,
    });
    let human = format!(
        "{}: demo bust, {} triangles (seed {}); planted {} slivers, {} collinear, {} coincident, {} holes, {} floaters",
        args.output.display(),
        mesh.faces.len(),
        args.seed,
        defects.slivers,
        defects.collinear,
        defects.coincident,
        defects.holes,
        defects.floaters
    );
    Ok(Outcome::ok(json, human))
}
