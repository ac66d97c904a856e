//! Modal parameters of an identified discrete-time model (sysid.md §1; paper §3.2, eqs. 27–29 corrected).
//!
//! For each eigenvalue λ_d of A: λ_c = ln(λ_d)/Δt = −ζω_n ± iω_n√(1−ζ²), the undamped natural frequency
//! f_n = |λ_c|/2π and the damping ratio ζ = −Re(λ_c)/|λ_c|. (The paper's eqs. 27–28 print Re and Im the wrong
//! way round.) Mode shapes are φ = C·ψ for the eigenvector ψ, and with POD outputs U_r·C·ψ (eq. 29).

use faer::{Mat, MatRef};
use serde::{Deserialize, Serialize};

use super::n4sid::StateSpace;
use super::SysidError;

/// Complex number as (re, im), enough arithmetic for poles and shapes.
pub type Cplx = (f64, f64);

/// Continuous-time pole λ_c = ln(λ_d)/Δt (principal logarithm), sysid.md §1.
pub fn continuous_pole(lambda_d: Cplx, dt: f64) -> Cplx {
    let (re, im) = lambda_d;
    let modulus = re.hypot(im);
    (modulus.ln() / dt, im.atan2(re) / dt)
}

/// Undamped natural frequency f_n = |λ_c|/2π (Hz) and damping ratio ζ = −Re(λ_c)/|λ_c| of a continuous pole.
pub fn frequency_damping(lambda_c: Cplx) -> (f64, f64) {
    let w = lambda_c.0.hypot(lambda_c.1);
    if w == 0.0 {
        return (0.0, 1.0);
    }
    (w / (2.0 * std::f64::consts::PI), -lambda_c.0 / w)
}

/// Why a pole is or is not a structural mode.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PoleStatus {
    /// Complex pole with Im > 0, a conjugate partner and ζ_min < ζ < ζ_max: a candidate vibration mode.
    Physical,
    /// The Im < 0 member of a conjugate pair (reported through its partner).
    Conjugate,
    /// A real eigenvalue, or a complex one without a conjugate partner (real positive λ_d gives ζ = 1, real
    /// negative λ_d the Nyquist frequency).
    Unpaired,
    /// ζ ≤ ζ_min (0 by default): not decaying (unstable, or undamped within round-off).
    NonPositiveDamping,
    /// ζ ≥ ζ_max.
    OverDamped,
    /// Above the band of interest (`ModalOptions::max_frequency_hz`).
    OutOfBand,
    /// Growing (ζ < 0) but not found at the neighbouring model orders: a spare pole of this
    /// order, not a mode (see [`crate::sysid::identify::identify`]).
    Unconfirmed,
}

/// One eigenvalue of A with its modal parameters.
#[derive(Clone, Debug, Serialize)]
pub struct Pole {
    /// Discrete eigenvalue λ_d (re, im).
    pub discrete: Cplx,
    /// Continuous eigenvalue λ_c = ln(λ_d)/Δt (re, im), 1/s.
    pub continuous: Cplx,
    /// Undamped natural frequency |λ_c|/2π, Hz.
    pub frequency_hz: f64,
    /// Damped frequency |Im λ_c|/2π, Hz.
    pub damped_frequency_hz: f64,
    /// Damping ratio −Re(λ_c)/|λ_c|.
    pub damping_ratio: f64,
    /// Filter verdict.
    pub status: PoleStatus,
    /// Euclidean norm of the column of C·E for the unit-norm eigenvector (the paper's selection measure).
    pub output_norm: f64,
    /// Output-space shape C·ψ (complex, one entry per model output).
    #[serde(skip)]
    pub output_shape: Vec<Cplx>,
}

