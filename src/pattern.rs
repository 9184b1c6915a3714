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
//! [`parse_svg`] reads such a file back, also after editing in Inkscape: a small tolerant reader for
//! exactly the subset that can carry line art — `<path>` with `M L H V Z` (absolute and relative),
//! `<polyline>`, `<polygon>`, `<line>`, `<rect>` — with `transform` attributes and a `viewBox` to mm
//! mapping honoured. Curves and other shapes in a classified group are an error that says how to
//! flatten them. An element is engrave or cut by its nearest enclosing group whose `id` (or
//! `inkscape:label`) is `engrave`/`cut`; failing that, by its (inherited) stroke colour: blue is
//! engrave, red is cut. A missing or empty cut group is valid (an engrave-only job); a file with
//! neither group nor colour is an error.

use crate::error::{Context, Error, Result};
use crate::output::write_atomic;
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

// ---------------------------------------------------------------------------------------------
// Reading

/// A pattern read from an SVG file, with the document size if it gave one.
#[derive(Debug, Clone, PartialEq)]
pub struct SvgPattern {
    /// The engrave and cut polylines, in mm.
    pub pattern: Pattern,
    /// `[width, height]` of the document in mm (the plate), when `width`/`height` or a `viewBox` say.
    pub size_mm: Option<[f64; 2]>,
    /// Drawable elements that were neither engrave nor cut (other colours outside the groups).
    pub ignored_elements: usize,
}

/// Reads a pattern SVG from `path`; errors name the path and the line.
pub fn load_svg(path: &Path) -> Result<SvgPattern> {
    let bytes = crate::mesh::load::read_input_file(path)?;
    let text = String::from_utf8(bytes).map_err(|e| {
        Error::input(format!("{}: byte {}: not UTF-8 text", path.display(), e.utf8_error().valid_up_to()))
    })?;
    parse_svg(&text).context(path.display())
}

/// Which operation an element belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Op {
    Engrave,
    Cut,
}

/// A 2D affine map `[a b c d e f]` as in SVG: `x' = a x + c y + e`, `y' = b x + d y + f`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Affine([f64; 6]);

impl Affine {
    const IDENTITY: Affine = Affine([1.0, 0.0, 0.0, 1.0, 0.0, 0.0]);

    /// `self ∘ other`: apply `other` first, then `self`.
    fn then_inner(&self, other: &Affine) -> Affine {
        let [a, b, c, d, e, f] = self.0;
        let [a2, b2, c2, d2, e2, f2] = other.0;
        Affine([
            a * a2 + c * b2,
            b * a2 + d * b2,
            a * c2 + c * d2,
            b * c2 + d * d2,
            a * e2 + c * f2 + e,
            b * e2 + d * f2 + f,
        ])
    }

    fn apply(&self, p: DVec2) -> DVec2 {
        let [a, b, c, d, e, f] = self.0;
        DVec2::new(a * p.x + c * p.y + e, b * p.x + d * p.y + f)
    }
}

/// What an open element passes to its children.
#[derive(Debug, Clone)]
struct Scope {
    name: String,
    transform: Affine,
    group_op: Option<Op>,
    stroke_op: Option<Op>,
    stroke_set: bool,
    hidden: bool,
}

