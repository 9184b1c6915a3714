//! Simplification tests on meshes built here, checked against independent counts and geometry.

use super::*;
use crate::mesh::topology::analyze;
use glam::{DVec3, Vec3};
use std::collections::HashSet;

/// An icosphere of radius `r`: the icosahedron subdivided `level` times, projected onto the
/// sphere (20·4^level faces, closed, genus 0). `noise` pushes vertex `i` radially by a
/// deterministic pseudo-random fraction in ±noise.
pub(crate) fn icosphere(level: u32, r: f32, noise: f32) -> Mesh {
    let sphere = crate::mesh::shapes::icosphere(level, 1.0);
    let points = sphere
        .points
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let h = (i as u32).wrapping_mul(2_654_435_761) >> 8;
            let jitter = (h as f32 / (1u32 << 24) as f32) * 2.0 - 1.0;
            *p * (r * (1.0 + noise * jitter))
        })
        .collect();
    Mesh::new(points, sphere.faces)
}

/// A strip of quads between the rows y = 0 and y = 10 with columns at `xs` (all vertices on the
/// border; the interior column edges are interior edges).
fn strip(xs: &[f32]) -> Mesh {
    let mut points = Vec::new();
    for &x in xs {
        points.push(Vec3::new(x, 0.0, 0.0));
        points.push(Vec3::new(x, 10.0, 0.0));
    }
    let mut faces = Vec::new();
    for i in 0..xs.len() as u32 - 1 {
        let (b0, t0, b1, t1) = (2 * i, 2 * i + 1, 2 * i + 2, 2 * i + 3);
        faces.push([b0, b1, t1]);
        faces.push([b0, t1, t0]);
    }
    Mesh::new(points, faces)
}

/// A bumpy open `n × n` sheet over [0, 10]² (one border loop).
fn sheet(n: usize) -> Mesh {
    let mut points = Vec::new();
    for j in 0..=n {
        for i in 0..=n {
            let (x, y) = (10.0 * i as f32 / n as f32, 10.0 * j as f32 / n as f32);
            points.push(Vec3::new(x, y, 0.4 * (x * 0.9).sin() * (y * 0.6).cos()));
        }
    }
    let id = |i: usize, j: usize| (j * (n + 1) + i) as u32;
    let mut faces = Vec::new();
    for j in 0..n {
        for i in 0..n {
            faces.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
            faces.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
        }
    }
    Mesh::new(points, faces)
}

/// Distinct undirected edges, counted independently of the library's topology code.
fn edge_set(mesh: &Mesh) -> HashSet<(u32, u32)> {
    mesh.faces.iter().flat_map(|f| (0..3).map(move |k| (f[k].min(f[(k + 1) % 3]), f[k].max(f[(k + 1) % 3])))).collect()
}

fn euler_characteristic(mesh: &Mesh) -> i64 {
    let used: HashSet<u32> = mesh.faces.iter().flatten().copied().collect();
    used.len() as i64 - edge_set(mesh).len() as i64 + mesh.faces.len() as i64
}

fn short_edges(mesh: &Mesh, threshold: f64) -> usize {
    edge_set(mesh)
        .into_iter()
        .filter(|&(a, b)| (mesh.points[a as usize] - mesh.points[b as usize]).as_dvec3().length() < threshold)
        .count()
}

fn run(mesh: &Mesh, method: Method, goal: Goal) -> (Mesh, SimplifyReport) {
    simplify(mesh, &SimplifyOptions::new(method, goal)).expect("simplifies")
}

fn assert_clean(out: &Mesh, components_in: usize) {
    let t = analyze(out);
    assert_eq!(t.nonmanifold_edges, 0, "non-manifold edges");
    assert_eq!(t.duplicate_faces, 0, "duplicate faces");
    assert!(t.components <= components_in, "{} components from {components_in}", t.components);
    assert_eq!(count_degenerate(out, &DegenerateOptions::default()).total(), 0, "degenerate faces");
}

#[test]
fn strip_merges_the_shortest_edges_first_in_a_known_sequence() {
    // Column gaps 10, 1, 1.5, 10. With threshold 1.9 the two 1-long border edges go first (to
    // their midpoints x = 10.5, the error being flat along them); the 1.5 gap then measures
    // 12.5 - 10.5 = 2 and stays. Longest-first would have merged 11–12.5 first and then 10–11.75.
    let m = strip(&[0.0, 10.0, 11.0, 12.5, 22.5]);
    let (out, report) = run(&m, Method::Merge, Goal::EdgeThreshold(1.9));
    assert_eq!(report.collapses, 2);
    assert_eq!((out.faces.len(), out.points.len()), (6, 8));
    assert_eq!(report.refused_collapses, 0);
    let mut xs: Vec<(i32, i32)> = out.points.iter().map(|p| ((p.x * 100.0).round() as i32, p.y as i32)).collect();
    xs.sort_unstable();
    let want: Vec<(i32, i32)> =
        [0, 1050, 1250, 2250].iter().flat_map(|&x| [(x, 0), (x, 10)]).collect::<Vec<_>>().into_iter().collect();
    let mut want = want;
    want.sort_unstable();
    assert_eq!(xs, want);
    assert_clean(&out, 1);
}

