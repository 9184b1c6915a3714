//! Topology of an indexed mesh: edges and how many faces use each, edge-connected components,
//! duplicate faces and unreferenced points.
//!
//! Edges are gathered without hashing or a global sort: each undirected edge is filed under its
//! smaller point id (a counting sort into a CSR layout), and each point's short list is sorted on
//! its own. That is linear in the face count and touches memory mostly in order.
//! Faces with a repeated point id (coincident-vertex degenerates) have no proper edges and are
//! left out of edge counts and components; [`super::repair`] counts them.

use super::Mesh;
use rayon::prelude::*;
use serde::Serialize;

/// Counts describing a mesh's topology.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct TopologyReport {
    /// Edges used by exactly one face (holes and open borders).
    pub boundary_edges: usize,
    /// Edges used by three or more faces.
    pub nonmanifold_edges: usize,
    /// Edge-connected pieces (faces sharing only a vertex are separate pieces).
    pub components: usize,
    /// Faces beyond the first that use the same three points (in any order or winding).
    pub duplicate_faces: usize,
    /// Points that no face references.
    pub unreferenced_vertices: usize,
}

/// A union-find over `u32` ids with path halving and union by index (deterministic).
#[derive(Debug, Clone)]
pub struct UnionFind {
    parent: Vec<u32>,
}

impl UnionFind {
    /// `n` singletons.
    pub fn new(n: usize) -> Self {
        Self { parent: (0..n as u32).collect() }
    }

    /// The representative of `x`'s set (the smallest id that was ever a root of it).
    pub fn find(&mut self, mut x: u32) -> u32 {
        while self.parent[x as usize] != x {
            let grand = self.parent[self.parent[x as usize] as usize];
            self.parent[x as usize] = grand;
            x = grand;
        }
        x
    }

    /// Joins the sets of `a` and `b`; the smaller root becomes the root. Returns whether they were apart.
    pub fn union(&mut self, a: u32, b: u32) -> bool {
        let (ra, rb) = (self.find(a), self.find(b));
        if ra == rb {
            return false;
        }
        let (lo, hi) = if ra < rb { (ra, rb) } else { (rb, ra) };
        self.parent[hi as usize] = lo;
        true
    }
}

/// CSR vertex → faces of `faces` over `n` points, on one thread: the faces of `v` are
/// `refs[start[v]..start[v + 1]]`, in face order (a face with a repeated point is listed under
/// it once per corner).
pub fn vertex_faces(n: usize, faces: &[[u32; 3]]) -> (Vec<u32>, Vec<u32>) {
    let mut start = vec![0u32; n + 1];
    for f in faces {
        for &v in f {
            start[v as usize + 1] += 1;
        }
    }
    for i in 0..n {
        start[i + 1] += start[i];
    }
    let mut refs = vec![0u32; start[n] as usize];
    let mut fill = start.clone();
    for (fi, f) in faces.iter().enumerate() {
        for &v in f {
            refs[fill[v as usize] as usize] = fi as u32;
            fill[v as usize] += 1;
        }
    }
    (start, refs)
}

/// Whether a face has three distinct point ids.
#[inline]
pub fn is_proper(f: &[u32; 3]) -> bool {
    f[0] != f[1] && f[1] != f[2] && f[0] != f[2]
}

/// Every undirected edge of the proper faces, grouped: `offsets[v]..offsets[v+1]` indexes the
/// `(other, face)` entries of the edges whose smaller endpoint is `v`, sorted by `other`.
pub struct EdgeTable {
    /// CSR offsets, one per point plus one.
    pub offsets: Vec<u32>,
    /// `(larger endpoint, face id)` per edge use.
    pub entries: Vec<(u32, u32)>,
}

