//! Line art → a graph of welded segments → the fewest laser-on strokes.
//!
//! [`build_graph`] welds segment end points closer than the weld tolerance (by distance: each point
//! joins the nearest existing node within the tolerance, else it becomes a node), drops zero-length
//! segments, exact duplicates, and overlapping collinear segments (their union is re-split at every
//! end point on it, so every piece of line is drawn once and junctions stay junctions).
//!
//! [`euler_strokes`] decomposes each connected component with k odd-degree nodes into exactly
//! max(1, k/2) trails — the lower bound, since every trail that does not close uses up two odd
//! nodes. Odd nodes are paired by short virtual links (greedy nearest pairs inside the component),
//! Hierholzer's algorithm walks an Euler circuit of the augmented graph, preferring at every node the
//! real edge that turns least, and the circuit is cut at the virtual links.

use crate::mesh::topology::UnionFind;
use crate::pattern::Polyline;
use glam::DVec2;
use rstar::primitives::{GeomWithData, Rectangle};
use rstar::{RTree, AABB};
use std::collections::{HashMap, HashSet};

/// A planar graph of welded line segments: node positions in mm and edges as node-id pairs.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Graph {
    /// Node positions (each further than the weld tolerance from every other node).
    pub nodes: Vec<DVec2>,
    /// Edges `[a, b]` with `a != b`, each unordered pair at most once, no two overlapping.
    pub edges: Vec<[u32; 2]>,
}

/// What [`build_graph`] did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct GraphReport {
    /// Segments given.
    pub segments_in: usize,
    /// Segments whose ends welded into one node (shorter than the tolerance) or were not finite.
    pub zero_length_dropped: usize,
    /// Exact duplicates (same two nodes, either direction) dropped.
    pub duplicates_dropped: usize,
    /// Groups of overlapping collinear segments replaced by their re-split union.
    pub overlap_groups_merged: usize,
    /// Edges in the graph.
    pub edges: usize,
    /// Nodes in the graph.
    pub nodes: usize,
}

impl Graph {
    /// Degree of every node.
    pub fn degrees(&self) -> Vec<u32> {
        let mut deg = vec![0u32; self.nodes.len()];
        for &[a, b] in &self.edges {
            deg[a as usize] += 1;
            deg[b as usize] += 1;
        }
        deg
    }

    /// Total length of the edges in mm.
    pub fn length(&self) -> f64 {
        self.edges.iter().map(|&[a, b]| self.nodes[a as usize].distance(self.nodes[b as usize])).sum()
    }
}

/// Welds segments into a [`Graph`] (see the module doc). `weld_tolerance_mm` must be > 0.
/// Deterministic: the same segments in the same order give the same graph.
pub fn build_graph(segments: &[[DVec2; 2]], weld_tolerance_mm: f64) -> (Graph, GraphReport) {
    let tol = weld_tolerance_mm.max(1e-9);
    let mut report = GraphReport { segments_in: segments.len(), ..Default::default() };
    let mut welder = Welder::new(tol);
    let mut seen = HashSet::new();
    let mut edges: Vec<[u32; 2]> = Vec::with_capacity(segments.len());
    for &[p, q] in segments {
        if !(p.is_finite() && q.is_finite()) {
            report.zero_length_dropped += 1;
            continue;
        }
        let a = welder.node(p);
        let b = welder.node(q);
        if a == b {
            report.zero_length_dropped += 1;
        } else if seen.insert((a.min(b), a.max(b))) {
            edges.push([a, b]);
        } else {
            report.duplicates_dropped += 1;
        }
    }
    let nodes = welder.nodes;
    let (edges, merged) = merge_collinear_overlaps(&nodes, edges, tol);
    report.overlap_groups_merged = merged;
    report.edges = edges.len();
    report.nodes = nodes.len();
    (Graph { nodes, edges }, report)
}

