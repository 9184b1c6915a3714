//! `edgelit inspect` and `edgelit repair` through the real binary: bad input, JSON contracts,
//! defect counts known by construction, and (when ../shared/scans exists) the real scans' figures.

#[path = "support/scans.rs"]
mod scans;

use assert_cmd::Command;
use edgelit::mesh::shapes::{grid, icosphere};
use edgelit::mesh::stl::{write_ascii_stl, write_binary_stl};
use glam::Vec3;
use serde_json::Value;
use std::path::{Path, PathBuf};

fn edgelit() -> Command {
    Command::cargo_bin("edgelit").expect("binary built")
}

/// Runs edgelit with `args`, expecting `code`; returns (stdout JSON if any, stderr).
fn run(args: &[&str], code: i32) -> (Option<Value>, String) {
    let out = edgelit().args(args).output().expect("runs");
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(code), "args {args:?}\nstderr: {stderr}");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let json = if stdout.trim().is_empty() {
        None
    } else {
        assert_eq!(stdout.trim().lines().count(), 1, "exactly one JSON line: {stdout}");
        Some(serde_json::from_str(stdout.trim()).expect("stdout is JSON"))
    };
    (json, stderr)
}

fn write_stl(path: &Path, soup: &[[Vec3; 3]]) {
    let mut bytes = Vec::new();
    write_binary_stl(&mut bytes, soup).unwrap();
    std::fs::write(path, bytes).unwrap();
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A 40×40 mm grid (1 mm cells) plus planted defects floating above it, each kind apart from the
/// others so every category's count is known: `slivers` small-angle, `collinear`, `coincident`
/// and `short` short-edge triangles.
fn planted_grid(slivers: usize, collinear: usize, coincident: usize, short: usize) -> Vec<[Vec3; 3]> {
    let mut soup = grid(40, 40, 1.0).to_soup();
    let at = |k: usize, row: f32| Vec3::new(2.0 * k as f32, row, 10.0);
    for k in 0..slivers {
        let p = at(k, 0.0);
        soup.push([p, p + Vec3::X, p + Vec3::new(0.5, 0.005, 0.0)]); // 0.57° at two corners
    }
    for k in 0..collinear {
        let p = at(k, 5.0);
        soup.push([p, p + Vec3::new(1.0, 0.0, 0.0), p + Vec3::new(0.5, 0.0, 0.0)]);
    }
    for k in 0..coincident {
        let p = at(k, 10.0);
        soup.push([p, p, p + Vec3::Y]);
    }
    for k in 0..short {
        let p = at(k, 15.0);
        soup.push([p, p + Vec3::new(0.004, 0.0, 0.0), p + Vec3::new(0.002, 1.0, 0.0)]);
    }
    soup
}

#[test]
fn inspect_counts_planted_defects_by_category() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("planted.stl");
    write_stl(&path, &planted_grid(7, 5, 3, 4));
    let (json, _) = run(&["inspect", s(&path), "--units", "mm", "--json"], 0);
    let j = json.unwrap();
    assert_eq!(
        j["degenerate"],
        serde_json::json!({"coincident": 3, "collinear": 5, "short_edge": 4, "small_angle": 7})
    );
    assert_eq!(j["triangles"], 3200 + 19);
    assert_eq!(j["format"], "stl-binary");
    assert_eq!(j["units_assumed"], "mm");
    assert_eq!(j["vertices"], 41 * 41 + 3 * 7 + 3 * 5 + 2 * 3 + 3 * 4);
    assert_eq!(j["boundary_edges"].as_u64().unwrap(), 160 + 3 * 7 + 3 * 5 + 3 * 4);
    for key in [
        "format",
        "triangles",
        "vertices",
        "units_assumed",
        "bbox_mm",
        "surface_area_mm2",
        "boundary_edges",
        "nonmanifold_edges",
        "components",
        "duplicate_faces",
        "unreferenced_vertices",
        "nonfinite_dropped",
        "degenerate",
        "seconds",
    ] {
        assert!(j.get(key).is_some(), "missing key {key}");
    }
}

