//! `edgelit profile read --port P` through the real binary: against the embedded mock, against
//! `mock-grbl` on a real pty with changed settings, `--update` on a copy of a profile, and ports
//! that do not exist, do not answer or are in Alarm. The mock's transcript shows that nothing but
//! `?`, `$$` and `$I` reached the controller.

mod stream_support;

use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use stream_support::{host_bytes, MockProc};

/// Runs edgelit; returns the exit code, the JSON on stdout, stderr.
fn edgelit(args: &[&str]) -> (i32, Value, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_edgelit")).args(args).stdin(Stdio::null()).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    let json = serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|_| panic!("no JSON on stdout: {:?}\nstderr: {stderr}", String::from_utf8_lossy(&out.stdout)));
    (out.status.code().unwrap_or(-1), json, stderr)
}

fn read(port: &str, extra: &[&str]) -> (i32, Value, String) {
    let mut args = vec!["profile", "read", "--port", port, "--json"];
    args.extend_from_slice(extra);
    edgelit(&args)
}

/// The differences as (setting, key, profile, machine) for an exact comparison.
fn differences(json: &Value) -> Vec<(String, String, Value, Value)> {
    json["differences"]
        .as_array()
        .unwrap()
        .iter()
        .map(|d| {
            (
                d["setting"].as_str().unwrap().to_string(),
                d["key"].as_str().unwrap().to_string(),
                d["profile"].clone(),
                d["machine"].clone(),
            )
        })
        .collect()
}

fn diff(setting: &str, key: &str, profile: f64, machine: f64) -> (String, String, Value, Value) {
    (setting.to_string(), key.to_string(), json!(profile), json!(machine))
}

fn shipped(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("firmware-profiles").join(format!("{name}.toml"))
}

/// Starts mock-grbl with a settings file (lines `$N=value`) and a transcript, plus `args`. The
/// folder holding the settings file is returned with it (it must outlive the mock's start).
fn mock_with_settings(settings: &str, args: &[&str]) -> (MockProc, tempfile::TempDir) {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("settings.txt");
    std::fs::write(&file, settings).unwrap();
    let file = file.to_str().unwrap().to_string();
    let mut all = vec!["--settings", file.as_str(), "--transcript", "transcript.txt"];
    all.extend_from_slice(args);
    (MockProc::start(&all), dir)
}

/// The lines the host sent, from a mock transcript (`<wall> <sim> > <escaped bytes>`), with the
/// realtime bytes `?`, `!`, `~` and 0x18 taken out (they are not lines).
fn host_lines(transcript: &Path) -> Vec<String> {
    let mut bytes = host_bytes(transcript);
    bytes.retain(|b| !matches!(b, b'?' | b'!' | b'~' | 0x18));
    String::from_utf8(bytes).unwrap().split('\n').filter(|l| !l.trim().is_empty()).map(str::to_string).collect()
}

