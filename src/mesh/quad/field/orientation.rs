//! The 4-RoSy orientation field (Instant Meshes §4.1, extrinsic form): one tangent direction
//! `q` per vertex standing for the four directions `±q`, `±n×q`. Neighbours are compared through
//! the pair of their representatives that agree best, and each vertex is relaxed toward the
//! weighted mean of its neighbours (Gauss–Seidel), coarse level to fine. A per-vertex target
//! direction (principal curvature where the surface is clearly anisotropic, else the subject's
//! up) pulls with a small weight, so the field follows the shape without losing smoothness.

use super::hierarchy::Level;
use glam::{DMat3, DVec3};

/// Of the representatives `{q0, n0×q0}` and `{±q1, ±n1×q1}`, the two that agree best (the
/// second signed to agree with the first).
pub fn compat_4(q0: DVec3, n0: DVec3, q1: DVec3, n1: DVec3) -> (DVec3, DVec3) {
    let a = [q0, n0.cross(q0)];
    let b = [q1, n1.cross(q1)];
    let mut best = (0usize, 0usize, f64::NEG_INFINITY, 1.0);
    for (i, ai) in a.iter().enumerate() {
        for (j, bj) in b.iter().enumerate() {
            let d = ai.dot(*bj);
            if d.abs() > best.2 {
                best = (i, j, d.abs(), d.signum());
            }
        }
    }
    (a[best.0], b[best.1] * best.3)
}

/// The 4-RoSy rotation, 0..4 quarter turns about `n1`, that brings `q1` closest to `q0`
/// (`q1` rotated k times: `q1`, `n1×q1`, `−q1`, `−n1×q1`).
pub fn match_index(q0: DVec3, q1: DVec3, n1: DVec3) -> u8 {
    let t1 = n1.cross(q1);
    let dq = q0.dot(q1);
    let dt = q0.dot(t1);
    if dq.abs() >= dt.abs() {
        if dq >= 0.0 {
            0
        } else {
            2
        }
    } else if dt >= 0.0 {
        1
    } else {
        3
    }
}

/// `q` rotated `k` quarter turns about `n`.
pub fn rotate(q: DVec3, n: DVec3, k: u8) -> DVec3 {
    match k % 4 {
        0 => q,
        1 => n.cross(q),
        2 => -q,
        _ => -n.cross(q),
    }
}

/// `v` made tangent to the unit normal `n` and unit length; `None` when it is (nearly) along `n`.
pub fn tangent(v: DVec3, n: DVec3) -> Option<DVec3> {
    let t = v - n * n.dot(v);
    let len2 = t.length_squared();
    // `t / |t|` as `normalize` computes it, without taking the dot product again.
    (len2 > 1e-18).then(|| t * (1.0 / len2.sqrt()))
}

/// Any unit tangent of `n` (stable: from the world axis least aligned with it).
pub fn any_tangent(n: DVec3) -> DVec3 {
    let a = n.abs();
    let axis = if a.x <= a.y && a.x <= a.z {
        DVec3::X
    } else if a.y <= a.z {
        DVec3::Y
    } else {
        DVec3::Z
    };
    tangent(axis, n).unwrap_or(DVec3::X)
}

/// A per-vertex pull toward a direction.
#[derive(Debug, Clone, Copy)]
pub struct Target {
    /// Unit tangent direction (a 4-RoSy representative).
    pub dir: DVec3,
    /// Weight, in units of one neighbour (0: free).
    pub weight: f64,
}

