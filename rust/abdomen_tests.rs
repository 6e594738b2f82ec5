//! "Abdomen off" reproduces the code before the abdomen segment bit for bit:
//! trajectories of the simulator (free flight with blended asymmetric
//! kinematics and a pulse, a single-DOF run, no air and no gravity), of a single
//! environment with the extended action set and of the batch on its lane path, hashed and
//! compared with the values recorded on main at commit 4b02575, before the abdomen.

use crate::batch::{Autoreset, BatchEnv};
use crate::config::ModelConfig;
use crate::disturbance::ForcePulse;
use crate::dynamics::{Constraint, Dof};
use crate::env::{ActionSet, EnvConfig, GustLevel, HoverEnv};
use crate::kinematics::{KinematicsTarget, WingModifiers};
use crate::lanes::LanePath;
use crate::sim::Simulator;
use crate::test_support::{batch_run_hash, env_run_hash, hash_batch_states, Fnv};
use nalgebra::Vector3;

/// Hash of `steps` RK4 steps of a simulator of `cfg` under `constraint`, with three
/// blends of asymmetric wing kinematics and one force/moment pulse; every state and, every
/// tenth step, the momentum and energy.
fn sim_hash(cfg: &ModelConfig, constraint: Constraint, steps: usize) -> u64 {
    let mut sim = Simulator::new(cfg).unwrap();
    sim.set_constraint(constraint);
    let f = cfg.kinematics.frequency_hz;
    let t_beat = 1.0 / f;
    sim.add_pulse(ForcePulse {
        start_s: 0.3 * t_beat,
        duration_s: t_beat,
        force_body_n: Vector3::new(0.004, -0.002, 0.01),
        moment_body_nm: Vector3::new(1e-5, 2e-5, -1e-5),
    });
    let mut h = Fnv::new();
    for k in 0..steps {
        if k % 20 == 0 {
            let s = (k / 20) as f64;
            let target = KinematicsTarget {
                frequency_hz: f * (1.0 + 0.02 * s),
                right: WingModifiers {
                    stroke_offset_rad: 0.05 * s,
                    stroke_scale: 1.0 + 0.03 * s,
                    ..Default::default()
                },
                left: WingModifiers {
                    feathering_offset_rad: -0.04 * s,
                    deviation_offset_rad: 0.02 * s,
                    ..Default::default()
                },
            };
            sim.blend_kinematics(target, 10.0 * sim.dt()).unwrap();
        }
        sim.step().unwrap();
        for v in sim.state().to_array() {
            h.f64(v);
        }
        if k % 10 == 0 {
            let m = sim.diagnostics().momentum;
            for v in m.linear_momentum.iter().chain(m.angular_momentum.iter()) {
                h.f64(*v);
            }
            h.f64(m.kinetic_energy);
            for v in m.system_cm.iter() {
                h.f64(*v);
            }
        }
    }
    h.0
}

/// The default environment on the uniform 40-step grid (the grid the fingerprints were
/// recorded on, before the environments' default became the reversal grid).
fn uniform_env() -> EnvConfig {
    let mut cfg = EnvConfig::default();
    cfg.model.integration = crate::config::IntegrationConfig::default();
    cfg
}

/// Hash of a single environment's states and rewards (action set `set`, gust `gust`).
fn env_hash(set: ActionSet, gust: GustLevel, seed: u64, steps: usize) -> u64 {
    let cfg = EnvConfig {
        gust,
        action_set: set,
        ..uniform_env()
    };
    let mut e = HoverEnv::new(cfg, seed).unwrap();
    env_run_hash(&mut e, 1, steps, |_, _| {})
}

/// Hash of a batch of `n` default environments on lane path `path`.
fn batch_hash(path: LanePath, n: usize, steps: usize) -> u64 {
    let seeds: Vec<u64> = (0..n as u64).map(|i| 11 + 3 * i).collect();
    let cfgs = vec![
        EnvConfig {
            gust: GustLevel::Moderate,
            ..uniform_env()
        };
        n
    ];
    let mut b = BatchEnv::new(cfgs, &seeds, 1, Autoreset::SameStep).unwrap();
    b.set_lane_path(path).unwrap();
    batch_run_hash(&mut b, steps, |h, step| {
        for x in step.obs {
            h.word(x.to_bits() as u64);
        }
        hash_batch_states(h, step.batch);
    })
}

fn fingerprints() -> Vec<u64> {
    let free = ModelConfig::default();
    let mut vacuum = ModelConfig::default();
    vacuum.physics.gravity = false;
    vacuum.physics.aerodynamics = false;
    let mut got = vec![
        sim_hash(&free, Constraint::Free, 120),
        sim_hash(&free, Constraint::SingleDof(Dof::RotationY), 80),
        sim_hash(&vacuum, Constraint::Free, 120),
        env_hash(ActionSet::Extended, GustLevel::Severe, 9, 30),
        env_hash(ActionSet::Symmetric, GustLevel::Light, 2, 30),
    ];
    let path = if LanePath::V3.available() {
        LanePath::V3
    } else {
        LanePath::Portable
    };
    got.push(batch_hash(path, 5, 20));
    got
}

/// Trajectories with the abdomen off (the default: at rest, no abdomen action) are those
/// of the code before the abdomen segment, bit for bit.
#[test]
fn abdomen_off_reproduces_the_code_before_it_bit_for_bit() {
    let got = fingerprints();
    println!("abdomen-off fingerprints {got:#x?}");
    assert_eq!(got, ABDOMEN_OFF_EXPECTED);
}

/// Recorded on main at commit 4b02575 (before the abdomen segment); the three turbulent
/// entries (the env and batch hashes, gusts `severe`, `light` and the default `moderate`)
/// re-recorded at scenario stream version 3, whose episodes draw a new turbulence
/// realisation (the simulator entries are 4b02575's). The turbulence's FFT picks its
/// kernels by CPU (rustfft), so the turbulent entries hold for CPUs with AVX and FMA.
const ABDOMEN_OFF_EXPECTED: [u64; 6] = [
    0x470a_861d_9bd1_4a4e,
    0x6f18_59fd_73b8_275a,
    0xbce4_e22e_0244_401d,
    0x4485_418d_0094_1941,
    0x8854_305a_df35_040f,
    0xef82_a5df_8a86_fa4e,
];
