//! Quasi-steady blade-element aerodynamics (MODEL.md §4), instantaneous, in general 3-D
//! vector form for both wings alike.
//!
//! Per strip i (mid-span radius r_i, exact area dS_i, mean chord c_i) the velocity of the
//! strip's aerodynamic point relative to the air is the body velocity plus ω × r plus the
//! wing's own motion minus the wind, projected normal to the span (spanwise flow ignored).
//! In wing axes (x_w towards the leading edge, z_w = x_w × y_w) it has components
//! `(u_x, u_z)`, speed `V = √(u_x² + u_z²)` and effective angle of attack between the
//! inflow line and the chord line `a = atan(|u_z| / |u_x|)` ∈ [0°, 90°] (the flat plate's
//! symmetry maps every other angle into this range). Then
//! - drag  `dD = ½ρV² dS C_D(a)` along −u (opposing the wing's motion through the air);
//! - lift  `dL = ½ρV² dS C_L(a)` normal to u in the chord-normal plane, on the side that
//!   makes lift + drag point away from the pressure face: the lift direction is
//!   `sgn(u_x u_z) (u_z x̂ − u_x ẑ)/V`. No per-half-stroke sign: it is right for any motion;
//! - rotational force `dF_rot = ρ V C_rot ω_y c_i dS_i` along −z_w, ω_y being the wing's
//!   absolute angular velocity about its span (the feathering rate α̇ plus body rotation).
//!   With the leading edge leading (both half-strokes of normal flapping) a rotation that
//!   raises the leading edge raises the angle of attack and adds to the normal force.
//!
//! Translational forces act at `translational_cp_x_hat` of the chord behind the leading
//! edge, the rotational force at `rotational_cp_x_hat` (defaults: quarter chord and mid
//! chord).

use crate::error::{
    require_in_range, require_non_negative, require_positive, CoreError, CoreResult,
};
use crate::morphology::WingGeometry;
use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Usherwood & Ellington's hawkmoth lift coefficient fit, `alpha_deg` in [0°, 90°].
pub fn lift_coefficient(alpha_deg: f64) -> f64 {
    15.84 * (0.04167 * alpha_deg + 0.0262).sin()
        + 14.74 * (0.04238 * alpha_deg - 3.109).sin()
        + 0.0654
}

/// Usherwood & Ellington's hawkmoth drag coefficient fit, `alpha_deg` in [0°, 90°].
pub fn drag_coefficient(alpha_deg: f64) -> f64 {
    22.55 * (0.02481 * alpha_deg + 0.595).sin()
        + 21.87 * (0.02607 * alpha_deg + 3.761).sin()
        + 0.0983
}

/// C³ smooth step on [0, 1]: 0 → 1 with zero first three derivatives at both ends.
#[inline]
fn smooth_step7(x: f64) -> f64 {
    if x <= 0.0 {
        0.0
    } else if x >= 1.0 {
        1.0
    } else {
        let x2 = x * x;
        x2 * x2 * (35.0 - 84.0 * x + 70.0 * x2 - 20.0 * x2 * x)
    }
}

/// The force coefficients actually used: the fits, made consistent with the flat plate's
/// symmetry near 0° and 90°.
///
/// A flat plate's lift is odd and its drag even in the signed angle of attack, both about
/// 0° and about 90°. The fits are not: C_L(90°) = 0.225 (lift would jump by twice that each
/// time the inflow crosses the chord normal), and C_D has a slope at 0° and 90° (a kink).
/// Within `window_deg` of 0° and of 90° the part of each fit with the wrong parity is
/// blended out with a C³ smooth step, so forces are C³ functions of the inflow everywhere
/// and RK4 keeps its order. Outside the windows the fits are used exactly; `window_deg = 0`
/// uses them exactly everywhere.
pub fn regularised_coefficients(alpha_deg: f64, window_deg: f64) -> (f64, f64) {
    let (cl, cd) = (lift_coefficient(alpha_deg), drag_coefficient(alpha_deg));
    if window_deg <= 0.0 {
        return (cl, cd);
    }
    if alpha_deg < window_deg {
        let w = 1.0 - smooth_step7(alpha_deg / window_deg);
        let (clm, cdm) = (lift_coefficient(-alpha_deg), drag_coefficient(-alpha_deg));
        // remove the even part of lift and the odd part of drag about 0°
        (cl - w * 0.5 * (cl + clm), cd - w * 0.5 * (cd - cdm))
    } else if alpha_deg > 90.0 - window_deg {
        let w = 1.0 - smooth_step7((90.0 - alpha_deg) / window_deg);
        let mirror = 180.0 - alpha_deg;
        let (clm, cdm) = (lift_coefficient(mirror), drag_coefficient(mirror));
        // remove the even part of lift and the odd part of drag about 90°
        (cl - w * 0.5 * (cl + clm), cd - w * 0.5 * (cd - cdm))
    } else {
        (cl, cd)
    }
}

