//! The view: from which direction the object is seen on the plate, and which way is up.
//!
//! Named views are relative to the **subject** ([`crate::mesh::frame`]): its own up (a bust's flat
//! base, its mirror plane, its long axis) and its front (the side that carries the face), found
//! from the geometry, so a scan turned any way in its file gives the same plate. The numeric
//! `AZ,EL` form is a **file-axis** view: up is the world axis (±X, ±Y or ±Z) nearest to the
//! subject's up, and `front` follows the two usual file conventions: a Y-up file (most scanners,
//! Stanford, OBJ) faces +Z, a Z-up file (CAD, Blender) faces −Y, an X-up file faces +Z. `--axis`
//! replaces up in both forms (the front is then the subject's, made perpendicular to it).
//!
//! Both are a [`ModelFrame`] (`up`, `front`, `right = up × front`) and a view is azimuth,
//! elevation and roll in degrees ([`ViewAngles`]): the viewer stands in the direction
//! `cos el (cos az · front + sin az · right) + sin el · up` from the object's centre, up stays
//! vertical on the plate (its projection points up), and roll turns the picture counter-clockwise
//! on the plate. Named views ([`NAMED_VIEWS`]): front (0, 0), three-quarter-right (35, 0), right
//! (90, 0), back (180, 0), left (−90, 0), three-quarter-left (−35, 0), top (0, 90), bottom
//! (0, −90); `right` is the viewer's right as they face the front. `auto` is the subject's front;
//! for a scan without one (flat, a line) it falls back to the file-axis search of [`auto_view`]
//! for the direction that shows most surface.

use crate::error::{Error, Result};
use crate::mesh::frame::SubjectFrame;
use crate::mesh::quad::axis::{auto_axis, canonical_sign, principal_frame};
use crate::mesh::{Mesh, QuadMesh};
use glam::DVec3;

/// How the view direction is chosen (`--view`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ViewChoice {
    /// The subject's front (without one, the direction that shows most surface, [`auto_view`]).
    Auto,
    /// A named view: azimuth and elevation in degrees relative to the subject's frame.
    Subject {
        /// Degrees around the subject's up from its front, towards the viewer's right.
        az: f64,
        /// Degrees above the subject's horizontal plane.
        el: f64,
    },
    /// The numeric `AZ,EL` form: azimuth and elevation in degrees in the file-axis frame.
    Angles {
        /// Degrees around the guide axis from the front, towards the right.
        az: f64,
        /// Degrees above the horizontal plane.
        el: f64,
    },
}

/// `--view` names and their (azimuth, elevation) in degrees.
pub const NAMED_VIEWS: [(&str, f64, f64); 8] = [
    ("front", 0.0, 0.0),
    ("three-quarter-left", -35.0, 0.0),
    ("three-quarter-right", 35.0, 0.0),
    ("right", 90.0, 0.0),
    ("back", 180.0, 0.0),
    ("left", -90.0, 0.0),
    ("top", 0.0, 90.0),
    ("bottom", 0.0, -90.0),
];

/// Parses `--view`: `auto`, a name of [`NAMED_VIEWS`] (relative to the subject), or `AZ,EL` in
/// degrees (EL within ±90; file axes).
pub fn parse_view(text: &str) -> Result<ViewChoice> {
    let t = text.trim().to_ascii_lowercase();
    if t == "auto" {
        return Ok(ViewChoice::Auto);
    }
    if let Some(&(_, az, el)) = NAMED_VIEWS.iter().find(|(name, _, _)| *name == t) {
        return Ok(ViewChoice::Subject { az, el });
    }
    let names: Vec<&str> = NAMED_VIEWS.iter().map(|v| v.0).collect();
    let bad = || {
        Error::input(format!(
            "--view {text:?}: unknown view; expected auto, {}, or AZ,EL in degrees on the file's axes (e.g. 30,10)",
            names.join(", ")
        ))
    };
    let (a, e) = t.split_once(',').ok_or_else(bad)?;
    let az: f64 = a.trim().parse().map_err(|_| bad())?;
    let el: f64 = e.trim().parse().map_err(|_| bad())?;
    if !az.is_finite() || !el.is_finite() {
        return Err(bad());
    }
    if !(-90.0..=90.0).contains(&el) {
        return Err(Error::input(format!("--view {text:?}: elevation must be within -90..90 degrees, got {el}")));
    }
    Ok(ViewChoice::Angles { az, el })
}

/// The object's own axes, in model mm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModelFrame {
    /// Centre of the bounding sphere used for the camera (the bounding-box centre).
    pub center: DVec3,
    /// Radius of the sphere around `center` that holds every vertex (mm).
    pub radius: f64,
    /// Unit guide axis: vertical on the plate.
    pub up: DVec3,
    /// Unit horizontal direction of the front viewer (perpendicular to `up`).
    pub front: DVec3,
    /// `up × front`: the front viewer's right.
    pub right: DVec3,
}

