//! The page's jobs: the ONE place `edgelit serve` calls into the device layer.
//!
//! [`Jobs`] is a small interface (start, pause, resume, stop, status, an event feed) over
//! [`crate::device::job::run_job`], the supervised entry point every front end uses, run on a
//! thread: it starts the profile's interlocks and relays itself (a lid open refuses the job with
//! nothing sent), and its [`DeviceEvent`]s (lines acknowledged, status reports with position and
//! laser power, the end) are what the page's status is built from.
//!
//! One job per machine: a second start on a port that has a job running is refused
//! ([`StartError::Busy`], HTTP 409), and so is a start or a second Connect while the page's
//! Connect reads that port's settings ([`StartError::Reading`]): the port is reserved under the
//! same lock as the jobs' busy check before it is opened, so a job and a read never share a
//! port (the read's `$$` and `?` would take the job's `ok`s and break its character counting,
//! and a profile that resets the board on open would reset it mid-job). The port `mock` is one simulated machine that stays
//! powered between jobs: each job's engraver starts with the head where the previous one left
//! it (so a resume's position check sees the position the journal recorded, as on a real
//! machine that was not reset; a real GRBL reset by the port's DTR is refused until homed). [`Jobs::stop_all`] stops every running job the safe way
//! (feed hold, soft reset, laser off, journal: run_job's controlled stop) and waits for them.

use crate::device::grbl::streamer::prepare_lines;
use crate::device::job::welcome_timeout;
use crate::device::job::{
    resume_plan, run_job, Control, JobEvent as DeviceEvent, JobOutcome, Journal, ProgressStyle, RunOptions, RunReport,
};
use crate::device::link::{Link, LinkSpec, SerialParams};
use crate::device::settings::{read_settings, MachineSettings};
use crate::profile::Profile;
use serde::Serialize;
use std::collections::{HashMap, HashSet};
use std::io::Read;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Instant;
use tokio::sync::watch;

/// What a job is started with.
#[derive(Debug, Clone)]
pub struct JobRequest {
    /// `--port` text: a serial device, `tcp://HOST:PORT` or `mock`.
    pub port: String,
    /// The machine profile.
    pub profile: Profile,
    /// The G-code program.
    pub text: String,
    /// The job as the journal names it (the path of job.gcode).
    pub label: String,
    /// The journal file.
    pub journal: PathBuf,
    /// Resume after the completed line of this journal.
    pub resume: Option<Journal>,
    /// For `mock`: the simulated engraver's clock and where its burn log goes.
    pub mock: MockOptions,
    /// The planner's estimate of the job's time (s), for the time left.
    pub est_seconds: f64,
}

/// The in-process simulated engraver behind `--port mock`.
#[derive(Debug, Clone)]
pub struct MockOptions {
    /// Simulated seconds per wall second (`None`: as fast as possible).
    pub speed: Option<f64>,
    /// The burn log (JSON lines, one per burned move).
    pub burn_log: Option<PathBuf>,
}

/// Why a job did not start.
#[derive(Debug)]
pub enum StartError {
    /// A job is running on this port (HTTP 409).
    Busy {
        /// The running job.
        job: u64,
    },
    /// The page's Connect is reading this port's settings (HTTP 409).
    Reading,
    /// Bad request or a port that cannot be opened (the library's error).
    Failed(crate::Error),
}

/// A job's progress as the page shows it (`GET /api/jobs/{id}`, each SSE event).
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct JobStatus {
    /// The job id.
    pub id: u64,
    /// The port it runs on.
    pub port: String,
    /// `null` while running, then `completed`, `refused`, `stopped` or `aborted`.
    pub outcome: Option<JobOutcome>,
    /// True until the job has ended.
    pub running: bool,
    /// Job lines answered (`ok` or `error`).
    pub lines_acked: usize,
    /// Job lines to stream.
    pub lines_total: usize,
    /// 100 × lines_acked / lines_total.
    pub percent: f64,
    /// The machine state from the last status report (`Run`, `Hold:0`, ...).
    pub state: String,
    /// Machine position from the last status report (mm).
    pub position: Option<[f64; 3]>,
    /// The laser power (S) in the last status report.
    pub laser_s: f64,
    /// Seconds since start.
    pub seconds: f64,
    /// Estimated seconds left (the planner's estimate scaled by the progress so far).
    pub seconds_left: Option<f64>,
    /// Why the job did not complete.
    pub reason: Option<String>,
    /// The journal file (for a resume).
    pub journal: String,
    /// The burn log of the simulated engraver, when the port is `mock`.
    pub burn_log: Option<String>,
    /// The number of track points (position reports) so far; the SSE events carry the new ones.
    pub track_len: usize,
}

