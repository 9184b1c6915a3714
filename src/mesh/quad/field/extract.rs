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
//!    clockwise of the one we came by, so faces run counter-clockwise about the normals). Each
//!    walk is followed to its end and cut into simple loops where it comes back to a vertex (a
//!    bridge or a pinch). Loops of 3 to [`MAX_FACE`] sides that wind the right way are faces;
//!    longer ones up to [`MAX_FILL`] that do not run along the input's border are split into
//!    faces by short inner diagonals; the outer rim of an open surface winds the other way and
//!    the rim around a hole of the input runs along its border: neither is a face. The border
//!    loops left that are no border of the input (folds, loops no diagonal splits) are filled
//!    ([`holes`]).
//! 4. Fewer singular vertices: a vertex between only two faces is taken out of both, pairs of
//!    triangles become quads, and hexagons (or a triangle with a pentagon, or two triangles with
//!    the quad between them) become two quads where that lowers the count.
//! 5. The polygons, extracted at twice the target spacing, are split into quads through their
//!    edge midpoints and centre (as Instant Meshes' pure-quad mode does): every face of `k`
//!    sides becomes `k` quads, so the result is all quads at the target spacing. On an open
//!    surface the quads' rim is then brought out onto the input's border ([`snap`]).
//!
//! [`snap`]: super::snap

use super::flow::Offsets;
use super::hierarchy::Level;
use super::holes;
use super::orientation::any_tangent;
use super::snap::Surface;
use crate::mesh::quad::{REGULAR_MAX_ANGLE_DEG, REGULAR_MIN_ANGLE_DEG};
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
    /// Traced loops left out (after cutting walks at repeated vertices).
    pub loops_dropped: usize,
    /// The loops left out by why ([`Dropped`]: degenerate, winding, rim, long).
    pub dropped: [usize; 4],
    /// Loops longer than [`MAX_FACE`] split by diagonals into faces.
    pub long_loops_split: usize,
    /// Vertices between only two faces (valence 2) taken out of both.
    pub doublets: usize,
    /// Hexagons (traced, or merged from a triangle with a pentagon or two triangles with the
    /// quad between them) split into two quads where that leaves fewer singular vertices.
    pub hexagon_splits: usize,
    /// Quad vertices moved onto the input's border.
    pub rim_vertices: usize,
    /// For each output vertex, whether it is a border vertex of the quads lying on the input's
    /// border (within a hundredth of a lattice cell): [`fit`](super::fit) holds these, so
    /// the rim stays on the rim.
    pub on_rim: Vec<bool>,
    /// Border loops of the traced faces that are no border of the input, filled ([`holes`]).
    pub holes: holes::Filled,
    /// Pairs of traced triangles sharing an edge that were merged into one quad.
    pub triangle_pairs: usize,
}

/// Extracts the quads from the solved fields on level 0 of `mesh` (`o` lattice points nearest
/// each vertex, `s` the lattice spacing: twice the output's) and the whole lattice offsets of
/// its edges ([`lattice_offsets`](super::flow::lattice_offsets)).
///
/// `surface` is the triangle mesh indexed ([`Surface::new`], cells of half a lattice spacing;
/// the fit after this reuses it).
pub fn extract(surface: &Surface, level: &Level, o: &[DVec3], offsets: &Offsets, s: f64) -> Extracted {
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
    let mut pos: Vec<DVec3> = sums.iter().map(|e| e.0 / e.2).collect();
    let mut nrm: Vec<DVec3> = sums.iter().map(|e| e.1.try_normalize().unwrap_or(DVec3::Z)).collect();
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
    // 3. Trace faces: every orbit of the directed edges, cut into simple loops at repeated vertices.
    let mut used: Vec<Vec<bool>> = adj.iter().map(|l| vec![false; l.len()]).collect();
    let mut out = Extracted::default();
    let mut faces: Vec<Vec<u32>> = Vec::new();
    for start in 0..adj.len() {
        for k in 0..adj[start].len() {
            if used[start][k] {
                continue;
            }
            let mut orbit = Vec::new();
            let (mut u, mut slot) = (start, k);
            loop {
                used[u][slot] = true;
                orbit.push(u as u32);
                let v = adj[u][slot] as usize;
                let back = adj[v].iter().position(|&x| x as usize == u).expect("edges are symmetric");
                let next = (back + adj[v].len() - 1) % adj[v].len();
                if used[v][next] {
                    break;
                }
                (u, slot) = (v, next);
            }
            for face in simple_loops(orbit) {
                match keep_loop(face, &pos, &nrm, surface, s) {
                    Kept::Faces(pieces) => {
                        if pieces.len() > 1 {
                            out.long_loops_split += 1;
                        }
                        for face in pieces {
                            out.polygons[face.len() - 3] += 1;
                            faces.push(face);
                        }
                    }
                    Kept::Dropped(why) => {
                        out.loops_dropped += 1;
                        out.dropped[why as usize] += 1;
                    }
                }
            }
        }
    }
    // The border loops left that are no border of the input, filled.
    out.holes = holes::fill(&mut faces, &mut pos, &mut nrm, surface, s);
    // 4. Fewer singular vertices.
    out.doublets = remove_doublets(&mut faces);
    out.triangle_pairs = merge_triangle_pairs(&mut faces, &pos);
    out.hexagon_splits = split_hexagons(&mut faces, &pos, s);
    // 5. Split into quads, the rim out to the input's rim.
    let (mut mesh_out, normals) = split(&faces, &pos, &nrm);
    (out.rim_vertices, out.on_rim) = snap_rim(&mut mesh_out, &normals, surface, s);
    out.mesh = mesh_out;
    out
}

