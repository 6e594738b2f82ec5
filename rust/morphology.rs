//! Morphology of the hawkmoth: the three body segments, the wing planform, the blade-element
//! strips and every mass property derived from them (MODEL.md section 1).
//!
//! Configuration structs ([`BodyConfig`], [`WingConfig`], [`SegmentConfig`]) carry the
//! study's table units in their field names (`_mm`, `_mg`, `_deg`, `_mm2`); everything derived
//! ([`Morphology`], [`WingGeometry`], [`Strip`], [`SegmentProperties`]) is SI (m, kg, rad).
//!
//! # Frames
//!
//! * **Body frame** — origin at the body centre of mass (the mass-weighted mean of the three
//!   segment centres), `x_b` forward (horizontal at the hover reference), `y_b` right,
//!   `z_b` down. The long axis (towards the head) is `e_long = (cos χ, 0, −sin χ)`, the
//!   dorsal normal `e_dorsal = (−sin χ, 0, −cos χ)`.
//! * **Stroke-plane frame**, fixed in the body: `x_sp = (cos β, 0, sin β)`, `y_sp = (0, 1, 0)`,
//!   `z_sp = (−sin β, 0, cos β)` in body components ([`Morphology::body_from_stroke_plane`]).
//! * **Wing local frame** (right wing; the left wing is its mirror image `y → −y`): origin at
//!   the hinge, `y_w` along the span from root to tip (`0..R`), `x_w` along the chord towards
//!   the leading edge, `z_w = x_w × y_w`. The feathering axis is the `y_w` axis; at span `r`
//!   the leading edge lies at `x = +x̂0 c(r)` and the trailing edge at `x = −(1 − x̂0) c(r)`.
//!
//! # Planform
//!
//! Ellington's beta-distribution chord model
//! `c(r)/c̄_S = r̂^(p−1) (1 − r̂)^(q−1) / B(p, q)`, `r̂ = r/R`, `c̄_S = S/R`, so that the area
//! is exactly `S`. The first moment `r̂1` follows from the second `r̂2` through Ellington's
//! correlation `r̂2 = 0.929 r̂1^0.732` (see [`ellington_r1_hat`]), and
//! `p = r̂1 [r̂1(1 − r̂1)/(r̂2² − r̂1²) − 1]`, `q = (1 − r̂1) [same bracket]`, which makes the
//! planform's own first and second moments of area exactly `r̂1` and `r̂2`.

use std::f64::consts::PI;

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Deserializer, Serialize};

use crate::error::{
    require_finite, require_in_range, require_non_negative, require_positive, CoreError, CoreResult,
};

/// Millimetres → metres.
const M_PER_MM: f64 = 1e-3;
/// Square millimetres → square metres.
const M2_PER_MM2: f64 = 1e-6;
/// Milligrams → kilograms.
const KG_PER_MG: f64 = 1e-6;

/// Coefficient of Ellington's (1984) correlation `r̂2 = 0.929 r̂1^0.732` between the
/// nondimensional second and first moments of wing area (dimensionless).
pub const ELLINGTON_R2_COEFFICIENT: f64 = 0.929;
/// Exponent of Ellington's (1984) correlation `r̂2 = 0.929 r̂1^0.732` (dimensionless).
pub const ELLINGTON_R2_EXPONENT: f64 = 0.732;
/// Smallest admissible beta-planform parameter `p` or `q` (dimensionless, = 2/3): below it
/// the chordwise moment `∫ c³ dr` (and thus the wing's moment of inertia about its span)
/// diverges. Any `p, q > 2/3` also gives a finite area (`p, q > 0`) and a finite `∫ c² dr`.
pub const MIN_BETA_PARAMETER: f64 = 2.0 / 3.0;
/// Largest admissible number of blade-element strips per wing.
pub const MAX_STRIPS: usize = 64;
/// Names of the three body segments, in the order of [`Morphology::segments`].
pub const SEGMENT_NAMES: [&str; 3] = ["head", "thorax", "abdomen"];

/// Joins a dotted configuration path: `field_path("body", "length_mm") == "body.length_mm"`,
/// and an empty prefix gives the bare field name.
fn field_path(prefix: &str, field: &str) -> String {
    if prefix.is_empty() {
        field.to_string()
    } else {
        format!("{prefix}.{field}")
    }
}

// ---------------------------------------------------------------------------------------
// Configuration
// ---------------------------------------------------------------------------------------

/// One body segment: a solid ellipsoid of revolution whose long semi-axis `rx` lies along
/// the body long axis.
///
/// `Default` is the study's **thorax** (rx 7.03 mm, ry 5.46 mm, centre 0.27 L, 481.98 mg);
/// [`SegmentConfig::head`], [`SegmentConfig::thorax`] and [`SegmentConfig::abdomen`] give
/// each segment of the study. Inside a [`BodyConfig`] a partially given segment is completed
/// from *that* segment's study values, not from this `Default`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SegmentConfig {
    /// Long semi-axis along the body long axis, mm (> 0).
    pub rx_mm: f64,
    /// Transverse semi-axis (ry = rz), mm (> 0).
    pub ry_mm: f64,
    /// Distance of the segment centre behind the anterior tip of the body, as a fraction of
    /// the body length L (in [0, 1]).
    pub center_from_tip_over_length: f64,
    /// Segment mass, mg (> 0).
    pub mass_mg: f64,
}

impl SegmentConfig {
    /// The study's head: rx 3.79 mm, ry 3.38 mm, centre 0.094 L behind the tip, 34.01 mg.
    pub fn head() -> Self {
        SegmentConfig {
            rx_mm: 3.79,
            ry_mm: 3.38,
            center_from_tip_over_length: 0.094,
            mass_mg: 34.01,
        }
    }

    /// The study's thorax: rx 7.03 mm, ry 5.46 mm, centre 0.27 L behind the tip, 481.98 mg.
    pub fn thorax() -> Self {
        SegmentConfig {
            rx_mm: 7.03,
            ry_mm: 5.46,
            center_from_tip_over_length: 0.27,
            mass_mg: 481.98,
        }
    }

    /// The study's abdomen: rx 13.55 mm, ry 4.96 mm, centre 0.66 L behind the tip, 843.67 mg.
    pub fn abdomen() -> Self {
        SegmentConfig {
            rx_mm: 13.55,
            ry_mm: 4.96,
            center_from_tip_over_length: 0.66,
            mass_mg: 843.67,
        }
    }

    /// Checks the segment: semi-axes and mass finite and > 0, centre position in [0, 1].
    /// Errors are [`CoreError::Config`] naming `"{prefix}.{field}"`, e.g. `"body.head.mass_mg"`.
    pub fn validate(&self, prefix: &str) -> CoreResult<()> {
        require_positive(&field_path(prefix, "rx_mm"), self.rx_mm)?;
        require_positive(&field_path(prefix, "ry_mm"), self.ry_mm)?;
        require_in_range(
            &field_path(prefix, "center_from_tip_over_length"),
            self.center_from_tip_over_length,
            0.0,
            1.0,
        )?;
        require_positive(&field_path(prefix, "mass_mg"), self.mass_mg)?;
        Ok(())
    }
}

impl Default for SegmentConfig {
    /// The study's thorax (see [`SegmentConfig::thorax`]).
    fn default() -> Self {
        SegmentConfig::thorax()
    }
}

/// A partially given segment, completed from a segment-specific default.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SegmentPatch {
    rx_mm: Option<f64>,
    ry_mm: Option<f64>,
    center_from_tip_over_length: Option<f64>,
    mass_mg: Option<f64>,
}

impl SegmentPatch {
    fn complete(self, base: SegmentConfig) -> SegmentConfig {
        SegmentConfig {
            rx_mm: self.rx_mm.unwrap_or(base.rx_mm),
            ry_mm: self.ry_mm.unwrap_or(base.ry_mm),
            center_from_tip_over_length: self
                .center_from_tip_over_length
                .unwrap_or(base.center_from_tip_over_length),
            mass_mg: self.mass_mg.unwrap_or(base.mass_mg),
        }
    }
}

fn deserialize_head<'de, D: Deserializer<'de>>(d: D) -> Result<SegmentConfig, D::Error> {
    SegmentPatch::deserialize(d).map(|p| p.complete(SegmentConfig::head()))
}

fn deserialize_thorax<'de, D: Deserializer<'de>>(d: D) -> Result<SegmentConfig, D::Error> {
    SegmentPatch::deserialize(d).map(|p| p.complete(SegmentConfig::thorax()))
}

fn deserialize_abdomen<'de, D: Deserializer<'de>>(d: D) -> Result<SegmentConfig, D::Error> {
    SegmentPatch::deserialize(d).map(|p| p.complete(SegmentConfig::abdomen()))
}

