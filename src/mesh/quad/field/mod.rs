//! Curvature-aligned quads (issue 23, `quad --method field`, `--style field`): Instant Meshes'
//! field-aligned remeshing (Jakob, Tarini, Panozzo, Sorkine-Hornung 2015) on the triangle mesh,
//! written for this project (the `quadrs` crate, an experimental port, took 6.1 s for ~5,000
//! quads from a 20,000-face scan on this machine, 20× the budget; see the note).
//!
//! Steps, each its own module:
//! 1. [`hierarchy`]: the vertex graph, coarsened by pairing neighbours, for multigrid relaxation.
//! 2. [`orientation`]: a 4-RoSy direction field per vertex, smoothed by Gauss–Seidel relaxation
//!    coarse to fine, pulled toward the principal curvature direction where the surface is
//!    clearly anisotropic ([`Align::Curvature`]) and toward the subject's up elsewhere (or
//!    everywhere with [`Align::Up`]).
//! 3. [`position`]: a 4-PoSy lattice at twice the target spacing, relaxed the same way.
//! 4. [`extract`]: vertices on one lattice point collapse, lattice neighbours become edges,
//!    faces are traced, and each polygon is split into quads at the target spacing.
//! 5. [`fit`]: the quad vertices move onto the input surface (Hoppe et al.'s distance energy,
//!    connectivity held), so the quads follow the folds a lattice point sits across and reach
//!    over what the lattice left uncovered (a collapsed finger, an open scan's rim strip).
//!
//! Limits: like Instant Meshes, a fixed-spacing lattice cannot follow a surface whose
//! circumference changes along a field line (a torus's inner and outer equators, a cone) without
//! singularities; an open surface's rim can keep a strip up to one lattice cell wide uncovered
//! where the fit cannot pull the quads over it without bending them out of square. The fit's
//! least squares overshoot relief at the spacing, so `coverage` can pass 1 (see [`fit`]).

pub mod extract;
pub mod fit;
pub mod flow;
pub mod hierarchy;
pub mod holes;
pub mod orientation;
pub mod position;
pub mod snap;

use self::hierarchy::Level;
use self::orientation::{any_tangent, combine, tangent, Target};
use super::quad_quality;
use crate::error::{Error, Result};
use crate::mesh::{Mesh, QuadMesh};
use glam::DVec3;
use serde::Serialize;
use std::collections::HashMap;

/// The fewest quads a target may ask for.
pub const MIN_TARGET_QUADS: u32 = 6;
/// A target may ask for at most this many quads per input triangle.
pub const MAX_QUADS_PER_FACE: u64 = 4;

/// How dense the quads are.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Density {
    /// About this many quads (spacing `sqrt(area / n)`).
    TargetQuads(u32),
    /// Quads of about this edge length (mm).
    Spacing(f64),
    /// A quarter of the face count, as the grid method does (clamped to 100..=50,000).
    Auto,
}

/// What the orientation field follows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Align {
    /// Principal curvature where the surface is clearly anisotropic, the up axis elsewhere.
    Curvature,
    /// The up axis everywhere.
    Up,
}

impl Align {
    /// Lower-case name: `curvature` or `up`.
    pub fn name(self) -> &'static str {
        match self {
            Align::Curvature => "curvature",
            Align::Up => "up",
        }
    }
}

