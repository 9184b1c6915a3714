//! Level sets of a per-vertex scalar field on a triangle mesh, chained into polylines.
//!
//! One extractor serves every style that is "where a function of the surface takes a value":
//! occluding contours (the zero set of n·v), slices (constant height along the up axis) and depth
//! lines (constant distance from the viewer). Inside each triangle the field is linear, so its
//! level set is one straight segment between the two edges whose end values straddle the level;
//! the crossing on an edge depends only on that edge, so the segments of neighbouring triangles
//! share end points and chain by edge id. A vertex exactly at the level counts as above it, which
//! keeps every chain consistent (no segment is made twice, none is left dangling at a vertex).

use crate::mesh::Mesh;
use glam::DVec3;
use std::collections::HashMap;

/// One crossing: the mesh edge `(low id, high id)` and the level's index.
type EdgeKey = (u32, u32, u32);

/// The level sets of `values` (one per mesh point) at `levels`, as 3D polylines on the mesh.
/// A closed chain repeats its first point at its end. Faces with repeated ids are skipped.
/// `levels` need not be sorted; each triangle only visits the levels inside its value range when
/// they are sorted ascending (a binary search), so pass them sorted for many levels.
pub fn level_sets(mesh: &Mesh, values: &[f64], levels: &[f64]) -> Vec<Vec<DVec3>> {
    let point = |i: u32| mesh.points[i as usize].as_dvec3();
    level_sets_of(mesh, values, levels, point)
}

/// [`level_sets`] of any per-point quantity: `at(i)` is its value at point `i` (a position, a
/// normal), linearly interpolated at each crossing exactly as the position is. The chains have
/// the same shape as [`level_sets`]'s for the same field and levels.
pub fn level_sets_of(mesh: &Mesh, values: &[f64], levels: &[f64], at: impl Fn(u32) -> DVec3) -> Vec<Vec<DVec3>> {
    debug_assert_eq!(values.len(), mesh.points.len());
    let sorted = levels.windows(2).all(|w| w[0] <= w[1]);
    let mut crossings: Vec<DVec3> = Vec::new();
    let mut crossing_of: HashMap<EdgeKey, u32> = HashMap::new();
    // Each segment joins two crossings.
    let mut segments: Vec<[u32; 2]> = Vec::new();
    let point = at;
    for f in &mesh.faces {
        if f[0] == f[1] || f[1] == f[2] || f[0] == f[2] {
            continue;
        }
        let v = f.map(|i| values[i as usize]);
        if !v.iter().all(|x| x.is_finite()) {
            continue;
        }
        let (lo, hi) = (v[0].min(v[1]).min(v[2]), v[0].max(v[1]).max(v[2]));
        let range = if sorted {
            levels.partition_point(|&l| l <= lo)..levels.partition_point(|&l| l <= hi)
        } else {
            0..levels.len()
        };
        for k in range {
            let level = levels[k];
            let mut ends = [0u32; 2];
            let mut found = 0;
            for e in 0..3 {
                let (a, b) = (f[e], f[(e + 1) % 3]);
                let (va, vb) = (v[e], v[(e + 1) % 3]);
                if (va >= level) == (vb >= level) {
                    continue;
                }
                let key = (a.min(b), a.max(b), k as u32);
                let id = *crossing_of.entry(key).or_insert_with(|| {
                    // Interpolate from the lower id so both faces of the edge get the same point.
                    let (a, b, va, vb) = if a < b { (a, b, va, vb) } else { (b, a, vb, va) };
                    let t = (level - va) / (vb - va);
                    crossings.push(point(a) + (point(b) - point(a)) * t);
                    crossings.len() as u32 - 1
                });
                if found < 2 {
                    ends[found] = id;
                }
                found += 1;
            }
            if found == 2 && ends[0] != ends[1] {
                segments.push(ends);
            }
        }
    }
    chain(&crossings, &segments)
}

