//! Degenerate-triangle repair (paper §II-B) and scan clean-up.
//!
//! Each triangle is judged by its three angles and side lengths, in this order of precedence:
//! two equal vertex positions → *coincident*; zero area with distinct vertices (an angle of 0° or
//! 180°) → *collinear*; a side under the minimum edge → *short edge*; an angle under the minimum
//! angle → *small angle*. Coincident and collinear triangles are deleted. Short-edge and
//! small-angle triangles are deleted and the two end points of their shortest side (the side
//! opposite the smallest angle, which is the too-short side when there is one) are recorded; after
//! the pass the recorded pairs are merged (union-find, each group to the mean of its points, so a
//! pair goes to its midpoint). Triangles the merge collapsed are coincident in the next pass.
//! Passes repeat until one finds nothing to do. Then duplicate faces, optionally small floating
//! components, and unreferenced points are removed.

use super::topology::{duplicate_face_mask, face_components, is_proper, EdgeTable, UnionFind};
use super::Mesh;
use glam::{DVec3, Vec3};
use rayon::prelude::*;
use serde::Serialize;

/// Thresholds for judging a triangle degenerate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DegenerateOptions {
    /// Smallest acceptable angle, degrees (paper: 2°).
    pub min_angle_deg: f64,
    /// Shortest acceptable side, mm (paper: 0.01).
    pub min_edge_mm: f64,
}

impl Default for DegenerateOptions {
    fn default() -> Self {
        Self { min_angle_deg: 2.0, min_edge_mm: 0.01 }
    }
}

/// Sine of the largest angle below which three distinct points count as collinear (zero area).
/// About 2e-4°: far below any `min_angle` a user would set, and above the rounding of float32
/// coordinates, so a point stored "on" an edge counts as on it.
const COLLINEAR_SINE: f64 = 1e-6;

/// Height, relative to the largest coordinate magnitude, below which an apex is "on" the opposite
/// side: 8 units in the last place of a float32 (2^-23 relative each).
const COLLINEAR_ULPS: f64 = 8.0 / (1u64 << 23) as f64;

/// The verdict on one triangle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Not degenerate.
    Good,
    /// Two corners at the same position.
    Coincident,
    /// Three distinct corners on one line.
    Collinear,
    /// A side shorter than the minimum; `side` k joins corners k and k+1 (the shortest side).
    ShortEdge {
        /// Index 0..3 of the shortest side.
        side: u8,
    },
    /// An angle under the minimum; `side` is the side opposite the smallest angle.
    SmallAngle {
        /// Index 0..3 of the shortest side.
        side: u8,
    },
}

/// Judges triangle `(a, b, c)` (positions in mm) under `opts`.
pub fn classify(a: Vec3, b: Vec3, c: Vec3, opts: &DegenerateOptions) -> Verdict {
    Thresholds::new(opts).classify(a, b, c)
}

/// [`DegenerateOptions`] prepared for per-face use (the cosine computed once): callers that
/// judge many faces build one and call [`Thresholds::classify`], which is [`classify`] without
/// the cosine.
#[derive(Debug, Clone, Copy)]
pub struct Thresholds {
    min_edge_mm: f64,
    cos_min_angle: f64,
}

impl Thresholds {
    /// The thresholds of `opts`.
    pub fn new(opts: &DegenerateOptions) -> Self {
        Self { min_edge_mm: opts.min_edge_mm, cos_min_angle: opts.min_angle_deg.to_radians().cos() }
    }

