//! The analyses of the core for Python: the hover trim (rust/analysis/trim.rs) and the
//! sensitivities of a periodic orbit (rust/analysis/sensitivity.rs).

use super::args::{modifiers, u32_arg, u64_arg};
use super::errors::argument_error;
use super::guard::guard;
use super::sim::PySimulator;
use super::TRIM_MEMO;
use crate::config::ModelConfig;
use crate::error::{CoreError, CoreResult};
use crate::kinematics::{AbdomenTarget, KinematicsTarget};
use crate::state::STATE_LEN;
use numpy::{PyArray1, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// Solves the hover trim of the model `config` (TOML; default: the study's hawkmoth with
/// the measured kinematics) by shooting over one wingbeat; memoised per process.
///
/// `variables` are trim-variable names (default `["phi_a0", "alpha_a0", "frequency_hz"]`);
/// `free_pitch` also solves for the initial pitch angle, otherwise fixed at `pitch_rad`.
/// `speed_mps` (default 0, hover) is the commanded mean forward speed in still air, m/s
/// (|V| ≤ 10, else ConfigError `trim.speed_mps`); `climb_mps` (default 0) the commanded
/// mean climb rate, m/s, positive up (|W| ≤ 5, else ConfigError `trim.climb_mps`); the
/// dict adds `speed_mps`, `climb_mps`,
/// `mean_earth_velocity_mps`, `mean_lift_coefficient`, `aerodynamic_power_W`,
/// `flapping_power_W`,
/// `body_angle_deg` and `rms_r2_speed_mps`.
/// `steps_per_wingbeat` (default 160) and `max_iterations` (default 40) are integers in
/// [0, 2^32) (else ConfigError naming them).
/// Returns a dict: `config` (trimmed TOML), `values`/`initial_values` (name → value),
/// `initial_state` (13, SI), `converged`, `residual`, `iterations`, `mean_velocity` and
/// `peak_to_peak` (nondimensional; names as keys), `meets_one_percent_rule`,
/// `lift_to_weight`, `lift_to_weight_trimmed`, `orbit_lift_to_weight`, `frequency_hz`,
/// `steps_per_wingbeat`, `orbit_times` (s) and `orbit_states` (n+1 × 13).
#[pyfunction]
#[pyo3(signature = (config = None, variables = None, free_pitch = false, pitch_rad = 0.0,
                    steps_per_wingbeat = None, tolerance = 1e-10, max_iterations = None,
                    speed_mps = 0.0, climb_mps = 0.0))]
#[allow(clippy::too_many_arguments)]
pub(super) fn trim<'py>(
    py: Python<'py>,
    config: Option<&str>,
    variables: Option<Vec<String>>,
    free_pitch: bool,
    pitch_rad: f64,
    steps_per_wingbeat: Option<&Bound<'py, PyAny>>,
    tolerance: f64,
    max_iterations: Option<&Bound<'py, PyAny>>,
    speed_mps: f64,
    climb_mps: f64,
) -> PyResult<Bound<'py, PyDict>> {
    guard(|| {
        trim_dict(
            py,
            config,
            variables,
            free_pitch,
            pitch_rad,
            u32_arg(steps_per_wingbeat, "steps_per_wingbeat", 160)?,
            tolerance,
            u32_arg(max_iterations, "max_iterations", 40)?,
            speed_mps,
            climb_mps,
        )
    })
}

