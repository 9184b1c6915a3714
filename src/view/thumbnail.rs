//! The small picture of one candidate view for the views sheet ([`super::candidates`]), drawn at
//! the sheet's own resolution instead of through the whole vector plate pipeline.
//!
//! The sheet shows each lamp at about 1.3 px per plate mm (a pixel is 0.77 mm), so the exact
//! vector geometry of [`super::make_pattern`] (the polygon union of every projected triangle for
//! the silhouette, its round-joined offset for the cut, the clip of every line to that region)
//! cannot be seen on it, and on the 1.95 M-triangle Buddha it was most of the sheet's cost. Here
//! the one depth buffer of the triangle mesh, at [`THUMBNAIL_PIXEL_MM`] (half a sheet pixel),
//! does all of it:
//! - the **lines** are the plate's own lines, found by the same code: the quad edges
//!   ([`visible_edges`], draped on the surface for `field`: [`visible_draped_edges`]) or the `slices` / `depth` style lines, and the accents (occluding
//!   contours from the sign change of n·v per triangle, creases, suggestive contours;
//!   [`super::lines`]), sampled along their length against the depth buffer and kept where
//!   they pass its depth test ([`visible_polylines`]);
//! - the **silhouette** is the buffer's coverage mask (pixels some triangle covers), its holes
//!   filled, pieces under [`OutlineOptions::min_piece_fraction`] of the largest dropped with
//!   their lines, traced by marching squares;
//! - the **cut** is that mask grown by the outline offset (a disc stamped on every boundary
//!   pixel), with the base tab (placed by the same rule as [`mod@super::outline`]: under the lowest
//!   point, centred on the footprint, raised to fill a rounded bottom) and bridges to the largest
//!   piece across the shortest gap, its outer boundary traced the same way.
//!
//! The view, its roll, the plate fit, the style and the accents are those of the real plate; what
//! differs is below a sheet pixel: the cut and silhouette are half-pixel staircases, lines closer
//! than one depth pixel to an occluder may differ from the 0.1 mm plate, accents are not merged
//! with the grid lines they run along (a merge of at most [`LinesOptions::merge_mm`], 0.05 mm),
//! there is no kerf, and the plate is not mirrored (the sheet shows the lamp from the front, as
//! preview.png does).

use super::drape::DrapeSurface;
use super::lines::index::{polyline_length, remove_covered, SegmentIndex};
use super::lines::iso::{level_sets, level_sets_of};
use super::lines::{contours::view_vectors, creases, styles, suggestive, LinesOptions, Style};
use super::orient::ModelFrame;
use super::outline::OutlineOptions;
use super::project::{
    project_triangles, visible_draped_edges, visible_edges, visible_polylines, DepthBuffer, DrapedEdges,
    LineVisibility, Projector,
};
use super::PatternOptions;
use super::{plate_camera, PlateCamera};
use crate::error::{Error, Result};
use crate::mesh::frame::SubjectFrame;
use crate::mesh::{Mesh, QuadMesh};
use crate::pattern::{bounds_of, Pattern, Polyline};
use glam::{DVec2, DVec3};

/// The depth pixel of the thumbnails (plate mm): half the views sheet's pixel (1/1.3 mm), so a
/// line's visibility and the outline's staircase are decided below what the sheet can show.
pub const THUMBNAIL_PIXEL_MM: f64 = 0.4;

/// What a thumbnail needs of its mesh that does not depend on the view: the vertex normals of
/// the triangle mesh (as the contours take them, [`LinesOptions::smoothing_rounds`] rounds) and,
/// for the `field` style, the quad edges draped on it (as the plate draws them).
#[derive(Debug, Clone)]
pub struct ThumbnailSurface {
    normals: Vec<DVec3>,
    draped: Option<DrapedEdges>,
}