/// Distance weld: a uniform grid of cells one tolerance wide, searched 3×3 around each point.
struct Welder {
    tol: f64,
    cells: HashMap<(i64, i64), Vec<u32>>,
    nodes: Vec<DVec2>,
}

impl Welder {
    fn new(tol: f64) -> Self {
        Self { tol, cells: HashMap::new(), nodes: Vec::new() }
    }

    fn cell(&self, p: DVec2) -> (i64, i64) {
        ((p.x / self.tol).floor() as i64, (p.y / self.tol).floor() as i64)
    }

    /// The nearest node within the tolerance (strictly closer), else a new node at `p`.
    fn node(&mut self, p: DVec2) -> u32 {
        let (cx, cy) = self.cell(p);
        let mut best: Option<(f64, u32)> = None;
        for dx in -1..=1 {
            for dy in -1..=1 {
                for &id in self.cells.get(&(cx + dx, cy + dy)).into_iter().flatten() {
                    let d = self.nodes[id as usize].distance(p);
                    if d < self.tol && best.is_none_or(|(bd, _)| d < bd) {
                        best = Some((d, id));
                    }
                }
            }
        }
        if let Some((_, id)) = best {
            return id;
        }
        let id = self.nodes.len() as u32;
        self.nodes.push(p);
        self.cells.entry((cx, cy)).or_default().push(id);
        id
    }
}

/// Replaces every group of collinear segments that overlap by more than `tol` with the union of
/// the group, split at every end point of the group. Returns the edges and the number of groups.
fn merge_collinear_overlaps(nodes: &[DVec2], edges: Vec<[u32; 2]>, tol: f64) -> (Vec<[u32; 2]>, usize) {
    type Boxed = GeomWithData<Rectangle<[f64; 2]>, u32>;
    let ends = |e: [u32; 2]| (nodes[e[0] as usize], nodes[e[1] as usize]);
    let tree: RTree<Boxed> = RTree::bulk_load(
        edges
            .iter()
            .enumerate()
            .map(|(i, &e)| {
                let (a, b) = ends(e);
                GeomWithData::new(Rectangle::from_corners(a.min(b).to_array(), a.max(b).to_array()), i as u32)
            })
            .collect(),
    );
    let mut groups = UnionFind::new(edges.len());
    let mut any = false;
    for (i, &e) in edges.iter().enumerate() {
        let (a, b) = ends(e);
        let len = a.distance(b);
        let dir = (b - a) / len;
        let lo = a.min(b) - DVec2::splat(tol);
        let hi = a.max(b) + DVec2::splat(tol);
        for other in tree.locate_in_envelope_intersecting(AABB::from_corners(lo.to_array(), hi.to_array())) {
            let j = other.data as usize;
            if j <= i {
                continue;
            }
            let (c, d) = ends(edges[j]);
            let off = |p: DVec2| (p - a).perp_dot(dir).abs();
            if off(c) > tol || off(d) > tol {
                continue;
            }
            let (tc, td) = ((c - a).dot(dir), (d - a).dot(dir));
            let overlap = tc.max(td).min(len) - tc.min(td).max(0.0);
            if overlap > tol {
                groups.union(i as u32, j as u32);
                any = true;
            }
        }
    }
    if !any {
        return (edges, 0);
    }
    let mut members: HashMap<u32, Vec<usize>> = HashMap::new();
    for i in 0..edges.len() {
        members.entry(groups.find(i as u32)).or_default().push(i);
    }
    let mut keep = vec![true; edges.len()];
    let mut added = Vec::new();
    let mut roots: Vec<u32> = members.keys().copied().filter(|r| members[r].len() > 1).collect();
    roots.sort_unstable();
    for root in &roots {
        let group = &members[root];
        // The line of the longest member; every member's ends lie within tol of it.
        let &longest = group
            .iter()
            .max_by(|&&x, &&y| {
                let (a, b) = ends(edges[x]);
                let (c, d) = ends(edges[y]);
                a.distance(b).total_cmp(&c.distance(d)).then(y.cmp(&x))
            })
            .expect("non-empty group");
        let (a, b) = ends(edges[longest]);
        let dir = (b - a).normalize();
        let t = |n: u32| (nodes[n as usize] - a).dot(dir);
        let mut intervals: Vec<(f64, f64)> = group
            .iter()
            .map(|&i| {
                keep[i] = false;
                let [p, q] = edges[i];
                (t(p).min(t(q)), t(p).max(t(q)))
            })
            .collect();
        intervals.sort_by(|x, y| x.0.total_cmp(&y.0));
        let mut union: Vec<(f64, f64)> = Vec::new();
        for (s, e) in intervals {
            match union.last_mut() {
                Some(last) if s <= last.1 + tol => last.1 = last.1.max(e),
                _ => union.push((s, e)),
            }
        }
        let mut stops: Vec<u32> = group.iter().flat_map(|&i| edges[i]).collect();
        stops.sort_by(|&x, &y| t(x).total_cmp(&t(y)).then(x.cmp(&y)));
        stops.dedup();
        for w in stops.windows(2) {
            let mid = 0.5 * (t(w[0]) + t(w[1]));
            if union.iter().any(|&(s, e)| s - tol <= mid && mid <= e + tol) {
                added.push([w[0], w[1]]);
            }
        }
    }
    let mut out: Vec<[u32; 2]> = edges.iter().zip(&keep).filter(|(_, &k)| k).map(|(&e, _)| e).collect();
    let mut seen: HashSet<(u32, u32)> = out.iter().map(|&[a, b]| (a.min(b), a.max(b))).collect();
    for [a, b] in added {
        if seen.insert((a.min(b), a.max(b))) {
            out.push([a, b]);
        }
    }
    (out, roots.len())
}