    /// Judges triangle `(a, b, c)` (positions in mm), as [`classify`] does.
    #[inline]
    pub fn classify(&self, a: Vec3, b: Vec3, c: Vec3) -> Verdict {
        if a == b || b == c || a == c {
            return Verdict::Coincident;
        }
        let p = [a.as_dvec3(), b.as_dvec3(), c.as_dvec3()];
        let sides: [DVec3; 3] = [p[1] - p[0], p[2] - p[1], p[0] - p[2]];
        let len2 = sides.map(|s| s.length_squared());
        let cross = sides[0].cross(-sides[2]).length();
        let longest2 = len2[0].max(len2[1]).max(len2[2]);
        // Collinear: the apex lies within float32 resolution of the longest side's line (a
        // height of a few ulps of the coordinates), or the largest angle is within 2e-4° of 180°.
        let magnitude = a.abs().max(b.abs()).max(c.abs()).max_element() as f64;
        let height = cross / longest2.sqrt();
        if height <= magnitude * COLLINEAR_ULPS || cross <= COLLINEAR_SINE * longest2 {
            return Verdict::Collinear;
        }
        let side = (0..3).min_by(|&i, &j| len2[i].total_cmp(&len2[j])).expect("three sides") as u8;
        if len2[side as usize].sqrt() < self.min_edge_mm {
            return Verdict::ShortEdge { side };
        }
        // The smallest angle sits at the corner opposite the shortest side, between the other two. It
        // is at most 60°, so comparing cosines (no trigonometry per face) decides "under min_angle".
        let u = sides[(side as usize + 1) % 3];
        let v = -sides[(side as usize + 2) % 3];
        let cos_angle = u.dot(v) / (len2[(side as usize + 1) % 3] * len2[(side as usize + 2) % 3]).sqrt();
        if cos_angle > self.cos_min_angle {
            Verdict::SmallAngle { side }
        } else {
            Verdict::Good
        }
    }
}

/// Degenerate triangles by category (each triangle in exactly one).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct DegenerateCounts {
    /// Two equal vertex positions.
    pub coincident: usize,
    /// Zero area, distinct vertices.
    pub collinear: usize,
    /// A side under the minimum edge.
    pub short_edge: usize,
    /// An angle under the minimum angle.
    pub small_angle: usize,
}

impl DegenerateCounts {
    fn add(&mut self, v: Verdict) {
        match v {
            Verdict::Good => {}
            Verdict::Coincident => self.coincident += 1,
            Verdict::Collinear => self.collinear += 1,
            Verdict::ShortEdge { .. } => self.short_edge += 1,
            Verdict::SmallAngle { .. } => self.small_angle += 1,
        }
    }

    /// The sum of all categories.
    pub fn total(&self) -> usize {
        self.coincident + self.collinear + self.short_edge + self.small_angle
    }
}

/// Judges every face of `mesh` (parallel).
pub fn classify_faces(mesh: &Mesh, opts: &DegenerateOptions) -> Vec<Verdict> {
    let thresholds = Thresholds::new(opts);
    mesh.faces
        .par_iter()
        .map(|f| {
            if !is_proper(f) {
                return Verdict::Coincident;
            }
            let [a, b, c] = f.map(|v| mesh.points[v as usize]);
            thresholds.classify(a, b, c)
        })
        .collect()
}

/// Counts the degenerate faces of `mesh` by category.
pub fn count_degenerate(mesh: &Mesh, opts: &DegenerateOptions) -> DegenerateCounts {
    let mut counts = DegenerateCounts::default();
    for v in classify_faces(mesh, opts) {
        counts.add(v);
    }
    counts
}

/// Options of [`repair`].
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RepairOptions {
    /// Degenerate-triangle thresholds.
    pub degenerate: DegenerateOptions,
    /// Delete edge-connected components with fewer faces than this (scanner floaters); 0 keeps all.
    pub min_component_faces: usize,
}

/// Faces deleted by [`repair`], by reason.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct DeletedCounts {
    /// Coincident vertices (including triangles collapsed by a merge).
    pub coincident: usize,
    /// Collinear vertices.
    pub collinear: usize,
    /// An angle under the minimum.
    pub small_angle: usize,
    /// A side under the minimum.
    pub short_edge: usize,
    /// Duplicates of another face.
    pub duplicate: usize,
    /// Parts of a component smaller than `min_component_faces`.
    pub floater: usize,
}

/// What [`repair`] did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct RepairReport {
    /// Faces before.
    pub faces_in: usize,
    /// Faces after.
    pub faces_out: usize,
    /// Points before.
    pub vertices_in: usize,
    /// Points after (unreferenced ones removed).
    pub vertices_out: usize,
    /// Faces deleted, by reason.
    pub deleted: DeletedCounts,
    /// Points merged into another (each successful union counts one).
    pub merged_vertices: usize,
    /// Classification passes run, the last of which found nothing.
    pub passes: usize,
}

