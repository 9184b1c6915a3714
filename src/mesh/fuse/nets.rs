//! The zero level of the distance field as a triangle mesh, by surface nets (Gibson 1998).
//!
//! Each cell with an edge whose two observed ends have opposite signs gets one vertex: the mean
//! of the zero crossings on such edges. Each grid edge whose two ends are observed and
//! of opposite sign gets a quad joining the vertices of its 4 cells (split along the shorter
//! diagonal), oriented so the normal points from negative (inside) to positive (outside). An
//! edge next to a cell without a vertex gets no quad, so the surface ends where observation ends.
//!
//! Surface nets over marching cubes: one vertex per cell instead of up to four means a third of
//! the faces at the same voxel size with better-shaped triangles (the later simplification has
//! less to do), no 256-case table, and vertices shared by construction (no weld afterwards).

use super::grid::{BlockGrid, BLOCK_VOXELS, NONE};
use glam::Vec3;
use rayon::prelude::*;

/// The corner offsets of a cell, bit 0 = x, bit 1 = y, bit 2 = z.
const CORNERS: [[i64; 3]; 8] = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0], [0, 0, 1], [1, 0, 1], [0, 1, 1], [1, 1, 1]];

/// The 12 cell edges as pairs of corner numbers.
const EDGES: [(usize, usize); 12] =
    [(0, 1), (2, 3), (4, 5), (6, 7), (0, 2), (1, 3), (4, 6), (5, 7), (0, 4), (1, 5), (2, 6), (3, 7)];

/// Places the cell vertices (filling [`BlockGrid::vertex`]) and returns their world positions.
pub fn place_vertices(grid: &mut BlockGrid) -> Vec<Vec3> {
    let g = &*grid;
    let per_block: Vec<Vec<(u32, Vec3)>> = (0..g.block_pos.len())
        .into_par_iter()
        .map(|slot| {
            let mut out = Vec::new();
            for l in 0..BLOCK_VOXELS {
                let id = slot * BLOCK_VOXELS + l;
                let p = g.coords(id);
                if let Some(v) = cell_vertex(g, p) {
                    out.push((l as u32, g.to_world(v)));
                }
            }
            out
        })
        .collect();
    let mut points = Vec::with_capacity(per_block.iter().map(Vec::len).sum());
    for (slot, list) in per_block.into_iter().enumerate() {
        for (l, p) in list {
            grid.vertex[slot * BLOCK_VOXELS + l as usize] = points.len() as u32;
            points.push(p);
        }
    }
    points
}

/// The surface-nets vertex of cell `p` (grid units): the mean zero crossing of those of its edges
/// whose two ends are observed and of opposite sign; `None` when there is none. A cell with an
/// unobserved corner still gets its vertex from its other edges, so that every crossing edge
/// has all 4 of its cells' vertices and the surface has no holes where it was observed.
fn cell_vertex(g: &BlockGrid, p: [i64; 3]) -> Option<Vec3> {
    let mut d = [f32::NAN; 8];
    for (n, c) in CORNERS.iter().enumerate() {
        if let Some(id) = g.voxel_id(p[0] + c[0], p[1] + c[1], p[2] + c[2]) {
            d[n] = g.distance[id];
        }
    }
    let (mut sum, mut count) = (Vec3::ZERO, 0.0f32);
    for &(a, b) in &EDGES {
        if !d[a].is_nan() && !d[b].is_nan() && (d[a] < 0.0) != (d[b] < 0.0) {
            let t = d[a] / (d[a] - d[b]);
            let (ca, cb) = (corner_vec(a), corner_vec(b));
            sum += ca + (cb - ca) * t;
            count += 1.0;
        }
    }
    (count > 0.0).then(|| Vec3::new(p[0] as f32, p[1] as f32, p[2] as f32) + sum / count)
}

fn corner_vec(n: usize) -> Vec3 {
    let c = CORNERS[n];
    Vec3::new(c[0] as f32, c[1] as f32, c[2] as f32)
}

/// The triangles of the surface (after [`place_vertices`]), two per crossing edge, over `points`.
pub fn faces(grid: &BlockGrid, points: &[Vec3]) -> Vec<[u32; 3]> {
    let g = grid;
    let per_block: Vec<Vec<[u32; 3]>> = (0..g.block_pos.len())
        .into_par_iter()
        .map(|slot| {
            let mut out = Vec::new();
            for l in 0..BLOCK_VOXELS {
                let id = slot * BLOCK_VOXELS + l;
                let d0 = g.distance[id];
                if d0.is_nan() {
                    continue;
                }
                let p = g.coords(id);
                for axis in 0..3 {
                    let mut q = p;
                    q[axis] += 1;
                    let Some(d1) = g.voxel_id(q[0], q[1], q[2]).map(|id| g.distance[id]) else { continue };
                    if d1.is_nan() || (d0 < 0.0) == (d1 < 0.0) {
                        continue;
                    }
                    if let Some(quad) = edge_quad(g, p, axis, d0 < 0.0) {
                        push_quad(&mut out, quad, points);
                    }
                }
            }
            out
        })
        .collect();
    per_block.concat()
}

