//! Quad conversion (paper §III): project the U/V curves of a wrapping surface onto the mesh and
//! keep the grid cells that lie on one continuous piece of surface as quads.
//!
//! The steps, as in the paper (Figs. 7–13):
//! 1. **Guide line and wrapping surface** ([`axis`], `surface`): a cylinder around the principal
//!    axis (default), a sphere around the centroid, or a plane facing the view direction, sized to
//!    clear the farthest point of the mesh.
//! 2. **U/V curves**: `u` curves around the axis (across, for the plane) and `v + 1` along it;
//!    [`GridChoice::TargetQuads`] sizes them so cells are about square on the mesh.
//! 3. **Projection**: every U/V intersection casts a ray from the wrapping surface toward the guide
//!    line; the first hit on the mesh ([`Bvh`]) is that grid node.
//! 4. **Quads**: the triangle vertices of each cell are replaced by its four nodes and its
//!    triangles merged into one quad — i.e. the quad is the four nodes. A cell becomes a quad only
//!    if all four rays hit and each of its four edges joins one continuous piece of surface: the
//!    edge is at most [`QuadOptions::max_edge_factor`] times its nominal grid spacing, and the two
//!    hit faces are connected through faces within a ball around the edge ([`continuity`]); an
//!    edge up to [`QuadOptions::max_step_factor`] times the spacing is a step of the surface seen
//!    edge-on by the rays, kept when the faces join inside the ball that just holds the edge.
//!    Other cells stay empty: holes stay holes, gaps between parts are not bridged.
//!
//! Limits of the method (inherent in projecting one grid): surface the rays cannot see (the far
//! side of an arm, the caps of a cylinder wrap, the poles of a sphere wrap within half a row)
//! gets no quads, and where the surface is nearly parallel to the rays the quads stretch.

pub mod axis;
pub mod continuity;
pub mod field;
mod surface;

use self::axis::{auto_axis, perpendicular, principal_frame, AxisSource};
use self::continuity::{FaceAdjacency, FaceSpheres, RingSearch};
use self::surface::{Grid, WrapSurface};
use super::bvh::Bvh;
use super::{triangle_area, Mesh, QuadMesh};
use crate::error::{Error, Result};
use glam::{DVec3, Vec3};
use rayon::prelude::*;
use serde::Serialize;

/// Quads whose four 3D corner angles all lie within `[REGULAR_MIN_ANGLE_DEG, REGULAR_MAX_ANGLE_DEG]`
/// count as regular in [`QuadReport::regular_fraction`].
pub const REGULAR_MIN_ANGLE_DEG: f64 = 45.0;
/// See [`REGULAR_MIN_ANGLE_DEG`].
pub const REGULAR_MAX_ANGLE_DEG: f64 = 135.0;
/// The ball of the step test ([`QuadOptions::max_step_factor`]): this many times the edge's
/// length around its midpoint, so the two hits lie inside with a margin of a fifth of the
/// edge for the surface between them to bulge.
pub const STEP_BALL: f32 = 0.6;

/// Largest grid accepted, in cells (U × V), and per direction.
pub const MAX_GRID_CELLS: u64 = 4_000_000;
/// See [`MAX_GRID_CELLS`].
pub const MAX_GRID_SIDE: u32 = 20_000;

/// The wrapping surface of step 1.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WrapKind {
    /// A cylinder around the guide line; rays point at the axis. Bodies, figurines, busts.
    Cylinder,
    /// A sphere around the centroid, poles on the guide line; rays point at the centre. Heads.
    Sphere,
    /// A plane across the view direction; rays travel along it (a height field). Reliefs and
    /// one-sided face scans.
    Plane,
}

impl WrapKind {
    /// Lower-case name: `cylinder`, `sphere`, `plane`.
    pub fn name(self) -> &'static str {
        match self {
            WrapKind::Cylinder => "cylinder",
            WrapKind::Sphere => "sphere",
            WrapKind::Plane => "plane",
        }
    }
}

/// The guide direction (cylinder, sphere: the axis; plane: the view direction rays travel in).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AxisChoice {
    /// Cylinder, sphere: the principal axis, or the longest bounding-box axis when the two largest
    /// principal extents differ by less than [`QuadOptions::axis_tie_fraction`]. Plane: the
    /// principal direction of least spread, signed so that most of the surface faces the viewer.
    Auto,
    /// This direction (any non-zero length; normalised).
    Given(DVec3),
}

