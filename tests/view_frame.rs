//! The subject's frame (`mesh::frame`) and the views it gives: the demo bust (always) and the
//! real scans (when the folder is there) against the subjects' fronts and ups judged by eye
//! (../shared/scans/README.md), scans without a front, and the `views` / `--view` CLI.

#[path = "support/scans.rs"]
mod scans;

use assert_cmd::Command;
use edgelit::mesh::demo::{demo_scan, DemoOptions};
use edgelit::mesh::frame::{find_frame, FrameOptions};
use edgelit::mesh::load::{load_mesh, LoadOptions};
use edgelit::mesh::shapes::grid;
use edgelit::mesh::Mesh;
use edgelit::pipeline::{mesh_stages, MeshStageOptions};
use glam::{DVec3, Vec3};

fn edgelit() -> Command {
    Command::new(env!("CARGO_BIN_EXE_edgelit"))
}

fn degrees(a: DVec3, b: DVec3) -> f64 {
    a.angle_between(b).to_degrees()
}

/// The demo bust faces −Y with +Z up (src/mesh/demo.rs): its frame says so, with the mirror
/// plane x = 0 found.
#[test]
fn the_demo_bust_faces_minus_y_and_stands_on_its_base() {
    let (mesh, _) = demo_scan(&DemoOptions { triangles: 20_000, seed: 3 });
    let f = find_frame(&mesh, &FrameOptions::default());
    assert!(degrees(f.up, DVec3::Z) < 5.0, "{f:?}");
    assert!(degrees(f.front, DVec3::NEG_Y) < 20.0, "{f:?}");
    let n = f.symmetry_normal.expect("the bust is mirror-symmetric");
    assert!(n.x.abs() > 0.99, "{n}");
    assert!(f.symmetry_error < 0.02 && f.warning.is_none(), "{f:?}");
    assert!((f.right - f.up.cross(f.front)).length() < 1e-9);
    assert!(f.confidence > 0.0 && f.confidence <= 1.0);
}

/// The demo bust turned by a quarter turn about X (now +Y up, its face toward +Z) and moved:
/// the same view relative to the subject.
#[test]
fn a_turned_and_moved_demo_gives_the_same_subject_frame() {
    let (mut mesh, _) = demo_scan(&DemoOptions { triangles: 20_000, seed: 3 });
    let q = glam::Quat::from_rotation_x(-std::f32::consts::FRAC_PI_2);
    for p in &mut mesh.points {
        *p = q * *p + Vec3::new(400.0, -20.0, 35.0);
    }
    mesh.recompute_normals();
    let f = find_frame(&mesh, &FrameOptions::default());
    assert!(degrees(f.up, DVec3::Y) < 5.0, "{f:?}");
    assert!(degrees(f.front, DVec3::Z) < 20.0, "{f:?}");
}

/// A plane, a single triangle and an empty mesh have no front: the file's axes and a warning,
/// no panic.
#[test]
fn scans_without_a_front_fall_back_to_the_file_axes_with_a_warning() {
    let one = Mesh::new(vec![Vec3::ZERO, Vec3::X, Vec3::Y], vec![[0, 1, 2]]);
    for mesh in [grid(20, 20, 1.0), one, Mesh::default()] {
        let f = find_frame(&mesh, &FrameOptions::default());
        assert!(f.warning.as_deref().is_some_and(|w| w.contains("no front") || w.contains("no area")), "{f:?}");
        assert_eq!((f.up, f.front, f.front_source), (DVec3::Y, DVec3::Z, "file"));
    }
}

/// The real scans as `run` builds them (the mesh stages: the Buddha's raw passes fused and its
/// holes capped, then repaired and simplified): the front within 20° of the table's (the bunny
/// within 100°), up within 5°: Igea, Nefertiti, the armadillo, the bunny and the Buddha (the
/// 1.95 M-triangle Buddha only in release builds: its stages are slow unoptimised; it stands on
/// its pedestal, not on its head). The face range map is in
/// [`the_face_range_map_faces_the_viewer_upright`].
#[test]
fn the_real_scans_face_the_viewer_upright() {
    scans_face_the_viewer_upright(
        "the_real_scans_face_the_viewer_upright",
        &[
            "igea-head-269k.stl",
            "nefertiti-bust-100k.stl",
            "armadillo-346k.stl",
            "bunny-69k.stl",
            "happy-buddha-rawscans-1949k.stl",
        ],
    );
}

