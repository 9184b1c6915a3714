//! How good a plate will look, from its 2D pattern alone, before anything is cut.
//!
//! [`plate_quality`] measures what a customer sees on the lit plate:
//! - `fill`: how much of the figure the wireframe covers. The outer cut contour is rasterised at
//!   [`PIXEL_MM`], the base tab left out, and the shape shrunk inward by the outline offset plus
//!   half the kerf (back to the silhouette). A square grid of cells twice the drawing's line
//!   pitch is laid over it (see below); fill is the share of the cells lying wholly inside the
//!   shrunk shape that an engraved line passes through, averaged over 4 grid offsets (0 and half
//!   a cell in x and y).
//! - The line pitch is measured on the drawing itself (`drawn_pitch`): probe lines every
//!   [`PROBE_MM`] across the plate, in x and in y, and the median gap between the engraved lines
//!   they cross; the smaller of the two directions. For the paper's grid this is its quad edge,
//!   which is what the "twice the median engraved segment" meant; for the slices and
//!   depth styles, whose smooth lines have no corners to end a segment at, it is their
//!   `--spacing` as it lands on the plate (segment lengths there measured the polylines'
//!   sampling and made the cell 1–2 mm against a 3 mm pitch, so a fully hatched figure scored
//!   0.5–0.85 and warned that it would be dark).
//! - Without any gap to measure (a single line) the cell falls back to twice the median
//!   *stroke*: the runs of the joined line graph between nodes
//!   that are junctions or ends (degree other than 2) or corners (the line turns by more than
//!   [`CORNER_DEG`]). A wireframe edge between two grid corners is one stroke however finely it
//!   was sampled, and a smooth contour curve is one stroke between the grid lines it meets, so the
//!   cell follows the wireframe's spacing and not the vertex density of the contour and style
//!   polylines (raw polyline segments of those are a tenth of a millimetre and made the cell
//!   0.3 mm, where every cell with a line nearby counts as filled and fill meant nothing).
//! - `pieces`: connected components of the engraved line graph, segment end points within
//!   [`JOIN_MM`] joined and duplicate segments merged. The graph's nodes are also the places
//!   where two engraved lines cross or touch (come within [`JOIN_MM`] of each other): on the lit
//!   plate a contour drawn across the wireframe is one figure with it, not a separate crumb, so
//!   two lines that cross are one piece whether or not they share an end point. `largest_share` is the largest piece's
//!   share of the engraved length, `specks` the pieces shorter than [`SPECK_MM`], `lone_quads`
//!   the pieces that are one closed loop with 4 corners (a single floating quad).
//! - `warnings`: each figure past its documented threshold ([`FILL_WARN`], [`LARGEST_SHARE_WARN`],
//!   [`LONE_QUADS_WARN`], [`SPECKS_WARN`]), in words.

use crate::mesh::topology::UnionFind;
use crate::pattern::{Pattern, Polyline};
use glam::DVec2;
use serde::Serialize;
use std::collections::HashMap;

/// Raster resolution of the silhouette (mm per pixel).
pub const PIXEL_MM: f64 = 0.5;
/// End points closer than this are one node of the line graph, and lines that pass this close
/// to each other touch (mm).
pub const JOIN_MM: f64 = 0.05;
/// Probe lines of `drawn_pitch` lie this far apart (mm).
pub const PROBE_MM: f64 = 1.0;
/// The bin of the hash that finds crossing lines (mm): about a grid cell of the wireframe.
const CROSS_CELL_MM: f64 = 2.0;
/// A degree-2 node of the line graph where the line turns by more than this (degrees) ends a
/// stroke (a quad's corner does; a finely sampled curve's vertices do not).
pub const CORNER_DEG: f64 = 30.0;
/// A piece shorter than this is a speck (mm of engraving).
pub const SPECK_MM: f64 = 20.0;
/// Warn when the wireframe covers less than this share of the figure.
pub const FILL_WARN: f64 = 0.85;
/// Warn when the largest piece holds less than this share of the engraving.
pub const LARGEST_SHARE_WARN: f64 = 0.9;
/// Warn when there are more lone quads than this.
pub const LONE_QUADS_WARN: usize = 3;
/// Warn when there are more specks than this.
pub const SPECKS_WARN: usize = 10;

/// The plate-quality report (`plate_quality` in `pattern --json`, `run --json`, report.json).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PlateQuality {
    /// Share of the figure's cells the engraving passes through (0–1).
    pub fill: f64,
    /// Connected pieces of the engraving.
    pub pieces: usize,
    /// The largest piece's share of the engraved length (0–1).
    pub largest_share: f64,
    /// Pieces under [`SPECK_MM`] of engraving.
    pub specks: usize,
    /// Pieces that are a single closed 4-corner loop.
    pub lone_quads: usize,
    /// The fill grid's cell (mm): twice the drawing's line pitch (see the module docs).
    pub cell_mm: f64,
    /// Thresholds passed, in words (empty for a good plate).
    pub warnings: Vec<String>,
}

impl PlateQuality {
    /// The summary line: "wireframe covers 96% of the figure in 1 piece".
    pub fn summary(&self) -> String {
        format!(
            "wireframe covers {:.0}% of the figure in {} piece{}",
            100.0 * self.fill,
            self.pieces,
            if self.pieces == 1 { "" } else { "s" }
        )
    }
}

