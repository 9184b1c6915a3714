//! Tests of the job runner's pure parts: the modal model, the resume plan, and the supervisor
//! under a fake clock, byte-exact (every byte it asks the driver to write, in order).

use super::events::{JobEnd, JobEvent, JobOutcome, Phase, Stop};
use super::journal::{job_hash, resume_plan, Journal};
use super::model::ModalState;
use super::supervisor::{Control, Supervisor, SupervisorConfig};
use super::watch::{watch_path, PositionWatch};
use crate::device::grbl::streamer::{prepare_lines, StreamConfig};
use crate::device::modbus::{Fault, PointValue};
use crate::gcode::bounds::MachineStart;
use std::time::Duration;

#[test]
fn every_refusal_serialises_with_its_kind_and_message() {
    // A tagged newtype variant holding a string cannot be written by serde: `send` panicked on
    // every controller or settings refusal (`mock-grbl --fault alarm-after:1`).
    use super::events::Refusal;
    let message = "$I answered ALARM:1".to_string();
    for (r, kind) in [
        (Refusal::Controller { message: message.clone() }, "controller"),
        (Refusal::Settings { message: message.clone() }, "settings"),
        (Refusal::CheckMode { message: message.clone() }, "check_mode"),
    ] {
        let v = serde_json::to_value(&r).unwrap();
        assert_eq!(v, serde_json::json!({ "kind": kind, "message": message }));
        assert_eq!(r.to_string(), message);
    }
    let r = Refusal::ResumePosition { machine: [0.0; 3], journal: [1.0, 2.0, 0.0] };
    assert_eq!(serde_json::to_value(&r).unwrap()["kind"], "resume_position");
}

#[test]
fn modal_state_follows_and_restores() {
    let lines = prepare_lines("G21 G90\nM4 S0\nG0 X10 Y10\nG1 X20 S150 F1800\nM8\nG91\nG1 X5\n").unwrap();
    let mut st = ModalState::default();
    for l in &lines {
        st.apply(&l.send).unwrap();
    }
    assert_eq!(st.position, [25.0, 10.0, 0.0]);
    assert!(st.relative);
    assert_eq!(st.spindle, "M4");
    assert_eq!(st.s, 150.0);
    assert_eq!(st.feed, Some(1800.0));
    assert_eq!(st.restore_lines(), ["M5S0", "G21G90", "G0X25.000Y10.000Z0.000", "G91", "M8", "M4S150", "G1F1800.000"]);
    assert!(ModalState::default().apply("G92X0").is_err());
}

#[test]
fn resume_plan_starts_after_the_completed_line() {
    let text = "G21 G90\nM4 S0\nG0 X10 Y10\nG1 X20 Y10 S150 F1800\nG1 X20 Y20\nM5\n";
    let all = prepare_lines(text).unwrap();
    let j = Journal {
        job: "j".into(),
        job_hash: job_hash(text),
        job_lines: all.len(),
        completed_line: 4,
        acked_line: 5,
        sent_line: 5,
        position: None,
        state: "Idle".into(),
        finished: false,
        reason: None,
        job_bytes: text.len(),
        suspect_from: None,
    };
    let plan = resume_plan(&all, text, &j).unwrap();
    let sends: Vec<&str> = plan.iter().map(|l| l.send.as_str()).collect();
    assert_eq!(sends, ["M5S0", "G21G90", "G0X20.000Y10.000Z0.000", "M4S150", "G1F1800.000", "G1X20Y20", "M5"]);
    // Another job's journal, a line beyond the end, another line count: input errors (exit 2).
    let e = resume_plan(&all, "other", &j).unwrap_err();
    assert_eq!(e.exit_code(), 2);
    assert!(e.message.contains("another job"), "{e}");
    let beyond = Journal { completed_line: 7, acked_line: 7, ..j.clone() };
    let e = resume_plan(&all, text, &beyond).unwrap_err();
    assert!(e.exit_code() == 2 && e.message.contains("beyond the job's last line 6"), "{e}");
    let counted = Journal { job_lines: 5, ..j.clone() };
    assert_eq!(resume_plan(&all, text, &counted).unwrap_err().exit_code(), 2);
    // Suspect lines (the position watch): the resume redoes them although they were completed.
    let suspect = Journal { suspect_from: Some(4), ..j };
    let plan = resume_plan(&all, text, &suspect).unwrap();
    let sends: Vec<&str> = plan.iter().map(|l| l.send.as_str()).collect();
    assert_eq!(sends, ["M5S0", "G21G90", "G0X10.000Y10.000Z0.000", "M4S0", "G1X20Y10S150F1800", "G1X20Y20", "M5"]);
}

