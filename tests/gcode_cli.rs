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

/// An SVG as Inkscape 1.x saves it (namespaces, sodipodi metadata, layers, a CSS class, nested
/// transforms, an arc and a Bézier in relative path data, a circle): every burned point lies on
/// the drawn curves within the tolerance, the cut circle is whole, and nothing else is burned.
#[test]
fn inkscape_svg_with_curves_classes_and_transforms_burns_on_the_curves() {
    let dir = tempfile::tempdir().unwrap();
    let svg = dir.path().join("inkscape.svg");
    let out = dir.path().join("out.gcode");
    std::fs::write(
        &svg,
        r##"<?xml version="1.0" encoding="UTF-8" standalone="no"?>
<!-- Created with Inkscape (http://www.inkscape.org/) -->
<svg width="150mm" height="200mm" viewBox="0 0 300 400" version="1.1" id="svg1"
   inkscape:version="1.3.2 (091e20e, 2023-11-25)" sodipodi:docname="lamp.svg"
   xmlns:inkscape="http://www.inkscape.org/namespaces/inkscape"
   xmlns:sodipodi="http://sodipodi.sourceforge.net/DTD/sodipodi-0.dtd"
   xmlns="http://www.w3.org/2000/svg" xmlns:svg="http://www.w3.org/2000/svg">
  <sodipodi:namedview id="namedview1" pagecolor="#ffffff" inkscape:document-units="mm"/>
  <defs id="defs1"><style id="style1">.etch { stroke: #0000ff; stroke-width: 0.2 }</style></defs>
  <g inkscape:label="Layer 1" inkscape:groupmode="layer" id="layer1" transform="translate(20,40)">
    <g id="g5" transform="scale(2)">
      <path class="etch" style="fill:none;stroke-width:0.5" id="path1"
         d="m 10,10 a 20,20 0 0 1 40,0"/>
      <path class="etch" style="fill:none" id="path2" d="M 10,60 c 0,20 40,20 40,0"/>
    </g>
  </g>
  <g inkscape:label="cut" inkscape:groupmode="layer" id="layer2">
    <circle style="fill:none;stroke:#000000" id="path3" cx="150" cy="200" r="100"/>
  </g>
</svg>
"##,
    )
    .unwrap();
    let tol = 0.01;
    let o = edgelit(&["gcode", svg.to_str().unwrap(), "-o", out.to_str().unwrap(), "--json", "--tolerance", "0.01"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r = replay(&std::fs::read_to_string(&out).unwrap());
    // Plate mm: one user unit is 0.5 mm; the layer's translate(20,40) and scale(2) make a path
    // unit 1 mm, offset by (10, 20) mm. Machine y = 200 - plate y.
    let to_machine = |p: DVec2| DVec2::new(p.x, 200.0 - p.y);
    let arc_centre = to_machine(DVec2::new(10.0 + 30.0, 20.0 + 10.0));
    let cut_centre = to_machine(DVec2::new(75.0, 100.0));
    let bezier = |t: f64| {
        let u = 1.0 - t;
        let (p0, p1, p2, p3) = (DVec2::new(10., 60.), DVec2::new(10., 80.), DVec2::new(50., 80.), DVec2::new(50., 60.));
        to_machine(
            DVec2::new(10.0, 20.0) + p0 * u * u * u + p1 * 3.0 * u * u * t + p2 * 3.0 * u * t * t + p3 * t * t * t,
        )
    };
    let bezier_samples: Vec<DVec2> = (0..=4000).map(|i| bezier(i as f64 / 4000.0)).collect();
    // Written at three decimals: allow the rounding on top of the tolerance.
    let slack = tol + 0.002;
    let (mut on_arc, mut on_bezier, mut on_cut) = (0, 0, 0);
    for seg in &r.burned {
        for p in [
            DVec2::new(seg[0] as f64 / 1000.0, seg[1] as f64 / 1000.0),
            DVec2::new(seg[2] as f64 / 1000.0, seg[3] as f64 / 1000.0),
        ] {
            if (p.distance(cut_centre) - 50.0).abs() <= slack {
                on_cut += 1;
            } else if (p.distance(arc_centre) - 20.0).abs() <= slack && p.y >= arc_centre.y - slack {
                on_arc += 1;
            } else if bezier_samples.iter().map(|q| q.distance(p)).fold(f64::INFINITY, f64::min) <= slack + 0.01 {
                on_bezier += 1;
            } else {
                panic!("burned point {p} lies on none of the drawn curves");
            }
        }
    }
    assert!(on_arc > 20 && on_bezier > 10 && on_cut > 100, "{on_arc} {on_bezier} {on_cut}");
    // The cut is the whole circle once per pass: its burned length is 2πr per pass, less the
    // chords' shortfall (under 0.01% at this tolerance).
    let pt = |x: i64, y: i64| DVec2::new(x as f64, y as f64) / 1000.0;
    let on_circle = |p: DVec2| (p.distance(cut_centre) - 50.0).abs() <= slack;
    let cut_len: f64 = r
        .burned
        .iter()
        .filter(|s| on_circle(pt(s[0], s[1])) && on_circle(pt(s[2], s[3])))
        .map(|s| pt(s[0], s[1]).distance(pt(s[2], s[3])))
        .sum();
    let circumference = std::f64::consts::TAU * 50.0;
    let passes = (cut_len / circumference).round();
    assert!(passes >= 1.0 && (cut_len / passes - circumference).abs() < 0.05, "{cut_len} for {passes} passes");
}
