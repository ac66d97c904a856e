//! Stabilisation diagram: the physical poles at every order of a range, each flagged stable when the previous
//! order has a pole within the frequency, damping and shape (MAC) tolerances; poles stable at enough orders
//! are clustered into modes.

use std::ops::RangeInclusive;

use serde::{Deserialize, Serialize};

use super::identify::{make_mode, prepare, IdentifyOptions, Mode, ReferenceModes};
use super::modal::{self, Pole, PoleStatus};
use super::{IdData, SysidError};

/// Stability tolerances between consecutive orders.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StabilisationOptions {
    /// Largest relative frequency change |f₁ − f₂|/f₁.
    pub frequency_tol: f64,
    /// Largest relative damping change |ζ₁ − ζ₂|/|ζ₁|.
    pub damping_tol: f64,
    /// Damping changes up to this absolute value always count as stable (lightly damped or undamped
    /// structures, where the relative change of a ζ near 0 means nothing).
    pub damping_abs_tol: f64,
    /// Smallest MAC between the output shapes C·ψ of the two poles.
    pub mac_min: f64,
    /// A mode is reported when its pole is fully stable at at least this many orders.
    pub min_stable_orders: usize,
}

impl Default for StabilisationOptions {
    fn default() -> Self {
        Self {
            frequency_tol: 0.01,
            damping_tol: 0.05,
            damping_abs_tol: 0.002,
            mac_min: 0.98,
            min_stable_orders: 5,
        }
    }
}

/// One physical pole of the diagram.
#[derive(Clone, Debug, Serialize)]
pub struct StabilityPole {
    /// Undamped natural frequency, Hz.
    pub frequency_hz: f64,
    /// Damping ratio.
    pub damping_ratio: f64,
    /// Stable in frequency against the previous order.
    pub stable_frequency: bool,
    /// Stable in frequency and damping.
    pub stable_damping: bool,
    /// Stable in frequency, damping and shape: a fully stable pole.
    pub stable: bool,
    /// Best MAC against the previous order's poles within the frequency tolerance.
    pub mac_previous: Option<f64>,
    #[serde(skip)]
    pole: Pole,
}

/// The physical poles of one order.
#[derive(Clone, Debug, Serialize)]
pub struct OrderPoles {
    /// Model order.
    pub order: usize,
    /// Physical poles (0 < ζ < ζ_max, Im λ > 0), increasing frequency.
    pub poles: Vec<StabilityPole>,
}

/// Result of [`stabilisation`].
#[derive(Clone, Debug, Serialize)]
pub struct StabilisationDiagram {
    /// Horizon used for every order.
    pub horizon: usize,
    /// Singular values of the weighted projection (the same for every order).
    pub singular_values: Vec<f64>,
    /// Poles per order.
    pub orders: Vec<OrderPoles>,
    /// Modes stable at ≥ `min_stable_orders` orders, increasing frequency: the pole of the highest order in
    /// each cluster, with `stable_orders` set.
    pub modes: Vec<Mode>,
    /// Warnings (POD).
    pub warnings: Vec<String>,
}