/// The quality of `pattern` (plate mm), whose base tab is the box `tab_mm` (`[xmin, ymin, xmax,
/// ymax]`, if any) and whose cut outline lies `outline_offset_mm` outside the silhouette plus half
/// of `kerf_mm`. See the module docs. A pattern without engraving has fill 0 and no pieces; one
/// without a cut contour has fill 0.
pub fn plate_quality(
    pattern: &Pattern,
    tab_mm: Option<[f64; 4]>,
    outline_offset_mm: f64,
    kerf_mm: f64,
) -> PlateQuality {
    let segments: Vec<[DVec2; 2]> = pattern.engrave.iter().flat_map(Polyline::segments).collect();
    let joined = JoinedLines::of(&segments);
    let graph = joined.pieces();
    let cell = 2.0
        * drawn_pitch(&segments).unwrap_or_else(|| {
            let mut lengths: Vec<f64> = joined.strokes().into_iter().filter(|l| *l > 0.0).collect();
            lengths.sort_by(f64::total_cmp);
            lengths.get(lengths.len() / 2).copied().unwrap_or(0.0)
        });
    let shrink = outline_offset_mm.max(0.0) + 0.5 * kerf_mm.max(0.0);
    let fill = match outer_contour(pattern) {
        Some(contour) if cell > 0.0 => {
            let mask = Mask::silhouette(contour, tab_mm, shrink);
            mask.fill(&segments, cell)
        }
        _ => 0.0,
    };
    let mut q = PlateQuality {
        fill,
        pieces: graph.pieces,
        largest_share: graph.largest_share,
        specks: graph.specks,
        lone_quads: graph.lone_quads,
        cell_mm: cell,
        warnings: Vec::new(),
    };
    if q.fill < FILL_WARN {
        q.warnings.push(format!(
            "the wireframe covers only {:.0}% of the figure (under {:.0}%): parts of the subject will be dark",
            100.0 * q.fill,
            100.0 * FILL_WARN
        ));
    }
    if q.pieces > 0 && q.largest_share < LARGEST_SHARE_WARN {
        q.warnings.push(format!(
            "the engraving is in {} pieces and the largest holds only {:.0}% of it (under {:.0}%): scattered lines",
            q.pieces,
            100.0 * q.largest_share,
            100.0 * LARGEST_SHARE_WARN
        ));
    }
    if q.lone_quads > LONE_QUADS_WARN {
        q.warnings.push(format!("{} lone single quads (over {LONE_QUADS_WARN}): squares floating apart", q.lone_quads));
    }
    if q.specks > SPECKS_WARN {
        q.warnings.push(format!("{} specks under {SPECK_MM} mm (over {SPECKS_WARN})", q.specks));
    }
    q
}

/// Whether segments `pq` and `rs` cross or come within `tol` of each other.
fn segments_within(p: DVec2, q: DVec2, r: DVec2, s: DVec2, tol: f64) -> bool {
    let cross = |o: DVec2, a: DVec2, b: DVec2| (a - o).perp_dot(b - o);
    let (d1, d2) = (cross(r, s, p), cross(r, s, q));
    let (d3, d4) = (cross(p, q, r), cross(p, q, s));
    if d1 * d2 < 0.0 && d3 * d4 < 0.0 {
        return true;
    }
    let to_segment = |x: DVec2, a: DVec2, b: DVec2| {
        let ab = b - a;
        let t = if ab.length_squared() > 0.0 { ((x - a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0) } else { 0.0 };
        x.distance(a + t * ab)
    };
    to_segment(p, r, s).min(to_segment(q, r, s)).min(to_segment(r, p, q)).min(to_segment(s, p, q)) <= tol
}

/// The drawing's line pitch (mm): along probe lines every [`PROBE_MM`] in x (and then in y), the
/// gaps between consecutive engraved lines the probe crosses (gaps under [`JOIN_MM`] are one
/// line touching itself), their median per direction, the smaller of the two. A grid gives its
/// cell side both ways; parallel slices give their spacing across them (along them the gaps are
/// long, so the smaller is the spacing). `None` when no probe crosses two lines.
fn drawn_pitch(segments: &[[DVec2; 2]]) -> Option<f64> {
    let (mut lo, mut hi) = (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY));
    for p in segments.iter().flatten() {
        lo = lo.min(*p);
        hi = hi.max(*p);
    }
    if !(lo.x <= hi.x && lo.y <= hi.y) {
        return None;
    }
    let mut medians = Vec::new();
    for axis in 0..2 {
        let across = 1 - axis;
        let probes = ((hi[axis] - lo[axis]) / PROBE_MM).floor() as usize + 1;
        let mut hits: Vec<Vec<f64>> = vec![Vec::new(); probes];
        for [a, b] in segments {
            let (a0, b0) = (a[axis], b[axis]);
            if a0 == b0 {
                continue;
            }
            let (min, max) = (a0.min(b0), a0.max(b0));
            // Probe i lies at lo + (i + ½) PROBE_MM; this segment spans [min, max).
            let first = ((min - lo[axis]) / PROBE_MM - 0.5).ceil().max(0.0) as usize;
            for (i, hit) in hits.iter_mut().enumerate().skip(first) {
                let x = lo[axis] + (i as f64 + 0.5) * PROBE_MM;
                if x >= max {
                    break;
                }
                hit.push(a[across] + (x - a0) / (b0 - a0) * (b[across] - a[across]));
            }
        }
        let mut gaps = Vec::new();
        for mut h in hits {
            h.sort_by(f64::total_cmp);
            gaps.extend(h.windows(2).map(|w| w[1] - w[0]).filter(|g| *g > JOIN_MM));
        }
        if !gaps.is_empty() {
            let mid = gaps.len() / 2;
            medians.push(*gaps.select_nth_unstable_by(mid, f64::total_cmp).1);
        }
    }
    medians.into_iter().reduce(f64::min)
}

/// The closed cut polyline with the largest area.
fn outer_contour(pattern: &Pattern) -> Option<&[DVec2]> {
    pattern
        .cut
        .iter()
        .filter(|c| c.points.len() >= 3)
        .max_by(|a, b| polygon_area(&a.points).total_cmp(&polygon_area(&b.points)))
        .map(|c| c.points.as_slice())
}

