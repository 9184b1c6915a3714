//! Reading a pattern SVG: any SVG that Inkscape, Illustrator or LightBurn saves, through kept
//! parsers, into the engrave and cut polylines of a [`Pattern`] in plate mm.
//!
//! The XML (entities, namespaces, CDATA, a DTD's internal entities) is `roxmltree`'s; path data
//! (every command, arcs included), transforms, colours, lengths and the `viewBox` are `svgtypes`';
//! `<style>` sheets are `simplecss`'s, with its selector matching. Curves (cubic and quadratic
//! Béziers, elliptical arcs) and the round shapes (`circle`,
//! `ellipse`, a rounded `rect`) are flattened with `lyon_geom` so that no point of the flattened
//! line is farther than [`SvgReadOptions::tolerance_mm`] from the curve, measured on the plate.
//!
//! Routing: an element is engraved or cut by its nearest enclosing group whose `id` or
//! `inkscape:label` is `engrave`/`cut`, or by a `class` named `engrave`/`cut` on it or a group
//! around it; failing those, by its stroke colour (inherited as in SVG; a `<style>` rule beats the
//! presentation attribute and the `style` attribute beats both): blue is engraved, red is cut.
//! Anything inside `defs`, `clipPath`, `mask`, `symbol`, `marker`, `pattern` or `metadata`, or
//! under `display:none`, is not drawn; `<use>` draws the element it points at. Text and images
//! cannot be engraved as lines and are an error that says how to convert them. A missing or empty
//! cut group is valid (an engrave-only job); a file with neither group, class nor colour is an
//! error. Errors are input errors that name the line.

use crate::error::{Context, Error, Result};
use crate::pattern::{Pattern, Polyline};
use glam::DVec2;
use lyon_geom::{point, vector, Angle, Arc, ArcFlags, CubicBezierSegment, QuadraticBezierSegment, SvgArc};
use roxmltree::{Document, Node, ParsingOptions};
use std::path::Path;
use std::str::FromStr;

/// How a pattern SVG is read.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SvgReadOptions {
    /// Largest distance between a curve and its flattened polyline, in plate mm (`--tolerance`).
    pub tolerance_mm: f64,
}

/// The flattening tolerance when none is given (mm): well under a laser's kerf.
pub const DEFAULT_TOLERANCE_MM: f64 = 0.02;
/// The finest tolerance accepted (mm): finer would only add segments the machine cannot resolve.
pub const MIN_TOLERANCE_MM: f64 = 1e-4;
/// The coarsest tolerance accepted (mm).
pub const MAX_TOLERANCE_MM: f64 = 5.0;
/// Most `<use>` references followed inside one another before the file is refused as circular.
const MAX_USE_DEPTH: usize = 16;

impl Default for SvgReadOptions {
    fn default() -> Self {
        Self { tolerance_mm: DEFAULT_TOLERANCE_MM }
    }
}

impl SvgReadOptions {
    /// Checks the tolerance: finite and within [`MIN_TOLERANCE_MM`]..=[`MAX_TOLERANCE_MM`].
    pub fn validate(&self) -> Result<()> {
        let t = self.tolerance_mm;
        if !t.is_finite() || !(MIN_TOLERANCE_MM..=MAX_TOLERANCE_MM).contains(&t) {
            return Err(Error::input(format!(
                "--tolerance {t}: must be between {MIN_TOLERANCE_MM} and {MAX_TOLERANCE_MM} mm"
            )));
        }
        Ok(())
    }
}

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

/// Reads a pattern SVG from `path` with the default tolerance; errors name the path and the line.
pub fn load_svg(path: &Path) -> Result<SvgPattern> {
    load_svg_with(path, &SvgReadOptions::default())
}

/// Reads a pattern SVG from `path`; errors name the path and the line (or the byte, for text that
/// is not UTF-8).
pub fn load_svg_with(path: &Path, options: &SvgReadOptions) -> Result<SvgPattern> {
    let bytes = crate::mesh::load::read_input_file(path)?;
    let text = String::from_utf8(bytes).map_err(|e| {
        Error::input(format!("{}: byte {}: not UTF-8 text", path.display(), e.utf8_error().valid_up_to()))
    })?;
    parse_svg_with(&text, options).context(path.display())
}

/// Parses pattern SVG text with the default tolerance (see the module docs).
pub fn parse_svg(text: &str) -> Result<SvgPattern> {
    parse_svg_with(text, &SvgReadOptions::default())
}

