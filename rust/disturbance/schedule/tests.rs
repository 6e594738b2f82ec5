use super::*;
use crate::disturbance::test_support::{config_field, weight, CBAR_M, WINGBEAT_S};

fn params(horizon_wingbeats: f64) -> RandomDisturbances {
    RandomDisturbances {
        gusts: GustParameters {
            pulse_rate_hz: 2.0,
            pulse_scale: 1.5,
            steady_wind_max_mps: 1.0,
            gust_rate_hz: 2.0,
            gust_peak_max_mps: 1.0,
            gust_duration_s: [0.05, 0.3],
            turbulence_intensity_mps: 0.2,
            turbulence_length_m: 1.0,
            quiet_start_wingbeats: 5.0,
        },
        horizon_s: horizon_wingbeats * WINGBEAT_S,
        wingbeat_s: WINGBEAT_S,
        weight_n: weight(),
        mean_chord_m: CBAR_M,
    }
}

fn quiet(p: &RandomDisturbances) -> f64 {
    p.gusts.quiet_start_wingbeats * p.wingbeat_s
}

/// What version 1 of the stream drew (the env's draw before the blocks): every event of
/// the window at once. Steady wind, gusts (unsorted), turbulence seed, pulses.
fn version_1(
    p: &RandomDisturbances,
    rng: &mut ChaCha8Rng,
) -> ([f64; 3], Vec<GustConfig>, u64, Vec<ForcePulse>) {
    let window = (p.horizon_s - quiet(p)).max(0.0);
    let heading = rng.random::<f64>() * TAU;
    let speed = rng.random::<f64>() * p.gusts.steady_wind_max_mps;
    let steady = [speed * heading.cos(), speed * heading.sin(), 0.0];
    let mut gusts = Vec::new();
    for _ in 0..poisson(rng, p.gusts.gust_rate_hz * window) {
        let dir: [f64; 3] = UnitSphere.sample(rng);
        let peak = p.gusts.gust_peak_max_mps * (0.3 + 0.7 * rng.random::<f64>());
        let dur = p.gusts.gust_duration_s[0]
            + (p.gusts.gust_duration_s[1] - p.gusts.gust_duration_s[0]) * rng.random::<f64>();
        gusts.push(GustConfig {
            start_s: quiet(p) + window * rng.random::<f64>(),
            duration_s: dur,
            peak_mps: [dir[0] * peak, dir[1] * peak, dir[2] * peak],
        });
    }
    let seed: u64 = rng.random();
    let mut pulses = Vec::new();
    for _ in 0..poisson(rng, p.gusts.pulse_rate_hz * window) {
        let fdir: [f64; 3] = UnitSphere.sample(rng);
        let mdir: [f64; 3] = UnitSphere.sample(rng);
        pulses.push(ForcePulse {
            start_s: quiet(p) + window * rng.random::<f64>(),
            duration_s: p.wingbeat_s,
            force_body_n: Vector3::from(fdir) * (2.0 * p.weight_n * p.gusts.pulse_scale),
            moment_body_nm: Vector3::from(mdir)
                * (0.1 * p.weight_n * p.mean_chord_m * p.gusts.pulse_scale),
        });
    }
    (steady, gusts, seed, pulses)
}

fn bits(v: Vector3<f64>) -> [u64; 3] {
    [v.x.to_bits(), v.y.to_bits(), v.z.to_bits()]
}

#[test]
fn windows_of_one_block_draw_exactly_what_version_1_drew() {
    // 150 wingbeats (the project's horizon), a window of exactly one block, and rates
    // up to the bound; the episode stream must end where version 1 left it.
    let one_block = (EVENT_BLOCK_S - 1e-6 + 5.0 * WINGBEAT_S) / WINGBEAT_S;
    for (horizon, rate) in [(150.0, 2.0), (3.0, 2.0), (one_block, 2.0), (150.0, 100.0)] {
        for seed in 0..6u64 {
            let mut p = params(horizon);
            p.gusts.pulse_rate_hz = rate;
            p.gusts.gust_rate_hz = rate * 0.5;
            let mut a = ChaCha8Rng::seed_from_u64(seed);
            a.random::<u64>(); // (the env draws its randomisation first)
            let mut b = a.clone();
            let (steady, gusts, turb_seed, pulses) = version_1(&p, &mut a);
            let d = p.draw(&mut b).unwrap();
            assert_eq!(a.get_word_pos(), b.get_word_pos(), "stream position");
            assert_eq!(d.wind.steady_mps(), Vector3::from(steady));
            assert_eq!(d.wind.turbulence_config().unwrap().seed, turb_seed);
            let mut expected: Vec<Gust> = gusts.iter().map(Gust::new).collect();
            gust::sort_by_start(&mut expected);
            assert_eq!(d.wind.gusts_between(f64::MIN, f64::MAX), expected);
            assert_eq!(d.pulses.pulses_between(f64::MIN, f64::MAX), pulses);
            assert_eq!(pulses.is_empty() || gusts.is_empty(), horizon < 5.0);
            // the summed wind and forces are the same bits as version 1's field (with the
            // turbulence of the same seed built for the same horizon, since version 3 an
            // episode field)
            let v1 = WindField::build(
                &WindConfig {
                    steady_mps: steady,
                    gusts,
                    turbulence: d.wind.turbulence_config().cloned(),
                },
                Some(p.horizon_s + 2.0 * p.wingbeat_s),
                None,
            )
            .unwrap();
            for i in 0..400 {
                let t = p.horizon_s * i as f64 / 400.0;
                assert_eq!(bits(d.wind.velocity(t)), bits(v1.velocity(t)), "t = {t}");
                let (mut f, mut m) = (Vector3::zeros(), Vector3::zeros());
                d.pulses.add_force_moment(t, &mut f, &mut m);
                let (mut f1, mut m1) = (Vector3::zeros(), Vector3::zeros());
                for q in &pulses {
                    let (df, dm) = q.force_moment(t);
                    f1 += df;
                    m1 += dm;
                }
                assert_eq!((bits(f), bits(m)), (bits(f1), bits(m1)), "t = {t}");
            }
        }
    }
}