/// What [`euler_strokes`] found.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct StrokeReport {
    /// Connected components with at least one edge.
    pub components: usize,
    /// Nodes of odd degree.
    pub odd_nodes: usize,
    /// Σ over components of max(1, k/2): the fewest strokes that draw every edge once.
    pub lower_bound: usize,
    /// Strokes produced (equal to `lower_bound`).
    pub strokes: usize,
}

/// Decomposes the graph into the fewest trails that draw every edge exactly once (see the module
/// doc). A component whose nodes all have even degree becomes one closed polyline; every other
/// trail is open and runs between two odd nodes. Deterministic for a given graph.
pub fn euler_strokes(graph: &Graph) -> (Vec<Polyline>, StrokeReport) {
    let n = graph.nodes.len();
    let degrees = graph.degrees();
    let mut uf = UnionFind::new(n);
    for &[a, b] in &graph.edges {
        uf.union(a, b);
    }
    // Components in order of their smallest node id, for determinism.
    let mut comp_of_root: HashMap<u32, usize> = HashMap::new();
    let mut comp_nodes: Vec<Vec<u32>> = Vec::new();
    for v in 0..n as u32 {
        if degrees[v as usize] == 0 {
            continue;
        }
        let root = uf.find(v);
        let c = *comp_of_root.entry(root).or_insert_with(|| {
            comp_nodes.push(Vec::new());
            comp_nodes.len() - 1
        });
        comp_nodes[c].push(v);
    }
    // Edge list of the augmented graph: real edges, then the virtual links.
    let mut ends: Vec<[u32; 2]> = graph.edges.clone();
    let real = ends.len();
    let mut report = StrokeReport { components: comp_nodes.len(), ..Default::default() };
    let mut starts = Vec::with_capacity(comp_nodes.len());
    for nodes in &comp_nodes {
        let odd: Vec<u32> = nodes.iter().copied().filter(|&v| degrees[v as usize] % 2 == 1).collect();
        report.odd_nodes += odd.len();
        report.lower_bound += (odd.len() / 2).max(1);
        for [a, b] in pair_nearest(&graph.nodes, &odd) {
            ends.push([a, b]);
        }
        starts.push(odd.first().copied().unwrap_or(nodes[0]));
    }
    let mut adjacency: Vec<Vec<u32>> = vec![Vec::new(); n];
    for (e, &[a, b]) in ends.iter().enumerate() {
        adjacency[a as usize].push(e as u32);
        adjacency[b as usize].push(e as u32);
    }
    let mut used = vec![false; ends.len()];
    let mut strokes = Vec::new();
    for &start in &starts {
        let circuit = hierholzer(graph, &ends, real, &mut adjacency, &mut used, start);
        split_at_virtual(graph, &circuit, real, &mut strokes);
    }
    report.strokes = strokes.len();
    (strokes, report)
}

