//! Structural models of Slipstream's structure node: the beam definition shared by every model
//! ([`config`]), the linear finite-element beam and its modal time integration ([`linear`]), the
//! bus data shared by the models ([`wire`]), case-file reading for the drivers ([`case`]) and the
//! bus component ([`component`]).

pub mod case;
pub mod component;
pub mod config;
pub mod linear;
pub mod strain;
pub mod wire;
