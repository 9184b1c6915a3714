//! Where the beam actually goes: a job's blocks followed the way GRBL 1.1 executes them, so the
//! work-area check sees every millimetre. Pure: a [`Program`] in, extents out.
//!
//! Followed: units (`G20`/`G21`), absolute and relative distance (`G90`/`G91`), the arc plane
//! (`G17`/`G18`/`G19`), arcs `G2`/`G3` in both forms (centre offsets `I J K`, or radius `R`,
//! negative for the long way round, as GRBL reads them), helical Z, the work coordinate systems
//! `G54`–`G59`, their offsets set by `G10 L2`/`L20`, the temporary offset `G92`/`G92.1`, one-block
//! machine coordinates `G53`, and program end (`M2`/`M30`: back to `G54`, `G90`, `G17`, laser off).
//! Arcs are measured exactly (their end points and every axis extreme the swept angle passes), not
//! by their chords, so an extent is never smaller than the path GRBL draws.
//!
//! Coordinates are those the job starts in: the check, like GRBL's travel settings `$130`/`$131`,
//! takes the work area as `[0, w] × [0, h]` from that origin, with every work offset zero and the
//! head at the given start point when the job begins.

use super::grammar::{Block, BlockKind, Program, Word};

/// `[xmin, ymin, xmax, ymax]`, mm.
pub type Rect = [f64; 4];

/// Extents of a job, mm, in the coordinates it starts in.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct JobBounds {
    /// Every move, travel included (where the head goes).
    pub motion_mm: Option<Rect>,
    /// Moves with the laser on (`M3`/`M4`, S > 0, `G1`/`G2`/`G3`).
    pub burn_mm: Option<Rect>,
    /// Lowest and highest Z reached.
    pub z_mm: Option<[f64; 2]>,
}

/// The first move that leaves the work area.
#[derive(Debug, Clone, PartialEq)]
pub struct Outside {
    /// 1-based line of the move.
    pub line: usize,
    /// The move's extent, mm.
    pub extent: Rect,
    /// The last line that set an offset (`G92`, `G10`, `G54`–`G59`) before it, and where that
    /// offset puts program X0 Y0, mm.
    pub offset: Option<(usize, [f64; 2])>,
}

impl Outside {
    /// What went out and where, for an error message.
    pub fn describe(&self, area: [f64; 2]) -> String {
        let [x0, y0, x1, y1] = self.extent;
        let mut over = Vec::new();
        if x0 < -SLACK_MM {
            over.push(format!("X down to {x0:.3}"));
        }
        if y0 < -SLACK_MM {
            over.push(format!("Y down to {y0:.3}"));
        }
        if x1 > area[0] + SLACK_MM {
            over.push(format!("X up to {x1:.3}"));
        }
        if y1 > area[1] + SLACK_MM {
            over.push(format!("Y up to {y1:.3}"));
        }
        let mut s = format!(
            "line {}: the move reaches {} mm, outside the work area 0..{:.3} x 0..{:.3} mm",
            self.line,
            over.join(", "),
            area[0],
            area[1]
        );
        if let Some((line, [ox, oy])) = self.offset {
            s.push_str(&format!(
                " (the offset set on line {line} puts the job's X0 Y0 at X{ox:.3} Y{oy:.3} of the work area)"
            ));
        }
        s
    }
}

/// How far outside the area a point may lie and still count as inside (rounding of 3-decimal
/// programs), mm.
pub const SLACK_MM: f64 = 1e-6;

/// A block the follower cannot execute (an arc with no geometry), naming the line.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Unfollowable {
    /// 1-based line.
    pub line: usize,
    /// Why.
    pub reason: String,
}

/// Modal state of the machine as far as positions go.
#[derive(Debug, Clone)]
struct Machine {
    /// Position in start coordinates, mm.
    pos: [f64; 3],
    inches: bool,
    relative: bool,
    /// Arc plane: axis 0, axis 1, linear axis.
    plane: [usize; 3],
    motion: i64,
    /// Active work coordinate system, 0..6 (G54..G59).
    wcs: usize,
    wcs_offsets: [[f64; 3]; 6],
    g92: [f64; 3],
    laser_on: bool,
    s: f64,
    last_offset_line: Option<usize>,
}

