//! The subject's own frame: which way is up and which side is the front of a scanned head, bust or
//! figure, from its geometry alone (the paper, §III intro: rotate the mesh "to a better visual
//! orientation according to the visual attributes of the object").
//!
//! [`find_frame`] works on an area-weighted sample of the surface (about 3,000 points with their
//! face normals, so a densely scanned patch does not outweigh the rest) in three steps:
//!
//! 1. **Mirror plane.** People, animals and most figures are left-right symmetric. Candidate plane
//!    normals (the principal axes and a spread of directions over the sphere) through the centroid
//!    are scored by how far the mirrored samples land from the surface (nearest sample, R*-tree;
//!    a mirrored normal that disagrees with its match counts as a miss); the best few are refined
//!    ICP-style: each sample is paired with the nearest sample to its mirror image, and the plane
//!    becomes the one that bisects the pairs. `symmetry_error` is the mean mirror distance over
//!    the diagonal of the bounding box; under [`FrameOptions::symmetry_max_error`] the plane is
//!    used (up and front then lie in it).
//! 2. **Up**, from the subject only (a turned copy gives the same up relative to the subject; the
//!    file's axes never move the line). Its line first:
//!    - a one-sided scan (a range map): across the direction it was scanned from, in the mirror
//!      plane (`normals`). That direction is the scanner's line of sight, found as the direction
//!      the whole sheet faces with a margin (`scanner_direction`), not the mean normal, which a
//!      face's brow and nose tip 7° down; the mirror plane is then fitted again about it (a face
//!      is scanned frontally: its plane contains the line of sight), which leaves one angle to
//!      fit finely on a denser sample (`plane_about`). On the face range map this takes the up
//!      from 10° to 4.5° off the table's, the rest being the head's own roll in the scan;
//!    - a mirror-symmetric subject: the **face's own vertical** — the long direction, in the
//!      mirror plane, of the surface facing the front (normals within `FACE_COS`; of the two
//!      sides, the more elongated region: a face or a chest is taller than wide, the back of a
//!      head is round), iterated from the long axis until it settles (`face`). Then, when a
//!      **support** lies within `SUPPORT_MAX_DEGREES` of that line — a planar outward region
//!      at an end (a band `SUPPORT_SLAB` of the extent thick, normals within 20° of outward):
//!      a figure's soles, a pedestal, a level cut base — its own mean normal is the exact up
//!      and its end the bottom (`base`);
//!    - otherwise (no plane, or a weak one: over `WEAK_PLANE` of the limit) the largest flat
//!      outward region when it holds `base_min_fraction` (`base`), else the principal axis
//!      (`pca`).
//!
//!    **The order of the cues, and why**, measured on the meshes `run` builds (fused where it
//!    fuses, repaired, simplified; angles to the table's up in `../shared/scans/README.md`,
//!    area-weighted samples). The long axis in the mirror plane is 30° off on Igea, 7° on
//!    Nefertiti, 16° on the armadillo; the face's vertical is within 1° on Igea and Nefertiti
//!    but 19° on the armadillo, which leans forward. A support beats every other cue, the
//!    face's vertical and its narrower end included, because what a subject stands on is what
//!    a viewer calls level and its outward side is the bottom: it gives the line and the sign
//!    at once. It must come first for seated and standing figures on a pedestal, which are
//!    wider at the base than at the head: the narrower-end rule alone stands the fused Buddha
//!    on its head. Supports are tried in this order:
//!    1. a large one (`PEDESTAL_MIN_FRACTION`, 3% of the surface) flush with the narrower end:
//!       a bust's cut base (Nefertiti's, 0.4° off; her flat crown at the wider end is larger
//!       but is the top);
//!    2. a large planar one at the wider end, up to `PEDESTAL_RECESS` behind the end: a
//!       pedestal (the fused Buddha's capped underside holds 3–4% of the surface, set back 5%
//!       of the height behind the pedestal's rim, and is 1° off; the demo bust's base under
//!       shoulders wider than its head). Igea's flat hair at the wider end holds 2%: not taken;
//!    3. a small one (`SUPPORT_MIN_FRACTION`) flush with the narrower end: the armadillo's
//!       soles (2° off).
//!
//!    Its normal is the region's own, not forced into the mirror plane (the fused Buddha's
//!    plane is 4° from its pedestal's normal). Without a support, the bottom of the face's
//!    vertical is its narrower end across the mirror plane (a neck under a head, legs under a
//!    body, a chin under a brow) when the widths differ by `WIDTH_MIN_MARGIN` (Igea, 1° off).
//!    Otherwise the end of the line with more flat, outward-facing surface in its last
//!    `END_SLAB` of the extent is the bottom (a cut base, feet, a belly). Only when that cue
//!    is within `SIGN_MIN_MARGIN` does the file's convention (the positive world axis is up)
//!    pick the sign — never the line — (`+file` in `up_source`).
//! 3. **Front.** A one-sided scan (a range map: the mean surface normal is far from zero) is seen
//!    from its scanner's line of sight, level (`front_source` `normals`). Otherwise the front is one of the
//!    two directions in the mirror plane perpendicular to up (or, without a plane, one of the
//!    horizontal directions), chosen by **surface detail**: the area-weighted local curvature of
//!    the surface that faces the viewer, per unit of that surface (`detail`). A face (nose, brow,
//!    eye sockets, lips) is more curved than the back of a head, a robe or a shell; the measure is
//!    per visible area so that the larger side does not win by size alone.
//!
//! `confidence` in [0, 1] says how clear each decision was (the margin of the winning cue over
//! the runner-up, and the symmetry). A scan without volume (a plane, a line, one triangle) has no
//! front: the file's axes are returned with a `warning`.

