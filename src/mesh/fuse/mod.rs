//! Volumetric fusion: one surface from a raw scan's overlapping passes, holes and floaters.
//!
//! Hand-held and turntable scanners deliver several overlapping passes of the same surface, holes
//! where they could not see, and floating crumbs. [`fuse`] turns such a triangle soup into one
//! surface before the wireframe is made:
//! 1. [`field::splat`]: every face deposits area-weighted samples (position, outward normal) into
//!    a sparse grid of voxels ([`grid::BlockGrid`], 8³ blocks allocated only where there is
//!    surface), so each voxel holds the mean tangent plane of all passes that saw it;
//! 2. [`field::distances`]: the signed distance at each grid point from the planes of the cells
//!    around it (Curless–Levoy's truncated distance with weights, truncated at one voxel);
//! 3. [`nets`]: the zero level by surface nets, only in observed cells, its open borders trimmed
//!    back to the samples ([`nets::trim_unobserved_border`]);
//! 4. [`pieces`]: floaters dropped (pieces under [`FuseOptions::floater_share`] of the largest);
//! 5. [`holes`]: holes up to `close_holes_mm` across capped with a smooth membrane;
//! 6. [`zip`]: narrow gaps whose two borders face each other across at most `close_holes_mm`
//!    (slits, the strip between two pieces) joined by a relaxed strip of triangles, and the
//!    small loops left at the strips' ends capped by a second pass of [`holes`].
//!
//! Why this method (measured on the six scans, release build, this 2-core machine; see the
//! branch's notes): the distance is accumulated only along each pass's own normals, so it needs
//! no inside/outside decision for the whole volume. A flood fill from outside, generalised
//! winding numbers or screened Poisson all need a closed-ish surface to tell inside from outside:
//! on an open one-sided range map (the face scan) they either inflate the open back into a blob
//! or need its missing back invented, and the Poisson solve over the volume is the slowest of
//! them at the Buddha's 2 M triangles. The plane-per-voxel field keeps a one-sided sheet a sheet,
//! averages the Buddha's 18 overlapping passes into one layer, and costs one pass over the
//! triangles plus work proportional to the surface (not the volume). Its limit: surface closer
//! than about a voxel to another surface facing the other way (a wall under two voxels thick) is
//! resolved from the side with more samples only.
//!
//! The face range map, zipped (release build, this 2-core machine): it fused into 2 pieces, the
//! face and its left ear, with 9 loops left open, among them slits on the forehead and at the
//! hairline up to 100 mm long but under 13 mm wide, which the caps (loops up to
//! `close_holes_mm` = 13.0 mm across) cannot take. The ear is a piece of its own in the scan,
//! its border 10.0 mm from the face's at the closest and within 13 mm of it over 32 mm: the side
//! of the head, which the scanner saw only at a grazing angle. The zipper ([`zip`], 3 passes)
//! now lays 50 strips: the ear joins the cheek through strips 10–12.5 mm across (rows of 14
//! points at the 0.81 mm voxel), the forehead slit and most of the hairline's close, and the
//! second cap pass takes the small loops left at the strips' ends: 1 piece, 63 holes capped, 7
//! loops left open (the outer border, the wide gaps of the hair at the top, a notch at the
//! hairline, and stretches under the chin whose borders do not face each other or where the
//! partner stretch is under 0.4 of the other's length, a fan), Hausdorff unchanged (0.87 mm:
//! strips and caps are not measured against the input). `--style field` plate: largest_share
//! 0.960 → 1.000, fill 0.999 → 0.998; `--style grid`: largest_share 0.982 → 0.999, fill 0.932 →
//! 0.950. Left open on purpose: gaps wider than the limit (the hair's), borders that face away
//! from each other or are the two sides of a thin wall (opposite normals), and every gap of a
//! scan of overlapping passes ([`ZIP_MAX_LAYERS`]: the Buddha, which fuses as before).

pub mod field;
pub mod grid;
pub mod holes;
pub mod nets;
pub mod pieces;
pub mod zip;

use crate::error::{Error, Result};
use crate::mesh::simplify::hausdorff::{directed_distance, TriangleGrid};
use crate::mesh::Mesh;
use glam::{DVec3, Vec3};
use serde::Serialize;
use std::time::Instant;

