//! The simulated firmware: a deterministic state machine with no I/O and no wall clock. Bytes go
//! in with [`Grbl::on_bytes`], replies come out of [`Grbl::take_output`], and simulated time only
//! moves when the driver calls [`Grbl::advance_to`]. It ties the RX buffer and line assembler
//! ([`crate::serial`]), the parser ([`crate::gcode`]) and the planner ([`crate::planner`]) together
//! the way `protocol.c`, `system.c` and `motion_control.c` do.

use crate::faults::Fault;
use crate::gcode::{self, Action, Context, MotionMode, ParserState, PlanLine, Spindle};
use crate::planner::{Event, Overrides, Piece, Planner, PLANNER_BLOCKS};
use crate::records::{BurnRecord, Summary};
use crate::report::{self, msg, StateWord, StatusFields};
use crate::serial::{is_realtime, Line, LineAssembler, RxBuffer};
use crate::settings::{status, Settings};
use std::collections::VecDeque;

/// Status codes of `$` commands (`grbl/report.h`).
mod code {
    pub const SETTING_DISABLED: u8 = 5;
    pub const IDLE_ERROR: u8 = 8;
    pub const GC_LOCK: u8 = 9;
    pub const OVERFLOW: u8 = 11;
    pub const TRAVEL_EXCEEDED: u8 = 15;
}

/// Alarm codes (`grbl/system.h`).
mod alarm {
    pub const HARD_LIMIT: u8 = 1;
    pub const SOFT_LIMIT: u8 = 2;
    pub const ABORT_CYCLE: u8 = 3;
    pub const PROBE_FAIL_CONTACT: u8 = 5;
}

/// How the simulated machine is built and configured at power-up.
#[derive(Clone, Debug)]
pub struct GrblConfig {
    /// Settings at power-up (and what `$RST=$` restores).
    pub settings: Settings,
    /// Usable RX buffer bytes (128 on an AVR).
    pub rx_buffer: usize,
    /// Faults; the byte-stream ones (`drop-byte`, `garble`, `disconnect-after`) are for the driver.
    pub faults: Vec<Fault>,
}

impl Default for GrblConfig {
    fn default() -> Self {
        GrblConfig { settings: Settings::k40(), rx_buffer: 128, faults: Vec::new() }
    }
}

/// The machine state (`sys.state`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum State {
    /// Idle.
    Idle,
    /// Running a program (`Run`).
    Cycle,
    /// Feed hold.
    Hold,
    /// Jogging.
    Jog,
    /// Alarm (locked).
    Alarm,
    /// Safety door.
    Door,
    /// Check mode (`$C`).
    Check,
    /// Sleep (`$SLP`).
    Sleep,
}

/// What happens when the current deceleration to rest ends.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum StopAction {
    /// `Hold:0`, wait for `~`.
    FeedHold,
    /// Flush the jogs, back to Idle.
    JogCancel,
    /// `Door:0`, wait for `~`.
    Door,
    /// Soft limit while running: critical ALARM:2.
    SoftLimit,
}

/// A line whose execution waits for the planner (room for a block, or empty for a sync, or a
/// dwell to end). Its reply is sent when the last action is done.
#[derive(Clone, Debug)]
struct Pending {
    actions: VecDeque<Action>,
    dwell_until: Option<f64>,
    /// False for startup lines (`$N`), which print `>line:ok` instead.
    reply: bool,
    /// Waiting for a soft-limit alarm: only a reset gets out (with this line's `ok`).
    locked: bool,
}

/// The simulated GRBL 1.1h controller. See the crate docs for the timing model.
#[derive(Clone, Debug)]
pub struct Grbl {
    config: GrblConfig,
    settings: Settings,
    rx: RxBuffer,
    assembler: LineAssembler,
    gc: ParserState,
    planner: Planner,
    now: f64,
    state: State,
    hold_complete: bool,
    stop_action: Option<StopAction>,
    critical: bool,
    pending: Option<Pending>,
    ov: Overrides,
    /// Spindle output set by the last spindle sync: state and programmed S.
    spindle: (Spindle, f64),
    flood: bool,
    wco_counter: u8,
    ovr_counter: u8,
    /// Output with the simulated time it may leave at (stall-ok delays `ok`s).
    output: VecDeque<(f64, Vec<u8>)>,
    build_info: String,
    startup_lines: [String; 2],
    summary: Summary,
    burns: Vec<BurnRecord>,
    first_motion: Option<f64>,
    last_motion_end: f64,
    starve_candidate: bool,
    lines_answered: u64,
    disconnect: bool,
    /// Between a `disconnect-after` fault and the driver dropping the link, output is lost.
    muted: bool,
}

