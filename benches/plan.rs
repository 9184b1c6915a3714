//! Planner benchmark (release): planning time for ~20,000 segments, travel of nearest neighbour
//! alone vs the full planner, strokes vs the lower bound, and the time estimate vs length/feed.
//!
//! Patterns are generated: a UV-sphere quad grid seen from the front with its back half removed
//! (as hidden-line removal leaves it: open ends at the silhouette), the same sphere with hidden
//! lines kept, a torus grid seen from 50° above, and a sphere front with 15% of its edges dropped
//! (many odd nodes, as a noisy scan's quad mesh gives). All fit a 150 x 200 mm plate.
//!
//! Run: `cargo bench --bench plan`.

#[path = "support/record.rs"]
mod record;

use edgelit::gcode::{build_job, GcodeOptions, JobSettings};
use edgelit::pattern::{Pattern, Polyline};
use edgelit::plan::{plan, PlanOptions};
use glam::{DVec2, DVec3};
use std::time::Instant;

/// Sphere quad grid (`nu` around, `nv` pole to pole), rotated to be seen from a little above,
/// projected orthographically; `keep` decides per edge (by its two 3D ends) whether it is drawn.
fn sphere(nu: usize, nv: usize, keep: &dyn Fn(usize, DVec3, DVec3) -> bool) -> Pattern {
    let tilt = 20f64.to_radians();
    let node = |i: usize, j: usize| {
        let u = i as f64 / nu as f64 * std::f64::consts::TAU + 0.013;
        let v = j as f64 / nv as f64 * std::f64::consts::PI;
        let p = DVec3::new(v.sin() * u.cos(), v.cos(), v.sin() * u.sin());
        // Tilt about x so the poles are not edge-on.
        DVec3::new(p.x, p.y * tilt.cos() - p.z * tilt.sin(), p.y * tilt.sin() + p.z * tilt.cos())
    };
    let to_plate = |p: DVec3| DVec2::new(75.0 + 70.0 * p.x, 100.0 - 70.0 * p.y);
    let mut engrave = Vec::new();
    let mut k = 0;
    for i in 0..nu {
        for j in 0..=nv {
            // Ring edge (along u) except at the poles, where the ring is a point.
            if j > 0 && j < nv {
                let (a, b) = (node(i, j), node((i + 1) % nu, j));
                if keep(k, a, b) {
                    engrave.push(Polyline::open(vec![to_plate(a), to_plate(b)]));
                }
                k += 1;
            }
            if j < nv {
                let (a, b) = (node(i, j), node(i, j + 1));
                if keep(k, a, b) {
                    engrave.push(Polyline::open(vec![to_plate(a), to_plate(b)]));
                }
                k += 1;
            }
        }
    }
    Pattern { engrave, cut: vec![outline()] }
}

/// A cut outline around the plate content: a 72 mm circle as a 256-gon plus a base tab.
fn outline() -> Polyline {
    let mut pts: Vec<DVec2> = (0..256)
        .map(|k| {
            let a = k as f64 / 256.0 * std::f64::consts::TAU;
            DVec2::new(75.0 + 72.0 * a.cos(), 100.0 + 72.0 * a.sin())
        })
        .filter(|p| p.y < 170.0)
        .collect();
    pts.extend([DVec2::new(105.0, 170.0), DVec2::new(105.0, 185.0), DVec2::new(45.0, 185.0), DVec2::new(45.0, 170.0)]);
    Polyline::closed(pts)
}

fn torus(n: usize, m: usize) -> Pattern {
    let node = |i: usize, j: usize| {
        let u = (i as f64 + 0.37) / n as f64 * std::f64::consts::TAU;
        let v = (j as f64 + 0.21) / m as f64 * std::f64::consts::TAU;
        let (x, y, z) = ((45.0 + 20.0 * v.cos()) * u.cos(), (45.0 + 20.0 * v.cos()) * u.sin(), 20.0 * v.sin());
        let a = 50f64.to_radians();
        DVec2::new(75.0 + x, 100.0 + y * a.cos() - z * a.sin())
    };
    let mut engrave = Vec::new();
    for i in 0..n {
        for j in 0..m {
            engrave.push(Polyline::open(vec![node(i, j), node((i + 1) % n, j)]));
            engrave.push(Polyline::open(vec![node(i, j), node(i, (j + 1) % m)]));
        }
    }
    Pattern { engrave, cut: vec![outline()] }
}

