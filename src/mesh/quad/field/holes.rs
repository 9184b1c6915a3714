//! Holes of the extraction, filled (issue 23: the quads cover the whole surface, no holes beyond
//! the input's own).
//!
//! The face tracing leaves a loop out where it winds against the normals (a fold of the
//! lattice), runs longer than the extraction can split, or overlaps itself when laid flat; the
//! faces around it then have a border that is no border of the input. Each such border loop of
//! the traced polygons is found here (a side used by one face whose reverse no face uses) and
//! filled: with one polygon when it has at most [`MAX_FACE`] sides, by short inner diagonals
//! when it has more, and otherwise with a fan of quads about a new vertex at its centre (put on
//! the input surface), a triangle closing an odd count. The polygons still go through the
//! midpoint split afterwards, so every filled piece becomes quads.
//!
//! A face with no neighbour at all (an island inside a hole) is left out first, so the hole
//! around it is filled in one piece. A loop most of whose corners lie within a lattice cell and
//! a half of the input's border is the rim of the input (its outer border or one of its holes):
//! it stays open, but a strip of quads is laid between it and the input's border where the
//! lattice stopped short of it (`strip`).

use super::extract::{is_regular, simple_loops, split_by_diagonals, MAX_FACE, RIM_REACH};
use super::snap::Surface;
use glam::DVec3;
use std::collections::{BTreeMap, HashMap};

/// Longest border loop that is filled (a longer one on a closed input is left open: no fan
/// spans it well).
pub const MAX_HOLE: usize = 96;

/// What [`fill`] did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Filled {
    /// Border loops that are no border of the input, filled.
    pub holes: usize,
    /// Of those, filled with a fan about a new centre vertex.
    pub fans: usize,
    /// Border loops left open as the input's rim.
    pub rims: usize,
    /// Border loops left open because they are longer than [`MAX_HOLE`].
    pub long: usize,
    /// Faces with no neighbour on any side, left out (the hole around them is filled).
    pub islands: usize,
    /// Polygons of the strips laid between the rim loops and the input's border.
    pub strip_faces: usize,
}

/// Fills the holes of the polygons `faces` (corners index `pos` and `nrm`; `s` the lattice
/// spacing) that are no holes of the input `surface`; new centre vertices are appended to `pos`
/// and `nrm`. Each filled polygon runs along the loop against the faces beside it, so every side
/// inside is used once each way.
pub fn fill(
    faces: &mut Vec<Vec<u32>>,
    pos: &mut Vec<DVec3>,
    nrm: &mut Vec<DVec3>,
    surface: &Surface,
    s: f64,
) -> Filled {
    let mut out = Filled::default();
    let count_sides = |faces: &[Vec<u32>]| {
        let mut uses: HashMap<(u32, u32), u32> = HashMap::with_capacity(faces.len() * 5);
        for f in faces {
            for k in 0..f.len() {
                *uses.entry((f[k], f[(k + 1) % f.len()])).or_insert(0) += 1;
            }
        }
        uses
    };
    // A face with no neighbour on any side (an island left inside a hole) goes: the hole around
    // it is filled instead.
    let mut uses = count_sides(faces);
    let before = faces.len();
    faces.retain(|f| (0..f.len()).any(|k| uses.contains_key(&(f[(k + 1) % f.len()], f[k]))));
    out.islands = before - faces.len();
    if out.islands > 0 {
        uses = count_sides(faces);
    }
    // The holes' sides, each running against a border side of a face: from → [to].
    let mut next: BTreeMap<u32, Vec<u32>> = BTreeMap::new();
    for (&(a, b), &k) in &uses {
        if k == 1 && !uses.contains_key(&(b, a)) {
            next.entry(b).or_default().push(a);
        }
    }
    if next.is_empty() {
        return out;
    }
    for list in next.values_mut() {
        list.sort_unstable();
    }
    let mut loops = Vec::new();
    let starts: Vec<u32> = next.keys().copied().collect();
    for start in starts {
        while let Some(first) = next.get_mut(&start).and_then(|l| l.pop()) {
            // Walk the holes' sides until the walk comes back to its start or runs out.
            let mut walk = vec![start];
            let mut at = first;
            while at != start {
                walk.push(at);
                match next.get_mut(&at).and_then(|l| l.pop()) {
                    Some(to) => at = to,
                    None => break,
                }
            }
            if at == start {
                loops.extend(simple_loops(walk));
            }
        }
    }
    for hole in loops {
        let k = hole.len();
        if k < 3 {
            continue;
        }
        if surface.is_open() {
            let near = hole.iter().filter(|&&v| surface.nearest_border(pos[v as usize], 1.5 * s).is_some()).count();
            if 2 * near >= k {
                out.rims += 1;
                let pieces = strip(&hole, pos, nrm, surface, s);
                out.strip_faces += pieces.len();
                faces.extend(pieces);
                continue;
            }
        }
        if k > MAX_HOLE {
            out.long += 1;
            continue;
        }
        out.holes += 1;
        if k <= MAX_FACE {
            faces.push(hole);
            continue;
        }
        let mut pieces = Vec::new();
        if split_by_diagonals(&hole, pos, nrm, s, &mut pieces) {
            faces.extend(pieces);
            continue;
        }
        out.fans += 1;
        faces.extend(fan(&hole, pos, nrm, surface, s));
    }
    out
}

