//! A uniform grid over 2D segments: "is there a segment within `d` mm of this point, running
//! within `θ` of this direction?" — the query behind de-duplication (a contour along a wireframe
//! edge), the silhouette's overlap with contours, and the recall figures.

use crate::view::outline::point_segment;
use glam::DVec2;
use std::collections::HashMap;

/// Segments bucketed by the grid cells their bounding boxes (grown by the query radius) touch.
#[derive(Debug, Clone)]
pub struct SegmentIndex {
    cell: f64,
    reach: f64,
    segments: Vec<[DVec2; 2]>,
    cells: HashMap<(i64, i64), Vec<u32>>,
}

impl SegmentIndex {
    /// Indexes `segments` for queries of radius at most `reach` mm (cells of `max(reach, 0.5)` mm).
    pub fn new(segments: Vec<[DVec2; 2]>, reach: f64) -> SegmentIndex {
        let cell = reach.max(0.5);
        let mut cells: HashMap<(i64, i64), Vec<u32>> = HashMap::new();
        for (k, s) in segments.iter().enumerate() {
            let lo = s[0].min(s[1]) - DVec2::splat(reach);
            let hi = s[0].max(s[1]) + DVec2::splat(reach);
            let (i0, j0) = ((lo.x / cell).floor() as i64, (lo.y / cell).floor() as i64);
            let (i1, j1) = ((hi.x / cell).floor() as i64, (hi.y / cell).floor() as i64);
            // A very long segment still only lands in the cells of its box (fine for the short
            // segments of chains; a long one costs its box).
            for i in i0..=i1 {
                for j in j0..=j1 {
                    cells.entry((i, j)).or_default().push(k as u32);
                }
            }
        }
        SegmentIndex { cell, reach, segments, cells }
    }

    /// The segments of all polylines (consecutive point pairs).
    pub fn of_polylines<'a>(lines: impl IntoIterator<Item = &'a [DVec2]>, reach: f64) -> SegmentIndex {
        let segments = lines.into_iter().flat_map(|l| l.windows(2).map(|w| [w[0], w[1]])).collect();
        SegmentIndex::new(segments, reach)
    }

    /// Whether a segment lies within `distance` (≤ the reach) of `p` and, when `direction` is
    /// given (any length > 0), runs within `max_angle_deg` of it (either way along).
    pub fn near(&self, p: DVec2, direction: Option<DVec2>, distance: f64, max_angle_deg: f64) -> bool {
        debug_assert!(distance <= self.reach + 1e-12);
        let key = ((p.x / self.cell).floor() as i64, (p.y / self.cell).floor() as i64);
        let Some(list) = self.cells.get(&key) else { return false };
        let cos_max = max_angle_deg.to_radians().cos();
        let dir = direction.and_then(|d| d.try_normalize());
        list.iter().any(|&k| {
            let [a, b] = self.segments[k as usize];
            if point_segment(p, a, b).0 > distance {
                return false;
            }
            match dir {
                None => true,
                Some(d) => (b - a).try_normalize().is_some_and(|s| s.dot(d).abs() >= cos_max),
            }
        })
    }
}

