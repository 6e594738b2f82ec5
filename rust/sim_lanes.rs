//! Four simulators stepped side by side in [`F64x4`] lanes: the same generic
//! physics as [`Simulator::step`], instantiated for four lanes, so each lane's new state is
//! bit for bit the one its own scalar step would give. The kernel is compiled twice, for the
//! build's target ([`LanePath::Portable`]) and for AVX2 + FMA ([`LanePath::V3`], chosen at
//! run time where the CPU has them).

use super::{external_inputs, implausible, Simulator};
use crate::config::ModelConfig;
use crate::conventions::{DeviationSign, HingePlacement, RotationalRate, WingMassDistribution};
use crate::dynamics::{Constraint, ExternalInputs, TimePoint};
use crate::error::{CoreError, CoreResult};
use crate::integrate::{rk4_step_staged, StagedRhs};
use crate::kinematics::KinematicsSchedule;
use crate::lanes::{F64x4, LanePath};
use crate::state::{State, StateDerivative};

/// The t + h node of a group's last lane step, kept for its next step (as the scalar
/// simulator keeps its own): valid while every lane reads the same simulator at the time
/// the node was built for.
#[derive(Debug, Default)]
pub(crate) struct LaneCache {
    node: Option<(TimePoint<F64x4>, [usize; 4], [u64; 4])>,
}

impl Simulator {
    /// Whether `self` and `other` can share a lane step: the same model (configuration) in
    /// free flight, the same step grid and the same kinematic laws. Anything else (a
    /// single-DOF constraint, mass randomisation, another integrator setting) steps on the
    /// scalar path.
    pub(crate) fn lane_compatible(&self, other: &Simulator) -> bool {
        default_conventions(self.model.config())
            && self.model.constraint() == Constraint::Free
            && other.model.constraint() == Constraint::Free
            && self.dt_s.to_bits() == other.dt_s.to_bits()
            && self.times == other.times
            && self.kinematics.laws() == other.kinematics.laws()
            && self.model.config() == other.model.config()
    }
}

/// Whether a model uses the default conventions of [`crate::conventions`], the ones the
/// lane tests cover; the others (the alternative conventions) step on the scalar path.
fn default_conventions(c: &ModelConfig) -> bool {
    c.aero.rotational_rate == RotationalRate::default()
        && c.kinematics.deviation_sign == DeviationSign::default()
        && c.body.hinge_placement == HingePlacement::default()
        && c.wing.mass_distribution == WingMassDistribution::default()
}

/// One RK4 step of the simulators whose `active` flag is set, side by side; every other
/// lane repeats the first active lane's work and is neither read nor changed. Returns each
/// active lane's outcome as [`Simulator::step`] would (a diverging lane keeps its state and
/// reports [`CoreError::Diverged`]); `None` for the others. The simulators must be
/// [`Simulator::lane_compatible`] with each other.
pub(crate) fn step_lanes(
    path: LanePath,
    sims: [&mut Simulator; 4],
    active: [bool; 4],
    cache: &mut LaneCache,
) -> [Option<CoreResult<()>>; 4] {
    let Some(first) = active.iter().position(|a| *a) else {
        return [None, None, None, None];
    };
    let src: [usize; 4] = std::array::from_fn(|l| if active[l] { l } else { first });
    let mut sims = sims;
    // each lane's step on its grid (as the scalar step takes it)
    let mut steps = [(0.0, 0.0); 4];
    for (l, sim) in sims.iter_mut().enumerate() {
        if active[l] {
            steps[l] = sim.next_step();
        }
    }
    let steps: [(f64, f64); 4] = std::array::from_fn(|l| steps[src[l]]);
    // draw the random disturbances acting in the step (as the scalar step does)
    for (l, sim) in sims.iter_mut().enumerate() {
        if active[l] {
            let t = sim.time_s;
            sim.wind.prepare(t, steps[l].1);
            sim.pulses.prepare(t, steps[l].1);
        }
    }
    let view: [&Simulator; 4] = std::array::from_fn(|l| &*sims[src[l]]);
    let t: [f64; 4] = view.map(|s| s.time_s);
    let h = F64x4(steps.map(|s| s.0));
    let t1 = steps.map(|s| s.1);
    let t_bits = t.map(f64::to_bits);
    let cached = match &cache.node {
        Some((node, s, tb)) if *s == src && *tb == t_bits => Some(node),
        _ => None,
    };
    let (y, node1) = match path {
        #[cfg(target_arch = "x86_64")]
        LanePath::V3 if LanePath::V3.available() => {
            // SAFETY: the CPU has AVX2 and FMA (checked just above).
            unsafe { lane_step_v3(view, cached, h, t1) }
        }
        _ => lane_step_portable(view, cached, h, t1),
    };
    cache.node = Some((node1, src, t1.map(f64::to_bits)));
    let mut out = [None, None, None, None];
    for (l, sim) in sims.iter_mut().enumerate() {
        if !active[l] {
            continue;
        }
        let mut yl = y.lane(l);
        out[l] = Some(match implausible(&yl) {
            // the state before the step stays
            Some(reason) => Err(CoreError::Diverged {
                time_s: t[l],
                reason,
            }),
            None => {
                yl.normalize_attitude();
                sim.state = yl;
                sim.time_s = t1[l];
                sim.step_count += 1;
                // the scalar cache no longer describes this instant
                sim.time_points[sim.current].0 = f64::NAN;
                Ok(())
            }
        });
    }
    out
}

