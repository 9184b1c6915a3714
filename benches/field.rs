//! Field-aligned quads benchmark (release): `cargo bench --bench field`.
//!
//! Prints, for each real scan (when present) after the pipeline's mesh stages (fusion when the
//! scan needs it, repair, simplification to ~20,000 faces, the subject's frame): the time of
//! `field_quads` to ~5,000 quads (median of 3), and its singularities, quad_fraction,
//! regular_fraction and coverage; `EDGELIT_FIELD_OBJ_DIR=dir` also writes each scan's quads
//! there as `<scan>-field.obj` for looking at, with its input triangles as `<scan>-in.obj`.
//!
//! Figures to meet (issue 23): 20,000 faces → ~5,000 quads ≤ 0.3 s; quad_fraction and
//! regular_fraction ≥ 0.95; coverage ≥ 0.98 on the fused scans; singularities ≤ 1.5 × Instant Meshes'
//! on the same triangles (benches/baselines/instant_meshes.json, from benches/instant_meshes.py).

#[path = "support/record.rs"]
mod record;
#[path = "../tests/support/scans.rs"]
mod scans;
#[path = "support/timing.rs"]
mod timing;
use timing::median;

use edgelit::mesh::load::{load_mesh, LoadOptions};
use edgelit::mesh::obj::write_obj;
use edgelit::mesh::quad::field::{field_quads, Density, FieldOptions};
use edgelit::pipeline::{mesh_stages, MeshStageOptions};

fn main() {
    let mut record = record::Record::new("field");
    let Some(dir) = scans::scans_or_skip("bench field") else {
        record.finish();
        return;
    };
    let mut names: Vec<_> = std::fs::read_dir(&dir)
        .expect("scans folder")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "stl"))
        .collect();
    names.sort();
    let im = instant_meshes_singularities();
    let obj_dir = std::env::var_os("EDGELIT_FIELD_OBJ_DIR").map(std::path::PathBuf::from);
    for path in names {
        let name = path.file_stem().unwrap().to_string_lossy().split('-').next().unwrap().to_string();
        let loaded = load_mesh(&path, &LoadOptions::default()).expect("scan loads");
        let stages = mesh_stages(loaded.mesh, &MeshStageOptions::default()).expect("mesh stages");
        let mesh = &stages.triangles;
        // As the pipeline's `--style field` does: fins left by the simplification are left out.
        let options = FieldOptions {
            density: Density::TargetQuads(5_000),
            up: stages.frame.up,
            drop_nonmanifold: true,
            ..FieldOptions::default()
        };
        let (seconds, result) = median(3, || field_quads(mesh, &options).expect("field quads"));
        let r = &result.report;
        println!(
            "{name:10} {:6} faces -> {:5} quads in {seconds:.3} s: singularities {:4}, quad_fraction {:.3}, \
             regular {:.3}, coverage {:.3}, max aspect {:.2}, polygons {:?}, triangle pairs {}, dropped {}, \
             curvature-aligned vertices {}",
            mesh.faces.len(),
            r.quads,
            r.singularities,
            r.quad_fraction,
            r.regular_fraction,
            r.coverage,
            r.max_aspect,
            r.polygons,
            r.triangle_pairs,
            r.loops_dropped,
            r.curvature_vertices,
        );
        record.add_with_limit(&format!("{name}/field seconds"), seconds, "s", 0.3);
        record.add(&format!("{name}/quads"), r.quads as f64, "quads");
        match im.get(&name) {
            // Issue 23: no more than 1.5 × Instant Meshes' singular vertices on the same triangles.
            Some(&im_singular) => {
                println!(
                    "{name:10} Instant Meshes: {im_singular} singularities (limit 1.5 × = {:.0})",
                    1.5 * im_singular
                );
                record.add_with_limit(&format!("{name}/singularities"), r.singularities as f64, "x", 1.5 * im_singular)
            }
            None => record.add(&format!("{name}/singularities"), r.singularities as f64, "x"),
        }
        record.add_with_limit(&format!("{name}/quad_fraction"), r.quad_fraction, "share", 0.95);
        record.add_with_limit(&format!("{name}/regular_fraction"), r.regular_fraction, "share", 0.95);
        record.add_with_limit(&format!("{name}/coverage"), r.coverage, "share", 0.98);
        if let Some(out) = &obj_dir {
            let file = out.join(format!("{name}-field.obj"));
            let mut w = std::io::BufWriter::new(std::fs::File::create(&file).expect("obj file"));
            write_obj(&mut w, &result.mesh.points, &result.mesh.quads).expect("obj written");
            // The input, for running another remesher (Instant Meshes) on the very same triangles.
            let file = out.join(format!("{name}-in.obj"));
            let mut w = std::io::BufWriter::new(std::fs::File::create(&file).expect("obj file"));
            write_obj(&mut w, &mesh.points, &mesh.faces).expect("obj written");
            // The subject's up the field was aligned with, for examples/field_diag to run the same.
            let up = stages.frame.up;
            std::fs::write(out.join(format!("{name}-up.txt")), format!("{} {} {}\n", up.x, up.y, up.z))
                .expect("up file");
        }
    }
    record.finish();
}

/// Instant Meshes' singular vertex count per scan on the same inputs, from
/// benches/baselines/instant_meshes.json (written by benches/instant_meshes.py).
fn instant_meshes_singularities() -> std::collections::HashMap<String, f64> {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/benches/baselines/instant_meshes.json");
    let text = std::fs::read_to_string(path).expect("benches/baselines/instant_meshes.json");
    let doc: serde_json::Value = serde_json::from_str(&text).expect("instant_meshes.json is JSON");
    let scans = doc["scans"].as_object().expect("instant_meshes.json: scans");
    scans.iter().filter_map(|(k, v)| Some((k.clone(), v["singularities"].as_f64()?))).collect()
}
