//! The plate pattern: what the laser engraves and what it cuts, in plate millimetres, and its SVG
//! form.
//!
//! Coordinates are SVG user units of the pattern file, which are plate millimetres: x to the right,
//! y **down**, origin at the plate's top-left corner (the base tab is at the bottom, large y). The
//! G-code stage turns this into machine coordinates (y up) itself; see [`crate::plan`].
//!
//! The SVG written by [`write_svg`] is: `width="150mm" height="200mm" viewBox="0 0 150 200"` (one user
//! unit = 1 mm), no transforms, a group `id="engrave"` (stroke blue `#0000ff`) and a group `id="cut"`
//! (stroke red `#ff0000`), each polyline one `<path>` of absolute `M`/`L` commands with `Z` to close.
//! Inkscape opens it and LightBurn imports it by layer colour.
//!
//! [`parse_svg`] / [`load_svg`] read such a file back, and any other SVG a drawing program saves
//! (curves flattened, layers routed by group, class or stroke colour): see [`crate::svg_read`].

use crate::error::Result;
use crate::output::write_atomic;
pub use crate::svg_read::{load_svg, load_svg_with, parse_svg, parse_svg_with, SvgPattern, SvgReadOptions};
use glam::DVec2;
use std::io::Write;
use std::path::Path;

/// One polyline in plate mm; `closed` adds the segment from the last point back to the first.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Polyline {
    /// The vertices in drawing order (the first is not repeated at the end of a closed polyline).
    pub points: Vec<DVec2>,
    /// Whether the polyline returns from its last point to its first.
    pub closed: bool,
}

impl Polyline {
    /// An open polyline through `points`.
    pub fn open(points: Vec<DVec2>) -> Self {
        Self { points, closed: false }
    }

    /// A closed polyline (polygon) through `points`.
    pub fn closed(points: Vec<DVec2>) -> Self {
        Self { points, closed: true }
    }

    /// The straight segments, including the closing one of a closed polyline with 3+ points.
    pub fn segments(&self) -> impl Iterator<Item = [DVec2; 2]> + '_ {
        let n = self.points.len();
        let closing = if self.closed && n >= 3 { 1 } else { 0 };
        let count = n.saturating_sub(1) + closing;
        (0..count).map(move |i| [self.points[i], self.points[(i + 1) % n]])
    }

    /// Total length in mm.
    pub fn length(&self) -> f64 {
        self.segments().map(|[a, b]| a.distance(b)).sum()
    }
}

/// What the laser draws on one plate: engrave lines (low power, fast) and cut contours (the
/// outline, high power, slow), in plate mm (see the module doc for the axes).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Pattern {
    /// Engraved line art (any graph of lines; the planner reorders it freely).
    pub engrave: Vec<Polyline>,
    /// Cut contours, usually closed; each is cut as one stroke per pass.
    pub cut: Vec<Polyline>,
}

impl Pattern {
    /// Whether there is nothing to draw (no segment in either operation).
    pub fn is_empty(&self) -> bool {
        self.segment_count() == 0
    }

    /// Number of straight segments in both operations.
    pub fn segment_count(&self) -> usize {
        self.engrave.iter().chain(&self.cut).map(|p| p.segments().count()).sum()
    }

    /// `[xmin, ymin, xmax, ymax]` of every point, or `None` for a pattern without points.
    pub fn bounds(&self) -> Option<[f64; 4]> {
        bounds_of(self.engrave.iter().chain(&self.cut).flat_map(|p| p.points.iter().copied()))
    }
}

/// `[xmin, ymin, xmax, ymax]` of some points, `None` if there are none.
pub fn bounds_of(points: impl IntoIterator<Item = DVec2>) -> Option<[f64; 4]> {
    let mut b: Option<[f64; 4]> = None;
    for p in points {
        let r = b.get_or_insert([p.x, p.y, p.x, p.y]);
        r[0] = r[0].min(p.x);
        r[1] = r[1].min(p.y);
        r[2] = r[2].max(p.x);
        r[3] = r[3].max(p.y);
    }
    b
}

// ---------------------------------------------------------------------------------------------
// Writing

/// Writes `pattern` as the pattern SVG (see the module doc) for a plate of `plate_mm` = [w, h].
pub fn write_svg<W: Write>(w: &mut W, pattern: &Pattern, plate_mm: [f64; 2]) -> std::io::Result<()> {
    let [pw, ph] = plate_mm;
    writeln!(w, r#"<?xml version="1.0" encoding="UTF-8" standalone="no"?>"#)?;
    writeln!(
        w,
        r#"<svg xmlns="http://www.w3.org/2000/svg" version="1.1" width="{}mm" height="{}mm" viewBox="0 0 {} {}">"#,
        fmt_num(pw),
        fmt_num(ph),
        fmt_num(pw),
        fmt_num(ph)
    )?;
    for (id, colour, lines) in [("engrave", "#0000ff", &pattern.engrave), ("cut", "#ff0000", &pattern.cut)] {
        writeln!(w, r#"  <g id="{id}" fill="none" stroke="{colour}" stroke-width="0.1">"#)?;
        for line in lines.iter().filter(|l| l.points.len() >= 2) {
            write!(w, r#"    <path d=""#)?;
            for (i, p) in line.points.iter().enumerate() {
                let cmd = if i == 0 { "M" } else { " L" };
                write!(w, "{cmd}{} {}", fmt_num(p.x), fmt_num(p.y))?;
            }
            if line.closed {
                write!(w, " Z")?;
            }
            writeln!(w, r#""/>"#)?;
        }
        writeln!(w, "  </g>")?;
    }
    writeln!(w, "</svg>")
}

/// The pattern SVG as a string (see [`write_svg`]).
pub fn to_svg_string(pattern: &Pattern, plate_mm: [f64; 2]) -> String {
    let mut buf = Vec::new();
    write_svg(&mut buf, pattern, plate_mm).expect("writing to a Vec cannot fail");
    String::from_utf8(buf).expect("SVG is ASCII")
}

/// Writes the pattern SVG to `path` atomically (no partial file on error).
pub fn save_svg(path: &Path, pattern: &Pattern, plate_mm: [f64; 2]) -> Result<()> {
    write_atomic(path, |w| write_svg(w, pattern, plate_mm))
}

/// Fixed 3 decimals with trailing zeros trimmed (`12.5`, `0.001`, `150`), never an exponent.
fn fmt_num(v: f64) -> String {
    let s = format!("{:.3}", if v == 0.0 { 0.0 } else { v });
    let s = if s.contains('.') { s.trim_end_matches('0').trim_end_matches('.').to_string() } else { s };
    if s == "-0" {
        "0".to_string()
    } else {
        s
    }
}
