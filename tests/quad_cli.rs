//! `edgelit quad` driven through the real binary: generated meshes with known answers, bad input,
//! and (when the folder is there) the real scans after decimation to ~20k faces.

#[path = "support/cluster_decimate.rs"]
mod cluster_decimate;
#[path = "support/scans.rs"]
mod scans;

use assert_cmd::Command;
use std::f64::consts::{PI, TAU};
use std::fmt::Write as _;
use std::path::Path;

fn edgelit() -> Command {
    Command::new(env!("CARGO_BIN_EXE_edgelit"))
}

/// OBJ text of an open tube of radius `r` around z, height `h`, `k` segments, `l` rings of quads
/// split into triangles.
fn tube_obj(r: f64, h: f64, k: usize, l: usize) -> String {
    let mut s = String::new();
    for j in 0..=l {
        for i in 0..k {
            let a = TAU * i as f64 / k as f64;
            writeln!(s, "v {} {} {}", r * a.cos(), r * a.sin(), h * j as f64 / l as f64).unwrap();
        }
    }
    let id = |i: usize, j: usize| j * k + i % k + 1;
    for j in 0..l {
        for i in 0..k {
            writeln!(s, "f {} {} {}", id(i, j), id(i + 1, j), id(i + 1, j + 1)).unwrap();
            writeln!(s, "f {} {} {}", id(i, j), id(i + 1, j + 1), id(i, j + 1)).unwrap();
        }
    }
    s
}

/// OBJ text of a UV sphere of radius `r` at the origin: `k` segments, `l` bands.
fn sphere_obj(r: f64, k: usize, l: usize) -> String {
    let mut s = String::new();
    writeln!(s, "v 0 0 {}", -r).unwrap();
    for j in 1..l {
        let lat = -PI / 2.0 + PI * j as f64 / l as f64;
        for i in 0..k {
            let lon = TAU * i as f64 / k as f64;
            writeln!(s, "v {} {} {}", r * lat.cos() * lon.cos(), r * lat.cos() * lon.sin(), r * lat.sin()).unwrap();
        }
    }
    writeln!(s, "v 0 0 {r}").unwrap();
    let ring = |i: usize, j: usize| 2 + (j - 1) * k + i % k; // j in 1..l
    let top = 2 + (l - 1) * k;
    for i in 0..k {
        writeln!(s, "f 1 {} {}", ring(i + 1, 1), ring(i, 1)).unwrap();
        writeln!(s, "f {top} {} {}", ring(i, l - 1), ring(i + 1, l - 1)).unwrap();
    }
    for j in 1..l - 1 {
        for i in 0..k {
            writeln!(s, "f {} {} {}", ring(i, j), ring(i + 1, j), ring(i + 1, j + 1)).unwrap();
            writeln!(s, "f {} {} {}", ring(i, j), ring(i + 1, j + 1), ring(i, j + 1)).unwrap();
        }
    }
    s
}

/// The `v` positions and `f` index lists of an OBJ file, read independently of the library.
fn read_obj(path: &Path) -> (Vec<[f64; 3]>, Vec<Vec<usize>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let (mut v, mut f) = (Vec::new(), Vec::new());
    for line in text.lines() {
        let mut w = line.split_whitespace();
        match w.next() {
            Some("v") => {
                let c: Vec<f64> = w.map(|x| x.parse().unwrap()).collect();
                v.push([c[0], c[1], c[2]]);
            }
            Some("f") => f.push(w.map(|x| x.parse::<usize>().unwrap()).collect()),
            _ => {}
        }
    }
    (v, f)
}