/// A deterministic pseudo-random number in [0, 1) from an integer.
fn hash01(k: usize) -> f64 {
    let mut x = (k as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    x ^= x >> 31;
    x = x.wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x ^= x >> 29;
    (x >> 11) as f64 / (1u64 << 53) as f64
}

fn run(rec: &mut record::Record, name: &str, pattern: &Pattern) {
    let t = Instant::now();
    let nn = plan(pattern, &PlanOptions { budget_ms: 0, ..PlanOptions::default() });
    let nn_s = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let full = plan(pattern, &PlanOptions::default());
    let full_s = t.elapsed().as_secs_f64();
    let settings = JobSettings::default();
    let t = Instant::now();
    let job = build_job(
        pattern,
        &settings,
        &GcodeOptions { source: name.into(), plan: PlanOptions::default(), plate_height_mm: Some(200.0) },
    )
    .expect("job");
    let job_s = t.elapsed().as_secs_f64();
    let r = &full.report;
    println!(
        "{name}: {} segments, {} components, {} odd nodes -> {} strokes (lower bound {}){}",
        r.segments_in,
        r.strokes.components,
        r.strokes.odd_nodes,
        r.strokes.strokes,
        r.strokes.lower_bound,
        if r.strokes.strokes == r.strokes.lower_bound { "" } else { "  <-- MISSED THE BOUND" }
    );
    println!(
        "  graph: {} nodes, {} edges; dropped {} zero-length, {} duplicates; {} overlapping collinear groups merged",
        r.graph.nodes,
        r.graph.edges,
        r.graph.zero_length_dropped,
        r.graph.duplicates_dropped,
        r.graph.overlap_groups_merged
    );
    println!(
        "  engrave travel: nearest neighbour {:.1} mm, full planner {:.1} mm ({:.1}% less; {} moves, {} evaluations{})",
        nn.report.order.travel_mm,
        r.order.travel_mm,
        100.0 * (1.0 - r.order.travel_mm / nn.report.order.travel_mm.max(1e-9)),
        r.order.moves,
        r.order.evaluations,
        if r.order.clock_stopped { ", stopped by the clock" } else { "" }
    );
    println!(
        "  planning: {:.3} s nearest neighbour only, {:.3} s full; whole job (plan + write + estimate) {:.3} s, {} lines",
        nn_s, full_s, job_s, job.report.lines
    );
    rec.add(&format!("{name}/plan seconds"), full_s, "s");
    rec.add(&format!("{name}/job seconds"), job_s, "s");
    rec.add(
        &format!("{name}/strokes over lower bound"),
        r.strokes.strokes as f64 / r.strokes.lower_bound.max(1) as f64,
        "x",
    );
    rec.add(
        &format!("{name}/travel over nearest neighbour"),
        r.order.travel_mm / nn.report.order.travel_mm.max(1e-9),
        "x",
    );
    println!(
        "  estimate {:.1} s vs length/feed {:.1} s ({:+.1}%)",
        job.report.est_seconds,
        job.report.naive_seconds,
        100.0 * (job.report.est_seconds / job.report.naive_seconds - 1.0)
    );
}

fn main() {
    edgelit::alloc::keep_freed_memory();
    let mut rec = record::Record::new("plan");
    // ~20,000 segments on the front hemisphere (z > 0 at both ends): 200 x 100 grid.
    let front = sphere(200, 100, &|_, a, b| a.z > 0.0 && b.z > 0.0);
    run(&mut rec, "sphere-front 200x100", &front);
    let t = Instant::now();
    let svg = edgelit::pattern::to_svg_string(&front, [150.0, 200.0]);
    let write_s = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let back = edgelit::pattern::parse_svg(&svg).expect("own SVG reads back");
    let read_s = t.elapsed().as_secs_f64();
    assert_eq!(back.pattern.engrave.len(), front.engrave.len());
    println!("  pattern SVG ({} KiB): write {:.3} s, read {:.3} s", svg.len() / 1024, write_s, read_s);
    rec.add("sphere-front 200x100/svg write seconds", write_s, "s");
    rec.add("sphere-front 200x100/svg read seconds", read_s, "s");
    let all = sphere(100, 50, &|_, _, _| true);
    run(&mut rec, "sphere-all 100x50 (hidden kept)", &all);
    run(&mut rec, "torus 120x60", &torus(120, 60));
    let noisy = sphere(200, 100, &|k, a, b| a.z > 0.0 && b.z > 0.0 && hash01(k) > 0.15);
    run(&mut rec, "sphere-front 200x100, 15% edges dropped", &noisy);
    rec.finish();
}