#[test]
fn border_pinch_is_refused_across_a_thin_strip() {
    // A strip 0.5 high: the column edge at x = 10 is interior but both its ends are on the
    // border, so collapsing it would pinch the strip into two pieces meeting at a point.
    let mut m = strip(&[0.0, 10.0, 20.0]);
    for p in &mut m.points {
        p.y *= 0.05;
    }
    m.recompute_normals();
    let (out, report) = run(&m, Method::Merge, Goal::EdgeThreshold(1.0));
    assert!(report.refused_by.boundary >= 1, "{report:?}");
    let middle = out.points.iter().filter(|p| (p.x - 10.0).abs() < 1e-6).count();
    assert_eq!(middle, 2, "the middle column edge survived");
    assert_eq!(short_edges(&out, 1.0), report.refused_collapses);
    assert_clean(&out, 1);
}

#[test]
fn closed_icosphere_stays_closed_with_its_euler_characteristic() {
    let m = icosphere(4, 20.0, 0.02);
    assert_eq!(m.faces.len(), 5120);
    assert_eq!(euler_characteristic(&m), 2);
    for (method, goal) in [
        (Method::Merge, Goal::EdgeThreshold(4.0)),
        (Method::Merge, Goal::TargetFaces(300)),
        (Method::Qem, Goal::TargetFaces(300)),
        (Method::Qem, Goal::TargetFaces(MIN_TARGET_FACES)),
    ] {
        let (out, report) = run(&m, method, goal);
        assert!(out.faces.len() < m.faces.len());
        assert_eq!(euler_characteristic(&out), 2, "{method:?} {goal:?}");
        let t = analyze(&out);
        assert_eq!(t.boundary_edges, 0, "{method:?} {goal:?}: opened");
        assert_eq!(t.components, 1);
        assert_eq!(report.components_out, 1);
        assert_clean(&out, 1);
    }
}

#[test]
fn larger_threshold_never_leaves_more_faces() {
    let m = icosphere(4, 20.0, 0.05);
    let mut last = usize::MAX;
    for t in [0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 6.0, 9.0] {
        let (out, _) = run(&m, Method::Merge, Goal::EdgeThreshold(t));
        assert!(out.faces.len() <= last, "threshold {t}: {} faces after {last}", out.faces.len());
        last = out.faces.len();
    }
    assert!(last < 200);
}

#[test]
fn only_refused_edges_stay_shorter_than_the_threshold() {
    for (m, t) in [(icosphere(4, 20.0, 0.05), 3.0), (sheet(40), 0.9), (icosphere(3, 20.0, 0.0), 30.0)] {
        let components = analyze(&m).components;
        let (out, report) = run(&m, Method::Merge, Goal::EdgeThreshold(t));
        // Independent count of the short edges left, against the engine's refusal count.
        assert_eq!(short_edges(&out, t), report.refused_collapses, "threshold {t}");
        assert_eq!(report.refused_by.total(), report.refused_collapses);
        assert_clean(&out, components);
    }
    // A threshold above every edge of a sphere must still stop at a closed mesh: the guards
    // refuse the collapses that would flatten it, and those are exactly the short edges left.
    let (out, report) = run(&icosphere(3, 20.0, 0.0), Method::Merge, Goal::EdgeThreshold(1000.0));
    assert_eq!(report.refused_collapses, edge_set(&out).len());
    assert_eq!(euler_characteristic(&out), 2);
}

#[test]
fn target_counts_land_within_tolerance() {
    let m = icosphere(5, 20.0, 0.03);
    for n in [200, 1000, 5000] {
        let (out, report) = run(&m, Method::Merge, Goal::TargetFaces(n));
        let err = (out.faces.len() as f64 - n as f64).abs() / n as f64;
        assert!(err <= MERGE_TARGET_TOLERANCE, "merge to {n}: {} faces", out.faces.len());
        assert!(report.goal_met);
        let t = report.threshold_mm.expect("merge reports its threshold");
        assert!(t > 0.0 && t.is_finite());
        // The threshold found is honest: no edge below it is left unless refused.
        assert_eq!(short_edges(&out, t), report.refused_collapses);

        let (out, report) = run(&m, Method::Qem, Goal::TargetFaces(n));
        let err = (out.faces.len() as f64 - n as f64).abs() / n as f64;
        assert!(err <= QEM_TARGET_TOLERANCE, "qem to {n}: {} faces", out.faces.len());
        assert!(report.goal_met && report.threshold_mm.is_none());
        assert_clean(&out, 1);
    }
}

