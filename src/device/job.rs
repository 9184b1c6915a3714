//! The job driver: runs a G-code program on a GRBL controller over a [`Link`] around the pure
//! [`Streamer`]. A reader thread turns the link into a `crossbeam-channel` of byte chunks; the
//! driver loop is the one writer (lines, realtime bytes, the status poll at up to 5 Hz), reads
//! operator commands from another channel, keeps the journal and reports progress.
//!
//! [`run_job`] does, in order:
//! 1. **Pre-flight**, before any motion line: waits for the welcome line (if none comes: `?`,
//!    then a soft reset `0x18`; some boards print nothing on open), waits for a running machine to
//!    finish, reads `$$` and `$I`, and refuses (state Alarm, Hold, Door, Check, Sleep; `$32` not the
//!    profile's laser mode; the job outside `$130`/`$131`; an `[OPT:]` RX buffer smaller than the
//!    profile's).
//! 2. Optionally (`check`) the whole job in check mode `$C`, refusing to burn if any line errors.
//! 3. **Streaming** with the profile's RX buffer. On `error:N`, an unreadable reply, a safety
//!    door or an operator stop: feed hold, wait for `Hold:0`, soft reset (keeps the position),
//!    `M5`. On `ALARM:N`: soft reset at once (a critical alarm blocks everything but a reset, so
//!    its silence is not taken for a lost link). A welcome line mid-job: abort, position lost. No
//!    `ok` while status reports keep coming is not a stall; a link that stays silent to status
//!    polls for [`JobOptions::link_timeout`], or reads end of stream, is lost (abort).
//! 4. The **journal** (`JOB.journal.json`): the last line known *completed* and the last
//!    position, written durably (temp file, fsync, rename, directory fsync) as the job goes.
//!    [`resume_plan`] turns it into the lines of a resumed job: laser off, move to the end point
//!    of the completed line, restore units, distance mode, coolant, power mode, S and feed, then
//!    the rest of the job. Segments that were in flight are burned again; none is skipped.

use super::grbl::protocol::{
    alarm_meaning, error_meaning, is_critical_alarm, parse_line, LineSplitter, MachineState, Message,
};
use super::grbl::streamer::{prepare_lines, words, Event, Halt, JobLine, Mode, StreamConfig, Streamer};
use super::link::{is_timeout, Link};
use super::settings::{connect, read_build_info, read_setting_list, require_idle, ConnectTiming};
use crate::error::{Error, Result};
use crate::output::write_atomic;
use crate::plan::estimate::{estimate, MachineLimits, Motion};
use crate::profile::Profile;
use crossbeam_channel::{Receiver, RecvTimeoutError};
use glam::DVec3;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use std::io::{IsTerminal, Read, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// An operator command during a job (Ctrl-C, keys).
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
}

/// How progress is shown.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ProgressStyle {
    /// Nothing.
    Quiet,
    /// A plain line on stderr every few seconds.
    Lines,
    /// An indicatif bar on stderr.
    Bar,
}

impl ProgressStyle {
    /// A bar when stderr is a terminal, plain lines otherwise.
    pub fn auto() -> Self {
        if std::io::stderr().is_terminal() {
            ProgressStyle::Bar
        } else {
            ProgressStyle::Lines
        }
    }
}

/// Options of [`run_job`].
#[derive(Debug, Clone)]
pub struct JobOptions {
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
}

impl Default for JobOptions {
    fn default() -> Self {
        JobOptions {
            mode: Mode::CharacterCounting,
            check: false,
            journal: None,
            job_label: String::new(),
            resume: None,
            status_interval: Duration::from_millis(200),
            welcome_timeout: Duration::from_millis(2500),
            link_timeout: Duration::from_secs(4),
            reply_timeout: Duration::from_secs(10),
            idle_wait: Duration::from_secs(120),
            progress: ProgressStyle::Quiet,
            control: None,
        }
    }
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

/// A line the controller rejected.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LineError {
    /// 1-based line number in the job file (0 for a line the driver added when resuming).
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

/// What [`run_job`] reports; the JSON of `edgelit send`.
#[derive(Debug, Clone, Serialize)]
pub struct JobReport {
    /// How it ended.
    pub outcome: JobOutcome,
    /// Why it did not complete, for the user.
    pub reason: Option<String>,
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

/// The journal of a job: what is known done, durably on disk.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Journal {
    /// The job file as given.
    pub job: String,
    /// FNV-1a 64 of the job text (hex): a journal only resumes the job it was written for.
    pub job_hash: String,
    /// Job lines that are sent (comments and empty lines excluded).
    pub job_lines: usize,
    /// Last line of the file known completed (0: none). Resuming starts after it.
    pub completed_line: usize,
    /// Last line of the file acknowledged (possibly still in the planner when written).
    pub acked_line: usize,
    /// Last reported machine position, mm.
    pub position: Option<[f64; 3]>,
    /// Machine state at the last write.
    pub state: String,
    /// True when the whole job completed.
    pub finished: bool,
    /// Why the job stopped, if it did.
    pub reason: Option<String>,
}

impl Journal {
    /// Reads a journal. Errors (exit 2) name the file.
    pub fn load(path: &Path) -> Result<Journal> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| Error::input(format!("{}: cannot read journal: {e}", path.display())))?;
        serde_json::from_str(&text).map_err(|e| Error::input(format!("{}: not a job journal: {e}", path.display())))
    }

    /// Writes it durably: temp file + fsync + rename, then fsync of the folder.
    pub fn save(&self, path: &Path) -> Result<()> {
        let json = serde_json::to_vec_pretty(self).expect("journal serialises");
        write_atomic(path, |w| w.write_all(&json))?;
        let dir = path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
        if let Ok(d) = std::fs::File::open(dir) {
            let _ = d.sync_all();
        }
        Ok(())
    }
}