fn polygon_area(p: &[DVec2]) -> f64 {
    let n = p.len();
    (0..n).map(|i| p[i].perp_dot(p[(i + 1) % n])).sum::<f64>().abs() / 2.0
}

/// The line-graph figures.
struct Graph {
    pieces: usize,
    largest_share: f64,
    specks: usize,
    lone_quads: usize,
}

/// The engraved segments as a graph: end points within [`JOIN_MM`] are one node (named by a
/// representative end point's index into `ends`), duplicate and zero-length edges dropped.
struct JoinedLines {
    ends: Vec<DVec2>,
    /// `(a, b, length)` with `a < b`, sorted, no duplicates.
    edges: Vec<(u32, u32, f64)>,
    /// Every drawn segment (duplicates and those inside one node included) with the node of its
    /// first end. The crossing test runs on these and not on the edges between the nodes'
    /// representative points: a node joins a run of end points each within [`JOIN_MM`] of the
    /// next, so its representative may lie well over [`JOIN_MM`] from a segment's end (a 0.2 mm
    /// stub sampled every 0.03 mm is one or two nodes), and a stub whose real end lay on a line
    /// was counted as a piece apart.
    shapes: Vec<(u32, [DVec2; 2])>,
}

impl JoinedLines {
    fn of(segments: &[[DVec2; 2]]) -> Self {
        // Nodes: end points joined through a hash of JOIN_MM cells (each point checks the 3 × 3
        // cells around its own).
        let ends: Vec<DVec2> = segments.iter().flat_map(|s| [s[0], s[1]]).collect();
        let key = |p: DVec2| ((p.x / JOIN_MM).floor() as i64, (p.y / JOIN_MM).floor() as i64);
        let mut cells: HashMap<(i64, i64), Vec<u32>> = HashMap::new();
        for (i, &p) in ends.iter().enumerate() {
            cells.entry(key(p)).or_default().push(i as u32);
        }
        let mut uf = UnionFind::new(ends.len());
        for (i, &p) in ends.iter().enumerate() {
            let (cx, cy) = key(p);
            for dx in -1..=1 {
                for dy in -1..=1 {
                    for &j in cells.get(&(cx + dx, cy + dy)).into_iter().flatten() {
                        if (j as usize) < i && ends[j as usize].distance(p) <= JOIN_MM {
                            uf.union(i as u32, j);
                        }
                    }
                }
            }
        }
        // Edges between nodes, duplicates (same two nodes) merged, zero-length ones dropped.
        let mut edges: Vec<(u32, u32, f64)> = segments
            .iter()
            .enumerate()
            .filter_map(|(s, seg)| {
                let (a, b) = (uf.find(2 * s as u32), uf.find(2 * s as u32 + 1));
                (a != b).then(|| (a.min(b), a.max(b), seg[0].distance(seg[1])))
            })
            .collect();
        edges.sort_by_key(|x| (x.0, x.1));
        edges.dedup_by(|x, y| (x.0, x.1) == (y.0, y.1));
        let shapes = segments.iter().enumerate().map(|(s, seg)| (uf.find(2 * s as u32), *seg)).collect();
        Self { ends, edges, shapes }
    }

    /// Incident edges per node (CSR over the node ids, which index `ends`): `(start, incident)`.
    fn incidence(&self) -> (Vec<u32>, Vec<u32>) {
        let n = self.ends.len();
        let mut start = vec![0u32; n + 1];
        for &(a, b, _) in &self.edges {
            start[a as usize + 1] += 1;
            start[b as usize + 1] += 1;
        }
        for i in 0..n {
            start[i + 1] += start[i];
        }
        let mut fill = start.clone();
        let mut incident = vec![0u32; 2 * self.edges.len()];
        for (e, &(a, b, _)) in self.edges.iter().enumerate() {
            for v in [a, b] {
                incident[fill[v as usize] as usize] = e as u32;
                fill[v as usize] += 1;
            }
        }
        (start, incident)
    }

    /// The node at the other end of edge `e` from `v`.
    fn other(&self, e: u32, v: u32) -> u32 {
        let (a, b, _) = self.edges[e as usize];
        if a == v {
            b
        } else {
            a
        }
    }

    /// Per node: whether a stroke passes through it (degree 2, turning by at most [`CORNER_DEG`]).
    fn pass_through(&self, start: &[u32], incident: &[u32]) -> Vec<bool> {
        let cos_corner = CORNER_DEG.to_radians().cos();
        (0..self.ends.len())
            .map(|v| {
                let es = &incident[start[v] as usize..start[v + 1] as usize];
                if es.len() != 2 {
                    return false;
                }
                let p = self.ends[v];
                let d0 = (p - self.ends[self.other(es[0], v as u32) as usize]).normalize_or_zero();
                let d1 = (self.ends[self.other(es[1], v as u32) as usize] - p).normalize_or_zero();
                d0.dot(d1) >= cos_corner
            })
            .collect()
    }

    /// The lengths of the strokes: maximal runs of edges through pass-through nodes (a closed run
    /// without a break is one stroke).
    fn strokes(&self) -> Vec<f64> {
        let n = self.ends.len();
        let (start, incident) = self.incidence();
        let around = |v: u32| &incident[start[v as usize] as usize..start[v as usize + 1] as usize];
        let through = self.pass_through(&start, &incident);
        let other = |e: u32, v: u32| self.other(e, v);
        let mut used = vec![false; self.edges.len()];
        let mut strokes = Vec::new();
        // Walks from node `v` along edge `e` until a break node (or back to an used edge).
        let walk = |mut v: u32, mut e: u32, used: &mut [bool]| {
            let mut length = 0.0;
            while !used[e as usize] {
                used[e as usize] = true;
                length += self.edges[e as usize].2;
                v = other(e, v);
                if !through[v as usize] {
                    break;
                }
                let es = around(v);
                e = if es[0] == e { es[1] } else { es[0] };
            }
            length
        };
        for v in 0..n as u32 {
            if !through[v as usize] {
                for &e in around(v) {
                    if !used[e as usize] {
                        strokes.push(walk(v, e, &mut used));
                    }
                }
            }
        }
        // What is left are closed loops of pass-through nodes.
        for e in 0..self.edges.len() as u32 {
            if !used[e as usize] {
                strokes.push(walk(self.edges[e as usize].0, e, &mut used));
            }
        }
        strokes
    }