/// Parses pattern SVG text (see the module docs). Errors are input errors naming the line.
pub fn parse_svg_with(text: &str, options: &SvgReadOptions) -> Result<SvgPattern> {
    options.validate()?;
    let doc = Document::parse_with_options(text, ParsingOptions { allow_dtd: true, ..ParsingOptions::default() })
        .map_err(|e| Error::input(format!("line {}: {e}", e.pos().row)))?;
    let root = doc.root_element();
    if root.tag_name().name() != "svg" {
        return Err(Error::input(format!(
            "line {}: not an SVG file: the root element is <{}>, not <svg>",
            line_of(&doc, root),
            root.tag_name().name()
        )));
    }
    let mut styles = simplecss::StyleSheet::new();
    for node in doc.descendants().filter(|n| n.has_tag_name(("http://www.w3.org/2000/svg", "style")) || is(n, "style"))
    {
        for text in node.children().filter_map(|c| c.text()) {
            styles.parse_more(text);
        }
    }
    // Later rules of equal specificity win: a stable sort keeps the document order.
    styles.rules.sort_by_key(|r| r.selector.specificity());
    let (transform, size_mm) = root_mapping(&doc, root)?;
    let mut reader = Reader {
        doc: &doc,
        styles: &styles,
        tolerance_mm: options.tolerance_mm,
        pattern: Pattern::default(),
        ignored: 0,
        saw_classifier: false,
    };
    let scope = Scope { transform, group_op: None, class_op: None, stroke_op: None };
    reader.walk(root, &scope, 0)?;
    if !reader.saw_classifier {
        return Err(Error::input(
            "no engrave or cut layer: expected a group id=\"engrave\" / id=\"cut\", a class \"engrave\" / \
             \"cut\", or blue (engrave) / red (cut) strokes",
        ));
    }
    Ok(SvgPattern { pattern: reader.pattern, size_mm, ignored_elements: reader.ignored })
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

    fn translate(x: f64, y: f64) -> Affine {
        Affine([1.0, 0.0, 0.0, 1.0, x, y])
    }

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

    /// The smallest stretch of the map: a length of 1 in user units is at least this long on the
    /// plate, so a user-unit tolerance of `tolerance_mm / min_scale` is within `tolerance_mm`.
    fn min_scale(&self) -> f64 {
        let [a, b, c, d, ..] = self.0;
        // Singular values of the 2x2 part.
        let (p, q) = (a * a + b * b + c * c + d * d, (a * d - b * c).abs());
        let disc = (p * p - 4.0 * q * q).max(0.0).sqrt();
        ((p - disc) / 2.0).max(0.0).sqrt()
    }
}

/// What an open element passes to its children.
#[derive(Debug, Clone, Copy)]
struct Scope {
    transform: Affine,
    group_op: Option<Op>,
    class_op: Option<Op>,
    /// `None`: no stroke set yet; `Some(None)`: a stroke that is neither engrave nor cut.
    stroke_op: Option<Option<Op>>,
}

struct Reader<'d, 'i> {
    doc: &'d Document<'i>,
    styles: &'d simplecss::StyleSheet<'d>,
    tolerance_mm: f64,
    pattern: Pattern,
    ignored: usize,
    saw_classifier: bool,
}

/// Whether `node` is an element named `name` (in any namespace, or none).
fn is(node: &Node<'_, '_>, name: &str) -> bool {
    node.is_element() && node.tag_name().name() == name
}

fn line_of(doc: &Document<'_>, node: Node<'_, '_>) -> u32 {
    doc.text_pos_at(node.range().start).row
}

/// The operation a group label, an id or a class word names.
fn op_named(word: &str) -> Option<Op> {
    match word.trim().to_ascii_lowercase().as_str() {
        "engrave" => Some(Op::Engrave),
        "cut" => Some(Op::Cut),
        _ => None,
    }
}

/// Blue strokes are engrave, red ones cut; anything else neither.
fn colour_op(colour: svgtypes::Color) -> Option<Op> {
    let (r, g, b) = (colour.red, colour.green, colour.blue);
    if b >= 128 && r < 100 && g < 100 {
        Some(Op::Engrave)
    } else if r >= 128 && g < 100 && b < 100 {
        Some(Op::Cut)
    } else {
        None
    }
}

impl<'d, 'i> Reader<'d, 'i> {
    /// The value of CSS property `name` on `node`: its `style` attribute, then the matching
    /// `<style>` rules (highest specificity, latest first), then the presentation attribute.
    fn property(&self, node: Node<'d, 'i>, name: &str) -> Option<String> {
        if let Some(style) = node.attribute("style") {
            let mut found = None;
            for decl in simplecss::DeclarationTokenizer::from(style) {
                if decl.name == name {
                    found = Some(decl.value.trim().to_string());
                }
            }
            if found.is_some() {
                return found;
            }
        }
        let element = CssNode(node);
        for rule in self.styles.rules.iter().rev() {
            if rule.selector.matches(&element) {
                if let Some(d) = rule.declarations.iter().rev().find(|d| d.name == name) {
                    return Some(d.value.trim().to_string());
                }
            }
        }
        node.attribute(name).map(|v| v.trim().to_string())
    }

