//! Quad conversion benchmark (release): `cargo bench --bench quad`.
//!
//! Prints: BVH build and ray throughput; `quadrangulate` on a generated 20k-triangle surface to
//! ~5,000 quads; on the real scans (when present) after a ~20k-face vertex-clustering decimation
//! and at full resolution, with coverage / regular_fraction / max_aspect; and the whole
//! `edgelit quad --json` command on the 20k inputs. Writes `target/quad-wireframe-<scan>.png`
//! (the quad wireframe, hidden lines removed with the BVH) for looking at.
//!
//! Figures to meet (issue [quad]): 20k triangles → ~5k quads ≤ 0.1 s; whole command ≤ 0.6 s;
//! on the scans at 20k faces coverage ≥ 0.9 and regular_fraction ≥ 0.95.

#[path = "../tests/support/cluster_decimate.rs"]
mod cluster_decimate;
#[path = "support/record.rs"]
mod record;
#[path = "../tests/support/scans.rs"]
mod scans;
#[path = "support/timing.rs"]
mod timing;
use timing::median;

use edgelit::mesh::bvh::Bvh;
use edgelit::mesh::load::{load_mesh, save_mesh, LoadOptions};
use edgelit::mesh::quad::{quadrangulate, quadrangulate_with, GridChoice, QuadOptions, QuadReport};
use edgelit::mesh::{Mesh, QuadMesh};
use glam::{DVec3, Vec3};
use std::f64::consts::{PI, TAU};
use std::path::Path;
use std::time::Instant;

/// A closed, bumpy, elongated blob: `k × l` UV grid, 2·k·(l−1) triangles.
fn bumpy_blob(k: usize, l: usize) -> Mesh {
    let mut points = vec![Vec3::new(0.0, 0.0, -60.0)];
    for j in 1..l {
        let lat = -PI / 2.0 + PI * j as f64 / l as f64;
        for i in 0..k {
            let lon = TAU * i as f64 / k as f64;
            let r = 25.0 * (1.0 + 0.12 * (5.0 * lon).sin() * (4.0 * lat).sin() + 0.05 * (13.0 * lon).cos());
            points.push(DVec3::new(r * lat.cos() * lon.cos(), r * lat.cos() * lon.sin(), 60.0 * lat.sin()).as_vec3());
        }
    }
    points.push(Vec3::new(0.0, 0.0, 60.0));
    let ring = |i: usize, j: usize| (1 + (j - 1) * k + i % k) as u32;
    let top = (1 + (l - 1) * k) as u32;
    let mut faces = Vec::new();
    for i in 0..k {
        faces.push([0, ring(i + 1, 1), ring(i, 1)]);
        faces.push([top, ring(i, l - 1), ring(i + 1, l - 1)]);
    }
    for j in 1..l - 1 {
        for i in 0..k {
            faces.push([ring(i, j), ring(i + 1, j), ring(i + 1, j + 1)]);
            faces.push([ring(i, j), ring(i + 1, j + 1), ring(i, j + 1)]);
        }
    }
    Mesh::new(points, faces)
}

fn figures(r: &QuadReport) -> String {
    format!(
        "grid {}x{} ({} passes), {} quads, coverage {:.3}, regular {:.3}, max aspect {:.1}, axis {} [{:.2},{:.2},{:.2}]",
        r.grid[0],
        r.grid[1],
        r.passes,
        r.quads,
        r.coverage,
        r.regular_fraction,
        r.max_aspect,
        r.axis_source,
        r.axis[0],
        r.axis[1],
        r.axis[2]
    )
}