const XY: [usize; 3] = [0, 1, 2];
const ZX: [usize; 3] = [2, 0, 1];
const YZ: [usize; 3] = [1, 2, 0];

impl Machine {
    fn new(start: &MachineStart) -> Self {
        Machine {
            pos: start.pos,
            inches: false,
            relative: false,
            plane: XY,
            motion: 0,
            wcs: start.wcs.min(5),
            wcs_offsets: start.wcs_offsets,
            g92: start.g92,
            laser_on: false,
            s: 0.0,
            last_offset_line: None,
        }
    }

    fn mm(&self, v: f64) -> f64 {
        if self.inches {
            v * 25.4
        } else {
            v
        }
    }

    /// Program X0 Y0 Z0 in start coordinates.
    fn program_origin(&self) -> [f64; 3] {
        std::array::from_fn(|a| self.wcs_offsets[self.wcs][a] + self.g92[a])
    }
}

/// One move's path extent in start coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
struct MoveExtent {
    xy: Rect,
    z: [f64; 2],
    burns: bool,
    /// The move's path in the XY plane.
    shape: PathShape,
}

/// Where one move goes in the XY plane, mm: what the position watch holds a status report
/// against (a point on the path, or how far from it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PathShape {
    /// A straight move (its XY projection).
    Segment {
        /// Start point.
        from: [f64; 2],
        /// End point.
        to: [f64; 2],
    },
    /// An arc in the XY plane (`G17`, helical Z included): GRBL draws it as chords within
    /// `$12` (0.002 mm), well inside any tolerance the watch uses.
    Arc {
        /// Centre.
        center: [f64; 2],
        /// Radius.
        radius: f64,
        /// Angle of the start point around the centre, rad.
        start_angle: f64,
        /// Signed angle swept, rad (negative clockwise).
        sweep: f64,
    },
    /// An arc in the `G18`/`G19` plane: its XY projection is judged by its extent.
    Extent(Rect),
}

impl PathShape {
    /// Distance from `p` to the path, mm.
    pub fn distance(&self, p: [f64; 2]) -> f64 {
        match *self {
            PathShape::Segment { from, to } => segment_distance(p, from, to),
            PathShape::Arc { center, radius, start_angle, sweep } => {
                let angle = (p[1] - center[1]).atan2(p[0] - center[0]);
                let ahead = if sweep >= 0.0 { angle - start_angle } else { start_angle - angle };
                if ahead.rem_euclid(std::f64::consts::TAU) <= sweep.abs() {
                    return ((p[0] - center[0]).hypot(p[1] - center[1]) - radius).abs();
                }
                let end = |a: f64| [center[0] + radius * a.cos(), center[1] + radius * a.sin()];
                let (a, b) = (end(start_angle), end(start_angle + sweep));
                (p[0] - a[0]).hypot(p[1] - a[1]).min((p[0] - b[0]).hypot(p[1] - b[1]))
            }
            PathShape::Extent(r) => {
                let dx = (r[0] - p[0]).max(p[0] - r[2]).max(0.0);
                let dy = (r[1] - p[1]).max(p[1] - r[3]).max(0.0);
                dx.hypot(dy)
            }
        }
    }
}

/// Distance from `p` to the segment `a`–`b`.
pub fn segment_distance(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 { (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2).clamp(0.0, 1.0) } else { 0.0 };
    (p[0] - (a[0] + t * dx)).hypot(p[1] - (a[1] + t * dy))
}

/// One move of a job as the machine runs it: the job line, its XY path and whether it burns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathMove {
    /// 1-based line of the move.
    pub line: usize,
    /// Its path.
    pub shape: PathShape,
    /// A feed move with the laser on.
    pub burns: bool,
    /// Its XY extent.
    pub extent: Rect,
}

/// The coordinate state a job starts from, mm, in whatever frame the caller measures positions in
/// (the position watch: machine coordinates). [`MachineStart::at`] is the work-area check's
/// frame: every offset zero.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MachineStart {
    /// Where the head is.
    pub pos: [f64; 3],
    /// The active work coordinate system, 0..6 (`G54`..`G59`).
    pub wcs: usize,
    /// The offsets of `G54`..`G59`.
    pub wcs_offsets: [[f64; 3]; 6],
    /// The `G92` offset.
    pub g92: [f64; 3],
}

