//! Time integrators: a fixed-step classical Runge–Kutta (RK4, the fast path) and an
//! adaptive Dormand–Prince 5(4) with error control (the accuracy reference).
//! RK4 is generic over the state type ([`RkState`]), Dormand–Prince over the length of a
//! flat state; both are allocation-free.

use crate::error::{CoreError, CoreResult};
use crate::lanes::Lane;

/// Time node of each RK4 stage: stage 0 at t, stages 1 and 2 at t + h/2, stage 3 at t + h.
pub const RK4_STAGE_NODES: [f64; 4] = [0.0, 0.5, 0.5, 1.0];

/// A state the fixed-step integrator can combine: the flat arrays of the tests and the
/// simulator's [`crate::state::State`]. Each method is one operation per component, in
/// the order written, so every implementation gives the same numbers as the flat loops.
pub trait RkState: Copy {
    /// The step size's type: `f64`, or one step per lane (the lanes of a batched step
    /// may sit at different points of a non-uniform grid).
    type Step: Lane;
    /// All components zero.
    fn zeros() -> Self;
    /// `self + s k`.
    fn add_scaled(&self, k: &Self, s: Self::Step) -> Self;
    /// `self += h6 (k[0] + 2 (k[1] + k[2]) + k[3])`.
    fn rk4_update(&mut self, k: [&Self; 4], h6: Self::Step);
}

impl<const N: usize> RkState for [f64; N] {
    type Step = f64;

    #[inline(always)]
    fn zeros() -> Self {
        [0.0; N]
    }

    #[inline(always)]
    fn add_scaled(&self, k: &Self, s: f64) -> Self {
        std::array::from_fn(|i| self[i] + s * k[i])
    }

    #[inline(always)]
    fn rk4_update(&mut self, k: [&Self; 4], h6: f64) {
        for i in 0..N {
            self[i] += h6 * (k[0][i] + 2.0 * (k[1][i] + k[2][i]) + k[3][i]);
        }
    }
}

/// One classical RK4 step where the right-hand side is told the stage index (0..4) instead
/// of the time, so a caller can precompute the time-only part of the derivative at the
/// three distinct nodes ([`RK4_STAGE_NODES`]). `y` is updated in place. The step `h` is
/// one number, or one per lane; each lane's arithmetic is the one-lane step's, bit for bit.
#[inline(always)]
pub fn rk4_step_staged<S: RkState, F>(f: &mut F, y: &mut S, h: S::Step)
where
    F: StagedRhs<S>,
{
    let mut k1 = S::zeros();
    let mut k2 = S::zeros();
    let mut k3 = S::zeros();
    let mut k4 = S::zeros();
    let half = S::Step::splat(0.5) * h;
    f.eval(0, y, &mut k1);
    f.eval(1, &y.add_scaled(&k1, half), &mut k2);
    f.eval(2, &y.add_scaled(&k2, half), &mut k3);
    f.eval(3, &y.add_scaled(&k3, h), &mut k4);
    y.rk4_update([&k1, &k2, &k3, &k4], h / S::Step::splat(6.0));
}

/// The right-hand side of [`rk4_step_staged`], told the stage index (0..4): any
/// `FnMut(stage, y, dy)`, or a type whose `eval` is inlined into its caller (the lane step,
/// compiled with the caller's target features).
pub trait StagedRhs<S> {
    /// `dy = f(stage, y)`.
    fn eval(&mut self, stage: usize, y: &S, dy: &mut S);
}

impl<S, F: FnMut(usize, &S, &mut S)> StagedRhs<S> for F {
    #[inline(always)]
    fn eval(&mut self, stage: usize, y: &S, dy: &mut S) {
        self(stage, y, dy)
    }
}

/// One classical RK4 step of `dy/dt = f(t, y)` from `(t, y)` with step `h`; `y` is updated
/// in place.
#[inline]
pub fn rk4_step<S: RkState<Step = f64>, F>(f: &mut F, t: f64, y: &mut S, h: f64)
where
    F: FnMut(f64, &S, &mut S),
{
    let mut staged = |stage: usize, y: &S, dy: &mut S| f(t + RK4_STAGE_NODES[stage] * h, y, dy);
    rk4_step_staged(&mut staged, y, h);
}