#[test]
fn qem_keeps_a_sphere_round() {
    // Every vertex of the result stays close to the sphere: within 2% of the radius at 500 faces.
    let m = icosphere(5, 20.0, 0.0);
    let (out, _) = run(&m, Method::Qem, Goal::TargetFaces(500));
    for p in &out.points {
        assert!((p.length() - 20.0).abs() < 0.4, "{p:?} is {} from the centre", p.length());
    }
    let h = hausdorff::hausdorff(&m, &out, &hausdorff::HausdorffOptions { samples: 5000, seed: 1 });
    assert!(h.hausdorff_mm < 1.0, "{h:?}");
}

#[test]
fn tetrahedron_cannot_collapse() {
    let m = Mesh::new(
        vec![Vec3::ZERO, Vec3::new(10.0, 0.0, 0.0), Vec3::new(0.0, 10.0, 0.0), Vec3::new(0.0, 0.0, 10.0)],
        vec![[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]],
    );
    let (out, report) = run(&m, Method::Merge, Goal::EdgeThreshold(100.0));
    assert_eq!(out.faces.len(), 4);
    assert_eq!(report.refused_collapses, 6);
    // Every edge passes the link condition (its two apexes are the only common neighbours)
    // and would turn the two faces off it into one face twice.
    assert_eq!(report.refused_by.duplicate, 6, "{:?}", report.refused_by);
    let (out, _) = run(&m, Method::Qem, Goal::TargetFaces(4));
    assert_eq!(out.faces.len(), 4);
}

#[test]
fn border_vertices_stay_on_the_border_and_keep_boundary_pins_them() {
    let m = sheet(30);
    let on_border =
        |p: &Vec3| p.x.abs() < 1e-4 || p.y.abs() < 1e-4 || (p.x - 10.0).abs() < 1e-4 || (p.y - 10.0).abs() < 1e-4;
    let border_in: HashSet<[u32; 3]> =
        m.points.iter().filter(|p| on_border(p)).map(|p| p.to_array().map(|c| (c + 0.0).to_bits())).collect();
    for method in [Method::Merge, Method::Qem] {
        let (out, _) = run(&m, method, Goal::TargetFaces(300));
        let t = analyze(&out);
        assert!(t.boundary_edges > 0);
        // Every vertex on an open edge of the result lies on the square's border, except where a
        // border edge cuts a corner of the square (its points then lie on that edge, near the
        // corner): border vertices move only along border edges.
        let near_corner = |p: &Vec3| {
            [(0.0, 0.0), (10.0, 0.0), (0.0, 10.0), (10.0, 10.0)]
                .iter()
                .any(|&(x, y)| (p.x - x).abs() + (p.y - y).abs() < 2.0)
        };
        let mut border_vertices = 0;
        for (a, b) in edge_set(&out) {
            let uses = out.faces.iter().filter(|f| f.contains(&a) && f.contains(&b)).count();
            if uses == 1 {
                for p in [out.points[a as usize], out.points[b as usize]] {
                    assert!(on_border(&p) || near_corner(&p), "{method:?}: {p:?} left the border");
                    border_vertices += 1;
                }
            }
        }
        assert!(border_vertices > 20);
        let options = SimplifyOptions { keep_boundary: true, ..SimplifyOptions::new(method, Goal::TargetFaces(300)) };
        let (out, _) = simplify(&m, &options).expect("simplifies");
        let border_out: HashSet<[u32; 3]> =
            out.points.iter().filter(|p| on_border(p)).map(|p| p.to_array().map(|c| (c + 0.0).to_bits())).collect();
        assert_eq!(border_out, border_in, "{method:?}: keep_boundary moved or removed a border vertex");
        assert_clean(&out, 1);
    }
}

#[test]
fn bad_goals_are_input_errors() {
    let m = icosphere(2, 20.0, 0.0);
    for goal in [
        Goal::EdgeThreshold(0.0),
        Goal::EdgeThreshold(-1.0),
        Goal::EdgeThreshold(f64::NAN),
        Goal::EdgeThreshold(f64::INFINITY),
        Goal::TargetFaces(3),
        Goal::TargetFaces(0),
    ] {
        let e = simplify(&m, &SimplifyOptions::new(Method::Merge, goal)).expect_err("refused");
        assert_eq!(e.exit_code(), 2, "{goal:?}: {e}");
        assert!(e.message.contains("--edge-threshold") || e.message.contains("--target-faces"), "{e}");
    }
    let e = simplify(&m, &SimplifyOptions::new(Method::Qem, Goal::EdgeThreshold(1.0))).expect_err("refused");
    assert!(e.message.contains("qem"), "{e}");
}

