//! Fitting the extracted quads to the input surface: the distance and spring energies of Hoppe,
//! DeRose, Duchamp, McDonald and Stuetzle, "Mesh optimization" (SIGGRAPH 1993), with the quads'
//! connectivity held.
//!
//! Why: the extraction puts each quad vertex at its lattice point, the mean of the position field
//! over the input vertices that collapsed into it. That point lies on a tangent plane: outside the
//! surface on convex parts, and across a fold or a crease wherever the surface turns within a
//! cell, so the quads span the folds of a robe or the grooves of a muscle instead of following
//! them. On the bench's Buddha half of the input's area lay more than 0.25 mm from the quads and
//! the quads held 0.905 of its area (3.2 mm cells).
//!
//! What: area-weighted samples of the input (three per triangle, at fixed barycentric points) are
//! each tied to their nearest point on the quad surface (each quad as the two triangles of
//! `quad_area`'s split in the module above, only triangles facing the sample's way, within two
//! spacings), and
//! the vertices move to minimise
//!
//! `Σ_s w_s |Σ_k b_sk x_k − s|² + μ Σ_i |L x_i − L x⁰_i|²`,
//!
//! the squared distance of the samples to their tied points (`b` the barycentric weights of the
//! tie) plus a spring on the umbrella Laplacian `L` of the quad graph, held to that of the
//! extracted lattice `x⁰` so the quads keep their shape along the surface (a plain Laplacian
//! spring would shrink them). The normal equations are one sparse symmetric system for the three
//! coordinates, solved by Jacobi-preconditioned conjugate gradients from the current positions;
//! the ties are then found again, [`FIT_ITERATIONS`] times. A quad that a step would turn over
//! or bend out of square takes the step back (by halves). Vertices the
//! extraction put on the input's border slide along it.
//!
//! Measured on the field bench's six inputs (20,000 triangles, ~5,000 quads): the mean distance
//! from the input to the quads falls 2.5-4× (the Buddha 0.45 → 0.18 mm, the armadillo 0.39 →
//! 0.13, nefertiti 0.49 → 0.13), and so does the other way, from the quads' corners and centres
//! to the input (the Buddha's corners 0.32 → 0.19 mm, the bunny's 0.29 → 0.10): the quads lie
//! nearer the surface both ways, not only bulged toward it.
//!
//! Limit: a least-squares fit overshoots a wave it samples coarsely: on a sheet corrugated every
//! 4 quads, the fitted vertices reach 1.2× the wave's height (the best triangle wave through a
//! sine at 4 points a period is 8/π² · 3/2 ≈ 1.22 × its amplitude) and the quads hold 5% more
//! than the sheet's area; at 8 quads a wave, under 1% more (the test). So the quads' area over
//! the input's ([`super::FieldReport::coverage`]) can pass 1 where the scan has relief at the
//! spacing (the face range map: 1.012, its corners 0.14 → 0.08 mm off the input).

use super::extract::is_regular;
use crate::mesh::closest::closest_on_triangle;
use crate::mesh::{Mesh, QuadMesh};
use glam::DVec3;
use rayon::prelude::*;

/// Rounds of tie-then-solve. On the field bench's Buddha (the hardest input: deep narrow folds)
/// the quads hold 0.906 of its input's area on the lattice, 0.982 after 4 rounds and 0.984 after
/// 5 (the armadillo 0.947 → 0.988). Each round costs ~6 ms on 20,000 input triangles, the first ~25.
pub const FIT_ITERATIONS: usize = 5;

/// The spring's weight μ per vertex, as a share of the input's area per quad vertex. What keeps
/// the quads in shape is the rule that a step may not bend a quad out of
/// 45°–135°; the spring keeps a vertex that no sample pulls along the surface (on a flat part
/// nothing else does) in its place among its neighbours. A stronger one holds the quads out of
/// the folds: the Buddha holds 0.976 of its area at 0.03, 0.984 at 0.01, 0.987 at 0.003, its
/// regular fraction 0.98 at all three; at 0.003 the pull of a flat sheet's rim reaches three
/// cells into its grid (tests/field_shapes.rs, the flat square). Without the square rule, 0.03
/// already took the Buddha's regular fraction to 0.96 (the floor is 0.95).
pub const FIT_SPRING: f64 = 0.01;

/// Ties reach this many spacings: a patch the lattice left uncovered (a finger it collapsed,
/// the rim of an open scan) pulls the nearest quads out over it from up to two cells away (the
/// Buddha at spring 0.003: 0.982 of its area at 1, 0.987 at 2).
const TIE_REACH: f64 = 2.0;

/// Barycentric points of each triangle's three samples, one towards each corner (they reach
/// nearer a crease than the centroid does: on the armadillo 0.981 of the area against 0.974 with
/// the centroid alone, and 0.979 with the centroid as a fourth).
const SAMPLE_POINTS: [[f64; 3]; 3] =
    [[2.0 / 3.0, 1.0 / 6.0, 1.0 / 6.0], [1.0 / 6.0, 2.0 / 3.0, 1.0 / 6.0], [1.0 / 6.0, 1.0 / 6.0, 2.0 / 3.0]];

