//! Proper orthogonal decomposition of the displacement snapshots (paper §3.2, eqs. 22–24).
//!
//! The snapshot matrix M (m degrees of freedom × n snapshots) holds the displacements relative to a reference
//! configuration. Its thin SVD M = U·Σ·Vᵀ (eq. 22) gives the POD modes (columns of U); keeping p of them,
//! M ≈ U_r·Σ_r·V_rᵀ (eq. 23), and the identification is fed the p × n coefficient matrix N = Σ_r·V_rᵀ = U_rᵀ·M
//! (eq. 24). Physical mode shapes come back as U_r·(C·E) (eq. 29).

use faer::Mat;
use serde::{Deserialize, Serialize};

use super::SysidError;

/// The configuration the displacements are measured from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum PodReference {
    /// The first snapshot of the window (the recording's first step: the equilibrium of a run that starts
    /// at rest).
    First,
    /// The snapshot nearest to this time, s (the equilibrium before a perturbation).
    AtTime(f64),
    /// The mean of the snapshots (mean-removed POD).
    Mean,
    /// No reference: the outputs already are displacements.
    Zero,
}

/// How many POD modes p to keep.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum PodRank {
    /// Exactly this many modes.
    Modes(usize),
    /// The fewest modes whose cumulative energy Σ_{k≤p} σ_k² / Σ σ_k² reaches this fraction (e.g. 0.99).
    Energy(f64),
}

/// POD settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PodOptions {
    /// Reference configuration of the displacements.
    pub reference: PodReference,
    /// Number of modes kept.
    pub rank: PodRank,
    /// A mode dropped by the energy rule counts as present in the data (and triggers a warning) when its own
    /// energy fraction σ_k²/Σσ² is above this.
    pub warn_energy: f64,
}

impl Default for PodOptions {
    fn default() -> Self {
        Self {
            reference: PodReference::First,
            rank: PodRank::Energy(0.99),
            warn_energy: 1e-3,
        }
    }
}

/// The POD of a snapshot record.
#[derive(Clone, Debug, Serialize)]
pub struct Pod {
    /// Reference configuration subtracted from every snapshot (one value per degree of freedom).
    #[serde(skip)]
    pub reference: Vec<f64>,
    /// Index of the reference snapshot, when the reference is a snapshot.
    pub reference_sample: Option<usize>,
    /// All singular values σ_k of M, descending.
    pub singular_values: Vec<f64>,
    /// Energy fraction of each mode, σ_k²/Σσ².
    pub energy: Vec<f64>,
    /// Cumulative energy fraction.
    pub cumulative_energy: Vec<f64>,
    /// Number of modes kept, p.
    pub rank: usize,
    /// POD modes kept, U_r (m × p), orthonormal columns.
    #[serde(skip)]
    pub modes: Mat<f64>,
    /// Coefficients N = U_rᵀ·M (p × n snapshots), eq. 24.
    #[serde(skip)]
    pub coefficients: Mat<f64>,
    /// Warnings, e.g. modes present in the data but dropped by the energy rule.
    pub warnings: Vec<String>,
}