/// Number of coefficients of each polynomial piece of C_L, C_D (degree 11).
const POLY_N: usize = 12;
/// Pieces inside the symmetry window in each branch.
const NEAR_PIECES: usize = 2;
/// Pieces outside the symmetry window in each branch.
const FAR_PIECES: usize = 3;

/// One polynomial piece of `(C_L, C_D)` in `x = (z − mid)/half` ∈ [−1, 1] on `[lo, hi]`:
/// interpolated at Chebyshev nodes, stored in the power basis for Estrin evaluation.
/// The coefficients of the two polynomials are interleaved, `coeffs[i] = [c_L,i, c_D,i]`,
/// so both are evaluated side by side (one two-lane operation per step).
/// Aligned to 16 bytes so the coefficient pairs can be two-lane memory operands.
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C, align(16))]
struct PolyPiece {
    mid: f64,
    inv_half: f64,
    coeffs: [[f64; 2]; POLY_N],
}

/// `a + b s`, lane by lane.
#[inline(always)]
fn madd2(a: [f64; 2], b: [f64; 2], s: f64) -> [f64; 2] {
    [a[0] + b[0] * s, a[1] + b[1] * s]
}

impl PolyPiece {
    fn fit(lo: f64, hi: f64, f: &impl Fn(f64) -> (f64, f64)) -> Self {
        let n = POLY_N;
        let nodes: Vec<(f64, (f64, f64))> = (0..n)
            .map(|k| {
                let x = (PI * (k as f64 + 0.5) / n as f64).cos();
                (x, f(lo + 0.5 * (x + 1.0) * (hi - lo)))
            })
            .collect();
        // Chebyshev coefficients, then the power basis via T_{j+1} = 2x T_j − T_{j−1}
        let mut cheb = [[0.0; POLY_N]; 2];
        for j in 0..n {
            for (k, (_, (vl, vd))) in nodes.iter().enumerate() {
                let c = (PI * j as f64 * (k as f64 + 0.5) / n as f64).cos();
                cheb[0][j] += 2.0 * vl * c / n as f64;
                cheb[1][j] += 2.0 * vd * c / n as f64;
            }
        }
        cheb[0][0] *= 0.5;
        cheb[1][0] *= 0.5;
        let mut coeffs = [[0.0; POLY_N]; 2];
        let mut t_prev = [0.0; POLY_N];
        let mut t_cur = [0.0; POLY_N];
        t_cur[0] = 1.0;
        for j in 0..n {
            for i in 0..n {
                coeffs[0][i] += cheb[0][j] * t_cur[i];
                coeffs[1][i] += cheb[1][j] * t_cur[i];
            }
            // T_1 = x, then T_{j+1} = 2x T_j − T_{j−1}
            let mut t_next = [0.0; POLY_N];
            let factor = if j == 0 { 1.0 } else { 2.0 };
            for i in 0..n {
                if i + 1 < n {
                    t_next[i + 1] += factor * t_cur[i];
                }
                t_next[i] -= t_prev[i];
            }
            t_prev = t_cur;
            t_cur = t_next;
        }
        PolyPiece {
            mid: 0.5 * (lo + hi),
            inv_half: 2.0 / (hi - lo),
            coeffs: std::array::from_fn(|i| [coeffs[0][i], coeffs[1][i]]),
        }
    }

    /// Estrin evaluation of both polynomials (short dependency chains).
    #[inline(always)]
    fn eval(&self, z: f64) -> (f64, f64) {
        let x = (z - self.mid) * self.inv_half;
        let x2 = x * x;
        let x4 = x2 * x2;
        let x8 = x4 * x4;
        let c = &self.coeffs;
        let p01 = madd2(c[0], c[1], x);
        let p23 = madd2(c[2], c[3], x);
        let p45 = madd2(c[4], c[5], x);
        let p67 = madd2(c[6], c[7], x);
        let p89 = madd2(c[8], c[9], x);
        let p1011 = madd2(c[10], c[11], x);
        // (p01 + p23 x²) + (p45 + p67 x²) x⁴ + (p89 + p1011 x²) x⁸
        let r = madd2(
            madd2(madd2(p01, p23, x2), madd2(p45, p67, x2), x4),
            madd2(p89, p1011, x2),
            x8,
        );
        (r[0], r[1])
    }
}

