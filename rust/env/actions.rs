//! The action sets and their mapping onto the wing kinematics.

use super::HoverEnv;
use crate::error::{CoreError, CoreResult};
use crate::kinematics::{AbdomenTarget, KinematicsTarget, WingModifiers};
use serde::{Deserialize, Serialize};

/// Largest action dimension of any action set.
pub const MAX_ACTION_DIM: usize = 9;

/// Which wing-kinematics parameters the actions drive.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ActionSet {
    /// 7: frequency; per wing (right, left) stroke amplitude, mean stroke, mean feathering.
    #[default]
    Default,
    /// 4: frequency, stroke amplitude, mean stroke, mean feathering, equal on both wings.
    Symmetric,
    /// 9: the default set plus each wing's mean deviation.
    Extended,
    /// 9: the default set plus the abdomen's pitch and yaw relative to the thorax.
    Abdomen,
}

impl ActionSet {
    /// Every action set.
    pub const ALL: [ActionSet; 4] = [
        ActionSet::Default,
        ActionSet::Symmetric,
        ActionSet::Extended,
        ActionSet::Abdomen,
    ];

    /// The configuration name (`default`, `symmetric`, `extended`, `abdomen`).
    pub fn config_name(self) -> &'static str {
        match self {
            ActionSet::Default => "default",
            ActionSet::Symmetric => "symmetric",
            ActionSet::Extended => "extended",
            ActionSet::Abdomen => "abdomen",
        }
    }

    /// Number of actions.
    pub fn dim(self) -> usize {
        match self {
            ActionSet::Default => 7,
            ActionSet::Symmetric => 4,
            ActionSet::Extended | ActionSet::Abdomen => 9,
        }
    }

    /// Name of each action component.
    pub fn names(self) -> &'static [&'static str] {
        match self {
            ActionSet::Default => &[
                "frequency",
                "right_stroke_amplitude",
                "right_stroke_mean",
                "right_feathering_mean",
                "left_stroke_amplitude",
                "left_stroke_mean",
                "left_feathering_mean",
            ],
            ActionSet::Symmetric => &[
                "frequency",
                "stroke_amplitude",
                "stroke_mean",
                "feathering_mean",
            ],
            ActionSet::Extended => &[
                "frequency",
                "right_stroke_amplitude",
                "right_stroke_mean",
                "right_feathering_mean",
                "left_stroke_amplitude",
                "left_stroke_mean",
                "left_feathering_mean",
                "right_deviation_mean",
                "left_deviation_mean",
            ],
            ActionSet::Abdomen => &[
                "frequency",
                "right_stroke_amplitude",
                "right_stroke_mean",
                "right_feathering_mean",
                "left_stroke_amplitude",
                "left_stroke_mean",
                "left_feathering_mean",
                "abdomen_pitch",
                "abdomen_yaw",
            ],
        }
    }
}

/// Physical range of each normalised action (an action of ±1 means ± this much around the
/// hover kinematics).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ActionRanges {
    /// Wingbeat frequency change, fraction of the nominal frequency. Default 0.1 (±10 %).
    pub frequency_fraction: f64,
    /// Stroke amplitude change, fraction of the hover amplitude. Default 0.2 (±20 %).
    pub stroke_amplitude_fraction: f64,
    /// Mean stroke angle change, degrees. Default 15.
    pub stroke_mean_deg: f64,
    /// Mean feathering angle change, degrees. Default 15.
    pub feathering_mean_deg: f64,
    /// Mean deviation change (extended set), degrees. Default 10.
    pub deviation_mean_deg: f64,
    /// Abdomen pitch relative to the thorax (abdomen set), degrees, in [0, 60]; positive
    /// actions flex the tip ventrally. Default 15 **\[default\]** (our choice: the study
    /// holds the abdomen fixed).
    pub abdomen_pitch_deg: f64,
    /// Abdomen yaw relative to the thorax (abdomen set), degrees, in [0, 60]; positive
    /// actions swing the tip to the left. Default 15 **\[default\]**.
    pub abdomen_yaw_deg: f64,
}

impl Default for ActionRanges {
    fn default() -> Self {
        ActionRanges {
            frequency_fraction: 0.1,
            stroke_amplitude_fraction: 0.2,
            stroke_mean_deg: 15.0,
            feathering_mean_deg: 15.0,
            deviation_mean_deg: 10.0,
            abdomen_pitch_deg: 15.0,
            abdomen_yaw_deg: 15.0,
        }
    }
}

/// How long each action is held.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ControlPeriod {
    /// One half-stroke (half the RK4 steps of a wingbeat) [default].
    #[default]
    HalfStroke,
    /// One wingbeat.
    Wingbeat,
    /// A number of RK4 steps.
    Steps(u32),
}

