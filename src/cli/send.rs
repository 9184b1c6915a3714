//! `edgelit send JOB.gcode --port PATH|tcp://HOST:PORT|mock`: stream a job to a GRBL controller
//! with pre-flight checks, safe stop and a journal for `--resume`.
//!
//! Operator control: Ctrl-C once = controlled stop (feed hold, `Hold:0`, soft reset, laser off,
//! journal); twice = immediate soft reset. SIGTERM and SIGHUP: the same controlled stop, with the
//! signal named in the report. When stdin is a terminal: `p` pause, `r` resume, `s` stop.
//! Everything else (link, peripherals, pre-flight, stream, journal) is the library's job runner.

use super::Outcome;
use edgelit::device::grbl::Mode;
use edgelit::device::job::{
    default_journal_path, welcome_timeout, Control, JobOutcome, Journal, ProgressStyle, RunOptions,
};
use edgelit::device::link::LinkSpec;
use edgelit::error::Result;
use edgelit::gcode::grammar::Policy;
use edgelit::gcode::streamable::check_streamable;
use edgelit::profile::{Profile, DEFAULT_PROFILE};
use std::io::{IsTerminal, Write};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::Duration;

/// The check `send` makes before the port opens, for the jobs `run` and `calibrate` make: the
/// job grammar (default policy) and the profile's work area. A job it refuses never reaches the
/// machine; the error names `label`'s line.
pub fn check_before_open(label: &str, text: &str, profile: &Profile) -> Result<()> {
    check_streamable(label, text.as_bytes(), &Policy::default(), profile.work_area_mm, &profile.name).map(|_| ())
}

/// Flow control on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ModeArg {
    /// Character counting against the RX buffer (fast).
    Count,
    /// Send-response: one line at a time (always safe).
    Ack,
}

impl ModeArg {
    /// The streamer's mode for this flag.
    pub fn streamer_mode(self) -> Mode {
        match self {
            ModeArg::Count => Mode::CharacterCounting,
            ModeArg::Ack => Mode::SendResponse,
        }
    }
}

/// Arguments of `edgelit send`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The G-code job (e.g. from `edgelit gcode`).
    pub job: PathBuf,
    /// The controller: a serial device path, tcp://HOST:PORT, or mock (the in-process simulated engraver).
    #[arg(long, value_name = "PATH|tcp://HOST:PORT|mock")]
    pub port: String,
    /// Machine profile: a built-in name or a profile file (baud, RX buffer, laser mode, travel, DTR).
    #[arg(long, value_name = "NAME|PATH")]
    pub profile: Option<String>,
    /// A folder of profiles searched before the built-in ones.
    #[arg(long, value_name = "DIR")]
    pub profile_dir: Option<PathBuf>,
    /// Flow control: count (character counting) or ack (send-response).
    #[arg(long, value_enum, default_value = "count")]
    pub mode: ModeArg,
    /// Run the whole job in GRBL check mode ($C) first; refuse to burn if any line errors.
    #[arg(long)]
    pub check: bool,
    /// Journal file (default: JOB.journal.json next to the job).
    #[arg(long, value_name = "FILE")]
    pub journal: Option<PathBuf>,
    /// Resume the job after the last completed line of this journal.
    #[arg(long, value_name = "FILE")]
    pub resume: Option<PathBuf>,
    /// With --resume: skip the check that the machine is where the journal left it (after homing
    /// with $H, or when the position is known to be right).
    #[arg(long, requires = "resume")]
    pub trust_position: bool,
    /// Let `$` system commands (settings, `$H`, `$X`, `$J=`, reports) and EEPROM offsets (`G10
    /// L2/L20`, `G28.1`, `G30.1`) through: for a technician's own scripts, never for a lamp job.
    #[arg(long)]
    pub allow_system_commands: bool,
    /// With --allow-system-commands: also let `$RST=` (wipes settings or offsets) through.
    #[arg(long, requires = "allow_system_commands")]
    pub allow_settings_reset: bool,
    /// With --allow-system-commands: also let `$N0=`/`$N1=` start-up blocks (run after every reset) through.
    #[arg(long, requires = "allow_system_commands")]
    pub allow_startup_blocks: bool,
    /// Print the report as one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
}

impl Args {
    /// The job grammar's policy these flags ask for.
    pub fn policy(&self) -> Policy {
        Policy {
            allow_system_commands: self.allow_system_commands,
            allow_settings_reset: self.allow_settings_reset,
            allow_startup_blocks: self.allow_startup_blocks,
        }
    }
}