impl ModelFrame {
    /// The frame of `mesh` with guide axis `up` (normalised; `None`: the principal axis as the quad
    /// stage picks it with `tie_fraction`, signed upright). Errors for a mesh without area.
    pub fn of_mesh(mesh: &Mesh, up: Option<DVec3>, tie_fraction: f64) -> Result<ModelFrame> {
        let frame = principal_frame(mesh)
            .ok_or_else(|| Error::input("view: the mesh has no area (no triangles, or all degenerate)"))?;
        let up = match up {
            Some(u) if u.is_finite() && u.length() > 1e-12 => u.normalize(),
            Some(u) => return Err(Error::input(format!("view: the up axis must be a non-zero vector, got {u}"))),
            None => canonical_sign(auto_axis(&frame, tie_fraction).0),
        };
        let (lo, hi) = frame.bounds;
        let center = (lo + hi) / 2.0;
        let radius = mesh
            .faces
            .iter()
            .flatten()
            .map(|&v| mesh.points[v as usize].as_dvec3().distance(center))
            .fold(0.0, f64::max);
        Ok(Self::with_up(center, radius, up))
    }

    /// The frame of the subject `subject` around the centre and radius of `base` (from
    /// [`ModelFrame::of_mesh`]): its up, or `up` when given, and its front made perpendicular to
    /// that up (the file convention when they are parallel).
    pub fn of_subject(base: &ModelFrame, subject: &SubjectFrame, up: Option<DVec3>) -> ModelFrame {
        let up = up.map(DVec3::normalize).unwrap_or(subject.up);
        let front = subject.front - up * up.dot(subject.front);
        if front.length() < 1e-6 {
            return Self::with_up(base.center, base.radius, up);
        }
        let front = front.normalize();
        ModelFrame { center: base.center, radius: base.radius, up, front, right: up.cross(front) }
    }

    /// The file-axis frame of `base` for the numeric `AZ,EL` view: up is `up` when given, else
    /// the signed world axis nearest to the subject's up; front by the file conventions.
    pub fn file_axes(base: &ModelFrame, subject: &SubjectFrame, up: Option<DVec3>) -> ModelFrame {
        let up = up.map(DVec3::normalize).unwrap_or_else(|| nearest_world_axis(subject.up));
        Self::with_up(base.center, base.radius, up)
    }

    /// The frame with this centre, radius and unit `up`; `front` from the file conventions of the
    /// module docs.
    pub fn with_up(center: DVec3, radius: f64, up: DVec3) -> ModelFrame {
        let a = up.abs();
        let hint = if a.z > a.x && a.z > a.y { DVec3::NEG_Y } else { DVec3::Z };
        let mut front = hint - up * up.dot(hint);
        if front.length() < 1e-6 {
            front = DVec3::X - up * up.dot(DVec3::X);
        }
        let front = front.normalize();
        ModelFrame { center, radius, up, front, right: up.cross(front) }
    }
}

/// The signed world axis (±X, ±Y, ±Z) nearest to unit `v` (first of x, y, z on a tie).
pub fn nearest_world_axis(v: DVec3) -> DVec3 {
    let a = v.abs();
    let k = if a.x >= a.y && a.x >= a.z {
        0
    } else if a.y >= a.z {
        1
    } else {
        2
    };
    let mut axis = DVec3::ZERO;
    axis[k] = v[k].signum();
    axis
}

/// A view in degrees (the JSON `view` is `[az, el, roll]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ViewAngles {
    /// Azimuth around the guide axis, from the front towards the right.
    pub az: f64,
    /// Elevation above the horizontal plane (−90..90).
    pub el: f64,
    /// Counter-clockwise turn of the picture on the plate.
    pub roll: f64,
}

/// An orthonormal camera: `eye` points from the object to the viewer, `right` and `up` span the
/// picture (plate x to the right, plate y down is `-up`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// Centre of the object (the point the camera looks at).
    pub center: DVec3,
    /// Radius of the object's bounding sphere around `center` (mm).
    pub radius: f64,
    /// Unit direction towards the viewer.
    pub eye: DVec3,
    /// Unit direction of plate +x.
    pub right: DVec3,
    /// Unit direction of plate up (−y on the plate).
    pub up: DVec3,
}

