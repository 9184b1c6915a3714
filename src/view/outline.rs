//! The cut outline (paper §IV step 6, which the paper drew by hand): the silhouette, offset
//! outward, with the LED-base tab, as one kerf-compensated closed contour.
//!
//! All in view coordinates (plate mm, y down; see [`super::project`]):
//! 1. [`silhouette`]: the union of the projected triangles (i_overlay, non-zero fill of triangles
//!    all turned counter-clockwise). Its outer boundaries are the pieces; holes are ignored, and
//!    a piece inside another's hole belongs to that one. Pieces under
//!    [`OutlineOptions::min_piece_fraction`] of the largest one's area are dropped, with their
//!    engraving.
//! 2. [`outline`]: the pieces offset by [`OutlineOptions::offset_mm`] (round joins), unioned with the
//!    base tab (a `W × H` rectangle under the lowest point, centred on the object's footprint, its
//!    top raised by up to `H` to fill a rounded bottom), remaining separate pieces joined to the
//!    largest by [`OutlineOptions::bridge_width_mm`] bridges across the shortest gap, the outer
//!    boundary taken, and finally offset by half the kerf so that the part cut out has the designed
//!    size.
//!
//! Clearance is kept by construction: engraving is clipped to the silhouette grown by
//! [`OutlineOptions::clip_tolerance_mm`] (so lines lying on the silhouette survive the clip's
//! rounding), and the outline is offset from the silhouette by `offset + clip tolerance + arc
//! tolerance` (the round joins' chords lie inside their arcs by at most the arc tolerance).

use crate::error::{Error, Result};
use glam::{DVec2, DVec3};
use i_overlay::core::fill_rule::FillRule;
use i_overlay::float::clip::FloatClip;
use i_overlay::float::simplify::SimplifyShape;
use i_overlay::mesh::float::outline::offset::OutlineOffset;
use i_overlay::mesh::float::style::{LineJoin, OutlineStyle};
use i_overlay::string::clip::ClipRule;

/// A closed contour (the first point is not repeated).
pub type Contour = Vec<DVec2>;

/// Options of the outline; lengths in plate mm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OutlineOptions {
    /// Outward offset of the silhouette (4); negative shrinks it.
    pub offset_mm: f64,
    /// Base tab `[width, height]` (60 × 8); `[0, 0]` for none.
    pub base_tab_mm: [f64; 2],
    /// Laser kerf (0.2): the cut path runs half of it outside the designed outline.
    pub kerf_mm: f64,
    /// Width of the bridge joining a separate piece to the main one (4).
    pub bridge_width_mm: f64,
    /// Silhouette pieces smaller than this fraction of the largest piece's area are dropped (0.01).
    pub min_piece_fraction: f64,
    /// Segment length of the round joins relative to their radius (0.05 rad).
    pub arc_step: f64,
    /// Growth of the engraving clip region beyond the silhouette (0.01).
    pub clip_tolerance_mm: f64,
}

impl Default for OutlineOptions {
    fn default() -> Self {
        Self {
            offset_mm: 4.0,
            base_tab_mm: [60.0, 8.0],
            kerf_mm: 0.2,
            bridge_width_mm: 4.0,
            min_piece_fraction: 0.01,
            arc_step: 0.05,
            clip_tolerance_mm: 0.01,
        }
    }
}

