//! Projection to the plate and hidden-line removal (paper §IV step 5).
//!
//! [`Projector`] maps model mm to **view coordinates**: plate millimetres (the plate scale already
//! applied), x right, y **down**, the object's centre at the origin; the outline stage translates
//! them onto the plate. It also gives each point a depth `z` (larger = nearer the viewer) that is
//! affine in view coordinates over any triangle — the depth itself for the orthographic
//! projection, `s·(D²/w − D)` for the perspective one (`w` the distance from the eye plane, `D` the
//! eye's distance from the centre), which is in plate mm near the centre.
//!
//! Hidden lines ([`visible_edges`]): every distinct quad edge is sampled at pixel steps and each
//! sample compared with a depth buffer of the **triangle** mesh rasterised at
//! [`HiddenOptions::pixel_mm`] (0.1 mm on the plate). A sample is visible when nothing in the
//! buffer is nearer than its own depth plus a tolerance: [`HiddenOptions::depth_tolerance_mm`], plus
//! [`HiddenOptions::chord_factor`] × the edge's plate length (a quad edge is a chord of the finer
//! triangle surface and sags below it by up to L²/8R, i.e. L/8 where the surface bends with a
//! radius as small as the quad; where the normals at its two ends turn by more, as a
//! curvature-aligned quad's do over a nose or a brow, the arc's own sag `L·tan(θ/4)/2`, at most
//! 0.3 L) divided by the cosine between the view direction and the normal
//! of the most front-facing quad at the edge (the sag is along the normal; along the line of
//! sight it grows as the surface turns away; the cosine is clamped at
//! [`HiddenOptions::min_facing_cos`]), plus a per-triangle slope offset
//! ([`HiddenOptions::slope_pixels`] pixels of the triangle's depth slope, capped at
//! [`HiddenOptions::max_slope_offset_mm`]) so that a steep surface does not hide its own lines
//! between pixel centres. Each edge is split where visibility changes, at the midpoint between two
//! samples (±half a pixel); hidden gaps and visible pieces shorter than
//! [`HiddenOptions::min_piece_mm`] are closed and dropped, which removes single-pixel flicker.
//!
//! Draped edges ([`visible_draped_edges`], the `field` style on a scan): each quad edge is first
//! laid on the triangle surface as a polyline ([`super::drape`], [`DrapedEdges`]) and then tested
//! as any line on the surface is ([`visible_polylines`]: the depth tolerance and the slope offset,
//! no chord allowance, since nothing sags); only the edges that could not be draped keep the
//! chord test above.

use super::drape::{drape_edges, merge_collinear, DrapeSurface};
use super::orient::Camera;
use crate::error::{Error, Result};
use crate::mesh::{Mesh, QuadMesh};
use glam::{DVec2, DVec3};
use rayon::prelude::*;
use std::collections::HashMap;

/// The projection (`--projection`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Projection {
    /// Parallel rays: sizes do not depend on depth (the default; what the paper does).
    Orthographic,
    /// A pinhole camera whose field of view (degrees) just holds the bounding sphere.
    Perspective {
        /// Full opening angle of the view cone, in degrees (0 < fov < 180).
        fov_deg: f64,
    },
}

/// Maps model points to view coordinates and depth (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Projector {
    /// The camera.
    pub camera: Camera,
    /// Plate mm per model mm (at the centre, for the perspective projection).
    pub scale: f64,
    /// Eye distance from the centre (model mm) for the perspective projection; `None` for ortho.
    pub eye_distance: Option<f64>,
}

impl Projector {
    /// A projector for `camera` at `scale` plate mm per model mm. Errors for a field of view
    /// outside (0, 180) degrees or a non-positive scale.
    pub fn new(camera: Camera, projection: Projection, scale: f64) -> Result<Projector> {
        if !scale.is_finite() || scale <= 0.0 {
            return Err(Error::input(format!("view: the scale must be > 0, got {scale}")));
        }
        let eye_distance = match projection {
            Projection::Orthographic => None,
            Projection::Perspective { fov_deg } => {
                if !fov_deg.is_finite() || fov_deg <= 0.0 || fov_deg >= 180.0 {
                    return Err(Error::input(format!(
                        "--fov must be between 0 and 180 degrees (exclusive), got {fov_deg}"
                    )));
                }
                // The cone of half-angle fov/2 touches the bounding sphere.
                Some(camera.radius.max(1e-9) / (fov_deg.to_radians() / 2.0).sin())
            }
        };
        Ok(Projector { camera, scale, eye_distance })
    }

    /// The same projector at another scale.
    pub fn with_scale(&self, scale: f64) -> Projector {
        Projector { scale, ..*self }
    }

    /// View coordinates (plate mm, y down, centre at the origin) and depth of model point `p`.
    #[inline]
    pub fn project(&self, p: DVec3) -> (DVec2, f64) {
        let c = &self.camera;
        let q = p - c.center;
        let (x, y, d) = (q.dot(c.right), q.dot(c.up), q.dot(c.eye));
        let s = self.scale;
        match self.eye_distance {
            None => (DVec2::new(s * x, -s * y), s * d),
            Some(dist) => {
                let w = (dist - d).max(1e-9 * dist);
                let k = dist / w;
                (DVec2::new(s * x * k, -s * y * k), s * (dist * k - dist))
            }
        }
    }

    /// How many depth units one plate mm of depth is at model point `p` (1 for ortho; `(D/w)²`
    /// for the perspective projection).
    #[inline]
    pub fn depth_units_per_mm(&self, p: DVec3) -> f64 {
        match self.eye_distance {
            None => 1.0,
            Some(dist) => {
                let w = (dist - (p - self.camera.center).dot(self.camera.eye)).max(1e-9 * dist);
                (dist / w).powi(2)
            }
        }
    }
}

