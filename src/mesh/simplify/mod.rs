//! Simplification (paper §II-C): edge-length vertex merging, a target face count, and
//! Garland–Heckbert quadric edge collapse.
//!
//! Both methods run on one engine (the `collapse` module): edges are taken cheapest first from a bucketed
//! priority queue (exact up to 0.8% of the cost) and collapsed one at a time, each checked by the
//! same guards against the mesh as it is at that moment. A collapse is refused when it would
//! - break the link condition (the end points share a neighbour that is not across a face of the
//!   edge; this is what keeps the surface a manifold and closed meshes closed),
//! - make an edge used by three or more faces, or two faces with the same three points,
//! - turn a face normal by more than `max_normal_change_deg` (90°: flip the face),
//! - leave a changed face degenerate under the repair classifier ([`crate::mesh::repair::classify`]),
//! - pinch the border (two border vertices joined by an interior edge), or, with `keep_boundary`,
//!   move or remove a border vertex.
//!
//! A border vertex merged with an interior one stays where it is, two border vertices merge along
//! their border edge, so border vertices stay on the border. The merged point is the point of the
//! edge with the least quadric error for `merge` (the paper took the midpoint, which is what this
//! gives on flat ground) and the quadric-optimal point for `qem` (the edge's best point when the
//! optimum is ill defined or far away).
//!
//! - **merge** with a threshold: every edge shorter than the threshold, shortest first, until none
//!   is left except those a guard refused; then sweeps over the remaining short edges repeat until
//!   one collapses nothing, so at the end each edge shorter than the threshold is one the guards
//!   refuse in the final mesh (their number is `refused_collapses`).
//! - **merge** with a target face count: the same ordered run with no threshold, stopped at the
//!   target; the threshold found is the lower cost bound of the queue there (every edge shorter
//!   than it has been collapsed or refused), and the sweeps at that threshold follow.
//! - **qem**: quadrics of the faces (area-weighted) plus border planes, the cost of an edge is the
//!   error at its placed point, stopped at the target face count (each collapse removes one or two
//!   faces, so it lands on the target or one below).
//!
//! A large input (over [`BlockOptions::min_faces`] faces) first runs block rounds
//! (the `blocks` module): the mesh is cut into cache-sized spatial blocks whose seam points are frozen,
//! every block runs the same sweep levels up to the round's cap on its own engine, all blocks at
//! once, and the pieces are stitched back with their quadrics; the next round cuts elsewhere.
//! One engine over the whole (by then small) mesh does the rest as described above.
//!
//! Deterministic: the same input and options give the same output (blocks are independent and
//! stitched in order, whatever the thread count).

mod blocks;
mod collapse;
pub mod hausdorff;
mod quadric;
mod sweep;

pub use collapse::RefusalCounts;

use crate::error::{Error, Result};
use crate::mesh::repair::{count_degenerate, repair, DegenerateOptions, RepairOptions};
use crate::mesh::topology::analyze;
use crate::mesh::Mesh;
use blocks::{block_rounds, BlockSettings};
use collapse::{prepare, Engine, FaceOrder, Guards, Placement};
use rayon::prelude::*;
use serde::Serialize;
use std::time::Instant;
use sweep::{SweepCost, Sweeper};

/// Prints `label` and the seconds since `since` to stderr when the environment variable
/// `EDGELIT_TRACE_SIMPLIFY` is set: the phase timings behind the figures of the benchmarks.
pub(crate) fn trace(label: std::fmt::Arguments, since: Instant) {
    static ON: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    if *ON.get_or_init(|| std::env::var_os("EDGELIT_TRACE_SIMPLIFY").is_some()) {
        eprintln!("simplify trace: {label} {:.4} s", since.elapsed().as_secs_f64());
    }
}

/// The simplification method.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// The paper's edge-length vertex merging.
    Merge,
    /// Garland–Heckbert quadric edge collapse.
    Qem,
}

impl Method {
    /// `"merge"` or `"qem"`.
    pub fn name(self) -> &'static str {
        match self {
            Method::Merge => "merge",
            Method::Qem => "qem",
        }
    }
}