impl Grbl {
    /// Powers the machine up: prints the banner, and boots into Alarm with
    /// `[MSG:'$H'|'$X' to unlock]` when homing (`$22`) is enabled.
    pub fn new(config: GrblConfig) -> Self {
        let settings = config.settings.clone();
        let mut g = Grbl {
            rx: RxBuffer::new(config.rx_buffer.max(1)),
            settings,
            config,
            assembler: LineAssembler::default(),
            gc: ParserState::default(),
            planner: Planner::default(),
            now: 0.0,
            state: State::Idle,
            hold_complete: false,
            stop_action: None,
            critical: false,
            pending: None,
            ov: Overrides::default(),
            spindle: (Spindle::Off, 0.0),
            flood: false,
            wco_counter: 0,
            ovr_counter: 0,
            output: VecDeque::new(),
            build_info: String::new(),
            startup_lines: Default::default(),
            summary: Summary::default(),
            burns: Vec::new(),
            first_motion: None,
            last_motion_end: 0.0,
            starve_candidate: false,
            lines_answered: 0,
            disconnect: false,
            muted: false,
        };
        if g.settings.homing_enabled() {
            g.state = State::Alarm;
        }
        g.boot();
        g
    }

    /// [`Grbl::new`] with the head at machine position `pos` (mm) instead of 0,0,0: a machine
    /// whose controller kept its position (see `SessionConfig::start_position`).
    pub fn powered_at(config: GrblConfig, pos: [f64; 3]) -> Self {
        let mut g = Grbl::new(config);
        g.planner.set_position(pos, &g.settings);
        g.gc.position = pos;
        g
    }

    // ----------------------------------------------------------------------------------------
    // Driver interface

    /// Receives bytes from the host, in order. Realtime bytes act at once; the others go into the
    /// RX buffer (dropped when it is full) and are consumed by the protocol loop as far as the
    /// planner lets it.
    pub fn on_bytes(&mut self, bytes: &[u8]) {
        for &b in bytes {
            if is_realtime(b) {
                self.realtime(b);
            } else if !self.rx.push(b) {
                self.summary.bytes_dropped += 1;
            }
            self.process_input();
        }
    }

    /// Takes every byte the controller has sent up to now.
    pub fn take_output(&mut self) -> Vec<u8> {
        let mut out = Vec::new();
        while let Some((t, _)) = self.output.front() {
            if *t > self.now {
                break;
            }
            if let Some((_, bytes)) = self.output.pop_front() {
                out.extend_from_slice(&bytes);
            }
        }
        out
    }

    /// The simulated clock, seconds since power-up.
    pub fn now(&self) -> f64 {
        self.now
    }

    /// When something will happen next on its own (a block ends, a hold completes, a dwell
    /// ends, a delayed `ok` is due), if anything is scheduled.
    pub fn next_event(&self) -> Option<f64> {
        let mut t = self.planner.next_event();
        let mut consider = |x: f64| {
            t = Some(t.map_or(x, |t: f64| t.min(x)));
        };
        if let Some(p) = &self.pending {
            if let Some(d) = p.dwell_until {
                consider(d);
            }
        }
        if let Some((r, _)) = self.output.front() {
            if *r > self.now {
                consider(*r);
            }
        }
        t.map(|t| t.max(self.now))
    }

    /// Runs the machine up to simulated time `t` (never backwards), handling every event on the
    /// way in order, including the input that each freed planner slot lets in.
    pub fn advance_to(&mut self, t: f64) {
        if !t.is_finite() {
            return;
        }
        loop {
            let due = self.planner.next_event().filter(|&e| e <= t).map(|e| e.max(self.now));
            let dwell = self.pending.as_ref().and_then(|p| p.dwell_until).filter(|&d| d <= t);
            match (due, dwell) {
                (Some(e), Some(d)) if d < e => self.now = self.now.max(d),
                (Some(e), _) => {
                    self.now = e;
                    while let Some(ev) = self.planner.advance(e, self.ov) {
                        self.on_planner_event(ev);
                    }
                }
                (None, Some(d)) => self.now = self.now.max(d),
                (None, None) => break,
            }
            self.after_motion_change();
            self.process_input();
        }
        self.now = self.now.max(t);
        self.process_input();
    }

    /// True while a line waits for the planner (full, or a sync): the protocol loop is blocked
    /// and the RX buffer fills.
    pub fn is_blocked(&self) -> bool {
        self.pending.is_some()
    }

    /// True when the next non-realtime byte would be dropped.
    pub fn rx_is_full(&self) -> bool {
        self.rx.is_full()
    }

    /// The machine state.
    pub fn state(&self) -> State {
        self.state
    }

    /// Machine position at the current simulated time, mm.
    pub fn position(&self) -> [f64; 3] {
        self.planner.state_at(self.now).0
    }

    /// The settings in force.
    pub fn settings(&self) -> &Settings {
        &self.settings
    }