    /// Joins, in `uf`, the nodes of every two drawn segments that cross or pass within
    /// [`JOIN_MM`] of each other (the crossings of the drawing are nodes of its line graph too).
    /// Segments are binned in a hash of [`CROSS_CELL_MM`] cells by their bounding boxes grown by [`JOIN_MM`];
    /// each pair sharing a cell is tested once it is not already in one piece.
    fn join_crossings(&self, uf: &mut UnionFind) {
        let key = |v: f64| (v / CROSS_CELL_MM).floor() as i64;
        let mut cells: HashMap<(i64, i64), Vec<u32>> = HashMap::new();
        for (e, &(_, [p, q])) in self.shapes.iter().enumerate() {
            let (lo, hi) = (p.min(q) - DVec2::splat(JOIN_MM), p.max(q) + DVec2::splat(JOIN_MM));
            for cx in key(lo.x)..=key(hi.x) {
                for cy in key(lo.y)..=key(hi.y) {
                    cells.entry((cx, cy)).or_default().push(e as u32);
                }
            }
        }
        for list in cells.values() {
            for (i, &e) in list.iter().enumerate() {
                let (a, [p, q]) = self.shapes[e as usize];
                for &f in &list[i + 1..] {
                    let (c, [r, s]) = self.shapes[f as usize];
                    if uf.find(a) == uf.find(c) {
                        continue;
                    }
                    if segments_within(p, q, r, s, JOIN_MM) {
                        uf.union(a, c);
                    }
                }
            }
        }
    }

    /// Components of the graph and their figures.
    fn pieces(&self) -> Graph {
        let (ends, edges) = (&self.ends, &self.edges);
        let mut pieces_uf = UnionFind::new(ends.len());
        for &(a, b, _) in edges {
            pieces_uf.union(a, b);
        }
        self.join_crossings(&mut pieces_uf);
        #[derive(Default, Clone, Copy)]
        struct Piece {
            length: f64,
        }
        let mut by_root: HashMap<u32, Piece> = HashMap::new();
        let mut degree: HashMap<u32, u32> = HashMap::new();
        for &(a, b, len) in edges {
            let p = by_root.entry(pieces_uf.find(a)).or_default();
            p.length += len;
            *degree.entry(a).or_default() += 1;
            *degree.entry(b).or_default() += 1;
        }
        let mut nodes_of: HashMap<u32, Vec<u32>> = HashMap::new();
        for &n in degree.keys() {
            nodes_of.entry(pieces_uf.find(n)).or_default().push(n);
        }
        let (start, incident) = self.incidence();
        let through = self.pass_through(&start, &incident);
        let total: f64 = by_root.values().map(|p| p.length).sum();
        let largest = by_root.values().map(|p| p.length).fold(0.0, f64::max);
        let specks = by_root.values().filter(|p| p.length < SPECK_MM).count();
        let lone_quads = by_root
            .iter()
            .filter(|(root, _)| {
                let nodes = &nodes_of[root];
                // One closed loop (every node of degree 2) with 4 corners, however finely sampled.
                nodes.iter().all(|n| degree[n] == 2) && nodes.iter().filter(|&&n| !through[n as usize]).count() == 4
            })
            .count();
        Graph {
            pieces: by_root.len(),
            largest_share: if total > 0.0 { largest / total } else { 0.0 },
            specks,
            lone_quads,
        }
    }
}

/// The shrunk silhouette as a pixel mask with a summed-area table.
struct Mask {
    origin: DVec2,
    width: usize,
    height: usize,
    /// `(width + 1) × (height + 1)` prefix sums of inside pixels.
    integral: Vec<u32>,
}

