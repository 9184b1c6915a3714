//! Pattern stage benchmark (release): `cargo bench --bench pattern`.
//!
//! Prints the time of `view::make_pattern` (view search, fit, silhouette union, outline, depth
//! buffer, hidden lines, clip) after the mesh stages, on a generated 20,000-triangle bust
//! (`mesh::demo`) and on the real scans (when present) after a ~20k-face vertex-clustering
//! decimation, with the split into its parts. Also the lamp preview render.
//!
//! Figure to meet (issue [pattern]): scan-to-SVG for a 20,000-triangle mesh at most 0.15 s after
//! the mesh stages.

#[path = "../tests/support/cluster_decimate.rs"]
mod cluster_decimate;
#[path = "../tests/support/scans.rs"]
mod scans;
#[path = "support/timing.rs"]
mod timing;
use timing::median;

use edgelit::mesh::load::{load_mesh, LoadOptions};
use edgelit::mesh::Mesh;
use edgelit::pattern::to_svg_string;
use edgelit::preview::{render_lamp, LampOptions};
use edgelit::view::lines::Style;
use edgelit::view::{make_pattern, mesh_stages, MeshStageOptions, PatternOptions};
use std::time::Instant;

fn bench(name: &str, scan: Mesh) {
    let faces_in = scan.faces.len();
    let t = Instant::now();
    let stages = mesh_stages(scan, &MeshStageOptions::default()).expect("mesh stages");
    let stage_s = t.elapsed().as_secs_f64();
    let options = PatternOptions::default();
    let (pattern_s, (pattern, report)) =
        median(7, || make_pattern(&stages.quads, &stages.triangles, &options).expect("pattern"));
    let (svg_s, svg) = median(7, || to_svg_string(&pattern, options.plate_mm));
    let (png_s, _) =
        median(3, || render_lamp(&pattern, options.plate_mm, report.tab_mm, &LampOptions::default()).unwrap());
    println!(
        "{name}: {faces_in} triangles ({} after repair), {} quads; mesh stages {stage_s:.3} s (repair + quad, not timed below)\n  \
         make_pattern {pattern_s:.4} s + SVG text {svg_s:.4} s ({} bytes) = scan-to-SVG {:.4} s after the mesh stages \
         (target <= 0.15 s)\n  view {:?}, {} engrave segments, {:.0} mm engraved, {:.0} mm hidden removed, depth buffer {}x{}; \
         preview PNG render {png_s:.3} s",
        stages.triangles.faces.len(),
        stages.quads.quads.len(),
        svg.len(),
        pattern_s + svg_s,
        report.view,
        report.engrave_segments,
        report.engrave_mm,
        report.hidden_removed_mm,
        report.depth_pixels[0],
        report.depth_pixels[1],
    );
    // Issue [lines]: each style's pattern (target <= 0.3 s) and the contours with their
    // hidden-line removal (`lines_seconds` of the grid style; target <= 0.1 s), recall measured.
    for style in Style::ALL {
        let mut o = PatternOptions::default();
        o.lines.style = style;
        let (s, (_, r)) = median(5, || make_pattern(&stages.quads, &stages.triangles, &o).expect("pattern"));
        println!(
            "  style {:6}: make_pattern {s:.4} s (target <= 0.3 s), of which lines {:.4} s and recall {:.4} s; \
             contour_recall {:?} of {:.0} mm, silhouette {:?}",
            style.name(),
            r.lines_seconds,
            r.recall_seconds,
            r.recall.contour_recall,
            r.recall.contour_mm,
            r.recall.silhouette_recall,
        );
    }
}

fn main() {
    edgelit::alloc::keep_freed_memory();
    let (demo, _) = edgelit::mesh::demo::demo_scan(&edgelit::mesh::demo::DemoOptions { triangles: 20_000, seed: 1 });
    bench("demo bust (generated)", demo);
    let Some(scans) = scans::scans_dir() else {
        println!("no scans folder: real-scan figures skipped");
        return;
    };
    for name in ["igea-head-269k", "nefertiti-bust-100k", "armadillo-346k", "bunny-69k"] {
        let path = scans.join(format!("{name}.stl"));
        if !path.exists() {
            continue;
        }
        let loaded = load_mesh(&path, &LoadOptions::default()).expect("load");
        bench(&format!("{name} at ~20k"), cluster_decimate::decimate_to(&loaded.mesh, 20_000));
    }
}
