//! Creases: mesh edges where the two faces meet at a dihedral angle beyond a threshold (a sharp
//! fold of the surface: the rim of a nostril, a chiselled edge, a box's edges), chained.

use super::iso::chain;
use crate::mesh::Mesh;
use glam::DVec3;
use std::collections::HashMap;

/// The edges of `mesh` whose two faces' normals differ by more than `angle_deg`, chained into
/// polylines. Edges with one face (borders) or more than two are not creases.
pub fn creases(mesh: &Mesh, angle_deg: f64) -> Vec<Vec<DVec3>> {
    let cos_max = angle_deg.to_radians().cos();
    let normal = |f: &[u32; 3]| {
        let [a, b, c] = f.map(|i| mesh.points[i as usize].as_dvec3());
        (b - a).cross(c - a).normalize_or_zero()
    };
    // Per edge: its first two faces and how many faces use it.
    let mut faces_of: HashMap<(u32, u32), [u32; 3]> = HashMap::with_capacity(mesh.faces.len() * 3 / 2);
    for (k, f) in mesh.faces.iter().enumerate() {
        if f[0] == f[1] || f[1] == f[2] || f[0] == f[2] {
            continue;
        }
        for e in 0..3 {
            let (a, b) = (f[e], f[(e + 1) % 3]);
            let entry = faces_of.entry((a.min(b), a.max(b))).or_insert([u32::MAX, u32::MAX, 0]);
            if entry[2] < 2 {
                entry[entry[2] as usize] = k as u32;
            }
            entry[2] += 1;
        }
    }
    let mut segments: Vec<[u32; 2]> = faces_of
        .iter()
        .filter(|(_, f)| {
            f[2] == 2 && {
                let (n0, n1) = (normal(&mesh.faces[f[0] as usize]), normal(&mesh.faces[f[1] as usize]));
                n0 != DVec3::ZERO && n1 != DVec3::ZERO && n0.dot(n1) < cos_max
            }
        })
        .map(|(&(a, b), _)| [a, b])
        .collect();
    // Deterministic output for the same input.
    segments.sort_unstable();
    let points: Vec<DVec3> = mesh.points.iter().map(|p| p.as_dvec3()).collect();
    chain(&points, &segments)
}
