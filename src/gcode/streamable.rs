//! The check every job passes before its first byte goes to a machine (`send`, `run`,
//! `calibrate`): the job grammar ([`super::grammar`]) and the work area of the profile against
//! where the beam really goes ([`super::bounds`]). Either refusal is an input error (exit 2) that
//! names the job, the line and the byte or move.

use super::bounds::{first_outside, job_bounds, JobBounds};
use super::grammar::{parse_job, refusal_error, Policy, Program};
use crate::error::{Error, Result};

/// Checks the job `bytes` (named `label` in messages) under `policy`, and that no move of it
/// leaves the `work_area_mm` (`[w, h]` from the job's origin) of the profile named `profile`.
/// Returns the parsed job and its extents.
pub fn check_streamable(
    label: &str,
    bytes: &[u8],
    policy: &Policy,
    work_area_mm: [f64; 2],
    profile: &str,
) -> Result<(Program, JobBounds)> {
    let program = parse_job(bytes, policy).map_err(|r| refusal_error(label, &r))?;
    let unfollowable = |e: super::bounds::Unfollowable| Error::input(format!("{label}: line {}: {}", e.line, e.reason));
    let start = [0.0; 3];
    if let Some(out) = first_outside(&program, start, work_area_mm).map_err(unfollowable)? {
        return Err(Error::input(format!(
            "{label}: refused before sending anything: {}, of profile {profile}: the machine would be driven \
             beyond its travel (into its frame, or into a limit alarm mid-burn)",
            out.describe(work_area_mm)
        )));
    }
    let bounds = job_bounds(&program, start).map_err(unfollowable)?;
    Ok((program, bounds))
}

/// The extent of every move of `text` (arcs, offsets and relative moves followed), for the
/// pre-flight travel check against `$130`/`$131`; `None` when the text does not pass the grammar
/// with system commands allowed, or has no move.
pub fn motion_bounds(text: &str) -> Option<[f64; 4]> {
    let all = Policy { allow_system_commands: true, allow_settings_reset: true, allow_startup_blocks: true };
    let program = parse_job(text.as_bytes(), &all).ok()?;
    job_bounds(&program, [0.0; 3]).ok()?.motion_mm
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_offset_out_of_the_area_is_refused_naming_line_offset_and_profile() {
        let job = b"G21 G90\nG0 X10 Y10\nG92 X-440 Y-240\nM4 S0\nG1 X1 Y1 S150 F600\nM5\n";
        let e = check_streamable("job.gcode", job, &Policy::default(), [300.0, 200.0], "k40").unwrap_err();
        assert_eq!(e.exit_code(), 2);
        for part in ["job.gcode", "line 5", "X up to 451.000", "line 3", "X450.000 Y250.000", "k40"] {
            assert!(e.message.contains(part), "{part}: {}", e.message);
        }
        let (_, b) =
            check_streamable("j", b"G0 X10 Y10\nG1 X20 S1 F1\n", &Policy::default(), [300.0, 200.0], "k40").unwrap();
        assert_eq!(b.motion_mm, Some([0.0, 0.0, 20.0, 10.0]));
    }

    #[test]
    fn motion_bounds_see_arcs() {
        assert_eq!(motion_bounds("G0 X0 Y0\nG2 X10 Y0 R5\n").map(|b| b[3].round()), Some(5.0));
        assert_eq!(motion_bounds("G1 X1 !\n"), None);
    }
}
