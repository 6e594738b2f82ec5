//! The exception hierarchy of `hawkmoth_gym._core` (see the module docs of
//! [`crate::python`]) and the one conversion of a [`CoreError`] into a Python exception.

use super::MODULE;
use crate::error::CoreError;
use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyIndexError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyDict, PyTuple, PyType};

create_exception!(
    hawkmoth_gym._core,
    HawkmothError,
    PyException,
    "Root of every exception raised by hawkmoth_gym."
);

/// The builtin exception a subclass derives from besides [`HawkmothError`].
#[derive(Clone, Copy)]
pub(super) enum Builtin {
    Value,
    Runtime,
    Index,
}

/// One exception subclass of [`HawkmothError`], created on first use.
pub(super) struct SubError {
    pub(super) name: &'static str,
    builtin: Builtin,
    doc: &'static str,
    /// Attributes that instances raised from Rust carry; `None` on the class.
    attrs: &'static [&'static str],
    cell: PyOnceLock<Py<PyType>>,
}

impl SubError {
    const fn new(
        name: &'static str,
        builtin: Builtin,
        doc: &'static str,
        attrs: &'static [&'static str],
    ) -> Self {
        SubError {
            name,
            builtin,
            doc,
            attrs,
            cell: PyOnceLock::new(),
        }
    }

    /// The class object, created on the first call in this interpreter.
    pub(super) fn type_object<'py>(
        &'static self,
        py: Python<'py>,
    ) -> PyResult<&'py Bound<'py, PyType>> {
        let ty = self.cell.get_or_try_init(py, || -> PyResult<Py<PyType>> {
            let builtin = match self.builtin {
                Builtin::Value => py.get_type::<PyValueError>(),
                Builtin::Runtime => py.get_type::<PyRuntimeError>(),
                Builtin::Index => py.get_type::<PyIndexError>(),
            };
            let bases = PyTuple::new(py, [py.get_type::<HawkmothError>(), builtin])?;
            let namespace = PyDict::new(py);
            namespace.set_item("__module__", MODULE)?;
            namespace.set_item("__doc__", self.doc)?;
            for attr in self.attrs {
                namespace.set_item(*attr, py.None())?;
            }
            let class = py
                .get_type::<PyType>()
                .call1((self.name, bases, namespace))?;
            Ok(class.cast_into::<PyType>()?.unbind())
        })?;
        Ok(ty.bind(py))
    }
}

pub(super) static CONFIG_ERROR: SubError = SubError::new(
    "ConfigError",
    Builtin::Value,
    "A configuration value or document is invalid; `field` names the offending key.",
    &["field", "reason"],
);
pub(super) static INVALID_ACTION_ERROR: SubError = SubError::new(
    "InvalidActionError",
    Builtin::Value,
    "An action or control input is invalid (non-finite, wrong length, out of range).",
    &["field", "reason"],
);
pub(super) static INVALID_STATE_ERROR: SubError = SubError::new(
    "InvalidStateError",
    Builtin::Value,
    "A state vector given to the simulator is invalid (wrong length, non-finite, ...).",
    &["field", "reason"],
);
pub(super) static SIMULATION_DIVERGED_ERROR: SubError = SubError::new(
    "SimulationDivergedError",
    Builtin::Runtime,
    "The simulation produced a non-finite state and was stopped; `time_s` is when, in s.",
    &["time_s", "reason"],
);
pub(super) static NOT_CONVERGED_ERROR: SubError = SubError::new(
    "NotConvergedError",
    Builtin::Runtime,
    "An iterative analysis (trim, Floquet, ...) did not converge; `analysis` names it.",
    &["analysis", "reason"],
);

pub(super) static INVALID_INDEX_ERROR: SubError = SubError::new(
    "InvalidIndexError",
    Builtin::Index,
    "An environment index is out of range (or not a non-negative integer); `field` names \
     the argument.",
    &["field", "reason"],
);
pub(super) static ENV_CLOSED_ERROR: SubError = SubError::new(
    "EnvClosedError",
    Builtin::Runtime,
    "The environment was closed: `step`, `reset` and the disturbance setters refuse to run.",
    &["reason"],
);
pub(super) static INTERNAL_ERROR: SubError = SubError::new(
    "InternalError",
    Builtin::Runtime,
    "A bug inside hawkmoth_gym's Rust core (a caught panic; please report it with the \
     message). The object it happened in refuses further calls: build a new one.",
    &["reason"],
);

