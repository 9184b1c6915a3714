//! Occluding contours: where the smooth surface turns from facing the viewer to facing away.
//!
//! The surface's normal field is the vertex normals of the (simplified) triangle mesh, lightly
//! smoothed ([`super::iso::vertex_normals`]); with `v` the unit vector from a point towards the
//! eye (one direction for the orthographic projection, per point for the perspective one), the
//! contour is the zero set of `n·v`, linear inside each triangle ([`super::iso::level_sets`]).
//! This is the interpolated contour of Hertzmann and Zorin (2000): smooth, in long chains, and
//! free of the zig-zag of the mesh's own front/back face boundary.

use super::iso::{level_sets, level_sets_of, vertex_normals};
use crate::mesh::Mesh;
use crate::view::project::Projector;
use glam::{DVec2, DVec3};

/// Unit vectors from each point of `mesh` towards the eye of `projector`.
pub fn view_vectors(mesh: &Mesh, projector: &Projector) -> Vec<DVec3> {
    let camera = &projector.camera;
    match projector.eye_distance {
        None => vec![camera.eye; mesh.points.len()],
        Some(d) => {
            let eye = camera.center + camera.eye * d;
            mesh.points.iter().map(|p| (eye - p.as_dvec3()).normalize_or_zero()).collect()
        }
    }
}

/// `n·v` at every point of `mesh`, with vertex normals smoothed `rounds` times.
pub fn facing(mesh: &Mesh, projector: &Projector, rounds: usize) -> Vec<f64> {
    let normals = vertex_normals(mesh, rounds);
    normals.iter().zip(view_vectors(mesh, projector)).map(|(n, v)| n.dot(v)).collect()
}

/// The occluding contours of `mesh` seen through `projector` (hidden ones included), as 3D
/// polylines on the mesh; `rounds` is the smoothing of the normals.
pub fn occluding_contours(mesh: &Mesh, projector: &Projector, rounds: usize) -> Vec<Vec<DVec3>> {
    level_sets(mesh, &facing(mesh, projector, rounds), &[0.0])
}

/// [`occluding_contours`] with, for every point, the direction on the plate (view coordinates,
/// unit length or zero) in which the surface's normal points there: at a fold, away from the
/// surface that turns out of sight.
pub fn occluding_contours_with_outward(
    mesh: &Mesh,
    projector: &Projector,
    rounds: usize,
) -> (Vec<Vec<DVec3>>, Vec<Vec<DVec2>>) {
    let normals = vertex_normals(mesh, rounds);
    let views = view_vectors(mesh, projector);
    let g: Vec<f64> = normals.iter().zip(&views).map(|(n, v)| n.dot(*v)).collect();
    let lines = level_sets(mesh, &g, &[0.0]);
    let at_normals = level_sets_of(mesh, &g, &[0.0], |i| normals[i as usize]);
    let c = &projector.camera;
    let outward = at_normals
        .iter()
        .map(|l| l.iter().map(|n| DVec2::new(n.dot(c.right), -n.dot(c.up)).normalize_or_zero()).collect())
        .collect();
    (lines, outward)
}
