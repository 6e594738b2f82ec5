//! The reward: its weights and the unweighted terms of a control step.
//!
//! The terms are declared once, in the [`reward_terms!`] table below; it generates
//! [`RewardWeights`] (with `alive` and `bounded` around the term weights),
//! [`RewardTerms`], [`TERM_NAMES`], the named weights the validation checks and the
//! weighted cost sum. Adding a term is one line of the table plus its measurement in
//! `HoverEnv::evaluate`.

use serde::{Deserialize, Serialize};

/// Generates the reward types from one table of `name: default weight, "weight doc",
/// "term doc";` rows (in the order of [`TERM_NAMES`]).
macro_rules! reward_terms {
    ($($name:ident: $default:expr, $weight_doc:literal, $term_doc:literal;)+) => {
        /// Weights of the reward terms. With the cost
        /// `c = position·|e|²/R² + attitude·tilt² + velocity·|v|²/U² + angular_velocity·|ω|²/(U/c̄)² +
        /// action·mean(a²) + action_change·mean((a − a_prev)²)`, the reward per control step is
        /// `alive / (1 + c)` when `bounded` (default: in (0, alive], so staying alive always pays
        /// and a drifting moth is never paid to crash), else `alive − c`, plus `survival`
        /// (default 0).
        #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
        #[serde(deny_unknown_fields, default)]
        pub struct RewardWeights {
            /// Reward for staying alive each control step. Default 1.
            pub alive: f64,
            $(
                #[doc = $weight_doc]
                pub $name: f64,
            )+
            /// Bounded reward `alive / (1 + c)` instead of `alive − c`. Default true.
            pub bounded: bool,
            /// A constant added to the reward of every control step, in both forms (so a
            /// crash forfeits it for the rest of the episode): with a large position
            /// weight, the bounded reward of a moth far from the target is near 0, and
            /// this keeps staying alive there worth more than a crash. Default 0 (left out
            /// of the serialised configuration then, which keeps its fingerprint).
            #[serde(skip_serializing_if = "is_zero")]
            pub survival: f64,
            /// Weight of an extra cost on the squared lateral position error, (e·l)²/R²,
            /// with l = (−sin ψ, cos ψ, 0) the horizontal unit vector across the heading ψ
            /// (to the right, inertial z down; added to the
            /// `position` term's, which weighs all three axes alike): a separate weight for
            /// the sideways axis. Default 0 (left out of the serialised configuration then).
            #[serde(skip_serializing_if = "is_zero")]
            pub lateral_position: f64,
            /// Weight of an extra cost on the squared lateral inertial velocity, (v·l)²/U²,
            /// l as for `lateral_position`. Default 0 (left out of the serialised
            /// configuration then).
            #[serde(skip_serializing_if = "is_zero")]
            pub lateral_velocity: f64,
        }

        impl Default for RewardWeights {
            fn default() -> Self {
                RewardWeights {
                    alive: 1.0,
                    $($name: $default,)+
                    bounded: true,
                    survival: 0.0,
                    lateral_position: 0.0,
                    lateral_velocity: 0.0,
                }
            }
        }

        /// The reward terms of one control step (before weighting, in table N units).
        #[derive(Debug, Clone, Copy, Default, PartialEq)]
        pub struct RewardTerms {
            $(
                #[doc = $term_doc]
                pub $name: f64,
            )+
        }

        /// Number of reward terms.
        pub const N_TERMS: usize = [$(stringify!($name)),+].len();

        /// Names of the reward terms (the fields of [`RewardTerms`]), in table order.
        pub const TERM_NAMES: [&str; N_TERMS] = [$(stringify!($name)),+];

        impl RewardTerms {
            /// The terms as an array in [`TERM_NAMES`] order.
            pub fn to_array(&self) -> [f64; N_TERMS] {
                [$(self.$name),+]
            }
        }

        impl RewardWeights {
            /// `(name, value)` of every numeric weight (`alive` first, then the terms').
            pub fn named(&self) -> [(&'static str, f64); N_TERMS + 1] {
                [("alive", self.alive), $((stringify!($name), self.$name)),+]
            }

            /// The weighted cost `Σ weight · term`, summed left to right in table order.
            pub fn cost(&self, terms: &RewardTerms) -> f64 {
                let products = [$(self.$name * terms.$name),+];
                products[1..].iter().fold(products[0], |sum, p| sum + p)
            }
        }
    };
}

reward_terms! {
    position: 1.0, "Weight of the squared position error in R. Default 1.",
        "|position error|² / R².";
    attitude: 1.0, "Weight of the squared tilt in rad. Default 1.", "tilt², rad².";
    velocity: 1.0, "Weight of the squared body velocity in U. Default 1.", "|v|² / U².";
    angular_velocity: 1.0, "Weight of the squared angular velocity in U/c̄. Default 1.",
        "|ω|² / (U/c̄)².";
    action: 0.01, "Weight of the mean squared action. Default 0.01.", "mean(a²).";
    action_change: 0.05, "Weight of the mean squared action change. Default 0.05.",
        "mean((a − a_prev)²).";
}

/// Whether a weight is exactly 0 (serde: a default `survival` is not serialised).
fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

/// The lateral components of a control step's state, for the lateral weights
/// ([`RewardWeights::lateral_position`], [`RewardWeights::lateral_velocity`]).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LateralTerms {
    /// Position error along the lateral axis, R.
    pub position_r: f64,
    /// Inertial velocity along the lateral axis, U.
    pub velocity_u: f64,
}