/// Voxels the fusion may allocate (about 36 bytes each, so about 580 MB): the documented budget.
/// A voxel size that would need more is refused, naming the size that fits.
pub const MAX_VOXELS: usize = 16_000_000;

/// Entries of the dense block table (one per 8³ voxels of the bounding box, 4 bytes each) allowed
/// per allocated voxel of the budget: the table stays under 1/8 of it.
const TABLE_SHARE: f64 = 0.125;

/// Allocated voxels per voxel² of input surface, at most (a surface crossing an 8³ block fills
/// about 64 of its 512 voxels, and the neighbour blocks come on top): used to name a voxel
/// that fits when the table check refuses one.
const VOXELS_PER_AREA: f64 = 24.0;

/// Auto mode fuses a single-piece mesh when more than this share of its faces' edges are open
/// (boundary edges ÷ faces): a reconstruction with a few holes in its base (the bunny: 0.3%) is
/// left alone, a raw range map (the face: 2.5%) is fused.
pub const AUTO_BOUNDARY_SHARE: f64 = 0.01;

/// Passes of the zipper at most (each joins what the strips of the one before left facing).
const ZIP_PASSES: usize = 3;

/// The zipper runs on scans of at most this many layers (input area ÷ fused area before the
/// caps). Where passes overlap (the Buddha: 3.3 layers), a gap none of them saw is a crevice deep
/// in the shape, between an arm and the body, and a strip across it is a web: on the Buddha it
/// took the field plate's largest_share from 0.992 to 0.971 and its fill from 0.977 to 0.956.
/// One range map (the face: 0.97 layers) misses surface it saw at a grazing angle (the side of
/// the head, slits at the hairline), and the strips stand for that.
pub const ZIP_MAX_LAYERS: f64 = 1.5;

/// How to fuse.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FuseOptions {
    /// Voxel edge (mm); `None`: [`default_voxel_mm`] for the plate below.
    pub voxel_mm: Option<f64>,
    /// Holes up to this diameter (mm) are closed; `None`: 5% of the bounding-box diagonal.
    pub close_holes_mm: Option<f64>,
    /// The plate (mm) the default voxel is derived from.
    pub plate_mm: [f64; 2],
    /// Wireframe quads on the plate, for the default voxel.
    pub quads: u32,
    /// Pieces of the fused surface with less than this share of the largest one's area are
    /// floaters and dropped (0.01).
    pub floater_share: f64,
    /// A piece less than this many voxels across is a floater whatever its share (4).
    pub min_piece_voxels: f64,
    /// Allocated-voxel budget ([`MAX_VOXELS`]).
    pub max_voxels: usize,
    /// Measure the Hausdorff distance to the input (area samples per direction; 0 skips it).
    pub hausdorff_samples: usize,
}

impl Default for FuseOptions {
    fn default() -> Self {
        Self {
            voxel_mm: None,
            close_holes_mm: None,
            plate_mm: [150.0, 200.0],
            quads: crate::pipeline::DEFAULT_QUADS,
            floater_share: 0.01,
            min_piece_voxels: 4.0,
            max_voxels: MAX_VOXELS,
            hausdorff_samples: 20_000,
        }
    }
}

impl FuseOptions {
    /// Checks the sizes: finite and > 0 where given.
    pub fn validate(&self) -> Result<()> {
        if let Some(v) = self.voxel_mm {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::input(format!("--voxel must be a number > 0 mm, got {v}")));
            }
        }
        if let Some(c) = self.close_holes_mm {
            if !(c.is_finite() && c >= 0.0) {
                return Err(Error::input(format!("--close-holes must be a number ≥ 0 mm, got {c}")));
            }
        }
        Ok(())
    }
}

