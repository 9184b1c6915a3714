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
            // Samples of the chain on the plate: (midpoint, direction, length, visible).
            let mut samples: Vec<(DVec2, DVec2, f64, bool)> = Vec::new();
            for (k, w) in chain.windows(2).enumerate() {
                let (pa, pb) = (w[0], w[1]);
                let (na, nb) = (chain_normals[k], chain_normals[k + 1]);
                let (sa, sb) = (projector.project(pa).0, projector.project(pb).0);
                let n = (sa.distance(sb) / options.step_mm).ceil().max(1.0) as usize;
                for i in 0..n {
                    let (t0, t1) = (i as f64 / n as f64, (i + 1) as f64 / n as f64);
                    let mid = pa.lerp(pb, (t0 + t1) / 2.0);
                    let l = sa.distance(sb) / n as f64;
                    if l > 0.0 {
                        let normal = na.lerp(nb, (t0 + t1) / 2.0);
                        samples.push((projector.project(mid).0, sb - sa, l, seen(mid, normal)));
                    }
                }
            }
            // Visible runs long enough to count.
            let (mut total, mut covered) = (0.0, 0.0);
            let mut i = 0;
            while i < samples.len() {
                if !samples[i].3 {
                    i += 1;
                    continue;
                }
                let start = i;
                while i < samples.len() && samples[i].3 {
                    i += 1;
                }
                let run = &samples[start..i];
                if run.iter().map(|s| s.2).sum::<f64>() < options.min_chain_mm {
                    continue;
                }
                for &(p, d, l, _) in run {
                    if boundary.near(p, None, options.boundary_mm, 90.0) {
                        continue;
                    }
                    total += l;
                    if drawn.near(p, Some(d), options.distance_mm, options.angle_deg) {
                        covered += l;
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
