//! Bit-identity of the lane paths: whole episodes of the batch against single
//! environments, every dispatch path, and a fingerprint of the scalar path recorded before
//! the physics was made generic.

use crate::env::{EnvConfig, GustLevel, HoverEnv};

use crate::test_support::{action, batch_run_hash, env_run_hash};

/// Hash of every state component, reward and flag of `steps` control steps of a single
/// environment at `gust`, seed `seed`, with [`action`]s of env index `env`.
fn single_episode_hash(gust: GustLevel, seed: u64, env: usize, steps: usize) -> u64 {
    let mut cfg = EnvConfig {
        gust,
        ..Default::default()
    };
    // recorded on the uniform 40-step grid (the integrator before the reversal grid)
    cfg.model.integration = crate::config::IntegrationConfig::default();
    let mut e = HoverEnv::new(cfg, seed).unwrap();
    env_run_hash(&mut e, env, steps, |h, out| {
        h.word(out.terminated as u64 | (out.diverged as u64) << 1)
    })
}

/// The scalar path's trajectories, recorded with the scalar-only code before the lane types (commit
/// af43e4d): the generic physics instantiated for `f64` must reproduce them bit for bit.
#[test]
fn scalar_fingerprint_is_unchanged() {
    let mut got = vec![];
    for (gust, seed) in [
        (GustLevel::None, 3),
        (GustLevel::Moderate, 4),
        (GustLevel::Severe, 5),
    ] {
        got.push(single_episode_hash(gust, seed, seed as usize, 40));
    }
    println!("fingerprints {got:#x?}");
    assert_eq!(got, EXPECTED);
}

/// `none` as recorded at af43e4d; `moderate` and `severe` re-recorded at scenario stream
/// version 3 (a new turbulence realisation per episode) on a CPU with AVX and FMA (the
/// turbulence's FFT picks its kernels by CPU).
const EXPECTED: [u64; 3] = [
    0x0b19_fe8c_e047_c80a,
    0x5c5e_24c4_1343_c5a6,
    0xcc97_86dd_f715_743b,
];

use crate::batch::{Autoreset, BatchEnv, StepRecord};
use crate::config::ModelConfig;
use crate::dynamics::{AeroLoads, ExternalInputs, Model, TimePoint};
use crate::kinematics::{KinematicsConfig, KinematicsSchedule, KinematicsTarget, WingAngles};
use crate::lanes::{F64x4, LanePath};
use crate::state::State;
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Four wing angles side by side.
fn gather_angles(a: &[[WingAngles; 2]; 4]) -> [WingAngles<F64x4>; 2] {
    std::array::from_fn(|w| WingAngles {
        angle: std::array::from_fn(|i| F64x4(std::array::from_fn(|l| a[l][w].angle[i]))),
        rate: std::array::from_fn(|i| F64x4(std::array::from_fn(|l| a[l][w].rate[i]))),
        accel: std::array::from_fn(|i| F64x4(std::array::from_fn(|l| a[l][w].accel[i]))),
    })
}

fn lane_time_point(
    model: &Model,
    a: &[[WingAngles; 2]; 4],
    e: &[ExternalInputs; 4],
) -> TimePoint<F64x4> {
    model.time_point_lanes(
        &gather_angles(a),
        &crate::kinematics::AbdomenAngles::rest(),
        &ExternalInputs::gather(e),
    )
}

fn lane_derivative(
    model: &Model,
    tp: &TimePoint<F64x4>,
    y: &State<F64x4>,
) -> (State<F64x4>, AeroLoads<F64x4>) {
    let mut dy = State::zeros_lanes();
    let loads = model.derivative_at_lanes(tp, y, &mut dy);
    (dy, loads)
}

/// The same, compiled for AVX2 + FMA (the V3 kernels' code generation).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn lane_time_point_and_derivative_v3(
    model: &Model,
    a: &[[WingAngles; 2]; 4],
    e: &[ExternalInputs; 4],
    y: &State<F64x4>,
) -> (State<F64x4>, AeroLoads<F64x4>) {
    let tp = lane_time_point(model, a, e);
    lane_derivative(model, &tp, y)
}

