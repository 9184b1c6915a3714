//! The library's one job runner (`device::job::run_job`) as a front end uses it, against the
//! in-process mock: the profile's interlocks cannot be skipped (an open lid refuses the job with
//! zero lines sent), events on a channel from which the report is the fold, a journal that
//! becomes unwritable mid-job stops the job first, and the typed stop of a peripheral fault.

mod stream_support;

use crossbeam_channel::unbounded;
use edgelit::device::job::{run_job, JobEvent, JobOutcome, Phase, Refusal, RunOptions, RunReport, Stop};
use edgelit::device::link::Link;
use edgelit::profile::Profile;
use mock_device::modbus_sim::{SimConfig, SimFault, Simulator};
use mock_device::{GrblConfig, Mock, MockHandle, SessionConfig, Settings, Speed};
use std::path::Path;
use std::time::Duration;
use stream_support::*;

/// The K40 mock in-process at `speed`.
fn spawn(speed: Speed) -> MockHandle {
    let grbl = GrblConfig { settings: Settings::k40(), rx_buffer: 128, faults: vec![] };
    Mock::spawn(SessionConfig { grbl, speed, ..SessionConfig::default() }).unwrap()
}

/// A link on the mock's current connection that leaves the mock running.
fn link(mock: &MockHandle) -> Link {
    let (mut reader, writer) = (mock.stream(), mock.stream());
    reader.set_read_timeout(Duration::from_millis(20));
    Link::from_parts(Box::new(reader), Box::new(writer), "mock")
}

fn opts() -> RunOptions {
    RunOptions { welcome_timeout: Duration::from_millis(500), ..RunOptions::default() }
}

/// The default profile with a `[peripherals]` section on the simulator at `port`.
fn profile_with_peripherals(dir: &Path, port: u16) -> Profile {
    let base = Profile::load(edgelit::profile::DEFAULT_PROFILE, None).unwrap();
    let text = edgelit::profile::sources::resolve(&base.name, None).unwrap().text;
    let section = format!(
        "\n[peripherals]\nlink = \"tcp://127.0.0.1:{port}\"\nunit = 1\nexhaust_after_s = 0\n\n\
         [peripherals.points]\nair_assist = {{ kind = \"coil\", address = 0 }}\n\
         water_flow_ok = {{ kind = \"discrete_input\", address = 0 }}\nlid_closed = {{ kind = \"discrete_input\", address = 1 }}\n"
    );
    let path = dir.join(format!("{}.toml", base.name));
    std::fs::write(&path, text + &section).unwrap();
    Profile::load(path.to_str().unwrap(), None).unwrap()
}

#[test]
fn a_library_caller_cannot_stream_past_an_open_lid_and_nothing_reaches_the_controller() {
    let sim = Simulator::new(&SimConfig::default());
    sim.set_lid_closed(false);
    let port = sim.serve_loopback().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let profile = profile_with_peripherals(dir.path(), port);
    let mock = spawn(Speed::Max);
    let r = run_job(&segment_job(40, 3000.0), &profile, link(&mock), &opts()).unwrap();
    assert_eq!(r.outcome, JobOutcome::Refused, "{:?}", r.reason);
    match &r.refusal {
        Some(Refusal::Interlock { point, .. }) => assert_eq!(point, "lid_closed"),
        other => panic!("not an interlock refusal: {other:?}"),
    }
    assert!(r.reason.as_deref().unwrap().contains("lid_closed"), "{:?}", r.reason);
    assert_eq!(r.lines_sent, 0);
    let report = mock.stop().unwrap();
    assert_eq!(report.summary.lines, 0, "not even $$ reached the controller");
    assert!(report.burns.is_empty());
}

