//! The candidate views of a subject, for the operator to compare before anything is cut: the
//! plate of each named view ([`SHEET_VIEWS`]) made with the same options as the real one, scored
//! with the frame's view-quality measure ([`crate::mesh::frame::view_scores`]), ranked, and the
//! automatic choice marked. `edgelit views` draws them as a sheet; `run` writes that sheet beside
//! its preview.
//!
//! The pictures are small (about 1.3 px per plate mm), so each candidate is drawn at that
//! resolution from one depth buffer of the mesh ([`super::thumbnail`]): the plate's own lines
//! kept where they pass its depth test, the silhouette and the cut from its coverage mask, not
//! the exact vector outline and clip of the real plate. `run` hands in the real plate, which is
//! reused for the view it shows instead of being drawn again ([`candidate_views_reusing`]).

use super::orient::{Camera, ModelFrame, ViewChoice, NAMED_VIEWS};
use super::thumbnail::{thumbnail, Thumbnail, ThumbnailSurface};
use super::{choose_view, PatternOptions, PatternReport};
use crate::error::{Context, Result};
use crate::mesh::frame::{find_frame, view_scores, FrameOptions};
use crate::mesh::{Mesh, QuadMesh};
use crate::pattern::Pattern;
use crate::preview::{save_views_png, SheetCell};
use rayon::prelude::*;
use serde::Serialize;
use std::path::Path;

/// The named views on the sheet, each its `--view` value.
pub const SHEET_VIEWS: [&str; 7] =
    ["front", "three-quarter-left", "three-quarter-right", "left", "right", "back", "top"];

/// One candidate view; serialises to an entry of the `views` JSON.
#[derive(Debug, Clone, Serialize)]
pub struct CandidateView {
    /// The `--view` value that reproduces it.
    pub name: String,
    /// Unit direction from the subject toward the viewer (file coordinates).
    pub view_dir: [f64; 3],
    /// Unit direction that is up on the plate (file coordinates).
    pub up_dir: [f64; 3],
    /// The view-quality score (surface detail seen per unit of surface seen; higher is better).
    pub score: f64,
    /// Whether `--view auto` picks this view.
    pub chosen: bool,
    /// Its plate pattern.
    #[serde(skip)]
    pub pattern: Pattern,
    /// Its base tab on the plate (mm).
    #[serde(skip)]
    pub tab_mm: Option<[f64; 4]>,
}

/// The candidate views of `quads` / `triangles` under `options` (whose `view` is ignored; its
/// `roll` and `--axis` apply to every view), the automatic choice first, then best score first.
/// When `auto` is not one of the named views (a scan without a front), it is added as `auto`.
/// Each picture is a [`thumbnail`]. Errors as [`super::make_pattern`].
pub fn candidate_views(quads: &QuadMesh, triangles: &Mesh, options: &PatternOptions) -> Result<Vec<CandidateView>> {
    candidate_views_reusing(quads, triangles, options, None)
}