fn random_angles(rng: &mut ChaCha8Rng) -> WingAngles {
    let at_rest = rng.random::<f64>() < 0.1;
    let mut r = |lo: f64, hi: f64| lo + (hi - lo) * rng.random::<f64>();
    let angle = [r(-1.5, 1.5), r(-0.5, 0.5), r(0.0, 3.1)];
    if at_rest {
        return WingAngles {
            angle,
            rate: [0.0; 3],
            accel: [0.0; 3],
        };
    }
    WingAngles {
        angle,
        rate: [r(-400.0, 400.0), r(-100.0, 100.0), r(-900.0, 900.0)],
        accel: [r(-1e5, 1e5), r(-3e4, 3e4), r(-3e5, 3e5)],
    }
}

/// A random case of one lane: wing angles (often symmetric, sometimes at rest), inputs
/// (often calm, sometimes with a signed zero), state (sometimes at rest).
fn random_case(rng: &mut ChaCha8Rng) -> ([WingAngles; 2], ExternalInputs, State) {
    let right = random_angles(rng);
    let left = if rng.random::<f64>() < 0.5 {
        right
    } else {
        random_angles(rng)
    };
    let mut v = |s: f64| {
        Vector3::new(
            s * (2.0 * rng.random::<f64>() - 1.0),
            s * (2.0 * rng.random::<f64>() - 1.0),
            s * (2.0 * rng.random::<f64>() - 1.0),
        )
    };
    let mut ext = ExternalInputs {
        force_body: v(0.02),
        moment_body: v(2e-4),
        wind_inertial: v(2.0),
    };
    let mut y = State {
        position: v(0.1),
        attitude: [0.0; 4],
        velocity: v(2.0),
        angular_velocity: v(40.0),
    };
    let q: [f64; 4] = std::array::from_fn(|_| 2.0 * rng.random::<f64>() - 1.0);
    let n = q.iter().map(|c| c * c).sum::<f64>().sqrt() * (0.95 + 0.1 * rng.random::<f64>());
    y.attitude = q.map(|c| c / n);
    let u = rng.random::<f64>();
    if u < 0.3 {
        ext.wind_inertial = Vector3::zeros();
    } else if u < 0.35 {
        ext.wind_inertial = Vector3::new(-0.0, 0.0, -0.0);
    }
    if rng.random::<f64>() < 0.1 {
        y.velocity = Vector3::zeros();
        y.angular_velocity = Vector3::zeros();
        ext.wind_inertial = Vector3::zeros();
    }
    ([right, left], ext, y)
}

/// Bits of a derivative and its loads, for comparison.
fn bits(dy: &State, loads: &AeroLoads) -> Vec<u64> {
    let mut b: Vec<u64> = dy.to_array().iter().map(|x| x.to_bits()).collect();
    for v in [
        loads.force,
        loads.moment,
        loads.wings[0].force,
        loads.wings[1].moment,
    ] {
        b.extend(v.iter().map(|x| x.to_bits()));
    }
    b
}

fn lane_loads(l: &AeroLoads<F64x4>, i: usize) -> AeroLoads {
    let v = |v: &Vector3<F64x4>| v.map(|c| c.0[i]);
    AeroLoads {
        wings: std::array::from_fn(|w| crate::aero::WingLoads {
            force: v(&l.wings[w].force),
            moment: v(&l.wings[w].moment),
        }),
        force: v(&l.force),
        moment: v(&l.moment),
    }
}

/// A lane derivative: the four states' derivatives and loads side by side.
type LaneOutcome = (State<F64x4>, AeroLoads<F64x4>);

/// Each lane of `portable` (and of `fast`, the AVX2 kernels' result where the CPU has
/// them) against `scalar(l)`, lane l's scalar derivative and loads: (lanes compared,
/// lanes whose bits differ).
fn lane_mismatches(
    portable: &LaneOutcome,
    fast: Option<&LaneOutcome>,
    mut scalar: impl FnMut(usize) -> (State, AeroLoads),
) -> (usize, usize) {
    let (mut compared, mut differ) = (0, 0);
    for l in 0..4 {
        let (dy, loads) = scalar(l);
        let want = bits(&dy, &loads);
        for got in std::iter::once(portable).chain(fast) {
            compared += 1;
            differ += (bits(&got.0.lane(l), &lane_loads(&got.1, l)) != want) as usize;
        }
    }
    (compared, differ)
}

