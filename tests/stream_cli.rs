//! `edgelit send` exit codes and JSON keys through the real binary.

mod stream_support;

use stream_support::*;

const KEYS: [&str; 10] = [
    "lines_sent",
    "lines_acked",
    "errors",
    "alarms",
    "state",
    "aborted",
    "seconds",
    "journal",
    "bytes_sent",
    "max_rx_in_flight",
];

#[test]
fn send_to_the_in_process_mock_completes_with_every_json_key() {
    let dir = tempfile::tempdir().unwrap();
    let job = dir.path().join("lamp.gcode");
    let (text, _) = lamp_job(6, 2.0);
    std::fs::write(&job, &text).unwrap();
    let (code, json, err) = send(&job, "mock", &[]);
    assert_eq!(code, 0, "{err}");
    for k in KEYS {
        assert!(json.get(k).is_some(), "key {k} missing: {json}");
    }
    assert_eq!(json["aborted"], false);
    assert_eq!(json["journal"], dir.path().join("lamp.gcode.journal.json").to_str().unwrap());
    assert_eq!(json["mock"]["errors"], 0);
    assert_eq!(json["mock"]["bytes_dropped"], 0);
    assert!(err.contains("completed"), "{err}");
}

#[test]
fn refusal_is_exit_3_with_the_reason_and_nothing_sent() {
    let mock = MockProc::start(&["--homing"]);
    let job = mock.path("job.gcode");
    std::fs::write(&job, segment_job(10, 3000.0)).unwrap();
    let (code, json, err) = send(&job, &mock.port, &[]);
    assert_eq!(code, 3, "{err}");
    assert_eq!(json["outcome"], "refused");
    assert_eq!(json["aborted"], true);
    assert_eq!(json["lines_sent"], 0);
    assert_eq!(json["state"], "Alarm");
    assert!(err.contains("$H") && err.contains("$X"), "{err}");
    let (_, burns) = mock.finish();
    assert!(burns.is_empty());
}

#[test]
fn bad_input_is_exit_2_naming_the_line() {
    let dir = tempfile::tempdir().unwrap();
    let job = dir.path().join("bad.gcode");
    std::fs::write(&job, format!("G21\nG1 X1.5E-3 F100\nG1 X{}\n", "1".repeat(90))).unwrap();
    let (code, json, _) = send(&job, "mock", &[]);
    assert_eq!(code, 2);
    // The job grammar ([safety]) refuses the exponent before anything else looks at the job.
    let msg = json["error"].as_str().unwrap();
    assert!(msg.contains("line 2") && msg.contains("E-3"), "{msg}");
    // A line longer than GRBL's line buffer, named with the limit.
    let long = dir.path().join("long.gcode");
    std::fs::write(&long, format!("G21\nG1 X1 F100\nG1 X1.{}\n", "0".repeat(90))).unwrap();
    let (code, json, _) = send(&long, "mock", &[]);
    assert_eq!(code, 2);
    let msg = json["error"].as_str().unwrap();
    assert!(msg.contains("line 3") && msg.contains("79"), "{msg}");
    let (code, _, _) = send(&job, "tcp://nohost", &[]);
    assert_eq!(code, 2, "a TCP port without :PORT is a usage error");
    let (code, json, _) = send(&dir.path().join("missing.gcode"), "mock", &[]);
    assert_eq!(code, 2);
    assert!(json["error"].as_str().unwrap().contains("missing.gcode"));
}
