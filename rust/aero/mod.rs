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
//!   With [`RotationalRate::EffectiveAngle`] the rate is that of the strip's effective
//!   angle, `ω_y + (u × a)_y/V²` in effect, so `V α̇` stays finite as `V → 0` with a limit
//!   that depends on the direction from which the inflow vanishes: the load is
//!   discontinuous at zero inflow (zero exactly at it). The held, resting body's
//!   wings reach zero inflow at every reversal of the sinusoidal set, where the one-wingbeat
//!   map then jumps by O(step) (docs/continuity.md).
//!
//! Translational forces act at `translational_cp_x_hat` of the chord behind the leading
//! edge, the rotational force at `rotational_cp_x_hat` (defaults: quarter chord and mid
//! chord).

use crate::conventions::{effective_angle_rate, RotationalRate};
use crate::error::{require_in_range, require_non_negative, require_positive, CoreResult};
use crate::lanes::{arr, Lane, LaneMask};
use crate::morphology::WingGeometry;
use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

mod coefficients;

pub use coefficients::{
    drag_coefficient, lift_coefficient, regularised_coefficients, CoefficientFits,
    RotationalCoefficient,
};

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
    /// The rate α̇ of the rotational force (the study's eq 8): `wing_spin`, the wing's
    /// absolute angular velocity about its span [default], or `effective_angle`, the rate
    /// of eq 14's effective angle of attack of each strip. See [`RotationalRate`].
    pub rotational_rate: RotationalRate,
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
            rotational_rate: RotationalRate::WingSpin,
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
pub struct WingFlowInput<T = f64> {
    /// Rotation wing axes → body axes.
    pub body_from_wing: Matrix3<T>,
    /// Hinge position relative to the body centre of mass, m.
    pub hinge: Vector3<T>,
    /// +1 for the right wing, −1 for the left (the left wing's span runs along −y_w).
    pub side: f64,
    /// Velocity of the hinge point relative to the air, m/s: `v + ω × hinge − wind`.
    pub hinge_air_velocity: Vector3<T>,
    /// Absolute angular velocity of the wing, rad/s: `ω_body + Ω_wing`.
    pub wing_angular_velocity: Vector3<T>,
    /// Inertial acceleration of the span-axis point at radius r, `A + r B` (`[A, B]`,
    /// m/s² and 1/s², body axes; the body's own accelerations left out, see
    /// [`crate::conventions::span_point_acceleration`]). Used only by
    /// [`RotationalRate::EffectiveAngle`] ([`AeroModel::needs_span_acceleration`]); zeros
    /// otherwise.
    pub span_acceleration: [Vector3<T>; 2],
}

/// Aerodynamic loads of one wing, body axes.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct WingLoads<T: Lane = f64> {
    /// Total aerodynamic force, N.
    pub force: Vector3<T>,
    /// Moment about the body centre of mass, N·m.
    pub moment: Vector3<T>,
}

