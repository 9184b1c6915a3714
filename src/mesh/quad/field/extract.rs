//! Extraction (Instant Meshes §4.3, simplified): from the solved fields to polygons, then to
//! quads only.
//!
//! 1. Each mesh edge's whole lattice offset between its two vertices' lattice points, in their
//!    shared frame ([`flow`](super::flow): rounded, and made consistent around the triangles): the same
//!    lattice point (offset 0, 0) collapses the two vertices into one output vertex; a
//!    neighbouring lattice point (offset ±1 along one direction) is an output edge; anything
//!    else (a diagonal, a seam of the field) is dropped.
//! 2. Collapsed vertices (union-find) sit at the mean of their lattice points; dangling edges are
//!    pruned; the edges around each output vertex are ordered by angle in its tangent plane.
//! 3. Faces are traced on that graph (each directed edge once, turning to the next edge
//!    clockwise of the one we came by, so faces run counter-clockwise about the normals); faces
//!    of 3 to [`MAX_FACE`] distinct vertices that wind the right way are kept — the outer rim of
//!    an open surface winds the other way and is not a face.
//! 4. The polygons, extracted at twice the target spacing, are split into quads through their
//!    edge midpoints and centre (as Instant Meshes' pure-quad mode does): every face of `k`
//!    sides becomes `k` quads, so the result is all quads at the target spacing.

use super::flow::Offsets;
use super::hierarchy::Level;
use super::orientation::any_tangent;
use crate::mesh::topology::UnionFind;
use crate::mesh::QuadMesh;
use glam::{DVec3, Vec3};
use std::collections::HashMap;

/// Longest polygon kept from the face tracing.
pub const MAX_FACE: usize = 6;

/// Figures of the extraction.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Extracted {
    /// The quads (after the split).
    pub mesh: QuadMesh,
    /// Polygons traced, by side count 3..=MAX_FACE (index 0 = triangles).
    pub polygons: [usize; MAX_FACE - 2],
    /// Traced loops left out (too long, repeated vertices, or winding the wrong way).
    pub loops_dropped: usize,
    /// Pairs of traced triangles sharing an edge that were merged into one quad.
    pub triangle_pairs: usize,
}

/// Extracts the quads from the solved fields on level 0 (`o` lattice points nearest each
/// vertex) and the whole lattice offsets of its edges ([`lattice_offsets`](super::flow::lattice_offsets): the lattice
/// spacing is twice the output's).
pub fn extract(level: &Level, o: &[DVec3], offsets: &Offsets) -> Extracted {
    let count = level.len();
    // 1. Classify the edges by their whole lattice offsets (from `flow`).
    let mut uf = UnionFind::new(count);
    let mut unit: Vec<(u32, u32)> = Vec::new();
    for (&[i, j], &[a, b]) in offsets.edges.iter().zip(&offsets.offset) {
        match (a.abs(), b.abs()) {
            (0, 0) => {
                uf.union(i, j);
            }
            (1, 0) | (0, 1) => unit.push((i, j)),
            _ => {}
        }
    }
    // 2. Output vertices.
    let mut cluster = vec![u32::MAX; count];
    let mut sums: Vec<(DVec3, DVec3, f64)> = Vec::new();
    for i in 0..count {
        let r = uf.find(i as u32) as usize;
        if cluster[r] == u32::MAX {
            cluster[r] = sums.len() as u32;
            sums.push((DVec3::ZERO, DVec3::ZERO, 0.0));
        }
        let c = cluster[r];
        cluster[i] = c;
        let e = &mut sums[c as usize];
        e.0 += o[i];
        e.1 += level.n[i] * level.area[i].max(1e-300);
        e.2 += 1.0;
    }
    let pos: Vec<DVec3> = sums.iter().map(|e| e.0 / e.2).collect();
    let nrm: Vec<DVec3> = sums.iter().map(|e| e.1.try_normalize().unwrap_or(DVec3::Z)).collect();
    let mut edges: Vec<(u32, u32)> = unit
        .iter()
        .map(|&(i, j)| (cluster[i as usize], cluster[j as usize]))
        .filter(|(a, b)| a != b)
        .map(|(a, b)| (a.min(b), a.max(b)))
        .collect();
    edges.sort_unstable();
    edges.dedup();
    let mut adj: Vec<Vec<u32>> = vec![Vec::new(); pos.len()];
    for &(a, b) in &edges {
        adj[a as usize].push(b);
        adj[b as usize].push(a);
    }
    prune_dangling(&mut adj);
    for (c, list) in adj.iter_mut().enumerate() {
        let n = nrm[c];
        let b1 = any_tangent(n);
        let b2 = n.cross(b1);
        let key = |v: &u32| {
            let d = pos[*v as usize] - pos[c];
            d.dot(b2).atan2(d.dot(b1))
        };
        list.sort_by(|x, y| key(x).total_cmp(&key(y)).then(x.cmp(y)));
    }
    // 3. Trace faces.
    let mut used: Vec<Vec<bool>> = adj.iter().map(|l| vec![false; l.len()]).collect();
    let mut out = Extracted::default();
    let mut faces: Vec<Vec<u32>> = Vec::new();
    for start in 0..adj.len() {
        for k in 0..adj[start].len() {
            if used[start][k] {
                continue;
            }
            let mut face = vec![start as u32];
            let (mut u, mut slot) = (start, k);
            let mut closed = false;
            for _ in 0..4 * MAX_FACE {
                used[u][slot] = true;
                let v = adj[u][slot] as usize;
                let back = adj[v].iter().position(|&x| x as usize == u).expect("edges are symmetric");
                let next = (back + adj[v].len() - 1) % adj[v].len();
                if v == start && next == k {
                    closed = true;
                    break;
                }
                if used[v][next] {
                    break;
                }
                face.push(v as u32);
                (u, slot) = (v, next);
            }
            let distinct = {
                let mut f = face.clone();
                f.sort_unstable();
                f.dedup();
                f.len() == face.len()
            };
            if closed && distinct && (3..=MAX_FACE).contains(&face.len()) && winds_with_normals(&face, &pos, &nrm) {
                out.polygons[face.len() - 3] += 1;
                faces.push(face);
            } else {
                out.loops_dropped += 1;
            }
        }
    }
    out.triangle_pairs = merge_triangle_pairs(&mut faces, &pos);
    // 4. Split into quads.
    out.mesh = split(&faces, &pos);
    out
}