/// What [`fuse`] did; serialises to `fuse --json` (and `fuse` in `run`'s report).
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct FuseReport {
    /// Overlapping passes: input pieces holding at least 1% of the input's area each.
    pub passes_detected: usize,
    /// Vertex-connected pieces of the input.
    pub pieces_in: usize,
    /// Pieces of the fused surface (after floaters were dropped).
    pub pieces_out: usize,
    /// Holes capped.
    pub holes_closed: usize,
    /// Holes left open (larger than `close_holes_mm` and not zipped).
    pub holes_left_open: usize,
    /// Narrow gaps joined by a strip ([`zip`]): slits and the gaps between pieces whose borders
    /// face each other across at most `close_holes_mm`.
    pub gaps_zipped: usize,
    /// The hole-size limit used (mm).
    pub close_holes_mm: f64,
    /// Voxel edge used (mm).
    pub voxel_mm: f64,
    /// Input faces.
    pub faces_in: usize,
    /// Faces of the fused surface.
    pub faces_out: usize,
    /// Fused pieces dropped as floaters.
    pub floaters_dropped: usize,
    /// Mean number of layers the input has over the fused surface (input area ÷ fused area).
    pub layers: f64,
    /// Symmetric Hausdorff distance (mm): the larger of the two directions below (`None` when
    /// not measured).
    pub hausdorff_mm: Option<f64>,
    /// From the input's largest piece to the fused surface (mm).
    pub hausdorff_in_to_out_mm: Option<f64>,
    /// From the fused surface, caps left out (they have no input to be near), to the input (mm).
    pub hausdorff_out_to_in_mm: Option<f64>,
    /// Wall time (s), the Hausdorff measurement included.
    pub seconds: f64,
    /// Voxels allocated at the peak.
    pub peak_voxels: usize,
}

/// Whether a scan needs fusing, and why (auto mode).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FuseNeed {
    /// The verdict.
    pub fuse: bool,
    /// Vertex-connected pieces.
    pub pieces: usize,
    /// Boundary edges ÷ faces (only measured on a one-piece mesh).
    pub boundary_share: f64,
    /// In words.
    pub reason: String,
}

/// The auto-mode test: a scan is fused when it is in more than one piece (overlapping passes,
/// floaters, detached parts) or when more than [`AUTO_BOUNDARY_SHARE`] of its edges per face are
/// open (holes, the open border of a range map). The clean reconstructions (one closed or nearly
/// closed piece) are left as they are.
pub fn needs_fusion(mesh: &Mesh) -> FuseNeed {
    let pieces = pieces::pieces(mesh).count();
    if pieces > 1 {
        return FuseNeed { fuse: true, pieces, boundary_share: 0.0, reason: format!("{pieces} pieces") };
    }
    let open: usize = holes::boundary_edge_count(&mesh.faces);
    let share = open as f64 / mesh.faces.len().max(1) as f64;
    let fuse = share > AUTO_BOUNDARY_SHARE;
    let reason = if fuse {
        format!("{open} open edges ({:.1}% of faces)", 100.0 * share)
    } else {
        format!("one piece, {open} open edges ({:.2}% of faces): clean", 100.0 * share)
    };
    FuseNeed { fuse, pieces, boundary_share: share, reason }
}

/// The default voxel (mm): a quarter of the wireframe's line spacing on the plate, mapped back to
/// the model. The spacing is that of `quads` square cells on the plate; the model's two largest
/// extents fit the plate's two sides.
pub fn default_voxel_mm(lo: Vec3, hi: Vec3, plate_mm: [f64; 2], quads: u32) -> f64 {
    let mut ext = (hi - lo).as_dvec3().to_array();
    ext.sort_by(|a, b| b.total_cmp(a));
    let (p1, p2) = (plate_mm[0].max(plate_mm[1]), plate_mm[0].min(plate_mm[1]));
    let scale = (p1 / ext[0].max(1e-9)).min(p2 / ext[1].max(1e-9));
    let spacing = (p1 * p2 / f64::from(quads.max(1))).sqrt();
    0.25 * spacing / scale
}