#[test]
fn memory_does_not_grow_with_the_horizon() {
    // a horizon of 10⁹ wingbeats at the largest rates: drawn at once this would be
    // ≈ 3·10⁹ events (version 1 aborted); in blocks, a few thousand at a time
    let mut p = params(1e9);
    p.gusts.pulse_rate_hz = MAX_EVENT_RATE_HZ;
    p.gusts.gust_rate_hz = MAX_EVENT_RATE_HZ;
    let mut d = p.draw(&mut ChaCha8Rng::seed_from_u64(1)).unwrap();
    let block_bytes = |rate: f64, size: usize| (rate * EVENT_BLOCK_S * 1.2) as usize * size;
    let bound = MAX_CACHED_BLOCKS as usize
        * (block_bytes(MAX_EVENT_RATE_HZ, std::mem::size_of::<Gust>())
            + block_bytes(MAX_EVENT_RATE_HZ, std::mem::size_of::<ForcePulse>()))
        + 8192 * crate::disturbance::turbulence::CELL_BYTES
        + 4096;
    let mut most = 0;
    // walk through 40 blocks, one 25 µs step every 0.8 s
    let mut t = 0.0;
    while t < 40.0 * EVENT_BLOCK_S {
        d.wind.prepare(t, t + 25e-6);
        d.pulses.prepare(t, t + 25e-6);
        let _ = d.wind.velocity(t);
        most = most.max(d.wind.heap_bytes() + d.pulses.heap_bytes());
        t += 0.8;
    }
    assert!(most < bound, "{most} bytes, bound {bound}");
    // the same at a horizon of 2000 s: memory independent of the horizon
    let mut q = p.clone();
    q.horizon_s = 2000.0;
    let short = q.draw(&mut ChaCha8Rng::seed_from_u64(1)).unwrap();
    let long = p.draw(&mut ChaCha8Rng::seed_from_u64(1)).unwrap();
    let (s, l) = (
        short.wind.heap_bytes() + short.pulses.heap_bytes(),
        long.wind.heap_bytes() + long.pulses.heap_bytes(),
    );
    assert!(l <= s + s / 10, "{l} vs {s}");
}

#[test]
fn later_blocks_are_a_poisson_process_of_the_rate() {
    let mut p = params(1e9);
    p.gusts.pulse_rate_hz = 3.0;
    p.gusts.gust_rate_hz = 1.0;
    let d = p.draw(&mut ChaCha8Rng::seed_from_u64(5)).unwrap();
    let (t0, t1) = (quiet(&p), quiet(&p) + 100.0 * EVENT_BLOCK_S);
    let pulses = d.pulses.pulses_between(t0, t1);
    let gusts = d.wind.gusts_between(t0, t1);
    // counts within 4 standard deviations of rate × 3200 s
    for (n, rate) in [(pulses.len(), 3.0), (gusts.len(), 1.0)] {
        let mean = rate * (t1 - t0);
        assert!((n as f64 - mean).abs() < 4.0 * mean.sqrt(), "{n} vs {mean}");
    }
    // uniform in time: as many in each half of every block
    let early = pulses
        .iter()
        .filter(|q| ((q.start_s - t0) % EVENT_BLOCK_S) < 0.5 * EVENT_BLOCK_S)
        .count() as f64;
    let n = pulses.len() as f64;
    assert!(
        (early / n - 0.5).abs() < 4.0 * (0.25 / n).sqrt(),
        "{early} of {n}"
    );
    // blocks differ from each other and between episodes
    let block = |k: u64| {
        d.pulses
            .pulses_between(t0 + k as f64 * 32.0, t0 + (k + 1) as f64 * 32.0)
    };
    assert_ne!(block(1), block(2));
    let other = p.draw(&mut ChaCha8Rng::seed_from_u64(6)).unwrap();
    assert_ne!(other.pulses.pulses_between(t0 + 32.0, t0 + 64.0), block(1));
}

