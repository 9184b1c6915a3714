//! Reading what a controller is, without moving it: the connect handshake that the job's
//! pre-flight also uses (welcome line; if none, `?`, then a soft reset `0x18`; wait for a running
//! machine to finish), then `$$` (every `$N=value`) and `$I` (`[VER:]`, `[OPT:]`).
//!
//! [`read_settings`] is the public entry (`edgelit profile read`): it never sends a motion, laser
//! or setting-changing line, only `?`, `0x18` (when the controller is mute), `$$` and `$I`.
//! [`compare`] lists every difference between what it read and a [`Profile`]. The pieces
//! (`connect`, `require_idle`, `read_setting_list`, `read_build_info`) are shared with
//! `job::preflight`, so both speak the protocol the same way and word their errors the same;
//! both talk through [`super::conn`], and this file does not import the job runner.

use super::conn::{Conn, Talk};
use super::grbl::protocol::{MachineState, Message};
use super::grbl::Status;
use super::link::Link;
use crate::error::{Error, Result};
use crate::profile::{fmt_num, Firmware, Profile};
use serde::Serialize;
use std::collections::BTreeMap;
use std::time::{Duration, Instant};

/// How long a `$$` or `$I` may stay silent before it counts as unanswered. A controller answers
/// in milliseconds; the margin is for a host under load (other builds running), where the
/// simulated engraver or a USB adapter's driver may not be scheduled for seconds. Every byte that
/// arrives restarts it ([`super::conn::Talk::command`]).
pub const REPLY_TIMEOUT: Duration = Duration::from_secs(10);
/// How long [`read_settings`] waits for a running (or jogging, homing) machine to become idle.
pub const IDLE_WAIT: Duration = Duration::from_secs(30);

/// What a controller reported about itself; the JSON core of `edgelit profile read`.
#[derive(Debug, Clone, Serialize)]
pub struct MachineSettings {
    /// The version in the welcome line (`1.1h`); `None` when no banner came (a board that does not
    /// reset on open answers `?` instead).
    pub banner: Option<String>,
    /// The version of `[VER:version:info]` (`1.1h.20190830`).
    pub version: Option<String>,
    /// The build-info string of `[VER:]` (user text, often empty).
    pub build_info: Option<String>,
    /// The option letters of `[OPT:codes,blocks,rx]` (`V` variable spindle, ...).
    pub build_options: Option<String>,
    /// Usable planner blocks from `[OPT:]`.
    pub planner_blocks: Option<u32>,
    /// Serial RX buffer, bytes, from `[OPT:]`.
    pub rx_buffer: Option<u32>,
    /// The firmware recognised from the banner and `$I` (`None`: not recognised).
    pub firmware: Option<Firmware>,
    /// Every `$N=value` of `$$`, by N.
    pub settings: BTreeMap<u32, f64>,
    /// The machine state when read (`Idle`).
    pub state: String,
    /// The machine position when read, mm.
    pub position: Option<[f64; 3]>,
    /// The in-process mock's summary and burns, when the link was `mock` (for tests: nothing moved).
    #[serde(skip)]
    pub mock: Option<mock_device::SessionReport>,
}

/// The timings of [`connect`].
#[derive(Debug, Clone, Copy)]
pub(crate) struct ConnectTiming {
    /// How long to wait for the welcome line after opening.
    pub welcome: Duration,
    /// Longest wait for a running machine to become idle.
    pub idle_wait: Duration,
    /// Status poll period while waiting.
    pub poll: Duration,
}

/// What [`connect`] learned.
#[derive(Debug, Clone)]
pub(crate) struct Connected {
    /// The last status report (the state is no longer Run, Jog, Hold:1 or Home, unless the wait ran out).
    pub status: Status,
    /// The controller printed `[MSG:'$H'|'$X' to unlock]` (Alarm after power-up with homing on).
    pub alarm_lock: bool,
    /// The welcome line's version, if one came.
    pub banner: Option<String>,
}

fn unlock_message(msgs: &[Message]) -> bool {
    msgs.iter().any(|m| matches!(m, Message::Feedback(t) if t.contains("to unlock")))
}