/// Parses pattern SVG text (see the module doc). Errors are input errors naming the line.
pub fn parse_svg(text: &str) -> Result<SvgPattern> {
    let mut reader = TagReader { text, pos: 0 };
    let mut stack: Vec<Scope> = Vec::new();
    let mut pattern = Pattern::default();
    let mut size_mm = None;
    let mut saw_svg = false;
    let mut saw_classifier = false;
    let mut ignored = 0usize;
    while let Some(tag) = reader.next_tag()? {
        // The line number is only counted when there is an error to report (keeps reading linear).
        let offset = tag.offset;
        let at = |msg: String| Error::input(format!("line {}: {msg}", line_of(text, offset)));
        if tag.closing {
            match stack.iter().rposition(|s| s.name == tag.name) {
                Some(i) => stack.truncate(i),
                None => return Err(at(format!("closing </{}> without an opening tag", tag.name))),
            }
            continue;
        }
        let parent = stack.last().cloned().unwrap_or(Scope {
            name: String::new(),
            transform: Affine::IDENTITY,
            group_op: None,
            stroke_op: None,
            stroke_set: false,
            hidden: false,
        });
        let local = local_name(tag.name);
        let mut scope = Scope { name: tag.name.to_string(), ..parent.clone() };
        if local == "svg" && !saw_svg {
            saw_svg = true;
            let (root, size) = root_mapping(&tag).map_err(at)?;
            scope.transform = root;
            size_mm = size;
        }
        if let Some(t) = tag.attr("transform") {
            let t = parse_transform(t).map_err(|m| at(format!("transform: {m}")))?;
            scope.transform = scope.transform.then_inner(&t);
        }
        if matches!(local, "defs" | "clipPath" | "mask" | "symbol" | "marker" | "pattern" | "metadata") {
            scope.hidden = true;
        }
        if local == "g" {
            let label = tag.attr("id").into_iter().chain(tag.attr("inkscape:label"));
            for name in label {
                match name.trim().to_ascii_lowercase().as_str() {
                    "engrave" => scope.group_op = Some(Op::Engrave),
                    "cut" => scope.group_op = Some(Op::Cut),
                    _ => continue,
                }
                saw_classifier = true;
                break;
            }
        }
        if let Some(stroke) = stroke_of(&tag) {
            scope.stroke_set = true;
            scope.stroke_op = colour_op(&stroke);
        }
        let drawable = matches!(local, "path" | "polyline" | "polygon" | "line" | "rect");
        let curve_shape = matches!(local, "circle" | "ellipse" | "text" | "image" | "use");
        if (drawable || curve_shape) && !scope.hidden {
            let op = scope.group_op.or(scope.stroke_op);
            if scope.stroke_op.is_some() {
                saw_classifier = true;
            }
            match op {
                None => ignored += 1,
                Some(_) if curve_shape => {
                    return Err(at(format!(
                        "<{local}> in the pattern: only straight lines can be engraved or cut \
                         (convert it to a path and flatten it, e.g. Inkscape: Path > Object to Path, \
                         Extensions > Modify Path > Flatten Beziers)"
                    )))
                }
                Some(op) => {
                    let lines = element_polylines(&tag, local).map_err(at)?;
                    let target = if op == Op::Engrave { &mut pattern.engrave } else { &mut pattern.cut };
                    for mut l in lines {
                        for p in &mut l.points {
                            *p = scope.transform.apply(*p);
                        }
                        if l.points.len() >= 2 {
                            target.push(l);
                        }
                    }
                }
            }
        }
        if !tag.self_closing {
            stack.push(scope);
        }
    }
    if !saw_svg {
        return Err(Error::input("not an SVG file: no <svg> element"));
    }
    if !saw_classifier {
        return Err(Error::input(
            "no engrave or cut layer: expected a group id=\"engrave\" / id=\"cut\" or blue (engrave) / \
             red (cut) strokes",
        ));
    }
    Ok(SvgPattern { pattern, size_mm, ignored_elements: ignored })
}

/// The element name without an XML namespace prefix (`svg:path` → `path`).
fn local_name(name: &str) -> &str {
    name.rsplit(':').next().unwrap_or(name)
}

fn line_of(text: &str, offset: usize) -> usize {
    text.as_bytes()[..offset.min(text.len())].iter().filter(|&&b| b == b'\n').count() + 1
}

