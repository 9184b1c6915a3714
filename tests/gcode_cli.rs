//! `edgelit gcode` end to end: the real binary on generated patterns, the program read back with the
//! independent `gcode` crate.

use edgelit::pattern::{save_svg, Pattern, Polyline};
use glam::DVec2;
use std::path::Path;
use std::process::Command;

const PLATE: [f64; 2] = [150.0, 200.0];

fn edgelit(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_edgelit")).args(args).output().expect("run edgelit")
}

/// Writes the pattern SVG and runs `edgelit gcode --json` on it; returns the JSON and program text.
fn run_job(dir: &Path, pattern: &Pattern, extra: &[&str]) -> (serde_json::Value, String) {
    let svg = dir.join("in.svg");
    let out = dir.join("out.gcode");
    save_svg(&svg, pattern, PLATE).unwrap();
    let mut args = vec!["gcode", svg.to_str().unwrap(), "-o", out.to_str().unwrap(), "--json"];
    args.extend_from_slice(extra);
    let o = edgelit(&args);
    assert!(o.status.success(), "exit {:?}: {}", o.status.code(), String::from_utf8_lossy(&o.stderr));
    let json: serde_json::Value = serde_json::from_slice(&o.stdout).expect("one JSON object");
    (json, std::fs::read_to_string(&out).unwrap())
}

/// A segment as rounded integer µm end points, unordered.
type Key = [i64; 4];

fn key(a: [f64; 2], b: [f64; 2]) -> Key {
    let r = |v: f64| (v * 1000.0).round() as i64;
    let (p, q) = ((r(a[0]), r(a[1])), (r(b[0]), r(b[1])));
    let (p, q) = if p <= q { (p, q) } else { (q, p) };
    [p.0, p.1, q.0, q.1]
}

/// What the machine would do, read with the `gcode` crate: burned segments (G1 with S > 0),
/// laser-on runs, travel, all visited XY positions.
#[derive(Debug, Default)]
struct Replay {
    burned: Vec<Key>,
    runs: usize,
    travel: f64,
    positions: Vec<[f64; 2]>,
    s_values: Vec<f64>,
    m_codes: Vec<u32>,
    z_moves: Vec<f64>,
}

fn replay(text: &str) -> Replay {
    let program = gcode::parse(text).unwrap_or_else(|d| panic!("G-code does not parse: {d:?}"));
    let mut r = Replay::default();
    let (mut x, mut y) = (0.0f64, 0.0f64);
    let mut s = 0.0f64;
    let mut relative = false;
    let mut burning = false;
    for block in &program.blocks {
        for code in &block.codes {
            match code {
                gcode::Code::General(g) => {
                    let arg = |l: char| {
                        g.args.iter().find(|a| a.letter == l).map(|a| match a.value {
                            gcode::Value::Literal(v) => v as f64,
                            _ => panic!("non-literal value"),
                        })
                    };
                    match g.number.major() {
                        90 => relative = false,
                        91 => relative = true,
                        21 => {}
                        m @ (0 | 1) => {
                            if let Some(v) = arg('S') {
                                s = v;
                            }
                            if let Some(z) = arg('Z') {
                                assert!(relative, "Z moves are relative");
                                r.z_moves.push(z);
                            }
                            if arg('X').is_none() && arg('Y').is_none() {
                                continue;
                            }
                            assert!(!relative, "XY moves are absolute");
                            let (nx, ny) = (arg('X').unwrap_or(x), arg('Y').unwrap_or(y));
                            if m == 1 && s > 0.0 {
                                if !burning {
                                    r.runs += 1;
                                    r.s_values.push(s);
                                }
                                burning = true;
                                r.burned.push(key([x, y], [nx, ny]));
                            } else {
                                burning = false;
                                r.travel += ((nx - x).powi(2) + (ny - y).powi(2)).sqrt();
                            }
                            x = nx;
                            y = ny;
                            r.positions.push([x, y]);
                        }
                        other => panic!("unexpected G{other}"),
                    }
                }
                gcode::Code::Miscellaneous(m) => {
                    r.m_codes.push(m.number.major());
                    if let Some(a) = m.args.iter().find(|a| a.letter == 'S') {
                        if let gcode::Value::Literal(v) = a.value {
                            s = v as f64;
                        }
                    }
                }
                other => panic!("unexpected code {other:?}"),
            }
        }
    }
    r
}

