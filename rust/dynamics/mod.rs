//! Equations of motion of the body with two prescribed-motion wings (MODEL.md §5).
//!
//! Newton–Euler for each of the three rigid bodies (the body — head, thorax and abdomen
//! fixed together — and two wings), with the wing joint reactions eliminated, written about
//! the body centre of mass O in body axes. With `c = Σ_k m_k r_k` the wings' first moment
//! about O, `M` the total mass and `I_O` the instantaneous composite inertia about O,
//!
//! ```text
//!   M v̇ + ω̇ × c            = F_ext − M ω×v − ω×(ω×c) − Σ_k m_k (2 ω×ṙ_k + r̈_k)
//!   c × v̇ + I_O ω̇          = M_ext − ω×I_b ω − Σ_k [ m_k r_k × (ω×v + ω×(ω×r_k) + 2ω×ṙ_k + r̈_k)
//!                                                  + J_k (Ω̇_k + ω×Ω_k) + ω_k × J_k ω_k ]
//! ```
//! where r_k(t) is wing k's centre of mass relative to O, ṙ_k, r̈_k its prescribed motion
//! relative to the body, J_k its inertia about its own centre of mass, Ω_k its angular
//! velocity relative to the body and ω_k = ω + Ω_k. This 6×6 system (the composite
//! `I_B + Σ X_kᵀ I_k X_k` of MODEL.md, its right-hand side the same bias terms) changes with
//! the wing angles at every instant; it is solved exactly by a 3×3 Schur complement.
//!
//! The state ([`State`]): inertial position X, Y, Z of O (m, Z down), attitude quaternion
//! `[w, x, y, z]` (body → inertial), body-axis velocity u, v, w of O (m/s) and body angular
//! velocity p, q, r (rad/s).

use crate::aero::{AeroModel, WingFlowInput, WingLoads};
use crate::config::ModelConfig;
use crate::conventions::span_point_acceleration;
use crate::error::CoreResult;
use crate::kinematics::{AbdomenAngles, WingAngles};
use crate::lanes::{F64x4, Lane, LaneMask};
use crate::math::{
    mat3_inverse_or_zero, mat3_mul, mat3_vec, point_inertia, quat_derivative, quat_to_matrix,
    rotate_symmetric, sin_cos_lanes, skew_times, solve_sym3,
};
use crate::morphology::{AbdomenGeometry, Morphology};
use crate::state::{State, StateDerivative};
use crate::units::Units;
use nalgebra::{Matrix3, Vector3};

mod abdomen;
mod constraint;
mod wing;

pub use constraint::{Constraint, Dof};
pub use wing::WingFrame;
use wing::{splat_matrix, splat_vector, WingBody, WingTerms};

/// Force and moment on the body from outside the model (disturbance pulses), and the wind.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ExternalInputs<T: Lane = f64> {
    /// Force at the body centre of mass, body axes, N.
    pub force_body: Vector3<T>,
    /// Moment about the body centre of mass, body axes, N·m.
    pub moment_body: Vector3<T>,
    /// Wind velocity, inertial axes, m/s (uniform over the moth).
    pub wind_inertial: Vector3<T>,
}

impl ExternalInputs<F64x4> {
    /// Four inputs side by side (lane `l` = `inputs[l]`).
    #[inline(always)]
    pub fn gather(inputs: &[ExternalInputs; 4]) -> ExternalInputs<F64x4> {
        let v = |f: &dyn Fn(&ExternalInputs) -> Vector3<f64>| {
            let c = |i: usize| F64x4(crate::lanes::lanes4(|l| f(&inputs[l])[i]));
            Vector3::new(c(0), c(1), c(2))
        };
        ExternalInputs {
            force_body: v(&|e| e.force_body),
            moment_body: v(&|e| e.moment_body),
            wind_inertial: v(&|e| e.wind_inertial),
        }
    }
}

/// Aerodynamic loads of one derivative evaluation, body axes.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct AeroLoads<T: Lane = f64> {
    /// `[right, left]` wing loads (moments about the body centre of mass).
    pub wings: [WingLoads<T>; 2],
    /// Total aerodynamic force, N.
    pub force: Vector3<T>,
    /// Total aerodynamic moment about the body centre of mass, N·m.
    pub moment: Vector3<T>,
}

/// Momentum and energy of the five bodies.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MomentumEnergy {
    /// Total linear momentum, inertial axes, kg·m/s.
    pub linear_momentum: Vector3<f64>,
    /// Total angular momentum about the inertial origin, inertial axes, kg·m²/s.
    pub angular_momentum: Vector3<f64>,
    /// Kinetic energy, J.
    pub kinetic_energy: f64,
    /// Gravitational potential energy (zero at Z = 0, Z down), J.
    pub potential_energy: f64,
    /// Centre of mass of the whole system, inertial axes, m.
    pub system_cm: Vector3<f64>,
}

