//! Nonlinear dynamics of the strain-based beam: the equations of motion
//! Q_in(ε, ε̇, ε̈) + β·K_FF·ε̇ + K_FF·ε = R_F(ε), with Q_in = Σ J_qᵀ·(inertial load of q)
//! = M_FF·ε̈ + (J_hεᵀ·M·J̇_hε·ε̇ and gyroscopic terms, all kept), integrated by the Newmark
//! method with Newton iterations per step (ref: shared/reference/strain-beam.md "Equations of
//! motion"; Newmark, J. Eng. Mech. Div. 85, 1959).
//!
//! Tangent used by Newton: M_FF(ε)/(β_N·h²) + γ_N/(β_N·h)·β·K_FF + K_FF, factored at the
//! predictor and rebuilt at the current iterate whenever the relative increment shrinks by less
//! than [`REFACTOR_RATIO`] per iteration with more than two iterations still to go (M_FF changes over a step of a moving flexible wing).
//! The load stiffness and the derivatives of the velocity terms are left out of the tangent (not
//! of the residual), so the iterations converge to the exact discrete equations, linearly at a
//! small rate. Undamped stiff local modes ringing at the Nyquist frequency make those missing
//! terms (∂M_FF/∂ε·ε̈ at |ε̈| ~ 1e7) dominate the tangent, which is why the default Newmark
//! parameters carry a little numerical dissipation ([`super::StrainSettings`]).

use nalgebra::Vector6;
use serde::{Deserialize, Serialize};

use super::dense::Cholesky;
use super::inertia::MassPoints;
use super::kinematics::Kinematics;
use super::loads::Loads;
use super::model::StrainBeam;
use super::system::StrainSystem;
use super::StrainError;

/// Contraction of the relative increment above which the tangent is rebuilt at the iterate.
const REFACTOR_RATIO: f64 = 0.25;

/// State of the integrator at one instant.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DynamicState {
    pub time: f64,
    pub strain: Vec<f64>,
    pub rate: Vec<f64>,
    pub accel: Vec<f64>,
}

/// What one step took.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepReport {
    pub iterations: usize,
    /// Final ‖Δε‖∞ / max(‖ε‖∞, 1e-12).
    pub increment: f64,
}

/// J̇·ε̇ in twist form for every node and quadrature point: the directional derivative of the
/// velocity twists along ε̇, by central differences with ‖h·ε̇‖∞ = 1e-6.
pub fn bias_accelerations(
    beam: &StrainBeam,
    eps: &[f64],
    rate: &[f64],
) -> (Vec<Vector6<f64>>, Vec<Vector6<f64>>) {
    let amax = rate.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
    let ne = beam.element_count();
    if amax == 0.0 {
        return (
            vec![Vector6::zeros(); ne + 1],
            vec![Vector6::zeros(); ne * super::kinematics::NG],
        );
    }
    let h = 1e-6 / amax;
    let ep: Vec<f64> = eps.iter().zip(rate).map(|(e, r)| e + h * r).collect();
    let em: Vec<f64> = eps.iter().zip(rate).map(|(e, r)| e - h * r).collect();
    let (np, pp) = Kinematics::evaluate(beam, &ep).twists(beam, rate);
    let (nm, pm) = Kinematics::evaluate(beam, &em).twists(beam, rate);
    let k = 0.5 / h;
    (
        np.iter().zip(&nm).map(|(a, b)| (a - b) * k).collect(),
        pp.iter().zip(&pm).map(|(a, b)| (a - b) * k).collect(),
    )
}

impl StrainSystem {
    /// Q_in(ε, ε̇, ε̈): generalised inertial force, with the kinematics of ε already evaluated.
    pub fn inertial_force(
        &self,
        kin: &Kinematics,
        masses: &MassPoints,
        eps: &[f64],
        rate: &[f64],
        acc: &[f64],
    ) -> Vec<f64> {
        let tw = kin.twists(&self.beam, rate);
        let mut at = kin.twists(&self.beam, acc);
        let bias = bias_accelerations(&self.beam, eps, rate);
        for (a, b) in at.0.iter_mut().zip(&bias.0) {
            *a += b;
        }
        for (a, b) in at.1.iter_mut().zip(&bias.1) {
            *a += b;
        }
        let w = masses.inertial_wrenches(kin, &tw, &at);
        kin.generalised_force(&self.beam, &w.0, &w.1)
    }

    /// Residual of the equations of motion with damping β and the generalised mass at ε.
    pub fn dynamic_residual(
        &self,
        eps: &[f64],
        rate: &[f64],
        acc: &[f64],
        loads: &Loads,
        beta: f64,
    ) -> (Vec<f64>, MassPoints, Kinematics) {
        let kin = Kinematics::evaluate(&self.beam, eps);
        let masses = MassPoints::new(&self.beam, &kin);
        let q_in = self.inertial_force(&kin, &masses, eps, rate, acc);
        let r_ext = loads.generalised_force(&self.beam, &kin, &self.reference, &masses, 1.0);
        let k_eps = self.beam.stiffness_times(eps);
        let k_rate = self.beam.stiffness_times(rate);
        let r = (0..eps.len())
            .map(|i| q_in[i] + beta * k_rate[i] + k_eps[i] - r_ext[i])
            .collect();
        (r, masses, kin)
    }