/// When to stop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Goal {
    /// Merge every edge shorter than this many mm (merge only).
    EdgeThreshold(f64),
    /// Stop at this many faces.
    TargetFaces(usize),
}

/// Options of [`simplify`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimplifyOptions {
    /// The method.
    pub method: Method,
    /// When to stop.
    pub goal: Goal,
    /// Border vertices neither move nor disappear.
    pub keep_boundary: bool,
    /// Largest turn of a face normal a collapse may cause, degrees (the guard: 90).
    pub max_normal_change_deg: f64,
    /// Changed faces must not be degenerate under these thresholds (the repair defaults).
    pub degenerate: DegenerateOptions,
    /// Weight of the border-preserving planes in the quadrics, relative to face planes of the same
    /// size (a border edge of length l adds a plane of weight `boundary_weight · l²`).
    pub boundary_weight: f64,
    /// When and how the bulk runs in parallel blocks (see [`BlockOptions`]).
    pub blocks: BlockOptions,
}

/// The block rounds of a large input (see the `blocks` module): a speed setting that changes
/// the order of the collapses only within the sweep's approximation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BlockOptions {
    /// Inputs with more faces than this run block rounds first.
    pub min_faces: usize,
    /// Points per block (about 2 MB of engine each: a core's L2 cache).
    pub vertices: usize,
    /// The rounds end at this many faces; one engine does the rest.
    pub stop_faces: usize,
}

impl Default for BlockOptions {
    fn default() -> Self {
        Self { min_faces: 150_000, vertices: 8192, stop_faces: 100_000 }
    }
}

impl SimplifyOptions {
    /// Defaults for `method` and `goal`: 90° normal guard, repair's degenerate thresholds, border
    /// weight 10, borders free to slide along themselves.
    pub fn new(method: Method, goal: Goal) -> Self {
        Self {
            method,
            goal,
            keep_boundary: false,
            max_normal_change_deg: 90.0,
            degenerate: DegenerateOptions::default(),
            boundary_weight: 10.0,
            blocks: BlockOptions::default(),
        }
    }
}

impl SimplifyOptions {
    /// Checks the options on their own (before any mesh is read). Errors are input errors
    /// (exit 2) naming the flag: a threshold that is not a number above 0, a threshold with qem, a
    /// target below [`MIN_TARGET_FACES`], a normal guard outside (0°, 180°].
    pub fn validate(&self) -> Result<()> {
        match self.goal {
            Goal::EdgeThreshold(t) => {
                if !t.is_finite() || t <= 0.0 {
                    return Err(Error::input(format!("--edge-threshold must be a number above 0 mm, got {t}")));
                }
                if self.method == Method::Qem {
                    return Err(Error::input("--method qem needs --target-faces, not --edge-threshold"));
                }
            }
            Goal::TargetFaces(n) if n < MIN_TARGET_FACES => {
                return Err(Error::input(format!(
                    "--target-faces must be at least {MIN_TARGET_FACES} (a tetrahedron), got {n}"
                )));
            }
            Goal::TargetFaces(_) => {}
        }
        if !(self.max_normal_change_deg > 0.0 && self.max_normal_change_deg <= 180.0) {
            return Err(Error::input(format!(
                "max normal change must be in (0, 180] degrees, got {}",
                self.max_normal_change_deg
            )));
        }
        if !(self.boundary_weight.is_finite() && self.boundary_weight >= 0.0) {
            return Err(Error::input(format!("boundary weight must be a number >= 0, got {}", self.boundary_weight)));
        }
        Ok(())
    }
}

/// The smallest target face count accepted (a tetrahedron, the smallest closed mesh).
pub const MIN_TARGET_FACES: usize = 4;

