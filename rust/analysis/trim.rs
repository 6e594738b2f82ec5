//! Trim (MODEL.md §7): a periodic motion over one wingbeat whose mean body velocities
//! are those of a commanded forward speed and climb rate in still air (both zero: the
//! hover trim), found by single shooting.
//!
//! **Unknowns**: the selected trim variables (kinematic parameters, see [`TrimVariable`])
//! and the longitudinal initial state at the start of a downstroke (u₀, w₀, q₀ and,
//! optionally, the pitch angle Θ₀). The lateral states stay zero by the mirror symmetry of
//! the kinematics.
//!
//! **Equations** (all nondimensional, table N): after one wingbeat the state returns,
//! u(T) − u₀ = w(T) − w₀ = q(T) − q₀ = Θ(T) − Θ₀ = 0, and the wingbeat means of the body
//! velocities vanish, ⟨u⟩ = ⟨w⟩ = 0 (⟨q⟩ = 0 follows from the periodic pitch). At a
//! forward speed V ≠ 0 ([`TrimOptions::speed_mps`]) or climb rate W ≠ 0
//! ([`TrimOptions::climb_mps`], positive up) the means are those of the command seen from
//! the body, ⟨u⟩ = V⟨R₁₁⟩ − W⟨R₃₁⟩, ⟨w⟩ = V⟨R₁₃⟩ − W⟨R₃₃⟩ (R the body-to-earth rotation:
//! the earth velocity (V, 0, −W) (north, east, down) in body axes, averaged over the
//! nodes), so the body flies at V forward and W up on the cycle average and V = W = 0 is
//! the hover problem, unchanged. The means are
//! the rectangle rule over the RK4 nodes of the cycle, which is spectrally accurate for a
//! periodic integrand.
//!
//! **Solver**: Newton's method with a central-difference Jacobian, the step from a
//! least-squares (SVD) solve — the minimum-norm step when there are more unknowns than
//! equations — and a backtracking line search on the residual norm.
//!
//! [`TrimMemo`] keeps results per (configuration, options) for callers that share trims
//! (the batch of environments, the Python binding's process-wide memo).

use crate::config::ModelConfig;
use crate::disturbance::WindConfig;
use crate::error::{CoreError, CoreResult};
use crate::kinematics::WingLawConfig;
use crate::math::{euler_321_from_quat, quat_from_euler_321};
use crate::sim::Simulator;
use crate::state::State;
use nalgebra::{DMatrix, DVector, Vector3};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::sync::Mutex;

/// A kinematic parameter the trim may adjust.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TrimVariable {
    /// a0 of the stroke position φ, rad, in the kinematic set's own convention (the mean
    /// is a0/2). For the sinusoidal set: twice its mean stroke angle.
    PhiA0,
    /// a0 of the feathering α, rad (mean a0/2). For the sinusoidal set: twice its mean
    /// feathering angle.
    AlphaA0,
    /// a0 of the deviation θ, rad (Fourier sets only).
    ThetaA0,
    /// Wingbeat frequency f, Hz.
    FrequencyHz,
    /// Factor on the stroke oscillation about its mean (1 = as configured).
    StrokeScale,
}

impl TrimVariable {
    /// Every variable, in a stable order.
    pub const ALL: [TrimVariable; 5] = [
        TrimVariable::PhiA0,
        TrimVariable::AlphaA0,
        TrimVariable::ThetaA0,
        TrimVariable::FrequencyHz,
        TrimVariable::StrokeScale,
    ];

    /// The variable's name (`phi_a0`, `alpha_a0`, `theta_a0`, `frequency_hz`,
    /// `stroke_scale`).
    pub fn name(self) -> &'static str {
        match self {
            TrimVariable::PhiA0 => "phi_a0",
            TrimVariable::AlphaA0 => "alpha_a0",
            TrimVariable::ThetaA0 => "theta_a0",
            TrimVariable::FrequencyHz => "frequency_hz",
            TrimVariable::StrokeScale => "stroke_scale",
        }
    }

    /// The variable called `name`, or a configuration error naming `field`.
    pub fn from_name(name: &str, field: &str) -> CoreResult<TrimVariable> {
        Self::ALL
            .into_iter()
            .find(|v| v.name() == name)
            .ok_or_else(|| {
                let known: Vec<_> = Self::ALL.iter().map(|v| v.name()).collect();
                CoreError::config(
                    field,
                    format!("unknown trim variable {name:?}; expected one of {known:?}"),
                )
            })
    }

    /// Typical size of a change, for scaling the finite differences and the solve.
    fn scale(self) -> f64 {
        match self {
            TrimVariable::FrequencyHz => 10.0,
            _ => 1.0,
        }
    }

    /// The value of this variable in `cfg` (stroke scale: 1).
    fn value(self, cfg: &ModelConfig) -> CoreResult<f64> {
        let law = &cfg.kinematics.law;
        let unsupported = || {
            CoreError::config(
                "trim.variables",
                format!("{} is not a parameter of this kinematic set", self.name()),
            )
        };
        Ok(match (self, law) {
            (TrimVariable::FrequencyHz, _) => cfg.kinematics.frequency_hz,
            (TrimVariable::StrokeScale, _) => 1.0,
            (TrimVariable::PhiA0, WingLawConfig::Fourier(c)) => c.phi.a0,
            (TrimVariable::AlphaA0, WingLawConfig::Fourier(c)) => c.alpha.a0,
            (TrimVariable::ThetaA0, WingLawConfig::Fourier(c)) => c.theta.a0,
            (TrimVariable::PhiA0, WingLawConfig::Sinusoidal(c)) => {
                2.0 * c.stroke_mean_deg.to_radians()
            }
            (TrimVariable::AlphaA0, WingLawConfig::Sinusoidal(c)) => {
                2.0 * c.feathering_mean_deg.to_radians()
            }
            (TrimVariable::ThetaA0, WingLawConfig::Sinusoidal(_)) => return Err(unsupported()),
        })
    }

    /// Sets this variable to `value` in `cfg` (every wing law the config holds).
    fn apply(self, cfg: &mut ModelConfig, value: f64) {
        if self == TrimVariable::FrequencyHz {
            cfg.kinematics.frequency_hz = value;
            return;
        }
        let k = &mut cfg.kinematics;
        let laws = std::iter::once(&mut k.law)
            .chain(k.right.as_mut())
            .chain(k.left.as_mut());
        for law in laws {
            match (self, law) {
                (TrimVariable::PhiA0, WingLawConfig::Fourier(c)) => c.phi.a0 = value,
                (TrimVariable::AlphaA0, WingLawConfig::Fourier(c)) => c.alpha.a0 = value,
                (TrimVariable::ThetaA0, WingLawConfig::Fourier(c)) => c.theta.a0 = value,
                (TrimVariable::StrokeScale, WingLawConfig::Fourier(c)) => {
                    let p = &mut c.phi;
                    for x in [
                        &mut p.a1, &mut p.b1, &mut p.a2, &mut p.b2, &mut p.a3, &mut p.b3,
                    ] {
                        *x *= value;
                    }
                }
                (TrimVariable::PhiA0, WingLawConfig::Sinusoidal(c)) => {
                    c.stroke_mean_deg = (0.5 * value).to_degrees()
                }
                (TrimVariable::AlphaA0, WingLawConfig::Sinusoidal(c)) => {
                    c.feathering_mean_deg = (0.5 * value).to_degrees()
                }
                (TrimVariable::StrokeScale, WingLawConfig::Sinusoidal(c)) => {
                    c.stroke_amplitude_deg *= value
                }
                _ => {}
            }
        }
    }
}

