//! `edgelit fuse` and the fuse stage of `run`, through the real binary: generated meshes, bad
//! input, and (when the folder is there) the Buddha's overlapping raw scans.

#[path = "support/scans.rs"]
mod scans;

use assert_cmd::Command;
use edgelit::mesh::shapes::icosphere;
use std::path::Path;

fn edgelit() -> Command {
    Command::cargo_bin("edgelit").expect("binary built")
}

fn json_of(out: &[u8]) -> serde_json::Value {
    let text = std::str::from_utf8(out).expect("utf-8 stdout");
    serde_json::from_str(text.trim()).expect("stdout is one JSON object")
}

/// Two overlapping spheres' worth of passes: a sphere and a copy 0.3 mm larger (two pieces).
fn two_pass_sphere(path: &Path) {
    let a = icosphere(4, 20.0);
    let mut b = a.clone();
    for p in &mut b.points {
        *p *= 20.3 / 20.0;
    }
    let offset = a.points.len() as u32;
    let mut points = a.points.clone();
    points.extend_from_slice(&b.points);
    let mut faces = a.faces.clone();
    faces.extend(b.faces.iter().map(|f| f.map(|v| v + offset)));
    let mut out = Vec::new();
    edgelit::mesh::obj::write_obj(&mut out, &points, &faces).unwrap();
    std::fs::write(path, out).unwrap();
}

#[test]
fn fuse_reports_every_key_and_writes_one_closed_surface() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("passes.obj");
    two_pass_sphere(&input);
    let output = dir.path().join("fused.stl");
    let out = edgelit()
        .arg("fuse")
        .arg(&input)
        .arg("-o")
        .arg(&output)
        .args(["--voxel", "0.8", "--units", "mm", "--json"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let r = json_of(&out.stdout);
    for key in [
        "passes_detected",
        "pieces_in",
        "pieces_out",
        "holes_closed",
        "voxel_mm",
        "faces_out",
        "hausdorff_mm",
        "seconds",
        "peak_voxels",
    ] {
        assert!(!r[key].is_null(), "{key} missing: {r}");
    }
    assert_eq!(r["pieces_in"], 2);
    assert_eq!(r["passes_detected"], 2);
    assert_eq!(r["pieces_out"], 1);
    assert!(r["hausdorff_mm"].as_f64().unwrap() < 1.5 * 0.8, "{r}");
    let inspect = edgelit().arg("inspect").arg(&output).args(["--units", "mm", "--json"]).output().unwrap();
    let t = json_of(&inspect.stdout);
    assert_eq!(t["components"], 1, "{t}");
    assert_eq!(t["boundary_edges"], 0, "{t}");
}

#[test]
fn bad_voxel_sizes_exit_2_naming_the_problem() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("passes.obj");
    two_pass_sphere(&input);
    let output = dir.path().join("fused.stl");
    for (voxel, says) in [("nan", "--voxel"), ("0", "--voxel"), ("-2", "--voxel"), ("0.0005", "limit of")] {
        let out = edgelit().arg("fuse").arg(&input).arg("-o").arg(&output).args(["--voxel", voxel]).output().unwrap();
        assert_eq!(out.status.code(), Some(2), "--voxel {voxel}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(says), "--voxel {voxel}: {err}");
        assert!(!output.exists(), "no output file after a refusal");
    }
}

#[test]
fn buddha_raw_scans_fuse_into_one_piece_and_the_plate_is_filled_without_lone_quads() {
    let Some(scan) = scans::scan_or_skip("buddha_fuse", "happy-buddha-rawscans-1949k.stl") else { return };
    let dir = tempfile::tempdir().unwrap();
    // The quad wireframe's coverage of the fused surface: the grid style (the default slices
    // cover the figure whatever the quads do).
    let out = edgelit()
        .arg("run")
        .arg(&scan)
        .arg("--out")
        .arg(dir.path())
        .args(["--json", "--style", "grid"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let r = json_of(&out.stdout);
    assert_eq!(r["fuse"]["pieces_out"], 1, "{}", r["fuse"]);
    let q = &r["plate_quality"];
    assert!(q["lone_quads"].as_u64().unwrap() <= 3, "{q}");
    // 0.94 on 2026-12-17 (0.88 before pinched holes were capped and steps kept as quads).
    assert!(q["fill"].as_f64().unwrap() >= 0.9, "{q}");
    let human = String::from_utf8_lossy(&out.stderr);
    assert!(human.contains("wireframe covers"), "{human}");
}

/// The plate figures for the Buddha on the default style (slices). On 2026-12-17
/// (release, this 2-core box) main had fill 0.973 and largest_share 0.939 in 19 pieces, 13 of
/// them specks: slice ends stopping 1 mm short of the silhouette and crumbs between occluders.
/// With the ends carried onto the lines they run into and the lone crumbs dropped: fill 0.968,
/// largest_share 1.000, one piece, no lone quad.
#[test]
fn buddha_plate_meets_the_fill_and_largest_share_figures() {
    let Some(scan) = scans::scan_or_skip("buddha_figures", "happy-buddha-rawscans-1949k.stl") else { return };
    let dir = tempfile::tempdir().unwrap();
    let out = edgelit().arg("run").arg(&scan).arg("--out").arg(dir.path()).arg("--json").output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let q = &json_of(&out.stdout)["plate_quality"];
    assert!(q["fill"].as_f64().unwrap() >= 0.9, "{q}");
    assert!(q["largest_share"].as_f64().unwrap() >= 0.95, "{q}");
    assert!(q["lone_quads"].as_u64().unwrap() <= 3, "{q}");
}
