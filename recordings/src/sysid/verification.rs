//! Verification systems with known answers (sysid.md §2 and §3), simulated with the deterministic
//! [`WhiteNoise`] generator; used by the tests and the benchmark.

use faer::{Mat, Side};

use super::discretise::zoh;
use super::noise::WhiteNoise;
use super::{IdData, ReferenceModes, SysidError};

/// The fourth-order, two-input, two-output demo system of Van Overschee & De Moor's `sub_demo.m`
/// (sysid.md §2): (A, B, C, D), unit sample time.
pub fn vodm_demo_system() -> (Mat<f64>, Mat<f64>, Mat<f64>, Mat<f64>) {
    let a = [
        [0.603, 0.603, 0.0, 0.0],
        [-0.603, 0.603, 0.0, 0.0],
        [0.0, 0.0, -0.603, -0.603],
        [0.0, 0.0, 0.603, -0.603],
    ];
    let b = [
        [1.1650, -0.6965],
        [0.6268, 1.6961],
        [0.0751, 0.0591],
        [0.3516, 1.7971],
    ];
    let c = [
        [0.2641, -1.4462, 1.2460, 0.5774],
        [0.8717, -0.7012, -0.6390, -0.3600],
    ];
    let d = [[-0.1356, -1.2704], [-1.3493, 0.9846]];
    (
        Mat::from_fn(4, 4, |i, j| a[i][j]),
        Mat::from_fn(4, 2, |i, j| b[i][j]),
        Mat::from_fn(2, 4, |i, j| c[i][j]),
        Mat::from_fn(2, 2, |i, j| d[i][j]),
    )
}

/// Response from rest of a discrete system (A, B, C, D) to the inputs `us[k]`.
pub fn simulate_inputs(
    a: &Mat<f64>,
    b: &Mat<f64>,
    c: &Mat<f64>,
    d: &Mat<f64>,
    us: &[Vec<f64>],
) -> Vec<Vec<f64>> {
    let (n, m, l) = (a.nrows(), b.ncols(), c.nrows());
    let mut x = vec![0.0; n];
    let mut ys = Vec::with_capacity(us.len());
    for u in us {
        let y: Vec<f64> = (0..l)
            .map(|r| {
                (0..n).map(|s| c[(r, s)] * x[s]).sum::<f64>()
                    + (0..m).map(|j| d[(r, j)] * u[j]).sum::<f64>()
            })
            .collect();
        x = (0..n)
            .map(|r| {
                (0..n).map(|s| a[(r, s)] * x[s]).sum::<f64>()
                    + (0..m).map(|j| b[(r, j)] * u[j]).sum::<f64>()
            })
            .collect();
        ys.push(y);
    }
    ys
}

/// Noise-free response of a discrete system (A, B, C, D) from rest to unit white-noise inputs (seeded).
pub fn simulate_white_noise(
    a: &Mat<f64>,
    b: &Mat<f64>,
    c: &Mat<f64>,
    d: &Mat<f64>,
    samples: usize,
    seed: u64,
) -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
    let mut g = WhiteNoise::new(seed);
    let us: Vec<Vec<f64>> = (0..samples)
        .map(|_| (0..b.ncols()).map(|_| g.normal()).collect())
        .collect();
    let ys = simulate_inputs(a, b, c, d, &us);
    (us, ys)
}

/// The 5-DOF shear frame of pyOMA2's `example_data` (sysid.md §3): M = 25.91·I₅ kg, springs k = 1e4 N/m
/// chaining DOFs 1–2–3–4–5 with DOF 5 tied to ground, K = k·tridiag(−1, [1, 2, 2, 2, 2], −1), modal damping
/// ζ = 0.02 on every mode, C = M·Φ·diag(2ζω)·Φᵀ·M with Φ mass-normalised.
#[derive(Clone, Debug)]
pub struct ShearFrame {
    /// Storey mass, kg.
    pub mass: f64,
    /// Spring stiffness, N/m.
    pub stiffness: f64,
    /// Modal damping ratio.
    pub zeta: f64,
}

impl Default for ShearFrame {
    fn default() -> Self {
        Self {
            mass: 25.91,
            stiffness: 1.0e4,
            zeta: 0.02,
        }
    }
}

/// A discrete model without feedthrough: (A_d, B_d, C_d).
pub type DiscreteModel = (Mat<f64>, Mat<f64>, Mat<f64>);

/// Number of degrees of freedom of the shear frame.
pub const SHEAR_FRAME_DOFS: usize = 5;

impl ShearFrame {
    fn k_matrix(&self) -> Mat<f64> {
        let n = SHEAR_FRAME_DOFS;
        Mat::from_fn(n, n, |i, j| {
            if i == j {
                self.stiffness * if i == 0 { 1.0 } else { 2.0 }
            } else if i.abs_diff(j) == 1 {
                -self.stiffness
            } else {
                0.0
            }
        })
    }

    /// Undamped natural frequencies (Hz, ascending) and unit-norm mode shapes of K·φ = ω²·M·φ.
    pub fn modes(&self) -> Result<ReferenceModes, SysidError> {
        let n = SHEAR_FRAME_DOFS;
        let kovm = self.k_matrix() * faer::Scale(1.0 / self.mass);
        let evd = kovm
            .self_adjoint_eigen(Side::Lower)
            .map_err(|_| SysidError::Numerical("shear-frame eigenproblem"))?;
        let w2: Vec<f64> = evd.S().column_vector().iter().copied().collect();
        let v = evd.U();
        Ok(ReferenceModes {
            frequencies_hz: w2
                .iter()
                .map(|x| x.sqrt() / (2.0 * std::f64::consts::PI))
                .collect(),
            shapes: (0..n)
                .map(|q| (0..n).map(|i| v[(i, q)]).collect())
                .collect(),
        })
    }

