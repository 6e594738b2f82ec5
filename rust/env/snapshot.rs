//! Snapshots of a [`HoverEnv`] mid-episode: everything that changes while an episode runs,
//! as bytes, so an environment rebuilt from its configuration continues bit for bit
//! (pickling of the vector envs: no replay of the actions).
//!
//! What the episode's reset draws (randomised model, wind field, pulses) is not stored: the
//! random streams as they were at the episode's start regenerate it, then the dynamic
//! state is laid over it. Layout (little endian): magic `HMSNAP`, format version (u16),
//! the configuration's fingerprint (u64, [`config_fingerprint`]), then the fields in the
//! order of [`HoverEnv::snapshot`].
//!
//! A restore validates everything before it changes anything: the fingerprint equals the
//! environment's (a snapshot of another gust level, action set, flower or integration is
//! refused), every float is finite, the body states pass the simulator's state check with
//! a unit quaternion, the clock agrees with the control steps taken, the blends, pulses
//! and last action lie in their ranges, and what the episode's reset determines (the
//! nominal kinematics, the target) equals what this environment's reset gives.

use super::{HoverEnv, MAX_ACTION_DIM};
use crate::disturbance::{ForcePulse, PulseSchedule, WindField};
use crate::error::{CoreError, CoreResult};
use crate::kinematics::{AbdomenBlend, KinematicsSchedule, KinematicsTarget, WingModifiers};
use crate::sim::Snapshot;
use crate::state::{State, STATE_LEN};
use nalgebra::Vector3;
use rand_chacha::ChaCha8Rng;

const MAGIC: &[u8; 6] = b"HMSNAP";
/// Version 3: the configuration's fingerprint follows the version (version 2: the
/// abdomen's blend follows the wing kinematics' blend).
const VERSION: u16 = 3;
/// Bytes of one random stream: 32-byte seed, 8-byte stream id, 16-byte word position.
const RNG_BYTES: usize = 56;

fn invalid(reason: impl Into<String>) -> CoreError {
    CoreError::InvalidState {
        field: "snapshot".into(),
        reason: reason.into(),
    }
}

/// A 64-bit fingerprint of an environment's configuration (FNV-1a over its normalised
/// JSON): equal configurations have equal fingerprints, and a snapshot carries its
/// environment's, so it is restored only into an environment of the same configuration.
pub fn config_fingerprint(config: &super::EnvConfig) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in config.to_json().bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

/// `values` (named `what`) are all finite with magnitude at most `most`.
fn check_bounded(what: &str, values: &[f64], most: f64) -> CoreResult<()> {
    match values
        .iter()
        .position(|v| !(v.is_finite() && v.abs() <= most))
    {
        None => Ok(()),
        Some(i) => Err(invalid(format!(
            "{what}[{i}] = {} is not finite or beyond ±{most:e}",
            values[i]
        ))),
    }
}

/// The simulator's state check on `state` (named `what`) and a unit quaternion (as every
/// RK4 step leaves it, to rounding).
fn check_state(sim: &mut crate::sim::Simulator, what: &str, state: &State) -> CoreResult<()> {
    let q2 = state.attitude_norm_squared();
    if !((1.0 - 1e-9)..=(1.0 + 1e-9)).contains(&q2) {
        return Err(invalid(format!(
            "{what}: attitude quaternion not of unit length (|q|² = {q2:e})"
        )));
    }
    sim.set_state(state).map_err(|e| match e {
        CoreError::InvalidState { field, reason } => invalid(format!("{what}.{field}: {reason}")),
        other => other,
    })
}

/// The random stream of `bytes`, which must be exactly what [`Writer::rng`] writes for it
/// (a word position beyond the generator's 68-bit counter would be truncated silently).
fn stream(bytes: &[u8]) -> CoreResult<ChaCha8Rng> {
    let r = super::rng_from_bytes(bytes).ok_or_else(|| invalid("random stream"))?;
    let mut again = Writer::default();
    again.rng(&r);
    if again.0 != bytes {
        return Err(invalid(
            "random stream position beyond the generator's counter",
        ));
    }
    Ok(r)
}

/// Appends little-endian fields.
#[derive(Default)]
struct Writer(Vec<u8>);

