//! The motion planner and the simulated steppers: GRBL 1.1h's `planner.c` (block buffer,
//! per-axis limited acceleration and rate, junction deviation, backward/forward passes) and the
//! velocity profile the stepper module runs for the executing block, on an explicit clock.
//!
//! Model: the executing block keeps its current speed and position; whenever the plan changes
//! (a block is added, an override changes, a hold starts) its trapezoid is recomputed from there,
//! as `st_update_plan_block_parameters` does. Speeds are in mm/s, accelerations in mm/s².

use crate::gcode::Spindle;
use crate::settings::Settings;
use std::collections::VecDeque;

/// `BLOCK_BUFFER_SIZE` 16 leaves 15 usable blocks (reported in `$I` and `Bf:`).
pub const PLANNER_BLOCKS: usize = 15;
/// GRBL's `MINIMUM_FEED_RATE` (1 mm/min) in mm/s.
const MIN_SPEED: f64 = 1.0 / 60.0;

/// Feed, rapid and spindle overrides in percent.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Overrides {
    /// Feed override, 10..200.
    pub feed: u8,
    /// Rapid override: 25, 50 or 100.
    pub rapid: u8,
    /// Spindle (laser power) override, 10..200.
    pub spindle: u8,
}

impl Default for Overrides {
    fn default() -> Self {
        Overrides {
            feed: 100,
            rapid: 100,
            spindle: 100,
        }
    }
}

/// One queued linear motion.
#[derive(Clone, Debug, PartialEq)]
pub struct Block {
    /// Start of what is left of the block, machine mm.
    pub from: [f64; 3],
    /// Target, machine mm (on the step grid).
    pub to: [f64; 3],
    /// Length of what is left, mm.
    pub millimeters: f64,
    /// Unit direction.
    pub unit: [f64; 3],
    /// Largest acceleration that keeps every axis within `$12x`, mm/s².
    pub acceleration: f64,
    /// Largest rate that keeps every axis within `$11x`, mm/s.
    pub rapid_rate: f64,
    /// Programmed rate, mm/s (the rapid rate for G0).
    pub programmed_rate: f64,
    /// G0 / G28 / G30 motion.
    pub rapid: bool,
    /// `$J=` motion.
    pub jog: bool,
    /// Junction speed limit with the previous block, (mm/s)².
    pub max_junction_sqr: f64,
    /// Spindle state carried by the block.
    pub spindle: Spindle,
    /// Programmed S carried by the block (0: laser off).
    pub s: f64,
    /// Programmed feed for the record, mm/min.
    pub feed: f64,
    /// When the current piece of this block started moving, if it has.
    pub piece_t0: Option<f64>,
}

/// A stretch of one block that was executed: what the burn log records.
#[derive(Clone, Debug, PartialEq)]
pub struct Piece {
    /// Start, machine mm.
    pub from: [f64; 3],
    /// End, machine mm.
    pub to: [f64; 3],
    /// Start time, simulated seconds.
    pub t0: f64,
    /// End time, simulated seconds.
    pub t1: f64,
    /// The block's spindle state.
    pub spindle: Spindle,
    /// The block's programmed S.
    pub s: f64,
    /// The block's programmed feed, mm/min.
    pub feed: f64,
    /// G0-type motion.
    pub rapid: bool,
    /// Jog motion.
    pub jog: bool,
}

/// What [`Planner::advance`] reports.
#[derive(Clone, Debug, PartialEq)]
pub enum Event {
    /// A block finished; the planner may now be empty.
    BlockDone(Piece),
    /// A feed hold brought the machine to rest inside a block (the piece up to the stop).
    HoldStopped(Option<Piece>),
}

#[derive(Clone, Copy, Debug, PartialEq)]
struct Phase {
    dur: f64,
    v0: f64,
    acc: f64,
}

/// The velocity profile of the executing block from (t0, s0).
#[derive(Clone, Debug, PartialEq)]
struct Profile {
    t0: f64,
    s0: f64,
    phases: Vec<Phase>,
    /// False when a hold stops the machine before the block's end.
    ends_block: bool,
}

