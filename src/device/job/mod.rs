//! The job runner: the one library entry point every front end uses (`edgelit send`, `run`,
//! `calibrate`, and the operator page) to put a G-code program on a GRBL controller.
//!
//! [`run`] (opening the link from a `--port` spec) and [`run_job`] (on a link already open) do,
//! in order, and whatever happens end with the laser off (or say it is unknown) and the journal
//! written:
//! 1. **Peripherals** ([`super::interlock`]): when the profile declares them, every interlock and
//!    limit is checked before the first byte goes to the controller (a fault refuses the job with
//!    zero lines sent), relays on, then polled during the job. There is no way through this
//!    module to stream without them.
//! 2. **Pre-flight** ([`preflight`]): connect handshake, machine Idle, `$32`, travel, RX buffer;
//!    on a resume the machine's position against the journal's; optionally check mode (`$C`).
//! 3. **Streaming**: the pure [`Supervisor`] decides (flow control, status polls, stops, the
//!    position watch, journal timing); the thin [`driver`] only moves bytes and time.
//! 4. The **journal** ([`journal`]) and the [`RunReport`], built from the same [`JobEvent`]s a
//!    front end receives on [`RunOptions::events`].
//!
//! Layout: [`model`] (the program followed line by line), [`journal`] (journal and resume plan),
//! [`preflight`], [`supervisor`] (pure), [`watch`] (pure position watch), [`driver`],
//! [`events`] (events, typed stops and refusals), [`progress`] (the CLI's display).

pub mod driver;
pub mod events;
pub mod journal;
pub mod model;
pub mod preflight;
pub mod progress;
pub mod supervisor;
pub mod watch;

pub use events::{AlarmReport, JobEnd, JobEvent, JobOutcome, JournalPoint, LineError, Phase, Refusal, Stop};
pub use journal::{default_journal_path, job_hash, resume_plan, Journal};
pub use model::ModalState;
pub use progress::ProgressStyle;
pub use supervisor::{Control, Supervisor, SupervisorConfig};

use super::conn::{Conn, Talk};
use super::grbl::streamer::{prepare_lines, JobLine, Mode, StreamConfig};
use super::interlock::Interlocks;
use super::link::{Link, LinkSpec, SerialParams};
use crate::error::{Error, Result};
use crate::plan::estimate::estimate;
use crate::profile::Profile;
use crossbeam_channel::{Receiver, Sender};
use glam::DVec3;
use serde::Serialize;
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// How long to wait for the welcome line after opening the port of `profile`'s machine (the
/// [`RunOptions::welcome_timeout`] of every front end): a board whose DTR resets it prints its
/// banner after the bootloader (1-2 s); without that reset no banner is coming, so a short wait
/// before asking with '?' is enough.
pub fn welcome_timeout(profile: &Profile) -> Duration {
    Duration::from_millis(if profile.dtr_on_open { 2500 } else { 600 })
}

/// Options of [`run_job`].
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Flow control.
    pub mode: Mode,
    /// Run the whole job in check mode (`$C`) first; refuse to burn if a line errors.
    pub check: bool,
    /// The journal file (`None`: no journal).
    pub journal: Option<PathBuf>,
    /// The job as named in the journal (a path).
    pub job_label: String,
    /// Resume after the completed line of this journal.
    pub resume: Option<Journal>,
    /// On a resume, skip the check of the machine's position against the journal's (the
    /// operator homed the machine, or knows the position is right).
    pub trust_position: bool,
    /// Status poll period (200 ms = 5 Hz, GRBL's recommended maximum).
    pub status_interval: Duration,
    /// How long to wait for the welcome line after opening.
    pub welcome_timeout: Duration,
    /// Silence (no byte at all, status polls included) after which the link counts as lost.
    pub link_timeout: Duration,
    /// Idle machine with lines in flight and no reply for this long: a reply or line was lost.
    pub reply_timeout: Duration,
    /// Longest wait for a running machine (after a reconnect) to become idle before starting.
    pub idle_wait: Duration,
    /// Progress display.
    pub progress: ProgressStyle,
    /// Operator commands.
    pub control: Option<Receiver<Control>>,
    /// Where every [`JobEvent`] of the stream also goes (a page, a log); never blocks the job.
    pub events: Option<Sender<JobEvent>>,
}

