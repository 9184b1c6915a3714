//! The edge-collapse engine both methods share: a dynamic vertex→face adjacency in plain arrays,
//! the guards that decide whether one collapse is allowed, and a bucketed priority queue.
//!
//! Every collapse is checked against the mesh as it is at that moment (collapses run one after
//! another), so a guard's verdict is exact: nothing another collapse did can invalidate it.
//!
//! Layout: each vertex owns a slice `refs[start[v]..start[v] + len[v]]` of the ids of its live
//! faces. A collapse writes the merged vertex's new list at the end of `refs` (its old slices
//! become garbage) and the whole array is compacted when garbage outweighs live entries. Dead
//! faces are `[DEAD; 3]`; dead vertices have `len == 0` and no `ALIVE` flag.

use super::quadric::Quadric;
use crate::mesh::repair::{DegenerateOptions, Thresholds, Verdict};
use crate::mesh::sort::counting_order;
use crate::mesh::topology::{is_proper, UnionFind};
use crate::mesh::{face_normal, Mesh};
use glam::{DVec3, Vec3};
use rayon::prelude::*;
use serde::Serialize;
use std::sync::atomic::{AtomicU32, Ordering::Relaxed};

/// Marks a deleted face.
const DEAD: u32 = u32::MAX;
/// Vertex state bit: still in the mesh.
const ALIVE: u32 = 1;
/// Vertex state bit: on an open border (an edge used by one face).
const BOUNDARY: u32 = 2;
/// Vertex state bit: frozen for this engine (a block's seam vertex, see [`super::blocks`]): no
/// collapse may move or remove it.
const FROZEN: u32 = 4;
/// Vertex state increment: the bits above the flags count how often the vertex survived a
/// collapse (its stamp); one word holds both so a queue entry is validated with one load per end.
const STAMP: u32 = 8;

/// [`Parts::flags`] bit: the vertex is on an open border.
pub(super) const VERTEX_BOUNDARY: u8 = 1;
/// [`Parts::flags`] bit: the vertex is frozen (see [`FROZEN`]).
pub(super) const VERTEX_FROZEN: u8 = 2;

/// A mesh in the engine's terms, carried between engines (blocks and the final engine): points
/// relative to an origin, proper faces only, the accumulated quadric and flags of every point.
#[derive(Debug, Clone, Default)]
pub(super) struct Parts {
    pub pos: Vec<DVec3>,
    pub faces: Vec<[u32; 3]>,
    pub quadrics: Vec<Quadric>,
    pub flags: Vec<u8>,
}

/// The Morton (Z-order) code of a cell of a 1024³ grid: the low 10 bits of each coordinate,
/// interleaved.
fn morton3(x: u32, y: u32, z: u32) -> u32 {
    spread_bits(x) | (spread_bits(y) << 1) | (spread_bits(z) << 2)
}

/// Spreads the low 10 bits of `x` to every third bit.
fn spread_bits(x: u32) -> u32 {
    let mut x = x & 0x3ff;
    x = (x | (x << 16)) & 0x0300_00ff;
    x = (x | (x << 8)) & 0x0300_f00f;
    x = (x | (x << 4)) & 0x030c_30c3;
    (x | (x << 2)) & 0x0924_9249
}

/// A copy of `mesh` with its points renumbered along a Morton (Z-order) curve, so that a vertex's
/// neighbourhood sits in a few cache lines, and its proper faces in the order `faces` says (see
/// [`FaceOrder`]). Also returns the bounds of the points the faces use (`None` without faces);
/// `all_used` says every point is used, so the bounds come from the points directly.
fn spatially_ordered(mesh: &Mesh, all_used: bool, faces: FaceOrder) -> (Mesh, Option<(Vec3, Vec3)>) {
    let bounds = if all_used && !mesh.faces.is_empty() {
        let empty = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
        Some(
            mesh.points
                .par_iter()
                .with_min_len(1 << 14)
                .fold(|| empty, |(l, h), p| (l.min(*p), h.max(*p)))
                .reduce(|| empty, |(l0, h0), (l1, h1)| (l0.min(l1), h0.max(h1))),
        )
    } else {
        mesh.bounds()
    };
    let (lo, hi) = bounds.unwrap_or((Vec3::ZERO, Vec3::ONE));
    let scale = 1023.0 / (hi - lo).max_element().max(f32::MIN_POSITIVE);
    let (order, rank) = morton_order(mesh.points.len(), |i| {
        let q = ((mesh.points[i] - lo) * scale).clamp(Vec3::ZERO, Vec3::splat(1023.0));
        [q.x as u32, q.y as u32, q.z as u32]
    });
    let points = order.par_iter().map(|&i| mesh.points[i as usize]).collect();
    let faces = match faces {
        FaceOrder::SmallestPoint => {
            let renamed = renamed_faces(&mesh.faces, &rank);
            if renamed.par_iter().all(is_proper) {
                renamed
            } else {
                renamed.into_par_iter().filter(is_proper).collect()
            }
        }
        FaceOrder::Blocks(size) => {
            // Renaming keeps a face proper or not.
            if mesh.faces.par_iter().all(is_proper) {
                grouped_by_block(&mesh.faces, &rank, size, mesh.points.len())
            } else {
                let proper: Vec<[u32; 3]> = mesh.faces.par_iter().copied().filter(is_proper).collect();
                grouped_by_block(&proper, &rank, size, mesh.points.len())
            }
        }
    };
    (Mesh { points, faces, normals: Vec::new() }, bounds)
}

/// How [`prepare`] orders the faces.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum FaceOrder {
    /// By their smallest point id, ties by the others: a point's faces sit together (for one
    /// engine over the whole mesh, whose queue visits it in cost order).
    SmallestPoint,
    /// Grouped as the first block round cuts them (see [`block_label`]): the faces of each
    /// block of this many consecutive points in turn, by their smallest point (input order among
    /// equals), then the seam faces in input order. The round then needs no sort, and a point's
    /// faces are within its block's and the seam faces.
    Blocks(usize),
}

/// The block of a face when the points are cut into blocks of `size` consecutive ids, or
/// `blocks` (one past the last block) for a seam face, whose points are in two blocks. A face
/// is in one block when its smallest and largest points are; a block size that is a power of
/// two (the default) needs shifts, not divisions, and this runs on every face of every round.
#[inline]
pub(super) fn block_label(f: &[u32; 3], size: usize, blocks: usize) -> u32 {
    let (lo, hi) = (f[0].min(f[1]).min(f[2]), f[0].max(f[1]).max(f[2]));
    let (b, c) = if size.is_power_of_two() {
        let s = size.trailing_zeros();
        (lo >> s, hi >> s)
    } else {
        (lo / size as u32, hi / size as u32)
    };
    if b == c {
        b
    } else {
        blocks as u32
    }
}

/// `faces` renamed by `rank` and grouped by [`block_label`] for `n` points, each group sorted
/// by the faces' smallest points: a stable counting sort by group, then each block gathers its
/// faces and sorts them by smallest point in its own cache (a block face's smallest point is
/// in its block), all blocks at once; seam faces stay in order.
pub(super) fn grouped_by_block(faces: &[[u32; 3]], rank: &[u32], size: usize, n: usize) -> Vec<[u32; 3]> {
    let size = size.max(1);
    let blocks = n.div_ceil(size).max(1);
    let (renamed, labels): (Vec<[u32; 3]>, Vec<u32>) = faces
        .par_iter()
        .map(|f| {
            let r = f.map(|v| rank[v as usize]);
            (r, block_label(&r, size, blocks))
        })
        .unzip();
    let (start, order) = counting_order(blocks + 1, faces.len(), |i| labels[i]);
    drop(labels);
    let mut out: Vec<[u32; 3]> = (0..faces.len()).into_par_iter().map(|_| [0; 3]).collect();
    let min = |f: &[u32; 3]| f[0].min(f[1]).min(f[2]);
    let mut groups: Vec<&mut [[u32; 3]]> = Vec::with_capacity(blocks + 1);
    let mut rest = &mut out[..];
    for b in 0..=blocks {
        let (group, tail) = rest.split_at_mut((start[b + 1] - start[b]) as usize);
        groups.push(group);
        rest = tail;
    }
    groups.into_par_iter().enumerate().for_each(|(b, group)| {
        let members = &order[start[b] as usize..start[b + 1] as usize];
        for (out, &i) in group.iter_mut().zip(members) {
            *out = renamed[i as usize];
        }
        if b == blocks {
            return;
        }
        let base = (b * size) as u32;
        let mut count = vec![0u32; size + 1];
        for f in group.iter() {
            count[(min(f) - base) as usize + 1] += 1;
        }
        for k in 0..size {
            count[k + 1] += count[k];
        }
        let unsorted = group.to_vec();
        for f in unsorted {
            let k = &mut count[(min(&f) - base) as usize];
            group[*k as usize] = f;
            *k += 1;
        }
    });
    out
}