/// Checks every line: under 80 characters, printable ASCII, `\n` endings, no exponent, no comment
/// after a command.
fn check_lines(text: &str) {
    assert!(text.ends_with('\n') && !text.contains('\r'));
    for line in text.lines() {
        assert!(line.len() < 80, "too long: {line}");
        assert!(line.chars().all(|c| (' '..='~').contains(&c)), "{line}");
        if !line.starts_with(';') {
            assert!(!line.contains(';') && !line.contains('('), "comment in a command line: {line}");
            assert!(!line.contains('e') && !line.contains('E'), "exponent: {line}");
        }
    }
}

/// The burned segments the input asks for, in machine coordinates (y flipped about the plate).
fn expected_engrave(pattern: &Pattern) -> Vec<Key> {
    let mut v: Vec<Key> = pattern
        .engrave
        .iter()
        .flat_map(|p| p.segments())
        .map(|[a, b]| key([a.x, PLATE[1] - a.y], [b.x, PLATE[1] - b.y]))
        .collect();
    v.sort_unstable();
    v.dedup();
    v
}

fn sorted(mut v: Vec<Key>) -> Vec<Key> {
    v.sort_unstable();
    v
}

fn seg(a: [f64; 2], b: [f64; 2]) -> Polyline {
    Polyline::open(vec![DVec2::from_array(a), DVec2::from_array(b)])
}

/// A closed quad grid on a torus seen from 50° above (every node of degree 4).
fn torus(n: usize, m: usize) -> Pattern {
    let node = |i: usize, j: usize| {
        let u = (i as f64 + 0.37) / n as f64 * std::f64::consts::TAU;
        let v = (j as f64 + 0.21) / m as f64 * std::f64::consts::TAU;
        let (x, y, z) = ((40.0 + 15.0 * v.cos()) * u.cos(), (40.0 + 15.0 * v.cos()) * u.sin(), 15.0 * v.sin());
        let a = 50f64.to_radians();
        [75.0 + x, 100.0 + y * a.cos() - z * a.sin()]
    };
    let mut engrave = Vec::new();
    for i in 0..n {
        for j in 0..m {
            engrave.push(seg(node(i, j), node((i + 1) % n, j)));
            engrave.push(seg(node(i, j), node(i, (j + 1) % m)));
        }
    }
    Pattern { engrave, cut: vec![] }
}

/// An open rows × cols grid of unit squares scaled by `step`: its boundary nodes that are not
/// corners have degree 3, the rest even.
fn open_grid(rows: usize, cols: usize, step: f64) -> Pattern {
    let p = |i: usize, j: usize| [10.0 + j as f64 * step, 10.0 + i as f64 * step];
    let mut engrave = Vec::new();
    for i in 0..=rows {
        for j in 0..=cols {
            if j < cols {
                engrave.push(seg(p(i, j), p(i, j + 1)));
            }
            if i < rows {
                engrave.push(seg(p(i, j), p(i + 1, j)));
            }
        }
    }
    Pattern { engrave, cut: vec![] }
}

fn star(centre: [f64; 2], spokes: usize, r: f64) -> Vec<Polyline> {
    (0..spokes)
        .map(|k| {
            let a = k as f64 / spokes as f64 * std::f64::consts::TAU + 0.1;
            seg(centre, [centre[0] + r * a.cos(), centre[1] + r * a.sin()])
        })
        .collect()
}

fn square(c: [f64; 2], half: f64) -> Polyline {
    Polyline::closed(vec![
        DVec2::new(c[0] - half, c[1] - half),
        DVec2::new(c[0] + half, c[1] - half),
        DVec2::new(c[0] + half, c[1] + half),
        DVec2::new(c[0] - half, c[1] + half),
    ])
}