/// Every triangle of `mesh` in view coordinates with depth: `[(x, y, z); 3]`. Faces with repeated
/// ids are left out.
pub fn project_triangles(mesh: &Mesh, projector: &Projector) -> Vec<[DVec3; 3]> {
    let projected: Vec<(DVec2, f64)> = mesh.points.iter().map(|p| projector.project(p.as_dvec3())).collect();
    mesh.faces
        .iter()
        .filter(|f| f[0] != f[1] && f[1] != f[2] && f[0] != f[2])
        .map(|f| {
            f.map(|v| {
                let (xy, z) = projected[v as usize];
                DVec3::new(xy.x, xy.y, z)
            })
        })
        .collect()
}

/// Whether hidden lines are removed (`--hidden`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HiddenMode {
    /// Keep only what the surface does not hide (default).
    Remove,
    /// Draw every quad edge (a see-through wireframe).
    Keep,
}

/// Options of [`visible_edges`]; all lengths are plate mm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HiddenOptions {
    /// Remove or keep hidden lines.
    pub mode: HiddenMode,
    /// Depth-buffer pixel size (0.1).
    pub pixel_mm: f64,
    /// Depth tolerance of every sample (0.05).
    pub depth_tolerance_mm: f64,
    /// Extra tolerance per mm of the edge's plate length, for the chord's sag below a finer
    /// triangle surface (0.125 = L/8). Set it to 0 when the surface is the quads' own triangles
    /// (a quad OBJ): the edges then lie on it, and any allowance only lets hidden lines peek out
    /// past silhouettes.
    pub chord_factor: f64,
    /// Smallest cosine the chord tolerance is divided by (0.15: at most 6.7 times L/8).
    pub min_facing_cos: f64,
    /// Slope offset of each rasterised triangle, in pixels of its depth slope (1.5).
    pub slope_pixels: f64,
    /// Cap of the slope offset (1.0), so that steep surfaces still hide what is well behind them.
    pub max_slope_offset_mm: f64,
    /// Visible pieces and hidden gaps shorter than this are dropped and closed (0.2).
    pub min_piece_mm: f64,
}

impl Default for HiddenOptions {
    fn default() -> Self {
        Self {
            mode: HiddenMode::Remove,
            pixel_mm: 0.1,
            depth_tolerance_mm: 0.05,
            chord_factor: 0.125,
            min_facing_cos: 0.15,
            slope_pixels: 1.5,
            max_slope_offset_mm: 1.0,
            min_piece_mm: 0.2,
        }
    }
}

/// Largest depth buffer accepted, in pixels (a 400 × 400 mm picture at 0.1 mm is 16 M).
pub const MAX_DEPTH_PIXELS: usize = 64_000_000;

/// Rows of the depth buffer rasterised together (one parallel task).
const BAND_ROWS: usize = 32;

/// Rasterises triangle `t` into `band`, the rows `row0..` of a depth buffer with the given
/// `(origin, pixel, width, height)`: every pixel centre inside the triangle (edges inclusive, with
/// a little slack so shared edges leave no cracks for lines to leak through) keeps the larger of
/// its depth and the triangle's, lowered by the slope offset.
fn rasterise(
    (origin, pixel, width, height): (DVec2, f64, usize, usize),
    band: &mut [f32],
    row0: usize,
    t: &[DVec3; 3],
    options: &HiddenOptions,
) {
    // Pixel space: pixel (i, j) has its centre at (i + 0.5, j + 0.5).
    let to_px = |p: DVec3| DVec3::new((p.x - origin.x) / pixel, (p.y - origin.y) / pixel, p.z);
    let [a, b, c] = t.map(to_px);
    let area = (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x);
    if area.abs() < 1e-12 {
        return;
    }
    // Depth plane z = zx·x + zy·y + z0 in pixel units.
    let zx = ((b.z - a.z) * (c.y - a.y) - (c.z - a.z) * (b.y - a.y)) / area;
    let zy = ((c.z - a.z) * (b.x - a.x) - (b.z - a.z) * (c.x - a.x)) / area;
    let offset = (options.slope_pixels * (zx.abs() + zy.abs())).min(options.max_slope_offset_mm);
    let x0 = a.x.min(b.x).min(c.x).floor().max(0.0) as usize;
    let x1 = (a.x.max(b.x).max(c.x).ceil() as usize).min(width);
    let band_rows = band.len() / width.max(1);
    let y0 = (a.y.min(b.y).min(c.y).floor().max(0.0) as usize).max(row0);
    let y1 = (a.y.max(b.y).max(c.y).ceil() as usize).min(height).min(row0 + band_rows);
    let sign = area.signum();
    let eps = -1e-9 * area.abs();
    let edge = |p: DVec3, q: DVec3, x: f64, y: f64| sign * ((q.x - p.x) * (y - p.y) - (q.y - p.y) * (x - p.x));
    for j in y0..y1 {
        let y = j as f64 + 0.5;
        let row = (j - row0) * width;
        for i in x0..x1 {
            let x = i as f64 + 0.5;
            if edge(a, b, x, y) >= eps && edge(b, c, x, y) >= eps && edge(c, a, x, y) >= eps {
                let z = (a.z + zx * (x - a.x) + zy * (y - a.y) - offset) as f32;
                let cell = &mut band[row + i];
                if z > *cell {
                    *cell = z;
                }
            }
        }
    }
}