impl Writer {
    fn f64s(&mut self, v: &[f64]) {
        for x in v {
            self.0.extend_from_slice(&x.to_le_bytes());
        }
    }
    fn u64(&mut self, v: u64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn flag(&mut self, v: bool) {
        self.0.push(u8::from(v));
    }
    fn rng(&mut self, r: &ChaCha8Rng) {
        self.0.extend_from_slice(&r.get_seed());
        self.u64(r.get_stream());
        self.0.extend_from_slice(&r.get_word_pos().to_le_bytes());
    }
    fn target(&mut self, t: &KinematicsTarget) {
        self.f64s(&[t.frequency_hz]);
        for m in [&t.right, &t.left] {
            self.f64s(&[
                m.stroke_offset_rad,
                m.stroke_scale,
                m.deviation_offset_rad,
                m.deviation_scale,
                m.feathering_offset_rad,
                m.feathering_scale,
            ]);
        }
    }
}

/// Reads what [`Writer`] wrote; running short is an error naming the snapshot.
struct Reader<'a>(&'a [u8]);

impl Reader<'_> {
    fn take(&mut self, n: usize) -> CoreResult<&[u8]> {
        if self.0.len() < n {
            return Err(invalid("truncated"));
        }
        let (head, rest) = self.0.split_at(n);
        self.0 = rest;
        Ok(head)
    }
    fn f64s<const N: usize>(&mut self) -> CoreResult<[f64; N]> {
        let mut out = [0.0; N];
        for v in out.iter_mut() {
            *v = f64::from_le_bytes(self.take(8)?.try_into().map_err(|_| invalid("f64"))?);
        }
        Ok(out)
    }
    fn u64(&mut self) -> CoreResult<u64> {
        Ok(u64::from_le_bytes(
            self.take(8)?.try_into().map_err(|_| invalid("u64"))?,
        ))
    }
    fn flag(&mut self) -> CoreResult<bool> {
        match self.take(1)?[0] {
            0 => Ok(false),
            1 => Ok(true),
            b => Err(invalid(format!("flag byte {b}"))),
        }
    }
    fn rng(&mut self) -> CoreResult<ChaCha8Rng> {
        stream(self.take(RNG_BYTES)?)
    }
    fn target(&mut self) -> CoreResult<KinematicsTarget> {
        let [frequency_hz] = self.f64s::<1>()?;
        let mut wing = || -> CoreResult<WingModifiers> {
            let [a, b, c, d, e, f] = self.f64s::<6>()?;
            Ok(WingModifiers {
                stroke_offset_rad: a,
                stroke_scale: b,
                deviation_offset_rad: c,
                deviation_scale: d,
                feathering_offset_rad: e,
                feathering_scale: f,
            })
        };
        let right = wing()?;
        let left = wing()?;
        Ok(KinematicsTarget {
            frequency_hz,
            right,
            left,
        })
    }
}

impl HoverEnv {
    /// Everything that changes during the current episode, as bytes (see the module doc).
    /// [`HoverEnv::restore`] on an environment of the same configuration continues exactly
    /// where this one is.
    pub fn snapshot(&self) -> Vec<u8> {
        let mut w = Writer::default();
        w.0.extend_from_slice(MAGIC);
        w.0.extend_from_slice(&VERSION.to_le_bytes());
        w.u64(config_fingerprint(&self.config));
        w.0.extend_from_slice(&self.episode_start_state());
        w.rng(&self.rng);
        w.rng(&self.noise_rng);
        let sim = self.sim.snapshot();
        w.f64s(&sim.state.to_array());
        w.f64s(&[sim.time_s]);
        w.u64(sim.step_count);
        w.f64s(&sim.kinematics.blend_values());
        w.f64s(&sim.kinematics.abdomen().values());
        // only a study disturbance replaces the episode's wind, and by calm air
        w.flag(sim.wind.is_calm());
        w.u64(sim.pulses.scheduled().len() as u64);
        for p in sim.pulses.scheduled() {
            w.f64s(&[p.start_s, p.duration_s]);
            w.f64s(p.force_body_n.as_slice());
            w.f64s(p.moment_body_nm.as_slice());
        }
        w.u64(self.control_steps);
        w.f64s(&self.prev_action);
        w.target(&self.nominal);
        w.f64s(self.target_position.as_slice());
        w.u64(self.history.len() as u64);
        for h in &self.history {
            w.f64s(&h.to_array());
        }
        w.u64(self.history_head as u64);
        w.flag(self.diverged);
        w.0
    }

    /// Continues from a [`HoverEnv::snapshot`] of an environment of the same configuration;
    /// a malformed snapshot, one of another configuration or one holding a value no
    /// episode of this environment can reach (see the module doc) is an InvalidState
    /// error naming `snapshot` and changes nothing.
    pub fn restore(&mut self, bytes: &[u8]) -> CoreResult<()> {
        *self = self.restored(bytes)?;
        Ok(())
    }