#[test]
fn repair_deletes_planted_defects_and_leaves_the_grid() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("planted.stl");
    let output = dir.path().join("fixed.stl");
    write_stl(&input, &planted_grid(7, 5, 3, 4));
    let (json, _) = run(&["repair", s(&input), "-o", s(&output), "--units", "mm", "--json"], 0);
    let j = json.unwrap();
    assert_eq!(j["faces_in"], 3219);
    assert_eq!(j["faces_out"], 3200);
    assert_eq!(j["vertices_out"], 41 * 41);
    assert_eq!(j["deleted"]["small_angle"], 7);
    assert_eq!(j["deleted"]["collinear"], 5);
    assert_eq!(j["deleted"]["coincident"], 3);
    assert_eq!(j["deleted"]["short_edge"], 4);
    // One merge per small-angle or short-edge triangle (its shortest side).
    assert_eq!(j["merged_vertices"], 11);
    let (after, _) = run(&["inspect", s(&output), "--units", "mm", "--json"], 0);
    let a = after.unwrap();
    assert_eq!(
        a["degenerate"],
        serde_json::json!({"coincident": 0, "collinear": 0, "short_edge": 0, "small_angle": 0})
    );
    assert_eq!(a["boundary_edges"], 160);
    assert!((a["surface_area_mm2"].as_f64().unwrap() - 1600.0).abs() < 1e-6);
}

#[test]
fn icosphere_is_closed_with_euler_characteristic_two() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("sphere.stl");
    let mesh = icosphere(4, 30.0);
    write_stl(&path, &mesh.to_soup());
    let (json, _) = run(&["inspect", s(&path), "--units", "mm", "--json"], 0);
    let j = json.unwrap();
    let v = j["vertices"].as_i64().unwrap();
    let f = j["triangles"].as_i64().unwrap();
    assert_eq!(j["boundary_edges"], 0);
    assert_eq!(j["nonmanifold_edges"], 0);
    assert_eq!(j["components"], 1);
    // Closed triangle mesh: E = 3F/2, so V - E + F = 2.
    assert_eq!(v - 3 * f / 2 + f, 2);
    let area = j["surface_area_mm2"].as_f64().unwrap();
    let sphere = 4.0 * std::f64::consts::PI * 30.0 * 30.0;
    assert!(area < sphere && area > 0.99 * sphere, "inscribed polyhedron area {area} vs {sphere}");
}

#[test]
fn ascii_and_obj_read_like_binary() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = icosphere(2, 10.0);
    let ascii = dir.path().join("a.stl");
    let mut text = Vec::new();
    write_ascii_stl(&mut text, &mesh.to_soup()).unwrap();
    std::fs::write(&ascii, text).unwrap();
    let obj = dir.path().join("a.obj");
    let mut o = Vec::new();
    edgelit::mesh::obj::write_obj(&mut o, &mesh.points, &mesh.faces).unwrap();
    std::fs::write(&obj, o).unwrap();
    let (a, _) = run(&["inspect", s(&ascii), "--units", "mm", "--json"], 0);
    let (b, _) = run(&["inspect", s(&obj), "--units", "mm", "--json"], 0);
    let (a, b) = (a.unwrap(), b.unwrap());
    assert_eq!(a["format"], "stl-ascii");
    assert_eq!(b["format"], "obj");
    for key in ["triangles", "vertices", "boundary_edges", "components"] {
        assert_eq!(a[key], b[key], "{key}");
    }
    assert_eq!(a["vertices"], 162);
}

#[test]
fn units_auto_and_explicit() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("small.stl");
    write_stl(&path, &icosphere(1, 0.1).to_soup()); // 0.2 units across: metres
    let (j, _) = run(&["inspect", s(&path), "--json"], 0);
    let j = j.unwrap();
    assert_eq!(j["units_assumed"], "m");
    assert!((j["bbox_mm"][0].as_f64().unwrap() - 200.0).abs() < 1.0);
    let (j, _) = run(&["inspect", s(&path), "--units", "in", "--json"], 0);
    let j = j.unwrap();
    assert_eq!(j["units_assumed"], "in");
    assert!((j["bbox_mm"][0].as_f64().unwrap() - 5.08).abs() < 0.05);
}

