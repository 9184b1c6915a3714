//! `edgelit pattern` and its library entry point `view::make_pattern`: hidden lines against
//! analytic cases, clearance / tab / plate checks computed independently on generated meshes,
//! bad input, and (when the folder is there) the real scans after decimation to ~20k faces.

#[path = "support/cluster_decimate.rs"]
mod cluster_decimate;
#[path = "support/scans.rs"]
mod scans;

use assert_cmd::Command;
use edgelit::mesh::load::{load_mesh, save_mesh, LoadOptions};
use edgelit::mesh::{Mesh, QuadMesh};
use edgelit::pattern::{load_svg, Pattern};
use edgelit::view::lines::{LineSet, Style};
use edgelit::view::orient::ViewChoice;
use edgelit::view::{make_pattern, PatternOptions};
use glam::{DVec2, DVec3};
use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::Path;

fn edgelit() -> Command {
    Command::new(env!("CARGO_BIN_EXE_edgelit"))
}

fn run_json(args: &[&str]) -> serde_json::Value {
    let out = edgelit().args(args).output().unwrap();
    assert!(out.status.success(), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap()
}

fn expect_input_error(args: &[&str], needle: &str) {
    let out = edgelit().args(args).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
    assert!(stderr.contains(needle), "{args:?}: expected {needle:?} in: {stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
}

/// A closed quad mesh: the faces of `[-1, 1]³` cut into `n × n` quads, wound outward, scaled
/// by `half` and moved to `center`; `spherize` pushes every point onto the sphere of radius `half`.
fn cube_quads(n: usize, half: f64, center: DVec3, spherize: bool) -> QuadMesh {
    let mut ids: HashMap<[i64; 3], u32> = HashMap::new();
    let mut points = Vec::new();
    let mut quads = Vec::new();
    // (normal axis, sign): u, v axes chosen so that u × v = outward normal.
    let faces = [(0, 1.0), (0, -1.0), (1, 1.0), (1, -1.0), (2, 1.0), (2, -1.0)];
    for (axis, sign) in faces {
        let (ua, va) = ((axis + 1) % 3, (axis + 2) % 3);
        let mut id = |i: usize, j: usize| {
            let mut c = [0.0f64; 3];
            c[axis] = sign;
            c[ua] = -1.0 + 2.0 * i as f64 / n as f64;
            c[va] = -1.0 + 2.0 * j as f64 / n as f64;
            let key = c.map(|x| (x * 1e6).round() as i64);
            *ids.entry(key).or_insert_with(|| {
                let d = DVec3::from_array(c);
                let p = if spherize { d.normalize() * half } else { d * half };
                points.push((p + center).as_vec3());
                (points.len() - 1) as u32
            })
        };
        for i in 0..n {
            for j in 0..n {
                let q = [id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1)];
                quads.push(if sign > 0.0 { q } else { [q[0], q[3], q[2], q[1]] });
            }
        }
    }
    QuadMesh { points, quads }
}

fn merge(a: &QuadMesh, b: &QuadMesh) -> QuadMesh {
    let mut points = a.points.clone();
    let base = points.len() as u32;
    points.extend(&b.points);
    let mut quads = a.quads.clone();
    quads.extend(b.quads.iter().map(|q| q.map(|v| v + base)));
    QuadMesh { points, quads }
}

/// The quads split into triangles (the surface of a quad OBJ).
fn triangles_of(q: &QuadMesh) -> Mesh {
    let faces = q.quads.iter().flat_map(|c| [[c[0], c[1], c[2]], [c[0], c[2], c[3]]]).collect();
    Mesh::new(q.points.clone(), faces)
}

/// Distinct edges by point ids (the generators above weld their points).
fn edges_of(q: &QuadMesh) -> Vec<(DVec3, DVec3)> {
    let mut seen = std::collections::HashSet::new();
    let mut out = Vec::new();
    for c in &q.quads {
        for k in 0..4 {
            let (a, b) = (c[k], c[(k + 1) % 4]);
            if seen.insert((a.min(b), a.max(b))) {
                out.push((q.points[a as usize].as_dvec3(), q.points[b as usize].as_dvec3()));
            }
        }
    }
    out
}

fn segments(p: &Pattern) -> Vec<[DVec2; 2]> {
    p.engrave.iter().flat_map(|l| l.segments().collect::<Vec<_>>()).collect()
}

fn point_segment_distance(p: DVec2, a: DVec2, b: DVec2) -> f64 {
    let ab = b - a;
    let t = if ab.length_squared() > 0.0 { ((p - a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0) } else { 0.0 };
    p.distance(a + ab * t)
}

fn near_any(p: DVec2, segs: &[[DVec2; 2]], tol: f64) -> bool {
    segs.iter().any(|s| point_segment_distance(p, s[0], s[1]) <= tol)
}

/// The view eye direction for `--view az,el` with up = y (front +z, right +x), from the
/// documented formula.
fn eye(az: f64, el: f64) -> DVec3 {
    let (a, e) = (az.to_radians(), el.to_radians());
    DVec3::new(e.cos() * a.sin(), e.sin(), e.cos() * a.cos())
}

/// Options for a quad mesh whose own triangles are the surface (as for a quad OBJ): the quad
/// edges lie on it, so no allowance for chords is needed.
fn options_at(az: f64, el: f64) -> PatternOptions {
    let mut o = PatternOptions { view: ViewChoice::Angles { az, el }, up: Some(DVec3::Y), ..PatternOptions::default() };
    o.hidden.chord_factor = 0.0;
    // The wireframe alone (the grid style, no contours, no silhouette line: those are
    // tests/lines_cli.rs's).
    o.lines.style = Style::Grid;
    o.silhouette = false;
    o.lines.lines = LineSet { contours: false, creases: false, suggestive: false };
    o
}

/// A quad-meshed sphere seen orthographically keeps exactly its front hemisphere: every edge
/// clearly in front (both ends more than one grid step from the silhouette) is drawn completely,
/// nothing is drawn that does not lie on a front or silhouette edge, and the length lies between
/// the front edges' length and that plus the silhouette edges'.
#[test]
fn sphere_keeps_exactly_its_front_hemisphere() {
    let (n, r) = (12, 40.0);
    let sphere = cube_quads(n, r, DVec3::ZERO, true);
    let (az, el) = (23.0, 17.0);
    let (pattern, report) = make_pattern(&sphere, &triangles_of(&sphere), &options_at(az, el)).unwrap();
    let e = eye(az, el);
    assert!(report.transform.projector.camera.eye.distance(e) < 1e-9);
    let to_plate = |p: DVec3| report.transform.model_to_plate(p);
    // One grid step on the cube sphere is at most 90° / n · 1.5 of arc.
    let margin = (90.0f64 / n as f64 * 1.5).to_radians().sin() * r;
    let (mut front, mut near) = (Vec::new(), Vec::new());
    for (a, b) in edges_of(&sphere) {
        let (da, db) = (a.dot(e), b.dot(e));
        let seg = [to_plate(a), to_plate(b)];
        if da > margin && db > margin {
            front.push(seg);
        } else if da > -margin || db > -margin {
            near.push(seg);
        }
    }
    let out = segments(&pattern);
    let length = |s: &[[DVec2; 2]]| s.iter().map(|s| s[0].distance(s[1])).sum::<f64>();
    for s in &front {
        for k in 0..=10 {
            let p = s[0].lerp(s[1], k as f64 / 10.0);
            assert!(near_any(p, &out, 0.01), "front edge point {p} not engraved");
        }
    }
    let allowed: Vec<[DVec2; 2]> = front.iter().chain(&near).copied().collect();
    for s in &out {
        let mid = (s[0] + s[1]) / 2.0;
        assert!(near_any(mid, &allowed, 0.01), "engraved {s:?} lies on no front edge");
    }
    let (total, lo, hi) = (length(&out), length(&front), length(&front) + length(&near));
    assert!(total >= lo - 0.01 && total <= hi + 0.01, "{lo} <= {total} <= {hi}");
    // About half of the wireframe was removed.
    assert!((report.hidden_removed_mm / (report.hidden_removed_mm + report.engrave_mm) - 0.5).abs() < 0.1);
}

/// Whether the ray from `p` towards the viewer passes through the inside of the axis-aligned
/// box `center ± half` (shrunk a little, so that rays along a face do not count).
fn ray_hits_box(p: DVec3, dir: DVec3, center: DVec3, half: f64) -> bool {
    let h = half - 1e-6;
    let (mut t0, mut t1) = (1e-6f64, f64::INFINITY);
    for k in 0..3 {
        let (o, d, lo, hi) = (p[k], dir[k], center[k] - h, center[k] + h);
        if d.abs() < 1e-15 {
            if o <= lo || o >= hi {
                return false;
            }
        } else {
            let (a, b) = ((lo - o) / d, (hi - o) / d);
            t0 = t0.max(a.min(b));
            t1 = t1.min(a.max(b));
        }
    }
    t0 < t1
}

/// A box behind a box loses exactly the part of its lines that the front box (and its own front)
/// hides: the engraved length matches an analytic ray-box visibility integral, and every engraved
/// piece is analytically visible.
#[test]
fn box_behind_box_loses_exactly_the_occluded_part() {
    let (ca, ha) = (DVec3::new(0.0, 0.0, 25.0), 10.0);
    let (cb, hb) = (DVec3::new(5.0, 3.0, -30.0), 30.0);
    let scene = merge(&cube_quads(4, ha, ca, false), &cube_quads(6, hb, cb, false));
    let (az, el) = (20.0, 15.0);
    let (pattern, report) = make_pattern(&scene, &triangles_of(&scene), &options_at(az, el)).unwrap();
    let e = eye(az, el);
    let visible = |p: DVec3| !ray_hits_box(p, e, ca, ha) && !ray_hits_box(p, e, cb, hb);
    let to_plate = |p: DVec3| report.transform.model_to_plate(p);
    let (mut expected, mut transitions, mut occluded_by_a) = (0.0f64, 0usize, 0.0f64);
    let mut visible_pieces: Vec<[DVec2; 2]> = Vec::new();
    let steps = 2000;
    for (a, b) in edges_of(&scene) {
        let len = to_plate(a).distance(to_plate(b));
        let mut prev = None;
        for k in 0..steps {
            let t = (k as f64 + 0.5) / steps as f64;
            let p = a.lerp(b, t);
            let v = visible(p);
            if v {
                expected += len / steps as f64;
                let (s0, s1) = (a.lerp(b, k as f64 / steps as f64), a.lerp(b, (k + 1) as f64 / steps as f64));
                visible_pieces.push([to_plate(s0), to_plate(s1)]);
            } else if ray_hits_box(p, e, ca, ha) && !ray_hits_box(p, e, cb, hb) {
                occluded_by_a += len / steps as f64;
            }
            if prev.is_some_and(|pv| pv != v) {
                transitions += 1;
            }
            prev = Some(v);
        }
    }
    assert!(occluded_by_a > 50.0, "the scene must hide part of the back box: {occluded_by_a}");
    let got = report.engrave_mm;
    eprintln!("engraved {got:.2} mm, analytic {expected:.2} mm, {transitions} visibility changes");
    // Each visibility change may be off by half a pixel (0.05 mm) plus the closing of short gaps.
    let tolerance = 0.2 * transitions as f64 + 1e-3 * expected;
    assert!((got - expected).abs() <= tolerance, "engraved {got} mm, analytic {expected} mm (±{tolerance})");
    for s in segments(&pattern) {
        for k in 1..4 {
            let p = s[0].lerp(s[1], k as f64 / 4.0);
            assert!(near_any(p, &visible_pieces, 0.2), "engraved point {p} is hidden analytically");
        }
    }
}

/// The independent checks of a finished pattern: every engrave point inside the cut contour at
/// least `offset` from it, none on the tab, everything inside the plate minus the margin.
fn check_layout(p: &Pattern, json: &serde_json::Value, offset: f64, plate: [f64; 2], margin: f64) {
    assert_eq!(p.cut.len(), 1, "one cut contour");
    let cut = &p.cut[0];
    assert!(cut.closed);
    let poly = &cut.points;
    let inside = |q: DVec2| {
        let mut c = false;
        for i in 0..poly.len() {
            let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
            if (a.y > q.y) != (b.y > q.y) && q.x < a.x + (q.y - a.y) * (b.x - a.x) / (b.y - a.y) {
                c = !c;
            }
        }
        c
    };
    let clearance = |q: DVec2| {
        (0..poly.len())
            .map(|i| point_segment_distance(q, poly[i], poly[(i + 1) % poly.len()]))
            .fold(f64::INFINITY, f64::min)
    };
    let tab: Vec<f64> = json["tab_mm"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    let mut checked = 0;
    for s in segments(p) {
        let n = (s[0].distance(s[1]) / 0.5).ceil().max(1.0) as usize;
        for k in 0..=n {
            let q = s[0].lerp(s[1], k as f64 / n as f64);
            assert!(inside(q), "engrave point {q} outside the cut contour");
            let d = clearance(q);
            assert!(d >= offset, "engrave point {q} only {d} mm from the cut (offset {offset})");
            assert!(!(q.x >= tab[0] && q.x <= tab[2] && q.y >= tab[1] && q.y <= tab[3]), "engraving on the tab at {q}");
            checked += 1;
        }
    }
    assert!(checked > 100);
    // The tab hangs under the object: the cut path reaches its bottom (plus half the kerf).
    let ymax = poly.iter().map(|q| q.y).fold(f64::NEG_INFINITY, f64::max);
    assert!((ymax - tab[3] - 0.1).abs() < 0.02, "{ymax} vs tab bottom {}", tab[3]);
    assert!(inside(DVec2::new(tab[0] + 0.05, tab[3] - 0.05)) && inside(DVec2::new(tab[2] - 0.05, tab[3] - 0.05)));
    assert!(((tab[2] - tab[0]) - 60.0).abs() < 1e-6 && ((tab[3] - tab[1]) - 8.0).abs() < 1e-6);
    for q in p.engrave.iter().chain(&p.cut).flat_map(|l| &l.points) {
        assert!(q.x >= margin - 1e-6 && q.x <= plate[0] - margin + 1e-6, "{q} outside the plate margin");
        assert!(q.y >= margin - 1e-6 && q.y <= plate[1] - margin + 1e-6, "{q} outside the plate margin");
    }
}

fn pattern_cli(input: &Path, out: &Path, extra: &[&str]) -> (Pattern, serde_json::Value) {
    let mut args = vec!["pattern", input.to_str().unwrap(), "-o", out.to_str().unwrap(), "--json"];
    args.extend_from_slice(extra);
    let json = run_json(&args);
    let svg = load_svg(out).unwrap();
    assert_eq!(svg.size_mm, Some([json["plate_mm"][0].as_f64().unwrap(), json["plate_mm"][1].as_f64().unwrap()]));
    (svg.pattern, json)
}

#[test]
fn demo_bust_scan_to_pattern_keeps_clearance_tab_and_margin() {
    let dir = tempfile::tempdir().unwrap();
    let (mesh, _) = edgelit::mesh::demo::demo_scan(&edgelit::mesh::demo::DemoOptions { triangles: 20_000, seed: 3 });
    let stl = dir.path().join("bust.stl");
    save_mesh(&stl, &mesh).unwrap();
    let (out, png) = (dir.path().join("bust.svg"), dir.path().join("bust.png"));
    let (p, json) = pattern_cli(&stl, &out, &["--png", png.to_str().unwrap()]);
    for key in [
        "view",
        "quads_in",
        "engrave_segments",
        "engrave_mm",
        "hidden_removed_mm",
        "cut_contours",
        "cut_mm",
        "plate_mm",
        "scale",
        "bounds_mm",
        "dropped_pieces",
        "seconds",
    ] {
        assert!(!json[key].is_null(), "missing {key}: {json}");
    }
    check_layout(&p, &json, 4.0, [150.0, 200.0], 5.0);
    assert!(json["engrave_segments"].as_u64().unwrap() >= 500, "{json}");
    assert_eq!(
        json["engrave_segments"].as_u64().unwrap() as usize,
        p.engrave.iter().map(|l| l.segments().count()).sum::<usize>()
    );
    let length: f64 = p.engrave.iter().map(|l| l.length()).sum();
    assert!((length - json["engrave_mm"].as_f64().unwrap()).abs() < 0.5);
    // The PNG is a real picture of the plate (and the base under it).
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&png).unwrap()));
    let reader = decoder.read_info().unwrap();
    let info = reader.info();
    assert!(info.width >= 600 && info.height >= 800, "{}x{}", info.width, info.height);
    // Mirroring flips x about the plate centre and changes nothing else.
    let mirrored = dir.path().join("mirrored.svg");
    let (m, mj) = pattern_cli(&stl, &mirrored, &["--mirror"]);
    assert_eq!(m.engrave.len(), p.engrave.len());
    let b = |j: &serde_json::Value, k: usize| j["bounds_mm"][k].as_f64().unwrap();
    assert!((b(&mj, 0) - (150.0 - b(&json, 2))).abs() < 1e-6 && (b(&mj, 1) - b(&json, 1)).abs() < 1e-6);
}

