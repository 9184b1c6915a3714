//! What every benchmark records, in a form the next engineer can compare: each bench collects
//! its figures in a [`Record`] and [`Record::finish`] writes them as JSON to
//! `target/bench-results/<bench>.json` (machine, date, git commit, the load average when the
//! bench ended, each figure with its unit and limit), then compares them with the committed baseline `benches/baselines/<bench>.json` when
//! there is one, printing each figure's change. `EDGELIT_BENCH_SAVE=1` also writes the results as
//! the new baseline (commit it with the change that moved the figures, and say why in the commit).
//!
//! Included by each bench with `#[path = "support/record.rs"] mod record;` (benches are separate
//! crates, so this is a file they share, not a library module).

#![allow(dead_code)]

use serde_json::{json, Value};
use std::path::{Path, PathBuf};

/// A bench's figures in the order they were measured.
pub struct Record {
    bench: String,
    figures: Vec<Value>,
}

impl Record {
    /// A record for the bench named `bench` (its file name without `.rs`).
    pub fn new(bench: &str) -> Self {
        Self { bench: bench.to_string(), figures: Vec::new() }
    }

    /// Records `value` in `unit` under `name`, which names the input and what was measured
    /// (`"happy-buddha/views seconds"`). Units: `s`, `MiB`, `x` (a ratio where lower is better,
    /// such as strokes over their lower bound) are better lower; a rate (`lines/s`) and `share`
    /// (0–1, such as a recall) are better higher.
    pub fn add(&mut self, name: &str, value: f64, unit: &str) {
        self.figures.push(json!({ "name": name, "value": value, "unit": unit }));
    }

    /// As [`Record::add`], with the limit for the figure (a floor or ceiling as the unit
    /// says), so the JSON shows at a glance whether it is met.
    pub fn add_with_limit(&mut self, name: &str, value: f64, unit: &str, limit: f64) {
        self.figures.push(json!({ "name": name, "value": value, "unit": unit, "limit": limit }));
    }

    /// Writes the results, compares them with the baseline, and saves a new baseline when
    /// `EDGELIT_BENCH_SAVE=1`. Problems writing are printed, never fatal: the figures were
    /// already printed by the bench.
    pub fn finish(self) {
        let root = Path::new(env!("CARGO_MANIFEST_DIR"));
        let doc = json!({
            "bench": self.bench,
            "machine": machine(),
            "unix_time": std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_secs())
                .unwrap_or(0),
            "commit": commit(root),
            "load_average": load_average(),
            "figures": self.figures,
        });
        let text = serde_json::to_string_pretty(&doc).expect("a JSON value serialises") + "\n";
        let out_dir = std::env::var_os("CARGO_TARGET_DIR")
            .map(PathBuf::from)
            .unwrap_or_else(|| root.join("target"))
            .join("bench-results");
        let out = out_dir.join(format!("{}.json", self.bench));
        match std::fs::create_dir_all(&out_dir).and_then(|_| std::fs::write(&out, &text)) {
            Ok(()) => println!("results: {}", out.display()),
            Err(e) => println!("results not written ({}): {e}", out.display()),
        }
        let baseline = root.join("benches/baselines").join(format!("{}.json", self.bench));
        match std::fs::read_to_string(&baseline) {
            Ok(old) => match serde_json::from_str::<Value>(&old) {
                Ok(old) => print_changes(&old, &doc),
                Err(e) => println!("baseline {} unreadable: {e}", baseline.display()),
            },
            Err(_) => println!("no baseline at {} (EDGELIT_BENCH_SAVE=1 writes one)", baseline.display()),
        }
        if std::env::var("EDGELIT_BENCH_SAVE").as_deref() == Ok("1") {
            let saved = std::fs::create_dir_all(baseline.parent().expect("has a folder"))
                .and_then(|_| std::fs::write(&baseline, &text));
            match saved {
                Ok(()) => println!("baseline saved: {}", baseline.display()),
                Err(e) => println!("baseline not saved ({}): {e}", baseline.display()),
            }
        }
    }
}

/// Whether more of `unit` is better (rates and ratios) or less (times, memory).
fn higher_is_better(unit: &str) -> bool {
    unit.ends_with("/s") || unit == "share"
}

/// One line per figure present in both: old → new and the change in percent, marked `worse`
/// beyond 5% in the wrong direction. The baseline's machine is printed, since figures from
/// another machine do not compare.
fn print_changes(old: &Value, new: &Value) {
    println!(
        "against the baseline from {} (commit {}, load average {}):",
        old["machine"]["cpu"], old["commit"], old["load_average"]
    );
    let figures = |v: &Value| v["figures"].as_array().cloned().unwrap_or_default();
    let before = figures(old);
    for f in figures(new) {
        let (Some(name), Some(value)) = (f["name"].as_str(), f["value"].as_f64()) else { continue };
        let Some(was) = before.iter().find(|b| b["name"] == name).and_then(|b| b["value"].as_f64()) else {
            println!("  {name}: {value:.4} (new)");
            continue;
        };
        let unit = f["unit"].as_str().unwrap_or("");
        let change = if was != 0.0 { 100.0 * (value - was) / was.abs() } else { 0.0 };
        let worse = if higher_is_better(unit) { change < -5.0 } else { change > 5.0 };
        println!("  {name}: {was:.4} -> {value:.4} {unit} ({change:+.1}%){}", if worse { "  worse" } else { "" });
    }
}

/// The CPU model and core count (from /proc on Linux; `unknown` elsewhere).
fn machine() -> Value {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
        })
        .unwrap_or_else(|| "unknown".into());
    let cores = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
    json!({ "cpu": cpu, "cores": cores, "os": std::env::consts::OS })
}

/// The 1, 5 and 15 minute load averages when the bench ended (from /proc/loadavg on Linux;
/// `null` elsewhere): on a shared machine, other builds slow a bench as much as a change does.
fn load_average() -> Value {
    std::fs::read_to_string("/proc/loadavg")
        .ok()
        .and_then(|t| t.split_whitespace().take(3).map(|x| x.parse::<f64>().ok()).collect::<Option<Vec<f64>>>())
        .map_or(Value::Null, |v| json!(v))
}

/// The checked-out commit (`git rev-parse HEAD`), or `unknown`.
fn commit(root: &Path) -> String {
    std::process::Command::new("git")
        .arg("-C")
        .arg(root)
        .args(["rev-parse", "--short", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_else(|| "unknown".into())
}