/// The mapping from the root's user units to mm, and the document size in mm.
fn root_mapping(tag: &Tag<'_>) -> std::result::Result<(Affine, Option<[f64; 2]>), String> {
    let viewbox = match tag.attr("viewBox") {
        Some(v) => {
            let n = parse_numbers(v).map_err(|m| format!("viewBox: {m}"))?;
            if n.len() != 4 || n[2] <= 0.0 || n[3] <= 0.0 {
                return Err(format!("viewBox \"{v}\": expected 4 numbers with positive width and height"));
            }
            Some([n[0], n[1], n[2], n[3]])
        }
        None => None,
    };
    let width = tag.attr("width").map(|v| length_mm(v).ok_or(format!("width \"{v}\": not a length"))).transpose()?;
    let height = tag.attr("height").map(|v| length_mm(v).ok_or(format!("height \"{v}\": not a length"))).transpose()?;
    Ok(match (viewbox, width, height) {
        (Some([x, y, w, h]), Some(wmm), hmm) => {
            let sx = wmm / w;
            let sy = hmm.map(|hmm| hmm / h).unwrap_or(sx);
            (Affine([sx, 0.0, 0.0, sy, -x * sx, -y * sy]), Some([wmm, hmm.unwrap_or(h * sx)]))
        }
        // Without a width the user unit is the pattern's convention: 1 mm.
        (Some([x, y, w, h]), None, _) => (Affine([1.0, 0.0, 0.0, 1.0, -x, -y]), Some([w, h])),
        (None, Some(w), Some(h)) => {
            // Without a viewBox, user units are CSS px (96 per inch).
            let s = 25.4 / 96.0;
            (Affine([s, 0.0, 0.0, s, 0.0, 0.0]), Some([w, h]))
        }
        _ => (Affine::IDENTITY, None),
    })
}

/// An SVG length in mm: a number with an optional unit (`mm`, `cm`, `in`, `pt`, `pc`, `px`, none = px).
fn length_mm(v: &str) -> Option<f64> {
    let v = v.trim();
    let split = v.find(|c: char| c.is_ascii_alphabetic() || c == '%').unwrap_or(v.len());
    let (num, unit) = v.split_at(split);
    let n: f64 = num.trim().parse().ok()?;
    let per = match unit.trim() {
        "mm" => 1.0,
        "cm" => 10.0,
        "in" => 25.4,
        "pt" => 25.4 / 72.0,
        "pc" => 25.4 / 6.0,
        "px" | "" => 25.4 / 96.0,
        _ => return None,
    };
    (n.is_finite() && n > 0.0).then_some(n * per)
}

/// The stroke of an element: the `style` property wins over the attribute, as in CSS.
fn stroke_of(tag: &Tag<'_>) -> Option<String> {
    if let Some(style) = tag.attr("style") {
        for decl in style.split(';') {
            if let Some((k, v)) = decl.split_once(':') {
                if k.trim() == "stroke" {
                    return Some(v.trim().to_ascii_lowercase());
                }
            }
        }
    }
    tag.attr("stroke").map(|s| s.trim().to_ascii_lowercase())
}

/// Blue strokes are engrave, red ones cut; anything else neither.
fn colour_op(colour: &str) -> Option<Op> {
    let [r, g, b] = parse_colour(colour)?;
    if b >= 128 && r < 100 && g < 100 {
        Some(Op::Engrave)
    } else if r >= 128 && g < 100 && b < 100 {
        Some(Op::Cut)
    } else {
        None
    }
}

fn parse_colour(c: &str) -> Option<[u32; 3]> {
    match c {
        "blue" => return Some([0, 0, 255]),
        "red" => return Some([255, 0, 0]),
        _ => {}
    }
    if let Some(hex) = c.strip_prefix('#') {
        let v = u32::from_str_radix(hex, 16).ok()?;
        return match hex.len() {
            3 => Some([((v >> 8) & 15) * 17, ((v >> 4) & 15) * 17, (v & 15) * 17]),
            6 => Some([(v >> 16) & 255, (v >> 8) & 255, v & 255]),
            _ => None,
        };
    }
    let inner = c.strip_prefix("rgb(")?.strip_suffix(')')?;
    let parts: Vec<u32> = inner
        .split(',')
        .map(|p| {
            let p = p.trim();
            match p.strip_suffix('%') {
                Some(pct) => pct.trim().parse::<f64>().ok().map(|v| (v * 2.55).round() as u32),
                None => p.parse::<f64>().ok().map(|v| v.round() as u32),
            }
        })
        .collect::<Option<_>>()?;
    (parts.len() == 3).then(|| [parts[0], parts[1], parts[2]])
}