/// Joins `segments` (pairs of ids into `points`) that share an end into polylines: open chains
/// from their free ends first, then the closed loops that are left. Where more than two segments
/// meet (a non-manifold edge), a chain takes the first unused one.
pub fn chain(points: &[DVec3], segments: &[[u32; 2]]) -> Vec<Vec<DVec3>> {
    let mut users: Vec<Vec<u32>> = vec![Vec::new(); points.len()];
    for (s, seg) in segments.iter().enumerate() {
        users[seg[0] as usize].push(s as u32);
        users[seg[1] as usize].push(s as u32);
    }
    let mut used = vec![false; segments.len()];
    let mut out = Vec::new();
    let walk = |start: u32, used: &mut Vec<bool>| -> Option<Vec<DVec3>> {
        let mut ids = vec![start];
        let mut at = start;
        while let Some(&s) = users[at as usize].iter().find(|&&s| !used[s as usize]) {
            used[s as usize] = true;
            let [a, b] = segments[s as usize];
            at = if a == at { b } else { a };
            ids.push(at);
        }
        (ids.len() >= 2).then(|| ids.iter().map(|&i| points[i as usize]).collect())
    };
    // Free ends (an odd number of users) start open chains.
    for p in 0..points.len() as u32 {
        if users[p as usize].len() % 2 == 1 {
            if let Some(c) = walk(p, &mut used) {
                out.push(c);
            }
        }
    }
    for s in 0..segments.len() {
        if !used[s] {
            if let Some(c) = walk(segments[s][0], &mut used) {
                out.push(c);
            }
        }
    }
    out
}

/// Unit vertex normals of `mesh`: each face's normal weighted by its area, summed at its corners,
/// then `rounds` rounds of averaging each vertex's normal with those of the faces' other corners
/// (the "lightly smoothed" normals the contours are taken from; 0 rounds is the plain
/// area-weighted normal). Points of no face get a zero normal.
pub fn vertex_normals(mesh: &Mesh, rounds: usize) -> Vec<DVec3> {
    let mut normals = vec![DVec3::ZERO; mesh.points.len()];
    for f in &mesh.faces {
        let [a, b, c] = f.map(|i| mesh.points[i as usize].as_dvec3());
        // Twice the area times the unit normal.
        let n = (b - a).cross(c - a);
        for &i in f {
            normals[i as usize] += n;
        }
    }
    for n in &mut normals {
        *n = n.normalize_or_zero();
    }
    for _ in 0..rounds {
        let mut sum = normals.clone();
        for f in &mesh.faces {
            let total = normals[f[0] as usize] + normals[f[1] as usize] + normals[f[2] as usize];
            for &i in f {
                sum[i as usize] += total - normals[i as usize];
            }
        }
        normals = sum.into_iter().map(|n| n.normalize_or_zero()).collect();
    }
    normals
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::shapes::icosphere;

    /// Slices of a sphere at height h are circles of radius √(R² − h²) (to the facets' sag).
    #[test]
    fn level_sets_of_height_on_a_sphere_are_closed_circles() {
        let r = 10.0;
        let mesh = icosphere(4, r as f32);
        let heights: Vec<f64> = mesh.points.iter().map(|p| p.y as f64).collect();
        let levels = [-5.0, 0.0, 7.5];
        let chains = level_sets(&mesh, &heights, &levels);
        assert_eq!(chains.len(), 3, "one loop per level");
        for c in &chains {
            assert!(c.first().unwrap().distance(*c.last().unwrap()) < 1e-9, "closed");
            let h = c[0].y;
            let level = *levels.iter().find(|&&l| (l - h).abs() < 1e-9).expect("on a level");
            let expected = (r * r - level * level).sqrt();
            for p in c {
                assert!((p.y - level).abs() < 1e-6 * r);
                let rho = (p.x * p.x + p.z * p.z).sqrt();
                // Subdivision 4: the chord sag is under 0.2 % of the radius.
                assert!(rho <= expected + 1e-5 * r && rho >= expected - 0.01 * r, "{rho} vs {expected}");
            }
        }
    }

    #[test]
    fn vertex_normals_of_a_sphere_point_outward() {
        let mesh = icosphere(3, 5.0);
        for rounds in [0, 2] {
            let n = vertex_normals(&mesh, rounds);
            for (p, n) in mesh.points.iter().zip(&n) {
                assert!(p.as_dvec3().normalize().dot(*n) > 0.999, "{rounds} rounds");
            }
        }
    }
}
