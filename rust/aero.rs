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
#[derive(Debug, Clone, Copy, PartialEq)]
struct PolyPiece {
    mid: f64,
    inv_half: f64,
    coeffs: [[f64; POLY_N]; 2],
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
            coeffs,
        }
    }

    /// Estrin evaluation of both polynomials (short dependency chains).
    #[inline(always)]
    fn eval(&self, z: f64) -> (f64, f64) {
        let x = (z - self.mid) * self.inv_half;
        let x2 = x * x;
        let x4 = x2 * x2;
        let x8 = x4 * x4;
        let e = |c: &[f64; POLY_N]| {
            let p01 = c[0] + c[1] * x;
            let p23 = c[2] + c[3] * x;
            let p45 = c[4] + c[5] * x;
            let p67 = c[6] + c[7] * x;
            let p89 = c[8] + c[9] * x;
            let p1011 = c[10] + c[11] * x;
            (p01 + p23 * x2) + (p45 + p67 * x2) * x4 + (p89 + p1011 * x2) * x8
        };
        (e(&self.coeffs[0]), e(&self.coeffs[1]))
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
    /// z at the edge of the symmetry window, tan(window).
    z_window: f64,
    /// NEAR_PIECES / z_window.
    near_scale: f64,
    /// FAR_PIECES / (1 − z_window).
    far_scale: f64,
    /// `[branch][piece]`: branch 0 shallow, 1 steep; the window's pieces, then the far ones.
    pieces: [[PolyPiece; NEAR_PIECES + FAR_PIECES]; 2],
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
            z_window: zw,
            near_scale: if zw > 0.0 {
                NEAR_PIECES as f64 / zw
            } else {
                0.0
            },
            far_scale: FAR_PIECES as f64 / (1.0 - zw),
            pieces: [branch(false), branch(true)],
        }
    }

    /// The symmetry window, degrees.
    pub fn window_deg(&self) -> f64 {
        self.window_deg
    }

    /// `(C_L, C_D)` of the inflow whose absolute chordwise and normal components are
    /// `ax = |u_x|`, `az = |u_z|` (not both zero).
    #[inline(always)]
    pub fn evaluate(&self, ax: f64, az: f64) -> (f64, f64) {
        let steep = az > ax;
        let z = ax.min(az) / ax.max(az);
        let piece = if z < self.z_window {
            ((z * self.near_scale) as usize).min(NEAR_PIECES - 1)
        } else {
            NEAR_PIECES + (((z - self.z_window) * self.far_scale) as usize).min(FAR_PIECES - 1)
        };
        self.pieces[steep as usize][piece].eval(z)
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

/// Precomputed per-strip constants.
#[derive(Debug, Clone, PartialEq)]
struct StripConst {
    /// Mid-span radius, m.
    radius: f64,
    /// ½ ρ dS, kg/m.
    half_rho_area: f64,
    /// ρ c dS, kg/m (rotational force per unit V ω_y).
    rho_chord_area: f64,
    /// Local chord, m.
    chord: f64,
    /// Chordwise position of the translational centre of pressure in wing axes, m.
    x_trans: f64,
    /// Chordwise position of the rotational centre of pressure in wing axes, m.
    x_rot: f64,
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
            .map(|s| StripConst {
                radius: s.radius_m,
                half_rho_area: 0.5 * rho * s.area_m2,
                rho_chord_area: rho * s.chord_m * s.area_m2,
                chord: s.chord_m,
                x_trans: (wing.x0_hat - config.translational_cp_x_hat) * s.chord_m,
                x_rot: (wing.x0_hat - config.rotational_cp_x_hat) * s.chord_m,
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
        let xw = r.column(0);
        let zw = r.column(2);
        // point velocity = hinge velocity + ω_wing × (side · r · ŷ_w)
        let ax = xw.dot(&w.hinge_air_velocity);
        let az = zw.dot(&w.hinge_air_velocity);
        let om = r.transpose() * w.wing_angular_velocity; // wing axes
        (ax, az, -w.side * om.z, w.side * om.x, om.y)
    }

    /// Aerodynamic force and moment (about the body centre of mass) of one wing, body axes.
    #[inline]
    pub fn wing_loads(&self, w: &WingFlowInput) -> WingLoads {
        let r = &w.body_from_wing;
        let (ax, az, bx, bz, omega_y) = Self::inflow_coefficients(w);
        let (mut fx, mut fz, mut mx, mut my, mut mz) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for s in &self.strips {
            let ux = ax + s.radius * bx;
            let uz = az + s.radius * bz;
            let v2 = ux * ux + uz * uz;
            if v2 <= 1e-24 {
                continue;
            }
            let v = v2.sqrt();
            let (aux, auz) = (ux.abs(), uz.abs());
            let (cl, cd) = self.fits.evaluate(aux, auz);
            let q = s.half_rho_area * v;
            // lift: sgn(ux uz)(uz x − ux z)/V, drag: −u/V; q·V = ½ρV²dS
            let ftx = q * (cl * auz * ux.signum() - cd * ux);
            let ftz = q * (-cl * aux * uz.signum() - cd * uz);
            let mut frz = 0.0;
            if self.rotational_force {
                let c_rot = if self.rate_independent {
                    self.c_rot_const
                } else {
                    self.rotational.value(omega_y * s.chord / v, self.x0_hat)
                };
                frz = -s.rho_chord_area * v * c_rot * omega_y;
            }
            let sr = w.side * s.radius;
            fx += ftx;
            fz += ftz + frz;
            // moment of (F_x, 0, F_z) applied at (x_cp, ±r, 0) about the hinge
            mx += sr * (ftz + frz);
            my -= s.x_trans * ftz + s.x_rot * frz;
            mz -= sr * ftx;
        }
        let force = r * Vector3::new(fx, 0.0, fz);
        let moment_hinge = r * Vector3::new(mx, my, mz);
        WingLoads {
            force,
            moment: moment_hinge + w.hinge.cross(&force),
        }
    }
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
