//! Quad conversion on surfaces whose answer is known by construction.

use super::*;
use std::collections::HashMap;
use std::f64::consts::{PI, TAU};

/// Welds generated positions (exact up to 1e-6 mm) into an indexed mesh.
struct Builder {
    points: Vec<Vec3>,
    ids: HashMap<[i64; 3], u32>,
    faces: Vec<[u32; 3]>,
}

impl Builder {
    fn new() -> Self {
        Self { points: Vec::new(), ids: HashMap::new(), faces: Vec::new() }
    }
    fn point(&mut self, p: DVec3) -> u32 {
        let key = [(p.x * 1e6).round() as i64, (p.y * 1e6).round() as i64, (p.z * 1e6).round() as i64];
        *self.ids.entry(key).or_insert_with(|| {
            self.points.push(p.as_vec3());
            (self.points.len() - 1) as u32
        })
    }
    /// A planar quad `a b c d` (counter-clockwise seen from outside) as two triangles.
    fn quad(&mut self, a: DVec3, b: DVec3, c: DVec3, d: DVec3) {
        let [a, b, c, d] = [a, b, c, d].map(|p| self.point(p));
        self.faces.push([a, b, c]);
        self.faces.push([a, c, d]);
    }
    fn mesh(self) -> Mesh {
        Mesh::new(self.points, self.faces)
    }
}

/// A closed box `[lo, hi]` with each side cut into `n × n` squares, outward winding.
pub(crate) fn box_mesh(lo: DVec3, hi: DVec3, n: usize) -> Mesh {
    let mut b = Builder::new();
    add_box(&mut b, lo, hi, n);
    b.mesh()
}

fn add_box(b: &mut Builder, lo: DVec3, hi: DVec3, n: usize) {
    let size = hi - lo;
    for axis in 0..3 {
        for side in [0.0, 1.0] {
            // (u, v, normal) right-handed for the +side face, flipped for the −side face.
            let (ua, va) = ((axis + 1) % 3, (axis + 2) % 3);
            let (ua, va) = if side == 1.0 { (ua, va) } else { (va, ua) };
            for s in 0..n {
                for t in 0..n {
                    let at = |s: usize, t: usize| {
                        let mut p = lo;
                        p[axis] += side * size[axis];
                        p[ua] += size[ua] * s as f64 / n as f64;
                        p[va] += size[va] * t as f64 / n as f64;
                        p
                    };
                    b.quad(at(s, t), at(s + 1, t), at(s + 1, t + 1), at(s, t + 1));
                }
            }
        }
    }
}

/// An open tube of radius `r` around the z axis, `z` in `[0, h]`, `k` segments around, `l` along.
fn tube(r: f64, h: f64, k: usize, l: usize) -> Mesh {
    let mut b = Builder::new();
    let at = |i: usize, j: usize| {
        let a = TAU * (i % k) as f64 / k as f64;
        DVec3::new(r * a.cos(), r * a.sin(), h * j as f64 / l as f64)
    };
    for j in 0..l {
        for i in 0..k {
            b.quad(at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1));
        }
    }
    b.mesh()
}

/// A UV sphere of radius `r` around `c`: `k` segments around, `l` bands pole to pole.
fn uv_sphere(c: DVec3, r: f64, k: usize, l: usize) -> Mesh {
    let mut b = Builder::new();
    let at = |i: usize, j: usize| {
        let lon = TAU * (i % k) as f64 / k as f64;
        let lat = -PI / 2.0 + PI * j as f64 / l as f64;
        c + r * DVec3::new(lat.cos() * lon.cos(), lat.cos() * lon.sin(), lat.sin())
    };
    for j in 0..l {
        for i in 0..k {
            let (p00, p10, p11, p01) = (at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1));
            let [a, bb, cc, d] = [p00, p10, p11, p01].map(|p| b.point(p));
            // the band at each pole is a fan of triangles (its pole-side corners coincide)
            if j > 0 {
                b.faces.push([a, bb, cc]);
            }
            if j + 1 < l {
                b.faces.push([a, cc, d]);
            }
        }
    }
    b.mesh()
}