/// The time-only part of the equations of motion at one instant (see
/// [`Model::time_point`]). Body axes, SI.
#[derive(Debug, Clone, Copy)]
pub struct TimePoint<T: Lane = f64> {
    /// Wing angles at this instant.
    pub angles: [WingAngles<T>; 2],
    /// Wing frames at this instant.
    pub frames: [WingFrame<T>; 2],
    /// External inputs at this instant.
    pub ext: ExternalInputs<T>,
    /// Total mass M, kg.
    pub(crate) mass: T,
    /// 1/M, 1/kg.
    pub(crate) inv_mass: T,
    /// c = Σ m_k r_k, kg·m.
    pub(crate) first_moment: Vector3<T>,
    /// Σ m_k ṙ_k, kg·m/s.
    pub(crate) first_moment_rate: Vector3<T>,
    /// Composite inertia about the body centre of mass, kg·m².
    pub(crate) inertia_o: Matrix3<T>,
    /// Inverse of the Schur complement I_O − (|c|² I − c cᵀ)/M.
    pub(crate) inertia_solve: Matrix3<T>,
    /// Generalised inertia of the constrained DOF (kg or kg·m²).
    pub(crate) axis_inertia: T,
    /// −Σ m_k r̈_k, N.
    pub(crate) force_kin: Vector3<T>,
    /// −Σ (m_k r_k × r̈_k + J_k Ω̇_k + Ω_k × J_k Ω_k), N·m.
    pub(crate) moment_kin: Vector3<T>,
    /// Matrix of the terms linear in ω (Coriolis of the wing motion), N·m·s.
    pub(crate) omega_linear: Matrix3<T>,
    /// Σ J_k Ω_k, kg·m²/s.
    pub(crate) wing_spin_momentum: Vector3<T>,
}

/// The physical model: mass properties, aerodynamics, gravity and the motion constraint.
/// Immutable during a run; the time-varying parts (kinematics, wind, pulses) are inputs.
#[derive(Debug, Clone, PartialEq)]
pub struct Model {
    morphology: Morphology,
    wings: [WingBody; 2],
    /// The thorax–abdomen joint and the mass data it separates.
    abdomen_geometry: AbdomenGeometry,
    /// The abdomen as a prescribed-motion body (its local axes are the body axes at zero
    /// angles; `hinge` is the joint).
    abdomen: WingBody,
    /// The abdomen's centre of mass relative to the joint in joint axes (`Aᵀ` of
    /// `abdomen.cm_local`), m.
    abdomen_cm_joint: Vector3<f64>,
    aero: AeroModel,
    aero_on: bool,
    /// Gravitational acceleration applied, m/s² (0 when gravity is off).
    gravity: f64,
    constraint: Constraint,
    /// Unit axis of the constrained DOF, body axes.
    constraint_axis: Vector3<f64>,
    body_from_sp: Matrix3<f64>,
    /// The left wing is the mirror image of the right in the body's x-z plane (mass data,
    /// hinge) and the stroke plane contains the body's y axis, so symmetric angles give
    /// mirrored frames.
    mirror_symmetric: bool,
    units: Units,
    config: ModelConfig,
}

