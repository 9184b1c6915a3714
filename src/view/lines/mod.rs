//! Lines that show the shape (issue \[lines\]): the engraving beside or instead of the quad grid.
//!
//! Every kind of line is made as 3D polylines on the triangle mesh, then goes through the same
//! hidden-line removal as the wireframe ([`super::project::visible_polylines`]):
//! - the **style** ([`Style`], `--style`): the paper's U/V `grid` (the quad edges, drawn by
//!   [`super::make_pattern`] itself), `field` (the same, but the quads of the curvature-aligned
//!   field, [`crate::mesh::quad::field`], issue \[field\]), `slices` (sections across the up axis)
//!   or `depth` (lines of constant depth), the latter two `--spacing` plate mm apart ([`styles`]);
//! - **accents** ([`LineSet`], `--lines`): occluding `contours` (on by default, [`contours`]),
//!   `creases` ([`creases`]) and `suggestive` contours ([`suggestive`]).
//!
//! Each chain's visible pieces are finished on the plate ([`shape`]): pieces of one chain that the
//! hidden-line removal split across a gap under [`LinesOptions::rejoin_gap_mm`] are joined again,
//! the kinks a level set makes at every triangle edge are smoothed away (corner cutting, sharp
//! corners kept), style rings shorter than [`LinesOptions::min_loop_spacings`] spacings and
//! pieces under [`LinesOptions::min_chain_mm`] are dropped as crumbs, and at the end every open
//! chain that stops within [`LinesOptions::attach_mm`] (a style line: within
//! [`LinesOptions::attach_spacings`] of the pitch, 1.5 mm) of another line is carried across it,
//! heading where it ran, so the style lines hold on to the silhouette and the contours instead of
//! ending short (a section of a rounded body turns along the silhouette where it goes round the
//! back, and that last millimetre gives way to the silhouette line: the ends were left 1.0–1.1 mm
//! off it, and the plates fell into 4–19 pieces). With `slices` and `depth`, what still floats
//! apart under 20 mm in all ([`LinesOptions::min_piece_mm`]) is dropped as a speck. On the six
//! scans the slices plates are then one piece but for the igea's crown ring and the face's ear
//! (a separate piece of the scan), largest_share 0.94–1.00 (was 0.85–0.985). The
//! `slices` / `depth` field can be averaged over mesh neighbours first
//! ([`LinesOptions::field_smoothing_rounds`], off by default: both fields are linear in the
//! position, and neighbour averaging on a simplified scan's uneven triangles moves each vertex's
//! value by a different share of an edge, which bent every slice into a millimetre-scale zig-zag
//! on the plates; the crumb limit already drops the small rings a scan's bumps make).
//!
//! Accents are then de-duplicated so that nothing is burned twice: a contour within
//! [`LinesOptions::merge_mm`] of a style line running the same way merges with it (the style line
//! is kept), and one along the outer silhouette (which is engraved just inside the cut) within
//! [`LinesOptions::silhouette_merge_mm`] gives way to it. Chains shorter than
//! [`LinesOptions::min_chain_mm`] on the plate are dropped as noise. [`recall`] measures how much
//! of the visible contour the finished engraving draws, independently of this path.
//!
//! Measured with the finish above (refreshed 2026-12-18 with the fuse, the view and the recall
//! as they are now; release build, `edgelit run SCAN --style S`, automatic view, default 3 mm
//! spacing; contour_recall / fill / largest_share / specks from the run's report; the face range
//! map's fused sheet has 9.7 mm of interior contour):
//!
//! | scan | grid | slices | depth | what the plate shows |
//! |---|---|---|---|---|
//! | igea | 0.998 / 1.000 / 0.998 / 2 | 0.999 / 0.992 / 0.996 / 0 | 0.998 / 0.885 / 0.635 / 0 | grid: a generic head; slices: smooth rings that bend over the brow, nose, lips and chin, a head in the round; depth: the nose and eye sockets as loops, the cheeks empty |
//! | nefertiti | 1.000 / 1.000 / 0.998 / 8 | 1.000 / 1.000 / 1.000 / 0 | 1.000 / 0.868 / 0.778 / 0 | grid: a coarse grid, the face barely there; slices: the crown's sweep, the face and the neck; depth: eyes, nose and mouth, the bust's front a few big loops |
//! | armadillo | 1.000 / 0.552 / 0.988 / 20 | 1.000 / 0.843 / 1.000 / 0 | 1.000 / 0.794 / 0.968 / 0 | grid: the legs and much of the arms empty (uncovered quads); slices: the whole body hatched, arms and legs round; depth: muscles as blotchy islands |
//! | bunny | 1.000 / 0.964 / 0.999 / 4 | 1.000 / 0.991 / 1.000 / 0 | 1.000 / 0.936 / 0.926 / 0 | grid: gaps at the ears; slices: reads best, the back's curve and the head; depth: rings on the flank read as a skull's eye holes |
//! | face range map | 1.000 / 0.950 / 0.999 / 2 | 1.000 / 0.992 / 1.000 / 0 | 1.000 / 0.866 / 0.963 / 0 | grid: fans and wedges at the chin and the hair; slices: a face in level lines; depth: nose ridge and cheeks as a contour map |
//! | Buddha (raw) | 1.000 / 0.955 / 0.978 / 44 | 0.997 / 0.968 / 0.989 / 0 | 0.925 / 0.889 / 0.951 / 1 | all busy; grid: gaps in the robe; slices: head, belly and base in rings; depth: belly and base as rings, the robe in scraps (its specks took 65 mm of contour pieces off the robe: the lowest recall here) |
//!
//! Slices read as the subject on five of the six (all but perhaps the Buddha, busy in every
//! style), better than the grid on each, so `slices` is the default. Depth draws a face's eye
//! sockets best seen from the front but leaves flat parts empty and breaks the rest into islands
//! (its largest_share is the lowest on every scan). The recall figures do not tell the styles
//! apart (the contours are engraved as accents in every style), but for the depth style's
//! Buddha, whose robe's contour pieces float apart as specks. `fill`'s cell is twice the
//! drawing's line pitch measured on the plate ([`crate::plate_quality`]).
//!
//! `field` (issue \[field\], 2026-12-18, release, with the field's fit, the same runs;
//! contour_recall / fill / largest_share, field against grid): igea 0.9985 / 0.998 / 0.999
//! against 0.9981 / 1.000 / 0.998; nefertiti 1 / 0.990 / 0.999 against 1 / 1.000 / 0.998;
//! armadillo 1 / 0.845 / 0.996 against 1 / 0.552 / 0.988; Buddha 1 / 0.961 / 0.975 against
//! 1 / 0.955 / 0.978; bunny 1 / 1.000 / 0.998 against 1 / 0.964 / 0.999; the face range map
//! 1 / 0.998 / 0.999 against 1 / 0.950 / 0.999 (its fused sheet now has a few interior contour
//! folds; its left ear, a separate piece of the raw scan, is joined to the cheek by the fuse's
//! zipper). The field's quads are drawn on the surface ([`super::drape`]) and follow the brow,
//! nose and limbs; on every scan but the busy Buddha they read as the subject better than the
//! grid. The recall figures here are after the contour accents kept the loops that smoothing
//! shortened under the crumb limit and the short steps of hairpin cusps (they had been missing
//! 0.06–0.6% in both styles), and after [`recall`] took a contour step under 0.1 mm to run along
//! the contour's course across it as well as its own way (the Buddha's last misses in both
//! styles, 0.99967 and 0.99969 before; igea's two, 0.14 and 0.18 mm steps, remain).