impl MachineStart {
    /// At `pos`, `G54` active, every offset zero.
    pub fn at(pos: [f64; 3]) -> MachineStart {
        MachineStart { pos, wcs: 0, wcs_offsets: [[0.0; 3]; 6], g92: [0.0; 3] }
    }
}

fn value(words: &[Word], letter: u8) -> Option<f64> {
    words.iter().rev().find(|w| w.letter == letter).map(|w| w.value)
}

fn has_code(words: &[Word], letter: u8, code: i64) -> bool {
    words.iter().any(|w| w.letter == letter && w.code() == code)
}

impl Machine {
    /// Executes one block; the extent of its move, if it moved.
    fn block(&mut self, line: usize, words: &[Word]) -> Result<Option<MoveExtent>, String> {
        for w in words {
            match (w.letter, w.code()) {
                (b'G', 200) => self.inches = true,
                (b'G', 210) => self.inches = false,
                (b'G', 900) => self.relative = false,
                (b'G', 910) => self.relative = true,
                (b'G', 170) => self.plane = XY,
                (b'G', 180) => self.plane = ZX,
                (b'G', 190) => self.plane = YZ,
                (b'G', c @ (0 | 10 | 20 | 30 | 800)) => self.motion = c,
                (b'G', c @ 540..=590) if c % 10 == 0 => {
                    self.wcs = ((c - 540) / 10) as usize;
                    self.last_offset_line = Some(line);
                }
                (b'M', 30 | 40) => self.laser_on = true,
                (b'M', 50) => self.laser_on = false,
                (b'M', 20 | 300) => {
                    self.laser_on = false;
                    self.wcs = 0;
                    self.relative = false;
                    self.plane = XY;
                    self.motion = 10;
                }
                (b'S', _) => self.s = w.value,
                _ => {}
            }
        }
        let axes: [Option<f64>; 3] = [value(words, b'X'), value(words, b'Y'), value(words, b'Z')];
        let any_axis = axes.iter().any(Option::is_some);
        // Non-modal commands that take the axis words for themselves.
        if has_code(words, b'G', 100) {
            let p = value(words, b'P').unwrap_or(0.0).round() as usize;
            let l = value(words, b'L').map(|l| l.round() as i64);
            let idx = if p == 0 { self.wcs } else { (p - 1).min(5) };
            for (a, v) in axes.iter().enumerate() {
                let Some(v) = v.map(|v| self.mm(v)) else { continue };
                match l {
                    Some(2) => self.wcs_offsets[idx][a] = v,
                    Some(20) => self.wcs_offsets[idx][a] = self.pos[a] - self.g92[a] - v,
                    _ => return Err("G10 without L2 or L20".into()),
                }
            }
            self.last_offset_line = Some(line);
            return Ok(None);
        }
        if has_code(words, b'G', 921) {
            self.g92 = [0.0; 3];
            self.last_offset_line = Some(line);
            return Ok(None);
        }
        if has_code(words, b'G', 920) {
            for (a, v) in axes.iter().enumerate() {
                if let Some(v) = v.map(|v| self.mm(v)) {
                    self.g92[a] = self.pos[a] - self.wcs_offsets[self.wcs][a] - v;
                }
            }
            self.last_offset_line = Some(line);
            return Ok(None);
        }
        if has_code(words, b'G', 40) || !any_axis || self.motion == 800 {
            return Ok(None);
        }
        let machine_coords = has_code(words, b'G', 530);
        let origin = self.program_origin();
        let from = self.pos;
        let mut to = from;
        for (a, v) in axes.iter().enumerate() {
            if let Some(v) = v.map(|v| self.mm(v)) {
                to[a] = if machine_coords {
                    v
                } else if self.relative {
                    from[a] + v
                } else {
                    origin[a] + v
                };
            }
        }
        let burns = self.laser_on && self.s > 0.0 && matches!(self.motion, 10 | 20 | 30);
        let extent = match self.motion {
            20 | 30 => {
                let offsets =
                    [value(words, b'I'), value(words, b'J'), value(words, b'K')].map(|o| o.map(|v| self.mm(v)));
                let radius = value(words, b'R').map(|r| self.mm(r));
                arc_extent(&ArcMove { from, to, plane: self.plane, offsets, radius, clockwise: self.motion == 20 })?
            }
            _ => line_extent(from, to),
        };
        self.pos = to;
        Ok(Some(MoveExtent { burns, ..extent }))
    }
}

