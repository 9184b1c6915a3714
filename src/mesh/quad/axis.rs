//! The guide line (paper §III step 1): a point and a direction that represent the object.
//!
//! The default direction is the principal axis of the surface: principal component analysis of
//! the triangle centroids weighted by triangle area (so a densely scanned patch does not pull the
//! axis towards itself), with each triangle's own spread integrated exactly (so the axis does not
//! depend on the direction of the triangulation's diagonals). When the two largest principal extents are close, that axis is unstable
//! (a small change of the scan flips it), so the longest bounding-box axis is used instead.

use crate::mesh::{triangle_area, Mesh};
use glam::DVec3;

/// The principal frame of a mesh's surface.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PrincipalFrame {
    /// Area-weighted mean of the triangle centroids (mm).
    pub centroid: DVec3,
    /// Total surface area (mm²).
    pub area: f64,
    /// Unit principal directions, ordered by decreasing variance; right-handed.
    pub axes: [DVec3; 3],
    /// Variance of the surface (uniform density per area) along each axis (mm²).
    pub variances: [f64; 3],
    /// Range (max − min) of the mesh's vertices projected on each axis (mm).
    pub extents: [f64; 3],
    /// Axis-aligned bounds of the referenced vertices (mm).
    pub bounds: (DVec3, DVec3),
}

/// How the guide direction was chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AxisSource {
    /// The first principal axis.
    Principal,
    /// The longest bounding-box axis (the principal extents were too close to call).
    BoundingBox,
    /// Given by the caller.
    Given,
}

impl AxisSource {
    /// Lower-case name for reports: `pca`, `bbox`, `given`.
    pub fn name(self) -> &'static str {
        match self {
            AxisSource::Principal => "pca",
            AxisSource::BoundingBox => "bbox",
            AxisSource::Given => "given",
        }
    }
}

/// The principal frame of `mesh`, or `None` when its faces have no area in total.
pub fn principal_frame(mesh: &Mesh) -> Option<PrincipalFrame> {
    let mut area = 0.0;
    let mut weighted = DVec3::ZERO;
    for i in 0..mesh.faces.len() {
        let [a, b, c] = mesh.corners(i);
        let w = triangle_area(a, b, c);
        area += w;
        weighted += w * (a.as_dvec3() + b.as_dvec3() + c.as_dvec3()) / 3.0;
    }
    if !area.is_finite() || area <= 0.0 {
        return None;
    }
    let centroid = weighted / area;
    // Second moment of the surface, each triangle integrated exactly:
    // ∫ x xᵀ dA = A/12 · (Σ vᵢ vᵢᵀ + 9 m mᵀ) with m the centroid, relative to the mean. With the
    // within-triangle term the axes do not depend on how the surface is cut into triangles (the
    // centroids alone lean toward the diagonals of a regular triangulation).
    let mut cov = [[0.0f64; 3]; 3];
    for i in 0..mesh.faces.len() {
        let [a, b, c] = mesh.corners(i);
        let w = triangle_area(a, b, c);
        let v = [a, b, c].map(|p| p.as_dvec3() - centroid);
        let m = (v[0] + v[1] + v[2]) / 3.0;
        for r in 0..3 {
            for k in 0..3 {
                let corners: f64 = v.iter().map(|p| p[r] * p[k]).sum();
                cov[r][k] += w / 12.0 * (corners + 9.0 * m[r] * m[k]);
            }
        }
    }
    let (values, vectors) = symmetric_eigen(cov);
    let mut order = [0usize, 1, 2];
    order.sort_by(|&x, &y| values[y].total_cmp(&values[x]));
    let mut axes = order.map(|k| canonical_sign(vectors[k]));
    axes[2] = axes[0].cross(axes[1]).normalize();
    let variances = order.map(|k| values[k].max(0.0));
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    let mut blo = DVec3::splat(f64::INFINITY);
    let mut bhi = DVec3::splat(f64::NEG_INFINITY);
    for f in &mesh.faces {
        for &v in f {
            let p = mesh.points[v as usize].as_dvec3();
            blo = blo.min(p);
            bhi = bhi.max(p);
            let d = p - centroid;
            for k in 0..3 {
                let x = d.dot(axes[k]);
                lo[k] = lo[k].min(x);
                hi[k] = hi[k].max(x);
            }
        }
    }
    let extents = [hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]];
    Some(PrincipalFrame { centroid, area, axes, variances, extents, bounds: (blo, bhi) })
}

/// The automatic guide direction: the first principal axis, unless the two largest principal
/// extents differ by less than `tie_fraction` of the largest, in which case the longest
/// bounding-box axis (the first of x, y, z on a tie).
pub fn auto_axis(frame: &PrincipalFrame, tie_fraction: f64) -> (DVec3, AxisSource) {
    let mut e = frame.extents;
    e.sort_by(|a, b| b.total_cmp(a));
    if e[0] > 0.0 && (e[0] - e[1]) / e[0] >= tie_fraction {
        return (frame.axes[0], AxisSource::Principal);
    }
    let size = frame.bounds.1 - frame.bounds.0;
    let k = if size.x >= size.y && size.x >= size.z {
        0
    } else if size.y >= size.z {
        1
    } else {
        2
    };
    let mut axis = DVec3::ZERO;
    axis[k] = 1.0;
    (axis, AxisSource::BoundingBox)
}

