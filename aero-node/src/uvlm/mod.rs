//! Unsteady vortex-lattice method for every lifting surface (model `"uvlm"`; paper §2.2, §2.6,
//! §2.7). Vortex rings on the surfaces and in a time-stepping wake; the no-penetration condition
//! at the collocation points with the free stream, the surfaces' motion and deformation, the
//! wake and the propeller's particles and bound vortices; loads with the unsteady term,
//! induced and profile drag; energy-consistent transfer to the beam nodes.
//!
//! Step k (inputs q_k at t_k): build the lattice at q_k; convect the wake by the onflow over dt;
//! shed a new row from the trailing edge carrying the previous step's trailing-edge circulation
//! (Kutta condition); solve for the bound circulation; compute the loads with
//! ∂Γ/∂t ≈ (Γ_k − Γ_{k−1})/dt; transfer them to the nodes.

/// A method `$name` that runs `$gen` compiled for AVX-512F or for AVX2 where the CPU has them
/// (chosen at run time), else the baseline build: the same operations in wider registers (no
/// fused multiply-add), so the same bits on every instruction set.
macro_rules! simd_dispatch {
    ($(#[$m:meta])* $vis:vis fn $name:ident = $ty:ty => $gen:ident(&self $(, $a:ident: $t:ty)*) $(-> $r:ty)?) => {
        $(#[$m])*
        $vis fn $name(&self $(, $a: $t)*) $(-> $r)? {
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx512f")]
                unsafe fn avx512(s: &$ty $(, $a: $t)*) $(-> $r)? {
                    s.$gen($($a),*)
                }
                #[target_feature(enable = "avx2")]
                unsafe fn avx2(s: &$ty $(, $a: $t)*) $(-> $r)? {
                    s.$gen($($a),*)
                }
                if is_x86_feature_detected!("avx512f") {
                    // SAFETY: the CPU has the features the function is compiled for.
                    return unsafe { avx512(self $(, $a)*) };
                }
                if is_x86_feature_detected!("avx2") {
                    // SAFETY: as above.
                    return unsafe { avx2(self $(, $a)*) };
                }
            }
            self.$gen($($a),*)
        }
    };
}

pub mod aic;
pub mod induced;
pub mod lattice;
pub mod loads;
pub mod transfer;
pub mod wake;

pub use induced::ExternalInduction;
pub use loads::ColumnLoads;

use crate::beam::{BeamGeometry, BeamMotion};
use crate::config::{AeroConfig, GustConfig, UvlmSettings, UvlmStart};
use crate::error::{AeroError, Result};
use crate::nodal::NodalLoadSet;
use crate::surface::Surface;
use aic::{AicSolver, SolveGeometry};
use lattice::{LatticeState, SurfaceLattice};
use nalgebra::Vector3;
use rayon::prelude::*;
use schemas::v1;
use serde::{Deserialize, Serialize};
use std::time::Instant;
use wake::{SurfaceWake, WakeField};

/// Result of one UVLM evaluation.
pub struct UvlmStepResult {
    pub loads: NodalLoadSet,
    pub clamped: Vec<bool>,
    pub metrics: Vec<(String, f64)>,
    /// Strip coefficients per surface, per column.
    pub columns: Vec<Vec<ColumnLoads>>,
    /// Total force of all the lattice loads (before transfer), body frame.
    pub total_force: Vector3<f64>,
}

/// What changes from step to step (saved and restored bit for bit).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct UvlmState {
    pub wakes: Vec<SurfaceWake>,
    /// Bound circulation of the last evaluation, per surface.
    pub gamma: Vec<Vec<f64>>,
    /// Bound vertices of the last evaluation, per surface (for the vorticity output).
    pub vertices: Vec<Vec<[f64; 3]>>,
    pub started: bool,
}

/// Wall times of the phases of one time step, s.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StepTimings {
    /// Lattice at q_k, wake convection and shedding.
    pub lattice: f64,
    /// Right-hand side: onflow, body motion, wake tree and wake velocity at the collocation points.
    pub rhs: f64,
    /// Of `solve`: the influence matrix build and its LU factorisation (0 when re-used).
    pub matrix: f64,
    pub lu: f64,
    /// The linear solve, including `matrix` and `lu`.
    pub solve: f64,
    /// Loads: wake and bound velocity at the force segments, strip coefficients, transfer.
    pub loads: f64,
}

