//! The POD + N4SID pipeline end to end (paper Fig. 4): snapshots → POD coefficients → state-space model →
//! poles → selected modes with physical shapes, MAC against reference modes and fit quality.

use faer::Mat;
use serde::{Deserialize, Serialize};

use super::modal::{self, Cplx, ModalOptions, Pole};
use super::n4sid::{default_horizon, N4sidOptions, StateSpace, Subspace, Weighting};
use super::pod::{pod, Pod, PodOptions};
use super::{IdData, SysidError};

/// Settings of an identification; every field has a default (see each struct's `Default`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct IdentifyOptions {
    /// POD of the outputs first (`None`: the outputs go to N4SID as they are, e.g. a few sensors of a CSV).
    pub pod: Option<PodOptions>,
    /// Subspace identification settings.
    pub n4sid: N4sidOptions,
    /// Pole filtering and mode selection.
    pub modal: ModalOptions,
}

/// Reference modes to compare with (e.g. the modal solution of structure-node), one shape value per output
/// channel of the data, in the same order.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReferenceModes {
    /// Natural frequencies, Hz.
    pub frequencies_hz: Vec<f64>,
    /// Mode shapes, `shapes[mode][output]`.
    pub shapes: Vec<Vec<f64>>,
}

/// The parts of structure-node's modal JSON report (`structure-node modal CASE --json`) that are used here.
#[derive(Deserialize)]
struct ModalReportJson {
    nodes: usize,
    modes: Vec<ModeJson>,
}

#[derive(Deserialize)]
struct ModeJson {
    frequency_hz: f64,
    shape: ShapeJson,
}

#[derive(Deserialize)]
struct ShapeJson {
    displacement: Vec<[f64; 3]>,
}

impl ReferenceModes {
    /// Reference modes from structure-node's modal JSON report, keeping the nodal displacements flattened
    /// node-major, `[node0.x, node0.y, node0.z, node1.x, …]` (the order the outputs of the data must follow).
    /// `nodes` is the data's node count; a report for another count is an error.
    pub fn from_modal_json(text: &str, nodes: usize) -> Result<Self, SysidError> {
        let rep: ModalReportJson =
            serde_json::from_str(text).map_err(|e| SysidError::ReferenceJson(e.to_string()))?;
        if rep.nodes != nodes {
            return Err(SysidError::ReferenceNodes {
                expected: nodes,
                found: rep.nodes,
            });
        }
        let mut out = Self {
            frequencies_hz: Vec::new(),
            shapes: Vec::new(),
        };
        for (q, m) in rep.modes.iter().enumerate() {
            if m.shape.displacement.len() != nodes {
                return Err(SysidError::ReferenceJson(format!(
                    "mode {q} has {} nodal displacements for {nodes} nodes",
                    m.shape.displacement.len()
                )));
            }
            out.frequencies_hz.push(m.frequency_hz);
            out.shapes
                .push(m.shape.displacement.iter().flatten().copied().collect());
        }
        out.check(3 * nodes)?;
        Ok(out)
    }

    /// Check the counts and that every shape has `outputs` finite values.
    pub fn check(&self, outputs: usize) -> Result<(), SysidError> {
        if self.frequencies_hz.len() != self.shapes.len() {
            return Err(SysidError::ReferenceCount {
                frequencies: self.frequencies_hz.len(),
                shapes: self.shapes.len(),
            });
        }
        for (q, s) in self.shapes.iter().enumerate() {
            if s.len() != outputs {
                return Err(SysidError::ReferenceShape {
                    mode: q,
                    expected: outputs,
                    found: s.len(),
                });
            }
            if let Some((k, v)) = s.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                return Err(SysidError::NonFinite {
                    what: "reference",
                    channel: format!("mode {q}"),
                    sample: k,
                    value: *v,
                });
            }
        }
        if let Some((q, f)) = self
            .frequencies_hz
            .iter()
            .enumerate()
            .find(|(_, f)| !f.is_finite())
        {
            return Err(SysidError::NonFinite {
                what: "reference",
                channel: "frequency".into(),
                sample: q,
                value: *f,
            });
        }
        Ok(())
    }
}

/// An identified vibration mode.
#[derive(Clone, Debug, Serialize)]
pub struct Mode {
    /// Undamped natural frequency f_n = |λ_c|/2π, Hz.
    pub frequency_hz: f64,
    /// Damping ratio ζ = −Re(λ_c)/|λ_c|.
    pub damping_ratio: f64,
    /// Damped frequency |Im λ_c|/2π, Hz.
    pub damped_frequency_hz: f64,
    /// Continuous eigenvalue λ_c (re, im), 1/s.
    pub eigenvalue: Cplx,
    /// Norm of the column of C·E (the selection measure of paper §4.2).
    pub output_norm: f64,
    /// Real mode shape, one value per output channel of the data (unit norm, largest entry positive): U_r·C·ψ
    /// made real (paper eq. 29).
    pub shape: Vec<f64>,
    /// Complexity ‖Im‖/‖Re‖ of the complex shape after the best rotation (0 for a real mode).
    pub complexity: f64,
    /// Best MAC against the reference modes.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mac: Option<f64>,
    /// Index of the reference mode with the best MAC.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reference_mode: Option<usize>,
    /// That reference mode's frequency, Hz.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reference_frequency_hz: Option<f64>,
    /// Relative frequency error against that reference mode, (f − f_ref)/f_ref.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub frequency_error: Option<f64>,
    /// Number of orders at which the pole is stable (stabilisation diagram only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stable_orders: Option<usize>,
}

