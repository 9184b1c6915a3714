//! The power × speed calibration test grid: geometry only (no G-code; the job writer turns the
//! strokes into a program).
//!
//! Power varies along X (one column per value), speed along Y (one row per value, the first value
//! at the top). Each cell is a square of hatch lines (engrave mode) or one short line (cut mode),
//! labelled below with its power and speed in a built-in single-stroke vector font ([`font`]).
//! An axis label names each axis and a title names the mode. Coordinates are machine work
//! coordinates in mm: X to the right, Y away from the operator, (0, 0) the corner of the work
//! area, so the whole grid must lie in `[0, W] × [0, H]` of the profile's `work_area_mm`.
//!
//! The layout keeps labels and cells apart by construction: every label sits in its own band
//! under its cell, the slot is as wide as the widest label, and axis labels live in their own
//! margins (the tests check it against a brute-force bounding-box comparison).

pub mod cut_model;

use crate::error::{Error, Result};
use crate::pattern::Polyline;
use crate::profile::{fmt_num, Profile};
use glam::DVec2;
use serde::{Serialize, Serializer};
use std::path::Path;

/// Strokes serialise as arrays of `[x, y]` points (the grid's JSON shape).
fn serialize_strokes<S: Serializer>(strokes: &[Polyline], out: S) -> std::result::Result<S::Ok, S::Error> {
    out.collect_seq(strokes.iter().map(|l| l.points.iter().map(|p| p.to_array()).collect::<Vec<_>>()))
}

/// What the grid tests.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum CalibrationMode {
    /// Squares of hatch lines: scoring/engraving power and speed.
    Engrave,
    /// Short lines: cutting power and speed (does it go through?).
    Cut,
}

/// Largest number of values along one axis (a 50 × 50 grid is already 2,500 cells).
pub const MAX_STEPS: usize = 50;

/// Parses `FROM:TO:STEPS` into STEPS values from FROM to TO inclusive, evenly spaced
/// (`20:100:5` → 20, 40, 60, 80, 100; TO may be below FROM). A single number gives that one
/// value; `STEPS = 1` needs FROM = TO. Values are rounded to 1e-6 so `0:100:4` gives 33.333333.
/// Errors (exit 2) name the spec and what is wrong.
pub fn parse_range(spec: &str) -> Result<Vec<f64>> {
    let bad = |why: &str| Error::input(format!("\"{spec}\": {why} (expected FROM:TO:STEPS, e.g. 20:100:5)"));
    let parts: Vec<&str> = spec.split(':').map(str::trim).collect();
    let number = |s: &str| {
        s.parse::<f64>().ok().filter(|v| v.is_finite()).ok_or_else(|| bad(&format!("\"{s}\" is not a number")))
    };
    match parts.as_slice() {
        [single] => Ok(vec![number(single)?]),
        [from, to, steps] => {
            let (from, to) = (number(from)?, number(to)?);
            let steps: usize = steps.parse().map_err(|_| bad(&format!("STEPS \"{steps}\" is not a whole number")))?;
            if steps == 0 || steps > MAX_STEPS {
                return Err(bad(&format!("STEPS must be from 1 to {MAX_STEPS}")));
            }
            if steps == 1 {
                return if from == to { Ok(vec![from]) } else { Err(bad("STEPS 1 needs FROM equal to TO")) };
            }
            let step = (to - from) / (steps - 1) as f64;
            Ok((0..steps).map(|i| round6(from + step * i as f64)).collect())
        }
        _ => Err(bad("wrong number of fields")),
    }
}

fn round6(v: f64) -> f64 {
    (v * 1e6).round() / 1e6
}

/// Everything that shapes a grid. Lengths in mm.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GridOptions {
    /// Engrave (hatched squares) or cut (short lines).
    pub mode: CalibrationMode,
    /// Power values, percent, one column each.
    pub power_pct: Vec<f64>,
    /// Speed values, mm/min, one row each.
    pub speed_mm_min: Vec<f64>,
    /// Side of a cell's square (engrave) or length of its line (cut).
    pub cell_mm: f64,
    /// Space between neighbouring slots and around the axis labels.
    pub gap_mm: f64,
    /// Height of the label characters.
    pub text_height_mm: f64,
    /// Distance between hatch lines in engrave mode.
    pub hatch_spacing_mm: f64,
    /// Where the grid's lower-left corner goes in the work area.
    pub origin_mm: [f64; 2],
}

impl GridOptions {
    /// Defaults for a material: 5 powers and 5 speeds from half to one and a half times the
    /// material's current values for `mode` (clamped to 100 % and the machine's max rate), 10 mm
    /// cells, 2 mm gaps and text, 0.25 mm hatch, 5 mm from the work area's corner.
    pub fn around(profile: &Profile, material: &str, mode: CalibrationMode) -> Result<GridOptions> {
        let m = profile.material(material)?;
        let op = match mode {
            CalibrationMode::Engrave => &m.engrave,
            CalibrationMode::Cut => &m.cut,
        };
        let spread = |v: f64, max: f64| -> Vec<f64> {
            let (lo, hi) = (v * 0.5, (v * 1.5).min(max));
            (0..5).map(|i| round6(lo + (hi - lo) * i as f64 / 4.0).round().max(1.0)).collect()
        };
        Ok(GridOptions {
            mode,
            power_pct: spread(op.power_pct, 100.0),
            speed_mm_min: spread(op.speed_mm_min, profile.max_feed_mm_min()),
            cell_mm: 10.0,
            gap_mm: 2.0,
            text_height_mm: 2.0,
            hatch_spacing_mm: 0.25,
            origin_mm: [5.0, 5.0],
        })
    }
}

/// One test cell.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Cell {
    /// Power, percent of `s_max`.
    pub power_pct: f64,
    /// Feed while burning, mm/min.
    pub speed_mm_min: f64,
    /// The cell's square `[x0, y0, x1, y1]` (in cut mode the line runs through its middle).
    pub square_mm: [f64; 4],
    /// The burn strokes (hatch lines alternate direction), each burnt at this cell's power/speed.
    #[serde(serialize_with = "serialize_strokes")]
    pub strokes: Vec<Polyline>,
    /// Total length of the strokes, mm (the writer multiplies by passes).
    pub burn_length_mm: f64,
}

