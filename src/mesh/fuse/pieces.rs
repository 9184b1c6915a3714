//! Connected pieces of a mesh (faces joined through shared vertices), their areas and sizes, and
//! the dropping of floaters.

use crate::mesh::topology::UnionFind;
use crate::mesh::{triangle_area, Mesh};
use glam::Vec3;

/// The vertex-connected pieces of a mesh.
#[derive(Debug, Clone)]
pub struct Pieces {
    /// Piece of each face, dense from 0.
    pub face_piece: Vec<u32>,
    /// Surface area of each piece (mm²).
    pub area: Vec<f64>,
    /// Bounding-box diagonal of each piece (mm).
    pub diagonal: Vec<f64>,
}

impl Pieces {
    /// Number of pieces.
    pub fn count(&self) -> usize {
        self.area.len()
    }

    /// The piece with the largest area (`None` without faces).
    pub fn largest(&self) -> Option<usize> {
        (0..self.count()).max_by(|&a, &b| self.area[a].total_cmp(&self.area[b]))
    }
}

/// Labels the faces of `mesh` by vertex-connected piece (linear: one union-find over the points).
pub fn pieces(mesh: &Mesh) -> Pieces {
    let mut uf = UnionFind::new(mesh.points.len());
    for f in &mesh.faces {
        uf.union(f[0], f[1]);
        uf.union(f[1], f[2]);
    }
    let mut label_of_root = vec![u32::MAX; mesh.points.len()];
    let mut face_piece = Vec::with_capacity(mesh.faces.len());
    let mut area = Vec::new();
    let mut lo: Vec<Vec3> = Vec::new();
    let mut hi: Vec<Vec3> = Vec::new();
    for (fi, f) in mesh.faces.iter().enumerate() {
        let root = uf.find(f[0]) as usize;
        if label_of_root[root] == u32::MAX {
            label_of_root[root] = area.len() as u32;
            area.push(0.0);
            lo.push(Vec3::splat(f32::INFINITY));
            hi.push(Vec3::splat(f32::NEG_INFINITY));
        }
        let piece = label_of_root[root];
        face_piece.push(piece);
        let [a, b, c] = mesh.corners(fi);
        area[piece as usize] += triangle_area(a, b, c);
        let p = piece as usize;
        lo[p] = lo[p].min(a).min(b).min(c);
        hi[p] = hi[p].max(a).max(b).max(c);
    }
    let diagonal = lo.iter().zip(&hi).map(|(l, h)| (*h - *l).as_dvec3().length()).collect();
    Pieces { face_piece, area, diagonal }
}

/// The faces of `mesh` whose piece passes `keep`, with unreferenced points dropped.
pub fn keep_pieces(mesh: &Mesh, pieces: &Pieces, keep: impl Fn(usize) -> bool) -> Mesh {
    let faces: Vec<[u32; 3]> =
        mesh.faces.iter().zip(&pieces.face_piece).filter(|(_, &p)| keep(p as usize)).map(|(f, _)| *f).collect();
    compact(&mesh.points, faces)
}

/// A mesh of `faces` over only the points they use (ids renumbered in order of first use).
pub fn compact(points: &[Vec3], mut faces: Vec<[u32; 3]>) -> Mesh {
    let mut new_id = vec![u32::MAX; points.len()];
    let mut kept = Vec::new();
    for f in &mut faces {
        for v in f.iter_mut() {
            if new_id[*v as usize] == u32::MAX {
                new_id[*v as usize] = kept.len() as u32;
                kept.push(points[*v as usize]);
            }
            *v = new_id[*v as usize];
        }
    }
    Mesh::new(kept, faces)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::shapes::{grid, icosphere};

    #[test]
    fn two_apart_shapes_are_two_pieces_with_their_areas() {
        let a = grid(4, 4, 1.0);
        let mut b = icosphere(2, 3.0);
        for p in &mut b.points {
            p.x += 50.0;
        }
        let offset = a.points.len() as u32;
        let mut points = a.points.clone();
        points.extend_from_slice(&b.points);
        let mut faces = a.faces.clone();
        faces.extend(b.faces.iter().map(|f| f.map(|v| v + offset)));
        let m = Mesh::new(points, faces);
        let p = pieces(&m);
        assert_eq!(p.count(), 2);
        assert!((p.area[0] - 16.0).abs() < 1e-6);
        assert!((p.area[1] - b.surface_area()).abs() < 1e-6);
        assert_eq!(p.largest(), Some(1));
        let only_grid = keep_pieces(&m, &p, |i| i == 0);
        assert_eq!(only_grid.faces.len(), a.faces.len());
        assert_eq!(only_grid.points.len(), a.points.len());
    }
}
