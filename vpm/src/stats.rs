//! Counters of the tree's work, with the `stats` feature (diagnostics only: the nodes are built
//! without it). [`take`] returns and clears them.
//!
//! The direct kernel counts its blocks of [`crate::kernel::LANES_F32`] sources by whether any
//! lane lies within the single-precision cut (ρ ≤ 7: the Gaussian branch) and its pairs by
//! distance in cores; the traversal counts each target group's local-expansion cells and
//! point-expanded (cell, target) pairs.

use std::sync::atomic::{AtomicU64, Ordering};

/// Pair distances counted, in cores ρ = r/σ.
pub const RHO_BINS: [f64; 4] = [7.0, 9.0, 12.0, 15.0];

/// What [`take`] returns.
#[derive(Debug, Clone, Copy, Default)]
pub struct Counts {
    /// Direct blocks without (`far_blocks`) and with (`near_blocks`) a lane within ρ ≤ 7.
    pub far_blocks: u64,
    pub near_blocks: u64,
    /// Pairs of the direct blocks within each of [`RHO_BINS`].
    pub within: [u64; 4],
    /// Cells entering a local expansion (M2L), (cell, target) pairs expanded at the target
    /// (M2P), target groups.
    pub m2l: u64,
    pub m2p: u64,
    pub groups: u64,
}

static C: [AtomicU64; 9] = [const { AtomicU64::new(0) }; 9];

pub(crate) fn block(near: bool, within: [u64; 4]) {
    C[near as usize].fetch_add(1, Ordering::Relaxed);
    for (i, w) in within.iter().enumerate() {
        C[2 + i].fetch_add(*w, Ordering::Relaxed);
    }
}

/// A target cell's local-expansion cells; at a group (`leaf`) its point-expanded pairs too.
pub(crate) fn group(m2l: usize, m2p: usize, leaf: bool) {
    C[6].fetch_add(m2l as u64, Ordering::Relaxed);
    if leaf {
        C[7].fetch_add(m2p as u64, Ordering::Relaxed);
        C[8].fetch_add(1, Ordering::Relaxed);
    }
}

/// The counts since the last call.
pub fn take() -> Counts {
    let v: Vec<u64> = C.iter().map(|c| c.swap(0, Ordering::Relaxed)).collect();
    Counts {
        far_blocks: v[0],
        near_blocks: v[1],
        within: [v[2], v[3], v[4], v[5]],
        m2l: v[6],
        m2p: v[7],
        groups: v[8],
    }
}