impl Camera {
    /// The camera of `view` in `frame` (see the module docs).
    pub fn new(frame: &ModelFrame, view: ViewAngles) -> Camera {
        let (az, el, roll) = (view.az.to_radians(), view.el.to_radians(), view.roll.to_radians());
        let horizontal = frame.front * az.cos() + frame.right * az.sin();
        let eye = horizontal * el.cos() + frame.up * el.sin();
        // d(eye)/d(el): the guide axis as seen by this viewer, continuous through the poles.
        let up0 = frame.up * el.cos() - horizontal * el.sin();
        let right0 = up0.cross(eye);
        let (s, c) = roll.sin_cos();
        let right = right0 * c - up0 * s;
        let up = right0 * s + up0 * c;
        Camera { center: frame.center, radius: frame.radius, eye, right, up }
    }
}

/// Options of [`auto_view`].
#[derive(Debug, Clone, PartialEq)]
pub struct AutoViewOptions {
    /// Azimuth step of the search (degrees).
    pub az_step_deg: f64,
    /// Elevations tried (degrees).
    pub elevations_deg: Vec<f64>,
    /// Views whose score is within this fraction of the best tie (a closed surface shows as much
    /// from the back as from the front); the tie goes to the one nearest the front view.
    pub tie_fraction: f64,
}

impl Default for AutoViewOptions {
    fn default() -> Self {
        Self { az_step_deg: 5.0, elevations_deg: vec![-20.0, -10.0, 0.0, 10.0, 20.0], tie_fraction: 0.03 }
    }
}

/// Projected area (model mm²) of the quads that face a viewer in direction `eye`: `Σ max(0, a·eye)`
/// over the quads' vector areas `a` (half the cross product of the diagonals, oriented by the
/// winding, counter-clockwise seen from outside).
pub fn front_facing_area(quads: &QuadMesh, eye: DVec3) -> f64 {
    quads
        .quads
        .iter()
        .map(|q| {
            let p = q.map(|v| quads.points[v as usize].as_dvec3());
            let a = 0.5 * (p[2] - p[0]).cross(p[3] - p[1]);
            a.dot(eye).max(0.0)
        })
        .sum()
}