use crate::mesh::quad::axis::{principal_frame, symmetric_eigen};
use crate::mesh::{triangle_area, Mesh};
use crate::view::orient::nearest_world_axis;
use glam::DVec3;
use rayon::prelude::*;
use rstar::primitives::GeomWithData;
use rstar::RTree;

/// The face's region: samples whose normal is within this cosine of the face side (about 73°).
const FACE_COS: f64 = 0.3;
/// A support (base, pedestal, feet) in the mirror plane: the samples within this fraction of the
/// extent from the end, with normals within `SUPPORT_COS` of outward...
const SUPPORT_SLAB: f64 = 0.01;
/// ...(20°)...
const SUPPORT_COS: f64 = 0.939_692_620_785_908_4;
/// ...holding at least this fraction of the surface at the narrower end of the face's vertical...
const SUPPORT_MIN_FRACTION: f64 = 0.007;
/// ...(at the wider end of the face's vertical: a pedestal, this much; Igea's flat hair holds
/// 2%)...
const PEDESTAL_MIN_FRACTION: f64 = 0.03;
/// ...whose line is within this many degrees of the face's vertical.
const SUPPORT_MAX_DEGREES: f64 = 25.0;
/// A pedestal's planar underside may lie this fraction of the extent behind the end (a rim
/// around a recessed or capped base).
const PEDESTAL_RECESS: f64 = 0.12;
/// The narrower end of the face's vertical is its bottom when the two ends' widths differ by
/// this fraction of the extent at least; below, the flatter end decides.
const WIDTH_MIN_MARGIN: f64 = 0.06;
/// A mirror plane whose error is above this fraction of the limit is weak: when the subject has a
/// flat base, that base decides up as without a plane (the bunny's plane, 0.022-0.031 of the
/// diagonal over its turned copies against the 0.025 limit, is found on some and not others;
/// the other scans' planes stay under 0.018).
const WEAK_PLANE: f64 = 0.8;
/// The end slabs compared for the sign of up: this fraction of the extent from each end...
const END_SLAB: f64 = 0.03;
/// ...and surface in it facing outward within 45° of the line.
const END_COS: f64 = std::f64::consts::FRAC_1_SQRT_2;
/// The flatter end decides the sign of up only when it holds this much more flat area, relative
/// (`|lo − hi| / max`); below, the file's convention breaks the tie.
const SIGN_MIN_MARGIN: f64 = 0.3;

/// The scanner's direction of a one-sided scan is sought within this many degrees of the mean
/// normal...
const SCANNER_CONE_DEGREES: f64 = 40.0;
/// ...as the direction every face turns toward by at least this angle, as nearly as it can.
const SCANNER_MARGIN_DEGREES: f64 = 20.0;
/// Samples for the fine fit of a one-sided scan's mirror plane about the scanner's direction.
const ONE_SIDED_SAMPLES: usize = 8_000;

/// What [`find_frame`] may use.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameOptions {
    /// Surface samples (area-weighted).
    pub samples: usize,
    /// A mirror plane is used when its mean mirror distance is under this fraction of the
    /// bounding-box diagonal.
    pub symmetry_max_error: f64,
    /// A flat base must hold at least this fraction of the surface area.
    pub base_min_fraction: f64,
    /// A scan is one-sided when its mean unit normal (area-weighted) is at least this long.
    pub one_sided_min: f64,
}

impl Default for FrameOptions {
    fn default() -> Self {
        Self { samples: 2_000, symmetry_max_error: 0.025, base_min_fraction: 0.012, one_sided_min: 0.3 }
    }
}

/// The subject's frame in the mesh's own (file) coordinates.
#[derive(Debug, Clone, PartialEq)]
pub struct SubjectFrame {
    /// Area-weighted centroid of the surface.
    pub center: DVec3,
    /// Unit up of the subject.
    pub up: DVec3,
    /// Unit direction from the subject toward a viewer who sees its front (perpendicular to up).
    pub front: DVec3,
    /// `up × front`: the front viewer's right.
    pub right: DVec3,
    /// Unit normal of the mirror plane, when one was found.
    pub symmetry_normal: Option<DVec3>,
    /// Mean mirror distance over the bounding-box diagonal of the best plane found.
    pub symmetry_error: f64,
    /// How up was found: `base`, `face`, `normals`, `pca`, `file` (`+file`: the file chose the sign).
    pub up_source: &'static str,
    /// How the front was found: `normals`, `symmetry+detail`, `detail`, `file`.
    pub front_source: &'static str,
    /// How clear the decisions were, 0 (a guess) to 1.
    pub confidence: f64,
    /// Why the file's axes were used, for a scan without a front.
    pub warning: Option<String>,
    /// The measured cues, for reports and tuning.
    pub cues: FrameCues,
}

/// The numbers behind a [`SubjectFrame`].
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct FrameCues {
    /// Flat-base area fraction at the chosen bottom.
    pub base_fraction: f64,
    /// Flat-base area fraction at the opposite end.
    pub top_fraction: f64,
    /// Length of the area-weighted mean unit normal (0 for a closed surface).
    pub mean_normal: f64,
    /// Surface detail seen from the front.
    pub front_detail: f64,
    /// Surface detail seen from the back.
    pub back_detail: f64,
    /// Area fraction of the support (base, pedestal, feet) that gave up, 0 without one.
    pub support_fraction: f64,
    /// Width of the top third minus the bottom third of the face's vertical, across the
    /// mirror plane, over the extent (0 without a plane).
    pub width_margin: f64,
    /// A one-sided scan: the fraction of its surface facing away from the scanner's direction
    /// (0 for a true range map; 0 for closed surfaces, which have none).
    pub scanner_hidden: f64,
}

