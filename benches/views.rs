//! The candidate views' sheet (release): what views.png costs after the mesh stages, in `edgelit
//! views` (seven sheet plates) and in `edgelit run` (six: the real plate stands for its own view).
//!
//! For each mesh (the 20,000-face demo bust, and the 1.95 M-triangle Buddha when the scans are
//! there): the mesh stages once (not timed below), then, best of 3,
//! - the real plate (`make_pattern`, recall measured), as `run` makes it before its views;
//! - `views`: `candidate_views` (seven sheet plates, no recall figures) and the sheet PNG;
//! - `run`'s views stage: `candidate_views_reusing` with the real plate, and the sheet PNG;
//! - the sheet PNG alone.
//!
//! Wall time and the process's CPU time (user + sys, from `getrusage`) of each part, as the box
//! is shared: on two idle cores CPU / 2 is about the wall time of the parallel parts. The
//! figures to meet (issue \[view\]): `views` on the Buddha at most 1.5 s with its ~1.2 s of mesh
//! stages (so about 0.3 s for the candidates and sheet), and `run` no more than 0.2 s slower
//! than without its views.png (its views stage runs beside the SVG / preview writing and the
//! planner, about 0.24 s of work, so its own time beyond that is what `run` pays).
//!
//! Measured 2026-12-17 12:40 on the 2-core build box under load (load average 10-14, six other
//! builds), best of 3 by wall time, so the CPU figures are the ones to read:
//! - demo bust: real plate 0.121 s CPU; views (7 candidates + sheet) 0.696 s CPU; run's views
//!   stage 0.490 s CPU; the sheet PNG alone 0.105 s CPU;
//! - Buddha (mesh stages 1.60 s CPU): real plate 0.144 s CPU; views 0.917 s CPU; run's views
//!   stage 0.899 s CPU; the sheet PNG alone 0.227 s CPU. So a sheet plate costs about 0.1 s CPU
//!   (its silhouette union and outline, its contours and the clip, at any depth pixel), and on
//!   two idle cores the candidates and sheet take about 0.45 s: over the 0.3 s the 1.5 s figure
//!   leaves, and `run` pays about 0.3-0.45 s for its views.png beside the planner (limit 0.2 s).
//!
//! Run: `cargo bench --bench views`.

#[path = "../tests/support/scans.rs"]
mod scans;

use edgelit::mesh::load::{load_mesh, LoadOptions};
use edgelit::mesh::Mesh;
use edgelit::view::candidates::{candidate_views, candidate_views_reusing, save_views_sheet};
use edgelit::view::{make_pattern, mesh_stages, MeshStageOptions, PatternOptions};
use std::time::Instant;

/// CPU seconds (user + sys) of this process so far.
fn cpu_seconds() -> f64 {
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: getrusage writes into the struct we own.
    unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut usage) };
    let t = |v: libc::timeval| v.tv_sec as f64 + v.tv_usec as f64 * 1e-6;
    t(usage.ru_utime) + t(usage.ru_stime)
}

/// The best `(wall, cpu)` seconds of `runs` calls of `f` (the run with the best wall time).
fn best_of(runs: usize, mut f: impl FnMut()) -> (f64, f64) {
    (0..runs)
        .map(|_| {
            let (t, c) = (Instant::now(), cpu_seconds());
            f();
            (t.elapsed().as_secs_f64(), cpu_seconds() - c)
        })
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .expect("at least one run")
}

fn bench(name: &str, scan: Mesh) {
    let (t, c) = (Instant::now(), cpu_seconds());
    let stages = mesh_stages(scan, &MeshStageOptions::default()).expect("mesh stages");
    let (stage_s, stage_cpu) = (t.elapsed().as_secs_f64(), cpu_seconds() - c);
    let options = PatternOptions { subject: Some(stages.frame.clone()), ..PatternOptions::default() };
    let sheet = std::env::temp_dir().join(format!("edgelit-bench-views-{}.png", std::process::id()));
    let (plate_s, plate_cpu) = best_of(3, || {
        make_pattern(&stages.quads, &stages.triangles, &options).expect("pattern");
    });
    let (pattern, report) = make_pattern(&stages.quads, &stages.triangles, &options).expect("pattern");
    let (views_s, views_cpu) = best_of(3, || {
        let v = candidate_views(&stages.quads, &stages.triangles, &options).expect("views");
        save_views_sheet(&sheet, &v, options.plate_mm).expect("sheet");
    });
    let (run_s, run_cpu) = best_of(3, || {
        let v = candidate_views_reusing(&stages.quads, &stages.triangles, &options, Some((&pattern, &report)))
            .expect("views");
        save_views_sheet(&sheet, &v, options.plate_mm).expect("sheet");
    });
    let views = candidate_views(&stages.quads, &stages.triangles, &options).expect("views");
    let (png_s, png_cpu) = best_of(3, || save_views_sheet(&sheet, &views, options.plate_mm).expect("sheet"));
    let _ = std::fs::remove_file(&sheet);
    println!(
        "{name}: {} faces, {} quads; mesh stages {stage_s:.3} s wall / {stage_cpu:.3} s CPU (once)\n  \
         real plate (make_pattern) {plate_s:.3} s wall / {plate_cpu:.3} s CPU\n  \
         views: {} candidates + sheet {views_s:.3} s wall / {views_cpu:.3} s CPU\n  \
         run's views stage (real plate reused) {run_s:.3} s wall / {run_cpu:.3} s CPU\n  \
         sheet PNG alone {png_s:.3} s wall / {png_cpu:.3} s CPU",
        stages.triangles.faces.len(),
        stages.quads.quads.len(),
        views.len(),
    );
}

fn main() {
    edgelit::alloc::keep_freed_memory();
    let (demo, _) = edgelit::mesh::demo::demo_scan(&edgelit::mesh::demo::DemoOptions { triangles: 20_000, seed: 1 });
    bench("demo bust (generated)", demo);
    let Some(path) = scans::scans_dir().map(|d| d.join("happy-buddha-rawscans-1949k.stl")).filter(|p| p.exists())
    else {
        println!("no scans folder or no Buddha: the real-scan figures are skipped");
        return;
    };
    let loaded = load_mesh(&path, &LoadOptions::default()).expect("load");
    bench("happy-buddha-rawscans-1949k", loaded.mesh);
}
