//! The flower-tracking task component: a target that moves along a prescribed signal.
//!
//! With a `flower` section in [`super::EnvConfig`] the reference position the reward and
//! the termination measure against is the flower's displacement `d(t) ê` (`ê` the chosen
//! inertial axis; `t` the time since the reset), and the observation gains the flower's
//! position relative to the head. Without it the task is the hover task, unchanged.
//!
//! The flower rests at the head's position on the hover reference (the start state), so a
//! moth that keeps its body centre of mass at `d(t) ê` keeps its head at the flower.

use crate::error::{require_finite, require_in_range, require_positive, CoreError, CoreResult};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// The default stimulus frequencies of `sum_of_sines`, Hz: prime multiples of 0.1 Hz
/// (2, 3, 5, 7, 11, 17, 29, 43, 79, 137, 199 × 0.1 Hz) spanning 0.2–19.9 Hz. No frequency
/// is an integer multiple of another, so no stimulus frequency is a harmonic of another
/// and each response is read at its own frequency. Their common period is 10 s.
pub const DEFAULT_FREQUENCIES_HZ: [f64; 11] =
    [0.2, 0.3, 0.5, 0.7, 1.1, 1.7, 2.9, 4.3, 7.9, 13.7, 19.9];

/// Amplitude of the lowest default frequency (0.2 Hz), in R. The default amplitudes fall as
/// `1/f` (`A_k = 0.5 R · 0.2 Hz / f_k`): every component has the same peak velocity
/// `2π · 0.2 Hz · 0.5 R ≈ 0.63 R/s`, as in the robotic-flower experiments, and their sum is
/// at most `Σ A_k ≈ 1.41 R`, well inside the default termination radius of 4 R.
pub const DEFAULT_LOWEST_AMPLITUDE_R: f64 = 0.5;

/// Highest stimulus frequency a configuration may ask for, Hz.
pub const MAX_FLOWER_FREQUENCY_HZ: f64 = 100.0;
/// Largest amplitude of one component, R (also the largest `|positions_r[i]|` of `samples`).
pub const MAX_FLOWER_AMPLITUDE_R: f64 = 10.0;
/// Most samples a `samples` trajectory may hold.
pub const MAX_FLOWER_SAMPLES: usize = 1_000_000;
/// Most frequencies a `sum_of_sines` flower may list (each is evaluated at every RK4 step;
/// the study's signal has 11). Checked before the list is examined.
pub const MAX_FLOWER_FREQUENCIES: usize = 1024;

/// The signal the flower follows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum FlowerSignal {
    /// `Σ_k A_k sin(2π f_k t + φ_k)` (`frequencies_hz`, `amplitudes_r`, `phases_rad`).
    #[default]
    SumOfSines,
    /// A linear chirp `A sin(2π (f0 t + (f1 − f0) t² / (2 T)))` from `chirp_start_hz` (f0)
    /// to `chirp_end_hz` (f1) over `chirp_duration_s` (T), then a sine at f1 (phase
    /// continuous); amplitude `amplitude_r`.
    Chirp,
    /// `A sin(2π f t)` (`amplitude_r`, `frequency_hz`).
    Sine,
    /// A sampled trajectory (e.g. a recorded flower's motion): `positions_r[i]` (R) at
    /// `times_s[i]` (s), linearly interpolated between samples; after the last sample held
    /// there, or with `repeat` looped with period `times_s[last]` (a jump back to
    /// `positions_r[0]` unless the last sample equals the first).
    Samples,
}

/// The inertial axis the flower moves along (inertial frame: x forward along the start
/// heading, y right, z down).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum FlowerAxis {
    /// Sideways, +y (to the moth's right at the start). The experiments' axis.
    #[default]
    Lateral,
    /// Up, −z.
    Vertical,
    /// Forward, +x.
    ForeAft,
}

impl FlowerAxis {
    /// The unit vector of the axis, inertial.
    pub fn unit(self) -> Vector3<f64> {
        match self {
            FlowerAxis::Lateral => Vector3::y(),
            FlowerAxis::Vertical => -Vector3::z(),
            FlowerAxis::ForeAft => Vector3::x(),
        }
    }
}