/// The times of the fixed steps: equal steps, or each half-stroke's steps clustered at the
/// stroke reversal inside it ([`crate::config::StepGrid`]). A step is a function of its
/// start time and the wingbeat phase alone ([`StepTimes::step_from`]), so a snapshot's time
/// and kinematics set where the next step ends.
#[derive(Debug, Clone, PartialEq)]
pub enum StepTimes {
    /// Equal steps of `dt_s` seconds; a step from t ends at t + dt (wherever t is).
    Uniform {
        /// Step, s.
        dt_s: f64,
    },
    /// m steps in each half-stroke [q T/2, (q + 1) T/2] of the nominal period T, clustered
    /// at the reversal the wing kinematics reach inside it.
    Reversal(ReversalGrid),
}

/// The reversal-clustered grid (see [`StepTimes::Reversal`]), laid out in the wingbeat's
/// phase. With ψ(t) = (φ(t) − φ_r)/π the half-stroke count of the wing (an integer at every
/// stroke reversal, φ the wingbeat phase, φ_r the reversal phase) and the warp
/// g(x) = x − a sin(2πx)/(2π) (g(x + 1) = g(x) + 1, slope 1 − a at the integers), the nodes
/// of half-stroke q of the nominal period T, [t₀, t₁] = [q T/2, (q + 1) T/2], are the times
/// where ψ(t_j) = g(X₀ + j (X₁ − X₀)/m), j = 0..m, X = g⁻¹(ψ) (Kepler's equation): uniform
/// in X, so the steps are (1 − a) of the mean at every reversal the wing reaches inside the
/// half-stroke (none, one or two when the actions change the frequency) and (1 + a) of it
/// half a wing half-stroke away; node 0 is t₀ and node m is t₁, so the half-stroke lasts
/// exactly T/2 whatever the frequency. At the nominal frequency (ψ linear) this is the
/// study's grid t(s) = T (s − a sin(4π(s − s_r))/(4π)) at uniform s (BENCHMARKS.md),
/// shifted to put a node on t₀.
#[derive(Debug, Clone, PartialEq)]
pub struct ReversalGrid {
    /// Half the nominal wingbeat period T/2, s.
    half_s: f64,
    /// Steps per half-stroke m.
    m: usize,
    /// Clustering amplitude a, in [0, 1).
    a: f64,
    /// Reversal phase φ_r, rad: the right wing's stroke rate turns positive there (and
    /// negative at φ_r + π).
    phase_r: f64,
    /// A start time within this of the next node (half the shortest step) steps past it:
    /// no sliver steps after a clock set off the grid or a node that moved, s.
    snap_s: f64,
}

/// x with x − a sin(2πx)/(2π) = ψ, for |ψ| ≤ 1 and a in [0, 1) (Kepler's equation
/// E − a sin E = M in E = 2πx, M = 2πψ; Newton from E = M + a sin M, to 1e-15).
fn unwarp(psi: f64, a: f64) -> f64 {
    let tau = std::f64::consts::TAU;
    let m = tau * psi;
    let mut e = m + a * m.sin();
    for _ in 0..50 {
        let (s, c) = e.sin_cos();
        let d = (e - a * s - m) / (1.0 - a * c);
        e -= d;
        if d.abs() <= 1e-15 * (1.0 + e.abs()) {
            break;
        }
    }
    e / tau
}

impl ReversalGrid {
    /// The grid of `steps_per_wingbeat` (even, ≥ 2) steps per wingbeat of `period_s`,
    /// clustered with amplitude `a` (in [0, 1)) at the reversals, the first at phase `s_r`
    /// (fraction of a wingbeat).
    pub fn new(period_s: f64, steps_per_wingbeat: u32, a: f64, s_r: f64) -> Self {
        let mean = period_s / steps_per_wingbeat as f64;
        ReversalGrid {
            half_s: 0.5 * period_s,
            m: (steps_per_wingbeat / 2) as usize,
            a,
            phase_r: std::f64::consts::TAU * s_r,
            snap_s: 0.5 * (1.0 - a) * mean,
        }
    }