/// A flat plate `[0, w] × [0, w]` at z = 0 of 1 mm squares, without the squares whose centre lies
/// in one of `holes` (`[x0, x1, y0, y1]`), winding facing +z.
fn plate_with_holes(w: usize, holes: &[[f64; 4]]) -> Mesh {
    let mut b = Builder::new();
    for y in 0..w {
        for x in 0..w {
            let (cx, cy) = (x as f64 + 0.5, y as f64 + 0.5);
            if holes.iter().any(|h| cx > h[0] && cx < h[1] && cy > h[2] && cy < h[3]) {
                continue;
            }
            let p = |x: usize, y: usize| DVec3::new(x as f64, y as f64, 0.0);
            b.quad(p(x, y), p(x + 1, y), p(x + 1, y + 1), p(x, y + 1));
        }
    }
    b.mesh()
}

fn options(wrap: WrapKind, grid: GridChoice) -> QuadOptions {
    QuadOptions { wrap, grid, ..QuadOptions::default() }
}

/// Normal of a quad from its diagonals (right-hand rule over its corner order).
fn quad_normal(m: &QuadMesh, q: &[u32; 4]) -> DVec3 {
    let p = q.map(|v| m.points[v as usize].as_dvec3());
    (p[2] - p[0]).cross(p[3] - p[1])
}

#[test]
fn cylinder_grid_gives_every_cell_a_quad_with_nodes_on_the_radius() {
    let (r, h, k) = (10.0, 40.0, 240);
    let mesh = tube(r, h, k, 40);
    let result = quadrangulate(&mesh, &options(WrapKind::Cylinder, GridChoice::Cells { u: 24, v: 10 })).unwrap();
    let (q, rep) = (&result.mesh, &result.report);
    assert_eq!(q.quads.len(), 24 * 10);
    assert_eq!(q.points.len(), 24 * 11, "periodic around: 24 columns of 11 nodes");
    assert_eq!((rep.quads, rep.cells, rep.cells_hit, rep.coverage), (240, 240, 240, 1.0));
    assert!((DVec3::from_array(rep.axis).abs() - DVec3::Z).length() < 1e-6, "axis {:?}", rep.axis);
    // A polygonal tube lies between the inscribed and the circumscribed radius.
    let inner = r * (PI / k as f64).cos();
    for p in &q.points {
        let rho = (p.x as f64).hypot(p.y as f64);
        assert!(rho >= inner - 1e-4 && rho <= r + 1e-4, "node at radius {rho}");
        assert!(p.z >= 0.0 && p.z <= h as f32);
    }
    let zs: Vec<f32> = q.points.iter().map(|p| p.z).collect();
    assert!(zs.iter().cloned().fold(f32::INFINITY, f32::min) < 0.1);
    assert!(zs.iter().cloned().fold(0.0, f32::max) > 39.9);
    // Every quad faces outward and is a near-rectangle.
    for quad in &q.quads {
        let p0 = q.points[quad[0] as usize].as_dvec3();
        let radial = DVec3::new(p0.x, p0.y, 0.0);
        assert!(quad_normal(q, quad).dot(radial) > 0.0);
    }
    assert_eq!(rep.regular_fraction, 1.0);
    // 2πr/24 = 2.618 around vs 40·0.998/10 = 3.992 along.
    assert!(rep.max_aspect > 1.4 && rep.max_aspect < 1.6, "aspect {}", rep.max_aspect);
}

#[test]
fn sphere_nodes_lie_on_the_sphere() {
    let (c, r) = (DVec3::new(3.0, -2.0, 5.0), 20.0);
    let mesh = uv_sphere(c, r, 96, 48);
    let result = quadrangulate(&mesh, &options(WrapKind::Sphere, GridChoice::Cells { u: 32, v: 16 })).unwrap();
    let q = &result.mesh;
    assert_eq!(q.quads.len(), 32 * 16);
    assert_eq!(q.points.len(), 32 * 17);
    // Lower bound: no point of a triangle is nearer the centre than the triangle's plane.
    let inner = (0..mesh.faces.len())
        .map(|i| {
            let a = mesh.corners(i)[0].as_dvec3();
            (a - c).dot(mesh.normals[i].as_dvec3()).abs()
        })
        .fold(f64::INFINITY, f64::min);
    assert!(inner > r * 0.99, "test mesh too coarse: {inner}");
    for p in &q.points {
        let d = (p.as_dvec3() - c).length();
        assert!(d >= inner - 1e-4 && d <= r + 1e-4, "node at distance {d}");
    }
    for quad in &q.quads {
        let p0 = q.points[quad[0] as usize].as_dvec3();
        assert!(quad_normal(q, quad).dot(p0 - c) > 0.0, "sphere quads face outward");
    }
}

