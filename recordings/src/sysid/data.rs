//! Sampled input–output data: the common currency of the MCAP and CSV loaders and the identification.

use serde::Serialize;

use super::SysidError;

/// Uniformly sampled input–output record, sample-major.
///
/// `inputs[k][j]` is input channel j at time t0 + k·dt (e.g. an applied perturbation load), `outputs[k][j]`
/// output channel j at the same time (e.g. a nodal displacement component; for POD the outputs are the
/// snapshot's degrees of freedom). Build it with [`IdData::new`] or [`IdData::from_times`], which check it.
#[derive(Clone, Debug, Serialize)]
pub struct IdData {
    /// Time of the first sample, s.
    pub t0: f64,
    /// Sample time Δt, s.
    pub dt: f64,
    /// Input channel names.
    pub input_names: Vec<String>,
    /// Output channel names.
    pub output_names: Vec<String>,
    /// Input samples, `inputs[k]` has one value per input channel.
    pub inputs: Vec<Vec<f64>>,
    /// Output samples, `outputs[k]` has one value per output channel.
    pub outputs: Vec<Vec<f64>>,
}

/// Relative tolerance on the uniformity of the time column.
pub const TIME_STEP_TOLERANCE: f64 = 1e-6;

impl IdData {
    /// A checked record: channel counts per sample, equal lengths, finite values, positive Δt.
    pub fn new(
        t0: f64,
        dt: f64,
        input_names: Vec<String>,
        inputs: Vec<Vec<f64>>,
        output_names: Vec<String>,
        outputs: Vec<Vec<f64>>,
    ) -> Result<Self, SysidError> {
        let data = Self {
            t0,
            dt,
            input_names,
            output_names,
            inputs,
            outputs,
        };
        data.validate()?;
        Ok(data)
    }

    /// A checked record from a time column: Δt is the first step and every step must agree with it to
    /// [`TIME_STEP_TOLERANCE`] (relative).
    pub fn from_times(
        times: &[f64],
        input_names: Vec<String>,
        inputs: Vec<Vec<f64>>,
        output_names: Vec<String>,
        outputs: Vec<Vec<f64>>,
    ) -> Result<Self, SysidError> {
        for (k, &t) in times.iter().enumerate() {
            if !t.is_finite() {
                return Err(SysidError::NonFinite {
                    what: "time",
                    channel: "t".into(),
                    sample: k,
                    value: t,
                });
            }
        }
        if times.len() < 2 {
            return Err(SysidError::EmptyWindow {
                start: times.first().copied().unwrap_or(0.0),
                end: times.last().copied().unwrap_or(0.0),
                count: times.len(),
                t0: times.first().copied().unwrap_or(0.0),
                t1: times.last().copied().unwrap_or(0.0),
            });
        }
        let dt = times[1] - times[0];
        if dt.is_nan() || dt <= 0.0 {
            return Err(SysidError::BadSampleTime(dt));
        }
        for (k, w) in times.windows(2).enumerate() {
            let step = w[1] - w[0];
            // Compare the position with the uniform grid too, so slow drift is caught as well.
            let grid = times[0] + (k + 1) as f64 * dt;
            if (step - dt).abs() > TIME_STEP_TOLERANCE * dt
                || (w[1] - grid).abs() > 1e3 * TIME_STEP_TOLERANCE * dt
            {
                return Err(SysidError::NonUniformTime {
                    row: k + 1,
                    step,
                    dt,
                    tolerance: TIME_STEP_TOLERANCE,
                });
            }
        }
        Self::new(times[0], dt, input_names, inputs, output_names, outputs)
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.outputs.len()
    }

    /// True when there is no sample.
    pub fn is_empty(&self) -> bool {
        self.outputs.is_empty()
    }

    /// Number of input channels m.
    pub fn n_inputs(&self) -> usize {
        self.input_names.len()
    }

    /// Number of output channels.
    pub fn n_outputs(&self) -> usize {
        self.output_names.len()
    }

    /// Time of sample k.
    pub fn time(&self, k: usize) -> f64 {
        self.t0 + k as f64 * self.dt
    }

    /// The samples with start ≤ t ≤ end (either bound optional), as a new record.
    pub fn window(&self, start: Option<f64>, end: Option<f64>) -> Result<Self, SysidError> {
        let eps = 1e-9 * self.dt;
        let lo = start.unwrap_or(f64::NEG_INFINITY);
        let hi = end.unwrap_or(f64::INFINITY);
        let keep: Vec<usize> = (0..self.len())
            .filter(|&k| self.time(k) >= lo - eps && self.time(k) <= hi + eps)
            .collect();
        if keep.len() < 2 {
            return Err(SysidError::EmptyWindow {
                start: lo,
                end: hi,
                count: keep.len(),
                t0: self.t0,
                t1: self.time(self.len().saturating_sub(1)),
            });
        }
        let (a, b) = (keep[0], keep[keep.len() - 1] + 1);
        Ok(Self {
            t0: self.time(a),
            dt: self.dt,
            input_names: self.input_names.clone(),
            output_names: self.output_names.clone(),
            inputs: self.inputs[a..b].to_vec(),
            outputs: self.outputs[a..b].to_vec(),
        })
    }

    /// Check shapes, finiteness and Δt; a clear error names the channel and sample.
    pub fn validate(&self) -> Result<(), SysidError> {
        if !(self.dt > 0.0 && self.dt.is_finite()) {
            return Err(SysidError::BadSampleTime(self.dt));
        }
        if self.inputs.len() != self.outputs.len() {
            return Err(SysidError::LengthMismatch {
                inputs: self.inputs.len(),
                outputs: self.outputs.len(),
            });
        }
        check_block("input", &self.input_names, &self.inputs)?;
        check_block("output", &self.output_names, &self.outputs)
    }
}

fn check_block(what: &'static str, names: &[String], rows: &[Vec<f64>]) -> Result<(), SysidError> {
    for (k, row) in rows.iter().enumerate() {
        if row.len() != names.len() {
            return Err(SysidError::ChannelCount {
                what,
                sample: k,
                expected: names.len(),
                found: row.len(),
            });
        }
        for (j, &v) in row.iter().enumerate() {
            if !v.is_finite() {
                return Err(SysidError::NonFinite {
                    what,
                    channel: names[j].clone(),
                    sample: k,
                    value: v,
                });
            }
        }
    }
    Ok(())
}