/// The frame of `mesh` (see the module docs). Never fails: a mesh without volume gets the
/// file's axes and a warning.
pub fn find_frame(mesh: &Mesh, options: &FrameOptions) -> SubjectFrame {
    let Some(pf) = principal_frame(mesh) else {
        return file_frame(DVec3::ZERO, "the mesh has no area (no triangles, or all degenerate)");
    };
    let [v0, v1, v2] = pf.variances;
    if v0 <= 0.0 || v1 < 1e-6 * v0 {
        return file_frame(pf.centroid, "the mesh is a line: it has no front");
    }
    if v2 < 1e-5 * v0 {
        return file_frame(pf.centroid, "the mesh is flat: it has no front");
    }
    let diag = (pf.bounds.1 - pf.bounds.0).length();
    let s = Samples::of(mesh, options.samples.max(100));
    let tree = s.tree();

    // 1. The mirror plane.
    let (plane_o, mut plane_n, symmetry_error) = mirror_plane(&s, &tree, &pf.axes, diag);
    let mut symmetric = symmetry_error <= options.symmetry_max_error;

    // 2. Up: its line, then its sign.
    let mean_normal = s.normals.iter().sum::<DVec3>() / s.len() as f64;
    let one_sided = mean_normal.length() >= options.one_sided_min;
    let mut cues = FrameCues { mean_normal: mean_normal.length(), ..FrameCues::default() };
    // A one-sided scan is seen from where its scanner stood; its mirror plane contains that
    // direction (a face is scanned frontally), which leaves one angle to fit, finely.
    let scanner = one_sided.then(|| {
        let (toward, hidden) = s.scanner_direction(mean_normal.normalize());
        cues.scanner_hidden = hidden;
        toward
    });
    if let (Some(toward), true) = (scanner, symmetric) {
        let dense = Samples::of(mesh, ONE_SIDED_SAMPLES);
        plane_n = dense.plane_about(&dense.tree(), plane_o, plane_n, toward, 0.05 * diag);
    }
    let cos_flat = 25f64.to_radians().cos();
    // Surface detail per sample: the front's measure.
    let detail = s.detail(mesh);
    // `known_down`: the up line came with its sign (a base or feet, whose outward normal is down).
    let (line, up_source, line_margin, known_down) = if one_sided {
        // A range map: up lies across the direction it was scanned from.
        let toward = scanner.unwrap_or(mean_normal.normalize());
        let line = if symmetric { plane_n.cross(toward) } else { pf.axes[0] - toward * pf.axes[0].dot(toward) };
        let line = line.normalize_or(pf.axes[0]);
        // Its bottom: the narrower end across the mirror plane (a chin under a brow).
        let (narrow_up, wide_margin) = if symmetric { s.narrower_end_up(plane_n, line) } else { (line, 0.0) };
        cues.width_margin = wide_margin;
        if wide_margin >= WIDTH_MIN_MARGIN {
            (narrow_up, "normals", 0.8, true)
        } else {
            (line, "normals", 0.8, false)
        }
    } else {
        // Without a plane, the largest flat region facing outward is the base (its own normal,
        // independent of the lattice direction that found it).
        let flat_base = || {
            let candidates = fibonacci_sphere(300);
            let flat: Vec<f64> = candidates.par_iter().map(|&u| s.base_fraction(-u, 0.05, cos_flat)).collect();
            let (k, &best) = flat.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)).expect("candidates");
            (best >= options.base_min_fraction).then(|| {
                let mut down = -candidates[k];
                for _ in 0..4 {
                    down = s.base_mean_normal(down, 0.05, cos_flat).unwrap_or(down);
                }
                down
            })
        };
        // A weak plane (near the limit: the crouching bunny, whose turned copies find it or not)
        // with a flat base: that base, as without a plane, so that a turned copy does not switch
        // cues (the face's line of an animal is no guide to its up).
        let weak = symmetric && symmetry_error > WEAK_PLANE * options.symmetry_max_error;
        let base = if !symmetric || weak { flat_base() } else { None };
        if weak && base.is_some() {
            symmetric = false;
        }
        let in_plane = symmetric.then(|| {
            // The face's own vertical: the long direction, in the mirror plane, of the surface
            // that faces the viewer; then a base or feet close to that line, when there is one,
            // as the exact up (a pedestal, the soles of a figure, a bust's cut when it is level).
            let face = s.face_line(plane_n, s.long_axis_in_plane(plane_n, 0..s.len()));
            // The bottom of that line is its narrower end (across the mirror plane): a neck
            // under a head, legs under a body, a chin under a brow.
            let (narrow_up, wide_margin) = s.narrower_end_up(plane_n, face);
            // A large support at the narrower end (a bust's base); else a large planar one at
            // the wider end, its underside possibly recessed behind a rim (a pedestal under a
            // seated figure, a base under shoulders wider than the head); else a small one at
            // the narrower end (a figure's soles).
            let support = s
                .support_in_plane(plane_n, face, -narrow_up, PEDESTAL_MIN_FRACTION, SUPPORT_SLAB)
                .or_else(|| s.support_in_plane(plane_n, face, narrow_up, PEDESTAL_MIN_FRACTION, PEDESTAL_RECESS))
                .or_else(|| s.support_in_plane(plane_n, face, -narrow_up, SUPPORT_MIN_FRACTION, SUPPORT_SLAB));
            (face, narrow_up, wide_margin, support)
        });
        match in_plane {
            Some((_, _, wide_margin, Some((down, fraction)))) => {
                cues.width_margin = wide_margin;
                cues.support_fraction = fraction;
                (-down, "base", 0.8, true)
            }
            Some((face, narrow_up, wide_margin, None)) => {
                cues.width_margin = wide_margin;
                if wide_margin >= WIDTH_MIN_MARGIN {
                    (narrow_up, "face", 0.6, true)
                } else {
                    (face, "face", 0.6, false)
                }
            }
            None => match base {
                Some(down) => (-down, "base", 0.8, false),
                None => (pf.axes[0], "pca", 0.5, false),
            },
        }
    };
    let mut up_source = up_source;
    let line = line.normalize();
    // The sign, from the subject: a support found in the mirror plane is the bottom; otherwise
    // the flatter end of the line is (a bust's or a pedestal's cut base, a figure's feet, a
    // sitting animal's belly; see `END_SLAB`). When the two ends are within SIGN_MIN_MARGIN of
    // each other the cue is ambiguous and the file's convention (the positive direction of the
    // nearest world axis is up) breaks the tie: only the sign, never the line.
    let nearest = nearest_world_axis(line);
    let lo = s.base_fraction(-line, END_SLAB, END_COS);
    let hi = s.base_fraction(line, END_SLAB, END_COS);
    let margin = (lo - hi).abs() / lo.max(hi).max(1e-12);
    let (mut up, sign_margin) = if known_down {
        (line, 1.0)
    } else if margin >= SIGN_MIN_MARGIN {
        (if lo >= hi { line } else { -line }, 0.5 + 0.5 * margin.min(1.0))
    } else {
        up_source = match up_source {
            "base" => "base+file",
            "normals" => "normals+file",
            "face" => "face+file",
            _ => "pca+file",
        };
        (if line.dot(nearest.abs()) >= 0.0 { line } else { -line }, 0.5 * margin)
    };
    if up_source == "base" && !known_down && lo < hi {
        // The flat region found was the top (a cut crown), not a base.
        up_source = "pca";
    }
    cues.base_fraction = lo.max(hi);
    cues.top_fraction = lo.min(hi);
    up = up.normalize();
    let up_margin = line_margin * sign_margin * 2.0;

    // 3. Front.
    let horizontal = |v: DVec3| (v - up * up.dot(v)).normalize_or_zero();
    let seen_from = scanner.unwrap_or(mean_normal);
    let m_h = seen_from - up * up.dot(seen_from);
    let (front, front_source, front_margin) = if one_sided && m_h.length() > 1e-9 {
        (m_h.normalize(), "normals", (m_h.length()).min(1.0))
    } else if symmetric {
        let f = horizontal(up.cross(plane_n));
        let (df, db) = (s.facing_detail(&detail, f), s.facing_detail(&detail, -f));
        cues.front_detail = df.max(db);
        cues.back_detail = df.min(db);
        let margin = (df - db).abs() / df.max(db).max(1e-12);
        (if df >= db { f } else { -f }, "symmetry+detail", margin)
    } else {
        let a = perpendicular_to(up);
        let b = up.cross(a);
        let dirs: Vec<DVec3> =
            (0..72).map(|k| (k as f64 * std::f64::consts::TAU / 72.0).sin_cos()).map(|(s, c)| a * c + b * s).collect();
        let scores: Vec<f64> = dirs.iter().map(|&f| s.facing_detail(&detail, f)).collect();
        let (k, &best) = scores.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)).expect("directions");
        let back = scores[(k + 36) % 72];
        cues.front_detail = best;
        cues.back_detail = back;
        (dirs[k], "detail", (best - back) / best.max(1e-12))
    };
    let right = up.cross(front).normalize();
    let sym_conf = if symmetric { 1.0 - symmetry_error / options.symmetry_max_error } else { 0.3 };
    let confidence =
        (0.4 * up_margin.clamp(0.0, 1.0) + 0.4 * (3.0 * front_margin).clamp(0.0, 1.0) + 0.2 * sym_conf.clamp(0.0, 1.0))
            .clamp(0.0, 1.0);
    SubjectFrame {
        center: pf.centroid,
        up,
        front,
        right,
        symmetry_normal: symmetric.then_some(plane_n),
        symmetry_error,
        up_source,
        front_source,
        confidence,
        warning: None,
        cues,
    }
}