    fn walk(&mut self, node: Node<'d, 'i>, parent: &Scope, use_depth: usize) -> Result<()> {
        let at = |msg: String| Error::input(format!("line {}: {msg}", line_of(self.doc, node)));
        let name = node.tag_name().name();
        if matches!(name, "defs" | "clipPath" | "mask" | "symbol" | "marker" | "pattern" | "metadata" | "style") {
            return Ok(());
        }
        if self.property(node, "display").is_some_and(|d| d == "none") {
            return Ok(());
        }
        let mut scope = *parent;
        if let Some(t) = node.attribute("transform") {
            let t = svgtypes::Transform::from_str(t).map_err(|e| at(format!("transform \"{t}\": {e}")))?;
            scope.transform = scope.transform.then_inner(&Affine([t.a, t.b, t.c, t.d, t.e, t.f]));
        }
        if name == "g" {
            let label = node.attribute("id").into_iter().chain(node.attributes().find_map(|a| {
                (a.name() == "label" && a.namespace().is_some_and(|ns| ns.contains("inkscape"))).then_some(a.value())
            }));
            if let Some(op) = label.filter_map(op_named).next() {
                scope.group_op = Some(op);
                self.saw_classifier = true;
            }
        }
        if let Some(op) = node.attribute("class").and_then(|c| c.split_whitespace().find_map(op_named)) {
            scope.class_op = Some(op);
            self.saw_classifier = true;
        }
        if let Some(stroke) = self.property(node, "stroke") {
            let op = match stroke.as_str() {
                "none" | "inherit" | "currentColor" => None,
                s => svgtypes::Color::from_str(s).ok().and_then(colour_op),
            };
            if stroke != "inherit" {
                scope.stroke_op = Some(op);
            }
        }
        match name {
            "path" | "polyline" | "polygon" | "line" | "rect" | "circle" | "ellipse" => {
                let op = scope.group_op.or(scope.class_op).or(scope.stroke_op.flatten());
                if scope.stroke_op.flatten().is_some() {
                    self.saw_classifier = true;
                }
                let Some(op) = op else {
                    self.ignored += 1;
                    return Ok(());
                };
                let scale = scope.transform.min_scale();
                if scale <= 0.0 || !scale.is_finite() {
                    return Ok(()); // a degenerate transform draws nothing
                }
                let tolerance = self.tolerance_mm / scale;
                let lines = element_polylines(node, name, tolerance).map_err(at)?;
                let target = if op == Op::Engrave { &mut self.pattern.engrave } else { &mut self.pattern.cut };
                for mut l in lines {
                    for p in &mut l.points {
                        *p = scope.transform.apply(*p);
                    }
                    if l.points.len() >= 2 {
                        target.push(l);
                    }
                }
            }
            "text" | "image" | "foreignObject" => {
                let op = scope.group_op.or(scope.class_op).or(scope.stroke_op.flatten());
                if op.is_some() {
                    return Err(at(format!(
                        "<{name}> in the pattern cannot be engraved as lines: convert it to a path first \
                         (Inkscape: Path > Object to Path)"
                    )));
                }
                self.ignored += 1;
            }
            "use" => {
                let href = node
                    .attributes()
                    .find(|a| a.name() == "href")
                    .map(|a| a.value())
                    .ok_or_else(|| at("<use> without an href".into()))?;
                let id = href.strip_prefix('#').ok_or_else(|| at(format!("<use> href \"{href}\": not a #id")))?;
                let target = self
                    .doc
                    .descendants()
                    .find(|n| n.attribute("id") == Some(id))
                    .ok_or_else(|| at(format!("<use> href \"{href}\": no element has that id")))?;
                if use_depth >= MAX_USE_DEPTH {
                    return Err(at(format!("<use> references nest deeper than {MAX_USE_DEPTH}: circular?")));
                }
                let num = |k: &str| node.attribute(k).map(|v| length_number(v, k).map_err(&at)).transpose();
                let (x, y) = (num("x")?.unwrap_or(0.0), num("y")?.unwrap_or(0.0));
                scope.transform = scope.transform.then_inner(&Affine::translate(x, y));
                if is(&target, "symbol") {
                    for child in target.children().filter(Node::is_element) {
                        self.walk(child, &scope, use_depth + 1)?;
                    }
                } else {
                    self.walk(target, &scope, use_depth + 1)?;
                }
            }
            _ => {
                for child in node.children().filter(Node::is_element) {
                    self.walk(child, &scope, use_depth)?;
                }
            }
        }
        Ok(())
    }
}