/// The automatic view: the azimuth and elevation (roll 0) with the largest
/// [`front_facing_area`] of the quads, keeping the guide axis vertical and upright. Among views
/// within `tie_fraction` of the best, the one nearest the front view wins, then the higher one
/// (a lamp is usually looked at from slightly above), so the result is deterministic.
pub fn auto_view(quads: &QuadMesh, frame: &ModelFrame, options: &AutoViewOptions) -> ViewAngles {
    let steps = (360.0 / options.az_step_deg.max(0.1)).round().max(1.0) as usize;
    let mut candidates = Vec::with_capacity(steps * options.elevations_deg.len().max(1));
    let elevations = if options.elevations_deg.is_empty() { vec![0.0] } else { options.elevations_deg.clone() };
    for &el in &elevations {
        for k in 0..steps {
            let mut az = k as f64 * 360.0 / steps as f64;
            if az > 180.0 {
                az -= 360.0;
            }
            let view = ViewAngles { az, el, roll: 0.0 };
            let score = front_facing_area(quads, Camera::new(frame, view).eye);
            candidates.push((view, score));
        }
    }
    let best = candidates.iter().map(|c| c.1).fold(0.0, f64::max);
    let front_eye = frame.front;
    candidates
        .into_iter()
        .filter(|c| c.1 >= best * (1.0 - options.tie_fraction))
        .max_by(|a, b| {
            // Rounded so that views symmetric about the horizon compare equal on the first key.
            let key = |v: &ViewAngles| (Camera::new(frame, *v).eye.dot(front_eye) * 1e9).round();
            key(&a.0).total_cmp(&key(&b.0)).then(a.0.el.total_cmp(&b.0.el))
        })
        .map(|c| c.0)
        .unwrap_or(ViewAngles { az: 0.0, el: 0.0, roll: 0.0 })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: DVec3, b: DVec3) -> bool {
        a.distance(b) < 1e-9
    }

    #[test]
    fn named_views_of_a_y_up_frame_follow_the_opengl_convention() {
        let f = ModelFrame::with_up(DVec3::ZERO, 1.0, DVec3::Y);
        assert!(close(f.front, DVec3::Z) && close(f.right, DVec3::X));
        let at = |name: &str| {
            let ViewChoice::Subject { az, el } = parse_view(name).unwrap() else { panic!() };
            Camera::new(&f, ViewAngles { az, el, roll: 0.0 })
        };
        let front = at("front");
        assert!(close(front.eye, DVec3::Z) && close(front.right, DVec3::X) && close(front.up, DVec3::Y));
        let right = at("right");
        assert!(close(right.eye, DVec3::X) && close(right.right, DVec3::NEG_Z) && close(right.up, DVec3::Y));
        let back = at("back");
        assert!(close(back.eye, DVec3::NEG_Z) && close(back.right, DVec3::NEG_X));
        assert!(close(at("left").eye, DVec3::NEG_X));
        let top = at("top");
        // Seen from above, the front of the object is at the bottom of the picture.
        assert!(close(top.eye, DVec3::Y) && close(top.up, DVec3::NEG_Z) && close(top.right, DVec3::X));
        assert!(close(at("bottom").eye, DVec3::NEG_Y));
    }

    #[test]
    fn z_up_files_face_minus_y_and_roll_turns_counter_clockwise() {
        let f = ModelFrame::with_up(DVec3::ZERO, 1.0, DVec3::Z);
        assert!(close(f.front, DVec3::NEG_Y) && close(f.right, DVec3::X));
        let c = Camera::new(&f, ViewAngles { az: 0.0, el: 0.0, roll: 90.0 });
        // The top of the object (model +z) now points to the left of the plate.
        assert!(close(c.right, DVec3::NEG_Z) && close(c.up, DVec3::X));
        for view in [ViewAngles { az: 37.0, el: 21.0, roll: 13.0 }, ViewAngles { az: -120.0, el: -80.0, roll: 0.0 }] {
            let c = Camera::new(&f, view);
            assert!((c.eye.length() - 1.0).abs() < 1e-12 && c.eye.dot(c.up).abs() < 1e-12);
            assert!(close(c.right.cross(c.up), c.eye), "right-handed: right × up = eye");
        }
    }

    #[test]
    fn view_syntax_and_errors() {
        assert_eq!(parse_view("auto").unwrap(), ViewChoice::Auto);
        assert_eq!(parse_view(" Left ").unwrap(), ViewChoice::Subject { az: -90.0, el: 0.0 });
        assert_eq!(parse_view("three-quarter-right").unwrap(), ViewChoice::Subject { az: 35.0, el: 0.0 });
        assert_eq!(parse_view("30,-10").unwrap(), ViewChoice::Angles { az: 30.0, el: -10.0 });
        assert!(parse_view("sideways").unwrap_err().message.contains("unknown view"));
        assert!(parse_view("10,95").unwrap_err().message.contains("elevation"));
        assert!(parse_view("a,b").is_err());
    }

    /// A box of quads, wound outward, 8 × 2 × 4 (x, y, z): the auto view looks at its largest
    /// faces, from the front rather than the back (a tie), and from above rather than below.
    #[test]
    fn auto_view_faces_the_largest_side() {
        let (sx, sy, sz) = (4.0f32, 1.0f32, 2.0f32);
        let mut points = Vec::new();
        for i in 0..8 {
            let (x, y, z) = (i & 1, (i >> 1) & 1, (i >> 2) & 1);
            points.push(glam::Vec3::new(
                if x == 1 { sx } else { -sx },
                if y == 1 { sy } else { -sy },
                if z == 1 { sz } else { -sz },
            ));
        }
        // Faces of the cube with corners 0..8 (bit 0 = x, bit 1 = y, bit 2 = z), wound outward.
        let quads = vec![[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]];
        let q = QuadMesh { points, quads };
        // Up y: seen from (az, el) the box shows cos el (16 |cos az| + 8 |sin az|) + 32 |sin el|
        // (faces ±z: x by y = 16, ±x: y by z = 8, ±y: x by z = 32): at most
        // cos 20° · √(16² + 8²) + 32 sin 20° = 27.75 (az ±26.6°). Within 3% of that, the views
        // nearest the front are az ±10° at el 20°.
        let f = ModelFrame::with_up(DVec3::ZERO, 5.0, DVec3::Y);
        let v = auto_view(&q, &f, &AutoViewOptions::default());
        let (c20, s20) = (20f64.to_radians().cos(), 20f64.to_radians().sin());
        let best = c20 * (16.0f64 * 16.0 + 64.0).sqrt() + 32.0 * s20;
        let score = |az: f64| c20 * (16.0 * az.to_radians().cos() + 8.0 * az.to_radians().sin().abs()) + 32.0 * s20;
        assert!(score(0.0) < 0.97 * best && score(10.0) >= 0.97 * best);
        assert_eq!((v.az.abs(), v.el), (10.0, 20.0), "{v:?}");
        assert!((front_facing_area(&q, Camera::new(&f, v).eye) - score(v.az)).abs() < 1e-9);
        // Up z: the ±y faces (32) face the front viewer (−y); from 20° above they add the top (16):
        // 32 cos 20° + 16 sin 20° = 35.5.
        let f = ModelFrame::with_up(DVec3::ZERO, 5.0, DVec3::Z);
        let v = auto_view(&q, &f, &AutoViewOptions::default());
        assert_eq!((v.az, v.el), (0.0, 20.0), "{v:?}");
        let expected = 32.0 * 20f64.to_radians().cos() + 16.0 * 20f64.to_radians().sin();
        assert!((front_facing_area(&q, Camera::new(&f, v).eye) - expected).abs() < 1e-9);
    }
}
