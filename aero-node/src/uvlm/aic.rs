//! Aerodynamic influence coefficients and the no-penetration solve (paper eq. 1):
//!   Σ_k A_ik Γ_k = −(V_onflow − v_body + v_wake + v_ext)(x_i)·n_i,
//! A_ik = u_k(x_i)·n_i the normal velocity at collocation point i induced by ring k of unit
//! circulation. The Kutta condition is implicit: the newest wake row carries the trailing-edge
//! circulation, so its rings' influence is added to the columns of the trailing-edge rings.
//! The matrix is factorised (LU with partial pivoting, faer) and the factorisation is re-used
//! while the geometry (bound lattice and newest wake row) is bit-for-bit unchanged.
//!
//! A ring's velocity is the sum of its four edges' (Katz & Plotkin §12.3); an edge shared by two
//! neighbouring rings is evaluated once and a vertex distance once ([`BoundSegments`]), so a
//! lattice of M×N rings costs about 2·(M+1)·(N+1) segment evaluations and (M+1)·(N+1) square
//! roots per point instead of 4·M·N and 8·M·N.

use super::induced::{ring_velocity, segment_kernel_with_norms};
use super::lattice::{LatticeState, SurfaceLattice};
use crate::error::{AeroError, Result};
use faer::linalg::solvers::{PartialPivLu, Solve};
use faer::Mat;
use nalgebra::Vector3;
use rayon::prelude::*;
use std::time::Instant;

/// Geometry of the whole lattice for one solve.
pub struct SolveGeometry<'a> {
    pub lattices: &'a [SurfaceLattice],
    pub states: &'a [LatticeState],
    /// Per surface, per trailing-edge column: the ring whose circulation equals the
    /// trailing-edge circulation (newest wake row, or the steady straight wake), if any.
    pub kutta_rings: &'a [Vec<[Vector3<f64>; 4]>],
    pub core: f64,
}

impl SolveGeometry<'_> {
    /// Offsets of each surface's rings in the global unknown vector.
    pub fn offsets(&self) -> Vec<usize> {
        let mut o = vec![0];
        for l in self.lattices {
            o.push(o.last().copied().unwrap_or(0) + l.panels());
        }
        o
    }

    /// A key identifying the geometry bit for bit.
    fn key(&self) -> Vec<u64> {
        let mut k = vec![];
        for st in self.states {
            for v in &st.vertices {
                k.extend(v.iter().map(|x| x.to_bits()));
            }
        }
        for rings in self.kutta_rings {
            for r in rings {
                for v in r {
                    k.extend(v.iter().map(|x| x.to_bits()));
                }
            }
        }
        k.push(self.core.to_bits());
        k
    }

    /// The influence matrix A_ik = u_k(x_i)·n_i, rows in parallel (each entry is computed by
    /// one thread in a fixed order, so the matrix does not depend on the scheduling).
    pub fn matrix(&self) -> Mat<f64> {
        let off = self.offsets();
        let n = *off.last().unwrap_or(&0);
        if n == 0 {
            return Mat::zeros(0, 0);
        }
        let bound = BoundSegments::new(self.lattices, self.states);
        // Collocation points and normals, flattened, with their surface.
        let mut pts = Vec::with_capacity(n);
        for (s, st) in self.states.iter().enumerate() {
            for (c, nv) in st.colloc.iter().zip(&st.normal) {
                pts.push((s, *c, *nv));
            }
        }
        let mut a = vec![0.0; n * n];
        a.par_chunks_mut(n).zip(pts.par_iter()).for_each_init(
            || bound.scratch(),
            |w, (row, (_, p, nv))| {
                bound.evaluate(p, self.core, Some(nv), w);
                for (x, r) in row.iter_mut().zip(&bound.rings) {
                    *x = BoundSegments::ring_component(w, 0, *r);
                }
                for (s, lat) in self.lattices.iter().enumerate() {
                    if let Some(kr) = self.kutta_rings.get(s) {
                        for (j, ring) in kr.iter().enumerate() {
                            row[off[s] + (lat.m - 1) * lat.n + j] +=
                                ring_velocity(p, ring, self.core).dot(nv);
                        }
                    }
                }
            },
        );
        Mat::from_fn(n, n, |i, k| a[i * n + k])
    }
}

