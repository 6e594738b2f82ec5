//! The conventions the study (Kim & Han 2014, MODEL.md) leaves implicit, each a named option
//! of [`crate::config::ModelConfig`]. The defaults are the project's reading and
//! reproduce its trajectories bit for bit; the alternatives are what the study's equations
//! imply read literally. docs/conventions.md says which is which and why.
//!
//! | option | field | default | alternative |
//! |---|---|---|---|
//! | [`DeviationSign`] | `kinematics.deviation_sign` | `dorsal_positive` | `ventral_positive` (eq 13) |
//! | [`RotationalRate`] | `aero.rotational_rate` | `wing_spin` | `effective_angle` (eq 8 with eq 14) |
//! | [`HingePlacement`] | `body.hinge_placement` | `long_axis` | `dorsal_pivot` |
//! | [`WingMassDistribution`] | `wing.mass_distribution` | `uniform_plate` | `root_tapered` |
//!
//! The numeric conventions (β, χ, x̂0, the centres of pressure, C_rot) were already fields;
//! their plausible ranges are listed by `hawkmoth sensitivity` (hawkmoth_gym/analyses/
//! sensitivity.py) and docs/conventions.md.

use crate::lanes::Lane;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Which way a kinematic set's deviation θ is positive (MODEL.md §3, the study's eq 13).
///
/// Willmott & Ellington publish θ positive *dorsal* (towards −z_sp), the code's own
/// convention. The study's eq 13, `V_vert = y θ̇ + w_sp + …` with `w_sp` positive down and
/// `V_vert` entering the effective angle as `α + atan(V_vert/V_hori)` (eq 14), only makes
/// the θ̇ term a downward velocity if θ is positive *ventral*.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DeviationSign {
    /// θ as published, positive dorsal (the code's convention) [default].
    #[default]
    DorsalPositive,
    /// θ positive ventral, as eq 13 implies: the published θ is negated.
    VentralPositive,
}

impl DeviationSign {
    /// The factor that maps the kinematic set's θ onto the code's (positive dorsal).
    pub fn factor(self) -> f64 {
        match self {
            DeviationSign::DorsalPositive => 1.0,
            DeviationSign::VentralPositive => -1.0,
        }
    }
}

/// What the rate α̇ of the rotational force (the study's eq 8,
/// `dF_rot = ρ V C_rot α̇ c dS`, `ω̂ = α̇ c / V`) is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RotationalRate {
    /// The wing's absolute angular velocity about its span, ω_y (feathering rate plus the
    /// body's and the stroke's rotation about the span) [default].
    #[default]
    WingSpin,
    /// The time derivative of the strip's *effective* angle of attack α_i of eq 14
    /// (α + atan(V_vert/V_hori)): ω_y plus the rate at which the inflow turns relative to
    /// the wing, from the strip's acceleration through the air. The body's velocity and
    /// rotation enter (centripetal and Coriolis terms, and the turning of a steady inflow
    /// in the rotating wing); the body's own accelerations (v̇ + ω×v, ω̇) and the wind's
    /// change are left out, since they would make the force depend on the acceleration it
    /// causes (see [`span_point_acceleration`]).
    EffectiveAngle,
}

/// Where the wing hinge lies (MODEL.md §1: "the wing-base pivot lies l1 = 0.27 L from the
/// centre of mass, towards the head").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HingePlacement {
    /// l1 L along the long axis, plus the dorsal offset along the long axis's dorsal
    /// normal [default].
    #[default]
    LongAxis,
    /// l1 L is the straight-line distance from the centre of mass to a pivot
    /// `hinge_dorsal_offset_mm` above the long axis (the wing base on the thorax's back):
    /// the pivot lies `√((l1 L)² − d²)` ahead along the long axis and `d` dorsal.
    DorsalPivot,
}

impl HingePlacement {
    /// The hinge (body axes, m, relative to the centre of mass, before the lateral offset)
    /// for `l1_m = l1 L` (signed, positive towards the head) and dorsal offset `dorsal_m`,
    /// with the long axis `e_long` and its dorsal normal `e_dorsal`. For
    /// [`HingePlacement::DorsalPivot`] `|dorsal_m| ≤ |l1_m|` (checked by the body's
    /// validation).
    pub fn hinge_center(
        self,
        l1_m: f64,
        dorsal_m: f64,
        e_long: &Vector3<f64>,
        e_dorsal: &Vector3<f64>,
    ) -> Vector3<f64> {
        match self {
            HingePlacement::LongAxis => l1_m * e_long + dorsal_m * e_dorsal,
            HingePlacement::DorsalPivot => {
                let along = (l1_m * l1_m - dorsal_m * dorsal_m).max(0.0).sqrt();
                along.copysign(l1_m) * e_long + dorsal_m * e_dorsal
            }
        }
    }
}

/// How a wing's mass is spread over its planform (the study gives only the mass and the
/// thickness).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WingMassDistribution {
    /// Uniform areal density (mass / area): the wing's mass moments are its area moments
    /// (mass r̂2 = 0.51) [default].
    #[default]
    UniformPlate,
    /// Areal density `σ0 (1 − r/R)^k` (`wing.mass_taper_exponent` = k > 0): heavier veins
    /// towards the root, as in real wings; k = 1 gives a mass r̂2 of 0.39, k = 0.5 of 0.44.
    RootTapered,
}