impl ThumbnailSurface {
    /// The view-independent part of `quads` on `triangles` for the lines of `options`.
    pub fn new(quads: &QuadMesh, triangles: &Mesh, options: &PatternOptions) -> ThumbnailSurface {
        let draped = (options.lines.style == Style::Field && options.hidden.chord_factor > 0.0)
            .then(|| DrapedEdges::new(quads, &DrapeSurface::new(triangles)));
        ThumbnailSurface {
            normals: super::lines::iso::vertex_normals(triangles, options.lines.smoothing_rounds),
            draped,
        }
    }
}

/// One candidate's small picture: its pattern on the plate and its view.
#[derive(Debug, Clone)]
pub struct Thumbnail {
    /// Engraving and cut on the plate (plate mm, not mirrored).
    pub pattern: Pattern,
    /// Unit direction from the subject toward the viewer (file coordinates).
    pub view_dir: [f64; 3],
    /// Unit direction that is up on the plate (file coordinates; turned by `--roll`).
    pub up_dir: [f64; 3],
    /// The base tab on the plate (mm).
    pub tab_mm: Option<[f64; 4]>,
}

/// The thumbnail of `options.view` (see the module docs); `base` is the file-axis frame of
/// `triangles` ([`ModelFrame::of_mesh`]), `subject` its subject frame, `surface` made from the
/// same `triangles`. Errors (input) as [`super::make_pattern`]: options out of range, an empty
/// wireframe, a mesh seen edge-on, a given `--scale` that does not fit the plate.
pub fn thumbnail(
    quads: &QuadMesh,
    triangles: &Mesh,
    surface: &ThumbnailSurface,
    base: &ModelFrame,
    subject: &SubjectFrame,
    options: &PatternOptions,
) -> Result<Thumbnail> {
    options.validate()?;
    if quads.quads.is_empty() {
        return Err(Error::input("pattern: the wireframe has no quads"));
    }
    // The plate's camera and fit, without the kerf, which the thumbnail does not draw.
    let PlateCamera { frame, camera, unit, scale, inner_mm: [aw, ah], .. } =
        plate_camera(quads, triangles, base, subject, options, 0.0)?;
    let o = &options.outline;
    let [pw, ph] = options.plate_mm;
    let projector = unit.with_scale(scale);
    let triangles_2d = project_triangles(triangles, &projector);
    let hidden = super::project::HiddenOptions { pixel_mm: THUMBNAIL_PIXEL_MM, ..options.hidden };
    let depth = DepthBuffer::build(&triangles_2d, &hidden)?;

    let grid = Grid::covering(&triangles_2d, THUMBNAIL_PIXEL_MM, o);
    let mut silhouette_mask = grid.coverage(&depth);
    grid.fill_holes(&mut silhouette_mask);
    grid.drop_small_pieces(&mut silhouette_mask, o.min_piece_fraction);
    let region = if o.offset_mm >= 0.0 { silhouette_mask.clone() } else { grid.grown(&silhouette_mask, o.offset_mm) };
    let mut cut_mask = grid.grown(&silhouette_mask, o.offset_mm + o.clip_tolerance_mm);
    if !cut_mask.iter().any(|&c| c) {
        return Err(Error::input(format!(
            "--outline-offset {}: the negative offset is larger than the shape (nothing is left of the outline)",
            o.offset_mm
        )));
    }
    let tab = (o.base_tab_mm[0] > 0.0 && o.base_tab_mm[1] > 0.0).then(|| grid.add_tab(&mut cut_mask, o.base_tab_mm));
    grid.bridge(&mut cut_mask, o.bridge_width_mm);
    grid.fill_holes(&mut cut_mask);
    let cut = grid
        .loops(&cut_mask)
        .into_iter()
        .max_by(|a, b| loop_area(a).total_cmp(&loop_area(b)))
        .ok_or_else(|| Error::other("views: the thumbnail's outline came out empty"))?;
    let silhouette = grid.loops(&silhouette_mask);

    // The lines, by the plate's own code against the thumbnail's depth buffer.
    let mut lines: Vec<Vec<DVec2>> = Vec::new();
    let lo = &options.lines;
    if matches!(lo.style, Style::Grid | Style::Field) {
        let edges = match &surface.draped {
            Some(draped) => visible_draped_edges(quads, draped, &projector, &depth, &hidden),
            None => visible_edges(quads, &projector, &depth, &hidden),
        };
        lines.extend(edges.segments.iter().map(|s| s.to_vec()));
        lines.extend(edges.polylines);
    } else {
        let style_3d = match lo.style {
            Style::Slices => styles::slices(
                triangles,
                &projector,
                frame.up,
                lo.slice_tilt_deg,
                lo.spacing_mm,
                lo.field_smoothing_rounds,
            )?,
            _ => styles::depth_lines(triangles, &projector, lo.spacing_mm, lo.field_smoothing_rounds)?,
        };
        let on_surface = LineVisibility { tolerance_mm: hidden.depth_tolerance_mm, radius_px: 0 };
        lines.extend(visible_polylines(&style_3d, None, &projector, &depth, &hidden, on_surface).0);
    }
    lines.extend(accents(
        triangles,
        surface,
        &projector,
        &depth,
        &hidden,
        lo,
        if options.silhouette { &silhouette } else { &[] },
    ));
    let mut engrave_view = grid.clip(&lines, &region);
    if options.silhouette {
        for piece in &silhouette {
            let mut closed = piece.clone();
            closed.push(piece[0]);
            engrave_view.push(closed);
        }
    }

    // Centre the cut's box on the plate, as make_pattern does.
    let b = bounds_of(cut.iter().copied()).expect("the outline has points");
    let offset = DVec2::new(pw / 2.0 - (b[0] + b[2]) / 2.0, ph / 2.0 - (b[1] + b[3]) / 2.0);
    if options.scale.is_some() && (b[2] - b[0] > aw + 1e-9 || b[3] - b[1] > ah + 1e-9) {
        return Err(Error::input(format!(
            "--scale {scale}: the pattern is {:.1} x {:.1} mm but the plate has {aw:.1} x {ah:.1} mm inside \
             the margin; use a smaller --scale or leave it out to fit the plate",
            b[2] - b[0],
            b[3] - b[1]
        )));
    }
    let engrave =
        engrave_view.into_iter().map(|l| Polyline::open(l.into_iter().map(|p| p + offset).collect())).collect();
    let pattern = Pattern { engrave, cut: vec![Polyline::closed(cut.into_iter().map(|p| p + offset).collect())] };
    Ok(Thumbnail {
        pattern,
        view_dir: camera.eye.to_array(),
        up_dir: camera.up.to_array(),
        tab_mm: tab.map(|t| [t[0] + offset.x, t[1] + offset.y, t[2] + offset.x, t[3] + offset.y]),
    })
}

