//! Stroke order: short laser-off travel between strokes, and the cut order.
//!
//! [`order_strokes`] starts with nearest neighbour over every stroke end (an R*-tree with removal;
//! an open stroke may be entered from either end, a closed one at any of its vertices), then
//! improves the tour by 2-opt (reversing a run of strokes, each stroke flipped with it) and Or-opt
//! (moving a run of 1–3 strokes, possibly reversed, elsewhere), both driven by neighbour lists of
//! the K nearest stroke ends, and finally re-picks the start vertex of each closed stroke between
//! its neighbours. The tour is open: it starts at the given origin and ends at the last stroke.
//!
//! Determinism: the improvement is bounded by a count of move evaluations derived from the budget
//! ([`EVALUATIONS_PER_MS`] per millisecond), so the same input and budget always give the same
//! order. The wall clock is only an upper bound on top (at the budget); it stops the search early
//! only on a machine much slower than the one the rate was measured on, and the report says so.
//!
//! [`order_cuts`] orders cut contours: a contour is cut only after every contour inside it (inner
//! before outer, so a part never drops out before its holes are cut), nearest first among the
//! ready ones; a closed contour starts at its point nearest the previous end (a vertex is inserted
//! there when that point lies inside a segment), an open one at its nearer end.

use crate::pattern::Polyline;
use glam::DVec2;
use rstar::primitives::GeomWithData;
use rstar::RTree;
use std::time::{Duration, Instant};

/// Move evaluations the local improvement may spend per millisecond of `--plan-budget-ms`,
/// measured on the project machine (a 2-core VM) so that the count, not the clock, ends the search.
pub const EVALUATIONS_PER_MS: u64 = 20_000;

/// Neighbour-list length for 2-opt and Or-opt.
const NEIGHBOURS: usize = 8;

/// What the ordering did.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct OrderReport {
    /// Travel (mm) of the nearest-neighbour tour alone.
    pub travel_nn_mm: f64,
    /// Travel (mm) after local improvement.
    pub travel_mm: f64,
    /// Improving moves applied (2-opt, Or-opt, closed-stroke re-starts).
    pub moves: usize,
    /// Move evaluations spent.
    pub evaluations: u64,
    /// Whether the wall-clock upper bound, rather than convergence or the evaluation count, ended the search.
    pub clock_stopped: bool,
}

/// One stroke in the tour: which stroke, which way, and (closed strokes) where it starts.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Visit {
    stroke: usize,
    reversed: bool,
    start_vertex: usize,
}

/// Orders and orients strokes for little travel from `origin` (see the module doc). Returns the
/// strokes in drawing order, each oriented (closed ones rotated to their start vertex), and a
/// report. `budget_ms = 0` gives the nearest-neighbour order alone.
pub fn order_strokes(strokes: &[Polyline], origin: DVec2, budget_ms: u64) -> (Vec<Polyline>, OrderReport) {
    let mut tour = Tour { strokes, origin, visits: nearest_neighbour(strokes, origin) };
    let mut report = OrderReport { travel_nn_mm: tour.travel(), ..Default::default() };
    let mut budget = Budget {
        left: budget_ms.saturating_mul(EVALUATIONS_PER_MS),
        spent: 0,
        deadline: Instant::now() + Duration::from_millis(budget_ms),
        clock_stopped: false,
    };
    if budget_ms > 0 && strokes.len() > 1 {
        for _round in 0..4 {
            let moved = tour.improve(&mut budget);
            let rotated = tour.rotate_closed();
            report.moves += moved + rotated;
            if rotated == 0 || budget.exhausted() {
                break;
            }
        }
    }
    report.travel_mm = tour.travel();
    report.evaluations = budget.spent;
    report.clock_stopped = budget.clock_stopped;
    (tour.oriented(), report)
}

struct Budget {
    left: u64,
    spent: u64,
    deadline: Instant,
    clock_stopped: bool,
}

impl Budget {
    /// Spends one evaluation; false once the budget is gone.
    fn spend(&mut self) -> bool {
        if self.left == 0 {
            return false;
        }
        self.left -= 1;
        self.spent += 1;
        if self.spent.is_multiple_of(4096) && Instant::now() > self.deadline {
            self.left = 0;
            self.clock_stopped = true;
        }
        true
    }