#[test]
fn target_at_or_above_the_input_is_a_no_op() {
    let m = icosphere(2, 20.0, 0.0);
    for n in [m.faces.len(), m.faces.len() + 1, 1_000_000] {
        let (out, report) = run(&m, Method::Qem, Goal::TargetFaces(n));
        assert!(report.no_op);
        assert_eq!(out.faces, m.faces);
        assert_eq!(report.faces_out, m.faces.len());
    }
}

#[test]
fn simplification_is_deterministic() {
    let m = icosphere(4, 20.0, 0.05);
    for method in [Method::Merge, Method::Qem] {
        let (a, _) = run(&m, method, Goal::TargetFaces(700));
        let (b, _) = run(&m, method, Goal::TargetFaces(700));
        assert_eq!(a, b);
    }
}

/// Options that force block rounds on a small mesh: blocks of `vertices` points, rounds down to
/// 600 faces.
fn blocked(method: Method, goal: Goal, vertices: usize) -> SimplifyOptions {
    SimplifyOptions {
        blocks: BlockOptions { min_faces: 0, vertices, stop_faces: 600 },
        ..SimplifyOptions::new(method, goal)
    }
}

#[test]
fn block_rounds_keep_a_closed_sphere_closed_and_hit_their_goals() {
    let m = icosphere(5, 20.0, 0.03);
    assert_eq!(m.faces.len(), 20_480);
    for (method, goal) in [
        (Method::Merge, Goal::EdgeThreshold(2.0)),
        (Method::Merge, Goal::TargetFaces(1000)),
        (Method::Qem, Goal::TargetFaces(1000)),
        (Method::Qem, Goal::TargetFaces(200)),
    ] {
        let (out, report) = simplify(&m, &blocked(method, goal, 400)).expect("simplifies");
        assert!(report.block_rounds >= 1, "{method:?} {goal:?}: no block round ran");
        assert_eq!(euler_characteristic(&out), 2, "{method:?} {goal:?}");
        assert_eq!(analyze(&out).boundary_edges, 0, "{method:?} {goal:?}: opened");
        assert_clean(&out, 1);
        match (method, goal) {
            (Method::Merge, Goal::EdgeThreshold(t)) => assert_eq!(short_edges(&out, t), report.refused_collapses),
            (_, Goal::TargetFaces(n)) => {
                let tol = if method == Method::Merge { MERGE_TARGET_TOLERANCE } else { QEM_TARGET_TOLERANCE };
                let err = (out.faces.len() as f64 - n as f64).abs() / n as f64;
                assert!(err <= tol, "{method:?} to {n}: {} faces", out.faces.len());
                if let Some(t) = report.threshold_mm {
                    assert_eq!(short_edges(&out, t), report.refused_collapses);
                }
            }
            _ => unreachable!(),
        }
        // Every collapse removes one point of the closed sphere.
        assert_eq!(report.collapses, report.vertices_in - report.vertices_out, "{method:?} {goal:?}");
    }
}

#[test]
fn block_rounds_keep_borders_and_pinned_borders() {
    let m = sheet(100);
    let on_border =
        |p: &Vec3| p.x.abs() < 1e-4 || p.y.abs() < 1e-4 || (p.x - 10.0).abs() < 1e-4 || (p.y - 10.0).abs() < 1e-4;
    let border_in: HashSet<[u32; 3]> =
        m.points.iter().filter(|p| on_border(p)).map(|p| p.to_array().map(|c| (c + 0.0).to_bits())).collect();
    for method in [Method::Merge, Method::Qem] {
        let options = SimplifyOptions { keep_boundary: true, ..blocked(method, Goal::TargetFaces(1500), 300) };
        let (out, report) = simplify(&m, &options).expect("simplifies");
        assert!(report.block_rounds >= 1);
        let border_out: HashSet<[u32; 3]> =
            out.points.iter().filter(|p| on_border(p)).map(|p| p.to_array().map(|c| (c + 0.0).to_bits())).collect();
        assert_eq!(border_out, border_in, "{method:?}: a block moved or removed a pinned border vertex");
        assert_clean(&out, 1);
        // Unpinned, border points may slide along the border but never leave it.
        let (out, _) = simplify(&m, &blocked(method, Goal::TargetFaces(1500), 300)).expect("simplifies");
        for (a, b) in edge_set(&out) {
            if out.faces.iter().filter(|f| f.contains(&a) && f.contains(&b)).count() == 1 {
                for p in [out.points[a as usize], out.points[b as usize]] {
                    let near_corner = [(0.0, 0.0), (10.0, 0.0), (0.0, 10.0), (10.0, 10.0)]
                        .iter()
                        .any(|&(x, y)| (p.x - x).abs() + (p.y - y).abs() < 2.0);
                    assert!(on_border(&p) || near_corner, "{method:?}: {p:?} left the border");
                }
            }
        }
        assert_clean(&out, 1);
    }
}