/// Fit quality of one identified output (a POD coefficient, or an output channel without POD).
#[derive(Clone, Debug, Serialize)]
pub struct OutputFit {
    /// Output name (`pod1`, `pod2`, … with POD).
    pub name: String,
    /// ‖y − ŷ‖/‖y − ȳ‖ of the model's simulation from the least-squares initial state.
    pub nrmse: f64,
    /// 100·(1 − NRMSE), MATLAB's `compare` fit, %.
    pub fit_percent: f64,
}

/// Result of [`identify`]; serialises as the JSON of `slipstream identify`.
#[derive(Clone, Debug, Serialize)]
pub struct Identification {
    /// Selected modes, increasing frequency.
    pub modes: Vec<Mode>,
    /// Sample time, s.
    pub dt: f64,
    /// Samples used.
    pub samples: usize,
    /// Input channel names.
    pub inputs: Vec<String>,
    /// Output channel names of the data (the shape entries follow them).
    pub outputs: Vec<String>,
    /// POD summary (singular values, energy per mode, rank, warnings), when POD was used.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pod: Option<Pod>,
    /// Model order n.
    pub order: usize,
    /// Horizon (block rows) i.
    pub horizon: usize,
    /// Weighting used.
    pub weighting: Weighting,
    /// Singular values of the weighted oblique projection.
    pub singular_values: Vec<f64>,
    /// Every eigenvalue of A with its filter verdict (root locus).
    pub poles: Vec<Pole>,
    /// Fit of each identified output.
    pub fits: Vec<OutputFit>,
    /// The growing poles that are not modes (f Hz, ζ), left out of the model the fits simulate
    /// ([`modal::without_spare_growth`]); `model` still has them.
    pub fits_without: Vec<(f64, f64)>,
    /// MAC of every selected mode (rows) against every reference mode (columns).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mac_matrix: Option<Vec<Vec<f64>>>,
    /// Identified model (in the units of the identified outputs: POD coefficients with POD).
    pub model: StateSpace,
    /// Warnings for the user (also logged).
    pub warnings: Vec<String>,
    /// Identified outputs y (l × N), for fit plots.
    #[serde(skip)]
    pub measured: Mat<f64>,
    /// Simulated outputs ŷ (l × N), for fit plots.
    #[serde(skip)]
    pub simulated: Mat<f64>,
}

/// Data, POD and the order-independent part of N4SID, shared by [`identify`] and the stabilisation diagram.
pub(crate) struct Prepared {
    pub pod: Option<Pod>,
    pub u: Mat<f64>,
    pub y: Mat<f64>,
    pub y_names: Vec<String>,
    pub sub: Subspace,
}

pub(crate) fn prepare(
    data: &IdData,
    opts: &IdentifyOptions,
    max_order: usize,
    reference: Option<&ReferenceModes>,
) -> Result<Prepared, SysidError> {
    data.validate()?;
    if data.n_inputs() == 0 {
        return Err(SysidError::MissingInputs);
    }
    if data.n_outputs() == 0 {
        return Err(SysidError::MissingOutputs);
    }
    if let Some(r) = reference {
        r.check(data.n_outputs())?;
    }
    if opts.modal.zeta_max.is_nan() || opts.modal.zeta_max <= 0.0 {
        return Err(SysidError::BadOption {
            name: "modal.zeta_max",
            message: "must be positive".into(),
        });
    }
    if opts
        .modal
        .max_frequency_hz
        .is_some_and(|f| f.is_nan() || f <= 0.0)
    {
        return Err(SysidError::BadOption {
            name: "modal.max_frequency_hz",
            message: format!("{:?} must be positive", opts.modal.max_frequency_hz),
        });
    }
    if opts.modal.zeta_min.is_nan() || opts.modal.zeta_min >= opts.modal.zeta_max {
        return Err(SysidError::BadOption {
            name: "modal.zeta_min",
            message: format!("{} must be below zeta_max", opts.modal.zeta_min),
        });
    }
    let len = data.len();
    let (pod, y, y_names) = match &opts.pod {
        Some(po) => {
            let p = pod(&data.outputs, data.t0, data.dt, po)?;
            let y = p.coefficients.clone();
            let names = (1..=p.rank).map(|q| format!("pod{q}")).collect();
            (Some(p), y, names)
        }
        None => {
            let y = Mat::from_fn(data.n_outputs(), len, |r, k| data.outputs[k][r]);
            (None, y, data.output_names.clone())
        }
    };
    let u = Mat::from_fn(data.n_inputs(), len, |r, k| data.inputs[k][r]);
    let n = &opts.n4sid;
    let horizon = n
        .horizon
        .unwrap_or_else(|| default_horizon(max_order, y.nrows()));
    let sub = Subspace::new(
        u.as_ref(),
        y.as_ref(),
        data.dt,
        horizon,
        n,
        &data.input_names,
    )?;
    if max_order == 0 || max_order > sub.max_order() {
        return Err(SysidError::BadOrder {
            order: max_order,
            max: sub.max_order(),
            horizon,
            outputs: y.nrows(),
        });
    }
    Ok(Prepared {
        pod,
        u,
        y,
        y_names,
        sub,
    })
}

/// Physical complex shape of a pole: U_r·(C·ψ) with POD, C·ψ without.
pub(crate) fn physical_shape(pod: Option<&Pod>, output_shape: &[Cplx]) -> Vec<Cplx> {
    match pod {
        Some(p) => {
            let re: Vec<f64> = output_shape.iter().map(|z| z.0).collect();
            let im: Vec<f64> = output_shape.iter().map(|z| z.1).collect();
            p.expand(&re).into_iter().zip(p.expand(&im)).collect()
        }
        None => output_shape.to_vec(),
    }
}

