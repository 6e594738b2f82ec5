//! Sensitivities of a periodic orbit by central finite differences (MODEL.md §7): the
//! monodromy matrix of the one-wingbeat map and the instantaneous Jacobians of the state
//! derivative along the orbit (whose wingbeat mean is the cycle-averaged linear model).
//!
//! Both work on the linear models' 12 states ([`LINEAR_STATES`], table N units, time in
//! wingbeats): body velocities u v w (U), body rates p q r (U/c̄), 3-2-1 Euler angles
//! roll pitch yaw (rad) and inertial position X Y Z (R). Columns are independent, so
//! they run in parallel on a rayon pool of an explicit size; every column is computed
//! the same way whatever the pool, so the result does not depend on the thread count.
//!
//! **Monodromy** ([`monodromy`]): column j is `(Φ(ε e_j) − Φ(−ε e_j)) / 2ε`, Φ the
//! one-wingbeat map of the RK4 integrator from the orbit's start (the simulator given)
//! to one wingbeat later. A deviation's attitude part δ is a body-axis rotation vector,
//! `q = q*(0) ⊗ exp(δ/2)`, mapped back by `δ = 2 log(q*(T)⁻¹ ⊗ q(T))`; velocities and
//! positions are displaced additively ([`Section`]).
//!
//! **Orbit Jacobians** ([`orbit_jacobians`]): at each of the N RK4 sample instants t_k of
//! one wingbeat, `∂f/∂x` with the displacement frozen (the state replaced by the displaced
//! one, the instantaneous derivative read, the state put back) and `∂f/∂a` with the wing
//! kinematics switched at t_k to the targets of ±ε of each action (zero-duration blends keep
//! the wingbeat phase) and back to the nominal ones before the orbit steps on. Euler-angle
//! displacements go through [`quat_from_euler_321`]; the Euler rows are the exact kinematic
//! relation [`euler_321_rates`] at the displaced state.

use crate::dynamics::{Constraint, Model, TimePoint};
use crate::error::{CoreError, CoreResult};
use crate::integrate::rk4_step_staged;
use crate::kinematics::{AbdomenTarget, KinematicsTarget};
use crate::math::{
    euler_321_from_quat, euler_321_rates, quat_conjugate, quat_from_euler_321,
    quat_from_rotation_vector, quat_multiply, rotation_vector_from_quat,
};
use crate::sim::Simulator;
use crate::state::{State, StateDerivative};
use crate::units::Units;
use nalgebra::Vector3;
use rayon::prelude::*;

/// Number of states of the linear models.
pub const N_LINEAR: usize = 12;

/// The linear models' states, in order (table N units; see the module docs).
pub const LINEAR_STATES: [&str; N_LINEAR] = [
    "u", "v", "w", "p", "q", "r", "roll", "pitch", "yaw", "X", "Y", "Z",
];

/// Index into [`LINEAR_STATES`] of a state name; `field` names the argument in the error.
pub fn linear_state_index(name: &str, field: &str) -> CoreResult<usize> {
    LINEAR_STATES
        .iter()
        .position(|s| *s == name)
        .ok_or_else(|| {
            CoreError::config(
                field,
                format!(
                    "unknown state {name:?} (one of {})",
                    LINEAR_STATES.join(", ")
                ),
            )
        })
}

/// SI size of one unit of linear state `j` (U, U/c̄, 1 rad or R).
fn scale(units: &Units, j: usize) -> f64 {
    match j {
        0..=2 => units.velocity_mps,
        3..=5 => units.angular_velocity_radps,
        6..=8 => 1.0,
        _ => units.length_m,
    }
}