impl Profile {
    fn end_time(&self) -> f64 {
        self.t0 + self.phases.iter().map(|p| p.dur).sum::<f64>()
    }
    /// (distance into the block, speed) at time `t`.
    fn at(&self, t: f64) -> (f64, f64) {
        let mut s = self.s0;
        let mut tau = (t - self.t0).max(0.0);
        for p in &self.phases {
            if tau <= p.dur {
                return (s + p.v0 * tau + 0.5 * p.acc * tau * tau, p.v0 + p.acc * tau);
            }
            s += p.v0 * p.dur + 0.5 * p.acc * p.dur * p.dur;
            tau -= p.dur;
        }
        let v = self.phases.last().map_or(0.0, |p| p.v0 + p.acc * p.dur);
        (s, v)
    }
    fn exit_speed(&self) -> f64 {
        self.phases
            .last()
            .map_or(0.0, |p| (p.v0 + p.acc * p.dur).max(0.0))
    }
}

fn finite(x: f64) -> f64 {
    if x.is_finite() {
        x.max(0.0)
    } else {
        0.0
    }
}

/// Phases that cover `d` mm from speed `v0` to `ve` with cruise speed at most `vn` and
/// acceleration `a`: accelerate, cruise, decelerate; or decelerate-cruise-decelerate when `v0`
/// exceeds `vn` (an override just lowered it).
fn trapezoid(v0: f64, vn: f64, ve: f64, a: f64, d: f64) -> Vec<Phase> {
    let mut out = Vec::with_capacity(3);
    if d <= 0.0 {
        return out;
    }
    let mut push = |dur: f64, v0: f64, acc: f64| {
        let dur = finite(dur);
        if dur > 0.0 {
            out.push(Phase { dur, v0, acc });
        }
    };
    let peak = ((2.0 * a * d + v0 * v0 + ve * ve) / 2.0).sqrt().min(vn);
    if v0 <= peak {
        let d1 = (peak * peak - v0 * v0) / (2.0 * a);
        let d3 = (peak * peak - ve * ve) / (2.0 * a);
        let d2 = (d - d1 - d3).max(0.0);
        push((peak - v0) / a, v0, a);
        push(d2 / peak, peak, 0.0);
        push((peak - ve) / a, peak, -a);
    } else {
        let to_vn = (v0 * v0 - vn * vn) / (2.0 * a);
        let vn_to_ve = (vn * vn - ve * ve) / (2.0 * a);
        if vn >= ve && to_vn + vn_to_ve <= d {
            push((v0 - vn) / a, v0, -a);
            push((d - to_vn - vn_to_ve) / vn, vn, 0.0);
            push((vn - ve) / a, vn, -a);
        } else {
            let v_end = (v0 * v0 - 2.0 * a * d).max(0.0).sqrt();
            push((v0 - v_end) / a, v0, -a);
        }
    }
    out
}

/// How the steppers are being driven.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Mode {
    /// At rest (idle, or a completed hold with blocks waiting).
    Stopped,
    /// Executing the plan.
    Running,
    /// Decelerating to a stop (feed hold, door, jog cancel, soft limit).
    Holding,
}

/// The block buffer plus the executing block's profile.
#[derive(Clone, Debug)]
pub struct Planner {
    blocks: VecDeque<Block>,
    profile: Option<Profile>,
    /// Speed at which blocks[0] begins when it has no profile yet (the previous block's exit).
    carry_speed: f64,
    mode: Mode,
    position: [f64; 3],
    position_steps: [i64; 3],
    prev_unit: [f64; 3],
}

impl Default for Planner {
    fn default() -> Self {
        Planner {
            blocks: VecDeque::new(),
            profile: None,
            carry_speed: 0.0,
            mode: Mode::Stopped,
            position: [0.0; 3],
            position_steps: [0; 3],
            prev_unit: [0.0; 3],
        }
    }
}

fn limit_by_axis(max: [f64; 3], unit: [f64; 3]) -> f64 {
    let mut limit = f64::INFINITY;
    for a in 0..3 {
        if unit[a] != 0.0 {
            limit = limit.min((max[a] / unit[a]).abs());
        }
    }
    limit
}

fn nominal_speed(b: &Block, ov: Overrides) -> f64 {
    let mut v = b.programmed_rate;
    if b.rapid {
        v *= ov.rapid as f64 / 100.0;
    } else {
        if !b.jog {
            v *= ov.feed as f64 / 100.0;
        }
        v = v.min(b.rapid_rate);
    }
    v.max(MIN_SPEED)
}

