//! Issue 23's tests of the field method on generated meshes: a cylinder gives rings and axis
//! lines without singularities, a sphere's valence deficits sum to 8 with at most 12 singular
//! vertices, a torus's deficits sum to 0, a flat square gives its grid, and a seed fixes the
//! result.

use edgelit::mesh::quad::field::{field_quads, valence_stats, Align, Density, FieldOptions, FieldResult};
use edgelit::mesh::shapes::{grid, icosphere, torus};
use edgelit::mesh::Mesh;
use glam::{DVec3, Vec3};

/// An open tube around the z axis: `nu` segments around, `nv` along, radius `r`, height `h`.
fn cylinder(nu: u32, nv: u32, r: f32, h: f32) -> Mesh {
    use std::f32::consts::TAU;
    let mut points = Vec::new();
    for j in 0..=nv {
        for i in 0..nu {
            let a = TAU * i as f32 / nu as f32;
            points.push(Vec3::new(r * a.cos(), r * a.sin(), h * j as f32 / nv as f32));
        }
    }
    let id = |i: u32, j: u32| j * nu + (i % nu);
    let mut faces = Vec::new();
    for j in 0..nv {
        for i in 0..nu {
            faces.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
            faces.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
        }
    }
    Mesh::new(points, faces)
}

fn run(mesh: &Mesh, density: Density, align: Align) -> FieldResult {
    run_up(mesh, density, align, DVec3::Z)
}

fn run_up(mesh: &Mesh, density: Density, align: Align, up: DVec3) -> FieldResult {
    let options = FieldOptions { density, align, up, ..FieldOptions::default() };
    let r = field_quads(mesh, &options).expect("field quads");
    eprintln!("{:?}", r.report);
    r
}

/// The angle (degrees) of each quad edge to the z axis, folded into 0..=90.
fn edge_angles_to_z(r: &FieldResult) -> Vec<f64> {
    let mut out = Vec::new();
    for q in &r.mesh.quads {
        for k in 0..4 {
            let a = r.mesh.points[q[k] as usize].as_dvec3();
            let b = r.mesh.points[q[(k + 1) % 4] as usize].as_dvec3();
            let d = (b - a).normalize();
            out.push(d.dot(DVec3::Z).abs().clamp(0.0, 1.0).acos().to_degrees());
        }
    }
    out
}

#[test]
fn cylinder_gives_rings_and_axis_lines_without_singularities() {
    // Circumference 2π·20 ≈ 125.7 mm; the lattice (twice the spacing) fits it 16 times.
    let mesh = cylinder(96, 60, 20.0, 80.0);
    let spacing = std::f64::consts::TAU * 20.0 / 32.0;
    for align in [Align::Curvature, Align::Up] {
        let r = run(&mesh, Density::Spacing(spacing), align);
        assert_eq!(r.report.singularities, 0, "{align:?}: {:?}", r.report);
        let angles = edge_angles_to_z(&r);
        let off = angles.iter().filter(|&&a| a > 8.0 && a < 82.0).count();
        assert!(off * 50 <= angles.len(), "{align:?}: {off} of {} edges neither along nor around", angles.len());
        assert!(r.report.coverage > 0.85, "{:?}", r.report);
    }
}

#[test]
fn sphere_deficits_sum_to_eight() {
    let mesh = icosphere(4, 50.0);
    let r = run(&mesh, Density::TargetQuads(1200), Align::Curvature);
    assert_eq!(r.report.border_edges, 0, "closed: {:?}", r.report);
    // Euler: 4V − 2E = 8 for a closed all-quad mesh of genus 0.
    assert_eq!(r.report.valence_deficit_sum, 8, "{:?}", r.report);
    // The orientation field has the sphere's eight quarter-turn singularities and no more.
    assert_eq!(r.report.field_singularities, 8, "{:?}", r.report);
    // The lattice defects of the position field (25 triangles here; 45 singular vertices when
    // rounded, as Instant Meshes' 39–57) are cancelled by the flow step: 12 singular vertices
    // (8 of them the field's). The greedy pairing may leave one defect it found no partner for.
    assert!(r.report.position_defects_left <= 1, "{:?}", r.report);
    assert!(r.report.singularities <= 12, "{:?}", r.report);
}