/// How far a rim loop's corner is from the input's border, in lattice cells, for it to count as
/// on it (no strip outside it).
pub const ON_BORDER: f64 = 0.15;

/// The strip between a rim loop (the input's border within [`RIM_REACH`] lattice cells `s` of
/// most corners) and the input's border: each corner farther than [`ON_BORDER`] cells from the
/// border gets a new vertex at the border point nearest it when that lies outward of the loop
/// (within 60° of its sides' outward normal), and each side of the loop whose two ends both got
/// one a quad out to them, when that quad is convex, winds with the normals and keeps its
/// angles within 45°–135°. (No triangles where a run of such sides ends: each would leave a
/// singular vertex after the split; the snapping after the split moves the rest of the rim.)
fn strip(hole: &[u32], pos: &mut Vec<DVec3>, nrm: &mut Vec<DVec3>, surface: &Surface, s: f64) -> Vec<Vec<u32>> {
    let k = hole.len();
    let mut target: Vec<Option<DVec3>> = Vec::with_capacity(k);
    for i in 0..k {
        let v = hole[i];
        let p = pos[v as usize];
        let x = surface.nearest_border(p, RIM_REACH * s).filter(|x| {
            let d = *x - p;
            // The loop runs with the faces on its right: outward is to its left.
            let along = pos[hole[(i + 1) % k] as usize] - pos[hole[(i + k - 1) % k] as usize];
            let left = nrm[v as usize].cross(along).normalize_or_zero();
            d.length() > ON_BORDER * s && d.dot(left) >= 0.5 * d.length()
        });
        target.push(x);
    }
    let mut index: Vec<Option<u32>> = vec![None; k];
    let mut pieces = Vec::new();
    for i in 0..k {
        let j = (i + 1) % k;
        let (a, b) = (hole[i], hole[j]);
        let (Some(ta), Some(tb)) = (target[i], target[j]) else { continue };
        let corners = [pos[a as usize], pos[b as usize], tb, ta];
        let n = nrm[a as usize] + nrm[b as usize];
        let convex = (0..4).all(|m| {
            let (p, q, r) = (corners[(m + 3) % 4], corners[m], corners[(m + 1) % 4]);
            (q - p).cross(r - q).dot(n) > 0.0
        });
        if !(convex && is_regular(corners)) {
            continue;
        }
        let mut id = |m: usize, x: DVec3, pos: &mut Vec<DVec3>, nrm: &mut Vec<DVec3>| -> u32 {
            *index[m].get_or_insert_with(|| {
                pos.push(x);
                nrm.push(nrm[hole[m] as usize]);
                pos.len() as u32 - 1
            })
        };
        let (ib, ia) = (id(j, tb, pos, nrm), id(i, ta, pos, nrm));
        pieces.push(vec![a, b, ib, ia]);
    }
    pieces
}

