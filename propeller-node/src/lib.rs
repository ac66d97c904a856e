//! Propeller models of Slipstream's propeller-node.
//!
//! - `thrust-only` ([`thrust_only`]): a follower thrust (and torque) from tabulated C_T(J), C_P(J).
//! - `ll-vvp`: lifting-line blades with a viscous vortex-particle wake and the inertial and
//!   gyroscopic loads of the rotor (paper §2.3–2.5, §2.7).
//!
//! [`component::Factory`] serves both on the bus.

pub mod component;
pub mod config;
pub mod error;
pub mod files;
pub mod hub_loads;
pub mod kinematics;
pub mod table;
pub mod thrust_only;
pub mod blade;
pub mod inertia;
pub mod isolated;
pub mod ll_vvp;
pub mod lattice;
pub mod rotor;
pub mod vpm;