fn run_json(args: &[&str]) -> serde_json::Value {
    let out = edgelit().args(args).output().unwrap();
    assert!(out.status.success(), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn cylinder_grid_writes_exactly_u_by_v_quads_on_the_radius() {
    let dir = tempfile::tempdir().unwrap();
    let (input, output) = (dir.path().join("tube.obj"), dir.path().join("quads.obj"));
    let (r, k) = (12.0, 180);
    std::fs::write(&input, tube_obj(r, 50.0, k, 30)).unwrap();
    let json =
        run_json(&["quad", input.to_str().unwrap(), "-o", output.to_str().unwrap(), "--grid", "30x12", "--json"]);
    for key in ["wrap", "axis", "grid", "quads", "vertices", "coverage", "regular_fraction", "max_aspect", "seconds"] {
        assert!(json.get(key).is_some(), "JSON key {key} missing: {json}");
    }
    assert_eq!(json["wrap"], "cylinder");
    assert_eq!(json["grid"], serde_json::json!([30, 12]));
    assert_eq!(json["quads"], 360);
    assert_eq!(json["vertices"], 30 * 13);
    assert_eq!(json["coverage"], 1.0);
    assert_eq!(json["regular_fraction"], 1.0);
    let axis: Vec<f64> = json["axis"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
    assert!(axis[0].abs() < 1e-6 && axis[1].abs() < 1e-6 && (axis[2].abs() - 1.0).abs() < 1e-9, "{axis:?}");

    let (v, f) = read_obj(&output);
    assert_eq!((v.len(), f.len()), (390, 360));
    let inner = r * (PI / k as f64).cos();
    for p in &v {
        let rho = p[0].hypot(p[1]);
        assert!(rho >= inner - 1e-4 && rho <= r + 1e-4, "node at radius {rho}");
    }
    let mut used = vec![false; v.len()];
    for quad in &f {
        assert_eq!(quad.len(), 4, "f lines are quads");
        for &i in quad {
            assert!(i >= 1 && i <= v.len());
            used[i - 1] = true;
        }
    }
    assert!(used.iter().all(|&u| u), "only vertices that quads use are written");
}

#[test]
fn sphere_and_target_quads_through_the_cli() {
    let dir = tempfile::tempdir().unwrap();
    let (input, output) = (dir.path().join("ball.obj"), dir.path().join("quads.obj"));
    let r = 25.0;
    std::fs::write(&input, sphere_obj(r, 120, 60)).unwrap();
    let (i, o) = (input.to_str().unwrap(), output.to_str().unwrap());
    let json = run_json(&["quad", i, "-o", o, "--wrap", "sphere", "--grid", "40x20", "--json"]);
    assert_eq!((json["wrap"].as_str(), json["quads"].as_u64()), (Some("sphere"), Some(800)));
    let (v, _) = read_obj(&output);
    // between the faces' planes (each face spans 3° × 3°, so its plane is at least r·cos 3° from
    // the centre) and the sphere
    let inner = r * (PI / 60.0).cos();
    for p in &v {
        let d = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
        assert!(d >= inner - 1e-4 && d <= r + 1e-4, "node at distance {d}");
    }
    for n in [300u64, 3000] {
        let json = run_json(&["quad", i, "-o", o, "--wrap", "sphere", "--target-quads", &n.to_string(), "--json"]);
        let q = json["quads"].as_u64().unwrap() as f64;
        assert!((q - n as f64).abs() <= 0.2 * n as f64, "target {n}: {q}");
    }
}

#[test]
fn plane_wrap_and_explicit_axis_vector() {
    let dir = tempfile::tempdir().unwrap();
    let (input, output) = (dir.path().join("plate.obj"), dir.path().join("quads.obj"));
    let mut s = String::new();
    for y in 0..=20 {
        for x in 0..=20 {
            writeln!(s, "v {x} {y} 0").unwrap();
        }
    }
    for y in 0..20 {
        for x in 0..20 {
            let id = |x: usize, y: usize| y * 21 + x + 1;
            writeln!(s, "f {} {} {}", id(x, y), id(x + 1, y), id(x + 1, y + 1)).unwrap();
            writeln!(s, "f {} {} {}", id(x, y), id(x + 1, y + 1), id(x, y + 1)).unwrap();
        }
    }
    std::fs::write(&input, s).unwrap();
    let (i, o) = (input.to_str().unwrap(), output.to_str().unwrap());
    let json = run_json(&["quad", i, "-o", o, "--wrap", "plane", "--axis", "0,0,-2", "--grid", "8x5", "--json"]);
    assert_eq!(json["quads"], 40);
    assert_eq!(json["axis"], serde_json::json!([0.0, 0.0, -1.0]));
    let (v, _) = read_obj(&output);
    assert!(v.iter().all(|p| p[2].abs() < 1e-6 && p[0] >= 0.0 && p[0] <= 20.0));
}

fn expect_input_error(args: &[&str], needle: &str) {
    let out = edgelit().args(args).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
    assert!(stderr.contains(needle), "{args:?}: expected {needle:?} in {stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
}

#[test]
fn bad_input_exits_2_with_a_clear_message() {
    let dir = tempfile::tempdir().unwrap();
    let p = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    let out = p("out.obj");
    std::fs::write(p("tube.obj"), tube_obj(10.0, 30.0, 32, 8)).unwrap();
    std::fs::write(p("nofaces.obj"), "v 0 0 0\nv 1 0 0\nv 0 1 0\n").unwrap();
    std::fs::write(p("point.obj"), "v 1 1 1\nv 1 1 1\nv 1 1 1\nf 1 2 3\n").unwrap();
    std::fs::write(p("flat.obj"), "v 0 0 0\nv 10 0 0\nv 10 10 0\nv 0 10 0\nf 1 2 3\nf 1 3 4\n").unwrap();
    std::fs::write(p("empty.stl"), "").unwrap();

    expect_input_error(&["quad", &p("nofaces.obj"), "-o", &out], "no triangles");
    expect_input_error(&["quad", &p("point.obj"), "-o", &out], "zero area");
    expect_input_error(&["quad", &p("flat.obj"), "-o", &out], "flat");
    expect_input_error(&["quad", &p("empty.stl"), "-o", &out], "empty.stl");
    expect_input_error(&["quad", &p("missing.stl"), "-o", &out], "missing.stl");
    expect_input_error(&["quad", &p("tube.obj"), "-o", &out, "--grid", "0x5"], "--grid 0x5");
    expect_input_error(&["quad", &p("tube.obj"), "-o", &out, "--grid", "2x5"], "at least 3");
    expect_input_error(&["quad", &p("tube.obj"), "-o", &out, "--grid", "ten"], "UxV");
    expect_input_error(&["quad", &p("tube.obj"), "-o", &out, "--axis", "0,0,0"], "zero length");
    expect_input_error(&["quad", &p("tube.obj"), "-o", &out, "--axis", "up"], "--axis");
    expect_input_error(&["quad", &p("tube.obj"), "-o", &out, "--target-quads", "0"], "--target-quads");
    expect_input_error(&["quad", &p("tube.obj"), "-o", &out, "--grid", "8x4", "--target-quads", "9"], "--target-quads");
    expect_input_error(&["quad", &p("tube.obj"), "-o", &p("out.stl")], ".obj");
    expect_input_error(&["quad", &p("tube.obj"), "-o", &p("no/such/dir/out.obj")], "out.obj");
    assert!(!Path::new(&out).exists(), "no output file after an error");

    // --json: the error as one JSON object on stdout
    let o = edgelit().args(["quad", &p("flat.obj"), "-o", &out, "--json"]).output().unwrap();
    let json: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(json["exit_code"], 2);
    assert!(json["error"].as_str().unwrap().contains("flat.obj"), "{json}");
}

/// The acceptance figures of the issue on the real scans, after a ~20k-face decimation, with the
/// default wrap and grid. Skips when the scans folder is absent.
#[test]
fn real_scans_at_20k_faces_meet_coverage_and_regularity() {
    let Some(scans) = scans::scans_or_skip("real_scans_at_20k_faces_meet_coverage_and_regularity") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let options = edgelit::mesh::load::LoadOptions::default();
    for name in ["armadillo-346k", "igea-head-269k", "nefertiti-bust-100k", "bunny-69k"] {
        let src = scans.join(format!("{name}.stl"));
        if !src.exists() {
            eprintln!("skipping {name}: {} not found", src.display());
            continue;
        }
        let loaded = edgelit::mesh::load::load_mesh(&src, &options).unwrap();
        let small = cluster_decimate::decimate_to(&loaded.mesh, 20_000);
        assert!((small.faces.len() as f64 - 20_000.0).abs() < 2_000.0, "{name}: {}", small.faces.len());
        let input = dir.path().join(format!("{name}-20k.stl"));
        edgelit::mesh::load::save_mesh(&input, &small).unwrap();
        let output = dir.path().join(format!("{name}-quads.obj"));
        let json =
            run_json(&["quad", input.to_str().unwrap(), "-o", output.to_str().unwrap(), "--units", "mm", "--json"]);
        eprintln!("{name}: {json}");
        let (coverage, regular) = (json["coverage"].as_f64().unwrap(), json["regular_fraction"].as_f64().unwrap());
        assert!(coverage >= 0.9, "{name}: coverage {coverage}");
        assert!(regular >= 0.95, "{name}: regular_fraction {regular}");
        let quads = json["quads"].as_f64().unwrap();
        assert!((quads - 5_000.0).abs() <= 1_000.0, "{name}: {quads} quads from ~20k faces");
        let (_, f) = read_obj(&output);
        assert_eq!(f.len() as f64, quads);
    }
}
