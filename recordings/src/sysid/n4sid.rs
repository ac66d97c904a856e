//! Combined deterministic–stochastic subspace identification, the robust algorithm of Van Overschee & De Moor
//! (*Subspace Identification for Linear Systems*, 1996, §4.3.3 and Fig. 4.8), for the innovation model
//!
//!   x_{k+1} = A·x_k + B·u_k + K·e_k,   y_k = C·x_k + D·u_k + e_k
//!
//! (the discrete-time form of paper eqs. 25–26; sysid.md §1).
//!
//! Steps, with m inputs, l outputs, i block rows and j = N − 2i + 1 columns:
//! 1. block Hankel matrices U_{0|2i−1}, Y_{0|2i−1} (past rows 0..i, future rows i..2i), scaled by 1/√j;
//! 2. LQ factorisation [U; Y] = L·Qᵀ, computed as the QR factorisation of the transpose (only L is kept);
//! 3. oblique projection O_i = (Y_f /_{U_f} W_p) of the future outputs along the future inputs onto the past
//!    data W_p = [U_p; Y_p], in L coordinates: O_i = (L_{f⊥}/L_{p⊥})·L_p;
//! 4. SVD of the weighted projection W₁·O_i·W₂ — N4SID (W₁ = I, W₂ = I), MOESP (W₁ = I, W₂ = Π_{U_f⊥}; the
//!    `SV` weighting of the book's `subid.m`) or CVA (W₁ = [(Y_f/U_f⊥)(Y_f/U_f⊥)ᵀ]^{−1/2}, W₂ = Π_{U_f⊥});
//!    the order n cuts the singular values, Γ_i = W₁⁻¹·U₁·S₁^{1/2};
//! 5. A and C from the least-squares problem [Γ_{i−1}⁺·Z_{i+1}; Y_{i|i}] = [A; C]·Γ_i⁺·Z_i + [·]·U_f
//!    with Z_i = Y_f/[W_p; U_f] and Z_{i+1} = Y_f⁻/[W_p⁺; U_f⁻] (book §4.3.3, in L coordinates);
//! 6. Γ_i rebuilt from A and C, and B, D by the linear least-squares problem of the book's §4.3.3
//!    (Kronecker form, eq. 4.35), optionally with D = 0.

use faer::{Mat, MatRef};
use serde::{Deserialize, Serialize, Serializer};

use super::lstsq::{pinv, remove_row_space, right_divide_pinv, row_space_basis};
use super::SysidError;

/// The weighting matrices W₁, W₂ of the SVD step (VODM 1996, Table 4.1 / §4.3.2).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Weighting {
    /// W₁ = I, W₂ = I (the original N4SID weighting).
    N4sid,
    /// W₁ = I, W₂ = Π_{U_f⊥} (MOESP; `SV` in the book's `subid.m`). The default.
    Moesp,
    /// Canonical variate analysis: W₁ = [(Y_f/U_f⊥)(Y_f/U_f⊥)ᵀ]^{−1/2}, W₂ = Π_{U_f⊥}.
    Cva,
}

/// N4SID settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct N4sidOptions {
    /// Model order n (number of states; two per vibration mode).
    pub order: usize,
    /// Block rows i of the Hankel matrices; `None` picks max(⌈2·n_max/l⌉, ⌈n_max/l⌉ + 1) (the book's rule
    /// i = 2·(max order)/l), n_max being the largest order asked for.
    pub horizon: Option<usize>,
    /// Weighting of the SVD step.
    pub weighting: Weighting,
    /// Estimate the direct feedthrough D; `false` forces D = 0 (displacement outputs of a force-driven
    /// structure sampled with a zero-order hold have no feedthrough).
    pub feedthrough: bool,
    /// Subtract the mean of every input and output before identifying.
    pub centre: bool,
    /// Divide every input and output by its standard deviation before identifying (undone in the model).
    pub scale: bool,
}

impl Default for N4sidOptions {
    fn default() -> Self {
        Self {
            order: 18,
            horizon: None,
            weighting: Weighting::Moesp,
            feedthrough: false,
            centre: false,
            scale: true,
        }
    }
}

/// The default horizon for orders up to `max_order` with `outputs` outputs.
pub fn default_horizon(max_order: usize, outputs: usize) -> usize {
    let l = outputs.max(1);
    let a = (2 * max_order).div_ceil(l);
    let b = max_order.div_ceil(l) + 1;
    a.max(b).max(2)
}

