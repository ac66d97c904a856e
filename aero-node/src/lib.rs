//! Lifting-surface aerodynamics of Slipstream's aero node.
//!
//! Two models share one configuration ([`config::AeroConfig`]) and one geometry
//! layer ([`beam`], [`surface`]):
//! - [`strip`]: quasi-steady strip theory on the beam (model `"strip"`);
//! - [`uvlm`]: unsteady vortex-lattice method with a time-stepping wake (model `"uvlm"`).
//!
//! [`component::Factory`] serves both on the bus.

pub mod beam;
pub mod component;
pub mod config;
pub mod driver;
pub mod error;
pub mod nodal;
pub mod polar;
pub mod strip;
pub mod surface;
pub mod uvlm;

pub use error::{AeroError, Result};