    /// Steps per half-stroke m.
    pub fn steps_per_half_stroke(&self) -> usize {
        self.m
    }

    /// The m + 1 nodes of half-stroke `q` under the wingbeat phase `phase(t)` = (φ, dφ/dt)
    /// (rad, rad/s; φ increasing), into `out`: node 0 is q T/2, node m is (q + 1) T/2, and
    /// the inner ones solve ψ(t_j) = g(X₀ + j ΔX) by Newton's method on the phase (from the
    /// linear interpolation; on a steady frequency the first guess is the node).
    pub fn nodes_into(&self, q: f64, phase: &impl Fn(f64) -> (f64, f64), out: &mut Vec<f64>) {
        let pi = std::f64::consts::PI;
        let tau = std::f64::consts::TAU;
        let (t0, t1) = (q * self.half_s, (q + 1.0) * self.half_s);
        let (p0, _) = phase(t0);
        let (p1, _) = phase(t1);
        // ψ₀ as an integer and a fraction in [−½, ½) (g⁻¹(ψ + k) = g⁻¹(ψ) + k)
        let psi0 = (p0 - self.phase_r) / pi;
        let f0 = psi0 - psi0.round();
        let dpsi = (p1 - p0) / pi;
        let x0 = unwarp(f0, self.a);
        let x1 = (dpsi + f0).floor() + unwarp(dpsi + f0 - (dpsi + f0).floor(), self.a);
        let dx = (x1 - x0) / self.m as f64;
        // sin 2π(x₀ + j Δx) by rotation (one sine and cosine for the whole half-stroke)
        let (sin0, cos0) = (tau * x0).sin_cos();
        let (sin_d, cos_d) = (tau * dx).sin_cos();
        let (mut sin_x, mut cos_x) = (sin0, cos0);
        out.clear();
        out.push(t0);
        let mut prev = t0;
        for j in 1..self.m {
            (sin_x, cos_x) = (sin_x * cos_d + cos_x * sin_d, cos_x * cos_d - sin_x * sin_d);
            // ψ(t_j) − ψ₀ = g(x₀ + j Δx) − g(x₀)
            let target = j as f64 * dx - self.a * (sin_x - sin0) / tau;
            let mut t = t0 + (t1 - t0) * target / dpsi;
            for _ in 0..20 {
                let (p, rate) = phase(t);
                let d = ((p - p0) / pi - target) * pi / rate;
                t -= d;
                // far finer than a step (any nodes make a grid), above the clock's rounding
                if d.abs() <= 1e-12 * self.half_s + 4.0 * f64::EPSILON * t.abs() {
                    break;
                }
            }
            let t = t.clamp(prev, t1);
            out.push(t);
            prev = t;
        }
        out.push(t1);
    }

    /// The half-stroke `t` lies in (as a float: q T/2 ≤ t < (q + 1) T/2 up to rounding).
    #[inline]
    pub fn half_stroke_of(&self, t: f64) -> f64 {
        (t / self.half_s).floor()
    }

    /// The half-stroke whose nodes hold the end of the step from `t`: `t`'s own, or the
    /// next one when `t` lies within the snap distance of its end.
    #[inline]
    pub fn half_stroke_ahead(&self, t: f64) -> f64 {
        let q = self.half_stroke_of(t);
        if t + self.snap_s >= (q + 1.0) * self.half_s {
            q + 1.0
        } else {
            q
        }
    }

    /// Whether the step from `t` ends among `nodes` (a half-stroke's, built for the
    /// half-stroke [`ReversalGrid::half_stroke_ahead`] gives, or the one before it): `t` at
    /// or past the first node and farther than the snap distance from the last.
    #[inline]
    pub fn holds(&self, t: f64, nodes: &[f64]) -> bool {
        match (nodes.first(), nodes.last()) {
            (Some(&first), Some(&last)) => first <= t && t + self.snap_s < last,
            _ => false,
        }
    }

