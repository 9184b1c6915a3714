//! 3D → 2D: the plate pattern from the quad wireframe (paper §IV steps 5–6).
//!
//! [`make_pattern`] is the whole stage: choose the view ([`orient`]), fit the projection to the
//! plate, build the cut outline with its LED-base tab ([`mod@outline`]), project the quad edges and
//! remove the hidden parts against the triangle mesh ([`project`]), clip the engraving to the
//! silhouette, centre on the plate and optionally mirror. [`mesh_stages`] and
//! [`load_pattern_input`] bring a scan or a quad OBJ to its inputs.
//!
//! Plate coordinates are those of [`crate::pattern`]: mm, x right, y down, origin at the plate's
//! top-left corner; the tab is at the bottom.

pub mod candidates;
pub mod lines;
pub mod orient;
pub mod outline;
pub mod project;
pub mod thumbnail;

use self::lines::recall::{measure, Recall, RecallOptions};
use self::lines::{LineInputs, LinesOptions, Style};
use self::orient::{auto_view, AutoViewOptions, Camera, ModelFrame, ViewAngles, ViewChoice};
use self::outline::{clip_paths_to_region, clip_to_region, outline, silhouette, OutlineOptions};
use self::project::{
    project_triangles, visible_edges, DepthBuffer, HiddenMode, HiddenOptions, ProjectedEdges, Projection, Projector,
};
use crate::error::{Context, Error, Result};
use crate::mesh::frame::{find_frame, FrameOptions, SubjectFrame};
use crate::mesh::fuse::{fuse, needs_fusion, FuseNeed, FuseOptions, FuseReport};
use crate::mesh::load::{load_mesh, read_input_file, LoadOptions};
use crate::mesh::obj::parse_obj;
use crate::mesh::quad::{quadrangulate, AxisChoice, GridChoice, QuadOptions, QuadReport, WrapKind};
use crate::mesh::repair::{repair, RepairOptions, RepairReport};
use crate::mesh::simplify::{simplify, Goal, Method, SimplifyOptions, SimplifyReport};
use crate::mesh::{Mesh, QuadMesh};
use crate::pattern::{bounds_of, Pattern, Polyline};
use glam::{DVec2, DVec3};
use serde::Serialize;
use std::path::Path;
use std::time::Instant;

/// Everything [`make_pattern`] can be told; `Default` is the defaults.
#[derive(Debug, Clone, PartialEq)]
pub struct PatternOptions {
    /// The view direction (default auto).
    pub view: ViewChoice,
    /// Counter-clockwise turn of the picture on the plate (degrees).
    pub roll_deg: f64,
    /// The guide axis, vertical on the plate (`None`: the principal axis, as the quad stage).
    pub up: Option<DVec3>,
    /// When the two largest principal extents differ by less than this fraction, the longest
    /// bounding-box axis is the guide axis (as [`QuadOptions::axis_tie_fraction`], 0.30).
    pub axis_tie_fraction: f64,
    /// The search of the auto view.
    pub auto_view: AutoViewOptions,
    /// Orthographic (default) or perspective.
    pub projection: Projection,
    /// Hidden-line removal.
    pub hidden: HiddenOptions,
    /// Also engrave the outer silhouette, just inside the cut (default on).
    pub silhouette: bool,
    /// The line style and accents ([`lines`]).
    pub lines: LinesOptions,
    /// The cut outline and tab.
    pub outline: OutlineOptions,
    /// Plate `[width, height]` in mm (150 × 200).
    pub plate_mm: [f64; 2],
    /// Nothing within this distance of the plate edge (5 mm).
    pub margin_mm: f64,
    /// Plate mm per model mm; `None` fits the plate.
    pub scale: Option<f64>,
    /// Mirror in x, for engraving the back face.
    pub mirror: bool,
    /// The subject's frame when the mesh stages found it already (`None`: [`make_pattern`]
    /// finds it on the triangle mesh).
    pub subject: Option<SubjectFrame>,
}

