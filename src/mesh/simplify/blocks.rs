//! Block rounds: the bulk of a large reduction, done in cache-sized spatial blocks, in parallel.
//!
//! One engine over a 2-million-face scan keeps about 300 MB of adjacency, positions and quadrics,
//! and every collapse of the sweep then waits on memory. Most of the collapses of a 100× reduction
//! are small and local, so this phase cuts the mesh into blocks of [`BlockSettings::vertices`]
//! consecutive points in a Morton order (a compact piece of space each, whose engine fits in a
//! core's L2 cache) and runs the sweep on every block at once, one engine per block.
//!
//! A face with points in two blocks is a seam face: it belongs to no block, and its points are
//! frozen there (no collapse may move or remove them). A collapse of two unfrozen points touches
//! only faces all of whose points are in its block, so each block engine sees the whole
//! neighbourhood of every collapse it does and its guards are exact. The blocks are stitched back
//! together after each round with the seam faces, and the next round cuts the (smaller) mesh
//! along other seams: the Morton grid is shifted and the blocks are larger in space, so points
//! frozen in one round are free in the next. The engine after the rounds sees no frozen point.
//!
//! Every block of a round runs the same cost levels up to the same cap (a quantile of the
//! current edge costs, never above the goal's limit), so the order across the whole mesh is the
//! sweep's order up to the cap of the round; quadrics travel with their points, so the final
//! engine continues where the blocks stopped.

use super::collapse::{
    block_label, grouped_by_block, morton_order, Engine, Guards, Parts, Placement, RefusalCounts, VERTEX_FROZEN,
};
use super::sweep::SweepCost;
use crate::mesh::sort::counting_order;
use glam::DVec3;
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, Ordering::Relaxed};

/// What the rounds aim at.
#[derive(Debug, Clone, Copy)]
pub(super) struct BlockSettings {
    /// Points per block (the last block of a round takes the rest).
    pub vertices: usize,
    /// The rounds end once the mesh has at most this many faces.
    pub stop_faces: usize,
    /// No round takes the mesh below about this many faces (each block stops at its share).
    pub floor_faces: usize,
    /// No cost level goes above this (the merge threshold; infinity for a target).
    pub final_limit: f64,
    /// The cost of an edge.
    pub cost: SweepCost,
    /// The guards of the engines.
    pub guards: Guards,
    /// Where merged points go.
    pub placement: Placement,
}

/// What the rounds did.
#[derive(Debug, Clone, Default)]
pub(super) struct RoundsOutcome {
    /// Collapses over all blocks and rounds.
    pub collapses: usize,
    /// Refusals over all blocks and rounds.
    pub refused: RefusalCounts,
    /// Rounds run.
    pub rounds: usize,
}

/// The sweep of one block engine: levels up to `limit`, stopping at `stop_faces` faces.
pub(super) type BulkFn = fn(&mut Engine, SweepCost, f64, usize);

/// Quantile of the sampled edge costs that caps a round's levels.
const CAP_QUANTILE: f64 = 0.8;
const CAP_QUANTILE_QUADRIC: f64 = 0.8;
/// About this many edges are sampled to pick a round's cap.
const CAP_SAMPLE_EDGES: usize = 60_000;
/// The first round of qem merges, shortest first, the edges shorter than this quantile of the
/// edge lengths (quadric placement as ever), and the quadric order takes over from the second
/// round. A raw scan's shortest edges are scanner noise whose collapse costs next to nothing in
/// any order; taking them by length skips a quadric solve per neighbour per collapse. Measured
/// at 20,000 faces it is also slightly closer to the scan: Hausdorff 0.148 against 0.165 mm on
/// igea, 0.277 against 0.331 mm on armadillo, 4.96 against 4.96 mm on the Buddha.
const SHORT_FIRST_QUANTILE: f64 = 0.3;
/// A round that removes less than this share of the faces ends the rounds.
const MIN_ROUND_GAIN: f64 = 0.05;

/// Runs block rounds on `parts` until the mesh is down to `settings.stop_faces` or a round gains
/// little; returns the mesh for the final engine (nothing frozen) and what was done.
pub(super) fn block_rounds(
    mut parts: Parts,
    origin: DVec3,
    settings: &BlockSettings,
    bulk: BulkFn,
) -> (Parts, RoundsOutcome) {
    let mut outcome = RoundsOutcome::default();
    while parts.faces.len() > settings.stop_faces {
        let t0 = std::time::Instant::now();
        let faces_before = parts.faces.len();
        // The first round of qem takes the shortest edges by length (see `SHORT_FIRST_QUANTILE`).
        let short_first = outcome.rounds == 0 && settings.cost == SweepCost::Quadric;
        let (cost, cap) = if short_first {
            (SweepCost::Length, round_cap_at(&parts, SweepCost::Length, SHORT_FIRST_QUANTILE))
        } else {
            (settings.cost, round_cap(&parts, settings.cost).min(settings.final_limit))
        };
        if cap.is_nan() || cap <= 0.0 {
            break;
        }
        if outcome.rounds > 0 {
            parts = reordered(parts, settings.vertices, outcome.rounds);
        }
        outcome.rounds += 1;
        parts = one_round(parts, origin, &BlockSettings { cost, ..*settings }, cap, bulk, &mut outcome);
        super::trace(
            format_args!("round {} (cap {cap:.4}): {faces_before} -> {} faces", outcome.rounds, parts.faces.len()),
            t0,
        );
        let gain = 1.0 - parts.faces.len() as f64 / faces_before as f64;
        if gain < MIN_ROUND_GAIN && cap >= settings.final_limit {
            break;
        }
        if gain < MIN_ROUND_GAIN * 0.2 {
            break;
        }
    }
    (parts, outcome)
}