/// A tie walks at most this many steps from last round's triangle.
const WALK_STEPS: usize = 2;
/// The first round's walk from the nearest vertex goes at most this many steps.
const FIRST_WALK_STEPS: usize = 2;
/// A nearest point whose barycentric weights all exceed this lies inside its triangle.
const INSIDE: f64 = 1e-6;

/// The solve stops when the residual falls below this share of its first value.
const CG_TOLERANCE: f64 = 1e-3;
/// At most this many conjugate-gradient steps per round.
const CG_MAX_STEPS: usize = 200;

/// What [`fit`] did.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct FitStats {
    /// Samples of the input.
    pub samples: usize,
    /// Mean distance (mm) of the tied samples to the quads before the first round.
    pub mean_distance_before: f64,
    /// The same after the last round.
    pub mean_distance_after: f64,
    /// Times a quad's step was taken back (by half or fully) because it would have turned the quad
    /// over or bent it out of square, summed over the rounds.
    pub reverted: usize,
}

/// A sample of the input tied to a point of the quad surface.
#[derive(Debug, Clone, Copy)]
struct Tie {
    /// The quad triangle (index into the quads' triangles, two per quad).
    tri: u32,
    /// Barycentric weights of the tied point on its corners.
    bary: [f64; 3],
    /// Distance from the sample to the tied point (mm).
    distance: f64,
}

/// Moves the vertices of `quads` onto the surface of `input` (see the module docs); those
/// `on_rim` (by vertex; shorter than the points: the rest are not) slide along the input's
/// border, found in `surface` (the input indexed). `spacing` is the quads' target edge (mm):
/// ties reach at most two of it, a rim vertex looks for the border within one.
pub fn fit(
    input: &Mesh,
    surface: &super::snap::Surface,
    quads: &mut QuadMesh,
    on_rim: &[bool],
    spacing: f64,
    iterations: usize,
    spring: f64,
) -> FitStats {
    let n = quads.points.len();
    if n == 0 || quads.quads.is_empty() || iterations == 0 {
        return FitStats::default();
    }
    let samples = input_samples(input);
    let area: f64 = samples.iter().map(|s| s.2).sum();
    let lattice: Vec<DVec3> = quads.points.iter().map(|p| p.as_dvec3()).collect();
    let lattice_normals: Vec<DVec3> = quads.quads.iter().map(|q| quad_normal(&lattice, q)).collect();
    let graph = Graph::new(n, &quads.quads);
    let mu = spring * area / n as f64;
    let lattice_laplacian = graph.laplacian(&lattice);
    let tris: Vec<[u32; 3]> = quads.quads.iter().flat_map(triangles).collect();
    // The triangles around each vertex.
    let around = crate::mesh::topology::vertex_faces(n, &tris);
    let mut x = lattice.clone();
    let mut stats = FitStats { samples: samples.len(), ..FitStats::default() };
    let fixed = Fixed::new(&graph, &tris, mu, &lattice_laplacian);
    let reach = TIE_REACH * spacing;
    let mut ties = Surface::new(&x, &tris, &around).tie_all(&samples, reach);
    stats.mean_distance_before = mean_distance(&samples, &ties);
    for _ in 0..iterations {
        let system = System::assemble(&graph, &fixed, &tris, &samples, &ties);
        let mut next = x.clone();
        system.solve(&mut next);
        onto_rim(surface, on_rim, &mut next, spacing);
        stats.reverted += keep_unfolded(&quads.quads, &lattice, &lattice_normals, &x, &mut next);
        x = next;
        Surface::new(&x, &tris, &around).retie(&samples, &mut ties, reach);
    }
    stats.mean_distance_after = mean_distance(&samples, &ties);
    for (p, q) in quads.points.iter_mut().zip(&x) {
        *p = q.as_vec3();
    }
    stats
}

/// The input's samples: (point, unit normal of its triangle, weight = its share of the area),
/// [`SAMPLE_POINTS`] per triangle with area, consecutive.
fn input_samples(input: &Mesh) -> Vec<(DVec3, DVec3, f64)> {
    let pts = &SAMPLE_POINTS;
    let mut out = Vec::with_capacity(input.faces.len() * pts.len());
    for f in &input.faces {
        let [a, b, c] = f.map(|v| input.points[v as usize].as_dvec3());
        let cross = (b - a).cross(c - a);
        let twice = cross.length();
        if !(twice > 0.0 && twice.is_finite()) {
            continue;
        }
        let normal = cross / twice;
        let weight = 0.5 * twice / pts.len() as f64;
        for &[u, v, w] in pts {
            out.push((a * u + b * v + c * w, normal, weight));
        }
    }
    out
}

/// The quad's two triangles, as [`super::quad_area`] splits it.
fn triangles(q: &[u32; 4]) -> [[u32; 3]; 2] {
    [[q[0], q[1], q[2]], [q[0], q[2], q[3]]]
}

