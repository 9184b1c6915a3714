//! A uniform hash grid of items' bounding boxes (triangles, segments), for the nearest-point
//! queries of the field extraction's rim snapping and of the drape: a query looks only at the
//! items whose box meets the cells within its reach. Plain keys (cell coordinates) to id lists.

use crate::mesh::closest::closest_on_triangle;
use glam::DVec3;
use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

/// A multiplicative hash of cell keys (as rustc's FxHash): the default SipHash resists keys
/// chosen against it, which cell coordinates from a mesh are not, and hashing the keys was
/// most of the cost of building the field extraction's surface index. Nothing iterates the
/// cells, so the hash never shows in any result.
#[derive(Debug, Clone, Copy, Default)]
pub struct CellKeyHasher(u64);

impl Hasher for CellKeyHasher {
    fn write(&mut self, bytes: &[u8]) {
        for chunk in bytes.chunks(8) {
            let mut word = [0u8; 8];
            word[..chunk.len()].copy_from_slice(chunk);
            self.write_u64(u64::from_le_bytes(word));
        }
    }

    fn write_u64(&mut self, x: u64) {
        self.0 = (self.0.rotate_left(5) ^ x).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
    }

    fn write_usize(&mut self, x: usize) {
        self.write_u64(x as u64);
    }

    fn finish(&self) -> u64 {
        self.0
    }
}

/// Cells of `cell` mm: cell key → ids of the items whose bounding box meets it.
#[derive(Debug, Clone)]
pub struct CellHash {
    cell: f64,
    cells: HashMap<[i64; 3], Vec<u32>, BuildHasherDefault<CellKeyHasher>>,
}

impl CellHash {
    /// An empty grid of cells `cell` mm wide (at least 1e-9).
    pub fn new(cell: f64) -> Self {
        Self { cell: cell.max(1e-9), cells: HashMap::default() }
    }

    /// The cell size (mm).
    pub fn cell(&self) -> f64 {
        self.cell
    }

    /// The key of the cell holding `p`.
    pub fn key(&self, p: DVec3) -> [i64; 3] {
        (p / self.cell).floor().to_array().map(|c| c as i64)
    }

    /// Lists `id` in every cell the box `lo..hi` meets.
    pub fn insert(&mut self, id: u32, lo: DVec3, hi: DVec3) {
        let (a, b) = (self.key(lo), self.key(hi));
        for x in a[0]..=b[0] {
            for y in a[1]..=b[1] {
                for z in a[2]..=b[2] {
                    self.cells.entry([x, y, z]).or_default().push(id);
                }
            }
        }
    }

    /// The ids listed in `p`'s own cell.
    pub fn at(&self, p: DVec3) -> &[u32] {
        self.cells.get(&self.key(p)).map_or(&[], |ids| ids.as_slice())
    }

    /// Calls `f` on the ids listed in the cells that the box of half-side `reach` about `p`
    /// meets (an id may come more than once).
    pub fn around(&self, p: DVec3, reach: f64, mut f: impl FnMut(u32)) {
        let (a, b) = (self.key(p - DVec3::splat(reach)), self.key(p + DVec3::splat(reach)));
        for x in a[0]..=b[0] {
            for y in a[1]..=b[1] {
                for z in a[2]..=b[2] {
                    if let Some(ids) = self.cells.get(&[x, y, z]) {
                        ids.iter().for_each(|&i| f(i));
                    }
                }
            }
        }
    }
}

/// The point nearest `p` within `reach` on the triangles of `cells` whose unit normal
/// (`normals[id]`) is within 90° of `n`, so that a thin part's other side is not taken even where
/// it is nearer; with its triangle. Equal distances go to the lower id (deterministic whatever
/// the cells' order). `corners(id)` gives a triangle's corners.
pub fn nearest_facing(
    cells: &CellHash,
    p: DVec3,
    n: DVec3,
    reach: f64,
    normals: &[DVec3],
    corners: impl Fn(u32) -> [DVec3; 3],
) -> Option<(u32, DVec3)> {
    let mut best: (f64, Option<(u32, DVec3)>) = (reach * reach, None);
    cells.around(p, reach, |t| {
        if normals[t as usize].dot(n) <= 0.0 {
            return;
        }
        let [a, b, c] = corners(t);
        let x = closest_on_triangle(p, a, b, c);
        let d = x.distance_squared(p);
        if d < best.0 || (d == best.0 && best.1.is_some_and(|(g, _)| t < g)) {
            best = (d, Some((t, x)));
        }
    });
    best.1
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_box_is_listed_in_every_cell_it_meets_and_found_from_around_it() {
        let mut grid = CellHash::new(1.0);
        grid.insert(7, DVec3::new(0.5, 0.5, 0.5), DVec3::new(2.5, 0.5, 0.5));
        for x in [0.7, 1.5, 2.2] {
            assert_eq!(grid.at(DVec3::new(x, 0.9, 0.1)), &[7]);
        }
        assert!(grid.at(DVec3::new(3.5, 0.5, 0.5)).is_empty());
        let mut seen = Vec::new();
        grid.around(DVec3::new(3.2, 0.5, 0.5), 1.0, |i| seen.push(i));
        assert_eq!(seen, vec![7], "the cell at x = 2..3 is within reach of x = 3.2");
        seen.clear();
        grid.around(DVec3::new(3.2, 0.5, 0.5), 0.1, |i| seen.push(i));
        assert!(seen.is_empty());
    }

    #[test]
    fn the_nearest_facing_triangle_wins_and_ties_go_to_the_lower_id() {
        // Two triangles in z = 0 facing +z (ids 0 and 2, the same triangle twice) and one in
        // z = 0.5 facing -z (id 1), nearer to a point at z = 0.4.
        let tris = [
            [DVec3::ZERO, DVec3::X, DVec3::Y],
            [DVec3::new(0.0, 0.0, 0.5), DVec3::new(0.0, 1.0, 0.5), DVec3::new(1.0, 0.0, 0.5)],
            [DVec3::ZERO, DVec3::X, DVec3::Y],
        ];
        let normals: Vec<DVec3> = tris.iter().map(|[a, b, c]| (*b - *a).cross(*c - *a).normalize()).collect();
        let mut grid = CellHash::new(0.5);
        for (i, [a, b, c]) in tris.iter().enumerate().rev() {
            grid.insert(i as u32, a.min(*b).min(*c), a.max(*b).max(*c));
        }
        let p = DVec3::new(0.2, 0.2, 0.4);
        let (t, x) = nearest_facing(&grid, p, DVec3::Z, 1.0, &normals, |i| tris[i as usize]).unwrap();
        assert_eq!(t, 0);
        assert!(x.distance(DVec3::new(0.2, 0.2, 0.0)) < 1e-12, "{x}");
        let (t, _) = nearest_facing(&grid, p, -DVec3::Z, 1.0, &normals, |i| tris[i as usize]).unwrap();
        assert_eq!(t, 1);
        assert!(nearest_facing(&grid, p, DVec3::Z, 0.3, &normals, |i| tris[i as usize]).is_none());
    }
}