#[test]
fn a_lid_opening_mid_job_is_a_typed_peripheral_stop_with_the_laser_off() {
    let sim = Simulator::new(&SimConfig { faults: vec![SimFault::LidOpenAfter(0.6)], ..SimConfig::default() });
    let port = sim.serve_loopback().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let profile = profile_with_peripherals(dir.path(), port);
    let mock = spawn(Speed::Factor(1.0));
    let text = segment_job(400, 3000.0); // 8 s of motion: the lid opens long before the end
    let r = run_job(&text, &profile, link(&mock), &opts()).unwrap();
    assert_eq!(r.outcome, JobOutcome::Stopped, "{:?}", r.reason);
    assert!(matches!(&r.stop, Some(Stop::Peripheral { point, .. }) if point == "lid_closed"), "{:?}", r.stop);
    assert!(r.laser_off);
    let report = mock.stop().unwrap();
    assert!(report.burns.len() < job_burns(&text).len(), "the burn log stops short");
}

#[test]
fn events_on_the_channel_are_what_the_report_is_built_from() {
    let mock = spawn(Speed::Max);
    let text = segment_job(120, 3000.0);
    let (tx, rx) = unbounded();
    let r = run_job(
        &text,
        &Profile::load("grbl-1.1-co2-40w", None).unwrap(),
        link(&mock),
        &RunOptions { events: Some(tx), ..opts() },
    )
    .unwrap();
    assert_eq!(r.outcome, JobOutcome::Completed, "{:?}", r.reason);
    let events: Vec<JobEvent> = rx.try_iter().collect();
    assert_eq!(events.first(), Some(&JobEvent::Phase { phase: Phase::Streaming }));
    let acked: Vec<usize> = events
        .iter()
        .filter_map(|e| match e {
            JobEvent::LineAcked { line, .. } => Some(*line),
            _ => None,
        })
        .collect();
    let numbers: Vec<usize> = edgelit::device::grbl::prepare_lines(&text).unwrap().iter().map(|l| l.number).collect();
    assert_eq!(acked, numbers, "every line acknowledged once, in order, with its file line number");
    assert!(events.iter().any(|e| matches!(e, JobEvent::Machine { .. })), "status reports");
    match events.last() {
        Some(JobEvent::Finished(end)) => {
            assert_eq!(end.outcome, JobOutcome::Completed);
            assert_eq!(end.counts.lines_acked, r.lines_acked);
            assert_eq!(end.counts.bytes_sent, r.bytes_sent);
            assert_eq!(end.completed_line, r.completed_line);
        }
        other => panic!("the last event is the end: {other:?}"),
    }
    // The report is the fold of the same events (plus what pre-flight found).
    let mut folded: RunReport = r.clone();
    folded.errors.clear();
    folded.alarms.clear();
    folded.warnings.clear();
    for e in &events {
        folded.apply(e);
    }
    assert_eq!(folded.lines_acked, r.lines_acked);
    assert_eq!(folded.outcome, r.outcome);
    assert_eq!(folded.position, r.position);
    mock.stop().unwrap();
}

#[test]
fn a_journal_that_becomes_unwritable_stops_the_job_first_then_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let sub = dir.path().join("journals");
    std::fs::create_dir(&sub).unwrap();
    let journal = sub.join("job.journal.json");
    let mock = spawn(Speed::Factor(2.0));
    let text = segment_job(400, 3000.0);
    let (tx, rx) = unbounded();
    let o = RunOptions { journal: Some(journal.clone()), job_label: "job".into(), events: Some(tx), ..opts() };
    let profile = Profile::load("grbl-1.1-co2-40w", None).unwrap();
    let l = link(&mock);
    let job = std::thread::spawn(move || run_job(&text, &profile, l, &o).unwrap());
    // The first journal point is on disk: now take the folder away.
    for e in rx.iter() {
        if matches!(e, JobEvent::Journal(_)) && journal.exists() {
            std::fs::remove_dir_all(&sub).unwrap();
            break;
        }
    }
    let r = job.join().unwrap();
    assert_eq!(r.outcome, JobOutcome::Stopped, "{:?}", r.reason);
    assert!(matches!(&r.stop, Some(Stop::Journal { .. })), "{:?}", r.stop);
    assert!(r.reason.as_deref().unwrap().contains("could not be written"), "{:?}", r.reason);
    assert!(r.laser_off, "stopped with the laser off before reporting");
    assert_eq!(r.state, "Idle");
    let report = mock.stop().unwrap();
    assert!(report.burns.len() < job_burns(&segment_job(400, 3000.0)).len());
}

