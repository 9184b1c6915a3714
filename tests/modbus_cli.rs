//! `edgelit peripherals status|on|off` through the real binary, against the Modbus peripheral
//! simulator (mock-device's `modbus_sim`, the library of `mock-modbus`) serving TCP on 127.0.0.1.

use mock_device::modbus_sim::{SimConfig, Simulator, COIL_AIR_ASSIST, COIL_EXHAUST};
use std::net::TcpListener;
use std::path::PathBuf;
use std::process::Command;

/// A valid machine profile with the issue's `[peripherals]` section on `port`.
fn profile_text(name: &str, port: u16) -> String {
    format!(
        r#"name = "{name}"
firmware = "grbl-1.1"
baud = 115200
rx_buffer = 128
planner_blocks = 15
laser_mode = true
s_max = 1000
s_min = 0
work_area_mm = [300, 200]
max_rate_mm_min = [6000, 5000]
accel_mm_s2 = [3000, 3000]
junction_deviation_mm = 0.01
origin = "front-left"
dtr_on_open = false
power_command = "M4"
air_assist = "M8"

[materials.acrylic]
thickness_mm = 3
kerf_mm = 0.2
engrave = {{ power_pct = 15, speed_mm_min = 1800, passes = 1 }}
cut = {{ power_pct = 75, speed_mm_min = 300, passes = 1 }}

[peripherals]
link = "tcp://127.0.0.1:{port}"
unit = 1
exhaust_after_s = 30
timeout_ms = 200
retries = 1

[peripherals.points]
air_assist = {{ kind = "coil", address = 0 }}
exhaust = {{ kind = "coil", address = 1 }}
chiller_temp_c = {{ kind = "input_register", address = 0, scale = 0.1, max = 25.0 }}
water_flow_ok = {{ kind = "discrete_input", address = 0 }}
lid_closed = {{ kind = "discrete_input", address = 1 }}
"#
    )
}

struct Setup {
    sim: Simulator,
    _dir: tempfile::TempDir,
    profile: PathBuf,
}

fn setup(config: SimConfig) -> Setup {
    let sim = Simulator::new(&config);
    let port = sim.serve_loopback().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let profile = dir.path().join("studio.toml");
    std::fs::write(&profile, profile_text("studio", port)).unwrap();
    Setup { sim, _dir: dir, profile }
}

fn edgelit(args: &[&str]) -> (i32, serde_json::Value, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_edgelit")).args(args).output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let json = serde_json::from_str(stdout.trim()).unwrap_or(serde_json::Value::Null);
    (out.status.code().unwrap(), json, String::from_utf8_lossy(&out.stderr).into_owned())
}

#[test]
fn status_json_lists_every_point_and_no_fault() {
    let s = setup(SimConfig::default());
    let p = s.profile.to_str().unwrap();
    let (code, json, stderr) = edgelit(&["peripherals", "status", "--profile", p, "--json"]);
    assert_eq!(code, 0, "{stderr}");
    assert_eq!(
        json,
        serde_json::json!({
            "points": {
                "air_assist": false, "exhaust": false, "chiller_temp_c": 20.0,
                "water_flow_ok": true, "lid_closed": true
            },
            "ok": true,
            "faults": []
        })
    );
    assert!(
        stderr
            .lines()
            .any(|l| l.trim_start().starts_with("chiller_temp_c") && l.ends_with("20       (input register 0)")),
        "{stderr}"
    );
}

#[test]
fn status_reports_an_open_lid_and_exits_3() {
    let s = setup(SimConfig { temp_c: 26.0, ..SimConfig::default() });
    s.sim.set_lid_closed(false);
    let (code, json, stderr) = edgelit(&["peripherals", "status", "--profile", s.profile.to_str().unwrap(), "--json"]);
    assert_eq!(code, 3, "{stderr}");
    assert_eq!(json["ok"], false);
    assert_eq!(json["points"]["lid_closed"], false);
    assert_eq!(
        json["faults"],
        serde_json::json!([
            "chiller_temp_c: 26 is above max 25 (input register 0)",
            "lid_closed: reads false (discrete input 1 must read true for the laser to fire)"
        ])
    );
    assert!(stderr.contains("FAULT lid_closed: reads false"), "{stderr}");
}