/// The file's own axes (+Y up, seen from +Z), for a mesh that has no front.
fn file_frame(center: DVec3, why: &str) -> SubjectFrame {
    SubjectFrame {
        center,
        up: DVec3::Y,
        front: DVec3::Z,
        right: DVec3::X,
        symmetry_normal: None,
        symmetry_error: 0.0,
        up_source: "file",
        front_source: "file",
        confidence: 0.0,
        warning: Some(format!("frame: {why}; the file's axes are used (+Y up, seen from +Z)")),
        cues: FrameCues::default(),
    }
}

/// A unit vector perpendicular to unit `n`.
fn perpendicular_to(n: DVec3) -> DVec3 {
    crate::mesh::quad::axis::perpendicular(n)
}

/// `n` directions spread evenly over the unit sphere (a Fibonacci lattice).
fn fibonacci_sphere(n: usize) -> Vec<DVec3> {
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    (0..n)
        .map(|i| {
            let z = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
            let r = (1.0 - z * z).max(0.0).sqrt();
            let (s, c) = (golden * i as f64).sin_cos();
            DVec3::new(r * c, r * s, z)
        })
        .collect()
}

/// Area-weighted surface samples: points, their faces' unit normals and face ids.
struct Samples {
    points: Vec<DVec3>,
    normals: Vec<DVec3>,
    faces: Vec<u32>,
}

type Indexed = GeomWithData<[f64; 3], u32>;