/// The regression that had the subject's own up reverted: the Buddha as `run` builds it (its raw
/// passes fused, holes capped, then simplified) is wider at its seated base than at its head, so
/// the narrower-end rule stood it on its head. Its pedestal's planar underside (recessed behind
/// the rim) must win: up within 5° of +Y, found from a support of at least 3% of the surface.
/// Release builds only (the 1.95 M-triangle scan's stages are slow unoptimised).
#[test]
fn the_fused_buddha_stands_on_its_pedestal() {
    let test = "the_fused_buddha_stands_on_its_pedestal";
    if cfg!(debug_assertions) {
        eprintln!("{test}: only in release builds");
        return;
    }
    let Some(path) = scans::scan_or_skip(test, "happy-buddha-rawscans-1949k.stl") else { return };
    let mesh = load_mesh(&path, &LoadOptions::default()).unwrap().mesh;
    let stages = mesh_stages(mesh, &MeshStageOptions::default()).unwrap();
    assert!(stages.fuse.is_some(), "run fuses the Buddha's raw passes");
    let f = &stages.frame;
    assert!(degrees(f.up, DVec3::Y) < 5.0, "{f:?}");
    assert_eq!(f.up_source, "base", "{f:?}");
    assert!(f.cues.support_fraction >= 0.03, "{f:?}");
}

/// The face range map against the table: seen from where its scanner stood (the direction its
/// whole sheet faces with a margin, not its mean normal, which the brow and nose tip 7° down),
/// within 20° of the table's front, and upright by its mirror plane fitted about that direction.
/// Upright is measured as the plate shows it: the roll of the found up from the table's +Y, both
/// taken across the found front (an up at right angles to a front pitched by some degrees is that
/// many degrees off +Y whatever the roll, and the pitch is the front's tolerance). The head is
/// slightly rolled in the scan: 4.5° before the fuse's zipper joined the left ear to the cheek,
/// 5.5° since (the strip on one side only moves the mirror plane; the front pitched 6.3° down).
#[test]
fn the_face_range_map_faces_the_viewer_upright() {
    let test = "the_face_range_map_faces_the_viewer_upright";
    let Some(path) = scans::scan_or_skip(test, "face-rangemap-raw-166k.stl") else { return };
    let mesh = load_mesh(&path, &LoadOptions::default()).unwrap().mesh;
    let stages = mesh_stages(mesh, &MeshStageOptions::default()).unwrap();
    let f = &stages.frame;
    assert!(degrees(f.front, DVec3::Z) < 20.0, "{f:?}");
    let table_up = (DVec3::Y - f.front * DVec3::Y.dot(f.front)).normalize();
    let roll = degrees(f.up - f.front * f.up.dot(f.front), table_up);
    assert!(roll < 6.0, "roll {roll:.2}°: {f:?}");
    assert_eq!(stages.quad.axis_source, "given");
}

fn scans_face_the_viewer_upright(test: &str, files: &[&str]) {
    for (file, front, up, tolerance) in scans::SUBJECTS.into_iter().filter(|row| files.contains(&row.0)) {
        if file.starts_with("happy-buddha") && cfg!(debug_assertions) {
            eprintln!("{test}: {file} only in release builds");
            continue;
        }
        let Some(path) = scans::scan_or_skip(test, file) else { return };
        let mesh = load_mesh(&path, &LoadOptions::default()).unwrap().mesh;
        let stages = mesh_stages(mesh, &MeshStageOptions::default()).unwrap();
        let f = &stages.frame;
        assert!(degrees(f.up, up) < 5.0, "{file}: {f:?}");
        assert!(degrees(f.front, front) < tolerance, "{file}: {f:?}");
        // The quad stage wrapped around the subject's up.
        assert_eq!(stages.quad.axis_source, "given", "{file}");
    }
}

