//! The subject's frame and the candidate views (release): what finding the front and up and
//! drawing views.png cost.
//!
//! - `find_frame` on the 20,000-face demo bust (the limit: 0.15 s), and on each real scan
//!   simplified as `run` does (about 20,000 faces);
//! - `edgelit views` on the 1.95 M-triangle Buddha in its parts: load, the mesh stages (fuse,
//!   repair, simplify, frame, quad), the candidate views and the sheet (limit: 1.5 s for the
//!   views' own part);
//! - `edgelit run` on the Buddha (`pipeline::prepare`, every file written): the total, and the
//!   two parts the frame added to it, the frame stage and the views stage (views.png). The views
//!   stage runs beside the pattern's writing and the planner (`rayon::join`), so frame + views is
//!   an upper bound of what `run` got slower by (limit: 0.2 s).
//!
//! Measured 2026-12-17 on the 2-core build box (load average about 7, other builds running):
//! find_frame 0.136 s on the demo, 0.12-0.18 s on the simplified scans (over 0.15 s on four);
//! Buddha `views` load 1.79 s + mesh stages 4.10 s + candidate views and sheet 3.31 s (the
//! 1.5 s limit is not met); `run` 8.22 s without the load, frame 0.15 s + views.png 3.44 s, so up
//! to 3.6 s more than before the frame (the 0.2 s limit is not met: the seven sheet plates).
//!
//! After the up was made the subject's own (face line, supports, no snap to a file axis), measured
//! 2026-12-17 through the same best-of-5 on the scans simplified by `run` (load average about 14,
//! seven builds on the two cores): find_frame 0.34 s on the demo, 0.33-0.40 s on the six scans
//! (0.15 s not met under that load; the new up cues add two 12-step region fits and a 360-direction
//! support scan, small next to the mirror-plane search; not re-measured on a quiet box).
//!
//! After a support was made to win over the narrower-end rule (the fused Buddha on its pedestal)
//! and the flat-base and support direction scans were made parallel, measured 2026-12-17 15:00
//! (release, load average 4-8 from other builds on the two cores), best of 5: find_frame 0.133 s
//! on the demo, 0.123 (Igea), 0.109 (Nefertiti), 0.147 (armadillo), 0.107 (face range map),
//! 0.131 (bunny) and 0.114 s (Buddha) on the ~20,000-face meshes `run` builds: under the 0.15 s
//! limit on all seven. The Buddha's `views`: load 1.08 s, mesh stages 3.02 s (frame 0.15 s),
//! candidate views and sheet 1.49 s (the 1.5 s limit for the whole command is not met); `run`
//! 5.23 s without the load, frame 0.12 s and views.png 1.89 s beside the planner, so up to 2.0 s
//! more than without them (the 0.2 s limit is not met: the sheet's plates).
//!
//! Best of 5 (frame) or 3 (scans) runs. Real scans are skipped with a message when the folder is
//! absent. Run: `cargo bench --bench frame [-- FILTER]`. The figures are recorded through
//! `benches/support/record.rs` (target/bench-results/frame.json, compared with
//! benches/baselines/frame.json).

#[path = "support/record.rs"]
mod record;
#[path = "../tests/support/scans.rs"]
mod scans;

use edgelit::gcode::JobSettings;
use edgelit::mesh::demo::{demo_scan, DemoOptions};
use edgelit::mesh::frame::{find_frame, FrameOptions};
use edgelit::mesh::load::{load_mesh, LoadOptions};
use edgelit::mesh::Mesh;
use edgelit::pipeline::{mesh_stages, MeshStageOptions};
use edgelit::pipeline::{prepare, PipelineOptions, RunFiles};
use edgelit::view::candidates::{candidate_views, save_views_sheet};
use edgelit::view::PatternOptions;
use std::time::Instant;