pub mod contours;
pub mod creases;
pub mod index;
pub mod iso;
pub mod recall;
pub mod shape;
pub mod styles;
pub mod suggestive;
#[cfg(test)]
mod tests;

use self::index::{polyline_length, remove_covered, SegmentIndex};
use super::project::{visible_polylines, DepthBuffer, HiddenOptions, LineVisibility, Projector};
use crate::error::{Error, Result};
use crate::mesh::Mesh;
use glam::{DVec2, DVec3};
use rayon::prelude::*;

/// The line style (`--style`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Style {
    /// The paper's U/V quads.
    Grid,
    /// Planar sections across the up axis (the default).
    Slices,
    /// Lines of constant depth from the view.
    Depth,
    /// The edges of curvature-aligned quads (issue 23, `quad --method field`): the wireframe is
    /// drawn as for `grid`, from the field method's quads of the scan instead of the U/V grid's.
    /// Chosen by name; not in [`Style::ALL`] (the styles sheet and the house's list).
    Field,
}

impl Style {
    /// Every style, in the order of the styles sheet.
    pub const ALL: [Style; 3] = [Style::Grid, Style::Slices, Style::Depth];

    /// The name on the command line and in reports.
    pub fn name(self) -> &'static str {
        match self {
            Style::Grid => "grid",
            Style::Slices => "slices",
            Style::Depth => "depth",
            Style::Field => "field",
        }
    }

    /// Parses a style name. Errors (input) name the option and list the styles.
    pub fn parse(text: &str) -> Result<Style> {
        let t = text.trim();
        Style::ALL.into_iter().chain([Style::Field]).find(|s| s.name().eq_ignore_ascii_case(t)).ok_or_else(|| {
            Error::input(format!("--style {text:?}: unknown style; the styles are grid, slices, depth, field"))
        })
    }

    /// Parses a comma-separated list of styles (`--styles grid,slices,depth`), each once.
    pub fn parse_list(text: &str) -> Result<Vec<Style>> {
        let mut out = Vec::new();
        for name in text.split(',').filter(|n| !n.trim().is_empty()) {
            let s = Style::parse(name).map_err(|_| {
                Error::input(format!(
                    "--styles {text:?}: unknown style {:?}; the styles are grid, slices, depth, field",
                    name.trim()
                ))
            })?;
            if !out.contains(&s) {
                out.push(s);
            }
        }
        if out.is_empty() {
            return Err(Error::input("--styles: give at least one of grid, slices, depth"));
        }
        Ok(out)
    }
}

