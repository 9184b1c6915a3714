//! Fusion on meshes the project builds itself: each behaviour of the issue checked against an
//! independent count (areas, Euler characteristic from a fresh edge set, boundary edges).

use super::*;
use crate::mesh::shapes::{icosphere, torus};
use crate::mesh::topology::analyze;
use std::collections::HashSet;

/// A flat grid of `nx × ny` squares of side `spacing` ([`crate::mesh::shapes::grid`]) without the
/// faces whose centroid lies strictly inside the rectangle `lo`–`hi` (x, y): a sheet with a
/// rectangular hole, as its points (all of the grid's) and faces.
pub(super) fn grid_with_hole(nx: u32, ny: u32, spacing: f32, lo: [f32; 2], hi: [f32; 2]) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let m = crate::mesh::shapes::grid(nx, ny, spacing);
    let faces = m
        .faces
        .iter()
        .copied()
        .filter(|f| {
            let c = f.iter().map(|&v| m.points[v as usize]).sum::<Vec3>() / 3.0;
            !(c.x > lo[0] && c.x < hi[0] && c.y > lo[1] && c.y < hi[1])
        })
        .collect();
    (m.points, faces)
}

/// V − E + F with the edges counted from scratch.
fn euler_characteristic(m: &Mesh) -> i64 {
    let mut edges = HashSet::new();
    let mut used = HashSet::new();
    for f in &m.faces {
        for e in 0..3 {
            let (a, b) = (f[e], f[(e + 1) % 3]);
            edges.insert((a.min(b), a.max(b)));
            used.insert(a);
        }
    }
    used.len() as i64 - edges.len() as i64 + m.faces.len() as i64
}

/// The faces of `m` whose centroid direction from the origin is within `deg` of +z.
fn cap_of(m: &Mesh, deg: f32, keep_inside: bool) -> Mesh {
    let cos = deg.to_radians().cos();
    let faces = m
        .faces
        .iter()
        .copied()
        .filter(|f| {
            let c = f.iter().map(|&v| m.points[v as usize]).sum::<Vec3>().normalize();
            (c.z >= cos) == keep_inside
        })
        .collect();
    pieces::compact(&m.points, faces)
}

/// The union of two meshes as one (separate pieces).
fn join(a: &Mesh, b: &Mesh) -> Mesh {
    let offset = a.points.len() as u32;
    let mut points = a.points.clone();
    points.extend_from_slice(&b.points);
    let mut faces = a.faces.clone();
    faces.extend(b.faces.iter().map(|f| f.map(|v| v + offset)));
    Mesh::new(points, faces)
}

fn options(voxel: f64) -> FuseOptions {
    FuseOptions { voxel_mm: Some(voxel), ..FuseOptions::default() }
}

#[test]
fn two_overlapping_offset_copies_of_a_sphere_patch_fuse_into_one_sheet() {
    let sphere = icosphere(5, 40.0);
    let patch = cap_of(&sphere, 35.0, true);
    // The second pass: the same patch shifted 0.3 mm outward and 0.7 mm sideways, and turned a little.
    let mut second = patch.clone();
    let (s, c) = 0.02f32.sin_cos();
    for p in &mut second.points {
        *p = Vec3::new(c * p.x - s * p.y, s * p.x + c * p.y, p.z) * (40.3 / 40.0) + Vec3::new(0.7, 0.0, 0.0);
    }
    let input = join(&patch, &second);
    assert_eq!(pieces::pieces(&input).count(), 2);
    let (fused, report) = fuse(&input, &options(1.0)).unwrap();
    assert_eq!(report.pieces_in, 2);
    assert_eq!(report.pieces_out, 1, "{report:?}");
    assert_eq!(pieces::pieces(&fused).count(), 1);
    // One layer: the fused area is about one patch's (two layers would be twice).
    let ratio = fused.surface_area() / patch.surface_area();
    assert!((0.9..1.15).contains(&ratio), "area ratio {ratio}");
    assert!((1.8..2.2).contains(&report.layers), "{}", report.layers);
    // A sheet, not a blob: its border is open (one loop), every point near radius 40.15.
    let t = analyze(&fused);
    assert!(t.boundary_edges > 0);
    assert_eq!(holes::boundary_loops(&fused.faces, fused.points.len()).len(), 1);
    for p in &fused.points {
        assert!((p.length() - 40.15).abs() < 0.75, "point at radius {}", p.length());
    }
    // Outward, as the passes.
    let outward = (0..fused.faces.len()).filter(|&i| fused.normals[i].dot(fused.corners(i)[0]) > 0.0).count();
    assert!(outward as f64 > 0.99 * fused.faces.len() as f64);
    assert!(report.hausdorff_mm.unwrap() < 1.5 * report.voxel_mm, "{report:?}");
}