/// 20,000 random four-lane derivative cases (5,000 groups of four): every component of the
/// derivative and of the aerodynamic loads equals the scalar one bit for bit, on the
/// portable lanes and on the AVX2/FMA-compiled lanes; for the default model and for
/// variants (no rotational force, a rate-dependent C_rot table, no symmetry window, the
/// effective-angle rotational rate); symmetric and asymmetric wing angles are both drawn.
#[test]
fn random_lane_derivatives_equal_the_scalar_ones_bit_for_bit() {
    let mut table = ModelConfig::default();
    table.aero.rotational_coefficient = crate::aero::RotationalCoefficient::Table {
        omega_hat: vec![-1.0, 0.0, 2.0],
        x0_hat: vec![0.0, 0.5],
        values: vec![vec![1.0, 1.5], vec![1.2, 1.7], vec![2.0, 2.2]],
    };
    let mut no_rot = ModelConfig::default();
    no_rot.aero.rotational_force = false;
    let mut no_window = ModelConfig::default();
    no_window.aero.symmetry_window_deg = 0.0;
    let mut effective = ModelConfig::default();
    effective.aero.rotational_rate = crate::conventions::RotationalRate::EffectiveAngle;
    let models: Vec<Model> = [ModelConfig::default(), table, no_rot, no_window, effective]
        .iter()
        .map(|c| Model::new(c).unwrap())
        .collect();
    let v3 = LanePath::V3.available();
    let mut rng = ChaCha8Rng::seed_from_u64(15);
    let (mut compared, mut differ) = (0usize, 0usize);
    for case in 0..5000 {
        let model = &models[if case < 3000 { 0 } else { 1 + case % 4 }];
        let cases: [_; 4] = std::array::from_fn(|_| random_case(&mut rng));
        let angles = cases.map(|c| c.0);
        let ext = cases.map(|c| c.1);
        let ys = cases.map(|c| c.2);
        let yl = State::gather([&ys[0], &ys[1], &ys[2], &ys[3]]);
        let tp = lane_time_point(model, &angles, &ext);
        let portable = lane_derivative(model, &tp, &yl);
        #[cfg(target_arch = "x86_64")]
        let fast =
            v3.then(|| unsafe { lane_time_point_and_derivative_v3(model, &angles, &ext, &yl) });
        #[cfg(not(target_arch = "x86_64"))]
        let fast: Option<LaneOutcome> = None;
        let (c, d) = lane_mismatches(&portable, fast.as_ref(), |l| {
            let mut dy = State::zeros();
            let loads = model.derivative(&ys[l], &angles[l], &ext[l], &mut dy);
            (dy, loads)
        });
        compared += c;
        differ += d;
    }
    assert_eq!(differ, 0, "{differ} of {compared} lane derivatives differ");
    assert_eq!(compared, 20_000 * if v3 { 2 } else { 1 });
}

/// Four schedules at their own times, some blending (also asymmetric wings and the
/// sinusoidal laws' libm path): the lane kinematics equal the scalar ones bit for bit.
#[test]
fn lane_kinematics_equal_the_scalar_ones() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for cfg in [KinematicsConfig::default(), KinematicsConfig::sinusoidal()] {
        for _ in 0..500 {
            let scheds: [KinematicsSchedule; 4] = std::array::from_fn(|_| {
                let mut s =
                    KinematicsSchedule::new(cfg.wing_laws(), KinematicsTarget::nominal(29.0));
                let mut t = KinematicsTarget::nominal(28.0 + 3.0 * rng.random::<f64>());
                t.right.stroke_offset_rad = 0.1 * rng.random::<f64>();
                if rng.random::<f64>() < 0.5 {
                    t.left = t.right;
                }
                let dur = if rng.random::<f64>() < 0.3 { 0.0 } else { 0.01 };
                s.blend_to(t, 0.005, dur).unwrap();
                s
            });
            let times: [f64; 4] = std::array::from_fn(|_| 0.03 * rng.random::<f64>());
            let lanes = KinematicsSchedule::evaluate_lanes(scheds.each_ref(), times);
            for l in 0..4 {
                let want = scheds[l].evaluate(times[l]);
                for w in 0..2 {
                    for i in 0..3 {
                        assert_eq!(lanes[w].angle[i].0[l].to_bits(), want[w].angle[i].to_bits());
                        assert_eq!(lanes[w].rate[i].0[l].to_bits(), want[w].rate[i].to_bits());
                        assert_eq!(lanes[w].accel[i].0[l].to_bits(), want[w].accel[i].to_bits());
                    }
                }
            }
        }
    }
}