impl Default for PatternOptions {
    fn default() -> Self {
        Self {
            view: ViewChoice::Auto,
            roll_deg: 0.0,
            up: None,
            axis_tie_fraction: QuadOptions::default().axis_tie_fraction,
            auto_view: AutoViewOptions::default(),
            projection: Projection::Orthographic,
            hidden: HiddenOptions::default(),
            silhouette: true,
            lines: LinesOptions::default(),
            outline: OutlineOptions::default(),
            plate_mm: [150.0, 200.0],
            margin_mm: 5.0,
            scale: None,
            mirror: false,
            subject: None,
        }
    }
}

impl PatternOptions {
    /// Checks every value (finite, positive where it must be, the tab fits the plate).
    pub fn validate(&self) -> Result<()> {
        self.outline.validate()?;
        self.lines.validate()?;
        let [pw, ph] = self.plate_mm;
        if !(pw.is_finite() && ph.is_finite() && pw > 0.0 && ph > 0.0) {
            return Err(Error::input(format!("--plate {pw}x{ph}: width and height must be > 0 mm")));
        }
        if !self.margin_mm.is_finite() || self.margin_mm < 0.0 || 2.0 * self.margin_mm >= pw.min(ph) {
            return Err(Error::input(format!(
                "--margin {}: must be ≥ 0 and leave room on the {pw}x{ph} mm plate",
                self.margin_mm
            )));
        }
        if let Some(s) = self.scale {
            if !s.is_finite() || s <= 0.0 {
                return Err(Error::input(format!("--scale must be > 0 (plate mm per model mm), got {s}")));
            }
        }
        if !self.roll_deg.is_finite() {
            return Err(Error::input("--roll must be a finite number of degrees"));
        }
        let h = &self.hidden;
        let positive = |x: f64| x.is_finite() && x > 0.0;
        if !positive(h.pixel_mm) || h.pixel_mm > 1.0 {
            return Err(Error::input(format!("view: the depth pixel must be in (0, 1] mm, got {}", h.pixel_mm)));
        }
        if ![h.depth_tolerance_mm, h.chord_factor, h.slope_pixels, h.max_slope_offset_mm, h.min_piece_mm]
            .iter()
            .all(|x| x.is_finite() && *x >= 0.0)
        {
            return Err(Error::input("view: hidden-line tolerances must be finite and ≥ 0"));
        }
        let o = &self.outline;
        let [tw, th] = o.base_tab_mm;
        let (aw, ah) = (pw - 2.0 * self.margin_mm, ph - 2.0 * self.margin_mm);
        if tw + o.kerf_mm > aw || th + o.kerf_mm + 2.0 * o.offset_mm.max(0.0) >= ah {
            return Err(Error::input(format!(
                "--plate {pw}x{ph}: the plate is smaller than the base tab {tw}x{th} mm with its outline \
                 (inside the {} mm margin there are {aw}x{ah} mm)",
                self.margin_mm
            )));
        }
        Ok(())
    }
}

/// The model → plate mapping of a pattern (for tests and later stages).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlateTransform {
    /// Model → view coordinates.
    pub projector: Projector,
    /// Added to view coordinates to land on the plate (before mirroring).
    pub offset: DVec2,
    /// The plate width when mirrored (`x → width − x`), else `None`.
    pub mirror_width: Option<f64>,
}

impl PlateTransform {
    /// Plate position of view point `v`.
    pub fn view_to_plate(&self, v: DVec2) -> DVec2 {
        let p = v + self.offset;
        match self.mirror_width {
            Some(w) => DVec2::new(w - p.x, p.y),
            None => p,
        }
    }

    /// Plate position of model point `p`.
    pub fn model_to_plate(&self, p: DVec3) -> DVec2 {
        self.view_to_plate(self.projector.project(p).0)
    }
}

