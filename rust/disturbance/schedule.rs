//! The random disturbances of an episode: a steady wind, Poisson-distributed "1 − cosine"
//! gusts and force/moment pulses, and Dryden turbulence, drawn from the episode's random
//! stream ([`RandomDisturbances::draw`]).
//!
//! # Blocks: memory bounded whatever the horizon
//!
//! The disturbance window `[quiet_s, horizon_s]` is cut into blocks of [`EVENT_BLOCK_S`]
//! (32 s; the last one shorter). Each block holds a Poisson number of events (mean
//! rate × block length) at uniform start times in it: together a Poisson process of the
//! given rate over the whole window. A block is drawn only when the simulation reaches it,
//! and dropped when it has passed, so a stream holds at most a few blocks (at most
//! [`MAX_EVENT_RATE_HZ`] × 32 s events each) whatever the horizon; the state between blocks
//! is O(1) (the random stream's key and position). Any block can be drawn again from that
//! state, so the disturbances stay a pure function of time (a simulator may be restored to
//! any earlier snapshot).
//!
//! # Scenario stream, version 2
//!
//! The draws, in order, from the episode's random stream: steady wind heading and speed;
//! the first block of gusts (count, then per gust: direction, peak, duration, start); the
//! turbulence seed; the first block of pulses (count, then per pulse: force direction,
//! moment direction, start). Blocks after the first come from their own ChaCha8 streams
//! (same key as the episode's stream, a stream id hashed from the episode's stream position,
//! the component and the block index), so they never shift the episode's stream. Version 1
//! (before 2026-12) drew all events of the window at once in the same order: for every window
//! up to one block (horizons up to 32 s after the quiet start, ≈ 1000 wingbeats at the
//! default trim; the project uses 150) version 2 gives exactly the same bits, and the next
//! episode's stream is where version 1 left it. Longer windows get a different (equally
//! distributed) realisation; version 1 could not draw them at all beyond memory.

use std::f64::consts::TAU;
use std::fmt;

use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Poisson, UnitSphere};

use super::gust::{self, Gust};
use super::{DrydenConfig, ForcePulse, GustConfig, WindConfig, WindField};
use serde::{Deserialize, Serialize};

use super::join;
use crate::error::{require_non_negative, require_positive, CoreError, CoreResult};

/// Version of the scenario stream (what a seed draws; see the module docs): 2, block-wise
/// lazy draws, bit-identical to version 1 for windows up to [`EVENT_BLOCK_S`].
pub const SCENARIO_STREAM_VERSION: u32 = 2;

/// Length of one block of random events, s: 32 s (≈ 1000 wingbeats at the default trim), so
/// every horizon the project uses fits one block and draws exactly what version 1 drew.
pub const EVENT_BLOCK_S: f64 = 32.0;

/// Largest accepted rate of random pulses or gusts, Hz (events per second): 100. The named
/// levels use at most 2 Hz; a pulse lasts one wingbeat (34 ms), so at 100 Hz about 3.4
/// pulses overlap at any time and the forcing is continuous noise, which the turbulence
/// models better. The bound keeps a block at about 3200 events (≈ 150 KiB).
pub const MAX_EVENT_RATE_HZ: f64 = 100.0;

/// Longest accepted random gust, s: 10 (the named levels use 0.05–0.3 s; a 10 s gust is a
/// change of the steady wind). It keeps every gust within one block of its start.
pub const MAX_GUST_DURATION_S: f64 = 10.0;

/// Most blocks a stream keeps drawn at once (the block of the current step and the ones
/// whose events may still act).
const MAX_CACHED_BLOCKS: u64 = 3;

/// Checks a random event rate: finite, in `[0, MAX_EVENT_RATE_HZ]` Hz; the error names
/// `field`.
pub fn check_event_rate(field: &str, rate_hz: f64) -> CoreResult<()> {
    require_non_negative(field, rate_hz)?;
    if rate_hz > MAX_EVENT_RATE_HZ {
        return Err(CoreError::config(
            field,
            format!(
                "must be <= {MAX_EVENT_RATE_HZ} Hz (events per second), got {rate_hz}: above \
                 that the events overlap into continuous forcing (use the turbulence)"
            ),
        ));
    }
    Ok(())
}

