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
/// Far below any `min_angle` a user would set (1e-12 rad), so only truly flat triangles qualify.
const COLLINEAR_SINE: f64 = 1e-12;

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
    if a == b || b == c || a == c {
        return Verdict::Coincident;
    }
    let p = [a.as_dvec3(), b.as_dvec3(), c.as_dvec3()];
    let sides: [DVec3; 3] = [p[1] - p[0], p[2] - p[1], p[0] - p[2]];
    let len2 = sides.map(|s| s.length_squared());
    let cross = sides[0].cross(-sides[2]).length();
    let longest2 = len2[0].max(len2[1]).max(len2[2]);
    if cross <= COLLINEAR_SINE * longest2 {
        return Verdict::Collinear;
    }
    let side = (0..3).min_by(|&i, &j| len2[i].total_cmp(&len2[j])).expect("three sides") as u8;
    if len2[side as usize].sqrt() < opts.min_edge_mm {
        return Verdict::ShortEdge { side };
    }
    // The smallest angle sits at the corner opposite the shortest side, between the other two.
    let u = sides[(side as usize + 1) % 3];
    let v = -sides[(side as usize + 2) % 3];
    let angle = u.cross(v).length().atan2(u.dot(v)).to_degrees();
    if angle < opts.min_angle_deg {
        Verdict::SmallAngle { side }
    } else {
        Verdict::Good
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
    mesh.faces
        .par_iter()
        .map(|f| {
            if !is_proper(f) {
                return Verdict::Coincident;
            }
            let [a, b, c] = f.map(|v| mesh.points[v as usize]);
            classify(a, b, c, opts)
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
pub fn repair(mesh: &mut Mesh, opts: &RepairOptions) -> RepairReport {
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
    mesh.recompute_normals();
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

/// Keeps the faces for which `keep(index)` holds (normals follow); returns how many were removed.
fn retain_faces(mesh: &mut Mesh, keep: impl Fn(usize) -> bool) -> usize {
    let before = mesh.faces.len();
    let mut i = 0;
    mesh.faces.retain(|_| {
        i += 1;
        keep(i - 1)
    });
    let mut j = 0;
    mesh.normals.retain(|_| {
        j += 1;
        keep(j - 1)
    });
    before - mesh.faces.len()
}