/// What [`make_pattern`] did; serialises to the `pattern --json` report.
#[derive(Debug, Clone, Serialize)]
pub struct PatternReport {
    /// `[az, el, roll]` in degrees.
    pub view: [f64; 3],
    /// `ortho` or `persp`.
    pub projection: &'static str,
    /// Quads of the input wireframe.
    pub quads_in: usize,
    /// Distinct quad edges projected.
    pub edges: usize,
    /// Straight engrave segments written.
    pub engrave_segments: usize,
    /// Engraved length (mm).
    pub engrave_mm: f64,
    /// Projected length taken out by hidden-line removal (mm).
    pub hidden_removed_mm: f64,
    /// Cut contours (1).
    pub cut_contours: usize,
    /// Cut length (mm, the kerf-compensated path).
    pub cut_mm: f64,
    /// `[width, height]` of the plate (mm).
    pub plate_mm: [f64; 2],
    /// Plate mm per model mm.
    pub scale: f64,
    /// `[xmin, ymin, xmax, ymax]` of everything on the plate (mm).
    pub bounds_mm: [f64; 4],
    /// `[xmin, ymin, xmax, ymax]` of the base tab on the plate, if any (mm).
    pub tab_mm: Option<[f64; 4]>,
    /// Silhouette pieces dropped (under the minimum area), with their engraving.
    pub dropped_pieces: usize,
    /// Bridges added to join separate pieces.
    pub bridges: usize,
    /// The guide axis (model), vertical on the plate.
    pub up_axis: [f64; 3],
    /// Unit direction from the subject toward the viewer (file coordinates).
    pub view_dir: [f64; 3],
    /// Unit direction that is up on the plate (file coordinates; turned by `--roll`).
    pub up_dir: [f64; 3],
    /// How the subject's front was found ([`SubjectFrame::front_source`]).
    pub front_source: &'static str,
    /// How the subject's up was found ([`SubjectFrame::up_source`]; `given` for `--axis`).
    pub up_source: &'static str,
    /// Mean mirror distance of the subject's best mirror plane over its diagonal.
    pub symmetry_error: f64,
    /// How clear the frame was, 0 to 1.
    pub confidence: f64,
    /// What the operator should know about the view (e.g. a scan without a front).
    pub warnings: Vec<String>,
    /// Depth-buffer size in pixels `[w, h]` (`[0, 0]` with hidden lines kept).
    pub depth_pixels: [usize; 2],
    /// The line style (`grid`, `slices`, `depth`).
    pub style: &'static str,
    /// The accents drawn (`contours,creases,suggestive`, or `none`).
    pub lines: String,
    /// Line pitch of the `slices` and `depth` styles (mm).
    pub spacing_mm: f64,
    /// Visible length of the `slices` / `depth` lines (mm; 0 for the grid).
    pub style_mm: f64,
    /// Engraved length of the occluding contours after merging with the style lines (mm).
    pub contour_engraved_mm: f64,
    /// Engraved length of the creases (mm).
    pub crease_mm: f64,
    /// Engraved length of the suggestive contours (mm).
    pub suggestive_mm: f64,
    /// `contour_recall`, `contour_mm`, `silhouette_recall`, `silhouette_mm` (see [`lines::recall`]).
    #[serde(flatten)]
    pub recall: Recall,
    /// Wall time of the style lines and accents with their hidden-line removal (s).
    pub lines_seconds: f64,
    /// Wall time of measuring the recall figures (s; part of `seconds`).
    pub recall_seconds: f64,
    /// Wall time of the stage (s).
    pub seconds: f64,
    /// The model → plate mapping.
    #[serde(skip)]
    pub transform: PlateTransform,
}

/// The plate pattern of `quads` (the wireframe to engrave) with hidden lines tested against
/// `triangles` (the surface; for a quad OBJ, its quads split into triangles). See the module
/// docs. Errors (input): options out of range, a plate smaller than the tab, an empty
/// wireframe, a mesh seen edge-on, a given `--scale` that does not fit, a negative offset that
/// leaves nothing.
pub fn make_pattern(quads: &QuadMesh, triangles: &Mesh, options: &PatternOptions) -> Result<(Pattern, PatternReport)> {
    make_pattern_measured(quads, triangles, options, true)
}

