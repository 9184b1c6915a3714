//! Integer lattice offsets and their consistency (the idea of QuadriFlow, Huang, Zhou, Nießner,
//! Shewchuk, Guibas 2018, written for this project with a greedy pairing instead of its
//! min-cost flow).
//!
//! The position field gives each mesh edge `(i, j)` a whole number of lattice steps from `i`'s
//! lattice point to `j`'s, in the edge's frame (what extraction rounds). Around a triangle where
//! the orientation field comes back to itself those steps must sum to zero; where they do not
//! (a "position curl") the lattice has a defect there, which extraction turns into a pair of
//! singular vertices (a valence 3 and a 5, or a triangle and a pentagon) that the orientation
//! field does not ask for. Instant Meshes leaves them (39–57 singular vertices on a sphere whose
//! field has 8 singularities). This module:
//!
//! 1. [`measure`]: each edge's real and rounded offset, its quarter-turn matching and frame;
//! 2. [`face_edges`] and [`curl`]: each triangle's offset sum, carried into one frame;
//! 3. [`cancel`]: removes the curls one unit at a time, moving each unit along the cheapest path
//!    of triangles (Dijkstra on the dual graph, the unit's direction carried along) to a
//!    triangle holding the opposite unit, to an orientation singularity whose own sum stays
//!    within `SINK_GAP` of its real (unrounded) sum (a quarter-turn singularity takes a small
//!    whole translation: it moves the rotation's centre by a lattice point or half a cell; this
//!    costs `SINK_COST` more, so pairs go first) or out
//!    through the border. Each crossed edge's offset changes by the unit, costing the squared
//!    distance it adds to the real offset; no edge may exceed one step along either direction
//!    (QuadriFlow's capacities) and no triangle passed through may turn over;
//! 4. [`solve_positions`]: lattice points re-solved by least squares so that edges' point
//!    differences match their (now fixed) whole offsets, so vertices with offset 0 meet and
//!    quads may stretch, before extraction classifies the edges from the fixed offsets.
//!
//! Measured (tests/field_shapes.rs, with the hierarchy's pairing and the extraction of the
//! combined tree): the test sphere's 21–27 defect triangles cancel and it keeps 8–12 singular
//! vertices over seeds 1–6 (45 rounded), closed; the test torus (whose orientation field has no
//! singular triangle now) keeps none at all, closed (55–65 rounded).
//! Without a partner or a sink within reach a unit stays, and the extraction opens a hole there.

use super::hierarchy::Level;
use super::orientation::{match_index, rotate, tangent};
use glam::DVec3;
use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// Each edge of the vertex graph with its lattice offset. Plain arrays, one entry per edge.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Offsets {
    /// Edges `[i, j]` with `i < j`, in the vertex graph's row order.
    pub edges: Vec<[u32; 2]>,
    /// Quarter turns `r` about `n_j` that bring `q_j` nearest `q_i`.
    pub turns: Vec<u8>,
    /// The edge's frame `[q, n × q]`: `q_i` averaged with `q_j` turned by `turns`.
    pub frame: Vec<[DVec3; 2]>,
    /// `(o_j − o_i) / s` in the edge's frame (lattice steps, real).
    pub real: Vec<[f64; 2]>,
    /// Whole lattice steps in the edge's frame: `real` rounded, then made consistent by [`cancel`].
    pub offset: Vec<[i32; 2]>,
}

impl Offsets {
    /// Edge count.
    pub fn len(&self) -> usize {
        self.edges.len()
    }

    /// Whether there are no edges.
    pub fn is_empty(&self) -> bool {
        self.edges.is_empty()
    }
}

/// Figures of [`lattice_offsets`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FlowStats {
    /// Triangles (not orientation singularities) whose offsets do not sum to zero, before.
    pub defects_before: usize,
    /// The same after [`cancel`] (units it found no partner for).
    pub defects_after: usize,
    /// Edges whose offset changed.
    pub changed_edges: usize,
}

/// `v` turned `k` quarter turns counter-clockwise in lattice steps (`(x, y)` → `(−y, x)`).
pub fn turn(v: [i32; 2], k: u8) -> [i32; 2] {
    match k % 4 {
        0 => v,
        1 => [-v[1], v[0]],
        2 => [-v[0], -v[1]],
        _ => [v[1], -v[0]],
    }
}

/// The unit lattice step of direction `d` (0..4: +x, +y, −x, −y).
fn unit(d: u8) -> [i32; 2] {
    turn([1, 0], d)
}

