//! Welding: turning a triangle soup (every corner stored on its own, as STL does) into the indexed
//! layout, and optionally merging positions closer than a tolerance.
//!
//! The exact weld maps bit-identical positions (with -0.0 taken as 0.0) to one point id, through an
//! open-addressing hash table of point ids sized from the corner count, so it never rehashes. Point
//! ids are given in order of first appearance, which keeps the output deterministic and the points
//! array in roughly the file's spatial order (good for the cache of every later stage).

use super::Mesh;
use glam::Vec3;
use std::collections::HashMap;

const EMPTY: u32 = u32::MAX;

/// The hashable bit pattern of a position; -0.0 and 0.0 weld together.
#[inline]
fn key(p: Vec3) -> [u32; 3] {
    // Adding +0.0 turns -0.0 into +0.0 and leaves every other value unchanged.
    [(p.x + 0.0).to_bits(), (p.y + 0.0).to_bits(), (p.z + 0.0).to_bits()]
}

#[inline]
fn hash(k: [u32; 3]) -> u64 {
    let h = (k[0] as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (k[1] as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
        ^ (k[2] as u64).wrapping_mul(0x1656_67B1_9E37_79F9);
    (h ^ (h >> 29)).wrapping_mul(0xBF58_476D_1CE4_E5B9)
}

/// One slot of the weld table: the position's bits inline (one cache miss per lookup) and its id.
#[derive(Clone, Copy)]
struct Slot {
    key: [u32; 3],
    id: u32,
}

/// An open-addressing (linear probing) map from position bits to point ids that assigns ids in
/// insertion order and doubles when half full.
struct WeldTable {
    slots: Vec<Slot>,
    mask: usize,
    points: Vec<Vec3>,
}

impl WeldTable {
    fn with_expected(unique: usize) -> Self {
        let capacity = (unique * 2).max(64).next_power_of_two();
        Self {
            slots: vec![Slot { key: [0; 3], id: EMPTY }; capacity],
            mask: capacity - 1,
            points: Vec::with_capacity(unique),
        }
    }

    /// The id of position `p`, inserting it as the next id when new.
    #[inline]
    fn id_of(&mut self, p: Vec3) -> u32 {
        let k = key(p);
        let mut i = hash(k) as usize & self.mask;
        loop {
            let slot = self.slots[i];
            if slot.id == EMPTY {
                let id = self.points.len() as u32;
                self.slots[i] = Slot { key: k, id };
                self.points.push(p);
                if self.points.len() * 2 > self.slots.len() {
                    self.grow();
                }
                return id;
            }
            if slot.key == k {
                return slot.id;
            }
            i = (i + 1) & self.mask;
        }
    }

    /// Hints the CPU to start loading the slot where the probe for `p` begins (a no-op off
    /// x86-64): the table is far larger than the cache, so each lookup otherwise waits on memory.
    #[inline]
    fn prefetch(&self, p: Vec3) {
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
            let slot = &self.slots[hash(key(p)) as usize & self.mask] as *const Slot as *const i8;
            // SAFETY: prefetching is a hint; the pointer is in bounds (indexed above) and never
            // dereferenced by the instruction.
            #[allow(unused_unsafe)]
            unsafe {
                _mm_prefetch(slot, _MM_HINT_T0);
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        let _ = p;
    }

    fn grow(&mut self) {
        let capacity = self.slots.len() * 2;
        let old = std::mem::replace(&mut self.slots, vec![Slot { key: [0; 3], id: EMPTY }; capacity]);
        self.mask = capacity - 1;
        for slot in old.into_iter().filter(|s| s.id != EMPTY) {
            let mut i = hash(slot.key) as usize & self.mask;
            while self.slots[i].id != EMPTY {
                i = (i + 1) & self.mask;
            }
            self.slots[i] = slot;
        }
    }
}

/// Scanned meshes share each vertex among about six corners; start the table there and let it grow.
const EXPECTED_CORNERS_PER_POINT: usize = 6;

/// Triangles ahead whose table slots are prefetched (see [`WeldTable::prefetch`]).
const PREFETCH_AHEAD: usize = 8;

/// Welds one run of triangles with its own table: `(table, faces in local ids)`.
fn weld_chunk(soup: &[[Vec3; 3]], expected_unique: usize) -> (WeldTable, Vec<[u32; 3]>) {
    let mut table = WeldTable::with_expected(expected_unique);
    let faces = soup
        .iter()
        .enumerate()
        .map(|(i, t)| {
            if let Some(ahead) = soup.get(i + PREFETCH_AHEAD) {
                for &p in ahead {
                    table.prefetch(p);
                }
            }
            [table.id_of(t[0]), table.id_of(t[1]), table.id_of(t[2])]
        })
        .collect();
    (table, faces)
}

/// Welds bit-identical corner positions of `soup` into an indexed mesh (normals computed).
///
/// Every output face keeps its soup order and winding; a face whose corners share a position gets
/// repeated ids (a coincident-vertex degenerate, left for repair to judge). Point ids follow first
/// appearance in the soup. The soup is split into one run per thread, each welded with its own
/// table in parallel; then the later runs' points are looked up in the first run's table, which
/// preserves the first-appearance order of the whole soup.
pub fn weld_exact(soup: &[[Vec3; 3]]) -> Mesh {
    let threads = rayon::current_num_threads().clamp(1, 16);
    let run = soup.len().div_ceil(threads).max(1 << 15);
    let expected = |n: usize| n * 3 / EXPECTED_CORNERS_PER_POINT + 16;
    let mut chunks: Vec<(WeldTable, Vec<[u32; 3]>)> = {
        use rayon::prelude::*;
        soup.par_chunks(run)
            .enumerate()
            .map(|(i, c)| weld_chunk(c, if i == 0 { expected(soup.len()) } else { expected(c.len()) }))
            .collect()
    };
    if chunks.is_empty() {
        return Mesh::default();
    }
    let (mut global, mut faces) = chunks.remove(0);
    for (table, local_faces) in chunks {
        use rayon::prelude::*;
        let points = &table.points;
        let remap: Vec<u32> = (0..points.len())
            .map(|i| {
                if let Some(&ahead) = points.get(i + 3 * PREFETCH_AHEAD) {
                    global.prefetch(ahead);
                }
                global.id_of(points[i])
            })
            .collect();
        faces.par_extend(local_faces.par_iter().map(|f| f.map(|v| remap[v as usize])));
    }
    Mesh::new(global.points, faces)
}

/// Merges points closer than `tolerance` (mm) with a spatial hash of cell size `tolerance`: points
/// are visited in order and each joins the first earlier representative within the tolerance in
/// its own or a neighbouring cell, or becomes a representative itself. Representatives keep their
/// position. Faces are remapped (collapsed faces are kept, for repair to count and delete) and
/// unreferenced points are dropped. Returns the number of points merged away.
///
/// `tolerance <= 0` does nothing.
pub fn weld_tolerance(mesh: &mut Mesh, tolerance: f32) -> usize {
    if tolerance <= 0.0 || mesh.points.is_empty() {
        return 0;
    }
    let cell_of = |p: Vec3| -> [i64; 3] {
        let c = (p / tolerance).floor();
        [c.x as i64, c.y as i64, c.z as i64]
    };
    let tol2 = tolerance * tolerance;
    // Cell -> first representative in it; `next_rep` chains the others.
    let mut heads: HashMap<[i64; 3], u32> = HashMap::with_capacity(mesh.points.len());
    let mut next_rep = vec![EMPTY; mesh.points.len()];
    let mut remap = vec![0u32; mesh.points.len()];
    let mut merged = 0;
    for (i, &p) in mesh.points.iter().enumerate() {
        let c = cell_of(p);
        let mut found = None;
        'search: for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    let mut r = heads.get(&[c[0] + dx, c[1] + dy, c[2] + dz]).copied().unwrap_or(EMPTY);
                    while r != EMPTY {
                        if mesh.points[r as usize].distance_squared(p) < tol2 {
                            found = Some(r);
                            break 'search;
                        }
                        r = next_rep[r as usize];
                    }
                }
            }
        }
        match found {
            Some(r) => {
                remap[i] = r;
                merged += 1;
            }
            None => {
                remap[i] = i as u32;
                let head = heads.entry(c).or_insert(EMPTY);
                next_rep[i] = *head;
                *head = i as u32;
            }
        }
    }
    for f in &mut mesh.faces {
        for v in f.iter_mut() {
            *v = remap[*v as usize];
        }
    }
    mesh.compact_points();
    mesh.recompute_normals();
    merged
}