/// The plane wrap's automatic view direction reads the faces' winding, not `Mesh::normals`: a
/// mesh whose public `normals` field was left empty (as a caller building a `Mesh` by hand may)
/// gives the same quads as the same mesh with its normals, instead of indexing past the end.
#[test]
fn plane_wrap_needs_no_stored_normals() {
    let mesh = plate_with_holes(40, &[]);
    let mut bare = mesh.clone();
    bare.normals.clear();
    let o = options(WrapKind::Plane, GridChoice::Cells { u: 8, v: 8 });
    let with = quadrangulate(&mesh, &o).unwrap();
    let without = quadrangulate(&bare, &o).unwrap();
    assert_eq!(with.mesh, without.mesh);
    assert_eq!(without.mesh.quads.len(), 64);
    for quad in &without.mesh.quads {
        assert!(quad_normal(&without.mesh, quad).z > 0.0, "seen from the side the winding faces (+z)");
    }
}

#[test]
fn cells_over_a_hole_are_exactly_the_empty_ones() {
    // 100 × 100 mm plate, 10 × 10 grid: nodes within 0.1 mm of multiples of 10 mm. Hole A covers
    // only node (50, 50); hole B (a second one) covers nodes (20, 80) and (30, 80).
    let holes = [[42.0, 58.0, 42.0, 58.0], [12.0, 38.0, 72.0, 88.0]];
    let mesh = plate_with_holes(100, &holes);
    let o = QuadOptions {
        axis: AxisChoice::Given(DVec3::NEG_Z),
        ..options(WrapKind::Plane, GridChoice::Cells { u: 10, v: 10 })
    };
    let result = quadrangulate(&mesh, &o).unwrap();
    let q = &result.mesh;
    let hole_nodes = [(5, 5), (2, 8), (3, 8)];
    let mut expected = std::collections::BTreeSet::new();
    for a in 0..10 {
        for b in 0..10 {
            let corners = [(a, b), (a + 1, b), (a + 1, b + 1), (a, b + 1)];
            if !corners.iter().any(|c| hole_nodes.contains(c)) {
                expected.insert((a, b));
            }
        }
    }
    assert_eq!(expected.len(), 100 - 4 - 6);
    let got: std::collections::BTreeSet<(i32, i32)> = q
        .quads
        .iter()
        .map(|quad| {
            let m = quad.iter().map(|&v| q.points[v as usize]).sum::<Vec3>() / 4.0;
            ((m.x / 10.0).floor() as i32, (m.y / 10.0).floor() as i32)
        })
        .collect();
    assert_eq!(got.len(), q.quads.len(), "one quad per cell");
    assert_eq!(got, expected);
    assert_eq!(result.report.coverage, 1.0, "cells whose four rays hit are all kept");
    for quad in &q.quads {
        assert!(quad_normal(q, quad).z > 0.0, "plane quads face the viewer (+z when looking along -z)");
    }
}

