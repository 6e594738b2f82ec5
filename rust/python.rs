//! The Python binding layer, compiled only with the `python` cargo feature: the extension
//! module `hawkmoth_gym._core`. No other module of the crate sees a pyo3 type.
//!
//! Errors cross the boundary through one conversion, [`From<CoreError> for PyErr`], onto
//! the exception hierarchy defined here (re-exported by `hawkmoth_gym`):
//!
//! ```text
//! HawkmothError(Exception)
//! ├── ConfigError(HawkmothError, ValueError)              CoreError::Config, CoreError::Parse
//! ├── InvalidActionError(HawkmothError, ValueError)       CoreError::InvalidAction
//! ├── InvalidStateError(HawkmothError, ValueError)        CoreError::InvalidState
//! ├── SimulationDivergedError(HawkmothError, RuntimeError) CoreError::Diverged
//! └── NotConvergedError(HawkmothError, RuntimeError)      CoreError::NotConverged
//! ```
//!
//! `create_exception!` gives a class a single base, so the root is made with it and the
//! five subclasses, which also derive from a builtin exception, are made once per
//! interpreter by calling `type(name, bases, namespace)`.

use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyDict, PyTuple, PyType};

use crate::error::CoreError;

/// Name of the extension module, as Python sees it (`__module__` of its classes).
const MODULE: &str = "hawkmoth_gym._core";

create_exception!(
    hawkmoth_gym._core,
    HawkmothError,
    PyException,
    "Root of every exception raised by hawkmoth_gym."
);

/// The builtin exception a subclass derives from besides [`HawkmothError`].
#[derive(Clone, Copy)]
enum Builtin {
    Value,
    Runtime,
}

/// One exception subclass of [`HawkmothError`], created on first use.
struct SubError {
    name: &'static str,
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
    fn type_object<'py>(&'static self, py: Python<'py>) -> PyResult<&'py Bound<'py, PyType>> {
        let ty = self.cell.get_or_try_init(py, || -> PyResult<Py<PyType>> {
            let builtin = match self.builtin {
                Builtin::Value => py.get_type::<PyValueError>(),
                Builtin::Runtime => py.get_type::<PyRuntimeError>(),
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

static CONFIG_ERROR: SubError = SubError::new(
    "ConfigError",
    Builtin::Value,
    "A configuration value or document is invalid; `field` names the offending key.",
    &["field", "reason"],
);
static INVALID_ACTION_ERROR: SubError = SubError::new(
    "InvalidActionError",
    Builtin::Value,
    "An action or control input is invalid (non-finite, wrong length, out of range).",
    &["field", "reason"],
);
static INVALID_STATE_ERROR: SubError = SubError::new(
    "InvalidStateError",
    Builtin::Value,
    "A state vector given to the simulator is invalid (wrong length, non-finite, ...).",
    &["field", "reason"],
);
static SIMULATION_DIVERGED_ERROR: SubError = SubError::new(
    "SimulationDivergedError",
    Builtin::Runtime,
    "The simulation produced a non-finite state and was stopped; `time_s` is when, in s.",
    &["time_s", "reason"],
);
static NOT_CONVERGED_ERROR: SubError = SubError::new(
    "NotConvergedError",
    Builtin::Runtime,
    "An iterative analysis (trim, Floquet, ...) did not converge; `analysis` names it.",
    &["analysis", "reason"],
);

/// Every subclass, in the order the module lists them.
static SUB_ERRORS: [&SubError; 5] = [
    &CONFIG_ERROR,
    &INVALID_ACTION_ERROR,
    &INVALID_STATE_ERROR,
    &SIMULATION_DIVERGED_ERROR,
    &NOT_CONVERGED_ERROR,
];

/// Builds the Python exception for `err`: the matching class, the message of its
/// `Display`, and its fields as attributes (`field`, `reason`, `time_s`, `analysis`).
fn core_error_to_pyerr(py: Python<'_>, err: CoreError) -> PyResult<PyErr> {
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

/// Raises `err` as its Python exception; test hook for the error mapping (takes the
/// variant name and its fields, e.g. `_raise_core_error("Config", "wing.mass_mg", "< 0")`).
#[pyfunction]
#[pyo3(signature = (variant, a = String::new(), b = String::new(), time_s = 0.0))]
fn _raise_core_error(variant: &str, a: String, b: String, time_s: f64) -> PyResult<()> {
    let err = match variant {
        "Config" => CoreError::Config {
            field: a,
            reason: b,
        },
        "Parse" => CoreError::Parse(a),
        "InvalidAction" => CoreError::InvalidAction {
            field: a,
            reason: b,
        },
        "InvalidState" => CoreError::InvalidState {
            field: a,
            reason: b,
        },
        "Diverged" => CoreError::Diverged { time_s, reason: a },
        "NotConverged" => CoreError::NotConverged {
            analysis: a,
            reason: b,
        },
        other => {
            return Err(PyValueError::new_err(format!(
                "unknown CoreError variant {other:?}"
            )))
        }
    };
    Err(err.into())
}

/// The extension module `hawkmoth_gym._core`.
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("HawkmothError", py.get_type::<HawkmothError>())?;
    for sub in SUB_ERRORS {
        m.add(sub.name, sub.type_object(py)?)?;
    }
    m.add_function(wrap_pyfunction!(_raise_core_error, m)?)?;
    Ok(())
}
