//! The stream rules as a deterministic state machine: no I/O, no clock, no threads.
//!
//! Inputs: reply bytes ([`Supervisor::on_bytes`]), operator commands ([`Supervisor::on_command`]),
//! peripheral faults ([`Supervisor::on_fault`]), the end of the link ([`Supervisor::on_link_lost`]),
//! a journal that could not be written ([`Supervisor::on_journal_failed`]) and the time
//! ([`Supervisor::on_tick`]). Every input carries `now`, a [`Duration`] since any fixed origin
//! (the driver uses the job's start; tests use a fake clock). Outputs: bytes to write
//! ([`Supervisor::take_output`]) and [`JobEvent`]s ([`Supervisor::poll_event`]);
//! [`Supervisor::next_deadline`] says when the driver must call `on_tick` at the latest.
//!
//! It wraps the pure [`Streamer`] (flow control) and decides everything around it:
//! - **Streaming**: a status poll `?` every `status_interval`; a journal point at most every
//!   `journal_interval` when the completed line moved; pause `!` / resume `~`.
//! - **Controlled stop** (an `error:N`, an unreadable reply, the safety door, the operator, a
//!   signal, a peripheral fault, a stall, the position watch, a journal write failure): feed hold
//!   `!`, then `?` every `hold_poll` until `Hold:0` (or `Idle`, `Door:0`, an alarm; at most
//!   `hold_timeout`), then soft reset `0x18` (from Hold:0 it keeps the position), the welcome
//!   line, `settle` for the messages after it, then `M5` and its reply (`error:9` in Alarm
//!   counts as off: the reset switched the spindle off).
//! - **Alarm**: soft reset at once (a critical alarm blocks everything but a reset, so its
//!   silence is not taken for a lost link), then as above.
//! - **Immediate reset** (Ctrl-C twice, also during a hold): `0x18` at once, then as above.
//! - **Abort**: a welcome line nobody asked for (position lost): `M5` after the banner; the link
//!   lost (end of stream, write error) or silent for `link_timeout`: nothing can be sent, the
//!   laser state is unknown (an M4 job's power drops to zero once the machine stops).
//! - **Stall**: `Idle`, lines in flight and no reply for `reply_timeout` (a lost reply or line).
//!   No `ok` while status reports say Run is not a stall (pitfall 9).
//! - **Completed line**: with the position watch and positions in the reports, the line before
//!   the oldest one (up to the last sent) whose path holds the reported position
//!   ([`PositionWatch::reached`]), never beyond the last acknowledged line; the
//!   streamer's fixed window (planner blocks + segment buffer + 1) until the first such report
//!   or without positions. Nothing is learned once the streamer halted (a rejected line); from
//!   then on the later of the learned line and the fixed window's counts (both proofs stop
//!   before the halt), so a resume after any stop starts past every line either proved done.
//! - **End**: every line acknowledged and completed; `M5` if the program did not end with it.
//!   Then one status poll for the final state, and [`JobEvent::Finished`].

use super::events::{AlarmReport, JobEnd, JobEvent, JobOutcome, JournalPoint, LineError, Phase, Stop, StreamCounts};
use super::watch::PositionWatch;
use crate::device::grbl::protocol::{
    alarm_meaning, error_meaning, is_critical_alarm, parse_line, MachineState, Message,
};
use crate::device::grbl::streamer::{Event, Halt, JobLine, StreamConfig, Streamer};
use crate::device::modbus::Fault;
use std::collections::VecDeque;
use std::time::Duration;

/// An operator command during a job (Ctrl-C, keys, a page's buttons).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Control {
    /// Feed hold (`!`).
    Pause,
    /// Cycle start (`~`).
    Resume,
    /// Controlled stop: feed hold, `Hold:0`, soft reset, laser off, journal.
    Stop,
    /// Immediate soft reset (position may be lost: ALARM:3 if moving).
    Reset,
    /// The process was asked to end (the signal's name): a controlled stop.
    Signal(&'static str),
}