/// Options of [`field_quads`].
#[derive(Debug, Clone, PartialEq)]
pub struct FieldOptions {
    /// Density (default auto).
    pub density: Density,
    /// Alignment (default curvature).
    pub align: Align,
    /// The subject's up (any length; default +Z).
    pub up: DVec3,
    /// Seed of the initial field where nothing pulls it (deterministic for a seed).
    pub seed: u64,
    /// Gauss–Seidel sweeps of the orientation field on each coarse level.
    pub orientation_sweeps: usize,
    /// Sweeps of the orientation field on the finest level (the mesh's own vertices).
    pub finest_orientation_sweeps: usize,
    /// Sweeps of the position field on each coarse level.
    pub position_sweeps: usize,
    /// Sweeps of the position field on the finest level.
    pub finest_position_sweeps: usize,
    /// Pull of the up target, in neighbours' weights, scaled by how far up lies in the tangent plane.
    pub up_weight: f64,
    /// Pull of the curvature target, in neighbours' weights, scaled by the anisotropy.
    pub curvature_weight: f64,
    /// A vertex whose curvature anisotropy (`(|k1|−|k2|)/(|k1|+|k2|)`) reaches this follows curvature.
    pub anisotropy_threshold: f64,
    /// Repair instead of refusing a non-manifold mesh: leave out each triangle that would be the
    /// third on an edge (false: refuse, as `quad` does; the pipeline repairs).
    pub drop_nonmanifold: bool,
    /// Make the edges' whole lattice offsets consistent around the triangles before extraction
    /// ([`flow`]: fewer singular vertices; false: rounded as Instant Meshes does).
    pub consistent_offsets: bool,
    /// Rounds of [`fit`] (0: the quads keep their lattice points).
    pub fit_iterations: usize,
    /// [`fit`]'s spring weight ([`fit::FIT_SPRING`]).
    pub fit_spring: f64,
}

impl Default for FieldOptions {
    fn default() -> Self {
        Self {
            density: Density::Auto,
            align: Align::Curvature,
            up: DVec3::Z,
            seed: 1,
            // The coarse levels do the work: each halves the one below (see `hierarchy`), so the
            // field prolonged to the finest level is already settled but for local detail, and
            // a few sweeps there suffice (on the bunny the mean turn per sweep is ~0.7° by the
            // 3rd; the lattice's mean shift ~0.5% of a cell by the 6th). The finest level
            // holds half of all vertices, so its sweeps were two thirds of the time at 20 each.
            // With the flow step (`flow`), 5 and 10: the test sphere has 8-11 singular vertices
            // for seeds 1-4 (3 and 8: 10-16, one defect left on every seed; 20 and 20: 8-12 at
            // 0.1 s more on each scan), the torus none.
            orientation_sweeps: 10,
            finest_orientation_sweeps: 5,
            position_sweeps: 10,
            finest_position_sweeps: 10,
            up_weight: 0.1,
            curvature_weight: 0.5,
            anisotropy_threshold: 0.5,
            drop_nonmanifold: false,
            consistent_offsets: true,
            fit_iterations: fit::FIT_ITERATIONS,
            fit_spring: fit::FIT_SPRING,
        }
    }
}

/// What [`field_quads`] did. Serialises into the `quad --method field --json` report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FieldReport {
    /// `field`.
    pub method: &'static str,
    /// `curvature` or `up`.
    pub align: &'static str,
    /// Target quad edge length (mm).
    pub spacing_mm: f64,
    /// Quads written.
    pub quads: usize,
    /// Vertices written.
    pub vertices: usize,
    /// Input triangles.
    pub faces_in: usize,
    /// Interior vertices (on no border edge) of valence other than 4.
    pub singularities: usize,
    /// Sum over interior vertices of `4 − valence` (8 for a closed genus-0 quad mesh, 0 for a torus).
    pub valence_deficit_sum: i64,
    /// Border edges of the quad mesh (used by one quad).
    pub border_edges: usize,
    /// Quads over all faces written (1: the output is all quads).
    pub quad_fraction: f64,
    /// Share of quads whose corner angles all lie within 45°–135°.
    pub regular_fraction: f64,
    /// Largest longest-side / shortest-side ratio of a quad.
    pub max_aspect: f64,
    /// Quad area over the input's area.
    pub coverage: f64,
    /// Hierarchy levels.
    pub levels: usize,
    /// Polygons traced before the split, by side count from 3 to [`extract::MAX_FACE`].
    pub polygons: [usize; extract::MAX_FACE - 2],
    /// Traced loops left out (holes of the extraction).
    pub loops_dropped: usize,
    /// Pairs of traced triangles merged into quads before the split.
    pub triangle_pairs: usize,
    /// Vertices that followed curvature (the rest followed up).
    pub curvature_vertices: usize,
    /// Triangles left out because they were the third on an edge (with `drop_nonmanifold`).
    pub nonmanifold_faces_dropped: usize,
    /// Input triangles around which the orientation field turns by a quarter turn or more
    /// (the field's own singularities; 8 quarter turns in all on a sphere).
    pub field_singularities: usize,
    /// Triangles whose rounded lattice offsets do not sum to zero (lattice defects; see [`flow`]).
    pub position_defects: usize,
    /// Lattice defects left after [`flow::cancel`] (as many as before without `consistent_offsets`).
    pub position_defects_left: usize,
    /// Mean distance (mm) from the input's samples (3 per triangle, area-weighted) to the quads at
    /// the lattice points, before [`fit`] (0 with no fit rounds).
    pub fit_distance_before_mm: f64,
    /// The same after [`fit`] moved the quad vertices.
    pub fit_distance_mm: f64,
}

