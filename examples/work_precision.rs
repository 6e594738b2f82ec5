//! Work-precision of explicit fixed-step schemes on the env's dynamics (BENCHMARKS.md,
//! "Work-precision of the env's integrator"): the default model's free flight from the hover
//! start with u = 0.1 m/s and q = 5 rad/s, in calm air and in the `severe` level's
//! turbulence (σ = 0.2 m/s, L = 1 m, 1 m/s steady wind along X), integrated through
//! `Simulator::derivative` (the env's right-hand side) by
//!
//! * `rk4`: classical RK4 on the uniform grid (what the env runs);
//! * `rk4-reversal`: RK4 on a grid clustered at the stroke reversals, `t(s) = T (s − a
//!   sin(4π(s − s_r))/(4π))` over each wingbeat T with s uniform, so the step is (1 − a)
//!   of the mean at the reversals (phase s_r and s_r + ½, where the stroke rate of the
//!   right wing changes sign) and (1 + a) of it mid-stroke; a = 0.57 (the simulator's
//!   `REVERSAL_CLUSTERING`; at the nominal frequency its reversal grid is this warp);
//! * `rk3`: Kutta's third-order scheme (3 evaluations per step);
//! * `rk5`: the fifth-order solution of Dormand–Prince 5(4) used at a fixed step (6
//!   evaluations per step; the seventh of the pair only serves its error estimate);
//!
//! against the uniform RK4 at 2560 steps per wingbeat. Prints one line per scheme and
//! resolution: scheme, air, steps per wingbeat, derivative evaluations per wingbeat, the
//! largest state error (table N units) after one control step (half a wingbeat) and after
//! four wingbeats. `cargo run --release --example work_precision`.
//!
//! `… --example work_precision -- robust [N A [held-out]]`: the candidate defaults through
//! the simulator's own step loop (`Simulator::step` on `integration.grid` = uniform at 40
//! and 32 steps, reversal at 24–36 steps and clustering a = 0.4–0.6, [`CANDIDATES`]; or
//! the uniform ones and the reversal grid at N steps and clustering A) from four starting
//! states, each at the nominal frequency and with the wing kinematics at 0.9, 0.95, 1.05
//! and 1.1 of it (the actions change the frequency by up to ±10 %; the reversal grid's
//! clusters follow the reversals); `held-out`: four other starts, which the default was
//! not chosen on. One line per scheme, steps, clustering, air and case: the error after
//! four wingbeats against uniform RK4 at 2560.
use hawkmoth::config::ModelConfig;
use hawkmoth::sim::Simulator;
use hawkmoth::state::{State, StateVector};
use std::f64::consts::PI;

const WINGBEATS: usize = 4;
const REFERENCE: usize = 2560;

/// A Butcher tableau: nodes c, the lower-triangular a (row i has i entries), weights b.
struct Tableau {
    c: Vec<f64>,
    a: Vec<Vec<f64>>,
    b: Vec<f64>,
}

fn rk4() -> Tableau {
    Tableau {
        c: vec![0.0, 0.5, 0.5, 1.0],
        a: vec![vec![], vec![0.5], vec![0.0, 0.5], vec![0.0, 0.0, 1.0]],
        b: vec![1.0 / 6.0, 1.0 / 3.0, 1.0 / 3.0, 1.0 / 6.0],
    }
}

fn rk3() -> Tableau {
    Tableau {
        c: vec![0.0, 0.5, 1.0],
        a: vec![vec![], vec![0.5], vec![-1.0, 2.0]],
        b: vec![1.0 / 6.0, 2.0 / 3.0, 1.0 / 6.0],
    }
}

fn rk5() -> Tableau {
    Tableau {
        c: vec![0.0, 0.2, 0.3, 0.8, 8.0 / 9.0, 1.0],
        a: vec![
            vec![],
            vec![0.2],
            vec![3.0 / 40.0, 9.0 / 40.0],
            vec![44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0],
            vec![
                19372.0 / 6561.0,
                -25360.0 / 2187.0,
                64448.0 / 6561.0,
                -212.0 / 729.0,
            ],
            vec![
                9017.0 / 3168.0,
                -355.0 / 33.0,
                46732.0 / 5247.0,
                49.0 / 176.0,
                -5103.0 / 18656.0,
            ],
        ],
        b: vec![
            35.0 / 384.0,
            0.0,
            500.0 / 1113.0,
            125.0 / 192.0,
            -2187.0 / 6784.0,
            11.0 / 84.0,
        ],
    }
}

