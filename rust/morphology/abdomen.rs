//! The thorax–abdomen joint: where the abdomen hinges on the thorax, and
//! the mass data of the two parts the joint separates — the rigid head + thorax, and the
//! abdomen as a prescribed-motion segment (an ellipsoid rotating about the joint).
//!
//! # Joint position **\[default\]**
//!
//! The study holds the three segments together by fixed joints and gives no joint position.
//! Its segment table places the ellipsoids so that they overlap along the long axis: the
//! thorax ends `0.27 L + 7.03 mm` = 17.87 mm behind the anterior tip, the abdomen starts
//! `0.66 L − 13.55 mm` = 12.96 mm behind it (L = 40.16 mm). The default joint lies on the long
//! axis at the middle of that overlap, (12.96 + 17.87)/2 = 15.42 mm = 0.3838 L behind the
//! tip ([`AbdomenConfig::joint_from_tip_over_length`] = `None`, recomputed from the configured
//! segments), 4.97 mm behind the body centre of mass (which the table puts 0.5076 L
//! behind the tip). This is our choice;
//! `joint_from_tip_over_length` and `joint_dorsal_offset_mm` move it.
//!
//! # Joint angles
//!
//! The joint frame has the axes `(e_long, y_b, n_v)`: the long axis towards the head, the
//! body's right, and the ventral normal `n_v = e_long × y_b = (sin χ, 0, cos χ)`. The
//! abdomen's attitude relative to the thorax is `A Rz(ψ_a) Ry(θ_a) Aᵀ` (A the joint frame):
//! yaw ψ_a about the ventral normal, then pitch θ_a about the yawed lateral axis. Positive
//! pitch (right-handed about y_b) swings the abdomen tip ventrally (down, the nose-up sense);
//! positive yaw (right-handed about n_v) swings it to the left (the nose-right sense). At
//! zero angles the abdomen is where the segment table puts it.

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

use super::{field_path, parallel_axis_term, symmetrize, BodyConfig, Morphology, M_PER_MM};
use super::{SegmentConfig, KG_PER_MG};
use crate::error::{require_in_range, CoreResult};

/// Largest dorsal offset of the abdomen joint from the long axis, mm (either way).
pub const MAX_JOINT_OFFSET_MM: f64 = 100.0;

/// Where the abdomen hinges on the thorax. `Default`: on the long axis, at the middle of the
/// thorax–abdomen overlap of the segment table (see the [module docs](self)).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct AbdomenConfig {
    /// Distance of the thorax–abdomen joint behind the anterior tip, as a fraction of the
    /// body length L, in [0, 1]. Default `None` **\[default\]**: the middle of the overlap of
    /// the thorax and abdomen ellipsoids, `(c_t + rx_t + c_a − rx_a) / 2` (0.3838 L for the
    /// study's segments).
    pub joint_from_tip_over_length: Option<f64>,
    /// Offset of the joint from the long axis along the dorsal normal
    /// `e_dorsal = (−sin χ, 0, −cos χ)`, mm (finite; negative = ventral). Default 0.
    pub joint_dorsal_offset_mm: f64,
}

impl AbdomenConfig {
    /// Whether every field has its default (then the configuration TOML omits the table).
    pub fn is_default(&self) -> bool {
        *self == AbdomenConfig::default()
    }

    /// Checks the fields; errors are [`CoreError::Config`] naming `"{prefix}.{field}"`.
    pub fn validate(&self, prefix: &str) -> CoreResult<()> {
        if let Some(x) = self.joint_from_tip_over_length {
            require_in_range(
                &field_path(prefix, "joint_from_tip_over_length"),
                x,
                0.0,
                1.0,
            )?;
        }
        // within ±100 mm (twice the body's length): 1e300 passed and the run diverged
        require_in_range(
            &field_path(prefix, "joint_dorsal_offset_mm"),
            self.joint_dorsal_offset_mm,
            -MAX_JOINT_OFFSET_MM,
            MAX_JOINT_OFFSET_MM,
        )
    }

    /// The joint's distance behind the anterior tip as a fraction of L for `body`.
    pub fn joint_fraction(&self, body: &BodyConfig) -> f64 {
        self.joint_from_tip_over_length
            .unwrap_or_else(|| overlap_middle(&body.thorax, &body.abdomen, body.length_mm))
    }
}

/// The middle of the overlap of the thorax's posterior end and the abdomen's anterior end
/// along the long axis, as a fraction of L behind the tip.
fn overlap_middle(thorax: &SegmentConfig, abdomen: &SegmentConfig, length_mm: f64) -> f64 {
    let thorax_end = thorax.center_from_tip_over_length * length_mm + thorax.rx_mm;
    let abdomen_start = abdomen.center_from_tip_over_length * length_mm - abdomen.rx_mm;
    0.5 * (thorax_end + abdomen_start) / length_mm
}