#[test]
fn nonfinite_triangles_are_dropped_and_counted() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("nan.stl");
    let mut soup = grid(4, 4, 1.0).to_soup();
    soup[3][1].y = f32::NAN;
    soup[9][0].z = f32::NEG_INFINITY;
    write_stl(&path, &soup);
    let (j, _) = run(&["inspect", s(&path), "--units", "mm", "--json"], 0);
    let j = j.unwrap();
    assert_eq!(j["nonfinite_dropped"], 2);
    assert_eq!(j["triangles"], 30);
    assert!(j["surface_area_mm2"].as_f64().unwrap().is_finite());
}

#[test]
fn bad_input_gives_exit_2_with_the_file_and_reason() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let good = {
        let mut b = Vec::new();
        write_binary_stl(&mut b, &grid(3, 3, 1.0).to_soup()).unwrap();
        b
    };
    let empty = d.join("empty.stl");
    std::fs::write(&empty, b"").unwrap();
    let promise = d.join("promise.stl");
    let mut p = vec![0u8; 1000];
    p[80..84].copy_from_slice(&4_000_000_000u32.to_le_bytes());
    std::fs::write(&promise, &p).unwrap();
    let cut = d.join("cut.stl");
    std::fs::write(&cut, &good[..good.len() - 30]).unwrap();
    let ascii = d.join("bad-ascii.stl");
    std::fs::write(
        &ascii,
        "solid t\n facet normal 0 0 1\n  outer loop\n   vertex 0 0 0\n   vertex 1 0 0\n   vertex 0 1 zero\n",
    )
    .unwrap();
    let png = d.join("photo.stl");
    let mut png_bytes = b"\x89PNG\r\n\x1a\n\0\0\0\rIHDR".to_vec();
    png_bytes.resize(2000, 0x41);
    std::fs::write(&png, png_bytes).unwrap();
    let missing = d.join("missing.stl");
    let cases: Vec<(PathBuf, &str)> = vec![
        (empty, "empty file"),
        (promise, "promises 4000000000 triangles"),
        (cut, "truncated at byte"),
        (ascii, "line 6: expected \"vertex X Y Z\""),
        (png, "this is a PNG image"),
        (d.to_path_buf(), "is a directory"),
        (missing, "no such file"),
    ];
    for (path, reason) in cases {
        let (json, stderr) = run(&["inspect", s(&path), "--json"], 2);
        assert!(stderr.contains(s(&path)), "names the file: {stderr}");
        assert!(stderr.contains(reason), "says {reason:?}: {stderr}");
        assert!(!stderr.contains("panicked"), "{stderr}");
        assert_eq!(json.unwrap()["exit_code"], 2);
    }
}

#[test]
fn unwritable_output_leaves_no_file() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("in.stl");
    write_stl(&input, &grid(3, 3, 1.0).to_soup());
    let out = dir.path().join("no-such-dir").join("out.stl");
    let (_, stderr) = run(&["repair", s(&input), "-o", s(&out)], 2);
    assert!(stderr.contains("out.stl"), "{stderr}");
    assert!(!out.exists());
    // The output folder exists but is a file: also refused, nothing left behind.
    let (_, _) = run(&["repair", s(&input), "-o", s(&input.join("x.stl"))], 2);
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
}

#[test]
fn bad_thresholds_are_usage_errors() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("in.stl");
    write_stl(&input, &grid(3, 3, 1.0).to_soup());
    let out = dir.path().join("out.stl");
    let (_, e) = run(&["repair", s(&input), "-o", s(&out), "--min-angle", "NaN"], 2);
    assert!(e.contains("--min-angle"), "{e}");
    let (_, e) = run(&["repair", s(&input), "-o", s(&out), "--min-edge=-1"], 2);
    assert!(e.contains("--min-edge"), "{e}");
    let (_, _) = run(&["inspect", s(&input), "--units", "furlong"], 2);
    assert!(!out.exists());
}

