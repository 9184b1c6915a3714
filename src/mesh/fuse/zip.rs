//! Zippering narrow gaps: two stretches of open border that face each other across a gap no
//! wider than a limit are joined by a strip of triangles (in the spirit of Turk & Levoy's
//! zippered range images).
//!
//! A hole cap ([`super::holes`]) closes a loop by its diameter, so a long narrow slit (its
//! diameter is its length) or the strip between two pieces (no loop at all) stays open. The
//! zipper works on stretches instead:
//! 1. every border vertex gets a tangent (along its loop, the way the faces run), a normal
//!    (its faces', smoothed along the loop) and the outward direction `tangent × normal`, the
//!    open side of the border in the surface's tangent plane;
//! 2. its partner is the nearest border vertex within the limit that faces it: the gap lies on
//!    the open side of both ([`COS_OPEN`], [`MIN_OPEN`]), the two borders run opposite ways ([`COS_ALONG`],
//!    as two sheets of one orientation do where they face each other), their normals agree
//!    ([`COS_NORMAL`]: the two sides of a thin wall face opposite ways and are never paired),
//!    and on one loop, the way round between them is much longer than the gap (a slit, not a
//!    wiggle of the border); the straight way between them crosses no face;
//! 3. runs: consecutive border vertices whose partners walk back along one loop, at least
//!    [`MIN_RUN`] vertices; the longest first, each border vertex in one strip at most;
//! 4. the strip: rows between the two stretches, as many as the mean gap holds voxel steps,
//!    each row as many points as its share of the two borders', triangulated row to row by
//!    the shorter diagonal, then relaxed by Laplacian smoothing with the two borders and the
//!    two end columns held (the membrane of the hole caps, on a strip);
//! 5. checks before it is kept: no strip triangle turns against the normals of the borders it
//!    joins (no fold), none is degenerate, and no strip edge crosses a face of the surface or
//!    of an earlier strip.
//!
//! The strip's two end columns stay open; where a slit is zipped end to end they close the
//! small loops at its tips, which the second hole pass caps.

use super::holes::boundary_loops;
use crate::mesh::cells::CellHash;
use glam::{DVec3, Vec3};

/// The gap, seen in each border's tangent plane, within about 55° of its outward direction.
pub const COS_OPEN: f64 = 0.57;
/// And within about 72° of it in 3D: the gap may dip out of a border's plane (an ear standing
/// off the side of the head meets the cheek's border at about 60° to its own plane), but not
/// run along its normal (a sheet lying over another).
pub const MIN_OPEN: f64 = 0.3;
/// The two borders' tangents at least 120° apart (they run opposite ways).
pub const COS_ALONG: f64 = -0.5;
/// The two borders' normals within about 80° of each other.
pub const COS_NORMAL: f64 = 0.17;
/// A strip triangle turned more than 90° from the ruled surface between the two stretches is a
/// fold (the borders are ragged at the voxel scale: a tiny triangle on them may stand at 80°).
const COS_NO_FOLD: f64 = 0.0;
/// A notch of a border is filled by the triangle of its vertex and neighbours when that
/// triangle is within about 70° of the sheet's normal there.
const COS_NOTCH: f64 = 0.34;
/// The shorter stretch at least this share of the longer one's length (else the strip is a fan).
pub const MIN_LENGTH_RATIO: f64 = 0.4;
/// The fewest border vertices in a run that is zipped.
pub const MIN_RUN: usize = 5;
/// On one loop, the way round between partners at least this many times the gap.
const LOOP_RATIO: f64 = 2.0;
/// How far back along the partner loop the partner may move from one vertex to the next
/// (vertices; a little forward is jitter).
const MAX_BACK: i64 = 8;
const MAX_FORWARD: i64 = 2;

/// One border vertex: where it is on which loop, and its frame.
#[derive(Debug, Clone, Copy)]
struct Border {
    id: u32,
    lp: u32,
    at: u32,
    p: DVec3,
    t: DVec3,
    n: DVec3,
    o: DVec3,
}