/// Which accent lines are drawn (`--lines`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LineSet {
    /// Occluding contours.
    pub contours: bool,
    /// Creases (dihedral angle beyond [`LinesOptions::crease_deg`]).
    pub creases: bool,
    /// Suggestive contours (DeCarlo et al. 2003).
    pub suggestive: bool,
}

impl Default for LineSet {
    fn default() -> Self {
        LineSet { contours: true, creases: false, suggestive: false }
    }
}

impl LineSet {
    /// The accent names.
    pub const NAMES: [&'static str; 3] = ["contours", "creases", "suggestive"];

    /// Parses `contours,creases,suggestive` (any subset; `none` for no accents). Errors (input)
    /// name the unknown entry and list the names.
    pub fn parse(text: &str) -> Result<LineSet> {
        let mut set = LineSet { contours: false, creases: false, suggestive: false };
        for name in text.split(',').map(str::trim).filter(|n| !n.is_empty()) {
            match name.to_ascii_lowercase().as_str() {
                "contours" => set.contours = true,
                "creases" => set.creases = true,
                "suggestive" => set.suggestive = true,
                "none" => {}
                _ => {
                    return Err(Error::input(format!(
                        "--lines {text:?}: unknown line kind {name:?}; the kinds are contours, creases, suggestive (or none)"
                    )))
                }
            }
        }
        Ok(set)
    }

    /// The names of the kinds drawn, comma-separated (`none` for none).
    pub fn names(&self) -> String {
        let on = [self.contours, self.creases, self.suggestive];
        let names: Vec<&str> = Self::NAMES.iter().zip(on).filter(|(_, o)| *o).map(|(n, _)| *n).collect();
        if names.is_empty() {
            "none".into()
        } else {
            names.join(",")
        }
    }
}

/// Options of the lines; lengths are plate mm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinesOptions {
    /// The style (slices: it read as the subject on more of the six scans than the grid; see the
    /// module docs).
    pub style: Style,
    /// The accents (contours).
    pub lines: LineSet,
    /// Line pitch of the `slices` and `depth` styles on the plate (3 mm; the grid's pitch is
    /// set by the quad count).
    pub spacing_mm: f64,
    /// Tilt of the `slices` planes towards the viewer (30°; see [`styles::slices`]).
    pub slice_tilt_deg: f64,
    /// Rounds of normal smoothing for contours (0: the area-weighted vertex normals; one round
    /// moved the contour of the armadillo's thin parts more than 1 mm off the mesh's own).
    pub smoothing_rounds: usize,
    /// Accent chains shorter than this after hidden-line removal are dropped (3).
    pub min_chain_mm: f64,
    /// An accent within this distance of a style line, running within [`Self::merge_deg`] of it,
    /// merges with it (0.05).
    pub merge_mm: f64,
    /// Angle of the merge test (15°).
    pub merge_deg: f64,
    /// A contour within this distance of the outer silhouette, running within 30° of it, gives
    /// way to the silhouette line (1.0).
    pub silhouette_merge_mm: f64,
    /// Depth tolerance of the contours' visibility test beyond the hidden-line tolerance (0.5).
    pub contour_tolerance_mm: f64,
    /// Neighbourhood of the contours' depth test (1 pixel).
    pub contour_radius_px: usize,
    /// How far outside its fold (on the plate, along the surface normal) a contour point's depth
    /// is looked up (0.3).
    pub contour_offset_mm: f64,
    /// Dihedral angle beyond which an edge is a crease (60°).
    pub crease_deg: f64,
    /// Rounds of neighbour averaging of the `slices` / `depth` field on the mesh before its level
    /// sets are taken (0; see the module docs for why not 2).
    pub field_smoothing_rounds: usize,
    /// Rounds of corner cutting of every drawn chain on the plate (2; [`shape::smooth`]).
    pub smooth_rounds: usize,
    /// Pieces of one chain left by the hidden-line removal are joined again across gaps shorter
    /// than this (0.5 mm; [`shape::rejoin`]).
    pub rejoin_gap_mm: f64,
    /// A style loop shorter than this many spacings is dropped as a crumb (2; a ring around a
    /// bump under 2 mm across).
    pub min_loop_spacings: f64,
    /// An open accent chain ending within this distance of another line is carried across it
    /// (1.0 mm; [`shape::attach_ends`]).
    pub attach_mm: f64,
    /// An open style chain (a slice, a depth line) ending within this many spacings of another
    /// line is carried across it (0.5: 1.5 mm at the default pitch). It must reach past
    /// [`Self::silhouette_merge_mm`]: where a section of a rounded body turns along the
    /// silhouette to go round the back, its last millimetre gives way to the silhouette line and
    /// the end is left about that far from it.
    pub attach_spacings: f64,
    /// With the `slices` and `depth` styles, a group of touching style and accent chains that
    /// touches neither the silhouette nor the wireframe and is shorter than this in all is
    /// dropped as a speck (20 mm, the plate quality's speck: [`crate::plate_quality::SPECK_MM`];
    /// [`shape::lone_specks`]). Not with the grid, where the contour bits are all that is drawn
    /// where the quads fail.
    pub min_piece_mm: f64,
}