/// The 4 cell vertices around the edge from `p` along `axis`, counter-clockwise seen from the
/// outside (`inside_first`: the edge runs from inside to outside along the axis).
fn edge_quad(g: &BlockGrid, p: [i64; 3], axis: usize, inside_first: bool) -> Option<[u32; 4]> {
    let (b, c) = ((axis + 1) % 3, (axis + 2) % 3);
    let mut quad = [NONE; 4];
    // (b-1, c-1), (b, c-1), (b, c), (b-1, c): counter-clockwise about +axis, since e_b × e_c = e_axis.
    for (n, (db, dc)) in [(-1, -1), (0, -1), (0, 0), (-1, 0)].into_iter().enumerate() {
        let mut q = p;
        q[b] += db;
        q[c] += dc;
        let v = g.vertex[g.voxel_id(q[0], q[1], q[2])?];
        if v == NONE {
            return None;
        }
        quad[n] = v;
    }
    if !inside_first {
        quad.reverse();
    }
    Some(quad)
}

/// Splits `q` along its shorter diagonal.
fn push_quad(out: &mut Vec<[u32; 3]>, q: [u32; 4], points: &[Vec3]) {
    let p = |i: usize| points[q[i] as usize];
    if p(0).distance_squared(p(2)) <= p(1).distance_squared(p(3)) {
        out.push([q[0], q[1], q[2]]);
        out.push([q[0], q[2], q[3]]);
    } else {
        out.push([q[0], q[1], q[3]]);
        out.push([q[1], q[2], q[3]]);
    }
}

/// Rounds of [`trim_unobserved_border`] at most: the overhang is about one cell deep, and the
/// next rounds take the cells each round uncovers.
pub const TRIM_ROUNDS: usize = 3;

/// How far (voxels) from the samples of the cells around it a border vertex of an empty cell may
/// lie before [`trim_unobserved_border`] takes it off.
pub const TRIM_VOXELS: f32 = 1.0;

/// Removes the faces that reach past the scan's open borders, and returns how many went.
///
/// A grid point has a distance when any of its 8 cells holds samples, so the planes of the last
/// observed cells are extrapolated one cell past the scan's border: there surface nets puts
/// vertices in cells that no pass saw, and the sheet overhung the real border by up to a voxel
/// and a half (measured on the Buddha and the bunny: every fused vertex over one voxel from the
/// input was a border vertex of an empty cell). So, in up to [`TRIM_ROUNDS`] rounds, every
/// vertex on a border edge (an edge of one face) whose cell holds no sample and which lies more
/// than [`TRIM_VOXELS`] from the nearest sample centroid of the 27 cells around it is taken off
/// with its faces. A vertex near samples stays even in an empty cell (the surface clipping a
/// cell's corner): taking every empty-cell border vertex, or a limit of 0.75 voxel, cut narrow
/// strips of real surface between holes on the face scan (input-to-fused distance 0.49 →
/// 4.8 mm). Moving such vertices back instead of cutting folded faces. Measured with `fuse
/// --json` (symmetric Hausdorff ÷ voxel, before → after): Buddha 1.59 → 1.31, bunny 1.51 → 0.87,
/// face 1.45 → 1.07; igea, nefertiti and the armadillo unchanged (0.59, 0.77, 0.86).
pub fn trim_unobserved_border(grid: &BlockGrid, faces: &mut Vec<[u32; 3]>, points: &[Vec3]) -> usize {
    let mut overhangs = vec![false; points.len()];
    for (id, &v) in grid.vertex.iter().enumerate() {
        if v != NONE && grid.weight[id] <= 0.0 {
            let here = grid.to_grid(points[v as usize]);
            overhangs[v as usize] = nearest_centroid(grid, grid.coords(id), here).is_none_or(|d| d > TRIM_VOXELS);
        }
    }
    let before = faces.len();
    for _ in 0..TRIM_ROUNDS {
        let mut edges: Vec<u64> =
            faces.par_iter().flat_map_iter(|f| (0..3).map(move |k| edge_key(f[k], f[(k + 1) % 3]))).collect();
        edges.par_sort_unstable();
        let mut drop = vec![false; points.len()];
        let mut any = false;
        let mut i = 0;
        while i < edges.len() {
            let mut j = i + 1;
            while j < edges.len() && edges[j] == edges[i] {
                j += 1;
            }
            if j - i == 1 {
                for v in [(edges[i] >> 32) as usize, (edges[i] & 0xffff_ffff) as usize] {
                    if overhangs[v] {
                        drop[v] = true;
                        any = true;
                    }
                }
            }
            i = j;
        }
        if !any {
            break;
        }
        faces.retain(|f| !f.iter().any(|&v| drop[v as usize]));
    }
    before - faces.len()
}

/// The distance (voxels) from `here` (grid units) to the nearest sample centroid of cell `p` and
/// the 26 cells around it; `None` when none of them holds samples.
fn nearest_centroid(grid: &BlockGrid, p: [i64; 3], here: Vec3) -> Option<f32> {
    let mut best: Option<f32> = None;
    for n in 0..27i64 {
        let (dx, dy, dz) = (n % 3 - 1, (n / 3) % 3 - 1, n / 9 - 1);
        let Some(id) = grid.voxel_id(p[0] + dx, p[1] + dy, p[2] + dz) else { continue };
        let w = grid.weight[id];
        if w > 0.0 {
            let d2 = here.distance_squared(grid.position[id] / w);
            best = Some(best.map_or(d2, |b| b.min(d2)));
        }
    }
    best.map(f32::sqrt)
}

fn edge_key(a: u32, b: u32) -> u64 {
    (u64::from(a.min(b)) << 32) | u64::from(a.max(b))
}
