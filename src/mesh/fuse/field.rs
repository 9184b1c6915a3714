//! The signed distance of the scan's surface, voxel by voxel (Curless–Levoy / VRIP style).
//!
//! Every pass of the scan deposits area-weighted surface samples (position and outward normal)
//! into the cell they fall in ([`splat`]); a triangle larger than a voxel is split into a
//! barycentric grid of samples first. Each cell thus holds one tangent plane: the weighted mean
//! of every pass that saw that bit of surface — overlapping passes are averaged into one layer,
//! their noise with them. The distance at a grid point ([`distances`]) is the weighted mean of the
//! plane distances of the (up to 8) occupied cells around it, taking only cells whose normal
//! agrees with the heaviest one, so the two sides of a thin wall do not cancel. Grid points with
//! no occupied cell around them stay unobserved (NaN): the iso-surface exists only where the scan
//! saw surface, so an open one-sided sheet stays one sheet.

use super::grid::{BlockGrid, BLOCK_VOXELS};
use crate::mesh::Mesh;
use glam::Vec3;
use rayon::prelude::*;

/// Deposits the samples of every face of `mesh` into `grid` (allocating the blocks they touch),
/// in parallel: each thread fills its own grid from a contiguous run of faces (a scan's passes
/// are stored one after another, so the runs overlap little) and the grids are then added up.
/// Stops once more than `max_voxels` are allocated, returning how many faces were done then.
pub fn splat(mesh: &Mesh, grid: &mut BlockGrid, max_voxels: usize) -> Result<(), usize> {
    let threads = rayon::current_num_threads().clamp(1, 8);
    let chunk = mesh.faces.len().div_ceil(threads).max(1);
    let parts: Vec<(BlockGrid, Result<(), usize>)> = mesh
        .faces
        .par_chunks(chunk)
        .map(|faces| {
            let mut part = grid.empty_like();
            let done = splat_faces(&mesh.points, faces, &mut part, max_voxels / threads);
            (part, done)
        })
        .collect();
    let mut done_total = 0;
    let mut failed = false;
    for (part, done) in parts {
        match done {
            Ok(()) => done_total += chunk,
            Err(n) => {
                done_total += n;
                failed = true;
            }
        }
        grid.add(&part);
    }
    if failed {
        return Err(done_total.min(mesh.faces.len()));
    }
    Ok(())
}

/// [`splat`] of `faces` (over `points`) into `grid` on this thread.
fn splat_faces(points: &[Vec3], faces: &[[u32; 3]], grid: &mut BlockGrid, max_voxels: usize) -> Result<(), usize> {
    // Samples one voxel apart at most: every cell a face passes through, or one next to it,
    // gets a sample, which is all the 8-cell corner estimate needs.
    let spacing = grid.voxel;
    let dims = grid.dims();
    for (fi, f) in faces.iter().enumerate() {
        if fi % 4096 == 0 && grid.allocated_voxels() > max_voxels {
            return Err(fi);
        }
        let [a, b, c] = [f[0], f[1], f[2]].map(|v| points[v as usize]);
        let n2 = (b - a).cross(c - a);
        let area2 = n2.length();
        if area2 <= 0.0 || !area2.is_finite() {
            continue;
        }
        let longest = (b - a).length_squared().max((c - b).length_squared()).max((a - c).length_squared()).sqrt();
        let steps = ((longest / spacing).ceil() as usize).clamp(1, 64);
        // n²  sub-triangles of equal area: their centroids are the samples.
        let share = 1.0 / (steps * steps) as f32;
        let weighted_normal = n2 * (0.5 * share);
        let area = 0.5 * area2 * share;
        let (ga, gb, gc) = (grid.to_grid(a), grid.to_grid(b), grid.to_grid(c));
        let s = steps as f32;
        let mut deposit = |g: Vec3| {
            let (i, j, k) = (g.x.floor(), g.y.floor(), g.z.floor());
            if i < 0.0 || j < 0.0 || k < 0.0 {
                return;
            }
            let (i, j, k) = (i as usize, j as usize, k as usize);
            if i >= dims[0] || j >= dims[1] || k >= dims[2] {
                return;
            }
            let id = grid.voxel_id_or_insert(i, j, k);
            grid.weight[id] += area;
            grid.position[id] += g * area;
            grid.normal[id] += weighted_normal;
        };
        if steps == 1 {
            deposit((ga + gb + gc) / 3.0);
            continue;
        }
        let (eb, ec) = ((gb - ga) / s, (gc - ga) / s);
        for u in 0..steps {
            for v in 0..steps - u {
                // The upright sub-triangle (u, v) and, where it exists, the inverted one beside it.
                deposit(ga + eb * (u as f32 + 1.0 / 3.0) + ec * (v as f32 + 1.0 / 3.0));
                if u + v + 1 < steps {
                    deposit(ga + eb * (u as f32 + 2.0 / 3.0) + ec * (v as f32 + 2.0 / 3.0));
                }
            }
        }
    }
    Ok(())
}