/// A depth buffer over a rectangle of view coordinates: per pixel the largest (nearest) depth of
/// the triangles covering its centre, each lowered by its slope offset; `-inf` where none does.
#[derive(Debug, Clone)]
pub struct DepthBuffer {
    origin: DVec2,
    pixel: f64,
    width: usize,
    height: usize,
    depth: Vec<f32>,
}

impl DepthBuffer {
    /// Rasterises `triangles` (view coordinates and depth) at `options.pixel_mm`.
    pub fn build(triangles: &[[DVec3; 3]], options: &HiddenOptions) -> Result<DepthBuffer> {
        let pixel = options.pixel_mm;
        let mut lo = DVec2::splat(f64::INFINITY);
        let mut hi = DVec2::splat(f64::NEG_INFINITY);
        for t in triangles {
            for p in t {
                lo = lo.min(p.truncate());
                hi = hi.max(p.truncate());
            }
        }
        if triangles.is_empty() || !lo.is_finite() || !hi.is_finite() {
            return Ok(DepthBuffer { origin: DVec2::ZERO, pixel, width: 0, height: 0, depth: Vec::new() });
        }
        let origin = lo - DVec2::splat(2.0 * pixel);
        let width = ((hi.x - origin.x) / pixel).ceil() as usize + 3;
        let height = ((hi.y - origin.y) / pixel).ceil() as usize + 3;
        if width.saturating_mul(height) > MAX_DEPTH_PIXELS {
            return Err(Error::input(format!(
                "view: the depth buffer would be {width} x {height} pixels at {pixel} mm; use a coarser pixel"
            )));
        }
        let mut buffer = DepthBuffer { origin, pixel, width, height, depth: vec![f32::NEG_INFINITY; width * height] };
        // Bands of rows in parallel, each rasterising the triangles that reach into it (the
        // depth kept per pixel is a maximum, so the result does not depend on the split).
        let mut bins: Vec<Vec<u32>> = vec![Vec::new(); height.div_ceil(BAND_ROWS)];
        for (k, t) in triangles.iter().enumerate() {
            let (y0, y1) = buffer.rows_of(t);
            if y0 < y1 {
                for bin in &mut bins[y0 / BAND_ROWS..=(y1 - 1) / BAND_ROWS] {
                    bin.push(k as u32);
                }
            }
        }
        let frame = (origin, pixel, width, height);
        buffer.depth.par_chunks_mut(BAND_ROWS * width).zip(&bins).enumerate().for_each(|(b, (band, bin))| {
            for &k in bin {
                rasterise(frame, band, b * BAND_ROWS, &triangles[k as usize], options);
            }
        });
        Ok(buffer)
    }

    /// The pixel rows `y0..y1` a triangle's bounding box covers (clipped to the buffer).
    fn rows_of(&self, t: &[DVec3; 3]) -> (usize, usize) {
        let y = t.map(|p| (p.y - self.origin.y) / self.pixel);
        let y0 = y[0].min(y[1]).min(y[2]).floor().max(0.0) as usize;
        let y1 = (y[0].max(y[1]).max(y[2]).ceil().max(0.0) as usize).min(self.height);
        (y0, y1)
    }

    /// The buffer's depth at view point `p` (`-inf` outside or where no triangle is).
    #[inline]
    pub fn depth_at(&self, p: DVec2) -> f32 {
        let fx = (p.x - self.origin.x) / self.pixel;
        let fy = (p.y - self.origin.y) / self.pixel;
        if fx < 0.0 || fy < 0.0 {
            return f32::NEG_INFINITY;
        }
        let (i, j) = (fx as usize, fy as usize);
        if i >= self.width || j >= self.height {
            return f32::NEG_INFINITY;
        }
        self.depth[j * self.width + i]
    }

    /// The farthest (smallest) buffer depth within `radius` pixels of view point `p` (a square
    /// of `2·radius + 1` pixels; `-inf` where any of them is empty or outside). A line point is
    /// seen when it is near enough to this: an occluding contour lies where the surface folds
    /// away, and beside it the view passes on to what is behind, while the steep front sheet
    /// right at it is nearer by more than any fixed tolerance.
    pub fn farthest_around(&self, p: DVec2, radius: usize) -> f32 {
        if radius == 0 {
            return self.depth_at(p);
        }
        let fx = ((p.x - self.origin.x) / self.pixel).floor();
        let fy = ((p.y - self.origin.y) / self.pixel).floor();
        let r = radius as f64;
        if fx - r < 0.0 || fy - r < 0.0 || fx + r >= self.width as f64 || fy + r >= self.height as f64 {
            return f32::NEG_INFINITY;
        }
        let (i, j) = (fx as usize, fy as usize);
        let mut farthest = f32::INFINITY;
        for row in j - radius..=j + radius {
            let line = &self.depth[row * self.width + i - radius..=row * self.width + i + radius];
            for &d in line {
                farthest = farthest.min(d);
            }
        }
        farthest
    }

    /// `(width, height)` in pixels.
    pub fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }
}

/// The distinct edges of the quads, as pairs of point ids, each once: edges are the same when
/// their end positions are (so unwelded copies of a vertex do not draw an edge twice).
pub fn unique_edges(quads: &QuadMesh) -> Vec<[u32; 2]> {
    edges_with_quads(quads).into_iter().map(|(e, _)| e).collect()
}

