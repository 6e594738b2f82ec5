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

/// Why a control step ended its episode (or [`TerminationReason::None`]): what the task
/// decided, so nothing downstream has to guess it from the thresholds.
///
/// Several causes can hold at once; the reported one is the first of: a divergence, the
/// tilt, the position error, the cruise task's speed error (all `terminated`), then the
/// time limit (`truncated`, only when not terminated).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[repr(u8)]
pub enum TerminationReason {
    /// The episode goes on.
    #[default]
    None = 0,
    /// The body's z axis tilted more than `max_tilt_deg` from the vertical (terminated).
    Tilt = 1,
    /// The centre of mass moved farther than `max_position_error_r` from the target — the
    /// origin, or the flower's displacement in the flower task (terminated).
    Position = 2,
    /// The simulation produced a non-finite state (terminated; the state reported is the
    /// last finite one).
    Diverged = 3,
    /// The time limit was reached: `max_wingbeats`, or the batch's `max_episode_steps`
    /// (truncated).
    TimeLimit = 4,
    /// The cruise task's forward velocity differed from the command by more than
    /// `cruise.max_speed_error_mps` (terminated).
    Speed = 5,
}

impl TerminationReason {
    /// Every reason, in code order ([`TerminationReason::code`] is the index).
    pub const ALL: [TerminationReason; 6] = [
        TerminationReason::None,
        TerminationReason::Tilt,
        TerminationReason::Position,
        TerminationReason::Diverged,
        TerminationReason::TimeLimit,
        TerminationReason::Speed,
    ];

    /// The name across the FFI: `none`, `tilt`, `position`, `diverged`, `time_limit`,
    /// `speed`.
    pub fn name(self) -> &'static str {
        match self {
            TerminationReason::None => "none",
            TerminationReason::Tilt => "tilt",
            TerminationReason::Position => "position",
            TerminationReason::Diverged => "diverged",
            TerminationReason::TimeLimit => "time_limit",
            TerminationReason::Speed => "speed",
        }
    }

    /// The numeric code (the index into [`TerminationReason::ALL`]).
    pub fn code(self) -> u8 {
        self as u8
    }

    /// Whether the reason ends the episode as `terminated` (not the time limit, not none).
    pub fn is_terminal(self) -> bool {
        matches!(
            self,
            TerminationReason::Tilt
                | TerminationReason::Position
                | TerminationReason::Diverged
                | TerminationReason::Speed
        )
    }

    /// The termination cause of a state: `diverged`, then a tilt above `max_tilt_deg`
    /// (degrees), then a distance above `max_position_error_r` (R); else none.
    pub fn classify(
        config: &TerminationConfig,
        diverged: bool,
        tilt_deg: f64,
        position_error_r: f64,
    ) -> TerminationReason {
        if diverged {
            TerminationReason::Diverged
        } else if tilt_deg > config.max_tilt_deg {
            TerminationReason::Tilt
        } else if position_error_r > config.max_position_error_r {
            TerminationReason::Position
        } else {
            TerminationReason::None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_are_the_indices_and_names_are_distinct() {
        for (i, r) in TerminationReason::ALL.iter().enumerate() {
            assert_eq!(r.code() as usize, i);
        }
        let mut names: Vec<_> = TerminationReason::ALL.iter().map(|r| r.name()).collect();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), TerminationReason::ALL.len());
    }

    #[test]
    fn classify_orders_divergence_tilt_position() {
        let c = TerminationConfig::default();
        let (tilt, err) = (c.max_tilt_deg, c.max_position_error_r);
        use TerminationReason as R;
        // at the thresholds exactly: still flying (strict inequalities, as the task says)
        assert_eq!(R::classify(&c, false, tilt, err), R::None);
        assert_eq!(R::classify(&c, false, tilt + 1e-9, err), R::Tilt);
        assert_eq!(R::classify(&c, false, tilt, err + 1e-9), R::Position);
        assert_eq!(R::classify(&c, false, tilt + 1.0, err + 1.0), R::Tilt);
        assert_eq!(R::classify(&c, true, 0.0, 0.0), R::Diverged);
        assert_eq!(R::classify(&c, true, tilt + 1.0, err + 1.0), R::Diverged);
        assert!(R::Tilt.is_terminal() && R::Position.is_terminal() && R::Diverged.is_terminal());
        assert!(!R::TimeLimit.is_terminal() && !R::None.is_terminal());
    }
}
