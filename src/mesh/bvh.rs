//! Ray casting against the triangles of a [`Mesh`]: a bounding-volume hierarchy (BVH).
//!
//! Used by the quad conversion (each grid node is the first hit of a ray from the wrapping surface,
//! paper §III step 3) and by hidden-line removal (is the segment between a point and the viewer
//! blocked by the surface?). One structure serves both:
//!
//! - [`Bvh::first_hit`] / [`Bvh::first_hit_between`]: the nearest intersection along a ray, with
//!   the face id, the point and the barycentric coordinates;
//! - [`Bvh::first_hit_filtered`] / [`Bvh::occluded`]: the same with a predicate that skips faces
//!   (e.g. the faces around the point being depth-tested, so it does not shadow itself), and an
//!   any-hit query that stops at the first blocker (cheaper than the nearest hit).
//!
//! # Contract
//! - Triangles are **double-sided**: a ray hits a face from either side; scans do not always have
//!   consistent winding.
//! - Faces with repeated point ids or zero area are never hit (they are left out at build time).
//! - A ray is `origin + t * dir` for `t` in `[t_min, t_max]`; `dir` need not be unit length (`t` is
//!   then in units of `|dir|`), but must be finite and non-zero. A ray through a shared edge or
//!   vertex hits one of the faces meeting there: the barycentric test has a small relative
//!   tolerance ([`BARY_TOLERANCE`]) so rays do not slip between neighbouring triangles.
//! - Deterministic: the same mesh and ray give the same hit; ties in `t` go to the face tested first.
//! - `Bvh` is `Send + Sync`: query it from many threads (rayon) at once; queries allocate nothing.
//!
//! # Build
//! Binned surface-area heuristic (16 bins per split, on the axis where the triangle centroids
//! spread most), leaves of at most [`MAX_LEAF`] triangles. Nodes are 32 bytes, stored depth-first
//! (a node's left child follows it), and the triangles are copied into leaf order as
//! `(vertex, edge, edge)` so a query reads contiguous memory. Single-threaded build: ~10 ms for
//! 20k triangles, ~0.5 s for 350k on the (busy) 2-core build machine (`cargo bench --bench quad`).

use super::Mesh;
use glam::Vec3;

/// Largest number of triangles in one leaf.
pub const MAX_LEAF: usize = 4;

/// Relative tolerance of the barycentric inside test: points up to this fraction of the triangle
/// outside an edge still count as hits, so a ray through a shared edge cannot miss both faces.
pub const BARY_TOLERANCE: f32 = 1e-5;

const BINS: usize = 16;
/// Cost of visiting a node relative to testing one triangle (SAH).
const TRAVERSAL_COST: f32 = 1.0;
/// Below this depth splits are SAH; from it on they are median splits, which bounds the depth
/// by `MEDIAN_DEPTH + log2(n)`.
const MEDIAN_DEPTH: usize = 64;
/// Traversal stack: deeper than any tree this builder makes (`MEDIAN_DEPTH` + 32 for 2^32 faces).
const STACK_DEPTH: usize = MEDIAN_DEPTH + 40;

/// One intersection of a ray with the mesh.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    /// Ray parameter: the hit is at `origin + t * dir`.
    pub t: f32,
    /// Id of the hit face in the mesh the BVH was built from.
    pub face: u32,
    /// The hit point, `origin + t * dir`.
    pub point: Vec3,
    /// Barycentric weights of the face's three corners (in the order of `mesh.faces[face]`),
    /// clamped to `[0, 1]` and summing to 1: `point ≈ bary.x * p0 + bary.y * p1 + bary.z * p2`.
    pub bary: Vec3,
}

#[derive(Debug, Clone, Copy)]
#[repr(C)]
struct Node {
    lo: Vec3,
    /// Leaf: index of the first triangle in `tris`. Interior: index of the right child (the left
    /// child is the next node).
    first_or_right: u32,
    hi: Vec3,
    /// Number of triangles of a leaf; 0 for an interior node.
    count: u32,
}

/// A triangle as one corner and two edges (what the Möller–Trumbore test needs).
#[derive(Debug, Clone, Copy)]
struct Tri {
    p0: Vec3,
    e1: Vec3,
    e2: Vec3,
}