static SIGINTS: AtomicUsize = AtomicUsize::new(0);
/// The last SIGTERM or SIGHUP received (0: none).
static SIGEND: AtomicUsize = AtomicUsize::new(0);

extern "C" fn on_sigint(_: libc::c_int) {
    SIGINTS.fetch_add(1, Ordering::SeqCst);
}

extern "C" fn on_sigend(sig: libc::c_int) {
    SIGEND.store(sig as usize, Ordering::SeqCst);
}

/// Raw, non-echoing stdin while a job runs; restored on drop.
struct RawTerminal {
    saved: libc::termios,
}

impl RawTerminal {
    fn enable() -> Option<RawTerminal> {
        // SAFETY: tcgetattr/tcsetattr on fd 0 with a termios we own.
        unsafe {
            let mut t: libc::termios = std::mem::zeroed();
            if libc::tcgetattr(0, &mut t) != 0 {
                return None;
            }
            let saved = t;
            t.c_lflag &= !(libc::ICANON | libc::ECHO);
            t.c_cc[libc::VMIN] = 0;
            t.c_cc[libc::VTIME] = 1;
            if libc::tcsetattr(0, libc::TCSANOW, &t) != 0 {
                return None;
            }
            Some(RawTerminal { saved })
        }
    }
}

impl Drop for RawTerminal {
    fn drop(&mut self) {
        // SAFETY: restores the attributes read in `enable`.
        unsafe {
            libc::tcsetattr(0, libc::TCSANOW, &self.saved);
        }
    }
}