#[test]
fn embedded_mock_equals_the_default_profile() {
    let (code, json, err) = read("mock", &[]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(json["profile"], "grbl-1.1-co2-40w");
    assert_eq!(json["differences"], json!([]), "{err}");
    assert_eq!(json["firmware"], "grbl-1.1");
    assert_eq!(json["version"], "1.1h.20190830");
    assert_eq!(json["state"], "Idle");
    assert_eq!(json["settings"]["$30"], 1000.0);
    assert_eq!(json["settings"]["$130"], 300.0);
    assert_eq!(json["rx_buffer"], json!({"profile": 128, "machine": 128}));
    assert_eq!(json["updated"], false);
    // Every expected setting was compared, and the rx buffer, blocks and firmware.
    let keys: Vec<&str> = json["compared"].as_array().unwrap().iter().map(|c| c["setting"].as_str().unwrap()).collect();
    assert_eq!(keys, ["$11", "$30", "$31", "$32", "$110", "$111", "$120", "$121", "$130", "$131", "$I", "$I", "$I"]);
    assert!(err.contains("0 differences"), "{err}");
}

#[test]
fn embedded_mock_against_the_diode_profile_lists_exactly_its_differences() {
    let (code, json, err) = read("mock", &["--profile", "grbl-1.1-diode"]);
    assert_eq!(code, 0, "a report: differences are not a failure\n{err}");
    // The diode frame: 400 x 400 mm, 6000 mm/min, 1500 mm/s²; the mock is the K40.
    assert_eq!(
        differences(&json),
        vec![
            diff("$110", "max_rate_mm_min[0]", 6000.0, 24000.0),
            diff("$111", "max_rate_mm_min[1]", 6000.0, 24000.0),
            diff("$120", "accel_mm_s2[0]", 1500.0, 3000.0),
            diff("$121", "accel_mm_s2[1]", 1500.0, 3000.0),
            diff("$130", "work_area_mm[0]", 400.0, 300.0),
            diff("$131", "work_area_mm[1]", 400.0, 200.0),
        ]
    );
    for line in ["$130     work_area_mm[0]", "DIFFERENT", "6 differences"] {
        assert!(err.contains(line), "human table lacks {line:?}:\n{err}");
    }
}

#[test]
fn pty_mock_with_changed_settings_reports_them_and_sends_no_motion() {
    let (mock, _settings) = mock_with_settings("$30=255\n$120=2500\n$11=0.02\n", &["--rx-buffer", "256"]);
    let profile = shipped("grbl-1.1-co2-40w");
    let (code, json, err) = read(&mock.port, &["--profile", profile.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(
        differences(&json),
        vec![
            diff("$11", "junction_deviation_mm", 0.01, 0.02),
            diff("$30", "s_max", 1000.0, 255.0),
            diff("$120", "accel_mm_s2[0]", 3000.0, 2500.0),
            diff("$I", "rx_buffer", 128.0, 256.0),
        ]
    );
    assert_eq!(json["rx_buffer"], json!({"profile": 128, "machine": 256}));
    assert_eq!(json["port"], mock.port.as_str());
    // edgelit has exited: the transcript (flushed per chunk) holds everything it sent.
    let sent = host_lines(&mock.path("transcript.txt"));
    assert_eq!(sent, ["$$", "$I"], "only the two queries reached the controller");
    let (summary, burns) = mock.finish();
    assert!(burns.is_empty(), "burn log not empty: {burns:?}");
    assert_eq!(summary["motion_seconds"], 0.0);
    assert_eq!(summary["lines"], 2);
}

#[test]
fn update_writes_the_machine_values_keeping_every_other_byte_and_a_second_read_is_clean() {
    let (mock, _settings) = mock_with_settings("$30=255\n$120=2500\n", &["--rx-buffer", "256"]);
    let dir = tempfile::tempdir().unwrap();
    let copy = dir.path().join("grbl-1.1-co2-40w.toml");
    let original = std::fs::read_to_string(shipped("grbl-1.1-co2-40w")).unwrap();
    std::fs::write(&copy, &original).unwrap();
    let copy_arg = copy.to_str().unwrap();

    let (code, json, err) = read(&mock.port, &["--profile", copy_arg, "--update"]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(json["updated"], true);
    assert_eq!(json["updated_path"], copy_arg);
    assert!(err.contains(&format!("updated {copy_arg}")), "says which file changed:\n{err}");
    assert_eq!(differences(&json).len(), 3, "the report is of the machine before the update");
    // Exactly the three values changed; every comment, space and line elsewhere is as it was.
    let expected = original
        .replacen("s_max = 1000 ", "s_max = 255 ", 1)
        .replacen("accel_mm_s2 = [3000, 3000]", "accel_mm_s2 = [2500, 3000]", 1)
        .replacen("rx_buffer = 128 ", "rx_buffer = 256 ", 1);
    assert_ne!(expected, original);
    assert_eq!(std::fs::read_to_string(&copy).unwrap(), expected);

    let (code, json, err) = read(&mock.port, &["--profile", copy_arg]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(json["differences"], json!([]), "{err}");
    let (_, burns) = mock.finish();
    assert!(burns.is_empty());
}

#[test]
fn update_refuses_a_machine_value_that_fails_validation_and_names_the_key() {
    // $30=0 would make s_max 0 (must be above 0): nothing may be written.
    let (mock, _settings) = mock_with_settings("$30=0\n", &[]);
    let dir = tempfile::tempdir().unwrap();
    let copy = dir.path().join("grbl-1.1-co2-40w.toml");
    let original = std::fs::read_to_string(shipped("grbl-1.1-co2-40w")).unwrap();
    std::fs::write(&copy, &original).unwrap();
    let (code, json, err) = read(&mock.port, &["--profile", copy.to_str().unwrap(), "--update"]);
    assert_eq!(code, 2, "{err}");
    let message = json["error"].as_str().unwrap();
    assert!(message.contains("--update refused") && message.contains("s_max=0"), "{message}");
    assert!(message.contains(": s_max:"), "the invalid key is named: {message}");
    assert_eq!(std::fs::read_to_string(&copy).unwrap(), original, "file untouched");
}

#[test]
fn ports_that_do_not_exist_or_do_not_answer_fail_naming_the_port() {
    let (code, json, _) = read("/dev/edgelit-no-such-port", &[]);
    assert_eq!(code, 1);
    assert!(json["error"].as_str().unwrap().contains("/dev/edgelit-no-such-port"), "{json}");

    // A TCP port nobody listens on.
    let free = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap();
    let (code, json, _) = read(&format!("tcp://{free}"), &[]);
    assert_ne!(code, 0);
    assert!(json["error"].as_str().unwrap().contains(&free.to_string()), "{json}");

    // A pty whose other end never answers: the job's wording, with the port.
    let (master, slave) = serialport::TTYPort::pair().unwrap();
    let path = serialport::SerialPort::name(&slave).unwrap();
    let (code, json, _) = read(&path, &[]);
    drop(master);
    assert_eq!(code, 1);
    let message = json["error"].as_str().unwrap();
    assert!(message.contains(&path) && message.contains("the controller does not answer"), "{message}");
}

#[test]
fn a_machine_in_alarm_is_refused_with_what_to_do() {
    let mock = MockProc::start(&["--homing"]);
    let (code, json, _) = read(&mock.port, &[]);
    assert_eq!(code, 3);
    let message = json["error"].as_str().unwrap();
    assert!(message.contains(&mock.port), "{message}");
    assert!(message.contains("machine is in Alarm") && message.contains("$H"), "{message}");
    let (summary, burns) = mock.finish();
    assert!(burns.is_empty());
    assert_eq!(summary["lines"], 0, "not even $$ was sent");
}