/// A bounding-volume hierarchy over the triangles of one mesh; see the module docs.
#[derive(Debug, Clone)]
pub struct Bvh {
    nodes: Vec<Node>,
    tris: Vec<Tri>,
    /// Mesh face id of each entry of `tris`.
    face_ids: Vec<u32>,
}

/// A ray prepared for slab tests.
#[derive(Clone, Copy)]
struct Ray {
    origin: Vec3,
    dir: Vec3,
    inv_dir: Vec3,
}

impl Bvh {
    /// Builds the hierarchy over the faces of `mesh` (faces with repeated ids or zero area are
    /// left out). The BVH refers to faces by their id in `mesh`; it keeps its own copy of the
    /// geometry, so later changes to `mesh` are not seen.
    pub fn build(mesh: &Mesh) -> Self {
        let mut tris = Vec::with_capacity(mesh.faces.len());
        let mut face_ids = Vec::with_capacity(mesh.faces.len());
        for (i, f) in mesh.faces.iter().enumerate() {
            if f[0] == f[1] || f[1] == f[2] || f[0] == f[2] {
                continue;
            }
            let [a, b, c] = mesh.corners(i);
            let (e1, e2) = (b - a, c - a);
            let n = e1.cross(e2);
            if !n.is_finite() || n.length_squared() <= 0.0 {
                continue;
            }
            tris.push(Tri { p0: a, e1, e2 });
            face_ids.push(i as u32);
        }
        Self::from_tris(tris, face_ids)
    }

    fn from_tris(tris: Vec<Tri>, face_ids: Vec<u32>) -> Self {
        let n = tris.len();
        let mut prims: Vec<Prim> = tris
            .iter()
            .enumerate()
            .map(|(i, t)| {
                let (b, c) = (t.p0 + t.e1, t.p0 + t.e2);
                let lo = t.p0.min(b).min(c);
                let hi = t.p0.max(b).max(c);
                Prim { lo, hi, centroid: (lo + hi) * 0.5, index: i as u32 }
            })
            .collect();
        let mut nodes = Vec::with_capacity((2 * n / MAX_LEAF.max(1)).max(1));
        if n == 0 {
            nodes.push(Node { lo: Vec3::ZERO, first_or_right: 0, hi: Vec3::ZERO, count: 0 });
        } else {
            build_node(&mut prims, 0, 0, &mut nodes);
        }
        let order: Vec<u32> = prims.iter().map(|p| p.index).collect();
        let tris_ordered = order.iter().map(|&i| tris[i as usize]).collect();
        let ids_ordered = order.iter().map(|&i| face_ids[i as usize]).collect();
        Self { nodes, tris: tris_ordered, face_ids: ids_ordered }
    }

    /// Number of triangles in the hierarchy (the mesh's non-degenerate faces).
    pub fn len(&self) -> usize {
        self.tris.len()
    }

    /// Whether the hierarchy holds no triangle (every ray misses).
    pub fn is_empty(&self) -> bool {
        self.tris.is_empty()
    }

    /// Axis-aligned bounds `(min, max)` of all triangles; `None` when empty.
    pub fn bounds(&self) -> Option<(Vec3, Vec3)> {
        (!self.is_empty()).then(|| (self.nodes[0].lo, self.nodes[0].hi))
    }

    /// The nearest hit of the ray `origin + t * dir` with `0 ≤ t ≤ t_max`, or `None`.
    #[inline]
    pub fn first_hit(&self, origin: Vec3, dir: Vec3, t_max: f32) -> Option<Hit> {
        self.first_hit_filtered(origin, dir, 0.0, t_max, |_| false)
    }

    /// The nearest hit with `t_min ≤ t ≤ t_max`, or `None`. A positive `t_min` skips the surface
    /// a ray starts on (e.g. a hidden-line test from a point of the mesh).
    #[inline]
    pub fn first_hit_between(&self, origin: Vec3, dir: Vec3, t_min: f32, t_max: f32) -> Option<Hit> {
        self.first_hit_filtered(origin, dir, t_min, t_max, |_| false)
    }