impl EdgeTable {
    /// Builds the table for `mesh` (linear time; see the module docs).
    pub fn build(mesh: &Mesh) -> Self {
        let n = mesh.points.len();
        let mut offsets = vec![0u32; n + 1];
        for f in mesh.faces.iter().filter(|f| is_proper(f)) {
            for k in 0..3 {
                let (a, b) = (f[k], f[(k + 1) % 3]);
                offsets[a.min(b) as usize + 1] += 1;
            }
        }
        for i in 0..n {
            offsets[i + 1] += offsets[i];
        }
        let mut fill = offsets.clone();
        let mut entries = vec![(0u32, 0u32); offsets[n] as usize];
        for (fi, f) in mesh.faces.iter().enumerate().filter(|(_, f)| is_proper(f)) {
            for k in 0..3 {
                let (a, b) = (f[k], f[(k + 1) % 3]);
                let (lo, hi) = (a.min(b), a.max(b));
                let slot = &mut fill[lo as usize];
                entries[*slot as usize] = (hi, fi as u32);
                *slot += 1;
            }
        }
        // Sort each point's short list in parallel: split `entries` at the CSR boundaries.
        let mut rest: &mut [(u32, u32)] = &mut entries;
        let mut lists = Vec::with_capacity(n);
        for v in 0..n {
            let len = (offsets[v + 1] - offsets[v]) as usize;
            let (head, tail) = rest.split_at_mut(len);
            lists.push(head);
            rest = tail;
        }
        lists.par_iter_mut().with_min_len(4096).for_each(|l| l.sort_unstable());
        Self { offsets, entries }
    }

    /// Calls `f(a, b, uses)` for every distinct undirected edge `a < b`, where `uses` lists the
    /// `(b, face)` entries of that edge (one per face using it).
    pub fn for_each_edge(&self, mut f: impl FnMut(u32, u32, &[(u32, u32)])) {
        for v in 0..self.offsets.len() - 1 {
            let list = &self.entries[self.offsets[v] as usize..self.offsets[v + 1] as usize];
            let mut i = 0;
            while i < list.len() {
                let mut j = i + 1;
                while j < list.len() && list[j].0 == list[i].0 {
                    j += 1;
                }
                f(v as u32, list[i].0, &list[i..j]);
                i = j;
            }
        }
    }
}

/// Labels each face with its edge-connected component: `(labels, count)`, labels dense from 0 in
/// order of each component's first face. Faces with repeated ids get their own singleton label.
pub fn face_components(mesh: &Mesh, edges: &EdgeTable) -> (Vec<u32>, usize) {
    let mut uf = UnionFind::new(mesh.faces.len());
    edges.for_each_edge(|_, _, uses| {
        for w in uses.windows(2) {
            uf.union(w[0].1, w[1].1);
        }
    });
    let mut label_of_root = vec![u32::MAX; mesh.faces.len()];
    let mut labels = Vec::with_capacity(mesh.faces.len());
    let mut count = 0u32;
    for fi in 0..mesh.faces.len() as u32 {
        let root = uf.find(fi) as usize;
        if label_of_root[root] == u32::MAX {
            label_of_root[root] = count;
            count += 1;
        }
        labels.push(label_of_root[root]);
    }
    (labels, count as usize)
}

/// For each face, whether it repeats the point set of an earlier face (so deleting the marked
/// faces keeps exactly the first of each group). Faces with repeated ids are never marked.
///
/// Linear time: faces are filed under their smallest point id (a counting sort), and each point's
/// short list is compared on the other two ids.
pub fn duplicate_face_mask(mesh: &Mesh) -> Vec<bool> {
    use rayon::prelude::*;
    let n = mesh.points.len();
    let faces = &mesh.faces;
    let sorted = |f: &[u32; 3]| {
        let mut s = *f;
        s.sort_unstable();
        s
    };
    // Proper faces filed under their smallest id (a stable counting sort: faces in index order
    // within each id; improper faces go to an extra last key and are left out).
    let (offsets, order) = crate::mesh::sort::counting_order(n + 1, faces.len(), |i| {
        let f = &faces[i];
        if is_proper(f) {
            f[0].min(f[1]).min(f[2])
        } else {
            n as u32
        }
    });
    // (smallest id, second, third, face).
    let mut entries: Vec<[u32; 4]> = order[..offsets[n] as usize]
        .par_iter()
        .map(|&fi| {
            let s = sorted(&faces[fi as usize]);
            [s[0], s[1], s[2], fi]
        })
        .collect();
    drop(order);
    // Sorting each smallest id's list by (second, third, face) puts each group of equal faces
    // together with its first face first; the later ones are the duplicates.
    let later: Vec<u32> = entries
        .par_chunk_by_mut(|a, b| a[0] == b[0])
        .flat_map_iter(|list| {
            list.sort_unstable();
            list.windows(2).filter(|w| w[0][1] == w[1][1] && w[0][2] == w[1][2]).map(|w| w[1][3]).collect::<Vec<_>>()
        })
        .collect();
    let mut mask = vec![false; faces.len()];
    for fi in later {
        mask[fi as usize] = true;
    }
    mask
}