/// The flower-tracking task: the flower's motion. Fields a signal does not use are ignored
/// (but still validated).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FlowerConfig {
    /// The signal. Default `sum_of_sines`.
    pub signal: FlowerSignal,
    /// The axis. Default `lateral`.
    pub axis: FlowerAxis,
    /// `sum_of_sines`: the stimulus frequencies, Hz, distinct, in (0, 100]. Default
    /// [`DEFAULT_FREQUENCIES_HZ`].
    pub frequencies_hz: Vec<f64>,
    /// `sum_of_sines`: the amplitude of each frequency, R, in [0, 10]. Default
    /// `0.5 R · 0.2 Hz / f_k` ([`DEFAULT_LOWEST_AMPLITUDE_R`]).
    pub amplitudes_r: Vec<f64>,
    /// `sum_of_sines`: the phase of each frequency, rad. Default Schroeder's phases
    /// `φ_k = −π k (k − 1) / n` (k = 1…n), which keep the peak of the sum low.
    pub phases_rad: Vec<f64>,
    /// `sine` and `chirp`: amplitude, R, in [0, 10]. Default 0.5.
    pub amplitude_r: f64,
    /// `sine`: frequency, Hz, in (0, 100]. Default 1.
    pub frequency_hz: f64,
    /// `chirp`: start frequency, Hz, in (0, 100]. Default 0.2.
    pub chirp_start_hz: f64,
    /// `chirp`: end frequency, Hz, in (0, 100]. Default 20.
    pub chirp_end_hz: f64,
    /// `chirp`: duration of the sweep, s, > 0. Default 5.
    pub chirp_duration_s: f64,
    /// `samples`: the sample times, s: finite, strictly increasing, starting at 0; at least
    /// 2 and at most [`MAX_FLOWER_SAMPLES`] with `samples`. Default empty.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub times_s: Vec<f64>,
    /// `samples`: the displacement at each time of `times_s`, R, in [−10, 10]
    /// ([`MAX_FLOWER_AMPLITUDE_R`]); one per time. Default empty.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub positions_r: Vec<f64>,
    /// `samples`: loop the trajectory with period `times_s[last]` instead of holding the
    /// last sample. Default false.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub repeat: bool,
}

/// Schroeder's phases for `n` components: `φ_k = −π k (k − 1) / n`, k = 1…n.
pub fn schroeder_phases(n: usize) -> Vec<f64> {
    (1..=n)
        .map(|k| -PI * (k * (k - 1)) as f64 / n as f64)
        .collect()
}

impl Default for FlowerConfig {
    fn default() -> Self {
        let f0 = DEFAULT_FREQUENCIES_HZ[0];
        FlowerConfig {
            signal: FlowerSignal::SumOfSines,
            axis: FlowerAxis::Lateral,
            frequencies_hz: DEFAULT_FREQUENCIES_HZ.to_vec(),
            amplitudes_r: DEFAULT_FREQUENCIES_HZ
                .iter()
                .map(|f| DEFAULT_LOWEST_AMPLITUDE_R * f0 / f)
                .collect(),
            phases_rad: schroeder_phases(DEFAULT_FREQUENCIES_HZ.len()),
            amplitude_r: 0.5,
            frequency_hz: 1.0,
            chirp_start_hz: 0.2,
            chirp_end_hz: 20.0,
            chirp_duration_s: 5.0,
            times_s: Vec::new(),
            positions_r: Vec::new(),
            repeat: false,
        }
    }
}