fn line_extent(a: [f64; 3], b: [f64; 3]) -> MoveExtent {
    MoveExtent {
        xy: [a[0].min(b[0]), a[1].min(b[1]), a[0].max(b[0]), a[1].max(b[1])],
        z: [a[2].min(b[2]), a[2].max(b[2])],
        burns: false,
        shape: PathShape::Segment { from: [a[0], a[1]], to: [b[0], b[1]] },
    }
}

/// One arc block as GRBL reads it: from `from` to `to` (mm, start coordinates) in the plane
/// `plane` (axis 0, axis 1, linear axis), with the centre given by `offsets` (I, J, K: relative to
/// the start) or by `radius` (negative: more than 180°).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArcMove {
    /// Start point.
    pub from: [f64; 3],
    /// End point.
    pub to: [f64; 3],
    /// Axis 0, axis 1 and the linear axis of the plane (`G17`: X, Y, Z).
    pub plane: [usize; 3],
    /// I, J, K as given.
    pub offsets: [Option<f64>; 3],
    /// R as given.
    pub radius: Option<f64>,
    /// `G2`.
    pub clockwise: bool,
}

/// The centre of `arc` in its plane (axis 0, axis 1).
pub fn arc_center(arc: &ArcMove) -> Result<[f64; 2], String> {
    let ArcMove { from, to, plane, offsets, radius, clockwise } = *arc;
    let [a0, a1, _] = plane;
    if let Some(r) = radius {
        let x = to[a0] - from[a0];
        let y = to[a1] - from[a1];
        let d2 = x * x + y * y;
        if d2 == 0.0 {
            return Err("an R-form arc needs an end point other than its start".into());
        }
        let h2 = 4.0 * r * r - d2;
        if h2 < 0.0 {
            return Err(format!("radius {:.3} mm is too small for an end point {:.3} mm away", r.abs(), d2.sqrt()));
        }
        // Distance of the centre from the chord's midpoint over the chord length, signed so that a
        // clockwise arc with a positive radius is the short one.
        let mut h = -h2.sqrt() / d2.sqrt();
        if !clockwise {
            h = -h;
        }
        if r < 0.0 {
            h = -h;
        }
        return Ok([from[a0] + 0.5 * (x - y * h), from[a1] + 0.5 * (y + x * h)]);
    }
    let (o0, o1) = (offsets[a0], offsets[a1]);
    if o0.is_none() && o1.is_none() {
        return Err("an arc needs I/J/K offsets in its plane or an R".into());
    }
    Ok([from[a0] + o0.unwrap_or(0.0), from[a1] + o1.unwrap_or(0.0)])
}

/// The signed angle an arc sweeps (negative clockwise), as GRBL decides it: an end point equal to
/// the start is a full circle.
pub fn arc_sweep(from: [f64; 2], to: [f64; 2], center: [f64; 2], clockwise: bool) -> f64 {
    const EPS: f64 = 5e-7;
    let r = [from[0] - center[0], from[1] - center[1]];
    let rt = [to[0] - center[0], to[1] - center[1]];
    let mut travel = (r[0] * rt[1] - r[1] * rt[0]).atan2(r[0] * rt[0] + r[1] * rt[1]);
    if clockwise {
        if travel >= -EPS {
            travel -= std::f64::consts::TAU;
        }
    } else if travel <= EPS {
        travel += std::f64::consts::TAU;
    }
    travel
}

