//! The wrapping surface and its U/V grid (paper §III steps 1–2, Figs. 7–8), and the ray cast
//! from each grid node toward the guide line (step 3, Fig. 9).
//!
//! Grid layout shared by all three surfaces: `cols × rows` nodes, node `(i, j)` at index
//! `j * cols + i`; `i` runs along U (around the axis, or across the view for the plane), `j` along
//! V (along the axis from its low end to its high end, or up the view). U is periodic for the
//! cylinder and the sphere (`cols == u`, column `u` is column 0) and open for the plane
//! (`cols == u + 1`); there are always `rows == v + 1` rows. Cells `(i, j)` for `i < u`, `j < v`
//! have the corners `(i, j), (i+1, j), (i+1, j+1), (i, j+1)`, which is counter-clockwise seen from
//! outside the wrapping surface (from the viewer, for the plane).

use super::WrapKind;
use glam::{DVec3, Vec3};
use std::f64::consts::{PI, TAU};

/// Rows at the two ends of the V range are moved inward by this fraction of the range, so the end
/// rows of an open tube or plate hit its faces rather than grazing its border.
const END_INSET: f64 = 1e-3;

/// The wrapping surface: frame, size, and grid resolution.
#[derive(Debug, Clone)]
pub(super) struct WrapSurface {
    pub kind: WrapKind,
    /// Point on the guide line (cylinder, sphere: centre; plane: centre of the mesh).
    pub center: DVec3,
    /// Guide direction (cylinder, sphere: axis; plane: view direction, the way rays travel).
    pub axis: DVec3,
    /// U reference direction, perpendicular to `axis` (θ = 0 for cylinder and sphere).
    pub e1: DVec3,
    /// Completes the frame: `e1 × e2 == axis` (cylinder, sphere) or `e1 × e2 == −axis` (plane).
    pub e2: DVec3,
    /// Cylinder: radius; sphere: radius; plane: ray length (the depth range plus margins).
    pub reach: f64,
    /// Cylinder: axial range of the mesh `[lo, hi]` (relative to `center`); plane: range along `e2`.
    pub v_range: (f64, f64),
    /// Plane: range along `e1`; cylinder: unused.
    pub u_range: (f64, f64),
    /// Plane: depth at which rays start (along `axis`, relative to `center`).
    pub plane_start: f64,
    /// Surface size used to make cells square: mean length of a U line and of a V line on the mesh.
    pub u_length: f64,
    pub v_length: f64,
}

/// The grid on a wrapping surface: `u × v` cells.
#[derive(Debug, Clone)]
pub(super) struct Grid<'a> {
    pub surface: &'a WrapSurface,
    pub u: u32,
    pub v: u32,
}

/// One ray: `origin + t * dir`, `t` in `[0, t_max]`, `dir` unit length.
#[derive(Debug, Clone, Copy)]
pub(super) struct NodeRay {
    pub origin: Vec3,
    pub dir: Vec3,
    pub t_max: f32,
}

impl WrapSurface {
    /// Sizes the surface of `kind` around the referenced vertices `points` of a mesh whose
    /// area-weighted triangle centroids are `centroids` (with areas `weights`). `axis` is unit
    /// length; `margin` is the fraction by which the surface clears the farthest point.
    pub fn new(
        kind: WrapKind,
        center: DVec3,
        axis: DVec3,
        e1_hint: DVec3,
        points: impl Iterator<Item = DVec3> + Clone,
        centroids: impl Iterator<Item = (DVec3, f64)>,
        margin: f64,
    ) -> Self {
        let e1 = (e1_hint - axis * axis.dot(e1_hint)).normalize();
        let e2 = match kind {
            WrapKind::Plane => e1.cross(axis),
            WrapKind::Cylinder | WrapKind::Sphere => axis.cross(e1),
        };
        let mut s = WrapSurface {
            kind,
            center,
            axis,
            e1,
            e2,
            reach: 0.0,
            v_range: (0.0, 0.0),
            u_range: (0.0, 0.0),
            plane_start: 0.0,
            u_length: 0.0,
            v_length: 0.0,
        };
        let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
        let mut far = 0.0f64;
        for p in points {
            let q = s.local(p);
            lo = lo.min(q);
            hi = hi.max(q);
            far = far.max(match kind {
                WrapKind::Cylinder => q.truncate().length(),
                WrapKind::Sphere => q.length(),
                WrapKind::Plane => 0.0,
            });
        }
        let size = (hi - lo).max_element();
        // Clear the farthest point by `margin` of its distance, and by a sliver of the mesh size so
        // that a mesh lying on the guide line still gets rays of positive length.
        let clearance = margin * far + 1e-3 * size;
        let (mut w, mut mean) = (0.0, 0.0);
        for (c, a) in centroids {
            let q = s.local(c);
            w += a;
            mean += a * match kind {
                WrapKind::Cylinder => q.truncate().length(),
                WrapKind::Sphere => q.length(),
                WrapKind::Plane => 0.0,
            };
        }
        let mean = if w > 0.0 { mean / w } else { far };
        match kind {
            WrapKind::Cylinder => {
                s.reach = far + clearance;
                s.v_range = (lo.z, hi.z);
                s.u_length = TAU * mean;
                s.v_length = hi.z - lo.z;
            }
            WrapKind::Sphere => {
                s.reach = far + clearance;
                s.u_length = TAU * mean;
                s.v_length = PI * mean;
            }
            WrapKind::Plane => {
                let clearance = margin * (hi.z - lo.z) + 1e-3 * size;
                s.u_range = (lo.x, hi.x);
                s.v_range = (lo.y, hi.y);
                s.plane_start = lo.z - clearance;
                s.reach = hi.z - lo.z + 2.0 * clearance;
                s.u_length = hi.x - lo.x;
                s.v_length = hi.y - lo.y;
            }
        }
        s
    }