/// Samples needed for horizon i with m inputs and l outputs: j = N − 2i + 1 columns must be at least the
/// 2i(m + l) rows of the stacked Hankel matrix, so N ≥ 2i − 1 + 2i(m + l).
pub fn samples_needed(horizon: usize, inputs: usize, outputs: usize) -> usize {
    2 * horizon - 1 + 2 * horizon * (inputs + outputs)
}

/// A discrete-time state-space model x_{k+1} = A·x_k + B·u_k, y_k = C·x_k + D·u_k with sample time dt.
#[derive(Clone, Debug, Serialize)]
pub struct StateSpace {
    /// State matrix A (n × n).
    #[serde(serialize_with = "ser_mat")]
    pub a: Mat<f64>,
    /// Input matrix B (n × m).
    #[serde(serialize_with = "ser_mat")]
    pub b: Mat<f64>,
    /// Output matrix C (l × n).
    #[serde(serialize_with = "ser_mat")]
    pub c: Mat<f64>,
    /// Feedthrough D (l × m).
    #[serde(serialize_with = "ser_mat")]
    pub d: Mat<f64>,
    /// Sample time, s.
    pub dt: f64,
    /// Input offsets subtracted before the model applies (zero unless centred).
    pub input_offset: Vec<f64>,
    /// Output offsets added to the model's output (zero unless centred).
    pub output_offset: Vec<f64>,
    /// Covariance of the one-step residuals of the A, C regression, an estimate of cov(e) = R (l × l).
    #[serde(serialize_with = "ser_mat")]
    pub innovation_covariance: Mat<f64>,
}

fn ser_mat<S: Serializer>(m: &Mat<f64>, s: S) -> Result<S::Ok, S::Error> {
    let rows: Vec<Vec<f64>> = (0..m.nrows())
        .map(|i| (0..m.ncols()).map(|j| m[(i, j)]).collect())
        .collect();
    rows.serialize(s)
}

impl StateSpace {
    /// Model order n.
    pub fn order(&self) -> usize {
        self.a.nrows()
    }

    /// Output response from the initial state x0 to the inputs `u` (m × N): ŷ (l × N), offsets included.
    pub fn simulate(&self, u: MatRef<'_, f64>, x0: &[f64]) -> Mat<f64> {
        let (n, m, l) = (self.a.nrows(), self.b.ncols(), self.c.nrows());
        let len = u.ncols();
        let mut y = Mat::<f64>::zeros(l, len);
        let mut x = x0.to_vec();
        let mut xn = vec![0.0; n];
        let mut du = vec![0.0; m];
        for k in 0..len {
            for (j, d) in du.iter_mut().enumerate() {
                *d = u[(j, k)] - self.input_offset[j];
            }
            for r in 0..l {
                let cx: f64 = x
                    .iter()
                    .enumerate()
                    .map(|(s, xs)| self.c[(r, s)] * xs)
                    .sum();
                let dux: f64 = du.iter().enumerate().map(|(j, d)| self.d[(r, j)] * d).sum();
                y[(r, k)] = self.output_offset[r] + cx + dux;
            }
            for (r, xr) in xn.iter_mut().enumerate() {
                let ax: f64 = x
                    .iter()
                    .enumerate()
                    .map(|(s, xs)| self.a[(r, s)] * xs)
                    .sum();
                let bu: f64 = du.iter().enumerate().map(|(j, d)| self.b[(r, j)] * d).sum();
                *xr = ax + bu;
            }
            std::mem::swap(&mut x, &mut xn);
        }
        y
    }
}

/// The data-dependent part of the algorithm (steps 1–4), computed once per horizon and weighting; any order up
/// to [`Subspace::max_order`] is then estimated cheaply by [`Subspace::estimate`].
pub struct Subspace {
    m: usize,
    l: usize,
    i: usize,
    dt: f64,
    /// Lower-triangular L of [U; Y]/√j = L·Qᵀ (2i(m+l) square).
    r: Mat<f64>,
    /// Left singular vectors of the weighted projection, already multiplied by W₁⁻¹.
    u_svd: Mat<f64>,
    /// Singular values of the weighted projection.
    sv: Vec<f64>,
    /// Independent input combinations ũ = P_rᵀ·S_u⁻¹(u − ū) (r × m, orthonormal rows).
    input_map: Mat<f64>,
    /// Warnings about the data (dependent inputs).
    warnings: Vec<String>,
    u_mean: Vec<f64>,
    u_scale: Vec<f64>,
    y_mean: Vec<f64>,
    y_scale: Vec<f64>,
}