/// The body of [`trim`].
#[allow(clippy::too_many_arguments)]
pub(super) fn trim_dict<'py>(
    py: Python<'py>,
    config: Option<&str>,
    variables: Option<Vec<String>>,
    free_pitch: bool,
    pitch_rad: f64,
    steps_per_wingbeat: u32,
    tolerance: f64,
    max_iterations: u32,
    speed_mps: f64,
    climb_mps: f64,
) -> PyResult<Bound<'py, PyDict>> {
    use crate::analysis::trim::{TrimOptions, TrimVariable, PEAK_TO_PEAK_NAMES};
    let cfg = match config {
        Some(text) => ModelConfig::from_toml_str(text)?,
        None => ModelConfig::default(),
    };
    let mut options = TrimOptions {
        free_pitch,
        pitch_rad,
        steps_per_wingbeat,
        tolerance,
        max_iterations,
        speed_mps,
        climb_mps,
        ..TrimOptions::default()
    };
    if let Some(names) = variables {
        options.variables = names
            .iter()
            .map(|n| TrimVariable::from_name(n, "variables"))
            .collect::<CoreResult<_>>()?;
    }
    let r = py.detach(|| TRIM_MEMO.solve(&cfg, &options))?;
    let d = PyDict::new(py);
    d.set_item("config", r.config.to_toml_string()?)?;
    let named = |pairs: &[(TrimVariable, f64)]| -> PyResult<Bound<'py, PyDict>> {
        let out = PyDict::new(py);
        for (v, x) in pairs {
            out.set_item(v.name(), x)?;
        }
        Ok(out)
    };
    d.set_item("values", named(&r.values)?)?;
    d.set_item("initial_values", named(&r.initial_values)?)?;
    d.set_item(
        "initial_state",
        PyArray1::from_slice(py, &r.initial_state.to_array()),
    )?;
    d.set_item("converged", r.converged)?;
    d.set_item("residual", r.residual)?;
    d.set_item("iterations", r.iterations)?;
    let mean = PyDict::new(py);
    for (name, v) in ["u", "v", "w", "p", "q", "r"].iter().zip(r.mean_velocity) {
        mean.set_item(name, v)?;
    }
    d.set_item("mean_velocity", mean)?;
    let p2p = PyDict::new(py);
    for (name, v) in PEAK_TO_PEAK_NAMES.iter().zip(r.peak_to_peak) {
        p2p.set_item(name, v)?;
    }
    d.set_item("peak_to_peak", p2p)?;
    d.set_item("meets_one_percent_rule", r.meets_one_percent_rule)?;
    d.set_item("lift_to_weight", r.lift_to_weight)?;
    d.set_item("lift_to_weight_trimmed", r.lift_to_weight_trimmed)?;
    d.set_item("orbit_lift_to_weight", r.orbit_lift_to_weight)?;
    d.set_item("frequency_hz", r.config.kinematics.frequency_hz)?;
    d.set_item("steps_per_wingbeat", r.steps_per_wingbeat)?;
    d.set_item("orbit_times", PyArray1::from_slice(py, &r.orbit_times))?;
    let flat: Vec<f64> = r.orbit_states.iter().flat_map(|y| y.to_array()).collect();
    let states = PyArray1::from_vec(py, flat).reshape([r.orbit_states.len(), STATE_LEN])?;
    d.set_item("orbit_states", states)?;
    // forward flight (rust/analysis/trim.rs `OrbitMeasures`)
    d.set_item("speed_mps", r.speed_mps)?;
    d.set_item("climb_mps", r.climb_mps)?;
    d.set_item(
        "mean_earth_velocity_mps",
        r.mean_earth_velocity_mps.to_vec(),
    )?;
    d.set_item("mean_lift_coefficient", r.measures.mean_lift_coefficient)?;
    d.set_item("aerodynamic_power_W", r.measures.aerodynamic_power_w)?;
    d.set_item("flapping_power_W", r.measures.flapping_power_w)?;
    d.set_item("body_angle_deg", r.measures.body_angle_deg)?;
    d.set_item("rms_r2_speed_mps", r.measures.rms_r2_speed_mps)?;
    Ok(d)
}

/// Longest map or sample window of a sensitivity kernel, in wingbeats of the simulator's
/// RK4 steps (the kernels' own use is one wingbeat).
pub const KERNEL_MAX_WINGBEATS: u64 = 100;

/// Most values (f64) a kernel may return; checked before any work or allocation.
pub const KERNEL_MAX_VALUES: u64 = 1 << 26;

/// The pool size of a sensitivity kernel: `threads` (an integer >= 1, else ConfigError
/// naming it), or the CPUs available; at most the CPUs available (more only costs: a
/// pool of 100,000 threads took 20 s to build).
pub(super) fn kernel_threads(threads: Option<&Bound<'_, PyAny>>) -> PyResult<usize> {
    let cpus = std::thread::available_parallelism().map_or(1, |n| n.get());
    let Some(obj) = threads else {
        return Ok(cpus);
    };
    let n = u64_arg(obj, "threads")?;
    if n == 0 {
        return Err(CoreError::config("threads", "must be >= 1, got 0").into());
    }
    Ok(usize::try_from(n).unwrap_or(usize::MAX).min(cpus))
}

