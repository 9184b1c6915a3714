//! Where the field quads lose area (issue 23 diagnostic): `cargo run --release --example field_diag [scan...]`.
//!
//! For each bench input (`<scan>-in.obj` in EDGELIT_FIELD_OBJ_DIR, written by `EDGELIT_FIELD_OBJ_DIR=dir
//! cargo bench --bench field`): the field's figures, the
//! input triangles whose centroid lies farther than half a spacing from every quad, grouped into
//! connected patches (area share, triangles, on the input's border or not), and the rest of the
//! area deficit (covered but flattened).
//!
//! The field runs with the subject's up the bench wrote beside each input (`<scan>-up.txt`; found
//! again from the mesh when there is none), and with FieldOptions' defaults but for these, from
//! the environment: TARGET (quads, 5000), FIT_IT (fit rounds), FIT_SPRING (the fit's spring),
//! FPS (finest position sweeps); EDGELIT_DIAG_OUT=dir writes each scan's quads there.

use edgelit::mesh::frame::{find_frame, FrameOptions};
use edgelit::mesh::load::{load_mesh, LoadOptions};
use edgelit::mesh::quad::field::{field_quads, Density, FieldOptions};
use edgelit::mesh::simplify::hausdorff::TriangleGrid;
use edgelit::mesh::Mesh;
use glam::DVec3;
use std::collections::HashMap;