/// One piece of text on the grid.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Label {
    /// The text as drawn (`60%`, `1800`, `POWER %`).
    pub text: String,
    /// The cell this label belongs to (index into `cells`), or `None` for axis labels and the title.
    pub cell: Option<usize>,
    /// The strokes of the characters.
    #[serde(serialize_with = "serialize_strokes")]
    pub strokes: Vec<Polyline>,
}

/// A laid-out test grid, ready for the G-code writer (and [`CalibrationGrid::to_svg`]).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CalibrationGrid {
    /// Engrave or cut.
    pub mode: CalibrationMode,
    /// The material whose passes and air assist apply.
    pub material: String,
    /// The power values (columns, left to right).
    pub power_pct: Vec<f64>,
    /// The speed values (rows, top to bottom).
    pub speed_mm_min: Vec<f64>,
    /// Row-major: row `r` (speed `r`), column `c` (power `c`) is `cells[r * power_pct.len() + c]`.
    pub cells: Vec<Cell>,
    /// Labels, axis labels and the title; burn them at `label_power_pct`/`label_speed_mm_min`.
    pub labels: Vec<Label>,
    /// Power for the labels: the material's engrave power, percent.
    pub label_power_pct: f64,
    /// Speed for the labels: the material's engrave speed, mm/min.
    pub label_speed_mm_min: f64,
    /// Passes of every cell: the material's passes for the mode.
    pub passes: u32,
    /// Whether the air assist is on for the cells (the material's setting for the mode).
    pub air_assist: bool,
    /// `[x0, y0, x1, y1]` of everything burnt, mm.
    pub bounds_mm: [f64; 4],
    /// The work area it was checked against, mm.
    pub work_area_mm: [f64; 2],
}

/// Lays out the grid for `material` of `profile`.
///
/// Errors (exit 2): an unknown material (listing the available ones), a power outside (0, 100],
/// a speed at or below 0 or above the machine's max rate, a non-positive cell, text or hatch size,
/// and a grid that does not fit the work area (naming the overflow in mm per axis).
pub fn build_grid(profile: &Profile, material: &str, opts: &GridOptions) -> Result<CalibrationGrid> {
    let m = profile.material(material)?;
    check_options(profile, opts)?;
    let op = match opts.mode {
        CalibrationMode::Engrave => &m.engrave,
        CalibrationMode::Cut => &m.cut,
    };
    let h = opts.text_height_mm;
    let g = opts.gap_mm;
    let c = opts.cell_mm;
    let power_text: Vec<String> = opts.power_pct.iter().map(|p| format!("{}%", label_number(*p))).collect();
    let speed_text: Vec<String> = opts.speed_mm_min.iter().map(|s| label_number(*s)).collect();
    let widest = power_text.iter().chain(&speed_text).map(|t| font::text_width(t, h)).fold(0.0, f64::max);
    // A slot: the cell's square on top, a band of two label lines under it.
    let slot_w = c.max(widest);
    let slot_h = c + 3.0 * h;
    let (cols, rows) = (opts.power_pct.len(), opts.speed_mm_min.len());
    let grid_w = cols as f64 * (slot_w + g) - g;
    let grid_h = rows as f64 * (slot_h + g) - g;
    let (x_title, y_title) = ("POWER %", "SPEED MM/MIN");
    let title = match opts.mode {
        CalibrationMode::Engrave => "ENGRAVE",
        CalibrationMode::Cut => "CUT",
    };
    let (x_title_w, y_title_w, title_w) =
        (font::text_width(x_title, h), font::text_width(y_title, h), font::text_width(title, h));
    // Margins: the Y axis label (rotated) in a strip on the left, the X axis label in a strip at
    // the bottom, the title on top.
    let x0 = h + g;
    let y0 = h + g;
    let column_h = grid_h.max(y_title_w);
    let width = x0 + grid_w.max(x_title_w).max(title_w);
    let height = y0 + column_h + g + h;
    let [ox, oy] = opts.origin_mm;
    check_work_area(profile, [ox, oy, ox + width, oy + height])?;

    let mut cells = Vec::with_capacity(rows * cols);
    let mut labels = Vec::with_capacity(2 * rows * cols + 3);
    for (r, &speed) in opts.speed_mm_min.iter().enumerate() {
        let slot_y = oy + y0 + (rows - 1 - r) as f64 * (slot_h + g);
        for (col, &power) in opts.power_pct.iter().enumerate() {
            let slot_x = ox + x0 + col as f64 * (slot_w + g);
            let sx = slot_x + (slot_w - c) / 2.0;
            let sy = slot_y + 3.0 * h;
            let square = [sx, sy, sx + c, sy + c];
            let strokes = match opts.mode {
                CalibrationMode::Engrave => hatch(square, opts.hatch_spacing_mm),
                CalibrationMode::Cut => {
                    vec![Polyline::open(vec![DVec2::new(sx, sy + c / 2.0), DVec2::new(sx + c, sy + c / 2.0)])]
                }
            };
            let burn_length_mm = strokes.iter().map(Polyline::length).sum();
            let index = cells.len();
            cells.push(Cell { power_pct: power, speed_mm_min: speed, square_mm: square, strokes, burn_length_mm });
            for (text, line_y) in [(&power_text[col], slot_y + 1.5 * h), (&speed_text[r], slot_y)] {
                let x = slot_x + (slot_w - font::text_width(text, h)) / 2.0;
                let strokes = font::text_strokes(text, [x, line_y], h)?;
                labels.push(Label { text: text.clone(), cell: Some(index), strokes });
            }
        }
    }
    // X axis label: centred under the columns when it fits, else from the first column.
    let x_label_x = ox + x0 + ((grid_w - x_title_w) / 2.0).max(0.0);
    labels.push(Label { text: x_title.into(), cell: None, strokes: font::text_strokes(x_title, [x_label_x, oy], h)? });
    // Y axis label: rotated a quarter turn counter-clockwise, reading upwards, in the left strip.
    let y_label_y = oy + y0 + ((grid_h - y_title_w) / 2.0).max(0.0);
    let rotated = font::text_strokes(y_title, [0.0, 0.0], h)?
        .into_iter()
        .map(|line| {
            Polyline::open(line.points.into_iter().map(|p| DVec2::new(ox + h - p.y, y_label_y + p.x)).collect())
        })
        .collect();
    labels.push(Label { text: y_title.into(), cell: None, strokes: rotated });
    let title_y = oy + y0 + column_h + g;
    labels.push(Label { text: title.into(), cell: None, strokes: font::text_strokes(title, [ox + x0, title_y], h)? });

    let bounds_mm = bounds(cells.iter().flat_map(|c| &c.strokes).chain(labels.iter().flat_map(|l| &l.strokes)));
    Ok(CalibrationGrid {
        mode: opts.mode,
        material: material.to_string(),
        power_pct: opts.power_pct.clone(),
        speed_mm_min: opts.speed_mm_min.clone(),
        cells,
        labels,
        label_power_pct: m.engrave.power_pct,
        label_speed_mm_min: m.engrave.speed_mm_min,
        passes: op.passes,
        air_assist: op.air_assist,
        bounds_mm,
        work_area_mm: profile.work_area_mm,
    })
}

