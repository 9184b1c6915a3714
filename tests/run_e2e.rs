//! `edgelit run` end to end, the way an operator runs it: the real binary, the demo scan, the
//! real `mock-grbl` on a real pty. Every output file must exist and parse, the mock's burn log must
//! equal the job's burn moves, and the report's time estimate must be within 3 % of the motion
//! time the simulated engraver measured.

mod stream_support;

use std::path::Path;
use stream_support::*;

fn files_exist_and_parse(dir: &Path) -> serde_json::Value {
    for name in ["repaired.stl", "quads.obj", "pattern.svg", "preview.png", "job.gcode", "report.json"] {
        assert!(dir.join(name).is_file(), "{name} missing");
    }
    let stl = std::fs::read(dir.join("repaired.stl")).unwrap();
    let mesh = edgelit::mesh::stl::parse_stl(&stl).expect("repaired.stl parses");
    assert!(mesh.soup.len() > 10_000);
    let obj = edgelit::mesh::obj::parse_obj(&std::fs::read(dir.join("quads.obj")).unwrap()).expect("quads.obj parses");
    assert!(obj.quads.len() > 1_000, "{} quads", obj.quads.len());
    let svg = edgelit::pattern::load_svg(&dir.join("pattern.svg")).expect("pattern.svg parses");
    assert!(!svg.pattern.engrave.is_empty() && svg.pattern.cut.len() == 1);
    let png = std::fs::read(dir.join("preview.png")).unwrap();
    assert!(png.starts_with(b"\x89PNG\r\n\x1a\n"));
    let gcode = std::fs::read_to_string(dir.join("job.gcode")).unwrap();
    assert!(gcode.lines().all(|l| l.len() < 80), "GRBL's 80-character line buffer");
    assert!(
        gcode.lines().filter(|l| !l.starts_with(';')).all(|l| !l.contains(['e', 'E', ';', '('])),
        "no exponents or comments in program lines"
    );
    serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).expect("report.json parses")
}

#[test]
fn run_demo_to_mock_grbl_over_a_real_pty() {
    let mock = MockProc::start(&[]);
    let out = mock.path("run");
    let (code, json, err) =
        edgelit(&["run", "--demo", "--yes", "--port", &mock.port, "--out", out.to_str().unwrap(), "--json"]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(json["streamed"], true);
    assert_eq!(json["stream"]["outcome"], "completed");
    let report = files_exist_and_parse(&out);
    assert!(out.join("journal.json").is_file());
    for stage in ["load", "repair", "simplify", "quad", "pattern", "plan_gcode", "to_gcode"] {
        assert!(report["timings"][stage].as_f64().is_some(), "timing of {stage}");
    }
    let job_text = std::fs::read_to_string(out.join("job.gcode")).unwrap();
    let (summary, burns) = mock.finish();
    assert_eq!(summary["errors"], 0);
    assert_eq!(summary["bytes_dropped"], 0);
    assert_burns_match(&job_text, &burns, "run --demo");
    let est = report["gcode"]["est_seconds"].as_f64().unwrap();
    let measured = summary["motion_seconds"].as_f64().unwrap();
    assert!((est - measured).abs() <= 0.03 * measured, "estimate {est} s vs mock {measured} s");
}

#[test]
fn run_demo_without_a_port_uses_the_embedded_engraver_and_renders_the_burn() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let (code, json, err) = edgelit(&["run", "--demo", "--yes", "--out", out.to_str().unwrap(), "--json"]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(json["stream"]["outcome"], "completed");
    files_exist_and_parse(&out);
    let burn = std::fs::read(out.join("burn.png")).unwrap();
    assert!(burn.starts_with(b"\x89PNG\r\n\x1a\n"));
    let job_text = std::fs::read_to_string(out.join("job.gcode")).unwrap();
    let expected = job_burns(&job_text).len();
    assert_eq!(json["mock"]["errors"], 0);
    assert!(expected > 1_000, "{expected} burn moves");
}

#[test]
fn without_a_terminal_or_yes_run_stops_after_writing_the_files() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let (code, json, err) = edgelit(&["run", "--demo", "--out", out.to_str().unwrap(), "--json"]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(json["streamed"], false);
    assert!(err.contains("not streamed"), "{err}");
    files_exist_and_parse(&out);
    assert!(!out.join("journal.json").exists());
}

#[test]
fn a_bad_scan_fails_in_its_stage_and_leaves_no_job() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    std::fs::create_dir_all(&out).unwrap();
    // A job from an earlier run must not survive a failed one.
    std::fs::write(out.join("job.gcode"), "G21 G90\n").unwrap();
    let scan = dir.path().join("cut.stl");
    let mut bytes = vec![0u8; 84 + 50 * 3];
    bytes[80..84].copy_from_slice(&10u32.to_le_bytes());
    std::fs::write(&scan, &bytes).unwrap();
    let (code, json, err) =
        edgelit(&["run", scan.to_str().unwrap(), "--yes", "--out", out.to_str().unwrap(), "--json"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("load:") && err.contains("cut.stl") && err.contains("truncated"), "{err}");
    assert_eq!(json["exit_code"], 2);
    assert!(!out.join("job.gcode").exists(), "a run that failed at load leaves no job.gcode");
    // A failure in a later stage, after files were written: a mesh that quads cannot use.
    std::fs::write(out.join("job.gcode"), "G21 G90\n").unwrap();
    let flat = dir.path().join("flat.stl");
    let soup: Vec<[glam::Vec3; 3]> = edgelit::mesh::shapes::grid(60, 60, 2.0).to_soup();
    let mut b = Vec::new();
    edgelit::mesh::stl::write_binary_stl(&mut b, &soup).unwrap();
    std::fs::write(&flat, b).unwrap();
    let (code, _, err) = edgelit(&["run", flat.to_str().unwrap(), "--yes", "--out", out.to_str().unwrap(), "--json"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("quad:"), "the stage is named: {err}");
    assert!(!out.join("job.gcode").exists(), "a failed run leaves no job.gcode");
    assert!(!out.join("report.json").exists());
}