/// Joins every narrow gap of the mesh `(points, faces)` whose borders face each other across at
/// most `max_gap` mm (see the module docs), adding points and faces after the ones there are;
/// `step` (mm, > 0) is the row spacing. Returns the number of strips added.
pub fn zip_gaps(points: &mut Vec<Vec3>, faces: &mut Vec<[u32; 3]>, max_gap: f64, step: f32) -> usize {
    if max_gap <= 0.0 || faces.is_empty() {
        return 0;
    }
    let loops = boundary_loops(faces, points.len());
    if loops.is_empty() {
        return 0;
    }
    let border = frames(points, faces, &loops);
    // Arc length along each loop from its first vertex, and each loop's length.
    let arc: Vec<Vec<f64>> = loops
        .iter()
        .map(|lp| {
            let mut s = vec![0.0];
            for i in 1..=lp.len() {
                let d = points[lp[i - 1] as usize].as_dvec3().distance(points[lp[i % lp.len()] as usize].as_dvec3());
                s.push(s[i - 1] + d);
            }
            s
        })
        .collect();
    let mut near = CellHash::new(max_gap);
    for (k, b) in border.iter().enumerate() {
        near.insert(k as u32, b.p, b.p);
    }
    let mut surface = CellHash::new(max_gap.max(f64::from(step)));
    for (i, f) in faces.iter().enumerate() {
        let c = f.map(|v| points[v as usize].as_dvec3());
        surface.insert(i as u32, c[0].min(c[1]).min(c[2]), c[0].max(c[1]).max(c[2]));
    }
    // Index of the first border entry of each loop (border is loop by loop, in order).
    let mut first = vec![0usize; loops.len() + 1];
    for l in 0..loops.len() {
        first[l + 1] = first[l] + loops[l].len();
    }
    let partner: Vec<Option<usize>> =
        (0..border.len()).map(|k| best_partner(k, &border, &near, &arc, max_gap, points, faces, &surface)).collect();

    let runs = runs(&loops, &first, &partner, &border);
    let mut used = vec![false; border.len()];
    let mut zipped = 0;
    // EDGELIT_TRACE_ZIP=1: each strip made or refused, on stderr.
    let trace = std::env::var_os("EDGELIT_TRACE_ZIP").is_some();
    for run in runs {
        let a = run;
        let (pa0, pam) = (partner[a[0]].expect("runs are partnered"), partner[*a.last().unwrap()].unwrap());
        let bl = border[pa0].lp as usize;
        let len = loops[bl].len();
        // The partner stretch runs back along its loop from a[0]'s partner to a[m]'s.
        let (j0, jm) = (border[pa0].at as usize, border[pam].at as usize);
        let span = (j0 + len - jm) % len;
        if span + 1 < 2 || span > 3 * a.len() + 8 {
            continue;
        }
        let b: Vec<usize> = (0..=span).map(|s| first[bl] + (j0 + len - s) % len).collect();
        if a.iter().chain(&b).any(|&k| used[k]) || a.iter().any(|&k| b.iter().any(|&j| border[j].id == border[k].id)) {
            continue;
        }
        // Two stretches of comparable length: a strip from many points to a few is a fan.
        let length = |s: &[usize]| s.windows(2).map(|w| border[w[0]].p.distance(border[w[1]].p)).sum::<f64>();
        let (la, lb) = (length(&a), length(&b));
        if la.min(lb) < MIN_LENGTH_RATIO * la.max(lb) {
            if trace {
                eprintln!(
                    "zip: run of {} at {:.1?} refused: a fan ({la:.1} mm against {lb:.1} mm)",
                    a.len(),
                    border[a[0]].p
                );
            }
            continue;
        }
        let ids = |s: &[usize]| s.iter().map(|&k| border[k].id).collect::<Vec<u32>>();
        let normals = |s: &[usize]| s.iter().map(|&k| border[k].n).collect::<Vec<DVec3>>();
        let (new_points, new_faces) =
            match strip(points, &ids(&a), &ids(&b), &normals(&a), &normals(&b), step, faces, &surface) {
                Ok(s) => s,
                Err(why) => {
                    if trace {
                        eprintln!("zip: run of {} at {:.1?} refused: {why}", a.len(), border[a[0]].p);
                    }
                    continue;
                }
            };
        if trace {
            let w: f64 =
                a.iter().map(|&k| border[k].p.distance(border[partner[k].unwrap()].p)).sum::<f64>() / a.len() as f64;
            eprintln!(
                "zip: strip of {} + {} border vertices, mean gap {w:.2} mm, {} faces, from {:.1?} to {:.1?}",
                a.len(),
                b.len(),
                new_faces.len(),
                border[a[0]].p,
                border[*a.last().unwrap()].p
            );
        }
        for &k in a.iter().chain(&b) {
            used[k] = true;
        }
        let base = faces.len();
        points.extend(new_points);
        faces.extend(new_faces);
        for (i, f) in faces.iter().enumerate().skip(base) {
            let c = f.map(|v| points[v as usize].as_dvec3());
            surface.insert(i as u32, c[0].min(c[1]).min(c[2]), c[0].max(c[1]).max(c[2]));
        }
        zipped += 1;
    }
    zipped
}