fn check_options(profile: &Profile, opts: &GridOptions) -> Result<()> {
    if opts.power_pct.is_empty() || opts.speed_mm_min.is_empty() {
        return Err(Error::input("calibration grid needs at least one power and one speed"));
    }
    for &p in &opts.power_pct {
        if !(p > 0.0 && p <= 100.0) {
            return Err(Error::input(format!("--power: {} is out of range (more than 0 and at most 100)", fmt_num(p))));
        }
    }
    let max = profile.max_feed_mm_min();
    for &s in &opts.speed_mm_min {
        if s.is_nan() || s <= 0.0 {
            return Err(Error::input(format!("--speed: {} is out of range (more than 0)", fmt_num(s))));
        }
        if s > max {
            return Err(Error::input(format!(
                "--speed: {} mm/min is above the machine's max rate {} mm/min (profile {})",
                fmt_num(s),
                fmt_num(max),
                profile.name
            )));
        }
    }
    let positive =
        [("--cell", opts.cell_mm), ("text height", opts.text_height_mm), ("hatch spacing", opts.hatch_spacing_mm)];
    for (what, v) in positive {
        if !(v > 0.0 && v <= 1000.0) {
            return Err(Error::input(format!("{what}: {} mm is out of range (more than 0)", fmt_num(v))));
        }
    }
    if opts.gap_mm.is_nan() || opts.gap_mm < 0.0 {
        return Err(Error::input(format!("gap: {} mm must not be negative", fmt_num(opts.gap_mm))));
    }
    if opts.hatch_spacing_mm > opts.cell_mm {
        return Err(Error::input("hatch spacing is wider than the cell"));
    }
    Ok(())
}

/// Errors unless `b` lies in the work area, naming the overflow per axis.
fn check_work_area(profile: &Profile, b: [f64; 4]) -> Result<()> {
    let [wx, wy] = profile.work_area_mm;
    let over_x = (-b[0]).max(0.0) + (b[2] - wx).max(0.0);
    let over_y = (-b[1]).max(0.0) + (b[3] - wy).max(0.0);
    if over_x <= 1e-9 && over_y <= 1e-9 {
        return Ok(());
    }
    let mut over = Vec::new();
    if over_x > 1e-9 {
        over.push(format!("{over_x:.1} mm in X"));
    }
    if over_y > 1e-9 {
        over.push(format!("{over_y:.1} mm in Y"));
    }
    Err(Error::input(format!(
        "calibration grid is {:.1} x {:.1} mm at ({:.1}, {:.1}): it overflows the work area {} x {} mm of {} by {} \
         (use fewer steps or a smaller --cell)",
        b[2] - b[0],
        b[3] - b[1],
        b[0],
        b[1],
        fmt_num(wx),
        fmt_num(wy),
        profile.name,
        over.join(" and ")
    )))
}

/// Horizontal hatch lines filling `square`, `spacing` apart, centred vertically, alternating
/// direction so the head does not travel back across the cell after each line.
fn hatch(square: [f64; 4], spacing: f64) -> Vec<Polyline> {
    let [x0, y0, x1, y1] = square;
    let n = ((y1 - y0) / spacing + 1e-9).floor() as usize + 1;
    let first = y0 + ((y1 - y0) - (n - 1) as f64 * spacing) / 2.0;
    (0..n)
        .map(|k| {
            let y = first + k as f64 * spacing;
            let (a, b) = (DVec2::new(x0, y), DVec2::new(x1, y));
            Polyline::open(if k % 2 == 0 { vec![a, b] } else { vec![b, a] })
        })
        .collect()
}

/// `[x0, y0, x1, y1]` of every point of `lines`.
pub fn bounds<'a>(lines: impl IntoIterator<Item = &'a Polyline>) -> [f64; 4] {
    let mut b = [f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY];
    for p in lines.into_iter().flat_map(|l| &l.points) {
        b = [b[0].min(p.x), b[1].min(p.y), b[2].max(p.x), b[3].max(p.y)];
    }
    b
}

/// A value as a label shows it: at most one decimal, no trailing `.0` (`33.3`, `1800`).
pub fn label_number(v: f64) -> String {
    let s = format!("{:.1}", v);
    s.strip_suffix(".0").map(str::to_string).unwrap_or(s)
}

impl CalibrationGrid {
    /// Every label stroke, flattened.
    pub fn label_strokes(&self) -> impl Iterator<Item = &Polyline> {
        self.labels.iter().flat_map(|l| &l.strokes)
    }

    /// The grid as a plate pattern in the work area's SVG frame (y down: the machine's Y points
    /// away from the operator, so y becomes `H - y`): the cells are cut (cut mode) or engraved
    /// (engrave mode), the labels engraved. The calibration SVG is this pattern written by the
    /// pattern's own writer, so `edgelit gcode grid.svg` reads it back like any pattern.
    pub fn to_pattern(&self) -> crate::pattern::Pattern {
        use crate::pattern::Pattern;
        let h = self.work_area_mm[1];
        let to_line = |l: &Polyline| Polyline::open(l.points.iter().map(|p| DVec2::new(p.x, h - p.y)).collect());
        let cells: Vec<Polyline> = self.cells.iter().flat_map(|c| &c.strokes).map(to_line).collect();
        let mut engrave: Vec<Polyline> = self.label_strokes().map(to_line).collect();
        let mut cut = Vec::new();
        match self.mode {
            CalibrationMode::Engrave => engrave.extend(cells),
            CalibrationMode::Cut => cut = cells,
        }
        Pattern { engrave, cut }
    }

