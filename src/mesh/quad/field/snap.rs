//! Nearest points on the input surface and on its border, for the extraction's last step: the
//! quads' corners, edge midpoints and centres are computed on tangent planes and chords, so they
//! sit below a curved surface (and the quads' area falls short of the input's); moved onto the
//! nearest point of the input they lie on it. An open surface's border is found the same way,
//! so the quads' rim can be brought out to the input's rim (as Instant Meshes' snapping does).
//!
//! Both searches use a hash of cubic cells of a given size (the output spacing): each triangle
//! or border segment is listed in every cell its bounding box meets, and a query within `reach`
//! of a point visits the cells that box meets.

use crate::mesh::cells::{nearest_facing, CellHash};
use crate::mesh::closest::closest_on_segment;
use crate::mesh::Mesh;
use glam::DVec3;

/// The input surface and its border edges (edges of one triangle), indexed for nearest-point
/// queries.
pub struct Surface<'m> {
    mesh: &'m Mesh,
    normals: Vec<DVec3>,
    triangles: CellHash,
    border: Vec<(DVec3, DVec3)>,
    border_cells: CellHash,
}

impl<'m> Surface<'m> {
    /// Indexes `mesh` in cells of `cell` mm (about the distance the queries reach).
    pub fn new(mesh: &'m Mesh, cell: f64) -> Self {
        let mut triangles = CellHash::new(cell);
        let mut normals = Vec::with_capacity(mesh.faces.len());
        // The edges' uses sorted (faster than counting them in a hash map): a border edge is a
        // run of one.
        let mut uses: Vec<(u32, u32)> = Vec::with_capacity(mesh.faces.len() * 3);
        for (i, f) in mesh.faces.iter().enumerate() {
            let [a, b, c] = mesh.corners(i).map(|p| p.as_dvec3());
            normals.push((b - a).cross(c - a).try_normalize().unwrap_or(DVec3::ZERO));
            triangles.insert(i as u32, a.min(b).min(c), a.max(b).max(c));
            for k in 0..3 {
                let (x, y) = (f[k], f[(k + 1) % 3]);
                if x != y {
                    uses.push((x.min(y), x.max(y)));
                }
            }
        }
        uses.sort_unstable();
        let edges: Vec<(u32, u32)> =
            uses.chunk_by(|x, y| x == y).filter(|run| run.len() == 1).map(|run| run[0]).collect();
        let mut border_cells = CellHash::new(cell);
        let border: Vec<(DVec3, DVec3)> = edges
            .iter()
            .map(|&(x, y)| (mesh.points[x as usize].as_dvec3(), mesh.points[y as usize].as_dvec3()))
            .collect();
        for (i, &(a, b)) in border.iter().enumerate() {
            border_cells.insert(i as u32, a.min(b), a.max(b));
        }
        Self { mesh, normals, triangles, border, border_cells }
    }

    /// Whether the input has border edges (an open surface).
    pub fn is_open(&self) -> bool {
        !self.border.is_empty()
    }

    /// The point of the input surface nearest `p` within `reach`, among the triangles facing
    /// the same way as `n` (so a thin part's other side is not taken); `None` when there is none.
    pub fn nearest(&self, p: DVec3, n: DVec3, reach: f64) -> Option<DVec3> {
        let corners = |t: u32| self.mesh.corners(t as usize).map(|v| v.as_dvec3());
        nearest_facing(&self.triangles, p, n, reach, &self.normals, corners).map(|(_, x)| x)
    }

    /// The point of the input's border nearest `p` within `reach`, or `None`.
    pub fn nearest_border(&self, p: DVec3, reach: f64) -> Option<DVec3> {
        let mut best = (reach * reach, None);
        self.border_cells.around(p, reach, |e| {
            let (a, b) = self.border[e as usize];
            let x = closest_on_segment(p, a, b);
            let d = x.distance_squared(p);
            if d < best.0 {
                best = (d, Some(x));
            }
        });
        best.1
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::shapes::grid;

    #[test]
    fn nearest_points_on_a_grid_and_its_border() {
        // 10 × 10 mm in 1 mm squares.
        let mesh = grid(10, 10, 1.0);
        let s = Surface::new(&mesh, 1.0);
        assert!(s.is_open());
        let x = s.nearest(DVec3::new(3.3, 4.4, 0.5), DVec3::Z, 1.0).unwrap();
        assert!(x.distance(DVec3::new(3.3, 4.4, 0.0)) < 1e-6, "{x}");
        assert_eq!(s.nearest(DVec3::new(3.3, 4.4, 0.5), -DVec3::Z, 1.0), None, "faces the other way");
        assert_eq!(s.nearest(DVec3::new(3.3, 4.4, 2.0), DVec3::Z, 1.0), None, "out of reach");
        let y = s.nearest_border(DVec3::new(9.2, 5.5, 0.0), 1.0).unwrap();
        assert!(y.distance(DVec3::new(10.0, 5.5, 0.0)) < 1e-6, "{y}");
        assert_eq!(s.nearest_border(DVec3::new(5.0, 5.0, 0.0), 1.0), None);
    }
}
