//! The in-process mock ([`Mock`]) driven through its byte stream: faults, streaming styles, and
//! the clock rule that makes motion time independent of streaming speed.

use mock_device::session::SessionReport;
use mock_device::{Fault, GrblConfig, Mock, MockStream, SessionConfig, Speed};
use std::io::{ErrorKind, Read, Write};
use std::time::{Duration, Instant};

const BANNER: &str = "\r\nGrbl 1.1h ['$' for help]\r\n";

fn spawn(faults: Vec<Fault>, speed: Speed) -> (mock_device::MockHandle, MockStream) {
    let mock = Mock::spawn(SessionConfig {
        grbl: GrblConfig {
            faults,
            ..GrblConfig::default()
        },
        speed,
        ..SessionConfig::default()
    })
    .unwrap();
    let mut s = mock.stream();
    s.set_read_timeout(Duration::from_millis(10));
    (mock, s)
}

/// Reads until `n` bytes arrived or `limit` passed; `None` at end of stream.
fn read_n(s: &mut MockStream, n: usize, limit: Duration) -> Option<Vec<u8>> {
    let end = Instant::now() + limit;
    let mut got = Vec::new();
    let mut buf = [0u8; 512];
    while got.len() < n && Instant::now() < end {
        match s.read(&mut buf) {
            Ok(0) => return None,
            Ok(k) => got.extend_from_slice(&buf[..k]),
            Err(e) if e.kind() == ErrorKind::TimedOut => {}
            Err(e) => panic!("{e}"),
        }
    }
    Some(got)
}

fn read_text(s: &mut MockStream, n: usize) -> String {
    String::from_utf8(read_n(s, n, Duration::from_secs(5)).unwrap()).unwrap()
}

/// A polyline "raster": 40 segments with alternating 5° and 90° turns, burned at 6000 mm/min.
fn job() -> Vec<String> {
    let mut v = vec![
        "G21G90\n".to_string(),
        "M4S300\n".to_string(),
        "F6000\n".to_string(),
    ];
    let (mut x, mut y) = (0.0f64, 0.0f64);
    for i in 0..40 {
        let angle = if i % 2 == 0 { 0.0f64 } else { 5.0f64 } + 90.0 * ((i / 4) % 4) as f64;
        let (dx, dy) = (angle.to_radians().cos(), angle.to_radians().sin());
        x += 3.0 * dx;
        y += 3.0 * dy;
        v.push(format!("G1X{x:.3}Y{y:.3}S{}\n", 200 + 10 * i));
    }
    v.push("M5\n".to_string());
    v
}

fn count_replies(s: &mut MockStream, pending: &mut String, replies: &mut usize) {
    let mut buf = [0u8; 512];
    match s.read(&mut buf) {
        Ok(n) => pending.push_str(&String::from_utf8_lossy(&buf[..n])),
        Err(e) if e.kind() == ErrorKind::TimedOut => {}
        Err(e) => panic!("{e}"),
    }
    while let Some(i) = pending.find("\r\n") {
        let line: String = pending.drain(..i + 2).collect();
        if line.starts_with("ok") || line.starts_with("error") {
            *replies += 1;
        }
    }
}

fn send_response(program: &[String]) -> SessionReport {
    let (mock, mut s) = spawn(vec![], Speed::Max);
    read_text(&mut s, BANNER.len());
    let (mut pending, mut replies) = (String::new(), 0);
    for (i, line) in program.iter().enumerate() {
        s.write_all(line.as_bytes()).unwrap();
        while replies <= i {
            count_replies(&mut s, &mut pending, &mut replies);
        }
    }
    mock.stop().unwrap()
}

fn char_counting(program: &[String]) -> SessionReport {
    let (mock, mut s) = spawn(vec![], Speed::Max);
    read_text(&mut s, BANNER.len());
    let (mut pending, mut replies) = (String::new(), 0);
    let mut sent = 0;
    let mut in_flight = std::collections::VecDeque::new();
    while replies < program.len() {
        while sent < program.len() && in_flight.iter().sum::<usize>() + program[sent].len() <= 128 {
            s.write_all(program[sent].as_bytes()).unwrap();
            in_flight.push_back(program[sent].len());
            sent += 1;
        }
        let before = replies;
        count_replies(&mut s, &mut pending, &mut replies);
        for _ in before..replies {
            in_flight.pop_front();
        }
    }
    mock.stop().unwrap()
}

#[test]
fn motion_time_does_not_depend_on_the_streaming_style() {
    let program = job();
    let a = send_response(&program);
    let b = char_counting(&program);
    assert_eq!(a.summary.oks, program.len() as u64);
    assert_eq!(b.summary.oks, program.len() as u64);
    assert_eq!(a.summary.planner_starved, 0);
    assert_eq!(b.summary.planner_starved, 0);
    assert_eq!(a.burns.len(), 40);
    assert!(a.summary.motion_seconds > 40.0 * 3.0 / 100.0);
    assert!(
        (a.summary.motion_seconds - b.summary.motion_seconds).abs() < 1e-9,
        "{} vs {}",
        a.summary.motion_seconds,
        b.summary.motion_seconds
    );
    // Laser mode: S changes between G1 moves do not stop the machine, so every move but the
    // last ends at the next one's start time.
    for w in a.burns.windows(2) {
        assert_eq!(w[0].t1, w[1].t0);
        assert_eq!(w[0].to, w[1].from);
    }
    assert_eq!(a.burns[39].s, 590.0);
}