/// [`make_pattern`], with the recall figures measured only when `measure_recall` is set: the
/// candidate views' small pictures ([`candidates`]) need none, and the measurement (a ray per
/// 0.2 mm of contour through a BVH of the mesh) is about a third of the stage. Without it the
/// report's `recall` figures are `None` / 0 and `recall_seconds` is 0.
pub(crate) fn make_pattern_measured(
    quads: &QuadMesh,
    triangles: &Mesh,
    options: &PatternOptions,
    measure_recall: bool,
) -> Result<(Pattern, PatternReport)> {
    let start = Instant::now();
    options.validate()?;
    if quads.quads.is_empty() {
        return Err(Error::input("pattern: the wireframe has no quads"));
    }
    let base = ModelFrame::of_mesh(triangles, options.up, options.axis_tie_fraction)?;
    let subject = match &options.subject {
        Some(s) => s.clone(),
        None => find_frame(triangles, &FrameOptions::default()),
    };
    let (frame, mut view) = choose_view(quads, &base, &subject, options);
    view.roll = options.roll_deg;
    let camera = Camera::new(&frame, view);
    let unit = Projector::new(camera, options.projection, 1.0)?;
    let model_bounds =
        bounds_of(triangles.faces.iter().flatten().map(|&v| unit.project(triangles.points[v as usize].as_dvec3()).0))
            .ok_or_else(|| Error::input("pattern: the triangle mesh has no faces"))?;
    let (w0, h0) = (model_bounds[2] - model_bounds[0], model_bounds[3] - model_bounds[1]);
    let tiny = 1e-9 * frame.radius.max(1e-9);
    if w0 <= tiny || h0 <= tiny {
        return Err(Error::input("pattern: the mesh is seen edge-on (no width or height); choose another --view"));
    }
    let o = &options.outline;
    let [pw, ph] = options.plate_mm;
    let (aw, ah) = (pw - 2.0 * options.margin_mm, ph - 2.0 * options.margin_mm);
    // What the outline adds around the silhouette, independent of the scale.
    let grow = 2.0 * (o.offset_mm.max(0.0) + o.clip_tolerance_mm + 0.01) + o.kerf_mm;
    let fit = ((aw - grow) / w0).min((ah - grow - o.base_tab_mm[1]) / h0);
    let mut scale = options.scale.unwrap_or(fit);
    if scale.is_nan() || scale <= 0.0 {
        return Err(Error::input(format!(
            "--plate {pw}x{ph}: no room for the object inside the margin, outline offset and tab"
        )));
    }
    let mut attempt = 0;
    let (projector, triangles_2d, sil, outl) = loop {
        let projector = unit.with_scale(scale);
        let triangles_2d = project_triangles(triangles, &projector);
        let sil = silhouette(&triangles_2d, o.min_piece_fraction)?;
        let outl = outline(&sil, o)?;
        let b = bounds_of(outl.cut.iter().copied()).expect("the outline has points");
        let (w, h) = (b[2] - b[0], b[3] - b[1]);
        if w <= aw + 1e-9 && h <= ah + 1e-9 {
            break (projector, triangles_2d, sil, outl);
        }
        if options.scale.is_some() {
            return Err(Error::input(format!(
                "--scale {scale}: the pattern is {w:.1} x {h:.1} mm but the plate has {aw:.1} x {ah:.1} mm inside \
                 the margin; use a smaller --scale or leave it out to fit the plate"
            )));
        }
        attempt += 1;
        if attempt > 6 {
            return Err(Error::other("pattern: could not fit the outline to the plate"));
        }
        scale *= 0.999 * (aw / w).min(ah / h);
    };

    let depth = match options.hidden.mode {
        HiddenMode::Remove => DepthBuffer::build(&triangles_2d, &options.hidden)?,
        HiddenMode::Keep => DepthBuffer::build(&[], &options.hidden)?,
    };
    drop(triangles_2d);
    let edges = match options.lines.style {
        Style::Grid | Style::Field => visible_edges(quads, &projector, &depth, &options.hidden),
        Style::Slices | Style::Depth => ProjectedEdges::default(),
    };
    let t_lines = Instant::now();
    let drawn = lines::draw(
        &LineInputs {
            triangles,
            projector: &projector,
            depth: &depth,
            hidden: &options.hidden,
            up: frame.up,
            silhouette: if options.silhouette { &sil.pieces } else { &[] },
            wireframe: &edges.segments,
        },
        &options.lines,
    )?;
    let lines_seconds = t_lines.elapsed().as_secs_f64();
    let depth = if options.hidden.mode == HiddenMode::Remove { depth.size() } else { (0, 0) };
    let mut engrave_view = clip_to_region(&edges.segments, &outl.engrave_region);
    engrave_view.extend(clip_paths_to_region(&drawn.style, &outl.engrave_region));
    engrave_view.extend(clip_paths_to_region(&drawn.accents, &outl.engrave_region));
    if options.silhouette {
        for piece in &sil.pieces {
            let mut closed = piece.clone();
            closed.push(piece[0]);
            engrave_view.push(closed);
        }
    }
    let t_recall = Instant::now();
    let recall = if measure_recall {
        measure(triangles, &projector, &sil.pieces, &engrave_view, &RecallOptions::default())
    } else {
        Recall { contour_recall: None, contour_mm: 0.0, silhouette_recall: None, silhouette_mm: 0.0 }
    };
    let recall_seconds = t_recall.elapsed().as_secs_f64();

    // Centre the cut path's box on the plate, then mirror.
    let b = bounds_of(outl.cut.iter().copied()).expect("the outline has points");
    let offset = DVec2::new(pw / 2.0 - (b[0] + b[2]) / 2.0, ph / 2.0 - (b[1] + b[3]) / 2.0);
    let transform = PlateTransform { projector, offset, mirror_width: options.mirror.then_some(pw) };
    let place = |v: DVec2| transform.view_to_plate(v);
    let engrave: Vec<Polyline> =
        engrave_view.into_iter().map(|line| Polyline::open(line.into_iter().map(place).collect())).collect();
    let cut = vec![Polyline::closed(outl.cut.iter().map(|&v| place(v)).collect())];
    let pattern = Pattern { engrave, cut };
    let tab_mm = outl.tab.map(|t| {
        let (a, c) = (place(DVec2::new(t[0], t[1])), place(DVec2::new(t[2], t[3])));
        [a.x.min(c.x), a.y.min(c.y), a.x.max(c.x), a.y.max(c.y)]
    });
    let report = PatternReport {
        view: [view.az, view.el, view.roll],
        projection: match options.projection {
            Projection::Orthographic => "ortho",
            Projection::Perspective { .. } => "persp",
        },
        quads_in: quads.quads.len(),
        edges: edges.edges,
        engrave_segments: pattern.engrave.iter().map(|p| p.segments().count()).sum(),
        engrave_mm: pattern.engrave.iter().map(Polyline::length).sum(),
        hidden_removed_mm: edges.total_mm - edges.visible_mm + drawn.hidden_removed_mm,
        cut_contours: pattern.cut.len(),
        cut_mm: pattern.cut.iter().map(Polyline::length).sum(),
        plate_mm: options.plate_mm,
        scale,
        bounds_mm: pattern.bounds().unwrap_or([0.0; 4]),
        tab_mm,
        dropped_pieces: sil.dropped,
        bridges: outl.bridges,
        up_axis: frame.up.to_array(),
        view_dir: camera.eye.to_array(),
        up_dir: camera.up.to_array(),
        front_source: subject.front_source,
        up_source: if options.up.is_some() { "given" } else { subject.up_source },
        symmetry_error: subject.symmetry_error,
        confidence: subject.confidence,
        warnings: subject.warning.iter().cloned().collect(),
        depth_pixels: [depth.0, depth.1],
        style: options.lines.style.name(),
        lines: options.lines.lines.names(),
        spacing_mm: options.lines.spacing_mm,
        style_mm: drawn.style_mm,
        contour_engraved_mm: drawn.contour_engraved_mm,
        crease_mm: drawn.crease_mm,
        suggestive_mm: drawn.suggestive_mm,
        recall,
        lines_seconds,
        recall_seconds,
        seconds: start.elapsed().as_secs_f64(),
        transform,
    };
    Ok((pattern, report))
}

