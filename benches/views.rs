//! The candidate views' sheet (release): what views.png costs, in `edgelit views` (seven
//! thumbnails, src/view/thumbnail.rs) and in `edgelit run` (six: the real plate stands for its
//! own view).
//!
//! For each mesh (the 20,000-face demo bust, and the scans igea and the 1.95 M-triangle Buddha
//! when they are there): the load and the mesh stages once (timed once), then, best of 3,
//! - the real plate (`make_pattern`, recall measured), as `run` makes it before its views;
//! - `views`: `candidate_views` and the sheet PNG;
//! - `run`'s views stage: `candidate_views_reusing` with the real plate, and the sheet PNG;
//! - the sheet PNG alone;
//! - `run`'s tail with and without the views stage: `run` draws views.png beside writing
//!   pattern.svg and preview.png (and planning the job, left out here, which makes the figure
//!   an upper bound), so what the sheet adds to `run` is the difference.
//!
//! Wall time and the process's CPU time (user + sys, from `getrusage`) of each part, as the box
//! is shared. The figures to meet (issue \[view\]): `views` on the Buddha at most 1.5 s, load
//! and mesh stages included, and `run` no more than 0.2 s slower than without its views.png.
//! The results go to target/bench-results/views.json ([`record`]).
//!
//! With `EDGELIT_BENCH_SHEETS=DIR` it also writes, for each mesh, `<mesh>-plates.png` (every
//! candidate drawn through the whole plate pipeline, `make_pattern`, as the sheet was drawn
//! before the thumbnails) and `<mesh>-thumbnails.png` (the sheet as `views` draws it), to look at
//! side by side.
//!
//! Measured 2026-12-17 15:38 on the 2-core build box under load (load average 6-8, other
//! builds running; best of 3 by wall time, so read the CPU figures), Buddha (19,972 faces,
//! 2,543 quads after the mesh stages): load 1.05 s and mesh stages 3.20 s wall / 1.95 s CPU;
//! views (7 thumbnails + sheet) 0.647 s wall / 0.390 s CPU (0.917 s CPU when each candidate
//! went through make_pattern); run's views stage 0.524 s wall / 0.336 s CPU (was 0.899), of
//! which the sheet PNG alone is 0.153 s CPU; run's tail +0.54 s wall beside pattern.svg and
//! preview.png under this load. The binary on a quieter box (load average 2.4): `edgelit views`
//! on the Buddha 1.20 s wall / 1.83 s CPU in all (load and mesh stages included; limit 1.5 s),
//! and in `edgelit run` the views stage took 0.231 s wall beside write_pattern 0.108 s and the
//! plan 0.044 s, so about +0.08 s on run (limit 0.2 s). Demo bust: views 0.334 s CPU, run's
//! stage 0.260 s CPU; igea: 0.303 s and 0.281 s CPU.
//!
//! Run: `cargo bench --bench views`.

#[path = "support/record.rs"]
mod record;
#[path = "../tests/support/scans.rs"]
mod scans;

use edgelit::mesh::load::{load_mesh, LoadOptions};
use edgelit::mesh::Mesh;
use edgelit::pipeline::{mesh_stages, MeshStageOptions};
use edgelit::view::candidates::{candidate_views, candidate_views_reusing, save_views_sheet, CandidateView};
use edgelit::view::{make_pattern, PatternOptions};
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

