//! One wing: its configuration ([`WingConfig`]), Ellington's beta planform, the
//! blade-element strips and the wing's mass properties ([`WingGeometry`]).

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

use super::special::{ln_beta, reg_inc_beta};
use super::{
    field_path, parallel_axis_term, symmetrize, ELLINGTON_R2_COEFFICIENT, ELLINGTON_R2_EXPONENT,
    KG_PER_MG, M2_PER_MM2, MAX_STRIPS, MIN_BETA_PARAMETER, M_PER_MM,
};
use crate::conventions::WingMassDistribution;

/// Heaviest wing a model may have, mg (a hawkmoth's is 48 mg; 100 g is beyond any insect).
pub const MAX_WING_MASS_MG: f64 = 1e5;
/// Longest wing span a model may have, mm (a hawkmoth's is 48.5 mm).
pub const MAX_WING_SPAN_MM: f64 = 1e3;
use crate::error::{
    require_in_range, require_non_negative, require_positive, CoreError, CoreResult,
};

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
    /// How the mass spreads over the planform (the study states only mass and thickness):
    /// `uniform_plate` [default] or `root_tapered` (areal density ∝ (1 − r/R)^k, k =
    /// `mass_taper_exponent`). See [`WingMassDistribution`].
    pub mass_distribution: WingMassDistribution,
    /// The exponent k of `root_tapered`, in (0, 4]; default 1 (mass r̂2 0.39, against 0.51
    /// for the uniform plate; 2 gives 0.31). Unused by `uniform_plate`.
    pub mass_taper_exponent: f64,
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
            mass_distribution: WingMassDistribution::UniformPlate,
            mass_taper_exponent: 1.0,
        }
    }
}

impl WingConfig {
    /// Checks every field; errors are [`CoreError::Config`] naming the dotted path under
    /// `prefix`, e.g. `"wing.r2_hat"` for prefix `"wing"`. The wing mass may be 0.
    pub fn validate(&self, prefix: &str) -> CoreResult<()> {
        // bounds beyond any insect's wing keep the inertia and forces finite (a mass of
        // 1e308 mg was accepted and the run diverged)
        require_in_range(
            &field_path(prefix, "mass_mg"),
            self.mass_mg,
            0.0,
            MAX_WING_MASS_MG,
        )?;
        require_positive(&field_path(prefix, "span_mm"), self.span_mm)?;
        require_in_range(
            &field_path(prefix, "span_mm"),
            self.span_mm,
            0.0,
            MAX_WING_SPAN_MM,
        )?;
        require_positive(&field_path(prefix, "area_mm2"), self.area_mm2)?;
        let most_area = MAX_WING_SPAN_MM * MAX_WING_SPAN_MM;
        require_in_range(
            &field_path(prefix, "area_mm2"),
            self.area_mm2,
            0.0,
            most_area,
        )?;
        require_non_negative(&field_path(prefix, "thickness_mm"), self.thickness_mm)?;
        let thickness = self.thickness_mm;
        require_in_range(
            &field_path(prefix, "thickness_mm"),
            thickness,
            0.0,
            MAX_WING_SPAN_MM,
        )?;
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
        let k_field = field_path(prefix, "mass_taper_exponent");
        require_positive(&k_field, self.mass_taper_exponent)?;
        require_in_range(&k_field, self.mass_taper_exponent, 0.0, 4.0)?;
        Ok(())
    }
}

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

        // Mass moments: the area's for the uniform plate; for a root-tapered density
        // σ0 (1 − r/R)^k the same Beta-function forms with q + k in the spanwise factor.
        let (m, mass_area) = match config.mass_distribution {
            WingMassDistribution::UniformPlate => (m, area),
            WingMassDistribution::RootTapered => {
                let k = config.mass_taper_exponent;
                let mk = PlanformMoments::tapered(p, q, k, span, mean_chord);
                (mk, mk.c1)
            }
        };

        // Centre of mass (the centroid for uniform areal density).
        let cm = Vector3::new((x0 - 0.5) * m.c2 / mass_area, m.r1c / mass_area, 0.0);

        // Inertia about the hinge in local axes, per unit areal density σ0, then scaled.
        let sigma = if mass_area > 0.0 {
            mass / mass_area
        } else {
            0.0
        };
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
    #[cfg(test)]
    pub(crate) fn r1_hat(&self) -> f64 {
        self.beta_p / (self.beta_p + self.beta_q)
    }

    /// Nondimensional radius of the second moment of area of the planform,
    /// `r̂2 = sqrt(∫ r² c dr / (S R²)) = sqrt(p(p + 1)/((p + q)(p + q + 1)))` (dimensionless);
    /// equals the configured `r2_hat`.
    #[cfg(test)]
    pub(crate) fn r2_hat_of_planform(&self) -> f64 {
        let (p, q) = (self.beta_p, self.beta_q);
        (p * (p + 1.0) / ((p + q) * (p + q + 1.0))).sqrt()
    }
}