// ------------------------------------------------------------------------------------------------
// The supervisor under a fake clock.

const BANNER: &[u8] = b"\r\nGrbl 1.1h ['$' for help]\r\n";

fn ms(n: u64) -> Duration {
    Duration::from_millis(n)
}

/// A supervisor, the bytes it wrote so far (all of them, in order) and its events.
struct Bench {
    sup: Supervisor,
    now: Duration,
    wire: Vec<u8>,
    events: Vec<JobEvent>,
}

impl Bench {
    fn new(text: &str, cfg: SupervisorConfig) -> Bench {
        let lines = prepare_lines(text).unwrap();
        let mut b = Bench {
            sup: Supervisor::new(cfg, lines, Duration::ZERO),
            now: Duration::ZERO,
            wire: Vec::new(),
            events: Vec::new(),
        };
        b.collect();
        b
    }

    /// A small planner (1 block, no segment buffer): lines complete two motions after their ok.
    fn small(text: &str) -> Bench {
        let stream = StreamConfig { planner_blocks: 1, segment_buffer: 0, ..StreamConfig::default() };
        Bench::new(text, SupervisorConfig { stream, ..SupervisorConfig::default() })
    }

    /// A supervisor with the position watch, the machine starting from `start`.
    fn watched(text: &str, cfg: SupervisorConfig, start: MachineStart) -> Bench {
        let lines = prepare_lines(text).unwrap();
        let watch = PositionWatch::new(Some([start.pos[0], start.pos[1]]), watch_path(&lines, &start).unwrap());
        let mut b = Bench {
            sup: Supervisor::new(cfg, lines, Duration::ZERO).with_watch(watch),
            now: Duration::ZERO,
            wire: Vec::new(),
            events: Vec::new(),
        };
        b.collect();
        b
    }

    fn collect(&mut self) {
        self.wire.extend(self.sup.take_output());
        self.events.extend(std::iter::from_fn(|| self.sup.poll_event()));
    }

    /// Bytes written since `mark`.
    fn since(&self, mark: usize) -> &[u8] {
        &self.wire[mark..]
    }

    fn at(&mut self, t: u64) -> &mut Self {
        self.now = ms(t);
        self.sup.on_tick(self.now);
        self.collect();
        self
    }

    fn feed(&mut self, bytes: &[u8]) -> &mut Self {
        self.sup.on_bytes(self.now, bytes);
        self.collect();
        self
    }

    fn command(&mut self, c: Control) -> &mut Self {
        self.sup.on_command(self.now, c);
        self.collect();
        self
    }

    /// The rest of a controlled stop from `t`: the hold completes, the banner after the reset,
    /// `ok` to `M5` 200 ms later, the final status 100 ms after that.
    fn completes_the_stop(&mut self, t: u64, x: f64) -> &mut Self {
        self.at(t).feed(&status("Hold:0", x, 0.0)).feed(BANNER).at(t + 200).feed(b"ok\r\n");
        self.at(t + 300).feed(&status("Idle", x, 0.0))
    }

    fn end(&self) -> &JobEnd {
        match self.events.last() {
            Some(JobEvent::Finished(end)) => end,
            other => panic!("not finished: last event {other:?}"),
        }
    }