fn bench(record: &mut record::Record, name: &str, scan: Mesh, load_s: f64) {
    let (t, c) = (Instant::now(), cpu_seconds());
    let stages = mesh_stages(scan, &MeshStageOptions::default()).expect("mesh stages");
    let (stage_s, stage_cpu) = (t.elapsed().as_secs_f64(), cpu_seconds() - c);
    let options = PatternOptions { subject: Some(stages.frame.clone()), ..PatternOptions::default() };
    let dir = std::env::temp_dir().join(format!("edgelit-bench-views-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("scratch folder");
    let sheet = dir.join("views.png");
    let (plate_s, plate_cpu) = best_of(3, || {
        make_pattern(&stages.quads, &stages.triangles, &options).expect("pattern");
    });
    let (pattern, report) = make_pattern(&stages.quads, &stages.triangles, &options).expect("pattern");
    let (views_s, views_cpu) = best_of(3, || {
        let v = candidate_views(&stages.quads, &stages.triangles, &options).expect("views");
        save_views_sheet(&sheet, &v, options.plate_mm).expect("sheet");
    });
    let views_stage = || {
        let v = candidate_views_reusing(&stages.quads, &stages.triangles, &options, Some((&pattern, &report)))
            .expect("views");
        save_views_sheet(&sheet, &v, options.plate_mm).expect("sheet");
    };
    let (run_s, run_cpu) = best_of(3, views_stage);
    let views = candidate_views(&stages.quads, &stages.triangles, &options).expect("views");
    let (png_s, png_cpu) = best_of(3, || save_views_sheet(&sheet, &views, options.plate_mm).expect("sheet"));
    // run's tail: pattern.svg and preview.png, beside the views stage or alone.
    let write_pattern = || {
        edgelit::pattern::save_svg(&dir.join("pattern.svg"), &pattern, options.plate_mm).expect("svg");
        edgelit::preview::save_lamp_png(
            &dir.join("preview.png"),
            &pattern,
            options.plate_mm,
            report.tab_mm,
            &edgelit::preview::LampOptions::default(),
        )
        .expect("preview");
    };
    let (alone_s, _) = best_of(5, write_pattern);
    let (beside_s, _) = best_of(5, || {
        rayon::join(write_pattern, views_stage);
    });
    if let Some(out) = std::env::var_os("EDGELIT_BENCH_SHEETS").map(std::path::PathBuf::from) {
        std::fs::create_dir_all(&out).expect("sheets folder");
        save_views_sheet(&out.join(format!("{name}-thumbnails.png")), &views, options.plate_mm).expect("sheet");
        let plates: Vec<CandidateView> = views
            .iter()
            .map(|v| {
                let mut o = options.clone();
                o.view = edgelit::view::orient::parse_view(&v.name).expect("a view name");
                let (p, r) = make_pattern(&stages.quads, &stages.triangles, &o).expect("pattern");
                CandidateView { pattern: p, tab_mm: r.tab_mm, ..v.clone() }
            })
            .collect();
        save_views_sheet(&out.join(format!("{name}-plates.png")), &plates, options.plate_mm).expect("sheet");
    }
    let _ = std::fs::remove_dir_all(&dir);
    println!(
        "{name}: {} faces, {} quads; load {load_s:.3} s, mesh stages {stage_s:.3} s wall / {stage_cpu:.3} s CPU (once)\n  \
         real plate (make_pattern) {plate_s:.3} s wall / {plate_cpu:.3} s CPU\n  \
         views: {} thumbnails + sheet {views_s:.3} s wall / {views_cpu:.3} s CPU\n  \
         run's views stage (real plate reused) {run_s:.3} s wall / {run_cpu:.3} s CPU\n  \
         sheet PNG alone {png_s:.3} s wall / {png_cpu:.3} s CPU\n  \
         run's tail: pattern.svg + preview.png {alone_s:.3} s, beside the views stage {beside_s:.3} s (+{:.3} s)",
        stages.triangles.faces.len(),
        stages.quads.quads.len(),
        views.len(),
        beside_s - alone_s,
    );
    record.add(&format!("{name}/mesh stages seconds"), stage_s, "s");
    record.add(&format!("{name}/real plate seconds"), plate_s, "s");
    record.add(&format!("{name}/views candidates and sheet seconds"), views_s, "s");
    record.add(&format!("{name}/views candidates and sheet cpu seconds"), views_cpu, "s");
    if load_s > 0.0 {
        record.add_with_limit(
            &format!("{name}/views with load and mesh stages seconds"),
            load_s + stage_s + views_s,
            "s",
            1.5,
        );
    }
    record.add(&format!("{name}/run views stage seconds"), run_s, "s");
    record.add(&format!("{name}/run views stage cpu seconds"), run_cpu, "s");
    record.add(&format!("{name}/sheet png seconds"), png_s, "s");
    record.add_with_limit(&format!("{name}/run tail added by the views stage seconds"), beside_s - alone_s, "s", 0.2);
}

fn main() {
    edgelit::alloc::keep_freed_memory();
    let mut record = record::Record::new("views");
    let (demo, _) = edgelit::mesh::demo::demo_scan(&edgelit::mesh::demo::DemoOptions { triangles: 20_000, seed: 1 });
    bench(&mut record, "demo", demo, 0.0);
    for scan in ["igea-head-269k", "happy-buddha-rawscans-1949k"] {
        let Some(path) = scans::scans_dir().map(|d| d.join(format!("{scan}.stl"))).filter(|p| p.exists()) else {
            println!("no scans folder or no {scan}: its figures are skipped");
            continue;
        };
        let t = Instant::now();
        let loaded = load_mesh(&path, &LoadOptions::default()).expect("load");
        bench(&mut record, scan, loaded.mesh, t.elapsed().as_secs_f64());
    }
    record.finish();
}
