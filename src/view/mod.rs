//! 3D → 2D: the plate pattern from the quad wireframe (paper §IV steps 5–6).
//!
//! [`make_pattern`] is the whole stage: choose the view ([`orient`]), fit the projection to the
//! plate, build the cut outline with its LED-base tab ([`mod@outline`]), project the quad edges
//! (for `field`, draped on the triangle surface first: [`drape`]) and remove the hidden parts
//! against the triangle mesh ([`project`]), clip the engraving to the
//! silhouette, centre on the plate and optionally mirror. [`crate::pipeline::mesh_stages`] and
//! [`crate::pipeline::load_pattern_input`] bring a scan or a quad OBJ to its inputs.
//!
//! Plate coordinates are those of [`crate::pattern`]: mm, x right, y down, origin at the plate's
//! top-left corner; the tab is at the bottom.

pub mod candidates;
pub mod drape;
pub mod lines;
pub mod orient;
pub mod outline;
pub mod project;
pub mod thumbnail;

use self::drape::DrapeSurface;
use self::lines::recall::{measure, Recall, RecallOptions};
use self::lines::{LineInputs, LinesOptions, Style};
use self::orient::{auto_view, AutoViewOptions, Camera, ModelFrame, ViewAngles, ViewChoice};
use self::outline::{clip_paths_to_region, clip_to_region, outline, silhouette, OutlineOptions};
use self::project::{
    project_triangles, visible_draped_edges, visible_edges, DepthBuffer, DrapedEdges, HiddenMode, HiddenOptions,
    ProjectedEdges, Projection, Projector,
};
use crate::error::{Error, Result};
use crate::mesh::frame::{find_frame, FrameOptions, SubjectFrame};
use crate::mesh::quad::QuadOptions;
use crate::mesh::{Mesh, QuadMesh};
use crate::pattern::{bounds_of, Pattern, Polyline};
use glam::{DVec2, DVec3};
use serde::Serialize;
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
    /// Quad edges drawn as polylines on the surface (`field`; the rest are straight chords).
    pub draped_edges: usize,
    /// Wall time of the quad edges' hidden-line removal, their draping included (s).
    pub edges_seconds: f64,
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
    let PlateCamera { frame, view, camera, unit, mut scale, inner_mm: [aw, ah] } =
        plate_camera(quads, triangles, &base, &subject, options, options.outline.kerf_mm)?;
    let o = &options.outline;
    let [pw, ph] = options.plate_mm;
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
    // Field quads are drawn on the surface ([`drape`]) unless the surface is their own (a
    // quad OBJ, told by the chord allowance being off): there they lie on it already.
    let t_drape = Instant::now();
    let mut draped_edges = 0;
    let edges = match options.lines.style {
        Style::Field if options.hidden.chord_factor > 0.0 => {
            let draped = DrapedEdges::new(quads, &DrapeSurface::new(triangles));
            draped_edges = draped.counts().0;
            visible_draped_edges(quads, &draped, &projector, &depth, &options.hidden)
        }
        Style::Grid | Style::Field => visible_edges(quads, &projector, &depth, &options.hidden),
        Style::Slices | Style::Depth => ProjectedEdges::default(),
    };
    let edges_seconds = t_drape.elapsed().as_secs_f64();
    let draped_segments;
    let wireframe: &[[DVec2; 2]] = if edges.polylines.is_empty() {
        &edges.segments
    } else {
        draped_segments = edges.all_segments();
        &draped_segments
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
            wireframe,
        },
        &options.lines,
    )?;
    let lines_seconds = t_lines.elapsed().as_secs_f64();
    let depth = if options.hidden.mode == HiddenMode::Remove { depth.size() } else { (0, 0) };
    let mut engrave_view = clip_to_region(&edges.segments, &outl.engrave_region);
    engrave_view.extend(clip_paths_to_region(&edges.polylines, &outl.engrave_region));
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
        draped_edges,
        edges_seconds,
        lines_seconds,
        recall_seconds,
        seconds: start.elapsed().as_secs_f64(),
        transform,
    };
    Ok((pattern, report))
}

/// The camera of `options.view` with its roll, fitted to the plate: what [`make_pattern`] and the
/// candidate views' thumbnails ([`thumbnail`]) share, so a thumbnail shows the plate's own view
/// at the plate's own scale.
#[derive(Debug, Clone, Copy)]
pub(crate) struct PlateCamera {
    /// The frame the view is taken in ([`choose_view`]).
    pub frame: ModelFrame,
    /// The view, roll included.
    pub view: ViewAngles,
    /// The camera of that view.
    pub camera: Camera,
    /// Its projection at scale 1 (model mm).
    pub unit: Projector,
    /// Plate mm per model mm: `options.scale`, or the largest at which the silhouette, grown by
    /// what the outline adds (offset, clip tolerance and `kerf_mm`), and the tab fit inside the
    /// margin.
    pub scale: f64,
    /// The plate inside the margin, width and height (mm).
    pub inner_mm: [f64; 2],
}

/// The [`PlateCamera`] of `options` for this mesh; `base` and `subject` are the file-axis and
/// subject frames of `triangles`. `kerf_mm` is the kerf the fit leaves room for (the thumbnails
/// draw none and pass 0). Errors (input): a mesh without faces, a mesh seen edge-on, a plate with
/// no room inside the margin, offset and tab.
pub(crate) fn plate_camera(
    quads: &QuadMesh,
    triangles: &Mesh,
    base: &ModelFrame,
    subject: &SubjectFrame,
    options: &PatternOptions,
    kerf_mm: f64,
) -> Result<PlateCamera> {
    let (frame, mut view) = choose_view(quads, base, subject, options);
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
    let grow = 2.0 * (o.offset_mm.max(0.0) + o.clip_tolerance_mm + 0.01) + kerf_mm;
    let fit = ((aw - grow) / w0).min((ah - grow - o.base_tab_mm[1]) / h0);
    let scale = options.scale.unwrap_or(fit);
    if scale.is_nan() || scale <= 0.0 {
        return Err(Error::input(format!(
            "--plate {pw}x{ph}: no room for the object inside the margin, outline offset and tab"
        )));
    }
    Ok(PlateCamera { frame, view, camera, unit, scale, inner_mm: [aw, ah] })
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
