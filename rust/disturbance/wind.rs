//! The wind: [`WindConfig`] (steady wind, gusts, turbulence) and the [`WindField`] it
//! builds, the wind velocity over time in the inertial frame (X, Y horizontal, Z down), m/s.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::gust::{self, Gust};
use super::schedule::GustStream;
use super::turbulence::Turbulence;
use super::{check_finite3, join, DrydenConfig, GustConfig};
use crate::error::CoreResult;

/// Wind acting on the moth, inertial frame (X, Y horizontal, Z down), m/s; the sum of a
/// span, 0.1 m, is small against the length scales, which are metres).
///
/// TOML/serde: unknown keys are rejected; every key may be omitted (defaults: no wind).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WindConfig {
    /// Steady wind velocity `[X, Y, Z]`, m/s, inertial frame. Default `[0, 0, 0]`.
    pub steady_mps: [f64; 3],
    /// Discrete "1 − cosine" gusts, added to the steady wind (they may overlap). Default
    /// empty.
    pub gusts: Vec<GustConfig>,
    /// Continuous Dryden turbulence, added to the rest. Default `None` (no turbulence).
    pub turbulence: Option<DrydenConfig>,
}

impl WindConfig {
    /// Checks the wind configuration. Errors are [`crate::error::CoreError::Config`] with the
    /// dotted field under `prefix`, e.g. `"wind.steady_mps"`, `"wind.gusts[0].duration_s"`,
    /// `"wind.turbulence.length_scale_m"` for `prefix = "wind"` (no leading dot when the
    /// prefix is empty).
    pub fn validate(&self, prefix: &str) -> CoreResult<()> {
        check_finite3(&join(prefix, "steady_mps"), &self.steady_mps)?;
        for (i, g) in self.gusts.iter().enumerate() {
            g.validate(&join(prefix, &format!("gusts[{i}]")))?;
        }
        if let Some(t) = &self.turbulence {
            t.validate(&join(prefix, "turbulence"))?;
        }
        Ok(())
    }
}

/// Wind velocity field over time, inertial frame (X, Y horizontal, Z down), m/s, spatially
/// uniform over the moth (span 0.1 m ≪ the length scales, metres). Built from a
/// [`WindConfig`] (or, for an episode's random wind, by
/// [`super::RandomDisturbances::draw`], whose gusts are drawn lazily in blocks); evaluation
/// is O(1) and a pure function of time.
///
/// Cloning is cheap (the turbulence grid is shared).
#[derive(Debug, Clone)]
pub struct WindField {
    steady: Vector3<f64>,
    /// Sorted by start time.
    gusts: Vec<Gust>,
    /// Random gusts drawn block by block (an episode's).
    stream: Option<Box<GustStream>>,
    pub(crate) turbulence: Option<Turbulence>,
    calm: bool,
}

impl Default for WindField {
    /// Same as [`WindField::calm`].
    fn default() -> Self {
        WindField::calm()
    }
}

impl WindField {
    /// Builds the field of `config`, validating it first (fields named under `"wind"`, e.g.
    /// `"wind.turbulence.airspeed_mps"`). With turbulence, this samples the realisation
    /// (three 8192-point FFTs, well under 1 ms, and 768 KiB at the defaults); gusts and
    /// turbulence of zero amplitude are dropped. To change only the seed, [`WindField::reseed`]
    /// reuses the grid.
    pub fn new(config: &WindConfig) -> CoreResult<WindField> {
        WindField::build(config, None, None)
    }

    /// [`WindField::new`] for use over `[0, horizon_s]` only, plus optional lazily drawn
    /// gusts: the turbulence keeps the grid cells of the horizon (and builds the rest of its
    /// period only if evaluated outside it).
    pub(crate) fn build(
        config: &WindConfig,
        horizon_s: Option<f64>,
        stream: Option<GustStream>,
    ) -> CoreResult<WindField> {
        config.validate("wind")?;
        let steady = Vector3::from(config.steady_mps);
        let mut gusts: Vec<Gust> = config
            .gusts
            .iter()
            .filter(|g| g.is_nonzero())
            .map(Gust::new)
            .collect();
        gust::sort_by_start(&mut gusts);
        let turbulence = config
            .turbulence
            .as_ref()
            .filter(|t| t.intensity_mps.iter().any(|s| *s > 0.0))
            .map(|t| Turbulence::new(t, horizon_s));
        let stream = stream.filter(|s| !s.is_empty()).map(Box::new);
        let calm = steady == Vector3::zeros()
            && gusts.is_empty()
            && stream.is_none()
            && turbulence.is_none();
        Ok(WindField {
            steady,
            gusts,
            stream,
            turbulence,
            calm,
        })
    }

    /// Still air at all times.
    pub fn calm() -> WindField {
        WindField {
            steady: Vector3::zeros(),
            gusts: Vec::new(),
            stream: None,
            turbulence: None,
            calm: true,
        }
    }

