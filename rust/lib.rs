//! # hawkmoth — multibody flight dynamics of the hovering hawkmoth *Manduca sexta*
//!
//! The physics core of hawkmoth-gym (see `shared/spec/MODEL.md` of the project):
//! a rigid body (head, thorax, abdomen) with two wings whose three joint angles are
//! prescribed in time, fully coupled 6-DOF nonlinear dynamics with time-varying inertia,
//! and instantaneous quasi-steady blade-element aerodynamics that see the body's own
//! motion and the wind.
//!
//! SI units throughout the core (m, kg, s, rad, N, N·m) unless a name says otherwise
//! (`_mm`, `_mg`, `_deg`); nondimensional units live in [`units`].

// Index loops over small fixed arrays read like the equations they implement.
#![allow(clippy::needless_range_loop)]

pub mod aero;
pub mod analysis;
pub mod batch;
pub mod config;
pub mod conventions;
pub mod disturbance;
pub mod dynamics;
pub mod env;
pub mod error;
pub mod integrate;
pub mod kinematics;
pub mod lanes;
pub mod math;
pub mod morphology;
mod pool;
pub mod sim;
pub mod state;
pub mod units;

#[cfg(feature = "python")]
mod python;

pub use error::{CoreError, CoreResult};

#[cfg(test)]
mod abdomen_tests;
#[cfg(test)]
mod invariants;
#[cfg(test)]
mod lanes_tests;
#[cfg(test)]
mod layering_tests;
#[cfg(test)]
mod properties;
#[cfg(test)]
mod test_support;
