//! The simulator: a [`Model`] plus the time-varying inputs (wing kinematics, wind, force
//! pulses), the state and the clock, advanced by fixed RK4 steps (the fast path) or by the
//! adaptive reference integrator.

use crate::config::ModelConfig;
use crate::disturbance::{ForcePulse, PulseSchedule, PulseStream, WindField};
use crate::dynamics::{AeroLoads, Constraint, ExternalInputs, Model, MomentumEnergy, TimePoint};
use crate::error::{CoreError, CoreResult};
use crate::integrate::{integrate_adaptive, rk4_step_staged, AdaptiveOptions, AdaptiveStats};
use crate::kinematics::{KinematicsSchedule, KinematicsTarget, WingAngles};
use crate::math::euler_321_from_quat;
use crate::state::{State, StateDerivative, StateVector, STATE_NAMES};
use nalgebra::Vector3;

/// Everything that changes during a run. Restoring a snapshot into a simulator of the same
/// model reproduces the continuation bit for bit.
#[derive(Debug, Clone)]
pub struct Snapshot {
    /// State.
    pub state: State,
    /// Time, s.
    pub time_s: f64,
    /// RK4 steps taken since construction.
    pub step_count: u64,
    /// Wing kinematics schedule (laws, blend, phase).
    pub kinematics: KinematicsSchedule,
    /// Scheduled and random force/moment pulses.
    pub pulses: PulseSchedule,
    /// Wind field.
    pub wind: WindField,
}

/// What the simulator reports about its current instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Diagnostics {
    /// Time, s.
    pub time_s: f64,
    /// Wing angles, rates and accelerations `[right, left]`.
    pub wing_angles: [WingAngles; 2],
    /// Aerodynamic loads (body axes, moments about the body centre of mass).
    pub aero: AeroLoads,
    /// External (pulse) force, body axes, N, and moment, N·m.
    pub external_force: Vector3<f64>,
    /// External moment about the body centre of mass, body axes, N·m.
    pub external_moment: Vector3<f64>,
    /// Wind velocity, inertial axes, m/s.
    pub wind: Vector3<f64>,
    /// Momentum and energy of the five bodies.
    pub momentum: MomentumEnergy,
    /// 3-2-1 Euler angles `(yaw, pitch, roll)`, rad.
    pub euler_rad: (f64, f64, f64),
    /// Full state derivative at this instant.
    pub state_derivative: StateDerivative,
}

/// A hawkmoth in flight: model, inputs, state and clock.
#[derive(Debug, Clone)]
pub struct Simulator {
    model: Model,
    kinematics: KinematicsSchedule,
    wind: WindField,
    pulses: PulseSchedule,
    state: State,
    time_s: f64,
    dt_s: f64,
    step_count: u64,
    /// Time points with their times, kept between steps: `time_points[current]` is the one
    /// at `time_s` left by the previous step (its t + h node) if the inputs have not changed
    /// since (else its time is NaN: invalid); the other slot receives the next step's t + h
    /// node in place.
    time_points: Box<[(f64, TimePoint); 2]>,
    current: usize,
}

/// The right-hand side `f(t, y)` of the simulator's ODE.
#[inline]
fn evaluate_rhs(
    model: &Model,
    kinematics: &KinematicsSchedule,
    wind: &WindField,
    pulses: &PulseSchedule,
    t: f64,
    y: &State,
    dy: &mut StateDerivative,
) -> AeroLoads {
    let angles = kinematics.evaluate(t);
    let ext = external_inputs(wind, pulses, t);
    model.derivative(y, &angles, &ext, dy)
}

/// The time-only part of the derivative at `t` (see [`Simulator::time_point`]).
#[inline]
fn time_point_of(
    model: &Model,
    kinematics: &KinematicsSchedule,
    wind: &WindField,
    pulses: &PulseSchedule,
    t: f64,
) -> TimePoint {
    let angles = kinematics.evaluate(t);
    let ext = external_inputs(wind, pulses, t);
    model.time_point(&angles, &ext)
}

#[inline]
fn external_inputs(wind: &WindField, pulses: &PulseSchedule, t: f64) -> ExternalInputs {
    let mut ext = ExternalInputs::default();
    if !wind.is_calm() {
        ext.wind_inertial = wind.velocity(t);
    }
    pulses.add_force_moment(t, &mut ext.force_body, &mut ext.moment_body);
    ext
}

