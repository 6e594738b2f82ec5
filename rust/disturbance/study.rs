//! The six free-flight disturbance sets of the study (MODEL.md §6, table N): body-frame
//! pulses of one wingbeat with forces of 2 W and moments of 0.1 W c̄.

use std::fmt;
use std::str::FromStr;

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::ForcePulse;
use crate::error::{CoreError, CoreResult};

/// Magnitude of the study's disturbance forces, in units of the weight W (MODEL.md §6): 2.
pub const STUDY_FORCE_W: f64 = 2.0;

/// Magnitude of the study's disturbance moments, in units of W·c̄ (MODEL.md §6): 0.1.
pub const STUDY_MOMENT_W_CBAR: f64 = 0.1;

/// The six free-flight disturbance sets of the study (MODEL.md §6), each a body-frame
/// pulse lasting one wingbeat. Serialised by [`StudyDisturbance::name`]
/// (`"longitudinal_1"` … `"lateral_3"`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum StudyDisturbance {
    /// δu and δq in phase: F_x = 2 W, M_y = 0.1 W c̄.
    #[serde(rename = "longitudinal_1")]
    Longitudinal1,
    /// δu and δq out of phase: F_x = 2 W, M_y = −0.1 W c̄.
    #[serde(rename = "longitudinal_2")]
    Longitudinal2,
    /// δw: F_z = 2 W (z down).
    #[serde(rename = "longitudinal_3")]
    Longitudinal3,
    /// δv and δp in phase: F_y = 2 W, M_x = 0.1 W c̄.
    #[serde(rename = "lateral_1")]
    Lateral1,
    /// δv and δp out of phase: F_y = 2 W, M_x = −0.1 W c̄.
    #[serde(rename = "lateral_2")]
    Lateral2,
    /// δp and δr out of phase: M_x = 0.1 W c̄, M_z = −0.1 W c̄.
    #[serde(rename = "lateral_3")]
    Lateral3,
}

impl StudyDisturbance {
    /// All six sets, in the study's order.
    pub const ALL: [Self; 6] = [
        Self::Longitudinal1,
        Self::Longitudinal2,
        Self::Longitudinal3,
        Self::Lateral1,
        Self::Lateral2,
        Self::Lateral3,
    ];

    /// Snake-case name: `"longitudinal_1"`, `"longitudinal_2"`, `"longitudinal_3"`,
    /// `"lateral_1"`, `"lateral_2"`, `"lateral_3"` (the keys of the CLI reports).
    pub fn name(&self) -> &'static str {
        match self {
            Self::Longitudinal1 => "longitudinal_1",
            Self::Longitudinal2 => "longitudinal_2",
            Self::Longitudinal3 => "longitudinal_3",
            Self::Lateral1 => "lateral_1",
            Self::Lateral2 => "lateral_2",
            Self::Lateral3 => "lateral_3",
        }
    }

    /// Parses a [`StudyDisturbance::name`] (ASCII case-insensitive). An unknown name is a
    /// [`CoreError::Config`] naming the field `"disturbance"`.
    pub fn from_name(name: &str) -> CoreResult<Self> {
        let wanted = name.trim();
        Self::ALL
            .iter()
            .copied()
            .find(|d| d.name().eq_ignore_ascii_case(wanted))
            .ok_or_else(|| {
                let names: Vec<&str> = Self::ALL.iter().map(|d| d.name()).collect();
                CoreError::config(
                    "disturbance",
                    format!(
                        "unknown disturbance set `{name}`; expected one of {}",
                        names.join(", ")
                    ),
                )
            })
    }

    /// Whether the set belongs to the longitudinal group (u, w, q).
    pub fn is_longitudinal(&self) -> bool {
        matches!(
            self,
            Self::Longitudinal1 | Self::Longitudinal2 | Self::Longitudinal3
        )
    }

    /// Peak force and moment of the set, nondimensional (table N): the force in units of the
    /// weight W, the moment in units of W·c̄, body frame (x forward, y right, z down).
    pub fn nondimensional(&self) -> ([f64; 3], [f64; 3]) {
        let f = STUDY_FORCE_W;
        let m = STUDY_MOMENT_W_CBAR;
        match self {
            Self::Longitudinal1 => ([f, 0.0, 0.0], [0.0, m, 0.0]),
            Self::Longitudinal2 => ([f, 0.0, 0.0], [0.0, -m, 0.0]),
            Self::Longitudinal3 => ([0.0, 0.0, f], [0.0, 0.0, 0.0]),
            Self::Lateral1 => ([0.0, f, 0.0], [m, 0.0, 0.0]),
            Self::Lateral2 => ([0.0, f, 0.0], [-m, 0.0, 0.0]),
            Self::Lateral3 => ([0.0, 0.0, 0.0], [m, 0.0, -m]),
        }
    }

    /// The non-zero components of [`StudyDisturbance::nondimensional`], labelled
    /// `"Fx"`, `"Fy"`, `"Fz"` (units of W) and `"Mx"`, `"My"`, `"Mz"` (units of W·c̄), in
    /// that order; e.g. `[("Fx", 2.0), ("My", 0.1)]` for `longitudinal_1`.
    pub fn components(&self) -> Vec<(&'static str, f64)> {
        const LABELS: [&str; 6] = ["Fx", "Fy", "Fz", "Mx", "My", "Mz"];
        let (f, m) = self.nondimensional();
        LABELS
            .iter()
            .zip(f.iter().chain(m.iter()))
            .filter(|(_, v)| **v != 0.0)
            .map(|(l, v)| (*l, *v))
            .collect()
    }

    /// The dimensional pulse of this set: starting at `start_s` (s), lasting one wingbeat
    /// `wingbeat_s` (s), with the force scaled by `weight_n` (W, N) and the moment by
    /// `weight_n · mean_chord_m` (W·c̄, N·m).
    pub fn pulse(
        &self,
        start_s: f64,
        wingbeat_s: f64,
        weight_n: f64,
        mean_chord_m: f64,
    ) -> ForcePulse {
        let (f, m) = self.nondimensional();
        let moment_unit = weight_n * mean_chord_m;
        ForcePulse {
            start_s,
            duration_s: wingbeat_s,
            force_body_n: Vector3::from(f) * weight_n,
            moment_body_nm: Vector3::from(m) * moment_unit,
        }
    }
}