/// The SI state `x` with linear state `j` displaced by `eps` (nondimensional): velocities,
/// rates and positions additively, an Euler angle by rebuilding the quaternion from the
/// displaced 3-2-1 angles (not normalised: [`Simulator::set_state`] does that).
fn displace(units: &Units, x: &State, j: usize, eps: f64) -> State {
    let mut y = *x;
    match j {
        0..=2 => y.velocity[j] += eps * units.velocity_mps,
        3..=5 => y.angular_velocity[j - 3] += eps * units.angular_velocity_radps,
        6..=8 => {
            let (yaw, pitch, roll) = euler_321_from_quat(&x.attitude);
            let mut e = [roll, pitch, yaw];
            e[j - 6] += eps;
            y.attitude = quat_from_euler_321(e[2], e[1], e[0]);
        }
        _ => y.position[j - 9] += eps * units.length_m,
    }
    y
}

/// The linear-state derivative per wingbeat (nondimensional) of the SI state `x` with SI
/// derivative `dx`; the Euler rows from `x`'s own attitude and body rates.
fn linear_derivative(units: &Units, x: &State, dx: &StateDerivative) -> [f64; N_LINEAR] {
    let t = units.time_s;
    let mut out = [0.0; N_LINEAR];
    for i in 0..3 {
        out[i] = dx.velocity[i] / units.velocity_mps * t;
        out[3 + i] = dx.angular_velocity[i] / units.angular_velocity_radps * t;
        out[9 + i] = dx.position[i] / units.length_m * t;
    }
    let (_, pitch, roll) = euler_321_from_quat(&x.attitude);
    let w = &x.angular_velocity;
    let omega = [w.x, w.y, w.z];
    let (yaw_rate, pitch_rate, roll_rate) = euler_321_rates(pitch, roll, &omega);
    out[6] = roll_rate * t;
    out[7] = pitch_rate * t;
    out[8] = yaw_rate * t;
    out
}

/// A rayon pool of `threads` threads (`None` for one: the work runs on the caller's
/// thread).
fn pool(threads: usize) -> CoreResult<Option<rayon::ThreadPool>> {
    if threads == 0 {
        return Err(CoreError::config("threads", "must be >= 1"));
    }
    crate::pool::build_pool(threads)
}

/// `f(0..n)` on the pool (or sequentially), in order.
fn map_columns<T: Send>(
    pool: &Option<rayon::ThreadPool>,
    n: usize,
    f: impl Fn(usize) -> T + Sync + Send,
) -> Vec<T> {
    match pool {
        Some(p) => p.install(|| (0..n).into_par_iter().map(&f).collect()),
        None => (0..n).map(f).collect(),
    }
}

fn check_epsilon(field: &str, eps: f64) -> CoreResult<()> {
    if !(eps.is_finite() && eps > 0.0) {
        return Err(CoreError::config(
            field,
            format!("must be finite and > 0, got {eps}"),
        ));
    }
    Ok(())
}

// --- the monodromy matrix -----------------------------------------------------------------

/// The orbit's Poincaré section at the simulator's instant: deviations over a list of
/// linear states ↔ SI states, and the one-wingbeat map between them.
///
/// Every flow of the map starts at the same instant under the same inputs, so the
/// time-only part of the derivative ([`TimePoint`]) at the map's RK4 nodes is built once
/// and shared by all flows: a flow then integrates exactly as [`Simulator::step`] does
/// (the same nodes, stages and attitude normalisation; tested bit for bit) at the cost of
/// the state part alone.
#[derive(Debug, Clone)]
pub struct Section {
    model: Model,
    x0: State,
    x_end: State,
    steps: u64,
    /// Each step's h, s (the simulator's grid: all equal on the uniform one).
    step_sizes: Vec<f64>,
    time_s: f64,
    /// Time points at t₀, t₀ + h₀/2, t₁, t₁ + h₁/2, …, t_N.
    nodes: Vec<TimePoint>,
    units: Units,
    /// The orbit's position increment of each RK4 step, `h/6 (k₁ + 2 (k₂ + k₃) + k₄)` of
    /// the position rows (see [`Section::flow`]).
    position_steps: Vec<Vector3<f64>>,
    /// Whether the map commutes with the mirror image in the body's x-z plane (see
    /// [`Section::is_mirror_symmetric`]).
    mirror: bool,
}