/// Each loop's vertices with their frames, loop by loop in order.
fn frames(points: &[Vec3], faces: &[[u32; 3]], loops: &[Vec<u32>]) -> Vec<Border> {
    let mut on_border = vec![u32::MAX; points.len()];
    let mut slot = 0u32;
    for lp in loops {
        for &v in lp {
            if on_border[v as usize] == u32::MAX {
                on_border[v as usize] = slot;
                slot += 1;
            }
        }
    }
    // Area-weighted normals of the border vertices' faces.
    let mut normal = vec![DVec3::ZERO; slot as usize];
    for f in faces {
        let c = f.map(|v| points[v as usize].as_dvec3());
        let n = (c[1] - c[0]).cross(c[2] - c[0]);
        for &v in f {
            let s = on_border[v as usize];
            if s != u32::MAX {
                normal[s as usize] += n;
            }
        }
    }
    let mut out = Vec::new();
    for (l, lp) in loops.iter().enumerate() {
        let n = lp.len();
        let p = |i: usize| points[lp[i % n] as usize].as_dvec3();
        for i in 0..n {
            // Smoothed over five vertices along the loop: the surface nets' border is jagged.
            let t = (p(i + 2) + p(i + 1) - p(i + n - 1) - p(i + n - 2)).normalize_or_zero();
            let nn = (0..5).map(|d| normal[on_border[lp[(i + n + d - 2) % n] as usize] as usize]).sum::<DVec3>();
            let nn = (nn - t * nn.dot(t)).normalize_or_zero();
            let o = t.cross(nn).normalize_or_zero();
            out.push(Border { id: lp[i], lp: l as u32, at: i as u32, p: p(i), t, n: nn, o });
        }
    }
    out
}

/// The nearest border vertex facing border vertex `k` across a gap of at most `max_gap` (see
/// the module docs), if any.
#[allow(clippy::too_many_arguments)]
fn best_partner(
    k: usize,
    border: &[Border],
    near: &CellHash,
    arc: &[Vec<f64>],
    max_gap: f64,
    points: &[Vec3],
    faces: &[[u32; 3]],
    surface: &CellHash,
) -> Option<usize> {
    let v = border[k];
    if v.o == DVec3::ZERO {
        return None;
    }
    let mut best: Option<(f64, usize)> = None;
    near.around(v.p, max_gap, |w| {
        let w = w as usize;
        let u = border[w];
        let d = u.p - v.p;
        let dist = d.length();
        if w == k || u.id == v.id || dist > max_gap || dist < 1e-9 || u.o == DVec3::ZERO {
            return;
        }
        if best.is_some_and(|(b, bw)| dist > b || (dist == b && w > bw)) {
            return;
        }
        let dir = d / dist;
        if !opens_to(dir, &v) || !opens_to(-dir, &u) || v.t.dot(u.t) > COS_ALONG || v.n.dot(u.n) < COS_NORMAL {
            return;
        }
        if u.lp == v.lp {
            let s = &arc[v.lp as usize];
            let total = *s.last().expect("a loop has points");
            let along = (s[v.at as usize] - s[u.at as usize]).abs();
            if along.min(total - along) < LOOP_RATIO * dist {
                return;
            }
        }
        if crosses(v.p, u.p, &[v.id, u.id], points, faces, surface) {
            return;
        }
        best = Some((dist, w));
    });
    best.map(|(_, w)| w)
}

