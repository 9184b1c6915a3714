//! The candidate views' sheet made cheaply (src/view/candidates.rs): the real plate reused for
//! its own view, the other candidates drawn as thumbnails at the sheet's resolution
//! (src/view/thumbnail.rs), and the sheet still drawn for every candidate.

use edgelit::mesh::demo::{demo_scan, DemoOptions};
use edgelit::pipeline::{mesh_stages, MeshStageOptions};
use edgelit::view::candidates::{candidate_views, candidate_views_reusing, save_views_sheet};
use edgelit::view::lines::Style;
use edgelit::view::{make_pattern, PatternOptions};

/// `run`'s sheet: the candidate seen from the real plate's view is that plate (its fine hidden
/// lines, its kerf-offset cut), the others are the sheet's own pictures, the same as `views`
/// makes them, and every view of `views` is there in the same order.
#[test]
fn the_real_plate_stands_for_its_own_view_on_the_sheet() {
    let (scan, _) = demo_scan(&DemoOptions { triangles: 20_000, seed: 5 });
    let stages = mesh_stages(scan, &MeshStageOptions::default()).unwrap();
    let options = PatternOptions { subject: Some(stages.frame.clone()), ..PatternOptions::default() };
    let (plate, report) = make_pattern(&stages.quads, &stages.triangles, &options).unwrap();
    assert!(report.recall.contour_recall.is_some() || report.recall.contour_mm == 0.0);

    let alone = candidate_views(&stages.quads, &stages.triangles, &options).unwrap();
    let reusing = candidate_views_reusing(&stages.quads, &stages.triangles, &options, Some((&plate, &report))).unwrap();
    let names = |v: &[edgelit::view::candidates::CandidateView]| v.iter().map(|c| c.name.clone()).collect::<Vec<_>>();
    assert_eq!(names(&alone), names(&reusing));
    assert!(alone.len() >= 7, "{:?}", names(&alone));

    let same_view: Vec<usize> = (0..reusing.len())
        .filter(|&i| {
            glam::DVec3::from_array(reusing[i].view_dir).dot(glam::DVec3::from_array(report.view_dir)) > 1.0 - 1e-9
        })
        .collect();
    assert_eq!(same_view.len(), 1, "one candidate has the plate's view: {:?}", names(&reusing));
    let k = same_view[0];
    assert!(reusing[k].chosen, "the plate's view is the automatic choice");
    assert_eq!(reusing[k].pattern, plate, "the plate itself, not a sheet copy");
    assert_ne!(alone[k].pattern, plate, "views alone makes its own coarser picture");
    for i in (0..reusing.len()).filter(|&i| i != k) {
        assert_eq!(reusing[i].pattern, alone[i].pattern, "{}", reusing[i].name);
        assert_eq!(reusing[i].score, alone[i].score, "{}", reusing[i].name);
    }

    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("views.png");
    save_views_sheet(&png, &reusing, options.plate_mm).unwrap();
    assert!(std::fs::metadata(&png).unwrap().len() > 10_000);
}

/// A thumbnail is the plate's view drawn at the sheet's resolution: the same view and up, the
/// cut and its tab where the exact vector outline puts them (to about a sheet pixel), and about
/// as much engraving (the same lines against a coarser depth buffer), on the demo bust. In the
/// grid style within 10%; in the default slices style the thumbnail skips the plate's finishing
/// of style lines (they give way along the silhouette, crumbs are dropped), so it draws more:
/// 1.35 times the plate's length on the demo's front, and it is held to within 1.5 times.
#[test]
fn a_thumbnail_draws_the_plates_own_view_outline_and_lines() {
    let (scan, _) = demo_scan(&DemoOptions { triangles: 20_000, seed: 5 });
    let stages = mesh_stages(scan, &MeshStageOptions::default()).unwrap();
    for (style, low, high) in [(Style::Grid, 0.9, 1.1), (Style::Slices, 0.9, 1.5)] {
        let mut options = PatternOptions { subject: Some(stages.frame.clone()), ..PatternOptions::default() };
        options.lines.style = style;
        check_thumbnails(&stages, &options, low, high);
    }
}

fn check_thumbnails(stages: &edgelit::pipeline::MeshStages, options: &PatternOptions, low: f64, high: f64) {
    let views = candidate_views(&stages.quads, &stages.triangles, options).unwrap();
    for name in ["front", "three-quarter-left", "right", "back"] {
        let v = views.iter().find(|v| v.name == name).unwrap();
        let mut o = options.clone();
        o.view = edgelit::view::orient::parse_view(name).unwrap();
        let (plate, report) = make_pattern(&stages.quads, &stages.triangles, &o).unwrap();
        let dot = |a: [f64; 3], b: [f64; 3]| glam::DVec3::from_array(a).dot(glam::DVec3::from_array(b));
        assert!(dot(v.view_dir, report.view_dir) > 1.0 - 1e-9 && dot(v.up_dir, report.up_dir) > 1.0 - 1e-9, "{name}");
        // The real cut is offset by half the 0.2 mm kerf; a sheet pixel is 0.77 mm.
        let (b, c) = (v.pattern.cut[0].points.clone(), plate.cut[0].points.clone());
        let (b, c) = (edgelit::pattern::bounds_of(b).unwrap(), edgelit::pattern::bounds_of(c).unwrap());
        for k in 0..4 {
            assert!((b[k] - c[k]).abs() < 1.0, "{name}: cut box {b:?} vs the plate's {c:?}");
        }
        let (t, u) = (v.tab_mm.unwrap(), report.tab_mm.unwrap());
        for k in 0..4 {
            assert!((t[k] - u[k]).abs() < 1.0, "{name}: tab {t:?} vs the plate's {u:?}");
        }
        let length = |p: &edgelit::pattern::Pattern| p.engrave.iter().map(|l| l.length()).sum::<f64>();
        let (ours, theirs) = (length(&v.pattern), length(&plate));
        let ratio = ours / theirs;
        assert!((low..high).contains(&ratio), "{name}: engraved {ours:.0} mm vs the plate's {theirs:.0} mm");
    }
}
