//! The multiresolution hierarchy the fields are relaxed on (Instant Meshes §5): level 0 is the
//! triangle mesh's vertex graph; each coarser level pairs neighbouring vertices greedily into one
//! vertex, until few are left. Pairs are taken by normal agreement times area *ratio* (larger /
//! smaller), as Instant Meshes does: a vertex left single on one level has half its neighbours'
//! area and is paired first on the next, so every level about halves. (Preferring equal areas
//! instead left the singles single: the levels stalled at ~800 vertices as hubs with hundreds of
//! one-neighbour leaves, and the coarse sweeps could not carry the field across the surface;
//! the torus test's field then had 14 singular triangles where it has none.)
//! Relaxing coarse to fine makes the Gauss–Seidel sweeps reach across the whole surface in a few
//! sweeps per level instead of thousands on the fine graph.

use glam::DVec3;

/// One level: a vertex graph with positions, normals and areas, as plain arrays.
#[derive(Debug, Clone)]
pub struct Level {
    /// Vertex positions (mm).
    pub p: Vec<DVec3>,
    /// Unit vertex normals.
    pub n: Vec<DVec3>,
    /// Vertex areas (mm²): a third of the incident triangles' areas on level 0, sums above.
    pub area: Vec<f64>,
    /// Neighbours of vertex `i`: `adj[start[i]..start[i + 1]]` (compressed rows, sorted, no self).
    pub start: Vec<u32>,
    /// See [`Level::start`].
    pub adj: Vec<u32>,
    /// For each vertex, its vertex on the next coarser level (empty on the coarsest).
    pub parent: Vec<u32>,
}

impl Level {
    /// Vertex count.
    pub fn len(&self) -> usize {
        self.p.len()
    }

    /// Whether the level has no vertices.
    pub fn is_empty(&self) -> bool {
        self.p.is_empty()
    }

    /// The neighbours of `i`.
    pub fn neighbours(&self, i: usize) -> &[u32] {
        &self.adj[self.start[i] as usize..self.start[i + 1] as usize]
    }

    /// The vertices in groups of up to `K` that a Gauss–Seidel sweep may update side by side
    /// with the very result of updating them one at a time in vertex order (unused lanes hold
    /// `u32::MAX`). A vertex joins a group only when every lower-numbered neighbour of it is
    /// already updated (in an earlier group): then no member reads another, each reads its
    /// lower neighbours' new values and its higher ones' old values, as in vertex order, and
    /// no vertex left behind between the members reads a member. Candidates are looked for
    /// among the next `window` vertices. The sweeps' per-neighbour steps are chains of
    /// dependent arithmetic; two or more independent chains interleaved keep the core busy.
    pub fn independent_groups<const K: usize>(&self, window: usize) -> Vec<[u32; K]> {
        let count = self.len();
        let mut done = vec![false; count];
        // Each vertex's lower-numbered neighbours not yet updated (0: it may join a group).
        let mut waiting: Vec<u32> =
            (0..count).map(|j| self.neighbours(j).iter().filter(|&&u| (u as usize) < j).count() as u32).collect();
        let mut groups = Vec::with_capacity(count / K + 1);
        let mut next = 0;
        while next < count {
            if done[next] {
                next += 1;
                continue;
            }
            let mut group = [u32::MAX; K];
            group[0] = next as u32;
            let mut members = 1;
            for j in next + 1..count.min(next + 1 + window) {
                if members == K {
                    break;
                }
                // A member is not yet marked done, so a neighbour of it is never a candidate.
                if !done[j] && waiting[j] == 0 {
                    group[members] = j as u32;
                    members += 1;
                }
            }
            for &v in &group[..members] {
                done[v as usize] = true;
                for &u in self.neighbours(v as usize) {
                    if u > v {
                        waiting[u as usize] -= 1;
                    }
                }
            }
            groups.push(group);
        }
        groups
    }

    /// The vertex graph of a triangle mesh with `count` points as compressed rows
    /// ([`Level::start`], [`Level::adj`]): each face's three edges, a degenerate one (both ends
    /// the same point) left out.
    pub fn triangle_rows(count: usize, faces: &[[u32; 3]]) -> (Vec<u32>, Vec<u32>) {
        let mut edges = Vec::with_capacity(faces.len() * 3);
        for f in faces {
            for k in 0..3 {
                let (x, y) = (f[k], f[(k + 1) % 3]);
                if x != y {
                    edges.push((x.min(y), x.max(y)));
                }
            }
        }
        Level::rows(count, &edges)
    }

