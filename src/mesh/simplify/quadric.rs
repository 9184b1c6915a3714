//! Garland–Heckbert error quadrics: the sum of squared distances to a set of weighted planes.

use glam::DVec3;

/// A symmetric 4×4 quadric `Q(p) = pᵀAp + 2bᵀp + c`, stored as its ten distinct entries
/// `[xx, xy, xz, yy, yz, zz, xw, yw, zw, ww]` (f64; positions relative to the engine's origin, mm).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Quadric(pub [f64; 10]);

impl Quadric {
    /// The quadric of the plane `n·p + d = 0` (`n` unit length) times `weight`: the weighted
    /// squared distance to that plane.
    pub fn from_plane(n: DVec3, d: f64, weight: f64) -> Self {
        let wn = n * weight;
        let wd = weight * d;
        Quadric([
            wn.x * n.x,
            wn.x * n.y,
            wn.x * n.z,
            wn.y * n.y,
            wn.y * n.z,
            wn.z * n.z,
            wn.x * d,
            wn.y * d,
            wn.z * d,
            wd * d,
        ])
    }

    /// Adds `other` to this quadric.
    #[inline]
    pub fn add(&mut self, other: &Quadric) {
        for (a, b) in self.0.iter_mut().zip(other.0.iter()) {
            *a += b;
        }
    }

    /// The sum of two quadrics.
    #[inline]
    pub fn sum(&self, other: &Quadric) -> Quadric {
        let mut q = *self;
        q.add(other);
        q
    }

    /// `A·v` for the 3×3 part.
    #[inline]
    fn mul3(&self, v: DVec3) -> DVec3 {
        let q = &self.0;
        DVec3::new(
            q[0] * v.x + q[1] * v.y + q[2] * v.z,
            q[1] * v.x + q[3] * v.y + q[4] * v.z,
            q[2] * v.x + q[4] * v.y + q[5] * v.z,
        )
    }

    /// The linear part `b`.
    #[inline]
    fn linear(&self) -> DVec3 {
        DVec3::new(self.0[6], self.0[7], self.0[8])
    }

    /// The error at `p` (mm² × plane weight); never negative.
    #[inline]
    pub fn eval(&self, p: DVec3) -> f64 {
        (p.dot(self.mul3(p)) + 2.0 * self.linear().dot(p) + self.0[9]).max(0.0)
    }

    /// The point minimising the error, when the 3×3 part is well conditioned; `None` when it is
    /// (nearly) singular, e.g. for a flat or cylindrical neighbourhood.
    pub fn optimum(&self) -> Option<DVec3> {
        let q = &self.0;
        let (a, b, c, d, e, f) = (q[0], q[1], q[2], q[3], q[4], q[5]);
        // Cofactors of the symmetric matrix [[a b c] [b d e] [c e f]].
        let c00 = d * f - e * e;
        let c01 = c * e - b * f;
        let c02 = b * e - c * d;
        let det = a * c00 + b * c01 + c * c02;
        let scale = (a + d + f) / 3.0;
        if det.is_nan() || det.abs() <= 1e-9 * scale * scale * scale || scale <= 0.0 {
            return None;
        }
        let c11 = a * f - c * c;
        let c12 = b * c - a * e;
        let c22 = a * d - b * b;
        let r = -self.linear();
        let p = DVec3::new(
            c00 * r.x + c01 * r.y + c02 * r.z,
            c01 * r.x + c11 * r.y + c12 * r.z,
            c02 * r.x + c12 * r.y + c22 * r.z,
        ) / det;
        p.is_finite().then_some(p)
    }

    /// The point of segment `p0`–`p1` with the smallest error (the midpoint when the error is
    /// constant along the segment).
    pub fn best_on_segment(&self, p0: DVec3, p1: DVec3) -> DVec3 {
        let dir = p1 - p0;
        // Q(p0 + t·dir) = A t² + B t + C.
        let a = dir.dot(self.mul3(dir));
        let b = 2.0 * (dir.dot(self.mul3(p0)) + self.linear().dot(dir));
        let scale = self.0[0] + self.0[3] + self.0[5];
        let t = if a > 1e-12 * scale * dir.length_squared() { (-b / (2.0 * a)).clamp(0.0, 1.0) } else { 0.5 };
        p0 + dir * t
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plane_quadric_is_squared_distance() {
        let n = DVec3::new(1.0, 2.0, 2.0) / 3.0;
        let q = Quadric::from_plane(n, -4.0, 2.0);
        let p = DVec3::new(3.0, -1.0, 5.0);
        let dist = n.dot(p) - 4.0;
        assert!((q.eval(p) - 2.0 * dist * dist).abs() < 1e-9);
    }

    #[test]
    fn three_planes_meet_at_the_optimum() {
        let mut q = Quadric::from_plane(DVec3::X, -1.0, 1.0);
        q.add(&Quadric::from_plane(DVec3::Y, -2.0, 1.0));
        q.add(&Quadric::from_plane(DVec3::Z, 3.0, 1.0));
        let p = q.optimum().expect("corner is well defined");
        assert!((p - DVec3::new(1.0, 2.0, -3.0)).length() < 1e-9);
        assert!(q.eval(p) < 1e-12);
    }

    #[test]
    fn flat_quadric_has_no_optimum_and_segment_falls_back_to_the_midpoint() {
        let q = Quadric::from_plane(DVec3::Z, 0.0, 1.0);
        assert!(q.optimum().is_none());
        let m = q.best_on_segment(DVec3::ZERO, DVec3::new(2.0, 0.0, 0.0));
        assert!((m - DVec3::new(1.0, 0.0, 0.0)).length() < 1e-12);
    }

    #[test]
    fn segment_minimum_is_clamped_to_the_segment() {
        // Distance to the plane x = 5: along x from 0 to 2 the best point is the end at 2.
        let q = Quadric::from_plane(DVec3::X, -5.0, 1.0);
        let p = q.best_on_segment(DVec3::ZERO, DVec3::new(2.0, 0.0, 0.0));
        assert!((p.x - 2.0).abs() < 1e-12);
    }
}
