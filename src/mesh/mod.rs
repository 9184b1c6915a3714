//! Indexed meshes and everything done to them in 3D.
//!
//! The layout is VTK's polydata: a points array (each vertex once), a faces array of point ids and
//! a per-face normals array, all plain `Vec`s, so every algorithm is a loop over arrays with no
//! per-triangle heap objects. Lengths are millimetres once a mesh has been loaded (see [`units`]).

pub mod bvh;
pub mod cells;
pub mod closest;
pub mod demo;
pub mod frame;
pub mod fuse;
pub mod inspect;
pub mod load;
pub mod obj;
pub mod quad;
pub mod repair;
pub mod shapes;
pub mod simplify;
pub mod sort;
pub mod stl;
pub mod topology;
pub mod units;
pub mod weld;

use glam::{DVec3, Vec3};

/// A triangle mesh in the VTK polydata layout.
///
/// Invariants kept by every function that returns a `Mesh`: `normals.len() == faces.len()`, and
/// every id in `faces` is `< points.len()`. Faces may be degenerate (repeated ids, zero area)
/// until [`repair`] has run; the normal of a zero-area face is the zero vector.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Mesh {
    /// Vertex positions, each distinct position once (after welding).
    pub points: Vec<Vec3>,
    /// Triangles as three point ids, counter-clockwise seen from outside.
    pub faces: Vec<[u32; 3]>,
    /// Unit normal per face, from the winding (zero for a zero-area face).
    pub normals: Vec<Vec3>,
}

/// A quad mesh: the regular wireframe the lamp is drawn from.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct QuadMesh {
    /// Vertex positions.
    pub points: Vec<Vec3>,
    /// Quads as four point ids in order around the quad.
    pub quads: Vec<[u32; 4]>,
}

/// A triangle soup: three corner positions per triangle, as STL stores them.
pub type Soup = Vec<[Vec3; 3]>;

impl Mesh {
    /// Builds a mesh from points and faces, computing the face normals.
    pub fn new(points: Vec<Vec3>, faces: Vec<[u32; 3]>) -> Self {
        let mut mesh = Mesh { points, faces, normals: Vec::new() };
        mesh.recompute_normals();
        mesh
    }

    /// Recomputes every face normal from the winding (parallel).
    pub fn recompute_normals(&mut self) {
        use rayon::prelude::*;
        let points = &self.points;
        self.normals = self
            .faces
            .par_iter()
            .map(|f| face_normal(points[f[0] as usize], points[f[1] as usize], points[f[2] as usize]))
            .collect();
    }

    /// The three corner positions of face `i`.
    #[inline]
    pub fn corners(&self, i: usize) -> [Vec3; 3] {
        let f = self.faces[i];
        [self.points[f[0] as usize], self.points[f[1] as usize], self.points[f[2] as usize]]
    }

    /// Total surface area in mm² (f64 accumulation).
    pub fn surface_area(&self) -> f64 {
        use rayon::prelude::*;
        (0..self.faces.len())
            .into_par_iter()
            .map(|i| {
                let [a, b, c] = self.corners(i);
                triangle_area(a, b, c)
            })
            .sum()
    }

    /// Axis-aligned bounds `(min, max)` of the referenced points; `None` for a mesh without faces.
    pub fn bounds(&self) -> Option<(Vec3, Vec3)> {
        use rayon::prelude::*;
        if self.faces.is_empty() {
            return None;
        }
        let empty = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
        let grow = |(lo, hi): (Vec3, Vec3), p: Vec3| (lo.min(p), hi.max(p));
        let bounds = self
            .faces
            .par_iter()
            .with_min_len(1 << 14)
            .fold(
                || empty,
                |acc, f| {
                    let acc = grow(acc, self.points[f[0] as usize]);
                    let acc = grow(acc, self.points[f[1] as usize]);
                    grow(acc, self.points[f[2] as usize])
                },
            )
            .reduce(|| empty, |a, b| (a.0.min(b.0), a.1.max(b.1)));
        Some(bounds)
    }

    /// Multiplies every coordinate by `factor` (unit conversion); normals are unchanged.
    pub fn scale(&mut self, factor: f32) {
        if factor != 1.0 {
            for p in &mut self.points {
                *p *= factor;
            }
        }
    }

    /// The triangle soup of this mesh (three positions per face), e.g. for writing STL.
    pub fn to_soup(&self) -> Soup {
        (0..self.faces.len()).map(|i| self.corners(i)).collect()
    }
}

/// Unit normal of triangle `abc` from its winding, or zero when its area is zero. Computed in
/// f32 (a unit direction needs no more), falling back to f64 for triangles so small or thin that
/// the f32 cross product underflows.
#[inline]
pub fn face_normal(a: Vec3, b: Vec3, c: Vec3) -> Vec3 {
    let n = (b - a).cross(c - a);
    let len2 = n.length_squared();
    if len2 > 1e-30 && len2.is_finite() {
        return n / len2.sqrt();
    }
    let n = (b.as_dvec3() - a.as_dvec3()).cross(c.as_dvec3() - a.as_dvec3());
    let len = n.length();
    if len > 0.0 {
        (n / len).as_vec3()
    } else {
        Vec3::ZERO
    }
}

/// Area of triangle `abc`, computed in f64.
#[inline]
pub fn triangle_area(a: Vec3, b: Vec3, c: Vec3) -> f64 {
    let (a, b, c): (DVec3, DVec3, DVec3) = (a.as_dvec3(), b.as_dvec3(), c.as_dvec3());
    0.5 * (b - a).cross(c - a).length()
}