/// Whether linear state `k` changes sign under the mirror image in the body's x-z plane
/// (v, p, r, roll, yaw, Y); the others (u, w, q, pitch, X, Z) are unchanged.
fn is_lateral(k: usize) -> bool {
    matches!(k, 1 | 3 | 5 | 6 | 8 | 10)
}

/// Whether the SI state `x` is its own mirror image (its lateral components zero).
fn is_mirror_symmetric_state(x: &State) -> bool {
    x.velocity.y == 0.0
        && x.angular_velocity.x == 0.0
        && x.angular_velocity.z == 0.0
        && x.attitude[1] == 0.0
        && x.attitude[3] == 0.0
        && x.position.y == 0.0
}

impl Section {
    /// The section of the orbit the simulator `sim` sits on (its state, time and inputs);
    /// the map runs `steps` RK4 steps (one wingbeat: `sim.steps_per_wingbeat()`).
    pub fn new(sim: &Simulator, steps: u64) -> CoreResult<Self> {
        if steps == 0 {
            return Err(CoreError::config("steps", "must be >= 1"));
        }
        // the nodes at the times Simulator::step builds them at
        let mut t = sim.time();
        let mut nodes = Vec::with_capacity(2 * steps as usize + 1);
        let mut step_sizes = Vec::with_capacity(steps as usize);
        for _ in 0..steps {
            let (h, t1) = sim.step_at(t);
            nodes.push(sim.time_point(t));
            nodes.push(sim.time_point(t + 0.5 * h));
            step_sizes.push(h);
            t = t1;
        }
        nodes.push(sim.time_point(t));
        let mut section = Section {
            model: sim.model().clone(),
            x0: *sim.state(),
            x_end: *sim.state(),
            steps,
            step_sizes,
            time_s: sim.time(),
            nodes,
            units: *sim.model().units(),
            position_steps: Vec::new(),
            mirror: false,
        };
        // the orbit itself, on the same nodes (the end equals `Simulator::run_steps`'s)
        let mut position_steps = Vec::with_capacity(steps as usize);
        section.x_end = section.integrate_recording(section.x0, Some(&mut position_steps))?;
        section.position_steps = position_steps;
        let model = sim.model();
        section.mirror = model.is_mirror_symmetric()
            && model.constraint() == Constraint::Free
            && section.nodes.iter().all(|tp| {
                let e = &tp.ext;
                tp.angles[0] == tp.angles[1]
                    && e.force_body.y == 0.0
                    && e.moment_body.x == 0.0
                    && e.moment_body.z == 0.0
                    && e.wind_inertial.y == 0.0
            })
            && is_mirror_symmetric_state(&section.x0)
            && is_mirror_symmetric_state(&section.x_end);
        Ok(section)
    }

    /// Whether the orbit is its own mirror image in the body's x-z plane and the map
    /// commutes with the mirror `S` (v, p, r, roll, yaw, Y change sign): a mirror-symmetric
    /// model in free flight, symmetric wing angles and external inputs at every node, and
    /// a start and end without lateral components. Then `Φ(S z) = S Φ(z)`: the flow of a
    /// displacement of a lateral state by −ε is the mirror image of the one by +ε. The
    /// left wing's frames, loads and every sum of the derivative are the mirror images of
    /// the right's term by term, and rounding commutes with a change of sign, so the two
    /// are equal bit for bit, not only to rounding (tested).
    pub fn is_mirror_symmetric(&self) -> bool {
        self.mirror
    }

    /// `steps` RK4 steps from the SI state `y` (its attitude normalised first) on the
    /// shared nodes, as [`Simulator::set_state`] and [`Simulator::step`] do it.
    fn integrate(&self, y: State) -> CoreResult<State> {
        self.integrate_recording(y, None)
    }

