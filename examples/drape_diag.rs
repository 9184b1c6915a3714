//! Which field edges the view could not drape on the surface, and why (issue 23 diagnostic):
//! `cargo run --release --example drape_diag RUN_DIR [OUT.txt]`.
//!
//! Reads a run's `repaired.stl` (the surface) and `quads.obj` (the field wireframe), drapes every
//! distinct quad edge as the plate does ([`edgelit::view::drape`]) and prints how many stayed
//! chords: no surface point for an end (within its shortest edge, facing its normal's way),
//! or a walk that met a border, a non-manifold edge or grew past the stretch limit. With
//! OUT.txt it writes one line per edge, `class x0 y0 z0 x1 y1 z1` (class `draped`, `no_end` or
//! `walk`), for plotting.

use edgelit::mesh::load::{load_mesh, LoadOptions};
use edgelit::mesh::obj::parse_obj;
use edgelit::mesh::units::Units;
use edgelit::view::drape::{drape_ends, DrapeSurface};
use glam::DVec3;
use std::collections::HashSet;
use std::io::Write;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(dir) = args.first() else {
        eprintln!("drape_diag: give a run folder (with repaired.stl and quads.obj)");
        std::process::exit(2);
    };
    let load = LoadOptions { units: Units::Mm, ..LoadOptions::default() };
    let surface_mesh = match load_mesh(std::path::Path::new(&format!("{dir}/repaired.stl")), &load) {
        Ok(m) => m.mesh,
        Err(e) => {
            eprintln!("drape_diag: {dir}/repaired.stl: {e}");
            std::process::exit(2);
        }
    };
    let bytes = std::fs::read(format!("{dir}/quads.obj")).unwrap_or_else(|e| {
        eprintln!("drape_diag: {dir}/quads.obj: {e}");
        std::process::exit(2);
    });
    let quads = parse_obj(&bytes).unwrap_or_else(|e| {
        eprintln!("drape_diag: {dir}/quads.obj: {e}");
        std::process::exit(2);
    });
    let points: Vec<DVec3> = quads.points.iter().map(|p| p.as_dvec3()).collect();
    let mut normals = vec![DVec3::ZERO; points.len()];
    let mut edges = HashSet::new();
    for q in &quads.quads {
        let c = (points[q[2] as usize] - points[q[0] as usize]).cross(points[q[3] as usize] - points[q[1] as usize]);
        for k in 0..4 {
            normals[q[k] as usize] += c;
            let (a, b) = (q[k], q[(k + 1) % 4]);
            edges.insert((a.min(b), a.max(b)));
        }
    }
    let normals: Vec<DVec3> = normals.into_iter().map(|n| n.normalize_or_zero()).collect();
    let mut edges: Vec<(u32, u32)> = edges.into_iter().collect();
    edges.sort_unstable();
    let surface = DrapeSurface::new(&surface_mesh);
    let pairs: Vec<[u32; 2]> = edges.iter().map(|&(a, b)| [a, b]).collect();
    let points32: Vec<glam::Vec3> = quads.points.clone();
    let ends = drape_ends(&points32, &normals, &pairs, &surface);
    // How far the ends moved onto the surface, in units of their shortest edge.
    let mut shortest = vec![f64::INFINITY; points.len()];
    for &(a, b) in &edges {
        let l = points[a as usize].distance(points[b as usize]);
        shortest[a as usize] = shortest[a as usize].min(l);
        shortest[b as usize] = shortest[b as usize].min(l);
    }
    let far: Vec<f64> =
        (0..points.len()).filter_map(|v| ends[v].map(|(_, p)| p.distance(points[v]) / shortest[v])).collect();
    // How far the ends that found no surface point are from one (in units of their shortest edge).
    let mut missing: Vec<f64> = (0..points.len())
        .filter(|&v| ends[v].is_none() && shortest[v].is_finite())
        .map(|v| {
            surface
                .nearest(points[v], normals[v], 10.0 * shortest[v])
                .map_or(f64::INFINITY, |(_, p)| p.distance(points[v]) / shortest[v])
        })
        .collect();
    missing.sort_by(f64::total_cmp);
    println!("ends without a surface point: {} at (distance / shortest edge) {missing:?}", missing.len());
    let mut out = args.get(1).map(|p| std::io::BufWriter::new(std::fs::File::create(p).expect("the output file")));
    let (mut no_end, mut walk, mut draped, mut stretch) = (0, 0, 0, Vec::new());
    for &(a, b) in &edges {
        let class = match (ends[a as usize], ends[b as usize]) {
            (Some(ea), Some(eb)) => {
                let n = (normals[a as usize] + normals[b as usize]).normalize_or_zero();
                match surface.cut(ea, eb, n) {
                    Some(line) => {
                        draped += 1;
                        let l: f64 = line.windows(2).map(|w| w[0].distance(w[1])).sum();
                        stretch.push(l / ea.1.distance(eb.1).max(1e-12));
                        "draped"
                    }
                    None => {
                        walk += 1;
                        "walk"
                    }
                }
            }
            _ => {
                no_end += 1;
                "no_end"
            }
        };
        if let Some(w) = out.as_mut() {
            let (p, q) = (points[a as usize], points[b as usize]);
            writeln!(w, "{class} {} {} {} {} {} {}", p.x, p.y, p.z, q.x, q.y, q.z).expect("writes");
        }
    }
    stretch.sort_by(f64::total_cmp);
    let pct = |v: &[f64], f: f64| v.get(((v.len() as f64 - 1.0) * f) as usize).copied().unwrap_or(0.0);
    println!(
        "{dir}: {} edges, {draped} draped, {no_end} without an end, {walk} walks failed; stretch p50 {:.3} p99 {:.3} max {:.3}; \
         end moved / edge p50 {:.3} max {:.3}; surface mean edge {:.3} mm",
        edges.len(),
        pct(&stretch, 0.5),
        pct(&stretch, 0.99),
        pct(&stretch, 1.0),
        {
            let mut f = far.clone();
            f.sort_by(f64::total_cmp);
            pct(&f, 0.5)
        },
        far.iter().copied().fold(0.0, f64::max),
        surface.mean_edge()
    );
}