/// The timings and facts the supervisor decides with.
#[derive(Debug, Clone)]
pub struct SupervisorConfig {
    /// Flow control and the controller's buffers.
    pub stream: StreamConfig,
    /// Status poll period while streaming (200 ms = 5 Hz, GRBL's recommended maximum).
    pub status_interval: Duration,
    /// Silence (no byte at all, status polls included) after which the link counts as lost.
    pub link_timeout: Duration,
    /// Idle machine with lines in flight and no reply for this long: a reply or line was lost.
    pub reply_timeout: Duration,
    /// Shortest time between two journal points.
    pub journal_interval: Duration,
    /// Status poll period while waiting for `Hold:0`.
    pub hold_poll: Duration,
    /// Longest wait for `Hold:0` before resetting anyway.
    pub hold_timeout: Duration,
    /// Longest wait for the welcome line after `0x18`.
    pub reset_timeout: Duration,
    /// Time after the welcome line for the messages that follow it (`[MSG:'$H'|'$X' to unlock]`).
    pub settle: Duration,
    /// Longest wait for the reply to `M5`.
    pub m5_timeout: Duration,
    /// Longest wait for the final status report.
    pub final_status_timeout: Duration,
    /// Whether the program itself ends with the laser off (`M5`): if not, the supervisor sends `M5`.
    pub program_ends_laser_off: bool,
    /// The completed line to report before any line completes (a resume's journal line).
    pub completed_before: usize,
}

impl Default for SupervisorConfig {
    fn default() -> Self {
        SupervisorConfig {
            stream: StreamConfig::default(),
            status_interval: Duration::from_millis(200),
            link_timeout: Duration::from_secs(4),
            reply_timeout: Duration::from_secs(10),
            journal_interval: Duration::from_millis(250),
            hold_poll: Duration::from_millis(100),
            hold_timeout: Duration::from_secs(15),
            reset_timeout: Duration::from_secs(5),
            settle: Duration::from_millis(100),
            m5_timeout: Duration::from_secs(3),
            final_status_timeout: Duration::from_secs(1),
            program_ends_laser_off: true,
            completed_before: 0,
        }
    }
}

/// Where the supervisor is; each waiting phase has its deadline.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Step {
    Streaming,
    /// `!` sent; polling for Hold:0.
    Holding {
        until: Duration,
        next_poll: Duration,
    },
    /// `0x18` sent; waiting for the banner.
    Resetting {
        until: Duration,
    },
    /// Banner seen; collecting the messages after it.
    Settling {
        until: Duration,
    },
    /// `M5` sent; waiting for its reply.
    LaserOff {
        until: Duration,
    },
    /// `?` sent; waiting for the final state.
    Finishing {
        until: Duration,
        next_poll: Duration,
    },
    Ended,
}

/// The supervisor. See the module doc.
pub struct Supervisor {
    cfg: SupervisorConfig,
    st: Streamer,
    step: Step,
    paused: bool,
    stop: Option<Stop>,
    aborted: bool,
    out: Vec<u8>,
    events: VecDeque<JobEvent>,
    state: MachineState,
    position: Option<[f64; 3]>,
    last_rx: Duration,
    last_response: Duration,
    acked_before: usize,
    next_poll: Duration,
    last_journal: Duration,
    journaled_completed: usize,
    link_lost: bool,
    locked: bool,
    laser_off: bool,
    m5_after_completion: bool,
    end_state: Option<String>,
    watch: Option<PositionWatch>,
    suspect_from: Option<usize>,
    /// Completion learned from the positions (the watch's [`PositionWatch::reached`]): once a
    /// report with a position arrived, the completed line is the last one the machine was seen
    /// past, not the fixed window's estimate.
    learning: bool,
    learned: Option<usize>,
}

