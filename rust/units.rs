//! Nondimensional units of MODEL.md table N, used at the user-facing edges
//! (observations, analysis reports). The core itself works in SI.

use serde::{Deserialize, Serialize};

/// The reference scales of table N.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Units {
    /// U = 2 Φ f r2, m/s (Φ peak-to-peak stroke amplitude, rad; r2 = r̂2 R). ≈ 2.81.
    pub velocity_mps: f64,
    /// U / c̄, rad/s (c̄ the table's mean chord, 18.09 mm).
    pub angular_velocity_radps: f64,
    /// R, the wing length, m.
    pub length_m: f64,
    /// W = m g, N.
    pub force_n: f64,
    /// W c̄, N·m.
    pub moment_nm: f64,
    /// T = 1/f, s (one wingbeat).
    pub time_s: f64,
    /// c̄, m.
    pub mean_chord_m: f64,
}

impl Units {
    /// Units from the reference stroke amplitude Φ (peak to peak, rad), the wingbeat
    /// frequency f (Hz), the wing length R (m), r̂2, the mean chord c̄ (m) and the weight (N).
    pub fn new(
        stroke_amplitude_rad: f64,
        frequency_hz: f64,
        span_m: f64,
        r2_hat: f64,
        mean_chord_m: f64,
        weight_n: f64,
    ) -> Self {
        let u = 2.0 * stroke_amplitude_rad * frequency_hz * r2_hat * span_m;
        Units {
            velocity_mps: u,
            angular_velocity_radps: u / mean_chord_m,
            length_m: span_m,
            force_n: weight_n,
            moment_nm: weight_n * mean_chord_m,
            time_s: 1.0 / frequency_hz,
            mean_chord_m,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_n_values() {
        let w = 1456.33e-6 * 9.80665;
        let u = Units::new(110.8f64.to_radians(), 29.46, 0.0483, 0.51, 0.01809, w);
        assert!((u.velocity_mps - 2.81).abs() < 0.01);
        assert!((u.force_n - 0.01428).abs() < 1e-4);
        assert!((u.time_s * 29.46 - 1.0).abs() < 1e-15);
    }
}
