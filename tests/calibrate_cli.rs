//! `edgelit calibrate` through the real binary: every cell is burned at its own power and speed,
//! inside its square, and the grid stays inside the work area.

use assert_cmd::Command;
use serde_json::Value;

/// The burned moves of a program: (from, to, S, F), read with a small independent parser that
/// tracks the modal position, S and F of GRBL laser mode.
fn burns(text: &str) -> Vec<([f64; 2], [f64; 2], f64, f64)> {
    let (mut pos, mut s, mut f, mut laser_on) = ([0.0f64, 0.0], 0.0, 0.0, false);
    let mut out = Vec::new();
    for line in text.lines() {
        let code = line.split(';').next().unwrap().trim();
        if code.is_empty() {
            continue;
        }
        let mut to = pos;
        let mut g = None;
        for word in code.split_whitespace() {
            let (letter, value) = word.split_at(1);
            let v: f64 = value.parse().unwrap_or_else(|_| panic!("bad word {word} in {line}"));
            match letter {
                "G" => g = Some(v as u32),
                "X" => to[0] = v,
                "Y" => to[1] = v,
                "S" => s = v,
                "F" => f = v,
                "M" if v as u32 == 4 || v as u32 == 3 => laser_on = true,
                "M" if v as u32 == 5 => laser_on = false,
                _ => {}
            }
        }
        if g == Some(1) && laser_on && s > 0.0 && to != pos {
            out.push((pos, to, s, f));
        }
        if matches!(g, Some(0) | Some(1)) {
            pos = to;
        }
    }
    out
}

#[test]
fn every_cell_burns_at_its_own_power_and_speed() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("grid.gcode");
    let svg = dir.path().join("grid.svg");
    let o = Command::cargo_bin("edgelit")
        .unwrap()
        .args(["calibrate", "--power", "20:100:5", "--speed", "600:1800:3", "--mode", "engrave", "--json", "-o"])
        .arg(&out)
        .arg("--svg")
        .arg(&svg)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(j["cells"], 15);
    assert_eq!(j["power_pct"], serde_json::json!([20.0, 40.0, 60.0, 80.0, 100.0]));
    assert_eq!(j["speed_mm_min"], serde_json::json!([600.0, 1200.0, 1800.0]));
    assert!(j["est_seconds"].as_f64().unwrap() > 0.0);
    let text = std::fs::read_to_string(&out).unwrap();
    assert!(text.lines().all(|l| l.len() < 80));
    assert!(text.trim_end().ends_with("M9") || text.contains("M5 S0"));
    let moves = burns(&text);
    // Every (S, F) pair of the grid occurs, S scaled to $30 = 1000; labels burn at 15 % / 1800.
    let mut pairs: Vec<(i64, i64)> = moves.iter().map(|m| (m.2 as i64, m.3 as i64)).collect();
    pairs.sort();
    pairs.dedup();
    let mut expected: Vec<(i64, i64)> =
        [200, 400, 600, 800, 1000].iter().flat_map(|&s| [600, 1200, 1800].map(|f| (s, f))).collect();
    expected.push((150, 1800));
    expected.sort();
    expected.dedup();
    assert_eq!(pairs, expected);
    let b = j["bounds_mm"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect::<Vec<_>>();
    for (from, to, _, _) in &moves {
        for p in [from, to] {
            assert!(p[0] >= b[0] - 1e-3 && p[0] <= b[2] + 1e-3 && p[1] >= b[1] - 1e-3 && p[1] <= b[3] + 1e-3);
            assert!(p[0] <= 300.0 && p[1] <= 200.0);
        }
    }
    assert!(std::fs::read_to_string(&svg).unwrap().contains("mm\""));
}

#[test]
fn a_grid_too_big_for_the_machine_is_refused_without_output() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("grid.gcode");
    let o = Command::cargo_bin("edgelit")
        .unwrap()
        .args(["calibrate", "--power", "10:100:10", "--speed", "300:3000:10", "--cell", "25", "-o"])
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("overflows the work area"), "{err}");
    assert!(!out.exists());
}
