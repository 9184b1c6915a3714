//! The candidate views' sheet made cheaply (src/view/candidates.rs): the real plate reused for
//! its own view, the other candidates made with the sheet's options and without recall figures,
//! and the sheet still drawn for every candidate.

use edgelit::mesh::demo::{demo_scan, DemoOptions};
use edgelit::view::candidates::{candidate_views, candidate_views_reusing, save_views_sheet, sheet_options};
use edgelit::view::{make_pattern, mesh_stages, MeshStageOptions, PatternOptions};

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

/// The sheet's options differ from the plate's only where a sheet pixel (0.8 mm) cannot tell:
/// the depth pixel, the kerf, the round joins; the view, the plate, the style and the lines are
/// those of the plate.
#[test]
fn sheet_options_keep_what_the_picture_shows() {
    let mut options = PatternOptions::default();
    options.lines.spacing_mm = 4.0;
    options.roll_deg = 10.0;
    let sheet = sheet_options(&options);
    assert_eq!(sheet.hidden.pixel_mm, 0.8);
    assert_eq!(sheet.outline.kerf_mm, 0.0);
    assert!(sheet.outline.arc_step > options.outline.arc_step);
    assert_eq!(sheet.lines, options.lines);
    assert_eq!(sheet.outline.offset_mm, options.outline.offset_mm);
    assert_eq!(sheet.outline.base_tab_mm, options.outline.base_tab_mm);
    assert_eq!((sheet.plate_mm, sheet.margin_mm, sheet.roll_deg), (options.plate_mm, options.margin_mm, 10.0));
    assert_eq!(sheet.hidden.mode, options.hidden.mode);
}