/// What [`simplify`] did. Field names are JSON keys of `edgelit simplify --json`.
#[derive(Debug, Clone, Serialize)]
pub struct SimplifyReport {
    /// `"merge"` or `"qem"`.
    pub method: Method,
    /// Faces given to the simplifier.
    pub faces_in: usize,
    /// Faces in the result.
    pub faces_out: usize,
    /// Points referenced by faces, before.
    pub vertices_in: usize,
    /// Points in the result.
    pub vertices_out: usize,
    /// The edge-length threshold used or found, mm (`None` for qem).
    pub threshold_mm: Option<f64>,
    /// merge: edges shorter than the threshold left in the result, each refused by a guard in the
    /// final mesh. qem: candidate collapses the guards refused during the run.
    pub refused_collapses: usize,
    /// The refusals behind `refused_collapses`, by guard.
    pub refused_by: RefusalCounts,
    /// Collapses performed.
    pub collapses: usize,
    /// Rounds of parallel blocks before the single engine (0 for small inputs; see
    /// [`BlockOptions`]).
    pub block_rounds: usize,
    /// Whether the goal was met (the target count within tolerance; always true for a threshold).
    pub goal_met: bool,
    /// The target was not below the input's face count, so nothing was done.
    pub no_op: bool,
    /// Edge-connected pieces before and after.
    pub components_in: usize,
    /// Edge-connected pieces after (never more than before).
    pub components_out: usize,
    /// Edges used by three or more faces in the result.
    pub nonmanifold_edges_out: usize,
    /// Degenerate faces the final check found and repaired (0 unless a guard has a hole).
    pub degenerate_fixed: usize,
    /// Wall time of the simplification, seconds.
    pub seconds: f64,
}

/// Relative tolerance of a merge target count (the threshold search lands within ±5%).
pub const MERGE_TARGET_TOLERANCE: f64 = 0.05;
/// Relative tolerance of a qem target count.
pub const QEM_TARGET_TOLERANCE: f64 = 0.01;