impl Default for LinesOptions {
    fn default() -> Self {
        LinesOptions {
            style: Style::Slices,
            lines: LineSet::default(),
            spacing_mm: 3.0,
            slice_tilt_deg: 30.0,
            smoothing_rounds: 0,
            min_chain_mm: 3.0,
            merge_mm: 0.05,
            merge_deg: 15.0,
            silhouette_merge_mm: 1.0,
            contour_tolerance_mm: 0.5,
            contour_radius_px: 1,
            contour_offset_mm: 0.3,
            crease_deg: 60.0,
            field_smoothing_rounds: 0,
            smooth_rounds: 2,
            rejoin_gap_mm: 0.5,
            min_loop_spacings: 2.0,
            attach_mm: 1.0,
            attach_spacings: 0.5,
            min_piece_mm: crate::plate_quality::SPECK_MM,
        }
    }
}

impl LinesOptions {
    /// Checks the values (the spacing must be positive; the line count is checked where the
    /// figure's extent is known).
    pub fn validate(&self) -> Result<()> {
        if !(self.spacing_mm.is_finite() && self.spacing_mm > 0.0) {
            return Err(Error::input(format!("--spacing must be > 0 mm, got {}", self.spacing_mm)));
        }
        if !(self.slice_tilt_deg.is_finite() && self.slice_tilt_deg.abs() < 80.0) {
            return Err(Error::input(format!(
                "lines: the slice tilt must be within ±80°, got {}",
                self.slice_tilt_deg
            )));
        }
        if !(self.crease_deg.is_finite() && self.crease_deg > 0.0 && self.crease_deg < 180.0) {
            return Err(Error::input(format!(
                "lines: the crease angle must be in (0, 180) degrees, got {}",
                self.crease_deg
            )));
        }
        Ok(())
    }
}