/// Whether the unit direction `dir` from border vertex `v` lies on its open side: within
/// [`COS_OPEN`] of its outward direction in its tangent plane and within [`MIN_OPEN`] of it in 3D.
fn opens_to(dir: DVec3, v: &Border) -> bool {
    let flat = dir - v.n * dir.dot(v.n);
    let len = flat.length();
    dir.dot(v.o) >= MIN_OPEN && len > 1e-9 && flat.dot(v.o) >= COS_OPEN * len
}

/// Whether the segment `a`–`b` passes through a face of `surface` that has none of `skip` as a
/// corner.
fn crosses(a: DVec3, b: DVec3, skip: &[u32], points: &[Vec3], faces: &[[u32; 3]], surface: &CellHash) -> bool {
    let mid = 0.5 * (a + b);
    let reach = 0.5 * a.distance(b) + 1e-6;
    let mut hit = false;
    surface.around(mid, reach, |f| {
        if hit {
            return;
        }
        let f = faces[f as usize];
        if f.iter().any(|v| skip.contains(v)) {
            return;
        }
        let c = f.map(|v| points[v as usize].as_dvec3());
        hit = segment_hits_triangle(a, b, c);
    });
    hit
}

/// Möller–Trumbore: whether the segment `a`–`b` meets the triangle `t` strictly inside both.
fn segment_hits_triangle(a: DVec3, b: DVec3, t: [DVec3; 3]) -> bool {
    let d = b - a;
    let (e1, e2) = (t[1] - t[0], t[2] - t[0]);
    let p = d.cross(e2);
    let det = e1.dot(p);
    if det.abs() < 1e-12 {
        return false;
    }
    let s = (a - t[0]) / det;
    let u = s.dot(p);
    if !(1e-9..=1.0 - 1e-9).contains(&u) {
        return false;
    }
    let q = s.cross(e1);
    let v = d.dot(q);
    if v < 1e-9 || u + v > 1.0 - 1e-9 {
        return false;
    }
    let x = e2.dot(q);
    (1e-9..=1.0 - 1e-9).contains(&x)
}

/// The runs of border vertices to zip: consecutive vertices of one loop whose partners are on
/// one loop and walk back along it; longest first. Each run lists border indices in loop order.
fn runs(loops: &[Vec<u32>], first: &[usize], partner: &[Option<usize>], border: &[Border]) -> Vec<Vec<usize>> {
    let mut out: Vec<Vec<usize>> = Vec::new();
    for (l, lp) in loops.iter().enumerate() {
        let n = lp.len();
        let k = |i: usize| first[l] + i % n;
        // Whether vertex i continues the run of vertex i-1.
        let follows = |i: usize| -> bool {
            let (Some(p0), Some(p1)) = (partner[k(i + n - 1)], partner[k(i)]) else { return false };
            if border[p0].lp != border[p1].lp {
                return false;
            }
            let m = loops[border[p0].lp as usize].len() as i64;
            let back = (i64::from(border[p0].at) - i64::from(border[p1].at)).rem_euclid(m);
            let back = if back > m / 2 { back - m } else { back };
            (-MAX_FORWARD..=MAX_BACK).contains(&back)
        };
        // Start where a run cannot continue, so that no run wraps past the start.
        let Some(start) = (0..n).find(|&i| !follows(i)) else {
            // The whole loop follows its partners: one run of all but its last vertex.
            out.push((0..n.saturating_sub(1)).map(k).collect());
            continue;
        };
        let mut current: Vec<usize> = Vec::new();
        for s in 0..n {
            let i = start + s;
            if partner[k(i)].is_none() {
                if current.len() >= MIN_RUN {
                    out.push(std::mem::take(&mut current));
                }
                current.clear();
                continue;
            }
            if !current.is_empty() && !follows(i) {
                if current.len() >= MIN_RUN {
                    out.push(std::mem::take(&mut current));
                }
                current.clear();
            }
            current.push(k(i));
        }
        if current.len() >= MIN_RUN {
            out.push(current);
        }
    }
    out.sort_by(|a, b| b.len().cmp(&a.len()).then(a[0].cmp(&b[0])));
    out
}

