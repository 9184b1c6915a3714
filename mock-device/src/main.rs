//! `mock-grbl`: the simulated GRBL 1.1h laser engraver on a pseudo-terminal or loopback TCP.
//! Thin: parses the command line, builds a session, runs it until SIGINT/SIGTERM (or stdin EOF
//! with `--exit-on-stdin-eof`), then writes the summary and the PNG.

use clap::Parser;
use mock_device::link::{PtyLink, TcpLink};
use mock_device::render::{write_png, Material};
use mock_device::session::{Session, SessionConfig, SessionReport, Speed};
use mock_device::{Fault, GrblConfig, Link, Settings};
use std::io::{self, Read, Write};
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

/// A simulated GRBL 1.1h laser engraver (K40-class CO2) on a pty or loopback TCP.
#[derive(Parser, Debug)]
#[command(name = "mock-grbl", version)]
struct Cli {
    /// Listen on loopback TCP instead of a pty (port 0 = any free port).
    #[arg(long, value_name = "ADDR")]
    tcp: Option<String>,
    /// Stable symlink to the pty slave (e.g. /tmp/ttyGRBL).
    #[arg(long, value_name = "PATH", conflicts_with = "tcp")]
    link: Option<PathBuf>,
    /// Load `$N=value` lines (a `$$` dump works) over the K40 start-up settings.
    #[arg(long, value_name = "FILE")]
    settings: Option<PathBuf>,
    /// Enable homing ($22=1): boot into Alarm, `$H` succeeds.
    #[arg(long)]
    homing: bool,
    /// Clock: realtime, NX (N times faster, e.g. 10x) or max (as fast as possible).
    #[arg(long, default_value = "realtime", value_parser = parse_speed)]
    speed: Speed,
    /// Baud rate for pacing both directions in realtime mode.
    #[arg(long, default_value_t = 115_200)]
    baud: u32,
    /// RX buffer size in bytes.
    #[arg(long, default_value_t = 128, value_parser = clap::value_parser!(u32).range(1..=65536))]
    rx_buffer: u32,
    /// Write the session summary (JSON) here at the end.
    #[arg(long, value_name = "FILE")]
    summary: Option<PathBuf>,
    /// Write one JSON object per burned move here, flushed as it goes.
    #[arg(long, value_name = "FILE")]
    burn_log: Option<PathBuf>,
    /// Render the burned plate here at the end.
    #[arg(long, value_name = "FILE")]
    png: Option<PathBuf>,
    /// Log every byte both ways with timestamps here.
    #[arg(long, value_name = "FILE")]
    transcript: Option<PathBuf>,
    /// Inject a fault (repeatable): drop-byte:N, garble:N, disconnect-after:LINES,
    /// reset-after:LINES, alarm-after:LINES, stall-ok:MS, door-after:LINES.
    #[arg(long = "fault", value_name = "KIND:ARG", value_parser = parse_fault)]
    faults: Vec<Fault>,
    /// End the session when stdin reaches end of file (for scripts and tests).
    #[arg(long)]
    exit_on_stdin_eof: bool,
    /// PNG render: laser power at full S, watts.
    #[arg(long, default_value_t = 40.0)]
    laser_watts: f64,
    /// PNG render: plate thickness, mm.
    #[arg(long, default_value_t = 3.0)]
    thickness_mm: f64,
    /// PNG render: energy per mm of path that starts a visible mark, J/mm.
    #[arg(long, default_value_t = 0.02)]
    mark_j_per_mm: f64,
    /// PNG render: energy per mm of path per mm of thickness that cuts through, J/mm/mm.
    #[arg(long, default_value_t = 1.2)]
    cut_j_per_mm_per_mm: f64,
    /// PNG render: pixels per mm.
    #[arg(long, default_value_t = 4.0)]
    px_per_mm: f64,
}

fn parse_speed(s: &str) -> Result<Speed, String> {
    s.parse()
}