/// A mode from a pole: real shape, and the best-MAC reference mode.
pub(crate) fn make_mode(
    pole: &Pole,
    pod: Option<&Pod>,
    reference: Option<&ReferenceModes>,
) -> (Mode, Option<Vec<f64>>) {
    let (shape, complexity) = modal::real_shape(&physical_shape(pod, &pole.output_shape));
    let mut mode = Mode {
        frequency_hz: pole.frequency_hz,
        damping_ratio: pole.damping_ratio,
        damped_frequency_hz: pole.damped_frequency_hz,
        eigenvalue: pole.continuous,
        output_norm: pole.output_norm,
        shape,
        complexity,
        mac: None,
        reference_mode: None,
        reference_frequency_hz: None,
        frequency_error: None,
        stable_orders: None,
    };
    let row = reference.map(|r| {
        let row: Vec<f64> = r
            .shapes
            .iter()
            .map(|s| modal::mac(&mode.shape, s))
            .collect();
        if let Some((q, &best)) = row.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)) {
            mode.mac = Some(best);
            mode.reference_mode = Some(q);
            mode.reference_frequency_hz = Some(r.frequencies_hz[q]);
            mode.frequency_error =
                Some((mode.frequency_hz - r.frequencies_hz[q]) / r.frequencies_hz[q]);
        }
        row
    });
    (mode, row)
}

/// Largest relative frequency difference and absolute damping-ratio difference between a
/// growing pole and its counterpart at a neighbouring order.
const CONFIRM_FREQUENCY: f64 = 0.02;
const CONFIRM_DAMPING: f64 = 0.02;

/// A growing pole (ζ < 0) of the order-`order` model stays a mode only if the models of the
/// neighbouring orders `order` ± 2 (those the horizon allows) each have a pole within 2 % in
/// frequency and 0.02 in ζ of it; else it is [`modal::PoleStatus::Unconfirmed`]. A decaying
/// spare pole is harmless (it is damped and, with a small column of C·E, not selected), but a
/// growing one with ζ < 0 would read as flutter: on the quickstart wing at 18 m/s, well damped,
/// order 8 puts a pole at 2.70 Hz with ζ = −0.039 that orders 6 and 10 do not have, while at
/// 22 m/s the growing 4.19 Hz mode is at ζ = −0.034, −0.030, −0.032 at orders 6, 8, 10. The
/// neighbours' pole need not grow itself: a mode at the edge of stability falls on either side
/// of zero from one order to the next (the X-HALE's tip mode at 15.5 m/s with the slipstream,
/// quick preset: 0.796 Hz ζ −0.0079, 0.795 Hz −0.0070, 0.806 Hz +0.0041 at orders 16, 18, 20).
fn confirm_growing(
    poles: &mut [modal::Pole],
    sub: &Subspace,
    order: usize,
    opts: &IdentifyOptions,
) -> Result<(), SysidError> {
    let growing =
        |p: &modal::Pole| p.status == modal::PoleStatus::Physical && p.damping_ratio < 0.0;
    if !poles.iter().any(growing) {
        return Ok(());
    }
    let mut neighbours = Vec::new();
    for o in [order.checked_sub(2), Some(order + 2)]
        .into_iter()
        .flatten()
    {
        if o >= 2 && o <= sub.max_order() {
            let ss = sub.estimate(o, opts.n4sid.feedthrough)?;
            neighbours.push(modal::poles(&ss, &opts.modal)?);
        }
    }
    for p in poles.iter_mut().filter(|p| growing(p)) {
        if !confirmed_by(p, &neighbours) {
            p.status = modal::PoleStatus::Unconfirmed;
        }
    }
    Ok(())
}

/// Whether every neighbouring order's poles have one (Im λ > 0) within 2 % in frequency and
/// 0.02 in ζ of `p`, growing or not; no neighbours, no confirmation.
fn confirmed_by(p: &modal::Pole, neighbours: &[Vec<modal::Pole>]) -> bool {
    !neighbours.is_empty()
        && neighbours.iter().all(|ps| {
            ps.iter().any(|q| {
                q.discrete.1 > 0.0
                    && (q.frequency_hz - p.frequency_hz).abs() <= CONFIRM_FREQUENCY * p.frequency_hz
                    && (q.damping_ratio - p.damping_ratio).abs() <= CONFIRM_DAMPING
            })
        })
}