/// The result of [`field_quads`].
#[derive(Debug, Clone)]
pub struct FieldResult {
    /// The quads, counter-clockwise seen from outside (the input's winding).
    pub mesh: QuadMesh,
    /// Figures of the run.
    pub report: FieldReport,
}

/// Remeshes `mesh` into field-aligned quads (see the module docs).
///
/// Errors (input): no triangles or no area; a target below [`MIN_TARGET_QUADS`] or above
/// [`MAX_QUADS_PER_FACE`] × the face count; a spacing that is not a positive number; a
/// non-manifold mesh (an edge of three or more triangles) or one whose neighbouring triangles
/// wind against each other (non-orientable or badly wound); no quad extracted.
pub fn field_quads(mesh: &Mesh, options: &FieldOptions) -> Result<FieldResult> {
    if mesh.faces.is_empty() {
        return Err(Error::input("quad: the mesh has no triangles"));
    }
    let repaired;
    let mut nonmanifold_faces_dropped = 0;
    let mesh = match check_manifold(mesh) {
        Ok(()) => mesh,
        Err(_) if options.drop_nonmanifold => {
            let (m, dropped) = without_nonmanifold_faces(mesh);
            nonmanifold_faces_dropped = dropped;
            repaired = m;
            &repaired
        }
        Err(e) => return Err(e),
    };
    // Summed in face order, not by `Mesh::surface_area` (a parallel sum whose rounding depends
    // on how the threads split it): every length follows the spacing, so its last bit must
    // not vary from run to run (it changed the happy Buddha's quads between runs).
    let area: f64 = (0..mesh.faces.len()).map(|i| triangle_area_of(mesh, i)).sum();
    if area.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
        return Err(Error::input("quad: the mesh's triangles have zero area in total"));
    }
    let faces = mesh.faces.len() as u64;
    let spacing = match options.density {
        Density::TargetQuads(n) => {
            if n < MIN_TARGET_QUADS || n as u64 > MAX_QUADS_PER_FACE * faces {
                return Err(Error::input(format!(
                    "quad: --target-quads {n} is out of range: at least {MIN_TARGET_QUADS} and at most \
                     {MAX_QUADS_PER_FACE} × the input's {faces} triangles ({})",
                    MAX_QUADS_PER_FACE * faces
                )));
            }
            (area / n as f64).sqrt()
        }
        Density::Spacing(s) => {
            if !(s.is_finite() && s > 0.0) {
                return Err(Error::input(format!("quad: --spacing {s}: must be a positive number of mm")));
            }
            s
        }
        Density::Auto => (area / (faces / 4).clamp(100, 50_000) as f64).sqrt(),
    };
    let up = options.up.try_normalize().unwrap_or(DVec3::Z);
    let lattice = 2.0 * spacing;

    let base = base_level(mesh);
    // The curvature fit and the hierarchy both read only level 0: on two cores at once.
    let (directions, levels) =
        rayon::join(|| orientation::principal_directions(&base, lattice), || hierarchy::build(base.clone()));
    let mut curvature_vertices = 0;
    let targets0: Vec<Target> = (0..base.len())
        .map(|i| {
            let n = base.n[i];
            let (dir, aniso) = directions[i];
            if options.align == Align::Curvature && aniso >= options.anisotropy_threshold {
                curvature_vertices += 1;
                return Target { dir, weight: options.curvature_weight * aniso };
            }
            let t = up - n * n.dot(up);
            match tangent(up, n) {
                Some(dir) => Target { dir, weight: options.up_weight * t.length_squared() },
                None => Target { dir: any_tangent(n), weight: 0.0 },
            }
        })
        .collect();
    drop(base);
    let mut rng = SplitMix(options.seed);

    // Targets on every level (the children's combined, weight their mean).
    let mut targets = vec![targets0];
    for l in 1..levels.len() {
        let fine = &levels[l - 1];
        let coarse = &levels[l];
        let mut items: Vec<Vec<(DVec3, DVec3, f64)>> = vec![Vec::new(); coarse.len()];
        for (i, &c) in fine.parent.iter().enumerate() {
            let t = targets[l - 1][i];
            items[c as usize].push((t.dir, fine.n[i], t.weight));
        }
        let level_targets = items
            .into_iter()
            .enumerate()
            .map(|(c, list)| {
                let k = list.len().max(1) as f64;
                match combine(list, coarse.n[c]) {
                    Some((dir, w)) => Target { dir, weight: w / k },
                    None => Target { dir: any_tangent(coarse.n[c]), weight: 0.0 },
                }
            })
            .collect();
        targets.push(level_targets);
    }

    // Orientation, coarse to fine.
    let top = levels.len() - 1;
    let mut q: Vec<Vec<DVec3>> = levels.iter().map(|l| vec![DVec3::ZERO; l.len()]).collect();
    for c in 0..levels[top].len() {
        let n = levels[top].n[c];
        let t = targets[top][c];
        q[top][c] = if t.weight > 0.0 { t.dir } else { random_tangent(&mut rng, n) };
    }
    for l in (0..=top).rev() {
        if l < top {
            let (fine, coarse) = (&levels[l], &q[l + 1]);
            let prolonged: Vec<DVec3> = (0..fine.len())
                .map(|i| tangent(coarse[fine.parent[i] as usize], fine.n[i]).unwrap_or_else(|| any_tangent(fine.n[i])))
                .collect();
            q[l] = prolonged;
        }
        let sweeps = if l == 0 { options.finest_orientation_sweeps } else { options.orientation_sweeps };
        orientation::relax(&levels[l], &mut q[l], &targets[l], sweeps);
    }
    // Restrict the final field to the coarse levels, for the position solve there.
    for l in 1..levels.len() {
        let fine = &levels[l - 1];
        let mut items: Vec<Vec<(DVec3, DVec3, f64)>> = vec![Vec::new(); levels[l].len()];
        for (i, &c) in fine.parent.iter().enumerate() {
            items[c as usize].push((q[l - 1][i], fine.n[i], fine.area[i].max(1e-300)));
        }
        let restricted: Vec<DVec3> = items
            .into_iter()
            .enumerate()
            .map(|(c, list)| {
                combine(list, levels[l].n[c]).map(|(d, _)| d).unwrap_or_else(|| any_tangent(levels[l].n[c]))
            })
            .collect();
        q[l] = restricted;
    }

    // Positions, coarse to fine.
    let mut o: Vec<DVec3> = (0..levels[top].len())
        .map(|c| {
            let (p, n) = (levels[top].p[c], levels[top].n[c]);
            let t = any_tangent(n);
            let b = n.cross(t);
            p + (t * (rng.unit() - 0.5) + b * (rng.unit() - 0.5)) * lattice
        })
        .collect();
    for l in (0..=top).rev() {
        let level = &levels[l];
        if l < top {
            o = (0..level.len())
                .map(|i| {
                    let (p, n) = (level.p[i], level.n[i]);
                    let x = o[level.parent[i] as usize];
                    position::round_4(x - n * n.dot(x - p), q[l][i], n, p, lattice)
                })
                .collect();
        }
        let sweeps = if l == 0 { options.finest_position_sweeps } else { options.position_sweeps };
        position::relax(level, &q[l], &mut o, lattice, sweeps);
    }

    let (offsets, flow_stats) =
        flow::lattice_offsets(&mesh.faces, &levels[0], &q[0], &mut o, lattice, options.consistent_offsets);
    let surface = snap::Surface::new(mesh, spacing);
    let mut extracted = extract::extract(&surface, &levels[0], &o, &offsets, lattice);
    let fitted = fit::fit(
        mesh,
        &surface,
        &mut extracted.mesh,
        &extracted.on_rim,
        spacing,
        options.fit_iterations,
        options.fit_spring,
    );
    if extracted.mesh.quads.is_empty() {
        return Err(Error::input(format!(
            "quad: the field gave no quads at a spacing of {spacing:.3} mm on a surface of {area:.1} mm²; \
             ask for more quads"
        )));
    }
    let stats = valence_stats(&extracted.mesh);
    let (regular_fraction, max_aspect) = quad_quality(&extracted.mesh);
    let quad_area: f64 = extracted.mesh.quads.iter().map(|quad| quad_area(&extracted.mesh, quad)).sum();
    let report = FieldReport {
        method: "field",
        align: options.align.name(),
        spacing_mm: spacing,
        quads: extracted.mesh.quads.len(),
        vertices: extracted.mesh.points.len(),
        faces_in: mesh.faces.len(),
        singularities: stats.singular,
        valence_deficit_sum: stats.deficit_sum,
        border_edges: stats.border_edges,
        quad_fraction: 1.0,
        regular_fraction,
        max_aspect,
        coverage: quad_area / area,
        levels: levels.len(),
        polygons: extracted.polygons,
        loops_dropped: extracted.loops_dropped,
        triangle_pairs: extracted.triangle_pairs,
        curvature_vertices,
        nonmanifold_faces_dropped,
        field_singularities: orientation::singular_faces(mesh, &levels[0], &q[0]),
        position_defects: flow_stats.defects_before,
        position_defects_left: flow_stats.defects_after,
        fit_distance_before_mm: fitted.mean_distance_before,
        fit_distance_mm: fitted.mean_distance_after,
    };
    Ok(FieldResult { mesh: extracted.mesh, report })
}

