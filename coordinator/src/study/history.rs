//! Time histories of one run, read back from its recording: the probe node's vertical
//! displacement and twist (and the mirror node's displacement), and the aerodynamic lift.

use anyhow::{bail, Context, Result};
use nalgebra::{Quaternion, UnitQuaternion};
use recordings::Recording;
use schemas::v1;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Histories of a run.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct History {
    /// Time of each structural state, s (the structure's step k returns the state at t_{k+1}).
    pub t: Vec<f64>,
    /// Vertical (body z) displacement of the probe node from its undeformed position, m.
    pub dz: Vec<f64>,
    /// Rotation of the probe node about body y (the wing's span axis) from its undeformed
    /// orientation, deg, leading edge up positive ([`twist_deg`]).
    pub twist_deg: Vec<f64>,
    /// Vertical displacement of the mirror node (the other wing's tip) at the same times, m;
    /// empty without one.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub dz_mirror: Vec<f64>,
    /// Time of each aerodynamic load, s.
    pub t_aero: Vec<f64>,
    /// Total vertical aerodynamic force on the beam, N.
    pub lift: Vec<f64>,
    /// The static trim the run started from, when its case has `[trim]`.
    pub trim: Option<Trim>,
}

/// The static aeroelastic trim of a run: the last trim iteration's state of the probe node.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct Trim {
    pub iterations: usize,
    pub dz: f64,
    pub twist_deg: f64,
    pub lift: f64,
}

/// Total vertical (body z) force of a reply's loads, N.
fn vertical_force(r: &v1::StepReply) -> f64 {
    r.outputs
        .iter()
        .flat_map(|o| o.loads.iter())
        .flat_map(|l| l.force.chunks_exact(3).map(|f| f[2]))
        .sum()
}

/// Rotation from the undeformed orientation q0 to q about body +y, deg: the y component of the
/// rotation vector of q·q0⁻¹. With x aft and z up, a rotation about +y lifts the leading edge
/// (R_y(θ)·x̂ = (cos θ, 0, −sin θ): the trailing edge goes down), so this is the nose-up twist.
pub fn twist_deg(q: [f64; 4], q0: [f64; 4]) -> f64 {
    let unit =
        |[w, x, y, z]: [f64; 4]| UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z));
    (unit(q) * unit(q0).inverse()).scaled_axis().y.to_degrees()
}

/// A run's histories as kept beside its recording (`history.json`): the report keeps its
/// plots, trim and decay once the recording, gigabytes at the full settings, is removed.
#[derive(Serialize, Deserialize)]
struct Kept {
    probe_node: u32,
    #[serde(default)]
    mirror_node: Option<u32>,
    history: History,
}

/// The histories of `probe` (and `mirror`) of the run whose recording is `recording` (coupling
/// step `dt`), kept in `kept`: read from `kept` when it is of the same nodes and not older than
/// the recording, else read from the recording and written to `kept`. With the recording gone,
/// `kept` must be of the same probe; kept without the mirror, the histories come without it.
/// None without either.
pub fn kept_history(
    recording: &Path,
    kept: &Path,
    probe: u32,
    mirror: Option<u32>,
    dt: f64,
) -> Option<Result<History>> {
    let modified = |p: &Path| std::fs::metadata(p).and_then(|m| m.modified()).ok();
    let from_kept = || -> Result<Kept> {
        let text = std::fs::read_to_string(kept)
            .with_context(|| format!("cannot read {}", kept.display()))?;
        serde_json::from_str(&text)
            .with_context(|| format!("{}: not a run's histories", kept.display()))
    };
    let (rec_time, kept_time) = (modified(recording), modified(kept));
    match (rec_time, kept_time) {
        (None, None) => None,
        (None, Some(_)) => Some(from_kept().and_then(|k| {
            if k.probe_node == probe {
                let mut h = k.history;
                if k.mirror_node != mirror {
                    h.dz_mirror.clear();
                }
                Ok(h)
            } else {
                bail!(
                    "{} has the histories of node {}, the study asks for node {probe}, and the recording is gone",
                    kept.display(),
                    k.probe_node
                )
            }
        })),
        (Some(r), k) => {
            if k.is_some_and(|k| k >= r) {
                if let Ok(k) = from_kept().map_err(|e| tracing::warn!("{e:#}")) {
                    if k.probe_node == probe && k.mirror_node == mirror {
                        return Some(Ok(k.history));
                    }
                }
            }
            Some(history(recording, probe, mirror, dt).and_then(|h| {
                let k = Kept {
                    probe_node: probe,
                    mirror_node: mirror,
                    history: h,
                };
                std::fs::write(kept, serde_json::to_vec(&k)?)
                    .with_context(|| format!("cannot write {}", kept.display()))?;
                Ok(k.history)
            }))
        }
    }
}