/// The thorax–abdomen joint and the mass data it separates (SI, body axes, about the body
/// centre of mass O of the three segments at rest, which stays the body frame's origin).
#[derive(Clone, Debug, PartialEq)]
pub struct AbdomenGeometry {
    /// Joint position, m.
    pub joint_m: Vector3<f64>,
    /// The joint frame: columns `e_long`, `y_b`, `n_v` (see the [module docs](self)).
    pub joint_axes: Matrix3<f64>,
    /// Abdomen mass, kg.
    pub mass_kg: f64,
    /// Abdomen centre of mass relative to the joint at zero angles, m.
    pub cm_from_joint_m: Vector3<f64>,
    /// Abdomen inertia about its own centre of mass at zero angles, body axes, kg·m²:
    /// `i_t 1 + (i_l − i_t) e_long e_longᵀ`.
    pub inertia_own_kgm2: Matrix3<f64>,
    /// The abdomen's transverse moment of inertia `i_t = m (rx² + ry²)/5` about its own
    /// centre, kg·m².
    pub inertia_transverse_kgm2: f64,
    /// Its axial moment `i_l = 2 m ry²/5` about the long axis, kg·m².
    pub inertia_axial_kgm2: f64,
    /// Mass of head + thorax, kg.
    pub rigid_mass_kg: f64,
    /// First moment of head + thorax about O, kg·m (= −abdomen mass × its rest position).
    pub rigid_first_moment_kgm: Vector3<f64>,
    /// Inertia of head + thorax about O, body axes, kg·m².
    pub rigid_inertia_kgm2: Matrix3<f64>,
}

/// Inertia of a solid ellipsoid segment about its own centre, body axes, kg·m² (long
/// semi-axis along `long_axis`), as [`Morphology::new`] sums it.
fn segment_own_inertia(s: &SegmentConfig, long_axis: &Vector3<f64>) -> Matrix3<f64> {
    let (rx, ry) = (s.rx_mm * M_PER_MM, s.ry_mm * M_PER_MM);
    let mass = s.mass_mg * KG_PER_MG;
    let i_long = 0.4 * mass * ry * ry;
    let i_trans = 0.2 * mass * (rx * rx + ry * ry);
    Matrix3::identity() * i_trans + (long_axis * long_axis.transpose()) * (i_long - i_trans)
}

impl AbdomenGeometry {
    /// The joint of `config` on the body `body` whose morphology is `m`.
    pub fn new(
        config: &AbdomenConfig,
        body: &BodyConfig,
        m: &Morphology,
    ) -> CoreResult<AbdomenGeometry> {
        config.validate("abdomen")?;
        let length = m.body_length_m;
        let e_long = m.long_axis;
        let chi = m.body_angle_rad;
        let e_dorsal = Vector3::new(-chi.sin(), 0.0, -chi.cos());
        let n_v = e_long.cross(&Vector3::y());
        let joint_axes = Matrix3::from_columns(&[e_long, Vector3::y(), n_v]);
        let joint_from_tip = config.joint_fraction(body) * length;
        let joint_m = (m.body_cm_from_tip_m - joint_from_tip) * e_long
            + config.joint_dorsal_offset_mm * M_PER_MM * e_dorsal;
        let [head, thorax, abdomen] = &m.segments;
        let own = |s: &SegmentConfig| segment_own_inertia(s, &e_long);
        let rigid_inertia = own(&body.head)
            + parallel_axis_term(head.mass_kg, &head.center_body_m)
            + own(&body.thorax)
            + parallel_axis_term(thorax.mass_kg, &thorax.center_body_m);
        let (rx, ry) = (body.abdomen.rx_mm * M_PER_MM, body.abdomen.ry_mm * M_PER_MM);
        Ok(AbdomenGeometry {
            inertia_transverse_kgm2: 0.2 * abdomen.mass_kg * (rx * rx + ry * ry),
            inertia_axial_kgm2: 0.4 * abdomen.mass_kg * ry * ry,
            joint_m,
            joint_axes,
            mass_kg: abdomen.mass_kg,
            cm_from_joint_m: abdomen.center_body_m - joint_m,
            inertia_own_kgm2: symmetrize(&own(&body.abdomen)),
            rigid_mass_kg: head.mass_kg + thorax.mass_kg,
            rigid_first_moment_kgm: head.center_body_m * head.mass_kg
                + thorax.center_body_m * thorax.mass_kg,
            rigid_inertia_kgm2: symmetrize(&rigid_inertia),
        })
    }
}
