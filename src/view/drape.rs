//! Quad edges draped on the triangle surface (`--style field`, issue 23).
//!
//! A field quad's edge is a straight chord between two points of the scan's surface. Where the
//! surface is convex across it (a nose, a brow, an eye socket's rim, a fold of the Buddha's robe)
//! the chord runs under the triangles the depth buffer is built from, and the hidden-line test
//! hides it: dark patches on the plate, which no fixed sag allowance removes without letting
//! hidden lines peek out elsewhere. [`drape_edges`] replaces each chord by the cut of the
//! triangle surface with the plane through the edge's two ends and their mean normal, walked
//! triangle to triangle from one end to the other: a polyline ON the triangles (straight inside
//! each one), which the view then tests as it tests other lines on the surface
//! ([`super::project::visible_polylines`]), with no chord allowance.
//!
//! - **Ends.** Each quad vertex goes to its nearest point of the surface among the triangles
//!   facing the way its normal does, within its shortest edge ([`END_REACH`], [`drape_ends`]),
//!   so a thin part's other sheet is not taken even where it is nearer.
//! - **Walk.** [`DrapeSurface::cut`] marches over the triangles by the side of the plane each
//!   vertex lies on (a vertex on the plane counts as in front), so two neighbouring triangles
//!   always agree on whether and where the cut crosses their shared edge and the walk cannot slip
//!   between them. From the first triangle the cut leaves by two edges; both ways are walked and
//!   the shorter one that reaches the far end's triangle is kept.
//! - **Chords left.** An edge stays a chord (`None`; the view tests it with the chord allowance
//!   as before) where an end finds no surface, the walk meets a border or a non-manifold edge, or
//!   the path grows longer than [`MAX_STRETCH`] times the chord (it has left the edge's
//!   neighbourhood: the cut there is not the line the quad stands for).
//!
//! What it costs: one grid of the triangles (cells of their mean edge length), a nearest-point
//! query per quad vertex and a walk of a few triangles per edge; the surface does not depend on
//! the view, so [`DrapeSurface`] and the draped lines serve every view of the same meshes.

use crate::mesh::cells::{nearest_facing, CellHash};
use crate::mesh::closest::closest_on_triangle;
use crate::mesh::topology::{is_proper, EdgeTable};
use crate::mesh::Mesh;
use glam::{DVec2, DVec3};
use rayon::prelude::*;

/// Longest draped path, as a multiple of its chord (2: a cut that has to go that far round has
/// left the quad it belongs to).
pub const MAX_STRETCH: f64 = 2.0;

/// No face across this side (a border, or an edge of more than two triangles).
const NONE: u32 = u32::MAX;

/// The triangle mesh as the drape walks it: points and faces in f64, face normals, the face
/// across each side, and a uniform grid of the faces for nearest-point queries.
#[derive(Debug, Clone)]
pub struct DrapeSurface {
    points: Vec<DVec3>,
    faces: Vec<[u32; 3]>,
    /// Unit normal per face from its winding (zero for a degenerate face).
    normals: Vec<DVec3>,
    /// Per face and side `k` (from corner `k` to corner `k + 1`) the face across, or [`NONE`].
    across: Vec<[u32; 3]>,
    /// The faces by the grid cells their bounding boxes meet; cells of the faces' mean edge
    /// length.
    cells: CellHash,
}