/// FNV-1a 64 of `text`, hex.
pub fn job_hash(text: &str) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in text.as_bytes() {
        h ^= *b as u64;
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    format!("{h:016x}")
}

/// The default journal path: `JOB.journal.json` next to the job.
pub fn default_journal_path(job: &Path) -> PathBuf {
    let name = job.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "job".into());
    job.with_file_name(format!("{name}.journal.json"))
}

// ------------------------------------------------------------------------------------------------
// The job model: modal state line by line (bounds, resume, estimate).

/// Modal state of a program after some lines, as far as resuming needs it.
#[derive(Debug, Clone, PartialEq)]
pub struct ModalState {
    /// `G20` or `G21`.
    pub units: &'static str,
    /// True under `G91`.
    pub relative: bool,
    /// `G0`, `G1`, `G2`, `G3` or `G80`.
    pub motion: String,
    /// `M3`, `M4` or `M5`.
    pub spindle: &'static str,
    /// Last S.
    pub s: f64,
    /// Last F (None: never set).
    pub feed: Option<f64>,
    /// Mist (`M7`) and flood (`M8`) on.
    pub coolant: (bool, bool),
    /// Position in program coordinates (the program's units).
    pub position: [f64; 3],
}

impl Default for ModalState {
    fn default() -> Self {
        ModalState {
            units: "G21",
            relative: false,
            motion: "G0".into(),
            spindle: "M5",
            s: 0.0,
            feed: None,
            coolant: (false, false),
            position: [0.0; 3],
        }
    }
}

/// What one line did to the modal state.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Step {
    moved: bool,
    sync: bool,
}

impl ModalState {
    /// Applies one compacted line. Errors name what the driver cannot follow (coordinate offsets
    /// that would make a resume position wrong).
    fn apply(&mut self, send: &str) -> std::result::Result<Step, String> {
        if send.starts_with('$') {
            return Ok(Step { moved: false, sync: false });
        }
        let ws = words(send);
        let mut target = self.position;
        let mut axis = false;
        let mut sync = false;
        let mut nonmodal_axes = false;
        for (l, v) in &ws {
            let num = || v.parse::<f64>().map_err(|_| format!("{l}{v}: not a number"));
            match (l, v.as_str()) {
                ('G', "20") => self.units = "G20",
                ('G', "21") => self.units = "G21",
                ('G', "90") => self.relative = false,
                ('G', "91") => self.relative = true,
                ('G', g @ ("0" | "1" | "2" | "3" | "80")) => self.motion = format!("G{g}"),
                ('G', g @ ("92" | "92.1" | "10" | "28" | "30" | "53" | "54" | "55" | "56" | "57" | "58" | "59")) => {
                    if !matches!(g, "54") {
                        return Err(format!(
                            "G{g} (coordinate offsets and homing moves are not followed by the journal)"
                        ));
                    }
                    nonmodal_axes = matches!(g, "28" | "30" | "92" | "10");
                }
                ('M', "3") => {
                    sync |= self.spindle != "M3";
                    self.spindle = "M3"
                }
                ('M', "4") => {
                    sync |= self.spindle != "M4";
                    self.spindle = "M4"
                }
                ('M', "5") | ('M', "2") | ('M', "30") => {
                    sync |= self.spindle != "M5";
                    self.spindle = "M5"
                }
                ('M', "7") => {
                    sync = true;
                    self.coolant.0 = true
                }
                ('M', "8") => {
                    sync = true;
                    self.coolant.1 = true
                }
                ('M', "9") => {
                    sync = true;
                    self.coolant = (false, false)
                }
                ('S', _) => self.s = num()?,
                ('F', _) => self.feed = Some(num()?),
                ('X' | 'Y' | 'Z', _) => {
                    let a = (*l as u8 - b'X') as usize;
                    let value = num()?;
                    target[a] = if self.relative { target[a] + value } else { value };
                    axis = true;
                }
                _ => {}
            }
        }
        if nonmodal_axes {
            return Ok(Step { moved: false, sync });
        }
        let moved = axis && self.motion != "G80";
        if moved {
            self.position = target;
        }
        Ok(Step { moved, sync })
    }

    /// Lines that bring a freshly reset controller to this state, laser off during the move.
    pub fn restore_lines(&self) -> Vec<String> {
        let f = |v: f64| format!("{v:.3}");
        let p = self.position;
        let mut out =
            vec!["M5S0".to_string(), format!("{}G90", self.units), format!("G0X{}Y{}Z{}", f(p[0]), f(p[1]), f(p[2]))];
        if self.relative {
            out.push("G91".into());
        }
        if self.coolant.0 {
            out.push("M7".into());
        }
        if self.coolant.1 {
            out.push("M8".into());
        }
        let s = f(self.s).trim_end_matches('0').trim_end_matches('.').to_string();
        let s = if s.is_empty() { "0".to_string() } else { s };
        if self.spindle == "M5" {
            out.push(format!("S{s}"));
        } else {
            out.push(format!("{}S{s}", self.spindle));
        }
        match (self.motion.as_str(), self.feed) {
            ("G1" | "G2" | "G3", Some(feed)) => out.push(format!("G1F{}", f(feed))),
            (_, Some(feed)) => out.push(format!("G0F{}", f(feed))),
            _ => {}
        }
        out
    }
}

/// A program followed line by line: bounds, planner motions, naive time per line.
#[derive(Debug, Clone)]
struct JobModel {
    bounds: Option<[f64; 4]>,
    motions: Vec<Motion>,
    /// Cumulative length/feed seconds after each line (for progress).
    cumulative: Vec<f64>,
    final_state: ModalState,
    /// The first line the model cannot follow (coordinate offsets): bounds and resume are unsure.
    unfollowed: Option<String>,
}