/// The cap of a round: the [`CAP_QUANTILE`] of the costs of a sample of edges (every k-th face's
/// three edges), rounded up to a level of the sweep's length ladder for lengths.
fn round_cap(parts: &Parts, cost: SweepCost) -> f64 {
    let quantile = if cost == SweepCost::Length { CAP_QUANTILE } else { CAP_QUANTILE_QUADRIC };
    round_cap_at(parts, cost, quantile)
}

/// The cap at `quantile` of the sampled edge costs (see [`round_cap`]).
fn round_cap_at(parts: &Parts, cost: SweepCost, quantile: f64) -> f64 {
    let stride = (parts.faces.len() * 3 / CAP_SAMPLE_EDGES).max(1);
    let mut costs: Vec<f64> = parts
        .faces
        .par_iter()
        .step_by(stride)
        .flat_map_iter(|f| {
            (0..3).map(move |k| {
                let (u, v) = (f[k] as usize, f[(k + 1) % 3] as usize);
                let (pu, pv) = (parts.pos[u], parts.pos[v]);
                match cost {
                    SweepCost::Length => (pu - pv).length(),
                    SweepCost::Quadric => {
                        let q = parts.quadrics[u].sum(&parts.quadrics[v]);
                        q.eval(q.best_on_segment(pu, pv))
                    }
                }
            })
        })
        .collect();
    if costs.is_empty() {
        return 0.0;
    }
    let k = ((costs.len() as f64 * quantile) as usize).min(costs.len() - 1);
    let q = *costs.select_nth_unstable_by(k, f64::total_cmp).1;
    match cost {
        SweepCost::Length => 2f64.powf((q.max(1e-9).log2() * 4.0).ceil() / 4.0),
        SweepCost::Quadric => q,
    }
}

/// `parts` renumbered along a Morton curve whose grid is shifted by a fraction of a block's
/// extent (different for every round), faces grouped as the round cuts them (see
/// [`grouped_by_block`]), so the round needs no sort.
fn reordered(parts: Parts, block_vertices: usize, round: usize) -> Parts {
    let n = parts.pos.len();
    let empty = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
    let (lo, hi) = parts
        .pos
        .par_iter()
        .with_min_len(1 << 14)
        .fold(|| empty, |(l, h), p| (l.min(*p), h.max(*p)))
        .reduce(|| empty, |(l0, h0), (l1, h1)| (l0.min(l1), h0.max(h1)));
    let size = (hi - lo).max_element().max(1e-9);
    // Blocks are octree cells of about this size; shift the grid by a fraction of one.
    let blocks = (n / block_vertices.max(1)).max(1) as f64;
    let cell = size / blocks.cbrt().max(1.0);
    let frac = (round as f64 * 0.618_033_988_75).fract();
    let shift = DVec3::new(frac, (frac + 0.33).fract(), (frac + 0.67).fract()) * cell;
    let scale = 1023.0 / (size + cell);
    let (order, rank) = morton_order(n, |i| {
        let q = ((parts.pos[i] - lo + shift) * scale).clamp(DVec3::ZERO, DVec3::splat(1023.0));
        [q.x as u32, q.y as u32, q.z as u32]
    });
    Parts {
        pos: order.par_iter().map(|&i| parts.pos[i as usize]).collect(),
        quadrics: order.par_iter().map(|&i| parts.quadrics[i as usize]).collect(),
        flags: order.par_iter().map(|&i| parts.flags[i as usize]).collect(),
        faces: grouped_by_block(&parts.faces, &rank, block_vertices, n),
    }
}