#[test]
fn block_rounds_keep_the_quality_of_the_single_engine() {
    let m = icosphere(5, 20.0, 0.0);
    let opts = hausdorff::HausdorffOptions { samples: 5000, seed: 1 };
    for method in [Method::Merge, Method::Qem] {
        let (single, r1) = run(&m, method, Goal::TargetFaces(800));
        let (blocks, r2) = simplify(&m, &blocked(method, Goal::TargetFaces(800), 400)).expect("simplifies");
        assert_eq!((r1.block_rounds, r2.block_rounds > 0), (0, true));
        let h1 = hausdorff::hausdorff(&m, &single, &opts).hausdorff_mm;
        let h2 = hausdorff::hausdorff(&m, &blocks, &opts).hausdorff_mm;
        assert!(h2 <= 1.5 * h1 + 0.05, "{method:?}: blocks {h2} mm against one engine {h1} mm");
        for p in &blocks.points {
            assert!((p.length() - 20.0).abs() < 0.6, "{method:?}: {p:?} is {} from the centre", p.length());
        }
    }
}

#[test]
fn block_rounds_are_deterministic() {
    let m = icosphere(5, 20.0, 0.05);
    for method in [Method::Merge, Method::Qem] {
        let (a, _) = simplify(&m, &blocked(method, Goal::TargetFaces(900), 256)).expect("simplifies");
        let (b, _) = simplify(&m, &blocked(method, Goal::TargetFaces(900), 256)).expect("simplifies");
        assert_eq!(a, b, "{method:?}");
    }
}

#[test]
fn normal_turn_guard_matches_the_angle_between_the_normals() {
    use glam::DVec3;
    // Against the angle computed with acos, for limits on both sides of 90°.
    let a = DVec3::new(0.0, 0.0, 2.0);
    for limit in [30.0f64, 60.0, 90.0, 120.0, 150.0, 180.0] {
        let min_cos = limit.to_radians().cos();
        for step in 0..=72 {
            let t = (step as f64 * 2.5).to_radians();
            let b = DVec3::new(t.sin(), 0.0, t.cos()) * 3.0;
            let angle = (a.dot(b) / (a.length() * b.length())).clamp(-1.0, 1.0).acos().to_degrees();
            if (angle - limit).abs() < 1e-6 {
                continue;
            }
            assert_eq!(
                super::collapse::turns_too_far_for_tests(a, b, min_cos),
                angle > limit,
                "{angle}° against {limit}°"
            );
        }
    }
}

#[test]
fn input_pieces_are_counted_as_the_topology_module_counts_them() {
    // Three spheres apart, an open sheet, and a fin glued onto an interior edge of the sheet
    // (that edge then has three faces): four pieces by edges, the fin being the sheet's.
    let mut m = icosphere(3, 5.0, 0.02);
    for (k, offset) in [Vec3::new(30.0, 0.0, 0.0), Vec3::new(0.0, 30.0, 0.0)].into_iter().enumerate() {
        let s = icosphere(3 + k as u32, 5.0, 0.02);
        let base = m.points.len() as u32;
        m.points.extend(s.points.iter().map(|p| *p + offset));
        m.faces.extend(s.faces.iter().map(|f| f.map(|v| v + base)));
    }
    let sheet = sheet(40);
    let base = m.points.len() as u32;
    m.points.extend(sheet.points.iter().map(|p| *p + Vec3::new(-30.0, 0.0, 0.0)));
    m.faces.extend(sheet.faces.iter().map(|f| f.map(|v| v + base)));
    let [_, a, b] = sheet.faces[0];
    let apex = m.points.len() as u32;
    m.points.push(m.points[(base + a) as usize] + Vec3::new(0.0, 0.0, 3.0));
    m.faces.push([base + a, base + b, apex]);
    m.normals.clear();
    let expected = analyze(&m);
    assert_eq!((expected.components, expected.nonmanifold_edges), (4, 1));
    for options in [
        SimplifyOptions::new(Method::Merge, Goal::TargetFaces(2000)),
        blocked(Method::Merge, Goal::TargetFaces(2000), 300),
        blocked(Method::Qem, Goal::TargetFaces(2000), 300),
    ] {
        let (out, report) = simplify(&m, &options).expect("simplifies");
        assert_eq!(report.components_in, expected.components, "{options:?}");
        assert!(report.components_out <= report.components_in);
        assert_eq!(analyze(&out).components, report.components_out);
    }
}

