//! The 4-PoSy position field (Instant Meshes §4.2, extrinsic form): one point `o` per vertex in
//! its tangent plane, standing for the square lattice `o + s·(i·q + j·n×q)` of spacing `s` in
//! the vertex's orientation frame. Neighbours are compared through the pair of their lattice
//! points that come closest near the point the two tangent planes share, and each vertex's
//! lattice is moved toward its neighbours' (Gauss–Seidel), coarse level to fine. At the end each
//! `o` is the lattice point nearest its vertex, so vertices that round to one lattice point
//! collapse into one output vertex (see `extract`).

use super::hierarchy::Level;
use glam::DVec3;

/// The point nearest to both `p0` and `p1` that lies on both tangent planes (`n0`, `n1`):
/// the minimiser of `|x−p0|² + |x−p1|²` under `n0·(x−p0) = 0` and `n1·(x−p1) = 0`, by
/// Lagrange multipliers (regularised where the planes are parallel).
pub fn middle_point(p0: DVec3, n0: DVec3, p1: DVec3, n1: DVec3) -> DVec3 {
    let c = n0.dot(n1);
    let r0 = 2.0 * n0.dot(p0 - p1);
    let r1 = 2.0 * n1.dot(p1 - p0);
    let d = 1.0 - c * c + 1e-4;
    let l0 = (r0 - c * r1) / d;
    let l1 = (r1 - c * r0) / d;
    (p0 + p1) * 0.5 + (n0 * l0 + n1 * l1) * 0.25
}

/// The lattice point of `(o, q, n, s)` at or below `p` in both lattice directions.
pub fn floor_4(o: DVec3, q: DVec3, n: DVec3, p: DVec3, s: f64) -> DVec3 {
    let t = n.cross(q);
    let d = p - o;
    o + q * ((q.dot(d) / s).floor() * s) + t * ((t.dot(d) / s).floor() * s)
}

/// The lattice point of `(o, q, n, s)` nearest `p`.
pub fn round_4(o: DVec3, q: DVec3, n: DVec3, p: DVec3, s: f64) -> DVec3 {
    let t = n.cross(q);
    let d = p - o;
    o + q * (round(q.dot(d) / s) * s) + t * (round(t.dot(d) / s) * s)
}

/// One vertex's lattice (`p` its position, `n` normal, `q` orientation, `o` lattice origin).
#[derive(Debug, Clone, Copy)]
pub struct Frame {
    /// Position.
    pub p: DVec3,
    /// Unit normal.
    pub n: DVec3,
    /// Unit orientation (tangent).
    pub q: DVec3,
    /// A lattice point.
    pub o: DVec3,
}

/// Of the two lattices, the pair of points (one each) that come closest, searched among the
/// four cell corners of each around the two planes' shared point.
pub fn compat_position(a: &Frame, b: &Frame, s: f64) -> (DVec3, DVec3) {
    let (ta, tb) = (a.n.cross(a.q), b.n.cross(b.q));
    let middle = middle_point(a.p, a.n, b.p, b.n);
    let (fa, fb) = (floor_4(a.o, a.q, a.n, middle, s), floor_4(b.o, b.q, b.n, middle, s));
    let corner = |f: DVec3, q: DVec3, t: DVec3, k: usize| f + (q * (k & 1) as f64 + t * ((k >> 1) & 1) as f64) * s;
    let mut best = (f64::INFINITY, fa, fb);
    for i in 0..4 {
        let x = corner(fa, a.q, ta, i);
        for j in 0..4 {
            let y = corner(fb, b.q, tb, j);
            let cost = x.distance_squared(y);
            if cost < best.0 {
                best = (cost, x, y);
            }
        }
    }
    (best.1, best.2)
}