#[test]
fn a_hole_in_a_tube_stays_a_hole() {
    let mut mesh = tube(10.0, 40.0, 120, 40);
    // cut a window: angles 60°..120°, z 12..28
    let keep: Vec<[u32; 3]> = (0..mesh.faces.len())
        .filter(|&i| {
            let m = mesh.corners(i).iter().sum::<Vec3>() / 3.0;
            let ang = (m.y as f64).atan2(m.x as f64).to_degrees();
            !(ang > 60.0 && ang < 120.0 && m.z > 12.0 && m.z < 28.0)
        })
        .map(|i| mesh.faces[i])
        .collect();
    mesh = Mesh::new(mesh.points, keep);
    let o = QuadOptions {
        axis: AxisChoice::Given(DVec3::Z),
        ..options(WrapKind::Cylinder, GridChoice::Cells { u: 36, v: 20 })
    };
    let result = quadrangulate(&mesh, &o).unwrap();
    let (q, rep) = (&result.mesh, &result.report);
    assert!(rep.cells_hit < rep.cells && rep.quads == rep.cells_hit, "{rep:?}");
    // The 60° window spans 6 grid columns and 8 rows: at least 5 × 7 node rays fall through it,
    // emptying at least 6 × 8 cells. Rays through the far side never count (they stop at the axis).
    assert!(rep.cells - rep.quads >= 48, "{rep:?}");
    for quad in &q.quads {
        let m = quad.iter().map(|&v| q.points[v as usize]).sum::<Vec3>() / 4.0;
        let ang = (m.y as f64).atan2(m.x as f64).to_degrees();
        assert!(!(ang > 61.0 && ang < 119.0 && m.z > 13.0 && m.z < 27.0), "quad spans the hole at {m}");
        for &v in quad {
            assert!((q.points[v as usize].as_dvec3().truncate().length() - 10.0).abs() < 0.05);
        }
    }
}

#[test]
fn two_separate_boxes_are_not_bridged() {
    let mut b = Builder::new();
    add_box(&mut b, DVec3::ZERO, DVec3::splat(10.0), 4);
    add_box(&mut b, DVec3::new(11.0, 0.0, 0.0), DVec3::new(21.0, 10.0, 10.0), 4);
    let mesh = b.mesh();
    // Axis x, 7 rows over 21 mm: rows at x ≈ 0.02, 3.02, 6.01, 9.00 | 12.00, ... — the cells of the
    // band between x = 9.00 and 12.00 have all four rays on the boxes, edges as long as any other
    // (so only the connectivity test can reject them).
    let o = QuadOptions {
        axis: AxisChoice::Given(DVec3::X),
        ..options(WrapKind::Cylinder, GridChoice::Cells { u: 16, v: 7 })
    };
    let result = quadrangulate(&mesh, &o).unwrap();
    let rep = &result.report;
    assert_eq!((rep.cells, rep.cells_hit), (112, 112));
    assert_eq!((rep.quads, rep.rejected_disconnected, rep.rejected_long_edge), (96, 16, 0), "{rep:?}");
    assert_no_bridge(&result.mesh, 10.5);
    // The automatic axis finds the same direction; whatever grid, nothing spans the gap.
    for grid in [GridChoice::Cells { u: 20, v: 9 }, GridChoice::TargetQuads(300), GridChoice::Auto] {
        let result = quadrangulate(&mesh, &options(WrapKind::Cylinder, grid)).unwrap();
        assert!((DVec3::from_array(result.report.axis) - DVec3::X).length() < 1e-6);
        assert_no_bridge(&result.mesh, 10.5);
        assert!(result.mesh.quads.len() > 50);
    }
}

/// A stepped tube around z: radius 10 for z in [0, 21], a flat annular shoulder at z = 21, and
/// radius 3 for z in [21, 40] (open at both ends); `k` segments around.
fn stepped_tube(k: usize) -> Mesh {
    let mut b = Builder::new();
    // The profile (r, z) from bottom to top, 1 mm apart on the tubes, the shoulder in 7 rings.
    let mut profile: Vec<(f64, f64)> = (0..=21).map(|j| (10.0, j as f64)).collect();
    profile.extend((1..=7).map(|j| (10.0 - j as f64, 21.0)));
    profile.extend((1..=19).map(|j| (3.0, 21.0 + j as f64)));
    let at = |i: usize, (r, z): (f64, f64)| {
        let a = TAU * (i % k) as f64 / k as f64;
        DVec3::new(r * a.cos(), r * a.sin(), z)
    };
    for w in profile.windows(2) {
        for i in 0..k {
            b.quad(at(i, w[0]), at(i + 1, w[0]), at(i + 1, w[1]), at(i, w[1]));
        }
    }
    b.mesh()
}