impl Samples {
    /// `n` points spread over the surface in proportion to area: stratified along the faces'
    /// cumulative area, each inside its triangle at a low-discrepancy (R2 sequence) position.
    fn of(mesh: &Mesh, n: usize) -> Samples {
        let mut cumulative = Vec::with_capacity(mesh.faces.len());
        let mut total = 0.0;
        for i in 0..mesh.faces.len() {
            let [a, b, c] = mesh.corners(i);
            total += triangle_area(a, b, c);
            cumulative.push(total);
        }
        let mut s = Samples { points: Vec::with_capacity(n), normals: Vec::with_capacity(n), faces: Vec::new() };
        for k in 0..n {
            let t = (k as f64 + 0.5) / n as f64 * total;
            let i = cumulative.partition_point(|&c| c < t).min(mesh.faces.len() - 1);
            let [a, b, c] = mesh.corners(i).map(|p| p.as_dvec3());
            let (mut u, mut v) = ((0.5 + k as f64 * 0.754_877_666).fract(), (0.5 + k as f64 * 0.569_840_291).fract());
            if u + v > 1.0 {
                (u, v) = (1.0 - u, 1.0 - v);
            }
            s.points.push(a + (b - a) * u + (c - a) * v);
            s.normals.push(mesh.normals[i].as_dvec3());
            s.faces.push(i as u32);
        }
        s
    }

    fn len(&self) -> usize {
        self.points.len()
    }

    fn tree(&self) -> RTree<Indexed> {
        RTree::bulk_load(self.points.iter().enumerate().map(|(i, p)| Indexed::new(p.to_array(), i as u32)).collect())
    }

    /// Mirror cost of the plane through `o` with unit normal `n` over every `step`-th sample:
    /// `(trimmed, mean)`, the mean of distances capped at `cap` (a mirrored normal that disagrees
    /// with its match counts as `cap`) and the plain mean distance.
    fn mirror_cost(&self, tree: &RTree<Indexed>, o: DVec3, n: DVec3, step: usize, cap: f64) -> (f64, f64) {
        let (mut trimmed, mut mean, mut count) = (0.0, 0.0, 0usize);
        for i in (0..self.len()).step_by(step.max(1)) {
            let p = self.points[i];
            let r = p - n * (2.0 * (p - o).dot(n));
            let rn = self.normals[i] - n * (2.0 * self.normals[i].dot(n));
            let Some(q) = tree.nearest_neighbor(r.to_array()) else { continue };
            let d = r.distance(DVec3::from_array(*q.geom()));
            let agree = self.normals[q.data as usize].dot(rn) > 0.0;
            trimmed += if agree { d.min(cap) } else { cap };
            mean += d;
            count += 1;
        }
        let c = count.max(1) as f64;
        (trimmed / c, mean / c)
    }

    /// The direction a one-sided scan was taken from, and the fraction of the surface facing
    /// away from it. A range map is a height field seen from its scanner: every face of it faces
    /// the scanner, and its rim (the sides of a head, the ears) turns away to either side of the
    /// scanner's line of sight. That line is the direction `d` that every sample faces best with
    /// a margin: the least `Σ max(0, sin 20° − n·d)²` (the faces short of 20° toward the
    /// viewer, squared, balance across the rim). The mean normal is no such line: a face's brow
    /// and nose lean the normals (7° down on the face range map, whose scanner's axis this finds
    /// within 1°). A search over directions within [`SCANNER_CONE_DEGREES`] of the mean normal
    /// `mean`, then a finer one around the best.
    fn scanner_direction(&self, mean: DVec3) -> (DVec3, f64) {
        let margin = SCANNER_MARGIN_DEGREES.to_radians().sin();
        let shortfall = |d: DVec3| -> f64 { self.normals.iter().map(|n| (margin - n.dot(d)).max(0.0).powi(2)).sum() };
        let cos_cone = SCANNER_CONE_DEGREES.to_radians().cos();
        let dirs: Vec<DVec3> = fibonacci_sphere(6_000).into_iter().filter(|d| d.dot(mean) >= cos_cone).collect();
        let costs: Vec<f64> = dirs.par_iter().map(|&d| shortfall(d)).collect();
        let Some(k) = (0..dirs.len()).min_by(|&a, &b| costs[a].total_cmp(&costs[b])) else { return (mean, 0.0) };
        // The coarse directions are about 2.6° apart: a grid of 0.25° steps within ±2° of the best.
        let (centre, a) = (dirs[k], perpendicular_to(dirs[k]));
        let b = centre.cross(a);
        let step = 0.25f64.to_radians();
        let fine: Vec<DVec3> = (-8..=8)
            .flat_map(|i| (-8..=8).map(move |j| (centre + a * (i as f64 * step) + b * (j as f64 * step)).normalize()))
            .collect();
        let costs: Vec<f64> = fine.par_iter().map(|&d| shortfall(d)).collect();
        let k = (0..fine.len()).min_by(|&a, &b| costs[a].total_cmp(&costs[b])).expect("fine directions");
        let toward = fine[k];
        let hidden = self.normals.iter().filter(|n| n.dot(toward) < 0.0).count();
        (toward, hidden as f64 / self.len().max(1) as f64)
    }