/// Read the histories of `probe` (and the displacement of `mirror`) from the recording at
/// `path`, whose coupling step is `dt`.
pub fn history(path: &Path, probe: u32, mirror: Option<u32>, dt: f64) -> Result<History> {
    // The beam's messages and the UVLM's replies (for the lift) only.
    let rec = Recording::open_topics(path, |t| {
        t.starts_with("structure/") || t == "aero/step/reply" || t == "aero/trim/reply"
    })?;
    let p = path.display();
    let conf = rec
        .decode_all::<v1::ConfigureReply>("structure/configure/reply")
        .with_context(|| format!("{p}: structure/configure/reply"))?;
    let Some(beam0) = conf
        .first()
        .and_then(|(_, c)| c.outputs.as_ref())
        .and_then(|o| o.beam_state.as_ref())
    else {
        bail!("{p}: no structure configure reply with a beam state");
    };
    for (what, node) in [("probe", Some(probe)), ("mirror", mirror)] {
        if let Some(node) = node.filter(|n| *n >= beam0.node_count) {
            bail!(
                "{p}: {what} node {node} is not a node of the beam ({} nodes)",
                beam0.node_count
            );
        }
    }
    let i = probe as usize;
    let last = i.max(mirror.map_or(0, |m| m as usize));
    let x0 = if beam0.undeformed_position.len() >= 3 * (last + 1) {
        &beam0.undeformed_position
    } else {
        &beam0.position
    };
    let q0s = if beam0.undeformed_orientation.len() >= 4 * (i + 1) {
        &beam0.undeformed_orientation
    } else {
        &beam0.orientation
    };
    if x0.len() < 3 * (last + 1) || q0s.len() < 4 * (i + 1) {
        bail!(
            "{p}: the configure reply's beam state is shorter than its {} nodes",
            beam0.node_count
        );
    }
    let z0 = x0[3 * i + 2];
    let mirror_z0 = mirror.map(|m| (m as usize, x0[3 * m as usize + 2]));
    let q0 = [q0s[4 * i], q0s[4 * i + 1], q0s[4 * i + 2], q0s[4 * i + 3]];
    // Δz and twist of the probe in a structure reply, if it has the probe.
    let probe_state = |r: &v1::StepReply| -> Option<(f64, f64)> {
        let b = r.outputs.as_ref().and_then(|o| o.beam_state.as_ref())?;
        if b.position.len() < 3 * (i + 1) || b.orientation.len() < 4 * (i + 1) {
            return None;
        }
        let o = &b.orientation[4 * i..4 * i + 4];
        Some((
            b.position[3 * i + 2] - z0,
            twist_deg([o[0], o[1], o[2], o[3]], q0),
        ))
    };
    let mut h = History::default();
    for (log_time, r) in rec
        .decode_all::<v1::StepReply>("structure/step/reply")
        .with_context(|| format!("{p}: structure/step/reply"))?
    {
        let Some((dz, twist)) = probe_state(&r) else {
            continue;
        };
        let mirror_dz = match mirror_z0 {
            None => None,
            Some((m, z0)) => {
                let b = r.outputs.as_ref().and_then(|o| o.beam_state.as_ref());
                match b.and_then(|b| b.position.get(3 * m + 2)) {
                    Some(z) => Some(z - z0),
                    None => continue,
                }
            }
        };
        h.t.push(log_time as f64 * 1e-9 + dt);
        h.dz.push(dz);
        h.twist_deg.push(twist);
        h.dz_mirror.extend(mirror_dz);
    }
    for (log_time, r) in rec
        .decode_all::<v1::StepReply>("aero/step/reply")
        .unwrap_or_default()
    {
        h.t_aero.push(log_time as f64 * 1e-9);
        h.lift.push(vertical_force(&r));
    }
    let trims = rec
        .decode_all::<v1::StepReply>("structure/trim/reply")
        .unwrap_or_default();
    if let Some((dz, twist_deg)) = trims.last().and_then(|(_, r)| probe_state(r)) {
        let aero = rec
            .decode_all::<v1::StepReply>("aero/trim/reply")
            .unwrap_or_default();
        h.trim = Some(Trim {
            iterations: trims.len(),
            dz,
            twist_deg,
            lift: aero.last().map_or(0.0, |(_, r)| vertical_force(r)),
        });
    }
    if h.t.is_empty() {
        bail!("{p}: no structure step replies with a beam state");
    }
    Ok(h)
}

