//! Typed errors of the aero models.

use schemas::component::ComponentError;

/// Everything that can go wrong when configuring or stepping an aero model.
#[derive(Debug, thiserror::Error)]
pub enum AeroError {
    /// The case's `[nodes.aero.config]` table is malformed or inconsistent.
    #[error("aero config: {0}")]
    Config(String),
    /// A polar file is malformed.
    #[error("polar file `{file}` line {line}: {message}")]
    Polar {
        file: String,
        line: usize,
        message: String,
    },
    /// A file the case references was not shipped with the configure request.
    #[error("file `{0}` is referenced by the aero config but was not shipped with the case")]
    MissingFile(String),
    /// The beam state is missing, mis-sized or non-finite.
    #[error("{0}")]
    BeamState(String),
    /// Numerical failure (singular system, non-finite result).
    #[error("aero model failed: {0}")]
    Numerical(String),
    /// A saved state could not be decoded.
    #[error("aero state: {0}")]
    State(String),
}

impl From<AeroError> for ComponentError {
    fn from(e: AeroError) -> Self {
        match e {
            AeroError::Numerical(_) => ComponentError::Failed(e.to_string()),
            _ => ComponentError::Invalid(e.to_string()),
        }
    }
}

/// Result alias of the aero library.
pub type Result<T> = std::result::Result<T, AeroError>;