    /// The mirror plane's normal turned about `axis` (a direction the plane contains) to the
    /// least trimmed mirror cost: `n` made perpendicular to `axis`, then a search over the angle
    /// (2° steps within ±10°, then 0.5° steps within ±2°, each with a parabola through the best
    /// three) and of the plane's offset along the normal from `o` after each.
    fn plane_about(&self, tree: &RTree<Indexed>, o: DVec3, n: DVec3, axis: DVec3, cap: f64) -> DVec3 {
        let n0 = (n - axis * axis.dot(n)).normalize_or_zero();
        if n0 == DVec3::ZERO {
            return n;
        }
        let side = axis.cross(n0);
        let at = |deg: f64| n0 * deg.to_radians().cos() + side * deg.to_radians().sin();
        let step = (self.len() / 600).max(1);
        let cost = |deg: f64, t: f64| {
            let m = at(deg);
            self.mirror_cost(tree, o + m * t, m, step, cap).0
        };
        let best = |xs: &[f64], costs: &[f64]| {
            let k = (0..costs.len()).min_by(|&a, &b| costs[a].total_cmp(&costs[b])).expect("candidates");
            let mut x = xs[k];
            if k > 0 && k + 1 < costs.len() {
                // The parabola through the best three.
                let (a, b, c) = (costs[k - 1], costs[k], costs[k + 1]);
                if a - 2.0 * b + c > 0.0 {
                    x += (0.5 * (a - c) / (a - 2.0 * b + c)).clamp(-0.5, 0.5) * (xs[k + 1] - xs[k]);
                }
            }
            x
        };
        let (mut angle, mut shift) = (0.0f64, 0.0f64);
        for (reach, pitch) in [(5, 2.0), (4, 0.5)] {
            let degs: Vec<f64> = (-reach..=reach).map(|k| angle + k as f64 * pitch).collect();
            let costs: Vec<f64> = degs.par_iter().map(|&d| cost(d, shift)).collect();
            angle = best(&degs, &costs);
            let shifts: Vec<f64> = (-reach..=reach).map(|k| shift + k as f64 * pitch * 0.01 * cap).collect();
            let costs: Vec<f64> = shifts.par_iter().map(|&t| cost(angle, t)).collect();
            shift = best(&shifts, &costs);
        }
        at(angle)
    }

    /// One ICP step of the mirror plane: pairs each sample with the nearest sample to its mirror
    /// image (within `cap`, normals agreeing) and returns the plane bisecting the pairs.
    fn refine_plane(&self, tree: &RTree<Indexed>, o: DVec3, n: DVec3, step: usize, cap: f64) -> (DVec3, DVec3) {
        let mut m = [[0.0f64; 3]; 3];
        let (mut mid, mut count) = (DVec3::ZERO, 0usize);
        for i in (0..self.len()).step_by(step.max(1)) {
            let p = self.points[i];
            let r = p - n * (2.0 * (p - o).dot(n));
            let rn = self.normals[i] - n * (2.0 * self.normals[i].dot(n));
            let Some(q) = tree.nearest_neighbor(r.to_array()) else { continue };
            let qp = DVec3::from_array(*q.geom());
            if r.distance(qp) > cap || self.normals[q.data as usize].dot(rn) <= 0.0 {
                continue;
            }
            let v = p - qp;
            for (a, row) in m.iter_mut().enumerate() {
                for (b, x) in row.iter_mut().enumerate() {
                    *x += v[a] * v[b];
                }
            }
            mid += (p + qp) / 2.0;
            count += 1;
        }
        if count < 10 {
            return (o, n);
        }
        let (values, vectors) = symmetric_eigen(m);
        let k = (0..3).max_by(|&a, &b| values[a].total_cmp(&values[b])).expect("three");
        let mut n2 = vectors[k];
        if n2.dot(n) < 0.0 {
            n2 = -n2;
        }
        // A pair's midpoint lies on the plane; their mean fixes the offset.
        (mid / count as f64, n2)
    }

    /// Fraction of the samples (of the surface area) that form a flat region facing `down` at the
    /// end of the subject in direction `down`: within `slab` of the extent from that end, with a
    /// normal within `cos_max` of `down`.
    fn base_fraction(&self, down: DVec3, slab: f64, cos_max: f64) -> f64 {
        self.base_members(down, slab, cos_max).count() as f64 / self.len() as f64
    }

