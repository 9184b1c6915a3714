//! The sparse voxel grid of the fusion: blocks of 8³ voxels allocated only where the scan has
//! surface, a dense table of block slots over the bounding box, and plain per-voxel arrays.
//!
//! Voxel `(i, j, k)` is both a *cell* (the cube from grid point `(i, j, k)` to `(i+1, j+1, k+1)`,
//! which accumulates the scan's surface samples that fall in it) and a *corner* (grid point
//! `(i, j, k)`, which holds the signed distance). Lengths inside are grid units (one voxel = 1);
//! [`BlockGrid::to_world`] maps back to mm.

use glam::Vec3;

/// Voxels per block side.
pub const BLOCK: usize = 8;
/// Voxels per block.
pub const BLOCK_VOXELS: usize = BLOCK * BLOCK * BLOCK;
/// Marks "no block" in the table and "no vertex" in [`BlockGrid::vertex`].
pub const NONE: u32 = u32::MAX;

/// A sparse grid of voxels with the fields the fusion needs (see the module docs).
#[derive(Debug, Clone)]
pub struct BlockGrid {
    /// World position (mm) of grid point `(0, 0, 0)`.
    pub origin: Vec3,
    /// Voxel edge (mm).
    pub voxel: f32,
    /// Blocks along x, y, z.
    pub blocks_dims: [usize; 3],
    /// Block slot per block position (x fastest), [`NONE`] where nothing is allocated.
    table: Vec<u32>,
    /// Block position `[bx, by, bz]` of each allocated slot.
    pub block_pos: Vec<[u32; 3]>,
    /// Per voxel (cell): total sample area (mm²).
    pub weight: Vec<f32>,
    /// Per voxel (cell): area-weighted sum of sample positions (grid units).
    pub position: Vec<Vec3>,
    /// Per voxel (cell): area-weighted sum of sample normals (unit normal × area).
    pub normal: Vec<Vec3>,
    /// Per voxel (corner): signed distance (grid units, + outside), NaN where unobserved.
    pub distance: Vec<f32>,
    /// Per voxel (cell): the surface-nets vertex id, or [`NONE`].
    pub vertex: Vec<u32>,
}

impl BlockGrid {
    /// An empty grid covering the box `lo..hi` (mm) with `voxel`-sized voxels and two voxels of
    /// margin on every side.
    pub fn new(lo: Vec3, hi: Vec3, voxel: f32) -> Self {
        // Two voxels of margin, and off the lattice by an uneven fraction of a voxel on each axis:
        // a flat, axis-aligned surface (a cut base, a flat test sheet) at `lo` would otherwise lie
        // exactly on the voxel corners, where its distances are all zero and the surface nets
        // find no sign change to place a face at.
        let origin = lo - Vec3::splat(2.0 * voxel) - Vec3::new(0.31, 0.37, 0.43) * voxel;
        let cells = ((hi - lo) / voxel).ceil() + Vec3::splat(5.0);
        let blocks_dims = [
            (cells.x as usize).div_ceil(BLOCK),
            (cells.y as usize).div_ceil(BLOCK),
            (cells.z as usize).div_ceil(BLOCK),
        ];
        let table = vec![NONE; blocks_dims[0] * blocks_dims[1] * blocks_dims[2]];
        Self {
            origin,
            voxel,
            blocks_dims,
            table,
            block_pos: Vec::new(),
            weight: Vec::new(),
            position: Vec::new(),
            normal: Vec::new(),
            distance: Vec::new(),
            vertex: Vec::new(),
        }
    }

    /// An empty grid over the same box and voxel.
    pub fn empty_like(&self) -> Self {
        Self {
            origin: self.origin,
            voxel: self.voxel,
            blocks_dims: self.blocks_dims,
            table: vec![NONE; self.table.len()],
            block_pos: Vec::new(),
            weight: Vec::new(),
            position: Vec::new(),
            normal: Vec::new(),
            distance: Vec::new(),
            vertex: Vec::new(),
        }
    }