/// Spanwise integrals of the beta planform over `0..R` (SI), closed forms via Beta functions:
/// `∫ r^n c dr = R^(n+1) c̄_S B(p+n, q)/B(p, q)`,
/// `∫ r^n c² dr = R^(n+1) c̄_S² B(2p−1+n, 2q−1)/B(p, q)²`,
/// `∫ c³ dr = R c̄_S³ B(3p−2, 3q−2)/B(p, q)³`.
#[derive(Clone, Copy, Debug)]
pub(super) struct PlanformMoments {
    /// ∫ c dr (= S for the unweighted moments), m².
    pub(super) c1: f64,
    /// ∫ r c dr, m³.
    pub(super) r1c: f64,
    /// ∫ r² c dr, m⁴.
    pub(super) r2c: f64,
    /// ∫ c² dr, m³.
    pub(super) c2: f64,
    /// ∫ r c² dr, m⁴.
    pub(super) r1c2: f64,
    /// ∫ c³ dr, m⁴.
    pub(super) c3: f64,
}

impl PlanformMoments {
    pub(super) fn new(p: f64, q: f64, span: f64, mean_chord: f64) -> Self {
        let lb = ln_beta(p, q);
        let ratio1 = |n: f64| (ln_beta(p + n, q) - lb).exp();
        let ratio2 = |n: f64| (ln_beta(2.0 * p - 1.0 + n, 2.0 * q - 1.0) - 2.0 * lb).exp();
        let ratio3 = (ln_beta(3.0 * p - 2.0, 3.0 * q - 2.0) - 3.0 * lb).exp();
        let (r, c) = (span, mean_chord);
        PlanformMoments {
            c1: r * c,
            r1c: r.powi(2) * c * ratio1(1.0),
            r2c: r.powi(3) * c * ratio1(2.0),
            c2: r * c * c * ratio2(0.0),
            r1c2: r.powi(2) * c * c * ratio2(1.0),
            c3: r * c.powi(3) * ratio3,
        }
    }

    /// The moments weighted by `(1 − r/R)^k` (k > 0, the root-tapered mass density):
    /// `∫ r^n c (1 − r̂)^k dr = R^(n+1) c̄_S B(p+n, q+k)/B(p, q)`, likewise `c²` with
    /// `B(2p−1+n, 2q−1+k)/B(p, q)²` and `c³` with `B(3p−2, 3q−2+k)/B(p, q)³`.
    pub(super) fn tapered(p: f64, q: f64, k: f64, span: f64, mean_chord: f64) -> Self {
        let lb = ln_beta(p, q);
        let ratio1 = |n: f64| (ln_beta(p + n, q + k) - lb).exp();
        let ratio2 = |n: f64| (ln_beta(2.0 * p - 1.0 + n, 2.0 * q - 1.0 + k) - 2.0 * lb).exp();
        let ratio3 = (ln_beta(3.0 * p - 2.0, 3.0 * q - 2.0 + k) - 3.0 * lb).exp();
        let (r, c) = (span, mean_chord);
        PlanformMoments {
            c1: r * c * ratio1(0.0),
            r1c: r.powi(2) * c * ratio1(1.0),
            r2c: r.powi(3) * c * ratio1(2.0),
            c2: r * c * c * ratio2(0.0),
            r1c2: r.powi(2) * c * c * ratio2(1.0),
            c3: r * c.powi(3) * ratio3,
        }
    }
}