impl Planner {
    /// Blocks in the buffer, the executing one included.
    pub fn len(&self) -> usize {
        self.blocks.len()
    }
    /// No blocks.
    pub fn is_empty(&self) -> bool {
        self.blocks.is_empty()
    }
    /// No room for another block.
    pub fn is_full(&self) -> bool {
        self.blocks.len() >= PLANNER_BLOCKS
    }
    /// True while the machine moves (running or decelerating).
    pub fn is_moving(&self) -> bool {
        self.mode != Mode::Stopped
    }
    /// True while decelerating for a hold.
    pub fn is_holding(&self) -> bool {
        self.mode == Mode::Holding
    }
    /// The queued blocks, executing one first.
    pub fn blocks(&self) -> impl Iterator<Item = &Block> {
        self.blocks.iter()
    }

    /// Machine position and speed (mm, mm/s) at time `t` (t at or after the last event).
    pub fn state_at(&self, t: f64) -> ([f64; 3], f64) {
        match (&self.profile, self.blocks.front()) {
            (Some(p), Some(b)) => {
                let (s, v) = p.at(t);
                (along(b, s), v)
            }
            _ => (self.position, 0.0),
        }
    }

    /// The end of the current profile: the next time something happens.
    pub fn next_event(&self) -> Option<f64> {
        self.profile.as_ref().map(|p| p.end_time())
    }

    /// Sets the machine position (homing, reset), and the planner's step position with it.
    pub fn set_position(&mut self, pos: [f64; 3], settings: &Settings) {
        self.position = pos;
        for (a, steps) in self.position_steps.iter_mut().enumerate() {
            *steps = (pos[a] * settings.steps_per_mm(a)).round() as i64;
        }
    }

    /// `plan_buffer_line`: adds a block towards `target` (machine mm). Returns false for an
    /// empty block (no step on any axis). The caller replans afterwards.
    #[allow(clippy::too_many_arguments)]
    pub fn buffer_line(
        &mut self,
        target: [f64; 3],
        rapid: bool,
        feed: f64,
        inverse_time: bool,
        jog: bool,
        spindle: Spindle,
        s: f64,
        settings: &Settings,
    ) -> bool {
        let mut steps = [0i64; 3];
        let mut delta = [0.0; 3];
        let mut any = false;
        for a in 0..3 {
            let spm = settings.steps_per_mm(a);
            let t = target[a] * spm;
            steps[a] = if t.is_finite() {
                t.round().clamp(-1e15, 1e15) as i64
            } else {
                self.position_steps[a]
            };
            let ds = steps[a] - self.position_steps[a];
            any |= ds != 0;
            delta[a] = ds as f64 / spm;
        }
        if !any {
            return false;
        }
        let mm = (delta[0] * delta[0] + delta[1] * delta[1] + delta[2] * delta[2]).sqrt();
        let unit = [delta[0] / mm, delta[1] / mm, delta[2] / mm];
        let accel = limit_by_axis(
            [
                settings.acceleration(0),
                settings.acceleration(1),
                settings.acceleration(2),
            ],
            unit,
        );
        let rapid_rate = limit_by_axis(
            [
                settings.max_rate(0),
                settings.max_rate(1),
                settings.max_rate(2),
            ],
            unit,
        ) / 60.0;
        let programmed_rate = if rapid {
            rapid_rate
        } else if inverse_time {
            feed * mm / 60.0
        } else {
            feed / 60.0
        };
        let max_junction_sqr = if self.blocks.is_empty() {
            0.0
        } else {
            let mut cos = 0.0;
            let mut junction = [0.0; 3];
            for a in 0..3 {
                cos -= self.prev_unit[a] * unit[a];
                junction[a] = unit[a] - self.prev_unit[a];
            }
            if cos > 0.999999 {
                0.0
            } else if cos < -0.999999 {
                f64::INFINITY
            } else {
                let n = (junction[0].powi(2) + junction[1].powi(2) + junction[2].powi(2)).sqrt();
                let ju = [junction[0] / n, junction[1] / n, junction[2] / n];
                let ja = limit_by_axis(
                    [
                        settings.acceleration(0),
                        settings.acceleration(1),
                        settings.acceleration(2),
                    ],
                    ju,
                );
                let sin_half = (0.5 * (1.0 - cos)).sqrt();
                (ja * settings.junction_deviation() * sin_half / (1.0 - sin_half)).max(0.0)
            }
        };
        let spm = |a: usize| settings.steps_per_mm(a);
        let from = self
            .blocks
            .back()
            .map(|b| b.to)
            .unwrap_or(self.position_mm(settings));
        let to = [
            steps[0] as f64 / spm(0),
            steps[1] as f64 / spm(1),
            steps[2] as f64 / spm(2),
        ];
        self.blocks.push_back(Block {
            from,
            to,
            millimeters: mm,
            unit,
            acceleration: accel,
            rapid_rate,
            programmed_rate: finite(programmed_rate),
            rapid,
            jog,
            max_junction_sqr,
            spindle,
            s,
            feed: if rapid {
                rapid_rate * 60.0
            } else {
                programmed_rate * 60.0
            },
            piece_t0: None,
        });
        self.position_steps = steps;
        self.prev_unit = unit;
        true
    }