/// Refuses meshes the fields cannot live on: an edge of three or more triangles, or two
/// triangles that run along their shared edge the same way (inconsistent winding or a
/// non-orientable surface).
fn check_manifold(mesh: &Mesh) -> Result<()> {
    // Each directed edge as (low end, high end, whether it runs high to low), sorted: an
    // undirected edge's uses are one run, its two directions sub-runs within it (a sort of
    // ~60,000 edges is several times faster than counting them in hash maps).
    let mut uses: Vec<(u32, u32, bool)> = Vec::with_capacity(mesh.faces.len() * 3);
    for f in &mesh.faces {
        for k in 0..3 {
            let (a, b) = (f[k], f[(k + 1) % 3]);
            if a != b {
                uses.push((a.min(b), a.max(b), a > b));
            }
        }
    }
    uses.sort_unstable();
    let (mut nonmanifold, mut against) = (0usize, 0usize);
    for run in uses.chunk_by(|x, y| (x.0, x.1) == (y.0, y.1)) {
        nonmanifold += usize::from(run.len() > 2);
        let backward = run.iter().filter(|u| u.2).count();
        against += usize::from(backward > 1) + usize::from(run.len() - backward > 1);
    }
    if nonmanifold > 0 {
        return Err(Error::input(format!(
            "quad: the mesh is non-manifold: {nonmanifold} edges are shared by three or more triangles; \
             repair or re-export the mesh"
        )));
    }
    if against > 0 {
        return Err(Error::input(format!(
            "quad: the mesh is not consistently oriented: along {against} edges both triangles run the same \
             way (non-orientable or wound inconsistently); repair or re-export the mesh"
        )));
    }
    Ok(())
}