/// What the lines stage is given: the surface, the projection and its depth buffer.
#[derive(Debug, Clone, Copy)]
pub struct LineInputs<'a> {
    /// The triangle mesh (the surface the wireframe came from).
    pub triangles: &'a Mesh,
    /// Model → view coordinates.
    pub projector: &'a Projector,
    /// The triangle mesh's depth buffer under `projector`.
    pub depth: &'a DepthBuffer,
    /// Hidden-line options.
    pub hidden: &'a HiddenOptions,
    /// The subject's up axis (model).
    pub up: DVec3,
    /// The outer silhouette pieces (view coordinates, closed contours without the repeated point).
    pub silhouette: &'a [Vec<DVec2>],
    /// The style's visible straight lines already drawn (the grid's quad edges; view coordinates).
    pub wireframe: &'a [[DVec2; 2]],
}

/// The lines drawn, in view coordinates, not yet clipped to the outline.
#[derive(Debug, Clone, Default)]
pub struct DrawnLines {
    /// The `slices` / `depth` style lines (empty for the grid).
    pub style: Vec<Vec<DVec2>>,
    /// The accents, de-duplicated against the style lines and the silhouette.
    pub accents: Vec<Vec<DVec2>>,
    /// Visible length of the style lines (mm).
    pub style_mm: f64,
    /// Engraved length of the occluding contours as drawn: after de-duplication, with the ends
    /// carried across other lines and without the specks dropped (mm).
    pub contour_engraved_mm: f64,
    /// Engraved length of the creases, as drawn (mm).
    pub crease_mm: f64,
    /// Engraved length of the suggestive contours, as drawn (mm).
    pub suggestive_mm: f64,
    /// Projected length the hidden-line removal took out of these lines (mm).
    pub hidden_removed_mm: f64,
}

/// What an accent chain is, for its length in the report.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Accent {
    Contour,
    Crease,
    Suggestive,
}

impl DrawnLines {
    /// The engraved lengths of the accents of each kind, `kinds` giving each of
    /// [`DrawnLines::accents`]' kind.
    fn set_accent_lengths(&mut self, kinds: &[Accent]) {
        let of = |kind: Accent| -> f64 {
            self.accents.iter().zip(kinds).filter(|(_, k)| **k == kind).map(|(l, _)| polyline_length(l)).sum()
        };
        (self.contour_engraved_mm, self.crease_mm, self.suggestive_mm) =
            (of(Accent::Contour), of(Accent::Crease), of(Accent::Suggestive));
    }
}

/// A drawn chain (view coordinates) and its plate length before the finish ([`visible_chains`]).
type Finished = (Vec<DVec2>, f64);

