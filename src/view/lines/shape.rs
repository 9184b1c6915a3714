//! The finish of the drawn chains on the plate: what turns level sets of a 20,000-face mesh into
//! lines a customer reads as smooth curves.
//!
//! - [`thin`]: points bunched closer than [`MIN_STEP_MM`] dropped first (where a level set
//!   passes near a mesh vertex), so that they leave no invisible corners behind;
//! - [`smooth`]: corner cutting (Chaikin) of the polygonal kinks a level set makes at every
//!   triangle edge it crosses (on a simplified scan the triangles are 2–3 plate mm across, the
//!   same as the line pitch, so the kinks show); turns sharper than [`KEEP_CORNER_DEG`] are kept
//!   (a box's corner is a corner).
//! - [`rejoin`]: the pieces one chain left after hidden-line removal, joined again across gaps
//!   shorter than a given length (a depth-buffer flicker, not an occluder).
//! - [`drop_crumbs`]: open pieces and closed loops shorter than their limits.
//! - [`attach_ends`]: an open chain whose end stops just short of another line is extended to
//!   touch it (and cross it by [`OVERSHOOT_MM`]), so the engraving holds together as one piece
//!   instead of a line ending a hair before the silhouette or a contour.

use super::index::CellGrid;
use crate::mesh::topology::UnionFind;
use crate::view::outline::point_segment;
use glam::DVec2;

/// A vertex where the chain turns by more than this is kept by [`smooth`].
pub const KEEP_CORNER_DEG: f64 = 50.0;
/// How far [`attach_ends`] carries an end past the line it reaches, so that the two cross.
pub const OVERSHOOT_MM: f64 = 0.03;

/// Whether a chain is closed (its last point repeats its first).
pub fn is_closed(line: &[DVec2]) -> bool {
    line.len() >= 4 && line[0].distance(line[line.len() - 1]) < 1e-9
}

/// A chain turning back by more than this across a short step keeps the step in [`thin`].
pub const HAIRPIN_DEG: f64 = 90.0;

/// Points of a drawn chain closer than this to the previous point kept are dropped before the
/// corner cutting ([`thin`]; the depth buffer's pixel).
pub const MIN_STEP_MM: f64 = 0.1;

/// `line` without the points closer than `min_step` to the last point kept; the two ends stay
/// (a closed chain stays closed). Where a level set passes close by a mesh vertex its crossings
/// on the edges around that vertex bunch up into steps of hundredths of a millimetre turning
/// every way: too small to see, but each is a corner [`smooth`] keeps and a tiny move for the
/// laser. A lone short step at a hairpin is kept (the steps before and after it are a full step
/// long, and the one after turns back from the one before by more than [`HAIRPIN_DEG`]): where
/// a contour ends in a cusp its turning step is often that short, and dropping it cut the tip
/// off, leaving the
/// recall's contour sample there with no line along it (all the misses left on the bunny and
/// the Buddha were such steps, 0.01–0.09 mm).
pub fn thin(line: &[DVec2], min_step: f64) -> Vec<DVec2> {
    let Some((&last, rest)) = line.split_last() else { return Vec::new() };
    let mut out: Vec<DVec2> = Vec::with_capacity(line.len());
    let cos_hairpin = HAIRPIN_DEG.to_radians().cos();
    let turns_back = |a: DVec2, b: DVec2| match (a.try_normalize(), b.try_normalize()) {
        (Some(u), Some(v)) => u.dot(v) < cos_hairpin,
        _ => false,
    };
    for (i, &p) in rest.iter().enumerate() {
        let keep = match out.as_slice() {
            [] => true,
            [.., q] if q.distance(p) >= min_step => true,
            [.., o, q] => {
                let next = line[i + 1];
                next.distance(p) >= min_step && o.distance(*q) >= min_step && turns_back(*q - *o, next - p)
            }
            [_] => false,
        };
        if keep {
            out.push(p);
        }
    }
    // The end replaces a kept point too close to it (but never the start).
    if out.len() >= 2 && out[out.len() - 1].distance(last) < min_step {
        out.pop();
    }
    out.push(last);
    out
}

