//! Loading a mesh file of any supported kind into millimetres, and saving one.
//!
//! `load_mesh` reads the file, picks the parser (OBJ by extension or by its first statement,
//! otherwise STL, whose flavour [`super::stl`] detects by size), welds, converts to millimetres
//! and optionally tolerance-welds. Every error names the path.

use super::obj::{parse_obj, write_obj};
use super::stl::{parse_stl, write_binary_stl, StlFormat};
use super::units::Units;
use super::weld::{weld_exact, weld_tolerance};
use super::Mesh;
use crate::error::{Context, Error, Result};
use crate::output::write_atomic;
use std::path::Path;

/// The file format a mesh was read from, named as in JSON reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MeshFormat {
    /// Binary STL.
    StlBinary,
    /// ASCII STL.
    StlAscii,
    /// Wavefront OBJ.
    Obj,
}

impl MeshFormat {
    /// `"stl-binary"`, `"stl-ascii"` or `"obj"`.
    pub fn name(self) -> &'static str {
        match self {
            MeshFormat::StlBinary => "stl-binary",
            MeshFormat::StlAscii => "stl-ascii",
            MeshFormat::Obj => "obj",
        }
    }
}

/// How to interpret a mesh file.
#[derive(Debug, Clone, Copy)]
pub struct LoadOptions {
    /// The file's unit, or `Auto` to guess from its size.
    pub units: Units,
    /// Merge positions closer than this (mm) after the exact weld; 0 disables.
    pub weld_tolerance_mm: f32,
}

impl Default for LoadOptions {
    fn default() -> Self {
        Self { units: Units::Auto, weld_tolerance_mm: 0.0 }
    }
}

/// A mesh read from a file, in millimetres, with what was learnt while reading it.
#[derive(Debug, Clone)]
pub struct LoadedMesh {
    /// The welded mesh in mm.
    pub mesh: Mesh,
    /// The file's format.
    pub format: MeshFormat,
    /// The unit the coordinates were taken to be in (never `Auto`).
    pub units_assumed: Units,
    /// Triangles dropped for NaN or infinite coordinates.
    pub nonfinite_dropped: usize,
    /// Points merged by the tolerance weld (0 without one).
    pub tolerance_merged: usize,
    /// The number of triangles in the file (before dropping non-finite ones; quads count as two).
    pub triangles_in_file: usize,
}

/// Reads the whole file, with errors that say what the path is when it is not a readable regular
/// file (directories, devices such as `/dev/zero`, pipes and sockets are refused, exit 2).
pub fn read_input_file(path: &Path) -> Result<Vec<u8>> {
    let meta = std::fs::metadata(path).map_err(|e| match e.kind() {
        std::io::ErrorKind::NotFound => Error::input(format!("{}: no such file", path.display())),
        _ => Error::input(format!("{}: cannot read: {e}", path.display())),
    })?;
    if meta.is_dir() {
        return Err(Error::input(format!("{}: is a directory, not a file", path.display())));
    }
    // A device, pipe or socket (`/dev/zero`, `/dev/stdin`) may never end: read only regular files.
    if !meta.is_file() {
        return Err(Error::input(format!(
            "{}: not a regular file (a device, pipe or socket, whose input may never end): copy it into a file first",
            path.display()
        )));
    }
    std::fs::read(path).map_err(|e| Error::input(format!("{}: cannot read: {e}", path.display())))
}

/// Whether the bytes look like OBJ text: the first statement is an OBJ keyword.
fn looks_like_obj(bytes: &[u8]) -> bool {
    let head = &bytes[..bytes.len().min(4096)];
    let Ok(text) = std::str::from_utf8(head).or_else(|e| std::str::from_utf8(&head[..e.valid_up_to()])) else {
        return false;
    };
    text.lines()
        .map(str::trim)
        .find(|l| !l.is_empty() && !l.starts_with('#'))
        .and_then(|l| l.split_ascii_whitespace().next())
        .is_some_and(|w| matches!(w, "v" | "vn" | "vt" | "f" | "o" | "g" | "mtllib" | "usemtl" | "s"))
}

/// Loads `path` (STL or OBJ) into a welded mesh in millimetres.
pub fn load_mesh(path: &Path, options: &LoadOptions) -> Result<LoadedMesh> {
    let bytes = read_input_file(path)?;
    let is_obj = path.extension().is_some_and(|e| e.eq_ignore_ascii_case("obj")) || looks_like_obj(&bytes);
    let (mut mesh, format, nonfinite_dropped, triangles_in_file) = if is_obj {
        let data = parse_obj(&bytes).context(path.display())?;
        drop(bytes);
        let dropped = data.nonfinite_dropped;
        let mesh = data.into_mesh();
        let total = mesh.faces.len() + dropped;
        (mesh, MeshFormat::Obj, dropped, total)
    } else {
        let stl = parse_stl(&bytes).context(path.display())?;
        drop(bytes);
        let format = match stl.format {
            StlFormat::Binary => MeshFormat::StlBinary,
            StlFormat::Ascii => MeshFormat::StlAscii,
        };
        let total = stl.soup.len() + stl.nonfinite_dropped;
        (weld_exact(&stl.soup), format, stl.nonfinite_dropped, total)
    };
    let diagonal = mesh.bounds().map(|(lo, hi)| (hi - lo).as_dvec3().length()).unwrap_or(0.0);
    let units_assumed = options.units.resolve(diagonal);
    mesh.scale(units_assumed.mm_per_unit());
    let tolerance_merged = weld_tolerance(&mut mesh, options.weld_tolerance_mm);
    Ok(LoadedMesh { mesh, format, units_assumed, nonfinite_dropped, tolerance_merged, triangles_in_file })
}

/// Errors (exit 2, naming `path`) when the loaded mesh has no triangles: an empty file, or every
/// triangle dropped as non-finite. The stages that transform a mesh call it; `inspect` reports
/// such a file instead.
pub fn require_triangles(path: &Path, loaded: &LoadedMesh) -> Result<()> {
    if !loaded.mesh.faces.is_empty() {
        return Ok(());
    }
    let why = if loaded.nonfinite_dropped > 0 {
        format!("all {} triangles have non-finite coordinates", loaded.nonfinite_dropped)
    } else {
        "the file holds none".to_string()
    };
    Err(Error::input(format!("{}: the mesh has no triangles ({why})", path.display())))
}

/// Saves `mesh` atomically: OBJ when the path ends in `.obj`, binary STL otherwise (mm).
pub fn save_mesh(path: &Path, mesh: &Mesh) -> Result<()> {
    if path.extension().is_some_and(|e| e.eq_ignore_ascii_case("obj")) {
        write_atomic(path, |w| write_obj(w, &mesh.points, &mesh.faces))
    } else {
        let soup = mesh.to_soup();
        write_atomic(path, |w| write_binary_stl(w, &soup))
    }
}