/// The body (head, thorax, abdomen rigidly joined), its attitude relative to the body frame
/// and the wing hinges. `Default` is the study's body (MODEL.md section 1).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BodyConfig {
    /// Head segment; default [`SegmentConfig::head`]. Missing keys keep the head's values.
    #[serde(deserialize_with = "deserialize_head")]
    pub head: SegmentConfig,
    /// Thorax segment; default [`SegmentConfig::thorax`]. Missing keys keep the thorax's values.
    #[serde(deserialize_with = "deserialize_thorax")]
    pub thorax: SegmentConfig,
    /// Abdomen segment; default [`SegmentConfig::abdomen`]. Missing keys keep the abdomen's
    /// values.
    #[serde(deserialize_with = "deserialize_abdomen")]
    pub abdomen: SegmentConfig,
    /// Body length L, mm (> 0); default 40.16.
    pub length_mm: f64,
    /// Body angle χ, degrees, in [−90, 90]; default 35 **\[default\]**. At hover the long axis
    /// points up-forward by χ from the body x axis.
    pub body_angle_deg: f64,
    /// Stroke-plane angle β, degrees, in [−90, 90]; default 15 **\[default\]**:
    /// `x_sp = (cos β, 0, sin β)` in body axes.
    pub stroke_plane_angle_deg: f64,
    /// Distance l1 of the wing-base pivot from the body centre of mass towards the head,
    /// along the long axis, as a fraction of L, in [−1, 1]; default 0.27.
    pub hinge_from_cm_over_length: f64,
    /// Lateral hinge offset, mm (>= 0): right hinge at +offset along `y_b`, left at −offset;
    /// default 0 **\[default\]**.
    pub hinge_lateral_offset_mm: f64,
    /// Dorsal hinge offset, mm (finite, negative = ventral), along the dorsal normal
    /// `e_dorsal` of the long axis in the symmetry plane; default 0 **\[default\]**.
    pub hinge_dorsal_offset_mm: f64,
}

impl Default for BodyConfig {
    /// The study's body: the three tabulated segments, L = 40.16 mm, χ = 35°, β = 15°,
    /// l1 = 0.27, no hinge offsets.
    fn default() -> Self {
        BodyConfig {
            head: SegmentConfig::head(),
            thorax: SegmentConfig::thorax(),
            abdomen: SegmentConfig::abdomen(),
            length_mm: 40.16,
            body_angle_deg: 35.0,
            stroke_plane_angle_deg: 15.0,
            hinge_from_cm_over_length: 0.27,
            hinge_lateral_offset_mm: 0.0,
            hinge_dorsal_offset_mm: 0.0,
        }
    }
}

impl BodyConfig {
    /// Checks every field; errors are [`CoreError::Config`] naming the dotted path under
    /// `prefix`, e.g. `"body.head.mass_mg"` or `"body.body_angle_deg"` for prefix `"body"`.
    pub fn validate(&self, prefix: &str) -> CoreResult<()> {
        self.head.validate(&field_path(prefix, "head"))?;
        self.thorax.validate(&field_path(prefix, "thorax"))?;
        self.abdomen.validate(&field_path(prefix, "abdomen"))?;
        require_positive(&field_path(prefix, "length_mm"), self.length_mm)?;
        require_in_range(
            &field_path(prefix, "body_angle_deg"),
            self.body_angle_deg,
            -90.0,
            90.0,
        )?;
        require_in_range(
            &field_path(prefix, "stroke_plane_angle_deg"),
            self.stroke_plane_angle_deg,
            -90.0,
            90.0,
        )?;
        require_in_range(
            &field_path(prefix, "hinge_from_cm_over_length"),
            self.hinge_from_cm_over_length,
            -1.0,
            1.0,
        )?;
        require_non_negative(
            &field_path(prefix, "hinge_lateral_offset_mm"),
            self.hinge_lateral_offset_mm,
        )?;
        require_finite(
            &field_path(prefix, "hinge_dorsal_offset_mm"),
            self.hinge_dorsal_offset_mm,
        )?;
        Ok(())
    }
}

/// One wing (fore- and hind-wing joined). `Default` is the study's wing (MODEL.md section 1).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WingConfig {
    /// Wing mass, mg (>= 0; 0 gives massless wings); default 48.33.
    pub mass_mg: f64,
    /// Span R from hinge to tip, mm (> 0); default 48.30.
    pub span_mm: f64,
    /// Planform area S of one wing, mm² (> 0); default 883.75.
    pub area_mm2: f64,
    /// Plate thickness t, mm (>= 0; 0 = ideal thin plate); default 0.0367.
    pub thickness_mm: f64,
    /// Nondimensional radius of the second moment of area r̂2 = r2/R, in (0, 1) and such that
    /// the beta planform has p, q > 2/3 (see [`MIN_BETA_PARAMETER`]); default 0.51.
    pub r2_hat: f64,
    /// Position x̂0 of the feathering axis behind the leading edge, as a fraction of the local
    /// chord, in [0, 1]; default 0.25 **\[default\]**.
    pub pitch_axis_x0_hat: f64,
    /// Number of equal-width blade-element strips, in 1..=64; default 5.
    pub n_strips: usize,
    /// The study's tabulated mean chord c̄, mm (> 0); default 18.09. Used only as the
    /// nondimensional length unit; the planform itself uses c̄_S = S/R (18.30 mm by default).
    pub reference_mean_chord_mm: f64,
}

impl Default for WingConfig {
    /// The study's wing: 48.33 mg, R = 48.30 mm, S = 883.75 mm², t = 0.0367 mm, r̂2 = 0.51,
    /// x̂0 = 0.25, 5 strips, c̄ = 18.09 mm.
    fn default() -> Self {
        WingConfig {
            mass_mg: 48.33,
            span_mm: 48.30,
            area_mm2: 883.75,
            thickness_mm: 0.0367,
            r2_hat: 0.51,
            pitch_axis_x0_hat: 0.25,
            n_strips: 5,
            reference_mean_chord_mm: 18.09,
        }
    }
}

impl WingConfig {
    /// Checks every field; errors are [`CoreError::Config`] naming the dotted path under
    /// `prefix`, e.g. `"wing.r2_hat"` for prefix `"wing"`. The wing mass may be 0.
    pub fn validate(&self, prefix: &str) -> CoreResult<()> {
        require_non_negative(&field_path(prefix, "mass_mg"), self.mass_mg)?;
        require_positive(&field_path(prefix, "span_mm"), self.span_mm)?;
        require_positive(&field_path(prefix, "area_mm2"), self.area_mm2)?;
        require_non_negative(&field_path(prefix, "thickness_mm"), self.thickness_mm)?;
        let r2_field = field_path(prefix, "r2_hat");
        require_positive(&r2_field, self.r2_hat)?;
        require_in_range(&r2_field, self.r2_hat, 0.0, 1.0)?;
        let (_, p, q) = beta_planform_parameters(self.r2_hat);
        if !(p.is_finite() && q.is_finite() && p > MIN_BETA_PARAMETER && q > MIN_BETA_PARAMETER) {
            return Err(CoreError::config(
                r2_field,
                format!(
                    "gives beta-planform parameters p = {p}, q = {q}; both must exceed 2/3 \
                     for a finite area and moment of inertia"
                ),
            ));
        }
        require_in_range(
            &field_path(prefix, "pitch_axis_x0_hat"),
            self.pitch_axis_x0_hat,
            0.0,
            1.0,
        )?;
        if !(1..=MAX_STRIPS).contains(&self.n_strips) {
            return Err(CoreError::config(
                field_path(prefix, "n_strips"),
                format!("must lie in 1..={MAX_STRIPS}, got {}", self.n_strips),
            ));
        }
        require_positive(
            &field_path(prefix, "reference_mean_chord_mm"),
            self.reference_mean_chord_mm,
        )?;
        Ok(())
    }
}

// ---------------------------------------------------------------------------------------
// Planform
// ---------------------------------------------------------------------------------------

/// Nondimensional first moment of area r̂1 from the second r̂2 by inverting Ellington's
/// correlation `r̂2 = 0.929 r̂1^0.732`: `r̂1 = (r̂2/0.929)^(1/0.732)` (0.441 for r̂2 = 0.51).
pub fn ellington_r1_hat(r2_hat: f64) -> f64 {
    (r2_hat / ELLINGTON_R2_COEFFICIENT).powf(1.0 / ELLINGTON_R2_EXPONENT)
}

/// `(r̂1, p, q)` of Ellington's beta planform for a given r̂2 (dimensionless):
/// `p = r̂1 [r̂1(1 − r̂1)/(r̂2² − r̂1²) − 1]`, `q = (1 − r̂1) [same bracket]`. May return
/// non-positive or non-finite p, q for unsuitable r̂2; [`WingConfig::validate`] rejects those.
pub fn beta_planform_parameters(r2_hat: f64) -> (f64, f64, f64) {
    let r1 = ellington_r1_hat(r2_hat);
    let bracket = r1 * (1.0 - r1) / (r2_hat * r2_hat - r1 * r1) - 1.0;
    (r1, r1 * bracket, (1.0 - r1) * bracket)
}

