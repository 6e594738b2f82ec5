//! The cubic smooth step of MODEL.md §6 and [`ForcePulse`], a force and moment pulse fixed
//! in the body frame (x forward, y right, z down) at the body centre of mass.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::{check_finite3, join, PulseStream};
use crate::error::{require_finite, require_positive, CoreResult};

/// Cubic smooth step of MODEL.md §6: `h = h0 + a Δ²(3 − 2Δ)`, `a = h1 − h0`,
/// `Δ = (t − t0)/(t1 − t0)`, held at `h0` for `t ≤ t0` and at `h1` for `t ≥ t1`.
///
/// Its slope is zero at both ends, so chaining smooth steps gives a C¹ signal. Times in any
/// consistent unit (s in this crate); `h` in the unit of `h0`, `h1`. If `t1 ≤ t0` the step is
/// a jump at `t0`.
#[inline]
pub fn smooth_step(t: f64, t0: f64, t1: f64, h0: f64, h1: f64) -> f64 {
    if t <= t0 {
        h0
    } else if t >= t1 {
        h1
    } else {
        let d = (t - t0) / (t1 - t0);
        h0 + (h1 - h0) * d * d * (3.0 - 2.0 * d)
    }
}

/// A force and moment pulse fixed in the body frame (x forward, y right, z down), applied at
/// the body centre of mass.
///
/// The applied force is `force_body_n · h(t)` and the moment `moment_body_nm · h(t)`, with
/// the shape factor `h` of [`ForcePulse::shape`]. Serialised with the vectors as `[x, y, z]`
/// arrays; `force_body_n` and `moment_body_nm` default to zero when omitted.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ForcePulse {
    /// Time at which the pulse starts, s. The study starts it at the beginning of a
    /// downstroke of the hover reference. No default (required).
    pub start_s: f64,
    /// Duration of the pulse, s (> 0). The study uses one wingbeat, 1/f = 33.9 ms at
    /// f = 29.46 Hz. No default (required).
    pub duration_s: f64,
    /// Peak force in the body frame, N. Default zero.
    #[serde(default)]
    pub force_body_n: Vector3<f64>,
    /// Peak moment about the body centre of mass in the body frame, N·m. Default zero.
    #[serde(default)]
    pub moment_body_nm: Vector3<f64>,
}

impl ForcePulse {
    /// Time at which the pulse ends, `start_s + duration_s`, s.
    #[inline]
    pub fn end_s(&self) -> f64 {
        self.start_s + self.duration_s
    }

    /// Shape factor in [0, 1] (dimensionless) at time `t` (s).
    ///
    /// Cubic smooth step `h = h0 + a Δ²(3 − 2Δ)` ([`smooth_step`]) rising 0 → 1 over the first
    /// half of the duration and falling 1 → 0 over the second half; 0 outside
    /// `(start_s, start_s + duration_s)` and for a non-positive duration. C¹ everywhere
    /// (zero slope at the start, the peak and the end); its integral is `duration_s / 2`.
    #[inline]
    pub fn shape(&self, t: f64) -> f64 {
        let d = self.duration_s;
        let t0 = self.start_s;
        let t1 = t0 + d;
        if d.is_nan() || d <= 0.0 || t.is_nan() || t <= t0 || t >= t1 {
            return 0.0;
        }
        let tm = t0 + 0.5 * d;
        if t < tm {
            smooth_step(t, t0, tm, 0.0, 1.0)
        } else {
            smooth_step(t, tm, t1, 1.0, 0.0)
        }
    }

    /// Whether the pulse acts at time `t` (s), i.e. `start_s < t < start_s + duration_s`.
    #[inline]
    pub fn is_active(&self, t: f64) -> bool {
        t > self.start_s && t < self.end_s()
    }

    /// Body-frame force (N) and moment (N·m) at time `t` (s): the peaks times
    /// [`ForcePulse::shape`].
    #[inline]
    pub fn force_moment(&self, t: f64) -> (Vector3<f64>, Vector3<f64>) {
        let h = self.shape(t);
        (self.force_body_n * h, self.moment_body_nm * h)
    }

    /// Total impulse of the pulse: force impulse (N·s) and angular impulse (N·m·s), both
    /// `peak · duration_s / 2` (exact integral of the shape).
    pub fn impulse(&self) -> (Vector3<f64>, Vector3<f64>) {
        let k = 0.5 * self.duration_s.max(0.0);
        (self.force_body_n * k, self.moment_body_nm * k)
    }