/// Spurious-pole filtering settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ModalOptions {
    /// Largest damping ratio of a structural mode.
    pub zeta_max: f64,
    /// Poles with ζ ≤ zeta_min are rejected. The default 0 keeps decaying modes only (0 < ζ < ζ_max); an
    /// undamped structure (identified ζ scatters around 0) or a flutter study (unstable modes, ζ < 0) needs a
    /// negative value, e.g. −0.01 or −ζ_max.
    pub zeta_min: f64,
    /// Number of modes kept by the column-norm rule; `None` keeps as many as there are POD modes (or outputs):
    /// "the number of frequencies determined should be no more than the number of POD modes" (paper §3.2).
    pub max_modes: Option<usize>,
    /// Poles above this undamped frequency (Hz) are not modes of interest: with a negative
    /// `zeta_min` it keeps the spare poles a model places in the noise or at a forced
    /// harmonic (growing or not) out of the selection. `None`: every frequency.
    pub max_frequency_hz: Option<f64>,
}

impl Default for ModalOptions {
    fn default() -> Self {
        Self {
            zeta_max: 0.25,
            zeta_min: 0.0,
            max_modes: None,
            max_frequency_hz: None,
        }
    }
}

/// All eigenvalues of the model's A with frequencies, damping, the column-of-C·E norms and the filter verdicts.
pub fn poles(ss: &StateSpace, opts: &ModalOptions) -> Result<Vec<Pole>, SysidError> {
    let (zeta_min, zeta_max) = (opts.zeta_min, opts.zeta_max);
    let n = ss.order();
    let evd =
        ss.a.eigen()
            .map_err(|_| SysidError::Numerical("eigen-decomposition of A"))?;
    let vals: Vec<Cplx> = evd
        .S()
        .column_vector()
        .iter()
        .map(|z| (z.re, z.im))
        .collect();
    let vecs = evd.U();
    let l = ss.c.nrows();
    let scale = vals
        .iter()
        .map(|z| z.0.hypot(z.1))
        .fold(0.0, f64::max)
        .max(1e-300);
    let pair_tol = 1e-9 * scale;
    let mut out = Vec::with_capacity(n);
    for (q, &ld) in vals.iter().enumerate() {
        // Unit-norm eigenvector ψ and C·ψ.
        let norm = (0..n)
            .map(|s| vecs[(s, q)].re.powi(2) + vecs[(s, q)].im.powi(2))
            .sum::<f64>()
            .sqrt();
        let psi: Vec<Cplx> = (0..n)
            .map(|s| (vecs[(s, q)].re / norm, vecs[(s, q)].im / norm))
            .collect();
        let shape: Vec<Cplx> = (0..l)
            .map(|r| {
                psi.iter().enumerate().fold((0.0, 0.0), |acc, (s, p)| {
                    (acc.0 + ss.c[(r, s)] * p.0, acc.1 + ss.c[(r, s)] * p.1)
                })
            })
            .collect();
        let output_norm = shape
            .iter()
            .map(|z| z.0 * z.0 + z.1 * z.1)
            .sum::<f64>()
            .sqrt();
        let lc = continuous_pole(ld, ss.dt);
        let (f, zeta) = frequency_damping(lc);
        let has_partner = vals.iter().enumerate().any(|(p, z)| {
            p != q && (z.0 - ld.0).abs() <= pair_tol && (z.1 + ld.1).abs() <= pair_tol
        });
        let status = if ld.1.abs() <= pair_tol || !has_partner {
            PoleStatus::Unpaired
        } else if ld.1 < 0.0 {
            PoleStatus::Conjugate
        } else if opts.max_frequency_hz.is_some_and(|fmax| f > fmax) {
            PoleStatus::OutOfBand
        } else if zeta <= zeta_min {
            PoleStatus::NonPositiveDamping
        } else if zeta >= zeta_max {
            PoleStatus::OverDamped
        } else {
            PoleStatus::Physical
        };
        out.push(Pole {
            discrete: ld,
            continuous: lc,
            frequency_hz: f,
            damped_frequency_hz: lc.1.abs() / (2.0 * std::f64::consts::PI),
            damping_ratio: zeta,
            status,
            output_norm,
            output_shape: shape,
        });
    }
    Ok(out)
}

