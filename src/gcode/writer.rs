//! The one place that produces G-code text for a job (GRBL 1.1, laser mode `$32=1`).
//!
//! Program shape:
//! ```text
//! ; edgelit laser job (GRBL 1.1 laser mode)      header comments: source, profile, material,
//! ; ...                                           bounds, estimate, operations
//! G21 G90                                         mm, absolute
//! M4 S0                                           dynamic power (or M3), laser at 0
//! G0 X.. Y..                                      travel (never burns in laser mode)
//! G1 X.. Y.. S150 F1800                           first burn of an operation sets S and F
//! G1 X.. Y..
//! M8                                              air assist when the operation asks
//! G91 / G0 Z-0.500 / G90                          Z step between passes, if configured
//! M5 S0                                           laser off
//! M9                                              air off (if it was on)
//! ```
//! Numbers: 3 fixed decimals for mm, S and F as integers when they are whole (else 3 decimals),
//! never an exponent, never `-0.000`. Every line is under 80 characters and has no comment after a
//! command. Lines carry no terminator here; [`super::Job::text`] joins them with `\n`.

use super::JobSettings;
use crate::plan::estimate::{Estimate, Motion};
use crate::plan::Plan;
use glam::{DVec2, DVec3};

/// Longest line written (GRBL's line buffer holds 79 characters after filtering; we stay under 80 raw).
pub const MAX_LINE: usize = 79;

/// The shortest burn segment written, mm. A real 8-bit controller parses a line in about a
/// millisecond; a run of 0.015 mm segments at engraving speed asks for one every 0.5 ms and starves
/// its planner (the head stutters and burns dots). Shorter segments are merged into their
/// neighbours, which moves the path by less than this.
pub const MIN_SEGMENT_MM: f64 = 0.05;

/// `points` rounded to the program's 0.001 mm with every segment shorter than `min_mm` merged into
/// its neighbours: an inner point closer than `min_mm` to the last kept one is dropped; when the
/// end point is that close, kept points before it are dropped instead, so the polyline still ends
/// where it ends. Every kept point is an input point, and every input point lies within `min_mm`
/// of the result. A polyline shorter than `min_mm` from end to end comes back as its first point
/// alone (nothing to burn).
pub fn merge_short_segments(points: &[DVec2], min_mm: f64) -> Vec<DVec2> {
    let rounded = |p: &DVec2| DVec2::new(round_mm(p.x), round_mm(p.y));
    let Some((last, inner)) = points.split_last() else { return Vec::new() };
    let mut out: Vec<DVec2> = Vec::with_capacity(points.len());
    // Distances between rounded points are what the machine sees; a hair below `min_mm` from the
    // rounding itself does not count.
    let long_enough = |a: DVec2, b: DVec2| a.distance(b) >= min_mm - 1e-9;
    for p in inner.iter().map(rounded) {
        match out.last() {
            None => out.push(p),
            Some(&q) if long_enough(q, p) => out.push(p),
            Some(_) => {}
        }
    }
    let end = rounded(last);
    let Some(&first) = out.first() else { return vec![end] };
    while out.len() >= 2 && !long_enough(*out.last().expect("non-empty"), end) {
        out.pop();
    }
    if long_enough(*out.last().expect("non-empty"), end) {
        out.push(end);
    } else {
        out = vec![first];
    }
    // A tiny loop whose middle points merged away comes back as A, B, A: the beam would burn
    // A–B twice. A stroke that starts or ends by retracing its neighbouring segment loses that
    // retrace (the retraced segment is still burned, once).
    while out.len() >= 3 && out[out.len() - 1] == out[out.len() - 3] {
        out.pop();
    }
    while out.len() >= 3 && out[0] == out[2] {
        out.remove(0);
    }
    out
}

/// A coordinate in mm with exactly 3 decimals; `-0.000` becomes `0.000`.
pub fn fmt_mm(v: f64) -> String {
    let r = round_mm(v);
    format!("{:.3}", if r == 0.0 { 0.0 } else { r })
}