impl OutlineOptions {
    /// Checks that every value is finite and in range.
    pub fn validate(&self) -> Result<()> {
        let [w, h] = self.base_tab_mm;
        if !self.offset_mm.is_finite() {
            return Err(Error::input(format!(
                "--outline-offset must be a finite number of mm, got {}",
                self.offset_mm
            )));
        }
        if !(w.is_finite() && h.is_finite() && w >= 0.0 && h >= 0.0) || ((w == 0.0) != (h == 0.0)) {
            return Err(Error::input(format!(
                "--base-tab {w}x{h}: width and height must both be > 0 mm (or 0x0 for no tab)"
            )));
        }
        if !self.kerf_mm.is_finite() || !(0.0..5.0).contains(&self.kerf_mm) {
            return Err(Error::input(format!("--kerf must be between 0 and 5 mm, got {}", self.kerf_mm)));
        }
        if !self.bridge_width_mm.is_finite() || self.bridge_width_mm <= 0.0 {
            return Err(Error::input(format!("--bridge-width must be > 0 mm, got {}", self.bridge_width_mm)));
        }
        if !(0.0..1.0).contains(&self.min_piece_fraction) {
            return Err(Error::input("outline: min_piece_fraction must be in [0, 1)"));
        }
        if !(self.arc_step > 0.0 && self.arc_step < 1.0)
            || self.clip_tolerance_mm.is_nan()
            || self.clip_tolerance_mm < 0.0
        {
            return Err(Error::input("outline: arc_step must be in (0, 1) and clip_tolerance_mm >= 0"));
        }
        Ok(())
    }

    /// How far a round join's chords may lie inside its arc for an offset of `r` mm, plus a
    /// micrometre for the integer rounding inside i_overlay.
    fn arc_tolerance(&self, r: f64) -> f64 {
        2.0 * r.abs() * (1.0 - (self.arc_step / 2.0).cos()) + 1e-3
    }

    fn has_tab(&self) -> bool {
        self.base_tab_mm[0] > 0.0 && self.base_tab_mm[1] > 0.0
    }
}

/// The silhouette: outer boundaries of the union of the projected triangles.
#[derive(Debug, Clone, Default)]
pub struct Silhouette {
    /// Kept pieces, counter-clockwise (in x-right, y-up orientation of the numbers).
    pub pieces: Vec<Contour>,
    /// Pieces dropped for being under `min_piece_fraction` of the largest.
    pub dropped: usize,
}

/// The union of `triangles` (view coordinates; depth ignored) and its pieces; see the module docs.
/// Errors when nothing of the mesh is seen (all triangles edge-on).
pub fn silhouette(triangles: &[[DVec3; 3]], min_piece_fraction: f64) -> Result<Silhouette> {
    let mut contours: Vec<Vec<[f64; 2]>> = Vec::with_capacity(triangles.len());
    let mut scale: f64 = 0.0;
    for t in triangles {
        for p in t {
            scale = scale.max(p.x.abs()).max(p.y.abs());
        }
    }
    // Triangles thinner than this (relative to the picture) add nothing and upset no one if left out.
    let min_area = (1e-9 * scale).powi(2);
    for t in triangles {
        let [a, b, c] = t.map(|p| p.truncate());
        let area = (b - a).perp_dot(c - a);
        if area.abs() <= min_area {
            continue;
        }
        let tri = if area > 0.0 { [a, b, c] } else { [a, c, b] };
        contours.push(tri.iter().map(|p| [p.x, p.y]).collect());
    }
    if contours.is_empty() {
        return Err(Error::input("view: the mesh is seen edge-on: its silhouette has no area; choose another --view"));
    }
    let shapes = contours.simplify_shape(FillRule::NonZero);
    let outers: Vec<Contour> = outer_contours(&shapes);
    let areas: Vec<f64> = outers.iter().map(|c| signed_area(c).abs()).collect();
    let largest = areas.iter().cloned().fold(0.0, f64::max);
    let mut out = Silhouette::default();
    for (i, c) in outers.iter().enumerate() {
        // A piece inside another piece's hole is part of that piece's outline.
        let nested = outers.iter().enumerate().any(|(j, o)| j != i && areas[j] > areas[i] && point_in_polygon(c[0], o));
        if nested {
            continue;
        }
        if areas[i] < min_piece_fraction * largest {
            out.dropped += 1;
        } else {
            out.pieces.push(c.clone());
        }
    }
    Ok(out)
}