/// The vortex-lattice model.
pub struct UvlmModel {
    pub geometry: BeamGeometry,
    pub surfaces: Vec<Surface>,
    pub lattices: Vec<SurfaceLattice>,
    pub settings: UvlmSettings,
    pub freestream: Vector3<f64>,
    pub air_density: f64,
    pub dt: f64,
    pub gust: Option<GustConfig>,
    pub state: UvlmState,
    /// Wall times of the phases of the last [`UvlmModel::step`] (for the benchmark).
    pub timings: StepTimings,
    /// Warnings about the set-up (the wake-to-bound panel ratio), for the node to pass on.
    pub warnings: Vec<String>,
    solver: AicSolver,
    bound_influence: std::sync::Mutex<aic::BoundInfluence>,
}

/// Wake panels U·dt much longer or shorter than a surface's bound panels c/M: the unsteady
/// loads of this (Katz & Plotkin's) UVLM converge as the panels shrink at a ratio near 1, not
/// as dt shrinks at fixed panels. Measured (examples/uvlm_dt_study.rs, M = 8, plunge at
/// k = 0.5): the lift amplitude is +0.09 % of Theodorsen at ratio 1, +9.3 % at 1/2, +13.8 % at
/// 1/4, +15.9 % at 1/8. A warning when any station is outside [1/2, 2].
fn panel_ratio_warning(l: &SurfaceLattice, wake_panel: f64) -> Option<String> {
    let ratios = l
        .stations
        .iter()
        .filter(|s| s.chord > 0.0)
        .map(|s| wake_panel * l.m as f64 / s.chord);
    let (lo, hi) = ratios.fold((f64::INFINITY, 0.0f64), |(lo, hi), r| {
        (lo.min(r), hi.max(r))
    });
    (lo < 0.5 || hi > 2.0).then(|| {
        format!(
            "surface `{}`: the wake panels (U·dt = {wake_panel:.4} m) are {lo:.2}–{hi:.2} times its bound panels (chord/{}); \
             the UVLM's unsteady loads converge with the panels at a ratio near 1, not with dt at fixed panels \
             (lift +9 % of Theodorsen at ratio 1/2, +16 % at 1/8): choose dt ≈ chord/(chordwise_panels·U)",
            l.name, l.m
        )
    })
}

impl UvlmModel {
    /// Build the lattices on the undeformed beam.
    pub fn new(
        cfg: &AeroConfig,
        geometry: BeamGeometry,
        freestream: Vector3<f64>,
        air_density: f64,
        dt: f64,
        file_text: &dyn Fn(&str) -> Result<String>,
    ) -> Result<Self> {
        let mut surfaces = vec![];
        let mut lattices = vec![];
        for s in &cfg.surfaces {
            let surf = Surface::resolve(s, &geometry, file_text)?;
            lattices.push(SurfaceLattice::build(&surf, &geometry));
            surfaces.push(surf);
        }
        if freestream.norm() == 0.0 {
            return Err(AeroError::Config(
                "the uvlm model needs a non-zero free stream".into(),
            ));
        }
        let rest = BeamMotion::at_rest(&geometry);
        let states: Vec<LatticeState> =
            lattices.iter().map(|l| l.state(&geometry, &rest)).collect();
        let state = UvlmState {
            wakes: lattices
                .iter()
                .zip(&states)
                .map(|(l, s)| SurfaceWake::empty(&l.trailing_edge(s)))
                .collect(),
            gamma: lattices.iter().map(|l| vec![0.0; l.panels()]).collect(),
            vertices: states
                .iter()
                .map(|s| s.vertices.iter().map(|v| [v.x, v.y, v.z]).collect())
                .collect(),
            started: false,
        };
        let warnings = lattices
            .iter()
            .filter_map(|l| panel_ratio_warning(l, freestream.norm() * dt))
            .collect();
        Ok(UvlmModel {
            warnings,
            geometry,
            surfaces,
            lattices,
            settings: cfg.uvlm.clone(),
            freestream,
            air_density,
            dt,
            gust: cfg.gust.clone(),
            state,
            timings: StepTimings::default(),
            solver: AicSolver::default(),
            bound_influence: Default::default(),
        })
    }

    /// Onflow (free stream plus gust) at p, time t since the start.
    fn onflow(&self, p: &Vector3<f64>, t: f64) -> Vector3<f64> {
        let u = self.freestream.norm();
        match &self.gust {
            Some(g) => self.freestream + Vector3::from(g.velocity([p.x, p.y, p.z], t, u)),
            None => self.freestream,
        }
    }

    fn states(&self, m: &BeamMotion) -> Vec<LatticeState> {
        self.lattices
            .iter()
            .map(|l| l.state(&self.geometry, m))
            .collect()
    }