    /// `(h, t1)` of the step from `t` to the first of `nodes` beyond `t` + the snap
    /// distance, if any.
    #[inline]
    pub fn step_on(&self, t: f64, nodes: &[f64]) -> Option<(f64, f64)> {
        let limit = t + self.snap_s;
        let j = nodes.partition_point(|&x| x <= limit);
        nodes.get(j).map(|&t1| (t1 - t, t1))
    }
}

impl StepTimes {
    /// The step from `t`: its size h and its end t1. Uniform: `(dt, t + dt)`. Reversal: to
    /// the next node of the half-stroke's grid under the wingbeat phase `phase(t)` =
    /// (φ, dφ/dt) (rad, rad/s), beyond half the shortest step (so a clock set off the grid
    /// takes no sliver step).
    pub fn step_from(&self, t: f64, phase: &impl Fn(f64) -> (f64, f64)) -> (f64, f64) {
        match self {
            StepTimes::Uniform { dt_s } => (*dt_s, t + dt_s),
            StepTimes::Reversal(g) => {
                let q = g.half_stroke_ahead(t);
                let mut nodes = Vec::new();
                for q in [q, q + 1.0] {
                    g.nodes_into(q, phase, &mut nodes);
                    if let Some(step) = g.step_on(t, &nodes) {
                        return step;
                    }
                }
                // not reached: node m of q + 1 is (q + 2) T/2 > t + T/2
                let t1 = (q + 2.0) * g.half_s;
                (t1 - t, t1)
            }
        }
    }
}

/// Quadrature weights of the samples `times[0..n]` of one period `times[n] − times[0]` of a
/// periodic function sampled on a smoothly warped grid (the reversal grid at a constant
/// frequency: t a linear function plus a periodic one of the uniform node index k):
/// w_k = dt/dk at node k, from the spectral derivative of the periodic part, scaled to
/// sum to n. `Σ w_k f(t_k) / n` is then the period's mean of f with the spectral accuracy
/// the plain mean has on equal steps (the trapezoid rule over unequal steps is second
/// order only). Equal steps give w_k = 1.
pub fn periodic_weights(times: &[f64]) -> Vec<f64> {
    let n = times.len().saturating_sub(1);
    if n == 0 {
        return Vec::new();
    }
    let tau = std::f64::consts::TAU;
    let period = times[n] - times[0];
    let s: Vec<f64> = (0..n)
        .map(|k| times[k] - times[0] - period * k as f64 / n as f64)
        .collect();
    // ds/dk by the DFT (the Nyquist term, for even n, has no derivative)
    let mut d = vec![0.0; n];
    for j in 1..n.div_ceil(2) {
        let (mut re, mut im) = (0.0, 0.0);
        for (k, sk) in s.iter().enumerate() {
            let (sn, cs) = (tau * (j * k) as f64 / n as f64).sin_cos();
            re += sk * cs;
            im -= sk * sn;
        }
        // harmonics j and n − j together: 2 Re(i ω_j S_j e^{iω_j k}) / n
        let w = tau * j as f64 / n as f64;
        for (k, dk) in d.iter_mut().enumerate() {
            let (sn, cs) = (w * k as f64).sin_cos();
            *dk += 2.0 * w * (-im * cs - re * sn) / n as f64;
        }
    }
    let mean = period / n as f64;
    let w: Vec<f64> = d.iter().map(|dk| mean + dk).collect();
    let total: f64 = w.iter().sum();
    w.iter().map(|x| x * n as f64 / total).collect()
}

/// Tolerances and limits of [`integrate_adaptive`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdaptiveOptions {
    /// Relative tolerance per step (default 1e-10).
    pub rtol: f64,
    /// Absolute tolerance per step, in the state's units (default 1e-12).
    pub atol: f64,
    /// First trial step, s (default 1e-5).
    pub initial_step: f64,
    /// Largest step, s (default +∞).
    pub max_step: f64,
    /// Give up after this many steps (default 10⁷).
    pub max_steps: usize,
}