    /// The counters so far.
    pub fn summary(&self) -> Summary {
        let mut s = self.summary.clone();
        s.motion_seconds = self.first_motion.map_or(0.0, |t0| (self.last_motion_end - t0).max(0.0));
        s
    }

    /// Takes the burned moves recorded since the last call.
    pub fn take_burns(&mut self) -> Vec<BurnRecord> {
        std::mem::take(&mut self.burns)
    }

    /// True once when a `disconnect-after` fault has fired: the driver drops the link. What the
    /// controller printed after the fault and before this call is lost, as on a dead cable.
    pub fn take_disconnect(&mut self) -> bool {
        self.muted = false;
        std::mem::take(&mut self.disconnect)
    }

    // ----------------------------------------------------------------------------------------
    // Output

    fn send(&mut self, text: &str) {
        if self.muted {
            return;
        }
        let at = self.output.back().map_or(self.now, |(t, _)| t.max(self.now));
        self.output.push_back((at, text.as_bytes().to_vec()));
    }

    fn reply(&mut self, code: u8) {
        if code == 0 {
            self.summary.oks += 1;
            let stall = self.config.faults.iter().find_map(|f| match f {
                Fault::StallOk(ms) => Some(*ms as f64 / 1000.0),
                _ => None,
            });
            let base = self.output.back().map_or(self.now, |(t, _)| t.max(self.now));
            let at = match stall {
                Some(s) => base.max(self.now + s),
                None => base,
            };
            if !self.muted {
                self.output.push_back((at, b"ok\r\n".to_vec()));
            }
        } else {
            self.summary.errors += 1;
            self.send(&report::status(code));
        }
        self.line_answered();
    }

    fn send_alarm(&mut self, code: u8) {
        self.summary.alarms += 1;
        self.send(&report::alarm(code));
    }

    // ----------------------------------------------------------------------------------------
    // Realtime commands

    fn realtime(&mut self, b: u8) {
        if b == 0x18 {
            self.soft_reset();
            return;
        }
        if self.critical {
            return;
        }
        if self.state == State::Sleep && b != b'?' {
            return;
        }
        match b {
            b'?' => self.status_report(),
            b'!' => self.feed_hold(),
            b'~' => self.cycle_start(),
            0x84 => self.safety_door(),
            0x85 if self.state == State::Jog => self.begin_stop(StopAction::JogCancel),
            0x90..=0x94 => {
                let f = self.ov.feed as i16;
                let nf = match b {
                    0x90 => 100,
                    0x91 => f + 10,
                    0x92 => f - 10,
                    0x93 => f + 1,
                    _ => f - 1,
                }
                .clamp(10, 200) as u8;
                if nf != self.ov.feed {
                    self.ov.feed = nf;
                    self.overrides_changed();
                }
            }
            0x95..=0x97 => {
                let r = match b {
                    0x95 => 100,
                    0x96 => 50,
                    _ => 25,
                };
                if r != self.ov.rapid {
                    self.ov.rapid = r;
                    self.overrides_changed();
                }
            }
            0x99..=0x9D => {
                let s = self.ov.spindle as i16;
                let ns = match b {
                    0x99 => 100,
                    0x9A => s + 10,
                    0x9B => s - 10,
                    0x9C => s + 1,
                    _ => s - 1,
                }
                .clamp(10, 200) as u8;
                if ns != self.ov.spindle {
                    self.ov.spindle = ns;
                    self.ovr_counter = 0;
                }
            }
            0xA0 if !matches!(self.state, State::Alarm | State::Check) => {
                self.flood = !self.flood;
                self.gc.modal.flood = self.flood;
                self.ovr_counter = 0;
            }
            // 0x9E (spindle stop in hold): the laser is already off in a hold. 0xA1 needs M7.
            _ => {}
        }
    }

    fn overrides_changed(&mut self) {
        self.ovr_counter = 0;
        if self.planner.is_moving() && !self.planner.is_holding() {
            self.planner.replan(self.now, self.ov);
        }
    }

    fn feed_hold(&mut self) {
        match self.state {
            State::Cycle => {
                self.state = State::Hold;
                self.begin_stop(StopAction::FeedHold);
            }
            State::Jog => self.begin_stop(StopAction::JogCancel),
            State::Idle => {
                self.state = State::Hold;
                self.hold_complete = true;
            }
            _ => {}
        }
    }

    fn safety_door(&mut self) {
        if matches!(self.state, State::Alarm | State::Check | State::Sleep) {
            return;
        }
        self.send(&report::feedback(msg::CHECK_DOOR));
        match self.state {
            State::Cycle | State::Jog => {
                if self.state == State::Jog {
                    self.begin_stop(StopAction::JogCancel);
                    return;
                }
                self.state = State::Door;
                self.begin_stop(StopAction::Door);
            }
            State::Hold => {
                self.state = State::Door;
                if self.stop_action.is_some() {
                    self.stop_action = Some(StopAction::Door);
                }
            }
            State::Idle => {
                self.state = State::Door;
                self.hold_complete = true;
            }
            _ => {}
        }
    }

