//! Instruction counts of the scalar step (valgrind decodes the portable build,
//! not the AVX2 kernels): `callgrind_step sim N` runs 200 + N RK4 steps of the default
//! simulator, `callgrind_step env N` N control steps of the default hover env (its default
//! gusts) with zero actions, `callgrind_step scalar|portable|v3 N` N control steps of a
//! batch of 8 envs (gust none, one thread) on that lane path; each prints a number of the
//! final state (the batch modes also the wall time per control step).
//! `callgrind_step batch64 GUST N` runs N control steps of a batch of 64 envs in gust level
//! GUST (`none`, `light`, `moderate`, `severe`; scalar lane path, one thread, zero actions,
//! `SameStep` autoreset), and `callgrind_step reset GUST N` N resets of one hover env in
//! GUST (so `(I(N) − I(0)) / N` is the instructions of one reset, which draws the episode's
//! disturbances, its turbulence included). A last argument `uniform` or `reversal`, with
//! an optional `:STEPS` (`reversal:28`), sets the batch's step grid (default: the
//! environments'). Per step:
//!
//! ```text
//! cargo build --release --example callgrind_step
//! valgrind --tool=callgrind target/release/examples/callgrind_step sim 0     # I refs a
//! valgrind --tool=callgrind target/release/examples/callgrind_step sim 2000  # I refs b
//! # (b − a) / 2000 instructions per RK4 step
//! ```
use hawkmoth::config::ModelConfig;
use hawkmoth::env::{EnvConfig, HoverEnv};
use hawkmoth::sim::Simulator;
use std::hint::black_box;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let mode = args.get(1).map(String::as_str).unwrap_or("sim");
    let n: u64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(1000);
    match mode {
        "sim" => {
            let mut sim = Simulator::new(&ModelConfig::default()).unwrap();
            sim.run_steps(200).unwrap();
            let start = sim.snapshot();
            let mut left = n;
            while left > 0 {
                let k = left.min(2000);
                if sim.run_steps(k).is_err() {
                    sim.restore(&start);
                }
                left -= k;
            }
            println!("{:e}", black_box(sim.state().position.z));
        }
        "batch64" | "reset" => {
            use hawkmoth::batch::{Autoreset, BatchEnv, StepRecord};
            use hawkmoth::env::GustLevel;
            use hawkmoth::lanes::LanePath;
            let gust: GustLevel = args
                .get(2)
                .and_then(|g| serde_json::from_str(&format!("\"{g}\"")).ok())
                .expect("a gust level: none, light, moderate or severe");
            let n: u64 = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(100);
            let mut cfg = EnvConfig {
                gust,
                ..Default::default()
            };
            if let Some(spec) = args.get(4) {
                use hawkmoth::config::{IntegrationConfig, StepGrid};
                let (name, steps) = spec.split_once(':').unwrap_or((spec.as_str(), ""));
                let grid: StepGrid = serde_json::from_str(&format!("\"{name}\""))
                    .expect("a step grid: uniform or reversal");
                let mut integration = IntegrationConfig::on(grid);
                if let Ok(k) = steps.parse() {
                    integration.steps_per_wingbeat = k;
                }
                cfg.model.integration = integration;
            }
            if mode == "reset" {
                let mut env = HoverEnv::new(cfg, 0).unwrap();
                env.reset(Some(0)).unwrap();
                let start = std::time::Instant::now();
                for _ in 0..n {
                    env.reset(None).unwrap();
                }
                let us = start.elapsed().as_secs_f64() * 1e6 / n.max(1) as f64;
                println!("{us:.1} us per reset");
                return;
            }
            let k = 64;
            let seeds: Vec<u64> = (0..k as u64).collect();
            let mut b = BatchEnv::new(vec![cfg; k], &seeds, 1, Autoreset::SameStep).unwrap();
            b.set_lane_path(LanePath::from_name("scalar", "mode").unwrap())
                .unwrap();
            let (od, ad) = (b.obs_dim(), b.action_dim());
            let (mut obs, mut fin) = (vec![0.0f32; k * od], vec![0.0f32; k * od]);
            let mut rec = vec![StepRecord::default(); k];
            let a = vec![0.0; k * ad];
            b.reset(None, &mut obs).unwrap();
            let mut ended = 0usize;
            for _ in 0..n {
                b.step(black_box(&a), &mut obs, &mut fin, &mut rec).unwrap();
                ended += rec.iter().filter(|r| r.reset).count();
            }
            println!("{:e} {ended} episodes ended", black_box(obs[0]));
        }
        "scalar" | "portable" | "v3" => {
            // a batch of 8 envs, gust none, one thread, on the named lane path; prints
            // the wall time per control step too (the AVX2 kernels can only be timed)
            use hawkmoth::batch::{Autoreset, BatchEnv, StepRecord};
            use hawkmoth::env::GustLevel;
            use hawkmoth::lanes::LanePath;
            let k = 8;
            let cfg = EnvConfig {
                gust: GustLevel::None,
                ..Default::default()
            };
            let seeds: Vec<u64> = (0..k as u64).collect();
            let mut b = BatchEnv::new(vec![cfg; k], &seeds, 1, Autoreset::SameStep).unwrap();
            b.set_lane_path(LanePath::from_name(mode, "mode").unwrap())
                .unwrap();
            let (od, ad) = (b.obs_dim(), b.action_dim());
            let (mut obs, mut fin) = (vec![0.0f32; k * od], vec![0.0f32; k * od]);
            let mut rec = vec![StepRecord::default(); k];
            let a = vec![0.1; k * ad];
            b.reset(None, &mut obs).unwrap();
            let start = std::time::Instant::now();
            for _ in 0..n {
                b.step(black_box(&a), &mut obs, &mut fin, &mut rec).unwrap();
            }
            let us = start.elapsed().as_secs_f64() * 1e6 / n.max(1) as f64;
            println!(
                "{:e} {us:.1} us per control step of {k} envs",
                black_box(obs[0])
            );
        }
        _ => {
            let cfg = EnvConfig::default();
            let a = vec![0.0; cfg.action_set.dim()];
            let mut env = HoverEnv::new(cfg, 0).unwrap();
            env.reset(Some(0)).unwrap();
            let mut s = 0.0;
            for _ in 0..n {
                let o = env.step(black_box(&a)).unwrap();
                s += o.reward;
                if o.terminated || o.truncated {
                    env.reset(None).unwrap();
                }
            }
            println!("{s:e}");
        }
    }
}
