//! 2D line art → ordered laser strokes: the fewest laser-on runs, short travel between them.
//!
//! [`plan`] runs the stages: [`strokes::build_graph`] (weld, drop duplicates and overlaps),
//! [`strokes::euler_strokes`] (exactly max(1, k/2) trails per component with k odd nodes),
//! [`order::order_strokes`] (nearest neighbour, then 2-opt / Or-opt) for the engraving, and
//! [`order::order_cuts`] for the cut contours (inner before outer, after the engraving).
//! [`estimate`] models GRBL's planner for the job time.
//!
//! Coordinates here are machine millimetres (x right, y away from the operator).
//! [`to_machine_frame`] maps a pattern in its SVG frame (y down) onto the bed.

pub mod estimate;
pub mod order;
pub mod strokes;

use crate::pattern::{bounds_of, Pattern, Polyline};
use glam::DVec2;
use std::time::Instant;

/// Weld tolerance for segment end points, mm (issue [plan-gcode]).
pub const DEFAULT_WELD_TOLERANCE_MM: f64 = 0.01;

/// Default time budget of the local improvement, ms (`--plan-budget-ms`).
pub const DEFAULT_BUDGET_MS: u64 = 200;

/// Options of [`plan`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanOptions {
    /// End points closer than this (mm) are one node.
    pub weld_tolerance_mm: f64,
    /// Budget of the local improvement in ms (deterministic: see [`order`]); 0 = nearest neighbour only.
    pub budget_ms: u64,
    /// Where the head is when the job starts (mm).
    pub origin: DVec2,
}

impl Default for PlanOptions {
    fn default() -> Self {
        Self { weld_tolerance_mm: DEFAULT_WELD_TOLERANCE_MM, budget_ms: DEFAULT_BUDGET_MS, origin: DVec2::ZERO }
    }
}

/// The planned strokes of one plate, in drawing order, each oriented as it is drawn.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Plan {
    /// Engrave strokes (closed ones start and end at their first point).
    pub engrave: Vec<Polyline>,
    /// Cut contours, in cutting order, after the engraving.
    pub cut: Vec<Polyline>,
    /// What the planner did.
    pub report: PlanReport,
}

/// Counts and lengths from [`plan`].
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct PlanReport {
    /// Input segments, engrave and cut.
    pub segments_in: usize,
    /// The engrave graph (welds, drops).
    pub graph: strokes::GraphReport,
    /// The Euler decomposition of the engrave graph.
    pub strokes: strokes::StrokeReport,
    /// The engrave stroke order.
    pub order: order::OrderReport,
    /// Cut contours kept.
    pub cut_contours: usize,
    /// Engraved length (one pass), mm.
    pub engrave_mm: f64,
    /// Cut length (one pass), mm.
    pub cut_mm: f64,
    /// Wall-clock seconds the planning took.
    pub seconds: f64,
}

impl Plan {
    /// `[xmin, ymin, xmax, ymax]` of everything drawn, `None` if nothing is.
    pub fn bounds(&self) -> Option<[f64; 4]> {
        bounds_of(self.engrave.iter().chain(&self.cut).flat_map(|p| p.points.iter().copied()))
    }
}

/// Plans a pattern (machine frame): engrave strokes first, then the cut contours. Deterministic for
/// a given pattern and options.
pub fn plan(pattern: &Pattern, options: &PlanOptions) -> Plan {
    let t0 = Instant::now();
    let segments: Vec<[DVec2; 2]> = pattern.engrave.iter().flat_map(|p| p.segments()).collect();
    let (graph, graph_report) = strokes::build_graph(&segments, options.weld_tolerance_mm);
    let (trails, stroke_report) = strokes::euler_strokes(&graph);
    let (engrave, order_report) = order::order_strokes(&trails, options.origin, options.budget_ms);
    let after_engrave =
        engrave.last().map_or(options.origin, |s| if s.closed { s.points[0] } else { s.points[s.points.len() - 1] });
    let contours: Vec<Polyline> =
        pattern.cut.iter().filter_map(|c| clean_contour(c, options.weld_tolerance_mm)).collect();
    let cut = order::order_cuts(&contours, after_engrave);
    let report = PlanReport {
        segments_in: pattern.segment_count(),
        graph: graph_report,
        strokes: stroke_report,
        order: order_report,
        cut_contours: cut.len(),
        engrave_mm: graph.length(),
        cut_mm: cut.iter().map(Polyline::length).sum(),
        seconds: t0.elapsed().as_secs_f64(),
    };
    Plan { engrave, cut, report }
}

