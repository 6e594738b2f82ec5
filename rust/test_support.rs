//! Helpers shared by the crate's bit-identity tests: an FNV-1a hasher over 64-bit words,
//! a deterministic action row, and the step loops of a single environment and of a batch
//! whose every step is fed to a hasher. The recorded fingerprints depend on the exact
//! order in which words are fed, so each caller says what it hashes per step.

use crate::batch::{BatchEnv, StepRecord};
use crate::env::{HoverEnv, StepOutcome};

/// FNV-1a over 64-bit words (each fed as its eight little-endian bytes).
pub(crate) struct Fnv(pub(crate) u64);

impl Fnv {
    /// The FNV-1a 64-bit offset basis.
    pub(crate) fn new() -> Self {
        Fnv(0xcbf2_9ce4_8422_2325)
    }
    /// Feeds the eight bytes of `w`.
    pub(crate) fn word(&mut self, w: u64) {
        for b in w.to_le_bytes() {
            self.0 ^= b as u64;
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    /// Feeds the bits of `x`.
    pub(crate) fn f64(&mut self, x: f64) {
        self.word(x.to_bits())
    }
}

/// An action row that differs by env, step and component, within [−1, 1].
pub(crate) fn action(env: usize, step: usize, dim: usize) -> Vec<f64> {
    (0..dim)
        .map(|k| (((env * 5 + step * 3 + k * 7) % 13) as f64 / 6.0 - 1.0) * 0.8)
        .collect()
}

/// Hash of `steps` control steps of `e` with the [`action`]s of env index `env`: after each
/// step every state component and the reward, then what `extra` feeds; the env is reset
/// when an episode ends.
pub(crate) fn env_run_hash(
    e: &mut HoverEnv,
    env: usize,
    steps: usize,
    mut extra: impl FnMut(&mut Fnv, &StepOutcome),
) -> u64 {
    let mut h = Fnv::new();
    for step in 0..steps {
        let out = e.step(&action(env, step, e.action_dim())).unwrap();
        for v in e.simulator().state().to_array() {
            h.f64(v);
        }
        h.f64(out.reward);
        extra(&mut h, &out);
        if out.terminated || out.truncated {
            e.reset(None).unwrap();
        }
    }
    h.0
}

/// The buffers of one batch step, as [`batch_run_hash`] hands them to its caller.
pub(crate) struct BatchStep<'a> {
    /// The batch after the step.
    pub(crate) batch: &'a BatchEnv,
    /// The observations, `n × obs_dim`.
    pub(crate) obs: &'a [f32],
    /// The final observations of the envs that ended, `n × obs_dim`.
    pub(crate) fin: &'a [f32],
    /// One record per env.
    pub(crate) rec: &'a [StepRecord],
}

/// Resets `b` (no seeds), runs `steps` steps with the [`action`]s of each env index and
/// returns the hash of what `each` feeds after every step.
pub(crate) fn batch_run_hash(
    b: &mut BatchEnv,
    steps: usize,
    mut each: impl FnMut(&mut Fnv, &BatchStep<'_>),
) -> u64 {
    let (n, od, ad) = (b.len(), b.obs_dim(), b.action_dim());
    let mut obs = vec![0.0f32; n * od];
    let mut fin = vec![0.0f32; n * od];
    let mut rec = vec![StepRecord::default(); n];
    b.reset(None, &mut obs).unwrap();
    let mut h = Fnv::new();
    for step in 0..steps {
        let a: Vec<f64> = (0..n).flat_map(|i| action(i, step, ad)).collect();
        b.step(&a, &mut obs, &mut fin, &mut rec).unwrap();
        let view = BatchStep {
            batch: b,
            obs: &obs,
            fin: &fin,
            rec: &rec,
        };
        each(&mut h, &view);
    }
    h.0
}

/// Feeds every state component of every env of `b`.
pub(crate) fn hash_batch_states(h: &mut Fnv, b: &BatchEnv) {
    for i in 0..b.len() {
        for v in b.env(i).simulator().state().to_array() {
            h.f64(v);
        }
    }
}
