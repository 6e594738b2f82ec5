//! The time schedule of the wing angles: modifiers on top of each wing's law, blended
//! smoothly between targets ([`KinematicsSchedule`]).

use super::abdomen::{AbdomenAngles, AbdomenBlend, AbdomenTarget};
use super::laws::{smooth_step5, AngleLaw, WingLaw};
use crate::error::{CoreError, CoreResult};
use crate::lanes::{F64x4, Lane, LaneMask};
use num_traits::Zero;
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;

/// Adjustments applied on top of a wing's law (what a controller changes).
/// For each angle: `value = mean + offset + scale · (law(ϕ) − mean)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WingModifiers {
    /// Added to the mean stroke position φ, rad. Default 0.
    pub stroke_offset_rad: f64,
    /// Scales the stroke oscillation about its mean (amplitude ratio). Default 1.
    pub stroke_scale: f64,
    /// Added to the mean deviation θ, rad. Default 0.
    pub deviation_offset_rad: f64,
    /// Scales the deviation oscillation. Default 1.
    pub deviation_scale: f64,
    /// Added to the mean feathering α, rad. Default 0.
    pub feathering_offset_rad: f64,
    /// Scales the feathering oscillation. Default 1.
    pub feathering_scale: f64,
}

impl Default for WingModifiers {
    fn default() -> Self {
        WingModifiers {
            stroke_offset_rad: 0.0,
            stroke_scale: 1.0,
            deviation_offset_rad: 0.0,
            deviation_scale: 1.0,
            feathering_offset_rad: 0.0,
            feathering_scale: 1.0,
        }
    }
}

impl WingModifiers {
    fn to_array(self) -> [f64; 6] {
        [
            self.stroke_offset_rad,
            self.stroke_scale,
            self.deviation_offset_rad,
            self.deviation_scale,
            self.feathering_offset_rad,
            self.feathering_scale,
        ]
    }
    fn from_array(a: &[f64]) -> Self {
        WingModifiers {
            stroke_offset_rad: a[0],
            stroke_scale: a[1],
            deviation_offset_rad: a[2],
            deviation_scale: a[3],
            feathering_offset_rad: a[4],
            feathering_scale: a[5],
        }
    }
}

/// A full set of controllable kinematic parameters: frequency and both wings' modifiers.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KinematicsTarget {
    /// Wingbeat frequency, Hz (> 0).
    pub frequency_hz: f64,
    /// Right wing modifiers.
    pub right: WingModifiers,
    /// Left wing modifiers.
    pub left: WingModifiers,
}

/// Number of blended parameters: frequency + 2 × 6 modifiers.
const N_PARAMS: usize = 13;

impl KinematicsTarget {
    /// The unmodified laws at `frequency_hz`.
    pub fn nominal(frequency_hz: f64) -> Self {
        KinematicsTarget {
            frequency_hz,
            right: WingModifiers::default(),
            left: WingModifiers::default(),
        }
    }

    fn to_array(self) -> [f64; N_PARAMS] {
        let mut a = [0.0; N_PARAMS];
        a[0] = self.frequency_hz;
        a[1..7].copy_from_slice(&self.right.to_array());
        a[7..13].copy_from_slice(&self.left.to_array());
        a
    }

    fn from_array(a: &[f64; N_PARAMS]) -> Self {
        KinematicsTarget {
            frequency_hz: a[0],
            right: WingModifiers::from_array(&a[1..7]),
            left: WingModifiers::from_array(&a[7..13]),
        }
    }

    /// Checks every value is finite and the frequency positive; errors name the field.
    pub fn validate(&self) -> CoreResult<()> {
        let names = [
            "frequency_hz",
            "right.stroke_offset_rad",
            "right.stroke_scale",
            "right.deviation_offset_rad",
            "right.deviation_scale",
            "right.feathering_offset_rad",
            "right.feathering_scale",
            "left.stroke_offset_rad",
            "left.stroke_scale",
            "left.deviation_offset_rad",
            "left.deviation_scale",
            "left.feathering_offset_rad",
            "left.feathering_scale",
        ];
        for (name, v) in names.iter().zip(self.to_array()) {
            if !v.is_finite() {
                return Err(CoreError::InvalidAction {
                    field: (*name).into(),
                    reason: format!("must be finite, got {v}"),
                });
            }
        }
        if self.frequency_hz <= 0.0 {
            return Err(CoreError::InvalidAction {
                field: "frequency_hz".into(),
                reason: format!("must be > 0, got {}", self.frequency_hz),
            });
        }
        Ok(())
    }
}