#[test]
fn a_sphere_with_a_punched_hole_closes() {
    let sphere = icosphere(5, 20.0);
    // A hole about 10 mm across at the top.
    let punched = cap_of(&sphere, 14.0, false);
    assert!(analyze(&punched).boundary_edges > 20);
    let (fused, report) = fuse(&punched, &FuseOptions { close_holes_mm: Some(15.0), ..options(0.8) }).unwrap();
    // The punched hole, and any pinholes the ragged rim of the sampled surface leaves.
    assert!(report.holes_closed >= 1, "{report:?}");
    let t = analyze(&fused);
    assert_eq!(t.boundary_edges, 0);
    assert_eq!(t.components, 1);
    assert_eq!(euler_characteristic(&fused), 2);
    // The cap is smooth and near the missing sphere: nothing closer than 19 mm or beyond 21 mm.
    for p in &fused.points {
        assert!((p.length() - 20.0).abs() < 1.0, "point at radius {}", p.length());
    }
    // Close-holes 0 leaves it open.
    let (open, r) = fuse(&punched, &FuseOptions { close_holes_mm: Some(0.0), ..options(0.8) }).unwrap();
    assert_eq!(r.holes_closed, 0);
    assert!(analyze(&open).boundary_edges > 0);
}

#[test]
fn a_floater_disappears() {
    let sphere = icosphere(4, 20.0);
    let mut crumb = icosphere(1, 1.2);
    for p in &mut crumb.points {
        *p += Vec3::new(40.0, 0.0, 0.0);
    }
    let input = join(&sphere, &crumb);
    let (fused, report) = fuse(&input, &options(0.8)).unwrap();
    assert_eq!(report.pieces_in, 2);
    assert_eq!(report.pieces_out, 1);
    assert_eq!(report.floaters_dropped, 1);
    assert!(fused.points.iter().all(|p| p.x < 25.0), "nothing left of the crumb");
    assert_eq!(euler_characteristic(&fused), 2);
}

#[test]
fn a_torus_keeps_its_hole() {
    let t = torus(96, 48, 20.0, 7.0);
    assert_eq!(euler_characteristic(&t), 0);
    let (fused, report) = fuse(&t, &options(0.8)).unwrap();
    let topo = analyze(&fused);
    assert_eq!(topo.boundary_edges, 0);
    assert_eq!(topo.components, 1);
    assert_eq!(euler_characteristic(&fused), 0, "genus 1: V − E + F = 0");
    assert_eq!(report.holes_closed, 0);
    assert!(report.hausdorff_mm.unwrap() < 1.5 * report.voxel_mm, "{report:?}");
}

#[test]
fn an_open_one_sided_sheet_stays_one_sheet() {
    let sphere = icosphere(5, 40.0);
    let front = cap_of(&sphere, 50.0, true);
    let (fused, report) = fuse(&front, &options(1.0)).unwrap();
    assert_eq!(report.pieces_out, 1);
    let ratio = fused.surface_area() / front.surface_area();
    assert!((0.9..1.1).contains(&ratio), "not inflated: area ratio {ratio}");
    assert!(fused.points.iter().all(|p| (p.length() - 40.0).abs() < 0.75));
    assert_eq!(report.holes_closed, 0, "the open border is not a hole to cap");
}

