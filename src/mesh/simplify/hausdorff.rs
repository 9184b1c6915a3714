//! Symmetric Hausdorff distance between two triangle meshes, as `simplify` reports it.
//!
//! Each direction takes every referenced vertex of one mesh plus `samples` points spread
//! uniformly by area over its faces (a fixed-seed generator, so the figure is reproducible), and
//! finds the largest exact point-to-surface distance to the other mesh. Distances are exact
//! point–triangle distances (Ericson's closest-point regions, f64) found through a uniform grid
//! of triangle ids. Only the maximum is wanted, so a point stops searching as soon as some
//! triangle is within the largest distance found so far: most points look at one or two cells.

use crate::mesh::Mesh;
use glam::DVec3;
use rayon::prelude::*;
use serde::Serialize;
use std::sync::atomic::{AtomicU64, Ordering};

/// How to estimate the distance.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct HausdorffOptions {
    /// Area-uniform sample points per mesh, on top of its vertices (the issue: 100,000).
    pub samples: usize,
    /// Seed of the sample generator.
    pub seed: u64,
}

impl Default for HausdorffOptions {
    fn default() -> Self {
        Self { samples: 100_000, seed: 0x0edc_e117_5eed }
    }
}

/// The two directed distances and their maximum, mm.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct HausdorffReport {
    /// `max(a_to_b_mm, b_to_a_mm)`.
    pub hausdorff_mm: f64,
    /// Largest distance from a point of the first mesh to the second's surface.
    pub a_to_b_mm: f64,
    /// Largest distance from a point of the second mesh to the first's surface.
    pub b_to_a_mm: f64,
}

/// The symmetric Hausdorff distance between `a` and `b` (see the module docs). Infinite when
/// exactly one of them has no faces; 0 when neither has any.
pub fn hausdorff(a: &Mesh, b: &Mesh, options: &HausdorffOptions) -> HausdorffReport {
    let (Some((alo, ahi)), Some((blo, bhi))) = (a.bounds(), b.bounds()) else {
        let d = if a.faces.is_empty() && b.faces.is_empty() { 0.0 } else { f64::INFINITY };
        return HausdorffReport { hausdorff_mm: d, a_to_b_mm: d, b_to_a_mm: d };
    };
    let lo = alo.min(blo).as_dvec3();
    let hi = ahi.max(bhi).as_dvec3();
    // Each grid is queried by the other mesh's vertices and samples: a big mesh queried by a few
    // points (the scan, by the simplified mesh) gets coarser cells, which are far cheaper to fill
    // and cost those few queries little.
    let queries_a = b.points.len() + options.samples;
    let queries_b = a.points.len() + options.samples;
    let (grid_a, grid_b) = rayon::join(
        || TriangleGrid::build_with(a, lo, hi, cell_area_factor(a.faces.len(), queries_a)),
        || TriangleGrid::build_with(b, lo, hi, cell_area_factor(b.faces.len(), queries_b)),
    );
    let (a_to_b, b_to_a) = rayon::join(
        || directed_distance(a, &grid_b, options.samples, options.seed),
        || directed_distance(b, &grid_a, options.samples, options.seed ^ 0x9e37_79b9_7f4a_7c15),
    );
    HausdorffReport { hausdorff_mm: a_to_b.max(b_to_a), a_to_b_mm: a_to_b, b_to_a_mm: b_to_a }
}

/// The area of a grid cell in triangles of the mesh: 2 (cells about two triangles big) unless the
/// mesh has many more triangles than queries, then up to 16.
fn cell_area_factor(faces: usize, queries: usize) -> f64 {
    (faces as f64 / queries.max(1) as f64).clamp(2.0, 16.0)
}

