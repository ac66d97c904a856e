//! Offline identification of frequencies, damping ratios and mode shapes from a recording or from CSV data:
//! POD of the nodal displacements, N4SID from the applied loads to the POD coefficients, and modal extraction
//! from the identified state matrix (paper §3, eqs. 22–29; algorithm notes and anchors in
//! `shared/reference/sysid.md`).
//!
//! Entry points: [`identify`] (one model order, the paper's column-norm mode selection) and
//! [`stabilisation`] (a range of orders, modes stable in frequency, damping and shape). Data come in an
//! [`IdData`], built by the MCAP reader, by [`csv::load_csv`] or by hand.

pub mod csv;
mod data;
pub mod decimate;
pub mod discretise;
mod error;
mod identify;
pub mod lstsq;
pub mod modal;
pub mod n4sid;
pub mod noise;
pub mod pod;
mod stabilisation;
pub mod verification;

pub use data::{IdData, TIME_STEP_TOLERANCE};
pub use error::SysidError;
pub use identify::{identify, Identification, IdentifyOptions, Mode, OutputFit, ReferenceModes};
pub use modal::ModalOptions;
pub use n4sid::{N4sidOptions, StateSpace, Weighting};
pub use pod::{Pod, PodOptions, PodRank, PodReference};
pub use stabilisation::{
    stabilisation, OrderPoles, StabilisationDiagram, StabilisationOptions, StabilityPole,
};