/// Largest body speed a step may produce, m/s (the moth flies at ~1 m/s; beyond this the
/// integration has blown up even if the numbers are still finite).
pub const MAX_SPEED_MPS: f64 = 1.0e3;
/// Largest body angular speed a step may produce, rad/s.
pub const MAX_ANGULAR_SPEED_RADPS: f64 = 1.0e5;

/// Why a state after a step cannot be physical: non-finite, a degenerate quaternion, or a
/// speed beyond [`MAX_SPEED_MPS`] / [`MAX_ANGULAR_SPEED_RADPS`]; `None` if it is fine.
fn implausible(y: &State) -> Option<String> {
    if !y.is_finite() {
        return Some("non-finite state after an RK4 step".into());
    }
    let q2 = y.attitude_norm_squared();
    if !(0.25..=4.0).contains(&q2) {
        return Some(format!("attitude quaternion degenerated (|q|² = {q2:e})"));
    }
    let v2 = y.velocity.norm_squared();
    let w2 = y.angular_velocity.norm_squared();
    if v2 > MAX_SPEED_MPS * MAX_SPEED_MPS || w2 > MAX_ANGULAR_SPEED_RADPS * MAX_ANGULAR_SPEED_RADPS
    {
        return Some(format!(
            "speed {:.3e} m/s or angular speed {:.3e} rad/s beyond any flight",
            v2.sqrt(),
            w2.sqrt()
        ));
    }
    None
}

impl Simulator {
    /// A simulator of `config` at the hover reference start (origin, level, at rest),
    /// t = 0, nominal kinematics, the configured wind.
    pub fn new(config: &ModelConfig) -> CoreResult<Self> {
        let model = Model::new(config)?;
        let wind = WindField::new(&config.wind)?;
        Ok(Self::from_model(model, wind))
    }

    /// A simulator of an already built model with the given wind.
    pub fn from_model(model: Model, wind: WindField) -> Self {
        let cfg = model.config();
        let f = cfg.kinematics.frequency_hz;
        let kinematics =
            KinematicsSchedule::new(cfg.kinematics.wing_laws(), KinematicsTarget::nominal(f));
        let dt_s = 1.0 / (f * cfg.integration.steps_per_wingbeat as f64);
        // storage for the cached nodes (marked invalid)
        let placeholder = time_point_of(&model, &kinematics, &wind, &PulseSchedule::default(), 0.0);
        Simulator {
            model,
            kinematics,
            wind,
            pulses: PulseSchedule::default(),
            state: State::rest(),
            time_s: 0.0,
            dt_s,
            step_count: 0,
            time_points: Box::new([(f64::NAN, placeholder), (f64::NAN, placeholder)]),
            current: 0,
        }
    }

    /// The model.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// Sets the motion constraint (free flight, or one stroke-plane DOF free).
    pub fn set_constraint(&mut self, constraint: Constraint) {
        self.time_points[self.current].0 = f64::NAN;
        self.model.set_constraint(constraint);
    }

    /// The current state.
    pub fn state(&self) -> &State {
        &self.state
    }

    /// Replaces the state (the quaternion is normalised). Rejects non-finite values and a
    /// zero quaternion, naming the component ([`STATE_NAMES`]).
    pub fn set_state(&mut self, state: &State) -> CoreResult<()> {
        for (name, v) in STATE_NAMES.iter().zip(state.to_array()) {
            if !v.is_finite() {
                return Err(CoreError::InvalidState {
                    field: (*name).into(),
                    reason: format!("must be finite, got {v}"),
                });
            }
        }
        let mut s = *state;
        if s.attitude_norm_squared() < 1e-24 {
            return Err(CoreError::InvalidState {
                field: "quaternion".into(),
                reason: "must not be zero".into(),
            });
        }
        s.normalize_attitude();
        self.state = s;
        Ok(())
    }

    /// [`Simulator::set_state`] from the flat vector ([`STATE_NAMES`] order).
    pub fn set_state_vector(&mut self, y: &StateVector) -> CoreResult<()> {
        self.set_state(&State::from_array(y))
    }

    /// Time, s.
    pub fn time(&self) -> f64 {
        self.time_s
    }

    /// Sets the clock (s); the kinematics phase is a function of time, so this moves the
    /// wingbeat too.
    pub fn set_time(&mut self, time_s: f64) -> CoreResult<()> {
        crate::error::require_finite("time_s", time_s)?;
        self.time_points[self.current].0 = f64::NAN;
        self.time_s = time_s;
        Ok(())
    }