/// `transform="..."`: a list of `matrix translate scale rotate skewX skewY`.
fn parse_transform(s: &str) -> std::result::Result<Affine, String> {
    let mut m = Affine::IDENTITY;
    let mut rest = s.trim();
    while !rest.is_empty() {
        let open = rest.find('(').ok_or_else(|| format!("\"{s}\": expected NAME(...)"))?;
        let close = rest.find(')').ok_or_else(|| format!("\"{s}\": missing ')'"))?;
        let name = rest[..open].trim().trim_start_matches(',').trim();
        let args = parse_numbers(&rest[open + 1..close])?;
        let t = match (name, args.as_slice()) {
            ("matrix", [a, b, c, d, e, f]) => Affine([*a, *b, *c, *d, *e, *f]),
            ("translate", [x]) => Affine([1.0, 0.0, 0.0, 1.0, *x, 0.0]),
            ("translate", [x, y]) => Affine([1.0, 0.0, 0.0, 1.0, *x, *y]),
            ("scale", [k]) => Affine([*k, 0.0, 0.0, *k, 0.0, 0.0]),
            ("scale", [x, y]) => Affine([*x, 0.0, 0.0, *y, 0.0, 0.0]),
            ("rotate", [a, rest @ ..]) if rest.is_empty() || rest.len() == 2 => {
                let (sn, cs) = a.to_radians().sin_cos();
                let r = Affine([cs, sn, -sn, cs, 0.0, 0.0]);
                if let [cx, cy] = rest {
                    Affine([1.0, 0.0, 0.0, 1.0, *cx, *cy])
                        .then_inner(&r)
                        .then_inner(&Affine([1.0, 0.0, 0.0, 1.0, -cx, -cy]))
                } else {
                    r
                }
            }
            ("skewX", [a]) => Affine([1.0, 0.0, a.to_radians().tan(), 1.0, 0.0, 0.0]),
            ("skewY", [a]) => Affine([1.0, a.to_radians().tan(), 0.0, 1.0, 0.0, 0.0]),
            _ => return Err(format!("\"{s}\": cannot read {name}({})", &rest[open + 1..close])),
        };
        m = m.then_inner(&t);
        rest = rest[close + 1..].trim_start_matches([' ', ',', '\t', '\n', '\r']);
    }
    Ok(m)
}

/// The polylines of one drawable element, in its own user units.
fn element_polylines(tag: &Tag<'_>, local: &str) -> std::result::Result<Vec<Polyline>, String> {
    let num = |name: &str| -> std::result::Result<f64, String> {
        match tag.attr(name) {
            None => Ok(0.0),
            Some(v) => {
                v.trim().trim_end_matches("px").parse().map_err(|_| format!("<{local}> {name}=\"{v}\": not a number"))
            }
        }
    };
    match local {
        "path" => parse_path(tag.attr("d").unwrap_or("")).map_err(|m| format!("path d: {m}")),
        "polyline" | "polygon" => {
            let n = parse_numbers(tag.attr("points").unwrap_or("")).map_err(|m| format!("{local} points: {m}"))?;
            if n.len() % 2 != 0 {
                return Err(format!("{local} points: odd number of coordinates ({})", n.len()));
            }
            let pts = n.chunks(2).map(|c| DVec2::new(c[0], c[1])).collect();
            Ok(vec![Polyline { points: pts, closed: local == "polygon" }])
        }
        "line" => {
            Ok(vec![Polyline::open(vec![DVec2::new(num("x1")?, num("y1")?), DVec2::new(num("x2")?, num("y2")?)])])
        }
        "rect" => {
            if num("rx")? != 0.0 || num("ry")? != 0.0 {
                return Err("<rect> with rounded corners: convert it to a path and flatten it".into());
            }
            let (x, y, w, h) = (num("x")?, num("y")?, num("width")?, num("height")?);
            Ok(vec![Polyline::closed(vec![
                DVec2::new(x, y),
                DVec2::new(x + w, y),
                DVec2::new(x + w, y + h),
                DVec2::new(x, y + h),
            ])])
        }
        _ => Ok(Vec::new()),
    }
}