impl Model {
    /// Builds the model of a validated configuration, in free flight.
    pub fn new(config: &ModelConfig) -> CoreResult<Model> {
        config.validate()?;
        let morphology = Morphology::new(&config.body, &config.wing)?;
        let aero = AeroModel::new(&config.aero, &morphology.wing)?;
        let w = &morphology.wing;
        let mirror = Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, 1.0));
        let wings = [
            WingBody {
                mass: w.mass_kg,
                cm_local: w.cm_local_m,
                inertia_local: w.inertia_local_kgm2,
                hinge: morphology.hinge_right_m,
                side: 1.0,
            },
            WingBody {
                mass: w.mass_kg,
                cm_local: mirror * w.cm_local_m,
                inertia_local: mirror * w.inertia_local_kgm2 * mirror,
                hinge: morphology.hinge_left_m,
                side: -1.0,
            },
        ];
        let abdomen_geometry = AbdomenGeometry::new(&config.abdomen, &config.body, &morphology)?;
        let abdomen = WingBody {
            mass: abdomen_geometry.mass_kg,
            cm_local: abdomen_geometry.cm_from_joint_m,
            inertia_local: abdomen_geometry.inertia_own_kgm2,
            hinge: abdomen_geometry.joint_m,
            side: 1.0,
        };
        let g = config.physics.gravity_mps2;
        let mut units = Units::new(
            config.units.stroke_amplitude_deg.to_radians(),
            config
                .units
                .frequency_hz
                .unwrap_or(config.kinematics.frequency_hz),
            w.span_m,
            config.wing.r2_hat,
            w.reference_mean_chord_m,
            morphology.total_mass_kg * g,
        );
        units.time_s = 1.0 / config.kinematics.frequency_hz;
        let b = &morphology.body_from_stroke_plane;
        let mirror_symmetric = wings[1].mass == wings[0].mass
            && wings[1].cm_local == mirror * wings[0].cm_local
            && wings[1].inertia_local == mirror * wings[0].inertia_local * mirror
            && wings[1].hinge == mirror * wings[0].hinge
            && wings[1].side == -wings[0].side
            && [b[(0, 1)], b[(1, 0)], b[(1, 2)], b[(2, 1)]] == [0.0; 4];
        Ok(Model {
            body_from_sp: morphology.body_from_stroke_plane,
            mirror_symmetric,
            morphology,
            wings,
            abdomen_cm_joint: abdomen_geometry.joint_axes.transpose()
                * abdomen_geometry.cm_from_joint_m,
            abdomen_geometry,
            abdomen,
            aero,
            aero_on: config.physics.aerodynamics,
            gravity: if config.physics.gravity { g } else { 0.0 },
            constraint: Constraint::Free,
            constraint_axis: Vector3::zeros(),
            units,
            config: config.clone(),
        })
    }

    /// Mass properties and geometry.
    pub fn morphology(&self) -> &Morphology {
        &self.morphology
    }

    /// The configuration this model was built from.
    pub fn config(&self) -> &ModelConfig {
        &self.config
    }

    /// Nondimensional units of this model.
    pub fn units(&self) -> &Units {
        &self.units
    }

    /// The aerodynamic model.
    pub fn aero(&self) -> &AeroModel {
        &self.aero
    }

    /// Total mass of the five bodies, kg.
    pub fn total_mass(&self) -> f64 {
        self.morphology.total_mass_kg
    }

    /// Weight m g at the configured g, N (even when gravity is switched off).
    pub fn weight(&self) -> f64 {
        self.morphology.total_mass_kg * self.config.physics.gravity_mps2
    }

    /// Whether the model is its own mirror image in the body's x-z plane (wing mass data,
    /// hinges, stroke plane): then symmetric wing angles give mirrored wing frames.
    pub(crate) fn is_mirror_symmetric(&self) -> bool {
        self.mirror_symmetric
    }

    /// The current motion constraint.
    pub fn constraint(&self) -> Constraint {
        self.constraint
    }

    /// Sets the motion constraint (free flight or one stroke-plane DOF).
    pub fn set_constraint(&mut self, constraint: Constraint) {
        self.constraint = constraint;
        self.constraint_axis = match constraint {
            Constraint::Free => Vector3::zeros(),
            Constraint::SingleDof(d) => self.body_from_sp.column(d.axis_index()).into_owned(),
        };
    }

    /// The unit axis (body axes) of a stroke-plane DOF.
    pub fn dof_axis(&self, dof: Dof) -> Vector3<f64> {
        self.body_from_sp.column(dof.axis_index()).into_owned()
    }

    /// Kinematic frame of wing `k` (0 right, 1 left) for its prescribed angles.
    #[inline]
    pub fn wing_frame(&self, k: usize, a: &WingAngles) -> WingFrame {
        self.wing_frame_inline(k, a)
    }

    /// [`Model::wing_frame`], always inlined (the time point builds its frames in place).
    #[inline(always)]
    fn wing_frame_inline<T: Lane>(&self, k: usize, a: &WingAngles<T>) -> WingFrame<T> {
        let wing = &self.wings[k];
        let s = T::splat(-wing.side);
        // R_sp←w = Rz(−sφ) Rx(−sθ) Ry(α)
        let (a1, a2, a3) = (s * a.angle[0], s * a.angle[1], a.angle[2]);
        let (d1, d2, d3) = (s * a.rate[0], s * a.rate[1], a.rate[2]);
        let (dd1, dd2, dd3) = (s * a.accel[0], s * a.accel[1], a.accel[2]);
        let (s1, c1) = sin_cos_lanes(a1);
        let (s2, c2) = sin_cos_lanes(a2);
        let (s3, c3) = sin_cos_lanes(a3);
        // the product Rz(a1) Rx(a2) Ry(a3), written out; its middle column is u3
        let (s1s2, c1s2) = (s1 * s2, c1 * s2);
        let r_sp = Matrix3::new(
            c1 * c3 - s1s2 * s3,
            -s1 * c2,
            c1 * s3 + s1s2 * c3,
            s1 * c3 + c1s2 * s3,
            c1 * c2,
            s1 * s3 - c1s2 * c3,
            -(c2 * s3),
            s2,
            c2 * c3,
        );
        let ez = Vector3::z();
        let u2 = Vector3::new(c1, s1, T::zero());
        let u3 = Vector3::new(-s1 * c2, c1 * c2, s2);
        let w1 = ez * d1;
        let omega_sp = w1 + u2 * d2 + u3 * d3;
        let omega_dot_sp = ez * dd1
            + u2 * dd2
            + u3 * dd3
            + Vector3::new(-s1, c1, T::zero()) * (d1 * d2)
            + (w1 + u2 * d2).cross(&u3) * d3;
        let body_from_sp = splat_matrix(&self.body_from_sp);
        let body_from_wing = mat3_mul(&body_from_sp, &r_sp);
        let omega_rel = mat3_vec(&body_from_sp, &omega_sp);
        let omega_rel_dot = mat3_vec(&body_from_sp, &omega_dot_sp);
        let rho = mat3_vec(&body_from_wing, &splat_vector(&wing.cm_local));
        let rho_rate = omega_rel.cross(&rho);
        WingFrame {
            body_from_wing,
            omega_rel,
            omega_rel_dot,
            cm: splat_vector(&wing.hinge) + rho,
            cm_rate: rho_rate,
            cm_accel: omega_rel_dot.cross(&rho) + omega_rel.cross(&rho_rate),
            inertia: rotate_symmetric(&body_from_wing, &splat_matrix(&wing.inertia_local)),
        }
    }

    /// Aerodynamic loads for body velocity `v`, angular velocity `omega` (body axes) and
    /// wind `wind_body` (body axes), given the wing frames.
    #[inline]
    pub fn aero_loads(
        &self,
        frames: &[WingFrame; 2],
        v: &Vector3<f64>,
        omega: &Vector3<f64>,
        wind_body: &Vector3<f64>,
    ) -> AeroLoads {
        self.aero_loads_lanes(frames, v, omega, wind_body)
    }

    /// [`Model::aero_loads`] lane by lane.
    #[inline(always)]
    pub(crate) fn aero_loads_lanes<T: Lane>(
        &self,
        frames: &[WingFrame<T>; 2],
        v: &Vector3<T>,
        omega: &Vector3<T>,
        wind_body: &Vector3<T>,
    ) -> AeroLoads<T> {
        if !self.aero_on {
            return AeroLoads {
                wings: [WingLoads {
                    force: Vector3::zeros(),
                    moment: Vector3::zeros(),
                }; 2],
                force: Vector3::zeros(),
                moment: Vector3::zeros(),
            };
        }
        let right = self.flow_input(0, &frames[0], v, omega, wind_body);
        let left = self.flow_input(1, &frames[1], v, omega, wind_body);
        let [r, l] = self.aero.wing_loads_pair_lanes([&right, &left]);
        AeroLoads {
            wings: [r, l],
            force: r.force + l.force,
            moment: r.moment + l.moment,
        }
    }

    /// The flow input of wing `k` to the blade-element model.
    #[inline(always)]
    fn flow_input<T: Lane>(
        &self,
        k: usize,
        frame: &WingFrame<T>,
        v: &Vector3<T>,
        omega: &Vector3<T>,
        wind_body: &Vector3<T>,
    ) -> WingFlowInput<T> {
        let wing = &self.wings[k];
        let hinge = splat_vector(&wing.hinge);
        let span_acceleration = if self.aero.needs_span_acceleration() {
            // the span direction of the strips: side · y_w
            let r = &frame.body_from_wing;
            let e = Vector3::new(r[(0, 1)], r[(1, 1)], r[(2, 1)]) * T::splat(wing.side);
            let (a, b) =
                span_point_acceleration(omega, &frame.omega_rel, &frame.omega_rel_dot, &hinge, &e);
            [a, b]
        } else {
            [Vector3::zeros(); 2]
        };
        WingFlowInput {
            body_from_wing: frame.body_from_wing,
            hinge,
            side: wing.side,
            hinge_air_velocity: v + omega.cross(&hinge) - wind_body,
            wing_angular_velocity: omega + frame.omega_rel,
            span_acceleration,
        }
    }

    /// Everything in the derivative that depends on time only: the wing frames, the
    /// composite inertia and its Schur-complement inverse, the prescribed-motion inertial
    /// loads and the external inputs. An RK4 step needs three of these (t, t + h/2, t + h),
    /// not four, and the last is the next step's first.
    pub fn time_point(&self, angles: &[WingAngles; 2], ext: &ExternalInputs) -> TimePoint {
        self.build_time_point(angles, &AbdomenAngles::rest(), ext)
    }

    /// [`Model::time_point`] with the abdomen at `abdomen` (relative to the thorax).
    pub fn time_point_with_abdomen(
        &self,
        angles: &[WingAngles; 2],
        abdomen: &AbdomenAngles,
        ext: &ExternalInputs,
    ) -> TimePoint {
        self.build_time_point(angles, abdomen, ext)
    }

    /// [`Model::time_point`] written into `out` (the simulator's cached nodes are filled in
    /// place, not copied).
    #[inline]
    pub(crate) fn time_point_into(
        &self,
        angles: &[WingAngles; 2],
        abdomen: &AbdomenAngles,
        ext: &ExternalInputs,
        out: &mut TimePoint,
    ) {
        *out = self.build_time_point(angles, abdomen, ext);
    }

    #[inline(always)]
    fn build_time_point(
        &self,
        angles: &[WingAngles; 2],
        abdomen: &AbdomenAngles,
        ext: &ExternalInputs,
    ) -> TimePoint {
        self.time_point_lanes(angles, abdomen, ext)
    }

    /// [`Model::time_point`] lane by lane (lane `l` of the result is the time point of lane
    /// `l` of the inputs, bit for bit).
    #[inline(always)]
    pub(crate) fn time_point_lanes<T: Lane>(
        &self,
        angles: &[WingAngles<T>; 2],
        abdomen: &AbdomenAngles<T>,
        ext: &ExternalInputs<T>,
    ) -> TimePoint<T> {
        let (frames, mirrored) = self.wing_frames(angles);
        let right = self.wing_terms(&self.wings[0], &frames[0]);
        // mirrored frames give mirrored terms, the same numbers the direct sums would give
        let left = if mirrored.all() {
            right.mirrored()
        } else {
            let direct = self.wing_terms(&self.wings[1], &frames[1]);
            if mirrored.any() {
                WingTerms::select(mirrored, &right.mirrored(), &direct)
            } else {
                direct
            }
        };
        // the body: head, thorax and the abdomen at rest as one rigid body, or (in the lanes
        // whose abdomen moves) head + thorax plus the abdomen's prescribed-motion terms
        let WingTerms {
            mut mass,
            mut first_moment,
            mut first_moment_rate,
            inertia: mut inertia_o,
            inertial_force,
            inertial_moment,
            mut omega_linear,
            spin_momentum: mut wing_spin_momentum,
        } = self.body_terms(abdomen);
        // the body's kinematic force and moment: minus the moving bodies' inertial ones
        // (from +0, the rigid body's, so that its zeros keep their sign)
        let mut force_kin = Vector3::zeros() - inertial_force;
        let mut moment_kin = Vector3::zeros() - inertial_moment;
        for t in [&right, &left] {
            mass += t.mass;
            first_moment += t.first_moment;
            first_moment_rate += t.first_moment_rate;
            inertia_o += t.inertia;
            force_kin -= t.inertial_force;
            moment_kin -= t.inertial_moment;
            omega_linear += t.omega_linear;
            wing_spin_momentum += t.spin_momentum;
        }
        let c = first_moment;
        let inv_mass = T::one() / mass;
        let a = inertia_o - point_inertia(&c, inv_mass);
        let axis_inertia = match self.constraint {
            Constraint::SingleDof(d) if !d.is_translation() => {
                let axis = splat_vector(&self.constraint_axis);
                axis.dot(&mat3_vec(&inertia_o, &axis))
            }
            _ => mass,
        };
        TimePoint {
            angles: *angles,
            frames,
            ext: *ext,
            mass,
            inv_mass,
            first_moment,
            first_moment_rate,
            inertia_o,
            inertia_solve: mat3_inverse_or_zero(&a),
            axis_inertia,
            force_kin,
            moment_kin,
            omega_linear,
            wing_spin_momentum,
        }
    }

    /// One wing's (or the abdomen's) contributions to the sums of a [`TimePoint`].
    #[inline(always)]
    fn wing_terms<T: Lane>(&self, wing: &WingBody, fr: &WingFrame<T>) -> WingTerms<T> {
        let m = T::splat(wing.mass);
        let r = fr.cm;
        let j = &fr.inertia;
        let j_omega = mat3_vec(j, &fr.omega_rel);
        // Σ m r × (2 ω × ṙ) = G ω with G = 2 m [(r·ṙ) I − ṙ rᵀ];
        // J (ω × Ω) + ω×JΩ + Ω×Jω = (−J[Ω]× + [Ω]×J) ω + ω × JΩ, and for the symmetric
        // J, −J[Ω]× = ([Ω]×J)ᵀ
        let rr = r.dot(&fr.cm_rate);
        let m2 = T::splat(2.0 * wing.mass);
        let wj = skew_times(&fr.omega_rel, j);
        let rate = &fr.cm_rate;
        WingTerms {
            mass: m,
            first_moment: r * m,
            first_moment_rate: fr.cm_rate * m,
            inertia: j + point_inertia(&r, m),
            inertial_force: fr.cm_accel * m,
            inertial_moment: r.cross(&(fr.cm_accel * m))
                + mat3_vec(j, &fr.omega_rel_dot)
                + fr.omega_rel.cross(&j_omega),
            omega_linear: crate::math::mat3_from_fn(|a, b| {
                let g = (if a == b { rr } else { T::zero() } - rate[a] * r[b]) * m2;
                g + (wj[(a, b)] + wj[(b, a)])
            }),
            spin_momentum: j_omega,
        }
    }

    /// Frames of `[right, left]`. When the model is mirror-symmetric about the body's x-z
    /// plane and both wings have the same angles (symmetric kinematics), the left frame is
    /// the mirror image of the right, obtained by sign changes alone (the same numbers
    /// [`Model::wing_frame`] computes for it, without its trigonometry and products).
    /// Also tells whether the left one was mirrored.
    #[inline(always)]
    fn wing_frames<T: Lane>(&self, angles: &[WingAngles<T>; 2]) -> ([WingFrame<T>; 2], T::Mask) {
        let right = self.wing_frame_inline(0, &angles[0]);
        let mirrored = if self.mirror_symmetric {
            angles[0].eq_lanes(&angles[1])
        } else {
            T::Mask::splat(false)
        };
        if mirrored.all() {
            ([right, right.mirrored()], mirrored)
        } else {
            let direct = self.wing_frame_inline(1, &angles[1]);
            if mirrored.any() {
                let left = WingFrame::select(mirrored, &right.mirrored(), &direct);
                ([right, left], mirrored)
            } else {
                ([right, direct], mirrored)
            }
        }
    }

    /// State derivative `dy = f(y)` at a [`TimePoint`]; returns the aerodynamic loads of
    /// this evaluation. Allocation-free; the hot path of the simulator.
    #[inline]
    pub fn derivative_at(&self, tp: &TimePoint, y: &State, dy: &mut StateDerivative) -> AeroLoads {
        self.derivative_at_lanes(tp, y, dy)
    }

    /// [`Model::derivative_at`] lane by lane (lane `l` of the result is the derivative of
    /// lane `l` of the inputs, bit for bit).
    #[inline(always)]
    pub(crate) fn derivative_at_lanes<T: Lane>(
        &self,
        tp: &TimePoint<T>,
        y: &State<T>,
        dy: &mut StateDerivative<T>,
    ) -> AeroLoads<T> {
        let q = &y.attitude;
        let rot = quat_to_matrix(q);
        let (v, omega) = (y.velocity, y.angular_velocity);
        let w = &tp.ext.wind_inertial;
        let zero = T::zero();
        let calm = w.x.eq_lane(zero) & w.y.eq_lane(zero) & w.z.eq_lane(zero);
        let wind_body = if calm.all() {
            Vector3::zeros()
        } else {
            let wb = mat3_vec(&rot.transpose(), w);
            if calm.any() {
                wb.map(|c| T::select(calm, zero, c))
            } else {
                wb
            }
        };
        let aero = self.aero_loads_lanes(&tp.frames, &v, &omega, &wind_body);
        // gravity in body axes: Rᵀ (0, 0, g)
        let g_body = Vector3::new(rot[(2, 0)], rot[(2, 1)], rot[(2, 2)]) * T::splat(self.gravity);
        let c = tp.first_moment;
        let w_cross_v = omega.cross(&v);
        let f_rhs = tp.ext.force_body + aero.force + tp.force_kin + g_body * tp.mass
            - w_cross_v * tp.mass
            - omega.cross(&omega.cross(&c))
            - omega.cross(&tp.first_moment_rate) * T::splat(2.0);
        let m_rhs = tp.ext.moment_body + aero.moment + tp.moment_kin + c.cross(&g_body)
            - omega.cross(&(mat3_vec(&tp.inertia_o, &omega) + tp.wing_spin_momentum))
            - c.cross(&w_cross_v)
            - mat3_vec(&tp.omega_linear, &omega);
        let (v_dot, omega_dot) = match self.constraint {
            Constraint::Free => {
                let omega_dot =
                    mat3_vec(&tp.inertia_solve, &(m_rhs - c.cross(&f_rhs) * tp.inv_mass));
                ((f_rhs + c.cross(&omega_dot)) * tp.inv_mass, omega_dot)
            }
            Constraint::SingleDof(dof) => {
                let axis = splat_vector(&self.constraint_axis);
                if dof.is_translation() {
                    (axis * (axis.dot(&f_rhs) / tp.mass), Vector3::zeros())
                } else {
                    (
                        Vector3::zeros(),
                        axis * (axis.dot(&m_rhs) / tp.axis_inertia),
                    )
                }
            }
        };
        *dy = State {
            position: mat3_vec(&rot, &v),
            attitude: quat_derivative(q, &omega),
            velocity: v_dot,
            angular_velocity: omega_dot,
        };
        aero
    }

    /// State derivative for the given wing angles and external inputs (builds the
    /// [`TimePoint`] and evaluates it; the simulator caches the time point instead).
    pub fn derivative(
        &self,
        y: &State,
        angles: &[WingAngles; 2],
        ext: &ExternalInputs,
        dy: &mut StateDerivative,
    ) -> AeroLoads {
        let tp = self.time_point(angles, ext);
        self.derivative_at(&tp, y, dy)
    }

    /// The straightforward form of [`Model::derivative`]: every term of MODEL.md §5
    /// summed per wing, the 6×6 system solved by its Schur complement. Slower; kept as an
    /// independent check of the regrouped hot path (tests compare the two).
    pub fn derivative_reference(
        &self,
        y: &State,
        angles: &[WingAngles; 2],
        ext: &ExternalInputs,
        dy: &mut StateDerivative,
    ) {
        let (v, omega) = (y.velocity, y.angular_velocity);
        let (frames, aero, g_body) = self.reference_start(y, angles, ext);
        let m_body = self.morphology.body_mass_kg;
        let i_body = &self.morphology.body_inertia_kgm2;
        let m_total = m_body;
        let c = Vector3::zeros();
        let i_o = *i_body;
        let w_cross_v = omega.cross(&v);
        let f_rhs = ext.force_body + aero.force - w_cross_v * m_body + g_body * m_body;
        let m_rhs = ext.moment_body + aero.moment - omega.cross(&(i_body * omega));
        let sums = ReferenceSums {
            m_total,
            c,
            i_o,
            f_rhs,
            m_rhs,
        };
        let bodies = [
            (self.wings[0].mass, frames[0]),
            (self.wings[1].mass, frames[1]),
        ];
        self.reference_solve(sums, &bodies, y, &g_body, &w_cross_v, dy);
    }

    /// The shared start of the two reference derivatives: the wings' frames, their
    /// aerodynamic loads at state `y`, and gravity in body axes (m/s²).
    fn reference_start(
        &self,
        y: &State,
        angles: &[WingAngles; 2],
        ext: &ExternalInputs,
    ) -> ([WingFrame; 2], AeroLoads, Vector3<f64>) {
        let rot = quat_to_matrix(&y.attitude);
        let (v, omega) = (y.velocity, y.angular_velocity);
        let frames = [
            self.wing_frame(0, &angles[0]),
            self.wing_frame(1, &angles[1]),
        ];
        let wind_body = rot.transpose() * ext.wind_inertial;
        let aero = self.aero_loads(&frames, &v, &omega, &wind_body);
        let g_body = Vector3::new(rot[(2, 0)], rot[(2, 1)], rot[(2, 2)]) * self.gravity;
        (frames, aero, g_body)
    }

    /// The shared tail of the two reference derivatives: adds each moving body's
    /// Newton–Euler terms (mass in kg, frame in body axes) to the rigid part's `sums`, solves
    /// the 6×6 system (Schur complement; or the single-DOF constraint) and writes `dy`.
    fn reference_solve(
        &self,
        sums: ReferenceSums,
        bodies: &[(f64, WingFrame)],
        y: &State,
        g_body: &Vector3<f64>,
        w_cross_v: &Vector3<f64>,
        dy: &mut StateDerivative,
    ) {
        let ReferenceSums {
            mut m_total,
            mut c,
            mut i_o,
            mut f_rhs,
            mut m_rhs,
        } = sums;
        let (g_body, w_cross_v) = (*g_body, *w_cross_v);
        let (v, omega) = (y.velocity, y.angular_velocity);
        for &(m, fr) in bodies {
            let r = fr.cm;
            m_total += m;
            c += r * m;
            i_o += fr.inertia + (Matrix3::identity() * r.norm_squared() - r * r.transpose()) * m;
            let acc_bias = w_cross_v
                + omega.cross(&omega.cross(&r))
                + omega.cross(&fr.cm_rate) * 2.0
                + fr.cm_accel;
            f_rhs += (g_body - acc_bias) * m;
            let omega_k = omega + fr.omega_rel;
            let j_alpha = fr.inertia * (fr.omega_rel_dot + omega.cross(&fr.omega_rel));
            let gyro = omega_k.cross(&(fr.inertia * omega_k));
            m_rhs += r.cross(&((g_body - acc_bias) * m)) - j_alpha - gyro;
        }
        let (v_dot, omega_dot) = match self.constraint {
            Constraint::Free => {
                let a =
                    i_o - (Matrix3::identity() * c.norm_squared() - c * c.transpose()) / m_total;
                let omega_dot = solve_sym3(&a, &(m_rhs - c.cross(&f_rhs) / m_total));
                ((f_rhs + c.cross(&omega_dot)) / m_total, omega_dot)
            }
            Constraint::SingleDof(dof) => {
                let axis = self.constraint_axis;
                if dof.is_translation() {
                    (axis * (axis.dot(&f_rhs) / m_total), Vector3::zeros())
                } else {
                    (
                        Vector3::zeros(),
                        axis * (axis.dot(&m_rhs) / axis.dot(&(i_o * axis))),
                    )
                }
            }
        };
        *dy = State {
            position: quat_to_matrix(&y.attitude) * v,
            attitude: quat_derivative(&y.attitude, &omega),
            velocity: v_dot,
            angular_velocity: omega_dot,
        };
    }

    /// Total momentum and energy of the five bodies at state `y` and wing angles `angles`.
    pub fn momentum_energy(&self, y: &State, angles: &[WingAngles; 2]) -> MomentumEnergy {
        let rot = y.rotation();
        let (pos, v, omega) = (y.position, y.velocity, y.angular_velocity);
        let m_body = self.morphology.body_mass_kg;
        let i_body = &self.morphology.body_inertia_kgm2;
        let g = self.config.physics.gravity_mps2;
        // body
        let vel_i = rot * v;
        let rigid = MomentumEnergy {
            linear_momentum: vel_i * m_body,
            angular_momentum: pos.cross(&(vel_i * m_body)) + rot * (i_body * omega),
            kinetic_energy: 0.5 * m_body * v.norm_squared() + 0.5 * omega.dot(&(i_body * omega)),
            potential_energy: -m_body * g * pos.z,
            system_cm: pos * m_body,
        };
        let bodies = [
            (self.wings[0].mass, self.wing_frame(0, &angles[0])),
            (self.wings[1].mass, self.wing_frame(1, &angles[1])),
        ];
        self.momentum_energy_of(rigid, &bodies, y)
    }

    /// The shared tail of the two momentum sums: `rigid` (the rigid part's momenta and
    /// energies, `system_cm` its mass-weighted position Σ m r, kg·m) plus each moving
    /// body's (mass in kg, frame in body axes) at state `y`; `system_cm` divided by the
    /// total mass.
    fn momentum_energy_of(
        &self,
        rigid: MomentumEnergy,
        bodies: &[(f64, WingFrame)],
        y: &State,
    ) -> MomentumEnergy {
        let rot = y.rotation();
        let (pos, v, omega) = (y.position, y.velocity, y.angular_velocity);
        let g = self.config.physics.gravity_mps2;
        let MomentumEnergy {
            linear_momentum: mut p,
            angular_momentum: mut h,
            kinetic_energy: mut ke,
            potential_energy: mut pe,
            system_cm: mut cm,
        } = rigid;
        for &(m, fr) in bodies {
            let vk = v + omega.cross(&fr.cm) + fr.cm_rate;
            let omega_k = omega + fr.omega_rel;
            let pos_k = pos + rot * fr.cm;
            let vel_k = rot * vk;
            p += vel_k * m;
            h += pos_k.cross(&(vel_k * m)) + rot * (fr.inertia * omega_k);
            ke += 0.5 * m * vk.norm_squared() + 0.5 * omega_k.dot(&(fr.inertia * omega_k));
            pe -= m * g * pos_k.z;
            cm += pos_k * m;
        }
        MomentumEnergy {
            linear_momentum: p,
            angular_momentum: h,
            kinetic_energy: ke,
            potential_energy: pe,
            system_cm: cm / self.total_mass(),
        }
    }
}

/// Running sums of a reference derivative (MODEL.md §5): total mass (kg), first moment about
/// O (kg·m), inertia about O (kg·m²), force and moment right-hand sides (N, N·m).
struct ReferenceSums {
    m_total: f64,
    c: Vector3<f64>,
    i_o: Matrix3<f64>,
    f_rhs: Vector3<f64>,
    m_rhs: Vector3<f64>,
}

#[cfg(test)]
pub(crate) mod tests;
