//! How much of the shape's own lines the engraving draws: `contour_recall` and the outer
//! silhouette's coverage, measured independently of the path that makes the engraving.
//!
//! The reference is the occluding contour of the triangle mesh with its plain (unsmoothed)
//! area-weighted vertex normals, its visibility found by casting a ray from each sample towards
//! the eye through a BVH of the mesh (not the depth buffer of the hidden-line removal). Visible
//! runs of at least [`RecallOptions::min_chain_mm`] on the plate count, less the samples within
//! [`RecallOptions::boundary_mm`] of the outer boundary of the projected figure. A sample is
//! drawn when an engraved segment lies within [`RecallOptions::distance_mm`] of it and runs
//! within [`RecallOptions::angle_deg`] of the contour's own direction. Recall is the drawn length
//! over the total.
//!
//! The contour's own direction at a sample is that of the mesh step it lies on; on a step
//! shorter than [`RecallOptions::short_step_mm`] (the drawing's resolution,
//! [`super::shape::MIN_STEP_MM`]) the contour's course across it counts too: its chord on the
//! plate from [`RecallOptions::tangent_mm`] before the sample to as far after it along the
//! chain. Where a level set passes close by a mesh vertex its crossings of the edges around it
//! bunch into steps of hundredths of a millimetre that turn every way; the drawing drops them
//! ([`super::shape::thin`]), so a line drawn along the contour there ran 80–90° off such a
//! step's own direction, which is the mesh's noise. All the misses left on the Buddha in the
//! `grid` and `field` styles were such steps (0.01–0.09 mm long, within 0.04 mm of the engraved
//! contour); the chord alone, without the step's own direction, lost the tips of hairpin cusps
//! instead, where the short steps turn across the contour and the drawing keeps them.

use super::contours::view_vectors;
use super::index::SegmentIndex;
use super::iso::{level_sets, level_sets_of, vertex_normals};
use crate::mesh::bvh::Bvh;
use crate::mesh::Mesh;
use crate::view::project::Projector;
use glam::{DVec2, DVec3};
use rayon::prelude::*;
use serde::Serialize;

/// The definition's numbers (issue \[lines\]); lengths are plate mm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RecallOptions {
    /// Visible contour chains shorter than this do not count (3).
    pub min_chain_mm: f64,
    /// Samples this near the outer boundary of the figure are the silhouette's, not interior (1.5).
    pub boundary_mm: f64,
    /// An engraved line this near counts (1.0).
    pub distance_mm: f64,
    /// ... when it runs within this angle of the contour (30°).
    pub angle_deg: f64,
    /// Sample step along the contour (0.2).
    pub step_mm: f64,
    /// A mesh step of the contour shorter than this on the plate is below the drawing's
    /// resolution (0.1, [`super::shape::MIN_STEP_MM`]); see [`Self::tangent_mm`].
    pub short_step_mm: f64,
    /// The direction of a sample on a short step is the contour's chord over this far on either
    /// side of it along the chain, plate mm (0.2, the sample step; see the module docs).
    pub tangent_mm: f64,
    /// A sample's ray to the eye starts this far outside the fold (plate mm along the surface
    /// normal, which at a contour is across the line of sight) and this far towards the eye, so
    /// that it does not graze the facets it lies on (0.5).
    pub ray_skip_mm: f64,
}

impl Default for RecallOptions {
    fn default() -> Self {
        RecallOptions {
            min_chain_mm: 3.0,
            boundary_mm: 1.5,
            distance_mm: 1.0,
            angle_deg: 30.0,
            step_mm: 0.2,
            short_step_mm: 0.1,
            tangent_mm: 0.2,
            ray_skip_mm: 0.5,
        }
    }
}

/// The figures (serialised into the `pattern --json` report).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Recall {
    /// Drawn fraction of the visible interior occluding contour (`null` when there is none, as for
    /// a one-sided range map seen from its scan direction).
    pub contour_recall: Option<f64>,
    /// Length of the visible interior occluding contour (mm on the plate).
    pub contour_mm: f64,
    /// Drawn fraction of the outer silhouette (`null` without one).
    pub silhouette_recall: Option<f64>,
    /// Length of the outer silhouette (mm on the plate).
    pub silhouette_mm: f64,
}

