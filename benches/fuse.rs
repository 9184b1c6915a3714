//! Fusion benchmark (release): `cargo bench --bench fuse`.
//!
//! Prints the wall time of [`fuse`] (the stage `run` calls, Hausdorff measurement off as in `run`)
//! with its voxel, peak voxels, faces out and pieces out:
//! - on a generated raw scan that needs no files: four overlapping offset passes of a bumpy
//!   sphere, each a cap of about 160k triangles (640k in all), plus floaters;
//! - on the Happy Buddha's 18 overlapping range scans (1.95 M triangles), when the scans folder
//!   is there (found by `tests/support/scans.rs`; skipped with a note otherwise), and on the face
//!   range map.
//!
//! The figure to meet (issue [fuse]): the fuse stage on the Buddha at most 0.8 s on the 2-core
//! machine. The median of 5 runs is printed (3 for the Buddha); the first run warms the caches.

#[path = "support/record.rs"]
mod record;
#[path = "../tests/support/scans.rs"]
mod scans;
#[path = "support/timing.rs"]
mod timing;
use timing::median;

use edgelit::mesh::fuse::{fuse, FuseOptions, FuseReport};
use edgelit::mesh::load::{load_mesh, LoadOptions};
use edgelit::mesh::Mesh;
use glam::{DVec3, Vec3};

/// One pass of a range scanner: the part of a bumpy sphere (radius about 40 mm) seen within 70°
/// of `view`, as a `k × k` latitude-longitude patch around it, pushed out along the normal by
/// `offset` mm (the passes' registration error).
fn pass(view: DVec3, k: usize, offset: f64) -> Mesh {
    let w = view.normalize();
    let u = w.any_orthonormal_vector();
    let v = w.cross(u);
    let reach = 70f64.to_radians();
    let mut points = Vec::with_capacity(k * k);
    for j in 0..k {
        for i in 0..k {
            let (a, b) =
                (reach * (2.0 * i as f64 / (k - 1) as f64 - 1.0), reach * (2.0 * j as f64 / (k - 1) as f64 - 1.0));
            let dir = (w * a.cos() * b.cos() + u * a.sin() * b.cos() + v * b.sin()).normalize();
            let (lat, lon) = (dir.z.asin(), dir.y.atan2(dir.x));
            let r = 40.0 * (1.0 + 0.08 * (5.0 * lon).sin() * (4.0 * lat).cos()) + offset;
            points.push((dir * r).as_vec3());
        }
    }
    let mut faces = Vec::with_capacity(2 * (k - 1) * (k - 1));
    for j in 0..k - 1 {
        for i in 0..k - 1 {
            let n = |i: usize, j: usize| (j * k + i) as u32;
            faces.push([n(i, j), n(i + 1, j), n(i + 1, j + 1)]);
            faces.push([n(i, j), n(i + 1, j + 1), n(i, j + 1)]);
        }
    }
    Mesh::new(points, faces)
}

/// A generated raw scan: four passes from the four sides (offsets up to 0.3 mm) and two small
/// floaters, as one triangle soup.
fn generated_scan() -> Mesh {
    let views = [DVec3::X, DVec3::Y, -DVec3::X, -DVec3::Y];
    let mut parts: Vec<Mesh> = views.iter().enumerate().map(|(n, &d)| pass(d, 284, 0.1 * n as f64)).collect();
    for c in [Vec3::new(70.0, 0.0, 0.0), Vec3::new(0.0, -65.0, 20.0)] {
        let mut crumb = pass(DVec3::Z, 6, 0.0);
        for p in &mut crumb.points {
            *p = *p * 0.02 + c;
        }
        parts.push(crumb);
    }
    let mut points = Vec::new();
    let mut faces = Vec::new();
    for m in parts {
        let offset = points.len() as u32;
        points.extend_from_slice(&m.points);
        faces.extend(m.faces.iter().map(|f| f.map(|v| v + offset)));
    }
    Mesh::new(points, faces)
}

/// Prints one input's figures and records them under `name`.
fn print(rec: &mut record::Record, name: &str, faces_in: usize, seconds: f64, r: &FuseReport) {
    println!(
        "{name:<34} {faces_in:>9} faces in  fuse {seconds:>6.3} s (median)  voxel {:.3} mm  peak_voxels {:>9}  \
         faces_out {:>7}  pieces {} -> {}  holes closed {} / left open {}",
        r.voxel_mm, r.peak_voxels, r.faces_out, r.pieces_in, r.pieces_out, r.holes_closed, r.holes_left_open
    );
    if name.starts_with("happy-buddha") {
        rec.add_with_limit(&format!("{name}/fuse seconds"), seconds, "s", 0.8);
    } else {
        rec.add(&format!("{name}/fuse seconds"), seconds, "s");
    }
    rec.add(&format!("{name}/peak voxels"), r.peak_voxels as f64, "voxels");
    rec.add(&format!("{name}/faces out"), r.faces_out as f64, "faces");
}

fn main() {
    // As `run` calls it: the plate's default voxel, no Hausdorff measurement.
    let options = FuseOptions { hausdorff_samples: 0, ..FuseOptions::default() };

    let mut rec = record::Record::new("fuse");
    let scan = generated_scan();
    let (s, (_, r)) = median(5, || fuse(&scan, &options).expect("the generated scan fuses"));
    print(&mut rec, "generated: 4 passes + 2 floaters", scan.faces.len(), s, &r);

    for (file, runs) in [("happy-buddha-rawscans-1949k.stl", 3), ("face-rangemap-raw-166k.stl", 5)] {
        let Some(path) = scans::scan_or_skip("bench fuse", file) else { continue };
        let mesh = load_mesh(&path, &LoadOptions::default()).expect("the scan loads").mesh;
        let (s, (_, r)) = median(runs, || fuse(&mesh, &options).expect("the scan fuses"));
        print(&mut rec, file, mesh.faces.len(), s, &r);
        if file.starts_with("happy-buddha") {
            println!("  figure: Buddha fuse stage <= 0.8 s: {}", if s <= 0.8 { "met" } else { "NOT met" });
        }
    }
    rec.finish();
}