/// Checks a random gust duration range `[min, max]`: `0 < min <= max <=
/// MAX_GUST_DURATION_S` s; the error names `field`.
pub fn check_gust_durations(field: &str, range_s: [f64; 2]) -> CoreResult<()> {
    require_positive(field, range_s[0])?;
    require_positive(field, range_s[1])?;
    if range_s[1] < range_s[0] {
        return Err(CoreError::config(
            field,
            "must be [min, max] with max >= min",
        ));
    }
    if range_s[1] > MAX_GUST_DURATION_S {
        return Err(CoreError::config(
            field,
            format!(
                "the longest gust must be <= {MAX_GUST_DURATION_S} s, got {}: a longer gust is \
                 a change of the steady wind",
                range_s[1]
            ),
        ));
    }
    Ok(())
}

/// The random disturbances of an episode, drawn at each reset from the episode seed (the
/// env's `gust_parameters`; its named gust levels are in [`crate::env::GustLevel`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GustParameters {
    /// Mean number of force/moment pulses per second (Poisson), in [0, 100] Hz. Each is one
    /// wingbeat long, shaped like the study's, in a random body-frame direction.
    pub pulse_rate_hz: f64,
    /// Pulse magnitude relative to the study's (2 W force, 0.1 W c̄ moment).
    pub pulse_scale: f64,
    /// Largest steady wind speed, m/s (uniform in [0, max], random horizontal heading).
    pub steady_wind_max_mps: f64,
    /// Mean number of "1 − cosine" gusts per second (Poisson), in [0, 100] Hz.
    pub gust_rate_hz: f64,
    /// Largest gust peak speed, m/s (uniform in [0.3 max, max], random direction).
    pub gust_peak_max_mps: f64,
    /// Gust duration range `[min, max]`, s, `0 < min ≤ max ≤ 10`.
    pub gust_duration_s: [f64; 2],
    /// Dryden turbulence intensity σ on each axis, m/s (0: none).
    pub turbulence_intensity_mps: f64,
    /// Dryden length scale, m.
    pub turbulence_length_m: f64,
    /// No disturbance during the first this many wingbeats.
    pub quiet_start_wingbeats: f64,
}

impl GustParameters {
    /// Checks every field; errors are config errors naming `"{prefix}.{field}"`: rates in
    /// [0, [`MAX_EVENT_RATE_HZ`]], durations as [`check_gust_durations`], the rest finite
    /// and non-negative (the length scale positive).
    pub fn validate(&self, prefix: &str) -> CoreResult<()> {
        let f = |name: &str| join(prefix, name);
        check_event_rate(&f("pulse_rate_hz"), self.pulse_rate_hz)?;
        require_non_negative(&f("pulse_scale"), self.pulse_scale)?;
        require_non_negative(&f("steady_wind_max_mps"), self.steady_wind_max_mps)?;
        check_event_rate(&f("gust_rate_hz"), self.gust_rate_hz)?;
        require_non_negative(&f("gust_peak_max_mps"), self.gust_peak_max_mps)?;
        check_gust_durations(&f("gust_duration_s"), self.gust_duration_s)?;
        require_non_negative(
            &f("turbulence_intensity_mps"),
            self.turbulence_intensity_mps,
        )?;
        require_positive(&f("turbulence_length_m"), self.turbulence_length_m)?;
        require_non_negative(&f("quiet_start_wingbeats"), self.quiet_start_wingbeats)
    }
}

/// Everything an episode's random disturbances are drawn from: the gust parameters, the
/// horizon and the model's scales.
#[derive(Debug, Clone, PartialEq)]
pub struct RandomDisturbances {
    /// Rates, magnitudes and durations (validated by [`GustParameters::validate`]).
    pub gusts: GustParameters,
    /// End of the episode (its time limit), s; events start before it.
    pub horizon_s: f64,
    /// One wingbeat (the duration of each pulse and the unit of the quiet start), s.
    pub wingbeat_s: f64,
    /// Weight W of the moth, N (the pulse force unit).
    pub weight_n: f64,
    /// Mean chord c̄, m (with W, the pulse moment unit).
    pub mean_chord_m: f64,
}

/// What [`RandomDisturbances::draw`] gives: the wind field (its gusts drawn lazily) and the
/// pulses (drawn lazily).
#[derive(Debug, Clone)]
pub struct EpisodeDisturbances {
    /// Steady wind, gusts and turbulence.
    pub wind: WindField,
    /// Body-frame force/moment pulses.
    pub pulses: PulseStream,
}

