//! `edgelit quad IN -o OUT.obj`: the paper's quad conversion (wrapping-surface UV projection), or
//! with `--method field` the curvature-aligned quads of issue 23 ([`edgelit::mesh::quad::field`]).

use super::mesh_args::MeshInputArgs;
use super::Outcome;
use edgelit::error::{Error, Result};
use edgelit::mesh::frame::{find_frame, FrameOptions};
use edgelit::mesh::load::load_mesh;
use edgelit::mesh::obj::write_obj;
use edgelit::mesh::quad::field::{field_quads, Align, Density, FieldOptions};
use edgelit::mesh::quad::{quadrangulate, AxisChoice, GridChoice, QuadOptions, WrapKind};
use edgelit::output::write_atomic;
use edgelit::pipeline::flags::parse_axis;
use std::path::PathBuf;
use std::time::Instant;

/// The wrapping surface, as named on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum WrapArg {
    /// A cylinder around the guide axis (bodies, figurines, busts).
    Cylinder,
    /// A sphere around the centroid (heads).
    Sphere,
    /// A plane across the view direction: a height field (reliefs, one-sided face scans).
    Plane,
}

/// The quad method, as named on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum MethodArg {
    /// The paper's U/V grid projected from a wrapping surface.
    Grid,
    /// Curvature-aligned quads from an orientation and a position field (Instant Meshes' method).
    Field,
}

/// What the field's directions follow, as named on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum AlignArg {
    /// Principal curvature where the surface is clearly anisotropic, the subject's up elsewhere.
    Curvature,
    /// The subject's up everywhere.
    Up,
}

/// Arguments of `edgelit quad`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The triangle mesh (STL or OBJ), usually the output of `simplify` (~20k faces).
    pub input: PathBuf,
    /// Where to write the quads: OBJ (`v` and `f a b c d` lines), in mm.
    #[arg(short = 'o', long = "output", value_name = "OUT.obj")]
    pub output: PathBuf,
    /// Wrapping surface whose U/V curves are projected onto the mesh.
    #[arg(long, value_enum, default_value = "cylinder")]
    pub wrap: WrapArg,
    /// Guide direction: auto (principal axis; plane: least-spread direction), x, y, z, or X,Y,Z.
    /// For the plane wrap it is the view direction (the way the rays travel); for the field method
    /// it is the subject's up (auto: found from the mesh's shape, as `run` does).
    #[arg(long, value_name = "AXIS", default_value = "auto", allow_hyphen_values = true)]
    pub axis: String,
    /// Cells around (U) and along (V) the axis, as UxV (e.g. 96x48).
    #[arg(long, value_name = "UxV", conflicts_with = "target_quads")]
    pub grid: Option<String>,
    /// About this many quads (±20%), cells about square; default: a quarter of the face count.
    #[arg(long, value_name = "N", value_parser = super::limits::count::<u32, { super::limits::QUADS }>)]
    pub target_quads: Option<u32>,
    /// grid: the paper's U/V projection; field: curvature-aligned quads (`--spacing`, `--align`).
    #[arg(long, value_enum, default_value = "grid")]
    pub method: MethodArg,
    /// Field method: quads of about this edge length in mm (instead of `--target-quads`).
    #[arg(long, value_name = "MM", conflicts_with_all = ["target_quads", "grid"])]
    pub spacing: Option<f64>,
    /// Field method: what the quads' edges follow.
    #[arg(long, value_enum, default_value = "curvature")]
    pub align: AlignArg,
    /// Field method: seed of the initial field (the result is the same for a seed).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    #[command(flatten)]
    pub mesh: MeshInputArgs,
    /// Print the report as one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Parses `--grid UxV` (both at least 1; the wrap may require more, see `quadrangulate`).
pub fn parse_grid(text: &str) -> Result<(u32, u32)> {
    let bad = || Error::input(format!("--grid {text:?}: expected UxV with two whole numbers, e.g. 96x48"));
    let (u, v) = text.trim().split_once(['x', 'X']).ok_or_else(bad)?;
    let (u, v): (u32, u32) = (u.trim().parse().map_err(|_| bad())?, v.trim().parse().map_err(|_| bad())?);
    if u == 0 || v == 0 {
        return Err(Error::input(format!("--grid {text}: U and V must be at least 1 (got {u}x{v})")));
    }
    if u as u64 * v as u64 > super::limits::QUADS {
        return Err(Error::input(format!(
            "--grid {text}: {} cells is above the upper bound of {} quads",
            u as u64 * v as u64,
            super::limits::QUADS
        )));
    }
    Ok((u, v))
}