impl Mask {
    /// Rasterises `contour` (even-odd, pixel centres), clears the tab box, erodes by `shrink` mm.
    fn silhouette(contour: &[DVec2], tab: Option<[f64; 4]>, shrink: f64) -> Self {
        let (mut lo, mut hi) = (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY));
        for &p in contour {
            lo = lo.min(p);
            hi = hi.max(p);
        }
        let origin = lo - DVec2::splat(2.0 * PIXEL_MM);
        let width = ((hi.x - origin.x) / PIXEL_MM).ceil() as usize + 2;
        let height = ((hi.y - origin.y) / PIXEL_MM).ceil() as usize + 2;
        let mut inside = vec![false; width * height];
        let n = contour.len();
        let mut xs = Vec::new();
        for row in 0..height {
            let y = origin.y + (row as f64 + 0.5) * PIXEL_MM;
            xs.clear();
            for i in 0..n {
                let (a, b) = (contour[i], contour[(i + 1) % n]);
                if (a.y <= y) != (b.y <= y) {
                    xs.push(a.x + (y - a.y) / (b.y - a.y) * (b.x - a.x));
                }
            }
            xs.sort_by(f64::total_cmp);
            for pair in xs.chunks_exact(2) {
                let c0 = ((pair[0] - origin.x) / PIXEL_MM - 0.5).ceil().max(0.0) as usize;
                let c1 = ((pair[1] - origin.x) / PIXEL_MM - 0.5).floor();
                if c1 < 0.0 {
                    continue;
                }
                for c in c0..=(c1 as usize).min(width - 1) {
                    inside[row * width + c] = true;
                }
            }
        }
        if let Some([x0, y0, x1, y1]) = tab {
            for row in 0..height {
                let y = origin.y + (row as f64 + 0.5) * PIXEL_MM;
                for col in 0..width {
                    let x = origin.x + (col as f64 + 0.5) * PIXEL_MM;
                    if x >= x0 && x <= x1 && y >= y0 && y <= y1 {
                        inside[row * width + col] = false;
                    }
                }
            }
        }
        // Erosion: a pixel stays when its distance to the nearest outside pixel exceeds `shrink`.
        let d2 = squared_distance_to_outside(&inside, width, height);
        let limit = (shrink / PIXEL_MM).powi(2);
        let mut integral = vec![0u32; (width + 1) * (height + 1)];
        for row in 0..height {
            let mut run = 0u32;
            for col in 0..width {
                run += u32::from(inside[row * width + col] && d2[row * width + col] > limit);
                integral[(row + 1) * (width + 1) + col + 1] = integral[row * (width + 1) + col + 1] + run;
            }
        }
        Self { origin, width, height, integral }
    }

    /// Inside pixels in columns `c0..c1`, rows `r0..r1` (clamped to the mask).
    fn count(&self, c0: i64, r0: i64, c1: i64, r1: i64) -> u32 {
        let cl = |v: i64, m: usize| v.clamp(0, m as i64) as usize;
        let (c0, c1, r0, r1) = (cl(c0, self.width), cl(c1, self.width), cl(r0, self.height), cl(r1, self.height));
        let w = self.width + 1;
        self.integral[r1 * w + c1] + self.integral[r0 * w + c0]
            - self.integral[r0 * w + c1]
            - self.integral[r1 * w + c0]
    }

    /// The mean over 4 grid offsets of (cells wholly inside with engraving) ÷ (cells wholly inside).
    fn fill(&self, segments: &[[DVec2; 2]], cell: f64) -> f64 {
        let extent = DVec2::new(self.width as f64, self.height as f64) * PIXEL_MM;
        let mut shares = Vec::new();
        for offset in [DVec2::ZERO, DVec2::new(0.5, 0.0), DVec2::new(0.0, 0.5), DVec2::new(0.5, 0.5)] {
            let start = self.origin - offset * cell;
            let nx = ((extent.x + cell) / cell).ceil() as usize + 1;
            let ny = ((extent.y + cell) / cell).ceil() as usize + 1;
            let mut lit = vec![false; nx * ny];
            for s in segments {
                mark_cells(&mut lit, nx, ny, (s[0] - start) / cell, (s[1] - start) / cell);
            }
            let (mut whole, mut engraved) = (0usize, 0usize);
            for cy in 0..ny {
                for cx in 0..nx {
                    // The pixels any part of the cell overlaps.
                    let x0 = start.x + cx as f64 * cell;
                    let y0 = start.y + cy as f64 * cell;
                    let c0 = ((x0 - self.origin.x) / PIXEL_MM).floor() as i64;
                    let c1 = ((x0 + cell - self.origin.x) / PIXEL_MM).ceil() as i64;
                    let r0 = ((y0 - self.origin.y) / PIXEL_MM).floor() as i64;
                    let r1 = ((y0 + cell - self.origin.y) / PIXEL_MM).ceil() as i64;
                    if c0 < 0 || r0 < 0 || c1 > self.width as i64 || r1 > self.height as i64 {
                        continue;
                    }
                    if self.count(c0, r0, c1, r1) as i64 == (c1 - c0) * (r1 - r0) {
                        whole += 1;
                        engraved += usize::from(lit[cy * nx + cx]);
                    }
                }
            }
            if whole > 0 {
                shares.push(engraved as f64 / whole as f64);
            }
        }
        if shares.is_empty() {
            0.0
        } else {
            shares.iter().sum::<f64>() / shares.len() as f64
        }
    }
}

/// Marks every cell of an `nx × ny` grid (unit cells) that the segment `a → b` (cell units)
/// passes through (Amanatides–Woo traversal).
fn mark_cells(lit: &mut [bool], nx: usize, ny: usize, a: DVec2, b: DVec2) {
    let (mut cx, mut cy) = (a.x.floor() as i64, a.y.floor() as i64);
    let (ex, ey) = (b.x.floor() as i64, b.y.floor() as i64);
    let d = b - a;
    let step_x = if d.x > 0.0 { 1 } else { -1 };
    let step_y = if d.y > 0.0 { 1 } else { -1 };
    let t_delta_x = if d.x != 0.0 { (1.0 / d.x).abs() } else { f64::INFINITY };
    let t_delta_y = if d.y != 0.0 { (1.0 / d.y).abs() } else { f64::INFINITY };
    let next_edge = |c: i64, s: i64| if s > 0 { (c + 1) as f64 } else { c as f64 };
    let mut t_max_x = if d.x != 0.0 { (next_edge(cx, step_x) - a.x) / d.x } else { f64::INFINITY };
    let mut t_max_y = if d.y != 0.0 { (next_edge(cy, step_y) - a.y) / d.y } else { f64::INFINITY };
    let steps = (ex - cx).abs() + (ey - cy).abs();
    for _ in 0..=steps {
        if cx >= 0 && cy >= 0 && (cx as usize) < nx && (cy as usize) < ny {
            lit[cy as usize * nx + cx as usize] = true;
        }
        if cx == ex && cy == ey {
            break;
        }
        if t_max_x < t_max_y {
            t_max_x += t_delta_x;
            cx += step_x;
        } else {
            t_max_y += t_delta_y;
            cy += step_y;
        }
    }
}

