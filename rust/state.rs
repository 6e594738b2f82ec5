//! The body state and its flat-array form.
//!
//! [`State`] is what the physics works on: inertial position, attitude quaternion, body-axis
//! velocity and body angular velocity as named fields. The flat array `[f64; 13]`
//! ([`StateVector`], order [`STATE_NAMES`]) exists only at the boundaries — the bindings, the
//! adaptive integrator's generic loops, snapshots handed to Python — through
//! [`State::from_array`] and [`State::to_array`].
//!
//! The time derivative of a state has the same layout ([`StateDerivative`]): every field
//! is the rate of the corresponding state field (m/s, 1/s, m/s², rad/s²).
//!
//! The arithmetic the integrators need ([`State::add_scaled`], [`State::rk4_update`]) is
//! written field by field, one operation per component in the same order as the flat loops
//! it replaced, so trajectories are bit-identical; it uses only `+` and `*` on the fields'
//! components, so the lane type ([`crate::lanes`]) can implement the same methods.

use crate::integrate::RkState;
use crate::lanes::{F64x4, Lane};
use nalgebra::Vector3;

/// Length of the flat state vector.
pub const STATE_LEN: usize = 13;

/// Names of the flat state vector's components, in order: inertial position `X, Y, Z`
/// (m, Z down), the attitude quaternion `qw, qx, qy, qz` (scalar first, body → inertial),
/// body-axis velocity `u, v, w` (m/s) and body angular velocity `p, q, r` (rad/s).
/// The one spelling of these names (the bindings export it as `_core.STATE_NAMES`).
pub const STATE_NAMES: [&str; STATE_LEN] = [
    "X", "Y", "Z", "qw", "qx", "qy", "qz", "u", "v", "w", "p", "q", "r",
];

/// The flat form of a [`State`], components in [`STATE_NAMES`] order (SI).
pub type StateVector = [f64; STATE_LEN];

/// The state of the body (SI). The wings have no state of their own: their angles are
/// prescribed functions of time. `T` is the number type: `f64`, or a [`Lane`] type holding
/// the states of several environments side by side (the lane-batched step).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct State<T = f64> {
    /// Position of the body centre of mass O, inertial axes (x north, y east, z down), m.
    pub position: Vector3<T>,
    /// Attitude quaternion `[w, x, y, z]` (scalar first, body → inertial). Unit length
    /// after every completed step; inside an integrator stage it may drift off unit length
    /// (the rotation matrix divides by |q|², see [`crate::math::quat_to_matrix`]).
    pub attitude: [T; 4],
    /// Velocity of O, body axes (u, v, w), m/s.
    pub velocity: Vector3<T>,
    /// Angular velocity of the body, body axes (p, q, r), rad/s.
    pub angular_velocity: Vector3<T>,
}

/// The time derivative of a [`State`], field by field (m/s, 1/s, m/s², rad/s²).
pub type StateDerivative<T = f64> = State<T>;

impl Default for State {
    /// [`State::rest`].
    fn default() -> Self {
        State::rest()
    }
}

impl State<f64> {
    /// The hover reference start: at the origin, level (body x horizontal), at rest.
    pub const fn rest() -> State {
        State {
            position: Vector3::new(0.0, 0.0, 0.0),
            attitude: [1.0, 0.0, 0.0, 0.0],
            velocity: Vector3::new(0.0, 0.0, 0.0),
            angular_velocity: Vector3::new(0.0, 0.0, 0.0),
        }
    }

    /// All components zero (also the quaternion: not a valid attitude; the neutral
    /// element of the integrators' sums).
    pub const fn zeros() -> State {
        State {
            position: Vector3::new(0.0, 0.0, 0.0),
            attitude: [0.0; 4],
            velocity: Vector3::new(0.0, 0.0, 0.0),
            angular_velocity: Vector3::new(0.0, 0.0, 0.0),
        }
    }