/// Greedy nearest pairing of the odd nodes of one component (even count by the handshake lemma).
fn pair_nearest(points: &[DVec2], odd: &[u32]) -> Vec<[u32; 2]> {
    type Pt = GeomWithData<[f64; 2], u32>;
    let mut tree: RTree<Pt> =
        RTree::bulk_load(odd.iter().map(|&v| GeomWithData::new(points[v as usize].to_array(), v)).collect());
    let mut pairs = Vec::with_capacity(odd.len() / 2);
    for &v in odd {
        let me = GeomWithData::new(points[v as usize].to_array(), v);
        if tree.remove(&me).is_none() {
            continue; // already paired
        }
        if let Some(partner) = tree.pop_nearest_neighbor(*me.geom()) {
            pairs.push([v, partner.data]);
        }
    }
    pairs
}

/// One Euler circuit from `start` over the unused edges of its component, as (node, edge into it).
/// At each node the unused real edge with the least turn is taken; virtual links only when no real
/// edge is left there.
fn hierholzer(
    graph: &Graph,
    ends: &[[u32; 2]],
    real: usize,
    adjacency: &mut [Vec<u32>],
    used: &mut [bool],
    start: u32,
) -> Vec<(u32, Option<u32>)> {
    let other = |e: u32, v: u32| {
        let [a, b] = ends[e as usize];
        if a == v {
            b
        } else {
            a
        }
    };
    let mut stack: Vec<(u32, Option<u32>)> = vec![(start, None)];
    let mut circuit = Vec::new();
    while let Some(&(v, via)) = stack.last() {
        let here = graph.nodes[v as usize];
        let incoming = via
            .filter(|&e| (e as usize) < real)
            .map(|e| (here - graph.nodes[other(e, v) as usize]).normalize_or_zero());
        let list = &mut adjacency[v as usize];
        list.retain(|&e| !used[e as usize]);
        let mut best: Option<(f64, usize)> = None;
        for (k, &e) in list.iter().enumerate() {
            let score = if (e as usize) >= real {
                -10.0
            } else {
                let out = (graph.nodes[other(e, v) as usize] - here).normalize_or_zero();
                incoming.map_or(0.0, |d| d.dot(out))
            };
            if best.is_none_or(|(s, _)| score > s) {
                best = Some((score, k));
            }
        }
        match best {
            Some((_, k)) => {
                let e = list.swap_remove(k);
                used[e as usize] = true;
                stack.push((other(e, v), Some(e)));
            }
            None => {
                stack.pop();
                circuit.push((v, via));
            }
        }
    }
    circuit.reverse();
    circuit
}