    /// Starts decelerating; `after_motion_change` finishes the stop when the machine is at rest.
    fn begin_stop(&mut self, action: StopAction) {
        self.hold_complete = false;
        self.stop_action = Some(action);
        self.planner.hold(self.now, self.ov);
        self.after_motion_change();
    }

    fn cycle_start(&mut self) {
        let resumable = matches!(self.state, State::Hold | State::Door) && self.hold_complete;
        if self.state == State::Idle || resumable {
            self.hold_complete = false;
            if !self.planner.is_empty() {
                self.state =
                    if self.planner.blocks().next().is_some_and(|b| b.jog) { State::Jog } else { State::Cycle };
                self.planner.start(self.now, self.ov);
            } else {
                self.state = State::Idle;
            }
            self.process_input();
        }
    }

    /// `mc_reset` and the re-initialisation after it (`main.c`).
    fn soft_reset(&mut self) {
        let in_motion = self.planner.is_moving();
        if let Some(piece) = self.planner.abort(self.now, &self.settings) {
            self.record_piece(&piece);
        }
        if in_motion && !self.critical {
            self.send_alarm(alarm::ABORT_CYCLE);
            self.state = State::Alarm;
        }
        // A line blocked in the planner returns its `ok` before the banner.
        if let Some(p) = self.pending.take() {
            if p.reply {
                self.reply(0);
            }
        }
        self.critical = false;
        if self.state == State::Sleep {
            self.state = State::Alarm;
        }
        self.summary.resets += 1;
        self.reinit(self.position_now());
    }

    /// The power-on reset that the `reset-after` fault simulates: no ALARM, no `ok` for a
    /// blocked line, position lost (back to 0).
    fn hardware_reset(&mut self) {
        if let Some(piece) = self.planner.abort(self.now, &self.settings) {
            self.record_piece(&piece);
        }
        self.pending = None;
        self.critical = false;
        self.state = if self.settings.homing_enabled() { State::Alarm } else { State::Idle };
        self.summary.resets += 1;
        self.planner.set_position([0.0; 3], &self.settings);
        self.reinit([0.0; 3]);
    }

    fn position_now(&self) -> [f64; 3] {
        self.planner.state_at(self.now).0
    }

    fn reinit(&mut self, pos: [f64; 3]) {
        self.rx.clear();
        self.assembler.clear();
        self.gc.reset(pos);
        self.ov = Overrides::default();
        self.spindle = (Spindle::Off, 0.0);
        self.flood = false;
        self.wco_counter = 0;
        self.ovr_counter = 0;
        self.stop_action = None;
        self.hold_complete = false;
        self.starve_candidate = false;
        if self.state != State::Alarm {
            self.state = State::Idle;
        }
        self.boot();
    }

    /// Banner, then either the alarm-lock message or the startup lines.
    fn boot(&mut self) {
        self.send(report::BANNER);
        if self.state == State::Alarm {
            self.send(&report::feedback(msg::ALARM_LOCK));
        } else {
            self.run_startup_lines();
        }
    }

    fn run_startup_lines(&mut self) {
        for i in 0..2 {
            let line = self.startup_lines[i].clone();
            if line.is_empty() {
                continue;
            }
            let status = match self.gc.execute(&line, &self.context()) {
                Ok(actions) => {
                    self.pending =
                        Some(Pending { actions: actions.into(), dwell_until: None, reply: false, locked: false });
                    self.continue_pending();
                    0
                }
                Err(e) => e,
            };
            self.send(&format!(">{line}:{}", report::status(status)));
        }
    }

    // ----------------------------------------------------------------------------------------
    // Protocol loop

    fn context(&self) -> Context {
        Context { laser_mode: self.settings.laser_mode(), arc_tolerance: self.settings.arc_tolerance() }
    }

    fn process_input(&mut self) {
        loop {
            if self.critical || self.state == State::Sleep {
                return;
            }
            if self.pending.is_some() && !self.continue_pending() {
                return;
            }
            let Some(b) = self.rx.pop() else { return };
            if let Some(line) = self.assembler.push(b) {
                self.execute_line(line);
            }
        }
    }

    fn execute_line(&mut self, line: Line) {
        self.summary.lines += 1;
        let text = match line {
            Line::Overflow => return self.reply(code::OVERFLOW),
            Line::Text(t) => t,
        };
        if text.is_empty() {
            return self.reply(0);
        }
        if text.starts_with('$') {
            return self.system_command(&text);
        }
        if matches!(self.state, State::Alarm | State::Jog) {
            return self.reply(code::GC_LOCK);
        }
        match self.gc.execute(&text, &self.context()) {
            Ok(actions) => self.start_pending(actions),
            Err(e) => self.reply(e),
        }
    }

