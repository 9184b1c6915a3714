//! Scan-to-G-code benchmark (release): the whole `edgelit run` pipeline without streaming — load,
//! repair, simplify to 20,000 faces, quad to 2,500, pattern, plan and G-code, every file written —
//! on the real scans, with each stage's share. Skips with a message when ../shared/scans is absent.
//! Run: `cargo bench --bench pipeline [-- FILTER]`.

#[path = "support/record.rs"]
mod record;
#[path = "../tests/support/scans.rs"]
mod scans;

use edgelit::gcode::JobSettings;
use edgelit::mesh::load::{load_mesh, LoadOptions};
use edgelit::pipeline::MeshStageOptions;
use edgelit::pipeline::{prepare, PipelineOptions, RunFiles};
use edgelit::view::PatternOptions;
use std::path::PathBuf;
use std::time::Instant;

fn main() {
    edgelit::alloc::keep_freed_memory();
    let Some(dir) = scans::scans_dir() else {
        println!("pipeline bench skipped: ../shared/scans not found");
        return;
    };
    let filter = std::env::args().skip(1).find(|a| !a.starts_with('-'));
    let names = ["nefertiti-bust-100k", "igea-head-269k", "armadillo-346k", "bunny-69k", "happy-buddha-rawscans-1949k"];
    let out = tempfile_dir();
    let mut rec = record::Record::new("pipeline");
    for name in names.iter().filter(|n| filter.as_ref().is_none_or(|f| n.contains(f.as_str()))) {
        let path = dir.join(format!("{name}.stl"));
        let options = PipelineOptions {
            mesh: MeshStageOptions::default(),
            pattern: PatternOptions::default(),
            settings: JobSettings::default(),
            plan_budget_ms: edgelit::plan::DEFAULT_BUDGET_MS,
        };
        let mut best = f64::INFINITY;
        let mut shares = String::new();
        for _ in 0..3 {
            let t = Instant::now();
            let loaded = load_mesh(&path, &LoadOptions::default()).expect("loads");
            let load = t.elapsed().as_secs_f64();
            let files = RunFiles::in_dir(&out.join(name));
            match prepare(loaded.mesh, name, &files, &options) {
                Ok(p) => {
                    let total = t.elapsed().as_secs_f64();
                    if total < best {
                        best = total;
                        let timings = p.report["timings"].as_object().cloned().unwrap_or_default();
                        shares = format!("load {:.0}%", 100.0 * load / total);
                        for (k, v) in timings.iter().filter(|(k, _)| *k != "mesh_stages") {
                            shares.push_str(&format!(", {k} {:.0}%", 100.0 * v.as_f64().unwrap_or(0.0) / total));
                        }
                    }
                }
                Err(e) => {
                    println!("{name}: failed: {e}");
                    break;
                }
            }
        }
        if best.is_finite() {
            println!("{name:<30} STL -> job.gcode {best:.3} s   ({shares})");
            let figure = format!("{name}/scan to job seconds");
            if name.starts_with("happy-buddha") {
                // [fuse]: the whole scan-to-job on the 1.95 M-triangle scan.
                rec.add_with_limit(&figure, best, "s", 2.5);
            } else {
                rec.add(&figure, best, "s");
            }
        }
    }
    rec.finish();
}

fn tempfile_dir() -> PathBuf {
    let d = std::env::temp_dir().join(format!("edgelit-bench-{}", std::process::id()));
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}
