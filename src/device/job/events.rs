//! What a running job tells its front ends, and why a job stops or is refused, as types.
//!
//! The supervisor emits [`JobEvent`]s; the driver forwards them on a `crossbeam-channel` (see
//! [`super::RunOptions::events`]) and builds the [`super::RunReport`] and the progress display
//! from the same events, so a web page sees exactly what the CLI prints. [`Stop`] and
//! [`Refusal`] name the point, line or setting involved, so a caller tells "lid open" from
//! "Alarm 2" from "lost link" without matching text; their `Display` is the report's `reason`.

use serde::Serialize;

/// A line the controller rejected.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LineError {
    /// 1-based line number in the job file (the completed line for a line the driver added when resuming).
    pub line: usize,
    /// The line as in the file.
    pub text: String,
    /// GRBL error code.
    pub code: u8,
    /// What it means.
    pub meaning: String,
}

/// An alarm the controller raised.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AlarmReport {
    /// GRBL alarm code.
    pub code: u8,
    /// What it means and what to do.
    pub meaning: String,
    /// Whether it was critical (hard/soft limit: only a reset gets out).
    pub critical: bool,
}

/// Why a started job stopped before its end.
#[derive(Debug, Clone, PartialEq, Serialize, thiserror::Error)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Stop {
    /// The controller answered `error:N` to a job line.
    #[error("line {line}: {text} -> error:{code} ({meaning})")]
    LineError {
        /// File line.
        line: usize,
        /// Its text.
        text: String,
        /// GRBL error code.
        code: u8,
        /// What it means.
        meaning: String,
    },
    /// The controller raised `ALARM:N`.
    #[error("ALARM:{code}: {meaning}")]
    Alarm {
        /// GRBL alarm code.
        code: u8,
        /// What it means.
        meaning: String,
    },
    /// A welcome line nobody asked for: the controller reset itself, the position is lost.
    #[error("the controller reset itself mid-job (welcome line): position lost; re-home ($H) before resuming")]
    ControllerReset,
    /// A damaged reply that may have answered a line: the count cannot be trusted.
    #[error("unreadable reply {text:?} (line noise?): which line it answered is unknown, so the stream stopped")]
    Unreadable {
        /// The reply as read.
        text: String,
    },
    /// The operator stopped the job (Ctrl-C once, `s`, a stop button).
    #[error("stopped by the operator")]
    Operator,
    /// The operator asked for an immediate reset (Ctrl-C twice).
    #[error("immediate reset by the operator (Ctrl-C twice)")]
    OperatorReset,
    /// The process was asked to end (SIGTERM, SIGHUP).
    #[error("stopped by signal {signal}")]
    Signal {
        /// `SIGTERM` or `SIGHUP`.
        signal: String,
    },
    /// The controller reported its safety door open.
    #[error("safety door opened")]
    Door,
    /// The link ended (end of stream, a read or write error).
    #[error("link lost: {why}")]
    LinkLost {
        /// The OS or transport reason.
        why: String,
    },
    /// No byte at all (status polls included) for the link timeout.
    #[error("link lost: no reply to status polls for {seconds:.1} s")]
    LinkSilent {
        /// The timeout, s.
        seconds: f64,
    },
    /// Idle controller, lines in flight, no reply for the reply timeout.
    #[error(
        "controller idle with {lines} line(s) in flight and no reply for {seconds:.0} s: a reply or a line was lost"
    )]
    Stalled {
        /// Lines in flight.
        lines: usize,
        /// The timeout, s.
        seconds: f64,
    },
    /// A peripheral interlock or limit failed mid-job (or its Modbus link did: point `link`).
    #[error("peripheral fault, job stopped with the laser off: {point}: {reason}")]
    Peripheral {
        /// The point that failed (`lid_closed`, `chiller_temp_c`, `link`).
        point: String,
        /// The value read, when it could be read.
        value: Option<String>,
        /// Why it is a fault.
        reason: String,
    },
    /// The position watch saw the machine where the job never goes.
    #[error("position watch: the machine is at X{:.3} Y{:.3} {why} while line {line} ({text}) runs", position[0], position[1])]
    Position {
        /// The line last acknowledged when it was seen.
        line: usize,
        /// Its text.
        text: String,
        /// Machine position, mm.
        position: [f64; 3],
        /// What is wrong (outside the job's bounds plus the margin, burning off every burn move).
        why: String,
    },
    /// The journal could not be written: the job was stopped first, then this reported.
    #[error("the journal {path} could not be written ({error}): job stopped so that no line runs unrecorded")]
    Journal {
        /// The journal file.
        path: String,
        /// The OS reason.
        error: String,
    },
}