/// The unit normal of a quad from its diagonals (zero for a degenerate quad).
fn quad_normal(x: &[DVec3], q: &[u32; 4]) -> DVec3 {
    let p = q.map(|v| x[v as usize]);
    (p[2] - p[0]).cross(p[3] - p[1]).normalize_or_zero()
}

/// The quad surface as triangles (two per quad, [`triangles`]), with their unit normals, and
/// the triangles around each quad vertex (CSR), for the walk of [`Surface::retie`].
struct Surface<'a> {
    x: &'a [DVec3],
    tris: &'a [[u32; 3]],
    /// Each triangle's corners side by side (the walks read them at random).
    pts: Vec<[DVec3; 3]>,
    normals: Vec<DVec3>,
    first: &'a [u32],
    around: &'a [u32],
}

impl<'a> Surface<'a> {
    fn new(x: &'a [DVec3], tris: &'a [[u32; 3]], around: &'a (Vec<u32>, Vec<u32>)) -> Self {
        let pts: Vec<[DVec3; 3]> = tris.iter().map(|t| t.map(|v| x[v as usize])).collect();
        let normals = pts.iter().map(|[a, b, c]| (*b - *a).cross(*c - *a).normalize_or_zero()).collect();
        Self { x, tris, pts, normals, first: &around.0, around: &around.1 }
    }

    /// Whether `p`, the nearest point of triangle `t` to a sample, lies inside it (not on its
    /// rim): then no neighbour across an edge is nearer on a surface that does not fold back.
    fn inside(&self, t: u32, p: DVec3) -> bool {
        let [a, b, c] = self.corners(t);
        barycentric(p, a, b, c).iter().all(|&k| k > INSIDE)
    }

    /// The corner of triangle `t` with the largest barycentric weight.
    fn nearest_corner(&self, t: u32, bary: [f64; 3]) -> u32 {
        let k = if bary[0] >= bary[1] && bary[0] >= bary[2] {
            0
        } else if bary[1] >= bary[2] {
            1
        } else {
            2
        };
        self.tris[t as usize][k]
    }

    fn corners(&self, t: u32) -> [DVec3; 3] {
        self.pts[t as usize]
    }

    fn tie(&self, t: u32, p: DVec3, at: DVec3) -> Tie {
        let [a, b, c] = self.corners(t);
        Tie { tri: t, bary: barycentric(p, a, b, c), distance: at.distance(p) }
    }

    /// Each sample's nearest point on the triangles facing its way (the first round): the walk
    /// of [`Surface::walk`] from a triangle around the quad vertex nearest the sample's input
    /// triangle ([`PointGrid`], cells one `reach` wide), and for the triangle's other samples from
    /// the first one's. A sample with no vertex within `reach` is not tied.
    fn tie_all(&self, samples: &[(DVec3, DVec3, f64)], reach: f64) -> Vec<Option<Tie>> {
        let used: Vec<u32> =
            (0..self.x.len() as u32).filter(|&v| self.first[v as usize] < self.first[v as usize + 1]).collect();
        let grid = PointGrid::new(self.x, &used, reach);
        // One pivot per input triangle (its samples are consecutive); its second and third
        // samples start from the first one's triangle.
        let group = SAMPLE_POINTS.len();
        let mut ties: Vec<Option<Tie>> = vec![None; samples.len()];
        ties.par_chunks_mut(group).zip(samples.par_chunks(group)).for_each(|(out, g)| {
            let Some(pivot) = grid.nearest(self.x, g.iter().map(|s| s.0).sum::<DVec3>() / g.len() as f64) else {
                return;
            };
            let mut start = None;
            for (o, &(at, n, _)) in out.iter_mut().zip(g) {
                let from = start.map_or(pivot, |t: u32| self.tris[t as usize][0]);
                let steps = if start.is_some() { WALK_STEPS } else { FIRST_WALK_STEPS };
                *o = self.walk(at, n, start, from, reach, steps);
                start = o.as_ref().map(|t| t.tri).or(start);
            }
        });
        ties
    }

    /// The nearest facing point found by a walk: each step looks at the triangles around one
    /// vertex (the first step around `pivot`, later ones around the corner of the best
    /// triangle so far that is nearest its point) and stops when the best does not change or its
    /// point lies inside it (then no neighbour across an edge is nearer, on a surface that does
    /// not fold back within a cell). `start`, when given, is looked at first and taken at once
    /// when the point lies inside it.
    fn walk(&self, at: DVec3, n: DVec3, start: Option<u32>, pivot: u32, reach: f64, steps: usize) -> Option<Tie> {
        let facing = |t: u32| self.normals[t as usize].dot(n) > 0.0;
        let mut best: Option<(u32, f64, DVec3)> = None;
        if let Some(t) = start.filter(|&t| facing(t)) {
            let [a, b, c] = self.corners(t);
            let p = closest_on_triangle(at, a, b, c);
            if self.inside(t, p) {
                return (p.distance_squared(at) <= reach * reach).then(|| self.tie(t, p, at));
            }
            best = Some((t, p.distance_squared(at), p));
        }
        let mut pivot = pivot;
        for _ in 0..steps {
            let before = best.map(|b| b.0);
            for &t in &self.around[self.first[pivot as usize] as usize..self.first[pivot as usize + 1] as usize] {
                if !facing(t) || Some(t) == before {
                    continue;
                }
                let [a, b, c] = self.corners(t);
                let p = closest_on_triangle(at, a, b, c);
                let d = p.distance_squared(at);
                if best.is_none_or(|(bt, bd, _)| d < bd || (d == bd && t < bt)) {
                    best = Some((t, d, p));
                }
            }
            let (t, _, p) = best?;
            if Some(t) == before || self.inside(t, p) {
                break;
            }
            pivot = *self.tris[t as usize]
                .iter()
                .min_by(|&&u, &&v| {
                    self.x[u as usize]
                        .distance_squared(p)
                        .total_cmp(&self.x[v as usize].distance_squared(p))
                        .then(u.cmp(&v))
                })
                .expect("three corners");
        }
        let (t, d, p) = best?;
        (d <= reach * reach).then(|| self.tie(t, p, at))
    }

