//! Treecode for the velocity and velocity gradient of N particles in O(N log N): a binary tree
//! over the sources with Cartesian multipoles of order p, a binary tree over the targets, and a
//! traversal of the one against the other (far cells enter the local expansion of the largest
//! target cell they are far enough from), near field by the vectorised direct kernel.
//!
//! Expansion (Taylor of the vector potential ψ = Σ_p G(x − x_p)·α_p, G = 1/(4π|R|), about the
//! cell centre c; u = ∇ × ψ gives eq. 6 with the singular kernel, eq. 7):
//!   ψ_n(x) = (1/4π)·Σ_k a_k(R)·M_{k,n},  R = x − c,  M_{k,n} = Σ_p (x_p − c)^k·α_{p,n},
//! with a_k(R) = (1/k!)·∂_y^k |x − y|^(−1) at y = c, from the recurrence (Duan & Krasny 2001)
//!   |k|·R²·a_k = (2|k| − 1)·Σ_i R_i·a_{k−e_i} − (|k| − 1)·Σ_i a_{k−2e_i},  a_0 = 1/|R|,
//! and ∂_m a_k = −(k_m + 1)·a_{k+e_m}. Hence u_i = Σ_j a_j·U_{j,i} and ∂_l u_i = Σ_j a_j·W_{j,il},
//!   U_{j,i} = −(1/4π)·Σ_{m,n} ε_imn·j_m·M_{j−e_m,n},
//!   W_{j,il} = (1/4π)·Σ_{m,n} ε_imn·j_m·(j_l − δ_ml)·M_{j−e_m−e_l,n},
//! precomputed per cell, the moments of a leaf from its sources and of every other cell by
//! shifting its children's (M2M). The traversal starts with the root of each tree; a source
//! cell beyond the Gaussian cores of a target cell of radius r_g at centre distance d
//! (d − r_g − r_c > 6σ_max: the regularisation is 1 to 1e-7 there)
//! - enters the target cell's local expansion (`local.rs`: one M2L per pair of cells, evaluated
//!   at every target of the target cell) when r_c + r_g < 0.8·θ·d ([`LOCAL_THETA`]) and it holds
//!   at least [`M2L_MIN`] sources;
//! - else, at an internal target cell, is handed to its children if it is a leaf or no larger
//!   than the target cell, and is opened otherwise;
//! - else, at a target leaf (a *group*), is expanded at each target (M2P) when r_c < θ·(d − r_g)
//!   (every target sees it under θ) and it holds at least [`M2P_MIN`] sources, or is opened;
//!   source leaves (and accepted cells of fewer sources) are summed directly.
//!
//! A target's field is its group's direct sum (all near leaves' sources gathered relative to
//! the group's centre, one pass per target) and M2P sums, then one local expansion: the
//! group's own far cells' plus its parent's, moved to the group's centre (L2L), which holds
//! the grandparent's and so on up to the root. The trees bisect each cell at the median along
//! its bounding box's longest side (an octree's cells over a wake, a sheet of particles, were
//! mostly near-empty, so that the direct sums ran on a few sources per call) and expand about
//! the box's middle. Measured on the X-HALE wake (benches/xhale_step.rs' field, θ = 0.4, one
//! thread, callgrind): 1.16e9 instructions against 2.04e9 for the octrees with one traversal per
//! target group, at a smaller error (u 1.6e-5 against 2.6e-5, ∇u 1.3e-5 against 1.9e-5); with
//! the kernel's fewer spills 0.99e9, with the median by selection (not sorting) 0.96e9, with the
//! L2L 0.88e9, with the gathered near field 0.87e9 and its leaves of 64 sources and groups of
//! 128 targets 0.82e9 (error u 2.9e-5, ∇u 2.7e-5), with point expansions only of cells of 512
//! sources or more ([`M2P_MIN`]) 0.805e9 (u 3.6e-6, ∇u 3.1e-6); with the kernel's f32 cut at
//! ρ = 7, a vectorised gather, the M2L to total order 6 (`local.rs`) and a cheaper build 0.673e9
//! (u 4.3e-6, ∇u 4.2e-6).
//!
//! Growth (benches/particles.rs, θ = 0.4, 2 threads): on a wake that lengthens at fixed spacing
//! and core, as a shedding propeller's does, the time grows ×6.0 from N = 10⁴ to 5·10⁴ and ×4.1
//! from 5·10⁴ to 2·10⁵ (N log N: 5.87 and 4.51); in a fixed cylinder whose spacing and cores
//! shrink with N, ×11.3 and ×5.6, because the pairs within the cores per particle rise there.
//!
//! Each target's sum runs in a fixed order: results are bit-identical run to run.

use super::kernel::{fma, p2p_leaf_f32, Soa, SoaSources};
use super::local::{Graded, LocalExpansion};
use super::{Induced, Sources};
use rayon::prelude::*;
use std::sync::OnceLock;