fn follow(lines: &[JobLine], start: &ModalState, limits: &MachineLimits) -> JobModel {
    let mut st = start.clone();
    let mut bounds: Option<[f64; 4]> = None;
    let mut motions = Vec::new();
    let mut cumulative = Vec::with_capacity(lines.len());
    let mut total = 0.0;
    let mut unfollowed = None;
    let mm = |st: &ModalState, v: f64| if st.units == "G20" { v * 25.4 } else { v };
    for l in lines {
        let before = st.position;
        let step = match st.apply(&l.send) {
            Ok(step) => step,
            Err(e) => {
                unfollowed.get_or_insert(format!("line {}: {e}", l.number));
                Step { moved: false, sync: false }
            }
        };
        if step.sync {
            motions.push(Motion::Sync);
        }
        if step.moved {
            let p = st.position;
            for q in [before, p] {
                let (x, y) = (mm(&st, q[0]), mm(&st, q[1]));
                bounds = Some(match bounds {
                    None => [x, y, x, y],
                    Some(b) => [b[0].min(x), b[1].min(y), b[2].max(x), b[3].max(y)],
                });
            }
            let to = DVec3::new(mm(&st, p[0]), mm(&st, p[1]), mm(&st, p[2]));
            let rapid = st.motion == "G0";
            let feed = if rapid { None } else { st.feed.map(|f| mm(&st, f)) };
            motions.push(Motion::Line { to, feed_mm_min: feed });
            let d = DVec3::from_array(p.map(|v| mm(&st, v))) - DVec3::from_array(before.map(|v| mm(&st, v)));
            let speed = feed.unwrap_or(limits.max_rate_mm_min[0]).max(1.0) / 60.0;
            total += d.length() / speed;
        }
        cumulative.push(total);
    }
    JobModel { bounds, motions, cumulative, final_state: st, unfollowed }
}

/// The lines to stream when resuming after `journal`'s completed line, and the file line number
/// each stands for: the restore preamble (numbered as the completed line) then the rest.
/// Errors (exit 2): the journal is for another job, or the job uses offsets the journal cannot follow.
pub fn resume_plan(all: &[JobLine], job_text: &str, journal: &Journal) -> Result<Vec<JobLine>> {
    if journal.job_hash != job_hash(job_text) {
        return Err(Error::input(format!(
            "--resume: the journal was written for another version of {} (hash {} ≠ {})",
            journal.job,
            journal.job_hash,
            job_hash(job_text)
        )));
    }
    let done = journal.completed_line;
    let mut state = ModalState::default();
    for l in all.iter().take_while(|l| l.number <= done) {
        state.apply(&l.send).map_err(|e| Error::input(format!("--resume: line {}: {e}", l.number)))?;
    }
    let mut out: Vec<JobLine> = state
        .restore_lines()
        .into_iter()
        .map(|send| JobLine {
            number: done,
            text: format!("(resume) {send}"),
            kind: super::grbl::streamer::classify(&send),
            send,
        })
        .collect();
    out.extend(all.iter().filter(|l| l.number > done).cloned());
    Ok(out)
}

// ------------------------------------------------------------------------------------------------
// The connection: reader thread + the one writer.

enum Incoming {
    Bytes(Vec<u8>),
    Closed(String),
}

pub(super) struct Conn {
    writer: Box<dyn Write + Send>,
    rx: Receiver<Incoming>,
    stop_reader: Arc<AtomicBool>,
    reader: Option<JoinHandle<()>>,
    last_rx: Instant,
    pub(super) lost: Option<String>,
    /// The last exchanged lines, for diagnosis.
    recent: VecDeque<String>,
}

const RECENT_LINES: usize = 40;

impl Conn {
    pub(super) fn new(mut reader: Box<dyn Read + Send>, writer: Box<dyn Write + Send>) -> Conn {
        let (tx, rx) = crossbeam_channel::unbounded();
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let handle = std::thread::Builder::new()
            .name("grbl-reader".into())
            .spawn(move || {
                let mut buf = vec![0u8; 4096];
                while !flag.load(Ordering::Relaxed) {
                    match reader.read(&mut buf) {
                        Ok(0) => {
                            let _ = tx.send(Incoming::Closed("end of stream".into()));
                            return;
                        }
                        Ok(n) => {
                            if tx.send(Incoming::Bytes(buf[..n].to_vec())).is_err() {
                                return;
                            }
                        }
                        Err(e) if is_timeout(&e) => {}
                        Err(e) => {
                            let _ = tx.send(Incoming::Closed(e.to_string()));
                            return;
                        }
                    }
                }
            })
            .expect("spawn reader thread");
        Conn {
            writer,
            rx,
            stop_reader: stop,
            reader: Some(handle),
            last_rx: Instant::now(),
            lost: None,
            recent: VecDeque::new(),
        }
    }

    fn note(&mut self, dir: &str, bytes: &[u8]) {
        let text: String = bytes
            .iter()
            .map(|&b| match b {
                b'\n' => "\\n".to_string(),
                b'\r' => "\\r".to_string(),
                0x20..=0x7e => (b as char).to_string(),
                _ => format!("\\x{b:02x}"),
            })
            .collect();
        self.recent.push_back(format!("{dir} {text}"));
        while self.recent.len() > RECENT_LINES {
            self.recent.pop_front();
        }
    }

    /// Writes everything; a failure marks the link lost.
    pub(super) fn write(&mut self, bytes: &[u8]) {
        if bytes.is_empty() || self.lost.is_some() {
            return;
        }
        self.note(">", bytes);
        if let Err(e) = self.writer.write_all(bytes).and_then(|()| self.writer.flush()) {
            self.lost = Some(format!("write failed: {e}"));
        }
    }

    /// Waits up to `timeout` for bytes.
    pub(super) fn recv(&mut self, timeout: Duration) -> Option<Vec<u8>> {
        if self.lost.is_some() {
            std::thread::sleep(timeout.min(Duration::from_millis(5)));
            return None;
        }
        match self.rx.recv_timeout(timeout) {
            Ok(Incoming::Bytes(b)) => {
                self.last_rx = Instant::now();
                self.note("<", &b);
                Some(b)
            }
            Ok(Incoming::Closed(why)) => {
                self.lost = Some(why);
                None
            }
            Err(RecvTimeoutError::Timeout) => None,
            Err(RecvTimeoutError::Disconnected) => {
                self.lost = Some("reader stopped".into());
                None
            }
        }
    }

