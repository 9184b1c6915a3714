//! Closing the holes of a mesh up to a size: boundary loops traced from the half-edges no face
//! pairs, and each small loop capped by a smooth membrane.
//!
//! The cap is a polar grid: rings from the loop in towards its centroid (one ring per voxel of
//! radius), triangulated ring to ring, then relaxed by Laplacian smoothing with the loop held
//! fixed, which settles it into a membrane (a discrete minimal surface) spanning the hole, the
//! smooth fill the scan lacks, with no new boundary. A border through a vertex with two boundary
//! exits (pinched: two holes touching at a corner, common on surface nets) is split into simple
//! cycles at that vertex and each is capped on its own ([`boundary_loops`]).

use glam::Vec3;

/// What [`close_holes`] did.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct HoleReport {
    /// Loops capped.
    pub closed: usize,
    /// Loops left open (larger than the limit).
    pub left_open: usize,
}

/// The boundary loops of `faces`: each a simple cycle of point ids in the direction the faces
/// run along them (face edge `l[i] → l[i+1]`).
///
/// A pinched vertex (two or more open half-edges leaving it, where two holes touch at a corner
/// or one hole's border runs through a vertex twice, common on surface nets) splits its border
/// into simple cycles: the walk follows open half-edges and cuts off a cycle each time it comes
/// back to a vertex already on its path, so every open half-edge lands in exactly one loop (the
/// capped cycles then meet only at the pinched vertex, and each border edge gets its second
/// face). Chains that do not close (an open half-edge whose end has no open half-edge leaving
/// it, possible only next to non-manifold edges) are walked first, from their start, so that
/// they lose no loop they touch; such a chain is itself returned as a loop when its two ends
/// share an edge (the usual case: the non-manifold edge it runs round), else dropped.
pub fn boundary_loops(faces: &[[u32; 3]], point_count: usize) -> Vec<Vec<u32>> {
    walk_loops(faces, point_count, Walk::ChainsFirst)
}

/// Where the walks of [`boundary_loops`] start.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Walk {
    /// Chains first, and a chain round a non-manifold edge kept as a loop: every loop is found.
    ChainsFirst,
    /// At each open half-edge in order, chains dropped: a walk that runs into a chain's dead end
    /// loses the loops it went along (4 of the fused face's 13 open loops). The first cap pass of
    /// [`super::fuse`] keeps this walk: capping the 72 more holes the complete walk finds on the
    /// Buddha (each under the limit) turned its automatic view to its back (front −Z, not +Z).
    InOrder,
}

fn walk_loops(faces: &[[u32; 3]], point_count: usize, walk: Walk) -> Vec<Vec<u32>> {
    let directed = sorted_half_edges(faces);
    let open: Vec<(u32, u32)> =
        directed.iter().filter(|&&e| is_open(&directed, e)).map(|&e| ((e >> 32) as u32, e as u32)).collect();
    // Open half-edges leaving each vertex, CSR (the sorted order keeps them grouped by start).
    let mut first = vec![0u32; point_count + 1];
    for &(a, _) in &open {
        first[a as usize + 1] += 1;
    }
    for v in 0..point_count {
        first[v + 1] += first[v];
    }
    let mut used = vec![false; open.len()];
    // Position of each vertex on the current walk (u32::MAX: not on it).
    let mut on_path = vec![u32::MAX; point_count];
    let mut loops = Vec::new();
    // Walks start first where a chain starts (a vertex with more open half-edges leaving it than
    // arriving, next to a flipped face): such a walk ends at the chain's dead end having cut
    // off every cycle it went round, and loses only the chain itself. Started anywhere else, a
    // walk can run into that dead end after going half round several loops joined at pinched
    // vertices, and lose them all (on the fused face range map, 4 of its 13 open loops, the
    // outer border among them).
    let mut arriving = vec![0u32; point_count];
    for &(_, b) in &open {
        arriving[b as usize] += 1;
    }
    let chain_start = |k: usize| {
        let a = open[k].0 as usize;
        first[a + 1] - first[a] > arriving[a]
    };
    let starts: Vec<usize> = match walk {
        Walk::ChainsFirst => {
            (0..open.len()).filter(|&k| chain_start(k)).chain((0..open.len()).filter(|&k| !chain_start(k))).collect()
        }
        Walk::InOrder => (0..open.len()).collect(),
    };
    for start in starts {
        if used[start] {
            continue;
        }
        let mut path: Vec<u32> = vec![open[start].0];
        on_path[open[start].0 as usize] = 0;
        let mut edge = start;
        loop {
            used[edge] = true;
            let b = open[edge].1;
            let at = on_path[b as usize];
            if at != u32::MAX {
                // Back on the path: the part from `b` on is one simple cycle.
                let cycle = path.split_off(at as usize);
                for &v in &cycle {
                    on_path[v as usize] = u32::MAX;
                }
                if cycle.len() >= 3 {
                    loops.push(cycle);
                }
                if path.is_empty() {
                    break;
                }
                // Go on from `b`, which stays on the path as its last vertex.
                on_path[b as usize] = path.len() as u32;
                path.push(b);
            } else {
                on_path[b as usize] = path.len() as u32;
                path.push(b);
            }
            let v = *path.last().expect("the path is not empty") as usize;
            match (first[v] as usize..first[v + 1] as usize).find(|&k| !used[k]) {
                Some(k) => edge = k,
                None => break,
            }
        }
        // A dead end: the chain left is simple. Where its ends are the two ends of one edge (a
        // non-manifold edge of three faces, which surface nets leave in an ambiguous cell: its
        // one open side is taken as closed), the chain is the loop round that edge.
        if walk == Walk::ChainsFirst && path.len() >= 3 {
            let (a, b) = (u64::from(path[path.len() - 1]), u64::from(path[0]));
            if directed.binary_search(&(a << 32 | b)).is_ok() || directed.binary_search(&(b << 32 | a)).is_ok() {
                loops.push(path.clone());
            }
        }
        for &v in &path {
            on_path[v as usize] = u32::MAX;
        }
    }
    loops
}

