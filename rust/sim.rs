//! The simulator: a [`Model`] plus the time-varying inputs (wing kinematics, wind, force
//! pulses), the state and the clock, advanced by fixed RK4 steps (the fast path) or by the
//! adaptive reference integrator.

use crate::config::{ModelConfig, StepGrid, REVERSAL_CLUSTERING};
use crate::disturbance::{ForcePulse, PulseSchedule, PulseStream, WindField};
use crate::dynamics::{AeroLoads, Constraint, ExternalInputs, Model, MomentumEnergy, TimePoint};
use crate::error::{CoreError, CoreResult};
use crate::integrate::{
    integrate_adaptive, rk4_step_staged, AdaptiveOptions, AdaptiveStats, ReversalGrid, StepTimes,
};
use crate::kinematics::{
    AbdomenAngles, AbdomenTarget, KinematicsSchedule, KinematicsTarget, WingAngles,
};
use crate::math::euler_321_from_quat;
use crate::state::{State, StateDerivative, StateVector, STATE_NAMES};
use nalgebra::Vector3;

#[path = "sim_lanes.rs"]
pub(crate) mod lanes;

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
    /// Abdomen pitch and yaw relative to the thorax, their rates and accelerations.
    pub abdomen_angles: AbdomenAngles,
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
    /// The mean step T/n, s (the step itself on the uniform grid).
    dt_s: f64,
    /// Where the steps fall ([`crate::config::IntegrationConfig::grid`]).
    times: StepTimes,
    /// The reversal grid's nodes of one half-stroke, with the half-stroke and the
    /// kinematics they were built under (rebuilt when either changes).
    grid_cache: Box<GridCache>,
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
    let abdomen = kinematics.evaluate_abdomen(t);
    let ext = external_inputs(wind, pulses, t);
    model.derivative_with_abdomen(y, &angles, &abdomen, &ext, dy)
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
    let abdomen = kinematics.evaluate_abdomen(t);
    let ext = external_inputs(wind, pulses, t);
    model.time_point_with_abdomen(&angles, &abdomen, &ext)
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

/// The reversal grid's nodes of half-stroke `q` (its m + 1 node times) built under the
/// simulator's kinematics; `q` is NaN (invalid) after anything that changes the wingbeat
/// phase (a new schedule, a blend, a restored snapshot).
#[derive(Debug, Clone)]
struct GridCache {
    q: f64,
    nodes: Vec<f64>,
}

impl GridCache {
    fn new() -> Self {
        GridCache {
            q: f64::NAN,
            nodes: Vec::new(),
        }
    }

    fn invalidate(&mut self) {
        self.q = f64::NAN;
    }
}

/// Largest body speed a step may produce, m/s (the moth flies at ~1 m/s; beyond this the
/// integration has blown up even if the numbers are still finite).
pub const MAX_SPEED_MPS: f64 = 1.0e3;
/// Largest body angular speed a step may produce, rad/s.
pub const MAX_ANGULAR_SPEED_RADPS: f64 = 1.0e5;

/// Largest distance of the centre of mass from the origin a state may have, m (1000 km: the
/// moth hovers within centimetres; beyond this the clock and the position lose precision).
pub const MAX_DISTANCE_M: f64 = 1.0e6;
/// Most RK4 steps one call of [`Simulator::run_steps`] / [`Simulator::run_for`] may take
/// (10^10: ~90 simulated days at the default step, hours of computing; loop for more).
pub const MAX_STEPS_PER_CALL: u64 = 10_000_000_000;

/// |v|: the plain sum of squares on the hot path (a step's state is sane), rescaled only
/// when it overflows, so 1e300 m/s reads as 1e300, not inf.
fn norm3(v: &Vector3<f64>) -> f64 {
    let n = v.norm();
    if n.is_finite() || !v.iter().all(|c| c.is_finite()) {
        return n;
    }
    let big = v.amax();
    big * (v / big).norm()
}

