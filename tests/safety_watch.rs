//! The position watch through the real binaries (issue [safety] item 4): `mock-grbl --fault
//! drop-byte:500` on a pty drops every 500th byte the controller receives; a dropped `.` turns
//! `G1 X14.304` into `G1 X14304`, a line the firmware (and the mock) accepts and burns for
//! metres. `edgelit send` must stop such a machine from its status reports, long before the
//! next `error:N`, and `--resume` must finish the job.
//!
//! The mock runs at 4x real time: the watch judges the positions of a moving machine (at `max`
//! speed every move ends before the next status report).

mod stream_support;

use stream_support::*;

/// Six rows of 30 one-millimetre burns at 1200 mm/min, every coordinate with three decimals.
fn rows_job() -> String {
    let mut text = String::from("G21 G90\nM4 S0\nG0 X10.000 Y10.000\n");
    for row in 0..6 {
        let y = 10.0 + row as f64 + 0.152;
        for i in 0..30 {
            let x = if row % 2 == 0 { 10 + i } else { 40 - i } as f64 + 0.304;
            let f = if row == 0 && i == 0 { " S300 F1200" } else { "" };
            text.push_str(&format!("G1 X{x:.3} Y{y:.3}{f}\n"));
        }
    }
    text.push_str("M5 S0\n");
    text
}

/// How far outside the job's bounds a burn may reach before the watch has stopped it: two
/// status intervals (0.2 s each, wall clock) at 4x of 1200 mm/min is 32 mm, plus the feed
/// hold's deceleration and the watch's 1 mm margin. A missed stray line (the issue: 14 m) is
/// far beyond it.
const STRAY_MM: f64 = 40.0;

#[test]
fn drop_byte_500_a_stray_burn_is_stopped_from_the_status_reports_and_resume_finishes() {
    let text = rows_job();
    let mock = MockProc::start_at("4x", &["--fault", "drop-byte:500"]);
    let job = mock.path("job.gcode");
    std::fs::write(&job, &text).unwrap();
    let journal = mock.path("job.journal.json");
    let jpath = journal.to_str().unwrap().to_string();
    let (mut code, mut json, mut err) = send(&job, &mock.port, &["--journal", &jpath]);
    let mut kinds = Vec::new();
    let mut runs = 1;
    while code != 0 {
        assert_eq!(code, 3, "{err}");
        let kind = json["stop"]["kind"].as_str().unwrap_or_default().to_string();
        assert!(kind == "position" || kind == "line_error", "a drop stops as a stray position or a bad line: {json}");
        assert_eq!(json["laser_off"], true, "laser off after the stop: {json}");
        if kind == "position" {
            let reason = json["reason"].as_str().unwrap();
            assert!(reason.contains("line ") && reason.contains('X'), "names the line and the position: {reason}");
            let j: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&journal).unwrap()).unwrap();
            assert!(j["suspect_from"].as_u64().is_some(), "the journal marks the suspect lines: {j}");
        }
        kinds.push(kind);
        if json["state"] == "Alarm" {
            mock.operator_writes(b"$X\n");
        }
        assert!(runs < 12, "no completion after {runs} runs: {json}");
        (code, json, err) = send(&job, &mock.port, &["--resume", &jpath]);
        runs += 1;
    }
    assert!(kinds.iter().any(|k| k == "position"), "a dropped byte burned off the job and was caught: {kinds:?}");
    let (_, burns) = mock.finish();
    let job_moves = job_burns(&text);
    let (x0, y0, x1, y1) = (10.304, 10.152, 40.304, 15.152);
    for b in &burns {
        for p in [b.from, b.to] {
            let out = (x0 - p[0]).max(p[0] - x1).max(y0 - p[1]).max(p[1] - y1).max(0.0);
            assert!(out <= STRAY_MM, "a burn {out:.1} mm outside the job: {b:?} (stops: {kinds:?})");
        }
    }
    // A silent digit drop stays on its line (a valid line no sender can tell from the real one):
    // every job segment not burned has a wrong burn ending at one of its ends or on it (a
    // dropped last digit shortens a move: `X25.304` burned as `X25.34`), so nothing else was
    // skipped.
    let near = |p: [f64; 2], q: [f64; 2]| (q[0] - p[0]).hypot(q[1] - p[1]) < TOL;
    let on = |p: [f64; 2], m: &Burn| {
        let (d, e) = ([m.to[0] - m.from[0], m.to[1] - m.from[1]], [p[0] - m.from[0], p[1] - m.from[1]]);
        let len2 = d[0] * d[0] + d[1] * d[1];
        let t = ((e[0] * d[0] + e[1] * d[1]) / len2).clamp(0.0, 1.0);
        near(p, [m.from[0] + t * d[0], m.from[1] + t * d[1]])
    };
    let extra = burns_not_in_job(&job_moves, &burns);
    for (i, m) in &job_segments_missing(&job_moves, &burns) {
        let explained =
            extra.iter().any(|b| [b.from, b.to].iter().any(|&p| near(p, m.from) || near(p, m.to) || on(p, m)));
        assert!(explained, "job segment {i} {m:?} missing with no damaged line next to it (stops: {kinds:?})");
    }
    eprintln!("drop-byte:500: {runs} runs, stops {kinds:?}, {} burns not in the job", extra.len());
}