impl FlowerConfig {
    /// Checks every field; errors name it as `flower.<field>[i]`.
    pub fn validate(&self) -> CoreResult<()> {
        let n = self.frequencies_hz.len();
        if n == 0 {
            return Err(CoreError::config(
                "flower.frequencies_hz",
                "must list at least one frequency",
            ));
        }
        if n > MAX_FLOWER_FREQUENCIES {
            return Err(CoreError::config(
                "flower.frequencies_hz",
                format!("must list at most {MAX_FLOWER_FREQUENCIES} frequencies, got {n}"),
            ));
        }
        for (name, len) in [
            ("flower.amplitudes_r", self.amplitudes_r.len()),
            ("flower.phases_rad", self.phases_rad.len()),
        ] {
            if len != n {
                return Err(CoreError::config(
                    name,
                    format!("must have one entry per frequency ({n}), got {len}"),
                ));
            }
        }
        // one pass: a set of the values seen (positive and finite, so equal values have
        // equal bits)
        let mut seen = std::collections::HashSet::with_capacity(n);
        for (i, f) in self.frequencies_hz.iter().enumerate() {
            let field = format!("flower.frequencies_hz[{i}]");
            require_positive(&field, *f)?;
            require_in_range(&field, *f, 0.0, MAX_FLOWER_FREQUENCY_HZ)?;
            if !seen.insert(f.to_bits()) {
                return Err(CoreError::config(field, format!("{f} Hz is listed twice")));
            }
        }
        for (i, a) in self.amplitudes_r.iter().enumerate() {
            require_in_range(
                &format!("flower.amplitudes_r[{i}]"),
                *a,
                0.0,
                MAX_FLOWER_AMPLITUDE_R,
            )?;
        }
        for (i, p) in self.phases_rad.iter().enumerate() {
            require_finite(&format!("flower.phases_rad[{i}]"), *p)?;
        }
        require_in_range(
            "flower.amplitude_r",
            self.amplitude_r,
            0.0,
            MAX_FLOWER_AMPLITUDE_R,
        )?;
        for (name, f) in [
            ("flower.frequency_hz", self.frequency_hz),
            ("flower.chirp_start_hz", self.chirp_start_hz),
            ("flower.chirp_end_hz", self.chirp_end_hz),
        ] {
            require_positive(name, f)?;
            require_in_range(name, f, 0.0, MAX_FLOWER_FREQUENCY_HZ)?;
        }
        require_positive("flower.chirp_duration_s", self.chirp_duration_s)?;
        self.validate_samples()
    }

    /// The `samples` fields: lengths, bounds, finiteness, monotonicity.
    fn validate_samples(&self) -> CoreResult<()> {
        let n = self.times_s.len();
        if n > MAX_FLOWER_SAMPLES {
            return Err(CoreError::config(
                "flower.times_s",
                format!("must hold at most {MAX_FLOWER_SAMPLES} samples, got {n}"),
            ));
        }
        if self.signal == FlowerSignal::Samples && n < 2 {
            return Err(CoreError::config(
                "flower.times_s",
                format!("the `samples` signal needs at least 2 samples, got {n}"),
            ));
        }
        let m = self.positions_r.len();
        if m != n {
            return Err(CoreError::config(
                "flower.positions_r",
                format!("must have one entry per time of flower.times_s ({n}), got {m}"),
            ));
        }
        for (i, t) in self.times_s.iter().enumerate() {
            let field = format!("flower.times_s[{i}]");
            require_finite(&field, *t)?;
            if i == 0 && *t != 0.0 {
                return Err(CoreError::config(
                    field,
                    format!("must be 0 (the reset), got {t}"),
                ));
            }
            if i > 0 && *t <= self.times_s[i - 1] {
                return Err(CoreError::config(
                    field,
                    format!(
                        "must be strictly increasing: {t} s after {} s",
                        self.times_s[i - 1]
                    ),
                ));
            }
        }
        for (i, x) in self.positions_r.iter().enumerate() {
            require_in_range(
                &format!("flower.positions_r[{i}]"),
                *x,
                -MAX_FLOWER_AMPLITUDE_R,
                MAX_FLOWER_AMPLITUDE_R,
            )?;
        }
        Ok(())
    }