    fn exhausted(&self) -> bool {
        self.left == 0
    }
}

/// Nearest neighbour from `origin` over every candidate start of every stroke.
fn nearest_neighbour(strokes: &[Polyline], origin: DVec2) -> Vec<Visit> {
    type Entry = GeomWithData<[f64; 2], (usize, usize)>;
    let entries = |s: usize| -> Vec<Entry> {
        let p = &strokes[s].points;
        if strokes[s].closed {
            p.iter().enumerate().map(|(v, q)| GeomWithData::new(q.to_array(), (s, v))).collect()
        } else {
            vec![
                GeomWithData::new(p[0].to_array(), (s, 0)),
                GeomWithData::new(p[p.len() - 1].to_array(), (s, p.len() - 1)),
            ]
        }
    };
    let mut tree: RTree<Entry> =
        RTree::bulk_load((0..strokes.len()).filter(|&s| !strokes[s].points.is_empty()).flat_map(entries).collect());
    let mut visits = Vec::with_capacity(strokes.len());
    let mut here = origin;
    while let Some(hit) = tree.pop_nearest_neighbor(here.to_array()) {
        let (s, v) = hit.data;
        for e in entries(s) {
            tree.remove(&e);
        }
        let stroke = &strokes[s];
        let visit = if stroke.closed {
            Visit { stroke: s, reversed: false, start_vertex: v }
        } else {
            Visit { stroke: s, reversed: v != 0, start_vertex: 0 }
        };
        visits.push(visit);
        here = exit_point(stroke, &visit);
    }
    visits
}

fn entry_point(stroke: &Polyline, v: &Visit) -> DVec2 {
    if stroke.closed {
        stroke.points[v.start_vertex]
    } else if v.reversed {
        stroke.points[stroke.points.len() - 1]
    } else {
        stroke.points[0]
    }
}

fn exit_point(stroke: &Polyline, v: &Visit) -> DVec2 {
    if stroke.closed {
        stroke.points[v.start_vertex]
    } else if v.reversed {
        stroke.points[0]
    } else {
        stroke.points[stroke.points.len() - 1]
    }
}

struct Tour<'a> {
    strokes: &'a [Polyline],
    origin: DVec2,
    visits: Vec<Visit>,
}