/// The connect handshake: waits `timing.welcome` for the welcome line; without one asks with `?`
/// and, if the controller stays mute, sends a soft reset (0x18) and waits for its banner; reads
/// the messages that follow the banner; polls the status and waits (up to `timing.idle_wait`)
/// for a running machine to finish. `Err` is the reason, naming `link`, worded for the user.
pub(crate) fn connect(
    conn: &mut Conn,
    talk: &mut Talk,
    timing: ConnectTiming,
    baud: u32,
    link: &str,
) -> std::result::Result<Connected, String> {
    let lost = |conn: &Conn| conn.lost.clone().map(|why| format!("{link}: link lost during pre-flight: {why}"));
    let (msgs, welcomed) = talk.read_until(conn, timing.welcome, |m| matches!(m, Message::Welcome(_)));
    let mut alarm_lock = unlock_message(&msgs);
    let mut banner = msgs.iter().rev().find_map(|m| match m {
        Message::Welcome(v) => Some(v.clone()),
        _ => None,
    });
    if let Some(e) = lost(conn) {
        return Err(e);
    }
    let mut status = None;
    if !welcomed {
        // No banner (a board without a bootloader, or a reconnect): ask first, reset only if mute.
        status = talk.status(conn, Duration::from_millis(1000));
        if status.is_none() {
            conn.write(&[0x18]);
            let (msgs, ok) = talk.read_until(conn, Duration::from_millis(2000), |m| matches!(m, Message::Welcome(_)));
            if !ok {
                return Err(lost(conn).unwrap_or(format!(
                    "{link}: the controller does not answer: no welcome line within {:.1} s, no status report to '?', \
                     nothing after a soft reset (0x18); check the port, the baud rate ({baud}) and the power",
                    timing.welcome.as_secs_f64(),
                )));
            }
            alarm_lock |= unlock_message(&msgs);
            banner = msgs.iter().rev().find_map(|m| match m {
                Message::Welcome(v) => Some(v.clone()),
                _ => None,
            });
        }
    }
    // Messages that follow the banner ([MSG:'$H'|'$X' to unlock], startup lines).
    let (msgs, _) = talk.read_until(conn, Duration::from_millis(100), |_| false);
    alarm_lock |= unlock_message(&msgs);
    let mut status = match status.take() {
        Some(s) => s,
        None => talk.status(conn, Duration::from_secs(2)).ok_or_else(|| {
            lost(conn).unwrap_or(format!("{link}: welcome line seen but no status report to '?' within 2 s"))
        })?,
    };
    let wait_end = Instant::now() + timing.idle_wait;
    while status.state.is_some_and(|s| {
        matches!(s, MachineState::Run | MachineState::Jog | MachineState::Hold(1) | MachineState::Home)
    }) && Instant::now() < wait_end
    {
        std::thread::sleep(timing.poll);
        status = talk
            .status(conn, Duration::from_secs(2))
            .ok_or_else(|| lost(conn).unwrap_or(format!("{link}: the controller stopped answering status polls")))?;
    }
    Ok(Connected { status, alarm_lock, banner })
}

/// `Ok` for Idle; otherwise the reason, ending in what to do and then `then` (`send again`).
pub(crate) fn require_idle(state: MachineState, alarm_lock: bool, then: &str) -> std::result::Result<(), String> {
    match state {
        MachineState::Idle => Ok(()),
        MachineState::Alarm => {
            let why = if alarm_lock { " (locked after power-up or reset: homing is enabled)" } else { "" };
            Err(format!(
                "machine is in Alarm{why}: home it with $H (or unlock with $X if the position is known), then {then}"
            ))
        }
        other => Err(format!(
            "machine is in state {}, not Idle: {}",
            other.name(),
            match other {
                MachineState::Hold(_) => "resume (~) or reset it first",
                MachineState::Door(_) => "close the safety door and resume (~) or reset it",
                MachineState::Check => "leave check mode ($C) first",
                MachineState::Sleep => "reset it (Ctrl-X) first",
                _ => "wait until it is idle",
            }
        )),
    }
}

/// Sends `$$` and collects every `$N=value`. `Err`: `reading settings: ...` (no reply, error:N).
pub(crate) fn read_setting_list(conn: &mut Conn, talk: &mut Talk) -> std::result::Result<BTreeMap<u32, f64>, String> {
    let msgs = talk.command(conn, "$$", REPLY_TIMEOUT).map_err(|e| format!("reading settings: {e}"))?;
    Ok(msgs
        .iter()
        .filter_map(|m| match m {
            Message::Setting(k, v) => Some((*k, *v)),
            _ => None,
        })
        .collect())
}

/// The controller's work offsets, machine coordinates, mm: what `$#` and `$G` say.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct WorkOffsets {
    /// The active system, 0..6 (`G54`..`G59`), from `$G`.
    pub wcs: usize,
    /// `[G54:]` .. `[G59:]`.
    pub wcs_offsets: [[f64; 3]; 6],
    /// `[G92:]`.
    pub g92: [f64; 3],
}