impl Mesh {
    /// Drops points no face references and renumbers the rest in order of first use by the faces.
    /// Returns the number of points dropped.
    pub fn compact_points(&mut self) -> usize {
        if self.is_in_first_use_order() {
            return 0;
        }
        let mut new_id = vec![EMPTY; self.points.len()];
        let mut points = Vec::with_capacity(self.points.len());
        for f in &mut self.faces {
            for v in f.iter_mut() {
                let slot = &mut new_id[*v as usize];
                if *slot == EMPTY {
                    *slot = points.len() as u32;
                    points.push(self.points[*v as usize]);
                }
                *v = *slot;
            }
        }
        let dropped = self.points.len() - points.len();
        self.points = points;
        dropped
    }

    /// Whether every point is used and the faces meet them in id order (as the weld numbers them
    /// and a repair that deleted nothing leaves them): then [`Mesh::compact_points`] has nothing
    /// to do. One read-only pass: a point above the next new id would be met too early.
    fn is_in_first_use_order(&self) -> bool {
        let mut next = 0u32;
        for &v in self.faces.iter().flatten() {
            if v == next {
                next += 1;
            } else if v > next {
                return false;
            }
        }
        next as usize == self.points.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn compact_points_renumbers_by_first_use_and_drops_unused_points() {
        let p = |i: u32| Vec3::new(i as f32, (i * i) as f32, 0.0);
        // Already in first-use order: nothing changes.
        let mut m = Mesh::new((0..5).map(p).collect(), vec![[0, 1, 2], [2, 1, 3], [3, 4, 0]]);
        let before = m.clone();
        assert_eq!(m.compact_points(), 0);
        assert_eq!(m, before);
        // Met out of order, with point 5 unused: renumbered 3, 0, 1, 2, 4 -> 0..5.
        let mut m = Mesh::new((0..6).map(p).collect(), vec![[3, 0, 1], [1, 0, 2], [2, 4, 3]]);
        assert_eq!(m.compact_points(), 1);
        assert_eq!(m.faces, vec![[0, 1, 2], [2, 1, 3], [3, 4, 0]]);
        assert_eq!(m.points, vec![p(3), p(0), p(1), p(2), p(4)]);
        // In order but with the last point unused: it is dropped.
        let mut m = Mesh::new((0..4).map(p).collect(), vec![[0, 1, 2]]);
        assert_eq!(m.compact_points(), 1);
        assert_eq!(m.points.len(), 3);
    }

    #[test]
    fn shared_corners_get_one_id_and_negative_zero_welds() {
        let a = Vec3::new(0.0, 0.0, 0.0);
        let a_neg = Vec3::new(-0.0, 0.0, -0.0);
        let b = Vec3::X;
        let c = Vec3::Y;
        let d = Vec3::new(1.0, 1.0, 0.0);
        let mesh = weld_exact(&[[a, b, c], [b, d, c], [a_neg, b, d]]);
        assert_eq!(mesh.points.len(), 4);
        assert_eq!(mesh.faces, vec![[0, 1, 2], [1, 3, 2], [0, 1, 3]]);
    }

    #[test]
    fn tolerance_weld_merges_jittered_copies() {
        let soup = [
            [Vec3::ZERO, Vec3::X, Vec3::Y],
            [Vec3::new(1.0004, 0.0, 0.0), Vec3::new(1.0, 1.0, 0.0), Vec3::new(0.0, 1.0003, 0.0)],
        ];
        let mut mesh = weld_exact(&soup);
        assert_eq!(mesh.points.len(), 6);
        let merged = weld_tolerance(&mut mesh, 0.001);
        assert_eq!(merged, 2);
        assert_eq!(mesh.points.len(), 4);
        assert_eq!(mesh.faces, vec![[0, 1, 2], [1, 3, 2]]);
    }

    proptest! {
        /// Welding a welded mesh's soup again changes nothing, and every corner keeps its position.
        #[test]
        fn weld_is_idempotent_and_exact(coords in prop::collection::vec(0u8..6, 9..300)) {
            let soup: Vec<[Vec3; 3]> = coords
                .chunks_exact(9)
                .map(|c| {
                    let p = |i: usize| Vec3::new(c[i] as f32, c[i + 1] as f32, c[i + 2] as f32 * 0.5);
                    [p(0), p(3), p(6)]
                })
                .collect();
            let mesh = weld_exact(&soup);
            prop_assert_eq!(mesh.to_soup(), soup.clone());
            let distinct: std::collections::HashSet<[u32; 3]> = soup.iter().flatten().map(|p| key(*p)).collect();
            prop_assert_eq!(mesh.points.len(), distinct.len());
            let again = weld_exact(&mesh.to_soup());
            prop_assert_eq!(again, mesh);
        }
    }
}
