//! The bulk phase: sweeps over the vertices in spatial order, level by level of cost.
//!
//! A global priority queue visits a 2-million-face mesh all over the place, and each collapse
//! then pays a dozen cache misses. Most collapses of a large reduction are cheap and alike, so
//! this phase takes them level by level instead: at a level with limit `L`, it walks the vertices
//! in id order (which [`super::collapse`] made a Morton order, so consecutive vertices are
//! neighbours in space and in memory) and collapses each vertex's cheapest edge below `L`, with
//! the same guards, repeating the walk until one collapses nothing. Levels rise geometrically, so
//! the order is cheapest-first up to the level ratio. The priority queue then does the last
//! stretch to the target in exact cost order.

use super::collapse::Engine;

/// What an edge costs in a sweep.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum SweepCost {
    /// Its current length (merge).
    Length,
    /// The quadric error at its placed point (qem); edges a border rule forbids cost infinity.
    Quadric,
}

/// `Slot::partner` of a dirty vertex.
const DIRTY: u32 = u32::MAX - 1;
/// `Slot::partner` of a clean vertex without an edge to collapse.
const NONE: u32 = u32::MAX;

/// What the sweep knows of one vertex: its cheapest edge. One 16-byte record per vertex, so a
/// visit reads one cache line.
#[derive(Debug, Clone, Copy)]
struct Slot {
    /// Cost of the cheapest edge (for lengths, its square: see [`Sweeper::internal`]): exact
    /// when clean, a lower bound when dirty.
    best: f64,
    /// The other end of that edge when clean (`NONE`: no edge), `DIRTY` when dirty.
    partner: u32,
    /// The level at which every edge of the vertex below the limit was refused (0: none),
    /// until its neighbourhood changes.
    blocked: u32,
}

impl Slot {
    #[inline]
    fn dirty(&self) -> bool {
        self.partner == DIRTY
    }
}

/// Per-vertex cache of the cheapest incident edge.
pub(super) struct Sweeper {
    cost: SweepCost,
    slots: Vec<Slot>,
    level: u32,
    nbrs: Vec<u32>,
    cands: Vec<(f64, u32)>,
    /// Vertices whose neighbourhood changed in the current walk and whose bound is below the
    /// level: the next walk of the level visits only these.
    touched: Vec<bool>,
    walk: Vec<u32>,
}

impl Sweeper {
    /// A sweeper over every vertex of `engine`, all of them still to be evaluated.
    pub fn new(engine: &Engine, cost: SweepCost) -> Self {
        let n = engine.vertex_slots();
        Self {
            cost,
            slots: vec![Slot { best: f64::INFINITY, partner: DIRTY, blocked: 0 }; n],
            level: 0,
            nbrs: Vec::new(),
            cands: Vec::new(),
            touched: vec![false; n],
            walk: Vec::new(),
        }
    }

    /// A cost limit in the sweep's own terms: lengths are compared as squares (the same order,
    /// no square root per edge), quadric errors as they are.
    #[inline]
    fn internal(&self, limit: f64) -> f64 {
        match self.cost {
            SweepCost::Length => limit * limit,
            SweepCost::Quadric => limit,
        }
    }

    /// The cost of `u`–`v` in the sweep's own terms (see [`Sweeper::internal`]).
    #[inline]
    fn edge_cost(&self, engine: &Engine, u: u32, v: u32) -> f64 {
        // A frozen end (a block's seam point) never collapses here: its edges are out of reach.
        if engine.is_frozen(u) || engine.is_frozen(v) {
            return f64::INFINITY;
        }
        match self.cost {
            SweepCost::Length => engine.edge_length2(u, v),
            SweepCost::Quadric => engine.place(u, v).map(|(_, c)| c).unwrap_or(f64::INFINITY),
        }
    }

