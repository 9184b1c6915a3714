//! "One continuous piece of surface": are two ray hits joined by the mesh near them?
//!
//! Two neighbouring grid nodes belong to one quad edge only if their hit faces are connected
//! through faces that stay inside a small ball around the two hits (the "small ring" of the
//! issue). Hits on two separate boxes, or on an ear and the head behind it, are never joined that
//! way, however close they are in space; hits on either side of a hole are joined only if the
//! surface goes around the hole within the ball.

use crate::mesh::topology::EdgeTable;
use crate::mesh::Mesh;
use glam::Vec3;

/// Faces that share an edge, in CSR form: the neighbours of face `f` are
/// `neighbors[offsets[f]..offsets[f + 1]]`. Non-manifold edges join every pair of their faces.
#[derive(Debug, Clone)]
pub struct FaceAdjacency {
    offsets: Vec<u32>,
    neighbors: Vec<u32>,
}

impl FaceAdjacency {
    /// Builds the adjacency of the proper faces of `mesh` (faces with repeated ids have none).
    pub fn build(mesh: &Mesh) -> Self {
        let edges = EdgeTable::build(mesh);
        let n = mesh.faces.len();
        let mut degree = vec![0u32; n + 1];
        edges.for_each_edge(|_, _, uses| {
            if uses.len() > 1 {
                for &(_, f) in uses {
                    degree[f as usize + 1] += uses.len() as u32 - 1;
                }
            }
        });
        for i in 0..n {
            degree[i + 1] += degree[i];
        }
        let offsets = degree;
        let mut fill = offsets.clone();
        let mut neighbors = vec![0u32; offsets[n] as usize];
        edges.for_each_edge(|_, _, uses| {
            if uses.len() > 1 {
                for &(_, f) in uses {
                    for &(_, g) in uses {
                        if g != f {
                            neighbors[fill[f as usize] as usize] = g;
                            fill[f as usize] += 1;
                        }
                    }
                }
            }
        });
        Self { offsets, neighbors }
    }

    /// The faces sharing an edge with face `f`.
    pub fn neighbors(&self, f: u32) -> &[u32] {
        &self.neighbors[self.offsets[f as usize] as usize..self.offsets[f as usize + 1] as usize]
    }
}

/// Per-face bounding spheres, for the ball test of the search.
#[derive(Debug, Clone)]
pub(super) struct FaceSpheres {
    centers: Vec<Vec3>,
    radii: Vec<f32>,
}

impl FaceSpheres {
    pub fn build(mesh: &Mesh) -> Self {
        let mut centers = Vec::with_capacity(mesh.faces.len());
        let mut radii = Vec::with_capacity(mesh.faces.len());
        for i in 0..mesh.faces.len() {
            let [a, b, c] = mesh.corners(i);
            let m = (a + b + c) / 3.0;
            centers.push(m);
            radii.push(a.distance(m).max(b.distance(m)).max(c.distance(m)));
        }
        Self { centers, radii }
    }
}

/// Reusable state of the bounded breadth-first search (one per thread).
pub(super) struct RingSearch {
    stamp: Vec<u32>,
    generation: u32,
    queue: Vec<u32>,
}

impl RingSearch {
    pub fn new(faces: usize) -> Self {
        Self { stamp: vec![0; faces], generation: 0, queue: Vec::new() }
    }

    /// Whether face `to` is reachable from face `from` through edge-adjacent faces whose bounding
    /// spheres meet the ball of `radius` around `center`. Visits only faces near the ball.
    pub fn connected(
        &mut self,
        adjacency: &FaceAdjacency,
        spheres: &FaceSpheres,
        from: u32,
        to: u32,
        center: Vec3,
        radius: f32,
    ) -> bool {
        if from == to {
            return true;
        }
        if adjacency.neighbors(from).contains(&to) {
            return true;
        }
        self.generation = self.generation.wrapping_add(1);
        if self.generation == 0 {
            self.stamp.fill(0);
            self.generation = 1;
        }
        let g = self.generation;
        self.queue.clear();
        self.queue.push(from);
        self.stamp[from as usize] = g;
        let mut head = 0;
        while head < self.queue.len() {
            let f = self.queue[head];
            head += 1;
            for &n in adjacency.neighbors(f) {
                if n == to {
                    return true;
                }
                if self.stamp[n as usize] == g {
                    continue;
                }
                self.stamp[n as usize] = g;
                let reach = radius + spheres.radii[n as usize];
                if spheres.centers[n as usize].distance_squared(center) <= reach * reach {
                    self.queue.push(n);
                }
            }
        }
        false
    }
}