/// Most sources per leaf. On the X-HALE wake (see the module doc; θ = 0.4, the near field
/// gathered per group) 64 sources per leaf and 128 targets per group cost 0.821e9 instructions;
/// 32 and 128 0.852e9, 64 and 64 0.842e9, 64 and 256 0.876e9, 128 and 128 0.858e9, 32 and 64
/// 0.876e9, 128 and 64 0.871e9, 64 and 32 0.968e9. The random field's error is the same with
/// 64 and 128 (benches/particles.rs, ∇u ≤ 5.0e-5).
const LEAF: usize = 64;
/// Most targets per group (a leaf of the target tree). 64, not the 128 the instruction counts
/// above favour: on the full X-HALE model's field (step 249 of u13-6000.aero-gyro at the full
/// settings: 30 913 particles among 110 949 sources, θ = 0.5) the sum took 125–128 against
/// 139–152 ms (fastest of 7, three alternated runs), error u 3.7e-5 and ∇u 5.6e-5 against 4.2e-5
/// and 5.3e-5 (relative RMS to the direct sum); over 250 coupled steps the propeller node's median step
/// was 363 and 398 against 386 and 428 ms. On the propeller benchmark's smaller field the two
/// are alike (step 57–65 against 58–68 ms, error 1.4e-5 against 1.0e-5).
const GROUP: usize = 64;
const MAX_DEPTH: usize = 40;
/// Multipole order p.
pub const ORDER: usize = 4;
/// A cell is expanded only beyond this many σ_max from every target.
const GAUSS_CUTOFF: f64 = 6.0;
/// Target lanes of the vectorised expansion.
const TL: usize = 8;

/// Multi-indices |k| ≤ p + 2 in graded order and the recurrence's links.
struct MultiIndex {
    /// Count with |k| ≤ p, ≤ p + 1, ≤ p + 2.
    n_m: usize,
    n_u: usize,
    n_a: usize,
    /// The multi-indices, the recurrence's links and the monomials' (absent links point at
    /// the zero slot n_a).
    graded: Graded,
    /// The linear map from a cell's moments to its U and W coefficients, as terms
    /// `out[o] += c·m[s]` in the order they are summed (`m` flattened as 3·index + n, with a
    /// zero slot at 3·n_m for moments that do not exist).
    coef_terms: Vec<(u32, u32, f64)>,
    /// The terms of U alone (out < 3·n_u), in the same order.
    u_terms: Vec<(u32, u32, f64)>,
    /// The moment shift (M2M) from a child's centre to its parent's: for each k (|k| ≤ p),
    /// terms (j, k − j, C(k, j)) over j ≤ k, C the product of the binomial coefficients.
    shift_terms: Vec<Vec<(u32, u32, f64)>>,
}

impl MultiIndex {
    fn get() -> &'static MultiIndex {
        static MI: OnceLock<MultiIndex> = OnceLock::new();
        MI.get_or_init(|| MultiIndex::new(ORDER))
    }
    fn new(p: usize) -> MultiIndex {
        let graded = Graded::new(p + 2);
        let mut mi = MultiIndex {
            n_m: graded.counts[p],
            n_u: graded.counts[p + 1],
            n_a: graded.k.len(),
            graded,
            coef_terms: Vec::new(),
            u_terms: Vec::new(),
            shift_terms: Vec::new(),
        };
        mi.coef_terms = mi.coef_map();
        let n_u3 = 3 * mi.n_u as u32;
        mi.u_terms = mi
            .coef_terms
            .iter()
            .copied()
            .filter(|t| t.0 < n_u3)
            .collect();
        mi.shift_terms = mi.shift_map();
        mi
    }

    /// (x_p − c)^k = Σ_{j ≤ k} C(k, j)·(x_p − c′)^j·(c′ − c)^(k−j): a parent's moment about c is
    /// the sum over its children of Σ_j C(k, j)·d^(k−j)·M_j(child about c′), d = c′ − c.
    fn shift_map(&self) -> Vec<Vec<(u32, u32, f64)>> {
        let binom = |n: usize, r: usize| -> f64 {
            (0..r).fold(1.0, |b, i| b * (n - i) as f64 / (i + 1) as f64)
        };
        (0..self.n_m)
            .map(|ki| {
                let k = self.graded.k[ki];
                let mut terms = Vec::new();
                for ji in 0..self.n_m {
                    let j = self.graded.k[ji];
                    if (0..3).any(|i| j[i] > k[i]) {
                        continue;
                    }
                    let rest = [k[0] - j[0], k[1] - j[1], k[2] - j[2]];
                    let ri = self
                        .index(rest)
                        .expect("k − j is a multi-index of lower order");
                    let c = (0..3).map(|i| binom(k[i], j[i])).product::<f64>();
                    terms.push((ji as u32, ri as u32, c));
                }
                terms
            })
            .collect()
    }

    /// The terms of U_{j,i} = −(1/4π)·Σ ε_imn·j_m·M_{j−e_m,n} and
    /// W_{j,il} = (1/4π)·Σ ε_imn·j_m·(j_l − δ_ml)·M_{j−e_m−e_l,n}, in the summation order of
    /// the loops below (so that every coefficient is summed in a fixed order).
    fn coef_map(&self) -> Vec<(u32, u32, f64)> {
        let inv4pi = 1.0 / (4.0 * std::f64::consts::PI);
        let eps = |i: usize, m: usize, n: usize| -> f64 {
            match (i, m, n) {
                (0, 1, 2) | (1, 2, 0) | (2, 0, 1) => 1.0,
                (0, 2, 1) | (1, 0, 2) | (2, 1, 0) => -1.0,
                _ => 0.0,
            }
        };
        let zero = 3 * self.n_m;
        let slot = |q: [isize; 3], n: usize| -> usize {
            if q.iter().any(|&v| v < 0) {
                return zero;
            }
            match self.index([q[0] as usize, q[1] as usize, q[2] as usize]) {
                Some(i) if i < self.n_m => 3 * i + n,
                _ => zero,
            }
        };
        let mut terms = Vec::new();
        for j in 0..self.n_a {
            let k = self.graded.k[j];
            let ki = [k[0] as isize, k[1] as isize, k[2] as isize];
            for i in 0..3 {
                for mm in 0..3 {
                    for n in 0..3 {
                        let e = eps(i, mm, n);
                        if e == 0.0 || k[mm] == 0 {
                            continue;
                        }
                        let mut q = ki;
                        q[mm] -= 1;
                        let c = inv4pi * e * k[mm] as f64;
                        if j < self.n_u {
                            // out −= c·M: the same value as out += (−c)·M.
                            terms.push(((3 * j + i) as u32, slot(q, n) as u32, -c));
                        }
                        for l in 0..3 {
                            let jl = k[l] as f64 - if l == mm { 1.0 } else { 0.0 };
                            if jl <= 0.0 {
                                continue;
                            }
                            let mut q2 = q;
                            q2[l] -= 1;
                            let o = 3 * self.n_u + 9 * j + 3 * i + l;
                            terms.push((o as u32, slot(q2, n) as u32, c * jl));
                        }
                    }
                }
            }
        }
        terms
    }
    fn index(&self, q: [usize; 3]) -> Option<usize> {
        self.graded.index(q)
    }
}