/// What one action component drives: its [`ActionRanges`] field and the unit of that
/// range (an action of ±1 moves the parameter by ± the range).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ActionComponent {
    /// The action's name ([`ActionSet::names`]).
    pub name: &'static str,
    /// The [`ActionRanges`] field that scales it.
    pub range_field: &'static str,
    /// Unit of the range: `fraction` (of the nominal value) or `deg`.
    pub unit: &'static str,
}

impl ActionRanges {
    /// The value of a field by its name (`frequency_fraction`, …); `None` for another name.
    pub fn get(&self, field: &str) -> Option<f64> {
        Some(match field {
            "frequency_fraction" => self.frequency_fraction,
            "stroke_amplitude_fraction" => self.stroke_amplitude_fraction,
            "stroke_mean_deg" => self.stroke_mean_deg,
            "feathering_mean_deg" => self.feathering_mean_deg,
            "deviation_mean_deg" => self.deviation_mean_deg,
            "abdomen_pitch_deg" => self.abdomen_pitch_deg,
            "abdomen_yaw_deg" => self.abdomen_yaw_deg,
            _ => return None,
        })
    }
}

impl ActionSet {
    /// The action set of a configuration name; an error naming `action_set` otherwise.
    pub fn from_name(name: &str) -> CoreResult<Self> {
        ActionSet::ALL
            .into_iter()
            .find(|s| s.config_name() == name)
            .ok_or_else(|| {
                CoreError::config(
                    "action_set",
                    format!(
                        "unknown action set {name:?}, expected one of {}",
                        ActionSet::ALL.map(|s| s.config_name()).join(", ")
                    ),
                )
            })
    }

    /// What each action component drives, in action order.
    pub fn components(self) -> Vec<ActionComponent> {
        self.names()
            .iter()
            .map(|&name| {
                let (range_field, unit) = match name {
                    "frequency" => ("frequency_fraction", "fraction"),
                    n if n.ends_with("stroke_amplitude") => {
                        ("stroke_amplitude_fraction", "fraction")
                    }
                    n if n.ends_with("stroke_mean") => ("stroke_mean_deg", "deg"),
                    n if n.ends_with("feathering_mean") => ("feathering_mean_deg", "deg"),
                    n if n.ends_with("deviation_mean") => ("deviation_mean_deg", "deg"),
                    "abdomen_pitch" => ("abdomen_pitch_deg", "deg"),
                    "abdomen_yaw" => ("abdomen_yaw_deg", "deg"),
                    other => unreachable!("action {other} has no range"),
                };
                ActionComponent {
                    name,
                    range_field,
                    unit,
                }
            })
            .collect()
    }

    /// Maps a normalised action (each entry clipped to [−1, 1]; `action.len()` must be
    /// [`ActionSet::dim`]) onto the wing kinematics about `nominal` (the zero action's):
    /// frequency × (1 + a·`frequency_fraction`), per wing stroke amplitude × (1 +
    /// a·`stroke_amplitude_fraction`), mean stroke, mean feathering (and, extended set,
    /// mean deviation) + a·their range in degrees.
    pub fn target(
        self,
        ranges: &ActionRanges,
        nominal: KinematicsTarget,
        action: &[f64],
    ) -> KinematicsTarget {
        let r = ranges;
        let a = |i: usize| action[i].clamp(-1.0, 1.0);
        let mut t = nominal;
        t.frequency_hz *= 1.0 + a(0) * r.frequency_fraction;
        let apply = |m: &mut WingModifiers, amp: f64, stroke: f64, feather: f64| {
            m.stroke_scale *= 1.0 + amp * r.stroke_amplitude_fraction;
            m.stroke_offset_rad += (stroke * r.stroke_mean_deg).to_radians();
            m.feathering_offset_rad += (feather * r.feathering_mean_deg).to_radians();
        };
        match self {
            ActionSet::Symmetric => {
                apply(&mut t.right, a(1), a(2), a(3));
                apply(&mut t.left, a(1), a(2), a(3));
            }
            ActionSet::Default | ActionSet::Extended | ActionSet::Abdomen => {
                apply(&mut t.right, a(1), a(2), a(3));
                apply(&mut t.left, a(4), a(5), a(6));
                if self == ActionSet::Extended {
                    t.right.deviation_offset_rad += (a(7) * r.deviation_mean_deg).to_radians();
                    t.left.deviation_offset_rad += (a(8) * r.deviation_mean_deg).to_radians();
                }
            }
        }
        t
    }

    /// The abdomen attitude an action asks for: the abdomen set's last two components,
    /// clipped to [−1, 1], times `abdomen_pitch_deg` / `abdomen_yaw_deg`; `None` for the
    /// other sets, whose abdomen stays at rest.
    pub fn abdomen(self, ranges: &ActionRanges, action: &[f64]) -> Option<AbdomenTarget> {
        if self != ActionSet::Abdomen {
            return None;
        }
        let a = |i: usize| action[i].clamp(-1.0, 1.0);
        Some(AbdomenTarget {
            pitch_rad: (a(7) * ranges.abdomen_pitch_deg).to_radians(),
            yaw_rad: (a(8) * ranges.abdomen_yaw_deg).to_radians(),
        })
    }
}