/// How many U and V curves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GridChoice {
    /// Exactly `u` cells around (across) and `v` along (up).
    Cells {
        /// Cells around the axis (≥ 3 for cylinder and sphere, ≥ 1 for the plane).
        u: u32,
        /// Cells along the axis (≥ 1).
        v: u32,
    },
    /// About this many quads (within ±20%, when the surface allows), cells about square.
    TargetQuads(u32),
    /// From the mesh size, as the paper does: a quarter of the face count (so ~20k triangles give
    /// ~5k quads), clamped to [`AUTO_MIN_QUADS`]..=[`AUTO_MAX_QUADS`].
    Auto,
}

/// Bounds of [`GridChoice::Auto`].
pub const AUTO_MIN_QUADS: u32 = 100;
/// See [`AUTO_MIN_QUADS`].
pub const AUTO_MAX_QUADS: u32 = 50_000;

/// Options of [`quadrangulate`]; `Default` is the method.
#[derive(Debug, Clone, PartialEq)]
pub struct QuadOptions {
    /// The wrapping surface (default cylinder).
    pub wrap: WrapKind,
    /// The guide direction (default auto).
    pub axis: AxisChoice,
    /// The grid size (default auto).
    pub grid: GridChoice,
    /// A grid edge longer than this many times its nominal spacing is a gap, not surface (3),
    /// unless it is a step (see [`QuadOptions::max_step_factor`]).
    pub max_edge_factor: f32,
    /// A grid edge longer than `max_edge_factor` but at most this many times its nominal spacing
    /// is a step of the surface, kept when its two hits are joined through faces inside the
    /// ball that just holds the edge ([`STEP_BALL`] × its length around its midpoint) (8).
    ///
    /// Why: where the surface turns nearly parallel to the rays (the top of a shoulder, a fold
    /// of a robe, a raised arm seen by rays from the side), two neighbouring rays land a long
    /// way apart in depth on one continuous surface. Rejecting those cells left patches of
    /// missing grid on every raw scan (the fused Buddha lost 152 cells that way); seen along the
    /// view they are cells of ordinary size. The tight ball keeps the test from joining two
    /// parts through a detour: a path around an arm's silhouette and back along the body leaves
    /// a ball only just larger than the edge itself.
    pub max_step_factor: f32,
    /// Two hit faces are "one continuous piece of surface" when connected through faces that meet
    /// the ball of this many edge lengths (radius) around the edge's midpoint (1.0).
    pub ring_radius_factor: f32,
    /// Fallback to the bounding-box axis when the two largest principal extents differ by less
    /// than this fraction of the largest (0.30).
    pub axis_tie_fraction: f64,
    /// The wrapping surface clears the farthest point by this fraction of its distance (0.05).
    pub wrap_margin: f64,
    /// A mesh whose smallest principal extent is under this fraction of its largest is flat: an
    /// error for the cylinder and sphere wraps (use the plane) (0.001).
    pub flat_tolerance: f64,
}

impl Default for QuadOptions {
    fn default() -> Self {
        Self {
            wrap: WrapKind::Cylinder,
            axis: AxisChoice::Auto,
            grid: GridChoice::Auto,
            max_edge_factor: 3.0,
            max_step_factor: 8.0,
            ring_radius_factor: 1.0,
            axis_tie_fraction: 0.30,
            wrap_margin: 0.05,
            flat_tolerance: 1e-3,
        }
    }
}

/// What [`quadrangulate`] did. Serialises to the `quad --json` report (the CLI adds `seconds`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct QuadReport {
    /// `cylinder`, `sphere` or `plane`.
    pub wrap: &'static str,
    /// Unit guide direction used (axis, or view direction for the plane).
    pub axis: [f64; 3],
    /// How the direction was chosen: `pca`, `bbox` or `given`.
    pub axis_source: &'static str,
    /// Point of the guide line (cylinder, sphere) or centre of the plane grid (mm).
    pub center: [f64; 3],
    /// Radius of the wrapping cylinder/sphere, or ray length of the plane (mm).
    pub wrap_reach: f64,
    /// `[U, V]`: cells around (across) and along (up).
    pub grid: [u32; 2],
    /// Quads written.
    pub quads: usize,
    /// Vertices written (grid nodes used by at least one quad).
    pub vertices: usize,
    /// Grid cells in all (U × V).
    pub cells: usize,
    /// Cells whose four corner rays all hit the mesh.
    pub cells_hit: usize,
    /// Of those, cells left out because an edge exceeded `max_edge_factor` × nominal (or had zero length).
    pub rejected_long_edge: usize,
    /// Of those, cells left out because two corners were not on one continuous piece of surface.
    pub rejected_disconnected: usize,
    /// `quads / cells_hit`.
    pub coverage: f64,
    /// Share of quads whose four 3D corner angles all lie within 45°–135°.
    pub regular_fraction: f64,
    /// The largest, over all quads, of its longest side divided by its shortest side.
    pub max_aspect: f64,
    /// Grids tried to reach the target quad count (1 for a given grid).
    pub passes: u32,
}

