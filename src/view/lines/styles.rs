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
pub fn slices(mesh: &Mesh, projector: &Projector, up: DVec3, tilt_deg: f64, spacing: f64) -> Result<Vec<Vec<DVec3>>> {
    let c = projector.camera.center;
    let eye = projector.camera.eye;
    // The up axis without its component along the line of sight, then tilted towards the eye.
    let level_up = (up - eye * up.dot(eye)).try_normalize().unwrap_or(projector.camera.up);
    let t = tilt_deg.to_radians();
    let normal = (level_up * t.cos() + eye * t.sin()) / t.cos();
    let values: Vec<f64> = mesh.points.iter().map(|p| projector.scale * (p.as_dvec3() - c).dot(normal)).collect();
    level_lines(mesh, &values, spacing, "the height")
}

/// Lines of constant depth from the viewer, `spacing` plate mm apart (in the projector's depth,
/// which is plate mm for the orthographic projection and near the centre for the perspective).
pub fn depth_lines(mesh: &Mesh, projector: &Projector, spacing: f64) -> Result<Vec<Vec<DVec3>>> {
    let values: Vec<f64> = mesh.points.iter().map(|p| projector.project(p.as_dvec3()).1).collect();
    level_lines(mesh, &values, spacing, "the depth")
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
}