/// Simplifies `mesh` (which should be repaired first, see [`crate::mesh::repair::repair`]).
///
/// Errors (input kind, exit 2): a threshold that is not a number above 0, a threshold with qem,
/// a target below [`MIN_TARGET_FACES`]. A target at or above the input's face count is a no-op:
/// the mesh is returned unchanged with `no_op` set.
///
/// Postconditions: no degenerate face under `options.degenerate`, no edge used by three or more
/// faces unless the input had them there, no more components than the input.
pub fn simplify(mesh: &Mesh, options: &SimplifyOptions) -> Result<(Mesh, SimplifyReport)> {
    let start = Instant::now();
    options.validate()?;
    let faces_in = mesh.faces.len();
    let vertices_in = count_referenced(mesh);
    let guards = Guards {
        keep_boundary: options.keep_boundary,
        min_normal_cos: options.max_normal_change_deg.to_radians().cos(),
        degenerate: options.degenerate,
    };
    let placement = match options.method {
        Method::Merge => Placement::QuadricOnEdge,
        Method::Qem => Placement::QuadricOptimal,
    };
    let no_op = matches!(options.goal, Goal::TargetFaces(n) if n >= faces_in);
    let engine = (!no_op).then(|| {
        // A large input is cut into blocks right away; its faces come grouped for the first round.
        let face_order = if faces_in > options.blocks.min_faces {
            FaceOrder::Blocks(options.blocks.vertices)
        } else {
            FaceOrder::SmallestPoint
        };
        let all_used = vertices_in == mesh.points.len();
        let (parts, origin, pieces) = prepare(mesh, options.boundary_weight, all_used, face_order);
        trace(format_args!("prepared"), start);
        let (parts, rounds) = if parts.faces.len() > options.blocks.min_faces {
            let (cost, final_limit, stop_faces, floor_faces) = match options.goal {
                Goal::EdgeThreshold(t) => (SweepCost::Length, t, options.blocks.stop_faces, 0),
                Goal::TargetFaces(n) => {
                    let cost = if options.method == Method::Merge { SweepCost::Length } else { SweepCost::Quadric };
                    let floor = n.saturating_mul(HANDOFF_FACTOR);
                    (cost, f64::INFINITY, options.blocks.stop_faces.max(2 * floor), floor)
                }
            };
            let settings = BlockSettings {
                vertices: options.blocks.vertices,
                stop_faces,
                floor_faces,
                final_limit,
                cost,
                guards,
                placement,
            };
            block_rounds(parts, origin, &settings, bulk_levels)
        } else {
            (parts, Default::default())
        };
        trace(format_args!("block rounds done, {} faces left", parts.faces.len()), start);
        let mut engine = Engine::from_parts(parts, origin, guards, placement);
        engine.collapses = rounds.collapses;
        engine.refused = rounds.refused;
        (engine, rounds.rounds, pieces)
    });
    let Some((mut engine, block_rounds, pieces)) = engine else {
        let topology_in = analyze(mesh);
        let report = SimplifyReport {
            method: options.method,
            faces_in,
            faces_out: faces_in,
            vertices_in,
            vertices_out: vertices_in,
            threshold_mm: None,
            refused_collapses: 0,
            refused_by: RefusalCounts::default(),
            collapses: 0,
            block_rounds: 0,
            goal_met: true,
            no_op: true,
            components_in: topology_in.components,
            components_out: topology_in.components,
            nonmanifold_edges_out: topology_in.nonmanifold_edges,
            degenerate_fixed: 0,
            seconds: start.elapsed().as_secs_f64(),
        };
        return Ok((mesh.clone(), report));
    };
    // The single engine runs on one thread: the input's pieces are counted beside it.
    let finish = |engine: &mut Engine| match (options.method, options.goal) {
        (Method::Merge, Goal::EdgeThreshold(t)) => {
            bulk_levels(engine, SweepCost::Length, t, 0);
            let refused = merge_sweeps(engine, t);
            (Some(t), refused, true)
        }
        (Method::Merge, Goal::TargetFaces(n)) => {
            let t0 = Instant::now();
            bulk_levels(engine, SweepCost::Length, f64::INFINITY, n.saturating_mul(HANDOFF_FACTOR));
            trace(format_args!("final: bulk levels, {} faces", engine.live_faces), t0);
            let t = merge_to_target(engine, n);
            trace(format_args!("final: queue to the target"), t0);
            let refused = merge_sweeps(engine, t);
            trace(format_args!("final: sweeps at the threshold"), t0);
            let met = (engine.live_faces as f64 - n as f64).abs() <= MERGE_TARGET_TOLERANCE * n as f64;
            (Some(t), refused, met)
        }
        (Method::Qem, Goal::TargetFaces(n)) => {
            bulk_levels(engine, SweepCost::Quadric, f64::INFINITY, n.saturating_mul(HANDOFF_FACTOR));
            qem_to_target(engine, n);
            let met = (engine.live_faces as f64 - n as f64).abs() <= QEM_TARGET_TOLERANCE * n as f64;
            (None, engine.refused.total(), met)
        }
        (Method::Qem, Goal::EdgeThreshold(_)) => unreachable!("rejected above"),
    };
    let ((threshold_mm, refused_collapses, goal_met), components_in) =
        rayon::join(|| finish(&mut engine), || pieces.count());
    engine.components_in = components_in;
    trace(format_args!("final engine done"), start);
    let mut out = engine.to_mesh();
    // The guards keep every changed face non-degenerate; check anyway and repair what slipped by.
    let degenerate = count_degenerate(&out, &options.degenerate).total();
    if degenerate > 0 {
        repair(&mut out, &RepairOptions { degenerate: options.degenerate, min_component_faces: 0 });
    }
    let topology_out = analyze(&out);
    let report = SimplifyReport {
        method: options.method,
        faces_in,
        faces_out: out.faces.len(),
        vertices_in,
        vertices_out: out.points.len(),
        threshold_mm,
        refused_collapses,
        refused_by: engine.refused,
        collapses: engine.collapses,
        block_rounds,
        goal_met,
        no_op: false,
        components_in: engine.components_in,
        components_out: topology_out.components,
        nonmanifold_edges_out: topology_out.nonmanifold_edges,
        degenerate_fixed: degenerate,
        seconds: start.elapsed().as_secs_f64(),
    };
    Ok((out, report))
}

