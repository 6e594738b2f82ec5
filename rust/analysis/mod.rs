//! Flight-stability analyses that need the core's speed: the hover trim (a periodic orbit
//! found by shooting). The single-DOF damping, disturbance-mode and Floquet analyses drive
//! the [`crate::sim::Simulator`] from the Python layer and start from this trim.

pub mod trim;