/// `edgelit views`: the sheet and its JSON (names, unit directions, one chosen: the front), and
/// `run`'s frame keys; an unknown `--view` exits 2 listing the names.
#[test]
fn views_cli_writes_the_sheet_and_names_the_choice() {
    let dir = tempfile::tempdir().unwrap();
    let scan = dir.path().join("demo.stl");
    let out = edgelit().args(["demo-scan", "-o"]).arg(&scan).args(["--triangles", "20000"]).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let png = dir.path().join("views.png");
    let out = edgelit().arg("views").arg(&scan).arg("-o").arg(&png).arg("--json").output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let views = json["views"].as_array().unwrap();
    assert!(json["seconds"].as_f64().unwrap() > 0.0);
    let names: Vec<&str> = views.iter().map(|v| v["name"].as_str().unwrap()).collect();
    for name in ["front", "three-quarter-left", "three-quarter-right", "left", "right", "back"] {
        assert!(names.contains(&name), "{names:?}");
    }
    let chosen: Vec<_> = views.iter().filter(|v| v["chosen"] == true).collect();
    assert_eq!(chosen.len(), 1, "{views:?}");
    assert_eq!(chosen[0]["name"], "front");
    let dir_of = |v: &serde_json::Value, key: &str| {
        let a: Vec<f64> = v[key].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
        DVec3::new(a[0], a[1], a[2])
    };
    assert!(degrees(dir_of(chosen[0], "view_dir"), DVec3::NEG_Y) < 20.0, "{chosen:?}");
    let scores: Vec<f64> = views.iter().map(|v| v["score"].as_f64().unwrap()).collect();
    assert_eq!(views[0]["chosen"], true, "the automatic choice leads the sheet");
    assert!(scores[1..].windows(2).all(|w| w[0] >= w[1]), "ranked: {scores:?}");
    for v in views {
        let (d, u) = (dir_of(v, "view_dir"), dir_of(v, "up_dir"));
        assert!((d.length() - 1.0).abs() < 1e-9 && (u.length() - 1.0).abs() < 1e-9 && d.dot(u).abs() < 1e-9);
    }
    let three_quarter = views.iter().find(|v| v["name"] == "three-quarter-right").unwrap();
    assert!((degrees(dir_of(three_quarter, "view_dir"), dir_of(chosen[0], "view_dir")) - 35.0).abs() < 1e-6);
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&png).unwrap()));
    let info = decoder.read_info().unwrap().info().clone();
    assert!(info.width > 600 && info.height > 400, "{}x{}", info.width, info.height);

    let out = edgelit()
        .args(["pattern"])
        .arg(&scan)
        .args(["-o"])
        .arg(dir.path().join("p.svg"))
        .args(["--view", "sideways"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("three-quarter-left") && stderr.contains("front") && !stderr.contains("panicked"),
        "{stderr}"
    );

    let run_dir = dir.path().join("run");
    let out = edgelit().arg("run").arg(&scan).arg("--out").arg(&run_dir).arg("--json").output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for key in ["view_dir", "up_dir", "front_source", "up_source", "symmetry_error", "confidence"] {
        assert!(!report[key].is_null() && !report["pattern"][key].is_null(), "{key}: {report}");
    }
    assert!(degrees(dir_of(&report, "view_dir"), DVec3::NEG_Y) < 20.0);
    assert!(degrees(dir_of(&report, "up_dir"), DVec3::Z) < 5.0);
    assert!(run_dir.join("views.png").is_file());
    assert!(String::from_utf8_lossy(&out.stderr).contains("views.png"));
}

/// Scans without a front through the binary: a plane, a line of slivers and a single triangle.
/// `pattern` never panics: it either draws the plate from the file's view (+Z, +Y up) with the
/// frame's warning in its JSON, or refuses the scan with an error naming the file and exit 2.
/// Today all three are refused before the frame is asked (the fuse stage finds nothing left of
/// an open sheet; the quad stage cannot wrap a flat mesh); the frame's own fallback is tested
/// above on the library.
#[test]
fn scans_without_a_front_fall_back_through_the_binary() {
    let dir = tempfile::tempdir().unwrap();
    let line = Mesh::new(
        (0..40).map(|i| Vec3::new(i as f32, 0.0, 0.0)).chain([Vec3::new(0.0, 1e-4, 0.0)]).collect(),
        (0..39).map(|i| [i, i + 1, 40]).collect(),
    );
    let one = Mesh::new(vec![Vec3::ZERO, Vec3::X * 10.0, Vec3::Y * 10.0], vec![[0, 1, 2]]);
    for (name, mesh) in [("plane", grid(30, 30, 2.0)), ("line", line), ("triangle", one)] {
        let scan = dir.path().join(format!("{name}.stl"));
        edgelit::mesh::load::save_mesh(&scan, &mesh).unwrap();
        let out = edgelit()
            .arg("pattern")
            .arg(&scan)
            .arg("-o")
            .arg(dir.path().join(format!("{name}.svg")))
            .arg("--json")
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!stderr.contains("panicked"), "{name}: {stderr}");
        match out.status.code() {
            Some(0) => {
                let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
                let warnings = json["warnings"].to_string();
                assert!(warnings.contains("no front"), "{name}: {json}");
                assert_eq!(json["front_source"], "file", "{name}: {json}");
            }
            Some(2) => assert!(stderr.contains(&format!("{name}.stl")), "{name}: {stderr}"),
            code => panic!("{name}: exit {code:?}: {stderr}"),
        }
    }
}
