//! Every way `edgelit send` can be told to end goes through the safe stop (issue [safety]):
//! SIGTERM and SIGHUP mid-job give feed hold, soft reset and `M5`, the report with the signal
//! named, exit 3 and a journal; the burn log stops short of the job and holds nothing else; the
//! resume completes it. Through the real binaries, `mock-grbl` in real time on a pty.

mod stream_support;

use std::io::Read;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use stream_support::*;

/// Generous: the journal appears after the first completed lines, well under a second normally.
const FIRST_JOURNAL_WAIT: Duration = Duration::from_secs(120);

fn signal_mid_job(signal: libc::c_int, name: &str) {
    let mock = MockProc::start_at("realtime", &["--transcript", "transcript.txt"]);
    let job_text = segment_job(300, 3000.0); // 6 s of motion
    let job = mock.path("job.gcode");
    std::fs::write(&job, &job_text).unwrap();
    let journal = mock.path("job.journal.json");
    let mut child = Command::new(env!("CARGO_BIN_EXE_edgelit"))
        .args(["send", job.to_str().unwrap(), "--port", &mock.port, "--json", "--journal", journal.to_str().unwrap()])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The job is running once its journal exists (written after the first completed lines).
    let start = Instant::now();
    while !journal.exists() {
        assert!(start.elapsed() < FIRST_JOURNAL_WAIT, "no journal: the job never started");
        std::thread::sleep(Duration::from_millis(10));
    }
    // SAFETY: kill(2) on our own child's pid.
    assert_eq!(unsafe { libc::kill(child.id() as libc::pid_t, signal) }, 0);
    let mut out = String::new();
    child.stdout.take().unwrap().read_to_string(&mut out).unwrap();
    let mut err = String::new();
    child.stderr.take().unwrap().read_to_string(&mut err).unwrap();
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(3), "{name}: {err}");
    let json: serde_json::Value = serde_json::from_str(out.trim()).unwrap_or_else(|e| panic!("{e}: {out} {err}"));
    assert_eq!(json["reason"], format!("stopped by signal {name}"), "{json}");
    assert_eq!(json["stop"]["kind"], "signal");
    assert_eq!(json["stop"]["signal"], name);
    assert_eq!(json["laser_off"], true, "{json}");
    assert_eq!(json["state"], "Idle");
    let j: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&journal).unwrap()).unwrap();
    assert_eq!(j["finished"], false);
    assert_eq!(j["completed_line"], json["completed_line"]);
    assert_eq!(j["reason"], json["reason"]);
    let burned = read_burns(&mock.path("burns.jsonl"));
    let in_job = job_burns(&job_text);
    assert!(
        !burned.is_empty() && burned.len() < in_job.len(),
        "{name}: stopped mid-job ({} of {})",
        burned.len(),
        in_job.len()
    );
    assert!(burns_not_in_job(&in_job, &burned).is_empty(), "{name}: nothing burned that is not in the job");
    // The safe stop, byte-exact: from the feed hold on, the controller received only the soft
    // reset and M5 (status polls aside), no job line.
    let host = host_bytes(&mock.path("transcript.txt"));
    let hold = host.iter().position(|&b| b == b'!').unwrap_or_else(|| panic!("{name}: no feed hold sent"));
    let after: Vec<u8> = host[hold + 1..].iter().copied().filter(|&b| b != b'?').collect();
    assert_eq!(after, b"\x18M5\n", "{name}: after the hold: {:?}", String::from_utf8_lossy(&after));
    // The journal finishes the job.
    let (code, json, err) = send(&job, &mock.port, &["--resume", journal.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}\n{json}");
    let (_, burns) = mock.finish();
    assert_burns_match(&job_text, &burns, name);
}

#[test]
fn sigterm_mid_job_is_a_safe_stop_with_a_report() {
    signal_mid_job(libc::SIGTERM, "SIGTERM");
}

#[test]
fn sighup_mid_job_is_a_safe_stop_with_a_report() {
    signal_mid_job(libc::SIGHUP, "SIGHUP");
}

/// A closed stdout (`edgelit send --json | head -c0`, a log reader that went away) is no way
/// to lose a job or its report: nothing is written there before the end, the job completes, and
/// the JSON report goes to stderr when stdout cannot take it.
#[test]
fn a_closed_stdout_pipe_neither_stops_the_job_nor_loses_the_report() {
    let mock = MockProc::start(&[]);
    let job_text = segment_job(60, 3000.0);
    let job = mock.path("job.gcode");
    std::fs::write(&job, &job_text).unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_edgelit"))
        .args(["send", job.to_str().unwrap(), "--port", &mock.port, "--json"])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take()); // the reader goes away before the first byte
    let mut err = String::new();
    child.stderr.take().unwrap().read_to_string(&mut err).unwrap();
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(0), "{err}");
    let at = err.find("the JSON report follows here").unwrap_or_else(|| panic!("no report on stderr: {err}"));
    let json: serde_json::Value = serde_json::from_str(err[at..].lines().nth(1).unwrap()).unwrap();
    assert_eq!(json["outcome"], "completed", "{json}");
    assert_eq!(json["laser_off"], true);
    let (_, burns) = mock.finish();
    assert_burns_match(&job_text, &burns, "closed stdout");
}

/// The journal's folder deleted mid-job (issue [safety] item 3): the job stops first (nothing may
/// burn unrecorded), the same safe stop byte for byte, then the report says the journal could not
/// be written; exit 3.
#[test]
fn a_journal_that_becomes_unwritable_is_a_safe_stop_then_a_report() {
    let mock = MockProc::start_at("realtime", &["--transcript", "transcript.txt"]);
    let job_text = segment_job(300, 3000.0); // 6 s of motion
    let job = mock.path("job.gcode");
    std::fs::write(&job, &job_text).unwrap();
    let folder = mock.path("journals");
    std::fs::create_dir(&folder).unwrap();
    let journal = folder.join("job.journal.json");
    let child = Command::new(env!("CARGO_BIN_EXE_edgelit"))
        .args(["send", job.to_str().unwrap(), "--port", &mock.port, "--json", "--journal", journal.to_str().unwrap()])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while !journal.exists() {
        assert!(start.elapsed() < FIRST_JOURNAL_WAIT, "no journal: the job never started");
        std::thread::sleep(Duration::from_millis(10));
    }
    std::fs::remove_dir_all(&folder).unwrap();
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{err}");
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap_or_else(|e| panic!("{e}: {err}"));
    assert_eq!(json["stop"]["kind"], "journal", "{json}");
    let reason = json["reason"].as_str().unwrap();
    assert!(reason.contains("could not be written") && reason.contains("journals"), "{reason}");
    assert_eq!(json["laser_off"], true, "{json}");
    assert_eq!(json["state"], "Idle");
    assert!(err.contains("could not be written"), "{err}");
    let host = host_bytes(&mock.path("transcript.txt"));
    let hold = host.iter().position(|&b| b == b'!').expect("a feed hold");
    let after: Vec<u8> = host[hold + 1..].iter().copied().filter(|&b| b != b'?').collect();
    assert_eq!(after, b"\x18M5\n", "after the hold: {:?}", String::from_utf8_lossy(&after));
    let (_, burned) = mock.finish();
    let in_job = job_burns(&job_text);
    assert!(
        !burned.is_empty() && burned.len() < in_job.len(),
        "stopped mid-job ({} of {})",
        burned.len(),
        in_job.len()
    );
    assert!(burns_not_in_job(&in_job, &burned).is_empty(), "nothing burned that is not in the job");
}