impl Tour<'_> {
    fn entry(&self, i: usize) -> DVec2 {
        entry_point(&self.strokes[self.visits[i].stroke], &self.visits[i])
    }

    fn exit(&self, i: usize) -> DVec2 {
        exit_point(&self.strokes[self.visits[i].stroke], &self.visits[i])
    }

    /// Where the head is before position `i` (the origin before the first stroke).
    fn before(&self, i: usize) -> DVec2 {
        if i == 0 {
            self.origin
        } else {
            self.exit(i - 1)
        }
    }

    fn travel(&self) -> f64 {
        (0..self.visits.len()).map(|i| self.before(i).distance(self.entry(i))).sum()
    }

    /// Cost of the link into position `i` (0 past the end).
    fn link(&self, i: usize) -> f64 {
        if i >= self.visits.len() {
            0.0
        } else {
            self.before(i).distance(self.entry(i))
        }
    }

    /// Reverses positions `i..=j`, flipping each stroke.
    fn reverse(&mut self, i: usize, j: usize) {
        self.visits[i..=j].reverse();
        for v in &mut self.visits[i..=j] {
            v.reversed = !v.reversed;
        }
    }

    /// 2-opt and Or-opt until no improving move is found or the budget is spent. Returns moves made.
    fn improve(&mut self, budget: &mut Budget) -> usize {
        let n = self.visits.len();
        // End points (stroke, is_last_end) in a tree for the neighbour lists; closed strokes once.
        type End = GeomWithData<[f64; 2], (usize, bool)>;
        let mut ends: Vec<End> = Vec::with_capacity(2 * n);
        for v in &self.visits {
            let s = &self.strokes[v.stroke];
            if s.closed {
                ends.push(GeomWithData::new(s.points[v.start_vertex].to_array(), (v.stroke, false)));
            } else {
                ends.push(GeomWithData::new(s.points[0].to_array(), (v.stroke, false)));
                ends.push(GeomWithData::new(s.points[s.points.len() - 1].to_array(), (v.stroke, true)));
            }
        }
        let tree = RTree::bulk_load(ends.clone());
        let mut near: std::collections::HashMap<(usize, bool), Vec<(usize, bool)>> = Default::default();
        for e in &ends {
            let list = tree
                .nearest_neighbor_iter(*e.geom())
                .filter(|o| o.data.0 != e.data.0)
                .take(NEIGHBOURS)
                .map(|o| o.data)
                .collect();
            near.insert(e.data, list);
        }
        let origin_near: Vec<(usize, bool)> =
            tree.nearest_neighbor_iter(self.origin.to_array()).take(NEIGHBOURS).map(|o| o.data).collect();
        let mut pos = vec![0usize; self.strokes.len()];
        let reindex = |visits: &[Visit], pos: &mut [usize]| {
            for (i, v) in visits.iter().enumerate() {
                pos[v.stroke] = i;
            }
        };
        reindex(&self.visits, &mut pos);
        // Which stroke end is the exit / entry at a position, as an (stroke, is_last_end) key.
        let exit_key = |t: &Tour<'_>, i: usize| {
            let v = t.visits[i];
            (v.stroke, !t.strokes[v.stroke].closed && !v.reversed)
        };
        let entry_key = |t: &Tour<'_>, i: usize| {
            let v = t.visits[i];
            (v.stroke, !t.strokes[v.stroke].closed && v.reversed)
        };
        let mut moves = 0;
        let eps = 1e-9;
        loop {
            let mut improved = false;
            for i in 0..n {
                // 2-opt: a new link from the point before position i to the exit of position j.
                let key_before = if i == 0 { None } else { Some(exit_key(self, i - 1)) };
                let list = match key_before {
                    None => &origin_near,
                    Some(k) => &near[&k],
                };
                for &cand in list {
                    if !budget.spend() {
                        return moves;
                    }
                    let j = pos[cand.0];
                    if exit_key(self, j) != cand && !self.strokes[cand.0].closed {
                        continue;
                    }
                    let (lo, hi) = if j >= i {
                        (i, j)
                    } else if i >= 1 && j + 1 < i {
                        (j + 1, i - 1)
                    } else {
                        continue;
                    };
                    let a = self.before(lo);
                    let old = self.link(lo) + self.link(hi + 1);
                    let new = a.distance(self.exit(hi))
                        + if hi + 1 < n { self.entry(lo).distance(self.entry(hi + 1)) } else { 0.0 };
                    if new < old - eps {
                        self.reverse(lo, hi);
                        for (k, v) in self.visits[lo..=hi].iter().enumerate() {
                            pos[v.stroke] = lo + k;
                        }
                        moves += 1;
                        improved = true;
                    }
                }
                // Or-opt: move the run i..i+len to just after position p, forward or reversed.
                for len in 1..=3usize {
                    if i + len > n {
                        break;
                    }
                    let last = i + len - 1;
                    for (end_key, flip) in [(entry_key(self, i), false), (exit_key(self, last), true)] {
                        for &cand in &near[&end_key] {
                            if !budget.spend() {
                                return moves;
                            }
                            let p = pos[cand.0];
                            if (i..=last).contains(&p) || p + 1 == i {
                                continue;
                            }
                            if exit_key(self, p) != cand && !self.strokes[cand.0].closed {
                                continue;
                            }
                            let (first_pt, last_pt) =
                                if flip { (self.exit(last), self.entry(i)) } else { (self.entry(i), self.exit(last)) };
                            let removed = self.link(i) + self.link(last + 1) + self.link(p + 1);
                            let gap = if last + 1 < n { self.before(i).distance(self.entry(last + 1)) } else { 0.0 };
                            let after_p = if p + 1 < n { last_pt.distance(self.entry(p + 1)) } else { 0.0 };
                            let added = gap + self.exit(p).distance(first_pt) + after_p;
                            if added < removed - eps {
                                let mut run: Vec<Visit> = self.visits.drain(i..=last).collect();
                                if flip {
                                    run.reverse();
                                    for v in &mut run {
                                        v.reversed = !v.reversed;
                                    }
                                }
                                let insert_at = if p > last { p + 1 - len } else { p + 1 };
                                self.visits.splice(insert_at..insert_at, run);
                                reindex(&self.visits, &mut pos);
                                moves += 1;
                                improved = true;
                                break;
                            }
                        }
                    }
                }
            }
            if !improved {
                return moves;
            }
        }
    }

    /// Re-picks the start vertex of each closed stroke for the shortest links around it.
    fn rotate_closed(&mut self) -> usize {
        let mut changed = 0;
        for i in 0..self.visits.len() {
            let s = &self.strokes[self.visits[i].stroke];
            if !s.closed {
                continue;
            }
            let a = self.before(i);
            let b = if i + 1 < self.visits.len() { Some(self.entry(i + 1)) } else { None };
            let cost = |v: usize| a.distance(s.points[v]) + b.map_or(0.0, |b| s.points[v].distance(b));
            let current = self.visits[i].start_vertex;
            let best =
                (0..s.points.len()).min_by(|&x, &y| cost(x).total_cmp(&cost(y)).then(x.cmp(&y))).unwrap_or(current);
            if cost(best) < cost(current) - 1e-9 {
                self.visits[i].start_vertex = best;
                changed += 1;
            }
        }
        changed
    }

    /// The strokes in tour order, oriented and rotated.
    fn oriented(&self) -> Vec<Polyline> {
        self.visits
            .iter()
            .map(|v| {
                let s = &self.strokes[v.stroke];
                let mut points = s.points.clone();
                if s.closed {
                    points.rotate_left(v.start_vertex);
                } else if v.reversed {
                    points.reverse();
                }
                Polyline { points, closed: s.closed }
            })
            .collect()
    }
}