#[test]
fn icosphere_pattern_on_a_custom_plate_with_silhouette_and_given_scale() {
    let dir = tempfile::tempdir().unwrap();
    let stl = dir.path().join("ball.stl");
    save_mesh(&stl, &edgelit::mesh::shapes::icosphere(4, 30.0)).unwrap();
    let out = dir.path().join("ball.svg");
    let (p, json) = pattern_cli(
        &stl,
        &out,
        &["--plate", "120x140", "--margin", "3", "--outline-offset", "6", "--silhouette", "--style", "grid"],
    );
    check_layout(&p, &json, 6.0, [120.0, 140.0], 3.0);
    // The silhouette of a sphere is a circle of (plate) radius 30·scale: one closed engrave line
    // (in the grid style; the slices would add closed rings of their own).
    let scale = json["scale"].as_f64().unwrap();
    let circles: Vec<_> =
        p.engrave.iter().filter(|l| l.points.len() > 50 && l.points[0] == *l.points.last().unwrap()).collect();
    assert_eq!(circles.len(), 1);
    let c = circles[0];
    let centre = c.points.iter().fold(DVec2::ZERO, |s, q| s + *q) / c.points.len() as f64;
    for q in &c.points {
        let r = q.distance(centre);
        assert!((r - 30.0 * scale).abs() < 0.02 * 30.0 * scale, "silhouette radius {r} vs {}", 30.0 * scale);
    }
    // The width is the sphere plus the offsets plus the kerf: the fit is tight in x.
    let w = json["bounds_mm"][2].as_f64().unwrap() - json["bounds_mm"][0].as_f64().unwrap();
    assert!((w - 114.0).abs() < 0.05, "{w}");
    // A given scale that fits is kept; one that does not is an error.
    let (_, j2) = pattern_cli(&stl, &out, &["--scale", "1.0"]);
    assert_eq!(j2["scale"].as_f64().unwrap(), 1.0);
    expect_input_error(&["pattern", stl.to_str().unwrap(), "-o", out.to_str().unwrap(), "--scale", "3"], "--scale 3");
}

