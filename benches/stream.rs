//! Streaming throughput and planner feeding, against the real `mock-grbl` binary on a pty.
//!
//! - `--speed max`: lines per second with character counting and with send-response, on a job of
//!   1 mm segments (the host's round trips are the only limit).
//! - `--speed realtime --baud 115200`: a job of 1 mm segments at 3,000 mm/min; the mock's
//!   `planner_starved` must be 0 (the planner never ran dry between two motions).
//!
//! Run with `cargo bench --bench stream`.

#[path = "support/record.rs"]
mod record;

use edgelit::device::grbl::Mode;
use edgelit::device::job::{run_job, JobOutcome, RunOptions};
use edgelit::device::link::{Link, SerialParams};
use edgelit::profile::Profile;
use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn mock_grbl() -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    let dir = exe.parent().unwrap().parent().unwrap().to_path_buf();
    let path = dir.join("mock-grbl");
    if !path.exists() {
        let release = dir.file_name().is_some_and(|n| n == "release");
        let mut cmd = Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()));
        cmd.args(["build", "-p", "mock-device", "--bin", "mock-grbl"]);
        if release {
            cmd.arg("--release");
        }
        assert!(cmd.status().unwrap().success(), "building mock-grbl");
    }
    path
}

fn segment_job(n: usize, feed: f64) -> String {
    let mut s = String::from("G21 G90\nM4 S0\nG0 X10.000 Y10.000\n");
    let (mut x, mut y, mut dir) = (10.0f64, 10.0f64, 1.0f64);
    for i in 0..n {
        x += dir;
        if !(10.0..=100.0).contains(&x) {
            x -= dir;
            dir = -dir;
            y += 1.0;
        }
        if i == 0 {
            s.push_str(&format!("G1 X{x:.3} Y{y:.3} S300 F{feed:.0}\n"));
        } else {
            s.push_str(&format!("G1 X{x:.3} Y{y:.3}\n"));
        }
    }
    s.push_str("M5 S0\n");
    s
}

struct MockProc {
    child: Child,
    port: String,
    dir: PathBuf,
}

fn start(args: &[&str], tag: &str) -> MockProc {
    let dir = std::env::temp_dir().join(format!("edgelit-bench-stream-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut child = Command::new(mock_grbl())
        .args(args)
        .args(["--summary", "summary.json", "--exit-on-stdin-eof"])
        .current_dir(&dir)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap()).read_line(&mut line).unwrap();
    let port = line.trim().strip_prefix("pty ").unwrap().to_string();
    MockProc { child, port, dir }
}

fn finish(mut m: MockProc) -> serde_json::Value {
    drop(m.child.stdin.take());
    m.child.wait().unwrap();
    let s = serde_json::from_str(&std::fs::read_to_string(m.dir.join("summary.json")).unwrap()).unwrap();
    let _ = std::fs::remove_dir_all(&m.dir);
    s
}

fn run(text: &str, port: &str, mode: Mode) -> (f64, edgelit::device::job::RunReport) {
    let profile = Profile::load("grbl-1.1-co2-40w", None).unwrap();
    let link = Link::open_serial(port, SerialParams { baud: profile.baud, dtr_on_open: false }).unwrap();
    let opts = RunOptions { mode, welcome_timeout: Duration::from_millis(500), ..RunOptions::default() };
    let t = Instant::now();
    let r = run_job(text, &profile, link, &opts).unwrap();
    assert_eq!(r.outcome, JobOutcome::Completed, "{:?}", r.reason);
    (t.elapsed().as_secs_f64(), r)
}

fn main() {
    edgelit::alloc::keep_freed_memory();
    let mut rec = record::Record::new("stream");
    let n = 5000;
    let text = segment_job(n, 6000.0);
    for (mode, name) in [(Mode::CharacterCounting, "character counting"), (Mode::SendResponse, "send-response")] {
        let m = start(&["--speed", "max"], name.split(' ').next().unwrap());
        let (secs, r) = run(&text, &m.port, mode);
        let s = finish(m);
        println!(
            "mock-grbl --speed max, {name:>18}: {} lines in {secs:.3} s = {:.0} lines/s ({} bytes, max {} of {} RX bytes in flight; mock errors {}, bytes_dropped {})",
            r.lines_acked,
            r.lines_acked as f64 / secs,
            r.bytes_sent,
            r.max_rx_in_flight,
            r.rx_buffer,
            s["errors"],
            s["bytes_dropped"]
        );
        rec.add(&format!("5000 segments, {name}/lines per second"), r.lines_acked as f64 / secs, "lines/s");
    }
    let segments = 600;
    let text = segment_job(segments, 3000.0);
    let m = start(&["--speed", "realtime", "--baud", "115200"], "realtime");
    let (secs, r) = run(&text, &m.port, Mode::CharacterCounting);
    let s = finish(m);
    println!(
        "mock-grbl --speed realtime --baud 115200, {segments} x 1 mm at 3000 mm/min: {secs:.1} s wall, motion_seconds {:.2}, \
         est_seconds {:.2}, planner_starved {}, max {} RX bytes in flight",
        s["motion_seconds"].as_f64().unwrap(),
        r.est_seconds,
        s["planner_starved"],
        r.max_rx_in_flight
    );
    let motion = s["motion_seconds"].as_f64().unwrap();
    rec.add("600 segments realtime/estimate over motion", r.est_seconds / motion, "x");
    rec.add("600 segments realtime/planner starved", s["planner_starved"].as_f64().unwrap_or(0.0), "count");
    rec.finish();
}