    fn base_members(&self, down: DVec3, slab: f64, cos_max: f64) -> impl Iterator<Item = usize> + '_ {
        let (lo, hi) = self.points.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
            let t = p.dot(down);
            (lo.min(t), hi.max(t))
        });
        let limit = hi - slab * (hi - lo);
        (0..self.len()).filter(move |&i| self.points[i].dot(down) >= limit && self.normals[i].dot(down) >= cos_max)
    }

    /// The mean normal of the base samples of [`Self::base_fraction`].
    fn base_mean_normal(&self, down: DVec3, slab: f64, cos_max: f64) -> Option<DVec3> {
        let sum: DVec3 = self.base_members(down, slab, cos_max).map(|i| self.normals[i]).sum();
        (sum.length() > 0.0).then(|| sum.normalize())
    }

    /// The direction of the largest spread of the samples `members` within the plane of normal `n`.
    fn long_axis_in_plane(&self, n: DVec3, members: impl Iterator<Item = usize> + Clone) -> DVec3 {
        self.long_axis_in_plane_with_ratio(n, members).0
    }

    /// [`Self::long_axis_in_plane`] and the ratio of the largest spread to the smallest (in the
    /// plane; how elongated the samples are).
    fn long_axis_in_plane_with_ratio(&self, n: DVec3, members: impl Iterator<Item = usize> + Clone) -> (DVec3, f64) {
        let a = perpendicular_to(n);
        let b = n.cross(a);
        let count = members.clone().count().max(1) as f64;
        let mean = members.clone().map(|i| self.points[i]).sum::<DVec3>() / count;
        let (mut saa, mut sab, mut sbb) = (0.0, 0.0, 0.0);
        for i in members {
            let d = self.points[i] - mean;
            let (x, y) = (d.dot(a), d.dot(b));
            saa += x * x;
            sab += x * y;
            sbb += y * y;
        }
        let angle = 0.5 * (2.0 * sab).atan2(saa - sbb);
        let (mid, half) = ((saa + sbb) / 2.0, (((saa - sbb) / 2.0).powi(2) + sab * sab).sqrt());
        let ratio = (mid + half) / (mid - half).max(1e-300);
        ((a * angle.cos() + b * angle.sin()).normalize(), ratio)
    }

    /// The face's own vertical, in the mirror plane of normal `n`, from the line `start`: the
    /// long direction (in the plane) of the surface facing one side (normals within `FACE_COS`
    /// of it), iterated with the side perpendicular to the new line until it settles; run from
    /// both sides, the more elongated region wins. A face, a bust's front and a figure's chest
    /// are taller than wide, and their extent does not depend on how the neck was cut.
    fn face_line(&self, n: DVec3, start: DVec3) -> DVec3 {
        // From each side of the start line; the face's side is the more elongated region (a
        // face, a chest is taller than wide; the back of a head is round).
        let run = |side: f64| {
            let mut up = start;
            let mut f = (up.cross(n) * side).normalize_or_zero();
            let mut elongation = 0.0;
            for _ in 0..12 {
                if f == DVec3::ZERO {
                    break;
                }
                let face = f;
                let members = (0..self.len()).filter(move |&i| self.normals[i].dot(face) > FACE_COS);
                if members.clone().count() < 10 {
                    break;
                }
                let (mut next, ratio) = self.long_axis_in_plane_with_ratio(n, members);
                if next.dot(up) < 0.0 {
                    next = -next;
                }
                elongation = ratio;
                let moved = next.angle_between(up);
                up = next;
                let g = up.cross(n).normalize_or_zero();
                f = if g.dot(f) >= 0.0 { g } else { -g };
                if moved < 1e-4 {
                    break;
                }
            }
            (up, elongation)
        };
        let (a, b) = (run(1.0), run(-1.0));
        if a.1 >= b.1 {
            a.0
        } else {
            b.0
        }
    }

    /// The up of the line `line` (in the mirror plane of normal `n`) whose bottom is its narrower
    /// end: the extent across the plane of the samples in the bottom third of the line against
    /// the top third; `(up, |difference| / extent along the line)`.
    fn narrower_end_up(&self, n: DVec3, line: DVec3) -> (DVec3, f64) {
        let (lo, hi) = self.points.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
            let t = p.dot(line);
            (lo.min(t), hi.max(t))
        });
        let third = (hi - lo) / 3.0;
        let spread = |inside: &dyn Fn(f64) -> bool| {
            let (a, b) = self.points.iter().filter(|p| inside(p.dot(line))).fold(
                (f64::INFINITY, f64::NEG_INFINITY),
                |(a, b), p| {
                    let w = p.dot(n);
                    (a.min(w), b.max(w))
                },
            );
            if b >= a {
                b - a
            } else {
                0.0
            }
        };
        let top = spread(&|t| t >= hi - third);
        let bottom = spread(&|t| t <= lo + third);
        let margin = (top - bottom).abs() / (hi - lo).max(1e-12);
        (if top >= bottom { line } else { -line }, margin)
    }

    /// A support in the mirror plane of normal `n` at the `bottom` end of the line `near`: among
    /// the directions in the plane (1° apart), the local peaks of the flat outward area at that
    /// end ([`Self::planar_support`]: a band `SUPPORT_SLAB` thick within `recess` of the extent
    /// from the end, normals within `SUPPORT_COS` of outward), each refined in the plane and
    /// then taken as its members' own mean normal (out of the plane: a pedestal's underside is
    /// level even when the figure on it is not quite symmetric, the fused Buddha's plane is 4°
    /// from its pedestal's normal); of those holding `min_fraction` of the surface, within
    /// `SUPPORT_MAX_DEGREES` of `near` and on the side of `bottom`, the largest:
    /// `(down, fraction)`. A figure's soles, a pedestal (its recessed underside too), a level cut
    /// base; a flat crown at the top, or a flat back, is not taken.
    fn support_in_plane(
        &self,
        n: DVec3,
        near: DVec3,
        bottom: DVec3,
        min_fraction: f64,
        recess: f64,
    ) -> Option<(DVec3, f64)> {
        let a = perpendicular_to(n);
        let b = n.cross(a);
        let dirs: Vec<DVec3> =
            (0..360).map(|k| (k as f64).to_radians().sin_cos()).map(|(s, c)| a * c + b * s).collect();
        let flat: Vec<f64> =
            dirs.par_iter().map(|&d| self.planar_support(d, recess).len() as f64 / self.len() as f64).collect();
        let mut best: Option<(f64, DVec3, f64)> = None;
        for k in 0..360 {
            let (prev, next) = (flat[(k + 359) % 360], flat[(k + 1) % 360]);
            // A peak is kept from half the limit: refined to its own normal it may grow.
            if flat[k] < 0.5 * min_fraction || flat[k] < prev || flat[k] <= next {
                continue;
            }
            // Refined in the plane (a free refinement wanders between a figure's two soles),
            // then the region's own mean normal, out of the plane, is the down.
            let mut down = dirs[k];
            for _ in 0..4 {
                let m: DVec3 = self.planar_support(down, recess).iter().map(|&i| self.normals[i]).sum();
                down = (m - n * m.dot(n)).normalize_or(down);
            }
            let members = self.planar_support(down, recess);
            let fraction = members.len() as f64 / self.len() as f64;
            down = members.iter().map(|&i| self.normals[i]).sum::<DVec3>().normalize_or(down);
            let off = down.dot(near).abs().min(1.0).acos().to_degrees();
            let at_bottom = down.dot(bottom) > 0.0;
            if fraction >= min_fraction
                && off <= SUPPORT_MAX_DEGREES
                && at_bottom
                && best.is_none_or(|(_, _, f)| fraction > f)
            {
                best = Some((off, down, fraction));
            }
        }
        best.map(|(_, d, f)| (d, f))
    }

    /// The largest planar region facing `down` near the end of the subject in direction `down`:
    /// of the samples within `recess` of the extent from that end whose normals are within
    /// `SUPPORT_COS` of `down`, those in the most populated band `SUPPORT_SLAB` of the extent
    /// thick (their indices). With `recess` = `SUPPORT_SLAB` it is the flat end itself; deeper,
    /// it also finds a pedestal's underside set back behind its rim (the fused Buddha's capped
    /// base lies 5% of its height above the rim's lowest point).
    fn planar_support(&self, down: DVec3, recess: f64) -> Vec<usize> {
        let (lo, hi) = self.points.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
            let t = p.dot(down);
            (lo.min(t), hi.max(t))
        });
        let extent = (hi - lo).max(1e-300);
        let mut near: Vec<(f64, usize)> = (0..self.len())
            .filter(|&i| self.normals[i].dot(down) >= SUPPORT_COS)
            .map(|i| ((hi - self.points[i].dot(down)) / extent, i))
            .filter(|&(depth, _)| depth <= recess)
            .collect();
        near.sort_by(|a, b| a.0.total_cmp(&b.0));
        let (mut best, mut at, mut j) = (0, 0, 0);
        for i in 0..near.len() {
            while near[i].0 - near[j].0 > SUPPORT_SLAB {
                j += 1;
            }
            if i + 1 - j > best {
                (best, at) = (i + 1 - j, j);
            }
        }
        near[at..at + best].iter().map(|&(_, i)| i).collect()
    }

    /// Local curvature of each sample's face: one minus the cosine between the face's normal and
    /// the mean normal of the faces around its corners (0 on a flat region, larger where the
    /// surface bends: a nose, an eye socket, a lip).
    fn detail(&self, mesh: &Mesh) -> Vec<f64> {
        let mut vertex = vec![DVec3::ZERO; mesh.points.len()];
        for (i, f) in mesh.faces.iter().enumerate() {
            let [a, b, c] = mesh.corners(i);
            let w = triangle_area(a, b, c);
            for &v in f {
                vertex[v as usize] += mesh.normals[i].as_dvec3() * w;
            }
        }
        self.faces
            .iter()
            .map(|&f| {
                let n = mesh.normals[f as usize].as_dvec3();
                let around: DVec3 =
                    mesh.faces[f as usize].iter().map(|&v| vertex[v as usize].normalize_or_zero()).sum();
                1.0 - n.dot(around.normalize_or(n))
            })
            .collect()
    }

    /// The view-quality measure of a viewer in direction `f`: the surface detail it sees per unit
    /// of surface it sees, `Σ detail · max(0, n·f) / Σ max(0, n·f)` over the samples.
    fn facing_detail(&self, detail: &[f64], f: DVec3) -> f64 {
        let (mut num, mut den) = (0.0, 0.0);
        for (i, n) in self.normals.iter().enumerate() {
            let w = n.dot(f).max(0.0);
            num += detail[i] * w;
            den += w;
        }
        if den > 0.0 {
            num / den
        } else {
            0.0
        }
    }
}