/// Measures the recall figures of the `engraved` polylines (view coordinates) for `mesh` seen
/// through `projector`, whose projected figure has the outer boundary `silhouette` (closed
/// contours in view coordinates); see the module docs.
pub fn measure(
    mesh: &Mesh,
    projector: &Projector,
    silhouette: &[Vec<DVec2>],
    engraved: &[Vec<DVec2>],
    options: &RecallOptions,
) -> Recall {
    let drawn = SegmentIndex::of_polylines(engraved.iter().map(|l| l.as_slice()), options.distance_mm);
    let boundary_segments: Vec<[DVec2; 2]> =
        silhouette.iter().flat_map(|c| (0..c.len()).map(move |i| [c[i], c[(i + 1) % c.len()]])).collect();

    // The outer silhouette.
    let (mut sil_total, mut sil_drawn) = (0.0, 0.0);
    for [a, b] in &boundary_segments {
        let n = (a.distance(*b) / options.step_mm).ceil().max(1.0) as usize;
        for i in 0..n {
            let (p, q) = (a.lerp(*b, i as f64 / n as f64), a.lerp(*b, (i + 1) as f64 / n as f64));
            let l = p.distance(q);
            sil_total += l;
            if drawn.near((p + q) / 2.0, Some(*b - *a), options.distance_mm, options.angle_deg) {
                sil_drawn += l;
            }
        }
    }
    let boundary = SegmentIndex::new(boundary_segments, options.boundary_mm);

    // The interior occluding contour.
    let normals = vertex_normals(mesh, 0);
    let facing: Vec<f64> = normals.iter().zip(view_vectors(mesh, projector)).map(|(n, v)| n.dot(v)).collect();
    let chains = level_sets(mesh, &facing, &[0.0]);
    let chain_normals = level_sets_of(mesh, &facing, &[0.0], |i| normals[i as usize]);
    let bvh = Bvh::build(mesh);
    let camera = projector.camera;
    let eye_point = projector.eye_distance.map(|d| camera.center + camera.eye * d);
    let skip = options.ray_skip_mm / projector.scale;
    let far = 4.0 * camera.radius.max(1e-9) + eye_point.map_or(0.0, |e| e.distance(camera.center));
    let seen = |p: DVec3, n: DVec3| -> bool {
        let p = p + n.normalize_or_zero() * skip;
        let (dir, t_max) = match eye_point {
            None => (camera.eye, far),
            Some(e) => ((e - p).normalize_or_zero(), e.distance(p)),
        };
        if t_max <= skip {
            return true;
        }
        let origin = (p + dir * skip).as_vec3();
        !bvh.occluded(origin, dir.as_vec3(), 0.0, (t_max - skip) as f32, |_| false)
    };
    let (total, covered): (f64, f64) = chains
        .par_iter()
        .zip(&chain_normals)
        .map(|(chain, chain_normals)| {
            let plane = PlaneChain::new(chain.iter().map(|&p| projector.project(p).0).collect());
            let mut samples: Vec<Sample> = Vec::new();
            for (k, w) in chain.windows(2).enumerate() {
                let (pa, pb) = (w[0], w[1]);
                let (na, nb) = (chain_normals[k], chain_normals[k + 1]);
                let (sa, sb) = (plane.points[k], plane.points[k + 1]);
                let n = (sa.distance(sb) / options.step_mm).ceil().max(1.0) as usize;
                for i in 0..n {
                    let (t0, t1) = (i as f64 / n as f64, (i + 1) as f64 / n as f64);
                    let mid = pa.lerp(pb, (t0 + t1) / 2.0);
                    let l = sa.distance(sb) / n as f64;
                    if l > 0.0 {
                        let normal = na.lerp(nb, (t0 + t1) / 2.0);
                        let course = plane.course_of_step(k, plane.arc[k] + l * (i as f64 + 0.5), options);
                        samples.push(Sample {
                            at: projector.project(mid).0,
                            step: sb - sa,
                            course,
                            length: l,
                            visible: seen(mid, normal),
                        });
                    }
                }
            }
            // Visible runs long enough to count.
            let (mut total, mut covered) = (0.0, 0.0);
            let mut i = 0;
            while i < samples.len() {
                if !samples[i].visible {
                    i += 1;
                    continue;
                }
                let start = i;
                while i < samples.len() && samples[i].visible {
                    i += 1;
                }
                let run = &samples[start..i];
                if run.iter().map(|s| s.length).sum::<f64>() < options.min_chain_mm {
                    continue;
                }
                for s in run {
                    if boundary.near(s.at, None, options.boundary_mm, 90.0) {
                        continue;
                    }
                    total += s.length;
                    if s.is_drawn(&drawn, options) {
                        covered += s.length;
                    }
                }
            }
            (total, covered)
        })
        .reduce(|| (0.0, 0.0), |a, b| (a.0 + b.0, a.1 + b.1));
    let ratio = |drawn: f64, total: f64| (total > 0.0).then(|| drawn / total);
    Recall {
        contour_recall: ratio(covered, total),
        contour_mm: total,
        silhouette_recall: ratio(sil_drawn, sil_total),
        silhouette_mm: sil_total,
    }
}

