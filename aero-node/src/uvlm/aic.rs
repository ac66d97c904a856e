//! Aerodynamic influence coefficients and the no-penetration solve (paper eq. 1):
//!   Σ_k A_ik Γ_k = −(V_onflow − v_body + v_wake + v_ext)(x_i)·n_i,
//! A_ik = u_k(x_i)·n_i the normal velocity at collocation point i induced by ring k of unit
//! circulation. The Kutta condition is implicit: the newest wake row carries the trailing-edge
//! circulation, so its rings' influence is added to the columns of the trailing-edge rings.
//! The matrix is factorised (LU with partial pivoting, faer) and the factorisation is re-used
//! while the geometry (bound lattice and newest wake row) is bit-for-bit unchanged.

use super::induced::ring_velocity;
use super::lattice::{LatticeState, SurfaceLattice};
use crate::error::{AeroError, Result};
use faer::linalg::solvers::{PartialPivLu, Solve};
use faer::Mat;
use nalgebra::Vector3;
use rayon::prelude::*;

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

    /// The influence matrix.
    pub fn matrix(&self) -> Mat<f64> {
        let off = self.offsets();
        let n = *off.last().unwrap_or(&0);
        // Collocation points and normals, flattened.
        let mut pts = Vec::with_capacity(n);
        for st in self.states {
            for (c, nv) in st.colloc.iter().zip(&st.normal) {
                pts.push((*c, *nv));
            }
        }
        let rows: Vec<Vec<f64>> = pts
            .par_iter()
            .map(|(p, nv)| {
                let mut row = vec![0.0; n];
                for (s, (lat, st)) in self.lattices.iter().zip(self.states).enumerate() {
                    for i in 0..lat.m {
                        for j in 0..lat.n {
                            let ring = lat.ring(&st.vertices, i, j);
                            row[off[s] + i * lat.n + j] =
                                ring_velocity(p, &ring, self.core).dot(nv);
                        }
                    }
                    if let Some(kr) = self.kutta_rings.get(s) {
                        for (j, ring) in kr.iter().enumerate() {
                            row[off[s] + (lat.m - 1) * lat.n + j] +=
                                ring_velocity(p, ring, self.core).dot(nv);
                        }
                    }
                }
                row
            })
            .collect();
        Mat::from_fn(n, n, |i, k| rows[i][k])
    }
}

/// LU factorisation cache of the influence matrix.
#[derive(Default)]
pub struct AicSolver {
    key: Vec<u64>,
    lu: Option<PartialPivLu<f64>>,
    /// How many times the matrix was built and factorised.
    pub factorisations: u64,
}

impl AicSolver {
    /// Solve A·Γ = rhs, factorising again only if the geometry changed.
    pub fn solve(&mut self, geo: &SolveGeometry, rhs: &[f64]) -> Result<Vec<f64>> {
        let key = geo.key();
        if self.lu.is_none() || key != self.key {
            let a = geo.matrix();
            self.lu = Some(a.partial_piv_lu());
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