impl Subspace {
    /// Steps 1–4 for inputs `u` (m × N) and outputs `y` (l × N) sampled at `dt`, with horizon `horizon` and
    /// the weighting, centring and scaling of `opts` (its order and horizon are not used here).
    ///
    /// `input_names` name the rows of `u` in error messages.
    pub fn new(
        u: MatRef<'_, f64>,
        y: MatRef<'_, f64>,
        dt: f64,
        horizon: usize,
        opts: &N4sidOptions,
        input_names: &[String],
    ) -> Result<Self, SysidError> {
        let (weighting, centre, scale) = (opts.weighting, opts.centre, opts.scale);
        let (m, l, nsamp) = (u.nrows(), y.nrows(), y.ncols());
        if m == 0 {
            return Err(SysidError::MissingInputs);
        }
        if l == 0 {
            return Err(SysidError::MissingOutputs);
        }
        if u.ncols() != nsamp {
            return Err(SysidError::LengthMismatch {
                inputs: u.ncols(),
                outputs: nsamp,
            });
        }
        if horizon < 2 {
            return Err(SysidError::BadHorizon(horizon));
        }
        let i = horizon;
        let needed = samples_needed(i, m, l);
        if nsamp < needed {
            return Err(SysidError::TooFewSnapshots {
                available: nsamp,
                needed,
                horizon: i,
                inputs: m,
                outputs: l,
            });
        }
        for (what, mat, names) in [("input", u, Some(input_names)), ("output", y, None)] {
            for a in 0..mat.nrows() {
                for k in 0..nsamp {
                    let v = mat[(a, k)];
                    if !v.is_finite() {
                        let channel = names
                            .and_then(|n| n.get(a).cloned())
                            .unwrap_or_else(|| format!("{a}"));
                        return Err(SysidError::NonFinite {
                            what,
                            channel,
                            sample: k,
                            value: v,
                        });
                    }
                }
            }
        }
        let stats = |mat: MatRef<'_, f64>, a: usize| {
            let mean = (0..nsamp).map(|k| mat[(a, k)]).sum::<f64>() / nsamp as f64;
            let var = (0..nsamp)
                .map(|k| (mat[(a, k)] - mean).powi(2))
                .sum::<f64>()
                / nsamp as f64;
            let (lo, hi) = (0..nsamp).fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), k| {
                (lo.min(mat[(a, k)]), hi.max(mat[(a, k)]))
            });
            (mean, var.sqrt(), hi - lo <= 1e-12 * hi.abs().max(lo.abs()))
        };
        let mut u_mean = vec![0.0; m];
        let mut u_scale = vec![1.0; m];
        for a in 0..m {
            let (mean, sd, constant) = stats(u, a);
            if constant {
                let channel = input_names
                    .get(a)
                    .cloned()
                    .unwrap_or_else(|| format!("{a}"));
                return Err(SysidError::ConstantInput {
                    channel,
                    value: u[(a, 0)],
                });
            }
            if centre {
                u_mean[a] = mean;
            }
            if scale {
                u_scale[a] = if centre {
                    sd
                } else {
                    (sd * sd + mean * mean).sqrt()
                };
            }
        }
        let mut y_mean = vec![0.0; l];
        let mut y_scale = vec![1.0; l];
        for a in 0..l {
            let (mean, sd, _) = stats(y, a);
            if centre {
                y_mean[a] = mean;
            }
            let s = if centre {
                sd
            } else {
                (sd * sd + mean * mean).sqrt()
            };
            if scale && s > 0.0 {
                y_scale[a] = s;
            }
        }

        // Independent input combinations: the thin SVD of the scaled inputs S_u⁻¹(u − ū) = P·Σ·Qᵀ keeps the r
        // directions with σ_k > 1e-10·σ₁, ũ = P_rᵀ·S_u⁻¹(u − ū). Collinear inputs (e.g. loads that all step at
        // the same instant) would otherwise make the future-input rows of the Hankel matrix singular.
        let m_full = m;
        let us = Mat::from_fn(m_full, nsamp, |a, k| (u[(a, k)] - u_mean[a]) / u_scale[a]);
        let (input_map, warnings) = {
            let svd = us
                .thin_svd()
                .map_err(|_| SysidError::Numerical("SVD (inputs)"))?;
            let s = svd.S().column_vector();
            let rank = (0..s.nrows())
                .filter(|&q| s[q] > 1e-10 * s[0])
                .count()
                .max(1);
            let map = svd.U().get(.., 0..rank).transpose().to_owned();
            let mut w = Vec::new();
            if rank < m_full {
                let msg = format!(
                    "the {m_full} inputs ({}) are linearly dependent: they span only {rank} independent \
                     signal(s), so the model is identified from {rank} input combination(s) and B, D are the \
                     minimum-norm split between the inputs",
                    input_names.join(", ")
                );
                tracing::warn!("{msg}");
                w.push(msg);
            }
            (map, w)
        };
        let ured = &input_map * &us;
        let m = input_map.nrows();

        // Step 1–2: the transposed, scaled block Hankel matrix Hᵀ (j × 2i(m+l)) and its QR: Hᵀ = Q·R, L = Rᵀ.
        let j = nsamp - 2 * i + 1;
        let rows = 2 * i * (m + l);
        let inv_sqrt_j = 1.0 / (j as f64).sqrt();
        let ht = Mat::from_fn(j, rows, |c, row| {
            if row < 2 * i * m {
                let (blk, a) = (row / m, row % m);
                ured[(a, c + blk)] * inv_sqrt_j
            } else {
                let rr = row - 2 * i * m;
                let (blk, a) = (rr / l, rr % l);
                (y[(a, c + blk)] - y_mean[a]) / y_scale[a] * inv_sqrt_j
            }
        });
        let qr = ht.qr();
        let r = qr.thin_R().transpose().to_owned();
        drop(qr);
        drop(ht);

        // Step 3: oblique projection in L coordinates.
        let mi = m * i;
        let mi2 = 2 * mi;
        let li = l * i;
        let ypast0 = mi2;
        let yfut0 = mi2 + li;
        let rf = r.get(yfut0..rows, ..);
        let mut rp = Mat::<f64>::zeros(mi + li, rows);
        rp.get_mut(0..mi, ..).copy_from(r.get(0..mi, ..));
        rp.get_mut(mi..mi + li, ..)
            .copy_from(r.get(ypast0..ypast0 + li, ..));
        let ru = r.get(mi..mi2, 0..mi2);
        let qu = row_space_basis(ru)?;
        let perp = |x: MatRef<'_, f64>| -> Mat<f64> {
            let mut out = x.to_owned();
            let head = remove_row_space(x.get(.., 0..mi2), qu.as_ref());
            out.get_mut(.., 0..mi2).copy_from(&head);
            out
        };
        let rfp = perp(rf);
        let rpp = perp(rp.as_ref());
        let ob = right_divide_pinv(rfp.as_ref(), rpp.as_ref())? * &rp;

        // Step 4: weighted SVD.
        let (u_svd, sv) = match weighting {
            Weighting::N4sid => svd_left(ob.as_ref())?,
            Weighting::Moesp => svd_left(perp(ob.as_ref()).as_ref())?,
            Weighting::Cva => {
                // W₁ = (Rfp·Rfpᵀ + δI)^{−1/2} by the symmetric eigen-decomposition V·Λ·Vᵀ; the ridge
                // δ = 1e-10·λ_max keeps it finite on noise-free data, where Y_f/U_f⊥ has rank n only.
                let gram = &rfp * rfp.transpose();
                let evd = gram
                    .self_adjoint_eigen(faer::Side::Lower)
                    .map_err(|_| SysidError::Numerical("eigen-decomposition (CVA weighting)"))?;
                let lam: Vec<f64> = evd.S().column_vector().iter().map(|x| x.max(0.0)).collect();
                let lmax = lam.iter().copied().fold(0.0, f64::max);
                let delta = 1e-10 * lmax.max(f64::MIN_POSITIVE);
                let v = evd.U();
                let k = lam.len();
                let w1 = Mat::from_fn(k, k, |p, q| {
                    (0..k)
                        .map(|s| v[(p, s)] * v[(q, s)] / (lam[s] + delta).sqrt())
                        .sum::<f64>()
                });
                let w1inv = Mat::from_fn(k, k, |p, q| {
                    (0..k)
                        .map(|s| v[(p, s)] * v[(q, s)] * (lam[s] + delta).sqrt())
                        .sum::<f64>()
                });
                let wow = &w1 * perp(ob.as_ref());
                let (uu, sv) = svd_left(wow.as_ref())?;
                (&w1inv * &uu, sv)
            }
        };
        if sv.first().is_none_or(|s| !s.is_finite()) {
            return Err(SysidError::Numerical("SVD (weighted oblique projection)"));
        }
        Ok(Self {
            m,
            l,
            i,
            dt,
            r,
            u_svd,
            sv,
            input_map,
            warnings,
            u_mean,
            u_scale,
            y_mean,
            y_scale,
        })
    }

    /// Singular values of the weighted oblique projection (the order is read from their gap).
    pub fn singular_values(&self) -> &[f64] {
        &self.sv
    }

    /// Warnings about the data (e.g. linearly dependent inputs).
    pub fn warnings(&self) -> &[String] {
        &self.warnings
    }

    /// Horizon i.
    pub fn horizon(&self) -> usize {
        self.i
    }

    /// Largest order the horizon allows, l·(i − 1) (Γ_{i−1} must have at least n rows).
    pub fn max_order(&self) -> usize {
        (self.l * (self.i - 1)).min(self.sv.len())
    }

    /// Steps 5–6 for order `order`: the model in the original (unscaled) units.
    pub fn estimate(&self, order: usize, feedthrough: bool) -> Result<StateSpace, SysidError> {
        let (m, l, i) = (self.m, self.l, self.i);
        let n = order;
        if n == 0 || n > self.max_order() {
            return Err(SysidError::BadOrder {
                order,
                max: self.max_order(),
                horizon: i,
                outputs: l,
            });
        }
        let mi = m * i;
        let mi2 = 2 * mi;
        let li = l * i;
        let yf0 = mi2 + li; // first row of Y_f
        let rows = 2 * i * (m + l);
        let ncol = yf0 + l; // columns 0..(2m+l)i+l used in the regression
        let r = self.r.as_ref();

        // Γ_i = U₁·S₁^{1/2}.
        let mut gam = Mat::<f64>::zeros(li, n);
        for q in 0..n {
            let s = self.sv[q].sqrt();
            for row in 0..li {
                gam[(row, q)] = self.u_svd[(row, q)] * s;
            }
        }
        let regress = |gam: &Mat<f64>| -> Result<Regression, SysidError> {
            let gam_inv = pinv(gam.as_ref())?;
            let gamm_inv = pinv(gam.get(0..l * (i - 1), ..))?;
            let mut rhs = Mat::<f64>::zeros(n + mi, ncol);
            // Z_i = Y_f/[W_p; U_f] lies in the first (2m+l)i columns only (its Y_{i|i} columns are zero).
            rhs.get_mut(0..n, 0..yf0)
                .copy_from(&gam_inv * r.get(yf0..rows, 0..yf0));
            rhs.get_mut(n..n + mi, ..)
                .copy_from(r.get(mi..mi2, 0..ncol));
            let mut lhs = Mat::<f64>::zeros(n + l, ncol);
            lhs.get_mut(0..n, ..)
                .copy_from(&gamm_inv * r.get(yf0 + l..rows, 0..ncol));
            lhs.get_mut(n..n + l, ..)
                .copy_from(r.get(yf0..yf0 + l, 0..ncol));
            Ok(Regression {
                gam_inv,
                gamm_inv,
                rhs,
                lhs,
            })
        };

        // Step 5: A and C.
        let Regression { rhs, lhs, .. } = regress(&gam)?;
        // Pseudo-inverse: with step or few-harmonic inputs the regressor can be close to rank deficient.
        let sol = right_divide_pinv(lhs.as_ref(), rhs.as_ref())?;
        let a = sol.get(0..n, 0..n).to_owned();
        let c = sol.get(n..n + l, 0..n).to_owned();
        let res = &lhs - &sol * &rhs;
        let cov = res.get(n..n + l, ..) * res.get(n..n + l, ..).transpose();

        // Step 6: Γ_i from A and C, then B and D.
        let mut gam = Mat::<f64>::zeros(li, n);
        gam.get_mut(0..l, ..).copy_from(&c);
        for k in 1..i {
            let prev = gam.get((k - 1) * l..k * l, ..) * &a;
            gam.get_mut(k * l..(k + 1) * l, ..).copy_from(&prev);
        }
        let Regression {
            gam_inv,
            gamm_inv,
            rhs,
            lhs,
        } = regress(&gam)?;
        let mut ac = Mat::<f64>::zeros(n + l, n);
        ac.get_mut(0..n, ..).copy_from(&a);
        ac.get_mut(n..n + l, ..).copy_from(&c);
        let p_full = &lhs - &ac * rhs.get(0..n, ..);
        let p = p_full.get(.., 0..mi2);
        let q = r.get(mi..mi2, 0..mi2);
        let l1 = &a * &gam_inv; // n × li
        let l2 = &c * &gam_inv; // l × li
                                // M = [0_{n×l}, Γ_{i−1}⁺], X = [I_l 0; 0 Γ_{i−1}].
        let mut mm = Mat::<f64>::zeros(n, li);
        mm.get_mut(.., l..li).copy_from(&gamm_inv);
        let mut xx = Mat::<f64>::zeros(li, l + n);
        for d in 0..l {
            xx[(d, d)] = 1.0;
        }
        xx.get_mut(l..li, l..l + n)
            .copy_from(gam.get(0..l * (i - 1), ..));
        let nl = n + l;
        let unk_per_input = if feedthrough { l + n } else { n };
        let col_off = if feedthrough { 0 } else { l };
        let mut totm = Mat::<f64>::zeros(mi2 * nl, m * unk_per_input);
        for k in 0..i {
            // N_k ((n+l) × li).
            let mut nk = Mat::<f64>::zeros(nl, li);
            let w = li - k * l;
            for row in 0..n {
                for col in 0..w {
                    nk[(row, col)] = mm[(row, k * l + col)] - l1[(row, k * l + col)];
                }
            }
            for row in 0..l {
                for col in 0..w {
                    nk[(n + row, col)] = -l2[(row, k * l + col)];
                }
            }
            if k == 0 {
                for d in 0..l {
                    nk[(n + d, d)] += 1.0;
                }
            }
            let nx = &nk * &xx; // (n+l) × (l+n)
                                // totm += kron(Q_kᵀ, N_k·X): rows (c, r) → c·(n+l)+r, columns (j, s) → j·unk + (s − off).
            for cidx in 0..mi2 {
                for jj in 0..m {
                    let qv = q[(k * m + jj, cidx)];
                    if qv == 0.0 {
                        continue;
                    }
                    for s in col_off..l + n {
                        let col = jj * unk_per_input + (s - col_off);
                        for rr in 0..nl {
                            totm[(cidx * nl + rr, col)] += qv * nx[(rr, s)];
                        }
                    }
                }
            }
        }
        let pvec = Mat::from_fn(mi2 * nl, 1, |idx, _| p[(idx % nl, idx / nl)]);
        let sol = {
            use faer::linalg::solvers::SolveLstsq;
            let s = totm.qr().solve_lstsq(&pvec);
            if (0..s.nrows()).all(|k| s[(k, 0)].is_finite()) {
                s
            } else {
                // Rank-deficient future inputs (e.g. a single step): minimum-norm solution instead.
                pinv(totm.as_ref())? * &pvec
            }
        };
        let mut b = Mat::<f64>::zeros(n, m);
        let mut d = Mat::<f64>::zeros(l, m);
        for jj in 0..m {
            for s in col_off..l + n {
                let v = sol[(jj * unk_per_input + (s - col_off), 0)];
                if s < l {
                    d[(s, jj)] = v;
                } else {
                    b[(s - l, jj)] = v;
                }
            }
        }

        // Back to the original inputs: B·P_rᵀ·S_u⁻¹, S_y·C, S_y·D·P_rᵀ·S_u⁻¹; the residual covariance in
        // output units.
        let mut b = &b * &self.input_map;
        let mut d = &d * &self.input_map;
        for jj in 0..self.input_map.ncols() {
            for s in 0..n {
                b[(s, jj)] /= self.u_scale[jj];
            }
            for s in 0..l {
                d[(s, jj)] *= self.y_scale[s] / self.u_scale[jj];
            }
        }
        let mut c = c;
        for s in 0..l {
            for q in 0..n {
                c[(s, q)] *= self.y_scale[s];
            }
        }
        let innovation_covariance =
            Mat::from_fn(l, l, |p, q| cov[(p, q)] * self.y_scale[p] * self.y_scale[q]);
        Ok(StateSpace {
            a,
            b,
            c,
            d,
            dt: self.dt,
            input_offset: self.u_mean.clone(),
            output_offset: self.y_mean.clone(),
            innovation_covariance,
        })
    }
}