    /// An SVG of the work area with the grid on it ([`CalibrationGrid::to_pattern`] through
    /// [`crate::pattern::write_svg`]): `width="Wmm" height="Hmm"` and a matching
    /// `viewBox="0 0 W H"` (1 user unit = 1 mm), no transforms, groups `engrave` (blue) and `cut`
    /// (red).
    pub fn to_svg(&self) -> String {
        crate::pattern::to_svg_string(&self.to_pattern(), self.work_area_mm)
    }

    /// Writes [`CalibrationGrid::to_svg`] to `path` atomically.
    pub fn write_svg(&self, path: &Path) -> Result<()> {
        crate::pattern::save_svg(path, &self.to_pattern(), self.work_area_mm)
    }
}

/// A built-in single-stroke vector font for the grid's labels: digits, `%`, `.`, `-`, `/`, `:`,
/// space and the capitals A C D E G I M N O P R S T U V W. Every glyph is drawn on a 4 × 6 grid
/// (cap height 6 units), monospaced with an advance of 6 units; scaled so the cap height is the
/// requested height in mm.
pub mod font {
    use crate::error::{Error, Result};

    use super::Polyline;
    use glam::DVec2;

    /// Glyph width in font units (the cap height is 6).
    const GLYPH_W: f64 = 4.0;
    /// Advance from one character to the next, font units.
    const ADVANCE: f64 = 6.0;
    const CAP: f64 = 6.0;

    /// The strokes of one character in font units, or `None` if the font lacks it.
    fn glyph(c: char) -> Option<&'static [&'static [(f64, f64)]]> {
        Some(match c {
            '0' => &[
                &[(1., 0.), (0., 1.), (0., 5.), (1., 6.), (3., 6.), (4., 5.), (4., 1.), (3., 0.), (1., 0.)],
                &[(1., 1.), (3., 5.)],
            ],
            '1' => &[&[(1., 5.), (2., 6.), (2., 0.)], &[(1., 0.), (3., 0.)]],
            '2' => &[&[(0., 5.), (1., 6.), (3., 6.), (4., 5.), (4., 4.), (0., 0.), (4., 0.)]],
            '3' => &[
                &[(0., 5.), (1., 6.), (3., 6.), (4., 5.), (4., 4.), (3., 3.), (1., 3.)],
                &[(3., 3.), (4., 2.), (4., 1.), (3., 0.), (1., 0.), (0., 1.)],
            ],
            '4' => &[&[(3., 0.), (3., 6.), (0., 2.), (4., 2.)]],
            '5' => &[&[(4., 6.), (0., 6.), (0., 3.), (3., 3.), (4., 2.), (4., 1.), (3., 0.), (0., 0.)]],
            '6' => &[&[
                (4., 5.),
                (3., 6.),
                (1., 6.),
                (0., 5.),
                (0., 1.),
                (1., 0.),
                (3., 0.),
                (4., 1.),
                (4., 2.),
                (3., 3.),
                (0., 3.),
            ]],
            '7' => &[&[(0., 6.), (4., 6.), (1., 0.)]],
            '8' => &[&[
                (1., 3.),
                (0., 4.),
                (0., 5.),
                (1., 6.),
                (3., 6.),
                (4., 5.),
                (4., 4.),
                (3., 3.),
                (1., 3.),
                (0., 2.),
                (0., 1.),
                (1., 0.),
                (3., 0.),
                (4., 1.),
                (4., 2.),
                (3., 3.),
            ]],
            '9' => &[&[
                (4., 3.),
                (1., 3.),
                (0., 4.),
                (0., 5.),
                (1., 6.),
                (3., 6.),
                (4., 5.),
                (4., 1.),
                (3., 0.),
                (1., 0.),
                (0., 1.),
            ]],
            '%' => &[
                &[(0., 0.), (4., 6.)],
                &[(0., 6.), (1., 6.), (1., 5.), (0., 5.), (0., 6.)],
                &[(3., 1.), (4., 1.), (4., 0.), (3., 0.), (3., 1.)],
            ],
            '.' => &[&[(1.5, 0.), (2.5, 0.), (2.5, 1.), (1.5, 1.), (1.5, 0.)]],
            '-' => &[&[(0.5, 3.), (3.5, 3.)]],
            '/' => &[&[(0., 0.), (4., 6.)]],
            ':' => &[
                &[(1.5, 0.), (2.5, 0.), (2.5, 1.), (1.5, 1.), (1.5, 0.)],
                &[(1.5, 4.), (2.5, 4.), (2.5, 5.), (1.5, 5.), (1.5, 4.)],
            ],
            ' ' => &[],
            'A' => &[&[(0., 0.), (0., 4.), (2., 6.), (4., 4.), (4., 0.)], &[(0., 3.), (4., 3.)]],
            'C' => &[&[(4., 5.), (3., 6.), (1., 6.), (0., 5.), (0., 1.), (1., 0.), (3., 0.), (4., 1.)]],
            'D' => &[&[(0., 0.), (0., 6.), (2., 6.), (4., 4.), (4., 2.), (2., 0.), (0., 0.)]],
            'E' => &[&[(4., 6.), (0., 6.), (0., 0.), (4., 0.)], &[(0., 3.), (3., 3.)]],
            'G' => {
                &[&[(4., 5.), (3., 6.), (1., 6.), (0., 5.), (0., 1.), (1., 0.), (3., 0.), (4., 1.), (4., 3.), (2., 3.)]]
            }
            'I' => &[&[(2., 0.), (2., 6.)], &[(1., 0.), (3., 0.)], &[(1., 6.), (3., 6.)]],
            'M' => &[&[(0., 0.), (0., 6.), (2., 3.), (4., 6.), (4., 0.)]],
            'N' => &[&[(0., 0.), (0., 6.), (4., 0.), (4., 6.)]],
            'O' => &[&[(1., 0.), (0., 1.), (0., 5.), (1., 6.), (3., 6.), (4., 5.), (4., 1.), (3., 0.), (1., 0.)]],
            'P' => &[&[(0., 0.), (0., 6.), (3., 6.), (4., 5.), (4., 4.), (3., 3.), (0., 3.)]],
            'R' => &[&[(0., 0.), (0., 6.), (3., 6.), (4., 5.), (4., 4.), (3., 3.), (0., 3.)], &[(2., 3.), (4., 0.)]],
            'S' => &[&[
                (4., 5.),
                (3., 6.),
                (1., 6.),
                (0., 5.),
                (0., 4.),
                (1., 3.),
                (3., 3.),
                (4., 2.),
                (4., 1.),
                (3., 0.),
                (1., 0.),
                (0., 1.),
            ]],
            'T' => &[&[(0., 6.), (4., 6.)], &[(2., 6.), (2., 0.)]],
            'U' => &[&[(0., 6.), (0., 1.), (1., 0.), (3., 0.), (4., 1.), (4., 6.)]],
            'V' => &[&[(0., 6.), (2., 0.), (4., 6.)]],
            'W' => &[&[(0., 6.), (1., 0.), (2., 4.), (3., 0.), (4., 6.)]],
            _ => return None,
        })
    }

    /// The characters the font can draw.
    pub const CHARSET: &str = "0123456789%.-/: ACDEGIMNOPRSTUVW";

    /// Width of `text` at cap height `height` mm: from the left edge of the first glyph to the
    /// right edge of the last (0 for empty text).
    pub fn text_width(text: &str, height: f64) -> f64 {
        let n = text.chars().count();
        if n == 0 {
            0.0
        } else {
            ((n - 1) as f64 * ADVANCE + GLYPH_W) * height / CAP
        }
    }

    /// The strokes of `text` with its baseline's left end at `origin` and cap height `height` mm.
    /// Every stroke lies within `[x, x + text_width] × [y, y + height]`. Error (exit 2) for a
    /// character the font lacks, naming it and the supported set.
    pub fn text_strokes(text: &str, origin: [f64; 2], height: f64) -> Result<Vec<Polyline>> {
        let scale = height / CAP;
        let mut out = Vec::new();
        for (i, c) in text.chars().enumerate() {
            let strokes = glyph(c).ok_or_else(|| {
                Error::input(format!("no glyph for '{c}' in the calibration font (it has: {CHARSET})"))
            })?;
            let x = origin[0] + i as f64 * ADVANCE * scale;
            for stroke in strokes {
                out.push(Polyline::open(
                    stroke.iter().map(|&(u, v)| DVec2::new(x + u * scale, origin[1] + v * scale)).collect(),
                ));
            }
        }
        Ok(out)
    }
}