/// Joint angles of one wing at one instant (code sign convention): `[φ, θ, α]` in rad,
/// their rates in rad/s and accelerations in rad/s².
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct WingAngles<T = f64> {
    /// `[φ, θ, α]`, rad.
    pub angle: [T; 3],
    /// `[φ̇, θ̇, α̇]`, rad/s.
    pub rate: [T; 3],
    /// `[φ̈, θ̈, α̈]`, rad/s².
    pub accel: [T; 3],
}

impl<T: Lane> WingAngles<T> {
    /// Per lane: every angle, rate and acceleration equals `other`'s (`==` of `f64`).
    #[inline(always)]
    pub fn eq_lanes(&self, other: &WingAngles<T>) -> T::Mask {
        let mut m = T::Mask::splat(true);
        for i in 0..3 {
            m = m & self.angle[i].eq_lane(other.angle[i]);
            m = m & self.rate[i].eq_lane(other.rate[i]);
            m = m & self.accel[i].eq_lane(other.accel[i]);
        }
        m
    }

    /// `a` where `m`, else `b`.
    #[inline(always)]
    pub fn select(m: T::Mask, a: &WingAngles<T>, b: &WingAngles<T>) -> WingAngles<T> {
        let s = |x: [T; 3], y: [T; 3]| {
            [
                T::select(m, x[0], y[0]),
                T::select(m, x[1], y[1]),
                T::select(m, x[2], y[2]),
            ]
        };
        WingAngles {
            angle: s(a.angle, b.angle),
            rate: s(a.rate, b.rate),
            accel: s(a.accel, b.accel),
        }
    }
}

/// One angle of a wing and its two time derivatives: `law` at the phase harmonics `sc`
/// (phase rate `omega`) with the modifier `[offset, scale]` and, while blending, the rates
/// `([d frequency/dt, d offset/dt, d scale/dt], [d² offset/dt², d² scale/dt²])` and the
/// lanes that blend (the others take the steady form, as their scalar evaluation does).
#[inline(always)]
fn modified_angle<T: Lane>(
    law: &AngleLaw,
    sc: &[(T, T); 3],
    omega: T,
    [off, k]: [T; 2],
    rates: Option<([T; 3], [T; 2], T::Mask)>,
) -> (T, T, T) {
    let s = law.sample(sc);
    let mean = T::splat(law.mean());
    let osc = s.value - mean;
    let dosc = s.d1 * omega;
    let value = mean + off + k * osc;
    // the general form below with every parameter rate zero
    let steady = (value, k * dosc, k * (s.d2 * omega * omega));
    match rates {
        None => steady,
        Some(([f1, off1, k1], [off2, k2], blending)) => {
            let omega_dot = T::splat(TAU) * f1; // d²ϕ/dt²
            let ddosc = s.d2 * omega * omega + s.d1 * omega_dot;
            let blended = (
                value,
                off1 + k1 * osc + k * dosc,
                off2 + k2 * osc + T::splat(2.0) * k1 * dosc + k * ddosc,
            );
            if blending.all() {
                blended
            } else {
                let (_, r, a) = steady;
                (
                    value,
                    T::select(blending, blended.1, r),
                    T::select(blending, blended.2, a),
                )
            }
        }
    }
}

/// The modifier `[offset, scale]` at parameter index `i` and, while blending, its rates
/// (see [`modified_angle`]).
#[inline(always)]
#[allow(clippy::type_complexity)]
fn modifier<T: Lane>(
    i: usize,
    p: &[T; N_PARAMS],
    rates: BlendRates<'_, T>,
) -> ([T; 2], Option<([T; 3], [T; 2], T::Mask)>) {
    // (a `match`, not `Option::map`: no closure on the lane path)
    #[allow(clippy::manual_map)]
    let rates = match rates {
        Some((p1, p2, m)) => Some(([p1[0], p1[i], p1[i + 1]], [p2[i], p2[i + 1]], m)),
        None => None,
    };
    ([p[i], p[i + 1]], rates)
}

/// The blend rates of [`KinematicsSchedule::angles_at`]: first and second time derivatives
/// of the parameters, and the lanes that blend.
type BlendRates<'a, T> = Option<(&'a [T; N_PARAMS], &'a [T; N_PARAMS], <T as Lane>::Mask)>;