    /// The nearest hit with `t_min ≤ t ≤ t_max` on a face for which `skip(face)` is false.
    pub fn first_hit_filtered(
        &self,
        origin: Vec3,
        dir: Vec3,
        t_min: f32,
        t_max: f32,
        skip: impl Fn(u32) -> bool,
    ) -> Option<Hit> {
        let ray = Ray::new(origin, dir)?;
        let mut best: Option<(f32, usize, f32, f32)> = None;
        let mut t_far = t_max;
        self.traverse(&ray, t_min, &mut t_far, |i, t_far| {
            if let Some((t, u, v)) = intersect(&ray, &self.tris[i], t_min, *t_far) {
                if !skip(self.face_ids[i]) {
                    *t_far = t;
                    best = Some((t, i, u, v));
                }
            }
            false
        });
        best.map(|(t, i, u, v)| {
            let (u, v) = (u.clamp(0.0, 1.0), v.clamp(0.0, 1.0));
            let s = u + v;
            let (u, v) = if s > 1.0 { (u / s, v / s) } else { (u, v) };
            Hit { t, face: self.face_ids[i], point: origin + dir * t, bary: Vec3::new(1.0 - u - v, u, v) }
        })
    }

    /// Whether any face for which `skip(face)` is false meets the ray with `t_min ≤ t ≤ t_max`.
    /// Stops at the first one found (not necessarily the nearest): the query for depth tests.
    pub fn occluded(&self, origin: Vec3, dir: Vec3, t_min: f32, t_max: f32, skip: impl Fn(u32) -> bool) -> bool {
        let Some(ray) = Ray::new(origin, dir) else { return false };
        let mut t_far = t_max;
        let mut found = false;
        self.traverse(&ray, t_min, &mut t_far, |i, t_far| {
            if intersect(&ray, &self.tris[i], t_min, *t_far).is_some() && !skip(self.face_ids[i]) {
                found = true;
            }
            found
        });
        found
    }

    /// Visits the leaf triangles whose boxes the ray enters before `t_far`, near boxes first.
    /// `visit(tri, &mut t_far)` may shrink `t_far`; returning true stops the traversal.
    #[inline]
    fn traverse(&self, ray: &Ray, t_min: f32, t_far: &mut f32, mut visit: impl FnMut(usize, &mut f32) -> bool) {
        if self.tris.is_empty() || slab(ray, &self.nodes[0], t_min, *t_far).is_none() {
            return;
        }
        let mut stack = [0u32; STACK_DEPTH];
        let mut top = 1usize;
        while top > 0 {
            top -= 1;
            let node = &self.nodes[stack[top] as usize];
            if node.count > 0 {
                let first = node.first_or_right as usize;
                for i in first..first + node.count as usize {
                    if visit(i, t_far) {
                        return;
                    }
                }
                continue;
            }
            let left = stack[top] + 1;
            let right = node.first_or_right;
            let tl = slab(ray, &self.nodes[left as usize], t_min, *t_far);
            let tr = slab(ray, &self.nodes[right as usize], t_min, *t_far);
            // Push the far child first so the near one is popped next.
            match (tl, tr) {
                (Some(a), Some(b)) => {
                    let (near, far) = if a <= b { (left, right) } else { (right, left) };
                    stack[top] = far;
                    stack[top + 1] = near;
                    top += 2;
                }
                (Some(_), None) => {
                    stack[top] = left;
                    top += 1;
                }
                (None, Some(_)) => {
                    stack[top] = right;
                    top += 1;
                }
                (None, None) => {}
            }
        }
    }
}

impl Ray {
    fn new(origin: Vec3, dir: Vec3) -> Option<Self> {
        if !origin.is_finite() || !dir.is_finite() || dir == Vec3::ZERO {
            return None;
        }
        Some(Self { origin, dir, inv_dir: dir.recip() })
    }
}

/// Entry parameter of the ray into the node's box within `[t_min, t_max]`, or `None`.
#[inline]
fn slab(ray: &Ray, node: &Node, t_min: f32, t_max: f32) -> Option<f32> {
    let t0 = (node.lo - ray.origin) * ray.inv_dir;
    let t1 = (node.hi - ray.origin) * ray.inv_dir;
    // For a zero direction component the products are ±inf (or NaN when the origin lies on the
    // slab plane); `min`/`max` drop a NaN operand, which keeps such rays conservative.
    let near = t0.min(t1);
    let far = t0.max(t1);
    let enter = near.x.max(near.y).max(near.z).max(t_min);
    let exit = far.x.min(far.y).min(far.z).min(t_max);
    (enter <= exit).then_some(enter)
}