    /// Recomputes the cheapest edge of `v` and leaves every edge below `limit` in `cands` (costs
    /// and limit in the sweep's terms, see [`Sweeper::internal`]).
    fn evaluate(&mut self, engine: &mut Engine, v: u32, limit: f64) {
        let mut nbrs = std::mem::take(&mut self.nbrs);
        engine.neighbours(v, &mut nbrs);
        self.cands.clear();
        let (mut best, mut partner) = (f64::INFINITY, NONE);
        for &w in &nbrs {
            let c = self.edge_cost(engine, v, w);
            if c < best {
                best = c;
                partner = w;
            }
            if c < limit {
                self.cands.push((c, w));
            }
        }
        self.nbrs = nbrs;
        let slot = &mut self.slots[v as usize];
        slot.best = best;
        slot.partner = partner;
    }

    /// Evaluates every edge once and caches each vertex's cheapest; returns the finite
    /// per-vertex minima (used to pick the first level).
    pub fn evaluate_all(&mut self, engine: &mut Engine) -> Vec<f64> {
        for slot in &mut self.slots {
            *slot = Slot { best: f64::INFINITY, partner: NONE, blocked: slot.blocked };
        }
        if self.cost == SweepCost::Length {
            // Lengths are cheap: every vertex takes its cheapest edge straight from its fan
            // (ties: see `Engine::shortest_edge`).
            for v in 0..engine.vertex_slots() as u32 {
                if engine.is_alive(v) && !engine.is_frozen(v) {
                    let (best, partner) = engine.shortest_edge(v);
                    self.slots[v as usize].best = best;
                    self.slots[v as usize].partner = partner;
                }
            }
        } else {
            // Quadric costs are not: each edge once, from its lower end, offered to both.
            let mut nbrs = std::mem::take(&mut self.nbrs);
            for v in 0..engine.vertex_slots() as u32 {
                if !engine.is_alive(v) || engine.is_frozen(v) {
                    continue;
                }
                engine.neighbours(v, &mut nbrs);
                for &w in nbrs.iter().filter(|&&w| w > v && !engine.is_frozen(w)) {
                    let c = self.edge_cost(engine, v, w);
                    for (x, y) in [(v, w), (w, v)] {
                        let slot = &mut self.slots[x as usize];
                        if c < slot.best {
                            slot.best = c;
                            slot.partner = y;
                        }
                    }
                }
            }
            self.nbrs = nbrs;
        }
        let minima = self.slots.iter().map(|s| s.best).filter(|c| c.is_finite());
        match self.cost {
            SweepCost::Length => minima.map(f64::sqrt).collect(),
            SweepCost::Quadric => minima.collect(),
        }
    }

    /// After a collapse that kept `b` and removed `a`: only the edges around `b` changed. Their
    /// costs are computed once, giving `b`'s cheapest edge exactly and updating each neighbour's.
    /// A neighbour whose cheapest edge went to `a` or `b` keeps a lower bound (its other edges
    /// cost at least its old minimum) and is marked dirty: it is evaluated again only when a
    /// level reaches that bound. The vertices whose bound is now below `limit` are visited again
    /// in this level's next walk (the others would be passed over there).
    fn after_collapse(&mut self, engine: &Engine, a: u32, b: u32, limit: f64) {
        let (mut best_b, mut partner_b) = (f64::INFINITY, NONE);
        for &x in engine.merged_neighbours() {
            let xi = x as usize;
            // b just collapsed, so it is not frozen.
            let c = match self.cost {
                SweepCost::Length if !engine.is_frozen(x) => engine.edge_length2(x, b),
                _ => self.edge_cost(engine, x, b),
            };
            if c < best_b {
                best_b = c;
                partner_b = x;
            }
            // Selects, not branches (which neighbour loses its cheapest edge is a coin toss):
            // - it kept its cheapest edge: b's edge replaces it if cheaper;
            // - it lost it (to a or b) or was dirty: b's edge is its cheapest if at most the old
            //   minimum, which bounds all the others; else it is dirty with that bound.
            let slot = &mut self.slots[xi];
            slot.blocked = 0;
            let dirty = slot.dirty();
            let lost = dirty | (slot.partner == a) | (slot.partner == b);
            let to_b = (lost & !dirty & (c <= slot.best)) | (!lost & (c < slot.best));
            let unless_b = if lost { DIRTY } else { slot.partner };
            slot.partner = if to_b { b } else { unless_b };
            slot.best = slot.best.min(c);
            self.touched[xi] |= slot.best < limit;
        }
        self.slots[b as usize] = Slot { best: best_b, partner: partner_b, blocked: 0 };
        if best_b < limit {
            self.touched[b as usize] = true;
        }
    }