    /// ZOH model (A_d, B_d, C_d) with dt, state [q; q̇], a force input on every DOF and displacement outputs.
    pub fn discrete(&self, dt: f64) -> Result<DiscreteModel, SysidError> {
        let n = SHEAR_FRAME_DOFS;
        let modes = self.modes()?;
        // C = m·V·diag(2ζω)·Vᵀ for M = m·I and orthonormal V.
        let mut cdamp = Mat::<f64>::zeros(n, n);
        for (q, f) in modes.frequencies_hz.iter().enumerate() {
            let w = 2.0 * std::f64::consts::PI * f;
            for i in 0..n {
                for j in 0..n {
                    cdamp[(i, j)] +=
                        self.mass * 2.0 * self.zeta * w * modes.shapes[q][i] * modes.shapes[q][j];
                }
            }
        }
        let k = self.k_matrix();
        let ac = Mat::from_fn(2 * n, 2 * n, |i, j| match (i < n, j < n) {
            (true, true) => 0.0,
            (true, false) => (i == j - n) as u8 as f64,
            (false, true) => -k[(i - n, j)] / self.mass,
            (false, false) => -cdamp[(i - n, j - n)] / self.mass,
        });
        let bc = Mat::from_fn(2 * n, n, |i, j| {
            if i >= n && i - n == j {
                1.0 / self.mass
            } else {
                0.0
            }
        });
        let (ad, bd) = zoh(ac.as_ref(), bc.as_ref(), dt);
        let cd = Mat::from_fn(n, 2 * n, |i, j| (i == j) as u8 as f64);
        Ok((ad, bd, cd))
    }

    /// Response from rest to steps of the given amplitudes (N) on the given DOFs (0-based), all switched on at
    /// `t_step`: the shape of the paper's X-HALE verification run (§4.2), with linearly dependent inputs.
    pub fn step_response(
        &self,
        samples: usize,
        dt: f64,
        t_step: f64,
        loads: &[(usize, f64)],
    ) -> Result<IdData, SysidError> {
        let n = SHEAR_FRAME_DOFS;
        let (ad, bd, cd) = self.discrete(dt)?;
        let dd = Mat::<f64>::zeros(n, n);
        let on = |k: usize| k as f64 * dt >= t_step - 1e-9 * dt;
        let us: Vec<Vec<f64>> = (0..samples)
            .map(|k| {
                loads
                    .iter()
                    .map(|&(_, f)| if on(k) { f } else { 0.0 })
                    .collect()
            })
            .collect();
        let full: Vec<Vec<f64>> = us
            .iter()
            .map(|u| {
                let mut v = vec![0.0; n];
                for (&(dof, _), f) in loads.iter().zip(u) {
                    v[dof] = *f;
                }
                v
            })
            .collect();
        let ys = simulate_inputs(&ad, &bd, &cd, &dd, &full);
        IdData::new(
            0.0,
            dt,
            loads
                .iter()
                .map(|(dof, _)| format!("F{}", dof + 1))
                .collect(),
            us,
            (1..=n).map(|i| format!("q{i}")).collect(),
            ys,
        )
    }

    /// Simulate `samples` steps of dt from rest under independent unit white-noise forces on every DOF (seed
    /// `input_seed`), ZOH-discretised; outputs are the displacements plus Gaussian noise of `noise_fraction`
    /// × each channel's standard deviation (seed `noise_seed`).
    pub fn simulate(
        &self,
        samples: usize,
        dt: f64,
        input_seed: u64,
        noise_fraction: f64,
        noise_seed: u64,
    ) -> Result<IdData, SysidError> {
        let n = SHEAR_FRAME_DOFS;
        let (ad, bd, cd) = self.discrete(dt)?;
        let dd = Mat::<f64>::zeros(n, n);
        let (us, mut ys) = simulate_white_noise(&ad, &bd, &cd, &dd, samples, input_seed);
        if noise_fraction > 0.0 {
            let mut g = WhiteNoise::new(noise_seed);
            for ch in 0..n {
                let mean = ys.iter().map(|y| y[ch]).sum::<f64>() / samples as f64;
                let sd = (ys.iter().map(|y| (y[ch] - mean).powi(2)).sum::<f64>() / samples as f64)
                    .sqrt();
                for y in ys.iter_mut() {
                    y[ch] += noise_fraction * sd * g.normal();
                }
            }
        }
        IdData::new(
            0.0,
            dt,
            (1..=n).map(|i| format!("F{i}")).collect(),
            us,
            (1..=n).map(|i| format!("q{i}")).collect(),
            ys,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Shear-frame undamped frequencies against the closed form f_n = (1/π)√(k/m)·sin((2n−1)π/22) and the
    /// table of sysid.md §3 (0.889952, 2.597758, 4.095108, 5.260697, 6.000096 Hz), tolerance 1e-6 Hz.
    #[test]
    fn shear_frame_frequencies() {
        // ref: shared/reference/sysid.md §3
        let m = ShearFrame::default().modes().unwrap();
        let table = [0.889952, 2.597758, 4.095108, 5.260697, 6.000096];
        for (q, f) in m.frequencies_hz.iter().enumerate() {
            let closed = (1.0e4_f64 / 25.91).sqrt() / std::f64::consts::PI
                * ((2.0 * (q + 1) as f64 - 1.0) * std::f64::consts::PI / 22.0).sin();
            assert!(
                (f - closed).abs() < 1e-9,
                "mode {q}: {f} vs closed form {closed}"
            );
            assert!(
                (f - table[q]).abs() < 1e-6,
                "mode {q}: {f} vs table {}",
                table[q]
            );
        }
    }
}
