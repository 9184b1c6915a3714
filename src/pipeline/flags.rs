//! The pattern stage's options as flags (`--view`, `--style`, `--plate`, ...): one type and one
//! parser for the command line (which flattens [`PatternFlags`] into its subcommands) and the
//! operator's page (which sends the same names as JSON keys), so a bad value gets the same
//! message from both.

use crate::error::{Error, Result};
use crate::mesh::quad::AxisChoice;
use crate::view::lines::{LineSet, LinesOptions, Style};
use crate::view::orient::parse_view;
use crate::view::outline::OutlineOptions;
use crate::view::project::{HiddenMode, HiddenOptions, Projection};
use crate::view::PatternOptions;
use glam::DVec3;
use serde_json::{Map, Value};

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

/// The view, hidden-line, outline and plate options as flags: flattened into `edgelit pattern`,
/// `gcode`, `run` and `views`, and parsed from the operator's page by [`PatternFlags::from_json`].
#[derive(Debug, Clone, clap::Args)]
pub struct PatternFlags {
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

impl PatternFlags {
    /// The pattern stage's options these flags say; each bad value gets an input error (exit 2)
    /// naming its flag.
    pub fn options(&self) -> Result<PatternOptions> {
        pattern_options(self)
    }

    /// The flags of a JSON object (the page's `POST /api/scans/{id}/pattern` body): each key
    /// becomes its `--flag` (`outline_offset` → `--outline-offset`), `true` a bare flag, `false`
    /// and `null` nothing, so a value gets the command line's checks and messages.
    pub fn from_json(flags: &Map<String, Value>) -> Result<Self> {
        #[derive(clap::Parser)]
        #[command(no_binary_name = true)]
        struct Flags {
            #[command(flatten)]
            pattern: PatternFlags,
        }
        let mut argv: Vec<String> = Vec::new();
        for (k, v) in flags {
            let flag = format!("--{}", k.replace('_', "-"));
            match v {
                Value::Bool(true) => argv.push(flag),
                Value::Bool(false) | Value::Null => {}
                Value::String(s) => argv.extend([flag, s.clone()]),
                Value::Number(n) => argv.extend([flag, n.to_string()]),
                _ => return Err(Error::input(format!("{k}: expected a number, a string or true/false"))),
            }
        }
        let parsed = <Flags as clap::Parser>::try_parse_from(&argv).map_err(|e| {
            let text = e.render().to_string();
            let first = text.lines().next().unwrap_or("").trim_start_matches("error: ").to_string();
            Error::input(first)
        })?;
        Ok(parsed.pattern)
    }
}

/// The library options from the flags.
fn pattern_options(args: &PatternFlags) -> Result<PatternOptions> {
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

/// Parses `--axis`: `auto`, `x`, `y`, `z` (either case, optionally signed: `-z`), or `X,Y,Z`.
pub fn parse_axis(text: &str) -> Result<AxisChoice> {
    let t = text.trim().to_ascii_lowercase();
    let unit = match t.as_str() {
        "auto" => return Ok(AxisChoice::Auto),
        "x" | "+x" => Some(DVec3::X),
        "y" | "+y" => Some(DVec3::Y),
        "z" | "+z" => Some(DVec3::Z),
        "-x" => Some(DVec3::NEG_X),
        "-y" => Some(DVec3::NEG_Y),
        "-z" => Some(DVec3::NEG_Z),
        _ => None,
    };
    if let Some(a) = unit {
        return Ok(AxisChoice::Given(a));
    }
    let parts: Vec<&str> = t.split(',').map(str::trim).collect();
    let bad = || Error::input(format!("--axis {text:?}: expected auto, x, y, z or three numbers X,Y,Z"));
    if parts.len() != 3 {
        return Err(bad());
    }
    let mut v = [0.0f64; 3];
    for (slot, p) in v.iter_mut().zip(&parts) {
        *slot = p.parse::<f64>().map_err(|_| bad())?;
    }
    let a = DVec3::from_array(v);
    if !a.is_finite() {
        return Err(Error::input(format!("--axis {text:?}: components must be finite")));
    }
    if a.length() <= 1e-12 {
        return Err(Error::input(format!("--axis {text:?}: the axis has zero length")));
    }
    Ok(AxisChoice::Given(a))
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn size_syntax() {
        assert_eq!(parse_size("plate", "150x200").unwrap(), [150.0, 200.0]);
        assert_eq!(parse_size("base-tab", " 60X8.5 ").unwrap(), [60.0, 8.5]);
        assert!(parse_size("plate", "150").unwrap_err().message.contains("WxH"));
        assert!(parse_size("plate", "-1x5").is_err());
    }

    #[test]
    fn axis_syntax() {
        assert_eq!(parse_axis("auto").unwrap(), AxisChoice::Auto);
        assert_eq!(parse_axis("Y").unwrap(), AxisChoice::Given(DVec3::Y));
        assert_eq!(parse_axis("-z").unwrap(), AxisChoice::Given(DVec3::NEG_Z));
        assert_eq!(parse_axis("0, 2 ,0").unwrap(), AxisChoice::Given(DVec3::new(0.0, 2.0, 0.0)));
        assert!(parse_axis("0,0,0").unwrap_err().message.contains("zero length"));
        assert!(parse_axis("1,2").unwrap_err().message.contains("X,Y,Z"));
        assert!(parse_axis("nan,1,1").unwrap_err().message.contains("finite"));
    }

    #[test]
    fn json_keys_are_the_flags() {
        let mut f = Map::new();
        f.insert("style".into(), json!("depth"));
        f.insert("outline_offset".into(), json!(2.5));
        f.insert("no_silhouette".into(), json!(true));
        f.insert("mirror".into(), json!(false));
        let o = PatternFlags::from_json(&f).unwrap().options().unwrap();
        assert_eq!(o.lines.style, Style::Depth);
        assert_eq!(o.outline.offset_mm, 2.5);
        assert!(!o.silhouette);
        assert!(!o.mirror);
        f.insert("colour".into(), json!("red"));
        let e = PatternFlags::from_json(&f).unwrap_err();
        assert_eq!(e.exit_code(), 2);
        assert!(e.message.contains("--colour"), "{e}");
        f.remove("colour");
        f.insert("spacing".into(), json!([1, 2]));
        assert!(PatternFlags::from_json(&f).unwrap_err().message.contains("spacing: expected a number"));
    }
}