/// Sends `$#` and `$G`. `Err`: `reading offsets: ...` (no reply, an error, a missing system).
pub(crate) fn read_offsets(conn: &mut Conn, talk: &mut Talk) -> std::result::Result<WorkOffsets, String> {
    let msgs = talk.command(conn, "$#", REPLY_TIMEOUT).map_err(|e| format!("reading offsets: {e}"))?;
    let mut wcs_offsets = [[f64::NAN; 3]; 6];
    let mut g92 = None;
    let axes = |body: &str| -> Option<[f64; 3]> {
        let v: Vec<f64> =
            body.split(',').map(|t| t.trim().parse::<f64>()).collect::<std::result::Result<_, _>>().ok()?;
        (v.len() >= 3).then(|| [v[0], v[1], v[2]])
    };
    for m in &msgs {
        if let Message::Bracket(tag, body) = m {
            match tag.as_str() {
                "G54" | "G55" | "G56" | "G57" | "G58" | "G59" => {
                    let i = (tag.as_bytes()[2] - b'4') as usize;
                    wcs_offsets[i] =
                        axes(body).ok_or_else(|| format!("reading offsets: [{tag}:{body}] is not X,Y,Z"))?;
                }
                "G92" => g92 = Some(axes(body).ok_or_else(|| format!("reading offsets: [G92:{body}] is not X,Y,Z"))?),
                _ => {}
            }
        }
    }
    if let Some(i) = wcs_offsets.iter().position(|o| o[0].is_nan()) {
        return Err(format!("reading offsets: no [G{}:] in the reply to $#", 54 + i));
    }
    let g92 = g92.ok_or("reading offsets: no [G92:] in the reply to $#")?;
    let msgs = talk.command(conn, "$G", REPLY_TIMEOUT).map_err(|e| format!("reading offsets: {e}"))?;
    let wcs = msgs
        .iter()
        .find_map(|m| match m {
            Message::ParserState(words) => words.split_whitespace().find_map(|w| match w {
                "G54" | "G55" | "G56" | "G57" | "G58" | "G59" => Some((w.as_bytes()[2] - b'4') as usize),
                _ => None,
            }),
            _ => None,
        })
        .ok_or("reading offsets: no G54..G59 in the reply to $G")?;
    Ok(WorkOffsets { wcs, wcs_offsets, g92 })
}

/// What `$I` said.
#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct BuildInfo {
    /// `[VER:version:...]`.
    pub version: Option<String>,
    /// `[VER:...:info]`.
    pub info: Option<String>,
    /// `[OPT:codes,blocks,rx]`: (codes, blocks, rx bytes).
    pub options: Option<(String, u32, u32)>,
    /// `[FIRMWARE:name]` (grblHAL).
    pub firmware_tag: Option<String>,
}

/// Sends `$I`. `Err`: `reading build info: ...`.
pub(crate) fn read_build_info(conn: &mut Conn, talk: &mut Talk) -> std::result::Result<BuildInfo, String> {
    let msgs = talk.command(conn, "$I", REPLY_TIMEOUT).map_err(|e| format!("reading build info: {e}"))?;
    let mut info = BuildInfo::default();
    for m in msgs {
        match m {
            Message::Version { version, info: text } => {
                info.version = Some(version);
                info.info = Some(text);
            }
            Message::Options { codes, blocks, rx_bytes } => info.options = Some((codes, blocks, rx_bytes)),
            Message::Bracket(tag, body) if tag.eq_ignore_ascii_case("FIRMWARE") => info.firmware_tag = Some(body),
            _ => {}
        }
    }
    Ok(info)
}

/// The firmware a banner version and `$I` show: `[FIRMWARE:grblHAL]` → grblHAL; `FluidNC` in
/// the version or build info → FluidNC; a `1.1` version → GRBL 1.1; otherwise `None`.
pub fn detect_firmware(
    banner: Option<&str>,
    version: Option<&str>,
    info: Option<&str>,
    tag: Option<&str>,
) -> Option<Firmware> {
    let has = |s: Option<&str>, needle: &str| s.is_some_and(|s| s.to_ascii_lowercase().contains(needle));
    if has(tag, "grblhal") {
        return Some(Firmware::GrblHal);
    }
    if has(version, "fluidnc") || has(info, "fluidnc") || has(tag, "fluidnc") {
        return Some(Firmware::FluidNc);
    }
    let v = version.or(banner)?;
    v.starts_with("1.1").then_some(Firmware::Grbl11)
}