/// A node as `simplecss` sees it, for selector matching.
#[derive(Clone, Copy)]
struct CssNode<'a, 'i>(Node<'a, 'i>);

impl simplecss::Element for CssNode<'_, '_> {
    fn parent_element(&self) -> Option<Self> {
        self.0.parent_element().map(CssNode)
    }
    fn prev_sibling_element(&self) -> Option<Self> {
        self.0.prev_sibling_element().map(CssNode)
    }
    fn has_local_name(&self, name: &str) -> bool {
        self.0.tag_name().name() == name
    }
    fn attribute_matches(&self, local_name: &str, operator: simplecss::AttributeOperator<'_>) -> bool {
        self.0.attributes().find(|a| a.name() == local_name).is_some_and(|a| operator.matches(a.value()))
    }
    fn pseudo_class_matches(&self, class: simplecss::PseudoClass<'_>) -> bool {
        matches!(class, simplecss::PseudoClass::FirstChild) && self.0.prev_sibling_element().is_none()
    }
}

/// The mapping from the root's user units to mm, and the document size in mm.
fn root_mapping(doc: &Document<'_>, root: Node<'_, '_>) -> Result<(Affine, Option<[f64; 2]>)> {
    let at = |msg: String| Error::input(format!("line {}: {msg}", line_of(doc, root)));
    let viewbox = match root.attribute("viewBox") {
        Some(v) => {
            let b = svgtypes::ViewBox::from_str(v).map_err(|e| at(format!("viewBox \"{v}\": {e}")))?;
            if !(b.w > 0.0 && b.h > 0.0) {
                return Err(at(format!("viewBox \"{v}\": expected 4 numbers with positive width and height")));
            }
            Some([b.x, b.y, b.w, b.h])
        }
        None => None,
    };
    let length = |name: &str| -> Result<Option<f64>> {
        match root.attribute(name) {
            None => Ok(None),
            Some(v) => match svgtypes::Length::from_str(v).ok().and_then(length_mm) {
                Some(mm) => Ok(Some(mm)),
                // A percentage (Illustrator writes 100%) leaves the size to the viewBox.
                None if v.trim().ends_with('%') => Ok(None),
                None => Err(at(format!("{name} \"{v}\": not a length"))),
            },
        }
    };
    let (width, height) = (length("width")?, length("height")?);
    Ok(match (viewbox, width, height) {
        (Some([x, y, w, h]), Some(wmm), hmm) => {
            let sx = wmm / w;
            let sy = hmm.map(|hmm| hmm / h).unwrap_or(sx);
            (Affine([sx, 0.0, 0.0, sy, -x * sx, -y * sy]), Some([wmm, hmm.unwrap_or(h * sx)]))
        }
        // Without a width the user unit is the pattern's convention: 1 mm.
        (Some([x, y, w, h]), None, _) => (Affine::translate(-x, -y), Some([w, h])),
        (None, Some(w), Some(h)) => {
            // Without a viewBox, user units are CSS px (96 per inch).
            let s = 25.4 / 96.0;
            (Affine([s, 0.0, 0.0, s, 0.0, 0.0]), Some([w, h]))
        }
        _ => (Affine::IDENTITY, None),
    })
}

/// An SVG length in mm (a unitless number is CSS px); `None` for relative units or non-positive
/// values.
fn length_mm(l: svgtypes::Length) -> Option<f64> {
    use svgtypes::LengthUnit as U;
    let per = match l.unit {
        U::Mm => 1.0,
        U::Cm => 10.0,
        U::In => 25.4,
        U::Pt => 25.4 / 72.0,
        U::Pc => 25.4 / 6.0,
        U::Px | U::None => 25.4 / 96.0,
        U::Em | U::Ex | U::Percent => return None,
    };
    (l.number.is_finite() && l.number > 0.0).then_some(l.number * per)
}

/// A coordinate attribute in user units (a plain number, or with `px`).
fn length_number(v: &str, name: &str) -> std::result::Result<f64, String> {
    match svgtypes::Length::from_str(v) {
        Ok(l) if matches!(l.unit, svgtypes::LengthUnit::None | svgtypes::LengthUnit::Px) && l.number.is_finite() => {
            Ok(l.number)
        }
        _ => Err(format!("{name}=\"{v}\": not a number in user units")),
    }
}

