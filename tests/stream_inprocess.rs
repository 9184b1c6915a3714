//! The driver (`device::job::run_job`) against the in-process mock: pre-flight refusals, check
//! mode, errors mid-job, operator pause/stop/resume, EEPROM lines, and the time estimate.

mod stream_support;

use crossbeam_channel::unbounded;
use edgelit::device::job::{run_job, Control, JobEvent, JobOutcome, Journal, RunOptions, RunReport};
use edgelit::device::link::Link;
use edgelit::profile::Profile;
use mock_device::{BurnRecord, GrblConfig, Mock, MockHandle, SessionConfig, Settings, Speed};
use std::time::Duration;
use stream_support::*;

fn profile() -> Profile {
    Profile::load("grbl-1.1-co2-40w", None).unwrap()
}

fn spawn(settings: Settings, rx_buffer: usize, speed: Speed) -> MockHandle {
    Mock::spawn(SessionConfig {
        grbl: GrblConfig { settings, rx_buffer, faults: vec![] },
        speed,
        ..SessionConfig::default()
    })
    .unwrap()
}

/// A link on the mock's current connection that leaves the mock running.
fn link(mock: &MockHandle) -> Link {
    let mut r = mock.stream();
    r.set_read_timeout(Duration::from_millis(20));
    Link::from_parts(Box::new(r), Box::new(mock.stream()), "mock")
}

fn opts() -> RunOptions {
    RunOptions { welcome_timeout: Duration::from_millis(500), ..RunOptions::default() }
}

fn burns(r: &[BurnRecord]) -> Vec<Burn> {
    r.iter().map(|b| Burn { from: [b.from[0], b.from[1]], to: [b.to[0], b.to[1]] }).collect()
}

fn run(mock: &MockHandle, text: &str, o: &RunOptions) -> RunReport {
    run_job(text, &profile(), link(mock), o).unwrap()
}

#[test]
fn estimate_matches_the_mock_motion_time_within_3_percent() {
    let (text, est) = lamp_job(16, 1.0);
    let mock = spawn(Settings::k40(), 128, Speed::Max);
    let r = run(&mock, &text, &opts());
    assert_eq!(r.outcome, JobOutcome::Completed, "{:?}", r.reason);
    let report = mock.stop().unwrap();
    let motion = report.summary.motion_seconds;
    let rel = (est - motion).abs() / motion;
    eprintln!("est_seconds {est:.4} vs mock motion_seconds {motion:.4}: {:.3} %", rel * 100.0);
    assert!(rel <= 0.03, "est_seconds {est} vs motion_seconds {motion} ({:.2} %)", rel * 100.0);
    assert!((r.est_seconds - est).abs() / est < 0.03, "the driver's own estimate {} agrees", r.est_seconds);
    assert_burns_match(&text, &burns(&report.burns), "in-process");
}

#[test]
fn refuses_alarm_lock_at_startup_and_says_how_to_unlock() {
    let mut s = Settings::k40();
    s.set_raw(22, 1.0).unwrap();
    let mock = spawn(s, 128, Speed::Max);
    let r = run(&mock, &segment_job(20, 3000.0), &opts());
    assert_eq!(r.outcome, JobOutcome::Refused);
    let why = r.reason.unwrap();
    assert!(why.contains("Alarm") && why.contains("$H") && why.contains("$X"), "pitfall 7: {why}");
    assert_eq!(r.lines_sent, 0);
    assert!(mock.stop().unwrap().burns.is_empty());
}