impl Supervisor {
    /// A supervisor for `lines` (from `prepare_lines` or a resume plan), started at `now`:
    /// the first lines are queued at once (see [`Supervisor::take_output`]).
    pub fn new(cfg: SupervisorConfig, lines: Vec<JobLine>, now: Duration) -> Supervisor {
        let st = Streamer::new(cfg.stream, lines);
        let journaled_completed = cfg.completed_before;
        let mut s = Supervisor {
            cfg,
            st,
            step: Step::Streaming,
            paused: false,
            stop: None,
            aborted: false,
            out: Vec::new(),
            events: VecDeque::new(),
            state: MachineState::Idle,
            position: None,
            last_rx: now,
            last_response: now,
            acked_before: 0,
            next_poll: now,
            last_journal: now,
            journaled_completed,
            link_lost: false,
            locked: false,
            laser_off: true,
            m5_after_completion: false,
            end_state: None,
            watch: None,
            suspect_from: None,
            learning: false,
            learned: None,
        };
        s.events.push_back(JobEvent::Phase { phase: Phase::Streaming });
        s.on_tick(now);
        s
    }

    /// Adds the position watch (see [`PositionWatch`]): checked on every status report.
    pub fn with_watch(mut self, watch: PositionWatch) -> Supervisor {
        self.watch = Some(watch);
        self
    }

    /// The streamed lines.
    pub fn lines(&self) -> &[JobLine] {
        self.st.lines()
    }

    /// Bytes to write now, in order; the driver must write all of them.
    pub fn take_output(&mut self) -> Vec<u8> {
        let mut out = std::mem::take(&mut self.out);
        let lines = self.st.take_output();
        if out.is_empty() {
            return lines;
        }
        out.extend_from_slice(&lines);
        out
    }

    /// The next event, oldest first.
    pub fn poll_event(&mut self) -> Option<JobEvent> {
        self.events.pop_front()
    }

    /// True once [`JobEvent::Finished`] has been queued: nothing more will be sent.
    pub fn is_finished(&self) -> bool {
        self.step == Step::Ended
    }

    /// The latest time the driver must call [`Supervisor::on_tick`] (None once finished).
    pub fn next_deadline(&self) -> Option<Duration> {
        let d = match self.step {
            Step::Ended => return None,
            Step::Streaming => {
                let mut d = self.next_poll.min(self.last_rx + self.cfg.link_timeout);
                if self.st.in_flight_lines() > 0 && !self.paused {
                    d = d.min(self.last_response + self.cfg.reply_timeout);
                }
                if self.completed_line() != self.journaled_completed {
                    d = d.min(self.last_journal + self.cfg.journal_interval);
                }
                d
            }
            Step::Holding { until, next_poll } | Step::Finishing { until, next_poll } => until.min(next_poll),
            Step::Resetting { until } | Step::Settling { until } | Step::LaserOff { until } => until,
        };
        Some(d)
    }

    /// Reply bytes from the controller (any split).
    pub fn on_bytes(&mut self, now: Duration, bytes: &[u8]) {
        if self.step == Step::Ended {
            return;
        }
        self.last_rx = now;
        self.st.on_bytes(bytes);
        self.advance(now);
    }

    /// An operator command.
    pub fn on_command(&mut self, now: Duration, c: Control) {
        match (self.step, c) {
            (Step::Streaming, Control::Pause) if !self.paused => {
                self.paused = true;
                self.out.push(b'!');
                self.phase(Phase::Paused);
            }
            (Step::Streaming, Control::Resume) if self.paused => {
                self.paused = false;
                self.out.push(b'~');
                self.last_response = now;
                self.phase(Phase::Streaming);
            }
            (Step::Streaming, Control::Stop) => self.controlled_stop(now, Stop::Operator, true),
            (Step::Streaming, Control::Signal(name)) => {
                self.controlled_stop(now, Stop::Signal { signal: name.to_string() }, true)
            }
            (Step::Streaming | Step::Holding { .. }, Control::Reset) => {
                // The second Ctrl-C: reset at once, also while the hold decelerates.
                self.set_stop(Stop::OperatorReset, true);
                self.reset(now);
            }
            _ => {}
        }
        self.advance(now);
    }

