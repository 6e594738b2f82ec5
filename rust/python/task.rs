//! The task as the core defines it, for Python to read instead of keeping copies: the
//! termination reasons, the action mapping (names, ranges, what each action drives), the
//! control period and the limits of the configuration.

use super::guard::guard;
use crate::env::{
    ActionRanges, ActionSet, EnvConfig, TerminationReason, MAX_ACTION_DIM, MAX_FLOWER_AMPLITUDE_R,
    MAX_FLOWER_FREQUENCY_HZ, MAX_FLOWER_SAMPLES,
};
use crate::error::CoreError;
use crate::kinematics::{KinematicsTarget, WingModifiers};
use pyo3::prelude::*;
use pyo3::types::{IntoPyDict, PyDict, PyTuple};

/// The termination reasons in code order: `info["termination_reason"]` of `BatchEnv.step`
/// holds indices into this tuple (uint8).
pub(super) fn termination_reasons<'py>(py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
    PyTuple::new(py, TerminationReason::ALL.map(|r| r.name()))
}

/// The configuration limits the core enforces (`_core.LIMITS`): `max_flower_samples`,
/// `max_flower_frequency_hz`, `max_flower_amplitude_r`, `max_action_dim`.
pub(super) fn limits<'py>(py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("max_flower_samples", MAX_FLOWER_SAMPLES)?;
    d.set_item("max_flower_frequency_hz", MAX_FLOWER_FREQUENCY_HZ)?;
    d.set_item("max_flower_amplitude_r", MAX_FLOWER_AMPLITUDE_R)?;
    d.set_item("max_action_dim", MAX_ACTION_DIM)?;
    Ok(d)
}

/// The action mapping of `set` with `ranges`: one dict per action, in order, with `name`,
/// `range_field` (the `action_ranges` key that scales it), `range` (an action of ±1 moves
/// the parameter by ± this), `default_range` and `unit` (`fraction` of the nominal value,
/// or `deg`).
fn action_table<'py>(
    py: Python<'py>,
    set: ActionSet,
    ranges: &ActionRanges,
) -> PyResult<Vec<Bound<'py, PyDict>>> {
    let defaults = ActionRanges::default();
    set.components()
        .into_iter()
        .map(|c| {
            let d = PyDict::new(py);
            d.set_item("name", c.name)?;
            d.set_item("range_field", c.range_field)?;
            d.set_item("range", ranges.get(c.range_field))?;
            d.set_item("default_range", defaults.get(c.range_field))?;
            d.set_item("unit", c.unit)?;
            Ok(d)
        })
        .collect()
}

/// What an env of the JSON `EnvConfig` `config` does, read from the core: `action_set`,
/// `action_names`, `actions` (the mapping: per action `name`, `range_field`, `range`,
/// `default_range`, `unit`), `obs_names`, `steps_per_wingbeat`, `steps_per_control`,
/// `control_period_wingbeats` (control period in nominal wingbeats),
/// `max_control_steps` (of a full episode), `termination` (`max_tilt_deg`,
/// `max_position_error_r`, `max_wingbeats`) and `termination_reasons`. ConfigError for
/// an invalid configuration. A cruise configuration adds `cruise_trim`: the trim
/// `variables` and `free_pitch` the core trims the schedule's speeds with.
#[pyfunction]
pub(super) fn task_spec<'py>(py: Python<'py>, config: &str) -> PyResult<Bound<'py, PyDict>> {
    guard(|| {
        let cfg = EnvConfig::from_json(config)?;
        let d = PyDict::new(py);
        d.set_item("action_set", cfg.action_set.config_name())?;
        d.set_item("action_names", cfg.action_set.names().to_vec())?;
        d.set_item(
            "actions",
            action_table(py, cfg.action_set, &cfg.action_ranges)?,
        )?;
        d.set_item("obs_names", cfg.obs_names())?;
        d.set_item(
            "steps_per_wingbeat",
            cfg.model.integration.steps_per_wingbeat,
        )?;
        d.set_item("steps_per_control", cfg.steps_per_control())?;
        d.set_item("control_period_wingbeats", cfg.control_period_wingbeats())?;
        d.set_item("max_control_steps", cfg.max_control_steps())?;
        let t = PyDict::new(py);
        t.set_item("max_tilt_deg", cfg.termination.max_tilt_deg)?;
        t.set_item("max_position_error_r", cfg.termination.max_position_error_r)?;
        t.set_item("max_wingbeats", cfg.termination.max_wingbeats)?;
        d.set_item("termination", t)?;
        d.set_item("termination_reasons", termination_reasons(py)?)?;
        if cfg.cruise.is_some() {
            // how the core trims the cruise schedule's speeds (the same options for a
            // controller designed about them)
            let o = crate::env::CruiseConfig::trim_options(0.0, 1);
            let c = PyDict::new(py);
            let names: Vec<&str> = o.variables.iter().map(|v| v.name()).collect();
            c.set_item("variables", names)?;
            c.set_item("free_pitch", o.free_pitch)?;
            d.set_item("cruise_trim", c)?;
        }
        Ok(d)
    })
}