impl Default for AdaptiveOptions {
    fn default() -> Self {
        AdaptiveOptions {
            rtol: 1e-10,
            atol: 1e-12,
            initial_step: 1e-5,
            max_step: f64::INFINITY,
            max_steps: 10_000_000,
        }
    }
}

/// What an adaptive integration did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AdaptiveStats {
    /// Accepted steps.
    pub accepted: usize,
    /// Rejected steps.
    pub rejected: usize,
}

// Dormand–Prince 5(4) tableau.
const C2: f64 = 1.0 / 5.0;
const C3: f64 = 3.0 / 10.0;
const C4: f64 = 4.0 / 5.0;
const C5: f64 = 8.0 / 9.0;
const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
const B1: f64 = 35.0 / 384.0;
const B3: f64 = 500.0 / 1113.0;
const B4: f64 = 125.0 / 192.0;
const B5: f64 = -2187.0 / 6784.0;
const B6: f64 = 11.0 / 84.0;
// error coefficients b − b*
const E1: f64 = 35.0 / 384.0 - 5179.0 / 57600.0;
const E3: f64 = 500.0 / 1113.0 - 7571.0 / 16695.0;
const E4: f64 = 125.0 / 192.0 - 393.0 / 640.0;
const E5: f64 = -2187.0 / 6784.0 + 92097.0 / 339200.0;
const E6: f64 = 11.0 / 84.0 - 187.0 / 2100.0;
const E7: f64 = -1.0 / 40.0;

/// Integrates `dy/dt = f(t, y)` from `t0` to `t1` with the adaptive Dormand–Prince 5(4)
/// method (local extrapolation, FSAL), updating `y` in place. The last step is shortened
/// to land exactly on `t1`.
pub fn integrate_adaptive<const N: usize, F>(
    f: &mut F,
    t0: f64,
    t1: f64,
    y: &mut [f64; N],
    opts: &AdaptiveOptions,
) -> CoreResult<AdaptiveStats>
where
    F: FnMut(f64, &[f64; N], &mut [f64; N]),
{
    let mut stats = AdaptiveStats {
        accepted: 0,
        rejected: 0,
    };
    if t1 <= t0 {
        return Ok(stats);
    }
    let mut t = t0;
    let mut h = opts.initial_step.min(opts.max_step).min(t1 - t0);
    let (mut k1, mut k2, mut k3, mut k4, mut k5, mut k6, mut k7) = (
        [0.0; N], [0.0; N], [0.0; N], [0.0; N], [0.0; N], [0.0; N], [0.0; N],
    );
    let mut tmp = [0.0; N];
    let mut y5 = [0.0; N];
    f(t, y, &mut k1);
    while t < t1 {
        if stats.accepted + stats.rejected >= opts.max_steps {
            return Err(CoreError::NotConverged {
                analysis: "adaptive integration".into(),
                reason: format!("more than {} steps before t = {t1}", opts.max_steps),
            });
        }
        // land exactly on t1; never leave a sliver of a step behind
        let last = t + h * (1.0 + 1e-9) >= t1;
        if last {
            h = t1 - t;
        }
        for i in 0..N {
            tmp[i] = y[i] + h * A21 * k1[i];
        }
        f(t + C2 * h, &tmp, &mut k2);
        for i in 0..N {
            tmp[i] = y[i] + h * (A31 * k1[i] + A32 * k2[i]);
        }
        f(t + C3 * h, &tmp, &mut k3);
        for i in 0..N {
            tmp[i] = y[i] + h * (A41 * k1[i] + A42 * k2[i] + A43 * k3[i]);
        }
        f(t + C4 * h, &tmp, &mut k4);
        for i in 0..N {
            tmp[i] = y[i] + h * (A51 * k1[i] + A52 * k2[i] + A53 * k3[i] + A54 * k4[i]);
        }
        f(t + C5 * h, &tmp, &mut k5);
        for i in 0..N {
            tmp[i] =
                y[i] + h * (A61 * k1[i] + A62 * k2[i] + A63 * k3[i] + A64 * k4[i] + A65 * k5[i]);
        }
        f(t + h, &tmp, &mut k6);
        for i in 0..N {
            y5[i] = y[i] + h * (B1 * k1[i] + B3 * k3[i] + B4 * k4[i] + B5 * k5[i] + B6 * k6[i]);
        }
        f(t + h, &y5, &mut k7);
        let mut err2 = 0.0;
        for i in 0..N {
            let e =
                h * (E1 * k1[i] + E3 * k3[i] + E4 * k4[i] + E5 * k5[i] + E6 * k6[i] + E7 * k7[i]);
            let sc = opts.atol + opts.rtol * y[i].abs().max(y5[i].abs());
            err2 += (e / sc) * (e / sc);
        }
        let err = (err2 / N as f64).sqrt();
        if !err.is_finite() {
            return Err(CoreError::Diverged {
                time_s: t,
                reason: "non-finite state in adaptive integration".into(),
            });
        }
        if err <= 1.0 {
            t = if last { t1 } else { t + h };
            *y = y5;
            k1 = k7;
            stats.accepted += 1;
        } else {
            stats.rejected += 1;
        }
        let factor = if err == 0.0 {
            5.0
        } else {
            (0.9 * err.powf(-0.2)).clamp(0.2, 5.0)
        };
        let rejected = err > 1.0;
        h = (h * factor).min(opts.max_step);
        if rejected && h < 1e-14 * t.abs().max(1.0) {
            return Err(CoreError::NotConverged {
                analysis: "adaptive integration".into(),
                reason: format!("step size underflow at t = {t}"),
            });
        }
    }
    Ok(stats)
}