/// Fast, allocation-free evaluation of the [`regularised_coefficients`] directly from the
/// inflow components, without an arctangent: with `z = min(|u_x|,|u_z|)/max(|u_x|,|u_z|)`
/// ∈ [0, 1] the angle is `atan z` (shallow, a ≤ 45°) or `π/2 − atan z` (steep). Each branch
/// is cut at the symmetry window into pieces on which `C(a(z))` is analytic, each held as a
/// degree-11 polynomial interpolated at Chebyshev nodes at construction (max error < 1e-8,
/// checked in the tests; the fits themselves are given to four digits).
#[derive(Debug, Clone, PartialEq)]
pub struct CoefficientFits {
    window_deg: f64,
    /// Interior piece boundaries in z, increasing: the window's (its edge
    /// `z_w = tan(window)` last), then the far pieces' inner ones.
    bounds: [f64; NEAR_PIECES + FAR_PIECES - 1],
    /// The shallow branch's pieces, then the steep one's; in each the window's pieces, then
    /// the far ones.
    pieces: [PolyPiece; 2 * (NEAR_PIECES + FAR_PIECES)],
}

impl CoefficientFits {
    /// Fits the regularised coefficients for a symmetry window of `window_deg` ∈ [0°, 45°).
    pub fn new(window_deg: f64) -> Self {
        let zw = window_deg.to_radians().tan();
        let branch = |steep: bool| {
            let f = move |z: f64| {
                let a = z.atan().to_degrees();
                regularised_coefficients(if steep { 90.0 - a } else { a }, window_deg)
            };
            let near = if zw > 0.0 { zw } else { 1e-3 };
            let mut out = [PolyPiece::fit(0.0, near, &f); NEAR_PIECES + FAR_PIECES];
            for (i, piece) in out.iter_mut().enumerate() {
                let (lo, hi) = if i < NEAR_PIECES {
                    let w = near / NEAR_PIECES as f64;
                    (w * i as f64, w * (i + 1) as f64)
                } else {
                    let k = (i - NEAR_PIECES) as f64;
                    let w = (1.0 - zw) / FAR_PIECES as f64;
                    (zw + w * k, zw + w * (k + 1.0))
                };
                *piece = PolyPiece::fit(lo, hi, &f);
            }
            out
        };
        CoefficientFits {
            window_deg,
            bounds: std::array::from_fn(|i| {
                if i < NEAR_PIECES {
                    zw * (i + 1) as f64 / NEAR_PIECES as f64
                } else {
                    let k = (i + 1 - NEAR_PIECES) as f64;
                    zw + (1.0 - zw) / FAR_PIECES as f64 * k
                }
            }),
            pieces: {
                let (shallow, steep) = (branch(false), branch(true));
                std::array::from_fn(|i| {
                    let n = NEAR_PIECES + FAR_PIECES;
                    if i < n {
                        shallow[i]
                    } else {
                        steep[i - n]
                    }
                })
            },
        }
    }

    /// The symmetry window, degrees.
    pub fn window_deg(&self) -> f64 {
        self.window_deg
    }

    /// `(C_L, C_D)` of the inflow whose absolute chordwise and normal components are
    /// `ax = |u_x|`, `az = |u_z|` (not both zero).
    ///
    /// Branch-free: the branch and the piece are selected by comparisons, so strips whose
    /// inflow falls in different pieces cost the same and overlap in the pipeline.
    #[inline(always)]
    pub fn evaluate(&self, ax: f64, az: f64) -> (f64, f64) {
        let [c] = self.evaluate_lanes([ax], [az]);
        c
    }

    /// [`CoefficientFits::evaluate`] of `L` inflows at once, lane by lane.
    #[inline(always)]
    fn evaluate_lanes<const L: usize>(&self, ax: [f64; L], az: [f64; L]) -> [(f64, f64); L] {
        let (z, piece) = self.locate(ax, az);
        self.evaluate_at(z, piece)
    }

    /// The table variable z and the piece (index into `pieces`) of `L` inflows.
    #[inline(always)]
    fn locate<const L: usize>(&self, ax: [f64; L], az: [f64; L]) -> ([f64; L], [u64; L]) {
        let lanes = |f: &dyn Fn(usize) -> f64| -> [f64; L] { std::array::from_fn(f) };
        let steep: [u64; L] = std::array::from_fn(|l| (az[l] > ax[l]) as u64);
        let lo = lanes(&|l| if az[l] > ax[l] { ax[l] } else { az[l] });
        let hi = lanes(&|l| if az[l] > ax[l] { az[l] } else { ax[l] });
        let z = lanes(&|l| lo[l] / hi[l]);
        // piece = number of interior piece boundaries at or below z, found from `lo` and
        // `hi` (z ≥ b ⟺ lo ≥ b·hi), so the lookup does not wait for the division
        let mut piece: [u64; L] = steep.map(|s| s * (NEAR_PIECES + FAR_PIECES) as u64);
        for b in &self.bounds {
            piece = std::array::from_fn(|l| piece[l] + (lo[l] >= b * hi[l]) as u64);
        }
        (z, piece)
    }