fn batch_configs(n: usize, gust: GustLevel, mass_randomised: bool) -> Vec<EnvConfig> {
    (0..n)
        .map(|i| {
            let mut c = EnvConfig {
                gust,
                ..Default::default()
            };
            c.randomisation.frequency_fraction = 0.05;
            c.randomisation.trim_stroke_mean_deg = 2.0;
            if mass_randomised && i % 3 == 0 {
                c.randomisation.mass_fraction = 0.05;
            }
            c
        })
        .collect()
}

/// Hash of a batch run: every observation, final observation, record and state.
fn batch_hash(
    path: LanePath,
    n: usize,
    threads: usize,
    gust: GustLevel,
    mass_randomised: bool,
    steps: usize,
) -> u64 {
    let seeds: Vec<u64> = (0..n as u64).map(|i| 40 + 7 * i).collect();
    let mut b = BatchEnv::new(
        batch_configs(n, gust, mass_randomised),
        &seeds,
        threads,
        Autoreset::SameStep,
    )
    .unwrap();
    b.set_lane_path(path).unwrap();
    b.set_max_episode_steps(Some(17)).unwrap();
    batch_run_hash(&mut b, steps, |h, s| {
        for x in s.obs.iter().chain(s.fin) {
            h.word(x.to_bits() as u64);
        }
        for (i, r) in s.rec.iter().enumerate() {
            h.f64(r.outcome.reward);
            h.word(
                r.outcome.terminated as u64
                    | (r.outcome.truncated as u64) << 1
                    | (r.reset as u64) << 2,
            );
            for v in s.batch.env(i).simulator().state().to_array() {
                h.f64(v);
            }
        }
    })
}

/// Whole episodes (with resets) at every gust level: the batch gives the same bits on every
/// lane path, for group-filling and leftover sizes and 1 or 2 threads, with and without
/// mass randomisation (whose envs fall back to the scalar path), and equals single envs.
#[test]
fn batch_episodes_are_bit_identical_on_every_path() {
    let paths: Vec<LanePath> = LanePath::ALL
        .into_iter()
        .filter(|p| p.available())
        .collect();
    for gust in [GustLevel::None, GustLevel::Moderate, GustLevel::Severe] {
        for (n, threads, mass) in [(8, 2, false), (6, 1, false), (9, 2, true)] {
            let hashes: Vec<u64> = paths
                .iter()
                .map(|p| batch_hash(*p, n, threads, gust, mass, 40))
                .collect();
            assert!(
                hashes.iter().all(|h| *h == hashes[0]),
                "{gust:?} n={n}: {hashes:x?}"
            );
        }
    }
}

/// A lane that diverges mid-step keeps its last finite state, reports the divergence and
/// ends its episode, as on the scalar path, while its group's other lanes go on; a lane
/// parked at rest (zero velocities) steps like the others.
#[test]
fn a_diverging_lane_matches_the_scalar_path() {
    let run = |path: LanePath| {
        let n = 4;
        let mut b = BatchEnv::new(
            batch_configs(n, GustLevel::Moderate, false),
            &[1, 2, 3, 4],
            1,
            Autoreset::NextStep,
        )
        .unwrap();
        b.set_lane_path(path).unwrap();
        let (od, ad) = (b.obs_dim(), b.action_dim());
        let mut obs = vec![0.0f32; n * od];
        let mut fin = vec![0.0f32; n * od];
        let mut rec = vec![StepRecord::default(); n];
        b.reset(None, &mut obs).unwrap();
        let mut y = *b.env(2).simulator().state();
        y.velocity.x = 999.0; // beyond MAX_SPEED_MPS within the first RK4 steps
        b.env_mut(2).simulator_mut().set_state(&y).unwrap();
        let rest = State::rest();
        b.env_mut(0).simulator_mut().set_state(&rest).unwrap();
        let mut out = vec![];
        for step in 0..3 {
            let a: Vec<f64> = (0..n).flat_map(|i| action(i, step, ad)).collect();
            b.step(&a, &mut obs, &mut fin, &mut rec).unwrap();
            out.push((
                rec.clone(),
                obs.clone(),
                (0..n)
                    .map(|i| *b.env(i).simulator().state())
                    .collect::<Vec<_>>(),
            ));
        }
        out
    };
    let scalar = run(LanePath::Scalar);
    assert!(scalar[0].0[2].outcome.diverged && !scalar[0].0[1].outcome.diverged);
    assert!(scalar[1].0[2].autoreset_step);
    for p in [LanePath::Portable, LanePath::V3] {
        if p.available() {
            assert_eq!(run(p), scalar, "{p:?}");
        }
    }
}

