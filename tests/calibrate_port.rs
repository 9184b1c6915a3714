//! `edgelit calibrate --port P` through the real binary: the grid streamed to the embedded mock
//! (per-cell energy and cut-through checked against the material model's formula, computed here
//! independently), and to `mock-grbl` on a real pty (the burn log is exactly the grid's program).

mod stream_support;

use serde_json::Value;
use std::path::Path;
use stream_support::{assert_burns_match, edgelit, job_burns, MockProc};

/// The calibration's default cut-through model (`edgelit::calibrate::cut_model::CutModel::default()`):
/// a 40 W tube, through-cut at 1.2 J/mm per mm of thickness.
const LASER_W: f64 = 40.0;
const CUT_J_PER_MM_PER_MM: f64 = 1.2;
/// `acrylic-3mm-cast` of the default profile: 3 mm thick, one cut pass.
const THICKNESS_MM: f64 = 3.0;

/// Energy per mm of an M4 move: power (W) over speed (mm/s).
fn energy(power_pct: f64, speed_mm_min: f64) -> f64 {
    LASER_W * power_pct / 100.0 / (speed_mm_min / 60.0)
}

fn calibrate(dir: &Path, extra: &[&str]) -> (i32, Value, String) {
    let out = dir.join("grid.gcode");
    let mut args = vec!["calibrate", "--json", "-o", out.to_str().unwrap()];
    args.extend_from_slice(extra);
    edgelit(&args)
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * a.abs().max(b.abs()).max(1.0)
}