/// `mesh` without the triangles that would be the third (or later, in face order) on an edge,
/// and how many were left out.
fn without_nonmanifold_faces(mesh: &Mesh) -> (Mesh, usize) {
    let mut uses: HashMap<(u32, u32), u32> = HashMap::with_capacity(mesh.faces.len() * 3);
    let mut kept = Vec::with_capacity(mesh.faces.len());
    for f in &mesh.faces {
        let keys: Vec<(u32, u32)> = (0..3).map(|k| (f[k].min(f[(k + 1) % 3]), f[k].max(f[(k + 1) % 3]))).collect();
        if keys.iter().any(|e| uses.get(e).copied().unwrap_or(0) >= 2) {
            continue;
        }
        for e in keys {
            *uses.entry(e).or_insert(0) += 1;
        }
        kept.push(*f);
    }
    let dropped = mesh.faces.len() - kept.len();
    (Mesh::new(mesh.points.clone(), kept), dropped)
}

/// The area of triangle `i` of `mesh` (mm²).
fn triangle_area_of(mesh: &Mesh, i: usize) -> f64 {
    let [a, b, c] = mesh.corners(i);
    crate::mesh::triangle_area(a, b, c)
}

/// Level 0 of the hierarchy: the mesh's vertices with area-weighted normals and a third of
/// their triangles' areas.
fn base_level(mesh: &Mesh) -> Level {
    let count = mesh.points.len();
    let mut n = vec![DVec3::ZERO; count];
    let mut area = vec![0.0f64; count];
    for (i, f) in mesh.faces.iter().enumerate() {
        let [a, b, c] = mesh.corners(i);
        let cross = (b - a).as_dvec3().cross((c - a).as_dvec3());
        for k in 0..3 {
            n[f[k] as usize] += cross;
            area[f[k] as usize] += cross.length() / 6.0;
        }
    }
    let n = n.into_iter().map(|v| v.try_normalize().unwrap_or(DVec3::Z)).collect();
    let (start, adj) = Level::triangle_rows(count, &mesh.faces);
    Level { p: mesh.points.iter().map(|p| p.as_dvec3()).collect(), n, area, start, adj, parent: Vec::new() }
}