/// The order of `n` points along a Morton curve, from each point's cell of a 1024³ grid:
/// `(order, rank)`, `order[r]` being the point of rank `r` and `rank[p]` the rank of point `p`
/// (ties by id, so deterministic).
pub(super) fn morton_order(n: usize, cell: impl Fn(usize) -> [u32; 3] + Sync) -> (Vec<u32>, Vec<u32>) {
    // One u64 key per point (code above, id below), sorted by a counting sort on the code's
    // top 18 bits and a sort of each (small) run sharing them.
    let keyed: Vec<u64> = (0..n)
        .into_par_iter()
        .map(|i| {
            let [x, y, z] = cell(i);
            ((morton3(x, y, z) as u64) << 32) | i as u64
        })
        .collect();
    let top = |k: u64| (k >> (32 + 12)) as u32;
    let (_, by_top) = counting_order(1 << 18, n, |i| top(keyed[i]));
    let mut sorted: Vec<u64> = by_top.par_iter().map(|&i| keyed[i as usize]).collect();
    sorted.par_chunk_by_mut(|a, b| top(*a) == top(*b)).for_each(|run| run.sort_unstable());
    // Every place is written by exactly one rank; relaxed atomic stores are plain stores.
    let rank: Vec<AtomicU32> = (0..n).into_par_iter().map(|_| AtomicU32::new(0)).collect();
    let order: Vec<u32> = sorted
        .par_iter()
        .enumerate()
        .map(|(r, &k)| {
            rank[k as u32 as usize].store(r as u32, Relaxed);
            k as u32
        })
        .collect();
    (order, rank.into_iter().map(AtomicU32::into_inner).collect())
}

/// `faces` with their point ids renamed by `rank`, sorted by their smallest id, ties by the
/// others (deterministic): a point's faces then sit together. A counting sort by the smallest id
/// (linear, parallel) and a sort of each point's handful of faces.
fn renamed_faces(faces: &[[u32; 3]], rank: &[u32]) -> Vec<[u32; 3]> {
    let renamed: Vec<[u32; 3]> = faces.par_iter().map(|f| f.map(|v| rank[v as usize])).collect();
    let (_, order) = counting_order(rank.len(), renamed.len(), |i| {
        let f = renamed[i];
        f[0].min(f[1]).min(f[2])
    });
    let mut out: Vec<[u32; 3]> = order.par_iter().map(|&i| renamed[i as usize]).collect();
    out.par_chunk_by_mut(|a, b| a.iter().min() == b.iter().min()).for_each(|run| run.sort_unstable());
    out
}

/// A face's plane: unit normal, offset (`n·p + d = 0`) and area (0 for a zero-area face).
type Plane = (DVec3, f64, f64);

/// CSR vertex → faces: the faces of `v` are `refs[start[v]..start[v + 1]]`, in face order.
pub(super) fn vertex_faces(n: usize, faces: &[[u32; 3]]) -> (Vec<u32>, Vec<u32>) {
    if faces.len() < 100_000 {
        return crate::mesh::topology::vertex_faces(n, faces);
    }
    let (start, order) = counting_order(n, 3 * faces.len(), |i| faces[i / 3][i % 3]);
    (start, order.into_par_iter().map(|i| i / 3).collect())
}