/// How far past the square [0.37, 20.37]² (in x and y) a point lies, mm (0 inside).
fn outside_square(p: Vec3) -> f32 {
    let out = |x: f32| (0.37 - x).max(x - 20.37).max(0.0);
    out(p.x).hypot(out(p.y))
}

#[test]
fn an_open_sheet_ends_at_its_own_border() {
    // A flat 20 × 20 mm sheet, its edges off the voxel grid, tilted a little so no face is
    // axis-aligned. Without the border trim the fused sheet ran 0.93 voxel past it here (1.5
    // voxels on the Buddha); with it, 0.70 (a border vertex within a voxel of the samples stays).
    let mut sheet = crate::mesh::shapes::grid(40, 40, 0.5);
    for p in &mut sheet.points {
        *p = Vec3::new(p.x + 0.37, p.y + 0.37, 5.2 + 0.05 * p.x);
    }
    let (fused, report) = fuse(&sheet, &options(1.0)).unwrap();
    assert_eq!(report.pieces_out, 1);
    let worst = fused.points.iter().map(|&p| outside_square(p)).fold(0.0f32, f32::max);
    assert!(worst < 0.8, "the fused sheet reaches {worst} mm past the input's border");
    // It covers the sheet and little more.
    let ratio = fused.surface_area() / sheet.surface_area();
    assert!((0.95..1.12).contains(&ratio), "area ratio {ratio}");
    assert!(report.hausdorff_mm.unwrap() < 1.0 * report.voxel_mm, "{report:?}");
}

#[test]
fn a_voxel_over_the_budget_is_refused_naming_the_limit_and_a_size_that_fits() {
    let sphere = icosphere(3, 20.0);
    let err = fuse(&sphere, &options(0.001)).unwrap_err();
    assert_eq!(err.exit_code(), 2);
    assert!(err.message.contains(&format!("limit of {MAX_VOXELS} voxels")), "{}", err.message);
    let fits: f64 = err.message.split("--voxel ").nth(2).unwrap().split(' ').next().unwrap().parse().unwrap();
    // The size it names does fit.
    assert!(fuse(&sphere, &options(fits)).is_ok(), "{}", err.message);
}

#[test]
fn nan_and_non_positive_sizes_are_refused() {
    let sphere = icosphere(2, 20.0);
    for v in [f64::NAN, 0.0, -1.0, f64::INFINITY] {
        let err = fuse(&sphere, &options(v)).unwrap_err();
        assert_eq!(err.exit_code(), 2);
        assert!(err.message.contains("--voxel"), "{}", err.message);
    }
    let err = fuse(&sphere, &FuseOptions { close_holes_mm: Some(f64::NAN), ..options(1.0) }).unwrap_err();
    assert!(err.message.contains("--close-holes"));
}

#[test]
fn a_scan_of_nothing_but_floaters_fails_naming_the_stage() {
    // Crumbs 1 mm across, 20 mm apart, at a 1 mm voxel: each under 4 voxels.
    let mut crumbs = Mesh::default();
    for i in 0..5 {
        let mut c = icosphere(1, 0.5);
        for p in &mut c.points {
            p.x += 20.0 * i as f32;
        }
        crumbs = join(&crumbs, &c);
    }
    let err = fuse(&crumbs, &options(1.0)).unwrap_err();
    assert_eq!(err.exit_code(), 2);
    assert!(err.message.starts_with("fuse: every piece is a floater"), "{}", err.message);
}

#[test]
fn auto_mode_fuses_pieces_and_open_scans_and_leaves_closed_ones() {
    let sphere = icosphere(4, 20.0);
    assert!(!needs_fusion(&sphere).fuse);
    let punched = cap_of(&sphere, 40.0, false);
    assert!(needs_fusion(&punched).fuse);
    let mut other = sphere.clone();
    for p in &mut other.points {
        p.x += 30.0;
    }
    let two = join(&sphere, &other);
    let need = needs_fusion(&two);
    assert!(need.fuse);
    assert_eq!(need.pieces, 2);
}