#[test]
fn prepare_flags_the_border_and_sums_each_points_planes() {
    use super::collapse::{prepare, FaceOrder, VERTEX_BOUNDARY};
    use super::quadric::Quadric;
    use glam::DVec3;
    use std::collections::HashMap;
    // An open sheet with a fin on an interior edge (three faces there), beside a closed sphere.
    let mut m = sheet(24);
    let [_, a, b] = m.faces[100];
    let apex = m.points.len() as u32;
    m.points.push(m.points[a as usize] + Vec3::new(0.0, 0.0, 2.0));
    m.faces.push([a, b, apex]);
    let s = icosphere(2, 3.0, 0.05);
    let base = m.points.len() as u32;
    m.points.extend(s.points.iter().map(|p| *p + Vec3::new(20.0, 0.0, 0.0)));
    m.faces.extend(s.faces.iter().map(|f| f.map(|v| v + base)));
    m.normals.clear();
    let weight = 10.0;
    for order in [FaceOrder::SmallestPoint, FaceOrder::Blocks(64)] {
        let (parts, _, _) = prepare(&m, weight, true, order);
        assert_eq!(parts.faces.len(), m.faces.len(), "{order:?}");
        // Independently: the faces of every edge, each face's plane, and every point's sum.
        let mut edges: HashMap<(u32, u32), Vec<usize>> = HashMap::new();
        for (fi, f) in parts.faces.iter().enumerate() {
            for k in 0..3 {
                let (u, v) = (f[k], f[(k + 1) % 3]);
                edges.entry((u.min(v), u.max(v))).or_default().push(fi);
            }
        }
        let cross = |fi: usize| {
            let [p0, p1, p2] = parts.faces[fi].map(|v| parts.pos[v as usize]);
            (p1 - p0).cross(p2 - p0)
        };
        let mut expected = vec![Quadric::default(); parts.pos.len()];
        for (fi, f) in parts.faces.iter().enumerate() {
            let c = cross(fi);
            let n = c.normalize();
            let q = Quadric::from_plane(n, -n.dot(parts.pos[f[0] as usize]), 0.5 * c.length());
            for &v in f {
                expected[v as usize].add(&q);
            }
        }
        let mut border = vec![false; parts.pos.len()];
        for (&(u, v), fs) in &edges {
            if fs.len() != 1 {
                continue;
            }
            for (p, q) in [(u, v), (v, u)] {
                border[p as usize] = true;
                let e: DVec3 = parts.pos[q as usize] - parts.pos[p as usize];
                let n = e.cross(cross(fs[0])).normalize();
                expected[p as usize].add(&Quadric::from_plane(
                    n,
                    -n.dot(parts.pos[p as usize]),
                    weight * e.length_squared(),
                ));
            }
        }
        // The sheet's border loop, and the fin's apex and foot (its two free edges).
        assert_eq!(border.iter().filter(|&&b| b).count(), 4 * 24 + 3, "{order:?}");
        for (v, (q, e)) in parts.quadrics.iter().zip(&expected).enumerate() {
            assert_eq!(parts.flags[v] & VERTEX_BOUNDARY != 0, border[v], "{order:?}: point {v}");
            for (x, y) in q.0.iter().zip(&e.0) {
                assert!((x - y).abs() <= 1e-9 * (1.0 + y.abs()), "{order:?}: point {v}: {q:?} against {e:?}");
            }
        }
    }
}

#[test]
fn shortest_edge_is_the_shortest_of_every_fan_whatever_its_orientation() {
    use super::collapse::{prepare, Engine, FaceOrder, Guards, Placement};
    use std::collections::HashMap;
    // A sphere with every seventh face turned over (its fans no longer agree in orientation),
    // beside an open sheet (border fans).
    let mut m = icosphere(3, 5.0, 0.1);
    for f in m.faces.iter_mut().step_by(7) {
        f.swap(1, 2);
    }
    let s = sheet(12);
    let base = m.points.len() as u32;
    m.points.extend(s.points.iter().map(|p| *p + Vec3::new(20.0, 0.0, 0.0)));
    m.faces.extend(s.faces.iter().map(|f| f.map(|v| v + base)));
    m.normals.clear();
    let (parts, origin, _) = prepare(&m, 10.0, true, FaceOrder::SmallestPoint);
    // The neighbours of every point, from the faces.
    let mut around: HashMap<u32, HashSet<u32>> = HashMap::new();
    for f in &parts.faces {
        for k in 0..3 {
            let (u, v) = (f[k], f[(k + 1) % 3]);
            around.entry(u).or_default().insert(v);
            around.entry(v).or_default().insert(u);
        }
    }
    let guards = Guards { keep_boundary: false, min_normal_cos: 0.0, degenerate: Default::default() };
    let mut engine = Engine::from_parts(parts, origin, guards, Placement::QuadricOnEdge);
    let mut nbrs = Vec::new();
    for v in 0..engine.vertex_slots() as u32 {
        let expected_set = &around[&v];
        engine.neighbours(v, &mut nbrs);
        assert_eq!(nbrs.len(), expected_set.len(), "point {v}: {nbrs:?}");
        assert_eq!(&nbrs.iter().copied().collect::<HashSet<u32>>(), expected_set, "point {v}");
        let expected = expected_set.iter().map(|&w| engine.edge_length(v, w)).fold(f64::INFINITY, f64::min);
        let (length2, partner) = engine.shortest_edge(v);
        assert_eq!(length2.sqrt(), expected, "point {v}");
        assert_eq!(engine.edge_length(v, partner), expected, "point {v}");
    }
}