    pub(super) fn close(mut self) {
        self.stop_reader.store(true, Ordering::Relaxed);
        if let Some(h) = self.reader.take() {
            let _ = h.join();
        }
    }
}

/// Request/response over the connection before streaming (pre-flight, check mode switch).
pub(super) struct Talk {
    splitter: LineSplitter,
}

impl Talk {
    /// A talk with an empty line buffer.
    pub(super) fn new() -> Talk {
        Talk { splitter: LineSplitter::new() }
    }

    /// Reads messages until `done` says stop or `timeout` passes; returns what was read and
    /// whether `done` was satisfied.
    pub(super) fn read_until(
        &mut self,
        conn: &mut Conn,
        timeout: Duration,
        mut done: impl FnMut(&Message) -> bool,
    ) -> (Vec<Message>, bool) {
        let end = Instant::now() + timeout;
        let mut got = Vec::new();
        while Instant::now() < end && conn.lost.is_none() {
            let Some(bytes) = conn.recv(Duration::from_millis(10).min(end.saturating_duration_since(Instant::now())))
            else {
                continue;
            };
            for line in self.splitter.push(&bytes) {
                let m = parse_line(&line);
                let stop = done(&m);
                got.push(m);
                if stop {
                    return (got, true);
                }
            }
        }
        (got, false)
    }

    /// Sends a command line and collects messages up to its `ok`/`error`.
    pub(super) fn command(
        &mut self,
        conn: &mut Conn,
        line: &str,
        timeout: Duration,
    ) -> std::result::Result<Vec<Message>, String> {
        conn.write(format!("{line}\n").as_bytes());
        let (msgs, ok) =
            self.read_until(conn, timeout, |m| matches!(m, Message::Ok | Message::Error(_) | Message::Alarm(_)));
        if !ok {
            return Err(format!("no reply to {line} within {:.1} s", timeout.as_secs_f64()));
        }
        match msgs.last() {
            Some(Message::Error(c)) => Err(format!("{line} answered error:{c} ({})", error_meaning(*c))),
            Some(Message::Alarm(c)) => Err(format!("{line} answered ALARM:{c} ({})", alarm_meaning(*c))),
            _ => Ok(msgs),
        }
    }

    /// Polls `?` until a status report arrives.
    pub(super) fn status(&mut self, conn: &mut Conn, timeout: Duration) -> Option<super::grbl::Status> {
        let end = Instant::now() + timeout;
        while Instant::now() < end && conn.lost.is_none() {
            conn.write(b"?");
            let (msgs, ok) = self.read_until(conn, Duration::from_millis(250), |m| matches!(m, Message::Status(_)));
            if ok {
                if let Some(Message::Status(s)) = msgs.into_iter().last() {
                    return Some(s);
                }
            }
        }
        None
    }
}

// ------------------------------------------------------------------------------------------------
// The driver.

/// What pre-flight learned.
#[derive(Debug, Default)]
struct Preflight {
    warnings: Vec<String>,
}

fn machine_limits(profile: &Profile) -> MachineLimits {
    let z = crate::gcode::JobSettings::default();
    MachineLimits {
        max_rate_mm_min: [profile.max_rate_mm_min[0], profile.max_rate_mm_min[1], z.z_max_rate_mm_min],
        accel_mm_s2: [profile.accel_mm_s2[0], profile.accel_mm_s2[1], z.z_accel_mm_s2],
        junction_deviation_mm: profile.junction_deviation_mm,
        planner_blocks: profile.planner_blocks as usize,
    }
}

struct Run<'a> {
    conn: Conn,
    talk: Talk,
    opts: &'a JobOptions,
    report: JobReport,
    started: Instant,
}

/// A refusal with nothing moved.
fn refused(run: &mut Run<'_>, reason: String) {
    run.report.outcome = JobOutcome::Refused;
    run.report.reason = Some(reason);
    run.report.aborted = true;
}