#[cfg(test)]
mod tests {
    use super::*;

    // y'' = −y written as a system; exact solution (cos t, −sin t).
    fn oscillator(_t: f64, y: &[f64; 2], dy: &mut [f64; 2]) {
        dy[0] = y[1];
        dy[1] = -y[0];
    }

    #[test]
    fn rk4_converges_at_fourth_order() {
        let mut errs = vec![];
        for n in [20usize, 40, 80] {
            let h = 2.0 / n as f64;
            let mut y = [1.0, 0.0];
            for i in 0..n {
                rk4_step(&mut oscillator, i as f64 * h, &mut y, h);
            }
            errs.push((y[0] - 2f64.cos()).abs());
        }
        for w in errs.windows(2) {
            let order = (w[0] / w[1]).log2();
            assert!((order - 4.0).abs() < 0.15, "order {order}");
        }
    }

    // a forced oscillator, y'' = −y + cos(3t), from (1, 0)
    fn forced(t: f64, y: &[f64; 2], dy: &mut [f64; 2]) {
        dy[0] = y[1];
        dy[1] = -y[0] + (3.0 * t).cos();
    }

    fn forced_exact(t: f64) -> f64 {
        // y = A cos t + cos(3t)/(1 − 9), y(0) = 1, y'(0) = 0
        let c = 1.0 / (1.0 - 9.0);
        (1.0 - c) * t.cos() + c * (3.0 * t).cos()
    }