/// Möller–Trumbore, double-sided: `(t, u, v)` with the hit at `p0 + u e1 + v e2`.
#[inline]
fn intersect(ray: &Ray, tri: &Tri, t_min: f32, t_max: f32) -> Option<(f32, f32, f32)> {
    let p = ray.dir.cross(tri.e2);
    let det = tri.e1.dot(p);
    if det == 0.0 || !det.is_finite() {
        return None;
    }
    let inv = 1.0 / det;
    let s = ray.origin - tri.p0;
    let u = s.dot(p) * inv;
    if !(-BARY_TOLERANCE..=1.0 + BARY_TOLERANCE).contains(&u) {
        return None;
    }
    let q = s.cross(tri.e1);
    let v = ray.dir.dot(q) * inv;
    if v < -BARY_TOLERANCE || u + v > 1.0 + BARY_TOLERANCE {
        return None;
    }
    let t = tri.e2.dot(q) * inv;
    (t >= t_min && t <= t_max).then_some((t, u, v))
}

#[derive(Clone, Copy)]
struct Prim {
    lo: Vec3,
    hi: Vec3,
    centroid: Vec3,
    index: u32,
}

#[derive(Clone, Copy)]
struct Bin {
    lo: Vec3,
    hi: Vec3,
    count: u32,
}

impl Bin {
    const EMPTY: Bin = Bin { lo: Vec3::splat(f32::INFINITY), hi: Vec3::splat(f32::NEG_INFINITY), count: 0 };

    fn grow(&mut self, lo: Vec3, hi: Vec3, count: u32) {
        self.lo = self.lo.min(lo);
        self.hi = self.hi.max(hi);
        self.count += count;
    }

    fn half_area(&self) -> f32 {
        if self.count == 0 {
            return 0.0;
        }
        let d = self.hi - self.lo;
        d.x * d.y + d.y * d.z + d.z * d.x
    }
}

/// Builds the subtree over `prims` (whose first triangle has index `offset` in the final order)
/// at tree depth `depth` and returns its node index.
fn build_node(prims: &mut [Prim], offset: usize, depth: usize, nodes: &mut Vec<Node>) -> u32 {
    let mut bounds = Bin::EMPTY;
    let mut cbounds = Bin::EMPTY;
    for p in prims.iter() {
        bounds.grow(p.lo, p.hi, 1);
        cbounds.grow(p.centroid, p.centroid, 1);
    }
    let id = nodes.len() as u32;
    nodes.push(Node { lo: bounds.lo, first_or_right: offset as u32, hi: bounds.hi, count: prims.len() as u32 });
    if prims.len() <= 1 {
        return id;
    }
    let extent = cbounds.hi - cbounds.lo;
    let axis = if extent.x >= extent.y && extent.x >= extent.z {
        0
    } else if extent.y >= extent.z {
        1
    } else {
        2
    };
    let split = if extent[axis] > 0.0 && depth < MEDIAN_DEPTH {
        sah_split(prims, axis, cbounds.lo[axis], extent[axis], &bounds)
    } else {
        None
    };
    let mid = match split {
        Some(mid) => mid,
        None if prims.len() <= MAX_LEAF => return id,
        None => {
            // Binning found no useful split (all centroids in one bin, SAH prefers a leaf that is
            // too big, or the tree is already deep): split at the median along the widest axis.
            let mid = prims.len() / 2;
            prims.select_nth_unstable_by(mid, |a, b| a.centroid[axis].total_cmp(&b.centroid[axis]));
            mid
        }
    };
    let (left, right) = prims.split_at_mut(mid);
    build_node(left, offset, depth + 1, nodes);
    let right_id = build_node(right, offset + mid, depth + 1, nodes);
    let node = &mut nodes[id as usize];
    node.count = 0;
    node.first_or_right = right_id;
    id
}