fn main() {
    edgelit::alloc::keep_freed_memory();
    let target5k = QuadOptions { grid: GridChoice::TargetQuads(5000), ..QuadOptions::default() };

    let mut rec = record::Record::new("quad");
    println!("== generated bumpy blob");
    let blob = bumpy_blob(100, 101);
    println!("{} triangles", blob.faces.len());
    let (t_bvh, bvh) = median(11, || Bvh::build(&blob));
    println!("BVH build: {:.2} ms", t_bvh * 1e3);
    rec.add("blob/bvh build seconds", t_bvh, "s");
    let (t, result) = median(11, || quadrangulate(&blob, &target5k).unwrap());
    println!("quadrangulate to ~5000 (BVH included): {:.1} ms — {}", t * 1e3, figures(&result.report));
    rec.add_with_limit("blob/quadrangulate to 5000 seconds", t, "s", 0.1);
    let grid = result.report.grid;
    let fixed = QuadOptions { grid: GridChoice::Cells { u: grid[0], v: grid[1] }, ..QuadOptions::default() };
    let (t, _) = median(11, || quadrangulate_with(&blob, &bvh, &fixed).unwrap());
    println!("one grid pass {}x{} (BVH prebuilt): {:.1} ms", grid[0], grid[1], t * 1e3);
    rec.add("blob/one grid pass seconds", t, "s");

    let Some(scans) = scans::scans_dir() else {
        println!("no scans folder: real-scan figures skipped");
        rec.finish();
        return;
    };
    let work = tempfile::tempdir().unwrap();
    let exe = env!("CARGO_BIN_EXE_edgelit");
    for name in ["armadillo-346k", "igea-head-269k", "nefertiti-bust-100k", "bunny-69k"] {
        let path = scans.join(format!("{name}.stl"));
        if !path.exists() {
            println!("{name}: missing, skipped");
            continue;
        }
        println!("== {name}");
        let full = load_mesh(&path, &LoadOptions::default()).unwrap().mesh;
        let (t_bvh, bvh) = median(3, || Bvh::build(&full));
        let rays = ray_throughput(&full, &bvh);
        println!(
            "full {} triangles: BVH build {:.1} ms, {:.1} M rays/s (2 threads)",
            full.faces.len(),
            t_bvh * 1e3,
            rays
        );
        rec.add(&format!("{name}/bvh build seconds"), t_bvh, "s");
        rec.add(&format!("{name}/rays Mrays/s"), rays, "Mrays/s");
        let (t, r) = median(3, || quadrangulate(&full, &target5k).unwrap());
        println!("full resolution, target 5000: {:.0} ms — {}", t * 1e3, figures(&r.report));
        rec.add(&format!("{name}/full resolution quadrangulate seconds"), t, "s");

        let small = cluster_decimate::decimate_to(&full, 20_000);
        let (t, r) = median(11, || quadrangulate(&small, &QuadOptions::default()).unwrap());
        println!(
            "{} triangles (clustered), default options: {:.1} ms — {}",
            small.faces.len(),
            t * 1e3,
            figures(&r.report)
        );
        rec.add(&format!("{name}/20k quadrangulate seconds"), t, "s");
        rec.add_with_limit(&format!("{name}/20k coverage"), r.report.coverage, "share", 0.9);
        rec.add_with_limit(&format!("{name}/20k regular fraction"), r.report.regular_fraction, "share", 0.95);
        let input = work.path().join(format!("{name}-20k.stl"));
        save_mesh(&input, &small).unwrap();
        let output = work.path().join("out.obj");
        let (t, out) = median(5, || {
            std::process::Command::new(exe)
                .args(["quad", input.to_str().unwrap(), "-o", output.to_str().unwrap(), "--json"])
                .output()
                .unwrap()
        });
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        println!("whole `edgelit quad --json` on the 20k STL: {:.0} ms (wall, process included)", t * 1e3);
        rec.add_with_limit(&format!("{name}/whole quad command seconds"), t, "s", 0.6);
        let png = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("target/quad-wireframe-{name}.png"));
        let small_bvh = Bvh::build(&small);
        let view = if name.starts_with("nefertiti") { DVec3::Y } else { DVec3::Z };
        let front = render_wireframe(&r.mesh, &small_bvh, view, 700);
        let back = render_wireframe(&r.mesh, &small_bvh, -view, 700);
        write_png_side_by_side(&png, &front, &back, 700);
        println!("wireframe: {}", png.display());
    }
    rec.finish();
}

/// Millions of rays per second: rays from a sphere around the mesh toward its centre.
fn ray_throughput(mesh: &Mesh, bvh: &Bvh) -> f64 {
    use rayon::prelude::*;
    let (lo, hi) = mesh.bounds().unwrap();
    let c = (lo + hi) * 0.5;
    let r = (hi - lo).length();
    let n = 400_000;
    let t = Instant::now();
    let hits: usize = (0..n)
        .into_par_iter()
        .filter(|&k| {
            let (a, b) = (k as f32 * 2.399_963, (k as f32 / n as f32) * 2.0 - 1.0);
            let dir = Vec3::new((1.0 - b * b).sqrt() * a.cos(), (1.0 - b * b).sqrt() * a.sin(), b);
            bvh.first_hit(c + dir * r, -dir, 2.0 * r).is_some()
        })
        .count();
    let s = t.elapsed().as_secs_f64();
    assert!(hits > n / 4);
    n as f64 / s / 1e6
}