/// The frame and the view (roll 0) of `options.view`: a named view or `auto` in the subject's
/// frame, `AZ,EL` in the file-axis frame; `auto` on a scan without a front searches the file-axis
/// frame for the view that shows most surface ([`auto_view`]).
pub fn choose_view(
    quads: &QuadMesh,
    base: &ModelFrame,
    subject: &SubjectFrame,
    options: &PatternOptions,
) -> (ModelFrame, ViewAngles) {
    let at = |az, el| ViewAngles { az, el, roll: 0.0 };
    match options.view {
        ViewChoice::Auto if subject.warning.is_some() => {
            let frame = ModelFrame::file_axes(base, subject, options.up);
            let view = auto_view(quads, &frame, &options.auto_view);
            (frame, view)
        }
        ViewChoice::Auto => (ModelFrame::of_subject(base, subject, options.up), at(0.0, 0.0)),
        ViewChoice::Subject { az, el } => (ModelFrame::of_subject(base, subject, options.up), at(az, el)),
        ViewChoice::Angles { az, el } => (ModelFrame::file_axes(base, subject, options.up), at(az, el)),
    }
}

/// Options of [`mesh_stages`].
#[derive(Debug, Clone, PartialEq)]
pub struct MeshStageOptions {
    /// Degenerate-triangle repair (defaults: 2°, 0.01 mm).
    pub repair: RepairOptions,
    /// Simplification before the quad conversion (default: the paper's edge-length merging to
    /// [`DEFAULT_FACES`] faces); `None` keeps the repaired scan as it is.
    pub simplify: Option<SimplifyOptions>,
    /// Quad conversion: default wrap, [`DEFAULT_QUADS`] quads.
    pub quad: QuadOptions,
    /// Volumetric fusion before repair (`--fuse`, default auto) and its options.
    pub fuse: FuseMode,
    /// Voxel, hole size and budget of the fusion.
    pub fuse_options: FuseOptions,
}

