//! The line styles beside the paper's U/V grid: `slices` (planar sections across the up axis,
//! evenly spaced on the plate) and `depth` (lines of constant depth from the viewer: a contour
//! map of the surface). Both are level sets of a linear function of position, at levels `spacing`
//! plate mm apart, extracted by [`super::iso::level_sets`].

use super::iso::level_sets;
use crate::error::{Error, Result};
use crate::mesh::Mesh;
use crate::view::project::Projector;
use glam::DVec3;

/// Most level lines one style may make on a plate (`--spacing` finer than the figure's extent
/// over this is refused).
pub const MAX_STYLE_LINES: usize = 1000;

/// Levels `spacing` apart covering `[lo, hi]`, the leftover shared equally by both ends (so the
/// lines sit symmetrically on the figure). Errors (input) for a spacing that is not positive or
/// would make more than [`MAX_STYLE_LINES`] levels; `what` names the range in the message.
pub fn levels(lo: f64, hi: f64, spacing: f64, what: &str) -> Result<Vec<f64>> {
    if !(spacing.is_finite() && spacing > 0.0) {
        return Err(Error::input(format!("--spacing must be > 0 mm, got {spacing}")));
    }
    let span = (hi - lo).max(0.0);
    let n = (span / spacing).floor();
    if n + 1.0 > MAX_STYLE_LINES as f64 {
        return Err(Error::input(format!(
            "--spacing {spacing}: {what} over {span:.1} mm would make {} lines, more than the limit of \
             {MAX_STYLE_LINES}; use a larger spacing",
            n as u64 + 1
        )));
    }
    let first = lo + (span - n * spacing) / 2.0;
    Ok((0..=n as usize).map(|k| first + k as f64 * spacing).collect())
}

/// Sections of `mesh` across `up` (model direction), `spacing` plate mm apart, their planes
/// tilted by `tilt_deg` about the picture's horizontal, top edge towards the viewer. A section
/// whose plane holds the line of sight projects to a straight line, so untilted rings seen
/// from level (elevation 0) would all be straight; tilted, each ring is drawn as the curve it
/// makes across the surface, as if seen from `tilt_deg` above. The levels are scaled by
/// `1 / cos(tilt)`, so that on a surface facing the viewer the rings are `spacing` apart.
pub fn slices(
    mesh: &Mesh,
    projector: &Projector,
    up: DVec3,
    tilt_deg: f64,
    spacing: f64,
    smoothing_rounds: usize,
) -> Result<Vec<Vec<DVec3>>> {
    let c = projector.camera.center;
    let eye = projector.camera.eye;
    // The up axis without its component along the line of sight, then tilted towards the eye.
    let level_up = (up - eye * up.dot(eye)).try_normalize().unwrap_or(projector.camera.up);
    let t = tilt_deg.to_radians();
    let normal = (level_up * t.cos() + eye * t.sin()) / t.cos();
    let values: Vec<f64> = mesh.points.iter().map(|p| projector.scale * (p.as_dvec3() - c).dot(normal)).collect();
    level_lines(mesh, &smooth_field(mesh, values, smoothing_rounds), spacing, "the height")
}

/// Lines of constant depth from the viewer, `spacing` plate mm apart (in the projector's depth,
/// which is plate mm for the orthographic projection and near the centre for the perspective).
pub fn depth_lines(
    mesh: &Mesh,
    projector: &Projector,
    spacing: f64,
    smoothing_rounds: usize,
) -> Result<Vec<Vec<DVec3>>> {
    let values: Vec<f64> = mesh.points.iter().map(|p| projector.project(p.as_dvec3()).1).collect();
    level_lines(mesh, &smooth_field(mesh, values, smoothing_rounds), spacing, "the depth")
}

/// `rounds` rounds of averaging a per-point field with its mesh neighbours (each point's value
/// becomes half its own plus half the mean over the other corners of its faces). The level sets
/// are still taken on the mesh, so the lines stay on the surface; only where they cross each
/// triangle follows the smoother field, and a bump a few triangles wide no longer makes its own
/// ring. Points of no face keep their value.
pub fn smooth_field(mesh: &Mesh, mut values: Vec<f64>, rounds: usize) -> Vec<f64> {
    for _ in 0..rounds {
        let mut sum = vec![0.0; values.len()];
        let mut count = vec![0u32; values.len()];
        for f in &mesh.faces {
            let v = f.map(|i| values[i as usize]);
            let total = v[0] + v[1] + v[2];
            for (k, &i) in f.iter().enumerate() {
                sum[i as usize] += total - v[k];
                count[i as usize] += 2;
            }
        }
        for ((v, s), c) in values.iter_mut().zip(sum).zip(count) {
            if c > 0 {
                *v = 0.5 * *v + 0.5 * s / c as f64;
            }
        }
    }
    values
}

fn level_lines(mesh: &Mesh, values: &[f64], spacing: f64, what: &str) -> Result<Vec<Vec<DVec3>>> {
    let used = mesh.faces.iter().flatten().map(|&i| values[i as usize]);
    let (lo, hi) = used.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    if !lo.is_finite() {
        return Ok(Vec::new());
    }
    Ok(level_sets(mesh, values, &levels(lo, hi, spacing, what)?))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn levels_are_evenly_spaced_centred_and_limited() {
        let l = levels(0.0, 10.0, 3.0, "x").unwrap();
        assert_eq!(l, vec![0.5, 3.5, 6.5, 9.5]);
        let e = levels(0.0, 200.0, 0.1, "the height").unwrap_err();
        assert!(e.message.contains("limit of 1000"), "{}", e.message);
        assert!(levels(0.0, 1.0, 0.0, "x").unwrap_err().message.contains("> 0"));
        assert!(levels(0.0, 1.0, -2.0, "x").is_err());
    }

    /// A field with one spike at a vertex makes a small ring around it at a level just under the
    /// spike; smoothed, the spike falls under that level and the ring is gone, while a linear
    /// field (a plane's height) keeps its level lines where they were.
    #[test]
    fn smoothing_the_field_removes_a_spikes_ring_and_keeps_a_linear_field() {
        let mesh = crate::mesh::shapes::icosphere(3, 10.0);
        let mut values: Vec<f64> = vec![0.0; mesh.points.len()];
        values[0] = 1.0;
        assert_eq!(level_sets(&mesh, &values, &[0.5]).len(), 1, "one ring around the spike");
        let smoothed = smooth_field(&mesh, values, 2);
        assert!(level_sets(&mesh, &smoothed, &[0.5]).is_empty());
        let linear: Vec<f64> = mesh.points.iter().map(|p| p.y as f64).collect();
        let smoothed = smooth_field(&mesh, linear.clone(), 2);
        // On the sphere the neighbour mean of a linear field is close to it (within the edge's
        // curvature term): every point moves by well under an edge length (about 1.5 here).
        let worst = linear.iter().zip(&smoothed).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        assert!(worst < 0.2, "{worst}");
    }
}
