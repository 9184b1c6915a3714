//! `edgelit views SCAN -o views.png [--json]`: the sheet of candidate views (front, both
//! three-quarters, both profiles, back, top), ranked, the automatic choice marked, each labelled
//! with the `--view` value that reproduces it. With `--styles grid,slices,depth` the sheet is
//! instead the line styles (issue \[lines\]) of the one view `--view` picks, side by side, each
//! labelled with its `--style` value and its contour and silhouette recall.

use super::mesh_args::MeshInputArgs;
use super::Outcome;
use edgelit::error::{Context, Error, Result};
use edgelit::pipeline::flags::PatternFlags;
use edgelit::pipeline::{load_pattern_input, MeshStageOptions};
use edgelit::preview::{save_views_png, SheetCell};
use edgelit::view::candidates::{save_views_sheet, views_from_file};
use edgelit::view::lines::Style;
use edgelit::view::{make_pattern, PatternOptions};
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
    pub pattern: PatternFlags,
    #[command(flatten)]
    pub mesh: MeshInputArgs,
    /// Instead of the candidate views: the listed line styles (comma-separated, of grid, slices,
    /// depth) of the `--view` view side by side, each labelled with its recall figures.
    #[arg(long, value_name = "LIST")]
    pub styles: Option<String>,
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
    let options = args.pattern.options()?;
    if let Some(list) = &args.styles {
        return run_styles(&args, &Style::parse_list(list)?, options, start);
    }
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

/// `views --styles`: the mesh stages once, then one pattern per style from the same view, laid
/// out on the views sheet (the default style framed), with each style's figures in the JSON.
fn run_styles(args: &Args, styles: &[Style], options: PatternOptions, start: Instant) -> Result<Outcome> {
    options.validate()?;
    // The fusion as `pattern` makes it: the voxel from this plate, no Hausdorff measurement.
    let mut stages = MeshStageOptions::default();
    stages.fuse_options.plate_mm = options.plate_mm;
    stages.fuse_options.hausdorff_samples = 0;
    if let Some(up) = options.up {
        stages.quad.axis = edgelit::mesh::quad::AxisChoice::Given(up);
    }
    let input = load_pattern_input(&args.input, &args.mesh.load_options()?, &stages)?;
    // `field` draws the field method's quads: made once, only when asked for.
    let field_input = match styles.contains(&Style::Field) && input.kind == "scan" {
        true => {
            let mut with_field = input.clone();
            edgelit::pipeline::use_style_quads(&mut with_field, Style::Field, &stages.quad)?;
            Some(with_field.quads)
        }
        false => None,
    };
    let mut options = options;
    if input.kind == "quad-obj" {
        options.hidden.chord_factor = 0.0;
    }
    if options.subject.is_none() {
        options.subject = input.frame.clone();
    }
    let mut made = Vec::new();
    for &style in styles {
        let mut o = options.clone();
        o.lines.style = style;
        let quads = match (&field_input, style) {
            (Some(q), Style::Field) => q,
            _ => &input.quads,
        };
        let (pattern, report) = make_pattern(quads, &input.triangles, &o).context(format!(
            "{}: style {}",
            args.input.display(),
            style.name()
        ))?;
        made.push((style, pattern, report));
    }
    let figure = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.3}"));
    let labels: Vec<(String, String)> = made
        .iter()
        .map(|(style, _, r)| {
            let second =
                format!("contour {} sil {}", figure(r.recall.contour_recall), figure(r.recall.silhouette_recall));
            (format!("--style {}", style.name()), second)
        })
        .collect();
    let cells: Vec<SheetCell<'_>> = made
        .iter()
        .zip(&labels)
        .map(|((style, pattern, report), (a, b))| SheetCell {
            pattern,
            tab: report.tab_mm,
            label: [a.as_str(), b.as_str()],
            chosen: *style == edgelit::view::lines::LinesOptions::default().style,
        })
        .collect();
    save_views_png(&args.output, &cells, options.plate_mm)?;
    let seconds = start.elapsed().as_secs_f64();
    let reports: Vec<serde_json::Value> = made
        .iter()
        .map(|(style, pattern, r)| {
            serde_json::json!({
                "style": style.name(),
                "engrave_mm": r.engrave_mm,
                "contour_recall": r.recall.contour_recall,
                "contour_mm": r.recall.contour_mm,
                "silhouette_recall": r.recall.silhouette_recall,
                "plate_quality": edgelit::plate_quality::plate_quality(
                    pattern,
                    r.tab_mm,
                    options.outline.offset_mm,
                    options.outline.kerf_mm
                ),
                "seconds": r.seconds,
            })
        })
        .collect();
    let mut human = format!(
        "{} -> {}: {} style(s) side by side ({seconds:.2} s)",
        args.input.display(),
        args.output.display(),
        made.len()
    );
    for ((style, _, _), (_, figures)) in made.iter().zip(&labels) {
        human.push_str(&format!("\n  {:6} {figures}", style.name()));
    }
    let json = serde_json::json!({ "styles": reports, "seconds": seconds });
    Ok(Outcome::ok(json, human))
}