/// One blade-element strip of the right wing (SI units).
#[derive(Clone, Debug, PartialEq)]
pub struct Strip {
    /// Mid-span radius of the strip from the hinge, m: `r_i = (i + ½) R / n`.
    pub radius_m: f64,
    /// Spanwise width of the strip, m: `R / n`.
    pub width_m: f64,
    /// Exact planform area of the strip, m²: `∫ c dr` over the strip.
    pub area_m2: f64,
    /// Mean chord of the strip, m: `area / width`.
    pub chord_m: f64,
}

/// Derived geometry and mass properties of one wing, SI units, in the right wing's local
/// frame (origin at the hinge, `y_w` spanwise root → tip, `x_w` towards the leading edge,
/// `z_w = x_w × y_w`).
#[derive(Clone, Debug, PartialEq)]
pub struct WingGeometry {
    /// Wing mass, kg (>= 0).
    pub mass_kg: f64,
    /// Span R, m.
    pub span_m: f64,
    /// Planform area S, m².
    pub area_m2: f64,
    /// Feathering-axis position x̂0 behind the leading edge / local chord (dimensionless).
    pub x0_hat: f64,
    /// Beta-planform parameter p (dimensionless).
    pub beta_p: f64,
    /// Beta-planform parameter q (dimensionless).
    pub beta_q: f64,
    /// Planform mean chord c̄_S = S/R, m (18.30 mm by default); scales the chord model.
    pub planform_mean_chord_m: f64,
    /// The study's tabulated mean chord c̄, m (18.09 mm by default); the nondimensional
    /// length unit only.
    pub reference_mean_chord_m: f64,
    /// The blade-element strips, root to tip; their areas sum to S.
    pub strips: Vec<Strip>,
    /// Centre of mass (= centroid of area) of the right wing in its local axes, m:
    /// `(x_c, y_c, 0)` with `y_c = r̂1 R`, `x_c = (x̂0 − ½) ∫c² dr / S`.
    pub cm_local_m: Vector3<f64>,
    /// Inertia tensor `∫ (|ρ|² 1 − ρ ρᵀ) dm` about the wing centre of mass, right wing local
    /// axes, kg·m² (products of inertia carry the minus sign of the tensor). Includes the
    /// plate thickness (`m t²/12` on the two in-plane axes).
    pub inertia_local_kgm2: Matrix3<f64>,
}

impl WingGeometry {
    /// Builds the wing from a configuration (validated first, fields named under `"wing"`).
    pub fn new(config: &WingConfig) -> CoreResult<WingGeometry> {
        config.validate("wing")?;
        let mass = config.mass_mg * KG_PER_MG;
        let span = config.span_mm * M_PER_MM;
        let area = config.area_mm2 * M2_PER_MM2;
        let thickness = config.thickness_mm * M_PER_MM;
        let x0 = config.pitch_axis_x0_hat;
        let (_, p, q) = beta_planform_parameters(config.r2_hat);
        let mean_chord = area / span;

        // Spanwise moments of the planform (closed forms, see `planform_moments`).
        let m = PlanformMoments::new(p, q, span, mean_chord);

        // Strips of equal width with their exact areas from the incomplete beta function.
        let n = config.n_strips;
        let width = span / n as f64;
        let strips = (0..n)
            .map(|i| {
                let lo = i as f64 / n as f64;
                let hi = (i + 1) as f64 / n as f64;
                let strip_area = area * (reg_inc_beta(hi, p, q) - reg_inc_beta(lo, p, q));
                Strip {
                    radius_m: (i as f64 + 0.5) * width,
                    width_m: width,
                    area_m2: strip_area,
                    chord_m: strip_area / width,
                }
            })
            .collect();

        // Centroid (= centre of mass for uniform areal density).
        let cm = Vector3::new((x0 - 0.5) * m.c2 / area, m.r1c / area, 0.0);

        // Inertia about the hinge in local axes, per unit areal density, then scaled.
        let sigma = if area > 0.0 { mass / area } else { 0.0 };
        let chordwise_second = (x0.powi(3) + (1.0 - x0).powi(3)) / 3.0;
        let int_y2 = m.r2c; // ∫∫ y² dA
        let int_x2 = chordwise_second * m.c3; // ∫∫ x² dA
        let int_xy = (x0 - 0.5) * m.r1c2; // ∫∫ x y dA
        let plate_t = mass * thickness * thickness / 12.0;
        let ixx = sigma * int_y2 + plate_t;
        let iyy = sigma * int_x2 + plate_t;
        let izz = sigma * (int_x2 + int_y2);
        let ixy = -sigma * int_xy;
        let inertia_hinge = Matrix3::new(ixx, ixy, 0.0, ixy, iyy, 0.0, 0.0, 0.0, izz);
        let inertia_cm = inertia_hinge - parallel_axis_term(mass, &cm);

        Ok(WingGeometry {
            mass_kg: mass,
            span_m: span,
            area_m2: area,
            x0_hat: x0,
            beta_p: p,
            beta_q: q,
            planform_mean_chord_m: mean_chord,
            reference_mean_chord_m: config.reference_mean_chord_mm * M_PER_MM,
            strips,
            cm_local_m: cm,
            inertia_local_kgm2: symmetrize(&inertia_cm),
        })
    }

    /// Local chord c(r) of the planform, m, at distance `radius_m` (m) from the hinge;
    /// 0 outside `[0, R]`.
    pub fn chord_at(&self, radius_m: f64) -> f64 {
        if !(0.0..=self.span_m).contains(&radius_m) {
            return 0.0;
        }
        let r_hat = radius_m / self.span_m;
        self.planform_mean_chord_m
            * r_hat.powf(self.beta_p - 1.0)
            * (1.0 - r_hat).powf(self.beta_q - 1.0)
            / ln_beta(self.beta_p, self.beta_q).exp()
    }

    /// Nondimensional radius of the first moment of area of the planform,
    /// `r̂1 = ∫ r c dr / (S R) = p/(p + q)` (dimensionless).
    pub fn r1_hat(&self) -> f64 {
        self.beta_p / (self.beta_p + self.beta_q)
    }

    /// Nondimensional radius of the second moment of area of the planform,
    /// `r̂2 = sqrt(∫ r² c dr / (S R²)) = sqrt(p(p + 1)/((p + q)(p + q + 1)))` (dimensionless);
    /// equals the configured `r2_hat`.
    pub fn r2_hat_of_planform(&self) -> f64 {
        let (p, q) = (self.beta_p, self.beta_q);
        (p * (p + 1.0) / ((p + q) * (p + q + 1.0))).sqrt()
    }
}

/// Spanwise integrals of the beta planform over `0..R` (SI), closed forms via Beta functions:
/// `∫ r^n c dr = R^(n+1) c̄_S B(p+n, q)/B(p, q)`,
/// `∫ r^n c² dr = R^(n+1) c̄_S² B(2p−1+n, 2q−1)/B(p, q)²`,
/// `∫ c³ dr = R c̄_S³ B(3p−2, 3q−2)/B(p, q)³`.
#[derive(Clone, Copy, Debug)]
struct PlanformMoments {
    /// ∫ r c dr, m³.
    r1c: f64,
    /// ∫ r² c dr, m⁴.
    r2c: f64,
    /// ∫ c² dr, m³.
    c2: f64,
    /// ∫ r c² dr, m⁴.
    r1c2: f64,
    /// ∫ c³ dr, m⁴.
    c3: f64,
}

impl PlanformMoments {
    fn new(p: f64, q: f64, span: f64, mean_chord: f64) -> Self {
        let lb = ln_beta(p, q);
        let ratio1 = |n: f64| (ln_beta(p + n, q) - lb).exp();
        let ratio2 = |n: f64| (ln_beta(2.0 * p - 1.0 + n, 2.0 * q - 1.0) - 2.0 * lb).exp();
        let ratio3 = (ln_beta(3.0 * p - 2.0, 3.0 * q - 2.0) - 3.0 * lb).exp();
        let (r, c) = (span, mean_chord);
        PlanformMoments {
            r1c: r.powi(2) * c * ratio1(1.0),
            r2c: r.powi(3) * c * ratio1(2.0),
            c2: r * c * c * ratio2(0.0),
            r1c2: r.powi(2) * c * c * ratio2(1.0),
            c3: r * c.powi(3) * ratio3,
        }
    }
}

// ---------------------------------------------------------------------------------------
// Body and the whole insect
// ---------------------------------------------------------------------------------------

/// Derived properties of one body segment (SI).
#[derive(Clone, Debug, PartialEq)]
pub struct SegmentProperties {
    /// Segment mass, kg.
    pub mass_kg: f64,
    /// Segment centre in body axes relative to the body centre of mass, m (on the long axis).
    pub center_body_m: Vector3<f64>,
    /// Mean density `mass / (4/3 π rx ry²)`, kg/m³.
    pub density_kgm3: f64,
}