/// Half-edges that no face runs the other way along (holes, open borders).
pub fn boundary_edge_count(faces: &[[u32; 3]]) -> usize {
    let directed = sorted_half_edges(faces);
    directed.iter().filter(|&&e| is_open(&directed, e)).count()
}

/// Every face's half-edges `a → b` as `a << 32 | b`, sorted (parallel).
fn sorted_half_edges(faces: &[[u32; 3]]) -> Vec<u64> {
    use rayon::prelude::*;
    let mut directed: Vec<u64> = faces
        .par_iter()
        .flat_map_iter(|f| (0..3).map(move |e| (f[e], f[(e + 1) % 3])))
        .filter(|(a, b)| a != b)
        .map(|(a, b)| (u64::from(a) << 32) | u64::from(b))
        .collect();
    directed.par_sort_unstable();
    directed
}

/// Whether half-edge `e` of the sorted list `directed` has no reverse in it.
fn is_open(directed: &[u64], e: u64) -> bool {
    let reverse = e.rotate_left(32);
    directed.binary_search(&reverse).is_err()
}

/// Caps every boundary loop of the mesh `(points, faces)` whose diameter (twice the largest
/// distance of a loop point from the loop's centroid) is at most `max_diameter` mm, adding points
/// and faces; `step` (mm, > 0) is the ring spacing; `walk`: how the loops are found ([`Walk`]).
/// Returns what was capped and left open (the caps are the faces after those there were).
pub fn close_holes(
    points: &mut Vec<Vec3>,
    faces: &mut Vec<[u32; 3]>,
    max_diameter: f64,
    step: f32,
    walk: Walk,
) -> HoleReport {
    let mut report = HoleReport::default();
    for lp in walk_loops(faces, points.len(), walk) {
        let centroid = lp.iter().map(|&v| points[v as usize]).sum::<Vec3>() / lp.len() as f32;
        let radius = lp.iter().map(|&v| points[v as usize].distance(centroid)).fold(0.0f32, f32::max);
        if f64::from(2.0 * radius) > max_diameter {
            report.left_open += 1;
            continue;
        }
        cap(points, faces, &lp, centroid, radius, step);
        report.closed += 1;
    }
    report
}