/// Options of the trim solver.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrimOptions {
    /// The kinematic parameters adjusted. Default `[phi_a0, alpha_a0, frequency_hz]`: in our
    /// model the measured kinematics lift 0.95 W at most whatever a0 of α is (see
    /// docs/analyses.md), so a third, lift-setting variable is needed for the orbit to
    /// exist; the study's two-variable trim is `[phi_a0, alpha_a0]` with `free_pitch`.
    pub variables: Vec<TrimVariable>,
    /// Also solve for the initial pitch angle Θ₀ (otherwise Θ₀ = `pitch_rad`, the hover
    /// reference attitude). Default false.
    pub free_pitch: bool,
    /// Initial (or fixed) pitch angle Θ₀ at the start of the downstroke, rad. Default 0:
    /// body x axis horizontal, the long axis at the body angle χ.
    pub pitch_rad: f64,
    /// RK4 steps per wingbeat of the shooting integration (overrides the config). Default
    /// 160 (a wingbeat error ≈ 4e-6 of the state scale, BENCHMARKS.md).
    pub steps_per_wingbeat: u32,
    /// Convergence tolerance on the largest nondimensional residual. Default 1e-10.
    pub tolerance: f64,
    /// Newton iterations at most. Default 40.
    pub max_iterations: u32,
    /// Commanded mean forward (earth x, horizontal) speed in still air, m/s. Default 0:
    /// the hover trim. The orbit's mean body velocities are that of (V, 0, 0) in body
    /// axes (see the module documentation).
    pub speed_mps: f64,
    /// Commanded mean climb rate (earth vertical, positive up) in still air, m/s. Default
    /// 0: level flight. Combines with [`TrimOptions::speed_mps`] (the command is the earth
    /// velocity (V, 0, −W) in north-east-down axes).
    pub climb_mps: f64,
}

impl Default for TrimOptions {
    fn default() -> Self {
        TrimOptions {
            variables: vec![
                TrimVariable::PhiA0,
                TrimVariable::AlphaA0,
                TrimVariable::FrequencyHz,
            ],
            free_pitch: false,
            pitch_rad: 0.0,
            steps_per_wingbeat: 160,
            tolerance: 1e-10,
            max_iterations: 40,
            speed_mps: 0.0,
            climb_mps: 0.0,
        }
    }
}

impl TrimOptions {
    /// Checks the options, naming the bad field.
    pub fn validate(&self) -> CoreResult<()> {
        if self.variables.is_empty() {
            return Err(CoreError::config("trim.variables", "must not be empty"));
        }
        for (i, v) in self.variables.iter().enumerate() {
            if self.variables[..i].contains(v) {
                return Err(CoreError::config(
                    "trim.variables",
                    format!("{} listed twice", v.name()),
                ));
            }
        }
        if self.steps_per_wingbeat < 4 || !self.steps_per_wingbeat.is_multiple_of(2) {
            return Err(CoreError::config(
                "trim.steps_per_wingbeat",
                format!("must be even and >= 4, got {}", self.steps_per_wingbeat),
            ));
        }
        crate::error::require_finite("trim.pitch_rad", self.pitch_rad)?;
        crate::error::require_positive("trim.tolerance", self.tolerance)?;
        if self.max_iterations == 0 {
            return Err(CoreError::config("trim.max_iterations", "must be >= 1"));
        }
        crate::error::require_finite("trim.speed_mps", self.speed_mps)?;
        if self.speed_mps.abs() > MAX_SPEED_MPS {
            return Err(CoreError::config(
                "trim.speed_mps",
                format!(
                    "must be within ±{MAX_SPEED_MPS} m/s (a hawkmoth's range is 0–5), got {}",
                    self.speed_mps
                ),
            ));
        }
        crate::error::require_finite("trim.climb_mps", self.climb_mps)?;
        if self.climb_mps.abs() > MAX_CLIMB_MPS {
            return Err(CoreError::config(
                "trim.climb_mps",
                format!(
                    "must be within ±{MAX_CLIMB_MPS} m/s (positive up), got {}",
                    self.climb_mps
                ),
            ));
        }
        Ok(())
    }