    /// Builds compressed rows from a list of undirected edges `(a, b)`, `a != b` (duplicates allowed).
    pub fn rows(count: usize, edges: &[(u32, u32)]) -> (Vec<u32>, Vec<u32>) {
        // Both ends' entries placed by a counting pass into one array (no list per vertex),
        // then each row sorted, deduplicated and moved down into place.
        let mut at = vec![0u32; count + 1];
        for &(a, b) in edges {
            at[a as usize + 1] += 1;
            at[b as usize + 1] += 1;
        }
        for i in 0..count {
            at[i + 1] += at[i];
        }
        let mut all = vec![0u32; 2 * edges.len()];
        let mut fill = at.clone();
        for &(a, b) in edges {
            all[fill[a as usize] as usize] = b;
            fill[a as usize] += 1;
            all[fill[b as usize] as usize] = a;
            fill[b as usize] += 1;
        }
        let mut start = Vec::with_capacity(count + 1);
        start.push(0u32);
        let mut len = 0usize;
        for i in 0..count {
            let (lo, hi) = (at[i] as usize, at[i + 1] as usize);
            all[lo..hi].sort_unstable();
            let mut last = None;
            for k in lo..hi {
                let v = all[k];
                if last != Some(v) {
                    all[len] = v;
                    len += 1;
                    last = Some(v);
                }
            }
            start.push(len as u32);
        }
        all.truncate(len);
        (start, all)
    }
}

/// Stop coarsening at this many vertices.
const COARSEST: usize = 2;
/// At most this many levels.
const MAX_LEVELS: usize = 24;

/// Builds the hierarchy above `base` (level 0 first). Deterministic: ties break by vertex id.
pub fn build(base: Level) -> Vec<Level> {
    let mut levels = vec![base];
    while levels.len() < MAX_LEVELS {
        let fine = levels.last().expect("level 0 exists");
        if fine.len() <= COARSEST {
            break;
        }
        let (coarse, parent) = coarsen(fine);
        if coarse.len() as f64 > 0.95 * fine.len() as f64 {
            break;
        }
        levels.last_mut().expect("level exists").parent = parent;
        levels.push(coarse);
    }
    levels
}

/// Pairs vertices of `fine` and returns the coarser level and each fine vertex's coarse vertex.
fn coarsen(fine: &Level) -> (Level, Vec<u32>) {
    // Candidate pairs scored by normal agreement times area ratio (best first).
    let mut pairs: Vec<(f64, u32, u32)> = Vec::with_capacity(fine.adj.len() / 2);
    for i in 0..fine.len() {
        for &j in fine.neighbours(i) {
            if (j as usize) > i {
                let (ai, aj) = (fine.area[i], fine.area[j as usize]);
                let ratio = if ai.min(aj) > 0.0 { ai.max(aj) / ai.min(aj) } else { 1.0 };
                pairs.push((fine.n[i].dot(fine.n[j as usize]) * ratio, i as u32, j));
            }
        }
    }
    // (No two pairs compare equal, each `(i, j)` being listed once: an unstable sort gives the
    // same order, faster.)
    pairs.sort_unstable_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
    let mut parent = vec![u32::MAX; fine.len()];
    let mut groups: Vec<(u32, Option<u32>)> = Vec::with_capacity(fine.len() / 2 + 1);
    for &(_, a, b) in &pairs {
        if parent[a as usize] == u32::MAX && parent[b as usize] == u32::MAX {
            parent[a as usize] = groups.len() as u32;
            parent[b as usize] = groups.len() as u32;
            groups.push((a, Some(b)));
        }
    }
    for (i, slot) in parent.iter_mut().enumerate() {
        if *slot == u32::MAX {
            *slot = groups.len() as u32;
            groups.push((i as u32, None));
        }
    }
    let mut p = Vec::with_capacity(groups.len());
    let mut n = Vec::with_capacity(groups.len());
    let mut area = Vec::with_capacity(groups.len());
    for &(a, b) in &groups {
        let members = [Some(a), b];
        let (mut sp, mut sn, mut sa) = (DVec3::ZERO, DVec3::ZERO, 0.0);
        for m in members.into_iter().flatten() {
            let w = fine.area[m as usize].max(1e-300);
            sp += fine.p[m as usize] * w;
            sn += fine.n[m as usize] * w;
            sa += w;
        }
        p.push(sp / sa);
        n.push(sn.try_normalize().unwrap_or(fine.n[a as usize]));
        area.push(sa);
    }
    let mut edges = Vec::with_capacity(fine.adj.len() / 2);
    for i in 0..fine.len() {
        for &j in fine.neighbours(i) {
            let (a, b) = (parent[i], parent[j as usize]);
            if a < b {
                edges.push((a, b));
            }
        }
    }
    let (start, adj) = Level::rows(groups.len(), &edges);
    (Level { p, n, area, start, adj, parent: Vec::new() }, parent)
}