/// `rounds` rounds of Chaikin corner cutting of `line`: each segment is replaced by the points at
/// 1/4 and 3/4 of it, except around vertices turning by more than [`KEEP_CORNER_DEG`] and at the
/// ends of an open chain, which stay where they are. A closed chain stays closed. Each round moves
/// a point by at most a quarter of its longer neighbouring segment.
pub fn smooth(line: &[DVec2], rounds: usize) -> Vec<DVec2> {
    let mut points = line.to_vec();
    for _ in 0..rounds {
        points = chaikin_round(&points);
    }
    points
}

fn chaikin_round(line: &[DVec2]) -> Vec<DVec2> {
    let n = line.len();
    if n < 3 {
        return line.to_vec();
    }
    let closed = is_closed(line);
    // The vertices of the polygon without the repeated end of a closed chain.
    let pts = if closed { &line[..n - 1] } else { line };
    let m = pts.len();
    let cos_keep = KEEP_CORNER_DEG.to_radians().cos();
    let keep = |i: usize| -> bool {
        if !closed && (i == 0 || i == m - 1) {
            return true;
        }
        let (a, b, c) = (pts[(i + m - 1) % m], pts[i], pts[(i + 1) % m]);
        match ((b - a).try_normalize(), (c - b).try_normalize()) {
            (Some(u), Some(v)) => u.dot(v) < cos_keep,
            _ => true,
        }
    };
    let mut out = Vec::with_capacity(2 * m + 1);
    let segments = if closed { m } else { m - 1 };
    for s in 0..segments {
        let (i, j) = (s, (s + 1) % m);
        let (a, b) = (pts[i], pts[j]);
        if keep(i) {
            out.push(a);
        }
        out.push(a.lerp(b, 0.25));
        out.push(a.lerp(b, 0.75));
        if !closed && j == m - 1 {
            out.push(b);
        }
    }
    if closed {
        let first = out[0];
        out.push(first);
    }
    out.dedup_by(|a, b| a.distance(*b) < 1e-12);
    out
}

/// Joins consecutive pieces of `pieces` (the visible parts of one chain, in order along it) whose
/// gap, from the end of one to the start of the next, is under `gap_mm`; when the first and the
/// last piece of a closed chain meet that way, they are joined too.
pub fn rejoin(pieces: Vec<Vec<DVec2>>, gap_mm: f64, closed: bool) -> Vec<Vec<DVec2>> {
    let mut out: Vec<Vec<DVec2>> = Vec::new();
    for piece in pieces {
        match out.last_mut() {
            Some(last) if last.last().unwrap().distance(piece[0]) < gap_mm => {
                let skip = usize::from(last.last().unwrap().distance(piece[0]) < 1e-9);
                last.extend_from_slice(&piece[skip..]);
            }
            _ => out.push(piece),
        }
    }
    if closed && out.len() >= 2 {
        let (head, tail) = (out[0][0], *out.last().unwrap().last().unwrap());
        if head.distance(tail) < gap_mm {
            let first = out.remove(0);
            let last = out.last_mut().unwrap();
            let skip = usize::from(head.distance(tail) < 1e-9);
            last.extend_from_slice(&first[skip..]);
        }
    } else if closed && out.len() == 1 {
        let line = &mut out[0];
        let (head, tail) = (line[0], *line.last().unwrap());
        if head.distance(tail) < gap_mm && head.distance(tail) > 1e-9 {
            line.push(head);
        }
    }
    out
}

/// `lines` without the open chains shorter than `min_open_mm` and the closed loops shorter than
/// `min_loop_mm` (plate length).
pub fn drop_crumbs(lines: Vec<Vec<DVec2>>, min_open_mm: f64, min_loop_mm: f64) -> Vec<Vec<DVec2>> {
    lines
        .into_iter()
        .filter(|l| {
            let length: f64 = l.windows(2).map(|w| w[0].distance(w[1])).sum();
            length >= if is_closed(l) { min_loop_mm } else { min_open_mm }
        })
        .collect()
}

/// Segments of many chains bucketed by grid cell, each with the chain it belongs to.
struct Buckets {
    segments: Vec<([DVec2; 2], usize)>,
    grid: CellGrid,
}

impl Buckets {
    fn new(chains: &[&[DVec2]], reach: f64) -> Buckets {
        let segments: Vec<([DVec2; 2], usize)> =
            chains.iter().enumerate().flat_map(|(c, line)| line.windows(2).map(move |w| ([w[0], w[1]], c))).collect();
        let r = DVec2::splat(reach);
        let boxes: Vec<(DVec2, DVec2)> = segments.iter().map(|([a, b], _)| (a.min(*b) - r, a.max(*b) + r)).collect();
        Buckets { grid: CellGrid::new(&boxes, reach.max(0.5)), segments }
    }