/// Runs `quad`.
pub fn run(args: Args) -> Result<Outcome> {
    if args.method == MethodArg::Field {
        return run_field(args);
    }
    if args.spacing.is_some() {
        return Err(Error::input(
            "--spacing belongs to --method field (the grid method takes --grid or --target-quads)",
        ));
    }
    let start = Instant::now();
    let wrap = match args.wrap {
        WrapArg::Cylinder => WrapKind::Cylinder,
        WrapArg::Sphere => WrapKind::Sphere,
        WrapArg::Plane => WrapKind::Plane,
    };
    let axis = parse_axis(&args.axis)?;
    let grid = match (&args.grid, args.target_quads) {
        (Some(g), _) => {
            let (u, v) = parse_grid(g)?;
            GridChoice::Cells { u, v }
        }
        (None, Some(0)) => return Err(Error::input("--target-quads must be at least 1")),
        (None, Some(n)) => GridChoice::TargetQuads(n),
        (None, None) => GridChoice::Auto,
    };
    let loaded = load_input(&args)?;
    let options = QuadOptions { wrap, axis, grid, ..QuadOptions::default() };
    let result = quadrangulate(&loaded.mesh, &options).map_err(|e| e.context(args.input.display()))?;
    write_atomic(&args.output, |w| write_obj(w, &result.mesh.points, &result.mesh.quads))?;
    let seconds = start.elapsed().as_secs_f64();
    let r = &result.report;
    let mut json = serde_json::to_value(r).expect("report serialises");
    json["seconds"] = seconds.into();
    json["faces_in"] = loaded.mesh.faces.len().into();
    json["units_assumed"] = loaded.units_assumed.name().into();
    let human = format!(
        "{} -> {}: {} wrap around axis [{:.3}, {:.3}, {:.3}] ({}), grid {}x{}: {} quads, {} vertices \
         from {} triangles ({:.2} s)\n\
         coverage {:.3} ({} of {} cells with all rays on the mesh; {} over a gap, {} across separate surface), \
         regular {:.3}, max aspect {:.2}",
        args.input.display(),
        args.output.display(),
        r.wrap,
        r.axis[0],
        r.axis[1],
        r.axis[2],
        r.axis_source,
        r.grid[0],
        r.grid[1],
        r.quads,
        r.vertices,
        loaded.mesh.faces.len(),
        seconds,
        r.coverage,
        r.quads,
        r.cells_hit,
        r.rejected_long_edge,
        r.rejected_disconnected,
        r.regular_fraction,
        r.max_aspect,
    );
    Ok(Outcome::ok(json, human))
}

/// Runs `quad --method field`.
fn run_field(args: Args) -> Result<Outcome> {
    let start = Instant::now();
    if args.grid.is_some() {
        return Err(Error::input(
            "--grid belongs to --method grid (the field method takes --target-quads or --spacing)",
        ));
    }
    if args.wrap != WrapArg::Cylinder {
        return Err(Error::input("--wrap belongs to --method grid (the field method has no wrapping surface)"));
    }
    let density = match (args.target_quads, args.spacing) {
        (Some(n), _) => Density::TargetQuads(n),
        (None, Some(s)) => Density::Spacing(s),
        (None, None) => Density::Auto,
    };
    if let Density::Spacing(s) = density {
        if !(s.is_finite() && s > 0.0) {
            return Err(Error::input(format!("--spacing {s}: must be a positive number of mm")));
        }
    }
    let loaded = load_input(&args)?;
    let up = match parse_axis(&args.axis)? {
        AxisChoice::Given(a) => a.normalize(),
        AxisChoice::Auto => find_frame(&loaded.mesh, &FrameOptions::default()).up,
    };
    let align = match args.align {
        AlignArg::Curvature => Align::Curvature,
        AlignArg::Up => Align::Up,
    };
    let options = FieldOptions { density, align, up, seed: args.seed, ..FieldOptions::default() };
    let result = field_quads(&loaded.mesh, &options).map_err(|e| e.context(args.input.display()))?;
    write_atomic(&args.output, |w| write_obj(w, &result.mesh.points, &result.mesh.quads))?;
    let seconds = start.elapsed().as_secs_f64();
    let r = &result.report;
    let mut json = serde_json::to_value(r).expect("report serialises");
    json["seconds"] = seconds.into();
    json["up"] = up.to_array().to_vec().into();
    json["units_assumed"] = loaded.units_assumed.name().into();
    let human = format!(
        "{} -> {}: field quads aligned to {} (up [{:.3}, {:.3}, {:.3}]): {} quads, {} vertices from {} triangles \
         at {:.3} mm ({:.2} s)\n\
         singularities {}, quad fraction {:.3}, regular {:.3}, coverage {:.3}, max aspect {:.2}",
        args.input.display(),
        args.output.display(),
        r.align,
        up.x,
        up.y,
        up.z,
        r.quads,
        r.vertices,
        r.faces_in,
        r.spacing_mm,
        seconds,
        r.singularities,
        r.quad_fraction,
        r.regular_fraction,
        r.coverage,
        r.max_aspect,
    );
    Ok(Outcome::ok(json, human))
}

/// The input mesh of either method, after checking that the output can hold quads (OBJ).
fn load_input(args: &Args) -> Result<edgelit::mesh::load::LoadedMesh> {
    if !args.output.extension().is_some_and(|e| e.eq_ignore_ascii_case("obj")) {
        return Err(Error::input(format!(
            "{}: quad writes OBJ (STL cannot hold quads); give an output name ending in .obj",
            args.output.display()
        )));
    }
    let loaded = load_mesh(&args.input, &args.mesh.load_options()?)?;
    edgelit::mesh::load::require_triangles(&args.input, &loaded)?;
    Ok(loaded)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_syntax() {
        assert_eq!(parse_grid("96x48").unwrap(), (96, 48));
        assert_eq!(parse_grid(" 3X1 ").unwrap(), (3, 1));
        assert!(parse_grid("0x5").unwrap_err().message.contains("at least 1"));
        assert!(parse_grid("12").unwrap_err().message.contains("UxV"));
        assert!(parse_grid("-3x4").is_err());
    }
}