impl History {
    /// The symmetric and antisymmetric parts of the probe's and the mirror's vertical motion,
    /// ((dz + dz_mirror)/2, (dz − dz_mirror)/2); None without the mirror.
    pub fn symmetric_antisymmetric(&self) -> Option<(Vec<f64>, Vec<f64>)> {
        (!self.dz_mirror.is_empty() && self.dz_mirror.len() == self.dz.len()).then(|| {
            self.dz
                .iter()
                .zip(&self.dz_mirror)
                .map(|(a, b)| (0.5 * (a + b), 0.5 * (a - b)))
                .unzip()
        })
    }

    /// The last value at or before `t` of `v` sampled at `times`.
    pub fn at(times: &[f64], v: &[f64], t: f64) -> Option<f64> {
        times
            .iter()
            .zip(v)
            .take_while(|(ti, _)| **ti <= t + 1e-9)
            .last()
            .map(|(_, x)| *x)
    }

    /// Peak-to-peak amplitude of `v` over [t_a, t_b].
    pub fn peak_to_peak(times: &[f64], v: &[f64], t_a: f64, t_b: f64) -> f64 {
        let (lo, hi) = times
            .iter()
            .zip(v)
            .filter(|(t, _)| **t >= t_a && **t <= t_b)
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), (_, x)| {
                (lo.min(*x), hi.max(*x))
            });
        if lo.is_finite() {
            hi - lo
        } else {
            0.0
        }
    }

    /// Peaks and troughs of `v` after `t_from`, with hysteresis: a peak counts once the signal
    /// has fallen `delta` below it, a trough once it has risen `delta` above it, so ripples
    /// smaller than `delta` (the propellers' blade passage) do not count. Each is refined by a
    /// least-squares parabola through the contiguous samples within `delta`/2 of it (at least
    /// its two neighbours), which also averages such ripples out. The last, unconfirmed
    /// extremum is left out (the record may cut it off), and so is the level at `t_from` the
    /// signal first leaves. Returns (time, value, is_peak) in time order.
    pub fn extrema(times: &[f64], v: &[f64], t_from: f64, delta: f64) -> Vec<(f64, f64, bool)> {
        let n = times.len().min(v.len());
        let Some(start) = times[..n].iter().position(|t| *t >= t_from) else {
            return Vec::new();
        };
        let mut found = Vec::new();
        // The candidate peak and trough.
        let (mut hi, mut lo) = (start, start);
        let mut looking: Option<bool> = None; // Some(true): looking for a peak.
        for i in start..n {
            match looking {
                None => {
                    // The level the response leaves (the onset) is not an extremum: the first
                    // move of `delta` only sets which kind comes first.
                    if v[i] < v[start] - delta {
                        looking = Some(false);
                        lo = i;
                    } else if v[i] > v[start] + delta {
                        looking = Some(true);
                        hi = i;
                    }
                }
                Some(true) => {
                    if v[i] > v[hi] {
                        hi = i;
                    } else if v[i] < v[hi] - delta {
                        found.push((hi, true));
                        looking = Some(false);
                        lo = i;
                    }
                }
                Some(false) => {
                    if v[i] < v[lo] {
                        lo = i;
                    } else if v[i] > v[lo] + delta {
                        found.push((lo, false));
                        looking = Some(true);
                        hi = i;
                    }
                }
            }
        }
        found
            .into_iter()
            .filter(|(i, _)| *i > start && *i + 1 < n)
            .map(|(i, is_peak)| {
                let near = |j: usize| (v[j] - v[i]).abs() <= 0.5 * delta;
                let mut a = i - 1;
                while a > start && near(a - 1) {
                    a -= 1;
                }
                let mut b = i + 1;
                while b + 1 < n && near(b + 1) {
                    b += 1;
                }
                // v ≈ c0 + c1·x + c2·x², x = t_j − t_i: the normal equations.
                let mut m = nalgebra::Matrix3::<f64>::zeros();
                let mut r = nalgebra::Vector3::<f64>::zeros();
                for j in a..=b {
                    let x = times[j] - times[i];
                    let p = nalgebra::Vector3::new(1.0, x, x * x);
                    m += p * p.transpose();
                    r += p * v[j];
                }
                let span = times[b] - times[a];
                match m.lu().solve(&r) {
                    Some(c) if c[2] != 0.0 && (c[1] / (2.0 * c[2])).abs() <= span => {
                        let s = -c[1] / (2.0 * c[2]);
                        (times[i] + s, c[0] + c[1] * s + c[2] * s * s, is_peak)
                    }
                    _ => (times[i], v[i], is_peak),
                }
            })
            .collect()
    }
}