    /// Checks that every field is finite and the duration positive; errors name
    /// `"{prefix}.start_s"`, `"{prefix}.duration_s"`, `"{prefix}.force_body_n"` or
    /// `"{prefix}.moment_body_nm"`.
    pub fn validate(&self, prefix: &str) -> CoreResult<()> {
        require_finite(&join(prefix, "start_s"), self.start_s)?;
        require_positive(&join(prefix, "duration_s"), self.duration_s)?;
        check_finite3(
            &join(prefix, "force_body_n"),
            &[
                self.force_body_n.x,
                self.force_body_n.y,
                self.force_body_n.z,
            ],
        )?;
        check_finite3(
            &join(prefix, "moment_body_nm"),
            &[
                self.moment_body_nm.x,
                self.moment_body_nm.y,
                self.moment_body_nm.z,
            ],
        )
    }
}

/// The pulses acting on a simulator: the scheduled ones (the study's, or added one by one)
/// and an episode's random [`PulseStream`]. Summed in that order (each in its own order).
#[derive(Debug, Clone, Default)]
pub struct PulseSchedule {
    scheduled: Vec<ForcePulse>,
    random: PulseStream,
}

impl PulseSchedule {
    /// Adds a scheduled pulse.
    pub fn push(&mut self, pulse: ForcePulse) {
        self.scheduled.push(pulse);
    }

    /// Removes every pulse, scheduled and random.
    pub fn clear(&mut self) {
        self.scheduled.clear();
        self.random = PulseStream::none();
    }

    /// Replaces the random pulses.
    pub fn set_random(&mut self, random: PulseStream) {
        self.random = random;
    }

    /// The scheduled pulses, in order.
    pub fn scheduled(&self) -> &[ForcePulse] {
        &self.scheduled
    }

    /// The random pulses.
    pub fn random(&self) -> &PulseStream {
        &self.random
    }

    /// Makes evaluating `[t0, t1]` (s) allocation-free (see [`PulseStream::prepare`]).
    #[inline]
    pub fn prepare(&mut self, t0: f64, t1: f64) {
        self.random.prepare(t0, t1);
    }

    /// Adds the body-frame force (N) and moment (N·m) of every pulse at `t` (s).
    #[inline]
    pub fn add_force_moment(&self, t: f64, force: &mut Vector3<f64>, moment: &mut Vector3<f64>) {
        for p in &self.scheduled {
            let (f, m) = p.force_moment(t);
            *force += f;
            *moment += m;
        }
        self.random.add_force_moment(t, force, moment);
    }