/// Identify the modes of `data` at order `opts.n4sid.order`: POD (if asked), N4SID, pole filtering
/// (conjugate pairs, 0 < ζ < ζ_max), then the paper's selection of the modes whose columns of C·E have the
/// largest norms (as many as POD modes unless `opts.modal.max_modes` says otherwise), shapes U_r·C·E made
/// real, MAC against `reference`, and the NRMSE of each identified output.
pub fn identify(
    data: &IdData,
    opts: &IdentifyOptions,
    reference: Option<&ReferenceModes>,
) -> Result<Identification, SysidError> {
    let order = opts.n4sid.order;
    let prep = prepare(data, opts, order, reference)?;
    let ss = prep.sub.estimate(order, opts.n4sid.feedthrough)?;
    let mut all = modal::poles(&ss, &opts.modal)?;
    confirm_growing(&mut all, &prep.sub, order, opts)?;
    let count = opts.modal.max_modes.unwrap_or(prep.y.nrows());
    let selected = modal::select_by_output_norm(&all, count);
    let mut warnings = prep
        .pod
        .as_ref()
        .map(|p| p.warnings.clone())
        .unwrap_or_default();
    warnings.extend(prep.sub.warnings().iter().cloned());
    let physical = all
        .iter()
        .filter(|p| p.status == modal::PoleStatus::Physical)
        .count();
    if physical < count {
        let msg = format!(
            "order {order} gives {physical} physical pole pair(s), fewer than the {count} modes asked for; \
             raise the order or check the excitation"
        );
        tracing::warn!("{msg}");
        warnings.push(msg);
    }
    let mut modes = Vec::with_capacity(selected.len());
    let mut mac_rows = Vec::new();
    for p in &selected {
        let (mode, row) = make_mode(p, prep.pod.as_ref(), reference);
        modes.push(mode);
        if let Some(r) = row {
            mac_rows.push(r);
        }
    }
    let (fit_model, fits_without) = modal::without_spare_growth(&ss, &all)?;
    let x0 = modal::initial_state(&fit_model, prep.u.as_ref(), prep.y.as_ref());
    let simulated = fit_model.simulate(prep.u.as_ref(), &x0);
    let fits = modal::nrmse(prep.y.as_ref(), simulated.as_ref())
        .into_iter()
        .zip(&prep.y_names)
        .map(|(e, name)| OutputFit {
            name: name.clone(),
            nrmse: e,
            fit_percent: 100.0 * (1.0 - e),
        })
        .collect::<Vec<OutputFit>>();
    warnings.extend(poor_fits(&fits));
    Ok(Identification {
        modes,
        dt: data.dt,
        samples: data.len(),
        inputs: data.input_names.clone(),
        outputs: data.output_names.clone(),
        order,
        horizon: prep.sub.horizon(),
        weighting: opts.n4sid.weighting,
        singular_values: prep.sub.singular_values().to_vec(),
        poles: all,
        fits,
        fits_without,
        mac_matrix: reference.map(|_| mac_rows),
        model: ss,
        warnings,
        measured: prep.y,
        simulated,
        pod: prep.pod,
    })
}