/// The direction index of a unit lattice step.
fn unit_index(v: [i32; 2]) -> u8 {
    match v {
        [1, 0] => 0,
        [0, 1] => 1,
        [-1, 0] => 2,
        _ => 3,
    }
}

/// Each edge's matching, frame and offsets from the solved fields on level 0 (`q` orientations,
/// `o` lattice points, `s` lattice spacing), the offsets rounded (as extraction always did).
pub fn measure(level: &Level, q: &[DVec3], o: &[DVec3], s: f64) -> Offsets {
    let mut out = Offsets::default();
    for i in 0..level.len() {
        for &j in level.neighbours(i) {
            let j = j as usize;
            if j <= i {
                continue;
            }
            let r = match_index(q[i], q[j], level.n[j]);
            let qj = rotate(q[j], level.n[j], r);
            let n = (level.n[i] + level.n[j]).try_normalize().unwrap_or(level.n[i]);
            let qm = tangent(q[i] + qj, n).or_else(|| tangent(q[i], n)).unwrap_or(q[i]);
            let tm = n.cross(qm);
            let d = o[j] - o[i];
            let real = [d.dot(qm) / s, d.dot(tm) / s];
            out.edges.push([i as u32, j as u32]);
            out.turns.push(r);
            out.frame.push([qm, tm]);
            out.real.push(real);
            out.offset.push([real[0].round() as i32, real[1].round() as i32]);
        }
    }
    out
}

/// A triangle's three edges as they enter its offset sum: edge `edge[k]` adds
/// `sign[k] · turn(offset, turn[k])` (the offset carried into the frame of the triangle's first
/// corner).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FaceEdges {
    /// Edge indices into [`Offsets`].
    pub edge: [u32; 3],
    /// +1 when the triangle runs along the edge from `i` to `j`, −1 the other way.
    pub sign: [i8; 3],
    /// Quarter turns from the edge's frame into the triangle's.
    pub turn: [u8; 3],
    /// The orientation field turns around this triangle (its offsets need not sum to zero).
    pub singular: bool,
}

/// The [`FaceEdges`] of each triangle (`None` for a triangle with a repeated corner or an edge
/// missing from `offsets`).
pub fn face_edges(faces: &[[u32; 3]], offsets: &Offsets) -> Vec<Option<FaceEdges>> {
    // The edges are sorted (by `i`, then `j`): each vertex's run of edges `(i, ·)` starts at
    // `row[i]`, and an edge is found by a binary search within its run.
    let count = offsets.edges.iter().map(|e| e[0] as usize + 1).max().unwrap_or(0);
    let mut row = vec![0u32; count + 1];
    for e in &offsets.edges {
        row[e[0] as usize + 1] += 1;
    }
    for i in 0..count {
        row[i + 1] += row[i];
    }
    let find = |a: u32, b: u32| -> Option<u32> {
        let (lo, hi) = (*row.get(a as usize)? as usize, *row.get(a as usize + 1)? as usize);
        offsets.edges[lo..hi].binary_search_by_key(&b, |e| e[1]).ok().map(|k| (lo + k) as u32)
    };
    faces
        .iter()
        .map(|f| {
            let mut out = FaceEdges { edge: [0; 3], sign: [1; 3], turn: [0; 3], singular: false };
            // Quarter turns from the current corner's frame into the first corner's.
            let mut k: u8 = 0;
            for c in 0..3 {
                let (a, b) = (f[c], f[(c + 1) % 3]);
                if a == b {
                    return None;
                }
                let e = find(a.min(b), a.max(b))?;
                let r = offsets.turns[e as usize];
                out.edge[c] = e;
                if a < b {
                    // Stored as (a, b): its offset is in a's frame; b's frame is a's turned by −r.
                    out.sign[c] = 1;
                    out.turn[c] = k;
                    k = (k + 4 - r) % 4;
                } else {
                    // Stored as (b, a): from a the step is minus the offset, in a's (j's) frame.
                    out.sign[c] = -1;
                    out.turn[c] = (k + r) % 4;
                    k = (k + r) % 4;
                }
            }
            out.singular = k != 0;
            Some(out)
        })
        .collect()
}

/// A triangle's offset sum in its first corner's frame (zero where the lattice is consistent).
pub fn curl(face: &FaceEdges, offset: &[[i32; 2]]) -> [i32; 2] {
    whole_sum(face, |e| offset[e])
}

/// A triangle's sum of real offsets in its first corner's frame (as [`curl`], unrounded).
pub fn curl_real(face: &FaceEdges, real: &[[f64; 2]]) -> [f64; 2] {
    real_sum(face, |e| real[e])
}

