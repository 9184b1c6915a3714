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

/// Per-vertex cache of the cheapest incident edge.
pub(super) struct Sweeper {
    cost: SweepCost,
    /// Cost of the cheapest edge of each vertex: exact when not dirty, a lower bound when dirty.
    best: Vec<f64>,
    /// The other end of that edge (valid when not dirty).
    partner: Vec<u32>,
    dirty: Vec<bool>,
    /// The level at which every edge of the vertex below the limit was refused (0: none), until
    /// its neighbourhood changes.
    blocked: Vec<u32>,
    level: u32,
    nbrs: Vec<u32>,
    cands: Vec<(f64, u32)>,
    /// Vertices whose neighbourhood changed in the current walk: the next walk of the level
    /// visits only these.
    touched: Vec<bool>,
    walk: Vec<u32>,
}

impl Sweeper {
    /// A sweeper over every vertex of `engine`, all of them still to be evaluated.
    pub fn new(engine: &Engine, cost: SweepCost) -> Self {
        let n = engine.vertex_slots();
        Self {
            cost,
            best: vec![f64::INFINITY; n],
            partner: vec![u32::MAX; n],
            dirty: vec![true; n],
            blocked: vec![0; n],
            level: 0,
            nbrs: Vec::new(),
            cands: Vec::new(),
            touched: vec![false; n],
            walk: Vec::new(),
        }
    }

    #[inline]
    fn edge_cost(&self, engine: &Engine, u: u32, v: u32) -> f64 {
        // A frozen end (a block's seam point) never collapses here: its edges are out of reach.
        if engine.is_frozen(u) || engine.is_frozen(v) {
            return f64::INFINITY;
        }
        match self.cost {
            SweepCost::Length => engine.edge_length(u, v),
            SweepCost::Quadric => engine.place(u, v).map(|(_, c)| c).unwrap_or(f64::INFINITY),
        }
    }

    /// Recomputes the cheapest edge of `v` and leaves every edge below `limit` in `cands`.
    fn evaluate(&mut self, engine: &mut Engine, v: u32, limit: f64) {
        let mut nbrs = std::mem::take(&mut self.nbrs);
        engine.neighbours(v, &mut nbrs);
        self.cands.clear();
        let (mut best, mut partner) = (f64::INFINITY, u32::MAX);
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
        self.best[v as usize] = best;
        self.partner[v as usize] = partner;
        self.dirty[v as usize] = false;
    }

    /// Evaluates every edge once (from its lower end, through the vertex → face lists) and
    /// caches each vertex's cheapest; returns the finite per-vertex minima (used to pick the
    /// first level).
    pub fn evaluate_all(&mut self, engine: &mut Engine) -> Vec<f64> {
        let mut nbrs = std::mem::take(&mut self.nbrs);
        for v in 0..engine.vertex_slots() as u32 {
            if !engine.is_alive(v) || engine.is_frozen(v) {
                continue;
            }
            if self.cost == SweepCost::Length {
                // Lengths are cheap: take every edge to a higher neighbour straight from the fan.
                // An interior edge comes up twice with the same cost and the second time changes
                // nothing (the minimum is strict), so this is the order of the distinct
                // neighbours without their marks.
                for f in engine.fan_faces(v) {
                    for w in f.into_iter().filter(|&w| w > v) {
                        self.offer(engine, v, w);
                    }
                }
            } else {
                engine.neighbours(v, &mut nbrs);
                for &w in nbrs.iter().filter(|&&w| w > v) {
                    self.offer(engine, v, w);
                }
            }
        }
        self.nbrs = nbrs;
        self.dirty.fill(false);
        self.best.iter().copied().filter(|c| c.is_finite()).collect()
    }

    /// Edge `v`–`w` as a candidate for the cheapest edge of both ends.
    #[inline]
    fn offer(&mut self, engine: &Engine, v: u32, w: u32) {
        if engine.is_frozen(w) {
            return;
        }
        let c = self.edge_cost(engine, v, w);
        for (x, y) in [(v, w), (w, v)] {
            if c < self.best[x as usize] {
                self.best[x as usize] = c;
                self.partner[x as usize] = y;
            }
        }
    }

    /// After a collapse that kept `b` and removed `a`: only the edges around `b` changed. Their
    /// costs are computed once, giving `b`'s cheapest edge exactly and updating each neighbour's.
    /// A neighbour whose cheapest edge went to `a` or `b` keeps a lower bound (its other edges
    /// cost at least its old minimum) and is marked dirty: it is evaluated again only when a
    /// level reaches that bound.
    fn after_collapse(&mut self, engine: &mut Engine, a: u32, b: u32) {
        let mut nbrs = std::mem::take(&mut self.nbrs);
        nbrs.clear();
        nbrs.extend_from_slice(engine.merged_neighbours());
        let (mut best_b, mut partner_b) = (f64::INFINITY, u32::MAX);
        for &x in &nbrs {
            let xi = x as usize;
            let c = self.edge_cost(engine, x, b);
            if c < best_b {
                best_b = c;
                partner_b = x;
            }
            self.blocked[xi] = 0;
            self.touched[xi] = true;
            if self.dirty[xi] || self.partner[xi] == a || self.partner[xi] == b {
                if c <= self.best[xi] && !self.dirty[xi] {
                    // The new edge is at most the old minimum, which bounds all the others.
                    self.partner[xi] = b;
                } else {
                    self.dirty[xi] = true;
                }
                self.best[xi] = self.best[xi].min(c);
            } else if c < self.best[xi] {
                self.best[xi] = c;
                self.partner[xi] = b;
            }
        }
        let bi = b as usize;
        self.best[bi] = best_b;
        self.partner[bi] = partner_b;
        self.dirty[bi] = false;
        self.blocked[bi] = 0;
        self.touched[bi] = true;
        self.nbrs = nbrs;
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
        let mut total = 0;
        self.level += 1;
        let mut first = true;
        loop {
            let mut collapsed = 0usize;
            // The first walk visits every vertex; later ones the vertices touched since, in id
            // order (a scan of the flags: cheaper than sorting the list of touched vertices).
            let mut walk = std::mem::take(&mut self.walk);
            walk.clear();
            if first {
                walk.extend(0..engine.vertex_slots() as u32);
                self.touched.fill(false);
            } else {
                for (v, t) in self.touched.iter_mut().enumerate() {
                    if std::mem::take(t) {
                        walk.push(v as u32);
                    }
                }
            }
            first = false;
            for &v in &walk {
                let vi = v as usize;
                if !engine.is_alive(v) || self.blocked[vi] == self.level {
                    continue;
                }
                // `best` is exact for a clean vertex and a lower bound for a dirty one.
                if self.best[vi] >= limit {
                    continue;
                }
                // A clean vertex knows its cheapest edge: try that one first.
                let mut refused = u32::MAX;
                if !self.dirty[vi] && engine.is_alive(self.partner[vi]) {
                    refused = self.partner[vi];
                    if let Some((removed, kept)) = try_collapse(engine, v, self.partner[vi]) {
                        collapsed += 1;
                        self.after_collapse(engine, removed, kept);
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
                        self.after_collapse(engine, removed, kept);
                        if engine.live_faces <= stop_faces {
                            self.walk = walk;
                            return (true, total + collapsed);
                        }
                    }
                    None => self.blocked[vi] = self.level,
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