/// The inertial acceleration of the span-axis point at radius r of a wing,
/// `A + r B` (body axes, m/s²), with the body's own accelerations left out (see
/// [`RotationalRate::EffectiveAngle`]): `A = ω×(ω×h)` at the hinge `h`, and along the unit
/// span direction `e` (`ρ = r e`)
/// `B = Ω̇×e + Ω×(Ω×e) + 2 ω×(Ω×e) + ω×(ω×e)`, with ω the body's angular velocity, Ω the
/// wing's angular velocity relative to the body and Ω̇ its body-frame derivative.
pub fn span_point_acceleration<T: Lane>(
    omega_body: &Vector3<T>,
    omega_rel: &Vector3<T>,
    omega_rel_dot: &Vector3<T>,
    hinge: &Vector3<T>,
    span_dir: &Vector3<T>,
) -> (Vector3<T>, Vector3<T>) {
    let w = omega_body;
    let om = omega_rel;
    let a = w.cross(&w.cross(hinge));
    let om_e = om.cross(span_dir);
    let b = omega_rel_dot.cross(span_dir)
        + om.cross(&om_e)
        + w.cross(&om_e) * T::splat(2.0)
        + w.cross(&w.cross(span_dir));
    (a, b)
}

/// The rate of the effective angle of attack `atan2(u_z, u_x)` of a strip, rad/s, from its
/// inflow `u = (u_x, u_y, u_z)` (velocity relative to the air, wing axes, m/s), the
/// chordwise and normal components `(a_x, a_z)` of its inertial acceleration (wing axes,
/// m/s²) and the wing's absolute angular velocity `ω` (wing axes, rad/s):
/// `ω_y + (u_x a_z − u_z a_x − u_y (ω_x u_x + ω_z u_z)) / (u_x² + u_z²)`.
/// (From `d/dt u = a − ω × u` in the rotating wing axes.) `u_x² + u_z²` must be > 0.
#[inline(always)]
pub fn effective_angle_rate<T: Lane>(u: [T; 3], a_xz: [T; 2], omega: [T; 3]) -> T {
    let [ux, uy, uz] = u;
    let [ax, az] = a_xz;
    let [ox, oy, oz] = omega;
    oy + (ux * az - uz * ax - uy * (ox * ux + oz * uz)) / (ux * ux + uz * uz)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn options_read_and_write_as_snake_case_words() {
        #[derive(Serialize, Deserialize, PartialEq, Debug)]
        struct T {
            d: DeviationSign,
            r: RotationalRate,
            h: HingePlacement,
            m: WingMassDistribution,
        }
        let t: T = toml::from_str(
            "d = \"ventral_positive\"\nr = \"effective_angle\"\nh = \"dorsal_pivot\"\n\
             m = \"root_tapered\"\n",
        )
        .unwrap();
        assert_eq!(
            t,
            T {
                d: DeviationSign::VentralPositive,
                r: RotationalRate::EffectiveAngle,
                h: HingePlacement::DorsalPivot,
                m: WingMassDistribution::RootTapered,
            }
        );
        assert!(toml::from_str::<T>(
            "d = \"dorsal\"\nr = \"wing_spin\"\nh = \"long_axis\"\nm = \"uniform_plate\"\n"
        )
        .is_err());
        assert_eq!(DeviationSign::VentralPositive.factor(), -1.0);
        assert_eq!(DeviationSign::default().factor(), 1.0);
    }

    /// The dorsal pivot keeps the straight-line distance l1 L and the dorsal height; the
    /// long-axis placement keeps l1 L along the axis.
    #[test]
    fn hinge_placements_keep_their_distances() {
        let chi = 35f64.to_radians();
        let e_long = Vector3::new(chi.cos(), 0.0, -chi.sin());
        let e_dorsal = Vector3::new(-chi.sin(), 0.0, -chi.cos());
        let (l1, d) = (0.27 * 40.16e-3, 5.46e-3);
        let p = HingePlacement::DorsalPivot.hinge_center(l1, d, &e_long, &e_dorsal);
        assert!((p.norm() - l1).abs() < 1e-15);
        assert!((p.dot(&e_dorsal) - d).abs() < 1e-15);
        // ≈ 4.3 mm aft and 3.6 mm higher in body axes than the long-axis hinge
        let q = HingePlacement::LongAxis.hinge_center(l1, 0.0, &e_long, &e_dorsal);
        assert!(((q - p).x - 4.34e-3).abs() < 0.02e-3, "{}", (q - p).x);
        assert!(((q - p).z - 3.63e-3).abs() < 0.02e-3, "{}", (q - p).z);
        let q = HingePlacement::LongAxis.hinge_center(l1, d, &e_long, &e_dorsal);
        assert!((q.dot(&e_long) - l1).abs() < 1e-15);
    }

    /// The rate formula is the derivative of atan2(u_z, u_x) along u̇ = a − ω × u.
    #[test]
    fn effective_rate_is_the_derivative_of_the_inflow_angle() {
        let u = Vector3::new(2.0, 0.7, -0.9);
        let a = Vector3::new(-30.0, 11.0, 45.0);
        let w = Vector3::new(5.0, -40.0, 12.0);
        let udot = a - w.cross(&u);
        let h = 1e-7;
        let angle = |t: f64| {
            let v = u + udot * t;
            v.z.atan2(v.x)
        };
        let fd = (angle(h) - angle(-h)) / (2.0 * h);
        let rate = effective_angle_rate([u.x, u.y, u.z], [a.x, a.z], [w.x, w.y, w.z]);
        assert!((fd - rate).abs() < 1e-6, "{fd} vs {rate}");
        // pure spin in a steady inflow: the rate is ω_y
        let spin = effective_angle_rate([u.x, 0.0, u.z], [0.0, 0.0], [0.0, w.y, 0.0]);
        assert_eq!(spin, w.y);
    }
}