/// The outline and what was made on the way.
#[derive(Debug, Clone)]
pub struct Outline {
    /// The designed outline (the size of the finished part), one closed contour.
    pub designed: Contour,
    /// The cut path: `designed` offset outward by half the kerf.
    pub cut: Contour,
    /// The base tab `[xmin, ymin, xmax, ymax]` (the strip that goes into the LED base), if any.
    pub tab: Option<[f64; 4]>,
    /// Where engraving may go: the silhouette grown by the clip tolerance (positive offset), or
    /// the shrunk outline (negative offset); shapes of contours as i_overlay returns them.
    pub engrave_region: Vec<Vec<Vec<[f64; 2]>>>,
    /// Bridges added to join separate pieces.
    pub bridges: usize,
}

/// Builds the outline of `silhouette` (see the module docs). Errors when a negative offset
/// leaves nothing.
pub fn outline(silhouette: &Silhouette, options: &OutlineOptions) -> Result<Outline> {
    let pieces: Vec<Vec<[f64; 2]>> = silhouette.pieces.iter().map(|c| to_arrays(c)).collect();
    if pieces.is_empty() {
        return Err(Error::input("outline: the silhouette has no pieces"));
    }
    let round = |r: f64| OutlineStyle::new(r).line_join(LineJoin::Round(options.arc_step));
    let clip = options.clip_tolerance_mm;
    let (shaped, engrave_region) = if options.offset_mm >= 0.0 {
        let grown = options.offset_mm + clip + options.arc_tolerance(options.offset_mm + clip);
        let region = if clip > 0.0 { pieces.outline(&round(clip)) } else { pieces.simplify_shape(FillRule::NonZero) };
        (pieces.outline(&round(grown)), region)
    } else {
        let shrunk = pieces.outline(&round(options.offset_mm));
        (shrunk.clone(), shrunk)
    };
    let mut outers = outer_contours(&shaped);
    outers.retain(|c| signed_area(c).abs() > 1e-9);
    if outers.is_empty() {
        return Err(Error::input(format!(
            "--outline-offset {}: the negative offset is larger than the shape (nothing is left of the outline)",
            options.offset_mm
        )));
    }
    let mut parts: Vec<Vec<[f64; 2]>> = outers.iter().map(|c| to_arrays(c)).collect();
    let tab = options.has_tab().then(|| tab_rectangle(&outers, options.base_tab_mm));
    if let Some(t) = tab {
        // The rectangle reaches up into the shape to fill a rounded bottom (see tab_rectangle).
        parts.push(rect(t[0], t[4], t[2], t[3]));
    }
    let mut merged = union_outers(&parts);
    let mut bridges = 0;
    while merged.len() > 1 && bridges < 4 * (silhouette.pieces.len() + 1) {
        // Join the piece nearest the main (largest) one, then union again.
        let main = (0..merged.len())
            .max_by(|&a, &b| signed_area(&merged[a]).abs().total_cmp(&signed_area(&merged[b]).abs()))
            .unwrap();
        let (mut best, mut best_pair) = (f64::INFINITY, (DVec2::ZERO, DVec2::ZERO));
        for (i, c) in merged.iter().enumerate() {
            if i == main {
                continue;
            }
            let (p, q, d) = closest_points(c, &merged[main]);
            if d < best {
                best = d;
                best_pair = (p, q);
            }
        }
        let (p, q) = best_pair;
        let mut all: Vec<Vec<[f64; 2]>> = merged.iter().map(|c| to_arrays(c)).collect();
        all.push(bridge(p, q, options.bridge_width_mm));
        merged = union_outers(&all);
        bridges += 1;
    }
    let designed = merged
        .into_iter()
        .max_by(|a, b| signed_area(a).abs().total_cmp(&signed_area(b).abs()))
        .ok_or_else(|| Error::other("outline: the union came out empty"))?;
    let cut = if options.kerf_mm > 0.0 {
        let half = options.kerf_mm / 2.0;
        let grown = vec![to_arrays(&designed)].outline(&round(half + options.arc_tolerance(half)));
        outer_contours(&grown)
            .into_iter()
            .max_by(|a, b| signed_area(a).abs().total_cmp(&signed_area(b).abs()))
            .unwrap_or_else(|| designed.clone())
    } else {
        designed.clone()
    };
    Ok(Outline { designed, cut, tab: tab.map(|t| [t[0], t[1], t[2], t[3]]), engrave_region, bridges })
}

