//! Typed errors of the propeller library.

use schemas::component::ComponentError;

/// Why the propeller model refused a configuration or an input, or failed.
#[derive(Debug, thiserror::Error)]
pub enum PropellerError {
    /// The case's `[nodes.propeller.config]` table is wrong.
    #[error("propeller config: {0}")]
    Config(String),
    /// A data file named in the case is missing or malformed.
    #[error("file `{path}`: {msg}")]
    File { path: String, msg: String },
    /// An input received over the bus is malformed (sizes, non-finite values, ...).
    #[error("input: {0}")]
    Input(String),
    /// The model failed (a particle field that blew up, a non-finite result, ...).
    #[error("propeller `{propeller}` at step {step}: {msg}")]
    Failed {
        propeller: String,
        step: u64,
        msg: String,
    },
}

impl From<PropellerError> for ComponentError {
    fn from(e: PropellerError) -> Self {
        match e {
            PropellerError::Failed { .. } => ComponentError::Failed(e.to_string()),
            _ => ComponentError::Invalid(e.to_string()),
        }
    }
}

/// Shorthand for a configuration error.
pub(crate) fn config_err(msg: impl Into<String>) -> PropellerError {
    PropellerError::Config(msg.into())
}