/// Runs `job_text` on the controller behind `link` for the machine `profile` (see the module
/// doc). Returns the report for every machine-side outcome (completed, refused, stopped,
/// aborted: check [`JobReport::outcome`]); errors only for bad input (a line GRBL cannot take, a
/// journal for another job: exit 2) or a journal that cannot be written.
pub fn run_job(job_text: &str, profile: &Profile, link: Link, opts: &JobOptions) -> Result<JobReport> {
    let all = prepare_lines(job_text).map_err(|bad| {
        let lines: Vec<String> = bad.iter().map(|b| format!("line {}: {}", b.number, b.reason)).collect();
        Error::input(lines.join("\n"))
    })?;
    let lines = match &opts.resume {
        Some(j) => resume_plan(&all, job_text, j)?,
        None => all.clone(),
    };
    let limits = machine_limits(profile);
    let start_state = ModalState::default();
    let model = follow(&lines, &start_state, &limits);
    let rx_buffer = profile.rx_buffer as usize;
    if let Some(l) = lines.iter().find(|l| l.send.len() + 1 > rx_buffer) {
        return Err(Error::input(format!(
            "line {}: {} bytes do not fit the {rx_buffer}-byte RX buffer",
            l.number,
            l.send.len() + 1
        )));
    }
    let est = estimate(&model.motions, DVec3::ZERO, &limits);
    let description = link.description().to_string();
    let (reader, writer, mock) = link.into_parts();
    let mut run = Run {
        conn: Conn::new(reader, writer),
        talk: Talk::new(),
        opts,
        started: Instant::now(),
        report: JobReport {
            outcome: JobOutcome::Completed,
            reason: None,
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
        },
    };
    let mut journal = Journal {
        job: opts.job_label.clone(),
        job_hash: job_hash(job_text),
        job_lines: all.len(),
        completed_line: run.report.completed_line,
        acked_line: run.report.completed_line,
        position: None,
        state: "unknown".into(),
        finished: false,
        reason: None,
    };
    let result = (|| -> Result<()> {
        // [safety] the travel check sees arcs, offsets and relative moves (crate::gcode::bounds).
        let bounds = crate::gcode::streamable::motion_bounds(job_text).or(model.bounds);
        let pre = match preflight(&mut run, profile, bounds, &description) {
            Ok(p) => p,
            Err(reason) => {
                refused(&mut run, reason);
                return Ok(());
            }
        };
        run.report.warnings.extend(pre.warnings);
        if let Some(u) = &model.unfollowed {
            run.report.warnings.push(format!("{u}: the travel check and a later --resume cannot rely on positions"));
        }
        if opts.check {
            if let Err(reason) = check_mode(&mut run, &lines, profile) {
                refused(&mut run, reason);
                return Ok(());
            }
        }
        stream(&mut run, lines.clone(), profile, &mut journal, &model)
    })();
    if let Some(path) = &opts.journal {
        if run.report.outcome != JobOutcome::Refused {
            journal.finished = run.report.outcome == JobOutcome::Completed;
            journal.reason = run.report.reason.clone();
            journal.state = run.report.state.clone();
            if run.report.position.is_some() {
                journal.position = run.report.position;
            }
            journal.save(path)?;
        }
    }
    run.report.seconds = run.started.elapsed().as_secs_f64();
    run.conn.close();
    if let Some(m) = mock {
        run.report.mock = m.stop().ok();
    }
    result?;
    Ok(run.report)
}

/// Pre-flight (module doc, step 1). `Err` is the refusal reason.
fn preflight(
    run: &mut Run<'_>,
    profile: &Profile,
    bounds: Option<[f64; 4]>,
    link: &str,
) -> std::result::Result<Preflight, String> {
    let opts = run.opts;
    let mut pre = Preflight::default();
    let timing = ConnectTiming { welcome: opts.welcome_timeout, idle_wait: opts.idle_wait, poll: opts.status_interval };
    let connected = connect(&mut run.conn, &mut run.talk, timing, profile.baud, link)?;
    let state = connected.status.state.expect("parsed status has a state");
    run.report.state = state.name();
    run.report.position = connected.status.machine_position(None);
    require_idle(state, connected.alarm_lock, "send again")?;
    let settings = read_setting_list(&mut run.conn, &mut run.talk)?;
    let get = |n: u32| settings.get(&n).copied();
    match get(32) {
        Some(v) if (v != 0.0) != profile.laser_mode => {
            return Err(format!(
                "$32={} but profile {} expects laser mode {}: {}",
                v,
                profile.name,
                if profile.laser_mode { "on ($32=1)" } else { "off ($32=0)" },
                if profile.laser_mode {
                    "without laser mode GRBL stops at every power change and burns the corners; send $32=1 first"
                } else {
                    "set $32=0 or use a laser profile"
                }
            ));
        }
        Some(_) => {}
        None => return Err("the controller's $$ has no $32 (laser mode): not a GRBL 1.1 laser controller?".into()),
    }
    if let (Some(b), Some(w), Some(h)) = (bounds, get(130), get(131)) {
        let mut over = Vec::new();
        if b[0] < -1e-6 {
            over.push(format!("X down to {:.3} mm (below 0)", b[0]));
        }
        if b[1] < -1e-6 {
            over.push(format!("Y down to {:.3} mm (below 0)", b[1]));
        }
        if b[2] > w + 1e-6 {
            over.push(format!("X up to {:.3} mm (beyond $130={w})", b[2]));
        }
        if b[3] > h + 1e-6 {
            over.push(format!("Y up to {:.3} mm (beyond $131={h})", b[3]));
        }
        if !over.is_empty() {
            return Err(format!("the job leaves the machine's travel: {}", over.join(", ")));
        }
    }
    for (n, want) in profile.expected_settings() {
        if matches!(n, 32 | 130 | 131) {
            continue;
        }
        if let Some(v) = get(n) {
            if (v - want).abs() > 1e-6 * want.abs().max(1.0) {
                pre.warnings.push(format!("${n}={v} on the controller, {want} in profile {}", profile.name));
            }
        }
    }
    let opt = read_build_info(&mut run.conn, &mut run.talk)?.options.map(|(_, _, rx_bytes)| rx_bytes);
    match opt {
        Some(rx) if rx < profile.rx_buffer => {
            return Err(format!(
                "the controller's RX buffer is {rx} bytes ([OPT:] of $I) but profile {} streams against {}: \
                 it would overrun; set rx_buffer = {rx} in the profile",
                profile.name, profile.rx_buffer
            ));
        }
        Some(_) => {}
        None => pre
            .warnings
            .push(format!("no [OPT:] in $I: RX buffer of {} bytes taken from the profile", profile.rx_buffer)),
    }
    Ok(pre)
}