impl Default for RunOptions {
    fn default() -> Self {
        RunOptions {
            mode: Mode::CharacterCounting,
            check: false,
            journal: None,
            job_label: String::new(),
            resume: None,
            trust_position: false,
            status_interval: Duration::from_millis(200),
            welcome_timeout: Duration::from_millis(2500),
            link_timeout: Duration::from_secs(4),
            reply_timeout: Duration::from_secs(10),
            idle_wait: Duration::from_secs(120),
            progress: ProgressStyle::Quiet,
            control: None,
            events: None,
        }
    }
}

/// What [`run_job`] reports; the JSON of `edgelit send`.
#[derive(Debug, Clone, Serialize)]
pub struct RunReport {
    /// How it ended.
    pub outcome: JobOutcome,
    /// Why it did not complete, for the user (the text of `stop` or `refusal`).
    pub reason: Option<String>,
    /// Why a started job stopped, typed (`kind` names it: `door`, `peripheral`, `alarm`, ...).
    pub stop: Option<Stop>,
    /// Why the job was refused before anything moved, typed.
    pub refusal: Option<Refusal>,
    /// Lines written to the controller (resume preamble included).
    pub lines_sent: usize,
    /// Lines answered with `ok` or `error`.
    pub lines_acked: usize,
    /// Job lines streamed in this run (after a resume: those after the journal's line).
    pub lines_total: usize,
    /// Rejected lines.
    pub errors: Vec<LineError>,
    /// Alarms.
    pub alarms: Vec<AlarmReport>,
    /// The machine state at the end (`Idle`, `Alarm`, ...; `unknown` if the link is gone).
    pub state: String,
    /// True unless the job completed.
    pub aborted: bool,
    /// Wall-clock seconds from opening to the end.
    pub seconds: f64,
    /// The journal file, if one was kept.
    pub journal: Option<PathBuf>,
    /// Line bytes written (realtime bytes not included).
    pub bytes_sent: u64,
    /// The most line bytes ever in flight (never above the RX buffer).
    pub max_rx_in_flight: usize,
    /// The RX buffer streamed against, bytes.
    pub rx_buffer: usize,
    /// Flow control used (`count` or `ack`).
    pub mode: String,
    /// Last line of the job file known completed (0: none).
    pub completed_line: usize,
    /// Last reported machine position, mm.
    pub position: Option<[f64; 3]>,
    /// Whether the laser is known off at the end.
    pub laser_off: bool,
    /// Things worth knowing that did not stop the job (setting differences, repaired replies).
    pub warnings: Vec<String>,
    /// Estimated motion time of the streamed lines, s (planner model).
    pub est_seconds: f64,
    /// The in-process mock's summary and burns (only for `--port mock`).
    #[serde(skip)]
    pub mock: Option<mock_device::SessionReport>,
}

/// At most this many warnings are kept in a report.
pub const MAX_WARNINGS: usize = 50;

impl RunReport {
    /// Takes in one event of the stream: the report is the fold of the events.
    pub fn apply(&mut self, ev: &JobEvent) {
        match ev {
            JobEvent::LineError(e) => self.errors.push(e.clone()),
            JobEvent::Alarm(a) => self.alarms.push(a.clone()),
            JobEvent::Warning { text } => {
                if self.warnings.len() < MAX_WARNINGS {
                    self.warnings.push(text.clone());
                }
            }
            JobEvent::Machine { position, .. } => {
                if position.is_some() {
                    self.position = *position;
                }
            }
            JobEvent::Journal(p) => self.completed_line = p.completed_line,
            JobEvent::Finished(end) => {
                self.outcome = end.outcome;
                self.reason = end.stop.as_ref().map(|s| s.to_string());
                self.stop = end.stop.clone();
                self.aborted = end.outcome != JobOutcome::Completed;
                self.laser_off = end.laser_off;
                self.state.clone_from(&end.state);
                self.completed_line = end.completed_line;
                self.lines_sent = end.counts.lines_sent;
                self.lines_acked = end.counts.lines_acked;
                self.bytes_sent = end.counts.bytes_sent;
                self.max_rx_in_flight = end.counts.max_in_flight;
            }
            JobEvent::Phase { .. } | JobEvent::LineAcked { .. } => {}
        }
    }

    fn refuse(&mut self, refusal: Refusal) {
        self.outcome = JobOutcome::Refused;
        self.reason = Some(refusal.to_string());
        self.refusal = Some(refusal);
        self.aborted = true;
    }
}