fn arc_extent(arc: &ArcMove) -> Result<MoveExtent, String> {
    let ArcMove { from, to, plane: [a0, a1, _], clockwise, .. } = *arc;
    let c = arc_center(arc)?;
    let s = [from[a0], from[a1]];
    let r = (s[0] - c[0]).hypot(s[1] - c[1]);
    if !(r > 0.0 && r.is_finite()) {
        return Err("an arc of radius 0".into());
    }
    let travel = arc_sweep(s, [to[a0], to[a1]], c, clockwise);
    let start_angle = (s[1] - c[1]).atan2(s[0] - c[0]);
    let mut lo = [from[0].min(to[0]), from[1].min(to[1]), from[2].min(to[2])];
    let mut hi = [from[0].max(to[0]), from[1].max(to[1]), from[2].max(to[2])];
    for k in 0..4 {
        let phi = k as f64 * std::f64::consts::FRAC_PI_2;
        let ahead = if travel > 0.0 { phi - start_angle } else { start_angle - phi }.rem_euclid(std::f64::consts::TAU);
        if ahead <= travel.abs() {
            let p = [c[0] + r * phi.cos(), c[1] + r * phi.sin()];
            for (axis, v) in [(a0, p[0]), (a1, p[1])] {
                lo[axis] = lo[axis].min(v);
                hi[axis] = hi[axis].max(v);
            }
        }
    }
    // Helical motion along the linear axis is linear in the angle: its ends bound it.
    let xy = [lo[0], lo[1], hi[0], hi[1]];
    let shape = if [a0, a1] == [0, 1] {
        PathShape::Arc { center: c, radius: r, start_angle, sweep: travel }
    } else {
        PathShape::Extent(xy)
    };
    Ok(MoveExtent { xy, z: [lo[2], hi[2]], burns: false, shape })
}

fn grow(r: &mut Option<Rect>, e: Rect) {
    *r = Some(match *r {
        None => e,
        Some(b) => [b[0].min(e[0]), b[1].min(e[1]), b[2].max(e[2]), b[3].max(e[3])],
    });
}

/// Follows `program` from `start` (mm), calling `visit` with each move's line and extent.
fn follow(
    program: &Program,
    start: &MachineStart,
    mut visit: impl FnMut(&Block, &Machine, &MoveExtent) -> bool,
) -> Result<JobBounds, Unfollowable> {
    let mut m = Machine::new(start);
    let mut out = JobBounds::default();
    for b in &program.blocks {
        let BlockKind::Words(words) = &b.kind else { continue };
        let ext = m.block(b.line, words).map_err(|reason| Unfollowable { line: b.line, reason })?;
        if let Some(e) = ext {
            grow(&mut out.motion_mm, e.xy);
            if e.burns {
                grow(&mut out.burn_mm, e.xy);
            }
            out.z_mm = Some(match out.z_mm {
                None => e.z,
                Some(z) => [z[0].min(e.z[0]), z[1].max(e.z[1])],
            });
            if !visit(b, &m, &e) {
                break;
            }
        }
    }
    Ok(out)
}

/// The extents of `program` started at `start` (mm). Errors name a line whose arc has no geometry.
pub fn job_bounds(program: &Program, start: [f64; 3]) -> Result<JobBounds, Unfollowable> {
    follow(program, &MachineStart::at(start), |_, _, _| true)
}

/// Every move of `program` from `start`, in order: where the machine really goes (arcs as arcs,
/// offsets and relative moves followed), for the position watch. Errors name a line whose arc
/// has no geometry.
pub fn job_path(program: &Program, start: &MachineStart) -> Result<Vec<PathMove>, Unfollowable> {
    let mut out = Vec::new();
    follow(program, start, |b, _, e| {
        out.push(PathMove { line: b.line, shape: e.shape, burns: e.burns, extent: e.xy });
        true
    })?;
    Ok(out)
}