    fn position_mm(&self, settings: &Settings) -> [f64; 3] {
        let mut p = [0.0; 3];
        for (a, v) in p.iter_mut().enumerate() {
            *v = self.position_steps[a] as f64 / settings.steps_per_mm(a);
        }
        // The exact resting position when it is on the step grid already.
        if (0..3).all(|a| (p[a] - self.position[a]).abs() < 1e-9) {
            self.position
        } else {
            p
        }
    }

    /// Starts (or resumes) executing the queued blocks at `now`.
    pub fn start(&mut self, now: f64, ov: Overrides) {
        if self.blocks.is_empty() {
            return;
        }
        if self.mode == Mode::Stopped {
            self.mode = Mode::Running;
            self.carry_speed = 0.0;
            self.profile = None;
        }
        self.replan(now, ov);
    }

    /// Starts decelerating to a stop at `now` (feed hold and everything built on it).
    pub fn hold(&mut self, now: f64, ov: Overrides) {
        if self.mode == Mode::Running {
            self.mode = Mode::Holding;
            self.replan(now, ov);
        }
    }

    /// Stops at once (reset, hard limit): the machine stays where it is at `now` and the
    /// buffer is flushed. Returns the piece executed so far of the executing block.
    pub fn abort(&mut self, now: f64, settings: &Settings) -> Option<Piece> {
        let (pos, _) = self.state_at(now);
        let piece = self.cut_piece(now);
        self.blocks.clear();
        self.profile = None;
        self.mode = Mode::Stopped;
        self.set_position(pos, settings);
        piece
    }

    /// Drops every queued block while at rest (jog cancel after its stop).
    pub fn flush(&mut self, settings: &Settings) {
        let (pos, _) = self.state_at(f64::INFINITY);
        self.blocks.clear();
        self.profile = None;
        self.mode = Mode::Stopped;
        self.set_position(pos, settings);
    }

    /// The piece of the executing block moved so far, and the block's start moved to `now`.
    fn cut_piece(&mut self, now: f64) -> Option<Piece> {
        let (s, _) = self.profile.as_ref()?.at(now);
        let b = self.blocks.front_mut()?;
        let t0 = b.piece_t0.take()?;
        let to = along(b, s);
        let piece = Piece {
            from: b.from,
            to,
            t0,
            t1: now,
            spindle: b.spindle,
            s: b.s,
            feed: b.feed,
            rapid: b.rapid,
            jog: b.jog,
        };
        b.from = to;
        b.millimeters = (b.millimeters - s).max(0.0);
        Some(piece)
    }