fn parse_fault(s: &str) -> Result<Fault, String> {
    s.parse()
}

static STOP: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_: libc::c_int) {
    STOP.store(true, Ordering::Relaxed);
}

fn install_signal_handlers() {
    let handler = on_signal as extern "C" fn(libc::c_int) as libc::sighandler_t;
    // SAFETY: the handler only stores to an atomic, which is async-signal-safe.
    unsafe {
        libc::signal(libc::SIGINT, handler);
        libc::signal(libc::SIGTERM, handler);
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("mock-grbl: {e}");
            ExitCode::from(1)
        }
    }
}

fn run(cli: Cli) -> Result<(), String> {
    let mut settings = Settings::k40();
    if let Some(path) = &cli.settings {
        let text = std::fs::read_to_string(path).map_err(|e| format!("settings file {}: {e}", path.display()))?;
        settings.load_str(&text).map_err(|e| format!("settings file {}: {e}", path.display()))?;
    }
    if cli.homing {
        settings.set_raw(22, 1.0)?;
    }
    let s_max = settings.rpm_max();
    let plate = (settings.max_travel(0), settings.max_travel(1));
    let config = SessionConfig {
        grbl: GrblConfig { settings, rx_buffer: cli.rx_buffer as usize, faults: cli.faults.clone() },
        speed: cli.speed,
        baud: cli.baud,
        transcript: cli.transcript.clone(),
        burn_log: cli.burn_log.clone(),
        start_position: [0.0; 3],
    };
    install_signal_handlers();
    let report = match &cli.tcp {
        Some(addr) => {
            let link = TcpLink::bind(addr).map_err(|e| format!("--tcp {addr}: {e}"))?;
            serve(config, link, cli.exit_on_stdin_eof)?
        }
        None => {
            let link = PtyLink::open(cli.link.as_deref()).map_err(|e| format!("pty: {e}"))?;
            serve(config, link, cli.exit_on_stdin_eof)?
        }
    };
    if let Some(path) = &cli.summary {
        let json = serde_json::to_string_pretty(&report.summary).map_err(|e| e.to_string())?;
        std::fs::write(path, json + "\n").map_err(|e| format!("{}: {e}", path.display()))?;
    }
    if let Some(path) = &cli.png {
        let material = Material {
            laser_watts: cli.laser_watts,
            s_max,
            thickness_mm: cli.thickness_mm,
            mark_j_per_mm: cli.mark_j_per_mm,
            cut_j_per_mm_per_mm: cli.cut_j_per_mm_per_mm,
            px_per_mm: cli.px_per_mm,
        };
        write_png(path, &report.burns, plate, &material).map_err(|e| format!("{}: {e}", path.display()))?;
    }
    Ok(())
}

fn serve<L: Link + 'static>(config: SessionConfig, link: L, exit_on_eof: bool) -> Result<SessionReport, String> {
    let mut session = Session::new(config, link).map_err(|e| e.to_string())?;
    announce(&session.link().describe());
    session.on_link_change(announce);
    let stop = Arc::new(AtomicBool::new(false));
    if exit_on_eof {
        let flag = stop.clone();
        std::thread::spawn(move || {
            let mut sink = [0u8; 256];
            let mut stdin = io::stdin();
            while let Ok(n) = stdin.read(&mut sink) {
                if n == 0 {
                    break;
                }
            }
            flag.store(true, Ordering::Relaxed);
        });
    }
    let watcher = stop.clone();
    std::thread::spawn(move || {
        while !STOP.load(Ordering::Relaxed) {
            std::thread::sleep(Duration::from_millis(10));
        }
        watcher.store(true, Ordering::Relaxed);
    });
    session.run(&stop).map_err(|e| format!("link: {e}"))?;
    session.finish(Duration::from_secs(2)).map_err(|e| format!("link: {e}"))
}

fn announce(line: &str) {
    let mut out = io::stdout().lock();
    let _ = writeln!(out, "{line}");
    let _ = out.flush();
}