    /// The state of a flat vector in [`STATE_NAMES`] order.
    #[inline]
    pub fn from_array(y: &StateVector) -> State {
        State {
            position: Vector3::new(y[0], y[1], y[2]),
            attitude: [y[3], y[4], y[5], y[6]],
            velocity: Vector3::new(y[7], y[8], y[9]),
            angular_velocity: Vector3::new(y[10], y[11], y[12]),
        }
    }

    /// The flat vector, in [`STATE_NAMES`] order.
    #[inline]
    pub fn to_array(&self) -> StateVector {
        let (p, q, v, w) = (
            &self.position,
            &self.attitude,
            &self.velocity,
            &self.angular_velocity,
        );
        [
            p.x, p.y, p.z, q[0], q[1], q[2], q[3], v.x, v.y, v.z, w.x, w.y, w.z,
        ]
    }

    /// |q|² of the attitude quaternion.
    #[inline]
    pub fn attitude_norm_squared(&self) -> f64 {
        self.attitude.iter().map(|c| c * c).sum()
    }

    /// Normalises the attitude quaternion in place (no-op for the zero quaternion).
    #[inline]
    pub fn normalize_attitude(&mut self) {
        crate::math::quat_normalize(&mut self.attitude);
    }

    /// Rotation matrix body → inertial of the attitude.
    #[inline]
    pub fn rotation(&self) -> nalgebra::Matrix3<f64> {
        crate::math::quat_to_matrix(&self.attitude)
    }

    /// Whether every component is finite.
    #[inline]
    pub fn is_finite(&self) -> bool {
        self.to_array().iter().all(|v| v.is_finite())
    }
}

impl<T: Lane> State<T> {
    /// All components zero, in every lane.
    #[inline(always)]
    pub fn zeros_lanes() -> State<T> {
        let z = Vector3::zeros();
        State {
            position: z,
            attitude: [T::zero(); 4],
            velocity: z,
            angular_velocity: z,
        }
    }

    /// The state of lane `l`.
    #[inline(always)]
    pub fn lane(&self, l: usize) -> State<f64> {
        let v = |v: &Vector3<T>| Vector3::new(v.x.lane(l), v.y.lane(l), v.z.lane(l));
        State {
            position: v(&self.position),
            attitude: self.attitude.map(|c| c.lane(l)),
            velocity: v(&self.velocity),
            angular_velocity: v(&self.angular_velocity),
        }
    }

    /// `self + s k`, component by component.
    #[inline(always)]
    pub fn add_scaled(&self, k: &State<T>, s: f64) -> State<T> {
        self.add_scaled_lanes(k, T::splat(s))
    }

    /// `self + s k`, component by component, with one `s` per lane.
    #[inline(always)]
    pub fn add_scaled_lanes(&self, k: &State<T>, s: T) -> State<T> {
        let q = &self.attitude;
        let dq = &k.attitude;
        State {
            position: add_scaled3(&self.position, &k.position, s),
            attitude: [
                q[0] + s * dq[0],
                q[1] + s * dq[1],
                q[2] + s * dq[2],
                q[3] + s * dq[3],
            ],
            velocity: add_scaled3(&self.velocity, &k.velocity, s),
            angular_velocity: add_scaled3(&self.angular_velocity, &k.angular_velocity, s),
        }
    }

    /// The classical RK4 update `self += h6 (k1 + 2 (k2 + k3) + k4)`, component by
    /// component (`h6` = h/6).
    #[inline(always)]
    pub fn rk4_update(
        &mut self,
        k1: &State<T>,
        k2: &State<T>,
        k3: &State<T>,
        k4: &State<T>,
        h6: f64,
    ) {
        self.rk4_update_lanes(k1, k2, k3, k4, T::splat(h6))
    }