#[test]
fn demo_scan_repairs_to_exactly_its_planted_defects() {
    let dir = tempfile::tempdir().unwrap();
    let scan = dir.path().join("demo.stl");
    let (j, _) = run(&["demo-scan", "-o", s(&scan), "--triangles", "30000", "--seed", "3", "--json"], 0);
    let planted = j.unwrap()["planted"].clone();
    let (i, _) = run(&["inspect", s(&scan), "--json"], 0);
    let i = i.unwrap();
    assert_eq!(i["units_assumed"], "mm");
    assert_eq!(i["degenerate"]["coincident"], planted["coincident"]);
    assert_eq!(i["degenerate"]["collinear"], planted["collinear"]);
    assert_eq!(i["degenerate"]["small_angle"], planted["slivers"]);
    assert_eq!(i["components"].as_u64().unwrap(), 1 + planted["floaters"].as_u64().unwrap());
    assert!(i["boundary_edges"].as_u64().unwrap() > 0, "the holes are open");
    let fixed = dir.path().join("fixed.obj");
    let (r, _) = run(&["repair", s(&scan), "-o", s(&fixed), "--min-component-faces", "200", "--json"], 0);
    let r = r.unwrap();
    assert_eq!(r["deleted"]["floater"], 3 * 80);
    assert_eq!(r["deleted"]["collinear"], planted["collinear"]);
    let (a, _) = run(&["inspect", s(&fixed), "--units", "mm", "--json"], 0);
    let a = a.unwrap();
    assert_eq!(a["format"], "obj");
    assert_eq!(a["components"], 1);
    assert_eq!(
        a["degenerate"],
        serde_json::json!({"coincident": 0, "collinear": 0, "short_edge": 0, "small_angle": 0})
    );
}

/// The real scans' figures from ../shared/scans/README.md (computed there with trimesh/numpy).
#[test]
fn real_scans_match_their_published_figures() {
    let Some(dir) = scans::scans_or_skip("real_scans_match_their_published_figures") else {
        return;
    };
    // (file, triangles, vertices, boundary edges, components, duplicate faces)
    let figures = [
        ("bunny-69k.stl", 69_451, 34_834, 223, 1, 0),
        ("armadillo-346k.stl", 345_944, 172_974, 0, 1, 0),
        ("igea-head-269k.stl", 268_686, 134_345, 0, 1, 0),
        ("nefertiti-bust-100k.stl", 99_938, 49_971, 0, 1, 0),
        ("face-rangemap-raw-166k.stl", 166_259, 85_182, 4_117, 22, 0),
        ("happy-buddha-rawscans-1949k.stl", 1_948_867, 1_025_188, 102_329, 633, 0),
    ];
    for (file, tris, verts, boundary, components, dups) in figures {
        let path = dir.join(file);
        let (j, _) = run(&["inspect", s(&path), "--json"], 0);
        let j = j.unwrap();
        assert_eq!(j["triangles"], tris, "{file}");
        assert_eq!(j["vertices"], verts, "{file}");
        assert_eq!(j["boundary_edges"], boundary, "{file}");
        assert_eq!(j["components"], components, "{file}");
        assert_eq!(j["duplicate_faces"], dups, "{file}");
        assert_eq!(j["nonmanifold_edges"], 0, "{file}");
    }
}

/// Repair of a real scan leaves no degenerate triangle when read back.
#[test]
fn real_scan_repair_postcondition() {
    let Some(path) = scans::scan_or_skip("real_scan_repair_postcondition", "nefertiti-bust-100k.stl") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("n.stl");
    let (r, _) = run(&["repair", s(&path), "-o", s(&out), "--json"], 0);
    assert!(r.unwrap()["deleted"]["small_angle"].as_u64().unwrap() >= 58);
    let (a, _) = run(&["inspect", s(&out), "--units", "mm", "--json"], 0);
    assert_eq!(
        a.unwrap()["degenerate"],
        serde_json::json!({"coincident": 0, "collinear": 0, "short_edge": 0, "small_angle": 0})
    );
}