    /// The nearest point within `reach` of `p` on a segment of a chain other than `own`, with its
    /// distance.
    fn nearest(&self, p: DVec2, own: usize, reach: f64) -> Option<(DVec2, f64)> {
        let mut best: Option<(DVec2, f64)> = None;
        for &k in self.grid.at(p) {
            let ([a, b], c) = self.segments[k as usize];
            if c == own {
                continue;
            }
            let (d, q) = point_segment(p, a, b);
            if d <= reach && best.is_none_or(|(_, bd)| d < bd) {
                best = Some((q, d));
            }
        }
        best
    }
}

/// Extends each open chain of `lines` whose end lies within `reach_mm` of a segment of another
/// chain of `lines` or of `others` (and is not already within `touch_mm` of one) to that line,
/// and [`OVERSHOOT_MM`] beyond it, so the two cross. Returns the number of ends attached.
///
/// The point reached is the one the chain is heading for (`attach_target`): a slice that runs
/// into the silhouette at a right angle goes straight on into it; one that turns along the
/// silhouette, as a section of a rounded body does where it goes round the back (its last
/// millimetre gave way to the silhouette line), bends into it at about 45° instead of a hook at
/// right angles to its run. An end is never carried back over its own last segment.
pub fn attach_ends(lines: &mut [Vec<DVec2>], others: &[Vec<DVec2>], reach_mm: f64, touch_mm: f64) -> usize {
    let chains: Vec<&[DVec2]> = lines.iter().map(Vec::as_slice).chain(others.iter().map(Vec::as_slice)).collect();
    let buckets = Buckets::new(&chains, reach_mm);
    let mut extensions: Vec<(usize, bool, DVec2)> = Vec::new();
    for (c, line) in lines.iter().enumerate() {
        if line.len() < 2 || is_closed(line) {
            continue;
        }
        for at_start in [true, false] {
            let (p, inner) = if at_start { (line[0], line[1]) } else { (line[line.len() - 1], line[line.len() - 2]) };
            let Some(q) = attach_target(&buckets, p, (p - inner).normalize_or_zero(), c, reach_mm, touch_mm) else {
                continue;
            };
            let to = (q - p).normalize_or_zero();
            extensions.push((c, at_start, q + to * OVERSHOOT_MM));
        }
    }
    for &(c, at_start, q) in &extensions {
        if at_start {
            lines[c].insert(0, q);
        } else {
            lines[c].push(q);
        }
    }
    extensions.len()
}

/// Where the end `p` of chain `own`, heading `out` (unit, or zero), is carried to: `None` when
/// no other line lies within `reach` or one already lies within `touch`. The nearest point `q`
/// at distance `d` is the candidate; the point nearest to `p + d · out` (a look `d` ahead) is
/// taken instead when it lies within 60° of the heading and no farther than `2 d`, so the end
/// goes on in its own direction where the line it meets allows. Neither is taken more than 120°
/// back from the heading.
fn attach_target(buckets: &Buckets, p: DVec2, out: DVec2, own: usize, reach: f64, touch: f64) -> Option<DVec2> {
    let (q, d) = buckets.nearest(p, own, reach)?;
    if d < touch {
        return None;
    }
    if out != DVec2::ZERO {
        if let Some((ahead, _)) = buckets.nearest(p + out * d, own, reach) {
            let step = ahead - p;
            let length = step.length();
            if length >= touch && length <= 2.0 * d && step.dot(out) >= 0.5 * length {
                return Some(ahead);
            }
        }
    }
    ((q - p).dot(out) >= -0.5 * d).then_some(q)
}

