//! Inspection: everything `edgelit inspect` reports about a mesh file, in one struct.

use super::load::{load_mesh, LoadOptions};
use super::repair::{count_degenerate, DegenerateCounts, DegenerateOptions};
use super::topology::analyze;
use crate::error::Result;
use serde::Serialize;
use std::path::Path;
use std::time::Instant;

/// The inspection report; field names are the JSON keys of `edgelit inspect --json`.
#[derive(Debug, Clone, Serialize)]
pub struct InspectReport {
    /// `"stl-binary"`, `"stl-ascii"` or `"obj"`.
    pub format: &'static str,
    /// Triangles in the welded mesh (non-finite ones dropped; OBJ quads count as two).
    pub triangles: usize,
    /// Points after the weld.
    pub vertices: usize,
    /// The unit the file was taken to be in: `"mm"`, `"cm"`, `"m"` or `"in"`.
    pub units_assumed: &'static str,
    /// Bounding-box size `[x, y, z]` in mm.
    pub bbox_mm: [f64; 3],
    /// Total triangle area in mm².
    pub surface_area_mm2: f64,
    /// Edges used by one face.
    pub boundary_edges: usize,
    /// Edges used by three or more faces.
    pub nonmanifold_edges: usize,
    /// Edge-connected pieces.
    pub components: usize,
    /// Faces repeating another's point set.
    pub duplicate_faces: usize,
    /// Points no face uses.
    pub unreferenced_vertices: usize,
    /// Triangles dropped for NaN or infinite coordinates.
    pub nonfinite_dropped: usize,
    /// Points merged by `--weld-tolerance`.
    pub tolerance_merged: usize,
    /// Degenerate triangles by category.
    pub degenerate: DegenerateCounts,
    /// Wall time of reading and analysing, seconds.
    pub seconds: f64,
}

/// Loads `path` and computes every figure of [`InspectReport`].
pub fn inspect_file(path: &Path, load: &LoadOptions, degenerate: &DegenerateOptions) -> Result<InspectReport> {
    let start = Instant::now();
    let loaded = load_mesh(path, load)?;
    let mesh = &loaded.mesh;
    let ((topology, degenerate), area) =
        rayon::join(|| rayon::join(|| analyze(mesh), || count_degenerate(mesh, degenerate)), || mesh.surface_area());
    let bbox_mm = mesh.bounds().map(|(lo, hi)| (hi - lo).as_dvec3().to_array()).unwrap_or([0.0; 3]);
    Ok(InspectReport {
        format: loaded.format.name(),
        triangles: mesh.faces.len(),
        vertices: mesh.points.len(),
        units_assumed: loaded.units_assumed.name(),
        bbox_mm,
        surface_area_mm2: area,
        boundary_edges: topology.boundary_edges,
        nonmanifold_edges: topology.nonmanifold_edges,
        components: topology.components,
        duplicate_faces: topology.duplicate_faces,
        unreferenced_vertices: topology.unreferenced_vertices,
        nonfinite_dropped: loaded.nonfinite_dropped,
        tolerance_merged: loaded.tolerance_merged,
        degenerate,
        seconds: start.elapsed().as_secs_f64(),
    })
}