/// `v` rounded to the 0.001 mm the program carries.
pub fn round_mm(v: f64) -> f64 {
    (v * 1000.0).round() / 1000.0
}

/// S or F: an integer when whole, else 3 decimals.
fn fmt_value(v: f64) -> String {
    if (v - v.round()).abs() < 1e-9 {
        format!("{:.0}", v.round())
    } else {
        format!("{v:.3}")
    }
}

/// The body of a program and what the estimate needs from it.
#[derive(Debug, Clone, Default)]
pub struct Body {
    /// Program lines from `G21 G90` to the end.
    pub lines: Vec<String>,
    /// The moves and sync points as the planner of the machine sees them.
    pub motions: Vec<Motion>,
    /// Laser-on runs written.
    pub strokes: usize,
    /// Laser-off XY travel, mm.
    pub travel_mm: f64,
}

/// S and F words of one operation, formatted once.
struct OpWords {
    s: String,
    f: String,
    feed: f64,
}

struct Emitter {
    body: Body,
    pos: DVec3,
    modal_s: Option<String>,
    modal_f: Option<String>,
}

impl Emitter {
    fn line(&mut self, l: String) {
        debug_assert!(l.len() <= MAX_LINE, "{l}");
        self.body.lines.push(l);
    }

    fn sync(&mut self, l: &str) {
        self.line(l.to_string());
        self.body.motions.push(Motion::Sync);
    }

    fn rapid_to(&mut self, p: DVec2) {
        let to = DVec3::new(round_mm(p.x), round_mm(p.y), self.pos.z);
        if to == self.pos {
            return;
        }
        self.line(format!("G0 X{} Y{}", fmt_mm(to.x), fmt_mm(to.y)));
        self.body.travel_mm += (to - self.pos).truncate().length();
        self.body.motions.push(Motion::Line { to, feed_mm_min: None });
        self.pos = to;
    }

    /// Burns a polyline starting where it starts (travelling there first); a laser-on run if any
    /// segment survives rounding and the merging of short segments ([`merge_short_segments`]).
    fn stroke(&mut self, points: &[DVec2], op: &OpWords) {
        let kept = merge_short_segments(points, MIN_SEGMENT_MM);
        if kept.len() < 2 {
            return;
        }
        self.rapid_to(kept[0]);
        let mut burned = false;
        for p in &kept[1..] {
            let to = DVec3::new(p.x, p.y, self.pos.z);
            if to == self.pos {
                continue;
            }
            let mut l = format!("G1 X{} Y{}", fmt_mm(to.x), fmt_mm(to.y));
            if self.modal_s.as_deref() != Some(&op.s) {
                l.push_str(&format!(" S{}", op.s));
                self.modal_s = Some(op.s.clone());
            }
            if self.modal_f.as_deref() != Some(&op.f) {
                l.push_str(&format!(" F{}", op.f));
                self.modal_f = Some(op.f.clone());
            }
            self.line(l);
            self.body.motions.push(Motion::Line { to, feed_mm_min: Some(op.feed) });
            self.pos = to;
            burned = true;
        }
        if burned {
            self.body.strokes += 1;
        }
    }

    /// Moves Z by `dz` mm relative to where it is (the focus the operator set stays the reference).
    fn z_relative(&mut self, dz: f64) {
        let dz = round_mm(dz);
        if dz == 0.0 {
            return;
        }
        self.line("G91".to_string());
        self.line(format!("G0 Z{}", fmt_mm(dz)));
        self.line("G90".to_string());
        let to = self.pos + DVec3::new(0.0, 0.0, dz);
        self.body.motions.push(Motion::Line { to, feed_mm_min: None });
        self.pos = to;
    }
}

fn op_words(op: &super::OperationSettings, s_max: f64) -> OpWords {
    let s = fmt_value(op.power_pct / 100.0 * s_max);
    let f = fmt_value(op.speed_mm_min);
    let feed = f.parse().expect("formatted feed parses");
    OpWords { s, f, feed }
}