/// Exact squared Euclidean distance (pixels²) from each pixel to the nearest outside pixel
/// (Felzenszwalb–Huttenlocher, separable); pixels beyond the mask count as outside.
fn squared_distance_to_outside(inside: &[bool], width: usize, height: usize) -> Vec<f64> {
    let big = 1e18;
    let mut g = vec![0.0f64; width * height];
    // Columns first, with the outside beyond the mask border.
    let mut f = vec![0.0; height + 2];
    let mut out = vec![0.0; height + 2];
    for col in 0..width {
        f[0] = 0.0;
        f[height + 1] = 0.0;
        for row in 0..height {
            f[row + 1] = if inside[row * width + col] { big } else { 0.0 };
        }
        distance_1d(&f, &mut out);
        for row in 0..height {
            g[row * width + col] = out[row + 1];
        }
    }
    let mut f = vec![0.0; width + 2];
    let mut out = vec![0.0; width + 2];
    let mut result = vec![0.0; width * height];
    for row in 0..height {
        f[0] = 0.0;
        f[width + 1] = 0.0;
        f[1..=width].copy_from_slice(&g[row * width..(row + 1) * width]);
        distance_1d(&f, &mut out);
        result[row * width..(row + 1) * width].copy_from_slice(&out[1..=width]);
    }
    result
}