/// [`unique_edges`] with the quads that use each edge.
fn edges_with_quads(quads: &QuadMesh) -> Vec<([u32; 2], Vec<u32>)> {
    let key = |v: u32| quads.points[v as usize].to_array().map(f32::to_bits);
    let mut index: HashMap<([u32; 3], [u32; 3]), usize> = HashMap::with_capacity(quads.quads.len() * 2);
    let mut edges: Vec<([u32; 2], Vec<u32>)> = Vec::with_capacity(quads.quads.len() * 2);
    for (qi, q) in quads.quads.iter().enumerate() {
        for k in 0..4 {
            let (a, b) = (q[k], q[(k + 1) % 4]);
            let (ka, kb) = (key(a), key(b));
            if ka == kb {
                continue;
            }
            let pair = if ka < kb { (ka, kb) } else { (kb, ka) };
            let slot = *index.entry(pair).or_insert_with(|| {
                edges.push(([a, b], Vec::new()));
                edges.len() - 1
            });
            edges[slot].1.push(qi as u32);
        }
    }
    edges
}

/// The largest sag the bend of an edge's end normals allows for, as a share of its length (0.3:
/// an arc turning by about 100°); sharper bends are creases, not curves to follow.
const MAX_BEND_SAG: f64 = 0.3;

/// Each quad vertex's normal: the sum of its quads' (diagonal cross products, so weighted by
/// area), normalised; zero for a vertex of no quad or of degenerate ones only.
fn quad_vertex_normals(quads: &QuadMesh) -> Vec<DVec3> {
    let mut n = vec![DVec3::ZERO; quads.points.len()];
    for q in &quads.quads {
        let p = q.map(|v| quads.points[v as usize].as_dvec3());
        let c = (p[2] - p[0]).cross(p[3] - p[1]);
        for &v in q {
            n[v as usize] += c;
        }
    }
    n.into_iter().map(|v| v.normalize_or_zero()).collect()
}

/// Cosine between `eye` and the unit normal of each quad (from its diagonals and winding).
fn quad_facing(quads: &QuadMesh, eye: DVec3) -> Vec<f64> {
    quads
        .quads
        .iter()
        .map(|q| {
            let p = q.map(|v| quads.points[v as usize].as_dvec3());
            (p[2] - p[0]).cross(p[3] - p[1]).try_normalize().map_or(0.0, |n| n.dot(eye))
        })
        .collect()
}

/// The visible pieces of the quad edges in view coordinates, with their totals.
#[derive(Debug, Clone, Default)]
pub struct ProjectedEdges {
    /// Visible pieces of the edges tested as straight chords, each a straight segment.
    pub segments: Vec<[DVec2; 2]>,
    /// Visible pieces of the edges draped on the surface ([`visible_draped_edges`]), each a
    /// polyline (empty for [`visible_edges`]).
    pub polylines: Vec<Vec<DVec2>>,
    /// Plate length of every distinct edge, hidden or not (mm; a draped edge by its polyline).
    pub total_mm: f64,
    /// Plate length of `segments` and `polylines` (mm).
    pub visible_mm: f64,
    /// Distinct quad edges.
    pub edges: usize,
}

impl ProjectedEdges {
    /// Every visible piece as straight segments (the polylines cut at their points).
    pub fn all_segments(&self) -> Vec<[DVec2; 2]> {
        let mut out = self.segments.clone();
        out.extend(self.polylines.iter().flat_map(|l| l.windows(2).map(|w| [w[0], w[1]])));
        out
    }
}

/// What the chord test of an edge needs of its quads: the cosine of each quad with the view
/// direction and each vertex's normal.
struct ChordTest {
    facing: Vec<f64>,
    normals: Vec<DVec3>,
}

impl ChordTest {
    fn new(quads: &QuadMesh, eye: DVec3) -> ChordTest {
        ChordTest { facing: quad_facing(quads, eye), normals: quad_vertex_normals(quads) }
    }

    /// The plate length of the edge `a`–`b` (used by the quads `users`) and its visible pieces
    /// as a straight chord; see the module docs.
    fn pieces(
        &self,
        quads: &QuadMesh,
        (a, b): (u32, u32),
        users: &[u32],
        projector: &Projector,
        depth: &DepthBuffer,
        options: &HiddenOptions,
    ) -> (f64, Vec<[DVec2; 2]>) {
        let (pa, pb) = (quads.points[a as usize].as_dvec3(), quads.points[b as usize].as_dvec3());
        let (sa, sb) = (projector.project(pa).0, projector.project(pb).0);
        let length = sa.distance(sb);
        if length < 1e-9 {
            return (0.0, Vec::new());
        }
        if options.mode == HiddenMode::Keep {
            return (length, vec![[sa, sb]]);
        }
        // Back-facing edges (on a closed surface always behind something) get no cosine boost.
        let cos = users.iter().map(|&q| self.facing[q as usize]).fold(f64::NEG_INFINITY, f64::max);
        // The chord's sag: L/8 of the plate length, or more where the surface bends further
        // between the edge's ends than a quad's radius allows (an arc turning by θ sags by
        // L·tan(θ/4)/2 below its chord: a field quad over a nose or a brow).
        let sag = if options.chord_factor > 0.0 {
            let bend = self.normals[a as usize].angle_between(self.normals[b as usize]);
            let arc = (0.5 * (0.25 * bend).tan()).min(MAX_BEND_SAG) * pa.distance(pb) * projector.scale;
            (options.chord_factor * length).max(if bend.is_finite() { arc } else { 0.0 })
        } else {
            0.0
        };
        let chord = sag / if cos > 0.0 { cos.max(options.min_facing_cos) } else { 1.0 };
        let tolerance = options.depth_tolerance_mm + chord;
        (length, visible_pieces(pa, pb, length, Lookup::at(tolerance), projector, depth, options))
    }
}