/// A TCP relay to `target` that can be cut: the Modbus server "dies" when `cut` is called.
struct Relay {
    port: u16,
    streams: std::sync::Arc<std::sync::Mutex<Vec<std::net::TcpStream>>>,
}

impl Relay {
    fn start(target: u16) -> Relay {
        let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        let port = listener.local_addr().unwrap().port();
        let streams = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
        let keep = streams.clone();
        std::thread::spawn(move || {
            for client in listener.incoming() {
                let Ok(client) = client else { return };
                let server = std::net::TcpStream::connect(("127.0.0.1", target)).unwrap();
                keep.lock().unwrap().extend([client.try_clone().unwrap(), server.try_clone().unwrap()]);
                for (mut from, mut to) in [(client.try_clone().unwrap(), server.try_clone().unwrap()), (server, client)]
                {
                    std::thread::spawn(move || {
                        let _ = std::io::copy(&mut from, &mut to);
                        let _ = to.shutdown(std::net::Shutdown::Both);
                    });
                }
            }
        });
        Relay { port, streams }
    }

    fn cut(&self) {
        for s in self.streams.lock().unwrap().iter() {
            let _ = s.shutdown(std::net::Shutdown::Both);
        }
    }
}

#[test]
fn the_peripherals_link_lost_mid_job_stops_it_naming_the_link_with_the_full_report() {
    let sim = Simulator::new(&SimConfig::default());
    let relay = Relay::start(sim.serve_loopback().unwrap());
    let dir = tempfile::tempdir().unwrap();
    let profile = profile_with_peripherals(dir.path(), relay.port);
    let journal = dir.path().join("job.journal.json");
    let mock = spawn(Speed::Factor(1.0));
    let text = segment_job(400, 3000.0);
    let (tx, rx) = unbounded();
    let o = RunOptions { journal: Some(journal.clone()), job_label: "job".into(), events: Some(tx), ..opts() };
    let l = link(&mock);
    let job_text = text.clone();
    let job = std::thread::spawn(move || run_job(&job_text, &profile, l, &o));
    for e in rx.iter() {
        if matches!(e, JobEvent::LineAcked { line, .. } if line > 30) {
            relay.cut();
            break;
        }
    }
    let r = job.join().unwrap().expect("a report, not an error");
    assert_eq!(r.outcome, JobOutcome::Stopped, "{:?}", r.reason);
    assert!(matches!(&r.stop, Some(Stop::Peripheral { point, .. }) if point == "link"), "{:?}", r.stop);
    assert!(r.laser_off);
    assert_eq!(r.state, "Idle");
    let j = edgelit::device::job::Journal::load(&journal).unwrap();
    assert_eq!(j.reason, r.reason, "the journal says why");
    assert!(j.reason.as_deref().unwrap().contains("link"), "{:?}", j.reason);
    assert!(!j.finished);
    mock.stop().unwrap();
}

/// A writer that corrupts one line on its way to the controller, as line noise that drops one
/// `.` does (issue [safety] item 4: `G1 X14.304` arrives as `G1 X14304`).
struct DropDot {
    inner: Box<dyn std::io::Write + Send>,
    line: &'static [u8],
    done: bool,
}