/// The largest distance from the vertices of `from` plus `samples` area-uniform points on it to
/// the surface indexed by `to`, mm.
pub fn directed_distance(from: &Mesh, to: &TriangleGrid, samples: usize, seed: u64) -> f64 {
    let max2 = AtomicU64::new(0f64.to_bits());
    let visit = |q: DVec3| {
        let bound = f64::from_bits(max2.load(Ordering::Relaxed));
        if let Some(d2) = to.nearest_beyond(q, bound) {
            max2.fetch_max(d2.to_bits(), Ordering::Relaxed);
        }
    };
    let mut used = vec![false; from.points.len()];
    for f in &from.faces {
        for &v in f {
            used[v as usize] = true;
        }
    }
    from.points.par_iter().zip(used.par_iter()).with_min_len(1024).for_each(|(p, &u)| {
        if u {
            visit(p.as_dvec3())
        }
    });
    let points = sample_surface(from, samples, seed);
    points.par_iter().with_min_len(1024).for_each(|&q| visit(q));
    f64::from_bits(max2.load(Ordering::Relaxed)).sqrt()
}

/// `count` points spread uniformly by area over the faces of `mesh` (reproducible from `seed`).
pub fn sample_surface(mesh: &Mesh, count: usize, seed: u64) -> Vec<DVec3> {
    let mut cdf = Vec::with_capacity(mesh.faces.len());
    let mut total = 0.0;
    for i in 0..mesh.faces.len() {
        let [a, b, c] = mesh.corners(i);
        total += crate::mesh::triangle_area(a, b, c);
        cdf.push(total);
    }
    if total <= 0.0 {
        return Vec::new();
    }
    (0..count as u64)
        .into_par_iter()
        .map(|i| {
            let mut state = seed ^ i.wrapping_mul(0xd1b5_4a32_d192_ed03);
            let u0 = unit(splitmix64(&mut state));
            let u1 = unit(splitmix64(&mut state));
            let u2 = unit(splitmix64(&mut state));
            let face = cdf.partition_point(|&c| c <= u0 * total).min(cdf.len() - 1);
            let [a, b, c] = mesh.corners(face).map(|p| p.as_dvec3());
            // Uniform point in a triangle: sqrt warp of the first coordinate.
            let s = u1.sqrt();
            a * (1.0 - s) + b * (s * (1.0 - u2)) + c * (s * u2)
        })
        .collect()
}