/// Valence figures of a quad mesh.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ValenceStats {
    /// Interior vertices of valence other than 4.
    pub singular: usize,
    /// Sum over interior vertices of `4 − valence`.
    pub deficit_sum: i64,
    /// Edges used by one quad.
    pub border_edges: usize,
}

/// Counts the singular vertices of `mesh`: a vertex is interior when none of its edges is a
/// border edge; its valence is its count of distinct edges. Unused points are ignored.
pub fn valence_stats(mesh: &QuadMesh) -> ValenceStats {
    let mut uses: HashMap<(u32, u32), u32> = HashMap::with_capacity(mesh.quads.len() * 4);
    for q in &mesh.quads {
        for k in 0..4 {
            let (a, b) = (q[k], q[(k + 1) % 4]);
            *uses.entry((a.min(b), a.max(b))).or_insert(0) += 1;
        }
    }
    let mut valence = vec![0i64; mesh.points.len()];
    let mut border = vec![false; mesh.points.len()];
    let mut border_edges = 0;
    for (&(a, b), &k) in &uses {
        valence[a as usize] += 1;
        valence[b as usize] += 1;
        if k == 1 {
            border[a as usize] = true;
            border[b as usize] = true;
            border_edges += 1;
        }
    }
    let mut stats = ValenceStats { border_edges, ..ValenceStats::default() };
    for v in 0..mesh.points.len() {
        if valence[v] > 0 && !border[v] {
            stats.deficit_sum += 4 - valence[v];
            stats.singular += usize::from(valence[v] != 4);
        }
    }
    stats
}