    /// Each tie moved to the nearest facing point near last round's (the quads moved a little
    /// since, so it is near): [`Surface::walk`] from last round's triangle. A sample that was not
    /// tied stays so.
    fn retie(&self, samples: &[(DVec3, DVec3, f64)], ties: &mut [Option<Tie>], reach: f64) {
        ties.par_iter_mut().zip(samples).for_each(|(tie, &(at, n, _))| {
            if let Some(last) = tie {
                let pivot = self.nearest_corner(last.tri, last.bary);
                *tie = self.walk(at, n, Some(last.tri), pivot, reach, WALK_STEPS);
            }
        });
    }
}

/// A dense grid of points over their bounding box (cells `cell` wide, ids sorted by cell, CSR),
/// for the nearest point within one cell: plain indexing, no hashing (the first round looks up
/// 27 cells for each of ~20,000 input triangles).
struct PointGrid {
    lo: DVec3,
    cell: f64,
    dims: [usize; 3],
    first: Vec<u32>,
    ids: Vec<u32>,
}

impl PointGrid {
    fn new(x: &[DVec3], ids: &[u32], cell: f64) -> Self {
        let (lo, hi) = ids.iter().fold((DVec3::INFINITY, DVec3::NEG_INFINITY), |(lo, hi), &v| {
            (lo.min(x[v as usize]), hi.max(x[v as usize]))
        });
        let lo = if lo.is_finite() { lo } else { DVec3::ZERO };
        let span = if hi.is_finite() { hi - lo } else { DVec3::ZERO };
        // At most about 4 cells per point, however fine the spacing asked for.
        let floor = (span.x.max(1e-9) * span.y.max(1e-9) * span.z.max(1e-9) / (4.0 * ids.len().max(1) as f64)).cbrt();
        let cell = cell.max(floor).max(1e-9);
        let dims = (span / cell).floor().to_array().map(|d| d as usize + 1);
        let mut grid = Self { lo, cell, dims, first: Vec::new(), ids: Vec::new() };
        let count = dims[0] * dims[1] * dims[2];
        let mut first = vec![0u32; count + 1];
        let keys: Vec<usize> = ids.iter().map(|&v| grid.index(grid.key(x[v as usize]))).collect();
        for &k in &keys {
            first[k + 1] += 1;
        }
        for k in 0..count {
            first[k + 1] += first[k];
        }
        let mut fill = first.clone();
        let mut sorted = vec![0u32; ids.len()];
        for (&v, &k) in ids.iter().zip(&keys) {
            sorted[fill[k] as usize] = v;
            fill[k] += 1;
        }
        grid.first = first;
        grid.ids = sorted;
        grid
    }

    fn key(&self, p: DVec3) -> [usize; 3] {
        let k = ((p - self.lo) / self.cell).floor().to_array();
        [0, 1, 2].map(|i| (k[i].max(0.0) as usize).min(self.dims[i] - 1))
    }

    fn index(&self, k: [usize; 3]) -> usize {
        (k[2] * self.dims[1] + k[1]) * self.dims[0] + k[0]
    }

    /// The point nearest `p` within one cell's width (ties to the lower id).
    fn nearest(&self, x: &[DVec3], p: DVec3) -> Option<u32> {
        let k = self.key(p);
        let mut best: Option<(f64, u32)> = None;
        let limit = self.cell * self.cell;
        for z in k[2].saturating_sub(1)..=(k[2] + 1).min(self.dims[2] - 1) {
            for y in k[1].saturating_sub(1)..=(k[1] + 1).min(self.dims[1] - 1) {
                for xk in k[0].saturating_sub(1)..=(k[0] + 1).min(self.dims[0] - 1) {
                    let i = self.index([xk, y, z]);
                    for &v in &self.ids[self.first[i] as usize..self.first[i + 1] as usize] {
                        let d = x[v as usize].distance_squared(p);
                        if d <= limit && best.is_none_or(|(bd, bv)| d < bd || (d == bd && v < bv)) {
                            best = Some((d, v));
                        }
                    }
                }
            }
        }
        best.map(|(_, v)| v)
    }
}