/// The tab `[xmin, ymin, xmax, ymax, ytop]`: the strip `[ymin, ymax]` under the lowest point of
/// `outers`, centred on the footprint (the x-range of the contour points within 5% of the height,
/// at least 1 mm, of the bottom), and `ytop ≤ ymin`: how far the rectangle reaches up into the
/// shape to fill the space under a rounded bottom (at most the tab height).
fn tab_rectangle(outers: &[Contour], [w, h]: [f64; 2]) -> [f64; 5] {
    let all = || outers.iter().flatten();
    let y_min = all().map(|p| p.y).fold(f64::INFINITY, f64::min);
    let y_max = all().map(|p| p.y).fold(f64::NEG_INFINITY, f64::max);
    let band = (0.05 * (y_max - y_min)).max(1.0);
    let (fx0, fx1) = all()
        .filter(|p| p.y >= y_max - band)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| (a.min(p.x), b.max(p.x)));
    let cx = (fx0 + fx1) / 2.0;
    let (x0, x1) = (cx - w / 2.0, cx + w / 2.0);
    // Along verticals across the tab, the lowest crossing of the outline: the bottom there.
    let samples = 64;
    let mut top = y_max;
    for k in 0..=samples {
        let x = x0 + (x1 - x0) * k as f64 / samples as f64;
        let mut bottom: Option<f64> = None;
        for c in outers {
            for i in 0..c.len() {
                let (a, b) = (c[i], c[(i + 1) % c.len()]);
                if (a.x <= x) != (b.x <= x) {
                    let y = a.y + (b.y - a.y) * (x - a.x) / (b.x - a.x);
                    bottom = Some(bottom.map_or(y, |v: f64| v.max(y)));
                }
            }
        }
        if let Some(b) = bottom {
            top = top.min(b);
        }
    }
    // Overlap a little so the union is one piece even where the bottom is flat.
    let overlap = 0.5f64.min(h / 2.0);
    let y_top = top.max(y_max - h) - overlap;
    [x0, y_max, x1, y_max + h, y_top]
}

/// Clips `segments` to the engraving region of `outline`; returns polylines.
pub fn clip_to_region(segments: &[[DVec2; 2]], region: &[Vec<Vec<[f64; 2]>>]) -> Vec<Vec<DVec2>> {
    let paths: Vec<Vec<DVec2>> = segments.iter().map(|s| s.to_vec()).collect();
    clip_paths_to_region(&paths, region)
}

/// Clips open polylines to the engraving region; returns the polylines inside.
pub fn clip_paths_to_region(lines: &[Vec<DVec2>], region: &[Vec<Vec<[f64; 2]>>]) -> Vec<Vec<DVec2>> {
    if lines.is_empty() || region.is_empty() {
        return Vec::new();
    }
    let paths: Vec<Vec<[f64; 2]>> = lines.iter().map(|l| l.iter().map(|p| [p.x, p.y]).collect()).collect();
    let rule = ClipRule { invert: false, boundary_included: true };
    let clipped = paths.clip_by(&region.to_vec(), FillRule::NonZero, rule);
    clipped
        .into_iter()
        .map(|p| p.into_iter().map(|[x, y]| DVec2::new(x, y)).collect::<Vec<_>>())
        .filter(|p: &Vec<DVec2>| p.len() >= 2 && p.windows(2).any(|w| w[0].distance(w[1]) > 1e-9))
        .collect()
}

/// The outer contours of a union result, as `DVec2` contours.
fn outer_contours(shapes: &[Vec<Vec<[f64; 2]>>]) -> Vec<Contour> {
    shapes
        .iter()
        .filter_map(|s| s.first())
        .map(|c| c.iter().map(|&[x, y]| DVec2::new(x, y)).collect())
        .filter(|c: &Contour| c.len() >= 3)
        .collect()
}

