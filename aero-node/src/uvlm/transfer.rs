//! Energy-consistent transfer of lattice point forces to the beam nodes (paper §2.6).
//!
//! Two steps, as in the paper:
//! 1. a force F at point p between aerodynamic stations j and j+1 (fraction v) goes to the two
//!    stations as (1−v)·F and v·F with moments (1−v)·(p − x(v)) × F and v·(p − x(v)) × F, x(v)
//!    the station-axis point at v. This is the virtual work of F under the chordwise-rigid
//!    section kinematics δp = δx(v) + δθ(v) × (p − x(v)), with δx, δθ linear between stations;
//! 2. station loads go linearly to the nodes of the beam element the station lies on:
//!    (1−w)·(F_s, M_s) to node a and w·(F_s, M_s) to node b (the linear transfer for differing
//!    aerodynamic and structural spanwise stations).
//!
//! Both steps preserve the virtual work, the total force and the total moment about any point.

use super::lattice::{LatticeState, SurfaceLattice};
use crate::nodal::NodalLoadSet;
use nalgebra::Vector3;

/// A force (and optional couple) applied at a lattice point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointLoad {
    pub surface: usize,
    /// Spanwise station coordinate: j + v with v ∈ [0, 1].
    pub station: f64,
    pub point: Vector3<f64>,
    pub force: Vector3<f64>,
}

/// Station index and fraction of a station coordinate on a lattice with `n` columns.
#[inline]
pub fn split_station(s: f64, n: usize) -> (usize, f64) {
    let j = (s.floor().max(0.0) as usize).min(n - 1);
    (j, (s - j as f64).clamp(0.0, 1.0))
}

/// Transfer point loads to the beam nodes.
pub fn to_nodes(
    loads: &[PointLoad],
    lattices: &[SurfaceLattice],
    states: &[LatticeState],
    node_count: usize,
) -> NodalLoadSet {
    // Step 1: to the aerodynamic stations.
    let mut sf: Vec<Vec<Vector3<f64>>> = lattices
        .iter()
        .map(|l| vec![Vector3::zeros(); l.n + 1])
        .collect();
    let mut sm = sf.clone();
    for pl in loads {
        let lat = &lattices[pl.surface];
        let st = &states[pl.surface];
        let (j, v) = split_station(pl.station, lat.n);
        let x = st.station_point[j] * (1.0 - v) + st.station_point[j + 1] * v;
        let m = (pl.point - x).cross(&pl.force);
        sf[pl.surface][j] += pl.force * (1.0 - v);
        sf[pl.surface][j + 1] += pl.force * v;
        sm[pl.surface][j] += m * (1.0 - v);
        sm[pl.surface][j + 1] += m * v;
    }
    // Step 2: stations to the beam nodes of their element.
    let mut out = NodalLoadSet::zeros(node_count);
    for (s, lat) in lattices.iter().enumerate() {
        for (k, stn) in lat.stations.iter().enumerate() {
            out.add(stn.a, sf[s][k] * (1.0 - stn.w), sm[s][k] * (1.0 - stn.w));
            out.add(stn.b, sf[s][k] * stn.w, sm[s][k] * stn.w);
        }
    }
    out
}