/// Projects every distinct quad edge and keeps what `depth` (the triangle mesh's
/// [`DepthBuffer`] under the same projector) does not hide; see the module docs. With
/// [`HiddenMode::Keep`] `depth` is not consulted.
pub fn visible_edges(
    quads: &QuadMesh,
    projector: &Projector,
    depth: &DepthBuffer,
    options: &HiddenOptions,
) -> ProjectedEdges {
    let edges = edges_with_quads(quads);
    let test = ChordTest::new(quads, projector.camera.eye);
    let pieces: Vec<(f64, Vec<[DVec2; 2]>)> = edges
        .par_iter()
        .map(|([a, b], users)| test.pieces(quads, (*a, *b), users, projector, depth, options))
        .collect();
    let mut out = ProjectedEdges { edges: edges.len(), ..Default::default() };
    for (length, segs) in pieces {
        out.total_mm += length;
        for s in segs {
            out.visible_mm += s[0].distance(s[1]);
            out.segments.push(s);
        }
    }
    out
}

/// The distinct quad edges of one quad mesh draped on a triangle surface
/// ([`super::drape`]): what does not depend on the view, so one draping serves every view.
#[derive(Debug, Clone)]
pub struct DrapedEdges {
    /// The distinct edges with the quads that use each (as [`unique_edges`]).
    edges: Vec<([u32; 2], Vec<u32>)>,
    /// Per edge its polyline on the surface, or `None` where it stays a chord.
    lines: Vec<Option<Vec<DVec3>>>,
}

impl DrapedEdges {
    /// Drapes every distinct edge of `quads` on `surface` (the triangles the depth buffer is
    /// built from).
    pub fn new(quads: &QuadMesh, surface: &DrapeSurface) -> DrapedEdges {
        let edges = edges_with_quads(quads);
        let normals = quad_vertex_normals(quads);
        let pairs: Vec<[u32; 2]> = edges.iter().map(|(e, _)| *e).collect();
        let lines = drape_edges(&quads.points, &normals, &pairs, surface);
        DrapedEdges { edges, lines }
    }

    /// `(draped, all)`: how many edges lie on the surface, of how many.
    pub fn counts(&self) -> (usize, usize) {
        (self.lines.iter().filter(|l| l.is_some()).count(), self.lines.len())
    }

    /// The polyline of each draped edge (model mm).
    pub fn lines(&self) -> impl Iterator<Item = &Vec<DVec3>> {
        self.lines.iter().flatten()
    }
}

/// Plate distance within which a draped piece's points are merged into one straight run
/// (0.05 mm, half a depth pixel and a quarter of the laser's line): the polyline keeps a point
/// per triangle it crosses only where the surface bends it visibly on the plate.
pub const DRAPE_MERGE_MM: f64 = 0.05;

/// [`visible_edges`] for edges draped on the surface (`draped`, from the same `quads`): each
/// draped edge is tested as a line on the surface ([`visible_polylines`], the depth tolerance
/// alone, no chord allowance) and its visible pieces kept as polylines, their straight runs
/// merged ([`DRAPE_MERGE_MM`]); the edges left chords are tested as [`visible_edges`] tests them.
pub fn visible_draped_edges(
    quads: &QuadMesh,
    draped: &DrapedEdges,
    projector: &Projector,
    depth: &DepthBuffer,
    options: &HiddenOptions,
) -> ProjectedEdges {
    let on_surface: Vec<Vec<DVec3>> = draped.lines().cloned().collect();
    let visibility = LineVisibility { tolerance_mm: options.depth_tolerance_mm, radius_px: 0 };
    let (lines, draped_total) = visible_polylines(&on_surface, None, projector, depth, options, visibility);
    let test = ChordTest::new(quads, projector.camera.eye);
    let chords: Vec<(f64, Vec<[DVec2; 2]>)> = draped
        .edges
        .par_iter()
        .zip(&draped.lines)
        .filter(|(_, line)| line.is_none())
        .map(|(([a, b], users), _)| test.pieces(quads, (*a, *b), users, projector, depth, options))
        .collect();
    let mut out = ProjectedEdges { edges: draped.edges.len(), total_mm: draped_total, ..Default::default() };
    for (length, segs) in chords {
        out.total_mm += length;
        for s in segs {
            out.visible_mm += s[0].distance(s[1]);
            out.segments.push(s);
        }
    }
    for line in lines {
        let line = merge_collinear(&line, DRAPE_MERGE_MM);
        out.visible_mm += line.windows(2).map(|w| w[0].distance(w[1])).sum::<f64>();
        out.polylines.push(line);
    }
    out
}

/// How [`visible_polylines`] tests lines that lie on the surface.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LineVisibility {
    /// Depth tolerance of every sample (plate mm), on top of the buffer's slope offset.
    pub tolerance_mm: f64,
    /// Neighbourhood of the depth test in pixels (see [`DepthBuffer::farthest_around`]): 0 for
    /// lines across the surface, a few pixels for occluding contours.
    pub radius_px: usize,
}