/// Barycentric weights of `p` (a point of triangle `abc`) on its corners.
fn barycentric(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> [f64; 3] {
    let (e0, e1, d) = (b - a, c - a, p - a);
    let (d00, d01, d11) = (e0.dot(e0), e0.dot(e1), e1.dot(e1));
    let (d20, d21) = (d.dot(e0), d.dot(e1));
    let det = d00 * d11 - d01 * d01;
    if det.is_nan() || det.abs() <= 1e-300 {
        return [1.0, 0.0, 0.0];
    }
    let v = (d11 * d20 - d01 * d21) / det;
    let w = (d00 * d21 - d01 * d20) / det;
    [1.0 - v - w, v, w]
}

/// Weighted mean distance of the tied samples.
fn mean_distance(samples: &[(DVec3, DVec3, f64)], ties: &[Option<Tie>]) -> f64 {
    let (sum, weight) = samples
        .iter()
        .zip(ties)
        .filter_map(|(s, t)| Some((s.2, t.as_ref()?.distance)))
        .fold((0.0, 0.0), |(sum, w), (weight, d)| (sum + d * weight, w + weight));
    if weight > 0.0 {
        sum / weight
    } else {
        0.0
    }
}

/// The quad graph: each vertex's neighbours along quad edges (sorted, CSR), and the sparsity of
/// the system (each vertex's vertices within two edges, itself included, sorted, CSR).
struct Graph {
    first: Vec<usize>,
    next: Vec<u32>,
    row_first: Vec<usize>,
    cols: Vec<u32>,
}

impl Graph {
    fn new(n: usize, quads: &[[u32; 4]]) -> Self {
        let mut edges: Vec<(u32, u32)> = Vec::with_capacity(quads.len() * 8);
        for q in quads {
            for k in 0..4 {
                let (a, b) = (q[k], q[(k + 1) % 4]);
                edges.push((a, b));
                edges.push((b, a));
            }
        }
        edges.sort_unstable();
        edges.dedup();
        let mut first = vec![0usize; n + 1];
        for &(a, _) in &edges {
            first[a as usize + 1] += 1;
        }
        for v in 0..n {
            first[v + 1] += first[v];
        }
        let next: Vec<u32> = edges.iter().map(|&(_, b)| b).collect();
        let mut row_first = vec![0usize; n + 1];
        let mut cols = Vec::with_capacity(n * 25);
        let mut row: Vec<u32> = Vec::new();
        for v in 0..n {
            row.clear();
            row.push(v as u32);
            for &a in &next[first[v]..first[v + 1]] {
                row.push(a);
                row.extend_from_slice(&next[first[a as usize]..first[a as usize + 1]]);
            }
            row.sort_unstable();
            row.dedup();
            cols.extend_from_slice(&row);
            row_first[v + 1] = cols.len();
        }
        Self { first, next, row_first, cols }
    }

    fn neighbours(&self, v: usize) -> &[u32] {
        &self.next[self.first[v]..self.first[v + 1]]
    }

    /// The umbrella Laplacian `x_i − mean of its neighbours` (zero at a vertex without any).
    fn laplacian(&self, x: &[DVec3]) -> Vec<DVec3> {
        (0..x.len())
            .map(|v| {
                let nb = self.neighbours(v);
                if nb.is_empty() {
                    return DVec3::ZERO;
                }
                let mean = nb.iter().map(|&a| x[a as usize]).sum::<DVec3>() / nb.len() as f64;
                x[v] - mean
            })
            .collect()
    }

    /// Where column `c` sits in row `r` of the system.
    fn slot(&self, r: usize, c: u32) -> usize {
        let row = &self.cols[self.row_first[r]..self.row_first[r + 1]];
        self.row_first[r] + row.binary_search(&c).expect("the pattern holds every coupling")
    }
}

/// The normal equations `A x = rhs` (one matrix for the three coordinates).
struct System<'g> {
    graph: &'g Graph,
    values: Vec<f64>,
    rhs: Vec<DVec3>,
}

/// The parts of the system that stay from round to round: the spring's matrix and right-hand
/// side, and where each quad triangle's 3 × 3 block goes in the matrix.
struct Fixed {
    values: Vec<f64>,
    rhs: Vec<DVec3>,
    slots: Vec<[usize; 9]>,
}

impl Fixed {
    /// μ Lᵀ L and μ Lᵀ (L x⁰): row k of L is 1 at k and −1/deg at each neighbour.
    fn new(graph: &Graph, tris: &[[u32; 3]], mu: f64, lattice_laplacian: &[DVec3]) -> Self {
        let n = graph.first.len() - 1;
        let mut values = vec![0.0; graph.cols.len()];
        let mut rhs = vec![DVec3::ZERO; n];
        let mut entries: Vec<(u32, f64)> = Vec::new();
        for (k, &lk) in lattice_laplacian.iter().enumerate() {
            let nb = graph.neighbours(k);
            if nb.is_empty() {
                continue;
            }
            entries.clear();
            entries.push((k as u32, 1.0));
            let w = -1.0 / nb.len() as f64;
            entries.extend(nb.iter().map(|&a| (a, w)));
            for &(i, li) in &entries {
                rhs[i as usize] += lk * (mu * li);
                for &(j, lj) in &entries {
                    values[graph.slot(i as usize, j)] += mu * li * lj;
                }
            }
        }
        let slots = tris
            .iter()
            .map(|c| {
                let mut s = [0usize; 9];
                for i in 0..3 {
                    for j in 0..3 {
                        s[3 * i + j] = graph.slot(c[i] as usize, c[j]);
                    }
                }
                s
            })
            .collect();
        Self { values, rhs, slots }
    }
}