/// A cut contour without repeated points (closer than `tol`) and without a repeated closing point;
/// `None` if fewer than two points remain. A closed contour of two points becomes an open segment.
fn clean_contour(c: &Polyline, tol: f64) -> Option<Polyline> {
    let mut points: Vec<DVec2> = Vec::with_capacity(c.points.len());
    for &p in c.points.iter().filter(|p| p.is_finite()) {
        if points.last().is_none_or(|q: &DVec2| q.distance(p) >= tol) {
            points.push(p);
        }
    }
    let mut closed = c.closed;
    if points.len() >= 2 && points[0].distance(points[points.len() - 1]) < tol {
        points.pop();
        closed = true;
    }
    match points.len() {
        0 | 1 => None,
        2 => Some(Polyline::open(points)),
        _ => Some(Polyline { points, closed }),
    }
}

/// Maps a pattern from its SVG frame (y down from the plate's top edge) onto the machine bed
/// (y up): `(x, y) → (x, plate_height_mm − y)`. The engraved plate then reads like the SVG on screen
/// with the machine origin at the plate's bottom-left corner.
pub fn to_machine_frame(pattern: &Pattern, plate_height_mm: f64) -> Pattern {
    let map = |lines: &[Polyline]| -> Vec<Polyline> {
        lines
            .iter()
            .map(|l| Polyline {
                points: l.points.iter().map(|p| DVec2::new(p.x, plate_height_mm - p.y)).collect(),
                closed: l.closed,
            })
            .collect()
    };
    Pattern { engrave: map(&pattern.engrave), cut: map(&pattern.cut) }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A closed quad grid on a torus seen from 50° above, orthographically: an n × m grid of nodes
    /// with wrap-around edges in both directions, so every node has degree 4.
    pub(crate) fn torus_grid(n: usize, m: usize) -> Pattern {
        let node = |i: usize, j: usize| {
            // Offset angles: no tube ring may project edge-on (onto one line).
            let (u, v) = (
                (i as f64 + 0.37) / n as f64 * std::f64::consts::TAU,
                (j as f64 + 0.21) / m as f64 * std::f64::consts::TAU,
            );
            let (x, y, z) = ((40.0 + 15.0 * v.cos()) * u.cos(), (40.0 + 15.0 * v.cos()) * u.sin(), 15.0 * v.sin());
            let a = 50f64.to_radians();
            DVec2::new(100.0 + x, 100.0 + y * a.cos() - z * a.sin())
        };
        let mut engrave = Vec::new();
        for i in 0..n {
            for j in 0..m {
                engrave.push(Polyline::open(vec![node(i, j), node((i + 1) % n, j)]));
                engrave.push(Polyline::open(vec![node(i, j), node(i, (j + 1) % m)]));
            }
        }
        Pattern { engrave, cut: Vec::new() }
    }

    #[test]
    fn torus_quad_grid_is_one_closed_stroke() {
        let p = torus_grid(24, 12);
        let plan = plan(&p, &PlanOptions::default());
        assert_eq!(plan.report.strokes.odd_nodes, 0);
        assert_eq!(plan.engrave.len(), 1);
        assert!(plan.engrave[0].closed);
        assert_eq!(plan.engrave[0].segments().count(), 2 * 24 * 12);
        // Zero travel between strokes: the only laser-off move is from the origin to the start.
        let start = plan.engrave[0].points[0];
        assert!((plan.report.order.travel_mm - start.length()).abs() < 1e-9);
    }

    #[test]
    fn machine_frame_flips_y_about_the_plate() {
        let p =
            Pattern { engrave: vec![Polyline::open(vec![DVec2::new(1.0, 2.0), DVec2::new(3.0, 190.0)])], cut: vec![] };
        let m = to_machine_frame(&p, 200.0);
        assert_eq!(m.engrave[0].points, vec![DVec2::new(1.0, 198.0), DVec2::new(3.0, 10.0)]);
    }

    #[test]
    fn cut_contours_are_cleaned() {
        let c = Polyline::open(vec![
            DVec2::ZERO,
            DVec2::new(0.001, 0.0),
            DVec2::new(5.0, 0.0),
            DVec2::new(5.0, 5.0),
            DVec2::new(0.0, 0.0),
        ]);
        let cleaned = clean_contour(&c, 0.01).unwrap();
        assert!(cleaned.closed);
        assert_eq!(cleaned.points.len(), 3);
        assert!(clean_contour(&Polyline::closed(vec![DVec2::ZERO, DVec2::new(0.001, 0.0)]), 0.01).is_none());
    }
}