/// Upper bound on passes; each pass that changes something deletes at least one face, so this is
/// only a guard against a pathological oscillation.
const MAX_PASSES: usize = 10_000;

/// Repairs `mesh` in place (see the module docs). Postcondition: [`count_degenerate`] under the
/// same options is all zero, there are no duplicate faces and no unreferenced points.
/// The mesh keeps its contract: one normal per face, recomputed at the end.
pub fn repair(mesh: &mut Mesh, opts: &RepairOptions) -> RepairReport {
    let report = repair_faces(mesh, opts);
    mesh.recompute_normals();
    report
}

/// The passes of [`repair`] over the points and faces; leaves `mesh.normals` stale, so it stays
/// private and [`repair`] recomputes them.
fn repair_faces(mesh: &mut Mesh, opts: &RepairOptions) -> RepairReport {
    let mut report = RepairReport { faces_in: mesh.faces.len(), vertices_in: mesh.points.len(), ..Default::default() };
    while report.passes < MAX_PASSES {
        report.passes += 1;
        let verdicts = classify_faces(mesh, &opts.degenerate);
        if verdicts.iter().all(|v| *v == Verdict::Good) {
            break;
        }
        let mut uf = UnionFind::new(mesh.points.len());
        let mut kept = Vec::with_capacity(mesh.faces.len());
        let mut counts = DegenerateCounts::default();
        for (f, v) in mesh.faces.iter().zip(&verdicts) {
            counts.add(*v);
            match *v {
                Verdict::Good => kept.push(*f),
                Verdict::ShortEdge { side } | Verdict::SmallAngle { side } => {
                    let (a, b) = (f[side as usize], f[(side as usize + 1) % 3]);
                    if uf.union(a, b) {
                        report.merged_vertices += 1;
                    }
                }
                Verdict::Coincident | Verdict::Collinear => {}
            }
        }
        report.deleted.coincident += counts.coincident;
        report.deleted.collinear += counts.collinear;
        report.deleted.short_edge += counts.short_edge;
        report.deleted.small_angle += counts.small_angle;
        merge_groups(mesh, &mut uf);
        for f in &mut kept {
            for v in f.iter_mut() {
                *v = uf.find(*v);
            }
        }
        mesh.faces = kept;
        // Normals are recomputed once at the end; until then they are stale.
        mesh.normals.clear();
    }
    let duplicates = duplicate_face_mask(mesh);
    report.deleted.duplicate = retain_faces(mesh, |i| !duplicates[i]);
    if opts.min_component_faces > 0 {
        let edges = EdgeTable::build(mesh);
        let (labels, count) = face_components(mesh, &edges);
        let mut sizes = vec![0usize; count];
        for &l in &labels {
            sizes[l as usize] += 1;
        }
        report.deleted.floater = retain_faces(mesh, |i| sizes[labels[i] as usize] >= opts.min_component_faces);
    }
    mesh.compact_points();
    mesh.normals.clear();
    report.faces_out = mesh.faces.len();
    report.vertices_out = mesh.points.len();
    report
}

/// Moves the root of every union-find group to the mean position of the group's points.
fn merge_groups(mesh: &mut Mesh, uf: &mut UnionFind) {
    let mut groups: std::collections::HashMap<u32, (DVec3, u32)> = std::collections::HashMap::new();
    for v in 0..mesh.points.len() as u32 {
        let r = uf.find(v);
        if r != v {
            let root_pos = mesh.points[r as usize].as_dvec3();
            let g = groups.entry(r).or_insert((root_pos, 1));
            g.0 += mesh.points[v as usize].as_dvec3();
            g.1 += 1;
        }
    }
    for (r, (sum, k)) in groups {
        mesh.points[r as usize] = (sum / k as f64).as_vec3();
    }
}