/// [`curl`] with each edge's offset from `offset(edge)`.
#[inline]
fn whole_sum(face: &FaceEdges, offset: impl Fn(usize) -> [i32; 2]) -> [i32; 2] {
    let mut sum = [0i32; 2];
    for c in 0..3 {
        let v = turn(offset(face.edge[c] as usize), face.turn[c]);
        sum[0] += face.sign[c] as i32 * v[0];
        sum[1] += face.sign[c] as i32 * v[1];
    }
    sum
}

/// [`curl_real`] with each edge's real offset from `real(edge)`.
#[inline]
fn real_sum(face: &FaceEdges, real: impl Fn(usize) -> [f64; 2]) -> [f64; 2] {
    let mut sum = [0.0f64; 2];
    for c in 0..3 {
        let [x, y] = real(face.edge[c] as usize);
        let v = match face.turn[c] % 4 {
            0 => [x, y],
            1 => [-y, x],
            2 => [-x, -y],
            _ => [y, -x],
        };
        sum[0] += face.sign[c] as f64 * v[0];
        sum[1] += face.sign[c] as f64 * v[1];
    }
    sum
}

/// Whether a triangle counts as a lattice defect: consistent orientation, non-zero sum.
fn is_defect(face: &Option<FaceEdges>, offset: &[[i32; 2]]) -> bool {
    face.as_ref().is_some_and(|f| !f.singular && curl(f, offset) != [0, 0])
}

/// Triangles that are lattice defects (see `is_defect`).
pub fn count_defects(faces: &[Option<FaceEdges>], offset: &[[i32; 2]]) -> usize {
    faces.iter().filter(|f| is_defect(f, offset)).count()
}

/// What changing an edge's offset by `delta` adds to its squared distance from the real offset
/// (negative when it brings the offset back toward the real one).
fn change_cost(offset: [i32; 2], delta: [i32; 2], real: [f64; 2]) -> f64 {
    (0..2)
        .map(|c| {
            let (u, x) = (offset[c] as f64, real[c]);
            let v = u + delta[c] as f64;
            (v - x) * (v - x) - (u - x) * (u - x)
        })
        .sum()
}

/// Cost added per crossed edge, so that among equally cheap paths the shorter wins.
const STEP_COST: f64 = 0.05;
/// Cost of ending at an orientation singularity instead of at an opposite unit: pairs first
/// (on the test sphere, 0 here leaves 14 singular vertices, 5 leaves 12 and fewer).
const SINK_COST: f64 = 5.0;
/// How far (lattice steps, along each direction) an orientation singularity's whole offset sum
/// may end from its real one when it takes a unit. The sum places the rotation's centre (a
/// lattice point or a cell's middle); pushed further than the real field puts it, the centre
/// leaves the triangle and extraction pays with a valence 3–5 pair beside the singularity. The
/// test sphere, seeds 1–6: 12, 9, 8, 11, 9, 8 singular vertices at 0.6 (18, 20, 16, 12, 20, 14
/// with the former limit of one step from zero, 12–15 at 1.0; 0.5 leaves defects, 13 on seed 4;
/// 0.65 opens a hole on seed 2).
const SINK_GAP: f64 = 0.6;
/// A search gives up after settling this many (triangle, direction) states.
const MAX_SETTLED: usize = 40_000;

/// A heap entry: cost (its bits: costs are never negative, so their bits order as the costs
/// do and compare as integers), then state (for determinism); the smallest first.
#[derive(PartialEq, Eq, PartialOrd, Ord)]
struct Entry(Reverse<(u64, u32)>);

impl Entry {
    fn new(cost: f64, state: u32) -> Self {
        debug_assert!(cost >= 0.0);
        Entry(Reverse((cost.to_bits(), state)))
    }

    fn cost(&self) -> f64 {
        f64::from_bits(self.0 .0 .0)
    }

    fn state(&self) -> u32 {
        self.0 .0 .1
    }
}

/// A triangle as [`cancel`]'s search reads it: its [`FaceEdges`] with, per edge, the triangle
/// across it (`u32::MAX` at the border) and that edge's slot there, in one record so that a
/// settled state costs one memory line rather than four.
#[derive(Clone, Copy)]
struct Tri {
    face: FaceEdges,
    across: [u32; 3],
    across_slot: [u8; 3],
}

/// An edge's whole and real offsets side by side (the search reads both at each crossing).
#[derive(Clone, Copy)]
struct EdgeOffset {
    offset: [i32; 2],
    real: [f64; 2],
}