/// The visible parts of 3D polylines lying on the surface (contours, slices, depth lines) in
/// view coordinates: each segment is tested as a quad edge is (samples at pixel steps, hidden
/// gaps and visible pieces under [`HiddenOptions::min_piece_mm`] closed and dropped), and the
/// pieces that continue one another are joined back into polylines. With [`HiddenMode::Keep`]
/// every line is kept whole. `offsets` (one per point, view mm) moves where each point's depth
/// is looked up: an occluding contour is tested just outside its fold, where the view passes on
/// to what is behind unless something else covers it. Returns the polylines and the projected
/// length before removal (mm).
pub fn visible_polylines(
    lines: &[Vec<DVec3>],
    offsets: Option<&[Vec<DVec2>]>,
    projector: &Projector,
    depth: &DepthBuffer,
    options: &HiddenOptions,
    visibility: LineVisibility,
) -> (Vec<Vec<DVec2>>, f64) {
    let per_line: Vec<(f64, Vec<Vec<DVec2>>)> = lines
        .par_iter()
        .enumerate()
        .map(|(k, line)| {
            let offset = |i: usize| offsets.map_or(DVec2::ZERO, |o| o[k][i]);
            let mut total = 0.0;
            let mut out: Vec<Vec<DVec2>> = Vec::new();
            let mut current: Vec<DVec2> = Vec::new();
            for (i, w) in line.windows(2).enumerate() {
                let (pa, pb) = (w[0], w[1]);
                let (sa, sb) = (projector.project(pa).0, projector.project(pb).0);
                let length = sa.distance(sb);
                if length < 1e-9 {
                    continue;
                }
                total += length;
                let pieces = if options.mode == HiddenMode::Keep {
                    vec![[sa, sb]]
                } else {
                    let test = Lookup {
                        tolerance: visibility.tolerance_mm,
                        radius: visibility.radius_px,
                        offset: [offset(i), offset(i + 1)],
                    };
                    visible_pieces(pa, pb, length, test, projector, depth, options)
                };
                for [a, b] in pieces {
                    if current.last().is_some_and(|&l| l.distance(a) < 1e-9) {
                        current.push(b);
                    } else {
                        if current.len() >= 2 {
                            out.push(std::mem::take(&mut current));
                        }
                        current = vec![a, b];
                    }
                }
                // A piece that stops before the segment's end breaks the chain.
                if current.last().is_some_and(|&l| l.distance(sb) > 1e-9) {
                    if current.len() >= 2 {
                        out.push(std::mem::take(&mut current));
                    }
                    current.clear();
                }
            }
            if current.len() >= 2 {
                out.push(current);
            }
            (total, out)
        })
        .collect();
    let total = per_line.iter().map(|(t, _)| t).sum();
    (per_line.into_iter().flat_map(|(_, l)| l).collect(), total)
}

/// How [`visible_pieces`] looks up the depth of its samples.
#[derive(Debug, Clone, Copy)]
struct Lookup {
    /// Depth tolerance (plate mm).
    tolerance: f64,
    /// Neighbourhood radius (pixels; see [`DepthBuffer::farthest_around`]).
    radius: usize,
    /// View offset of the lookup at the segment's two ends (interpolated between).
    offset: [DVec2; 2],
}

impl Lookup {
    /// At a sample's own pixel with this tolerance.
    fn at(tolerance: f64) -> Lookup {
        Lookup { tolerance, radius: 0, offset: [DVec2::ZERO; 2] }
    }
}

/// The visible pieces of the model segment `pa`–`pb` (plate length `length`), each sample
/// compared with the buffer as `test` says.
fn visible_pieces(
    pa: DVec3,
    pb: DVec3,
    length: f64,
    test: Lookup,
    projector: &Projector,
    depth: &DepthBuffer,
    options: &HiddenOptions,
) -> Vec<[DVec2; 2]> {
    let n = (length / options.pixel_mm).ceil().max(1.0) as usize;
    // Runs of visible samples as parameter intervals [t0, t1].
    let mut runs: Vec<[f64; 2]> = Vec::new();
    let mut start: Option<usize> = None;
    let half = 0.5 / n as f64;
    for i in 0..=n {
        let t = i as f64 / n as f64;
        let p = pa + (pb - pa) * t;
        let (xy, z) = projector.project(p);
        let at = xy + test.offset[0].lerp(test.offset[1], t);
        let visible =
            (z + test.tolerance * projector.depth_units_per_mm(p)) as f32 >= depth.farthest_around(at, test.radius);
        match (visible, start) {
            (true, None) => start = Some(i),
            (false, Some(s)) => {
                runs.push(run_interval(s, i - 1, n, half));
                start = None;
            }
            _ => {}
        }
    }
    if let Some(s) = start {
        runs.push(run_interval(s, n, n, half));
    }
    // Close short hidden gaps, then drop short visible pieces (both measured on the plate).
    let min_t = options.min_piece_mm / length;
    let mut merged: Vec<[f64; 2]> = Vec::with_capacity(runs.len());
    for r in runs {
        match merged.last_mut() {
            Some(last) if r[0] - last[1] < min_t => last[1] = r[1],
            _ => merged.push(r),
        }
    }
    merged
        .into_iter()
        .filter(|r| r[1] - r[0] >= min_t.min(1.0))
        .map(|[t0, t1]| [projector.project(pa + (pb - pa) * t0).0, projector.project(pa + (pb - pa) * t1).0])
        .collect()
}