/// Quads `v_i v_i+1 v_i+2 c` about a new vertex `c` at the loop's centre (on the input surface
/// when it lies within a lattice cell of it), a triangle for the last side of an odd loop.
fn fan(hole: &[u32], pos: &mut Vec<DVec3>, nrm: &mut Vec<DVec3>, surface: &Surface, s: f64) -> Vec<Vec<u32>> {
    let k = hole.len();
    let centre = hole.iter().map(|&v| pos[v as usize]).sum::<DVec3>() / k as f64;
    let normal = hole.iter().map(|&v| nrm[v as usize]).sum::<DVec3>().normalize_or_zero();
    let c = pos.len() as u32;
    pos.push(surface.nearest(centre, normal, s).unwrap_or(centre));
    nrm.push(normal);
    let mut pieces = Vec::with_capacity(k / 2 + 1);
    let mut i = 0;
    while i + 2 <= k {
        pieces.push(vec![hole[i], hole[i + 1], hole[(i + 2) % k], c]);
        i += 2;
    }
    if k % 2 == 1 {
        pieces.push(vec![hole[k - 1], hole[0], c]);
    }
    pieces
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::shapes::icosphere;
    use crate::mesh::Mesh;
    use glam::Vec3;

    /// A closed box of unit-ish quads: the faces of an `n`-cube's surface grid, corners on a
    /// sphere of radius `r` (so the input surface below is the icosphere of that radius).
    fn cube_sphere(n: usize, r: f64) -> (Vec<Vec<u32>>, Vec<DVec3>) {
        let mut index: HashMap<[i64; 3], u32> = HashMap::new();
        let mut pos = Vec::new();
        let mut faces = Vec::new();
        let h = n as i64;
        let mut id = |p: [i64; 3], pos: &mut Vec<DVec3>| -> u32 {
            *index.entry(p).or_insert_with(|| {
                let d = DVec3::new(
                    2.0 * p[0] as f64 / h as f64 - 1.0,
                    2.0 * p[1] as f64 / h as f64 - 1.0,
                    2.0 * p[2] as f64 / h as f64 - 1.0,
                );
                pos.push(d.normalize() * r);
                pos.len() as u32 - 1
            })
        };
        for axis in 0..3 {
            for side in [0, h] {
                for i in 0..h {
                    for j in 0..h {
                        let corner = |a: i64, b: i64| {
                            let mut p = [0i64; 3];
                            p[axis] = side;
                            p[(axis + 1) % 3] = a;
                            p[(axis + 2) % 3] = b;
                            p
                        };
                        let mut q = vec![
                            id(corner(i, j), &mut pos),
                            id(corner(i + 1, j), &mut pos),
                            id(corner(i + 1, j + 1), &mut pos),
                            id(corner(i, j + 1), &mut pos),
                        ];
                        if side == 0 {
                            q.reverse();
                        }
                        faces.push(q);
                    }
                }
            }
        }
        (faces, pos)
    }

    /// Each directed side's count and whether every side is used once each way.
    fn closed_and_consistent(faces: &[Vec<u32>]) -> bool {
        let mut uses: HashMap<(u32, u32), u32> = HashMap::new();
        for f in faces {
            for k in 0..f.len() {
                *uses.entry((f[k], f[(k + 1) % f.len()])).or_insert(0) += 1;
            }
        }
        uses.iter().all(|(&(a, b), &k)| k == 1 && uses.get(&(b, a)) == Some(&1))
    }

    fn sphere_mesh(r: f32) -> Mesh {
        icosphere(4, r)
    }

    #[test]
    fn holes_in_a_closed_surface_are_filled_and_its_outside_faces_out() {
        let r = 50.0;
        let (mut faces, mut pos) = cube_sphere(6, r);
        assert!(closed_and_consistent(&faces));
        // The cube's orientation: every face's normal points out.
        let outward = |faces: &[Vec<u32>], pos: &[DVec3]| {
            faces.iter().all(|f| {
                let c = f.iter().map(|&v| pos[v as usize]).sum::<DVec3>() / f.len() as f64;
                let mut n = DVec3::ZERO;
                for k in 0..f.len() {
                    n += (pos[f[k] as usize] - c).cross(pos[f[(k + 1) % f.len()] as usize] - c);
                }
                n.dot(c) > 0.0
            })
        };
        assert!(outward(&faces, &pos));
        // Holes: one face (4 sides), a 2 × 2 block (8 sides) and a 3 × 3 block (12 sides).
        let single = 3;
        let block2 = [36 + 7, 36 + 8, 36 + 13, 36 + 14];
        let block3: Vec<usize> = (0..3).flat_map(|i| (0..3).map(move |j| 72 + 6 * (i + 1) + j + 1)).collect();
        let mut gone = vec![false; faces.len()];
        for f in [single].into_iter().chain(block2).chain(block3.iter().copied()) {
            gone[f] = true;
        }
        faces = faces.into_iter().zip(&gone).filter(|(_, g)| !**g).map(|(f, _)| f).collect();
        assert!(!closed_and_consistent(&faces));
        let mut nrm: Vec<DVec3> = pos.iter().map(|p| p.normalize()).collect();
        let sphere = sphere_mesh(r as f32);
        let surface = Surface::new(&sphere, 10.0);
        let filled = fill(&mut faces, &mut pos, &mut nrm, &surface, 2.0 * r / 6.0);
        assert_eq!(filled.holes, 3, "{filled:?}");
        assert!(closed_and_consistent(&faces), "{filled:?}");
        assert!(outward(&faces, &pos), "a filled piece faces inwards");
        assert!(faces.iter().all(|f| (3..=MAX_FACE).contains(&f.len())));
        // A new centre vertex lies on the sphere (the input surface, within its facets' sag).
        for p in &pos {
            assert!((p.length() - r).abs() < 0.01 * r, "{p}");
        }
    }

    #[test]
    fn the_rim_of_an_open_input_stays_open() {
        // An 8 × 8 sheet of unit quads over the same triangles: its border is the input's border.
        let mesh = crate::mesh::shapes::grid(8, 8, 1.0);
        let mut pos: Vec<DVec3> = mesh.points.iter().map(|p: &Vec3| p.as_dvec3()).collect();
        let mut nrm = vec![DVec3::Z; pos.len()];
        let mut faces: Vec<Vec<u32>> = Vec::new();
        for j in 0..8u32 {
            for i in 0..8u32 {
                let id = |i: u32, j: u32| j * 9 + i;
                faces.push(vec![id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1)]);
            }
        }
        let surface = Surface::new(&mesh, 0.5);
        let before = faces.clone();
        let filled = fill(&mut faces, &mut pos, &mut nrm, &surface, 1.0);
        assert_eq!(filled, Filled { rims: 1, ..Filled::default() });
        assert_eq!(faces, before);
        // With the middle 2 × 2 taken out, that hole is filled and the rim stays.
        faces.retain(|f| {
            let c = f.iter().map(|&v| pos[v as usize]).sum::<DVec3>() / 4.0;
            !(c.x > 3.0 && c.x < 5.0 && c.y > 3.0 && c.y < 5.0)
        });
        let filled = fill(&mut faces, &mut pos, &mut nrm, &surface, 1.0);
        assert_eq!((filled.holes, filled.rims), (1, 1), "{filled:?}");
        let area: f64 = faces
            .iter()
            .map(|f| {
                let p: Vec<DVec3> = f.iter().map(|&v| pos[v as usize]).collect();
                (1..p.len() - 1).map(|k| 0.5 * (p[k] - p[0]).cross(p[k + 1] - p[0]).z).sum::<f64>()
            })
            .sum();
        assert!((area - 64.0).abs() < 1e-9, "{area}");
    }

    #[test]
    fn a_fan_closes_an_odd_loop() {
        // Seven corners round a circle of radius 3 on the sheet z = 0: three quads and a
        // triangle about a centre on the sheet, each side of the loop used once, against it.
        let mesh = crate::mesh::shapes::grid(10, 10, 1.0);
        let surface = Surface::new(&mesh, 1.0);
        let mut pos: Vec<DVec3> = (0..7)
            .map(|i| {
                let a = std::f64::consts::TAU * i as f64 / 7.0;
                DVec3::new(5.0 + 3.0 * a.cos(), 5.0 + 3.0 * a.sin(), 0.4)
            })
            .collect();
        let mut nrm = vec![DVec3::Z; 7];
        let hole: Vec<u32> = (0..7).collect();
        let pieces = fan(&hole, &mut pos, &mut nrm, &surface, 1.0);
        assert_eq!(pieces.iter().map(|p| p.len()).collect::<Vec<_>>(), vec![4, 4, 4, 3]);
        assert!(pos[7].distance(DVec3::new(5.0, 5.0, 0.0)) < 1e-9, "the centre on the sheet: {}", pos[7]);
        let mut sides: Vec<(u32, u32)> =
            pieces.iter().flat_map(|f| (0..f.len()).map(move |k| (f[k], f[(k + 1) % f.len()]))).collect();
        sides.sort_unstable();
        for k in 0..7u32 {
            assert!(sides.binary_search(&(k, (k + 1) % 7)).is_ok(), "side {k} missing: {sides:?}");
        }
        // The spokes: each used once each way.
        for &(a, b) in sides.iter().filter(|&&(a, b)| a == 7 || b == 7) {
            assert!(sides.binary_search(&(b, a)).is_ok(), "spoke {a}-{b} one way only");
        }
        assert_eq!(sides.len(), 7 + 2 * 4);
    }

    #[test]
    fn a_strip_reaches_the_border_of_a_sheet() {
        // The input: 10 × 10 mm in 1 mm squares. The faces: the unit quads of the middle 8 × 8,
        // a cell short of the input's border all round (s = 1: within reach). The strip brings
        // the rim out to the border on every side but at the corners (where the nearest border
        // point of a corner lies along one side only): at least 6 of each side's 8 cells.
        let mesh = crate::mesh::shapes::grid(10, 10, 1.0);
        let surface = Surface::new(&mesh, 0.5);
        let mut pos: Vec<DVec3> = mesh.points.iter().map(|p: &Vec3| p.as_dvec3()).collect();
        let mut nrm = vec![DVec3::Z; pos.len()];
        let id = |i: u32, j: u32| j * 11 + i;
        let mut faces: Vec<Vec<u32>> = Vec::new();
        for j in 1..9u32 {
            for i in 1..9u32 {
                faces.push(vec![id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1)]);
            }
        }
        let before = pos.len();
        let filled = fill(&mut faces, &mut pos, &mut nrm, &surface, 1.0);
        assert_eq!((filled.holes, filled.rims), (0, 1), "{filled:?}");
        assert!(filled.strip_faces >= 24, "{filled:?}");
        // New vertices lie on the border; every piece is a convex quad facing +z.
        for p in &pos[before..] {
            let off = p.x.min(p.y).min(10.0 - p.x).min(10.0 - p.y);
            assert!(off.abs() < 1e-9 && p.z.abs() < 1e-9, "{p}");
        }
        let mut area = 0.0;
        let mut uses: HashMap<(u32, u32), u32> = HashMap::new();
        for f in &faces {
            assert_eq!(f.len(), 4, "{f:?}");
            let p: Vec<DVec3> = f.iter().map(|&v| pos[v as usize]).collect();
            for k in 0..4 {
                let turn = (p[(k + 1) % 4] - p[k]).cross(p[(k + 2) % 4] - p[(k + 1) % 4]).z;
                assert!(turn > 0.0, "{p:?} not convex counter-clockwise");
                *uses.entry((f[k], f[(k + 1) % 4])).or_insert(0) += 1;
            }
            area += 0.5 * ((p[1] - p[0]).cross(p[2] - p[0]).z + (p[2] - p[0]).cross(p[3] - p[0]).z);
        }
        assert!(uses.values().all(|&k| k == 1), "a side is used twice the same way");
        assert!(area >= 64.0 + 4.0 * 6.0 - 1e-9, "{area}");
    }
}