/// When [`mesh_stages`] fuses the scan first (`--fuse on|off|auto`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum FuseMode {
    /// Fuse when [`needs_fusion`] says the scan needs it (pieces or holes).
    #[default]
    Auto,
    /// Always fuse.
    On,
    /// Never fuse.
    Off,
}

/// Quads the scan-to-pattern path aims for (the issue: 2,500).
pub const DEFAULT_QUADS: u32 = 2_500;

/// Faces a scan is simplified to before the quad conversion (the paper's production run: ~20,000).
pub const DEFAULT_FACES: usize = 20_000;

impl Default for MeshStageOptions {
    fn default() -> Self {
        Self {
            repair: RepairOptions::default(),
            simplify: Some(SimplifyOptions::new(Method::Merge, Goal::TargetFaces(DEFAULT_FACES))),
            quad: QuadOptions { grid: GridChoice::TargetQuads(DEFAULT_QUADS), ..QuadOptions::default() },
            fuse: FuseMode::Auto,
            fuse_options: FuseOptions::default(),
        }
    }
}

/// The inputs of [`make_pattern`] made from a scan, with the stages' reports.
#[derive(Debug, Clone)]
pub struct MeshStages {
    /// The repaired and simplified triangle mesh: the surface the quads were projected onto and
    /// hidden lines are tested against.
    pub triangles: Mesh,
    /// The quad wireframe.
    pub quads: QuadMesh,
    /// What repair did.
    pub repair: RepairReport,
    /// What simplification did (`None` when it was skipped or the scan was already small enough).
    pub simplify: Option<SimplifyReport>,
    /// What the quad conversion did.
    pub quad: QuadReport,
    /// The subject's up and front, found on the simplified mesh.
    pub frame: SubjectFrame,
    /// What the fusion did (`None` when it did not run).
    pub fuse: Option<FuseReport>,
    /// The auto-mode verdict (`None` with `--fuse on|off`).
    pub fuse_need: Option<FuseNeed>,
    /// Wall time of each stage, seconds: `fuse`, `repair`, `simplify`, `frame`, `quad`.
    pub seconds: Vec<(&'static str, f64)>,
}

/// The mesh stages a scan goes through before [`make_pattern`]: fusion (by `options.fuse`; see
/// [`crate::mesh::fuse`]), repair, simplification to about
/// [`DEFAULT_FACES`] faces (skipped when the repaired scan is no larger), then the quad conversion
/// to about [`DEFAULT_QUADS`] quads. Errors name the stage.
pub fn mesh_stages(scan: Mesh, options: &MeshStageOptions) -> Result<MeshStages> {
    let t = Instant::now();
    let fuse_need = (options.fuse == FuseMode::Auto).then(|| needs_fusion(&scan));
    let (mut scan, fuse_report) = match (options.fuse, &fuse_need) {
        (FuseMode::On, _) | (FuseMode::Auto, Some(FuseNeed { fuse: true, .. })) => {
            let (fused, report) = fuse(&scan, &options.fuse_options).context("fuse")?;
            (fused, Some(report))
        }
        _ => (scan, None),
    };
    let fuse_seconds = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let repair_report = repair(&mut scan, &options.repair);
    let simplify_options = options.simplify.filter(|opts| needs_simplify(&scan, opts));
    let mut seconds = vec![("fuse", fuse_seconds), ("repair", t.elapsed().as_secs_f64())];
    let t = Instant::now();
    let (mesh, simplify_report) = match simplify_options {
        Some(opts) => {
            let (m, r) = simplify(&scan, &opts).context("simplify")?;
            (m, Some(r))
        }
        None => (scan, None),
    };
    seconds.push(("simplify", t.elapsed().as_secs_f64()));
    // The subject's frame: its up is the quad stage's guide axis unless one was given.
    let t = Instant::now();
    let frame = find_frame(&mesh, &FrameOptions::default());
    let mut quad_options = options.quad.clone();
    if quad_options.axis == AxisChoice::Auto && quad_options.wrap != WrapKind::Plane && frame.warning.is_none() {
        quad_options.axis = AxisChoice::Given(frame.up);
    }
    seconds.push(("frame", t.elapsed().as_secs_f64()));
    let t = Instant::now();
    let quad = quadrangulate(&mesh, &quad_options).context("quad")?;
    seconds.push(("quad", t.elapsed().as_secs_f64()));
    Ok(MeshStages {
        triangles: mesh,
        quads: quad.mesh,
        repair: repair_report,
        simplify: simplify_report,
        quad: quad.report,
        frame,
        fuse: fuse_report,
        fuse_need,
        seconds,
    })
}

/// The wireframe `--style field` draws (issue 23): the field method's quads of the scan's
/// surface ([`crate::mesh::quad::field`]) at the quad stage's count, aligned with principal
/// curvature where the surface is clearly anisotropic and with the subject's `up` elsewhere.
pub fn field_wireframe(triangles: &Mesh, up: DVec3, quad: &QuadOptions) -> Result<QuadMesh> {
    use crate::mesh::quad::field::{field_quads, Density, FieldOptions, MIN_TARGET_QUADS};
    let target = match quad.grid {
        GridChoice::TargetQuads(n) => n,
        GridChoice::Cells { u, v } => u.saturating_mul(v),
        GridChoice::Auto => DEFAULT_QUADS,
    };
    // The mesh stages' simplification can leave a few fins (edges of three triangles) on raw
    // scans: the field leaves those triangles out rather than refusing the scan.
    let options = FieldOptions {
        density: Density::TargetQuads(target.max(MIN_TARGET_QUADS)),
        up,
        drop_nonmanifold: true,
        ..FieldOptions::default()
    };
    Ok(field_quads(triangles, &options).context("quad (field)")?.mesh)
}

/// For `--style field` on a scan, swaps the grid's quads of `input` for [`field_wireframe`]'s.
pub fn use_style_quads(input: &mut PatternInput, style: Style, quad: &QuadOptions) -> Result<()> {
    if style == Style::Field && input.kind == "scan" {
        let up = input.frame.as_ref().map_or(DVec3::Z, |f| f.up);
        input.quads = field_wireframe(&input.triangles, up, quad)?;
    }
    Ok(())
}

/// Whether `opts` would reduce `mesh` at all (a target at or above its size is a no-op).
fn needs_simplify(mesh: &Mesh, opts: &SimplifyOptions) -> bool {
    match opts.goal {
        Goal::TargetFaces(n) => mesh.faces.len() > n,
        Goal::EdgeThreshold(_) => true,
    }
}

/// What an input file became.
#[derive(Debug, Clone)]
pub struct PatternInput {
    /// The wireframe.
    pub quads: QuadMesh,
    /// The surface for hidden lines.
    pub triangles: Mesh,
    /// `quad-obj` or `scan`.
    pub kind: &'static str,
    /// The mesh stages' reports, for a scan.
    pub stages: Option<(RepairReport, QuadReport)>,
    /// The subject's frame the mesh stages found, for a scan.
    pub frame: Option<SubjectFrame>,
    /// What the fusion did, for a scan that was fused.
    pub fuse: Option<FuseReport>,
}

/// Reads `path` for [`make_pattern`]: an OBJ with quad faces is the wireframe (its faces split into
/// triangles are the surface); any other mesh (STL, or an OBJ of triangles) is a scan and goes
/// through [`mesh_stages`]. Units as [`load_mesh`]. `axis` is the guide axis for the quad stage.
pub fn load_pattern_input(path: &Path, load: &LoadOptions, stages: &MeshStageOptions) -> Result<PatternInput> {
    if path.extension().is_some_and(|e| e.eq_ignore_ascii_case("obj")) {
        let bytes = read_input_file(path)?;
        let mut data = parse_obj(&bytes).context(path.display())?;
        if !data.quads.is_empty() {
            let (lo, hi) = data
                .points
                .iter()
                .fold((DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)), |(lo, hi), p| {
                    (lo.min(p.as_dvec3()), hi.max(p.as_dvec3()))
                });
            let diagonal = if lo.is_finite() { (hi - lo).length() } else { 0.0 };
            let factor = load.units.resolve(diagonal).mm_per_unit();
            for p in &mut data.points {
                *p *= factor;
            }
            let quads = QuadMesh { points: data.points.clone(), quads: data.quads.clone() };
            let triangles = data.into_mesh();
            return Ok(PatternInput { quads, triangles, kind: "quad-obj", stages: None, frame: None, fuse: None });
        }
    }
    let loaded = load_mesh(path, load)?;
    let s = mesh_stages(loaded.mesh, stages).context(path.display())?;
    Ok(PatternInput {
        quads: s.quads,
        triangles: s.triangles,
        kind: "scan",
        stages: Some((s.repair, s.quad)),
        frame: Some(s.frame),
        fuse: s.fuse,
    })
}