#[derive(Debug, Clone)]
struct Cell {
    center: [f64; 3],
    /// Largest distance of a point from `center`.
    radius: f64,
    sigma_max: f64,
    start: usize,
    end: usize,
    children: Vec<usize>,
}

/// A binary tree over points by median bisection along the longest side of each cell's
/// bounding box: leaves of LEAF/2 to LEAF points (a multiple of eight on the left of every
/// split), centres at the boxes' middles.
fn kdtree(x: &[[f64; 3]], leaf: usize) -> (Vec<Cell>, Vec<usize>) {
    let n = x.len();
    let mut idx: Vec<usize> = (0..n).collect();
    let mut cells = if n > 0 {
        bisect(&mut idx, 0, x, leaf, 0)
    } else {
        Vec::new()
    };
    cells.par_iter_mut().for_each(|c| {
        let r2 = idx[c.start..c.end].iter().fold(0.0f64, |m, &i| {
            let d = [
                x[i][0] - c.center[0],
                x[i][1] - c.center[1],
                x[i][2] - c.center[2],
            ];
            m.max(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
        });
        c.radius = r2.sqrt();
    });
    (cells, idx)
}

fn bounds(x: &[[f64; 3]], idx: &[usize]) -> ([f64; 3], [f64; 3]) {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for &i in idx {
        for k in 0..3 {
            lo[k] = lo[k].min(x[i][k]);
            hi[k] = hi[k].max(x[i][k]);
        }
    }
    (lo, hi)
}

/// Cells of more points than this split their halves in parallel (the same cells in the same
/// order as one thread's). With the radii found in parallel too, the X-HALE wake's tree sum
/// (benches/xhale_step.rs, fastest of 25) took 37.3–40.7 against 40.5–43.1 ms (four
/// alternated runs).
const PAR_SPLIT: usize = 4096;

/// The cells of the points `idx` (the tree's order from `start`), parents first: each cell is
/// followed by its first child's subtree, then its second's. Returns them with indices from 0.
fn bisect(idx: &mut [usize], start: usize, x: &[[f64; 3]], leaf: usize, depth: usize) -> Vec<Cell> {
    let n = idx.len();
    let (lo, hi) = bounds(x, idx);
    let mut cells = vec![Cell {
        center: [
            0.5 * (lo[0] + hi[0]),
            0.5 * (lo[1] + hi[1]),
            0.5 * (lo[2] + hi[2]),
        ],
        radius: 0.0,
        sigma_max: 0.0,
        start,
        end: start + n,
        children: Vec::new(),
    }];
    if n <= leaf || depth >= MAX_DEPTH {
        return cells;
    }
    let axis = (0..3)
        .max_by(|&a, &b| (hi[a] - lo[a]).total_cmp(&(hi[b] - lo[b])))
        .unwrap_or(0);
    let half = ((n / 2).div_ceil(8) * 8).min(n - 1);
    // Partitioned about the median of (coordinate, index), compared as integers (the
    // coordinate's bits made monotone, f64::total_cmp's order): the halves, and the order, are
    // functions of the input alone.
    let mut keys: Vec<(i64, usize)> = idx
        .iter()
        .map(|&i| {
            let b = x[i][axis].to_bits() as i64;
            (b ^ (((b >> 63) as u64) >> 1) as i64, i)
        })
        .collect();
    keys.select_nth_unstable(half);
    for (slot, (_, i)) in idx.iter_mut().zip(keys) {
        *slot = i;
    }
    let (l, r) = idx.split_at_mut(half);
    let (left, right) = if n > PAR_SPLIT {
        rayon::join(
            || bisect(l, start, x, leaf, depth + 1),
            || bisect(r, start + half, x, leaf, depth + 1),
        )
    } else {
        (
            bisect(l, start, x, leaf, depth + 1),
            bisect(r, start + half, x, leaf, depth + 1),
        )
    };
    let (a, b) = (1, 1 + left.len());
    cells[0].children = vec![a, b];
    for (base, sub) in [(a, left), (b, right)] {
        cells.extend(sub.into_iter().map(|mut c| {
            for ch in c.children.iter_mut() {
                *ch += base;
            }
            c
        }));
    }
    cells
}

/// A binary tree over a set of sources with their multipole coefficients.
#[derive(Debug, Clone)]
pub struct Tree {
    cells: Vec<Cell>,
    /// The sources in tree order (leaves tile it: each source is in exactly one, in order).
    soa: SoaSources,
    /// Per cell: U (n_u × 3) then, for cells of at least [`M2P_MIN`] sources, W (n_a × 9), see
    /// the module doc.
    coef: Vec<Vec<f64>>,
    /// Opening angle θ.
    pub theta: f64,
}

impl Tree {
    /// Build the tree over `src` with opening angle `theta`.
    pub fn build(src: Sources<'_>, theta: f64) -> Tree {
        Self::build_soa(SoaSources::new(src), theta)
    }

    /// Build the tree over sources already in structure-of-arrays form.
    pub fn build_soa(src: SoaSources, theta: f64) -> Tree {
        let (mut cells, idx) = kdtree(&src.points(), LEAF);
        let soa = src.permute(&idx);
        for c in cells.iter_mut() {
            c.sigma_max = soa.is[c.start..c.end]
                .iter()
                .fold(0.0f64, |m, is| m.max(1.0 / is));
        }
        // Moments: a leaf's from its sources, every other cell's by shifting its children's
        // (cells are stored parents first, so in reverse order children come first).
        let mut moments: Vec<Vec<f64>> = cells
            .par_iter()
            .map(|c| {
                if c.children.is_empty() {
                    leaf_moments(c, &soa)
                } else {
                    Vec::new()
                }
            })
            .collect();
        for ci in (0..cells.len()).rev() {
            if !cells[ci].children.is_empty() {
                moments[ci] = shifted_moments(&cells, &moments, ci);
            }
        }
        // W (the gradient's point expansion) only where an M2P may use it.
        let coef: Vec<Vec<f64>> = moments
            .par_iter()
            .zip(&cells)
            .map(|(m, c)| moment_coef(m, c.end - c.start >= M2P_MIN))
            .collect();
        Tree {
            cells,
            soa,
            coef,
            theta,
        }
    }

    /// The radii of the tree's leaves, in tree order (diagnostics).
    #[cfg(feature = "stats")]
    pub fn leaf_radii(&self) -> Vec<f64> {
        self.cells
            .iter()
            .filter(|c| c.children.is_empty())
            .map(|c| c.radius)
            .collect()
    }

    /// Velocity and gradient at `x`.
    pub fn induced_at(&self, x: &[f64; 3]) -> Induced {
        self.induced(std::slice::from_ref(x))[0]
    }

    /// Velocity and gradient at every target: a traversal of a tree over the targets against
    /// the source tree (rayon over target subtrees).
    pub fn induced(&self, targets: &[[f64; 3]]) -> Vec<Induced> {
        let mut out = vec![Induced::default(); targets.len()];
        if self.cells.is_empty() || targets.is_empty() {
            return out;
        }
        let (tcells, tidx) = kdtree(targets, GROUP);
        let tt = TargetTree {
            cells: &tcells,
            idx: &tidx,
            x: targets,
        };
        let res = self.visit(&tt, 0, vec![0], None);
        for (start, r) in res {
            for (&i, v) in tidx[start..].iter().zip(r) {
                out[i] = v;
            }
        }
        out
    }

    /// The target cell `t` against the source cells `cand`, with the local expansion of its
    /// parent `above` (which holds all of its ancestors'): each candidate enters `t`'s local expansion, or is passed to `t`'s
    /// children, or is opened; at a leaf the rest is expanded at each target (M2P) or summed
    /// directly. Returns each leaf's first target (in tree order) and its fields.
    fn visit(
        &self,
        tt: &TargetTree<'_>,
        t: usize,
        cand: Vec<usize>,
        above: Option<&LocalExpansion>,
    ) -> Vec<(usize, Vec<Induced>)> {
        let g = &tt.cells[t];
        let leaf = g.children.is_empty();
        let mut near = Vec::new();
        let mut far = Vec::new();
        let mut local = Vec::new();
        let mut pass = Vec::new();
        let mut stack: Vec<usize> = cand.into_iter().rev().collect();
        while let Some(c) = stack.pop() {
            let cell = &self.cells[c];
            let d = dist(&cell.center, &g.center);
            let dt = d - g.radius;
            let beyond_cores = dt - cell.radius > GAUSS_CUTOFF * cell.sigma_max;
            let sources = cell.end - cell.start;
            if beyond_cores
                && cell.radius + g.radius < LOCAL_THETA * self.theta * d
                && sources >= M2L_MIN
            {
                local.push(c);
            } else if !leaf && (cell.children.is_empty() || cell.radius <= g.radius) {
                pass.push(c);
            } else if leaf
                && beyond_cores
                && dt > 0.0
                && cell.radius < self.theta * dt
                && sources >= M2P_MIN
            {
                far.push(c);
            } else if cell.children.is_empty() {
                // A leaf, or a far cell of few sources (≤ LEAF: a leaf too), summed directly.
                near.push(c);
            } else {
                // Reverse, so that children pop in their stored order.
                stack.extend(cell.children.iter().rev());
            }
        }
        #[cfg(feature = "stats")]
        crate::stats::group(local.len(), far.len() * (g.end - g.start), leaf);
        // This cell's local expansion: its parent's moved here (L2L), plus its own far cells.
        let mut own = above.map(|l| l.shifted(g.center));
        if !local.is_empty() {
            let n_u = MultiIndex::get().n_u;
            let cells: Vec<([f64; 3], &[f64])> = local
                .iter()
                .map(|&c| (self.cells[c].center, &self.coef[c][..3 * n_u]))
                .collect();
            own.get_or_insert_with(|| LocalExpansion::new(g.center))
                .add_cells(&cells);
        }
        if !leaf {
            let work = |&ch: &usize| self.visit(tt, ch, pass.clone(), own.as_ref());
            return if g.end - g.start > PAR_TARGETS {
                g.children.par_iter().flat_map_iter(work).collect()
            } else {
                g.children.iter().flat_map(work).collect()
            };
        }
        let pts: Vec<[f64; 3]> = tt.idx[g.start..g.end].iter().map(|&i| tt.x[i]).collect();
        let mut out = vec![Induced::default(); pts.len()];
        // The near leaves' sources in single precision relative to the group's centre (they
        // and the targets are within some tens of centimetres of it: separations to ~1e-7
        // relative; a target that is a source rounds as that source does, so that its self
        // term stays excluded), one direct sum per target over all of them.
        let n: usize = near
            .iter()
            .map(|&c| self.cells[c].end - self.cells[c].start)
            .sum();
        let mut buf = Soa::<f32>::with_capacity(n);
        for &c in &near {
            let cell = &self.cells[c];
            buf.push_relative(&self.soa, cell.start..cell.end, &g.center);
        }
        p2p_leaf_f32(&pts, &g.center, &buf, 0..n, &mut out);
        m2p(self, &far, &pts, &mut out);
        if let Some(l) = &own {
            l.evaluate(&pts, &mut out);
        }
        vec![(g.start, out)]
    }
}

/// The tree over the targets, and the targets.
struct TargetTree<'a> {
    cells: &'a [Cell],
    idx: &'a [usize],
    x: &'a [[f64; 3]],
}