/// Time-varying wing kinematics: the laws of both wings plus a blend of the controllable
/// parameters from `from` to `to` over `[blend_start_s, blend_start_s + blend_duration_s]`
/// with a quintic smooth step (continuous angles, rates and accelerations), and a wingbeat
/// phase that is the integral of the blended frequency (continuous at any frequency change).
///
/// The whole schedule is plain data: cloning it checkpoints it.
#[derive(Debug, Clone, PartialEq)]
pub struct KinematicsSchedule {
    laws: [WingLaw; 2],
    /// Both wings follow the same laws (then equal parameters give equal angles).
    same_laws: bool,
    from: [f64; N_PARAMS],
    to: [f64; N_PARAMS],
    blend_start_s: f64,
    blend_duration_s: f64,
    /// Phase at `blend_start_s`, rad (kept in [0, 2π) at each new blend).
    phase_at_start: f64,
    /// The abdomen's pitch and yaw relative to the thorax (at rest unless blended).
    abdomen: AbdomenBlend,
}

impl KinematicsSchedule {
    /// A schedule at the `target` parameters from t = 0 with phase 0 at t = 0.
    pub fn new(laws: [WingLaw; 2], target: KinematicsTarget) -> Self {
        let a = target.to_array();
        KinematicsSchedule {
            laws,
            same_laws: laws[0] == laws[1],
            from: a,
            to: a,
            blend_start_s: 0.0,
            blend_duration_s: 0.0,
            phase_at_start: 0.0,
            abdomen: AbdomenBlend::default(),
        }
    }

    /// The abdomen's schedule.
    pub fn abdomen(&self) -> &AbdomenBlend {
        &self.abdomen
    }

    /// Replaces the abdomen's schedule (snapshots).
    pub fn set_abdomen(&mut self, abdomen: AbdomenBlend) {
        self.abdomen = abdomen;
    }

    /// Starts blending the abdomen from its angles at `t` to `target` over `duration_s`
    /// (see [`AbdomenBlend::blend_to`]).
    pub fn blend_abdomen_to(
        &mut self,
        target: AbdomenTarget,
        t: f64,
        duration_s: f64,
    ) -> CoreResult<()> {
        self.abdomen.blend_to(target, t, duration_s)
    }

    /// Abdomen angles at `t`.
    #[inline]
    pub fn evaluate_abdomen(&self, t: f64) -> AbdomenAngles {
        self.abdomen.evaluate(t)
    }

    /// [`KinematicsSchedule::evaluate_abdomen`] of four schedules side by side.
    #[inline(always)]
    pub fn evaluate_abdomen_lanes(
        schedules: [&KinematicsSchedule; 4],
        t: [f64; 4],
    ) -> AbdomenAngles<F64x4> {
        AbdomenAngles::gather(&crate::lanes::lanes4(|l| {
            schedules[l].evaluate_abdomen(t[l])
        }))
    }

    /// The laws `[right, left]`.
    pub fn laws(&self) -> &[WingLaw; 2] {
        &self.laws
    }

    /// The parameters being blended towards (the latest target).
    pub fn target(&self) -> KinematicsTarget {
        KinematicsTarget::from_array(&self.to)
    }

    /// Number of values of [`KinematicsSchedule::blend_values`].
    pub const BLEND_VALUES: usize = 2 * N_PARAMS + 3;

    /// The blend as plain numbers (snapshots): `from` and `to` parameters, blend start and
    /// duration (s) and the phase at the start (rad); the laws are not included.
    pub fn blend_values(&self) -> [f64; Self::BLEND_VALUES] {
        let mut v = [0.0; Self::BLEND_VALUES];
        v[..N_PARAMS].copy_from_slice(&self.from);
        v[N_PARAMS..2 * N_PARAMS].copy_from_slice(&self.to);
        v[2 * N_PARAMS] = self.blend_start_s;
        v[2 * N_PARAMS + 1] = self.blend_duration_s;
        v[2 * N_PARAMS + 2] = self.phase_at_start;
        v
    }

    /// Restores a blend of [`KinematicsSchedule::blend_values`] (same laws).
    pub fn set_blend_values(&mut self, v: &[f64; Self::BLEND_VALUES]) {
        self.from.copy_from_slice(&v[..N_PARAMS]);
        self.to.copy_from_slice(&v[N_PARAMS..2 * N_PARAMS]);
        self.blend_start_s = v[2 * N_PARAMS];
        self.blend_duration_s = v[2 * N_PARAMS + 1];
        self.phase_at_start = v[2 * N_PARAMS + 2];
    }