/// Connects over `link`, waits for the welcome line (up to `welcome_timeout`; see `connect`),
/// requires the machine Idle, and reads `$$` and `$I`. Sends nothing that moves the machine,
/// fires the laser or changes a setting. `profile` gives the baud rate for messages.
///
/// Errors name the link: a controller that does not answer or a lost link (exit 1), a machine in
/// Alarm, Hold, Door, Check or Sleep (exit 3, with what to do), `$$`/`$I` answered with an error.
pub fn read_settings(link: Link, profile: &Profile, welcome_timeout: Duration) -> Result<MachineSettings> {
    let description = link.description().to_string();
    let (reader, writer, mock) = link.into_parts();
    let mut conn = Conn::new(reader, writer);
    let mut talk = Talk::new();
    let timing = ConnectTiming { welcome: welcome_timeout, idle_wait: IDLE_WAIT, poll: Duration::from_millis(200) };
    let result = (|| -> Result<MachineSettings> {
        let c = connect(&mut conn, &mut talk, timing, profile.baud, &description).map_err(Error::other)?;
        let state = c.status.state.expect("parsed status has a state");
        require_idle(state, c.alarm_lock, "read again").map_err(|e| Error::refused(format!("{description}: {e}")))?;
        let lost = |conn: &Conn, e: String| match &conn.lost {
            Some(why) => Error::other(format!("{description}: link lost: {why}")),
            None => Error::other(format!("{description}: {e}")),
        };
        let settings = read_setting_list(&mut conn, &mut talk).map_err(|e| lost(&conn, e))?;
        let build = read_build_info(&mut conn, &mut talk).map_err(|e| lost(&conn, e))?;
        let firmware = detect_firmware(
            c.banner.as_deref(),
            build.version.as_deref(),
            build.info.as_deref(),
            build.firmware_tag.as_deref(),
        );
        Ok(MachineSettings {
            banner: c.banner,
            version: build.version,
            build_info: build.info,
            build_options: build.options.as_ref().map(|o| o.0.clone()),
            planner_blocks: build.options.as_ref().map(|o| o.1),
            rx_buffer: build.options.as_ref().map(|o| o.2),
            firmware,
            settings,
            state: state.name(),
            position: c.status.machine_position(None),
            mock: None,
        })
    })();
    conn.close();
    let report = mock.map(|m| m.stop());
    let mut read = result?;
    if let Some(r) = report {
        read.mock = Some(r.map_err(|e| Error::other(format!("{description}: {e}")))?);
    }
    Ok(read)
}

/// A value as compared: a number (settings, buffer sizes) or a text (firmware).
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum Reading {
    /// A number.
    Number(f64),
    /// A text.
    Text(String),
}

impl std::fmt::Display for Reading {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Reading::Number(v) => write!(f, "{}", fmt_num(*v)),
            Reading::Text(t) => write!(f, "{t}"),
        }
    }
}

/// One compared value of [`compare`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Comparison {
    /// Where the machine reports it: `$30`, or `$I` for the `[OPT:]` buffer and block counts and
    /// the firmware.
    pub setting: String,
    /// The profile key (`s_max`, `work_area_mm[0]`, `rx_buffer`, `firmware`).
    pub key: String,
    /// The profile's value (`laser_mode` as `$32` reports it: 1 or 0).
    pub profile: Reading,
    /// The machine's value; `None` when the machine did not report it.
    pub machine: Option<Reading>,
    /// Whether they differ (a value the machine did not report counts as a difference).
    pub differs: bool,
}

/// Equal within the float noise of a `$$` listing (3 decimals) and of the TOML.
fn same(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-6 * a.abs().max(b.abs()).max(1.0)
}

/// The profile key that holds setting `$n` (from [`Profile::expected_settings`]).
pub fn setting_key(n: u32) -> Option<&'static str> {
    Some(match n {
        11 => "junction_deviation_mm",
        30 => "s_max",
        31 => "s_min",
        32 => "laser_mode",
        110 => "max_rate_mm_min[0]",
        111 => "max_rate_mm_min[1]",
        120 => "accel_mm_s2[0]",
        121 => "accel_mm_s2[1]",
        130 => "work_area_mm[0]",
        131 => "work_area_mm[1]",
        _ => return None,
    })
}