/// One SSE event: the status, and the track points since the previous event.
#[derive(Debug, Clone, Serialize)]
pub struct JobEvent {
    /// The status now.
    #[serde(flatten)]
    pub status: JobStatus,
    /// Track points `[x, y, s]` since the last event.
    pub track: Vec<[f64; 3]>,
    /// The run's full report (only in the last event).
    pub report: Option<serde_json::Value>,
    /// When the newest change in this event was seen on the link (ms since the Unix epoch), so a
    /// client on the same computer can tell how long the event took to reach it.
    pub at_unix_ms: f64,
}

/// What the job's event thread and the page's requests share.
#[derive(Debug)]
struct Shared {
    status: JobStatus,
    track: Vec<[f64; 3]>,
    /// The mock's burn log as read so far: the track comes from it rather than from status
    /// reports (every burned move, not five positions a second).
    burns: Option<BurnTail>,
    /// When an event last changed the status (ms since the Unix epoch).
    changed_at: f64,
    report: Option<serde_json::Value>,
    est_seconds: f64,
    started: Instant,
}

struct Entry {
    shared: Arc<Mutex<Shared>>,
    notify: watch::Sender<u64>,
    control: crossbeam_channel::Sender<Control>,
    thread: Mutex<Option<JoinHandle<()>>>,
}

/// Every job of this server.
#[derive(Default)]
pub struct Jobs {
    entries: Mutex<HashMap<u64, Arc<Entry>>>,
    /// The ports whose settings a Connect is reading; taken and checked with `entries` locked.
    reading: Mutex<HashSet<String>>,
    next: Mutex<u64>,
    /// Where the simulated machine behind `mock` has its head (machine mm): where the last
    /// job's engraver left it.
    mock_head: Arc<Mutex<[f64; 3]>>,
}

impl Jobs {
    /// Starts `request` on a thread; `Busy` when its port has a job running.
    pub fn start(&self, request: JobRequest) -> Result<u64, StartError> {
        let port = request.port.trim().to_string();
        let spec = LinkSpec::parse(&port).map_err(StartError::Failed)?;
        let all = prepare_lines(&request.text).map_err(|bad| {
            let lines: Vec<String> = bad.iter().map(|b| format!("line {}: {}", b.number, b.reason)).collect();
            StartError::Failed(crate::Error::input(lines.join("\n")))
        })?;
        let total = match &request.resume {
            Some(j) => resume_plan(&all, &request.text, j).map_err(StartError::Failed)?.len(),
            None => all.len(),
        };
        let mut entries = self.entries.lock().expect("jobs lock");
        if let Some(id) = running_on(&entries, &port) {
            return Err(StartError::Busy { job: id });
        }
        if self.reading.lock().expect("reading lock").contains(&port) {
            return Err(StartError::Reading);
        }
        let mock = match spec {
            LinkSpec::Mock => Some(mock_device::SessionConfig {
                speed: request.mock.speed.map_or(mock_device::Speed::Max, mock_device::Speed::Factor),
                burn_log: request.mock.burn_log.clone(),
                start_position: *self.mock_head.lock().expect("mock lock"),
                ..Default::default()
            }),
            _ => None,
        };
        let profile = &request.profile;
        let link = Link::open(&spec, SerialParams { baud: profile.baud, dtr_on_open: profile.dtr_on_open }, mock)
            .map_err(StartError::Failed)?;
        let id = {
            let mut n = self.next.lock().expect("jobs lock");
            *n += 1;
            *n
        };
        let shared = Arc::new(Mutex::new(Shared {
            status: JobStatus {
                id,
                port: port.clone(),
                outcome: None,
                running: true,
                lines_acked: 0,
                lines_total: total,
                percent: 0.0,
                state: "connecting".into(),
                position: None,
                laser_s: 0.0,
                seconds: 0.0,
                seconds_left: None,
                reason: None,
                journal: request.journal.display().to_string(),
                burn_log: matches!(spec, LinkSpec::Mock)
                    .then(|| request.mock.burn_log.as_ref().map(|p| p.display().to_string()))
                    .flatten(),
                track_len: 0,
            },
            track: Vec::new(),
            burns: match spec {
                LinkSpec::Mock => {
                    request.mock.burn_log.clone().map(|path| BurnTail { path, offset: 0, partial: Vec::new() })
                }
                _ => None,
            },
            report: None,
            changed_at: unix_ms(),
            est_seconds: request.est_seconds,
            started: Instant::now(),
        }));
        let (notify, _) = watch::channel(0u64);
        let (control, control_rx) = crossbeam_channel::unbounded();
        let entry = Arc::new(Entry { shared: shared.clone(), notify, control, thread: Mutex::new(None) });
        let thread_entry = entry.clone();
        let handle = std::thread::Builder::new()
            .name(format!("job-{id}"))
            .spawn({
                let head = self.mock_head.clone();
                move || drive(request, link, control_rx, thread_entry, &head)
            })
            .map_err(|e| StartError::Failed(crate::Error::other(format!("cannot start the job thread: {e}"))))?;
        *entry.thread.lock().expect("job lock") = Some(handle);
        entries.insert(id, entry);
        Ok(id)
    }