#[test]
fn evaluation_is_a_pure_function_of_time_across_blocks() {
    let mut p = params(1e6);
    p.gusts.gust_rate_hz = 20.0;
    p.gusts.gust_duration_s = [1.0, MAX_GUST_DURATION_S];
    p.gusts.pulse_rate_hz = 20.0;
    let fresh = p.draw(&mut ChaCha8Rng::seed_from_u64(9)).unwrap();
    let mut walked = fresh.clone();
    let times: Vec<f64> = (0..3000).map(|i| quiet(&p) + i as f64 * 0.05).collect();
    let sample = |d: &EpisodeDisturbances, t: f64| {
        let (mut f, mut m) = (Vector3::zeros(), Vector3::zeros());
        d.pulses.add_force_moment(t, &mut f, &mut m);
        (
            bits(d.wind.velocity(t)),
            bits(d.wind.acceleration(t)),
            bits(f),
            bits(m),
        )
    };
    let mut forward = Vec::new();
    for &t in &times {
        walked.wind.prepare(t, t + 0.01);
        walked.pulses.prepare(t, t + 0.01);
        forward.push(sample(&walked, t));
    }
    // without prepare (drawn afresh), and backwards after the walk (old blocks dropped)
    for (i, &t) in times.iter().enumerate().rev() {
        assert_eq!(sample(&fresh, t), forward[i], "t = {t}");
        assert_eq!(sample(&walked, t), forward[i], "t = {t}");
    }
    // long gusts reach across block boundaries and are summed there
    let edge = quiet(&p) + EVENT_BLOCK_S;
    let crossing = fresh
        .wind
        .gusts_between(edge - MAX_GUST_DURATION_S, edge)
        .into_iter()
        .filter(|g| g.end_s() > edge + 0.1)
        .count();
    assert!(crossing > 0);
    assert_ne!(fresh.wind.velocity(edge + 0.05), fresh.wind.steady_mps());
}

#[test]
fn rates_and_durations_are_bounded() {
    for bad in [
        -1.0,
        f64::NAN,
        f64::INFINITY,
        100.000_001,
        1e17,
        1e18,
        1e19,
        1e20,
    ] {
        assert_eq!(
            config_field(check_event_rate("x.rate", bad)),
            "x.rate",
            "{bad}"
        );
    }
    for ok in [0.0, 1e-9, 2.0, MAX_EVENT_RATE_HZ] {
        check_event_rate("x", ok).unwrap();
    }
    for bad in [
        [0.0, 1.0],
        [0.2, 0.1],
        [0.1, f64::INFINITY],
        [0.1, 10.5],
        [f64::NAN, 1.0],
    ] {
        assert_eq!(config_field(check_gust_durations("d", bad)), "d", "{bad:?}");
    }
    check_gust_durations("d", [0.05, 0.3]).unwrap();
    check_gust_durations("d", [MAX_GUST_DURATION_S; 2]).unwrap();
    const { assert!(MAX_GUST_DURATION_S <= EVENT_BLOCK_S) };
}

#[test]
fn zero_rates_and_windows_give_calm_and_no_pulses() {
    let mut p = params(150.0);
    p.gusts.steady_wind_max_mps = 0.0;
    p.gusts.turbulence_intensity_mps = 0.0;
    p.gusts.gust_peak_max_mps = 0.0;
    p.gusts.pulse_scale = 0.0;
    let d = p.draw(&mut ChaCha8Rng::seed_from_u64(2)).unwrap();
    assert!(d.wind.is_calm() && d.pulses.is_empty());
    let mut q = params(3.0);
    q.gusts.quiet_start_wingbeats = 10.0; // quiet start after the horizon: an empty window
    let d = q.draw(&mut ChaCha8Rng::seed_from_u64(2)).unwrap();
    assert!(d.pulses.is_empty());
    assert!(d.wind.gusts_between(f64::MIN, f64::MAX).is_empty());
    assert!(PulseStream::none().is_empty());
}

#[test]
fn an_env_with_a_huge_horizon_resets_with_bounded_memory() {
    // `max_wingbeats = 1e9` at moderate gusts aborted in WindField::new
    use crate::env::{EnvConfig, GustLevel, HoverEnv};
    let held = |wingbeats: f64| {
        let mut cfg = EnvConfig {
            gust: GustLevel::Severe,
            ..EnvConfig::default()
        };
        cfg.termination.max_wingbeats = wingbeats;
        let mut env = HoverEnv::new(cfg, 4).unwrap();
        for _ in 0..12 {
            env.step(&[0.0; 7]).unwrap();
        }
        env.reset(None).unwrap();
        let sim = env.simulator();
        sim.wind().heap_bytes() + sim.pulse_schedule().heap_bytes()
    };
    let (short, long) = (held(1e4), held(1e9));
    assert!(long <= short + 4096, "{long} vs {short}");
    assert!(long < 8192 * crate::disturbance::turbulence::CELL_BYTES + 64 * 1024);
    // at the project's horizon only the horizon's turbulence cells are held
    assert!(held(150.0) < 64 * 1024, "{}", held(150.0));
}