/// The bulk phase hands over to the priority queue at this many times the target face count.
const HANDOFF_FACTOR: usize = 2;

/// Cost levels of the bulk phase: merge lengths rise by 2^(1/4) a level (levels at 2^(k/4) mm,
/// the same for every input and threshold), quadric errors (which grow about as a length to the
/// fourth power) by 2.
const LENGTH_LEVEL_RATIO: f64 = 1.189_207_115_002_721;
const QUADRIC_LEVEL_RATIO: f64 = 2.0;

/// The bulk phase (see [`sweep`]): levels of rising cost up to `final_limit` (the last level is
/// exactly it), stopping early once the mesh is down to `stop_faces`.
fn bulk_levels(engine: &mut Engine, cost: SweepCost, final_limit: f64, stop_faces: usize) {
    if engine.live_faces <= stop_faces {
        return;
    }
    let mut sweeper = Sweeper::new(engine, cost);
    let mut minima = sweeper.evaluate_all(engine);
    if minima.is_empty() {
        return;
    }
    let (mut limit, ratio) = match cost {
        SweepCost::Length => {
            let shortest = minima.iter().copied().fold(f64::INFINITY, f64::min).max(1e-9);
            // The first level 2^(k/4) mm above the shortest edge.
            (2f64.powf(((shortest.log2() * 4.0).floor() + 1.0) / 4.0), LENGTH_LEVEL_RATIO)
        }
        SweepCost::Quadric => {
            let mid = minima.len() / 2;
            let median = *minima.select_nth_unstable_by(mid, f64::total_cmp).1;
            ((median / 1024.0).max(f64::MIN_POSITIVE), QUADRIC_LEVEL_RATIO)
        }
    };
    let mut idle_levels = 0;
    loop {
        let level = limit.min(final_limit);
        let (stopped, collapses) = sweeper.run_level(engine, level, stop_faces, try_collapse_pair);
        if stopped || level >= final_limit {
            return;
        }
        idle_levels = if collapses == 0 { idle_levels + 1 } else { 0 };
        if idle_levels > 64 {
            return;
        }
        limit *= ratio;
    }
}

/// Points referenced by at least one face.
fn count_referenced(mesh: &Mesh) -> usize {
    use std::sync::atomic::{AtomicBool, Ordering::Relaxed};
    let used: Vec<AtomicBool> = (0..mesh.points.len()).into_par_iter().map(|_| AtomicBool::new(false)).collect();
    mesh.faces.par_iter().with_min_len(1 << 14).for_each(|f| {
        for &v in f {
            used[v as usize].store(true, Relaxed);
        }
    });
    used.par_iter().filter(|u| u.load(Relaxed)).count()
}

/// Queues every edge shorter than `threshold` (all edges for infinity), keyed by length.
fn seed_by_length(engine: &mut Engine, threshold: f64) {
    let edges = engine.edges();
    let keyed: Vec<(f64, u32, u32)> =
        edges.par_iter().map(|&(u, v)| (engine.edge_length(u, v), u, v)).filter(|&(l, _, _)| l < threshold).collect();
    for (l, u, v) in keyed {
        let e = engine.entry(u, v);
        engine.push(l, e);
    }
}

/// Tries to collapse `u`–`v`; on success returns the merged vertex.
fn try_collapse(engine: &mut Engine, u: u32, v: u32) -> Option<u32> {
    try_collapse_pair(engine, u, v).map(|(_, kept)| kept)
}

/// Tries to collapse `u`–`v`; on success returns `(removed, kept)`.
fn try_collapse_pair(engine: &mut Engine, u: u32, v: u32) -> Option<(u32, u32)> {
    let plan = match engine.place(u, v) {
        Ok((plan, _)) => plan,
        Err(r) => {
            engine.count_refusal(r);
            return None;
        }
    };
    match engine.check(&plan) {
        Ok(Some(checked)) => Some((plan.remove, engine.apply(checked))),
        Ok(None) => None,
        Err(r) => {
            engine.count_refusal(r);
            None
        }
    }
}

