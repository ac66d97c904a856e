//! Decimation before identification: a zero-phase low-pass filter, then every `factor`-th sample.
//!
//! A coupled X-HALE run is sampled at 500–590 Hz while its aeroelastic modes lie below 10 Hz; the
//! recorded displacements also carry the rotors' blade-passage harmonics (1P at 100–117 Hz). Fed to
//! N4SID as they are, the modes of interest crowd against z = 1 and a rotor harmonic can come out
//! as a (slightly unstable) pole that ruins the model's simulated fit. Filtering inputs and
//! outputs with the same linear filter leaves the input–output dynamics below the cut-off as they
//! are (the filter commutes with the system), and the decimated record holds only the band the
//! identification is after.
//!
//! The filter is a 4th-order Butterworth low-pass (two biquad sections from the bilinear transform
//! with the cut-off pre-warped) run forward and backward, so its phase cancels and its gain is
//! squared: |H|² = 1/(1 + (f/f_c)⁸). Its cut-off is 0.8 of the decimated record's Nyquist
//! frequency. The record is extended at both ends by its point reflection about the end values
//! (what `scipy.signal.filtfilt` calls odd padding), so a record starting at rest or on a constant
//! does not see a start-up transient.

use super::{IdData, SysidError};

/// Cut-off of the anti-aliasing filter as a fraction of the decimated Nyquist frequency.
pub const CUTOFF_FRACTION: f64 = 0.8;

/// One second-order section, direct form II transposed.
#[derive(Clone, Copy)]
struct Biquad {
    b: [f64; 3],
    a: [f64; 2],
}

impl Biquad {
    /// Low-pass section with quality factor `q` at the cut-off `w0` (rad per sample).
    fn low_pass(w0: f64, q: f64) -> Self {
        let (s, c) = w0.sin_cos();
        let alpha = s / (2.0 * q);
        let a0 = 1.0 + alpha;
        let b0 = 0.5 * (1.0 - c) / a0;
        Biquad {
            b: [b0, 2.0 * b0, b0],
            a: [-2.0 * c / a0, (1.0 - alpha) / a0],
        }
    }

    /// Filter `x` in place, from the state of a constant input equal to `x[0]` (the section's
    /// DC gain is 1).
    fn run(&self, x: &mut [f64]) {
        let Some(&x0) = x.first() else {
            return;
        };
        // Steady state of the transposed form for a constant input x0 (output x0).
        let mut z2 = self.b[2] * x0 - self.a[1] * x0;
        let mut z1 = self.b[1] * x0 - self.a[0] * x0 + z2;
        for v in x.iter_mut() {
            let u = *v;
            let y = self.b[0] * u + z1;
            z1 = self.b[1] * u - self.a[0] * y + z2;
            z2 = self.b[2] * u - self.a[1] * y;
            *v = y;
        }
    }
}

/// The two sections of a 4th-order Butterworth low-pass at `cutoff` cycles per sample.
fn butterworth4(cutoff: f64) -> [Biquad; 2] {
    // Pre-warped so that the digital filter's −3 dB point falls on the cut-off.
    let w0 = 2.0 * (std::f64::consts::PI * cutoff).tan().atan();
    // Butterworth pole pairs of order 4: Q = 1 / (2 cos θ), θ = π/8 and 3π/8.
    let q = |theta: f64| 1.0 / (2.0 * theta.cos());
    [
        Biquad::low_pass(w0, q(std::f64::consts::PI / 8.0)),
        Biquad::low_pass(w0, q(3.0 * std::f64::consts::PI / 8.0)),
    ]
}

/// Samples left out at each end of a filtered record: the padding continues the record's end
/// value, not its oscillation, so a component above the cut-off that is large at the end
/// sample (a rotor harmonic) shifts the filtered end; the shift dies out over 1.5 periods of
/// the cut-off.
pub fn edge_samples(cutoff: f64) -> usize {
    (1.5 / cutoff).ceil() as usize
}

/// Zero-phase low-pass of one signal at `cutoff` cycles per sample (< 0.5).
pub fn filtfilt(signal: &[f64], cutoff: f64) -> Vec<f64> {
    let n = signal.len();
    if n < 2 {
        return signal.to_vec();
    }
    let sections = butterworth4(cutoff);
    // Long enough for the start-up transient to die out: ten periods of the cut-off (the
    // slower section's envelope decays by e^-24 over them).
    let pad = ((10.0 / cutoff).ceil() as usize).min(n - 1);
    let (first, last) = (signal[0], signal[n - 1]);
    let mut x = Vec::with_capacity(n + 2 * pad);
    x.extend((1..=pad).rev().map(|i| 2.0 * first - signal[i]));
    x.extend_from_slice(signal);
    x.extend((1..=pad).map(|i| 2.0 * last - signal[n - 1 - i]));
    for s in &sections {
        s.run(&mut x);
    }
    x.reverse();
    for s in &sections {
        s.run(&mut x);
    }
    x.reverse();
    x[pad..pad + n].to_vec()
}