/// Frequency and damping ratio of a decaying oscillation from its successive extrema (from
/// [`History::extrema`]): the half-cycle amplitudes A_k = |x_{k+1} − x_k| (peak to trough, so
/// the level it settles to cancels) fall as e^{−σ·T/2} per half period T/2 for a damped sine, so
/// the least-squares slope of ln A_k against k is −δ with δ = σT/2 = πζ/√(1−ζ²), i.e.
/// ζ = δ/√(π² + δ²); the frequency is [`frequency`]. Needs three extrema (two
/// amplitudes); `None` otherwise. Negative ζ: a growing oscillation.
pub fn decay(extrema: &[(f64, f64, bool)]) -> Option<(f64, f64)> {
    if extrema.len() < 3 {
        return None;
    }
    let amp: Vec<f64> = extrema
        .windows(2)
        .map(|w| (w[1].1 - w[0].1).abs().ln())
        .collect();
    if amp.iter().any(|a| !a.is_finite()) {
        return None;
    }
    let n = amp.len() as f64;
    let k_mean = (n - 1.0) / 2.0;
    let a_mean = amp.iter().sum::<f64>() / n;
    let (num, den) = amp
        .iter()
        .enumerate()
        .fold((0.0, 0.0), |(num, den), (k, a)| {
            let dk = k as f64 - k_mean;
            (num + dk * (a - a_mean), den + dk * dk)
        });
    let delta = -num / den;
    let zeta = delta / (std::f64::consts::PI.powi(2) + delta * delta).sqrt();
    Some((frequency(extrema)?, zeta))
}