/// The polylines of one drawable element, in its own user units; curves flattened within
/// `tolerance` (user units).
fn element_polylines(node: Node<'_, '_>, name: &str, tolerance: f64) -> std::result::Result<Vec<Polyline>, String> {
    let num = |k: &str| node.attribute(k).map(|v| length_number(v, k)).transpose().map(|v| v.unwrap_or(0.0));
    match name {
        "path" => path_polylines(node.attribute("d").unwrap_or(""), tolerance).map_err(|m| format!("path d: {m}")),
        "polyline" | "polygon" => {
            let mut pts = Vec::new();
            for (x, y) in svgtypes::PointsParser::from(node.attribute("points").unwrap_or("")) {
                pts.push(DVec2::new(x, y));
            }
            Ok(vec![Polyline { points: pts, closed: name == "polygon" }])
        }
        "line" => {
            Ok(vec![Polyline::open(vec![DVec2::new(num("x1")?, num("y1")?), DVec2::new(num("x2")?, num("y2")?)])])
        }
        "rect" => {
            let (x, y, w, h) = (num("x")?, num("y")?, num("width")?, num("height")?);
            if w <= 0.0 || h <= 0.0 {
                return Ok(Vec::new()); // SVG: a zero-size rect is not rendered
            }
            let (rx, ry) = (node.attribute("rx"), node.attribute("ry"));
            let (mut rx, mut ry) = match (rx, ry) {
                (None, None) => (0.0, 0.0),
                _ => {
                    let rx = rx.map(|v| length_number(v, "rx")).transpose()?;
                    let ry = ry.map(|v| length_number(v, "ry")).transpose()?;
                    (rx.or(ry).unwrap_or(0.0), ry.or(rx).unwrap_or(0.0))
                }
            };
            rx = rx.clamp(0.0, w / 2.0);
            ry = ry.clamp(0.0, h / 2.0);
            if rx == 0.0 || ry == 0.0 {
                let pts = vec![DVec2::new(x, y), DVec2::new(x + w, y), DVec2::new(x + w, y + h), DVec2::new(x, y + h)];
                return Ok(vec![Polyline::closed(pts)]);
            }
            // Rounded corners: four quarter ellipses joined by the straight sides, clockwise
            // from the top edge's start.
            let mut pts = Vec::new();
            let corners = [
                (x + w - rx, y + ry, -90.0),
                (x + w - rx, y + h - ry, 0.0),
                (x + rx, y + h - ry, 90.0),
                (x + rx, y + ry, 180.0),
            ];
            for (cx, cy, start) in corners {
                pts.push(ellipse_point(cx, cy, rx, ry, start));
                arc_points(&mut pts, (cx, cy), (rx, ry), start, 90.0, tolerance);
            }
            Ok(vec![Polyline::closed(pts)])
        }
        "circle" | "ellipse" => {
            let (cx, cy) = (num("cx")?, num("cy")?);
            let (rx, ry) = if name == "circle" {
                let r = num("r")?;
                (r, r)
            } else {
                (num("rx")?, num("ry")?)
            };
            if rx <= 0.0 || ry <= 0.0 {
                return Ok(Vec::new());
            }
            let mut pts = vec![ellipse_point(cx, cy, rx, ry, 0.0)];
            arc_points(&mut pts, (cx, cy), (rx, ry), 0.0, 360.0, tolerance);
            pts.pop(); // the end is the start again: the polyline is closed
            Ok(vec![Polyline::closed(pts)])
        }
        _ => Ok(Vec::new()),
    }
}

fn ellipse_point(cx: f64, cy: f64, rx: f64, ry: f64, deg: f64) -> DVec2 {
    let (s, c) = deg.to_radians().sin_cos();
    DVec2::new(cx + rx * c, cy + ry * s)
}

/// Appends the flattened points of the axis-aligned elliptical arc from `start_deg` over
/// `sweep_deg` (its start point not included).
fn arc_points(pts: &mut Vec<DVec2>, c: (f64, f64), r: (f64, f64), start_deg: f64, sweep_deg: f64, tolerance: f64) {
    let arc = Arc {
        center: point(c.0, c.1),
        radii: vector(r.0, r.1),
        start_angle: Angle::degrees(start_deg),
        sweep_angle: Angle::degrees(sweep_deg),
        x_rotation: Angle::zero(),
    };
    arc.for_each_flattened(tolerance, &mut |s| pts.push(DVec2::new(s.to.x, s.to.y)));
}

