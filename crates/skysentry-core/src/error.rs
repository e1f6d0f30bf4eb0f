//! The one error type of the core. Bad input is an error value, never a panic.
//!
//! Every variant names the offending argument (`arg`) so that the Python layer and the CLI can
//! print one line such as ``frame: expected a 2-D array, got 3-D``.

/// Errors returned by every fallible function of the core.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CoreError {
    /// An array has the wrong number of dimensions, is empty, or its shape does not match.
    #[error("{arg}: {msg}")]
    Shape { arg: String, msg: String },
    /// A value is out of its domain (NaN, negative size, probability outside [0, 1], ...).
    #[error("{arg}: {msg}")]
    Value { arg: String, msg: String },
    /// A string option names no known variant.
    #[error("{arg}: unknown value '{got}' (expected {expected})")]
    Choice {
        arg: String,
        got: String,
        expected: String,
    },
    /// An operation was called in a state that does not allow it.
    #[error("{arg}: {msg}")]
    State { arg: String, msg: String },
}

impl CoreError {
    /// Shape error for argument `arg`.
    pub fn shape(arg: impl Into<String>, msg: impl Into<String>) -> Self {
        Self::Shape {
            arg: arg.into(),
            msg: msg.into(),
        }
    }
    /// Value error for argument `arg`.
    pub fn value(arg: impl Into<String>, msg: impl Into<String>) -> Self {
        Self::Value {
            arg: arg.into(),
            msg: msg.into(),
        }
    }
    /// Unknown-choice error listing the valid values.
    pub fn choice(arg: impl Into<String>, got: impl Into<String>, expected: &[&str]) -> Self {
        let quoted: Vec<String> = expected.iter().map(|e| format!("'{e}'")).collect();
        let expected = match quoted.len() {
            0 => String::new(),
            1 => quoted[0].clone(),
            n => format!("{} or {}", quoted[..n - 1].join(", "), quoted[n - 1]),
        };
        Self::Choice {
            arg: arg.into(),
            got: got.into(),
            expected,
        }
    }
    /// State error.
    pub fn state(arg: impl Into<String>, msg: impl Into<String>) -> Self {
        Self::State {
            arg: arg.into(),
            msg: msg.into(),
        }
    }
}

/// Result alias of the core.
pub type CoreResult<T> = Result<T, CoreError>;

/// Check that a float is finite, naming the argument otherwise.
pub fn ensure_finite(arg: &str, v: f64) -> CoreResult<f64> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(CoreError::value(arg, format!("must be finite, got {v}")))
    }
}

/// Check that a probability lies in [0, 1].
pub fn ensure_probability(arg: &str, v: f64) -> CoreResult<f64> {
    if (0.0..=1.0).contains(&v) {
        Ok(v)
    } else {
        Err(CoreError::value(
            arg,
            format!("must be a probability in [0, 1], got {v}"),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn choice_message_lists_values() {
        let e = CoreError::choice("polarity", "x", &["dark", "bright", "both"]);
        assert_eq!(
            e.to_string(),
            "polarity: unknown value 'x' (expected 'dark', 'bright' or 'both')"
        );
    }

    #[test]
    fn probability_bounds() {
        assert!(ensure_probability("p", 0.0).is_ok());
        assert!(ensure_probability("p", 1.0).is_ok());
        assert!(ensure_probability("p", -0.1).is_err());
        assert!(ensure_probability("p", f64::NAN).is_err());
        assert!(ensure_finite("v", f64::INFINITY).is_err());
    }
}