/// The membrane cap of one loop (see the module docs).
fn cap(points: &mut Vec<Vec3>, faces: &mut Vec<[u32; 3]>, lp: &[u32], centroid: Vec3, radius: f32, step: f32) {
    let n = lp.len();
    let rings = ((radius / step).ceil() as usize).clamp(1, 64);
    // ring[0] is the loop itself; rings 1..rings are new points; the centre closes the cap.
    let first_new = points.len() as u32;
    let ring_id = |r: usize, i: usize| -> u32 {
        if r == 0 {
            lp[i % n]
        } else {
            first_new + ((r - 1) * n + i % n) as u32
        }
    };
    for r in 1..rings {
        let t = r as f32 / rings as f32;
        for &v in lp {
            points.push(points[v as usize].lerp(centroid, t));
        }
    }
    let centre = points.len() as u32;
    points.push(centroid);
    for r in 0..rings - 1 {
        for i in 0..n {
            let (a0, a1, b0, b1) = (ring_id(r, i), ring_id(r, i + 1), ring_id(r + 1, i), ring_id(r + 1, i + 1));
            faces.push([a1, a0, b0]);
            faces.push([a1, b0, b1]);
        }
    }
    for i in 0..n {
        faces.push([ring_id(rings - 1, i + 1), ring_id(rings - 1, i), centre]);
    }
    // Laplacian relaxation of the new points (Jacobi), the loop fixed: enough sweeps for the
    // loop's shape to reach the centre.
    let sweeps = 4 * rings * rings + 8;
    let mut next = points[first_new as usize..].to_vec();
    for _ in 0..sweeps {
        for r in 1..rings {
            for i in 0..n {
                let inner = if r + 1 < rings { points[ring_id(r + 1, i) as usize] } else { points[centre as usize] };
                let sum = points[ring_id(r, i + n - 1) as usize]
                    + points[ring_id(r, i + 1) as usize]
                    + points[ring_id(r - 1, i) as usize]
                    + inner;
                next[(r - 1) * n + i] = sum / 4.0;
            }
        }
        let last = (0..n).map(|i| points[ring_id(rings - 1, i) as usize]).sum::<Vec3>() / n as f32;
        next[(rings - 1) * n] = last;
        points[first_new as usize..].copy_from_slice(&next);
    }
}

#[cfg(test)]
mod tests {
    use super::super::tests::grid_with_hole;
    use super::*;
    use crate::mesh::shapes::grid;
    use crate::mesh::topology::analyze;
    use crate::mesh::Mesh;

    #[test]
    fn a_square_hole_in_a_plane_is_capped_flat_and_the_border_stays_open() {
        // A 10 × 10 grid with its middle 2 × 2 squares (8 faces) removed.
        let (mut points, mut faces) = grid_with_hole(10, 10, 1.0, [4.0, 4.0], [6.0, 6.0]);
        assert_eq!(faces.len(), 200 - 8);
        assert_eq!(boundary_loops(&faces, points.len()).len(), 2);
        let report = close_holes(&mut points, &mut faces, 4.0, 0.5, Walk::ChainsFirst);
        assert_eq!(report, HoleReport { closed: 1, left_open: 1 });
        let capped = Mesh::new(points, faces);
        let t = analyze(&capped);
        assert_eq!(t.boundary_edges, 40, "only the outer border is open");
        assert_eq!(t.nonmanifold_edges, 0);
        assert!(capped.points.iter().all(|p| p.z.abs() < 1e-6), "a flat hole gets a flat cap");
        // Area: the grid's 100 mm² again (the cap lies in the hole, folded nowhere).
        assert!((capped.surface_area() - 100.0).abs() < 1e-3, "{}", capped.surface_area());
        // Consistent winding: every cap normal points +z as the grid's.
        assert!(capped.normals.iter().all(|n| n.z > 0.99));
    }

    #[test]
    fn two_holes_touching_at_a_corner_are_both_capped() {
        // Two unit squares removed on a diagonal, sharing the corner (4, 4): that vertex has two
        // open half-edges leaving it (a pinched border).
        let m = grid(10, 10, 1.0);
        let inside = |c: Vec3, x: f32, y: f32| c.x > x && c.x < x + 1.0 && c.y > y && c.y < y + 1.0;
        let faces: Vec<[u32; 3]> = m
            .faces
            .iter()
            .copied()
            .filter(|f| {
                let c = f.iter().map(|&v| m.points[v as usize]).sum::<Vec3>() / 3.0;
                !inside(c, 3.0, 3.0) && !inside(c, 4.0, 4.0)
            })
            .collect();
        assert_eq!(faces.len(), 200 - 4);
        let loops = boundary_loops(&faces, m.points.len());
        // The outer border and the two squares, each a simple cycle of 40, 4 and 4 points.
        let mut sizes: Vec<usize> = loops.iter().map(Vec::len).collect();
        sizes.sort_unstable();
        assert_eq!(sizes, vec![4, 4, 40]);
        let (mut points, mut faces) = (m.points.clone(), faces);
        let report = close_holes(&mut points, &mut faces, 4.0, 0.5, Walk::ChainsFirst);
        assert_eq!(report, HoleReport { closed: 2, left_open: 1 });
        let t = analyze(&Mesh::new(points, faces));
        assert_eq!(t.boundary_edges, 40, "only the outer border is open");
        assert_eq!(t.nonmanifold_edges, 0);
    }
}