/// A closed polyline's drawing points (back to the start).
fn drawn_points(p: &crate::pattern::Polyline) -> Vec<DVec2> {
    let mut pts = p.points.clone();
    if p.closed && pts.len() >= 3 {
        pts.push(pts[0]);
    }
    pts
}

/// Writes the program body for a plan: engrave strokes (all passes), then cut contours (each with
/// its passes in a row; open contours go back and forth), with power, feed, air and Z steps from
/// `settings`. `start` is where the head is when the program starts.
pub fn write_body(plan: &Plan, settings: &JobSettings, start: DVec3) -> Body {
    let layers = [
        Layer { op: &settings.engrave, strokes: &plan.engrave, passes: PassOrder::WholeLayer },
        Layer { op: &settings.cut, strokes: &plan.cut, passes: PassOrder::PerStroke },
    ];
    write_layers(&layers, settings, start)
}

/// How a layer's passes are ordered.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PassOrder {
    /// Every stroke once, then every stroke again (engraving: the lines cool between passes).
    WholeLayer,
    /// Each stroke's passes in a row (cutting: one contour is finished before the next starts;
    /// an open stroke goes back and forth).
    PerStroke,
}

/// Strokes burned with one operation's power, feed, passes, Z step and air assist.
#[derive(Debug, Clone, Copy)]
pub struct Layer<'a> {
    /// Power, feed, passes, Z step, air.
    pub op: &'a super::OperationSettings,
    /// The strokes, in burning order.
    pub strokes: &'a [crate::pattern::Polyline],
    /// How the passes are ordered.
    pub passes: PassOrder,
}

/// Writes a program body burning `layers` in order (empty layers are skipped), bracketed by
/// `G21 G90`, the power command with `S0`, and `M5 S0` plus air off at the end. Every S and F word
/// comes from the layer's operation, so one program can carry many power/speed settings (the
/// calibration grid does).
pub fn write_layers(layers: &[Layer<'_>], settings: &JobSettings, start: DVec3) -> Body {
    let mut e = Emitter {
        body: Body::default(),
        pos: DVec3::new(round_mm(start.x), round_mm(start.y), 0.0),
        modal_s: None,
        modal_f: None,
    };
    let air = settings.air_command.as_deref();
    let mut air_on = false;
    let set_air = |e: &mut Emitter, want: bool, air_on: &mut bool| {
        if let Some(cmd) = air {
            if want != *air_on {
                e.sync(if want { cmd } else { "M9" });
                *air_on = want;
            }
        }
    };
    e.line("G21 G90".to_string());
    e.sync(&format!("{} S0", settings.power_command));
    e.modal_s = Some("0".to_string());
    for layer in layers.iter().filter(|l| !l.strokes.is_empty()) {
        let op = layer.op;
        let words = op_words(op, settings.s_max);
        set_air(&mut e, op.air_assist, &mut air_on);
        match layer.passes {
            PassOrder::WholeLayer => {
                let mut lowered = 0.0;
                for pass in 0..op.passes {
                    if pass > 0 {
                        if let Some(dz) = op.z_step_mm {
                            e.z_relative(-dz);
                            lowered += dz;
                        }
                    }
                    for s in layer.strokes {
                        e.stroke(&drawn_points(s), &words);
                    }
                }
                e.z_relative(lowered);
            }
            PassOrder::PerStroke => {
                for c in layer.strokes {
                    let forward = drawn_points(c);
                    let backward: Vec<DVec2> = forward.iter().rev().copied().collect();
                    let mut lowered = 0.0;
                    for pass in 0..op.passes {
                        if pass > 0 {
                            if let Some(dz) = op.z_step_mm {
                                e.z_relative(-dz);
                                lowered += dz;
                            }
                        }
                        let pts = if !c.closed && pass % 2 == 1 { &backward } else { &forward };
                        e.stroke(pts, &words);
                    }
                    e.z_relative(lowered);
                }
            }
        }
    }
    e.sync("M5 S0");
    set_air(&mut e, false, &mut air_on);
    e.body
}

/// What the header comments say.
pub struct Header<'a> {
    /// The input the job came from (a file name).
    pub source: &'a str,
    /// Machine profile name.
    pub profile: &'a str,
    /// Material name.
    pub material: &'a str,
    /// `[xmin, ymin, xmax, ymax]` burned, mm.
    pub bounds: [f64; 4],
    /// The time estimate.
    pub estimate: Estimate,
    /// Laser-on runs.
    pub strokes: usize,
    /// Laser-off travel, mm.
    pub travel_mm: f64,
    /// The settings (operations).
    pub settings: &'a JobSettings,
}