/// Pseudo-inverses of Γ_i and Γ_{i−1} and the two sides of the A, C regression Lhs = [A C; ·]·Rhs.
struct Regression {
    gam_inv: Mat<f64>,
    gamm_inv: Mat<f64>,
    rhs: Mat<f64>,
    lhs: Mat<f64>,
}

fn svd_left(x: MatRef<'_, f64>) -> Result<(Mat<f64>, Vec<f64>), SysidError> {
    let svd = x
        .thin_svd()
        .map_err(|_| SysidError::Numerical("SVD (weighted oblique projection)"))?;
    Ok((
        svd.U().to_owned(),
        svd.S().column_vector().iter().copied().collect(),
    ))
}

/// One-shot identification: [`Subspace::new`] then [`Subspace::estimate`] at `opts.order`.
pub fn n4sid(
    u: MatRef<'_, f64>,
    y: MatRef<'_, f64>,
    dt: f64,
    opts: &N4sidOptions,
    input_names: &[String],
) -> Result<(StateSpace, Vec<f64>), SysidError> {
    let horizon = opts
        .horizon
        .unwrap_or_else(|| default_horizon(opts.order, y.nrows()));
    let sub = Subspace::new(u, y, dt, horizon, opts, input_names)?;
    let ss = sub.estimate(opts.order, opts.feedthrough)?;
    Ok((ss, sub.sv))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sysid::verification::{simulate_white_noise, vodm_demo_system};

    fn to_mat(rows: &[Vec<f64>]) -> Mat<f64> {
        Mat::from_fn(rows[0].len(), rows.len(), |r, k| rows[k][r])
    }

    fn sorted_eigs(a: &Mat<f64>) -> Vec<(f64, f64)> {
        let mut v: Vec<(f64, f64)> = a
            .eigenvalues()
            .unwrap()
            .iter()
            .map(|z| (z.re, z.im))
            .collect();
        v.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.total_cmp(&y.1)));
        v
    }

    /// Van Overschee–De Moor `sub_demo` system, noise-free, N = 1000, i = 10, n = 4 (sysid.md §2): the poles
    /// 0.603 ± 0.603i and −0.603 ± 0.603i within 1e-8 for every weighting; D and the Markov parameters
    /// C·A^k·B (basis-independent) within 1e-8; a gap of > 1e4 after the fourth singular value.
    #[test]
    fn vodm_demo_noise_free() {
        // ref: shared/reference/sysid.md §2
        let (a, b, c, d) = vodm_demo_system();
        let (us, ys) = simulate_white_noise(&a, &b, &c, &d, 1000, 12345);
        let (u, y) = (to_mat(&us), to_mat(&ys));
        let truth = sorted_eigs(&a);
        for w in [Weighting::Moesp, Weighting::N4sid, Weighting::Cva] {
            let opts = N4sidOptions {
                order: 4,
                horizon: Some(10),
                weighting: w,
                feedthrough: true,
                centre: false,
                scale: false,
            };
            let (ss, sv) = n4sid(u.as_ref(), y.as_ref(), 1.0, &opts, &[]).unwrap();
            println!("{w:?}: singular values {:?}", &sv[..6]);
            assert!(sv[3] > 1e4 * sv[4], "{w:?}: singular values {:?}", &sv[..6]);
            let got = sorted_eigs(&ss.a);
            for (g, t) in got.iter().zip(&truth) {
                let err = (g.0 - t.0).hypot(g.1 - t.1);
                println!("{w:?}: pole {:.12} {:+.12}i, error {err:.2e}", g.0, g.1);
                assert!(err < 1e-8, "{w:?}: pole {g:?} vs {t:?}, error {err:e}");
            }
            for r in 0..2 {
                for j in 0..2 {
                    assert!(
                        (ss.d[(r, j)] - d[(r, j)]).abs() < 1e-8,
                        "{w:?}: D[{r},{j}] = {}",
                        ss.d[(r, j)]
                    );
                }
            }
            let (mut ak, mut ak_true) = (Mat::<f64>::identity(4, 4), Mat::<f64>::identity(4, 4));
            for k in 0..5 {
                let h = &ss.c * &ak * &ss.b;
                let h_true = &c * &ak_true * &b;
                for r in 0..2 {
                    for j in 0..2 {
                        assert!(
                            (h[(r, j)] - h_true[(r, j)]).abs() < 1e-8,
                            "{w:?}: Markov {k} [{r},{j}]"
                        );
                    }
                }
                ak = &ak * &ss.a;
                ak_true = &ak_true * &a;
            }
        }
        // Scaling leaves the noise-free poles exact (tolerance 1e-8). Centring does not: with x̄, x̄⁺ the means of
        // x_k and x_{k+1}, the centred data obey the state equation only up to the constant (A − I)·x̄ + B·ū
        // + (x̄ − x̄⁺), of order N^{-1/2} relative, so the tolerance there is 1e-5.
        for (centre, tol) in [(false, 1e-8), (true, 1e-5)] {
            let opts = N4sidOptions {
                order: 4,
                horizon: Some(10),
                feedthrough: true,
                centre,
                scale: true,
                ..Default::default()
            };
            let (ss, _) = n4sid(u.as_ref(), y.as_ref(), 1.0, &opts, &[]).unwrap();
            for (g, t) in sorted_eigs(&ss.a).iter().zip(&truth) {
                let err = (g.0 - t.0).hypot(g.1 - t.1);
                println!("scaled, centre {centre}: pole error {err:.2e}");
                assert!(err < tol, "scaled, centre {centre}: {g:?} vs {t:?}");
            }
        }
    }

    /// Bad input: too few samples (the error says how many are needed), too high an order, a constant input,
    /// a NaN, no input.
    #[test]
    fn bad_input_errors() {
        let (a, b, c, d) = vodm_demo_system();
        let (us, ys) = simulate_white_noise(&a, &b, &c, &d, 200, 1);
        let (u, y) = (to_mat(&us), to_mat(&ys));
        let names = vec!["u1".to_string(), "u2".to_string()];
        let moesp = N4sidOptions::default();
        // i = 20 with m = l = 2 needs 2·20 − 1 + 2·20·4 = 199 samples: 200 is enough, 150 not.
        assert_eq!(samples_needed(20, 2, 2), 199);
        let short = u.get(.., 0..150).to_owned();
        let yshort = y.get(.., 0..150).to_owned();
        let e = Subspace::new(short.as_ref(), yshort.as_ref(), 1.0, 20, &moesp, &names)
            .err()
            .unwrap();
        assert!(
            matches!(
                e,
                SysidError::TooFewSnapshots {
                    needed: 199,
                    available: 150,
                    ..
                }
            ),
            "{e}"
        );
        assert!(e.to_string().contains("199"), "{e}");
        let sub = Subspace::new(u.as_ref(), y.as_ref(), 1.0, 5, &moesp, &names).unwrap();
        assert!(matches!(
            sub.estimate(9, true),
            Err(SysidError::BadOrder { max: 8, .. })
        ));
        let mut uc = u.clone();
        for k in 0..uc.ncols() {
            uc[(1, k)] = 2.5;
        }
        let e = Subspace::new(uc.as_ref(), y.as_ref(), 1.0, 5, &moesp, &names)
            .err()
            .unwrap();
        assert!(
            matches!(&e, SysidError::ConstantInput { channel, .. } if channel == "u2"),
            "{e}"
        );
        let mut un = u.clone();
        un[(0, 17)] = f64::NAN;
        let e = Subspace::new(un.as_ref(), y.as_ref(), 1.0, 5, &moesp, &names)
            .err()
            .unwrap();
        assert!(
            matches!(&e, SysidError::NonFinite { sample: 17, channel, .. } if channel == "u1"),
            "{e}"
        );
        let none = Mat::<f64>::zeros(0, y.ncols());
        assert!(matches!(
            Subspace::new(none.as_ref(), y.as_ref(), 1.0, 5, &moesp, &[]),
            Err(SysidError::MissingInputs)
        ));
    }
}