/// The parameter interval of the visible samples `first..=last` of `n` steps: ends at the edge's
/// ends, otherwise half a step beyond the last visible sample.
fn run_interval(first: usize, last: usize, n: usize, half: f64) -> [f64; 2] {
    let t0 = if first == 0 { 0.0 } else { first as f64 / n as f64 - half };
    let t1 = if last == n { 1.0 } else { last as f64 / n as f64 + half };
    [t0, t1]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::view::orient::{ModelFrame, ViewAngles};
    use glam::Vec3;

    fn front_camera() -> Camera {
        Camera::new(&ModelFrame::with_up(DVec3::ZERO, 10.0, DVec3::Y), ViewAngles { az: 0.0, el: 0.0, roll: 0.0 })
    }

    #[test]
    fn ortho_and_perspective_map_the_centre_and_keep_depth_order() {
        let ortho = Projector::new(front_camera(), Projection::Orthographic, 2.0).unwrap();
        let (xy, z) = ortho.project(DVec3::new(1.0, 2.0, 3.0));
        assert_eq!((xy, z), (DVec2::new(2.0, -4.0), 6.0));
        let persp = Projector::new(front_camera(), Projection::Perspective { fov_deg: 30.0 }, 2.0).unwrap();
        let d = persp.eye_distance.unwrap();
        assert!((d - 10.0 / 15f64.to_radians().sin()).abs() < 1e-9);
        // A point nearer the eye appears larger and has a larger depth.
        let (near, zn) = persp.project(DVec3::new(1.0, 0.0, 5.0));
        let (far, zf) = persp.project(DVec3::new(1.0, 0.0, -5.0));
        assert!(near.x > 2.0 && far.x < 2.0 && zn > 0.0 && zf < 0.0);
        assert!((near.x - 2.0 * d / (d - 5.0)).abs() < 1e-9);
        assert!(Projector::new(front_camera(), Projection::Perspective { fov_deg: 180.0 }, 1.0).is_err());
    }

    /// A square quad at depth 0 in front of a long edge at depth −5: the edge loses exactly the
    /// part behind the square (to within half a pixel at each end).
    #[test]
    fn an_edge_behind_a_square_loses_the_covered_part() {
        let square = Mesh::new(
            vec![
                Vec3::new(-1.0, -1.0, 0.0),
                Vec3::new(1.0, -1.0, 0.0),
                Vec3::new(1.0, 1.0, 0.0),
                Vec3::new(-1.0, 1.0, 0.0),
            ],
            vec![[0, 1, 2], [0, 2, 3]],
        );
        let quads = QuadMesh {
            points: vec![
                Vec3::new(-3.0, 0.3, -5.0),
                Vec3::new(3.0, 0.3, -5.0),
                Vec3::new(3.0, 0.31, -5.0),
                Vec3::new(-3.0, 0.31, -5.0),
            ],
            quads: vec![[0, 1, 2, 3]],
        };
        let projector = Projector::new(front_camera(), Projection::Orthographic, 10.0).unwrap();
        let options = HiddenOptions::default();
        let depth = DepthBuffer::build(&project_triangles(&square, &projector), &options).unwrap();
        let edges = visible_edges(&quads, &projector, &depth, &options);
        assert_eq!(edges.edges, 4);
        // The two long edges (60 mm each on the plate) lose the middle 20 mm; the short ends stay.
        let long: Vec<_> =
            edges.segments.iter().filter(|s| (s[0].y - s[1].y).abs() < 1e-9 && (s[0].y + 3.0).abs() < 0.2).collect();
        assert_eq!(long.len(), 4, "{:?}", edges.segments);
        let visible: f64 = long.iter().map(|s| s[0].distance(s[1])).sum();
        assert!((visible - 80.0).abs() <= 4.0 * 0.05 + 1e-9, "{visible}");
        assert!((edges.total_mm - (120.0 + 0.2)).abs() < 1e-6);
        for s in &long {
            for p in s.iter() {
                assert!(p.x.abs() >= 10.0 - 0.05 - 1e-9, "a visible end inside the square: {p}");
            }
        }
    }

    /// Quads six to a ring round a cylinder (radius 10, along Y) over the cylinder's fine
    /// triangles, seen from the front: the two front edges of the middle ring bend by 60° between
    /// their ends, so their chords sag 1.34 mm below the surface (more than L/8 allows, less than
    /// the arc's own sag does) and are drawn whole; the back ones stay hidden.
    #[test]
    fn a_chord_that_bends_with_the_surface_stays_visible() {
        use std::f32::consts::TAU;
        let at = |a: f32, y: f32, r: f32| Vec3::new(r * a.sin(), y, r * a.cos());
        let fine = 96;
        let mut points = Vec::new();
        for j in 0..=4 {
            for k in 0..fine {
                points.push(at(TAU * k as f32 / fine as f32, -10.0 + 5.0 * j as f32, 10.0));
            }
        }
        let id = |k: u32, j: u32| j * fine + k % fine;
        let mut faces = Vec::new();
        for j in 0..4 {
            for k in 0..fine {
                faces.push([id(k, j), id(k + 1, j), id(k + 1, j + 1)]);
                faces.push([id(k, j), id(k + 1, j + 1), id(k, j + 1)]);
            }
        }
        let tube = Mesh::new(points, faces);
        let mut points = Vec::new();
        for y in [-10.0, 0.0, 10.0] {
            for k in 0..6 {
                points.push(at(TAU * k as f32 / 6.0, y, 10.0));
            }
        }
        let quads = QuadMesh {
            points,
            quads: (0..12).map(|i| [i, i / 6 * 6 + (i + 1) % 6, 6 + i / 6 * 6 + (i + 1) % 6, 6 + i]).collect(),
        };
        let projector = Projector::new(front_camera(), Projection::Orthographic, 1.0).unwrap();
        let options = HiddenOptions::default();
        let depth = DepthBuffer::build(&project_triangles(&tube, &projector), &options).unwrap();
        let edges = visible_edges(&quads, &projector, &depth, &options);
        // The middle ring lies at plate y = 0; its two front edges span x in [−8.66, 8.66], and
        // the back two project onto the same line behind the surface.
        let ring: f64 = edges
            .segments
            .iter()
            .filter(|s| s[0].y.abs() < 1e-6 && s[1].y.abs() < 1e-6)
            .map(|s| s[0].distance(s[1]))
            .sum();
        let front = 2.0 * 10.0 * (TAU as f64 / 6.0).sin();
        assert!((ring - front).abs() < 0.3, "ring edges drawn {ring} mm of the front's {front} mm");
    }
}