impl IdData {
    /// Every `factor`-th sample of the record, the outputs after a zero-phase low-pass at
    /// [`CUTOFF_FRACTION`] of the new Nyquist frequency (unit gain and no phase well below it:
    /// 1 − 2·10⁻⁶ at a fifth of the cut-off), the inputs averaged over each coarse step, less
    /// [`edge_samples`] at each end (0.04 s of a 500 Hz record decimated by 10); `factor` 1 is
    /// the record. Filtering the inputs too would smooth a step load into one the coarse
    /// zero-order-hold model cannot follow (ζ 20 % off in the shear-frame test).
    pub fn decimate(&self, factor: usize) -> Result<IdData, SysidError> {
        if factor == 0 {
            return Err(SysidError::BadOption {
                name: "decimate",
                message: "the factor must be at least 1".into(),
            });
        }
        if factor == 1 {
            return Ok(self.clone());
        }
        let cutoff = CUTOFF_FRACTION * 0.5 / factor as f64;
        let edge = edge_samples(cutoff);
        let kept = self.len().saturating_sub(2 * edge).div_ceil(factor);
        if kept < 2 {
            return Err(SysidError::BadOption {
                name: "decimate",
                message: format!(
                    "a factor of {factor} leaves {kept} of the {} samples (after {edge} at each end)",
                    self.len()
                ),
            });
        }
        let outputs: Vec<Vec<f64>> = {
            let filtered: Vec<Vec<f64>> = (0..self.n_outputs())
                .map(|j| {
                    let s: Vec<f64> = self.outputs.iter().map(|r| r[j]).collect();
                    filtfilt(&s, cutoff)
                })
                .collect();
            (0..kept)
                .map(|k| filtered.iter().map(|c| c[edge + k * factor]).collect())
                .collect()
        };
        // Inputs: the mean over the samples a coarse step holds (a zero-order hold on the fine
        // grid is one on the coarse grid where the load is constant over the coarse step).
        let inputs: Vec<Vec<f64>> = (0..kept)
            .map(|k| {
                let from = edge + k * factor;
                let rows = &self.inputs[from..(from + factor).min(self.len())];
                (0..self.n_inputs())
                    .map(|j| rows.iter().map(|r| r[j]).sum::<f64>() / rows.len() as f64)
                    .collect()
            })
            .collect();
        IdData::new(
            self.time(edge),
            self.dt * factor as f64,
            self.input_names.clone(),
            inputs,
            self.output_names.clone(),
            outputs,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    /// Amplitude and phase of the component of `x` at `f` cycles per sample (least squares on
    /// cos and sin over whole periods).
    fn component(x: &[f64], f: f64) -> (f64, f64) {
        let (mut c, mut s) = (0.0, 0.0);
        for (k, v) in x.iter().enumerate() {
            let w = 2.0 * PI * f * k as f64;
            c += v * w.cos();
            s += v * w.sin();
        }
        let n = x.len() as f64;
        ((2.0 * c / n).hypot(2.0 * s / n), (-s).atan2(c))
    }

    /// The filter's gain forward and backward is that of a Butterworth filter squared,
    /// 1/(1 + (f/f_c)⁸), with no phase: a sine at 0.5 f_c keeps its amplitude to 1/(1 + 2⁻⁸)
    /// and its phase, at f_c it halves (−6 dB), at 2.5 f_c it drops to 1/(1 + 2.5⁸) = 6.5e-4
    /// (analytic Butterworth response; tolerance 2e-3 of the amplitude, 1e-3 rad: the
    /// bilinear transform's frequency warping is pre-compensated at f_c only).
    #[test]
    fn zero_phase_butterworth_response() {
        let fc = 0.04;
        let n = 5000;
        for (ratio, phase) in [(0.5, 0.3), (1.0, -0.7), (2.5, 1.1)] {
            let f = ratio * fc;
            // Whole periods, so the component estimate is exact.
            let f = (f * n as f64).round() / n as f64;
            let x: Vec<f64> = (0..n)
                .map(|k| (2.0 * PI * f * k as f64 + phase).cos())
                .collect();
            let y = filtfilt(&x, fc);
            // Away from the ends (the reflection is exact for the sine's odd symmetry only at
            // its zero crossings).
            let (a, ph) = component(&y[500..4500], f);
            let r = f / fc;
            let expect = 1.0 / (1.0 + r.powi(8));
            println!(
                "f/fc = {r:.3}: gain {a:.6} (analytic {expect:.6}), phase {ph:+.5} (sine {:+.5})",
                {
                    let (_, p0) = component(&x[500..4500], f);
                    p0
                }
            );
            assert!((a - expect).abs() < 2e-3, "f/fc {r}: gain {a} vs {expect}");
            let (_, p0) = component(&x[500..4500], f);
            if expect > 0.1 {
                assert!((ph - p0).abs() < 1e-3, "f/fc {r}: phase {ph} vs {p0}");
            }
        }
    }

    /// A constant and a ramp pass through unchanged, ends included (the filter's DC gain is 1,
    /// the odd padding continues a straight line exactly): to 1e-9.
    #[test]
    fn straight_lines_pass_unchanged() {
        let x: Vec<f64> = (0..300).map(|k| 2.0 + 0.01 * k as f64).collect();
        let y = filtfilt(&x, 0.05);
        let worst = x
            .iter()
            .zip(&y)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(worst < 1e-9, "largest change {worst}");
    }
}