#[test]
fn torus_grid_is_one_stroke_with_no_travel_between_strokes() {
    let dir = tempfile::tempdir().unwrap();
    let pattern = torus(30, 12);
    let (json, text) = run_job(dir.path(), &pattern, &[]);
    check_lines(&text);
    let r = replay(&text);
    assert_eq!(r.runs, 1);
    assert_eq!(json["strokes"], 1);
    assert_eq!(json["strokes_lower_bound"], 1);
    assert_eq!(sorted(r.burned.clone()), expected_engrave(&pattern));
    // The only travel is the move from the origin to the start of the one stroke.
    let first = r.positions[0];
    assert!((r.travel - (first[0].hypot(first[1]))).abs() < 1e-3, "{} vs {first:?}", r.travel);
    assert!((json["travel_mm"].as_f64().unwrap() - r.travel).abs() < 1e-3);
}

#[test]
fn odd_nodes_give_half_as_many_strokes_and_every_segment_is_burned_once() {
    let dir = tempfile::tempdir().unwrap();
    // 6 x 9 squares: odd nodes are the non-corner boundary nodes, 2·(5 + 8) = 26 → 13 strokes.
    let pattern = open_grid(6, 9, 7.0);
    let (json, text) = run_job(dir.path(), &pattern, &[]);
    check_lines(&text);
    let r = replay(&text);
    assert_eq!(r.runs, 13);
    assert_eq!(json["strokes"], 13);
    assert_eq!(json["strokes_lower_bound"], 13);
    let burned = sorted(r.burned.clone());
    let mut unique = burned.clone();
    unique.dedup();
    assert_eq!(burned.len(), unique.len(), "a segment burned twice");
    assert_eq!(burned, expected_engrave(&pattern));
    assert_eq!(json["segments_in"], (6 * 10 + 7 * 9) as u64);
    // 15 % of $30=1000 at the engrave feed.
    assert!(r.s_values.iter().all(|&s| s == 150.0));
    assert!(text.contains(" S150 F1800\n"));
}

#[test]
fn star_and_disconnected_pieces_reach_the_lower_bound() {
    let dir = tempfile::tempdir().unwrap();
    // A 7-spoke star: 8 odd nodes → 4; a square: 1; a lone segment: 1; a 3-spoke star: 4 odd → 2.
    let mut engrave = star([40.0, 40.0], 7, 20.0);
    engrave.push(square([110.0, 40.0], 10.0));
    engrave.push(seg([20.0, 150.0], [60.0, 170.0]));
    engrave.extend(star([110.0, 150.0], 3, 15.0));
    let pattern = Pattern { engrave, cut: vec![] };
    let (json, text) = run_job(dir.path(), &pattern, &[]);
    check_lines(&text);
    let r = replay(&text);
    assert_eq!(r.runs, 8);
    assert_eq!((json["strokes"].as_u64(), json["strokes_lower_bound"].as_u64()), (Some(8), Some(8)));
    assert_eq!(sorted(r.burned), expected_engrave(&pattern));
}

#[test]
fn duplicates_and_overlaps_are_burned_once() {
    let dir = tempfile::tempdir().unwrap();
    let pattern = Pattern {
        engrave: vec![
            seg([10.0, 10.0], [50.0, 10.0]),
            seg([50.0, 10.0], [10.0, 10.0]),
            seg([30.0, 10.0], [70.0, 10.0]),
            seg([10.0, 10.0], [10.004, 10.0]),
        ],
        cut: vec![],
    };
    let (json, text) = run_job(dir.path(), &pattern, &[]);
    let r = replay(&text);
    let y = PLATE[1] - 10.0;
    let expect = sorted(vec![key([10.0, y], [30.0, y]), key([30.0, y], [50.0, y]), key([50.0, y], [70.0, y])]);
    assert_eq!(sorted(r.burned), expect);
    assert_eq!(r.runs, 1);
    assert!((json["engrave_mm"].as_f64().unwrap() - 60.0).abs() < 1e-9);
}