#[cfg(test)]
mod drape_tests {
    use super::*;
    use crate::view::drape::tests::{cube_sphere, roof, uv_sphere};
    use crate::view::orient::{ModelFrame, ViewAngles};
    use glam::Vec3;

    fn front_projector() -> Projector {
        let camera =
            Camera::new(&ModelFrame::with_up(DVec3::ZERO, 10.0, DVec3::Y), ViewAngles { az: 0.0, el: 0.0, roll: 0.0 });
        assert!(camera.eye.distance(DVec3::Z) < 1e-12, "the test views along −z");
        Projector::new(camera, Projection::Orthographic, 1.0).unwrap()
    }

    fn plate_length(line: &[DVec2]) -> f64 {
        line.windows(2).map(|w| w[0].distance(w[1])).sum()
    }

    /// A coarse quad sphere over a fine triangle sphere, seen from the front: every draped edge
    /// whose ends both face the viewer is drawn whole, every one whose ends both face away is
    /// hidden, and the plate gets the same from [`visible_draped_edges`].
    #[test]
    fn draped_sphere_edges_show_in_front_and_hide_behind() {
        let r = 10.0;
        let sphere = uv_sphere(r, 32);
        let quads = cube_sphere(r, 4);
        let projector = front_projector();
        let options = HiddenOptions::default();
        let depth = DepthBuffer::build(&project_triangles(&sphere, &projector), &options).unwrap();
        let draped = DrapedEdges::new(&quads, &DrapeSurface::new(&sphere));
        assert_eq!(draped.counts(), (192, 192));
        let on_surface = LineVisibility { tolerance_mm: options.depth_tolerance_mm, radius_px: 0 };
        let (mut front, mut back) = (0, 0);
        let mut front_mm = 0.0;
        for (([a, b], _), line) in draped.edges.iter().zip(&draped.lines) {
            let line = line.as_ref().unwrap();
            let facing = |v: u32| quads.points[v as usize].as_dvec3().normalize().z;
            let (shown, total) =
                visible_polylines(std::slice::from_ref(line), None, &projector, &depth, &options, on_surface);
            let shown: f64 = shown.iter().map(|l| plate_length(l)).sum();
            if facing(*a) > 0.2 && facing(*b) > 0.2 {
                front += 1;
                front_mm += total;
                assert!(shown > total - 1e-9, "a front edge {a}-{b} drawn {shown} of {total} mm");
            } else if facing(*a) < -0.2 && facing(*b) < -0.2 {
                back += 1;
                assert_eq!(shown, 0.0, "a back edge {a}-{b} drawn {shown} mm");
            }
        }
        assert!(front >= 40 && back >= 40, "{front} front, {back} back edges");
        let plate = visible_draped_edges(&quads, &draped, &projector, &depth, &options);
        assert!(plate.segments.is_empty());
        let drawn: f64 = plate.polylines.iter().map(|l| plate_length(l)).sum();
        assert!((drawn - plate.visible_mm).abs() < 1e-9);
        assert!(drawn >= front_mm - 1e-6 && drawn < 0.6 * plate.total_mm, "{drawn} of {}", plate.total_mm);
    }

    /// Flat quads across a roof's ridge (their normals all straight up, so no bend tells the
    /// chord test the surface rises between their ends): the chords across the ridge run up to
    /// 3 mm under it and lose their middle to the hidden-line test even with the chord allowance,
    /// while the draped edges go over the ridge and are drawn whole.
    #[test]
    fn edges_across_a_ridge_are_drawn_whole_when_draped() {
        let roof = roof(0.6);
        let quads = QuadMesh {
            points: [-4.7, 0.3, 5.3]
                .into_iter()
                .flat_map(|y| [Vec3::new(-5.0, y, -3.0), Vec3::new(5.0, y, -3.0)])
                .collect(),
            quads: vec![[0, 1, 3, 2], [2, 3, 5, 4]],
        };
        let projector = front_projector();
        let options = HiddenOptions::default();
        let depth = DepthBuffer::build(&project_triangles(&roof, &projector), &options).unwrap();
        // Plate y is model −y; the edges across the ridge are the rows at y = −4.7, 0.3, 5.3.
        let across = |pieces: &[Vec<DVec2>], y: f64| -> f64 {
            pieces.iter().filter(|l| l.iter().all(|p| (p.y + y).abs() < 1e-6)).map(|l| plate_length(l)).sum()
        };
        let chords = visible_edges(&quads, &projector, &depth, &options);
        let chord_lines: Vec<Vec<DVec2>> = chords.segments.iter().map(|s| s.to_vec()).collect();
        let draped = DrapedEdges::new(&quads, &DrapeSurface::new(&roof));
        assert_eq!(draped.counts(), (7, 7));
        let on = visible_draped_edges(&quads, &draped, &projector, &depth, &options);
        for y in [-4.7, 0.3, 5.3] {
            let (chord, drape) = (across(&chord_lines, y), across(&on.polylines, y));
            assert!(chord < 6.0, "the chord at y = {y} should lose its middle: {chord} mm drawn");
            assert!((drape - 10.0).abs() < 1e-4, "the draped edge at y = {y}: {drape} mm of 10");
        }
        // Over the ridge the draped line is straight on the plate: merged into one segment.
        assert!(on.polylines.iter().all(|l| l.len() == 2), "{:?}", on.polylines);
        assert_eq!(on.polylines.len(), 7);
    }
}
