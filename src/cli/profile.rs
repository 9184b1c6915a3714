//! `edgelit profile list|show|check|set|read`: the machine and material profiles in `firmware-profiles/`,
//! and (`read`) how a connected machine differs from one.
//!
//! Wherever a profile is named, a path to a `.toml` file works too. Names are looked up in
//! `--profile-dir`, then the built-in `firmware-profiles/` folder, then the copies built into the
//! binary (see [`edgelit::profile::sources`]).

use super::Outcome;
use edgelit::device::link::{Link, LinkSpec, SerialParams};
use edgelit::device::settings::{compare, profile_updates, read_settings, Comparison};
use edgelit::error::Result;
use edgelit::profile::{edit, list_profiles, sources};
use serde_json::json;
use std::fmt::Write as _;
use std::path::PathBuf;

/// Arguments of `edgelit profile`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// What to do with the profiles.
    #[command(subcommand)]
    pub action: Action,
}

/// The `profile` subcommands.
#[derive(Debug, clap::Subcommand)]
pub enum Action {
    /// List every profile reachable by name, with where it comes from and its firmware.
    List(ListArgs),
    /// Show one profile's machine values and materials.
    Show(NamedArgs),
    /// Validate a profile; exit 2 listing every problem (file, line, key).
    Check(NamedArgs),
    /// Edit values in place (comments and layout kept), validating before writing.
    Set(SetArgs),
    /// Read `$$` and `$I` from a machine (or the mock) and report every difference from the profile.
    Read(ReadArgs),
}

