//! The geometrically nonlinear strain-based beam of Su & Cesnik (paper §2.1;
//! ref: shared/reference/strain-beam.md): constant strains ε = [ε_x, κ_x, κ_y, κ_z] per element
//! are the unknowns, nodal positions and frames follow by the exact exponential of each element
//! ([`exponential`], [`kinematics`]), and the equations of motion
//! M_FF(ε)·ε̈ + C_FF·ε̇ + K_FF·ε = R_F are solved statically ([`system`]), modally ([`modal`])
//! and in time ([`dynamics`]). [`component`] serves the model on the bus as
//! `model = "strain-based"`.

pub mod component;
pub mod dense;
pub mod driver;
pub mod dynamics;
pub mod exponential;
pub mod inertia;
pub mod kinematics;
pub mod loads;
pub mod modal;
pub mod model;
pub mod system;

pub use dynamics::{DynamicState, StepReport};
pub use loads::{DistributedLoad, LoadFrame, LoadKind, Loads, NodalLoad};
pub use modal::Mode;
pub use model::{NodeMass, SectionMass, StrainBeam, StrainElement};
pub use system::{DriverLoad, NodeMotion, StaticSolution, StrainSettings, StrainSystem};

/// Why the strain-based model refused or failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StrainError {
    /// The beam definition cannot be used.
    #[error("strain-based beam: {0}")]
    Model(String),
    /// Bad `[strain]` settings.
    #[error("strain-based settings: {0}")]
    Settings(String),
    /// A load refers to something that does not exist or is not finite.
    #[error("strain-based loads: {0}")]
    Load(String),
    /// A matrix that must be invertible is not.
    #[error("strain-based solver: {0}")]
    Singular(String),
    /// Newton's method did not converge at some load level.
    #[error(
        "static solution did not converge at load factor {load_factor:.4} after {iterations} \
         Newton iterations (relative residual {residual:.3e}) even with the load step halved 8 \
         times; raise `strain.load_steps` or `strain.max_iterations`, or check the loads"
    )]
    StaticNotConverged {
        load_factor: f64,
        iterations: usize,
        residual: f64,
    },
    /// A dynamic step did not converge.
    #[error(
        "dynamic step to t = {time} s did not converge in {iterations} Newton iterations \
         (last relative increment {increment:.3e}); reduce dt or raise \
         `strain.dynamic_max_iterations`"
    )]
    DynamicNotConverged {
        time: f64,
        iterations: usize,
        increment: f64,
    },
}

#[cfg(test)]
mod verification;