/// The calibration program: labels first (at the material's engrave settings), then every cell
/// with its own power and speed (its passes from the material; cut lines go back and forth), all
/// through the job writer, so the program obeys the same dialect and safety rules as a lamp job.
/// Returns the program lines and the estimated motion time (s) from the GRBL planner model.
pub fn calibration_program(
    grid: &CalibrationGrid,
    settings: &crate::gcode::JobSettings,
    source: &str,
) -> Result<(Vec<String>, crate::plan::estimate::Estimate)> {
    use crate::gcode::writer::{header_lines, write_layers, Header, Layer, PassOrder};
    use crate::gcode::OperationSettings;
    use glam::DVec3;
    settings.validate()?;
    let label_op = OperationSettings {
        power_pct: grid.label_power_pct,
        speed_mm_min: grid.label_speed_mm_min,
        passes: 1,
        z_step_mm: None,
        air_assist: false,
    };
    let labels: Vec<Polyline> = grid.label_strokes().cloned().collect();
    let base = match grid.mode {
        CalibrationMode::Engrave => &settings.engrave,
        CalibrationMode::Cut => &settings.cut,
    };
    let cell_ops: Vec<(OperationSettings, Vec<Polyline>)> = grid
        .cells
        .iter()
        .map(|c| {
            let op = OperationSettings {
                power_pct: c.power_pct,
                speed_mm_min: c.speed_mm_min,
                passes: grid.passes,
                z_step_mm: base.z_step_mm,
                air_assist: grid.air_assist,
            };
            (op, c.strokes.clone())
        })
        .collect();
    let mut layers = vec![Layer { op: &label_op, strokes: &labels, passes: PassOrder::WholeLayer }];
    let order = match grid.mode {
        CalibrationMode::Engrave => PassOrder::WholeLayer,
        CalibrationMode::Cut => PassOrder::PerStroke,
    };
    layers.extend(cell_ops.iter().map(|(op, strokes)| Layer { op, strokes, passes: order }));
    let body = write_layers(&layers, settings, DVec3::ZERO);
    let estimate = crate::plan::estimate::estimate(&body.motions, DVec3::ZERO, &settings.machine_limits());
    let header = Header {
        source,
        profile: &settings.profile,
        material: &settings.material,
        bounds: grid.bounds_mm,
        estimate,
        strokes: body.strokes,
        travel_mm: body.travel_mm,
        settings,
    };
    let mut lines = header_lines(&header);
    lines.extend(body.lines);
    Ok((lines, estimate))
}

/// How close a burned move's ends must be to a cell's square to count as that cell's, mm: the
/// mock moves in whole steps (250 steps/mm on the K40: 0.004 mm) and the program has 3 decimals.
pub const CELL_TOLERANCE_MM: f64 = 0.01;

/// What one cell received when the grid ran on the simulated engraver.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CellRun {
    /// The cell's power, percent.
    pub power_pct: f64,
    /// The cell's speed, mm/min.
    pub speed_mm_min: f64,
    /// Energy per mm of path of the cell's burned moves, J/mm
    /// ([`cut_model::CutModel::energy_per_mm`]), averaged over the moves weighted by their length
    /// (one pass; 0 when nothing burned).
    pub energy_j_per_mm: f64,
    /// Energy delivered per mm of the cell's programmed line over all its passes, J/mm: the sum
    /// of energy × length of its moves over [`Cell::burn_length_mm`]. What cuts (or not).
    pub deposited_j_per_mm: f64,
    /// Length of the cell's burned moves, mm (passes included).
    pub burned_mm: f64,
    /// Burned moves inside the cell's square.
    pub moves: usize,
    /// Whether the cut-through model cuts through: `deposited_j_per_mm` at or above
    /// [`cut_model::CutModel::cut_through_j_per_mm`].
    pub cut_through: bool,
}