/// The bound lattices as vertex grids, for evaluating every ring at many points: per point the
/// distance to each vertex is computed once (one square root per vertex, shared by the up to
/// four segments meeting there), then every unique segment once (an edge shared by two rings
/// counts once), then each ring as the signed sum of its four edges.
pub struct BoundSegments {
    /// Vertices, surface after surface, row-major (M+1)×(N+1) each.
    x: Vec<f64>,
    y: Vec<f64>,
    z: Vec<f64>,
    /// Per surface: first vertex and row stride N+1.
    surfaces: Vec<(usize, usize)>,
    /// Per ring in the global order of the solve: its corner A = vertex (i, j) and the stride;
    /// u_ring = s(A) + c(B) − s(D) − c(A) with s(v) the spanwise segment v → v+1 and c(v) the
    /// chordwise segment v → v+stride (circulation A → B → C → D → A).
    rings: Vec<(usize, usize)>,
}

/// Per-thread scratch of [`BoundSegments`]: vertex offsets and distances, segment velocities.
struct Scratch {
    r: [Vec<f64>; 4],
    /// Spanwise and chordwise segment velocities by start vertex (3 components, or 1: normal).
    s: [Vec<f64>; 3],
    c: [Vec<f64>; 3],
}

impl BoundSegments {
    pub fn new(lattices: &[SurfaceLattice], states: &[LatticeState]) -> Self {
        let mut g = BoundSegments {
            x: vec![],
            y: vec![],
            z: vec![],
            surfaces: vec![],
            rings: vec![],
        };
        for (lat, st) in lattices.iter().zip(states) {
            let base = g.x.len();
            let stride = lat.n + 1;
            g.surfaces.push((base, stride));
            for v in &st.vertices {
                g.x.push(v.x);
                g.y.push(v.y);
                g.z.push(v.z);
            }
            for i in 0..lat.m {
                for j in 0..lat.n {
                    g.rings.push((base + lat.v(i, j), stride));
                }
            }
        }
        g
    }

    /// Number of rings.
    pub fn rings(&self) -> usize {
        self.rings.len()
    }

    fn scratch(&self) -> Scratch {
        let n = self.x.len();
        let z = || vec![0.0; n];
        Scratch {
            r: [z(), z(), z(), z()],
            s: [z(), z(), z()],
            c: [z(), z(), z()],
        }
    }

    /// Vertex offsets p − v and distances |p − v|.
    #[inline(always)]
    fn offsets(&self, p: &Vector3<f64>, w: &mut Scratch) {
        let n = self.x.len();
        let [rx, ry, rz, rn] = &mut w.r;
        let (rx, ry, rz, rn) = (&mut rx[..n], &mut ry[..n], &mut rz[..n], &mut rn[..n]);
        let (x, y, z) = (&self.x[..n], &self.y[..n], &self.z[..n]);
        for k in 0..n {
            let (a, b, c) = (p.x - x[k], p.y - y[k], p.z - z[k]);
            rx[k] = a;
            ry[k] = b;
            rz[k] = c;
            rn[k] = (a * a + b * b + c * c).sqrt();
        }
    }