/// The pattern of a mesh file with these options: [`load_pattern_input`] then [`make_pattern`]
/// (the guide axis of `options.up`, if given, is also the quad stage's axis). For a quad OBJ the
/// surface is its own quads, so the chord allowance of the hidden-line test is turned off.
pub fn pattern_from_file(
    path: &Path,
    load: &LoadOptions,
    options: &PatternOptions,
) -> Result<(Pattern, PatternReport)> {
    pattern_from_file_fused(path, load, options, FuseMode::Auto).map(|(pattern, report, _)| (pattern, report))
}

/// [`pattern_from_file`] with the fusion of a scan chosen by `fuse` (its default voxel from the
/// plate of `options`, no Hausdorff measurement); also returns the fusion's report when it ran.
pub fn pattern_from_file_fused(
    path: &Path,
    load: &LoadOptions,
    options: &PatternOptions,
    fuse: FuseMode,
) -> Result<(Pattern, PatternReport, Option<FuseReport>)> {
    let mut stages = MeshStageOptions { fuse, ..MeshStageOptions::default() };
    stages.fuse_options.plate_mm = options.plate_mm;
    stages.fuse_options.hausdorff_samples = 0;
    if let Some(up) = options.up {
        stages.quad.axis = AxisChoice::Given(up);
    }
    let mut input = load_pattern_input(path, load, &stages)?;
    use_style_quads(&mut input, options.lines.style, &stages.quad)?;
    let mut options = options.clone();
    if input.kind == "quad-obj" {
        options.hidden.chord_factor = 0.0;
    }
    if options.subject.is_none() {
        options.subject = input.frame.clone();
    }
    let (pattern, report) = make_pattern(&input.quads, &input.triangles, &options).context(path.display())?;
    Ok((pattern, report, input.fuse))
}