/// The parts of `lines` that are not within `distance` of a segment of `index` running within
/// `max_angle_deg` of them: each segment is cut into steps of at most `step` mm, and a step is
/// dropped when its midpoint is covered. What is left is returned as polylines through the
/// original vertices (a new point only where a covered run starts or ends). A closed line whose
/// covered part does not include its seam comes back as one piece across the seam.
pub fn remove_covered(
    lines: &[Vec<DVec2>],
    index: &SegmentIndex,
    distance: f64,
    max_angle_deg: f64,
    step: f64,
) -> Vec<Vec<DVec2>> {
    let mut out = Vec::new();
    let mut covered: Vec<bool> = Vec::new();
    for line in lines {
        let first_out = out.len();
        let mut current: Vec<DVec2> = Vec::new();
        for w in line.windows(2) {
            let (a, b) = (w[0], w[1]);
            let n = (a.distance(b) / step).ceil().max(1.0) as usize;
            let at = |i: usize| a.lerp(b, i as f64 / n as f64);
            covered.clear();
            covered.extend((0..n).map(|i| index.near((at(i) + at(i + 1)) / 2.0, Some(b - a), distance, max_angle_deg)));
            for i in 0..n {
                if covered[i] {
                    if current.len() >= 2 {
                        out.push(std::mem::take(&mut current));
                    }
                    current.clear();
                    continue;
                }
                if current.is_empty() {
                    current.push(at(i));
                }
                // A point where the step ends the segment or the next step is covered.
                if i + 1 == n || covered[i + 1] {
                    current.push(at(i + 1));
                }
            }
        }
        let closed = line.len() >= 4 && line[0].distance(line[line.len() - 1]) < 1e-9;
        if current.len() >= 2 {
            if closed && out.len() > first_out && out[first_out][0].distance(line[0]) < 1e-12 {
                // Both sides of the seam are kept: the last piece continues into the first.
                let head = std::mem::take(&mut out[first_out]);
                current.extend_from_slice(&head[1..]);
                out[first_out] = current;
            } else {
                out.push(current);
            }
        }
    }
    out
}

/// Plate length of a polyline.
pub fn polyline_length(line: &[DVec2]) -> f64 {
    line.windows(2).map(|w| w[0].distance(w[1])).sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_line_along_an_indexed_segment_is_removed_and_a_crossing_one_kept() {
        let index = SegmentIndex::new(vec![[DVec2::new(0.0, 0.0), DVec2::new(10.0, 0.0)]], 1.0);
        let along = vec![DVec2::new(-5.0, 0.03), DVec2::new(5.0, 0.03)];
        let kept = remove_covered(&[along], &index, 0.05, 10.0, 0.25);
        // Only the part before x = 0 (plus the end cap within 0.05 mm) survives.
        assert_eq!(kept.len(), 1);
        let len = polyline_length(&kept[0]);
        assert!((4.75..=5.0).contains(&len), "{len}");
        let across = vec![DVec2::new(5.0, -3.0), DVec2::new(5.0, 3.0)];
        let kept = remove_covered(&[across], &index, 0.05, 10.0, 0.25);
        assert!((polyline_length(&kept.concat()) - 6.0).abs() < 1e-9);
        assert!(index.near(DVec2::new(3.0, 0.9), None, 1.0, 90.0));
        assert!(!index.near(DVec2::new(3.0, 0.9), Some(DVec2::Y), 1.0, 30.0));
    }

    /// A square ring (closed, seam at its first corner) with one side covered comes back as one
    /// open piece through the seam, through the square's own corners, not resampled.
    #[test]
    fn a_closed_ring_cut_on_one_side_stays_one_piece_across_its_seam() {
        let ring = vec![
            DVec2::new(0.0, 0.0),
            DVec2::new(10.0, 0.0),
            DVec2::new(10.0, 10.0),
            DVec2::new(0.0, 10.0),
            DVec2::new(0.0, 0.0),
        ];
        // Covers the middle of the side from (10, 0) to (10, 10).
        let index = SegmentIndex::new(vec![[DVec2::new(10.0, 2.0), DVec2::new(10.0, 8.0)]], 0.5);
        let kept = remove_covered(&[ring.clone()], &index, 0.1, 10.0, 0.25);
        assert_eq!(kept.len(), 1, "{kept:?}");
        let piece = &kept[0];
        assert!((polyline_length(piece) - 34.0).abs() < 0.3, "{}", polyline_length(piece));
        assert_eq!(piece.len(), 6, "{piece:?}");
        assert!(piece[0].x == 10.0 && (piece[0].y - 8.0).abs() < 0.3);
        assert!(piece.contains(&DVec2::new(0.0, 0.0)) && piece.contains(&DVec2::new(0.0, 10.0)));
        // Nothing covered: the ring comes back as it was, still closed.
        let far = SegmentIndex::new(vec![[DVec2::new(50.0, 0.0), DVec2::new(50.0, 10.0)]], 0.5);
        assert_eq!(remove_covered(&[ring.clone()], &far, 0.1, 10.0, 0.25), vec![ring]);
    }
}