/// Path data with `M L H V Z` (both cases). Each subpath is one polyline.
fn parse_path(d: &str) -> std::result::Result<Vec<Polyline>, String> {
    let mut out = Vec::new();
    let mut cur = Polyline::default();
    let mut pos = DVec2::ZERO;
    let mut start = DVec2::ZERO;
    let mut scan = NumberScanner { s: d.as_bytes(), i: 0 };
    let mut cmd: Option<u8> = None;
    let flush = |cur: &mut Polyline, out: &mut Vec<Polyline>| {
        let done = std::mem::take(cur);
        if done.points.len() >= 2 {
            out.push(done);
        }
    };
    loop {
        scan.skip_separators();
        let Some(&c) = scan.s.get(scan.i) else { break };
        if c.is_ascii_alphabetic() {
            scan.i += 1;
            match c {
                b'M' | b'm' | b'L' | b'l' | b'H' | b'h' | b'V' | b'v' => cmd = Some(c),
                b'Z' | b'z' => {
                    if cur.points.len() >= 2 && cur.points.last() == cur.points.first() {
                        cur.points.pop();
                    }
                    cur.closed = true;
                    flush(&mut cur, &mut out);
                    pos = start;
                    cmd = None;
                    continue;
                }
                _ => {
                    return Err(format!(
                        "command '{}' at character {}: only straight segments (M L H V Z) are supported; \
                         flatten curves first (Inkscape: Extensions > Modify Path > Flatten Beziers)",
                        c as char, scan.i
                    ))
                }
            }
        }
        let Some(k) = cmd else {
            return Err(format!("character {}: a number without a command", scan.i + 1));
        };
        let rel = k.is_ascii_lowercase();
        let base = if rel { pos } else { DVec2::ZERO };
        let next = match k.to_ascii_uppercase() {
            b'M' | b'L' => {
                let x = scan.number()?;
                let y = scan.number()?;
                base + DVec2::new(x, y)
            }
            b'H' => DVec2::new(scan.number()? + if rel { pos.x } else { 0.0 }, pos.y),
            _ => DVec2::new(pos.x, scan.number()? + if rel { pos.y } else { 0.0 }),
        };
        if k.eq_ignore_ascii_case(&b'M') {
            flush(&mut cur, &mut out);
            start = next;
            cur.points.push(next);
            // Coordinates after a moveto are implicit linetos of the same case.
            cmd = Some(if rel { b'l' } else { b'L' });
        } else {
            if cur.points.is_empty() {
                // A lineto straight after Z continues from the closed subpath's start.
                cur.points.push(pos);
                start = pos;
            }
            cur.points.push(next);
        }
        pos = next;
    }
    flush(&mut cur, &mut out);
    Ok(out)
}

/// Reads SVG numbers (`-1.5e-3`, `.5.5` = two numbers, `1-2` = two numbers).
struct NumberScanner<'a> {
    s: &'a [u8],
    i: usize,
}

