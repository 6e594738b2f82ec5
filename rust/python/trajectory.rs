//! `Simulator.trajectory`: many RK4 steps in one call, recording the requested quantities
//! into numpy arrays, the GIL released (in slices, so Ctrl-C answers).

use super::errors::argument_error;
use super::interrupt::SIGNAL_CHECK_INTERVAL;
use crate::error::CoreError;
use crate::sim::Simulator;
use crate::state::STATE_LEN;
use numpy::{PyArray1, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::time::Instant;

/// Most RK4 steps one `trajectory` call records (a `state` record of this many rows is
/// 1 GB).
pub(super) const MAX_TRAJECTORY_STEPS: u64 = 10_000_000;

/// What `trajectory` can record, per row.
pub(super) const RECORDS: [&str; 3] = ["time", "state", "wing_angles"];

/// Values per row of a record.
fn width(record: &str) -> usize {
    match record {
        "time" => 1,
        "state" => STATE_LEN,
        _ => 6,
    }
}

/// Appends the simulator's values of `record` now to `out`.
fn push(sim: &Simulator, record: &str, out: &mut Vec<f64>) {
    match record {
        "time" => out.push(sim.time()),
        "state" => out.extend_from_slice(&sim.state().to_array()),
        _ => {
            let a = sim.kinematics().evaluate(sim.time());
            out.extend_from_slice(&a[0].angle);
            out.extend_from_slice(&a[1].angle);
        }
    }
}

/// Runs `n` RK4 steps of `sim`, recording `records` at the start and after every step;
/// see `PySimulator::trajectory`.
pub(super) fn trajectory<'py>(
    py: Python<'py>,
    sim: &mut Simulator,
    n: u64,
    records: &[String],
) -> PyResult<Bound<'py, PyDict>> {
    if n > MAX_TRAJECTORY_STEPS {
        return Err(argument_error(
            "n",
            format!("must be <= {MAX_TRAJECTORY_STEPS} steps per call, got {n}"),
        ));
    }
    let mut names: Vec<&'static str> = Vec::new();
    for r in records {
        let Some(name) = RECORDS.iter().find(|k| **k == r.as_str()) else {
            return Err(argument_error(
                "record",
                format!("unknown record {r:?} (one of {})", RECORDS.join(", ")),
            ));
        };
        if names.contains(name) {
            return Err(argument_error("record", format!("{r:?} given twice")));
        }
        names.push(name);
    }
    let rows = n as usize + 1;
    let mut data: Vec<Vec<f64>> = names
        .iter()
        .map(|r| Vec::with_capacity(rows * width(r)))
        .collect();
    let record_now = |sim: &Simulator, data: &mut Vec<Vec<f64>>| {
        for (r, out) in names.iter().zip(data.iter_mut()) {
            push(sim, r, out);
        }
    };
    record_now(sim, &mut data);
    let mut taken = 0u64;
    let mut diverged_s = None;
    while taken < n && diverged_s.is_none() {
        let left = n - taken;
        let (done, err) = py.detach(|| {
            let t0 = Instant::now();
            let mut k = 0u64;
            while k < left {
                if let Err(e) = sim.step() {
                    return (k, Some(e));
                }
                record_now(sim, &mut data);
                k += 1;
                if k.is_multiple_of(32) && t0.elapsed() >= SIGNAL_CHECK_INTERVAL {
                    break;
                }
            }
            (k, None)
        });
        taken += done;
        match err {
            Some(CoreError::Diverged { .. }) => diverged_s = Some(sim.time()),
            Some(e) => return Err(e.into()),
            None => {}
        }
        py.check_signals()?;
    }
    let out = PyDict::new(py);
    let got = taken as usize + 1;
    for (r, v) in names.iter().zip(data) {
        let arr = PyArray1::from_vec(py, v);
        match *r {
            "time" => out.set_item(*r, arr)?,
            "state" => out.set_item(*r, arr.reshape([got, STATE_LEN])?)?,
            _ => out.set_item(*r, arr.reshape([got, 2, 3])?)?,
        }
    }
    out.set_item("steps", taken)?;
    out.set_item("diverged_s", diverged_s)?;
    Ok(out)
}