/// The result of [`quadrangulate`].
#[derive(Debug, Clone)]
pub struct QuadResult {
    /// The quads; only vertices that quads use. Winding: counter-clockwise seen from outside the
    /// wrapping surface (from the viewer, for the plane).
    pub mesh: QuadMesh,
    /// Figures of the run.
    pub report: QuadReport,
}

/// Converts the triangle mesh to a regular quad mesh by the paper's wrapping-surface projection
/// (see the module docs). Builds its own [`Bvh`]; use [`quadrangulate_with`] to share one.
///
/// Errors (all [`crate::error::ErrorKind::Input`]): the mesh has no faces or no area; the options
/// are out of range (a grid side of 0, fewer than 3 cells around a cylinder or sphere, more than
/// [`MAX_GRID_CELLS`], a zero or non-finite axis, a target of 0 quads); the mesh is flat for a
/// cylinder or sphere wrap, or is a line or a point seen along the view direction (plane); no
/// cell produced a quad.
pub fn quadrangulate(mesh: &Mesh, options: &QuadOptions) -> Result<QuadResult> {
    check_options(options)?;
    if mesh.faces.is_empty() {
        return Err(Error::input("quad: the mesh has no triangles"));
    }
    let bvh = Bvh::build(mesh);
    quadrangulate_with(mesh, &bvh, options)
}

/// [`quadrangulate`] with a BVH already built over `mesh` (`bvh` must come from `Bvh::build(mesh)`).
pub fn quadrangulate_with(mesh: &Mesh, bvh: &Bvh, options: &QuadOptions) -> Result<QuadResult> {
    check_options(options)?;
    if mesh.faces.is_empty() {
        return Err(Error::input("quad: the mesh has no triangles"));
    }
    let frame = principal_frame(mesh).ok_or_else(|| {
        Error::input("quad: degenerate mesh: its triangles have zero area in total (a single point or a line)")
    })?;
    let largest = frame.extents.iter().cloned().fold(0.0, f64::max);
    let smallest = frame.extents.iter().cloned().fold(f64::INFINITY, f64::min);
    if options.wrap != WrapKind::Plane && smallest <= options.flat_tolerance * largest {
        return Err(Error::input(format!(
            "quad: the mesh is flat (thickness {smallest:.3} mm across {largest:.3} mm): a {} cannot wrap it; \
             use --wrap plane",
            options.wrap.name()
        )));
    }
    let (axis, source) = match (options.axis, options.wrap) {
        (AxisChoice::Given(a), _) => (a.normalize(), AxisSource::Given),
        (AxisChoice::Auto, WrapKind::Plane) => (plane_view_direction(mesh, &frame), AxisSource::Principal),
        (AxisChoice::Auto, _) => auto_axis(&frame, options.axis_tie_fraction),
    };
    // U reference (θ = 0 around the axis; the U direction of the plane): the world axis least
    // aligned with the guide direction. A fixed rule, because the in-plane principal directions of
    // round or square shapes are ill-defined and would turn the grid.
    let e1_hint = perpendicular(axis);
    let used = referenced_points(mesh);
    let centroids: Vec<(DVec3, f64)> = (0..mesh.faces.len())
        .map(|i| {
            let [a, b, c] = mesh.corners(i);
            ((a.as_dvec3() + b.as_dvec3() + c.as_dvec3()) / 3.0, triangle_area(a, b, c))
        })
        .collect();
    let surface = WrapSurface::new(
        options.wrap,
        frame.centroid,
        axis,
        e1_hint,
        used.iter().map(|&v| mesh.points[v as usize].as_dvec3()),
        centroids.iter().copied(),
        options.wrap_margin,
    );
    let tiny = 1e-6 * largest;
    // (A cylinder or sphere always has room: flat meshes were refused above.)
    if options.wrap == WrapKind::Plane && (surface.u_length <= tiny || surface.v_length <= tiny) {
        return Err(Error::input(
            "quad: seen along the view direction the mesh is a line or a point; choose another --axis",
        ));
    }

    let context = CastContext {
        bvh,
        adjacency: FaceAdjacency::build(mesh),
        spheres: FaceSpheres::build(mesh),
        faces: mesh.faces.len(),
        options,
    };
    let (mut best, passes) = match options.grid {
        GridChoice::Cells { u, v } => (context.run(&Grid { surface: &surface, u, v })?, 1),
        GridChoice::TargetQuads(n) => context.run_to_target(&surface, n)?,
        GridChoice::Auto => {
            let n = (mesh.faces.len() / 4).clamp(AUTO_MIN_QUADS as usize, AUTO_MAX_QUADS as usize) as u32;
            context.run_to_target(&surface, n)?
        }
    };
    if best.mesh.quads.is_empty() {
        return Err(Error::input(format!(
            "quad: no grid cell became a quad ({} of {} cells had all four rays hit the mesh); \
             check --wrap and --axis",
            best.report.cells_hit, best.report.cells
        )));
    }
    best.report.passes = passes;
    best.report.axis_source = source.name();
    Ok(best)
}