#[test]
fn on_and_off_switch_the_relay() {
    let s = setup(SimConfig::default());
    let p = s.profile.to_str().unwrap();
    let (code, json, stderr) = edgelit(&["peripherals", "on", "exhaust", "--profile", p, "--json"]);
    assert_eq!(code, 0, "{stderr}");
    assert_eq!(json, serde_json::json!({"point": "exhaust", "value": true}));
    assert!(s.sim.coil(COIL_EXHAUST));
    assert!(!s.sim.coil(COIL_AIR_ASSIST), "only the named coil");
    let (code, json, _) = edgelit(&["peripherals", "off", "exhaust", "--profile", p, "--json"]);
    assert_eq!(code, 0);
    assert_eq!(json["value"], false);
    assert!(!s.sim.coil(COIL_EXHAUST));
}

#[test]
fn switching_an_input_or_an_unknown_point_is_bad_input() {
    let s = setup(SimConfig::default());
    let p = s.profile.to_str().unwrap();
    let (code, json, stderr) = edgelit(&["peripherals", "on", "lid_closed", "--profile", p, "--json"]);
    assert_eq!(code, 2);
    assert_eq!(json["error"], "\"lid_closed\" is a discrete_input point: only coils can be switched on or off");
    assert!(stderr.contains("only coils can be switched"));
    let (code, json, _) = edgelit(&["peripherals", "off", "laser", "--profile", p, "--json"]);
    assert_eq!(code, 2);
    assert_eq!(
        json["error"],
        "no peripheral point named \"laser\" (points: air_assist, chiller_temp_c, exhaust, lid_closed, water_flow_ok)"
    );
}

#[test]
fn a_profile_without_peripherals_or_a_broken_section_is_exit_2() {
    let (code, json, _) = edgelit(&["peripherals", "status", "--profile", "grbl-1.1-diode", "--json"]);
    assert_eq!(code, 2);
    assert!(json["error"].as_str().unwrap().starts_with("profile grbl-1.1-diode has no [peripherals] section"));

    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("studio.toml");
    std::fs::write(
        &path,
        profile_text("studio", 1502).replace("kind = \"coil\", address = 1", "kind = \"relay\", address = 1"),
    )
    .unwrap();
    let (code, json, _) = edgelit(&["peripherals", "status", "--profile", path.to_str().unwrap(), "--json"]);
    assert_eq!(code, 2);
    let line = profile_text("studio", 1502).lines().position(|l| l.starts_with("exhaust = {")).unwrap() + 1;
    assert_eq!(
        json["error"],
        format!(
            "{}:{line}: peripherals.points.exhaust.kind: \"relay\" is not one of \"coil\", \"discrete_input\", \
             \"input_register\", \"holding_register\"",
            path.display()
        )
    );
}

#[test]
fn nobody_listening_is_a_link_fault() {
    let port = TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("studio.toml");
    std::fs::write(&path, profile_text("studio", port)).unwrap();
    let (code, json, _) = edgelit(&["peripherals", "status", "--profile", path.to_str().unwrap(), "--json"]);
    assert_eq!(code, 3);
    assert_eq!(json["points"]["lid_closed"], serde_json::Value::Null);
    let fault = json["faults"][0].as_str().unwrap();
    assert!(fault.starts_with(&format!("link: tcp://127.0.0.1:{port}: cannot send")), "{fault}");
    let (code, _, stderr) = edgelit(&["peripherals", "on", "exhaust", "--profile", path.to_str().unwrap()]);
    assert_eq!(code, 1, "{stderr}");
    assert!(stderr.contains("exhaust (coil 1): modbus: tcp://127.0.0.1:"), "{stderr}");
}
