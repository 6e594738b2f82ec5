//! The `Simulator` class: one physics simulator, its state, stepping and diagnostics.

use super::args::{f64_arg, float_array, modifiers, number_arg, u64_arg, vec3, vec3_arg};
use super::errors::argument_error;
use super::guard::{guard, Guard};
use super::interrupt::run_interruptible;
use crate::config::ModelConfig;
use crate::disturbance::{ForcePulse, StudyDisturbance};
use crate::dynamics::{Constraint, Dof};
use crate::error::CoreError;
use crate::kinematics::KinematicsTarget;
use crate::sim::{Simulator, MAX_STEPS_PER_CALL};
use crate::state::STATE_LEN;
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::{IntoPyDict, PyDict};

/// The physics simulator: model + wing kinematics + wind + pulses + state, advanced by
/// fixed RK4 steps. Configuration is a `ModelConfig`: a dict or a JSON object, the form
/// `BatchEnv` takes for its `model` section (a TOML document is still read); SI units.
#[pyclass(name = "Simulator", module = "hawkmoth_gym._core")]
pub struct PySimulator {
    pub(super) sim: Simulator,
    guard: Guard,
}

/// A `ModelConfig` from a JSON object (unknown keys are errors, missing ones defaults),
/// validated: the parser of `BatchEnv`'s `model` section.
fn model_from_json(text: &str) -> Result<ModelConfig, CoreError> {
    let cfg: ModelConfig =
        serde_path_to_error::deserialize(&mut serde_json::Deserializer::from_str(text))
            .map_err(CoreError::from_path_error)?;
    cfg.validate()?;
    Ok(cfg)
}

/// The `ModelConfig` of the Python value `config`: None (the default), a dict (as JSON), a
/// JSON object text, or a TOML document text.
fn model_config(py: Python<'_>, config: Option<&Bound<'_, PyAny>>) -> PyResult<ModelConfig> {
    let Some(obj) = config.filter(|c| !c.is_none()) else {
        return Ok(ModelConfig::default());
    };
    if obj.is_instance_of::<PyDict>() {
        let dumps = py.import("json")?.getattr("dumps")?;
        let kwargs = PyDict::new(py);
        kwargs.set_item("allow_nan", false)?;
        let text: String = dumps
            .call((obj,), Some(&kwargs))
            .map_err(|e| argument_error("config", format!("not a JSON document: {e}")))?
            .extract()?;
        return Ok(model_from_json(&text)?);
    }
    let text: String = obj.extract().map_err(|_| {
        argument_error(
            "config",
            format!(
                "expected a dict, a JSON object or a TOML document, got {}",
                super::args::type_name(obj)
            ),
        )
    })?;
    if text.trim_start().starts_with('{') {
        Ok(model_from_json(&text)?)
    } else {
        Ok(ModelConfig::from_toml_str(&text)?)
    }
}

