//! Pre-flight, before any motion line: the connect handshake (welcome line, or `?`, or a soft
//! reset; a running machine waited for), the machine Idle, `$$` (`$32` against the profile's
//! laser mode, the job inside `$130`/`$131`, other settings compared as warnings), `$I` (an
//! `[OPT:]` RX buffer smaller than the profile's refuses), and on a resume the machine's
//! position against the journal's. Then optionally the whole job in check mode (`$C`).
//!
//! Every refusal is a typed [`Refusal`]; nothing here moves the machine.

use super::events::Refusal;
use super::model::LineGeom;
use super::watch::distance_to_segment;
use super::RunOptions;
use crate::device::conn::{Conn, Talk};
use crate::device::grbl::protocol::{alarm_meaning, error_meaning, Message};
use crate::device::grbl::streamer::{Event, JobLine, StreamConfig, Streamer};
use crate::device::settings::{connect, read_build_info, read_setting_list, require_idle, ConnectTiming};
use crate::profile::Profile;
use std::time::{Duration, Instant};

/// What pre-flight learned.
#[derive(Debug, Default)]
pub(crate) struct Preflight {
    /// Differences worth reporting that do not refuse the job.
    pub warnings: Vec<String>,
    /// The machine state read (`Idle`).
    pub state: String,
    /// The machine position read, mm.
    pub position: Option<[f64; 3]>,
    /// The work position read (MPos − WCO), mm.
    pub work_position: Option<[f64; 3]>,
}

/// How far the machine may be from where the journal lets it be on a resume, mm.
pub const RESUME_POSITION_TOLERANCE_MM: f64 = 0.05;

/// A resume's position check: the machine (`machine`, machine coordinates; `work`, work
/// coordinates) must be where the journal left it, or (after a lost link, when the controller
/// ran out its buffer on its own) on the path of the lines it may have run since: `path`, the
/// moves of the lines from the journal's completed line to the last one sent. A reset or a
/// power cycle that lost the position puts it anywhere else.
pub(crate) fn check_resume_position(
    journal: [f64; 3],
    machine: [f64; 3],
    work: [f64; 3],
    path: &[LineGeom],
) -> Result<(), Refusal> {
    let tol = RESUME_POSITION_TOLERANCE_MM;
    if (0..3).all(|a| (machine[a] - journal[a]).abs() <= tol) {
        return Ok(());
    }
    if path.iter().any(|g| distance_to_segment([work[0], work[1]], g.from, g.to) <= tol) {
        return Ok(());
    }
    Err(Refusal::ResumePosition { machine, journal })
}

/// The work-area check again, with the controller's stored offsets (`$#`) that the job
/// selects (`G54`..`G59`, read before the first line): `path` is the job's path in machine
/// coordinates ([`super::watch::watch_path`]), held in the `G54` frame (the frame of the static
/// check and of the profile's work area) against `[0, work_area_mm]`. A `G55` stored at X280
/// moves a job the static check passed (it took every offset as zero) 280 mm to the right.
pub(crate) fn check_stored_offsets(
    path: &[Option<crate::gcode::bounds::PathMove>],
    lines: &[JobLine],
    start: &crate::gcode::bounds::MachineStart,
    profile: &Profile,
) -> Result<(), Refusal> {
    const SLACK_MM: f64 = 1e-3;
    let g54 = start.wcs_offsets[0];
    let [w, h] = profile.work_area_mm;
    for (i, m) in path.iter().enumerate() {
        let Some(m) = m else { continue };
        let e = [m.extent[0] - g54[0], m.extent[1] - g54[1], m.extent[2] - g54[0], m.extent[3] - g54[1]];
        let mut over = Vec::new();
        if e[0] < -SLACK_MM {
            over.push(format!("X down to {:.3} mm", e[0]));
        }
        if e[1] < -SLACK_MM {
            over.push(format!("Y down to {:.3} mm", e[1]));
        }
        if e[2] > w + SLACK_MM {
            over.push(format!("X up to {:.3} mm", e[2]));
        }
        if e[3] > h + SLACK_MM {
            over.push(format!("Y up to {:.3} mm", e[3]));
        }
        if !over.is_empty() {
            let offsets: Vec<String> = (0..6)
                .filter(|&k| start.wcs_offsets[k] != [0.0; 3])
                .map(|k| {
                    let o = start.wcs_offsets[k];
                    format!("G{} at X{:.3} Y{:.3}", 54 + k, o[0], o[1])
                })
                .collect();
            let line = lines.get(i).map_or(0, |l| l.number);
            return Err(Refusal::Travel {
                over: vec![format!(
                    "line {line}: with the controller's stored offsets ({}; read with $#) the move reaches {}, outside the work area 0..{w:.3} x 0..{h:.3} mm of profile {}",
                    if offsets.is_empty() { "all zero".to_string() } else { offsets.join(", ") },
                    over.join(", "),
                    profile.name
                )],
            });
        }
    }
    Ok(())
}