/// Which chains of `lines` are specks: the connected groups of chains (two chains touch where
/// they cross or pass within `touch_mm`) that touch no chain of `fixed` (the silhouette, the
/// wireframe) and are shorter than `min_piece_mm` in all. On the plate such a group is a crumb
/// floating by itself (a scrap of a section between two occluders, a contour bit on a noisy
/// robe); lines that reach the rest of the drawing stay however short they are.
pub fn lone_specks(lines: &[Vec<DVec2>], fixed: &[Vec<DVec2>], touch_mm: f64, min_piece_mm: f64) -> Vec<bool> {
    let n = lines.len();
    let chains: Vec<&[DVec2]> = lines.iter().map(Vec::as_slice).chain(fixed.iter().map(Vec::as_slice)).collect();
    let groups = touching_groups(&chains, touch_mm);
    // Per group: its length and whether it holds a fixed chain.
    let mut length = vec![0.0; chains.len()];
    let mut anchored = vec![false; chains.len()];
    for (c, chain) in chains.iter().enumerate() {
        let g = groups[c] as usize;
        length[g] += chain.windows(2).map(|w| w[0].distance(w[1])).sum::<f64>();
        anchored[g] |= c >= n;
    }
    (0..n).map(|c| !anchored[groups[c] as usize] && length[groups[c] as usize] < min_piece_mm).collect()
}

/// For each chain, a group id (the smallest chain index of its group): chains are grouped when
/// a segment of one crosses or passes within `touch` of a segment of the other, transitively
/// (the plate-quality's pieces, at the level of whole chains).
pub fn touching_groups(chains: &[&[DVec2]], touch: f64) -> Vec<u32> {
    let segments: Vec<([DVec2; 2], u32)> = chains
        .iter()
        .enumerate()
        .flat_map(|(c, line)| line.windows(2).map(move |w| ([w[0], w[1]], c as u32)))
        .collect();
    let r = DVec2::splat(touch);
    let boxes: Vec<(DVec2, DVec2)> = segments.iter().map(|([a, b], _)| (a.min(*b) - r, a.max(*b) + r)).collect();
    let grid = CellGrid::new(&boxes, 2.0);
    let mut uf = UnionFind::new(chains.len());
    for list in grid.cells() {
        for (i, &s) in list.iter().enumerate() {
            let ([a, b], cs) = segments[s as usize];
            for &t in &list[i + 1..] {
                let ([c, d], ct) = segments[t as usize];
                if uf.find(cs) != uf.find(ct) && segments_touch(a, b, c, d, touch) {
                    uf.union(cs, ct);
                }
            }
        }
    }
    (0..chains.len() as u32).map(|c| uf.find(c)).collect()
}