#[pymethods]
impl PySimulator {
    /// A simulator of the configuration `config` (a dict or a JSON object; a TOML
    /// document text is read too; default: the study's hawkmoth).
    #[new]
    #[pyo3(signature = (config = None))]
    fn new(py: Python<'_>, config: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        guard(|| {
            let cfg = model_config(py, config)?;
            Ok(PySimulator {
                sim: Simulator::new(&cfg)?,
                guard: Guard::default(),
            })
        })
    }

    /// The default configuration as TOML.
    #[staticmethod]
    fn default_config() -> PyResult<String> {
        guard(|| Ok(ModelConfig::default().to_toml_string()?))
    }

    /// A TOML document of the JSON object `document` (a partial `ModelConfig`, e.g. a
    /// preset; not validated), written by the `toml` library: the file form of the dict
    /// form. ConfigError naming `document` if it is not an object of tables, arrays and
    /// scalars (null has no TOML form).
    #[staticmethod]
    fn toml_document(document: &str) -> PyResult<String> {
        guard(|| {
            let table: toml::Table = serde_json::from_str(document)
                .map_err(|e| argument_error("document", format!("not a TOML table: {e}")))?;
            toml::to_string(&table)
                .map_err(|e| argument_error("document", format!("no TOML form: {e}")))
        })
    }

    /// This simulator's configuration as TOML (for files; `config_json` for the dict form).
    fn config(&self) -> PyResult<String> {
        self.guard
            .run(|| Ok(self.sim.model().config().to_toml_string()?))
    }

    /// This simulator's configuration as a JSON object (every default filled in): what
    /// `Simulator(json.loads(...))` and `BatchEnv`'s `model` section take.
    fn config_json(&self) -> PyResult<String> {
        self.guard.run(|| {
            serde_json::to_string(self.sim.model().config())
                .map_err(|e| PyErr::from(CoreError::Parse(e.to_string())))
        })
    }

    /// Nondimensional units of table N (SI values of U, U/c̄, R, W, W c̄, T, c̄).
    fn units<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        self.guard.run(|| {
            let u = self.sim.model().units();
            [
                ("velocity_mps", u.velocity_mps),
                ("angular_velocity_radps", u.angular_velocity_radps),
                ("length_m", u.length_m),
                ("force_n", u.force_n),
                ("moment_nm", u.moment_nm),
                ("time_s", u.time_s),
                ("mean_chord_m", u.mean_chord_m),
            ]
            .into_py_dict(py)
        })
    }

    /// Time, s.
    #[getter]
    fn time(&self) -> PyResult<f64> {
        self.guard.run(|| Ok(self.sim.time()))
    }

    /// RK4 step, s (the mean step on the reversal grid).
    #[getter]
    fn dt(&self) -> PyResult<f64> {
        self.guard.run(|| Ok(self.sim.dt()))
    }

    /// RK4 steps per wingbeat.
    #[getter]
    fn steps_per_wingbeat(&self) -> PyResult<u32> {
        self.guard.run(|| Ok(self.sim.steps_per_wingbeat()))
    }

    /// State `[X, Y, Z, qw, qx, qy, qz, u, v, w, p, q, r]` (m, body→inertial quaternion,
    /// m/s, rad/s) as a new float64 array.
    #[getter]
    fn state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        self.guard
            .run(|| Ok(PyArray1::from_slice(py, &self.sim.state().to_array())))
    }

    /// Sets the state (13 finite values; the quaternion is normalised). Raises
    /// InvalidStateError naming the component for a non-finite value, a quaternion that
    /// cannot be normalised, or a speed / position beyond any flight (the bounds a step
    /// enforces); the state is unchanged then.
    #[setter]
    fn set_state(&mut self, value: &Bound<'_, PyAny>) -> PyResult<()> {
        self.guard.run(|| {
            let (v, shape) = float_array(value, "state", false)?;
            if shape != [STATE_LEN] {
                return Err(CoreError::InvalidState {
                    field: "state".into(),
                    reason: format!("expected shape ({STATE_LEN},), got {shape:?}"),
                }
                .into());
            }
            let mut y = [0.0; STATE_LEN];
            y.copy_from_slice(&v);
            Ok(self.sim.set_state_vector(&y)?)
        })
    }

    /// Advances `n` RK4 steps (`0 <= n <= MAX_STEPS_PER_CALL`), the GIL released; Ctrl-C
    /// stops it within milliseconds (after a whole step, the steps taken kept). A
    /// divergence raises SimulationDivergedError and keeps the last finite state.
    #[pyo3(signature = (n = None))]
    fn step(&mut self, py: Python<'_>, n: Option<&Bound<'_, PyAny>>) -> PyResult<()> {
        self.guard.run(|| {
            let n = match n {
                Some(obj) => u64_arg(obj, "n")?,
                None => 1,
            };
            if n > MAX_STEPS_PER_CALL {
                return Err(argument_error(
                    "n",
                    format!(
                        "must be <= {MAX_STEPS_PER_CALL} steps per call (loop for longer \
                         runs), got {n}"
                    ),
                ));
            }
            let sim = &mut self.sim;
            run_interruptible(py, n, || sim.step())
        })
    }

    /// Advances `n` RK4 steps (`0 <= n <= 10_000_000`) in one call, the GIL released, and
    /// returns what `record` names (any of `"time"` (s), `"state"` (13, as `state`) and
    /// `"wing_angles"` (`[right, left]` × (φ, θ, α), rad)) at the start and after every
    /// step, as arrays of `steps + 1` rows, with `steps` (the steps taken) and
    /// `diverged_s`: `None`, or the time of a divergence, where the run stops (the rows end
    /// at the last finite state, which the simulator keeps). The same numbers, bit for
    /// bit, as `step(1)` in a loop reading each quantity.
    #[pyo3(signature = (n, record = vec!["state".to_string()]))]
    fn trajectory<'py>(
        &mut self,
        py: Python<'py>,
        n: &Bound<'py, PyAny>,
        record: Vec<String>,
    ) -> PyResult<Bound<'py, PyDict>> {
        self.guard.run(|| {
            let n = u64_arg(n, "n")?;
            super::trajectory::trajectory(py, &mut self.sim, n, &record)
        })
    }

    /// Advances by `duration_s` (whole steps, at most `MAX_STEPS_PER_CALL`); as `step`.
    fn run_for(&mut self, py: Python<'_>, duration_s: &Bound<'_, PyAny>) -> PyResult<()> {
        self.guard.run(|| {
            let d = f64_arg(duration_s, "duration_s")?;
            let n = self.sim.steps_for(d)?;
            let sim = &mut self.sim;
            run_interruptible(py, n, || sim.step())
        })
    }

    /// Blends to new kinematic parameters over `duration_s` (default 0): `frequency_hz`
    /// and, per wing (`right`, `left`), dicts of `stroke_offset_rad`, `stroke_scale`,
    /// `deviation_offset_rad`, `deviation_scale`, `feathering_offset_rad`, `feathering_scale`.
    #[pyo3(signature = (frequency_hz, right = None, left = None, duration_s = None))]
    fn blend_kinematics(
        &mut self,
        frequency_hz: &Bound<'_, PyAny>,
        right: Option<&Bound<'_, PyAny>>,
        left: Option<&Bound<'_, PyAny>>,
        duration_s: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<()> {
        self.guard.run(|| {
            let duration_s = match duration_s {
                Some(d) => number_arg(d, "duration_s")?,
                None => 0.0,
            };
            let target = KinematicsTarget {
                frequency_hz: number_arg(frequency_hz, "frequency_hz")?,
                right: modifiers(right, "right")?,
                left: modifiers(left, "left")?,
            };
            Ok(self.sim.blend_kinematics(target, duration_s)?)
        })
    }

    /// Schedules one of the study's six disturbance pulses (`"longitudinal_1"` …) at
    /// `start_s` (finite, s), one wingbeat long.
    fn add_study_disturbance(&mut self, name: &str, start_s: &Bound<'_, PyAny>) -> PyResult<()> {
        self.guard.run(|| {
            let start_s = f64_arg(start_s, "start_s")?;
            let mode = StudyDisturbance::from_name(name)?;
            let m = self.sim.model();
            let pulse = mode.pulse(
                start_s,
                1.0 / m.config().kinematics.frequency_hz,
                m.weight(),
                m.units().mean_chord_m,
            );
            pulse.validate("pulse")?;
            self.sim.add_pulse(pulse);
            Ok(())
        })
    }

    /// Schedules a force/moment pulse (body axes, N and N·m; cubic smooth-step shape).
    fn add_pulse(
        &mut self,
        start_s: &Bound<'_, PyAny>,
        duration_s: &Bound<'_, PyAny>,
        force_body_n: &Bound<'_, PyAny>,
        moment_body_nm: &Bound<'_, PyAny>,
    ) -> PyResult<()> {
        self.guard.run(|| {
            let pulse = ForcePulse {
                start_s: number_arg(start_s, "pulse.start_s")?,
                duration_s: number_arg(duration_s, "pulse.duration_s")?,
                force_body_n: vec3_arg(force_body_n, "pulse.force_body_n")?.into(),
                moment_body_nm: vec3_arg(moment_body_nm, "pulse.moment_body_nm")?.into(),
            };
            pulse.validate("pulse")?;
            self.sim.add_pulse(pulse);
            Ok(())
        })
    }

    /// Removes every scheduled pulse.
    fn clear_pulses(&mut self) -> PyResult<()> {
        self.guard.run(|| {
            self.sim.clear_pulses();
            Ok(())
        })
    }

    /// Frees one stroke-plane DOF (`"u" "v" "w" "p" "q" "r"`) and holds the other five, or
    /// returns to free flight with `None`.
    #[pyo3(signature = (dof = None))]
    fn set_constraint(&mut self, dof: Option<&str>) -> PyResult<()> {
        self.guard.run(|| {
            let c = match dof {
                None => Constraint::Free,
                Some(name) => Constraint::SingleDof(Dof::from_name(name)?),
            };
            self.sim.set_constraint(c);
            Ok(())
        })
    }

    /// Unit axis (body axes) of a stroke-plane DOF.
    fn dof_axis(&self, dof: &str) -> PyResult<[f64; 3]> {
        self.guard
            .run(|| Ok(vec3(&self.sim.model().dof_axis(Dof::from_name(dof)?))))
    }

    /// Diagnostics at the current instant: time, wing angles/rates/accelerations, aero
    /// force and moment (body axes, about the body CM), system momentum and energy, Euler
    /// angles (rad), the state derivative.
    fn diagnostics<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        self.guard.run(|| diagnostics_dict(py, &self.sim))
    }

    /// Total mass, kg.
    #[getter]
    fn total_mass_kg(&self) -> PyResult<f64> {
        self.guard.run(|| Ok(self.sim.model().total_mass()))
    }

    /// Panics inside this object (test hook of the panic guard): raises InternalError, and
    /// every later call on this object raises InternalError too.
    fn _debug_panic(&self) -> PyResult<()> {
        self.guard.debug_panic("Simulator")
    }

    fn __deepcopy__(&self, _memo: &Bound<'_, PyAny>) -> PyResult<Self> {
        self.guard.run(|| {
            Ok(PySimulator {
                sim: self.sim.clone(),
                guard: Guard::default(),
            })
        })
    }
}