    /// At a constant frequency the reversal grid is the study's warp: its half-strokes last
    /// exactly T/2 with m steps from (1 − a) to (1 + a) of the mean, the shortest where the
    /// phase reaches a reversal; a clock off the grid steps to the next node, no sliver.
    #[test]
    fn reversal_grid_tiles_the_half_strokes() {
        let (period, n, a, s_r) = (0.04, 28u32, 0.5, 0.983);
        let g = ReversalGrid::new(period, n, a, s_r);
        let phase = |t: f64| {
            let w = std::f64::consts::TAU / period;
            (w * t, w)
        };
        let times = StepTimes::Reversal(g.clone());
        let mean = period / n as f64;
        let mut t = 0.0;
        let mut steps = vec![];
        for k in 0..3 * n as usize {
            let (h, t1) = times.step_from(t, &phase);
            assert!(t1 > t && (h - (t1 - t)).abs() < 1e-18);
            steps.push(h);
            t = t1;
            if (k + 1) % 14 == 0 {
                assert_eq!(t, ((k + 1) / 14) as f64 * 0.5 * period);
            }
        }
        let half: f64 = steps[..14].iter().sum();
        assert!((half - 0.5 * period).abs() < 1e-15);
        let (lo, hi) = steps
            .iter()
            .fold((f64::MAX, f64::MIN), |(l, h), &s| (l.min(s), h.max(s)));
        // 1 − a cos(·) sampled at 14 steps: within (1 ± a) and ~5 % of both ends
        assert!(
            lo > (1.0 - a) * mean * 0.999 && lo < (1.0 - a) * mean * 1.05,
            "{lo}"
        );
        assert!(
            hi < (1.0 + a) * mean * 1.001 && hi > (1.0 + a) * mean * 0.95,
            "{hi}"
        );
        // the reversal at 0.983 T is at 0.966 of the second half-stroke: its last step
        let shortest = (0..28)
            .min_by(|&x, &y| steps[x].total_cmp(&steps[y]))
            .unwrap();
        assert!(shortest == 13 || shortest == 27, "{shortest}");
        // every half-stroke the same steps (to rounding of the absolute times)
        for k in 0..14 {
            assert!((steps[k] - steps[k + 14]).abs() < 1e-17);
        }
        // off the grid: to the next node, never a sliver
        let n1 = steps[0];
        let (h, t1) = times.step_from(0.9 * n1, &phase);
        assert!((t1 - (steps[0] + steps[1])).abs() < 1e-18 && h > 0.5 * lo);
        let (_, t1) = times.step_from(0.2 * n1, &phase);
        assert_eq!(t1, n1);
        // a faster or slower wingbeat: the half-strokes still tile T/2 with m steps, and
        // the step holding each of the wing's own reversals, (s_r + k/2) T/f, is the
        // shortest near it (within 12 % of (1 − a) of the mean): two reversals inside one
        // half-stroke, or none, both clustered
        for factor in [0.9, 1.1] {
            let w = std::f64::consts::TAU * factor / period;
            let ph = move |t: f64| (w * t, w);
            let mut nodes = Vec::new();
            let mut all = vec![0.0];
            for q in 0..8 {
                g.nodes_into(q as f64, &ph, &mut nodes);
                assert_eq!(nodes.len(), 15);
                assert_eq!(nodes[0], q as f64 * 0.5 * period);
                assert_eq!(nodes[14], (q + 1) as f64 * 0.5 * period);
                assert!(nodes.windows(2).all(|p| p[1] > p[0]));
                all.extend_from_slice(&nodes[1..]);
            }
            let mut seen = 0;
            for k in 0..8 {
                let tr = (s_r + 0.5 * k as f64 - 1.0) * period / factor;
                let Some(i) = all.windows(2).position(|p| p[0] <= tr && tr < p[1]) else {
                    continue;
                };
                if i == 0 || i + 2 >= all.len() {
                    continue;
                }
                seen += 1;
                let h = all[i + 1] - all[i];
                assert!(h < (1.0 - a) * mean * 1.12, "{factor} {k}: {h} {mean}");
                assert!(h < all[i] - all[i - 1] || h < all[i + 2] - all[i + 1]);
            }
            assert!(seen >= 5, "{seen}");
        }
        // the uniform grid is t + dt wherever t is
        let u = StepTimes::Uniform { dt_s: 0.001 };
        assert_eq!(u.step_from(0.0123, &phase), (0.001, 0.0123 + 0.001));
    }