/// The strip between the stretch `a` (point ids in its loop's order) and `b` (ids running back
/// along its loop, so the same way as `a` across the gap), with the normals at those points:
/// its new points and faces (the new points numbered from `points.len()`), or the check that
/// failed (see the module docs).
#[allow(clippy::too_many_arguments)]
fn strip(
    points: &[Vec3],
    a: &[u32],
    b: &[u32],
    na: &[DVec3],
    nb: &[DVec3],
    step: f32,
    faces: &[[u32; 3]],
    surface: &CellHash,
) -> Result<(Vec<Vec3>, Vec<[u32; 3]>), &'static str> {
    // The borders' notches first: a row that steps back along the gap would fold the triangles
    // on it.
    let mut tris: Vec<[u32; 3]> = Vec::new();
    let (a_all, na_all, b_all, nb_all) = (a, na, b, nb);
    let (a, na) = unzag(points, a, na, false, &mut tris);
    let (b, nb) = unzag(points, b, nb, true, &mut tris);
    let (a, na, b, nb) = (&a[..], &na[..], &b[..], &nb[..]);
    if a.len() < 2 || b.len() < 2 {
        return Err("a stretch of one point");
    }
    let pa: Vec<DVec3> = a.iter().map(|&v| points[v as usize].as_dvec3()).collect();
    let pb: Vec<DVec3> = b.iter().map(|&v| points[v as usize].as_dvec3()).collect();
    let (sa, sb) = (unit_arc(&pa), unit_arc(&pb));
    let at = |p: &[DVec3], s: &[f64], x: f64| -> DVec3 { sample(p, s, x) };
    // The mean gap, from points at equal shares of the two stretches.
    let samples = 16;
    let mean_gap = (0..=samples)
        .map(|i| {
            let x = i as f64 / samples as f64;
            at(&pa, &sa, x).distance(at(&pb, &sb, x))
        })
        .sum::<f64>()
        / f64::from(samples + 1);
    let rows = ((mean_gap / f64::from(step)).round() as usize).clamp(1, 64);
    // The normal of the ruled surface between the stretches at share `x`: across the gap ×
    // along it (the faces' winding gives this sign; it is +z for two sheets in z = 0 facing +z).
    let ruled = |x: f64| -> DVec3 {
        let (x0, x1) = ((x - 0.02).max(0.0), (x + 0.02).min(1.0));
        let along = at(&pa, &sa, x1) - at(&pa, &sa, x0) + at(&pb, &sb, x1) - at(&pb, &sb, x0);
        (at(&pb, &sb, x) - at(&pa, &sa, x)).cross(along).normalize_or_zero()
    };
    // The strip continues both sheets: it turns less than 90° from either.
    for i in 0..=samples {
        let x = i as f64 / samples as f64;
        let r = ruled(x);
        if r.dot(sample(na, &sa, x)) < 0.0 || r.dot(sample(nb, &sb, x)) < 0.0 {
            return Err("the strip turns back on a sheet");
        }
    }
    let base = points.len() as u32;
    // Rows 0 (a) and `rows` (b) are the borders; between them new points.
    let mut row_ids: Vec<Vec<u32>> = vec![a.to_vec()];
    let mut new: Vec<DVec3> = Vec::new();
    let mut expect: Vec<DVec3> = Vec::new();
    let mut fixed: Vec<bool> = Vec::new();
    for r in 1..rows {
        let t = r as f64 / rows as f64;
        let count = ((1.0 - t) * a.len() as f64 + t * b.len() as f64).round().max(2.0) as usize;
        let mut ids = Vec::with_capacity(count);
        for c in 0..count {
            let x = c as f64 / (count - 1) as f64;
            ids.push(base + new.len() as u32);
            new.push(at(&pa, &sa, x).lerp(at(&pb, &sb, x), t));
            expect.push(ruled(x));
            fixed.push(c == 0 || c + 1 == count);
        }
        row_ids.push(ids);
    }
    row_ids.push(b.to_vec());
    let position = |v: u32, new: &[DVec3]| -> DVec3 {
        if v >= base {
            new[(v - base) as usize]
        } else {
            points[v as usize].as_dvec3()
        }
    };
    for r in 0..rows {
        ladder(&row_ids[r], &row_ids[r + 1], |v| position(v, &new), &mut tris);
    }
    // Laplacian relaxation of the free new points (Jacobi), the borders and end columns held.
    let mut neighbours: Vec<Vec<u32>> = vec![Vec::new(); new.len()];
    for t in &tris {
        for e in 0..3 {
            let (x, y) = (t[e], t[(e + 1) % 3]);
            for (p, q) in [(x, y), (y, x)] {
                if p >= base && !neighbours[(p - base) as usize].contains(&q) {
                    neighbours[(p - base) as usize].push(q);
                }
            }
        }
    }
    let sweeps = 4 * rows * rows + 8;
    let mut next = new.clone();
    for _ in 0..sweeps {
        for (i, ns) in neighbours.iter().enumerate() {
            if fixed[i] || ns.is_empty() {
                continue;
            }
            next[i] = ns.iter().map(|&q| position(q, &new)).sum::<DVec3>() / ns.len() as f64;
        }
        new.copy_from_slice(&next);
    }
    // Checks: no fold, no sliver of zero area, no edge through the surface.
    let normal_at = |v: u32| -> DVec3 {
        if v >= base {
            expect[(v - base) as usize]
        } else if let Some(i) = a.iter().position(|&x| x == v) {
            ruled(sa[i])
        } else if let Some(i) = b.iter().position(|&x| x == v) {
            ruled(sb[i])
        } else if let Some(i) = a_all.iter().position(|&x| x == v) {
            na_all[i]
        } else {
            nb_all[b_all.iter().position(|&x| x == v).expect("a strip corner is on a, b or new")]
        }
    };
    let min_area = 1e-4 * f64::from(step) * f64::from(step);
    for t in &tris {
        let c = t.map(|v| position(v, &new));
        let n = (c[1] - c[0]).cross(c[2] - c[0]);
        let want = (normal_at(t[0]) + normal_at(t[1]) + normal_at(t[2])).normalize_or_zero();
        if n.length() * 0.5 < min_area {
            return Err("a sliver of no area");
        }
        if n.normalize().dot(want) < COS_NO_FOLD {
            if std::env::var_os("EDGELIT_TRACE_ZIP").is_some() {
                let old = t.iter().filter(|&&v| v < base).count();
                let sheet = t
                    .iter()
                    .filter_map(|&v| {
                        a_all
                            .iter()
                            .position(|&x| x == v)
                            .map(|i| na_all[i])
                            .or_else(|| b_all.iter().position(|&x| x == v).map(|i| nb_all[i]))
                    })
                    .sum::<DVec3>()
                    .normalize_or_zero();
                eprintln!(
                    "zip: fold {:.2} (sheet {:.2}) at {:.1?} {:.1?} {:.1?}, {old} border corners, rows {rows}, ruled {:.2?} a-side {}",
                    n.normalize().dot(want),
                    n.normalize().dot(sheet),
                    c[0], c[1], c[2],
                    want,
                    t.iter().filter(|&&v| a.contains(&v)).count()
                );
            }
            return Err("a fold");
        }
        for e in 0..3 {
            let (x, y) = (t[e], t[(e + 1) % 3]);
            if x < y && crosses(position(x, &new), position(y, &new), &[x, y], points, faces, surface) {
                return Err("an edge through the surface");
            }
        }
    }
    Ok((new.iter().map(|p| p.as_vec3()).collect(), tris))
}