/// The RK4 steps of a kernel: `steps` (an integer in [1, KERNEL_MAX_WINGBEATS wingbeats])
/// or one wingbeat of `sim`; ConfigError naming `steps` before anything is allocated
/// (`steps=10**11` aborted the process allocating 199 TB, `2**62` overflowed a capacity).
fn kernel_steps(steps: Option<&Bound<'_, PyAny>>, sim: &crate::sim::Simulator) -> PyResult<u64> {
    let per_wingbeat = u64::from(sim.steps_per_wingbeat());
    let Some(obj) = steps else {
        return Ok(per_wingbeat);
    };
    let n = u64_arg(obj, "steps")?;
    let most = KERNEL_MAX_WINGBEATS.saturating_mul(per_wingbeat);
    if n == 0 || n > most {
        return Err(CoreError::config(
            "steps",
            format!(
                "must be in [1, {most}] ({KERNEL_MAX_WINGBEATS} wingbeats of \
                 {per_wingbeat} steps), got {n}"
            ),
        )
        .into());
    }
    Ok(n)
}

/// ConfigError naming `field` if a result of `values` f64 would exceed
/// [`KERNEL_MAX_VALUES`].
fn check_values(values: u128, field: &str) -> PyResult<()> {
    if values > u128::from(KERNEL_MAX_VALUES) {
        return Err(CoreError::config(
            field,
            format!("the result would hold {values} values, more than {KERNEL_MAX_VALUES}"),
        )
        .into());
    }
    Ok(())
}

/// A kinematics target `(frequency_hz, right, left)` as the Python layer passes it.
pub(super) type PyTarget<'py> = (f64, Option<Bound<'py, PyDict>>, Option<Bound<'py, PyDict>>);

pub(super) fn kinematics_target(t: &PyTarget<'_>) -> PyResult<KinematicsTarget> {
    Ok(KinematicsTarget {
        frequency_hz: t.0,
        right: modifiers(t.1.as_ref().map(|d| d.as_any()), "right")?,
        left: modifiers(t.2.as_ref().map(|d| d.as_any()), "left")?,
    })
}

/// Monodromy matrices of the orbit `simulator` sits on (its state, time and inputs are the
/// section), over `states` (names of the linear models' states: u v w p q r roll pitch
/// yaw X Y Z), by central differences with each step of `epsilons` (nondimensional, table
/// N units; the attitude part a body-axis rotation vector). `steps` RK4 steps make the map
/// (default: one wingbeat). `rows`: the states of the rows (default: `states`). Columns
/// run on a pool of `threads` threads (default: the CPUs available), GIL released.
/// Returns an array `(len(epsilons), len(rows), n)`.
#[pyfunction]
#[pyo3(signature = (simulator, states, epsilons, steps = None, threads = None, rows = None))]
pub(super) fn monodromy<'py>(
    py: Python<'py>,
    simulator: PyRef<'py, PySimulator>,
    states: Vec<String>,
    epsilons: Vec<f64>,
    steps: Option<&Bound<'py, PyAny>>,
    threads: Option<&Bound<'py, PyAny>>,
    rows: Option<Vec<String>>,
) -> PyResult<Bound<'py, numpy::PyArray3<f64>>> {
    guard(|| {
        use crate::analysis::sensitivity::{linear_state_index, monodromy_rows};
        let index = |names: &[String], field: &str| {
            names
                .iter()
                .map(|s| linear_state_index(s, field))
                .collect::<CoreResult<Vec<_>>>()
        };
        let idx = index(&states, "states")?;
        let rows = match rows {
            Some(r) => index(&r, "rows")?,
            None => idx.clone(),
        };
        let steps = kernel_steps(steps, &simulator.sim)?;
        let threads = kernel_threads(threads)?;
        check_values(
            epsilons.len() as u128 * rows.len() as u128 * idx.len() as u128,
            "epsilons",
        )?;
        let sim = simulator.sim.clone();
        drop(simulator);
        let mats = py.detach(|| monodromy_rows(&sim, &idx, &rows, &epsilons, steps, threads))?;
        let flat: Vec<f64> = mats.into_iter().flatten().collect();
        PyArray1::from_vec(py, flat).reshape([epsilons.len(), rows.len(), idx.len()])
    })
}