/// Identify at every order of `orders` with one horizon (the default is chosen for the largest order) and one
/// factorisation of the data, and build the stabilisation diagram.
pub fn stabilisation(
    data: &IdData,
    orders: RangeInclusive<usize>,
    opts: &IdentifyOptions,
    stab: &StabilisationOptions,
    reference: Option<&ReferenceModes>,
) -> Result<StabilisationDiagram, SysidError> {
    let (lo, hi) = (*orders.start(), *orders.end());
    if lo == 0 || lo > hi {
        return Err(SysidError::BadOption {
            name: "orders",
            message: format!("range {lo}..={hi}"),
        });
    }
    let prep = prepare(data, opts, hi, reference)?;
    let mut out: Vec<OrderPoles> = Vec::with_capacity(hi - lo + 1);
    for order in lo..=hi {
        let ss = prep.sub.estimate(order, opts.n4sid.feedthrough)?;
        let mut phys: Vec<Pole> = modal::poles(&ss, &opts.modal)?
            .into_iter()
            .filter(|p| p.status == PoleStatus::Physical)
            .collect();
        phys.sort_by(|a, b| a.frequency_hz.total_cmp(&b.frequency_hz));
        let prev = out.last();
        let poles = phys
            .into_iter()
            .map(|p| {
                let (mut sf, mut sd, mut st, mut best_mac) = (false, false, false, None::<f64>);
                if let Some(prev) = prev {
                    for q in &prev.poles {
                        let df = (p.frequency_hz - q.frequency_hz).abs() / p.frequency_hz;
                        if df > stab.frequency_tol {
                            continue;
                        }
                        sf = true;
                        let dz = (p.damping_ratio - q.damping_ratio).abs();
                        let m = modal::mac_complex(&p.output_shape, &q.pole.output_shape);
                        best_mac = Some(best_mac.map_or(m, |b| b.max(m)));
                        if dz
                            <= (stab.damping_tol * p.damping_ratio.abs()).max(stab.damping_abs_tol)
                        {
                            sd = true;
                            if m >= stab.mac_min {
                                st = true;
                            }
                        }
                    }
                }
                StabilityPole {
                    frequency_hz: p.frequency_hz,
                    damping_ratio: p.damping_ratio,
                    stable_frequency: sf,
                    stable_damping: sd,
                    stable: st,
                    mac_previous: best_mac,
                    pole: p,
                }
            })
            .collect();
        out.push(OrderPoles { order, poles });
    }

    // Cluster the fully stable poles by frequency.
    let mut stable: Vec<(usize, &StabilityPole)> = out
        .iter()
        .flat_map(|o| {
            o.poles
                .iter()
                .filter(|p| p.stable)
                .map(move |p| (o.order, p))
        })
        .collect();
    stable.sort_by(|a, b| a.1.frequency_hz.total_cmp(&b.1.frequency_hz));
    let mut modes = Vec::new();
    let mut k = 0;
    while k < stable.len() {
        let f0 = stable[k].1.frequency_hz;
        let mut e = k + 1;
        while e < stable.len() && (stable[e].1.frequency_hz - f0) / f0 <= stab.frequency_tol {
            e += 1;
        }
        let cluster = &stable[k..e];
        let mut orders_in: Vec<usize> = cluster.iter().map(|c| c.0).collect();
        orders_in.dedup();
        orders_in.sort_unstable();
        orders_in.dedup();
        if orders_in.len() >= stab.min_stable_orders {
            let rep = cluster.iter().max_by_key(|c| c.0).map(|c| c.1);
            if let Some(rep) = rep {
                let (mut mode, _) = make_mode(&rep.pole, prep.pod.as_ref(), reference);
                mode.stable_orders = Some(orders_in.len());
                modes.push(mode);
            }
        }
        k = e;
    }
    Ok(StabilisationDiagram {
        horizon: prep.sub.horizon(),
        singular_values: prep.sub.singular_values().to_vec(),
        orders: out,
        modes,
        warnings: {
            let mut w = prep
                .pod
                .as_ref()
                .map(|p| p.warnings.clone())
                .unwrap_or_default();
            w.extend(prep.sub.warnings().iter().cloned());
            w
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sysid::verification::ShearFrame;
    use crate::sysid::{ModalOptions, N4sidOptions, PodOptions, PodRank, PodReference};

    /// Stabilisation diagram of the 5-DOF shear frame (5 % output noise, 5 POD modes, i = 20, orders 4..=24):
    /// exactly the five structural modes are stable at ≥ 5 orders, each within 0.1 % in frequency and 0.002
    /// in damping of the truth, MAC > 0.999 (the thresholds of sysid.md §3).
    #[test]
    fn shear_frame_stabilisation() {
        // ref: shared/reference/sysid.md §3
        let data = ShearFrame::default()
            .simulate(6000, 0.01, 12345, 0.05, 987654321)
            .unwrap();
        let truth = ShearFrame::default().modes().unwrap();
        let opts = IdentifyOptions {
            pod: Some(PodOptions {
                reference: PodReference::Mean,
                rank: PodRank::Modes(5),
                warn_energy: 1e-3,
            }),
            n4sid: N4sidOptions {
                horizon: Some(20),
                ..Default::default()
            },
            modal: ModalOptions::default(),
        };
        let st = stabilisation(
            &data,
            4..=24,
            &opts,
            &StabilisationOptions::default(),
            Some(&truth),
        )
        .unwrap();
        for m in &st.modes {
            println!(
                "stable mode f = {:.5} Hz, zeta = {:.5}, MAC = {:.6}, stable at {} orders",
                m.frequency_hz,
                m.damping_ratio,
                m.mac.unwrap(),
                m.stable_orders.unwrap()
            );
        }
        assert_eq!(st.modes.len(), 5);
        for (q, m) in st.modes.iter().enumerate() {
            let f_ref = truth.frequencies_hz[q];
            assert!(
                ((m.frequency_hz - f_ref) / f_ref).abs() < 1e-3,
                "mode {q}: f = {} vs {f_ref}",
                m.frequency_hz
            );
            assert!(
                (m.damping_ratio - 0.02).abs() < 0.002,
                "mode {q}: zeta = {}",
                m.damping_ratio
            );
            assert!(m.mac.unwrap() > 0.999, "mode {q}: MAC = {:?}", m.mac);
        }
        // Orders below 10 cannot hold all five pairs: order 4 has at most 2 physical poles.
        assert!(st.orders[0].poles.len() <= 2);
    }

    /// Undamped shear frame under three collinear step loads (the X-HALE verification shape, noise-free),
    /// zeta_min = −0.01, orders 10..=30: the five modes are stable (the absolute damping tolerance handles
    /// ζ ≈ 0) and exact to 1e-6 in frequency and damping.
    #[test]
    fn undamped_step_stabilisation() {
        // ref: shared/reference/sysid.md §3 (system); paper §4.2 (excitation)
        let sf = ShearFrame {
            zeta: 0.0,
            ..Default::default()
        };
        let truth = sf.modes().unwrap();
        let data = sf
            .step_response(3000, 0.01, 1.5, &[(0, 5.0), (2, 1.0), (4, 1.0)])
            .unwrap();
        let opts = IdentifyOptions {
            pod: Some(PodOptions {
                reference: PodReference::First,
                rank: PodRank::Modes(5),
                warn_energy: 1e-3,
            }),
            n4sid: N4sidOptions::default(),
            modal: ModalOptions {
                zeta_min: -0.01,
                ..Default::default()
            },
        };
        let st = stabilisation(
            &data,
            10..=30,
            &opts,
            &StabilisationOptions::default(),
            Some(&truth),
        )
        .unwrap();
        assert_eq!(
            st.modes.len(),
            5,
            "{:?}",
            st.modes.iter().map(|m| m.frequency_hz).collect::<Vec<_>>()
        );
        for (q, m) in st.modes.iter().enumerate() {
            let df = (m.frequency_hz - truth.frequencies_hz[q]) / truth.frequencies_hz[q];
            println!(
                "undamped stable mode {}: df {df:.2e}, zeta {:.2e}, orders {:?}",
                q + 1,
                m.damping_ratio,
                m.stable_orders
            );
            assert!(
                df.abs() < 1e-6 && m.damping_ratio.abs() < 1e-6,
                "mode {q}: df {df}, zeta {}",
                m.damping_ratio
            );
        }
    }
}