    /// [`Section::integrate`], pushing each step's position increment onto `record`.
    fn integrate_recording(
        &self,
        mut y: State,
        mut record: Option<&mut Vec<Vector3<f64>>>,
    ) -> CoreResult<State> {
        y.normalize_attitude();
        let model = &self.model;
        for k in 0..self.steps as usize {
            let (a, m, b) = (
                &self.nodes[2 * k],
                &self.nodes[2 * k + 1],
                &self.nodes[2 * k + 2],
            );
            let stage_nodes = [a, m, m, b];
            let mut kp = [Vector3::zeros(); 4];
            let mut rhs = |stage: usize, y: &State, dy: &mut StateDerivative| {
                model.derivative_at(stage_nodes[stage], y, dy);
                if record.is_some() {
                    kp[stage] = dy.position;
                }
            };
            let h = self.step_sizes[k];
            rk4_step_staged(&mut rhs, &mut y, h);
            if let Some(r) = record.as_deref_mut() {
                // the increment exactly as `State::rk4_update` forms it
                let h6 = h / 6.0;
                r.push(Vector3::from_fn(|i, _| {
                    h6 * (kp[0][i] + 2.0 * (kp[1][i] + kp[2][i]) + kp[3][i])
                }));
            }
            if !y.is_finite() {
                return Err(CoreError::Diverged {
                    time_s: self.time_s + self.step_sizes[..k].iter().sum::<f64>(),
                    reason: "non-finite state in a flow of the one-wingbeat map".into(),
                });
            }
            y.normalize_attitude();
        }
        Ok(y)
    }

    /// The SI state at the section displaced by `z` over `states` (indices into
    /// [`LINEAR_STATES`]; the attitude part is a body-axis rotation vector).
    pub fn pack(&self, z: &[f64], states: &[usize]) -> State {
        let mut x = self.x0;
        let mut rv = [0.0; 3];
        for (&k, &value) in states.iter().zip(z) {
            match k {
                0..=2 => x.velocity[k] += value * scale(&self.units, k),
                3..=5 => x.angular_velocity[k - 3] += value * scale(&self.units, k),
                6..=8 => rv[k - 6] += value,
                _ => x.position[k - 9] += value * scale(&self.units, k),
            }
        }
        x.attitude = quat_multiply(&self.x0.attitude, &quat_from_rotation_vector(&rv));
        x
    }

    /// The deviation over `states` of the SI state `x` from the orbit one map later.
    pub fn unpack(&self, x: &State, states: &[usize]) -> Vec<f64> {
        let rel = quat_multiply(&quat_conjugate(&self.x_end.attitude), &x.attitude);
        let rv = rotation_vector_from_quat(&rel);
        let e = &self.x_end;
        states
            .iter()
            .map(|&k| match k {
                0..=2 => (x.velocity[k] - e.velocity[k]) / scale(&self.units, k),
                3..=5 => {
                    (x.angular_velocity[k - 3] - e.angular_velocity[k - 3]) / scale(&self.units, k)
                }
                6..=8 => rv[k - 6],
                _ => (x.position[k - 9] - e.position[k - 9]) / scale(&self.units, k),
            })
            .collect()
    }

    /// The map: from the section displaced by `z` over `states`, the deviation over `rows`
    /// (indices into [`LINEAR_STATES`]) one map (`steps` RK4 steps) later.
    ///
    /// A start displaced in position only is not integrated: the derivative does not read
    /// the position (no term of [`Model::derivative_at`] does, and the time points are
    /// shared), so such a flow's velocities, rates and attitude are the orbit's, bit for
    /// bit, and its position is the start's plus the orbit's RK4 increments, added in the
    /// same order — the numbers the integration would give (tested), at the cost of
    /// `steps` vector additions.
    pub fn flow(&self, z: &[f64], states: &[usize], rows: &[usize]) -> CoreResult<Vec<f64>> {
        let x = self.pack(z, states);
        let o = &self.x0;
        let x = if x.velocity == o.velocity
            && x.angular_velocity == o.angular_velocity
            && x.attitude == o.attitude
        {
            let mut end = self.x_end;
            end.position = self
                .position_steps
                .iter()
                .fold(x.position, |p, inc| Vector3::from_fn(|i, _| p[i] + inc[i]));
            end
        } else {
            self.integrate(x)?
        };
        Ok(self.unpack(&x, rows))
    }