#[test]
fn drop_byte_loses_every_nth_received_byte() {
    let (mock, mut s) = spawn(vec![Fault::DropByte(5)], Speed::Max);
    read_text(&mut s, BANNER.len());
    // Bytes 5, 10, 15, 20 are lost: "21\n" (no letter), "G1\n" and "G2\n" (motion without
    // a feed rate), and a line without its end.
    s.write_all(&b"G21\n".repeat(5)).unwrap();
    let expected = "ok\r\nerror:1\r\nerror:22\r\nerror:22\r\n";
    let got = read_n(&mut s, expected.len() + 1, Duration::from_millis(300)).unwrap();
    assert_eq!(
        String::from_utf8(got).unwrap(),
        expected,
        "and nothing more"
    );
    let report = mock.stop().unwrap();
    assert_eq!(report.summary.lines, 4);
    assert_eq!(
        report.summary.bytes_dropped, 0,
        "noise is not an RX overflow"
    );
}

#[test]
fn garble_flips_a_bit_in_every_nth_reply_byte() {
    let (mock, mut s) = spawn(vec![Fault::Garble(1)], Speed::Max);
    let banner = read_n(&mut s, BANNER.len(), Duration::from_secs(5)).unwrap();
    let flipped: Vec<u8> = BANNER.bytes().map(|b| b ^ 1).collect();
    assert_eq!(banner, flipped);
    s.write_all(b"G21\n").unwrap();
    assert_eq!(
        read_n(&mut s, 4, Duration::from_secs(5)).unwrap(),
        b"nj\x0c\x0b"
    );
    mock.stop().unwrap();
}

#[test]
fn disconnect_after_lines_drops_the_link_and_a_reconnect_finds_the_same_machine() {
    let (mut mock, mut s) = spawn(vec![Fault::DisconnectAfter(2)], Speed::Max);
    read_text(&mut s, BANNER.len());
    s.write_all(b"G92X7\nG21\nG21\n").unwrap();
    let mut got = Vec::new();
    while let Some(chunk) = read_n(&mut s, 1, Duration::from_secs(5)) {
        got.extend(chunk);
    }
    assert_eq!(
        String::from_utf8(got).unwrap(),
        "ok\r\nok\r\n",
        "then end of stream"
    );
    let mut s = mock.reconnect();
    s.set_read_timeout(Duration::from_millis(10));
    s.write_all(b"$#\n").unwrap();
    let params = read_text(&mut s, 200);
    assert!(params.contains("[G92:-7.000,0.000,0.000]"), "{params}");
    mock.stop().unwrap();
}

#[test]
fn door_after_lines_stops_the_job_until_cycle_start() {
    let (mock, mut s) = spawn(vec![Fault::DoorAfter(1)], Speed::Max);
    read_text(&mut s, BANNER.len());
    s.write_all(b"G0X5\n").unwrap();
    assert_eq!(read_text(&mut s, 21), "ok\r\n[MSG:Check Door]\r\n");
    s.write_all(b"?").unwrap();
    let status = read_text(&mut s, 10);
    assert!(status.starts_with("<Door:"), "{status}");
    std::thread::sleep(Duration::from_millis(50));
    s.write_all(b"~").unwrap();
    std::thread::sleep(Duration::from_millis(50));
    s.write_all(b"?").unwrap();
    let status = read_text(&mut s, 30);
    assert!(
        status.starts_with("<Idle|MPos:5.000,0.000,0.000"),
        "{status}"
    );
    mock.stop().unwrap();
}

#[test]
fn stall_ok_delays_each_ok_in_realtime() {
    let (mock, mut s) = spawn(vec![Fault::StallOk(200)], Speed::Factor(1.0));
    read_text(&mut s, BANNER.len());
    let t0 = Instant::now();
    s.write_all(b"G21\n").unwrap();
    assert_eq!(read_text(&mut s, 4), "ok\r\n");
    let waited = t0.elapsed();
    assert!(waited >= Duration::from_millis(195), "{waited:?}");
    assert!(waited < Duration::from_millis(1500), "{waited:?}");
    mock.stop().unwrap();
}

#[test]
fn transcript_and_burn_log_files() {
    let dir = std::env::temp_dir().join(format!("mock-inproc-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mock = Mock::spawn(SessionConfig {
        speed: Speed::Max,
        transcript: Some(dir.join("t.txt")),
        burn_log: Some(dir.join("b.jsonl")),
        ..SessionConfig::default()
    })
    .unwrap();
    let mut s = mock.stream();
    s.set_read_timeout(Duration::from_millis(10));
    read_text(&mut s, BANNER.len());
    s.write_all(b"G1X5F600M3S1000\nG0X0\nG1Y2.5S500\nM5\n")
        .unwrap();
    assert_eq!(read_text(&mut s, 16), "ok\r\n".repeat(4));
    let report = mock.stop().unwrap();
    let transcript = std::fs::read_to_string(dir.join("t.txt")).unwrap();
    let lines: Vec<&str> = transcript.lines().collect();
    assert!(
        lines[0].ends_with(" < \\r\\nGrbl 1.1h ['$' for help]\\r\\n"),
        "{}",
        lines[0]
    );
    assert!(
        lines[1].ends_with(" > G1X5F600M3S1000\\nG0X0\\nG1Y2.5S500\\nM5\\n"),
        "{}",
        lines[1]
    );
    let log = std::fs::read_to_string(dir.join("b.jsonl")).unwrap();
    let records: Vec<mock_device::BurnRecord> = log
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    // The G0 in between burns nothing; the M3 moves are on record with their power.
    assert_eq!(records, report.burns);
    assert_eq!(records.len(), 2);
    assert_eq!(
        (records[0].from, records[0].to),
        ([0.0; 3], [5.0, 0.0, 0.0])
    );
    assert_eq!(
        (records[1].from, records[1].to),
        ([0.0; 3], [0.0, 2.5, 0.0])
    );
    assert_eq!((records[0].s, records[1].s), (1000.0, 500.0));
    assert_eq!(records[0].mode, "M3");
}
