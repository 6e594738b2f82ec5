//! The reward: its weights and the unweighted terms of a control step.

use serde::{Deserialize, Serialize};

/// Weights of the reward terms. With the cost
/// `c = position·|e|²/R² + attitude·tilt² + velocity·|v|²/U² + angular_velocity·|ω|²/(U/c̄)²
///  + action·mean(a²) + action_change·mean((a − a_prev)²)`, the reward per control step is
/// `alive / (1 + c)` when `bounded` (default: in (0, alive], so staying alive always pays
/// and a drifting moth is never paid to crash), else `alive − c`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RewardWeights {
    /// Reward for staying alive each control step. Default 1.
    pub alive: f64,
    /// Weight of the squared position error in R. Default 1.
    pub position: f64,
    /// Weight of the squared tilt in rad. Default 1.
    pub attitude: f64,
    /// Weight of the squared body velocity in U. Default 1.
    pub velocity: f64,
    /// Weight of the squared angular velocity in U/c̄. Default 1.
    pub angular_velocity: f64,
    /// Weight of the mean squared action. Default 0.01.
    pub action: f64,
    /// Weight of the mean squared action change. Default 0.05.
    pub action_change: f64,
    /// Bounded reward `alive / (1 + c)` instead of `alive − c`. Default true.
    pub bounded: bool,
}

impl Default for RewardWeights {
    fn default() -> Self {
        RewardWeights {
            alive: 1.0,
            position: 1.0,
            attitude: 1.0,
            velocity: 1.0,
            angular_velocity: 1.0,
            action: 0.01,
            action_change: 0.05,
            bounded: true,
        }
    }
}

/// The reward terms of one control step (before weighting, in table N units).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RewardTerms {
    /// |position error|² / R².
    pub position: f64,
    /// tilt², rad².
    pub attitude: f64,
    /// |v|² / U².
    pub velocity: f64,
    /// |ω|² / (U/c̄)².
    pub angular_velocity: f64,
    /// mean(a²).
    pub action: f64,
    /// mean((a − a_prev)²).
    pub action_change: f64,
}