/// `{action set name: the mapping of task_spec's "actions" with the default ranges}` for
/// every action set (names are looked up by set: two sets have 9 actions).
#[pyfunction]
pub(super) fn action_sets<'py>(py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
    guard(|| {
        let d = PyDict::new(py);
        let r = ActionRanges::default();
        for set in ActionSet::ALL {
            d.set_item(set.config_name(), action_table(py, set, &r)?)?;
        }
        Ok(d)
    })
}

fn modifiers_dict<'py>(py: Python<'py>, m: &WingModifiers) -> PyResult<Bound<'py, PyDict>> {
    [
        ("stroke_offset_rad", m.stroke_offset_rad),
        ("stroke_scale", m.stroke_scale),
        ("deviation_offset_rad", m.deviation_offset_rad),
        ("deviation_scale", m.deviation_scale),
        ("feathering_offset_rad", m.feathering_offset_rad),
        ("feathering_scale", m.feathering_scale),
    ]
    .into_py_dict(py)
}

/// What the JSON `EnvConfig` `config`'s action mapping makes of the normalised `action`
/// (each entry clipped to [−1, 1]) about the unmodified kinematics at `frequency_hz`:
/// `(frequency_hz, right, left, abdomen)` — the wing modifiers as dicts (the keys
/// `Simulator.blend_kinematics` takes) and `(pitch_rad, yaw_rad)` of the abdomen relative
/// to the thorax, or `None` for a set without abdomen actions. The function the env's
/// control step applies (`HoverEnv::action_to_target`). InvalidActionError for a wrong
/// length or a non-finite entry.
#[pyfunction]
#[allow(clippy::type_complexity)]
pub(super) fn action_to_kinematics<'py>(
    py: Python<'py>,
    config: &str,
    action: Vec<f64>,
    frequency_hz: f64,
) -> PyResult<(
    f64,
    Bound<'py, PyDict>,
    Bound<'py, PyDict>,
    Option<(f64, f64)>,
)> {
    guard(|| {
        let cfg = EnvConfig::from_json(config)?;
        let set = cfg.action_set;
        check_action(set, &action)?;
        if !(frequency_hz.is_finite() && frequency_hz > 0.0) {
            return Err(CoreError::config(
                "frequency_hz",
                format!("must be finite and > 0, got {frequency_hz}"),
            )
            .into());
        }
        let t = set.target(
            &cfg.action_ranges,
            KinematicsTarget::nominal(frequency_hz),
            &action,
        );
        let abd = set
            .abdomen(&cfg.action_ranges, &action)
            .map(|a| (a.pitch_rad, a.yaw_rad));
        Ok((
            t.frequency_hz,
            modifiers_dict(py, &t.right)?,
            modifiers_dict(py, &t.left)?,
            abd,
        ))
    })
}

/// An action of the right length with finite entries, else InvalidActionError naming it.
pub(super) fn check_action(set: ActionSet, action: &[f64]) -> Result<(), CoreError> {
    if action.len() != set.dim() {
        return Err(CoreError::InvalidAction {
            field: "action".into(),
            reason: format!(
                "expected {} values ({}), got {}",
                set.dim(),
                set.names().join(", "),
                action.len()
            ),
        });
    }
    if let Some(i) = action.iter().position(|v| !v.is_finite()) {
        return Err(CoreError::InvalidAction {
            field: format!("action[{i}] ({})", set.names()[i]),
            reason: format!("must be finite, got {}", action[i]),
        });
    }
    Ok(())
}