    /// A peripheral fault (from the interlock watch): a controlled stop naming the point.
    pub fn on_fault(&mut self, now: Duration, fault: &Fault) {
        if self.step == Step::Streaming {
            let stop = Stop::Peripheral {
                point: fault.point.clone(),
                value: fault.value.map(|v| v.to_string()),
                reason: fault.reason.clone(),
            };
            self.controlled_stop(now, stop, true);
        } else {
            self.warn(format!("peripheral fault during the stop: {fault}"));
        }
        self.advance(now);
    }

    /// The journal could not be written: stop first (nothing may run unrecorded), report after.
    pub fn on_journal_failed(&mut self, now: Duration, path: &str, error: &str) {
        let stop = Stop::Journal { path: path.to_string(), error: error.to_string() };
        if self.step == Step::Streaming {
            self.controlled_stop(now, stop, true);
        } else {
            self.warn(stop.to_string());
        }
        self.advance(now);
    }

    /// The link ended (end of stream, read or write error): nothing more can be sent.
    pub fn on_link_lost(&mut self, now: Duration, why: &str) {
        if self.step == Step::Ended || self.link_lost {
            return;
        }
        self.link_lost = true;
        if self.step == Step::Streaming {
            self.set_stop(Stop::LinkLost { why: why.to_string() }, true);
            self.aborted = true;
        } else {
            self.warn(format!("link lost during the stop: {why}"));
        }
        // Nothing confirms the laser off any more (an M4 job's power drops to zero when it stops).
        if !matches!(self.step, Step::Finishing { .. }) {
            self.laser_off = false;
        }
        self.end_state = Some("unknown".into());
        self.finish(now);
    }

    /// The time passed: polls, timeouts, journal points.
    pub fn on_tick(&mut self, now: Duration) {
        self.advance(now);
    }

    // --------------------------------------------------------------------------------------------

    fn phase(&mut self, phase: Phase) {
        self.events.push_back(JobEvent::Phase { phase });
    }

    fn warn(&mut self, text: String) {
        self.events.push_back(JobEvent::Warning { text });
    }

    /// The first reason stays (an alarm after an error does not rename the stop).
    fn set_stop(&mut self, stop: Stop, replace_operator: bool) {
        let operator = matches!(self.stop, Some(Stop::Operator));
        if self.stop.is_none() || (replace_operator && operator) {
            self.stop = Some(stop);
        }
    }

    /// Index of the last line known completed: learned from the positions once they come, the
    /// streamer's fixed window (planner blocks + segment buffer + 1) without them. Once the
    /// stream halted or a stop began, positions teach nothing more (GRBL runs on past a rejected
    /// line until the hold), so the later of the two proofs counts: the last line the positions
    /// showed finished and the last one the streamer's counting proved finished (pushed out of
    /// the window, or acknowledged before an `Idle` report) before the halt; both lie before
    /// the halt, never at or past a rejected line.
    fn completed_index(&self) -> Option<usize> {
        if !self.learning {
            return self.st.completed();
        }
        if self.stop.is_some() || self.st.halt().is_some() {
            return self.learned.max(self.st.completed());
        }
        self.learned
    }

    fn completed_line(&self) -> usize {
        self.completed_index().map_or(self.cfg.completed_before, |i| self.st.lines()[i].number)
    }

    fn sent_line(&self) -> usize {
        self.st.lines_sent().checked_sub(1).map_or(self.cfg.completed_before, |i| self.st.lines()[i].number)
    }

    fn acked_line(&self) -> usize {
        self.st.lines_acked().checked_sub(1).map_or(self.cfg.completed_before, |i| self.st.lines()[i].number)
    }

    fn controlled_stop(&mut self, now: Duration, stop: Stop, hold: bool) {
        self.set_stop(stop, false);
        self.st.stop();
        if hold {
            self.out.push(b'!');
            let next_poll = now + self.cfg.hold_poll;
            self.step = Step::Holding { until: now + self.cfg.hold_timeout, next_poll };
            self.phase(Phase::Holding);
        } else {
            self.reset(now);
        }
    }