    /// Reads a machine for the page's Connect (`edgelit profile read`): its firmware, state and
    /// `$$`/`$I`, through [`read_settings`], which sends nothing that moves the machine or fires
    /// the laser. `Busy` when the port has a job running (the port is the job's); `mock` reads
    /// the simulated machine with its head where the last job left it.
    pub fn read_machine(&self, port: &str, profile: &Profile) -> Result<MachineSettings, StartError> {
        let port = port.trim();
        let spec = LinkSpec::parse(port).map_err(StartError::Failed)?;
        let _reserved = self.reserve(port)?;
        let mock = matches!(spec, LinkSpec::Mock).then(|| mock_device::SessionConfig {
            start_position: *self.mock_head.lock().expect("mock lock"),
            ..Default::default()
        });
        let link = Link::open(&spec, SerialParams { baud: profile.baud, dtr_on_open: profile.dtr_on_open }, mock)
            .map_err(StartError::Failed)?;
        read_settings(link, profile, welcome_timeout(profile)).map_err(StartError::Failed)
    }

    /// Reserves `port` for a Connect's read until the guard is dropped: `Busy` when a job runs
    /// on it, `Reading` when another Connect holds it. Checked and taken with the jobs locked,
    /// as [`Jobs::start`] checks it.
    fn reserve<'a>(&'a self, port: &'a str) -> Result<Reserved<'a>, StartError> {
        let entries = self.entries.lock().expect("jobs lock");
        if let Some(id) = running_on(&entries, port) {
            return Err(StartError::Busy { job: id });
        }
        if !self.reading.lock().expect("reading lock").insert(port.to_string()) {
            return Err(StartError::Reading);
        }
        Ok(Reserved { reading: &self.reading, port })
    }

    fn entry(&self, id: u64) -> Option<Arc<Entry>> {
        self.entries.lock().expect("jobs lock").get(&id).cloned()
    }

    /// Sends an operator command to a running job: `Ok(false)` when the job has ended, `None`
    /// when there is no such job.
    pub fn control(&self, id: u64, command: Control) -> Option<bool> {
        let e = self.entry(id)?;
        let running = e.shared.lock().expect("job lock").status.running;
        Some(running && e.control.send(command).is_ok())
    }

    /// The status of job `id`.
    pub fn status(&self, id: u64) -> Option<(JobStatus, Option<serde_json::Value>)> {
        let e = self.entry(id)?;
        let s = e.shared.lock().expect("job lock");
        Some((s.status.clone(), s.report.clone()))
    }

