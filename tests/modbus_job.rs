//! The Modbus peripherals inside a real job: `edgelit send` (the real binary) streams to
//! `mock-grbl` (the real binary, real time, on a pty) while the peripheral simulator serves Modbus
//! TCP on 127.0.0.1. The lid opens mid-job (once the first burn is logged): the job stops with the laser off and names
//! `lid_closed`, the burn log stops short of the job; the lid closes and `--resume` completes it,
//! with every segment of the job burned and nothing else. A warm chiller refuses the job before a
//! single motion line.

mod stream_support;

use mock_device::modbus_sim::{SimConfig, Simulator, COIL_AIR_ASSIST, COIL_EXHAUST};
use std::path::{Path, PathBuf};
use stream_support::*;

fn serve(sim_config: SimConfig) -> (Simulator, u16) {
    let sim = Simulator::new(&sim_config);
    let port = sim.serve_loopback().unwrap();
    (sim, port)
}

/// The default machine profile plus the issue's `[peripherals]` section pointed at `port`, saved
/// under its own name in `dir`.
fn profile_with_peripherals(dir: &Path, port: u16) -> PathBuf {
    let base = edgelit::profile::Profile::load(edgelit::profile::DEFAULT_PROFILE, None).unwrap();
    let text = edgelit::profile::sources::resolve(&base.name, None).unwrap().text;
    let section = format!(
        "\n[peripherals]\nlink = \"tcp://127.0.0.1:{port}\"\nunit = 1\nexhaust_after_s = 0.2\n\n\
         [peripherals.points]\nair_assist = {{ kind = \"coil\", address = 0 }}\nexhaust = {{ kind = \"coil\", address = 1 }}\n\
         chiller_temp_c = {{ kind = \"input_register\", address = 0, scale = 0.1, max = 25.0 }}\n\
         water_flow_ok = {{ kind = \"discrete_input\", address = 0 }}\nlid_closed = {{ kind = \"discrete_input\", address = 1 }}\n"
    );
    let path = dir.join(format!("{}.toml", base.name));
    std::fs::write(&path, text + &section).unwrap();
    path
}

#[test]
fn lid_opening_mid_job_stops_it_and_resume_completes_it() {
    let (sim, port) = serve(SimConfig::default());
    let mock = MockProc::start_at("realtime", &[]);
    let profile = profile_with_peripherals(mock.dir.path(), port);
    let job_text = segment_job(150, 3000.0); // about 3 s of motion
    let job = mock.path("job.gcode");
    std::fs::write(&job, &job_text).unwrap();
    let p = profile.to_str().unwrap();
    // The lid opens once the laser has burned (an event, not a time: a loaded host may take
    // seconds to start the job).
    let running = {
        let (job, port, p) = (job.clone(), mock.port.clone(), p.to_string());
        std::thread::spawn(move || send(&job, &port, &["--profile", &p]))
    };
    let burns_file = mock.path("burns.jsonl");
    let start = std::time::Instant::now();
    while !std::fs::read_to_string(&burns_file).is_ok_and(|t| t.contains('\n')) {
        assert!(start.elapsed() < std::time::Duration::from_secs(120), "the job never burned");
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    sim.set_lid_closed(false);
    let (code, json, err) = running.join().unwrap();
    assert_eq!(code, 3, "{err}");
    let reason = json["reason"].as_str().unwrap_or_default();
    assert!(reason.contains("lid_closed"), "the failed point is named: {reason}");
    assert_eq!(json["laser_off"], true);
    assert!(!sim.coil(COIL_AIR_ASSIST), "air assist off after the job");
    let burned_so_far = read_burns(&mock.path("burns.jsonl")).len();
    let in_job = job_burns(&job_text).len();
    assert!(burned_so_far > 0 && burned_so_far < in_job, "burn log stops: {burned_so_far} of {in_job}");

    sim.set_lid_closed(true);
    let journal = json["journal"].as_str().unwrap().to_string();
    let (code, json, err) = send(&job, &mock.port, &["--profile", p, "--resume", &journal]);
    assert_eq!(code, 0, "{err}\n{json}");
    assert!(!sim.coil(COIL_EXHAUST), "the exhaust ran on, then went off");
    let (_, burns) = mock.finish();
    assert_burns_match(&job_text, &burns, "lid fault + resume");
}

#[test]
fn a_warm_chiller_refuses_the_job_before_any_motion() {
    let (sim, port) = serve(SimConfig::default());
    sim.set_temp_c(27.5);
    let mock = MockProc::start(&[]);
    let profile = profile_with_peripherals(mock.dir.path(), port);
    let job = mock.path("job.gcode");
    std::fs::write(&job, segment_job(20, 3000.0)).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_edgelit"))
        .args(["send", job.to_str().unwrap(), "--port", &mock.port, "--profile", profile.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(3));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("chiller_temp_c") && err.contains("27.5"), "{err}");
    let (summary, burns) = mock.finish();
    assert!(burns.is_empty());
    assert_eq!(summary["lines"], 0, "not a single line reached the controller");
}