/// Instantaneous Jacobians along one wingbeat of the orbit `simulator` sits on, at each of
/// its `steps` RK4 sample instants (default: one wingbeat), per wingbeat in table N units
/// (states u v w p q r roll pitch yaw X Y Z): `∂f/∂x` by central differences of
/// `state_epsilon` with the displacement frozen, and `∂f/∂a` of each action from
/// `actions[i] = (plus, minus)`, the kinematics targets `(frequency_hz, right, left)` of
/// ±`action_epsilon` of action i; `nominal` is the zero action's (required with actions).
/// Or `config`, a JSON `EnvConfig`: the action columns of its `action_set` and
/// `action_ranges` as the env maps them, about the unmodified kinematics at `frequency_hz`
/// (default: the simulator model's frequency; `abdomen` columns for the abdomen set).
/// Columns run on a pool of `threads` threads (default: the CPUs available), GIL released.
/// Returns `(J, JB, mean)`: `(steps, 12, 12)`, `(steps, 12, m)` and the orbit's mean
/// derivative `(12,)`.
#[pyfunction]
#[pyo3(signature = (simulator, state_epsilon, action_epsilon, actions = Vec::new(),
                    nominal = None, steps = None, threads = None, abdomen = Vec::new(),
                    config = None, frequency_hz = None))]
#[allow(clippy::too_many_arguments, clippy::type_complexity)]
pub(super) fn orbit_jacobians<'py>(
    py: Python<'py>,
    simulator: PyRef<'py, PySimulator>,
    state_epsilon: f64,
    action_epsilon: f64,
    actions: Vec<(PyTarget<'py>, PyTarget<'py>)>,
    nominal: Option<PyTarget<'py>>,
    steps: Option<&Bound<'py, PyAny>>,
    threads: Option<&Bound<'py, PyAny>>,
    abdomen: Vec<((f64, f64), (f64, f64))>,
    config: Option<&str>,
    frequency_hz: Option<f64>,
) -> PyResult<(
    Bound<'py, numpy::PyArray3<f64>>,
    Bound<'py, numpy::PyArray3<f64>>,
    Bound<'py, PyArray1<f64>>,
)> {
    guard(|| {
        use crate::analysis::sensitivity::{orbit_jacobians, N_LINEAR};
        use crate::env::action_columns;
        let steps = kernel_steps(steps, &simulator.sim)?;
        let threads = kernel_threads(threads)?;
        let mut targets = actions
            .iter()
            .map(|(p, m)| Ok((kinematics_target(p)?, kinematics_target(m)?)))
            .collect::<PyResult<Vec<_>>>()?;
        let mut nominal = nominal.as_ref().map(kinematics_target).transpose()?;
        let abdomen_target =
            |(pitch_rad, yaw_rad): (f64, f64)| AbdomenTarget { pitch_rad, yaw_rad };
        let mut abdomen: Vec<_> = abdomen
            .into_iter()
            .map(|(p, m)| (abdomen_target(p), abdomen_target(m)))
            .collect();
        if let Some(json) = config {
            // the env's own action columns: its action set and ranges about the nominal
            // (unmodified) kinematics at frequency_hz (default: the simulator's model's)
            if !targets.is_empty() || !abdomen.is_empty() || nominal.is_some() {
                return Err(argument_error(
                    "config",
                    "gives the action columns: pass it without actions, nominal or abdomen".into(),
                ));
            }
            let cfg = crate::env::EnvConfig::from_json(json)?;
            let f = frequency_hz.unwrap_or(simulator.sim.model().config().kinematics.frequency_hz);
            if !(f.is_finite() && f > 0.0) {
                return Err(argument_error(
                    "frequency_hz",
                    format!("must be finite and > 0, got {f}"),
                ));
            }
            let n = KinematicsTarget::nominal(f);
            (targets, abdomen) =
                action_columns(cfg.action_set, &cfg.action_ranges, n, action_epsilon);
            nominal = Some(n);
        } else if frequency_hz.is_some() {
            return Err(argument_error(
                "frequency_hz",
                "only with config (the action set's nominal frequency)".into(),
            ));
        }
        let columns = N_LINEAR as u128 + targets.len() as u128 + 2 * abdomen.len() as u128;
        check_values(u128::from(steps) * N_LINEAR as u128 * columns, "steps")?;
        let steps = steps as usize; // at most 100 wingbeats of a u32 step count
        let sim = simulator.sim.clone();
        drop(simulator);
        let r = py.detach(|| {
            orbit_jacobians(
                &sim,
                steps,
                &targets,
                &abdomen,
                nominal,
                state_epsilon,
                action_epsilon,
                threads,
            )
        })?;
        let j = PyArray1::from_vec(py, r.state).reshape([steps, N_LINEAR, N_LINEAR])?;
        let jb = PyArray1::from_vec(py, r.action).reshape([steps, N_LINEAR, r.actions])?;
        Ok((j, jb, PyArray1::from_slice(py, &r.mean_derivative)))
    })
}