/// The first move of `program` (from `start`) that leaves `[0, area[0]] × [0, area[1]]`, if any.
pub fn first_outside(program: &Program, start: [f64; 3], area: [f64; 2]) -> Result<Option<Outside>, Unfollowable> {
    let mut found = None;
    follow(program, &MachineStart::at(start), |b, m, e| {
        let [x0, y0, x1, y1] = e.xy;
        let out = x0 < -SLACK_MM || y0 < -SLACK_MM || x1 > area[0] + SLACK_MM || y1 > area[1] + SLACK_MM;
        if out {
            let origin = m.program_origin();
            let offset = m.last_offset_line.map(|l| (l, [origin[0], origin[1]]));
            found = Some(Outside { line: b.line, extent: e.xy, offset });
        }
        !out
    })?;
    Ok(found)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gcode::grammar::{parse_job, Policy};

    fn program(text: &str) -> Program {
        let all = Policy { allow_system_commands: true, ..Policy::default() };
        parse_job(text.as_bytes(), &all).unwrap()
    }

    fn bounds(text: &str) -> JobBounds {
        job_bounds(&program(text), [0.0; 3]).unwrap()
    }

    /// An independent reading of one XY arc: walks from the start around the centre in small
    /// angle steps in the arc's direction until it passes the end point's angle (a full turn
    /// when the end is the start), and returns the box of the visited points.
    fn sampled_arc(start: [f64; 2], end: [f64; 2], c: [f64; 2], clockwise: bool) -> Rect {
        let r = (start[0] - c[0]).hypot(start[1] - c[1]);
        let a0 = (start[1] - c[1]).atan2(start[0] - c[0]);
        let a1 = (end[1] - c[1]).atan2(end[0] - c[0]);
        let dir = if clockwise { -1.0 } else { 1.0 };
        let mut span = (dir * (a1 - a0)).rem_euclid(std::f64::consts::TAU);
        if span < 1e-9 {
            span = std::f64::consts::TAU;
        }
        let n = 200_000;
        let mut b = [end[0], end[1], end[0], end[1]];
        for i in 0..=n {
            let a = a0 + dir * span * i as f64 / n as f64;
            let (x, y) = (c[0] + r * a.cos(), c[1] + r * a.sin());
            b = [b[0].min(x), b[1].min(y), b[2].max(x), b[3].max(y)];
        }
        b
    }

    fn close(a: Rect, b: Rect, tol: f64) -> bool {
        a.iter().zip(b).all(|(x, y)| (x - y).abs() <= tol)
    }

    #[test]
    fn ij_arcs_match_a_densely_sampled_arc_in_every_direction_and_quadrant() {
        let centers = [[50.0, 50.0], [10.0, 80.0]];
        let mut checked = 0;
        for c in centers {
            for (sa, ea) in [(0.3, 2.0), (2.0, 0.3), (-2.5, 2.9), (1.0, 1.0), (3.0, -3.0), (0.0, 4.71238898)] {
                for clockwise in [false, true] {
                    let r = 17.5;
                    let s = [c[0] + r * f64::cos(sa), c[1] + r * f64::sin(sa)];
                    let e = [c[0] + r * f64::cos(ea), c[1] + r * f64::sin(ea)];
                    let text = format!(
                        "G0 X{:.6} Y{:.6}\nG{} X{:.6} Y{:.6} I{:.6} J{:.6}\n",
                        s[0],
                        s[1],
                        if clockwise { 2 } else { 3 },
                        e[0],
                        e[1],
                        c[0] - s[0],
                        c[1] - s[1]
                    );
                    let p = program(&text);
                    let mut arc = None;
                    follow(&p, &MachineStart::at([s[0], s[1], 0.0]), |b, _, e| {
                        if b.line == 2 {
                            arc = Some(e.xy);
                        }
                        true
                    })
                    .unwrap();
                    let want = sampled_arc(s, e, c, clockwise);
                    assert!(close(arc.unwrap(), want, 1e-4), "{text}: {:?} vs sampled {want:?}", arc.unwrap());
                    checked += 1;
                }
            }
        }
        assert_eq!(checked, 24);
    }

    #[test]
    fn r_form_arcs_take_the_short_or_long_way_as_grbl_does() {
        // Half circle over the top, centre (5, 0).
        let b = bounds("G0 X0 Y0\nG2 X10 Y0 R5\n").motion_mm.unwrap();
        assert!(close(b, [0.0, 0.0, 10.0, 5.0], 1e-9), "{b:?}");
        // Short clockwise arc of radius 10 from (0,0) to (10,0): centre below the chord.
        let cy = -(100.0f64 - 25.0).sqrt();
        let short = bounds("G2 X10 Y0 R10\n").motion_mm.unwrap();
        let want = sampled_arc([0.0, 0.0], [10.0, 0.0], [5.0, cy], true);
        assert!(close(short, want, 1e-4), "{short:?} vs {want:?}");
        // The long one (R negative): centre above, the arc dips far below.
        let long = bounds("G2 X10 Y0 R-10\n").motion_mm.unwrap();
        let want = sampled_arc([0.0, 0.0], [10.0, 0.0], [5.0, -cy], true);
        assert!(close(long, want, 1e-4), "{long:?} vs {want:?}");
        assert!((long[3] - (10.0 - cy)).abs() < 1e-9 && long[0] < -4.9, "the long way round the top: {long:?}");
        let e = job_bounds(&program("G2 X30 Y0 R10\n"), [0.0; 3]).unwrap_err();
        assert_eq!(e.line, 1);
        assert!(e.reason.contains("too small"), "{}", e.reason);
    }

    #[test]
    fn the_issue_arc_past_the_travel_is_seen() {
        // A G2 whose end points are inside 300 mm but whose bulge is not.
        let p = program("G21 G90\nM4 S0\nG0 X280 Y100\nG1 S500 F600\nG2 X280 Y60 I10 J-20\nM5\n");
        let b = job_bounds(&p, [0.0; 3]).unwrap();
        let r = 10f64.hypot(20.0);
        assert!((b.motion_mm.unwrap()[2] - (290.0 + r)).abs() < 1e-9, "{b:?}");
        assert!((b.burn_mm.unwrap()[2] - (290.0 + r)).abs() < 1e-9);
        let out = first_outside(&p, [0.0; 3], [300.0, 200.0]).unwrap().unwrap();
        assert_eq!(out.line, 5);
        assert!(out.describe([300.0, 200.0]).contains("X up to 312.361"), "{}", out.describe([300.0, 200.0]));
    }

    #[test]
    fn offsets_and_relative_moves_are_followed() {
        // G92 at (10, 10) calls that point (-440, -240): program (0, 0) is then (450, 250).
        let p = program("G0 X10 Y10\nG92 X-440 Y-240\nG0 X0 Y0\n");
        let out = first_outside(&p, [0.0; 3], [300.0, 200.0]).unwrap().unwrap();
        assert_eq!(out.line, 3);
        assert_eq!(out.offset, Some((2, [450.0, 250.0])));
        assert!(out.describe([300.0, 200.0]).contains("line 2"));
        // G92.1 clears it again.
        assert_eq!(bounds("G0 X10 Y10\nG92 X0 Y0\nG0 X5\nG92.1\nG0 X5\n").motion_mm, Some([0.0, 0.0, 15.0, 10.0]));
        // G10 L2 / L20 and G55.
        assert_eq!(bounds("G10 L2 P2 X100 Y50\nG55\nG0 X1 Y1\n").motion_mm, Some([0.0, 0.0, 101.0, 51.0]));
        assert_eq!(bounds("G0 X20 Y20\nG10 L20 P1 X0 Y0\nG0 X5 Y5\n").motion_mm, Some([0.0, 0.0, 25.0, 25.0]));
        // M30 goes back to G54 (whose offset is zero here).
        assert_eq!(bounds("G10 L2 P2 X100\nG55\nG0 X1\nM30\nG0 X1\n").motion_mm, Some([0.0, 0.0, 101.0, 0.0]));
        // G91 relative, inches, G53 machine coordinates.
        assert_eq!(bounds("G91\nG0 X10 Y5\nG0 X10 Y5\n").motion_mm, Some([0.0, 0.0, 20.0, 10.0]));
        assert_eq!(bounds("G20\nG0 X1 Y2\n").motion_mm, Some([0.0, 0.0, 25.4, 50.8]));
        assert_eq!(bounds("G92 X-100\nG53 G0 X5\n").motion_mm, Some([0.0, 0.0, 5.0, 0.0]));
        // Offsets and dwell are not moves.
        assert_eq!(bounds("G4 P1\nG92 X5\n").motion_mm, None);
    }

    #[test]
    fn burns_are_laser_on_feed_moves_only() {
        let b = bounds("M4 S0\nG1 X10 F100\nS500\nG0 X20 Y20\nG1 X30 Y25\nM5\nG1 X40\n");
        assert_eq!(b.burn_mm, Some([20.0, 20.0, 30.0, 25.0]));
        assert_eq!(b.motion_mm, Some([0.0, 0.0, 40.0, 25.0]));
    }

    #[test]
    fn planes_g18_and_g19_bound_their_own_axes() {
        // G18 (ZX): K is the Z offset, I the X offset; a full circle of radius 5 around X5 Z0.
        let b = bounds("G18\nG2 X0 Z0 I5 K0\n");
        assert!(close(b.motion_mm.unwrap(), [0.0, 0.0, 10.0, 0.0], 1e-9), "{b:?}");
        assert_eq!(b.z_mm.map(|z| [z[0].round(), z[1].round()]), Some([-5.0, 5.0]));
        let b = bounds("G19\nG3 Y0 Z0 J5 K0\n");
        assert!(close(b.motion_mm.unwrap(), [0.0, 0.0, 0.0, 10.0], 1e-9), "{b:?}");
    }
}