/// Stream salt of the gust blocks.
const GUST_SALT: u64 = 0x6775_7374_0000_0001;
/// Stream salt of the pulse blocks.
const PULSE_SALT: u64 = 0x7075_6c73_0000_0002;

impl RandomDisturbances {
    /// Draws the episode's disturbances from `rng` (see the module docs for the order). The
    /// first block of events is drawn now; `rng` advances past it exactly as version 1 of
    /// the stream did.
    pub fn draw(&self, rng: &mut ChaCha8Rng) -> CoreResult<EpisodeDisturbances> {
        let g = &self.gusts;
        let quiet = g.quiet_start_wingbeats * self.wingbeat_s;
        let window = (self.horizon_s - quiet).max(0.0);
        let position = rng.get_word_pos();
        let key = rng.get_seed();
        let mut wind = WindConfig::default();
        let heading = rng.random::<f64>() * TAU;
        let speed = rng.random::<f64>() * g.steady_wind_max_mps;
        wind.steady_mps = [speed * heading.cos(), speed * heading.sin(), 0.0];
        if wind.steady_mps.iter().all(|v| *v == 0.0) {
            // (−0 and 0 give the same wind; keep +0 so sums are those of a calm field)
            wind.steady_mps = [0.0; 3];
        }
        let gusts = EventStream::start(
            GustLaw {
                peak_max_mps: g.gust_peak_max_mps,
                duration_s: g.gust_duration_s,
            },
            g.gust_rate_hz,
            quiet,
            window,
            Blocks::key(key, position, GUST_SALT),
            rng,
        );
        let turbulence_seed: u64 = rng.random();
        if g.turbulence_intensity_mps > 0.0 {
            let mut t = DrydenConfig {
                intensity_mps: [g.turbulence_intensity_mps; 3],
                length_scale_m: [g.turbulence_length_m; 3],
                seed: turbulence_seed,
                ..Default::default()
            };
            t.convection_heading_rad = heading;
            t.airspeed_mps = speed.max(t.airspeed_mps);
            wind.turbulence = Some(t);
        }
        let scale = g.pulse_scale;
        let pulses = EventStream::start(
            PulseLaw {
                duration_s: self.wingbeat_s,
                force_n: 2.0 * self.weight_n * scale,
                moment_nm: 0.1 * self.weight_n * self.mean_chord_m * scale,
            },
            g.pulse_rate_hz,
            quiet,
            window,
            Blocks::key(key, position, PULSE_SALT),
            rng,
        );
        // the turbulence keeps the cells up to the end of the last control step
        let cover = self.horizon_s + 2.0 * self.wingbeat_s;
        let wind = WindField::build(&wind, Some(cover), Some(gusts))?;
        Ok(EpisodeDisturbances {
            wind,
            pulses: PulseStream(pulses),
        })
    }
}

/// A Poisson-distributed count of mean `mean` (0 for a non-positive or unusable mean; the
/// validated rates keep it below 3200).
fn poisson(rng: &mut ChaCha8Rng, mean: f64) -> usize {
    if mean <= 0.0 {
        return 0;
    }
    Poisson::new(mean)
        .map(|p| p.sample(rng) as usize)
        .unwrap_or(0)
}

/// How one kind of event is drawn.
pub(crate) trait Law: Clone + fmt::Debug {
    /// The prepared event.
    type Event: Copy + fmt::Debug;
    /// Draws one event starting uniformly in `[start_s, start_s + len_s)`.
    fn draw(&self, rng: &mut ChaCha8Rng, start_s: f64, len_s: f64) -> Self::Event;
    /// Puts a block's events in evaluation order (and drops those that do nothing).
    fn finish(events: &mut Vec<Self::Event>);
    /// Start time of an event, s.
    fn start_s(event: &Self::Event) -> f64;
    /// Longest duration of an event, s.
    fn max_duration_s(&self) -> f64;
    /// Whether every event is zero (the stream then does nothing).
    fn is_null(&self) -> bool;
}

/// Random "1 − cosine" gusts.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct GustLaw {
    peak_max_mps: f64,
    duration_s: [f64; 2],
}

impl Law for GustLaw {
    type Event = Gust;