/// The accents of `options.lines` as [`super::lines::draw`] finds them (the same extraction and
/// visibility tests), with the vertex normals shared by all views: visible chains of at least
/// `min_chain_mm`, the contours and creases that run along the `silhouette` given way to it.
fn accents(
    mesh: &Mesh,
    surface: &ThumbnailSurface,
    projector: &Projector,
    depth: &DepthBuffer,
    hidden: &super::project::HiddenOptions,
    options: &LinesOptions,
    silhouette: &[Vec<DVec2>],
) -> Vec<Vec<DVec2>> {
    let along = SegmentIndex::new(
        silhouette.iter().flat_map(|c| (0..c.len()).map(move |i| [c[i], c[(i + 1) % c.len()]])).collect(),
        options.silhouette_merge_mm,
    );
    let keep = |lines: Vec<Vec<DVec3>>, offsets: Option<Vec<Vec<DVec2>>>, visibility, along_silhouette: bool| {
        let (visible, _) = visible_polylines(&lines, offsets.as_deref(), projector, depth, hidden, visibility);
        let kept: Vec<Vec<DVec2>> =
            visible.into_iter().filter(|l| polyline_length(l) >= options.min_chain_mm).collect();
        if along_silhouette {
            remove_covered(&kept, &along, options.silhouette_merge_mm, 30.0, 0.25)
        } else {
            kept
        }
    };
    let fold = LineVisibility {
        tolerance_mm: hidden.depth_tolerance_mm + options.contour_tolerance_mm,
        radius_px: options.contour_radius_px,
    };
    let mut out = Vec::new();
    if options.lines.contours {
        // The occluding contour: the zero set of n·v, with its outward offset (contours.rs).
        let views = view_vectors(mesh, projector);
        let g: Vec<f64> = surface.normals.iter().zip(&views).map(|(n, v)| n.dot(*v)).collect();
        let c = level_sets(mesh, &g, &[0.0]);
        let at_normals = level_sets_of(mesh, &g, &[0.0], |i| surface.normals[i as usize]);
        let cam = &projector.camera;
        let shift = options.contour_offset_mm;
        let offsets = at_normals
            .iter()
            .map(|l| {
                l.iter().map(|n| DVec2::new(n.dot(cam.right), -n.dot(cam.up)).normalize_or_zero() * shift).collect()
            })
            .collect();
        out.extend(keep(c, Some(offsets), fold, true));
    }
    if options.lines.creases {
        out.extend(keep(
            creases::creases(mesh, options.crease_deg),
            None,
            LineVisibility { radius_px: 1, ..fold },
            true,
        ));
    }
    if options.lines.suggestive {
        let on_surface = LineVisibility { tolerance_mm: hidden.depth_tolerance_mm, radius_px: 0 };
        out.extend(keep(
            suggestive::suggestive_contours(mesh, projector, options.smoothing_rounds),
            None,
            on_surface,
            false,
        ));
    }
    out
}

