//! A uniform grid over 2D segments: "is there a segment within `d` mm of this point, running
//! within `θ` of this direction?" — the query behind de-duplication (a contour along a wireframe
//! edge), the silhouette's overlap with contours, and the recall figures.
//!
//! The grid is dense ([`CellGrid`]: one flat list of ids per cell over the segments' bounding
//! box, built in two passes), not a hash map of cells: the lookups are the inner loop of the
//! de-duplication and of the recall, and hashing each query point's cell was a fifth to a third
//! of the lines' time.

use crate::view::outline::point_segment;
use glam::DVec2;

/// A dense grid of square cells over a set of boxes, each cell listing the ids of the boxes that
/// touch it (compressed rows: `start[c]..start[c + 1]` into `items`).
#[derive(Debug, Clone, Default)]
pub struct CellGrid {
    origin: DVec2,
    cell: f64,
    nx: usize,
    ny: usize,
    start: Vec<u32>,
    items: Vec<u32>,
}

/// A grid never has more cells than this; the cells grow (doubling) until it fits.
const MAX_CELLS: usize = 4 << 20;

impl CellGrid {
    /// The grid over `boxes` (`(min, max)` corners, id = index) with cells of `cell` mm, or larger
    /// when the boxes span more than `MAX_CELLS` such cells. Boxes with non-finite corners are
    /// left out.
    pub fn new(boxes: &[(DVec2, DVec2)], cell: f64) -> CellGrid {
        let finite = |b: &(DVec2, DVec2)| b.0.is_finite() && b.1.is_finite();
        let (lo, hi) = boxes
            .iter()
            .filter(|b| finite(b))
            .fold((DVec2::INFINITY, DVec2::NEG_INFINITY), |(lo, hi), b| (lo.min(b.0), hi.max(b.1)));
        if !(lo.is_finite() && hi.is_finite()) {
            return CellGrid { cell: cell.max(1e-9), start: vec![0], ..CellGrid::default() };
        }
        let mut cell = cell.max(1e-9);
        let dims = |cell: f64| {
            let d = (hi - lo) / cell;
            (d.x.floor() as usize + 1, d.y.floor() as usize + 1)
        };
        while dims(cell).0.saturating_mul(dims(cell).1) > MAX_CELLS {
            cell *= 2.0;
        }
        let (nx, ny) = dims(cell);
        let mut grid = CellGrid { origin: lo, cell, nx, ny, start: vec![0; nx * ny + 1], items: Vec::new() };
        for b in boxes.iter().filter(|b| finite(b)) {
            let ([i0, j0], [i1, j1]) = grid.range(b);
            for j in j0..=j1 {
                for i in i0..=i1 {
                    grid.start[j * nx + i + 1] += 1;
                }
            }
        }
        for c in 0..nx * ny {
            grid.start[c + 1] += grid.start[c];
        }
        let mut fill = grid.start.clone();
        grid.items = vec![0; grid.start[nx * ny] as usize];
        for (k, b) in boxes.iter().enumerate().filter(|(_, b)| finite(b)) {
            let ([i0, j0], [i1, j1]) = grid.range(b);
            for j in j0..=j1 {
                for i in i0..=i1 {
                    let c = j * nx + i;
                    grid.items[fill[c] as usize] = k as u32;
                    fill[c] += 1;
                }
            }
        }
        grid
    }

    /// The cell column and row of `p`, clamped to the grid.
    fn clamped(&self, p: DVec2) -> [usize; 2] {
        let d = (p - self.origin) / self.cell;
        [(d.x.max(0.0) as usize).min(self.nx - 1), (d.y.max(0.0) as usize).min(self.ny - 1)]
    }

    fn range(&self, b: &(DVec2, DVec2)) -> ([usize; 2], [usize; 2]) {
        (self.clamped(b.0), self.clamped(b.1))
    }