/// Travel (mm) of drawing `strokes` in the given order and orientation from `origin`.
pub fn travel_of(strokes: &[Polyline], origin: DVec2) -> f64 {
    let mut here = origin;
    let mut total = 0.0;
    for s in strokes.iter().filter(|s| !s.points.is_empty()) {
        total += here.distance(s.points[0]);
        here = if s.closed { s.points[0] } else { s.points[s.points.len() - 1] };
    }
    total
}

/// Orders cut contours from `origin` (see the module doc): inner before outer, nearest ready
/// contour next, closed ones started at their point nearest the previous end.
pub fn order_cuts(contours: &[Polyline], origin: DVec2) -> Vec<Polyline> {
    let n = contours.len();
    // inside[a] = contours that lie inside contour a (a must wait for them).
    let mut waiting_on = vec![0usize; n];
    let mut encloses: Vec<Vec<usize>> = vec![Vec::new(); n];
    for a in 0..n {
        for b in 0..n {
            if a != b && contours[a].closed && contour_inside(&contours[b], &contours[a]) {
                waiting_on[a] += 1;
                encloses[b].push(a);
            }
        }
    }
    let mut done = vec![false; n];
    let mut here = origin;
    let mut out = Vec::with_capacity(n);
    for _ in 0..n {
        let next = (0..n)
            .filter(|&c| !done[c] && waiting_on[c] == 0)
            .map(|c| (nearest_start(&contours[c], here).1, c))
            .min_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
        // A containment cycle (two identical contours) cannot block: fall back to any contour left.
        let c = match next {
            Some((_, c)) => c,
            None => (0..n).find(|&c| !done[c]).expect("a contour is left"),
        };
        done[c] = true;
        for &outer in &encloses[c] {
            waiting_on[outer] = waiting_on[outer].saturating_sub(1);
        }
        let (started, _) = nearest_start(&contours[c], here);
        here = if started.closed { started.points[0] } else { *started.points.last().expect("points") };
        out.push(started);
    }
    out
}