/// Takes the notches out of a border stretch (point ids `s` with their normals `n`): while a
/// vertex steps back along the stretch's run (against the chord of the vertices three either
/// side) or is stepped back from, and the triangle of it and its two neighbours faces the
/// sheet's way, that triangle fills the notch (pushed to `tris`, wound as the strip: `b_side`
/// for a stretch that runs against its loop) and the vertex leaves the row. The ends stay.
fn unzag(points: &[Vec3], s: &[u32], n: &[DVec3], b_side: bool, tris: &mut Vec<[u32; 3]>) -> (Vec<u32>, Vec<DVec3>) {
    let p = |v: u32| points[v as usize].as_dvec3();
    let (mut ids, mut normals) = (s.to_vec(), n.to_vec());
    let mut changed = true;
    while changed && ids.len() > 2 {
        changed = false;
        let mut i = 1;
        while i + 1 < ids.len() {
            let m = ids.len();
            let run = p(ids[(i + 3).min(m - 1)]) - p(ids[i.saturating_sub(3)]);
            let back = (p(ids[i]) - p(ids[i - 1])).dot(run) <= 0.0 || (p(ids[i + 1]) - p(ids[i])).dot(run) <= 0.0;
            let tri = if b_side { [ids[i - 1], ids[i], ids[i + 1]] } else { [ids[i + 1], ids[i], ids[i - 1]] };
            let c = tri.map(p);
            let area = (c[1] - c[0]).cross(c[2] - c[0]);
            if back && area.length() > 1e-12 && area.normalize().dot(normals[i]) >= COS_NOTCH {
                tris.push(tri);
                ids.remove(i);
                normals.remove(i);
                changed = true;
            } else {
                i += 1;
            }
        }
    }
    (ids, normals)
}

