//! The abdomen as a prescribed-motion body, through the wings'
//! machinery: its frame ([`Model::abdomen_frame`], the [`WingFrame`] of a body rotating
//! about the thorax–abdomen joint) feeds the same per-body terms
//! ([`Model::wing_terms`]: composite inertia, first moment and its rate, the inertial
//! force and moment of the relative motion, the Coriolis matrix and the spin momentum) as
//! each wing's. The rigid body is then head + thorax; with the abdomen at rest (every
//! angle, rate and acceleration zero, lane by lane) the time point takes the three
//! segments as one rigid body, exactly as before the abdomen could move (the same physics:
//! at rest the abdomen's terms are those of a rigidly attached segment).
//!
//! The body has no aerodynamic model (MODEL.md §4 is the wings' blade elements), so the
//! abdomen's motion changes the forces on the moth only through inertia and gravity (and
//! through the body motion it causes, which the wings' inflow sees).

use super::wing::{splat_matrix, splat_vector, WingFrame, WingTerms};
use super::{ExternalInputs, Model, MomentumEnergy, ReferenceSums};
use crate::kinematics::{AbdomenAngles, WingAngles};
use crate::lanes::{Lane, LaneMask};
use crate::math::sin_cos_lanes;
use crate::math::{mat3_mul, mat3_vec};
use crate::morphology::AbdomenGeometry;
use crate::state::{State, StateDerivative};
use nalgebra::{Matrix3, Vector3};

impl Model {
    /// The thorax–abdomen joint and the mass data it separates.
    pub fn abdomen_geometry(&self) -> &AbdomenGeometry {
        &self.abdomen_geometry
    }

    /// Kinematic frame of the abdomen for its prescribed angles (its centre of mass,
    /// attitude, inertia and relative motion, body axes).
    pub fn abdomen_frame(&self, a: &AbdomenAngles) -> WingFrame {
        self.abdomen_frame_lanes::<f64, true>(a)
    }

    /// [`Model::abdomen_frame`] lane by lane: `A Rz(ψ_a) Ry(θ_a) Aᵀ` about the joint, A the
    /// joint frame `(e_long, y_b, n_v)`. The inertia is that of the ellipsoid of
    /// revolution, `i_t 1 + (i_l − i_t) e eᵀ` with `e` the rotated long axis; the
    /// attitude matrix itself is only built with `ATTITUDE` (the time point's terms do not
    /// read it: without it `body_from_wing` is the identity, unused).
    #[inline(always)]
    pub(super) fn abdomen_frame_lanes<T: Lane, const ATTITUDE: bool>(
        &self,
        a: &AbdomenAngles<T>,
    ) -> WingFrame<T> {
        let g = &self.abdomen_geometry;
        let (sp, cp) = sin_cos_lanes(a.angle[0]);
        let (sy, cy) = sin_cos_lanes(a.angle[1]);
        let (dp, dy) = (a.rate[0], a.rate[1]);
        let (ddp, ddy) = (a.accel[0], a.accel[1]);
        let zero = T::zero();
        // Rz(ψ) Ry(θ) in joint axes, written out
        let r_joint = Matrix3::new(cy * cp, -sy, cy * sp, sy * cp, cy, sy * sp, -sp, zero, cp);
        // ω = ψ̇ e_z + θ̇ u2, u2 = Rz(ψ) e_y; d(u2)/dt = ψ̇ e_z × u2
        let u2 = Vector3::new(-sy, cy, zero);
        let omega_j = Vector3::new(zero, zero, dy) + u2 * dp;
        let omega_dot_j =
            Vector3::new(zero, zero, ddy) + u2 * ddp + Vector3::new(-cy, -sy, zero) * (dy * dp);
        let axes = splat_matrix(&g.joint_axes);
        let omega_rel = mat3_vec(&axes, &omega_j);
        let omega_rel_dot = mat3_vec(&axes, &omega_dot_j);
        let rho = mat3_vec(
            &axes,
            &mat3_vec(&r_joint, &splat_vector(&self.abdomen_cm_joint)),
        );
        let rho_rate = omega_rel.cross(&rho);
        // the rotated long axis: A (first column of r_joint)
        let e = mat3_vec(&axes, &Vector3::new(cy * cp, sy * cp, -sp));
        let (i_t, di) = (
            T::splat(g.inertia_transverse_kgm2),
            T::splat(g.inertia_axial_kgm2 - g.inertia_transverse_kgm2),
        );
        let inertia = crate::math::mat3_from_fn(|r, c| {
            let diag = if r == c { i_t } else { zero };
            diag + e[r] * e[c] * di
        });
        let body_from_abdomen = if ATTITUDE {
            mat3_mul(
                &mat3_mul(&axes, &r_joint),
                &splat_matrix(&g.joint_axes.transpose()),
            )
        } else {
            Matrix3::identity()
        };
        WingFrame {
            body_from_wing: body_from_abdomen,
            omega_rel,
            omega_rel_dot,
            cm: splat_vector(&self.abdomen.hinge) + rho,
            cm_rate: rho_rate,
            cm_accel: omega_rel_dot.cross(&rho) + omega_rel.cross(&rho_rate),
            inertia,
        }
    }