/// Every value a profile states about its controller, against what the machine reported: each
/// setting of [`Profile::expected_settings`] (sorted by N), then `rx_buffer` and `planner_blocks`
/// (from `[OPT:]`) and `firmware`. `$I` values the machine did not report are left out (old GRBL
/// builds have no `[OPT:]`), and so is a firmware that was not recognised.
pub fn compare(profile: &Profile, machine: &MachineSettings) -> Vec<Comparison> {
    let mut out = Vec::new();
    for (n, want) in profile.expected_settings() {
        let got = machine.settings.get(&n).copied();
        out.push(Comparison {
            setting: format!("${n}"),
            key: setting_key(n).unwrap_or("?").to_string(),
            profile: Reading::Number(want),
            machine: got.map(Reading::Number),
            differs: !got.is_some_and(|g| same(g, want)),
        });
    }
    let opt = [
        ("rx_buffer", profile.rx_buffer, machine.rx_buffer),
        ("planner_blocks", profile.planner_blocks, machine.planner_blocks),
    ];
    for (key, want, got) in opt {
        if let Some(g) = got {
            out.push(Comparison {
                setting: "$I".into(),
                key: key.into(),
                profile: Reading::Number(want as f64),
                machine: Some(Reading::Number(g as f64)),
                differs: g != want,
            });
        }
    }
    if let Some(f) = machine.firmware {
        let text =
            |f: Firmware| serde_json::to_value(f).ok().and_then(|v| v.as_str().map(str::to_string)).unwrap_or_default();
        out.push(Comparison {
            setting: "$I".into(),
            key: "firmware".into(),
            profile: Reading::Text(text(profile.firmware)),
            machine: Some(Reading::Text(text(f))),
            differs: f != profile.firmware,
        });
    }
    out
}

/// A number as a TOML value the way a person writes it: `300` for whole numbers, `0.02` otherwise.
fn toml_number(v: f64) -> toml_edit::Value {
    if v.is_finite() && v.fract() == 0.0 && v.abs() < 1e15 {
        toml_edit::Value::from(v as i64)
    } else {
        toml_edit::Value::from(v)
    }
}