/// Fills [`BlockGrid::distance`] at every allocated grid point that has an occupied cell around
/// it (see the module docs); the others stay NaN. Parallel over blocks.
pub fn distances(grid: &mut BlockGrid) {
    let mut distance = std::mem::take(&mut grid.distance);
    let g = &*grid;
    distance.par_chunks_mut(BLOCK_VOXELS).enumerate().for_each(|(slot, out)| {
        for (l, d) in out.iter_mut().enumerate() {
            let [i, j, k] = g.coords(slot * BLOCK_VOXELS + l);
            *d = corner_distance(g, [i, j, k]);
        }
    });
    grid.distance = distance;
}

/// The signed distance at grid point `p` from the cells around it, NaN when none is occupied.
fn corner_distance(g: &BlockGrid, p: [i64; 3]) -> f32 {
    let mut cells = [usize::MAX; 8];
    let mut heaviest = (0.0f32, usize::MAX);
    for (n, cell) in cells.iter_mut().enumerate() {
        let (dx, dy, dz) = ((n & 1) as i64, ((n >> 1) & 1) as i64, (n >> 2) as i64);
        if let Some(id) = g.voxel_id(p[0] - dx, p[1] - dy, p[2] - dz) {
            let w = g.weight[id];
            if w > 0.0 {
                *cell = id;
                if w > heaviest.0 {
                    heaviest = (w, id);
                }
            }
        }
    }
    if heaviest.1 == usize::MAX {
        return f32::NAN;
    }
    let reference = g.normal[heaviest.1];
    let x = Vec3::new(p[0] as f32, p[1] as f32, p[2] as f32);
    let (mut sum, mut total) = (0.0f32, 0.0f32);
    for &id in cells.iter().filter(|&&id| id != usize::MAX) {
        let n = g.normal[id];
        let len = n.length();
        if len <= 0.0 || n.dot(reference) <= 0.0 {
            continue;
        }
        let w = g.weight[id];
        let plane_point = g.position[id] / w;
        // Weighted by area and by how well the cell's samples agree on a direction.
        let weight = len;
        sum += weight * (n / len).dot(x - plane_point);
        total += weight;
    }
    if total > 0.0 {
        sum / total
    } else {
        f32::NAN
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::shapes::grid as flat_grid;

    #[test]
    fn a_plane_gives_its_exact_signed_distance() {
        // A 20 × 20 mm sheet at z = 5.3, normal +z; voxel 1 mm.
        let mut m = flat_grid(20, 20, 1.0);
        for p in &mut m.points {
            p.z = 5.3;
        }
        let mut g = BlockGrid::new(Vec3::new(0.0, 0.0, 5.0), Vec3::new(20.0, 20.0, 6.0), 1.0);
        splat(&m, &mut g, usize::MAX).unwrap();
        g.allocate_corner_blocks();
        distances(&mut g);
        let z0 = g.origin.z;
        let mut checked = 0;
        for id in 0..g.allocated_voxels() {
            let d = g.distance[id];
            if d.is_nan() {
                continue;
            }
            let [_, _, k] = g.coords(id);
            let expected = (z0 + k as f32) - 5.3;
            assert!((d - expected).abs() < 1e-3, "grid z {} d {d} expected {expected}", z0 + k as f32);
            checked += 1;
        }
        assert!(checked > 400);
        // Splatting keeps the area.
        let area: f32 = g.weight.iter().sum();
        assert!((area - 400.0).abs() < 0.01, "{area}");
    }
}