/// The blade-element model of one wing planform (both wings share it).
#[derive(Debug, Clone, PartialEq)]
pub struct AeroModel {
    strips: Vec<StripConst>,
    fits: CoefficientFits,
    rotational: RotationalCoefficient,
    rotational_force: bool,
    rotational_rate: RotationalRate,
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
            rotational_rate: config.rotational_rate,
            x0_hat: wing.x0_hat,
            c_rot_const: config.rotational_coefficient.value(0.0, wing.x0_hat),
            rate_independent: config.rotational_coefficient.is_rate_independent(),
        })
    }

    /// The `(C_L, C_D)` fits used in the hot path.
    pub fn fits(&self) -> &CoefficientFits {
        &self.fits
    }

    /// Whether [`WingFlowInput::span_acceleration`] is used (the rotational force with
    /// [`RotationalRate::EffectiveAngle`]).
    pub fn needs_span_acceleration(&self) -> bool {
        self.rotational_force && self.rotational_rate == RotationalRate::EffectiveAngle
    }

    /// The rate α̇ (rad/s) the rotational force of the strip at `radius_m` uses: the
    /// wing's spin ω_y, or the rate of the strip's effective angle of attack
    /// (`atan2(u_z, u_x)` of its inflow) per [`AeroConfig::rotational_rate`].
    pub fn rotation_rate_at_radius(&self, w: &WingFlowInput, radius_m: f64) -> f64 {
        let (ax, az, bx, bz, omy) = Self::inflow_coefficients(w);
        match self.rotational_rate {
            RotationalRate::WingSpin => omy,
            RotationalRate::EffectiveAngle => {
                let e = EffectiveRateTerms::new(w);
                e.rate(omy, ax + radius_m * bx, az + radius_m * bz, radius_m)
            }
        }
    }

    /// Chordwise and normal components `(u_x, u_z)` (wing axes, m/s) of the velocity
    /// relative to the air of the span-axis point at `radius_m`, spanwise part removed.
    /// They are affine in the radius: `u = A + r B`, which the hot path exploits.
    #[cfg(test)]
    pub(crate) fn inflow_at_radius(w: &WingFlowInput, radius_m: f64) -> (f64, f64) {
        let (ax, az, bx, bz, _) = Self::inflow_coefficients(w);
        (ax + radius_m * bx, az + radius_m * bz)
    }

    /// `(A_x, A_z, B_x, B_z, ω_y)`: the inflow `u(r) = A + r B` in wing axes and the
    /// wing's absolute angular velocity about its own y axis.
    #[inline(always)]
    fn inflow_coefficients<T: Lane>(w: &WingFlowInput<T>) -> (T, T, T, T, T) {
        let r = &w.body_from_wing;
        let col = |j: usize| Vector3::new(r[(0, j)], r[(1, j)], r[(2, j)]);
        let (xw, yw, zw) = (col(0), col(1), col(2));
        // point velocity = hinge velocity + ω_wing × (side · r · ŷ_w)
        let ax = dot3(&xw, &w.hinge_air_velocity);
        let az = dot3(&zw, &w.hinge_air_velocity);
        // ω_wing in wing axes
        let om = &w.wing_angular_velocity;
        let (omx, omy, omz) = (dot3(&xw, om), dot3(&yw, om), dot3(&zw, om));
        (ax, az, T::splat(-w.side) * omz, T::splat(w.side) * omx, omy)
    }

    /// Aerodynamic force and moment (about the body centre of mass) of one wing, body axes.
    #[inline]
    pub fn wing_loads(&self, w: &WingFlowInput) -> WingLoads {
        let [loads] = self.loads([w]);
        loads
    }

    /// [`AeroModel::wing_loads`] of two wings at once (the same numbers): their strips are
    /// independent, so they are summed side by side, one wing per lane.
    #[inline]
    pub fn wing_loads_pair(&self, w: [&WingFlowInput; 2]) -> [WingLoads; 2] {
        self.loads(w)
    }

    /// [`AeroModel::wing_loads_pair`] lane by lane.
    #[inline(always)]
    pub(crate) fn wing_loads_pair_lanes<T: Lane>(
        &self,
        w: [&WingFlowInput<T>; 2],
    ) -> [WingLoads<T>; 2] {
        self.loads(w)
    }

    /// Loads of `L` wings, strips summed lane by lane.
    #[inline(always)]
    fn loads<T: Lane, const L: usize>(&self, w: [&WingFlowInput<T>; L]) -> [WingLoads<T>; L] {
        let coeffs: [_; L] = arr(|l| Self::inflow_coefficients(w[l]));
        let inflow: StripInflow<T, L> = StripInflow {
            ax: arr(|l| coeffs[l].0),
            az: arr(|l| coeffs[l].1),
            bx: arr(|l| coeffs[l].2),
            bz: arr(|l| coeffs[l].3),
        };
        let omega_y: [T; L] = arr(|l| coeffs[l].4);
        // The rotational-force variant is chosen once, not per strip: each branch inlines
        // its own strip loop with the variant known (one loop matching the variant in
        // every strip, with the spills around that jump, cost the scalar RK4 step 6 % more
        // instructions: 14.05k against 13.25k, callgrind, portable build).
        let sums = if !self.rotational_force {
            self.strip_sums(&inflow, Rotational::Off)
        } else if self.rotational_rate == RotationalRate::EffectiveAngle {
            let terms = arr(|l| EffectiveRateTerms::new(w[l]));
            self.strip_sums(&inflow, Rotational::EffectiveAngle(terms, omega_y))
        } else if self.rate_independent {
            self.strip_sums(
                &inflow,
                Rotational::Constant(T::splat(self.c_rot_const), omega_y),
            )
        } else {
            self.strip_sums(&inflow, Rotational::RateDependent(omega_y))
        };
        arr(|l| {
            let [fx, fz, mx, my, mz] = [sums[0][l], sums[1][l], sums[2][l], sums[3][l], sums[4][l]];
            let w = w[l];
            let r = &w.body_from_wing;
            // the strips sit at side · r on the span axis: side = ±1 scales the x and z
            // moment sums exactly
            let side = T::splat(w.side);
            let (mx, mz) = (side * mx, side * mz);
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
    /// `u(r) = A + r B`; `rot` says how the rotational force (along z_w) of each
    /// strip follows from its speed V (discarded where `V² ≤ 1e-24`, a strip at rest in the air).
    #[inline(always)]
    fn strip_sums<T: Lane, const L: usize>(
        &self,
        u: &StripInflow<T, L>,
        rot: Rotational<T, L>,
    ) -> [[T; L]; 5] {
        const { assert!(L <= 2, "the strip constants are stored for two lanes") };
        let z = [T::zero(); L];
        let (mut fx, mut fz, mut mx, mut my, mut mz) = (z, z, z, z, z);
        // Two passes over each chunk of strips: first the inflow and the table lookup
        // (independent from strip to strip, so the divisions overlap), then the
        // coefficients, forces and sums.
        const CHUNK: usize = 8;
        let locate = |s: &StripConst| -> Located<T, L> {
            let (ux, uz) = u.at(s);
            self.fits.locate(arr(|l| ux[l].abs()), arr(|l| uz[l].abs()))
        };
        for chunk in self.strips.chunks(CHUNK) {
            // only the chunk's strips are located (the default wing has 5: locating a full
            // chunk of 8 cost the scalar RK4 step 5 % more instructions, 13.25k against
            // 12.61k); the entries past its end keep the first strip's and are not used
            let mut located: [Located<T, L>; CHUNK] = [locate(&chunk[0]); CHUNK];
            for (slot, s) in located.iter_mut().zip(chunk).skip(1) {
                *slot = locate(s);
            }
            for (s, &(z, piece)) in chunk.iter().zip(located.iter()) {
                let (ux, uz) = u.at(s);
                let v2: [T; L] = arr(|l| ux[l] * ux[l] + uz[l] * uz[l]);
                // a strip (lane) at rest in the air carries no load
                let active: [T::Mask; L] = arr(|l| v2[l].gt(T::splat(1e-24)));
                if !active.iter().any(|a| a.any()) {
                    continue;
                }
                let v: [T; L] = arr(|l| v2[l].sqrt());
                let (aux, auz): ([T; L], [T; L]) = (arr(|l| ux[l].abs()), arr(|l| uz[l].abs()));
                let c = self.fits.evaluate_at(z, piece);
                // everything below is the same operation in every lane
                let (cl, cd): ([T; L], [T; L]) = (arr(|l| c[l].0), arr(|l| c[l].1));
                let q: [T; L] = arr(|l| T::splat(s.half_rho_area[l]) * v[l]);
                // lift: sgn(ux uz)(uz x − ux z)/V, drag: −u/V; q·V = ½ρV²dS
                // (|u_z| sgn u_x is `copysign`, exact and branch-free)
                let ftx: [T; L] = arr(|l| q[l] * (cl[l] * auz[l].copysign(ux[l]) - cd[l] * ux[l]));
                let ftz: [T; L] = arr(|l| q[l] * (-cl[l] * aux[l].copysign(uz[l]) - cd[l] * uz[l]));
                let frz: [T; L] = match rot {
                    Rotational::Off => [T::zero(); L],
                    Rotational::Constant(c_rot, omega_y) => {
                        arr(|l| T::splat(s.minus_rho_chord_area[l]) * v[l] * c_rot * omega_y[l])
                    }
                    Rotational::RateDependent(omega_y) => arr(|l| {
                        T::from_fn(|i| {
                            let (v, omega_y) = (v[l].lane(i), omega_y[l].lane(i));
                            if v > 0.0 {
                                let c_rot =
                                    self.rotational.value(omega_y * s.chord / v, self.x0_hat);
                                s.minus_rho_chord_area[l] * v * c_rot * omega_y
                            } else {
                                0.0 // an inactive lane (masked below)
                            }
                        })
                    }),
                    Rotational::EffectiveAngle(terms, omega_y) => arr(|l| {
                        let rate = terms[l].rate(omega_y[l], ux[l], uz[l], s.radius[l]);
                        let c_rot = if self.rate_independent {
                            T::splat(self.c_rot_const)
                        } else {
                            T::from_fn(|i| {
                                let (rate, v) = (rate.lane(i), v[l].lane(i));
                                self.rotational.value(rate * s.chord / v, self.x0_hat)
                            })
                        };
                        let f = T::splat(s.minus_rho_chord_area[l]) * v[l] * c_rot * rate;
                        // an inactive lane (masked below)
                        T::select(v[l].gt(T::zero()), f, T::zero())
                    }),
                };
                // an inactive lane's values (possibly NaN) are replaced by exact zeros
                let (ftx, ftz, frz) = if active.iter().all(|a| a.all()) {
                    (ftx, ftz, frz)
                } else {
                    let keep = |f: [T; L]| -> [T; L] { arr(|l| f[l].keep(active[l])) };
                    (keep(ftx), keep(ftz), keep(frz))
                };
                let c = T::splat;
                fx = arr(|l| fx[l] + ftx[l]);
                fz = arr(|l| fz[l] + (ftz[l] + frz[l]));
                // moment of (F_x, 0, F_z) applied at (x_cp, ±r, 0) about the hinge
                mx = arr(|l| mx[l] + c(s.radius[l]) * (ftz[l] + frz[l]));
                my = arr(|l| my[l] - (c(s.x_trans[l]) * ftz[l] + c(s.x_rot[l]) * frz[l]));
                mz = arr(|l| mz[l] - c(s.radius[l]) * ftx[l]);
            }
        }
        [fx, fz, mx, my, mz]
    }
}

/// The rotational force of a strip sum: none, `C_rot` constant (with the wings' spanwise
/// angular velocities `ω_y`), or `C_rot(ω̂)` from the table, lane by lane.
#[derive(Clone, Copy)]
enum Rotational<T, const L: usize> {
    Off,
    Constant(T, [T; L]),
    RateDependent([T; L]),
    /// The effective-angle rate ([`RotationalRate::EffectiveAngle`]).
    EffectiveAngle([EffectiveRateTerms<T>; L], [T; L]),
}

/// One wing's terms of the effective-angle rate ([`effective_angle_rate`]), wing axes:
/// the span-point acceleration `A + r B` (x and z), the spanwise inflow (constant along
/// the span) and the wing's angular velocity about x and z.
#[derive(Debug, Clone, Copy)]
struct EffectiveRateTerms<T> {
    a: [T; 2],
    b: [T; 2],
    u_y: T,
    omega_xz: [T; 2],
}

impl<T: Lane> EffectiveRateTerms<T> {
    #[inline(always)]
    fn new(w: &WingFlowInput<T>) -> Self {
        let r = &w.body_from_wing;
        let col = |j: usize| Vector3::new(r[(0, j)], r[(1, j)], r[(2, j)]);
        let (xw, yw, zw) = (col(0), col(1), col(2));
        let [acc_a, acc_b] = &w.span_acceleration;
        let om = &w.wing_angular_velocity;
        EffectiveRateTerms {
            a: [dot3(&xw, acc_a), dot3(&zw, acc_a)],
            b: [dot3(&xw, acc_b), dot3(&zw, acc_b)],
            u_y: dot3(&yw, &w.hinge_air_velocity),
            omega_xz: [dot3(&xw, om), dot3(&zw, om)],
        }
    }

    /// The effective-angle rate at radius `r` with inflow `(u_x, u_z)` and spin `ω_y`.
    #[inline(always)]
    fn rate(&self, omega_y: T, ux: T, uz: T, r: f64) -> T {
        let r = T::splat(r);
        let acc = [self.a[0] + r * self.b[0], self.a[1] + r * self.b[1]];
        let [ox, oz] = self.omega_xz;
        effective_angle_rate([ux, self.u_y, uz], acc, [ox, omega_y, oz])
    }
}

/// A strip's coefficient-table location `(z, piece)`, `L` lanes.
type Located<T, const L: usize> = ([T; L], [<T as Lane>::Index; L]);

/// Inflow `u(r) = A + r B` (wing axes) of `L` wings, one per lane.
struct StripInflow<T, const L: usize> {
    ax: [T; L],
    az: [T; L],
    bx: [T; L],
    bz: [T; L],
}

impl<T: Lane, const L: usize> StripInflow<T, L> {
    /// `(u_x, u_z)` at strip `s`.
    #[inline(always)]
    fn at(&self, s: &StripConst) -> ([T; L], [T; L]) {
        (
            arr(|l| self.ax[l] + T::splat(s.radius[l]) * self.bx[l]),
            arr(|l| self.az[l] + T::splat(s.radius[l]) * self.bz[l]),
        )
    }
}

/// `a · b`, written out.
#[inline(always)]
fn dot3<T: Lane>(a: &Vector3<T>, b: &Vector3<T>) -> T {
    a.x * b.x + a.y * b.y + a.z * b.z
}

#[cfg(test)]
mod tests;