/// The whole insect's morphology in SI units, body frame (origin at the body centre of mass,
/// x forward, y right, z down).
#[derive(Clone, Debug, PartialEq)]
pub struct Morphology {
    /// Mass of head + thorax + abdomen, kg.
    pub body_mass_kg: f64,
    /// Inertia tensor of the body (three segments) about the body centre of mass, body axes,
    /// kg·m².
    pub body_inertia_kgm2: Matrix3<f64>,
    /// Distance of the body centre of mass behind the anterior tip, m.
    pub body_cm_from_tip_m: f64,
    /// Body length L, m.
    pub body_length_m: f64,
    /// Head, thorax, abdomen (order of [`SEGMENT_NAMES`]).
    pub segments: [SegmentProperties; 3],
    /// Unit vector of the body long axis towards the head, body axes:
    /// `(cos χ, 0, −sin χ)`.
    pub long_axis: Vector3<f64>,
    /// Body angle χ, rad.
    pub body_angle_rad: f64,
    /// Stroke-plane angle β, rad.
    pub stroke_plane_angle_rad: f64,
    /// Rotation taking stroke-plane components to body components; its columns are
    /// `x_sp = (cos β, 0, sin β)`, `y_sp = (0, 1, 0)`, `z_sp = (−sin β, 0, cos β)`.
    pub body_from_stroke_plane: Matrix3<f64>,
    /// Right wing hinge in body axes, m:
    /// `l1 L e_long + dorsal e_dorsal + lateral y_b`.
    pub hinge_right_m: Vector3<f64>,
    /// Left wing hinge in body axes, m: as the right one with the lateral offset negated.
    pub hinge_left_m: Vector3<f64>,
    /// Geometry and mass properties of one wing (right wing local frame).
    pub wing: WingGeometry,
    /// Body mass + 2 wing masses, kg.
    pub total_mass_kg: f64,
}

impl Morphology {
    /// Builds the morphology, validating `body` (fields under `"body"`) and `wing` (fields
    /// under `"wing"`) first.
    pub fn new(body: &BodyConfig, wing: &WingConfig) -> CoreResult<Morphology> {
        body.validate("body")?;
        wing.validate("wing")?;
        let wing_geometry = WingGeometry::new(wing)?;

        let length = body.length_mm * M_PER_MM;
        let chi = body.body_angle_deg.to_radians();
        let beta = body.stroke_plane_angle_deg.to_radians();
        let long_axis = Vector3::new(chi.cos(), 0.0, -chi.sin());
        let dorsal_axis = Vector3::new(-chi.sin(), 0.0, -chi.cos());

        let configs = [&body.head, &body.thorax, &body.abdomen];
        let masses = configs.map(|s| s.mass_mg * KG_PER_MG);
        let from_tip = configs.map(|s| s.center_from_tip_over_length * length);
        let body_mass: f64 = masses.iter().sum();
        let cm_from_tip = masses
            .iter()
            .zip(from_tip.iter())
            .map(|(m, d)| m * d)
            .sum::<f64>()
            / body_mass;

        let mut inertia = Matrix3::zeros();
        let segments = std::array::from_fn(|k| {
            let s = configs[k];
            let (rx, ry) = (s.rx_mm * M_PER_MM, s.ry_mm * M_PER_MM);
            let mass = masses[k];
            // The tip lies cm_from_tip ahead of the CM along the long axis.
            let center = (cm_from_tip - from_tip[k]) * long_axis;
            let i_long = 0.4 * mass * ry * ry;
            let i_trans = 0.2 * mass * (rx * rx + ry * ry);
            let own = Matrix3::identity() * i_trans
                + (long_axis * long_axis.transpose()) * (i_long - i_trans);
            inertia += own + parallel_axis_term(mass, &center);
            SegmentProperties {
                mass_kg: mass,
                center_body_m: center,
                density_kgm3: mass / (4.0 / 3.0 * PI * rx * ry * ry),
            }
        });

        let body_from_stroke_plane = Matrix3::new(
            beta.cos(),
            0.0,
            -beta.sin(),
            0.0,
            1.0,
            0.0,
            beta.sin(),
            0.0,
            beta.cos(),
        );

        let y_b = Vector3::y();
        let hinge_center = body.hinge_from_cm_over_length * length * long_axis
            + body.hinge_dorsal_offset_mm * M_PER_MM * dorsal_axis;
        let lateral = body.hinge_lateral_offset_mm * M_PER_MM;

        let total_mass = body_mass + 2.0 * wing_geometry.mass_kg;
        Ok(Morphology {
            body_mass_kg: body_mass,
            body_inertia_kgm2: symmetrize(&inertia),
            body_cm_from_tip_m: cm_from_tip,
            body_length_m: length,
            segments,
            long_axis,
            body_angle_rad: chi,
            stroke_plane_angle_rad: beta,
            body_from_stroke_plane,
            hinge_right_m: hinge_center + lateral * y_b,
            hinge_left_m: hinge_center - lateral * y_b,
            wing: wing_geometry,
            total_mass_kg: total_mass,
        })
    }

    /// Weight of the whole insect (body + 2 wings), N, for gravity `g` in m/s².
    pub fn weight_n(&self, g: f64) -> f64 {
        self.total_mass_kg * g
    }
}

/// Parallel-axis term `m (|d|² 1 − d dᵀ)` that moves an inertia tensor from the centre of
/// mass to a point at `−d` from it (kg·m²).
fn parallel_axis_term(mass: f64, d: &Vector3<f64>) -> Matrix3<f64> {
    (Matrix3::identity() * d.norm_squared() - d * d.transpose()) * mass
}

/// Exactly symmetric part of a matrix (removes rounding asymmetry).
fn symmetrize(m: &Matrix3<f64>) -> Matrix3<f64> {
    (m + m.transpose()) * 0.5
}

// ---------------------------------------------------------------------------------------
// Special functions
// ---------------------------------------------------------------------------------------

/// ln Γ(x) for x > 0 (Lanczos approximation, g = 7, 9 terms, relative error ~1e-15),
/// with the reflection formula below x = 0.5.
fn ln_gamma(x: f64) -> f64 {
    const G: f64 = 7.0;
    const COEFFS: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        // Γ(x) Γ(1 − x) = π / sin(π x)
        return (PI / (PI * x).sin().abs()).ln() - ln_gamma(1.0 - x);
    }
    let z = x - 1.0;
    let series = COEFFS[1..]
        .iter()
        .enumerate()
        .fold(COEFFS[0], |acc, (i, c)| acc + c / (z + (i + 1) as f64));
    let t = z + G + 0.5;
    0.5 * (2.0 * PI).ln() + (z + 0.5) * t.ln() - t + series.ln()
}

/// ln B(a, b) = ln Γ(a) + ln Γ(b) − ln Γ(a + b), for a, b > 0.
fn ln_beta(a: f64, b: f64) -> f64 {
    ln_gamma(a) + ln_gamma(b) - ln_gamma(a + b)
}

/// Regularized incomplete beta function I_x(a, b) for a, b > 0; 0 for x <= 0, 1 for x >= 1.
/// Continued fraction evaluated with the modified Lentz method, on the side of the symmetry
/// `I_x(a, b) = 1 − I_{1−x}(b, a)` where it converges fast.
fn reg_inc_beta(x: f64, a: f64, b: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    if x >= 1.0 {
        return 1.0;
    }
    if x > (a + 1.0) / (a + b + 2.0) {
        return 1.0 - reg_inc_beta(1.0 - x, b, a);
    }
    let front = (a * x.ln() + b * (1.0 - x).ln() - ln_beta(a, b)).exp() / a;
    front / inc_beta_continued_fraction(x, a, b)
}

/// The continued fraction `1 + d1/(1 + d2/(1 + …))` of the incomplete beta function, with
/// `d_{2m+1} = −(a+m)(a+b+m) x / ((a+2m)(a+2m+1))`, `d_{2m} = m(b−m) x / ((a+2m−1)(a+2m))`.
fn inc_beta_continued_fraction(x: f64, a: f64, b: f64) -> f64 {
    const TINY: f64 = 1e-300;
    const EPS: f64 = 1e-16;
    const MAX_TERMS: usize = 1000;
    let mut f = 1.0;
    let mut c = 1.0;
    let mut d = 0.0;
    for j in 1..=MAX_TERMS {
        let m = (j / 2) as f64;
        let coeff = if j % 2 == 1 {
            -(a + m) * (a + b + m) * x / ((a + 2.0 * m) * (a + 2.0 * m + 1.0))
        } else {
            m * (b - m) * x / ((a + 2.0 * m - 1.0) * (a + 2.0 * m))
        };
        d = 1.0 + coeff * d;
        if d.abs() < TINY {
            d = TINY;
        }
        c = 1.0 + coeff / c;
        if c.abs() < TINY {
            c = TINY;
        }
        d = 1.0 / d;
        let delta = c * d;
        f *= delta;
        if (delta - 1.0).abs() < EPS {
            break;
        }
    }
    f
}