/// The paper's rule (§4.2): of the physical poles, keep the `count` whose columns of C·E have the largest
/// Euclidean norms; returned in increasing frequency.
pub fn select_by_output_norm(poles: &[Pole], count: usize) -> Vec<Pole> {
    let mut phys: Vec<&Pole> = poles
        .iter()
        .filter(|p| p.status == PoleStatus::Physical)
        .collect();
    phys.sort_by(|a, b| b.output_norm.total_cmp(&a.output_norm));
    phys.truncate(count);
    let mut sel: Vec<Pole> = phys.into_iter().cloned().collect();
    sel.sort_by(|a, b| a.frequency_hz.total_cmp(&b.frequency_hz));
    sel
}

/// Real mode shape from a complex one (the rotation of Rainieri & Fabbrocino cited in paper §3.2): rotate φ
/// by the angle θ that maximises ‖Re(e^{−iθ}φ)‖, tan 2θ = 2aᵀb/(aᵀa − bᵀb) for φ = a + ib, keep the real part,
/// scale to unit Euclidean norm with the largest component positive. Also returns the complexity
/// ‖Im‖/‖Re‖ after the rotation (0 for a classically damped mode).
pub fn real_shape(phi: &[Cplx]) -> (Vec<f64>, f64) {
    let aa: f64 = phi.iter().map(|z| z.0 * z.0).sum();
    let bb: f64 = phi.iter().map(|z| z.1 * z.1).sum();
    let ab: f64 = phi.iter().map(|z| z.0 * z.1).sum();
    let theta = 0.5 * (2.0 * ab).atan2(aa - bb);
    let (c, s) = (theta.cos(), theta.sin());
    let re: Vec<f64> = phi.iter().map(|z| z.0 * c + z.1 * s).collect();
    let im: Vec<f64> = phi.iter().map(|z| z.1 * c - z.0 * s).collect();
    let nre = re.iter().map(|x| x * x).sum::<f64>().sqrt();
    let nim = im.iter().map(|x| x * x).sum::<f64>().sqrt();
    if nre == 0.0 {
        return (re, f64::INFINITY);
    }
    let big = re
        .iter()
        .copied()
        .fold(0.0_f64, |m, x| if x.abs() > m.abs() { x } else { m });
    let sign = if big < 0.0 { -1.0 } else { 1.0 };
    (re.iter().map(|x| sign * x / nre).collect(), nim / nre)
}

/// Modal assurance criterion of two real shapes, MAC = (aᵀb)²/((aᵀa)(bᵀb)) (sysid.md §1).
pub fn mac(a: &[f64], b: &[f64]) -> f64 {
    let ab: f64 = a.iter().zip(b).map(|(x, y)| x * y).sum();
    let aa: f64 = a.iter().map(|x| x * x).sum();
    let bb: f64 = b.iter().map(|x| x * x).sum();
    if aa == 0.0 || bb == 0.0 {
        return 0.0;
    }
    ab * ab / (aa * bb)
}

/// MAC of two complex shapes, |aᴴb|²/((aᴴa)(bᴴb)).
pub fn mac_complex(a: &[Cplx], b: &[Cplx]) -> f64 {
    let (mut re, mut im) = (0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        // conj(x)·y
        re += x.0 * y.0 + x.1 * y.1;
        im += x.0 * y.1 - x.1 * y.0;
    }
    let aa: f64 = a.iter().map(|z| z.0 * z.0 + z.1 * z.1).sum();
    let bb: f64 = b.iter().map(|z| z.0 * z.0 + z.1 * z.1).sum();
    if aa == 0.0 || bb == 0.0 {
        return 0.0;
    }
    (re * re + im * im) / (aa * bb)
}