/// A sample of a contour chain on the plate.
struct Sample {
    /// Its midpoint.
    at: DVec2,
    /// The mesh step it lies on.
    step: DVec2,
    /// On a step shorter than [`RecallOptions::short_step_mm`], the contour's chord across it.
    course: Option<DVec2>,
    /// Its length.
    length: f64,
    /// Whether the eye sees it.
    visible: bool,
}

impl Sample {
    /// Whether an engraved segment of `drawn` lies within [`RecallOptions::distance_mm`] of the
    /// sample and runs within [`RecallOptions::angle_deg`] of its step or of its course.
    fn is_drawn(&self, drawn: &SegmentIndex, options: &RecallOptions) -> bool {
        let along = |d: DVec2| drawn.near(self.at, Some(d), options.distance_mm, options.angle_deg);
        along(self.step) || self.course.is_some_and(along)
    }
}

/// A contour chain on the plate with the arc length at each of its points.
struct PlaneChain {
    points: Vec<DVec2>,
    arc: Vec<f64>,
    closed: bool,
}

impl PlaneChain {
    /// `points` (at least one) in order along the chain; closed when the last repeats the first.
    fn new(points: Vec<DVec2>) -> PlaneChain {
        let mut arc = Vec::with_capacity(points.len());
        let mut length = 0.0;
        for (i, p) in points.iter().enumerate() {
            if i > 0 {
                length += points[i - 1].distance(*p);
            }
            arc.push(length);
        }
        let closed = points.len() >= 4 && points[0].distance(points[points.len() - 1]) < 1e-12;
        PlaneChain { points, arc, closed }
    }

    /// The point at arc length `at`: clamped to the ends of an open chain, wrapped round a
    /// closed one.
    fn point_at(&self, at: f64) -> DVec2 {
        let (arc, points) = (&self.arc, &self.points);
        let total = arc[arc.len() - 1];
        let at = if self.closed && total > 0.0 { at.rem_euclid(total) } else { at.clamp(0.0, total) };
        if points.len() == 1 {
            return points[0];
        }
        // The segment holding `at`: from the last point at or before it.
        let k = arc.partition_point(|&a| a <= at).clamp(1, arc.len() - 1) - 1;
        let length = arc[k + 1] - arc[k];
        if length <= 0.0 {
            return points[k];
        }
        points[k].lerp(points[k + 1], (at - arc[k]) / length)
    }

    /// The chain's chord from `reach` before arc length `at` to `reach` after it; `None` when it
    /// closes on itself (round a loop no longer than twice the reach).
    fn course(&self, at: f64, reach: f64) -> Option<DVec2> {
        let chord = self.point_at(at + reach) - self.point_at(at - reach);
        (chord.length() > 1e-9).then_some(chord)
    }

