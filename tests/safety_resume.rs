//! [safety] items 7 and 9 through the real binaries (`edgelit send`, `mock-grbl` on a pty, its
//! transcript and burn log): a resume checks that the journal belongs to the job (fingerprint,
//! line count, a completed line inside the job) before the port is opened, and that the machine
//! is where the journal left it (a power cycle loses the position) before a single motion line.

mod stream_support;

use std::path::{Path, PathBuf};
use stream_support::*;

/// A job stopped mid-way by the safety door on a first `mock-grbl`: the job file, its journal and
/// the burns of that first run. The files live in `dir` (they outlive the first controller).
fn stopped_job(dir: &Path, text: &str) -> (PathBuf, PathBuf, Vec<Burn>) {
    let mock = MockProc::start(&["--fault", "door-after:40"]);
    let job = dir.join("job.gcode");
    std::fs::write(&job, text).unwrap();
    let journal = dir.join("job.journal.json");
    let (code, json, err) = send(&job, &mock.port, &["--journal", journal.to_str().unwrap()]);
    assert_eq!(code, 3, "{err}");
    assert!(json["reason"].as_str().unwrap().contains("door"), "{json}");
    assert_eq!(json["laser_off"], true);
    let (_, burns) = mock.finish();
    assert!(!burns.is_empty(), "the first run burned part of the job");
    (job, journal, burns)
}

fn journal_json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// Every byte the controller received, without the status polls.
fn received_lines(mock: &MockProc) -> String {
    let bytes: Vec<u8> = host_bytes(&mock.path("transcript.txt")).into_iter().filter(|&b| b != b'?').collect();
    String::from_utf8(bytes).unwrap()
}

#[test]
fn a_resume_after_a_power_cycle_is_refused_naming_both_positions_until_trusted() {
    let dir = tempfile::tempdir().unwrap();
    let (text, _) = lamp_job(12, 1.0);
    let (job, journal, first_burns) = stopped_job(dir.path(), &text);
    let j = journal_json(&journal);
    let at: Vec<f64> = j["position"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    assert!(at[0].hypot(at[1]) > 1.0, "the door stopped the head away from the origin: {j}");

    // The controller powered off and on: a fresh mock-grbl reports MPos 0,0,0.
    let mock = MockProc::start(&["--transcript", "transcript.txt"]);
    let jpath = journal.to_str().unwrap();
    let (code, json, err) = send(&job, &mock.port, &["--resume", jpath]);
    assert_eq!(code, 3, "{err}");
    assert_eq!(json["outcome"], "refused", "{json}");
    let reason = json["reason"].as_str().unwrap();
    let journal_at = format!("X{:.3} Y{:.3}", at[0], at[1]);
    assert!(reason.contains("X0.000 Y0.000") && reason.contains(&journal_at), "names both positions: {reason}");
    assert!(reason.contains("$H") && reason.contains("--trust-position"), "asks for homing or trust: {reason}");
    // Nothing moved: the controller got the pre-flight's queries and no job line.
    let got = received_lines(&mock);
    assert!(got.lines().all(|l| l.starts_with('$')), "only queries before the refusal: {got:?}");
    assert_eq!(journal_json(&journal)["completed_line"], j["completed_line"], "the journal is left as it was");

    // The operator knows the head is where the job expects (here: the mock's frame is the job's).
    let (code, json, err) = send(&job, &mock.port, &["--resume", jpath, "--trust-position"]);
    assert_eq!(code, 0, "{err}\n{json}");
    let (_, burns) = mock.finish();
    let all: Vec<Burn> = first_burns.into_iter().chain(burns).collect();
    assert_burns_match(&text, &all, "door stop, power cycle, trusted resume");
}

#[test]
fn a_journal_of_another_job_or_beyond_its_end_is_refused_before_a_single_byte() {
    let dir = tempfile::tempdir().unwrap();
    let (text, _) = lamp_job(12, 1.0);
    let (job, journal, _) = stopped_job(dir.path(), &text);
    let mock = MockProc::start(&["--transcript", "transcript.txt"]);
    let jpath = journal.to_str().unwrap().to_string();

    // Another job's file with this journal.
    let other = dir.path().join("other.gcode");
    std::fs::write(&other, segment_job(40, 3000.0)).unwrap();
    let (code, json, err) = send(&other, &mock.port, &["--resume", &jpath]);
    assert_eq!(code, 2, "{err}");
    let msg = json["error"].as_str().unwrap();
    assert!(msg.contains("another job") && msg.contains(job.to_str().unwrap()), "names the journal's job: {msg}");

    // The same job with one byte changed (a hand edit): its fingerprint no longer matches.
    let edited = dir.path().join("edited.gcode");
    std::fs::write(&edited, text.replacen("F", "F1", 1)).unwrap();
    let (code, json, _) = send(&edited, &mock.port, &["--resume", &jpath]);
    assert_eq!(code, 2, "{json}");
    assert!(json["error"].as_str().unwrap().contains("another job"), "{json}");

    // This job's journal with a completed line beyond the job's end.
    let mut j = journal_json(&journal);
    let last = text.lines().count() as u64;
    j["completed_line"] = serde_json::json!(last + 5);
    let beyond = dir.path().join("beyond.journal.json");
    std::fs::write(&beyond, serde_json::to_string(&j).unwrap()).unwrap();
    let (code, json, _) = send(&job, &mock.port, &["--resume", beyond.to_str().unwrap()]);
    assert_eq!(code, 2, "{json}");
    let msg = json["error"].as_str().unwrap();
    assert!(msg.contains("beyond the job's last line"), "{msg}");

    assert_eq!(host_bytes(&mock.path("transcript.txt")), b"", "refused before a single byte");
    let (_, burns) = mock.finish();
    assert!(burns.is_empty());
}
