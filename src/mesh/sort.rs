//! Linear-time sorting helpers shared by the mesh stages.

use rayon::prelude::*;

/// A stable counting sort of the indices `0..len` by their key `key(i)` (below `n_keys`):
/// `(start, order)`, the indices with key `k` being `order[start[k]..start[k + 1]]` in
/// increasing order. Linear, in parallel: every thread counts and places one stretch of the
/// keys, each stretch's places per key following the earlier stretches'.
pub fn counting_order(n_keys: usize, len: usize, key: impl Fn(usize) -> u32 + Sync) -> (Vec<u32>, Vec<u32>) {
    use std::sync::atomic::{AtomicU32, Ordering::Relaxed};
    let parts = rayon::current_num_threads().clamp(1, 8);
    let stretch = len.div_ceil(parts).max(1);
    let stretches = len.div_ceil(stretch);
    // Per stretch: how many of its keys are k.
    let mut counts: Vec<Vec<u32>> = (0..stretches)
        .into_par_iter()
        .map(|t| {
            let mut c = vec![0u32; n_keys];
            for i in t * stretch..((t + 1) * stretch).min(len) {
                c[key(i) as usize] += 1;
            }
            c
        })
        .collect();
    // start[k], and each stretch's first place for key k (in place of its count).
    let mut start = vec![0u32; n_keys + 1];
    let mut next = 0u32;
    for k in 0..n_keys {
        start[k] = next;
        for c in counts.iter_mut() {
            let here = c[k];
            c[k] = next;
            next += here;
        }
    }
    start[n_keys] = next;
    // Every place is written by exactly one stretch; relaxed atomic stores are plain stores.
    let order: Vec<AtomicU32> = (0..len).into_par_iter().map(|_| AtomicU32::new(0)).collect();
    counts.par_iter_mut().enumerate().for_each(|(t, place)| {
        for i in t * stretch..((t + 1) * stretch).min(len) {
            let p = &mut place[key(i) as usize];
            order[*p as usize].store(i as u32, Relaxed);
            *p += 1;
        }
    });
    (start, order.into_iter().map(AtomicU32::into_inner).collect())
}