    /// The body's part of the time point's sums, as the moving bodies' terms (the
    /// inertia about O, the inertial force and moment of the prescribed motion): the three
    /// segments as one rigid body in the lanes whose abdomen is at rest, else head +
    /// thorax (rigid) plus the abdomen's prescribed-motion terms.
    #[inline(always)]
    pub(super) fn body_terms<T: Lane>(&self, abdomen: &AbdomenAngles<T>) -> WingTerms<T> {
        let rigid = WingTerms {
            mass: T::splat(self.morphology.body_mass_kg),
            first_moment: Vector3::zeros(),
            first_moment_rate: Vector3::zeros(),
            inertia: splat_matrix(&self.morphology.body_inertia_kgm2),
            inertial_force: Vector3::zeros(),
            inertial_moment: Vector3::zeros(),
            omega_linear: Matrix3::zeros(),
            spin_momentum: Vector3::zeros(),
        };
        let rest = abdomen.at_rest_lanes();
        if rest.all() {
            return rigid;
        }
        let g = &self.abdomen_geometry;
        let t = self.wing_terms(
            &self.abdomen,
            &self.abdomen_frame_lanes::<T, false>(abdomen),
        );
        let moving = WingTerms {
            mass: T::splat(g.rigid_mass_kg) + t.mass,
            first_moment: splat_vector(&g.rigid_first_moment_kgm) + t.first_moment,
            inertia: splat_matrix(&g.rigid_inertia_kgm2) + t.inertia,
            ..t
        };
        if rest.any() {
            WingTerms::select(rest, &rigid, &moving)
        } else {
            moving
        }
    }

    /// State derivative with the abdomen at `abdomen` (see [`Model::derivative`]).
    pub fn derivative_with_abdomen(
        &self,
        y: &State,
        angles: &[WingAngles; 2],
        abdomen: &AbdomenAngles,
        ext: &ExternalInputs,
        dy: &mut StateDerivative,
    ) -> super::AeroLoads {
        let tp = self.time_point_with_abdomen(angles, abdomen, ext);
        self.derivative_at(&tp, y, dy)
    }

    /// The straightforward form of [`Model::derivative_with_abdomen`], independent of the
    /// regrouped hot path: Newton–Euler of head + thorax (a rigid body with its own first
    /// moment about O) and of each of the three moving bodies (two wings and the abdomen,
    /// every term per body, even at rest), the 6×6 system solved directly.
    pub fn derivative_reference_with_abdomen(
        &self,
        y: &State,
        angles: &[WingAngles; 2],
        abdomen: &AbdomenAngles,
        ext: &ExternalInputs,
        dy: &mut StateDerivative,
    ) {
        let (v, omega) = (y.velocity, y.angular_velocity);
        let (frames, aero, g_body) = self.reference_start(y, angles, ext);
        let geo = &self.abdomen_geometry;
        let (m_b, c_b, i_b) = (
            geo.rigid_mass_kg,
            geo.rigid_first_moment_kgm,
            geo.rigid_inertia_kgm2,
        );
        let w_cross_v = omega.cross(&v);
        let m_total = m_b;
        let c = c_b;
        let i_o = i_b;
        let f_rhs = ext.force_body + aero.force + (g_body - w_cross_v) * m_b
            - omega.cross(&omega.cross(&c_b));
        let m_rhs = ext.moment_body + aero.moment - omega.cross(&(i_b * omega))
            + c_b.cross(&(g_body - w_cross_v));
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
            (self.abdomen.mass, self.abdomen_frame(abdomen)),
        ];
        self.reference_solve(sums, &bodies, y, &g_body, &w_cross_v, dy);
    }

    /// Total momentum and energy of the five bodies with the abdomen at `abdomen` (at rest:
    /// [`Model::momentum_energy`], the same numbers).
    pub fn momentum_energy_with_abdomen(
        &self,
        y: &State,
        angles: &[WingAngles; 2],
        abdomen: &AbdomenAngles,
    ) -> MomentumEnergy {
        if abdomen.at_rest_lanes().all() {
            return self.momentum_energy(y, angles);
        }
        let rot = y.rotation();
        let (pos, v, omega) = (y.position, y.velocity, y.angular_velocity);
        let geo = &self.abdomen_geometry;
        let (m_b, c_b, i_b) = (
            geo.rigid_mass_kg,
            geo.rigid_first_moment_kgm,
            geo.rigid_inertia_kgm2,
        );
        let g = self.config.physics.gravity_mps2;
        // head + thorax: points at r (body axes) move at v + ω × r
        let lin_b = v * m_b + omega.cross(&c_b);
        let rigid = MomentumEnergy {
            linear_momentum: rot * lin_b,
            angular_momentum: pos.cross(&(rot * lin_b)) + rot * (c_b.cross(&v) + i_b * omega),
            kinetic_energy: 0.5 * m_b * v.norm_squared()
                + v.dot(&omega.cross(&c_b))
                + 0.5 * omega.dot(&(i_b * omega)),
            potential_energy: -g * (m_b * pos.z + (rot * c_b).z),
            system_cm: pos * m_b + rot * c_b,
        };
        let bodies = [
            (self.wings[0].mass, self.wing_frame(0, &angles[0])),
            (self.wings[1].mass, self.wing_frame(1, &angles[1])),
            (self.abdomen.mass, self.abdomen_frame(abdomen)),
        ];
        self.momentum_energy_of(rigid, &bodies, y)
    }
}

#[cfg(test)]
#[path = "abdomen_tests.rs"]
mod tests;