/// Why a traced loop was left out (index into [`Extracted::dropped`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dropped {
    /// Fewer than 3 distinct vertices (a doubled edge).
    Degenerate = 0,
    /// It runs clockwise about the normals: the outer rim of an open surface, or a fold.
    Winding = 1,
    /// It runs along the input's border: the rim around a hole of the input.
    Rim = 2,
    /// Longer than [`MAX_FILL`] or no inner diagonal splits it.
    Long = 3,
}

/// What becomes of a traced loop.
enum Kept {
    Faces(Vec<Vec<u32>>),
    Dropped(Dropped),
}

/// How far, in lattice cells, a border vertex of the quads may move to reach the input's border.
pub const RIM_REACH: f64 = 1.5;

/// Longest loop that is split into faces by diagonals (longer ones are holes of the input).
pub const MAX_FILL: usize = 48;

/// Cuts a closed walk into simple loops where it comes back to a vertex it has visited (a walk
/// around a face with a bridge or a pinch: each piece is a face of its own; pieces of two
/// vertices are the bridges).
pub(super) fn simple_loops(walk: Vec<u32>) -> Vec<Vec<u32>> {
    let mut out = Vec::new();
    let mut stack: Vec<u32> = Vec::with_capacity(walk.len());
    let mut at: HashMap<u32, usize> = HashMap::new();
    for v in walk {
        if let Some(&i) = at.get(&v) {
            let piece: Vec<u32> = stack.drain(i..).collect();
            for x in &piece {
                at.remove(x);
            }
            out.push(piece);
        }
        at.insert(v, stack.len());
        stack.push(v);
    }
    out.push(stack);
    out
}

/// Keeps a simple loop as faces of 3 to [`MAX_FACE`] sides (a longer one that is no rim of the
/// input split by short inner diagonals), or says why it is left out.
fn keep_loop(face: Vec<u32>, pos: &[DVec3], nrm: &[DVec3], surface: &Surface, s: f64) -> Kept {
    if face.len() < 3 {
        return Kept::Dropped(Dropped::Degenerate);
    }
    if !winds_with_normals(&face, pos, nrm) {
        return Kept::Dropped(Dropped::Winding);
    }
    if face.len() <= MAX_FACE {
        return Kept::Faces(vec![face]);
    }
    if face.len() > MAX_FILL {
        return Kept::Dropped(Dropped::Long);
    }
    // Along the input's border (a lattice cell inside it at most): the rim of a hole of the input.
    let near_rim = face.iter().filter(|&&v| surface.nearest_border(pos[v as usize], 1.5 * s).is_some()).count();
    if 2 * near_rim >= face.len() {
        return Kept::Dropped(Dropped::Rim);
    }
    let mut pieces = Vec::new();
    if split_by_diagonals(&face, pos, nrm, s, &mut pieces) {
        Kept::Faces(pieces)
    } else {
        Kept::Dropped(Dropped::Long)
    }
}