/// The model the fits simulate: `ss` without the growing poles that are not modes (out of
/// band, unconfirmed, or below ζ_min). Such a spare pole is where a model puts a forced rotor
/// harmonic a few per cent unstable (117.7 Hz at ζ = −0.033 grows as e^{24 t}), and simulated
/// over a record of seconds it swamps every output. Each dropped eigenvalue λ_i goes with its
/// spectral projector P = Σ v_i w_iᵀ (v_i the eigenvectors, w_iᵀ the rows of V⁻¹):
/// A' = A(I − P), B' = (I − P)B, C and D kept, so the other poles, their shapes and the gains
/// through them are unchanged. The growing modes a flutter study keeps (`Physical`) stay.
/// Returns the model and the dropped poles as (f Hz, ζ), one per conjugate pair; with none to
/// drop, `ss` itself.
pub fn without_spare_growth(
    ss: &StateSpace,
    poles: &[Pole],
) -> Result<(StateSpace, Vec<(f64, f64)>), SysidError> {
    use faer::c64;
    use faer::linalg::solvers::DenseSolveCore;
    let n = ss.order();
    let scale = poles
        .iter()
        .map(|p| p.discrete.0.hypot(p.discrete.1))
        .fold(0.0, f64::max)
        .max(1e-300);
    let tol = 1e-9 * scale;
    // A mode and its conjugate share Re λ and |Im λ|.
    let is_mode = |z: c64| {
        poles.iter().any(|p| {
            p.status == PoleStatus::Physical
                && (p.discrete.0 - z.re).abs() <= tol
                && (p.discrete.1.abs() - z.im.abs()).abs() <= tol
        })
    };
    let evd =
        ss.a.eigen()
            .map_err(|_| SysidError::Numerical("eigen-decomposition of A"))?;
    let vals: Vec<c64> = evd.S().column_vector().iter().copied().collect();
    let drop: Vec<usize> = (0..n)
        .filter(|&q| vals[q].norm() > 1.0 && !is_mode(vals[q]))
        .collect();
    if drop.is_empty() {
        return Ok((ss.clone(), Vec::new()));
    }
    let v = evd.U();
    let w = v.partial_piv_lu().inverse();
    // A nearly defective A (two eigenvectors almost parallel) has no trustworthy V⁻¹: then the
    // fits simulate the whole model, as before.
    let mut residual = 0.0f64;
    for r in 0..n {
        for c in 0..n {
            let vw: c64 = (0..n).map(|i| v[(r, i)] * w[(i, c)]).sum();
            let id = if r == c { 1.0 } else { 0.0 };
            residual = residual.max((vw - c64::new(id, 0.0)).norm());
        }
    }
    if residual.is_nan() || residual >= 1e-8 {
        return Ok((ss.clone(), Vec::new()));
    }
    // P = Σ_{i dropped} v_i w_iᵀ: real, the dropped set being closed under conjugation.
    let mut keep = Mat::<f64>::identity(n, n);
    for r in 0..n {
        for c in 0..n {
            let p: c64 = drop.iter().map(|&i| v[(r, i)] * w[(i, c)]).sum();
            keep[(r, c)] -= p.re;
        }
    }
    let mut reduced = ss.clone();
    reduced.a = &ss.a * &keep;
    reduced.b = &keep * &ss.b;
    let dropped = drop
        .iter()
        .filter(|&&q| vals[q].im >= 0.0)
        .map(|&q| frequency_damping(continuous_pole((vals[q].re, vals[q].im), ss.dt)))
        .collect();
    Ok((reduced, dropped))
}

/// Initial state by least squares over the whole record: [C; CA; …; CA^{N−1}]·x0 = y − ŷ(x0 = 0).
pub fn initial_state(ss: &StateSpace, u: MatRef<'_, f64>, y: MatRef<'_, f64>) -> Vec<f64> {
    let n = ss.order();
    let (l, len) = (y.nrows(), y.ncols());
    let forced = ss.simulate(u, &vec![0.0; n]);
    let mut obs = Mat::<f64>::zeros(l * len, n);
    let mut rhs = Mat::<f64>::zeros(l * len, 1);
    let mut cak = ss.c.clone();
    for k in 0..len {
        for r in 0..l {
            for s in 0..n {
                obs[(k * l + r, s)] = cak[(r, s)];
            }
            rhs[(k * l + r, 0)] = y[(r, k)] - forced[(r, k)];
        }
        cak = &cak * &ss.a;
        // Stop once the free response has died out (or blown up beyond use).
        let mag = (0..l)
            .map(|r| (0..n).map(|s| cak[(r, s)].abs()).sum::<f64>())
            .sum::<f64>();
        if !(mag.is_finite()) || mag > 1e150 {
            break;
        }
    }
    use faer::linalg::solvers::SolveLstsq;
    let sol = obs.col_piv_qr().solve_lstsq(&rhs);
    let x0: Vec<f64> = (0..n).map(|s| sol[(s, 0)]).collect();
    if x0.iter().all(|v| v.is_finite()) {
        x0
    } else {
        vec![0.0; n]
    }
}