    /// `(C_L, C_D)` at the located `(z, piece)` of `L` inflows.
    #[inline(always)]
    fn evaluate_at<const L: usize>(&self, z: [f64; L], piece: [u64; L]) -> [(f64, f64); L] {
        std::array::from_fn(|l| self.pieces[piece[l] as usize].eval(z[l]))
    }
}

/// The rotational-force coefficient C_rot(ω̂, x̂0).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum RotationalCoefficient {
    /// Quasi-steady theory `C_rot = π (0.75 − x̂0)` [default].
    Theory,
    /// A fixed value.
    Constant { value: f64 },
    /// A table `values[i][j]` at `omega_hat[i]` (nondimensional rotation rate α̇ c / V,
    /// increasing) and `x0_hat[j]` (increasing), bilinearly interpolated and clamped at the
    /// edges; for measured C_rot(ω̂, x̂0) such as Sane & Dickinson's.
    Table {
        omega_hat: Vec<f64>,
        x0_hat: Vec<f64>,
        values: Vec<Vec<f64>>,
    },
}

fn bracket(grid: &[f64], x: f64) -> (usize, f64) {
    if grid.len() == 1 || x <= grid[0] {
        return (0, 0.0);
    }
    let last = grid.len() - 1;
    if x >= grid[last] {
        return (last - 1, 1.0);
    }
    let i = grid.partition_point(|g| *g <= x) - 1;
    (i, (x - grid[i]) / (grid[i + 1] - grid[i]))
}

impl RotationalCoefficient {
    /// C_rot at nondimensional rotation rate `omega_hat` and pitch-axis position `x0_hat`.
    pub fn value(&self, omega_hat: f64, x0_hat: f64) -> f64 {
        match self {
            RotationalCoefficient::Theory => PI * (0.75 - x0_hat),
            RotationalCoefficient::Constant { value } => *value,
            RotationalCoefficient::Table {
                omega_hat: wg,
                x0_hat: xg,
                values,
            } => {
                let (i, fi) = bracket(wg, omega_hat);
                let (j, fj) = bracket(xg, x0_hat);
                let i1 = (i + 1).min(wg.len() - 1);
                let j1 = (j + 1).min(xg.len() - 1);
                let v0 = values[i][j] * (1.0 - fj) + values[i][j1] * fj;
                let v1 = values[i1][j] * (1.0 - fj) + values[i1][j1] * fj;
                v0 * (1.0 - fi) + v1 * fi
            }
        }
    }

    /// True if the value does not depend on ω̂ (lets the hot path hoist it).
    pub fn is_rate_independent(&self) -> bool {
        !matches!(self, RotationalCoefficient::Table { .. })
    }

    fn validate(&self, field: &str) -> CoreResult<()> {
        match self {
            RotationalCoefficient::Theory => Ok(()),
            RotationalCoefficient::Constant { value } => {
                crate::error::require_finite(field, *value)
            }
            RotationalCoefficient::Table {
                omega_hat,
                x0_hat,
                values,
            } => {
                let increasing = |g: &[f64]| {
                    !g.is_empty()
                        && g.iter().all(|v| v.is_finite())
                        && g.windows(2).all(|w| w[1] > w[0])
                };
                if !increasing(omega_hat) || !increasing(x0_hat) {
                    return Err(CoreError::config(
                        field,
                        "table grids must be non-empty, finite and strictly increasing",
                    ));
                }
                let ok = values.len() == omega_hat.len()
                    && values
                        .iter()
                        .all(|row| row.len() == x0_hat.len() && row.iter().all(|v| v.is_finite()));
                if !ok {
                    return Err(CoreError::config(
                        field,
                        "table values must be finite, one row per omega_hat, one column per x0_hat",
                    ));
                }
                Ok(())
            }
        }
    }
}

/// Aerodynamic model configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AeroConfig {
    /// Air density ρ, kg/m³. Default 1.225.
    pub air_density_kgm3: f64,
    /// Rotational-force coefficient. Default: quasi-steady theory π(0.75 − x̂0).
    pub rotational_coefficient: RotationalCoefficient,
    /// Include the rotational force. Default true.
    pub rotational_force: bool,
    /// Chordwise centre of pressure of the translational force, fraction of the local
    /// chord behind the leading edge. Default 0.25 (quarter chord).
    pub translational_cp_x_hat: f64,
    /// Chordwise centre of pressure of the rotational force, fraction of the local chord
    /// behind the leading edge. Default 0.5 (mid chord).
    pub rotational_cp_x_hat: f64,
    /// Width of the plate-symmetry windows at 0° and 90° angle of attack, degrees
    /// (see [`regularised_coefficients`]). Default 10; 0 uses the fits exactly (lift then
    /// jumps when the inflow crosses the chord normal). Ours, not the study's.
    pub symmetry_window_deg: f64,
}

