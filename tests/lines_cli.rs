//! Issue [lines] through the real binary: every style's job burns no segment twice, the
//! contour and silhouette figures are reported (and met) on the demo scan, bad `--lines`,
//! `--style` and `--spacing` are exit-2 errors, and (when present) the real scans meet
//! contour_recall >= 0.9 in every style.

#[path = "support/scans.rs"]
mod scans;

use assert_cmd::Command;
use std::collections::HashSet;

fn edgelit() -> Command {
    Command::new(env!("CARGO_BIN_EXE_edgelit"))
}

fn run_json(args: &[&str]) -> serde_json::Value {
    let out = edgelit().args(args).output().unwrap();
    assert!(out.status.success(), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap()
}

fn expect_input_error(args: &[&str], needles: &[&str]) {
    let out = edgelit().args(args).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
    for n in needles {
        assert!(stderr.contains(n), "{args:?}: expected {n:?} in: {stderr}");
    }
    assert!(!stderr.contains("panicked"), "{stderr}");
}

/// The burned segments of a G-code program (G1 moves), in a direction-free form rounded to the
/// program's 3 decimals, with the power `S` they burn at.
fn burned_segments(gcode: &str) -> Vec<([(i64, i64); 2], String)> {
    let (mut x, mut y) = (0.0f64, 0.0f64);
    let mut power = String::new();
    let mut out = Vec::new();
    for line in gcode.lines() {
        let words: Vec<&str> = line.split_whitespace().collect();
        let burn = words.first().is_some_and(|w| *w == "G1");
        let travel = words.first().is_some_and(|w| *w == "G0");
        if !burn && !travel {
            continue;
        }
        let (mut nx, mut ny) = (x, y);
        for w in &words[1..] {
            if let Some(v) = w.strip_prefix('X') {
                nx = v.parse().unwrap();
            } else if let Some(v) = w.strip_prefix('Y') {
                ny = v.parse().unwrap();
            } else if let Some(v) = w.strip_prefix('S') {
                power = v.to_string();
            }
        }
        if burn && (nx != x || ny != y) {
            let a = ((x * 1000.0).round() as i64, (y * 1000.0).round() as i64);
            let b = ((nx * 1000.0).round() as i64, (ny * 1000.0).round() as i64);
            out.push((if a < b { [a, b] } else { [b, a] }, power.clone()));
        }
        (x, y) = (nx, ny);
    }
    out
}

#[test]
fn every_style_on_the_demo_scan_burns_no_segment_twice_and_draws_its_contours() {
    let dir = tempfile::tempdir().unwrap();
    for style in ["grid", "slices", "depth"] {
        let out = dir.path().join(style);
        // From three-quarters: straight from the front the smooth demo bust shows no interior
        // contour of 3 mm (only its outer silhouette).
        let report = run_json(&[
            "run",
            "--demo",
            "--out",
            out.to_str().unwrap(),
            "--json",
            "--style",
            style,
            "--view",
            "three-quarter-left",
        ]);
        let p = &report["pattern"];
        assert_eq!(p["style"], style);
        assert_eq!(p["lines"], "contours");
        let recall = p["contour_recall"].as_f64().expect("the demo bust has interior contours");
        assert!(p["contour_mm"].as_f64().unwrap() > 0.0);
        assert!(recall >= 0.9, "{style}: contour_recall {recall}");
        let sil = p["silhouette_recall"].as_f64().unwrap();
        assert!(sil >= 0.95, "{style}: silhouette_recall {sil}");
        let gcode = std::fs::read_to_string(out.join("job.gcode")).unwrap();
        let segments = burned_segments(&gcode);
        assert!(segments.len() > 100, "{style}: {} burned segments", segments.len());
        // The engraving (first operation, one pass, its own power); the cut may be repeated by
        // the material's passes.
        let engrave_power = segments[0].1.clone();
        let mut seen = HashSet::new();
        for (s, _) in segments.iter().filter(|(_, p)| *p == engrave_power) {
            assert!(seen.insert(*s), "{style}: segment {s:?} is burned twice");
        }
        assert!(seen.len() > 100, "{style}: {} engraved segments", seen.len());
    }
}

#[test]
fn bad_lines_style_and_spacing_are_exit_2_naming_the_choices_or_the_limit() {
    let dir = tempfile::tempdir().unwrap();
    let stl = dir.path().join("ball.stl");
    edgelit::mesh::load::save_mesh(&stl, &edgelit::mesh::shapes::icosphere(3, 30.0)).unwrap();
    let (s, out) = (stl.to_str().unwrap(), dir.path().join("out.svg"));
    let o = out.to_str().unwrap();
    expect_input_error(
        &["pattern", s, "-o", o, "--lines", "contours,ridges"],
        &["ridges", "contours, creases, suggestive"],
    );
    expect_input_error(&["pattern", s, "-o", o, "--style", "hatch"], &["hatch", "grid, slices, depth"]);
    expect_input_error(&["pattern", s, "-o", o, "--style", "slices", "--spacing", "0"], &["--spacing", "> 0"]);
    expect_input_error(&["pattern", s, "-o", o, "--style", "depth", "--spacing", "-1"], &["--spacing"]);
    expect_input_error(&["pattern", s, "-o", o, "--style", "slices", "--spacing", "0.01"], &["limit of 1000"]);
    let run_out = dir.path().join("run");
    expect_input_error(&["run", s, "--out", run_out.to_str().unwrap(), "--style", "rings"], &["grid, slices, depth"]);
    assert!(!out.exists(), "no output on error");
    assert!(!run_out.join("job.gcode").exists(), "no job on error");
}

#[test]
fn spacing_sets_the_pitch_of_the_slices() {
    let dir = tempfile::tempdir().unwrap();
    let stl = dir.path().join("ball.stl");
    edgelit::mesh::load::save_mesh(&stl, &edgelit::mesh::shapes::icosphere(4, 30.0)).unwrap();
    let o = dir.path().join("out.svg");
    let args = |spacing: &str| {
        run_json(&[
            "pattern",
            stl.to_str().unwrap(),
            "-o",
            o.to_str().unwrap(),
            "--json",
            "--style",
            "slices",
            "--spacing",
            spacing,
            "--lines",
            "none",
        ])
    };
    let (coarse, fine) = (args("6"), args("2"));
    assert_eq!(coarse["spacing_mm"], 6.0);
    // Rings of a sphere: the visible length grows as 1 / spacing (within the end effects).
    let ratio = fine["style_mm"].as_f64().unwrap() / coarse["style_mm"].as_f64().unwrap();
    assert!((ratio - 3.0).abs() < 0.3, "{ratio}");
}

/// The figure on the real scans: contour_recall >= 0.9 on nefertiti, igea, the
/// armadillo and the bunny in every style. Skips (saying so) without the scans.
#[test]
fn real_scans_meet_the_contour_recall_in_every_style() {
    let files = ["nefertiti-bust-100k.stl", "igea-head-269k.stl", "armadillo-346k.stl", "bunny-69k.stl"];
    let dir = tempfile::tempdir().unwrap();
    for file in files {
        let Some(path) = scans::scan_or_skip("real_scans_meet_the_contour_recall_in_every_style", file) else {
            continue;
        };
        for style in ["grid", "slices", "depth"] {
            let o = dir.path().join("p.svg");
            let json =
                run_json(&["pattern", path.to_str().unwrap(), "-o", o.to_str().unwrap(), "--json", "--style", style]);
            let recall = json["contour_recall"].as_f64().unwrap_or(0.0);
            eprintln!("{file} {style}: contour_recall {recall:.3} of {:.0} mm", json["contour_mm"].as_f64().unwrap());
            assert!(recall >= 0.9, "{file} {style}: contour_recall {recall}");
            assert!(json["silhouette_recall"].as_f64().unwrap() >= 0.95, "{file} {style}");
        }
    }
}

#[test]
fn views_styles_lays_the_styles_side_by_side_with_their_figures() {
    let dir = tempfile::tempdir().unwrap();
    let stl = dir.path().join("ball.stl");
    edgelit::mesh::load::save_mesh(&stl, &edgelit::mesh::shapes::icosphere(3, 30.0)).unwrap();
    let sheet = dir.path().join("sheet.png");
    let (s, o) = (stl.to_str().unwrap(), sheet.to_str().unwrap());
    let json = run_json(&["views", s, "-o", o, "--styles", "grid,slices,depth", "--json"]);
    let styles: Vec<&str> = json["styles"].as_array().unwrap().iter().map(|v| v["style"].as_str().unwrap()).collect();
    assert_eq!(styles, ["grid", "slices", "depth"]);
    for v in json["styles"].as_array().unwrap() {
        assert!(v["engrave_mm"].as_f64().unwrap() > 0.0, "{v}");
        assert!(v["silhouette_recall"].as_f64().unwrap() >= 0.95, "{v}");
    }
    let png = std::fs::read(&sheet).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    // Three cells side by side: wider than the one-style sheet.
    let one = dir.path().join("one.png");
    run_json(&["views", s, "-o", one.to_str().unwrap(), "--styles", "depth", "--json"]);
    let width = |bytes: &[u8]| u32::from_be_bytes(bytes[16..20].try_into().unwrap());
    assert!(width(&png) > 2 * width(&std::fs::read(&one).unwrap()));
    expect_input_error(&["views", s, "-o", o, "--styles", "grid,hatch"], &["hatch", "grid, slices, depth"]);
}