/// How a search state was reached: previous state, edge, change of the edge's offset
/// (direction). Its cost is kept apart (the search reads every neighbour's cost, these only
/// along the way taken: a cost array a third the size stays in cache).
#[derive(Clone, Copy)]
struct Mark {
    prev: u32,
    edge: u32,
    dir: u8,
}

/// [`curl`] on the search's edge records.
fn curl_of(face: &FaceEdges, edges: &[EdgeOffset]) -> [i32; 2] {
    whole_sum(face, |e| edges[e].offset)
}

/// [`curl_real`] on the search's edge records.
fn curl_real_of(face: &FaceEdges, edges: &[EdgeOffset]) -> [f64; 2] {
    real_sum(face, |e| edges[e].real)
}

/// Whether triangle `face`, its offsets changed by `changes` (edge, added step), maps to a
/// triangle of the lattice wound the other way (negative signed area in its frame).
fn turns_over(face: &FaceEdges, edges: &[EdgeOffset], changes: &[(u32, [i32; 2])]) -> bool {
    let side = |c: usize| {
        let e = face.edge[c];
        let mut u = edges[e as usize].offset;
        for &(ce, d) in changes {
            if ce == e {
                u = [u[0] + d[0], u[1] + d[1]];
            }
        }
        let v = turn(u, face.turn[c]);
        [face.sign[c] as i32 * v[0], face.sign[c] as i32 * v[1]]
    };
    let (a, b) = (side(0), side(1));
    let p2 = [a[0] + b[0], a[1] + b[1]];
    a[0] * p2[1] - a[1] * p2[0] < 0
}