impl Default for AeroConfig {
    fn default() -> Self {
        AeroConfig {
            air_density_kgm3: 1.225,
            rotational_coefficient: RotationalCoefficient::Theory,
            rotational_force: true,
            translational_cp_x_hat: 0.25,
            rotational_cp_x_hat: 0.5,
            symmetry_window_deg: 10.0,
        }
    }
}

impl AeroConfig {
    /// Validates, naming fields below `prefix`.
    pub fn validate(&self, prefix: &str) -> CoreResult<()> {
        require_non_negative(&format!("{prefix}.air_density_kgm3"), self.air_density_kgm3)?;
        require_in_range(
            &format!("{prefix}.translational_cp_x_hat"),
            self.translational_cp_x_hat,
            0.0,
            1.0,
        )?;
        require_in_range(
            &format!("{prefix}.rotational_cp_x_hat"),
            self.rotational_cp_x_hat,
            0.0,
            1.0,
        )?;
        require_in_range(
            &format!("{prefix}.symmetry_window_deg"),
            self.symmetry_window_deg,
            0.0,
            30.0,
        )?;
        self.rotational_coefficient
            .validate(&format!("{prefix}.rotational_coefficient"))
    }
}

/// Precomputed per-strip constants. The ones the strip loop multiplies by are stored
/// twice, `[c, c]`, so that both lanes of a two-wing sum read them as one aligned pair.
#[derive(Debug, Clone, PartialEq)]
#[repr(C, align(16))]
struct StripConst {
    /// Mid-span radius, m.
    radius: [f64; 2],
    /// ½ ρ dS, kg/m.
    half_rho_area: [f64; 2],
    /// −ρ c dS, kg/m (rotational force per unit V ω_y, along −z_w).
    minus_rho_chord_area: [f64; 2],
    /// Chordwise position of the translational centre of pressure in wing axes, m.
    x_trans: [f64; 2],
    /// Chordwise position of the rotational centre of pressure in wing axes, m.
    x_rot: [f64; 2],
    /// Local chord, m.
    chord: f64,
}

/// Kinematic input of one wing to [`AeroModel::wing_loads`], body axes.
#[derive(Debug, Clone, Copy)]
pub struct WingFlowInput {
    /// Rotation wing axes → body axes.
    pub body_from_wing: Matrix3<f64>,
    /// Hinge position relative to the body centre of mass, m.
    pub hinge: Vector3<f64>,
    /// +1 for the right wing, −1 for the left (the left wing's span runs along −y_w).
    pub side: f64,
    /// Velocity of the hinge point relative to the air, m/s: `v + ω × hinge − wind`.
    pub hinge_air_velocity: Vector3<f64>,
    /// Absolute angular velocity of the wing, rad/s: `ω_body + Ω_wing`.
    pub wing_angular_velocity: Vector3<f64>,
}

/// Aerodynamic loads of one wing, body axes.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct WingLoads {
    /// Total aerodynamic force, N.
    pub force: Vector3<f64>,
    /// Moment about the body centre of mass, N·m.
    pub moment: Vector3<f64>,
}

/// The blade-element model of one wing planform (both wings share it).
#[derive(Debug, Clone, PartialEq)]
pub struct AeroModel {
    strips: Vec<StripConst>,
    fits: CoefficientFits,
    rotational: RotationalCoefficient,
    rotational_force: bool,
    x0_hat: f64,
    /// C_rot when it does not depend on the rotation rate.
    c_rot_const: f64,
    rate_independent: bool,
}

impl AeroModel {
    /// Builds the strip constants for `wing` under `config`.
    pub fn new(config: &AeroConfig, wing: &WingGeometry) -> CoreResult<Self> {
        config.validate("aero")?;
        require_positive("wing.n_strips", wing.strips.len() as f64)?;
        let rho = config.air_density_kgm3;
        let strips = wing
            .strips
            .iter()
            .map(|s| {
                let pair = |c: f64| [c, c];
                StripConst {
                    radius: pair(s.radius_m),
                    half_rho_area: pair(0.5 * rho * s.area_m2),
                    minus_rho_chord_area: pair(-(rho * s.chord_m * s.area_m2)),
                    x_trans: pair((wing.x0_hat - config.translational_cp_x_hat) * s.chord_m),
                    x_rot: pair((wing.x0_hat - config.rotational_cp_x_hat) * s.chord_m),
                    chord: s.chord_m,
                }
            })
            .collect();
        Ok(AeroModel {
            strips,
            fits: CoefficientFits::new(config.symmetry_window_deg),
            rotational: config.rotational_coefficient.clone(),
            rotational_force: config.rotational_force,
            x0_hat: wing.x0_hat,
            c_rot_const: config.rotational_coefficient.value(0.0, wing.x0_hat),
            rate_independent: config.rotational_coefficient.is_rate_independent(),
        })
    }