/// Fuses `mesh` (mm) into one surface; see the module docs. Errors (input, exit 2): a bad size,
/// a voxel that would need more than [`FuseOptions::max_voxels`] (naming the size that fits), a
/// mesh without faces, and a scan that fuses to nothing but floaters.
pub fn fuse(mesh: &Mesh, options: &FuseOptions) -> Result<(Mesh, FuseReport)> {
    let start = Instant::now();
    // EDGELIT_TRACE_FUSE=1: each step's wall time on stderr (for measuring, as the simplifier's).
    let trace = std::env::var_os("EDGELIT_TRACE_FUSE").is_some();
    let lap = |what: &str| {
        if trace {
            eprintln!("fuse: {what} done at {:.3} s", start.elapsed().as_secs_f64());
        }
    };
    options.validate()?;
    let (lo, hi) = mesh.bounds().ok_or_else(|| Error::input("fuse: the mesh has no faces"))?;
    let diagonal = (hi - lo).as_dvec3().length();
    let voxel = options.voxel_mm.unwrap_or_else(|| default_voxel_mm(lo, hi, options.plate_mm, options.quads));
    let close_holes_mm = options.close_holes_mm.unwrap_or(0.05 * diagonal);
    let input_area = mesh.surface_area();
    check_table(lo, hi, input_area, voxel, options.max_voxels)?;

    let input_pieces = pieces::pieces(mesh);
    lap("input pieces");
    let mut g = grid::BlockGrid::new(lo, hi, voxel as f32);
    // The budget is checked as the blocks are allocated; a refusal projects the whole scan's
    // need from the share of faces done and names the voxel that brings it under the limit.
    let max = options.max_voxels;
    if let Err(done) = field::splat(mesh, &mut g, max) {
        let projected = g.allocated_voxels() as f64 * mesh.faces.len() as f64 / done.max(1) as f64 * 2.5;
        return Err(budget_error(voxel, projected as usize, max, voxel * (projected / max as f64).sqrt() * 1.1));
    }
    g.allocate_corner_blocks();
    lap("splat");
    let peak_voxels = g.allocated_voxels();
    if peak_voxels > max {
        let fits = voxel * (peak_voxels as f64 / max as f64).sqrt() * 1.1;
        return Err(budget_error(voxel, peak_voxels, max, fits));
    }
    field::distances(&mut g);
    lap("distances");
    let points = nets::place_vertices(&mut g);
    let mut faces = nets::faces(&g, &points);
    nets::trim_unobserved_border(&g, &mut faces, &points);
    lap("surface nets");
    drop(g);

    // Floaters: small against the largest piece, or only a few voxels across.
    let surface = pieces::compact(&points, faces);
    let fused_pieces = pieces::pieces(&surface);
    let largest = fused_pieces.largest().map_or(0.0, |i| fused_pieces.area[i]);
    let min_across = options.min_piece_voxels * voxel;
    let keep =
        |i: usize| fused_pieces.area[i] >= options.floater_share * largest && fused_pieces.diagonal[i] >= min_across;
    let kept = (0..fused_pieces.count()).filter(|&i| keep(i)).count();
    if kept == 0 {
        let widest = fused_pieces.diagonal.iter().copied().fold(0.0, f64::max);
        return Err(Error::input(format!(
            "fuse: every piece is a floater: the {} fused pieces are at most {widest:.2} mm across, under \
             {} voxels of {voxel:.3} mm; nothing is left to make a wireframe of (try a smaller --voxel)",
            fused_pieces.count(),
            options.min_piece_voxels
        )));
    }
    let surface = pieces::keep_pieces(&surface, &fused_pieces, keep);
    lap("floaters");
    let observed_faces = surface.faces.len();
    let observed_layers = input_area / surface.surface_area().max(f64::MIN_POSITIVE);
    let (mut points, mut faces) = (surface.points, surface.faces);
    // Caps first (a round hole takes a cap better than a strip), then the zipper on the narrow
    // gaps the caps left, then caps again for the small loops at the ends of the strips.
    let capped = holes::close_holes(&mut points, &mut faces, close_holes_mm, voxel as f32, holes::Walk::InOrder);
    // Zipped again where the first strips' end columns face each other across what is left of a
    // gap (two strips side by side along one ear), until nothing more is joined; only a scan of
    // about one layer (see ZIP_MAX_LAYERS).
    let mut gaps_zipped = 0;
    let passes = if observed_layers <= ZIP_MAX_LAYERS { ZIP_PASSES } else { 0 };
    for _ in 0..passes {
        let zipped = zip::zip_gaps(&mut points, &mut faces, close_holes_mm, voxel as f32);
        gaps_zipped += zipped;
        if zipped == 0 {
            break;
        }
    }
    let holes = if gaps_zipped > 0 {
        let after = holes::close_holes(&mut points, &mut faces, close_holes_mm, voxel as f32, holes::Walk::ChainsFirst);
        holes::HoleReport { closed: capped.closed + after.closed, left_open: after.left_open }
    } else {
        capped
    };
    let fused = Mesh::new(points, faces);
    let pieces_out = if gaps_zipped > 0 { pieces::pieces(&fused).count() } else { kept };
    let fused_area = fused.surface_area();
    lap("holes");

    let passes_detected = input_pieces.area.iter().filter(|&&a| a >= 0.01 * input_area).count().max(1);
    let (h_in, h_out) = if options.hausdorff_samples > 0 {
        let (a, b) = hausdorff_to_input(mesh, &input_pieces, &fused, observed_faces, options.hausdorff_samples);
        (Some(a), Some(b))
    } else {
        (None, None)
    };
    lap("hausdorff");
    let report = FuseReport {
        passes_detected,
        pieces_in: input_pieces.count(),
        pieces_out,
        holes_closed: holes.closed,
        holes_left_open: holes.left_open,
        gaps_zipped,
        close_holes_mm,
        voxel_mm: voxel,
        faces_in: mesh.faces.len(),
        faces_out: fused.faces.len(),
        floaters_dropped: fused_pieces.count() - kept,
        layers: if fused_area > 0.0 { input_area / fused_area } else { 0.0 },
        hausdorff_mm: h_in.zip(h_out).map(|(a, b)| a.max(b)),
        hausdorff_in_to_out_mm: h_in,
        hausdorff_out_to_in_mm: h_out,
        seconds: start.elapsed().as_secs_f64(),
        peak_voxels,
    };
    Ok((fused, report))
}

