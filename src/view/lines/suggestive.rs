//! Suggestive contours (DeCarlo, Finkelstein, Rusinkiewicz and Santella 2003): the places where
//! the surface would become an occluding contour from a nearby viewpoint — the zero set of the
//! radial curvature on the front-facing surface, where it grows towards the viewer's tangent
//! direction. Equivalently (their §3) the minima of `n·v` along `w`, the view vector projected
//! into the tangent plane: the zero set of the directional derivative `D_w(n·v)` where its own
//! derivative along `w` is positive. Both derivatives are taken as the per-face gradients of
//! the per-vertex field, averaged at the vertices by face area.

use super::contours::view_vectors;
use super::iso::{level_sets, vertex_normals};
use crate::mesh::Mesh;
use crate::view::project::Projector;
use glam::DVec3;

/// Below this `n·v` the surface is too close to edge-on for a suggestive contour: there the
/// occluding contour itself is drawn (DeCarlo et al. also leave out the grazing parts).
const MIN_FACING: f64 = 0.1;

/// The per-vertex gradient of the piecewise-linear field `values`: each face's (constant)
/// gradient, weighted by its area, averaged at its corners.
pub fn vertex_gradients(mesh: &Mesh, values: &[f64]) -> Vec<DVec3> {
    let mut sum = vec![DVec3::ZERO; mesh.points.len()];
    let mut weight = vec![0.0; mesh.points.len()];
    for f in &mesh.faces {
        let [a, b, c] = f.map(|i| mesh.points[i as usize].as_dvec3());
        let n2 = (b - a).cross(c - a);
        let area2 = n2.length();
        if area2 <= 0.0 {
            continue;
        }
        let n = n2 / area2;
        let [va, vb, vc] = f.map(|i| values[i as usize]);
        // ∇f = (va·(n × (c − b)) + vb·(n × (a − c)) + vc·(n × (b − a))) / (2A).
        let grad = (n.cross(c - b) * va + n.cross(a - c) * vb + n.cross(b - a) * vc) / area2;
        for &i in f {
            sum[i as usize] += grad * area2;
            weight[i as usize] += area2;
        }
    }
    sum.iter().zip(&weight).map(|(g, &w)| if w > 0.0 { *g / w } else { DVec3::ZERO }).collect()
}

/// The suggestive contours of `mesh` seen through `projector` (hidden ones included), normals
/// smoothed `rounds` times.
pub fn suggestive_contours(mesh: &Mesh, projector: &Projector, rounds: usize) -> Vec<Vec<DVec3>> {
    let normals = vertex_normals(mesh, rounds);
    let views = view_vectors(mesh, projector);
    let facing: Vec<f64> = normals.iter().zip(&views).map(|(n, v)| n.dot(*v)).collect();
    let w: Vec<DVec3> = normals.iter().zip(&views).map(|(n, v)| *v - *n * n.dot(*v)).collect();
    let grad = vertex_gradients(mesh, &facing);
    let along: Vec<f64> = grad.iter().zip(&w).map(|(g, w)| g.dot(*w)).collect();
    let second = vertex_gradients(mesh, &along);
    // Where the surface faces away, is grazing, or `D_w(n·v)` falls along w, there is none.
    let field: Vec<f64> = (0..mesh.points.len())
        .map(|i| if facing[i] > MIN_FACING && second[i].dot(w[i]) > 0.0 { along[i] } else { f64::NAN })
        .collect();
    level_sets(mesh, &field, &[0.0])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::shapes::grid;

    /// The gradient of a linear field on a flat grid is the field's own gradient.
    #[test]
    fn gradients_of_a_linear_field_are_exact() {
        let mesh = grid(6, 5, 2.0);
        let values: Vec<f64> = mesh.points.iter().map(|p| 3.0 * p.x as f64 - 0.5 * p.y as f64 + 1.0).collect();
        let normal = (mesh.points[1] - mesh.points[0]).cross(mesh.points[7] - mesh.points[0]).as_dvec3().normalize();
        for g in vertex_gradients(&mesh, &values) {
            let in_plane = g - normal * normal.dot(g);
            assert!((in_plane - DVec3::new(3.0, -0.5, 0.0)).length() < 1e-9, "{g}");
        }
    }
}