/// Shoelace area of a closed loop (absolute).
fn loop_area(c: &[DVec2]) -> f64 {
    let n = c.len();
    ((0..n).map(|i| c[i].perp_dot(c[(i + 1) % n])).sum::<f64>() / 2.0).abs()
}

/// A raster over the view plane aligned with the depth buffer's pixels, big enough for the
/// silhouette grown by the outline offset and the tab; its border pixels are never set.
#[derive(Debug, Clone)]
struct Grid {
    /// View position of pixel (0, 0)'s corner.
    origin: DVec2,
    pixel: f64,
    width: usize,
    height: usize,
}

type Mask = Vec<bool>;

impl Grid {
    fn covering(triangles: &[[DVec3; 3]], pixel: f64, o: &OutlineOptions) -> Grid {
        let (mut lo, mut hi) = (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY));
        for p in triangles.iter().flatten() {
            lo = lo.min(p.truncate());
            hi = hi.max(p.truncate());
        }
        // The depth buffer's origin (project.rs: two pixels below the lowest point), moved out
        // by whole pixels so that the pixel centres coincide.
        let reach = o.offset_mm.max(0.0) + o.clip_tolerance_mm + o.bridge_width_mm;
        let side = ((reach + o.base_tab_mm[0] / 2.0) / pixel).ceil() + 4.0;
        let below = ((reach + o.base_tab_mm[1]) / pixel).ceil() + 4.0;
        let top = (reach / pixel).ceil() + 4.0;
        let origin = lo - DVec2::splat(2.0 * pixel) - DVec2::new(side, top) * pixel;
        let width = ((hi.x - origin.x) / pixel).ceil() as usize + side as usize + 3;
        let height = ((hi.y - origin.y) / pixel).ceil() as usize + below as usize + 3;
        Grid { origin, pixel, width, height }
    }

    fn centre(&self, i: usize, j: usize) -> DVec2 {
        self.origin + DVec2::new(i as f64 + 0.5, j as f64 + 0.5) * self.pixel
    }

    fn index_of(&self, p: DVec2) -> Option<(usize, usize)> {
        let f = (p - self.origin) / self.pixel;
        (f.x >= 0.0 && f.y >= 0.0 && (f.x as usize) < self.width && (f.y as usize) < self.height)
            .then_some((f.x as usize, f.y as usize))
    }

    /// The pixels some triangle of `depth` covers.
    fn coverage(&self, depth: &DepthBuffer) -> Mask {
        let mut mask = vec![false; self.width * self.height];
        for j in 1..self.height - 1 {
            for i in 1..self.width - 1 {
                mask[j * self.width + i] = depth.depth_at(self.centre(i, j)) > f32::NEG_INFINITY;
            }
        }
        mask
    }

    /// Sets every pixel the border cannot reach through unset 4-neighbours (the holes of the
    /// 8-connected pieces, as marching squares below joins diagonal pixels).
    fn fill_holes(&self, mask: &mut Mask) {
        let (w, h) = (self.width, self.height);
        let mut outside = vec![false; w * h];
        let mut stack: Vec<usize> = Vec::new();
        for i in 0..w {
            stack.push(i);
            stack.push((h - 1) * w + i);
        }
        for j in 0..h {
            stack.push(j * w);
            stack.push(j * w + w - 1);
        }
        while let Some(k) = stack.pop() {
            if outside[k] || mask[k] {
                continue;
            }
            outside[k] = true;
            let (i, j) = (k % w, k / w);
            if i > 0 {
                stack.push(k - 1);
            }
            if i + 1 < w {
                stack.push(k + 1);
            }
            if j > 0 {
                stack.push(k - w);
            }
            if j + 1 < h {
                stack.push(k + w);
            }
        }
        for (m, o) in mask.iter_mut().zip(&outside) {
            *m = !*o;
        }
    }

    /// The 8-connected pieces of `mask`: a label per pixel (`u32::MAX` unset) and each piece's
    /// pixel count.
    fn pieces(&self, mask: &Mask) -> (Vec<u32>, Vec<usize>) {
        let (w, h) = (self.width as isize, self.height as isize);
        let mut label = vec![u32::MAX; mask.len()];
        let mut sizes = Vec::new();
        let mut stack = Vec::new();
        for start in 0..mask.len() {
            if !mask[start] || label[start] != u32::MAX {
                continue;
            }
            let id = sizes.len() as u32;
            let mut size = 0;
            label[start] = id;
            stack.push(start);
            while let Some(k) = stack.pop() {
                size += 1;
                let (i, j) = ((k % self.width) as isize, (k / self.width) as isize);
                for (di, dj) in [(-1, -1), (0, -1), (1, -1), (-1, 0), (1, 0), (-1, 1), (0, 1), (1, 1)] {
                    let (x, y) = (i + di, j + dj);
                    if x < 0 || y < 0 || x >= w || y >= h {
                        continue;
                    }
                    let n = (y * w + x) as usize;
                    if mask[n] && label[n] == u32::MAX {
                        label[n] = id;
                        stack.push(n);
                    }
                }
            }
            sizes.push(size);
        }
        (label, sizes)
    }

    /// Clears the pieces under `fraction` of the largest one's area (as the silhouette drops them).
    fn drop_small_pieces(&self, mask: &mut Mask, fraction: f64) {
        let (label, sizes) = self.pieces(mask);
        let largest = sizes.iter().copied().max().unwrap_or(0) as f64;
        for (m, &l) in mask.iter_mut().zip(&label) {
            if l != u32::MAX && (sizes[l as usize] as f64) < fraction * largest {
                *m = false;
            }
        }
    }

    /// Whether pixel `k` of `mask` is set with an unset 4-neighbour.
    fn on_boundary(&self, mask: &Mask, k: usize) -> bool {
        let w = self.width;
        mask[k] && (!mask[k - 1] || !mask[k + 1] || !mask[k - w] || !mask[k + w])
    }

    /// `mask` grown by `r` mm (a disc of radius `r` stamped on every boundary pixel), or shrunk
    /// by `-r` when `r` is negative (the unset pixels grown instead).
    fn grown(&self, mask: &Mask, r: f64) -> Mask {
        if r < 0.0 {
            let mut inverse: Mask = mask.iter().map(|m| !m).collect();
            inverse = self.grown_inner(&inverse, -r);
            return inverse.iter().map(|m| !m).collect();
        }
        self.grown_inner(mask, r)
    }

    fn grown_inner(&self, mask: &Mask, r: f64) -> Mask {
        let (w, h) = (self.width as isize, self.height as isize);
        let rp = r / self.pixel;
        let reach = rp.floor() as isize;
        let disc: Vec<(isize, isize)> = (-reach..=reach)
            .flat_map(|dj| (-reach..=reach).map(move |di| (di, dj)))
            .filter(|&(di, dj)| ((di * di + dj * dj) as f64) <= rp * rp)
            .collect();
        let mut out = mask.clone();
        for j in 1..h - 1 {
            for i in 1..w - 1 {
                let k = (j * w + i) as usize;
                if !self.on_boundary(mask, k) {
                    continue;
                }
                for &(di, dj) in &disc {
                    let (x, y) = (i + di, j + dj);
                    if x > 0 && y > 0 && x < w - 1 && y < h - 1 {
                        out[(y * w + x) as usize] = true;
                    }
                }
            }
        }
        out
    }

    /// Sets the pixels whose centres are in the view rectangle `[x0, y0] – [x1, y1]`.
    fn fill_rect(&self, mask: &mut Mask, [x0, y0, x1, y1]: [f64; 4]) {
        for j in 1..self.height - 1 {
            for i in 1..self.width - 1 {
                let c = self.centre(i, j);
                if c.x >= x0 && c.x <= x1 && c.y >= y0 && c.y <= y1 {
                    mask[j * self.width + i] = true;
                }
            }
        }
    }

    /// Adds the base tab `W × H` to the outline `mask` by the rule of the vector outline
    /// (outline.rs `tab_rectangle`): under the lowest point, centred on the footprint (the set
    /// pixels within 5 % of the height, at least 1 mm, of the bottom), its top raised by up to `H`
    /// to the lowest crossing of the outline across its width. Returns the tab
    /// `[xmin, ymin, xmax, ymax]` (view mm).
    fn add_tab(&self, mask: &mut Mask, [w, h]: [f64; 2]) -> [f64; 4] {
        let half = self.pixel / 2.0;
        let set: Vec<DVec2> =
            (0..mask.len()).filter(|&k| mask[k]).map(|k| self.centre(k % self.width, k / self.width)).collect();
        let y_min = set.iter().map(|p| p.y).fold(f64::INFINITY, f64::min) - half;
        let y_max = set.iter().map(|p| p.y).fold(f64::NEG_INFINITY, f64::max) + half;
        let band = (0.05 * (y_max - y_min)).max(1.0);
        let (fx0, fx1) = set
            .iter()
            .filter(|p| p.y + half >= y_max - band)
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| (a.min(p.x - half), b.max(p.x + half)));
        let cx = (fx0 + fx1) / 2.0;
        let (x0, x1) = (cx - w / 2.0, cx + w / 2.0);
        // The bottom of each column across the tab; the highest of them is where the tab's top
        // may rise to.
        let mut bottoms = vec![f64::NEG_INFINITY; self.width];
        for p in &set {
            if p.x >= x0 && p.x <= x1 {
                let i = ((p.x - self.origin.x) / self.pixel) as usize;
                bottoms[i] = bottoms[i].max(p.y + half);
            }
        }
        let top = bottoms.iter().copied().filter(|b| b.is_finite()).fold(y_max, f64::min);
        let overlap = 0.5f64.min(h / 2.0);
        let y_top = top.max(y_max - h) - overlap;
        self.fill_rect(mask, [x0, y_top, x1, y_max + h]);
        [x0, y_max, x1, y_max + h]
    }

    /// Joins the pieces of `mask` to the largest one by `width`-wide bridges across the shortest
    /// gap, the nearest piece first (as the vector outline does).
    fn bridge(&self, mask: &mut Mask, width: f64) {
        for _ in 0..16 {
            let (label, sizes) = self.pieces(mask);
            if sizes.len() < 2 {
                return;
            }
            let main = (0..sizes.len()).max_by_key(|&i| sizes[i]).expect("pieces") as u32;
            let boundary = |keep: &dyn Fn(u32) -> bool| -> Vec<DVec2> {
                let all: Vec<usize> = (0..mask.len())
                    .filter(|&k| label[k] != u32::MAX && keep(label[k]) && self.on_boundary(mask, k))
                    .collect();
                // At most 4,000 points a side: the gap is found to a few pixels, enough for a bridge.
                let step = all.len().div_ceil(4000).max(1);
                all.into_iter().step_by(step).map(|k| self.centre(k % self.width, k / self.width)).collect()
            };
            let (ours, others) = (boundary(&|l| l == main), boundary(&|l| l != main));
            let mut best = (f64::INFINITY, DVec2::ZERO, DVec2::ZERO);
            for &p in &others {
                for &q in &ours {
                    let d = p.distance_squared(q);
                    if d < best.0 {
                        best = (d, p, q);
                    }
                }
            }
            let (_, p, q) = best;
            let r = width / 2.0;
            for j in 1..self.height - 1 {
                for i in 1..self.width - 1 {
                    let c = self.centre(i, j);
                    if super::outline::point_segment(c, p, q).0 <= r {
                        mask[j * self.width + i] = true;
                    }
                }
            }
        }
    }

    /// The boundary loops of `mask` by marching squares between pixel centres (diagonal pixels
    /// joined), in view mm; with the holes filled they are the outer boundaries of its pieces.
    fn loops(&self, mask: &Mask) -> Vec<Vec<DVec2>> {
        let w = self.width;
        let at = |i: usize, j: usize| mask[j * w + i];
        // Edge ids: 2·(j·w + i) the edge from pixel (i, j) to (i + 1, j); + 1 to (i, j + 1).
        let mut next = vec![u32::MAX; 2 * w * self.height];
        for j in 0..self.height - 1 {
            for i in 0..w - 1 {
                // Corners a b c d walked around the cell, and the edge leaving each.
                let v = [at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1)];
                if v.iter().all(|&x| x) || v.iter().all(|&x| !x) {
                    continue;
                }
                let edges = [2 * (j * w + i), 2 * (j * w + i + 1) + 1, 2 * ((j + 1) * w + i), 2 * (j * w + i) + 1];
                // Each edge leaving the set (1 -> 0 in the walk) joins the next crossing, which
                // enters it; neighbours walk their shared edge the other way, so the chains agree.
                for k in 0..4 {
                    if v[k] && !v[(k + 1) % 4] {
                        let into =
                            (1..4).map(|s| (k + s) % 4).find(|&m| !v[m] && v[(m + 1) % 4]).expect("a crossing back");
                        next[edges[k]] = edges[into] as u32;
                    }
                }
            }
        }
        let point = |e: usize| {
            let (cell, vertical) = (e / 2, e % 2 == 1);
            let (i, j) = ((cell % w) as f64, (cell / w) as f64);
            let (x, y) = if vertical { (i, j + 0.5) } else { (i + 0.5, j) };
            self.origin + DVec2::new(x + 0.5, y + 0.5) * self.pixel
        };
        let mut out = Vec::new();
        for start in 0..next.len() {
            if next[start] == u32::MAX {
                continue;
            }
            let mut chain = Vec::new();
            let mut e = start;
            while next[e] != u32::MAX {
                chain.push(point(e));
                let n = next[e] as usize;
                next[e] = u32::MAX;
                e = n;
            }
            if chain.len() >= 3 {
                out.push(chain);
            }
        }
        out
    }

    /// The parts of `lines` inside `region` (within one pixel of a set pixel: the vector clip's
    /// tolerance at the thumbnail's pixel), each line sampled at half-pixel steps.
    fn clip(&self, lines: &[Vec<DVec2>], region: &Mask) -> Vec<Vec<DVec2>> {
        let w = self.width;
        let inside = |p: DVec2| {
            self.index_of(p).is_some_and(|(i, j)| {
                (i.saturating_sub(1)..=(i + 1).min(w - 1))
                    .any(|x| (j.saturating_sub(1)..=(j + 1).min(self.height - 1)).any(|y| region[y * w + x]))
            })
        };
        let step = self.pixel / 2.0;
        let mut out = Vec::new();
        let mut flush = |current: &mut Vec<DVec2>| {
            if current.len() >= 2 {
                out.push(std::mem::take(current));
            }
            current.clear();
        };
        for line in lines {
            let mut current: Vec<DVec2> = Vec::new();
            // The end of the inside run so far (straight runs stay one segment).
            let mut pending: Option<DVec2> = None;
            for s in line.windows(2) {
                let (a, b) = (s[0], s[1]);
                let n = (a.distance(b) / step).ceil().max(1.0) as usize;
                for k in 0..n {
                    let (p, q) = (a.lerp(b, k as f64 / n as f64), a.lerp(b, (k + 1) as f64 / n as f64));
                    if inside((p + q) / 2.0) {
                        if current.is_empty() {
                            current.push(p);
                        }
                        pending = Some(q);
                    } else {
                        current.extend(pending.take());
                        flush(&mut current);
                    }
                }
                current.extend(pending.take());
            }
            flush(&mut current);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid() -> Grid {
        Grid { origin: DVec2::new(-30.0, -30.0), pixel: 0.25, width: 240, height: 240 }
    }

    fn disc(g: &Grid, centre: DVec2, r: f64) -> Mask {
        let mut m = vec![false; g.width * g.height];
        for j in 1..g.height - 1 {
            for i in 1..g.width - 1 {
                m[j * g.width + i] = g.centre(i, j).distance(centre) <= r;
            }
        }
        m
    }

    /// A disc's boundary is one loop on its circle (to a pixel), its hole filled; grown by 4 mm
    /// it is the disc of radius r + 4.
    #[test]
    fn a_disc_traces_as_one_circle_and_grows_by_the_offset() {
        let g = grid();
        let mut m = disc(&g, DVec2::ZERO, 10.0);
        let ring = disc(&g, DVec2::ZERO, 4.0);
        for (a, b) in m.iter_mut().zip(&ring) {
            *a &= !b;
        }
        g.fill_holes(&mut m);
        let loops = g.loops(&m);
        assert_eq!(loops.len(), 1, "the hole is filled: one outer loop");
        for p in &loops[0] {
            assert!((p.length() - 10.0).abs() < 0.3, "{p}");
        }
        let area = loop_area(&loops[0]);
        assert!((area / (std::f64::consts::PI * 100.0) - 1.0).abs() < 0.02, "{area}");
        let grown = g.loops(&g.grown(&m, 4.0));
        assert_eq!(grown.len(), 1);
        for p in &grown[0] {
            assert!((p.length() - 14.0).abs() < 0.3, "{p}");
        }
    }

    /// Two discs 10 mm apart are joined by a bridge into one piece; a piece under the fraction
    /// of the largest is dropped; lines are clipped to the region.
    #[test]
    fn pieces_are_bridged_dropped_and_clip_lines() {
        let g = grid();
        let mut m = disc(&g, DVec2::new(-12.0, 0.0), 6.0);
        for (a, b) in m.iter_mut().zip(&disc(&g, DVec2::new(10.0, 0.0), 6.0)) {
            *a |= b;
        }
        for (a, b) in m.iter_mut().zip(&disc(&g, DVec2::new(0.0, 20.0), 0.5)) {
            *a |= b;
        }
        g.drop_small_pieces(&mut m, 0.05);
        assert_eq!(g.pieces(&m).1.len(), 2, "the 0.5 mm speck is dropped");
        let mut joined = m.clone();
        g.bridge(&mut joined, 4.0);
        assert_eq!(g.pieces(&joined).1.len(), 1, "one piece after the bridge");
        assert!(joined[g.index_of(DVec2::new(-1.0, 0.0)).map(|(i, j)| j * g.width + i).unwrap()]);
        let clipped = g.clip(&[vec![DVec2::new(-25.0, 0.0), DVec2::new(25.0, 0.0)]], &m);
        assert_eq!(clipped.len(), 2, "{clipped:?}");
        for l in &clipped {
            let (a, b) = (l[0].x.min(l[l.len() - 1].x), l[0].x.max(l[l.len() - 1].x));
            assert!((b - a - 12.0).abs() < 1.0, "each disc keeps its 12 mm chord: {a}..{b}");
        }
    }
}