    /// Whether the command is a motion (a forward speed or a climb rate), not hover.
    fn moving(&self) -> bool {
        self.speed_mps != 0.0 || self.climb_mps != 0.0
    }
}

/// Largest |[`TrimOptions::speed_mps`]| accepted, m/s (twice the animal's top speed).
pub const MAX_SPEED_MPS: f64 = 10.0;

/// Largest |[`TrimOptions::climb_mps`]| accepted, m/s (a hawkmoth climbs and sinks at a
/// fraction of this; beyond it the trim has no physical meaning for the model).
pub const MAX_CLIMB_MPS: f64 = 5.0;

/// Names of the quantities in [`TrimResult::peak_to_peak`].
pub const PEAK_TO_PEAK_NAMES: [&str; 10] =
    ["u", "v", "w", "p", "q", "r", "X", "Y", "Z", "pitch_deg"];

/// The hover reference found by [`solve`].
#[derive(Debug, Clone, PartialEq)]
pub struct TrimResult {
    /// The model configuration with the trimmed kinematics (wind removed, the caller's
    /// integration settings kept).
    pub config: ModelConfig,
    /// `(variable, value)` of each trim variable at the solution.
    pub values: Vec<(TrimVariable, f64)>,
    /// `(variable, value)` of each trim variable before trimming.
    pub initial_values: Vec<(TrimVariable, f64)>,
    /// State at t = 0 (start of a downstroke) on the periodic orbit, SI.
    pub initial_state: State,
    /// Whether the residual met the tolerance.
    pub converged: bool,
    /// Largest nondimensional residual at the solution.
    pub residual: f64,
    /// Newton iterations taken.
    pub iterations: u32,
    /// Wingbeat means of (u, v, w, p, q, r), nondimensional (U, U/c̄).
    pub mean_velocity: [f64; 6],
    /// Peak-to-peak over the cycle of [`PEAK_TO_PEAK_NAMES`]: velocities in U and U/c̄,
    /// positions in R, pitch in degrees.
    pub peak_to_peak: [f64; 10],
    /// Whether every mean velocity is within 1 % of its state's peak-to-peak amplitude
    /// (MODEL.md §7), states with a peak-to-peak below 1e-9 counting as zero.
    pub meets_one_percent_rule: bool,
    /// Cycle-averaged vertical aerodynamic force over the weight at the untrimmed
    /// kinematics, the body held at rest at the reference attitude Θ₀.
    pub lift_to_weight: f64,
    /// Same at the trimmed kinematics, body held at rest.
    pub lift_to_weight_trimmed: f64,
    /// Cycle-averaged vertical aerodynamic force over the weight along the trimmed orbit
    /// (1 on a periodic orbit, as the momentum returns: a check of the solution).
    pub orbit_lift_to_weight: f64,
    /// Times (s) of the orbit samples, one wingbeat at `steps_per_wingbeat` + 1 nodes.
    pub orbit_times: Vec<f64>,
    /// States on the orbit at `orbit_times`.
    pub orbit_states: Vec<State>,
    /// Steps per wingbeat used.
    pub steps_per_wingbeat: u32,
    /// The commanded forward speed, m/s ([`TrimOptions::speed_mps`]).
    pub speed_mps: f64,
    /// The commanded climb rate, m/s, positive up ([`TrimOptions::climb_mps`]).
    pub climb_mps: f64,
    /// Wingbeat means of the earth-axis velocity (north, east, down) along the orbit, m/s:
    /// (V, 0, −W) up to the pitch oscillation's second-order terms (a check).
    pub mean_earth_velocity_mps: [f64; 3],
    /// Orbit measures of forward flight ([`orbit_measures`]).
    pub measures: OrbitMeasures,
}

/// Aerodynamic measures of a periodic orbit (Willmott & Ellington 1997's quantities).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct OrbitMeasures {
    /// Mean lift coefficient C̄_L = ⟨L⟩ / (½ ρ · 2S · ⟨U²(r₂)⟩): ⟨L⟩ the wingbeat-mean
    /// vertical aerodynamic force, U(r₂) the speed relative to the air of the span-axis
    /// point at the radius of gyration r₂ of the planform, spanwise part removed
    /// (forward speed and body motion included), averaged over the wingbeat and both
    /// wings.
    pub mean_lift_coefficient: f64,
    /// Wingbeat-mean aerodynamic power, W: the rate at which both wings do work on the
    /// air, −Σ_k [F_k · (v − Ω_k × h_k) + M_k · (ω + Ω_k)] with F_k, M_k wing k's force and
    /// moment about the body centre of mass, v, ω the body's velocity and angular
    /// velocity, Ω_k the wing's angular velocity relative to the body and h_k its hinge
    /// (body axes).
    pub aerodynamic_power_w: f64,
    /// Wingbeat-mean flapping power at the hinges, W: the rate at which the wings' motion
    /// relative to the body works against the air loads, −Σ_k M_k^h · Ω_k with
    /// M_k^h = M_k − h_k × F_k wing k's aerodynamic moment about its hinge. It is
    /// [`OrbitMeasures::aerodynamic_power_w`] plus the air loads' work on the body's own
    /// motion, Σ_k (F_k · v + M_k · ω); on a climbing orbit that work is about m g W (the
    /// potential energy gained), so this is the measure that rises by at least m g W.
    pub flapping_power_w: f64,
    /// Mean body angle over the wingbeat, degrees above the horizontal: the morphology's
    /// body angle χ plus the mean pitch angle Θ.
    pub body_angle_deg: f64,
    /// Mean √⟨U²(r₂)⟩, m/s (the reference speed of the lift coefficient).
    pub rms_r2_speed_mps: f64,
}