    /// Whether the wind is zero at every time, so that callers may skip the wind terms.
    #[inline]
    pub fn is_calm(&self) -> bool {
        self.calm
    }

    /// Makes the evaluation of `[t0, t1]` (s) allocation-free: draws the blocks of random
    /// gusts acting then and drops the older ones (a simulator calls it before each step).
    /// Evaluation without it gives the same values, drawing the blocks it needs afresh.
    #[inline]
    pub fn prepare(&mut self, t0: f64, t1: f64) {
        if let Some(s) = &mut self.stream {
            s.prepare(t0, t1);
        }
    }

    /// Wind velocity at time `t` (s), inertial frame, m/s: steady + gusts + turbulence.
    /// The turbulence repeats with its period, also for t < 0.
    #[inline]
    pub fn velocity(&self, t: f64) -> Vector3<f64> {
        if self.calm {
            return Vector3::zeros();
        }
        let mut v = self.steady;
        if !self.gusts.is_empty() || self.stream.is_some() {
            v += self.gust_velocity(t);
        }
        if let Some(turb) = &self.turbulence {
            v += turb.velocity(t);
        }
        v
    }

    /// Sum of the gusts at `t` (kept out of line so that the turbulence path stays free of
    /// calls).
    #[inline(never)]
    fn gust_velocity(&self, t: f64) -> Vector3<f64> {
        let mut v = Vector3::zeros();
        gust::add_velocity(&self.gusts, t, &mut v);
        if let Some(s) = &self.stream {
            s.for_each_block(t, |g| gust::add_velocity(g, t, &mut v));
        }
        v
    }

    /// Local time derivative of the wind velocity at time `t` (s), inertial frame, m/s²
    /// (exact derivative of [`WindField::velocity`]; continuous in t).
    #[inline]
    pub fn acceleration(&self, t: f64) -> Vector3<f64> {
        if self.calm {
            return Vector3::zeros();
        }
        let mut a = Vector3::zeros();
        if !self.gusts.is_empty() || self.stream.is_some() {
            a += self.gust_acceleration(t);
        }
        if let Some(turb) = &self.turbulence {
            a += turb.acceleration(t);
        }
        a
    }

    /// Time derivative of [`WindField::gust_velocity`], m/s².
    #[inline(never)]
    fn gust_acceleration(&self, t: f64) -> Vector3<f64> {
        let mut a = Vector3::zeros();
        gust::add_acceleration(&self.gusts, t, &mut a);
        if let Some(s) = &self.stream {
            s.for_each_block(t, |g| gust::add_acceleration(g, t, &mut a));
        }
        a
    }

    /// Every gust (configured or drawn) starting in `[t0, t1)` (s), by start time.
    pub fn gusts_between(&self, t0: f64, t1: f64) -> Vec<Gust> {
        let mut out: Vec<Gust> = self
            .gusts
            .iter()
            .filter(|g| g.start >= t0 && g.start < t1)
            .copied()
            .collect();
        if let Some(s) = &self.stream {
            out.extend(s.events_between(t0, t1));
        }
        gust::sort_by_start(&mut out);
        out
    }

    /// Heap bytes the field holds (gust lists, drawn gust blocks, turbulence cells): what
    /// its memory grows with. Bounded independently of the horizon of an episode.
    pub fn heap_bytes(&self) -> usize {
        self.gusts.capacity() * std::mem::size_of::<Gust>()
            + self
                .stream
                .as_ref()
                .map_or(0, |s| std::mem::size_of::<GustStream>() + s.heap_bytes())
            + self.turbulence.as_ref().map_or(0, |t| t.heap_bytes())
    }

    /// grid when it is not shared with a clone), as if built with that seed. No effect
    /// without turbulence.
    pub fn reseed(&mut self, seed: u64) {
        if let Some(t) = &mut self.turbulence {
            t.reseed(seed);
        }
    }

    /// Steady wind velocity, inertial frame, m/s.
    pub fn steady_mps(&self) -> Vector3<f64> {
        self.steady
    }

    /// The turbulence parameters in use, if any (None also when all intensities are zero).
    pub fn turbulence_config(&self) -> Option<&DrydenConfig> {
        self.turbulence.as_ref().map(|t| &t.config)
    }