/// The job in check mode (`$C`); `Err` lists every line that errors.
fn check_mode(run: &mut Run<'_>, lines: &[JobLine], profile: &Profile) -> std::result::Result<(), String> {
    run.talk.command(&mut run.conn, "$C", Duration::from_secs(3)).map_err(|e| format!("entering check mode: {e}"))?;
    let cfg = StreamConfig {
        rx_buffer: profile.rx_buffer as usize,
        planner_blocks: profile.planner_blocks as usize,
        mode: run.opts.mode,
        check_mode: true,
    };
    let mut st = Streamer::new(cfg, lines.to_vec());
    let mut errors = Vec::new();
    let mut trouble = None;
    let mut last_reply = Instant::now();
    while !st.all_acked() {
        let out = st.take_output();
        run.conn.write(&out);
        if let Some(b) = run.conn.recv(Duration::from_millis(10)) {
            st.on_bytes(&b);
            last_reply = Instant::now();
        }
        while let Some(ev) = st.poll_event() {
            match ev {
                Event::Rejected { index, code } => errors.push((index, code)),
                Event::Alarm(c) => trouble = Some(format!("ALARM:{c} in check mode ({})", alarm_meaning(c))),
                Event::Reset(_) => trouble = Some("the controller reset during check mode".into()),
                Event::Unreadable(t) => trouble = Some(format!("unreadable reply {t:?} in check mode")),
                _ => {}
            }
        }
        if let Some(why) = &run.conn.lost {
            return Err(format!("link lost during check mode: {why}"));
        }
        if trouble.is_some() || last_reply.elapsed() > run.opts.reply_timeout {
            break;
        }
    }
    // Leaving check mode resets the controller (welcome line), which also flushes anything left.
    run.conn.write(b"$C\n");
    let (_, ok) = run.talk.read_until(&mut run.conn, Duration::from_secs(3), |m| matches!(m, Message::Welcome(_)));
    if let Some(t) = trouble {
        return Err(t);
    }
    if !ok {
        return Err("no welcome line after leaving check mode".into());
    }
    if !st.all_acked() {
        return Err(format!("check mode: no reply for {:.0} s", run.opts.reply_timeout.as_secs_f64()));
    }
    if !errors.is_empty() {
        let list: Vec<String> = errors
            .iter()
            .map(|&(i, c)| {
                format!("line {}: {} -> error:{c} ({})", lines[i].number, lines[i].text.trim(), error_meaning(c))
            })
            .collect();
        return Err(format!("check mode found {} bad line(s), nothing burned:\n{}", errors.len(), list.join("\n")));
    }
    Ok(())
}

/// Shows progress on stderr.
struct Progress {
    style: ProgressStyle,
    bar: Option<indicatif::ProgressBar>,
    last_line: Instant,
    total_weight: f64,
    est_seconds: f64,
}

impl Progress {
    fn new(style: ProgressStyle, lines: usize, model: &JobModel, est_seconds: f64) -> Progress {
        let bar = (style == ProgressStyle::Bar).then(|| {
            let b = indicatif::ProgressBar::new(lines as u64);
            let s = indicatif::ProgressStyle::with_template("{bar:30.cyan/blue} {pos}/{len} lines {percent:>3}% {msg}")
                .expect("valid template");
            b.set_style(s);
            b
        });
        Progress {
            style,
            bar,
            last_line: Instant::now(),
            total_weight: model.cumulative.last().copied().unwrap_or(0.0),
            est_seconds,
        }
    }

    /// Time left from the estimate, scaled by how the job is actually going.
    fn time_left(&self, done_weight: f64, elapsed: f64) -> Option<f64> {
        if self.total_weight <= 0.0 {
            return None;
        }
        let frac = (done_weight / self.total_weight).clamp(0.0, 1.0);
        let mut left = self.est_seconds * (1.0 - frac);
        if frac > 0.05 && elapsed > 2.0 {
            let expected_elapsed = self.est_seconds * frac;
            if expected_elapsed > 0.0 {
                left *= (elapsed / expected_elapsed).clamp(0.2, 5.0);
            }
        }
        Some(left)
    }

    fn update(&mut self, acked: usize, total: usize, state: &str, done_weight: f64, elapsed: f64) {
        let left = self.time_left(done_weight, elapsed).map(|s| format!(", {:.0} s left", s)).unwrap_or_default();
        match self.style {
            ProgressStyle::Quiet => {}
            ProgressStyle::Bar => {
                if let Some(b) = &self.bar {
                    b.set_position(acked as u64);
                    b.set_message(format!("{state}{left}"));
                }
            }
            ProgressStyle::Lines => {
                if self.last_line.elapsed() >= Duration::from_secs(5) {
                    self.last_line = Instant::now();
                    let pct = if total == 0 { 100.0 } else { 100.0 * acked as f64 / total as f64 };
                    eprintln!("send: {acked}/{total} lines ({pct:.0}%), {state}{left}");
                }
            }
        }
    }

    fn finish(&mut self) {
        if let Some(b) = self.bar.take() {
            b.finish_and_clear();
        }
    }
}

/// Why the stream loop ended and what to do.
enum Ending {
    Done,
    /// Controlled stop: hold, reset, laser off.
    Stop(String),
    /// Critical or plain alarm: reset at once.
    AlarmReset(String),
    /// Immediate reset requested.
    Reset(String),
    /// Nothing to do but report (link lost, controller reset itself).
    Abort(String),
}