impl DrapeSurface {
    /// Indexes `mesh` (faces with repeated ids are left out).
    pub fn new(mesh: &Mesh) -> DrapeSurface {
        let points: Vec<DVec3> = mesh.points.iter().map(|p| p.as_dvec3()).collect();
        // The proper faces, renumbered in order: `index[mesh face]` is the drape's face.
        let mut index = vec![NONE; mesh.faces.len()];
        let mut faces: Vec<[u32; 3]> = Vec::with_capacity(mesh.faces.len());
        for (i, f) in mesh.faces.iter().enumerate().filter(|(_, f)| is_proper(f)) {
            index[i] = faces.len() as u32;
            faces.push(*f);
        }
        let corners = |f: &[u32; 3]| f.map(|v| points[v as usize]);
        let normals: Vec<DVec3> = faces
            .iter()
            .map(|f| {
                let [a, b, c] = corners(f);
                (b - a).cross(c - a).normalize_or_zero()
            })
            .collect();
        // The face across each side, from the mesh's edge table: a side of one face is a border,
        // of three or more a non-manifold edge: neither is walked across.
        let side = |f: &[u32; 3], a: u32, b: u32| {
            (0..3).find(|&k| (f[k] == a && f[(k + 1) % 3] == b) || (f[k] == b && f[(k + 1) % 3] == a))
        };
        let mut across = vec![[NONE; 3]; faces.len()];
        EdgeTable::build(mesh).for_each_edge(|a, b, uses| {
            if let [(_, f), (_, g)] = uses {
                let (f, g) = (index[*f as usize], index[*g as usize]);
                if let (Some(k), Some(j)) = (side(&faces[f as usize], a, b), side(&faces[g as usize], a, b)) {
                    across[f as usize][k] = g;
                    across[g as usize][j] = f;
                }
            }
        });
        let mut length = 0.0;
        for f in &faces {
            let [a, b, c] = corners(f);
            length += a.distance(b) + b.distance(c) + c.distance(a);
        }
        let cell = if faces.is_empty() { 1.0 } else { (length / (3 * faces.len()) as f64).max(1e-9) };
        let mut cells = CellHash::new(cell);
        for (i, f) in faces.iter().enumerate() {
            let [a, b, c] = corners(f);
            cells.insert(i as u32, a.min(b).min(c), a.max(b).max(c));
        }
        DrapeSurface { points, faces, normals, across, cells }
    }

    /// The faces' mean edge length (mm).
    pub fn mean_edge(&self) -> f64 {
        self.cells.cell()
    }

    /// The corners of face `f`.
    fn corners(&self, f: u32) -> [DVec3; 3] {
        self.faces[f as usize].map(|v| self.points[v as usize])
    }

    /// The nearest point to `p` within `reach` on the faces whose normal is within 90° of `n`
    /// (so a thin part's other side is not taken), with its face; `None` when there is none.
    /// Ties go to the face indexed first. Most points are within a cell of the surface: the
    /// cells around them are searched first, the whole reach only when that finds nothing.
    pub fn nearest(&self, p: DVec3, n: DVec3, reach: f64) -> Option<(u32, DVec3)> {
        // (A NaN reach finds nothing either.)
        if reach.is_nan() || reach <= 0.0 || !p.is_finite() {
            return None;
        }
        if reach > self.cells.cell() {
            // Every face within a cell of `p` is in the cells searched, so a point found within
            // that distance is the nearest of all.
            if let Some(found) = self.nearest_within(p, n, self.cells.cell()) {
                return Some(found);
            }
        }
        self.nearest_within(p, n, reach)
    }

    /// [`DrapeSurface::nearest`] searching every cell within `reach`.
    fn nearest_within(&self, p: DVec3, n: DVec3, reach: f64) -> Option<(u32, DVec3)> {
        nearest_facing(&self.cells, p, n, reach, &self.normals, |f| self.corners(f))
    }

    /// The cut of the surface by the plane through `from.1` and `to.1` that contains `normal`,
    /// from the point `from.1` on face `from.0` to `to.1` on face `to.0`, as a polyline on the
    /// faces (see the module docs); `None` where the walk meets a border or a non-manifold edge,
    /// or would be longer than [`MAX_STRETCH`] times the chord.
    pub fn cut(&self, from: (u32, DVec3), to: (u32, DVec3), normal: DVec3) -> Option<Vec<DVec3>> {
        let ((fa, p), (fb, q)) = (from, to);
        let chord = q - p;
        let length = chord.length();
        if fa == fb || self.touches(fa, q) {
            return Some(vec![p, q]);
        }
        let m = chord.cross(normal);
        // The normal along the chord (or NaN) leaves no plane.
        let spread = m.length();
        if spread.is_nan() || spread <= 1e-6 * length * normal.length() {
            return None;
        }
        let plane = Plane { p, m: m.normalize() };
        // The walk starts on `p`'s face, or, where the plane only touches that face (`p` on its
        // side, the cut running along the side or through a corner), on another face at `p`.
        let mut starts = vec![fa];
        starts.extend(self.cells.at(p).iter().copied().filter(|&f| f != fa && self.touches(f, p)));
        let limit = MAX_STRETCH * length;
        let mut best: Option<(f64, Vec<DVec3>)> = None;
        for start in starts {
            if self.touches(start, q) {
                return Some(vec![p, q]);
            }
            let f = self.faces[start as usize];
            let exits: Vec<usize> =
                (0..3).filter(|&k| plane.side(self, f[k]) != plane.side(self, f[(k + 1) % 3])).collect();
            if exits.len() != 2 {
                continue;
            }
            for k in exits {
                let bound = best.as_ref().map_or(limit, |(l, _)| l.min(limit));
                if let Some(found) = self.walk(&plane, (start, k), (fb, q), bound) {
                    if best.as_ref().is_none_or(|(l, _)| found.0 < *l) {
                        best = Some(found);
                    }
                }
            }
        }
        best.map(|(_, path)| path)
    }