/// The best wall time of `runs` calls of `f`, seconds.
fn best_of<T>(runs: usize, mut f: impl FnMut() -> T) -> f64 {
    (0..runs)
        .map(|_| {
            let t = Instant::now();
            std::hint::black_box(f());
            t.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min)
}

/// Times `find_frame` on `mesh`, prints and records it (limit 0.15 s).
fn frame_time(rec: &mut record::Record, name: &str, mesh: &Mesh) {
    let secs = best_of(5, || find_frame(mesh, &FrameOptions::default()));
    println!("{name:<30} find_frame on {:>7} faces  {secs:.3} s", mesh.faces.len());
    rec.add_with_limit(&format!("{name}/find_frame seconds"), secs, "s", 0.15);
}

fn main() {
    edgelit::alloc::keep_freed_memory();
    let filter = std::env::args().skip(1).find(|a| !a.starts_with('-'));
    let wanted = |n: &str| filter.as_ref().is_none_or(|f| n.contains(f.as_str()));
    let mut rec = record::Record::new("frame");
    if wanted("demo") {
        let (demo, _) = demo_scan(&DemoOptions { triangles: 20_000, seed: 1 });
        frame_time(&mut rec, "demo", &demo);
    }
    let Some(dir) = scans::scans_dir() else {
        println!("frame bench: real scans skipped, ../shared/scans not found");
        rec.finish();
        return;
    };
    let names = [
        "igea-head-269k",
        "nefertiti-bust-100k",
        "armadillo-346k",
        "face-rangemap-raw-166k",
        "bunny-69k",
        "happy-buddha-rawscans-1949k",
    ];
    for name in names.iter().filter(|n| wanted(n)) {
        let path = dir.join(format!("{name}.stl"));
        let t = Instant::now();
        let mesh = load_mesh(&path, &LoadOptions::default()).expect("loads").mesh;
        let load = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let stages = mesh_stages(mesh.clone(), &MeshStageOptions::default()).expect("mesh stages");
        let staged = t.elapsed().as_secs_f64();
        frame_time(&mut rec, name, &stages.triangles);
        if !name.starts_with("happy-buddha") {
            continue;
        }
        // `edgelit views` in its parts.
        let options = PatternOptions { subject: Some(stages.frame.clone()), ..PatternOptions::default() };
        let sheet = std::env::temp_dir().join(format!("edgelit-bench-views-{}.png", std::process::id()));
        let views = best_of(3, || {
            let v = candidate_views(&stages.quads, &stages.triangles, &options).expect("views");
            save_views_sheet(&sheet, &v, options.plate_mm).expect("sheet");
        });
        let _ = std::fs::remove_file(&sheet);
        let frame_stage = stages.seconds.iter().find(|s| s.0 == "frame").map_or(0.0, |s| s.1);
        println!(
            "{name:<30} views: load {load:.3} s, mesh stages {staged:.3} s (frame {frame_stage:.3} s), \
             candidate views + sheet {views:.3} s"
        );
        rec.add(&format!("{name}/views load seconds"), load, "s");
        rec.add(&format!("{name}/views mesh stages seconds"), staged, "s");
        rec.add_with_limit(&format!("{name}/views candidate views and sheet seconds"), views, "s", 1.5);
        // `edgelit run` without streaming.
        let out = std::env::temp_dir().join(format!("edgelit-bench-frame-{}", std::process::id()));
        let run_options = PipelineOptions {
            mesh: MeshStageOptions::default(),
            pattern: PatternOptions::default(),
            settings: JobSettings::default(),
            plan_budget_ms: edgelit::plan::DEFAULT_BUDGET_MS,
        };
        let mut best: Option<(f64, f64, f64)> = None;
        for _ in 0..3 {
            let t = Instant::now();
            let p = prepare(mesh.clone(), name, &RunFiles::in_dir(&out), &run_options).expect("run");
            let total = t.elapsed().as_secs_f64();
            let get = |k: &str| p.report["timings"][k].as_f64().unwrap_or(0.0);
            if best.is_none_or(|b| total < b.0) {
                best = Some((total, get("frame"), get("views")));
            }
        }
        let _ = std::fs::remove_dir_all(&out);
        let (total, frame, views) = best.expect("three runs");
        println!(
            "{name:<30} run: {total:.3} s (without the load), of which frame {frame:.3} s and views.png {views:.3} s \
             (beside the planner); added by the frame at most {:.3} s",
            frame + views
        );
        rec.add(&format!("{name}/run seconds (without the load)"), total, "s");
        rec.add_with_limit(&format!("{name}/run frame + views.png seconds"), frame + views, "s", 0.2);
    }
    rec.finish();
}
