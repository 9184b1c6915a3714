//! Analytic meshes built by the project itself: for tests, benchmarks and the demo scan, so that
//! nothing depends on downloaded data.

use super::Mesh;
use glam::Vec3;
use std::collections::HashMap;

/// A closed icosphere: the icosahedron subdivided `subdivisions` times, projected onto the sphere
/// of `radius` around the origin. It has `20 × 4^s` faces, `10 × 4^s + 2` points and Euler
/// characteristic 2; faces wind counter-clockwise seen from outside.
pub fn icosphere(subdivisions: u32, radius: f32) -> Mesh {
    let t = (1.0 + 5f32.sqrt()) / 2.0;
    let mut points: Vec<Vec3> = [
        [-1.0, t, 0.0],
        [1.0, t, 0.0],
        [-1.0, -t, 0.0],
        [1.0, -t, 0.0],
        [0.0, -1.0, t],
        [0.0, 1.0, t],
        [0.0, -1.0, -t],
        [0.0, 1.0, -t],
        [t, 0.0, -1.0],
        [t, 0.0, 1.0],
        [-t, 0.0, -1.0],
        [-t, 0.0, 1.0],
    ]
    .iter()
    .map(|p| Vec3::from_array(*p).normalize())
    .collect();
    let mut faces: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..subdivisions {
        let mut midpoint: HashMap<(u32, u32), u32> = HashMap::new();
        let mut mid = |a: u32, b: u32, points: &mut Vec<Vec3>| -> u32 {
            *midpoint.entry((a.min(b), a.max(b))).or_insert_with(|| {
                points.push(((points[a as usize] + points[b as usize]) * 0.5).normalize());
                points.len() as u32 - 1
            })
        };
        let mut next = Vec::with_capacity(faces.len() * 4);
        for [a, b, c] in faces {
            let ab = mid(a, b, &mut points);
            let bc = mid(b, c, &mut points);
            let ca = mid(c, a, &mut points);
            next.extend_from_slice(&[[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        faces = next;
    }
    for p in &mut points {
        *p *= radius;
    }
    Mesh::new(points, faces)
}

/// A flat open grid of `nx × ny` squares of side `spacing` in the z = 0 plane, two triangles per
/// square: `2·nx·ny` faces, `(nx+1)(ny+1)` points, `2(nx+ny)` boundary edges.
pub fn grid(nx: u32, ny: u32, spacing: f32) -> Mesh {
    let mut points = Vec::with_capacity(((nx + 1) * (ny + 1)) as usize);
    for j in 0..=ny {
        for i in 0..=nx {
            points.push(Vec3::new(i as f32 * spacing, j as f32 * spacing, 0.0));
        }
    }
    let id = |i: u32, j: u32| j * (nx + 1) + i;
    let mut faces = Vec::with_capacity((2 * nx * ny) as usize);
    for j in 0..ny {
        for i in 0..nx {
            faces.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
            faces.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
        }
    }
    Mesh::new(points, faces)
}

/// A closed torus around the z axis: tube of radius `tube` at distance `ring` from the axis,
/// `nu` segments around the axis and `nv` around the tube, two triangles per segment pair:
/// `2·nu·nv` faces, `nu·nv` points, Euler characteristic 0 (genus 1), wound outward.
pub fn torus(nu: u32, nv: u32, ring: f32, tube: f32) -> Mesh {
    use std::f32::consts::TAU;
    let mut points = Vec::with_capacity((nu * nv) as usize);
    for i in 0..nu {
        let u = TAU * i as f32 / nu as f32;
        for j in 0..nv {
            let v = TAU * j as f32 / nv as f32;
            let r = ring + tube * v.cos();
            points.push(Vec3::new(r * u.cos(), r * u.sin(), tube * v.sin()));
        }
    }
    let id = |i: u32, j: u32| (i % nu) * nv + (j % nv);
    let mut faces = Vec::with_capacity((2 * nu * nv) as usize);
    for i in 0..nu {
        for j in 0..nv {
            faces.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
            faces.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
        }
    }
    Mesh::new(points, faces)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::topology::analyze;

    #[test]
    fn icosphere_counts_and_radius() {
        let m = icosphere(3, 50.0);
        assert_eq!(m.faces.len(), 20 * 64);
        assert_eq!(m.points.len(), 10 * 64 + 2);
        assert!(m.points.iter().all(|p| (p.length() - 50.0).abs() < 1e-3));
        // Outward winding: every normal points away from the centre.
        assert!((0..m.faces.len()).all(|i| {
            let [a, b, c] = m.corners(i);
            m.normals[i].dot((a + b + c) / 3.0) > 0.0
        }));
    }

    #[test]
    fn grid_counts() {
        let m = grid(4, 3, 2.0);
        assert_eq!(m.faces.len(), 24);
        assert_eq!(m.points.len(), 20);
        assert_eq!(analyze(&m).boundary_edges, 14);
        assert!((m.surface_area() - 48.0).abs() < 1e-9);
    }
}