    /// [`State::rk4_update`] with one `h6` per lane.
    #[inline(always)]
    pub fn rk4_update_lanes(
        &mut self,
        k1: &State<T>,
        k2: &State<T>,
        k3: &State<T>,
        k4: &State<T>,
        h6: T,
    ) {
        let two = T::splat(2.0);
        let f = |y: &mut T, a: T, b: T, c: T, d: T| *y += h6 * (a + two * (b + c) + d);
        let v3 =
            |y: &mut Vector3<T>, a: &Vector3<T>, b: &Vector3<T>, c: &Vector3<T>, d: &Vector3<T>| {
                for i in 0..3 {
                    f(&mut y[i], a[i], b[i], c[i], d[i]);
                }
            };
        v3(
            &mut self.position,
            &k1.position,
            &k2.position,
            &k3.position,
            &k4.position,
        );
        for i in 0..4 {
            f(
                &mut self.attitude[i],
                k1.attitude[i],
                k2.attitude[i],
                k3.attitude[i],
                k4.attitude[i],
            );
        }
        v3(
            &mut self.velocity,
            &k1.velocity,
            &k2.velocity,
            &k3.velocity,
            &k4.velocity,
        );
        v3(
            &mut self.angular_velocity,
            &k1.angular_velocity,
            &k2.angular_velocity,
            &k3.angular_velocity,
            &k4.angular_velocity,
        );
    }
}

impl State<F64x4> {
    /// The four states side by side, lane `l` = `states[l]`.
    #[inline(always)]
    pub fn gather(states: [&State<f64>; 4]) -> State<F64x4> {
        let a = states.map(|s| s.to_array());
        let c = |i: usize| F64x4(crate::lanes::lanes4(|l| a[l][i]));
        State {
            position: Vector3::new(c(0), c(1), c(2)),
            attitude: [c(3), c(4), c(5), c(6)],
            velocity: Vector3::new(c(7), c(8), c(9)),
            angular_velocity: Vector3::new(c(10), c(11), c(12)),
        }
    }
}

#[inline(always)]
fn add_scaled3<T: Lane>(a: &Vector3<T>, b: &Vector3<T>, s: T) -> Vector3<T> {
    Vector3::new(a.x + s * b.x, a.y + s * b.y, a.z + s * b.z)
}

impl<T: Lane> RkState for State<T> {
    type Step = T;

    #[inline(always)]
    fn zeros() -> Self {
        State::zeros_lanes()
    }

    #[inline(always)]
    fn add_scaled(&self, k: &Self, s: T) -> Self {
        State::add_scaled_lanes(self, k, s)
    }

    #[inline(always)]
    fn rk4_update(&mut self, k: [&Self; 4], h6: T) {
        State::rk4_update_lanes(self, k[0], k[1], k[2], k[3], h6)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flat_round_trip_follows_the_names() {
        let y: StateVector = std::array::from_fn(|i| i as f64 + 0.5);
        let s = State::from_array(&y);
        assert_eq!(s.to_array(), y);
        let at = |name: &str| y[STATE_NAMES.iter().position(|n| *n == name).unwrap()];
        assert_eq!(s.position.z, at("Z"));
        assert_eq!(s.attitude[0], at("qw"));
        assert_eq!(s.velocity.y, at("v"));
        assert_eq!(s.angular_velocity.x, at("p"));
    }

    #[test]
    fn arithmetic_equals_the_flat_loops() {
        let y: StateVector = std::array::from_fn(|i| (i as f64 * 0.37).sin());
        let k: [StateVector; 4] =
            std::array::from_fn(|j| std::array::from_fn(|i| ((i * 5 + j) as f64 * 0.11).cos()));
        let h = 1.0 / 3.0 / 29.46;
        let s = State::from_array(&y);
        let ks = k.map(|a| State::from_array(&a));
        let mut flat = [0.0; STATE_LEN];
        for i in 0..STATE_LEN {
            flat[i] = y[i] + 0.5 * h * k[0][i];
        }
        assert_eq!(s.add_scaled(&ks[0], 0.5 * h).to_array(), flat);
        let mut a = s;
        a.rk4_update(&ks[0], &ks[1], &ks[2], &ks[3], h / 6.0);
        let mut flat = y;
        for i in 0..STATE_LEN {
            flat[i] += h / 6.0 * (k[0][i] + 2.0 * (k[1][i] + k[2][i]) + k[3][i]);
        }
        assert_eq!(a.to_array(), flat);
    }
}
