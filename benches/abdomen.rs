//! Criterion benchmarks of the abdomen segment's cost: one RK4 step and
//! one time point of the default model with the abdomen at rest (the rigid-body path),
//! held deflected (the general path, zero rates) and blending, paired in one run.

use criterion::{criterion_group, criterion_main, Criterion};
use hawkmoth::config::ModelConfig;
use hawkmoth::dynamics::ExternalInputs;
use hawkmoth::kinematics::{AbdomenAngles, AbdomenTarget};
use hawkmoth::sim::Simulator;
use std::hint::black_box;

fn bench_abdomen(c: &mut Criterion) {
    let cfg = ModelConfig::default();
    let target = AbdomenTarget {
        pitch_rad: 0.2,
        yaw_rad: -0.1,
    };
    for (name, held) in [
        ("at rest", None),
        ("held", Some(0.0)),
        ("blending", Some(1e9)),
    ] {
        let mut sim = Simulator::new(&cfg).unwrap();
        if let Some(duration) = held {
            // a blend of 1e9 s keeps blending (nonzero rates) for the whole benchmark
            sim.blend_abdomen(target, duration).unwrap();
        }
        let start = sim.snapshot();
        let mut k = 0u32;
        c.bench_function(&format!("RK4 step, abdomen {name}"), |b| {
            b.iter(|| {
                k += 1;
                if k.is_multiple_of(4000) {
                    sim.restore(&start);
                }
                sim.step().unwrap();
                black_box(sim.state().position.x)
            })
        });
    }
    let sim = Simulator::new(&cfg).unwrap();
    let model = sim.model().clone();
    let angles = sim.kinematics().evaluate(0.0123);
    let ext = ExternalInputs::default();
    let moving = AbdomenAngles {
        angle: [0.2, -0.1],
        rate: [3.0, -2.0],
        accel: [100.0, 50.0],
    };
    for (name, a) in [("at rest", AbdomenAngles::rest()), ("moving", moving)] {
        c.bench_function(&format!("time point, abdomen {name}"), |b| {
            b.iter(|| black_box(model.time_point_with_abdomen(black_box(&angles), &a, &ext)))
        });
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30).measurement_time(std::time::Duration::from_secs(3));
    targets = bench_abdomen
}
criterion_main!(benches);
