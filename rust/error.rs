//! The one error type of the core. Every fallible public function returns
//! [`CoreError`]; the Python layer maps each variant onto a typed exception.

use thiserror::Error;

/// Everything that can go wrong in the core, with the offending field named.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum CoreError {
    /// A configuration value is invalid (negative mass, zero frequency, non-finite, …).
    /// `field` is the dotted path of the offending key, e.g. `"wing.mass_mg"`.
    #[error("invalid configuration `{field}`: {reason}")]
    Config { field: String, reason: String },
    /// A configuration document could not be parsed (syntax error or unknown key).
    #[error("could not parse configuration: {0}")]
    Parse(String),
    /// An action / control input is invalid (non-finite, wrong length, out of range).
    #[error("invalid action `{field}`: {reason}")]
    InvalidAction { field: String, reason: String },
    /// A state vector given to the simulator is invalid (wrong length, non-finite, …).
    #[error("invalid state `{field}`: {reason}")]
    InvalidState { field: String, reason: String },
    /// The simulation produced a non-finite state and was stopped.
    #[error("simulation diverged at t = {time_s} s: {reason}")]
    Diverged { time_s: f64, reason: String },
    /// An iterative analysis (trim, Floquet, …) did not converge.
    #[error("{analysis} did not converge: {reason}")]
    NotConverged { analysis: String, reason: String },
}

impl CoreError {
    /// A deserialisation error with the dotted path of the key it happened at: a
    /// [`CoreError::Config`] naming that key (wrong type, unknown key inside a table), or
    /// [`CoreError::Parse`] at the document's top level.
    pub fn from_path_error<E: std::fmt::Display>(err: serde_path_to_error::Error<E>) -> Self {
        let field = err.path().to_string();
        let reason = err.inner().to_string();
        if field.is_empty() || field == "." {
            CoreError::Parse(reason)
        } else {
            CoreError::Config { field, reason }
        }
    }

    /// Shorthand for a [`CoreError::Config`] naming `field`.
    pub fn config(field: impl Into<String>, reason: impl Into<String>) -> Self {
        CoreError::Config {
            field: field.into(),
            reason: reason.into(),
        }
    }
}

/// Result alias of the core.
pub type CoreResult<T> = Result<T, CoreError>;

/// Checks that `value` is finite; otherwise a [`CoreError::Config`] naming `field`.
pub fn require_finite(field: &str, value: f64) -> CoreResult<()> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(CoreError::config(
            field,
            format!("must be finite, got {value}"),
        ))
    }
}

/// Checks that `value` is finite and strictly positive.
pub fn require_positive(field: &str, value: f64) -> CoreResult<()> {
    require_finite(field, value)?;
    if value > 0.0 {
        Ok(())
    } else {
        Err(CoreError::config(
            field,
            format!("must be > 0, got {value}"),
        ))
    }
}

/// Checks that `value` is finite and not negative.
pub fn require_non_negative(field: &str, value: f64) -> CoreResult<()> {
    require_finite(field, value)?;
    if value >= 0.0 {
        Ok(())
    } else {
        Err(CoreError::config(
            field,
            format!("must be >= 0, got {value}"),
        ))
    }
}

/// Checks that `value` is finite and inside the closed interval `[lo, hi]`.
pub fn require_in_range(field: &str, value: f64, lo: f64, hi: f64) -> CoreResult<()> {
    require_finite(field, value)?;
    if (lo..=hi).contains(&value) {
        Ok(())
    } else {
        Err(CoreError::config(
            field,
            format!("must lie in [{lo}, {hi}], got {value}"),
        ))
    }
}