#[cfg(test)]
mod tests {
    use super::*;

    // ---------------------------------------------------------------- test helpers

    /// Tanh-sinh quadrature of `f` over [0, 1]; `f` receives `(t, 1 − t)` computed without
    /// cancellation, so algebraic endpoint singularities are integrated accurately.
    fn tanh_sinh<F: Fn(f64, f64) -> f64>(f: F) -> f64 {
        let h = 1.0 / 64.0;
        let n = (4.5 / h) as i64;
        let mut sum = 0.0;
        for k in -n..=n {
            let s = k as f64 * h;
            let u = PI * s.sinh();
            let t = 1.0 / (1.0 + (-u).exp());
            let one_minus_t = 1.0 / (1.0 + u.exp());
            if t == 0.0 || one_minus_t == 0.0 {
                continue;
            }
            let w = PI * s.cosh() * t * one_minus_t;
            sum += f(t, one_minus_t) * w;
        }
        sum * h
    }

    /// Tanh-sinh quadrature of `f(x)` over [a, b].
    fn tanh_sinh_on<F: Fn(f64) -> f64>(a: f64, b: f64, f: F) -> f64 {
        (b - a) * tanh_sinh(|t, _| f(a + (b - a) * t))
    }

    fn rel(a: f64, b: f64) -> f64 {
        (a - b).abs() / b.abs().max(1e-300)
    }

    fn study() -> Morphology {
        Morphology::new(&BodyConfig::default(), &WingConfig::default()).unwrap()
    }

    fn assert_config_field<T: std::fmt::Debug>(result: CoreResult<T>, expected: &str) {
        match result {
            Err(CoreError::Config { field, reason }) => {
                assert_eq!(field, expected, "wrong field (reason: {reason})")
            }
            other => panic!("expected a Config error on {expected}, got {other:?}"),
        }
    }

    fn assert_spd_and_triangle(i: &Matrix3<f64>, what: &str) {
        let scale = i.norm();
        assert!(
            (i - i.transpose()).norm() <= 1e-14 * scale,
            "{what} not symmetric"
        );
        let mut ev: Vec<f64> = i.symmetric_eigen().eigenvalues.iter().copied().collect();
        ev.sort_by(|a, b| a.partial_cmp(b).unwrap());
        assert!(ev[0] > 0.0, "{what} not positive definite: {ev:?}");
        // Triangle inequality: the two smaller principal moments sum to at least the largest.
        assert!(
            ev[0] + ev[1] >= ev[2] * (1.0 - 1e-12),
            "{what} violates the triangle inequality: {ev:?}"
        );
    }

    fn assert_rotation(r: &Matrix3<f64>) {
        assert!((r.transpose() * r - Matrix3::identity()).norm() < 1e-14);
        assert!((r.determinant() - 1.0).abs() < 1e-14);
    }

    // ---------------------------------------------------------------- special functions

    #[test]
    fn ln_gamma_matches_known_values() {
        let sqrt_pi = PI.sqrt();
        assert!(rel(ln_gamma(0.5).exp(), sqrt_pi) < 1e-14);
        assert!(rel(ln_gamma(1.5).exp(), 0.5 * sqrt_pi) < 1e-14);
        assert!(ln_gamma(1.0).abs() < 1e-14 && ln_gamma(2.0).abs() < 1e-14);
        let mut factorial = 1.0;
        for n in 1..20 {
            factorial *= n as f64; // n!
            assert!(
                rel(ln_gamma(n as f64 + 1.0), factorial.ln()) < 1e-13,
                "n = {n}"
            );
        }
        // Γ(0.25) = 3.6256099082219083119 (to 20 digits).
        assert!(rel(ln_gamma(0.25).exp(), 3.625_609_908_221_908) < 1e-13);
    }

    #[test]
    fn beta_function_matches_quadrature() {
        for &(a, b) in &[(1.2, 1.5), (0.7, 0.8), (2.5, 3.1), (0.4, 1.9), (1.0, 1.0)] {
            let quad = tanh_sinh(|t, s| t.powf(a - 1.0) * s.powf(b - 1.0));
            assert!(
                rel(ln_beta(a, b).exp(), quad) < 1e-10,
                "B({a},{b}) = {} vs {quad}",
                ln_beta(a, b).exp()
            );
        }
        assert!(rel(ln_beta(2.0, 3.0).exp(), 1.0 / 12.0) < 1e-14);
    }

    #[test]
    fn incomplete_beta_exact_cases_and_symmetry() {
        for &x in &[1e-6f64, 0.05, 0.3, 0.5, 0.77, 0.999] {
            assert!(rel(reg_inc_beta(x, 1.0, 1.0), x) < 1e-13);
            assert!(rel(reg_inc_beta(x, 2.7, 1.0), x.powf(2.7)) < 1e-12);
            assert!(rel(reg_inc_beta(x, 1.0, 3.3), -(3.3 * (-x).ln_1p()).exp_m1()) < 1e-12);
            assert!(rel(reg_inc_beta(x, 2.0, 2.0), x * x * (3.0 - 2.0 * x)) < 1e-12);
            for &(a, b) in &[(1.21, 1.54), (0.7, 2.2), (5.0, 0.9)] {
                let lhs = reg_inc_beta(x, a, b);
                let rhs = 1.0 - reg_inc_beta(1.0 - x, b, a);
                assert!((lhs - rhs).abs() < 1e-14, "symmetry at x={x}, a={a}, b={b}");
            }
        }
        for &a in &[0.6, 1.3, 4.0] {
            assert!((reg_inc_beta(0.5, a, a) - 0.5).abs() < 1e-14);
        }
        assert_eq!(reg_inc_beta(0.0, 1.2, 1.5), 0.0);
        assert_eq!(reg_inc_beta(1.0, 1.2, 1.5), 1.0);
    }

    #[test]
    fn incomplete_beta_matches_quadrature() {
        for &(a, b) in &[(1.21, 1.54), (0.7, 0.8), (2.5, 3.1), (0.4, 1.9), (8.0, 2.0)] {
            let b_ab = tanh_sinh(|t, s| t.powf(a - 1.0) * s.powf(b - 1.0));
            for &x in &[0.01f64, 0.2, 0.4, 0.6, 0.8, 0.95] {
                // ∫_0^x t^(a−1)(1−t)^(b−1) dt with t = x u, 1 − t = (1 − x) + x (1 − u).
                let quad = x.powf(a)
                    * tanh_sinh(|u, v| u.powf(a - 1.0) * ((1.0 - x) + x * v).powf(b - 1.0));
                let exact = quad / b_ab;
                let got = reg_inc_beta(x, a, b);
                assert!(
                    (got - exact).abs() < 1e-11,
                    "I_{x}({a},{b}) = {got} vs quadrature {exact}"
                );
            }
        }
    }

    // ---------------------------------------------------------------- body

    #[test]
    fn segment_masses_and_densities_match_table() {
        let m = study();
        let table_mass_mg = [34.01, 481.98, 843.67];
        let table_density = [187.45, 550.00, 605.00];
        for k in 0..3 {
            let seg = &m.segments[k];
            assert!(rel(seg.mass_kg, table_mass_mg[k] * 1e-6) < 1e-12);
            let err = rel(seg.density_kgm3, table_density[k]);
            println!(
                "{}: density {:.2} kg/m^3 (table {:.2}, {:.3} %)",
                SEGMENT_NAMES[k],
                seg.density_kgm3,
                table_density[k],
                100.0 * err
            );
            assert!(err < 3e-3, "{} density off by {err}", SEGMENT_NAMES[k]);
        }
        // The table's body mass is 1359.67 mg; its segments sum to 1359.66 mg.
        assert!((m.body_mass_kg * 1e6 - 1359.67).abs() < 0.015);
    }

    #[test]
    fn body_centre_of_mass_near_0_51_length() {
        let m = study();
        let l_over_length = m.body_cm_from_tip_m / m.body_length_m;
        println!("body CM at {l_over_length:.5} L behind the tip (study: 0.51 L)");
        assert!(rel(l_over_length, 0.51) < 6e-3);
        // Origin at the body CM: the mass-weighted segment centres cancel.
        let moment: Vector3<f64> = m.segments.iter().map(|s| s.center_body_m * s.mass_kg).sum();
        assert!(moment.norm() < 1e-18);
        // Head ahead of (and above) the CM, abdomen behind (and below).
        assert!(m.segments[0].center_body_m.x > 0.0 && m.segments[0].center_body_m.z < 0.0);
        assert!(m.segments[2].center_body_m.x < 0.0 && m.segments[2].center_body_m.z > 0.0);
        // Anterior tip at cm_from_tip along the long axis: head centre 0.094 L behind it.
        let head_from_tip = m.body_cm_from_tip_m - m.segments[0].center_body_m.dot(&m.long_axis);
        assert!(rel(head_from_tip, 0.094 * m.body_length_m) < 1e-12);
    }