impl NumberScanner<'_> {
    fn skip_separators(&mut self) {
        while self.i < self.s.len() && matches!(self.s[self.i], b' ' | b',' | b'\t' | b'\n' | b'\r') {
            self.i += 1;
        }
    }

    fn number(&mut self) -> std::result::Result<f64, String> {
        self.skip_separators();
        let begin = self.i;
        let s = self.s;
        let mut j = self.i;
        if j < s.len() && matches!(s[j], b'+' | b'-') {
            j += 1;
        }
        let mut dot = false;
        let mut digits = 0;
        while j < s.len() && (s[j].is_ascii_digit() || (s[j] == b'.' && !dot)) {
            dot |= s[j] == b'.';
            digits += s[j].is_ascii_digit() as usize;
            j += 1;
        }
        if digits > 0 && j < s.len() && matches!(s[j], b'e' | b'E') {
            let mut k = j + 1;
            if k < s.len() && matches!(s[k], b'+' | b'-') {
                k += 1;
            }
            if k < s.len() && s[k].is_ascii_digit() {
                while k < s.len() && s[k].is_ascii_digit() {
                    k += 1;
                }
                j = k;
            }
        }
        let text = std::str::from_utf8(&s[begin..j]).unwrap_or("");
        match text.parse::<f64>() {
            Ok(v) if digits > 0 && v.is_finite() => {
                self.i = j;
                Ok(v)
            }
            _ => Err(format!("character {}: expected a number", begin + 1)),
        }
    }
}

/// All numbers in an attribute such as `points` or `viewBox`.
fn parse_numbers(s: &str) -> std::result::Result<Vec<f64>, String> {
    let mut scan = NumberScanner { s: s.as_bytes(), i: 0 };
    let mut out = Vec::new();
    loop {
        scan.skip_separators();
        if scan.i >= scan.s.len() {
            return Ok(out);
        }
        out.push(scan.number()?);
    }
}

/// One start or end tag.
struct Tag<'a> {
    name: &'a str,
    attrs: Vec<(&'a str, String)>,
    closing: bool,
    self_closing: bool,
    offset: usize,
}

impl Tag<'_> {
    fn attr(&self, name: &str) -> Option<&str> {
        self.attrs.iter().find(|(k, _)| *k == name).map(|(_, v)| v.as_str())
    }
}

/// A minimal XML tag scanner: skips text, comments, processing instructions, CDATA and DOCTYPE.
struct TagReader<'a> {
    text: &'a str,
    pos: usize,
}

impl<'a> TagReader<'a> {
    fn err(&self, offset: usize, msg: &str) -> Error {
        Error::input(format!("line {}: {msg}", line_of(self.text, offset)))
    }

    fn skip_past(&mut self, from: usize, end: &str, what: &str) -> Result<()> {
        match self.text[from..].find(end) {
            Some(i) => {
                self.pos = from + i + end.len();
                Ok(())
            }
            None => Err(self.err(from, &format!("unterminated {what}"))),
        }
    }