/// Header comment lines (`; ...`), each printable ASCII and under 80 characters.
pub fn header_lines(h: &Header<'_>) -> Vec<String> {
    let [x0, y0, x1, y1] = h.bounds;
    let op = |name: &str, o: &super::OperationSettings| {
        format!(
            "; {name}: {}% S{} F{} passes {}{}{}",
            fmt_value(o.power_pct),
            fmt_value(o.power_pct / 100.0 * h.settings.s_max),
            fmt_value(o.speed_mm_min),
            o.passes,
            o.z_step_mm.map(|z| format!(" z-step {}", fmt_mm(z))).unwrap_or_default(),
            if o.air_assist { " air" } else { "" }
        )
    };
    let mut lines = vec![
        "; edgelit laser job (GRBL 1.1 laser mode $32=1)".to_string(),
        format!("; source: {}", h.source),
        format!("; profile: {}", h.profile),
        format!("; material: {}", h.material),
        format!("; bounds mm: X{}..{} Y{}..{}", fmt_mm(x0), fmt_mm(x1), fmt_mm(y0), fmt_mm(y1)),
        format!("; estimate: {:.1} s motion ({:.1} s at length/feed)", h.estimate.seconds, h.estimate.naive_seconds),
        format!("; strokes: {}, travel {:.1} mm", h.strokes, h.travel_mm),
        op("engrave", &h.settings.engrave),
        op("cut", &h.settings.cut),
    ];
    for l in &mut lines {
        *l = comment_safe(l);
    }
    lines
}