    fn start_pending(&mut self, actions: Vec<Action>) {
        self.pending = Some(Pending { actions: actions.into(), dwell_until: None, reply: true, locked: false });
        self.continue_pending();
    }

    /// Carries out the pending line's actions as far as possible. Returns true when the line is
    /// done (and answered).
    fn continue_pending(&mut self) -> bool {
        let check = self.state == State::Check;
        loop {
            let Some(p) = self.pending.as_mut() else {
                return true;
            };
            if p.locked {
                return false;
            }
            let Some(action) = p.actions.front().cloned() else {
                let reply = p.reply;
                self.pending = None;
                if reply {
                    self.reply(0);
                }
                return true;
            };
            match action {
                Action::Line(line) => {
                    if !line.jog && self.settings.soft_limits() && self.outside_travel(line.target) {
                        self.soft_limit_violation();
                        return false;
                    }
                    if check {
                        self.pop_action();
                        continue;
                    }
                    if self.planner.is_full() {
                        return false;
                    }
                    self.pop_action();
                    self.queue_line(&line);
                }
                other => {
                    if check {
                        if other == Action::ProgramEnd {
                            self.send(&report::feedback(msg::PGM_END));
                        }
                        self.pop_action();
                        continue;
                    }
                    if !self.planner.is_empty() {
                        return false;
                    }
                    self.starve_candidate = false;
                    match other {
                        Action::Dwell(secs) => {
                            let now = self.now;
                            let Some(p) = self.pending.as_mut() else {
                                return true;
                            };
                            let until = *p.dwell_until.get_or_insert(now + secs.max(0.0));
                            if now < until {
                                return false;
                            }
                            p.dwell_until = None;
                        }
                        Action::SpindleSync(sp, s) => self.spindle = (sp, s),
                        Action::CoolantSync(on) => self.flood = on,
                        Action::WcoChanged => self.wco_counter = 0,
                        Action::Sync | Action::Line(_) => {}
                        Action::Pause => {
                            self.state = State::Hold;
                            self.hold_complete = true;
                        }
                        Action::ProgramEnd => {
                            self.spindle = (Spindle::Off, 0.0);
                            self.flood = false;
                            // RESTORE_OVERRIDES_AFTER_PROGRAM_END is on by default.
                            if self.ov != Overrides::default() {
                                self.ov = Overrides::default();
                                self.ovr_counter = 0;
                            }
                            self.send(&report::feedback(msg::PGM_END));
                        }
                        Action::Probe(alarm_on_fail) => {
                            // No probe is wired: the cycle never touches.
                            if alarm_on_fail {
                                self.send_alarm(alarm::PROBE_FAIL_CONTACT);
                                self.state = State::Alarm;
                            }
                            self.gc.position = self.position_now();
                        }
                    }
                    self.pop_action();
                }
            }
        }
    }

    fn pop_action(&mut self) {
        if let Some(p) = self.pending.as_mut() {
            p.actions.pop_front();
        }
    }

    fn outside_travel(&self, target: [f64; 3]) -> bool {
        // Stock build: machine space is [-max_travel, 0] on every axis.
        (0..3).any(|a| target[a] > 0.0 || target[a] < -self.settings.max_travel(a))
    }

    fn soft_limit_violation(&mut self) {
        if let Some(p) = self.pending.as_mut() {
            p.locked = true;
            p.actions.clear();
        }
        if self.state == State::Cycle && self.planner.is_moving() {
            self.begin_stop(StopAction::SoftLimit);
        } else {
            self.critical_alarm(alarm::SOFT_LIMIT);
        }
    }

    fn critical_alarm(&mut self, code: u8) {
        if let Some(piece) = self.planner.abort(self.now, &self.settings) {
            self.record_piece(&piece);
        }
        self.state = State::Alarm;
        self.critical = true;
        self.stop_action = None;
        self.send_alarm(code);
        self.send(&report::feedback(msg::RESET_TO_CONTINUE));
    }

    fn queue_line(&mut self, line: &PlanLine) {
        let queued = self.planner.buffer_line(
            line.target,
            line.rapid,
            line.feed,
            line.inverse_time,
            line.jog,
            line.spindle,
            line.s,
            &self.settings,
        );
        if !queued {
            // mc_line: a zero-length move in M3 laser mode still syncs the laser state.
            if self.settings.laser_mode() && line.spindle == Spindle::Cw {
                if let Some(p) = self.pending.as_mut() {
                    p.actions.push_front(Action::SpindleSync(Spindle::Cw, line.s));
                }
            }
            return;
        }
        if self.starve_candidate {
            self.summary.planner_starved += 1;
            self.starve_candidate = false;
        }
        match self.state {
            State::Idle => {
                self.state = if line.jog { State::Jog } else { State::Cycle };
                self.planner.start(self.now, self.ov);
            }
            State::Cycle | State::Jog => self.planner.replan(self.now, self.ov),
            _ => {}
        }
    }