impl HoverEnv {
    /// Maps a normalised action (clipped to [−1, 1]) onto the kinematic parameters
    /// ([`ActionSet::target`] about the episode's hover kinematics).
    pub fn action_to_target(&self, action: &[f64]) -> KinematicsTarget {
        self.config
            .action_set
            .target(&self.config.action_ranges, self.nominal, action)
    }

    /// The abdomen attitude an action asks for ([`ActionSet::abdomen`]).
    pub fn action_to_abdomen(&self, action: &[f64]) -> Option<AbdomenTarget> {
        self.config
            .action_set
            .abdomen(&self.config.action_ranges, action)
    }

    /// Checks an action: right length, every entry finite. Names the bad component.
    pub fn check_action(&self, action: &[f64]) -> CoreResult<()> {
        if action.len() != self.action_dim {
            return Err(CoreError::InvalidAction {
                field: "action".into(),
                reason: format!(
                    "expected {} values ({}), got {}",
                    self.action_dim,
                    self.config.action_set.names().join(", "),
                    action.len()
                ),
            });
        }
        for (i, v) in action.iter().enumerate() {
            if !v.is_finite() {
                return Err(CoreError::InvalidAction {
                    field: format!("action[{i}] ({})", self.config.action_set.names()[i]),
                    reason: format!("must be finite, got {v}"),
                });
            }
        }
        Ok(())
    }
}

#[cfg(test)]
#[path = "abdomen_tests.rs"]
mod abdomen_tests;

/// The action columns of [`crate::analysis::sensitivity::orbit_jacobians`] for an action set: per action, the
/// kinematics targets of `+action_epsilon` and `−action_epsilon` (others zero) about
/// `nominal` as the env maps them ([`ActionSet::target`]), and for the abdomen set the
/// abdomen targets of the same actions ([`ActionSet::abdomen`]; empty for the others).
#[allow(clippy::type_complexity)]
pub fn action_columns(
    set: ActionSet,
    ranges: &ActionRanges,
    nominal: KinematicsTarget,
    action_epsilon: f64,
) -> (
    Vec<(KinematicsTarget, KinematicsTarget)>,
    Vec<(AbdomenTarget, AbdomenTarget)>,
) {
    let m = set.dim();
    let at = |i: usize, a: f64| {
        let mut action = vec![0.0; m];
        action[i] = a;
        action
    };
    let targets = (0..m)
        .map(|i| {
            (
                set.target(ranges, nominal, &at(i, action_epsilon)),
                set.target(ranges, nominal, &at(i, -action_epsilon)),
            )
        })
        .collect();
    let abdomen = (0..m)
        .filter_map(|i| {
            Some((
                set.abdomen(ranges, &at(i, action_epsilon))?,
                set.abdomen(ranges, &at(i, -action_epsilon))?,
            ))
        })
        .collect();
    (targets, abdomen)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_component_names_a_serialised_range_field() {
        let r = ActionRanges::default();
        let json = serde_json::to_value(&r).unwrap();
        for set in ActionSet::ALL {
            let c = set.components();
            assert_eq!(c.len(), set.dim());
            assert_eq!(ActionSet::from_name(set.config_name()).unwrap(), set);
            for comp in c {
                let v = r.get(comp.range_field).expect("a known field");
                assert_eq!(json[comp.range_field].as_f64(), Some(v), "{}", comp.name);
            }
        }
        assert!(ActionSet::from_name("nope").is_err());
        assert_eq!(r.get("nope"), None);
    }

    #[test]
    fn extended_and_abdomen_share_a_size_but_not_their_last_actions() {
        let (e, a) = (ActionSet::Extended, ActionSet::Abdomen);
        assert_eq!(e.dim(), a.dim());
        assert_eq!(e.names()[..7], a.names()[..7]);
        assert_ne!(e.names()[7..], a.names()[7..]);
        let nominal = KinematicsTarget::nominal(25.0);
        let r = ActionRanges::default();
        let mut act = [0.0; 9];
        act[7] = 1.0;
        // the extended set moves the right wing's mean deviation, the abdomen set the abdomen
        assert_eq!(
            e.target(&r, nominal, &act).right.deviation_offset_rad,
            r.deviation_mean_deg.to_radians()
        );
        assert_eq!(e.abdomen(&r, &act), None);
        assert_eq!(a.target(&r, nominal, &act), nominal);
        assert_eq!(
            a.abdomen(&r, &act).map(|t| t.pitch_rad),
            Some(r.abdomen_pitch_deg.to_radians())
        );
    }
}