/// Makes the offsets consistent: each defect triangle's sum is removed one unit at a time along
/// the cheapest path of triangles to a triangle holding the opposite unit, to an orientation
/// singularity, or across the border (see the module docs). Deterministic (triangle order).
/// Returns the defect counts before and after and the edges changed.
pub fn cancel(faces: &[Option<FaceEdges>], offsets: &mut Offsets) -> FlowStats {
    let mut stats = FlowStats { defects_before: count_defects(faces, &offsets.offset), ..FlowStats::default() };
    let original = offsets.offset.clone();
    let mut edges: Vec<EdgeOffset> =
        offsets.offset.iter().zip(&offsets.real).map(|(&offset, &real)| EdgeOffset { offset, real }).collect();
    // The (up to two) triangles on each edge, with the edge's slot in each.
    let mut on_edge: Vec<[(u32, u8); 2]> = vec![[(u32::MAX, 0); 2]; offsets.len()];
    for (f, face) in faces.iter().enumerate() {
        let Some(face) = face else { continue };
        for c in 0..3 {
            let slot = &mut on_edge[face.edge[c] as usize];
            if slot[0].0 == u32::MAX {
                slot[0] = (f as u32, c as u8);
            } else if slot[1].0 == u32::MAX {
                slot[1] = (f as u32, c as u8);
            }
        }
    }
    let blank = FaceEdges { edge: [0; 3], sign: [1; 3], turn: [0; 3], singular: false };
    let tris: Vec<Tri> = faces
        .iter()
        .enumerate()
        .map(|(f, face)| {
            let Some(face) = face else { return Tri { face: blank, across: [u32::MAX; 3], across_slot: [0; 3] } };
            let mut tri = Tri { face: *face, across: [u32::MAX; 3], across_slot: [0; 3] };
            for c in 0..3 {
                let [a, b] = on_edge[face.edge[c] as usize];
                let other = if a.0 as usize == f { b } else { a };
                tri.across[c] = other.0;
                tri.across_slot[c] = other.1;
            }
            tri
        })
        .collect();
    drop(on_edge);
    let mut sums: Vec<[i32; 2]> = faces
        .iter()
        .map(|f| match f {
            Some(f) if !f.singular => curl_of(f, &edges),
            _ => [0, 0],
        })
        .collect();
    // States: triangle × the unit's direction in that triangle's frame; one more for "gone"
    // (an orientation singularity or the border).
    let sink = 4 * faces.len() as u32;
    let mut dist = vec![f64::INFINITY; faces.len() * 4 + 1];
    let mut marks = vec![Mark { prev: u32::MAX, edge: 0, dir: 0 }; faces.len() * 4 + 1];
    let mut touched: Vec<u32> = Vec::new();
    let mut heap = BinaryHeap::new();
    for source in 0..faces.len() {
        while sums[source] != [0, 0] {
            let c = sums[source];
            let d0 = if c[0] > 0 {
                0
            } else if c[0] < 0 {
                2
            } else if c[1] > 0 {
                1
            } else {
                3
            };
            for &t in &touched {
                dist[t as usize] = f64::INFINITY;
            }
            touched.clear();
            heap.clear();
            let start = 4 * source as u32 + d0 as u32;
            dist[start as usize] = 0.0;
            touched.push(start);
            heap.push(Entry::new(0.0, start));
            let mut settled = 0usize;
            let mut end = None;
            while let Some(entry) = heap.pop() {
                let (cost, state) = (entry.cost(), entry.state());
                if cost > dist[state as usize] {
                    continue;
                }
                if state == sink {
                    end = Some(sink);
                    break;
                }
                let (f, d) = ((state / 4) as usize, (state % 4) as u8);
                let here = unit(d);
                let tri = &tris[f];
                let face = &tri.face;
                // The edge the unit came in by and its change (none at the source).
                let came = (state != start).then(|| {
                    let m = marks[state as usize];
                    (m.edge, unit(m.dir))
                });
                if f != source && sums[f][0] * here[0] + sums[f][1] * here[1] < 0 {
                    // A triangle left consistent must not be left turned over.
                    let closes = [sums[f][0] + here[0], sums[f][1] + here[1]] == [0, 0];
                    if !(closes && turns_over(face, &edges, &[came.expect("not the source")])) {
                        end = Some(state);
                        break;
                    }
                }
                settled += 1;
                if settled > MAX_SETTLED {
                    break;
                }
                for k in 0..3 {
                    let e = face.edge[k] as usize;
                    // The edge's change that takes the unit out of f: minus it, in the edge's frame.
                    let back = turn(here, (4 - face.turn[k]) % 4);
                    let delta = if face.sign[k] > 0 { [-back[0], -back[1]] } else { back };
                    let EdgeOffset { offset, real } = edges[e];
                    let changed = [offset[0] + delta[0], offset[1] + delta[1]];
                    // At most one lattice step along each direction per edge (as QuadriFlow's
                    // capacities), and no triangle passed through turned over.
                    if changed[0].abs() > 1 || changed[1].abs() > 1 {
                        continue;
                    }
                    // The state the unit reaches and its cost first: a state already reached
                    // as cheaply (most often the way back) needs none of the checks below,
                    // which only ever leave a step out.
                    let step = change_cost(offset, delta, real).max(0.0) + STEP_COST;
                    let mut next_cost = cost + step;
                    let (other, slot) = (tri.across[k], tri.across_slot[k] as usize);
                    let into = (other != u32::MAX).then(|| &tris[other as usize].face);
                    let next = match into {
                        None => sink,
                        Some(g) if g.singular => {
                            next_cost += SINK_COST;
                            sink
                        }
                        Some(g) => {
                            let v = turn(delta, g.turn[slot]);
                            let v = if g.sign[slot] > 0 { v } else { [-v[0], -v[1]] };
                            4 * other + unit_index(v) as u32
                        }
                    };
                    // (Costs are never NaN: `change_cost(..).max(0.0)` drops one.)
                    if next_cost >= dist[next as usize] {
                        continue;
                    }
                    match came {
                        Some((e_in, d_in)) => {
                            if e_in as usize != e && turns_over(face, &edges, &[(e_in, d_in), (e as u32, delta)]) {
                                continue;
                            }
                        }
                        None => {
                            let closes = [sums[f][0] - here[0], sums[f][1] - here[1]] == [0, 0];
                            if closes && turns_over(face, &edges, &[(e as u32, delta)]) {
                                continue;
                            }
                        }
                    }
                    if let Some(g) = into.filter(|g| g.singular) {
                        // An orientation singularity takes the unit if its own sum stays
                        // within SINK_GAP of its real sum: the rotation's centre then
                        // stays where the field has it.
                        let v = turn(delta, g.turn[slot]);
                        let sg = curl_of(g, &edges);
                        let sg = [sg[0] + g.sign[slot] as i32 * v[0], sg[1] + g.sign[slot] as i32 * v[1]];
                        let sr = curl_real_of(g, &edges);
                        let gap = [sg[0] as f64 - sr[0], sg[1] as f64 - sr[1]];
                        if gap[0].abs() >= SINK_GAP || gap[1].abs() >= SINK_GAP {
                            continue;
                        }
                    }
                    dist[next as usize] = next_cost;
                    marks[next as usize] = Mark { prev: state, edge: e as u32, dir: unit_index(delta) };
                    touched.push(next);
                    heap.push(Entry::new(next_cost, next));
                }
            }
            let Some(end) = end else { break };
            // Apply the changes along the path and update the sums it ends at.
            let mut s = end;
            while s != start {
                let m = marks[s as usize];
                let delta = unit(m.dir);
                let u = &mut edges[m.edge as usize].offset;
                u[0] += delta[0];
                u[1] += delta[1];
                s = m.prev;
            }
            sums[source] = curl_of(&tris[source].face, &edges);
            if end != sink {
                let g = (end / 4) as usize;
                sums[g] = curl_of(&tris[g].face, &edges);
            }
        }
    }
    for (out, e) in offsets.offset.iter_mut().zip(&edges) {
        *out = e.offset;
    }
    stats.defects_after = count_defects(faces, &offsets.offset);
    stats.changed_edges = original.iter().zip(&offsets.offset).filter(|(a, b)| a != b).count();
    stats
}