    // ----------------------------------------------------------------------------------------
    // Motion events

    fn on_planner_event(&mut self, ev: Event) {
        match ev {
            Event::BlockDone(piece) => {
                self.record_piece(&piece);
                if self.planner.is_empty() && self.state == State::Cycle && self.pending.is_none() {
                    self.starve_candidate = true;
                }
            }
            Event::HoldStopped(piece) => {
                if let Some(p) = piece {
                    self.record_piece(&p);
                }
            }
        }
    }

    /// State changes that follow from the machine coming to rest.
    fn after_motion_change(&mut self) {
        if self.planner.is_moving() {
            return;
        }
        match self.stop_action.take() {
            Some(StopAction::FeedHold) | Some(StopAction::Door) => self.hold_complete = true,
            Some(StopAction::JogCancel) => {
                self.planner.flush(&self.settings);
                self.gc.position = self.position_now();
                self.hold_complete = false;
                self.state = if self.state == State::Door { State::Door } else { State::Idle };
                if self.state == State::Door {
                    self.hold_complete = true;
                }
            }
            Some(StopAction::SoftLimit) => {
                self.critical_alarm(alarm::SOFT_LIMIT);
            }
            None => {
                if self.planner.is_empty() && matches!(self.state, State::Cycle | State::Jog) {
                    self.state = State::Idle;
                }
            }
        }
    }

    fn effective_s(&self, s: f64) -> f64 {
        if s <= 0.0 {
            return 0.0;
        }
        let rpm = s * self.ov.spindle as f64 / 100.0;
        let (min, max) = (self.settings.rpm_min(), self.settings.rpm_max());
        if min >= max || rpm >= max {
            max
        } else if rpm <= min {
            min
        } else {
            rpm
        }
    }

    fn record_piece(&mut self, p: &Piece) {
        if p.t1 <= p.t0 && p.from == p.to {
            return;
        }
        if self.first_motion.is_none() {
            self.first_motion = Some(p.t0);
        }
        self.last_motion_end = self.last_motion_end.max(p.t1);
        let mode = match p.spindle {
            Spindle::Cw => "M3",
            Spindle::Ccw => "M4",
            Spindle::Off => return,
        };
        let s = self.effective_s(p.s);
        if s <= 0.0 {
            return;
        }
        self.burns.push(BurnRecord {
            from: p.from,
            to: p.to,
            s,
            feed: p.feed,
            mode: mode.to_string(),
            t0: p.t0,
            t1: p.t1,
        });
    }

    // ----------------------------------------------------------------------------------------
    // Faults counted in lines

    fn line_answered(&mut self) {
        self.lines_answered += 1;
        let n = self.lines_answered;
        for f in self.config.faults.clone() {
            match f {
                Fault::ResetAfter(k) if k == n => self.hardware_reset(),
                Fault::AlarmAfter(k) if k == n && !self.critical => self.critical_alarm(alarm::HARD_LIMIT),
                Fault::DoorAfter(k) if k == n => self.safety_door(),
                Fault::DisconnectAfter(k) if k == n => {
                    self.disconnect = true;
                    self.muted = true;
                }
                _ => {}
            }
        }
    }

    // ----------------------------------------------------------------------------------------
    // Status report

    fn status_report(&mut self) {
        let (mpos, v) = self.planner.state_at(self.now);
        let state = match self.state {
            State::Idle => StateWord::Idle,
            State::Cycle => StateWord::Run,
            State::Hold => StateWord::Hold(self.hold_complete),
            State::Jog => StateWord::Jog,
            State::Alarm => StateWord::Alarm,
            State::Door => StateWord::Door(if self.hold_complete { 0 } else { 2 }),
            State::Check => StateWord::Check,
            State::Sleep => StateWord::Sleep,
        };
        let busy = matches!(self.state, State::Cycle | State::Hold | State::Jog | State::Door);
        let feed = if busy { v * 60.0 } else { 0.0 };
        let speed = self.realtime_spindle_speed(v);
        let show_wco = if self.wco_counter > 0 {
            self.wco_counter -= 1;
            false
        } else {
            self.wco_counter = if busy { 29 } else { 9 };
            if self.ovr_counter == 0 {
                self.ovr_counter = 1;
            }
            true
        };
        let show_ov = if self.ovr_counter > 0 {
            self.ovr_counter -= 1;
            false
        } else {
            self.ovr_counter = if busy { 19 } else { 9 };
            true
        };
        let mut accessories = String::new();
        match self.spindle.0 {
            Spindle::Cw => accessories.push('S'),
            Spindle::Ccw => accessories.push('C'),
            Spindle::Off => {}
        }
        if self.flood {
            accessories.push('F');
        }
        let fields = StatusFields {
            state,
            mpos,
            wco: self.gc.wco(),
            mask: self.settings.status_mask(),
            buffer: (PLANNER_BLOCKS - self.planner.len(), self.rx.available()),
            feed,
            speed,
            show_wco,
            show_ov,
            ov: (self.ov.feed, self.ov.rapid, self.ov.spindle),
            accessories,
        };
        self.send(&report::status_report(&fields));
    }