#[test]
fn cut_runs_after_engrave_inner_first_with_air_assist() {
    let dir = tempfile::tempdir().unwrap();
    let pattern = Pattern {
        engrave: vec![seg([60.0, 60.0], [90.0, 60.0])],
        cut: vec![square([75.0, 100.0], 70.0), square([75.0, 100.0], 5.0)],
    };
    let (json, text) = run_job(dir.path(), &pattern, &[]);
    check_lines(&text);
    let r = replay(&text);
    // engrave S150, then hole S750, then outline S750.
    assert_eq!(r.s_values, vec![150.0, 750.0, 750.0]);
    assert_eq!(r.runs, 3);
    assert_eq!(json["strokes"], 3);
    assert_eq!(json["strokes_lower_bound"], 3);
    let lines: Vec<&str> = text.lines().collect();
    let first_cut = lines.iter().position(|l| l.starts_with("G1") && l.contains("S750")).unwrap();
    let m8 = lines.iter().position(|l| *l == "M8").unwrap();
    let engrave_line = lines.iter().position(|l| l.starts_with("G1") && l.contains("S150")).unwrap();
    assert!(engrave_line < m8 && m8 < first_cut, "air on between engrave and cut");
    // The hole (x 70..80 on the bed) is burned before the outline (x 5..145): the first cut run
    // stays inside the hole's x range.
    let first_run: Vec<&str> = lines[first_cut..].iter().take_while(|l| l.starts_with("G1")).copied().collect();
    assert_eq!(first_run.len(), 4, "{first_run:?}");
    for l in &first_run {
        let x: f64 = l.split(' ').find_map(|w| w.strip_prefix('X')).unwrap().parse().unwrap();
        assert!((70.0..=80.0).contains(&x), "outline cut before its hole: {l}");
    }
    // Laser off, then air off, at the end.
    assert_eq!(&lines[lines.len() - 2..], &["M5 S0", "M9"]);
    assert!(lines.contains(&"G21 G90") && lines.contains(&"M4 S0"));
    assert!((json["cut_mm"].as_f64().unwrap() - (560.0 + 40.0)).abs() < 1e-6);
    assert!(r.m_codes.contains(&8) && r.m_codes.contains(&9));
    assert!(r.z_moves.is_empty());
}

#[test]
fn header_names_source_profile_material_bounds_and_estimate() {
    let dir = tempfile::tempdir().unwrap();
    let (json, text) = run_job(
        dir.path(),
        &open_grid(3, 3, 10.0),
        &["--profile", "grbl-1.1-co2-40w", "--material", "acrylic-3mm-cast"],
    );
    let header: Vec<&str> = text.lines().take_while(|l| l.starts_with(';')).collect();
    let joined = header.join("\n");
    for needle in [
        "source: in.svg",
        "profile: grbl-1.1-co2-40w",
        "material: acrylic-3mm-cast",
        "bounds mm: X10.000..40.000 Y160.000..190.000",
        "estimate: ",
    ] {
        assert!(joined.contains(needle), "{needle} missing in\n{joined}");
    }
    for k in [
        "segments_in",
        "strokes",
        "strokes_lower_bound",
        "travel_mm",
        "engrave_mm",
        "cut_mm",
        "passes",
        "lines",
        "bounds_mm",
        "est_seconds",
        "naive_seconds",
        "seconds",
    ] {
        assert!(json.get(k).is_some(), "JSON key {k} missing: {json}");
    }
    assert_eq!(json["lines"].as_u64().unwrap() as usize, text.lines().count());
    assert_eq!(json["bounds_mm"], serde_json::json!([10.0, 160.0, 40.0, 190.0]));
    let (est, naive) = (json["est_seconds"].as_f64().unwrap(), json["naive_seconds"].as_f64().unwrap());
    assert!(est > naive && naive > 0.0, "acceleration makes the job slower than length/feed: {est} vs {naive}");
}

#[test]
fn every_position_is_inside_the_work_area() {
    let dir = tempfile::tempdir().unwrap();
    let (_, text) = run_job(dir.path(), &torus(16, 8), &["--plan-budget-ms", "0"]);
    for p in replay(&text).positions {
        assert!((0.0..=300.0).contains(&p[0]) && (0.0..=200.0).contains(&p[1]), "{p:?}");
    }
}

#[test]
fn same_input_gives_the_same_program() {
    let dir = tempfile::tempdir().unwrap();
    let mut pattern = open_grid(8, 8, 5.0);
    pattern.engrave.extend(star([120.0, 150.0], 9, 12.0));
    let (_, a) = run_job(dir.path(), &pattern, &[]);
    let (_, b) = run_job(dir.path(), &pattern, &[]);
    let body = |t: &str| t.lines().filter(|l| !l.starts_with(';')).collect::<Vec<_>>().join("\n");
    assert_eq!(body(&a), body(&b));
}