fn check_options(o: &QuadOptions) -> Result<()> {
    if let AxisChoice::Given(a) = o.axis {
        if !a.is_finite() || a.length() <= 1e-12 {
            return Err(Error::input(format!("quad: --axis must be a non-zero finite vector, got {a}")));
        }
    }
    match o.grid {
        GridChoice::Cells { u, v } => {
            let min_u = if o.wrap == WrapKind::Plane { 1 } else { 3 };
            if u < min_u || v < 1 {
                return Err(Error::input(format!(
                    "quad: --grid {u}x{v}: a {} wrap needs at least {min_u} cells around (U) and 1 along (V)",
                    o.wrap.name()
                )));
            }
            if u > MAX_GRID_SIDE || v > MAX_GRID_SIDE || u as u64 * v as u64 > MAX_GRID_CELLS {
                return Err(Error::input(format!(
                    "quad: --grid {u}x{v} is too large (at most {MAX_GRID_SIDE} per side and {MAX_GRID_CELLS} cells)"
                )));
            }
        }
        GridChoice::TargetQuads(n) => {
            if n == 0 || n as u64 > MAX_GRID_CELLS {
                return Err(Error::input(format!(
                    "quad: --target-quads must be between 1 and {MAX_GRID_CELLS}, got {n}"
                )));
            }
        }
        GridChoice::Auto => {}
    }
    let positive = |x: f64| x.is_finite() && x > 0.0;
    if !positive(o.max_edge_factor as f64)
        || !positive(o.max_step_factor as f64)
        || !positive(o.ring_radius_factor as f64)
        || !positive(o.wrap_margin)
    {
        return Err(Error::input(
            "quad: max_edge_factor, max_step_factor, ring_radius_factor and wrap_margin must be > 0",
        ));
    }
    if !(0.0..1.0).contains(&o.axis_tie_fraction) || !(0.0..1.0).contains(&o.flat_tolerance) {
        return Err(Error::input("quad: axis_tie_fraction and flat_tolerance must be in [0, 1)"));
    }
    Ok(())
}

/// The auto view direction of the plane wrap: the principal direction of least spread (the
/// height direction of a relief), pointing the way that makes most surface face the viewer
/// (`Σ area · n · d < 0`), so one-sided scans are seen from their scanned side.
fn plane_view_direction(mesh: &Mesh, frame: &axis::PrincipalFrame) -> DVec3 {
    let d = frame.axes[2];
    // area · n is half the winding's cross product: no stored normals needed.
    let facing: f64 = (0..mesh.faces.len())
        .map(|i| {
            let [a, b, c] = mesh.corners(i).map(|p| p.as_dvec3());
            0.5 * (b - a).cross(c - a).dot(d)
        })
        .sum();
    if facing > 1e-9 * frame.area {
        -d
    } else {
        d
    }
}

/// Ids of the points that faces use, ascending.
fn referenced_points(mesh: &Mesh) -> Vec<u32> {
    let mut used = vec![false; mesh.points.len()];
    for f in &mesh.faces {
        for &v in f {
            used[v as usize] = true;
        }
    }
    (0..mesh.points.len() as u32).filter(|&v| used[v as usize]).collect()
}