    /// Right-hand side −(onflow + external + wake − v_body)·n at every collocation point.
    fn rhs(
        &self,
        states: &[LatticeState],
        t: f64,
        wake: Option<&WakeField>,
        ext: &ExternalInduction,
    ) -> Vec<f64> {
        let use_ext = self.settings.external_induction && !ext.is_empty();
        let pts: Vec<(Vector3<f64>, Vector3<f64>, Vector3<f64>)> = states
            .iter()
            .flat_map(|s| {
                (0..s.colloc.len()).map(|k| (s.colloc[k], s.colloc_velocity[k], s.normal[k]))
            })
            .collect();
        let ext_v = if use_ext {
            let colloc: Vec<Vector3<f64>> = pts.iter().map(|q| q.0).collect();
            ext.velocities(&colloc)
        } else {
            vec![Vector3::zeros(); pts.len()]
        };
        pts.par_iter()
            .zip(&ext_v)
            .map(|((p, v, n), e)| {
                let mut u = self.onflow(p, t) - v + e;
                if let Some(w) = wake {
                    u += w.velocity(p);
                }
                -u.dot(n)
            })
            .collect()
    }

    fn split(&self, x: &[f64]) -> Vec<Vec<f64>> {
        let mut out = vec![];
        let mut o = 0;
        for l in &self.lattices {
            out.push(x[o..o + l.panels()].to_vec());
            o += l.panels();
        }
        out
    }

    fn te_gamma(&self, s: usize, g: &[f64]) -> Vec<f64> {
        let l = &self.lattices[s];
        g[(l.m - 1) * l.n..].to_vec()
    }

    /// Steady solution on a straight frozen wake of `rows` rows of length `step` each, all of
    /// the trailing-edge circulation. Returns the circulations and the wakes.
    fn solve_steady(
        &mut self,
        states: &[LatticeState],
        step: Vector3<f64>,
        rows: usize,
        ext: &ExternalInduction,
    ) -> Result<(Vec<Vec<f64>>, Vec<SurfaceWake>)> {
        let long = step * rows as f64;
        let kutta: Vec<Vec<[Vector3<f64>; 4]>> = self
            .lattices
            .iter()
            .zip(states)
            .map(|(l, s)| {
                let te = l.trailing_edge(s);
                (0..l.n)
                    .map(|j| [te[j], te[j + 1], te[j + 1] + long, te[j] + long])
                    .collect()
            })
            .collect();
        let rhs = self.rhs(states, 0.0, None, ext);
        let geo = SolveGeometry {
            lattices: &self.lattices,
            states,
            kutta_rings: &kutta,
            core: self.settings.core_radius,
        };
        let x = self.solver.solve(&geo, &rhs)?;
        let gamma = self.split(&x);
        let wakes = self
            .lattices
            .iter()
            .zip(states)
            .enumerate()
            .map(|(s, (l, st))| {
                SurfaceWake::straight(
                    &l.trailing_edge(st),
                    &step,
                    rows,
                    &self.te_gamma(s, &gamma[s]),
                )
            })
            .collect();
        Ok((gamma, wakes))
    }

    fn polars(&self) -> Vec<&crate::polar::SectionPolar> {
        self.surfaces.iter().map(|s| &s.polar).collect()
    }

    fn finish(
        &self,
        states: &[LatticeState],
        gamma: &[Vec<f64>],
        dgamma: Option<&[Vec<f64>]>,
        wakes: &[SurfaceWake],
        t: f64,
        ext: &ExternalInduction,
    ) -> UvlmStepResult {
        let onflow = |p: &Vector3<f64>| self.onflow(p, t);
        let polars = self.polars();
        let use_ext = self.settings.external_induction && !ext.is_empty();
        let mut cache = match self.bound_influence.lock() {
            Ok(g) => g,
            Err(p) => p.into_inner(),
        };
        let out = loads::compute(
            &loads::LoadInput {
                lattices: &self.lattices,
                states,
                gamma,
                dgamma_dt: dgamma,
                wakes,
                polars: &polars,
                external: if use_ext { Some(ext) } else { None },
                onflow: &onflow,
                rho: self.air_density,
                core: self.settings.core_radius,
                theta: self.settings.far_field_ratio,
            },
            &mut cache,
        );
        drop(cache);
        let total_force = out.points.iter().map(|p| p.force).sum();
        let nodal = transfer::to_nodes(
            &out.points,
            &self.lattices,
            states,
            self.geometry.position.len(),
        );
        UvlmStepResult {
            loads: nodal,
            clamped: out.clamped,
            metrics: vec![
                (
                    "uvlm_wake_rows".into(),
                    wakes.iter().map(|w| w.rows).max().unwrap_or(0) as f64,
                ),
                (
                    "uvlm_factorisations".into(),
                    self.solver.factorisations as f64,
                ),
            ],
            columns: out.columns,
            total_force,
        }
    }