    fn journal_lines(&self) -> Vec<usize> {
        self.events
            .iter()
            .filter_map(|e| match e {
                JobEvent::Journal(p) => Some(p.completed_line),
                _ => None,
            })
            .collect()
    }

    fn phases(&self) -> Vec<Phase> {
        self.events
            .iter()
            .filter_map(|e| match e {
                JobEvent::Phase { phase } => Some(*phase),
                _ => None,
            })
            .collect()
    }
}

fn status(state: &str, x: f64, s: f64) -> Vec<u8> {
    format!("<{state}|MPos:{x:.3},0.000,0.000|FS:600,{s:.0}>\r\n").into_bytes()
}

const JOB: &str = "G21 G90\nM4 S0\nG1 X1 Y0 S100 F600\nG1 X2\nG1 X3\nG1 X4\nM5\n";
const JOB_BYTES: &[u8] = b"G21G90\nM4S0\nG1X1Y0S100F600\nG1X2\nG1X3\nG1X4\nM5\n";

#[test]
fn a_door_mid_job_holds_waits_for_hold_0_resets_then_m5_and_journals_the_completed_line() {
    let mut b = Bench::small(JOB);
    let mut expect = b"?".to_vec();
    expect.extend_from_slice(JOB_BYTES);
    assert_eq!(b.wire, expect, "a status poll, then every line (they fit the 128-byte buffer)");
    b.at(100).feed(b"ok\r\nok\r\nok\r\nok\r\n");
    let mark = b.wire.len();
    b.at(300);
    assert_eq!(b.since(mark), b"?", "the 5 Hz poll");
    assert_eq!(b.journal_lines(), [2], "lines 3 and 4 may still run on a 1+1 block planner");
    b.feed(&status("Run", 1.5, 100.0));
    b.at(350).feed(&status("Door:1", 2.0, 0.0));
    assert_eq!(b.since(mark), b"?!", "the door: feed hold at once");
    b.at(440);
    assert_eq!(b.since(mark), b"?!", "the first hold poll 100 ms after the feed hold");
    b.at(450);
    assert_eq!(b.since(mark), b"?!?", "then status polls until the hold completes");
    b.at(500);
    assert_eq!(b.since(mark), b"?!?", "every 100 ms, not more");
    b.at(550);
    assert_eq!(b.since(mark), b"?!??");
    b.feed(&status("Hold:1", 2.0, 0.0));
    assert_eq!(b.since(mark), b"?!??", "Hold:1 is still decelerating: no reset yet");
    b.feed(&status("Door:0", 2.0, 0.0));
    assert_eq!(b.since(mark), b"?!??\x18", "parked: soft reset (keeps the position)");
    b.feed(b"ok\r\n").feed(BANNER);
    assert_eq!(b.since(mark), b"?!??\x18", "after the banner, time for the messages that follow it");
    b.at(640);
    assert_eq!(b.since(mark), b"?!??\x18", "100 ms settle");
    b.at(650);
    assert_eq!(b.since(mark), b"?!??\x18M5\n", "then M5");
    b.feed(b"ok\r\n").at(660);
    assert_eq!(b.since(mark), b"?!??\x18M5\n?", "M5 answered: read the final state");
    b.feed(&status("Idle", 2.0, 0.0));
    let end = b.end().clone();
    assert_eq!(end.outcome, JobOutcome::Stopped);
    assert_eq!(end.stop, Some(Stop::Door));
    assert!(end.laser_off);
    assert_eq!(end.state, "Idle");
    assert_eq!(end.completed_line, 2, "nothing completes after the stop began");
    assert_eq!(b.journal_lines().last(), Some(&2), "the journal at the last completed line");
    assert_eq!(
        b.phases(),
        [Phase::Streaming, Phase::Holding, Phase::Resetting, Phase::LaserOff, Phase::Finishing, Phase::Ended]
    );
    assert!(b.sup.next_deadline().is_none() && b.sup.is_finished());
}