/// Starts the Ctrl-C and key watchers; they end when `done` is set.
fn operator_controls(
    done: Arc<AtomicBool>,
) -> (crossbeam_channel::Sender<Control>, crossbeam_channel::Receiver<Control>, Option<RawTerminal>) {
    let (tx, rx) = crossbeam_channel::unbounded();
    SIGINTS.store(0, Ordering::SeqCst);
    SIGEND.store(0, Ordering::SeqCst);
    // SAFETY: the handlers only touch atomics, which is async-signal-safe.
    unsafe {
        libc::signal(libc::SIGINT, on_sigint as extern "C" fn(libc::c_int) as libc::sighandler_t);
        libc::signal(libc::SIGTERM, on_sigend as extern "C" fn(libc::c_int) as libc::sighandler_t);
        libc::signal(libc::SIGHUP, on_sigend as extern "C" fn(libc::c_int) as libc::sighandler_t);
    }
    let sig_tx = tx.clone();
    let sig_done = done.clone();
    std::thread::spawn(move || {
        let mut seen = 0;
        let mut ended = false;
        while !sig_done.load(Ordering::Relaxed) {
            let sig = SIGEND.load(Ordering::SeqCst);
            if sig != 0 && !ended {
                ended = true;
                let name = if sig == libc::SIGHUP as usize { "SIGHUP" } else { "SIGTERM" };
                // Not eprintln!: after SIGHUP the terminal may be gone, and a panic here is no stop.
                let _ = writeln!(std::io::stderr(), "\n{name}: stopping: feed hold, then soft reset");
                let _ = sig_tx.send(Control::Signal(name));
            }
            let n = SIGINTS.load(Ordering::SeqCst);
            while seen < n {
                seen += 1;
                let c = if seen == 1 { Control::Stop } else { Control::Reset };
                if seen == 1 {
                    let _ = writeln!(
                        std::io::stderr(),
                        "\nstopping: feed hold, then soft reset (Ctrl-C again to reset at once)"
                    );
                }
                let _ = sig_tx.send(c);
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    });
    let raw = if std::io::stdin().is_terminal() { RawTerminal::enable() } else { None };
    let keys_tx = tx.clone();
    if raw.is_some() {
        eprintln!("keys: p pause, r resume, s stop");
        std::thread::spawn(move || {
            let mut b = [0u8; 1];
            while !done.load(Ordering::Relaxed) {
                // SAFETY: reading one byte from fd 0 into our buffer (VTIME makes it return).
                let n = unsafe { libc::read(0, b.as_mut_ptr().cast(), 1) };
                if n == 1 {
                    let c = match b[0] {
                        b'p' | b'P' => Some(Control::Pause),
                        b'r' | b'R' => Some(Control::Resume),
                        b's' | b'S' => Some(Control::Stop),
                        _ => None,
                    };
                    if let Some(c) = c {
                        let _ = keys_tx.send(c);
                    }
                }
            }
        });
    }
    (tx, rx, raw)
}

/// Streams `text` to `port` through the library's job runner ([`edgelit::device::job::run`]: link,
/// peripherals, pre-flight, stream, journal) with the operator's controls live (Ctrl-C once =
/// stop, twice = reset; SIGTERM/SIGHUP = stop; on a terminal p/r/s keys), restoring the terminal
/// and the default signal actions afterwards. Shared by `send`, `run` and `calibrate`.
pub(crate) fn run_with_operator_controls(
    text: &str,
    profile: &Profile,
    port: &LinkSpec,
    mut opts: RunOptions,
) -> Result<edgelit::device::job::RunReport> {
    let done = Arc::new(AtomicBool::new(false));
    let (_control_tx, control, raw) = operator_controls(done.clone());
    opts.control = Some(control);
    let result = edgelit::device::job::run(text, profile, port, &opts);
    done.store(true, Ordering::Relaxed);
    drop(raw);
    // SAFETY: back to the default actions.
    unsafe {
        libc::signal(libc::SIGINT, libc::SIG_DFL);
        libc::signal(libc::SIGTERM, libc::SIG_DFL);
        libc::signal(libc::SIGHUP, libc::SIG_DFL);
    }
    result
}

/// Runs `send`.
pub fn run(args: Args) -> Result<Outcome> {
    let profile = Profile::load(args.profile.as_deref().unwrap_or(DEFAULT_PROFILE), args.profile_dir.as_deref())?;
    let bytes = edgelit::mesh::load::read_input_file(&args.job)?;
    // Before the port opens: a job the grammar or the work area refuses never reaches the machine.
    let label = args.job.display().to_string();
    check_streamable(&label, &bytes, &args.policy(), profile.work_area_mm, &profile.name)?;
    let text = String::from_utf8(bytes).expect("the job grammar admits ASCII only");
    let spec = LinkSpec::parse(&args.port)?;
    let resume = args.resume.as_deref().map(Journal::load).transpose()?;
    let journal =
        args.journal.clone().or_else(|| args.resume.clone()).unwrap_or_else(|| default_journal_path(&args.job));
    let opts = RunOptions {
        mode: args.mode.streamer_mode(),
        check: args.check,
        journal: Some(journal),
        job_label: args.job.display().to_string(),
        resume,
        trust_position: args.trust_position,
        progress: ProgressStyle::auto(),
        welcome_timeout: welcome_timeout(&profile),
        ..RunOptions::default()
    };
    let result = run_with_operator_controls(&text, &profile, &spec, opts).map_err(|e| e.context(args.job.display()));
    let report = result?;
    let mut json = serde_json::to_value(&report).expect("report serialises");
    if let Some(m) = &report.mock {
        json["mock"] = serde_json::to_value(&m.summary).expect("summary serialises");
    }
    let mut human = format!(
        "{} -> {}: {} ({}/{} lines acknowledged, {} bytes, at most {} of {} RX bytes in flight, {:.1} s)",
        args.job.display(),
        args.port,
        match report.outcome {
            JobOutcome::Completed => "completed",
            JobOutcome::Refused => "REFUSED",
            JobOutcome::Stopped => "STOPPED",
            JobOutcome::Aborted => "ABORTED",
        },
        report.lines_acked,
        report.lines_total,
        report.bytes_sent,
        report.max_rx_in_flight,
        report.rx_buffer,
        report.seconds
    );
    for e in &report.errors {
        human.push_str(&format!("\nline {}: {} -> error:{} ({})", e.line, e.text, e.code, e.meaning));
    }
    for a in &report.alarms {
        human.push_str(&format!("\nALARM:{}: {}", a.code, a.meaning));
    }
    for w in &report.warnings {
        human.push_str(&format!("\nwarning: {w}"));
    }
    if let Some(r) = &report.reason {
        human.push_str(&format!("\nreason: {r}"));
        if report.outcome != JobOutcome::Refused {
            human.push_str(&format!(
                "\nlaser {}; last completed line {}; journal {}\nto finish: edgelit send {} --port {} --resume {}",
                if report.laser_off { "off" } else { "state unknown" },
                report.completed_line,
                report.journal.as_ref().map_or("-".into(), |p| p.display().to_string()),
                args.job.display(),
                args.port,
                report.journal.as_ref().map_or("-".into(), |p| p.display().to_string()),
            ));
        }
    }
    let exit_code = if report.outcome == JobOutcome::Completed { 0 } else { 3 };
    Ok(Outcome { json, human, exit_code })
}