/// What the reference reading of the guards says about one planned collapse.
#[derive(Debug)]
enum Reference {
    /// The edge does not exist (a stale plan).
    NoEdge,
    /// Allowed: the face slots after the collapse (dead ones `[u32::MAX; 3]`).
    Allowed(Vec<[u32; 3]>),
    /// Refused, for every reason that applies.
    Refused(Vec<super::collapse::Refusal>),
}

/// The guards of a collapse, read slowly and directly off the face list: `plan.remove` goes
/// into `plan.keep`, which moves to `plan.to`, on the mesh of `faces` (dead slots skipped) with
/// positions `pos` (relative to `origin`) and the border flags `border`. Every rule is checked
/// (not only the first that fails), each in the plainest form: sets of neighbours, counts of
/// faces per edge, normals compared through their angle, each changed face classified.
fn reference_collapse(
    pos: &[DVec3],
    faces: &[[u32; 3]],
    border: &[bool],
    origin: DVec3,
    plan: &super::collapse::Plan,
    guards: &super::collapse::Guards,
) -> Reference {
    use super::collapse::Refusal;
    use crate::mesh::repair::{classify, Verdict};
    const DEAD: u32 = u32::MAX;
    let (a, b) = (plan.remove, plan.keep);
    let live = |f: &[u32; 3]| f[0] != DEAD;
    let on_edge: Vec<usize> =
        (0..faces.len()).filter(|&i| live(&faces[i]) && faces[i].contains(&a) && faces[i].contains(&b)).collect();
    if on_edge.is_empty() {
        return Reference::NoEdge;
    }
    let mut why = Vec::new();
    if on_edge.len() > 2 {
        why.push(Refusal::Nonmanifold);
    }
    if on_edge.len() == 2 && border[a as usize] && border[b as usize] {
        why.push(Refusal::Boundary);
    }
    let neighbours = |v: u32| -> HashSet<u32> {
        faces.iter().filter(|f| live(f) && f.contains(&v)).flat_map(|f| f.iter().copied()).filter(|&w| w != v).collect()
    };
    let apexes: HashSet<u32> = on_edge.iter().flat_map(|&i| faces[i]).filter(|&w| w != a && w != b).collect();
    if neighbours(a).intersection(&neighbours(b)).any(|w| !apexes.contains(w)) {
        why.push(Refusal::Link);
    }
    // The faces after: the edge's faces gone, a replaced by b.
    let after: Vec<[u32; 3]> = faces
        .iter()
        .enumerate()
        .map(|(i, f)| if !live(f) || on_edge.contains(&i) { [DEAD; 3] } else { f.map(|v| if v == a { b } else { v }) })
        .collect();
    let around_b: Vec<&[u32; 3]> = after.iter().filter(|f| live(f) && f.contains(&b)).collect();
    for w in around_b.iter().flat_map(|f| f.iter().copied()).filter(|&w| w != b).collect::<HashSet<u32>>() {
        if around_b.iter().filter(|f| f.contains(&w)).count() > 2 {
            why.push(Refusal::Nonmanifold);
        }
    }
    let sorted = |f: &[u32; 3]| {
        let mut s = *f;
        s.sort_unstable();
        s
    };
    let all_after: Vec<[u32; 3]> = after.iter().filter(|f| live(f)).map(sorted).collect();
    for f in &around_b {
        if all_after.iter().filter(|g| **g == sorted(f)).count() > 1 {
            why.push(Refusal::Duplicate);
        }
    }
    // Every face whose geometry changes: a's off the edge, and b's when b moves.
    let moved = |v: u32| if v == a || v == b { plan.to } else { pos[v as usize] };
    for (i, f) in faces.iter().enumerate() {
        if !live(f) || on_edge.contains(&i) || !(f.contains(&a) || (f.contains(&b) && plan.to != pos[b as usize])) {
            continue;
        }
        let old = f.map(|v| pos[v as usize]);
        let new = f.map(moved);
        let n_old = (old[1] - old[0]).cross(old[2] - old[0]);
        let n_new = (new[1] - new[0]).cross(new[2] - new[0]);
        if n_old.dot(n_new) <= guards.min_normal_cos * n_old.length() * n_new.length() {
            why.push(Refusal::Flip);
        }
        let p = new.map(|q| (q + origin).as_vec3());
        if classify(p[0], p[1], p[2], &guards.degenerate) != Verdict::Good {
            why.push(Refusal::Degenerate);
        }
    }
    if why.is_empty() {
        Reference::Allowed(after)
    } else {
        Reference::Refused(why)
    }
}

