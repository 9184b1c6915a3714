//! The real `mock-grbl` binary on a real pty, opened by path with serialport exactly as a user
//! opens /dev/ttyUSB0. Byte-exact transcripts of the behaviours senders got wrong.

use serialport::SerialPort;
use std::io::{BufRead, BufReader, Read, Write};
use std::path::PathBuf;
use std::process::{Child, ChildStdout, Command, Stdio};
use std::time::{Duration, Instant};

const BANNER: &str = "\r\nGrbl 1.1h ['$' for help]\r\n";

struct MockProc {
    child: Child,
    _stdout: BufReader<ChildStdout>,
    first_line: String,
    dir: PathBuf,
}

impl MockProc {
    fn start(name: &str, args: &[&str]) -> MockProc {
        let dir =
            std::env::temp_dir().join(format!("mock-grbl-test-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let mut child = Command::new(env!("CARGO_BIN_EXE_mock-grbl"))
            .args(args)
            .arg("--exit-on-stdin-eof")
            .current_dir(&dir)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .unwrap();
        let mut stdout = BufReader::new(child.stdout.take().unwrap());
        let mut first_line = String::new();
        stdout.read_line(&mut first_line).unwrap();
        MockProc {
            child,
            _stdout: stdout,
            first_line: first_line.trim_end().to_string(),
            dir,
        }
    }

    fn open(&self) -> Box<dyn SerialPort> {
        let path = self.first_line.strip_prefix("pty ").expect("pty line");
        serialport::new(path, 115_200)
            .timeout(Duration::from_millis(20))
            .open()
            .unwrap()
    }

    /// Ends the session the way a script does (stdin EOF) and waits for the files.
    fn finish(mut self) -> PathBuf {
        drop(self.child.stdin.take());
        let status = self.child.wait().unwrap();
        assert!(status.success());
        self.dir.clone()
    }
}

impl Drop for MockProc {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Reads until `done` holds for everything read so far, or fails after `limit`.
fn read_until(port: &mut dyn SerialPort, limit: Duration, done: impl Fn(&str) -> bool) -> String {
    let end = Instant::now() + limit;
    let mut got = Vec::new();
    let mut buf = [0u8; 1024];
    while Instant::now() < end {
        match port.read(&mut buf) {
            Ok(n) => got.extend_from_slice(&buf[..n]),
            Err(e) if e.kind() == std::io::ErrorKind::TimedOut => {}
            Err(e) => panic!("read: {e}"),
        }
        if done(&String::from_utf8_lossy(&got)) {
            break;
        }
    }
    String::from_utf8_lossy(&got).into_owned()
}

fn exchange(port: &mut dyn SerialPort, send: &[u8], expect: &str) {
    port.write_all(send).unwrap();
    let got = read_until(port, Duration::from_secs(5), |s| s.len() >= expect.len());
    assert_eq!(
        got,
        expect,
        "after sending {:?}",
        String::from_utf8_lossy(send)
    );
}

/// Reads for a moment and asserts that nothing at all arrives.
fn assert_silent(port: &mut dyn SerialPort, ms: u64) {
    let got = read_until(port, Duration::from_millis(ms), |s| !s.is_empty());
    assert_eq!(got, "", "expected silence");
}

#[test]
fn banner_replies_and_errors_byte_exact() {
    let mock = MockProc::start("basic", &["--speed", "max"]);
    assert!(
        mock.first_line.starts_with("pty /dev/pts/"),
        "{}",
        mock.first_line
    );
    let mut port = mock.open();
    let banner = read_until(&mut *port, Duration::from_secs(5), |s| {
        s.ends_with("help]\r\n")
    });
    assert_eq!(banner, BANNER);
    exchange(&mut *port, b"G21\r\n", "ok\r\nok\r\n");
    exchange(
        &mut *port,
        b"$I\n",
        "[VER:1.1h.20190830:]\r\n[OPT:V,15,128]\r\nok\r\n",
    );
    exchange(
        &mut *port,
        b"G5\nG0 G1 X1\nG1 X1\nX1e-3\n",
        "error:20\r\nerror:24\r\nerror:22\r\nerror:20\r\n",
    );
    let long = format!("G1X{}\n", "9".repeat(79));
    exchange(&mut *port, long.as_bytes(), "error:11\r\n");
    exchange(&mut *port, b"$32=0\n", "ok\r\n");
    port.write_all(b"$$\n").unwrap();
    let settings = read_until(&mut *port, Duration::from_secs(5), |s| {
        s.ends_with("ok\r\n")
    });
    assert!(settings.starts_with("$0=10\r\n$1=25\r\n"), "{settings}");
    assert!(settings.contains("$32=0\r\n$100=250.000\r\n"), "{settings}");
    assert!(settings.ends_with("$132=200.000\r\nok\r\n"), "{settings}");
    drop(port);
    mock.finish();
}

#[test]
fn blast_without_flow_control_drops_bytes_like_the_firmware() {
    // Slow moves in realtime: the first block lasts seconds, longer than the whole blast takes
    // at 115200 baud, so exactly 15 blocks + 1 waiting line + 128 buffered bytes are taken.
    let mock = MockProc::start(
        "blast",
        &["--speed", "realtime", "--summary", "summary.json"],
    );
    let mut port = mock.open();
    read_until(&mut *port, Duration::from_secs(5), |s| {
        s.ends_with("help]\r\n")
    });
    // The first move is 100 mm at 100 mm/min (a minute); the others 1 mm each.
    let lines: Vec<String> = (100..229).map(|i| format!("G1X{i:03}.000F100\n")).collect();
    assert!(lines.iter().all(|l| l.len() == 15));
    let blast: String = lines.concat();
    port.write_all(blast.as_bytes()).unwrap();
    let got = read_until(&mut *port, Duration::from_millis(700), |_| false);
    assert_eq!(got, "ok\r\n".repeat(15));
    // `?` still answers while oks are withheld.
    port.write_all(b"?").unwrap();
    let status = read_until(&mut *port, Duration::from_secs(2), |s| s.ends_with(">\r\n"));
    assert!(status.starts_with("<Run|MPos:"), "{status}");
    exchange(
        &mut *port,
        b"\x18",
        &format!("ALARM:3\r\nok\r\n{BANNER}[MSG:'$H'|'$X' to unlock]\r\n"),
    );
    drop(port);
    let dir = mock.finish();
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["bytes_dropped"], 129 * 15 - 16 * 15 - 128);
    assert_eq!(summary["lines"], 16);
    assert_eq!(summary["oks"], 16);
}

#[test]
fn critical_alarm_silences_even_status_until_ctrl_x() {
    let mock = MockProc::start("critical", &["--speed", "max", "--homing"]);
    let mut port = mock.open();
    let boot = read_until(&mut *port, Duration::from_secs(5), |s| {
        s.ends_with("unlock]\r\n")
    });
    assert_eq!(boot, format!("{BANNER}[MSG:'$H'|'$X' to unlock]\r\n"));
    exchange(&mut *port, b"G0X-5\n", "error:9\r\n");
    exchange(&mut *port, b"$H\n$20=1\n", "ok\r\nok\r\n");
    exchange(
        &mut *port,
        b"G0X10\n",
        "ALARM:2\r\n[MSG:Reset to continue]\r\n",
    );
    port.write_all(b"?$X\n?").unwrap();
    assert_silent(&mut *port, 300);
    exchange(
        &mut *port,
        b"\x18",
        &format!("ok\r\n{BANNER}[MSG:'$H'|'$X' to unlock]\r\n"),
    );
    exchange(
        &mut *port,
        b"?",
        "<Alarm|MPos:-1.000,-1.000,-1.000|FS:0,0|WCO:0.000,0.000,0.000>\r\n",
    );
    exchange(&mut *port, b"$X\n", "[MSG:Caution: Unlocked]\r\nok\r\n");
}

#[test]
fn check_mode_transcript() {
    let mock = MockProc::start("check", &["--speed", "max", "--burn-log", "burn.jsonl"]);
    let mut port = mock.open();
    read_until(&mut *port, Duration::from_secs(5), |s| {
        s.ends_with("help]\r\n")
    });
    exchange(&mut *port, b"$C\n", "[MSG:Enabled]\r\nok\r\n");
    exchange(
        &mut *port,
        b"G1 X10 F500 M4 S800\nG2 X10\nG1 Y5\n",
        "ok\r\nerror:35\r\nok\r\n",
    );
    exchange(
        &mut *port,
        b"?",
        "<Check|MPos:0.000,0.000,0.000|FS:0,0|WCO:0.000,0.000,0.000>\r\n",
    );
    exchange(
        &mut *port,
        b"$C\n",
        &format!("[MSG:Disabled]\r\nok\r\n{BANNER}"),
    );
    exchange(
        &mut *port,
        b"$G\n",
        "[GC:G0 G54 G17 G21 G90 G94 M5 M9 T0 F0 S0]\r\nok\r\n",
    );
    drop(port);
    let dir = mock.finish();
    assert_eq!(std::fs::read_to_string(dir.join("burn.jsonl")).unwrap(), "");
}

/// A character-counting streamer (the interface.md rule), as edgelit's will be.
fn stream_char_counting(port: &mut dyn SerialPort, program: &[String]) -> Vec<String> {
    let mut in_flight: std::collections::VecDeque<usize> = Default::default();
    let mut replies = Vec::new();
    let mut pending = String::new();
    let mut next = 0;
    let mut buf = [0u8; 512];
    let end = Instant::now() + Duration::from_secs(30);
    while (next < program.len() || !in_flight.is_empty()) && Instant::now() < end {
        while next < program.len() && in_flight.iter().sum::<usize>() + program[next].len() <= 128 {
            port.write_all(program[next].as_bytes()).unwrap();
            in_flight.push_back(program[next].len());
            next += 1;
        }
        match port.read(&mut buf) {
            Ok(n) => pending.push_str(&String::from_utf8_lossy(&buf[..n])),
            Err(e) if e.kind() == std::io::ErrorKind::TimedOut => {}
            Err(e) => panic!("{e}"),
        }
        while let Some(i) = pending.find("\r\n") {
            let line: String = pending.drain(..i + 2).collect();
            let line = line.trim_end().to_string();
            if line == "ok" || line.starts_with("error:") {
                in_flight.pop_front();
                replies.push(line);
            }
        }
    }
    replies
}

#[test]
fn timing_and_burn_log_of_a_streamed_job() {
    let mock = MockProc::start(
        "timing",
        &[
            "--speed",
            "max",
            "--summary",
            "summary.json",
            "--burn-log",
            "burn.jsonl",
            "--png",
            "plate.png",
        ],
    );
    let mut port = mock.open();
    read_until(&mut *port, Duration::from_secs(5), |s| {
        s.ends_with("help]\r\n")
    });
    // A 40 mm square burned at 3000 mm/min (50 mm/s): four right-angle corners.
    let mut program = vec!["G21 G90\n".to_string(), "M4 S600\n".to_string()];
    let corners = [(40.0, 0.0), (40.0, 40.0), (0.0, 40.0), (0.0, 0.0)];
    for (i, (x, y)) in corners.iter().enumerate() {
        let f = if i == 0 { " F3000" } else { "" };
        program.push(format!("G1 X{x:.3} Y{y:.3}{f}\n"));
    }
    program.push("M5\n".to_string());
    let replies = stream_char_counting(&mut *port, &program);
    assert_eq!(replies, vec!["ok"; program.len()]);
    drop(port);
    let dir = mock.finish();
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    // Analytic: each 40 mm side accelerates from / decelerates to the junction speed of a 90°
    // corner, v_j² = a·δ·s/(1-s) with a = 3000·√2 (junction unit vector), s = sin 45°; the first
    // side starts from rest and the last stops.
    let (a, vn, d) = (3000.0f64, 50.0f64, 40.0f64);
    let s = 0.5f64.sqrt();
    let vj = (3000.0 * 2f64.sqrt() * 0.010 * s / (1.0 - s)).sqrt();
    let side = |v0: f64, v1: f64| {
        (vn - v0) / a
            + (vn - v1) / a
            + (d - (vn * vn - v0 * v0) / (2.0 * a) - (vn * vn - v1 * v1) / (2.0 * a)) / vn
    };
    let expected = side(0.0, vj) + 2.0 * side(vj, vj) + side(vj, 0.0);
    let got = summary["motion_seconds"].as_f64().unwrap();
    assert!(
        (got - expected).abs() / expected < 0.01,
        "{got} vs {expected}"
    );
    assert_eq!(summary["planner_starved"], 0);
    assert_eq!(summary["oks"], program.len() as u64);
    // The burn log is the four G1 moves, in order.
    let log = std::fs::read_to_string(dir.join("burn.jsonl")).unwrap();
    let records: Vec<serde_json::Value> = log
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(records.len(), 4);
    let mut from = (0.0, 0.0);
    for (r, (x, y)) in records.iter().zip(corners) {
        assert_eq!(r["from"], serde_json::json!([from.0, from.1, 0.0]));
        assert_eq!(r["to"], serde_json::json!([x, y, 0.0]));
        assert_eq!(r["s"], 600.0);
        assert_eq!(r["feed"], 3000.0);
        assert_eq!(r["mode"], "M4");
        from = (x, y);
    }
    let png = std::fs::read(dir.join("plate.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
}

#[test]
fn link_symlink_points_at_the_pty() {
    let link = std::env::temp_dir().join(format!("ttyGRBL-test-{}", std::process::id()));
    let mock = MockProc::start(
        "link",
        &["--speed", "max", "--link", link.to_str().unwrap()],
    );
    let target = std::fs::read_link(&link).unwrap();
    assert_eq!(
        Some(target.to_str().unwrap()),
        mock.first_line.strip_prefix("pty ")
    );
    let mut port = serialport::new(link.to_str().unwrap(), 115_200)
        .timeout(Duration::from_millis(20))
        .open()
        .unwrap();
    let banner = read_until(&mut *port, Duration::from_secs(5), |s| {
        s.ends_with("help]\r\n")
    });
    assert_eq!(banner, BANNER);
    drop(port);
    mock.finish();
    assert!(!link.exists(), "the symlink is removed at the end");
}

#[test]
fn tcp_link_speaks_the_same_protocol() {
    let mock = MockProc::start("tcp", &["--tcp", "127.0.0.1:0", "--speed", "max"]);
    let addr = mock
        .first_line
        .strip_prefix("tcp ")
        .expect("tcp line")
        .to_string();
    assert!(
        addr.starts_with("127.0.0.1:") && !addr.ends_with(":0"),
        "{addr}"
    );
    let mut s = std::net::TcpStream::connect(&addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    s.write_all(b"G4P0\n").unwrap();
    let mut got = Vec::new();
    let expect = format!("{BANNER}ok\r\n");
    let mut buf = [0u8; 256];
    while got.len() < expect.len() {
        let n = s.read(&mut buf).unwrap();
        assert!(n > 0);
        got.extend_from_slice(&buf[..n]);
    }
    assert_eq!(String::from_utf8(got).unwrap(), expect);
}

#[test]
fn bad_command_lines_exit_non_zero_with_a_message() {
    let run = |args: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_mock-grbl"))
            .args(args)
            .stdin(Stdio::null())
            .output()
            .unwrap()
    };
    let out = run(&["--settings", "/nonexistent/grbl.txt"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent/grbl.txt"));
    let out = run(&["--fault", "melt:3"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown kind"));
    let out = run(&["--speed", "warp"]);
    assert!(!out.status.success());
    let bad = std::env::temp_dir().join(format!("mock-grbl-bad-{}.txt", std::process::id()));
    std::fs::write(&bad, "$110=24000\nG0 X1\n").unwrap();
    let out = run(&["--settings", bad.to_str().unwrap()]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("line 2"));
}
