//! [safety] through the real binaries: the job grammar and the work area refuse a job before a
//! single byte reaches `mock-grbl` on a pty (its transcript shows what it received), system
//! commands pass only with their flags, the writer's short-segment merging, the step-rate warning
//! of `profile check`, and the bad-input fixes (bounds on counts, endless inputs, usage errors as
//! JSON, stale run files, messages naming file and byte, port 0, unreadable profiles).

mod stream_support;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use stream_support::*;

/// `mock-grbl` with a transcript of every byte it receives.
fn mock() -> MockProc {
    MockProc::start(&["--transcript", "transcript.txt"])
}

fn received(mock: &MockProc) -> Vec<u8> {
    host_bytes(&mock.path("transcript.txt"))
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

/// Runs `edgelit ARGS` (stdin closed); exit code, stdout, stderr.
fn run(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_edgelit")).args(args).stdin(Stdio::null()).output().unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// A short, valid job inside the K40's 300 x 200 mm.
const GOOD: &str = "G21 G90\nM4 S0\nG0 X10.000 Y10.000\nG1 X20.000 Y10.000 S150 F1800\nG1 X20.000 Y20.000\nM5 S0\n";

#[test]
fn refused_jobs_reach_the_machine_not_at_all_and_name_line_byte_and_danger() {
    let mock = mock();
    let cases: Vec<(&str, Vec<u8>, Vec<&str>)> = vec![
        (
            "laser-mode-off.gcode",
            b"G21 G90\n$32=0\nM4 S1000\nG0 X50 Y50\n".to_vec(),
            vec!["line 2", "would burn along every rapid move"],
        ),
        ("travel.gcode", b"G21\n$130=5000 $131=5000\nG0 X10\n".to_vec(), vec!["line 2", "travel"]),
        ("startup.gcode", b"$N0=M3S1000\nG0 X1\n".to_vec(), vec!["line 1", "laser armed", "--allow-startup-blocks"]),
        ("reset.gcode", b"G0 X1\n$RST=*\n".to_vec(), vec!["line 2", "--allow-settings-reset"]),
        ("check.gcode", b"$C\nG0 X1\n".to_vec(), vec!["line 1", "check mode"]),
        ("hold.gcode", b"G21\nG1 X14!.304 F100\n".to_vec(), vec!["line 2, byte 10 (column 7)", "feed hold"]),
        ("resume.gcode", b"G0 X1 (go~)\n".to_vec(), vec!["line 1", "byte 9", "cycle start"]),
        ("status.gcode", b"G0 X1?\n".to_vec(), vec!["byte 5", "status"]),
        ("reset-byte.gcode", b"G0 X1\x18\n".to_vec(), vec!["byte 5", "0x18", "soft reset"]),
        ("override.gcode", b"G1 X1 F100\nG1 X2 \x9a\n".to_vec(), vec!["line 2, byte 17", "0x9A", "power"]),
        ("utf8.gcode", "G21\n(café)\n".as_bytes().to_vec(), vec!["line 2, byte 8", "0xC3"]),
    ];
    for (name, bytes, wants) in &cases {
        let job = write(mock.dir.path(), name, bytes);
        let (code, json, err) = send(&job, &mock.port, &[]);
        assert_eq!(code, 2, "{name}: {err}");
        let msg = json["error"].as_str().unwrap();
        assert!(msg.contains(job.to_str().unwrap()), "{name}: names the file: {msg}");
        for w in wants {
            assert!(msg.contains(w), "{name}: {w:?} missing in {msg}");
        }
        assert_eq!(json["exit_code"], 2);
    }
    // Even with system commands allowed, $RST and $N need their own flags; $C and realtime bytes never pass.
    for (name, extra) in [("reset.gcode", "--allow-startup-blocks"), ("startup.gcode", "--allow-settings-reset")] {
        let (code, _, err) = send(&mock.path(name), &mock.port, &["--allow-system-commands", extra]);
        assert_eq!(code, 2, "{name} {extra}: {err}");
    }
    for name in ["check.gcode", "hold.gcode", "override.gcode", "laser-mode-off.gcode"] {
        let all = ["--allow-system-commands", "--allow-settings-reset", "--allow-startup-blocks"];
        let (code, _, err) = send(&mock.path(name), &mock.port, &all);
        assert_eq!(code, 2, "{name} with every flag: {err}");
    }
    assert!(received(&mock).is_empty(), "the machine received {:?}", String::from_utf8_lossy(&received(&mock)));
    let (_, burns) = mock.finish();
    assert!(burns.is_empty());
}

#[test]
fn a_technicians_script_streams_with_allow_system_commands() {
    let mock = mock();
    let script = format!("$110=24000\n$$\n{GOOD}");
    let job = write(mock.dir.path(), "script.gcode", script.as_bytes());
    let (code, _, err) = send(&job, &mock.port, &[]);
    assert_eq!(code, 2, "refused by default: {err}");
    assert!(received(&mock).is_empty());
    let (code, json, err) = send(&job, &mock.port, &["--allow-system-commands"]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(json["outcome"], "completed");
    let got = String::from_utf8_lossy(&received(&mock)).into_owned();
    assert!(got.contains("$110=24000\n") && got.contains("G1X20.000Y20.000\n"), "{got}");
    let (_, burns) = mock.finish();
    assert_burns_match(GOOD, &burns, "script");
}

#[test]
fn own_flags_without_allow_system_commands_are_a_usage_error_in_json() {
    let dir = tempfile::tempdir().unwrap();
    let job = write(dir.path(), "j.gcode", GOOD.as_bytes());
    let (code, out, err) = run(&["send", job.to_str().unwrap(), "--port", "mock", "--allow-settings-reset", "--json"]);
    assert_eq!(code, 2, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(v["exit_code"], 2);
    assert!(v["error"].as_str().unwrap().contains("--allow-system-commands"), "{v}");
}

/// Sends `text` as `name` to `mock`; asserts exit 2 and returns the error message.
fn refused_with(mock: &MockProc, name: &str, text: &str) -> String {
    let job = write(mock.dir.path(), name, text.as_bytes());
    let (code, json, err) = send(&job, &mock.port, &[]);
    assert_eq!(code, 2, "{name}: {err}");
    json["error"].as_str().unwrap().to_string()
}

#[test]
fn arcs_and_offsets_outside_the_work_area_are_refused_before_sending() {
    let mock = mock();
    // The cases: a G2 whose bulge passes $130=300, a G92 offset moving the job to (450, 250).
    let arc = "G21 G90\nM4 S0\nG0 X280 Y100\nG2 X280 Y60 I10 J-20 S150 F600\nM5 S0\n";
    let msg = refused_with(&mock, "arc.gcode", arc);
    assert!(msg.contains("line 4") && msg.contains("X up to 312.361") && msg.contains("grbl-1.1-co2-40w"), "{msg}");
    let offset = "G21 G90\nG0 X10 Y10\nG92 X-440 Y-240\nM4 S0\nG0 X0 Y0\nG1 X10 Y0 S150 F600\nM5 S0\n";
    let msg = refused_with(&mock, "offset.gcode", offset);
    assert!(msg.contains("line 5") && msg.contains("line 3") && msg.contains("X450.000 Y250.000"), "{msg}");
    // G91 relative moves add up past the edge.
    let msg = refused_with(&mock, "relative.gcode", &format!("G21 G91\n{}", "G0 X50\n".repeat(7)));
    assert!(msg.contains("line 8: the move reaches X up to 350.000"), "{msg}");
    assert!(received(&mock).is_empty());
    // An arc inside the area streams, and the mock burns where the arc goes.
    let inside = "G21 G90\nM4 S0\nG0 X100 Y100\nG2 X100 Y60 I10 J-20 S150 F1200\nM5 S0\n";
    let job = write(mock.dir.path(), "inside.gcode", inside.as_bytes());
    let (code, _, err) = send(&job, &mock.port, &[]);
    assert_eq!(code, 0, "{err}");
    let (_, burns) = mock.finish();
    let r = 10f64.hypot(20.0);
    let max_x = burns.iter().flat_map(|b| [b.from[0], b.to[0]]).fold(f64::MIN, f64::max);
    assert!(max_x <= 110.0 + r + TOL && max_x > 110.0 + r - 0.01, "the burn reaches {max_x}, the arc {}", 110.0 + r);
}

/// The G1 segments of a program (3-decimal absolute XY), as (from, to).
fn burn_segments(text: &str) -> Vec<([f64; 2], [f64; 2])> {
    let mut pos = [0.0f64; 2];
    let mut out = Vec::new();
    for line in text.lines().filter(|l| !l.starts_with(';')) {
        let g1 = line.starts_with("G1 ");
        let mut to = pos;
        for w in line.split_whitespace() {
            if let Some(v) = w.strip_prefix('X') {
                to[0] = v.parse().unwrap();
            } else if let Some(v) = w.strip_prefix('Y') {
                to[1] = v.parse().unwrap();
            }
        }
        if g1 && to != pos {
            out.push((pos, to));
        }
        pos = to;
    }
    out
}

#[test]
fn gcode_merges_segments_under_the_minimum_and_keeps_the_contour() {
    // A cut circle of radius 30 in 0.015 mm steps (the contour) and an engraved line of
    // 0.02 mm steps.
    let dir = tempfile::tempdir().unwrap();
    let n = (std::f64::consts::TAU * 30.0 / 0.015) as usize;
    let circle: Vec<String> = (0..n)
        .map(|i| {
            let a = i as f64 / n as f64 * std::f64::consts::TAU;
            format!("{:.4} {:.4}", 75.0 + 30.0 * a.cos(), 100.0 + 30.0 * a.sin())
        })
        .collect();
    let line: Vec<String> = (0..=1000).map(|i| format!("{:.3} 150", 40.0 + i as f64 * 0.02)).collect();
    let svg = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"150mm\" height=\"200mm\" viewBox=\"0 0 150 200\">\n\
         <g id=\"engrave\"><polyline points=\"{}\"/></g>\n<g id=\"cut\"><polygon points=\"{}\"/></g>\n</svg>\n",
        line.join(" "),
        circle.join(" ")
    );
    let input = write(dir.path(), "tiny.svg", svg.as_bytes());
    let output = dir.path().join("tiny.gcode");
    let (code, _, err) = run(&["gcode", input.to_str().unwrap(), "-o", output.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let text = std::fs::read_to_string(&output).unwrap();
    let segs = burn_segments(&text);
    let shortest = segs.iter().map(|(a, b)| (b[0] - a[0]).hypot(b[1] - a[1])).fold(f64::MAX, f64::min);
    assert!(shortest >= 0.05 - 1e-9, "a {shortest} mm segment in the job");
    // The cut stays on the circle (machine y = 200 - svg y) within the minimum, all the way round.
    let on_circle: Vec<_> =
        segs.iter().filter(|(a, _)| ((a[0] - 75.0).hypot(a[1] - 100.0) - 30.0).abs() < 0.5).collect();
    assert!(on_circle.len() > 1000, "{} circle segments", on_circle.len());
    for (a, b) in &on_circle {
        let mid = [(a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0];
        let off = ((mid[0] - 75.0).hypot(mid[1] - 100.0) - 30.0).abs();
        assert!(off <= 0.05, "segment {a:?}-{b:?} leaves the circle by {off}");
    }
    let turned: f64 = on_circle
        .iter()
        .map(|(a, b)| {
            let (u, v) = ((a[0] - 75.0, a[1] - 100.0), (b[0] - 75.0, b[1] - 100.0));
            (u.0 * v.1 - u.1 * v.0).atan2(u.0 * v.0 + u.1 * v.1)
        })
        .sum();
    assert!((turned.abs() - std::f64::consts::TAU).abs() < 1e-3, "the cut goes round once: {turned}");
}

#[test]
fn profile_check_warns_when_the_rates_ask_for_more_steps_than_the_controller_pulses() {
    let (code, out, err) = run(&["profile", "check", "grbl-1.1-co2-40w", "--json"]);
    assert_eq!(code, 0, "a warning, not an error: {err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    let w: Vec<&str> = v["warnings"].as_array().unwrap().iter().map(|w| w.as_str().unwrap()).collect();
    assert_eq!(w.len(), 2, "X and Y: {w:?}");
    assert!(w[0].contains("X axis") && w[0].contains("250 x 24000 / 60 = 100000 steps/s") && w[0].contains("30000"));
    assert!(w[0].contains("grbl-1.1-co2-40w.toml:25: steps_per_mm"), "{}", w[0]);
    assert!(err.contains("warning:"), "{err}");
    let (code, out, _) = run(&["profile", "check", "grbl-1.1-diode", "--json"]);
    assert_eq!(code, 0);
    assert_eq!(serde_json::from_str::<serde_json::Value>(out.trim()).unwrap()["warnings"], serde_json::json!([]));
}

fn json_error(out: &str) -> serde_json::Value {
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap_or_else(|_| panic!("no JSON: {out:?}"));
    assert_eq!(v.as_object().unwrap().len(), 2, "{v}");
    assert_eq!(v["exit_code"], 2, "{v}");
    v
}

#[test]
fn count_options_have_upper_bounds_and_usage_errors_are_json() {
    let dir = tempfile::tempdir().unwrap();
    let stl = dir.path().join("s.stl");
    let out = dir.path().join("o.stl");
    let (s, o) = (stl.to_str().unwrap(), out.to_str().unwrap());
    for args in [
        vec!["simplify", s, "-o", o, "--target-faces", "100", "--hausdorff-samples", "10000001"],
        vec!["simplify", s, "-o", o, "--target-faces", "100000001"],
        vec!["demo-scan", "-o", o, "--triangles", "10000001"],
        vec!["repair", s, "-o", o, "--min-component-faces", "100000001"],
        vec!["quad", s, "-o", o, "--target-quads", "1000001"],
        vec!["run", s, "--faces", "100000001"],
        vec!["run", s, "--quads", "1000001"],
        vec!["run", s, "--plan-budget-ms", "600001"],
        vec!["gcode", s, "-o", o, "--plan-budget-ms", "600001"],
    ] {
        let mut with_json = args.clone();
        with_json.push("--json");
        let (code, stdout, stderr) = run(&with_json);
        assert_eq!(code, 2, "{args:?}: {stderr}");
        let v = json_error(&stdout);
        assert!(v["error"].as_str().unwrap().contains("upper bound"), "{args:?}: {v}");
        assert!(!out.exists(), "{args:?} wrote output");
    }
    let (code, stdout, _) = run(&["quad", s, "-o", "q.obj", "--grid", "2000x1000", "--json"]);
    assert_eq!(code, 2);
    assert!(json_error(&stdout)["error"].as_str().unwrap().contains("upper bound"));
    // Any clap usage error under --json: an unknown flag, a missing value, a bad enum.
    for args in [
        vec!["inspect", s, "--no-such-flag", "--json"],
        vec!["send", "--json"],
        vec!["quad", s, "-o", "q.obj", "--wrap", "torus", "--json"],
    ] {
        let (code, stdout, stderr) = run(&args);
        assert_eq!(code, 2, "{args:?}");
        let v = json_error(&stdout);
        assert!(!v["error"].as_str().unwrap().is_empty());
        assert!(stderr.contains("error:"), "clap's message still on stderr: {stderr}");
    }
    let (code, stdout, _) = run(&["--help"]);
    assert_eq!(code, 0);
    assert!(stdout.contains("Usage"));
}

#[test]
fn endless_and_empty_inputs_are_refused_naming_the_file() {
    let (code, _, err) = run(&["inspect", "/dev/zero"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("/dev/zero") && err.contains("not a regular file"), "{err}");
    let (code, _, err) = run(&["send", "/dev/zero", "--port", "mock"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("/dev/zero"), "{err}");
    let dir = tempfile::tempdir().unwrap();
    // An empty binary STL: 80-byte header, zero triangles.
    let mut empty = vec![0u8; 80];
    empty.extend_from_slice(&0u32.to_le_bytes());
    let stl = write(dir.path(), "empty.stl", &empty);
    let s = stl.to_str().unwrap();
    let o = dir.path().join("o.stl");
    for args in [
        vec!["repair", s, "-o", o.to_str().unwrap()],
        vec!["simplify", s, "-o", o.to_str().unwrap(), "--target-faces", "1000"],
        vec!["quad", s, "-o", "q.obj"],
    ] {
        let (code, _, err) = run(&args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(err.contains("empty.stl: the mesh has no triangles"), "{args:?}: {err}");
        assert!(!o.exists());
    }
}

#[test]
fn a_failed_run_leaves_no_file_of_an_earlier_run() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    std::fs::create_dir(&out).unwrap();
    let names = [
        "repaired.stl",
        "quads.obj",
        "pattern.svg",
        "preview.png",
        "views.png",
        "job.gcode",
        "report.json",
        "journal.json",
        "burn.png",
    ];
    for n in names {
        std::fs::write(out.join(n), b"from an earlier run").unwrap();
    }
    std::fs::write(out.join("notes.txt"), b"the operator's own file").unwrap();
    let mut empty = vec![0u8; 80];
    empty.extend_from_slice(&0u32.to_le_bytes());
    let stl = write(dir.path(), "empty.stl", &empty);
    let (code, _, err) = run(&["run", stl.to_str().unwrap(), "--out", out.to_str().unwrap(), "--yes"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("empty.stl"), "{err}");
    for n in names {
        assert!(!out.join(n).exists(), "{n} of the earlier run is still there");
    }
    assert!(out.join("notes.txt").exists(), "only the run's own files are removed");
}

#[test]
fn messages_name_the_byte_of_non_utf8_input_and_bad_ports_and_fov_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let job = write(dir.path(), "latin1.gcode", b"G21\nG0 X1\n(caf\xe9)\n");
    let (code, json, _) = send(&job, "mock", &[]);
    assert_eq!(code, 2);
    assert!(json["error"].as_str().unwrap().contains("line 3, byte 14 (column 5): byte 0xE9"), "{json}");
    let profile =
        std::fs::read(Path::new(env!("CARGO_MANIFEST_DIR")).join("firmware-profiles/grbl-1.1-diode.toml")).unwrap();
    let mut bad = profile.clone();
    bad.extend_from_slice(b"# \xff\n");
    let at = profile.len() + 2;
    let bad_path = write(dir.path(), "grbl-1.1-diode.toml", &bad);
    let (code, _, err) = run(&["profile", "check", bad_path.to_str().unwrap()]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("grbl-1.1-diode.toml: line ") && err.contains(&format!("byte {at}:")), "{err}");
    let job = write(dir.path(), "j.gcode", GOOD.as_bytes());
    let (code, json, _) = send(&job, "tcp://127.0.0.1:0", &[]);
    assert_eq!(code, 2, "{json}");
    assert!(json["error"].as_str().unwrap().contains("port 0"), "{json}");
    for fov in ["0", "180", "-5", "nan"] {
        let (code, _, err) = run(&["pattern", "in.stl", "-o", "p.svg", &format!("--fov={fov}")]);
        assert_eq!(code, 2, "--fov {fov}: {err}");
        assert!(err.contains("--fov"), "{err}");
    }
}

#[test]
fn profile_list_lists_the_readable_and_names_the_unreadable() {
    let dir = tempfile::tempdir().unwrap();
    let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("firmware-profiles");
    let mut good = std::fs::read_to_string(shipped.join("grbl-1.1-diode.toml")).unwrap();
    good = good.replace("name = \"grbl-1.1-diode\"", "name = \"my-diode\"");
    write(dir.path(), "my-diode.toml", good.as_bytes());
    write(dir.path(), "broken.toml", b"name = \"broken\"\n# \xc3\x28\n");
    std::os::unix::fs::symlink(dir.path().join("gone.toml.target"), dir.path().join("dangling.toml")).unwrap();
    let (code, out, err) = run(&["profile", "list", "--profile-dir", dir.path().to_str().unwrap(), "--json"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    let by_name = |n: &str| v["profiles"].as_array().unwrap().iter().find(|p| p["name"] == n).cloned().unwrap();
    assert_eq!(by_name("my-diode")["valid"], true);
    assert_eq!(by_name("grbl-1.1-co2-40w")["valid"], true, "the built-in ones are still listed");
    let broken = by_name("broken");
    assert_eq!(broken["valid"], false);
    assert!(broken["error"].as_str().unwrap().contains("broken.toml: line 2, byte 18"), "{broken}");
    let dangling = by_name("dangling");
    assert_eq!(dangling["valid"], false);
    assert!(dangling["error"].as_str().unwrap().contains("dangling.toml: cannot read profile"), "{dangling}");
    assert!(err.contains("broken.toml: line 2, byte 18"), "the human list names it too: {err}");
}

#[test]
fn run_streams_a_scan_whose_name_holds_realtime_characters() {
    // The header comments carry the scan's name: `!`, `?` and `~` must not reach the job.
    let dir = tempfile::tempdir().unwrap();
    let scan = dir.path().join("bust!v2?~.stl");
    let (code, _, err) = run(&["demo-scan", "-o", scan.to_str().unwrap(), "--triangles", "20000"]);
    assert_eq!(code, 0, "{err}");
    let out = dir.path().join("out");
    let (code, stdout, err) =
        run(&["run", scan.to_str().unwrap(), "--out", out.to_str().unwrap(), "--yes", "--faces", "5000", "--json"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
    assert_eq!(v["stream"]["outcome"], "completed");
    let job = std::fs::read(out.join("job.gcode")).unwrap();
    assert!(!job.iter().any(|b| matches!(b, b'!' | b'?' | b'~')));
    assert!(
        String::from_utf8_lossy(&job).contains("; source: ") && String::from_utf8_lossy(&job).contains("bust_v2__")
    );
}

#[test]
fn an_alarm_in_the_preflight_reads_as_the_alarm_with_the_full_report() {
    // ALARM:1 right after the first line (`$$`): one read brings its `ok` and the alarm, which
    // used to be dropped with the rest of that read ("no reply to $I"); and the report of such a
    // refusal could not be written (a panic).
    let mock = MockProc::start(&["--fault", "alarm-after:1", "--transcript", "transcript.txt"]);
    let job = write(mock.dir.path(), "good.gcode", GOOD.as_bytes());
    let (code, json, err) = send(&job, &mock.port, &[]);
    assert_eq!(code, 3, "{err}");
    assert_eq!(json["outcome"], "refused", "{json}");
    let reason = json["reason"].as_str().unwrap();
    assert!(reason.contains("ALARM:1") && reason.contains("hard limit"), "{reason}");
    assert!(!reason.contains("no reply"), "{reason}");
    assert_eq!(json["refusal"]["message"], reason, "{json}");
    assert!(err.contains("ALARM:1"), "{err}");
    let got = String::from_utf8_lossy(&received(&mock)).into_owned();
    assert!(!got.contains("G1") && !got.contains("M4"), "no job line reached the controller: {got:?}");
    let (_, burns) = mock.finish();
    assert!(burns.is_empty());
}

#[test]
fn a_stored_offset_that_moves_the_job_outside_is_refused_before_a_motion_line() {
    // A technician's earlier script stored G55 at machine X280 Y50. A job that selects G55 and
    // burns X0..40 passes the static check (it takes stored offsets as zero) but would burn to
    // X320 of a 300 mm machine: the pre-flight reads the offsets ($#) and refuses it.
    let mock = mock();
    let script = write(mock.dir.path(), "set-g55.gcode", b"G10 L2 P2 X280 Y50\n");
    let (code, _, err) = send(&script, &mock.port, &["--allow-system-commands"]);
    assert_eq!(code, 0, "{err}");
    let before = received(&mock).len();
    let text = "G21 G90\nG55\nM4 S0\nG0 X0 Y0\nG1 X40 Y0 S150 F600\nM5 S0\nG54\n";
    let job = write(mock.dir.path(), "g55.gcode", text.as_bytes());
    let (code, json, err) = send(&job, &mock.port, &[]);
    assert_eq!(code, 3, "{err}");
    assert_eq!(json["outcome"], "refused", "{json}");
    let reason = json["reason"].as_str().unwrap();
    assert!(
        reason.contains("line 5") && reason.contains("X up to 320.000") && reason.contains("G55 at X280.000 Y50.000"),
        "{reason}"
    );
    let got: Vec<u8> = received(&mock)[before..].iter().copied().filter(|&b| b != b'?').collect();
    let got = String::from_utf8_lossy(&got).into_owned();
    assert!(got.lines().all(|l| l.starts_with('$')), "only the pre-flight's queries reached the machine: {got:?}");
    let (_, burns) = mock.finish();
    assert!(burns.is_empty(), "{burns:?}");
}