    /// Fixed RK4 step, s.
    pub fn dt(&self) -> f64 {
        self.dt_s
    }

    /// RK4 steps per wingbeat at the configured frequency.
    pub fn steps_per_wingbeat(&self) -> u32 {
        self.model.config().integration.steps_per_wingbeat
    }

    /// RK4 steps taken.
    pub fn step_count(&self) -> u64 {
        self.step_count
    }

    /// The wing kinematics schedule.
    pub fn kinematics(&self) -> &KinematicsSchedule {
        &self.kinematics
    }

    /// Replaces the kinematics schedule (e.g. another trim).
    pub fn set_kinematics(&mut self, schedule: KinematicsSchedule) {
        self.time_points[self.current].0 = f64::NAN;
        self.kinematics = schedule;
    }

    /// Blends the controllable kinematic parameters to `target` over `duration_s`
    /// starting now (quintic smooth step; wing angles, rates and accelerations continuous).
    pub fn blend_kinematics(
        &mut self,
        target: KinematicsTarget,
        duration_s: f64,
    ) -> CoreResult<()> {
        self.time_points[self.current].0 = f64::NAN;
        self.kinematics.blend_to(target, self.time_s, duration_s)
    }

    /// Schedules a force/moment pulse.
    pub fn add_pulse(&mut self, pulse: ForcePulse) {
        self.time_points[self.current].0 = f64::NAN;
        self.pulses.push(pulse);
    }

    /// Removes every pulse, scheduled and random.
    pub fn clear_pulses(&mut self) {
        self.time_points[self.current].0 = f64::NAN;
        self.pulses.clear();
    }

    /// The scheduled pulses.
    pub fn pulses(&self) -> &[ForcePulse] {
        self.pulses.scheduled()
    }

    /// Replaces the random pulses (an episode's, drawn lazily).
    pub fn set_random_pulses(&mut self, pulses: PulseStream) {
        self.time_points[self.current].0 = f64::NAN;
        self.pulses.set_random(pulses);
    }

    /// The pulses, scheduled and random.
    pub fn pulse_schedule(&self) -> &PulseSchedule {
        &self.pulses
    }

    /// Replaces the wind field.
    pub fn set_wind(&mut self, wind: WindField) {
        self.time_points[self.current].0 = f64::NAN;
        self.wind = wind;
    }

    /// The wind field.
    pub fn wind(&self) -> &WindField {
        &self.wind
    }

    /// Everything that changes during a run.
    pub fn snapshot(&self) -> Snapshot {
        Snapshot {
            state: self.state,
            time_s: self.time_s,
            step_count: self.step_count,
            kinematics: self.kinematics.clone(),
            pulses: self.pulses.clone(),
            wind: self.wind.clone(),
        }
    }

    /// Restores a snapshot taken from a simulator of the same model.
    pub fn restore(&mut self, snap: &Snapshot) {
        self.time_points[self.current].0 = f64::NAN;
        self.state = snap.state;
        self.time_s = snap.time_s;
        self.step_count = snap.step_count;
        self.kinematics = snap.kinematics.clone();
        self.pulses.clone_from(&snap.pulses);
        self.wind = snap.wind.clone();
    }

    /// State derivative at time `t` and state `y` under the simulator's inputs.
    pub fn derivative(&self, t: f64, y: &State) -> StateDerivative {
        let mut dy = State::zeros();
        evaluate_rhs(
            &self.model,
            &self.kinematics,
            &self.wind,
            &self.pulses,
            t,
            y,
            &mut dy,
        );
        dy
    }

    /// The time-only part of the derivative at `t` under the simulator's inputs.
    #[inline]
    pub fn time_point(&self, t: f64) -> TimePoint {
        time_point_of(&self.model, &self.kinematics, &self.wind, &self.pulses, t)
    }