/// Re-solves the lattice points `o` (level 0) so that each edge's point difference matches its
/// whole offset: least squares of `|o_j − o_i − s·(x·q + y·n×q)|²` over the edges plus
/// `weight · |o_i − o_i⁰|²` (the solved field, keeping the lattice where it was), by conjugate
/// gradients (`iterations` at most); then each point is put back in its vertex's tangent plane.
pub fn solve_positions(level: &Level, offsets: &Offsets, o: &mut [DVec3], s: f64, weight: f64, iterations: usize) {
    let count = level.len();
    let steps: Vec<DVec3> = (0..offsets.len())
        .map(|e| {
            let [qm, tm] = offsets.frame[e];
            let [x, y] = offsets.offset[e];
            (qm * x as f64 + tm * y as f64) * s
        })
        .collect();
    // Right-hand side: weight·o⁰ + Σ over edges into i of +step, out of i of −step.
    let mut rhs: Vec<DVec3> = o.iter().map(|&x| x * weight).collect();
    let mut degree = vec![0.0f64; count];
    for (e, &[i, j]) in offsets.edges.iter().enumerate() {
        rhs[i as usize] -= steps[e];
        rhs[j as usize] += steps[e];
        degree[i as usize] += 1.0;
        degree[j as usize] += 1.0;
    }
    let diagonal: Vec<f64> = degree.iter().map(|&d| d + weight).collect();
    // `out = A·x`, returning `x·out` summed in vertex order (the dot product the iteration
    // needs next, in the same pass).
    let apply = |x: &[DVec3], out: &mut [DVec3]| -> f64 {
        let mut dot = 0.0;
        for i in 0..count {
            let mut v = x[i] * diagonal[i];
            for &j in level.neighbours(i) {
                v -= x[j as usize];
            }
            out[i] = v;
            dot += x[i].dot(v);
        }
        dot
    };
    let dot = |a: &[DVec3], b: &[DVec3]| a.iter().zip(b).map(|(x, y)| x.dot(*y)).sum::<f64>();
    let mut x: Vec<DVec3> = o.to_vec();
    let mut ax = vec![DVec3::ZERO; count];
    apply(&x, &mut ax);
    let mut r: Vec<DVec3> = rhs.iter().zip(&ax).map(|(b, a)| *b - *a).collect();
    let mut p = r.clone();
    let mut rr = dot(&r, &r);
    let stop = 1e-7 * dot(&rhs, &rhs).max(1e-300);
    let mut ap = vec![DVec3::ZERO; count];
    for _ in 0..iterations {
        if rr <= stop {
            break;
        }
        let pap = apply(&p, &mut ap);
        if pap <= 0.0 {
            break;
        }
        let alpha = rr / pap;
        let mut rr_next = 0.0;
        for i in 0..count {
            x[i] += p[i] * alpha;
            r[i] -= ap[i] * alpha;
            rr_next += r[i].dot(r[i]);
        }
        let beta = rr_next / rr;
        rr = rr_next;
        for i in 0..count {
            p[i] = r[i] + p[i] * beta;
        }
    }
    for i in 0..count {
        let (p, n) = (level.p[i], level.n[i]);
        o[i] = x[i] - n * n.dot(x[i] - p);
    }
}

/// Weight of the solved field's own lattice points when re-solving them (edges weigh 1).
const ANCHOR_WEIGHT: f64 = 0.02;
/// Conjugate-gradient iterations at most when re-solving the lattice points.
const SOLVE_ITERATIONS: usize = 200;

