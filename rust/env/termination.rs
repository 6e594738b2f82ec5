//! When an episode ends.

use serde::{Deserialize, Serialize};

/// When an episode ends.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TerminationConfig {
    /// Terminate when the body's z axis tilts more than this from the vertical, degrees.
    /// Default 60.
    pub max_tilt_deg: f64,
    /// Terminate when the centre of mass is farther than this from the target, in R.
    /// Default 4 (≈ 19 cm).
    pub max_position_error_r: f64,
    /// Truncate after this many wingbeats. Default 150.
    pub max_wingbeats: f64,
}

impl Default for TerminationConfig {
    fn default() -> Self {
        TerminationConfig {
            max_tilt_deg: 60.0,
            max_position_error_r: 4.0,
            max_wingbeats: 150.0,
        }
    }
}