impl RewardWeights {
    /// Whether a lateral weight is set (else [`RewardWeights::reward_lateral`] is
    /// [`RewardWeights::reward`] and the lateral terms need not be measured).
    pub fn has_lateral(&self) -> bool {
        self.lateral_position != 0.0 || self.lateral_velocity != 0.0
    }

    /// The reward of a control step with these terms: `survival + alive / (1 + max(c, 0))`
    /// when bounded, else `survival + alive − c`, with `c` the [`RewardWeights::cost`].
    pub fn reward(&self, terms: &RewardTerms) -> f64 {
        self.shaped(self.cost(terms))
    }

    /// [`RewardWeights::reward`] with the lateral costs
    /// `lateral_position·position_r² + lateral_velocity·velocity_u²` added to `c`;
    /// bit for bit [`RewardWeights::reward`] when neither weight is set.
    pub fn reward_lateral(&self, terms: &RewardTerms, lateral: &LateralTerms) -> f64 {
        if !self.has_lateral() {
            return self.reward(terms);
        }
        let extra = self.lateral_position * lateral.position_r * lateral.position_r
            + self.lateral_velocity * lateral.velocity_u * lateral.velocity_u;
        self.shaped(self.cost(terms) + extra)
    }

    fn shaped(&self, cost: f64) -> f64 {
        let shaped = if self.bounded {
            self.alive / (1.0 + cost.max(0.0))
        } else {
            self.alive - cost
        };
        if self.survival == 0.0 {
            shaped // bit for bit as without the term
        } else {
            self.survival + shaped
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_generates_consistent_names_and_sums() {
        let w = RewardWeights::default();
        let names: Vec<_> = w.named().iter().map(|(n, _)| *n).collect();
        assert_eq!(names[0], "alive");
        assert_eq!(&names[1..], &TERM_NAMES);
        // the JSON keys are the same names (plus `bounded`)
        let json: serde_json::Value = serde_json::to_value(&w).unwrap();
        let keys: Vec<_> = json.as_object().unwrap().keys().cloned().collect();
        for n in &names {
            assert!(keys.iter().any(|k| k == n), "{n} not in {keys:?}");
        }
        assert_eq!(keys.len(), N_TERMS + 2);
        // each weight scales its own term: unit terms one at a time
        for (i, name) in TERM_NAMES.iter().enumerate() {
            let mut a = [0.0; N_TERMS];
            a[i] = 2.0;
            let t = RewardTerms {
                position: a[0],
                attitude: a[1],
                velocity: a[2],
                angular_velocity: a[3],
                action: a[4],
                action_change: a[5],
            };
            assert_eq!(t.to_array(), a, "{name}");
            let weight = w.named()[i + 1].1;
            assert_eq!(w.cost(&t), 2.0 * weight, "{name}");
            assert_eq!(w.reward(&t), 1.0 / (1.0 + 2.0 * weight));
        }
        let unbounded = RewardWeights {
            bounded: false,
            ..w.clone()
        };
        let t = RewardTerms {
            velocity: 3.0,
            action: 100.0,
            ..Default::default()
        };
        assert_eq!(unbounded.reward(&t), 1.0 - (3.0 + 1.0));
    }

    #[test]
    fn the_survival_term_adds_a_constant_and_is_not_serialised_at_its_default() {
        let w = RewardWeights::default();
        let json = serde_json::to_value(&w).unwrap();
        assert!(json.get("survival").is_none(), "{json}");
        let t = RewardTerms {
            position: 2.0,
            ..Default::default()
        };
        let with = RewardWeights {
            survival: 0.5,
            ..w.clone()
        };
        // bounded: 0.5 + 1 / (1 + 2); unbounded: 0.5 + 1 − 2
        assert_eq!(with.reward(&t), 0.5 + 1.0 / 3.0);
        let unbounded = RewardWeights {
            bounded: false,
            ..with.clone()
        };
        assert_eq!(unbounded.reward(&t), 0.5 + (1.0 - 2.0));
        let back: RewardWeights =
            serde_json::from_value(serde_json::to_value(&with).unwrap()).expect("round trip");
        assert_eq!(back, with);
        let parsed: RewardWeights = serde_json::from_str(r#"{"survival": 1.5}"#).unwrap();
        assert_eq!(parsed.survival, 1.5);
    }

    #[test]
    fn the_lateral_weights_add_their_costs_and_are_not_serialised_at_their_default() {
        let w = RewardWeights::default();
        assert!(!w.has_lateral());
        let json = serde_json::to_value(&w).unwrap();
        assert!(json.get("lateral_position").is_none(), "{json}");
        assert!(json.get("lateral_velocity").is_none(), "{json}");
        let t = RewardTerms {
            position: 2.0,
            velocity: 0.5,
            ..Default::default()
        };
        let lat = LateralTerms {
            position_r: 0.5,
            velocity_u: -2.0,
        };
        // unset: bit for bit the plain reward, whatever the lateral terms
        assert_eq!(w.reward_lateral(&t, &lat).to_bits(), w.reward(&t).to_bits());
        let with = RewardWeights {
            lateral_position: 4.0,
            lateral_velocity: 0.25,
            ..w.clone()
        };
        assert!(with.has_lateral());
        // c = 2 + 0.5 + 4·0.25 + 0.25·4 = 4.5
        assert_eq!(with.reward_lateral(&t, &lat), 1.0 / (1.0 + 4.5));
        let unbounded = RewardWeights {
            bounded: false,
            survival: 0.5,
            ..with.clone()
        };
        assert_eq!(unbounded.reward_lateral(&t, &lat), 0.5 + (1.0 - 4.5));
        let back: RewardWeights =
            serde_json::from_value(serde_json::to_value(&with).unwrap()).expect("round trip");
        assert_eq!(back, with);
    }
}