    fn next_tag(&mut self) -> Result<Option<Tag<'a>>> {
        let text = self.text;
        loop {
            let Some(rel) = text[self.pos..].find('<') else { return Ok(None) };
            let start = self.pos + rel;
            let rest = &text[start..];
            if rest.starts_with("<!--") {
                self.skip_past(start + 4, "-->", "comment")?;
            } else if rest.starts_with("<![CDATA[") {
                self.skip_past(start + 9, "]]>", "CDATA section")?;
            } else if rest.starts_with("<?") {
                self.skip_past(start + 2, "?>", "processing instruction")?;
            } else if rest.starts_with("<!") {
                self.skip_past(start + 2, ">", "declaration")?;
            } else {
                return self.read_tag(start).map(Some);
            }
        }
    }

    fn read_tag(&mut self, start: usize) -> Result<Tag<'a>> {
        let text = self.text;
        let b = text.as_bytes();
        let mut i = start + 1;
        let closing = b.get(i) == Some(&b'/');
        if closing {
            i += 1;
        }
        let name_start = i;
        while i < b.len() && !b[i].is_ascii_whitespace() && b[i] != b'>' && b[i] != b'/' {
            i += 1;
        }
        let name = &text[name_start..i];
        if name.is_empty() {
            return Err(self.err(start, "'<' without an element name"));
        }
        let mut attrs = Vec::new();
        let mut self_closing = false;
        loop {
            while i < b.len() && b[i].is_ascii_whitespace() {
                i += 1;
            }
            match b.get(i) {
                None => return Err(self.err(start, &format!("unterminated <{name}> tag"))),
                Some(b'>') => {
                    i += 1;
                    break;
                }
                Some(b'/') if b.get(i + 1) == Some(&b'>') => {
                    self_closing = true;
                    i += 2;
                    break;
                }
                _ => {}
            }
            let key_start = i;
            while i < b.len() && !b[i].is_ascii_whitespace() && !matches!(b[i], b'=' | b'>' | b'/') {
                i += 1;
            }
            let key = &text[key_start..i];
            while i < b.len() && b[i].is_ascii_whitespace() {
                i += 1;
            }
            if b.get(i) != Some(&b'=') {
                return Err(self.err(key_start, &format!("attribute '{key}' of <{name}> has no value")));
            }
            i += 1;
            while i < b.len() && b[i].is_ascii_whitespace() {
                i += 1;
            }
            let quote = match b.get(i) {
                Some(&q @ (b'"' | b'\'')) => q,
                _ => return Err(self.err(key_start, &format!("attribute '{key}' of <{name}>: value not quoted"))),
            };
            let value_start = i + 1;
            let Some(len) = text[value_start..].find(quote as char) else {
                return Err(self.err(key_start, &format!("attribute '{key}' of <{name}>: unterminated value")));
            };
            attrs.push((key, decode_entities(&text[value_start..value_start + len])));
            i = value_start + len + 1;
        }
        self.pos = i;
        Ok(Tag { name, attrs, closing, self_closing, offset: start })
    }
}