fn step(sim: &Simulator, tab: &Tableau, t: f64, y: &StateVector, h: f64) -> StateVector {
    let mut k: Vec<StateVector> = Vec::with_capacity(tab.c.len());
    for (i, ci) in tab.c.iter().enumerate() {
        let mut yi = *y;
        for (j, aij) in tab.a[i].iter().enumerate() {
            for (q, v) in yi.iter_mut().enumerate() {
                *v += h * aij * k[j][q];
            }
        }
        let d = sim.derivative(t + ci * h, &State::from_array(&yi));
        k.push(d.to_array());
    }
    let mut out = *y;
    for (bi, ki) in tab.b.iter().zip(&k) {
        for (q, v) in out.iter_mut().enumerate() {
            *v += h * bi * ki[q];
        }
    }
    // the env renormalises the attitude quaternion after every step
    let n = (out[3] * out[3] + out[4] * out[4] + out[5] * out[5] + out[6] * out[6]).sqrt();
    for v in &mut out[3..7] {
        *v /= n;
    }
    out
}

/// The grid times of one wingbeat of `n` steps (uniform for a = 0).
fn grid(period: f64, n: usize, a: f64, s_r: f64) -> Vec<f64> {
    let g = |s: f64| period * (s - a * ((4.0 * PI * (s - s_r)).sin()) / (4.0 * PI));
    let g0 = g(0.0);
    (0..=n).map(|i| g(i as f64 / n as f64) - g0).collect()
}

/// States after one control step and after `WINGBEATS`.
fn run(
    sim: &Simulator,
    tab: &Tableau,
    n: usize,
    a: f64,
    s_r: f64,
    y0: &StateVector,
) -> (StateVector, StateVector) {
    let period = sim.dt() * sim.steps_per_wingbeat() as f64;
    let g = grid(period, n, a, s_r);
    let mut y = *y0;
    let mut first = y;
    for w in 0..WINGBEATS {
        for i in 0..n {
            let t0 = w as f64 * period + g[i];
            let t1 = w as f64 * period + g[i + 1];
            y = step(sim, tab, t0, &y, t1 - t0);
            if w == 0 && i + 1 == n / 2 {
                first = y;
            }
        }
    }
    (first, y)
}

/// The starting states of the robustness runs: (u, v, w) m/s and (p, q, r) rad/s over the
/// hover start.
/// The first four choose the default; the last four (`robust N A held-out`) check it on
/// starts it was not chosen on.
const STARTS: [([f64; 3], [f64; 3]); 8] = [
    ([0.1, 0.0, 0.0], [0.0, 5.0, 0.0]),
    ([-0.2, 0.0, 0.1], [0.0, 0.0, 0.0]),
    ([0.0, 0.1, 0.0], [3.0, 0.0, 1.0]),
    ([0.05, -0.05, -0.1], [-2.0, -5.0, 0.5]),
    ([0.3, 0.0, -0.05], [0.0, -3.0, 0.0]),
    ([0.0, -0.15, 0.05], [-4.0, 1.0, -2.0]),
    ([-0.1, 0.1, 0.0], [1.0, 8.0, 1.5]),
    ([0.0, 0.0, 0.2], [2.0, 2.0, -1.0]),
];

/// The candidates of the robustness runs: (name, grid, steps per wingbeat, clustering a).
const CANDIDATES: [(&str, bool, u32, f64); 13] = [
    ("rk4", false, 40, 0.0),
    ("rk4", false, 32, 0.0),
    ("rk4-reversal", true, 24, 0.5),
    ("rk4-reversal", true, 28, 0.5),
    ("rk4-reversal", true, 30, 0.5),
    ("rk4-reversal", true, 32, 0.5),
    ("rk4-reversal", true, 36, 0.5),
    ("rk4-reversal", true, 28, 0.4),
    ("rk4-reversal", true, 32, 0.4),
    ("rk4-reversal", true, 36, 0.4),
    ("rk4-reversal", true, 28, 0.6),
    ("rk4-reversal", true, 32, 0.6),
    ("rk4-reversal", true, 36, 0.6),
];