/// Keeps the faces for which `keep(index)` holds; returns how many were removed. Normals are
/// left stale (the caller recomputes them).
fn retain_faces(mesh: &mut Mesh, keep: impl Fn(usize) -> bool) -> usize {
    let before = mesh.faces.len();
    let mut i = 0;
    mesh.faces.retain(|_| {
        i += 1;
        keep(i - 1)
    });
    before - mesh.faces.len()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::topology::analyze;
    use crate::mesh::weld::weld_exact;
    use proptest::prelude::*;

    #[test]
    fn precedence_coincident_collinear_short_small() {
        let o = DegenerateOptions::default();
        let z = Vec3::ZERO;
        assert_eq!(classify(z, z, Vec3::X, &o), Verdict::Coincident);
        assert_eq!(classify(z, Vec3::X * 2.0, Vec3::X, &o), Verdict::Collinear);
        // Short side 0-1 (0.005 mm) and also a tiny angle: short edge wins.
        assert_eq!(classify(z, Vec3::new(0.005, 0.0, 0.0), Vec3::Y, &o), Verdict::ShortEdge { side: 0 });
        // A needle with no short side: the side opposite the smallest angle is side 1 (corners 1-2).
        let v = classify(z, Vec3::new(10.0, 0.0, 0.0), Vec3::new(10.0, 0.2, 0.0), &o);
        assert_eq!(v, Verdict::SmallAngle { side: 1 });
        // 2.5° is fine at the default 2°, degenerate at 3°.
        let apex = Vec3::new(10.0, 10.0 * 2.5f32.to_radians().tan(), 0.0);
        assert_eq!(classify(z, Vec3::new(10.0, 0.0, 0.0), apex, &o), Verdict::Good);
        let strict = DegenerateOptions { min_angle_deg: 3.0, ..o };
        assert!(matches!(classify(z, Vec3::new(10.0, 0.0, 0.0), apex, &strict), Verdict::SmallAngle { .. }));
    }

    #[test]
    fn merge_goes_to_the_midpoint() {
        // A sliver whose short side (0-1) is 0.004 mm sits on a square; the merged point is its midpoint.
        let soup = [[Vec3::ZERO, Vec3::new(0.004, 0.0, 0.0), Vec3::new(0.002, 5.0, 0.0)]];
        let mut mesh = weld_exact(&soup);
        mesh.faces.push([0, 2, 1]); // another face using both ends, which collapses
        let report = repair(&mut mesh, &RepairOptions::default());
        assert_eq!(report.merged_vertices, 1);
        assert_eq!(report.deleted.short_edge, 2);
        assert_eq!(mesh.faces.len(), 0);
        assert_eq!(report.passes, 2);
    }

    proptest! {
        /// After repair: no degenerate face under the same thresholds, no duplicate, no unreferenced
        /// point, every face proper, and the face count never grows.
        #[test]
        fn repair_postconditions(coords in prop::collection::vec((0u8..5, 0u8..5, 0u8..3, 0u8..4), 9..240)) {
            // Points on a coarse lattice, some nudged by 0.003 mm, so every kind of degenerate occurs.
            let p = |c: &(u8, u8, u8, u8)| Vec3::new(c.0 as f32 + 0.003 * c.3 as f32, c.1 as f32, c.2 as f32);
            let soup: Vec<[Vec3; 3]> = coords.chunks_exact(3).map(|t| [p(&t[0]), p(&t[1]), p(&t[2])]).collect();
            let mut mesh = weld_exact(&soup);
            let opts = RepairOptions::default();
            let report = repair(&mut mesh, &opts);
            prop_assert_eq!(count_degenerate(&mesh, &opts.degenerate).total(), 0);
            let t = analyze(&mesh);
            prop_assert_eq!(t.duplicate_faces, 0);
            prop_assert_eq!(t.unreferenced_vertices, 0);
            prop_assert!(mesh.faces.iter().all(is_proper));
            prop_assert!(report.faces_out <= report.faces_in);
            // The Mesh contract: one normal per face, and it is the normal of the face's winding
            // now (not one left over from before the merges).
            prop_assert_eq!(mesh.normals.len(), mesh.faces.len());
            for (i, n) in mesh.normals.iter().enumerate() {
                let [a, b, c] = mesh.corners(i);
                prop_assert_eq!(*n, crate::mesh::face_normal(a, b, c));
            }
            // Repair is idempotent.
            let again = repair(&mut mesh.clone(), &opts);
            prop_assert_eq!(again.faces_out, again.faces_in);
        }
    }
}