/// Every line of `job_text` and the lines to stream (the resume plan of `opts.resume`, else all).
/// Errors (exit 2): a line GRBL cannot take, a journal of another job or beyond its end.
fn job_lines(job_text: &str, opts: &RunOptions) -> Result<(Vec<JobLine>, Vec<JobLine>)> {
    let all = prepare_lines(job_text).map_err(|bad| {
        let lines: Vec<String> = bad.iter().map(|b| format!("line {}: {}", b.number, b.reason)).collect();
        Error::input(lines.join("\n"))
    })?;
    let lines = match &opts.resume {
        Some(j) => resume_plan(&all, job_text, j)?,
        None => all.clone(),
    };
    Ok((all, lines))
}

/// Opens `port` with the profile's serial parameters (the in-process mock for
/// [`LinkSpec::Mock`]) and runs the job there: [`run_job`]. Errors as [`run_job`], plus a port
/// that cannot be opened (exit 1, naming it).
pub fn run(job_text: &str, profile: &Profile, port: &LinkSpec, opts: &RunOptions) -> Result<RunReport> {
    // A job that cannot stream, or a journal of another job, is refused before the port opens
    // (opening a serial port resets many controllers).
    job_lines(job_text, opts)?;
    let link = Link::open(port, SerialParams { baud: profile.baud, dtr_on_open: profile.dtr_on_open }, None)?;
    run_job(job_text, profile, link, opts)
}