/// Merges triangles two by two across a shared edge into quads (each triangle would become a
/// valence-3 vertex after the split; a pair of them is usually one lattice cell cut by a field
/// defect). Each triangle pairs across its longest free edge first. Returns the pairs merged.
fn merge_triangle_pairs(faces: &mut Vec<Vec<u32>>, pos: &[DVec3]) -> usize {
    let mut by_edge: HashMap<(u32, u32), usize> = HashMap::new();
    for (f, face) in faces.iter().enumerate() {
        if face.len() == 3 {
            for k in 0..3 {
                by_edge.insert((face[k], face[(k + 1) % 3]), f);
            }
        }
    }
    let mut gone = vec![false; faces.len()];
    let mut merged = Vec::new();
    for f in 0..faces.len() {
        if faces[f].len() != 3 || gone[f] {
            continue;
        }
        let face = faces[f].clone();
        let mut sides: Vec<usize> = (0..3).collect();
        let len = |k: usize| pos[face[k] as usize].distance(pos[face[(k + 1) % 3] as usize]);
        sides.sort_by(|&x, &y| len(y).total_cmp(&len(x)));
        for k in sides {
            let (b, c) = (face[k], face[(k + 1) % 3]);
            let Some(&g) = by_edge.get(&(c, b)) else { continue };
            if g == f || gone[g] {
                continue;
            }
            let a = face[(k + 2) % 3];
            let d = *faces[g].iter().find(|&&v| v != b && v != c).expect("a triangle has a third vertex");
            gone[f] = true;
            gone[g] = true;
            merged.push(vec![a, b, d, c]);
            break;
        }
    }
    let pairs = merged.len();
    let mut kept: Vec<Vec<u32>> = faces.drain(..).zip(gone).filter(|(_, g)| !g).map(|(f, _)| f).collect();
    kept.extend(merged);
    *faces = kept;
    pairs
}

/// Removes vertices with fewer than two edges, repeatedly (they bound no face).
fn prune_dangling(adj: &mut [Vec<u32>]) {
    let mut stack: Vec<usize> = (0..adj.len()).filter(|&v| adj[v].len() == 1).collect();
    while let Some(v) = stack.pop() {
        if adj[v].len() != 1 {
            continue;
        }
        let w = adj[v][0] as usize;
        adj[v].clear();
        adj[w].retain(|&x| x as usize != v);
        if adj[w].len() == 1 {
            stack.push(w);
        }
    }
}

/// Whether the polygon runs counter-clockwise about its vertices' mean normal.
fn winds_with_normals(face: &[u32], pos: &[DVec3], nrm: &[DVec3]) -> bool {
    let n: DVec3 = face.iter().map(|&v| nrm[v as usize]).sum();
    let c: DVec3 = face.iter().map(|&v| pos[v as usize]).sum::<DVec3>() / face.len() as f64;
    let mut area = DVec3::ZERO;
    for k in 0..face.len() {
        let (a, b) = (pos[face[k] as usize] - c, pos[face[(k + 1) % face.len()] as usize] - c);
        area += a.cross(b);
    }
    area.dot(n) > 0.0
}

/// Splits each polygon of `k` sides into `k` quads through its edge midpoints and centre.
fn split(faces: &[Vec<u32>], pos: &[DVec3]) -> QuadMesh {
    let mut index: Vec<u32> = vec![u32::MAX; pos.len()];
    let mut points: Vec<Vec3> = Vec::new();
    let mut corner = |v: u32, points: &mut Vec<Vec3>| -> u32 {
        if index[v as usize] == u32::MAX {
            index[v as usize] = points.len() as u32;
            points.push(pos[v as usize].as_vec3());
        }
        index[v as usize]
    };
    let mut mids: HashMap<(u32, u32), u32> = HashMap::new();
    let mut quads = Vec::with_capacity(faces.len() * 4);
    for face in faces {
        let k = face.len();
        let ids: Vec<u32> = face.iter().map(|&v| corner(v, &mut points)).collect();
        let mut mid = |a: usize, b: usize, points: &mut Vec<Vec3>| -> u32 {
            let (x, y) = (face[a].min(face[b]), face[a].max(face[b]));
            *mids.entry((x, y)).or_insert_with(|| {
                points.push(((pos[x as usize] + pos[y as usize]) * 0.5).as_vec3());
                points.len() as u32 - 1
            })
        };
        let m: Vec<u32> = (0..k).map(|i| mid(i, (i + 1) % k, &mut points)).collect();
        let centre: DVec3 = face.iter().map(|&v| pos[v as usize]).sum::<DVec3>() / k as f64;
        points.push(centre.as_vec3());
        let c = points.len() as u32 - 1;
        for i in 0..k {
            quads.push([ids[i], m[i], c, m[(i + k - 1) % k]]);
        }
    }
    QuadMesh { points, quads }
}