/// Relaxes `q` on `level` for `sweeps` Gauss–Seidel sweeps (in vertex order: deterministic).
///
/// The same arithmetic as [`compat_4`] per neighbour, with each vertex's second representative
/// `n×q` kept beside `q` (updated when `q` is) instead of recomputed for every pair.
pub fn relax(level: &Level, q: &mut [DVec3], targets: &[Target], sweeps: usize) {
    // Each vertex's `q` and `n×q` side by side: a neighbour's two are one read.
    let mut frames: Vec<[DVec3; 2]> = (0..level.len()).map(|i| [q[i], level.n[i].cross(q[i])]).collect();
    let target_t: Vec<DVec3> = (0..level.len()).map(|i| level.n[i].cross(targets[i].dir)).collect();
    // Vertices that do not read each other are updated side by side (see
    // `Level::independent_groups`): the same arithmetic per vertex as in vertex order, with the
    // square roots and divisions of several vertices in flight at once.
    let groups = level.independent_groups::<LANES>(GROUP_WINDOW);
    for _ in 0..sweeps {
        for group in &groups {
            // (Filled in place: `group.map` copies the lanes through memmove.)
            let mut lanes = [Lane { first: 0, degree: 0, n: DVec3::ZERO, sum: DVec3::ZERO, weight: 0.0 }; LANES];
            for (lane, &i) in lanes.iter_mut().zip(group) {
                if i != u32::MAX {
                    let i = i as usize;
                    let first = level.start[i] as usize;
                    let degree = level.start[i + 1] as usize - first;
                    *lane = Lane { first, degree, n: level.n[i], sum: frames[i][0], weight: 0.0 };
                }
            }
            let most = lanes.iter().map(|l| l.degree).max().unwrap_or(0);
            for k in 0..most {
                for lane in &mut lanes {
                    if k < lane.degree {
                        let [qj, tj] = frames[level.adj[lane.first + k] as usize];
                        lane.add(qj, tj, 1.0);
                    }
                }
            }
            for (&i, lane) in group.iter().zip(&mut lanes) {
                if i == u32::MAX {
                    continue;
                }
                let i = i as usize;
                let target = targets[i];
                if target.weight > 0.0 {
                    lane.add(target.dir, target_t[i], target.weight);
                }
                frames[i] = [lane.sum, lane.n.cross(lane.sum)];
            }
        }
    }
    for (x, f) in q.iter_mut().zip(&frames) {
        *x = f[0];
    }
}

/// Vertices updated side by side in a sweep (see [`relax`]).
const LANES: usize = 4;
/// How far ahead (vertices) a sweep looks for a vertex to update beside the next one.
const GROUP_WINDOW: usize = 32;

/// One vertex's update in flight: its neighbours' run in the rows, normal, running mean and
/// the weight in it.
#[derive(Clone, Copy)]
struct Lane {
    first: usize,
    degree: usize,
    n: DVec3,
    sum: DVec3,
    weight: f64,
}

impl Lane {
    /// Takes `other` (with `other_t`, its quarter turn) into the mean with weight `w`, through
    /// the representatives that agree best.
    #[inline]
    fn add(&mut self, other: DVec3, other_t: DVec3, w: f64) {
        let (a, b) = best_pair(self.sum, self.n.cross(self.sum), other, other_t);
        let s = a * self.weight + b * w;
        self.weight += w;
        if let Some(t) = tangent(s, self.n) {
            self.sum = t;
        }
    }
}

/// [`compat_4`] on representatives given with their quarter turns (`a0`, `b0 = n0×a0`, and
/// `a1`, `b1 = n1×a1`): the pair that agrees best, the second signed to agree with the first.
#[inline]
fn best_pair(a0: DVec3, b0: DVec3, a1: DVec3, b1: DVec3) -> (DVec3, DVec3) {
    let d = [a0.dot(a1), a0.dot(b1), b0.dot(a1), b0.dot(b1)];
    let mut best = 0;
    for k in 1..4 {
        if d[k].abs() > d[best].abs() {
            best = k;
        }
    }
    let first = if best < 2 { a0 } else { b0 };
    let second = if best % 2 == 0 { a1 } else { b1 };
    (first, second * d[best].signum())
}

/// Triangles of `mesh` around which the field `q` (on `level`, level 0 of the mesh) does not
/// come back to itself: carried from corner to corner by the best-matching representative, it
/// returns turned by a quarter turn or more.
pub fn singular_faces(mesh: &crate::mesh::Mesh, level: &Level, q: &[DVec3]) -> usize {
    mesh.faces
        .iter()
        .filter(|f| {
            let [a, b, c] = f.map(|v| v as usize);
            let mut cur = q[a];
            for v in [b, c, a] {
                cur = rotate(q[v], level.n[v], match_index(cur, q[v], level.n[v]));
            }
            match_index(q[a], cur, level.n[a]) != 0 && q[a].dot(cur) < 0.5
        })
        .count()
}