/// Runs `job_text` on the controller behind `link` for the machine `profile` (see the module
/// doc). Returns the report for every machine-side outcome (completed, refused, stopped,
/// aborted: check [`RunReport::outcome`]); errors only for bad input (a line GRBL cannot take, a
/// journal for another job: exit 2) or a peripherals link that cannot be opened (exit 1). A
/// journal that cannot be written stops the job (the reason says so) and is reported, not raised.
pub fn run_job(job_text: &str, profile: &Profile, link: Link, opts: &RunOptions) -> Result<RunReport> {
    let (all, lines) = job_lines(job_text, opts)?;
    let limits = model::machine_limits(profile);
    let job_model = model::follow(&lines, &ModalState::default(), &limits);
    let rx_buffer = profile.rx_buffer as usize;
    if let Some(l) = lines.iter().find(|l| l.send.len() + 1 > rx_buffer) {
        return Err(Error::input(format!(
            "line {}: {} bytes do not fit the {rx_buffer}-byte RX buffer",
            l.number,
            l.send.len() + 1
        )));
    }
    let est = estimate(&job_model.motions, DVec3::ZERO, &limits);
    let started = Instant::now();
    let mut report = RunReport {
        outcome: JobOutcome::Completed,
        reason: None,
        stop: None,
        refusal: None,
        lines_sent: 0,
        lines_acked: 0,
        lines_total: lines.len(),
        errors: Vec::new(),
        alarms: Vec::new(),
        state: "unknown".into(),
        aborted: false,
        seconds: 0.0,
        journal: opts.journal.clone(),
        bytes_sent: 0,
        max_rx_in_flight: 0,
        rx_buffer,
        mode: match opts.mode {
            Mode::CharacterCounting => "count".into(),
            Mode::SendResponse => "ack".into(),
        },
        completed_line: opts.resume.as_ref().map_or(0, |j| j.completed_line),
        position: None,
        laser_off: true,
        warnings: Vec::new(),
        est_seconds: est.seconds,
        mock: None,
    };
    let mut journal = JournalFile {
        path: opts.journal.clone(),
        journal: Journal {
            job: opts.job_label.clone(),
            job_hash: job_hash(job_text),
            job_lines: all.len(),
            job_bytes: job_text.len(),
            completed_line: report.completed_line,
            acked_line: report.completed_line,
            sent_line: report.completed_line,
            position: None,
            state: "unknown".into(),
            finished: false,
            reason: None,
            suspect_from: None,
        },
    };
    let description = link.description().to_string();
    let (reader, writer, mock) = link.into_parts();

    // 1. The peripherals, before a single byte goes to the controller.
    let (fault_tx, fault_rx) = crossbeam_channel::unbounded();
    let interlocks = match &profile.peripherals {
        Some(cfg) => match Interlocks::start(cfg, fault_tx) {
            Ok(Ok(i)) => Some(i),
            Ok(Err(f)) => {
                report.refuse(Refusal::Interlock {
                    point: f.point.clone(),
                    value: f.value.map(|v| v.to_string()),
                    reason: f.reason.clone(),
                });
                report.seconds = started.elapsed().as_secs_f64();
                drop((reader, writer));
                if let Some(m) = mock {
                    report.mock = m.stop().ok();
                }
                return Ok(report);
            }
            Err(e) => return Err(e),
        },
        None => None,
    };

    let mut conn = Conn::new(reader, writer);
    let mut talk = Talk::new();
    let streamed = (|| -> std::result::Result<(), Refusal> {
        // 2. Pre-flight.
        // [safety] the travel check sees arcs, offsets and relative moves (crate::gcode::bounds).
        let travel = crate::gcode::streamable::motion_bounds(job_text).or(job_model.bounds);
        let pre = preflight::preflight(&mut conn, &mut talk, opts, profile, travel, &description)?;
        report.state = pre.state.clone();
        report.position = pre.position;
        report.warnings.extend(pre.warnings.iter().cloned());
        if let (Some(j), Some(machine), Some(work), false) =
            (&opts.resume, pre.position, pre.work_position, opts.trust_position)
        {
            if let Some(at) = j.position {
                let full = model::follow(&all, &ModalState::default(), &limits);
                let path: Vec<model::LineGeom> = all
                    .iter()
                    .zip(&full.geometry)
                    .filter(|(l, _)| l.number >= j.completed_line && l.number <= j.acked_line.max(j.sent_line))
                    .filter_map(|(_, g)| *g)
                    .collect();
                preflight::check_resume_position(at, machine, work, &path)?;
            }
        }
        if let Some(u) = &job_model.unfollowed {
            report.warnings.push(format!("{u}: a later --resume of this job is refused"));
        }
        if opts.check {
            preflight::check_mode(&mut conn, &mut talk, opts, &lines, profile)?;
        }

        // 3. Streaming under the supervisor.
        let cfg = SupervisorConfig {
            stream: StreamConfig {
                rx_buffer,
                planner_blocks: profile.planner_blocks as usize,
                mode: opts.mode,
                check_mode: false,
                ..StreamConfig::default()
            },
            status_interval: opts.status_interval,
            link_timeout: opts.link_timeout,
            reply_timeout: opts.reply_timeout,
            program_ends_laser_off: job_model.final_state.spindle == "M5",
            completed_before: report.completed_line,
            ..SupervisorConfig::default()
        };
        // The watch follows the real geometry in machine coordinates (see [`watch`]): the
        // controller's stored offsets are read only for a job that switches systems or sets them
        // (`G54`..`G59`, `G10`, `G92.1`); otherwise the offset in force is the report's WCO.
        let mut position_watch = None;
        match watch_start(&mut conn, &mut talk, &pre, &lines) {
            Ok(Some((machine_start, stored))) => match watch::watch_path(&lines, &machine_start) {
                Ok(path) => {
                    if stored {
                        // The static work-area check took every stored offset as zero.
                        preflight::check_stored_offsets(&path, &lines, &machine_start, profile)?;
                    }
                    let first = [machine_start.pos[0], machine_start.pos[1]];
                    position_watch = Some(watch::PositionWatch::new(Some(first), path));
                }
                Err(e) => report.warnings.push(format!("position watch off: {e}")),
            },
            Ok(None) => report
                .warnings
                .push("position watch off: the controller's status reports give no machine position".into()),
            Err(e) => return Err(preflight::lost_or(&conn, &description, e)),
        }
        let clock = Instant::now();
        let mut sup = Supervisor::new(cfg, lines.clone(), Duration::ZERO);
        if let Some(w) = position_watch {
            sup = sup.with_watch(w);
        }
        let mut progress = progress::Progress::new(opts.progress, job_model.cumulative.clone(), est.seconds);
        let _guard = driver::EmergencyGuard::arm(conn.shared_writer());
        let mut sink = |ev: &JobEvent| {
            report.apply(ev);
            progress.on_event(ev);
            if let Some(tx) = &opts.events {
                let _ = tx.send(ev.clone());
            }
        };
        driver::drive(&mut sup, &mut conn, opts.control.as_ref(), Some(&fault_rx), clock, &mut journal, &mut sink);
        Ok(())
    })();
    if let Err(refusal) = streamed {
        if let Refusal::NotIdle { state, .. } = &refusal {
            // Refused before the pre-flight result was kept: the state it refused is the state.
            report.state.clone_from(state);
        }
        report.refuse(refusal);
    }
    if report.stop.as_ref().is_some_and(|s| matches!(s, Stop::LinkLost { .. } | Stop::LinkSilent { .. })) {
        report
            .warnings
            .push(format!("last exchanges: {}", conn.recent.iter().cloned().collect::<Vec<_>>().join(" | ")));
    }

    // 4. The end: peripherals off, journal, mock report.
    if let Some(i) = interlocks {
        if let Err(e) = i.finish() {
            report.warnings.push(e.message.clone());
            if report.outcome == JobOutcome::Completed {
                report.outcome = JobOutcome::Stopped;
                report.aborted = true;
                report.reason = Some(e.message);
            }
        }
    }
    let mut saved = Ok(());
    if report.outcome != JobOutcome::Refused {
        if let Some(path) = &journal.path {
            let j = &mut journal.journal;
            j.finished = report.outcome == JobOutcome::Completed;
            j.reason.clone_from(&report.reason);
            j.state.clone_from(&report.state);
            j.completed_line = report.completed_line;
            if report.position.is_some() {
                j.position = report.position;
            }
            saved = j.save(path);
        }
    }
    report.seconds = started.elapsed().as_secs_f64();
    conn.close();
    if let Some(m) = mock {
        report.mock = m.stop().ok();
    }
    if let Err(e) = saved {
        // The job went through its stop (or completed) first; now say that the journal is not there.
        let what = format!("the journal could not be written: {e}");
        if let Some(r) = &report.reason {
            report.reason = Some(format!("{r}; {what}"));
        }
        report.warnings.push(what);
    }
    Ok(report)
}