#[test]
fn the_default_voxel_is_a_quarter_of_the_line_spacing_mapped_to_the_model() {
    // A 100 × 200 × 50 mm box on the 150 × 200 plate: scale 1 (200/200 and 150/100 → 1), spacing
    // √(150·200/2500) = 3.46 mm, a quarter: 0.866 mm.
    let v = default_voxel_mm(Vec3::ZERO, Vec3::new(100.0, 200.0, 50.0), [150.0, 200.0], 2500);
    assert!((v - 0.25 * 12f64.sqrt()).abs() < 1e-9, "{v}");
}

/// Two flat sheets 20 mm wide in z = 0 facing +z: `y ∈ [0, 10]` and `y ∈ [10 + gap, 20 + gap]`
/// at a 0.5 mm grid (the second one's winding flipped when `flip`, a sheet facing −z).
fn two_sheets(gap: f32, lift: f32, flip: bool) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let a = crate::mesh::shapes::grid(40, 20, 0.5);
    let mut b = a.clone();
    for p in &mut b.points {
        p.y += 10.0 + gap;
        p.z += lift;
    }
    if flip {
        b.faces.iter_mut().for_each(|f| f.swap(1, 2));
    }
    let m = join(&a, &b);
    (m.points, m.faces)
}

#[test]
fn two_sheets_across_a_narrow_parallel_gap_are_zipped_into_one_by_an_even_strip() {
    let (mut points, mut faces) = two_sheets(3.0, 0.0, false);
    let before = faces.len();
    let zipped = zip::zip_gaps(&mut points, &mut faces, 4.0, 0.5);
    assert_eq!(zipped, 1);
    let m = Mesh::new(points, faces);
    assert_eq!(pieces::pieces(&m).count(), 1, "one piece");
    let t = analyze(&m);
    assert_eq!(t.nonmanifold_edges, 0);
    let strip = before..m.faces.len();
    assert!(strip.len() > 100, "rows of triangles, not one row of slivers: {} faces", strip.len());
    let mut edges = Vec::new();
    for i in strip.clone() {
        // No fold: every strip triangle faces +z as the sheets do.
        assert!(m.normals[i].z > 0.99, "strip face {i} normal {:?}", m.normals[i]);
        let c = m.corners(i);
        for p in c {
            // Between the two borders (y = 10 and y = 13), within the sheets' width.
            assert!((9.999..=13.001).contains(&p.y) && (-0.001..=20.001).contains(&p.x), "{p:?}");
            assert!(p.z.abs() < 1e-4, "{p:?}");
        }
        for e in 0..3 {
            edges.push(c[e].distance(c[(e + 1) % 3]));
        }
    }
    // About the 0.5 mm step: none long, the mean near it.
    let longest = edges.iter().copied().fold(0.0f32, f32::max);
    let mean = edges.iter().sum::<f32>() / edges.len() as f32;
    assert!(longest < 1.2, "longest strip edge {longest}");
    assert!((0.4..0.8).contains(&mean), "mean strip edge {mean}");
    // The strip fills the gap (20 × 3 mm over the sheets' 2 × 200 mm²) but for the corner
    // vertices, whose border turns: at least 19 of its 20 mm.
    assert!((457.0..=460.001).contains(&m.surface_area()), "{}", m.surface_area());
}

#[test]
fn a_gap_wider_than_the_limit_stays_open() {
    let (mut points, mut faces) = two_sheets(4.5, 0.0, false);
    assert_eq!(zip::zip_gaps(&mut points, &mut faces, 4.0, 0.5), 0);
    assert_eq!(pieces::pieces(&Mesh::new(points, faces)).count(), 2);
}