/// Re-queues the edges around `b` shorter than `threshold`, keyed by length.
fn requeue_by_length(engine: &mut Engine, b: u32, threshold: f64, scratch: &mut Vec<u32>) {
    scratch.clear();
    scratch.extend_from_slice(engine.merged_neighbours());
    for &x in scratch.iter() {
        let l = engine.edge_length(b, x);
        if l < threshold {
            let e = engine.entry(b, x);
            engine.push(l, e);
        }
    }
}

/// Collapses queued edges shortest first while they are shorter than `threshold` and the mesh has
/// more than `min_faces` faces.
fn drain_by_length(engine: &mut Engine, threshold: f64, min_faces: usize) {
    let mut scratch = Vec::new();
    while engine.live_faces > min_faces {
        if engine.peek_bound() >= threshold {
            break;
        }
        let Some((_, e)) = engine.pop() else { break };
        if !engine.is_current(&e) || engine.edge_length(e.u, e.v) >= threshold {
            continue;
        }
        if let Some(b) = try_collapse(engine, e.u, e.v) {
            requeue_by_length(engine, b, threshold, &mut scratch);
        }
    }
}

/// The target run of merge: shortest first with no threshold until `target` faces; returns the
/// threshold reached (see the module docs).
fn merge_to_target(engine: &mut Engine, target: usize) -> f64 {
    seed_by_length(engine, f64::INFINITY);
    drain_by_length(engine, f64::INFINITY, target);
    let bound = engine.peek_bound();
    engine.clear_queue();
    if bound.is_finite() {
        bound
    } else {
        // The queue ran dry before the target: every edge was refused; use the longest edge left
        // plus a hair so the sweeps below confirm that.
        engine.edges().iter().map(|&(u, v)| engine.edge_length(u, v)).fold(0.0, f64::max) * (1.0 + 1e-9) + 1e-9
    }
}

/// Sweeps at `threshold` until one collapses nothing; returns the edges shorter than the
/// threshold left (all refused by a guard in the final mesh). `engine.refused` then holds the
/// refusals of that last sweep, one per remaining short edge.
fn merge_sweeps(engine: &mut Engine, threshold: f64) -> usize {
    loop {
        let before = engine.collapses;
        engine.refused = RefusalCounts::default();
        seed_by_length(engine, threshold);
        drain_by_length(engine, threshold, 0);
        engine.clear_queue();
        if engine.collapses == before {
            return engine.refused.total();
        }
    }
}

/// Queues every edge with its quadric cost.
fn seed_by_quadric(engine: &mut Engine) {
    let edges = engine.edges();
    let keyed: Vec<(f64, u32, u32)> =
        edges.par_iter().filter_map(|&(u, v)| engine.place(u, v).ok().map(|(_, c)| (c, u, v))).collect();
    for (c, u, v) in keyed {
        let e = engine.entry(u, v);
        engine.push(c, e);
    }
}

/// Garland–Heckbert: cheapest collapse first until `target` faces or nothing is left to try.
fn qem_to_target(engine: &mut Engine, target: usize) {
    seed_by_quadric(engine);
    let mut scratch = Vec::new();
    while engine.live_faces > target {
        let Some((_, e)) = engine.pop() else { break };
        if !engine.is_current(&e) {
            continue;
        }
        if let Some(b) = try_collapse(engine, e.u, e.v) {
            scratch.clear();
            scratch.extend_from_slice(engine.merged_neighbours());
            // Start every neighbour's quadric load at once (they are the cache misses here).
            for &x in scratch.iter() {
                engine.prefetch_vertex(x);
            }
            for &x in scratch.iter() {
                if let Ok((_, c)) = engine.place(b, x) {
                    let e = engine.entry(b, x);
                    engine.push(c, e);
                }
            }
        }
    }
    engine.clear_queue();
}

#[cfg(test)]
mod tests;