/// Combines the 4-RoSy directions `(dir, normal, weight)` into one tangent of `n` (the
/// restriction of a field or of targets to a coarser vertex).
pub fn combine(items: impl IntoIterator<Item = (DVec3, DVec3, f64)>, n: DVec3) -> Option<(DVec3, f64)> {
    let mut sum: Option<DVec3> = None;
    let mut weight = 0.0;
    for (d, dn, w) in items {
        if w <= 0.0 {
            continue;
        }
        let Some(d) = tangent(d, n).or_else(|| tangent(d, dn)) else { continue };
        match sum {
            None => {
                sum = Some(d);
                weight = w;
            }
            Some(s) => {
                let (a, b) = compat_4(s, n, d, n);
                let t = a * weight + b * w;
                weight += w;
                if let Some(t) = tangent(t, n) {
                    sum = Some(t);
                }
            }
        }
    }
    sum.map(|s| (s, weight))
}

/// The principal curvature direction per vertex and its anisotropy in `[0, 1]`
/// (`(|k1| − |k2|) / (|k1| + |k2|)`, 0 where flat or umbilic), from a least-squares fit of the
/// second fundamental form to the normal change along each edge, averaged over the one-ring.
/// `scale` (mm) is the field's spacing: curvature under `0.02 / scale` counts as flat.
pub fn principal_directions(level: &Level, scale: f64) -> Vec<(DVec3, f64)> {
    // Per vertex: the fitted shape operator as a 3×3 tangent tensor.
    let tensors: Vec<DMat3> = (0..level.len())
        .map(|i| {
            let n = level.n[i];
            let b1 = any_tangent(n);
            let b2 = n.cross(b1);
            // Normal equations of a x² + 2b xy + c y² = κ over the edges.
            let mut m = [[0.0f64; 3]; 3];
            let mut r = [0.0f64; 3];
            for &j in level.neighbours(i) {
                let e = level.p[j as usize] - level.p[i];
                let len2 = e.length_squared();
                if len2 <= 0.0 {
                    continue;
                }
                let k = (level.n[j as usize] - n).dot(e) / len2;
                let (x, y) = (e.dot(b1), e.dot(b2));
                let l = (x * x + y * y).sqrt();
                if l <= 0.0 {
                    continue;
                }
                let row = [(x / l) * (x / l), 2.0 * (x / l) * (y / l), (y / l) * (y / l)];
                for a in 0..3 {
                    for b in 0..3 {
                        m[a][b] += row[a] * row[b];
                    }
                    r[a] += row[a] * k;
                }
            }
            let Some([a, b, c]) = solve3(m, r) else { return DMat3::ZERO };
            let outer = |u: DVec3, v: DVec3| DMat3::from_cols(u * v.x, u * v.y, u * v.z);
            outer(b1, b1) * a + (outer(b1, b2) + outer(b2, b1)) * b + outer(b2, b2) * c
        })
        .collect();
    (0..level.len())
        .map(|i| {
            let n = level.n[i];
            let mut t = tensors[i] * level.area[i];
            let mut w = level.area[i];
            for &j in level.neighbours(i) {
                t += tensors[j as usize] * level.area[j as usize];
                w += level.area[j as usize];
            }
            if w <= 0.0 {
                return (any_tangent(n), 0.0);
            }
            let t = t * (1.0 / w);
            let b1 = any_tangent(n);
            let b2 = n.cross(b1);
            let (a, b, c) = ((t * b1).dot(b1), (t * b2).dot(b1), (t * b2).dot(b2));
            // Eigen of [[a b] [b c]].
            let mean = 0.5 * (a + c);
            let rad = (0.25 * (a - c) * (a - c) + b * b).sqrt();
            let (k1, k2) = (mean + rad, mean - rad);
            let (big, small) = if k1.abs() >= k2.abs() { (k1, k2) } else { (k2, k1) };
            let angle = 0.5 * (2.0 * b).atan2(a - c);
            let dir = b1 * angle.cos() + b2 * angle.sin();
            let total = big.abs() + small.abs();
            let aniso = if big.abs() * scale < 0.02 || total <= 0.0 { 0.0 } else { (big.abs() - small.abs()) / total };
            (dir, aniso)
        })
        .collect()
}