#[test]
fn quad_obj_input_view_names_and_the_gcode_path() {
    let dir = tempfile::tempdir().unwrap();
    let q = cube_quads(8, 20.0, DVec3::ZERO, true);
    let mut obj = String::new();
    for p in &q.points {
        writeln!(obj, "v {} {} {}", p.x, p.y, p.z).unwrap();
    }
    for c in &q.quads {
        writeln!(obj, "f {} {} {} {}", c[0] + 1, c[1] + 1, c[2] + 1, c[3] + 1).unwrap();
    }
    let input = dir.path().join("ball.obj");
    std::fs::write(&input, obj).unwrap();
    let out = dir.path().join("ball.svg");
    let (_, json) = pattern_cli(&input, &out, &["--view", "left", "--axis", "y", "--units", "mm"]);
    assert_eq!(json["view"], serde_json::json!([-90.0, 0.0, 0.0]));
    assert_eq!(json["quads_in"].as_u64().unwrap(), 384);
    let (_, keep) = pattern_cli(&input, &out, &["--view", "30,10", "--axis", "y", "--hidden", "keep", "--roll", "15"]);
    assert_eq!(keep["view"], serde_json::json!([30.0, 10.0, 15.0]));
    assert!(keep["hidden_removed_mm"].as_f64().unwrap().abs() < 1e-9);
    // The pattern SVG goes on to G-code; so does the OBJ itself (the pattern stage runs first).
    let gcode = dir.path().join("ball.gcode");
    let from_svg = run_json(&["gcode", out.to_str().unwrap(), "-o", gcode.to_str().unwrap(), "--json"]);
    assert!(from_svg["engrave_mm"].as_f64().unwrap() > 100.0);
    let from_obj = run_json(&["gcode", input.to_str().unwrap(), "-o", gcode.to_str().unwrap(), "--json"]);
    assert!(from_obj["engrave_mm"].as_f64().unwrap() > 100.0 && from_obj["cut_mm"].as_f64().unwrap() > 100.0);
    // A pattern SVG given to `pattern` is written back and previewed as it is.
    let again = dir.path().join("again.svg");
    let png = dir.path().join("again.png");
    let j = run_json(&[
        "pattern",
        out.to_str().unwrap(),
        "-o",
        again.to_str().unwrap(),
        "--png",
        png.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(j["cut_contours"].as_u64(), Some(1));
    assert_eq!(load_svg(&again).unwrap().pattern, load_svg(&out).unwrap().pattern);
    assert!(png.exists());
}

#[test]
fn bad_input_is_a_clear_error_with_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let stl = dir.path().join("ball.stl");
    save_mesh(&stl, &edgelit::mesh::shapes::icosphere(3, 30.0)).unwrap();
    let (s, out) = (stl.to_str().unwrap(), dir.path().join("out.svg"));
    let o = out.to_str().unwrap();
    expect_input_error(&["pattern", s, "-o", o, "--plate", "50x50"], "smaller than the base tab");
    expect_input_error(&["pattern", s, "-o", o, "--outline-offset", "-500", "--scale", "1"], "larger than the shape");
    expect_input_error(&["pattern", s, "-o", o, "--view", "sideways"], "unknown view");
    expect_input_error(&["pattern", s, "-o", o, "--base-tab", "60"], "--base-tab");
    expect_input_error(&["pattern", s, "-o", o, "--kerf=-1"], "--kerf");
    expect_input_error(&["pattern", s, "-o", dir.path().join("out.png").to_str().unwrap()], "ending in .svg");
    let svg = dir.path().join("plain.svg");
    std::fs::write(&svg, r#"<svg viewBox="0 0 10 10"><path d="M0 0 L1 1" stroke="black"/></svg>"#).unwrap();
    expect_input_error(&["pattern", svg.to_str().unwrap(), "-o", o], "no engrave or cut layer");
    expect_input_error(&["pattern", dir.path().join("missing.stl").to_str().unwrap(), "-o", o], "no such file");
    assert!(!out.exists(), "no output on error");
}

/// The issue's figures on the real scans at ~20k faces; writes the previews to
/// `target/pattern-preview-<scan>.png` for looking at. Skips when the scans folder is absent.
#[test]
fn real_scans_at_20k_faces() {
    let Some(scans) = scans::scans_or_skip("real_scans_at_20k_faces") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    for name in ["igea-head-269k", "nefertiti-bust-100k", "armadillo-346k", "bunny-69k"] {
        let src = scans.join(format!("{name}.stl"));
        if !src.exists() {
            eprintln!("skipping {name}: {} not found", src.display());
            continue;
        }
        let loaded = load_mesh(&src, &LoadOptions::default()).unwrap();
        let small = cluster_decimate::decimate_to(&loaded.mesh, 20_000);
        let input = dir.path().join(format!("{name}-20k.stl"));
        save_mesh(&input, &small).unwrap();
        let out = dir.path().join(format!("{name}.svg"));
        let png = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("target/pattern-preview-{name}.png"));
        let (p, json) = pattern_cli(&input, &out, &["--units", "mm", "--png", png.to_str().unwrap()]);
        eprintln!("{name}: {json}");
        check_layout(&p, &json, 4.0, [150.0, 200.0], 5.0);
        let segments = json["engrave_segments"].as_u64().unwrap();
        assert!(segments >= 300, "{name}: {segments} segments");
        if name.starts_with("igea") {
            assert!(segments >= 500, "{name}: {segments} segments");
            let keep_out = dir.path().join("keep.svg");
            let (_, keep) = pattern_cli(&input, &keep_out, &["--units", "mm", "--hidden", "keep"]);
            let (k, r) = (keep["engrave_mm"].as_f64().unwrap(), json["engrave_mm"].as_f64().unwrap());
            assert!(k > 1.2 * r, "{name}: keep {k} mm vs remove {r} mm");
        }
    }
}