/// Draws the quad edges seen from direction `view` (orthographic; the viewer looks along `view`),
/// leaving out the parts the triangle mesh hides, into a `size`-pixel square grey image.
fn render_wireframe(q: &QuadMesh, bvh: &Bvh, view: DVec3, size: usize) -> Vec<u8> {
    let d = view.normalize();
    let up = if d.y.abs() < 0.9 { DVec3::Y } else { DVec3::Z };
    let right = d.cross(up).normalize();
    let up = right.cross(d);
    let to_viewer = (-d).as_vec3();
    let (mut lo, mut hi) = (glam::DVec2::splat(f64::INFINITY), glam::DVec2::splat(f64::NEG_INFINITY));
    for p in &q.points {
        let s = glam::DVec2::new(p.as_dvec3().dot(right), p.as_dvec3().dot(up));
        lo = lo.min(s);
        hi = hi.max(s);
    }
    let scale = (size as f64 * 0.94) / (hi - lo).max_element();
    let offset = (glam::DVec2::splat(size as f64) - (hi - lo) * scale) * 0.5;
    let to_px = |p: Vec3| {
        let s = glam::DVec2::new(p.as_dvec3().dot(right), p.as_dvec3().dot(up));
        let v = (s - lo) * scale + offset;
        (v.x, size as f64 - 1.0 - v.y)
    };
    // mean edge length: the self-shadowing clearance of the hidden-line test
    let mut mean = 0.0;
    for quad in &q.quads {
        mean += q.points[quad[0] as usize].distance(q.points[quad[1] as usize]) as f64;
    }
    let clearance = (0.35 * mean / q.quads.len() as f64) as f32;
    let mut img = vec![255u8; size * size];
    let mut edges: Vec<(u32, u32)> = q.quads.iter().flat_map(|f| (0..4).map(move |k| (f[k], f[(k + 1) % 4]))).collect();
    for e in &mut edges {
        *e = (e.0.min(e.1), e.0.max(e.1));
    }
    edges.sort_unstable();
    edges.dedup();
    for (a, b) in edges {
        let (pa, pb) = (q.points[a as usize], q.points[b as usize]);
        let steps = 8;
        for s in 0..steps {
            let (u0, u1) = (s as f32 / steps as f32, (s + 1) as f32 / steps as f32);
            let mid = pa.lerp(pb, (u0 + u1) * 0.5);
            if bvh.occluded(mid, to_viewer, clearance, f32::MAX, |_| false) {
                continue;
            }
            let (x0, y0) = to_px(pa.lerp(pb, u0));
            let (x1, y1) = to_px(pa.lerp(pb, u1));
            let n = ((x1 - x0).abs().max((y1 - y0).abs()).ceil() as usize).max(1);
            for k in 0..=n {
                let t = k as f64 / n as f64;
                let (x, y) = ((x0 + (x1 - x0) * t).round(), (y0 + (y1 - y0) * t).round());
                if x >= 0.0 && y >= 0.0 && (x as usize) < size && (y as usize) < size {
                    img[y as usize * size + x as usize] = 30;
                }
            }
        }
    }
    img
}

/// Writes two `size`-pixel square grey images next to each other as one PNG.
fn write_png_side_by_side(path: &Path, left: &[u8], right: &[u8], size: usize) {
    let mut img = Vec::with_capacity(2 * size * size);
    for y in 0..size {
        img.extend_from_slice(&left[y * size..(y + 1) * size]);
        img.extend_from_slice(&right[y * size..(y + 1) * size]);
    }
    let file = std::fs::File::create(path).unwrap();
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), 2 * size as u32, size as u32);
    enc.set_color(png::ColorType::Grayscale);
    enc.set_depth(png::BitDepth::Eight);
    enc.write_header().unwrap().write_image_data(&img).unwrap();
}