    /// The parameters in force at `t` and the phase when no blend is running at `t`
    /// (before or after the blend window); `None` inside it.
    #[inline(always)]
    fn steady_params(&self, t: f64) -> Option<(&[f64; N_PARAMS], f64)> {
        let dt = t - self.blend_start_s;
        let tau = self.blend_duration_s;
        if dt <= 0.0 || tau <= 0.0 || dt >= tau {
            let (f0, f1) = (self.from[0], self.to[0]);
            Some(if dt <= 0.0 && tau > 0.0 {
                (&self.from, self.phase_at_start + TAU * f0 * dt)
            } else {
                let blended = TAU * (f0 * tau + (f1 - f0) * tau * 0.5);
                (
                    &self.to,
                    self.phase_at_start + blended + TAU * f1 * (dt - tau),
                )
            })
        } else {
            None
        }
    }

    /// Blended parameters, their first and second time derivatives at `t`, and the phase.
    #[inline]
    fn params_at(&self, t: f64) -> ([f64; N_PARAMS], [f64; N_PARAMS], [f64; N_PARAMS], f64) {
        if let Some((p, phase)) = self.steady_params(t) {
            // Outside the blend window: constant parameters.
            return (*p, [0.0; N_PARAMS], [0.0; N_PARAMS], phase);
        }
        let dt = t - self.blend_start_s;
        let tau = self.blend_duration_s;
        let (f0, f1) = (self.from[0], self.to[0]);
        let d = dt / tau;
        let (h, h1, h2, g) = smooth_step5(d);
        let mut p = [0.0; N_PARAMS];
        let mut p1 = [0.0; N_PARAMS];
        let mut p2 = [0.0; N_PARAMS];
        let (k1, k2) = (h1 / tau, h2 / (tau * tau));
        for i in 0..N_PARAMS {
            let diff = self.to[i] - self.from[i];
            p[i] = self.from[i] + diff * h;
            p1[i] = diff * k1;
            p2[i] = diff * k2;
        }
        let phase = self.phase_at_start + TAU * (f0 * dt + (f1 - f0) * tau * g);
        (p, p1, p2, phase)
    }

    /// Wingbeat phase at `t`, rad (continuous; not wrapped).
    pub fn phase(&self, t: f64) -> f64 {
        self.params_at(t).3
    }

    /// The wingbeat phase at `t` (rad, as [`KinematicsSchedule::phase`]) and its rate
    /// 2π f(t) (rad/s), without the other parameters (the step grid's node search).
    #[inline]
    pub fn phase_and_rate(&self, t: f64) -> (f64, f64) {
        if let Some((p, phase)) = self.steady_params(t) {
            return (phase, TAU * p[0]);
        }
        let dt = t - self.blend_start_s;
        let tau = self.blend_duration_s;
        let (f0, f1) = (self.from[0], self.to[0]);
        let (h, _, _, g) = smooth_step5(dt / tau);
        let phase = self.phase_at_start + TAU * (f0 * dt + (f1 - f0) * tau * g);
        (phase, TAU * (f0 + (f1 - f0) * h))
    }

    /// Instantaneous wingbeat frequency at `t`, Hz.
    pub fn frequency(&self, t: f64) -> f64 {
        self.params_at(t).0[0]
    }

    /// Starts blending from the parameters in force at `t` to `target` over
    /// `duration_s` (≥ 0; 0 switches at once — only safe when nothing changes).
    /// A blend still running at `t` is taken over from its current value (its rate is then
    /// not continuous: callers should let blends finish, e.g. blend window ≤ control period).
    pub fn blend_to(
        &mut self,
        target: KinematicsTarget,
        t: f64,
        duration_s: f64,
    ) -> CoreResult<()> {
        target.validate()?;
        if !(duration_s >= 0.0 && duration_s.is_finite()) {
            return Err(CoreError::InvalidAction {
                field: "blend_duration_s".into(),
                reason: format!("must be finite and >= 0, got {duration_s}"),
            });
        }
        let (p, _, _, phase) = self.params_at(t);
        self.from = p;
        self.to = target.to_array();
        self.blend_start_s = t;
        self.blend_duration_s = duration_s;
        self.phase_at_start = phase.rem_euclid(TAU);
        Ok(())
    }

    /// Angles of `[right, left]` at `t`, with analytic time derivatives.
    #[inline]
    pub fn evaluate(&self, t: f64) -> [WingAngles; 2] {
        match self.steady_params(t) {
            // No blend running (the usual case): the parameters are constant, so their
            // rates drop out.
            Some((p, phase)) => self.angles_at(phase, p, None),
            None => {
                let (p, p1, p2, phase) = self.params_at(t);
                self.angles_at(phase, &p, Some((&p1, &p2, true)))
            }
        }
    }