impl<'g> System<'g> {
    /// The spring's part plus the ties', summed per quad triangle first (most of a triangle's
    /// samples tie to the same one) and put into the matrix once per triangle.
    fn assemble(
        graph: &'g Graph,
        fixed: &Fixed,
        tris: &[[u32; 3]],
        samples: &[(DVec3, DVec3, f64)],
        ties: &[Option<Tie>],
    ) -> Self {
        let mut values = fixed.values.clone();
        let mut rhs = fixed.rhs.clone();
        let mut blocks: Vec<([f64; 9], [DVec3; 3])> = vec![([0.0; 9], [DVec3::ZERO; 3]); tris.len()];
        for (&(at, _, weight), t) in samples.iter().zip(ties) {
            let Some(t) = t else { continue };
            let (m, r) = &mut blocks[t.tri as usize];
            for i in 0..3 {
                let wi = weight * t.bary[i];
                r[i] += at * wi;
                for j in 0..3 {
                    m[3 * i + j] += wi * t.bary[j];
                }
            }
        }
        for (((m, r), c), slots) in blocks.iter().zip(tris).zip(&fixed.slots) {
            if m[0] == 0.0 && m[4] == 0.0 && m[8] == 0.0 {
                continue;
            }
            for i in 0..3 {
                rhs[c[i] as usize] += r[i];
            }
            for (k, &slot) in slots.iter().enumerate() {
                values[slot] += m[k];
            }
        }
        Self { graph, values, rhs }
    }

    fn apply(&self, x: &[DVec3], out: &mut [DVec3]) {
        let g = self.graph;
        for (r, o) in out.iter_mut().enumerate() {
            let mut s = DVec3::ZERO;
            for k in g.row_first[r]..g.row_first[r + 1] {
                s += x[g.cols[k] as usize] * self.values[k];
            }
            *o = s;
        }
    }

    /// Jacobi-preconditioned conjugate gradients from `x`, per coordinate at once. A vertex no
    /// tie and no spring reaches (an empty row) stays where it is.
    fn solve(&self, x: &mut [DVec3]) {
        let g = self.graph;
        let n = x.len();
        let diag: Vec<f64> = (0..n)
            .map(|r| {
                let d = self.values[g.slot(r, r as u32)];
                if d > 0.0 {
                    1.0 / d
                } else {
                    0.0
                }
            })
            .collect();
        let mut ax = vec![DVec3::ZERO; n];
        self.apply(x, &mut ax);
        let mut r: Vec<DVec3> = (0..n).map(|i| if diag[i] > 0.0 { self.rhs[i] - ax[i] } else { DVec3::ZERO }).collect();
        let norm = |v: &[DVec3]| v.iter().map(|a| a.length_squared()).sum::<f64>().sqrt();
        let goal = CG_TOLERANCE * norm(&r);
        let mut z: Vec<DVec3> = r.iter().zip(&diag).map(|(a, &d)| *a * d).collect();
        let mut p = z.clone();
        let dot3 = |a: &[DVec3], b: &[DVec3]| a.iter().zip(b).fold(DVec3::ZERO, |s, (u, v)| s + *u * *v);
        let mut rz = dot3(&r, &z);
        let mut ap = vec![DVec3::ZERO; n];
        for _ in 0..CG_MAX_STEPS {
            if norm(&r) <= goal {
                break;
            }
            self.apply(&p, &mut ap);
            let pap = dot3(&p, &ap);
            let alpha = DVec3::select(pap.cmpgt(DVec3::ZERO), rz / pap, DVec3::ZERO);
            for i in 0..n {
                x[i] += p[i] * alpha;
                r[i] -= ap[i] * alpha;
                z[i] = r[i] * diag[i];
            }
            let rz_next = dot3(&r, &z);
            let beta = DVec3::select(rz.cmpgt(DVec3::ZERO), rz_next / rz, DVec3::ZERO);
            for i in 0..n {
                p[i] = z[i] + p[i] * beta;
            }
            rz = rz_next;
        }
    }
}

/// Puts each vertex that was on the input's border (`on_rim`) back onto the border point nearest
/// where the solve moved it, so the rim slides along the rim (one with no border within `reach`
/// stays where the solve put it).
fn onto_rim(surface: &super::snap::Surface, on_rim: &[bool], x: &mut [DVec3], reach: f64) {
    x.par_iter_mut().zip(on_rim).for_each(|(p, &rim)| {
        if rim {
            if let Some(b) = surface.nearest_border(*p, reach) {
                *p = b;
            }
        }
    });
}