/// The contour started as close to `here` as it can be, and that distance.
fn nearest_start(c: &Polyline, here: DVec2) -> (Polyline, f64) {
    if c.points.is_empty() {
        return (c.clone(), f64::INFINITY);
    }
    if !c.closed {
        let (a, b) = (c.points[0], c.points[c.points.len() - 1]);
        return if here.distance(b) < here.distance(a) {
            (Polyline::open(c.points.iter().rev().copied().collect()), here.distance(b))
        } else {
            (c.clone(), here.distance(a))
        };
    }
    let n = c.points.len();
    let mut best = (f64::INFINITY, 0usize, c.points[0]);
    for i in 0..n {
        let (a, b) = (c.points[i], c.points[(i + 1) % n]);
        let ab = b - a;
        let t =
            if ab.length_squared() > 0.0 { ((here - a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0) } else { 0.0 };
        let q = a + ab * t;
        let d = here.distance(q);
        if d < best.0 - 1e-12 {
            best = (d, i, q);
        }
    }
    let (d, i, q) = best;
    let mut points = Vec::with_capacity(n + 1);
    // Insert q as a vertex unless it is (within 1 µm) an existing one.
    let (a, b) = (c.points[i], c.points[(i + 1) % n]);
    if q.distance(a) <= 1e-3 {
        points.extend(c.points[i..].iter().chain(&c.points[..i]).copied());
    } else if q.distance(b) <= 1e-3 {
        let j = (i + 1) % n;
        points.extend(c.points[j..].iter().chain(&c.points[..j]).copied());
    } else {
        points.push(q);
        let j = i + 1;
        points.extend(c.points[j..].iter().chain(&c.points[..j]).copied());
    }
    (Polyline::closed(points), d)
}

/// Whether `inner` lies inside the closed polygon `outer` (tested at the inner's first vertex and
/// centroid of its vertices, both must be inside: robust to touching contours).
fn contour_inside(inner: &Polyline, outer: &Polyline) -> bool {
    if inner.points.is_empty() || outer.points.len() < 3 {
        return false;
    }
    let centroid = inner.points.iter().copied().sum::<DVec2>() / inner.points.len() as f64;
    point_in_polygon(inner.points[0], &outer.points) && point_in_polygon(centroid, &outer.points)
}

/// Even-odd point-in-polygon test.
pub fn point_in_polygon(p: DVec2, poly: &[DVec2]) -> bool {
    let mut inside = false;
    let n = poly.len();
    for i in 0..n {
        let (a, b) = (poly[i], poly[(i + 1) % n]);
        if (a.y > p.y) != (b.y > p.y) {
            let x = a.x + (p.y - a.y) * (b.x - a.x) / (b.y - a.y);
            if p.x < x {
                inside = !inside;
            }
        }
    }
    inside
}

#[cfg(test)]
mod tests {
    use super::*;

    fn open(pts: &[[f64; 2]]) -> Polyline {
        Polyline::open(pts.iter().map(|&p| DVec2::from_array(p)).collect())
    }

    fn square(c: [f64; 2], half: f64) -> Polyline {
        let [x, y] = c;
        Polyline::closed(vec![
            DVec2::new(x - half, y - half),
            DVec2::new(x + half, y - half),
            DVec2::new(x + half, y + half),
            DVec2::new(x - half, y + half),
        ])
    }

    /// Exact optimum by brute force over every order and orientation (tiny inputs).
    fn brute_force_travel(strokes: &[Polyline], origin: DVec2) -> f64 {
        fn rec(strokes: &[Polyline], used: &mut Vec<bool>, here: DVec2, acc: f64, best: &mut f64) {
            if acc >= *best {
                return;
            }
            if used.iter().all(|&u| u) {
                *best = acc;
                return;
            }
            for s in 0..strokes.len() {
                if used[s] {
                    continue;
                }
                used[s] = true;
                let p = &strokes[s].points;
                for (a, b) in [(p[0], p[p.len() - 1]), (p[p.len() - 1], p[0])] {
                    rec(strokes, used, b, acc + here.distance(a), best);
                }
                used[s] = false;
            }
        }
        let mut best = f64::INFINITY;
        rec(strokes, &mut vec![false; strokes.len()], origin, 0.0, &mut best);
        best
    }

    #[test]
    fn ordering_keeps_every_stroke_once_and_reports_true_travel() {
        let strokes: Vec<Polyline> = (0..50)
            .map(|i| open(&[[(i * 7 % 13) as f64 * 10.0, (i * 3 % 11) as f64 * 10.0], [(i % 5) as f64, 100.0]]))
            .collect();
        let (ordered, r) = order_strokes(&strokes, DVec2::ZERO, 50);
        assert_eq!(ordered.len(), strokes.len());
        let key = |s: &Polyline| {
            let mut k = [s.points[0].to_array(), s.points[1].to_array()];
            k.sort_by(|a, b| a.partial_cmp(b).unwrap());
            format!("{k:?}")
        };
        let mut a: Vec<String> = strokes.iter().map(key).collect();
        let mut b: Vec<String> = ordered.iter().map(key).collect();
        a.sort();
        b.sort();
        assert_eq!(a, b);
        assert!((travel_of(&ordered, DVec2::ZERO) - r.travel_mm).abs() < 1e-6);
        assert!(r.travel_mm <= r.travel_nn_mm + 1e-9);
    }

    #[test]
    fn improvement_reaches_the_brute_force_optimum_on_small_cases() {
        // Segments where greedy nearest neighbour is lured away from the optimum.
        let cases = vec![
            vec![open(&[[1.0, 0.0], [2.0, 0.0]]), open(&[[-1.5, 0.0], [-3.0, 0.0]]), open(&[[3.5, 0.0], [6.0, 0.0]])],
            (0..6).map(|i| open(&[[i as f64 * 3.0, (i % 2) as f64 * 4.0], [i as f64 * 3.0 + 1.0, 2.0]])).collect(),
        ];
        for strokes in cases {
            let (ordered, r) = order_strokes(&strokes, DVec2::ZERO, 100);
            let best = brute_force_travel(&strokes, DVec2::ZERO);
            assert!(r.travel_mm <= best * 1.05 + 1e-9, "{} vs optimum {best}", r.travel_mm);
            assert!((travel_of(&ordered, DVec2::ZERO) - r.travel_mm).abs() < 1e-9);
        }
    }

    #[test]
    fn same_input_gives_same_order() {
        let strokes: Vec<Polyline> = (0..300)
            .map(|i| {
                open(&[[(i * 37 % 101) as f64, (i * 53 % 97) as f64], [(i * 11 % 89) as f64, (i * 7 % 83) as f64]])
            })
            .collect();
        let (a, ra) = order_strokes(&strokes, DVec2::ZERO, 200);
        let (b, rb) = order_strokes(&strokes, DVec2::ZERO, 200);
        assert_eq!(a, b);
        assert_eq!(ra.evaluations, rb.evaluations);
        assert!(ra.travel_mm < ra.travel_nn_mm, "{ra:?}");
    }

    #[test]
    fn closed_stroke_starts_at_its_vertex_nearest_the_way_in() {
        let strokes = vec![square([10.0, 10.0], 2.0)];
        let (o, r) = order_strokes(&strokes, DVec2::ZERO, 10);
        assert_eq!(o[0].points[0], DVec2::new(8.0, 8.0));
        assert!((r.travel_mm - DVec2::new(8.0, 8.0).length()).abs() < 1e-12);
    }

    #[test]
    fn cuts_go_inner_first_and_start_at_the_nearest_point() {
        let outer = square([50.0, 50.0], 40.0);
        let hole = square([50.0, 50.0], 5.0);
        let other = square([200.0, 50.0], 5.0);
        // From the origin the outer contour is nearest, but its hole must be cut first.
        let order = order_cuts(&[outer.clone(), other.clone(), hole.clone()], DVec2::new(0.0, 50.0));
        assert_eq!(order.len(), 3);
        assert_eq!(order[0].points.len(), 5, "a vertex inserted at the nearest point");
        assert_eq!(order[0].points[0], DVec2::new(45.0, 50.0));
        // The outer contour after the hole, entered at its point nearest the hole's end.
        assert!(
            point_in_polygon(DVec2::new(50.0, 50.0), &order[1].points)
                || point_in_polygon(DVec2::new(200.0, 50.0), &order[1].points)
        );
        let outer_pos = order.iter().position(|c| c.length() > 300.0).unwrap();
        let hole_pos = order
            .iter()
            .position(|c| (c.length() - 40.0).abs() < 1e-9 && c.points.iter().all(|p| p.x < 100.0))
            .unwrap();
        assert!(hole_pos < outer_pos);
        assert_eq!(order[outer_pos].points[0], DVec2::new(10.0, 50.0));
    }
}