/// Frequency of an oscillation from its successive extrema: neighbours are half a period apart.
/// Needs two extrema.
pub fn frequency(extrema: &[(f64, f64, bool)]) -> Option<f64> {
    let (first, last) = (extrema.first()?, extrema.last()?);
    (extrema.len() >= 2 && last.0 > first.0)
        .then(|| (extrema.len() - 1) as f64 / (2.0 * (last.0 - first.0)))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A rotation of θ about +y (nose up for x aft, z up) reads as +θ; about x it reads as 0.
    #[test]
    fn twist_is_the_rotation_about_minus_y() {
        let th = 3f64.to_radians();
        let q = [(th / 2.0).cos(), 0.0, (th / 2.0).sin(), 0.0];
        assert!((twist_deg(q, [1.0, 0.0, 0.0, 0.0]) - 3.0).abs() < 1e-12);
        let qx = [(th / 2.0).cos(), (th / 2.0).sin(), 0.0, 0.0];
        assert!(twist_deg(qx, [1.0, 0.0, 0.0, 0.0]).abs() < 1e-12);
        // Relative to a non-trivial undeformed orientation.
        let q0 = [(0.3f64).cos(), 0.0, 0.0, (0.3f64).sin()];
        assert!(twist_deg(q0, q0).abs() < 1e-12);
    }

    /// Decay of c + e^{−σt}·sin(ωt): exact half-cycle ratio e^{−σπ/ω}, so ζ = σ/√(σ² + ω²)
    /// and f = ω/2π; found from the sampled extrema (dt = 2 ms) within 1e-3 in ζ and 0.2 % in
    /// f, for a decaying and a growing oscillation.
    #[test]
    fn decay_recovers_frequency_and_damping_of_a_damped_sine() {
        let w = 2.0 * std::f64::consts::PI * 0.85;
        for sigma in [0.5, -0.2] {
            let t: Vec<f64> = (0..2500).map(|k| k as f64 * 0.002).collect();
            let v: Vec<f64> = t
                .iter()
                .map(|t| 1.3 + (-sigma * t).exp() * (w * t).sin())
                .collect();
            let ex = History::extrema(&t, &v, 0.0, 0.05);
            assert!(ex.len() >= 4, "{ex:?}");
            let (f, zeta) = decay(&ex).unwrap();
            let exact = sigma / (sigma * sigma + w * w).sqrt();
            assert!(
                (zeta - exact).abs() < 1e-3,
                "σ = {sigma}: ζ {zeta} vs {exact}"
            );
            assert!((f / 0.85 - 1.0).abs() < 2e-3, "σ = {sigma}: f {f}");
        }
        assert!(decay(&[(0.0, 1.0, true), (0.5, -1.0, false)]).is_none());
    }

    /// Two tips moving in a nearly degenerate pair of modes, symmetric (f = 1.25 Hz, ζ = +0.03)
    /// and antisymmetric (1.20 Hz, ζ = −0.01), equally excited: z_R = s + a, z_L = s − a. The
    /// parts (z_R ± z_L)/2 are each one damped sine, so their decrements recover each mode's ζ
    /// within 1e-3 and f within 0.2 % (as the single sine above); the right tip alone, their
    /// sum, beats, and its decrement is neither mode's damping (off by more than 0.005 from both).
    #[test]
    fn symmetric_and_antisymmetric_parts_separate_a_nearly_degenerate_pair() {
        let mode = |f: f64, zeta: f64| {
            let w = 2.0 * std::f64::consts::PI * f;
            let sigma = zeta * w / (1.0 - zeta * zeta).sqrt();
            move |t: f64| 0.01 * (-sigma * t).exp() * (w * t).sin()
        };
        let (sym, anti) = (mode(1.25, 0.03), mode(1.20, -0.01));
        let t: Vec<f64> = (0..2250).map(|k| k as f64 * 0.002).collect();
        let h = History {
            dz: t.iter().map(|t| 0.05 + sym(*t) + anti(*t)).collect(),
            dz_mirror: t.iter().map(|t| 0.05 + sym(*t) - anti(*t)).collect(),
            t: t.clone(),
            ..History::default()
        };
        let (zs, za) = h.symmetric_antisymmetric().unwrap();
        let zeta_of = |v: &[f64]| {
            let ex = History::extrema(&t, v, 0.0, 0.0005);
            decay(&ex).unwrap()
        };
        for (v, f, zeta) in [(&zs, 1.25, 0.03), (&za, 1.20, -0.01)] {
            let (fi, zi) = zeta_of(v);
            assert!((zi - zeta).abs() < 1e-3, "ζ {zi} vs {zeta}");
            assert!((fi / f - 1.0).abs() < 2e-3, "f {fi} vs {f}");
        }
        let (_, z_right) = zeta_of(&h.dz);
        assert!(
            (z_right - 0.03).abs() > 0.005 && (z_right + 0.01).abs() > 0.005,
            "the right tip's decrement {z_right} is one mode's"
        );
        let without = History {
            dz_mirror: vec![],
            ..h
        };
        assert!(without.symmetric_antisymmetric().is_none());
    }

    /// Extrema of a damped sine: e^{−σs}·sin(ω s) with s = t − τ has its extrema where
    /// tan(ω s) = ω/σ, i.e. at ω s = atan(ω/σ) + kπ; a lag τ of the whole signal moves every
    /// extremum by exactly τ. With a 100 Hz ripple of 0.5 % of the first peak added (blade
    /// passage) and a hysteresis of 5 % of it, no extra extrema may appear, each is found within
    /// 2 ms of the exact time, and the lag of 30 ms within 1 ms.
    #[test]
    fn extrema_recover_the_lag_of_a_shifted_damped_sine() {
        let (w, sigma, dt) = (2.0 * std::f64::consts::PI * 0.85, 0.5, 0.002);
        let sig = |t: f64, tau: f64| {
            let s = t - tau;
            (-sigma * s).exp() * (w * s).sin()
                + 0.005 * (2.0 * std::f64::consts::PI * 100.0 * t).sin()
        };
        let t: Vec<f64> = (0..1250).map(|k| k as f64 * dt).collect();
        let a: Vec<f64> = t.iter().map(|t| sig(*t, 0.0)).collect();
        let b: Vec<f64> = t.iter().map(|t| sig(*t, 0.03)).collect();
        let ea = History::extrema(&t, &a, 0.0, 0.05);
        let eb = History::extrema(&t, &b, 0.0, 0.05);
        // Exact extrema of the damped sine: w·s = atan(w/σ) + kπ.
        let phi = (w / sigma).atan();
        let exact: Vec<f64> = (0..4)
            .map(|k| (phi + k as f64 * std::f64::consts::PI) / w)
            .collect();
        assert_eq!(ea.len(), 4, "{ea:?}");
        assert_eq!(eb.len(), 4, "{eb:?}");
        for (k, ((ta, _, pa), (tb, _, pb))) in ea.iter().zip(&eb).enumerate() {
            assert_eq!(pa, pb);
            assert_eq!(*pa, k % 2 == 0, "first extremum a peak");
            assert!(
                (ta - exact[k]).abs() < 2e-3,
                "extremum {k}: {ta} vs {}",
                exact[k]
            );
            assert!((tb - ta - 0.03).abs() < 1e-3, "lag {k}: {}", tb - ta);
        }
    }
}