/// Target cells of more targets than this visit their children in parallel.
const PAR_TARGETS: usize = 256;

/// Fewest sources for which a far cell is expanded at each target of a group (M2P): an
/// order-4 expansion with the gradient costs as much as some tens of direct interactions, and
/// with the local expansions of the target tree few cells are left to it. Measured on the
/// X-HALE wake (θ = 0.4, callgrind, one thread): 0.821e9 instructions from 128 sources (error
/// u 2.9e-5, ∇u 2.7e-5), 0.807e9 from 256 (7.1e-6, 3.2e-6), 0.805e9 from 512 (3.6e-6, 3.1e-6),
/// 0.813e9 with no M2P; the particles bench's random field (N = 2·10⁴): 3.66e9 from 128, 3.44e9
/// from 512, its gradient error 5.0e-5 and 6.5e-5 (N = 5·10⁴). With octrees and one level of
/// target groups 128 had been best (tree over direct time 0.89 with every far cell expanded,
/// 0.50 from 128, 0.61 from 256).
const M2P_MIN: usize = 512;

/// Fewest sources for which a far cell enters a local expansion. A small cell is admitted close
/// to a large target cell, where the local expansion is least accurate: before the traversal of
/// target cells (one level of groups, local order 3, criterion r_c + r_g < θ·d) the X-HALE
/// wake's gradient error was 2.2e-4 from 8 sources, 2.0e-4 from 16, 3.5e-5 from 32 (relative
/// RMS against the direct sum); with the criterion of [`LOCAL_THETA`] 16 sources saved nothing
/// (2.040e9 against 2.037e9 instructions) and let the random field's gradient error reach
/// 1.1e-4 (N = 5·10⁴). With the traversal: 16 sources 1.44e9 against 1.42e9 (octrees, 0.9·θ).
const M2L_MIN: usize = 32;