    fn draw(&self, rng: &mut ChaCha8Rng, start_s: f64, len_s: f64) -> Gust {
        let dir: [f64; 3] = UnitSphere.sample(rng);
        let peak = self.peak_max_mps * (0.3 + 0.7 * rng.random::<f64>());
        let dur =
            self.duration_s[0] + (self.duration_s[1] - self.duration_s[0]) * rng.random::<f64>();
        Gust::new(&GustConfig {
            start_s: start_s + len_s * rng.random::<f64>(),
            duration_s: dur,
            peak_mps: [dir[0] * peak, dir[1] * peak, dir[2] * peak],
        })
    }

    fn finish(events: &mut Vec<Gust>) {
        events.retain(|g| g.half_peak != Vector3::zeros());
        gust::sort_by_start(events);
    }

    fn start_s(event: &Gust) -> f64 {
        event.start
    }

    fn max_duration_s(&self) -> f64 {
        self.duration_s[1]
    }

    fn is_null(&self) -> bool {
        self.peak_max_mps == 0.0
    }
}

/// Random body-frame force/moment pulses of one wingbeat, in random directions.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct PulseLaw {
    duration_s: f64,
    /// Peak force, N.
    force_n: f64,
    /// Peak moment, N·m.
    moment_nm: f64,
}

impl Law for PulseLaw {
    type Event = ForcePulse;

    fn draw(&self, rng: &mut ChaCha8Rng, start_s: f64, len_s: f64) -> ForcePulse {
        let fdir: [f64; 3] = UnitSphere.sample(rng);
        let mdir: [f64; 3] = UnitSphere.sample(rng);
        ForcePulse {
            start_s: start_s + len_s * rng.random::<f64>(),
            duration_s: self.duration_s,
            force_body_n: Vector3::from(fdir) * self.force_n,
            moment_body_nm: Vector3::from(mdir) * self.moment_nm,
        }
    }

    /// Kept in draw order (the order the forces are summed in).
    fn finish(_events: &mut Vec<ForcePulse>) {}

    fn start_s(event: &ForcePulse) -> f64 {
        event.start_s
    }

    fn max_duration_s(&self) -> f64 {
        self.duration_s
    }

    fn is_null(&self) -> bool {
        self.force_n == 0.0 && self.moment_nm == 0.0
    }
}

/// Where the blocks after the first draw from: the episode stream's key and a stream id.
#[derive(Clone, Copy, PartialEq, Eq)]
struct Blocks {
    key: [u8; 32],
    base: u64,
}

impl fmt::Debug for Blocks {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Blocks")
            .field("base", &self.base)
            .finish_non_exhaustive()
    }
}

/// SplitMix64's finaliser: a bijective 64-bit mix.
fn mix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

impl Blocks {
    fn key(key: [u8; 32], position: u128, salt: u64) -> Blocks {
        let base = mix64(mix64(position as u64) ^ mix64((position >> 64) as u64 ^ salt));
        Blocks { key, base }
    }

    /// The random stream of block `k` ≥ 1.
    fn rng(&self, k: u64) -> ChaCha8Rng {
        let mut r = ChaCha8Rng::from_seed(self.key);
        r.set_stream(mix64(self.base ^ mix64(k)));
        r
    }
}

/// A Poisson stream of events over a window, drawn block by block (see the module docs).
#[derive(Debug, Clone)]
pub(crate) struct EventStream<L: Law> {
    law: L,
    rate_hz: f64,
    /// Start of the window, s.
    origin_s: f64,
    /// Length of the window, s.
    window_s: f64,
    /// Number of blocks (the last may be shorter).
    blocks: u64,
    /// Blocks an event may reach beyond its own.
    lookback: u64,
    /// The episode stream as it was before the first block's draws.
    first: ChaCha8Rng,
    later: Blocks,
    /// Index of `cached[0]`.
    cached_from: u64,
    /// Drawn blocks `cached_from …`, in order.
    cached: Vec<Vec<L::Event>>,
}

/// The random gusts of an episode (inside its [`WindField`]).
pub(crate) type GustStream = EventStream<GustLaw>;