/// The binned-SAH split of `prims` along `axis`: partitions `prims` and returns the size of the
/// left part, or `None` when a leaf is cheaper (and allowed) or no bin boundary separates them.
fn sah_split(prims: &mut [Prim], axis: usize, c_lo: f32, c_extent: f32, bounds: &Bin) -> Option<usize> {
    let scale = BINS as f32 / c_extent;
    let bin_of = |p: &Prim| (((p.centroid[axis] - c_lo) * scale) as usize).min(BINS - 1);
    let mut bins = [Bin::EMPTY; BINS];
    for p in prims.iter() {
        bins[bin_of(p)].grow(p.lo, p.hi, 1);
    }
    // right_cost[k] = area * count of bins k..BINS
    let mut right_cost = [0.0f32; BINS];
    let mut acc = Bin::EMPTY;
    for k in (1..BINS).rev() {
        acc.grow(bins[k].lo, bins[k].hi, bins[k].count);
        right_cost[k] = acc.half_area() * acc.count as f32;
    }
    let mut acc = Bin::EMPTY;
    let mut best = (f32::INFINITY, 0usize);
    for k in 1..BINS {
        acc.grow(bins[k - 1].lo, bins[k - 1].hi, bins[k - 1].count);
        if acc.count == 0 || acc.count as usize == prims.len() {
            continue;
        }
        let cost = acc.half_area() * acc.count as f32 + right_cost[k];
        if cost < best.0 {
            best = (cost, k);
        }
    }
    if best.1 == 0 {
        return None;
    }
    let parent_area = bounds.half_area().max(f32::MIN_POSITIVE);
    let split_cost = TRAVERSAL_COST + best.0 / parent_area;
    if prims.len() <= MAX_LEAF && split_cost >= prims.len() as f32 {
        return None;
    }
    let mut mid = 0;
    for i in 0..prims.len() {
        if bin_of(&prims[i]) < best.1 {
            prims.swap(i, mid);
            mid += 1;
        }
    }
    (mid > 0 && mid < prims.len()).then_some(mid)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A deterministic pseudo-random triangle soup (xorshift), as a mesh of separate triangles.
    fn random_mesh(n: usize, seed: u64) -> Mesh {
        let mut s = seed;
        let mut next = move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 40) as f32 / (1u64 << 24) as f32
        };
        let mut points = Vec::new();
        let mut faces = Vec::new();
        for i in 0..n {
            let c = Vec3::new(next(), next(), next()) * 10.0;
            for _ in 0..3 {
                points.push(c + Vec3::new(next() - 0.5, next() - 0.5, next() - 0.5));
            }
            faces.push([3 * i as u32, 3 * i as u32 + 1, 3 * i as u32 + 2]);
        }
        Mesh::new(points, faces)
    }

    /// Brute force over every face, in f64, as the independent reference.
    fn brute_first_hit(mesh: &Mesh, o: Vec3, d: Vec3, t_max: f32) -> Option<(f64, u32)> {
        let (o, d) = (o.as_dvec3(), d.as_dvec3());
        let mut best: Option<(f64, u32)> = None;
        for i in 0..mesh.faces.len() {
            let [a, b, c] = mesh.corners(i).map(|p| p.as_dvec3());
            let (e1, e2) = (b - a, c - a);
            let p = d.cross(e2);
            let det = e1.dot(p);
            if det.abs() < 1e-15 {
                continue;
            }
            let s = o - a;
            let u = s.dot(p) / det;
            let q = s.cross(e1);
            let v = d.dot(q) / det;
            let t = e2.dot(q) / det;
            if u >= 0.0 && v >= 0.0 && u + v <= 1.0 && t >= 0.0 && t <= t_max as f64 && best.is_none_or(|b| t < b.0) {
                best = Some((t, i as u32));
            }
        }
        best
    }

    #[test]
    fn first_hit_matches_brute_force_on_random_soup() {
        let mesh = random_mesh(3000, 0x9e3779b97f4a7c15);
        let bvh = Bvh::build(&mesh);
        assert_eq!(bvh.len(), 3000);
        let mut s = 12345u64;
        let mut next = move || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (s >> 40) as f32 / (1u64 << 24) as f32
        };
        let mut hits = 0;
        for _ in 0..2000 {
            let o = Vec3::new(next(), next(), next()) * 14.0 - 2.0;
            let d = (Vec3::new(next(), next(), next()) - 0.5).normalize();
            let got = bvh.first_hit(o, d, 20.0);
            let want = brute_first_hit(&mesh, o, d, 20.0);
            match (got, want) {
                (Some(h), Some((t, _))) => {
                    hits += 1;
                    assert!((h.t as f64 - t).abs() < 1e-4, "t {} vs {}", h.t, t);
                    let [a, b, c] = mesh.corners(h.face as usize);
                    let p = a * h.bary.x + b * h.bary.y + c * h.bary.z;
                    assert!((p - h.point).length() < 1e-3);
                }
                (None, None) => {}
                // A ray grazing a triangle edge may be decided differently within the tolerance.
                (g, w) => {
                    let near_edge = g.is_some_and(|h| h.bary.min_element() < 1e-4);
                    assert!(near_edge, "bvh {g:?} vs brute force {w:?}");
                }
            }
        }
        assert!(hits > 200, "the test should exercise hits, got {hits}");
    }

    #[test]
    fn occluded_and_filters_agree_with_first_hit() {
        let mesh = random_mesh(500, 77);
        let bvh = Bvh::build(&mesh);
        let o = Vec3::new(-5.0, 5.0, 5.0);
        for k in 0..200 {
            let d = Vec3::new(1.0, (k as f32 * 0.37).sin() * 0.5, (k as f32 * 0.11).cos() * 0.5);
            let first = bvh.first_hit(o, d, 100.0);
            assert_eq!(bvh.occluded(o, d, 0.0, 100.0, |_| false), first.is_some());
            if let Some(h) = first {
                // Skipping the nearest face yields a strictly farther hit (or none).
                let second = bvh.first_hit_filtered(o, d, 0.0, 100.0, |f| f == h.face);
                assert!(second.is_none_or(|s| s.t >= h.t && s.face != h.face));
                assert!(!bvh.occluded(o, d, 0.0, h.t * 0.999, |_| false), "nothing before the first hit");
                assert!(bvh.first_hit_between(o, d, h.t * 1.001, 100.0).is_none_or(|s| s.t > h.t));
            }
        }
    }

    #[test]
    fn ray_through_shared_edge_and_vertex_hits() {
        // A fan of 8 triangles around the origin in the z=0 plane; rays straight down through the
        // centre vertex and through every spoke must hit.
        let mut points = vec![Vec3::ZERO];
        for k in 0..8 {
            let a = k as f32 * std::f32::consts::TAU / 8.0;
            points.push(Vec3::new(a.cos(), a.sin(), 0.0));
        }
        let faces: Vec<[u32; 3]> = (0..8).map(|k| [0, 1 + k, 1 + (k + 1) % 8]).collect();
        let bvh = Bvh::build(&Mesh::new(points.clone(), faces));
        let down = Vec3::new(0.0, 0.0, -1.0);
        for p in &points {
            for s in [0.3f32, 0.5, 0.9] {
                let o = *p * s + Vec3::new(0.0, 0.0, 5.0);
                let h = bvh.first_hit(o, down, 10.0).expect("ray through an edge must hit");
                assert!((h.t - 5.0).abs() < 1e-5);
            }
        }
    }

    #[test]
    fn degenerate_faces_and_bad_rays_never_hit() {
        let points = vec![Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::new(2.0, 0.0, 0.0)];
        // a repeated id, and a zero-area (collinear) face
        let bvh = Bvh::build(&Mesh::new(points, vec![[0, 0, 1], [0, 1, 3]]));
        assert!(bvh.is_empty());
        assert!(bvh.first_hit(Vec3::new(0.5, 0.0, 1.0), Vec3::NEG_Z, 10.0).is_none());
        let ok = Bvh::build(&Mesh::new(vec![Vec3::ZERO, Vec3::X, Vec3::Y], vec![[0, 1, 2]]));
        assert!(ok.first_hit(Vec3::new(0.2, 0.2, 1.0), Vec3::ZERO, 10.0).is_none());
        assert!(ok.first_hit(Vec3::new(0.2, 0.2, f32::NAN), Vec3::NEG_Z, 10.0).is_none());
        // axis-parallel ray from the side of the box: zero direction components
        assert!(ok.first_hit(Vec3::new(0.2, 0.2, 1.0), Vec3::NEG_Z, 10.0).is_some());
        assert!(ok.first_hit(Vec3::new(0.2, 0.2, 1.0), Vec3::NEG_Z, 0.5).is_none(), "t_max bounds the ray");
    }
}