#[test]
fn a_stalled_ok_past_the_reply_timeout_stops_but_run_without_ok_is_not_a_stall() {
    let cfg = SupervisorConfig { reply_timeout: Duration::from_secs(10), ..SupervisorConfig::default() };
    // Pitfall 9: a machine in Run that withholds `ok` (planner full) for 20 s is fine.
    let mut b = Bench::new(JOB, cfg.clone());
    b.feed(b"ok\r\nok\r\n");
    for t in (200..=20_000).step_by(200) {
        b.at(t).feed(&status("Run", 1.0, 100.0));
    }
    assert!(!b.wire.contains(&b'!'), "no stop while the machine runs");
    // Idle with lines in flight: a reply or a line was lost; the stop comes at 10 s, not before.
    let mut b = Bench::new(JOB, cfg);
    b.feed(b"ok\r\nok\r\n");
    for t in (200..=9_800).step_by(200) {
        b.at(t).feed(&status("Idle", 1.0, 0.0));
    }
    assert!(!b.wire.contains(&b'!'), "not before the timeout");
    assert_eq!(b.sup.next_deadline(), Some(ms(10_000)), "the supervisor asks to be woken at the timeout");
    let mark = b.wire.len();
    b.at(10_000);
    assert_eq!(b.since(mark), b"!", "stalled: feed hold");
    b.completes_the_stop(10_000, 1.0);
    assert_eq!(b.end().stop, Some(Stop::Stalled { lines: 5, seconds: 10.0 }));
    assert_eq!(b.end().outcome, JobOutcome::Stopped);
}

#[test]
fn a_lost_link_aborts_with_the_journal_and_a_silent_one_after_the_link_timeout() {
    let mut b = Bench::small(JOB);
    b.feed(b"ok\r\nok\r\nok\r\nok\r\n");
    let mark = b.wire.len();
    b.sup.on_link_lost(ms(50), "end of stream");
    b.collect();
    assert!(b.since(mark).is_empty(), "nothing more can be written");
    let end = b.end();
    assert_eq!(end.outcome, JobOutcome::Aborted);
    assert_eq!(end.stop, Some(Stop::LinkLost { why: "end of stream".into() }));
    assert!(!end.laser_off, "nobody confirmed the laser off");
    assert_eq!((end.completed_line, end.acked_line), (2, 4));
    assert_eq!(b.journal_lines().last(), Some(&2));
    // Silent: no byte for the link timeout (4 s) although polled.
    let mut b = Bench::small(JOB);
    b.feed(b"ok\r\n");
    for t in (200..4_000).step_by(200) {
        b.at(t);
    }
    assert!(!b.wire.ends_with(b"M5\n"));
    let mark = b.wire.len();
    b.at(4_000);
    assert_eq!(b.since(mark), b"M5\n", "a last M5 in case the controller still listens");
    b.at(7_000).at(7_000);
    b.at(8_000);
    let end = b.end();
    assert_eq!(end.stop, Some(Stop::LinkSilent { seconds: 4.0 }));
    assert_eq!((end.outcome, end.laser_off, end.state.as_str()), (JobOutcome::Aborted, false, "unknown"));
}

#[test]
fn a_lid_fault_from_the_peripherals_stops_naming_the_point() {
    let mut b = Bench::small(JOB);
    b.feed(b"ok\r\nok\r\nok\r\n");
    let mark = b.wire.len();
    let fault = Fault { point: "lid_closed".into(), value: Some(PointValue::Bool(false)), reason: "lid open".into() };
    b.sup.on_fault(ms(10), &fault);
    b.collect();
    assert_eq!(b.since(mark), b"!");
    b.at(10);
    assert_eq!(b.since(mark), b"!");
    b.completes_the_stop(110, 1.0);
    assert_eq!(b.since(mark), b"!?\x18M5\n?");
    let end = b.end();
    assert_eq!(
        end.stop,
        Some(Stop::Peripheral { point: "lid_closed".into(), value: Some("false".into()), reason: "lid open".into() })
    );
    assert_eq!(
        end.stop.as_ref().unwrap().to_string(),
        "peripheral fault, job stopped with the laser off: lid_closed: lid open"
    );
    assert!(end.laser_off);
}