#[test]
fn a_step_seen_edge_on_is_kept_and_a_gap_is_not() {
    // Rows 2 mm apart (z = 0.04 + 1.996 j: rows 10 and 11 at z = 20.0 and 22.0, either side of
    // the shoulder): the V edge over the shoulder runs from r = 10 to r = 3, 7.3 mm or 3.6 × the
    // spacing: a long edge on one continuous surface (the shoulder joins its ends).
    let mesh = stepped_tube(72);
    let grid = GridChoice::Cells { u: 36, v: 20 };
    let o = QuadOptions { axis: AxisChoice::Given(DVec3::Z), ..options(WrapKind::Cylinder, grid) };
    let with_steps = quadrangulate(&mesh, &o).unwrap().report;
    assert_eq!(with_steps.cells_hit, with_steps.cells, "{with_steps:?}");
    assert_eq!(with_steps.quads, with_steps.cells, "every cell is a quad: {with_steps:?}");
    // Without the step rule the row over the shoulder (36 cells) is rejected as long.
    let strict = QuadOptions { max_step_factor: 3.0, ..o.clone() };
    let without = quadrangulate(&mesh, &strict).unwrap().report;
    assert_eq!((without.quads, without.rejected_long_edge), (with_steps.quads - 36, 36), "{without:?}");
    // The same two tubes without the shoulder (two separate parts meeting nowhere): the same
    // depth step, but nothing joins its ends, so the row stays empty.
    let mut apart = Builder::new();
    for (r, z0, h) in [(10.0, 0.0, 21), (3.0, 21.0, 19)] {
        let t = tube(r, f64::from(h), 72, h as usize);
        for f in &t.faces {
            let ids = f.map(|v| apart.point(t.points[v as usize].as_dvec3() + DVec3::new(0.0, 0.0, z0)));
            apart.faces.push(ids);
        }
    }
    let report = quadrangulate(&apart.mesh(), &o).unwrap().report;
    assert_eq!(report.cells_hit, report.cells, "{report:?}");
    assert_eq!((report.quads, report.rejected_long_edge), (report.cells - 36, 36), "not bridged: {report:?}");
}

fn assert_no_bridge(q: &QuadMesh, gap_x: f32) {
    for quad in &q.quads {
        let left = quad.iter().filter(|&&v| q.points[v as usize].x < gap_x).count();
        assert!(left == 0 || left == 4, "quad {quad:?} bridges the gap");
    }
}

#[test]
fn target_quads_lands_within_twenty_percent_with_square_cells() {
    // (A short wide ring's principal axis is a diameter, so its axis is given.)
    let shapes: [(Mesh, WrapKind, AxisChoice); 4] = [
        (tube(10.0, 40.0, 120, 40), WrapKind::Cylinder, AxisChoice::Auto),
        (tube(30.0, 15.0, 240, 10), WrapKind::Cylinder, AxisChoice::Given(DVec3::Z)),
        (uv_sphere(DVec3::ZERO, 20.0, 64, 32), WrapKind::Sphere, AxisChoice::Auto),
        (box_mesh(DVec3::ZERO, DVec3::new(10.0, 20.0, 50.0), 8), WrapKind::Cylinder, AxisChoice::Auto),
    ];
    for (mesh, wrap, axis) in &shapes {
        for n in [200u32, 1000, 5000] {
            let o = QuadOptions { axis: *axis, ..options(*wrap, GridChoice::TargetQuads(n)) };
            let result = quadrangulate(mesh, &o).unwrap();
            let q = result.report.quads as f64;
            assert!((q - n as f64).abs() <= 0.2 * n as f64, "{wrap:?} target {n}: {q} quads");
            if *wrap == WrapKind::Cylinder {
                // sides along U (0→1) and along V (1→2) have about the same mean length
                let (mut su, mut sv) = (0.0, 0.0);
                for quad in &result.mesh.quads {
                    let p = quad.map(|v| result.mesh.points[v as usize]);
                    su += p[0].distance(p[1]) as f64;
                    sv += p[1].distance(p[2]) as f64;
                }
                assert!((su / sv - 1.0).abs() < 0.25, "{wrap:?} target {n}: U/V side ratio {}", su / sv);
            }
        }
    }
}

#[test]
fn auto_grid_is_a_quarter_of_the_faces() {
    let mesh = tube(10.0, 40.0, 100, 40); // 8000 faces → ~2000 quads
    let result = quadrangulate(&mesh, &QuadOptions::default()).unwrap();
    assert!((result.report.quads as f64 - 2000.0).abs() <= 400.0, "{:?}", result.report);
}

