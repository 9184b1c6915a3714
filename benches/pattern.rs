//! Pattern stage benchmark (release): `cargo bench --bench pattern`.
//!
//! Prints the time of `view::make_pattern` (view search, fit, silhouette union, outline, depth
//! buffer, hidden lines, clip) after the mesh stages, on a generated 20,000-triangle bust
//! (`mesh::demo`) and on the six real scans (when present) after the mesh stages as `run` runs
//! them, with the split into its parts. Also the lamp preview render.
//!
//! Figure to meet (issue [pattern]): scan-to-SVG for a 20,000-triangle mesh at most 0.15 s after
//! the mesh stages.
//!
//! Issue [lines]: each style's `make_pattern` (hidden lines, contours, de-duplication, recall) at
//! most 0.3 s after the mesh stages, and the contours with their hidden-line removal at most
//! 0.1 s (`lines_seconds` of the grid style: contour extraction, visibility, merges), on the
//! 20k demo bust and on each of the six scans' meshes as `edgelit run` builds them (fusion when
//! the scan needs it, simplified to 20,000 faces); recorded as JSON (benches/support/record.rs).

#[path = "support/record.rs"]
mod record;
#[path = "../tests/support/scans.rs"]
mod scans;
#[path = "support/timing.rs"]
mod timing;
use timing::median;

use edgelit::mesh::load::{load_mesh, LoadOptions};
use edgelit::mesh::Mesh;
use edgelit::pattern::to_svg_string;
use edgelit::pipeline::{mesh_stages, MeshStageOptions};
use edgelit::preview::{render_lamp, LampOptions};
use edgelit::view::lines::Style;
use edgelit::view::{make_pattern, PatternOptions};
use std::time::Instant;

fn bench(rec: &mut record::Record, name: &str, scan: Mesh) {
    let faces_in = scan.faces.len();
    let t = Instant::now();
    // As `edgelit run` builds the mesh: fusion when needed, no Hausdorff measurement.
    let mut stage_options = MeshStageOptions::default();
    stage_options.fuse_options.hausdorff_samples = 0;
    let stages = mesh_stages(scan, &stage_options).expect("mesh stages");
    let stage_s = t.elapsed().as_secs_f64();
    let options = PatternOptions { subject: Some(stages.frame.clone()), ..PatternOptions::default() };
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
        let mut o = options.clone();
        o.lines.style = style;
        let (s, (_, r)) = median(5, || make_pattern(&stages.quads, &stages.triangles, &o).expect("pattern"));
        rec.add_with_limit(&format!("{name}/{} make_pattern seconds", style.name()), s, "s", 0.3);
        if style == Style::Grid {
            rec.add_with_limit(&format!("{name}/contours with hidden lines seconds"), r.lines_seconds, "s", 0.1);
        }
        rec.add(&format!("{name}/{} lines seconds", style.name()), r.lines_seconds, "s");
        rec.add(&format!("{name}/{} recall seconds", style.name()), r.recall_seconds, "s");
        if let Some(c) = r.recall.contour_recall {
            rec.add(&format!("{name}/{} contour_recall", style.name()), c, "share");
        }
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
    let mut rec = record::Record::new("pattern");
    let (demo, _) = edgelit::mesh::demo::demo_scan(&edgelit::mesh::demo::DemoOptions { triangles: 20_000, seed: 1 });
    bench(&mut rec, "demo-20k", demo);
    let Some(scans) = scans::scans_dir() else {
        println!("no scans folder: real-scan figures skipped");
        rec.finish();
        return;
    };
    for name in [
        "igea-head-269k",
        "nefertiti-bust-100k",
        "armadillo-346k",
        "bunny-69k",
        "face-rangemap-raw-166k",
        "happy-buddha-rawscans-1949k",
    ] {
        let path = scans.join(format!("{name}.stl"));
        if !path.exists() {
            continue;
        }
        let loaded = load_mesh(&path, &LoadOptions::default()).expect("load");
        // The scan as it is: the mesh stages simplify it to 20,000 faces as `run` does.
        bench(&mut rec, name, loaded.mesh);
    }
    rec.finish();
}