    /// Adds the cell sums (weight, position, normal) of `other`, a grid over the same box and
    /// voxel, allocating the blocks it has and this one lacks.
    pub fn add(&mut self, other: &BlockGrid) {
        for (slot, b) in other.block_pos.iter().enumerate() {
            let mine = self.block_slot_or_insert(b.map(|v| v as usize));
            let (dst, src) = (mine * BLOCK_VOXELS, slot * BLOCK_VOXELS);
            for l in 0..BLOCK_VOXELS {
                self.weight[dst + l] += other.weight[src + l];
                self.position[dst + l] += other.position[src + l];
                self.normal[dst + l] += other.normal[src + l];
            }
        }
    }

    /// Voxels along x, y, z of the whole (dense) box.
    pub fn dims(&self) -> [usize; 3] {
        self.blocks_dims.map(|b| b * BLOCK)
    }

    /// Voxels allocated (allocated blocks × 512).
    pub fn allocated_voxels(&self) -> usize {
        self.weight.len()
    }

    /// Grid coordinates (voxel units) of a world point.
    #[inline]
    pub fn to_grid(&self, p: Vec3) -> Vec3 {
        (p - self.origin) / self.voxel
    }

    /// World point (mm) of grid coordinates.
    #[inline]
    pub fn to_world(&self, g: Vec3) -> Vec3 {
        self.origin + g * self.voxel
    }

    fn table_index(&self, b: [usize; 3]) -> usize {
        b[0] + self.blocks_dims[0] * (b[1] + self.blocks_dims[1] * b[2])
    }

    /// The voxel id of `(i, j, k)`, or `None` outside the box or in an unallocated block.
    #[inline]
    pub fn voxel_id(&self, i: i64, j: i64, k: i64) -> Option<usize> {
        let d = self.dims();
        if i < 0 || j < 0 || k < 0 || i >= d[0] as i64 || j >= d[1] as i64 || k >= d[2] as i64 {
            return None;
        }
        let (i, j, k) = (i as usize, j as usize, k as usize);
        let slot = self.table[self.table_index([i / BLOCK, j / BLOCK, k / BLOCK])];
        (slot != NONE).then(|| slot as usize * BLOCK_VOXELS + local_index(i % BLOCK, j % BLOCK, k % BLOCK))
    }

    /// The voxel id of `(i, j, k)`, allocating its block (zeroed fields) if needed. `(i, j, k)`
    /// must lie inside the box.
    pub fn voxel_id_or_insert(&mut self, i: usize, j: usize, k: usize) -> usize {
        let b = [i / BLOCK, j / BLOCK, k / BLOCK];
        let slot = self.block_slot_or_insert(b);
        slot * BLOCK_VOXELS + local_index(i % BLOCK, j % BLOCK, k % BLOCK)
    }

    fn block_slot_or_insert(&mut self, b: [usize; 3]) -> usize {
        let t = self.table_index(b);
        if self.table[t] == NONE {
            self.table[t] = self.block_pos.len() as u32;
            self.block_pos.push([b[0] as u32, b[1] as u32, b[2] as u32]);
            let n = self.weight.len() + BLOCK_VOXELS;
            self.weight.resize(n, 0.0);
            self.position.resize(n, Vec3::ZERO);
            self.normal.resize(n, Vec3::ZERO);
            self.distance.resize(n, f32::NAN);
            self.vertex.resize(n, NONE);
        }
        self.table[t] as usize
    }

    /// Grid coordinates `(i, j, k)` of voxel `id`.
    #[inline]
    pub fn coords(&self, id: usize) -> [i64; 3] {
        let b = self.block_pos[id / BLOCK_VOXELS];
        let l = id % BLOCK_VOXELS;
        [
            (b[0] as usize * BLOCK + l % BLOCK) as i64,
            (b[1] as usize * BLOCK + (l / BLOCK) % BLOCK) as i64,
            (b[2] as usize * BLOCK + l / (BLOCK * BLOCK)) as i64,
        ]
    }