/// Relaxes the lattice origins `o` on `level` with orientations `q` for `sweeps` sweeps (vertex
/// order: deterministic), each vertex ending on its lattice point nearest itself.
///
/// The same arithmetic as [`compat_position`] per neighbour, with what does not change during
/// the sweeps computed once: each vertex's second lattice direction `n×q`, and each edge's
/// [`middle_point`] (the geometry is fixed; only the origins move).
pub fn relax(level: &Level, q: &[DVec3], o: &mut [DVec3], s: f64, sweeps: usize) {
    // Each vertex's origin, `q` and `n×q` side by side: a neighbour's three are one read.
    let mut frames: Vec<[DVec3; 3]> = (0..level.len()).map(|i| [o[i], q[i], level.n[i].cross(q[i])]).collect();
    let middle: Vec<DVec3> = (0..level.len())
        .flat_map(|i| {
            level.neighbours(i).iter().map(move |&j| {
                let j = j as usize;
                middle_point(level.p[i], level.n[i], level.p[j], level.n[j])
            })
        })
        .collect();
    // Divisions are the sweeps' slowest instructions: the spacing's and the running means'
    // reciprocals are taken once.
    let inv_s = 1.0 / s;
    let most = (0..level.len()).map(|i| level.neighbours(i).len()).max().unwrap_or(0);
    let inv_count: Vec<f64> = (1..=most).map(|k| 1.0 / k as f64).collect();
    // Vertices that do not read each other are updated side by side (see
    // `Level::independent_groups`): the same arithmetic per vertex as in vertex order.
    let groups = level.independent_groups::<LANES>(GROUP_WINDOW);
    for _ in 0..sweeps {
        for group in &groups {
            // (Filled in place: `group.map` copied the lanes through memmove, 4% of the run.)
            let mut lanes =
                [Lane { first: 0, degree: 0, p: DVec3::ZERO, n: DVec3::ZERO, frame: [DVec3::ZERO; 3] }; LANES];
            for (lane, &i) in lanes.iter_mut().zip(group) {
                if i != u32::MAX {
                    let i = i as usize;
                    let first = level.start[i] as usize;
                    let degree = level.start[i + 1] as usize - first;
                    *lane = Lane { first, degree, p: level.p[i], n: level.n[i], frame: frames[i] };
                }
            }
            let most = lanes.iter().map(|l| l.degree).max().unwrap_or(0);
            for (k, &inv_k) in inv_count.iter().enumerate().take(most) {
                for lane in &mut lanes {
                    if k >= lane.degree {
                        continue;
                    }
                    let [sum, qi, ti] = lane.frame;
                    let e = lane.first + k;
                    let [oj, qj, tj] = frames[level.adj[e] as usize];
                    let (x, y) = closest_corners(sum, qi, ti, oj, qj, tj, middle[e], s, inv_s);
                    let mut sum = (x * k as f64 + y) * inv_k;
                    sum -= lane.n * lane.n.dot(sum - lane.p);
                    lane.frame[0] = sum;
                }
            }
            for (&i, lane) in group.iter().zip(&lanes) {
                if i != u32::MAX {
                    let [sum, qi, _] = lane.frame;
                    frames[i as usize][0] = round_4(sum, qi, lane.n, lane.p, s);
                }
            }
        }
    }
    for (x, f) in o.iter_mut().zip(&frames) {
        *x = f[0];
    }
}

/// Vertices updated side by side in a sweep (see [`relax`]).
const LANES: usize = 4;
/// How far ahead (vertices) a sweep looks for a vertex to update beside the next one.
const GROUP_WINDOW: usize = 32;

/// One vertex's update in flight: its neighbours' run in the rows, position, normal, and its
/// frame `[running mean, q, n×q]`.
#[derive(Clone, Copy)]
struct Lane {
    first: usize,
    degree: usize,
    p: DVec3,
    n: DVec3,
    frame: [DVec3; 3],
}

/// [`compat_position`] on frames given by origin, `q` and `t = n×q`, with their shared point
/// `middle` already found: the closest pair among the four cell corners of each lattice.
#[allow(clippy::too_many_arguments)]
#[inline]
fn closest_corners(
    oa: DVec3,
    qa: DVec3,
    ta: DVec3,
    ob: DVec3,
    qb: DVec3,
    tb: DVec3,
    middle: DVec3,
    s: f64,
    inv_s: f64,
) -> (DVec3, DVec3) {
    let cell_floor = |o: DVec3, q: DVec3, t: DVec3| {
        let d = middle - o;
        o + q * (floor(q.dot(d) * inv_s) * s) + t * (floor(t.dot(d) * inv_s) * s)
    };
    let (fa, fb) = (cell_floor(oa, qa, ta), cell_floor(ob, qb, tb));
    // The cell's corners `f + (i·q + j·t)·s`, i, j in {0, 1}, with the products by 0 and 1 left out.
    let corners = |f: DVec3, q: DVec3, t: DVec3| [f, f + q * s, f + t * s, f + (q + t) * s];
    let (xa, yb) = (corners(fa, qa, ta), corners(fb, qb, tb));
    // For each corner y of b's cell, the corner of a's cell nearest it is the one on y's side of
    // the cell's middle lines (the corners lie in a's tangent plane, so the distance off the
    // plane is the same for all four): 4 candidate pairs instead of all 16.
    let half = 0.5 * s;
    // The best pair is kept as indices, chosen without branches (which pair wins is as good as
    // random: a mispredicted branch per neighbour cost more than the comparisons). No pair
    // (all costs NaN) leaves indices 0 and 0: the cells' floors `fa`, `fb`.
    let (mut best, mut best_x, mut best_y) = (f64::INFINITY, 0, 0);
    for (m, y) in yb.into_iter().enumerate() {
        let e = y - fa;
        let k = usize::from(e.dot(qa) > half) | (usize::from(e.dot(ta) > half) << 1);
        let cost = xa[k].distance_squared(y);
        let better = cost < best;
        best = if better { cost } else { best };
        best_x = if better { k } else { best_x };
        best_y = if better { m } else { best_y };
    }
    (xa[best_x], yb[best_y])
}

/// `x.floor()` without the libm call (it dominated the sweeps): exact for `|x| < 2⁶³`, which
/// lattice indices (distances over the spacing) always are.
#[inline]
fn floor(x: f64) -> f64 {
    let t = x as i64 as f64;
    if t > x {
        t - 1.0
    } else {
        t
    }
}