    /// The orbit's SI state at the section.
    pub fn start_state(&self) -> &State {
        &self.x0
    }

    /// The orbit's SI state one map later.
    pub fn end_state(&self) -> &State {
        &self.x_end
    }
}

/// Checks a list of linear-state indices: non-empty, in range, no repeats.
fn check_states(field: &str, states: &[usize]) -> CoreResult<()> {
    if states.is_empty() {
        return Err(CoreError::config(field, "must not be empty"));
    }
    for (i, &k) in states.iter().enumerate() {
        if k >= N_LINEAR {
            return Err(CoreError::config(field, format!("index {k} out of range")));
        }
        if states[..i].contains(&k) {
            return Err(CoreError::config(
                field,
                format!("{:?} listed twice", LINEAR_STATES[k]),
            ));
        }
    }
    Ok(())
}

/// Monodromy matrices of the orbit the simulator `sim` sits on, over `states` (indices
/// into [`LINEAR_STATES`]), one per central-difference step of `epsilons`
/// (nondimensional): each `n × n`, row-major. `steps` RK4 steps make the map (one
/// wingbeat: `sim.steps_per_wingbeat()`). The `2 n` flows of every step run on a pool of
/// `threads` threads.
pub fn monodromy(
    sim: &Simulator,
    states: &[usize],
    epsilons: &[f64],
    steps: u64,
    threads: usize,
) -> CoreResult<Vec<Vec<f64>>> {
    monodromy_rows(sim, states, states, epsilons, steps, threads)
}

/// [`monodromy`] with the rows chosen apart from the columns: the columns of the
/// displacements over `columns`, their deviations one map later over `rows` (both indices
/// into [`LINEAR_STATES`]). Each matrix `rows.len() × columns.len()`, row-major. A column
/// depends only on its own state and step, not on the other columns, so the columns of a
/// state computed once with all twelve rows serve every matrix that contains that state
/// (the Floquet analysis reuses its step-size study's so).
pub fn monodromy_rows(
    sim: &Simulator,
    columns: &[usize],
    rows: &[usize],
    epsilons: &[f64],
    steps: u64,
    threads: usize,
) -> CoreResult<Vec<Vec<f64>>> {
    check_states("states", columns)?;
    check_states("rows", rows)?;
    for &e in epsilons {
        check_epsilon("epsilons", e)?;
    }
    let (n, r) = (columns.len(), rows.len());
    let section = Section::new(sim, steps)?;
    let pool = pool(threads)?;
    // one task per (step size, column): the two flows of a central difference, the second
    // the mirror image of the first for a lateral state of a mirror-symmetric orbit (the
    // position ones cost no integration either way)
    let tasks = map_columns(&pool, epsilons.len() * n, |task| {
        let (e, j) = (epsilons[task / n], task % n);
        let mut z = vec![0.0; n];
        z[j] = e;
        let plus = section.flow(&z, columns, rows)?;
        let k = columns[j];
        let minus = if section.mirror && is_lateral(k) && k < 9 {
            rows.iter()
                .zip(&plus)
                .map(|(&i, &d)| if is_lateral(i) { -d } else { d })
                .collect()
        } else {
            z[j] = -e;
            section.flow(&z, columns, rows)?
        };
        Ok::<_, CoreError>(
            plus.iter()
                .zip(&minus)
                .map(|(p, m)| (p - m) / (2.0 * e))
                .collect::<Vec<f64>>(),
        )
    });
    let mut out = vec![vec![0.0; r * n]; epsilons.len()];
    for (task, col) in tasks.into_iter().enumerate() {
        let (e, j) = (task / n, task % n);
        for (i, v) in col?.into_iter().enumerate() {
            out[e][i * n + j] = v;
        }
    }
    Ok(out)
}