    fn reset(&mut self, now: Duration) {
        self.st.expect_reset();
        self.out.push(0x18);
        self.step = Step::Resetting { until: now + self.cfg.reset_timeout };
        self.phase(Phase::Resetting);
    }

    fn after_banner(&mut self, now: Duration) {
        self.step = Step::Settling { until: now + self.cfg.settle };
    }

    fn send_m5(&mut self, now: Duration) {
        self.out.extend_from_slice(b"M5\n");
        self.step = Step::LaserOff { until: now + self.cfg.m5_timeout };
        self.phase(Phase::LaserOff);
    }

    fn final_status(&mut self, now: Duration) {
        if self.end_state.is_some() || self.link_lost {
            return self.finish(now);
        }
        self.step = Step::Finishing { until: now + self.cfg.final_status_timeout, next_poll: now };
        self.phase(Phase::Finishing);
    }

    fn finish(&mut self, _now: Duration) {
        if self.step == Step::Ended {
            return;
        }
        self.step = Step::Ended;
        let outcome = match (&self.stop, self.aborted) {
            (None, _) => JobOutcome::Completed,
            (Some(_), true) => JobOutcome::Aborted,
            (Some(_), false) => JobOutcome::Stopped,
        };
        let state = self.end_state.clone().unwrap_or_else(|| "unknown".into());
        let end = JobEnd {
            outcome,
            stop: self.stop.clone(),
            laser_off: self.laser_off,
            state,
            completed_line: self.completed_line(),
            acked_line: self.acked_line(),
            counts: StreamCounts {
                lines_sent: self.st.lines_sent(),
                lines_acked: self.st.lines_acked(),
                bytes_sent: self.st.bytes_sent(),
                max_in_flight: self.st.max_in_flight(),
            },
        };
        self.events.push_back(JobEvent::Journal(self.journal_point()));
        self.phase(Phase::Ended);
        self.events.push_back(JobEvent::Finished(end));
    }

    fn journal_point(&self) -> JournalPoint {
        JournalPoint {
            completed_line: self.completed_line(),
            acked_line: self.acked_line(),
            sent_line: self.sent_line(),
            position: self.position,
            state: self.state.name(),
            suspect_from: self.suspect_from,
        }
    }

    /// Turns the streamer's events into job events and applies the rules of the current step.
    fn advance(&mut self, now: Duration) {
        while let Some(ev) = self.st.poll_event() {
            self.on_stream_event(now, ev);
        }
        if self.st.lines_acked() != self.acked_before {
            self.acked_before = self.st.lines_acked();
            self.last_response = now;
        }
        match self.step {
            Step::Streaming => self.streaming_rules(now),
            Step::Holding { until, next_poll } => {
                if now >= until {
                    self.warn(format!(
                        "no Hold:0 within {:.0} s of the feed hold: reset anyway",
                        self.cfg.hold_timeout.as_secs_f64()
                    ));
                    self.reset(now);
                } else if now >= next_poll {
                    self.out.push(b'?');
                    self.step = Step::Holding { until, next_poll: now + self.cfg.hold_poll };
                }
            }
            Step::Resetting { until } if now >= until => {
                self.laser_off = false;
                self.warn("no welcome line after the soft reset: laser state unknown".into());
                self.final_status(now);
            }
            Step::Settling { until } if now >= until => self.send_m5(now),
            Step::LaserOff { until } if now >= until => {
                self.laser_off = false;
                self.warn(format!(
                    "M5 after the reset: no reply to M5 within {:.1} s",
                    self.cfg.m5_timeout.as_secs_f64()
                ));
                self.final_status(now);
            }
            Step::Finishing { until, next_poll } => {
                if now >= until {
                    self.end_state = Some("unknown".into());
                    self.finish(now);
                } else if now >= next_poll {
                    self.out.push(b'?');
                    self.step = Step::Finishing { until, next_poll: now + Duration::from_millis(250) };
                }
            }
            _ => {}
        }
        if matches!(self.step, Step::Streaming | Step::Holding { .. }) {
            self.journal_due(now);
        }
    }

