//! `edgelit send` (the real binary) against `mock-grbl` (the real binary) on a real pty: full
//! jobs in both flow-control modes, TCP, and every fault kind of the mock. In every case the
//! mock's burn log is compared with the job's own G1 moves: no segment missing, none extra.

mod stream_support;

use stream_support::*;

fn write_job(mock: &MockProc, text: &str) -> std::path::PathBuf {
    let p = mock.path("job.gcode");
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn full_job_over_pty_with_character_counting_burns_exactly_the_job() {
    let mock = MockProc::start(&[]);
    let (text, _) = lamp_job(8, 2.0);
    let job = write_job(&mock, &text);
    let (code, json, err) = send(&job, &mock.port, &[]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(json["aborted"], false);
    assert_eq!(json["state"], "Idle");
    assert_eq!(json["mode"], "count");
    let sent = json["lines_sent"].as_u64().unwrap();
    assert_eq!(json["lines_acked"].as_u64().unwrap(), sent);
    let expected_bytes: usize =
        edgelit::device::grbl::prepare_lines(&text).unwrap().iter().map(|l| l.send.len() + 1).sum();
    assert_eq!(
        json["bytes_sent"].as_u64().unwrap() as usize,
        expected_bytes,
        "every byte written is counted, \\n included"
    );
    let max = json["max_rx_in_flight"].as_u64().unwrap();
    assert!(max <= 128 && max > 100, "max_rx_in_flight {max}");
    let journal: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(json["journal"].as_str().unwrap()).unwrap()).unwrap();
    assert_eq!(journal["finished"], true);
    let (summary, burns) = mock.finish();
    assert_eq!(summary["bytes_dropped"], 0, "pitfall 1: the RX buffer never overran");
    assert_eq!(summary["errors"], 0);
    assert_burns_match(&text, &burns, "count mode");
}

#[test]
fn send_response_mode_and_crlf_job_give_one_reply_per_line() {
    let mock = MockProc::start(&[]);
    let (text, _) = lamp_job(4, 3.0);
    let crlf = text.replace('\n', "\r\n");
    let job = write_job(&mock, &crlf);
    let (code, json, err) = send(&job, &mock.port, &["--mode", "ack"]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(json["mode"], "ack");
    let longest = edgelit::device::grbl::prepare_lines(&text).unwrap().iter().map(|l| l.send.len() + 1).max().unwrap();
    assert_eq!(json["max_rx_in_flight"].as_u64().unwrap() as usize, longest, "one line in flight at a time");
    let (summary, burns) = mock.finish();
    // Pitfall 2: `\r\n` would give two replies per line; the streamer sends `\n` only, so the
    // controller saw exactly our lines plus the two pre-flight commands ($$ and $I).
    assert_eq!(summary["lines"].as_u64().unwrap(), json["lines_sent"].as_u64().unwrap() + 2);
    assert_burns_match(&text, &burns, "ack mode");
}

#[test]
fn tcp_link_streams_a_job() {
    let dir = tempfile::tempdir().unwrap();
    let mut child = std::process::Command::new(mock_grbl())
        .args(["--tcp", "127.0.0.1:0", "--speed", "max", "--burn-log", "burns.jsonl", "--exit-on-stdin-eof"])
        .current_dir(dir.path())
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    std::io::BufRead::read_line(&mut std::io::BufReader::new(child.stdout.take().unwrap()), &mut line).unwrap();
    let addr = line.trim().strip_prefix("tcp ").expect("tcp line").to_string();
    let (text, _) = lamp_job(4, 2.0);
    let job = dir.path().join("job.gcode");
    std::fs::write(&job, &text).unwrap();
    let (code, json, err) = send(&job, &format!("tcp://{addr}"), &[]);
    drop(child.stdin.take());
    child.wait().unwrap();
    assert_eq!(code, 0, "{err}");
    assert_eq!(json["state"], "Idle");
    assert_burns_match(&text, &read_burns(&dir.path().join("burns.jsonl")), "tcp");
}

/// Runs the job under `fault`; after every stop does what the report tells the operator
/// (reconnect, unlock) and resumes from the journal until the job completes.
fn fault_case(fault: &str, job_text: &str) -> Vec<serde_json::Value> {
    let (reports, burns) = fault_run(fault, job_text);
    assert_burns_match(job_text, &burns, &format!("{fault} ({} runs)", reports.len()));
    reports
}

fn fault_run(fault: &str, job_text: &str) -> (Vec<serde_json::Value>, Vec<Burn>) {
    let mut mock = MockProc::start(&["--fault", fault]);
    let job = write_job(&mock, job_text);
    let journal = mock.path("job.journal.json");
    let jpath = journal.to_str().unwrap().to_string();
    let (mut code, mut json, mut err) = send(&job, &mock.port, &["--journal", &jpath]);
    let mut reports = vec![json.clone()];
    let mut last_completed = 0;
    while code != 0 {
        assert_eq!(code, 3, "{fault}: {err}");
        assert_eq!(json["aborted"], true);
        let reason = json["reason"].as_str().unwrap_or_default().to_string();
        assert!(!reason.is_empty(), "{fault}: a stop names its reason");
        assert!(err.contains(&reason), "{fault}: the reason is printed: {err}");
        let link_lost = reason.starts_with("link lost");
        if !link_lost {
            assert_eq!(json["laser_off"], true, "{fault}: laser off after the stop: {json}");
        }
        let j: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&journal).unwrap()).unwrap();
        assert_eq!(j["completed_line"], json["completed_line"], "{fault}: the journal holds the report's line");
        assert_eq!(j["finished"], false);
        let completed = j["completed_line"].as_u64().unwrap();
        assert!(reports.len() == 1 || completed >= last_completed, "{fault}: no progress lost");
        last_completed = completed;
        if link_lost {
            mock.next_port();
        }
        if json["state"] == "Alarm" {
            // What the report asks the operator to do: unlock (the mock has no homing switches).
            mock.operator_writes(b"$X\n");
        }
        assert!(reports.len() < 8, "{fault}: no completion after {} resumes: {json}", reports.len());
        (code, json, err) = send(&job, &mock.port, &["--resume", &jpath]);
        reports.push(json.clone());
    }
    assert_eq!(json["state"], "Idle", "{fault}");
    let (summary, burns) = mock.finish();
    assert_eq!(summary["bytes_dropped"], 0, "{fault}: no RX overrun");
    (reports, burns)
}