/// Halvings of a corner's step before it is put all the way back.
const HALVINGS: u8 = 3;

/// Takes back the step of each quad's corners that `next` would turn over (its normal against
/// the lattice's, or its two triangles folded against each other where the lattice's were not),
/// or bend out of square (an angle leaving 45°–135°, [`is_regular`], where it was within):
/// halfway back, up to [`HALVINGS`] times, then all the way to `before`. Repeats until no quad
/// turns or bends (a corner taken back can turn a neighbour); returns the quads taken back.
fn keep_unfolded(
    quads: &[[u32; 4]],
    lattice: &[DVec3],
    lattice_normals: &[DVec3],
    before: &[DVec3],
    next: &mut [DVec3],
) -> usize {
    let folded = |x: &[DVec3], q: &[u32; 4]| {
        let p = q.map(|v| x[v as usize]);
        (p[1] - p[0]).cross(p[2] - p[0]).dot((p[2] - p[0]).cross(p[3] - p[0])) < 0.0
    };
    let mut halved = vec![0u8; next.len()];
    let mut taken_back = 0;
    loop {
        let mut changed = false;
        for (q, n0) in quads.iter().zip(lattice_normals) {
            let turned = quad_normal(next, q).dot(*n0) <= 0.0 && *n0 != DVec3::ZERO;
            let bent = !is_regular(q.map(|v| next[v as usize])) && is_regular(q.map(|v| before[v as usize]));
            if (turned || bent || (folded(next, q) && !folded(lattice, q)))
                && q.iter().any(|&v| next[v as usize] != before[v as usize])
            {
                for &v in q {
                    let v = v as usize;
                    if halved[v] < HALVINGS {
                        next[v] = (before[v] + next[v]) * 0.5;
                        halved[v] += 1;
                    } else {
                        next[v] = before[v];
                    }
                }
                taken_back += 1;
                changed = true;
            }
        }
        if !changed {
            return taken_back;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::{field_quads, Density, FieldOptions};
    use super::*;
    use crate::mesh::shapes;

    /// A sheet over `size` × `size` mm corrugated across x: z = `amp` · sin(2π x / `wave`).
    fn corrugated(size: f32, amp: f64, wave: f64) -> Mesh {
        let m = shapes::grid(120, 120, size / 120.0);
        let mut points = m.points;
        for p in &mut points {
            p.z = (amp * (std::f64::consts::TAU * f64::from(p.x) / wave).sin()) as f32;
        }
        Mesh::new(points, m.faces)
    }

    fn quads_of(mesh: &Mesh, spacing: f64, fit_iterations: usize) -> QuadMesh {
        let options = FieldOptions { density: Density::Spacing(spacing), fit_iterations, ..FieldOptions::default() };
        field_quads(mesh, &options).expect("field quads").mesh
    }

    fn area(q: &QuadMesh) -> f64 {
        q.quads.iter().map(|quad| super::super::quad_area(q, quad)).sum()
    }

    /// z of [`corrugated`]'s sheet at `x`.
    fn wave_height(x: f64, amp: f64, wave: f64) -> f64 {
        amp * (std::f64::consts::TAU * x / wave).sin()
    }

    /// The sheet's own area, integrated along x (independent of its triangles).
    fn wave_area(size: f64, amp: f64, wave: f64) -> f64 {
        let k = std::f64::consts::TAU / wave;
        let steps = 60_000;
        let dx = size / steps as f64;
        let line: f64 =
            (0..steps).map(|i| (1.0 + (amp * k * (k * (i as f64 + 0.5) * dx).cos()).powi(2)).sqrt() * dx).sum();
        line * size
    }

    /// Mean distance from points of the sheet (a 30 × 30 grid of them, 5 mm in from its rim)
    /// to the nearest point of the quads, by brute force over the quads' triangles.
    fn sheet_to_quads(q: &QuadMesh, size: f64, amp: f64, wave: f64) -> f64 {
        let tris: Vec<[DVec3; 3]> =
            q.quads.iter().flat_map(triangles).map(|t| t.map(|v| q.points[v as usize].as_dvec3())).collect();
        let k = 30;
        let mut sum = 0.0;
        for i in 0..k {
            for j in 0..k {
                let (x, y) =
                    (5.0 + (size - 10.0) * i as f64 / (k - 1) as f64, 5.0 + (size - 10.0) * j as f64 / (k - 1) as f64);
                let p = DVec3::new(x, y, wave_height(x, amp, wave));
                sum += tris
                    .iter()
                    .map(|&[a, b, c]| closest_on_triangle(p, a, b, c).distance(p))
                    .fold(f64::INFINITY, f64::min);
            }
        }
        sum / (k * k) as f64
    }

    /// Mean height of the quads' vertices off the sheet (the vertical distance: the sheet is a
    /// height field).
    fn quads_off_sheet(q: &QuadMesh, amp: f64, wave: f64) -> f64 {
        q.points.iter().map(|p| (f64::from(p.z) - wave_height(f64::from(p.x), amp, wave)).abs()).sum::<f64>()
            / q.points.len() as f64
    }

    #[test]
    fn quads_fitted_to_a_corrugated_sheet_follow_its_folds() {
        // 3 mm quads on a 24 mm wave 3 mm high: 8 quads a wave, slopes up to 38°.
        let (size, amp, wave, spacing) = (60.0, 3.0, 24.0, 3.0);
        let sheet = corrugated(size as f32, amp, wave);
        let surface = wave_area(size, amp, wave);
        let lattice = quads_of(&sheet, spacing, 0);
        let fitted = quads_of(&sheet, spacing, FIT_ITERATIONS);
        assert_eq!(lattice.quads, fitted.quads, "the fit keeps the connectivity");
        // The quads stop up to a cell short of the sheet's rim, so their area is compared with
        // the sheet's inside their own footprint in plan: the sheet's area over each quad's
        // plan, by the same integral (the wave runs along x only).
        let inside = |q: &QuadMesh| {
            q.quads
                .iter()
                .map(|quad| {
                    let p = quad.map(|v| q.points[v as usize].as_dvec3());
                    let plan = 0.5 * ((p[2] - p[0]).cross(p[3] - p[1])).z.abs();
                    let x = p.iter().map(|v| v.x).sum::<f64>() / 4.0;
                    let k = std::f64::consts::TAU / wave;
                    plan * (1.0 + (amp * k * (k * x).cos()).powi(2)).sqrt()
                })
                .sum::<f64>()
        };
        let (a0, a1) = (area(&lattice) / inside(&lattice), area(&fitted) / inside(&fitted));
        let (near0, near1) = (sheet_to_quads(&lattice, size, amp, wave), sheet_to_quads(&fitted, size, amp, wave));
        let (off0, off1) = (quads_off_sheet(&lattice, amp, wave), quads_off_sheet(&fitted, amp, wave));
        eprintln!(
            "area share {a0:.4} -> {a1:.4} (whole sheet {:.4} -> {:.4}); sheet to quads {near0:.4} -> {near1:.4} mm; \
             quads off the sheet {off0:.4} -> {off1:.4} mm",
            area(&lattice) / surface,
            area(&fitted) / surface
        );
        assert!(near1 < 0.7 * near0, "the sheet comes nearer the quads: {near0:.4} -> {near1:.4} mm");
        assert!(off1 < off0, "the quads' corners come nearer the sheet: {off0:.4} -> {off1:.4} mm");
        assert!(a1 > a0, "the quads hold more of the sheet's area: {a0:.4} -> {a1:.4}");
        assert!((a1 - 1.0).abs() < 0.01, "and about what the sheet holds there: {a1:.4}");
    }

    #[test]
    fn a_flat_square_stays_flat_and_keeps_its_grid_inside() {
        let plane = shapes::grid(40, 40, 1.0);
        let lattice = quads_of(&plane, 4.0, 0);
        let fitted = quads_of(&plane, 4.0, FIT_ITERATIONS);
        assert_eq!(lattice.quads, fitted.quads);
        for (a, b) in lattice.points.iter().zip(&fitted.points) {
            assert!(b.z.abs() < 1e-5, "off the plane: {b}");
            // Only the samples the quads stop short of pull along the plane: they draw the rim
            // row out, and the spring passes a little of that inward. More than a lattice cell
            // (8 mm) in from the rim a vertex moves under a twentieth of the spacing.
            if a.x.min(a.y).min(40.0 - a.x).min(40.0 - a.y) > 8.0 {
                assert!(a.distance(*b) < 0.2, "{a} -> {b}");
            }
        }
        // Spread out over the strip the lattice left, not folded over and not pushed out: every
        // quad still faces up, and a corner outside the square was outside it on the lattice
        // already (the extraction's rim can overhang the input's by up to a cell where snapping
        // it in would bend a quad out of shape; no sample lies there to pull it back).
        for q in &fitted.quads {
            assert!(quad_normal(&fitted.points.iter().map(|p| p.as_dvec3()).collect::<Vec<_>>(), q).z > 0.99, "{q:?}");
        }
        let outside = |p: &glam::Vec3| p.x.min(p.y) < -1e-3 || p.x.max(p.y) > 40.0 + 1e-3;
        for (a, b) in lattice.points.iter().zip(&fitted.points) {
            assert!(!outside(b) || outside(a), "pushed out: {a} -> {b}");
        }
        let (a0, a1) = (area(&lattice), area(&fitted));
        assert!(a1 > a0, "the rim row reaches out over the strip: {a0:.1} -> {a1:.1} mm²");
    }

    #[test]
    fn barycentric_weights_rebuild_the_point() {
        let (a, b, c) = (DVec3::ZERO, DVec3::new(2.0, 0.0, 0.0), DVec3::new(0.0, 3.0, 1.0));
        let p = a * 0.2 + b * 0.5 + c * 0.3;
        let w = barycentric(p, a, b, c);
        for (got, want) in w.iter().zip([0.2, 0.5, 0.3]) {
            assert!((got - want).abs() < 1e-12, "{w:?}");
        }
    }
}