impl<L: Law> EventStream<L> {
    /// The stream over `[origin_s, origin_s + window_s]`, drawing its first block from
    /// `rng` now (always, even if the events then do nothing, so `rng` advances as in
    /// version 1).
    fn start(
        law: L,
        rate_hz: f64,
        origin_s: f64,
        window_s: f64,
        later: Blocks,
        rng: &mut ChaCha8Rng,
    ) -> Self {
        let blocks = if window_s > 0.0 {
            (window_s / EVENT_BLOCK_S).ceil().max(1.0) as u64
        } else {
            0
        };
        let lookback = (law.max_duration_s() / EVENT_BLOCK_S)
            .ceil()
            .clamp(1.0, 1e6) as u64;
        let mut stream = EventStream {
            law,
            rate_hz,
            origin_s,
            window_s,
            blocks,
            lookback,
            first: rng.clone(),
            later,
            cached_from: 0,
            cached: Vec::new(),
        };
        if blocks > 0 {
            let first = stream.draw_from(0, rng);
            stream.cached.push(first);
        }
        if stream.is_empty() {
            stream.blocks = 0;
            stream.cached.clear();
        }
        stream
    }

    /// Whether the stream never produces an event that acts.
    pub(crate) fn is_empty(&self) -> bool {
        self.blocks == 0 || self.rate_hz <= 0.0 || self.law.is_null()
    }

    /// Start time (s) and length (s) of block `k`.
    fn block_span(&self, k: u64) -> (f64, f64) {
        let start = k as f64 * EVENT_BLOCK_S;
        let len = if k + 1 >= self.blocks {
            self.window_s - start
        } else {
            EVENT_BLOCK_S
        };
        (self.origin_s + start, len)
    }

    /// Draws block `k`'s events from `rng`.
    fn draw_from(&self, k: u64, rng: &mut ChaCha8Rng) -> Vec<L::Event> {
        let (start, len) = self.block_span(k);
        let n = poisson(rng, self.rate_hz * len);
        let mut events = Vec::with_capacity(n.min(1 << 16));
        for _ in 0..n {
            events.push(self.law.draw(rng, start, len));
        }
        L::finish(&mut events);
        events
    }

    /// Draws block `k` afresh from its own stream.
    fn draw_block(&self, k: u64) -> Vec<L::Event> {
        if k == 0 {
            self.draw_from(0, &mut self.first.clone())
        } else {
            self.draw_from(k, &mut self.later.rng(k))
        }
    }

    /// The block of time `t` (`blocks` after the window's end; None before its start or
    /// for NaN).
    fn block_of(&self, t: f64) -> Option<u64> {
        let x = (t - self.origin_s) / EVENT_BLOCK_S;
        if x >= 0.0 {
            Some((x.floor() as u64).min(self.blocks))
        } else {
            None
        }
    }

    /// The blocks whose events may act at times in `[t0, t1]`, or None.
    fn blocks_acting(&self, t0: f64, t1: f64) -> Option<(u64, u64)> {
        if self.blocks == 0 {
            return None;
        }
        let hi = self.block_of(t1)?.min(self.blocks - 1);
        let lo = self
            .block_of(t0)
            .map_or(0, |b| b.saturating_sub(self.lookback))
            .min(hi);
        Some((lo, hi))
    }

    /// Draws the blocks acting in `[t0, t1]` (s) and drops the others, keeping at most
    /// [`MAX_CACHED_BLOCKS`] (+ the lookback).
    pub(crate) fn prepare(&mut self, t0: f64, t1: f64) {
        let Some((lo, hi)) = self.blocks_acting(t0, t1) else {
            return;
        };
        let lo = lo.max(hi.saturating_sub(MAX_CACHED_BLOCKS + self.lookback - 2));
        let cached_to = self.cached_from + self.cached.len() as u64;
        if lo == self.cached_from && hi + 1 == cached_to {
            return;
        }
        let mut old = std::mem::take(&mut self.cached);
        let mut fresh = Vec::with_capacity((hi - lo + 1) as usize);
        for k in lo..=hi {
            if (self.cached_from..cached_to).contains(&k) {
                fresh.push(std::mem::take(&mut old[(k - self.cached_from) as usize]));
            } else {
                fresh.push(self.draw_block(k));
            }
        }
        self.cached_from = lo;
        self.cached = fresh;
    }

