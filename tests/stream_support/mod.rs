//! Shared by the `stream_*` tests: the `mock-grbl` binary on a real pty, the `edgelit` binary,
//! generated jobs, and an independent reading of a job's burns to compare with the mock's burn log.
#![allow(dead_code)]

use edgelit::gcode::{build_job, GcodeOptions, JobSettings};
use edgelit::pattern::{Pattern, Polyline};
use edgelit::plan::PlanOptions;
use glam::DVec2;
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdout, Command, Stdio};
use std::time::Duration;

/// `target/<profile>/mock-grbl`, next to the edgelit binary under test (built if missing: it is
/// a workspace member, but cargo only builds the binaries of the package under test).
pub fn mock_grbl() -> PathBuf {
    let edgelit = PathBuf::from(env!("CARGO_BIN_EXE_edgelit"));
    let dir = edgelit.parent().unwrap();
    let path = dir.join("mock-grbl");
    if !path.exists() {
        let release = dir.file_name().is_some_and(|n| n == "release");
        let mut cmd = Command::new(env!("CARGO"));
        cmd.args(["build", "-p", "mock-device", "--bin", "mock-grbl"]);
        if release {
            cmd.arg("--release");
        }
        let status = cmd.status().expect("cargo build -p mock-device");
        assert!(status.success(), "building mock-grbl failed");
    }
    path
}

/// A running `mock-grbl` on a pty, with its summary and burn log in a temp folder.
pub struct MockProc {
    child: Child,
    stdout: BufReader<ChildStdout>,
    /// The pty path of the current connection.
    pub port: String,
    /// The temp folder.
    pub dir: tempfile::TempDir,
}

impl MockProc {
    /// Starts `mock-grbl --speed max` plus `args`.
    pub fn start(args: &[&str]) -> MockProc {
        Self::start_at("max", args)
    }

    /// Starts `mock-grbl --speed SPEED` plus `args`.
    pub fn start_at(speed: &str, args: &[&str]) -> MockProc {
        let dir = tempfile::tempdir().unwrap();
        let mut child = Command::new(mock_grbl())
            .args(["--speed", speed, "--summary", "summary.json", "--burn-log", "burns.jsonl", "--exit-on-stdin-eof"])
            .args(args)
            .current_dir(dir.path())
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .unwrap();
        let mut stdout = BufReader::new(child.stdout.take().unwrap());
        let mut first = String::new();
        stdout.read_line(&mut first).unwrap();
        let port = first.trim().strip_prefix("pty ").unwrap_or(first.trim()).to_string();
        MockProc { child, stdout, port, dir }
    }

    /// After a disconnect fault: the new pty the mock announced.
    pub fn next_port(&mut self) -> String {
        let mut line = String::new();
        self.stdout.read_line(&mut line).unwrap();
        self.port = line.trim().strip_prefix("pty ").expect("pty line").to_string();
        self.port.clone()
    }

    /// A path in the temp folder.
    pub fn path(&self, name: &str) -> PathBuf {
        self.dir.path().join(name)
    }

    /// Writes raw bytes to the controller as an operator's terminal would (e.g. `$X`).
    pub fn operator_writes(&self, bytes: &[u8]) {
        let mut p = serialport::new(&self.port, 115_200).timeout(Duration::from_millis(50)).open().unwrap();
        p.write_all(bytes).unwrap();
        std::thread::sleep(Duration::from_millis(300));
        let mut sink = [0u8; 4096];
        let _ = std::io::Read::read(&mut p, &mut sink);
    }

    /// Ends the session (stdin EOF); returns the summary and the burns.
    pub fn finish(mut self) -> (serde_json::Value, Vec<Burn>) {
        drop(self.child.stdin.take());
        let status = self.child.wait().unwrap();
        assert!(status.success(), "mock-grbl failed");
        let summary = serde_json::from_str(&std::fs::read_to_string(self.path("summary.json")).unwrap()).unwrap();
        let burns = read_burns(&self.path("burns.jsonl"));
        (summary, burns)
    }
}

impl Drop for MockProc {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// One burned move from the mock's burn log.
#[derive(Debug, Clone, Copy)]
pub struct Burn {
    pub from: [f64; 2],
    pub to: [f64; 2],
}

pub fn read_burns(path: &Path) -> Vec<Burn> {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    text.lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let v: serde_json::Value = serde_json::from_str(l).unwrap();
            let p = |k: &str| [v[k][0].as_f64().unwrap(), v[k][1].as_f64().unwrap()];
            Burn { from: p("from"), to: p("to") }
        })
        .collect()
}