#[test]
fn torus_deficits_sum_to_zero() {
    // Up across the ring's axis, so that it lies in the tangent plane all round the tube.
    let mesh = torus(160, 48, 40.0, 12.0);
    // Default options: consistent lattice offsets (flow.rs) on a field without singular
    // triangles (the hierarchy's pairing) leave a torus with no singular vertex at all.
    let options = FieldOptions {
        density: Density::TargetQuads(1200),
        align: Align::Curvature,
        up: DVec3::Y,
        ..FieldOptions::default()
    };
    let r = field_quads(&mesh, &options).expect("field quads");
    eprintln!("{:?}", r.report);
    assert_eq!(r.report.border_edges, 0, "closed: {:?}", r.report);
    // Euler: 4V − 2E = 0 for a closed all-quad torus, and here every vertex has valence 4.
    assert_eq!(r.report.valence_deficit_sum, 0, "{:?}", r.report);
    assert_eq!(r.report.field_singularities, 0, "{:?}", r.report);
    assert_eq!(r.report.singularities, 0, "{:?}", r.report);
}

#[test]
fn flat_square_gives_its_grid() {
    // 60 × 60 mm in 1.5 mm triangles; quads of 5 mm.
    let mesh = grid(40, 40, 1.5);
    let r = run_up(&mesh, Density::Spacing(5.0), Align::Up, DVec3::Y);
    let stats = valence_stats(&r.mesh);
    assert_eq!(stats.singular, 0, "{:?}", r.report);
    // Away from the rim (whose rows are stretched out to the square's border), the grid.
    let inner = |p: Vec3| (15.0..=45.0).contains(&p.x) && (15.0..=45.0).contains(&p.y);
    let p0 = *r.mesh.points.iter().find(|&&p| inner(p)).expect("inner points");
    let mut inner_quads = 0;
    for q in &r.mesh.quads {
        if !q.iter().all(|&v| inner(r.mesh.points[v as usize])) {
            continue;
        }
        inner_quads += 1;
        for k in 0..4 {
            let a = r.mesh.points[q[k] as usize].as_dvec3();
            let b = r.mesh.points[q[(k + 1) % 4] as usize].as_dvec3();
            let d = b - a;
            assert!((d.length() - 5.0).abs() < 0.25, "side {} in quad {q:?}", d.length());
            assert!(d.x.abs().min(d.y.abs()) < 0.1, "edge {d} not along x or y");
            // One lattice: every vertex's x and y are the same fraction of 5 mm.
            let f = (a - p0.as_dvec3()) / 5.0;
            assert!((f.x - f.x.round()).abs() < 0.05 && (f.y - f.y.round()).abs() < 0.05, "{a} off the lattice");
        }
    }
    assert!(inner_quads >= 25, "{inner_quads} quads inside");
    // Covered out to the rim (snapped onto the square's border).
    assert!(r.report.coverage >= 0.98, "{:?}", r.report);
}

#[test]
fn deterministic_for_a_seed() {
    let mesh = icosphere(3, 30.0);
    let a = run(&mesh, Density::TargetQuads(300), Align::Curvature);
    let b = run(&mesh, Density::TargetQuads(300), Align::Curvature);
    assert_eq!(a.mesh, b.mesh);
}

#[test]
fn a_fin_is_refused_or_left_out() {
    // A flat grid with one extra triangle standing on an inner edge: three triangles there.
    let mut mesh = grid(10, 10, 2.0);
    let [a, b, _] = mesh.faces[40];
    let mut points = mesh.points.clone();
    points.push(Vec3::new(points[a as usize].x, points[a as usize].y, 3.0));
    let mut faces = mesh.faces.clone();
    faces.push([a, b, points.len() as u32 - 1]);
    mesh = Mesh::new(points, faces);
    let refused =
        field_quads(&mesh, &FieldOptions { density: Density::Spacing(4.0), up: DVec3::Y, ..FieldOptions::default() });
    assert!(refused.unwrap_err().message.contains("non-manifold"));
    let options = FieldOptions {
        density: Density::Spacing(4.0),
        up: DVec3::Y,
        drop_nonmanifold: true,
        ..FieldOptions::default()
    };
    let r = field_quads(&mesh, &options).expect("repaired");
    assert_eq!(r.report.nonmanifold_faces_dropped, 1, "{:?}", r.report);
    assert!(r.report.quads > 0);
}