/// One round: split, sweep every block up to `cap`, stitch.
fn one_round(
    parts: Parts,
    origin: DVec3,
    settings: &BlockSettings,
    cap: f64,
    bulk: BulkFn,
    outcome: &mut RoundsOutcome,
) -> Parts {
    let n = parts.pos.len();
    let bsize = settings.vertices.max(1);
    let nblocks = n.div_ceil(bsize).max(1);
    // Faces grouped by block (a stable counting sort; the seam faces are the last group), and
    // the points of seam faces frozen. The first round's faces come grouped already.
    let labels: Vec<u32> = parts.faces.par_iter().map(|f| block_label(f, bsize, nblocks)).collect();
    let (offsets, order) = if labels.par_windows(2).all(|w| w[0] <= w[1]) {
        let mut offsets = vec![0u32; nblocks + 2];
        for b in 0..=nblocks {
            offsets[b + 1] = offsets[b] + labels[offsets[b] as usize..].partition_point(|&l| l as usize == b) as u32;
        }
        (offsets, (0..labels.len() as u32).collect())
    } else {
        counting_order(nblocks + 1, labels.len(), |i| labels[i])
    };
    let frozen: Vec<AtomicBool> = (0..n).into_par_iter().map(|_| AtomicBool::new(false)).collect();
    let seam_range = offsets[nblocks] as usize..offsets[nblocks + 1] as usize;
    let seam_faces: Vec<[u32; 3]> = order[seam_range]
        .par_iter()
        .map(|&i| {
            let f = parts.faces[i as usize];
            for v in f {
                frozen[v as usize].store(true, Relaxed);
            }
            f
        })
        .collect();
    let frozen: Vec<bool> = frozen.into_iter().map(AtomicBool::into_inner).collect();
    drop(labels);
    let offsets: Vec<usize> = offsets.iter().map(|&o| o as usize).collect();
    let ratio = (settings.floor_faces as f64 / parts.faces.len() as f64).min(1.0);
    // Every block at once, each with its own engine.
    let results: Vec<(Parts, Vec<u32>, usize, RefusalCounts)> = (0..nblocks)
        .into_par_iter()
        .map(|b| {
            let range = b * bsize..((b + 1) * bsize).min(n);
            let local = Parts {
                pos: parts.pos[range.clone()].to_vec(),
                faces: order[offsets[b]..offsets[b + 1]]
                    .iter()
                    .map(|&i| parts.faces[i as usize].map(|v| v - range.start as u32))
                    .collect(),
                quadrics: parts.quadrics[range.clone()].to_vec(),
                flags: parts.flags[range.clone()]
                    .iter()
                    .zip(&frozen[range.clone()])
                    .map(|(&f, &z)| if z { f | VERTEX_FROZEN } else { f })
                    .collect(),
            };
            let local_faces = local.faces.len();
            let mut engine = Engine::from_parts(local, origin, settings.guards, settings.placement);
            if local_faces > 0 {
                let stop = (local_faces as f64 * ratio).ceil() as usize;
                bulk(&mut engine, settings.cost, cap, stop);
            }
            let (kept, map) = engine.survivors();
            (kept, map, engine.collapses, engine.refused)
        })
        .collect();
    drop(order);
    // Stitch: block survivors in block order, then the seam faces through the new ids.
    let mut base = Vec::with_capacity(nblocks);
    let mut total = 0usize;
    for (kept, _, collapses, refused) in &results {
        base.push(total);
        total += kept.pos.len();
        outcome.collapses += collapses;
        outcome.refused.add(refused);
    }
    let mut new_id = vec![u32::MAX; n];
    new_id.par_chunks_mut(bsize).zip(results.par_iter().zip(&base)).for_each(|(ids, ((_, map, _, _), &b0))| {
        for (id, &m) in ids.iter_mut().zip(map) {
            if m != u32::MAX {
                *id = m + b0 as u32;
            }
        }
    });
    // Each block's survivors go to their place in the output, all blocks at once.
    let block_faces: usize = results.iter().map(|r| r.0.faces.len()).sum();
    let mut out = Parts {
        pos: (0..total).into_par_iter().map(|_| DVec3::ZERO).collect(),
        quadrics: (0..total).into_par_iter().map(|_| Default::default()).collect(),
        flags: vec![0; total],
        faces: (0..block_faces + seam_faces.len()).into_par_iter().map(|_| [0; 3]).collect(),
    };
    let (block_part, seam_part) = out.faces.split_at_mut(block_faces);
    let mut pos: &mut [DVec3] = &mut out.pos;
    let mut quadrics: &mut [_] = &mut out.quadrics;
    let mut flags: &mut [u8] = &mut out.flags;
    let mut faces: &mut [[u32; 3]] = block_part;
    let mut shares = Vec::with_capacity(nblocks);
    for (r, &b0) in results.iter().zip(&base) {
        let k = r.0.pos.len();
        let (p, rest) = std::mem::take(&mut pos).split_at_mut(k);
        pos = rest;
        let (q, rest) = std::mem::take(&mut quadrics).split_at_mut(k);
        quadrics = rest;
        let (fl, rest) = std::mem::take(&mut flags).split_at_mut(k);
        flags = rest;
        let (fs, rest) = std::mem::take(&mut faces).split_at_mut(r.0.faces.len());
        faces = rest;
        shares.push((r, b0 as u32, p, q, fl, fs));
    }
    shares.into_par_iter().for_each(|(r, b0, p, q, fl, fs)| {
        p.copy_from_slice(&r.0.pos);
        q.copy_from_slice(&r.0.quadrics);
        fl.copy_from_slice(&r.0.flags);
        for (out, f) in fs.iter_mut().zip(&r.0.faces) {
            *out = f.map(|v| v + b0);
        }
    });
    seam_part.par_iter_mut().zip(&seam_faces).for_each(|(out, f)| *out = f.map(|v| new_id[v as usize]));
    debug_assert!(out.faces.iter().all(|f| f.iter().all(|&v| (v as usize) < total)));
    out
}