impl Stop {
    /// Whether this ends the job without a controlled stop (the link is gone or the controller
    /// reset itself): the outcome is `aborted`, not `stopped`.
    pub fn is_abort(&self) -> bool {
        matches!(self, Stop::ControllerReset | Stop::LinkLost { .. } | Stop::LinkSilent { .. })
    }
}

/// Why a job was refused before anything moved.
#[derive(Debug, Clone, PartialEq, Serialize, thiserror::Error)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Refusal {
    /// The controller does not answer, or the link failed during pre-flight. (Struct variants
    /// only: serde cannot write a tagged newtype variant holding a string.)
    #[error("{message}")]
    Controller {
        /// What failed.
        message: String,
    },
    /// The machine is not Idle (Alarm, Hold, Door, Check, Sleep), with what to do.
    #[error("{advice}")]
    NotIdle {
        /// The state (`Alarm`, `Hold:0`, ...).
        state: String,
        /// The full sentence: the state and what to do.
        advice: String,
    },
    /// `$$` or `$I` failed (or `$#`/`$G` for the position watch).
    #[error("{message}")]
    Settings {
        /// What failed.
        message: String,
    },
    /// `$32` differs from the profile's laser mode.
    #[error("$32={machine} but profile {profile} expects laser mode {}: {}",
        if *expected { "on ($32=1)" } else { "off ($32=0)" },
        if *expected { "without laser mode GRBL stops at every power change and burns the corners, and an M4 job would burn along every rapid move; send $32=1 first" } else { "set $32=0 or use a laser profile" })]
    LaserMode {
        /// `$32` as read.
        machine: f64,
        /// The profile's name.
        profile: String,
        /// The profile's laser mode.
        expected: bool,
    },
    /// `$$` has no `$32`.
    #[error("the controller's $$ has no $32 (laser mode): not a GRBL 1.1 laser controller?")]
    NoLaserMode,
    /// The job leaves the machine's travel (`$130`, `$131`).
    #[error("the job leaves the machine's travel: {}", over.join(", "))]
    Travel {
        /// Each excess, naming the axis and the setting.
        over: Vec<String>,
    },
    /// The controller's RX buffer (`[OPT:]`) is smaller than the profile's.
    #[error("the controller's RX buffer is {machine} bytes ([OPT:] of $I) but profile {profile} streams against {expected}: it would overrun; set rx_buffer = {machine} in the profile")]
    RxBuffer {
        /// From `[OPT:]`.
        machine: u32,
        /// The profile's name.
        profile: String,
        /// The profile's `rx_buffer`.
        expected: u32,
    },
    /// A peripheral interlock or limit holds the job back (the profile's `[peripherals]`).
    #[error("peripherals: job refused: {point}: {reason}")]
    Interlock {
        /// The point (`lid_closed`, `chiller_temp_c`, `link`).
        point: String,
        /// The value read.
        value: Option<String>,
        /// Why.
        reason: String,
    },
    /// Check mode (`$C`) found bad lines or could not run.
    #[error("{message}")]
    CheckMode {
        /// What it found.
        message: String,
    },
    /// A resume whose machine position does not match the journal's.
    #[error("--resume: the machine is at X{:.3} Y{:.3} Z{:.3} but the journal left it at X{:.3} Y{:.3} Z{:.3}: a reset or power cycle lost the position; home it ($H) and resume with --trust-position, or pass --trust-position if the position is right", machine[0], machine[1], machine[2], journal[0], journal[1], journal[2])]
    ResumePosition {
        /// Where the machine reports it is, mm.
        machine: [f64; 3],
        /// Where the journal says it was, mm.
        journal: [f64; 3],
    },
}