/// The lattice offsets of level 0's edges for extraction: rounded from the solved field, and,
/// with `consistent`, made consistent around the mesh's triangles `faces` by [`cancel`], with the
/// lattice points `o` re-solved to match when any offset changed.
pub fn lattice_offsets(
    faces: &[[u32; 3]],
    level: &Level,
    q: &[DVec3],
    o: &mut [DVec3],
    s: f64,
    consistent: bool,
) -> (Offsets, FlowStats) {
    let mut offsets = measure(level, q, o, s);
    let table = face_edges(faces, &offsets);
    if !consistent {
        let defects = count_defects(&table, &offsets.offset);
        return (offsets, FlowStats { defects_before: defects, defects_after: defects, changed_edges: 0 });
    }
    let stats = cancel(&table, &mut offsets);
    if stats.changed_edges > 0 {
        solve_positions(level, &offsets, o, s, ANCHOR_WEIGHT, SOLVE_ITERATIONS);
    }
    (offsets, stats)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A flat mesh in the plane z = 0, all frames `x`, lattice points rounded from the vertices.
    fn flat(points: &[[f64; 2]], faces: &[[u32; 3]], s: f64) -> (Level, Vec<DVec3>, Vec<DVec3>) {
        let mut edges = Vec::new();
        for f in faces {
            for k in 0..3 {
                let (a, b) = (f[k], f[(k + 1) % 3]);
                edges.push((a.min(b), a.max(b)));
            }
        }
        let (start, adj) = Level::rows(points.len(), &edges);
        let p: Vec<DVec3> = points.iter().map(|&[x, y]| DVec3::new(x, y, 0.0)).collect();
        let level = Level {
            p: p.clone(),
            n: vec![DVec3::Z; points.len()],
            area: vec![1.0; points.len()],
            start,
            adj,
            parent: Vec::new(),
        };
        let o = p.iter().map(|v| (*v / s).round() * s).collect();
        (level, vec![DVec3::X; points.len()], o)
    }

    #[test]
    fn turns_compose() {
        assert_eq!(turn([2, 1], 1), [-1, 2]);
        assert_eq!(turn(turn([2, 1], 1), 3), [2, 1]);
        assert_eq!(turn([2, 1], 2), [-2, -1]);
        for d in 0..4 {
            assert_eq!(unit_index(unit(d)), d);
        }
    }

    #[test]
    fn curl_of_a_consistent_and_of_a_broken_triangle() {
        // One triangle: 0 → 1 one step along x, 1 → 2 one along y, 0 → 2 one along each.
        let (level, q, o) = flat(&[[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]], &[[0, 1, 2]], 1.0);
        let mut offsets = measure(&level, &q, &o, 1.0);
        assert_eq!(offsets.edges, vec![[0, 1], [0, 2], [1, 2]]);
        assert_eq!(offsets.offset, vec![[1, 0], [1, 1], [0, 1]]);
        let faces = face_edges(&[[0, 1, 2]], &offsets);
        let f = faces[0].unwrap();
        assert!(!f.singular);
        assert_eq!(curl(&f, &offsets.offset), [0, 0]);
        // The diagonal rounded one step short along x: the sum around 0 → 1 → 2 → 0 is +x.
        offsets.offset[1] = [0, 1];
        assert_eq!(curl(&f, &offsets.offset), [1, 0]);
        assert_eq!(count_defects(&faces, &offsets.offset), 1);
    }

    #[test]
    fn real_sums_follow_the_whole_ones() {
        // The real offsets of a flat triangle close to zero; moved off the lattice by 0.3 along
        // x at vertex 2, the real sum around 0 → 1 → 2 → 0 is still zero while the rounded
        // diagonal may not be, and a changed real offset shows in the sum by its own amount.
        let (level, q, o) = flat(&[[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]], &[[0, 1, 2]], 1.0);
        let mut offsets = measure(&level, &q, &o, 1.0);
        let faces = face_edges(&[[0, 1, 2]], &offsets);
        let f = faces[0].unwrap();
        let r = curl_real(&f, &offsets.real);
        assert!(r[0].abs() < 1e-12 && r[1].abs() < 1e-12, "{r:?}");
        offsets.real[1][0] -= 0.3;
        let r = curl_real(&f, &offsets.real);
        assert!((r[0] - 0.3).abs() < 1e-12 && r[1].abs() < 1e-12, "{r:?}");
    }

    #[test]
    fn a_quarter_turned_frame_is_carried_into_the_triangle() {
        // Vertex 1's field is vertex 0's turned a quarter: its matching has r = 3 (or 1), and
        // the offsets, in each edge's frame, still close around the triangle.
        let (level, mut q, o) = flat(&[[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]], &[[0, 1, 2]], 1.0);
        q[1] = DVec3::Y;
        let offsets = measure(&level, &q, &o, 1.0);
        assert_ne!(offsets.turns[2], 0, "edge (1, 2) matches y against x");
        let faces = face_edges(&[[0, 1, 2]], &offsets);
        let f = faces[0].unwrap();
        assert!(!f.singular, "{f:?}");
        assert_eq!(curl(&f, &offsets.offset), [0, 0], "{offsets:?}");
    }

    #[test]
    fn a_pair_of_defects_is_cancelled_along_a_path() {
        // A 4 × 1 strip of squares (two triangles each), lattice spacing 1, o on the vertices.
        let mut points = Vec::new();
        for x in 0..5 {
            points.push([x as f64, 0.0]);
            points.push([x as f64, 1.0]);
        }
        let mut faces = Vec::new();
        for x in 0..4u32 {
            let (a, b, c, d) = (2 * x, 2 * x + 2, 2 * x + 3, 2 * x + 1);
            faces.push([a, b, c]);
            faces.push([a, c, d]);
        }
        let (level, q, o) = flat(&points, &faces, 1.0);
        let mut offsets = measure(&level, &q, &o, 1.0);
        let table = face_edges(&faces, &offsets);
        assert_eq!(count_defects(&table, &offsets.offset), 0);
        // Break the inner edge shared by squares 1 and 2 (from (2,0) to (2,1)): +1 along x.
        // Its two triangles (in squares 1 and 2) then hold opposite units of curl.
        let e = offsets.edges.iter().position(|&ij| ij == [4, 5]).unwrap();
        let truth = offsets.offset.clone();
        offsets.offset[e] = [1, 1];
        assert_eq!(count_defects(&table, &offsets.offset), 2);
        // Putting the edge back is cheaper than any path to the border (one step at no cost).
        let stats = cancel(&table, &mut offsets);
        assert_eq!(stats.defects_before, 2);
        assert_eq!(stats.defects_after, 0);
        assert_eq!(offsets.offset, truth, "the broken edge is put back: {stats:?}");
    }

    #[test]
    fn a_pair_far_from_the_border_is_joined_through_the_triangles_between() {
        // A 6 × 6 grid of unit squares, each cut along its rising diagonal.
        let n = 6u32;
        let id = |x: u32, y: u32| y * (n + 1) + x;
        let mut points = Vec::new();
        for y in 0..=n {
            for x in 0..=n {
                points.push([x as f64, y as f64]);
            }
        }
        let mut faces = Vec::new();
        for y in 0..n {
            for x in 0..n {
                faces.push([id(x, y), id(x + 1, y), id(x + 1, y + 1)]);
                faces.push([id(x, y), id(x + 1, y + 1), id(x, y + 1)]);
            }
        }
        let (level, q, o) = flat(&points, &faces, 1.0);
        let mut offsets = measure(&level, &q, &o, 1.0);
        let table = face_edges(&faces, &offsets);
        let truth = offsets.offset.clone();
        // The three edges a path of triangles crosses from square (2, 3)'s upper triangle to
        // square (3, 3)'s lower one claim one more step along x, and the real offsets say that
        // is nearly as good: two defects three triangles apart, far from the border.
        let path = [[id(2, 3), id(3, 4)], [id(3, 3), id(3, 4)], [id(3, 3), id(4, 4)]];
        let mut broken = Vec::new();
        for ij in path {
            let e = offsets.edges.iter().position(|&x| x == ij).unwrap();
            offsets.offset[e][0] += 1;
            offsets.real[e][0] += 0.45;
            broken.push(e);
        }
        assert_eq!(count_defects(&table, &offsets.offset), 2);
        let stats = cancel(&table, &mut offsets);
        assert_eq!((stats.defects_before, stats.defects_after, stats.changed_edges), (2, 0, 3), "{stats:?}");
        assert_eq!(offsets.offset, truth, "the three edges are put back");
    }

    #[test]
    fn positions_follow_the_fixed_offsets() {
        // Two triangles; the offsets say vertex 3 is one step right of vertex 2, though its
        // lattice point sits on vertex 2's.
        let (level, q, mut o) = flat(&[[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]], &[[0, 1, 3], [0, 3, 2]], 1.0);
        o[3] = o[2];
        let mut offsets = measure(&level, &q, &o, 1.0);
        for (e, &[i, j]) in offsets.edges.clone().iter().enumerate() {
            let d = level.p[j as usize] - level.p[i as usize];
            offsets.offset[e] = [d.x.round() as i32, d.y.round() as i32];
        }
        solve_positions(&level, &offsets, &mut o, 1.0, 1e-3, 100);
        let d = o[3] - o[2];
        assert!((d.x - 1.0).abs() < 0.01 && d.y.abs() < 0.01, "{d}");
        assert!((o[1] - o[0] - DVec3::X).length() < 0.01);
    }
}