#[test]
fn output_is_deterministic() {
    let mesh = box_mesh(DVec3::ZERO, DVec3::new(10.0, 20.0, 50.0), 6);
    let a = quadrangulate(&mesh, &options(WrapKind::Cylinder, GridChoice::TargetQuads(700))).unwrap();
    let b = quadrangulate(&mesh, &options(WrapKind::Cylinder, GridChoice::TargetQuads(700))).unwrap();
    assert_eq!(a.mesh, b.mesh);
}

#[test]
fn bad_input_is_refused_with_a_clear_message() {
    let msg = |m: &Mesh, o: &QuadOptions| quadrangulate(m, o).unwrap_err();
    let empty = Mesh::default();
    let e = msg(&empty, &QuadOptions::default());
    assert_eq!(e.exit_code(), 2);
    assert!(e.message.contains("no triangles"), "{}", e.message);
    let point = Mesh::new(vec![Vec3::splat(1.0); 3], vec![[0, 1, 2]]);
    assert!(msg(&point, &QuadOptions::default()).message.contains("zero area"));
    let line = Mesh::new(vec![Vec3::ZERO, Vec3::X, Vec3::X * 2.0], vec![[0, 1, 2]]);
    assert!(msg(&line, &QuadOptions::default()).message.contains("zero area"));
    let plate = plate_with_holes(20, &[]);
    let e = msg(&plate, &QuadOptions::default());
    assert!(e.message.contains("flat") && e.message.contains("--wrap plane"), "{}", e.message);
    assert!(msg(&plate, &options(WrapKind::Sphere, GridChoice::Auto)).message.contains("flat"));
    // ...which the plane wrap handles: an exact grid of quads
    let ok = quadrangulate(&plate, &options(WrapKind::Plane, GridChoice::Cells { u: 4, v: 5 })).unwrap();
    assert_eq!(ok.mesh.quads.len(), 20);
    // ...but not seen edge-on
    let edge_on = QuadOptions { axis: AxisChoice::Given(DVec3::X), ..options(WrapKind::Plane, GridChoice::Auto) };
    assert!(msg(&plate, &edge_on).message.contains("line or a point"));
    let cube = box_mesh(DVec3::ZERO, DVec3::ONE * 10.0, 2);
    let e = msg(&cube, &options(WrapKind::Cylinder, GridChoice::Cells { u: 0, v: 5 }));
    assert!(e.message.contains("0x5"), "{}", e.message);
    assert!(msg(&cube, &options(WrapKind::Cylinder, GridChoice::Cells { u: 2, v: 5 })).message.contains("at least 3"));
    assert!(msg(&cube, &options(WrapKind::Cylinder, GridChoice::TargetQuads(0))).message.contains("--target-quads"));
    assert!(msg(&cube, &options(WrapKind::Plane, GridChoice::Cells { u: 30_000, v: 5 })).message.contains("too large"));
    let zero_axis = QuadOptions { axis: AxisChoice::Given(DVec3::ZERO), ..QuadOptions::default() };
    assert!(msg(&cube, &zero_axis).message.contains("--axis"));
    let nan_axis = QuadOptions { axis: AxisChoice::Given(DVec3::new(f64::NAN, 1.0, 0.0)), ..QuadOptions::default() };
    assert!(msg(&cube, &nan_axis).message.contains("--axis"));
}

#[test]
fn quality_metrics_match_hand_computed_quads() {
    // a 2 × 1 rectangle and a rhombus with 30°/150° corners
    let s = (PI / 6.0).sin() as f32;
    let c = (PI / 6.0).cos() as f32;
    let m = QuadMesh {
        points: vec![
            Vec3::ZERO,
            Vec3::new(2.0, 0.0, 0.0),
            Vec3::new(2.0, 1.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0),
            Vec3::new(10.0, 0.0, 0.0),
            Vec3::new(11.0, 0.0, 0.0),
            Vec3::new(11.0 + c, s, 0.0),
            Vec3::new(10.0 + c, s, 0.0),
        ],
        quads: vec![[0, 1, 2, 3], [4, 5, 6, 7]],
    };
    let (regular, aspect) = quad_quality(&m);
    assert_eq!(regular, 0.5);
    assert!((aspect - 2.0).abs() < 1e-6);
}