fn expect_input_error(args: &[&str], needle: &str) -> String {
    let o = edgelit(args);
    assert_eq!(o.status.code(), Some(2), "{}", String::from_utf8_lossy(&o.stderr));
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(err.contains(needle), "{needle:?} not in {err}");
    err
}

#[test]
fn empty_pattern_is_an_error_and_writes_no_file() {
    let dir = tempfile::tempdir().unwrap();
    let svg = dir.path().join("empty.svg");
    let out = dir.path().join("out.gcode");
    save_svg(&svg, &Pattern::default(), PLATE).unwrap();
    expect_input_error(&["gcode", svg.to_str().unwrap(), "-o", out.to_str().unwrap()], "empty pattern");
    assert!(!out.exists());
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1, "a stray file was left");
}

#[test]
fn pattern_outside_the_work_area_names_the_overflow() {
    let dir = tempfile::tempdir().unwrap();
    let svg = dir.path().join("big.svg");
    let out = dir.path().join("out.gcode");
    // x up to 312.5 on a 300 mm wide machine.
    let p = Pattern { engrave: vec![seg([10.0, 10.0], [312.5, 10.0])], cut: vec![] };
    save_svg(&svg, &p, PLATE).unwrap();
    expect_input_error(
        &["gcode", svg.to_str().unwrap(), "-o", out.to_str().unwrap()],
        "12.500 mm right of x = 300.000",
    );
    assert!(!out.exists());
}

#[test]
fn unknown_material_profile_and_unsupported_inputs_are_input_errors() {
    let dir = tempfile::tempdir().unwrap();
    let svg = dir.path().join("in.svg");
    let out = dir.path().join("out.gcode");
    save_svg(&svg, &open_grid(1, 1, 10.0), PLATE).unwrap();
    let (s, o) = (svg.to_str().unwrap(), out.to_str().unwrap());
    expect_input_error(&["gcode", s, "-o", o, "--material", "plywood-9mm"], "no material named \"plywood-9mm\"");
    expect_input_error(&["gcode", s, "-o", o, "--profile", "no-such-machine"], "no profile named \"no-such-machine\"");
    let stl = dir.path().join("scan.stl");
    std::fs::write(&stl, b"solid x\nendsolid x\n").unwrap();
    expect_input_error(&["gcode", stl.to_str().unwrap(), "-o", o], "scan.stl");
    let bad = dir.path().join("bad.svg");
    std::fs::write(&bad, r#"<svg viewBox="0 0 10 10"><path d="M0 0 L1 1" stroke="black"/></svg>"#).unwrap();
    expect_input_error(&["gcode", bad.to_str().unwrap(), "-o", o], "bad.svg");
    assert!(!out.exists());
}

/// A pattern SVG as Inkscape may leave it: layers by label, colours in style, relative paths.
#[test]
fn hand_edited_svg_by_colour_is_accepted() {
    let dir = tempfile::tempdir().unwrap();
    let svg = dir.path().join("edited.svg");
    let out = dir.path().join("out.gcode");
    std::fs::write(
        &svg,
        r#"<?xml version="1.0"?>
<svg xmlns="http://www.w3.org/2000/svg" width="150mm" height="200mm" viewBox="0 0 150 200">
  <g id="layer1"><path style="fill:none;stroke:#0000ff" d="m 10,10 h 20 v 20 h -20 z"/></g>
  <g id="layer2"><polygon points="5,5 145,5 145,195 5,195" style="stroke:#ff0000;fill:none"/></g>
</svg>"#,
    )
    .unwrap();
    let o = edgelit(&["gcode", svg.to_str().unwrap(), "-o", out.to_str().unwrap(), "--json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let json: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(json["strokes"], 2);
    let r = replay(&std::fs::read_to_string(&out).unwrap());
    assert_eq!(r.s_values, vec![150.0, 750.0]);
    // 4 + 4 sides, one outline side split where the cut starts nearest the engraving's end.
    assert_eq!(r.burned.len(), 9);
}