/// Refuses a voxel so small that the dense block table of the bounding box (one slot per 8³
/// voxels) alone would pass [`TABLE_SHARE`] of the budget, naming the size that fits.
fn check_table(lo: Vec3, hi: Vec3, area: f64, voxel: f64, max_voxels: usize) -> Result<()> {
    let ext = (hi - lo).as_dvec3() + DVec3::splat(5.0 * voxel);
    let volume = ext.x * ext.y * ext.z;
    let table = volume / (voxel * grid::BLOCK as f64).powi(3);
    let allowed = TABLE_SHARE * max_voxels as f64;
    if table <= allowed {
        return Ok(());
    }
    let by_table = (volume / allowed).cbrt() / grid::BLOCK as f64;
    let by_area = (VOXELS_PER_AREA * area / max_voxels as f64).sqrt();
    let fits = by_table.max(by_area) * 1.05;
    Err(budget_error(voxel, (table / TABLE_SHARE) as usize, max_voxels, fits))
}

fn budget_error(voxel: f64, needed: usize, limit: usize, fits: f64) -> Error {
    Error::input(format!(
        "fuse: --voxel {voxel} mm needs about {needed} voxels, over the limit of {limit} voxels \
         (about {} MB); --voxel {fits:.3} or larger fits",
        limit * 36 / 1_000_000
    ))
}

/// The two directed Hausdorff distances (mm): from the input's largest piece to the whole fused
/// surface, and from the fused surface's first `observed_faces` faces (the caps come after them)
/// to the whole input.
fn hausdorff_to_input(
    input: &Mesh,
    input_pieces: &pieces::Pieces,
    fused: &Mesh,
    observed_faces: usize,
    samples: usize,
) -> (f64, f64) {
    let largest = input_pieces.largest().unwrap_or(0) as u32;
    let main = pieces::keep_pieces(input, input_pieces, |i| i as u32 == largest);
    let observed = Mesh::new(fused.points.clone(), fused.faces[..observed_faces].to_vec());
    let (ilo, ihi) = input.bounds().expect("the input has faces");
    let (flo, fhi) = fused.bounds().unwrap_or((ilo, ihi));
    let (lo, hi) = (ilo.min(flo).as_dvec3(), ihi.max(fhi).as_dvec3());
    rayon::join(
        || directed_distance(&main, &TriangleGrid::build(fused, lo, hi), samples, 0x0f05_e001),
        || directed_distance(&observed, &TriangleGrid::build(input, lo, hi), samples, 0x0f05_e002),
    )
}

#[cfg(test)]
mod tests;