    /// The event feed of job `id`, from its start.
    pub fn events(&self, id: u64) -> Option<EventFeed> {
        let e = self.entry(id)?;
        Some(EventFeed {
            changed: e.notify.subscribe(),
            shared: e.shared.clone(),
            sent_track: 0,
            last: None,
            done: false,
        })
    }

    /// Stops every running job the safe way and waits for each to end (server shutdown).
    pub fn stop_all(&self) {
        let entries: Vec<Arc<Entry>> = self.entries.lock().expect("jobs lock").values().cloned().collect();
        for e in &entries {
            let _ = e.control.send(Control::Stop);
        }
        for e in &entries {
            if let Some(h) = e.thread.lock().expect("job lock").take() {
                let _ = h.join();
            }
        }
    }
}

/// A subscriber to one job's events: [`EventFeed::next`] waits for a change and returns the
/// event, `None` after the last one.
pub struct EventFeed {
    changed: watch::Receiver<u64>,
    shared: Arc<Mutex<Shared>>,
    sent_track: usize,
    last: Option<JobStatus>,
    done: bool,
}

impl EventFeed {
    /// The next event: at once if something changed since the last one, else when it does.
    pub async fn next(&mut self) -> Option<JobEvent> {
        loop {
            if self.done {
                return None;
            }
            self.changed.borrow_and_update();
            if let Some(ev) = self.take() {
                return Some(ev);
            }
            if self.changed.changed().await.is_err() {
                // The job is gone (its sender dropped): one last look.
                self.done = true;
                return self.take();
            }
        }
    }

    fn take(&mut self) -> Option<JobEvent> {
        let s = self.shared.lock().expect("job lock");
        let mut status = s.status.clone();
        status.seconds = if status.running { s.started.elapsed().as_secs_f64() } else { status.seconds };
        let new_track = s.track.len() > self.sent_track;
        let changed = self.last.as_ref().is_none_or(|l| {
            let mut l = l.clone();
            l.seconds = status.seconds;
            l != status
        });
        if !changed && !new_track {
            return None;
        }
        let track = s.track[self.sent_track..].to_vec();
        self.sent_track = s.track.len();
        if !status.running {
            self.done = true;
        }
        self.last = Some(status.clone());
        Some(JobEvent {
            status,
            track,
            report: if self.done { s.report.clone() } else { None },
            at_unix_ms: s.changed_at,
        })
    }
}

/// The job thread: run_job (interlocks, pre-flight, supervised stream, safe stop, journal), its
/// events folded into the status as they come, the final report into the status.
/// `mock_head` takes the simulated engraver's final head position (for the next job on `mock`).
fn drive(
    request: JobRequest,
    link: Link,
    control: crossbeam_channel::Receiver<Control>,
    entry: Arc<Entry>,
    mock_head: &Mutex<[f64; 3]>,
) {
    let profile = &request.profile;
    let (events, events_rx) = crossbeam_channel::unbounded();
    let opts = RunOptions {
        journal: Some(request.journal.clone()),
        job_label: request.label.clone(),
        resume: request.resume.clone(),
        progress: ProgressStyle::Quiet,
        welcome_timeout: crate::device::job::welcome_timeout(profile),
        control: Some(control),
        events: Some(events),
        ..RunOptions::default()
    };
    let folder = {
        let (shared, notify) = (entry.shared.clone(), entry.notify.clone());
        std::thread::Builder::new().name("job-events".into()).spawn(move || {
            for ev in events_rx {
                let mut s = shared.lock().expect("job lock");
                if s.apply(&ev) {
                    drop(s);
                    notify.send_modify(|n| *n += 1);
                }
            }
        })
    };
    let result = run_job(&request.text, profile, link, &opts);
    if let Some(m) = result.as_ref().ok().and_then(|r| r.mock.as_ref()) {
        *mock_head.lock().expect("mock lock") = m.final_position;
    }
    drop(opts); // the last sender: the event thread ends once it has read everything
    if let Ok(folder) = folder {
        let _ = folder.join();
    }
    let mut s = entry.shared.lock().expect("job lock");
    s.read_burns();
    s.changed_at = unix_ms();
    s.status.running = false;
    s.status.seconds = s.started.elapsed().as_secs_f64();
    match result {
        Ok(report) => finish_with(&mut s, &report),
        Err(e) => {
            s.status.outcome = Some(JobOutcome::Refused);
            s.status.reason = Some(e.message.clone());
            s.report = Some(serde_json::json!({ "error": e.message }));
        }
    }
    drop(s);
    entry.notify.send_modify(|n| *n += 1);
}