impl std::io::Write for DropDot {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        if !self.done {
            if let Some(at) = buf.windows(self.line.len()).position(|w| w == self.line) {
                self.done = true;
                let dot = at + self.line.iter().position(|&b| b == b'.').unwrap();
                self.inner.write_all(&buf[..dot])?;
                self.inner.write_all(&buf[dot + 1..])?;
                return Ok(buf.len());
            }
        }
        self.inner.write_all(buf)?;
        Ok(buf.len())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}

#[test]
fn the_position_watch_stops_a_burn_far_outside_the_job_at_the_first_report_and_resume_redoes_it() {
    let mut text = String::from("G21 G90\nM4 S0\nG0 X10.000 Y10.000\n");
    for row in 0..3 {
        let y = 10.0 + row as f64;
        for i in 0..30 {
            let x = if row % 2 == 0 { 10.0 + i as f64 } else { 40.0 - i as f64 };
            let x = if x == 14.0 { 14.304 } else { x };
            let f = if row == 0 && i == 0 { " S300 F1200" } else { "" };
            text.push_str(&format!("G1 X{x:.3} Y{y:.3}{f}\n"));
        }
    }
    text.push_str("M5 S0\n");
    let profile = Profile::load("grbl-1.1-co2-40w", None).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let journal = dir.path().join("job.journal.json");
    let mock = spawn(Speed::Factor(1.0));
    let mut reader = mock.stream();
    reader.set_read_timeout(Duration::from_millis(20));
    let writer = DropDot { inner: Box::new(mock.stream()), line: b"G1X14.304Y10.000\n", done: false };
    let corrupting = Link::from_parts(Box::new(reader), Box::new(writer), "mock with line noise");
    let (tx, rx) = unbounded();
    let o = RunOptions { journal: Some(journal.clone()), job_label: "job".into(), events: Some(tx), ..opts() };
    let r = run_job(&text, &profile, corrupting, &o).unwrap();
    assert_eq!(r.outcome, JobOutcome::Stopped, "{:?}", r.reason);
    match &r.stop {
        Some(Stop::Position { line, position, why, .. }) => {
            // Line 8 ends at X14.304: the machine is past it on the stray line. Which rule fires
            // first depends on how far the stream had got: burning away from every burn move
            // of the lines that can be running, or at the latest leaving the job's bounds.
            assert!(position[0] > 15.0, "the stray position is named: {position:?}");
            assert!(why.contains("outside the job's bounds") || why.contains("burning"), "{why}");
            assert!(*line >= 8, "the line last acknowledged is named: {line}");
        }
        other => panic!("not a position stop: {other:?}"),
    }
    assert!(r.laser_off);
    // Within two status reports of the stray position: count the reports beyond the bounds.
    let beyond = rx
        .try_iter()
        .filter(|e| matches!(e, JobEvent::Machine { position: Some(p), state, .. } if p[0] > 41.0 && state == "Run"))
        .count();
    assert!(beyond <= 2, "{beyond} status reports of a running machine beyond the job");
    let j = edgelit::device::job::Journal::load(&journal).unwrap();
    let suspect = j.suspect_from.expect("the journal marks the suspect lines");
    assert!(suspect <= 8, "the damaged line 8 is among the suspect ones: from {suspect}");
    // Resume over a clean link: every segment of the job burned, the stray line the only extra.
    let r2 = run_job(&text, &profile, link(&mock), &RunOptions { resume: Some(j), journal: Some(journal), ..opts() })
        .unwrap();
    assert_eq!(r2.outcome, JobOutcome::Completed, "{:?}", r2.reason);
    let report = mock.stop().unwrap();
    let burns: Vec<Burn> =
        report.burns.iter().map(|b| Burn { from: [b.from[0], b.from[1]], to: [b.to[0], b.to[1]] }).collect();
    let job = job_burns(&text);
    assert!(job_segments_missing(&job, &burns).is_empty(), "every segment of the job burned");
    let extra = burns_not_in_job(&job, &burns);
    assert!(extra.len() <= 2, "only the stray burn (possibly split by the hold): {extra:?}");
}