/// The visible parts of each of `lines` (3D chains on the mesh, with the plate offsets of their
/// depth lookup if any), each chain's pieces joined again across the hidden-line removal's small
/// gaps, thinned and smoothed on the plate ([`shape`]), each with its plate length before that
/// finish; with the projected length the hidden-line removal took out of `lines` (also measured
/// before the finish). The corner cutting shortens a curve, a small loop by several per cent, so
/// a crumb limit is held against the length before it (see [`draw`]).
fn visible_chains(
    lines: &[Vec<DVec3>],
    offsets: Option<&[Vec<DVec2>]>,
    input: &LineInputs,
    visibility: LineVisibility,
    options: &LinesOptions,
) -> (Vec<Finished>, f64) {
    let per_line: Vec<(Vec<Finished>, f64)> = lines
        .par_iter()
        .enumerate()
        .map(|(k, line)| {
            let offset = offsets.map(|o| &o[k..k + 1]);
            let (pieces, total) = visible_polylines(
                std::slice::from_ref(line),
                offset,
                input.projector,
                input.depth,
                input.hidden,
                visibility,
            );
            let hidden = total - pieces.iter().map(|p| polyline_length(p)).sum::<f64>();
            let closed = line.len() >= 4 && line[0].distance(line[line.len() - 1]) < 1e-12;
            let joined = shape::rejoin(pieces, options.rejoin_gap_mm, closed);
            let finished = joined
                .iter()
                .map(|l| {
                    (shape::smooth(&shape::thin(l, shape::MIN_STEP_MM), options.smooth_rounds), polyline_length(l))
                })
                .collect();
            (finished, hidden)
        })
        .collect();
    let hidden = per_line.iter().map(|(_, h)| h).sum();
    (per_line.into_iter().flat_map(|(l, _)| l).collect(), hidden)
}