/// The `KEY=VALUE` edits that write the machine's values into the profile (for
/// [`crate::profile::edit::set_in_file`]): one per differing key, the `[x, y]` pairs written
/// whole, `laser_mode` as a bool. Values the machine did not report are skipped, and so is
/// `firmware` (a recognised banner is not proof enough to retarget a profile; edit it with
/// `profile set`).
pub fn profile_updates(profile: &Profile, comparisons: &[Comparison]) -> Vec<(String, toml_edit::Value)> {
    let machine = |key: &str| {
        comparisons.iter().find(|c| c.key == key).and_then(|c| match &c.machine {
            Some(Reading::Number(v)) => Some(*v),
            _ => None,
        })
    };
    let differs = |key: &str| comparisons.iter().any(|c| c.key == key && c.differs && c.machine.is_some());
    let mut out = Vec::new();
    for (key, value) in
        [("s_max", profile.s_max), ("s_min", profile.s_min), ("junction_deviation_mm", profile.junction_deviation_mm)]
    {
        if differs(key) {
            out.push((key.to_string(), toml_number(machine(key).unwrap_or(value))));
        }
    }
    if differs("laser_mode") {
        out.push(("laser_mode".into(), toml_edit::Value::from(machine("laser_mode").is_some_and(|v| v != 0.0))));
    }
    let pairs = [
        ("work_area_mm", profile.work_area_mm),
        ("max_rate_mm_min", profile.max_rate_mm_min),
        ("accel_mm_s2", profile.accel_mm_s2),
    ];
    for (key, value) in pairs {
        let (k0, k1) = (format!("{key}[0]"), format!("{key}[1]"));
        if differs(&k0) || differs(&k1) {
            let x = machine(&k0).unwrap_or(value[0]);
            let y = machine(&k1).unwrap_or(value[1]);
            let array: toml_edit::Array = [toml_number(x), toml_number(y)].into_iter().collect();
            out.push((key.to_string(), toml_edit::Value::Array(array)));
        }
    }
    for key in ["rx_buffer", "planner_blocks"] {
        if differs(key) {
            if let Some(v) = machine(key) {
                out.push((key.to_string(), toml_number(v)));
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn machine_from(profile: &Profile) -> MachineSettings {
        MachineSettings {
            banner: Some("1.1h".into()),
            version: Some("1.1h.20190830".into()),
            build_info: Some(String::new()),
            build_options: Some("V".into()),
            planner_blocks: Some(profile.planner_blocks),
            rx_buffer: Some(profile.rx_buffer),
            firmware: Some(Firmware::Grbl11),
            settings: profile.expected_settings().into_iter().collect(),
            state: "Idle".into(),
            position: None,
            mock: None,
        }
    }

    #[test]
    fn reading_the_embedded_mock_sends_two_lines_and_moves_nothing() {
        use crate::device::link::{LinkSpec, SerialParams};
        let p = Profile::load(crate::profile::DEFAULT_PROFILE, None).unwrap();
        let link = Link::open(&LinkSpec::Mock, SerialParams { baud: p.baud, dtr_on_open: false }, None).unwrap();
        let read = read_settings(link, &p, Duration::from_millis(600)).unwrap();
        assert_eq!(read.banner.as_deref(), Some("1.1h"));
        assert_eq!((read.rx_buffer, read.planner_blocks), (Some(128), Some(15)));
        assert_eq!(read.settings.get(&30), Some(&1000.0));
        let mock = read.mock.as_ref().unwrap();
        assert_eq!(mock.summary.lines, 2, "$$ and $I, nothing else");
        assert!(mock.burns.is_empty());
        assert_eq!(mock.summary.motion_seconds, 0.0);
        assert!(compare(&p, &read).iter().all(|c| !c.differs));
    }

    #[test]
    fn firmware_is_recognised_from_the_banner_and_build_info() {
        assert_eq!(detect_firmware(Some("1.1h"), Some("1.1h.20190830"), Some(""), None), Some(Firmware::Grbl11));
        assert_eq!(detect_firmware(Some("1.1f"), None, None, None), Some(Firmware::Grbl11));
        assert_eq!(detect_firmware(None, Some("1.1f.20230125"), None, Some("grblHAL")), Some(Firmware::GrblHal));
        assert_eq!(detect_firmware(Some("3.7"), Some("3.7 FluidNC v3.7.8"), None, None), Some(Firmware::FluidNc));
        assert_eq!(detect_firmware(Some("0.9j"), None, None, None), None);
        assert_eq!(detect_firmware(None, None, None, None), None);
    }

    #[test]
    fn compare_lists_changed_and_missing_settings() {
        let p = Profile::load(crate::profile::DEFAULT_PROFILE, None).unwrap();
        let mut m = machine_from(&p);
        assert!(compare(&p, &m).iter().all(|c| !c.differs));
        m.settings.insert(30, 255.0);
        m.settings.insert(11, 0.0100004); // within the 3-decimal noise of `$$`: the same
        m.settings.remove(&131);
        m.rx_buffer = Some(256);
        m.firmware = Some(Firmware::GrblHal);
        let d: Vec<(String, String, Option<Reading>)> =
            compare(&p, &m).into_iter().filter(|c| c.differs).map(|c| (c.setting, c.key, c.machine)).collect();
        assert_eq!(
            d,
            vec![
                ("$30".into(), "s_max".into(), Some(Reading::Number(255.0))),
                ("$131".into(), "work_area_mm[1]".into(), None),
                ("$I".into(), "rx_buffer".into(), Some(Reading::Number(256.0))),
                ("$I".into(), "firmware".into(), Some(Reading::Text("grblhal".into()))),
            ]
        );
    }

    #[test]
    fn profile_updates_make_the_profile_equal_the_machine() {
        let resolved = crate::profile::sources::resolve("grbl-1.1-diode", None).unwrap();
        let diode = resolved.parse().unwrap();
        let k40 = Profile::load(crate::profile::DEFAULT_PROFILE, None).unwrap();
        let mut machine = machine_from(&k40);
        machine.settings.insert(32, 0.0);
        machine.settings.insert(11, 0.02);
        let updates = profile_updates(&diode, &compare(&diode, &machine));
        let keys: Vec<&str> = updates.iter().map(|(k, _)| k.as_str()).collect();
        assert_eq!(keys, ["junction_deviation_mm", "laser_mode", "work_area_mm", "max_rate_mm_min", "accel_mm_s2"]);
        // The diode's materials are slower than the K40's rates, so the edited file stays valid.
        let (text, _) =
            crate::profile::edit::set_values(&resolved.text, &updates, "diode", Some("grbl-1.1-diode")).unwrap();
        let updated = Profile::parse(&text, "diode", Some("grbl-1.1-diode")).unwrap();
        assert!(compare(&updated, &machine).iter().all(|c| !c.differs), "{text}");
        assert!(text.contains("work_area_mm = [300, 200]") && text.contains("junction_deviation_mm = 0.02 "));
        assert!(!updated.laser_mode);
    }
}
