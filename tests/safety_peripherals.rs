//! [safety] item 6 through the real binaries: `mock-modbus` (the peripherals' Modbus TCP server)
//! is killed while `edgelit send` streams to `mock-grbl` on a pty. The job stops with the laser
//! off, exit 3, the full report naming the peripherals' link, and the journal's reason is that
//! link (not "stopped by the operator"); with the server back, `--resume` burns the rest of the
//! job, every segment once.

mod stream_support;

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use stream_support::*;

/// `target/<profile>/mock-modbus` next to the edgelit binary (built if missing, as mock-grbl).
fn mock_modbus() -> PathBuf {
    let edgelit = PathBuf::from(env!("CARGO_BIN_EXE_edgelit"));
    let dir = edgelit.parent().unwrap();
    let path = dir.join("mock-modbus");
    if !path.exists() {
        let mut cmd = Command::new(env!("CARGO"));
        cmd.args(["build", "-p", "mock-device", "--bin", "mock-modbus"]);
        if dir.file_name().is_some_and(|n| n == "release") {
            cmd.arg("--release");
        }
        assert!(cmd.status().expect("cargo build -p mock-device").success(), "building mock-modbus failed");
    }
    path
}

/// Starts `mock-modbus --tcp ADDR`; the child and the address it serves.
fn start_modbus(addr: &str) -> (Child, String) {
    let mut child = Command::new(mock_modbus())
        .args(["--tcp", addr])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap();
    let mut first = String::new();
    BufReader::new(child.stdout.take().unwrap()).read_line(&mut first).unwrap();
    let served = first.trim().strip_prefix("tcp ").unwrap_or_else(|| panic!("mock-modbus said {first:?}")).to_string();
    (child, served)
}

/// The default machine profile plus a `[peripherals]` section on `addr`, saved in `dir`.
fn profile_with_peripherals(dir: &Path, addr: &str) -> PathBuf {
    let base = edgelit::profile::Profile::load(edgelit::profile::DEFAULT_PROFILE, None).unwrap();
    let text = edgelit::profile::sources::resolve(&base.name, None).unwrap().text;
    let section = format!(
        "\n[peripherals]\nlink = \"tcp://{addr}\"\nunit = 1\nexhaust_after_s = 0.2\n\n\
         [peripherals.points]\nair_assist = {{ kind = \"coil\", address = 0 }}\n\
         lid_closed = {{ kind = \"discrete_input\", address = 1 }}\n"
    );
    let path = dir.join(format!("{}.toml", base.name));
    std::fs::write(&path, text + &section).unwrap();
    path
}

#[test]
fn a_modbus_server_killed_mid_job_is_exit_3_with_the_report_and_the_journal_naming_the_link() {
    let (mut modbus, addr) = start_modbus("127.0.0.1:0");
    let mock = MockProc::start_at("realtime", &[]);
    let profile = profile_with_peripherals(mock.dir.path(), &addr);
    let p = profile.to_str().unwrap().to_string();
    let job_text = segment_job(150, 3000.0); // about 3 s of motion
    let job = mock.path("job.gcode");
    std::fs::write(&job, &job_text).unwrap();
    let running = {
        let (job, port, p) = (job.clone(), mock.port.clone(), p.clone());
        std::thread::spawn(move || send(&job, &port, &["--profile", &p]))
    };
    // Kill the server once the laser has burned (an event, not a time).
    let burns_file = mock.path("burns.jsonl");
    let start = std::time::Instant::now();
    while !std::fs::read_to_string(&burns_file).is_ok_and(|t| t.contains('\n')) {
        assert!(start.elapsed() < std::time::Duration::from_secs(120), "the job never burned");
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    modbus.kill().unwrap();
    modbus.wait().unwrap();
    let (code, json, err) = running.join().unwrap();
    assert_eq!(code, 3, "a peripheral fault, not a crash: {err}");
    assert_eq!(json["outcome"], "stopped", "{json}");
    assert_eq!(json["stop"]["kind"], "peripheral", "{json}");
    assert_eq!(json["stop"]["point"], "link", "{json}");
    assert_eq!(json["laser_off"], true, "{json}");
    assert_eq!(json["state"], "Idle", "{json}");
    let reason = json["reason"].as_str().unwrap();
    assert!(reason.contains("link") && reason.contains(&addr), "names the link: {reason}");
    for key in ["completed_line", "lines_acked", "lines_total", "bytes_sent", "journal", "errors", "alarms"] {
        assert!(json.get(key).is_some(), "the full report, not just an error: no {key} in {json}");
    }
    assert!(err.contains(reason), "the report is printed: {err}");
    let journal = json["journal"].as_str().unwrap().to_string();
    let j: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&journal).unwrap()).unwrap();
    assert_eq!(j["reason"], json["reason"], "the journal says why: {j}");
    assert_eq!(j["finished"], false);
    assert_eq!(j["completed_line"], json["completed_line"]);
    let burned = read_burns(&burns_file).len();
    assert!(burned > 0 && burned < job_burns(&job_text).len(), "the stop cut the job short: {burned}");

    // The server back on the same address: the resume completes the job.
    let (mut modbus, again) = start_modbus(&addr);
    assert_eq!(again, addr);
    let (code, json, err) = send(&job, &mock.port, &["--profile", &p, "--resume", &journal]);
    assert_eq!(code, 0, "{err}\n{json}");
    modbus.kill().unwrap();
    modbus.wait().unwrap();
    let (_, burns) = mock.finish();
    assert_burns_match(&job_text, &burns, "modbus server killed + resume");
}