    /// The S the firmware reports: the executing block's power in laser mode (scaled by speed
    /// in M4), otherwise the spindle output.
    fn realtime_spindle_speed(&self, v: f64) -> f64 {
        let laser = self.settings.laser_mode();
        if laser {
            if self.planner.is_moving() && !(self.state == State::Hold && self.hold_complete) {
                if let Some(b) = self.planner.blocks().next() {
                    let s = self.effective_s(b.s);
                    return match b.spindle {
                        Spindle::Off => 0.0,
                        Spindle::Cw => s,
                        Spindle::Ccw => {
                            if b.programmed_rate > 0.0 {
                                s * (v / b.programmed_rate).min(1.0)
                            } else {
                                0.0
                            }
                        }
                    };
                }
            }
            match self.spindle.0 {
                Spindle::Cw if !matches!(self.state, State::Hold | State::Door) => self.effective_s(self.spindle.1),
                _ => 0.0,
            }
        } else if self.spindle.0 != Spindle::Off {
            self.effective_s(self.spindle.1)
        } else {
            0.0
        }
    }

    // ----------------------------------------------------------------------------------------
    // `$` commands (`system_execute_line`)

    fn system_command(&mut self, line: &str) {
        let b = line.as_bytes();
        let c1 = b.get(1).copied();
        let idle_or_alarm = matches!(self.state, State::Idle | State::Alarm);
        match c1 {
            None => {
                self.send(report::HELP);
                self.reply(0)
            }
            Some(b'J') => {
                if !matches!(self.state, State::Idle | State::Jog) {
                    return self.reply(code::IDLE_ERROR);
                }
                if b.get(2) != Some(&b'=') {
                    return self.reply(status::INVALID_STATEMENT);
                }
                self.jog(line)
            }
            Some(b'$') | Some(b'G') | Some(b'C') | Some(b'X') => {
                if b.len() != 2 {
                    return self.reply(status::INVALID_STATEMENT);
                }
                match c1 {
                    Some(b'$') => {
                        if matches!(self.state, State::Cycle | State::Hold) {
                            return self.reply(code::IDLE_ERROR);
                        }
                        let r = self.settings.report();
                        self.send(&r);
                        self.reply(0)
                    }
                    Some(b'G') => {
                        let r = self.gc.report_modes();
                        self.send(&r);
                        self.reply(0)
                    }
                    Some(b'C') => {
                        if self.state == State::Check {
                            self.send(&report::feedback(msg::DISABLED));
                            self.reply(0);
                            self.soft_reset();
                        } else if self.state != State::Idle {
                            self.reply(code::IDLE_ERROR)
                        } else {
                            self.state = State::Check;
                            self.send(&report::feedback(msg::ENABLED));
                            self.reply(0)
                        }
                    }
                    _ => {
                        if self.state == State::Alarm {
                            self.send(&report::feedback(msg::UNLOCKED));
                            self.state = State::Idle;
                        }
                        self.reply(0)
                    }
                }
            }
            Some(c) => {
                if !idle_or_alarm {
                    return self.reply(code::IDLE_ERROR);
                }
                match c {
                    b'#' => {
                        if b.len() != 2 {
                            return self.reply(status::INVALID_STATEMENT);
                        }
                        let r = self.ngc_parameters();
                        self.send(&r);
                        self.reply(0)
                    }
                    b'H' => {
                        if !self.settings.homing_enabled() {
                            return self.reply(code::SETTING_DISABLED);
                        }
                        if b.len() != 2 {
                            return self.reply(status::INVALID_STATEMENT);
                        }
                        self.home();
                        self.reply(0);
                        if self.state == State::Idle {
                            self.run_startup_lines();
                        }
                    }
                    b'S' => {
                        if &b[1..] != b"SLP" {
                            return self.reply(status::INVALID_STATEMENT);
                        }
                        self.reply(0);
                        self.send(&report::feedback(msg::SLEEPING));
                        self.spindle = (Spindle::Off, 0.0);
                        self.flood = false;
                        self.state = State::Sleep;
                    }
                    b'I' => {
                        if b.len() == 2 {
                            let r = format!(
                                "[VER:{}:{}]\r\n[OPT:V,{},{}]\r\n",
                                report::VERSION,
                                self.build_info,
                                PLANNER_BLOCKS,
                                self.rx.capacity()
                            );
                            self.send(&r);
                            self.reply(0)
                        } else if b[2] == b'=' {
                            self.build_info = line[3..].to_string();
                            self.reply(0)
                        } else {
                            self.reply(status::INVALID_STATEMENT)
                        }
                    }
                    b'R' => {
                        let which = match line {
                            "$RST=$" => 1,
                            "$RST=#" => 2,
                            "$RST=*" => 3,
                            _ => return self.reply(status::INVALID_STATEMENT),
                        };
                        if which & 1 != 0 {
                            self.settings = self.config.settings.clone();
                        }
                        if which & 2 != 0 {
                            self.gc.coords = [[0.0; 3]; 8];
                        }
                        if which == 3 {
                            self.startup_lines = Default::default();
                            self.build_info.clear();
                        }
                        self.send(&report::feedback(msg::RESTORE_DEFAULTS));
                        self.reply(0);
                        self.soft_reset();
                    }
                    b'N' => self.startup_line_command(line),
                    _ => self.store_setting(line),
                }
            }
        }
    }