/// A warning for every output the simulated model fits below 0 % (NaN included): its response
/// is further from the record than the record's own mean, so the model does not describe the
/// record and its modes are doubtful. Seen on the X-HALE runs decimated by 10 at order 18 (the
/// step 0.06 s into 223 samples: fits down to −4e7 %).
fn poor_fits(fits: &[OutputFit]) -> Vec<String> {
    fits.iter()
        .filter(|f| f.fit_percent.is_nan() || f.fit_percent < 0.0)
        .map(|f| {
            let msg = format!(
                "output `{}` fits {:.1} %: the model's simulated response is further from the record than \
                 the record's mean, so its modes are doubtful; lower the order, lengthen the window or \
                 check the excitation",
                f.name, f.fit_percent
            );
            tracing::warn!("{msg}");
            msg
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sysid::verification::ShearFrame;
    use crate::sysid::{PodRank, PodReference};

    fn shear_data() -> IdData {
        // ref: shared/reference/sysid.md §3 — 5 force inputs, displacement outputs, ZOH Δt = 0.01 s,
        // N = 6000, unit white-noise inputs, output noise 5 % of each channel's standard deviation.
        ShearFrame::default()
            .simulate(6000, 0.01, 12345, 0.05, 987654321)
            .unwrap()
    }

    fn shear_opts(p: PodRank, order: usize) -> IdentifyOptions {
        IdentifyOptions {
            pod: Some(PodOptions {
                reference: PodReference::Mean,
                rank: p,
                warn_energy: 1e-3,
            }),
            n4sid: N4sidOptions {
                order,
                horizon: Some(20),
                ..Default::default()
            },
            modal: ModalOptions::default(),
        }
    }

    /// 5-DOF shear frame, 5 % output noise, 5 POD modes, robust N4SID with i = 20 (sysid.md §3): every
    /// frequency within 0.1 % of the eigensolution, every damping ratio within 0.002 of 0.02, every MAC above
    /// 0.999 — at order 10 and at order 18 (where the column-norm rule must pick the 5 structural modes).
    #[test]
    fn shear_frame_five_pod_modes() {
        // ref: shared/reference/sysid.md §3 (suggested thresholds)
        let data = shear_data();
        let truth = ShearFrame::default().modes().unwrap();
        for order in [10, 18] {
            let id = identify(&data, &shear_opts(PodRank::Modes(5), order), Some(&truth)).unwrap();
            assert_eq!(id.modes.len(), 5, "order {order}: {} modes", id.modes.len());
            for (q, m) in id.modes.iter().enumerate() {
                let f_ref = truth.frequencies_hz[q];
                let df = (m.frequency_hz - f_ref) / f_ref;
                println!(
                    "order {order} mode {}: f = {:.5} Hz ({:+.4} %), zeta = {:.5}, MAC = {:.6}",
                    q + 1,
                    m.frequency_hz,
                    100.0 * df,
                    m.damping_ratio,
                    m.mac.unwrap()
                );
                assert!(
                    df.abs() < 1e-3,
                    "order {order} mode {q}: f = {} vs {f_ref}",
                    m.frequency_hz
                );
                assert!(
                    (m.damping_ratio - 0.02).abs() < 0.002,
                    "order {order} mode {q}: zeta = {}",
                    m.damping_ratio
                );
                assert_eq!(m.reference_mode, Some(q));
                assert!(
                    m.mac.unwrap() > 0.999,
                    "order {order} mode {q}: MAC = {:?}",
                    m.mac
                );
            }
            for fit in &id.fits {
                println!("order {order} {}: NRMSE {:.4}", fit.name, fit.nrmse);
            }
            // Each POD coefficient carries ≥ 0.28 % of the energy and 5 % noise: the simulated fit must beat
            // NRMSE 0.5 on every coefficient (a model without the right dynamics is near 1).
            assert!(id.fits.iter().all(|f| f.nrmse < 0.5), "fits {:?}", id.fits);
        }
    }

    /// With a 99 % energy rule the POD keeps 3 modes (sysid.md §3: cumulative energy 0.94577, 0.98652,
    /// 0.99368, … for that draw; here within 0.01 of those) and warns that it drops modes the data contain.
    #[test]
    fn shear_frame_energy_rule_warns() {
        // ref: shared/reference/sysid.md §3
        let data = shear_data();
        let id = identify(&data, &shear_opts(PodRank::Energy(0.99), 10), None).unwrap();
        let pod = id.pod.as_ref().unwrap();
        println!("cumulative energy {:?}", pod.cumulative_energy);
        for (c, r) in pod
            .cumulative_energy
            .iter()
            .zip([0.94577, 0.98652, 0.99368, 0.99720, 1.0])
        {
            assert!((c - r).abs() < 0.01, "cumulative energy {c} vs {r}");
        }
        assert_eq!(pod.rank, 3);
        assert!(
            !id.warnings.is_empty() && id.warnings[0].contains("drops mode(s) 4"),
            "{:?}",
            id.warnings
        );
        assert!(id.modes.len() <= 3);
    }

    /// Bad input at the top level: a reference with a different DOF count, NaN in the data, too few
    /// snapshots for the horizon, missing inputs.
    #[test]
    fn identify_bad_input() {
        let data = ShearFrame::default()
            .simulate(600, 0.01, 1, 0.0, 2)
            .unwrap();
        let opts = shear_opts(PodRank::Modes(5), 10);
        let mut truth = ShearFrame::default().modes().unwrap();
        truth.shapes[2].pop();
        let e = identify(&data, &opts, Some(&truth)).unwrap_err();
        assert!(
            matches!(
                e,
                SysidError::ReferenceShape {
                    mode: 2,
                    expected: 5,
                    found: 4
                }
            ),
            "{e}"
        );
        let mut bad = data.clone();
        bad.outputs[42][3] = f64::NAN;
        let e = identify(&bad, &opts, None).unwrap_err();
        assert!(
            matches!(&e, SysidError::NonFinite { sample: 42, channel, .. } if channel == "q4"),
            "{e}"
        );
        // Horizon 20, 5 inputs, 5 outputs: 2·20 − 1 + 2·20·10 = 439 samples needed.
        let short = data.window(None, Some(3.0)).unwrap();
        let e = identify(&short, &opts, None).unwrap_err();
        assert!(
            matches!(
                e,
                SysidError::TooFewSnapshots {
                    needed: 439,
                    available: 301,
                    ..
                }
            ),
            "{e}"
        );
        let mut none = data.clone();
        none.input_names.clear();
        none.inputs.iter_mut().for_each(|u| u.clear());
        assert!(matches!(
            identify(&none, &opts, None),
            Err(SysidError::MissingInputs)
        ));
    }

    /// Noise-free shear frame written to CSV, read back, identified without POD from all 5 displacement
    /// channels at order 10: frequencies within 1e-6 relative of the eigensolution (ZOH is exact), damping
    /// within 1e-6 of 0.02, NRMSE below 1e-6 on every output (the model reproduces the data).
    #[test]
    fn csv_round_trip_noise_free() {
        // ref: shared/reference/sysid.md §3 (system), analytic exactness of noise-free identification
        let data = ShearFrame::default()
            .simulate(3000, 0.01, 77, 0.0, 0)
            .unwrap();
        let mut text = String::from("t,F1,F2,F3,F4,F5,q1,q2,q3,q4,q5\n");
        for k in 0..data.len() {
            let row: Vec<String> = data.inputs[k]
                .iter()
                .chain(&data.outputs[k])
                .map(|v| format!("{v:e}"))
                .collect();
            text.push_str(&format!("{},{}\n", data.time(k), row.join(",")));
        }
        let inputs: Vec<String> = (1..=5).map(|i| format!("F{i}")).collect();
        let back = crate::sysid::csv::parse_csv(&text)
            .unwrap()
            .select(&inputs, None)
            .unwrap();
        assert_eq!(back.output_names, data.output_names);
        let opts = IdentifyOptions {
            pod: None,
            n4sid: N4sidOptions {
                order: 10,
                horizon: Some(10),
                ..Default::default()
            },
            modal: ModalOptions::default(),
        };
        let truth = ShearFrame::default().modes().unwrap();
        let id = identify(&back, &opts, Some(&truth)).unwrap();
        assert_eq!(id.modes.len(), 5);
        for (q, m) in id.modes.iter().enumerate() {
            let df = (m.frequency_hz - truth.frequencies_hz[q]) / truth.frequencies_hz[q];
            println!(
                "noise-free mode {}: df {df:.2e}, zeta {:.9}, MAC {:.12}",
                q + 1,
                m.damping_ratio,
                m.mac.unwrap()
            );
            assert!(df.abs() < 1e-6, "mode {q}: df = {df}");
            assert!(
                (m.damping_ratio - 0.02).abs() < 1e-6,
                "mode {q}: zeta = {}",
                m.damping_ratio
            );
            assert!(m.mac.unwrap() > 1.0 - 1e-9);
        }
        for f in &id.fits {
            println!("noise-free {}: NRMSE {:.2e}", f.name, f.nrmse);
            assert!(f.nrmse < 1e-6, "{}: NRMSE {}", f.name, f.nrmse);
        }
    }

    /// structure-node's modal JSON is read node-major; a report for another node count is an error that
    /// names both counts.
    #[test]
    fn modal_json_reference() {
        let text = r#"{"model":"linear","nodes":2,"normalisation":"mass","modes":[
            {"frequency_hz":1.5,"omega_rad_s":9.42,"type":"bending","energy":{},
             "shape":{"displacement":[[0,0,0],[0.1,0.2,0.3]],"rotation":[[0,0,0],[0,0,0]]}}]}"#;
        let r = ReferenceModes::from_modal_json(text, 2).unwrap();
        assert_eq!(r.frequencies_hz, vec![1.5]);
        assert_eq!(r.shapes[0], vec![0.0, 0.0, 0.0, 0.1, 0.2, 0.3]);
        let e = ReferenceModes::from_modal_json(text, 111).unwrap_err();
        assert!(
            matches!(
                e,
                SysidError::ReferenceNodes {
                    expected: 111,
                    found: 2
                }
            ),
            "{e}"
        );
        assert!(e.to_string().contains("111") && e.to_string().contains('2'));
        assert!(matches!(
            ReferenceModes::from_modal_json("{", 2),
            Err(SysidError::ReferenceJson(_))
        ));
    }

    /// The shape of the paper's X-HALE verification run (§4.2) on the shear frame: three loads (5, 1, 1 N on
    /// DOFs 1, 3, 5) all stepped on at 1.5 s — linearly dependent inputs — noise-free, POD about the first
    /// snapshot, 5 POD modes, order 18 with the default horizon and the column-norm selection. Damped
    /// (ζ = 0.02) and undamped (ζ = 0, with zeta_min = −0.01): frequencies within 1e-6 relative, ζ within
    /// 1e-6 of the truth, MAC > 1 − 1e-6 (noise-free identification is exact up to round-off), and a
    /// warning about the dependent inputs.
    #[test]
    fn collinear_step_loads_like_xhale() {
        // ref: shared/reference/sysid.md §3 (system); paper §4.2 (excitation)
        for zeta in [0.02, 0.0] {
            let sf = ShearFrame {
                zeta,
                ..Default::default()
            };
            let truth = sf.modes().unwrap();
            let data = sf
                .step_response(4000, 0.01, 1.5, &[(0, 5.0), (2, 1.0), (4, 1.0)])
                .unwrap();
            let mut opts = shear_opts(PodRank::Modes(5), 18);
            opts.pod.as_mut().unwrap().reference = PodReference::First;
            opts.n4sid.horizon = None;
            opts.modal.zeta_min = -0.01;
            let id = identify(&data, &opts, Some(&truth)).unwrap();
            assert!(
                id.warnings.iter().any(|w| w.contains("linearly dependent")),
                "{:?}",
                id.warnings
            );
            assert_eq!(id.modes.len(), 5, "zeta {zeta}: {:?}", id.poles);
            for (q, m) in id.modes.iter().enumerate() {
                let df = (m.frequency_hz - truth.frequencies_hz[q]) / truth.frequencies_hz[q];
                println!(
                    "steps, zeta {zeta}, mode {}: df {df:.2e}, zeta {:.3e}, MAC {:.10}",
                    q + 1,
                    m.damping_ratio,
                    m.mac.unwrap()
                );
                assert!(df.abs() < 1e-6, "zeta {zeta} mode {q}: df = {df}");
                assert!(
                    (m.damping_ratio - zeta).abs() < 1e-6,
                    "zeta {zeta} mode {q}: {}",
                    m.damping_ratio
                );
                assert!(
                    m.mac.unwrap() > 1.0 - 1e-6,
                    "zeta {zeta} mode {q}: MAC {:?}",
                    m.mac
                );
            }
        }
    }

    /// `y += 2 % of each output's range · envelope(t) · sin(2π f t + j)` on every output j: a
    /// rotor's harmonic on the structure's record.
    fn add_harmonic(data: &mut IdData, dt: f64, f_hz: f64, envelope: impl Fn(f64) -> f64) {
        let w = 2.0 * std::f64::consts::PI * f_hz;
        for j in 0..data.n_outputs() {
            let range = data.outputs.iter().map(|y| y[j].abs()).fold(0.0, f64::max);
            for (k, y) in data.outputs.iter_mut().enumerate() {
                let t = k as f64 * dt;
                y[j] += 0.02 * range * envelope(t) * (w * t + j as f64).sin();
            }
        }
    }

    /// The shear frame's five modes, in order: f within 0.1 % of the eigensolution, ζ within
    /// 0.001 of `zeta`, MAC above 0.9999.
    fn assert_shear_frame_modes(
        id: &Identification,
        truth: &ReferenceModes,
        zeta: f64,
        what: &str,
    ) {
        assert_eq!(id.modes.len(), 5, "{what}: {:?}", id.poles);
        for (q, m) in id.modes.iter().enumerate() {
            let df = (m.frequency_hz - truth.frequencies_hz[q]) / truth.frequencies_hz[q];
            println!(
                "{what}: mode {}: f = {:.5} Hz ({:+.4} %), zeta = {:+.5}, MAC = {:.6}",
                q + 1,
                m.frequency_hz,
                100.0 * df,
                m.damping_ratio,
                m.mac.unwrap()
            );
            assert!(df.abs() < 1e-3, "{what}: mode {q}: f = {}", m.frequency_hz);
            assert!(
                (m.damping_ratio - zeta).abs() < 1e-3,
                "{what}: mode {q}: zeta = {}",
                m.damping_ratio
            );
            assert!(m.mac.unwrap() > 0.9999, "{what}: mode {q}: MAC {:?}", m.mac);
        }
    }

    /// The X-HALE records' situation: the structure sampled at 1 kHz (paper's runs: 500–590 Hz),
    /// modes at 0.9–6 Hz, and on every output a sustained rotor harmonic at 117 Hz (the 7000 RPM
    /// run's 1P; 2 % of the channel's largest step response, with a 10 % beat).
    /// Undecimated, order 12 spends pole pairs on it and misses modes 3–5 by up to 3 % in f and
    /// 0.004 in ζ.
    /// Decimated by 10 (0.8 × 50 Hz cut-off) the five modes come back: frequencies within 0.1 %,
    /// ζ within 0.001 of 0.02, MAC > 0.9999 (sysid.md §3 for the system; tighter than the
    /// noisy-data thresholds of `shear_frame_five_pod_modes`, the harmonic's residual after the
    /// filter being 1/(1 + (117/40)⁸) ≈ 2e-4 of it). The spare states of noise-free data come
    /// out growing; simulated with them the model diverged (NRMSE NaN on every output), so the
    /// fits simulate the model without them: finite on every output, and within 5 % on the
    /// first POD coefficient, which carries 99.8 % of the energy (`shear_frame_five_pod_modes`
    /// asks 50 % of every coefficient with 5 % noise; noise-free, 30 % here).
    #[test]
    fn decimation_removes_a_rotor_harmonic() {
        // ref: shared/reference/sysid.md §3 (system); paper §4.2 (excitation)
        let sf = ShearFrame::default();
        let truth = sf.modes().unwrap();
        let dt = 0.001;
        let data = sf
            .step_response(6000, dt, 1.5, &[(0, 5.0), (2, 1.0), (4, 1.0)])
            .unwrap()
            .window(Some(1.4), None)
            .unwrap();
        // Order 12 for 5 modes (at 18 the decimated modes come out to 1e-5, and undecimated
        // too: the spare pairs take the harmonic).
        let mut opts = shear_opts(PodRank::Modes(5), 12);
        opts.pod.as_mut().unwrap().reference = PodReference::First;
        opts.n4sid.horizon = None;
        let mut data = data;
        add_harmonic(&mut data, dt, 117.0, |t| {
            1.0 + 0.1 * (2.0 * std::f64::consts::PI * 0.7 * t).sin()
        });
        let raw = identify(&data, &opts, Some(&truth)).unwrap();
        for m in &raw.modes {
            println!(
                "undecimated: f = {:.4} Hz, zeta = {:+.4}",
                m.frequency_hz, m.damping_ratio
            );
        }
        let id = identify(&data.decimate(10).unwrap(), &opts, Some(&truth)).unwrap();
        assert_shear_frame_modes(&id, &truth, 0.02, "decimated");
        for fit in &id.fits {
            println!("decimated {}: NRMSE {:.5}", fit.name, fit.nrmse);
        }
        assert!(!id.fits_without.is_empty());
        println!("POD energy {:?}", id.pod.as_ref().unwrap().energy);
        assert!(id.fits[0].nrmse < 0.05, "{:?}", id.fits);
        assert!(id.fits.iter().all(|f| f.nrmse < 0.3), "{:?}", id.fits);
    }

    /// A flutter study's records grow: the shear frame with every mode at ζ = −0.02 (modal
    /// damping of the eigensolution, sysid.md §3), a step load at 1.5 s, and a growing 117 Hz
    /// harmonic of 2 % on every output (a rotor's once per revolution, as in the X-HALE runs).
    /// The ζ > −0.01 rule of undamped structures rejects the growing modes; ζ > −0.25 below
    /// 50 Hz finds all five (f within 0.1 %, ζ within 0.001 of −0.02) and marks the harmonic's
    /// poles out of band.
    #[test]
    fn growing_modes_are_kept_and_a_harmonic_is_out_of_band() {
        let sf = ShearFrame {
            zeta: -0.02,
            ..Default::default()
        };
        let truth = sf.modes().unwrap();
        let dt = 0.001;
        let mut data = sf
            .step_response(6000, dt, 1.5, &[(0, 5.0), (2, 1.0), (4, 1.0)])
            .unwrap()
            .window(Some(1.4), None)
            .unwrap();
        add_harmonic(&mut data, dt, 117.0, |t| (0.3 * t).exp());
        let mut opts = shear_opts(PodRank::Modes(5), 14);
        opts.pod.as_mut().unwrap().reference = PodReference::First;
        opts.n4sid.horizon = None;
        opts.modal.zeta_min = -0.01;
        let clipped = identify(&data, &opts, Some(&truth)).unwrap();
        assert!(
            clipped.modes.iter().all(|m| m.frequency_hz > 50.0),
            "ζ > −0.01 kept a growing mode: {:?}",
            clipped.modes
        );
        opts.modal.zeta_min = -0.25;
        opts.modal.max_frequency_hz = Some(50.0);
        let id = identify(&data, &opts, Some(&truth)).unwrap();
        assert_shear_frame_modes(&id, &truth, -0.02, "growing");
        assert!(
            id.poles
                .iter()
                .any(|p| p.status == modal::PoleStatus::OutOfBand
                    && (p.frequency_hz - 117.0).abs() < 1.0),
            "{:?}",
            id.poles
        );
    }

    /// A pole of f Hz and damping ratio ζ at dt = 0.002 s (the X-HALE records), Im λ > 0.
    fn pole(f: f64, zeta: f64) -> modal::Pole {
        let w = 2.0 * std::f64::consts::PI * f;
        let lc = (-zeta * w, w * (1.0 - zeta * zeta).sqrt());
        let dt = 0.002;
        let m = (lc.0 * dt).exp();
        modal::Pole {
            discrete: (m * (lc.1 * dt).cos(), m * (lc.1 * dt).sin()),
            continuous: lc,
            frequency_hz: f,
            damped_frequency_hz: lc.1 / (2.0 * std::f64::consts::PI),
            damping_ratio: zeta,
            status: modal::PoleStatus::Physical,
            output_norm: 1.0,
            output_shape: Vec::new(),
        }
    }

    /// The confirmation of a growing pole by the neighbouring orders, with the poles of two real
    /// identifications: the X-HALE's tip mode at 15.5 m/s with the slipstream (quick preset,
    /// docs/xhale-study/quick-2026-12-22: 0.796 Hz ζ −0.0079, 0.795 Hz −0.0070, 0.806 Hz +0.0041
    /// at orders 16, 18, 20) is confirmed though order 20 has it decaying; the quickstart wing's
    /// spare pole at 18 m/s (2.70 Hz, ζ −0.039 at order 8 alone) is not by poles 5 % away or
    /// 0.03 apart in ζ, nor without neighbours.
    #[test]
    fn a_growing_pole_is_confirmed_by_its_neighbours_on_either_side_of_zero() {
        let tip = pole(0.795, -0.0070);
        let orders = [vec![pole(0.796, -0.0079)], vec![pole(0.806, 0.0041)]];
        assert!(confirmed_by(&tip, &orders));
        let spare = pole(2.70, -0.039);
        assert!(!confirmed_by(
            &spare,
            &[vec![pole(2.835, -0.039)], vec![pole(2.70, -0.035)]]
        ));
        assert!(!confirmed_by(
            &spare,
            &[vec![pole(2.70, -0.035)], vec![pole(2.70, -0.009)]]
        ));
        assert!(!confirmed_by(&spare, &[]));
        // A conjugate (Im λ < 0) does not count.
        let mut conj = pole(2.70, -0.035);
        conj.discrete.1 = -conj.discrete.1;
        assert!(!confirmed_by(&spare, &[vec![conj]]));
        assert!(confirmed_by(
            &spare,
            &[vec![pole(2.70, -0.035)], vec![pole(2.68, -0.050)]]
        ));
    }

    /// A record the model cannot describe is said so. The shear frame's step response (sysid.md
    /// §3 system, paper §4.2 excitation) in a window of 2.26 s from 0.06 s before the step,
    /// decimated by 10 to 219 samples, at order 18 — the shape of the X-HALE records decimated
    /// by 10. Noise-free, the four POD coefficients fit 62–99 % and the four lowest modes come
    /// back (f within 1e-6 relative): no warning. With Gaussian noise of 5 % of each output's
    /// standard deviation three of the fits fall below 0 % (44, −43, −41, −37 %): a warning
    /// names each such output.
    #[test]
    fn a_fit_below_zero_is_a_warning() {
        // ref: shared/reference/sysid.md §3 (system); fit below 0 = NRMSE above 1 (worse than the mean)
        let sf = ShearFrame::default();
        let clean = sf
            .step_response(3700, 0.001, 1.5, &[(0, 5.0), (2, 1.0), (4, 1.0)])
            .unwrap()
            .window(Some(1.44), None)
            .unwrap()
            .decimate(10)
            .unwrap();
        let mut opts = shear_opts(PodRank::Modes(4), 18);
        opts.pod.as_mut().unwrap().reference = PodReference::First;
        opts.n4sid.horizon = None;
        let fit_warnings = |id: &Identification| {
            id.warnings
                .iter()
                .filter(|w| w.contains("fits") && w.contains("modes are doubtful"))
                .cloned()
                .collect::<Vec<_>>()
        };
        let id = identify(&clean, &opts, None).unwrap();
        println!("noise-free fits {:?}", id.fits);
        assert!(
            id.fits.iter().all(|f| f.fit_percent > 50.0),
            "{:?}",
            id.fits
        );
        assert!(fit_warnings(&id).is_empty(), "{:?}", id.warnings);
        let truth = sf.modes().unwrap();
        assert_eq!(id.modes.len(), 4);
        for (m, f) in id.modes.iter().zip(&truth.frequencies_hz) {
            assert!(
                (m.frequency_hz - f).abs() < 1e-6 * f,
                "{} vs {f} Hz",
                m.frequency_hz
            );
        }
        let mut noisy = clean.clone();
        let mut g = crate::sysid::noise::WhiteNoise::new(20261222);
        for ch in 0..noisy.n_outputs() {
            let n = noisy.len() as f64;
            let mean = noisy.outputs.iter().map(|y| y[ch]).sum::<f64>() / n;
            let sd = (noisy
                .outputs
                .iter()
                .map(|y| (y[ch] - mean).powi(2))
                .sum::<f64>()
                / n)
                .sqrt();
            for y in noisy.outputs.iter_mut() {
                y[ch] += 0.05 * sd * g.normal();
            }
        }
        let id = identify(&noisy, &opts, None).unwrap();
        println!("noisy fits {:?}", id.fits);
        let poor: Vec<&OutputFit> = id.fits.iter().filter(|f| f.fit_percent < 0.0).collect();
        assert!(!poor.is_empty(), "{:?}", id.fits);
        let warned = fit_warnings(&id);
        assert_eq!(warned.len(), poor.len(), "{warned:?}");
        for f in poor {
            assert!(
                warned.iter().any(|w| w.contains(&format!("`{}`", f.name))),
                "{warned:?}"
            );
        }
    }
}