/// The 1D squared distance transform of sampled function `f` (lower envelope of parabolas).
fn distance_1d(f: &[f64], out: &mut [f64]) {
    let n = f.len();
    let mut v = vec![0usize; n];
    let mut z = vec![0.0f64; n + 1];
    let mut k = 0usize;
    z[0] = f64::NEG_INFINITY;
    z[1] = f64::INFINITY;
    for q in 1..n {
        loop {
            let p = v[k];
            let s = ((f[q] + (q * q) as f64) - (f[p] + (p * p) as f64)) / (2.0 * (q as f64 - p as f64));
            if s <= z[k] && k > 0 {
                k -= 1;
                continue;
            }
            if s <= z[k] {
                // k == 0 and the new parabola is lower everywhere: replace.
                v[0] = q;
                z[0] = f64::NEG_INFINITY;
                z[1] = f64::INFINITY;
                break;
            }
            k += 1;
            v[k] = q;
            z[k] = s;
            z[k + 1] = f64::INFINITY;
            break;
        }
    }
    let mut k = 0;
    for (q, o) in out.iter_mut().enumerate().take(n) {
        while z[k + 1] < q as f64 {
            k += 1;
        }
        let d = q as f64 - v[k] as f64;
        *o = d * d + f[v[k]];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square(x0: f64, y0: f64, s: f64) -> Polyline {
        Polyline::closed(vec![
            DVec2::new(x0, y0),
            DVec2::new(x0 + s, y0),
            DVec2::new(x0 + s, y0 + s),
            DVec2::new(x0, y0 + s),
        ])
    }

    /// A wireframe of `n × n` squares of side `s` from `(x0, y0)`, as separate open segments.
    fn wire_grid(x0: f64, y0: f64, n: usize, s: f64) -> Vec<Polyline> {
        let mut out = Vec::new();
        for i in 0..=n {
            let t = i as f64 * s;
            out.push(Polyline::open(vec![DVec2::new(x0, y0 + t), DVec2::new(x0 + n as f64 * s, y0 + t)]));
            out.push(Polyline::open(vec![DVec2::new(x0 + t, y0), DVec2::new(x0 + t, y0 + n as f64 * s)]));
        }
        // Split into unit segments so the median segment is `s`.
        out.iter()
            .flat_map(|p| {
                let (a, b) = (p.points[0], p.points[1]);
                (0..n).map(move |k| {
                    Polyline::open(vec![a.lerp(b, k as f64 / n as f64), a.lerp(b, (k + 1) as f64 / n as f64)])
                })
            })
            .collect()
    }

    #[test]
    fn a_full_grid_fills_its_outline_in_one_piece() {
        // 100 mm square of 5 mm squares; the cut 4.1 mm outside it.
        let pattern = Pattern { engrave: wire_grid(10.0, 10.0, 20, 5.0), cut: vec![square(5.9, 5.9, 108.2)] };
        let q = plate_quality(&pattern, None, 4.0, 0.2);
        assert!(q.fill > 0.99, "{q:?}");
        assert_eq!(q.pieces, 1);
        assert!((q.largest_share - 1.0).abs() < 1e-12);
        assert_eq!((q.specks, q.lone_quads), (0, 0));
        assert!((q.cell_mm - 10.0).abs() < 1e-12);
        assert!(q.warnings.is_empty());
        assert_eq!(q.summary(), "wireframe covers 100% of the figure in 1 piece");
    }

    #[test]
    fn parallel_smooth_slices_get_their_pitch_as_the_cell_and_fill_their_figure() {
        // A 100 mm disc hatched by 33 horizontal chords 3 mm apart, each finely sampled and
        // a little wavy (no corners): the cell is twice the 3 mm pitch and the disc is filled.
        let (c, r) = (DVec2::new(60.0, 60.0), 50.0);
        let mut engrave = Vec::new();
        for k in -16..=16 {
            let y = 3.0 * k as f64;
            let half = (r * r - y * y).sqrt() - 0.5;
            let points = (0..=400)
                .map(|i| {
                    let x = -half + 2.0 * half * i as f64 / 400.0;
                    c + DVec2::new(x, y + 0.3 * (x / 7.0).sin())
                })
                .collect();
            engrave.push(Polyline::open(points));
        }
        let rim: Vec<DVec2> = (0..720)
            .map(|i| {
                let t = i as f64 / 720.0 * std::f64::consts::TAU;
                c + (r + 4.1) * DVec2::new(t.cos(), t.sin())
            })
            .collect();
        let q = plate_quality(&Pattern { engrave, cut: vec![Polyline::closed(rim)] }, None, 4.0, 0.2);
        assert!((q.cell_mm - 6.0).abs() < 0.2, "{q:?}");
        assert!(q.fill > 0.97, "{q:?}");
        // A single line has no gap to measure.
        assert!(drawn_pitch(&[[DVec2::ZERO, DVec2::X]]).is_none());
    }

    /// `lines` with every segment cut into `k` equal pieces, chained as one polyline each.
    fn resampled(lines: &[Polyline], k: usize) -> Vec<Polyline> {
        lines
            .iter()
            .map(|p| {
                let mut points = Vec::new();
                for [a, b] in p.segments() {
                    points.extend((0..k).map(|j| a.lerp(b, j as f64 / k as f64)));
                }
                if !p.closed {
                    points.push(*p.points.last().unwrap());
                }
                Polyline { points, closed: p.closed }
            })
            .collect()
    }

    #[test]
    fn finely_resampled_lines_keep_the_cell_and_the_fill() {
        // The grid as drawn, and the same grid with every 5 mm edge in 25 pieces of 0.2 mm (as the
        // contour and style polylines are sampled), plus a finely sampled circle inside the figure
        // and a lone quad whose sides are resampled: same cell, same fill, the quad still lone.
        let grid = wire_grid(10.0, 10.0, 20, 5.0);
        let cut = vec![square(5.9, 5.9, 108.2)];
        let coarse = plate_quality(&Pattern { engrave: grid.clone(), cut: cut.clone() }, None, 4.0, 0.2);
        let mut fine = resampled(&grid, 25);
        let circle: Vec<DVec2> = (0..400)
            .map(|i| {
                let t = i as f64 / 400.0 * std::f64::consts::TAU;
                DVec2::new(61.3 + 27.1 * t.cos(), 62.7 + 27.1 * t.sin())
            })
            .collect();
        fine.push(Polyline::closed(circle));
        fine.extend(resampled(&[square(150.0, 150.0, 5.0)], 10));
        let fine = plate_quality(&Pattern { engrave: fine, cut }, None, 4.0, 0.2);
        assert!((fine.cell_mm - coarse.cell_mm).abs() < 1e-9, "{fine:?} vs {coarse:?}");
        assert!((fine.fill - coarse.fill).abs() < 1e-9, "{fine:?} vs {coarse:?}");
        assert_eq!(fine.lone_quads, 1);
        // Raw segments would have made the cell 0.4 mm.
        assert!(fine.cell_mm > 9.9);
    }

    #[test]
    fn half_a_figure_engraved_fills_half_and_lone_quads_are_counted() {
        // The wireframe covers the left half of a 100 × 100 figure; three lone 5 mm squares float
        // in the right half (each 20 mm of line: not specks, but lone quads); one duplicated segment.
        let mut engrave = wire_grid(10.0, 10.0, 10, 5.0);
        for k in 0..10 {
            let x = 10.0 + 5.0 * k as f64;
            engrave.push(Polyline::open(vec![DVec2::new(x, 60.0), DVec2::new(x + 5.0, 60.0)]));
        }
        engrave.push(engrave[0].clone());
        let mut grid_lower = wire_grid(10.0, 60.0, 10, 5.0);
        engrave.append(&mut grid_lower);
        for k in 0..3 {
            engrave.push(square(75.0, 20.0 + 25.0 * k as f64, 5.0));
        }
        let pattern = Pattern { engrave, cut: vec![square(5.9, 5.9, 108.2)] };
        let q = plate_quality(&pattern, None, 4.0, 0.2);
        assert_eq!(q.pieces, 4);
        assert_eq!(q.lone_quads, 3);
        assert_eq!(q.specks, 0);
        // Lengths: the 50 × 100 grid has 21 lines of 50 + 11 of 100 = 2150 mm (the shared row at
        // y = 60 and the repeated segment once), and 3 × 20 mm lone quads.
        assert!((q.largest_share - 2150.0 / 2210.0).abs() < 1e-9, "{}", q.largest_share);
        // Fill: the left half lit plus the lone quads' cells, over the whole 100 × 100.
        assert!((0.5..0.67).contains(&q.fill), "{q:?}");
        assert!(q.warnings.iter().any(|w| w.contains("covers only")));
    }

    #[test]
    fn the_base_tab_is_left_out_of_the_figure() {
        // A 100 × 100 figure fully engraved, plus a 60 × 40 tab below it with no engraving.
        let cut = Polyline::closed(vec![
            DVec2::new(5.9, 5.9),
            DVec2::new(114.1, 5.9),
            DVec2::new(114.1, 114.1),
            DVec2::new(90.0, 114.1),
            DVec2::new(90.0, 154.1),
            DVec2::new(30.0, 154.1),
            DVec2::new(30.0, 114.1),
            DVec2::new(5.9, 114.1),
        ]);
        let pattern = Pattern { engrave: wire_grid(10.0, 10.0, 20, 5.0), cut: vec![cut] };
        let with_tab = plate_quality(&pattern, Some([30.0, 110.0, 90.0, 154.1]), 4.0, 0.2);
        assert!(with_tab.fill > 0.99, "{with_tab:?}");
        let without = plate_quality(&pattern, None, 4.0, 0.2);
        assert!(without.fill < 0.95, "{without:?}");
    }

    #[test]
    fn end_points_within_the_join_distance_are_one_node() {
        let engrave = [
            Polyline::open(vec![DVec2::new(0.0, 0.0), DVec2::new(15.0, 0.0)]),
            Polyline::open(vec![DVec2::new(15.04, 0.0), DVec2::new(30.0, 0.0)]),
            Polyline::open(vec![DVec2::new(30.2, 0.0), DVec2::new(40.0, 0.0)]),
        ];
        let g = JoinedLines::of(&engrave.iter().flat_map(Polyline::segments).collect::<Vec<_>>()).pieces();
        assert_eq!(g.pieces, 2);
        assert_eq!(g.specks, 1);
    }

    #[test]
    fn lines_that_cross_or_touch_are_one_piece() {
        let seg = |a: [f64; 2], b: [f64; 2]| Polyline::open(vec![DVec2::from(a), DVec2::from(b)]);
        // An X (no shared end point), a T whose stem ends 0.03 mm from the bar, and a line 0.1 mm
        // beside the bar, which does not touch it.
        let engrave = [
            seg([0.0, 0.0], [30.0, 30.0]),
            seg([0.0, 30.0], [30.0, 0.0]),
            seg([100.0, 0.0], [140.0, 0.0]),
            seg([120.0, 0.03], [120.0, 25.0]),
            seg([100.0, -0.1], [140.0, -0.1]),
        ];
        let g = JoinedLines::of(&engrave.iter().flat_map(Polyline::segments).collect::<Vec<_>>()).pieces();
        assert_eq!(g.pieces, 3);
        // A lone quad crossed by a contour stroke is part of a figure, not a lone quad.
        let mut crossed = vec![square(0.0, 0.0, 10.0)];
        assert_eq!(
            JoinedLines::of(&crossed.iter().flat_map(Polyline::segments).collect::<Vec<_>>()).pieces().lone_quads,
            1
        );
        crossed.push(seg([-5.0, 5.0], [15.0, 5.5]));
        let g = JoinedLines::of(&crossed.iter().flat_map(Polyline::segments).collect::<Vec<_>>()).pieces();
        assert_eq!((g.pieces, g.lone_quads), (1, 0));
    }

    /// A stub sampled every 0.03 mm (with one 0.06 mm step) whose last point lies on a bar is
    /// two nodes of the graph, their representatives (the first point of each run) 0.18 mm and
    /// more from the bar: it still touches the bar.
    #[test]
    fn a_densely_sampled_stub_ending_on_a_line_touches_it() {
        let stub = |lift: f64| {
            let ys = [0.30, 0.27, 0.24, 0.18, 0.15, 0.12, 0.09, 0.06, 0.03, 0.0];
            Polyline::open(ys.iter().map(|y| DVec2::new(10.0, y + lift)).collect())
        };
        let bar = Polyline::open(vec![DVec2::new(0.0, 0.0), DVec2::new(30.0, 0.0)]);
        let pieces = |engrave: &[Polyline]| {
            JoinedLines::of(&engrave.iter().flat_map(Polyline::segments).collect::<Vec<_>>()).pieces().pieces
        };
        assert_eq!(pieces(&[bar.clone(), stub(0.0)]), 1);
        // 0.1 mm short of the bar it is a piece apart.
        assert_eq!(pieces(&[bar, stub(0.1)]), 2);
    }

    #[test]
    fn crossing_joins_match_an_all_pairs_check() {
        // Pseudo-random short and long segments over 60 mm; the binned search must join exactly
        // what testing every pair joins.
        let mut x = 12345u64;
        let mut next = || {
            x = x.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (x >> 11) as f64 / (1u64 << 53) as f64
        };
        let segments: Vec<[DVec2; 2]> = (0..400)
            .map(|i| {
                let a = DVec2::new(60.0 * next(), 60.0 * next());
                let len = if i % 10 == 0 { 25.0 } else { 1.5 };
                let t = std::f64::consts::TAU * next();
                [a, a + len * next() * DVec2::new(t.cos(), t.sin())]
            })
            .collect();
        let joined = JoinedLines::of(&segments);
        let mut uf = UnionFind::new(joined.ends.len());
        for &(a, b, _) in &joined.edges {
            uf.union(a, b);
        }
        let mut brute = UnionFind::new(joined.ends.len());
        for &(a, b, _) in &joined.edges {
            brute.union(a, b);
        }
        joined.join_crossings(&mut uf);
        for &(a, b, _) in &joined.edges {
            for &(c, d, _) in &joined.edges {
                let [p, q, r, s] = [a, b, c, d].map(|n| joined.ends[n as usize]);
                if segments_within(p, q, r, s, JOIN_MM) {
                    brute.union(a, c);
                }
            }
        }
        let mut crossings = 0;
        for &(a, _, _) in &joined.edges {
            for &(c, _, _) in &joined.edges {
                assert_eq!(uf.find(a) == uf.find(c), brute.find(a) == brute.find(c));
                crossings += usize::from(brute.find(a) == brute.find(c) && a != c);
            }
        }
        assert!(crossings > 100, "the segments should cross often ({crossings})");
    }

    #[test]
    fn segment_distance_matches_sampling() {
        let p = |x: f64, y: f64| DVec2::new(x, y);
        assert!(segments_within(p(0.0, 0.0), p(2.0, 2.0), p(0.0, 2.0), p(2.0, 0.0), 0.0));
        assert!(!segments_within(p(0.0, 0.0), p(2.0, 0.0), p(3.0, -1.0), p(3.0, 1.0), 0.5));
        assert!(segments_within(p(0.0, 0.0), p(2.0, 0.0), p(2.4, -1.0), p(2.4, 1.0), 0.5));
        assert!(!segments_within(p(0.0, 0.0), p(2.0, 0.0), p(0.0, 0.2), p(2.0, 0.2), 0.1));
    }

    #[test]
    fn the_distance_transform_matches_brute_force() {
        let (w, h) = (13, 9);
        let inside: Vec<bool> = (0..w * h).map(|i| (i * 7 + i / 5) % 11 != 0 && i % w != 0).collect();
        let d = squared_distance_to_outside(&inside, w, h);
        for r in 0..h as i64 {
            for c in 0..w as i64 {
                let mut best = f64::INFINITY;
                for rr in -1..=h as i64 {
                    for cc in -1..=w as i64 {
                        let out = rr < 0
                            || cc < 0
                            || rr >= h as i64
                            || cc >= w as i64
                            || !inside[(rr * w as i64 + cc) as usize];
                        if out {
                            best = best.min(((rr - r).pow(2) + (cc - c).pow(2)) as f64);
                        }
                    }
                }
                assert_eq!(d[(r * w as i64 + c) as usize], best, "pixel {r},{c}");
            }
        }
    }
}
