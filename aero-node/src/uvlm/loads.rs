//! Unsteady loads on the lattice.
//!
//! - Bound-vortex (Kutta–Joukowski) force on every bound segment, at its midpoint:
//!   F = ρ·Γ_net·(V × l), V the local velocity relative to the segment (onflow + external +
//!   wake + bound induced − segment motion), Γ_net the difference of the two adjacent rings'
//!   circulations (Simpson, Palacios & Murua, *J. Aircraft* 50(6), 2013). It contains lift and
//!   induced drag.
//! - Unsteady term of the pressure jump, ρ·(∂Γ_ij/∂t)·A_ij·n_ij at each ring (Katz & Plotkin
//!   eq. 13.37).
//! - Profile drag per strip (column): its c_l gives c_d from the polar (paper §2.2), applied
//!   along the strip's relative wind at its quarter chord.

use super::lattice::{LatticeState, SurfaceLattice};
use super::transfer::PointLoad;
use super::wake::{Segment, SurfaceWake, WakeField};
use crate::polar::SectionPolar;
use crate::uvlm::aic::BoundInfluence;
use crate::uvlm::induced::ExternalInduction;
use nalgebra::Vector3;
use rayon::prelude::*;
use serde::Serialize;

/// Section (strip) coefficients of one lattice column.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct ColumnLoads {
    /// Spanwise position of the column's quarter-chord midpoint, body frame.
    pub point: [f64; 3],
    pub chord: f64,
    pub width: f64,
    pub dynamic_pressure: f64,
    pub cl: f64,
    /// Induced (Kutta–Joukowski) and profile drag coefficients.
    pub cd_induced: f64,
    pub cd_profile: f64,
    /// Moment about the quarter chord, nose up about the span axis.
    pub cm: f64,
    /// Total force on the column, N.
    pub force: [f64; 3],
}

/// Everything the load evaluation reads.
pub struct LoadInput<'a> {
    pub lattices: &'a [SurfaceLattice],
    pub states: &'a [LatticeState],
    pub gamma: &'a [Vec<f64>],
    /// ∂Γ/∂t per surface (None: steady).
    pub dgamma_dt: Option<&'a [Vec<f64>]>,
    pub wakes: &'a [SurfaceWake],
    pub polars: &'a [&'a SectionPolar],
    pub external: Option<&'a ExternalInduction>,
    pub onflow: &'a (dyn Fn(&Vector3<f64>) -> Vector3<f64> + Sync),
    pub rho: f64,
    pub core: f64,
    pub theta: f64,
}

/// Loads of one evaluation.
pub struct LoadOutput {
    pub points: Vec<PointLoad>,
    pub columns: Vec<Vec<ColumnLoads>>,
    pub clamped: Vec<bool>,
}

/// A bound segment carrying a force.
struct ForceSegment {
    surface: usize,
    station: f64,
    /// Column it belongs to, and a second one sharing half of it (chordwise segments).
    cols: (usize, Option<usize>),
    seg: Segment,
    va: Vector3<f64>,
    vb: Vector3<f64>,
}