/// What the supervisor is doing (its own state, not the machine's).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    /// Sending lines.
    Streaming,
    /// Paused by the operator (feed hold).
    Paused,
    /// Feed hold sent, waiting for `Hold:0`.
    Holding,
    /// Soft reset sent, waiting for the welcome line.
    Resetting,
    /// `M5` sent, waiting for its reply.
    LaserOff,
    /// Reading the final state.
    Finishing,
    /// Ended.
    Ended,
}

/// How a job ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum JobOutcome {
    /// Every line completed.
    Completed,
    /// Pre-flight or check mode refused the job; nothing moved.
    Refused,
    /// Stopped cleanly (error, alarm, door, operator): feed hold, reset, laser off.
    Stopped,
    /// Aborted without a controlled stop (link lost, controller reset itself).
    Aborted,
}

/// The end of a streamed job.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct JobEnd {
    /// How it ended.
    pub outcome: JobOutcome,
    /// Why, unless it completed.
    pub stop: Option<Stop>,
    /// Whether the laser is known off.
    pub laser_off: bool,
    /// The machine state at the end (`unknown` if the link is gone).
    pub state: String,
    /// Last file line known completed.
    pub completed_line: usize,
    /// Last file line acknowledged.
    pub acked_line: usize,
    /// Lines written, answered; line bytes written; most bytes ever in flight.
    pub counts: StreamCounts,
}

/// The streamer's counters at the end.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Default)]
pub struct StreamCounts {
    /// Lines written.
    pub lines_sent: usize,
    /// Lines answered (`ok` or `error`).
    pub lines_acked: usize,
    /// Line bytes written (realtime bytes not included).
    pub bytes_sent: u64,
    /// The most line bytes ever in flight.
    pub max_in_flight: usize,
}

/// What is durably known at one moment: the driver writes it to the journal.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct JournalPoint {
    /// Last file line known completed.
    pub completed_line: usize,
    /// Last file line acknowledged.
    pub acked_line: usize,
    /// Last file line written to the controller: after a lost link the controller may have
    /// received and run lines up to it that were never acknowledged.
    pub sent_line: usize,
    /// Last reported machine position, mm.
    pub position: Option<[f64; 3]>,
    /// Machine state.
    pub state: String,
    /// First suspect line (position watch), if any.
    pub suspect_from: Option<usize>,
}

/// One thing a running job tells its front ends.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "event", rename_all = "snake_case")]
pub enum JobEvent {
    /// The supervisor's phase changed.
    Phase {
        /// The new phase.
        phase: Phase,
    },
    /// A job line was acknowledged (`ok`).
    LineAcked {
        /// Index into the streamed lines.
        index: usize,
        /// File line number.
        line: usize,
        /// The line as in the file.
        text: String,
    },
    /// A status report: the machine's state and position.
    Machine {
        /// `Idle`, `Run`, `Hold:0`, ...
        state: String,
        /// Machine position, mm.
        position: Option<[f64; 3]>,
        /// The laser power (`FS` spindle value) in the report, if it gave one.
        laser_s: Option<f64>,
    },
    /// A line was rejected.
    LineError(LineError),
    /// An alarm.
    Alarm(AlarmReport),
    /// Something worth knowing that does not stop the job.
    Warning {
        /// What.
        text: String,
    },
    /// Time to write the journal.
    Journal(JournalPoint),
    /// The end (always the last event).
    Finished(JobEnd),
}