    fn remember(&mut self, states: &[LatticeState]) {
        self.state.vertices = states
            .iter()
            .map(|s| s.vertices.iter().map(|v| [v.x, v.y, v.z]).collect())
            .collect();
    }

    /// Outputs at t0: the steady solution with a frozen wake of `wake_rows` rows (start =
    /// steady), or zero loads before an impulsive start.
    pub fn initial(&mut self, m: &BeamMotion, ext: &ExternalInduction) -> Result<UvlmStepResult> {
        match self.settings.start {
            UvlmStart::Steady => self.trim(m, ext),
            UvlmStart::Impulsive => {
                let states = self.states(m);
                self.remember(&states);
                self.state.wakes = self
                    .lattices
                    .iter()
                    .zip(&states)
                    .map(|(l, s)| SurfaceWake::empty(&l.trailing_edge(s)))
                    .collect();
                self.state.gamma = self
                    .lattices
                    .iter()
                    .map(|l| vec![0.0; l.panels()])
                    .collect();
                self.state.started = true;
                Ok(UvlmStepResult {
                    loads: NodalLoadSet::zeros(self.geometry.position.len()),
                    clamped: vec![false; self.lattices.len()],
                    metrics: vec![],
                    columns: vec![],
                    total_force: Vector3::zeros(),
                })
            }
        }
    }

    /// The steady solution on geometry `m` with a frozen straight wake of `wake_rows` rows of
    /// length U·dt, all of the trailing-edge circulation; it becomes the state the next step
    /// starts from (the start = steady outputs, and each iteration of a static trim).
    pub fn trim(&mut self, m: &BeamMotion, ext: &ExternalInduction) -> Result<UvlmStepResult> {
        let states = self.states(m);
        self.remember(&states);
        let step = self.freestream * self.dt;
        let (gamma, wakes) = self.solve_steady(&states, step, self.settings.wake_rows, ext)?;
        let r = self.finish(&states, &gamma, None, &wakes, 0.0, ext);
        self.state.gamma = gamma;
        self.state.wakes = wakes;
        self.state.started = true;
        Ok(r)
    }

    /// Steady solution for rigid geometry `m` (the `steady` driver): a straight wake of
    /// `steady_wake_chords` chords along the free stream. Leaves the unsteady state untouched.
    pub fn steady(&mut self, m: &BeamMotion) -> Result<UvlmStepResult> {
        let states = self.states(m);
        let c = self
            .lattices
            .iter()
            .flat_map(|l| l.stations.iter().map(|s| s.chord))
            .fold(0.0, f64::max);
        let step = self.freestream.normalize() * (self.settings.steady_wake_chords * c);
        let ext = ExternalInduction::default();
        let (gamma, wakes) = self.solve_steady(&states, step, 1, &ext)?;
        Ok(self.finish(&states, &gamma, None, &wakes, 0.0, &ext))
    }