/// Runs the `edgelit` binary; returns the exit code, the JSON on stdout and stderr.
pub fn edgelit(args: &[&str]) -> (i32, serde_json::Value, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_edgelit")).args(args).stdin(Stdio::null()).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    let json = serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|_| panic!("no JSON on stdout: {:?}\nstderr: {stderr}", String::from_utf8_lossy(&out.stdout)));
    (out.status.code().unwrap_or(-1), json, stderr)
}

/// `edgelit send JOB --port PORT --json` plus `extra`.
pub fn send(job: &Path, port: &str, extra: &[&str]) -> (i32, serde_json::Value, String) {
    let mut args = vec!["send", job.to_str().unwrap(), "--port", port, "--json"];
    args.extend_from_slice(extra);
    edgelit(&args)
}

/// A generated lamp-like job (`edgelit gcode`'s library path): a star of engraved spokes made of
/// short segments, a grid of lines, and a cut outline.
pub fn lamp_job(spokes: usize, segment_mm: f64) -> (String, f64) {
    let mut engrave = Vec::new();
    let c = DVec2::new(60.0, 50.0);
    for k in 0..spokes {
        let a = k as f64 / spokes as f64 * std::f64::consts::TAU;
        let d = DVec2::new(a.cos(), a.sin());
        let n = (30.0 / segment_mm).round() as usize;
        let pts: Vec<DVec2> = (0..=n).map(|i| c + d * (5.0 + i as f64 * segment_mm)).collect();
        engrave.push(Polyline::open(pts));
    }
    for i in 0..4 {
        let y = 10.0 + i as f64 * 3.0;
        engrave.push(Polyline::open(vec![DVec2::new(10.0, y), DVec2::new(40.0, y + 1.0)]));
    }
    let cut = vec![Polyline {
        points: vec![DVec2::new(2.0, 2.0), DVec2::new(118.0, 2.0), DVec2::new(118.0, 98.0), DVec2::new(2.0, 98.0)],
        closed: true,
    }];
    let pattern = Pattern { engrave, cut };
    let opts = GcodeOptions {
        source: "test".into(),
        plan: PlanOptions { budget_ms: 0, ..PlanOptions::default() },
        plate_height_mm: None,
    };
    let job = build_job(&pattern, &JobSettings::default(), &opts).unwrap();
    (job.text(), job.report.est_seconds)
}