    /// Consistent initial state: solve M_FF·ε̈₀ = R_F − K_FF·ε₀ − β·K_FF·ε̇₀ − Q_in(ε₀, ε̇₀, 0).
    pub fn initial_state(
        &self,
        time: f64,
        strain: Vec<f64>,
        rate: Vec<f64>,
        loads: &Loads,
    ) -> Result<DynamicState, StrainError> {
        loads.validate(&self.beam)?;
        let zero = vec![0.0; strain.len()];
        let beta = self.damping_at(time);
        let (r, masses, kin) = self.dynamic_residual(&strain, &rate, &zero, loads, beta);
        let m = masses.generalised_mass(&self.beam, &kin);
        let a = Cholesky::new(&m, "generalised mass")?.solve(&r);
        let accel = a.iter().map(|v| -v).collect();
        Ok(DynamicState {
            time,
            strain,
            rate,
            accel,
        })
    }

    /// One Newmark step of length `dt` with the loads held at their given values: modified
    /// Newton iterations with the tangent factored at the predictor and rebuilt while the
    /// iterations contract slowly.
    pub fn step(
        &self,
        state: &DynamicState,
        loads: &Loads,
        dt: f64,
    ) -> Result<(DynamicState, StepReport), StrainError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(StrainError::Load(format!(
                "time step dt = {dt} must be positive"
            )));
        }
        loads.validate(&self.beam)?;
        self.newton_step(state, loads, dt, None, self.settings.dynamic_max_iterations)
    }

    /// Modified Newton iterations of one Newmark step with the given factored tangent, or the
    /// tangent at the predictor when `None`.
    fn newton_step(
        &self,
        state: &DynamicState,
        loads: &Loads,
        dt: f64,
        given: Option<&Cholesky>,
        max_iterations: usize,
    ) -> Result<(DynamicState, StepReport), StrainError> {
        let s = &self.settings;
        let (g, b) = (s.newmark_gamma, s.newmark_beta);
        let n = state.strain.len();
        let (e0, v0, a0) = (&state.strain, &state.rate, &state.accel);
        // Predictor: constant velocity (the constant-acceleration one amplifies the
        // period-two ringing of nearly massless stiff members).
        let mut eps: Vec<f64> = (0..n).map(|i| e0[i] + dt * v0[i]).collect();
        let newmark = |eps: &[f64]| -> (Vec<f64>, Vec<f64>) {
            let acc: Vec<f64> = (0..n)
                .map(|i| (eps[i] - e0[i] - dt * v0[i]) / (b * dt * dt) - (0.5 / b - 1.0) * a0[i])
                .collect();
            let rate: Vec<f64> = (0..n)
                .map(|i| v0[i] + dt * ((1.0 - g) * a0[i] + g * acc[i]))
                .collect();
            (rate, acc)
        };
        let beta = self.damping_at(state.time + dt);
        let scale_k = 1.0 + g / (b * dt) * beta;
        let emax0 = e0.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
        let mut last = f64::INFINITY;
        let mut prev = f64::INFINITY;
        let mut own: Option<Cholesky> = None;
        for it in 1..=max_iterations {
            let (rate, acc) = newmark(&eps);
            let (r, masses, kin) = self.dynamic_residual(&eps, &rate, &acc, loads, beta);
            if r.iter().any(|v| !v.is_finite()) {
                return Err(StrainError::DynamicNotConverged {
                    time: state.time + dt,
                    iterations: it,
                    increment: f64::NAN,
                });
            }
            // Refactor at the current iterate while the contraction is slow (the tangent of
            // the predictor misses how M_FF(ε) changes over the step) and more than two further
            // iterations would be needed at that rate.
            let contraction = last / prev;
            let slow = contraction > REFACTOR_RATIO
                && last * contraction * contraction > s.dynamic_tolerance;
            if given.is_none() && (own.is_none() || slow) {
                let m = masses.generalised_mass(&self.beam, &kin);
                let tangent = m / (b * dt * dt) + &self.stiffness * scale_k;
                own = Some(Cholesky::new(&tangent, "dynamic tangent")?);
            }
            let Some(f) = given.or(own.as_ref()) else {
                return Err(StrainError::Singular("dynamic tangent missing".into()));
            };
            let dx = f.solve(&r);
            let mut dmax = 0.0_f64;
            for (e, d) in eps.iter_mut().zip(&dx) {
                *e -= d;
                dmax = dmax.max(d.abs());
            }
            let emax = eps.iter().fold(emax0, |m, v| m.max(v.abs())).max(1e-12);
            prev = last;
            last = dmax / emax;
            // Converged, or stalled at the round-off floor of the finite-difference velocity
            // terms (no longer shrinking, and within 100× the tolerance).
            let stalled = it >= 4 && last > 0.5 * prev && last < 100.0 * s.dynamic_tolerance;
            if last <= s.dynamic_tolerance || stalled {
                let (rate, accel) = newmark(&eps);
                return Ok((
                    DynamicState {
                        time: state.time + dt,
                        strain: eps,
                        rate,
                        accel,
                    },
                    StepReport {
                        iterations: it,
                        increment: last,
                    },
                ));
            }
        }
        Err(StrainError::DynamicNotConverged {
            time: state.time + dt,
            iterations: max_iterations,
            increment: last,
        })
    }

    /// Kinetic and strain energy of a state: T = ½·ε̇ᵀ·M_FF·ε̇ (summed over the mass points),
    /// U = ½·εᵀ·K_FF·ε.
    pub fn energy(&self, eps: &[f64], rate: &[f64]) -> (f64, f64) {
        let kin = Kinematics::evaluate(&self.beam, eps);
        let masses = MassPoints::new(&self.beam, &kin);
        let tw = kin.twists(&self.beam, rate);
        (
            masses.kinetic_energy(&kin, &tw.0, &tw.1),
            self.beam.strain_energy(eps),
        )
    }
}