    #[test]
    fn total_mass_and_weight() {
        let m = study();
        println!(
            "total mass {:.4} mg, weight {:.6} N",
            m.total_mass_kg * 1e6,
            m.weight_n(9.80665)
        );
        assert!(rel(m.total_mass_kg, m.body_mass_kg + 2.0 * m.wing.mass_kg) < 1e-15);
        // 1456.33 mg in the study (its segments sum to 0.01 mg less).
        assert!((m.total_mass_kg * 1e6 - 1456.33).abs() < 0.015);
        assert!(rel(m.weight_n(9.80665), 0.01428) < 1e-3);
    }

    #[test]
    fn body_inertia_physics() {
        let m = study();
        let i = m.body_inertia_kgm2;
        println!("body inertia about the body CM, body axes (kg m^2):\n{i:.6e}");
        assert_spd_and_triangle(&i, "body inertia");
        // All segments are axisymmetric about the long axis and centred on it: the long axis
        // is a principal axis, with moment Σ (2/5) m ry².
        let configs = [
            SegmentConfig::head(),
            SegmentConfig::thorax(),
            SegmentConfig::abdomen(),
        ];
        let i_long: f64 = configs
            .iter()
            .map(|s| 0.4 * s.mass_mg * 1e-6 * (s.ry_mm * 1e-3).powi(2))
            .sum();
        let e = m.long_axis;
        assert!((i * e - e * i_long).norm() < 1e-12 * i.norm());
        // y_b is a principal axis (symmetry plane), equal to the transverse moment about e_dorsal.
        let iy = i[(1, 1)];
        assert!(i[(0, 1)].abs() < 1e-20 && i[(1, 2)].abs() < 1e-20);
        let e_dorsal = Vector3::new(-m.body_angle_rad.sin(), 0.0, -m.body_angle_rad.cos());
        assert!(rel(e_dorsal.dot(&(i * e_dorsal)), iy) < 1e-12);
        // Transverse moment from its definition: Σ [(1/5) m (rx² + ry²) + m d²].
        let i_trans: f64 = configs
            .iter()
            .zip(m.segments.iter())
            .map(|(s, p)| {
                let (rx, ry) = (s.rx_mm * 1e-3, s.ry_mm * 1e-3);
                0.2 * p.mass_kg * (rx * rx + ry * ry) + p.mass_kg * p.center_body_m.norm_squared()
            })
            .sum();
        assert!(rel(iy, i_trans) < 1e-12);
        println!("I_long = {i_long:.6e}, I_trans = {i_trans:.6e} kg m^2");
        // At χ = 0 the tensor is diagonal with the long axis along x_b.
        let level = BodyConfig {
            body_angle_deg: 0.0,
            ..BodyConfig::default()
        };
        let m0 = Morphology::new(&level, &WingConfig::default()).unwrap();
        let i0 = m0.body_inertia_kgm2;
        assert!(i0[(0, 2)].abs() < 1e-15 * i0.norm());
        assert!(rel(i0[(0, 0)], i_long) < 1e-12 && rel(i0[(2, 2)], i_trans) < 1e-12);
    }

    #[test]
    fn frames_and_rotations() {
        let m = study();
        let chi = 35f64.to_radians();
        let beta = 15f64.to_radians();
        assert!(rel(m.body_angle_rad, chi) < 1e-15 && rel(m.stroke_plane_angle_rad, beta) < 1e-15);
        let r = m.body_from_stroke_plane;
        assert_rotation(&r);
        let x_sp = r.column(0).into_owned();
        let z_sp = r.column(2).into_owned();
        assert!((x_sp - Vector3::new(beta.cos(), 0.0, beta.sin())).norm() < 1e-15);
        assert!((z_sp - Vector3::new(-beta.sin(), 0.0, beta.cos())).norm() < 1e-15);
        assert!((r.column(1) - Vector3::y()).norm() < 1e-15);
        // Long axis: unit, up-forward (z down) by χ from x_b.
        let e = m.long_axis;
        assert!((e.norm() - 1.0).abs() < 1e-15);
        assert!(e.x > 0.0 && e.z < 0.0);
        assert!((e.z.atan2(e.x) + chi).abs() < 1e-14);
        // Body axes × long/dorsal frame is a proper rotation too.
        let e_dorsal = Vector3::new(-chi.sin(), 0.0, -chi.cos());
        assert!(e.dot(&e_dorsal).abs() < 1e-15 && e_dorsal.z < 0.0);
        assert!((e.cross(&Vector3::y()) + e_dorsal).norm() < 1e-15);
        assert_rotation(&Matrix3::from_columns(&[e, Vector3::y(), -e_dorsal]));
        for angle in [-90.0, -20.0, 0.0, 33.0, 90.0] {
            let body = BodyConfig {
                stroke_plane_angle_deg: angle,
                body_angle_deg: angle,
                ..BodyConfig::default()
            };
            let mm = Morphology::new(&body, &WingConfig::default()).unwrap();
            assert_rotation(&mm.body_from_stroke_plane);
        }
    }

    #[test]
    fn hinge_positions() {
        let m = study();
        let expected = 0.27 * 40.16e-3 * m.long_axis;
        assert!((m.hinge_right_m - expected).norm() < 1e-15);
        assert_eq!(m.hinge_right_m, m.hinge_left_m);
        let body = BodyConfig {
            hinge_lateral_offset_mm: 2.0,
            hinge_dorsal_offset_mm: 1.5,
            ..BodyConfig::default()
        };
        let mo = Morphology::new(&body, &WingConfig::default()).unwrap();
        let chi = mo.body_angle_rad;
        let dorsal = Vector3::new(-chi.sin(), 0.0, -chi.cos());
        let r = mo.hinge_right_m;
        let l = mo.hinge_left_m;
        assert!((r.y - 2e-3).abs() < 1e-15 && (l.y + 2e-3).abs() < 1e-15);
        assert!((r.x - l.x).abs() < 1e-18 && (r.z - l.z).abs() < 1e-18);
        assert!(((r - expected).dot(&dorsal) - 1.5e-3).abs() < 1e-15);
        assert!((r - expected).dot(&mo.long_axis).abs() < 1e-15);
        // Dorsal offset moves the hinge upward (z_b down).
        assert!(r.z < expected.z);
    }

    // ---------------------------------------------------------------- wing planform

    #[test]
    fn planform_parameters() {
        let w = study().wing;
        let (r1, p, q) = beta_planform_parameters(0.51);
        println!("r1_hat = {r1:.5}, p = {p:.5}, q = {q:.5}");
        assert!((r1 - 0.441).abs() < 5e-4, "r1_hat = {r1}");
        // Ellington's correlation holds in its stated direction.
        assert!(
            rel(
                ELLINGTON_R2_COEFFICIENT * r1.powf(ELLINGTON_R2_EXPONENT),
                0.51
            ) < 1e-14
        );
        assert!(rel(w.beta_p, p) < 1e-15 && rel(w.beta_q, q) < 1e-15);
        assert!(rel(w.r1_hat(), r1) < 1e-13);
        assert!(rel(w.r2_hat_of_planform(), 0.51) < 1e-13);
        assert!(rel(w.planform_mean_chord_m, 883.75 / 48.30 * 1e-3) < 1e-14);
        assert!(rel(w.reference_mean_chord_m, 18.09e-3) < 1e-14);
        println!(
            "c_S = {:.4} mm, reference c = {:.2} mm",
            w.planform_mean_chord_m * 1e3,
            w.reference_mean_chord_m * 1e3
        );
    }

    #[test]
    fn planform_area_and_moments_by_quadrature() {
        let w = study().wing;
        let span = w.span_m;
        let area = tanh_sinh_on(0.0, span, |r| w.chord_at(r));
        assert!(rel(area, w.area_m2) < 1e-10, "area {area} vs {}", w.area_m2);
        let r1 = tanh_sinh_on(0.0, span, |r| r * w.chord_at(r)) / (area * span);
        let r2 = (tanh_sinh_on(0.0, span, |r| r * r * w.chord_at(r)) / (area * span * span)).sqrt();
        println!("planform by quadrature: r1_hat = {r1:.6}, r2_hat = {r2:.6}");
        assert!(rel(r1, w.r1_hat()) < 1e-9);
        assert!(rel(r2, 0.51) < 1e-9);
        assert_eq!(w.chord_at(-1e-3), 0.0);
        assert_eq!(w.chord_at(span * 1.01), 0.0);
        assert_eq!(w.chord_at(0.0), 0.0); // p > 1: pointed root
        assert_eq!(w.chord_at(span), 0.0); // q > 1: pointed tip
    }