/// The best mirror plane: `(point, unit normal, mean mirror distance / diagonal)`.
fn mirror_plane(s: &Samples, tree: &RTree<Indexed>, axes: &[DVec3; 3], diag: f64) -> (DVec3, DVec3, f64) {
    let o = s.points.iter().sum::<DVec3>() / s.len() as f64;
    let cap = 0.05 * diag;
    let mut candidates: Vec<DVec3> = axes.to_vec();
    candidates.extend(fibonacci_sphere(128).into_iter().filter(|d| d.z >= 0.0));
    let coarse_step = (s.len() / 250).max(1);
    let mut scored: Vec<(f64, DVec3)> =
        candidates.par_iter().map(|&n| (s.mirror_cost(tree, o, n, coarse_step, cap).0, n)).collect();
    scored.sort_by(|a, b| a.0.total_cmp(&b.0));
    // The best few distinct directions, each refined.
    let mut starts: Vec<DVec3> = Vec::new();
    for (_, n) in &scored {
        if starts.iter().all(|m| m.dot(*n).abs() < 20f64.to_radians().cos()) {
            starts.push(*n);
        }
        if starts.len() == 3 {
            break;
        }
    }
    let fine_step = (s.len() / 600).max(1);
    let refined: Vec<(f64, DVec3, DVec3, f64)> = starts
        .par_iter()
        .map(|&n0| {
            let (mut po, mut pn) = (o, n0);
            for it in 0..8 {
                let c = cap * (0.5f64).powi(it.min(3));
                let (o2, n2) = s.refine_plane(tree, po, pn, fine_step, c);
                let moved = n2.angle_between(pn);
                (po, pn) = (o2, n2);
                if moved < 1e-4 {
                    break;
                }
            }
            let (trimmed, mean) = s.mirror_cost(tree, po, pn, 2, cap);
            (trimmed, po, pn, mean)
        })
        .collect();
    let best = refined.into_iter().min_by(|a, b| a.0.total_cmp(&b.0)).unwrap_or((0.0, o, DVec3::X, f64::INFINITY));
    (best.1, best.2, best.3 / diag)
}

/// The view-quality measure of the front choice for each viewer direction in `dirs` (unit, from
/// the subject toward the viewer): the surface detail it sees per unit of the surface it sees (see
/// the module docs). Higher is a more telling view; 0 for a mesh without area.
pub fn view_scores(mesh: &Mesh, dirs: &[DVec3], options: &FrameOptions) -> Vec<f64> {
    if mesh.faces.is_empty() || mesh.surface_area() <= 0.0 {
        return vec![0.0; dirs.len()];
    }
    let s = Samples::of(mesh, options.samples.max(100));
    let detail = s.detail(mesh);
    dirs.iter().map(|&d| s.facing_detail(&detail, d)).collect()
}