    fn jog(&mut self, line: &str) {
        let mut next = self.gc.clone();
        let actions = match next.execute(line, &self.context()) {
            Ok(a) => a,
            Err(e) => return self.reply(e),
        };
        let target = actions.iter().find_map(|a| match a {
            Action::Line(l) => Some(l.target),
            _ => None,
        });
        if let Some(t) = target {
            if self.settings.soft_limits() && self.outside_travel(t) {
                return self.reply(code::TRAVEL_EXCEEDED);
            }
        }
        self.gc = next;
        self.start_pending(actions);
    }

    fn home(&mut self) {
        // The cycle itself is not timed: the machine arrives at the pulled-off home position.
        let p = -self.settings.homing_pulloff();
        let pos = [p, p, p];
        self.planner.set_position(pos, &self.settings);
        self.gc.position = pos;
        self.state = State::Idle;
    }

    fn startup_line_command(&mut self, line: &str) {
        if line.len() == 2 {
            let r = format!("$N0={}\r\n$N1={}\r\n", self.startup_lines[0], self.startup_lines[1]);
            self.send(&r);
            return self.reply(0);
        }
        if self.state != State::Idle {
            return self.reply(code::IDLE_ERROR);
        }
        let b = line.as_bytes();
        let mut i = 2;
        let Some(n) = gcode::read_float(b, &mut i) else {
            return self.reply(status::BAD_NUMBER);
        };
        if b.get(i) != Some(&b'=') {
            return self.reply(status::INVALID_STATEMENT);
        }
        let text = &line[i + 1..];
        // The firmware executes the line to validate it; the mock only parses it.
        let mut probe = self.gc.clone();
        if let Err(e) = probe.execute(text, &self.context()) {
            return self.reply(e);
        }
        match n.trunc() as i64 {
            k @ 0..=1 => {
                self.startup_lines[k as usize] = text.to_string();
                self.reply(0)
            }
            _ => self.reply(status::INVALID_STATEMENT),
        }
    }

    fn store_setting(&mut self, line: &str) {
        let b = line.as_bytes();
        let mut i = 1;
        let Some(param) = gcode::read_float(b, &mut i) else {
            return self.reply(status::BAD_NUMBER);
        };
        if b.get(i) != Some(&b'=') {
            return self.reply(status::INVALID_STATEMENT);
        }
        i += 1;
        let Some(value) = gcode::read_float(b, &mut i) else {
            return self.reply(status::BAD_NUMBER);
        };
        if i != b.len() || param > 255.0 {
            return self.reply(status::INVALID_STATEMENT);
        }
        match self.settings.store(param, value) {
            Ok(()) => {
                if param.trunc() as u16 == 13 {
                    self.wco_counter = 0;
                }
                self.reply(0)
            }
            Err(e) => self.reply(e),
        }
    }

    fn ngc_parameters(&self) -> String {
        let mut s = String::new();
        for (i, c) in self.gc.coords.iter().enumerate() {
            let name = match i {
                6 => "G28".to_string(),
                7 => "G30".to_string(),
                _ => format!("G{}", 54 + i),
            };
            s.push_str(&format!("[{name}:{}]\r\n", report::axis_values(*c)));
        }
        s.push_str(&format!("[G92:{}]\r\n", report::axis_values(self.gc.coord_offset)));
        s.push_str(&format!("[TLO:{}]\r\n", report::format_float(self.gc.tool_length_offset, 3)));
        s.push_str("[PRB:0.000,0.000,0.000:0]\r\n");
        s
    }

    /// The parser's modal motion mode (for tests and the driver's diagnostics).
    pub fn motion_mode(&self) -> MotionMode {
        self.gc.modal.motion
    }
}