/// The upper half of `icosphere(4, r)`: the triangles whose centre lies above z = 0, points
/// renumbered (an open surface with a jagged rim near the equator).
fn hemisphere(r: f32) -> Mesh {
    let sphere = icosphere(4, r);
    let mut index = vec![u32::MAX; sphere.points.len()];
    let mut points = Vec::new();
    let mut faces = Vec::new();
    for (i, f) in sphere.faces.iter().enumerate() {
        let [a, b, c] = sphere.corners(i);
        if (a.z + b.z + c.z) / 3.0 <= 0.0 {
            continue;
        }
        faces.push(f.map(|v| {
            if index[v as usize] == u32::MAX {
                index[v as usize] = points.len() as u32;
                points.push(sphere.points[v as usize]);
            }
            index[v as usize]
        }));
    }
    Mesh::new(points, faces)
}

/// The input's border edges (used by one triangle) as segments.
fn border_segments(mesh: &Mesh) -> Vec<(DVec3, DVec3)> {
    let mut uses = std::collections::HashMap::new();
    for f in &mesh.faces {
        for k in 0..3 {
            let (a, b) = (f[k], f[(k + 1) % 3]);
            *uses.entry((a.min(b), a.max(b))).or_insert(0) += 1;
        }
    }
    uses.into_iter()
        .filter(|&(_, k)| k == 1)
        .map(|((a, b), _)| (mesh.points[a as usize].as_dvec3(), mesh.points[b as usize].as_dvec3()))
        .collect()
}

fn segment_distance(p: DVec3, (a, b): (DVec3, DVec3)) -> f64 {
    let d = b - a;
    let t = ((p - a).dot(d) / d.length_squared()).clamp(0.0, 1.0);
    p.distance(a + d * t)
}

/// Quad area (two triangles across the 0–2 diagonal) and the quads' border vertices.
fn area_and_border(mesh: &edgelit::mesh::QuadMesh) -> (f64, Vec<DVec3>) {
    let mut uses = std::collections::HashMap::new();
    let mut area = 0.0;
    for q in &mesh.quads {
        let p = q.map(|v| mesh.points[v as usize].as_dvec3());
        area += 0.5 * ((p[1] - p[0]).cross(p[2] - p[0]).length() + (p[2] - p[0]).cross(p[3] - p[0]).length());
        for k in 0..4 {
            let (a, b) = (q[k], q[(k + 1) % 4]);
            *uses.entry((a.min(b), a.max(b))).or_insert(0) += 1;
        }
    }
    let mut border: Vec<u32> = uses.iter().filter(|&(_, &k)| k == 1).flat_map(|(&(a, b), _)| [a, b]).collect();
    border.sort_unstable();
    border.dedup();
    (area, border.into_iter().map(|v| mesh.points[v as usize].as_dvec3()).collect())
}

#[test]
fn an_open_hemisphere_is_covered_out_to_its_rim() {
    // Issue 23: the quads cover the whole surface, no holes beyond the input's: an open
    // hemisphere's quads reach its rim (main stopped up to a lattice cell short: 0.95).
    let mesh = hemisphere(50.0);
    let r = run(&mesh, Density::TargetQuads(600), Align::Curvature);
    let (area, border) = area_and_border(&r.mesh);
    let coverage = area / mesh.surface_area();
    assert!(coverage >= 0.98, "quad area over the input's {coverage:.4}: {:?}", r.report);
    assert!((coverage - r.report.coverage).abs() < 1e-6, "{coverage} != {:?}", r.report);
    assert!(r.report.regular_fraction >= 0.95, "{:?}", r.report);
    // The quads' rim lies on the input's rim.
    let rim = border_segments(&mesh);
    let on_rim = border
        .iter()
        .filter(|&&p| {
            rim.iter().map(|&s| segment_distance(p, s)).fold(f64::INFINITY, f64::min) < 0.02 * r.report.spacing_mm
        })
        .count();
    // (Where the lattice meets the rim at a slant, a vertex whose quad would leave 45°–135° stays.
    // With rounded offsets 60% reach the rim; the flow step's consistent offsets leave the
    // lattice slanting at more of the rim, and 45% reach it: coverage is met, the rest is open.)
    assert!(on_rim as f64 >= 0.4 * border.len() as f64, "{on_rim} of {} border vertices on the rim", border.len());
}