/// POD of the snapshots `snapshots[k]` (one vector of m degrees of freedom per time t0 + k·dt).
pub fn pod(snapshots: &[Vec<f64>], t0: f64, dt: f64, opts: &PodOptions) -> Result<Pod, SysidError> {
    let n = snapshots.len();
    if n < 2 {
        return Err(SysidError::Pod(format!(
            "{n} snapshots: at least 2 are needed"
        )));
    }
    let m = snapshots[0].len();
    if m == 0 {
        return Err(SysidError::MissingOutputs);
    }
    if let Some((k, s)) = snapshots.iter().enumerate().find(|(_, s)| s.len() != m) {
        return Err(SysidError::ChannelCount {
            what: "output",
            sample: k,
            expected: m,
            found: s.len(),
        });
    }
    if !(opts.warn_energy >= 0.0 && opts.warn_energy < 1.0) {
        return Err(SysidError::BadOption {
            name: "pod.warn_energy",
            message: "must be in [0, 1)".into(),
        });
    }
    let (reference, reference_sample) = match opts.reference {
        PodReference::First => (snapshots[0].clone(), Some(0)),
        PodReference::AtTime(t) => {
            if !t.is_finite() {
                return Err(SysidError::BadOption {
                    name: "pod.reference",
                    message: format!("time {t}"),
                });
            }
            let k = (((t - t0) / dt).round().max(0.0) as usize).min(n - 1);
            (snapshots[k].clone(), Some(k))
        }
        PodReference::Mean => {
            let mut mean = vec![0.0; m];
            for s in snapshots {
                for (a, b) in mean.iter_mut().zip(s) {
                    *a += b;
                }
            }
            mean.iter_mut().for_each(|a| *a /= n as f64);
            (mean, None)
        }
        PodReference::Zero => (vec![0.0; m], None),
    };
    let snap = Mat::from_fn(m, n, |i, k| snapshots[k][i] - reference[i]);
    let svd = snap
        .thin_svd()
        .map_err(|_| SysidError::Numerical("SVD (POD)"))?;
    let sv: Vec<f64> = svd.S().column_vector().iter().copied().collect();
    let total: f64 = sv.iter().map(|s| s * s).sum();
    if total.is_nan() || total <= 0.0 {
        return Err(SysidError::Pod(
            "the displacements do not vary from the reference: nothing to decompose".into(),
        ));
    }
    let energy: Vec<f64> = sv.iter().map(|s| s * s / total).collect();
    let mut cumulative = Vec::with_capacity(energy.len());
    let mut acc = 0.0;
    for e in &energy {
        acc += e;
        cumulative.push(acc);
    }
    let available = sv.len();
    let mut warnings = Vec::new();
    let rank = match opts.rank {
        PodRank::Modes(p) => {
            if p == 0 || p > available {
                return Err(SysidError::BadOption {
                    name: "pod",
                    message: format!(
                        "{p} POD modes asked for; the data have between 1 and {available}"
                    ),
                });
            }
            p
        }
        PodRank::Energy(e) => {
            if !(e > 0.0 && e <= 1.0) {
                return Err(SysidError::BadOption {
                    name: "energy",
                    message: format!("energy threshold {e} must be in (0, 1]"),
                });
            }
            let p = cumulative
                .iter()
                .position(|&c| c >= e - 1e-12)
                .map_or(available, |k| k + 1);
            let dropped: Vec<String> = (p..available)
                .filter(|&k| energy[k] > opts.warn_energy)
                .map(|k| format!("{} ({:.3} %)", k + 1, 100.0 * energy[k]))
                .collect();
            if !dropped.is_empty() {
                let msg = format!(
                    "the {:.2} % energy rule keeps {p} POD modes and drops mode(s) {} that the data contain \
                     (energy above {:.3} %); at most {p} modes can be identified well — use more POD modes to \
                     keep them",
                    100.0 * e,
                    dropped.join(", "),
                    100.0 * opts.warn_energy
                );
                tracing::warn!("{msg}");
                warnings.push(msg);
            }
            p
        }
    };
    let modes = svd.U().get(.., 0..rank).to_owned();
    let coefficients = modes.transpose() * &snap;
    Ok(Pod {
        reference,
        reference_sample,
        singular_values: sv,
        energy,
        cumulative_energy: cumulative,
        rank,
        modes,
        coefficients,
        warnings,
    })
}

impl Pod {
    /// Physical shape U_r·φ of a vector φ of POD coefficients (eq. 29), real part.
    pub fn expand(&self, phi: &[f64]) -> Vec<f64> {
        let m = self.modes.nrows();
        (0..m)
            .map(|i| (0..self.rank).map(|q| self.modes[(i, q)] * phi[q]).sum())
            .collect()
    }