/// Whether segments `ab` and `cd` cross or come within `touch` of each other.
fn segments_touch(a: DVec2, b: DVec2, c: DVec2, d: DVec2, touch: f64) -> bool {
    let side = |o: DVec2, p: DVec2, q: DVec2| (p - o).perp_dot(q - o);
    let (d1, d2, d3, d4) = (side(c, d, a), side(c, d, b), side(a, b, c), side(a, b, d));
    if d1 * d2 < 0.0 && d3 * d4 < 0.0 {
        return true;
    }
    let near = |p: DVec2, s: DVec2, e: DVec2| point_segment(p, s, e).0 <= touch;
    near(a, c, d) || near(b, c, d) || near(c, a, b) || near(d, a, b)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn length(l: &[DVec2]) -> f64 {
        l.windows(2).map(|w| w[0].distance(w[1])).sum()
    }

    #[test]
    fn smoothing_a_polygon_of_a_circle_brings_it_closer_to_the_circle_and_keeps_it_closed() {
        // A 12-gon of radius 10: its edge midpoints lie 0.34 inside the circle, its vertices on it.
        let poly: Vec<DVec2> = (0..=12)
            .map(|k| {
                let t = std::f64::consts::TAU * k as f64 / 12.0;
                DVec2::new(10.0 * t.cos(), 10.0 * t.sin())
            })
            .collect();
        let s = smooth(&poly, 3);
        assert!(is_closed(&s));
        assert!(s.len() > 8 * 12);
        // The largest turn between consecutive segments: 30° for the 12-gon, a few degrees after.
        let max_turn = |l: &[DVec2]| {
            l.windows(3)
                .map(|w| (w[1] - w[0]).normalize().angle_to((w[2] - w[1]).normalize()).abs().to_degrees())
                .fold(0.0, f64::max)
        };
        assert!(max_turn(&poly) > 29.0);
        assert!(max_turn(&s) < 5.0, "{}", max_turn(&s));
        for p in &s {
            assert!((p.length() - 10.0).abs() < 0.6, "{p}");
        }
    }

    /// A straight run with a bunch of points 0.01 mm apart zig-zagging by 0.02 mm in the middle
    /// thins to its 1 mm steps: no corner is left for the smoothing to keep.
    #[test]
    fn thinning_drops_the_bunched_points_and_keeps_the_ends() {
        let mut line: Vec<DVec2> = (0..=5).map(|k| DVec2::new(k as f64, 0.0)).collect();
        let zigzag = (1..10).map(|k| DVec2::new(5.0 + 0.01 * k as f64, if k % 2 == 0 { 0.02 } else { -0.02 }));
        line.extend(zigzag);
        line.extend((6..=10).map(|k| DVec2::new(k as f64, 0.0)));
        let thinned = thin(&line, MIN_STEP_MM);
        assert_eq!(thinned.len(), 11, "{thinned:?}");
        assert_eq!((thinned[0], thinned[10]), (line[0], *line.last().unwrap()));
        let max_turn =
            thinned.windows(3).map(|w| (w[1] - w[0]).angle_to(w[2] - w[1]).abs().to_degrees()).fold(0.0, f64::max);
        assert!(max_turn < 2.0, "{max_turn}");
        // A closed ring stays closed; a chain shorter than the step keeps its two ends.
        let ring = vec![DVec2::ZERO, DVec2::X, DVec2::ONE, DVec2::Y, DVec2::ZERO];
        assert_eq!(thin(&ring, MIN_STEP_MM), ring);
        let tiny = vec![DVec2::ZERO, DVec2::new(0.03, 0.0), DVec2::new(0.05, 0.0)];
        assert_eq!(thin(&tiny, MIN_STEP_MM), vec![DVec2::ZERO, DVec2::new(0.05, 0.0)]);
    }

    /// A hairpin whose turn is a 0.08 mm step (a contour's cusp): the step is kept, and after the
    /// smoothing a drawn segment within 0.1 mm of the step's middle still runs within 30° of it,
    /// as the recall asks; the same short step on a straight run is dropped.
    #[test]
    fn thinning_keeps_the_short_step_of_a_hairpin() {
        let step = [DVec2::new(5.0, 0.0), DVec2::new(5.0, 0.08)];
        let mut line: Vec<DVec2> = (0..=5).map(|k| DVec2::new(k as f64, 0.0)).collect();
        line.push(step[1]);
        line.extend((0..5).rev().map(|k| DVec2::new(k as f64, 0.08 + 0.1 * (5 - k) as f64)));
        let thinned = thin(&line, MIN_STEP_MM);
        assert_eq!(thinned, line, "nothing to drop");
        let drawn = smooth(&thinned, 2);
        let mid = (step[0] + step[1]) / 2.0;
        let along = drawn.windows(2).any(|w| {
            let d = (w[1] - w[0]).normalize();
            point_segment(mid, w[0], w[1]).0 < 0.1 && d.dot(DVec2::Y).abs() >= 30f64.to_radians().cos()
        });
        assert!(along, "no drawn segment along the tip step: {drawn:?}");
        let straight = vec![DVec2::ZERO, DVec2::X, DVec2::new(1.05, 0.02), DVec2::new(2.0, 0.0)];
        assert_eq!(thin(&straight, MIN_STEP_MM), vec![DVec2::ZERO, DVec2::X, DVec2::new(2.0, 0.0)]);
    }

    #[test]
    fn smoothing_keeps_sharp_corners_and_open_ends() {
        let square =
            vec![DVec2::ZERO, DVec2::new(10.0, 0.0), DVec2::new(10.0, 10.0), DVec2::new(0.0, 10.0), DVec2::ZERO];
        let s = smooth(&square, 2);
        for c in &square {
            assert!(s.iter().any(|p| p.distance(*c) < 1e-12), "corner {c} kept");
        }
        let open = vec![DVec2::ZERO, DVec2::new(5.0, 1.0), DVec2::new(10.0, 0.0)];
        let s = smooth(&open, 2);
        assert_eq!(s[0], open[0]);
        assert_eq!(*s.last().unwrap(), open[2]);
        assert!(length(&s) < length(&open));
    }

    #[test]
    fn rejoin_bridges_small_gaps_only_and_closes_a_loop() {
        let a = vec![DVec2::ZERO, DVec2::new(5.0, 0.0)];
        let b = vec![DVec2::new(5.2, 0.0), DVec2::new(10.0, 0.0)];
        let c = vec![DVec2::new(15.0, 0.0), DVec2::new(20.0, 0.0)];
        let out = rejoin(vec![a.clone(), b.clone(), c.clone()], 0.5, false);
        assert_eq!(out.len(), 2);
        assert_eq!(out[0].len(), 4);
        // A closed chain whose first and last pieces meet across a small gap is one piece.
        let d = vec![DVec2::new(10.0, 0.0), DVec2::new(10.0, 10.0), DVec2::new(0.0, 10.0), DVec2::new(0.0, 0.3)];
        let out = rejoin(vec![a, b, d], 0.5, true);
        assert_eq!(out.len(), 1, "{out:?}");
    }

    #[test]
    fn crumbs_are_dropped_by_their_kind() {
        let open = vec![DVec2::ZERO, DVec2::new(2.0, 0.0)];
        let ring = vec![DVec2::ZERO, DVec2::new(2.0, 0.0), DVec2::new(2.0, 2.0), DVec2::new(0.0, 2.0), DVec2::ZERO];
        let kept = drop_crumbs(vec![open.clone(), ring.clone()], 3.0, 9.0);
        assert!(kept.is_empty());
        let kept = drop_crumbs(vec![open, ring], 1.0, 9.0);
        assert_eq!(kept.len(), 1);
        assert_eq!(kept[0].len(), 2);
    }

    #[test]
    fn an_end_short_of_another_line_is_carried_across_it() {
        let mut lines = vec![vec![DVec2::new(0.0, 5.0), DVec2::new(9.4, 5.0)]];
        let wall = vec![vec![DVec2::new(10.0, 0.0), DVec2::new(10.0, 10.0)]];
        assert_eq!(attach_ends(&mut lines, &wall, 1.0, 0.05), 1);
        let end = *lines[0].last().unwrap();
        assert!((end.x - 10.0 - OVERSHOOT_MM).abs() < 1e-9 && (end.y - 5.0).abs() < 1e-9, "{end}");
        // A line running along a wall 1 mm off it bends into it ahead (at about 45°), not at
        // right angles to its run.
        let mut along = vec![vec![DVec2::new(0.0, 9.0), DVec2::new(5.0, 9.0)]];
        let wall = vec![vec![DVec2::new(-10.0, 10.0), DVec2::new(20.0, 10.0)]];
        assert_eq!(attach_ends(&mut along, &wall, 1.5, 0.05), 2);
        let end = *along[0].last().unwrap();
        assert!((end.x - 6.0).abs() < 0.05 && end.y > 10.0 && end.y < 10.05, "{end}");
        let start = along[0][0];
        assert!((start.x + 1.0).abs() < 0.05 && start.y > 10.0, "{start}");
        // Too far: left alone.
        let mut far = vec![vec![DVec2::new(0.0, 5.0), DVec2::new(8.0, 5.0)]];
        assert_eq!(attach_ends(&mut far, &wall, 1.0, 0.05), 0);
        assert_eq!(far[0].len(), 2);
    }

    #[test]
    fn only_lone_short_groups_are_specks() {
        let seg = |a: [f64; 2], b: [f64; 2]| vec![DVec2::from(a), DVec2::from(b)];
        let frame = vec![seg([0.0, 0.0], [100.0, 0.0])];
        let lines = vec![
            // Touches the frame: kept however short.
            seg([10.0, 0.03], [10.0, 5.0]),
            // Two 8.5 mm strokes crossing each other and nothing else: 17 mm, a speck.
            seg([30.0, 10.0], [36.0, 16.0]),
            seg([30.0, 16.0], [36.0, 10.0]),
            // Three 8 mm strokes in a chain, end to end within the touch: 24 mm, kept.
            seg([50.0, 10.0], [58.0, 10.0]),
            seg([58.04, 10.0], [66.0, 10.0]),
            seg([66.0, 10.0], [74.0, 10.0]),
            // A lone 5 mm stroke 0.1 mm off the frame: a speck.
            seg([80.0, 0.1], [85.0, 0.1]),
        ];
        let specks = lone_specks(&lines, &frame, 0.05, 20.0);
        assert_eq!(specks, vec![false, true, true, false, false, false, true]);
        assert_eq!(touching_groups(&[&lines[3], &lines[4], &lines[1]], 0.05), vec![0, 0, 2]);
    }
}