#[test]
fn pause_resume_and_stop_from_the_operator() {
    let mut b = Bench::small(JOB);
    b.feed(b"ok\r\n");
    let mark = b.wire.len();
    b.at(10).command(Control::Pause).command(Control::Pause);
    assert_eq!(b.since(mark), b"!", "one feed hold; a second pause does nothing");
    // Paused: Hold:0 with lines in flight and no reply for a long time is not a stall.
    for t in (200..=30_000).step_by(200) {
        b.at(t).feed(&status("Hold:0", 0.5, 0.0));
    }
    assert!(!b.since(mark)[1..].contains(&b'!'));
    let mark = b.wire.len();
    b.command(Control::Resume).command(Control::Resume);
    assert_eq!(b.since(mark), b"~", "one cycle start");
    b.command(Control::Stop);
    assert_eq!(b.since(mark), b"~!");
    b.completes_the_stop(30_100, 0.5);
    assert_eq!(b.since(mark), b"~!?\x18M5\n?");
    assert_eq!(b.end().stop, Some(Stop::Operator));
    assert_eq!(b.end().stop.as_ref().unwrap().to_string(), "stopped by the operator");
    assert!(b.phases().starts_with(&[Phase::Streaming, Phase::Paused, Phase::Streaming, Phase::Holding]));
}

#[test]
fn two_ctrl_c_reset_at_once_even_during_the_hold() {
    let mut b = Bench::small(JOB);
    b.feed(b"ok\r\nok\r\nok\r\n");
    let mark = b.wire.len();
    b.at(10).command(Control::Stop);
    b.feed(&status("Hold:1", 1.0, 0.0));
    b.command(Control::Reset);
    assert_eq!(b.since(mark), b"!\x18", "the second Ctrl-C does not wait for Hold:0");
    b.feed(b"ALARM:3\r\n").feed(BANNER).feed(b"[MSG:'$H'|'$X' to unlock]\r\n").at(200).feed(b"error:9\r\n").at(210);
    b.feed(&status("Alarm", 1.0, 0.0));
    assert_eq!(b.since(mark), b"!\x18M5\n?");
    let end = b.end();
    assert_eq!(end.stop, Some(Stop::OperatorReset));
    assert!(end.laser_off, "error:9 to M5 in Alarm: the reset switched the spindle off");
    assert_eq!(end.state, "Alarm");
    assert!(b.events.iter().any(|e| matches!(e, JobEvent::Alarm(a) if a.code == 3)));
}

#[test]
fn an_alarm_resets_at_once_and_an_error_names_the_line() {
    let mut b = Bench::small(JOB);
    let mark = b.wire.len();
    b.feed(b"ok\r\nALARM:2\r\n");
    assert_eq!(b.since(mark), b"\x18", "a critical alarm: no feed hold, a reset");
    b.feed(b"ok\r\n").feed(BANNER).at(100).feed(b"error:9\r\n").at(110).feed(&status("Alarm", 0.0, 0.0));
    assert!(matches!(b.end().stop, Some(Stop::Alarm { code: 2, .. })), "{:?}", b.end().stop);
    assert!(b.end().stop.as_ref().unwrap().to_string().starts_with("ALARM:2: "));
    assert!(b.end().laser_off);
    let mut b = Bench::small(JOB);
    let mark = b.wire.len();
    b.feed(b"ok\r\nok\r\nerror:20\r\n");
    assert_eq!(b.since(mark), b"!");
    match &b.events.iter().find(|e| matches!(e, JobEvent::LineError(_))) {
        Some(JobEvent::LineError(e)) => assert_eq!((e.line, e.text.as_str(), e.code), (3, "G1 X1 Y0 S100 F600", 20)),
        other => panic!("{other:?}"),
    }
}

