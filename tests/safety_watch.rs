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

/// The largest shift a dropped digit of this job's coordinates can give a point without the
/// watch seeing it (`.152` as `.52`: 0.368 mm), rounded up; below the watch's 0.5 mm.
const SILENT_MM: f64 = 0.4;

fn point_to_burn(p: [f64; 2], b: &Burn) -> f64 {
    let (d, e) = ([b.to[0] - b.from[0], b.to[1] - b.from[1]], [p[0] - b.from[0], p[1] - b.from[1]]);
    let len2 = d[0] * d[0] + d[1] * d[1];
    let t = if len2 > 0.0 { ((e[0] * d[0] + e[1] * d[1]) / len2).clamp(0.0, 1.0) } else { 0.0 };
    (p[0] - b.from[0] - t * d[0]).hypot(p[1] - b.from[1] - t * d[1])
}

#[test]
fn drop_byte_500_a_stray_burn_is_stopped_from_the_status_reports_and_resume_finishes() {
    let text = rows_job();
    let mock = MockProc::start_at("4x", &["--fault", "drop-byte:500", "--transcript", "transcript.txt"]);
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
    // Each stray seen while a stream ran is stopped within two reports. A stray can also first show
    // in the report that opens a resume, when the last stop came as the bad line ran (the position
    // stop of `kinds` above is then that resume's): it depends on when the reports fall, so the
    // count may be empty, but never over 1.
    let strays = reports_until_the_hold(&transcript_chunks(&mock.path("transcript.txt")));
    assert!(strays.iter().all(|&n| n <= 1), "reports after the first stray one before the feed hold: {strays:?}");
    let (_, burns) = mock.finish();
    let job_moves = job_burns(&text);
    let (x0, y0, x1, y1) = (10.304, 10.152, 40.304, 15.152);
    for b in &burns {
        for p in [b.from, b.to] {
            let out = (x0 - p[0]).max(p[0] - x1).max(y0 - p[1]).max(p[1] - y1).max(0.0);
            assert!(out <= STRAY_MM, "a burn {out:.1} mm outside the job: {b:?} (stops: {kinds:?})");
        }
    }
    // A dropped digit that GRBL takes as a valid line is silent unless the machine leaves the
    // job (the watch) or a later line errors: both stop with the journal at the last line the
    // positions confirmed, so the resume redoes everything else. What stays is what no sender
    // can see: a digit that moves a point by less than the watch's 0.5 mm (`Y11.152` as
    // `Y11.52`: 0.37 mm; `X25.304` as `X25.04`: 0.26 mm). So every point of every job segment
    // lies within SILENT_MM of a burn, while a skipped 1 mm segment's middle is 0.5 mm from its
    // neighbours' ends and 1 mm from the next row.
    let extra = burns_not_in_job(&job_moves, &burns);
    let missing = job_segments_missing(&job_moves, &burns);
    for (i, m) in &missing {
        for k in 0..=20 {
            let t = k as f64 / 20.0;
            let p = [m.from[0] + t * (m.to[0] - m.from[0]), m.from[1] + t * (m.to[1] - m.from[1])];
            let d = burns.iter().map(|b| point_to_burn(p, b)).fold(f64::INFINITY, f64::min);
            assert!(
                d < SILENT_MM,
                "job segment {i} {m:?}: its point {p:?} is {d:.3} mm from every burn (skipped; stops: {kinds:?})"
            );
        }
    }
    eprintln!(
        "drop-byte:500: {runs} runs, stops {kinds:?}, {} burns not in the job, {} segments moved by a silent drop, \
         reports after each stray one before the hold {strays:?}",
        extra.len(),
        missing.len()
    );
}

/// The job's X/Y extent with the head's start at the origin, plus the watch's 1 mm margin.
const WATCHED: [f64; 4] = [-1.0, -1.0, 41.304, 16.152];