    fn journal_due(&mut self, now: Duration) {
        let completed = self.completed_line();
        if completed != self.journaled_completed && now >= self.last_journal + self.cfg.journal_interval {
            self.journaled_completed = completed;
            self.last_journal = now;
            self.events.push_back(JobEvent::Journal(self.journal_point()));
        }
    }

    fn streaming_rules(&mut self, now: Duration) {
        // What the streamer halted on.
        if let Some(h) = self.st.halt().cloned() {
            match h {
                Halt::Error { index, code } => {
                    let l = &self.st.lines()[index];
                    let stop = Stop::LineError {
                        line: l.number,
                        text: l.text.trim().to_string(),
                        code,
                        meaning: error_meaning(code).to_string(),
                    };
                    self.controlled_stop(now, stop, true);
                }
                Halt::Alarm(code) => {
                    let stop = Stop::Alarm { code, meaning: alarm_meaning(code).to_string() };
                    self.controlled_stop(now, stop, false);
                }
                Halt::Reset => {
                    self.set_stop(Stop::ControllerReset, true);
                    self.aborted = true;
                    self.after_banner(now);
                }
                Halt::Unreadable(text) => self.controlled_stop(now, Stop::Unreadable { text }, true),
                Halt::Requested => self.controlled_stop(now, Stop::Operator, true),
            }
            return;
        }
        if matches!(self.state, MachineState::Door(_)) {
            return self.controlled_stop(now, Stop::Door, true);
        }
        if now >= self.last_rx + self.cfg.link_timeout {
            self.set_stop(Stop::LinkSilent { seconds: self.cfg.link_timeout.as_secs_f64() }, true);
            self.aborted = true;
            self.st.stop();
            // Try M5 anyway: a controller that only stopped talking may still listen.
            return self.send_m5(now);
        }
        if self.state == MachineState::Idle
            && self.st.in_flight_lines() > 0
            && !self.paused
            && now >= self.last_response + self.cfg.reply_timeout
        {
            let stop =
                Stop::Stalled { lines: self.st.in_flight_lines(), seconds: self.cfg.reply_timeout.as_secs_f64() };
            return self.controlled_stop(now, stop, true);
        }
        if self.st.all_acked() && self.st.all_completed() {
            self.end_state = Some("Idle".into());
            if self.cfg.program_ends_laser_off {
                return self.finish(now);
            }
            self.m5_after_completion = true;
            self.warn("the program did not end with M5: sent M5".into());
            return self.send_m5(now);
        }
        if now >= self.next_poll {
            self.out.push(b'?');
            self.next_poll = now + self.cfg.status_interval;
        }
    }

    fn on_stream_event(&mut self, now: Duration, ev: Event) {
        match ev {
            Event::Acked { index } => {
                self.last_response = now;
                let l = &self.st.lines()[index];
                self.events.push_back(JobEvent::LineAcked { index, line: l.number, text: l.text.clone() });
            }
            Event::DamagedOk(t) => {
                self.last_response = now;
                self.warn(format!("damaged reply {t:?} read as ok (no other reply is 2 characters)"));
            }
            Event::Rejected { index, code } => {
                self.last_response = now;
                let l = &self.st.lines()[index];
                self.events.push_back(JobEvent::LineError(LineError {
                    line: l.number,
                    text: l.text.trim().to_string(),
                    code,
                    meaning: error_meaning(code).to_string(),
                }));
            }
            Event::Alarm(code) => {
                self.events.push_back(JobEvent::Alarm(AlarmReport {
                    code,
                    meaning: alarm_meaning(code).to_string(),
                    critical: is_critical_alarm(code),
                }));
                if matches!(self.step, Step::Holding { .. }) {
                    self.reset(now);
                }
            }
            Event::Status(s) => {
                if let Some(x) = s.state {
                    self.state = x;
                }
                if let Some(p) = self.st.last_position() {
                    self.position = Some(p);
                }
                self.events.push_back(JobEvent::Machine {
                    state: self.state.name(),
                    position: self.position,
                    laser_s: s.speed,
                });
                match self.step {
                    Step::Holding { .. } => {
                        if matches!(
                            self.state,
                            MachineState::Hold(0) | MachineState::Idle | MachineState::Door(0) | MachineState::Alarm
                        ) {
                            self.reset(now);
                        }
                    }
                    Step::Finishing { .. } => {
                        self.end_state = Some(self.state.name());
                        self.finish(now);
                    }
                    Step::Streaming => self.check_watch(now, s.speed),
                    _ => {}
                }
            }
            Event::Reset(_) => match self.step {
                Step::Holding { .. } | Step::Resetting { .. } => self.after_banner(now),
                // Streaming: the streamer halts with `Reset` (handled by the rules);
                _ => {}
            },
            Event::Feedback(t) => {
                if t.contains("to unlock") {
                    self.locked = true;
                }
            }
            Event::Noise(t) => self.warn(format!("ignored a damaged status or message line {t:?}")),
            Event::Stray(t) => match self.step {
                Step::LaserOff { .. } => self.m5_reply(now, &t),
                // The `ok` GRBL prints for the blocked line after a reset out of a critical alarm.
                Step::Resetting { .. } | Step::Settling { .. } | Step::Holding { .. } => {}
                _ => self.warn(format!("reply {t:?} with no line in flight")),
            },
            Event::Unreadable(_) | Event::Other(_) => {}
        }
    }