/// Union of contours (non-zero), keeping outer boundaries only.
fn union_outers(parts: &[Vec<[f64; 2]>]) -> Vec<Contour> {
    let oriented: Vec<Vec<[f64; 2]>> = parts
        .iter()
        .map(|c| {
            let v: Contour = c.iter().map(|&[x, y]| DVec2::new(x, y)).collect();
            if signed_area(&v) < 0.0 {
                c.iter().rev().cloned().collect()
            } else {
                c.clone()
            }
        })
        .collect();
    let shapes = oriented.simplify_shape(FillRule::NonZero);
    let outers = outer_contours(&shapes);
    // Islands inside another's hole are part of it.
    let areas: Vec<f64> = outers.iter().map(|c| signed_area(c).abs()).collect();
    outers
        .iter()
        .enumerate()
        .filter(|(i, c)| {
            !outers.iter().enumerate().any(|(j, o)| j != *i && areas[j] > areas[*i] && point_in_polygon(c[0], o))
        })
        .map(|(_, c)| c.clone())
        .collect()
}

fn to_arrays(c: &[DVec2]) -> Vec<[f64; 2]> {
    c.iter().map(|p| [p.x, p.y]).collect()
}

fn rect(x0: f64, y0: f64, x1: f64, y1: f64) -> Vec<[f64; 2]> {
    vec![[x0, y0], [x1, y0], [x1, y1], [x0, y1]]
}

/// A rectangle `width` wide from `p` to `q`, reaching half its width past both ends (into the
/// two pieces it joins).
fn bridge(p: DVec2, q: DVec2, width: f64) -> Vec<[f64; 2]> {
    let d = (q - p).try_normalize().unwrap_or(DVec2::X);
    let n = d.perp() * (width / 2.0);
    let (a, b) = (p - d * (width / 2.0), q + d * (width / 2.0));
    to_arrays(&[a - n, b - n, b + n, a + n])
}

/// The signed area of a closed contour (positive counter-clockwise, x right, y up).
pub fn signed_area(c: &[DVec2]) -> f64 {
    let n = c.len();
    (0..n).map(|i| c[i].perp_dot(c[(i + 1) % n])).sum::<f64>() / 2.0
}

/// Whether `p` is inside the closed contour `c` (even-odd crossing test).
pub fn point_in_polygon(p: DVec2, c: &[DVec2]) -> bool {
    let mut inside = false;
    let n = c.len();
    for i in 0..n {
        let (a, b) = (c[i], c[(i + 1) % n]);
        if (a.y > p.y) != (b.y > p.y) {
            let x = a.x + (p.y - a.y) * (b.x - a.x) / (b.y - a.y);
            if p.x < x {
                inside = !inside;
            }
        }
    }
    inside
}