    /// The walk of [`DrapeSurface::cut`] from `plane.p` on face `start.0`, leaving it by its side
    /// `start.1`, to `end.1` on face `end.0` (or on any face that touches it): the path and its
    /// length, or `None` at a border, a non-manifold edge or past `limit` mm.
    fn walk(&self, plane: &Plane, start: (u32, usize), end: (u32, DVec3), limit: f64) -> Option<(f64, Vec<DVec3>)> {
        let (mut face, mut exit) = start;
        let (fb, q) = end;
        let here = self.faces[face as usize];
        let c = plane.crossing(self, here[exit], here[(exit + 1) % 3]);
        let mut path = vec![plane.p, c];
        let mut walked = plane.p.distance(c);
        // The plane cuts a face in one segment at most, so a walk that comes back to a face is
        // going round in circles (round a vertex that only touches the plane, making no
        // headway): it stops there.
        let mut visited = vec![face];
        loop {
            if walked > limit {
                return None;
            }
            let g = self.across[face as usize][exit];
            if g == NONE {
                return None;
            }
            let here = self.faces[face as usize];
            let (a, b) = (here[exit], here[(exit + 1) % 3]);
            if g == fb || self.touches(g, q) {
                walked += path.last().map_or(0.0, |l| l.distance(q));
                push_distinct(&mut path, q);
                return (walked <= limit).then_some((walked, path));
            }
            // Enter g over the side a–b; the cut leaves by the one other side that changes sign.
            let gv = self.faces[g as usize];
            let j = (0..3).find(|&j| {
                let (x, y) = (gv[j], gv[(j + 1) % 3]);
                (x == a && y == b) || (x == b && y == a)
            })?;
            let w = gv[(j + 2) % 3];
            let next = if plane.side(self, w) != plane.side(self, gv[j]) { (j + 2) % 3 } else { (j + 1) % 3 };
            let c = plane.crossing(self, gv[next], gv[(next + 1) % 3]);
            walked += path.last().map_or(0.0, |l| l.distance(c));
            push_distinct(&mut path, c);
            if visited.contains(&g) {
                return None;
            }
            visited.push(g);
            face = g;
            exit = next;
        }
    }

    /// Whether `p` lies on face `f` (to a millionth of the mean edge).
    fn touches(&self, f: u32, p: DVec3) -> bool {
        let [a, b, c] = self.corners(f);
        closest_on_triangle(p, a, b, c).distance_squared(p) <= (1e-6 * self.cells.cell()).powi(2)
    }
}

/// The cutting plane of one edge: through `p`, unit normal `m`.
struct Plane {
    p: DVec3,
    m: DVec3,
}

impl Plane {
    /// Signed distance of the surface's point `v`.
    fn distance(&self, surface: &DrapeSurface, v: u32) -> f64 {
        self.m.dot(surface.points[v as usize] - self.p)
    }

    /// Which side point `v` is on (on the plane counts as in front): every face sees the same.
    fn side(&self, surface: &DrapeSurface, v: u32) -> bool {
        self.distance(surface, v) >= 0.0
    }

    /// Where the plane crosses the side `a`–`b` (whose ends are on different sides).
    fn crossing(&self, surface: &DrapeSurface, a: u32, b: u32) -> DVec3 {
        let (pa, pb) = (surface.points[a as usize], surface.points[b as usize]);
        let (sa, sb) = (self.distance(surface, a), self.distance(surface, b));
        pa + (pb - pa) * (sa / (sa - sb))
    }
}