/// The engine's input made from `mesh`: points in spatial order relative to the centre of the
/// bounds, proper faces, each point's quadric (its faces' area-weighted planes plus, on an open
/// border, a plane through each border edge perpendicular to its face, weighted by
/// `boundary_weight · length²`) and border flag; with the origin and the number of
/// edge-connected pieces (as [`crate::mesh::topology::analyze`] counts them), still to be
/// counted. `all_used` says every point of `mesh` is used by a face; `face_order` how the faces
/// come out.
///
/// The face planes are summed face by face into the corners' quadrics (so each point sums its
/// faces in face order); the border and the pieces come from the edges grouped by their lower
/// end: an edge is on the border when exactly one face holds it. All in parallel.
pub(super) fn prepare(
    mesh: &Mesh,
    boundary_weight: f64,
    all_used: bool,
    face_order: FaceOrder,
) -> (Parts, DVec3, Pieces) {
    let t0 = std::time::Instant::now();
    // The renamed faces use the same points, so the bounds carry over.
    let (ordered, bounds) = spatially_ordered(mesh, all_used, face_order);
    super::trace(format_args!("prepare: spatial order"), t0);
    let n = ordered.points.len();
    let (lo, hi) = bounds.unwrap_or((Vec3::ZERO, Vec3::ZERO));
    let origin = ((lo + hi) * 0.5).as_dvec3();
    let pos: Vec<DVec3> = ordered.points.par_iter().map(|p| p.as_dvec3() - origin).collect();
    let faces = ordered.faces;
    super::trace(format_args!("prepare: positions"), t0);
    // A face's plane (unit normal, offset, area).
    let plane = |f: &[u32; 3]| -> Plane {
        let [a, b, c] = f.map(|w| pos[w as usize]);
        let cross = (b - a).cross(c - a);
        let twice_area = cross.length();
        if twice_area > 0.0 {
            let nrm = cross * (1.0 / twice_area);
            (nrm, -nrm.dot(a), 0.5 * twice_area)
        } else {
            (DVec3::ZERO, 0.0, 0.0)
        }
    };
    // Each face's area-weighted plane joins the quadrics of its corners, face after face (so every
    // point sums its faces in face order). Faces grouped by block touch only their block's
    // points: the blocks run at once; then the seam faces (or all faces of a small mesh).
    let mut quadrics: Vec<Quadric> = (0..n).into_par_iter().map(|_| Quadric::default()).collect();
    let add_planes = |qs: &mut [Quadric], base: usize, faces: &[[u32; 3]]| {
        for f in faces {
            let (nrm, d, w) = plane(f);
            if w > 0.0 {
                let q = Quadric::from_plane(nrm, d, w);
                for v in f {
                    qs[*v as usize - base].add(&q);
                }
            }
        }
    };
    // The faces of each block (a block face has all its points in its block), and where the
    // seam faces begin; a small mesh is one block of all its points and faces, whose planes are
    // all summed beside the edges below.
    let (block_size, block_faces, rest, planes_from) = match face_order {
        FaceOrder::Blocks(size) if n > 0 => {
            let size = size.max(1);
            let blocks = n.div_ceil(size);
            let mut ranges = Vec::with_capacity(blocks);
            let mut from = 0usize;
            for b in 0..blocks {
                let to = from + faces[from..].partition_point(|f| block_label(f, size, blocks) as usize == b);
                ranges.push(from..to);
                from = to;
            }
            quadrics.par_chunks_mut(size).zip(&ranges).enumerate().for_each(|(b, (qs, range))| {
                add_planes(qs, b * size, &faces[range.clone()]);
            });
            (size, ranges, from, from)
        }
        _ => (n.max(1), std::iter::once(0..faces.len()).collect(), faces.len(), 0),
    };
    super::trace(format_args!("prepare: block planes, {} seam faces", faces.len() - rest), t0);
    // Every edge of every face, grouped by the edge's lower end, each group in face order: item
    // `3·face + k` is the face's edge from corner k to k + 1. A block face's edges have both ends
    // in its block, so each block groups its own edges in its own cache, all blocks at once,
    // and the seam faces' edges whose lower end it holds after them (seam faces come last).
    // Per lower end v, its edges to each higher w: the faces of an edge used once are a border
    // (both ends are border points, and each gets a plane along the edge, below); the faces of
    // an edge used more often are one piece (the pairs go to the union-find of [`Pieces`]). A
    // handful of edges per point: comparing beats sorting. The seam planes are summed on one
    // thread meanwhile.
    let corners = |i: u32| {
        let f = &faces[i as usize / 3];
        let k = i as usize % 3;
        (f[k], f[(k + 1) % 3])
    };
    let lower = |i: u32| {
        let (x, y) = corners(i);
        x.min(y)
    };
    /// A border edge's end, the other end and the edge's face.
    type BorderEnd = (u32, u32, u32);
    /// A block's face pairs and border ends.
    type Found = (Vec<(u32, u32)>, Vec<BorderEnd>);
    let seam_first = 3 * rest as u32;
    let (per_block, ()): (Vec<Found>, ()) = rayon::join(
        || {
            let seam_items = 3 * (faces.len() - rest);
            let (seam_start, seam_order) =
                counting_order(block_faces.len(), seam_items, |j| lower(seam_first + j as u32) / block_size as u32);
            block_faces
                .par_iter()
                .enumerate()
                .map(|(b, range)| {
                    let base = b * block_size;
                    let points = block_size.min(n - base);
                    let seam = &seam_order[seam_start[b] as usize..seam_start[b + 1] as usize];
                    // Each edge as (lower end, higher end, face), block faces first.
                    let each_edge = |visit: &mut dyn FnMut(u32, u32, u32)| {
                        for fi in range.clone() {
                            let f = faces[fi];
                            for (x, y) in [(f[0], f[1]), (f[1], f[2]), (f[2], f[0])] {
                                visit(x.min(y), x.max(y), fi as u32);
                            }
                        }
                        for &j in seam {
                            let i = seam_first + j;
                            let (x, y) = corners(i);
                            visit(x.min(y), x.max(y), i / 3);
                        }
                    };
                    // A counting sort of the block's edges by lower end (stable: face order),
                    // keeping (higher end, face).
                    let mut start = vec![0u32; points + 1];
                    each_edge(&mut |v, _, _| start[v as usize - base + 1] += 1);
                    for v in 0..points {
                        start[v + 1] += start[v];
                    }
                    let mut fill = start.clone();
                    let mut sorted = vec![(0u32, 0u32); start[points] as usize];
                    each_edge(&mut |v, w, fi| {
                        let k = &mut fill[v as usize - base];
                        sorted[*k as usize] = (w, fi);
                        *k += 1;
                    });
                    let (mut pairs, mut border) = (Vec::with_capacity(3 * points), Vec::new());
                    for v in 0..points {
                        let edges = &sorted[start[v] as usize..start[v + 1] as usize];
                        let v = (base + v) as u32;
                        for i in 0..edges.len() {
                            let (w, fi) = edges[i];
                            if edges[..i].iter().any(|e| e.0 == w) {
                                continue;
                            }
                            // Each later use of the edge pairs with the one before (written in
                            // any case and kept by moving the end: a hit is a coin toss).
                            let mut prev = fi;
                            let mut end = pairs.len();
                            pairs.resize(end + edges.len() - i - 1, (0, 0));
                            for &(x, fj) in &edges[i + 1..] {
                                let hit = x == w;
                                pairs[end] = (prev, fj);
                                end += hit as usize;
                                prev = if hit { fj } else { prev };
                            }
                            pairs.truncate(end);
                            if prev == fi {
                                // Each end's plane, as (end, other end, face).
                                border.push((v, w, fi));
                                border.push((w, v, fi));
                            }
                        }
                    }
                    (pairs, border)
                })
                .collect()
        },
        || add_planes(&mut quadrics, 0, &faces[planes_from..]),
    );
    super::trace(format_args!("prepare: edge pairs"), t0);
    let (pairs, border): (Vec<_>, Vec<_>) = per_block.into_iter().unzip();
    // Border points: flagged, and a plane through each border edge, perpendicular to its face,
    // joins the quadric of each end. Each block takes the ends in it that it found (in the
    // order found), then those other blocks found (a seam edge's higher end may lie in a later
    // block; sorted), all blocks at once.
    let in_block = |b: usize, v: u32| v as usize / block_size == b;
    let mut foreign: Vec<BorderEnd> = border
        .iter()
        .enumerate()
        .flat_map(|(b, ends)| ends.iter().copied().filter(move |e| !in_block(b, e.0)))
        .collect();
    foreign.sort_unstable();
    let end_plane = |(v, w, fi): BorderEnd| {
        let [p0, p1, p2] = faces[fi as usize].map(|x| pos[x as usize]);
        let fnrm = (p1 - p0).cross(p2 - p0);
        let e = pos[w as usize] - pos[v as usize];
        let side = e.cross(fnrm);
        let l = side.length();
        (boundary_weight > 0.0 && l > 0.0).then(|| {
            let nrm = side / l;
            Quadric::from_plane(nrm, -nrm.dot(pos[v as usize]), boundary_weight * e.length_squared())
        })
    };
    let mut flags = vec![0u8; n];
    quadrics.par_chunks_mut(block_size).zip(flags.par_chunks_mut(block_size)).zip(&border).enumerate().for_each(
        |(b, ((qs, fs), own))| {
            let base = (b * block_size) as u32;
            let from = foreign.partition_point(|e| e.0 < base);
            let to = foreign.partition_point(|e| e.0 < base + qs.len() as u32);
            for &end in own.iter().filter(|e| in_block(b, e.0)).chain(&foreign[from..to]) {
                let v = (end.0 - base) as usize;
                fs[v] |= VERTEX_BOUNDARY;
                if let Some(q) = end_plane(end) {
                    qs[v].add(&q);
                }
            }
        },
    );
    super::trace(format_args!("prepare: {} border planes", border.iter().map(Vec::len).sum::<usize>()), t0);
    let pieces = Pieces { faces: faces.len(), pairs };
    (Parts { pos, faces, quadrics, flags }, origin, pieces)
}

/// The edge-connected pieces of the input, still to be counted: the pairs of faces that share
/// an edge. Counting them (a union-find, one thread) can run beside the single final engine.
pub(super) struct Pieces {
    faces: usize,
    pairs: Vec<Vec<(u32, u32)>>,
}

impl Pieces {
    /// The number of edge-connected pieces (as [`crate::mesh::topology::analyze`] counts them).
    pub fn count(self) -> usize {
        let mut uf = UnionFind::new(self.faces);
        let mut components = self.faces;
        for &(f, g) in self.pairs.iter().flatten() {
            if uf.union(f, g) {
                components -= 1;
            }
        }
        components
    }
}

/// Whether the normal `b` is turned from `a` by more than the angle whose cosine is `min_cos`
/// (`a·b <= min_cos·|a||b|`), compared in squares so the common case needs no square root.
#[inline]
fn turns_too_far(a: DVec3, b: DVec3, min_cos: f64) -> bool {
    let dot = a.dot(b);
    if min_cos == 0.0 {
        // 90° (the default): the sign says it all.
        return dot <= 0.0;
    }
    let bound2 = min_cos * min_cos * a.length_squared() * b.length_squared();
    if min_cos >= 0.0 {
        dot <= 0.0 || dot * dot <= bound2
    } else {
        dot < 0.0 && dot * dot >= bound2
    }
}