    /// RK4 keeps its fourth order on the reversal-clustered grid (a smooth warp of the
    /// uniform one): the error ratio on halving the mean step is 2⁴.
    #[test]
    fn rk4_on_the_reversal_grid_converges_at_fourth_order() {
        let period = 2.0;
        let mut errs = vec![];
        for n in [16u32, 32, 64] {
            let times = StepTimes::Reversal(ReversalGrid::new(period, n, 0.5, 0.3));
            let phase = |t: f64| {
                let w = std::f64::consts::TAU / period;
                (w * t, w)
            };
            let mut y = [1.0, 0.0];
            let mut t = 0.0;
            for _ in 0..2 * n {
                let (h, t1) = times.step_from(t, &phase);
                rk4_step(&mut forced, t, &mut y, h);
                t = t1;
            }
            assert_eq!(t, 2.0 * period);
            errs.push((y[0] - forced_exact(t)).abs());
        }
        for w in errs.windows(2) {
            let order = (w[0] / w[1]).log2();
            // asymptotic 4; 0.3 allows the next term at 16-32 steps per period
            assert!((order - 4.0).abs() < 0.3, "order {order}, errors {errs:?}");
        }
    }

    /// The spectral weights of the reversal grid's samples integrate a periodic function
    /// over the wingbeat to rounding (the trapezoid rule on the same samples does not), and
    /// are 1 on equal steps.
    #[test]
    fn periodic_weights_are_spectrally_accurate_on_the_reversal_grid() {
        let period = 0.04;
        let g = ReversalGrid::new(period, 36, 0.57, 0.983);
        let w0 = std::f64::consts::TAU / period;
        let ph = |t: f64| (w0 * t + 0.3, w0);
        let mut times = Vec::new();
        let mut nodes = Vec::new();
        for q in 0..2 {
            g.nodes_into(q as f64, &ph, &mut nodes);
            let start = if q == 0 { 0 } else { 1 };
            times.extend_from_slice(&nodes[start..]);
        }
        assert_eq!(times.len(), 37);
        let w = periodic_weights(&times);
        let f = |t: f64| (1.0 + 0.5 * (w0 * t).cos() + 0.3 * (3.0 * w0 * t + 1.0).sin()).powi(2);
        // exact mean: 1 + 0.5²/2 + 0.3²/2
        let exact = 1.0 + 0.125 + 0.045;
        let spectral: f64 = (0..36).map(|k| w[k] * f(times[k])).sum::<f64>() / 36.0;
        let trapezoid: f64 = (0..36)
            .map(|k| 0.5 * (times[k + 1] - times[k]) * (f(times[k]) + f(times[k + 1])))
            .sum::<f64>()
            / period;
        assert!((spectral - exact).abs() < 1e-12, "{spectral} {exact}");
        assert!((trapezoid - exact).abs() > 1e-5, "{trapezoid}");
        let equal: Vec<f64> = (0..=8).map(|k| 0.1 * k as f64).collect();
        assert!(periodic_weights(&equal)
            .iter()
            .all(|x| (x - 1.0).abs() < 1e-12));
    }

    #[test]
    fn dormand_prince_meets_tolerance_and_is_fifth_order() {
        let mut y = [1.0, 0.0];
        let opts = AdaptiveOptions {
            rtol: 1e-12,
            atol: 1e-14,
            ..Default::default()
        };
        let st = integrate_adaptive(&mut oscillator, 0.0, 10.0, &mut y, &opts).unwrap();
        assert!((y[0] - 10f64.cos()).abs() < 1e-10 && (y[1] + 10f64.sin()).abs() < 1e-10);
        assert!(st.accepted > 10);
        // fixed steps (huge tolerance): error ratio 2^5 on halving
        let loose = AdaptiveOptions {
            rtol: 1e3,
            atol: 1e3,
            ..Default::default()
        };
        let mut errs = vec![];
        for h in [0.2, 0.1] {
            let mut y = [1.0, 0.0];
            let o = AdaptiveOptions {
                initial_step: h,
                max_step: h,
                ..loose
            };
            integrate_adaptive(&mut oscillator, 0.0, 2.0, &mut y, &o).unwrap();
            errs.push(((y[0] - 2f64.cos()).powi(2) + (y[1] + 2f64.sin()).powi(2)).sqrt());
        }
        let order = (errs[0] / errs[1]).log2();
        assert!((order - 5.0).abs() < 0.4, "order {order}");
    }
}