impl fmt::Display for StudyDisturbance {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for StudyDisturbance {
    type Err = CoreError;
    fn from_str(s: &str) -> CoreResult<Self> {
        Self::from_name(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::disturbance::test_support::{weight, CBAR_M, G, TOTAL_MASS_KG, WINGBEAT_S};

    #[test]
    fn study_sets_match_the_table() {
        let expected: [(&str, [f64; 3], [f64; 3]); 6] = [
            ("longitudinal_1", [2.0, 0.0, 0.0], [0.0, 0.1, 0.0]),
            ("longitudinal_2", [2.0, 0.0, 0.0], [0.0, -0.1, 0.0]),
            ("longitudinal_3", [0.0, 0.0, 2.0], [0.0, 0.0, 0.0]),
            ("lateral_1", [0.0, 2.0, 0.0], [0.1, 0.0, 0.0]),
            ("lateral_2", [0.0, 2.0, 0.0], [-0.1, 0.0, 0.0]),
            ("lateral_3", [0.0, 0.0, 0.0], [0.1, 0.0, -0.1]),
        ];
        let w = weight();
        for (d, (name, f, m)) in StudyDisturbance::ALL.iter().zip(expected) {
            assert_eq!(d.name(), name);
            assert_eq!(d.to_string(), name);
            assert_eq!(StudyDisturbance::from_name(name).unwrap(), *d);
            assert_eq!(name.to_uppercase().parse::<StudyDisturbance>().unwrap(), *d);
            assert_eq!(d.nondimensional(), (f, m));
            assert_eq!(d.is_longitudinal(), name.starts_with("longitudinal"));
            let json = serde_json::to_string(d).unwrap();
            assert_eq!(json, format!("\"{name}\""));
            assert_eq!(serde_json::from_str::<StudyDisturbance>(&json).unwrap(), *d);

            let p = d.pulse(0.5, WINGBEAT_S, w, CBAR_M);
            assert_eq!(p.start_s, 0.5);
            assert_eq!(p.duration_s, WINGBEAT_S);
            for i in 0..3 {
                assert!((p.force_body_n[i] - f[i] * w).abs() < 1e-18);
                assert!((p.moment_body_nm[i] - m[i] * w * CBAR_M).abs() < 1e-20);
            }
            let (fm, mm) = p.force_moment(0.5 + 0.5 * WINGBEAT_S);
            assert!((fm - p.force_body_n).norm() < 1e-18);
            assert!((mm - p.moment_body_nm).norm() < 1e-20);
        }
        assert_eq!(
            StudyDisturbance::Longitudinal1.components(),
            vec![("Fx", 2.0), ("My", 0.1)]
        );
        assert_eq!(
            StudyDisturbance::Lateral3.components(),
            vec![("Mx", 0.1), ("Mz", -0.1)]
        );
        match StudyDisturbance::from_name("longitudinal_4") {
            Err(CoreError::Config { field, reason }) => {
                assert_eq!(field, "disturbance");
                assert!(reason.contains("longitudinal_4"));
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn study_pulse_magnitudes_give_the_expected_velocity_kicks() {
        // MODEL.md §6: a translational pulse should leave the body with roughly 0.25 m/s
        // (free body: impulse / mass; damping reduces it in flight).
        let p = StudyDisturbance::Longitudinal3.pulse(0.0, WINGBEAT_S, weight(), CBAR_M);
        let (fi, _) = p.impulse();
        let dv = fi.z / TOTAL_MASS_KG;
        assert!((dv - G * WINGBEAT_S).abs() < 1e-12, "{dv}");
        assert!((0.2..0.4).contains(&dv), "{dv}");
        // rotational: angular impulse 0.1 W c̄ T / 2
        let p = StudyDisturbance::Lateral3.pulse(0.0, WINGBEAT_S, weight(), CBAR_M);
        let (_, mi) = p.impulse();
        assert!((mi.x - 0.05 * weight() * CBAR_M * WINGBEAT_S).abs() < 1e-15);
    }
}