/// Splits a simple polygon into pieces of at most [`MAX_FACE`] sides by inner diagonals, the
/// shortest first with a preference for even pieces (an odd piece becomes a singular vertex
/// after the midpoint split). False when some piece has no inner diagonal (the polygon, laid on
/// its mean plane, overlaps itself).
pub(super) fn split_by_diagonals(face: &[u32], pos: &[DVec3], nrm: &[DVec3], s: f64, out: &mut Vec<Vec<u32>>) -> bool {
    let k = face.len();
    if k <= MAX_FACE {
        out.push(face.to_vec());
        return true;
    }
    let p: Vec<DVec3> = face.iter().map(|&v| pos[v as usize]).collect();
    let c = p.iter().copied().sum::<DVec3>() / k as f64;
    let mut n = DVec3::ZERO;
    for i in 0..k {
        n += (p[i] - c).cross(p[(i + 1) % k] - c);
    }
    let n =
        n.try_normalize().unwrap_or_else(|| face.iter().map(|&v| nrm[v as usize]).sum::<DVec3>().normalize_or_zero());
    let b1 = any_tangent(n);
    let b2 = n.cross(b1);
    let flat: Vec<(f64, f64)> = p.iter().map(|&x| ((x - c).dot(b1), (x - c).dot(b2))).collect();
    let mut best: Option<(f64, usize, usize)> = None;
    for i in 0..k {
        for j in i + 2..k {
            let (a, b) = (j - i + 1, k - (j - i) + 1);
            if b < 3 {
                continue;
            }
            if !inner_diagonal(&flat, i, j) {
                continue;
            }
            // Both pieces keep some area (no diagonal along a straight run of sides).
            let piece_area = |idx: &mut dyn Iterator<Item = usize>| {
                let pts: Vec<(f64, f64)> = idx.map(|m| flat[m]).collect();
                signed_area(&pts)
            };
            let min_area = 0.05 * s * s;
            if piece_area(&mut (i..=j)) < min_area || piece_area(&mut (j..k).chain(0..=i)) < min_area {
                continue;
            }
            let cost = p[i].distance(p[j]) / s + 0.5 * ((a % 2) + (b % 2)) as f64;
            if best.is_none_or(|(c0, _, _)| cost < c0) {
                best = Some((cost, i, j));
            }
        }
    }
    let Some((_, i, j)) = best else { return false };
    let first: Vec<u32> = face[i..=j].to_vec();
    let second: Vec<u32> = face[j..].iter().chain(&face[..=i]).copied().collect();
    split_by_diagonals(&first, pos, nrm, s, out) && split_by_diagonals(&second, pos, nrm, s, out)
}

/// The signed area of a flat polygon (positive counter-clockwise).
fn signed_area(p: &[(f64, f64)]) -> f64 {
    let k = p.len();
    0.5 * (0..k).map(|i| p[i].0 * p[(i + 1) % k].1 - p[(i + 1) % k].0 * p[i].1).sum::<f64>()
}

