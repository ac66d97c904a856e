//! Propeller blades: geometry, aerofoil polars and the lifting-line section loads (paper §2.3).

pub mod geometry;
pub mod polar;
pub mod section;