/// Computes every count of [`TopologyReport`].
pub fn analyze(mesh: &Mesh) -> TopologyReport {
    let (edges, duplicates) = rayon::join(|| EdgeTable::build(mesh), || duplicate_face_mask(mesh));
    let mut boundary_edges = 0;
    let mut nonmanifold_edges = 0;
    edges.for_each_edge(|_, _, uses| match uses.len() {
        1 => boundary_edges += 1,
        2 => {}
        _ => nonmanifold_edges += 1,
    });
    let (labels, _) = face_components(mesh, &edges);
    // Only components of proper faces count as pieces of surface.
    let mut seen = vec![false; mesh.faces.len()];
    let mut components = 0;
    for (f, &l) in mesh.faces.iter().zip(&labels) {
        if is_proper(f) && !seen[l as usize] {
            seen[l as usize] = true;
            components += 1;
        }
    }
    let mut referenced = vec![false; mesh.points.len()];
    for f in &mesh.faces {
        for &v in f {
            referenced[v as usize] = true;
        }
    }
    TopologyReport {
        boundary_edges,
        nonmanifold_edges,
        components,
        duplicate_faces: duplicates.iter().filter(|&&d| d).count(),
        unreferenced_vertices: referenced.iter().filter(|&&r| !r).count(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;

    fn square_pair() -> Mesh {
        // Two triangles sharing the diagonal 0-2 of a unit square.
        Mesh::new(vec![Vec3::ZERO, Vec3::X, Vec3::new(1.0, 1.0, 0.0), Vec3::Y], vec![[0, 1, 2], [0, 2, 3]])
    }

    #[test]
    fn open_square_has_four_boundary_edges() {
        let t = analyze(&square_pair());
        assert_eq!(
            t,
            TopologyReport {
                boundary_edges: 4,
                nonmanifold_edges: 0,
                components: 1,
                duplicate_faces: 0,
                unreferenced_vertices: 0
            }
        );
    }

    #[test]
    fn fin_is_nonmanifold() {
        let mut m = square_pair();
        m.points.push(Vec3::new(0.5, 0.5, 1.0));
        m.points.push(Vec3::splat(9.0)); // unreferenced
        m.faces.push([0, 2, 4]); // a third face on edge 0-2
        m.recompute_normals();
        let t = analyze(&m);
        assert_eq!(t.nonmanifold_edges, 1);
        // 0-1, 1-2, 2-3, 3-0 of the square, plus 2-4 and 4-0 of the fin.
        assert_eq!(t.boundary_edges, 6);
        assert_eq!(t.unreferenced_vertices, 1);
        assert_eq!(t.components, 1);
    }

    #[test]
    fn duplicates_in_any_winding_count_once_each() {
        let mut m = square_pair();
        m.faces.push([2, 1, 0]); // face 0, other winding
        m.faces.push([1, 2, 0]); // face 0, rotated
        m.recompute_normals();
        assert_eq!(duplicate_face_mask(&m), vec![false, false, true, true]);
        assert_eq!(analyze(&m).duplicate_faces, 2);
    }

    #[test]
    fn faces_touching_at_a_vertex_are_separate_components() {
        let m = Mesh::new(
            vec![Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::new(-1.0, 0.0, 0.0), Vec3::new(0.0, -1.0, 0.0)],
            vec![[0, 1, 2], [0, 3, 4]],
        );
        assert_eq!(analyze(&m).components, 2);
    }
}