/// Arc length along an open polyline, as a share of its length (0 to 1).
fn unit_arc(p: &[DVec3]) -> Vec<f64> {
    let mut s = vec![0.0];
    for i in 1..p.len() {
        s.push(s[i - 1] + p[i].distance(p[i - 1]));
    }
    let total = s.last().copied().unwrap_or(0.0);
    if total > 0.0 {
        s.iter_mut().for_each(|x| *x /= total);
    } else {
        let n = (p.len().max(2) - 1) as f64;
        s.iter_mut().enumerate().for_each(|(i, x)| *x = i as f64 / n);
    }
    s
}

/// The value of `v` (one per polyline point) at share `x` of the polyline whose shares are `s`,
/// linearly between points.
fn sample(v: &[DVec3], s: &[f64], x: f64) -> DVec3 {
    let i = s.partition_point(|&y| y <= x).clamp(1, v.len().max(2) - 1);
    if v.len() == 1 {
        return v[0];
    }
    let (s0, s1) = (s[i - 1], s[i]);
    let t = if s1 > s0 { ((x - s0) / (s1 - s0)).clamp(0.0, 1.0) } else { 0.0 };
    v[i - 1].lerp(v[i], t)
}

/// Triangulates between two rows running the same way (`u` below, `w` above, the faces wound
/// as the surface's: `u`'s edges used backwards, `w`'s forwards), each step taking the
/// shorter diagonal.
fn ladder(u: &[u32], w: &[u32], position: impl Fn(u32) -> DVec3, tris: &mut Vec<[u32; 3]>) {
    let (mut i, mut j) = (0, 0);
    while i + 1 < u.len() || j + 1 < w.len() {
        let advance_u = if i + 1 >= u.len() {
            false
        } else if j + 1 >= w.len() {
            true
        } else {
            position(u[i + 1]).distance_squared(position(w[j])) <= position(u[i]).distance_squared(position(w[j + 1]))
        };
        if advance_u {
            tris.push([u[i + 1], u[i], w[j]]);
            i += 1;
        } else {
            tris.push([u[i], w[j], w[j + 1]]);
            j += 1;
        }
    }
}
