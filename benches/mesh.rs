//! Mesh-core benchmark (release): read, weld, topology, degenerate count and repair on the real
//! scans in ../shared/scans, stage by stage, best of several runs. Skips with a message when the
//! folder is absent (a user's clone). Run: `cargo bench --bench mesh [-- FILTER]`.

#[path = "../tests/support/scans.rs"]
mod scans;

#[path = "support/record.rs"]
mod record;
use edgelit::mesh::load::{load_mesh, LoadOptions};
use edgelit::mesh::repair::{count_degenerate, repair, DegenerateOptions, RepairOptions};
use edgelit::mesh::stl::parse_stl;
use edgelit::mesh::topology::analyze;
use edgelit::mesh::weld::weld_exact;
use std::path::PathBuf;
use std::time::Instant;

/// Best wall time of `runs` calls of `f`, in seconds.
fn best<T>(runs: usize, mut f: impl FnMut() -> T) -> (f64, T) {
    let mut best = f64::INFINITY;
    let mut out = None;
    for _ in 0..runs {
        let t = Instant::now();
        let r = f();
        best = best.min(t.elapsed().as_secs_f64());
        out = Some(r);
    }
    (best, out.expect("at least one run"))
}

fn main() {
    edgelit::alloc::keep_freed_memory();
    let Some(dir) = scans::scans_dir() else {
        println!("mesh bench skipped: ../shared/scans not found");
        return;
    };
    let filter = std::env::args().skip(1).find(|a| !a.starts_with('-'));
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("scans folder readable")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "stl"))
        .filter(|p| filter.as_ref().is_none_or(|f| p.to_string_lossy().contains(f.as_str())))
        .collect();
    files.sort();
    let mut rec = record::Record::new("mesh");
    println!(
        "{:<34} {:>9} {:>8} {:>8} {:>8} {:>8} {:>9} {:>8}",
        "scan", "tris", "read", "parse", "weld", "topo", "degen", "repair"
    );
    for path in files {
        let runs = 5;
        let (t_read, bytes) = best(runs, || std::fs::read(&path).expect("readable"));
        let (t_parse, soup) = best(runs, || parse_stl(&bytes).expect("valid STL"));
        let (t_weld, _) = best(runs, || weld_exact(&soup.soup));
        drop(bytes);
        drop(soup);
        let (t_load, loaded) = best(runs, || load_mesh(&path, &LoadOptions::default()).expect("loads"));
        let (t_topo, _) = best(runs, || analyze(&loaded.mesh));
        let (t_degen, _) = best(runs, || count_degenerate(&loaded.mesh, &DegenerateOptions::default()));
        // Repair runs in place, so each run gets a fresh copy; only the repair itself is timed.
        let t_repair = (0..runs)
            .map(|_| {
                let mut m = loaded.mesh.clone();
                let t = Instant::now();
                repair(&mut m, &RepairOptions::default());
                t.elapsed().as_secs_f64()
            })
            .fold(f64::INFINITY, f64::min);
        let name = path.file_name().unwrap().to_string_lossy();
        println!(
            "{:<34} {:>9} {:>7.3}s {:>7.3}s {:>7.3}s {:>7.3}s {:>8.3}s {:>7.3}s   (read+weld via load_mesh {:.3}s)",
            name,
            loaded.mesh.faces.len(),
            t_read,
            t_parse,
            t_weld,
            t_topo,
            t_degen,
            t_repair,
            t_load
        );
        let stem = path.file_stem().unwrap().to_string_lossy();
        rec.add(&format!("{stem}/load seconds"), t_load, "s");
        rec.add(&format!("{stem}/repair seconds"), t_repair, "s");
    }
    rec.finish();
}