    /// Heap bytes held (scheduled list and drawn random blocks).
    pub fn heap_bytes(&self) -> usize {
        self.scheduled.capacity() * std::mem::size_of::<ForcePulse>() + self.random.heap_bytes()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::disturbance::test_support::{config_field, WINGBEAT_S};

    fn pulse() -> ForcePulse {
        ForcePulse {
            start_s: 0.2,
            duration_s: WINGBEAT_S,
            force_body_n: Vector3::new(1.0, -2.0, 3.0),
            moment_body_nm: Vector3::new(0.5, 0.0, -0.25),
        }
    }

    #[test]
    fn pulse_is_zero_outside_window() {
        let p = pulse();
        for t in [-1.0, 0.0, 0.1, p.start_s, p.end_s(), p.end_s() + 1e-9, 5.0] {
            assert_eq!(p.shape(t), 0.0, "t = {t}");
            let (f, m) = p.force_moment(t);
            assert_eq!(f, Vector3::zeros());
            assert_eq!(m, Vector3::zeros());
        }
        assert_eq!(p.shape(f64::NAN), 0.0);
        let degenerate = ForcePulse {
            duration_s: 0.0,
            ..p
        };
        assert_eq!(degenerate.shape(p.start_s), 0.0);
        assert!(p.shape(p.start_s + 1e-4) > 0.0);
        assert!(p.shape(p.end_s() - 1e-4) > 0.0);
    }

    #[test]
    fn pulse_peaks_at_one_mid_window_and_is_symmetric() {
        let p = pulse();
        let mid = p.start_s + 0.5 * p.duration_s;
        assert!((p.shape(mid) - 1.0).abs() < 1e-15);
        let (f, m) = p.force_moment(mid);
        assert!((f - p.force_body_n).norm() < 1e-14);
        assert!((m - p.moment_body_nm).norm() < 1e-14);
        let mut max: f64 = 0.0;
        for i in 0..=1000 {
            let t = p.start_s + p.duration_s * i as f64 / 1000.0;
            let h = p.shape(t);
            assert!((0.0..=1.0).contains(&h));
            max = max.max(h);
            let mirror = p.start_s + p.end_s() - t;
            assert!((h - p.shape(mirror)).abs() < 1e-9);
        }
        assert!((max - 1.0).abs() < 1e-12);
        // Quarter points: Δ = 1/2 of the smooth step, h = 1/2.
        assert!((p.shape(p.start_s + 0.25 * p.duration_s) - 0.5).abs() < 1e-12);
        assert!((p.shape(p.start_s + 0.75 * p.duration_s) - 0.5).abs() < 1e-12);
    }

    #[test]
    fn pulse_is_c1_at_the_joins() {
        let p = pulse();
        let d = p.duration_s;
        let eps = 1e-7 * d;
        // Maximum slope of the half-wingbeat smooth step: 1.5 / (d/2) = 3/d.
        let max_slope = 3.0 / d;
        for join in [p.start_s, p.start_s + 0.5 * d, p.end_s()] {
            let left = (p.shape(join) - p.shape(join - eps)) / eps;
            let right = (p.shape(join + eps) - p.shape(join)) / eps;
            assert!(left.abs() < 1e-5 * max_slope, "left slope {left} at {join}");
            assert!(
                right.abs() < 1e-5 * max_slope,
                "right slope {right} at {join}"
            );
            // and the value is continuous
            assert!((p.shape(join + eps) - p.shape(join - eps)).abs() < 1e-10);
        }
        let q = p.start_s + 0.25 * d;
        let slope = (p.shape(q + eps) - p.shape(q - eps)) / (2.0 * eps);
        assert!((slope - max_slope).abs() < 1e-5 * max_slope, "{slope}");
        let q = p.start_s + 0.75 * d;
        let slope = (p.shape(q + eps) - p.shape(q - eps)) / (2.0 * eps);
        assert!((slope + max_slope).abs() < 1e-5 * max_slope, "{slope}");
    }

    #[test]
    fn pulse_integral_is_half_the_duration() {
        let p = pulse();
        // Simpson over each half (the shape is a cubic there, so Simpson is exact).
        let n = 200;
        let h = p.duration_s / n as f64;
        let mut sum = 0.0;
        for i in 0..=n {
            let w = if i == 0 || i == n {
                1.0
            } else if i % 2 == 1 {
                4.0
            } else {
                2.0
            };
            sum += w * p.shape(p.start_s + i as f64 * h);
        }
        let integral = sum * h / 3.0;
        assert!(
            (integral - 0.5 * p.duration_s).abs() < 1e-12 * p.duration_s,
            "{integral}"
        );
        let (fi, mi) = p.impulse();
        assert!((fi - p.force_body_n * integral).norm() < 1e-12);
        assert!((mi - p.moment_body_nm * integral).norm() < 1e-12);
    }

    #[test]
    fn force_pulse_serde_and_validation() {
        let p: ForcePulse =
            toml::from_str("start_s = 0.1\nduration_s = 0.03\nforce_body_n = [1.0, 2.0, 3.0]\n")
                .unwrap();
        assert_eq!(p.force_body_n, Vector3::new(1.0, 2.0, 3.0));
        assert_eq!(p.moment_body_nm, Vector3::zeros());
        let json = serde_json::to_value(p).unwrap();
        assert_eq!(json["force_body_n"], serde_json::json!([1.0, 2.0, 3.0]));
        assert!(
            toml::from_str::<ForcePulse>("start_s = 0.1\nduration_s = 0.03\nforce = 1\n").is_err()
        );
        p.validate("pulse").unwrap();
        let bad = ForcePulse {
            duration_s: -1.0,
            ..p
        };
        assert_eq!(config_field(bad.validate("pulse")), "pulse.duration_s");
        let bad = ForcePulse {
            moment_body_nm: Vector3::new(0.0, f64::NAN, 0.0),
            ..p
        };
        assert_eq!(config_field(bad.validate("pulse")), "pulse.moment_body_nm");
    }
}