    /// Snapshots as sample-major POD coefficients, `out[k][q]`.
    pub fn coefficient_samples(&self) -> Vec<Vec<f64>> {
        (0..self.coefficients.ncols())
            .map(|k| (0..self.rank).map(|q| self.coefficients[(q, k)]).collect())
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two standing waves with known amplitudes: u(x,t) = 3·sin(πx)·cos(ω₁t) + 0.3·sin(2πx)·cos(ω₂t).
    /// The snapshot matrix is (to sampling accuracy) rank 2 and σ₂/σ₁ ≈ 0.1, so the energy fractions are
    /// ≈ 1/1.01 and 0.01/1.01 (analytic: orthogonal spatial and temporal functions).
    fn standing_waves() -> Vec<Vec<f64>> {
        let nx = 21;
        let nt = 400;
        (0..nt)
            .map(|k| {
                let t = k as f64 * 0.01;
                (0..nx)
                    .map(|i| {
                        let x = i as f64 / (nx - 1) as f64;
                        3.0 * (std::f64::consts::PI * x).sin()
                            * (2.0 * std::f64::consts::PI * t).cos()
                            + 0.3
                                * (2.0 * std::f64::consts::PI * x).sin()
                                * (2.0 * std::f64::consts::PI * 3.0 * t).cos()
                    })
                    .collect()
            })
            .collect()
    }

    #[test]
    fn energy_rank_and_warning() {
        let snaps = standing_waves();
        // 4 whole periods of both waves: the temporal functions are orthogonal, energy ratio = (0.3/3)² = 0.01.
        let opts = PodOptions {
            reference: PodReference::Zero,
            rank: PodRank::Energy(0.999),
            warn_energy: 1e-3,
        };
        let p = pod(&snaps, 0.0, 0.01, &opts).unwrap();
        assert_eq!(p.rank, 2);
        let expected = 0.01 / 1.01;
        assert!(
            (p.energy[1] - expected).abs() < 1e-6,
            "energy[1] = {} vs {expected}",
            p.energy[1]
        );
        assert!(
            p.energy[2] < 1e-20,
            "rank-2 data: energy[2] = {}",
            p.energy[2]
        );
        assert!(p.warnings.is_empty());
        // A 95 % rule keeps one mode and drops a mode of ~1 % energy: a warning.
        let opts = PodOptions {
            rank: PodRank::Energy(0.95),
            ..opts
        };
        let p = pod(&snaps, 0.0, 0.01, &opts).unwrap();
        assert_eq!(p.rank, 1);
        assert_eq!(p.warnings.len(), 1, "{:?}", p.warnings);
        // Reconstruction with p = 2 is exact: N = U_rᵀ·M, U_r·N = M (tolerance 1e-12).
        let p2 = pod(
            &snaps,
            0.0,
            0.01,
            &PodOptions {
                rank: PodRank::Modes(2),
                ..opts
            },
        )
        .unwrap();
        for k in [0, 17, 399] {
            let phi: Vec<f64> = (0..2).map(|q| p2.coefficients[(q, k)]).collect();
            let back = p2.expand(&phi);
            for (a, b) in back.iter().zip(&snaps[k]) {
                assert!((a - b).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn bad_settings_are_errors() {
        let snaps = standing_waves();
        let o = PodOptions {
            rank: PodRank::Modes(0),
            ..Default::default()
        };
        assert!(matches!(
            pod(&snaps, 0.0, 0.01, &o),
            Err(SysidError::BadOption { .. })
        ));
        let o = PodOptions {
            rank: PodRank::Energy(1.5),
            ..Default::default()
        };
        assert!(matches!(
            pod(&snaps, 0.0, 0.01, &o),
            Err(SysidError::BadOption { .. })
        ));
        let flat = vec![vec![1.0; 4]; 10];
        assert!(matches!(
            pod(&flat, 0.0, 0.01, &PodOptions::default()),
            Err(SysidError::Pod(_))
        ));
    }
}
