//! `edgelit simplify` driven through the real binary: generated meshes, bad input, and (when the
//! folder is there) the real scans.

#[path = "support/scans.rs"]
mod scans;

use assert_cmd::Command;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// An icosphere of radius `r` mm as OBJ text (20·4^level faces, closed), with a gentle
/// deterministic bump so the sphere is not perfectly regular.
fn icosphere_obj(level: u32, r: f32) -> String {
    let mut sphere = edgelit::mesh::shapes::icosphere(level, r);
    for (i, p) in sphere.points.iter_mut().enumerate() {
        *p *= 1.0 + 0.03 * ((i as f32) * 1.7).sin();
    }
    let mut out = Vec::new();
    edgelit::mesh::obj::write_obj(&mut out, &sphere.points, &sphere.faces).unwrap();
    String::from_utf8(out).unwrap()
}

fn edgelit() -> Command {
    Command::cargo_bin("edgelit").expect("binary built")
}

fn json_of(out: &[u8]) -> serde_json::Value {
    let text = std::str::from_utf8(out).expect("utf-8 stdout");
    assert_eq!(text.trim().lines().count(), 1, "exactly one JSON line: {text}");
    serde_json::from_str(text.trim()).expect("stdout is JSON")
}

/// Writes a level-4 icosphere (5120 faces) and returns its path.
fn sphere_file(dir: &Path) -> PathBuf {
    let path = dir.join("sphere.obj");
    std::fs::write(&path, icosphere_obj(4, 20.0)).unwrap();
    path
}

/// `inspect --json` of a mesh file.
fn inspect(path: &Path) -> serde_json::Value {
    let out = edgelit().arg("inspect").arg(path).args(["--units", "mm", "--json"]).output().unwrap();
    assert!(out.status.success(), "inspect failed: {}", String::from_utf8_lossy(&out.stderr));
    json_of(&out.stdout)
}

fn assert_clean(report: &serde_json::Value, components_in: u64) {
    let d = &report["degenerate"];
    let degenerate: u64 =
        ["coincident", "collinear", "short_edge", "small_angle"].iter().map(|k| d[k].as_u64().unwrap()).sum();
    assert_eq!(degenerate, 0, "{report}");
    assert_eq!(report["nonmanifold_edges"], 0, "{report}");
    assert!(report["components"].as_u64().unwrap() <= components_in, "{report}");
}

#[test]
fn simplify_reports_every_key_and_writes_a_clean_closed_mesh() {
    let dir = tempfile::tempdir().unwrap();
    let input = sphere_file(dir.path());
    for (method, goal, tolerance) in [("merge", "1000", 0.05), ("qem", "1000", 0.01)] {
        let output = dir.path().join(format!("out-{method}.obj"));
        let out = edgelit()
            .arg("simplify")
            .arg(&input)
            .arg("-o")
            .arg(&output)
            .args(["--target-faces", goal, "--method", method, "--json", "--hausdorff-samples", "20000"])
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let j = json_of(&out.stdout);
        for key in [
            "method",
            "faces_in",
            "faces_out",
            "vertices_in",
            "vertices_out",
            "threshold_mm",
            "hausdorff_mm",
            "refused_collapses",
            "seconds",
        ] {
            assert!(j.get(key).is_some(), "{method}: missing {key} in {j}");
        }
        assert_eq!(j["method"], method);
        assert_eq!(j["faces_in"], 5120);
        assert_eq!(j["vertices_in"], 2562);
        let faces = j["faces_out"].as_f64().unwrap();
        assert!((faces - 1000.0).abs() <= tolerance * 1000.0, "{method}: {faces} faces");
        if method == "qem" {
            assert!(j["threshold_mm"].is_null());
        } else {
            assert!(j["threshold_mm"].as_f64().unwrap() > 0.0);
        }
        // The vertices carry a ±0.6 mm bump (3% of 20 mm) that 1000 faces cannot follow, and the
        // chords of a 20 mm sphere at this size sag 0.06 mm: the distance is about the bump's.
        let h = j["hausdorff_mm"].as_f64().unwrap();
        assert!(h > 0.0 && h < 1.5, "{method}: Hausdorff {h}");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(stderr.contains("repaired first"), "{stderr}");

        let r = inspect(&output);
        assert_eq!(r["triangles"].as_f64().unwrap(), faces);
        assert_eq!(r["boundary_edges"], 0, "{method}: the sphere opened");
        assert_eq!(r["components"], 1);
        assert_clean(&r, 1);
    }
}