#[cfg(test)]
pub(super) mod tests {
    use super::*;
    use crate::mesh::shapes::icosphere;

    /// A fixed pseudo-random sequence in [-0.5, 0.5) from `seed` (a 64-bit LCG), for the sweeps'
    /// tests' inputs.
    pub(in crate::mesh::quad::field) fn pseudo_random(seed: u64) -> impl FnMut() -> f64 {
        let mut state = seed;
        move || {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        }
    }

    /// Asserts that `a` and `b` hold the same vectors bit for bit (the sweeps' tests: side by
    /// side against one vertex at a time).
    pub(in crate::mesh::quad::field) fn assert_same_bits(a: &[DVec3], b: &[DVec3]) {
        assert_eq!(a.len(), b.len());
        for (i, (x, y)) in a.iter().zip(b).enumerate() {
            assert_eq!(x.to_array().map(f64::to_bits), y.to_array().map(f64::to_bits), "vertex {i}");
        }
    }

    /// Level 0 of an icosphere (642 vertices, normals outward, unit areas), for the sweeps' tests.
    pub(in crate::mesh::quad::field) fn sphere_level() -> Level {
        let mesh = icosphere(3, 10.0);
        let count = mesh.points.len();
        let (start, adj) = Level::triangle_rows(count, &mesh.faces);
        let p: Vec<DVec3> = mesh.points.iter().map(|p| p.as_dvec3()).collect();
        let n = p.iter().map(|v| v.normalize()).collect();
        Level { p, n, area: vec![1.0; count], start, adj, parent: Vec::new() }
    }

    /// Checks `independent_groups::<K>` on `level`: each vertex in one group, no two members
    /// neighbours, every lower-numbered neighbour of a member in an earlier group.
    fn check_groups<const K: usize>(level: &Level, window: usize) -> usize {
        let groups = level.independent_groups::<K>(window);
        let mut group_of = vec![usize::MAX; level.len()];
        for (g, group) in groups.iter().enumerate() {
            assert_ne!(group[0], u32::MAX, "a group has a first member");
            for &v in group.iter().filter(|&&v| v != u32::MAX) {
                assert_eq!(group_of[v as usize], usize::MAX, "vertex {v} in two groups");
                group_of[v as usize] = g;
            }
        }
        assert!(group_of.iter().all(|&g| g != usize::MAX), "every vertex is in a group");
        for v in 0..level.len() {
            for &u in level.neighbours(v) {
                assert_ne!(group_of[u as usize], group_of[v], "neighbours {u} and {v} in one group");
                if (u as usize) < v {
                    assert!(group_of[u as usize] < group_of[v], "{u} is updated before {v}");
                }
            }
        }
        groups.len()
    }

    #[test]
    fn independent_groups_keep_the_vertex_order_of_every_edge() {
        let levels = build(sphere_level());
        assert!(levels.len() > 3, "{}", levels.len());
        for level in &levels {
            assert_eq!(check_groups::<1>(level, 32), level.len(), "one at a time is the vertex order");
            check_groups::<2>(level, 32);
            check_groups::<4>(level, 32);
        }
        // On the sphere's 642 vertices most groups are full.
        assert!(check_groups::<2>(&levels[0], 32) < 642 * 6 / 10);
    }
}