    /// This environment continued from `bytes` ([`HoverEnv::restore`]), `self` unchanged.
    pub fn restored(&self, bytes: &[u8]) -> CoreResult<HoverEnv> {
        let mut r = Reader(bytes);
        if r.take(MAGIC.len())? != MAGIC {
            return Err(invalid("not a hover-env snapshot"));
        }
        let version = u16::from_le_bytes(r.take(2)?.try_into().map_err(|_| invalid("version"))?);
        if version != VERSION {
            return Err(invalid(format!(
                "format version {version}, expected {VERSION}"
            )));
        }
        let fingerprint = r.u64()?;
        if fingerprint != config_fingerprint(&self.config) {
            return Err(invalid(
                "taken under another configuration (its fingerprint differs from this \
                 environment's: gust level, action set, flower, integration, …)",
            ));
        }
        let episode_start = r.take(2 * RNG_BYTES)?.to_vec();
        stream(&episode_start[..RNG_BYTES])?;
        stream(&episode_start[RNG_BYTES..])?;
        let (rng, noise_rng) = (r.rng()?, r.rng()?);
        let state = State::from_array(&r.f64s::<STATE_LEN>()?);
        let [time_s] = r.f64s::<1>()?;
        let step_count = r.u64()?;
        let blend = r.f64s::<{ KinematicsSchedule::BLEND_VALUES }>()?;
        let abdomen_blend = r.f64s::<{ AbdomenBlend::VALUES }>()?;
        let calm = r.flag()?;
        let n_pulses = r.u64()?;
        // each pulse is 64 bytes: a count the remaining bytes cannot hold is refused
        // before anything is allocated
        if n_pulses > (r.0.len() / 64) as u64 {
            return Err(invalid(format!("{n_pulses} pulses: truncated")));
        }
        let n_pulses = n_pulses as usize;
        let mut pulses = Vec::with_capacity(n_pulses);
        for _ in 0..n_pulses {
            let [start_s, duration_s, fx, fy, fz, mx, my, mz] = r.f64s::<8>()?;
            pulses.push(ForcePulse {
                start_s,
                duration_s,
                force_body_n: Vector3::new(fx, fy, fz),
                moment_body_nm: Vector3::new(mx, my, mz),
            });
        }
        let control_steps = r.u64()?;
        let prev_action = r.f64s::<MAX_ACTION_DIM>()?;
        let nominal = r.target()?;
        let target_position = r.f64s::<3>()?;
        if r.u64()? as usize != self.history.len() {
            return Err(invalid("sensing latency differs from this environment's"));
        }
        let mut history = self.history.clone();
        for h in history.iter_mut() {
            *h = State::from_array(&r.f64s::<STATE_LEN>()?);
        }
        let history_head = r.u64()?;
        let diverged = r.flag()?;
        if !r.0.is_empty() || history_head >= history.len() as u64 {
            return Err(invalid("trailing or inconsistent data"));
        }
        let history_head = history_head as usize;
        // the episode as its reset drew it, then the dynamic state over it
        let mut fresh = self.clone();
        fresh
            .reset_from_state(&episode_start)
            .map_err(|e| match e {
                CoreError::InvalidState { reason, .. } => {
                    invalid(format!("episode state: {reason}"))
                }
                other => other,
            })?;
        // every value checked before any is applied
        check_state(&mut fresh.sim, "state", &state)?;
        for (i, h) in history.iter().enumerate() {
            check_state(&mut fresh.sim, &format!("history[{i}]"), h)?;
        }
        let dt = fresh.sim.dt();
        let control_s = f64::from(fresh.steps_per_control) * dt;
        let expected_s = control_steps as f64 * control_s;
        // the clock is the sum of the RK4 steps taken: within rounding of the control
        // steps' span, less up to one control step if the episode diverged inside one,
        // more by up to one if the snapshot was taken inside a control step
        let slack = 1e-9 * expected_s + 1e-9 * dt;
        let lowest = expected_s - slack - if diverged { control_s } else { 0.0 };
        let highest = expected_s + control_s + slack;
        if !(time_s.is_finite() && time_s >= lowest.max(0.0) && time_s <= highest) {
            return Err(invalid(format!(
                "time {time_s} s does not follow from {control_steps} control steps of \
                 {control_s} s"
            )));
        }
        let f = fresh.nominal.frequency_hz;
        // the parameters blended from and to, and the phase (in [0, 2π)); the blend's
        // start and duration are times, checked below
        let n_blend = KinematicsSchedule::BLEND_VALUES;
        check_bounded(
            "kinematics blend",
            &blend[..n_blend - 3],
            10.0f64.max(4.0 * f),
        )?;
        check_bounded("kinematics blend phase", &blend[n_blend - 1..], 7.0)?;
        // the frequencies blended from and to: the first of each parameter set
        for i in [0, (KinematicsSchedule::BLEND_VALUES - 3) / 2] {
            if !(blend[i] > 0.0 && blend[i] <= 4.0 * f) {
                return Err(invalid(format!(
                    "kinematics blend frequency {} Hz is not in (0, 4 × {f}]",
                    blend[i]
                )));
            }
        }
        check_bounded(
            "abdomen blend",
            &abdomen_blend[..AbdomenBlend::VALUES - 2],
            10.0,
        )?;
        let durations = [
            blend[KinematicsSchedule::BLEND_VALUES - 2],
            abdomen_blend[AbdomenBlend::VALUES - 1],
        ];
        let starts = [
            blend[KinematicsSchedule::BLEND_VALUES - 3],
            abdomen_blend[AbdomenBlend::VALUES - 2],
        ];
        if durations
            .iter()
            .any(|d| !(0.0..=control_s * (1.0 + 1e-9)).contains(d))
            || starts
                .iter()
                .any(|s| !(0.0..=time_s + slack + dt).contains(s))
        {
            return Err(invalid(format!(
                "a blend starts at {starts:?} s and lasts {durations:?} s: outside the \
                 episode's clock or longer than a control step"
            )));
        }
        for (i, p) in pulses.iter().enumerate() {
            p.validate(&format!("pulses[{i}]"))
                .map_err(|e| invalid(e.to_string()))?;
        }
        let n_actions = fresh.action_dim;
        if let Some(i) = prev_action
            .iter()
            .enumerate()
            .position(|(i, a)| !(a.abs() <= 1.0 && (i < n_actions || *a == 0.0)))
        {
            return Err(invalid(format!(
                "last action[{i}] = {} is outside [-1, 1] or beyond the action set",
                prev_action[i]
            )));
        }
        // the cruise task's zero action follows the command: the schedule's at the
        // command of the control steps taken
        if nominal != fresh.cruise_nominal(control_steps) {
            return Err(invalid(
                "nominal kinematics differ from what the episode's reset gives",
            ));
        }
        let target = if fresh.config.flower.is_some() && control_steps > 0 {
            fresh.target_at(time_s)
        } else {
            fresh.target_position
        };
        if Vector3::from(target_position) != target {
            return Err(invalid("target position differs from the episode's"));
        }
        let mut kinematics = fresh.sim.kinematics().clone();
        kinematics.set_blend_values(&blend);
        let mut abdomen = AbdomenBlend::default();
        abdomen.set_values(&abdomen_blend);
        kinematics.set_abdomen(abdomen);
        let wind = if calm {
            WindField::calm()
        } else {
            fresh.sim.wind().clone()
        };
        // the episode's random pulses as its reset drew them (none after a study
        // disturbance, which calms the wind too), then the scheduled ones
        let mut schedule = PulseSchedule::default();
        if !calm {
            schedule.set_random(fresh.sim.snapshot().pulses.random().clone());
        }
        for p in pulses {
            schedule.push(p);
        }
        fresh.sim.restore(&Snapshot {
            state,
            time_s,
            step_count,
            kinematics,
            pulses: schedule,
            wind,
        });
        fresh.rng = rng;
        fresh.noise_rng = noise_rng;
        fresh.control_steps = control_steps;
        fresh.prev_action = prev_action;
        fresh.nominal = nominal;
        fresh.target_position = Vector3::from(target_position);
        fresh.history = history;
        fresh.history_head = history_head;
        fresh.diverged = diverged;
        Ok(fresh)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::disturbance::StudyDisturbance;
    use crate::env::{EnvConfig, GustLevel};

    fn config() -> EnvConfig {
        let mut c = EnvConfig {
            gust: GustLevel::Severe,
            ..Default::default()
        };
        c.sensors.velocity_noise = 0.02;
        c.sensors.latency_wingbeats = 0.5;
        c.randomisation.mass_fraction = 0.2;
        c
    }

    fn action(k: usize) -> [f64; 7] {
        std::array::from_fn(|i| (((i * 5 + k * 3) % 9) as f64 / 4.0 - 1.0) * 0.3)
    }

    fn run(env: &mut HoverEnv, from: usize, steps: usize) -> Vec<(f64, Vec<f32>)> {
        (from..from + steps)
            .map(|k| {
                let out = env.step(&action(k)).unwrap();
                let mut o = vec![0.0f32; env.obs_dim()];
                env.observe(&mut o);
                (out.reward, o)
            })
            .collect()
    }

    /// A restored environment continues bit for bit: mid-blend, with gusts, noise,
    /// latency and randomisation, after a second episode, and with a study pulse.
    #[test]
    fn restore_continues_bit_for_bit() {
        let mut a = HoverEnv::new(config(), 5).unwrap();
        run(&mut a, 0, 7);
        a.reset(None).unwrap();
        run(&mut a, 7, 3);
        let snap = a.snapshot();
        let mut b = HoverEnv::new(config(), 999).unwrap();
        b.restore(&snap).unwrap();
        assert_eq!(run(&mut a, 10, 12), run(&mut b, 10, 12));
        assert_eq!(a.simulator().state(), b.simulator().state());
        assert_eq!(b.snapshot(), a.snapshot());
        // a study disturbance (calm wind, one pulse) survives too
        a.set_study_disturbance(StudyDisturbance::from_name("longitudinal_2").unwrap(), 0.3);
        let mut c = HoverEnv::new(config(), 1).unwrap();
        c.restore(&a.snapshot()).unwrap();
        assert_eq!(run(&mut a, 0, 8), run(&mut c, 0, 8));
    }

    #[test]
    fn malformed_snapshots_are_refused_and_change_nothing() {
        let a = HoverEnv::new(config(), 5).unwrap();
        let snap = a.snapshot();
        let mut b = HoverEnv::new(config(), 6).unwrap();
        let before = b.snapshot();
        for bad in [
            &snap[..snap.len() - 1],
            &snap[1..],
            b"HMSNAP\x07\x00".as_slice(),
        ] {
            assert!(matches!(
                b.restore(bad),
                Err(CoreError::InvalidState { field, .. }) if field == "snapshot"
            ));
        }
        let mut longer = snap.clone();
        longer.push(0);
        assert!(b.restore(&longer).is_err());
        assert_eq!(b.snapshot(), before);
        let mut other = config();
        other.sensors.latency_wingbeats = 0.0;
        let mut c = HoverEnv::new(other, 5).unwrap();
        assert!(c.restore(&snap).is_err());
    }

    /// A snapshot of another configuration, and one whose state, clock or last action no
    /// episode reaches, are refused and change nothing.
    #[test]
    fn foreign_and_impossible_snapshots_are_refused() {
        let a = HoverEnv::new(config(), 5).unwrap();
        let snap = a.snapshot();
        let mut other = config();
        other.gust = GustLevel::Moderate;
        let mut b = HoverEnv::new(other, 5).unwrap();
        let before = b.snapshot();
        let err = b.restore(&snap).unwrap_err();
        assert!(err.to_string().contains("another configuration"), "{err}");
        assert_eq!(b.snapshot(), before);
        // the state's first float follows magic, version, fingerprint and four streams
        let state_at = 6 + 2 + 8 + 4 * RNG_BYTES;
        let time_at = state_at + 8 * STATE_LEN;
        let mut c = HoverEnv::new(config(), 7).unwrap();
        let before = c.snapshot();
        for (at, value) in [
            (state_at, f64::NAN),
            (state_at, 1e300),
            (time_at, f64::NAN),
            (time_at, 1.0),
        ] {
            let mut bad = snap.clone();
            bad[at..at + 8].copy_from_slice(&value.to_le_bytes());
            assert!(c.restore(&bad).is_err(), "{at} {value}");
            assert_eq!(c.snapshot(), before);
        }
        c.restore(&snap).unwrap();
        assert_eq!(c.snapshot(), snap);
    }

    /// The times of a long episode are within the checks' ranges: a snapshot 130 s in
    /// (a blend start beyond the parameters' bound of 4 f) restores.
    #[test]
    fn a_long_episode_restores() {
        let mut c = EnvConfig {
            gust: GustLevel::None,
            ..Default::default()
        };
        c.termination.max_wingbeats = 1e6;
        c.termination.max_tilt_deg = 180.0;
        c.termination.max_position_error_r = 1e6;
        let mut a = HoverEnv::new(c.clone(), 3).unwrap();
        let zero = [0.0; 7];
        while a.simulator().time() < 130.0 {
            a.step(&zero).unwrap();
        }
        let snap = a.snapshot();
        let mut b = HoverEnv::new(c, 4).unwrap();
        b.restore(&snap).unwrap();
        assert_eq!(b.snapshot(), snap);
    }
}