impl TrimResult {
    /// The value of `var` at the solution, if it was a trim variable.
    pub fn value(&self, var: TrimVariable) -> Option<f64> {
        self.values.iter().find(|(v, _)| *v == var).map(|(_, x)| *x)
    }
}

/// The problem: base configuration, options and the scales of the residual.
struct Shooting {
    base: ModelConfig,
    options: TrimOptions,
    velocity_scale: f64,
    rate_scale: f64,
}

/// One shot over a wingbeat: residuals and the samples along it.
struct Shot {
    residual: Vec<f64>,
    mean_velocity: [f64; 6],
    times: Vec<f64>,
    states: Vec<State>,
}

fn pitch_of(y: &State) -> f64 {
    euler_321_from_quat(&y.attitude).1
}

impl Shooting {
    fn n_vars(&self) -> usize {
        self.options.variables.len()
    }

    /// Column scales of the unknowns.
    fn scales(&self) -> Vec<f64> {
        let mut s: Vec<f64> = self.options.variables.iter().map(|v| v.scale()).collect();
        s.extend([1.0, 1.0, 1.0]);
        if self.options.free_pitch {
            s.push(1.0);
        }
        s
    }

    fn config_for(&self, x: &[f64]) -> ModelConfig {
        let mut cfg = self.base.clone();
        for (var, value) in self.options.variables.iter().zip(x) {
            var.apply(&mut cfg, *value);
        }
        cfg.integration.steps_per_wingbeat = self.options.steps_per_wingbeat;
        // keep the velocity unit U of the untrimmed model (the time unit T follows the
        // trimmed frequency: times stay in actual wingbeats)
        cfg.units.frequency_hz = Some(
            self.base
                .units
                .frequency_hz
                .unwrap_or(self.base.kinematics.frequency_hz),
        );
        cfg
    }

    fn initial_state(&self, x: &[f64]) -> State {
        let n = self.n_vars();
        let pitch = if self.options.free_pitch {
            x[n + 3]
        } else {
            self.options.pitch_rad
        };
        let mut y = State::zeros();
        y.attitude = quat_from_euler_321(0.0, pitch, 0.0);
        y.velocity.x = x[n] * self.velocity_scale;
        y.velocity.z = x[n + 1] * self.velocity_scale;
        y.angular_velocity.y = x[n + 2] * self.rate_scale;
        y
    }

    fn shoot(&self, x: &[f64]) -> CoreResult<Shot> {
        let cfg = self.config_for(x);
        cfg.validate()?;
        let mut sim = Simulator::new(&cfg)?;
        let y0 = self.initial_state(x);
        sim.set_state(&y0)?;
        let n = self.options.steps_per_wingbeat as usize;
        let mut sums = [0.0; 6];
        // ⟨R₁₁⟩, ⟨R₁₃⟩, ⟨R₃₁⟩, ⟨R₃₃⟩: the body-axis images of the earth x and z axes
        // (forward or climbing trims only)
        let mut ex_body = [0.0; 4];
        let mut times = Vec::with_capacity(n + 1);
        let mut states = Vec::with_capacity(n + 1);
        for k in 0..=n {
            let y = *sim.state();
            if k < n {
                let rates = y.velocity.iter().chain(y.angular_velocity.iter());
                for (s, v) in sums.iter_mut().zip(rates) {
                    *s += v;
                }
                if self.options.moving() {
                    let rot = y.rotation();
                    ex_body[0] += rot[(0, 0)];
                    ex_body[1] += rot[(0, 2)];
                    ex_body[2] += rot[(2, 0)];
                    ex_body[3] += rot[(2, 2)];
                }
            }
            times.push(sim.time());
            states.push(y);
            if k < n {
                sim.step()?;
            }
        }
        let y1 = states[n];
        if !matches!(
            sim.step_times(),
            crate::integrate::StepTimes::Uniform { .. }
        ) {
            // unequal steps: the samples weighted by the grid's spectral quadrature (the
            // plain sum above is it, and exact to rounding for the periodic orbit, only on
            // equal steps), in mean steps so that the division by n below is the mean
            let weights = crate::integrate::periodic_weights(&times);
            sums = [0.0; 6];
            ex_body = [0.0; 4];
            for (y, w) in states[..n].iter().zip(&weights) {
                let rates = y.velocity.iter().chain(y.angular_velocity.iter());
                for (s, v) in sums.iter_mut().zip(rates) {
                    *s += w * v;
                }
                if self.options.moving() {
                    let rot = y.rotation();
                    ex_body[0] += w * rot[(0, 0)];
                    ex_body[1] += w * rot[(0, 2)];
                    ex_body[2] += w * rot[(2, 0)];
                    ex_body[3] += w * rot[(2, 2)];
                }
            }
        }
        let (vs, rs) = (self.velocity_scale, self.rate_scale);
        let mut mean_velocity = [0.0; 6];
        for i in 0..6 {
            let scale = if i < 3 { vs } else { rs };
            mean_velocity[i] = sums[i] / n as f64 / scale;
        }
        let (mut mean_u, mut mean_w) = (mean_velocity[0], mean_velocity[2]);
        if self.options.moving() {
            // the hover residual is left untouched (bit for bit) at V = W = 0; the earth
            // command is (V, 0, −W) north-east-down
            let v = self.options.speed_mps / vs;
            let d = -self.options.climb_mps / vs;
            mean_u -= (v * ex_body[0] + d * ex_body[2]) / n as f64;
            mean_w -= (v * ex_body[1] + d * ex_body[3]) / n as f64;
        }
        let residual = vec![
            (y1.velocity.x - y0.velocity.x) / vs,
            (y1.velocity.z - y0.velocity.z) / vs,
            (y1.angular_velocity.y - y0.angular_velocity.y) / rs,
            pitch_of(&y1) - pitch_of(&y0),
            mean_u,
            mean_w,
        ];
        Ok(Shot {
            residual,
            mean_velocity,
            times,
            states,
        })
    }
}

fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0_f64, |m, x| m.max(x.abs()))
}

fn norm2(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// Cycle-averaged vertical aerodynamic force over the weight, body held at rest at pitch
/// `pitch_rad`, kinematics of `cfg`, `n` samples over the wingbeat.
pub fn lift_to_weight(cfg: &ModelConfig, pitch_rad: f64, n: u32) -> CoreResult<f64> {
    let mut cfg = cfg.clone();
    cfg.wind = WindConfig::default();
    let mut sim = Simulator::new(&cfg)?;
    let mut y = State::zeros();
    y.attitude = quat_from_euler_321(0.0, pitch_rad, 0.0);
    let rot = y.rotation();
    let period = 1.0 / cfg.kinematics.frequency_hz;
    let mut up = 0.0;
    for k in 0..n {
        sim.set_time(period * k as f64 / n as f64)?;
        sim.set_state(&y)?;
        let f: Vector3<f64> = rot * sim.diagnostics().aero.force;
        up -= f.z; // NED: up is −z
    }
    Ok(up / n as f64 / sim.model().weight())
}

/// Mean vertical aerodynamic force over the weight at the nodes `(times, states)` of one
/// wingbeat (the last node, a repeat of the first, is left out).
fn orbit_lift_to_weight(cfg: &ModelConfig, times: &[f64], states: &[State]) -> CoreResult<f64> {
    let mut sim = Simulator::new(cfg)?;
    let n = times.len().saturating_sub(1).max(1);
    let mut up = 0.0;
    for (t, y) in times.iter().zip(states).take(n) {
        sim.set_time(*t)?;
        sim.set_state(y)?;
        let rot = y.rotation();
        up -= (rot * sim.diagnostics().aero.force).z;
    }
    Ok(up / n as f64 / sim.model().weight())
}

/// Solves the hover trim of `config` (its wind is ignored) with `options`.
///
/// Returns the best point found with `converged = false` when the tolerance is not met
/// (e.g. when the selected variables cannot balance the weight); errors only for invalid
/// inputs or a diverging shot at the initial guess.
pub fn solve(config: &ModelConfig, options: &TrimOptions) -> CoreResult<TrimResult> {
    options.validate()?;
    config.validate()?;
    let mut base = config.clone();
    base.wind = WindConfig::default();
    let units = *Simulator::new(&base)?.model().units();
    let problem = Shooting {
        velocity_scale: units.velocity_mps,
        rate_scale: units.angular_velocity_radps,
        options: options.clone(),
        base,
    };
    let initial_values: Vec<(TrimVariable, f64)> = options
        .variables
        .iter()
        .map(|v| Ok((*v, v.value(&problem.base)?)))
        .collect::<CoreResult<_>>()?;
    let mut x: Vec<f64> = initial_values.iter().map(|(_, v)| *v).collect();
    if !options.moving() {
        x.extend([0.0, 0.0, 0.0]);
    } else {
        // start from the command (V, 0, −W) in body axes at the reference attitude
        let v = options.speed_mps / problem.velocity_scale;
        let d = -options.climb_mps / problem.velocity_scale;
        let (s, c) = options.pitch_rad.sin_cos();
        x.extend([v * c - d * s, v * s + d * c, 0.0]);
    }
    if options.free_pitch {
        x.push(options.pitch_rad);
    }
    let scales = problem.scales();
    let mut shot = problem.shoot(&x)?;
    let mut iterations = 0;
    while max_abs(&shot.residual) > options.tolerance && iterations < options.max_iterations {
        iterations += 1;
        let m = shot.residual.len();
        let n = x.len();
        let mut jac = DMatrix::<f64>::zeros(m, n);
        for j in 0..n {
            let h = 1e-6 * scales[j];
            let mut xp = x.clone();
            let mut xm = x.clone();
            xp[j] += h;
            xm[j] -= h;
            let (rp, rm) = (problem.shoot(&xp)?.residual, problem.shoot(&xm)?.residual);
            for i in 0..m {
                // column scaled to the unknown's typical size
                jac[(i, j)] = (rp[i] - rm[i]) / (2.0 * h) * scales[j];
            }
        }
        let r = DVector::from_vec(shot.residual.clone());
        let svd = jac.svd(true, true);
        let step = match svd.solve(&(-r), 1e-12) {
            Ok(s) => s,
            Err(_) => break,
        };
        // backtracking on the residual norm
        let r0 = norm2(&shot.residual);
        let mut lambda = 1.0;
        let mut accepted = None;
        while lambda > 1e-4 {
            let trial: Vec<f64> = x
                .iter()
                .zip(step.iter())
                .zip(&scales)
                .map(|((xi, si), sc)| xi + lambda * si * sc)
                .collect();
            if let Ok(s) = problem.shoot(&trial) {
                if norm2(&s.residual) < r0 * (1.0 - 1e-4 * lambda) {
                    accepted = Some((trial, s));
                    break;
                }
            }
            lambda *= 0.5;
        }
        match accepted {
            Some((xt, st)) => {
                x = xt;
                shot = st;
            }
            None => break,
        }
    }
    let residual = max_abs(&shot.residual);
    let converged = residual <= options.tolerance;
    let nv = problem.n_vars();
    let values: Vec<(TrimVariable, f64)> = options
        .variables
        .iter()
        .copied()
        .zip(x[..nv].iter().copied())
        .collect();
    // peak-to-peak over the orbit
    let (vs, rs, len) = (problem.velocity_scale, problem.rate_scale, units.length_m);
    let mut lo = [f64::INFINITY; 10];
    let mut hi = [f64::NEG_INFINITY; 10];
    for y in &shot.states {
        let mut q = [0.0; 10];
        for i in 0..3 {
            q[i] = y.velocity[i] / vs;
            q[3 + i] = y.angular_velocity[i] / rs;
            q[6 + i] = y.position[i] / len;
        }
        q[9] = pitch_of(y).to_degrees();
        for i in 0..10 {
            lo[i] = lo[i].min(q[i]);
            hi[i] = hi[i].max(q[i]);
        }
    }
    let mut peak_to_peak = [0.0; 10];
    for i in 0..10 {
        peak_to_peak[i] = hi[i] - lo[i];
    }
    let meets_one_percent_rule = (0..6).all(|i| {
        let p2p = peak_to_peak[i];
        shot.mean_velocity[i].abs() <= 0.01 * p2p
            || (p2p < 1e-9 && shot.mean_velocity[i].abs() < 1e-9)
    });
    let trimmed = problem.config_for(&x);
    let pitch0 = pitch_of(&shot.states[0]);
    let l_w = lift_to_weight(&problem.base, pitch0, options.steps_per_wingbeat)?;
    let l_w_trim = lift_to_weight(&trimmed, pitch0, options.steps_per_wingbeat)?;
    let orbit_l_w = orbit_lift_to_weight(&trimmed, &shot.times, &shot.states)?;
    let measures = orbit_measures(&trimmed, &shot.times, &shot.states)?;
    let mut mean_earth = [0.0; 3];
    let nodes = shot.states.len().saturating_sub(1).max(1);
    for y in shot.states.iter().take(nodes) {
        let ve = y.rotation() * y.velocity;
        for i in 0..3 {
            mean_earth[i] += ve[i] / nodes as f64;
        }
    }
    let mut result_config = trimmed;
    result_config.integration = config.integration.clone();
    Ok(TrimResult {
        config: result_config,
        values,
        initial_values,
        initial_state: shot.states[0],
        converged,
        residual,
        iterations,
        mean_velocity: shot.mean_velocity,
        peak_to_peak,
        meets_one_percent_rule,
        lift_to_weight: l_w,
        lift_to_weight_trimmed: l_w_trim,
        orbit_lift_to_weight: orbit_l_w,
        orbit_times: shot.times,
        orbit_states: shot.states,
        steps_per_wingbeat: options.steps_per_wingbeat,
        speed_mps: options.speed_mps,
        climb_mps: options.climb_mps,
        mean_earth_velocity_mps: mean_earth,
        measures,
    })
}

/// [`OrbitMeasures`] of the orbit nodes `(times, states)` of one wingbeat of `cfg` (the
/// last node, a repeat of the first, left out), in still air.
pub fn orbit_measures(
    cfg: &ModelConfig,
    times: &[f64],
    states: &[State],
) -> CoreResult<OrbitMeasures> {
    let mut cfg = cfg.clone();
    cfg.wind = WindConfig::default();
    let mut sim = Simulator::new(&cfg)?;
    let n = times.len().saturating_sub(1).max(1);
    let morph = sim.model().morphology().clone();
    // radius of gyration of the beta planform: r̂₂² = p(p + 1)/((p + q)(p + q + 1))
    let (bp, bq) = (morph.wing.beta_p, morph.wing.beta_q);
    let r2 = (bp * (bp + 1.0) / ((bp + bq) * (bp + bq + 1.0))).sqrt() * morph.wing.span_m;
    let hinges = [morph.hinge_right_m, morph.hinge_left_m];
    let sides = [1.0, -1.0];
    let (mut up, mut power, mut u2, mut pitch) = (0.0, 0.0, 0.0, 0.0);
    let mut flapping = 0.0;
    for (t, y) in times.iter().zip(states).take(n) {
        sim.set_time(*t)?;
        sim.set_state(y)?;
        let d = sim.diagnostics();
        let rot = y.rotation();
        up -= (rot * d.aero.force).z;
        pitch += pitch_of(y);
        let (v, w) = (y.velocity, y.angular_velocity);
        for k in 0..2 {
            let frame = sim.model().wing_frame(k, &d.wing_angles[k]);
            let loads = &d.aero.wings[k];
            let h = hinges[k];
            let on_wing = loads.force.dot(&(v - frame.omega_rel.cross(&h)))
                + loads.moment.dot(&(w + frame.omega_rel));
            power -= on_wing;
            flapping +=
                loads.force.dot(&frame.omega_rel.cross(&h)) - loads.moment.dot(&frame.omega_rel);
            // the span-axis point at r₂ and its velocity relative to the (still) air
            let b = &frame.body_from_wing;
            let span = Vector3::new(b[(0, 1)], b[(1, 1)], b[(2, 1)]) * sides[k];
            let rho = span * r2;
            let vp = v + w.cross(&(h + rho)) + frame.omega_rel.cross(&rho);
            let along = vp.dot(&span);
            u2 += vp.norm_squared() - along * along;
        }
    }
    let nf = n as f64;
    let mean_u2 = u2 / (2.0 * nf);
    let q = 0.5 * cfg.aero.air_density_kgm3 * 2.0 * morph.wing.area_m2 * mean_u2;
    Ok(OrbitMeasures {
        mean_lift_coefficient: if q > 0.0 { up / nf / q } else { f64::NAN },
        aerodynamic_power_w: power / nf,
        flapping_power_w: flapping / nf,
        body_angle_deg: (morph.body_angle_rad + pitch / nf).to_degrees(),
        rms_r2_speed_mps: mean_u2.sqrt(),
    })
}

/// Trims kept by a [`TrimMemo`] at most (each ≈ 20 kB); the memo is emptied when full.
pub const MEMO_CAPACITY: usize = 256;

/// A memo of trim results per (configuration without its wind, options): an explicit
/// object, owned by whoever wants trims shared (the Python binding keeps one for its
/// process; [`crate::batch::BatchEnv`] builds one per batch), never hidden in the solver.
/// Thread-safe; the lock is not held while a trim is solved, so two threads asking for
/// the same new trim may both solve it (the results are equal: [`solve`] is
/// deterministic).
#[derive(Debug, Default)]
pub struct TrimMemo {
    results: Mutex<HashMap<String, TrimResult>>,
}

impl TrimMemo {
    /// An empty memo.
    pub fn new() -> Self {
        Self::default()
    }

    /// Number of trims held.
    pub fn len(&self) -> usize {
        self.results.lock().map(|m| m.len()).unwrap_or(0)
    }

    /// Whether no trim is held.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    fn key(config: &ModelConfig, options: &TrimOptions) -> String {
        let mut key_cfg = config.clone();
        key_cfg.wind = WindConfig::default();
        format!(
            "{}|{}",
            serde_json::to_string(&key_cfg).unwrap_or_default(),
            serde_json::to_string(options).unwrap_or_default()
        )
    }

    /// [`solve`], memoised: a repeated (configuration without its wind, options) returns
    /// the stored result, its `config` carrying this call's wind and integration settings.
    pub fn solve(&self, config: &ModelConfig, options: &TrimOptions) -> CoreResult<TrimResult> {
        let key = Self::key(config, options);
        let hit = self
            .results
            .lock()
            .ok()
            .and_then(|map| map.get(&key).cloned());
        let mut out = match hit {
            Some(r) => r,
            None => {
                let r = solve(config, options)?;
                if let Ok(mut map) = self.results.lock() {
                    // bounded: a sweep over many configurations must not grow forever
                    if map.len() >= MEMO_CAPACITY {
                        map.clear();
                    }
                    map.insert(key, r.clone());
                }
                r
            }
        };
        out.config.wind = config.wind.clone();
        out.config.integration = config.integration.clone();
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fast_options() -> TrimOptions {
        TrimOptions {
            steps_per_wingbeat: 80,
            ..TrimOptions::default()
        }
    }

    #[test]
    fn measured_trim_is_a_periodic_orbit_with_zero_mean_velocities() {
        let cfg = ModelConfig::default();
        let r = solve(&cfg, &fast_options()).unwrap();
        assert!(r.converged, "residual {}", r.residual);
        assert!(
            r.meets_one_percent_rule,
            "{:?} vs {:?}",
            r.mean_velocity, r.peak_to_peak
        );
        // an independent re-run from the returned state: periodic after one, and after
        // three wingbeats the drift stays small (the orbit is unstable, so not forever)
        let mut c = r.config.clone();
        c.integration.steps_per_wingbeat = 80;
        let mut sim = Simulator::new(&c).unwrap();
        sim.set_state(&r.initial_state).unwrap();
        sim.run_steps(80).unwrap();
        let (y0, y1) = (r.initial_state, *sim.state());
        let u = sim.model().units().velocity_mps;
        for i in [0, 2] {
            let (a, b) = (y1.velocity[i], y0.velocity[i]);
            assert!(((a - b) / u).abs() < 1e-8, "velocity {i}: {a} vs {b}");
        }
        // lateral states stay zero by symmetry
        for c in [y1.velocity.y, y1.angular_velocity.x, y1.angular_velocity.z] {
            assert!(c.abs() < 1e-12);
        }
        // the lift balances the weight only after trimming
        assert!(
            (r.lift_to_weight - 0.947).abs() < 0.02,
            "{}",
            r.lift_to_weight
        );
        assert!(
            r.lift_to_weight_trimmed > 1.0,
            "{}",
            r.lift_to_weight_trimmed
        );
        // on a periodic orbit the momentum returns: the mean aerodynamic force carries W
        assert!(
            (r.orbit_lift_to_weight - 1.0).abs() < 1e-3,
            "{}",
            r.orbit_lift_to_weight
        );
    }

    #[test]
    fn a_forward_trim_flies_level_at_the_commanded_speed() {
        let cfg = ModelConfig::default();
        let hover = solve(&cfg, &fast_options()).unwrap();
        let zero = solve(
            &cfg,
            &TrimOptions {
                speed_mps: 0.0,
                ..fast_options()
            },
        )
        .unwrap();
        assert_eq!(hover, zero, "V = 0 is the hover trim, bit for bit");
        let v = 1.0;
        let r = solve(
            &cfg,
            &TrimOptions {
                speed_mps: v,
                ..fast_options()
            },
        )
        .unwrap();
        assert!(r.converged, "residual {}", r.residual);
        // the earth-axis mean velocity is the command up to the second-order coupling of
        // the pitch oscillation (a few degrees) with the velocity oscillation: 1 %
        let e = r.mean_earth_velocity_mps;
        assert!((e[0] - v).abs() < 0.01 * v, "{e:?}");
        assert!(e[2].abs() < 0.01 * v, "{e:?}");
        assert!(e[1].abs() < 1e-12, "lateral symmetry: {e:?}");
        assert!((r.orbit_lift_to_weight - 1.0).abs() < 1e-3);
        // the trimmed kinematics moved: forward flight needs a forward force
        assert_ne!(r.values, hover.values);
        let (m0, m1) = (hover.measures, r.measures);
        assert!(m0.aerodynamic_power_w > 0.0 && m1.aerodynamic_power_w > 0.0);
        // hover: the body does no net work, so the rate of work on the air equals the
        // muscles' mean power; C̄_L of a hovering hawkmoth is O(1) (0.5-2)
        assert!(
            (0.5..2.0).contains(&m0.mean_lift_coefficient),
            "{}",
            m0.mean_lift_coefficient
        );
        // the forward speed adds to the wing's relative speed
        assert!(m1.rms_r2_speed_mps > m0.rms_r2_speed_mps);
    }

    #[test]
    fn a_climbing_trim_rises_at_the_commanded_rate_and_pays_for_it() {
        let cfg = ModelConfig::default();
        let level = solve(&cfg, &fast_options()).unwrap();
        let zero = solve(
            &cfg,
            &TrimOptions {
                climb_mps: 0.0,
                ..fast_options()
            },
        )
        .unwrap();
        assert_eq!(level, zero, "W = 0 is the hover trim, bit for bit");
        let w = 0.5;
        let r = solve(
            &cfg,
            &TrimOptions {
                climb_mps: w,
                ..fast_options()
            },
        )
        .unwrap();
        assert!(r.converged, "residual {}", r.residual);
        // earth z is down: the mean earth velocity is (0, 0, −W) up to the second-order
        // coupling of the pitch oscillation with the velocity oscillation (1 %)
        let e = r.mean_earth_velocity_mps;
        assert!((e[2] + w).abs() < 0.01 * w, "{e:?}");
        assert!(e[0].abs() < 0.01 * w, "{e:?}");
        assert!(e[1].abs() < 1e-12, "lateral symmetry: {e:?}");
        // the mean vertical air force still carries the weight (momentum returns)
        assert!((r.orbit_lift_to_weight - 1.0).abs() < 1e-3);
        // climbing at W gains potential energy at m g W: the hinges' flapping power rises by
        // at least that here (the rest, the change of the power lost to the air, is
        // positive in this model: the faster wingbeat's profile power)
        let weight = Simulator::new(&cfg).unwrap().model().weight();
        let (m0, m1) = (level.measures, r.measures);
        let rise = m1.flapping_power_w - m0.flapping_power_w;
        assert!(rise > weight * w, "rise {rise} W, m g W {}", weight * w);
        // the difference of the two powers is the air loads' work on the body's motion:
        // at hover ≈ 3 % of the power (exchanged with the wings' inertial reactions over
        // the oscillating cycle; it moves with the trimmed frequency, hence 10 %),
        // climbing it grows by about m g W
        let body_work = |m: &OrbitMeasures| m.flapping_power_w - m.aerodynamic_power_w;
        let gained = body_work(&m1) - body_work(&m0);
        assert!(
            (gained - weight * w).abs() < 0.1 * weight * w,
            "{gained} vs m g W {}; {m0:?} {m1:?}",
            weight * w
        );
    }

    #[test]
    fn the_climb_rate_is_validated() {
        for bad in [f64::NAN, f64::INFINITY, 5.5, -5.5] {
            let o = TrimOptions {
                climb_mps: bad,
                ..fast_options()
            };
            let e = solve(&ModelConfig::default(), &o).unwrap_err();
            assert!(matches!(e, CoreError::Config { ref field, .. } if field == "trim.climb_mps"));
        }
    }

    #[test]
    fn the_speed_is_validated() {
        for bad in [f64::NAN, 11.0, -11.0] {
            let o = TrimOptions {
                speed_mps: bad,
                ..fast_options()
            };
            let e = solve(&ModelConfig::default(), &o).unwrap_err();
            assert!(matches!(e, CoreError::Config { ref field, .. } if field == "trim.speed_mps"));
        }
    }

    #[test]
    fn the_memo_returns_the_solved_trim_with_the_callers_wind() {
        let memo = TrimMemo::new();
        let cfg = ModelConfig::default();
        let a = memo.solve(&cfg, &fast_options()).unwrap();
        assert_eq!(memo.len(), 1);
        let mut windy = cfg.clone();
        windy.wind.steady_mps = [0.5, 0.0, 0.0];
        let b = memo.solve(&windy, &fast_options()).unwrap();
        assert_eq!(memo.len(), 1, "the wind is not part of the key");
        assert_eq!(a.values, b.values);
        assert_eq!(a.initial_state, b.initial_state);
        assert_eq!(b.config.wind, windy.wind);
        // a miss solves: the same numbers as the solver called directly
        let direct = solve(&windy, &fast_options()).unwrap();
        assert_eq!(direct.values, b.values);
        let other = TrimOptions {
            free_pitch: true,
            ..fast_options()
        };
        memo.solve(&cfg, &other).unwrap();
        assert_eq!(memo.len(), 2);
    }

    #[test]
    fn options_are_validated() {
        let mut o = TrimOptions::default();
        o.variables.push(TrimVariable::PhiA0);
        let e = solve(&ModelConfig::default(), &o).unwrap_err();
        assert!(matches!(e, CoreError::Config { ref field, .. } if field == "trim.variables"));
        let e = TrimVariable::from_name("beta", "trim.variables").unwrap_err();
        assert!(e.to_string().contains("beta"));
    }

    #[test]
    fn applying_a_variable_round_trips() {
        let mut cfg = ModelConfig::default();
        for v in [
            TrimVariable::PhiA0,
            TrimVariable::AlphaA0,
            TrimVariable::FrequencyHz,
        ] {
            v.apply(&mut cfg, 0.123);
            assert_eq!(v.value(&cfg).unwrap(), 0.123);
        }
        let mut s = ModelConfig {
            kinematics: crate::kinematics::KinematicsConfig::sinusoidal(),
            ..ModelConfig::default()
        };
        TrimVariable::AlphaA0.apply(&mut s, 3.0);
        assert!((TrimVariable::AlphaA0.value(&s).unwrap() - 3.0).abs() < 1e-12);
        assert!(TrimVariable::ThetaA0.value(&s).is_err());
    }
}