/// Cuts a closed circuit (node, edge into it) at its virtual edges into polylines.
fn split_at_virtual(graph: &Graph, circuit: &[(u32, Option<u32>)], real: usize, out: &mut Vec<Polyline>) {
    if circuit.len() < 2 {
        return;
    }
    let is_virtual = |e: Option<u32>| e.is_some_and(|e| e as usize >= real);
    // circuit[i].1 joins circuit[i-1].0 and circuit[i].0; circuit[last].0 == circuit[0].0.
    let m = circuit.len() - 1;
    let Some(first_virtual) = (1..=m).find(|&i| is_virtual(circuit[i].1)) else {
        let points = circuit[..m].iter().map(|&(v, _)| graph.nodes[v as usize]).collect();
        out.push(Polyline::closed(points));
        return;
    };
    // Walk the cycle starting right after a virtual edge, so every trail is contiguous.
    let mut current: Vec<DVec2> = vec![graph.nodes[circuit[first_virtual].0 as usize]];
    for step in 1..=m {
        let i = (first_virtual + step - 1) % m + 1;
        let (v, via) = circuit[i];
        if is_virtual(via) {
            if current.len() >= 2 {
                out.push(Polyline::open(std::mem::take(&mut current)));
            }
            current = vec![graph.nodes[v as usize]];
        } else {
            current.push(graph.nodes[v as usize]);
        }
    }
    if current.len() >= 2 {
        out.push(Polyline::open(current));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn seg(a: [f64; 2], b: [f64; 2]) -> [DVec2; 2] {
        [DVec2::from_array(a), DVec2::from_array(b)]
    }

    /// Every edge of the graph as a sorted pair of rounded points, with multiplicity.
    fn edge_multiset(graph: &Graph) -> Vec<[i64; 4]> {
        let mut v: Vec<[i64; 4]> =
            graph.edges.iter().map(|&[a, b]| key(graph.nodes[a as usize], graph.nodes[b as usize])).collect();
        v.sort_unstable();
        v
    }

    fn key(p: DVec2, q: DVec2) -> [i64; 4] {
        let r = |v: f64| (v * 1000.0).round() as i64;
        let (a, b) = if (r(p.x), r(p.y)) <= (r(q.x), r(q.y)) { (p, q) } else { (q, p) };
        [r(a.x), r(a.y), r(b.x), r(b.y)]
    }

    fn stroke_multiset(strokes: &[Polyline]) -> Vec<[i64; 4]> {
        let mut v: Vec<[i64; 4]> = strokes.iter().flat_map(|s| s.segments().map(|[a, b]| key(a, b))).collect();
        v.sort_unstable();
        v
    }

    #[test]
    fn weld_joins_points_closer_than_tolerance_by_distance_not_grid() {
        // 0.004 and 0.006 straddle a 0.01 grid line at 0.005: a grid snap would split them.
        let segs = [seg([0.004, 0.0], [1.0, 0.0]), seg([0.006, 0.0], [0.0, 1.0])];
        let (g, _) = build_graph(&segs, 0.01);
        assert_eq!(g.nodes.len(), 3);
        // 0.02 apart: two nodes.
        let segs = [seg([0.0, 0.0], [1.0, 0.0]), seg([0.02, 0.0], [0.0, 1.0])];
        assert_eq!(build_graph(&segs, 0.01).0.nodes.len(), 4);
    }

    #[test]
    fn zero_length_duplicate_and_overlapping_segments_are_dropped() {
        let segs = [
            seg([0.0, 0.0], [10.0, 0.0]),
            seg([10.0, 0.0], [0.0, 0.0]),  // reversed duplicate
            seg([5.0, 5.0], [5.004, 5.0]), // zero length after weld
            seg([5.0, 0.0], [15.0, 0.0]),  // overlaps the first on [5,10]
            seg([20.0, 0.0], [30.0, 0.0]), // collinear, disjoint: kept as is
            seg([0.0, 0.0], [0.0, 10.0]),  // touches at a node only
        ];
        let (g, r) = build_graph(&segs, 0.01);
        assert_eq!((r.zero_length_dropped, r.duplicates_dropped, r.overlap_groups_merged), (1, 1, 1));
        let expect = vec![
            key(DVec2::new(0., 0.), DVec2::new(0., 10.)),
            key(DVec2::new(0., 0.), DVec2::new(5., 0.)),
            key(DVec2::new(5., 0.), DVec2::new(10., 0.)),
            key(DVec2::new(10., 0.), DVec2::new(15., 0.)),
            key(DVec2::new(20., 0.), DVec2::new(30., 0.)),
        ];
        let mut expect = expect;
        expect.sort_unstable();
        assert_eq!(edge_multiset(&g), expect);
        assert!((g.length() - 35.0).abs() < 1e-9);
    }

    #[test]
    fn star_with_odd_spokes_needs_half_the_odd_nodes() {
        // 5 spokes: centre degree 5 and 5 tips, all odd: 6 odd nodes, 3 strokes.
        let segs: Vec<_> = (0..5)
            .map(|i| {
                let a = i as f64 * std::f64::consts::TAU / 5.0;
                seg([0.0, 0.0], [10.0 * a.cos(), 10.0 * a.sin()])
            })
            .collect();
        let (g, _) = build_graph(&segs, 0.01);
        let (strokes, r) = euler_strokes(&g);
        assert_eq!((r.odd_nodes, r.lower_bound, strokes.len()), (6, 3, 3));
        assert_eq!(stroke_multiset(&strokes), edge_multiset(&g));
    }

    #[test]
    fn even_cycle_is_one_closed_stroke_and_disconnected_pieces_count_separately() {
        let square = [
            seg([0.0, 0.0], [1.0, 0.0]),
            seg([1.0, 0.0], [1.0, 1.0]),
            seg([1.0, 1.0], [0.0, 1.0]),
            seg([0.0, 1.0], [0.0, 0.0]),
        ];
        let mut segs = square.to_vec();
        segs.push(seg([5.0, 5.0], [6.0, 5.0])); // a lone segment: 2 odd nodes, 1 stroke
        segs.push(seg([7.0, 5.0], [8.0, 5.0]));
        segs.push(seg([8.0, 5.0], [9.0, 6.0])); // a path of two: 1 stroke
        let (g, _) = build_graph(&segs, 0.01);
        let (strokes, r) = euler_strokes(&g);
        assert_eq!((r.components, r.lower_bound, strokes.len()), (3, 3, 3));
        assert_eq!(strokes.iter().filter(|s| s.closed).count(), 1);
        assert_eq!(stroke_multiset(&strokes), edge_multiset(&g));
    }

    #[test]
    fn least_turn_goes_straight_through_a_cross() {
        // A plus sign: centre degree 4, tips odd. Two strokes, each straight through the centre.
        let segs = [
            seg([-1.0, 0.0], [0.0, 0.0]),
            seg([0.0, 0.0], [1.0, 0.0]),
            seg([0.0, -1.0], [0.0, 0.0]),
            seg([0.0, 0.0], [0.0, 1.0]),
        ];
        let (g, _) = build_graph(&segs, 0.01);
        let (strokes, _) = euler_strokes(&g);
        assert_eq!(strokes.len(), 2);
        for s in &strokes {
            assert_eq!(s.points.len(), 3);
            let (a, b) = (s.points[0], s.points[2]);
            assert!((a + b).length() < 1e-12, "stroke turns at the centre: {:?}", s.points);
        }
    }

    proptest::proptest! {
        #[test]
        fn random_graphs_reach_the_bound_and_draw_each_edge_once(
            raw in proptest::collection::vec((0u8..6, 0u8..6, 0u8..6, 0u8..6), 1..60)
        ) {
            let segs: Vec<_> = raw.iter().map(|&(a, b, c, d)| seg([a as f64, b as f64], [c as f64, d as f64])).collect();
            let (g, _) = build_graph(&segs, 0.01);
            let (strokes, r) = euler_strokes(&g);
            proptest::prop_assert_eq!(strokes.len(), r.lower_bound);
            proptest::prop_assert_eq!(stroke_multiset(&strokes), edge_multiset(&g));
            for s in &strokes {
                for w in s.points.windows(2) {
                    proptest::prop_assert!(w[0] != w[1]);
                }
            }
        }
    }
}