    /// [`KinematicsSchedule::evaluate`] of four schedules with the same laws, each at its
    /// own time, side by side: lane `l` holds `schedules[l].evaluate(t[l])`, bit for bit.
    #[inline(always)]
    pub fn evaluate_lanes(
        schedules: [&KinematicsSchedule; 4],
        t: [f64; 4],
    ) -> [WingAngles<F64x4>; 2] {
        let mut p = [F64x4::zero(); N_PARAMS];
        let mut p1 = [F64x4::zero(); N_PARAMS];
        let mut p2 = [F64x4::zero(); N_PARAMS];
        let mut phase = F64x4::zero();
        let mut blending = [false; 4];
        for l in 0..4 {
            let s = schedules[l];
            match s.steady_params(t[l]) {
                Some((q, ph)) => {
                    for i in 0..N_PARAMS {
                        p[i].0[l] = q[i];
                    }
                    phase.0[l] = ph;
                }
                None => {
                    let (q, q1, q2, ph) = s.params_at(t[l]);
                    for i in 0..N_PARAMS {
                        (p[i].0[l], p1[i].0[l], p2[i].0[l]) = (q[i], q1[i], q2[i]);
                    }
                    phase.0[l] = ph;
                    blending[l] = true;
                }
            }
        }
        let mask = <F64x4 as Lane>::Mask::from_fn(|l| blending[l]);
        let rates = mask.any().then_some((&p1, &p2, mask));
        schedules[0].angles_at(phase, &p, rates)
    }

    /// Angles of wing `w` given the phase harmonics `sc` (see [`AngleLaw::sample`]), the
    /// phase rate `omega`, the parameters `p` and, while blending, their rates.
    #[inline(always)]
    fn wing_angles<T: Lane>(
        &self,
        w: usize,
        sc: &[(T, T); 3],
        omega: T,
        p: &[T; N_PARAMS],
        rates: BlendRates<'_, T>,
    ) -> WingAngles<T> {
        let law = &self.laws[w];
        let base = 1 + 6 * w;
        let (m0, r0) = modifier(base, p, rates);
        let (m1, r1) = modifier(base + 2, p, rates);
        let (m2, r2) = modifier(base + 4, p, rates);
        let a = [
            modified_angle(&law.stroke, sc, omega, m0, r0),
            modified_angle(&law.deviation, sc, omega, m1, r1),
            modified_angle(&law.feathering, sc, omega, m2, r2),
        ];
        WingAngles {
            angle: [a[0].0, a[1].0, a[2].0],
            rate: [a[0].1, a[1].1, a[2].1],
            accel: [a[0].2, a[1].2, a[2].2],
        }
    }

    /// Angles at wingbeat phase `phase` for the parameters `p` and, while blending, their
    /// first and second time derivatives `rates` (`None`: constant parameters).
    #[inline(always)]
    fn angles_at<T: Lane>(
        &self,
        phase: T,
        p: &[T; N_PARAMS],
        rates: BlendRates<'_, T>,
    ) -> [WingAngles<T>; 2] {
        let omega = T::splat(TAU) * p[0]; // dϕ/dt
        let (s1, c1) = crate::math::sin_cos_lanes(phase);
        let s2 = T::splat(2.0) * s1 * c1;
        let c2 = c1 * c1 - s1 * s1;
        let s3 = s2 * c1 + c2 * s1;
        let c3 = c2 * c1 - s2 * s1;
        let sc = [(s1, c1), (s2, c2), (s3, c3)];
        // (no closures here: the lane step inlines all of this into its AVX2 kernel)
        let right = self.wing_angles(0, &sc, omega, p, rates);
        if !self.same_laws {
            return [right, self.wing_angles(1, &sc, omega, p, rates)];
        }
        // with the same laws and parameters (per lane) the left wing's angles are the right's
        let mut symmetric = T::Mask::splat(true);
        for i in 1..7 {
            symmetric = symmetric & p[i].eq_lane(p[i + 6]);
            if let Some((p1, p2, _)) = rates {
                symmetric = symmetric & p1[i].eq_lane(p1[i + 6]) & p2[i].eq_lane(p2[i + 6]);
            }
        }
        if symmetric.all() {
            [right, right]
        } else if !symmetric.any() {
            [right, self.wing_angles(1, &sc, omega, p, rates)]
        } else {
            let left = self.wing_angles(1, &sc, omega, p, rates);
            [right, WingAngles::select(symmetric, &right, &left)]
        }
    }
}