/// For each status report that shows the machine outside [`WATCHED`] while the job streams:
/// how many more reports the controller sent before the host's feed hold `!` (0: the hold came
/// right after the stray report; the issue asks for a stop within two reports, so at most 1).
/// A stream counts from the pre-flight's `$$` to its `!`, judged from its first report inside
/// (a resume starts where the last stop left the head); reports during a stop are not judged.
fn reports_until_the_hold(chunks: &[(bool, Vec<u8>)]) -> Vec<usize> {
    let mut out = Vec::new();
    let (mut streaming, mut inside_seen, mut pending): (bool, bool, Option<usize>) = (false, false, None);
    let (mut from_device, mut host_tail) = (Vec::new(), Vec::new());
    for (to_device, bytes) in chunks {
        if *to_device {
            // A `$$\n` split across two chunks still counts.
            host_tail.extend_from_slice(bytes);
            let seen = host_tail.windows(3).any(|w| w == b"$$\n");
            host_tail.drain(..host_tail.len().saturating_sub(2));
            if seen {
                streaming = true;
                inside_seen = false;
            }
            if bytes.contains(&b'!') && streaming {
                out.extend(pending.take());
                streaming = false;
            }
            continue;
        }
        from_device.extend_from_slice(bytes);
        while let Some(end) = from_device.iter().position(|&b| b == b'\n') {
            let line: Vec<u8> = from_device.drain(..=end).collect();
            let line = String::from_utf8_lossy(&line);
            let Some(mpos) = line.split('|').find_map(|f| f.strip_prefix("MPos:")) else { continue };
            let p: Vec<f64> =
                mpos.trim_end_matches(['>', '\r', '\n']).split(',').filter_map(|v| v.parse().ok()).collect();
            if !streaming || p.len() < 2 {
                continue;
            }
            let outside = p[0] < WATCHED[0] || p[1] < WATCHED[1] || p[0] > WATCHED[2] || p[1] > WATCHED[3];
            match &mut pending {
                Some(n) => *n += 1,
                None if outside && inside_seen => pending = Some(0),
                None => inside_seen |= !outside,
            }
        }
    }
    out.extend(pending);
    out
}

/// Every byte the controller received, from the mock's transcript, without the status polls.
fn lines_received(mock: &MockProc) -> String {
    let bytes: Vec<u8> = host_bytes(&mock.path("transcript.txt")).into_iter().filter(|&b| b != b'?').collect();
    String::from_utf8_lossy(&bytes).into_owned()
}

#[test]
fn a_job_with_a_g92_offset_and_arcs_streams_under_the_watch_and_burns_its_arcs() {
    // G92 makes machine (20,20) the job's X0 Y0; the arc bulges to machine X35.
    let text =
        "G21 G90\nG0 X20 Y20\nG92 X0 Y0\nM4 S0\nG1 X10 Y0 S150 F600\nG2 X10 Y-10 I0 J-5\nG1 X0 Y-10\nM5 S0\nG92.1\n";
    let mock = MockProc::start_at("4x", &["--transcript", "transcript.txt"]);
    let job = mock.path("job.gcode");
    std::fs::write(&job, text).unwrap();
    let (code, json, err) = send(&job, &mock.port, &[]);
    assert_eq!(code, 0, "{err} {json}");
    assert_eq!(json["outcome"], "completed");
    let warnings = json["warnings"].to_string();
    assert!(!warnings.contains("position watch off"), "the watch stays on: {warnings}");
    let got = lines_received(&mock);
    // `$#`/`$G` are read for G92.1 (it needs the stored G54 offset apart from G92); the job's
    // lines follow, each once, in order.
    let job_part = "G21G90\nG0X20Y20\nG92X0Y0\nM4S0\nG1X10Y0S150F600\nG2X10Y-10I0J-5\nG1X0Y-10\nM5S0\nG92.1\n";
    let at = got.find("$#\n$G\nG21G90\n").unwrap_or_else(|| panic!("offsets read just before the job: {got:?}"));
    assert_eq!(&got[at + 6..], job_part, "exactly the job after the offsets");
    let (_, burns) = mock.finish();
    let far = burns.iter().flat_map(|b| [b.from[0], b.to[0]]).fold(f64::NEG_INFINITY, f64::max);
    assert!((far - 35.0).abs() < 0.01, "the arc burned out to machine X35: {far}");
    assert!(burns.iter().all(|b| [b.from, b.to].iter().all(|p| p[1] > 9.99 && p[1] < 20.01)), "{burns:?}");
}

#[test]
fn a_job_with_stored_offsets_reads_them_first_and_burns_where_they_put_it() {
    // The job sets G55 to machine (50,40) with G10 L2 and burns there: the watch, following the
    // offsets from `$#`, lets it run (without them it would judge the burns at machine X0..10).
    let text = "G21 G90\nG10 L2 P2 X50 Y40\nG55\nG0 X0 Y0\nM4 S0\nG1 X10 S150 F300\nG1 X10 Y5\nM5 S0\nG54\n";
    let mock = MockProc::start_at("4x", &["--transcript", "transcript.txt"]);
    let job = mock.path("job.gcode");
    std::fs::write(&job, text).unwrap();
    let (code, json, err) = send(&job, &mock.port, &["--allow-system-commands"]);
    assert_eq!(code, 0, "{err} {json}");
    assert!(!json["warnings"].to_string().contains("position watch off"), "{json}");
    let got = lines_received(&mock);
    assert!(got.contains("$#\n$G\nG21G90\nG10L2P2X50Y40\nG55\n"), "offsets read before the first line: {got:?}");
    let (_, burns) = mock.finish();
    assert!(!burns.is_empty() && burns.iter().all(|b| b.from[0] >= 49.99 && b.to[0] <= 60.01), "{burns:?}");
}