/// Path data with every command (absolute and relative, smooth curves reflected, elliptical arcs
/// flattened as arcs, not through a cubic approximation); each subpath is one polyline, curves
/// flattened within `tolerance`.
fn path_polylines(d: &str, tolerance: f64) -> std::result::Result<Vec<Polyline>, String> {
    use svgtypes::PathSegment as S;
    let mut out = Vec::new();
    let mut cur: Vec<DVec2> = Vec::new();
    let mut pos = DVec2::ZERO;
    let mut start = DVec2::ZERO;
    // The last control point of a cubic / quadratic, for S / T (None after any other command).
    let (mut last_cubic, mut last_quad): (Option<DVec2>, Option<DVec2>) = (None, None);
    let flush = |cur: &mut Vec<DVec2>, closed: bool, out: &mut Vec<Polyline>| {
        let mut points = std::mem::take(cur);
        if closed && points.len() >= 2 && points.last() == points.first() {
            points.pop();
        }
        if points.len() >= 2 {
            out.push(Polyline { points, closed });
        }
    };
    let lp = |p: DVec2| point(p.x, p.y);
    for segment in svgtypes::PathParser::from(d) {
        let segment = segment.map_err(|e| e.to_string())?;
        let base = if segment.is_abs() { DVec2::ZERO } else { pos };
        let at = |x: f64, y: f64| base + DVec2::new(x, y);
        // A drawing command straight after Z (or at the start) continues from the current point.
        if cur.is_empty() && !matches!(segment, S::MoveTo { .. } | S::ClosePath { .. }) {
            cur.push(pos);
            start = pos;
        }
        let (mut cubic_ctrl, mut quad_ctrl) = (None, None);
        match segment {
            S::MoveTo { x, y, .. } => {
                flush(&mut cur, false, &mut out);
                pos = at(x, y);
                start = pos;
                cur.push(pos);
            }
            S::LineTo { x, y, .. } => {
                pos = at(x, y);
                cur.push(pos);
            }
            S::HorizontalLineTo { x, abs } => {
                pos = DVec2::new(if abs { x } else { pos.x + x }, pos.y);
                cur.push(pos);
            }
            S::VerticalLineTo { y, abs } => {
                pos = DVec2::new(pos.x, if abs { y } else { pos.y + y });
                cur.push(pos);
            }
            S::CurveTo { x1, y1, x2, y2, x, y, .. } => {
                let (c1, c2, to) = (at(x1, y1), at(x2, y2), at(x, y));
                flatten_cubic(&mut cur, pos, c1, c2, to, tolerance);
                cubic_ctrl = Some(c2);
                pos = to;
            }
            S::SmoothCurveTo { x2, y2, x, y, .. } => {
                let c1 = last_cubic.map_or(pos, |c| 2.0 * pos - c);
                let (c2, to) = (at(x2, y2), at(x, y));
                flatten_cubic(&mut cur, pos, c1, c2, to, tolerance);
                cubic_ctrl = Some(c2);
                pos = to;
            }
            S::Quadratic { x1, y1, x, y, .. } => {
                let (c, to) = (at(x1, y1), at(x, y));
                let q = QuadraticBezierSegment { from: lp(pos), ctrl: lp(c), to: lp(to) };
                q.for_each_flattened(tolerance, &mut |s| cur.push(DVec2::new(s.to.x, s.to.y)));
                quad_ctrl = Some(c);
                pos = to;
            }
            S::SmoothQuadratic { x, y, .. } => {
                let c = last_quad.map_or(pos, |c| 2.0 * pos - c);
                let to = at(x, y);
                let q = QuadraticBezierSegment { from: lp(pos), ctrl: lp(c), to: lp(to) };
                q.for_each_flattened(tolerance, &mut |s| cur.push(DVec2::new(s.to.x, s.to.y)));
                quad_ctrl = Some(c);
                pos = to;
            }
            S::EllipticalArc { rx, ry, x_axis_rotation, large_arc, sweep, x, y, .. } => {
                let to = at(x, y);
                if rx.abs() < 1e-12 || ry.abs() < 1e-12 {
                    cur.push(to); // SVG: a zero radius is a straight line
                } else if to != pos {
                    let arc = SvgArc {
                        from: lp(pos),
                        to: lp(to),
                        radii: vector(rx.abs(), ry.abs()),
                        x_rotation: Angle::degrees(x_axis_rotation),
                        flags: ArcFlags { large_arc, sweep },
                    };
                    arc.for_each_flattened(tolerance, &mut |s| cur.push(DVec2::new(s.to.x, s.to.y)));
                }
                pos = to;
            }
            S::ClosePath { .. } => {
                flush(&mut cur, true, &mut out);
                pos = start;
            }
        }
        (last_cubic, last_quad) = (cubic_ctrl, quad_ctrl);
    }
    flush(&mut cur, false, &mut out);
    if out.iter().flat_map(|l| &l.points).any(|p| !p.is_finite()) {
        return Err("a coordinate is not a finite number".into());
    }
    Ok(out)
}

