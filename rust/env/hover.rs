//! The hover reference an environment acts around: the (trimmed) model and the state every
//! episode starts from.

use super::{CruiseSchedule, EnvConfig};
use crate::analysis::trim::{solve, TrimMemo, TrimOptions, TrimResult};
use crate::config::ModelConfig;
use crate::error::{CoreError, CoreResult};
use crate::state::State;

/// The hover model and start state of an [`EnvConfig`]: trimmed by the hover trim solver
/// (`hover.trim`, the default), or the model as given with the body at rest.
///
/// Computing it is the expensive part of building an environment (a trim is a shooting
/// solve); it depends only on the config's `model` and `hover`, so a caller building many
/// environments computes it once per distinct model ([`HoverReference::with_memo`]) and
/// hands it to [`super::HoverEnv::with_reference`].
#[derive(Debug, Clone, PartialEq)]
pub struct HoverReference {
    /// The model with the hover kinematics (the trimmed ones unless `hover.trim` is off).
    pub model: ModelConfig,
    /// State at the start of every episode (SI): on the periodic hover orbit at the start
    /// of a downstroke, or at rest at the origin when untrimmed.
    pub start_state: State,
    /// With a `cruise` section: the forward trims across speed around the hover trim.
    pub cruise: Option<CruiseSchedule>,
}

impl HoverReference {
    /// The trim options of `config`'s hover reference (its variables, at the model's own
    /// steps per wingbeat).
    pub fn trim_options(config: &EnvConfig) -> TrimOptions {
        TrimOptions {
            variables: config.hover.variables.clone(),
            steps_per_wingbeat: config.model.integration.steps_per_wingbeat,
            ..TrimOptions::default()
        }
    }

    /// The reference of `config`, solving its trim (not memoised).
    pub fn new(config: &EnvConfig) -> CoreResult<Self> {
        Self::build(config, &mut |m: &ModelConfig, o: &TrimOptions| solve(m, o))
    }

    /// The reference of `config`, its trim looked up in (or added to) `memo`.
    pub fn with_memo(config: &EnvConfig, memo: &TrimMemo) -> CoreResult<Self> {
        Self::build(config, &mut |m: &ModelConfig, o: &TrimOptions| {
            memo.solve(m, o)
        })
    }

    fn build(
        config: &EnvConfig,
        trim: &mut dyn FnMut(&ModelConfig, &TrimOptions) -> CoreResult<TrimResult>,
    ) -> CoreResult<Self> {
        if !config.hover.trim {
            return Ok(HoverReference {
                model: config.model.clone(),
                start_state: State::rest(),
                cruise: None,
            });
        }
        let options = Self::trim_options(config);
        let r = trim(&config.model, &options)?;
        if !r.converged {
            return Err(CoreError::NotConverged {
                analysis: "hover trim of the environment's model".into(),
                reason: format!(
                    "residual {:.3e} with variables {:?} (set hover.trim = false to use the \
                     kinematics as given)",
                    r.residual,
                    options
                        .variables
                        .iter()
                        .map(|v| v.name())
                        .collect::<Vec<_>>()
                ),
            });
        }
        let cruise = match &config.cruise {
            Some(c) => Some(CruiseSchedule::build(
                c,
                &r.config,
                &r.initial_state,
                &r.orbit_states,
                options.steps_per_wingbeat,
                &mut *trim,
            )?),
            None => None,
        };
        Ok(HoverReference {
            model: r.config,
            start_state: r.initial_state,
            cruise,
        })
    }

    /// Whether this reference can belong to `config`: its model is `config.model` up to
    /// the kinematics and the unit frequency the trim sets.
    pub fn belongs_to(&self, config: &EnvConfig) -> bool {
        let mut m = config.model.clone();
        m.kinematics = self.model.kinematics.clone();
        m.units = self.model.units.clone();
        m == self.model
            && (config.hover.trim || self.start_state == State::rest())
            && config.cruise.is_some() == self.cruise.is_some()
            && self.cruise.as_ref().is_none_or(|s| {
                config.cruise.as_ref().is_some_and(|c| {
                    s.trims
                        .iter()
                        .map(|t| t.speed_mps)
                        .eq(c.schedule_speeds_mps.iter().copied())
                })
            })
    }
}