/// Where the position watch starts (machine coordinates): the head's machine position from the
/// pre-flight, and the offsets in force: read from the controller (`$#`, `$G`) when `lines`
/// switch systems or set stored offsets, else the pre-flight's WCO as the active `G54` with no
/// `G92` (a `G92` or `G10 L20` in the job is relative to the position, so the split does not
/// matter to them). `Ok(None)`: the reports give no machine position. The flag: the offsets
/// were read from the controller.
fn watch_start(
    conn: &mut Conn,
    talk: &mut Talk,
    pre: &preflight::Preflight,
    lines: &[JobLine],
) -> std::result::Result<Option<(crate::gcode::bounds::MachineStart, bool)>, String> {
    let Some(pos) = pre.position else { return Ok(None) };
    let needs_stored = lines.iter().any(|l| {
        super::grbl::streamer::words(&l.send)
            .iter()
            .any(|(c, v)| *c == 'G' && matches!(v.as_str(), "54" | "55" | "56" | "57" | "58" | "59" | "10" | "92.1"))
    });
    if needs_stored {
        let o = super::settings::read_offsets(conn, talk)?;
        return Ok(Some((
            crate::gcode::bounds::MachineStart { pos, wcs: o.wcs, wcs_offsets: o.wcs_offsets, g92: o.g92 },
            true,
        )));
    }
    let mut start = crate::gcode::bounds::MachineStart::at(pos);
    if let Some(w) = pre.work_position {
        start.wcs_offsets[0] = [pos[0] - w[0], pos[1] - w[1], pos[2] - w[2]];
    }
    Ok(Some((start, false)))
}

/// The journal file as the driver writes it during the stream.
struct JournalFile {
    path: Option<PathBuf>,
    journal: Journal,
}

impl driver::JournalWriter for JournalFile {
    fn write(&mut self, p: &JournalPoint) -> std::result::Result<(), String> {
        let Some(path) = &self.path else { return Ok(()) };
        let j = &mut self.journal;
        j.completed_line = p.completed_line;
        j.acked_line = p.acked_line;
        j.sent_line = p.sent_line;
        if p.position.is_some() {
            j.position = p.position;
        }
        j.state.clone_from(&p.state);
        if p.suspect_from.is_some() {
            j.suspect_from = p.suspect_from;
        }
        j.save(path).map_err(|e| e.message)
    }

    fn path(&self) -> String {
        self.path.as_ref().map_or_else(String::new, |p| p.display().to_string())
    }
}

#[cfg(test)]
mod tests;