#[test]
fn the_position_watch_stops_a_machine_burning_far_outside_the_job() {
    // The drop-byte case: `G1 X14.304` arrived as `G1 X14304`; the machine burns past X329.
    let text = "G21 G90\nM4 S0\nG0 X10 Y0\nG1 X14.304 S150 F600\nG1 X20\nG1 X30\nM5\n";
    let mut b = Bench::watched(text, SupervisorConfig::default(), MachineStart::at([0.0; 3]));
    b.feed(b"ok\r\nok\r\nok\r\nok\r\n");
    b.at(200).feed(&status("Run", 12.0, 150.0));
    assert!(!b.wire.contains(&b'!'), "on the burn move of line 4");
    let mark = b.wire.len();
    b.at(400).feed(&status("Run", 31.5, 150.0));
    assert_eq!(b.since(mark), b"?!", "beyond X30 plus the 1 mm margin: stopped at the first such report");
    b.completes_the_stop(500, 33.0);
    let end = b.end();
    match &end.stop {
        Some(Stop::Position { line, position, why, .. }) => {
            assert_eq!(*line, 4, "the line last acknowledged");
            assert_eq!(position[0], 31.5);
            assert!(why.contains("outside the job's bounds"), "{why}");
        }
        other => panic!("{other:?}"),
    }
    let suspect = b.events.iter().rev().find_map(|e| match e {
        JobEvent::Journal(p) => Some(p.suspect_from),
        _ => None,
    });
    assert_eq!(suspect, Some(Some(3)), "every line since the last report that passed is suspect (from line 3)");
}

fn report(state: &str, x: f64, y: f64, s: f64, extra: &str) -> Vec<u8> {
    format!("<{state}|MPos:{x:.3},{y:.3},0.000|FS:600,{s:.0}{extra}>\r\n").into_bytes()
}

fn position_stop(b: &Bench) -> Option<(usize, [f64; 3], String)> {
    b.events.iter().find_map(|e| match e {
        JobEvent::Finished(JobEnd { stop: Some(Stop::Position { line, position, why, .. }), .. }) => {
            Some((*line, *position, why.clone()))
        }
        _ => None,
    })
}

#[test]
fn the_watch_follows_a_g92_offset_set_mid_job_in_machine_coordinates() {
    // G92 at (10,10) makes that point X0 Y0: line 5 burns from machine (10,10) to (15,10).
    let text = "G21 G90\nG0 X10 Y10\nG92 X0 Y0\nM4 S0\nG1 X5 Y0 S150 F600\nG1 X5 Y5\nM5\n";
    let mut b = Bench::watched(text, SupervisorConfig::default(), MachineStart::at([0.0; 3]));
    b.feed(b"ok\r\nok\r\nok\r\nok\r\nok\r\nok\r\n");
    let mark = b.wire.len();
    // The report's WCO shows the offset; the machine position is on line 5.
    b.at(200).feed(&report("Run", 12.0, 10.0, 150.0, "|WCO:10.000,10.000,0.000"));
    b.at(400).feed(&report("Run", 15.0, 12.0, 150.0, ""));
    assert_eq!(b.since(mark), b"??", "on lines 5 and 6 of the offset job: no stop");
    // Burning where the job would be without the offset (program X2 Y0 read as machine X2 Y0).
    b.at(600).feed(&report("Run", 2.0, 0.3, 150.0, ""));
    assert_eq!(b.since(mark), b"???!", "off every burn move: feed hold at that report");
    b.completes_the_stop(700, 2.0);
    let (line, position, why) = position_stop(&b).expect("a position stop");
    assert_eq!((line, position), (6, [2.0, 0.3, 0.0]));
    assert!(why.contains("burning (S150)"), "{why}");
}