    /// One time step: beam motion `m` at time `t` (since t0), step `dt`.
    pub fn step(
        &mut self,
        m: &BeamMotion,
        t: f64,
        dt: f64,
        ext: &ExternalInduction,
    ) -> Result<UvlmStepResult> {
        if !self.state.started {
            self.initial(m, ext)?;
        }
        let t0 = Instant::now();
        let states = self.states(m);
        // Convect the wake with the onflow (and the induced velocity for a free wake).
        let mut wakes = std::mem::take(&mut self.state.wakes);
        {
            let free = self.settings.free_wake;
            let core = self.settings.core_radius;
            let theta = self.settings.far_field_ratio;
            let prev_gamma = &self.state.gamma;
            let bound: Vec<wake::Segment> = if free {
                self.lattices
                    .iter()
                    .zip(&states)
                    .zip(prev_gamma)
                    .flat_map(|((l, s), g)| {
                        wake::grid_segments(l.m, l.n, &|i, j| s.vertices[l.v(i, j)], &|i, j| {
                            g[i * l.n + j]
                        })
                    })
                    .collect()
            } else {
                vec![]
            };
            let snapshot = if free { wakes.clone() } else { vec![] };
            let field = if free {
                Some(WakeField::new(&snapshot, false, core, theta))
            } else {
                None
            };
            let vel = |p: &Vector3<f64>| {
                let mut v = self.onflow(p, t);
                if let Some(f) = &field {
                    v += f.velocity(p);
                    for s in &bound {
                        v += induced::segment_velocity(p, &s.a, &s.b, core) * s.gamma;
                    }
                }
                v
            };
            for w in wakes.iter_mut() {
                w.convect(dt, &vel);
            }
        }
        for (s, w) in wakes.iter_mut().enumerate() {
            let te = self.lattices[s].trailing_edge(&states[s]);
            w.shed(&te, self.settings.wake_rows);
            // Kutta condition: the new row carries the trailing-edge circulation of the
            // previous step, so the latest shed vorticity sits on the trailing-edge segment,
            // a quarter panel behind the trailing edge (Katz & Plotkin §13.8).
            let te_prev = self.te_gamma(s, &self.state.gamma[s]);
            w.set_first_row(&te_prev);
        }
        let t_lattice = Instant::now();
        let no_kutta: Vec<Vec<[Vector3<f64>; 4]>> = vec![vec![]; self.lattices.len()];
        let rhs = {
            let field = WakeField::new(
                &wakes,
                false,
                self.settings.core_radius,
                self.settings.far_field_ratio,
            );
            self.rhs(&states, t, Some(&field), ext)
        };
        let geo = SolveGeometry {
            lattices: &self.lattices,
            states: &states,
            kutta_rings: &no_kutta,
            core: self.settings.core_radius,
        };
        let t_rhs = Instant::now();
        let x = self.solver.solve(&geo, &rhs)?;
        let t_solve = Instant::now();
        let gamma = self.split(&x);
        let dgamma: Option<Vec<Vec<f64>>> = if self.settings.unsteady_loads {
            Some(
                gamma
                    .iter()
                    .zip(&self.state.gamma)
                    .map(|(g, g0)| g.iter().zip(g0).map(|(a, b)| (a - b) / dt).collect())
                    .collect(),
            )
        } else {
            None
        };
        let r = self.finish(&states, &gamma, dgamma.as_deref(), &wakes, t, ext);
        self.timings = StepTimings {
            lattice: (t_lattice - t0).as_secs_f64(),
            rhs: (t_rhs - t_lattice).as_secs_f64(),
            matrix: self.solver.matrix_seconds,
            lu: self.solver.lu_seconds,
            solve: (t_solve - t_rhs).as_secs_f64(),
            loads: t_solve.elapsed().as_secs_f64(),
        };
        self.state.gamma = gamma;
        self.state.wakes = wakes;
        self.remember(&states);
        Ok(r)
    }

    /// Lattice and wake vorticity of the last evaluation (body frame).
    pub fn vorticity(&self) -> v1::LiftingSurfaceVorticity {
        let surfaces = self
            .lattices
            .iter()
            .enumerate()
            .map(|(s, l)| {
                let w = &self.state.wakes[s];
                v1::SurfaceVorticity {
                    name: l.name.clone(),
                    rows: l.m as u32,
                    cols: l.n as u32,
                    vertex: self.state.vertices[s].iter().flatten().copied().collect(),
                    gamma: self.state.gamma[s].clone(),
                    wake_rows: w.rows as u32,
                    wake_vertex: w.vertices.iter().flatten().copied().collect(),
                    wake_gamma: w.gamma.clone(),
                    core_radius: self.settings.core_radius,
                }
            })
            .collect();
        v1::LiftingSurfaceVorticity {
            frame: v1::Frame::Body as i32,
            surfaces,
            freestream: vec![self.freestream.x, self.freestream.y, self.freestream.z],
        }
    }

    /// The state as JSON (bit-exact round trip).
    pub fn save_json(&self) -> Result<serde_json::Value> {
        serde_json::to_value(&self.state).map_err(|e| AeroError::State(e.to_string()))
    }

    /// Restore a state saved by [`UvlmModel::save_json`].
    pub fn restore_json(&mut self, v: &serde_json::Value) -> Result<()> {
        let st: UvlmState =
            serde_json::from_value(v.clone()).map_err(|e| AeroError::State(e.to_string()))?;
        if st.wakes.len() != self.lattices.len() || st.gamma.len() != self.lattices.len() {
            return Err(AeroError::State(
                "saved state has a different number of surfaces".into(),
            ));
        }
        for (s, l) in self.lattices.iter().enumerate() {
            if st.gamma[s].len() != l.panels() || st.wakes[s].cols != l.n {
                return Err(AeroError::State(format!(
                    "saved state does not match surface `{}`",
                    l.name
                )));
            }
        }
        self.state = st;
        self.solver.invalidate();
        Ok(())
    }
}