/// [`PySimulator::diagnostics`] as a dict.
pub(super) fn diagnostics_dict<'py>(
    py: Python<'py>,
    sim: &Simulator,
) -> PyResult<Bound<'py, PyDict>> {
    let d = sim.diagnostics();
    let out = PyDict::new(py);
    out.set_item("time_s", d.time_s)?;
    for (k, name) in ["right", "left"].iter().enumerate() {
        let w = &d.wing_angles[k];
        out.set_item(format!("{name}_angles_rad"), w.angle)?;
        out.set_item(format!("{name}_rates_radps"), w.rate)?;
        out.set_item(format!("{name}_accelerations_radps2"), w.accel)?;
    }
    out.set_item("aero_force_body_n", vec3(&d.aero.force))?;
    out.set_item("aero_moment_body_nm", vec3(&d.aero.moment))?;
    out.set_item("external_force_body_n", vec3(&d.external_force))?;
    out.set_item("external_moment_body_nm", vec3(&d.external_moment))?;
    out.set_item("wind_inertial_mps", vec3(&d.wind))?;
    out.set_item("linear_momentum", vec3(&d.momentum.linear_momentum))?;
    out.set_item("angular_momentum", vec3(&d.momentum.angular_momentum))?;
    out.set_item("kinetic_energy_j", d.momentum.kinetic_energy)?;
    out.set_item("potential_energy_j", d.momentum.potential_energy)?;
    out.set_item("system_cm_m", vec3(&d.momentum.system_cm))?;
    out.set_item(
        "euler_321_rad",
        [d.euler_rad.0, d.euler_rad.1, d.euler_rad.2],
    )?;
    out.set_item(
        "state_derivative",
        PyArray1::from_slice(py, &d.state_derivative.to_array()),
    )?;
    Ok(out)
}