#[test]
fn refuses_laser_mode_off_travel_overflow_and_a_small_rx_buffer() {
    let mut s = Settings::k40();
    s.set_raw(32, 0.0).unwrap();
    let mock = spawn(s, 128, Speed::Max);
    let r = run(&mock, &segment_job(20, 3000.0), &opts());
    assert_eq!(r.outcome, JobOutcome::Refused);
    assert!(r.reason.as_deref().unwrap().starts_with("$32=0"), "{:?}", r.reason);
    assert!(
        r.reason.as_deref().unwrap().contains("would burn along every rapid move"),
        "the danger, plainly: {:?}",
        r.reason
    );

    let mock = spawn(Settings::k40(), 128, Speed::Max);
    let r = run(&mock, "G21 G90\nM4 S0\nG1 X350 Y10 S100 F1000\nM5\n", &opts());
    assert_eq!(r.outcome, JobOutcome::Refused);
    assert!(r.reason.as_deref().unwrap().contains("beyond $130=300"), "{:?}", r.reason);
    assert!(mock.stop().unwrap().burns.is_empty());

    let mock = spawn(Settings::k40(), 64, Speed::Max);
    let r = run(&mock, &segment_job(20, 3000.0), &opts());
    assert_eq!(r.outcome, JobOutcome::Refused);
    assert!(r.reason.as_deref().unwrap().contains("RX buffer is 64 bytes"), "{:?}", r.reason);
}

#[test]
fn check_mode_refuses_a_bad_job_without_burning_and_leaves_the_machine_usable() {
    let mock = spawn(Settings::k40(), 128, Speed::Max);
    let bad = "G21 G90\nM4 S0\nG1 X10 Y10 S100 F1000\nG5 X3\nG1 X20 Y10\nM5\n";
    let r = run(&mock, bad, &RunOptions { check: true, ..opts() });
    assert_eq!(r.outcome, JobOutcome::Refused);
    let why = r.reason.unwrap();
    assert!(why.contains("line 4: G5 X3 -> error:20"), "pitfall 3: {why}");
    // Check mode off reset the controller; the same session then runs a good job (pitfall 3:
    // errors in check mode do not wedge the sender or the machine).
    let good = segment_job(30, 3000.0);
    let r = run(&mock, &good, &RunOptions { check: true, ..opts() });
    assert_eq!(r.outcome, JobOutcome::Completed, "{:?}", r.reason);
    let report = mock.stop().unwrap();
    assert_burns_match(&good, &burns(&report.burns), "after check mode");
}

#[test]
fn error_mid_job_stops_with_line_text_and_meaning_and_the_laser_off() {
    let mock = spawn(Settings::k40(), 128, Speed::Factor(5.0));
    let mut text = segment_job(60, 3000.0);
    text = text.replacen("G1 X20.000 Y10.000\n", "G1 X20.000 Y10.000\nG1 X1e-3\n", 1);
    // Pitfall 11: exponent notation is refused before anything is sent, naming the line.
    let e = run_job(&text, &profile(), link(&mock), &opts()).unwrap_err();
    assert_eq!(e.exit_code(), 2);
    assert!(e.message.contains("line 14") && e.message.contains("exponent"), "{e}");
    let text = segment_job(60, 3000.0).replacen("G1 X20.000 Y10.000\n", "G1 X20.000 Y10.000\nM7\n", 1);
    let line = text.lines().position(|l| l == "M7").unwrap() + 1;
    let r = run(&mock, &text, &opts());
    assert_eq!(r.outcome, JobOutcome::Stopped);
    assert_eq!(r.errors.len(), 1);
    assert_eq!((r.errors[0].line, r.errors[0].text.as_str(), r.errors[0].code), (line, "M7", 20));
    assert!(r.errors[0].meaning.contains("unsupported"));
    assert!(r.reason.as_deref().unwrap().contains(&format!("line {line}: M7 -> error:20")));
    assert!(r.laser_off);
    assert!(r.alarms.is_empty(), "feed hold then reset: no ALARM:3");
    assert_eq!(r.state, "Idle");
}

#[test]
fn eeprom_line_mid_job_is_sent_alone_after_the_machine_idles() {
    let mock = spawn(Settings::k40(), 128, Speed::Max);
    let text = segment_job(40, 3000.0).replacen("G1 X20.000 Y10.000\n", "G1 X20.000 Y10.000\n$32=1\n", 1);
    let r = run(&mock, &text, &opts());
    assert_eq!(r.outcome, JobOutcome::Completed, "pitfall 8: {:?} {:?}", r.reason, r.errors);
    assert!(r.errors.is_empty(), "no error:8");
}