/// Every subclass, in the order the module lists them.
pub(super) static SUB_ERRORS: [&SubError; 8] = [
    &CONFIG_ERROR,
    &INVALID_ACTION_ERROR,
    &INVALID_STATE_ERROR,
    &INVALID_INDEX_ERROR,
    &SIMULATION_DIVERGED_ERROR,
    &NOT_CONVERGED_ERROR,
    &ENV_CLOSED_ERROR,
    &INTERNAL_ERROR,
];

/// An instance of `class` with `message` and the attributes `attrs` (string values).
pub(super) fn raise_new(
    py: Python<'_>,
    class: &'static SubError,
    message: &str,
    attrs: &[(&str, &str)],
) -> PyErr {
    let build = || -> PyResult<PyErr> {
        let instance = class.type_object(py)?.call1((message,))?;
        for (name, value) in attrs {
            instance.setattr(*name, *value)?;
        }
        Ok(PyErr::from_value(instance))
    };
    build().unwrap_or_else(|e| e)
}

/// `class(message)` with its attributes, built under the GIL.
pub(super) fn py_error(class: &'static SubError, message: String, attrs: &[(&str, &str)]) -> PyErr {
    Python::attach(|py| raise_new(py, class, &message, attrs))
}

/// A [`ConfigError`](CONFIG_ERROR) naming the call argument `field`.
pub(super) fn argument_error(field: &str, reason: String) -> PyErr {
    CoreError::Config {
        field: field.into(),
        reason,
    }
    .into()
}

/// An [`InvalidIndexError`](INVALID_INDEX_ERROR) naming the argument `field`.
pub(super) fn index_error(field: &str, reason: String) -> PyErr {
    py_error(
        &INVALID_INDEX_ERROR,
        format!("invalid index `{field}`: {reason}"),
        &[("field", field), ("reason", &reason)],
    )
}

/// Builds the Python exception for `err`: the matching class, the message of its
/// `Display`, and its fields as attributes (`field`, `reason`, `time_s`, `analysis`).
pub(super) fn core_error_to_pyerr(py: Python<'_>, err: CoreError) -> PyResult<PyErr> {
    let message = err.to_string();
    let (class, attrs): (&SubError, Vec<(&str, Py<PyAny>)>) = match err {
        CoreError::Config { field, reason } => (
            &CONFIG_ERROR,
            vec![
                ("field", field.into_pyobject(py)?.into_any().unbind()),
                ("reason", reason.into_pyobject(py)?.into_any().unbind()),
            ],
        ),
        CoreError::Parse(reason) => (
            &CONFIG_ERROR,
            vec![("reason", reason.into_pyobject(py)?.into_any().unbind())],
        ),
        CoreError::InvalidAction { field, reason } => (
            &INVALID_ACTION_ERROR,
            vec![
                ("field", field.into_pyobject(py)?.into_any().unbind()),
                ("reason", reason.into_pyobject(py)?.into_any().unbind()),
            ],
        ),
        CoreError::InvalidState { field, reason } => (
            &INVALID_STATE_ERROR,
            vec![
                ("field", field.into_pyobject(py)?.into_any().unbind()),
                ("reason", reason.into_pyobject(py)?.into_any().unbind()),
            ],
        ),
        CoreError::Diverged { time_s, reason } => (
            &SIMULATION_DIVERGED_ERROR,
            vec![
                ("time_s", time_s.into_pyobject(py)?.into_any().unbind()),
                ("reason", reason.into_pyobject(py)?.into_any().unbind()),
            ],
        ),
        CoreError::NotConverged { analysis, reason } => (
            &NOT_CONVERGED_ERROR,
            vec![
                ("analysis", analysis.into_pyobject(py)?.into_any().unbind()),
                ("reason", reason.into_pyobject(py)?.into_any().unbind()),
            ],
        ),
    };
    let instance = class.type_object(py)?.call1((message,))?;
    for (name, value) in attrs {
        instance.setattr(name, value)?;
    }
    Ok(PyErr::from_value(instance))
}

impl From<CoreError> for PyErr {
    fn from(err: CoreError) -> PyErr {
        Python::attach(|py| core_error_to_pyerr(py, err).unwrap_or_else(|e| e))
    }
}