// --- the abdomen segment --------------------------------------------------------------------

use crate::kinematics::AbdomenAngles;

/// Abdomen angles: at rest in about a third of the cases, else random angles, rates and
/// accelerations (sometimes a held angle: zero rates).
fn random_abdomen(rng: &mut ChaCha8Rng) -> AbdomenAngles {
    let u = rng.random::<f64>();
    if u < 0.35 {
        return AbdomenAngles::rest();
    }
    let mut r = |s: f64| s * (2.0 * rng.random::<f64>() - 1.0);
    let angle = [r(0.8), r(0.8)];
    if u < 0.5 {
        return AbdomenAngles {
            angle,
            ..AbdomenAngles::rest()
        };
    }
    AbdomenAngles {
        angle,
        rate: [r(60.0), r(60.0)],
        accel: [r(1e4), r(1e4)],
    }
}

/// The lane time point and derivative with the abdomen, compiled for AVX2 + FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn abdomen_lane_derivative_v3(
    model: &Model,
    a: &[[WingAngles; 2]; 4],
    abd: &AbdomenAngles<F64x4>,
    e: &[ExternalInputs; 4],
    y: &State<F64x4>,
) -> (State<F64x4>, AeroLoads<F64x4>) {
    let tp = model.time_point_lanes(&gather_angles(a), abd, &ExternalInputs::gather(e));
    lane_derivative(model, &tp, y)
}

/// 8,000 random four-lane cases with the abdomen at rest in some lanes and moving in the
/// others (all-rest, all-moving and mixed groups): every derivative and load equals the
/// scalar one (`derivative_with_abdomen`) bit for bit, on the portable and AVX2 lanes.
#[test]
fn random_lane_derivatives_with_the_abdomen_equal_the_scalar_ones() {
    let models = [
        Model::new(&ModelConfig::default()).unwrap(),
        Model::new(&{
            let mut c = ModelConfig::default();
            c.abdomen.joint_from_tip_over_length = Some(0.42);
            c.abdomen.joint_dorsal_offset_mm = 0.8;
            c
        })
        .unwrap(),
    ];
    let v3 = LanePath::V3.available();
    let mut rng = ChaCha8Rng::seed_from_u64(144);
    let (mut compared, mut differ, mut mixed) = (0usize, 0usize, 0usize);
    for case in 0..2000 {
        let model = &models[case % 2];
        let cases: [_; 4] = std::array::from_fn(|_| random_case(&mut rng));
        let abd: [AbdomenAngles; 4] = std::array::from_fn(|_| random_abdomen(&mut rng));
        let rest = abd.iter().filter(|a| a.at_rest_lanes()).count();
        mixed += (rest > 0 && rest < 4) as usize;
        let angles = cases.map(|c| c.0);
        let ext = cases.map(|c| c.1);
        let ys = cases.map(|c| c.2);
        let yl = State::gather([&ys[0], &ys[1], &ys[2], &ys[3]]);
        let al = AbdomenAngles::gather(&abd);
        let tp =
            model.time_point_lanes(&gather_angles(&angles), &al, &ExternalInputs::gather(&ext));
        let portable = lane_derivative(model, &tp, &yl);
        #[cfg(target_arch = "x86_64")]
        let fast =
            v3.then(|| unsafe { abdomen_lane_derivative_v3(model, &angles, &al, &ext, &yl) });
        #[cfg(not(target_arch = "x86_64"))]
        let fast: Option<LaneOutcome> = None;
        let (c, d) = lane_mismatches(&portable, fast.as_ref(), |l| {
            let mut dy = State::zeros();
            let loads =
                model.derivative_with_abdomen(&ys[l], &angles[l], &abd[l], &ext[l], &mut dy);
            (dy, loads)
        });
        compared += c;
        differ += d;
    }
    assert_eq!(differ, 0, "{differ} of {compared} lane derivatives differ");
    assert!(mixed > 500, "only {mixed} mixed groups");
}

