//! Typed errors of the identification pipeline.

use thiserror::Error;

/// Everything that can go wrong between loading the data and reporting the modes.
///
/// Every variant names what is wrong and where (channel, sample, row, column), so the CLI can show it as is.
#[derive(Debug, Error)]
pub enum SysidError {
    /// A value is NaN or infinite.
    #[error("{what} `{channel}` is not finite ({value}) at sample {sample}")]
    NonFinite {
        /// "input", "output", "time" or "reference".
        what: &'static str,
        /// Channel name.
        channel: String,
        /// Sample (row) index, 0-based.
        sample: usize,
        /// The offending value.
        value: f64,
    },
    /// The data have no input channel: N4SID here is an input–output method.
    #[error("no input channel: the identification needs at least one input (applied loads)")]
    MissingInputs,
    /// The data have no output channel.
    #[error("no output channel: the identification needs at least one output")]
    MissingOutputs,
    /// An input does not vary, so it cannot excite anything (and cannot be scaled).
    #[error("input `{channel}` is constant ({value}) over the whole window: it excites nothing")]
    ConstantInput {
        /// Channel name.
        channel: String,
        /// Its constant value.
        value: f64,
    },
    /// A sample has a different number of values than there are channels.
    #[error("{what} sample {sample} has {found} values, expected {expected} (one per channel)")]
    ChannelCount {
        /// "input" or "output".
        what: &'static str,
        /// Sample index.
        sample: usize,
        /// Expected number of values.
        expected: usize,
        /// Found number of values.
        found: usize,
    },
    /// Inputs and outputs have different lengths.
    #[error(
        "{inputs} input samples but {outputs} output samples: both must cover the same time steps"
    )]
    LengthMismatch {
        /// Number of input samples.
        inputs: usize,
        /// Number of output samples.
        outputs: usize,
    },
    /// Too few samples for the block Hankel matrices of the requested horizon.
    #[error(
        "{available} snapshots are too few: horizon {horizon} with {inputs} inputs and {outputs} outputs needs at \
         least {needed} (2·i − 1 + 2·i·(m + l)); lower the horizon or give a longer record"
    )]
    TooFewSnapshots {
        /// Samples available.
        available: usize,
        /// Samples needed.
        needed: usize,
        /// Block rows i.
        horizon: usize,
        /// Inputs m.
        inputs: usize,
        /// Outputs l.
        outputs: usize,
    },
    /// Model order outside what the horizon supports.
    #[error(
        "model order {order} is not possible with horizon {horizon} and {outputs} outputs: it must be between 1 and \
         l·(i − 1) = {max}; raise the horizon"
    )]
    BadOrder {
        /// Requested order.
        order: usize,
        /// Largest order allowed.
        max: usize,
        /// Block rows i.
        horizon: usize,
        /// Outputs l.
        outputs: usize,
    },
    /// A horizon smaller than 2 block rows.
    #[error("horizon {0} is too small: it must be at least 2 block rows")]
    BadHorizon(usize),
    /// The sample time is not positive and finite.
    #[error("sample time {0} s must be positive and finite")]
    BadSampleTime(f64),
    /// The time column is not uniformly sampled.
    #[error(
        "time is not uniformly sampled: step {step} at row {row} differs from the first step {dt} (relative \
         tolerance {tolerance:e})"
    )]
    NonUniformTime {
        /// Row (sample) index where the step differs.
        row: usize,
        /// The step found there.
        step: f64,
        /// The first step.
        dt: f64,
        /// Tolerance applied.
        tolerance: f64,
    },
    /// The time window selects fewer than two samples.
    #[error("the time window [{start}, {end}] s selects {count} samples of a record covering [{t0}, {t1}] s")]
    EmptyWindow {
        /// Window start.
        start: f64,
        /// Window end.
        end: f64,
        /// Samples selected.
        count: usize,
        /// Record start.
        t0: f64,
        /// Record end.
        t1: f64,
    },
    /// A bad POD setting.
    #[error("POD: {0}")]
    Pod(String),
    /// A reference mode shape with a different number of values than the data's outputs.
    #[error(
        "reference mode {mode} has {found} values but the identified shapes have {expected} (one per output \
         channel, e.g. nodes × 3 displacements): the reference is for a different model or node count"
    )]
    ReferenceShape {
        /// Reference mode index.
        mode: usize,
        /// Number of outputs.
        expected: usize,
        /// Number of values in the reference mode.
        found: usize,
    },
    /// A reference modal file for a different number of beam nodes.
    #[error(
        "the reference modes are for {found} nodes but the data have {expected} nodes: the reference is for a \
         different model"
    )]
    ReferenceNodes {
        /// Nodes of the data.
        expected: usize,
        /// Nodes of the reference.
        found: usize,
    },
    /// A reference modal file that is not the expected JSON.
    #[error("reference modal JSON: {0}")]
    ReferenceJson(String),
    /// Reference frequencies and shapes disagree in number.
    #[error("reference: {frequencies} frequencies but {shapes} shapes")]
    ReferenceCount {
        /// Number of frequencies.
        frequencies: usize,
        /// Number of shapes.
        shapes: usize,
    },
    /// A malformed option.
    #[error("option `{name}`: {message}")]
    BadOption {
        /// Option name.
        name: &'static str,
        /// What is wrong.
        message: String,
    },
    /// CSV problems: header, ragged rows, unparsable numbers.
    #[error("CSV line {line}: {message}")]
    Csv {
        /// 1-based line number (0 for the whole file).
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// A file could not be read.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// A channel name asked for that the data do not have.
    #[error("unknown {what} column `{name}`; the columns are: {available}")]
    UnknownColumn {
        /// "input" or "output".
        what: &'static str,
        /// The unknown name.
        name: String,
        /// Comma-separated list of the names available.
        available: String,
    },
    /// A linear-algebra kernel failed to converge (SVD or eigen-decomposition).
    #[error("linear algebra: {0} did not converge")]
    Numerical(&'static str),
}