/// The one plausibility check of a state, shared by [`Simulator::set_state`] and every step:
/// `(field, reason)` of the first problem (a non-finite component, a speed beyond
/// [`MAX_SPEED_MPS`] / [`MAX_ANGULAR_SPEED_RADPS`], a position beyond [`MAX_DISTANCE_M`]),
/// or `None`. The quaternion is checked by the callers (a set state may be unnormalised, a
/// stepped one must stay near unit length).
fn implausible_state(y: &State) -> Option<(String, String)> {
    if !y.is_finite() {
        let (name, v) = STATE_NAMES
            .iter()
            .zip(y.to_array())
            .find(|(_, v)| !v.is_finite())?;
        return Some(((*name).into(), format!("must be finite, got {v}")));
    }
    let v = norm3(&y.velocity);
    if v > MAX_SPEED_MPS {
        return Some((
            "velocity".into(),
            format!("speed {v:.3e} m/s is beyond any flight (max {MAX_SPEED_MPS:e})"),
        ));
    }
    let w = norm3(&y.angular_velocity);
    if w > MAX_ANGULAR_SPEED_RADPS {
        return Some((
            "angular_velocity".into(),
            format!(
                "angular speed {w:.3e} rad/s is beyond any flight (max \
                 {MAX_ANGULAR_SPEED_RADPS:e})"
            ),
        ));
    }
    let r = norm3(&y.position);
    if r > MAX_DISTANCE_M {
        return Some((
            "position".into(),
            format!("distance {r:.3e} m from the origin exceeds {MAX_DISTANCE_M:e}"),
        ));
    }
    None
}

/// Why a state after a step cannot be physical ([`implausible_state`], or a quaternion
/// that drifted from unit length); `None` if it is fine.
fn implausible(y: &State) -> Option<String> {
    if let Some((field, reason)) = implausible_state(y) {
        return Some(format!("{field}: {reason} after an RK4 step"));
    }
    let q2 = y.attitude_norm_squared();
    if !(0.25..=4.0).contains(&q2) {
        return Some(format!("attitude quaternion degenerated (|q|² = {q2:e})"));
    }
    None
}