/// Options every `profile` subcommand takes.
#[derive(Debug, clap::Args)]
pub struct Common {
    /// A folder of profiles searched before the built-in `firmware-profiles/`.
    #[arg(long, value_name = "DIR")]
    pub profile_dir: Option<PathBuf>,
    /// Print the report as one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Arguments of `profile list`.
#[derive(Debug, clap::Args)]
pub struct ListArgs {
    #[command(flatten)]
    pub common: Common,
}

/// Arguments of `profile show` and `profile check`.
#[derive(Debug, clap::Args)]
pub struct NamedArgs {
    /// A profile name (e.g. grbl-1.1-co2-40w) or a path to a .toml file.
    pub profile: String,
    #[command(flatten)]
    pub common: Common,
}

/// Arguments of `profile set`.
#[derive(Debug, clap::Args)]
pub struct SetArgs {
    /// A profile name or a path to a .toml file; the file on disk is edited.
    pub profile: String,
    /// Dotted keys and values, e.g. `materials.acrylic-3mm-cast.cut.power_pct=72`.
    #[arg(value_name = "KEY=VALUE", required = true, num_args = 1..)]
    pub assignments: Vec<String>,
    #[command(flatten)]
    pub common: Common,
}

/// Arguments of `profile read`.
#[derive(Debug, clap::Args)]
pub struct ReadArgs {
    /// The controller: a serial device path, tcp://HOST:PORT, or mock (the in-process simulated engraver).
    #[arg(long, value_name = "PATH|tcp://HOST:PORT|mock")]
    pub port: String,
    /// The profile to compare with: a name or a path to a .toml file.
    #[arg(long, value_name = "NAME|PATH", default_value = edgelit::profile::DEFAULT_PROFILE)]
    pub profile: String,
    /// Write the machine's values into the profile's file (comments and layout kept, validated first).
    #[arg(long)]
    pub update: bool,
    #[command(flatten)]
    pub common: Common,
}

impl Args {
    /// Whether `--json` was given.
    pub fn json(&self) -> bool {
        match &self.action {
            Action::List(a) => a.common.json,
            Action::Show(a) | Action::Check(a) => a.common.json,
            Action::Set(a) => a.common.json,
            Action::Read(a) => a.common.json,
        }
    }
}

/// Runs `profile ...`.
pub fn run(args: Args) -> Result<Outcome> {
    match args.action {
        Action::List(a) => list(a),
        Action::Show(a) => show(a),
        Action::Check(a) => check(a),
        Action::Set(a) => set(a),
        Action::Read(a) => read(a),
    }
}

fn list(args: ListArgs) -> Result<Outcome> {
    let profiles = list_profiles(args.common.profile_dir.as_deref())?;
    let builtin = sources::builtin_dir();
    let mut human = String::new();
    for p in &profiles {
        let first_problem = p.error.as_deref().and_then(|e| e.lines().next()).unwrap_or("");
        let status =
            if p.valid { String::new() } else { format!("  (INVALID: {first_problem}; run `edgelit profile check`)") };
        let firmware = p.firmware.as_deref().unwrap_or("?");
        let _ = writeln!(human, "{:<24} {:<9} {}{status}", p.name, firmware, p.path);
    }
    let json = json!({
        "profiles": profiles,
        "builtin_dir": builtin.as_ref().map(|d| d.display().to_string()),
    });
    Ok(Outcome::ok(json, human))
}

fn show(args: NamedArgs) -> Result<Outcome> {
    let resolved = sources::resolve(&args.profile, args.common.profile_dir.as_deref())?;
    let p = resolved.parse()?;
    let f = edgelit::profile::fmt_num;
    let mut human = format!(
        "{} ({})\n\
         firmware {}, {} baud, rx buffer {} bytes, {} planner blocks, laser mode {}, power {}, air assist {}\n\
         work area {} x {} mm, max rate {} / {} mm/min, accel {} / {} mm/s², junction deviation {} mm, \
         S {}..{}, origin {}, DTR resets on open: {}\n\
         materials:\n",
        p.name,
        resolved.label(),
        enum_text(&p.firmware),
        p.baud,
        p.rx_buffer,
        p.planner_blocks,
        p.laser_mode,
        enum_text(&p.power_command),
        enum_text(&p.air_assist),
        f(p.work_area_mm[0]),
        f(p.work_area_mm[1]),
        f(p.max_rate_mm_min[0]),
        f(p.max_rate_mm_min[1]),
        f(p.accel_mm_s2[0]),
        f(p.accel_mm_s2[1]),
        f(p.junction_deviation_mm),
        f(p.s_min),
        f(p.s_max),
        enum_text(&p.origin),
        p.dtr_on_open,
    );
    for m in p.materials.values() {
        let op = |o: &edgelit::profile::Operation| {
            format!(
                "{} % at {} mm/min x{}{}",
                f(o.power_pct),
                f(o.speed_mm_min),
                o.passes,
                if o.air_assist { " +air" } else { "" }
            )
        };
        let _ = writeln!(
            human,
            "  {:<22} {} mm, kerf {} mm; engrave {}; cut {}",
            m.name,
            f(m.thickness_mm),
            f(m.kerf_mm),
            op(&m.engrave),
            op(&m.cut)
        );
    }
    let json = serde_json::to_value(&p).expect("a profile serialises");
    Ok(Outcome::ok(json, human))
}

fn check(args: NamedArgs) -> Result<Outcome> {
    let resolved = sources::resolve(&args.profile, args.common.profile_dir.as_deref())?;
    let p = resolved.parse()?;
    let mut human =
        format!("{}: ok ({} materials: {})", resolved.label(), p.materials.len(), p.material_names().join(", "));
    // Valid, but maybe not runnable: the step rate the max rates ask for (warnings, exit 0).
    let line = edgelit::profile::schema_key_line(&resolved.text, "steps_per_mm").unwrap_or(1);
    let warnings: Vec<String> = edgelit::profile::step_rate::step_rate_warnings(&p)
        .iter()
        .map(|w| format!("{}:{line}: steps_per_mm: {}", resolved.label(), w.message(p.firmware)))
        .collect();
    for w in &warnings {
        let _ = write!(human, "\nwarning: {w}");
    }
    let json = json!({
        "path": resolved.label(),
        "name": p.name,
        "source": resolved.source,
        "ok": true,
        "materials": p.material_names(),
        "warnings": warnings,
    });
    Ok(Outcome::ok(json, human))
}

fn set(args: SetArgs) -> Result<Outcome> {
    let resolved = sources::resolve(&args.profile, args.common.profile_dir.as_deref())?;
    let assignments = args.assignments.iter().map(|a| edit::parse_assignment(a)).collect::<Result<Vec<_>>>()?;
    let changes = edit::set_in_file(&resolved, &assignments)?;
    let mut human = format!("{}: updated\n", resolved.label());
    for c in &changes {
        let _ = writeln!(human, "  {} = {} (was {})", c.key, c.new, c.old.as_deref().unwrap_or("unset"));
    }
    let json = json!({ "path": resolved.label(), "name": resolved.name, "changes": changes });
    Ok(Outcome::ok(json, human))
}

fn read(args: ReadArgs) -> Result<Outcome> {
    let resolved = sources::resolve(&args.profile, args.common.profile_dir.as_deref())?;
    let profile = resolved.parse()?;
    let spec = LinkSpec::parse(&args.port)?;
    let link = Link::open(&spec, SerialParams { baud: profile.baud, dtr_on_open: profile.dtr_on_open }, None)?;
    let machine = read_settings(link, &profile, edgelit::device::job::welcome_timeout(&profile))?;
    let comparisons = compare(&profile, &machine);
    let differences: Vec<&Comparison> = comparisons.iter().filter(|c| c.differs).collect();

    let mut human = format!(
        "{} ({}) vs {}: {}, version {}, state {}\n",
        profile.name,
        resolved.label(),
        args.port,
        machine.firmware.map_or("firmware not recognised".to_string(), |f| enum_text(&f)),
        machine.version.as_deref().or(machine.banner.as_deref()).unwrap_or("unknown"),
        machine.state,
    );
    let _ = writeln!(human, "  {:<8} {:<24} {:>12} {:>12}  status", "setting", "key", "profile", "machine");
    for c in &comparisons {
        let status = match (&c.machine, c.differs) {
            (None, _) => "NOT REPORTED",
            (Some(_), true) => "DIFFERENT",
            (Some(_), false) => "ok",
        };
        let machine_text = c.machine.as_ref().map_or("-".to_string(), |m| m.to_string());
        let _ = writeln!(
            human,
            "  {:<8} {:<24} {:>12} {:>12}  {status}",
            c.setting,
            c.key,
            c.profile.to_string(),
            machine_text
        );
    }
    let _ = write!(human, "{} difference{}", differences.len(), if differences.len() == 1 { "" } else { "s" });

    let mut updated = false;
    let mut changes = Vec::new();
    if args.update {
        let assignments = profile_updates(&profile, &comparisons);
        if assignments.is_empty() {
            let _ = write!(human, "; --update: nothing to write, {} unchanged", resolved.label());
        } else {
            let refused = |e: edgelit::error::Error| {
                let values: Vec<String> = assignments.iter().map(|(k, v)| format!("{k}={v}")).collect();
                edgelit::error::Error::input(format!(
                    "--update refused: the machine's values ({}) do not make a valid profile: {}",
                    values.join(", "),
                    e.message
                ))
            };
            changes = edit::set_in_file(&resolved, &assignments).map_err(|e| {
                if resolved.path.is_some() {
                    refused(e)
                } else {
                    e
                }
            })?;
            updated = true;
            let _ = write!(human, "\nupdated {}:", resolved.label());
            for c in &changes {
                let _ = write!(human, "\n  {} = {} (was {})", c.key, c.new, c.old.as_deref().unwrap_or("unset"));
            }
        }
    }

    let settings: serde_json::Map<String, serde_json::Value> =
        machine.settings.iter().map(|(n, v)| (format!("${n}"), json!(v))).collect();
    let json = json!({
        "port": args.port,
        "link": spec_text(&spec),
        "profile": profile.name,
        "profile_path": resolved.label(),
        "firmware": machine.firmware,
        "version": machine.version,
        "banner": machine.banner,
        "build_info": machine.build_info,
        "build_options": machine.build_options,
        "state": machine.state,
        "position": machine.position,
        "settings": settings,
        "rx_buffer": { "profile": profile.rx_buffer, "machine": machine.rx_buffer },
        "planner_blocks": { "profile": profile.planner_blocks, "machine": machine.planner_blocks },
        "compared": comparisons,
        "differences": differences,
        "updated": updated,
        "updated_path": if updated { Some(resolved.label()) } else { None },
        "changes": changes,
    });
    Ok(Outcome::ok(json, human))
}

/// How the link was reached: `serial`, `tcp` or `mock`.
fn spec_text(spec: &LinkSpec) -> &'static str {
    match spec {
        LinkSpec::Serial(_) => "serial",
        LinkSpec::Tcp(_) => "tcp",
        LinkSpec::Mock => "mock",
    }
}

/// The TOML spelling of an enum value (`"grbl-1.1"`, `"front-left"`).
fn enum_text<T: serde::Serialize>(value: &T) -> String {
    serde_json::to_value(value).ok().and_then(|v| v.as_str().map(str::to_string)).unwrap_or_default()
}
