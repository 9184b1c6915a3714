//! Test and benchmark helper (not the product's simplifier, which is `mesh::simplify`): a quick
//! vertex-clustering decimation that brings a scan to about N faces, so the quad stage can be
//! checked on the ~20k-face input it usually gets.
#![allow(dead_code)]

use edgelit::mesh::Mesh;
use glam::{DVec3, Vec3};
use std::collections::{HashMap, HashSet};

/// Snaps every vertex to the mean of its cell in a grid of `cell` mm and drops the faces that
/// collapse or repeat.
pub fn cluster(mesh: &Mesh, cell: f64) -> Mesh {
    let mut ids: HashMap<[i64; 3], u32> = HashMap::new();
    let mut sums: Vec<(DVec3, u32)> = Vec::new();
    let remap: Vec<u32> = mesh
        .points
        .iter()
        .map(|p| {
            let q = p.as_dvec3() / cell;
            let key = [q.x.floor() as i64, q.y.floor() as i64, q.z.floor() as i64];
            let id = *ids.entry(key).or_insert_with(|| {
                sums.push((DVec3::ZERO, 0));
                (sums.len() - 1) as u32
            });
            sums[id as usize].0 += p.as_dvec3();
            sums[id as usize].1 += 1;
            id
        })
        .collect();
    let points: Vec<Vec3> = sums.iter().map(|(s, n)| (*s / *n as f64).as_vec3()).collect();
    let mut seen = HashSet::new();
    let faces: Vec<[u32; 3]> = mesh
        .faces
        .iter()
        .map(|f| f.map(|v| remap[v as usize]))
        .filter(|f| f[0] != f[1] && f[1] != f[2] && f[0] != f[2])
        .filter(|f| {
            let mut k = *f;
            k.sort_unstable();
            seen.insert(k)
        })
        .collect();
    Mesh::new(points, faces)
}

/// Clusters `mesh` to within about 5% of `target` faces (or returns it unchanged when it is
/// already smaller).
pub fn decimate_to(mesh: &Mesh, target: usize) -> Mesh {
    if mesh.faces.len() <= target {
        return mesh.clone();
    }
    // A grid of cell c leaves about 2·area/c² faces; correct from the measured count.
    let mut cell = (2.0 * mesh.surface_area() / target as f64).sqrt();
    let mut best = cluster(mesh, cell);
    for _ in 0..8 {
        let ratio = best.faces.len() as f64 / target as f64;
        if (ratio - 1.0).abs() < 0.05 {
            break;
        }
        cell *= ratio.sqrt();
        best = cluster(mesh, cell);
    }
    best
}
