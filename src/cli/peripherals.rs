//! `edgelit peripherals status|on NAME|off NAME --profile NAME`: read and switch the Modbus
//! peripherals a profile's `[peripherals]` section names (see [`edgelit::profile::peripherals`]).
//!
//! `status --json` prints `{"points": {NAME: value}, "ok": bool, "faults": [text, ...]}` (bools
//! for coils and inputs, scaled numbers for registers, null for a point that could not be read)
//! and exits 3 when there is a fault (a job would be refused). `on`/`off` switch a coil and
//! print `{"point": NAME, "value": bool}` with the value read back.

use super::Outcome;
use edgelit::device::modbus::Peripherals;
use edgelit::error::{Error, Result};
use edgelit::profile::{Profile, DEFAULT_PROFILE};
use serde_json::json;
use std::fmt::Write as _;
use std::path::PathBuf;

/// Arguments of `edgelit peripherals`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// What to do.
    #[command(subcommand)]
    pub action: Action,
}

/// The `peripherals` subcommands.
#[derive(Debug, clap::Subcommand)]
pub enum Action {
    /// Read every point; report values and faults (exit 3 when a job would be refused).
    Status(Common),
    /// Switch a coil on (e.g. `exhaust`, `air_assist`).
    On(SwitchArgs),
    /// Switch a coil off.
    Off(SwitchArgs),
}

/// Options every `peripherals` subcommand takes.
#[derive(Debug, clap::Args)]
pub struct Common {
    /// The machine profile whose `[peripherals]` section to use (a name or a .toml path).
    #[arg(long, value_name = "NAME", default_value = DEFAULT_PROFILE)]
    pub profile: String,
    /// A folder of profiles searched before the built-in `firmware-profiles/`.
    #[arg(long, value_name = "DIR")]
    pub profile_dir: Option<PathBuf>,
    /// Print the report as one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Arguments of `peripherals on` and `off`.
#[derive(Debug, clap::Args)]
pub struct SwitchArgs {
    /// The coil's point name in the profile.
    pub name: String,
    #[command(flatten)]
    pub common: Common,
}

impl Args {
    /// Whether `--json` was given.
    pub fn json(&self) -> bool {
        match &self.action {
            Action::Status(c) => c.json,
            Action::On(a) | Action::Off(a) => a.common.json,
        }
    }
}

/// Runs `peripherals ...`.
pub fn run(args: Args) -> Result<Outcome> {
    match args.action {
        Action::Status(c) => status(&c),
        Action::On(a) => switch(&a, true),
        Action::Off(a) => switch(&a, false),
    }
}

fn connect(c: &Common) -> Result<Peripherals> {
    let profile = Profile::load(&c.profile, c.profile_dir.as_deref())?;
    let config = profile.peripherals.as_ref().ok_or_else(|| {
        Error::input(format!(
            "profile {} has no [peripherals] section (see `edgelit profile show {}` and the profile docs)",
            profile.name, profile.name
        ))
    })?;
    Peripherals::connect(config).map_err(|e| e.context(format!("profile {}", profile.name)))
}

fn status(c: &Common) -> Result<Outcome> {
    let mut p = connect(c)?;
    let status = p.status();
    let mut human = format!("peripherals on {} (unit {}):\n", p.connection().describe(), p.config().unit);
    for (name, point) in &p.config().points {
        let value = match status.points.get(name) {
            Some(Some(v)) => v.to_string(),
            _ => "unread".to_string(),
        };
        let _ = writeln!(human, "  {name:<20} {value:<8} ({} {})", point.kind, point.address);
    }
    for f in &status.faults {
        let _ = writeln!(human, "FAULT {f}");
    }
    human.push_str(if status.ok() { "ok" } else { "NOT OK: a job would be refused" });
    let json = json!({
        "points": status.points,
        "ok": status.ok(),
        "faults": status.faults.iter().map(|f| f.to_string()).collect::<Vec<_>>(),
    });
    let mut outcome = Outcome::ok(json, human);
    if !status.ok() {
        outcome.exit_code = 3;
    }
    Ok(outcome)
}

fn switch(a: &SwitchArgs, on: bool) -> Result<Outcome> {
    let mut p = connect(&a.common)?;
    let value = p.set_coil(&a.name, on)?;
    if value != on {
        return Err(Error::refused(format!(
            "{}: switched {} but reads {} back",
            a.name,
            if on { "on" } else { "off" },
            if value { "on" } else { "off" }
        )));
    }
    let human = format!("{} {}", a.name, if value { "on" } else { "off" });
    Ok(Outcome::ok(json!({ "point": a.name, "value": value }), human))
}