/// Appends `p` unless it repeats the last point.
fn push_distinct(path: &mut Vec<DVec3>, p: DVec3) {
    if path.last().is_none_or(|l| l.distance_squared(p) > 0.0) {
        path.push(p);
    }
}

/// How far a quad vertex may be moved onto the surface, as a share of its shortest edge (1: the
/// field's vertices over a narrow ridge such as igea's nose lie up to 0.95 of an edge inside it;
/// half an edge left 17 of igea's 2,478 vertices, and their 59 edges, chords).
pub const END_REACH: f64 = 1.0;

/// Each point's nearest surface point and face (see [`DrapeSurface::nearest`]), within
/// [`END_REACH`] of its shortest edge among `edges`, facing the way of its unit normal; `None`
/// for a point of no edge, without a normal, or with no surface in reach.
pub fn drape_ends(
    points: &[glam::Vec3],
    normals: &[DVec3],
    edges: &[[u32; 2]],
    surface: &DrapeSurface,
) -> Vec<Option<(u32, DVec3)>> {
    let mut reach = vec![f64::INFINITY; points.len()];
    for &[a, b] in edges {
        let l = points[a as usize].as_dvec3().distance(points[b as usize].as_dvec3());
        for v in [a, b] {
            reach[v as usize] = reach[v as usize].min(END_REACH * l);
        }
    }
    (0..points.len())
        .into_par_iter()
        .map(|v| {
            let r = reach[v];
            (r.is_finite() && normals[v] != DVec3::ZERO)
                .then(|| surface.nearest(points[v].as_dvec3(), normals[v], r))
                .flatten()
        })
        .collect()
}

/// Every edge `[a, b]` (ids into `points`, whose unit normals are `normals`) as a polyline on
/// `surface` from `a`'s nearest surface point to `b`'s ([`drape_ends`]), or `None` where it
/// stays a chord (see the module docs). The ends are shared: every edge at a vertex starts from
/// the same point.
pub fn drape_edges(
    points: &[glam::Vec3],
    normals: &[DVec3],
    edges: &[[u32; 2]],
    surface: &DrapeSurface,
) -> Vec<Option<Vec<DVec3>>> {
    let ends = drape_ends(points, normals, edges, surface);
    edges
        .par_iter()
        .map(|&[a, b]| {
            let (ea, eb) = (ends[a as usize]?, ends[b as usize]?);
            let n = (normals[a as usize] + normals[b as usize]).try_normalize()?;
            surface.cut(ea, eb, n)
        })
        .collect()
}