/// Whether a triangle is far enough from every degenerate threshold that the classifier
/// (which works on the f32 coordinates and uses atan2) need not be asked: every side at least
/// 1% longer than the minimum (`min_edge` is that) and every angle's sine 1% above the minimum
/// angle's (`min_sine2` is the square of that). The triangle is given by the sides `dx` and `dy`
/// from one corner to the other two, and `cross` is `dx × dy`.
#[inline]
fn clearly_good(dx: DVec3, dy: DVec3, cross: DVec3, min_edge: f64, min_sine2: f64) -> bool {
    let (l0, l1, l2) = (dx.length_squared(), (dy - dx).length_squared(), dy.length_squared());
    // sin(angle at a corner) = |cross| / (product of its two sides); the smallest angle is at
    // the corner between the two longest sides, and it is acute: sin² = |cross|² / (hi1·hi2),
    // and hi1·hi2 = l0·l1·l2 / lo with lo the shortest side². One minimum, no branches.
    let c2 = cross.length_squared();
    let lo = l0.min(l1).min(l2);
    (lo >= min_edge * min_edge) & (c2 * lo > min_sine2 * (l0 * l1 * l2))
}

#[cfg(test)]
pub(super) fn turns_too_far_for_tests(a: DVec3, b: DVec3, min_cos: f64) -> bool {
    turns_too_far(a, b, min_cos)
}

/// Collapses the guards refused, by reason.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct RefusalCounts {
    /// The link condition failed: the end points share a neighbour that is not across a face of
    /// the edge (the collapse would pinch the surface or fold it onto itself).
    pub link: usize,
    /// An edge around the merged vertex would be used by three or more faces.
    pub nonmanifold: usize,
    /// Two faces around the merged vertex would have the same three points.
    pub duplicate: usize,
    /// A face normal would turn by more than the allowed angle (90°: the face would flip).
    pub flip: usize,
    /// A changed face would be degenerate under the repair classifier.
    pub degenerate: usize,
    /// Both end points are on the border but the edge is not (the border would be pinched), or
    /// `keep_boundary` forbids moving or removing a border vertex.
    pub boundary: usize,
}

impl RefusalCounts {
    /// The sum of all reasons.
    pub fn total(&self) -> usize {
        self.link + self.nonmanifold + self.duplicate + self.flip + self.degenerate + self.boundary
    }

    /// Adds `other`'s counts to these.
    pub fn add(&mut self, other: &RefusalCounts) {
        self.link += other.link;
        self.nonmanifold += other.nonmanifold;
        self.duplicate += other.duplicate;
        self.flip += other.flip;
        self.degenerate += other.degenerate;
        self.boundary += other.boundary;
    }
}

/// Why a collapse was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Refusal {
    Link,
    Nonmanifold,
    Duplicate,
    Flip,
    Degenerate,
    Boundary,
    /// An end point is frozen for this engine (not a refusal of the collapse itself: the final
    /// engine, where nothing is frozen, judges it; never counted).
    Frozen,
}

/// Guard settings.
#[derive(Debug, Clone, Copy)]
pub(super) struct Guards {
    /// Border vertices neither move nor disappear.
    pub keep_boundary: bool,
    /// Cosine of the largest allowed turn of a face normal (0 for 90°).
    pub min_normal_cos: f64,
    /// Changed faces must pass this classifier.
    pub degenerate: DegenerateOptions,
}

/// How the merged point is placed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Placement {
    /// The point of the edge with the smallest quadric error.
    QuadricOnEdge,
    /// The quadric-optimal point, or the best point of the edge when that is ill defined or far.
    QuadricOptimal,
}

/// One planned collapse: `remove` disappears, `keep` moves to `to`.
#[derive(Debug, Clone, Copy)]
pub(super) struct Plan {
    pub remove: u32,
    pub keep: u32,
    pub to: DVec3,
}

/// A collapse [`Engine::check`] accepted, for [`Engine::apply`] to do next. `apply` reuses the
/// fans and the edge's faces that this check gathered in the engine's scratch lists, so only
/// `check` makes one, `apply` consumes it, and (in debug builds) `apply` asserts that no other
/// check or neighbour walk ran in between (the engine's generation is the one the check left).
#[must_use = "an accepted collapse is only done by Engine::apply"]
#[derive(Debug)]
pub(super) struct Checked {
    plan: Plan,
    generation: u32,
}

#[cfg(test)]
impl Checked {
    /// The accepted plan.
    pub fn plan(&self) -> &Plan {
        &self.plan
    }
}

/// A queue entry: edge `u`–`v`, valid while both stamps are unchanged.
#[derive(Debug, Clone, Copy)]
pub(super) struct Entry {
    pub u: u32,
    pub v: u32,
    su: u32,
    sv: u32,
}

/// Bits of an f32 cost dropped to form its bucket: 7 mantissa bits remain (buckets 0.8% wide).
const BUCKET_SHIFT: u32 = 16;
/// Number of buckets: every finite non-negative f32, plus infinity.
const BUCKETS: usize = (0x7F80_0000u32 >> BUCKET_SHIFT) as usize + 1;

/// A monotone bucket priority queue over non-negative costs: O(1) push and pop, order exact up
/// to the bucket width (costs within 0.8% of each other may come out in either order).
pub(super) struct BucketQueue {
    buckets: Vec<Vec<Entry>>,
    cursor: usize,
}

impl BucketQueue {
    /// An empty queue; the buckets are allocated on the first push (block engines never queue).
    fn new() -> Self {
        Self { buckets: Vec::new(), cursor: BUCKETS }
    }

    #[inline]
    fn bucket_of(cost: f64) -> usize {
        let c = if cost.is_nan() { f32::INFINITY } else { (cost.max(0.0) as f32).min(f32::INFINITY) };
        (c.to_bits() >> BUCKET_SHIFT) as usize
    }

    /// The smallest cost bucket `b` can hold.
    fn lower_bound(b: usize) -> f64 {
        f32::from_bits((b as u32) << BUCKET_SHIFT) as f64
    }

    #[inline]
    fn push(&mut self, cost: f64, e: Entry) {
        let b = Self::bucket_of(cost);
        if self.buckets.is_empty() {
            self.buckets = (0..BUCKETS).map(|_| Vec::new()).collect();
        }
        self.cursor = self.cursor.min(b);
        self.buckets[b].push(e);
    }

    /// The next entry and a lower bound of its cost, cheapest bucket first.
    #[inline]
    fn pop(&mut self) -> Option<(f64, Entry)> {
        while self.cursor < self.buckets.len() {
            if let Some(e) = self.buckets[self.cursor].pop() {
                return Some((Self::lower_bound(self.cursor), e));
            }
            self.cursor += 1;
        }
        None
    }

    /// The lower cost bound of the cheapest non-empty bucket (infinity when empty).
    fn peek_bound(&mut self) -> f64 {
        while self.cursor < self.buckets.len() && self.buckets[self.cursor].is_empty() {
            self.cursor += 1;
        }
        if self.cursor < self.buckets.len() {
            Self::lower_bound(self.cursor)
        } else {
            f64::INFINITY
        }
    }

    fn clear(&mut self) {
        let from = self.cursor.min(self.buckets.len());
        for b in &mut self.buckets[from..] {
            b.clear();
        }
        self.cursor = BUCKETS;
    }
}

/// Face `f` seen from its corner `v`: that corner's place (0–2) and the corners after and
/// before it, in winding order. Selects, not branches: `v`'s place is random from face to
/// face, so a branch on it would mispredict about every other time.
#[inline]
fn around(f: [u32; 3], v: u32) -> (u8, u32, u32) {
    let (at1, at2) = (f[1] == v, f[2] == v);
    let x = if at2 {
        f[0]
    } else if at1 {
        f[2]
    } else {
        f[1]
    };
    let y = if at2 {
        f[1]
    } else if at1 {
        f[0]
    } else {
        f[2]
    };
    (at1 as u8 | (at2 as u8) << 1, x, y)
}