    #[test]
    fn closed_form_moments_match_quadrature() {
        // Planforms with p, q on both sides of 1 (pointed and blunt ends).
        for &r2_hat in &[0.51, 0.45, 0.58, 0.62] {
            let (_, p, q) = beta_planform_parameters(r2_hat);
            let (span, chord) = (0.05, 0.02);
            let mom = PlanformMoments::new(p, q, span, chord);
            // Independent: the normalization B(p, q) itself by quadrature.
            let b = tanh_sinh(|t, s| t.powf(p - 1.0) * s.powf(q - 1.0));
            let shape = |t: f64, s: f64| chord * t.powf(p - 1.0) * s.powf(q - 1.0) / b;
            let quad = |n: i32, k: i32| {
                span.powi(n + 1) * tanh_sinh(|t, s| t.powi(n) * shape(t, s).powi(k))
            };
            let pairs = [
                ("int r c", mom.r1c, quad(1, 1)),
                ("int r^2 c", mom.r2c, quad(2, 1)),
                ("int c^2", mom.c2, quad(0, 2)),
                ("int r c^2", mom.r1c2, quad(1, 2)),
                ("int c^3", mom.c3, quad(0, 3)),
            ];
            for (name, closed, numeric) in pairs {
                assert!(
                    rel(closed, numeric) < 1e-6,
                    "r2_hat {r2_hat} (p {p}, q {q}): {name} closed {closed} vs quadrature {numeric}"
                );
            }
        }
    }

    #[test]
    fn strips_partition_the_planform() {
        let w = study().wing;
        let n = w.strips.len();
        assert_eq!(n, 5);
        let total: f64 = w.strips.iter().map(|s| s.area_m2).sum();
        assert!(rel(total, w.area_m2) < 1e-14);
        for (i, s) in w.strips.iter().enumerate() {
            let lo = i as f64 * w.span_m / n as f64;
            let hi = lo + w.span_m / n as f64;
            let quad = tanh_sinh_on(lo, hi, |r| w.chord_at(r));
            println!(
                "strip {i}: r = {:.3} mm, width {:.3} mm, area {:.4} mm^2, chord {:.4} mm",
                s.radius_m * 1e3,
                s.width_m * 1e3,
                s.area_m2 * 1e6,
                s.chord_m * 1e3
            );
            assert!(
                rel(s.area_m2, quad) < 1e-9,
                "strip {i}: {} vs {quad}",
                s.area_m2
            );
            assert!(rel(s.radius_m, 0.5 * (lo + hi)) < 1e-14);
            assert!(rel(s.width_m, hi - lo) < 1e-12);
            assert!(rel(s.chord_m * s.width_m, s.area_m2) < 1e-14);
            assert!(s.area_m2 > 0.0);
        }
        // Other strip counts also partition S exactly.
        for n_strips in [1, 2, 7, 64] {
            let cfg = WingConfig {
                n_strips,
                ..WingConfig::default()
            };
            let wg = WingGeometry::new(&cfg).unwrap();
            let sum: f64 = wg.strips.iter().map(|s| s.area_m2).sum();
            assert_eq!(wg.strips.len(), n_strips);
            assert!(rel(sum, wg.area_m2) < 1e-13);
        }
        let one = WingGeometry::new(&WingConfig {
            n_strips: 1,
            ..WingConfig::default()
        })
        .unwrap();
        assert!(rel(one.strips[0].chord_m, one.planform_mean_chord_m) < 1e-13);
    }

    // ---------------------------------------------------------------- wing mass properties

    /// Independent 2-D quadrature of the wing's centre of mass and inertia tensor about the
    /// hinge: tanh-sinh along the span, 3-point Gauss–Legendre (exact for the quadratic
    /// integrand) along the chord.
    fn wing_by_quadrature(cfg: &WingConfig) -> (Vector3<f64>, Matrix3<f64>) {
        let (_, p, q) = beta_planform_parameters(cfg.r2_hat);
        let span = cfg.span_mm * 1e-3;
        let area = cfg.area_mm2 * 1e-6;
        let mass = cfg.mass_mg * 1e-6;
        let t = cfg.thickness_mm * 1e-3;
        let x0 = cfg.pitch_axis_x0_hat;
        let b = tanh_sinh(|u, v| u.powf(p - 1.0) * v.powf(q - 1.0));
        let sigma = mass / area;
        let gauss = [
            (-(0.6f64.sqrt()), 5.0 / 9.0),
            (0.0, 8.0 / 9.0),
            (0.6f64.sqrt(), 5.0 / 9.0),
        ];
        let integrate = |k: usize| {
            // k = 0: first moments (3), k = 1: inertia entries (9), packed as a 3x3 matrix.
            let mut out = Matrix3::zeros();
            for (row, col) in (0..3).flat_map(|r| (0..3).map(move |c| (r, c))) {
                out[(row, col)] = span
                    * tanh_sinh(|u, v| {
                        let c = area / span * u.powf(p - 1.0) * v.powf(q - 1.0) / b;
                        let y = u * span;
                        let (x_te, x_le) = (-(1.0 - x0) * c, x0 * c);
                        let (mid, half) = (0.5 * (x_le + x_te), 0.5 * (x_le - x_te));
                        gauss
                            .iter()
                            .map(|&(g, wgt)| {
                                let rho = Vector3::new(mid + half * g, y, 0.0);
                                let value = if k == 0 {
                                    if col == 0 {
                                        rho[row]
                                    } else {
                                        0.0
                                    }
                                } else {
                                    let delta = if row == col { 1.0 } else { 0.0 };
                                    rho.norm_squared() * delta - rho[row] * rho[col]
                                };
                                value * wgt * half
                            })
                            .sum::<f64>()
                    });
            }
            out
        };
        let first = integrate(0);
        let cm = first.column(0) / area;
        let mut i_hinge = integrate(1) * sigma;
        i_hinge[(0, 0)] += mass * t * t / 12.0;
        i_hinge[(1, 1)] += mass * t * t / 12.0;
        let i_cm = i_hinge - (Matrix3::identity() * cm.norm_squared() - cm * cm.transpose()) * mass;
        (cm, i_cm)
    }

    #[test]
    fn wing_mass_properties_match_quadrature() {
        for cfg in [
            WingConfig::default(),
            WingConfig {
                pitch_axis_x0_hat: 0.5,
                r2_hat: 0.58,
                thickness_mm: 0.5,
                ..WingConfig::default()
            },
            WingConfig {
                pitch_axis_x0_hat: 0.0,
                r2_hat: 0.45,
                ..WingConfig::default()
            },
        ] {
            let w = WingGeometry::new(&cfg).unwrap();
            let (cm, inertia) = wing_by_quadrature(&cfg);
            assert!(
                (w.cm_local_m - cm).norm() < 1e-6 * cm.norm(),
                "cm {:?} vs {cm:?}",
                w.cm_local_m
            );
            let diff = (w.inertia_local_kgm2 - inertia).norm();
            assert!(
                diff < 1e-6 * inertia.norm(),
                "inertia\n{}\nvs quadrature\n{inertia}",
                w.inertia_local_kgm2
            );
        }
    }

    #[test]
    fn wing_centre_of_mass_and_inertia() {
        let w = study().wing;
        let cm = w.cm_local_m;
        let i = w.inertia_local_kgm2;
        println!("wing CM (local, mm): {:.5?}", (cm * 1e3).as_slice());
        println!("wing inertia about its CM, local axes (kg m^2):\n{i:.6e}");
        assert!(rel(cm.y, w.r1_hat() * w.span_m) < 1e-13);
        assert!(
            cm.x < 0.0,
            "CM must lie behind the feathering axis for x0_hat < 1/2"
        );
        assert_eq!(cm.z, 0.0);
        assert_spd_and_triangle(&i, "wing inertia");
        // Plate lies in z = 0: no xz / yz products; perpendicular-axis theorem up to the
        // thickness terms.
        assert!(i[(0, 2)] == 0.0 && i[(1, 2)] == 0.0);
        let thick = w.mass_kg * (0.0367e-3f64).powi(2) / 12.0;
        assert!(rel(i[(2, 2)], i[(0, 0)] + i[(1, 1)] - 2.0 * thick) < 1e-12);
        // Span (48 mm) longer than chord (18 mm): I_xx (about the chordwise axis) well above
        // I_yy (about the spanwise axis).
        assert!(i[(0, 0)] > 3.0 * i[(1, 1)]);
        // Mid-chord feathering axis: CM on it, no xy product.
        let mid = WingGeometry::new(&WingConfig {
            pitch_axis_x0_hat: 0.5,
            ..WingConfig::default()
        })
        .unwrap();
        assert!(mid.cm_local_m.x.abs() < 1e-18);
        assert!(mid.inertia_local_kgm2[(0, 1)].abs() < 1e-20);
        // Moving the feathering axis shears each chord section along x by (x0 − ½) c(r):
        // the spanwise mass distribution, hence I_xx about the CM, is unchanged, while the
        // chordwise spread about the CM (I_yy) grows with the shear (x0 = 1/4 vs 1/2).
        let mi = mid.inertia_local_kgm2;
        assert!(rel(mi[(0, 0)], i[(0, 0)]) < 1e-12);
        assert!(i[(1, 1)] > mi[(1, 1)] * (1.0 + 1e-3));
        // Inertia scales linearly with mass.
        let heavy = WingGeometry::new(&WingConfig {
            mass_mg: 2.0 * 48.33,
            ..WingConfig::default()
        })
        .unwrap();
        assert!((heavy.inertia_local_kgm2 - i * 2.0).norm() < 1e-13 * i.norm());
    }