/// Reads a burn log (JSON lines `{"from", "to", "s", ...}`) as it grows.
#[derive(Debug)]
struct BurnTail {
    path: PathBuf,
    offset: u64,
    partial: Vec<u8>,
}

impl BurnTail {
    /// The moves added since the last call, as `(from, to, s)`.
    fn read(&mut self) -> Vec<([f64; 2], [f64; 2], f64)> {
        use std::io::{Seek, SeekFrom};
        let mut bytes = Vec::new();
        if let Ok(mut f) = std::fs::File::open(&self.path) {
            if f.seek(SeekFrom::Start(self.offset)).is_ok() {
                let _ = f.read_to_end(&mut bytes);
            }
        }
        self.offset += bytes.len() as u64;
        self.partial.extend(bytes);
        let Some(end) = self.partial.iter().rposition(|&b| b == b'\n') else {
            return Vec::new();
        };
        let complete: Vec<u8> = self.partial.drain(..=end).collect();
        let xy = |v: &serde_json::Value| Some([v.get(0)?.as_f64()?, v.get(1)?.as_f64()?]);
        String::from_utf8_lossy(&complete)
            .lines()
            .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
            .filter_map(|v| Some((xy(&v["from"])?, xy(&v["to"])?, v["s"].as_f64().unwrap_or(0.0))))
            .collect()
    }
}

impl Shared {
    /// Folds one event of the running job into the status; true when the status changed.
    fn apply(&mut self, ev: &DeviceEvent) -> bool {
        match ev {
            DeviceEvent::LineAcked { .. } | DeviceEvent::LineError(_) => {
                self.status.lines_acked = (self.status.lines_acked + 1).min(self.status.lines_total);
            }
            DeviceEvent::Machine { state, position, laser_s } => {
                self.status.state.clone_from(state);
                if let Some(p) = *position {
                    self.status.position = Some(p);
                    let laser = laser_s.unwrap_or(0.0);
                    self.status.laser_s = laser;
                    if self.burns.is_none() {
                        self.track.push([p[0], p[1], laser]);
                    }
                }
            }
            DeviceEvent::Phase { .. }
            | DeviceEvent::Alarm(_)
            | DeviceEvent::Warning { .. }
            | DeviceEvent::Journal(_)
            | DeviceEvent::Finished(_) => return false,
        }
        self.changed_at = unix_ms();
        self.read_burns();
        let (acked, total) = (self.status.lines_acked, self.status.lines_total);
        self.status.percent = percent(acked, total);
        let frac = if total == 0 { 1.0 } else { acked as f64 / total as f64 };
        let elapsed = self.started.elapsed().as_secs_f64();
        self.status.seconds_left = Some(time_left(self.est_seconds, frac, elapsed));
        true
    }

    /// New burned moves of the mock into the track: a travel to each move's start where it does
    /// not follow on, then the move at its power.
    fn read_burns(&mut self) {
        if let Some(tail) = self.burns.as_mut() {
            for (from, to, power) in tail.read() {
                let follows =
                    self.track.last().is_some_and(|p| (p[0] - from[0]).abs() < 1e-6 && (p[1] - from[1]).abs() < 1e-6);
                if !follows {
                    self.track.push([from[0], from[1], 0.0]);
                }
                self.track.push([to[0], to[1], power]);
            }
        }
        self.status.track_len = self.track.len();
    }
}