/// Solves the symmetric 3×3 system `m x = r` (Cramer); `None` when singular.
fn solve3(m: [[f64; 3]; 3], r: [f64; 3]) -> Option<[f64; 3]> {
    let mat = DMat3::from_cols_array_2d(&m).transpose();
    let det = mat.determinant();
    if det.abs() < 1e-12 {
        return None;
    }
    Some((mat.inverse() * DVec3::from_array(r)).to_array())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The sweeps one vertex at a time in vertex order (as [`relax`] did before it updated
    /// independent vertices side by side).
    fn relax_in_order(level: &Level, q: &mut [DVec3], targets: &[Target], sweeps: usize) {
        let mut frames: Vec<[DVec3; 2]> = (0..level.len()).map(|i| [q[i], level.n[i].cross(q[i])]).collect();
        for _ in 0..sweeps {
            for i in 0..level.len() {
                let n = level.n[i];
                let mut sum = frames[i][0];
                let mut weight = 0.0;
                let add = |sum: &mut DVec3, weight: &mut f64, other: DVec3, other_t: DVec3, w: f64| {
                    let (a, b) = best_pair(*sum, n.cross(*sum), other, other_t);
                    let s = a * *weight + b * w;
                    *weight += w;
                    if let Some(t) = tangent(s, n) {
                        *sum = t;
                    }
                };
                for &j in level.neighbours(i) {
                    let [qj, tj] = frames[j as usize];
                    add(&mut sum, &mut weight, qj, tj, 1.0);
                }
                let target = targets[i];
                if target.weight > 0.0 {
                    add(&mut sum, &mut weight, target.dir, n.cross(target.dir), target.weight);
                }
                frames[i] = [sum, n.cross(sum)];
            }
        }
        for (x, f) in q.iter_mut().zip(&frames) {
            *x = f[0];
        }
    }

    #[test]
    fn sweeps_side_by_side_give_the_vertex_order_result_bit_for_bit() {
        let level = crate::mesh::quad::field::hierarchy::tests::sphere_level();
        // Directions and targets from a fixed pseudo-random sequence, in the tangent planes;
        // every third vertex pulled toward its target.
        let mut unit = crate::mesh::quad::field::hierarchy::tests::pseudo_random(11);
        let mut q = Vec::new();
        let mut targets = Vec::new();
        for (i, &n) in level.n.iter().enumerate() {
            let v = DVec3::new(unit(), unit(), unit());
            q.push(tangent(v, n).unwrap_or_else(|| any_tangent(n)));
            let w = DVec3::new(unit(), unit(), unit());
            let dir = tangent(w, n).unwrap_or_else(|| any_tangent(n));
            targets.push(Target { dir, weight: if i % 3 == 0 { 0.3 } else { 0.0 } });
        }
        let (mut a, mut b) = (q.clone(), q.clone());
        relax(&level, &mut a, &targets, 4);
        relax_in_order(&level, &mut b, &targets, 4);
        assert!(a.iter().zip(&q).filter(|(x, y)| x.dot(**y).abs() < 0.9).count() > 100, "the sweeps turned q");
        crate::mesh::quad::field::hierarchy::tests::assert_same_bits(&a, &b);
    }

    #[test]
    fn compat_picks_the_agreeing_pair() {
        let n = DVec3::Z;
        // q1 is q0 turned by 90° + 5°: the representative n×q1 … agrees with q0 up to sign.
        let q0 = DVec3::X;
        let a = 95f64.to_radians();
        let q1 = DVec3::new(a.cos(), a.sin(), 0.0);
        let (x, y) = compat_4(q0, n, q1, n);
        assert!(x.dot(y) > 0.99, "{x} {y}");
        assert_eq!(rotate(q1, n, match_index(q0, q1, n)).dot(q0).signum(), 1.0);
        assert!(rotate(q1, n, match_index(q0, q1, n)).dot(q0) > 0.99);
    }

    #[test]
    fn combine_averages_across_quarter_turns() {
        let n = DVec3::Z;
        let d1 = DVec3::new(10f64.to_radians().cos(), 10f64.to_radians().sin(), 0.0);
        let d2 = DVec3::new(-(10f64.to_radians().sin()), 10f64.to_radians().cos(), 0.0); // 100°
        let (s, w) = combine([(DVec3::X, n, 1.0), (d1, n, 1.0), (d2, n, 1.0)], n).unwrap();
        assert_eq!(w, 3.0);
        // All three are within 10° of X as 4-RoSy directions.
        let best = s.dot(DVec3::X).abs().max(s.dot(DVec3::Y).abs());
        assert!(best > 0.98, "{s}");
    }
}