fn main() {
    let Ok(dir) = std::env::var("EDGELIT_FIELD_OBJ_DIR") else {
        eprintln!(
            "field_diag: set EDGELIT_FIELD_OBJ_DIR to the folder `cargo bench --bench field` wrote the inputs to"
        );
        std::process::exit(2);
    };
    let mut scans: Vec<String> = std::env::args().skip(1).collect();
    if scans.is_empty() {
        scans = ["armadillo", "bunny", "face", "happy", "igea", "nefertiti"].map(String::from).to_vec();
    }
    for name in scans {
        let path = format!("{dir}/{name}-in.obj");
        let mesh = load_mesh(std::path::Path::new(&path), &LoadOptions::default()).expect("loads").mesh;
        // The bench's up when it wrote one beside the input (the same field as the bench's), else found again.
        let up = std::fs::read_to_string(format!("{dir}/{name}-up.txt"))
            .ok()
            .and_then(|t| {
                let v: Vec<f64> = t.split_whitespace().filter_map(|x| x.parse().ok()).collect();
                (v.len() == 3).then(|| DVec3::new(v[0], v[1], v[2]))
            })
            .unwrap_or_else(|| find_frame(&mesh, &FrameOptions::default()).up);
        let options = FieldOptions {
            density: Density::TargetQuads(std::env::var("TARGET").ok().and_then(|t| t.parse().ok()).unwrap_or(5_000)),
            up,
            drop_nonmanifold: true,
            fit_iterations: std::env::var("FIT_IT")
                .ok()
                .and_then(|t| t.parse().ok())
                .unwrap_or(edgelit::mesh::quad::field::fit::FIT_ITERATIONS),
            fit_spring: std::env::var("FIT_SPRING")
                .ok()
                .and_then(|t| t.parse().ok())
                .unwrap_or(edgelit::mesh::quad::field::fit::FIT_SPRING),
            finest_position_sweeps: std::env::var("FPS")
                .ok()
                .and_then(|t| t.parse().ok())
                .unwrap_or(FieldOptions::default().finest_position_sweeps),
            ..FieldOptions::default()
        };
        let t = std::time::Instant::now();
        let r = field_quads(&mesh, &options).expect("field");
        let secs = t.elapsed().as_secs_f64();
        let rep = &r.report;
        println!(
            "{name}: {} faces -> {} quads {secs:.3} s; singular {}, regular {:.3}, coverage {:.4}, polygons {:?}, pairs {}, dropped {}",
            mesh.faces.len(), rep.quads, rep.singularities, rep.regular_fraction, rep.coverage, rep.polygons,
            rep.triangle_pairs, rep.loops_dropped
        );
        if let Ok(out) = std::env::var("EDGELIT_DIAG_OUT") {
            let file = format!("{out}/{name}-field.obj");
            let mut w = std::io::BufWriter::new(std::fs::File::create(&file).unwrap());
            edgelit::mesh::obj::write_obj(&mut w, &r.mesh.points, &r.mesh.quads).unwrap();
        }
        {
            let mut uses: HashMap<(u32, u32), u32> = HashMap::new();
            for q in &r.mesh.quads {
                for k in 0..4 {
                    let (a, b) = (q[k], q[(k + 1) % 4]);
                    *uses.entry((a.min(b), a.max(b))).or_insert(0) += 1;
                }
            }
            let n = r.mesh.points.len();
            let mut val = vec![0usize; n];
            let mut border = vec![false; n];
            let mut nb: Vec<Vec<u32>> = vec![Vec::new(); n];
            for (&(a, b), &k) in &uses {
                val[a as usize] += 1;
                val[b as usize] += 1;
                nb[a as usize].push(b);
                nb[b as usize].push(a);
                if k == 1 {
                    border[a as usize] = true;
                    border[b as usize] = true;
                }
            }
            let mut by = std::collections::BTreeMap::new();
            for v in 0..n {
                if val[v] > 0 && !border[v] && val[v] != 4 {
                    let near = nb[v].iter().any(|&w| border[w as usize]);
                    *by.entry((val[v], near)).or_insert(0) += 1;
                }
            }
            println!("  singular by (valence, next to the border): {by:?}");
        }
        let tris: Vec<[u32; 3]> = r.mesh.quads.iter().flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]]).collect();
        let qm = Mesh::new(r.mesh.points.clone(), tris);
        let (lo, hi) = mesh.bounds().unwrap();
        let (lo2, hi2) = qm.bounds().unwrap();
        let grid = TriangleGrid::build(&qm, lo.min(lo2).as_dvec3(), hi.max(hi2).as_dvec3());
        let s = rep.spacing_mm;
        let total = mesh.surface_area();
        let mut uncovered = vec![false; mesh.faces.len()];
        let mut area = vec![0.0; mesh.faces.len()];
        for (i, u) in uncovered.iter_mut().enumerate() {
            let [a, b, c] = mesh.corners(i).map(|p| p.as_dvec3());
            area[i] = 0.5 * (b - a).cross(c - a).length();
            let centre = (a + b + c) / 3.0;
            *u = grid.nearest_beyond(centre, (0.5 * s) * (0.5 * s)).is_some();
        }
        // Edges -> faces.
        let mut by_edge: HashMap<(u32, u32), Vec<usize>> = HashMap::new();
        for (i, f) in mesh.faces.iter().enumerate() {
            for k in 0..3 {
                let (a, b) = (f[k], f[(k + 1) % 3]);
                by_edge.entry((a.min(b), a.max(b))).or_default().push(i);
            }
        }
        let mut border_face = vec![false; mesh.faces.len()];
        for fs in by_edge.values() {
            if fs.len() == 1 {
                border_face[fs[0]] = true;
            }
        }
        let border_area: f64 = (0..mesh.faces.len()).filter(|&i| border_face[i]).map(|i| area[i]).sum();
        let mut seen = vec![false; mesh.faces.len()];
        let mut patches: Vec<(f64, usize, bool, DVec3)> = Vec::new();
        for start in 0..mesh.faces.len() {
            if !uncovered[start] || seen[start] {
                continue;
            }
            let mut stack = vec![start];
            seen[start] = true;
            let (mut a, mut n, mut rim, mut c) = (0.0, 0, false, DVec3::ZERO);
            while let Some(f) = stack.pop() {
                a += area[f];
                n += 1;
                rim |= border_face[f];
                c += mesh.corners(f)[0].as_dvec3();
                let fv = mesh.faces[f];
                for k in 0..3 {
                    let (x, y) = (fv[k], fv[(k + 1) % 3]);
                    for &g in &by_edge[&(x.min(y), x.max(y))] {
                        if uncovered[g] && !seen[g] {
                            seen[g] = true;
                            stack.push(g);
                        }
                    }
                }
            }
            patches.push((a, n, rim, c / n as f64));
        }
        patches.sort_by(|x, y| y.0.total_cmp(&x.0));
        let un: f64 = patches.iter().map(|p| p.0).sum();
        let un_rim: f64 = patches.iter().filter(|p| p.2).map(|p| p.0).sum();
        let cell = (2.0 * s) * (2.0 * s);
        println!(
            "  spacing {s:.3}; uncovered {:.4} of the area ({} patches; {:.4} in patches on the rim; border-triangle area {:.4}); covered-but-flattened deficit {:.4}",
            un / total, patches.len(), un_rim / total, border_area / total, 1.0 - rep.coverage - un / total
        );
        let mut sizes = [0usize; 5];
        for p in &patches {
            let cells = p.0 / cell;
            sizes[if cells < 0.25 {
                0
            } else if cells < 1.0 {
                1
            } else if cells < 4.0 {
                2
            } else if cells < 16.0 {
                3
            } else {
                4
            }] += 1;
        }
        println!("  patches by size in 2x cells [<1/4, <1, <4, <16, >=16]: {sizes:?}");
        for p in patches.iter().take(8) {
            println!(
                "    {:.4} of area ({:.1} cells, {} tris){} at {:.1},{:.1},{:.1}",
                p.0 / total,
                p.0 / cell,
                p.1,
                if p.2 { " RIM" } else { "" },
                p.3.x,
                p.3.y,
                p.3.z
            );
        }
    }
}