#[test]
fn fault_disconnect_after_is_an_abort_that_resume_completes() {
    let (text, _) = lamp_job(12, 1.0);
    let r = fault_case("disconnect-after:40", &text);
    assert!(r.len() >= 2, "the link loss stops the first run");
    assert!(r[0]["reason"].as_str().unwrap().starts_with("link lost"), "{}", r[0]);
}

#[test]
fn fault_reset_after_aborts_with_position_lost_and_resume_completes() {
    let (text, _) = lamp_job(12, 1.0);
    let r = fault_case("reset-after:60", &text);
    assert!(r[0]["reason"].as_str().unwrap().contains("reset itself"), "pitfall 5: {}", r[0]);
    assert!(r[0]["reason"].as_str().unwrap().contains("position lost"));
}

#[test]
fn fault_alarm_after_is_a_critical_alarm_not_a_lost_link() {
    let (text, _) = lamp_job(12, 1.0);
    let r = fault_case("alarm-after:50", &text);
    let first = &r[0];
    assert_eq!(first["alarms"][0]["code"], 1, "{first}");
    assert_eq!(first["alarms"][0]["critical"], true);
    assert!(first["reason"].as_str().unwrap().starts_with("ALARM:1"), "pitfall 4: {first}");
    assert_eq!(first["state"], "Alarm", "after the reset a hard limit leaves the machine locked");
}

#[test]
fn fault_door_after_stops_cleanly_and_resume_completes() {
    let (text, _) = lamp_job(12, 1.0);
    let r = fault_case("door-after:50", &text);
    assert!(r[0]["reason"].as_str().unwrap().contains("door"), "{}", r[0]);
    assert_eq!(r[0]["alarms"].as_array().unwrap().len(), 0, "reset from a completed hold: no ALARM:3");
}

#[test]
fn fault_stall_ok_is_not_a_stall() {
    let (text, _) = lamp_job(4, 2.0);
    let r = fault_case("stall-ok:300", &text);
    assert_eq!(r.len(), 1, "pitfall 9: withheld oks while status answers are not a stall: {}", r[0]);
}

#[test]
fn fault_garble_repairs_damaged_oks_or_stops_cleanly() {
    let (text, _) = lamp_job(12, 1.0);
    fault_case("garble:97", &text);
}

/// Line noise towards the controller. GRBL 1.1 has no checksum on received lines: a dropped
/// letter, `\n` or sign gives an error (the stream stops there and resumes), but a dropped digit
/// can turn `Y50.000` into `Y0.000`, a valid line no sender can tell from the real one. What the
/// driver guarantees: a clean stop at the first error and a resume that completes; the damage of a
/// silent drop stays on the damaged line: each wrong burn starts or ends on a point of the job,
/// and each job segment not burned shares an end with a wrong burn (the line that replaced it).
#[test]
fn fault_drop_byte_stops_at_the_first_error_and_resumes() {
    let (text, _) = lamp_job(12, 1.0);
    let (reports, burns) = fault_run("drop-byte:1499", &text);
    let job = job_burns(&text);
    let near = |p: [f64; 2], q: [f64; 2]| (q[0] - p[0]).hypot(q[1] - p[1]) < TOL;
    let on_job_point = |p: [f64; 2]| job.iter().any(|j| near(j.from, p) || near(j.to, p));
    let extra = burns_not_in_job(&job, &burns);
    for b in &extra {
        assert!(on_job_point(b.from) || on_job_point(b.to), "a wrong burn away from the job: {b:?}");
    }
    let missing = job_segments_missing(&job, &burns);
    for (i, m) in &missing {
        let explained = extra.iter().any(|b| [b.from, b.to].iter().any(|&p| near(p, m.from) || near(p, m.to)));
        assert!(explained, "job segment {i} {m:?} missing with no damaged line next to it");
    }
    assert!(extra.len() <= 2 * reports.len() * 3, "{} wrong burns in {} runs", extra.len(), reports.len());
    eprintln!(
        "drop-byte:1499: {} runs, {} burns not in the job, {} of {} job segments replaced (silent digit drops)",
        reports.len(),
        extra.len(),
        missing.len(),
        job.len()
    );
}