    /// The `(C_L, C_D)` fits used in the hot path.
    pub fn fits(&self) -> &CoefficientFits {
        &self.fits
    }

    /// Chordwise and normal components `(u_x, u_z)` (wing axes, m/s) of the velocity
    /// relative to the air of the span-axis point at `radius_m`, spanwise part removed.
    /// They are affine in the radius: `u = A + r B`, which the hot path exploits.
    pub fn inflow_at_radius(w: &WingFlowInput, radius_m: f64) -> (f64, f64) {
        let (ax, az, bx, bz, _) = Self::inflow_coefficients(w);
        (ax + radius_m * bx, az + radius_m * bz)
    }

    /// `(A_x, A_z, B_x, B_z, ω_y)`: the inflow `u(r) = A + r B` in wing axes and the
    /// wing's absolute angular velocity about its own y axis.
    #[inline(always)]
    fn inflow_coefficients(w: &WingFlowInput) -> (f64, f64, f64, f64, f64) {
        let r = &w.body_from_wing;
        let col = |j: usize| Vector3::new(r[(0, j)], r[(1, j)], r[(2, j)]);
        let (xw, yw, zw) = (col(0), col(1), col(2));
        // point velocity = hinge velocity + ω_wing × (side · r · ŷ_w)
        let ax = dot3(&xw, &w.hinge_air_velocity);
        let az = dot3(&zw, &w.hinge_air_velocity);
        // ω_wing in wing axes
        let om = &w.wing_angular_velocity;
        let (omx, omy, omz) = (dot3(&xw, om), dot3(&yw, om), dot3(&zw, om));
        (ax, az, -w.side * omz, w.side * omx, omy)
    }

    /// Aerodynamic force and moment (about the body centre of mass) of one wing, body axes.
    #[inline]
    pub fn wing_loads(&self, w: &WingFlowInput) -> WingLoads {
        let [loads] = self.loads::<1>([w]);
        loads
    }

    /// [`AeroModel::wing_loads`] of two wings at once (the same numbers): their strips are
    /// independent, so they are summed side by side, one wing per lane.
    #[inline]
    pub fn wing_loads_pair(&self, w: [&WingFlowInput; 2]) -> [WingLoads; 2] {
        self.loads::<2>(w)
    }

    /// Loads of `L` wings, strips summed lane by lane.
    #[inline(always)]
    fn loads<const L: usize>(&self, w: [&WingFlowInput; L]) -> [WingLoads; L] {
        let coeffs = w.map(Self::inflow_coefficients);
        let inflow = StripInflow {
            ax: coeffs.map(|c| c.0),
            az: coeffs.map(|c| c.1),
            bx: coeffs.map(|c| c.2),
            bz: coeffs.map(|c| c.3),
        };
        let omega_y = coeffs.map(|c| c.4);
        // The rotational-force variant is chosen once, not per strip.
        let sums = if !self.rotational_force {
            self.strip_sums(&inflow, |_, _, _| 0.0)
        } else if self.rate_independent {
            let c_rot = self.c_rot_const;
            self.strip_sums(&inflow, |s, v, l| {
                s.minus_rho_chord_area[l] * v * c_rot * omega_y[l]
            })
        } else {
            self.strip_sums(&inflow, |s, v, l| {
                if v > 0.0 {
                    let c_rot = self.rotational.value(omega_y[l] * s.chord / v, self.x0_hat);
                    s.minus_rho_chord_area[l] * v * c_rot * omega_y[l]
                } else {
                    0.0 // an inactive lane (see `strip_sums`)
                }
            })
        };
        std::array::from_fn(|l| {
            let [fx, fz, mx, my, mz] = sums.map(|q| q[l]);
            let w = w[l];
            let r = &w.body_from_wing;
            // the strips sit at side · r on the span axis: side = ±1 scales the x and z
            // moment sums exactly
            let (mx, mz) = (w.side * mx, w.side * mz);
            let col = |j: usize| Vector3::new(r[(0, j)], r[(1, j)], r[(2, j)]);
            let (c0, c1, c2) = (col(0), col(1), col(2));
            // r (F_x, 0, F_z) and r (M_x, M_y, M_z), written out
            let force = c0 * fx + c2 * fz;
            let moment_hinge = c0 * mx + c1 * my + c2 * mz;
            WingLoads {
                force,
                moment: moment_hinge + w.hinge.cross(&force),
            }
        })
    }