    /// Sweeps at `limit` until a sweep collapses nothing or the mesh is down to `stop_faces`;
    /// returns whether it stopped for the face count, and the collapses done.
    /// `try_collapse(engine, u, v)` returns `(removed, kept)` when it collapsed `u`–`v`.
    pub fn run_level(
        &mut self,
        engine: &mut Engine,
        limit: f64,
        stop_faces: usize,
        try_collapse: impl Fn(&mut Engine, u32, u32) -> Option<(u32, u32)>,
    ) -> (bool, usize) {
        let limit = self.internal(limit);
        let mut total = 0;
        self.level += 1;
        let mut first = true;
        loop {
            let mut collapsed = 0usize;
            // The first walk visits every vertex with an edge below the limit; later ones the
            // vertices touched since that still have one, in id order (a scan of the flags:
            // cheaper than sorting the list of touched vertices). Both lists are compacted
            // without branches: whether a vertex is in is a coin toss the branch predictor would
            // lose half the time. (A vertex that drops below the limit during a walk waits for
            // the next one.)
            let mut walk = std::mem::take(&mut self.walk);
            let n = engine.vertex_slots();
            walk.clear();
            walk.resize(n, 0);
            let mut k = 0;
            let level = self.level;
            let wanted =
                |v: usize, slot: &Slot| (slot.best < limit) & (slot.blocked != level) & engine.is_alive(v as u32);
            if first {
                for (v, slot) in self.slots.iter().enumerate() {
                    walk[k] = v as u32;
                    k += wanted(v, slot) as usize;
                }
                self.touched.fill(false);
            } else {
                for (v, (t, slot)) in self.touched.iter_mut().zip(&self.slots).enumerate() {
                    walk[k] = v as u32;
                    k += (std::mem::take(t) & wanted(v, slot)) as usize;
                }
            }
            walk.truncate(k);
            first = false;
            for &v in &walk {
                let vi = v as usize;
                let slot = self.slots[vi];
                // `best` is exact for a clean vertex and a lower bound for a dirty one.
                if slot.best >= limit || slot.blocked == self.level || !engine.is_alive(v) {
                    continue;
                }
                // A clean vertex knows its cheapest edge: try that one first.
                let mut refused = NONE;
                if slot.partner < DIRTY && engine.is_alive(slot.partner) {
                    refused = slot.partner;
                    if let Some((removed, kept)) = try_collapse(engine, v, slot.partner) {
                        collapsed += 1;
                        self.after_collapse(engine, removed, kept, limit);
                        if engine.live_faces <= stop_faces {
                            self.walk = walk;
                            return (true, total + collapsed);
                        }
                        continue;
                    }
                }
                self.evaluate(engine, v, limit);
                if self.cands.is_empty() {
                    continue;
                }
                // Cheapest first (ties by id); the mesh has not changed since `refused` was
                // refused, so it is skipped. The cheapest usually collapses: sort only if not.
                let order = |x: &(f64, u32), y: &(f64, u32)| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1));
                let cheapest = self.cands.iter().copied().min_by(order).map(|c| c.1).expect("not empty");
                let mut done = None;
                if cheapest != refused {
                    done = try_collapse(engine, v, cheapest);
                }
                if done.is_none() && self.cands.len() > 1 {
                    self.cands.sort_unstable_by(order);
                    for i in 1..self.cands.len() {
                        let w = self.cands[i].1;
                        if w == refused {
                            continue;
                        }
                        if let Some(kept) = try_collapse(engine, v, w) {
                            done = Some(kept);
                            break;
                        }
                    }
                }
                match done {
                    Some((removed, kept)) => {
                        collapsed += 1;
                        self.after_collapse(engine, removed, kept, limit);
                        if engine.live_faces <= stop_faces {
                            self.walk = walk;
                            return (true, total + collapsed);
                        }
                    }
                    None => self.slots[vi].blocked = self.level,
                }
            }
            self.walk = walk;
            total += collapsed;
            if collapsed == 0 {
                return (false, total);
            }
        }
    }
}