/// Distance from `p` to the segment `a`–`b`, and the nearest point.
pub fn point_segment(p: DVec2, a: DVec2, b: DVec2) -> (f64, DVec2) {
    let ab = b - a;
    let t = if ab.length_squared() > 0.0 { ((p - a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0) } else { 0.0 };
    let q = a + ab * t;
    (p.distance(q), q)
}

/// The closest pair of points of two closed contours `(on a, on b, distance)` (vertex to edge,
/// both ways: exact for polygons that do not cross).
fn closest_points(a: &[DVec2], b: &[DVec2]) -> (DVec2, DVec2, f64) {
    let mut best = (a[0], b[0], f64::INFINITY);
    for (from, to, flip) in [(a, b, false), (b, a, true)] {
        for &p in from {
            for i in 0..to.len() {
                let (d, q) = point_segment(p, to[i], to[(i + 1) % to.len()]);
                if d < best.2 {
                    best = if flip { (q, p, d) } else { (p, q, d) };
                }
            }
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square_tris(x0: f64, y0: f64, side: f64) -> Vec<[DVec3; 3]> {
        let p = |x: f64, y: f64| DVec3::new(x0 + x * side, y0 + y * side, 0.0);
        vec![[p(0.0, 0.0), p(1.0, 0.0), p(1.0, 1.0)], [p(0.0, 0.0), p(0.0, 1.0), p(1.0, 1.0)]]
    }

    #[test]
    fn union_of_triangles_of_either_winding_is_the_square() {
        let s = silhouette(&square_tris(0.0, 0.0, 10.0), 0.01).unwrap();
        assert_eq!(s.pieces.len(), 1);
        assert!((signed_area(&s.pieces[0]).abs() - 100.0).abs() < 1e-6);
    }

    #[test]
    fn small_pieces_are_dropped_and_far_ones_bridged() {
        let mut tris = square_tris(0.0, 0.0, 40.0);
        tris.extend(square_tris(100.0, 0.0, 3.0)); // 9 mm² < 1% of 1600 mm²: dropped
        tris.extend(square_tris(0.0, -80.0, 20.0)); // 400 mm², 60 mm away: bridged
        let s = silhouette(&tris, 0.01).unwrap();
        assert_eq!((s.pieces.len(), s.dropped), (2, 1));
        // Without a tab: the two squares offset by 4 mm (48 × 48 and 28 × 28, corners rounded with
        // radius 4) and a 4 mm bridge across the 52 mm gap between them.
        let no_tab = OutlineOptions { base_tab_mm: [0.0, 0.0], ..Default::default() };
        let o = outline(&s, &no_tab).unwrap();
        assert_eq!((o.bridges, o.tab), (1, None));
        // (The effective offset includes the clip and arc tolerances of the module docs.)
        let r = 4.01 + no_tab.arc_tolerance(4.01);
        let rounded = |side: f64| (side + 2.0 * r).powi(2) - 4.0 * r * r + std::f64::consts::PI * r * r;
        let expected = rounded(40.0) + rounded(20.0) + 4.0 * (60.0 - 2.0 * r);
        let area = signed_area(&o.designed).abs();
        assert!((area - expected).abs() < 2.0, "{area} vs {expected}");
        // With the default 60 × 8 tab: under the main square's bottom (y = 44), centred on it.
        let o = outline(&s, &OutlineOptions::default()).unwrap();
        let t = o.tab.unwrap();
        assert!((t[1] - 44.0).abs() < 0.02 && (t[3] - 52.0).abs() < 0.02, "{t:?}");
        assert!((t[0] + 10.0).abs() < 0.01 && (t[2] - 50.0).abs() < 0.01, "{t:?}");
        let inside = |x: f64, y: f64| point_in_polygon(DVec2::new(x, y), &o.designed);
        assert!(inside(t[0] + 0.01, t[3] - 0.01) && inside(t[2] - 0.01, t[1] + 0.01) && inside(20.0, 48.0));
        assert!(!inside(t[0] - 0.1, t[1] + 1.0) && !inside(20.0, t[3] + 0.1));
        // The cut path lies half the kerf outside the designed outline.
        for p in &o.cut {
            assert!(!point_in_polygon(*p, &o.designed));
            let d = (0..o.designed.len())
                .map(|i| point_segment(*p, o.designed[i], o.designed[(i + 1) % o.designed.len()]).0)
                .fold(f64::INFINITY, f64::min);
            assert!((d - 0.1).abs() < 0.01, "{d}");
        }
    }

    #[test]
    fn a_negative_offset_larger_than_the_shape_is_an_error() {
        let s = silhouette(&square_tris(0.0, 0.0, 10.0), 0.01).unwrap();
        let e = outline(&s, &OutlineOptions { offset_mm: -6.0, ..Default::default() }).unwrap_err();
        assert!(e.message.contains("larger than the shape"), "{}", e.message);
        let o =
            outline(&s, &OutlineOptions { offset_mm: -2.0, base_tab_mm: [0.0, 0.0], ..Default::default() }).unwrap();
        assert!((signed_area(&o.designed).abs() - 36.0).abs() < 0.05);
    }
}
