//! A panic in any thread of a process that is running a job still stops the machine: the job
//! runner's panic hook sends feed hold, soft reset (0x18) and `M5` to the controller (issue
//! [safety]). Its own test binary: the hook acts on every job of the process.

mod stream_support;

use crossbeam_channel::unbounded;
use edgelit::device::job::{run_job, JobEvent, JobOutcome, RunOptions, Stop};
use edgelit::device::link::Link;
use edgelit::profile::Profile;
use mock_device::{GrblConfig, Mock, SessionConfig, Settings, Speed};
use std::time::Duration;
use stream_support::*;

#[test]
fn a_panic_in_another_thread_resets_the_controller_and_switches_the_laser_off() {
    let mock = Mock::spawn(SessionConfig {
        grbl: GrblConfig { settings: Settings::k40(), rx_buffer: 128, faults: vec![] },
        speed: Speed::Factor(2.0),
        ..SessionConfig::default()
    })
    .unwrap();
    let mut r = mock.stream();
    r.set_read_timeout(Duration::from_millis(20));
    let link = Link::from_parts(Box::new(r), Box::new(mock.stream()), "mock");
    let text = segment_job(400, 3000.0); // 4 s at twice real time
    let (tx, rx) = unbounded();
    let opts = RunOptions { welcome_timeout: Duration::from_millis(500), events: Some(tx), ..RunOptions::default() };
    let profile = Profile::load("grbl-1.1-co2-40w", None).unwrap();
    let job_text = text.clone();
    let job = std::thread::spawn(move || run_job(&job_text, &profile, link, &opts).unwrap());
    for e in rx.iter() {
        if matches!(e, JobEvent::LineAcked { line, .. } if line > 40) {
            break;
        }
    }
    let bug = std::thread::spawn(|| panic!("a bug in some other thread"));
    assert!(bug.join().is_err());
    let r = job.join().unwrap();
    // The hook's `!` and 0x18 reach a moving machine: GRBL answers ALARM:3 (reset while in
    // motion) before its banner; a machine that had already stopped prints only the banner.
    assert!(
        matches!(r.stop, Some(Stop::Alarm { code: 3, .. }) | Some(Stop::ControllerReset)),
        "the controller was reset under the job: {:?} ({:?})",
        r.stop,
        r.outcome
    );
    assert_ne!(r.outcome, JobOutcome::Completed);
    assert!(r.laser_off, "M5 after the banner");
    let report = mock.stop().unwrap();
    assert!(report.burns.len() < job_burns(&text).len(), "the burn stops short: {}", report.burns.len());
}