/// A grid node's hit: point and face (`face == NO_HIT` when the ray missed).
#[derive(Debug, Clone, Copy)]
struct NodeHit {
    point: Vec3,
    face: u32,
}

const NO_HIT: u32 = u32::MAX;

/// Why a grid edge does or does not join two nodes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum EdgeState {
    Joined,
    Missing,
    TooLong,
    Disconnected,
}

struct CastContext<'a> {
    bvh: &'a Bvh,
    adjacency: FaceAdjacency,
    spheres: FaceSpheres,
    faces: usize,
    options: &'a QuadOptions,
}

impl CastContext<'_> {
    /// Tries grids until the quad count is within 10% of `target` (half the promised ±20%), at
    /// most 5 times; returns the closest and the number of grids tried.
    fn run_to_target(&self, surface: &WrapSurface, target: u32) -> Result<(QuadResult, u32)> {
        let goal = target as f64;
        let mut cells = goal;
        let mut best: Option<QuadResult> = None;
        let mut passes = 0;
        let mut last = (0, 0);
        for _ in 0..5 {
            let (u, v) = surface.grid_for_cells(cells);
            let (u, v) = (u.min(MAX_GRID_SIDE), v.min(MAX_GRID_SIDE));
            if (u, v) == last {
                break;
            }
            last = (u, v);
            passes += 1;
            let result = self.run(&Grid { surface, u, v })?;
            let q = result.report.quads as f64;
            let better = best.as_ref().is_none_or(|b| (q - goal).abs() < (b.report.quads as f64 - goal).abs());
            if better {
                best = Some(result);
            }
            if (q - goal).abs() <= 0.1 * goal || q == 0.0 {
                break;
            }
            // Quads scale with cells at the same coverage: aim the cell count accordingly.
            cells = (cells * goal / q).min(MAX_GRID_CELLS as f64);
        }
        Ok((best.expect("at least one pass"), passes))
    }

    /// Casts the grid, joins the edges and builds the quads of one grid.
    fn run(&self, grid: &Grid) -> Result<QuadResult> {
        let (cols, rows) = (grid.cols(), grid.rows());
        let nodes: Vec<NodeHit> = (0..cols * rows)
            .into_par_iter()
            .with_min_len(64)
            .map(|k| {
                let ray = grid.ray(k % cols, k / cols);
                match self.bvh.first_hit(ray.origin, ray.dir, ray.t_max) {
                    Some(h) => NodeHit { point: h.point, face: h.face },
                    None => NodeHit { point: Vec3::ZERO, face: NO_HIT },
                }
            })
            .collect();
        let (u, v) = (grid.u as usize, grid.v as usize);
        // Edge k < rows * u: U edge (i, j)-(i+1, j) with i = k % u, j = k / u.
        // Edge rows * u + k: V edge (i, j)-(i, j+1) with i = k % cols, j = k / cols.
        let u_edges = rows * u;
        let v_edges = v * cols;
        let max_factor = self.options.max_edge_factor;
        let step_factor = self.options.max_step_factor.max(max_factor);
        let ring = self.options.ring_radius_factor;
        let states: Vec<EdgeState> = (0..u_edges + v_edges)
            .into_par_iter()
            .with_min_len(256)
            .map_init(
                || RingSearch::new(self.faces),
                |search, k| {
                    let (a, b, along_u, j) = if k < u_edges {
                        let (i, j) = (k % u, k / u);
                        (nodes[grid.node(i, j)], nodes[grid.node(i + 1, j)], true, j)
                    } else {
                        let k = k - u_edges;
                        let (i, j) = (k % cols, k / cols);
                        (nodes[grid.node(i, j)], nodes[grid.node(i, j + 1)], false, j)
                    };
                    if a.face == NO_HIT || b.face == NO_HIT {
                        return EdgeState::Missing;
                    }
                    let nominal =
                        if along_u { grid.nominal_u(j, a.point, b.point) } else { grid.nominal_v(j, a.point, b.point) };
                    let len = a.point.distance(b.point);
                    if len.is_nan() || len <= 1e-6 * nominal || len > step_factor * nominal {
                        return EdgeState::TooLong;
                    }
                    // A long edge is a step only if the surface joins its ends inside the ball
                    // that just holds it; a failing one stays a long-edge rejection.
                    let step = len > max_factor * nominal;
                    let radius = if step { STEP_BALL * len } else { ring * len };
                    let mid = (a.point + b.point) * 0.5;
                    if search.connected(&self.adjacency, &self.spheres, a.face, b.face, mid, radius) {
                        EdgeState::Joined
                    } else if step {
                        EdgeState::TooLong
                    } else {
                        EdgeState::Disconnected
                    }
                },
            )
            .collect();
        let u_state = |i: usize, j: usize| states[j * u + i];
        let v_state = |i: usize, j: usize| states[u_edges + j * cols + if i == cols { 0 } else { i }];

        let mut index = vec![u32::MAX; nodes.len()];
        let mut quads = Vec::new();
        let (mut cells_hit, mut long, mut disconnected) = (0, 0, 0);
        for j in 0..v {
            for i in 0..u {
                let corners = [grid.node(i, j), grid.node(i + 1, j), grid.node(i + 1, j + 1), grid.node(i, j + 1)];
                if corners.iter().any(|&c| nodes[c].face == NO_HIT) {
                    continue;
                }
                cells_hit += 1;
                let edges = [u_state(i, j), u_state(i, j + 1), v_state(i, j), v_state(i + 1, j)];
                if edges.contains(&EdgeState::TooLong) {
                    long += 1;
                } else if edges.contains(&EdgeState::Disconnected) {
                    disconnected += 1;
                } else {
                    debug_assert!(edges.iter().all(|&e| e == EdgeState::Joined));
                    quads.push(corners.map(|c| c as u32));
                    for c in corners {
                        index[c] = 0;
                    }
                }
            }
        }
        let mut points = Vec::new();
        for (k, slot) in index.iter_mut().enumerate() {
            if *slot == 0 {
                *slot = points.len() as u32;
                points.push(nodes[k].point);
            }
        }
        for q in &mut quads {
            *q = q.map(|c| index[c as usize]);
        }
        let mesh = QuadMesh { points, quads };
        let (regular_fraction, max_aspect) = quad_quality(&mesh);
        let s = grid.surface;
        let report = QuadReport {
            wrap: s.kind.name(),
            axis: s.axis.to_array(),
            axis_source: "",
            center: s.center.to_array(),
            wrap_reach: s.reach,
            grid: [grid.u, grid.v],
            quads: mesh.quads.len(),
            vertices: mesh.points.len(),
            cells: u * v,
            cells_hit,
            rejected_long_edge: long,
            rejected_disconnected: disconnected,
            coverage: if cells_hit > 0 { mesh.quads.len() as f64 / cells_hit as f64 } else { 0.0 },
            regular_fraction,
            max_aspect,
            passes: 1,
        };
        Ok(QuadResult { mesh, report })
    }
}