#[test]
fn threshold_run_leaves_only_refused_short_edges() {
    let dir = tempfile::tempdir().unwrap();
    let input = sphere_file(dir.path());
    let mut last = u64::MAX;
    for t in ["1.0", "2.0", "4.0"] {
        let output = dir.path().join("out.stl");
        let out = edgelit()
            .arg("simplify")
            .arg(&input)
            .arg("-o")
            .arg(&output)
            .args(["--edge-threshold", t, "--json", "--hausdorff-samples", "1000"])
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let j = json_of(&out.stdout);
        assert_eq!(j["threshold_mm"].as_f64().unwrap(), t.parse::<f64>().unwrap());
        let faces = j["faces_out"].as_u64().unwrap();
        assert!(faces <= last, "threshold {t}: {faces} faces after {last}");
        last = faces;
        assert_clean(&inspect(&output), 1);
    }
    assert!(last < 5120 / 4);
}

#[test]
fn bad_goals_exit_2_with_a_message_naming_the_flag() {
    let dir = tempfile::tempdir().unwrap();
    let input = sphere_file(dir.path());
    let output = dir.path().join("out.stl");
    for (args, needle) in [
        (vec!["--edge-threshold", "0"], "--edge-threshold"),
        (vec!["--edge-threshold", "-1.5"], "--edge-threshold"),
        (vec!["--edge-threshold", "NaN"], "--edge-threshold"),
        (vec!["--edge-threshold", "inf"], "--edge-threshold"),
        (vec!["--target-faces", "3"], "--target-faces"),
        (vec!["--target-faces", "2", "--method", "qem"], "--target-faces"),
        (vec!["--edge-threshold", "1", "--method", "qem"], "qem"),
        (vec!["--edge-threshold", "1", "--target-faces", "100"], "cannot be used with"),
        (vec![], "required"),
    ] {
        let out = edgelit().arg("simplify").arg(&input).arg("-o").arg(&output).args(&args).output().unwrap();
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(stderr.contains(needle), "{args:?}: {stderr}");
        assert!(!stderr.contains("panicked"), "{stderr}");
        assert!(!output.exists(), "{args:?} wrote an output");
    }
    let missing = edgelit()
        .arg("simplify")
        .arg(dir.path().join("nope.stl"))
        .arg("-o")
        .arg(&output)
        .args(["--target-faces", "100"])
        .output()
        .unwrap();
    assert_eq!(missing.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&missing.stderr).contains("nope.stl"));
}

#[test]
fn target_above_the_input_is_a_no_op_with_a_message() {
    let dir = tempfile::tempdir().unwrap();
    let input = sphere_file(dir.path());
    let output = dir.path().join("same.obj");
    let out = edgelit()
        .arg("simplify")
        .arg(&input)
        .arg("-o")
        .arg(&output)
        .args(["--target-faces", "9000", "--method", "qem", "--json"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let j = json_of(&out.stdout);
    assert_eq!(j["faces_out"], 5120);
    assert_eq!(j["no_op"], true);
    assert!(j["hausdorff_mm"].as_f64().unwrap() < 1e-6);
    assert!(String::from_utf8_lossy(&out.stderr).contains("nothing to simplify"));
    assert_eq!(inspect(&output)["triangles"], 5120);
}

#[test]
fn bunny_scan_simplifies_cleanly_with_both_methods() {
    let Some(input) = scans::scan_or_skip("bunny_scan_simplifies_cleanly_with_both_methods", "bunny-69k.stl") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let mut hausdorff = HashMap::new();
    for (method, tolerance) in [("merge", 0.05), ("qem", 0.01)] {
        let output = dir.path().join(format!("bunny-{method}.stl"));
        let out = edgelit()
            .arg("simplify")
            .arg(&input)
            .arg("-o")
            .arg(&output)
            .args(["--target-faces", "5000", "--method", method, "--json", "--hausdorff-samples", "20000"])
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let j = json_of(&out.stdout);
        assert_eq!(j["faces_in"], 69451);
        let faces = j["faces_out"].as_f64().unwrap();
        assert!((faces - 5000.0).abs() <= tolerance * 5000.0, "{method}: {faces}");
        // The bunny is about 155 mm wide; at 5000 faces the surface stays within a couple of mm.
        let h = j["hausdorff_mm"].as_f64().unwrap();
        assert!(h > 0.0 && h < 3.0, "{method}: {h}");
        hausdorff.insert(method, h);
        let r = inspect(&output);
        assert_clean(&r, 1);
        // The five holes in the bottom stay open.
        assert!(r["boundary_edges"].as_u64().unwrap() > 0);
    }
    assert!(hausdorff["qem"] <= 1.5 * hausdorff["merge"], "{hausdorff:?}");
}