#[test]
fn a_bumpy_open_sheet_is_covered() {
    // A 60 × 60 mm sheet in 1.5 mm triangles with two bumps 6 mm high, the field along its
    // sides: coverage ≥ 0.98 with regular quads (main: the rim strip left out).
    let mut mesh = grid(40, 40, 1.5);
    for p in &mut mesh.points {
        let bump = |cx: f32, cy: f32| (-((p.x - cx).powi(2) + (p.y - cy).powi(2)) / 120.0).exp();
        p.z = 6.0 * (bump(20.0, 25.0) + bump(42.0, 38.0));
    }
    let r = run_up(&mesh, Density::TargetQuads(150), Align::Up, DVec3::Y);
    let (area, _) = area_and_border(&r.mesh);
    let coverage = area / mesh.surface_area();
    assert!(coverage >= 0.98, "quad area over the input's {coverage:.4}: {:?}", r.report);
    assert!(r.report.regular_fraction >= 0.95, "{:?}", r.report);
}

#[test]
fn torus_with_consistent_offsets() {
    // The flow step on the torus of torus_deficits_sum_to_zero: every lattice defect cancelled
    // and at most half the singular vertices rounding leaves (0 against ~55-65 here).
    let mesh = torus(160, 48, 40.0, 12.0);
    let r = run_up(&mesh, Density::TargetQuads(1200), Align::Curvature, DVec3::Y);
    let rounded = field_quads(
        &mesh,
        &FieldOptions {
            density: Density::TargetQuads(1200),
            align: Align::Curvature,
            up: DVec3::Y,
            consistent_offsets: false,
            ..FieldOptions::default()
        },
    )
    .expect("field quads");
    assert!(r.report.position_defects > 0 && r.report.position_defects_left == 0, "{:?}", r.report);
    assert!(2 * r.report.singularities <= rounded.report.singularities, "{:?} {:?}", r.report, rounded.report);
}

#[test]
fn consistent_offsets_on_a_sphere_for_several_seeds() {
    // The flow step's figure is not one seed's luck: the sphere stays closed with its deficit
    // sum of 8 and at most 12 singular vertices for seeds 1 to 4 (9, 11, 8 and 8 here).
    let mesh = icosphere(4, 50.0);
    for seed in 1..=4 {
        let options = FieldOptions { density: Density::TargetQuads(1200), seed, ..FieldOptions::default() };
        let r = field_quads(&mesh, &options).expect("field quads").report;
        assert_eq!((r.border_edges, r.valence_deficit_sum), (0, 8), "seed {seed}: {r:?}");
        assert!(r.singularities <= 12, "seed {seed}: {r:?}");
    }
}

/// A sphere of radius 50 with twelve spikes (Gaussian bumps 25 mm high, 4.6° wide: fingers
/// about a lattice cell across), spread by the golden angle.
fn spiky_sphere() -> Mesh {
    let mut mesh = icosphere(5, 50.0);
    let n = 12;
    let dirs: Vec<Vec3> = (0..n)
        .map(|i| {
            let z = 1.0 - 2.0 * (i as f32 + 0.5) / n as f32;
            let a = 2.399_963 * i as f32;
            let r = (1.0 - z * z).sqrt();
            Vec3::new(r * a.cos(), r * a.sin(), z)
        })
        .collect();
    for p in &mut mesh.points {
        let d = p.normalize();
        let f: f32 =
            1.0 + dirs.iter().map(|&c| 0.5 * (-(d.dot(c).clamp(-1.0, 1.0).acos() / 0.08).powi(2)).exp()).sum::<f32>();
        *p = d * 50.0 * f;
    }
    mesh
}

#[test]
fn a_closed_surface_with_thin_spikes_gets_a_closed_manifold() {
    // Issue 23: no holes beyond the input's. The spikes fold the lattice: the tracing drops
    // loops there (main left 4 holes, 30 border edges, at 600 quads); filled, the quads are
    // closed and manifold: every edge used by two quads, once each way.
    let mesh = spiky_sphere();
    let r = run(&mesh, Density::TargetQuads(600), Align::Curvature);
    assert!(r.report.loops_dropped > 0, "the case no longer drops loops: {:?}", r.report);
    let mut uses: std::collections::HashMap<(u32, u32), u32> = std::collections::HashMap::new();
    for q in &r.mesh.quads {
        for k in 0..4 {
            *uses.entry((q[k], q[(k + 1) % 4])).or_insert(0) += 1;
        }
    }
    let once_each_way = uses.iter().filter(|(&(a, b), &k)| k == 1 && uses.get(&(b, a)) == Some(&1)).count();
    assert_eq!(
        once_each_way,
        uses.len(),
        "{} of {} directed edges are not matched once the other way",
        uses.len() - once_each_way,
        uses.len()
    );
    assert_eq!(r.report.border_edges, 0, "{:?}", r.report);
    assert_eq!(r.report.quad_fraction, 1.0);
}