    /// Sums over the strips of the wing-axis force `(F_x, F_z)` and of the moment about the
    /// hinge `(M_x/side, M_y, M_z/side)` of `L` wings (lanes) with inflows
    /// `u(r) = A + r B`; `rotational(s, V, lane)` gives the rotational force (along z_w) of
    /// strip `s` at speed `V` (it is discarded where `V² ≤ 1e-24`, a strip at rest in the air).
    #[inline(always)]
    fn strip_sums<const L: usize>(
        &self,
        u: &StripInflow<L>,
        rotational: impl Fn(&StripConst, f64, usize) -> f64,
    ) -> [[f64; L]; 5] {
        const { assert!(L <= 2, "the strip constants are stored for two lanes") };
        let (mut fx, mut fz, mut mx, mut my, mut mz) =
            ([0.0; L], [0.0; L], [0.0; L], [0.0; L], [0.0; L]);
        // Two passes over each chunk of strips: first the inflow and the table lookup
        // (independent from strip to strip, so the divisions overlap), then the
        // coefficients, forces and sums.
        const CHUNK: usize = 8;
        for chunk in self.strips.chunks(CHUNK) {
            // (entries past the chunk's end repeat its last strip and are not used)
            let located: [Located<L>; CHUNK] = std::array::from_fn(|i| {
                let (ux, uz) = u.at(&chunk[i.min(chunk.len() - 1)]);
                self.fits.locate(ux.map(f64::abs), uz.map(f64::abs))
            });
            for (s, &(z, piece)) in chunk.iter().zip(located.iter()) {
                let (ux, uz) = u.at(s);
                let v2: [f64; L] = std::array::from_fn(|l| ux[l] * ux[l] + uz[l] * uz[l]);
                // a strip (lane) at rest in the air carries no load
                let active = v2.map(|v2| v2 > 1e-24);
                if !active.iter().any(|a| *a) {
                    continue;
                }
                let v = v2.map(f64::sqrt);
                let (aux, auz) = (ux.map(f64::abs), uz.map(f64::abs));
                let c = self.fits.evaluate_at(z, piece);
                // everything below is the same operation in every lane
                let lanes = |f: &dyn Fn(usize) -> f64| -> [f64; L] { std::array::from_fn(f) };
                let (cl, cd) = (c.map(|c| c.0), c.map(|c| c.1));
                let q = lanes(&|l| s.half_rho_area[l] * v[l]);
                // lift: sgn(ux uz)(uz x − ux z)/V, drag: −u/V; q·V = ½ρV²dS
                // (|u_z| sgn u_x is `copysign`, exact and branch-free)
                let ftx = lanes(&|l| q[l] * (cl[l] * auz[l].copysign(ux[l]) - cd[l] * ux[l]));
                let ftz = lanes(&|l| q[l] * (-cl[l] * aux[l].copysign(uz[l]) - cd[l] * uz[l]));
                let frz = lanes(&|l| rotational(s, v[l], l));
                // an inactive lane's values (possibly NaN) are replaced by exact zeros
                let (ftx, ftz, frz) = if active.iter().all(|a| *a) {
                    (ftx, ftz, frz)
                } else {
                    let mask = active.map(|a| (a as u64).wrapping_neg());
                    let keep = |f: [f64; L]| lanes(&|l| f64::from_bits(f[l].to_bits() & mask[l]));
                    (keep(ftx), keep(ftz), keep(frz))
                };
                fx = lanes(&|l| fx[l] + ftx[l]);
                fz = lanes(&|l| fz[l] + (ftz[l] + frz[l]));
                // moment of (F_x, 0, F_z) applied at (x_cp, ±r, 0) about the hinge
                mx = lanes(&|l| mx[l] + s.radius[l] * (ftz[l] + frz[l]));
                my = lanes(&|l| my[l] - (s.x_trans[l] * ftz[l] + s.x_rot[l] * frz[l]));
                mz = lanes(&|l| mz[l] - s.radius[l] * ftx[l]);
            }
        }
        [fx, fz, mx, my, mz]
    }
}

/// A strip's coefficient-table location `(z, piece)`, `L` lanes.
type Located<const L: usize> = ([f64; L], [u64; L]);

/// Inflow `u(r) = A + r B` (wing axes) of `L` wings, one per lane.
struct StripInflow<const L: usize> {
    ax: [f64; L],
    az: [f64; L],
    bx: [f64; L],
    bz: [f64; L],
}