/// [`lane_step`] compiled for AVX2 + FMA. FMA is enabled as a target feature only: the code
/// never calls `mul_add` and Rust never contracts `a * b + c`, so the numbers are those of
/// the portable build (the bit-identity tests run this path).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn lane_step_v3(
    sims: [&Simulator; 4],
    cached: Option<&TimePoint<F64x4>>,
    h: F64x4,
    t1: [f64; 4],
) -> (State<F64x4>, TimePoint<F64x4>) {
    lane_step(sims, cached, h, t1)
}

/// [`lane_step`] compiled for the build's target.
#[inline(never)]
fn lane_step_portable(
    sims: [&Simulator; 4],
    cached: Option<&TimePoint<F64x4>>,
    h: F64x4,
    t1: [f64; 4],
) -> (State<F64x4>, TimePoint<F64x4>) {
    lane_step(sims, cached, h, t1)
}

/// The RK4 step of [`Simulator::step`] in lanes: the nodes at t (unless `cached`), t + h/2
/// and t1, four derivatives and the update, each lane with its own step `h` ending at
/// `t1` ([`Simulator::next_step`]). Returns the new states (not yet checked or normalised)
/// and the t1 node. No closures on this path: everything is inlined into
/// the caller, so it is compiled with the caller's target features (AVX2 in
/// [`lane_step_v3`]).
#[inline(always)]
fn lane_step(
    sims: [&Simulator; 4],
    cached: Option<&TimePoint<F64x4>>,
    h: F64x4,
    t1: [f64; 4],
) -> (State<F64x4>, TimePoint<F64x4>) {
    let t = [
        sims[0].time_s,
        sims[1].time_s,
        sims[2].time_s,
        sims[3].time_s,
    ];
    let built;
    let tp0 = match cached {
        Some(tp) => tp,
        None => {
            built = lane_node(sims, t);
            &built
        }
    };
    let tp1 = lane_node(sims, t1);
    let h = h.0;
    let tp_half = lane_node(
        sims,
        [
            t[0] + 0.5 * h[0],
            t[1] + 0.5 * h[1],
            t[2] + 0.5 * h[2],
            t[3] + 0.5 * h[3],
        ],
    );
    let mut rhs = LaneRhs {
        sims,
        nodes: [tp0, &tp_half, &tp_half, &tp1],
    };
    let mut y = State::gather([
        &sims[0].state,
        &sims[1].state,
        &sims[2].state,
        &sims[3].state,
    ]);
    rk4_step_staged(&mut rhs, &mut y, F64x4(h));
    (y, tp1)
}

/// The time point of each lane's simulator at its time `t[l]`, side by side.
#[inline(always)]
fn lane_node(sims: [&Simulator; 4], t: [f64; 4]) -> TimePoint<F64x4> {
    let k = [
        &sims[0].kinematics,
        &sims[1].kinematics,
        &sims[2].kinematics,
        &sims[3].kinematics,
    ];
    let angles = KinematicsSchedule::evaluate_lanes(k, t);
    let abdomen = KinematicsSchedule::evaluate_abdomen_lanes(k, t);
    let e = |l: usize| external_inputs(&sims[l].wind, &sims[l].pulses, t[l]);
    let ext = [e(0), e(1), e(2), e(3)];
    sims[0]
        .model
        .time_point_lanes(&angles, &abdomen, &ExternalInputs::gather(&ext))
}

/// The right-hand side of the lane step at its three nodes.
struct LaneRhs<'a> {
    sims: [&'a Simulator; 4],
    nodes: [&'a TimePoint<F64x4>; 4],
}

impl StagedRhs<State<F64x4>> for LaneRhs<'_> {
    #[inline(always)]
    fn eval(&mut self, stage: usize, y: &State<F64x4>, dy: &mut StateDerivative<F64x4>) {
        self.sims[0]
            .model
            .derivative_at_lanes(self.nodes[stage], y, dy);
    }
}