#[test]
fn borders_facing_away_and_the_two_sides_of_a_wall_stay_apart() {
    // Shingles: the second sheet lies 1.5 mm over the first and overlaps it by 2 mm, so the
    // nearest borders (2.5 mm apart) each have the other on their closed side.
    let (mut points, mut faces) = two_sheets(-2.0, 1.5, false);
    assert_eq!(zip::zip_gaps(&mut points, &mut faces, 4.0, 0.5), 0);
    // A sheet facing −z beside one facing +z across a 3 mm gap: the two sides of a wall.
    let (mut points, mut faces) = two_sheets(3.0, 0.0, true);
    assert_eq!(zip::zip_gaps(&mut points, &mut faces, 4.0, 0.5), 0);
    // A stack of two sheets facing the same way 1 mm apart: the gap runs along the normal.
    let (mut points, mut faces) = two_sheets(-10.0, 1.0, false);
    assert_eq!(zip::zip_gaps(&mut points, &mut faces, 4.0, 0.5), 0);
}

#[test]
fn a_long_narrow_slit_is_zipped_and_its_tips_capped() {
    // A 30 × 20 mm sheet with a slit 20 mm long and 2 mm wide: its loop is 20 mm across, over
    // the 4 mm limit of a cap.
    let (mut points, mut faces) = grid_with_hole(60, 40, 0.5, [5.0, 9.0], [25.0, 11.0]);
    let before = holes::close_holes(&mut points, &mut faces, 4.0, 0.5, holes::Walk::ChainsFirst);
    assert_eq!(before, holes::HoleReport { closed: 0, left_open: 2 });
    assert_eq!(zip::zip_gaps(&mut points, &mut faces, 4.0, 0.5), 1);
    let after = holes::close_holes(&mut points, &mut faces, 4.0, 0.5, holes::Walk::ChainsFirst);
    assert_eq!(after.left_open, 1, "only the outer border: {after:?}");
    let closed = Mesh::new(points, faces);
    let t = analyze(&closed);
    assert_eq!(t.boundary_edges, 200, "only the outer border is open");
    assert_eq!(t.nonmanifold_edges, 0);
    assert!(closed.normals.iter().all(|n| n.z > 0.99), "no fold");
    assert!((closed.surface_area() - 600.0).abs() < 0.5, "{}", closed.surface_area());
}

#[test]
fn fusing_two_sheets_across_a_narrow_gap_gives_one_piece() {
    let (points, faces) = two_sheets(3.0, 0.0, false);
    let input = Mesh::new(points, faces);
    let (fused, report) = fuse(&input, &FuseOptions { close_holes_mm: Some(5.0), ..options(0.5) }).unwrap();
    assert_eq!(report.pieces_in, 2);
    assert!(report.gaps_zipped >= 1, "{report:?}");
    assert_eq!(report.pieces_out, 1, "{report:?}");
    assert_eq!(pieces::pieces(&fused).count(), 1);
    assert_eq!(analyze(&fused).nonmanifold_edges, 0);
    // The strip lies in the sheets' plane.
    assert!(fused.points.iter().all(|p| p.z.abs() < 0.3), "a flat strip");
}

#[test]
fn overlapping_passes_are_not_zipped() {
    // The two sheets twice, the second pass 0.2 mm over the first: two layers, where a gap no
    // pass saw is taken for a crevice (ZIP_MAX_LAYERS), and left open.
    let (points, faces) = two_sheets(3.0, 0.0, false);
    let once = Mesh::new(points, faces);
    let mut again = once.clone();
    again.points.iter_mut().for_each(|p| p.z += 0.2);
    let (_, report) = fuse(&join(&once, &again), &FuseOptions { close_holes_mm: Some(5.0), ..options(0.5) }).unwrap();
    assert!(report.layers > ZIP_MAX_LAYERS, "{report:?}");
    assert_eq!(report.gaps_zipped, 0, "{report:?}");
    assert_eq!(report.pieces_out, 2, "{report:?}");
}