fn stream(
    run: &mut Run<'_>,
    lines: Vec<JobLine>,
    profile: &Profile,
    journal: &mut Journal,
    model: &JobModel,
) -> Result<()> {
    let opts = run.opts;
    let cfg = StreamConfig {
        rx_buffer: profile.rx_buffer as usize,
        planner_blocks: profile.planner_blocks as usize,
        mode: opts.mode,
        check_mode: false,
    };
    let mut st = Streamer::new(cfg, lines);
    let mut progress = Progress::new(opts.progress, st.lines().len(), model, run.report.est_seconds);
    let mut last_poll = Instant::now() - opts.status_interval;
    let mut last_journal = Instant::now();
    let mut journaled_completed = journal.completed_line;
    let mut last_response = Instant::now();
    let mut acked_before = 0;
    let mut state = MachineState::Idle;
    let mut paused = false;
    let mut resets_before_reset = 0;
    let ending = loop {
        if let Some(rx) = &opts.control {
            while let Ok(c) = rx.try_recv() {
                match c {
                    Control::Pause if !paused => {
                        paused = true;
                        st.realtime(b'!');
                    }
                    Control::Resume if paused => {
                        paused = false;
                        st.realtime(b'~');
                    }
                    Control::Stop => st.stop(),
                    Control::Reset => {
                        resets_before_reset = st.resets();
                        st.expect_reset();
                        st.realtime(0x18);
                    }
                    _ => {}
                }
            }
        }
        if last_poll.elapsed() >= opts.status_interval {
            st.realtime(b'?');
            last_poll = Instant::now();
        }
        let out = st.take_output();
        let reset_sent = out.contains(&0x18);
        run.conn.write(&out);
        if let Some(b) = run.conn.recv(Duration::from_millis(5)) {
            st.on_bytes(&b);
        }
        let mut ending = None;
        while let Some(ev) = st.poll_event() {
            match ev {
                Event::Acked { .. } => last_response = Instant::now(),
                Event::DamagedOk(t) => {
                    last_response = Instant::now();
                    run.report
                        .warnings
                        .push(format!("damaged reply {t:?} read as ok (no other reply is 2 characters)"));
                }
                Event::Rejected { index, code } => {
                    last_response = Instant::now();
                    let l = &st.lines()[index];
                    run.report.errors.push(LineError {
                        line: l.number,
                        text: l.text.trim().to_string(),
                        code,
                        meaning: error_meaning(code).to_string(),
                    });
                }
                Event::Alarm(code) => {
                    run.report.alarms.push(AlarmReport {
                        code,
                        meaning: alarm_meaning(code).to_string(),
                        critical: is_critical_alarm(code),
                    });
                }
                Event::Status(s) => {
                    if let Some(x) = s.state {
                        state = x;
                    }
                }
                Event::Reset(_) if reset_sent || matches!(st.halt(), Some(Halt::Requested)) => {}
                Event::Noise(t) => run.report.warnings.push(format!("ignored a damaged status or message line {t:?}")),
                Event::Stray(t) => run.report.warnings.push(format!("reply {t:?} with no line in flight")),
                _ => {}
            }
            if run.report.warnings.len() > 50 {
                run.report.warnings.truncate(50);
            }
        }
        if st.lines_acked() != acked_before {
            acked_before = st.lines_acked();
            last_response = Instant::now();
        }
        // Policy on what the streamer saw.
        if let Some(h) = st.halt() {
            ending = Some(match h {
                Halt::Error { index, code } => {
                    let l = &st.lines()[*index];
                    Ending::Stop(format!(
                        "line {}: {} -> error:{code} ({})",
                        l.number,
                        l.text.trim(),
                        error_meaning(*code)
                    ))
                }
                Halt::Alarm(code) => Ending::AlarmReset(format!("ALARM:{code}: {}", alarm_meaning(*code))),
                Halt::Reset => Ending::Abort(
                    "the controller reset itself mid-job (welcome line): position lost; re-home ($H) before resuming"
                        .into(),
                ),
                Halt::Unreadable(t) => Ending::Stop(format!(
                    "unreadable reply {t:?} (line noise?): which line it answered is unknown, so the stream stopped"
                )),
                Halt::Requested => Ending::Stop("stopped by the operator".into()),
            });
        }
        if reset_sent {
            ending = Some(Ending::Reset("immediate reset by the operator (Ctrl-C twice)".into()));
        }
        if matches!(state, MachineState::Door(_)) && ending.is_none() {
            st.stop();
            ending = Some(Ending::Stop("safety door opened".into()));
        }
        if ending.is_none() {
            if let Some(why) = &run.conn.lost {
                ending = Some(Ending::Abort(format!("link lost: {why}")));
            } else if run.conn.last_rx.elapsed() > opts.link_timeout {
                ending = Some(Ending::Abort(format!(
                    "link lost: no reply to status polls for {:.1} s",
                    opts.link_timeout.as_secs_f64()
                )));
            } else if state == MachineState::Idle
                && st.in_flight_lines() > 0
                && !paused
                && last_response.elapsed() > opts.reply_timeout
            {
                st.stop();
                ending = Some(Ending::Stop(format!(
                    "controller idle with {} line(s) in flight and no reply for {:.0} s: a reply or a line was lost",
                    st.in_flight_lines(),
                    opts.reply_timeout.as_secs_f64()
                )));
            } else if st.all_acked() && st.all_completed() {
                ending = Some(Ending::Done);
            }
        }
        // Journal and progress.
        let completed_line = st.completed().map_or(journal.completed_line, |i| st.lines()[i].number);
        run.report.completed_line = completed_line;
        run.report.position = st.last_position().or(run.report.position);
        if completed_line != journaled_completed && last_journal.elapsed() >= Duration::from_millis(250) {
            if let Some(path) = &opts.journal {
                journal.completed_line = completed_line;
                journal.acked_line =
                    st.lines_acked().checked_sub(1).map_or(journal.acked_line, |i| st.lines()[i].number);
                journal.position = run.report.position;
                journal.state = state.name();
                journal.save(path)?;
            }
            journaled_completed = completed_line;
            last_journal = Instant::now();
        }
        let done_weight = st.lines_acked().checked_sub(1).map_or(0.0, |i| model.cumulative[i]);
        progress.update(
            st.lines_acked(),
            st.lines().len(),
            &state.name(),
            done_weight,
            run.started.elapsed().as_secs_f64(),
        );
        if let Some(e) = ending {
            break e;
        }
    };
    progress.finish();
    journal.completed_line = run.report.completed_line;
    journal.acked_line = st.lines_acked().checked_sub(1).map_or(journal.acked_line, |i| st.lines()[i].number);
    let reason = match ending {
        Ending::Done => None,
        Ending::Stop(why) => {
            controlled_stop(run, &mut st, true);
            run.report.outcome = JobOutcome::Stopped;
            Some(why)
        }
        Ending::AlarmReset(why) => {
            controlled_stop(run, &mut st, false);
            run.report.outcome = JobOutcome::Stopped;
            Some(why)
        }
        Ending::Reset(why) => {
            // The 0x18 already went out; wait for the banner and switch the laser off.
            after_reset(run, &mut st, resets_before_reset);
            run.report.outcome = JobOutcome::Stopped;
            Some(why)
        }
        Ending::Abort(why) => {
            run.report.outcome = JobOutcome::Aborted;
            if run.conn.lost.is_some() {
                // The controller finishes what it buffered; M4 power drops to zero when it stops.
                run.report.laser_off = false;
            } else {
                // It reset itself: the reset switched the spindle off; confirm with M5.
                after_banner(run, &mut st);
            }
            Some(why)
        }
    };
    if reason.is_none() {
        // Every exit path ends with the laser off: the program's own M5 or ours.
        if model.final_state.spindle != "M5" {
            let _ = run.talk.command(&mut run.conn, "M5", Duration::from_secs(5));
            run.report.warnings.push("the program did not end with M5: sent M5".into());
        }
        run.report.state = "Idle".into();
    } else if run.conn.lost.is_none() {
        run.report.state = run
            .talk
            .status(&mut run.conn, Duration::from_secs(1))
            .and_then(|s| s.state)
            .map_or("unknown".into(), |s| s.name());
    } else {
        run.report.state = "unknown".into();
    }
    run.report.aborted = reason.is_some();
    if let Some(why) = &reason {
        if run.conn.lost.is_some() {
            run.report
                .warnings
                .push(format!("last exchanges: {}", run.conn.recent.iter().cloned().collect::<Vec<_>>().join(" | ")));
        }
        run.report.reason = Some(why.clone());
    }
    run.report.lines_sent = st.lines_sent();
    run.report.lines_acked = st.lines_acked();
    run.report.bytes_sent = st.bytes_sent();
    run.report.max_rx_in_flight = st.max_in_flight();
    Ok(())
}