/// Area of a quad as its two triangles across the 0–2 diagonal.
fn quad_area(mesh: &QuadMesh, q: &[u32; 4]) -> f64 {
    let p = q.map(|v| mesh.points[v as usize].as_dvec3());
    0.5 * ((p[1] - p[0]).cross(p[2] - p[0]).length() + (p[2] - p[0]).cross(p[3] - p[0]).length())
}

/// A unit tangent of `n` in a random direction.
fn random_tangent(rng: &mut SplitMix, n: DVec3) -> DVec3 {
    let t = any_tangent(n);
    let a = rng.unit() * std::f64::consts::TAU;
    t * a.cos() + n.cross(t) * a.sin()
}

/// SplitMix64: a small deterministic generator for the seeded initial field.
struct SplitMix(u64);

impl SplitMix {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::shapes::icosphere;

    /// Counts of `check_manifold` as it made them before it sorted the edges: (edges of three
    /// or more triangles, directed edges used twice), by hash maps.
    fn counts_by_maps(mesh: &Mesh) -> (usize, usize) {
        let mut directed: HashMap<(u32, u32), u32> = HashMap::new();
        for f in &mesh.faces {
            for k in 0..3 {
                let (a, b) = (f[k], f[(k + 1) % 3]);
                if a != b {
                    *directed.entry((a, b)).or_insert(0) += 1;
                }
            }
        }
        let mut undirected: HashMap<(u32, u32), u32> = HashMap::new();
        let mut against = 0;
        for (&(a, b), &k) in &directed {
            *undirected.entry((a.min(b), a.max(b))).or_insert(0) += k;
            against += usize::from(k > 1);
        }
        (undirected.values().filter(|&&k| k > 2).count(), against)
    }

    /// The counts `check_manifold`'s message gives (0, 0 when it accepts the mesh).
    fn counts_in_message(mesh: &Mesh) -> (usize, usize) {
        let Err(e) = check_manifold(mesh) else { return (0, 0) };
        let n: usize = e.message.split_whitespace().find_map(|w| w.parse().ok()).expect("a count");
        if e.message.contains("non-manifold") {
            (n, 0)
        } else {
            (0, n)
        }
    }

    #[test]
    fn manifold_check_counts_as_the_hash_maps_did() {
        let sphere = icosphere(2, 10.0);
        assert_eq!(counts_in_message(&sphere), (0, 0));
        assert_eq!(counts_by_maps(&sphere), (0, 0));
        // Two faces turned over: each of their edges runs the same way as its neighbour's.
        let mut flipped = sphere.clone();
        for f in [3, 40] {
            flipped.faces[f].swap(1, 2);
        }
        let maps = counts_by_maps(&flipped);
        assert!(maps.0 == 0 && maps.1 >= 3, "{maps:?}");
        assert_eq!(counts_in_message(&flipped), maps);
        // Fins: four more triangles to one apex on two of the sphere's edges.
        let mut fins = sphere.clone();
        let apex = fins.points.len() as u32;
        fins.points.push(glam::Vec3::new(0.0, 0.0, 30.0));
        let [a, b, c] = fins.faces[0];
        fins.faces.extend([[a, b, apex], [b, c, apex], [b, a, apex], [a, b, apex]]);
        let maps = counts_by_maps(&fins);
        assert!(maps.0 >= 2, "{maps:?}");
        assert_eq!(counts_in_message(&fins), (maps.0, 0), "non-manifold is reported first");
    }
}