// --- the orbit Jacobians ------------------------------------------------------------------

/// The instantaneous Jacobians along one wingbeat of an orbit ([`orbit_jacobians`]).
#[derive(Debug, Clone, PartialEq)]
pub struct OrbitJacobians {
    /// Number of sample instants (RK4 steps).
    pub steps: usize,
    /// Number of action columns.
    pub actions: usize,
    /// `∂f/∂x` at each instant: `steps × 12 × 12`, row-major, per wingbeat.
    pub state: Vec<f64>,
    /// `∂f/∂a` at each instant: `steps × 12 × actions`, row-major, per wingbeat per unit
    /// action.
    pub action: Vec<f64>,
    /// The orbit's mean linear-state derivative over the samples (≈ 0 on a periodic orbit).
    pub mean_derivative: [f64; N_LINEAR],
}

/// One sample instant of the orbit.
struct Sample {
    time_s: f64,
    /// The state the orbit reached (before it is put back).
    state: State,
    /// The state after it is put back (`set_state` normalises the attitude again).
    restored: State,
    time_point: TimePoint,
    kinematics: crate::kinematics::KinematicsSchedule,
}

/// Instantaneous Jacobians along the orbit the simulator `sim` sits on, over `steps` RK4
/// sample instants (one wingbeat: `sim.steps_per_wingbeat()`).
///
/// `actions[i] = (plus, minus)`: the kinematics targets of action i at `+action_epsilon`
/// and `−action_epsilon` (others zero); `nominal` the zero action's, required if there
/// are actions (the orbit returns to it after every instant). Steps are nondimensional
/// (`state_epsilon`) and in normalised action (`action_epsilon`). The columns run on a
/// pool of `threads` threads.
#[allow(clippy::too_many_arguments)]
pub fn orbit_jacobians(
    sim: &Simulator,
    steps: usize,
    actions: &[(KinematicsTarget, KinematicsTarget)],
    abdomen: &[(AbdomenTarget, AbdomenTarget)],
    nominal: Option<KinematicsTarget>,
    state_epsilon: f64,
    action_epsilon: f64,
    threads: usize,
) -> CoreResult<OrbitJacobians> {
    if steps == 0 {
        return Err(CoreError::config("steps", "must be >= 1"));
    }
    check_epsilon("state_epsilon", state_epsilon)?;
    check_epsilon("action_epsilon", action_epsilon)?;
    let m = actions.len();
    let nominal = match (m, nominal) {
        (0, n) => n,
        (_, Some(n)) => Some(n),
        (_, None) => {
            return Err(CoreError::config(
                "nominal",
                "the zero action's kinematics are required with action columns",
            ))
        }
    };
    for (plus, minus) in actions {
        plus.validate()?;
        minus.validate()?;
    }
    if !abdomen.is_empty() && abdomen.len() != m {
        return Err(CoreError::config(
            "abdomen",
            format!(
                "one abdomen target pair per action ({m}) or none, got {}",
                abdomen.len()
            ),
        ));
    }
    for (plus, minus) in abdomen {
        plus.validate()?;
        minus.validate()?;
    }
    let units = *sim.model().units();
    let pool = pool(threads)?;

    // the orbit, sample by sample, as the finite differences leave it: the state put back
    // after the state columns, the nominal kinematics after the action columns
    let mut orbit = sim.clone();
    let mut samples = Vec::with_capacity(steps);
    let mut mean = [0.0; N_LINEAR];
    for _ in 0..steps {
        let x = *orbit.state();
        let t = orbit.time();
        let tp = orbit.time_point(t);
        let mut dx = StateDerivative::zeros();
        orbit.model().derivative_at(&tp, &x, &mut dx);
        for (acc, d) in mean.iter_mut().zip(linear_derivative(&units, &x, &dx)) {
            *acc += d;
        }
        orbit.set_state(&x)?;
        samples.push(Sample {
            time_s: t,
            state: x,
            restored: *orbit.state(),
            time_point: tp,
            kinematics: orbit.kinematics().clone(),
        });
        if let Some(target) = nominal.filter(|_| m > 0) {
            orbit.blend_kinematics(target, 0.0)?;
        }
        orbit.step()?;
    }
    for acc in &mut mean {
        *acc /= steps as f64;
    }

    // one task per column, over every sample: 12 state columns, then the action columns
    let columns = map_columns(
        &pool,
        N_LINEAR + m,
        |c| -> CoreResult<Vec<[f64; N_LINEAR]>> {
            let mut scratch = sim.clone();
            let mut out = Vec::with_capacity(steps);
            for s in &samples {
                let mut col = [0.0; N_LINEAR];
                if c < N_LINEAR {
                    let eval = |scratch: &mut Simulator, eps: f64| -> CoreResult<[f64; N_LINEAR]> {
                        let y = displace(&units, &s.state, c, eps);
                        scratch.set_state(&y)?;
                        let mut dy = StateDerivative::zeros();
                        scratch
                            .model()
                            .derivative_at(&s.time_point, scratch.state(), &mut dy);
                        Ok(linear_derivative(&units, &y, &dy))
                    };
                    let plus = eval(&mut scratch, state_epsilon)?;
                    let minus = eval(&mut scratch, -state_epsilon)?;
                    for i in 0..N_LINEAR {
                        col[i] = (plus[i] - minus[i]) / (2.0 * state_epsilon);
                    }
                } else {
                    let (plus_target, minus_target) = actions[c - N_LINEAR];
                    let (plus_abd, minus_abd) = match abdomen.get(c - N_LINEAR) {
                        Some((p, q)) => (Some(*p), Some(*q)),
                        None => (None, None),
                    };
                    let eval = |scratch: &mut Simulator,
                                target: KinematicsTarget,
                                abd: Option<AbdomenTarget>|
                     -> CoreResult<[f64; N_LINEAR]> {
                        scratch.set_kinematics(s.kinematics.clone());
                        scratch.set_time(s.time_s)?;
                        scratch.blend_kinematics(target, 0.0)?;
                        // a held abdomen deflection (zero rates), as the wing means are
                        if let Some(a) = abd {
                            scratch.blend_abdomen(a, 0.0)?;
                        }
                        let dy = scratch.derivative(s.time_s, &s.restored);
                        Ok(linear_derivative(&units, &s.state, &dy))
                    };
                    let plus = eval(&mut scratch, plus_target, plus_abd)?;
                    let minus = eval(&mut scratch, minus_target, minus_abd)?;
                    for i in 0..N_LINEAR {
                        col[i] = (plus[i] - minus[i]) / (2.0 * action_epsilon);
                    }
                }
                out.push(col);
            }
            Ok(out)
        },
    );

    let mut state = vec![0.0; steps * N_LINEAR * N_LINEAR];
    let mut action = vec![0.0; steps * N_LINEAR * m];
    for (c, col) in columns.into_iter().enumerate() {
        for (k, v) in col?.into_iter().enumerate() {
            for i in 0..N_LINEAR {
                if c < N_LINEAR {
                    state[(k * N_LINEAR + i) * N_LINEAR + c] = v[i];
                } else {
                    action[(k * N_LINEAR + i) * m + c - N_LINEAR] = v[i];
                }
            }
        }
    }
    Ok(OrbitJacobians {
        steps,
        actions: m,
        state,
        action,
        mean_derivative: mean,
    })
}

#[cfg(test)]
mod tests;