/// Feed hold (if `hold`), wait for `Hold:0`, soft reset, wait for the banner, `M5`.
fn controlled_stop(run: &mut Run<'_>, st: &mut Streamer, hold: bool) {
    st.stop();
    if hold {
        st.realtime(b'!');
        let end = Instant::now() + Duration::from_secs(15);
        let mut last_poll = Instant::now() - Duration::from_secs(1);
        'hold: while Instant::now() < end && run.conn.lost.is_none() {
            if last_poll.elapsed() >= Duration::from_millis(100) {
                st.realtime(b'?');
                last_poll = Instant::now();
            }
            let out = st.take_output();
            run.conn.write(&out);
            if let Some(b) = run.conn.recv(Duration::from_millis(10)) {
                st.on_bytes(&b);
            }
            while let Some(ev) = st.poll_event() {
                match ev {
                    Event::Status(s) => {
                        if matches!(
                            s.state,
                            Some(
                                MachineState::Hold(0)
                                    | MachineState::Idle
                                    | MachineState::Door(0)
                                    | MachineState::Alarm
                            )
                        ) {
                            break 'hold;
                        }
                    }
                    Event::Alarm(code) => {
                        run.report.alarms.push(AlarmReport {
                            code,
                            meaning: alarm_meaning(code).to_string(),
                            critical: is_critical_alarm(code),
                        });
                        break 'hold;
                    }
                    Event::Reset(_) => return after_banner(run, st),
                    _ => {}
                }
            }
        }
    }
    let before = st.resets();
    st.expect_reset();
    st.realtime(0x18);
    let out = st.take_output();
    run.conn.write(&out);
    after_reset(run, st, before);
}

/// Waits for the banner after our `0x18` (unless the streamer already saw more than `before`
/// welcome lines), then switches the laser off.
fn after_reset(run: &mut Run<'_>, st: &mut Streamer, before: usize) {
    let end = Instant::now() + Duration::from_secs(5);
    while Instant::now() < end && run.conn.lost.is_none() {
        if st.resets() > before {
            return after_banner(run, st);
        }
        if let Some(b) = run.conn.recv(Duration::from_millis(10)) {
            st.on_bytes(&b);
        }
        while let Some(ev) = st.poll_event() {
            match ev {
                Event::Reset(_) => return after_banner(run, st),
                Event::Alarm(code) => run.report.alarms.push(AlarmReport {
                    code,
                    meaning: alarm_meaning(code).to_string(),
                    critical: is_critical_alarm(code),
                }),
                _ => {}
            }
        }
    }
    run.report.laser_off = false;
    run.report.warnings.push("no welcome line after the soft reset: laser state unknown".into());
}

/// After a banner: let the trailing messages arrive, then `M5` (refused with error:9 in Alarm,
/// where the reset already switched the spindle off).
fn after_banner(run: &mut Run<'_>, _st: &mut Streamer) {
    let (msgs, _) = run.talk.read_until(&mut run.conn, Duration::from_millis(100), |_| false);
    let locked = msgs.iter().any(|m| matches!(m, Message::Feedback(t) if t.contains("to unlock")));
    match run.talk.command(&mut run.conn, "M5", Duration::from_secs(3)) {
        Ok(_) => run.report.laser_off = true,
        Err(e) if e.contains("error:9") || locked => {
            // Alarm lock: the reset itself switched the spindle off.
            run.report.laser_off = true;
        }
        Err(e) => {
            run.report.laser_off = false;
            run.report.warnings.push(format!("M5 after the reset: {e}"));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
        assert_eq!(
            st.restore_lines(),
            ["M5S0", "G21G90", "G0X25.000Y10.000Z0.000", "G91", "M8", "M4S150", "G1F1800.000"]
        );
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
            position: None,
            state: "Idle".into(),
            finished: false,
            reason: None,
        };
        let plan = resume_plan(&all, text, &j).unwrap();
        let sends: Vec<&str> = plan.iter().map(|l| l.send.as_str()).collect();
        assert_eq!(sends, ["M5S0", "G21G90", "G0X20.000Y10.000Z0.000", "M4S150", "G1F1800.000", "G1X20Y20", "M5"]);
        assert!(resume_plan(&all, "other", &j).is_err());
    }
}