/// The reversal phase s_r of `kinematics` (fraction of `period_s`, in [0, 1)): where the
/// right wing's stroke rate turns from negative to positive, the start of the downstroke
/// (bisected to 1e-12 of the period from a 256-point scan); 0 if the stroke does not reverse.
fn reversal_phase(kinematics: &KinematicsSchedule, period_s: f64) -> f64 {
    let rate = |s: f64| kinematics.evaluate(s * period_s)[0].rate[0];
    const SCAN: usize = 256;
    let Some(i) = (0..SCAN).find(|&i| {
        let (a, b) = (i as f64 / SCAN as f64, (i + 1) as f64 / SCAN as f64);
        rate(a) <= 0.0 && rate(b) > 0.0
    }) else {
        return 0.0;
    };
    let (mut lo, mut hi) = (i as f64 / SCAN as f64, (i + 1) as f64 / SCAN as f64);
    while hi - lo > 1e-12 {
        let mid = 0.5 * (lo + hi);
        if rate(mid) <= 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    (0.5 * (lo + hi)).rem_euclid(1.0)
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
        let n = cfg.integration.steps_per_wingbeat;
        let dt_s = 1.0 / (f * n as f64);
        let times = match cfg.integration.grid {
            StepGrid::Uniform => StepTimes::Uniform { dt_s },
            StepGrid::Reversal => {
                let period = 1.0 / f;
                let s_r = reversal_phase(&kinematics, period);
                StepTimes::Reversal(ReversalGrid::new(period, n, REVERSAL_CLUSTERING, s_r))
            }
        };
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
            times,
            grid_cache: Box::new(GridCache::new()),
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

    /// Replaces the state (the quaternion is normalised). Rejects, naming the component
    /// ([`STATE_NAMES`], or `velocity`, `angular_velocity`, `position`, `quaternion`) and
    /// leaving the state unchanged, what a step would refuse ([`implausible_state`]:
    /// non-finite, speeds or position beyond any flight) and a quaternion that cannot be
    /// normalised (|q|² below 1e-24 or overflowing).
    pub fn set_state(&mut self, state: &State) -> CoreResult<()> {
        if let Some((field, reason)) = implausible_state(state) {
            return Err(CoreError::InvalidState { field, reason });
        }
        let mut s = *state;
        let q2 = s.attitude_norm_squared();
        if !(1e-24..=f64::MAX).contains(&q2) {
            return Err(CoreError::InvalidState {
                field: "quaternion".into(),
                reason: format!("cannot be normalised (|q|² = {q2:e})"),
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

    /// The mean RK4 step T/n, s: the step itself on the uniform grid; on the reversal grid
    /// the steps vary ([`Simulator::step_times`]) and a half-stroke of n/2 of them lasts
    /// exactly n/2 × this.
    pub fn dt(&self) -> f64 {
        self.dt_s
    }

    /// Where the steps fall.
    pub fn step_times(&self) -> &StepTimes {
        &self.times
    }

    /// The step from time `t`: its size h and end time, s ([`StepTimes::step_from`] under
    /// the simulator's kinematics).
    pub fn step_at(&self, t: f64) -> (f64, f64) {
        let kin = &self.kinematics;
        self.times.step_from(t, &|t| kin.phase_and_rate(t))
    }

    /// The step from the current time, as [`Simulator::step_at`] gives it (the reversal
    /// grid's nodes of one half-stroke cached between steps: built once per half-stroke
    /// and kinematics, so once per control step of a half-stroke).
    #[inline]
    pub fn next_step(&mut self) -> (f64, f64) {
        let t = self.time_s;
        let g = match &self.times {
            StepTimes::Uniform { dt_s } => return (*dt_s, t + dt_s),
            StepTimes::Reversal(g) => g,
        };
        let cache = &mut *self.grid_cache;
        let kin = &self.kinematics;
        // the cached half-stroke while it holds the step (what half_stroke_ahead would give,
        // or the one after it when t sits on its first node: the same step either way)
        if !cache.q.is_nan() && g.holds(t, &cache.nodes) {
            if let Some(step) = g.step_on(t, &cache.nodes) {
                return step;
            }
        }
        let q = g.half_stroke_ahead(t);
        for q in [q, q + 1.0] {
            if cache.q.to_bits() != q.to_bits() {
                g.nodes_into(q, &|t| kin.phase_and_rate(t), &mut cache.nodes);
                cache.q = q;
            }
            if let Some(step) = g.step_on(t, &cache.nodes) {
                return step;
            }
        }
        // not reached (as in StepTimes::step_from)
        self.times.step_from(t, &|t| kin.phase_and_rate(t))
    }

    /// Replaces the reversal grid's clustering amplitude a (in [0, 1); the configured grid
    /// uses [`REVERSAL_CLUSTERING`]), for integrator studies. A ConfigError naming
    /// `integration.grid` on the uniform grid, one naming `clustering` outside [0, 1).
    pub fn set_reversal_clustering(&mut self, a: f64) -> CoreResult<()> {
        if !(0.0..1.0).contains(&a) {
            return Err(CoreError::config(
                "clustering",
                format!("must lie in [0, 1), got {a}"),
            ));
        }
        if !matches!(self.times, StepTimes::Reversal(_)) {
            return Err(CoreError::config(
                "integration.grid",
                "the clustering is the reversal grid's",
            ));
        }
        let cfg = self.model.config();
        let period = 1.0 / cfg.kinematics.frequency_hz;
        let n = cfg.integration.steps_per_wingbeat;
        let nominal = KinematicsSchedule::new(
            cfg.kinematics.wing_laws(),
            KinematicsTarget::nominal(cfg.kinematics.frequency_hz),
        );
        let s_r = reversal_phase(&nominal, period);
        self.times = StepTimes::Reversal(ReversalGrid::new(period, n, a, s_r));
        self.grid_cache.invalidate();
        Ok(())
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
        self.grid_cache.invalidate();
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
        self.grid_cache.invalidate();
        self.kinematics.blend_to(target, self.time_s, duration_s)
    }

    /// Blends the abdomen's pitch and yaw (relative to the thorax) to `target` over
    /// `duration_s` starting now (quintic smooth step, as [`Simulator::blend_kinematics`]).
    pub fn blend_abdomen(&mut self, target: AbdomenTarget, duration_s: f64) -> CoreResult<()> {
        self.time_points[self.current].0 = f64::NAN;
        self.kinematics
            .blend_abdomen_to(target, self.time_s, duration_s)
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
        self.grid_cache.invalidate();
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
    /// is built at the three distinct nodes t, t + h/2, t1, and the last is kept for the
    /// next step, so each step builds two. The step h and its end t1 come from the grid
    /// ([`Simulator::next_step`]; on the uniform grid h = dt, t1 = t + dt).
    #[inline]
    pub fn step(&mut self) -> CoreResult<()> {
        let t = self.time_s;
        let (h, t1) = self.next_step();
        let cur = self.current;
        // draw the random disturbances acting in the step (no allocation after that)
        self.wind.prepare(t, t1);
        self.pulses.prepare(t, t1);
        // (the nodes are built from the inputs alone, straight into their slots)
        let (model, kin, wind, pulses) = (&self.model, &self.kinematics, &self.wind, &self.pulses);
        let node = |t: f64, out: &mut TimePoint| {
            let angles = kin.evaluate(t);
            let abdomen = kin.evaluate_abdomen(t);
            let ext = external_inputs(wind, pulses, t);
            model.time_point_into(&angles, &abdomen, &ext, out);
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
        // the t1 node becomes the next step's t node
        self.current = 1 - cur;
        Ok(())
    }

    /// `n` RK4 steps (stops at the first divergence); at most [`MAX_STEPS_PER_CALL`].
    pub fn run_steps(&mut self, n: u64) -> CoreResult<()> {
        if n > MAX_STEPS_PER_CALL {
            return Err(CoreError::config(
                "n",
                format!("must be <= {MAX_STEPS_PER_CALL} steps per call, got {n}"),
            ));
        }
        for _ in 0..n {
            self.step()?;
        }
        Ok(())
    }

    /// The number of RK4 steps covering `duration_s` (finite, >= 0; rounded to the nearest
    /// whole mean step: exact on the uniform grid, and on the reversal grid for whole
    /// half-strokes from a half-stroke's start), at most [`MAX_STEPS_PER_CALL`].
    pub fn steps_for(&self, duration_s: f64) -> CoreResult<u64> {
        crate::error::require_non_negative("duration_s", duration_s)?;
        let n = (duration_s / self.dt_s).round();
        if n > MAX_STEPS_PER_CALL as f64 {
            return Err(CoreError::config(
                "duration_s",
                format!("{duration_s} s is {n:e} steps, more than {MAX_STEPS_PER_CALL} per call"),
            ));
        }
        Ok(n as u64)
    }

    /// RK4 steps covering `duration_s` (see [`Simulator::steps_for`]).
    pub fn run_for(&mut self, duration_s: f64) -> CoreResult<()> {
        self.run_steps(self.steps_for(duration_s)?)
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
        let abdomen = self.kinematics.evaluate_abdomen(t);
        let ext = external_inputs(&self.wind, &self.pulses, t);
        let mut dy = State::zeros();
        let aero =
            self.model
                .derivative_with_abdomen(&self.state, &angles, &abdomen, &ext, &mut dy);
        Diagnostics {
            time_s: t,
            wing_angles: angles,
            abdomen_angles: abdomen,
            aero,
            external_force: ext.force_body,
            external_moment: ext.moment_body,
            wind: ext.wind_inertial,
            momentum: self
                .model
                .momentum_energy_with_abdomen(&self.state, &angles, &abdomen),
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::state::STATE_LEN;

    fn field(e: CoreError) -> String {
        match e {
            CoreError::InvalidState { field, .. } => field,
            other => panic!("expected an invalid state, got {other:?}"),
        }
    }

    #[test]
    fn set_state_refuses_what_a_step_refuses_and_keeps_the_state() {
        let mut sim = Simulator::new(&ModelConfig::default()).unwrap();
        let before = *sim.state();
        for (i, v, name) in [
            (3, 1e200, "quaternion"),
            (3, 0.0, "quaternion"),
            (7, 1e300, "velocity"),
            (12, 2e5, "angular_velocity"),
            (1, 1e7, "position"),
            (9, f64::NAN, "w"),
        ] {
            let mut y: [f64; STATE_LEN] = before.to_array();
            y[i] = v;
            assert_eq!(field(sim.set_state_vector(&y).unwrap_err()), name);
            assert_eq!(sim.state(), &before);
        }
        let mut y = before;
        y.attitude = [1e150, 0.0, 0.0, 0.0];
        sim.set_state(&y).unwrap();
        assert_eq!(sim.state().attitude[0], 1.0);
    }

    fn reversal(steps: u32) -> Simulator {
        let cfg = ModelConfig {
            integration: crate::config::IntegrationConfig {
                grid: StepGrid::Reversal,
                steps_per_wingbeat: steps,
            },
            ..ModelConfig::default()
        };
        let mut sim = Simulator::new(&cfg).unwrap();
        // free flight off the hover start: a forward speed and a pitch rate
        let mut y = sim.state().to_array();
        y[7] = 0.1;
        y[11] = 5.0;
        sim.set_state_vector(&y).unwrap();
        sim
    }

    /// The reversal grid clusters the steps at the default kinematics' reversals (phase
    /// 0.983 of the measured stroke, BENCHMARKS.md's study), a half-stroke of n/2 steps
    /// ends exactly on T/2 and `run_for` counts the grid's steps.
    #[test]
    fn reversal_grid_steps_land_on_the_half_strokes() {
        let mut sim = reversal(28);
        let period = 28.0 * sim.dt();
        let mut probe = sim.clone();
        let s: Vec<f64> = (0..14)
            .map(|_| {
                let h = probe.next_step().0;
                probe.step().unwrap();
                h
            })
            .collect();
        // the two shortest steps meet at the reversal, s_r T (≈ 0.983 T, i.e. 0.966 of
        // the second half-stroke): the grid's last two of every half-stroke
        let s_r = reversal_phase(sim.kinematics(), period);
        let t_r = (s_r - 0.5) * period;
        let mut order: Vec<usize> = (0..s.len()).collect();
        order.sort_by(|&a, &b| s[a].total_cmp(&s[b]));
        let shortest = (order[0].min(order[1]), order[0].max(order[1]));
        assert_eq!(shortest, (12, 13), "{s:?}");
        let node = |j: usize| s[..j].iter().sum::<f64>();
        assert!(node(12) <= t_r && t_r <= node(14), "{t_r} {s:?}");
        assert_eq!(sim.steps_for(0.5 * period).unwrap(), 14);
        sim.run_for(0.5 * period).unwrap();
        assert_eq!(sim.time(), 0.5 * period);
        sim.run_steps(14 * 5).unwrap();
        assert_eq!(sim.time(), 3.0 * period);
        assert_eq!(sim.step_count(), 84);
    }

    /// A snapshot taken on the reversal grid continues bit for bit (the step is a function
    /// of the time alone), and two runs from one start are equal.
    #[test]
    fn reversal_grid_runs_are_deterministic_and_resumable() {
        let mut a = reversal(28);
        let mut b = reversal(28);
        a.run_steps(9).unwrap();
        let snap = a.snapshot();
        a.run_steps(33).unwrap();
        b.run_steps(42).unwrap();
        assert_eq!(a.state(), b.state());
        assert_eq!(a.time().to_bits(), b.time().to_bits());
        let mut c = reversal(28);
        c.restore(&snap);
        c.run_steps(33).unwrap();
        assert_eq!(c.state(), a.state());
        assert_eq!(c.time().to_bits(), a.time().to_bits());
    }

    /// RK4 on the reversal grid converges at fourth order on the moth's own free flight:
    /// the least-squares slope of log(error) against log(steps per wingbeat), 28–448 steps,
    /// after one wingbeat against 3584 steps. Single halvings scatter (80 steps are 4×
    /// better than 96: the reversals' transients fall between nodes differently at each
    /// count, BENCHMARKS.md), so the order is a fit over 15 counts; measured 4.2.
    #[test]
    fn reversal_grid_converges_at_fourth_order_on_the_flight() {
        let run = |n: u32| {
            let mut sim = reversal(n);
            sim.run_steps(n as u64).unwrap();
            (sim.state().to_array(), *sim.model().units())
        };
        let (reference, u) = run(3584);
        let err = |n: u32| {
            let (y, _) = run(n);
            (7..13)
                .map(|i| {
                    let scale = if i < 10 {
                        u.velocity_mps
                    } else {
                        u.angular_velocity_radps
                    };
                    ((y[i] - reference[i]) / scale).abs()
                })
                .fold(0.0, f64::max)
        };
        let counts = [
            28u32, 40, 48, 56, 64, 80, 96, 112, 128, 160, 192, 224, 256, 320, 448,
        ];
        let pts: Vec<(f64, f64)> = counts
            .iter()
            .map(|&n| ((n as f64).ln(), err(n).ln()))
            .collect();
        let k = pts.len() as f64;
        let (mx, my) = (
            pts.iter().map(|p| p.0).sum::<f64>() / k,
            pts.iter().map(|p| p.1).sum::<f64>() / k,
        );
        let slope = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum::<f64>()
            / pts.iter().map(|p| (p.0 - mx).powi(2)).sum::<f64>();
        let order = -slope;
        // 4 for RK4; ±0.6 for the scatter of the fit (its range over sub-ranges of the
        // counts: 3.6–4.7)
        assert!((order - 4.0).abs() < 0.6, "order {order}");
    }

    #[test]
    fn absurd_run_lengths_are_refused() {
        let mut sim = Simulator::new(&ModelConfig::default()).unwrap();
        assert!(sim.run_steps(MAX_STEPS_PER_CALL + 1).is_err());
        assert!(sim.run_for(1e300).is_err());
        assert!(sim.run_for(f64::NAN).is_err());
        assert_eq!(sim.steps_for(10.4 * sim.dt()).unwrap(), 10);
        assert_eq!(sim.time(), 0.0);
    }
}