/// Normalised root-mean-square error of each output, ‖y − ŷ‖/‖y − ȳ‖ (0 is a perfect fit; MATLAB's fit
/// percentage is 100·(1 − NRMSE)).
pub fn nrmse(y: MatRef<'_, f64>, yhat: MatRef<'_, f64>) -> Vec<f64> {
    let len = y.ncols();
    (0..y.nrows())
        .map(|r| {
            let mean = (0..len).map(|k| y[(r, k)]).sum::<f64>() / len as f64;
            let err: f64 = (0..len).map(|k| (y[(r, k)] - yhat[(r, k)]).powi(2)).sum();
            let dev: f64 = (0..len).map(|k| (y[(r, k)] - mean).powi(2)).sum();
            if dev == 0.0 {
                if err == 0.0 {
                    0.0
                } else {
                    f64::INFINITY
                }
            } else {
                (err / dev).sqrt()
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Worked example of sysid.md §1: λ_d = 0.603 + 0.603i at Δt = 1 gives f_n = 0.127544, f_d = 0.125000,
    /// ζ = 0.198737 (cycles per sample); tolerance 1e-6 (the quoted digits).
    #[test]
    fn worked_example_sysid_md_1() {
        // ref: shared/reference/sysid.md §1
        let lc = continuous_pole((0.603, 0.603), 1.0);
        let (f, z) = frequency_damping(lc);
        assert!((f - 0.127544).abs() < 1e-6, "f_n = {f}");
        assert!((z - 0.198737).abs() < 1e-6, "zeta = {z}");
        assert!(
            (lc.1 / (2.0 * std::f64::consts::PI) - 0.125).abs() < 1e-12,
            "f_d"
        );
        // ref: shared/reference/sysid.md §2 table: −0.603 ± 0.603i → f_n 0.375856, ζ 0.067440.
        let (f, z) = frequency_damping(continuous_pole((-0.603, 0.603), 1.0));
        assert!(
            (f - 0.375856).abs() < 1e-6 && (z - 0.067440).abs() < 1e-6,
            "f_n {f}, zeta {z}"
        );
    }

    /// A real shape rotated by an arbitrary complex factor comes back exactly (complexity 0), and MAC of a
    /// shape with itself is 1, with an orthogonal one 0 (definition).
    #[test]
    fn real_shape_and_mac() {
        let s = [0.3, -1.2, 0.8, 0.05];
        let rot = (0.6_f64.cos() * 2.0, 0.6_f64.sin() * 2.0);
        let phi: Vec<Cplx> = s.iter().map(|x| (x * rot.0, x * rot.1)).collect();
        let (r, cx) = real_shape(&phi);
        let ns = s.iter().map(|x| x * x).sum::<f64>().sqrt();
        for (a, b) in r.iter().zip(&s) {
            assert!((a + b / ns).abs() < 1e-14 || (a - b / ns).abs() < 1e-14);
        }
        assert!(cx < 1e-14);
        assert!((mac(&r, &s) - 1.0).abs() < 1e-14);
        assert!((mac_complex(&phi, &phi) - 1.0).abs() < 1e-14);
        assert!(mac(&[1.0, 0.0], &[0.0, 2.0]).abs() < 1e-16);
    }
}