    /// Recomputes the plan from the executing block's current speed and position at `now`.
    pub fn replan(&mut self, now: f64, ov: Overrides) {
        if self.mode == Mode::Stopped || self.blocks.is_empty() {
            return;
        }
        let (s_now, v_now) = match &self.profile {
            Some(p) => p.at(now),
            None => (0.0, self.carry_speed),
        };
        let n = self.blocks.len();
        let first = &mut self.blocks[0];
        if first.piece_t0.is_none() {
            first.piece_t0 = Some(now);
        }
        let d0 = (self.blocks[0].millimeters - s_now).max(0.0);
        if self.mode == Mode::Holding {
            let a = self.blocks[0].acceleration;
            let stop = v_now * v_now / (2.0 * a);
            let (phases, ends_block) = if stop <= d0 {
                (trapezoid(v_now, v_now, 0.0, a, stop), false)
            } else {
                (trapezoid(v_now, v_now, 0.0, a, d0), true)
            };
            self.profile = Some(Profile {
                t0: now,
                s0: s_now,
                phases,
                ends_block,
            });
            return;
        }
        let nominal: Vec<f64> = self.blocks.iter().map(|b| nominal_speed(b, ov)).collect();
        let dist = |i: usize, b: &Block| if i == 0 { d0 } else { b.millimeters };
        // Backward pass: every block must be able to stop by the end of the chain.
        let mut entry = vec![0.0f64; n];
        let mut next_entry = 0.0;
        for i in (1..n).rev() {
            let b = &self.blocks[i];
            let max_entry = b
                .max_junction_sqr
                .min(nominal[i].min(nominal[i - 1]).powi(2));
            entry[i] = max_entry.min(next_entry + 2.0 * b.acceleration * dist(i, b));
            next_entry = entry[i];
        }
        // Forward pass from the executing block's actual speed.
        let mut current = v_now * v_now;
        for i in 0..n.saturating_sub(1) {
            let b = &self.blocks[i];
            let reach = current + 2.0 * b.acceleration * dist(i, b);
            entry[i + 1] = entry[i + 1].min(reach);
            current = entry[i + 1];
        }
        let exit = if n > 1 { entry[1].sqrt() } else { 0.0 };
        let b = &self.blocks[0];
        self.profile = Some(Profile {
            t0: now,
            s0: s_now,
            phases: trapezoid(v_now, nominal[0], exit, b.acceleration, d0),
            ends_block: true,
        });
    }

    /// Runs the steppers up to `t`, stopping at the first event at or before `t`.
    pub fn advance(&mut self, t: f64, ov: Overrides) -> Option<Event> {
        let end = self.profile.as_ref()?.end_time();
        if end > t {
            return None;
        }
        let profile = self.profile.take()?;
        let exit = profile.exit_speed();
        let b = self.blocks.front_mut()?;
        if !profile.ends_block {
            // Hold complete inside the block.
            self.profile = Some(profile);
            let piece = self.cut_piece(end);
            self.profile = None;
            self.mode = Mode::Stopped;
            self.position = self.blocks.front().map_or(self.position, |b| b.from);
            return Some(Event::HoldStopped(piece));
        }
        let piece = Piece {
            from: b.from,
            to: b.to,
            t0: b.piece_t0.unwrap_or(profile.t0),
            t1: end,
            spindle: b.spindle,
            s: b.s,
            feed: b.feed,
            rapid: b.rapid,
            jog: b.jog,
        };
        self.position = b.to;
        self.blocks.pop_front();
        self.carry_speed = exit;
        if self.blocks.is_empty() {
            self.mode = Mode::Stopped;
            self.carry_speed = 0.0;
        } else if self.mode == Mode::Holding && exit <= 1e-9 {
            self.mode = Mode::Stopped;
            self.carry_speed = 0.0;
            return Some(Event::BlockDone(piece));
        } else {
            self.replan(end, ov);
        }
        Some(Event::BlockDone(piece))
    }
}