    /// The course of a sample at arc length `at` on step `k` (from point `k` to `k + 1`): the
    /// chain's [`Self::course`] over [`RecallOptions::tangent_mm`] when the step is shorter than
    /// [`RecallOptions::short_step_mm`], below the drawing's resolution; `None` on a longer one.
    fn course_of_step(&self, k: usize, at: f64, options: &RecallOptions) -> Option<DVec2> {
        let step = self.points[k].distance(self.points[k + 1]);
        (step < options.short_step_mm).then(|| self.course(at, options.tangent_mm)).flatten()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A contour running along x with a 0.05 mm jog across it at x = 1 (the steps of a level set
    /// passing by a mesh vertex), and the same jog 0.5 mm long.
    fn jogged(jog: f64) -> PlaneChain {
        PlaneChain::new(vec![DVec2::new(0.0, 0.0), DVec2::new(1.0, 0.0), DVec2::new(1.0, jog), DVec2::new(2.0, jog)])
    }

    fn sample_on_the_jog(chain: &PlaneChain, options: &RecallOptions) -> Sample {
        let (a, b) = (chain.points[1], chain.points[2]);
        let step = b - a;
        let course = chain.course_of_step(1, chain.arc[1] + step.length() / 2.0, options);
        Sample { at: (a + b) / 2.0, step, course, length: step.length(), visible: true }
    }

    #[test]
    fn points_along_a_chain_are_clamped_on_an_open_one_and_wrap_round_a_closed_one() {
        let open = jogged(0.5);
        assert_eq!(open.arc, vec![0.0, 1.0, 1.5, 2.5]);
        assert_eq!(open.point_at(1.25), DVec2::new(1.0, 0.25));
        assert_eq!(open.point_at(-3.0), DVec2::new(0.0, 0.0));
        assert_eq!(open.point_at(9.0), DVec2::new(2.0, 0.5));
        let square = PlaneChain::new(vec![
            DVec2::new(0.0, 0.0),
            DVec2::new(1.0, 0.0),
            DVec2::new(1.0, 1.0),
            DVec2::new(0.0, 1.0),
            DVec2::new(0.0, 0.0),
        ]);
        assert!(square.closed && !open.closed);
        assert!(square.point_at(-0.5).distance(DVec2::new(0.0, 0.5)) < 1e-12);
        assert!(square.point_at(4.25).distance(DVec2::new(0.25, 0.0)) < 1e-12);
        // Round the corner at (1, 0): the chord from (0.8, 0) to (1, 0.2).
        let c = square.course(1.0, 0.2).unwrap();
        assert!(c.distance(DVec2::new(0.2, 0.2)) < 1e-12, "{c}");
        // A chord round the whole loop closes on itself.
        assert_eq!(square.course(1.0, 2.0), None);
    }

    #[test]
    fn a_short_jog_across_the_contour_counts_as_drawn_by_a_line_along_its_course() {
        let options = RecallOptions::default();
        let along_x = SegmentIndex::new(vec![[DVec2::new(0.0, 0.02), DVec2::new(2.0, 0.02)]], options.distance_mm);
        let along_y = SegmentIndex::new(vec![[DVec2::new(1.0, -1.0), DVec2::new(1.0, 1.0)]], options.distance_mm);
        let across = SegmentIndex::new(vec![[DVec2::new(0.3, -0.7), DVec2::new(1.7, 0.7)]], options.distance_mm);
        // The 0.05 mm jog: the line along the contour draws it (its course runs along x,
        // within 15° here), and so does a line along the jog itself; one at 45° to both does not.
        let short = jogged(0.05);
        let s = sample_on_the_jog(&short, &options);
        let course = s.course.expect("a 0.05 mm step has a course");
        assert!(course.angle_to(DVec2::X).abs() < 15f64.to_radians(), "{course}");
        assert!(s.is_drawn(&along_x, &options));
        assert!(s.is_drawn(&along_y, &options));
        assert!(!s.is_drawn(&across, &options));
        // A 0.5 mm jog is drawn where the contour goes: along it, not along x.
        let long = jogged(0.5);
        let s = sample_on_the_jog(&long, &options);
        assert_eq!(s.course, None);
        assert!(!s.is_drawn(&along_x, &options));
        assert!(s.is_drawn(&along_y, &options));
    }
}