#[test]
fn the_watch_follows_stored_offsets_g55_and_g10_l2_from_the_controllers_values() {
    // G55 is at machine (100, 50) (from `$#`); G10 L2 P1 moves G54 to (200, 20) and G54 selects it.
    let text = "G21 G90\nG55\nG0 X0 Y0\nM4 S0\nG1 X10 S100 F600\nG10 L2 P1 X200 Y20\nG54\nG1 X5 Y0\nM5\n";
    let mut start = MachineStart::at([0.0; 3]);
    start.wcs_offsets[1] = [100.0, 50.0, 0.0];
    let mut b = Bench::watched(text, SupervisorConfig::default(), start);
    b.feed(b"ok\r\nok\r\nok\r\nok\r\nok\r\n");
    let mark = b.wire.len();
    b.at(200).feed(&report("Run", 105.0, 50.0, 100.0, ""));
    // G10 goes alone (an EEPROM write): one reply at a time.
    for _ in 0..4 {
        b.feed(b"ok\r\n");
    }
    b.at(400).feed(&report("Run", 148.0, 38.0, 100.0, ""));
    assert!(!b.since(mark).contains(&b'!'), "on line 5 (G55) and line 8 (from G55's X10 to G54's X5 = machine 205,20)");
    let mark = b.wire.len();
    b.at(600).feed(&report("Run", 7.0, 0.0, 100.0, ""));
    assert_eq!(b.since(mark), b"?!", "program X7 Y0 taken as machine coordinates: off the job");
}

#[test]
fn the_watch_judges_an_arc_by_its_arc_in_both_forms_not_its_chord() {
    // A quarter circle around (0,0) from (10,0) to (0,10): the chord passes (5,5), the arc (7.071,7.071).
    for arc in ["G3 X0 Y10 I-10 J0 S150 F600", "G3 X0 Y10 R10 S150 F600"] {
        let text = format!("G21 G90\nG0 X10 Y0\nM4 S0\n{arc}\nM5\n");
        let mut b = Bench::watched(&text, SupervisorConfig::default(), MachineStart::at([0.0; 3]));
        b.feed(b"ok\r\nok\r\nok\r\nok\r\n");
        let mark = b.wire.len();
        b.at(200).feed(&report("Run", 7.071, 7.071, 150.0, ""));
        b.at(400).feed(&report("Run", 9.5, 2.0, 150.0, ""));
        assert_eq!(b.since(mark), b"??", "{arc}: on the arc, and 0.29 mm off it (within 0.5 mm)");
        b.at(600).feed(&report("Run", 5.0, 5.0, 150.0, ""));
        assert_eq!(b.since(mark), b"???!", "{arc}: on the chord, 2.9 mm inside the arc: stopped");
        b.completes_the_stop(700, 5.0);
        let (line, _, why) = position_stop(&b).expect("a position stop");
        assert_eq!(line, 4, "{arc}");
        assert!(why.contains("burning"), "{arc}: {why}");
    }
}

/// Thirty 1 mm burns along X: line 3 + k ends at X = k.
fn thirty_mm() -> String {
    let mut text = String::from("G21 G90\nM4 S0\nG0 X0 Y0\nG1 X1 S100 F600\n");
    for k in 2..=30 {
        text.push_str(&format!("G1 X{k}\n"));
    }
    text.push_str("M5\n");
    text
}