    /// Segment velocities (unit circulation) from every vertex k to k + step within vertices
    /// k0..k1 − step, into out[·][k]; `normal` projects them on it (out[0] only).
    #[inline(always)]
    fn segments(
        r: &[Vec<f64>; 4],
        k0: usize,
        k1: usize,
        step: usize,
        core_sq: f64,
        normal: Option<&Vector3<f64>>,
        out: &mut [Vec<f64>; 3],
    ) {
        if k1 < k0 + step {
            return;
        }
        let n = k1 - k0 - step;
        let (ax, ay, az, an) = (
            &r[0][k0..k0 + n],
            &r[1][k0..k0 + n],
            &r[2][k0..k0 + n],
            &r[3][k0..k0 + n],
        );
        let (bx, by, bz, bn) = (
            &r[0][k0 + step..k1],
            &r[1][k0 + step..k1],
            &r[2][k0 + step..k1],
            &r[3][k0 + step..k1],
        );
        let [ox, oy, oz] = out;
        match normal {
            Some(nv) => {
                let ox = &mut ox[k0..k0 + n];
                for k in 0..n {
                    let (c, f) = segment_kernel_with_norms(
                        [ax[k], ay[k], az[k]],
                        an[k],
                        [bx[k], by[k], bz[k]],
                        bn[k],
                        core_sq,
                    );
                    ox[k] = (c[0] * nv.x + c[1] * nv.y + c[2] * nv.z) * f;
                }
            }
            None => {
                let (ox, oy, oz) = (
                    &mut ox[k0..k0 + n],
                    &mut oy[k0..k0 + n],
                    &mut oz[k0..k0 + n],
                );
                for k in 0..n {
                    let (c, f) = segment_kernel_with_norms(
                        [ax[k], ay[k], az[k]],
                        an[k],
                        [bx[k], by[k], bz[k]],
                        bn[k],
                        core_sq,
                    );
                    ox[k] = c[0] * f;
                    oy[k] = c[1] * f;
                    oz[k] = c[2] * f;
                }
            }
        }
    }

    simd_dispatch! {
        /// Every segment's velocity at `p` (or its component along `normal`) into the scratch.
        /// The spanwise pass also evaluates the unused pairs (last vertex of a row, first of
        /// the next), which no ring reads.
        fn evaluate = BoundSegments => evaluate_gen(
            &self,
            p: &Vector3<f64>,
            core: f64,
            normal: Option<&Vector3<f64>>,
            w: &mut Scratch
        )
    }

    #[inline(always)]
    fn evaluate_gen(
        &self,
        p: &Vector3<f64>,
        core: f64,
        normal: Option<&Vector3<f64>>,
        w: &mut Scratch,
    ) {
        self.offsets(p, w);
        let core_sq = core * core;
        for (s, &(k0, stride)) in self.surfaces.iter().enumerate() {
            let k1 = self.surfaces.get(s + 1).map_or(self.x.len(), |t| t.0);
            Self::segments(&w.r, k0, k1, 1, core_sq, normal, &mut w.s);
            Self::segments(&w.r, k0, k1, stride, core_sq, normal, &mut w.c);
        }
    }

    /// Ring velocity from the scratch's segment velocities (component `d`).
    #[inline(always)]
    fn ring_component(w: &Scratch, d: usize, (a, stride): (usize, usize)) -> f64 {
        w.s[d][a] + w.c[d][a + 1] - w.s[d][a + stride] - w.c[d][a]
    }

    #[inline(always)]
    fn ring(w: &Scratch, r: (usize, usize)) -> [f64; 3] {
        [
            Self::ring_component(w, 0, r),
            Self::ring_component(w, 1, r),
            Self::ring_component(w, 2, r),
        ]
    }
}

/// Σ_k Γ_k·u_k in ring order (the same operations whether u_k is computed or cached).
#[inline(always)]
fn ring_sum(gamma: &[f64], u: impl Fn(usize) -> [f64; 3]) -> Vector3<f64> {
    let mut v = [0.0; 3];
    for (k, g) in gamma.iter().enumerate() {
        let uk = u(k);
        v[0] += uk[0] * g;
        v[1] += uk[1] * g;
        v[2] += uk[2] * g;
    }
    Vector3::new(v[0], v[1], v[2])
}

/// Velocity induced by the bound rings at the loads' evaluation points. The unit-circulation
/// ring velocities are kept once the same bound geometry comes twice in a row (rigid geometry);
/// a deforming lattice is evaluated directly, without storing. Both paths compute the same
/// numbers in the same order, so the result does not depend on the cache.
#[derive(Default)]
pub struct BoundInfluence {
    key: Vec<u64>,
    /// Unit-circulation ring velocities [point · rings + ring] (empty until filled).
    velocity: Vec<[f64; 3]>,
}