/// Compute the loads.
pub fn compute(inp: &LoadInput, cache: &mut BoundInfluence) -> LoadOutput {
    // Bound segments carrying forces (net strength; the trailing-edge segment shares its line
    // with the newest wake row's leading segment).
    let mut force_segs: Vec<ForceSegment> = vec![];
    for (s, (lat, st)) in inp.lattices.iter().zip(inp.states).enumerate() {
        let g = &inp.gamma[s];
        let n = lat.n;
        let w = &inp.wakes[s];
        let gw0 = |j: usize| if w.rows > 0 { w.gamma[j] } else { 0.0 };
        let gb = |i: isize, j: isize| -> f64 {
            if i < 0 || j < 0 || i >= lat.m as isize || j >= n as isize {
                0.0
            } else {
                g[i as usize * n + j as usize]
            }
        };
        for i in 0..=lat.m {
            for j in 0..n {
                let mut net = gb(i as isize, j as isize) - gb(i as isize - 1, j as isize);
                if i == lat.m {
                    // The newest wake row's leading segment lies on the trailing edge.
                    net += gw0(j);
                }
                let (a, b) = (lat.v(i, j), lat.v(i, j + 1));
                force_segs.push(ForceSegment {
                    surface: s,
                    station: j as f64 + 0.5,
                    cols: (j, None),
                    seg: Segment {
                        a: st.vertices[a],
                        b: st.vertices[b],
                        gamma: net,
                    },
                    va: st.vertex_velocity[a],
                    vb: st.vertex_velocity[b],
                });
            }
        }
        for j in 0..=n {
            for i in 0..lat.m {
                let net = gb(i as isize, j as isize - 1) - gb(i as isize, j as isize);
                let (a, b) = (lat.v(i, j), lat.v(i + 1, j));
                let cols = match (j > 0, j < n) {
                    (true, true) => (j - 1, Some(j)),
                    (true, false) => (j - 1, None),
                    _ => (j, None),
                };
                force_segs.push(ForceSegment {
                    surface: s,
                    station: j as f64,
                    cols,
                    seg: Segment {
                        a: st.vertices[a],
                        b: st.vertices[b],
                        gamma: net,
                    },
                    va: st.vertex_velocity[a],
                    vb: st.vertex_velocity[b],
                });
            }
        }
    }
    let wake = WakeField::new(inp.wakes, false, inp.core, inp.theta);
    let mids: Vec<Vector3<f64>> = force_segs
        .iter()
        .map(|f| (f.seg.a + f.seg.b) * 0.5)
        .collect();
    let gamma_all: Vec<f64> = inp.gamma.iter().flatten().copied().collect();
    let need: Vec<bool> = force_segs.iter().map(|f| f.seg.gamma != 0.0).collect();
    let bound_v = cache.velocities(inp.lattices, inp.states, &mids, &need, &gamma_all, inp.core);
    let ext_v = match inp.external {
        Some(e) => e.velocities(&mids),
        None => vec![Vector3::zeros(); mids.len()],
    };
    let forces: Vec<Vector3<f64>> = force_segs
        .par_iter()
        .zip(bound_v.par_iter())
        .zip(ext_v.par_iter())
        .map(|((fs, vb), e)| {
            if fs.seg.gamma == 0.0 {
                return Vector3::zeros();
            }
            let p = (fs.seg.a + fs.seg.b) * 0.5;
            let mut v = (inp.onflow)(&p) - (fs.va + fs.vb) * 0.5 + wake.velocity(&p) + e;
            v += vb;
            v.cross(&(fs.seg.b - fs.seg.a)) * (inp.rho * fs.seg.gamma)
        })
        .collect();
    let mut points = Vec::with_capacity(force_segs.len());
    let mut col_force: Vec<Vec<Vector3<f64>>> = inp
        .lattices
        .iter()
        .map(|l| vec![Vector3::zeros(); l.n])
        .collect();
    // Per lattice, per column: the (point, force) pairs whose moment the column carries.
    type PointForces = Vec<(Vector3<f64>, Vector3<f64>)>;
    let mut col_moment_pts: Vec<Vec<PointForces>> =
        inp.lattices.iter().map(|l| vec![vec![]; l.n]).collect();
    for (fs, f) in force_segs.iter().zip(&forces) {
        let p = (fs.seg.a + fs.seg.b) * 0.5;
        points.push(PointLoad {
            surface: fs.surface,
            station: fs.station,
            point: p,
            force: *f,
        });
        match fs.cols {
            (c, None) => {
                col_force[fs.surface][c] += f;
                col_moment_pts[fs.surface][c].push((p, *f));
            }
            (c1, Some(c2)) => {
                col_force[fs.surface][c1] += f * 0.5;
                col_force[fs.surface][c2] += f * 0.5;
                col_moment_pts[fs.surface][c1].push((p, f * 0.5));
                col_moment_pts[fs.surface][c2].push((p, f * 0.5));
            }
        }
    }
    // Unsteady term at each ring's centre.
    if let Some(dg) = inp.dgamma_dt {
        for (s, (lat, st)) in inp.lattices.iter().zip(inp.states).enumerate() {
            for i in 0..lat.m {
                for j in 0..lat.n {
                    let k = i * lat.n + j;
                    let c = lat.ring(&st.vertices, i, j);
                    let p = (c[0] + c[1] + c[2] + c[3]) * 0.25;
                    let f = st.normal[k] * (inp.rho * dg[s][k] * st.area[k]);
                    points.push(PointLoad {
                        surface: s,
                        station: j as f64 + 0.5,
                        point: p,
                        force: f,
                    });
                    col_force[s][j] += f;
                    col_moment_pts[s][j].push((p, f));
                }
            }
        }
    }
    // Strip coefficients and profile drag.
    let mut columns = vec![];
    let mut clamped = vec![false; inp.lattices.len()];
    for (s, (lat, st)) in inp.lattices.iter().zip(inp.states).enumerate() {
        let mut cols = Vec::with_capacity(lat.n);
        for j in 0..lat.n {
            let qp = (st.station_quarter[j] + st.station_quarter[j + 1]) * 0.5;
            let qv = (st.station_quarter_velocity[j] + st.station_quarter_velocity[j + 1]) * 0.5;
            let e = (st.station_span[j] + st.station_span[j + 1]).normalize();
            let cdir = (st.station_chord[j] + st.station_chord[j + 1]).normalize();
            let nrm = (st.station_normal[j] + st.station_normal[j + 1]).normalize();
            let chord = 0.5 * (lat.stations[j].chord + lat.stations[j + 1].chord);
            let width = (st.station_point[j + 1] - st.station_point[j])
                .cross(&cdir)
                .norm();
            let v = (inp.onflow)(&qp) - qv;
            let vp = v - e * v.dot(&e);
            let speed = vp.norm();
            let (d, l) = if speed > 0.0 {
                let d = vp / speed;
                (d, d.cross(&e))
            } else {
                (cdir, nrm)
            };
            let q = 0.5 * inp.rho * speed * speed;
            let qcb = q * chord * width;
            let f = col_force[s][j];
            let (cl, cdi) = if qcb > 0.0 {
                (f.dot(&l) / qcb, f.dot(&d) / qcb)
            } else {
                (0.0, 0.0)
            };
            let (cdp, cl_clamped) = inp.polars[s].cd_from_cl(cl);
            clamped[s] |= cl_clamped;
            let fp = d * (qcb * cdp);
            if cdp != 0.0 {
                points.push(PointLoad {
                    surface: s,
                    station: j as f64 + 0.5,
                    point: qp,
                    force: fp,
                });
            }
            let mut m = Vector3::zeros();
            for (p, fk) in &col_moment_pts[s][j] {
                m += (p - qp).cross(fk);
            }
            let cm = if qcb > 0.0 {
                m.dot(&e) / (qcb * chord)
            } else {
                0.0
            };
            let ft = f + fp;
            cols.push(ColumnLoads {
                point: [qp.x, qp.y, qp.z],
                chord,
                width,
                dynamic_pressure: q,
                cl,
                cd_induced: cdi,
                cd_profile: cdp,
                cm,
                force: [ft.x, ft.y, ft.z],
            });
        }
        columns.push(cols);
    }
    LoadOutput {
        points,
        columns,
        clamped,
    }
}