/// [`candidate_views`], given the real plate `made` (pattern and report, made from the same
/// meshes with the same `options` but its own view): the candidate seen from that plate's view
/// direction is that plate, not drawn again at the sheet's resolution.
pub fn candidate_views_reusing(
    quads: &QuadMesh,
    triangles: &Mesh,
    options: &PatternOptions,
    made: Option<(&Pattern, &PatternReport)>,
) -> Result<Vec<CandidateView>> {
    let mut options = options.clone();
    let subject = match options.subject.take() {
        Some(s) => s,
        None => find_frame(triangles, &FrameOptions::default()),
    };
    options.subject = Some(subject.clone());
    let base = ModelFrame::of_mesh(triangles, options.up, options.axis_tie_fraction)?;
    let auto = {
        let mut o = options.clone();
        o.view = ViewChoice::Auto;
        let (frame, view) = choose_view(quads, &base, &subject, &o);
        Camera::new(&frame, view).eye
    };
    let mut views: Vec<(String, ViewChoice)> = SHEET_VIEWS
        .iter()
        .map(|&name| {
            let &(_, az, el) = NAMED_VIEWS.iter().find(|v| v.0 == name).expect("a named view");
            (name.to_string(), ViewChoice::Subject { az, el })
        })
        .collect();
    let named_eye = |choice: ViewChoice| {
        let mut o = options.clone();
        o.view = choice;
        let (frame, view) = choose_view(quads, &base, &subject, &o);
        Camera::new(&frame, view).eye
    };
    if views.iter().all(|(_, c)| named_eye(*c).dot(auto) < 1.0 - 1e-9) {
        views.insert(0, ("auto".to_string(), ViewChoice::Auto));
    }
    // The real plate stands for the one candidate seen from its view direction (the first such).
    let reused = made.and_then(|(pattern, report)| {
        let eye = glam::DVec3::from_array(report.view_dir);
        views.iter().position(|(_, c)| named_eye(*c).dot(eye) > 1.0 - 1e-9).map(|i| (i, pattern, report))
    });
    let surface = ThumbnailSurface::new(quads, triangles, &options);
    let made: Vec<Result<(String, Thumbnail)>> = views
        .par_iter()
        .enumerate()
        .map(|(i, (name, choice))| {
            if let Some((_, pattern, report)) = reused.filter(|r| r.0 == i) {
                let plate = Thumbnail {
                    pattern: pattern.clone(),
                    view_dir: report.view_dir,
                    up_dir: report.up_dir,
                    tab_mm: report.tab_mm,
                };
                return Ok((name.clone(), plate));
            }
            let mut o = options.clone();
            o.view = *choice;
            thumbnail(quads, triangles, &surface, &base, &subject, &o)
                .map(|t| (name.clone(), t))
                .context(format!("view {name}"))
        })
        .collect();
    let made: Vec<_> = made.into_iter().collect::<Result<_>>()?;
    let dirs: Vec<glam::DVec3> = made.iter().map(|(_, t)| glam::DVec3::from_array(t.view_dir)).collect();
    let scores = view_scores(triangles, &dirs, &FrameOptions::default());
    let mut chosen_taken = false;
    let mut out: Vec<CandidateView> = made
        .into_iter()
        .zip(scores)
        .map(|((name, t), score)| {
            let chosen = !chosen_taken && glam::DVec3::from_array(t.view_dir).dot(auto) > 1.0 - 1e-6;
            chosen_taken |= chosen;
            CandidateView {
                name,
                view_dir: t.view_dir,
                up_dir: t.up_dir,
                score,
                chosen,
                pattern: t.pattern,
                tab_mm: t.tab_mm,
            }
        })
        .collect();
    // The automatic choice first (the frame's cues, symmetry and the face's detail, decided it;
    // the score alone ranks a bust's ragged cut top above its face), then by score.
    out.sort_by(|a, b| b.chosen.cmp(&a.chosen).then(b.score.total_cmp(&a.score)));
    Ok(out)
}

/// Writes the sheet of `views` (in their order) to `path` as PNG on a plate of `plate_mm`.
pub fn save_views_sheet(path: &Path, views: &[CandidateView], plate_mm: [f64; 2]) -> Result<()> {
    let labels: Vec<(String, String)> = views
        .iter()
        .enumerate()
        .map(|(rank, v)| {
            let second = format!("#{} score {:.4}{}", rank + 1, v.score, if v.chosen { " AUTO" } else { "" });
            (v.name.clone(), second)
        })
        .collect();
    let cells: Vec<SheetCell<'_>> = views
        .iter()
        .zip(&labels)
        .map(|(v, (a, b))| SheetCell {
            pattern: &v.pattern,
            tab: v.tab_mm,
            label: [a.as_str(), b.as_str()],
            chosen: v.chosen,
        })
        .collect();
    save_views_png(path, &cells, plate_mm)
}

/// The candidate views of a mesh file: [`crate::pipeline::load_pattern_input`] (a scan goes through the
/// mesh stages, which find its frame), then [`candidate_views`].
pub fn views_from_file(
    path: &Path,
    load: &crate::mesh::load::LoadOptions,
    options: &PatternOptions,
) -> Result<Vec<CandidateView>> {
    // As `pattern` and `run` fuse: the voxel from this plate, no Hausdorff measurement (it reads
    // the whole scan again and the sheet does not report it).
    let mut stages = crate::pipeline::MeshStageOptions::default();
    stages.fuse_options.plate_mm = options.plate_mm;
    stages.fuse_options.hausdorff_samples = 0;
    if let Some(up) = options.up {
        stages.quad.axis = crate::mesh::quad::AxisChoice::Given(up);
    }
    let mut input = crate::pipeline::load_pattern_input(path, load, &stages)?;
    crate::pipeline::use_style_quads(&mut input, options.lines.style, &stages.quad)?;
    let mut options = options.clone();
    if input.kind == "quad-obj" {
        options.hidden.chord_factor = 0.0;
    }
    if options.subject.is_none() {
        options.subject = input.frame.clone();
    }
    candidate_views(&input.quads, &input.triangles, &options).context(path.display())
}
