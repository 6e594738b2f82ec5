//! The test hooks of the extension module: `_core._raise_core_error` (the mapping of each
//! core error to its Python exception) and `_core._debug_panic` (a panic inside the guard
//! raises InternalError). Beside, not inside, the two modules they test, so that neither
//! [`super::errors`] nor [`super::guard`] needs the other's hook.

use super::guard::guard;
use crate::error::CoreError;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// Raises `err` as its Python exception; test hook for the error mapping (takes the
/// variant name and its fields, e.g. `_raise_core_error("Config", "wing.mass_mg", "< 0")`).
#[pyfunction]
#[pyo3(signature = (variant, a = String::new(), b = String::new(), time_s = 0.0))]
pub(super) fn _raise_core_error(variant: &str, a: String, b: String, time_s: f64) -> PyResult<()> {
    guard(|| raise_core_error(variant, a, b, time_s))
}

fn raise_core_error(variant: &str, a: String, b: String, time_s: f64) -> PyResult<()> {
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

/// Panics with `message`: the test hook of the panic guard (`_core._debug_panic()` raises
/// InternalError, never `PanicException`).
#[pyfunction]
#[pyo3(signature = (message = "deliberate panic (debug hook)"))]
pub(super) fn _debug_panic(message: &str) -> PyResult<()> {
    guard(|| -> PyResult<()> { panic!("{message}") })
}