/// `x.round()` (half away from zero) without the libm call, as [`floor`]: exact for
/// `|x| < 2⁶³`; larger (or not finite) goes to `f64::round`.
#[inline]
fn round(x: f64) -> f64 {
    if x.is_nan() || x.abs() >= 9.2e18 {
        return x.round();
    }
    let t = x as i64 as f64;
    let rest = x - t;
    let r = if rest >= 0.5 {
        t + 1.0
    } else if rest <= -0.5 {
        t - 1.0
    } else {
        t
    };
    // (A zero keeps `x`'s sign, as `f64::round` gives it: −0.3 rounds to −0.)
    r.copysign(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The sweeps one vertex at a time in vertex order (as [`relax`] did before it updated
    /// independent vertices side by side).
    fn relax_in_order(level: &Level, q: &[DVec3], o: &mut [DVec3], s: f64, sweeps: usize) {
        let mut frames: Vec<[DVec3; 3]> = (0..level.len()).map(|i| [o[i], q[i], level.n[i].cross(q[i])]).collect();
        for _ in 0..sweeps {
            for i in 0..level.len() {
                let (p, n) = (level.p[i], level.n[i]);
                let [mut sum, qi, ti] = frames[i];
                for (k, &j) in level.neighbours(i).iter().enumerate() {
                    let [oj, qj, tj] = frames[j as usize];
                    let middle = middle_point(p, n, level.p[j as usize], level.n[j as usize]);
                    let (x, y) = closest_corners(sum, qi, ti, oj, qj, tj, middle, s, 1.0 / s);
                    sum = (x * k as f64 + y) * (1.0 / (k + 1) as f64);
                    sum -= n * n.dot(sum - p);
                }
                frames[i][0] = round_4(sum, qi, n, p, s);
            }
        }
        for (x, f) in o.iter_mut().zip(&frames) {
            *x = f[0];
        }
    }

    #[test]
    fn sweeps_side_by_side_give_the_vertex_order_result_bit_for_bit() {
        let level = crate::mesh::quad::field::hierarchy::tests::sphere_level();
        // Orientations and origins from a fixed pseudo-random sequence, in the tangent planes.
        let mut unit = crate::mesh::quad::field::hierarchy::tests::pseudo_random(7);
        let mut q = Vec::new();
        let mut o = Vec::new();
        for i in 0..level.len() {
            let (p, n) = (level.p[i], level.n[i]);
            let v = DVec3::new(unit(), unit(), unit());
            q.push((v - n * n.dot(v)).normalize());
            let w = DVec3::new(unit(), unit(), unit()) * 3.0;
            o.push(p + w - n * n.dot(w));
        }
        let (mut a, mut b) = (o.clone(), o.clone());
        relax(&level, &q, &mut a, 1.5, 4);
        relax_in_order(&level, &q, &mut b, 1.5, 4);
        assert!(a.iter().zip(&o).filter(|(x, y)| x.distance(**y) > 0.1).count() > 100, "the sweeps moved the origins");
        crate::mesh::quad::field::hierarchy::tests::assert_same_bits(&a, &b);
    }

    #[test]
    fn round_without_libm_is_f64_round() {
        let mut values = vec![0.0, -0.0, 0.5, -0.5, 1.5, -1.5, 2.5, 0.49999999999999994, -0.49999999999999994];
        values.extend([4503599627370495.5, -4503599627370497.0, 1e300, f64::INFINITY, -f64::INFINITY]);
        for k in -2000..2000 {
            values.push(k as f64 * 0.2501);
            values.push(k as f64 + 0.5);
        }
        for x in values {
            assert_eq!(round(x).to_bits(), x.round().to_bits(), "{x}");
        }
        assert!(round(f64::NAN).is_nan());
    }

    #[test]
    fn middle_point_lies_on_both_planes() {
        let (p0, n0) = (DVec3::new(0.0, 0.0, 0.0), DVec3::Z);
        let (p1, n1) = (DVec3::new(1.0, 0.0, 0.2), DVec3::new(-0.3, 0.0, 1.0).normalize());
        let m = middle_point(p0, n0, p1, n1);
        assert!(n0.dot(m - p0).abs() < 1e-3, "{m}");
        assert!(n1.dot(m - p1).abs() < 1e-3, "{m}");
    }

    #[test]
    fn lattices_offset_by_whole_cells_agree() {
        let s = 2.0;
        let a = Frame { p: DVec3::ZERO, n: DVec3::Z, q: DVec3::X, o: DVec3::new(0.3, 0.1, 0.0) };
        // The same lattice, given by another of its points and a quarter-turned frame.
        let b = Frame { p: DVec3::new(1.5, 0.5, 0.0), n: DVec3::Z, q: DVec3::Y, o: DVec3::new(4.3, -1.9, 0.0) };
        let (x, y) = compat_position(&a, &b, s);
        assert!(x.distance(y) < 1e-9, "{x} {y}");
        let r = round_4(a.o, a.q, a.n, DVec3::new(2.9, 0.0, 0.0), s);
        assert!(r.distance(DVec3::new(2.3, 0.1, 0.0)) < 1e-9, "{r}");
    }
}
