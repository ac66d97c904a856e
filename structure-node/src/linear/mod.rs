//! The linear finite-element beam (3-D Euler–Bernoulli two-node elements, clamped root) and the
//! `linear-modal` model that integrates it in modal coordinates.

pub mod assembly;
pub mod element;
pub mod modal_model;
pub mod modes;

pub use assembly::{LinearBeam, LinearError};
pub use modal_model::LinearModal;
pub use modes::{Mode, ModeType};

#[cfg(test)]
mod tests;

#[cfg(test)]
mod modal_tests;