    /// Calls `f` with the events of each block that may act at `t` (s), in block order:
    /// from the drawn blocks, else drawn afresh (same values, slower).
    #[inline]
    pub(crate) fn for_each_block(&self, t: f64, mut f: impl FnMut(&[L::Event])) {
        let Some((lo, hi)) = self.blocks_acting(t, t) else {
            return;
        };
        for k in lo..=hi {
            match k.checked_sub(self.cached_from) {
                Some(i) if (i as usize) < self.cached.len() => f(&self.cached[i as usize]),
                _ => f(&self.draw_block(k)),
            }
        }
    }

    /// Every event starting in `[t0, t1)` (s), block by block (each block drawn if needed).
    pub(crate) fn events_between(&self, t0: f64, t1: f64) -> Vec<L::Event> {
        let mut out = Vec::new();
        // (NaN bounds give nothing)
        if self.blocks == 0 || t0.partial_cmp(&t1) != Some(std::cmp::Ordering::Less) {
            return out;
        }
        let lo = self.block_of(t0).unwrap_or(0).min(self.blocks - 1);
        let Some(hi) = self.block_of(t1) else {
            return out;
        };
        for k in lo..=hi.min(self.blocks - 1) {
            let block = match k.checked_sub(self.cached_from) {
                Some(i) if (i as usize) < self.cached.len() => self.cached[i as usize].clone(),
                _ => self.draw_block(k),
            };
            out.extend(block.into_iter().filter(|e| {
                let s = L::start_s(e);
                s >= t0 && s < t1
            }));
        }
        out
    }

    /// Heap bytes of the drawn blocks.
    pub(crate) fn heap_bytes(&self) -> usize {
        self.cached.capacity() * std::mem::size_of::<Vec<L::Event>>()
            + self
                .cached
                .iter()
                .map(|b| b.capacity() * std::mem::size_of::<L::Event>())
                .sum::<usize>()
    }
}

/// An episode's random force/moment pulses, drawn lazily in blocks (see the module docs).
/// A simulator sums [`PulseStream::add_force_moment`] with its scheduled pulses.
#[derive(Debug, Clone)]
pub struct PulseStream(EventStream<PulseLaw>);

impl Default for PulseStream {
    /// No pulses.
    fn default() -> Self {
        PulseStream::none()
    }
}

impl PulseStream {
    /// No pulses at any time.
    pub fn none() -> PulseStream {
        PulseStream(EventStream {
            law: PulseLaw {
                duration_s: 0.0,
                force_n: 0.0,
                moment_nm: 0.0,
            },
            rate_hz: 0.0,
            origin_s: 0.0,
            window_s: 0.0,
            blocks: 0,
            lookback: 1,
            first: ChaCha8Rng::seed_from_u64(0),
            later: Blocks {
                key: [0; 32],
                base: 0,
            },
            cached_from: 0,
            cached: Vec::new(),
        })
    }

    /// Whether no pulse ever acts.
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    /// Draws the blocks acting in `[t0, t1]` (s) so that evaluating them allocates nothing
    /// (see [`WindField::prepare`]).
    #[inline]
    pub fn prepare(&mut self, t0: f64, t1: f64) {
        if !self.is_empty() {
            self.0.prepare(t0, t1);
        }
    }

    /// Adds the body-frame force (N) and moment (N·m) of the pulses acting at `t` (s), in
    /// draw order.
    #[inline]
    pub fn add_force_moment(&self, t: f64, force: &mut Vector3<f64>, moment: &mut Vector3<f64>) {
        if self.is_empty() {
            return;
        }
        self.0.for_each_block(t, |pulses| {
            for p in pulses {
                if p.is_active(t) {
                    let (f, m) = p.force_moment(t);
                    *force += f;
                    *moment += m;
                }
            }
        });
    }

    /// The pulses starting in `[t0, t1)` (s), in draw order within each block.
    pub fn pulses_between(&self, t0: f64, t1: f64) -> Vec<ForcePulse> {
        self.0.events_between(t0, t1)
    }

    /// Heap bytes held (the drawn blocks): bounded whatever the horizon.
    pub fn heap_bytes(&self) -> usize {
        self.0.heap_bytes()
    }
}

#[cfg(test)]
mod tests {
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
                // the summed wind and forces are the same bits as version 1's field
                let v1 = WindField::new(&WindConfig {
                    steady_mps: steady,
                    gusts,
                    turbulence: d.wind.turbulence_config().cloned(),
                })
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
        // issue 12: `max_wingbeats = 1e9` at moderate gusts aborted in WindField::new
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
}