/// Flips `v` so that its largest-magnitude component is positive (a deterministic sign for
/// eigenvectors, which have none of their own).
pub fn canonical_sign(v: DVec3) -> DVec3 {
    let a = v.abs();
    let k = if a.x >= a.y && a.x >= a.z {
        0
    } else if a.y >= a.z {
        1
    } else {
        2
    };
    if v[k] < 0.0 {
        -v
    } else {
        v
    }
}

/// A unit vector perpendicular to unit `a`: the world axis least aligned with `a` (first of x, y,
/// z on a tie), with its component along `a` removed.
pub fn perpendicular(a: DVec3) -> DVec3 {
    let m = a.abs();
    let w = if m.x <= m.y && m.x <= m.z {
        DVec3::X
    } else if m.y <= m.z {
        DVec3::Y
    } else {
        DVec3::Z
    };
    (w - a * a.dot(w)).normalize()
}

/// Eigen-decomposition of a symmetric 3×3 matrix by cyclic Jacobi rotations:
/// `(values, vectors)` with `vectors[k]` the unit eigenvector of `values[k]`.
pub(crate) fn symmetric_eigen(m: [[f64; 3]; 3]) -> ([f64; 3], [DVec3; 3]) {
    let mut a = m;
    let mut v = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    for _sweep in 0..50 {
        let off = a[0][1].powi(2) + a[0][2].powi(2) + a[1][2].powi(2);
        let diag = a[0][0].powi(2) + a[1][1].powi(2) + a[2][2].powi(2);
        if off <= 1e-30 * diag.max(f64::MIN_POSITIVE) {
            break;
        }
        for (p, q) in [(0usize, 1usize), (0, 2), (1, 2)] {
            if a[p][q] == 0.0 {
                continue;
            }
            let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
            let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
            let t = if theta == 0.0 { 1.0 } else { t };
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            // a = Jᵀ a J with the rotation J in the (p, q) plane.
            for row in &mut a {
                let (akp, akq) = (row[p], row[q]);
                row[p] = c * akp - s * akq;
                row[q] = s * akp + c * akq;
            }
            let (row_p, row_q) = (a[p], a[q]);
            for k in 0..3 {
                a[p][k] = c * row_p[k] - s * row_q[k];
                a[q][k] = s * row_p[k] + c * row_q[k];
            }
            for row in &mut v {
                let (vp, vq) = (row[p], row[q]);
                row[p] = c * vp - s * vq;
                row[q] = s * vp + c * vq;
            }
        }
    }
    let vectors = [0, 1, 2].map(|k| DVec3::new(v[0][k], v[1][k], v[2][k]).normalize());
    ([a[0][0], a[1][1], a[2][2]], vectors)
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DMat3;

    #[test]
    fn jacobi_recovers_a_rotated_diagonal_matrix() {
        let r = DMat3::from_euler(glam::EulerRot::XYZ, 0.3, -0.7, 1.1);
        let d = DMat3::from_diagonal(DVec3::new(9.0, 4.0, 1.0));
        let m = r * d * r.transpose();
        let cols = m.to_cols_array_2d();
        let (values, vectors) = symmetric_eigen(cols);
        for k in 0..3 {
            let mv = m * vectors[k];
            assert!((mv - vectors[k] * values[k]).length() < 1e-9);
        }
        let mut sorted = values;
        sorted.sort_by(|a, b| b.total_cmp(a));
        assert!((sorted[0] - 9.0).abs() < 1e-9 && (sorted[1] - 4.0).abs() < 1e-9 && (sorted[2] - 1.0).abs() < 1e-9);
    }

    #[test]
    fn principal_axis_of_a_long_box_and_bbox_fallback_of_a_near_cube() {
        let long = crate::mesh::quad::tests::box_mesh(DVec3::ZERO, DVec3::new(2.0, 2.0, 9.0), 4);
        let f = principal_frame(&long).unwrap();
        let (axis, source) = auto_axis(&f, 0.3);
        assert_eq!(source, AxisSource::Principal);
        assert!((axis - DVec3::Z).length() < 1e-6, "{axis}");
        assert!((f.centroid - DVec3::new(1.0, 1.0, 4.5)).length() < 1e-9);
        // 10 × 11 × 12: extents differ by less than 30% → the longest box side (z), exactly.
        let cube = crate::mesh::quad::tests::box_mesh(DVec3::ZERO, DVec3::new(10.0, 11.0, 12.0), 4);
        let (axis, source) = auto_axis(&principal_frame(&cube).unwrap(), 0.3);
        assert_eq!((axis, source), (DVec3::Z, AxisSource::BoundingBox));
    }

    #[test]
    fn zero_area_mesh_has_no_frame() {
        let m = Mesh::new(vec![glam::Vec3::ONE; 3], vec![[0, 1, 2]]);
        assert!(principal_frame(&m).is_none());
    }
}
