//! The panic guard: one mechanism for every entry point. [`guard`] runs the bodies of free
//! functions, static methods and constructors; [`Guard::run`] / [`Guard::open`] those of an
//! object's methods. A caught panic becomes `InternalError`, and poisons the object.

use super::errors::{py_error, ENV_CLOSED_ERROR, INTERNAL_ERROR};
use pyo3::prelude::*;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicU8, Ordering};

/// The text of a caught panic's payload.
pub(super) fn panic_text(payload: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "(no message)".into()
    }
}

/// The [`InternalError`](INTERNAL_ERROR) of a caught panic.
pub(super) fn internal_error(payload: &(dyn std::any::Any + Send)) -> PyErr {
    let reason = panic_text(payload);
    py_error(
        &INTERNAL_ERROR,
        format!("internal error in hawkmoth_gym's Rust core (please report): {reason}"),
        &[("reason", &reason)],
    )
}

/// Runs the body of a free function, static method or constructor: a Rust panic inside
/// becomes [`InternalError`](INTERNAL_ERROR).
pub(super) fn guard<T>(body: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    catch_unwind(AssertUnwindSafe(body)).unwrap_or_else(|payload| Err(internal_error(&*payload)))
}

pub(super) const OPEN: u8 = 0;
pub(super) const CLOSED: u8 = 1;
pub(super) const POISONED: u8 = 2;

/// Life cycle of a Python-visible object: open, closed by the user, or poisoned by a caught
/// panic (its Rust state may be half-updated, so it refuses every later call).
#[derive(Debug, Default)]
pub(super) struct Guard(AtomicU8);

impl Guard {
    pub(super) fn with_state(state: u8) -> Self {
        Guard(AtomicU8::new(state))
    }

    pub(super) fn state(&self) -> u8 {
        self.0.load(Ordering::Relaxed)
    }

    /// Runs a method body: refused if poisoned; a panic inside poisons the object and
    /// becomes [`InternalError`](INTERNAL_ERROR).
    pub(super) fn run<T>(&self, body: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
        if self.state() == POISONED {
            return Err(py_error(
                &INTERNAL_ERROR,
                "this object is unusable after an earlier internal error: build a new one".into(),
                &[("reason", "poisoned by an earlier panic")],
            ));
        }
        catch_unwind(AssertUnwindSafe(body)).unwrap_or_else(|payload| {
            self.0.store(POISONED, Ordering::Relaxed);
            Err(internal_error(&*payload))
        })
    }

    /// As [`Guard::run`], and refused with [`EnvClosedError`](ENV_CLOSED_ERROR) once closed.
    pub(super) fn open<T>(&self, body: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
        if self.state() == CLOSED {
            return Err(py_error(
                &ENV_CLOSED_ERROR,
                "the environment is closed".into(),
                &[("reason", "closed")],
            ));
        }
        self.run(body)
    }

    /// Panics inside [`Guard::run`] (the debug hooks `_debug_panic` of the classes).
    pub(super) fn debug_panic(&self, class: &str) -> PyResult<()> {
        self.run(|| -> PyResult<()> { panic!("deliberate panic ({class} debug hook)") })
    }

    pub(super) fn close(&self) {
        let _ = self
            .0
            .compare_exchange(OPEN, CLOSED, Ordering::Relaxed, Ordering::Relaxed);
    }
}