fn robust(severe: &str, only: Option<(u32, f64)>, held_out: bool) {
    use hawkmoth::config::{IntegrationConfig, StepGrid};
    use hawkmoth::kinematics::{KinematicsSchedule, KinematicsTarget};
    for (air, text) in [("calm", ""), ("severe", severe)] {
        let cfg = ModelConfig::from_toml_str(text).unwrap();
        let base = Simulator::new(&cfg).unwrap();
        let u = *base.model().units();
        let scale: [f64; 13] = std::array::from_fn(|i| match i {
            0..=2 => u.length_m,
            3..=6 => 1.0,
            7..=9 => u.velocity_mps,
            _ => u.angular_velocity_radps,
        });
        // every start at the nominal frequency and at 0.9, 0.95, 1.05, 1.1 of it
        let mut cases: Vec<(String, f64, usize)> = vec![];
        let starts = if held_out { 4..8 } else { 0..4 };
        for f in [1.0, 0.9, 0.95, 1.05, 1.1] {
            for k in starts.clone() {
                cases.push((format!("start{k}@{f}"), f, k));
            }
        }
        // the simulator's own step loop on either grid, 4 wingbeats of the nominal period
        let fly = |grid: StepGrid, n: u32, a: f64, factor: f64, k: usize| {
            let mut c = cfg.clone();
            c.integration = IntegrationConfig {
                grid,
                steps_per_wingbeat: n,
            };
            let mut sim = Simulator::new(&c).unwrap();
            if grid == StepGrid::Reversal {
                sim.set_reversal_clustering(a).unwrap();
            }
            sim.set_kinematics(KinematicsSchedule::new(
                cfg.kinematics.wing_laws(),
                KinematicsTarget::nominal(cfg.kinematics.frequency_hz * factor),
            ));
            let mut y0 = sim.state().to_array();
            let (v, w) = STARTS[k];
            y0[7..10].copy_from_slice(&v);
            y0[10..13].copy_from_slice(&w);
            sim.set_state_vector(&y0).unwrap();
            sim.run_steps(WINGBEATS as u64 * n as u64).unwrap();
            sim.state().to_array()
        };
        for (case, factor, k) in cases {
            let reference = fly(StepGrid::Uniform, REFERENCE as u32, 0.0, factor, k);
            let mut list: Vec<(&str, bool, u32, f64)> = CANDIDATES.to_vec();
            if let Some((n, a)) = only {
                list.retain(|c| !c.1);
                list.push(("rk4-reversal", true, n, a));
            }
            for (name, reversal, n, a) in list {
                let grid = if reversal {
                    StepGrid::Reversal
                } else {
                    StepGrid::Uniform
                };
                let y4 = fly(grid, n, a, factor, k);
                let e = (0..13)
                    .map(|i| ((y4[i] - reference[i]) / scale[i]).abs())
                    .fold(0.0, f64::max);
                println!("{name} {air} {n} a={a} {case} {e:.3e}");
            }
        }
    }
}

fn main() {
    let severe = "[wind]\nsteady_mps = [1.0, 0.0, 0.0]\n[wind.turbulence]\nintensity_mps = [0.2, 0.2, 0.2]\nlength_scale_m = [1.0, 1.0, 1.0]\nseed = 3\n";
    let args: Vec<String> = std::env::args().collect();
    if args.get(1).map(String::as_str) == Some("robust") {
        // `robust N A`: only the reversal grid at N steps and clustering A (and the uniform)
        let only = match (args.get(2), args.get(3)) {
            (Some(n), Some(a)) => Some((n.parse().unwrap(), a.parse().unwrap())),
            _ => None,
        };
        robust(
            severe,
            only,
            args.get(4).map(String::as_str) == Some("held-out"),
        );
        return;
    }
    for (air, text) in [("calm", ""), ("severe", severe)] {
        let cfg = ModelConfig::from_toml_str(text).unwrap();
        let sim = Simulator::new(&cfg).unwrap();
        let u = sim.model().units();
        let scale: [f64; 13] = std::array::from_fn(|i| match i {
            0..=2 => u.length_m,
            3..=6 => 1.0,
            7..=9 => u.velocity_mps,
            _ => u.angular_velocity_radps,
        });
        let mut y0 = sim.state().to_array();
        y0[7] = 0.1;
        y0[11] = 5.0;
        // the reversal phase: where the right wing's stroke rate changes sign (from below)
        let period = sim.dt() * sim.steps_per_wingbeat() as f64;
        let rate = |s: f64| sim.time_point(s * period).angles[0].rate[0];
        let s_r = (0..2000)
            .map(|i| i as f64 / 2000.0)
            .find(|s| rate(*s) <= 0.0 && rate(s + 0.0005) > 0.0)
            .unwrap_or(0.0);
        let (ref1, ref4) = run(&sim, &rk4(), REFERENCE, 0.0, s_r, &y0);
        let err = |y: &StateVector, r: &StateVector| {
            (0..13)
                .map(|i| ((y[i] - r[i]) / scale[i]).abs())
                .fold(0.0, f64::max)
        };
        let schemes: [(&str, Tableau, f64, &[usize]); 4] = [
            ("rk4", rk4(), 0.0, &[16, 20, 24, 32, 40, 48, 64, 80]),
            (
                "rk4-reversal",
                rk4(),
                hawkmoth::config::REVERSAL_CLUSTERING,
                &[16, 20, 24, 28, 32, 36, 40, 48],
            ),
            ("rk3", rk3(), 0.0, &[20, 24, 32, 40, 48, 64, 80, 96]),
            ("rk5", rk5(), 0.0, &[10, 12, 14, 16, 20, 24, 28, 32, 40]),
        ];
        for (name, tab, a, steps) in schemes {
            for &n in steps {
                let (y1, y4) = run(&sim, &tab, n, a, s_r, &y0);
                println!(
                    "{name} {air} {n} {} {:.3e} {:.3e} s_r={s_r:.4}",
                    n * tab.c.len(),
                    err(&y1, &ref1),
                    err(&y4, &ref4)
                );
            }
        }
    }
}