/// `line` with the points dropped that lie within `tolerance` of the straight run through their
/// neighbours (Douglas–Peucker): a draped edge over a flat stretch is one segment, not one per
/// triangle it crosses. The ends are kept.
pub fn merge_collinear(line: &[DVec2], tolerance: f64) -> Vec<DVec2> {
    if line.len() <= 2 {
        return line.to_vec();
    }
    let mut keep = vec![false; line.len()];
    keep[0] = true;
    keep[line.len() - 1] = true;
    let mut stack = vec![(0usize, line.len() - 1)];
    while let Some((i, j)) = stack.pop() {
        let (a, b) = (line[i], line[j]);
        let d = b - a;
        let l2 = d.length_squared();
        let mut far = (tolerance, None);
        for (k, &p) in line.iter().enumerate().take(j).skip(i + 1) {
            let dist = if l2 > 0.0 {
                let t = ((p - a).dot(d) / l2).clamp(0.0, 1.0);
                p.distance(a + d * t)
            } else {
                p.distance(a)
            };
            if dist > far.0 {
                far = (dist, Some(k));
            }
        }
        if let Some(k) = far.1 {
            keep[k] = true;
            stack.push((i, k));
            stack.push((k, j));
        }
    }
    line.iter().zip(keep).filter(|(_, k)| *k).map(|(p, _)| *p).collect()
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::mesh::QuadMesh;
    use glam::Vec3;
    use std::collections::HashMap;

    /// A UV sphere of radius `r` about the origin: `2n` meridians, `n` bands, wound outward.
    pub(crate) fn uv_sphere(r: f64, n: u32) -> Mesh {
        let mut points = vec![Vec3::new(0.0, r as f32, 0.0)];
        for i in 1..n {
            let lat = std::f64::consts::PI * i as f64 / n as f64;
            for j in 0..2 * n {
                let lon = std::f64::consts::PI * j as f64 / n as f64;
                let p = DVec3::new(lat.sin() * lon.sin(), lat.cos(), lat.sin() * lon.cos()) * r;
                points.push(p.as_vec3());
            }
        }
        points.push(Vec3::new(0.0, -r as f32, 0.0));
        let bottom = points.len() as u32 - 1;
        let ring = |i: u32, j: u32| 1 + (i - 1) * 2 * n + j % (2 * n);
        let mut faces = Vec::new();
        for j in 0..2 * n {
            faces.push([0, ring(1, j), ring(1, j + 1)]);
            faces.push([bottom, ring(n - 1, j + 1), ring(n - 1, j)]);
        }
        for i in 1..n - 1 {
            for j in 0..2 * n {
                faces.push([ring(i, j), ring(i + 1, j), ring(i + 1, j + 1)]);
                faces.push([ring(i, j), ring(i + 1, j + 1), ring(i, j + 1)]);
            }
        }
        let mesh = Mesh::new(points, faces);
        // Wound outward: every normal points away from the centre.
        assert!((0..mesh.faces.len()).all(|f| {
            let c = mesh.corners(f);
            mesh.normals[f].dot((c[0] + c[1] + c[2]) / 3.0) > 0.0
        }));
        mesh
    }

    /// The cube's faces cut into `n` × `n` quads each, pushed out onto the sphere of radius `r`,
    /// wound outward, points shared between the cube's faces.
    pub(crate) fn cube_sphere(r: f64, n: u32) -> QuadMesh {
        let mut ids: HashMap<[u32; 3], u32> = HashMap::new();
        let mut points = Vec::new();
        let mut id = |c: [u32; 3]| {
            *ids.entry(c).or_insert_with(|| {
                let p = DVec3::from_array(c.map(|x| 2.0 * x as f64 / n as f64 - 1.0));
                points.push((p.normalize() * r).as_vec3());
                points.len() as u32 - 1
            })
        };
        let mut quads = Vec::new();
        for axis in 0..3 {
            let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
            for side in [0, n] {
                for i in 0..n {
                    for j in 0..n {
                        let at = |a: u32, b: u32| {
                            let mut c = [0; 3];
                            c[axis] = side;
                            c[u] = a;
                            c[v] = b;
                            c
                        };
                        let mut q = [id(at(i, j)), id(at(i + 1, j)), id(at(i + 1, j + 1)), id(at(i, j + 1))];
                        if side == 0 {
                            q.reverse();
                        }
                        quads.push(q);
                    }
                }
            }
        }
        QuadMesh { points, quads }
    }

    /// The distance from `p` to the nearest face of `mesh`, by trying every face.
    fn distance_to_mesh(mesh: &Mesh, p: DVec3) -> f64 {
        (0..mesh.faces.len())
            .map(|f| {
                let [a, b, c] = mesh.corners(f).map(|v| v.as_dvec3());
                closest_on_triangle(p, a, b, c).distance(p)
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// The edges of a quad sphere over a finer triangle sphere (its chords run under the
    /// triangles) are all draped, from each quad vertex's nearest surface point, and every point
    /// of the polylines, and every segment's midpoint, lies on the triangles (so the segments
    /// lie in them) and in the plane of the edge and its mean normal.
    #[test]
    fn a_quad_sphere_drapes_onto_the_finer_triangle_sphere() {
        let r = 10.0;
        let sphere = uv_sphere(r, 24);
        let quads = cube_sphere(r, 3);
        let surface = DrapeSurface::new(&sphere);
        let normals: Vec<DVec3> = quads.points.iter().map(|p| p.as_dvec3().normalize()).collect();
        let mut edges: Vec<[u32; 2]> = Vec::new();
        for q in &quads.quads {
            for k in 0..4 {
                let (a, b) = (q[k], q[(k + 1) % 4]);
                if a < b {
                    edges.push([a, b]);
                }
            }
        }
        assert_eq!(edges.len(), 108);
        let lines = drape_edges(&quads.points, &normals, &edges, &surface);
        let mut crossings = 0;
        for (&[a, b], line) in edges.iter().zip(&lines) {
            let line = line.as_ref().unwrap_or_else(|| panic!("edge {a}-{b} was not draped"));
            let (pa, pb) = (quads.points[a as usize].as_dvec3(), quads.points[b as usize].as_dvec3());
            // The ends: near the quad vertices (the fine sphere's sag is under 0.03 r).
            assert!(line[0].distance(pa) < 0.03 * r && line[line.len() - 1].distance(pb) < 0.03 * r);
            let (p, q) = (line[0], line[line.len() - 1]);
            let plane = (q - p).cross(normals[a as usize] + normals[b as usize]).normalize();
            let mut check = line.clone();
            check.extend(line.windows(2).map(|w| (w[0] + w[1]) / 2.0));
            for x in check {
                let d = distance_to_mesh(&sphere, x);
                assert!(d < 1e-6 * r, "edge {a}-{b}: {x} is {d} off the triangles");
                assert!(plane.dot(x - p).abs() < 1e-6 * r, "edge {a}-{b}: {x} is off the edge's plane");
            }
            // Above the chord: the path bulges outward, as the sphere does.
            let mid = line.iter().map(|x| x.length()).fold(0.0, f64::max);
            assert!(mid > ((pa + pb) / 2.0).length() + 0.01 * r);
            crossings += line.len() - 2;
        }
        // Each edge crosses a few of the fine triangles (not a straight shortcut).
        assert!(crossings > 2 * edges.len(), "{crossings} crossings");
    }

    /// Where a roof's two planes meet, the edge across the ridge follows the ridge: its
    /// polyline goes through the ridge line and every point of it is on the roof.
    #[test]
    fn an_edge_across_a_crease_follows_the_crease() {
        let slope = 0.6;
        let roof = roof(slope);
        let surface = DrapeSurface::new(&roof);
        for y in [0.0, 0.3] {
            let points = vec![Vec3::new(-5.0, y, -3.0), Vec3::new(5.0, y, -3.0)];
            let normals = vec![DVec3::Z; 2];
            let line = drape_edges(&points, &normals, &[[0, 1]], &surface)[0].clone().expect("draped");
            assert!(line.iter().any(|p| p.distance(DVec3::new(0.0, y as f64, 0.0)) < 1e-9), "{line:?}");
            for p in &line {
                // (The roof's points are f32.)
                assert!((p.z + slope * p.x.abs()).abs() < 1e-6 && (p.y - y as f64).abs() < 1e-9, "{p} off the roof");
            }
            assert!(line[0].distance(points[0].as_dvec3()) < 1e-9);
            assert!(line[line.len() - 1].distance(points[1].as_dvec3()) < 1e-9);
        }
    }

    /// A roof over [−10, 10]² (1 mm triangles): `z = −slope·|x|`, the ridge along x = 0, wound
    /// toward +z.
    pub(crate) fn roof(slope: f64) -> Mesh {
        let mut mesh = crate::mesh::shapes::grid(20, 20, 1.0);
        for p in &mut mesh.points {
            let x = p.x as f64 - 10.0;
            *p = Vec3::new(x as f32, p.y - 10.0, (-slope * x.abs()) as f32);
        }
        mesh
    }

    /// A thin plate (two sheets 0.1 apart, facing away from each other): a point between them
    /// goes to the sheet its normal faces, not to the nearer one.
    #[test]
    fn an_end_goes_to_the_sheet_it_faces() {
        let square = |z: f32, up: bool| {
            let p = vec![
                Vec3::new(-1.0, -1.0, z),
                Vec3::new(1.0, -1.0, z),
                Vec3::new(1.0, 1.0, z),
                Vec3::new(-1.0, 1.0, z),
            ];
            let f = if up { vec![[0, 1, 2], [0, 2, 3]] } else { vec![[0, 2, 1], [0, 3, 2]] };
            (p, f)
        };
        let (mut points, mut faces) = square(0.1, true);
        let (bottom, bottom_faces) = square(0.0, false);
        points.extend(bottom);
        faces.extend(bottom_faces.into_iter().map(|f| f.map(|v| v + 4)));
        let surface = DrapeSurface::new(&Mesh::new(points, faces));
        let p = DVec3::new(0.2, 0.3, 0.04);
        let (_, up) = surface.nearest(p, DVec3::Z, 1.0).expect("the top sheet");
        assert!((up - DVec3::new(0.2, 0.3, 0.1)).length() < 1e-6, "{up}");
        let (_, down) = surface.nearest(p, -DVec3::Z, 1.0).expect("the bottom sheet");
        assert!((down - DVec3::new(0.2, 0.3, 0.0)).length() < 1e-6, "{down}");
        // Nothing within a reach shorter than the distance to the sheet it faces.
        assert!(surface.nearest(p, DVec3::Z, 0.05).is_none());
    }

    /// A flat square with a square hole: an edge across the hole cannot be walked (the cut meets
    /// the hole's border both ways) and stays a chord; one beside the hole is draped.
    #[test]
    fn an_edge_across_a_hole_stays_a_chord() {
        let n = 10;
        let mut points = Vec::new();
        for j in 0..=n {
            for i in 0..=n {
                points.push(Vec3::new(i as f32, j as f32, 0.0));
            }
        }
        let id = |i: u32, j: u32| j * (n + 1) + i;
        let mut faces = Vec::new();
        for j in 0..n {
            for i in 0..n {
                if (3..7).contains(&i) && (3..7).contains(&j) {
                    continue;
                }
                faces.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
                faces.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
            }
        }
        let surface = DrapeSurface::new(&Mesh::new(points, faces));
        let ends = vec![
            Vec3::new(1.5, 5.2, 0.0),
            Vec3::new(8.5, 5.2, 0.0),
            Vec3::new(1.5, 1.7, 0.0),
            Vec3::new(8.5, 1.7, 0.0),
        ];
        let lines = drape_edges(&ends, &[DVec3::Z; 4], &[[0, 1], [2, 3]], &surface);
        assert!(lines[0].is_none(), "{:?}", lines[0]);
        let beside = lines[1].as_ref().expect("draped beside the hole");
        assert!(beside.iter().all(|p| p.z == 0.0 && (p.y - 1.7).abs() < 1e-6));
        assert!(beside.len() > 2, "a point on every triangle side it crosses");
    }

    /// A cone's apex that only touches the cutting plane (every neighbour behind it): the walk
    /// from the apex goes round the apex's fan with no headway, and stops when it comes back to
    /// a face instead of going round for ever (the Buddha's run hung on such a vertex).
    #[test]
    fn a_walk_round_a_vertex_that_touches_the_plane_stops() {
        let mut points = vec![Vec3::ZERO];
        for k in 0..8 {
            let a = std::f32::consts::TAU * k as f32 / 8.0;
            points.push(Vec3::new(-1.0, a.cos(), a.sin()));
        }
        let mut faces: Vec<[u32; 3]> = (0..8).map(|k| [0, 1 + k, 1 + (k + 1) % 8]).collect();
        // The far end, on a square in the plane x = 0, out of the cone's reach.
        points.extend([
            Vec3::new(0.0, 5.0, -1.0),
            Vec3::new(0.0, 7.0, -1.0),
            Vec3::new(0.0, 7.0, 1.0),
            Vec3::new(0.0, 5.0, 1.0),
        ]);
        faces.extend([[9, 10, 11], [9, 11, 12]]);
        let surface = DrapeSurface::new(&Mesh::new(points, faces));
        let apex = (0, DVec3::ZERO);
        let far = (8, DVec3::new(0.0, 6.0, 0.0));
        assert!(surface.cut(apex, far, DVec3::Z).is_none());
    }

    /// Straight runs merge into one segment; a bend beyond the tolerance stays.
    #[test]
    fn straight_runs_merge() {
        let line: Vec<DVec2> =
            (0..=10).map(|i| DVec2::new(i as f64, if i == 7 { 0.05 } else { 0.001 * i as f64 })).collect();
        assert_eq!(merge_collinear(&line, 0.02), vec![line[0], line[6], line[7], line[8], line[10]]);
        assert_eq!(merge_collinear(&line, 0.1), vec![line[0], line[10]]);
    }
}