    /// The ids of the boxes touching each cell, cell by cell (empty cells included).
    pub fn cells(&self) -> impl Iterator<Item = &[u32]> + '_ {
        self.start.windows(2).map(|w| &self.items[w[0] as usize..w[1] as usize])
    }

    /// The ids of the boxes touching the cell of `p` (none outside the grid).
    pub fn at(&self, p: DVec2) -> &[u32] {
        let d = (p - self.origin) / self.cell;
        if !(d.x >= 0.0 && d.y >= 0.0) {
            return &[];
        }
        let (i, j) = (d.x as usize, d.y as usize);
        if i >= self.nx || j >= self.ny {
            return &[];
        }
        let c = j * self.nx + i;
        &self.items[self.start[c] as usize..self.start[c + 1] as usize]
    }
}

/// Segments bucketed by the grid cells their bounding boxes (grown by the query radius) touch.
#[derive(Debug, Clone)]
pub struct SegmentIndex {
    reach: f64,
    segments: Vec<[DVec2; 2]>,
    grid: CellGrid,
}

impl SegmentIndex {
    /// Indexes `segments` for queries of radius at most `reach` mm (cells of `max(reach, 0.5)` mm).
    pub fn new(segments: Vec<[DVec2; 2]>, reach: f64) -> SegmentIndex {
        let r = DVec2::splat(reach);
        let boxes: Vec<(DVec2, DVec2)> = segments.iter().map(|s| (s[0].min(s[1]) - r, s[0].max(s[1]) + r)).collect();
        let grid = CellGrid::new(&boxes, reach.max(0.5));
        SegmentIndex { reach, segments, grid }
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
        let list = self.grid.at(p);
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

    /// The dense grid lists each box in exactly the cells it touches, finds nothing outside,
    /// and grows its cells instead of its memory for a huge extent.
    #[test]
    fn the_cell_grid_lists_each_box_in_the_cells_it_touches() {
        let boxes = vec![
            (DVec2::new(0.0, 0.0), DVec2::new(0.9, 0.9)),
            (DVec2::new(2.5, 0.2), DVec2::new(3.4, 1.4)),
            (DVec2::new(f64::NAN, 0.0), DVec2::new(1.0, 1.0)),
        ];
        let grid = CellGrid::new(&boxes, 1.0);
        assert_eq!(grid.at(DVec2::new(0.5, 0.5)), &[0]);
        assert_eq!(grid.at(DVec2::new(3.0, 1.2)), &[1]);
        assert!(grid.at(DVec2::new(1.5, 0.5)).is_empty());
        assert!(grid.at(DVec2::new(-0.1, 0.5)).is_empty() && grid.at(DVec2::new(9.0, 0.5)).is_empty());
        assert!(grid.at(DVec2::new(f64::NAN, 0.5)).is_empty());
        let far = CellGrid::new(&[(DVec2::ZERO, DVec2::ONE), (DVec2::splat(1e7), DVec2::splat(1e7 + 1.0))], 0.5);
        assert!(far.nx * far.ny <= MAX_CELLS);
        assert_eq!(far.at(DVec2::splat(0.5)), &[0]);
        assert!(CellGrid::new(&[], 0.5).at(DVec2::ZERO).is_empty());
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
        let kept = remove_covered(std::slice::from_ref(&ring), &index, 0.1, 10.0, 0.25);
        assert_eq!(kept.len(), 1, "{kept:?}");
        let piece = &kept[0];
        assert!((polyline_length(piece) - 34.0).abs() < 0.3, "{}", polyline_length(piece));
        assert_eq!(piece.len(), 6, "{piece:?}");
        assert!(piece[0].x == 10.0 && (piece[0].y - 8.0).abs() < 0.3);
        assert!(piece.contains(&DVec2::new(0.0, 0.0)) && piece.contains(&DVec2::new(0.0, 10.0)));
        // Nothing covered: the ring comes back as it was, still closed.
        let far = SegmentIndex::new(vec![[DVec2::new(50.0, 0.0), DVec2::new(50.0, 10.0)]], 0.5);
        assert_eq!(remove_covered(std::slice::from_ref(&ring), &far, 0.1, 10.0, 0.25), vec![ring]);
    }
}