    /// Allocates the neighbour blocks that the surface around the occupied cells can reach: the
    /// cells one voxel away (surface nets puts vertices in them) and their far corners, two
    /// voxels away on the positive side.
    pub fn allocate_corner_blocks(&mut self) {
        let dims = self.blocks_dims;
        let mut wanted = Vec::new();
        for slot in 0..self.block_pos.len() {
            let b = self.block_pos[slot].map(|v| v as i64);
            let cells = &self.weight[slot * BLOCK_VOXELS..(slot + 1) * BLOCK_VOXELS];
            // Bit (dx+1) + 3(dy+1) + 9(dz+1): the neighbour block at (dx, dy, dz) is needed.
            let mut needed = 0u32;
            for (l, &w) in cells.iter().enumerate() {
                if w <= 0.0 {
                    continue;
                }
                let local = [l % BLOCK, (l / BLOCK) % BLOCK, l / (BLOCK * BLOCK)];
                let range = |c: usize| (if c == 0 { -1 } else { 0 })..=(if c + 2 >= BLOCK { 1 } else { 0 });
                for dz in range(local[2]) {
                    for dy in range(local[1]) {
                        for dx in range(local[0]) {
                            needed |= 1 << ((dx + 1) + 3 * (dy + 1) + 9 * (dz + 1));
                        }
                    }
                }
            }
            for bit in 0..27i64 {
                if bit == 13 || needed & (1 << bit) == 0 {
                    continue;
                }
                let n = [b[0] + bit % 3 - 1, b[1] + (bit / 3) % 3 - 1, b[2] + bit / 9 - 1];
                if (0..3).all(|a| n[a] >= 0 && (n[a] as usize) < dims[a]) {
                    wanted.push(n.map(|v| v as usize));
                }
            }
        }
        for b in wanted {
            self.block_slot_or_insert(b);
        }
    }
}

/// Index of local voxel `(x, y, z)` inside its block (x fastest).
#[inline]
pub fn local_index(x: usize, y: usize, z: usize) -> usize {
    x + BLOCK * (y + BLOCK * z)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn voxel_ids_round_trip_and_missing_blocks_are_none() {
        let mut g = BlockGrid::new(Vec3::ZERO, Vec3::splat(30.0), 1.0);
        assert_eq!(g.voxel_id(3, 4, 5), None);
        let id = g.voxel_id_or_insert(3, 4, 5);
        assert_eq!(g.voxel_id(3, 4, 5), Some(id));
        assert_eq!(g.coords(id), [3, 4, 5]);
        let id2 = g.voxel_id_or_insert(17, 9, 30);
        assert_eq!(g.coords(id2), [17, 9, 30]);
        assert_eq!(g.allocated_voxels(), 2 * BLOCK_VOXELS);
        assert_eq!(g.voxel_id(-1, 0, 0), None);
        assert_eq!(g.voxel_id(1000, 0, 0), None);
    }

    #[test]
    fn corner_blocks_follow_cells_on_the_positive_faces() {
        let mut g = BlockGrid::new(Vec3::ZERO, Vec3::splat(30.0), 1.0);
        let id = g.voxel_id_or_insert(7, 7, 2);
        g.weight[id] = 1.0;
        g.allocate_corner_blocks();
        // +x, +y and +x+y neighbours: 4 blocks in all (local x and y 7, z 2: no others).
        assert_eq!(g.block_pos.len(), 4);
        assert!(g.voxel_id(8, 8, 3).is_some());
        assert!(g.voxel_id(8, 8, 9).is_none());
        // A cell on a negative face pulls in the block before it.
        let id = g.voxel_id_or_insert(8, 19, 19);
        g.weight[id] = 1.0;
        g.allocate_corner_blocks();
        assert!(g.voxel_id(7, 19, 19).is_some());
    }
}