    /// Time-averaged variance of the turbulence over one period, per component u, v, w
    /// (along X, Y, Z when `convection_heading_rad` = 0), (m/s)²: σ² times
    /// [`DrydenConfig::resolved_variance_fraction`]. None without turbulence.
    pub fn turbulence_variance(&self) -> Option<[f64; 3]> {
        self.turbulence.as_ref().map(|t| t.variance)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::disturbance::test_support::{config_field, turbulent_field as field};
    use crate::disturbance::{DEFAULT_TURBULENCE_LENGTH_SCALE_M, DEFAULT_TURBULENCE_PERIOD_S};
    use crate::error::CoreError;

    #[test]
    fn gust_peaks_mid_window_and_vanishes_at_edges() {
        let cfg = WindConfig {
            steady_mps: [0.5, 0.0, -0.1],
            gusts: vec![
                GustConfig {
                    start_s: 2.0,
                    duration_s: 0.4,
                    peak_mps: [0.0, 1.0, 0.0],
                },
                GustConfig {
                    start_s: 1.0,
                    duration_s: 0.5,
                    peak_mps: [0.3, 0.0, -0.6],
                },
            ],
            turbulence: None,
        };
        let w = WindField::new(&cfg).unwrap();
        assert!(!w.is_calm());
        let steady = Vector3::new(0.5, 0.0, -0.1);
        for t in [0.0, 0.99, 1.0, 1.5, 1.7, 2.0, 2.4, 3.0] {
            assert!((w.velocity(t) - steady).norm() < 1e-15, "t = {t}");
        }
        let v = w.velocity(1.25) - steady;
        assert!((v - Vector3::new(0.3, 0.0, -0.6)).norm() < 1e-15);
        let v = w.velocity(2.2) - steady;
        assert!((v - Vector3::new(0.0, 1.0, 0.0)).norm() < 1e-15);
        // 1 − cos: a quarter of the way in, half the peak.
        let v = w.velocity(2.1) - steady;
        assert!((v.y - 0.5).abs() < 1e-12);
        // C¹ at the edges: the slope vanishes there.
        let eps = 1e-6;
        for edge in [1.0, 1.5, 2.0, 2.4] {
            let left = (w.velocity(edge) - w.velocity(edge - eps)) / eps;
            let right = (w.velocity(edge + eps) - w.velocity(edge)) / eps;
            assert!(left.norm() < 1e-4 && right.norm() < 1e-4, "{edge}");
            assert!(w.acceleration(edge).norm() < 1e-12);
        }
        // acceleration is the derivative
        let t = 1.1;
        let fd = (w.velocity(t + eps) - w.velocity(t - eps)) / (2.0 * eps);
        assert!((fd - w.acceleration(t)).norm() < 1e-6);
    }

    #[test]
    fn calm_detection() {
        let c = WindField::calm();
        assert!(c.is_calm());
        assert_eq!(c.velocity(1.0), Vector3::zeros());
        assert_eq!(c.acceleration(1.0), Vector3::zeros());
        assert!(WindField::new(&WindConfig::default()).unwrap().is_calm());
        let zero_gust = WindConfig {
            gusts: vec![GustConfig {
                start_s: 0.0,
                duration_s: 1.0,
                peak_mps: [0.0; 3],
            }],
            turbulence: Some(DrydenConfig {
                intensity_mps: [0.0; 3],
                ..Default::default()
            }),
            ..Default::default()
        };
        assert!(WindField::new(&zero_gust).unwrap().is_calm());
        let steady = WindConfig {
            steady_mps: [0.0, 0.0, 1e-3],
            ..Default::default()
        };
        let w = WindField::new(&steady).unwrap();
        assert!(!w.is_calm());
        assert_eq!(w.velocity(123.0), Vector3::new(0.0, 0.0, 1e-3));
        assert!(!field(DrydenConfig::default()).is_calm());
    }

    // ------------------------------------------------------------------ Dryden

    #[test]
    fn evaluation_is_a_pure_function_of_time() {
        let w = field(DrydenConfig::default());
        let times: Vec<f64> = (0..500)
            .map(|i| (i as f64 * 0.7548776662466927).fract() * 300.0)
            .collect();
        let forward: Vec<_> = times.iter().map(|t| w.velocity(*t)).collect();
        let backward: Vec<_> = times.iter().rev().map(|t| w.velocity(*t)).collect();
        let other = w.clone();
        let rebuilt = field(DrydenConfig::default());
        for (i, t) in times.iter().enumerate() {
            let bits = |v: Vector3<f64>| v.map(|x| x.to_bits());
            assert_eq!(bits(forward[i]), bits(backward[times.len() - 1 - i]));
            assert_eq!(bits(forward[i]), bits(other.velocity(*t)));
            assert_eq!(bits(forward[i]), bits(rebuilt.velocity(*t)));
        }
        // periodic with the realisation period (up to rounding of t)
        let p = DrydenConfig::default().period_s;
        for t in [0.0, 1.234, 77.7] {
            assert!((w.velocity(t) - w.velocity(t + p)).amax() < 1e-9);
            assert!((w.velocity(t) - w.velocity(t + 7.0 * p)).amax() < 1e-9);
        }
        assert!((w.velocity(-0.5) - w.velocity(p - 0.5)).amax() < 1e-9);
    }

    #[test]
    fn validation_names_the_field() {
        let with = |t: DrydenConfig| WindConfig {
            turbulence: Some(t),
            ..Default::default()
        };
        let cases: Vec<(WindConfig, &str)> = vec![
            (
                with(DrydenConfig {
                    length_scale_m: [1.0, -1.0, 1.0],
                    ..Default::default()
                }),
                "wind.turbulence.length_scale_m",
            ),
            (
                with(DrydenConfig {
                    intensity_mps: [f64::NAN, 0.1, 0.1],
                    ..Default::default()
                }),
                "wind.turbulence.intensity_mps",
            ),
            (
                with(DrydenConfig {
                    intensity_mps: [0.1, -0.1, 0.1],
                    ..Default::default()
                }),
                "wind.turbulence.intensity_mps",
            ),
            (
                with(DrydenConfig {
                    airspeed_mps: 0.0,
                    ..Default::default()
                }),
                "wind.turbulence.airspeed_mps",
            ),
            (
                with(DrydenConfig {
                    convection_heading_rad: f64::NAN,
                    ..Default::default()
                }),
                "wind.turbulence.convection_heading_rad",
            ),
            (
                with(DrydenConfig {
                    period_s: f64::INFINITY,
                    ..Default::default()
                }),
                "wind.turbulence.period_s",
            ),
            (
                with(DrydenConfig {
                    period_s: 1e6,
                    ..Default::default()
                }),
                "wind.turbulence.period_s",
            ),
            (
                with(DrydenConfig {
                    max_frequency_hz: 0.001,
                    ..Default::default()
                }),
                "wind.turbulence.max_frequency_hz",
            ),
            (
                WindConfig {
                    steady_mps: [0.0, f64::INFINITY, 0.0],
                    ..Default::default()
                },
                "wind.steady_mps",
            ),
            (
                WindConfig {
                    gusts: vec![
                        GustConfig {
                            start_s: 0.0,
                            duration_s: 1.0,
                            peak_mps: [1.0, 0.0, 0.0],
                        },
                        GustConfig {
                            start_s: 0.0,
                            duration_s: 0.0,
                            peak_mps: [1.0, 0.0, 0.0],
                        },
                    ],
                    ..Default::default()
                },
                "wind.gusts[1].duration_s",
            ),
        ];
        for (cfg, field) in cases {
            assert_eq!(config_field(cfg.validate("wind")), field);
            match WindField::new(&cfg) {
                Err(CoreError::Config { field: f, .. }) => assert_eq!(f, field),
                other => panic!("{other:?}"),
            }
        }
        let bad = DrydenConfig {
            length_scale_m: [0.0, 1.0, 1.0],
            ..Default::default()
        };
        assert_eq!(config_field(bad.validate("")), "length_scale_m");
        WindConfig::default().validate("wind").unwrap();
    }

    #[test]
    fn toml_parsing_defaults_and_unknown_keys() {
        let cfg: WindConfig = toml::from_str(
            r#"
            steady_mps = [1.0, 0.0, 0.0]
            [[gusts]]
            start_s = 0.5
            duration_s = 0.2
            peak_mps = [0.0, 0.5, 0.0]
            [turbulence]
            seed = 42
            intensity_mps = [0.1, 0.1, 0.05]
            "#,
        )
        .unwrap();
        assert_eq!(cfg.steady_mps, [1.0, 0.0, 0.0]);
        assert_eq!(cfg.gusts.len(), 1);
        let t = cfg.turbulence.as_ref().unwrap();
        assert_eq!(t.seed, 42);
        assert_eq!(t.length_scale_m, DEFAULT_TURBULENCE_LENGTH_SCALE_M);
        assert_eq!(t.period_s, DEFAULT_TURBULENCE_PERIOD_S);
        assert!(!WindField::new(&cfg).unwrap().is_calm());
        assert_eq!(
            toml::from_str::<WindConfig>("").unwrap(),
            WindConfig::default()
        );

        for (doc, key) in [
            ("steady = [1.0, 0.0, 0.0]", "steady"),
            ("[turbulence]\nlength_scale = [1.0, 1.0, 1.0]", "length_scale"),
            (
                "[[gusts]]\nstart_s = 0.0\nduration_s = 1.0\npeak_mps = [0.0, 0.0, 0.0]\nwidth = 2.0",
                "width",
            ),
        ] {
            let err = toml::from_str::<WindConfig>(doc).unwrap_err().to_string();
            assert!(err.contains(&format!("unknown field `{key}`")), "{err}");
        }
        // a gust must give all its fields
        assert!(toml::from_str::<WindConfig>("[[gusts]]\nstart_s = 0.0").is_err());
        // round trip
        let s = toml::to_string(&cfg).unwrap();
        assert_eq!(toml::from_str::<WindConfig>(&s).unwrap(), cfg);
    }
}
