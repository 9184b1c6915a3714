//! `edgelit quad --method field` through the real binary: the JSON keys of issue 23, the quads
//! written, and bad input (exit 2 naming the problem, never a panic).

use assert_cmd::Command;
use std::f64::consts::TAU;
use std::fmt::Write as _;

fn edgelit() -> Command {
    Command::new(env!("CARGO_BIN_EXE_edgelit"))
}

/// OBJ text of an open tube of radius `r` around z, height `h`, `k` segments, `l` rings.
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

fn expect_input_error(args: &[&str], needle: &str) {
    let out = edgelit().args(args).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
    assert!(stderr.contains(needle), "{args:?}: expected {needle:?} in {stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
}

#[test]
fn field_method_writes_quads_and_reports_the_issue_keys() {
    let dir = tempfile::tempdir().unwrap();
    let (input, output) = (dir.path().join("tube.obj"), dir.path().join("quads.obj"));
    std::fs::write(&input, tube_obj(20.0, 80.0, 96, 60)).unwrap();
    let (i, o) = (input.to_str().unwrap(), output.to_str().unwrap());
    let spacing = (TAU * 20.0 / 32.0).to_string();
    let out = edgelit()
        .args(["quad", i, "-o", o, "--method", "field", "--spacing", &spacing, "--axis", "z", "--json"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for key in ["singularities", "quad_fraction", "regular_fraction", "coverage", "seconds", "quads"] {
        assert!(json.get(key).is_some(), "JSON key {key} missing: {json}");
    }
    assert_eq!(json["method"], "field");
    assert_eq!(json["align"], "curvature");
    assert_eq!(json["singularities"], 0, "{json}");
    assert_eq!(json["quad_fraction"], 1.0);
    let text = std::fs::read_to_string(&output).unwrap();
    let faces: Vec<&str> = text.lines().filter(|l| l.starts_with("f ")).collect();
    assert_eq!(faces.len() as u64, json["quads"].as_u64().unwrap());
    assert!(faces.iter().all(|f| f.split_whitespace().count() == 5), "every face is a quad");

    // --align up and a target count.
    let out = edgelit()
        .args(["quad", i, "-o", o, "--method", "field", "--target-quads", "400", "--align", "up", "--json"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(json["align"], "up");
    let quads = json["quads"].as_f64().unwrap();
    assert!((250.0..=550.0).contains(&quads), "{json}");
}

#[test]
fn field_bad_input_exits_2_naming_the_problem() {
    let dir = tempfile::tempdir().unwrap();
    let p = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    std::fs::write(p("tube.obj"), tube_obj(20.0, 80.0, 24, 8)).unwrap(); // 384 triangles
                                                                         // A fin: three triangles on the edge 1–2.
    std::fs::write(p("fin.obj"), "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 -1 0\nv 0 0 1\nf 1 2 3\nf 2 1 4\nf 1 2 5\n").unwrap();
    let out = p("out.obj");
    let field = |extra: &[&str]| {
        let mut v =
            vec!["quad".to_string(), p("tube.obj"), "-o".into(), out.clone(), "--method".into(), "field".into()];
        v.extend(extra.iter().map(|s| s.to_string()));
        v
    };
    let check = |args: Vec<String>, needle: &str| {
        let refs: Vec<&str> = args.iter().map(String::as_str).collect();
        expect_input_error(&refs, needle);
    };
    check(field(&["--target-quads", "5"]), "--target-quads 5");
    check(field(&["--target-quads", "0"]), "--target-quads 0");
    check(field(&["--target-quads", "1537"]), "at most 4");
    check(field(&["--spacing=-1"]), "--spacing");
    check(field(&["--spacing", "0"]), "--spacing");
    check(field(&["--grid", "8x4"]), "--grid");
    check(field(&["--wrap", "sphere"]), "--wrap");
    check(field(&["--align", "sideways"]), "--align");
    let mut fin = field(&[]);
    fin[1] = p("fin.obj");
    check(fin, "non-manifold");
    assert!(!std::path::Path::new(&out).exists(), "no output file after an error");
    // The grid method refuses the field's option.
    expect_input_error(&["quad", &p("tube.obj"), "-o", &out, "--spacing", "3"], "--spacing");
}

#[test]
fn pattern_style_field_draws_the_field_quads() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("ball.obj");
    let ball = edgelit::mesh::shapes::icosphere(4, 40.0);
    let mut text = Vec::new();
    edgelit::mesh::obj::write_obj(&mut text, &ball.points, &ball.faces).unwrap();
    std::fs::write(&input, text).unwrap();
    let mut svgs = Vec::new();
    for style in ["grid", "field"] {
        let svg = dir.path().join(format!("{style}.svg"));
        let out = edgelit()
            .args(["pattern", input.to_str().unwrap(), "-o", svg.to_str().unwrap(), "--style", style])
            .output()
            .unwrap();
        assert!(out.status.success(), "{style}: {}", String::from_utf8_lossy(&out.stderr));
        svgs.push(std::fs::read_to_string(&svg).unwrap());
    }
    assert!(svgs[1].len() > 1000, "the field plate has lines");
    assert_ne!(svgs[0], svgs[1], "field draws other quads than the grid");
    // The style name is checked like the others.
    let out = edgelit()
        .args([
            "pattern",
            input.to_str().unwrap(),
            "-o",
            dir.path().join("x.svg").to_str().unwrap(),
            "--style",
            "fields",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("grid, slices, depth, field"));
}
