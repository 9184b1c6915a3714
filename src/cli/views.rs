//! `edgelit views SCAN -o views.png [--json]`: the sheet of candidate views (front, both
//! three-quarters, both profiles, back, top), ranked, the automatic choice marked, each labelled
//! with the `--view` value that reproduces it.

use super::mesh_args::MeshInputArgs;
use super::pattern::PatternArgs;
use super::Outcome;
use crate::error::{Error, Result};
use crate::view::candidates::{save_views_sheet, views_from_file};
use std::path::PathBuf;
use std::time::Instant;

/// Arguments of `edgelit views`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// A scan (STL, or an OBJ of triangles) or a quad OBJ.
    pub input: PathBuf,
    /// The sheet PNG to write.
    #[arg(short, long, value_name = "VIEWS.png")]
    pub output: PathBuf,
    /// Plate, outline and hidden-line options as `pattern` takes them (`--view` is ignored: every
    /// candidate is drawn; `--axis` and `--roll` apply to all).
    #[command(flatten)]
    pub pattern: PatternArgs,
    #[command(flatten)]
    pub mesh: MeshInputArgs,
    /// Print the report as one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Runs `views`.
pub fn run(args: Args) -> Result<Outcome> {
    let start = Instant::now();
    if !args.output.extension().is_some_and(|e| e.eq_ignore_ascii_case("png")) {
        return Err(Error::input(format!(
            "{}: views writes PNG; give an output name ending in .png",
            args.output.display()
        )));
    }
    let options = super::pattern::options(&args.pattern)?;
    let views = views_from_file(&args.input, &args.mesh.load_options()?, &options)?;
    save_views_sheet(&args.output, &views, options.plate_mm)?;
    let seconds = start.elapsed().as_secs_f64();
    let json = serde_json::json!({ "views": views, "seconds": seconds });
    let mut human =
        format!("{} -> {}: {} views ({seconds:.2} s)", args.input.display(), args.output.display(), views.len());
    for (rank, v) in views.iter().enumerate() {
        human.push_str(&format!(
            "\n  #{} {:20} score {:.4}  view_dir [{:.2}, {:.2}, {:.2}]{}",
            rank + 1,
            v.name,
            v.score,
            v.view_dir[0],
            v.view_dir[1],
            v.view_dir[2],
            if v.chosen { "  <- auto" } else { "" }
        ));
    }
    Ok(Outcome::ok(json, human))
}
