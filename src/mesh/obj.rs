//! Wavefront OBJ in and out: `v` positions and `f` faces (triangles, quads, larger polygons
//! fan-split into triangles). Texture and normal indices (`f 1/2/3`) are accepted and ignored, as
//! are other statements (`vn`, `vt`, `o`, `g`, `s`, `usemtl`, `mtllib`). Errors name the line.

use super::{Mesh, QuadMesh};
use crate::error::{Error, Result};
use glam::Vec3;
use std::io::Write;

/// The geometry of an OBJ file, faces split by arity.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ObjData {
    /// Every `v` line, in order.
    pub points: Vec<Vec3>,
    /// Triangles, and polygons of five or more corners fan-split into triangles.
    pub triangles: Vec<[u32; 3]>,
    /// Four-corner faces as written.
    pub quads: Vec<[u32; 4]>,
    /// Faces dropped because one of their points had a NaN or infinite coordinate.
    pub nonfinite_dropped: usize,
}

impl ObjData {
    /// A triangle mesh of everything: quads split along their 0–2 diagonal.
    pub fn into_mesh(self) -> Mesh {
        let mut faces = self.triangles;
        faces.reserve(self.quads.len() * 2);
        for q in &self.quads {
            faces.push([q[0], q[1], q[2]]);
            faces.push([q[0], q[2], q[3]]);
        }
        Mesh::new(self.points, faces)
    }

    /// The quads only (triangles are not part of a quad wireframe).
    pub fn into_quad_mesh(self) -> QuadMesh {
        QuadMesh { points: self.points, quads: self.quads }
    }
}

/// Parses OBJ text; an index out of range, a malformed number or a face of fewer than three
/// corners is an error naming the line.
pub fn parse_obj(bytes: &[u8]) -> Result<ObjData> {
    let text = std::str::from_utf8(bytes).map_err(|e| {
        let line = 1 + bytes[..e.valid_up_to()].iter().filter(|&&b| b == b'\n').count();
        Error::input(format!("line {line}: invalid UTF-8: not an OBJ file"))
    })?;
    let mut data = ObjData::default();
    let mut corners: Vec<u32> = Vec::with_capacity(8);
    for (index, raw) in text.lines().enumerate() {
        let line_no = index + 1;
        let line = raw.split('#').next().unwrap_or("");
        let mut words = line.split_ascii_whitespace();
        match words.next() {
            Some("v") => {
                let mut c = [0f32; 3];
                for x in &mut c {
                    let w = words
                        .next()
                        .ok_or_else(|| Error::input(format!("line {line_no}: \"v\" needs three coordinates")))?;
                    *x = w.parse().map_err(|_| Error::input(format!("line {line_no}: bad coordinate {w:?}")))?;
                }
                data.points.push(Vec3::from_array(c));
            }
            Some("f") => {
                corners.clear();
                for w in words {
                    let index_text = w.split('/').next().unwrap_or("");
                    let i: i64 = index_text
                        .parse()
                        .map_err(|_| Error::input(format!("line {line_no}: bad vertex index {w:?}")))?;
                    let n = data.points.len() as i64;
                    let resolved = if i > 0 { i - 1 } else { n + i };
                    if i == 0 || resolved < 0 || resolved >= n {
                        return Err(Error::input(format!(
                            "line {line_no}: vertex index {i} out of range (1..={n} defined so far)"
                        )));
                    }
                    corners.push(resolved as u32);
                }
                if corners.len() < 3 {
                    return Err(Error::input(format!("line {line_no}: a face needs at least 3 corners")));
                }
                if corners.iter().any(|&v| !data.points[v as usize].is_finite()) {
                    data.nonfinite_dropped += 1;
                    continue;
                }
                match corners.len() {
                    3 => data.triangles.push([corners[0], corners[1], corners[2]]),
                    4 => data.quads.push([corners[0], corners[1], corners[2], corners[3]]),
                    _ => {
                        for k in 1..corners.len() - 1 {
                            data.triangles.push([corners[0], corners[k], corners[k + 1]]);
                        }
                    }
                }
            }
            _ => {}
        }
    }
    Ok(data)
}

/// Formats a coordinate with up to 6 decimals and no exponent, trimming trailing zeros.
fn coord(x: f32) -> String {
    let s = format!("{x:.6}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".to_string()
    } else {
        s.to_string()
    }
}

/// Writes `v` lines for `points` and one `f` line per face (1-based ids), each face any arity.
pub fn write_obj<W: Write, const N: usize>(out: &mut W, points: &[Vec3], faces: &[[u32; N]]) -> std::io::Result<()> {
    writeln!(out, "# written by edgelit: {} vertices, {} faces", points.len(), faces.len())?;
    for p in points {
        writeln!(out, "v {} {} {}", coord(p.x), coord(p.y), coord(p.z))?;
    }
    for f in faces {
        out.write_all(b"f")?;
        for v in f {
            write!(out, " {}", v + 1)?;
        }
        out.write_all(b"\n")?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn triangles_quads_polygons_and_negative_indices() {
        let text =
            "# test\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0.5 2 0\nf 1 2 3\nf 1/1 2/2 3/3 4/4\nf -5 -4 -3 -2 -1\n";
        let d = parse_obj(text.as_bytes()).unwrap();
        assert_eq!(d.points.len(), 5);
        assert_eq!(d.triangles, vec![[0, 1, 2], [0, 1, 2], [0, 2, 3], [0, 3, 4]]);
        assert_eq!(d.quads, vec![[0, 1, 2, 3]]);
    }

    #[test]
    fn out_of_range_index_names_the_line() {
        let err = parse_obj(b"v 0 0 0\nv 1 0 0\n\nf 1 2 7\n").unwrap_err();
        assert_eq!(err.message, "line 4: vertex index 7 out of range (1..=2 defined so far)");
    }

    #[test]
    fn quad_round_trip() {
        let points = vec![Vec3::ZERO, Vec3::X, Vec3::new(1.0, 1.0, 0.0), Vec3::new(0.0, 1.0, -0.25)];
        let mut out = Vec::new();
        write_obj(&mut out, &points, &[[0u32, 1, 2, 3]]).unwrap();
        let d = parse_obj(&out).unwrap();
        assert_eq!(d.points, points);
        assert_eq!(d.quads, vec![[0, 1, 2, 3]]);
    }
}