#[test]
fn collapse_verdicts_match_a_slow_reference_on_random_meshes() {
    use super::collapse::{prepare, Engine, FaceOrder, Guards, Placement, Plan};
    use crate::mesh::repair::DegenerateOptions;
    // xorshift64*: a fixed seed per mesh, so a failure names a reproducible case.
    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> u64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
        }
        fn below(&mut self, n: usize) -> usize {
            (self.next() % n as u64) as usize
        }
        fn unit(&mut self) -> f64 {
            (self.next() >> 11) as f64 / (1u64 << 53) as f64
        }
    }
    let mut seen = [0usize; 4]; // no edge, allowed, refused, refused with another reason too
    let mut reasons = HashSet::new();
    for seed in 1..=12u64 {
        let mut rng = Rng(seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) | 1);
        // Small meshes of both kinds: a noisy closed sphere, a bumpy open sheet with its points
        // jittered (thin and tilted triangles), and both side by side.
        let mut m = match seed % 3 {
            0 => icosphere(2, 5.0, 0.15),
            1 => sheet(7),
            _ => {
                let mut m = icosphere(1, 3.0, 0.2);
                let s = sheet(5);
                let base = m.points.len() as u32;
                m.points.extend(s.points.iter().map(|p| *p + Vec3::new(12.0, 0.0, 0.0)));
                m.faces.extend(s.faces.iter().map(|f| f.map(|v| v + base)));
                m
            }
        };
        for p in &mut m.points {
            let j = Vec3::new(rng.unit() as f32 - 0.5, rng.unit() as f32 - 0.5, rng.unit() as f32 - 0.5);
            *p += j * 0.6;
        }
        m.recompute_normals();
        let (parts, origin, _) = prepare(&m, 10.0, true, FaceOrder::SmallestPoint);
        let degenerate = DegenerateOptions { min_angle_deg: 4.0 + 6.0 * rng.unit(), ..Default::default() };
        let min_normal_cos = [0.0, 0.3, 0.7][rng.below(3)];
        let guards = Guards { keep_boundary: seed % 4 == 0, min_normal_cos, degenerate };
        let mut engine = Engine::from_parts(parts, origin, guards, Placement::QuadricOptimal);
        for step in 0..400 {
            let (pos, faces, border) = engine.raw_for_tests();
            let live: Vec<[u32; 3]> = faces.iter().copied().filter(|f| f[0] != u32::MAX).collect();
            if live.len() < 8 {
                break;
            }
            // Mostly an edge of a live face; sometimes two unrelated live points (a stale plan).
            let f = live[rng.below(live.len())];
            let k = rng.below(3);
            let (u, v) = if rng.below(8) == 0 {
                let g = live[rng.below(live.len())];
                (f[k], g[rng.below(3)])
            } else {
                (f[k], f[(k + 1) % 3])
            };
            if u == v {
                continue;
            }
            let Ok((placed, _)) = engine.place(u, v) else { continue };
            // The engine's own placement, or a point pushed off it (to reach the flip and
            // degenerate guards more often).
            let plan = if rng.below(3) == 0 {
                let d = DVec3::new(rng.unit() - 0.5, rng.unit() - 0.5, rng.unit() - 0.5) * 4.0;
                Plan { to: ((placed.to + d + origin).as_vec3().as_dvec3()) - origin, ..placed }
            } else {
                placed
            };
            let expected = reference_collapse(&pos, &faces, &border, origin, &plan, &guards);
            let case =
                format!("seed {seed}, step {step}: collapse {} into {} at {:?}", plan.remove, plan.keep, plan.to);
            match (engine.check(&plan), expected) {
                (Ok(None), Reference::NoEdge) => seen[0] += 1,
                (Ok(Some(token)), Reference::Allowed(after)) => {
                    assert_eq!(token.plan().keep, plan.keep, "{case}");
                    let kept = engine.apply(token);
                    assert_eq!(kept, plan.keep, "{case}");
                    let (pos_now, faces_now, _) = engine.raw_for_tests();
                    assert_eq!(faces_now, after, "{case}: the faces after the collapse");
                    assert_eq!(pos_now[plan.keep as usize], plan.to, "{case}");
                    engine.validate().unwrap_or_else(|e| panic!("{case}: {e}"));
                    seen[1] += 1;
                }
                (Err(r), Reference::Refused(why)) => {
                    assert!(why.contains(&r), "{case}: the engine refused for {r:?}, the reference for {why:?}");
                    reasons.insert(format!("{r:?}"));
                    seen[2 + (why.len() > 1) as usize] += 1;
                }
                (got, expected) => panic!("{case}: the engine says {got:?}, the reference {expected:?}"),
            }
        }
    }
    // The cases reached every verdict and the common reasons, so the comparison said something.
    assert!(seen.iter().take(3).all(|&c| c > 20), "verdicts seen: {seen:?}");
    for r in ["Link", "Flip", "Degenerate", "Boundary"] {
        assert!(reasons.contains(r), "no collapse was refused for {r}: {reasons:?} ({seen:?})");
    }
}