/// Printable ASCII without GRBL's realtime characters `!`, `~`, `?` (others become `_`: the job
/// grammar refuses them even in comments), at most [`MAX_LINE`] characters (the middle elided).
fn comment_safe(l: &str) -> String {
    let clean: String =
        l.chars().map(|c| if (' '..='}').contains(&c) && !matches!(c, '!' | '?') { c } else { '_' }).collect();
    if clean.len() <= MAX_LINE {
        return clean;
    }
    let keep = MAX_LINE - 3;
    let head = keep / 2;
    format!("{}...{}", &clean[..head], &clean[clean.len() - (keep - head)..])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_have_three_decimals_and_no_negative_zero_or_exponent() {
        assert_eq!(fmt_mm(1.0), "1.000");
        assert_eq!(fmt_mm(-0.0004), "0.000");
        assert_eq!(fmt_mm(1e-7), "0.000");
        assert_eq!(fmt_mm(123.4567), "123.457");
        assert_eq!(fmt_mm(-2.5), "-2.500");
        assert_eq!(fmt_value(150.0), "150");
        assert_eq!(fmt_value(0.15), "0.150");
    }

    fn dist_to_polyline(p: DVec2, line: &[DVec2]) -> f64 {
        line.windows(2)
            .map(|w| {
                let d = w[1] - w[0];
                let t = if d.length_squared() == 0.0 {
                    0.0
                } else {
                    ((p - w[0]).dot(d) / d.length_squared()).clamp(0.0, 1.0)
                };
                p.distance(w[0] + d * t)
            })
            .fold(if line.len() == 1 { p.distance(line[0]) } else { f64::INFINITY }, f64::min)
    }

    #[test]
    fn a_tiny_loop_that_merges_to_a_back_and_forth_burns_its_segment_once() {
        // A 0.22 mm sliver of a loop: its third point is 0.03 mm from the first, so it merges away
        // and the loop would come back as A, B, A.
        let a = DVec2::new(138.756, 66.766);
        let b = DVec2::new(138.946, 66.877);
        let c = DVec2::new(138.78, 66.785);
        assert_eq!(merge_short_segments(&[a, b, c, a], 0.05), vec![a, b]);
        // Retraces at either end of a longer stroke go; the rest stays.
        let d = DVec2::new(140.0, 68.0);
        assert_eq!(merge_short_segments(&[b, a, b, d], 0.05), vec![a, b, d]);
        assert_eq!(merge_short_segments(&[d, b, a, b], 0.05), vec![d, b, a]);
    }

    #[test]
    fn short_segments_merge_and_the_path_stays_within_the_minimum() {
        // A deterministic wobbly path: runs of 0.005-0.04 mm steps between longer ones.
        let mut state = 12345u64;
        let mut next = || {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        for case in 0..50 {
            let mut p = DVec2::new(50.0, 50.0);
            let mut pts = vec![p];
            let mut heading = 0.0f64;
            for _ in 0..400 {
                heading += (next() - 0.5) * 1.5;
                let step = if next() < 0.7 { 0.005 + next() * 0.035 } else { 0.05 + next() * 0.5 };
                p += DVec2::new(heading.cos(), heading.sin()) * step;
                pts.push(p);
            }
            if case % 2 == 1 {
                pts.push(pts[0]); // a closed contour
            }
            let kept = merge_short_segments(&pts, MIN_SEGMENT_MM);
            let rounded: Vec<DVec2> = pts.iter().map(|p| DVec2::new(round_mm(p.x), round_mm(p.y))).collect();
            assert_eq!(kept.first(), rounded.first());
            assert_eq!(kept.last(), rounded.last(), "ends where it ends");
            for w in kept.windows(2) {
                assert!(w[0].distance(w[1]) >= MIN_SEGMENT_MM - 1e-9, "segment {:?}", w);
            }
            // Both ways within the minimum: kept points are input points, and every input point
            // is within the minimum of the kept path.
            assert!(kept.iter().all(|k| rounded.contains(k)));
            let worst = rounded.iter().map(|&q| dist_to_polyline(q, &kept)).fold(0.0, f64::max);
            assert!(worst <= MIN_SEGMENT_MM + 1e-9, "case {case}: {worst}");
            let tiny = rounded.windows(2).filter(|w| w[0].distance(w[1]) < MIN_SEGMENT_MM).count();
            assert!(tiny > 100 && kept.len() < rounded.len() - tiny / 3, "case {case}: tiny segments merged");
        }
        // A stroke shorter than the minimum end to end is nothing to burn.
        let dot = [DVec2::new(1.0, 1.0), DVec2::new(1.01, 1.0), DVec2::new(1.02, 1.01)];
        assert_eq!(merge_short_segments(&dot, MIN_SEGMENT_MM).len(), 1);
        // Long segments are untouched.
        let l = [DVec2::new(0.0, 0.0), DVec2::new(1.0, 0.0), DVec2::new(1.0, 1.0)];
        assert_eq!(merge_short_segments(&l, MIN_SEGMENT_MM), l.to_vec());
    }

    #[test]
    fn long_header_values_are_elided_to_fit_a_grbl_line() {
        let l = comment_safe(&format!("; source: {}é.svg", "x".repeat(200)));
        assert_eq!(l.len(), MAX_LINE);
        assert!(l.starts_with("; source: ") && l.ends_with("_.svg") && l.contains("..."));
        assert_eq!(comment_safe("; source: what?!~.stl"), "; source: what___.stl");
    }
}
