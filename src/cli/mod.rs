//! Command-line front end: argument definitions (clap) and the one place that prints results.
//!
//! Conventions every subcommand follows:
//! - `--json` prints exactly one JSON object on stdout; human text always goes to stderr.
//! - Exit codes: 0 success, 2 bad input or usage, 3 machine refused / job aborted, 1 anything else.
//! - No algorithm lives here: each subcommand file turns its arguments into one library call and its
//!   report into an [`Outcome`].

use clap::{Parser, Subcommand};
use edgelit::error::Error;
use std::io::Write;

pub mod calibrate;
pub mod demo_scan;
pub mod fuse;
pub mod gcode;
pub mod inspect;
pub mod limits;
pub mod mesh_args;
pub mod pattern;
pub mod peripherals;
pub mod profile;
pub mod quad;
pub mod repair;
pub mod run;
pub mod send;
pub mod serve;
pub mod simplify;
pub mod views;

/// edgelit: 3D scan to edge-lit acrylic lamp, and the GRBL laser job that makes it.
#[derive(Debug, Parser)]
#[command(name = "edgelit", version, about, long_about = None)]
pub struct Cli {
    /// The subcommand to run.
    #[command(subcommand)]
    pub command: Command,
}

/// Every subcommand; each lives in its own file under `src/cli/`.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Scan to lamp in one command: every stage, its files, a summary, then the job to the laser.
    Run(Box<run::Args>),
    /// Read a mesh (STL or OBJ) and report its size, topology and degenerate triangles.
    Inspect(inspect::Args),
    /// Delete and merge degenerate triangles (paper §II-B), duplicates and floaters; write the result.
    Repair(repair::Args),
    /// Write the built-in synthetic bust scan (with scanner defects) as binary STL.
    DemoScan(demo_scan::Args),
    /// Write a power × speed test grid for a machine and material as G-code (and SVG).
    Calibrate(calibrate::Args),
    /// Machine and material profiles: list, show, check, set.
    Profile(profile::Args),
    /// Convert a triangle mesh to a regular quad wireframe by wrapping-surface UV projection (paper §III).
    Quad(quad::Args),
    /// Plan a plate pattern (SVG) into the fewest strokes with little travel and write GRBL laser G-code.
    Gcode(gcode::Args),
    /// Simplify a mesh: the paper's edge-length vertex merging, a target face count, or quadric collapse.
    Simplify(simplify::Args),
    /// Modbus peripherals (air assist, exhaust, chiller, interlocks): status, on NAME, off NAME.
    Peripherals(peripherals::Args),
    /// Stream a G-code job to a GRBL controller (serial, TCP or the mock): pre-flight, safe stop, journal, resume.
    Send(send::Args),
    /// Fuse a raw scan's overlapping passes, holes and floaters into one surface (volumetric).
    Fuse(fuse::Args),
    /// Project the quad wireframe to the plate: visible lines to engrave, offset outline and base tab to cut (SVG, PNG preview).
    Pattern(pattern::Args),
    /// The operator's page: a local web server from scan to burned plate (127.0.0.1; --token off loopback).
    Serve(serve::Args),
    /// The sheet of candidate views of a scan (front, three-quarters, profiles, back, top), ranked, auto choice marked (PNG).
    Views(views::Args),
}

/// What a subcommand produced: the JSON report, the human summary, and the exit code.
#[derive(Debug)]
pub struct Outcome {
    /// The report printed with `--json`.
    pub json: serde_json::Value,
    /// The summary printed to stderr (always, `--json` or not).
    pub human: String,
    /// Exit code: 0, or 3 for a job that ran but was aborted or refused.
    pub exit_code: u8,
}

impl Outcome {
    /// A successful outcome (exit 0).
    pub fn ok(json: serde_json::Value, human: String) -> Self {
        Self { json, human, exit_code: 0 }
    }
}

impl Command {
    /// Whether `--json` was given to this subcommand.
    fn wants_json(&self) -> bool {
        match self {
            Command::Run(a) => a.json,
            Command::Inspect(a) => a.json,
            Command::Repair(a) => a.json,
            Command::DemoScan(a) => a.json,
            Command::Calibrate(a) => a.json,
            Command::Profile(a) => a.json(),
            Command::Quad(a) => a.json,
            Command::Gcode(a) => a.json,
            Command::Simplify(a) => a.json,
            Command::Peripherals(a) => a.json(),
            Command::Send(a) => a.json,
            Command::Pattern(a) => a.json,
            Command::Serve(_) => false,
            Command::Views(a) => a.json,
            Command::Fuse(a) => a.json,
        }
    }

    fn execute(self) -> Result<Outcome, Error> {
        match self {
            Command::Run(a) => run::run(*a),
            Command::Inspect(a) => inspect::run(a),
            Command::Repair(a) => repair::run(a),
            Command::DemoScan(a) => demo_scan::run(a),
            Command::Calibrate(a) => calibrate::run(a),
            Command::Profile(a) => profile::run(a),
            Command::Quad(a) => quad::run(a),
            Command::Gcode(a) => gcode::run(a),
            Command::Simplify(a) => simplify::run(a),
            Command::Peripherals(a) => peripherals::run(a),
            Command::Send(a) => send::run(a),
            Command::Pattern(a) => pattern::run(a),
            Command::Serve(a) => serve::run(a),
            Command::Views(a) => views::run(a),
            Command::Fuse(a) => fuse::run(a),
        }
    }
}

/// Parses the process arguments, runs the subcommand, prints its outcome and returns the exit code.
pub fn main() -> u8 {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => return usage_error(e, std::env::args_os().any(|a| a == "--json")),
    };
    let json = cli.command.wants_json();
    let result = cli.command.execute();
    let stdout = std::io::stdout();
    let stderr = std::io::stderr();
    match result {
        Ok(outcome) => {
            if !outcome.human.is_empty() {
                let _ = writeln!(stderr.lock(), "{}", outcome.human.trim_end());
            }
            if json {
                if let Err(e) = writeln!(stdout.lock(), "{}", outcome.json) {
                    // A closed stdout (a pipe whose reader went away) must not lose the report.
                    let _ =
                        writeln!(stderr.lock(), "edgelit: stdout: {e}; the JSON report follows here\n{}", outcome.json);
                }
            }
            outcome.exit_code
        }
        Err(e) => {
            let _ = writeln!(stderr.lock(), "edgelit: error: {e}");
            if json {
                let report = serde_json::json!({ "error": e.message, "exit_code": e.exit_code() });
                let _ = writeln!(stdout.lock(), "{report}");
            }
            e.exit_code()
        }
    }
}

/// Prints a clap error: help and version as clap does (exit 0); a usage error as clap's message on
/// stderr, plus, when `--json` was among the arguments, the same `{"error", "exit_code"}` object
/// every other error prints on stdout (exit 2).
fn usage_error(e: clap::Error, json: bool) -> u8 {
    let _ = e.print();
    if e.exit_code() == 0 {
        return 0;
    }
    let code = 2u8;
    if json {
        // clap's message comes first ("error: ...", maybe over several lines), then a blank line,
        // the usage and hints.
        let text = e.to_string();
        let message: Vec<&str> = text
            .lines()
            .map(str::trim)
            .take_while(|l| !l.is_empty() && !l.starts_with("Usage:") && !l.starts_with("For more information"))
            .collect();
        let message = message.join(" ").trim_start_matches("error: ").to_string();
        let report = serde_json::json!({ "error": message, "exit_code": code });
        let _ = writeln!(std::io::stdout().lock(), "{report}");
    }
    code
}
