//! The Python binding layer, compiled only with the `python` cargo feature: the extension
//! module `hawkmoth_gym._core`. No other module of the crate sees a pyo3 type.
//!
//! Errors cross the boundary through one conversion, [`From<CoreError> for PyErr`], onto
//! the exception hierarchy of `errors.rs` (re-exported by `hawkmoth_gym`):
//!
//! ```text
//! HawkmothError(Exception)
//! ├── ConfigError(HawkmothError, ValueError)              CoreError::Config, CoreError::Parse,
//! │                                                       and bad call arguments (seeds, n, …)
//! ├── InvalidActionError(HawkmothError, ValueError)       CoreError::InvalidAction
//! ├── InvalidStateError(HawkmothError, ValueError)        CoreError::InvalidState
//! ├── InvalidIndexError(HawkmothError, IndexError)        an environment index out of range
//! ├── SimulationDivergedError(HawkmothError, RuntimeError) CoreError::Diverged
//! ├── NotConvergedError(HawkmothError, RuntimeError)      CoreError::NotConverged
//! ├── EnvClosedError(HawkmothError, RuntimeError)         a closed BatchEnv was used
//! └── InternalError(HawkmothError, RuntimeError)          a Rust panic (a bug: please report)
//! ```
//!
//! `create_exception!` gives a class a single base, so the root is made with it and the
//! subclasses, which also derive from a builtin exception, are made once per interpreter by
//! calling `type(name, bases, namespace)`.
//!
//! **No panic crosses the boundary.** Every entry point (function, constructor, method,
//! getter, setter) runs its body through [`guard`](guard::guard) (free functions, static
//! methods, constructors) or [`Guard::run`](guard::Guard::run) /
//! [`Guard::open`](guard::Guard::open) (methods of an object), which catch a Rust panic and
//! raise [`InternalError`](errors::INTERNAL_ERROR) instead of pyo3's `PanicException` (a
//! `BaseException` that `except Exception` misses). An object whose method panicked may be
//! half-updated, so it refuses every later call (InternalError again).
//! `tests/test_hardening_bindings.py` checks that every entry point of these files is
//! guarded and exercises the hooks `_debug_panic`.
//!
//! **Long calls answer Ctrl-C.** [`run_interruptible`](interrupt::run_interruptible)
//! releases the GIL for slices of [`SIGNAL_CHECK_INTERVAL`](interrupt::SIGNAL_CHECK_INTERVAL)
//! and calls `Python::check_signals` between them.
//!
//! One concept per file:
//!
//! - `errors.rs`: the exception hierarchy and `CoreError` → Python exception;
//! - `guard.rs`: the panic guard of every entry point;
//! - `args.rs`: argument extraction and array conversions at the boundary;
//! - `interrupt.rs`: long calls in GIL-released slices, Ctrl-C between them;
//! - `sim.rs`: the `Simulator` class; `batch.rs`: the `BatchEnv` class and its step packing;
//! - `pose.rs`: poses and geometry as dicts (rendering);
//! - `trajectory.rs`: `Simulator.trajectory`, many steps recorded in one call;
//! - `task.rs`: the task as the core defines it (termination reasons, action mapping,
//!   control period, limits);
//! - `analysis.rs`: the trim and the orbit sensitivities; `rotation.rs`: the core's
//!   rotation conventions;
//! - this file: the module `_core` and what it registers.

use pyo3::prelude::*;
use pyo3::types::PyTuple;

use crate::sim::MAX_STEPS_PER_CALL;
use crate::state::{STATE_LEN, STATE_NAMES};

mod analysis;
mod args;
mod batch;
mod errors;
mod guard;
mod hooks;
mod interrupt;
mod pose;
mod rotation;
mod sim;
mod task;
mod trajectory;

use errors::{HawkmothError, SUB_ERRORS};
use guard::guard;

/// Name of the extension module, as Python sees it (`__module__` of its classes).
const MODULE: &str = "hawkmoth_gym._core";

/// The trims this process has solved, shared by `trim()` and every `BatchEnv` built here
/// (the core itself keeps no memo: the binding owns this one).
static TRIM_MEMO: std::sync::LazyLock<crate::analysis::trim::TrimMemo> =
    std::sync::LazyLock::new(crate::analysis::trim::TrimMemo::new);

/// The extension module `hawkmoth_gym._core`.
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    guard(|| add_module_items(m))
}

/// The body of [`_core`]: the exceptions, functions, classes and constants.
fn add_module_items(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("HawkmothError", py.get_type::<HawkmothError>())?;
    for sub in SUB_ERRORS {
        m.add(sub.name, sub.type_object(py)?)?;
    }
    m.add_function(wrap_pyfunction!(hooks::_raise_core_error, m)?)?;
    m.add_function(wrap_pyfunction!(hooks::_debug_panic, m)?)?;
    m.add("MAX_STEPS_PER_CALL", MAX_STEPS_PER_CALL)?;
    m.add("MAX_NUM_ENVS", crate::batch::MAX_NUM_ENVS)?;
    m.add("KERNEL_MAX_WINGBEATS", analysis::KERNEL_MAX_WINGBEATS)?;
    m.add_function(wrap_pyfunction!(analysis::trim, m)?)?;
    m.add_class::<sim::PySimulator>()?;
    m.add_class::<batch::PyBatchEnv>()?;
    m.add_function(wrap_pyfunction!(analysis::monodromy, m)?)?;
    m.add_function(wrap_pyfunction!(analysis::orbit_jacobians, m)?)?;
    m.add_function(wrap_pyfunction!(rotation::quat_from_euler_321, m)?)?;
    m.add_function(wrap_pyfunction!(rotation::euler_321_from_quat, m)?)?;
    m.add_function(wrap_pyfunction!(rotation::quat_rotate, m)?)?;
    m.add_function(wrap_pyfunction!(task::task_spec, m)?)?;
    m.add_function(wrap_pyfunction!(task::action_sets, m)?)?;
    m.add_function(wrap_pyfunction!(task::action_to_kinematics, m)?)?;
    m.add("TERMINATION_REASONS", task::termination_reasons(py)?)?;
    m.add("LIMITS", task::limits(py)?)?;
    m.add("STATE_LEN", STATE_LEN)?;
    m.add("STATE_NAMES", PyTuple::new(py, STATE_NAMES)?)?;
    Ok(())
}