/// Draws the style lines (for `slices` and `depth`) and the accents; see the module docs.
/// Errors (input): a spacing that would make more than [`styles::MAX_STYLE_LINES`] lines.
pub fn draw(input: &LineInputs, options: &LinesOptions) -> Result<DrawnLines> {
    options.validate()?;
    let mesh = input.triangles;
    let on_surface = LineVisibility { tolerance_mm: input.hidden.depth_tolerance_mm, radius_px: 0 };
    let mut out = DrawnLines::default();
    let rounds = options.field_smoothing_rounds;
    let style_3d = match options.style {
        Style::Grid | Style::Field => Vec::new(),
        Style::Slices => {
            styles::slices(mesh, input.projector, input.up, options.slice_tilt_deg, options.spacing_mm, rounds)?
        }
        Style::Depth => styles::depth_lines(mesh, input.projector, options.spacing_mm, rounds)?,
    };
    let silhouette = SegmentIndex::new(
        input.silhouette.iter().flat_map(|c| (0..c.len()).map(move |i| [c[i], c[(i + 1) % c.len()]])).collect(),
        options.silhouette_merge_mm,
    );
    let (style_lines, hidden) = visible_chains(&style_3d, None, input, on_surface, options);
    let style_lines: Vec<Vec<DVec2>> = style_lines.into_iter().map(|(l, _)| l).collect();
    out.hidden_removed_mm += hidden;
    // A style line hugging the outer silhouette (a depth ring at the figure's rim, a slice over
    // the top of the head) would burn it twice, and the hidden-line test flickers along it where
    // the surface turns edge-on: it gives way to the silhouette line, as the contours do.
    let style_lines = remove_covered(&style_lines, &silhouette, options.silhouette_merge_mm, 30.0, 0.25);
    let style_lines =
        shape::drop_crumbs(style_lines, options.min_chain_mm, options.min_loop_spacings * options.spacing_mm);
    out.style_mm = style_lines.iter().map(|l| polyline_length(l)).sum();
    out.style = style_lines;

    // What the accents must not burn again: the style's lines (straight or polylines).
    let mut taken: Vec<[DVec2; 2]> = input.wireframe.to_vec();
    taken.extend(out.style.iter().flat_map(|l| l.windows(2).map(|w| [w[0], w[1]])));
    let taken = SegmentIndex::new(taken, options.merge_mm);
    // Each accent's kind, kept beside it through the ends carried across and the specks
    // dropped, for the engraved lengths in the report.
    let mut kinds: Vec<Accent> = Vec::new();
    let mut accent = |kind: Accent,
                      lines: Vec<Vec<DVec3>>,
                      offsets: Option<Vec<Vec<DVec2>>>,
                      visibility: LineVisibility,
                      along_silhouette: bool| {
        let (visible, hidden) = visible_chains(&lines, offsets.as_deref(), input, visibility, options);
        // The crumb limit holds against the visible length as the mesh gives it, before the
        // corner cutting: a 3.2 mm loop on the Buddha's robe was smoothed to 2.98 mm and dropped,
        // though its fold is there to draw.
        let mut kept: Vec<Vec<DVec2>> =
            visible.into_iter().filter(|(_, length)| *length >= options.min_chain_mm).map(|(l, _)| l).collect();
        out.hidden_removed_mm += hidden;
        if along_silhouette {
            kept = remove_covered(&kept, &silhouette, options.silhouette_merge_mm, 30.0, 0.25);
        }
        kept = remove_covered(&kept, &taken, options.merge_mm, options.merge_deg, 0.1);
        // What is left after the merges is engraved even if short: it continues a longer line.
        kinds.extend(std::iter::repeat_n(kind, kept.len()));
        out.accents.extend(kept);
    };
    let fold = LineVisibility {
        tolerance_mm: input.hidden.depth_tolerance_mm + options.contour_tolerance_mm,
        radius_px: options.contour_radius_px,
    };
    if options.lines.contours {
        let (c, outward) = contours::occluding_contours_with_outward(mesh, input.projector, options.smoothing_rounds);
        let shift = options.contour_offset_mm;
        let offsets = outward.into_iter().map(|l| l.into_iter().map(|d| d * shift).collect()).collect();
        accent(Accent::Contour, c, Some(offsets), fold, true);
    }
    if options.lines.creases {
        let c = creases::creases(mesh, options.crease_deg);
        accent(Accent::Crease, c, None, LineVisibility { radius_px: 1, ..fold }, true);
    }
    if options.lines.suggestive {
        let c = suggestive::suggestive_contours(mesh, input.projector, options.smoothing_rounds);
        accent(Accent::Suggestive, c, None, on_surface, false);
    }

    // Ends that stop a hair short of another line are carried across it: the style lines onto
    // the silhouette and the accents, the accents onto everything.
    let closed_silhouette: Vec<Vec<DVec2>> = input
        .silhouette
        .iter()
        .map(|c| {
            let mut l = c.clone();
            l.push(c[0]);
            l
        })
        .collect();
    let wire: Vec<Vec<DVec2>> = input.wireframe.iter().map(|s| s.to_vec()).collect();
    let mut targets: Vec<Vec<DVec2>> = closed_silhouette.clone();
    targets.extend(out.accents.iter().cloned());
    targets.extend(wire.iter().cloned());
    let style_reach = options.attach_mm.max(options.attach_spacings * options.spacing_mm);
    shape::attach_ends(&mut out.style, &targets, style_reach, JOIN_TOUCH_MM);
    let mut targets = closed_silhouette.clone();
    targets.extend(out.style.iter().cloned());
    targets.extend(wire.iter().cloned());
    shape::attach_ends(&mut out.accents, &targets, options.attach_mm, JOIN_TOUCH_MM);

    // What still floats apart and is shorter than a speck is a crumb, not a line to read. Not on
    // a wireframe (grid or field): there the contour bits are all that is drawn where the quads
    // fail (the armadillo's arms, a hole in the field's quads), and dropping them cost fill and
    // contour recall (field on igea: 0.867 with them dropped, against the grid's 0.998).
    if matches!(options.style, Style::Grid | Style::Field) {
        out.set_accent_lengths(&kinds);
        return Ok(out);
    }
    let mut fixed = closed_silhouette;
    fixed.extend(wire);
    let n_style = out.style.len();
    let mut all = std::mem::take(&mut out.style);
    all.append(&mut out.accents);
    let specks = shape::lone_specks(&all, &fixed, JOIN_TOUCH_MM, options.min_piece_mm);
    let accent_kinds = std::mem::take(&mut kinds);
    for (k, (line, speck)) in all.into_iter().zip(specks).enumerate() {
        match (speck, k < n_style) {
            (true, _) => {}
            (false, true) => out.style.push(line),
            (false, false) => {
                out.accents.push(line);
                kinds.push(accent_kinds[k - n_style]);
            }
        }
    }
    out.style_mm = out.style.iter().map(|l| polyline_length(l)).sum();
    out.set_accent_lengths(&kinds);
    Ok(out)
}

/// Ends closer than this to another line already touch it (the plate-quality join distance).
const JOIN_TOUCH_MM: f64 = 0.05;