/// Appends the flattened points of a cubic Bézier from `from` (already in `line`).
fn flatten_cubic(line: &mut Vec<DVec2>, from: DVec2, c1: DVec2, c2: DVec2, to: DVec2, tolerance: f64) {
    let c = CubicBezierSegment {
        from: point(from.x, from.y),
        ctrl1: point(c1.x, c1.y),
        ctrl2: point(c2.x, c2.y),
        to: point(to.x, to.y),
    };
    c.for_each_flattened(tolerance, &mut |s| line.push(DVec2::new(s.to.x, s.to.y)));
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pattern::to_svg_string;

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
    fn bad_path_data_is_an_error_naming_the_line() {
        let svg = "<svg viewBox=\"0 0 10 10\">\n<g id=\"cut\">\n<path d=\"M0 0 C1 1 2\"/></g></svg>";
        let e = parse_svg(svg).unwrap_err();
        assert!(e.message.starts_with("line 3:") && e.message.contains("path d"), "{}", e.message);
    }

    #[test]
    fn malformed_markup_is_an_error_not_a_panic() {
        for bad in [
            "<svg viewBox=\"0 0 1 1\"><g id=\"cut\"><path d=\"M0 0 L1\"/></g></svg>",
            "<svg",
            "<svg a=1>",
            "</g>",
            "<svg><g id=\"cut\"><use href=\"#nothing\"/></g></svg>",
            "<svg><g id=\"cut\"><text>hi</text></g></svg>",
            "<html/>",
        ] {
            let e = parse_svg(bad).unwrap_err();
            assert_eq!(e.exit_code(), 2, "{bad}");
            assert!(e.message.starts_with("line ") || e.message.starts_with("no engrave"), "{bad}: {}", e.message);
        }
    }

    #[test]
    fn inkscape_layer_labels_and_rotate_transform() {
        let svg = r#"<svg xmlns="http://www.w3.org/2000/svg"
          xmlns:inkscape="http://www.inkscape.org/namespaces/inkscape"
          width="10mm" height="10mm" viewBox="0 0 10 10">
          <g inkscape:groupmode="layer" id="layer2" inkscape:label="cut" transform="rotate(90)">
            <path d="M 1 0 L 2 0"/></g></svg>"#;
        let p = parse_svg(svg).unwrap().pattern;
        let pts = &p.cut[0].points;
        assert!(pts[0].distance(DVec2::new(0.0, 1.0)) < 1e-12 && pts[1].distance(DVec2::new(0.0, 2.0)) < 1e-12);
    }

    /// The largest distance from any point of `line` to the circle (an independent check of the
    /// flattening: every vertex lies on the circle, every chord's midpoint within the tolerance).
    fn worst_chord_error(line: &Polyline, centre: DVec2, r: f64) -> f64 {
        let n = line.points.len();
        (0..n)
            .map(|i| {
                let (a, b) = (line.points[i], line.points[(i + 1) % n]);
                let vertex = (a.distance(centre) - r).abs();
                let mid = (r - ((a + b) / 2.0).distance(centre)).abs();
                vertex.max(mid)
            })
            .fold(0.0, f64::max)
    }

    #[test]
    fn circles_and_arcs_flatten_within_the_tolerance_on_the_plate() {
        // The document is scaled 2x (a 50-unit viewBox on 100 mm): the tolerance is in plate mm.
        let svg = r#"<svg width="100mm" height="100mm" viewBox="0 0 50 50">
            <g id="engrave"><circle cx="25" cy="25" r="10"/>
            <path d="M 15 25 A 10 10 0 0 1 35 25"/></g></svg>"#;
        for tol in [0.5, 0.05, 0.005] {
            let p = parse_svg_with(svg, &SvgReadOptions { tolerance_mm: tol }).unwrap().pattern;
            let (circle, arc) = (&p.engrave[0], &p.engrave[1]);
            assert!(circle.closed && !arc.closed);
            let centre = DVec2::new(50.0, 50.0);
            let err = worst_chord_error(circle, centre, 20.0);
            assert!(err <= tol * 1.001, "tolerance {tol}: circle off by {err}");
            // Finer tolerance, more segments; and not absurdly many (a chord's sagitta r(1-cos θ/2)).
            let ideal = std::f64::consts::PI / (1.0 - tol / 20.0).acos();
            assert!((circle.points.len() as f64) < 3.0 * ideal + 8.0, "{} for {ideal}", circle.points.len());
            // The arc: a half circle from (30,50) over the top to (70,50), every point on it.
            assert!(arc.points[0].distance(DVec2::new(30.0, 50.0)) < 1e-9);
            assert!(arc.points.last().unwrap().distance(DVec2::new(70.0, 50.0)) < 1e-6);
            for q in &arc.points {
                assert!((q.distance(centre) - 20.0).abs() <= tol * 1.001 && q.y <= 50.0 + 1e-9, "{q}");
            }
        }
    }

    #[test]
    fn bezier_curves_flatten_onto_the_curve() {
        let svg = r#"<svg viewBox="0 0 100 100"><g id="cut">
            <path d="M0 0 C 0 50 100 50 100 0 Q 50 -40 0 0 Z"/></g></svg>"#;
        let p = parse_svg_with(svg, &SvgReadOptions { tolerance_mm: 0.01 }).unwrap().pattern;
        let line = &p.cut[0];
        assert!(line.closed);
        // The cubic's apex: at t = 1/2, (50, 37.5); the quadratic's: (50, -20).
        let nearest = |q: DVec2| line.points.iter().map(|p| p.distance(q)).fold(f64::INFINITY, f64::min);
        // Chords near an apex are at most sqrt(8 R tol) long (R = 62.5 for the quadratic here).
        assert!(nearest(DVec2::new(50.0, 37.5)) < 1.5, "{}", nearest(DVec2::new(50.0, 37.5)));
        assert!(nearest(DVec2::new(50.0, -20.0)) < 1.5, "{}", nearest(DVec2::new(50.0, -20.0)));
        // Every vertex lies on one of the two curves: check against sampled curves.
        let cubic = |t: f64| {
            let u = 1.0 - t;
            DVec2::new(0.0, 0.0) * u * u * u
                + DVec2::new(0.0, 50.0) * 3.0 * u * u * t
                + DVec2::new(100.0, 50.0) * 3.0 * u * t * t
                + DVec2::new(100.0, 0.0) * t * t * t
        };
        let quad = |t: f64| {
            let u = 1.0 - t;
            DVec2::new(100.0, 0.0) * u * u + DVec2::new(50.0, -40.0) * 2.0 * u * t + DVec2::new(0.0, 0.0) * t * t
        };
        let samples: Vec<DVec2> = (0..=20_000).flat_map(|i| [cubic(i as f64 / 2e4), quad(i as f64 / 2e4)]).collect();
        for q in &line.points {
            let d = samples.iter().map(|s| s.distance(*q)).fold(f64::INFINITY, f64::min);
            assert!(d < 0.01, "{q} is {d} off the curves");
        }
    }

    #[test]
    fn css_classes_and_style_sheets_route_layers() {
        let svg = r#"<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 100 100">
            <style>.a { stroke: #0000ff } #outer path { stroke: red } .hidden { display: none }</style>
            <path class="a" d="M0 0 L10 0"/>
            <g id="outer"><path d="M0 10 L10 10"/><path class="a" d="M0 20 L10 20" style="stroke:green"/></g>
            <path class="cut" d="M0 30 L10 30" stroke="black"/>
            <path class="a hidden" d="M0 40 L10 40"/>
            </svg>"#;
        let r = parse_svg(svg).unwrap();
        let ys = |ls: &[Polyline]| ls.iter().map(|l| l.points[0].y).collect::<Vec<_>>();
        assert_eq!(ys(&r.pattern.engrave), vec![0.0]);
        // `#outer path` (specificity 1,0,1) beats `.a`, and a style attribute beats both: the
        // green one is neither.
        assert_eq!(ys(&r.pattern.cut), vec![10.0, 30.0]);
        assert_eq!(r.ignored_elements, 1);
    }

    #[test]
    fn nested_transforms_use_and_rounded_rects() {
        let svg = r##"<svg xmlns="http://www.w3.org/2000/svg" xmlns:xlink="http://www.w3.org/1999/xlink"
              width="100mm" height="100mm" viewBox="0 0 100 100">
            <defs><path id="tick" d="M0 0 L0 5"/></defs>
            <g id="engrave" transform="translate(10 20)">
              <g transform="scale(2)"><use xlink:href="#tick" x="1" y="1"/></g>
              <rect x="0" y="0" width="20" height="10" rx="2"/>
            </g></svg>"##;
        let r = parse_svg_with(svg, &SvgReadOptions { tolerance_mm: 0.01 }).unwrap();
        let tick = &r.pattern.engrave[0];
        assert_eq!(tick.points, vec![DVec2::new(12.0, 22.0), DVec2::new(12.0, 32.0)]);
        let rect = &r.pattern.engrave[1];
        assert!(rect.closed);
        let (lo, hi) = rect
            .points
            .iter()
            .fold((DVec2::splat(f64::MAX), DVec2::splat(f64::MIN)), |(l, h), p| (l.min(*p), h.max(*p)));
        assert!(lo.distance(DVec2::new(10.0, 20.0)) < 1e-9 && hi.distance(DVec2::new(30.0, 30.0)) < 1e-9);
        // The corners are cut: no point within 0.5 of the sharp corner.
        assert!(rect.points.iter().all(|p| p.distance(DVec2::new(10.0, 20.0)) > 0.5));
    }

    #[test]
    fn tolerance_out_of_range_is_refused() {
        for t in [0.0, -1.0, f64::NAN, 10.0] {
            let e = parse_svg_with("<svg/>", &SvgReadOptions { tolerance_mm: t }).unwrap_err();
            assert!(e.message.contains("--tolerance"), "{}", e.message);
        }
    }
}