    /// The `samples` trajectory at `t_s`: linear between the samples around `t_s`, held at
    /// the last (or looped with `repeat`), the first before 0.
    fn sampled_r(&self, t_s: f64) -> f64 {
        let (ts, xs) = (&self.times_s, &self.positions_r);
        let (Some(&t_end), Some(&x_end)) = (ts.last(), xs.last()) else {
            return 0.0; // unreachable after validation (at least 2 samples)
        };
        let t = if self.repeat && t_s >= t_end {
            t_s.rem_euclid(t_end)
        } else {
            t_s
        };
        if t >= t_end {
            return x_end;
        }
        // the first sample strictly after t; 1 ≤ j < n since ts[0] = 0 ≤ t < t_end
        let j = ts.partition_point(|&s| s <= t);
        if j == 0 {
            return xs[0];
        }
        let (t0, t1, x0, x1) = (ts[j - 1], ts[j], xs[j - 1], xs[j]);
        let w = (t - t0) / (t1 - t0);
        x0 + w * (x1 - x0)
    }

    /// The flower's displacement from its rest position at time `t_s` since the reset, R
    /// (along [`FlowerConfig::axis`]).
    pub fn displacement_r(&self, t_s: f64) -> f64 {
        match self.signal {
            FlowerSignal::SumOfSines => self
                .frequencies_hz
                .iter()
                .zip(&self.amplitudes_r)
                .zip(&self.phases_rad)
                .map(|((f, a), p)| a * (2.0 * PI * f * t_s + p).sin())
                .sum(),
            FlowerSignal::Sine => self.amplitude_r * (2.0 * PI * self.frequency_hz * t_s).sin(),
            FlowerSignal::Chirp => self.amplitude_r * (2.0 * PI * self.chirp_cycles(t_s)).sin(),
            FlowerSignal::Samples => self.sampled_r(t_s),
        }
    }

    /// The chirp's phase in cycles at `t_s`: `f0 t + (f1 − f0) t² / (2 T)` up to `T`, then
    /// continuing at `f1`.
    fn chirp_cycles(&self, t_s: f64) -> f64 {
        let (f0, f1, big_t) = (
            self.chirp_start_hz,
            self.chirp_end_hz,
            self.chirp_duration_s,
        );
        if t_s <= big_t {
            f0 * t_s + (f1 - f0) * t_s * t_s / (2.0 * big_t)
        } else {
            (f0 + f1) * big_t / 2.0 + f1 * (t_s - big_t)
        }
    }

