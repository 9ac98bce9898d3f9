//! Errors raised when parameters are outside the model's domain.

/// A parameter that the model cannot accept, with the reason in the user's terms.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ParamError {
    /// A number outside its allowed range (or not finite).
    #[error("{name} = {} is out of range: expected {expected}", short(*value))]
    OutOfRange {
        /// Dotted name of the parameter, e.g. `actuator.omega_max`.
        name: String,
        /// The offending value.
        value: f64,
        /// What would have been accepted.
        expected: String,
    },
    /// A value that is not a number (a name, a list, a distribution) and is not allowed.
    #[error("{name} = {value} is not allowed: expected {expected}")]
    Invalid {
        /// Dotted name of the parameter.
        name: String,
        /// The offending value, as written in a study file.
        value: String,
        /// What would have been accepted.
        expected: String,
    },
    /// Gains for which the closed loop (16) is not exponentially stable.
    #[error(
        "gains k1 = {}, k2 = {} with beta = {} make the closed loop (16) unstable: \
         {reason}; the characteristic polynomial (17) s^2 + (beta + k1) s + (1 + k2) \
         needs beta + k1 > 0 and 1 + k2 > 0",
        short(*k1),
        short(*k2),
        short(*beta)
    )]
    UnstableGains {
        /// Velocity gain.
        k1: f64,
        /// Position gain.
        k2: f64,
        /// Plant damping.
        beta: f64,
        /// Which of the two conditions fails.
        reason: String,
    },
    /// A key the study needs, absent.
    #[error("{name} is missing: expected {expected}")]
    Missing {
        /// Dotted name of the parameter.
        name: String,
        /// What to give.
        expected: String,
    },
    /// A time step that does not divide a required interval.
    #[error("{name} = {} must be a whole multiple of dt = {}", short(*value), short(*dt))]
    NotMultipleOfStep {
        /// Dotted name of the parameter.
        name: String,
        /// The offending value.
        value: f64,
        /// The integration step.
        dt: f64,
    },
}

/// A number as written in a study file: exponent notation once it is very large or small.
pub(crate) fn short(x: f64) -> String {
    if x != 0.0 && x.is_finite() && !(1e-5..1e16).contains(&x.abs()) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

impl ParamError {
    /// Shorthand for [`ParamError::Invalid`].
    pub fn invalid(
        name: impl Into<String>,
        value: impl Into<String>,
        expected: impl Into<String>,
    ) -> Self {
        Self::Invalid {
            name: name.into(),
            value: value.into(),
            expected: expected.into(),
        }
    }

    /// The same error with `prefix` put before the parameter's name.
    pub fn prefixed(self, prefix: &str) -> Self {
        match self {
            Self::OutOfRange {
                name,
                value,
                expected,
            } => Self::OutOfRange {
                name: format!("{prefix}{name}"),
                value,
                expected,
            },
            Self::Invalid {
                name,
                value,
                expected,
            } => Self::Invalid {
                name: format!("{prefix}{name}"),
                value,
                expected,
            },
            Self::NotMultipleOfStep { name, value, dt } => Self::NotMultipleOfStep {
                name: format!("{prefix}{name}"),
                value,
                dt,
            },
            Self::Missing { name, expected } => Self::Missing {
                name: format!("{prefix}{name}"),
                expected,
            },
            other => other,
        }
    }

    /// Shorthand for [`ParamError::Missing`].
    pub fn missing(name: impl Into<String>, expected: impl Into<String>) -> Self {
        Self::Missing {
            name: name.into(),
            expected: expected.into(),
        }
    }

    /// Shorthand for [`ParamError::OutOfRange`].
    pub fn range(name: impl Into<String>, value: f64, expected: impl Into<String>) -> Self {
        Self::OutOfRange {
            name: name.into(),
            value,
            expected: expected.into(),
        }
    }
}

/// Checks `lo < value` (or `lo <= value` when `inclusive`) and finiteness.
pub(crate) fn check_above(
    name: &str,
    value: f64,
    lo: f64,
    inclusive: bool,
) -> Result<(), ParamError> {
    let ok = value.is_finite() && if inclusive { value >= lo } else { value > lo };
    if ok {
        Ok(())
    } else {
        let op = if inclusive { ">=" } else { ">" };
        Err(ParamError::range(
            name,
            value,
            format!("a finite number {op} {lo}"),
        ))
    }
}

/// Checks that `value` is finite.
pub(crate) fn check_finite(name: &str, value: f64) -> Result<(), ParamError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(ParamError::range(name, value, "a finite number"))
    }
}

/// Checks `lo <= value <= hi`.
pub(crate) fn check_within(name: &str, value: f64, lo: f64, hi: f64) -> Result<(), ParamError> {
    if value.is_finite() && (lo..=hi).contains(&value) {
        Ok(())
    } else {
        Err(ParamError::range(
            name,
            value,
            format!("a number in [{lo}, {hi}]"),
        ))
    }
}