/// The local expansion's criterion r_c + r_g < LOCAL_THETA·θ·d. A target cell's radius r_g
/// now reaches that of the whole field, and the local expansion's error goes as (r_g/d)^(q+1)
/// for u and (r_g/d)^q for ∇u (`local.rs`): with local order 3 and factor 1 the random field's
/// gradient error (benches/particles.rs, θ = 0.4) reached 1.4e-4 at N = 5·10⁴, so the local
/// order is 4, where factor 1 gave 1.2e-4, 0.9 9.2e-5 and 0.8 4.9e-5 (N = 5·10⁴; 1.5e-5 at 10⁴).
/// On the X-HALE wake 0.8 cost 1.18e9 instructions and 0.9 1.10e9 (both with 0.02e9 of
/// instrumentation; with octrees: 0.75 1.63e9, 0.9 1.42e9).
const LOCAL_THETA: f64 = 0.8;

fn dist(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    let d = [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
}

/// A leaf's moments M_{k,n} = Σ_p (x_p − c)^k·α_{p,n}, |k| ≤ p, at 3·index(k) + n, with the
/// zero slot (3·n_m) the coefficient map points at.
fn leaf_moments(c: &Cell, s: &SoaSources) -> Vec<f64> {
    // Four sources at a time, one per lane (absent ones with zero strength); the lanes are
    // added in lane order at the end.
    const ML: usize = 4;
    let mi = MultiIndex::get();
    let mono = &mi.graded.mono[..mi.n_m];
    let mut acc = vec![[0.0f64; ML]; 3 * mi.n_m];
    let mut pw = vec![[0.0f64; ML]; mi.n_m];
    for first in (c.start..c.end).step_by(ML) {
        let mut d = [[0.0; ML]; 3];
        let mut a = [[0.0; ML]; 3];
        for (l, p) in (first..c.end.min(first + ML)).enumerate() {
            d[0][l] = s.x[p] - c.center[0];
            d[1][l] = s.y[p] - c.center[1];
            d[2][l] = s.z[p] - c.center[2];
            a[0][l] = s.ax[p];
            a[1][l] = s.ay[p];
            a[2][l] = s.az[p];
        }
        pw[0] = [1.0; ML];
        for (j, &(parent, i)) in mono.iter().enumerate().skip(1) {
            let (pp, di) = (pw[parent], d[i]);
            pw[j] = std::array::from_fn(|l| pp[l] * di[l]);
        }
        for (pj, mj) in pw.iter().zip(acc.chunks_exact_mut(3)) {
            for (mn, an) in mj.iter_mut().zip(&a) {
                for l in 0..ML {
                    mn[l] += pj[l] * an[l];
                }
            }
        }
    }
    let mut m: Vec<f64> = acc.iter().map(|v| (v[0] + v[1]) + (v[2] + v[3])).collect();
    m.push(0.0);
    m
}

/// d^k for |k| ≤ p (see [`Graded::mono`]).
fn powers(d: &[f64; 3], pw: &mut [f64]) {
    let mi = MultiIndex::get();
    pw[0] = 1.0;
    for (j, &(parent, i)) in mi.graded.mono[..mi.n_m].iter().enumerate().skip(1) {
        pw[j] = pw[parent] * d[i];
    }
}

/// Cell `ci`'s moments from its children's (M2M, see [`MultiIndex::shift_map`]).
fn shifted_moments(cells: &[Cell], moments: &[Vec<f64>], ci: usize) -> Vec<f64> {
    let mi = MultiIndex::get();
    let c = &cells[ci];
    let mut m = vec![0.0f64; 3 * mi.n_m + 1];
    let mut pw = vec![0.0f64; mi.n_m];
    for &ch in &c.children {
        let cc = &cells[ch].center;
        let d = [
            cc[0] - c.center[0],
            cc[1] - c.center[1],
            cc[2] - c.center[2],
        ];
        powers(&d, &mut pw);
        let mc = &moments[ch];
        for (k, terms) in mi.shift_terms.iter().enumerate() {
            for &(j, r, b) in terms {
                let f = b * pw[r as usize];
                for n in 0..3 {
                    m[3 * k + n] += f * mc[3 * j as usize + n];
                }
            }
        }
    }
    m
}

/// The cell's U and W coefficients from its moments M_{k,n}, |k| ≤ p.
fn moment_coef(m: &[f64], with_w: bool) -> Vec<f64> {
    let mi = MultiIndex::get();
    let (terms, n) = if with_w {
        (&mi.coef_terms, mi.n_u * 3 + mi.n_a * 9)
    } else {
        (&mi.u_terms, mi.n_u * 3)
    };
    let mut out = vec![0.0; n];
    for &(o, s, c) in terms {
        out[o as usize] += c * m[s as usize];
    }
    out
}

/// Far-field expansions of the cells `far` at the targets, eight targets at a time. The lane
/// loops work on whole `[f64; TL]` rows (copied in and out) so that they compile to vector
/// instructions.
#[inline(always)]
fn m2p_gen<const F: bool>(tree: &Tree, far: &[usize], pts: &[[f64; 3]], out: &mut [Induced]) {
    let mi = MultiIndex::get();
    let (na, nu) = (mi.n_a, mi.n_u);
    // a[na] stays zero: the recurrence's absent terms point there.
    let mut a = vec![[0.0f64; TL]; na + 1];
    for (tc, oc) in pts.chunks(TL).zip(out.chunks_mut(TL)) {
        let mut t = [[0.0; TL]; 3];
        for l in 0..TL {
            let p = tc[l.min(tc.len() - 1)];
            for i in 0..3 {
                t[i][l] = p[i];
            }
        }
        let mut acc = [[0.0f64; TL]; 12];
        for &c in far {
            let cell = &tree.cells[c];
            let (cu, cw) = tree.coef[c].split_at(3 * nu);
            let mut r = [[0.0; TL]; 3];
            for i in 0..3 {
                for l in 0..TL {
                    r[i][l] = t[i][l] - cell.center[i];
                }
            }
            mi.graded.derivatives::<F, TL>(&r, &mut a);
            for (j, k) in cu.chunks_exact(3).enumerate() {
                let aj = a[j];
                for i in 0..3 {
                    for l in 0..TL {
                        acc[i][l] = fma::<F>(k[i], aj[l], acc[i][l]);
                    }
                }
            }
            for (j, k) in cw.chunks_exact(9).enumerate() {
                let aj = a[j];
                for q in 0..9 {
                    for l in 0..TL {
                        acc[3 + q][l] = fma::<F>(k[q], aj[l], acc[3 + q][l]);
                    }
                }
            }
        }
        for (l, o) in oc.iter_mut().enumerate() {
            for i in 0..3 {
                o.u[i] += acc[i][l];
                for q in 0..3 {
                    o.grad[i][q] += acc[3 + 3 * i + q][l];
                }
            }
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx2,fma")]
unsafe fn m2p_avx512(tree: &Tree, far: &[usize], pts: &[[f64; 3]], out: &mut [Induced]) {
    m2p_gen::<true>(tree, far, pts, out)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn m2p_avx2(tree: &Tree, far: &[usize], pts: &[[f64; 3]], out: &mut [Induced]) {
    m2p_gen::<true>(tree, far, pts, out)
}

fn m2p(tree: &Tree, far: &[usize], pts: &[[f64; 3]], out: &mut [Induced]) {
    if far.is_empty() {
        return;
    }
    #[cfg(target_arch = "x86_64")]
    {
        if is_x86_feature_detected!("avx512f") && is_x86_feature_detected!("fma") {
            // SAFETY: the CPU has the features the function is compiled for.
            return unsafe { m2p_avx512(tree, far, pts, out) };
        }
        if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
            // SAFETY: as above.
            return unsafe { m2p_avx2(tree, far, pts, out) };
        }
    }
    #[cfg(target_arch = "aarch64")]
    {
        return m2p_gen::<true>(tree, far, pts, out);
    }
    #[allow(unreachable_code)]
    m2p_gen::<false>(tree, far, pts, out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::direct::induced_direct;

    /// The tree reproduces the direct sum: relative RMS error of u and ∇u below 1e-4 at θ = 0.25
    /// for 3000 particles of random strengths in a slab (goal of issue 6: < 1e-4; this field,
    /// without the coherent near field of a wake, is the harder case: 3.7e-4 at θ = 0.4).
    #[test]
    fn tree_matches_direct() {
        let n = 3000;
        let mut rnd = uniform(12345);
        let x: Vec<[f64; 3]> = (0..n).map(|_| [rnd(), rnd() * 0.3, rnd() * 0.3]).collect();
        let alpha: Vec<[f64; 3]> = (0..n)
            .map(|_| [rnd() * 1e-4, rnd() * 1e-4, rnd() * 1e-4])
            .collect();
        let sigma = vec![0.01; n];
        let src = Sources {
            x: &x,
            alpha: &alpha,
            sigma: &sigma,
        };
        let d = induced_direct(&x, src);
        let t = Tree::build(src, 0.25).induced(&x);
        let (eu, eg) = crate::relative_rms(&d, &t);
        println!("θ = 0.25, 3000 particles in a slab: u {eu:.2e}, ∇u {eg:.2e}");
        assert!(eu < 1e-4 && eg < 1e-4, "velocity error {eu}, gradient {eg}");
        // Other targets than the sources, and the same answer twice (bit-identical).
        let y: Vec<[f64; 3]> = x.iter().map(|p| [p[0] + 1e-3, p[1], p[2] - 2e-3]).collect();
        let tree = Tree::build(src, 0.25);
        let (a, b) = (tree.induced(&y), tree.induced(&y));
        assert_eq!(a, b);
        let (eu, _) = crate::relative_rms(&induced_direct(&y, src), &a);
        assert!(eu < 1e-4, "velocity error {eu} at other targets");
    }

    /// A far cell's expansion alone converges to the direct sum of its particles as
    /// (r_c/d)^(p+1): doubling the distance divides the error by about 2^(p+1) = 32 (p = 4;
    /// asserted > 20 for u and ∇u), and at r_c/d ≈ 0.06 the relative error is below 1e-5. The
    /// cell: the root of [`M2P_MIN`] particles (cells of fewer have no W).
    #[test]
    fn expansion_converges() {
        let cell = small_cell(M2P_MIN);
        let (src, tree) = cell_tree(&cell);
        let err = |f: f64| {
            let target = [[0.08 * f, 0.05 * f, -0.07 * f]];
            let mut out = vec![Induced::default()];
            m2p(&tree, &[0], &target, &mut out);
            crate::relative_rms(&induced_direct(&target, src), &out)
        };
        let (e1, e2) = (err(1.0), err(2.0));
        assert!(e1.0 / e2.0 > 20.0 && e1.1 / e2.1 > 20.0, "{e1:?} {e2:?}");
        assert!(e2.0 < 1e-5 && e2.1 < 1e-5, "{e2:?}");
    }

    /// A far cell's field as the local expansion about a target group's centre (M2L, then L2P
    /// at each target) converges to the direct sum of its particles: doubling the distance
    /// divides the error of u by about 2^(q+1) = 32 (local order q = 4; the cell's own
    /// truncation falls as fast, 2^(p+1) = 32) and of ∇u by about 2^q = 16 (its expansion is
    /// u's derivative, one order lower); asserted > 24 and > 12 (measured 35 and 16). At
    /// (r_c + r_g)/d ≈ 0.14 the errors are 7e-5 and 1.4e-3, at half that 2.0e-6 and 8.9e-5
    /// (asserted below 1e-5 and 2e-4): the gradient is the weaker part, which is why small
    /// cells, admitted close to the group, are left to the direct sum (`M2L_MIN`).
    #[test]
    fn local_expansion_converges() {
        let cell = small_cell(40);
        let (src, tree) = cell_tree(&cell);
        assert_eq!(tree.cells.len(), 1, "one cell");
        let err = |f: f64| {
            let g = [0.08 * f, 0.05 * f, -0.07 * f];
            let targets: Vec<[f64; 3]> = (0..20)
                .map(|k| {
                    let t = k as f64;
                    [
                        g[0] + 0.01 * (t * 0.9).cos(),
                        g[1] + 0.01 * (t * 1.7).sin(),
                        g[2] + 0.01 * (t * 0.4).cos(),
                    ]
                })
                .collect();
            let l = cell_local(&tree, g);
            let mut out = vec![Induced::default(); targets.len()];
            l.evaluate(&targets, &mut out);
            crate::relative_rms(&induced_direct(&targets, src), &out)
        };
        let (e1, e2) = (err(1.0), err(2.0));
        println!("local expansion error at d, 2d: {e1:?} {e2:?}");
        assert!(e1.0 / e2.0 > 24.0 && e1.1 / e2.1 > 12.0, "{e1:?} {e2:?}");
        assert!(e2.0 < 1e-5 && e2.1 < 2e-4, "{e2:?}");
    }

    /// A local expansion moved to another centre (L2L) is the same polynomial re-expanded:
    /// velocity and gradient at targets about the new centre agree with the unmoved expansion's
    /// to rounding (1e-12 of the largest component; binomial re-expansion, no truncation).
    #[test]
    fn moved_local_expansion_is_the_same_polynomial() {
        let cell = small_cell(40);
        let (_, tree) = cell_tree(&cell);
        let g = [0.16, 0.1, -0.14];
        let l = cell_local(&tree, g);
        let g2 = [g[0] + 0.012, g[1] - 0.02, g[2] + 0.007];
        let moved = l.shifted(g2);
        let targets: Vec<[f64; 3]> = (0..10)
            .map(|k| {
                let t = k as f64;
                [
                    g2[0] + 0.005 * t.cos(),
                    g2[1] + 0.004 * t.sin(),
                    g2[2] - 0.003 * t,
                ]
            })
            .collect();
        let mut a = vec![Induced::default(); targets.len()];
        let mut b = a.clone();
        l.evaluate(&targets, &mut a);
        moved.evaluate(&targets, &mut b);
        let su = a
            .iter()
            .flat_map(|v| v.u)
            .fold(0.0f64, |m, v| m.max(v.abs()));
        let sg = a
            .iter()
            .flat_map(|v| v.grad.into_iter().flatten())
            .fold(0.0f64, |m, v| m.max(v.abs()));
        for (p, q) in a.iter().zip(&b) {
            for i in 0..3 {
                assert!((p.u[i] - q.u[i]).abs() <= 1e-12 * su, "{p:?} {q:?}");
                for j in 0..3 {
                    assert!(
                        (p.grad[i][j] - q.grad[i][j]).abs() <= 1e-12 * sg,
                        "{p:?} {q:?}"
                    );
                }
            }
        }
    }

    /// The moments of every internal cell, shifted up from its children (M2M), equal the
    /// moments summed from its own sources about its centre: binomial expansion of
    /// (x_p − c)^k, exact up to rounding (1e-12 of the largest moment of the cell).
    #[test]
    fn shifted_moments_equal_direct_moments() {
        let n = 2000;
        let mut rnd = uniform(777);
        let x: Vec<[f64; 3]> = (0..n).map(|_| [rnd(), rnd() * 0.3, rnd() * 0.2]).collect();
        let alpha: Vec<[f64; 3]> = (0..n).map(|_| [rnd(), rnd(), rnd()]).collect();
        let sigma = vec![0.01; n];
        let soa = SoaSources::new(Sources {
            x: &x,
            alpha: &alpha,
            sigma: &sigma,
        });
        let (cells, idx) = kdtree(&soa.points(), LEAF);
        let soa = soa.permute(&idx);
        let mut moments: Vec<Vec<f64>> = cells.iter().map(|c| leaf_moments(c, &soa)).collect();
        let mut internal = 0;
        for ci in (0..cells.len()).rev() {
            if cells[ci].children.is_empty() {
                continue;
            }
            internal += 1;
            let shifted = shifted_moments(&cells, &moments, ci);
            let direct = &moments[ci];
            let scale = direct.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            for (a, b) in shifted.iter().zip(direct) {
                assert!((a - b).abs() <= 1e-12 * scale, "cell {ci}: {a} vs {b}");
            }
            moments[ci] = shifted;
        }
        assert!(internal >= 3, "only {internal} internal cells");
    }

    type Particles = (Vec<[f64; 3]>, Vec<[f64; 3]>, Vec<f64>);

    /// The particles as sources, and their tree (θ = 0.2).
    fn cell_tree(c: &Particles) -> (Sources<'_>, Tree) {
        let src = Sources {
            x: &c.0,
            alpha: &c.1,
            sigma: &c.2,
        };
        (src, Tree::build(src, 0.2))
    }

    /// The local expansion about `g` of the field of the tree's first cell.
    fn cell_local(tree: &Tree, g: [f64; 3]) -> LocalExpansion {
        let n_u = MultiIndex::get().n_u;
        let mut l = LocalExpansion::new(g);
        l.add_cells(&[(tree.cells[0].center, &tree.coef[0][..3 * n_u])]);
        l
    }

    /// `n` particles within 1 cm of the origin (one leaf for n ≤ LEAF), thin cores: positions,
    /// strengths, σ.
    fn small_cell(n: usize) -> Particles {
        let x = (0..n)
            .map(|k| {
                let f = k as f64;
                [
                    0.01 * (f * 1.3).sin(),
                    0.01 * (f * 0.7).cos(),
                    0.01 * (f * 0.37).sin(),
                ]
            })
            .collect();
        let alpha = (0..n)
            .map(|k| [1.0, (k as f64).sin(), -0.5 + 0.02 * k as f64])
            .collect();
        (x, alpha, vec![1e-4; n])
    }

    /// Reproducible uniform numbers in [−½, ½) (a 64-bit LCG) for the random fields.
    fn uniform(seed: u64) -> impl FnMut() -> f64 {
        let mut s = seed;
        move || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 11) as f64) / ((1u64 << 53) as f64) - 0.5
        }
    }
}