#[test]
fn cut_grid_on_the_mock_reports_the_model_energy_and_cut_through_per_cell() {
    let dir = tempfile::tempdir().unwrap();
    let powers = [10.0, 40.0, 70.0, 100.0];
    let speeds = [300.0, 600.0, 900.0, 1200.0];
    let (code, json, err) = calibrate(
        dir.path(),
        &["--port", "mock", "--mode", "cut", "--power", "10:100:4", "--speed", "300:1200:4", "--cell", "8"],
    );
    assert_eq!(code, 0, "{err}");
    assert_eq!(json["streamed"], true);
    let run = &json["run"];
    assert_eq!(run["outcome"], "completed", "{err}");
    assert!(run["motion_seconds"].as_f64().unwrap() > 0.0);
    let cells = run["cells"].as_array().unwrap();
    assert_eq!(cells.len(), 16);
    let threshold = CUT_J_PER_MM_PER_MM * THICKNESS_MM;
    let mut pattern = vec![vec![false; powers.len()]; speeds.len()];
    for (r, &speed) in speeds.iter().enumerate() {
        for (c, &power) in powers.iter().enumerate() {
            let cell = &cells[r * powers.len() + c];
            assert_eq!(cell["power_pct"].as_f64().unwrap(), power);
            assert_eq!(cell["speed_mm_min"].as_f64().unwrap(), speed);
            let e = cell["energy_j_per_mm"].as_f64().unwrap();
            assert!(close(e, energy(power, speed)), "cell {power} % / {speed}: {e} J/mm vs {}", energy(power, speed));
            // One 8 mm cut line per cell, one pass: exactly that length burned inside the cell.
            let burned = cell["burned_mm"].as_f64().unwrap();
            assert!((burned - 8.0).abs() < 0.01, "cell {power} % / {speed}: burned {burned} mm");
            let expected_cut = energy(power, speed) >= threshold;
            assert_eq!(cell["cut_through"], expected_cut, "cell {power} % / {speed}: {e} J/mm vs {threshold}");
            pattern[r][c] = expected_cut;
        }
    }
    // The chosen ranges straddle the threshold: low powers cannot cut, high powers at low speed can.
    assert_eq!(
        pattern,
        vec![
            vec![false, false, true, true],
            vec![false, false, false, true],
            vec![false, false, false, false],
            vec![false, false, false, false],
        ]
    );
    // Monotone: more power never un-cuts, more speed never cuts what a slower pass did not.
    for row in &pattern {
        assert!(row.windows(2).all(|w| w[0] <= w[1]), "more power never un-cuts: {row:?}");
    }
    for pair in pattern.windows(2) {
        assert!(
            pair[1].iter().zip(&pair[0]).all(|(faster, slower)| faster <= slower),
            "faster never cuts more: {pattern:?}"
        );
    }
    // Labels are burned but not counted in any cell: cells + labels = every burned mm of the program.
    let text = std::fs::read_to_string(dir.path().join("grid.gcode")).unwrap();
    let program_mm: f64 =
        job_burns(&text).iter().map(|b| ((b.to[0] - b.from[0]).powi(2) + (b.to[1] - b.from[1]).powi(2)).sqrt()).sum();
    let cells_mm: f64 = cells.iter().map(|c| c["burned_mm"].as_f64().unwrap()).sum();
    let labels_mm = run["label_burned_mm"].as_f64().unwrap();
    assert!((cells_mm - 16.0 * 8.0).abs() < 0.1);
    assert!(labels_mm > 100.0, "the labels burned {labels_mm} mm");
    // The mock moves in whole steps (0.004 mm): each move's length may be off by up to TOL.
    let moves = job_burns(&text).len() as f64;
    assert!(
        (cells_mm + labels_mm - program_mm).abs() < moves * stream_support::TOL,
        "{cells_mm} + {labels_mm} vs {program_mm}"
    );
    assert_eq!(run["label_moves"].as_u64().unwrap() + 16, moves as u64, "every move is a cell's or a label's");
    assert!((run["model"]["cut_through_j_per_mm"].as_f64().unwrap() - threshold).abs() < 1e-9);
    // The simulated plate next to the program.
    let png = std::fs::read(dir.path().join("burn.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    assert!(err.contains("mm/min \\ %") && err.contains("8.00*"), "human grid table:\n{err}");
}

#[test]
fn engrave_grid_on_the_mock_burns_each_cells_hatch_inside_its_square() {
    let dir = tempfile::tempdir().unwrap();
    let (code, json, err) = calibrate(
        dir.path(),
        &["--port", "mock", "--mode", "engrave", "--power", "10:20:2", "--speed", "1200:2400:2", "--cell", "5"],
    );
    assert_eq!(code, 0, "{err}");
    // A 5 mm square of hatch lines 0.25 mm apart: floor(5 / 0.25) + 1 = 21 lines of 5 mm.
    let programmed = 21.0 * 5.0;
    for cell in json["run"]["cells"].as_array().unwrap() {
        let burned = cell["burned_mm"].as_f64().unwrap();
        assert!((burned - programmed).abs() < 0.05, "{cell}");
        assert_eq!(cell["moves"], 21);
        let (p, s) = (cell["power_pct"].as_f64().unwrap(), cell["speed_mm_min"].as_f64().unwrap());
        assert!(close(cell["energy_j_per_mm"].as_f64().unwrap(), energy(p, s)));
        assert_eq!(cell["cut_through"], false, "scoring power does not cut");
    }
}

#[test]
fn cut_grid_over_a_pty_burns_exactly_the_program() {
    let mock = MockProc::start(&[]);
    let dir = tempfile::tempdir().unwrap();
    let (code, json, err) = calibrate(
        dir.path(),
        &["--port", &mock.port, "--yes", "--mode", "cut", "--power", "20:100:3", "--speed", "300:900:3"],
    );
    assert_eq!(code, 0, "{err}");
    assert_eq!(json["run"]["outcome"], "completed");
    assert!(json["run"].get("cells").is_none(), "no energy model on a real port");
    assert!(!dir.path().join("burn.png").exists());
    let text = std::fs::read_to_string(dir.path().join("grid.gcode")).unwrap();
    let (summary, burns) = mock.finish();
    assert_eq!(summary["errors"], 0);
    assert_burns_match(&text, &burns, "calibration grid over a pty");
}

#[test]
fn a_real_port_without_yes_and_without_a_terminal_writes_the_files_only() {
    let mock = MockProc::start(&[]);
    let dir = tempfile::tempdir().unwrap();
    let (code, json, err) = calibrate(dir.path(), &["--port", &mock.port, "--mode", "cut"]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(json["streamed"], false);
    assert!(err.contains("pass --yes"), "{err}");
    assert!(dir.path().join("grid.gcode").exists());
    let (summary, burns) = mock.finish();
    assert_eq!(summary["lines"], 0, "nothing reached the controller");
    assert!(burns.is_empty());
}