    #[test]
    fn massless_wing_has_zero_inertia() {
        let cfg = WingConfig {
            mass_mg: 0.0,
            ..WingConfig::default()
        };
        let m = Morphology::new(&BodyConfig::default(), &cfg).unwrap();
        assert_eq!(m.wing.mass_kg, 0.0);
        assert_eq!(m.wing.inertia_local_kgm2, Matrix3::zeros());
        assert_eq!(m.total_mass_kg, m.body_mass_kg);
        // Geometry is unaffected by the mass.
        let s = study();
        assert_eq!(m.wing.strips, s.wing.strips);
        assert_eq!(m.wing.cm_local_m, s.wing.cm_local_m);
    }

    // ---------------------------------------------------------------- validation

    #[test]
    fn defaults_validate() {
        BodyConfig::default().validate("body").unwrap();
        WingConfig::default().validate("wing").unwrap();
        SegmentConfig::default().validate("s").unwrap();
    }

    #[test]
    fn validation_names_the_field() {
        let wing = WingConfig::default();
        let mut body = BodyConfig::default();
        body.head.mass_mg = -1.0;
        assert_config_field(Morphology::new(&body, &wing), "body.head.mass_mg");
        assert_config_field(body.validate(""), "head.mass_mg");

        let cases: Vec<(BodyConfig, &str)> = vec![
            (
                BodyConfig {
                    length_mm: 0.0,
                    ..BodyConfig::default()
                },
                "body.length_mm",
            ),
            (
                BodyConfig {
                    body_angle_deg: f64::NAN,
                    ..BodyConfig::default()
                },
                "body.body_angle_deg",
            ),
            (
                BodyConfig {
                    stroke_plane_angle_deg: 120.0,
                    ..BodyConfig::default()
                },
                "body.stroke_plane_angle_deg",
            ),
            (
                BodyConfig {
                    hinge_from_cm_over_length: 1.5,
                    ..BodyConfig::default()
                },
                "body.hinge_from_cm_over_length",
            ),
            (
                BodyConfig {
                    hinge_lateral_offset_mm: -0.1,
                    ..BodyConfig::default()
                },
                "body.hinge_lateral_offset_mm",
            ),
            (
                BodyConfig {
                    hinge_dorsal_offset_mm: f64::INFINITY,
                    ..BodyConfig::default()
                },
                "body.hinge_dorsal_offset_mm",
            ),
            (
                BodyConfig {
                    abdomen: SegmentConfig {
                        center_from_tip_over_length: 1.2,
                        ..SegmentConfig::abdomen()
                    },
                    ..BodyConfig::default()
                },
                "body.abdomen.center_from_tip_over_length",
            ),
            (
                BodyConfig {
                    thorax: SegmentConfig {
                        ry_mm: 0.0,
                        ..SegmentConfig::thorax()
                    },
                    ..BodyConfig::default()
                },
                "body.thorax.ry_mm",
            ),
        ];
        for (b, field) in cases {
            assert_config_field(Morphology::new(&b, &wing), field);
        }

        let wing_cases: Vec<(WingConfig, &str)> = vec![
            (
                WingConfig {
                    mass_mg: -1e-9,
                    ..WingConfig::default()
                },
                "wing.mass_mg",
            ),
            (
                WingConfig {
                    span_mm: 0.0,
                    ..WingConfig::default()
                },
                "wing.span_mm",
            ),
            (
                WingConfig {
                    area_mm2: -5.0,
                    ..WingConfig::default()
                },
                "wing.area_mm2",
            ),
            (
                WingConfig {
                    thickness_mm: -0.01,
                    ..WingConfig::default()
                },
                "wing.thickness_mm",
            ),
            (
                WingConfig {
                    r2_hat: 0.0,
                    ..WingConfig::default()
                },
                "wing.r2_hat",
            ),
            (
                WingConfig {
                    r2_hat: 1.0,
                    ..WingConfig::default()
                },
                "wing.r2_hat",
            ),
            (
                WingConfig {
                    pitch_axis_x0_hat: 1.5,
                    ..WingConfig::default()
                },
                "wing.pitch_axis_x0_hat",
            ),
            (
                WingConfig {
                    n_strips: 0,
                    ..WingConfig::default()
                },
                "wing.n_strips",
            ),
            (
                WingConfig {
                    n_strips: 65,
                    ..WingConfig::default()
                },
                "wing.n_strips",
            ),
            (
                WingConfig {
                    reference_mean_chord_mm: 0.0,
                    ..WingConfig::default()
                },
                "wing.reference_mean_chord_mm",
            ),
        ];
        for (w, field) in wing_cases {
            assert_config_field(Morphology::new(&BodyConfig::default(), &w), field);
            assert_config_field(WingGeometry::new(&w), field);
        }
    }

    #[test]
    fn r2_hat_range_follows_the_planform_parameters() {
        // r2_hat = 0.8 gives r1_hat > r2_hat, hence p, q < 0: must be rejected.
        let (_, p, q) = beta_planform_parameters(0.8);
        assert!(p <= 0.0 && q <= 0.0, "p = {p}, q = {q}");
        let bad = WingConfig {
            r2_hat: 0.8,
            ..WingConfig::default()
        };
        assert_config_field(bad.validate("wing"), "wing.r2_hat");
        // Scan: every accepted r2_hat has p, q > 2/3 and builds a sane wing; every rejected
        // one in (0, 1) has p or q <= 2/3.
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for k in 1..1000 {
            let r2 = k as f64 / 1000.0;
            let cfg = WingConfig {
                r2_hat: r2,
                ..WingConfig::default()
            };
            let (_, p, q) = beta_planform_parameters(r2);
            let ok = p > MIN_BETA_PARAMETER && q > MIN_BETA_PARAMETER;
            assert_eq!(cfg.validate("wing").is_ok(), ok, "r2_hat = {r2}");
            if ok {
                lo = lo.min(r2);
                hi = hi.max(r2);
                let w = WingGeometry::new(&cfg).unwrap();
                assert!(rel(w.r2_hat_of_planform(), r2) < 1e-12);
                assert_spd_and_triangle(&w.inertia_local_kgm2, "wing inertia");
            }
        }
        println!("accepted r2_hat range (0.001 grid): [{lo}, {hi}]");
        assert!(lo < 0.51 && hi > 0.51);
    }

    // ---------------------------------------------------------------- serde

    #[test]
    fn serde_defaults_partial_segments_and_unknown_keys() {
        let body: BodyConfig = toml::from_str("").unwrap();
        assert_eq!(body, BodyConfig::default());
        let wing: WingConfig = toml::from_str("n_strips = 8").unwrap();
        assert_eq!(
            wing,
            WingConfig {
                n_strips: 8,
                ..WingConfig::default()
            }
        );
        // A partially given segment keeps that segment's own defaults.
        let body: BodyConfig =
            toml::from_str("body_angle_deg = 30.0\n[abdomen]\nmass_mg = 900.0\n").unwrap();
        assert_eq!(body.body_angle_deg, 30.0);
        assert_eq!(
            body.abdomen,
            SegmentConfig {
                mass_mg: 900.0,
                ..SegmentConfig::abdomen()
            }
        );
        assert_eq!(body.head, SegmentConfig::head());
        // Unknown keys are rejected at both levels.
        assert!(toml::from_str::<BodyConfig>("lenght_mm = 40.0").is_err());
        assert!(toml::from_str::<BodyConfig>("[head]\nmass = 1.0").is_err());
        assert!(toml::from_str::<WingConfig>("spam = 1").is_err());
        // Round trip.
        let text = toml::to_string(&BodyConfig::default()).unwrap();
        assert_eq!(
            toml::from_str::<BodyConfig>(&text).unwrap(),
            BodyConfig::default()
        );
        let json = serde_json::to_string(&WingConfig::default()).unwrap();
        assert_eq!(
            serde_json::from_str::<WingConfig>(&json).unwrap(),
            WingConfig::default()
        );
    }
}
