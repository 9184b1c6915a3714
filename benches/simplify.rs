//! Simplification benchmarks on the real scans (release): `cargo bench --bench simplify`.
//!
//! Prints, per scan and method, the time of the simplification itself (repaired mesh in memory →
//! simplified mesh, as `mesh::simplify::simplify` does it), the Hausdorff figure and its time,
//! and the whole `simplify` command's work (load, repair, simplify, Hausdorff, degenerate count,
//! save: the library calls `edgelit simplify` makes, in the same order) in-process. Skips with a message when the scans folder is absent. The
//! process uses the `edgelit` binary's allocator settings (`edgelit::alloc::keep_freed_memory`).

#[path = "support/record.rs"]
mod record;
#[path = "../tests/support/scans.rs"]
mod scans;

use edgelit::mesh::load::{load_mesh, require_triangles, save_mesh, LoadOptions};
use edgelit::mesh::repair::{count_degenerate, repair, RepairOptions};
use edgelit::mesh::simplify::hausdorff::{hausdorff, HausdorffOptions};
use edgelit::mesh::simplify::{simplify, Goal, Method, SimplifyOptions};
use std::path::Path;
use std::time::Instant;

/// What `edgelit simplify IN -o OUT --target-faces N --method M` does, through the same library
/// calls: load, repair with the defaults, simplify, the Hausdorff distance to the loaded scan
/// (100,000 samples, the command's default), the degenerate count of the result, save. Returns
/// the faces written and the Hausdorff distance (mm).
fn whole_command(input: &Path, output: &Path, options: &SimplifyOptions) -> (usize, f64) {
    let loaded = load_mesh(input, &LoadOptions::default()).expect("scan loads");
    require_triangles(input, &loaded).expect("a triangle mesh");
    let mut repaired = loaded.mesh.clone();
    repaired.normals.clear();
    repair(&mut repaired, &RepairOptions::default());
    let (out, _) = simplify(&repaired, options).expect("simplifies");
    drop(repaired);
    let h = hausdorff(&loaded.mesh, &out, &HausdorffOptions { samples: 100_000, ..Default::default() });
    std::hint::black_box(count_degenerate(&out, &RepairOptions::default().degenerate).total());
    save_mesh(output, &out).expect("saves");
    (out.faces.len(), h.hausdorff_mm)
}

/// The best of `runs` wall times of `f`, seconds, and its last result.
fn best_of<T>(runs: usize, mut f: impl FnMut() -> T) -> (f64, T) {
    let mut best = f64::INFINITY;
    let mut last = None;
    for _ in 0..runs {
        let t = Instant::now();
        let r = f();
        best = best.min(t.elapsed().as_secs_f64());
        last = Some(r);
    }
    (best, last.expect("at least one run"))
}

fn main() {
    edgelit::alloc::keep_freed_memory();
    let Some(dir) = scans::scans_dir() else {
        println!("simplify bench: scans folder not found (../shared/scans or /work/shared/scans); skipped");
        return;
    };
    let filter: Option<String> = std::env::args().skip(1).find(|a| !a.starts_with('-'));
    let target = 20_000;
    let scans = ["bunny-69k", "igea-head-269k", "armadillo-346k", "happy-buddha-rawscans-1949k"];
    let mut rec = record::Record::new("simplify");
    println!("simplify to {target} faces; times are the best of 3 runs (1 for the whole command on the Buddha)");
    for name in scans {
        if filter.as_deref().is_some_and(|f| !name.contains(f)) {
            continue;
        }
        let path = dir.join(format!("{name}.stl"));
        let loaded = load_mesh(&path, &LoadOptions::default()).expect("scan loads");
        let mut mesh = loaded.mesh.clone();
        mesh.normals.clear();
        repair(&mut mesh, &RepairOptions::default());
        println!("{name}: {} faces loaded, {} after repair", loaded.mesh.faces.len(), mesh.faces.len());
        for method in [Method::Merge, Method::Qem] {
            let options = SimplifyOptions::new(method, Goal::TargetFaces(target));
            let (secs, (out, report)) = best_of(3, || simplify(&mesh, &options).expect("simplifies"));
            let (hsecs, h) = best_of(1, || hausdorff(&loaded.mesh, &out, &HausdorffOptions::default()));
            println!(
                "  {:5} simplify {:.3} s  faces {} (threshold {}) refused {}  hausdorff {:.4} mm ({:.3} s)",
                method.name(),
                secs,
                report.faces_out,
                report.threshold_mm.map(|t| format!("{t:.4} mm")).unwrap_or_else(|| "-".into()),
                report.refused_collapses,
                h.hausdorff_mm,
                hsecs,
            );
            rec.add(&format!("{name}/{} simplify seconds", method.name()), secs, "s");
            rec.add(&format!("{name}/{} hausdorff mm", method.name()), h.hausdorff_mm, "mm");
            let out_path = std::env::temp_dir().join(format!("edgelit-bench-{name}-{}.stl", method.name()));
            let runs = if mesh.faces.len() > 1_000_000 { 1 } else { 3 };
            let (csecs, (faces, hmm)) = best_of(runs, || whole_command(&path, &out_path, &options));
            println!("        whole command {csecs:.3} s  ({faces} faces, Hausdorff {hmm:.4} mm)");
            rec.add(&format!("{name}/{} whole command seconds", method.name()), csecs, "s");
            let _ = std::fs::remove_file(&out_path);
        }
    }
    rec.finish();
}