/// Whether the segment between corners `i` and `j` of the flat polygon runs inside it: it
/// crosses no side that does not end at `i` or `j`, and its midpoint is inside.
fn inner_diagonal(flat: &[(f64, f64)], i: usize, j: usize) -> bool {
    let k = flat.len();
    let (a, b) = (flat[i], flat[j]);
    let cross = |o: (f64, f64), p: (f64, f64), q: (f64, f64)| (p.0 - o.0) * (q.1 - o.1) - (p.1 - o.1) * (q.0 - o.0);
    for e in 0..k {
        let f = (e + 1) % k;
        if e == i || e == j || f == i || f == j {
            continue;
        }
        let (c, d) = (flat[e], flat[f]);
        let (d1, d2) = (cross(a, b, c), cross(a, b, d));
        let (d3, d4) = (cross(c, d, a), cross(c, d, b));
        if d1 * d2 <= 0.0 && d3 * d4 <= 0.0 {
            return false;
        }
    }
    let m = ((a.0 + b.0) * 0.5, (a.1 + b.1) * 0.5);
    let mut inside = false;
    for e in 0..k {
        let (c, d) = (flat[e], flat[(e + 1) % k]);
        if (c.1 > m.1) != (d.1 > m.1) && m.0 < c.0 + (m.1 - c.1) / (d.1 - c.1) * (d.0 - c.0) {
            inside = !inside;
        }
    }
    inside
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
            if d == a {
                // (Two triangles back to back: no quad.)
                continue;
            }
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

/// The vertices of `faces` by how many distinct neighbours they have along the faces' sides
/// (inside the surface, the faces around them: their valence after the split).
fn degrees(faces: &[Vec<u32>], count: usize) -> Vec<i32> {
    let mut edges: Vec<(u32, u32)> = faces
        .iter()
        .flat_map(|f| (0..f.len()).map(move |k| (f[k].min(f[(k + 1) % f.len()]), f[k].max(f[(k + 1) % f.len()]))))
        .collect();
    edges.sort_unstable();
    edges.dedup();
    let mut deg = vec![0i32; count];
    for (a, b) in edges {
        deg[a as usize] += 1;
        deg[b as usize] += 1;
    }
    deg
}

/// Takes each vertex that lies between exactly two faces and has only two neighbours (a doublet:
/// valence 2 after the split, two faces bent around one corner) out of both faces, when both keep
/// three sides or more. Returns how many.
fn remove_doublets(faces: &mut [Vec<u32>]) -> usize {
    let count = faces.iter().flatten().map(|&v| v as usize + 1).max().unwrap_or(0);
    let deg = degrees(faces, count);
    let mut around: Vec<Vec<usize>> = vec![Vec::new(); count];
    for (f, face) in faces.iter().enumerate() {
        for &v in face {
            if deg[v as usize] == 2 {
                around[v as usize].push(f);
            }
        }
    }
    let mut removed = 0;
    for (v, list) in around.iter().enumerate() {
        if list.len() != 2 || list.iter().any(|&f| faces[f].len() < 4) {
            continue;
        }
        for &f in list {
            faces[f].retain(|&x| x as usize != v);
        }
        removed += 1;
    }
    removed
}

/// Whether a side count leaves a singular centre after the split (all but quads).
fn odd_centre(sides: usize) -> i32 {
    i32::from(sides != 4)
}

/// Splits hexagons into two quads across a short inner diagonal where that lowers the count of
/// singular vertices (the hexagon's centre goes, the diagonal's ends gain a neighbour); merges a
/// triangle with a neighbouring pentagon, or two triangles with the quad between them, into such
/// a hexagon first when the two quads leave fewer singular vertices than the faces did. Returns
/// the hexagons split.
fn split_hexagons(faces: &mut Vec<Vec<u32>>, pos: &[DVec3], s: f64) -> usize {
    let count = pos.len();
    let mut deg = degrees(faces, count);
    let mut by_edge: HashMap<(u32, u32), usize> = HashMap::new();
    for (f, face) in faces.iter().enumerate() {
        for k in 0..face.len() {
            by_edge.insert((face[k], face[(k + 1) % face.len()]), f);
        }
    }
    let singular = |d: i32| i32::from(d != 4);
    // The best diagonal of a hexagon, its ends' degrees given: (change in singular vertices, i).
    let best_diagonal = |h: &[u32], deg: &dyn Fn(u32) -> i32| -> Option<(i32, usize)> {
        let flat = flat_polygon(h, pos);
        (0..3)
            .filter(|&i| {
                let at = |k: usize| pos[h[(i + k) % 6] as usize];
                at(0).distance(at(3)) <= 1.6 * s
                    && inner_diagonal(&flat, i, i + 3)
                    && is_regular([at(0), at(1), at(2), at(3)])
                    && is_regular([at(3), at(4), at(5), at(0)])
            })
            .map(|i| {
                let (a, b) = (deg(h[i]), deg(h[i + 3]));
                (singular(a + 1) - singular(a) + singular(b + 1) - singular(b), i)
            })
            .min()
    };
    let mut gone = vec![false; faces.len()];
    let mut added: Vec<Vec<u32>> = Vec::new();
    let mut splits = 0;
    for f in 0..faces.len() {
        if gone[f] {
            continue;
        }
        let face = faces[f].clone();
        // Candidates: hexagons and what they replace.
        let mut candidates: Vec<Merge> = Vec::new();
        if face.len() == 6 {
            candidates.push((face.clone(), vec![f], Vec::new()));
        } else if face.len() == 3 {
            for k in 0..3 {
                let (a, b) = (face[k], face[(k + 1) % 3]);
                let Some(&g) = by_edge.get(&(b, a)) else { continue };
                // (Quads split off earlier are not merged again.)
                if g >= faces.len() || gone[g] || g == f {
                    continue;
                }
                match faces[g].len() {
                    5 => {
                        if let Some(h) = merge_across(&face, &faces[g], a, b) {
                            candidates.push((h, vec![f, g], vec![(a, b)]));
                        }
                    }
                    4 => {
                        // The quad's side opposite (b, a), and the triangle beyond it.
                        let qd = &faces[g];
                        let i = qd.iter().position(|&x| x == b).expect("the shared side");
                        let (c, d) = (qd[(i + 2) % 4], qd[(i + 3) % 4]);
                        let Some(&t2) = by_edge.get(&(d, c)) else { continue };
                        if t2 >= faces.len() || gone[t2] || t2 == f || t2 == g || faces[t2].len() != 3 {
                            continue;
                        }
                        let Some(m) = merge_across(&face, qd, a, b) else { continue };
                        if let Some(h) = merge_across(&m, &faces[t2], c, d) {
                            candidates.push((h, vec![f, g, t2], vec![(a, b), (c, d)]));
                        }
                    }
                    _ => {}
                }
            }
        }
        let mut best: Option<(i32, usize, Merge)> = None;
        for (h, replaced, removed) in candidates {
            if h.len() != 6 {
                continue;
            }
            // Degrees once the shared sides are gone.
            let mut lost: HashMap<u32, i32> = HashMap::new();
            for &(a, b) in &removed {
                *lost.entry(a).or_insert(0) += 1;
                *lost.entry(b).or_insert(0) += 1;
            }
            let d_after = |v: u32| deg[v as usize] - lost.get(&v).copied().unwrap_or(0);
            let Some((diag, i)) = best_diagonal(&h, &d_after) else { continue };
            let mut change = diag - replaced.iter().map(|&g| odd_centre(faces[g].len())).sum::<i32>();
            for (&v, &l) in &lost {
                change += singular(deg[v as usize] - l) - singular(deg[v as usize]);
            }
            if change < 0 && best.as_ref().is_none_or(|b| change < b.0) {
                best = Some((change, i, (h, replaced, removed)));
            }
        }
        let Some((_, i, (h, replaced, removed))) = best else { continue };
        for &g in &replaced {
            gone[g] = true;
        }
        for (a, b) in removed {
            deg[a as usize] -= 1;
            deg[b as usize] -= 1;
            by_edge.remove(&(a, b));
            by_edge.remove(&(b, a));
        }
        deg[h[i] as usize] += 1;
        deg[h[i + 3] as usize] += 1;
        let id = faces.len() + added.len();
        let q1: Vec<u32> = h[i..=i + 3].to_vec();
        let q2: Vec<u32> = h[i + 3..].iter().chain(&h[..=i]).copied().collect();
        for (n, q) in [q1, q2].into_iter().enumerate() {
            for k in 0..4 {
                by_edge.insert((q[k], q[(k + 1) % 4]), id + n);
            }
            added.push(q);
        }
        gone.extend([false, false]);
        splits += 1;
    }
    let mut kept: Vec<Vec<u32>> = faces.drain(..).chain(added).zip(gone).filter(|(_, g)| !g).map(|(f, _)| f).collect();
    std::mem::swap(faces, &mut kept);
    splits
}

/// A hexagon to split, the faces it replaces and the sides between them that go.
type Merge = (Vec<u32>, Vec<usize>, Vec<(u32, u32)>);

/// `f` and `g` joined across their shared side (`f` runs a→b, `g` b→a): `None` when they share
/// another vertex too.
fn merge_across(f: &[u32], g: &[u32], a: u32, b: u32) -> Option<Vec<u32>> {
    let (i, j) = (f.iter().position(|&x| x == b)?, g.iter().position(|&x| x == a)?);
    let (n, m) = (f.len(), g.len());
    if f[(i + n - 1) % n] != a || g[(j + m - 1) % m] != b {
        return None;
    }
    // f from b round to a, then g after a up to (not including) b.
    let mut out: Vec<u32> = (0..n).map(|k| f[(i + k) % n]).collect();
    out.extend((1..m - 1).map(|k| g[(j + k) % m]));
    let mut sorted = out.clone();
    sorted.sort_unstable();
    sorted.dedup();
    (sorted.len() == out.len()).then_some(out)
}

/// The polygon laid flat on its mean plane (Newell's normal).
fn flat_polygon(face: &[u32], pos: &[DVec3]) -> Vec<(f64, f64)> {
    let k = face.len();
    let p: Vec<DVec3> = face.iter().map(|&v| pos[v as usize]).collect();
    let c = p.iter().copied().sum::<DVec3>() / k as f64;
    let mut n = DVec3::ZERO;
    for i in 0..k {
        n += (p[i] - c).cross(p[(i + 1) % k] - c);
    }
    let n = n.try_normalize().unwrap_or(DVec3::Z);
    let b1 = any_tangent(n);
    let b2 = n.cross(b1);
    p.iter().map(|&x| ((x - c).dot(b1), (x - c).dot(b2))).collect()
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

/// Splits each polygon of `k` sides into `k` quads through its edge midpoints and centre; with
/// each output point's normal (its polygon corners' mean).
fn split(faces: &[Vec<u32>], pos: &[DVec3], nrm: &[DVec3]) -> (QuadMesh, Vec<DVec3>) {
    let mut index: Vec<u32> = vec![u32::MAX; pos.len()];
    let mut points: Vec<Vec3> = Vec::new();
    let mut normals: Vec<DVec3> = Vec::new();
    let mut corner = |v: u32, points: &mut Vec<Vec3>, normals: &mut Vec<DVec3>| -> u32 {
        if index[v as usize] == u32::MAX {
            index[v as usize] = points.len() as u32;
            points.push(pos[v as usize].as_vec3());
            normals.push(nrm[v as usize]);
        }
        index[v as usize]
    };
    let mut mids: HashMap<(u32, u32), u32> = HashMap::new();
    let mut quads = Vec::with_capacity(faces.len() * 4);
    for face in faces {
        let k = face.len();
        let ids: Vec<u32> = face.iter().map(|&v| corner(v, &mut points, &mut normals)).collect();
        let mut mid = |a: usize, b: usize, points: &mut Vec<Vec3>, normals: &mut Vec<DVec3>| -> u32 {
            let (x, y) = (face[a].min(face[b]), face[a].max(face[b]));
            *mids.entry((x, y)).or_insert_with(|| {
                points.push(((pos[x as usize] + pos[y as usize]) * 0.5).as_vec3());
                normals.push((nrm[x as usize] + nrm[y as usize]).normalize_or_zero());
                points.len() as u32 - 1
            })
        };
        let m: Vec<u32> = (0..k).map(|i| mid(i, (i + 1) % k, &mut points, &mut normals)).collect();
        let centre: DVec3 = face.iter().map(|&v| pos[v as usize]).sum::<DVec3>() / k as f64;
        points.push(centre.as_vec3());
        normals.push(face.iter().map(|&v| nrm[v as usize]).sum::<DVec3>().normalize_or_zero());
        let c = points.len() as u32 - 1;
        for i in 0..k {
            quads.push([ids[i], m[i], c, m[(i + k - 1) % k]]);
        }
    }
    (QuadMesh { points, quads }, normals)
}

/// Brings the quads' rim out to the input's border: each border vertex of the quads (on an
/// edge of one quad) within [`RIM_REACH`] lattice cells `s` of the input's border moves onto it, and the two
/// rows of vertices inside are evened out between (three passes of moving each to its
/// neighbours' mean in its tangent plane), then put back on the surface. Returns the vertices
/// moved onto the input's border (0 on a closed input) and which border vertices of the quads
/// lie on the input's border in the end ([`Extracted::on_rim`]).
fn snap_rim(mesh: &mut QuadMesh, normals: &[DVec3], surface: &Surface, s: f64) -> (usize, Vec<bool>) {
    let count = mesh.points.len();
    if !surface.is_open() {
        return (0, vec![false; count]);
    }
    let mut uses: HashMap<(u32, u32), u32> = HashMap::with_capacity(mesh.quads.len() * 4);
    for q in &mesh.quads {
        for k in 0..4 {
            let (a, b) = (q[k], q[(k + 1) % 4]);
            *uses.entry((a.min(b), a.max(b))).or_insert(0) += 1;
        }
    }
    let mut nbrs: Vec<Vec<u32>> = vec![Vec::new(); count];
    let mut border = vec![false; count];
    let mut edges: Vec<(&(u32, u32), &u32)> = uses.iter().collect();
    edges.sort_unstable();
    for (&(a, b), &k) in edges {
        nbrs[a as usize].push(b);
        nbrs[b as usize].push(a);
        if k == 1 {
            border[a as usize] = true;
            border[b as usize] = true;
        }
    }
    // Onto the input's border.
    let original = mesh.points.clone();
    let mut ring = vec![u8::MAX; count];
    for v in 0..count {
        if !border[v] {
            continue;
        }
        if let Some(x) = surface.nearest_border(mesh.points[v].as_dvec3(), RIM_REACH * s) {
            // (One on the border already, or within a twentieth of a cell of it, leaves its rows
            // as they are: a strip's chord midpoints move by the chord's sag only.)
            if x.distance(mesh.points[v].as_dvec3()) > 0.05 * s {
                ring[v] = 0;
            }
            mesh.points[v] = x.as_vec3();
        }
    }
    // The two rows inside.
    for r in 1..=2u8 {
        for v in 0..count {
            if ring[v] == r - 1 {
                for &w in &nbrs[v] {
                    let w = w as usize;
                    if ring[w] == u8::MAX && !border[w] {
                        ring[w] = r;
                    }
                }
            }
        }
    }
    let inner: Vec<usize> = (0..count).filter(|&v| ring[v] == 1 || ring[v] == 2).collect();
    for _ in 0..3 {
        for &v in &inner {
            let m = nbrs[v].iter().map(|&w| mesh.points[w as usize].as_dvec3()).sum::<DVec3>() / nbrs[v].len() as f64;
            let (p, n) = (mesh.points[v].as_dvec3(), normals[v]);
            let d = m - p;
            mesh.points[v] = (p + d - n * n.dot(d)).as_vec3();
        }
    }
    for &v in &inner {
        if let Some(x) = surface.nearest(mesh.points[v].as_dvec3(), normals[v], 0.5 * s) {
            mesh.points[v] = x.as_vec3();
        }
    }
    // Where a quad came out of shape (an angle beyond 45°–135°), its vertices go back.
    let moved: Vec<bool> = ring.iter().map(|&r| r <= 2).collect();
    let mut touched: Vec<usize> =
        (0..mesh.quads.len()).filter(|&f| mesh.quads[f].iter().any(|&v| moved[v as usize])).collect();
    loop {
        let mut reverted = false;
        for &f in &touched {
            let quad = mesh.quads[f];
            if quad.iter().all(|&v| mesh.points[v as usize] == original[v as usize]) {
                continue;
            }
            if !is_regular(quad.map(|v| mesh.points[v as usize].as_dvec3())) {
                for v in quad {
                    mesh.points[v as usize] = original[v as usize];
                }
                reverted = true;
            }
        }
        if !reverted {
            break;
        }
        touched.retain(|&f| mesh.quads[f].iter().any(|&v| mesh.points[v as usize] != original[v as usize]));
    }
    let moved = (0..count).filter(|&v| border[v] && mesh.points[v] != original[v]).count();
    let on_rim = (0..count)
        .map(|v| border[v] && surface.nearest_border(mesh.points[v].as_dvec3(), 0.01 * s).is_some())
        .collect();
    (moved, on_rim)
}

/// Whether the quad's angles all lie within 45°–135° (as `quad_quality` counts regular quads)
/// and no side is shorter than a tenth of the longest (a side of almost no length has an angle
/// of no meaning at either end: snapping two vertices onto one border point makes one).
pub(super) fn is_regular(p: [DVec3; 4]) -> bool {
    let (lo, hi) = (REGULAR_MIN_ANGLE_DEG.to_radians().cos(), REGULAR_MAX_ANGLE_DEG.to_radians().cos());
    let sides = [0, 1, 2, 3].map(|k| p[k].distance_squared(p[(k + 1) % 4]));
    if sides.iter().copied().fold(f64::INFINITY, f64::min) < 0.01 * sides.iter().copied().fold(0.0, f64::max) {
        return false;
    }
    (0..4).all(|k| {
        let (a, b) = (p[(k + 3) % 4] - p[k], p[(k + 1) % 4] - p[k]);
        let denom = a.length() * b.length();
        let cos = if denom > 0.0 { a.dot(b) / denom } else { 1.0 };
        cos <= lo && cos >= hi
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::shapes::grid;
    use crate::mesh::Mesh;

    /// Level 0 of `mesh` as the field solver builds it, with the normal +Z.
    fn flat_level(mesh: &Mesh) -> Level {
        let count = mesh.points.len();
        let (start, adj) = Level::triangle_rows(count, &mesh.faces);
        Level {
            p: mesh.points.iter().map(|p| p.as_dvec3()).collect(),
            n: vec![DVec3::Z; count],
            area: vec![1.0; count],
            start,
            adj,
            parent: Vec::new(),
        }
    }

    fn quad_area(mesh: &QuadMesh) -> f64 {
        mesh.quads
            .iter()
            .map(|q| {
                let p = q.map(|v| mesh.points[v as usize].as_dvec3());
                0.5 * ((p[1] - p[0]).cross(p[2] - p[0]).length() + (p[2] - p[0]).cross(p[3] - p[0]).length())
            })
            .sum()
    }

    #[test]
    fn a_long_loop_is_split_into_quads() {
        // An 8 × 8 mm grid whose vertices sit on their own lattice points (spacing 1 mm), but for
        // the one at (4, 4): its lattice point is far off, so it has no output edge and the
        // corners of the four cells around it bound one loop of eight sides (away from the rim).
        let mesh = grid(8, 8, 1.0);
        let level = flat_level(&mesh);
        let q = vec![DVec3::X; level.len()];
        let mut o = level.p.clone();
        let centre = 4 * 9 + 4;
        o[centre] += DVec3::new(5.3, 5.3, 0.0);
        // The offsets as rounded from the lattice (the flow step would only move the far one).
        let (offsets, _) = super::super::flow::lattice_offsets(&mesh.faces, &level, &q, &mut o, 1.0, false);
        let out = extract(&Surface::new(&mesh, 0.5), &level, &o, &offsets, 1.0);
        assert_eq!(out.long_loops_split, 1, "{out:?}");
        assert_eq!(out.dropped[Dropped::Long as usize], 0, "{out:?}");
        // All of the 64 mm² is covered (dropping the loop left 60 mm²), each quad inside the grid
        // with positive area.
        let area = quad_area(&out.mesh);
        assert!((area - 64.0).abs() < 1e-4, "quad area {area}");
        for quad in &out.mesh.quads {
            let p = quad.map(|v| out.mesh.points[v as usize].as_dvec3());
            let normal = (p[2] - p[0]).cross(p[3] - p[1]);
            assert!(normal.z > 1e-6, "quad {quad:?} flipped or flat: {p:?}");
            assert!(p.iter().all(|x| x.x >= -1e-9 && x.x <= 8.0 + 1e-9 && x.y >= -1e-9 && x.y <= 8.0 + 1e-9));
        }
    }

    #[test]
    fn walks_are_cut_at_repeated_vertices() {
        // Round a face with a bridge 2–5 to another face: 1 2 [5 6 7 5] 2 3 4.
        let pieces = simple_loops(vec![1, 2, 5, 6, 7, 5, 2, 3, 4]);
        assert_eq!(pieces, vec![vec![5, 6, 7], vec![2, 5], vec![1, 2, 3, 4]]);
    }

    #[test]
    fn diagonals_split_a_ring_into_pieces_of_its_area() {
        // The rim of a 3 × 3 block of unit cells with its middle taken out: a ring of eight corners.
        let ring: [(f64, f64); 8] = [(0., 0.), (1., 0.), (2., 0.), (2., 1.), (2., 2.), (1., 2.), (0., 2.), (0., 1.)];
        let pos: Vec<DVec3> = ring.iter().map(|&(x, y)| DVec3::new(x, y, 0.0)).collect();
        let nrm = vec![DVec3::Z; 8];
        let face: Vec<u32> = (0..8).collect();
        let mut pieces = Vec::new();
        assert!(split_by_diagonals(&face, &pos, &nrm, 1.0, &mut pieces));
        assert!(pieces.len() >= 2 && pieces.iter().all(|p| (3..=MAX_FACE).contains(&p.len())), "{pieces:?}");
        let mut total = 0.0;
        for piece in &pieces {
            let flat: Vec<(f64, f64)> = piece.iter().map(|&v| (pos[v as usize].x, pos[v as usize].y)).collect();
            let a = signed_area(&flat);
            assert!(a > 0.0, "{piece:?} has area {a}");
            total += a;
        }
        assert!((total - 4.0).abs() < 1e-9, "{total}");
    }
}