/// A point id spread over 64 bits (a multiplicative hash), so that sums of a fan's corners tell
/// two different lists of neighbours apart (a turned face moves one id from one list to the
/// other; plain sums of nearby ids cancel far too easily).
#[inline]
fn spread(x: u32) -> u64 {
    let h = (x as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    h ^ (h >> 31)
}

/// A face of a vertex's fan as [`Engine::check`] sees it: the face, its other two corners in
/// winding order after the vertex (the centre), the centre's place among the face's corners, and
/// whether the face is on the edge being collapsed (holds the edge's other end).
#[derive(Debug, Clone, Copy, Default)]
struct FanFace {
    fi: u32,
    x: u32,
    y: u32,
    k: u8,
    on_edge: bool,
}

impl FanFace {
    /// Face `fi` with corners `f`, around `centre`; on the edge when it holds `other`.
    #[inline]
    fn new(fi: u32, f: [u32; 3], centre: u32, other: u32) -> Self {
        let (k, x, y) = around(f, centre);
        FanFace { fi, x, y, k, on_edge: (x == other) | (y == other) }
    }

    /// `centre`, `x` and `y` (points or ids) in the face's own corner order.
    #[inline]
    fn in_order<T: Copy>(&self, centre: T, x: T, y: T) -> [T; 3] {
        // Corner i of the face is (centre, x, y)[(i + 3 − k) % 3]: a table, not a branch.
        const FROM: [[usize; 3]; 3] = [[0, 1, 2], [2, 0, 1], [1, 2, 0]];
        let c = [centre, x, y];
        FROM[self.k as usize % 3].map(|i| c[i])
    }
}

/// The collapse engine over one mesh.
pub(super) struct Engine {
    /// Positions relative to `origin` (so quadric sums stay well conditioned), mm.
    pos: Vec<DVec3>,
    origin: DVec3,
    faces: Vec<[u32; 3]>,
    start: Vec<u32>,
    len: Vec<u32>,
    refs: Vec<u32>,
    live_refs: usize,
    /// Per vertex: `ALIVE | BOUNDARY` flags plus the stamp (see [`STAMP`]).
    state: Vec<u32>,
    quadrics: Vec<Quadric>,
    /// Faces still alive.
    pub live_faces: usize,
    guards: Guards,
    /// The degenerate thresholds of `guards`, built once (the classifier's cosine).
    thresholds: Thresholds,
    /// Square of 1.01 × sin(min angle), for [`clearly_good`].
    min_sine2: f64,
    placement: Placement,
    /// Edge-connected pieces of the input.
    pub components_in: usize,
    /// Per-vertex scratch marks, valid where `mark[v] == generation`.
    mark: Vec<u32>,
    count: Vec<u8>,
    generation: u32,
    /// The fans of the planned collapse's two ends without the faces on the edge (face id,
    /// corners), gathered once by `check`.
    scratch_a: Vec<FanFace>,
    scratch_b: Vec<FanFace>,
    /// The faces on the planned collapse's edge and their apexes (`scratch_edge_len` of them).
    scratch_edge: [(u32, u32); 2],
    scratch_edge_len: u8,
    /// The merged vertex's neighbours after the planned collapse (see [`Engine::merged_neighbours`]).
    scratch_nbrs: Vec<u32>,
    /// Collapses refused so far, by reason.
    pub refused: RefusalCounts,
    /// Collapses done so far.
    pub collapses: usize,
    pub(super) queue: BucketQueue,
}

impl Engine {
    /// An engine over `parts` (points relative to `origin`, proper faces, quadrics and flags as
    /// [`prepare`] makes them or [`Engine::survivors`] hands them on). `components_in` is left 0.
    pub fn from_parts(parts: Parts, origin: DVec3, guards: Guards, placement: Placement) -> Self {
        let Parts { pos, faces, quadrics, flags } = parts;
        let n = pos.len();
        let live_faces = faces.len();
        let (start, refs) = vertex_faces(n, &faces);
        let len: Vec<u32> = (0..n).map(|v| start[v + 1] - start[v]).collect();
        let mut start = start;
        start.truncate(n);
        let state: Vec<u32> = len
            .iter()
            .zip(&flags)
            .map(|(&l, &f)| {
                let mut s = if l > 0 { ALIVE } else { 0 };
                if f & VERTEX_BOUNDARY != 0 {
                    s |= BOUNDARY;
                }
                if f & VERTEX_FROZEN != 0 {
                    s |= FROZEN;
                }
                s
            })
            .collect();
        let live_refs = refs.len();
        // Room for the lists collapses write at the end (see `apply`), so `refs` is not moved
        // before the first compaction.
        let mut refs = refs;
        refs.reserve(live_refs + (1 << 16));
        let engine = Engine {
            pos,
            origin,
            faces,
            start,
            len,
            refs,
            live_refs,
            state,
            quadrics,
            live_faces,
            guards,
            thresholds: Thresholds::new(&guards.degenerate),
            min_sine2: {
                let s = (guards.degenerate.min_angle_deg.to_radians().sin() * 1.01).min(1.0);
                s * s
            },
            placement,
            components_in: 0,
            mark: vec![0; n],
            count: vec![0; n],
            generation: 0,
            scratch_a: Vec::new(),
            scratch_b: Vec::new(),
            scratch_edge: [(DEAD, DEAD); 2],
            scratch_edge_len: 0,
            scratch_nbrs: Vec::new(),
            refused: RefusalCounts::default(),
            collapses: 0,
            queue: BucketQueue::new(),
        };
        engine.debug_validate("at the start");
        engine
    }

    /// The mesh as it is now, in the engine's terms: every point still alive or frozen (a frozen
    /// point may have lost all its faces here and still have faces elsewhere), renumbered in id
    /// order, with the live faces; the second value maps old ids to new (`u32::MAX`: gone).
    pub fn survivors(&self) -> (Parts, Vec<u32>) {
        self.debug_validate("at hand-over");
        let n = self.pos.len();
        let mut map = vec![DEAD; n];
        let kept = self.state.iter().filter(|&&s| s & (ALIVE | FROZEN) != 0).count();
        let mut parts = Parts {
            pos: Vec::with_capacity(kept),
            faces: Vec::new(),
            quadrics: Vec::with_capacity(kept),
            flags: Vec::with_capacity(kept),
        };
        for (v, (slot, &s)) in map.iter_mut().zip(&self.state).enumerate() {
            if s & (ALIVE | FROZEN) != 0 {
                *slot = parts.pos.len() as u32;
                parts.pos.push(self.pos[v]);
                parts.quadrics.push(self.quadrics[v]);
                parts.flags.push(if s & BOUNDARY != 0 { VERTEX_BOUNDARY } else { 0 });
            }
        }
        parts.faces = self.faces.iter().filter(|f| f[0] != DEAD).map(|f| f.map(|v| map[v as usize])).collect();
        (parts, map)
    }

    #[inline]
    fn faces_of(&self, v: u32) -> &[u32] {
        let s = self.start[v as usize] as usize;
        &self.refs[s..s + self.len[v as usize] as usize]
    }

    /// The shortest edge of `v` to a vertex that is not frozen, as `(squared length, other end)`
    /// (`(∞, u32::MAX)` without one). Ties go to the smallest neighbour below `v`, else to the
    /// first above `v` met in the fan: the winner a pass over all edges from their lower ends,
    /// in id order, would find first.
    #[inline]
    pub fn shortest_edge(&self, v: u32) -> (f64, u32) {
        let (state, pos, faces) = (&self.state[..], &self.pos[..], &self.faces[..]);
        let pv = pos[v as usize];
        let (mut best2, mut partner) = (f64::INFINITY, u32::MAX);
        let mut offer = |w: u32| {
            if state[w as usize] & FROZEN == 0 {
                let d = pos[w as usize] - pv;
                let c2 = d.dot(d);
                let better = (c2 < best2) | ((c2 == best2) & (w < v) & ((partner > v) | (w < partner)));
                // Selected as bits: integer selects become conditional moves, not branches.
                best2 = f64::from_bits(if better { c2.to_bits() } else { best2.to_bits() });
                partner = if better { w } else { partner };
            }
        };
        if !self.ring_after(v, &mut offer) {
            for &fi in self.faces_of(v) {
                for w in faces[fi as usize] {
                    if w != v {
                        offer(w);
                    }
                }
            }
        }
        (best2, partner)
    }

    /// Whether `v`'s fan is a ring, after giving `each` the corner after `v` of every face (of
    /// an interior fan; a border fan gets nothing and is no ring). An interior fan whose faces
    /// agree in orientation is a ring: the corner after `v` in each face is each neighbour once,
    /// as is the corner before it. Hashed sums of both that differ show a fan that is not such
    /// a ring. A hash, not a proof: a fan that is no ring yet sums alike would lose a neighbour,
    /// which only misorders the sweep (the guards judge every collapse on the mesh itself).
    #[inline]
    fn ring_after(&self, v: u32, mut each: impl FnMut(u32)) -> bool {
        if self.state[v as usize] & BOUNDARY != 0 {
            return false;
        }
        let mut sums = [0u64; 2];
        for &fi in self.faces_of(v) {
            let (_, x, y) = around(self.faces[fi as usize], v);
            each(x);
            sums = [sums[0].wrapping_add(spread(x)), sums[1].wrapping_add(spread(y))];
        }
        sums[0] == sums[1]
    }

    /// Vertex slots (live or not); ids run `0..vertex_slots()` in spatial (Morton) order.
    pub fn vertex_slots(&self) -> usize {
        self.state.len()
    }

    /// Whether vertex `v` is frozen for this engine (a block's seam point: it may not collapse).
    #[inline]
    pub fn is_frozen(&self, v: u32) -> bool {
        self.state[v as usize] & FROZEN != 0
    }

    /// Whether vertex `v` is still in the mesh.
    #[inline]
    pub fn is_alive(&self, v: u32) -> bool {
        self.state[v as usize] & ALIVE != 0
    }

    #[inline]
    fn is_boundary(&self, v: u32) -> bool {
        self.state[v as usize] & BOUNDARY != 0
    }

    fn next_generation(&mut self) -> u32 {
        self.generation = self.generation.wrapping_add(1);
        if self.generation == 0 {
            self.mark.fill(0);
            self.generation = 1;
        }
        self.generation
    }

    /// Hints the CPU to start loading `v`'s quadric and state (a no-op off x86-64).
    #[inline]
    pub fn prefetch_vertex(&self, v: u32) {
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
            let q = self.quadrics[v as usize].0.as_ptr() as *const i8;
            let s = &self.state[v as usize] as *const u32 as *const i8;
            // SAFETY: prefetching is a hint; the pointers are in bounds (indexed above) and never
            // dereferenced by the instruction.
            #[allow(unused_unsafe)]
            unsafe {
                _mm_prefetch(q, _MM_HINT_T0);
                _mm_prefetch(q.add(64), _MM_HINT_T0);
                _mm_prefetch(s, _MM_HINT_T0);
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        let _ = v;
    }

    /// Current length of edge `u`–`v`, mm.
    #[inline]
    pub fn edge_length(&self, u: u32, v: u32) -> f64 {
        self.edge_length2(u, v).sqrt()
    }

    /// The square of [`Engine::edge_length`] (the sweep compares squares: no root per edge).
    #[inline]
    pub fn edge_length2(&self, u: u32, v: u32) -> f64 {
        (self.pos[u as usize] - self.pos[v as usize]).length_squared()
    }

    /// Every distinct edge of the live faces, each once, as `(smaller id, larger id)`.
    pub fn edges(&self) -> Vec<(u32, u32)> {
        let mut edges: Vec<(u32, u32)> = (0..self.len.len() as u32)
            .into_par_iter()
            .flat_map_iter(|v| {
                self.faces_of(v).iter().flat_map(move |&fi| {
                    let f = self.faces[fi as usize];
                    f.into_iter().filter(move |&w| w > v).map(move |w| (v, w))
                })
            })
            .collect();
        edges.par_sort_unstable();
        edges.dedup();
        edges
    }

    /// A queue entry for edge `u`–`v` as it is now.
    #[inline]
    pub fn entry(&self, u: u32, v: u32) -> Entry {
        Entry { u, v, su: self.state[u as usize], sv: self.state[v as usize] }
    }

    /// Whether `e` still describes the current state of its edge.
    #[inline]
    pub fn is_current(&self, e: &Entry) -> bool {
        // Entries are made of live vertices, so a dead one (state 0) never matches.
        self.state[e.u as usize] == e.su && self.state[e.v as usize] == e.sv
    }

    /// Pushes `e` with priority `cost`.
    #[inline]
    pub fn push(&mut self, cost: f64, e: Entry) {
        self.queue.push(cost, e);
    }

    /// Pops the cheapest entry (see [`BucketQueue::pop`]).
    #[inline]
    pub fn pop(&mut self) -> Option<(f64, Entry)> {
        self.queue.pop()
    }

    /// The lower cost bound of the cheapest queued entry.
    pub fn peek_bound(&mut self) -> f64 {
        self.queue.peek_bound()
    }

    /// Empties the queue.
    pub fn clear_queue(&mut self) {
        self.queue.clear();
    }

    /// Where the collapse of `u`–`v` would put the merged point, which end survives, and its
    /// quadric error; `Err` when a border rule forbids it. Applies the border rules: a border
    /// vertex stays where it is when its partner is interior; two border vertices merge along
    /// their edge; with `keep_boundary` no border vertex moves or disappears.
    pub fn place(&self, u: u32, v: u32) -> Result<(Plan, f64), Refusal> {
        if (self.state[u as usize] | self.state[v as usize]) & FROZEN != 0 {
            return Err(Refusal::Frozen);
        }
        let (bu, bv) = (self.is_boundary(u), self.is_boundary(v));
        let (pu, pv) = (self.pos[u as usize], self.pos[v as usize]);
        let q = self.quadrics[u as usize].sum(&self.quadrics[v as usize]);
        let plan = match (bu, bv) {
            (true, true) if self.guards.keep_boundary => return Err(Refusal::Boundary),
            (true, false) => Plan { remove: v, keep: u, to: pu },
            (false, true) => Plan { remove: u, keep: v, to: pv },
            (true, true) => Plan { remove: u.max(v), keep: u.min(v), to: q.best_on_segment(pu, pv) },
            (false, false) => {
                let to = match self.placement {
                    Placement::QuadricOnEdge => q.best_on_segment(pu, pv),
                    Placement::QuadricOptimal => match q.optimum() {
                        // A far optimum comes from a nearly singular quadric: prefer the edge.
                        Some(p) if (p - (pu + pv) * 0.5).length_squared() <= (pu - pv).length_squared() => p,
                        _ => q.best_on_segment(pu, pv),
                    },
                };
                Plan { remove: u.max(v), keep: u.min(v), to }
            }
        };
        // Round to f32 now, so the guards judge exactly the coordinates that will be written.
        let to = ((plan.to + self.origin).as_vec3().as_dvec3()) - self.origin;
        let plan = Plan { to, ..plan };
        Ok((plan, q.eval(to)))
    }

    /// Checks every guard for `plan` against the current mesh: `Ok(Some(token))` when the
    /// collapse is allowed (hand the token to [`Engine::apply`] next), `Ok(None)` when the edge
    /// no longer exists (a stale entry, not a refusal).
    #[inline(always)]
    pub fn check(&mut self, plan: &Plan) -> Result<Option<Checked>, Refusal> {
        let (a, b) = (plan.remove, plan.keep);
        let (g, g2) = (self.next_generation(), self.next_generation());
        let boundary_edge = self.is_boundary(a) && self.is_boundary(b);
        let min_cos = self.guards.min_normal_cos;
        let (min_edge, min_sine2) = (self.guards.degenerate.min_edge_mm * 1.01, self.min_sine2);
        let thresholds = self.thresholds;
        let origin = self.origin;
        // Plain slices: the compiler then keeps them in registers across the stores below.
        let (faces, refs, pos) = (&self.faces[..], &self.refs[..], &self.pos[..]);
        let (start, len) = (&self.start[..], &self.len[..]);
        let (mark, count) = (&mut self.mark[..], &mut self.count[..]);
        let (fan_a, fan_b) = (&mut self.scratch_a, &mut self.scratch_b);
        let nbrs = &mut self.scratch_nbrs;
        let fan = |v: u32| {
            let s = start[v as usize] as usize;
            &refs[s..s + len[v as usize] as usize]
        };
        // The fans keep only the faces off the edge (every face is written; whether it stays,
        // by moving the end of the list, is a coin toss a branch would often lose). b's fan,
        // b's neighbours marked (for the link condition below).
        let nb = fan(b).len();
        fan_b.clear();
        fan_b.resize(nb, FanFace::default());
        let mut kept = 0;
        for &fi in fan(b) {
            let t = FanFace::new(fi, faces[fi as usize], b, a);
            mark[t.x as usize] = g;
            mark[t.y as usize] = g;
            fan_b[kept] = t;
            kept += !t.on_edge as usize;
        }
        fan_b.truncate(kept);
        // a's fan; the faces on the edge and their apexes (a third place takes any further
        // ones, which are refused below).
        let na = fan(a).len();
        fan_a.clear();
        fan_a.resize(na, FanFace::default());
        let (mut kept, mut on_edge) = (0, 0usize);
        let mut edge = [(DEAD, DEAD); 3];
        for &fi in fan(a) {
            let t = FanFace::new(fi, faces[fi as usize], a, b);
            fan_a[kept] = t;
            kept += !t.on_edge as usize;
            edge[on_edge.min(2)] = (fi, t.x ^ t.y ^ b);
            on_edge += t.on_edge as usize;
        }
        fan_a.truncate(kept);
        if on_edge == 0 {
            return Ok(None);
        }
        if on_edge > 2 {
            return Err(Refusal::Nonmanifold);
        }
        if on_edge == 2 && boundary_edge {
            return Err(Refusal::Boundary);
        }
        let apex = [edge[0].1, if on_edge == 2 { edge[1].1 } else { DEAD }];
        self.scratch_edge = [edge[0], edge[1]];
        self.scratch_edge_len = on_edge as u8;
        // Link condition: every common neighbour of a and b is an apex of a face on the edge.
        for x in apex.into_iter().filter(|&x| x != DEAD) {
            mark[x as usize] = 0;
        }
        for t in fan_a.iter() {
            if mark[t.x as usize] == g || mark[t.y as usize] == g {
                return Err(Refusal::Link);
            }
        }
        // Edge uses around b over the faces around b afterwards (a's that survive, then b's);
        // b's neighbours afterwards, each once, in order of first appearance among those faces'
        // corners.
        // Whether a corner is new is a coin toss: it is written in any case and kept by
        // moving the end of the list, no branch.
        nbrs.clear();
        nbrs.resize(2 * (fan_a.len() + fan_b.len()), 0);
        let mut found = 0;
        for t in fan_a.iter().chain(fan_b.iter()) {
            let (x, y) = if t.k == 1 { (t.y, t.x) } else { (t.x, t.y) };
            for w in [x, y] {
                let wi = w as usize;
                let fresh = mark[wi] != g2;
                mark[wi] = g2;
                // 1 when fresh, else one more (a mask, not a branch).
                count[wi] = (count[wi] & (fresh as u8).wrapping_sub(1)) + 1;
                nbrs[found] = w;
                found += fresh as usize;
                if count[wi] > 2 {
                    return Err(Refusal::Nonmanifold);
                }
            }
        }
        nbrs.truncate(found);
        // A duplicate face: a face of a would become one of b. Its other two corners would be
        // common neighbours of a and b, which the link condition allows only for the two
        // apexes: so faces (a, apex, apex′) and (b, apex, apex′) (a tetrahedron's two faces).
        if on_edge == 2 {
            let apexes = |t: &FanFace| (t.x, t.y) == (apex[0], apex[1]) || (t.x, t.y) == (apex[1], apex[0]);
            if fan_a.iter().any(apexes) && fan_b.iter().any(apexes) {
                return Err(Refusal::Duplicate);
            }
        }
        // Geometry of every face that changes: its corners before, and after with the centre (a
        // or b) at `to`, in the face's own corner order.
        let moved_b = plan.to != pos[b as usize];
        let (pa, pb) = (pos[a as usize], pos[b as usize]);
        let fans = fan_a.iter().map(|t| (t, pa)).chain(fan_b.iter().filter(|_| moved_b).map(|t| (t, pb)));
        // The face is (centre, x, y) up to a rotation, which leaves its normal alone: the normal
        // is (x − centre) × (y − centre), before and after.
        for (t, centre) in fans {
            let (px, py) = (pos[t.x as usize], pos[t.y as usize]);
            let n_old = (px - centre).cross(py - centre);
            let (dx, dy) = (px - plan.to, py - plan.to);
            let n_new = dx.cross(dy);
            if turns_too_far(n_old, n_new, min_cos) {
                return Err(Refusal::Flip);
            }
            if !clearly_good(dx, dy, n_new, min_edge, min_sine2) {
                let [p0, p1, p2] = t.in_order(plan.to, px, py).map(|p| (p + origin).as_vec3());
                if thresholds.classify(p0, p1, p2) != Verdict::Good {
                    return Err(Refusal::Degenerate);
                }
            }
        }
        Ok(Some(Checked { plan: *plan, generation: g2 }))
    }

    /// Counts one refusal.
    pub fn count_refusal(&mut self, r: Refusal) {
        let c = &mut self.refused;
        match r {
            Refusal::Link => c.link += 1,
            Refusal::Nonmanifold => c.nonmanifold += 1,
            Refusal::Duplicate => c.duplicate += 1,
            Refusal::Flip => c.flip += 1,
            Refusal::Degenerate => c.degenerate += 1,
            Refusal::Boundary => c.boundary += 1,
            Refusal::Frozen => {}
        }
    }

    /// Performs the collapse [`Engine::check`] just accepted (its scratch lists are reused; see
    /// [`Checked`]). Returns the merged vertex.
    #[inline(always)]
    pub fn apply(&mut self, checked: Checked) -> u32 {
        debug_assert_eq!(
            checked.generation, self.generation,
            "Engine::apply must directly follow the check that accepted the collapse (its scratch lists are gone)"
        );
        let plan = &checked.plan;
        let (a, b) = (plan.remove, plan.keep);
        let old_refs = self.len[a as usize] as usize + self.len[b as usize] as usize;
        let Engine { faces, refs, start, len, scratch_a, scratch_b, scratch_edge, scratch_edge_len, .. } = self;
        let (faces, start, len) = (&mut faces[..], &mut start[..], &mut len[..]);
        // Kill the faces on the edge and drop them from their apex's list.
        let mut killed = 0;
        let mut dropped = 0;
        for &(fi, c) in &scratch_edge[..*scratch_edge_len as usize] {
            let c = c as usize;
            let (s, l) = (start[c] as usize, len[c] as usize);
            let list = &mut refs[s..s + l];
            if let Some(k) = list.iter().position(|&x| x == fi) {
                list.swap(k, l - 1);
                len[c] -= 1;
                dropped += 1;
            }
            faces[fi as usize] = [DEAD; 3];
            killed += 1;
        }
        // Rewrite a's survivors (b in a's place) and give b its new list at the end of `refs`:
        // a's survivors, then b's.
        let new_start = refs.len();
        for t in scratch_a.iter() {
            faces[t.fi as usize] = t.in_order(b, t.x, t.y);
        }
        refs.extend(scratch_a.iter().chain(scratch_b.iter()).map(|t| t.fi));
        let new_len = refs.len() - new_start;
        start[b as usize] = new_start as u32;
        len[b as usize] = new_len as u32;
        len[a as usize] = 0;
        self.live_faces -= killed;
        self.live_refs = self.live_refs - dropped + new_len - old_refs;
        self.pos[b as usize] = plan.to;
        let qa = self.quadrics[a as usize];
        self.quadrics[b as usize].add(&qa);
        let merged = (self.state[b as usize] | (self.state[a as usize] & BOUNDARY)).wrapping_add(STAMP);
        self.state[b as usize] = merged | ALIVE;
        self.state[a as usize] = 0;
        self.collapses += 1;
        if self.refs.len() > 2 * self.live_refs + (1 << 16) {
            self.compact_refs();
        }
        #[cfg(debug_assertions)]
        self.debug_assert_collapsed(a, b);
        b
    }

    /// The local layout after collapsing `a` into `b` (debug builds): `a` is gone with an empty
    /// list, the faces of the edge are dead, and every face in `b`'s new list is alive, holds `b`
    /// once and no longer holds `a`.
    #[cfg(debug_assertions)]
    fn debug_assert_collapsed(&self, a: u32, b: u32) {
        assert_eq!(self.state[a as usize], 0, "collapsed vertex {a} still has state");
        assert_eq!(self.len[a as usize], 0, "collapsed vertex {a} still lists faces");
        for &(fi, _) in &self.scratch_edge[..self.scratch_edge_len as usize] {
            assert_eq!(self.faces[fi as usize], [DEAD; 3], "face {fi} of the collapsed edge is alive");
        }
        for &fi in self.faces_of(b) {
            let f = self.faces[fi as usize];
            assert!(f[0] != DEAD, "vertex {b} lists dead face {fi}");
            assert_eq!(f.iter().filter(|&&v| v == b).count(), 1, "face {fi} {f:?} listed by {b}");
            assert!(!f.contains(&a), "face {fi} {f:?} still holds the collapsed vertex {a}");
        }
    }

    /// Checks the whole layout (see the module docs): every vertex's slice lies inside `refs`
    /// and names live faces that hold the vertex, each once; a vertex without `ALIVE` lists
    /// nothing; every live face has three distinct live corners and is listed by each of them
    /// exactly once; `live_faces` and `live_refs` match the counts. `Err` names the first
    /// violation. O(faces + refs): debug builds run it at the engine's hand-overs.
    pub(super) fn validate(&self) -> Result<(), String> {
        let n = self.state.len();
        if self.start.len() != n || self.len.len() != n || self.pos.len() != n || self.quadrics.len() != n {
            return Err(format!("per-vertex arrays differ in length (state {n})"));
        }
        let mut listed = vec![0u8; self.faces.len()];
        let mut total = 0usize;
        for v in 0..n {
            let (s, l) = (self.start[v] as usize, self.len[v] as usize);
            if l > 0 && s + l > self.refs.len() {
                return Err(format!("vertex {v}: slice {s}..{} beyond refs ({})", s + l, self.refs.len()));
            }
            if l > 0 && self.state[v] & ALIVE == 0 {
                return Err(format!("vertex {v} is not alive but lists {l} faces"));
            }
            total += l;
            for &fi in self.faces_of(v as u32) {
                let f = *self.faces.get(fi as usize).ok_or_else(|| format!("vertex {v} lists face {fi} of none"))?;
                if f[0] == DEAD {
                    return Err(format!("vertex {v} lists dead face {fi}"));
                }
                if !f.contains(&(v as u32)) {
                    return Err(format!("vertex {v} lists face {fi} {f:?}, which does not hold it"));
                }
                listed[fi as usize] += 1;
            }
        }
        let mut live = 0usize;
        for (fi, f) in self.faces.iter().enumerate() {
            if f[0] == DEAD {
                if *f != [DEAD; 3] {
                    return Err(format!("face {fi} is half dead: {f:?}"));
                }
                continue;
            }
            live += 1;
            if f[0] == f[1] || f[1] == f[2] || f[0] == f[2] {
                return Err(format!("face {fi} repeats a corner: {f:?}"));
            }
            if let Some(&v) = f.iter().find(|&&v| v as usize >= n || self.state[v as usize] & ALIVE == 0) {
                return Err(format!("face {fi} {f:?} has a dead corner {v}"));
            }
            if listed[fi] != 3 {
                return Err(format!("face {fi} {f:?} is listed {} times by its corners, not 3", listed[fi]));
            }
        }
        if live != self.live_faces {
            return Err(format!("live_faces is {} but {live} faces are alive", self.live_faces));
        }
        if total != self.live_refs || total != 3 * live {
            return Err(format!("live_refs is {} but the lists hold {total} ({live} live faces)", self.live_refs));
        }
        Ok(())
    }

    /// Panics (debug builds only) when [`Engine::validate`] finds the layout broken.
    #[inline]
    fn debug_validate(&self, when: &str) {
        if cfg!(debug_assertions) {
            if let Err(e) = self.validate() {
                panic!("collapse engine layout broken {when}: {e}");
            }
        }
    }

    /// The engine's raw state for tests that compare it with an independent computation: the
    /// positions (relative to the origin, by vertex id), the face slots (dead ones `[u32::MAX; 3]`),
    /// and which vertices are flagged as on a border.
    #[cfg(test)]
    pub(super) fn raw_for_tests(&self) -> (Vec<DVec3>, Vec<[u32; 3]>, Vec<bool>) {
        (self.pos.clone(), self.faces.clone(), self.state.iter().map(|&s| s & BOUNDARY != 0).collect())
    }

    /// Rewrites `refs` with only the live lists.
    fn compact_refs(&mut self) {
        // Room up to the next compaction (see `apply`), so `refs` never moves in between.
        let mut refs = Vec::with_capacity(2 * self.live_refs + (1 << 16) + 1024);
        for v in 0..self.len.len() {
            let s = self.start[v] as usize;
            let l = self.len[v] as usize;
            self.start[v] = refs.len() as u32;
            refs.extend_from_slice(&self.refs[s..s + l]);
        }
        self.refs = refs;
    }

    /// The neighbours of the vertex the last [`Engine::apply`] kept, each once (the check that
    /// accepted the collapse found them already).
    pub fn merged_neighbours(&self) -> &[u32] {
        &self.scratch_nbrs
    }

    /// The distinct neighbours of `v`, into `out`: for a ring fan (see [`Engine::ring_after`])
    /// the corner after `v` of each face, in fan order; otherwise in order of first appearance
    /// among the fan's corners.
    pub fn neighbours(&mut self, v: u32, out: &mut Vec<u32>) {
        out.clear();
        if self.ring_after(v, |x| out.push(x)) {
            return;
        }
        out.clear();
        let g = self.next_generation();
        let s = self.start[v as usize] as usize;
        for &fi in &self.refs[s..s + self.len[v as usize] as usize] {
            for w in self.faces[fi as usize] {
                if w != v && self.mark[w as usize] != g {
                    self.mark[w as usize] = g;
                    out.push(w);
                }
            }
        }
    }

    /// The current mesh: live faces, referenced points renumbered in order of first use.
    pub fn to_mesh(&self) -> Mesh {
        self.debug_validate("at the end");
        let mut new_id = vec![DEAD; self.pos.len()];
        let mut points = Vec::new();
        let mut faces = Vec::with_capacity(self.live_faces);
        for f in self.faces.iter().filter(|f| f[0] != DEAD) {
            faces.push(f.map(|v| {
                let slot = &mut new_id[v as usize];
                if *slot == DEAD {
                    *slot = points.len() as u32;
                    points.push((self.pos[v as usize] + self.origin).as_vec3());
                }
                *slot
            }));
        }
        let mut mesh = Mesh { points, faces, normals: Vec::new() };
        mesh.normals = mesh
            .faces
            .iter()
            .map(|f| face_normal(mesh.points[f[0] as usize], mesh.points[f[1] as usize], mesh.points[f[2] as usize]))
            .collect();
        mesh
    }
}