/// SplitMix64 step.
fn splitmix64(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// A uniform double in [0, 1) from 53 random bits.
fn unit(x: u64) -> f64 {
    (x >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// Squared distance from `p` to the triangle `abc` (exact; degenerate triangles are handled as
/// their edges).
pub fn point_triangle_distance2(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> f64 {
    p.distance_squared(crate::mesh::closest::closest_on_triangle(p, a, b, c))
}

/// A uniform grid of the triangles of one mesh over a given box: cell `k` lists the ids of the
/// triangles whose bounding box overlaps it (CSR layout).
pub struct TriangleGrid<'m> {
    mesh: &'m Mesh,
    origin: DVec3,
    cell: f64,
    dims: [usize; 3],
    offsets: Vec<u32>,
    tris: Vec<u32>,
}

/// Cells per triangle the grid aims at, at most.
const CELLS_PER_TRIANGLE: f64 = 2.0;

impl<'m> TriangleGrid<'m> {
    /// Builds the grid of `mesh` over the box `lo..hi` (which must hold every point that will be
    /// queried and every triangle).
    pub fn build(mesh: &'m Mesh, lo: DVec3, hi: DVec3) -> Self {
        Self::build_with(mesh, lo, hi, 2.0)
    }

    /// [`TriangleGrid::build`] with cells of about `triangles_per_cell` triangles of the surface
    /// (still at most `CELLS_PER_TRIANGLE` cells per triangle in the box, 1024 along an axis).
    pub fn build_with(mesh: &'m Mesh, lo: DVec3, hi: DVec3, triangles_per_cell: f64) -> Self {
        let faces = mesh.faces.len().max(1) as f64;
        let pad = ((hi - lo).max_element() * 1e-6).max(1e-9);
        let origin = lo - DVec3::splat(pad);
        let ext = (hi - lo) + DVec3::splat(2.0 * pad);
        // Cells about the size of `triangles_per_cell` triangles of the surface, but never more cells in the box
        // than CELLS_PER_TRIANGLE per triangle, nor more than 1024 along an axis.
        let area = mesh.surface_area().max(1e-30);
        let surface_cell = (triangles_per_cell.max(1e-3) * area / faces).sqrt();
        let volume_cell = (ext.x * ext.y * ext.z / (CELLS_PER_TRIANGLE * faces)).cbrt();
        let cell = surface_cell.max(volume_cell).max(ext.max_element() / 1024.0);
        let dims = [0, 1, 2].map(|k| ((ext[k] / cell).ceil() as usize).max(1));
        let ncells = dims[0] * dims[1] * dims[2];
        // Each triangle's cell range, as six u16 (dims ≤ 1024): small enough that the two
        // passes below stream through it.
        let cell_range = |i: usize| -> [u16; 6] {
            let [a, b, c] = mesh.corners(i).map(|p| p.as_dvec3());
            let lo = (a.min(b).min(c) - origin) / cell;
            let hi = (a.max(b).max(c) - origin) / cell;
            let clamp = |x: f64, k: usize| (x.floor().max(0.0) as usize).min(dims[k] - 1) as u16;
            [clamp(lo.x, 0), clamp(lo.y, 1), clamp(lo.z, 2), clamp(hi.x, 0), clamp(hi.y, 1), clamp(hi.z, 2)]
        };
        let ranges: Vec<[u16; 6]> = (0..mesh.faces.len()).into_par_iter().map(cell_range).collect();
        let mut offsets = vec![0u32; ncells + 1];
        let index = |x: u16, y: u16, z: u16| (z as usize * dims[1] + y as usize) * dims[0] + x as usize;
        let cells_of = |r: [u16; 6]| {
            (r[2]..=r[5]).flat_map(move |z| (r[1]..=r[4]).flat_map(move |y| (r[0]..=r[3]).map(move |x| index(x, y, z))))
        };
        for &r in &ranges {
            for k in cells_of(r) {
                offsets[k + 1] += 1;
            }
        }
        for i in 0..ncells {
            offsets[i + 1] += offsets[i];
        }
        let mut fill = offsets.clone();
        let mut tris = vec![0u32; offsets[ncells] as usize];
        for (t, &r) in ranges.iter().enumerate() {
            for k in cells_of(r) {
                let slot = &mut fill[k];
                tris[*slot as usize] = t as u32;
                *slot += 1;
            }
        }
        Self { mesh, origin, cell, dims, offsets, tris }
    }

    #[inline]
    fn cell_triangles(&self, x: usize, y: usize, z: usize) -> &[u32] {
        let k = (z * self.dims[1] + y) * self.dims[0] + x;
        &self.tris[self.offsets[k] as usize..self.offsets[k + 1] as usize]
    }

    /// The squared distance from `q` to the nearest triangle, or `None` as soon as some triangle is
    /// found within `bound2` (squared mm). Searches shells of cells outward from `q`'s cell.
    pub fn nearest_beyond(&self, q: DVec3, bound2: f64) -> Option<f64> {
        if self.mesh.faces.is_empty() {
            return Some(f64::INFINITY);
        }
        let rel = (q - self.origin) / self.cell;
        let c = [0, 1, 2].map(|k| (rel[k].floor().max(0.0) as usize).min(self.dims[k] - 1));
        let max_r = self.dims.iter().copied().max().unwrap_or(1);
        let mut best2 = f64::INFINITY;
        let points = &self.mesh.points;
        let faces = &self.mesh.faces;
        let test = |tris: &[u32], best2: &mut f64| -> bool {
            for &t in tris {
                let f = faces[t as usize];
                let [a, b, cc] = f.map(|v| points[v as usize].as_dvec3());
                let d2 = point_triangle_distance2(q, a, b, cc);
                if d2 < *best2 {
                    *best2 = d2;
                    if d2 <= bound2 {
                        return true;
                    }
                }
            }
            false
        };
        for r in 0..=max_r {
            if r >= 1 {
                let lb = (r - 1) as f64 * self.cell;
                if lb * lb >= best2 {
                    break;
                }
            }
            let span = |k: usize| (c[k].saturating_sub(r), (c[k] + r).min(self.dims[k] - 1));
            let (x0, x1) = span(0);
            let (y0, y1) = span(1);
            let (z0, z1) = span(2);
            for z in z0..=z1 {
                let z_on_shell = z + r == c[2] || z == c[2] + r;
                for y in y0..=y1 {
                    let y_on_shell = z_on_shell || y + r == c[1] || y == c[1] + r;
                    if y_on_shell {
                        for x in x0..=x1 {
                            if test(self.cell_triangles(x, y, z), &mut best2) {
                                return None;
                            }
                        }
                    } else {
                        // Only the two x ends of this row lie on the shell.
                        if c[0] >= r && test(self.cell_triangles(c[0] - r, y, z), &mut best2) {
                            return None;
                        }
                        if r > 0 && c[0] + r < self.dims[0] && test(self.cell_triangles(c[0] + r, y, z), &mut best2) {
                            return None;
                        }
                    }
                }
            }
        }
        Some(best2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;

    fn brute_directed(points: &[DVec3], to: &Mesh) -> f64 {
        points
            .iter()
            .map(|&q| {
                (0..to.faces.len())
                    .map(|i| {
                        let [a, b, c] = to.corners(i).map(|p| p.as_dvec3());
                        point_triangle_distance2(q, a, b, c)
                    })
                    .fold(f64::INFINITY, f64::min)
            })
            .fold(0.0, f64::max)
            .sqrt()
    }

    #[test]
    fn point_triangle_distance_in_every_region() {
        let (a, b, c) = (DVec3::ZERO, DVec3::new(4.0, 0.0, 0.0), DVec3::new(0.0, 3.0, 0.0));
        let d = |p: DVec3| point_triangle_distance2(p, a, b, c).sqrt();
        assert!((d(DVec3::new(1.0, 1.0, 2.0)) - 2.0).abs() < 1e-12); // above the face
        assert!((d(DVec3::new(-3.0, -4.0, 0.0)) - 5.0).abs() < 1e-12); // vertex a
        assert!((d(DVec3::new(6.0, 0.0, 0.0)) - 2.0).abs() < 1e-12); // vertex b
        assert!((d(DVec3::new(0.0, 5.0, 0.0)) - 2.0).abs() < 1e-12); // vertex c
        assert!((d(DVec3::new(2.0, -1.0, 0.0)) - 1.0).abs() < 1e-12); // edge ab
        assert!((d(DVec3::new(-1.0, 1.0, 0.0)) - 1.0).abs() < 1e-12); // edge ac
                                                                      // Edge bc: the line 3x + 4y = 12; the point (4, 3) is 12/5 = 2.4 from it.
        assert!((d(DVec3::new(4.0, 3.0, 0.0)) - 2.4).abs() < 1e-12);
        // A degenerate (collinear) triangle acts as its segments.
        let e = point_triangle_distance2(DVec3::new(1.0, 1.0, 0.0), a, b, DVec3::new(2.0, 0.0, 0.0)).sqrt();
        assert!((e - 1.0).abs() < 1e-12);
    }

    /// A bumpy open sheet, `n × n` quads over [0, 10]².
    fn sheet(n: usize, bump: f32, shift: f32) -> Mesh {
        let mut points = Vec::new();
        for j in 0..=n {
            for i in 0..=n {
                let (x, y) = (10.0 * i as f32 / n as f32, 10.0 * j as f32 / n as f32);
                points.push(Vec3::new(x + shift, y, bump * (x * 1.3).sin() * (y * 0.7).cos()));
            }
        }
        let mut faces = Vec::new();
        let id = |i: usize, j: usize| (j * (n + 1) + i) as u32;
        for j in 0..n {
            for i in 0..n {
                faces.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
                faces.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
            }
        }
        Mesh::new(points, faces)
    }

    #[test]
    fn grid_search_matches_brute_force() {
        let a = sheet(17, 0.8, 0.0);
        let b = sheet(6, 0.3, 0.37);
        let opts = HausdorffOptions { samples: 2000, seed: 7 };
        let report = hausdorff(&a, &b, &opts);
        let mut pa: Vec<DVec3> = a.points.iter().map(|p| p.as_dvec3()).collect();
        pa.extend(sample_surface(&a, opts.samples, opts.seed));
        let mut pb: Vec<DVec3> = b.points.iter().map(|p| p.as_dvec3()).collect();
        pb.extend(sample_surface(&b, opts.samples, opts.seed ^ 0x9e37_79b9_7f4a_7c15));
        assert!((report.a_to_b_mm - brute_directed(&pa, &b)).abs() < 1e-9, "{report:?}");
        assert!((report.b_to_a_mm - brute_directed(&pb, &a)).abs() < 1e-9, "{report:?}");
        assert!(report.hausdorff_mm > 0.3);
    }

    #[test]
    fn coarse_cells_give_the_same_exact_distance() {
        // The cell size only changes how many triangles a query looks at, never the answer.
        let a = sheet(40, 0.8, 0.0);
        let b = sheet(5, 0.3, 0.37);
        let (alo, ahi) = a.bounds().expect("faces");
        let (blo, bhi) = b.bounds().expect("faces");
        let (lo, hi) = (alo.min(blo).as_dvec3(), ahi.max(bhi).as_dvec3());
        let mut pb: Vec<DVec3> = b.points.iter().map(|p| p.as_dvec3()).collect();
        pb.extend(sample_surface(&b, 3000, 11));
        let brute = brute_directed(&pb, &a);
        for factor in [2.0, 16.0, 200.0] {
            let grid = TriangleGrid::build_with(&a, lo, hi, factor);
            assert!((directed_distance(&b, &grid, 3000, 11) - brute).abs() < 1e-9, "factor {factor}");
        }
        assert_eq!(cell_area_factor(2_000_000, 114_000), 16.0);
        assert_eq!(cell_area_factor(20_000, 1_100_000), 2.0);
    }

    #[test]
    fn parallel_copies_are_their_offset_apart() {
        let a = sheet(10, 0.0, 0.0);
        let mut b = a.clone();
        for p in &mut b.points {
            p.z += 0.25;
        }
        let r = hausdorff(&a, &b, &HausdorffOptions { samples: 500, seed: 1 });
        assert!((r.hausdorff_mm - 0.25).abs() < 1e-6, "{r:?}");
        assert!(hausdorff(&a, &a, &HausdorffOptions::default()).hausdorff_mm < 1e-9);
    }

    #[test]
    fn samples_are_area_uniform() {
        // Two triangles of area 0.5 and 3: 3/3.5 of the samples land in the second.
        let m = Mesh::new(
            vec![
                Vec3::ZERO,
                Vec3::X,
                Vec3::Y,
                Vec3::new(10.0, 0.0, 0.0),
                Vec3::new(13.0, 0.0, 0.0),
                Vec3::new(10.0, 2.0, 0.0),
            ],
            vec![[0, 1, 2], [3, 4, 5]],
        );
        let s = sample_surface(&m, 40_000, 3);
        let big = s.iter().filter(|p| p.x >= 9.0).count() as f64 / s.len() as f64;
        assert!((big - 3.0 / 3.5).abs() < 0.01, "{big}");
        assert!(s
            .iter()
            .all(|p| p.x + p.y <= 1.0 + 1e-9 || (p.x >= 10.0 && (p.x - 10.0) / 3.0 + p.y / 2.0 <= 1.0 + 1e-9)));
    }
}