#[test]
fn the_completed_line_is_learned_from_the_positions_both_below_and_above_the_fixed_window() {
    let mut b = Bench::watched(&thirty_mm(), SupervisorConfig::default(), MachineStart::at([0.0; 3]));
    for _ in 0..33 {
        b.feed(b"ok\r\n");
    }
    // The fixed window (15 planner blocks + 6 segments + 1 = 22 motion lines) puts it at line 11.
    b.at(300);
    assert_eq!(b.journal_lines().last(), Some(&11), "no report yet: the fixed window");
    // The machine is on X5..X6 (line 9): only line 8 is certainly finished, not 11.
    b.feed(&report("Run", 5.5, 0.0, 100.0, "")).at(600);
    assert_eq!(b.journal_lines().last(), Some(&8), "learned from the position, below the window");
    // On X25..X26 (line 29): everything up to line 28 ran, far more than the window says.
    b.feed(&report("Run", 25.5, 0.0, 100.0, "")).at(900);
    assert_eq!(b.journal_lines().last(), Some(&28), "learned from the position, above the window");
    // At the end of line 29's segment: the oldest line holding (26, 0) is line 29 itself.
    b.feed(&report("Run", 26.0, 0.0, 100.0, "")).at(1200);
    assert_eq!(b.journal_lines().last(), Some(&28), "the end point of line 29 is the start of line 30");
    b.feed(b"ok\r\n").feed(&report("Idle", 30.0, 0.0, 0.0, ""));
    assert_eq!(b.end().completed_line, 34, "Idle: every acknowledged line ran");
    assert_eq!(b.end().outcome, JobOutcome::Completed);
}

#[test]
fn a_rejected_line_is_never_learned_completed_from_the_lines_grbl_ran_after_it() {
    // Line 11 (G1 X8) is rejected; GRBL runs on with lines 12..14 until the hold: the machine is
    // seen at X8.5, on line 12 of the model, which must not make line 11 count as done.
    let mut b = Bench::watched(&thirty_mm(), SupervisorConfig::default(), MachineStart::at([0.0; 3]));
    for _ in 0..10 {
        b.feed(b"ok\r\n");
    }
    b.at(200).feed(&report("Run", 3.5, 0.0, 100.0, "")).at(500);
    assert_eq!(b.journal_lines().last(), Some(&6), "on line 7 (X3..X4)");
    let mark = b.wire.len();
    let mut chunk = b"error:20\r\nok\r\nok\r\nok\r\n".to_vec();
    chunk.extend(report("Run", 8.5, 0.0, 100.0, ""));
    b.feed(&chunk);
    assert_eq!(b.since(mark), b"!", "the error stops the job");
    b.completes_the_stop(600, 8.6);
    let end = b.end();
    assert_eq!(end.completed_line, 6, "nothing learned after the rejected line");
    assert!(matches!(&end.stop, Some(Stop::LineError { line: 11, .. })), "{:?}", end.stop);
}

#[test]
fn after_a_halt_the_fixed_window_counts_when_it_proves_more_than_the_positions() {
    // 30 lines acknowledged: the last 22 motion lines (9..30) may be running, 8 is proved done
    // by counting. One early report showed the machine on line 4 only (a fast machine, sparse
    // reports). The error on line 31 stops the stream: positions teach nothing more, and the
    // resume must start after line 8, not after line 3 (else every resume redoes the same lines).
    let mut b = Bench::watched(&thirty_mm(), SupervisorConfig::default(), MachineStart::at([0.0; 3]));
    for _ in 0..30 {
        b.feed(b"ok\r\n");
    }
    b.at(200).feed(&report("Run", 0.5, 0.0, 100.0, "")).at(500);
    assert_eq!(b.journal_lines().last(), Some(&3), "while streaming: the positions' line");
    let mark = b.wire.len();
    b.feed(b"error:20\r\n");
    assert_eq!(b.since(mark), b"!", "the error stops the job");
    b.completes_the_stop(600, 20.0);
    let end = b.end();
    assert!(matches!(&end.stop, Some(Stop::LineError { line: 31, .. })), "{:?}", end.stop);
    assert_eq!(end.completed_line, 8, "the later of line 3 (positions) and line 8 (the window)");
}

#[test]
fn without_positions_in_the_reports_the_fixed_window_stays() {
    let mut b = Bench::watched(&thirty_mm(), SupervisorConfig::default(), MachineStart::at([0.0; 3]));
    for _ in 0..33 {
        b.feed(b"ok\r\n");
    }
    b.at(300).feed(b"<Run|FS:600,100>\r\n").at(600);
    assert_eq!(b.journal_lines().last(), Some(&11), "a report with no position learns nothing");
}