    fn m5_reply(&mut self, now: Duration, reply: &str) {
        match parse_line(reply) {
            Message::Ok => self.laser_off = true,
            Message::Error(9) => self.laser_off = true,
            Message::Error(_) if self.locked => self.laser_off = true,
            Message::Error(c) => {
                self.laser_off = false;
                self.warn(format!("M5 after the reset: M5 answered error:{c} ({})", error_meaning(c)));
            }
            _ => return,
        }
        if self.m5_after_completion {
            self.finish(now);
        } else {
            self.final_status(now);
        }
    }

    /// The position watch on one report, then what the report shows completed. Nothing is
    /// learned once the streamer halted (a rejected line: the lines after it that GRBL still ran
    /// before the hold must not count the rejected one as done).
    fn check_watch(&mut self, now: Duration, speed: Option<f64>) {
        let (Some(watch), Some(mpos)) = (&mut self.watch, self.position) else { return };
        let completed = if self.learning { self.learned } else { self.st.completed() };
        let acked = self.st.lines_acked();
        let sent = self.st.lines_sent();
        if let Some(v) = watch.check(mpos, speed, completed, acked, sent) {
            let lines = self.st.lines();
            let l = &lines[v.line_index.min(lines.len() - 1)];
            let stop =
                Stop::Position { line: l.number, text: l.text.trim().to_string(), position: v.position, why: v.why };
            // The positions are what is in doubt now (a stray move can run along later lines'
            // paths and pass as them): suspect no later than the streamer's fixed window says.
            let fixed_first = self.st.completed().map_or(0, |c| c + 1);
            let suspect = v.suspect_from.min(fixed_first);
            self.suspect_from = Some(lines[suspect.min(lines.len() - 1)].number);
            return self.controlled_stop(now, stop, true);
        }
        if self.st.halt().is_some() {
            return;
        }
        let running = match self.state {
            MachineState::Idle => None,
            // From the line after the last one learned (the first report: from the start, not
            // from the fixed window's guess, which may be ahead of the machine).
            // Up to the last line sent: GRBL runs a line before its `ok` reaches us.
            _ => sent.checked_sub(1).and_then(|last| watch.reached(mpos, self.learned.map_or(0, |c| c + 1), last)),
        };
        self.learning = true;
        let seen = match self.state {
            // Planner empty: every acknowledged line ran to its end (the streamer marks them).
            MachineState::Idle => self.st.completed(),
            // Never beyond the last acknowledged line (an unacknowledged one may yet be rejected).
            _ => running.and_then(|i| i.checked_sub(1)).and_then(|c| acked.checked_sub(1).map(|a| c.min(a))),
        };
        self.learned = self.learned.max(seen);
    }
}