/// Waits on the job's events until `want` says so (the job runs in its own driver loop: the
/// operator reacts to what it reports, not to the wall clock).
fn wait_for(events: &crossbeam_channel::Receiver<JobEvent>, want: impl Fn(&JobEvent) -> bool) {
    for e in events.iter() {
        if want(&e) {
            return;
        }
    }
    panic!("the job ended before the awaited event");
}

fn acked_past(n: usize) -> impl Fn(&JobEvent) -> bool {
    move |e| matches!(e, JobEvent::LineAcked { line, .. } if *line > n)
}

fn machine_in(state: &'static str) -> impl Fn(&JobEvent) -> bool {
    move |e| matches!(e, JobEvent::Machine { state: s, .. } if s == state)
}

#[test]
fn operator_pause_resume_stop_and_resume_from_the_journal() {
    let dir = tempfile::tempdir().unwrap();
    let journal = dir.path().join("job.journal.json");
    let text = segment_job(300, 3000.0);
    let mock = spawn(Settings::k40(), 128, Speed::Factor(4.0));
    let (tx, rx) = unbounded();
    let (etx, erx) = unbounded();
    let o = RunOptions {
        journal: Some(journal.clone()),
        job_label: "job".into(),
        control: Some(rx),
        events: Some(etx),
        ..opts()
    };
    let sender = std::thread::spawn(move || {
        wait_for(&erx, acked_past(20));
        tx.send(Control::Pause).unwrap();
        wait_for(&erx, machine_in("Hold:0"));
        tx.send(Control::Resume).unwrap();
        wait_for(&erx, machine_in("Run"));
        wait_for(&erx, acked_past(60));
        tx.send(Control::Stop).unwrap();
    });
    let r = run(&mock, &text, &o);
    sender.join().unwrap();
    assert_eq!(r.outcome, JobOutcome::Stopped, "{:?}", r.reason);
    assert_eq!(r.reason.as_deref(), Some("stopped by the operator"));
    assert!(r.laser_off);
    assert!(r.alarms.is_empty(), "pitfall 10: reset from Hold:0 keeps the position, no ALARM:3");
    assert_eq!(r.state, "Idle");
    let j = Journal::load(&journal).unwrap();
    assert!(!j.finished);
    assert!(j.completed_line > 3 && j.completed_line < text.lines().count(), "{j:?}");
    assert!(j.acked_line >= j.completed_line);
    let o2 = RunOptions { journal: Some(journal.clone()), job_label: "job".into(), resume: Some(j), ..opts() };
    let r2 = run(&mock, &text, &o2);
    assert_eq!(r2.outcome, JobOutcome::Completed, "{:?}", r2.reason);
    assert!(Journal::load(&journal).unwrap().finished);
    let report = mock.stop().unwrap();
    assert_burns_match(&text, &burns(&report.burns), "stop + resume");
}

#[test]
fn immediate_reset_is_reported() {
    let text = segment_job(300, 3000.0);
    let mock = spawn(Settings::k40(), 128, Speed::Factor(4.0));
    let (tx, rx) = unbounded();
    let (etx, erx) = unbounded();
    let o = RunOptions { control: Some(rx), events: Some(etx), ..opts() };
    let t = std::thread::spawn(move || {
        wait_for(&erx, acked_past(40));
        wait_for(&erx, machine_in("Run"));
        tx.send(Control::Reset).unwrap();
    });
    let r = run(&mock, &text, &o);
    t.join().unwrap();
    assert_eq!(r.outcome, JobOutcome::Stopped);
    assert!(r.reason.as_deref().unwrap().contains("immediate reset"), "{:?}", r.reason);
    assert_eq!(r.alarms.first().map(|a| a.code), Some(3), "a reset while moving is ALARM:3");
    assert!(r.laser_off);
}
