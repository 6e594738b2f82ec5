//! Flight-stability analyses that need the core's speed: the hover trim (a periodic orbit
//! found by shooting) and the sensitivities of that orbit (monodromy matrix, instantaneous
//! Jacobians). The single-DOF damping and disturbance-mode analyses drive the
//! [`crate::sim::Simulator`] from the Python layer and start from this trim.

pub mod sensitivity;
pub mod trim;
