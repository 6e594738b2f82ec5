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
//! # Scenario stream, version 3
//!
//! Version 3 (2026-12-23) draws the same numbers in the same order as version 2; what
//! changed is the turbulence an episode builds from its turbulence seed: an exact Gaussian
//! sample of the same covariance over the episode's horizon by circulant embedding (see
//! [`super::turbulence`]) instead of the 128 s random-phase period, so a reset costs less
//! than a control step. Every turbulent seeded episode (gust levels `light`, `moderate`,
//! `severe`) therefore flies a different, equally distributed realisation; episodes without
//! turbulence are bit-identical to version 2.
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

/// Version of the scenario stream (what a seed draws; see the module docs): 3, the
/// episode's turbulence by circulant embedding over its horizon (version 2: block-wise lazy
/// draws, bit-identical to version 1 for windows up to [`EVENT_BLOCK_S`]).
pub const SCENARIO_STREAM_VERSION: u32 = 3;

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
mod tests;