/// A job of `n` straight 1 mm segments at `feed` (a zigzag raster inside 100 × 80 mm).
pub fn segment_job(n: usize, feed: f64) -> String {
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

/// Burned segments of a G-code text read independently: G1/G2/G3 moves with M3/M4 on and S > 0.
/// (Only what the generated jobs use: G0/G1, G90/G91, M3/M4/M5, S, F, `;` comments.)
pub fn job_burns(text: &str) -> Vec<Burn> {
    let mut out = Vec::new();
    let (mut pos, mut s, mut on, mut rel, mut motion) = ([0.0f64; 2], 0.0f64, false, false, 0u32);
    for raw in text.lines() {
        let line = raw.split(';').next().unwrap().to_ascii_uppercase().replace(' ', "");
        let mut words = Vec::new();
        let mut cur: Option<(char, String)> = None;
        for c in line.chars() {
            if c.is_ascii_alphabetic() {
                if let Some(w) = cur.take() {
                    words.push(w);
                }
                cur = Some((c, String::new()));
            } else if let Some((_, v)) = cur.as_mut() {
                v.push(c);
            }
        }
        words.extend(cur);
        let mut target = pos;
        let mut axis = false;
        for (l, v) in &words {
            let n: f64 = v.parse().unwrap_or(f64::NAN);
            match l {
                'G' if n == 0.0 || n == 1.0 => motion = n as u32,
                'G' if n == 90.0 => rel = false,
                'G' if n == 91.0 => rel = true,
                'M' if n == 3.0 || n == 4.0 => on = true,
                'M' if n == 5.0 => on = false,
                'S' => s = n,
                'X' | 'Y' => {
                    let a = (*l == 'Y') as usize;
                    target[a] = if rel { target[a] + n } else { n };
                    axis = true;
                }
                _ => {}
            }
        }
        if axis {
            if motion == 1 && on && s > 0.0 && target != pos {
                out.push(Burn { from: pos, to: target });
            }
            pos = target;
        }
    }
    out
}

fn dist_to_segment(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> (f64, f64) {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len2 = dx * dx + dy * dy;
    let t = (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2).clamp(0.0, 1.0);
    let q = [a[0] + t * dx, a[1] + t * dy];
    (((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt(), t * len2.sqrt())
}

/// Tolerance of the burn comparison, mm: the mock moves in whole steps (`$100` = 250 steps/mm on
/// the K40, 0.004 mm), the job has 3 decimals.
pub const TOL: f64 = 6e-3;

/// Burns that lie on no job segment (each burn's two ends on one job segment).
pub fn burns_not_in_job(job: &[Burn], burns: &[Burn]) -> Vec<Burn> {
    burns
        .iter()
        .filter(|b| {
            !job.iter()
                .any(|j| dist_to_segment(b.from, j.from, j.to).0 < TOL && dist_to_segment(b.to, j.from, j.to).0 < TOL)
        })
        .copied()
        .collect()
}

/// Job segments not completely covered by the burns lying on them.
pub fn job_segments_missing(job: &[Burn], burns: &[Burn]) -> Vec<(usize, Burn)> {
    let mut missing = Vec::new();
    for (i, j) in job.iter().enumerate() {
        let len = ((j.to[0] - j.from[0]).powi(2) + (j.to[1] - j.from[1]).powi(2)).sqrt();
        let mut spans: Vec<(f64, f64)> = burns
            .iter()
            .filter_map(|b| {
                let (d0, t0) = dist_to_segment(b.from, j.from, j.to);
                let (d1, t1) = dist_to_segment(b.to, j.from, j.to);
                (d0 < TOL && d1 < TOL).then_some((t0.min(t1), t0.max(t1)))
            })
            .collect();
        spans.sort_by(|a, b| a.0.partial_cmp(&b.0).unwrap());
        let mut reach = 0.0f64;
        for (a, b) in spans {
            if a > reach + TOL {
                break;
            }
            reach = reach.max(b);
        }
        if reach < len - TOL {
            missing.push((i, *j));
        }
    }
    missing
}

/// Asserts the burns are exactly the job: no segment missing, none burned that was not in it.
pub fn assert_burns_match(job_text: &str, burns: &[Burn], what: &str) {
    let job = job_burns(job_text);
    assert!(!job.is_empty());
    let extra = burns_not_in_job(&job, burns);
    assert!(extra.is_empty(), "{what}: {} burns not in the job, first {:?}", extra.len(), extra.first());
    let missing = job_segments_missing(&job, burns);
    assert!(
        missing.is_empty(),
        "{what}: {} of {} job segments not burned, first {:?}",
        missing.len(),
        job.len(),
        missing.first()
    );
}

/// Every byte the host sent, in order, from a mock transcript (`--transcript FILE`: lines
/// `<wall> <sim> > <escaped bytes>` for host-to-device chunks); empty when the file is missing
/// (the port was never opened).
pub fn host_bytes(transcript: &Path) -> Vec<u8> {
    transcript_chunks(transcript).into_iter().filter(|(to_device, _)| *to_device).flat_map(|(_, b)| b).collect()
}

/// Every chunk of a mock transcript in order: (true for host to device, its bytes).
pub fn transcript_chunks(transcript: &Path) -> Vec<(bool, Vec<u8>)> {
    let text = std::fs::read_to_string(transcript).unwrap_or_default();
    let mut chunks = Vec::new();
    for line in text.lines() {
        let mut parts = line.splitn(4, ' ');
        let (_, _, dir, body) = (parts.next(), parts.next(), parts.next(), parts.next().unwrap_or(""));
        let to_device = match dir {
            Some(">") => true,
            Some("<") => false,
            _ => continue,
        };
        let mut bytes = Vec::new();
        let b = body.as_bytes();
        let mut i = 0;
        while i < b.len() {
            if b[i] == b'\\' && i + 1 < b.len() {
                match b[i + 1] {
                    b'n' => bytes.push(b'\n'),
                    b'r' => bytes.push(b'\r'),
                    b't' => bytes.push(b'\t'),
                    b'\\' => bytes.push(b'\\'),
                    b'x' => {
                        bytes.push(u8::from_str_radix(&body[i + 2..i + 4], 16).unwrap());
                        i += 2;
                    }
                    other => panic!("unknown escape \\{}", other as char),
                }
                i += 2;
            } else {
                bytes.push(b[i]);
                i += 1;
            }
        }
        chunks.push((to_device, bytes));
    }
    chunks
}