impl<const L: usize> StripInflow<L> {
    /// `(u_x, u_z)` at strip `s`.
    #[inline(always)]
    fn at(&self, s: &StripConst) -> ([f64; L], [f64; L]) {
        (
            std::array::from_fn(|l| self.ax[l] + s.radius[l] * self.bx[l]),
            std::array::from_fn(|l| self.az[l] + s.radius[l] * self.bz[l]),
        )
    }
}

/// `a · b`, written out.
#[inline(always)]
fn dot3(a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    a.x * b.x + a.y * b.y + a.z * b.z
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    #[test]
    fn coefficient_fits_at_a_few_angles() {
        // Values of Usherwood & Ellington's fits (computed independently).
        let cases = [
            (0.0, 0.0000, 0.0411),
            (20.0, 0.7030, 0.2251),
            (45.0, 1.2995, 1.0912),
            (50.0, 1.3374, 1.3347),
            (90.0, 0.2249, 3.2298),
        ];
        for (a, cl, cd) in cases {
            assert!((lift_coefficient(a) - cl).abs() < 1e-3, "C_L({a})");
            assert!((drag_coefficient(a) - cd).abs() < 1e-3, "C_D({a})");
        }
        // Maximum lift near 50°, drag increasing monotonically.
        let (amax, _) = (0..=900)
            .map(|i| (i as f64 / 10.0, lift_coefficient(i as f64 / 10.0)))
            .fold((0.0, f64::MIN), |acc, x| if x.1 > acc.1 { x } else { acc });
        assert!((amax - 51.0).abs() < 3.0, "max lift at {amax}");
    }

    #[test]
    fn chebyshev_fits_match_regularised_formulas() {
        for window in [0.0, 10.0, 20.0] {
            let fits = CoefficientFits::new(window);
            let mut worst: f64 = 0.0;
            for i in 0..=4000 {
                let a = FRAC_PI_2 * i as f64 / 4000.0;
                let (ax, az) = (a.cos(), a.sin());
                let (cl, cd) = fits.evaluate(ax * 3.7, az * 3.7);
                let (el, ed) = regularised_coefficients(a.to_degrees(), window);
                worst = worst.max((cl - el).abs()).max((cd - ed).abs());
            }
            assert!(worst < 1e-8, "window {window}: worst fit error {worst}");
        }
    }

    /// Inside the windows the coefficients have the plate's parity (lift odd, drag even
    /// about 0° and 90°); outside they are the fits exactly.
    #[test]
    fn regularisation_restores_plate_symmetry() {
        let (cl90, _) = regularised_coefficients(90.0, 10.0);
        assert!(cl90.abs() < 1e-12, "C_L(90) = {cl90}");
        assert!((lift_coefficient(90.0) - 0.2249).abs() < 1e-3);
        let (cl0, _) = regularised_coefficients(0.0, 10.0);
        assert!(cl0.abs() < 1e-12);
        // zero slope of drag at 0° and 90° (one-sided differences, second order)
        let h = 1e-3;
        for a0 in [0.0, 90.0] {
            let s = if a0 == 0.0 { 1.0 } else { -1.0 };
            let d = |k: f64| regularised_coefficients(a0 + s * k * h, 10.0).1;
            let slope = (-3.0 * d(0.0) + 4.0 * d(1.0) - d(2.0)) / (2.0 * h);
            assert!(slope.abs() < 1e-5, "drag slope at {a0}: {slope}");
        }
        for a in [10.0, 30.0, 50.0, 80.0] {
            let (cl, cd) = regularised_coefficients(a, 10.0);
            assert_eq!((cl, cd), (lift_coefficient(a), drag_coefficient(a)));
        }
        // the modification is small where it acts
        for i in 0..=100 {
            let a = 80.0 + 0.1 * i as f64;
            let (cl, cd) = regularised_coefficients(a, 10.0);
            assert!((cl - lift_coefficient(a)).abs() <= 0.23);
            assert!((cd - drag_coefficient(a)).abs() / drag_coefficient(a) < 0.06);
        }
    }

    #[test]
    fn rotational_coefficient_table_interpolates() {
        let t = RotationalCoefficient::Table {
            omega_hat: vec![0.0, 1.0],
            x0_hat: vec![0.0, 0.5],
            values: vec![vec![1.0, 2.0], vec![3.0, 4.0]],
        };
        assert!((t.value(0.5, 0.25) - 2.5).abs() < 1e-15);
        assert!((t.value(9.0, -1.0) - 3.0).abs() < 1e-15);
        assert!((RotationalCoefficient::Theory.value(0.3, 0.25) - PI * 0.5).abs() < 1e-15);
    }
}