/// The end of a run: the report's figures replace what the events counted.
fn finish_with(s: &mut Shared, report: &RunReport) {
    s.status.outcome = Some(report.outcome);
    s.status.reason = report.reason.clone();
    s.status.lines_acked = report.lines_acked;
    s.status.lines_total = report.lines_total;
    s.status.percent = percent(report.lines_acked, report.lines_total);
    s.status.state = report.state.clone();
    s.status.position = report.position.or(s.status.position);
    s.status.seconds_left = Some(0.0).filter(|_| report.outcome == JobOutcome::Completed);
    let mut json = serde_json::to_value(report).expect("report serialises");
    if let Some(m) = &report.mock {
        json["mock"] = serde_json::to_value(&m.summary).expect("summary serialises");
    }
    s.report = Some(json);
}

fn unix_ms() -> f64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap_or_default().as_secs_f64() * 1e3
}

fn percent(acked: usize, total: usize) -> f64 {
    if total == 0 {
        100.0
    } else {
        100.0 * acked as f64 / total as f64
    }
}

/// Seconds left: the estimate's remainder, scaled by how the job is going once it has some way in.
fn time_left(est_seconds: f64, frac: f64, elapsed: f64) -> f64 {
    let mut left = est_seconds * (1.0 - frac.clamp(0.0, 1.0));
    if frac > 0.05 && elapsed > 2.0 && est_seconds > 0.0 {
        left *= (elapsed / (est_seconds * frac)).clamp(0.2, 5.0);
    }
    left
}

/// The job running on `port`, if any.
fn running_on(entries: &HashMap<u64, Arc<Entry>>, port: &str) -> Option<u64> {
    entries
        .iter()
        .find(|(_, e)| {
            let s = e.shared.lock().expect("job lock");
            s.status.running && s.status.port == port
        })
        .map(|(id, _)| *id)
}

/// A Connect's hold on a port: released however the read ends (an answer, an error, a panic).
struct Reserved<'a> {
    reading: &'a Mutex<HashSet<String>>,
    port: &'a str,
}

impl Drop for Reserved<'_> {
    fn drop(&mut self) {
        // A poisoned lock still holds the set: release the port either way.
        let mut set = self.reading.lock().unwrap_or_else(|p| p.into_inner());
        set.remove(self.port);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn request(port: &str) -> JobRequest {
        JobRequest {
            port: port.into(),
            profile: Profile::load(crate::profile::DEFAULT_PROFILE, None).unwrap(),
            text: "G1 X1 F600\n".into(),
            label: "job.gcode".into(),
            journal: std::env::temp_dir().join("edgelit-unused.journal.json"),
            resume: None,
            mock: MockOptions { speed: None, burn_log: None },
            est_seconds: 1.0,
        }
    }

    /// The race of note 5: a Connect checked the port idle, then opened it, and a job started in
    /// between could share the port. The port is now held from before the read opens it.
    #[test]
    fn a_port_being_read_takes_no_job_and_no_second_read_until_it_is_released() {
        // Nothing listens on port 1: a start that gets past the checks fails to connect.
        let port = "tcp://127.0.0.1:1";
        let jobs = Jobs::default();
        let held = jobs.reserve(port).unwrap();
        assert!(matches!(jobs.start(request(port)), Err(StartError::Reading)));
        assert!(matches!(jobs.start(request(&format!("  {port} "))), Err(StartError::Reading)));
        assert!(matches!(jobs.reserve(port), Err(StartError::Reading)));
        // Another port is free.
        assert!(jobs.reserve("tcp://127.0.0.1:2").is_ok());
        drop(held);
        assert!(jobs.reading.lock().unwrap().is_empty());
        assert!(matches!(jobs.start(request(port)), Err(StartError::Failed(_))));
        let again = jobs.reserve(port);
        assert!(again.is_ok());
    }

    #[test]
    fn time_left_follows_the_estimate_then_the_pace() {
        assert_eq!(time_left(100.0, 0.0, 0.0), 100.0);
        assert_eq!(time_left(100.0, 0.5, 1.0), 50.0);
        // Half done in 100 s where 50 were expected: twice as long for the rest.
        assert!((time_left(100.0, 0.5, 100.0) - 100.0).abs() < 1e-9);
    }
}
