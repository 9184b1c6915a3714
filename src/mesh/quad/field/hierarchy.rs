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

    /// Builds compressed rows from a list of undirected edges `(a, b)`, `a != b` (duplicates allowed).
    pub fn rows(count: usize, edges: &[(u32, u32)]) -> (Vec<u32>, Vec<u32>) {
        let mut lists: Vec<Vec<u32>> = vec![Vec::new(); count];
        for &(a, b) in edges {
            lists[a as usize].push(b);
            lists[b as usize].push(a);
        }
        let mut start = Vec::with_capacity(count + 1);
        let mut adj = Vec::with_capacity(edges.len() * 2);
        start.push(0u32);
        for mut l in lists {
            l.sort_unstable();
            l.dedup();
            adj.extend_from_slice(&l);
            start.push(adj.len() as u32);
        }
        (start, adj)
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
    pairs.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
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