    /// One fixed RK4 step. A step that produces a non-finite state is not applied: the
    /// simulator keeps the state before it and returns [`CoreError::Diverged`].
    ///
    /// The time-only part of the derivative (kinematics, wing frames, composite inertia)
    /// is built at the three distinct nodes t, t + h/2, t + h, and the last is kept for the
    /// next step, so each step builds two.
    #[inline]
    pub fn step(&mut self) -> CoreResult<()> {
        let (t, h) = (self.time_s, self.dt_s);
        let cur = self.current;
        let t1 = t + h;
        // draw the random disturbances acting in the step (no allocation after that)
        self.wind.prepare(t, t1);
        self.pulses.prepare(t, t1);
        // (the nodes are built from the inputs alone, straight into their slots)
        let (model, kin, wind, pulses) = (&self.model, &self.kinematics, &self.wind, &self.pulses);
        let node = |t: f64, out: &mut TimePoint| {
            let angles = kin.evaluate(t);
            let ext = external_inputs(wind, pulses, t);
            model.time_point_into(&angles, &ext, out);
        };
        let [first, second] = &mut *self.time_points;
        let (slot0, slot1) = if cur == 0 {
            (first, second)
        } else {
            (second, first)
        };
        if slot0.0.to_bits() != t.to_bits() {
            node(t, &mut slot0.1);
            slot0.0 = t;
        }
        node(t1, &mut slot1.1);
        slot1.0 = t1;
        let tp_half = time_point_of(model, kin, wind, pulses, t + 0.5 * h);
        let (tp0, tp1) = (&slot0.1, &slot1.1);
        let model = &self.model;
        let nodes = [tp0, &tp_half, &tp_half, tp1];
        let mut rhs = |stage: usize, y: &State, dy: &mut StateDerivative| {
            model.derivative_at(nodes[stage], y, dy);
        };
        let mut y = self.state;
        rk4_step_staged(&mut rhs, &mut y, h);
        if let Some(reason) = implausible(&y) {
            // the node at t stays cached
            return Err(CoreError::Diverged { time_s: t, reason });
        }
        y.normalize_attitude();
        self.state = y;
        self.time_s = t1;
        self.step_count += 1;
        // the t + h node becomes the next step's t node
        self.current = 1 - cur;
        Ok(())
    }

    /// `n` RK4 steps (stops at the first divergence).
    pub fn run_steps(&mut self, n: u64) -> CoreResult<()> {
        for _ in 0..n {
            self.step()?;
        }
        Ok(())
    }

    /// RK4 steps covering `duration_s` (rounded to the nearest whole step).
    pub fn run_for(&mut self, duration_s: f64) -> CoreResult<()> {
        crate::error::require_non_negative("duration_s", duration_s)?;
        self.run_steps((duration_s / self.dt_s).round() as u64)
    }

    /// Integrates to `t1` with the adaptive Dormand–Prince reference integrator
    /// (does not count RK4 steps).
    pub fn integrate_adaptive_to(
        &mut self,
        t1: f64,
        opts: &AdaptiveOptions,
    ) -> CoreResult<AdaptiveStats> {
        let (model, kin, wind, pulses) = (&self.model, &self.kinematics, &self.wind, &self.pulses);
        // the generic Dormand–Prince loops work on the flat vector
        let mut rhs = |t: f64, y: &StateVector, dy: &mut StateVector| {
            let mut d = State::zeros();
            evaluate_rhs(model, kin, wind, pulses, t, &State::from_array(y), &mut d);
            *dy = d.to_array();
        };
        let mut y = self.state.to_array();
        let stats = integrate_adaptive(&mut rhs, self.time_s, t1, &mut y, opts)?;
        let mut y = State::from_array(&y);
        y.normalize_attitude();
        self.state = y;
        self.time_s = t1;
        self.time_points[self.current].0 = f64::NAN;
        Ok(stats)
    }

    /// Diagnostics at the current instant (computed on demand; not on the step path).
    pub fn diagnostics(&self) -> Diagnostics {
        let t = self.time_s;
        let angles = self.kinematics.evaluate(t);
        let ext = external_inputs(&self.wind, &self.pulses, t);
        let mut dy = State::zeros();
        let aero = self.model.derivative(&self.state, &angles, &ext, &mut dy);
        Diagnostics {
            time_s: t,
            wing_angles: angles,
            aero,
            external_force: ext.force_body,
            external_moment: ext.moment_body,
            wind: ext.wind_inertial,
            momentum: self.model.momentum_energy(&self.state, &angles),
            euler_rad: euler_321_from_quat(&self.state.attitude),
            state_derivative: dy,
        }
    }

    /// Body-axis velocity (u, v, w), m/s.
    pub fn velocity(&self) -> Vector3<f64> {
        self.state.velocity
    }

    /// Body angular velocity (p, q, r), rad/s.
    pub fn angular_velocity(&self) -> Vector3<f64> {
        self.state.angular_velocity
    }

    /// Inertial position of the body centre of mass, m.
    pub fn position(&self) -> Vector3<f64> {
        self.state.position
    }
}