fn along(b: &Block, s: f64) -> [f64; 3] {
    if s >= b.millimeters {
        return b.to;
    }
    [
        b.from[0] + b.unit[0] * s,
        b.from[1] + b.unit[1] * s,
        b.from[2] + b.unit[2] * s,
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run_all(p: &mut Planner) -> Vec<Piece> {
        let mut out = Vec::new();
        let ov = Overrides::default();
        while let Some(t) = p.next_event() {
            if let Some(Event::BlockDone(piece)) = p.advance(t, ov) {
                out.push(piece);
            }
        }
        out
    }

    #[test]
    fn single_move_is_the_analytic_trapezoid() {
        let s = Settings::k40();
        let mut p = Planner::default();
        // 100 mm in X at 6000 mm/min = 100 mm/s with 3000 mm/s²: ramps of 1/30 s over 5/3 mm.
        assert!(p.buffer_line(
            [100.0, 0.0, 0.0],
            false,
            6000.0,
            false,
            false,
            Spindle::Off,
            0.0,
            &s
        ));
        p.start(0.0, Overrides::default());
        let pieces = run_all(&mut p);
        let expected = 2.0 * (100.0 / 3000.0) + (100.0 - 2.0 * 100.0f64.powi(2) / 6000.0) / 100.0;
        assert!(
            (pieces[0].t1 - expected).abs() < 1e-9,
            "{} vs {expected}",
            pieces[0].t1
        );
    }

    #[test]
    fn short_move_is_a_triangle() {
        let s = Settings::k40();
        let mut p = Planner::default();
        p.buffer_line(
            [1.0, 0.0, 0.0],
            false,
            6000.0,
            false,
            false,
            Spindle::Off,
            0.0,
            &s,
        );
        p.start(0.0, Overrides::default());
        let pieces = run_all(&mut p);
        // Peak sqrt(a d) = sqrt(3000) mm/s; time 2 sqrt(d/a).
        let expected = 2.0 * (1.0f64 / 3000.0).sqrt();
        assert!((pieces[0].t1 - expected).abs() < 1e-9);
    }

    #[test]
    fn collinear_blocks_do_not_stop_between() {
        let s = Settings::k40();
        let mut p = Planner::default();
        for x in 1..=10 {
            p.buffer_line(
                [10.0 * x as f64, 0.0, 0.0],
                false,
                6000.0,
                false,
                false,
                Spindle::Off,
                0.0,
                &s,
            );
        }
        p.start(0.0, Overrides::default());
        let pieces = run_all(&mut p);
        let expected = 2.0 * (100.0 / 3000.0) + (100.0 - 2.0 * 100.0f64.powi(2) / 6000.0) / 100.0;
        let t = pieces.last().unwrap().t1;
        assert!((t - expected).abs() < 1e-9, "{t} vs {expected}");
    }

    #[test]
    fn right_angle_junction_speed_follows_junction_deviation() {
        let s = Settings::k40();
        let mut p = Planner::default();
        p.buffer_line(
            [50.0, 0.0, 0.0],
            false,
            6000.0,
            false,
            false,
            Spindle::Off,
            0.0,
            &s,
        );
        p.buffer_line(
            [50.0, 50.0, 0.0],
            false,
            6000.0,
            false,
            false,
            Spindle::Off,
            0.0,
            &s,
        );
        // 90°: cos = 0, sin(θ/2) = sqrt(0.5); junction unit (-1,1)/√2 → a = 3000√2.
        let sin_half = 0.5f64.sqrt();
        let ja = 3000.0 * 2.0f64.sqrt();
        let vj2 = ja * 0.01 * sin_half / (1.0 - sin_half);
        assert!((p.blocks[1].max_junction_sqr - vj2).abs() < 1e-9);
        p.start(0.0, Overrides::default());
        let pieces = run_all(&mut p);
        let (a, vn, vj) = (3000.0f64, 100.0f64, vj2.sqrt());
        let leg = |v0: f64, v1: f64| {
            let d_acc = (vn * vn - v0 * v0) / (2.0 * a);
            let d_dec = (vn * vn - v1 * v1) / (2.0 * a);
            (vn - v0) / a + (vn - v1) / a + (50.0 - d_acc - d_dec) / vn
        };
        let expected = leg(0.0, vj) + leg(vj, 0.0);
        assert!(
            (pieces[1].t1 - expected).abs() < 1e-9,
            "{} vs {expected}",
            pieces[1].t1
        );
    }

    #[test]
    fn hold_stops_inside_a_block_and_resumes() {
        let s = Settings::k40();
        let ov = Overrides::default();
        let mut p = Planner::default();
        p.buffer_line(
            [100.0, 0.0, 0.0],
            false,
            6000.0,
            false,
            false,
            Spindle::Off,
            0.0,
            &s,
        );
        p.start(0.0, ov);
        p.hold(0.5, ov);
        let t = p.next_event().unwrap();
        // From 100 mm/s at 3000 mm/s²: 1/30 s.
        assert!((t - (0.5 + 1.0 / 30.0)).abs() < 1e-9);
        let Some(Event::HoldStopped(Some(piece))) = p.advance(t, ov) else {
            panic!()
        };
        assert!(!p.is_moving());
        assert_eq!(p.len(), 1);
        // At 0.5 s: 5/3 mm of ramp plus (0.5 - 1/30) s at 100 mm/s = 48.33 mm; stopping takes 5/3 mm.
        let stop_x = piece.to[0];
        assert!((stop_x - 50.0).abs() < 1e-9, "{stop_x}");
        p.start(1.0, ov);
        let pieces = run_all(&mut p);
        assert_eq!(pieces[0].from[0], stop_x);
        assert_eq!(pieces[0].to[0], 100.0);
    }
}