    /// The flower's displacement vector at `t_s`, inertial, R.
    pub fn displacement_vector_r(&self, t_s: f64) -> Vector3<f64> {
        self.displacement_r(t_s) * self.axis.unit()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `|Σ x_n e^{−2πi k n / N}| · 2 / N`: the amplitude of DFT bin `k`.
    fn dft_amplitude(x: &[f64], k: usize) -> f64 {
        let n = x.len() as f64;
        let (mut re, mut im) = (0.0, 0.0);
        for (j, v) in x.iter().enumerate() {
            let w = -2.0 * PI * (k as f64) * (j as f64) / n;
            re += v * w.cos();
            im += v * w.sin();
        }
        2.0 * (re * re + im * im).sqrt() / n
    }

    #[test]
    fn the_default_spectrum_has_energy_exactly_at_the_stimulus_frequencies() {
        let cfg = FlowerConfig::default();
        cfg.validate().unwrap();
        // 10 s (the common period) sampled at 64 Hz: bin k is k · 0.1 Hz
        let (t_total, n) = (10.0, 640);
        let x: Vec<f64> = (0..n)
            .map(|j| cfg.displacement_r(j as f64 * t_total / n as f64))
            .collect();
        let mut stimulus_energy = 0.0;
        let mut other_energy = 0.0;
        for k in 1..n / 2 {
            let a = dft_amplitude(&x, k);
            let f = k as f64 / t_total;
            match cfg.frequencies_hz.iter().position(|g| (g - f).abs() < 1e-9) {
                Some(i) => {
                    // the amplitude comes back at its own bin
                    assert!(
                        (a - cfg.amplitudes_r[i]).abs() < 1e-9,
                        "{f} Hz: {a} vs {}",
                        cfg.amplitudes_r[i]
                    );
                    stimulus_energy += a * a;
                }
                None => other_energy += a * a,
            }
        }
        assert!(stimulus_energy > 0.1);
        assert!(
            other_energy < 1e-20 * stimulus_energy,
            "leakage {other_energy}"
        );
        // the lowest default amplitude and the 1/f law
        assert_eq!(cfg.amplitudes_r[0], DEFAULT_LOWEST_AMPLITUDE_R);
        for (f, a) in cfg.frequencies_hz.iter().zip(&cfg.amplitudes_r) {
            assert!((a * f - 0.1).abs() < 1e-15);
        }
    }

    #[test]
    fn the_default_frequencies_are_not_harmonics_of_each_other() {
        let f = DEFAULT_FREQUENCIES_HZ;
        for (i, a) in f.iter().enumerate() {
            for b in &f[i + 1..] {
                let ratio = b / a;
                assert!((ratio - ratio.round()).abs() > 1e-6, "{b} = {ratio} × {a}");
            }
            assert!((0.2..=20.0).contains(a));
        }
    }

    #[test]
    fn sine_and_chirp_follow_their_formulas() {
        let sine = FlowerConfig {
            signal: FlowerSignal::Sine,
            amplitude_r: 0.3,
            frequency_hz: 2.0,
            ..Default::default()
        };
        assert!((sine.displacement_r(0.125) - 0.3).abs() < 1e-15); // quarter period
        assert!(sine.displacement_r(0.5).abs() < 1e-14);
        let chirp = FlowerConfig {
            signal: FlowerSignal::Chirp,
            chirp_start_hz: 1.0,
            chirp_end_hz: 3.0,
            chirp_duration_s: 2.0,
            amplitude_r: 1.0,
            ..Default::default()
        };
        // the instantaneous frequency (phase rate) runs linearly from f0 to f1, then stays
        let h = 1e-6;
        let rate = |t: f64| (chirp.chirp_cycles(t + h) - chirp.chirp_cycles(t - h)) / (2.0 * h);
        for (t, f) in [(0.5, 1.5), (1.0, 2.0), (1.5, 2.5), (2.5, 3.0), (4.0, 3.0)] {
            assert!((rate(t) - f).abs() < 1e-6, "t {t}: {} vs {f}", rate(t));
        }
        assert!((chirp.chirp_cycles(2.0) - 4.0).abs() < 1e-12); // (f0 + f1) T / 2
        let t = 0.7;
        let expected = (2.0 * PI * chirp.chirp_cycles(t)).sin();
        assert_eq!(chirp.displacement_r(t), expected);
        assert_eq!(FlowerAxis::Vertical.unit(), Vector3::new(0.0, 0.0, -1.0));
    }

    fn samples(times_s: Vec<f64>, positions_r: Vec<f64>, repeat: bool) -> FlowerConfig {
        FlowerConfig {
            signal: FlowerSignal::Samples,
            times_s,
            positions_r,
            repeat,
            ..Default::default()
        }
    }

    #[test]
    fn samples_interpolate_linearly_and_hold_or_loop_after_the_end() {
        let ts = vec![0.0, 0.5, 1.5, 2.0];
        let xs = vec![0.25, -1.0, 2.0, 0.5];
        let hold = samples(ts.clone(), xs.clone(), false);
        hold.validate().unwrap();
        // exact at every sample
        for (t, x) in ts.iter().zip(&xs) {
            assert_eq!(hold.displacement_r(*t), *x, "t {t}");
        }
        // midpoints: the mean of the neighbours (exact in binary for these values)
        for (t, x) in [(0.25, -0.375), (1.0, 0.5), (1.75, 1.25)] {
            assert_eq!(hold.displacement_r(t), x, "t {t}");
        }
        // a quarter into a segment: a quarter of the way
        assert!((hold.displacement_r(0.75) - (-1.0 + 0.25 * 3.0)).abs() < 1e-15);
        // held at the last sample after the end
        for t in [2.0, 2.1, 7.3, 1e6] {
            assert_eq!(hold.displacement_r(t), 0.5, "t {t}");
        }
        // looped with period 2 s
        let looped = samples(ts, xs, true);
        looped.validate().unwrap();
        for t in [0.0, 0.25, 0.6, 1.0, 1.75, 1.99] {
            for k in 1..4 {
                let later = t + 2.0 * k as f64;
                assert!(
                    (looped.displacement_r(later) - hold.displacement_r(t)).abs() < 1e-12,
                    "t {t} + {k} periods"
                );
            }
        }
        assert_eq!(looped.displacement_r(2.0), 0.25); // the period starts again at x[0]
        assert_eq!(looped.displacement_r(1.0), 0.5); // within the first period as `hold`
    }

    #[test]
    fn a_finely_sampled_sine_is_the_sine_within_the_interpolation_bound() {
        let sine = FlowerConfig {
            signal: FlowerSignal::Sine,
            amplitude_r: 0.8,
            frequency_hz: 3.0,
            ..Default::default()
        };
        let h = 1e-3; // s
        let n = 2001; // 2 s
        let ts: Vec<f64> = (0..n).map(|i| i as f64 * h).collect();
        let xs: Vec<f64> = ts.iter().map(|t| sine.displacement_r(*t)).collect();
        let sampled = samples(ts, xs, false);
        sampled.validate().unwrap();
        // linear interpolation error ≤ h² max|x''| / 8 = h² A (2π f)² / 8
        let bound = h * h * 0.8 * (2.0 * PI * 3.0_f64).powi(2) / 8.0;
        let mut worst = 0.0_f64;
        for k in 0..20_000 {
            let t = k as f64 * 1e-4 + 3.7e-5;
            let err = (sampled.displacement_r(t) - sine.displacement_r(t)).abs();
            worst = worst.max(err);
        }
        assert!(worst <= bound * (1.0 + 1e-9), "{worst} > {bound}");
        // and the bound is nearly reached (the check is not vacuous)
        assert!(worst > 0.5 * bound, "{worst} vs {bound}");
    }

    /// The frequency list is bounded before it is examined, and a repeated frequency is
    /// found in one pass wherever it is (320,000 entries took 17 s per check before).
    #[test]
    fn the_frequency_list_is_bounded_and_checked_in_one_pass() {
        let with = |frequencies_hz: Vec<f64>| FlowerConfig {
            amplitudes_r: vec![0.1; frequencies_hz.len()],
            phases_rad: vec![0.0; frequencies_hz.len()],
            frequencies_hz,
            ..FlowerConfig::default()
        };
        let most: Vec<f64> = (1..=MAX_FLOWER_FREQUENCIES)
            .map(|i| i as f64 * 0.05)
            .collect();
        with(most.clone()).validate().unwrap();
        let mut twice = most.clone();
        twice[MAX_FLOWER_FREQUENCIES - 1] = most[3];
        let err = with(twice).validate().unwrap_err();
        let field = format!("flower.frequencies_hz[{}]", MAX_FLOWER_FREQUENCIES - 1);
        assert!(
            matches!(&err, CoreError::Config { field: f, .. } if *f == field),
            "{err}"
        );
        let over: Vec<f64> = (0..320_000).map(|i| 1e-3 + i as f64 * 1e-4).collect();
        let err = with(over).validate().unwrap_err();
        assert!(
            matches!(&err, CoreError::Config { field, .. } if field == "flower.frequencies_hz"),
            "{err}"
        );
    }

    #[test]
    fn bad_samples_name_the_field() {
        let too_many = MAX_FLOWER_SAMPLES + 1;
        let cases: Vec<(FlowerConfig, &str)> = vec![
            (samples(vec![], vec![], false), "flower.times_s"),
            (samples(vec![0.0], vec![0.0], false), "flower.times_s"),
            (
                samples(vec![0.0, 1.0], vec![0.0], false),
                "flower.positions_r",
            ),
            (
                samples(vec![0.1, 1.0], vec![0.0, 0.0], false),
                "flower.times_s[0]",
            ),
            (
                samples(vec![0.0, 1.0, 1.0], vec![0.0; 3], false),
                "flower.times_s[2]",
            ),
            (
                samples(vec![0.0, 1.0, 0.5], vec![0.0; 3], false),
                "flower.times_s[2]",
            ),
            (
                samples(vec![0.0, f64::NAN], vec![0.0; 2], false),
                "flower.times_s[1]",
            ),
            (
                samples(vec![0.0, f64::INFINITY], vec![0.0; 2], false),
                "flower.times_s[1]",
            ),
            (
                samples(vec![0.0, 1.0], vec![0.0, f64::NAN], false),
                "flower.positions_r[1]",
            ),
            (
                samples(vec![0.0, 1.0], vec![f64::NEG_INFINITY, 0.0], false),
                "flower.positions_r[0]",
            ),
            (
                samples(vec![0.0, 1.0], vec![0.0, 10.5], false),
                "flower.positions_r[1]",
            ),
            (
                samples(
                    (0..too_many).map(|i| i as f64).collect(),
                    vec![0.0; too_many],
                    false,
                ),
                "flower.times_s",
            ),
            // unused sample fields are still checked under another signal
            (
                FlowerConfig {
                    times_s: vec![0.0, 1.0],
                    ..Default::default()
                },
                "flower.positions_r",
            ),
        ];
        for (cfg, field) in cases {
            match cfg.validate() {
                Err(CoreError::Config { field: f, .. }) => assert_eq!(f, field),
                other => panic!("{field}: {other:?}"),
            }
        }
        // the largest trajectory is accepted, and the default signals need no samples
        let n = MAX_FLOWER_SAMPLES;
        samples(
            (0..n).map(|i| i as f64 * 1e-3).collect(),
            vec![0.0; n],
            false,
        )
        .validate()
        .unwrap();
        FlowerConfig::default().validate().unwrap();
    }

    #[test]
    fn samples_round_trip_through_json_and_default_configs_are_unchanged() {
        let cfg = samples(vec![0.0, 0.5], vec![0.1, -0.2], true);
        let json = serde_json::to_string(&cfg).unwrap();
        let back: FlowerConfig = serde_json::from_str(&json).unwrap();
        assert_eq!(back, cfg);
        assert!(json.contains("\"signal\":\"samples\""));
        // without samples the serialised section has no sample keys (configs saved before
        // the `samples` signal read and write the same)
        let plain = serde_json::to_string(&FlowerConfig::default()).unwrap();
        for key in ["times_s", "positions_r", "repeat"] {
            assert!(!plain.contains(key), "{key} in {plain}");
        }
    }

    #[test]
    fn bad_flower_settings_name_the_field() {
        let cases: Vec<(FlowerConfig, &str)> = vec![
            (
                FlowerConfig {
                    frequencies_hz: vec![],
                    ..Default::default()
                },
                "flower.frequencies_hz",
            ),
            (
                FlowerConfig {
                    amplitudes_r: vec![0.1],
                    ..Default::default()
                },
                "flower.amplitudes_r",
            ),
            (
                FlowerConfig {
                    frequencies_hz: vec![1.0, 1.0],
                    amplitudes_r: vec![0.1, 0.1],
                    phases_rad: vec![0.0, 0.0],
                    ..Default::default()
                },
                "flower.frequencies_hz[1]",
            ),
            (
                FlowerConfig {
                    frequency_hz: -1.0,
                    ..Default::default()
                },
                "flower.frequency_hz",
            ),
            (
                FlowerConfig {
                    chirp_duration_s: 0.0,
                    ..Default::default()
                },
                "flower.chirp_duration_s",
            ),
            (
                FlowerConfig {
                    amplitude_r: f64::NAN,
                    ..Default::default()
                },
                "flower.amplitude_r",
            ),
        ];
        for (cfg, field) in cases {
            match cfg.validate() {
                Err(CoreError::Config { field: f, .. }) => assert_eq!(f, field),
                other => panic!("{field}: {other:?}"),
            }
        }
    }
}