/// Whole episodes of the abdomen action set (moving abdomen, resets, gusts): the batch gives
/// the same bits on every lane path (the scalar path is the scalar simulator), and the
/// abdomen really moved.
#[test]
fn abdomen_action_set_episodes_are_bit_identical_on_every_path() {
    let run = |path: LanePath, n: usize, threads: usize| {
        let cfgs: Vec<EnvConfig> = batch_configs(n, GustLevel::Moderate, false)
            .into_iter()
            .map(|mut c| {
                c.action_set = crate::env::ActionSet::Abdomen;
                c
            })
            .collect();
        let seeds: Vec<u64> = (0..n as u64).map(|i| 70 + i).collect();
        let mut b = BatchEnv::new(cfgs, &seeds, threads, Autoreset::SameStep).unwrap();
        b.set_lane_path(path).unwrap();
        b.set_max_episode_steps(Some(13)).unwrap();
        assert_eq!(b.action_dim(), 9);
        let mut moved = 0.0f64;
        let hash = batch_run_hash(&mut b, 30, |h, s| {
            for x in s.obs.iter().chain(s.fin) {
                h.word(x.to_bits() as u64);
            }
            for i in 0..n {
                for v in s.batch.env(i).simulator().state().to_array() {
                    h.f64(v);
                }
                let d = s.batch.env(i).simulator().diagnostics();
                moved = moved.max(d.abdomen_angles.angle[0].abs());
            }
        });
        (hash, moved)
    };
    let paths: Vec<LanePath> = LanePath::ALL
        .into_iter()
        .filter(|p| p.available())
        .collect();
    for (n, threads) in [(8, 2), (5, 1)] {
        let got: Vec<(u64, f64)> = paths.iter().map(|p| run(*p, n, threads)).collect();
        assert!(got.iter().all(|g| g.0 == got[0].0), "n={n}: {got:x?}");
        assert!(got[0].1 > 0.05, "the abdomen did not move: {}", got[0].1);
    }
}

/// On the reversal grid each lane takes its own step (lanes at different nodes of the grid
/// and one off it): four simulators stepped side by side end, bit for bit, where each one's
/// scalar steps end.
#[test]
fn lanes_at_different_grid_points_equal_their_scalar_steps() {
    use crate::config::{IntegrationConfig, StepGrid};
    use crate::sim::lanes::{step_lanes, LaneCache};
    use crate::sim::Simulator;
    let cfg = ModelConfig {
        integration: IntegrationConfig::on(StepGrid::Reversal),
        ..ModelConfig::default()
    };
    let start = |k: usize| {
        let mut s = Simulator::new(&cfg).unwrap();
        let mut y = s.state().to_array();
        y[7] = 0.05 * k as f64;
        y[11] = 2.0 - k as f64;
        s.set_state_vector(&y).unwrap();
        match k {
            0 => {}
            1 => s.run_steps(3).unwrap(),
            2 => s.set_time(0.37 * s.dt()).unwrap(),
            _ => s.run_steps(17).unwrap(),
        }
        s
    };
    let mut scalar: Vec<Simulator> = (0..4).map(start).collect();
    let mut lanes: Vec<Simulator> = (0..4).map(start).collect();
    let paths: Vec<LanePath> = LanePath::ALL
        .into_iter()
        .filter(|p| *p != LanePath::Scalar && p.available())
        .collect();
    let mut cache = LaneCache::default();
    for step in 0..30 {
        for s in scalar.iter_mut() {
            s.step().unwrap();
        }
        let path = paths[step % paths.len()];
        let [a, b, c, d] = &mut lanes[..] else {
            unreachable!()
        };
        for r in step_lanes(path, [a, b, c, d], [true; 4], &mut cache) {
            r.unwrap().unwrap();
        }
        for (s, l) in scalar.iter().zip(&lanes) {
            assert_eq!(s.state(), l.state(), "step {step}");
            assert_eq!(s.time().to_bits(), l.time().to_bits(), "step {step}");
        }
    }
    // the lanes did sit at different steps of the grid
    let h: Vec<f64> = lanes.iter().map(|s| s.step_at(s.time()).0).collect();
    assert!(h.windows(2).any(|w| w[0] != w[1]), "{h:?}");
}