/// Pre-flight (module doc). `bounds` are the job's X/Y bounds from the job model; the
/// real-geometry bounds (arcs, offsets, G91) of `src/gcode/bounds.rs` replace them there.
pub(crate) fn preflight(
    conn: &mut Conn,
    talk: &mut Talk,
    opts: &RunOptions,
    profile: &Profile,
    bounds: Option<[f64; 4]>,
    link: &str,
) -> Result<Preflight, Refusal> {
    let mut pre = Preflight::default();
    let timing = ConnectTiming { welcome: opts.welcome_timeout, idle_wait: opts.idle_wait, poll: opts.status_interval };
    let connected =
        connect(conn, talk, timing, profile.baud, link).map_err(|message| Refusal::Controller { message })?;
    let state = connected.status.state.expect("parsed status has a state");
    pre.state = state.name();
    pre.position = connected.status.machine_position(None);
    pre.work_position = match (connected.status.wpos, connected.status.mpos, connected.status.wco) {
        (Some(w), _, _) => Some(w),
        (None, Some(m), Some(o)) => Some([m[0] - o[0], m[1] - o[1], m[2] - o[2]]),
        (None, m, None) => m,
        _ => None,
    };
    require_idle(state, connected.alarm_lock, "send again")
        .map_err(|advice| Refusal::NotIdle { state: state.name(), advice })?;
    let settings = read_setting_list(conn, talk).map_err(|e| lost_or(conn, link, e))?;
    let get = |n: u32| settings.get(&n).copied();
    match get(32) {
        Some(v) if (v != 0.0) != profile.laser_mode => {
            return Err(Refusal::LaserMode { machine: v, profile: profile.name.clone(), expected: profile.laser_mode });
        }
        Some(_) => {}
        None => return Err(Refusal::NoLaserMode),
    }
    if let (Some(b), Some(w), Some(h)) = (bounds, get(130), get(131)) {
        let mut over = Vec::new();
        if b[0] < -1e-6 {
            over.push(format!("X down to {:.3} mm (below 0)", b[0]));
        }
        if b[1] < -1e-6 {
            over.push(format!("Y down to {:.3} mm (below 0)", b[1]));
        }
        if b[2] > w + 1e-6 {
            over.push(format!("X up to {:.3} mm (beyond $130={w})", b[2]));
        }
        if b[3] > h + 1e-6 {
            over.push(format!("Y up to {:.3} mm (beyond $131={h})", b[3]));
        }
        if !over.is_empty() {
            return Err(Refusal::Travel { over });
        }
    }
    for (n, want) in profile.expected_settings() {
        if matches!(n, 32 | 130 | 131) {
            continue;
        }
        if let Some(v) = get(n) {
            if (v - want).abs() > 1e-6 * want.abs().max(1.0) {
                pre.warnings.push(format!("${n}={v} on the controller, {want} in profile {}", profile.name));
            }
        }
    }
    let opt = read_build_info(conn, talk).map_err(|e| lost_or(conn, link, e))?.options.map(|(_, _, rx)| rx);
    match opt {
        Some(rx) if rx < profile.rx_buffer => {
            return Err(Refusal::RxBuffer { machine: rx, profile: profile.name.clone(), expected: profile.rx_buffer });
        }
        Some(_) => {}
        None => pre
            .warnings
            .push(format!("no [OPT:] in $I: RX buffer of {} bytes taken from the profile", profile.rx_buffer)),
    }
    Ok(pre)
}

pub(crate) fn lost_or(conn: &Conn, link: &str, e: String) -> Refusal {
    match &conn.lost {
        Some(why) => Refusal::Controller { message: format!("{link}: link lost during pre-flight: {why}") },
        None => Refusal::Settings { message: e },
    }
}

/// The job in check mode (`$C`); `Err` lists every line that errors.
pub(crate) fn check_mode(
    conn: &mut Conn,
    talk: &mut Talk,
    opts: &RunOptions,
    lines: &[JobLine],
    profile: &Profile,
) -> Result<(), Refusal> {
    let refuse = |message: String| Refusal::CheckMode { message };
    talk.command(conn, "$C", Duration::from_secs(3)).map_err(|e| refuse(format!("entering check mode: {e}")))?;
    let cfg = StreamConfig {
        rx_buffer: profile.rx_buffer as usize,
        planner_blocks: profile.planner_blocks as usize,
        mode: opts.mode,
        check_mode: true,
        ..StreamConfig::default()
    };
    let mut st = Streamer::new(cfg, lines.to_vec());
    let mut errors = Vec::new();
    let mut trouble = None;
    let mut last_reply = Instant::now();
    while !st.all_acked() {
        let out = st.take_output();
        conn.write(&out);
        if let Some(b) = conn.recv(Duration::from_millis(10)) {
            st.on_bytes(&b);
            last_reply = Instant::now();
        }
        while let Some(ev) = st.poll_event() {
            match ev {
                Event::Rejected { index, code } => errors.push((index, code)),
                Event::Alarm(c) => trouble = Some(format!("ALARM:{c} in check mode ({})", alarm_meaning(c))),
                Event::Reset(_) => trouble = Some("the controller reset during check mode".into()),
                Event::Unreadable(t) => trouble = Some(format!("unreadable reply {t:?} in check mode")),
                _ => {}
            }
        }
        if let Some(why) = &conn.lost {
            return Err(refuse(format!("link lost during check mode: {why}")));
        }
        if trouble.is_some() || last_reply.elapsed() > opts.reply_timeout {
            break;
        }
    }
    // Leaving check mode resets the controller (welcome line), which also flushes anything left.
    conn.write(b"$C\n");
    let (_, ok) = talk.read_until(conn, Duration::from_secs(3), |m| matches!(m, Message::Welcome(_)));
    if let Some(t) = trouble {
        return Err(refuse(t));
    }
    if !ok {
        return Err(refuse("no welcome line after leaving check mode".into()));
    }
    if !st.all_acked() {
        return Err(refuse(format!("check mode: no reply for {:.0} s", opts.reply_timeout.as_secs_f64())));
    }
    if !errors.is_empty() {
        let list: Vec<String> = errors
            .iter()
            .map(|&(i, c)| {
                format!("line {}: {} -> error:{c} ({})", lines[i].number, lines[i].text.trim(), error_meaning(c))
            })
            .collect();
        return Err(refuse(format!(
            "check mode found {} bad line(s), nothing burned:\n{}",
            errors.len(),
            list.join("\n")
        )));
    }
    Ok(())
}