fn decode_entities(s: &str) -> String {
    if !s.contains('&') {
        return s.to_string();
    }
    s.replace("&lt;", "<").replace("&gt;", ">").replace("&quot;", "\"").replace("&apos;", "'").replace("&amp;", "&")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square(x: f64, y: f64, s: f64) -> Polyline {
        Polyline::closed(vec![DVec2::new(x, y), DVec2::new(x + s, y), DVec2::new(x + s, y + s), DVec2::new(x, y + s)])
    }

    #[test]
    fn svg_round_trips_pattern_exactly_at_three_decimals() {
        let pattern = Pattern {
            engrave: vec![
                Polyline::open(vec![DVec2::new(10.0, 20.5), DVec2::new(30.125, 40.0), DVec2::new(1.001, 2.0)]),
                square(50.0, 50.0, 10.0),
            ],
            cut: vec![square(5.0, 5.0, 140.0)],
        };
        let svg = to_svg_string(&pattern, [150.0, 200.0]);
        assert!(svg.contains(r#"width="150mm" height="200mm" viewBox="0 0 150 200""#), "{svg}");
        assert!(svg.contains(r#"<g id="engrave""#) && svg.contains(r##"stroke="#0000ff""##));
        assert!(svg.contains(r#"<path d="M50 50 L60 50 L60 60 L50 60 Z"/>"#), "{svg}");
        assert!(!svg.contains("transform"));
        let back = parse_svg(&svg).unwrap();
        assert_eq!(back.size_mm, Some([150.0, 200.0]));
        assert_eq!(back.pattern, pattern);
    }

    #[test]
    fn relative_and_axis_commands_resolve_to_absolute_points() {
        let svg = r#"<svg width="100mm" height="100mm" viewBox="0 0 100 100">
            <g id="engrave"><path d="m 10,10 20,0 v 5 h -20 z M 0 0 L1-1 l.5.5"/></g></svg>"#;
        let p = parse_svg(svg).unwrap().pattern;
        assert_eq!(p.engrave.len(), 2);
        assert_eq!(
            p.engrave[0].points,
            vec![DVec2::new(10., 10.), DVec2::new(30., 10.), DVec2::new(30., 15.), DVec2::new(10., 15.)]
        );
        assert!(p.engrave[0].closed);
        assert_eq!(p.engrave[1].points, vec![DVec2::new(0., 0.), DVec2::new(1., -1.), DVec2::new(1.5, -0.5)]);
        assert!(p.cut.is_empty());
    }

    #[test]
    fn colours_classify_without_groups_and_viewbox_scales_to_mm() {
        // A 200 x 100 user-unit document 100 mm wide: one unit is 0.5 mm.
        let svg = r#"<?xml version="1.0"?><!-- edited --><svg xmlns="http://www.w3.org/2000/svg"
              width="100mm" height="50mm" viewBox="0 0 200 100">
            <g transform="translate(10,0)">
              <polyline points="0,0 20,0" style="fill:none;stroke:#00F"/>
              <line x1="0" y1="10" x2="0" y2="30" stroke="rgb(255,0,0)"/>
              <polygon points="0 0 10 0 10 10" stroke="green"/>
            </g>
            <defs><path d="M0 0 L5 5" stroke="blue"/></defs></svg>"#;
        let r = parse_svg(svg).unwrap();
        assert_eq!(r.size_mm, Some([100.0, 50.0]));
        assert_eq!(r.pattern.engrave, vec![Polyline::open(vec![DVec2::new(5., 0.), DVec2::new(15., 0.)])]);
        assert_eq!(r.pattern.cut, vec![Polyline::open(vec![DVec2::new(5., 5.), DVec2::new(5., 15.)])]);
        assert_eq!(r.ignored_elements, 1);
    }

    #[test]
    fn missing_cut_group_is_an_engrave_only_pattern() {
        let svg = r#"<svg viewBox="0 0 10 10"><g id="engrave"><path d="M0 0 L1 1"/></g></svg>"#;
        let r = parse_svg(svg).unwrap();
        assert_eq!(r.pattern.engrave.len(), 1);
        assert!(r.pattern.cut.is_empty());
        assert_eq!(r.size_mm, Some([10.0, 10.0]));
    }

    #[test]
    fn neither_group_nor_colour_is_an_error() {
        let svg = r#"<svg viewBox="0 0 10 10"><g id="layer1"><path d="M0 0 L1 1" stroke="black"/></g></svg>"#;
        let e = parse_svg(svg).unwrap_err();
        assert_eq!(e.exit_code(), 2);
        assert!(e.message.contains("engrave"), "{}", e.message);
    }

    #[test]
    fn curves_are_an_error_naming_the_line() {
        let svg = "<svg viewBox=\"0 0 10 10\">\n<g id=\"cut\">\n<path d=\"M0 0 C1 1 2 2 3 3\"/></g></svg>";
        let e = parse_svg(svg).unwrap_err();
        assert!(e.message.starts_with("line 3:") && e.message.contains("'C'"), "{}", e.message);
    }

    #[test]
    fn malformed_markup_is_an_error_not_a_panic() {
        for bad in
            ["<svg viewBox=\"0 0 1 1\"><g id=\"cut\"><path d=\"M0 0 L1\"/></g></svg>", "<svg", "<svg a=1>", "</g>"]
        {
            let e = parse_svg(bad).unwrap_err();
            assert_eq!(e.exit_code(), 2, "{bad}");
        }
    }

    #[test]
    fn inkscape_layer_labels_and_rotate_transform() {
        let svg = r#"<svg width="10mm" height="10mm" viewBox="0 0 10 10">
          <g inkscape:groupmode="layer" id="layer2" inkscape:label="cut" transform="rotate(90)">
            <path d="M 1 0 L 2 0"/></g></svg>"#;
        let p = parse_svg(svg).unwrap().pattern;
        let pts = &p.cut[0].points;
        assert!(pts[0].distance(DVec2::new(0.0, 1.0)) < 1e-12 && pts[1].distance(DVec2::new(0.0, 2.0)) < 1e-12);
    }
}