/// `(regular_fraction, max_aspect)` of a quad mesh: the share of quads whose four corner angles
/// lie within 45°–135°, and the largest longest-side / shortest-side ratio (0 for no quads).
pub fn quad_quality(mesh: &QuadMesh) -> (f64, f64) {
    if mesh.quads.is_empty() {
        return (0.0, 0.0);
    }
    let (lo, hi) = (REGULAR_MIN_ANGLE_DEG.to_radians().cos(), REGULAR_MAX_ANGLE_DEG.to_radians().cos());
    let mut regular = 0usize;
    let mut max_aspect = 0.0f64;
    for q in &mesh.quads {
        let p = q.map(|v| mesh.points[v as usize].as_dvec3());
        let mut ok = true;
        let (mut shortest, mut longest) = (f64::INFINITY, 0.0f64);
        for k in 0..4 {
            let (prev, here, next) = (p[(k + 3) % 4], p[k], p[(k + 1) % 4]);
            let (a, b) = (prev - here, next - here);
            let side = b.length();
            shortest = shortest.min(side);
            longest = longest.max(side);
            let denom = a.length() * side;
            let cos = if denom > 0.0 { a.dot(b) / denom } else { 1.0 };
            // angle in [45°, 135°]  ⇔  cos in [cos 135°, cos 45°]
            ok &= cos <= lo && cos >= hi;
        }
        regular += usize::from(ok);
        max_aspect = max_aspect.max(if shortest > 0.0 { longest / shortest } else { f64::INFINITY });
    }
    (regular as f64 / mesh.quads.len() as f64, max_aspect)
}

#[cfg(test)]
pub(crate) mod tests;