/// Every cell's [`CellRun`] and what burned outside all cells (the labels).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GridRun {
    /// One per cell, in the grid's order (row-major: speed rows, power columns).
    pub cells: Vec<CellRun>,
    /// Burned length outside every cell's square (labels, axis labels, title), mm.
    pub label_burned_mm: f64,
    /// Burned moves outside every cell's square.
    pub label_moves: usize,
}

/// Assigns `burns` (the mock's burn log) to the grid's cells by position: a move belongs to the
/// cell whose `square_mm` (grown by [`CELL_TOLERANCE_MM`]) holds both its ends; the rest are the
/// labels' and are not counted in any cell. Each cell's energy is judged with `material`.
pub fn grid_run(grid: &CalibrationGrid, burns: &[mock_device::BurnRecord], material: &cut_model::CutModel) -> GridRun {
    let t = CELL_TOLERANCE_MM;
    let inside =
        |sq: &[f64; 4], p: &[f64; 3]| p[0] >= sq[0] - t && p[0] <= sq[2] + t && p[1] >= sq[1] - t && p[1] <= sq[3] + t;
    // Per cell: (length, energy × length, moves).
    let mut acc = vec![(0.0f64, 0.0f64, 0usize); grid.cells.len()];
    let (mut label_burned_mm, mut label_moves) = (0.0, 0);
    for b in burns {
        let length = b.length();
        match grid.cells.iter().position(|c| inside(&c.square_mm, &b.from) && inside(&c.square_mm, &b.to)) {
            Some(i) => {
                acc[i].0 += length;
                acc[i].1 += material.energy_per_mm(b) * length;
                acc[i].2 += 1;
            }
            None => {
                label_burned_mm += length;
                label_moves += 1;
            }
        }
    }
    let cells = grid
        .cells
        .iter()
        .zip(acc)
        .map(|(c, (length, energy, moves))| {
            let deposited = if c.burn_length_mm > 0.0 { energy / c.burn_length_mm } else { 0.0 };
            CellRun {
                power_pct: c.power_pct,
                speed_mm_min: c.speed_mm_min,
                energy_j_per_mm: if length > 0.0 { energy / length } else { 0.0 },
                deposited_j_per_mm: deposited,
                burned_mm: length,
                moves,
                cut_through: moves > 0 && material.cuts_through(deposited),
            }
        })
        .collect();
    GridRun { cells, label_burned_mm, label_moves }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_run_counts_only_burns_inside_a_cell_and_sums_passes() {
        use cut_model::CutModel as Material;
        let p = default_profile();
        let grid = build_grid(&p, crate::profile::DEFAULT_MATERIAL, &options(CalibrationMode::Cut, "20:100:2", "300"))
            .unwrap();
        let burn = |from: [f64; 2], to: [f64; 2], s: f64, feed: f64| mock_device::BurnRecord {
            from: [from[0], from[1], 0.0],
            to: [to[0], to[1], 0.0],
            s,
            feed,
            mode: "M4".into(),
            t0: 0.0,
            t1: 1.0,
        };
        let line = |c: &Cell| {
            let y = (c.square_mm[1] + c.square_mm[3]) / 2.0;
            ([c.square_mm[0], y], [c.square_mm[2], y])
        };
        let (a0, a1) = line(&grid.cells[0]);
        let (b0, b1) = line(&grid.cells[1]);
        let mid = [(b0[0] + b1[0]) / 2.0, b0[1]];
        let label = &grid.labels[0].strokes[0];
        let burns = vec![
            // Cell 0: 20 % of 40 W at 5 mm/s = 1.6 J/mm, once.
            burn(a0, a1, 200.0, 300.0),
            // Cell 1: 100 % at 5 mm/s = 8 J/mm, its line in two moves, then a second pass.
            burn(b0, mid, 1000.0, 300.0),
            burn(mid, b1, 1000.0, 300.0),
            burn(b1, b0, 1000.0, 300.0),
            // A label stroke and a move from cell 0 into cell 1: no cell's.
            burn(label.points[0].to_array(), label.points[1].to_array(), 150.0, 1800.0),
            burn(a1, b0, 1000.0, 300.0),
        ];
        let m = Material::default();
        let run = grid_run(&grid, &burns, &m);
        let c = grid.cells[0].burn_length_mm;
        assert_eq!(run.cells[0].moves, 1);
        assert!((run.cells[0].energy_j_per_mm - 1.6).abs() < 1e-12);
        assert!(!run.cells[0].cut_through, "1.6 J/mm < 3.6 J/mm for 3 mm");
        assert_eq!(run.cells[1].moves, 3);
        assert!((run.cells[1].burned_mm - 2.0 * c).abs() < 1e-9);
        assert!((run.cells[1].energy_j_per_mm - 8.0).abs() < 1e-12);
        assert!((run.cells[1].deposited_j_per_mm - 16.0).abs() < 1e-9, "two passes deposit twice");
        assert!(run.cells[1].cut_through);
        assert_eq!(run.label_moves, 2);
    }

    fn default_profile() -> Profile {
        Profile::load(crate::profile::DEFAULT_PROFILE, None).unwrap()
    }

    fn options(mode: CalibrationMode, power: &str, speed: &str) -> GridOptions {
        let p = default_profile();
        let mut o = GridOptions::around(&p, crate::profile::DEFAULT_MATERIAL, mode).unwrap();
        o.power_pct = parse_range(power).unwrap();
        o.speed_mm_min = parse_range(speed).unwrap();
        o
    }

    fn overlaps(a: [f64; 4], b: [f64; 4]) -> bool {
        a[0] < b[2] && b[0] < a[2] && a[1] < b[3] && b[1] < a[3]
    }

    /// Brute force over every pair: cells, labels and the work area.
    fn assert_layout_is_clean(grid: &CalibrationGrid) {
        let [wx, wy] = grid.work_area_mm;
        let all = grid.cells.iter().flat_map(|c| &c.strokes).chain(grid.label_strokes());
        for p in all.flat_map(|l| &l.points) {
            assert!(p[0] >= 0.0 && p[0] <= wx && p[1] >= 0.0 && p[1] <= wy, "{p:?} outside the work area");
        }
        let label_boxes: Vec<[f64; 4]> = grid.labels.iter().map(|l| bounds(&l.strokes)).collect();
        for (i, cell) in grid.cells.iter().enumerate() {
            let sq = cell.square_mm;
            for p in cell.strokes.iter().flat_map(|l| &l.points) {
                assert!(p[0] >= sq[0] - 1e-9 && p[0] <= sq[2] + 1e-9 && p[1] >= sq[1] - 1e-9 && p[1] <= sq[3] + 1e-9);
            }
            for (j, other) in grid.cells.iter().enumerate().skip(i + 1) {
                assert!(!overlaps(sq, other.square_mm), "cells {i} and {j} overlap");
            }
            for (l, b) in grid.labels.iter().zip(&label_boxes) {
                assert!(!overlaps(sq, *b), "label {:?} overlaps cell {i}", l.text);
            }
        }
        for i in 0..label_boxes.len() {
            for j in i + 1..label_boxes.len() {
                let (a, b) = (&grid.labels[i], &grid.labels[j]);
                assert!(!overlaps(label_boxes[i], label_boxes[j]), "labels {:?} and {:?} overlap", a.text, b.text);
            }
        }
        // Each cell's labels say its values and sit right under it.
        for (i, cell) in grid.cells.iter().enumerate() {
            let mine: Vec<&Label> = grid.labels.iter().filter(|l| l.cell == Some(i)).collect();
            let texts: Vec<&str> = mine.iter().map(|l| l.text.as_str()).collect();
            assert_eq!(texts, vec![format!("{}%", label_number(cell.power_pct)), label_number(cell.speed_mm_min)]);
            for l in mine {
                let b = bounds(&l.strokes);
                assert!(b[3] < cell.square_mm[1], "label above its cell's bottom");
                let centre = (b[0] + b[2]) / 2.0;
                assert!(centre > cell.square_mm[0] && centre < cell.square_mm[2], "label not under its cell");
            }
        }
    }

    #[test]
    fn range_gives_steps_values_inclusive() {
        assert_eq!(parse_range("20:100:5").unwrap(), vec![20.0, 40.0, 60.0, 80.0, 100.0]);
        assert_eq!(parse_range("300:100:3").unwrap(), vec![300.0, 200.0, 100.0]);
        assert_eq!(parse_range("0:100:4").unwrap(), vec![0.0, 33.333333, 66.666667, 100.0]);
        assert_eq!(parse_range("42").unwrap(), vec![42.0]);
        assert_eq!(parse_range("5:5:1").unwrap(), vec![5.0]);
    }

    #[test]
    fn range_errors_say_what_is_wrong() {
        let e = |s: &str| parse_range(s).unwrap_err().message;
        assert_eq!(e("20:100"), "\"20:100\": wrong number of fields (expected FROM:TO:STEPS, e.g. 20:100:5)");
        assert_eq!(e("a:100:5"), "\"a:100:5\": \"a\" is not a number (expected FROM:TO:STEPS, e.g. 20:100:5)");
        assert_eq!(e("20:100:0"), "\"20:100:0\": STEPS must be from 1 to 50 (expected FROM:TO:STEPS, e.g. 20:100:5)");
        assert_eq!(
            e("20:100:2.5"),
            "\"20:100:2.5\": STEPS \"2.5\" is not a whole number (expected FROM:TO:STEPS, e.g. 20:100:5)"
        );
        assert_eq!(
            e("20:100:1"),
            "\"20:100:1\": STEPS 1 needs FROM equal to TO (expected FROM:TO:STEPS, e.g. 20:100:5)"
        );
        assert_eq!(parse_range("1:2:51").unwrap_err().exit_code(), 2);
    }

    #[test]
    fn every_glyph_stays_in_its_box_and_has_strokes() {
        for c in font::CHARSET.chars() {
            let s = c.to_string();
            let strokes = font::text_strokes(&s, [10.0, 20.0], 3.0).unwrap();
            assert_eq!(strokes.is_empty(), c == ' ', "{c:?}");
            for p in strokes.iter().flat_map(|l| &l.points) {
                assert!(p[0] >= 10.0 && p[0] <= 10.0 + font::text_width(&s, 3.0) + 1e-12, "{c:?} {p:?}");
                assert!(p[1] >= 20.0 && p[1] <= 23.0 + 1e-12, "{c:?} {p:?}");
            }
        }
        assert_eq!(font::text_width("1800", 3.0), (3.0 * 6.0 + 4.0) * 0.5);
        let e = font::text_strokes("60x", [0.0, 0.0], 2.0).unwrap_err();
        assert_eq!(e.message, "no glyph for 'x' in the calibration font (it has: 0123456789%.-/: ACDEGIMNOPRSTUVW)");
    }

    #[test]
    fn default_engrave_grid_is_hatched_labelled_and_clean() {
        let p = default_profile();
        let o = GridOptions::around(&p, "acrylic-3mm-cast", CalibrationMode::Engrave).unwrap();
        // Around 15 % and 1800 mm/min.
        assert_eq!(o.power_pct, vec![8.0, 11.0, 15.0, 19.0, 23.0]);
        assert_eq!(o.speed_mm_min, vec![900.0, 1350.0, 1800.0, 2250.0, 2700.0]);
        let g = build_grid(&p, "acrylic-3mm-cast", &o).unwrap();
        assert_eq!(g.cells.len(), 25);
        assert_eq!(g.labels.len(), 2 * 25 + 3);
        assert_eq!((g.passes, g.air_assist, g.label_power_pct, g.label_speed_mm_min), (1, false, 15.0, 1800.0));
        // 10 mm square, 0.25 mm spacing: 41 lines of 10 mm, counted by hand.
        for c in &g.cells {
            assert_eq!(c.strokes.len(), 41);
            assert!((c.burn_length_mm - 410.0).abs() < 1e-9);
            assert_eq!(c.square_mm[2] - c.square_mm[0], 10.0);
        }
        // Row-major, first speed on top, powers left to right.
        assert_eq!((g.cells[1].power_pct, g.cells[1].speed_mm_min), (11.0, 900.0));
        assert!(g.cells[0].square_mm[1] > g.cells[5].square_mm[1]);
        assert!(g.cells[0].square_mm[0] < g.cells[1].square_mm[0]);
        assert_layout_is_clean(&g);
        assert!(g.bounds_mm[0] >= 5.0 && g.bounds_mm[1] >= 5.0);
    }

    #[test]
    fn grids_of_many_shapes_stay_clean() {
        let cases = [
            (CalibrationMode::Engrave, "20:100:5", "600:3000:5", 10.0, 2.0),
            (CalibrationMode::Cut, "60:90:4", "120:480:7", 8.0, 2.0),
            (CalibrationMode::Cut, "50", "300", 5.0, 1.5),
            (CalibrationMode::Engrave, "0.5:99.5:3", "18000:24000:2", 6.0, 2.5),
            (CalibrationMode::Engrave, "10:100:10", "1000", 4.0, 1.0),
        ];
        for (mode, power, speed, cell, text) in cases {
            let mut o = options(mode, power, speed);
            o.cell_mm = cell;
            o.text_height_mm = text;
            let g = build_grid(&default_profile(), "acrylic-3mm-cast", &o).unwrap();
            assert_eq!(g.cells.len(), g.power_pct.len() * g.speed_mm_min.len());
            if mode == CalibrationMode::Cut {
                assert!(g.cells.iter().all(|c| c.strokes.len() == 1 && (c.burn_length_mm - cell).abs() < 1e-9));
                assert!(g.air_assist, "the material's cut uses air assist");
            }
            assert_layout_is_clean(&g);
        }
    }

    #[test]
    fn grid_outside_the_work_area_names_the_overflow() {
        let p = default_profile();
        let mut o = options(CalibrationMode::Engrave, "4:100:25", "600:3000:5");
        // Computed by hand: width = 2 mm Y-label strip + 2 mm gap + 25 slots of 10 mm with 2 mm gaps;
        // height = 4 mm X-label band + 5 slots of (10 mm cell + 3 x 2 mm label band) with 2 mm gaps + 4 mm title.
        let (width, height) = (2.0 + 2.0 + 25.0 * 12.0 - 2.0, 4.0 + 5.0 * 18.0 - 2.0 + 4.0);
        assert_eq!((width, height), (302.0, 96.0));
        let e = build_grid(&p, "acrylic-3mm-cast", &o).map(|_| ()).unwrap_err();
        assert_eq!(e.exit_code(), 2);
        assert_eq!(
            e.message,
            "calibration grid is 302.0 x 96.0 mm at (5.0, 5.0): it overflows the work area 300 x 200 mm of \
             grbl-1.1-co2-40w by 7.0 mm in X (use fewer steps or a smaller --cell)"
        );
        o.power_pct = vec![50.0];
        o.origin_mm = [-3.0, 190.0];
        let e = build_grid(&p, "acrylic-3mm-cast", &o).map(|_| ()).unwrap_err().message;
        assert!(e.contains("by 3.0 mm in X and 86.0 mm in Y"), "{e}");
    }

    #[test]
    fn first_grid_that_fits_does_fit() {
        // 20 columns: 242 mm wide, at x = 5 mm that ends at 247 mm < 300 mm.
        let o = options(CalibrationMode::Engrave, "5:100:20", "600:3000:5");
        let g = build_grid(&default_profile(), "acrylic-3mm-cast", &o).unwrap();
        assert_eq!(g.bounds_mm, [5.0, 5.0, 247.0, 101.0]);
    }

    #[test]
    fn bad_values_are_refused() {
        let p = default_profile();
        let o = options(CalibrationMode::Cut, "50:120:3", "300");
        assert_eq!(
            build_grid(&p, "acrylic-3mm-cast", &o).map(|_| ()).unwrap_err().message,
            "--power: 120 is out of range (more than 0 and at most 100)"
        );
        let o = options(CalibrationMode::Cut, "50", "20000:30000:2");
        assert_eq!(
            build_grid(&p, "acrylic-3mm-cast", &o).map(|_| ()).unwrap_err().message,
            "--speed: 30000 mm/min is above the machine's max rate 24000 mm/min (profile grbl-1.1-co2-40w)"
        );
        let o = options(CalibrationMode::Cut, "50", "300");
        assert!(build_grid(&p, "pmma", &o).map(|_| ()).unwrap_err().message.contains("no material named \"pmma\""));
        let mut o = options(CalibrationMode::Engrave, "50", "300");
        o.cell_mm = 0.0;
        assert_eq!(
            build_grid(&p, "acrylic-3mm-cast", &o).map(|_| ()).unwrap_err().message,
            "--cell: 0 mm is out of range (more than 0)"
        );
    }

    #[test]
    fn svg_is_in_mm_without_transforms_and_flips_y() {
        let o = options(CalibrationMode::Cut, "60:80:2", "300");
        let g = build_grid(&default_profile(), "acrylic-3mm-cast", &o).unwrap();
        let svg = g.to_svg();
        assert!(svg.contains(r#"width="300mm" height="200mm" viewBox="0 0 300 200""#), "{svg}");
        assert!(!svg.contains("transform"));
        let strokes = g.cells.iter().map(|c| c.strokes.len()).sum::<usize>() + g.label_strokes().count();
        assert_eq!(svg.matches("<path").count(), strokes);
        // Read back by the pattern reader: the cut cells (y flipped) and the labels.
        let back = crate::pattern::parse_svg(&svg).unwrap().pattern;
        assert_eq!(back.cut.len(), g.cells.iter().map(|c| c.strokes.len()).sum::<usize>());
        assert_eq!(back.engrave.len(), g.label_strokes().count());
        let line = &g.cells[0].strokes[0];
        let first = back.cut[0].points[0];
        assert!(
            (first.x - line.points[0].x).abs() < 1e-3 && (first.y - (200.0 - line.points[0].y)).abs() < 1e-3,
            "{first}"
        );
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("grid.svg");
        g.write_svg(&path).unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), svg);
    }
}