    /// Coordinates of `p` in the frame `(e1, e2, axis)` centred at `center`.
    pub fn local(&self, p: DVec3) -> DVec3 {
        let d = p - self.center;
        DVec3::new(d.dot(self.e1), d.dot(self.e2), d.dot(self.axis))
    }

    /// Whether U wraps around (cylinder, sphere).
    pub fn periodic(&self) -> bool {
        self.kind != WrapKind::Plane
    }

    /// The cell counts `(u, v)` that make cells about square on the mesh and give about
    /// `target` cells in all (before cells without a surface under them are left out).
    pub fn grid_for_cells(&self, target: f64) -> (u32, u32) {
        let ratio = if self.u_length > 0.0 && self.v_length > 0.0 { self.u_length / self.v_length } else { 1.0 };
        let u = (target * ratio).sqrt();
        let v = target / u.max(1.0);
        let min_u = if self.periodic() { 3.0 } else { 1.0 };
        (u.round().clamp(min_u, u32::MAX as f64) as u32, v.round().clamp(1.0, u32::MAX as f64) as u32)
    }
}

impl Grid<'_> {
    /// Number of node columns (`u` when periodic, `u + 1` otherwise).
    pub fn cols(&self) -> usize {
        self.u as usize + usize::from(!self.surface.periodic())
    }

    /// Number of node rows (`v + 1`).
    pub fn rows(&self) -> usize {
        self.v as usize + 1
    }

    /// Index of node `(i, j)`; `i` may be `cols` on a periodic grid (wraps to 0).
    pub fn node(&self, i: usize, j: usize) -> usize {
        let cols = self.cols();
        j * cols + if i == cols { 0 } else { i }
    }

    /// Position of row `j` in `[lo, hi]` with the ends inset by [`END_INSET`].
    fn along(&self, j: usize, (lo, hi): (f64, f64), steps: u32) -> f64 {
        let inset = (hi - lo) * END_INSET;
        lo + inset + (hi - lo - 2.0 * inset) * j as f64 / steps as f64
    }

    /// Angle step around the axis (cylinder, sphere).
    fn d_theta(&self) -> f64 {
        TAU / self.u as f64
    }

    /// Elevation of row `j` on the sphere: from just above the low pole to just below the high one.
    fn elevation(&self, j: usize) -> f64 {
        -PI / 2.0 + (j as f64 + 0.5) * PI / self.rows() as f64
    }

    /// The ray of node `(i, j)`: from the wrapping surface toward the guide line.
    pub fn ray(&self, i: usize, j: usize) -> NodeRay {
        let s = self.surface;
        let (origin, dir, t_max) = match s.kind {
            WrapKind::Cylinder => {
                let theta = self.d_theta() * i as f64;
                let out = s.e1 * theta.cos() + s.e2 * theta.sin();
                let h = self.along(j, s.v_range, self.v);
                (s.center + s.axis * h + out * s.reach, -out, s.reach)
            }
            WrapKind::Sphere => {
                let theta = self.d_theta() * i as f64;
                let beta = self.elevation(j);
                let out = (s.e1 * theta.cos() + s.e2 * theta.sin()) * beta.cos() + s.axis * beta.sin();
                (s.center + out * s.reach, -out, s.reach)
            }
            WrapKind::Plane => {
                let x = self.along(i, s.u_range, self.u);
                let y = self.along(j, s.v_range, self.v);
                (s.center + s.e1 * x + s.e2 * y + s.axis * s.plane_start, s.axis, s.reach)
            }
        };
        NodeRay { origin: origin.as_vec3(), dir: dir.as_vec3(), t_max: t_max as f32 }
    }

    /// Nominal length of the U edge from node `(i, j)` to `(i+1, j)` whose hits are `a` and `b`:
    /// the grid step on a copy of the wrapping surface through the farther of the two hits.
    pub fn nominal_u(&self, j: usize, a: Vec3, b: Vec3) -> f32 {
        let s = self.surface;
        let n = match s.kind {
            WrapKind::Cylinder => {
                let r = s.local(a.as_dvec3()).truncate().length().max(s.local(b.as_dvec3()).truncate().length());
                self.d_theta() * r
            }
            WrapKind::Sphere => {
                let r = s.local(a.as_dvec3()).length().max(s.local(b.as_dvec3()).length());
                self.d_theta() * self.elevation(j).cos() * r
            }
            WrapKind::Plane => self.step(s.u_range, self.u),
        };
        n as f32
    }

    /// Nominal length of the V edge from node `(i, j)` to `(i, j+1)` whose hits are `a` and `b`.
    pub fn nominal_v(&self, _j: usize, a: Vec3, b: Vec3) -> f32 {
        let s = self.surface;
        let n = match s.kind {
            WrapKind::Cylinder => self.step(s.v_range, self.v),
            WrapKind::Sphere => {
                let r = s.local(a.as_dvec3()).length().max(s.local(b.as_dvec3()).length());
                PI / self.rows() as f64 * r
            }
            WrapKind::Plane => self.step(s.v_range, self.v),
        };
        n as f32
    }

    fn step(&self, (lo, hi): (f64, f64), steps: u32) -> f64 {
        (hi - lo) * (1.0 - 2.0 * END_INSET) / steps as f64
    }
}