impl BoundInfluence {
    /// v_i = Σ_k Γ_k·u_k(p_i) at every point with `need[i]` (zero elsewhere), `gamma` in the
    /// global ring order.
    pub fn velocities(
        &mut self,
        lattices: &[SurfaceLattice],
        states: &[LatticeState],
        points: &[Vector3<f64>],
        need: &[bool],
        gamma: &[f64],
        core: f64,
    ) -> Vec<Vector3<f64>> {
        let key: Vec<u64> = states
            .iter()
            .flat_map(|s| {
                s.vertices
                    .iter()
                    .flat_map(|v| [v.x.to_bits(), v.y.to_bits(), v.z.to_bits()])
            })
            .chain([core.to_bits(), points.len() as u64])
            .collect();
        let bound = BoundSegments::new(lattices, states);
        let nr = bound.rings();
        if key != self.key {
            self.key = key;
            self.velocity.clear();
            return points
                .par_iter()
                .zip(need.par_iter())
                .map_init(
                    || bound.scratch(),
                    |w, (p, need)| {
                        if !need {
                            return Vector3::zeros();
                        }
                        bound.evaluate(p, core, None, w);
                        ring_sum(gamma, |k| BoundSegments::ring(w, bound.rings[k]))
                    },
                )
                .collect();
        }
        if self.velocity.len() != points.len() * nr {
            self.velocity = vec![[0.0; 3]; points.len() * nr];
            if nr > 0 {
                self.velocity
                    .par_chunks_mut(nr)
                    .zip(points.par_iter())
                    .for_each_init(
                        || bound.scratch(),
                        |w, (row, p)| {
                            bound.evaluate(p, core, None, w);
                            for (x, r) in row.iter_mut().zip(&bound.rings) {
                                *x = BoundSegments::ring(w, *r);
                            }
                        },
                    );
            }
        }
        let cache = &self.velocity;
        (0..points.len())
            .into_par_iter()
            .zip(need.par_iter())
            .map(|(i, need)| {
                if !need {
                    return Vector3::zeros();
                }
                let row = &cache[i * nr..(i + 1) * nr];
                ring_sum(gamma, |k| row[k])
            })
            .collect()
    }
}

/// LU factorisation cache of the influence matrix.
#[derive(Default)]
pub struct AicSolver {
    key: Vec<u64>,
    lu: Option<PartialPivLu<f64>>,
    /// How many times the matrix was built and factorised.
    pub factorisations: u64,
    /// Wall time of the last solve's matrix build and LU factorisation, s (0 when re-used).
    pub matrix_seconds: f64,
    pub lu_seconds: f64,
}

impl AicSolver {
    /// Solve A·Γ = rhs, factorising again only if the geometry changed.
    pub fn solve(&mut self, geo: &SolveGeometry, rhs: &[f64]) -> Result<Vec<f64>> {
        let key = geo.key();
        self.matrix_seconds = 0.0;
        self.lu_seconds = 0.0;
        if self.lu.is_none() || key != self.key {
            let t0 = Instant::now();
            let a = geo.matrix();
            let t1 = Instant::now();
            self.lu = Some(a.partial_piv_lu());
            self.matrix_seconds = (t1 - t0).as_secs_f64();
            self.lu_seconds = t1.elapsed().as_secs_f64();
            self.key = key;
            self.factorisations += 1;
        }
        let lu = self
            .lu
            .as_ref()
            .ok_or_else(|| AeroError::Numerical("no factorisation".into()))?;
        let mut b = Mat::from_fn(rhs.len(), 1, |i, _| rhs[i]);
        lu.solve_in_place(&mut b);
        let x: Vec<f64> = (0..rhs.len()).map(|i| b[(i, 0)]).collect();
        if let Some(i) = x.iter().position(|v| !v.is_finite()) {
            return Err(AeroError::Numerical(format!(
                "the vortex-lattice system is singular (circulation of ring {i} is {}); check for coincident or degenerate panels",
                x[i]
            )));
        }
        Ok(x)
    }

    /// Forget the factorisation (after a restore).
    pub fn invalidate(&mut self) {
        self.lu = None;
        self.key.clear();
    }
}
